"""The tuning study: one law, a suite's train split, a fixed budget of trials (docs/laws.md, "Tuning").

A *trial* is one set of the law's tunable settings (:mod:`mjbench.tune.space`), scored on every
run of the train split (each scenario with each train seed, in the suite's order) by the one
objective of :mod:`mjbench.suite.objective`: the mean of score_r, the RMS(y - y0) ratio to the
suite's baseline on the same scenario and seed, a failed run counted as ``FAILURE_PENALTY``.

The rules, each chosen so that a study is reproducible and resumable:

* **Trial 0 is the law's defaults** (its ``__init__`` defaults), so the tuned settings are never
  worse on the train split than the untuned ones, and ``default_score`` is reported beside ``score``.
* **Batches.** Trials are asked ``batch`` at a time (default 4) from a TPE sampler seeded with
  ``seed`` and the batch's first trial number (``constant_liar``: the batch's other trials are
  known to be running), and the next batch is asked only when this one is finished. So the
  settings tried depend on ``seed``, ``batch`` and the scores, never on ``--jobs``, the executor
  or how fast the runs finish.
* **Pruning** ("cannot win"): after each of its runs, a trial reports the lower bound of its
  final score, (sum of its scores so far) / (number of runs), which holds because no run scores
  below 0. Once that bound exceeds the best score of the trials finished before its batch
  began, the trial cannot be the best and stops there (Optuna state PRUNED, its bound as value).
  A failed run adds FAILURE_PENALTY / runs at once, so a setting that drops a pendulum is
  usually pruned at its first failure.
* **Resume.** The study lives in ``DIR/study.db`` (Optuna's SQLite storage) and every run's
  record in ``DIR/runs.jsonl`` (keyed by scenario, seed and a hash of the law's settings), so
  rerunning the same command with a larger ``--trials`` adds trials: finished (complete or
  pruned) trials are never rerun. A trial cut by Ctrl-C or a kill is marked FAIL and asked
  again with the same settings; its runs that had finished are read back, not rerun.
* Only this process writes the storage; workers (local processes or Ray tasks) run simulations.
"""

from __future__ import annotations

import hashlib
import json
import math
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from mjbench.errors import MjbenchInputError
from mjbench.laws.arms import Arm, arm_scenario, parse_arm
from mjbench.suite.objective import FAILURE_PENALTY, run_score
from mjbench.sweep.executors import RunTask
from mjbench.sweep.store import FINAL_STATUSES, RunStore

STUDY_FILE = "study.db"
DEFAULT_BATCH = 4
MAX_LOSSES = 2  # a run whose worker dies this often fails its trial (marked FAIL, redone on resume)


@dataclass(frozen=True)
class TrainRun:
    """One run of the train split: the scenario for the tuned law's arm and for the baseline."""

    scenario_name: str
    seed: int
    law_scenario: object
    baseline_scenario: object


@dataclass(frozen=True)
class TuneSetup:
    """Everything a study needs, checked before anything is written."""

    suite_path: Path
    suite_name: str
    split: str
    law_spec: str
    arm: Arm
    law_class: type
    baseline: Arm
    runs: tuple[TrainRun, ...]
    distributions: dict
    defaults: dict

    def identity(self, seed: int) -> dict:
        """What a resumed study must have been made with (stored in the study's user attributes)."""
        from mjbench.tune.space import describe_space

        return {"suite": self.suite_name, "split": self.split, "law": self.arm.law, "arm": self.arm.label,
                "fixed_settings": self.arm.settings, "baseline": self.baseline.label, "seed": int(seed),
                "space": describe_space(self.distributions),
                "runs": [f"{r.scenario_name}__s{r.seed}" for r in self.runs],
                "scenarios": scenario_fingerprint(self.runs)}


def prepare(suite: str | Path, law_spec: str, split: str = "train") -> TuneSetup:
    """Read the suite and the law; MjbenchInputError (exit 2) for anything wrong."""
    from mjbench.laws.registry import get_law
    from mjbench.resources import resolve_input_path
    from mjbench.suite.plan import load_suite_plan, read_suite
    from mjbench.tune.space import search_space

    if "@" in law_spec:
        raise MjbenchInputError(f"--law {law_spec}: tune a law by name (NAME or NAME:key=value for fixed settings), "
                                "not a tuned.yaml")
    path = resolve_input_path(suite, what="suite")
    definition = read_suite(path)
    arm = parse_arm(law_spec, base=path.parent)
    law_class = get_law(arm.law)
    distributions, defaults = search_space(law_class, arm.settings)
    baseline_specs = [spec for spec in definition.laws if "@" not in spec and parse_arm(spec).label == definition.baseline]
    if not baseline_specs:
        raise MjbenchInputError(f"{path}: baseline {definition.baseline!r} is not one of the laws; the ratios need it")
    baseline_spec = baseline_specs[0]
    specs = [baseline_spec] + ([law_spec] if arm.label != definition.baseline else [])
    plan = load_suite_plan(path, split=split, arms=specs)
    baseline = plan.arms[0]
    by_key = {(r.scenario_name, r.seed, r.arm): r for r in plan.runs}
    runs = []
    for run in plan.runs:
        if run.arm != baseline.label:
            continue
        law_run = by_key.get((run.scenario_name, run.seed, arm.label), run)
        runs.append(TrainRun(run.scenario_name, run.seed, law_run.scenario, run.scenario))
    return TuneSetup(path, plan.name, split, law_spec, arm, law_class, baseline, tuple(runs), distributions, defaults)


def scenario_fingerprint(runs) -> str:
    """A hash of every train run's scenario (for both arms): a resumed study must run the same ones."""
    digest = hashlib.sha1()
    for run in runs:
        digest.update(run.law_scenario.model_dump_json().encode())
        digest.update(run.baseline_scenario.model_dump_json().encode())
    return digest.hexdigest()[:16]


def settings_key(law: str, adaptation: str | None, settings: dict) -> str:
    """A short stable hash of a law's settings (the run records' key)."""
    text = json.dumps([law, adaptation, settings], sort_keys=True, default=repr)
    return hashlib.sha1(text.encode()).hexdigest()[:12]


def run_id(run: TrainRun, key: str) -> str:
    return f"{run.scenario_name}__s{run.seed}__{key}"


def _storage_url(out: Path) -> str:
    return f"sqlite:///{(out / STUDY_FILE).resolve()}"


def open_study(setup: TuneSetup, out: Path, seed: int):
    """The study in ``out/study.db``, created (trial 0 = the defaults enqueued) or resumed; a study
    made with other arguments is refused."""
    import optuna

    optuna.logging.set_verbosity(optuna.logging.WARNING)
    out.mkdir(parents=True, exist_ok=True)
    study = optuna.create_study(study_name="mjbench-tune", storage=_storage_url(out), load_if_exists=True,
                                direction="minimize", sampler=optuna.samplers.TPESampler(seed=seed))
    identity = setup.identity(seed)
    stored = study.user_attrs.get("identity")
    if stored is None:
        study.set_user_attr("identity", identity)
        study.enqueue_trial(setup.defaults, user_attrs={"defaults": True})
    elif stored != identity:
        differs = sorted(k for k in identity if stored.get(k) != identity[k])
        raise MjbenchInputError(f"{out / STUDY_FILE}: this folder holds a study made with other arguments "
                                f"({', '.join(differs)} differ: {stored.get(differs[0])!r} there, "
                                f"{identity[differs[0]]!r} now); give another --out, or the same suite, law, split and seed")
    return study


def recover(study) -> int:
    """Mark trials left RUNNING by a killed process as FAIL and ask every FAIL trial again with its
    settings (once); returns how many are asked again."""
    from optuna.trial import TrialState

    for trial in study.get_trials(deepcopy=False, states=(TrialState.RUNNING,)):
        study._storage.set_trial_state_values(trial._trial_id, TrialState.FAIL)
    trials = study.get_trials(deepcopy=False)
    redone = {t.user_attrs.get("redo_of") for t in trials}
    again = 0
    for trial in trials:
        if trial.state == TrialState.FAIL and trial.number not in redone and trial.params:
            attrs = {"redo_of": trial.number, **({"defaults": True} if trial.user_attrs.get("defaults") else {})}
            study.enqueue_trial(trial.params, user_attrs=attrs)
            again += 1
    return again


def finished_trials(study) -> list:
    from optuna.trial import TrialState

    return study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED))


def best_complete(study) -> float:
    from optuna.trial import TrialState

    values = [t.value for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,)) if t.value is not None]
    return min(values) if values else math.inf


class _TrialRun:
    """One trial of a batch while it runs."""

    def __init__(self, trial, setup: TuneSetup):
        self.trial = trial
        self.settings = {**setup.arm.settings, **trial.params}
        self.arm = Arm(f"trial{trial.number}", setup.arm.law, self.settings, setup.arm.adaptation)
        self.key = settings_key(self.arm.law, self.arm.adaptation, self.settings)
        self.next = 0          # the next run to submit
        self.scored = 0        # runs scored, in order
        self.total = 0.0
        self.scores: list[float] = []
        self.results: dict[int, dict] = {}
        self.losses: dict[int, int] = {}
        self.retry: list[int] = []  # runs whose worker died, to submit again
        self.finished = False
        self.started = time.perf_counter()
        self.scenarios: dict[int, object] = {}

    def scenario(self, index: int, run: TrainRun):
        if index not in self.scenarios:
            self.scenarios[index] = arm_scenario(run.law_scenario, self.arm)
        return self.scenarios[index]


def tune(setup: TuneSetup, out: str | Path, *, trials: int, seed: int = 0, batch: int = DEFAULT_BATCH,
         executor: str = "local", jobs: int = 2, address: str | None = None,
         log: Callable[[str], None] | None = None, lockstep: bool = True) -> dict:
    """Run the study until it holds ``trials`` finished trials; returns the summary
    (:func:`mjbench.tune.outputs.summary`) and writes the folder's files. ``lockstep`` (local
    executor): a vectorized law's runs of a trial step together (docs/laws.md), with the same
    scores as one by one."""
    import optuna
    from optuna.trial import TrialState

    from mjbench.tune.outputs import write_outputs
    from mjbench.tune.pool import make_pool

    out = Path(out)
    log = log or (lambda line: print(line, flush=True))
    study = open_study(setup, out, seed)
    again = recover(study)
    if again:
        log(f"tune: {again} trial(s) cut short before are asked again with their settings")
    store = RunStore(out)
    store.open()
    pool = None
    batch_trials: list[_TrialRun] = []
    start = time.perf_counter()
    try:
        baselines = _baseline_records(setup, store, executor, jobs, address, log)
        records = store.read()
        done = len(finished_trials(study))
        if done >= trials:
            log(f"tune: the study already holds {done} finished trials (--trials {trials}); nothing to run")
        while len(finished_trials(study)) < trials:
            finished = len(finished_trials(study))
            size = min(batch, trials - finished)
            first = len(study.get_trials(deepcopy=False))
            study.sampler = optuna.samplers.TPESampler(seed=(seed * 1_000_003 + first) % 2**32, constant_liar=True)
            best_before = best_complete(study)
            batch_trials = [_TrialRun(study.ask(setup.distributions), setup) for _ in range(size)]
            if pool is None:
                pool = make_pool(executor, jobs, address)
            _run_batch(setup, study, batch_trials, best_before, pool, store, records, baselines, trials, log,
                       lockstep=lockstep)
            batch_trials = []
    except KeyboardInterrupt:
        for item in batch_trials:
            if not item.finished:
                item.trial.set_user_attr("interrupted", True)
                study.tell(item.trial, state=TrialState.FAIL)
        if pool is not None:
            pool.close(interrupted=True)
            pool = None
        store.close()
        write_outputs(setup, study, out, seed=seed, batch=batch, default_batch=DEFAULT_BATCH, log=log)
        raise KeyboardInterrupt(f"{len(finished_trials(study))} trials are finished and kept in {out / STUDY_FILE}; "
                                "rerun the same command to go on") from None
    finally:
        if pool is not None:
            pool.close()
        store.close()
    summary = write_outputs(setup, study, out, seed=seed, batch=batch, default_batch=DEFAULT_BATCH, log=log)
    log(f"tune {setup.arm.label}: {len(finished_trials(study))} trials, best score {summary['score']:.4f} "
        f"(defaults {summary['default_score']:.4f}) in {time.perf_counter() - start:.1f} s")
    return summary


@dataclass(frozen=True)
class _BaselineRun:
    """A baseline run as the resumable-run loop takes it (:func:`mjbench.sweep.run.run_recorded`)."""

    run_id: str
    scenario: object
    arm: str

    def describe(self) -> dict:
        return {"arm": self.arm}


def _baseline_records(setup: TuneSetup, store: RunStore, executor: str, jobs: int,
                      address: str | None, log) -> dict:
    """{(scenario, seed): the baseline's record}, running the ones not recorded through the
    sweep's and the suite's resumable-run loop (lost runs run again; the trials cannot use it:
    docs/sweeps.md)."""
    from mjbench.sweep.run import run_recorded

    key = settings_key(setup.baseline.law, setup.baseline.adaptation, setup.baseline.settings)
    ids = {(r.scenario_name, r.seed): run_id(r, "base-" + key) for r in setup.runs}
    runs = [_BaselineRun(ids[(r.scenario_name, r.seed)], r.baseline_scenario, setup.baseline.label) for r in setup.runs]
    said: list[str] = []
    result = run_recorded(runs, store.out, name=f"tune: the baseline {setup.baseline.label} on the {setup.split} split",
                          store=store, executor=executor, jobs=jobs, address=address, progress=False,
                          log=said.append, run_lines=False)
    if result.ran:  # quiet when every baseline run was read back
        log(said[-1])
    out = {}
    for (name, seed), rid in ids.items():
        record = result.records.get(rid)
        if record is None or record.get("status") not in FINAL_STATUSES:
            raise MjbenchInputError(f"the baseline's run {rid} did not finish ({(record or {}).get('error', 'lost')}); rerun to retry")
        out[(name, seed)] = record
    return out


def _trials_in_lockstep(setup, batch: list[_TrialRun], pool, store, records) -> None:
    """A vectorized law's trials (docs/laws.md, "Writing a fast law"): each trial's runs not yet
    recorded stepped together in lockstep in this process (:mod:`mjbench.sweep.batched`), one
    group per trial (its settings are the group's), recorded as the pool's records are; runs a
    group cannot take are left for the pool. Every run of such a trial runs (no early stop on
    the pruning bound), and each gives the outcome it gives alone, so the scores do not change."""
    from mjbench.laws.registry import get_law
    from mjbench.laws.vectorized import is_vectorized
    from mjbench.sweep.batched import batch_groups, run_groups

    if not is_vectorized(get_law(setup.arm.law)):
        return
    runs = setup.runs
    for item in batch:
        tasks = [RunTask(run_id(run, item.key), item.scenario(k, run)) for k, run in enumerate(runs)
                 if (records.get(run_id(run, item.key)) or {}).get("status") not in FINAL_STATUSES]

        def record(outcome: dict, item: _TrialRun = item) -> None:
            kept = {**outcome, "arm": item.arm.label, "trial": item.trial.number, "executor": pool.kind}
            store.append(kept)
            records[kept["run_id"]] = kept

        groups, _ = batch_groups(tasks, thesis=False, lockstep=True)
        run_groups(groups, record, jobs=pool.jobs)  # what they leave runs in the pool, as before


def _run_batch(setup, study, batch: list[_TrialRun], best_before: float, pool, store, records, baselines,
               budget: int, log, *, lockstep: bool = True) -> None:
    """Run the batch's trials: each trial's runs in order (at most ``pool.jobs`` at once over the
    batch, earlier trials first); score, report, prune and tell as their runs come in.
    ``lockstep``: a vectorized law's trials first step their runs in lockstep
    (:func:`_trials_in_lockstep`)."""
    from optuna.trial import TrialState

    from mjbench.suite.leaderboard import run_summary

    runs = setup.runs
    n_runs = len(runs)
    if lockstep and pool.kind == "local":
        _trials_in_lockstep(setup, batch, pool, store, records)

    def advance(item: _TrialRun) -> None:
        while not item.finished and item.scored in item.results:
            index = item.scored
            record = item.results[index]
            base = baselines[(runs[index].scenario_name, runs[index].seed)]
            score = run_score(run_summary(record, base))
            item.scores.append(score)
            item.total += score
            item.scored += 1
            bound = item.total / n_runs
            item.trial.report(bound, index)
            if item.scored == n_runs:
                _finish(item, TrialState.COMPLETE, bound)
            elif bound > best_before:
                _finish(item, TrialState.PRUNED, bound)

    def _finish(item: _TrialRun, state, value: float) -> None:
        item.finished = True
        item.trial.set_user_attr("settings", item.settings)
        item.trial.set_user_attr("run_scores", item.scores)
        item.trial.set_user_attr("runs", n_runs)
        wall = time.perf_counter() - item.started
        item.trial.set_user_attr("wall_time_s", round(wall, 3))
        if state == TrialState.COMPLETE:
            study.tell(item.trial, value)
        else:
            study.tell(item.trial, state=TrialState.PRUNED)
        best = best_complete(study)
        done = len(finished_trials(study))
        what = "" if state == TrialState.COMPLETE else f" pruned after {item.scored}/{n_runs} runs (bound)"
        shown = "-" if not math.isfinite(best) else f"{best:.4f}"
        log(f"trial {item.trial.number} [{done}/{budget}] score {value:.4f}{what} best {shown} ({wall:.1f} s)")

    while True:
        # runs already recorded (a trial asked again after an interruption) are read back at once
        progressed = True
        while progressed:
            progressed = False
            for item in batch:
                while not item.finished and item.retry and pool.free > 0:
                    index = item.retry.pop(0)
                    pool.submit((item, index), RunTask(run_id(runs[index], item.key), item.scenario(index, runs[index])))
                while not item.finished and item.next < n_runs:
                    rid = run_id(runs[item.next], item.key)
                    record = records.get(rid)
                    if record is not None and record.get("status") in FINAL_STATUSES:
                        item.results[item.next] = record
                        item.next += 1
                        progressed = True
                        continue
                    if pool.free <= 0:
                        break
                    pool.submit((item, item.next), RunTask(rid, item.scenario(item.next, runs[item.next])))
                    item.next += 1
                before = item.scored
                advance(item)
                progressed = progressed or item.scored != before
        if all(item.finished for item in batch):
            return
        for (item, index), outcome in pool.wait(0.5):
            if outcome.get("status") == "lost":
                item.losses[index] = item.losses.get(index, 0) + 1
                if item.losses[index] >= MAX_LOSSES and not item.finished:
                    item.finished = True
                    item.trial.set_user_attr("lost", outcome.get("error"))
                    study.tell(item.trial, state=TrialState.FAIL)
                    log(f"trial {item.trial.number}: run {outcome['run_id']} lost its worker {MAX_LOSSES} times "
                        f"({outcome.get('error')}); the trial is marked failed and asked again on the next resume")
                elif not item.finished:
                    item.retry.append(index)
                continue
            record = {**outcome, "arm": item.arm.label, "trial": item.trial.number, "executor": pool.kind}
            store.append(record)
            records[record["run_id"]] = record
            item.results[index] = record
            advance(item)


__all__ = ["DEFAULT_BATCH", "FAILURE_PENALTY", "TuneSetup", "prepare", "tune"]
