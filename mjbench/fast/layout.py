"""The kernel's parameter structs (mirrors of ``kernel.c``) and the controller-state layout.

:class:`NetworkParams` turns what the reference dispatcher is built from (scenario, plant,
graph, one set-up law per agent, the adaptation schedule) into the read-only C structs of one
network. A law is one of the built-in laws the kernel implements (:mod:`mjbench.fast.laws`),
or a bare :class:`~mjbench.control.agent_law.DistributedAdaptiveAgent` (the thesis law, on the
dispatcher's adaptation schedule). The numbers are taken from the law objects themselves
(``Phi``, ``Gam`` from ``agent._reference_step(T)``, ``P``, ``Gamma``, the leak, the
compensator's gain, consensus' ``feedforward``, the LQR's ``row``, ...), and the filter and
leader constants from the reference classes, so both paths use the very same numbers.

State vector of one network (doubles; :class:`StateLayout`)::

    [0] magic   [1] slot / instance   [2] last tick   [3] leader y0
    prev[nchan]  vel[nchan]  prev2[nchan]  vel2[nchan]   derivative-filter states (p[k-1], v[k-1],
                                                 and p[k-2], v[k-2] for the second-order filter)
    per agent: xr[n]  zr  z  W[s]  meas[n]  aux[naux]   controller states, latest measurement,
                                                 the law's other states (:func:`aux_size`):
                                                 friction_comp [u_fc], dob [d_hat, u_dob, p,
                                                 has_p], super_twisting [v, u_st, s],
                                                 consensus [out, r] (its
                                                 z in the z slot), lqr_centralized [out, z_all[N]],
                                                 l1_adaptive [xi_hat[n+1], eta, u_ad, error_norm,
                                                 active] (its theta_hat in W),
                                                 learned [out, r, u_res] (z in the z slot),
                                                 external [out] (a Python law in lockstep);
                                                 out = the message it broadcast last
    rec_time rec_y0 rec_cmd rec_adapt msg[N] volt[N] ucmd[N] ref[N]   the latest tick (TickRecord;
                                                 msg the messages delivered at it, volt applied =
                                                 clipped, ucmd commanded, ref each law's reference_m)
    per fault: used held has_held last has_last  per faulty link: last pos history[...]
                                                 (mjbench/fast/faults.py)
    safety filter (safety.filter.kind: cbf only): ticks written gaps[P] rates[P]
                                                 per agent [FILTER_AGENT] ring[capacity x 5]
                                                 (:class:`FilterLayout`, kernel.c mjbFilter)
"""

from __future__ import annotations

import ctypes
from dataclasses import dataclass

import numpy as np

from mjbench.fast.build import ABI, FastPathUnavailable, load_kernel
from mjbench.fast.laws import AGENT_STATES, EXTERNAL, L1, LAW_KINDS, LEAKY, THESIS_FAMILY, law_kind
from mjbench.control.agent_law import DistributedAdaptiveAgent, bias_and_state
from mjbench.platform.sensors import CartSensors, SecondOrderDerivativeFilter, quantize, velocity_filter
from mjbench.scenario.parts import sensor_parts
from mjbench.sim.leader import Leader

_i, _d, _p, _ll = ctypes.c_int, ctypes.c_double, ctypes.c_void_p, ctypes.c_longlong

COMMAND_KINDS = {"square": 0, "step": 1, "sine": 2, "ramp": 3, "constant": 4}
ADAPTATION_MODES = {"off": 0, "on": 1, "switch": 2}
HEADER = 4
LOG_FIXED_COLUMNS = 4  # time, y0, command, adaptation_on; then 5 blocks of N


class AgentStruct(ctypes.Structure):
    _fields_ = [
        ("law", _i), ("n", _i), ("q", _i), ("s", _i), ("chan0", _i), ("nchan", _i), ("actuator", _i),
        ("nin", _i), ("in_idx", _p), ("in_w", _p), ("k_leader", _i),
        ("K1", _p), ("K2", _d), ("C", _p), ("Phi", _p), ("Gam", _p), ("P", _p), ("Bbar", _p), ("Gamma", _p),
        ("eps", _d), ("w_max", _d), ("substep_fraction", _d), ("max_substeps", _i),
        ("off_xr", _i), ("off_zr", _i), ("off_z", _i), ("off_w", _i), ("off_meas", _i),
        ("in_link", _p), ("leader_link", _i),
        ("adapt_mode", _i), ("switch_time", _d), ("has_weights", _i), ("leak", _d),
        ("fc_gain", _d), ("fc_speed", _d), ("vel_index", _i), ("feedforward", _d),
        ("nrow", _i), ("row", _p), ("C_all", _p), ("off_aux", _i),
        ("nhid", _i), ("nfeat", _i), ("feat_src", _p), ("feat_scale", _p), ("W1", _p), ("b1", _p), ("w2", _p),
        ("b2", _d), ("res_gain", _d),
        ("dob_ad", _p), ("dob_bd", _d), ("dob_alpha", _d), ("dob_beta", _d), ("dob_gain", _d), ("dob_max", _d),
        ("u_limit", _d), ("st_k1", _d), ("st_k2", _d), ("st_b", _d), ("st_r", _p), ("st_equivalent", _i),
        ("Phi_p", _p), ("Gam_p", _p), ("Gb", _p), ("lp_a", _d), ("lp_b", _d),
    ]


class NetStruct(ctypes.Structure):
    _fields_ = [
        ("abi", _i), ("nagent", _i), ("agents", _p), ("nq", _i), ("nv", _i), ("nu", _i),
        ("nchan", _i), ("qpos_adr", _p), ("dof_adr", _p), ("resolution", _p), ("ideal", _i),
        ("filt_a", _p), ("filt_b", _p), ("filt_order", _i), ("filt_b0", _p), ("filt_a1", _p), ("filt_a2", _p),
        ("period", _d), ("voltage_limit", _d),
        ("leader_decay", _d), ("cmd_kind", _i), ("cmd_amp", _d), ("cmd_half", _d), ("cmd_start", _d),
        ("cmd_slope", _d), ("slide_qpos", _p), ("hinge_qpos", _p),
        ("state_size", _i), ("off_tick", _i), ("off_y0", _i), ("off_prev", _i), ("off_vel", _i),
        ("off_prev2", _i), ("off_vel2", _i),
        ("off_rec_time", _i), ("off_rec_y0", _i), ("off_rec_cmd", _i), ("off_rec_adapt", _i),
        ("off_rec_msg", _i), ("off_rec_volt", _i), ("off_rec_ucmd", _i), ("off_rec_ref", _i), ("off_rec_ufilt", _i),
        ("nfault", _i), ("faults", _p), ("nlink", _i), ("links", _p), ("filter", _p),
    ]


class FilterStruct(ctypes.Structure):
    """kernel.c's mjbFilter: the CBF safety filter's numbers (:func:`filter_struct`)."""

    _fields_ = [
        ("npair", _i), ("pair_left", _p), ("pair_right", _p), ("right_pair", _p), ("left_pair", _p),
        ("start", _p), ("half_len", _p), ("upper_x", _p), ("model", _p),
        ("rate_a", _p), ("rate_b", _p), ("vel_a", _p), ("vel_b", _p),
        ("half_track", _d), ("alpha", _d), ("brake", _d), ("spacing_m", _d), ("resolution", _d), ("episode_gap", _d),
        ("spacing", _i), ("capacity", _i), ("off", _i), ("off_ring", _i),
    ]


# the safety filter's state (kernel.c mjbFilter): [ticks, written] gaps[P] rates[P] agents[N x FILTER_AGENT]
# ring[capacity x FILTER_RECORD]; per agent the FA_* slots of kernel.c
FILTER_AGENT = 13
FILTER_RECORD = 5
FA = {"active_ticks": 0, "infeasible": 1, "integral": 2, "max_change": 3, "min_end": 4, "min_spacing": 5,
      "open": 6, "start": 7, "last": 8, "which": 9, "active": 10, "prev_x": 11, "velocity": 12}


@dataclass(frozen=True)
class FilterLayout:
    """Where the safety filter's state lies in the state vector (see ``FILTER_AGENT``)."""

    off: int
    npair: int
    nagent: int
    capacity: int

    @property
    def gaps(self) -> int:
        return self.off + 2

    @property
    def rates(self) -> int:
        return self.off + 2 + self.npair

    def agent(self, k: int) -> int:
        return self.off + 2 + 2 * self.npair + k * FILTER_AGENT

    @property
    def ring(self) -> int:
        return self.agent(self.nagent)

    @property
    def size(self) -> int:
        return self.ring + self.capacity * FILTER_RECORD - self.off


def filter_capacity(scenario, n_agents: int) -> int:
    """Records in the filter's ring: room for one episode start per agent per tick over a
    watch period and two more (the runner, the batches drain it every ``safety.check_period_s``),
    at least 256, at most 4096."""
    import math

    ticks = math.ceil(scenario.safety.check_period_s / scenario.control.period_s)
    return int(min(4096, max(256, n_agents * (ticks + 2))))


class InstanceStruct(ctypes.Structure):
    _fields_ = [("net", _p), ("log", _p), ("log_rows", _ll), ("log_every", _ll), ("log_cols", _ll),
                ("span_start", _ll), ("span_len", _ll)]


def check_mirrors(lib) -> None:
    """The ctypes mirrors have the sizes of kernel.c's structs (``mjb_struct_size``), so a struct
    changed on one side only fails here instead of misreading memory."""
    from mjbench.fast.faults import FaultStruct, LinkStruct

    for which, mirror in enumerate((AgentStruct, FaultStruct, LinkStruct, NetStruct, InstanceStruct, FilterStruct)):
        size = lib.mjb_struct_size(which)
        if size != ctypes.sizeof(mirror):
            raise FastPathUnavailable(
                f"kernel.c's {mirror.__name__[:-6]} struct has {size} bytes, its mirror in mjbench/fast "
                f"{ctypes.sizeof(mirror)}: update both (and MJB_ABI)"
            )


@dataclass(frozen=True)
class AgentLayout:
    n: int
    s: int
    xr: int
    zr: int
    z: int
    w: int
    meas: int
    aux: int = 0
    naux: int = 0


@dataclass(frozen=True)
class StateLayout:
    """Offsets into the state vector (see the module docstring)."""

    size: int
    nchan: int
    prev: int
    vel: int
    agents: tuple[AgentLayout, ...]
    rec_time: int
    rec_y0: int
    rec_cmd: int
    rec_adapt: int
    msg: int
    volt: int
    ucmd: int
    ref: int = 0
    ufilt: int = 0
    prev2: int = 0
    vel2: int = 0
    magic: int = 0
    owner: int = 1
    tick: int = 2
    y0: int = 3


def aux_size(kind: int, n_agents: int) -> int:
    """Doubles of a law kind's other states (module docstring)."""
    if kind == LAW_KINDS["friction_comp"]:
        return 1
    if kind == LAW_KINDS["dob"]:
        return 4
    if kind == LAW_KINDS["super_twisting"]:
        return 3
    if kind == LAW_KINDS["consensus"]:
        return 2
    if kind == LAW_KINDS["learned"]:
        return 3
    if kind == LAW_KINDS["lqr_centralized"]:
        return 1 + n_agents
    if kind == EXTERNAL:
        return 1
    return 0


def l1_aux_size(n: int) -> int:
    """l1_adaptive's aux: xi_hat (n + 1), eta, u_ad, error_norm, active."""
    return n + 5


def state_layout(sizes: list[tuple], nchan: int) -> StateLayout:
    """Layout for agents of (n, s) or (n, s, naux) and ``nchan`` sensor channels."""
    offset = HEADER
    prev, offset = offset, offset + nchan
    vel, offset = offset, offset + nchan
    prev2, offset = offset, offset + nchan
    vel2, offset = offset, offset + nchan
    agents = []
    for size in sizes:
        n, s = size[0], size[1]
        naux = size[2] if len(size) > 2 else 0
        xr = offset
        zr = xr + n
        z = zr + 1
        w = z + 1
        meas = w + s
        aux = meas + n
        offset = aux + naux
        agents.append(AgentLayout(n, s, xr, zr, z, w, meas, aux, naux))
    N = len(sizes)
    rec_time, rec_y0, rec_cmd, rec_adapt = offset, offset + 1, offset + 2, offset + 3
    msg = offset + 4
    volt = msg + N
    ucmd = volt + N
    ref = ucmd + N
    ufilt = ref + N  # the voltages after the safety filter (= ucmd without one), before the actuator faults
    size = ufilt + N
    return StateLayout(size, nchan, prev, vel, tuple(agents), rec_time, rec_y0, rec_cmd, rec_adapt, msg, volt, ucmd,
                       ref=ref, ufilt=ufilt, prev2=prev2, vel2=vel2)


def log_columns(n_agents: int) -> int:
    """Columns of a log row: time, y0, command, adaptation_on, then y, y_r, theta, u, ||W|| per agent."""
    return LOG_FIXED_COLUMNS + 5 * n_agents


def reference_agent(law) -> DistributedAdaptiveAgent | None:
    """The DistributedAdaptiveAgent behind a thesis-family law (or the bare agent itself); None
    for consensus and lqr_centralized."""
    if isinstance(law, DistributedAdaptiveAgent):
        return law
    return law.agent if law_kind(law) in AGENT_STATES else None


def law_schedule(law, adaptation):
    """The (mode, switch time) on which a law's adaptive part runs (``ThesisLaw.adaptation_on``):
    a bare agent follows the dispatcher's ``adaptation``, a law its context's schedule, and a
    law without adaptation (consensus, lqr_centralized, friction_comp with adaptive false) never."""
    if isinstance(law, DistributedAdaptiveAgent):
        return adaptation.mode, adaptation.switch_time_s
    if law_kind(law) not in AGENT_STATES or not law.adaptive:
        return "off", 0.0
    schedule = law.context.adaptation
    return schedule.mode, schedule.switch_time_s


def law_states(law) -> int:
    """n: the agent's plant states."""
    agent = reference_agent(law)
    return agent.n_states if agent is not None else int(law.context.n_states)


class NetworkParams:
    """The read-only C parameters of one network, with the numpy arrays they point into.

    Args:
        scenario, plant, graph, adaptation: as for
            :class:`~mjbench.sim.dispatcher.NetworkDispatcher`.
        agents: one set-up law per agent, in graph order: a law the kernel implements
            (:func:`mjbench.fast.laws.kernel_agents`) or a bare DistributedAdaptiveAgent (the
            thesis law on ``adaptation``).
        maxq: the kernel's largest n + 1.

    Raises:
        ValueError: something the kernel does not implement (another law, a custom basis, too
            many states).
    """

    def __init__(self, scenario, plant, graph, agents: list, adaptation, maxq: int):
        names = tuple(graph.names)
        period = scenario.control.period_s
        self.names = names
        self.period_s = period
        self._keep: list[np.ndarray] = []
        carts = [plant.cart(name) for name in names]
        # sensor channels exactly as CartSensors orders them
        qpos_adr, dof_adr, resolution, kinds, chan0 = [], [], [], [], []
        cfg = sensor_parts(scenario.sensors)
        for cart in carts:
            chan0.append(len(qpos_adr))
            qpos_adr.append(cart.slide_qpos)
            dof_adr.append(cart.slide_dof)
            resolution.append(cfg.cart_encoder_m_per_count)
            kinds.append("cart")
            if cart.has_pendulum:
                qpos_adr.append(cart.hinge_qpos)
                dof_adr.append(cart.hinge_dof)
                resolution.append(cfg.pendulum_encoder_rad_per_count)
                kinds.append("pendulum")
        nchan = len(qpos_adr)
        sizes = []
        self.kinds = tuple(law_kind(law) for law in agents)  # ValueError for a law the kernel lacks
        for name, law, kind, cart in zip(names, agents, self.kinds, carts):
            agent = reference_agent(law)
            n = law_states(law)
            if agent is not None and agent.basis is not bias_and_state:
                raise ValueError(f"agent {name!r}: the fast controller implements only sigma = [1, x] (bias_and_state)")
            if n + 1 > maxq:
                raise ValueError(f"agent {name!r}: {n} states, the fast kernel handles at most {maxq - 1}")
            channels = 2 if cart.has_pendulum else 1
            if n != 2 * channels:
                raise ValueError(f"agent {name!r}: {n} controller states but the cart has {channels} encoder(s)")
            naux = l1_aux_size(n) if kind == L1 else aux_size(kind, len(names))
            sizes.append((n, agent.n_basis if agent is not None else n + 1, naux))
        self.layout = state_layout(sizes, nchan)
        index = {name: k for k, name in enumerate(names)}
        from dataclasses import replace

        from mjbench.fast.faults import check_fault_kinds, fault_tables

        channel_index = CartSensors(carts, cfg, period).channel_index(names)  # where each encoder sits
        in_neighbours = [[index[j] for j in graph.in_neighbours(name)] for name in names]
        self.fault_tables = fault_tables(scenario, names, in_neighbours, channel_index, period, self.layout.size)
        lib = load_kernel()
        check_mirrors(lib)
        check_fault_kinds(lib, self.fault_tables, scenario.faults)  # UnknownFaultKind for a kind kernel.c lacks
        self.layout = replace(self.layout, size=self.layout.size + self.fault_tables.state_size)
        self._keep.extend(self.fault_tables.keep)
        # the safety filter: a reference CbfSafetyFilter gives its numbers; its state after the faults'
        from mjbench.sim.dispatcher import safety_filter

        self.safety_template = safety_filter(scenario, carts, period)
        self.filter_layout = None
        self._filter_struct = None
        if self.safety_template is not None:
            template = self.safety_template
            if template.spacing and template.noise_std_m > 0.0:
                raise ValueError("the fast controller's safety filter has no range-sensor noise "
                                 "(safety.filter.range_sensor.noise_std_m > 0)")
            self.filter_layout = FilterLayout(self.layout.size, len(template.pairs), len(names),
                                              filter_capacity(scenario, len(names)))
            self.layout = replace(self.layout, size=self.layout.size + self.filter_layout.size)
            self._filter_struct = self._filter(template, self.filter_layout)

        self._agent_structs = (AgentStruct * len(names))()
        for k, (name, law, kind, cart, lay) in enumerate(zip(names, agents, self.kinds, carts, self.layout.agents)):
            a = self._agent_structs[k]
            n, s = lay.n, lay.s
            a.law = kind
            a.n, a.q, a.s = n, n + 1, s
            a.chan0, a.nchan = chan0[k], n // 2
            a.actuator = cart.actuator
            neighbours = [index[j] for j in graph.in_neighbours(name)]
            a.nin = len(neighbours)
            a.in_idx = self._ints(neighbours)
            a.in_w = self._doubles(graph.in_weights(name))
            # a global law always hears the leader (NetworkDispatcher.leader_gains)
            a.k_leader = 1 if kind == LAW_KINDS["lqr_centralized"] else int(graph.leader_gain(name))
            a.off_xr, a.off_zr, a.off_z, a.off_w, a.off_meas = lay.xr, lay.zr, lay.z, lay.w, lay.meas
            a.off_aux = lay.aux
            a.in_link = self._ints(self.fault_tables.in_link[k])
            a.leader_link = self.fault_tables.leader_link[k]
            mode, switch = law_schedule(law, adaptation)
            a.adapt_mode, a.switch_time = ADAPTATION_MODES[mode], float(switch)
            a.has_weights = int(kind in AGENT_STATES)  # the Python law has W_hat (ThesisLaw.W_hat)
            if kind in THESIS_FAMILY:
                self._thesis_family(a, law, kind, period)
            elif kind == L1:
                self._thesis_family(a, law, kind, period)  # its agent's K1, K2, C, Phi, Gam, P, Bbar, Gamma, projection
                a.Phi_p = self._doubles(law.Phi_p)
                a.Gam_p = self._doubles(law.Gam_p)
                a.Gb = self._doubles(law.G_b)
                a.lp_a, a.lp_b = float(law.filter_a), float(law.filter_b)
            elif kind in (LAW_KINDS["consensus"], LAW_KINDS["learned"]):
                # ConsensusLaw.setup's own arrays (ResidualPolicy's for learned): K1 (n,), K2, C (n,),
                # feedforward = K1 C^T
                a.K1 = self._doubles(law.K1)
                a.K2 = float(law.K2)
                a.C = self._doubles(law.C)
                a.feedforward = float(law.feedforward)
                if kind == LAW_KINDS["learned"]:  # ResidualPolicy: its network and g
                    policy = law.policy
                    net = policy.network
                    a.nhid, a.nfeat = net.hidden, net.n_features
                    a.feat_src = self._ints(policy.sources)
                    a.feat_scale = self._doubles(policy.scales)
                    a.W1 = self._doubles(net.W1)  # row-major (H, m)
                    a.b1 = self._doubles(net.b1)
                    a.w2 = self._doubles(net.w2)
                    a.b2 = float(net.b2)
                    a.res_gain = float(policy.gain_v)
            elif kind == EXTERNAL:
                pass  # stepped from Python (mjbench/batch/lockstep.py): only its sizes and links
            else:  # CentralizedLQRLaw.setup: its row of K and every agent's C
                sizes_n = [lay_j.n for lay_j in self.layout.agents]
                if [c.size for c in law.C] != sizes_n or law.row.size != sum(sizes_n) + len(names):
                    raise ValueError(f"agent {name!r}: the law's stacked model does not match the plant's agents")
                a.C = self._doubles(law.C[k])
                a.nrow = int(law.row.size)
                a.row = self._doubles(law.row)
                a.C_all = self._doubles(np.concatenate(law.C))

        net = NetStruct()
        net.abi = ABI
        net.nagent = len(names)
        net.agents = ctypes.addressof(self._agent_structs)
        model = plant.model
        net.nq, net.nv, net.nu = model.nq, model.nv, model.nu
        net.nchan = nchan
        net.qpos_adr = self._ints(qpos_adr)
        net.dof_adr = self._ints(dof_adr)
        net.resolution = self._doubles(resolution)
        net.ideal = int(cfg.ideal)
        filt = velocity_filter(cfg, period, kinds)  # the reference's own per-channel coefficients
        self.channel_kinds = tuple(kinds)
        if isinstance(filt, SecondOrderDerivativeFilter):
            net.filt_order = 2
            net.filt_b0, net.filt_a1, net.filt_a2 = self._doubles(filt.b0), self._doubles(filt.a1), self._doubles(filt.a2)
        else:
            net.filt_order = 1
            net.filt_a, net.filt_b = self._doubles(filt.a), self._doubles(filt.b)
        net.period = period
        net.voltage_limit = scenario.platform.motor.voltage_limit_v
        leader = Leader(scenario.leader, period)
        command = scenario.leader.command
        net.leader_decay = leader.decay
        net.cmd_kind = COMMAND_KINDS[command.kind]
        net.cmd_amp, net.cmd_half, net.cmd_start, net.cmd_slope = (
            command.amplitude_m, command.half_period_s, command.start_s, command.slope_m_per_s,
        )
        net.slide_qpos = self._ints([c.slide_qpos for c in carts])
        net.hinge_qpos = self._ints([c.hinge_qpos if c.has_pendulum else -1 for c in carts])
        L = self.layout
        net.state_size = L.size
        net.off_tick, net.off_y0, net.off_prev, net.off_vel = L.tick, L.y0, L.prev, L.vel
        net.off_prev2, net.off_vel2 = L.prev2, L.vel2
        net.off_rec_time, net.off_rec_y0, net.off_rec_cmd, net.off_rec_adapt = L.rec_time, L.rec_y0, L.rec_cmd, L.rec_adapt
        net.off_rec_msg, net.off_rec_volt, net.off_rec_ucmd, net.off_rec_ref = L.msg, L.volt, L.ucmd, L.ref
        net.off_rec_ufilt = L.ufilt
        tables = self.fault_tables
        net.nfault = len(scenario.faults)
        net.faults = ctypes.addressof(tables.faults) if tables.faults is not None else None
        net.nlink = len(tables.links) if tables.links is not None else 0
        net.links = ctypes.addressof(tables.links) if tables.links is not None else None
        net.filter = ctypes.addressof(self._filter_struct) if self._filter_struct is not None else None
        self.net = net
        self.qpos_adr = np.array(qpos_adr)
        self.resolution = np.array(resolution)
        self.ideal = bool(cfg.ideal)

    def _thesis_family(self, a: AgentStruct, law, kind: int, period: float) -> None:
        """ThesisLaw and its subclasses: the DistributedAdaptiveAgent's matrices and the law's settings."""
        agent = reference_agent(law)
        Phi, Gam = agent._reference_step(float(period))
        a.K1 = self._doubles(agent.K1[0])
        a.K2 = float(agent.K2[0, 0])
        a.C = self._doubles(agent.C[0])
        a.Phi = self._doubles(Phi)
        a.Gam = self._doubles(Gam[:, 0])
        a.P = self._doubles(agent.P)
        a.Bbar = self._doubles(agent.Bbar[:, 0])
        a.Gamma = self._doubles(agent.Gamma)
        a.eps, a.w_max = agent.eps, agent.W_max
        a.substep_fraction, a.max_substeps = agent.weight_substep_fraction, agent.max_weight_substeps
        if kind in LEAKY:  # what _LeakyAgent.leak_rates uses: its own leak_kind and leak_gain
            a.law = LAW_KINDS["sigma_mod"] if agent.leak_kind == "sigma" else LAW_KINDS["e_mod"]
            a.leak = float(agent.leak_gain)
        if kind == LAW_KINDS["friction_comp"]:
            # compensation_voltage: coulomb_n * volts_per_newton * tanh(v / v_s), left to right
            a.fc_gain = law.coulomb_guess_n * law._volts_per_newton
            a.fc_speed = law.smoothing_velocity_m_s
            a.vel_index = int(law._velocity_index)
        if kind == LAW_KINDS["dob"]:  # DisturbanceObserverLaw.setup's own numbers
            a.vel_index = int(law.velocity_index)
            a.dob_ad = self._doubles(law.ad_v)
            a.dob_bd, a.dob_alpha, a.dob_beta = law.bd_v, law.alpha, law.beta
            a.dob_gain, a.dob_max, a.u_limit = law.compensation_gain, law.max_compensation_v, law.voltage_limit
        if kind == LAW_KINDS["super_twisting"]:  # SuperTwistingLaw.setup's own numbers
            a.st_k1, a.st_k2, a.st_b = law.k1, law.k2, law.b
            a.st_r = self._doubles(law.r)
            a.st_equivalent = int(law.equivalent_control)

    def _filter(self, template, lay: "FilterLayout") -> FilterStruct:
        """kernel.c's mjbFilter from the reference filter's own numbers (its models, pairs, coefficients)."""
        f = FilterStruct()
        f.npair = lay.npair
        f.pair_left = self._ints([left for left, _ in template.pairs])
        f.pair_right = self._ints([right for _, right in template.pairs])
        f.right_pair = self._ints([-1 if p is None else p for p in template.right_pair])
        f.left_pair = self._ints([-1 if p is None else p for p in template.left_pair])
        f.start = self._doubles(template.starts)
        f.half_len = self._doubles(template.half_lengths)
        f.upper_x = self._doubles(template.upper_x)
        rows = []
        for model in template.models:
            if model.has_pendulum:
                rows.append([1.0, model.J_eq, model.B_e, model.b_u, model.m, model.l, model.J_p, model.B_p, model.g])
            else:
                rows.append([0.0, model.J_eq, model.B_e, model.b_u, 0.0, 0.0, 0.0, 0.0, 0.0])
        f.model = self._doubles(rows)
        f.rate_a = self._doubles(template.rate_filter.a)
        f.rate_b = self._doubles(template.rate_filter.b)
        f.vel_a = self._doubles(template.velocity_filter.a)
        f.vel_b = self._doubles(template.velocity_filter.b)
        f.half_track, f.alpha, f.brake = template.half_track_m, template.alpha, template.brake
        f.spacing_m = template.parts.spacing_m if template.spacing else 0.0
        f.resolution = template.resolution_m
        f.episode_gap = template.parts.episode_gap_s
        f.spacing = int(template.spacing)
        f.capacity = lay.capacity
        f.off = lay.off
        f.off_ring = lay.ring
        return f

    def _doubles(self, values) -> int:
        array = np.ascontiguousarray(np.array(values, dtype=np.float64).reshape(-1))
        self._keep.append(array)
        return array.ctypes.data

    def _ints(self, values) -> int:
        array = np.ascontiguousarray(np.array(list(values) or [0], dtype=np.intc).reshape(-1))
        self._keep.append(array)
        return array.ctypes.data

    @property
    def address(self) -> int:
        return ctypes.addressof(self.net)

    def initial_state(self, agents: list, data, magic: float, owner: int) -> np.ndarray:
        """A fresh state vector: the laws' present states (and the messages they start with,
        ``initial_message()``), leader y0 = 0, filters at rest on ``data``."""
        L = self.layout
        state = np.zeros(L.size)
        state[L.magic] = magic
        state[L.owner] = owner
        state[L.tick] = -1.0
        state[L.y0] = 0.0
        exact = data.qpos[self.qpos_adr]
        # CartSensors.reset: the filters start at rest on the (quantized) positions
        positions = exact.copy() if self.ideal else quantize(exact, self.resolution)
        state[L.prev : L.prev + L.nchan] = positions
        state[L.vel : L.vel + L.nchan] = 0.0
        state[L.prev2 : L.prev2 + L.nchan] = positions  # SecondOrderDerivativeFilter.reset
        state[L.vel2 : L.vel2 + L.nchan] = 0.0
        self._filter_initial(state, data)
        for law, kind, lay in zip(agents, self.kinds, L.agents):
            agent = reference_agent(law)
            if agent is not None:
                state[lay.xr : lay.xr + lay.n] = agent.xr
                state[lay.zr] = agent.zr
                state[lay.z] = agent.z
                state[lay.w : lay.w + lay.s] = agent.W_hat[:, 0]
                if kind == LAW_KINDS["friction_comp"]:
                    state[lay.aux] = law._u_fc
                elif kind == LAW_KINDS["dob"]:
                    state[lay.aux : lay.aux + 4] = (law.d_hat, law.u_dob, law.prediction, float(law.has_prediction))
                elif kind == LAW_KINDS["super_twisting"]:
                    state[lay.aux : lay.aux + 3] = (law.v, law.u_st, law.s)
                elif kind == L1:
                    q = lay.n + 1
                    state[lay.aux : lay.aux + q] = law.xi_hat
                    state[lay.aux + q : lay.aux + q + 4] = (law.eta, law.u_ad, law.error_norm, float(law.active))
            elif kind == LAW_KINDS["consensus"]:
                state[lay.z] = law.z
                state[lay.aux] = float(law.initial_message())
                state[lay.aux + 1] = law.r
            elif kind == LAW_KINDS["learned"]:
                state[lay.z] = law.z
                state[lay.aux] = float(law.initial_message())
                state[lay.aux + 1] = law.r
                state[lay.aux + 2] = law.policy.u_res
            else:  # lqr_centralized (its z_all too) or external: the message it starts with
                state[lay.aux] = float(law.initial_message())
                if kind != EXTERNAL:
                    state[lay.aux + 1 : lay.aux + lay.naux] = law.z
        return state

    def _filter_initial(self, state: np.ndarray, data) -> None:
        """The safety filter's state at the run's start (CbfSafetyFilter's fresh counters and
        ``reset(data)``: the range sensors' rate filters at rest on the initial readings)."""
        F, lay = self.safety_template, self.filter_layout
        if F is None:
            return
        state[lay.off : lay.off + lay.size] = 0.0
        if F.pairs:
            gaps = F._read_gaps(F._true_gaps(F._true_positions(data)))
            state[lay.gaps : lay.gaps + lay.npair] = gaps
        for k in range(lay.nagent):
            a = lay.agent(k)
            state[a + FA["min_end"]] = np.inf
            state[a + FA["min_spacing"]] = np.inf
