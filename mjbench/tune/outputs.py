"""What a tuning folder holds besides the study: ``tuned.yaml``, ``trials.csv``, ``history.png``.

``tuned.yaml`` (:mod:`mjbench.laws.tuned` reads it) is the best complete trial's settings with
the record of how they were found: its score and the defaults' score on the train split, the
trial counts, the objective, the pruning rule, the seed, the batch, the search space, the train
runs and the versions. ``trials.csv`` has one row per trial: ``number, state, score,
duration_s, pruned_after_runs, param_NAME...``. ``history.png`` is the score per trial (pruned
trials at their bound, marked) with the best so far.
"""

from __future__ import annotations

import csv
import io
import math
import sys
from datetime import datetime, timezone
from pathlib import Path

from mjbench.io.atomic import write_text_atomic
from mjbench.laws.tuned import TUNED_FILE
from mjbench.suite.objective import OBJECTIVE_TEXT

PRUNING_TEXT = ("a trial stops once the lower bound of its final score, (sum of its run scores so far) / (number of "
                "runs), exceeds the best score of the trials finished before its batch began: it can no longer win")


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    from mjbench import __version__

    out = {"mjbench": __version__, "python": sys.version.split()[0]}
    for package in ("mujoco", "optuna"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def command_line(setup, trials: int, seed: int, batch: int, default_batch: int) -> str:
    """The command that makes this study again (``--out`` left out)."""
    text = f"mjbench tune {setup.suite_path.name if setup.suite_path else setup.suite_name} --law {setup.law_spec} --trials {trials} --seed {seed}"
    if batch != default_batch:
        text += f" --batch {batch}"
    if setup.split != "train":
        text += f" --split {setup.split}"
    return text


def summary(setup, study, *, seed: int, batch: int, default_batch: int) -> dict:
    """The tuned.yaml object (module docstring); ``score`` is None while no trial is complete."""
    from optuna.trial import TrialState

    from mjbench.tune.space import describe_space

    trials = study.get_trials(deepcopy=False)
    complete = [t for t in trials if t.state == TrialState.COMPLETE and t.value is not None]
    counts = {state: sum(t.state == getattr(TrialState, state.upper()) for t in trials)
              for state in ("complete", "pruned", "fail")}
    defaults = [t for t in complete if t.user_attrs.get("defaults")]
    best = min(complete, key=lambda t: (t.value, t.number)) if complete else None
    finished = counts["complete"] + counts["pruned"]
    return {
        "law": setup.arm.law,
        "arm": setup.arm.label,
        "settings": ({**setup.arm.settings, **best.params} if best else None),
        "score": best.value if best else None,
        "default_score": defaults[0].value if defaults else None,
        "best_trial": best.number if best else None,
        "trials": finished,
        "complete": counts["complete"],
        "pruned": counts["pruned"],
        "failed": counts["fail"],
        "split": setup.split,
        "suite": setup.suite_name,
        "baseline": setup.baseline.label,
        "objective": OBJECTIVE_TEXT,
        "pruning": PRUNING_TEXT,
        "seed": int(seed),
        "batch": int(batch),
        "sampler": "optuna TPESampler (constant_liar), seeded per batch; trial 0 = the law's defaults",
        "space": describe_space(setup.distributions),
        "fixed_settings": dict(setup.arm.settings),
        "runs": [f"{r.scenario_name} seed {r.seed}" for r in setup.runs],
        "command": command_line(setup, finished, seed, batch, default_batch),
        "versions": _versions(),
        "made_at": datetime.now(timezone.utc).isoformat(timespec="seconds"),
    }


def trials_csv(study, names: list[str]) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["number", "state", "score", "duration_s", "pruned_after_runs"] + [f"param_{n}" for n in names])
    for t in study.get_trials(deepcopy=False):
        duration = t.duration.total_seconds() if t.duration is not None else None
        pruned_after = (max(t.intermediate_values) + 1) if t.state.name == "PRUNED" and t.intermediate_values else ""
        writer.writerow([t.number, t.state.name.lower(), "" if t.value is None else repr(float(t.value)),
                         "" if duration is None else f"{duration:.3f}", pruned_after]
                        + ["" if n not in t.params else repr(t.params[n]) for n in names])
    return buffer.getvalue()


def plot_history(study, path: Path, title: str) -> Path:
    """Score per trial (complete: dots, pruned: crosses at their bound) and the best so far."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trials = [t for t in study.get_trials(deepcopy=False) if t.state.name in ("COMPLETE", "PRUNED") and t.value is not None]
    fig, ax = plt.subplots(figsize=(8, 4))
    complete = [(t.number, t.value) for t in trials if t.state.name == "COMPLETE"]
    pruned = [(t.number, t.value) for t in trials if t.state.name == "PRUNED"]
    if complete:
        ax.plot(*zip(*complete), "o", color="#4c72b0", ms=5, label="complete")
    if pruned:
        ax.plot(*zip(*pruned), "x", color="#c44e52", ms=6, label="pruned (at its lower bound)")
    best, steps = math.inf, []
    for t in sorted(trials, key=lambda t: t.number):
        if t.state.name == "COMPLETE":
            best = min(best, t.value)
        if math.isfinite(best):
            steps.append((t.number, best))
    if steps:
        ax.step(*zip(*steps), where="post", color="k", lw=1.2, label="best so far")
    defaults = [t for t in trials if t.user_attrs.get("defaults") and t.state.name == "COMPLETE"]
    if defaults:
        ax.axhline(defaults[0].value, color="#55a868", ls="--", lw=1, label=f"defaults ({defaults[0].value:.3f})")
    ax.axhline(1.0, color="0.5", ls=":", lw=1, label="baseline (1)")
    return finish_score_figure(fig, ax, [v for _, v in complete + pruned], xlabel="trial",
                               ylabel="score (mean RMS(y - y0) ratio, failure = penalty)", title=title, path=path)


def finish_score_figure(fig, ax, values, *, xlabel: str, ylabel: str, title: str, path: Path) -> Path:
    """The end of a score-per-iteration figure (a tune study's history, a training's learning
    curve): a log y axis where the scores span more than 5x, integer x ticks, labels, legend, saved."""
    if len(values) and max(values) > 5 * max(min(values), 1e-9) and min(values) > 0:
        ax.set_yscale("log")
    from matplotlib.ticker import MaxNLocator

    ax.xaxis.set_major_locator(MaxNLocator(integer=True))
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title, fontsize=10)
    ax.legend(fontsize=8)
    fig.tight_layout()
    from mjbench.io.figures import save_figure

    return save_figure(fig, path, dpi=110)


def write_outputs(setup, study, out: Path, *, seed: int, batch: int, default_batch: int, log) -> dict:
    """Write tuned.yaml (once a trial is complete), trials.csv, history.png and report.html."""
    import yaml

    from mjbench.io.report_cli import write_report_and_say

    data = summary(setup, study, seed=seed, batch=batch, default_batch=default_batch)
    names = list(setup.distributions)
    write_text_atomic(out / "trials.csv", trials_csv(study, names))
    plot_history(study, out / "history.png", f"mjbench tune {setup.arm.label} on {setup.suite_name} ({setup.split} split)")
    if data["settings"] is not None:
        header = (f"# mjbench tune: the settings of {setup.arm.label} with the best score on the {setup.split} split of "
                  f"suite {setup.suite_name}\n# made by: {data['command']}\n"
                  f"# use it in a suite's laws: as {setup.arm.label}@PATH (PATH relative to the suite file)\n")
        write_text_atomic(out / TUNED_FILE, header + yaml.safe_dump(data, sort_keys=False, width=120))
    log(write_report_and_say(out))
    return data
