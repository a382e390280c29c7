"""Record the signals of a run at ``outputs.record_period_s``: what the run log and the metrics read.

A *record store* holds one row per record instant and hands them out in blocks:

* ``count``: rows recorded so far;
* ``block(start, stop)``: rows ``start .. stop-1`` as a :class:`RecordBlock` (arrays, no copy
  where it can avoid one);
* ``series()``: every row so far as a :class:`~mjbench.sim.metrics.TimeSeries`.

Two stores exist: :class:`Recorder` (Python; a dispatcher ``on_tick`` hook, any dispatcher)
and the compiled kernel's own rows (:class:`mjbench.fast.dispatcher.KernelRecords`, written
by the C callback with no Python per tick). The run log (:class:`mjbench.io.mcap_log.McapSink`)
encodes blocks of either, a chunk at a time.

y_i and theta_i are the plant's true values (MuJoCo state), not the encoder readings.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mjbench.platform.builder import Plant
from mjbench.sim.metrics import TimeSeries


@dataclass(frozen=True)
class RecordBlock:
    """T consecutive record instants (rows) of a run of N agents.

    Attributes:
        time_s: (T,) simulation time of the tick (s).
        leader_output_m, command_m: (T,) the leader's y0 and command c (m) at the tick.
        adaptation_on: (T,) bool, the adaptive augmentation active.
        output_m, reference_output_m, angle_rad: (T, N) y_i, the law's y_ri, theta_i (m, m,
            rad; theta NaN for a bare cart, y_ri NaN for a law that reports none).
        voltage_v, commanded_voltage_v: (T, N) the voltage applied (after the limit) and the
            one the law asked for (V).
        weight_norm: (T, N) ||What_i||_F, NaN for a law without adaptive weights.
        measurements: per agent (T, n_i), the state its law measured (after sensor faults).
        fields: per agent {field name: (T,) or (T, k)}, the law's declared fields
            (:attr:`mjbench.laws.Law.fields`; NaN where the law gave no value).
        filtered_voltage_v: (T, N) the voltage after the safety filter, before the actuator
            faults and the limit (V), or None for a run without a filter (``safety.filter``).
        physics_state: (T, 1 + nq + nv + na + nv + nu): MuJoCo's state at the tick (inside
            ``mjcb_control``: ctrl holds the new voltages) as ``mj_getState`` gives it for
            PHYSICS_STATE_SPEC (time, qpos, qvel, act, qacc_warmstart, ctrl): enough to re-run the
            rest of that step's ``mj_forward`` (:mod:`mjbench.io.forces`); ``qpos``, ``qvel``,
            ``act``, ``ctrl`` are views of it.
    """

    time_s: np.ndarray
    leader_output_m: np.ndarray
    command_m: np.ndarray
    adaptation_on: np.ndarray
    output_m: np.ndarray
    reference_output_m: np.ndarray
    angle_rad: np.ndarray
    voltage_v: np.ndarray
    commanded_voltage_v: np.ndarray
    weight_norm: np.ndarray
    measurements: tuple
    fields: tuple
    physics_state: np.ndarray
    nq: int
    nv: int
    na: int
    filtered_voltage_v: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time_s.shape[0])

    @property
    def qpos(self) -> np.ndarray:
        return self.physics_state[:, 1 : 1 + self.nq]

    @property
    def qvel(self) -> np.ndarray:
        return self.physics_state[:, 1 + self.nq : 1 + self.nq + self.nv]

    @property
    def act(self) -> np.ndarray:
        start = 1 + self.nq + self.nv
        return self.physics_state[:, start : start + self.na]

    @property
    def ctrl(self) -> np.ndarray:
        return self.physics_state[:, 1 + self.nq + 2 * self.nv + self.na :]


def physics_state_spec() -> int:
    """The ``mj_getState`` spec of :attr:`RecordBlock.physics_state`."""
    s = mujoco.mjtState
    return int(s.mjSTATE_TIME | s.mjSTATE_QPOS | s.mjSTATE_QVEL | s.mjSTATE_ACT | s.mjSTATE_WARMSTART | s.mjSTATE_CTRL)


def field_widths(laws, n_agents: int) -> list[dict[str, int]]:
    """Per agent {field name: width} of its law's declared fields (1 for a scalar)."""
    widths = []
    for law in laws:
        fields = tuple(getattr(law, "fields", ()) or ())
        n = _n_states(law) if fields else 0
        widths.append({f.name: f.resolved_size(n, n_agents) for f in fields})
    return widths


class Recorder:
    """A dispatcher ``on_tick`` hook that keeps every ``every``-th tick (the Python record store).

    Args:
        plant: the compiled plant; names: the agents in order.
        n_ticks: ticks the run will take (rows are allocated for them; more are appended by
            growing the arrays).
        every: ticks between records.
        data: the MjData being stepped.
        full: also keep what only the run log needs (commanded voltages, measurements and MuJoCo's
            state: :class:`RecordBlock`); False keeps the TimeSeries' signals and the law's fields.
    """

    def __init__(self, plant: Plant, names: tuple[str, ...], n_ticks: int, every: int, data, *, full: bool = False):
        self.every = every
        self.data = data
        self.full = bool(full)
        carts = [plant.cart(name) for name in names]
        self.slide = np.array([c.slide_qpos for c in carts])
        self.hinge = [c.hinge_qpos for c in carts]
        self.names = names
        self.count = 0
        self.fields: dict[str, np.ndarray] | None = None  # the laws' declared fields, allocated at the first record
        self.field_units: dict[str, str] = {}
        self.law = "thesis"
        self._capacity = 0
        self._arrays: dict[str, np.ndarray] = {}
        self._model = plant.model
        self._spec = physics_state_spec()
        self._shapes = self._signal_shapes(plant.model, len(names))
        self._grow(max(1, n_ticks // every + 1))

    def _signal_shapes(self, model, n: int) -> dict[str, tuple]:
        shapes = {"time_s": (), "leader_output_m": (), "command_m": (), "adaptation_on": (), "output_m": (n,),
                  "reference_output_m": (n,), "angle_rad": (n,), "voltage_v": (n,), "weight_norm": (n,)}
        if self.full:
            shapes.update({"commanded_voltage_v": (n,), "physics_state": (mujoco.mj_stateSize(model, self._spec),)})
        return shapes

    def _grow(self, capacity: int) -> None:
        for name, shape in self._shapes.items():
            dtype = bool if name == "adaptation_on" else float
            fill = False if dtype is bool else (np.nan if name == "angle_rad" else 0.0)
            grown = np.full((capacity, *shape), fill, dtype=dtype)
            if name in self._arrays:
                grown[: self._capacity] = self._arrays[name][: self._capacity]
            self._arrays[name] = grown
        for key, values in (self.fields or {}).items():
            grown = np.full((capacity, *values.shape[1:]), np.nan)
            grown[: self._capacity] = values[: self._capacity]
            self.fields[key] = grown
        for k, values in enumerate(getattr(self, "_measurements", [])):
            grown = np.full((capacity, *values.shape[1:]), np.nan)
            grown[: self._capacity] = values[: self._capacity]
            self._measurements[k] = grown
        self._capacity = capacity

    def __getattr__(self, name):
        arrays = self.__dict__.get("_arrays", {})
        if name in arrays:
            return arrays[name]
        raise AttributeError(name)

    def _allocate_fields(self, dispatcher) -> None:
        from mjbench.laws.api import law_label

        self.fields = {}
        self._field_plan = []
        laws = dispatcher.agents
        if laws:
            self.law = getattr(dispatcher, "law_name", "") or (law_label(laws[0]) if hasattr(laws[0], "step") else "thesis")
        for name, law, widths in zip(self.names, laws, field_widths(laws, len(self.names))):
            for f in getattr(law, "fields", ()):
                width = widths[f.name]
                key = f"{name}/{f.name}"
                self.fields[key] = np.full((self._capacity,) if width == 1 else (self._capacity, width), np.nan)
                self.field_units[key] = f.unit
                self._field_plan.append((law, f.name, key))
        if self.full:
            latest = dispatcher.latest
            if getattr(dispatcher, "safety_filter", None) is not None:  # the filter's output, for the run log
                self._shapes["filtered_voltage_v"] = (len(self.names),)
                self._arrays["filtered_voltage_v"] = np.zeros((self._capacity, len(self.names)))
            self._measurements = [np.full((self._capacity, np.asarray(m).size), np.nan) for m in latest.measurements] \
                if latest.measurements else [np.zeros((self._capacity, 0)) for _ in self.names]

    def __call__(self, dispatcher) -> None:
        if dispatcher.last_tick % self.every:
            return
        self.append(dispatcher, self.data)

    def append(self, dispatcher, data) -> None:
        """Record the dispatcher's latest tick and ``data``'s state as the next row."""
        if self.fields is None:
            self._allocate_fields(dispatcher)
        if self.count >= self._capacity:
            self._grow(2 * self._capacity)
        k = self.count
        a = self._arrays
        latest = dispatcher.latest
        qpos = data.qpos
        a["time_s"][k] = latest.time_s
        a["output_m"][k] = qpos[self.slide]
        a["reference_output_m"][k] = latest.reference_outputs
        a["leader_output_m"][k] = latest.leader_output_m
        a["command_m"][k] = latest.command_m
        for column, hinge in enumerate(self.hinge):
            if hinge is not None:
                a["angle_rad"][k, column] = qpos[hinge]
        a["voltage_v"][k] = latest.voltages_v
        a["weight_norm"][k] = dispatcher.weight_norms()
        a["adaptation_on"][k] = latest.adaptation_on
        if self._field_plan:
            values = {}
            for law, field_name, key in self._field_plan:
                logged = values.get(id(law))
                if logged is None:
                    logged = values[id(law)] = law.log()
                value = logged.get(field_name)
                if value is not None:
                    self.fields[key][k] = value
        if self.full:
            commanded = getattr(latest, "commanded_voltages_v", None)
            a["commanded_voltage_v"][k] = latest.voltages_v if commanded is None else commanded
            if "filtered_voltage_v" in a:
                a["filtered_voltage_v"][k] = latest.filtered_voltages_v
            for column, measured in enumerate(latest.measurements or ()):
                self._measurements[column][k] = np.asarray(measured, dtype=float).reshape(-1)
            mujoco.mj_getState(self._model, data, a["physics_state"][k], self._spec)
        self.count += 1

    def block(self, start: int, stop: int) -> RecordBlock:
        """Rows ``start .. stop-1`` (views); needs ``full=True``."""
        if not self.full:
            raise RuntimeError("a Recorder made with full=False keeps no MuJoCo state: make it with full=True")
        a, cut = self._arrays, slice(start, stop)
        fields = tuple({key.split("/", 1)[1]: values[cut] for key, values in (self.fields or {}).items()
                        if key.split("/", 1)[0] == name} for name in self.names)
        measurements = tuple(m[cut] for m in getattr(self, "_measurements", [np.zeros((self._capacity, 0))] * len(self.names)))
        return RecordBlock(
            a["time_s"][cut], a["leader_output_m"][cut], a["command_m"][cut], a["adaptation_on"][cut], a["output_m"][cut],
            a["reference_output_m"][cut], a["angle_rad"][cut], a["voltage_v"][cut], a["commanded_voltage_v"][cut],
            a["weight_norm"][cut], measurements, fields, a["physics_state"][cut], self._model.nq, self._model.nv,
            self._model.na, a["filtered_voltage_v"][cut] if "filtered_voltage_v" in a else None,
        )

    def series(self) -> TimeSeries:
        k = self.count
        a = self._arrays
        return TimeSeries(
            time_s=a["time_s"][:k].copy(),
            agents=self.names,
            output_m=a["output_m"][:k].copy(),
            reference_output_m=a["reference_output_m"][:k].copy(),
            leader_output_m=a["leader_output_m"][:k].copy(),
            command_m=a["command_m"][:k].copy(),
            angle_rad=a["angle_rad"][:k].copy(),
            voltage_v=a["voltage_v"][:k].copy(),
            weight_norm=a["weight_norm"][:k].copy(),
            adaptation_on=a["adaptation_on"][:k].copy(),
            fields={key: values[:k].copy() for key, values in (self.fields or {}).items()},
            field_units=dict(self.field_units),
            law=self.law,
        )


def _n_states(law) -> int:
    """The agent's number of states: from the law's context, else the law itself."""
    context = getattr(law, "context", None)
    n = getattr(context, "n_states", None)
    return int(n if n is not None else getattr(law, "n_states"))


__all__ = ["Recorder", "RecordBlock", "field_widths", "physics_state_spec"]
