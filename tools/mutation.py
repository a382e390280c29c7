#!/usr/bin/env python
"""Mutation testing for mjbench: a short list of named source mutations, applied one at a time.

Each mutant is one or more exact text replacements in the source (``Edit``) and the small set
of tests that must catch it. For every mutant the script

1. copies the repository's files (``git ls-files``: tracked and untracked-but-not-ignored, as
   they are in the work tree now) to a temporary folder,
2. applies the replacements there (each old text must be found exactly once, else the mutant
   is reported as ``stale`` and the script fails: a refactor moved the code, update the mutant),
3. runs its tests there: ``python -m pytest`` with cwd and ``PYTHONPATH`` = the copy and a
   kernel cache (``MJBENCH_CACHE_DIR``) of this script's own, and a plugin that checks, before
   collecting, that ``mjbench`` is imported from the copy (the package is usually installed
   editable, pointing at the real tree) and that the compiled kernel is built from the copy's
   ``kernel.c``.

Before the mutants, the union of the selected tests runs once on an unmutated copy: every
selection must pass there, else its mutants are reported as ``baseline-failed``, not killed.

Outcomes: ``killed`` (a selected test failed), ``survived`` (all passed), ``error`` (errors at
collection or in fixtures only, no test failure: the mutant broke something unrelated to what the
tests check, or the run itself broke), ``timeout`` (counted as killed), ``stale``,
``baseline-failed``. Exit status 0 when every named mutant is killed, 1 otherwise.

    python tools/mutation.py                 # all mutants, table on stdout
    python tools/mutation.py --out runs/mutation.json
    python tools/mutation.py --only projection_off_both --only gain_halved
    python tools/mutation.py --list          # the mutants, and whether each old text is found once

docs/testing.md has the table, the measured score and the rule (a new law, fault or metric adds
a mutant here).
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]


@dataclass(frozen=True)
class Edit:
    """Replace ``old`` (found exactly once) by ``new`` in ``file`` (relative to the repository)."""

    file: str
    old: str
    new: str


@dataclass(frozen=True)
class Mutant:
    name: str
    description: str
    edits: tuple[Edit, ...]
    tests: tuple[str, ...]  # pytest node ids (files, files::test, files::test[param])
    select: str | None = None  # an optional -k expression on top of ``tests``


PROJ_TESTS = ("tests/test_projection_and_gain.py",)

MUTANTS: tuple[Mutant, ...] = (
    Mutant(
        "law_sign_reference",
        "reference law: the weight update's sign flipped (Y = -Gamma sigma xi~^T P Bbar)",
        (Edit("mjbench/control/agent_law.py",
              "return matvec(self.Gamma, self.sigma(x)).reshape(-1, 1) * e_PB",
              "return matvec(self.Gamma, self.sigma(x)).reshape(-1, 1) * -e_PB"),),
        PROJ_TESTS,
    ),
    Mutant(
        "law_sign_kernel",
        "kernel: the weight update's sign flipped",
        (Edit("mjbench/fast/kernel.c", "Y[i] = Gs[i] * e_PB;\n  }\n  double y = dot(a->C, x, n);",
              "Y[i] = Gs[i] * -e_PB;\n  }\n  double y = dot(a->C, x, n);"),),
        PROJ_TESTS,
    ),
    Mutant(
        "law_sign_both",
        "reference law and kernel: the weight update's sign flipped in both (they still agree)",
        (Edit("mjbench/control/agent_law.py",
              "return matvec(self.Gamma, self.sigma(x)).reshape(-1, 1) * e_PB",
              "return matvec(self.Gamma, self.sigma(x)).reshape(-1, 1) * -e_PB"),
         Edit("mjbench/fast/kernel.c", "Y[i] = Gs[i] * e_PB;\n  }\n  double y = dot(a->C, x, n);",
              "Y[i] = Gs[i] * -e_PB;\n  }\n  double y = dot(a->C, x, n);")),
        PROJ_TESTS,
    ),
    Mutant(
        "projection_off_reference",
        "reference law: Proj_m bypassed, W <- W + h Y (the W_max guard still rescales)",
        (Edit("mjbench/control/agent_law.py",
              "W = W + h * proj_m(W, Y, self.Gamma, self.W_max, self.eps)",
              "W = W + h * Y"),),
        PROJ_TESTS,
    ),
    Mutant(
        "projection_off_kernel",
        "kernel: the projected rate replaced by Y (the W_max guard still rescales)",
        (Edit("mjbench/fast/kernel.c", "W[i] = W[i] + h * rate[i];", "W[i] = W[i] + h * Y[i];"),),
        PROJ_TESTS,
    ),
    Mutant(
        "projection_off_both",
        "reference law and kernel: projection bypassed in both (they still agree bit for bit)",
        (Edit("mjbench/control/agent_law.py",
              "W = W + h * proj_m(W, Y, self.Gamma, self.W_max, self.eps)",
              "W = W + h * Y"),
         Edit("mjbench/fast/kernel.c", "W[i] = W[i] + h * rate[i];", "W[i] = W[i] + h * Y[i];")),
        PROJ_TESTS + (
            # these two pass under this mutant (they are run to show it, see docs/testing.md): the
            # reference and the kernel agree, and the guard keeps ||What|| <= W_max for the claims
            "tests/test_fast_dispatcher.py::test_fast_matches_reference_at_the_projection_bound_with_substeps",
            "tests/test_paper_claims.py::test_adaptation_reproduces_section_2_6_at_three_friction_levels",
        ),
    ),
    Mutant(
        "gain_halved",
        "the adaptation gain Gamma_W halved where the law takes it (reference law and kernel)",
        (Edit("mjbench/control/agent_law.py",
              "self.Gamma = np.array(Gamma, dtype=float)",
              "self.Gamma = 0.5 * np.array(Gamma, dtype=float)"),),
        # the claims pass under this mutant (run to show it, see docs/testing.md)
        PROJ_TESTS + ("tests/test_paper_claims.py::test_adaptation_reproduces_section_2_6_at_three_friction_levels",),
    ),
    Mutant(
        "friction_removed",
        "plant: the carts' LuGre friction (Coulomb, static, Stribeck) never set",
        (Edit("mjbench/platform/builder.py",
              "lugre = lugre_motor_side(friction, gear) if friction is not None else [0.0] * 5",
              "lugre = [0.0] * 5"),),
        ("tests/test_physics.py::test_static_friction_holds_between_coulomb_and_static",
         "tests/test_physics.py::test_stribeck_curve_at_steady_sliding"),
    ),
    Mutant(
        "fault_noop_kernel",
        "kernel: the actuator_gain fault does nothing",
        (Edit("mjbench/fast/kernel.c", "v = v * f->a; break;", "break;"),),
        ("tests/test_closed_form_checks.py::test_actuator_gain_fault_scales_the_commanded_voltage_exactly_while_active",),
    ),
    Mutant(
        "filter_order_ignored",
        "sensors: velocity_filter_order ignored, always the 2nd-order filter (reference and kernel)",
        (Edit("mjbench/platform/sensors.py",
              "if config.velocity_filter_order == 2:\n        return SecondOrderDerivativeFilter(",
              "if True:\n        return SecondOrderDerivativeFilter("),),
        ("tests/test_sensors.py::test_each_sensor_channel_is_filtered_at_its_own_cutoff",),
    ),
    Mutant(
        "metrics_window_shifted",
        "metrics: the analysis window shifted one sample later",
        (Edit("mjbench/sim/metrics.py",
              "return (time_s >= t0 - 1e-9) & (time_s <= t1 + 1e-9)",
              "return np.roll((time_s >= t0 - 1e-9) & (time_s <= t1 + 1e-9), 1)"),),
        ("tests/test_closed_form_checks.py::test_metrics_use_exactly_the_samples_of_the_window",),
    ),
    Mutant(
        "leader_tau_in_update",
        "leader: the exact update uses 1.25 tau instead of tau (reference and kernel)",
        (Edit("mjbench/sim/leader.py",
              "self.decay = math.exp(-period_s / config.time_constant_s)",
              "self.decay = math.exp(-period_s / (1.25 * config.time_constant_s))"),),
        ("tests/test_leader.py::test_leader_step_response_is_exact_first_order",),
    ),
    Mutant(
        "leader_tau_paper",
        "scenarios/paper.yaml: the leader's time constant 1.5 s instead of the thesis' 1 s",
        (Edit("scenarios/paper.yaml", "time_constant_s: 1.0           # y0' = -y0 + c(t), eq. 2.25",
              "time_constant_s: 1.5           # y0' = -y0 + c(t), eq. 2.25"),),
        ("tests/test_closed_form_checks.py::test_the_paper_run_s_leader_is_eq_2_25_with_a_one_second_time_constant",),
    ),
    Mutant(
        "e_mod_abs_dropped_both",
        "e-modification: the leak sigma_e xi~^T P Bbar Gamma_jj without its absolute value, in the reference and the kernel",
        (Edit("mjbench/laws/thesis.py", "else self.leak_gain * abs(self._e_PB)", "else self.leak_gain * (self._e_PB)"),
         Edit("mjbench/fast/kernel.c", "a->leak * fabs(e_PB);", "a->leak * (e_PB);")),
        ("tests/test_laws_math.py",),
        select="ode_solver",
    ),
    Mutant(
        "sigma_leak_gamma_dropped_both",
        "sigma-/e-modification: the leak rate without its Gamma_jj factor, in the reference and the kernel",
        (Edit("mjbench/laws/thesis.py", "return [scale * float(self.Gamma[j, j]) for j in range(self.n_basis)]",
              "return [scale for j in range(self.n_basis)]"),
         Edit("mjbench/fast/kernel.c", "double rate = scale * a->Gamma[(size_t)j * s + j];", "double rate = scale;")),
        ("tests/test_laws_math.py",),
    ),
    Mutant(
        "friction_comp_direction_both",
        "friction compensation: the Coulomb force against the direction of motion, in the reference and the kernel",
        (Edit("mjbench/laws/thesis.py", "math.tanh(velocity_m_s / smoothing_m_s)", "math.tanh(-velocity_m_s / smoothing_m_s)"),
         Edit("mjbench/fast/kernel.c", "tanh(x[a->vel_index] / a->fc_speed)", "tanh(-x[a->vel_index] / a->fc_speed)")),
        ("tests/test_laws_math.py",),
    ),
    Mutant(
        "consensus_integrator_sign_both",
        "consensus (and the LQI, which runs its step): z integrates r - y, in the reference and the kernel",
        (Edit("mjbench/laws/consensus.py", "self.z = self.z + c.period_s * (y - r)", "self.z = self.z + c.period_s * (r - y)"),
         Edit("mjbench/fast/kernel.c", "a->K2 * (*z);\n  *z = *z + dt * (y - r);", "a->K2 * (*z);\n  *z = *z + dt * (r - y);")),
        ("tests/test_laws_math.py", "tests/test_laws_lqi.py"),
    ),
    Mutant(
        "consensus_feedforward_dropped_both",
        "consensus: the feedforward K1 C^T r dropped, in the reference and the kernel",
        (Edit("mjbench/laws/consensus.py", "u = -dot(self.K1, x) + self.feedforward * r - self.K2 * self.z",
              "u = -dot(self.K1, x) - self.K2 * self.z"),
         Edit("mjbench/fast/kernel.c", "double u = -dot(a->K1, x, n) + a->feedforward * r - a->K2 * (*z);\n  *z = *z",
              "double u = -dot(a->K1, x, n) - a->K2 * (*z);\n  *z = *z")),
        ("tests/test_laws_math.py", "tests/test_laws_lqi.py"),
    ),
    Mutant(
        "lqr_integrator_sign_both",
        "centralized LQR: every integrator of y0 - y_j, in the reference and the kernel",
        (Edit("mjbench/laws/centralized.py", "self.z = self.z + self.context.period_s * (outputs - y0)",
              "self.z = self.z + self.context.period_s * (y0 - outputs)"),
         Edit("mjbench/fast/kernel.c", "z_all[j] = z_all[j] + dt * (yj - y0k);", "z_all[j] = z_all[j] + dt * (y0k - yj);")),
        ("tests/test_laws_math.py",),
    ),
    Mutant(
        "lqi_integral_sign",
        "distributed LQI: the integrator gain's sign flipped (the kernel reads the law's gains, so both)",
        (Edit("mjbench/laws/lqi.py", "self.K2 = float(K[-1])", "self.K2 = -float(K[-1])"),),
        ("tests/test_laws_lqi.py",),
    ),
    Mutant(
        "dob_compensation_sign",
        "disturbance observer: the compensation's sign flipped (u_dob = +c d_hat; the kernel reads the law's gain)",
        (Edit("mjbench/laws/dob.py", "clip(-(self.compensation_gain * self.d_hat), self.max_compensation_v)",
              "clip(+(self.compensation_gain * self.d_hat), self.max_compensation_v)"),),
        ("tests/test_laws_dob.py",),
    ),
    Mutant(
        "dob_q_filter_coefficient",
        "disturbance observer: the Q-filter's pole exp(-g T / 2) instead of exp(-g T) (the kernel reads alpha)",
        (Edit("mjbench/laws/dob.py", "self.alpha = math.exp(-g * T)", "self.alpha = math.exp(-g * T / 2.0)"),),
        ("tests/test_laws_dob.py",),
    ),
    Mutant(
        "dob_a_v_dropped_kernel",
        "kernel: the disturbance observer's prediction without the model's a_v . x (p = bd_v u)",
        (Edit("mjbench/fast/kernel.c", "aux[2] = dot(a->dob_ad, x, a->n) + a->dob_bd * clip_symmetric(u, a->u_limit);",
              "aux[2] = a->dob_bd * clip_symmetric(u, a->u_limit);"),),
        ("tests/test_fast_laws.py",),
        select="dob",
    ),
    Mutant(
        "dob_a_v_dropped",
        "disturbance observer: the prediction without the model's a_v . x (p = bd_v u), in the reference",
        (Edit("mjbench/laws/dob.py", "self.prediction = dot(self.ad_v, inputs.measurement) + self.bd_v * applied",
              "self.prediction = self.bd_v * applied"),),
        ("tests/test_laws_dob.py",),
    ),
    Mutant(
        "sta_sqrt_sign_both",
        "super-twisting: the sign of the -k1 |s|^(1/2) sign(s) term flipped, in the reference and the kernel",
        (Edit("mjbench/laws/super_twisting.py", "u = -(self.k1 * math.sqrt(abs(s)) * sign(s)) + self.v",
              "u = +(self.k1 * math.sqrt(abs(s)) * sign(s)) + self.v"),
         Edit("mjbench/fast/kernel.c", "double u = -(a->st_k1 * sqrt(fabs(s)) * sg) + aux[0];",
              "double u = +(a->st_k1 * sqrt(fabs(s)) * sg) + aux[0];")),
        ("tests/test_laws_super_twisting.py",),
    ),
    Mutant(
        "sta_integral_sign_both",
        "super-twisting: the integral term's rate flipped (v' = +k2 sign(s)), in the reference and the kernel",
        (Edit("mjbench/laws/super_twisting.py", "self.v = self.v - self.period * (self.k2 * sign(s))",
              "self.v = self.v + self.period * (self.k2 * sign(s))"),
         Edit("mjbench/fast/kernel.c", "aux[0] = aux[0] - dt * (a->st_k2 * sg);", "aux[0] = aux[0] + dt * (a->st_k2 * sg);")),
        ("tests/test_laws_super_twisting.py",),
    ),
    Mutant(
        "sta_condition_check_off",
        "super-twisting: setup no longer checks Levant's sufficient condition (explicit gains accepted whatever they are)",
        (Edit("mjbench/laws/super_twisting.py", "if k1 is None or not levant_condition_holds(k1, k2, L):",
              "if k1 is None:"),),
        ("tests/test_laws_super_twisting.py",),
    ),
    Mutant(
        "l1_adaptation_sign_both",
        "L1 adaptive: the adaptive law's sign flipped (Y = +Gamma sigma xi~^T P Bbar), in the reference and the kernel",
        (Edit("mjbench/laws/l1_adaptive.py", "Y = matvec(agent.Gamma, sigma).reshape(-1, 1) * e_PB",
              "Y = matvec(agent.Gamma, sigma).reshape(-1, 1) * -e_PB"),
         Edit("mjbench/fast/kernel.c", "Y[i] = Gs[i] * e_PB;\n    advance_weights(a, W, Y, dt);\n    double f = dot(W, sigma, s);",
              "Y[i] = Gs[i] * -e_PB;\n    advance_weights(a, W, Y, dt);\n    double f = dot(W, sigma, s);")),
        ("tests/test_laws_l1_adaptive.py",),
        select="lyapunov or cancelled",
    ),
    Mutant(
        "l1_projection_off_both",
        "L1 adaptive: theta_hat by plain Euler, theta += T Y (no Proj, no theta_max guard), in the reference and the kernel",
        (Edit("mjbench/laws/l1_adaptive.py", "agent._advance_weights(self.context.period_s, Y)",
              "agent.W_hat = agent.W_hat + self.context.period_s * Y"),
         Edit("mjbench/fast/kernel.c", "    advance_weights(a, W, Y, dt);\n    double f = dot(W, sigma, s);",
              "    for (int i = 0; i < s; i++) W[i] = W[i] + dt * Y[i];\n    double f = dot(W, sigma, s);")),
        ("tests/test_laws_l1_adaptive.py::test_the_projection_keeps_theta_hat_within_its_bound",),
    ),
    Mutant(
        "l1_filter_pole_doubled",
        "L1 adaptive: the filter's coefficient a = exp(-2 omega_c T), not exp(-omega_c T) (the kernel reads it from the law)",
        (Edit("mjbench/laws/l1_adaptive.py", "self.filter_a = math.exp(-omega_c * T)", "self.filter_a = math.exp(-2.0 * omega_c * T)"),),
        ("tests/test_laws_l1_adaptive.py::test_u_ad_is_minus_theta_sigma_through_the_first_order_lag",),
    ),
    Mutant(
        "l1_condition_unchecked",
        "L1 adaptive: the L1-norm condition never refuses a setting",
        (Edit("mjbench/laws/l1_adaptive.py", "if self.enforce_l1_condition and not self.l1_condition < 1.0:", "if False:"),),
        ("tests/test_laws_l1_adaptive.py",),
        select="l1_norm_condition and agent3",
    ),
    Mutant(
        "rank_ignores_failures",
        "leaderboard: the rank by the score and the energy only (the failed-run fraction left out)",
        (Edit("mjbench/suite/leaderboard.py",
              'return rank_key(summary["failed_run_fraction"]["mean"], summary["score"]["mean"]',
              'return rank_key(0.0, summary["score"]["mean"]'),),
        ("tests/test_leaderboard_rank.py",),
    ),
    Mutant(
        "pruning_off",
        "tune: a trial that cannot win runs on (the pruning rule never fires)",
        (Edit("mjbench/tune/study.py", "elif bound > best_before:", "elif False:"),),
        ("tests/test_tune.py::test_a_trial_that_cannot_win_is_pruned_and_recorded_as_pruned",),
    ),
    Mutant(
        "tune_defaults_not_enqueued",
        "tune: trial 0 is a sampled trial, not the law's defaults",
        (Edit("mjbench/tune/study.py", 'study.enqueue_trial(setup.defaults, user_attrs={"defaults": True})', "pass"),),
        ("tests/test_tune.py::test_a_study_resumes_without_rerunning_and_the_seed_fixes_the_trials",),
    ),
    Mutant(
        "variants_ignore_their_seed",
        "suite: every variants entry drawn from seed 0, whatever its seed",
        (Edit("mjbench/suite/plan.py", "rng = np.random.default_rng(entry.variants.seed)", "rng = np.random.default_rng(0)"),),
        ("tests/test_suite_splits.py::test_variants_are_uniform_draws_of_their_seed_in_the_order_given",),
    ),
    Mutant(
        "tuned_settings_ignored",
        "suite: NAME@PATH runs the law at its defaults, not with the tuned.yaml's settings",
        (Edit("mjbench/laws/arms.py", 'return Arm(label, name, dict(tuned["settings"]))', "return Arm(label, name, {})"),),
        ("tests/test_tune.py::test_a_suite_runs_a_law_with_the_settings_of_its_tuned_yaml",),
    ),
    Mutant(
        "learned_residual_sign",
        "learned: the residual voltage subtracted instead of added (u = u_c - u_res)",
        (Edit("mjbench/laws/learned.py", "        u = u + u_res\n", "        u = u - u_res\n"),),
        ("tests/test_learned.py::test_the_policy_is_consensus_plus_an_independent_numpy_mlp_and_bounded",),
    ),
    Mutant(
        "learned_hidden_linear",
        "learned: the hidden layer's tanh removed (h = W1 f + b1)",
        (Edit("mjbench/laws/learned.py", "a = a + w * math.tanh(s + b)", "a = a + w * (s + b)"),),
        ("tests/test_learned.py::test_the_policy_is_consensus_plus_an_independent_numpy_mlp_and_bounded",),
    ),
    Mutant(
        "splits_share_seeds",
        "suite: a test split that reuses the train split's seeds is accepted",
        (Edit("mjbench/suite/schema.py", "shared = sorted(set(self.seeds.train) & set(self.seeds.test))", "shared = []"),),
        ("tests/test_suite_splits.py::test_bad_suite_files_are_one_line_exit_2",),
    ),
    Mutant(
        "native_loop_misses_faults",
        "kernel's stepping loop: goes on past a fault event that is due (its tick check removed)",
        (Edit("mjbench/fast/kernel.c", "    if (stop_tick >= 0 && *tick >= stop_tick) bits |= 64;\n", ""),),
        ("tests/test_native_loop.py::test_native_loop_equals_the_python_loop",),
    ),
    Mutant(
        "replay_tracking_error_sign",
        "replay: e = y0 - y instead of y - y0 (schema 3 computes it on reading)",
        (Edit("mjbench/io/replay.py", 'signals["e_m"] = signals["y_m"] - y0', 'signals["e_m"] = y0 - signals["y_m"]'),),
        ("tests/test_io_mcap.py::test_every_channel_decodes_with_readers_other_than_mjbench_and_agrees_with_replay",),
    ),
)

# The pytest plugin the runs load (-p): refuses to run unless mjbench comes from the copy.
_PLUGIN = '''
import os, sys
from pathlib import Path

def pytest_configure(config):
    root = Path(os.environ["MJBENCH_MUTATION_COPY"]).resolve()
    import mjbench
    where = Path(mjbench.__file__).resolve()
    report = {"mjbench_file": str(where), "python": sys.executable}
    try:
        from mjbench.fast import build
        kernel = Path(build.__file__).resolve().parent / "kernel.c"
        report["kernel_c"] = str(kernel)
    except Exception as error:  # the compiled path may be missing: the tests say so
        report["kernel_c_error"] = repr(error)
    Path(os.environ["MJBENCH_MUTATION_REPORT"]).write_text(__import__("json").dumps(report))
    if root not in where.parents:
        raise SystemExit(f"mutation: mjbench imported from {where}, not from the copy {root}")
    if "kernel_c" in report and root not in Path(report["kernel_c"]).parents:
        raise SystemExit(f"mutation: kernel.c at {report['kernel_c']}, not in the copy {root}")
'''


class StaleMutant(RuntimeError):
    pass


def repository_files(repo: Path = REPO) -> list[str]:
    """Tracked and untracked-but-not-ignored files of the work tree (those that exist)."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=repo, check=True, capture_output=True).stdout
    names = sorted({name for name in out.decode().split("\0") if name})
    return [name for name in names if (repo / name).is_file()]


def copy_repository(dest: Path, files: list[str], repo: Path = REPO) -> None:
    for name in files:
        target = dest / name
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(repo / name, target)


def occurrences(edit: Edit, root: Path = REPO) -> int:
    path = root / edit.file
    return path.read_text().count(edit.old) if path.is_file() else 0


def check_mutant(mutant: Mutant, root: Path = REPO) -> list[str]:
    """Problems with a mutant's old texts in the source under ``root`` (empty: each found once)."""
    problems = []
    for edit in mutant.edits:
        count = occurrences(edit, root)
        if count != 1:
            where = "not found" if count == 0 else f"found {count} times"
            problems.append(f"{edit.file}: old text {where}: {edit.old!r}")
    return problems


def apply_mutant(mutant: Mutant, root: Path) -> None:
    problems = check_mutant(mutant, root)
    if problems:
        raise StaleMutant("; ".join(problems))
    for edit in mutant.edits:
        path = root / edit.file
        text = path.read_text()
        path.write_text(text.replace(edit.old, edit.new, 1))
        if path.read_text().count(edit.new) < 1:
            raise StaleMutant(f"{edit.file}: the replacement did not land")


def _junit_cases(path: Path) -> list[dict]:
    """Each test case of a junit XML file: {"id", "outcome" in passed/failed/error/skipped}."""
    if not path.is_file():
        return []
    cases = []
    for case in ET.parse(path).getroot().iter("testcase"):
        file = case.get("file") or case.get("classname", "").replace(".", "/") + ".py"
        name = f"{case.get('classname', '')}::{case.get('name', '')}"
        outcome = "passed"
        for child in case:
            if child.tag in ("failure", "error", "skipped"):
                outcome = {"failure": "failed"}.get(child.tag, child.tag)
                break
        cases.append({"id": name, "file": file, "outcome": outcome})
    return cases


def run_tests(root: Path, tests: tuple[str, ...], select: str | None, cache: Path, timeout_s: float,
              tag: str) -> dict:
    """pytest on ``tests`` in the copy ``root``; returns the outcome counts, cases, rc and time."""
    work = root.parent / f"_{tag}"
    work.mkdir(parents=True, exist_ok=True)
    (work / "mjbench_mutation_plugin.py").write_text(_PLUGIN)
    junit, report = work / "junit.xml", work / "import.json"
    env = dict(os.environ)
    env.pop("MJBENCH_MODELS", None)
    env["PYTHONPATH"] = os.pathsep.join([str(root), str(work)])
    env["MJBENCH_CACHE_DIR"] = str(cache)
    env["MJBENCH_MUTATION_COPY"] = str(root)
    env["MJBENCH_MUTATION_REPORT"] = str(report)
    env["PYTHONDONTWRITEBYTECODE"] = "1"
    command = [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", "-p", "mjbench_mutation_plugin",
               f"--junitxml={junit}", "-o", "junit_family=xunit1", *tests]
    if select:
        command += ["-k", select]
    start = time.perf_counter()
    try:
        done = subprocess.run(command, cwd=root, env=env, capture_output=True, text=True, timeout=timeout_s)
        rc, output = done.returncode, done.stdout + done.stderr
    except subprocess.TimeoutExpired as expired:
        partial = expired.stdout or ""
        rc, output = None, partial.decode(errors="replace") if isinstance(partial, bytes) else partial
    elapsed = time.perf_counter() - start
    cases = _junit_cases(junit)
    imported = json.loads(report.read_text()) if report.is_file() else {}
    return {"rc": rc, "seconds": elapsed, "cases": cases, "imported": imported, "output_tail": output[-3000:]}


def classify(run: dict, root: Path) -> tuple[str, list[str]]:
    """(outcome, the failing tests) of a mutant's run."""
    if run["rc"] is None:
        return "timeout", []
    mjbench_file = run["imported"].get("mjbench_file", "")
    if not mjbench_file or Path(root).resolve() not in Path(mjbench_file).parents:
        return "error", [f"mjbench imported from {mjbench_file or '?'}, not the copy"]
    failed = [c["id"] for c in run["cases"] if c["outcome"] == "failed"]
    errored = [c["id"] for c in run["cases"] if c["outcome"] == "error"]
    if failed:
        return "killed", failed
    if errored or run["rc"] not in (0, 1):
        return "error", errored or [f"pytest exit status {run['rc']}"]
    if run["rc"] == 0 and run["cases"] and all(c["outcome"] in ("passed", "skipped") for c in run["cases"]):
        return "survived", []
    return "error", [f"pytest exit status {run['rc']} without a failed test"]


def _selection_of(mutant: Mutant) -> tuple:
    return (mutant.tests, mutant.select)


def _belongs(case_file: str, case_id: str, nodeid: str) -> bool:
    """Whether a junit case is one of the node id's tests (file, file::name or file::name[param])."""
    path, _, rest = nodeid.partition("::")
    module = path[:-3].replace("/", ".") if path.endswith(".py") else path.replace("/", ".")
    classname, _, name = case_id.partition("::")
    if classname != module and not classname.startswith(module + "."):
        return False
    return not rest or name == rest or name.startswith(rest + "[")


def _grouped(ids: list[str]) -> str:
    """Test ids with their parameters folded: ``mod::test[a], mod::test[b]`` -> ``mod::test[2 cases]``."""
    counts: dict[str, int] = {}
    for case in ids:
        base = case.split("[", 1)[0]
        counts[base] = counts.get(base, 0) + 1
    return "<br>".join(base if n == 1 else f"{base} ({n} cases)" for base, n in counts.items())


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--only", action="append", default=[], metavar="NAME", help="run only this mutant (repeatable)")
    parser.add_argument("--list", action="store_true", help="list the mutants and check their old texts; run nothing")
    parser.add_argument("--out", type=Path, help="write the results as JSON here")
    parser.add_argument("--timeout", type=float, default=600.0, help="seconds per pytest run (default 600)")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copies (their path is printed)")
    args = parser.parse_args(argv)

    names = [m.name for m in MUTANTS]
    unknown = [n for n in args.only if n not in names]
    if unknown:
        parser.error(f"unknown mutant(s) {', '.join(unknown)}; known: {', '.join(names)}")
    chosen = [m for m in MUTANTS if not args.only or m.name in args.only]

    if args.list:
        bad = 0
        for mutant in chosen:
            problems = check_mutant(mutant)
            bad += bool(problems)
            status = "ok" if not problems else "STALE"
            files = ", ".join(sorted({e.file for e in mutant.edits}))
            print(f"{mutant.name:26s} {status:6s} {files}: {mutant.description}")
            for problem in problems:
                print(f"    {problem}")
            print(f"    tests: {' '.join(mutant.tests)}" + (f" -k {mutant.select!r}" if mutant.select else ""))
        return 1 if bad else 0

    started = time.perf_counter()
    tmp = Path(tempfile.mkdtemp(prefix="mjbench-mutation-")).resolve()
    cache = tmp / "kernel-cache"
    cache.mkdir()
    results = []
    try:
        files = repository_files()
        base = tmp / "base" / "repo"
        copy_repository(base, files)
        print(f"mutation: {len(files)} files copied to {tmp}; {len(chosen)} mutants", flush=True)

        # the unmutated baseline: the union of the selections, once
        union = tuple(dict.fromkeys(t for m in chosen for t in m.tests))
        baseline = run_tests(base, union, None, cache, args.timeout, "baseline")
        where = baseline["imported"].get("mjbench_file")
        if not where or base.resolve() not in Path(where).parents:
            print(f"mutation: the baseline did not import mjbench from the copy: {baseline['imported']}\n"
                  f"{baseline['output_tail']}", file=sys.stderr)
            return 2
        print(f"mutation: baseline {len(baseline['cases'])} tests in {baseline['seconds']:.1f} s, "
              f"mjbench from {baseline['imported']['mjbench_file']}", flush=True)
        baseline_ok = {}
        for selection in dict.fromkeys(_selection_of(m) for m in chosen):
            tests, _select = selection
            cases = [c for c in baseline["cases"] if any(_belongs(c["file"], c["id"], t) for t in tests)]
            bad = [c["id"] for c in cases if c["outcome"] in ("failed", "error")]
            baseline_ok[selection] = (bool(cases) and not bad, bad or ([] if cases else ["no test collected"]))

        for mutant in chosen:
            ok, bad = baseline_ok[_selection_of(mutant)]
            record = {"name": mutant.name, "description": mutant.description, "tests": list(mutant.tests),
                      "select": mutant.select, "edits": [e.__dict__ for e in mutant.edits]}
            if not ok:
                record.update(outcome="baseline-failed", failing=bad, seconds=0.0)
                results.append(record)
                print(f"  {mutant.name:26s} baseline-failed: {', '.join(bad)}", flush=True)
                continue
            root = tmp / mutant.name / "repo"
            shutil.copytree(base, root)
            try:
                apply_mutant(mutant, root)
            except StaleMutant as error:
                record.update(outcome="stale", failing=[str(error)], seconds=0.0)
                results.append(record)
                print(f"  {mutant.name:26s} STALE: {error}", flush=True)
                continue
            run = run_tests(root, mutant.tests, mutant.select, cache, args.timeout, mutant.name)
            outcome, failing = classify(run, root)
            record.update(outcome=outcome, failing=failing, seconds=round(run["seconds"], 2),
                          passed=[c["id"] for c in run["cases"] if c["outcome"] == "passed"],
                          mjbench_file=run["imported"].get("mjbench_file"), kernel_c=run["imported"].get("kernel_c"),
                          tests_run=len(run["cases"]))
            if outcome in ("error", "survived"):
                record["output_tail"] = run["output_tail"]
            results.append(record)
            print(f"  {mutant.name:26s} {outcome:8s} {run['seconds']:6.1f} s  {', '.join(failing[:3])}"
                  + (" ..." if len(failing) > 3 else ""), flush=True)
            if not args.keep:
                shutil.rmtree(tmp / mutant.name, ignore_errors=True)
    finally:
        if not args.keep:
            shutil.rmtree(tmp, ignore_errors=True)
        else:
            print(f"mutation: copies kept in {tmp}")

    total = time.perf_counter() - started
    killed = [r for r in results if r["outcome"] in ("killed", "timeout")]
    score = len(killed) / len(results) if results else 0.0
    print()
    print("| mutant | outcome | killed by (failed tests) | passed anyway | time (s) |")
    print("|---|---|---|---|---:|")
    for r in results:
        by = "<br>".join(r["failing"]) if r["outcome"] == "killed" else "; ".join(r["failing"])
        passed = _grouped(r.get("passed", []))
        print(f"| {r['name']} | {r['outcome']} | {by} | {passed} | {r['seconds']:.1f} |")
    print()
    print(f"mutation score: {len(killed)}/{len(results)} = {score:.0%}; total {total:.1f} s "
          f"(baseline {baseline['seconds']:.1f} s)")
    if args.out:
        args.out.parent.mkdir(parents=True, exist_ok=True)
        args.out.write_text(json.dumps({
            "score": score, "killed": len(killed), "mutants": len(results), "seconds": round(total, 1),
            "baseline": {"seconds": round(baseline["seconds"], 2), "tests": len(baseline["cases"]),
                         "mjbench_file": baseline["imported"].get("mjbench_file")},
            "python": sys.executable, "results": results,
        }, indent=2))
    return 0 if results and len(killed) == len(results) else 1


if __name__ == "__main__":
    sys.exit(main())
