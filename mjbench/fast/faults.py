"""The scenario's faults for the compiled controller (``mjbFault`` / ``mjbLink`` in kernel.c).

A port of :class:`mjbench.adverse.faults.FaultInjector`, kept to its arithmetic and order:

* every fault's parameters become one read-only ``FaultStruct``; its mutable state (random
  numbers used, held reading, last reading) lives in the controller's state vector, so
  ``mj_getState`` / ``mj_setState`` and the rows of ``mujoco.batch`` carry it;
* every directed link with faults becomes one ``LinkStruct`` whose state holds the last
  message delivered and, for a delayed link, the ring buffer of its history;
* the random numbers are drawn here, before the run, from the same generators the reference
  uses (one per fault, spawned from the scenario seed): a fault draws once per tick while it
  is active, and a generator's n scalar draws equal one draw of size n (checked in the tests),
  so the kernel consumes exactly the reference's sequence. They are drawn for the scenario's
  ``duration``; past it a noise fault adds 0 and a loss or dropout never happens;
* the fault events (``fault_start`` / ``fault_end``) follow from the fault windows and the
  tick times alone, so they are computed here, exactly as ``FaultInjector.begin_tick``
  records them, and :class:`FaultEventsSoFar` gives those up to the latest tick.
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from mjbench.adverse.faults import LEADER, FaultEvent, _target, delay_steps
from mjbench.adverse.kinds import FAULT_KIND, FAULT_KINDS

_i, _d, _p, _ll = ctypes.c_int, ctypes.c_double, ctypes.c_void_p, ctypes.c_longlong

KINDS = {kind.name: kind.id for kind in FAULT_KINDS}  # kernel.c's F_* enum (tests/test_fault_kinds.py)
FAULT_STATE = 5  # draws used, held, has held, last, has last


class FaultStruct(ctypes.Structure):
    _fields_ = [
        ("kind", _i), ("target", _i), ("start", _d), ("end", _d), ("a", _d), ("has_value", _i),
        ("delay_steps", _i), ("draws", _p), ("ndraws", _ll), ("off", _i),
    ]


class LinkStruct(ctypes.Structure):
    _fields_ = [("sender", _i), ("hist_len", _i), ("off", _i), ("nfault", _i), ("faults", _p)]


def _parameter(fault) -> float:
    """``mjbFault.a``: the table's ``kernel_value`` of the kind (a given ``value_m`` for a false reference)."""
    if fault.kind == "false_reference" and fault.value_m is not None:
        return fault.value_m
    field = FAULT_KIND[fault.kind].kernel_value
    return getattr(fault, field) if field is not None else 0.0


def active_ticks(fault, n_ticks: int, period_s: float) -> np.ndarray:
    """Which of the ticks 0 .. n_ticks - 1 the fault is active at (``_Timed.active`` at t = k T)."""
    t = np.arange(n_ticks) * period_s  # the dispatcher's t = tick * period_s, the same products
    on = t >= fault.start_s - 1e-12
    if fault.end_s is not None:
        on &= t < fault.end_s - 1e-12
    return on


@dataclass
class FaultTables:
    """Everything the kernel needs of the faults, plus the arrays the structs point into."""

    faults: object              # FaultStruct array (or None)
    links: object               # LinkStruct array (or None)
    in_link: list[list[int]]    # per agent, per in-neighbour: link slot or -1
    leader_link: list[int]      # per agent: link slot of leader -> agent or -1
    state_size: int             # doubles the faults add to the state vector
    events: list[tuple[int, FaultEvent]]  # (tick, event), in the order begin_tick appends them
    keep: list


def fault_tables(scenario, names, in_neighbours, channel_index, period_s: float, state_offset: int) -> FaultTables:
    """Build the tables of :mod:`kernel.c` for ``scenario.faults`` (state from ``state_offset``)."""
    faults = tuple(scenario.faults)
    index = {name: k for k, name in enumerate(names)}
    n_ticks = int(round(scenario.duration / scenario.physics.timestep_s)) // scenario.control_substeps + 2
    streams = np.random.SeedSequence(scenario.seed).spawn(len(faults))
    keep: list = []
    offset = state_offset
    fault_array = (FaultStruct * max(1, len(faults)))()
    link_keys: list[tuple[str, str]] = []
    link_faults: dict[tuple[str, str], list[int]] = {}
    longest: dict[tuple[str, str], int] = {}
    events: list[tuple[int, FaultEvent]] = []
    for k, fault in enumerate(faults):
        f = fault_array[k]
        f.kind = KINDS[fault.kind]
        f.start = fault.start_s
        f.end = float("inf") if fault.end_s is None else fault.end_s
        f.a = float(_parameter(fault))
        f.has_value = int(fault.kind == "false_reference" and fault.value_m is not None)
        f.off = offset
        offset += FAULT_STATE
        on = active_ticks(fault, n_ticks, period_s)
        rng = np.random.default_rng(streams[k])
        spec = FAULT_KIND[fault.kind]
        draws = None
        if spec.draws == "normal":
            draws = rng.normal(0.0, getattr(fault, spec.kernel_value), size=int(on.sum()))
        elif spec.draws == "uniform":
            draws = rng.random(size=int(on.sum()))
        if draws is not None:
            draws = np.ascontiguousarray(draws)
            keep.append(draws)
            f.draws, f.ndraws = (draws.ctypes.data if draws.size else None), draws.size
        if spec.target == "sensor":
            f.target = channel_index[fault.agent][fault.channel]
        elif spec.target in ("actuator", "message"):
            f.target = index[fault.agent]
        else:
            key = (fault.sender, fault.receiver)
            if key not in link_faults:
                link_keys.append(key)
                link_faults[key] = []
            link_faults[key].append(k)
            f.target = link_keys.index(key)
            if fault.kind == "link_delay":
                steps = delay_steps(fault, period_s)
                f.delay_steps = steps
                longest[key] = max(steps, longest.get(key, 0))
        # begin_tick: an event at every change of active, the first tick compared with "inactive"
        changes = np.nonzero(np.diff(np.concatenate(([False], on))))[0]
        for tick in changes:
            kind = "fault_start" if on[tick] else "fault_end"
            events.append((int(tick), FaultEvent(float(tick) * period_s, kind, fault.kind, _target(fault))))
    events.sort(key=lambda item: item[0])  # stable: faults in scenario order within a tick
    link_array = (LinkStruct * max(1, len(link_keys)))()
    for slot, key in enumerate(link_keys):
        link = link_array[slot]
        sender, _ = key
        link.sender = -1 if sender == LEADER else index[sender]
        link.hist_len = longest[key] + 1 if key in longest else 0
        link.off = offset
        offset += 2 + link.hist_len
        ids = np.ascontiguousarray(np.array(link_faults[key], dtype=np.intc))
        keep.append(ids)
        link.nfault, link.faults = len(ids), ids.ctypes.data
    slot_of = {key: slot for slot, key in enumerate(link_keys)}
    in_link = [[slot_of.get((names[j], name), -1) for j in in_neighbours[k]] for k, name in enumerate(names)]
    leader_link = [slot_of.get((LEADER, name), -1) for name in names]
    return FaultTables(fault_array if faults else None, link_array if link_keys else None, in_link, leader_link,
                       offset - state_offset, events, keep)


class UnknownFaultKind(ValueError):
    """A fault kind the compiled kernel does not implement (it would do nothing in a fast run)."""


def check_fault_kinds(lib, tables: FaultTables, faults) -> None:
    """Ask the kernel (``mjb_check_faults``) whether it implements every fault's kind; raise
    :class:`UnknownFaultKind` naming the first it does not."""
    n = len(faults)
    if not n or tables.faults is None:
        return
    k = lib.mjb_check_faults(ctypes.addressof(tables.faults), n)
    if k >= 0:
        kind = tables.faults[k].kind
        raise UnknownFaultKind(
            f"fault {k} ({faults[k].kind!r}, kernel id {kind}): the compiled controller (kernel.c) does not "
            "implement this kind; add it to kernel.c's F_ enum and its switches, or use "
            "controller.implementation: reference"
        )


class FaultEventsSoFar:
    """``dispatcher.faults`` of the compiled controller: ``events`` are the fault events of the
    ticks run so far (the reference's ``FaultInjector.events``)."""

    def __init__(self, events: list[tuple[int, FaultEvent]], last_tick):
        self._events = events
        self._ticks = np.array([tick for tick, _ in events], dtype=np.int64)
        self._last_tick = last_tick  # a callable

    def due_tick(self, seen: int) -> int:
        """The tick at which the event after the first ``seen`` is due (-1: no more events)."""
        return int(self._ticks[seen]) if seen < self._ticks.size else -1

    @property
    def events(self) -> list[FaultEvent]:
        count = int(np.searchsorted(self._ticks, self._last_tick(), side="right"))
        return [event for _, event in self._events[:count]]
