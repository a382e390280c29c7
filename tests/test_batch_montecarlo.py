"""Monte Carlo with mujoco.batch: every batched run equals the single run of its scenario."""

import numpy as np
import pytest
from fast_path import fast_path_or_skip

from mjbench.errors import MjbenchInputError
from mjbench.scenario import load_scenario

fast_path_or_skip("the batched controller needs a C compiler")

from mjbench.batch import MonteCarlo, grid, random_variations, run_batch, with_overrides, with_seed  # noqa: E402
from mjbench.runner import run_scenario  # noqa: E402

SERIES = ("time_s", "output_m", "reference_output_m", "leader_output_m", "command_m", "angle_rad", "voltage_v",
          "weight_norm", "adaptation_on")
BASE = [
    "duration=1.2",
    "analysis.window_start_s=0.2",
    "leader.command.start_s=0.1",
    "leader.command.half_period_s=0.5",
    "adaptation.mode=switch",
    "adaptation.switch_time_s=0.4",
]


def _base(extra=()):
    return load_scenario("scenarios/paper.yaml", BASE + list(extra))


def _same_series(a, b):
    for name in SERIES:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape, name
        assert np.array_equal(np.isnan(x), np.isnan(y)) if x.dtype.kind == "f" else True
        if x.dtype.kind == "f":
            assert np.nanmax(np.abs(x - y)) <= 1e-12 if x.size else True, name
        else:
            assert np.array_equal(x, y), name


def _as(scenario, implementation):
    return scenario.model_copy(update={"controller": scenario.controller.model_copy(update={"implementation": implementation})})


@pytest.fixture(scope="module")
def varied():
    """Four runs differing in friction, cable, masses, gains and seeds, and their batch result."""
    runs = random_variations(_base(), 4, seed=11)
    runs[2] = with_overrides(
        runs[2],
        {"controller.agents.agent3.K1": [-35.5580, 61.6055, -27.9752, 8.7089], "controller.agents.agent3.K2": -12.5,
         "controller.agents.agent3.gamma_w": [400, 300, 200, 150, 20]},
    )
    return runs, run_batch(runs, nthread=2, progress=False)


def test_each_batched_run_equals_its_single_run(varied):
    runs, result = varied
    assert [r.status for r in result.runs] == ["completed"] * 4
    masses = {s.platform.carts[0].mass_kg for s in runs}
    frictions = {s.uncertainty.friction.coulomb_n for s in runs}
    assert len(masses) == 4 and len(frictions) == 4  # the runs really differ
    for k, scenario in enumerate(runs):
        single = run_scenario(_as(scenario, "fast"), progress=False)
        _same_series(single.series, result.runs[k].series)
    reference = run_scenario(_as(runs[2], "reference"), progress=False)
    _same_series(reference.series, result.runs[2].series)
    assert result.runs[2].series.time_s.size == 120


def test_metrics_and_runs_differ_between_parameters(varied):
    runs, result = varied
    rms = [r.metrics["agents"]["agent1"]["rms_tracking_error_m"] for r in result.runs]
    assert all(np.isfinite(rms)) and len(set(rms)) == 4
    assert result.runs[0].metrics["window_s"] == [0.2, pytest.approx(1.19)]


def test_thread_count_does_not_change_the_result(varied):
    runs, result = varied
    one = run_batch(runs[:2], nthread=1, progress=False)
    for a, b in zip(one.runs, result.runs[:2]):
        _same_series(a.series, b.series)


def test_runs_must_share_timing_and_sizes():
    base = _base()
    with pytest.raises(MjbenchInputError, match="duration"):
        MonteCarlo([base, with_overrides(base, {"duration": 2.0})])
    with pytest.raises(MjbenchInputError, match="different sizes"):
        MonteCarlo([base, with_overrides(base, {"uncertainty.enabled": False})])


def test_seeds_set_the_initial_angles_deterministically():
    base = _base()
    a, b, c = with_seed(base, 3), with_seed(base, 3), with_seed(base, 4)
    angles = lambda s: [cart.initial_angle_rad for cart in s.platform.carts]  # noqa: E731
    assert angles(a) == angles(b) != angles(c)
    assert angles(a)[1] == 0.0 and all(abs(x) <= 0.01 for x in angles(a))
    assert a.seed == 3
    first = random_variations(base, 3, seed=5)
    again = random_variations(base, 3, seed=5)
    assert [s.model_dump() for s in first] == [s.model_dump() for s in again]
    assert all(s.uncertainty.friction.static_n >= s.uncertainty.friction.coulomb_n for s in first)


def test_grid_makes_every_combination():
    runs = grid(_base(), {"uncertainty.friction.coulomb_n": [0.5, 1.0], "controller.w_max": [1.0, 2.0, 3.0]})
    assert len(runs) == 6
    assert [(s.uncertainty.friction.coulomb_n, s.controller.w_max) for s in runs][:3] == [(0.5, 1.0), (0.5, 2.0), (0.5, 3.0)]


def test_a_batch_of_one_shared_model_runs_every_simulation_alike():
    base = _base()
    result = run_batch([base] * 3, nthread=2, progress=False)
    for r in result.runs[1:]:
        _same_series(result.runs[0].series, r.series)
    assert result.sim_steps_per_s > 0


def _each_as_run_scenario(scenarios, batched) -> None:
    """Each batched run's series, events, metrics object, steps and end equal run_scenario's."""
    for scenario, got in zip(scenarios, batched, strict=True):
        ref = run_scenario(scenario, progress=False)
        _same_series(ref.series, got.series)
        assert [e.to_dict() for e in got.events] == [e.to_dict() for e in ref.events]
        assert got.metrics == ref.metrics and got.steps == ref.steps
        assert (got.status, got.reason) == (ref.ended["state"], ref.ended["reason"])


def test_monitored_batch_gives_the_runners_events_stops_and_metrics():
    """run_monitored: one run hits the right end stop, tips its pendulum past the limit and
    saturates (on_failure continue), its twin stops at the pendulum limit (on_failure stop),
    a third stops much earlier at a tiny limit, a fourth is quiet. Each equals run_scenario:
    the same series, events, end and metrics object, while the batch goes on around the stops."""
    base = ["duration=10", "analysis.window_start_s=0.2", "leader.command.start_s=0.1",
            "leader.command.half_period_s=10.0", "leader.command.amplitude_m=0.3"]
    hits = ["platform.carts.2.position_m=0.42"]
    cases = [hits, hits + ["safety.on_failure=stop"], ["safety.pendulum_limit_rad=0.004", "safety.on_failure=stop"],
             ["leader.command.amplitude_m=0.1"]]
    scenarios = [load_scenario("scenarios/paper.yaml", base + c) for c in cases]
    batched = MonteCarlo(scenarios, nthread=2).run_monitored()
    _each_as_run_scenario(scenarios, batched)
    kinds = [{e.kind for e in run.events} for run in batched]
    assert {"stop_contact", "pendulum_limit", "voltage_saturation"} <= kinds[0]
    assert batched[0].status == "completed" and batched[1].status == "stopped"
    assert 4.0 < batched[1].time_s < 6.0 and batched[2].time_s < batched[1].time_s and batched[3].steps == 10000
    assert kinds[3] <= {"adaptation_on"}  # the quiet run: no monitor event


def test_a_mapping_of_overrides_is_written_so_that_it_parses_back_to_the_same_values():
    """with_overrides({key: value}) uses the one serializer (scenario.loader.override_text, the
    sweep's and the suite's): None stays None, the string "1e3" stays a string, floats exact."""
    from mjbench.batch.variations import with_overrides
    from mjbench.scenario.loader import override_text

    scenario = load_scenario("scenarios/paper.yaml")
    changed = with_overrides(scenario, {"description": "1e3", "analysis.window_end_s": None,
                                        "duration": 10.1 + 10.2})
    assert changed.description == "1e3" and changed.analysis.window_end_s is None
    assert changed.duration == 10.1 + 10.2 != 20.3
    for value in (None, "1e3", "null", 0.30000000000000004, [1, "2"], True, {"a": None}):
        assert __import__("yaml").safe_load(override_text(value)) == value


def test_a_monitored_batch_runs_and_reports_the_safety_filter_as_the_runner():
    """Runs behind the CBF filter (tight margins: it acts on every run, with a stop on one) in one
    mujoco.batch: each run's series, events (safety_filter_active included) and metrics
    (safety_filter included) equal run_scenario's."""
    base = ["duration=4", "analysis.window_start_s=1", "leader.command.start_s=0.5", "leader.command.half_period_s=1",
            "safety.filter.kind=cbf", "safety.filter.end_margin_m=0.15", "safety.filter.spacing_m=0.19",
            "safety.filter.range_sensor={}"]
    cases = [[], ["safety.filter.class_k_gain_per_s=1"], ["safety.on_failure=stop", "safety.pendulum_limit_rad=0.05"]]
    scenarios = [load_scenario("scenarios/paper.yaml", base + c) for c in cases]
    batched = MonteCarlo(scenarios, nthread=2).run_monitored()
    _each_as_run_scenario(scenarios, batched)
    for got in batched:
        assert got.metrics["safety_filter"]["interventions_episodes"] >= 1
    noisy = load_scenario("scenarios/paper.yaml", base + ["safety.filter.range_sensor.noise_std_m=0.001"])
    with pytest.raises(MjbenchInputError, match="range-sensor noise"):
        MonteCarlo([noisy], nthread=1)
