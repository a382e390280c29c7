"""Calibrating the twin to a measured log (``mjbench calibrate``, ``mjbench excite``).

Public: :func:`calibrate`, :func:`read_measured_log`, :func:`excitation_profile`,
:func:`simulate_profile`, :func:`write_calibration` (docs/calibration.md). Names load on first
use, so that ``import mjbench.calibrate`` (and ``mjbench --help``) does not import MuJoCo.
"""

from importlib import import_module

_PUBLIC = {
    "calibrate": "mjbench.calibrate.calibration",
    "Calibration": "mjbench.calibrate.calibration",
    "read_measured_log": "mjbench.calibrate.measured",
    "MeasuredLog": "mjbench.calibrate.measured",
    "CartLog": "mjbench.calibrate.measured",
    "excitation_profile": "mjbench.calibrate.excite",
    "Profile": "mjbench.calibrate.excite",
    "simulate_profile": "mjbench.calibrate.excite",
    "default_keys": "mjbench.calibrate.parameters",
    "parse_keys": "mjbench.calibrate.parameters",
    "write_calibration": "mjbench.calibrate.report",
}


def __getattr__(name):
    if name in _PUBLIC:
        return getattr(import_module(_PUBLIC[name]), name)
    raise AttributeError(f"module 'mjbench.calibrate' has no attribute {name!r}")


__all__ = sorted(_PUBLIC)
