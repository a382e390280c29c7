"""The compiled kernel's law kinds (mjbench/fast/laws.py, kernel.c) against the Python laws.

Every built-in law the kernel implements (thesis, sigma_mod, e_mod, friction_comp with and
without adaptation, consensus, lqr_centralized, l1_adaptive), with non-default settings, gives the Python
reference's trajectory bit for bit on this machine: voltages, outputs, reference outputs,
messages, weight norms (NaN for laws without adaptive weights), the declared fields of every
law (``AgentStateView.log()`` against ``law.log()``), the final controller states and the C
log against the Recorder. With faults too (every one of the 13 kinds under some non-thesis
law), across a state save/restore, and on a network with mixed laws. A law the kernel does
not implement exactly (a user's subclass of a built-in, an unknown law) is refused by name.

Runs are short (3 s of the paper scenario at most) to keep this file under a minute.
"""

import mujoco
import numpy as np
import pytest
from fast_path import fast_path_or_skip

fast = fast_path_or_skip("the compiled controller needs a C compiler")

from mjbench.control.agent_law import DistributedAdaptiveAgent  # noqa: E402
from mjbench.control.network_setup import make_agents  # noqa: E402
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts  # noqa: E402
from mjbench.errors import MjbenchInputError  # noqa: E402
from mjbench.fast.laws import kernel_agents  # noqa: E402
from mjbench.laws.api import Command, Law, LogField  # noqa: E402
from mjbench.laws.build import make_laws  # noqa: E402
from mjbench.laws.thesis import FrictionCompensationLaw, SigmaModificationLaw, ThesisLaw  # noqa: E402
from mjbench.platform.builder import build_plant  # noqa: E402
from mjbench.scenario import load_scenario  # noqa: E402
from mjbench.sim.callbacks import control_callback  # noqa: E402
from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher  # noqa: E402
from mjbench.sim.recorder import Recorder  # noqa: E402
from mjbench.runner import make_dispatcher, run_scenario  # noqa: E402

FastNetworkDispatcher = fast.FastNetworkDispatcher
PAPER = "scenarios/paper.yaml"
SHORT = ["duration=3", "analysis.window_start_s=0.5", "leader.command.start_s=0.2", "leader.command.half_period_s=0.8",
         "adaptation.mode=switch", "adaptation.switch_time_s=0.6"]
LAWS = {
    "thesis_sampled_loop": ["controller.law=thesis", "controller.law_settings={reference_discretization: sampled_loop}"],
    "sigma_mod": ["controller.law=sigma_mod",
                  "controller.law_settings={sigma: 0.2, reference_discretization: sampled_loop}"],
    "e_mod": ["controller.law=e_mod"],
    "friction_comp": ["controller.law=friction_comp"],
    "friction_comp_adaptive": ["controller.law=friction_comp",
                               "controller.law_settings={adaptive: true, coulomb_guess_n: 0.8, smoothing_velocity_m_s: 0.02}"],
    "consensus": ["controller.law=consensus"],
    "dob": ["controller.law=dob", "controller.law_settings={bandwidth_hz: 3.0, compensation_gain: 0.9, max_compensation_v: 0.6}"],
    "super_twisting": ["controller.law=super_twisting",
                       "controller.law_settings={force_rate_bound_n_per_s: 20.0, integral_margin: 1.5, proportional_margin: 1.2}"],
    "super_twisting_plain": ["controller.law=super_twisting",
                             "controller.law_settings={equivalent_control: false, reference_discretization: sampled_loop}"],
    "lqi": ["controller.law=lqi", "controller.law_settings={max_angle_rad: 0.03, max_voltage_v: 1.5}"],
    "lqr_centralized": ["controller.law=lqr_centralized",
                        "controller.law_settings={max_formation_m: 0.1, max_voltage_v: 0.7}"],
    "learned": ["controller.law=learned",
                "controller.law_settings={weights: tests/data/learned_test_policy.npz, residual_scale: 0.8}"],
    "l1_adaptive": ["controller.law=l1_adaptive",
                    "controller.law_settings={adaptation_gain: 30000.0, filter_bandwidth_hz: 40.0, theta_max_scale: 0.8}"],
}
ROWS = ("qpos", "qvel", "act", "ctrl", "commanded", "weight_norms", "references", "messages", "leader", "measurements")
SERIES = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad", "voltage_v",
          "weight_norm", "adaptation_on")
RECORD_EVERY = 10  # outputs.record_period_s / control.period_s of the paper scenario


def _scenario(case: str, extra=()):
    return load_scenario(PAPER, SHORT + LAWS[case] + list(extra))


def _dispatcher(scenario, compiled: bool, plant=None, laws=None):
    plant = plant or build_plant(plant_parts(scenario))
    graph = communication_graph(scenario)
    laws = make_laws(scenario) if laws is None else laws
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    if compiled:
        kernel_laws, reason = kernel_agents(laws)
        assert kernel_laws is not None, reason
        dispatcher = FastNetworkDispatcher(scenario, plant, graph, kernel_laws, schedule)
    else:
        dispatcher = NetworkDispatcher(scenario, plant, graph, laws, schedule)
    data = plant.make_data()
    dispatcher.start(data)
    return plant, dispatcher, data


def _trajectory(scenario, compiled: bool, steps: int, laws=None):
    """Step by step: the plant, the latest tick record and the weight norms; a Recorder (with the
    laws' fields) on the dispatcher, and the C log for the compiled one."""
    plant, dispatcher, data = _dispatcher(scenario, compiled, laws=laws)
    recorder = Recorder(plant, dispatcher.names, steps, RECORD_EVERY, data)
    dispatcher.on_tick = recorder
    if compiled:
        dispatcher.attach_log(steps // RECORD_EVERY + 1, RECORD_EVERY)
    rows = {name: [] for name in ROWS}
    with control_callback(dispatcher):
        for _ in range(steps):
            mujoco.mj_step(plant.model, data)
            latest = dispatcher.latest
            rows["qpos"].append(data.qpos.copy())
            rows["qvel"].append(data.qvel.copy())
            rows["act"].append(data.act.copy())
            rows["ctrl"].append(data.ctrl.copy())
            rows["commanded"].append(latest.commanded_voltages_v)
            rows["weight_norms"].append(dispatcher.weight_norms())
            rows["references"].append(latest.reference_outputs)
            rows["messages"].append(latest.messages)
            rows["leader"].append([latest.time_s, latest.leader_output_m, latest.command_m, latest.adaptation_on])
            rows["measurements"].append(np.concatenate(latest.measurements))
    return {name: np.array(v, dtype=float) for name, v in rows.items()}, dispatcher, recorder.series()


def _same_logs(ref_laws, got_laws):
    """law.log() of the Python laws equals the compiled views' log(), field by field, bit for bit."""
    for ref, got in zip(ref_laws, got_laws):
        a, b = ref.log(), got.log()
        assert a.keys() == b.keys() == {f.name for f in ref.fields}
        for key in a:
            assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key


def _same_series(ref, got, *, fields=True):
    for name in SERIES:
        assert np.array_equal(getattr(ref, name), getattr(got, name), equal_nan=True), name
    assert ref.agents == got.agents and ref.law == got.law
    if fields:
        assert ref.fields.keys() == got.fields.keys() and ref.field_units == got.field_units
        for key in ref.fields:
            assert np.array_equal(ref.fields[key], got.fields[key], equal_nan=True), key


@pytest.mark.parametrize("case", sorted(LAWS))
def test_each_law_kind_matches_the_python_law_bit_for_bit(case):
    scenario = _scenario(case)
    steps = 3000
    ref, ref_d, ref_series = _trajectory(scenario, False, steps)
    got, got_d, got_series = _trajectory(scenario, True, steps)
    for name in ROWS:
        assert np.array_equal(ref[name], got[name], equal_nan=True), name
    assert got_d.last_tick == ref_d.last_tick == steps - 1
    # the final controller states and the declared fields, as the Python laws log them
    _same_logs(ref_d.laws, got_d.agents)
    name = ref_d.law_name
    assert got_d.law_name == name == scenario.controller.law
    for law, view in zip(ref_d.laws, got_d.agents):
        assert view.fields == law.fields == type(law).fields
    # the Recorder on the views equals the Recorder on the laws; the C log equals its standard columns
    _same_series(ref_series, got_series)
    _same_series(ref_series, got_d.log_series(), fields=False)
    # what the run exercised: carts moving, and the weights as the law has them
    assert np.ptp(got["qpos"], axis=0).max() > 0.005
    norms = got["weight_norms"]
    if name in ("consensus", "lqi", "lqr_centralized", "learned"):
        assert np.isnan(norms).all() and np.isnan(got_series.weight_norm).all()
        assert not got["leader"][:, 3].any()  # no adaptation_on for a law without adaptation
    elif case == "friction_comp":
        assert (norms == 0.0).all() and not got["leader"][:, 3].any()  # W_hat exists, never adapted
        assert np.abs(got_series.fields["agent1/u_friction_v"]).max() > 0.1
    elif name == "super_twisting":
        assert (norms == 0.0).all() and not got["leader"][:, 3].any()  # W_hat exists, never adapted
        assert np.abs(got_series.fields["agent1/u_st_v"]).max() > 0.05 and np.abs(got_series.fields["agent1/v_v"]).max() > 0.0
    elif case == "dob":
        assert (norms == 0.0).all() and not got["leader"][:, 3].any()  # W_hat exists, never adapted
        u_dob = got_series.fields["agent1/u_dob_v"]
        assert np.abs(u_dob).max() == 0.6 and 0.1 < np.abs(u_dob).mean() < 0.6  # the bound acted, and not always
    else:
        assert norms[:600].max() == 0.0 and norms[-1].min() > 0.0  # on from the switch at 0.6 s
    if name in ("consensus", "lqi", "learned"):  # it tracks the neighbours' average of the broadcast outputs y_j
        assert np.array_equal(got_series.reference_output_m[:, 0], got_series.fields["agent1/r_m"])


def test_the_runner_takes_the_compiled_kernel_for_every_law_with_auto_and_fast():
    for case in LAWS:
        for implementation in ("auto", "fast"):
            scenario = _scenario(case, [f"controller.implementation={implementation}"])
            plant = build_plant(plant_parts(scenario))
            schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
            dispatcher = make_dispatcher(scenario, plant, communication_graph(scenario), make_laws(scenario), schedule)
            assert isinstance(dispatcher, FastNetworkDispatcher), case
            assert dispatcher.law_name == scenario.controller.law
            del dispatcher


FAULT_RUNS = {
    # the adverse scenarios with the consensus law (fault windows moved into the short run)
    "consensus_link_delay": ("scenarios/adverse/link_delay.yaml", "consensus",
                             ["faults.0.start_s=0.5", "faults.0.end_s=2.5", "faults.0.delay_s=0.3"]),
    "consensus_sensor_noise": ("scenarios/adverse/sensor_noise.yaml", "consensus",
                               ["faults.0.start_s=0.5", "faults.0.end_s=2.5"]),
    # the other 11 kinds spread over the other non-thesis laws
    "lqr_centralized": (PAPER, "lqr_centralized", [
        "faults=[{kind: link_loss, sender: leader, receiver: agent1, probability: 0.6, start_s: 0.5, end_s: 2.5},"
        " {kind: sensor_dropout, agent: agent1, channel: position, probability: 0.5, start_s: 0.8},"
        " {kind: actuator_deadzone, agent: agent3, width_v: 0.5, start_s: 0.6, end_s: 2.0}]"]),
    "e_mod": (PAPER, "e_mod", [
        "faults=[{kind: sensor_stuck, agent: agent3, channel: angle, start_s: 0.8, end_s: 1.6},"
        " {kind: false_reference, agent: agent1, offset_m: 0.03, start_s: 1.0, end_s: 2.0},"
        " {kind: link_cut, sender: agent2, receiver: agent3, start_s: 0.7, end_s: 2.2},"
        " {kind: actuator_saturation, agent: agent1, limit_v: 2.0, start_s: 0.9}]"]),
    "friction_comp": (PAPER, "friction_comp", [
        "controller.law_settings={adaptive: true}",
        "faults=[{kind: sensor_bias, agent: agent2, channel: position, value: 0.002, start_s: 0.5, end_s: 2.0},"
        " {kind: sensor_drift, agent: agent1, channel: angle, rate_per_s: 0.002, start_s: 1.0},"
        " {kind: actuator_gain, agent: agent3, gain: 0.6, start_s: 0.7, end_s: 2.4},"
        " {kind: actuator_bias, agent: agent2, volts: 0.8, start_s: 1.2, end_s: 2.6}]"]),
}


def _without_field_summaries(metrics: dict) -> dict:
    """The metrics less metrics["law"]["fields"] (the declared fields' summaries): the runner's
    compiled path logs the standard columns only (the C log), so a run without sinks has no fields."""
    out = dict(metrics)
    if "law" in out:
        out["law"] = {key: value for key, value in out["law"].items() if key != "fields"}
    return out


@pytest.mark.parametrize("case", sorted(FAULT_RUNS))
def test_faults_with_non_thesis_laws_match_the_reference_bit_for_bit(case):
    path, law, extra = FAULT_RUNS[case]
    overrides = SHORT + [f"controller.law={law}", *extra]
    ref = run_scenario(load_scenario(path, overrides + ["controller.implementation=reference"]), progress=False)
    got = run_scenario(load_scenario(path, overrides + ["controller.implementation=auto"]), progress=False)
    assert got.implementation == "fast" and ref.implementation == "reference" and got.law == ref.law == law
    _same_series(ref.series, got.series, fields=False)  # the runner's compiled path keeps the standard columns
    assert [e.to_dict() for e in got.events] == [e.to_dict() for e in ref.events]
    assert _without_field_summaries(got.metrics) == _without_field_summaries(ref.metrics)
    assert got.ended["state"] == "completed"
    starts = [e for e in got.events if e.kind == "fault_start"]
    assert len(starts) == len(load_scenario(path, overrides).faults)


@pytest.mark.parametrize("case", ["consensus", "lqr_centralized", "friction_comp", "dob", "super_twisting"])
def test_state_restore_rewinds_the_law(case):
    """The law's states (consensus' z, r and message, the LQR's N integrators, the compensator's
    voltage) live in userdata: mj_setState of a saved state repeats the trajectory."""
    scenario = _scenario(case)
    _, probe, _ = _dispatcher(scenario, True)
    plant = fast.plant_with_userdata(build_plant(plant_parts(scenario)), probe.state_size)
    del probe
    plant, dispatcher, data = _dispatcher(scenario, True, plant=plant)
    assert dispatcher.state_in_userdata
    spec = mujoco.mjtState.mjSTATE_INTEGRATION
    saved = np.empty(mujoco.mj_stateSize(plant.model, spec))
    with control_callback(dispatcher):
        mujoco.mj_step(plant.model, data, 700)
        mujoco.mj_getState(plant.model, data, saved, spec)
        mujoco.mj_step(plant.model, data, 500)
        first = (data.qpos.copy(), dispatcher.state.copy(), [view.log() for view in dispatcher.agents])
        mujoco.mj_setState(plant.model, data, saved, spec)
        assert dispatcher.last_tick == 699
        mujoco.mj_step(plant.model, data, 500)
    assert np.array_equal(data.qpos, first[0]) and np.array_equal(dispatcher.state, first[1])
    for before, view in zip(first[2], dispatcher.agents):
        after = view.log()
        assert all(np.array_equal(before[key], after[key]) for key in before)
    assert np.abs(dispatcher.agents[0].z).max() > 0.0  # the law's state did move


def test_a_network_of_mixed_laws_matches_the_reference():
    """The law kind is per agent: a thesis, a consensus and an e_mod agent on one network."""
    scenario = _scenario("thesis_sampled_loop", ["adaptation.mode=on"])

    def laws():
        return {"agent1": make_laws(scenario, "thesis")["agent1"], "agent2": make_laws(scenario, "consensus")["agent2"],
                "agent3": make_laws(scenario, "e_mod")["agent3"]}

    ref, ref_d, ref_series = _trajectory(scenario, False, 1500, laws())
    got, got_d, got_series = _trajectory(scenario, True, 1500, laws())
    for name in ROWS:
        assert np.array_equal(ref[name], got[name], equal_nan=True), name
    _same_logs(ref_d.laws, got_d.agents)
    _same_series(ref_series, got_series)
    assert np.isnan(got["weight_norms"][:, 1]).all() and got["weight_norms"][-1, [0, 2]].min() > 0.0


def test_centralized_lqr_on_five_carts_dot_products_longer_than_sixteen():
    """With 5 carts the LQR row has 21 entries: OpenBLAS's ddot sums them in SIMD blocks whose
    order depends on the CPU's micro-kernel. The kernel follows the SkylakeX one (this machine:
    bit for bit); elsewhere it differs by round-off, hence 1e-12 relative here."""
    from mjbench.scenario.generators import n_cart_scenario

    base = load_scenario(PAPER, ["leader.command.start_s=0.1", "leader.command.half_period_s=0.4",
                                 "controller.law=lqr_centralized"])
    scenario = n_cart_scenario(5, graph="random", base=base, seed=3, extra_edges=2)
    ref, _, _ = _trajectory(scenario, False, 800)
    got, got_d, _ = _trajectory(scenario, True, 800)
    assert got_d.agents[0].row.size == 16 + 5
    for name in ("qpos", "qvel", "ctrl", "commanded", "references", "messages", "measurements"):
        scale = np.max(np.abs(ref[name]))
        assert np.max(np.abs(ref[name] - got[name])) <= 1e-12 * scale, name
    assert np.abs(got["commanded"]).max() > 0.5  # the law did act


# --- what the kernel refuses ----------------------------------------------------------------------


class TunedSigmaModificationLaw(SigmaModificationLaw):
    """A user's subclass: same name, different law (an extra voltage)."""

    def extra_voltage(self, inputs):
        return 0.1


class UnknownLaw(Law):
    name = "my_unknown_law"
    fields = (LogField("u", "V"),)

    def step(self, inputs):
        return Command(0.0, 0.0, 0.0)


class AgentSubclass(DistributedAdaptiveAgent):
    """A bare agent with different math would run as the thesis law if accepted by isinstance."""


def test_the_kernel_refuses_a_subclass_of_a_built_in_law_and_an_unknown_law():
    scenario = _scenario("sigma_mod")
    plant = build_plant(plant_parts(scenario))
    graph = communication_graph(scenario)
    schedule = AdaptationSchedule(scenario.adaptation.mode, scenario.adaptation.switch_time_s)
    for cls, label in ((TunedSigmaModificationLaw, "sigma_mod"), (UnknownLaw, "my_unknown_law")):
        laws = make_laws(scenario, cls)
        compiled, reason = kernel_agents(laws)
        assert compiled is None and f"law {label!r}" in reason and "agent1" in reason
        with pytest.raises(ValueError, match=label):  # nor directly: never run as another law
            FastNetworkDispatcher(scenario, plant, graph, laws, schedule)
        for implementation, expect in (("auto", NetworkDispatcher), ("fast", None)):
            s = scenario.model_copy(update={"controller": scenario.controller.model_copy(
                update={"implementation": implementation})})
            if expect is None:
                with pytest.raises(MjbenchInputError, match=label):
                    make_dispatcher(s, plant, graph, laws, schedule)
            else:
                assert type(make_dispatcher(s, plant, graph, laws, schedule)) is expect
    # one law of a kind the kernel lacks among kernel laws is enough to refuse the whole network
    mixed = make_laws(scenario)
    mixed["agent3"] = make_laws(scenario, TunedSigmaModificationLaw)["agent3"]
    compiled, reason = kernel_agents(mixed)
    assert compiled is None and "agent3" in reason
    # a bare agent of a subclass is refused too; the built-in ones are all accepted
    bare = make_agents(plant_parts(scenario), gain_settings(scenario))
    assert kernel_agents(bare)[0] == bare
    odd = dict(bare, agent2=AgentSubclass.__new__(AgentSubclass))
    odd["agent2"].__dict__.update(bare["agent2"].__dict__)
    compiled, reason = kernel_agents(odd)
    assert compiled is None and "AgentSubclass" in reason
    for cls in (ThesisLaw, FrictionCompensationLaw):
        assert kernel_agents(make_laws(scenario, cls))[0] is not None
