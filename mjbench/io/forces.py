"""The friction and cable forces the plant actually applies to each cart, from its MuJoCo state.

Both are forces on the cart along the track (N, positive towards +x), evaluated for the
physics step that starts at ``data.time`` with the voltages in ``data.ctrl``.

Friction (LuGre, unmodeled). The dcmotor actuator's force holds the motor's electrical
torque and the LuGre friction torque together. The electrical part is known in closed form
(no inductance, cogging or thermal model is used, see :mod:`mjbench.platform.builder`):
tau_e = K (V - K omega) / R with omega = gear xdot, K = sqrt(K_t K_e) and R the dcmotor
constants of :func:`mjbench.platform.builder.dcmotor_constants`. So, on the cart side,

    F_friction = gear * actuator_force - gear * K (V - K gear xdot) / R.

In steady sliding it equals -sign(xdot) [F_c + (F_s - F_c) exp(-(xdot/v_s)^2)] (tested).
The viscous B_eq (joint damping) is part of the nominal model and is not included.

Cable (unmodeled). A fixed tendon whose length is the cart's displacement (coefficient c,
1 in the builder): its passive spring and damper F = -k (L - L_s) - b Ldot (L_s the
spring length; MuJoCo's dead band [L_lo, L_hi] is honoured) plus its dry drag, the force
of the tendon's frictionloss constraint row (``efc_force`` of the ``mjCNSTR_FRICTION_TENDON``
row with that tendon's id), all times c.

Where the values come from. A sink is called inside ``mjcb_control``, i.e. inside
``mj_forward`` after the position and velocity stages and before the actuation, acceleration
and constraint stages, so ``data.actuator_force`` and ``data.efc_force`` are not yet those
of this step. :class:`AppliedForces` therefore copies ``data`` into a scratch ``MjData``
and runs the remaining stages there (``mj_fwdPosition``, ``mj_fwdVelocity``,
``mj_fwdActuation``, ``mj_fwdAcceleration``, ``mj_fwdConstraint``; none of them calls the
control callback): the same inputs give bit-for-bit the forces the real step computes.
The real ``data`` is never touched.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from mjbench.platform.builder import dcmotor_constants


class AppliedForces:
    """Friction and cable force on every cart (N), for a plant and its scenario.

    Args:
        plant: the compiled plant (:class:`mjbench.platform.builder.Plant`).
        scenario: the scenario it was built from (motor constants).
        names: the carts to report, in order (default: the plant's order).
    """

    def __init__(self, plant, scenario, names=None):
        self.model = plant.model
        names = tuple(names) if names is not None else tuple(c.name for c in plant.carts)
        self.carts = [plant.cart(name) for name in names]
        motor = scenario.platform.motor.parameters()
        (k_t, k_e), resistance = dcmotor_constants(motor)
        self.k = math.sqrt(k_t * k_e) if k_t > 0 and k_e > 0 else max(k_t, k_e)
        self.resistance = resistance
        self.actuators = np.array([c.actuator for c in self.carts])
        self.gears = self.model.actuator_gear[self.actuators, 0].copy()
        self.dofs = np.array([c.slide_dof for c in self.carts])
        self.has_friction = np.array([c.friction_act is not None for c in self.carts])
        self.tendons = [c.cable_tendon for c in self.carts]
        self.coefficients = []
        for tendon in self.tendons:
            if tendon is None:
                self.coefficients.append(0.0)
                continue
            adr, num = int(self.model.tendon_adr[tendon]), int(self.model.tendon_num[tendon])
            self.coefficients.append(float(sum(self.model.wrap_prm[adr : adr + num])))
        self._cabled = np.array([k for k, t in enumerate(self.tendons) if t is not None], dtype=int)
        self._cable_tendons = np.array([t for t in self.tendons if t is not None], dtype=int)
        self._slot_of_tendon = {int(t): slot for slot, t in enumerate(self._cable_tendons)}
        self._coefficients = np.array([self.coefficients[k] for k in self._cabled])
        springs = self.model.tendon_lengthspring[self._cable_tendons]
        self._spring_low, self._spring_high = springs[:, 0].copy(), springs[:, 1].copy()
        self._stiffness = self.model.tendon_stiffness[self._cable_tendons].copy()
        self._damping = self.model.tendon_damping[self._cable_tendons].copy()
        self.scratch = mujoco.MjData(self.model)
        self._dry_rows = None  # (efc rows, tendon slots) of the cable tendons' frictionloss constraints

    def evaluate(self, data) -> tuple[np.ndarray, np.ndarray]:
        """(friction (N,), cable (N,)) on the carts for the step starting at ``data.time``, from a
        copy of the live ``data`` run through the remaining stages (the formulas of
        :meth:`replay_rows`, one row)."""
        from mjbench.sim.recorder import physics_state_spec

        model, scratch = self.model, self.scratch
        mujoco.mj_copyData(scratch, model, data)
        for stage in FORWARD_STAGES:
            stage(model, scratch)
        spec = physics_state_spec()
        state = np.empty((1, mujoco.mj_stateSize(model, spec)))
        mujoco.mj_getState(model, scratch, state[0], spec)
        raw = _RawRows(1, model, self._cable_tendons.size)
        raw.pairs_list = []
        self._collect_row(raw, 0, False)
        replayed = self._forces_of(state, raw)
        return replayed.friction[0], replayed.cable[0]

    def evaluate_rows(self, physics_state: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(friction (T, N), cable (T, N)) for T states recorded inside the control callback
        (:attr:`mjbench.sim.recorder.RecordBlock.physics_state`): see :meth:`replay_rows`."""
        replayed = self.replay_rows(physics_state)
        return replayed.friction, replayed.cable

    def replay_rows(self, physics_state: np.ndarray, want_pose=None, *, compiled: bool = True) -> "ReplayedRows":
        """The rest of each recorded step's ``mj_forward`` for T states recorded inside the control
        callback (:attr:`mjbench.sim.recorder.RecordBlock.physics_state`: time, qpos, qvel, act,
        qacc_warmstart, ctrl), on a scratch MjData set with ``mj_setState``: the friction and
        cable forces (the numbers :meth:`evaluate` gives on the live ``data``, tested, since these
        stages read only that state; the constraint solver starts from ``qacc_warmstart``), each
        row's contacts, and the geoms' poses of the rows where ``want_pose`` (T,) is true.

        The loop over rows runs in the compiled kernel (``mjb_forward_rows``) where it loads,
        else here (``compiled=False`` forces that path; both give the same numbers, tested)."""
        from mjbench.sim.recorder import physics_state_spec

        model, scratch = self.model, self.scratch
        spec = physics_state_spec()
        T = physics_state.shape[0]
        physics_state = np.ascontiguousarray(physics_state, dtype=float)
        want = np.zeros(T, dtype=np.uint8) if want_pose is None else np.ascontiguousarray(want_pose, dtype=np.uint8)
        raw = _RawRows(T, model, self._cable_tendons.size)
        if self._dry_rows is None and T:  # the cable tendons' frictionloss rows, from the first state
            mujoco.mj_setState(model, scratch, physics_state[0], spec)
            mujoco.mj_fwdPosition(model, scratch)
            self._dry_rows = self._dry_friction_rows(scratch)
        done = compiled and T and self._forward_compiled(physics_state, spec, want, raw)
        if T and not done:
            self._forward_python(physics_state, spec, want, raw)
        return self._forces_of(physics_state, raw)

    def _forward_compiled(self, states, spec: int, want, raw) -> bool:
        try:
            from mjbench.fast.build import load_kernel

            lib = load_kernel()
        except ImportError:
            return False
        rows, slots = self._dry_rows
        rows32 = np.ascontiguousarray(rows, dtype=np.int32)
        ids32 = np.ascontiguousarray(self._cable_tendons[slots] if rows.size else np.zeros(0), dtype=np.int32)
        dry = np.zeros((states.shape[0], rows.size))
        code = lib.mjb_forward_rows(
            self.model._address, self.scratch._address, states.ctypes.data, states.shape[0], states.shape[1], spec,
            rows32.ctypes.data, ids32.ctypes.data, rows.size, raw.force.ctypes.data, raw.length.ctypes.data,
            raw.velocity.ctypes.data, dry.ctypes.data, raw.ncon.ctypes.data, raw.pairs.ctypes.data, MAX_CONTACTS,
            want.ctypes.data, raw.xpos.ctypes.data, raw.xquat.ctypes.data)
        if code != 0:
            return False  # the constraint rows moved or many contacts: the Python path does it all
        if rows.size:
            raw.dry[:, slots] += dry  # 0.0 + f, as the Python path adds it
        return True

    def _forward_python(self, states, spec: int, want, raw) -> None:
        model, scratch = self.model, self.scratch
        raw.pairs_list = []
        for r in range(states.shape[0]):
            mujoco.mj_setState(model, scratch, states[r], spec)
            for stage in FORWARD_STAGES:
                stage(model, scratch)
            self._collect_row(raw, r, want[r])

    def _collect_row(self, raw, r: int, want_pose) -> None:
        """Row ``r`` of ``raw`` from the forwarded scratch data (what ``mjb_forward_rows`` copies)."""
        model, scratch = self.model, self.scratch
        raw.force[r] = scratch.actuator_force
        raw.length[r] = scratch.ten_length
        raw.velocity[r] = scratch.ten_velocity
        if self._cable_tendons.size:
            rows = self._dry_rows
            if rows is None or not (rows[0].size == 0 or (rows[0].max() < scratch.nefc
                                                         and (scratch.efc_type[rows[0]] == FRICTION_TENDON).all())):
                rows = self._dry_rows = self._dry_friction_rows(scratch)
            if rows[0].size:
                raw.dry[r, rows[1]] += scratch.efc_force[rows[0]]  # 0.0 + f: -0.0 becomes 0.0, as before
        raw.ncon[r] = scratch.ncon
        raw.pairs_list.append(scratch.contact.geom[: scratch.ncon].copy())
        if want_pose:
            raw.xpos[r] = scratch.geom_xpos
            for g in range(model.ngeom):
                mujoco.mju_mat2Quat(raw.xquat[r, g], scratch.geom_xmat[g])

    def _forces_of(self, states, raw) -> "ReplayedRows":
        model = self.model
        T, n = states.shape[0], len(self.carts)
        tendons = self._cable_tendons
        qvel = states[:, 1 + model.nq : 1 + model.nq + model.nv]
        ctrl = states[:, 1 + model.nq + 2 * model.nv + model.na :]
        actuator = raw.force[:, self.actuators]
        voltage = np.empty((T, n))
        speed = np.empty((T, n))
        voltage[:] = ctrl[:, self.actuators]
        speed[:] = qvel[:, self.dofs]
        low, high = model.actuator_ctrlrange[self.actuators].T
        limited = model.actuator_ctrllimited[self.actuators].astype(bool)
        voltage = np.where(limited, np.clip(voltage, low, high), voltage)
        electrical = self.gears * self.k * (voltage - self.k * self.gears * speed) / self.resistance
        friction = np.where(self.has_friction, self.gears * actuator - electrical, 0.0)
        cable = np.zeros((T, n))
        if tendons.size:
            length = raw.length[:, tendons]
            velocity = raw.velocity[:, tendons]
            spring = -self._stiffness * (np.maximum(length - self._spring_high, 0.0) + np.minimum(length - self._spring_low, 0.0))
            damper = -self._damping * velocity
            cable[:, self._cabled] = self._coefficients * (spring + damper + raw.dry)
        pairs = raw.pairs_list if raw.pairs_list is not None else [
            raw.pairs[r, : raw.ncon[r]] for r in range(T)]
        return ReplayedRows(friction, cable, raw.ncon, pairs, raw.xpos, raw.xquat)

    def _dry_friction_rows(self, data) -> tuple[np.ndarray, np.ndarray]:
        """(efc rows, tendon slots) of the cable tendons' frictionloss constraints
        (``mjCNSTR_FRICTION_TENDON``). MuJoCo orders the constraint rows equality, friction,
        limits, contacts, and a tendon's frictionloss row is there at every step, so the rows
        found at one state hold for every state of the same model (contacts come after them)."""
        nefc = data.nefc
        kind = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON)
        found = np.flatnonzero(data.efc_type[:nefc] == kind) if nefc else np.zeros(0, dtype=int)
        pairs = [(row, self._slot_of_tendon.get(int(data.efc_id[row]))) for row in found.tolist()]
        pairs = [(row, slot) for row, slot in pairs if slot is not None]
        if len({slot for _, slot in pairs}) != len(pairs):
            raise RuntimeError("a cable tendon with two frictionloss rows: not a plant mjbench built")
        return np.array([row for row, _ in pairs], dtype=int), np.array([slot for _, slot in pairs], dtype=int)

MAX_CONTACTS = 64  # contacts per row the compiled pass reports; more: the Python path
FRICTION_TENDON = int(mujoco.mjtConstraint.mjCNSTR_FRICTION_TENDON)
# the stages of mj_forward after the control callback's point (none calls mjcb_control)
FORWARD_STAGES = (mujoco.mj_fwdPosition, mujoco.mj_fwdVelocity, mujoco.mj_fwdActuation, mujoco.mj_fwdAcceleration,
                  mujoco.mj_fwdConstraint)


class _RawRows:
    """What the forward pass of T rows collects (see AppliedForces.replay_rows)."""

    def __init__(self, T: int, model, n_cables: int):
        self.force = np.zeros((T, model.nu))
        self.length = np.zeros((T, model.ntendon))
        self.velocity = np.zeros((T, model.ntendon))
        self.dry = np.zeros((T, n_cables))
        self.ncon = np.zeros(T, dtype=np.int32)
        self.pairs = np.zeros((T, MAX_CONTACTS, 2), dtype=np.int32)
        self.pairs_list = None
        self.xpos = np.zeros((T, model.ngeom, 3))
        self.xquat = np.zeros((T, model.ngeom, 4))


class ReplayedRows:
    """AppliedForces.replay_rows' answer: friction, cable (T, N) in N; ncon (T,); pairs: per row
    the (ncon, 2) geom pairs in contact; xpos (T, ngeom, 3) and xquat (T, ngeom, 4), the geoms'
    positions and orientations (w, x, y, z; mju_mat2Quat of geom_xmat), valid on the rows asked for."""

    def __init__(self, friction, cable, ncon, pairs, xpos, xquat):
        self.friction, self.cable, self.ncon, self.pairs, self.xpos, self.xquat = friction, cable, ncon, pairs, xpos, xquat


__all__ = ["AppliedForces", "ReplayedRows"]
