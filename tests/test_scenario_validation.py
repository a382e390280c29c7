"""Strict scenario validation: errors name the key path and what is allowed."""

import pytest

from mjbench.errors import MjbenchInputError
from mjbench.scenario import load_scenario, load_scenario_text


def _error(text, overrides=()):
    with pytest.raises(MjbenchInputError) as info:
        load_scenario_text(text, source="s.yaml", overrides=overrides)
    return str(info.value)


def test_defaults_are_the_thesis_platform():
    s = load_scenario_text("")
    assert [c.name for c in s.platform.carts] == ["agent1", "agent2", "agent3"]
    assert [c.pendulum for c in s.platform.carts] == ["long", "none", "medium"]
    assert s.platform.track_length_m == 1.02


@pytest.mark.parametrize(
    "text, expected",
    [
        ("durration: 5", "s.yaml: durration: unknown key; allowed here: name, description, duration"),
        ("duration: -1", "s.yaml: duration: Input should be greater than 0"),
        ("duration: '5'", "s.yaml: duration: Input should be a valid number"),
        ("platform: {carts: [{name: a, position_m: 0, mass_kg: -0.5}]}", "platform.carts.0.mass_kg: Input should be greater than 0"),
        ("uncertainty: {friction: {coulomb_n: -1}}", "uncertainty.friction.coulomb_n: Input should be greater than or equal to 0"),
        ("uncertainty: {friction: {static_n: 0.5}}", "static_n (0.5) must be >= coulomb_n (1.0)"),
        ("physics: {timestep_s: 0}", "physics.timestep_s: Input should be greater than 0"),
        ("control: {period_s: 0.0015}", "must be a whole multiple of physics.timestep_s"),
        ("platform: {carts: [{name: a, position_m: 0.5}]}", "does not fit between the end stops"),
        ("platform: {carts: [{name: a, position_m: 0}, {name: b, position_m: 0.05}]}", "overlap"),
        ("platform: {carts: [{name: a, position_m: 0}, {name: a, position_m: 0.3}]}", "cart names must be unique"),
        ("platform: {carts: [{name: a, position_m: 0, pendulum: short}]}", "unknown pendulum 'short'"),
        ("uncertainty: {carts: {ghost: {}}}", "uncertainty.carts names unknown carts ['ghost']"),
        ("[1, 2]", "a scenario must be a mapping"),
        ("duration: [", "malformed YAML at line"),
        ("x: !!python/object/apply:os.system [echo hi]", "malformed YAML"),
    ],
)
def test_bad_scenarios_are_refused_with_the_key_path(text, expected):
    assert expected in _error(text)


def test_error_is_one_line_per_problem():
    message = _error("duration: -1\nseed: -3")
    assert len(message.splitlines()) == 2


def test_scientific_notation_without_a_dot_is_a_number():
    s = load_scenario_text("uncertainty: {friction: {bristle_stiffness_n_per_m: 2e5}}")
    assert s.uncertainty.friction.bristle_stiffness_n_per_m == 2e5


def test_overrides_by_index_and_by_cart_name_parse_yaml():
    s = load_scenario_text(
        "",
        overrides=["platform.carts.agent3.mass_kg=0.6", "platform.carts.0.pendulum=medium", "uncertainty.cable.stiffness_n_per_m=1e-1"],
    )
    assert s.platform.carts[2].mass_kg == 0.6
    assert s.platform.carts[0].pendulum == "medium"
    assert s.uncertainty.cable.stiffness_n_per_m == 0.1


@pytest.mark.parametrize(
    "override, expected",
    [
        ("duration", "expected key.path=value"),
        ("platform.carts.ghost.mass_kg=1", "no list item 'ghost'"),
        ("duration.x=1", "duration is a value, not a section"),
        ("seed=__import__('os')", "seed: Input should be a valid integer"),
    ],
)
def test_bad_overrides(override, expected):
    assert expected in _error("duration: 5", [override])


def test_per_cart_uncertainty_overrides_and_nominal_switches_everything_off():
    s = load_scenario_text("uncertainty: {carts: {agent3: {friction: {coulomb_n: 0.3, static_n: 0.5}}}}")
    assert s.uncertainty.friction_for("agent3").coulomb_n == 0.3
    assert s.uncertainty.friction_for("agent1").coulomb_n == 1.0
    n = s.nominal()
    assert n.uncertainty.friction_for("agent3") is None and n.uncertainty.cable_for("agent1") is None
    assert n.sensors.ideal


def test_missing_file(tmp_path):
    with pytest.raises(MjbenchInputError, match="scenario file not found"):
        load_scenario(tmp_path / "nope.yaml")
