"""FastNetworkDispatcher: the network controller as a compiled C ``mjcb_control``.

Same interface as :class:`mjbench.sim.dispatcher.NetworkDispatcher` (the readable reference,
which it is tested against: same trajectory to round-off), but each control tick runs in C
(``kernel.c``) inside MuJoCo's ``mj_forward``, without the Python interpreter or the GIL.
Each agent runs the kernel's port of its law (thesis, sigma_mod, e_mod, friction_comp,
consensus or lqr_centralized; :mod:`mjbench.fast.laws`).

The dispatcher object *is* a ctypes function pointer to its C callback, so the runner's
``with control_callback(dispatcher):`` (``mujoco.set_mjcb_control(dispatcher)``) installs
the C function directly; the bindings then never enter Python for it. Calling
``dispatcher(model, data)`` from Python runs the same tick through ctypes.

* ``start(data)``: a fresh run from ``data`` (sensors at rest on the present positions,
  agents' states as their objects hold them, leader y0 = 0). If ``data``'s model reserves
  ``nuserdata >= state_size`` (see :func:`mjbench.fast.plant_with_userdata`), the controller
  state is kept in ``data.userdata``: ``mj_getState``/``mj_setState`` with
  ``mjSTATE_USERDATA`` (part of ``mjSTATE_INTEGRATION``) then save and restore the controller
  with the plant. Otherwise it lives in a buffer of the dispatcher.
* ``last_tick``, ``latest`` (a :class:`~mjbench.sim.dispatcher.TickRecord`), ``weight_norms()``
  (NaN for a law without adaptive weights), ``law_name``, ``names``, and ``agents``: views of
  each agent's state in the kernel (:class:`AgentStateView`: the law's ``fields`` and ``log()``,
  and its states: ``xr``, ``zr``, ``z``, ``W_hat``, ``y_ref`` for the thesis family, ``z``,
  ``r`` for consensus, ``z`` (all N) for lqr_centralized), as the reference.
* ``safety_filter``: None, or with ``safety.filter.kind: cbf`` the kernel's filter as a
  :class:`KernelSafetyFilter` (``events``, ``report()``: the reference filter's, bit for bit;
  range-sensor noise is not implemented, :func:`mjbench.stepping.core.make_dispatcher` refuses it).
* ``on_tick``: a Python hook called from the C callback after a tick (through a ctypes
  callback, ~1-2 us). To keep the loop fast it runs only on ticks ``k`` with
  ``k % on_tick_every == 0``; ``on_tick_every`` defaults to the scenario's record interval
  (``Scenario.record_every``), the only ticks at which the runner's
  recorder and sinks act. Set it to 1 for every tick. An exception in the hook stops
  ``mj_step`` with ``mujoco.FatalError`` naming it (the exception is kept in ``hook_error``);
  Ctrl-C (KeyboardInterrupt) inside the hook is re-raised once ``mj_step`` returns.
* ``attach_log(n_rows, every)``: the C callback also writes the recorder's signals every
  ``every`` ticks into a preallocated array (no Python per tick); ``log_series()`` returns
  them as a :class:`~mjbench.sim.metrics.TimeSeries` equal to what
  :class:`~mjbench.sim.recorder.Recorder` records.

MuJoCo has one ``mjcb_control`` per process; up to 16 FastNetworkDispatchers may exist at
once (each owns a slot of the kernel), one of them installed at a time.
"""

from __future__ import annotations

import contextlib
import ctypes
import gc
import math
import threading
import weakref

import numpy as np

from mjbench.fast.build import function_address, load_kernel
from mjbench.fast.laws import AGENT_STATES, L1, LAW_KINDS
from mjbench.fast.layout import FA, FILTER_AGENT, FILTER_RECORD, InstanceStruct, NetworkParams, log_columns, reference_agent
from mjbench.sim.dispatcher import AdaptationSchedule, TickRecord
from mjbench.sim.metrics import TimeSeries
from mjbench.sim.recorder import RecordBlock

# Build (or load the cached) kernel at import: without a compiler the import raises
# FastPathUnavailable, an ImportError, which the runner reports as "fast is not available".
load_kernel()

_HAS_COMMANDED = "commanded_voltages_v" in getattr(TickRecord, "__dataclass_fields__", {})
_HAS_MESSAGES = "messages" in getattr(TickRecord, "__dataclass_fields__", {})
_CallbackProto = ctypes.CFUNCTYPE(None, ctypes.c_void_p, ctypes.c_void_p)
_HookProto = ctypes.CFUNCTYPE(ctypes.c_int)
_slots_lock = threading.Lock()
_slots_in_use: set[int] = set()


def _acquire_slot(lib) -> int:
    for attempt in range(2):
        with _slots_lock:
            for k in range(lib.mjb_nslots()):
                if k not in _slots_in_use:
                    _slots_in_use.add(k)
                    return k
        # installing a ctypes function as mjcb_control makes a reference cycle (ctypes.cast keeps
        # the source and the result alive together): dropped dispatchers wait for the collector
        gc.collect()
    raise RuntimeError(
        f"more than {lib.mjb_nslots()} FastNetworkDispatchers alive at once; drop the ones you no longer use"
    )


def _release_slot(lib, k: int) -> None:
    lib.mjb_slot_clear(k)
    with _slots_lock:
        _slots_in_use.discard(k)


def _interrupt_address() -> int:
    return ctypes.cast(ctypes.pythonapi.PyErr_SetInterrupt, ctypes.c_void_p).value


class AgentStateView:
    """One agent's controller state inside the dispatcher's state vector (read and write).

    It stands for the agent's Python law: ``fields`` are the law's declared fields
    (:attr:`mjbench.laws.Law.fields`) and ``log()`` returns their present values computed as
    the law's own ``log()`` does. The states, by law kind:

    * thesis, sigma_mod, e_mod, friction_comp: ``xr`` (n,), ``zr``, ``z`` (m s), ``W_hat``
      (s, 1) (V), ``y_ref`` = C x_r (m); friction_comp also ``u_friction_v`` (V);
    * dob: the same, and ``d_hat_v``, ``u_dob_v`` (V) (its fields: z, x_r, z_r and those two);
    * super_twisting: the same, and ``s`` (V s), ``v_v``, ``u_st_v`` (V);
    * consensus: ``z`` (m s), ``r`` (m); learned: those and ``u_res_v`` (V);
    * lqr_centralized: ``z`` (N,) (m s, this agent's copies of every integrator).

    Other attributes (constants: ``W_max``, ``Gamma``, ``K1``, ``context``, settings, ...) are
    read from the thesis family's DistributedAdaptiveAgent, then from the law object.
    """

    def __init__(self, dispatcher: "FastNetworkDispatcher", k: int):
        self._dispatcher = weakref.proxy(dispatcher)
        self._k = k
        self._layout = dispatcher.params.layout.agents[k]
        self._kind = dispatcher.params.kinds[k]
        self._law = dispatcher._laws[k]
        self._agent = reference_agent(self._law)  # None for consensus, lqr_centralized
        self._C = self._agent.C[0] if self._agent is not None else None

    def _s(self) -> np.ndarray:
        return self._dispatcher.state

    def __getattr__(self, name):
        # constants (W_max, eps, Gamma, K1, P, n_states, context, settings, ...) are the law's
        if name.startswith("_"):
            raise AttributeError(name)
        if self._agent is not None and hasattr(self._agent, name):
            return getattr(self._agent, name)
        if self._law is not self._agent:
            return getattr(self._law, name)
        raise AttributeError(name)

    def _thesis_only(self, name: str) -> None:
        if self._kind not in AGENT_STATES:
            raise AttributeError(f"law {self.law_name!r} has no {name}")

    @property
    def law_name(self) -> str:
        from mjbench.laws.api import law_label

        return "thesis" if self._law is self._agent and self._agent is not None else law_label(self._law)

    @property
    def xr(self) -> np.ndarray:
        self._thesis_only("xr")
        L = self._layout
        return self._s()[L.xr : L.xr + L.n].copy()

    @xr.setter
    def xr(self, value) -> None:
        self._thesis_only("xr")
        L = self._layout
        self._s()[L.xr : L.xr + L.n] = np.asarray(value, dtype=float).reshape(L.n)

    @property
    def zr(self) -> float:
        self._thesis_only("zr")
        return float(self._s()[self._layout.zr])

    @zr.setter
    def zr(self, value: float) -> None:
        self._thesis_only("zr")
        self._s()[self._layout.zr] = float(value)

    @property
    def z(self):
        """z (m s); for lqr_centralized the (N,) copies of every agent's integrator."""
        L = self._layout
        if self._kind == LAW_KINDS["lqr_centralized"]:
            return self._s()[L.aux + 1 : L.aux + L.naux].copy()
        return float(self._s()[L.z])

    @z.setter
    def z(self, value) -> None:
        L = self._layout
        if self._kind == LAW_KINDS["lqr_centralized"]:
            self._s()[L.aux + 1 : L.aux + L.naux] = np.asarray(value, dtype=float).reshape(L.naux - 1)
        else:
            self._s()[L.z] = float(value)

    @property
    def r(self) -> float:
        """consensus: the target r_i of the latest tick (m)."""
        if self._kind not in (LAW_KINDS["consensus"], LAW_KINDS["learned"]):
            raise AttributeError(f"law {self.law_name!r} has no r")
        return float(self._s()[self._layout.aux + 1])

    @property
    def u_res_v(self) -> float:
        """learned: the residual voltage of the latest tick (V)."""
        if self._kind != LAW_KINDS["learned"]:
            raise AttributeError(f"law {self.law_name!r} has no u_res_v")
        return float(self._s()[self._layout.aux + 2])

    @property
    def u_friction_v(self) -> float:
        """friction_comp: the compensator's voltage of the latest tick (V)."""
        if self._kind != LAW_KINDS["friction_comp"]:
            raise AttributeError(f"law {self.law_name!r} has no u_friction_v")
        return float(self._s()[self._layout.aux])

    def _aux(self, kind: str, i: int, name: str) -> float:
        if self._kind != LAW_KINDS[kind]:
            raise AttributeError(f"law {self.law_name!r} has no {name}")
        return float(self._s()[self._layout.aux + i])

    @property
    def d_hat_v(self) -> float:
        """dob: the disturbance estimate d_hat after the latest tick (V)."""
        return self._aux("dob", 0, "d_hat_v")

    @property
    def u_dob_v(self) -> float:
        """dob: the compensation of the latest tick (V)."""
        return self._aux("dob", 1, "u_dob_v")

    @property
    def v_v(self) -> float:
        """super_twisting: the integral term v after the latest tick (V)."""
        return self._aux("super_twisting", 0, "v_v")

    @property
    def u_st_v(self) -> float:
        """super_twisting: the super-twisting voltage of the latest tick (V)."""
        return self._aux("super_twisting", 1, "u_st_v")

    @property
    def s(self) -> float:
        """super_twisting: the sliding variable of the latest tick (V s)."""
        return self._aux("super_twisting", 2, "s")

    @property
    def W_hat(self) -> np.ndarray:
        self._thesis_only("W_hat")
        L = self._layout
        return self._s()[L.w : L.w + L.s].reshape(L.s, 1).copy()

    @W_hat.setter
    def W_hat(self, value) -> None:
        self._thesis_only("W_hat")
        L = self._layout
        self._s()[L.w : L.w + L.s] = np.asarray(value, dtype=float).reshape(L.s)

    @property
    def y_ref(self) -> float:
        self._thesis_only("y_ref")
        return float(self._C @ self.xr)

    @property
    def fields(self):
        """The law's declared fields (the thesis law's for a bare DistributedAdaptiveAgent)."""
        if self._law is self._agent:
            from mjbench.laws.thesis import THESIS_FIELDS

            return THESIS_FIELDS
        return type(self._law).fields

    def log_block(self, span: np.ndarray, start: int, weight_norm: np.ndarray) -> dict:
        """:meth:`log` over many rows at once: ``span`` (T, k) holds state[start : start + k] per
        row (the kernel's full log rows), ``weight_norm`` (T,) the kernel's ||W|| column (the
        same sqrt(w . w) as ``np.linalg.norm``). Returns {field: (T,) or (T, width)} (views)."""
        L, kind = self._layout, self._kind
        col = lambda i: span[:, i - start]  # noqa: E731
        cut = lambda a, b: span[:, a - start : b - start]  # noqa: E731
        if kind == LAW_KINDS["consensus"]:
            return {"z": col(L.z), "r_m": col(L.aux + 1)}
        if kind == LAW_KINDS["learned"]:
            return {"z": col(L.z), "r_m": col(L.aux + 1), "u_res_v": col(L.aux + 2)}
        if kind == LAW_KINDS["lqr_centralized"]:
            return {"z_all": cut(L.aux + 1, L.aux + L.naux)}
        if kind == LAW_KINDS["dob"]:
            return {"z": col(L.z), "x_r": cut(L.xr, L.xr + L.n), "z_r": col(L.zr), "d_hat_v": col(L.aux),
                    "u_dob_v": col(L.aux + 1)}
        if kind == LAW_KINDS["super_twisting"]:
            return {"z": col(L.z), "x_r": cut(L.xr, L.xr + L.n), "z_r": col(L.zr), "s": col(L.aux + 2),
                    "v_v": col(L.aux), "u_st_v": col(L.aux + 1)}
        if kind == L1:
            q = L.n + 1
            return {"theta_hat": cut(L.w, L.w + L.s), "u_ad": col(L.aux + q + 1), "predictor_error": col(L.aux + q + 2),
                    "z": col(L.z), "x_r": cut(L.xr, L.xr + L.n), "z_r": col(L.zr)}
        values = {"W_hat": cut(L.w, L.w + L.s), "W_hat_norm": weight_norm,
                  "W_max": np.full(span.shape[0], float(self._agent.W_max)), "z": col(L.z), "x_r": cut(L.xr, L.xr + L.n),
                  "z_r": col(L.zr)}
        if kind in (LAW_KINDS["sigma_mod"], LAW_KINDS["e_mod"]):
            values.pop("W_max")
        if kind == LAW_KINDS["friction_comp"]:
            values["u_friction_v"] = col(L.aux)
        return values

    def log(self) -> dict:
        """The law's declared fields from the state, as the Python law's ``log()`` gives them."""
        kind = self._kind
        if kind == LAW_KINDS["consensus"]:  # ConsensusLaw.log
            return {"z": self.z, "r_m": self.r}
        if kind == LAW_KINDS["learned"]:  # LearnedPolicyLaw.log
            return {"z": self.z, "r_m": self.r, "u_res_v": self.u_res_v}
        if kind == LAW_KINDS["lqr_centralized"]:  # CentralizedLQRLaw.log
            return {"z_all": self.z}
        if kind == LAW_KINDS["dob"]:  # DisturbanceObserverLaw.log
            return {"z": self.z, "x_r": self.xr, "z_r": self.zr, "d_hat_v": self.d_hat_v, "u_dob_v": self.u_dob_v}
        if kind == LAW_KINDS["super_twisting"]:  # SuperTwistingLaw.log
            return {"z": self.z, "x_r": self.xr, "z_r": self.zr, "s": self.s, "v_v": self.v_v, "u_st_v": self.u_st_v}
        if kind == L1:  # L1AdaptiveLaw.log
            L, s = self._layout, self._s()
            q = L.n + 1
            return {"theta_hat": s[L.w : L.w + L.s].copy(), "u_ad": float(s[L.aux + q + 1]),
                    "predictor_error": float(s[L.aux + q + 2]), "z": self.z, "x_r": self.xr, "z_r": self.zr}
        W = self.W_hat  # ThesisLaw.log and its subclasses'
        values = {"W_hat": W[:, 0].copy(), "W_hat_norm": float(np.linalg.norm(W)), "W_max": self._agent.W_max,
                  "z": self.z, "x_r": self.xr, "z_r": self.zr}
        if kind in (LAW_KINDS["sigma_mod"], LAW_KINDS["e_mod"]):
            values.pop("W_max")
        if kind == LAW_KINDS["friction_comp"]:
            values["u_friction_v"] = self.u_friction_v
        return values


class KernelSafetyFilter:
    """The kernel's CBF safety filter (kernel.c ``safety_filter``) as the stepping core sees a
    :class:`~mjbench.safety.cbf.CbfSafetyFilter`: ``events`` (the ``safety_filter_active``
    events so far) and ``report()`` (metrics.json's ``safety_filter``), the same as the
    reference's.

    The kernel keeps the counters and each agent's open episode in the state, and one record
    per episode start in a ring of the state; reading ``events`` or ``report()`` drains the new
    records. A state set back (``mj_setState`` of an earlier userdata) drops the records after
    it. The report is built by the reference filter's own ``report()`` from the kernel's numbers.

    Args:
        params: the network's parameters (their ``safety_template``, ``filter_layout``).
        state: returns the live state vector (a run's userdata row or the dispatcher's buffer).
    """

    def __init__(self, params, state):
        self._params = params
        self._state = state
        self._template = params.safety_template
        self._layout = params.filter_layout
        self.names = self._template.names
        self.period_s = self._template.period_s
        self._records: list[tuple] = []  # (t, agent, constraint, change, previous episode's last active time)
        self._events: list = []

    @property
    def counter_index(self) -> int:
        """Where in the state vector the kernel counts the episode records it wrote."""
        return self._layout.off + 1

    def drain(self) -> None:
        """Read the kernel ring's new records into ``events`` (do it at least once a watch period:
        the ring holds :func:`mjbench.fast.layout.filter_capacity` records)."""
        self._drain()

    def _drain(self) -> np.ndarray:
        from mjbench.adverse.monitors import Event

        s = self._state()
        lay = self._layout
        written = int(s[self.counter_index])
        # the state set back (mj_setState, a fresh start): keep the records it still holds, the
        # newest of them checked against the ring (a different trajectory wrote different ones)
        kept = min(len(self._records), written)
        oldest = max(0, written - lay.capacity)
        while kept > oldest and not _same_record(self._ring(s, kept - 1), self._records[kept - 1]):
            kept -= 1
        del self._records[kept:]
        del self._events[kept:]
        if written - len(self._records) > lay.capacity:
            raise RuntimeError(
                f"the safety filter's kernel ring ({lay.capacity} episode records) overflowed between two reads: "
                "read the dispatcher's safety_filter.events more often"
            )
        T = self._template
        for j in range(len(self._records), written):
            record = self._ring(s, j)
            self._records.append(record)
            t, k, which, change, _ = record
            k, which = int(k), int(which)
            name = T._constraint_name(k, which)
            self._events.append(Event(round(t, 9), "safety_filter_active", self.names[k],
                                      f"{name} bound: the law's voltage changed by {change:.3f} V"))
        return s

    def _ring(self, s: np.ndarray, j: int) -> tuple:
        base = self._layout.ring + (j % self._layout.capacity) * FILTER_RECORD
        return tuple(float(v) for v in s[base : base + FILTER_RECORD])

    def reset(self) -> None:
        """Forget the records read (the dispatcher's ``start``: a fresh run)."""
        self._records.clear()
        self._events.clear()

    @property
    def events(self) -> list:
        """The ``safety_filter_active`` events so far (one per episode, in the order found)."""
        self._drain()
        return list(self._events)

    @property
    def active(self) -> list[bool]:
        """Whether the filter acted on each agent at the latest tick."""
        s = self._state()
        return [bool(s[self._layout.agent(k) + FA["active"]]) for k in range(len(self.names))]

    def reference(self):
        """A :class:`~mjbench.safety.cbf.CbfSafetyFilter` holding the kernel's counters, episodes and
        events (a copy of the template: the same settings and names)."""
        import copy

        from mjbench.safety.cbf import SafetyEpisode

        s = self._drain()
        lay, T = self._layout, self._template
        ref = copy.copy(T)
        n = len(self.names)
        slots = [s[lay.agent(k) : lay.agent(k) + FILTER_AGENT] for k in range(n)]
        ref.ticks = int(s[lay.off])
        ref.active_ticks = [int(a[FA["active_ticks"]]) for a in slots]
        ref.infeasible_ticks = [int(a[FA["infeasible"]]) for a in slots]
        ref.integral_v_s = [float(a[FA["integral"]]) for a in slots]
        ref.max_change_v = [float(a[FA["max_change"]]) for a in slots]
        ref.min_end_margin_m = [float(a[FA["min_end"]]) for a in slots]
        ref.min_spacing_m = [float(a[FA["min_spacing"]]) for a in slots]
        ref.active = [bool(a[FA["active"]]) for a in slots]
        ref.gaps_m = [float(v) for v in s[lay.gaps : lay.gaps + lay.npair]]
        ref.gap_rates_m_s = [float(v) for v in s[lay.rates : lay.rates + lay.npair]]
        # the episodes: each record opens one and closes the agent's previous one (CbfSafetyFilter._close)
        episodes, opened = [], [None] * n
        for t, k, which, _, previous in self._records:
            k, which = int(k), int(which)
            if opened[k] is not None:
                start, name = opened[k]
                episodes.append(SafetyEpisode(self.names[k], round(start, 9), round(previous + self.period_s, 9), name))
            opened[k] = (t, T._constraint_name(k, which))
        ref.episodes = episodes
        ref._open = [None if opened[k] is None or not slots[k][FA["open"]]
                     else [opened[k][0], float(slots[k][FA["last"]]), opened[k][1]] for k in range(n)]
        ref.events = list(self._events)
        return ref

    def all_episodes(self) -> list:
        return self.reference().all_episodes()

    def report(self) -> dict:
        """What the filter did (:meth:`mjbench.safety.cbf.CbfSafetyFilter.report`)."""
        return self.reference().report()


def _same_record(a: tuple, b: tuple) -> bool:
    return all(x == y or (x != x and y != y) for x, y in zip(a, b))  # NaN (no previous episode) equals NaN


class FastNetworkDispatcher(_CallbackProto):
    """The compiled ``mjcb_control`` driving every agent (see the module docstring).

    Args:
        scenario, plant, graph, agents, adaptation: as for
            :class:`~mjbench.sim.dispatcher.NetworkDispatcher`: ``agents`` are set-up laws the
            kernel implements (:func:`mjbench.fast.laws.kernel_agents`) or bare
            DistributedAdaptiveAgents (the thesis law on ``adaptation``). The laws' numbers
            and present states are copied; the law objects are not advanced.
        on_tick_every: ticks between ``on_tick`` calls (default: the record interval).

    Raises:
        ValueError: a controller the kernel does not implement (another law, a custom basis,
            > 7 states).
        RuntimeError: more than 16 dispatchers alive at once.

    (Without a C compiler, importing this module already raises
    :class:`~mjbench.fast.build.FastPathUnavailable`.)
    """

    _flags_ = _CallbackProto._flags_
    _restype_ = _CallbackProto._restype_
    _argtypes_ = _CallbackProto._argtypes_

    def __new__(cls, scenario, plant, graph, agents, adaptation, *, on_tick_every: int | None = None):
        lib = load_kernel()
        slot = _acquire_slot(lib)
        try:
            self = super().__new__(cls, function_address(lib, f"mjb_control_{slot}"))
        except BaseException:
            _release_slot(lib, slot)
            raise
        self._slot = slot
        self._lib = lib
        weakref.finalize(self, _release_slot, lib, slot)
        return self

    def __init__(self, scenario, plant, graph, agents, adaptation, *, on_tick_every: int | None = None):
        self.plant = plant
        self.graph = graph
        self.names = tuple(graph.names)
        self._laws = [agents[name] for name in self.names]
        # the DistributedAdaptiveAgent of each thesis-family law (None for the others)
        self._reference_agents = [reference_agent(law) for law in self._laws]
        self.adaptation = adaptation if adaptation is not None else AdaptationSchedule("off")
        self.period_s = scenario.control.period_s
        self.voltage_limit_v = scenario.platform.motor.voltage_limit_v
        self.actuators = np.array([plant.cart(name).actuator for name in self.names])
        index = {name: k for k, name in enumerate(self.names)}
        self.in_neighbours = [tuple(index[j] for j in graph.in_neighbours(name)) for name in self.names]
        self.in_weights = [tuple(graph.in_weights(name)) for name in self.names]
        self.params = NetworkParams(scenario, plant, graph, self._laws, self.adaptation, self._lib.mjb_maxq())
        self.leader_gains = [1 if kind == LAW_KINDS["lqr_centralized"] else graph.leader_gain(name)
                             for kind, name in zip(self.params.kinds, self.names)]
        # the kernel's safety filter, read from the state (None for safety.filter.kind: none)
        self.safety_filter = (KernelSafetyFilter(self.params, lambda: self.state)
                              if self.params.safety_template is not None else None)
        self.faults = None  # the fault events so far, as the reference's FaultInjector has them
        if scenario.faults:
            from mjbench.fast.faults import FaultEventsSoFar

            self.faults = FaultEventsSoFar(self.params.fault_tables.events, lambda: self.last_tick)
        self.state_size = self.params.layout.size
        self._weight_slices = tuple((a.w, a.w + a.s) if kind in AGENT_STATES else None
                                    for a, kind in zip(self.params.layout.agents, self.params.kinds))
        self._magic = self._lib.mjb_magic()
        self._instance = InstanceStruct()
        self._instance.net = self.params.address
        self._instance.log = None
        self._instance.log_rows = 0
        self._instance.log_every = 1
        self._external = np.zeros(self.state_size)
        self._external[self.params.layout.tick] = -1.0
        self._data = None  # the MjData whose userdata holds the state, if any
        self._log: np.ndarray | None = None
        self._log_every = 1
        self.on_tick_every = scenario.record_every if on_tick_every is None else max(1, int(on_tick_every))
        self._on_tick = None
        self._hook = None
        self.hook_error: BaseException | None = None
        self.interrupted = False  # a Ctrl-C reached the on_tick hook (see ``on_tick``)
        self.agents = [AgentStateView(self, k) for k in range(len(self.names))]
        self.law_name = self.agents[0].law_name if self.agents else ""
        self._bind(None)

    # --- where the state lives -----------------------------------------------------

    def _bind(self, data) -> None:
        if data is not None and data.userdata.size >= self.state_size:
            self._data = data
            self._lib.mjb_slot_set(self._slot, ctypes.addressof(self._instance), None)
        else:
            self._data = None
            self._lib.mjb_slot_set(self._slot, ctypes.addressof(self._instance), self._external.ctypes.data)

    @property
    def state(self) -> np.ndarray:
        """The live controller state vector (a view; layout: :mod:`mjbench.fast.layout`)."""
        if self._data is not None:
            return self._data.userdata[: self.state_size]
        return self._external

    @property
    def state_in_userdata(self) -> bool:
        return self._data is not None

    def start(self, data) -> None:
        """A fresh run from ``data``; call after the plant's reset, before stepping."""
        fresh = self.params.initial_state(self._laws, data, self._magic, self._slot)
        self._bind(data)
        self.state[:] = fresh
        self.hook_error = None
        if self.safety_filter is not None:
            self.safety_filter.reset()

    # --- the reference dispatcher's interface --------------------------------------

    def __call__(self, model, data) -> None:
        """Tick from Python (``mujoco.set_mjcb_control(lambda m, d: dispatcher(m, d))``)."""
        ticked = self._lib.mjb_slot_call(self._slot, model._address, data._address)
        if ticked and self._on_tick is not None and self.last_tick % self.on_tick_every == 0:
            self._on_tick(self)

    @contextlib.contextmanager
    def installed(self):
        """Install this dispatcher's C callback as ``mjcb_control`` for the block."""
        from mjbench.sim.callbacks import control_callback

        with control_callback(self):
            yield self

    @property
    def last_tick(self) -> int:
        return int(self.state[self.params.layout.tick])

    @property
    def leader_output_m(self) -> float:
        """The leader's y0 now (after the latest tick's advance)."""
        return float(self.state[self.params.layout.y0])

    @property
    def latest(self) -> TickRecord:
        """What the latest tick saw and did (built from the state on each access)."""
        L = self.params.layout
        s = self.state
        if s[L.tick] < 0:
            return TickRecord()
        N = len(self.names)
        record = s[L.rec_time : L.ref + N].copy()  # rec_time, rec_y0, rec_cmd, rec_adapt, msg, volt, ucmd, ref
        measurements = tuple(s[a.meas : a.meas + a.n].copy() for a in L.agents)
        extra = {"commanded_voltages_v": record[4 + 2 * N : 4 + 3 * N]} if _HAS_COMMANDED else {}
        if _HAS_MESSAGES:
            extra["messages"] = record[4 : 4 + N]
        return TickRecord(
            float(record[0]), measurements, record[4 + 3 * N : 4 + 4 * N], float(record[1]), float(record[2]),
            record[4 + N : 4 + 2 * N], bool(record[3]), **extra,
        )

    def commanded_voltages(self) -> np.ndarray:
        """The voltages the laws asked for at the latest tick (V, shape (N,)): a view of the state,
        cheaper than building ``latest``."""
        L = self.params.layout
        return self.state[L.ucmd : L.ucmd + len(self.names)]

    def native_watch(self, faults_forwarded: int, filter_forwarded: int):
        """The addresses ``mjb_step_watched`` reads (:class:`mjbench.stepping.protocols.NativeWatch`),
        or None while a Python ``on_tick`` hook is set (it needs the bindings' error handling)."""
        from mjbench.sim.dispatcher import NativeWatch

        if self._on_tick is not None:
            return None
        L = self.params.layout
        base, size = self.state.ctypes.data, self.state.itemsize
        stop_tick = float(self.faults.due_tick(faults_forwarded)) if self.faults is not None else -1.0
        ring = base + self.safety_filter.counter_index * size if self.safety_filter is not None else 0
        return NativeWatch(tick=base + L.tick * size, stop_tick=stop_tick, commanded=base + L.ucmd * size,
                           n=len(self.names), ring_written=ring, ring_seen=float(filter_forwarded))

    def weight_norms(self) -> np.ndarray:
        """||What_i|| (Frobenius) of every agent whose law has adaptive weights (the thesis family),
        NaN otherwise, shape (N,): sqrt(w . w), as np.linalg.norm computes it."""
        s = self.state
        out = np.full(len(self._weight_slices), math.nan)
        for k, cut in enumerate(self._weight_slices):
            if cut is not None:
                w = s[cut[0] : cut[1]]
                out[k] = math.sqrt(w.dot(w))
        return out

    # --- the Python hook -----------------------------------------------------------

    @property
    def on_tick(self):
        return self._on_tick

    @on_tick.setter
    def on_tick(self, hook) -> None:
        self._on_tick = hook
        if hook is None:
            self._hook = None
            self._lib.mjb_slot_set_hook(self._slot, None, 1, None)
            return
        ref = weakref.ref(self)
        lib, slot = self._lib, self._slot

        def trampoline() -> int:
            me = ref()
            if me is None or me._on_tick is None:
                return 0
            try:
                me._on_tick(me)
                return 0
            except KeyboardInterrupt:
                # the kernel calls PyErr_SetInterrupt, which goes through the SIGINT handler and so
                # is lost where SIGINT is ignored (worker processes): the runner also checks this flag
                me.interrupted = True
                return 2
            except BaseException as error:  # noqa: BLE001 - reported through mujoco.FatalError
                me.hook_error = error
                message = f"mjbench: on_tick hook raised {type(error).__name__}: {error}"
                lib.mjb_slot_set_error(slot, message.encode("utf-8", "replace")[:500])
                return 1

        self._hook = _HookProto(trampoline)
        self._lib.mjb_slot_set_hook(
            self._slot, ctypes.cast(self._hook, ctypes.c_void_p).value, self.on_tick_every, _interrupt_address()
        )

    def __setattr__(self, name, value):
        super().__setattr__(name, value)
        if name == "on_tick_every" and getattr(self, "_hook", None) is not None:
            self.on_tick = self._on_tick  # re-register with the new interval

    # --- C-side logging ------------------------------------------------------------

    def attach_log(self, n_rows: int, every: int, *, full: bool = False) -> np.ndarray:
        """Log the recorder's signals every ``every`` ticks into ``n_rows`` rows (row = tick // every).

        ``full``: each row also holds the agents' states and the latest tick's record (a span of
        the state vector) and MuJoCo's qpos, qvel, act, ctrl and qacc_warmstart: everything the
        run log writes (:meth:`records`)."""
        every = max(1, int(every))
        L = self.params.layout
        N = len(self.names)
        columns = log_columns(N)
        self._span = (L.agents[0].xr if L.agents else L.rec_time, L.ufilt + N) if full else None
        if full:
            m = self.plant.model
            columns += (self._span[1] - self._span[0]) + 1 + m.nq + 2 * m.nv + m.na + m.nu
        self._log = np.full((max(0, int(n_rows)), columns), np.nan)
        self._log_every = every
        self._instance.log = self._log.ctypes.data if self._log.size else None
        self._instance.log_rows = self._log.shape[0]
        self._instance.log_every = every
        self._instance.log_cols = self._log.shape[1]
        self._instance.span_start = self._span[0] if full else 0
        self._instance.span_len = (self._span[1] - self._span[0]) if full else 0
        return self._log

    def detach_log(self) -> None:
        self._instance.log = None
        self._instance.log_rows = 0
        self._instance.span_len = 0
        self._log = None

    def _logged_rows(self) -> int:
        tick = self.last_tick
        return 0 if tick < 0 else min(self._log.shape[0], tick // self._log_every + 1)

    def log_series(self) -> TimeSeries:
        """The logged rows so far as a TimeSeries (the fields of :class:`~mjbench.sim.recorder.Recorder`)."""
        if self._log is None:
            raise RuntimeError("no log attached: call attach_log(n_rows, every) before stepping")
        return series_from_log(self._log[: self._logged_rows()], self.names, self.law_name)

    def record_store(self, n_ticks: int, every: int, data, *, full: bool):
        """The kernel's own log as this run's record store, every ``every`` ticks (rows for
        ``n_ticks`` ticks): :class:`KernelRecords` with ``full`` (what the run log writes), else
        the recorder's signals only (``count``, ``series()``). ``data``: unused (the kernel
        writes the rows from the MjData it is called with)."""
        self.attach_log(n_ticks // every + 1, every, full=full)
        return self.records() if full else KernelSeries(self)

    def records(self) -> "KernelRecords":
        """The full log as a record store (:mod:`mjbench.sim.recorder`); needs ``attach_log(..., full=True)``."""
        if self._log is None or getattr(self, "_span", None) is None:
            raise RuntimeError("no full log attached: call attach_log(n_rows, every, full=True) before stepping")
        return KernelRecords(self)


class KernelSeries:
    """The kernel's log of the recorder's signals as a record store without blocks (a run with no sinks)."""

    def __init__(self, dispatcher: FastNetworkDispatcher):
        self._dispatcher = dispatcher

    @property
    def count(self) -> int:
        return self._dispatcher._logged_rows()

    def series(self) -> TimeSeries:
        return self._dispatcher.log_series()

    def block(self, start: int, stop: int) -> RecordBlock:
        raise RuntimeError("this record store keeps the signals only: ask record_store(..., full=True) for blocks")


class KernelRecords:
    """The kernel's full log rows as a record store (``count``, ``block``, ``series``; see
    :mod:`mjbench.sim.recorder`): the same values the Python :class:`~mjbench.sim.recorder.Recorder`
    records (tested), written by the C callback."""

    def __init__(self, dispatcher: FastNetworkDispatcher):
        self._dispatcher = dispatcher
        self.names = dispatcher.names
        L = dispatcher.params.layout
        N = len(self.names)
        self._N = N
        self._start, stop = dispatcher._span
        base = log_columns(N)
        self._base = base
        m = dispatcher.plant.model
        self._physics = base + (stop - self._start)  # time qpos qvel act qacc_warmstart ctrl (mj_getState's order)
        self._model = m
        self._ucmd = base + (L.ucmd - self._start)
        self._ufilt = base + (L.ufilt - self._start)
        self._meas = [(base + a.meas - self._start, base + a.meas - self._start + a.n) for a in L.agents]

    @property
    def count(self) -> int:
        return self._dispatcher._logged_rows()

    def series(self) -> TimeSeries:
        """The rows so far as a TimeSeries, with the laws' declared fields (as the Recorder keeps them)."""
        import dataclasses

        from mjbench.sim.recorder import field_widths

        series = self._dispatcher.log_series()
        count = series.time_s.size
        block = self.block(0, count)
        views = self._dispatcher.agents
        fields, units = {}, {}
        for name, view, values, widths in zip(self.names, views, block.fields, field_widths(views, self._N)):
            for f in view.fields:
                key = f"{name}/{f.name}"
                width = widths[f.name]
                shape = (count,) if width == 1 else (count, width)
                value = values.get(f.name)
                fields[key] = np.full(shape, np.nan) if value is None else np.array(value, dtype=float).reshape(shape)
                units[key] = f.unit
        return dataclasses.replace(series, fields=fields, field_units=units)

    def block(self, start: int, stop: int) -> RecordBlock:
        rows = self._dispatcher._log[start:stop]
        N, base = self._N, self._base
        cols = lambda b: rows[:, 4 + b * N : 4 + (b + 1) * N]  # noqa: E731
        span = rows[:, base:]
        weight_norm = cols(4)
        fields = tuple(view.log_block(span, self._start, weight_norm[:, k]) for k, view in enumerate(self._dispatcher.agents))
        m = self._model
        return RecordBlock(
            rows[:, 0], rows[:, 1], rows[:, 2], rows[:, 3] != 0.0, cols(0), cols(1), cols(2), cols(3),
            rows[:, self._ucmd : self._ucmd + N], weight_norm, tuple(rows[:, a:b] for a, b in self._meas), fields,
            rows[:, self._physics : self._physics + 1 + m.nq + 2 * m.nv + m.na + m.nu], m.nq, m.nv, m.na,
            rows[:, self._ufilt : self._ufilt + N] if self._dispatcher.safety_filter is not None else None,
        )


def series_from_log(rows: np.ndarray, names: tuple[str, ...], law: str = "thesis") -> TimeSeries:
    """A TimeSeries from log rows (layout: :func:`mjbench.fast.layout.log_columns`); ``law``: the
    law's registry name."""
    N = len(names)
    block = lambda b: rows[:, 4 + b * N : 4 + (b + 1) * N].copy()  # noqa: E731
    return TimeSeries(
        time_s=rows[:, 0].copy(),
        agents=tuple(names),
        output_m=block(0),
        reference_output_m=block(1),
        leader_output_m=rows[:, 1].copy(),
        command_m=rows[:, 2].copy(),
        angle_rad=block(2),
        voltage_v=block(3),
        weight_norm=block(4),
        adaptation_on=rows[:, 3].astype(bool),
        law=law,
    )


def plant_with_userdata(plant, size: int):
    """The same plant recompiled with ``nuserdata = size`` (room for the controller state).

    Physics, indices and the ``initial`` keyframe are unchanged: userdata is never read by
    MuJoCo. The plant's spec is copied, not modified.
    """
    from mjbench.platform.builder import Plant

    spec = plant.spec.copy() if hasattr(plant.spec, "copy") else plant.spec
    spec.nuserdata = int(size)
    model = spec.compile()
    return Plant(model=model, spec=spec, carts=plant.carts, stop_geoms=plant.stop_geoms)
