"""The physical platform: parameters, the plain parts of a plant, the nominal design model and
the MuJoCo plant builder. The names below load on first use."""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "Plant": "mjbench.platform.builder:Plant",
    "build_plant": "mjbench.platform.builder:build_plant",
    "PlantParts": "mjbench.platform.parts:PlantParts",
    "CartParts": "mjbench.platform.parts:CartParts",
    "SensorParts": "mjbench.platform.parts:SensorParts",
})
