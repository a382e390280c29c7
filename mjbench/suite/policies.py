"""A learning-environment policy as one more row of a suite's leaderboard.

    mjbench suite scenarios/suites/thesis.yaml --out runs/suites/thesis      # the laws, first
    python -c "from mjbench.suite.policies import add_policy; ..."             # then the policy

:func:`add_policy` runs ``make_policy(env)`` through :func:`mjbench.envs.parallel_env` on
exactly the scenarios the suite ran for its baseline, one episode per scenario and seed (the
baseline run's own scenario object: its seed, its start-angle jitter, its faults, its duration),
appends the episodes to the suite folder's ``runs.jsonl`` as records of the same form as the
laws' (``mjbench.sweep.outcome.finished_outcome``), and rewrites ``leaderboard.json/.csv/.md/.png``
and ``report.html`` with the policy as a row, its ratios against the same baseline runs. Done
episodes are not run again (resumable, as the suite is). A later ``mjbench suite`` on the same
folder rewrites the leaderboard without the policy's row (its records stay in runs.jsonl);
call :func:`add_policy` again to put it back (nothing reruns).

``information``: ``"local"`` for a policy that uses only what each agent observes (the
default environment), ``"global"`` where it reads the global state: the row is then labelled
``(centralized)``, as ``lqr_centralized`` is. An episode that used the global state while
``information="local"`` is refused.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from mjbench.errors import MjbenchInputError
from mjbench.laws.arms import Arm
from mjbench.suite.leaderboard import write_leaderboard
from mjbench.suite.plan import SuitePlan, SuiteRun, load_suite_plan
from mjbench.sweep.outcome import finished_outcome
from mjbench.sweep.store import RunStore


def policy_runs(plan: SuitePlan, label: str) -> list[tuple[SuiteRun, str]]:
    """(the baseline run whose scenario the policy gets, the policy run's id), in the suite's order."""
    return [(run, f"{run.scenario_name}__{label}__s{run.seed}") for run in plan.runs if run.arm == plan.suite.baseline]


def add_policy(suite: str | Path, out: str | Path, label: str, make_policy: Callable, *, information: str = "local",
               env_options: dict | None = None, log: Callable[[str], None] | None = None, split: str = "test") -> dict:
    """Run ``make_policy(env) -> policy`` (a callable ``policy(observations, infos) -> actions``,
    e.g. :class:`mjbench.envs.LawPolicy`) over the suite and add it to the leaderboard in ``out``.

    Args:
        suite: the suite file or built-in name the folder was made with.
        out: the suite's results folder (``mjbench suite ... --out``): its baseline runs must be recorded.
        label: the row's name; not one of the suite's laws.
        information: ``"local"`` or ``"global"`` (module docstring).
        env_options: keyword arguments of :func:`mjbench.envs.parallel_env` (``message``, ``global_state``, ...).
        split: the suite's split the folder holds (``mjbench suite --split``; default ``test``).

    Returns:
        The leaderboard (``leaderboard.json``'s object).
    """
    from mjbench.envs.parallel import parallel_env
    from mjbench.envs.policy import run_episode
    from mjbench.io.report_cli import write_report_and_say
    from mjbench.suite.leaderboard import build_leaderboard

    log = log or (lambda line: print(line, flush=True))
    if information not in ("local", "global"):
        raise MjbenchInputError(f"information: {information!r}; give 'local' or 'global'")
    plan = load_suite_plan(suite, split=split)
    if label in {arm.label for arm in plan.arms}:
        raise MjbenchInputError(f"{label!r} is already a law of suite {plan.name}; give the policy another label")
    out = Path(out)
    store = RunStore(out)
    records = store.read()
    missing = [run.run_id for run in plan.runs if run.arm == plan.suite.baseline and run.run_id not in records]
    if missing:
        raise MjbenchInputError(f"{out}: the baseline's runs are not recorded ({len(missing)} missing, e.g. {missing[0]}); "
                                f"run mjbench suite {plan.path} --out {out} first")
    pending = [(run, run_id) for run, run_id in policy_runs(plan, label) if run_id not in records]
    store.open()
    try:
        for number, (run, run_id) in enumerate(pending, start=1):
            env = parallel_env(run.scenario, **(env_options or {}))
            try:
                result = run_episode(env, make_policy(env), seed=run.seed)
            finally:
                env.close()
            metrics = result["metrics"]
            used_global = bool(metrics.get("learning_env", {}).get("global_state_used"))
            if used_global and information == "local":
                raise MjbenchInputError(f"{run_id}: the episode used the global state; add it with information='global'")
            record = {"scenario_name": run.scenario_name, "arm": label, "law": label, "seed": run.seed,
                      "run_id": run_id, "executor": "learning_env", "information": information,
                      **finished_outcome(metrics, result["ended"], result["steps"])}
            store.append(record)
            records[run_id] = record
            log(f"[{number}/{len(pending)}] {run_id} {record['status']}")
    finally:
        store.close()
    extended = SuitePlan(plan.suite, plan.path, plan.arms + (Arm(label=label, law=label),),
                         plan.runs + tuple(SuiteRun(run_id, run.scenario_name, label, label, run.seed, run.scenario)
                                           for run, run_id in policy_runs(plan, label)),
                         plan.seeded, plan.split, plan.scenario_names)
    in_plan = {run.run_id for run in extended.runs}
    kept = {k: v for k, v in records.items() if k in in_plan}
    write_leaderboard(out, extended, kept, information={label: information})
    log(write_report_and_say(out))
    return build_leaderboard(extended, kept, information={label: information})
