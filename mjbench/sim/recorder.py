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
        )
