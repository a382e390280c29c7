"""N-cart scenarios and graph generators, and the fast controller on them."""

import mujoco
import numpy as np
import pytest

from mjbench.control.network_setup import design_report
from mjbench.scenario.parts import communication_graph, gain_settings, plant_parts
from mjbench.control.graph import random_spanning_tree, star
from mjbench.errors import MjbenchInputError
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.scenario.generators import n_cart_scenario
from fast_path import fast_path_or_skip

NAMES = [f"a{k}" for k in range(9)]


def test_star_is_a_two_level_tree_from_the_leader():
    g = star(NAMES)
    assert g.leader_connected == {"a0"}
    assert all(g.in_neighbours(n) == ("a0",) for n in NAMES[1:])
    assert g.satisfies_assumption4 and g.rho_FA() == 0.0


@pytest.mark.parametrize("seed", [0, 1, 7])
def test_random_spanning_tree_reaches_everyone_and_is_deterministic(seed):
    g = random_spanning_tree(NAMES, seed, extra_edges=6)
    assert g.satisfies_assumption4
    assert g.rho_FA() < 1.0
    assert len(g.edges) == len(NAMES) - 1 + 6
    assert g == random_spanning_tree(NAMES, seed, extra_edges=6)


def test_random_spanning_trees_differ_between_seeds():
    assert len({random_spanning_tree(NAMES, seed).edges for seed in range(5)}) > 1


def test_n_cart_scenarios_fit_build_and_pass_their_design_checks():
    base = load_scenario("scenarios/paper.yaml")
    for n, graph in [(1, "chain"), (3, "chain"), (6, "ring"), (12, "star"), (24, "random")]:
        s = n_cart_scenario(n, graph=graph, base=base)
        assert len(s.platform.carts) == n
        assert [c.pendulum for c in s.platform.carts][:3] == ["long", "none", "medium"][:n]
        assert not design_report(communication_graph(s), plant_parts(s), gain_settings(s)).violations()
        plant = build_plant(plant_parts(s))
        assert plant.model.nu == n
        assert communication_graph(s).satisfies_assumption4
    three = n_cart_scenario(3, base=base)
    assert three.platform.track_length_m == base.platform.track_length_m
    assert [c.position_m for c in three.platform.carts] == [c.position_m for c in base.platform.carts]
    with pytest.raises(MjbenchInputError, match="graph must be one of"):
        n_cart_scenario(3, graph="mesh")


def test_fast_controller_matches_reference_on_a_random_six_cart_network():
    from mjbench.control.network_setup import make_agents
    from mjbench.sim.callbacks import control_callback
    from mjbench.sim.dispatcher import AdaptationSchedule, NetworkDispatcher

    fast = fast_path_or_skip("the fast controller needs a C compiler")
    base = load_scenario("scenarios/paper.yaml", ["leader.command.start_s=0.1", "leader.command.half_period_s=0.4"])
    scenario = n_cart_scenario(6, graph="random", base=base, seed=3, extra_edges=4)
    out = []
    for cls in (NetworkDispatcher, fast.FastNetworkDispatcher):
        plant = build_plant(plant_parts(scenario))
        d = cls(scenario, plant, communication_graph(scenario), make_agents(plant_parts(scenario), gain_settings(scenario)), AdaptationSchedule("on"))
        data = plant.make_data()
        d.start(data)
        rows = []
        with control_callback(d):
            for _ in range(600):
                mujoco.mj_step(plant.model, data)
                rows.append(np.concatenate([data.qpos, data.ctrl, d.weight_norms()]))
        out.append(np.array(rows))
    assert np.max(np.abs(out[0] - out[1])) <= 1e-12
    assert np.abs(out[1][-1, -6:]).max() > 0.0
