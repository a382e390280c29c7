"""Calibrating the twin to a measured log (mjbench/calibrate, docs/calibration.md).

The logs are simulated from plants whose parameters the fit does not know (SECRET, against
the scenario's defaults as the initial guess), with encoder quantization and sensor noise,
by running the identification experiment (``mjbench excite``'s profile) with a position loop.
One cart of that plant has friction that depends on its position, which the model cannot
explain: its fit must say so.
"""

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import scipy.io

from mjbench.calibrate.calibration import POOR_FIT_RATIO, calibrate
from mjbench.calibrate.excite import common_amplitude_m, excitation_profile, simulate_profile
from mjbench.calibrate.fit import CartProblem, lugre_steady_state, single_cart_scenario
from mjbench.calibrate.measured import CartLog, MeasuredLog, read_measured_log
from mjbench.calibrate.segments import MOVING_M, RESTING_SHARE
from mjbench.calibrate.parameters import QUANTITIES, FitKey, current_value, default_keys, with_values
from mjbench.calibrate.report import write_calibration
from mjbench.cli import main
from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.scenario.parts import plant_parts

PAPER = str(Path(__file__).resolve().parents[1] / "scenarios" / "paper.yaml")
Q = {q.suffix: q for q in QUANTITIES}
SECRET = {  # the plant's true values; the fit starts from paper.yaml's (1.0, 1.4, 0.01, 4.3, 0.5, 0.2, 0.1)
    "friction.coulomb_n": 0.8, "friction.static_n": 1.2, "friction.stribeck_velocity_m_s": 0.015,
    "viscous_damping_n_s_per_m": 5.0, "cable.stiffness_n_per_m": 0.8, "cable.damping_n_s_per_m": 0.3,
    "cable.dry_friction_n": 0.15,
}
NOISE_M = 5e-6  # sensor noise on the cart encoder (m RMS), on top of its 22.7 um quantization
SEGMENTS = 60  # per cart: 12 s of the 77 s log in 0.2 s segments (the command's default is 150)


@pytest.fixture(scope="module")
def paper():
    return load_scenario(PAPER)


@pytest.fixture(scope="module")
def true_plant(paper):
    return with_values(paper, {FitKey(cart, Q[k]): v for cart in ("agent1", "agent2", "agent3") for k, v in SECRET.items()})


def position_dependent_friction(plant, cart: str, left_n: float, right_n: float):
    """A before_step hook: the cart's Coulomb and static friction switch with the side of the
    track it is on (an effect the model does not have)."""
    index = plant.cart(cart)
    gear = plant.model.actuator_gear[index.actuator, 0]
    ratio = 1.2 / 0.8  # static / Coulomb of SECRET

    def hook(model, data):
        force = left_n if data.qpos[index.slide_qpos] < 0.0 else right_n
        model.actuator_biasprm[index.actuator, 3] = force / gear
        model.actuator_biasprm[index.actuator, 4] = ratio * force / gear

    return hook


@pytest.fixture(scope="module")
def experiment(true_plant):
    """The experiment run on the true plant; agent3's friction is 0.5 N left of its start and 1.3 N right."""
    profile = excitation_profile(true_plant)
    plant = build_plant(plant_parts(true_plant))
    hook = position_dependent_friction(plant, "agent3", 0.5, 1.3)
    return simulate_profile(true_plant, profile, noise_position_m=NOISE_M, seed=3, before_step=hook)


IDENTIFIABLE = ("friction.coulomb_n", "friction.static_n", "friction.stribeck_velocity_m_s",
                "viscous_damping_n_s_per_m", "cable.stiffness_n_per_m")


@pytest.fixture(scope="module")
def bare_cart_calibration(paper, experiment):
    """agent2, the five parameters without a confounded partner (the cable's damping and dry
    friction stay at the scenario's 0.2 N s/m and 0.1 N, not the true 0.3 and 0.15)."""
    return calibrate(paper, experiment, [FitKey("agent2", Q[k]) for k in IDENTIFIABLE], max_segments=40)


def _value(result, cart, suffix):
    return result.values[FitKey(cart, Q[suffix])]


def _combination(result, cart, name):
    return next(c for c in result.combinations if c.cart == cart and c.name == name)


# --- the fit recovers the plant -----------------------------------------------------------------

def test_the_fit_recovers_a_bare_cart(paper, bare_cart_calibration):
    """Stated tolerances (docs/calibration.md): Stribeck speed and cable spring 5 %, the forces
    2 %. Coulomb friction and B_eq take up what the cable parameters held at the scenario's
    values miss (they make the same force), so it is their sums with those that must come back."""
    result = bare_cart_calibration
    assert not result.warnings
    for suffix in ("friction.stribeck_velocity_m_s", "cable.stiffness_n_per_m"):
        assert _value(result, "agent2", suffix) == pytest.approx(SECRET[suffix], rel=0.05), suffix
    cable = paper.uncertainty.cable
    for suffix, held, true_total in (
        ("friction.coulomb_n", cable.dry_friction_n, SECRET["friction.coulomb_n"] + SECRET["cable.dry_friction_n"]),
        ("friction.static_n", cable.dry_friction_n, SECRET["friction.static_n"] + SECRET["cable.dry_friction_n"]),
        ("viscous_damping_n_s_per_m", cable.damping_n_s_per_m,
         SECRET["viscous_damping_n_s_per_m"] + SECRET["cable.damping_n_s_per_m"]),
    ):
        assert _value(result, "agent2", suffix) + held == pytest.approx(true_total, rel=0.02), suffix
        assert result.initial[FitKey("agent2", Q[suffix])] + held != pytest.approx(true_total, rel=0.05)
    assert not result.combinations  # no confounded pair was fitted
    assert all(result.identifiable.values())


def test_the_residual_falls_to_the_encoder_noise(bare_cart_calibration):
    fit = bare_cart_calibration.fits[0]
    floor = bare_cart_calibration.noise_floor_m["agent2"]
    assert fit.residual_rms_before_m > 10 * fit.residual_rms_after_m
    assert fit.residual_rms_after_m < 2 * floor


def test_a_log_the_model_cannot_explain_gives_a_poor_fit_warning(paper, experiment, bare_cart_calibration, tmp_path):
    """agent3's friction depends on where it is on the track: the fit must not return a
    confident answer, it must say the model does not explain the log."""
    keys = [FitKey("agent3", Q[k]) for k in ("friction.coulomb_n", "friction.static_n", "cable.stiffness_n_per_m")]
    result = calibrate(paper, experiment, keys, max_segments=20, max_iterations=8)
    assert len(result.warnings) == 1 and "agent3: poor fit" in result.warnings[0]
    ratio = result.fits[0].residual_rms_after_m / result.noise_floor_m["agent3"]
    good = bare_cart_calibration.fits[0].residual_rms_after_m / bare_cart_calibration.noise_floor_m["agent2"]
    assert ratio > POOR_FIT_RATIO > 2 * good
    document = json.loads((write_calibration(result, tmp_path)[0].parent / "calibration.json").read_text())
    assert document["warnings"] == result.warnings and (tmp_path / "figures" / "agent3.png").is_file()
    assert document["angle_residual_rms"]["after"]["agent3"] > 0


def test_a_log_without_fast_motion_gives_a_weak_excitation_warning(paper, experiment):
    """The profile's first 24 s are the slow triangles at 2-10 mm/s: friction and damping
    cannot be told apart there, and the fit must say so rather than answer."""
    keep = experiment.time_s < 24.0
    slow = MeasuredLog(experiment.time_s[keep], {"agent2": CartLog(experiment.carts["agent2"].voltage_v[keep],
                                                                   experiment.carts["agent2"].position_m[keep], None)}, "slow")
    keys = [FitKey("agent2", Q[k]) for k in ("friction.coulomb_n", "viscous_damping_n_s_per_m")]
    result = calibrate(paper, slow, keys, max_segments=15, max_iterations=5)
    assert any("agent2: weak excitation" in w for w in result.warnings), result.warnings
    assert not any("weak excitation" in w for w in calibrate(paper, experiment, keys, max_segments=15,
                                                                max_iterations=3).warnings)


@pytest.mark.slow
def test_every_parameter_of_a_bare_cart_and_the_confounded_sums(paper, experiment):
    """The default --fit (all seven): the identifiable ones and the sums come back; B_eq and the
    cable damping make the same force, so each one's interval is the whole range their sum
    allows, not a confident split."""
    result = calibrate(paper, experiment, default_keys(["agent2"]), max_segments=60)
    assert not result.warnings
    for suffix in ("friction.stribeck_velocity_m_s", "cable.stiffness_n_per_m"):
        assert _value(result, "agent2", suffix) == pytest.approx(SECRET[suffix], rel=0.05), suffix
        assert result.identifiable[FitKey("agent2", Q[suffix])] is True
    sums = {
        "kinetic_total_n": SECRET["friction.coulomb_n"] + SECRET["cable.dry_friction_n"],
        "static_total_n": SECRET["friction.static_n"] + SECRET["cable.dry_friction_n"],
        "viscous_total_n_s_per_m": SECRET["viscous_damping_n_s_per_m"] + SECRET["cable.damping_n_s_per_m"],
    }
    for name, true in sums.items():
        assert _combination(result, "agent2", name).value == pytest.approx(true, rel=0.02), name
    total = _combination(result, "agent2", "viscous_total_n_s_per_m").value
    for suffix in ("viscous_damping_n_s_per_m", "cable.damping_n_s_per_m"):
        key = FitKey("agent2", Q[suffix])
        assert result.identifiable[key] is False and result.ci95[key] == (0.0, pytest.approx(total))


@pytest.mark.slow
def test_a_pendulum_cart_is_fitted_with_its_pendulum_hanging(paper, experiment):
    """agent1 (long pendulum, hanging): the angle is in the residual, in encoder counts. On this
    log the first least squares stops at 2.9 noise floors with the cable's damping and dry
    friction on their 0 bound (kinetic_total 3 % high); the restart off the bounds gets it back."""
    result = calibrate(paper, experiment, default_keys(["agent1"]), max_segments=60)
    assert not result.warnings
    assert _combination(result, "agent1", "kinetic_total_n").value == pytest.approx(0.95, rel=0.02)
    assert _combination(result, "agent1", "static_total_n").value == pytest.approx(1.35, rel=0.02)
    assert _combination(result, "agent1", "viscous_total_n_s_per_m").value == pytest.approx(5.3, rel=0.02)
    assert _value(result, "agent1", "cable.stiffness_n_per_m") == pytest.approx(0.8, rel=0.05)
    assert result.fits[0].residual_rms_after_rad < result.fits[0].residual_rms_before_rad


# --- the pieces the fit stands on ---------------------------------------------------------------

def test_the_bristle_start_state_is_the_steady_slide_of_dcmotor_lugre(true_plant):
    """lugre_steady_state reads dcmotor's LuGre parameters from the compiled model: after a
    steady slide, MuJoCo's own bristle state equals it (and a cart at rest starts unloaded)."""
    plant = build_plant(plant_parts(single_cart_scenario(true_plant, "agent2")))
    model, data = plant.model, plant.make_data()
    index = plant.carts[0]
    for volts in (2.0, -3.0, 0.9):
        mujoco.mj_resetData(model, data)
        data.ctrl[index.actuator] = volts
        for _ in range(800):
            mujoco.mj_step(model, data)
        velocity = data.qvel[index.slide_dof]
        assert abs(velocity) > 0.01
        expected = lugre_steady_state(model, index, np.array([velocity]))[0]
        assert data.act[index.friction_act] == pytest.approx(expected, rel=1e-3)
    assert lugre_steady_state(model, index, np.array([0.0]))[0] == 0.0


def test_parameters_go_into_the_scenario_and_the_built_plant(paper):
    key = FitKey("agent3", Q["friction.coulomb_n"])
    damping = FitKey("agent3", Q["viscous_damping_n_s_per_m"])
    changed = with_values(paper, {key: 0.7, damping: 6.0})
    assert current_value(changed, key) == 0.7 and current_value(changed, damping) == 6.0
    assert current_value(changed, FitKey("agent1", Q["friction.coulomb_n"])) == current_value(paper, key)
    # the other fields of agent3's friction keep the scenario's values, not the schema's defaults
    assert changed.uncertainty.friction_for("agent3").static_n == paper.uncertainty.friction.static_n
    plant = build_plant(plant_parts(changed))
    cart = plant.cart("agent3")
    gear = plant.model.actuator_gear[cart.actuator, 0]
    assert plant.model.actuator_biasprm[cart.actuator, 3] * gear == pytest.approx(0.7)
    assert plant.model.dof_damping[cart.slide_dof] == pytest.approx(6.0)


def test_the_profile_keeps_every_cart_on_the_track_and_covers_the_speeds(paper, experiment):
    amplitude = common_amplitude_m(paper)
    profile = excitation_profile(paper)
    setpoint = profile.setpoint_m["agent1"]
    assert np.abs(setpoint).max() == pytest.approx(amplitude)
    speed = np.diff(setpoint) / np.diff(profile.time_s)
    moving = np.abs(speed[np.abs(speed) > 1e-4])
    assert moving.min() <= 0.002 + 1e-9 and moving.max() >= 0.4 - 1e-9  # around and far above v_s, both ways
    assert (speed > 0.3).any() and (speed < -0.3).any()
    half_track = paper.platform.track_length_m / 2
    starts = {c.name: c.position_m for c in paper.platform.carts}
    absolute = {name: starts[name] + cart.position_m for name, cart in experiment.carts.items()}
    for name, position in absolute.items():
        assert np.abs(position).max() < half_track - 0.05, name  # clear of the stops
    assert (absolute["agent2"] - absolute["agent1"]).min() > 0.15 and (absolute["agent3"] - absolute["agent2"]).min() > 0.15


# --- inputs --------------------------------------------------------------------------------------

def test_csv_mat_and_mcap_logs_read_to_the_same_signals(tmp_path, paper, experiment):
    path = experiment.to_csv(tmp_path / "log.csv")
    again = read_measured_log(path, paper)
    for name, cart in experiment.carts.items():
        np.testing.assert_array_equal(again.carts[name].position_m, cart.position_m)
        np.testing.assert_array_equal(again.carts[name].voltage_v, cart.voltage_v)
    # QUARC To File: one matrix per block, row 0 the time
    block = np.vstack([experiment.time_s, experiment.carts["agent2"].voltage_v, experiment.carts["agent2"].position_m])
    scipy.io.savemat(tmp_path / "quarc.mat", {"cart2": block})
    mat = read_measured_log(tmp_path / "quarc.mat", paper,
                            columns={"agent2.voltage_v": "cart2:1", "agent2.position_m": "cart2:2"})
    np.testing.assert_array_equal(mat.time_s, experiment.time_s)
    np.testing.assert_array_equal(mat.carts["agent2"].position_m, experiment.carts["agent2"].position_m)
    assert list(mat.carts) == ["agent2"]


def test_an_mjbench_run_log_is_a_measured_log(tmp_path, paper):
    from mjbench.io.logged import run_logged

    scenario = load_scenario(PAPER, ["duration=2.0", "analysis.window_start_s=0.5", "outputs.record_period_s=0.001"])
    result = run_logged(scenario, tmp_path / "run.mcap", progress=False)
    log = read_measured_log(tmp_path / "run.mcap", paper)
    assert set(log.carts) == {"agent1", "agent2", "agent3"} and log.carts["agent2"].angle_rad is None
    assert not log.notes
    k = list(result.series.agents).index("agent3")
    np.testing.assert_allclose(log.carts["agent3"].voltage_v, result.series.voltage_v[:, k])
    np.testing.assert_allclose(log.carts["agent3"].angle_rad, result.series.angle_rad[:, k])
    sparse = load_scenario(PAPER, ["duration=2.0", "analysis.window_start_s=0.5", "outputs.record_period_s=0.01"])
    run_logged(sparse, tmp_path / "sparse.mcap", progress=False)
    notes = read_measured_log(tmp_path / "sparse.mcap", paper).notes
    assert len(notes) == 1 and "record at the control period" in notes[0]


# --- the command ---------------------------------------------------------------------------------

def _keys_args(cart):
    return [k.key for k in default_keys([cart])]


def test_the_command_writes_calibration_json_fitted_yaml_and_figures(tmp_path, paper, experiment, bare_cart_calibration):
    out = tmp_path / "cal"
    written = write_calibration(bare_cart_calibration, out)
    assert {p.name for p in written} == {"calibration.json", "fitted.yaml", "paper.yaml", "agent2.png"}
    document = json.loads((out / "calibration.json").read_text())
    entry = document["parameters"]["uncertainty.carts.agent2.cable.stiffness_n_per_m"]
    assert entry["initial"] == 0.5 and entry["ci95"][0] <= entry["value"] <= entry["ci95"][1]
    assert document["segments"] == bare_cart_calibration.fits[0].segments
    assert document["residual_rms"]["after"]["agent2"] < document["residual_rms"]["before"]["agent2"]
    fitted = load_scenario(out / "fitted.yaml")
    for key, value in bare_cart_calibration.values.items():
        assert current_value(fitted, key) == pytest.approx(value, rel=1e-12)
    # everything else is the scenario's
    assert fitted.uncertainty.friction_for("agent1") == paper.uncertainty.friction_for("agent1")
    assert fitted.controller == paper.controller


def test_the_command_line_end_to_end_on_a_short_log(tmp_path, paper, experiment, capsys):
    log = experiment.to_csv(tmp_path / "log.csv")
    out = tmp_path / "cal"
    keys = [FitKey("agent2", Q[k]).key for k in IDENTIFIABLE]
    # what the command does with the options, not how well 20 segments fit (bare_cart_calibration)
    code = main(["calibrate", str(log), "--scenario", PAPER, "--fit", *keys, "--out", str(out),
                 "--max-segments", "8", "--iterations", "3"])
    assert code == 0
    assert (out / "calibration.json").is_file() and (out / "figures" / "agent2.png").is_file()
    assert "uncertainty.carts.agent2.friction.coulomb_n" in capsys.readouterr().out
    document = json.loads((out / "calibration.json").read_text())
    assert document["segments"] == 8  # --max-segments reached the fit


def test_excite_writes_the_profile_and_refuses_carts_without_room(tmp_path, paper, capsys):
    profile = tmp_path / "profile.csv"
    assert main(["excite", PAPER, "--out", str(profile)]) == 0
    lines = profile.read_text().splitlines()
    assert lines[0] == "time_s,agent1.setpoint_m,agent2.setpoint_m,agent3.setpoint_m"
    table = np.loadtxt(profile, delimiter=",", skiprows=1)
    expected = excitation_profile(paper)
    np.testing.assert_allclose(table[:, 0], expected.time_s, atol=1e-6)
    np.testing.assert_allclose(table[:, 2], expected.setpoint_m["agent2"], atol=1e-6)
    crowded = tmp_path / "crowded.csv"
    code = main(["excite", PAPER, "--out", str(crowded), "--set", "platform.carts.agent1.position_m=-0.44",
                 "--set", "platform.carts.agent3.position_m=0.44"])
    assert code == 2 and "common room" in capsys.readouterr().err and not crowded.exists()


BAD_LOGS = {
    "missing column": ("time_s,agent2.voltage_v\n" + "".join(f"{0.001 * k},0\n" for k in range(40)), "agent2.position_m"),
    "unknown cart": ("time_s,agent9.voltage_v,agent9.position_m\n" + "".join(f"{0.001 * k},0,0\n" for k in range(40)), "agent9"),
    "time going back": ("time_s,agent2.voltage_v,agent2.position_m\n" + "".join(
        f"{t},0,0\n" for t in [0.0, 0.001, 0.002, 0.0015] + [0.003 + 0.001 * k for k in range(30)]), "does not increase"),
    "NaN": ("time_s,agent2.voltage_v,agent2.position_m\n" + "".join(
        f"{0.001 * k},{'nan' if k == 7 else 0},0\n" for k in range(40)), "nan"),
    "angle for a bare cart": ("time_s,agent2.voltage_v,agent2.position_m,agent2.angle_rad\n" + "".join(
        f"{0.001 * k},0,0,0\n" for k in range(40)), "has no pendulum"),
    "pendulum cart without angle": ("time_s,agent1.voltage_v,agent1.position_m\n" + "".join(
        f"{0.001 * k},0,0\n" for k in range(40)), "agent1.angle_rad"),
    "empty": ("", "empty"),
    "text": ("time_s,agent2.voltage_v,agent2.position_m\n0,zero,0\n", "'zero'"),
}


@pytest.mark.parametrize("case", sorted(BAD_LOGS))
def test_bad_logs_are_refused_with_one_line_and_nothing_written(tmp_path, capsys, case):
    text, expected = BAD_LOGS[case]
    log = tmp_path / "log.csv"
    log.write_text(text)
    out = tmp_path / "cal"
    assert main(["calibrate", str(log), "--scenario", PAPER, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected.lower() in err.lower(), err
    assert not out.exists()


@pytest.mark.parametrize("argv, expected", [
    (["--fit", "uncertainty.carts.agent2.friction.magic_n"], "not a fittable parameter"),
    (["--fit", "uncertainty.carts.agent7.friction.coulomb_n"], "no cart 'agent7'"),
    (["--fit", "uncertainty.carts.agent1.friction.coulomb_n"], "no columns for cart 'agent1'"),
    (["--segment", "100"], "--segment"),
])
def test_bad_options_are_refused(tmp_path, capsys, experiment, argv, expected):
    log = tmp_path / "log.csv"
    rows = ["time_s,agent2.voltage_v,agent2.position_m"] + [f"{0.001 * k},0,0" for k in range(400)]
    log.write_text("\n".join(rows) + "\n")
    out = tmp_path / "cal"
    assert main(["calibrate", str(log), "--scenario", PAPER, "--out", str(out), *argv]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and expected in err, err
    assert not out.exists()


def test_an_interrupted_calibration_writes_nothing(tmp_path, monkeypatch, bare_cart_calibration):
    from mjbench.calibrate import report

    def broken(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(report, "_figure", broken)
    out = tmp_path / "cal"
    with pytest.raises(KeyboardInterrupt):
        write_calibration(bare_cart_calibration, out)
    assert not out.exists() and not any(tmp_path.iterdir())


def test_segments_start_from_the_measured_state(paper, experiment):
    problem = CartProblem.build(paper, "agent2", default_keys(["agent2"]), experiment, 0.2, max_segments=30)
    seg = problem.segments
    measured = np.interp(seg.start_s, experiment.time_s, experiment.carts["agent2"].position_m)
    np.testing.assert_allclose(seg.qpos0[:, 0], measured, atol=3e-5)
    assert seg.control_v.shape == (30, 200) and seg.noise_position_m < 3e-5
    # a limited budget goes mostly to segments where the cart moves (a fifth to carts at rest)
    span = np.nanmax(seg.position_m, axis=1) - np.nanmin(seg.position_m, axis=1)
    assert (span <= MOVING_M).sum() == round(RESTING_SHARE * 30)
    assert np.all(np.diff(seg.start_s) > 0)


def test_a_log_with_uneven_sample_times_replays_at_the_true_parameters(paper, experiment):
    """Samples as a logger drops them (70 % kept, at random): the voltage is held from each
    kept sample to the next, and the true parameters reproduce the kept positions to the
    encoder's noise while the scenario's own do not."""
    keep = np.sort(np.random.default_rng(0).choice(experiment.time_s.size, int(0.7 * experiment.time_s.size), replace=False))
    cart = experiment.carts["agent2"]
    uneven = MeasuredLog(experiment.time_s[keep], {"agent2": CartLog(cart.voltage_v[keep], cart.position_m[keep], None)}, "uneven")
    assert np.ptp(np.diff(uneven.time_s)) > 0.002
    keys = [FitKey("agent2", Q[k]) for k in SECRET]
    problem = CartProblem.build(paper, "agent2", keys, uneven, 0.2, max_segments=20)
    true = problem.to_x(np.array([SECRET[k.quantity.suffix] for k in keys]))
    position, _ = problem.simulate(np.column_stack([true, problem.to_x(problem.initial)]))
    mask = problem.segments.mask()
    rms = np.sqrt(np.mean(np.square(position - problem.segments.position_m[None])[:, mask], axis=1))
    # the voltage between kept samples is not the applied one (a dropped sample's change is
    # missed), so the floor here is above the full log's 9 um
    print(f"uneven log: RMS {rms[0] * 1e6:.1f} um at the true parameters, {rms[1] * 1e6:.1f} um at the initial")
    assert rms[0] < 30e-6 and rms[1] > 3 * rms[0], rms  # measured: 17.3 and 84.0 um


@pytest.mark.slow
def test_the_example_calibrates_a_cart_with_other_friction(tmp_path):
    """examples/calibration/calibrate_a_simulated_cart.py, run as a user runs it (from another
    folder): the identified sums of its hidden plant come back, without a warning."""
    import subprocess
    import sys

    script = Path(PAPER).parents[1] / "examples" / "calibration" / "calibrate_a_simulated_cart.py"
    done = subprocess.run([sys.executable, str(script), str(tmp_path / "out")], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "warnings: none" in done.stdout
    document = json.loads((tmp_path / "out" / "calibration.json").read_text())
    sums = document["combinations"]
    assert sums["agent2.kinetic_total_n"]["value"] == pytest.approx(0.7 + 0.1, rel=0.02)
    assert sums["agent2.static_total_n"]["value"] == pytest.approx(1.1 + 0.1, rel=0.02)
    assert sums["agent2.viscous_total_n_s_per_m"]["value"] == pytest.approx(4.3 + 0.2, rel=0.02)


def test_every_trial_plant_keeps_the_sizes_one_batched_rollout_needs(paper, experiment):
    """At the lower bounds friction and the cable stay in the model (a plant built without them
    has no LuGre state or tendon, and the batched rollout refused the mixed sizes)."""
    problem = CartProblem.build(paper, "agent3", default_keys(["agent3"]), experiment, 0.2, max_segments=4)
    lower, upper = problem.bounds()
    base = problem.model_at(problem.to_x(problem.initial))
    for x in (lower, upper):
        model = problem.model_at(x)
        assert (model.na, model.ntendon, model.nq) == (base.na, base.ntendon, base.nq)
    position, angle = problem.simulate(np.column_stack([lower, upper]))
    assert np.isfinite(position).all() and np.isfinite(angle).all()
