"""Calibrating the twin to a measured log (``mjbench calibrate``, ``mjbench excite``).

Public: :func:`calibrate`, :func:`read_measured_log`, :func:`excitation_profile`,
:func:`simulate_profile`, :func:`write_calibration`, and the keys :func:`calibrate` takes
(:class:`FitKey`, from :func:`default_keys` or :func:`parse_keys`; docs/calibration.md). Names
load on first use, so that ``import mjbench.calibrate`` (and ``mjbench --help``) does not import MuJoCo.
"""

from mjbench._exports import lazy_exports

__getattr__, __dir__, __all__ = lazy_exports(__name__, {
    "calibrate": "mjbench.calibrate.calibration:calibrate",
    "Calibration": "mjbench.calibrate.calibration:Calibration",
    "read_measured_log": "mjbench.calibrate.measured:read_measured_log",
    "MeasuredLog": "mjbench.calibrate.measured:MeasuredLog",
    "CartLog": "mjbench.calibrate.measured:CartLog",
    "excitation_profile": "mjbench.calibrate.excite:excitation_profile",
    "Profile": "mjbench.calibrate.excite:Profile",
    "simulate_profile": "mjbench.calibrate.excite:simulate_profile",
    "FitKey": "mjbench.calibrate.parameters:FitKey",
    "default_keys": "mjbench.calibrate.parameters:default_keys",
    "parse_keys": "mjbench.calibrate.parameters:parse_keys",
    "write_calibration": "mjbench.calibrate.report:write_calibration",
})
