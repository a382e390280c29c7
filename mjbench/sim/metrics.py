"""Metrics of a run over the analysis window (the issue's metrics object).

For each agent i over the window [t0, t1] (default: after the 10 s initialisation):

* ``rms_tracking_error_m``    RMS(y_i - y0)   (e_i of Sec. 2.4, against the leader)
* ``rms_reference_error_m``   RMS(y_i - y_ri) (y~_i of eq. 2.16, against its reference model)
* ``rms_pendulum_angle_rad``  RMS(theta_i), or None for a bare cart
* ``max_abs_voltage_v``       max |u_i|
* ``max_weight_norm``         max ||What_i||_F (None for a law without adaptive weights)
* ``control_energy_v2_s``     int u_i^2 dt (V^2 s), each recorded voltage held one record period
* ``saturated_fraction``      fraction of recorded samples with |u_i| at the DAC limit

y_ri is the reference the agent's law says it tracks (Table 2.1: its reference model's
output; None when a law reports none).

y_i is the cart's true displacement from its start (MuJoCo's state, not the encoder reading).
"""

from __future__ import annotations

import json
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class TimeSeries:
    """Recorded signals, one row per record instant.

    Attributes:
        time_s: (T,) simulation time (s).
        agents: agent names, length N.
        output_m: (T, N) cart displacement y_i (m).
        reference_output_m: (T, N) reference-model output y_ri (m).
        leader_output_m: (T,) leader output y0 (m).
        command_m: (T,) leader command c (m).
        angle_rad: (T, N) pendulum angle (rad); NaN for bare carts.
        voltage_v: (T, N) applied motor voltage u_i (V).
        weight_norm: (T, N) ||What_i|| (Frobenius).
        adaptation_on: (T,) whether the adaptive augmentation was active.
        fields: the law's declared fields (:attr:`mjbench.laws.Law.fields`), keyed
            ``"AGENT/FIELD"``: (T,) for a scalar, (T, k) for a vector. Empty when the run
            was logged by the compiled kernel without sinks (sweeps, batches).
        field_units: the unit of each field, same keys.
        law: the law's registry name.
    """

    time_s: np.ndarray
    agents: tuple[str, ...]
    output_m: np.ndarray
    reference_output_m: np.ndarray
    leader_output_m: np.ndarray
    command_m: np.ndarray
    angle_rad: np.ndarray
    voltage_v: np.ndarray
    weight_norm: np.ndarray
    adaptation_on: np.ndarray
    fields: dict = field(default_factory=dict)
    field_units: dict = field(default_factory=dict)
    law: str = "thesis"

    _ARRAYS = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad", "voltage_v",
               "weight_norm", "adaptation_on")

    def save(self, path) -> None:
        """Write as an ``.npz`` (arrays by field name), uncompressed: deflating 500 s of float64
        samples took 1.6 s here, against 0.05 s for 1.5x the bytes (the run log is the
        compressed record)."""
        np.savez(
            path,
            **{name: getattr(self, name) for name in self._ARRAYS},
            **{f"field:{key}": values for key, values in self.fields.items()},
            agents=np.array(self.agents),
            law=np.array(self.law),
            field_units=np.array(json.dumps(self.field_units)),
        )

    @classmethod
    def load(cls, path) -> "TimeSeries":
        with np.load(path) as archive:
            arrays = {name: archive[name] for name in cls._ARRAYS}
            fields = {key[len("field:"):]: archive[key] for key in archive.files if key.startswith("field:")}
            units = json.loads(str(archive["field_units"])) if "field_units" in archive.files else {}
            law = str(archive["law"]) if "law" in archive.files else "thesis"
            return cls(agents=tuple(str(a) for a in archive["agents"]), fields=fields, field_units=units, law=law, **arrays)


def _rms(values: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(values))))


def _max_or_none(values: np.ndarray) -> float | None:
    """max of the values; None when the law has no such signal (all NaN)."""
    return None if np.isnan(values).all() else float(np.nanmax(values))


def _energy(time_s: np.ndarray, voltage_v: np.ndarray) -> float:
    """int u^2 dt over the window (V^2 s): each recorded voltage held for one record period."""
    if time_s.size < 2:
        return 0.0
    period = float(time_s[1] - time_s[0])
    return float(np.sum(np.square(voltage_v)) * period)


def _saturated(voltage_v: np.ndarray, limit_v: float) -> float:
    """Fraction of the recorded samples at the DAC limit (|u| >= limit - 1e-9 V)."""
    return float(np.mean(np.abs(voltage_v) >= limit_v - 1e-9))


def _rms_or_none(values: np.ndarray) -> float | None:
    return None if np.isnan(values).all() else _rms(values)


def window_mask(time_s: np.ndarray, window_s: tuple[float, float]) -> np.ndarray:
    """The samples inside the analysis window [t0, t1] (s), ends included to 1e-9 s."""
    t0, t1 = window_s
    return (time_s >= t0 - 1e-9) & (time_s <= t1 + 1e-9)


def compute_metrics(series: TimeSeries, window_s: tuple[float, float], voltage_limit_v: float = 10.0) -> dict:
    """The metrics object ``{"window_s": [t0, t1], "agents": {name: {...}}}``.

    ``voltage_limit_v``: the DAC limit (V) for ``saturated_fraction``."""
    t0, t1 = window_s
    mask = window_mask(series.time_s, window_s)
    if not mask.any():
        raise ValueError(f"no samples in the analysis window [{t0}, {t1}] s")
    agents = {}
    for column, name in enumerate(series.agents):
        y = series.output_m[mask, column]
        angle = series.angle_rad[mask, column]
        agents[name] = {
            "rms_tracking_error_m": _rms(y - series.leader_output_m[mask]),
            "rms_reference_error_m": _rms_or_none(y - series.reference_output_m[mask, column]),
            "rms_pendulum_angle_rad": None if np.isnan(angle).all() else _rms(angle),
            "max_abs_voltage_v": float(np.max(np.abs(series.voltage_v[mask, column]))),
            "max_weight_norm": _max_or_none(series.weight_norm[mask, column]),
            "control_energy_v2_s": _energy(series.time_s[mask], series.voltage_v[mask, column]),
            "saturated_fraction": _saturated(series.voltage_v[mask, column], voltage_limit_v),
        }
    return {"window_s": [float(t0), float(t1)], "agents": agents}


def law_summary(series: TimeSeries, window_s: tuple[float, float]) -> dict:
    """``{"name", "fields": {agent: {field: {"unit", "final", "max_abs"}}}}``: the law's declared
    fields over the analysis window (vector fields by their Euclidean norm; None where a field
    has no finite sample). The in-memory metrics of a run carry only ``name`` (they must not
    depend on whether the run was logged by Python or by the compiled kernel); metrics.json of a
    logged run carries the fields too (:func:`mjbench.io.report.metrics_with_fields`)."""
    mask = window_mask(series.time_s, window_s)
    fields: dict = {}
    for key, values in series.fields.items():
        agent, name = key.split("/", 1)
        part = values[mask]
        if part.ndim == 2:
            part = np.linalg.norm(part, axis=1)
        finite = part[np.isfinite(part)]
        fields.setdefault(agent, {})[name] = {
            "unit": series.field_units.get(key, ""),
            "final": float(finite[-1]) if finite.size else None,
            "max_abs": float(np.max(np.abs(finite))) if finite.size else None,
        }
    return {"name": series.law, "fields": fields}
