"""Record the signals of a run at ``outputs.record_period_s`` into preallocated arrays."""

from __future__ import annotations

import numpy as np

from mjbench.platform.builder import Plant
from mjbench.sim.metrics import TimeSeries


class Recorder:
    """A dispatcher ``on_tick`` hook that keeps every ``every``-th tick.

    y_i and theta_i are the plant's true values (MuJoCo state), not the encoder readings.
    """

    def __init__(self, plant: Plant, names: tuple[str, ...], n_ticks: int, every: int, data):
        self.every = every
        self.data = data
        carts = [plant.cart(name) for name in names]
        self.slide = np.array([c.slide_qpos for c in carts])
        self.hinge = [c.hinge_qpos for c in carts]
        self.names = names
        size = n_ticks // every + 1
        n = len(names)
        self.count = 0
        self.time_s = np.zeros(size)
        self.output_m = np.zeros((size, n))
        self.reference_output_m = np.zeros((size, n))
        self.leader_output_m = np.zeros(size)
        self.command_m = np.zeros(size)
        self.angle_rad = np.full((size, n), np.nan)
        self.voltage_v = np.zeros((size, n))
        self.weight_norm = np.zeros((size, n))
        self.adaptation_on = np.zeros(size, dtype=bool)
        self.fields: dict[str, np.ndarray] | None = None  # the laws' declared fields, allocated at the first record
        self.field_units: dict[str, str] = {}
        self.law = "thesis"

    def _allocate_fields(self, dispatcher) -> None:
        from mjbench.laws.api import law_label

        self.fields = {}
        self._field_plan = []
        size = self.time_s.size
        laws = dispatcher.agents
        if laws:
            self.law = getattr(dispatcher, "law_name", "") or law_label(laws[0])
        for name, law in zip(self.names, laws):
            n = _n_states(law)
            for f in getattr(law, "fields", ()):
                width = f.resolved_size(n, len(self.names))
                key = f"{name}/{f.name}"
                self.fields[key] = np.full((size,) if width == 1 else (size, width), np.nan)
                self.field_units[key] = f.unit
                self._field_plan.append((law, f.name, key))

    def __call__(self, dispatcher) -> None:
        if dispatcher.last_tick % self.every or self.count >= self.time_s.size:
            return
        k = self.count
        latest = dispatcher.latest
        qpos = self.data.qpos
        self.time_s[k] = latest.time_s
        self.output_m[k] = qpos[self.slide]
        self.reference_output_m[k] = latest.reference_outputs
        self.leader_output_m[k] = latest.leader_output_m
        self.command_m[k] = latest.command_m
        for column, hinge in enumerate(self.hinge):
            if hinge is not None:
                self.angle_rad[k, column] = qpos[hinge]
        self.voltage_v[k] = latest.voltages_v
        self.weight_norm[k] = dispatcher.weight_norms()
        self.adaptation_on[k] = latest.adaptation_on
        if self.fields is None:
            self._allocate_fields(dispatcher)
        if self._field_plan:
            values = {}
            for law, field_name, key in self._field_plan:
                logged = values.get(id(law))
                if logged is None:
                    logged = values[id(law)] = law.log()
                if field_name in logged:
                    self.fields[key][k] = logged[field_name]
        self.count += 1

    def series(self) -> TimeSeries:
        k = self.count
        return TimeSeries(
            time_s=self.time_s[:k].copy(),
            agents=self.names,
            output_m=self.output_m[:k].copy(),
            reference_output_m=self.reference_output_m[:k].copy(),
            leader_output_m=self.leader_output_m[:k].copy(),
            command_m=self.command_m[:k].copy(),
            angle_rad=self.angle_rad[:k].copy(),
            voltage_v=self.voltage_v[:k].copy(),
            weight_norm=self.weight_norm[:k].copy(),
            adaptation_on=self.adaptation_on[:k].copy(),
            fields={key: values[:k].copy() for key, values in (self.fields or {}).items()},
            field_units=dict(self.field_units),
            law=self.law,
        )


def _n_states(law) -> int:
    """The agent's number of states: from the law's context, else the law itself."""
    context = getattr(law, "context", None)
    n = getattr(context, "n_states", None)
    return int(n if n is not None else getattr(law, "n_states"))
