"""The laws' tunable settings (``Law.tunables``, ``law_tunables``, ``mjbench laws --tunables``).

Every built-in law declares what a hyperparameter search may change; each declared name is a
keyword of the law's ``__init__`` whose default (the untuned law) lies in its range. The new
settings do what they say (Gamma = k Gamma_W, W_max = k w_max, the reference model's time
scale in closed form, the consensus gains), leave the law bit for bit as before at 1.0, and
the compiled kernel follows them bit for bit (it reads the numbers from the set-up laws).
Runs are 1.5-2 s of the paper scenario.
"""

from __future__ import annotations

import copy
import inspect
import subprocess
import sys
import textwrap
from pathlib import Path

import mujoco
import numpy as np
import pytest
import scipy.linalg

from mjbench.control.agent_law import DistributedAdaptiveAgent
from mjbench.control.design import lyapunov_P, reference_model_matrices
from mjbench.laws import LawError, Tunable
from mjbench.laws.api import Law
from mjbench.laws.build import agent_contexts
from mjbench.laws.centralized import CentralizedLQRLaw
from mjbench.laws.consensus import ConsensusLaw
from mjbench.laws.registry import _builtins, instantiate, law_tunables
from mjbench.laws.thesis import EModificationLaw, FrictionCompensationLaw, SigmaModificationLaw, ThesisLaw
from mjbench.scenario import load_scenario
from mjbench.scenario.parts import gain_settings, plant_parts

REPO = Path(__file__).resolve().parents[1]
PAPER = REPO / "scenarios" / "paper.yaml"
EXAMPLE = REPO / "examples" / "laws" / "pd_consensus.py"
THESIS_FAMILY = (ThesisLaw, SigmaModificationLaw, EModificationLaw, FrictionCompensationLaw)
EXPECTED = {  # the brief's table: name -> {setting: (low, high, log)}
    "thesis": {"gamma_scale": (0.1, 10, True), "w_max_scale": (0.25, 4, True), "reference_time_scale": (0.5, 2, True)},
    "sigma_mod": {"sigma": (1e-3, 1, True), "gamma_scale": (0.1, 10, True), "reference_time_scale": (0.5, 2, True)},
    "e_mod": {"sigma": (1e-2, 10, True), "gamma_scale": (0.1, 10, True), "reference_time_scale": (0.5, 2, True)},
    "friction_comp": {"coulomb_guess_n": (0, 3, False), "smoothing_velocity_m_s": (1e-3, 0.1, True),
                      "reference_time_scale": (0.5, 2, True)},
    "consensus": {"position_gain_scale": (0.25, 4, True), "integral_gain_scale": (0.25, 4, True)},
    "dob": {"bandwidth_hz": (0.2, 5, True), "compensation_gain": (0, 1.5, False), "max_compensation_v": (0.5, 10, True),
            "reference_time_scale": (0.5, 2, True)},
    "super_twisting": {"force_rate_bound_n_per_s": (1, 100, True), "integral_margin": (1.2, 10, True),
                       "proportional_margin": (1, 5, True), "reference_time_scale": (0.5, 2, True)},
    "lqi": {key: (d / 4, d * 4, True) for key, d in (
        ("max_position_m", 0.03), ("max_angle_rad", 0.02), ("max_velocity_m_s", 0.3), ("max_angular_rate_rad_s", 1.0),
        ("max_integral_m_s", 0.03), ("max_voltage_v", 1.0))},
    "lqr_centralized": {key: (d / 4, d * 4, True) for key, d in (
        ("max_position_m", 0.03), ("max_angle_rad", 0.02), ("max_velocity_m_s", 0.3), ("max_angular_rate_rad_s", 1.0),
        ("max_integral_m_s", 0.03), ("max_formation_m", 0.03), ("max_voltage_v", 1.0))},
    "learned": {"residual_scale": (0, 2, False)},
    "l1_adaptive": {"adaptation_gain": (1e3, 1e5, True), "filter_bandwidth_hz": (20, 100, True),
                    "theta_max_scale": (0.5, 1.5, True)},
}


@pytest.fixture(scope="module")
def contexts():
    scenario = load_scenario(PAPER)
    return scenario, agent_contexts(scenario), agent_contexts(scenario, information="global")


def _set_up(law, contexts):
    _, local, global_ = contexts
    chosen = global_ if type(law).information == "global" else local
    out = {}
    for name, context in chosen.items():
        instance = copy.deepcopy(law)
        instance.setup(context)
        out[name] = instance
    return out


# --- declarations ---------------------------------------------------------------------------------


def test_every_builtin_declares_its_tunables_with_defaults_inside_and_real_keywords(contexts):
    builtins = _builtins()
    assert set(builtins) == set(EXPECTED)
    for name, cls in builtins.items():
        declared = law_tunables(cls)  # raises a LawError for a keyword that is not there or a default outside
        assert {k: (t.low, t.high, t.log) for k, (t, _) in declared.items()} == EXPECTED[name], name
        params = inspect.signature(cls.__init__).parameters
        for key, (tunable, default) in declared.items():
            assert default == params[key].default and tunable.contains(default) and tunable.description, (name, key)
            # both ends are settings the law accepts, recorded as given, and it sets up with them
            for value in (tunable.low, tunable.high):
                law = instantiate(cls, {key: value})
                assert law.settings()[key] == value, (name, key)
                _set_up(law, contexts)
    assert "w_max_scale" not in law_tunables(SigmaModificationLaw)  # a leak has no projection bound
    assert "gamma_scale" not in law_tunables(FrictionCompensationLaw)  # its adaptation is off by default
    lqr = inspect.signature(CentralizedLQRLaw.__init__).parameters
    for key, (tunable, _) in law_tunables(CentralizedLQRLaw).items():
        assert tunable.low * 4 == pytest.approx(lqr[key].default) and tunable.high / 4 == pytest.approx(lqr[key].default)


def _law(tunables, default=0.5):
    class Bad(Law):
        name = "bad_plugin_law"

        def __init__(self, gain: float = default, other=1.0):
            self.gain = gain

    Bad.tunables = tunables
    return Bad


def test_a_bad_declaration_is_one_law_error_naming_the_law_and_the_setting():
    assert list(law_tunables(_law((Tunable("gain", 0.0, 1.0),)))) == ["gain"]
    cases = {
        (Tunable("gian", 0.0, 1.0),): "'gian' is not a keyword of its __init__",
        (Tunable("gain", 0.0, 0.4),): "'gain' has default 0.5 outside its range [0, 0.4]",
        (Tunable("gain", 0.0, 1.0), Tunable("gain", 0.0, 2.0)): "'gain' is declared twice",
        (Tunable("gain", 0.0, 4.0, integer=True),): "'gain' has default 0.5 is not a whole number",
        (Tunable("gain", 1.0, 4.0, integer=True),): "'gain' has default 0.5 outside its range [1, 4]",
        ("gain",): "Tunable objects",
    }
    for tunables, message in cases.items():
        with pytest.raises(LawError, match="law 'bad_plugin_law'") as error:
            law_tunables(_law(tunables))
        assert message in str(error.value) and "\n" not in str(error.value)

    class NoDefault(Law):
        name = "no_default"
        tunables = (Tunable("gain", 0.0, 1.0),)

        def __init__(self, gain):
            self.gain = gain

    with pytest.raises(LawError, match="'no_default': tunable setting 'gain' has no default"):
        law_tunables(NoDefault)


# --- what the settings do -------------------------------------------------------------------------


def test_gamma_and_w_max_scales_multiply_the_scenarios_values_exactly(contexts):
    _, local, _ = contexts
    for cls in (ThesisLaw, FrictionCompensationLaw):
        laws = _set_up(cls(gamma_scale=2.5, w_max_scale=0.3), contexts)
        for name, law in laws.items():
            c = local[name]
            assert np.array_equal(law.agent.Gamma, 2.5 * c.Gamma_W) and law.agent.W_max == 0.3 * c.w_max
    for cls in (SigmaModificationLaw, EModificationLaw):
        for name, law in _set_up(cls(gamma_scale=0.2), contexts).items():
            assert np.array_equal(law.agent.Gamma, 0.2 * local[name].Gamma_W)
            if cls is SigmaModificationLaw:  # the leak a_j = sigma_s Gamma_jj scales with it
                assert law.agent.leak_rates() == [law.sigma * float(0.2 * g) for g in np.diag(local[name].Gamma_W)]
        with pytest.raises(LawError, match="no setting 'w_max_scale'"):
            instantiate(cls, {"w_max_scale": 2.0})


@pytest.mark.parametrize("s", [0.5, 0.8, 1.7, 2.0])
def test_the_reference_time_scale_is_the_closed_form_of_time_scaling(contexts, s):
    """xi_r' = s (A_f xi_r + B_f mu): its exact step over T is the unscaled one over s T, and
    (s A_f)^T P + P (s A_f) = -Q gives P = P_1 / s; same steady state."""
    scenario, _, _ = contexts
    T = scenario.control.period_s
    for cls in THESIS_FAMILY:
        base, scaled = _set_up(cls(), contexts), _set_up(cls(reference_time_scale=s), contexts)
        for name in base:
            a, b = scaled[name].agent, base[name].agent
            Phi, Gam = a._reference_step(T)
            Phi1, Gam1 = b._reference_step(s * T)
            assert np.allclose(Phi, Phi1, rtol=0, atol=1e-13 * np.abs(Phi1).max()), (cls.name, name)
            assert np.allclose(Gam, Gam1, rtol=0, atol=1e-13 * np.abs(Gam1).max()), (cls.name, name)
            assert np.allclose(a.P, b.P / s, rtol=0, atol=1e-12 * np.abs(b.P).max() / s), (cls.name, name)
            assert np.array_equal(a.A_f, s * b.A_f) and np.array_equal(a.B_f, s * b.B_f)
            # the poles are s times the unscaled ones, the steady state -A_f^-1 B_f the same
            assert np.allclose(np.sort_complex(np.linalg.eigvals(a.A_f)), np.sort_complex(s * np.linalg.eigvals(b.A_f)))
            assert np.allclose(np.linalg.solve(a.A_f, a.B_f), np.linalg.solve(b.A_f, b.B_f), atol=1e-12)
            assert np.array_equal(a.Gamma, b.Gamma) and a.W_max == b.W_max


def test_sampled_loop_refuses_a_time_scale(contexts):
    _, local, _ = contexts
    c = local["agent1"]
    with pytest.raises(ValueError, match="sampled_loop"):
        DistributedAdaptiveAgent.from_design(c.A, c.B, c.C, c.K1, c.K2, c.Gamma_W, c.w_max, c.projection_epsilon,
                                             reference_discretization="sampled_loop", reference_time_scale=1.5)
    m = reference_model_matrices(c.A, c.B, c.C, c.K1, c.K2)
    with pytest.raises(ValueError, match="sampled_loop"):
        DistributedAdaptiveAgent(m.A_m, m.B_m, m.C, c.K1, c.K2, np.eye(5), m.Bbar, c.Gamma_W, 0.1, 1.0,
                                 reference_discretization="sampled_loop", reference_time_scale=0.9)
    with pytest.raises(LawError, match="sampled_loop"):
        instantiate(ThesisLaw, {"reference_discretization": "sampled_loop", "reference_time_scale": 2.0})
    for bad in (0.0, -1.0, float("nan"), "2", True):
        with pytest.raises(LawError, match="reference_time_scale"):
            instantiate(ThesisLaw, {"reference_time_scale": bad})
        with pytest.raises(LawError, match="position_gain_scale"):
            instantiate(ConsensusLaw, {"position_gain_scale": bad})
    # sampled_loop at scale 1 is the old law
    assert _set_up(ThesisLaw("sampled_loop", reference_time_scale=1.0), contexts)["agent1"].agent.reference_time_scale == 1.0


def test_consensus_scales_k1_k2_and_the_feedforward_the_kernel_reads(contexts):
    _, local, _ = contexts
    for name, law in _set_up(ConsensusLaw(position_gain_scale=1.8, integral_gain_scale=0.4), contexts).items():
        c = local[name]
        K1 = 1.8 * np.asarray(c.K1, dtype=float).reshape(-1)
        assert np.array_equal(law.K1, K1) and law.K2 == 0.4 * float(c.K2[0, 0])
        assert law.feedforward == float(K1 @ np.asarray(c.C).reshape(-1))


def _old_agent(c):
    """The Table 2.1 agent as built before the settings existed (from_design of that code, unrolled)."""
    m = reference_model_matrices(c.A, c.B, c.C, c.K1, c.K2)
    A_f = np.block([[m.A_m, m.B_m], [m.C, np.zeros((1, 1))]])
    P = lyapunov_P(A_f, c.lyapunov_q_scale * np.eye(c.n_states + 1))
    return A_f, P


@pytest.mark.parametrize("cls", THESIS_FAMILY + (ConsensusLaw,))
def test_at_the_defaults_every_law_has_the_old_numbers_bit_for_bit(contexts, cls):
    scenario, local, _ = contexts
    T = scenario.control.period_s
    explicit = {k: 1.0 for k in inspect.signature(cls.__init__).parameters if k.endswith("_scale")}
    assert explicit  # each has its new settings
    for law in (_set_up(cls(), contexts), _set_up(cls(**explicit), contexts)):
        for name, one in law.items():
            c = local[name]
            if cls is ConsensusLaw:
                K1 = np.asarray(c.K1, dtype=float).reshape(-1)
                assert np.array_equal(one.K1, K1) and one.K2 == float(np.asarray(c.K2).reshape(()))
                assert one.feedforward == float(K1 @ np.asarray(c.C, dtype=float).reshape(-1))
                continue
            agent = one.agent
            A_f, P = _old_agent(c)
            n = c.n_states
            M = np.zeros((n + 2, n + 2))
            M[: n + 1, : n + 1] = A_f
            M[n, n + 1] = -1.0
            E = scipy.linalg.expm(M * T)
            Phi, Gam = agent._reference_step(T)
            assert np.array_equal(agent.A_f, A_f) and np.array_equal(agent.P, P)
            assert np.array_equal(Phi, E[: n + 1, : n + 1]) and np.array_equal(Gam, E[: n + 1, n + 1:])
            assert np.array_equal(agent.Gamma, c.Gamma_W) and agent.W_max == c.w_max
            assert agent.reference_time_scale == 1.0


def test_a_short_run_at_the_defaults_equals_the_bare_table_2_1_agents():
    """The thesis law (settings at 1.0, written out) against make_agents' bare agents, the
    path that predates the law API, on the reference dispatcher: the same trajectory bit for bit."""
    from mjbench.control.network_setup import make_agents
    from mjbench.scenario.parts import communication_graph
    from mjbench.laws.build import make_laws
    from mjbench.platform.builder import build_plant
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher

    scenario = load_scenario(PAPER, ["leader.command.start_s=0.2", "leader.command.half_period_s=0.6",
                                     "adaptation.mode=on", "controller.implementation=reference",
                                     "controller.law_settings={gamma_scale: 1, w_max_scale: 1.0, reference_time_scale: 1}"])
    runs = []
    for laws in (make_laws(scenario), make_agents(plant_parts(scenario), gain_settings(scenario))):
        plant = build_plant(plant_parts(scenario))
        schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
        dispatcher = NetworkDispatcher(scenario, plant, communication_graph(scenario), laws, schedule)
        data = plant.make_data()
        dispatcher.start(data)
        rows = []
        with control_callback(dispatcher):
            for _ in range(1500):
                mujoco.mj_step(plant.model, data)
                rows.append(np.concatenate([data.qpos, data.ctrl, dispatcher.weight_norms()]))
        runs.append(np.array(rows))
    assert np.array_equal(runs[0], runs[1])
    assert runs[0][-1, -3:].min() > 0.0 and np.ptp(runs[0][:, : plant.model.nq], axis=0).max() > 0.005  # adapted, moved


# --- the compiled kernel follows the settings --------------------------------------------------------

FAST_CASES = {
    "thesis": "controller.law_settings={gamma_scale: 3.0, w_max_scale: 0.4, reference_time_scale: 1.6}",
    "sigma_mod": "controller.law_settings={sigma: 0.3, gamma_scale: 0.5, reference_time_scale: 0.7}",
    "consensus": "controller.law_settings={position_gain_scale: 1.5, integral_gain_scale: 0.5}",
    "lqr_centralized": "controller.law_settings={max_angle_rad: 0.05}",
}


@pytest.mark.parametrize("law", sorted(FAST_CASES))
def test_the_kernel_matches_the_python_law_with_non_default_settings(law):
    from fast_path import fast_path_or_skip

    fast_path_or_skip("the compiled controller needs a C compiler")
    import test_fast_laws as parity  # its helpers: both dispatchers step by step, compared row by row

    scenario = load_scenario(PAPER, parity.SHORT + [f"controller.law={law}", FAST_CASES[law], "duration=2"])
    steps = 2000
    ref, ref_d, ref_series = parity._trajectory(scenario, False, steps)
    got, got_d, got_series = parity._trajectory(scenario, True, steps)
    for name in parity.ROWS:
        assert np.array_equal(ref[name], got[name], equal_nan=True), name
    parity._same_logs(ref_d.laws, got_d.agents)
    parity._same_series(ref_series, got_series)
    assert np.ptp(got["qpos"], axis=0).max() > 0.005
    first = ref_d.laws[0]
    settings = first.settings()
    for key, value in scenario.controller.law_settings.items():
        assert settings[key] == value
    if law in ("thesis", "sigma_mod"):  # the settings reached the agent the kernel reads, and it adapted
        assert first.agent.Gamma[0, 0] == settings["gamma_scale"] * first.context.Gamma_W[0, 0]
        assert first.agent.reference_time_scale == settings["reference_time_scale"]
        assert got["weight_norms"][-1].min() > 0.0


# --- the command line ------------------------------------------------------------------------------


def _cli(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *map(str, args)], cwd=cwd, capture_output=True,
                          text=True, timeout=300)


def test_laws_tunables_prints_each_laws_tunables_with_its_default(tmp_path, capsys):
    from mjbench.cli import main

    assert main(["laws", "--tunables"]) == 0
    out = capsys.readouterr().out.splitlines()
    thesis = next(i for i, line in enumerate(out) if line.startswith("thesis "))
    assert [line.strip() for line in out[thesis + 1 : thesis + 4]] == [
        f"{t.describe()} (default 1.0)" for t in ThesisLaw.tunables]
    assert out[thesis + 1].lstrip().startswith("gamma_scale in [0.1, 10] (log, float)")
    lqr = next(i for i, line in enumerate(out) if line.startswith("lqr_centralized "))
    assert out[lqr + 2].lstrip().startswith("max_angle_rad in [0.005, 0.08] (log, float)") and "(default 0.02)" in out[lqr + 2]
    assert main(["laws"]) == 0
    assert "gamma_scale" not in capsys.readouterr().out  # only with --tunables
    # a plugin declares them the same way (a subprocess: --plugin registers it for the whole process)
    done = _cli("laws", "--tunables", "--plugin", EXAMPLE, cwd=tmp_path)
    assert done.returncode == 0, done.stderr
    lines = done.stdout.splitlines()
    pd = next(i for i, line in enumerate(lines) if line.startswith("pd_consensus "))
    assert lines[pd + 1].lstrip().startswith("integral_gain in [-40, 0] (linear, float)") and "(default 0.0)" in lines[pd + 1]
    bare = tmp_path / "bare.py"
    bare.write_text("from mjbench.laws import Command, Law\n\nclass Bare(Law):\n    name = 'bare_law'\n\n"
                    "    def step(self, inputs):\n        return Command(0.0, 0.0)\n")
    done = _cli("laws", "--tunables", "--plugin", bare, cwd=tmp_path)
    lines = done.stdout.splitlines()
    assert lines[next(i for i, line in enumerate(lines) if line.startswith("bare_law ")) + 1].strip() == "(no tunables)"


def test_a_plugin_with_a_bad_declaration_gets_the_one_line_error(tmp_path):
    plugin = tmp_path / "bad_tunables.py"
    plugin.write_text(textwrap.dedent('''
        from mjbench.laws import Command, Law, Tunable

        class Leaky(Law):
            name = "leaky_plugin"
            tunables = (Tunable("gain", 1.0, 10.0, log=True),)

            def __init__(self, gain: float = 0.5):
                self.gain = gain

            def step(self, inputs):
                return Command(0.0, 0.0)
    '''))
    done = _cli("laws", "--tunables", "--plugin", plugin, cwd=tmp_path)
    assert done.returncode == 2 and done.stdout == ""
    assert done.stderr.strip().splitlines() == [
        "mjbench laws: error: law 'leaky_plugin': tunable setting 'gain' has default 0.5 outside its range [1, 10]"]


def test_every_draw_of_the_l1_laws_tunables_meets_its_l1_norm_condition_on_the_paper_scenario(contexts):
    """lambda = ||G||_L1 sqrt(n) theta_max_scale w_max grows as the filter's bandwidth falls and
    with the bound: the range's worst corner (lowest f_c, highest scale) is set up with the
    condition enforced on every agent, and lambda falls along the f_c range at the highest scale
    (so the corner is the worst); the corner with the scale at 2 would be refused (agent 3)."""
    from mjbench.laws.l1_adaptive import L1AdaptiveLaw

    declared = law_tunables(L1AdaptiveLaw)
    f_low, f_high = declared["filter_bandwidth_hz"][0].low, declared["filter_bandwidth_hz"][0].high
    k_high = declared["theta_max_scale"][0].high
    corner = _set_up(L1AdaptiveLaw(filter_bandwidth_hz=f_low, theta_max_scale=k_high), contexts)
    assert max(law.l1_condition for law in corner.values()) < 0.85
    along = [_set_up(L1AdaptiveLaw(filter_bandwidth_hz=f, theta_max_scale=k_high), contexts)
             for f in np.geomspace(f_low, f_high, 3)[1:]]
    for name in corner:
        lams = [corner[name].l1_condition] + [laws[name].l1_condition for laws in along]
        assert all(a > b for a, b in zip(lams, lams[1:])), (name, lams)
    with pytest.raises(LawError, match="L1-norm condition"):
        _set_up(L1AdaptiveLaw(filter_bandwidth_hz=f_low, theta_max_scale=2.0), contexts)
