"""Watch a run for what makes its numbers untrustworthy, and say so as events.

Checked every ``safety.check_period_s`` of simulation time (default 10 ms):

* ``pendulum_limit``: |theta_i| beyond ``safety.pendulum_limit_rad`` (default 20 deg, Quanser's
  safety limit: :data:`mjbench.adverse.kinds.PENDULUM_LIMIT_DEG`); an event when it first
  happens and ``pendulum_limit_cleared`` when it returns;
* ``stop_contact`` / ``cart_contact``: a cart touching an end stop or another cart (first
  contact, and ``..._cleared`` when it ends; not every step; the rule: :class:`ContactRule`,
  shared with the run log);
* ``voltage_saturation``: |u_i| at the DAC limit for longer than ``safety.saturation_duration_s``;
* ``nonfinite``: NaN or inf in the state (always stops the run);
* ``mujoco_warning``: a MuJoCo warning counter (``data.warning``) that increased, e.g. an
  unstable simulation (``mjWARN_BADQACC``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, asdict

import mujoco
import numpy as np


@dataclass(frozen=True)
class Event:
    """Something that happened at ``time_s`` to ``agent`` (or ``""`` for the whole plant)."""

    time_s: float
    kind: str
    agent: str = ""
    detail: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


class ContactRule:
    """Which contacts are events, and what they say: the one home of the rule for the run
    monitor (from ``data.contact``) and the run log (:class:`mjbench.io.mcap_log.McapSink`,
    from the logged rows' contacts).

    A contact between two carts' bodies is ``cart_contact`` of ``"a+b"`` (names sorted); one
    between a cart and an end stop is ``stop_contact`` of that cart; any other is none."""

    def __init__(self, plant, names):
        carts = [plant.cart(name) for name in names]
        self.cart_of_geom = {c.cart_geom: name for name, c in zip(names, carts)}
        self.stop_geoms = set(int(g) for g in plant.stop_geoms)
        self.stop_side = {int(plant.stop_geoms[0]): "left", int(plant.stop_geoms[-1]): "right"}

    def classify(self, pairs) -> dict[tuple[str, str], str]:
        """``{(kind, who): detail}`` of the contacts between the geom ``pairs`` [(g1, g2), ...]."""
        cart_of_geom, stops, side = self.cart_of_geom, self.stop_geoms, self.stop_side
        found: dict[tuple[str, str], str] = {}
        for g1, g2 in pairs:
            a, b = cart_of_geom.get(g1), cart_of_geom.get(g2)
            if a and b:
                found.setdefault(("cart_contact", "+".join(sorted((a, b)))), f"carts {a} and {b} touch")
            elif a and g2 in stops:
                found.setdefault(("stop_contact", a), f"{a} touches the {side[g2]} stop")
            elif b and g1 in stops:
                found.setdefault(("stop_contact", b), f"{b} touches the {side[g1]} stop")
        return found


class Onsets:
    """Conditions with a start and an end (a contact, a pendulum past its limit), by key
    ``(kind, who)``: an event when one starts and a ``<kind>_cleared`` when it ends."""

    def __init__(self):
        self.active: dict[tuple[str, str], float] = {}  # key -> since when

    def update(self, t: float, now) -> tuple[list, list]:
        """The keys of ``now`` that were not active (now active since ``t``) and the
        ``(key, since)`` of the active ones not in ``now`` (no longer active)."""
        started = [key for key in now if key not in self.active]
        for key in started:
            self.active[key] = t
        ended = [(key, self.active.pop(key)) for key in [key for key in self.active if key not in now]]
        return started, ended

    def start(self, key, t: float) -> bool:
        """Mark ``key`` active from ``t``; False if it already was."""
        if key in self.active:
            return False
        self.active[key] = t
        return True

    def end(self, key) -> bool:
        """Mark ``key`` inactive; False if it was not active."""
        return self.active.pop(key, None) is not None

    def __bool__(self) -> bool:
        return bool(self.active)


class RunMonitor:
    """Detects the events above; ``check`` returns the new ones."""

    def __init__(self, plant, names, safety, voltage_limit_v: float, kernel=None):
        self.safety = safety
        self.kernel = kernel  # the compiled kernel (mjbench.fast.build.load_kernel()) for the quick look, or None
        self.names = tuple(names)
        carts = [plant.cart(n) for n in self.names]
        self.hinges = [(n, c.hinge_qpos) for n, c in zip(self.names, carts) if c.hinge_qpos is not None]
        self.hinge_qpos = np.array([q for _, q in self.hinges], dtype=int)
        self.actuators = np.array([c.actuator for c in carts])
        self.contact_rule = ContactRule(plant, self.names)
        self.voltage_limit_v = voltage_limit_v
        self.past_limit: set[str] = set()
        self.contact_onsets = Onsets()
        self.saturated_since: dict[str, float] = {}
        self.saturation_reported: set[str] = set()
        self.warnings_seen: np.ndarray | None = None
        self._warning_total = 0
        self._model_address = plant.model._address

    def _bind(self, data) -> None:
        """Keep views of ``data``'s arrays (creating them costs more than the checks themselves)
        and, given the compiled kernel, its quick look (:meth:`_scan`)."""
        import ctypes

        self._data = data
        self._qpos, self._qvel, self._act, self._ctrl = data.qpos, data.qvel, data.act, data.ctrl
        self._warnings = data.warning.number
        self._hinge_list = [(name, int(q)) for name, q in self.hinges]
        self._actuator_list = [int(a) for a in self.actuators]
        self._scan = None
        lib = self.kernel
        if lib is None or not hasattr(data, "_address"):  # no kernel, or not an MjData (a batch view): numpy
            return
        self._hinge_c = np.array([q for _, q in self._hinge_list], dtype=np.int32)
        self._actuator_c = np.array(self._actuator_list, dtype=np.int32)
        self._total_c = ctypes.c_longlong(0)
        model_address = self._model_address
        limit = float(self.safety.pendulum_limit_rad)
        threshold = float(self.voltage_limit_v * (1 - 1e-9))
        arguments = (model_address, data._address, self._hinge_c.ctypes.data, len(self._hinge_c), limit,
                     self._actuator_c.ctypes.data, len(self._actuator_c), threshold, ctypes.addressof(self._total_c))
        scan = lib.mjb_monitor_scan
        self._scan = lambda: scan(*arguments)
        self._native = arguments[2:8]

    def native_scan(self, data) -> tuple | None:
        """The quick look's arguments for the kernel's stepping loop (``mjb_step_watched``: hinge
        and actuator index arrays, their counts, the angle limit and the saturation threshold)
        and the warning total seen, while nothing is in progress; None while a pendulum is past
        its limit, a contact or a saturation is open, or without the kernel: then every watch
        period needs :meth:`check`."""
        if getattr(self, "_data", None) is not data:
            self._bind(data)
        if self._scan is None or self.past_limit or self.contact_onsets or self.saturated_since:
            return None
        return self._native, self._warning_total

    def check(self, t: float, data) -> list[Event]:
        """The events new at time ``t`` [s]. The usual case (nothing changed) is one call of the
        kernel's ``mjb_monitor_scan`` (or three sums and a few scalar reads without it); the
        per-agent work runs only when an angle, a voltage, a contact or a counter asks for it."""
        if getattr(self, "_data", None) is not data:
            self._bind(data)
        if self._scan is not None:
            bits = self._scan()
            if not (bits or self.past_limit or self.contact_onsets or self.saturated_since
                    or self._total_c.value != self._warning_total):
                return []
        qpos, ctrl = self._qpos, self._ctrl
        # a NaN or inf anywhere makes the sum non-finite (finite states never overflow a double)
        if not math.isfinite(qpos.sum() + self._qvel.sum() + self._act.sum()):
            if not (np.isfinite(qpos).all() and np.isfinite(self._qvel).all() and np.isfinite(self._act).all()):
                return [Event(t, "nonfinite", "", "non-finite plant state (NaN or inf)")]
        events: list[Event] = []
        limit = self.safety.pendulum_limit_rad
        if self.past_limit or any(abs(qpos[q]) > limit for _, q in self._hinge_list):
            for name, q in self._hinge_list:
                angle = float(qpos[q])
                if abs(angle) > limit and name not in self.past_limit:
                    self.past_limit.add(name)
                    events.append(Event(t, "pendulum_limit", name, f"|theta| = {abs(angle):.3f} rad > {limit:.3f}"))
                elif abs(angle) <= limit and name in self.past_limit:
                    self.past_limit.discard(name)
                    events.append(Event(t, "pendulum_limit_cleared", name))
        if data.ncon or self.contact_onsets:
            events.extend(self._contacts(t, data))
        threshold = self.voltage_limit_v * (1 - 1e-9)
        if self.saturated_since or any(abs(ctrl[a]) >= threshold for a in self._actuator_list):
            for name, a in zip(self.names, self._actuator_list):
                u = float(ctrl[a])
                if abs(u) >= threshold:
                    since = self.saturated_since.setdefault(name, t)
                    if t - since >= self.safety.saturation_duration_s and name not in self.saturation_reported:
                        self.saturation_reported.add(name)
                        events.append(Event(t, "voltage_saturation", name, f"at the {self.voltage_limit_v:g} V limit since t = {since:.3f} s"))
                else:
                    self.saturated_since.pop(name, None)
                    self.saturation_reported.discard(name)
        counts = self._warnings
        if self.warnings_seen is None:
            self.warnings_seen = np.zeros(len(counts), dtype=int)
        if counts.sum() != self._warning_total:
            for k in np.nonzero(counts > self.warnings_seen)[0]:
                self.warnings_seen[k] = int(counts[k])
                events.append(Event(t, "mujoco_warning", "", f"{mujoco.mjtWarning(int(k)).name} (count {int(counts[k])})"))
            self._warning_total = int(counts.sum())
        return events

    @property
    def contacts(self) -> set[tuple[str, str]]:
        """The contacts ``(kind, who)`` present at the latest check."""
        return set(self.contact_onsets.active)

    def _contacts(self, t: float, data) -> list[Event]:
        if data.ncon == 0 and not self.contact_onsets:
            return []
        now = self.contact_rule.classify(data.contact.geom[: data.ncon].tolist())
        started, ended = self.contact_onsets.update(t, now)
        events = [Event(t, kind, who) for kind, who in sorted(started)]
        events += [Event(t, f"{kind}_cleared", who) for (kind, who), _ in sorted(ended)]
        return events
