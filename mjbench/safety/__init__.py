"""A safety layer any law can sit behind: a control barrier function filter per agent.

The carts share one track. :class:`~mjbench.safety.cbf.CbfSafetyFilter` sits between every
agent's law and its actuator (before the actuator faults and the DAC clip) and changes the
law's voltage as little as possible so that each cart keeps off the end stops and, with a
range sensor, keeps its distance to the carts beside it (docs/safety.md). It is built from
plain parts (:class:`~mjbench.safety.parts.FilterParts`), resolved from a scenario's
``safety.filter`` by :func:`mjbench.scenario.parts.filter_parts`. The names below load on
first use.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "CartAcceleration": "mjbench.safety.model:CartAcceleration",
    "CbfSafetyFilter": "mjbench.safety.cbf:CbfSafetyFilter",
    "FilterParts": "mjbench.safety.parts:FilterParts",
    "RangeSensorParts": "mjbench.safety.parts:RangeSensorParts",
    "SafetyEpisode": "mjbench.safety.cbf:SafetyEpisode",
})
