"""``mjbench train``: CMA-ES over the learned law's residual weights on a suite's train split.

The policy (:mod:`mjbench.laws.learned`): consensus + u_max tanh(w2 . tanh(W1 f + b1) + b2), one
network per cart type, every weight a coordinate of one flat vector theta
(:func:`~mjbench.laws.learned.networks_from_vector`; 98 numbers with 8 hidden units).

The search (N. Hansen, "The CMA Evolution Strategy: A Tutorial", arXiv:1604.00772, 2016; the
``cma`` package): theta_0 = 0 (the consensus law exactly), step size ``sigma0``, ``population``
candidates per generation, ``generations`` generations. A candidate's objective is the suite's
own (:mod:`mjbench.suite.objective`, the one ``mjbench tune`` minimizes and the leaderboard
ranks by): the mean over the split's runs (each scenario with each seed) of the RMS(y - y0)
ratio to the suite's baseline (``adaptive_off``) on the same scenario and seed, a failed run
counted as 10. Every run goes through :func:`mjbench.sweep.executors.execute_run`, as a tune
trial's does, so it runs the compiled kernel (the law kind L_LEARNED, bit for bit the Python
reference and so the PettingZoo environment's dynamics; tests/test_learned.py).

Rules:

* **Seeded and jobs-independent.** CMA's seed is ``seed + 1`` (cma treats 0 as "from the clock");
  the scenarios' seeds are the suite's. The candidates of a generation depend only on the
  scores of the earlier ones, which depend only on the candidates (a run is deterministic), never
  on ``--jobs`` or on which run finishes first. numpy's global generator (which cma samples from)
  is saved with the search state and restored around every run in this process.
* **The result is the best candidate evaluated** (lowest objective, the earliest on a tie), not
  CMA's mean: its train score is measured, not assumed.
* **Never half-written, resumable.** After every generation DIR/policy.npz (the best so far),
  DIR/train.csv, DIR/candidates.npz (every theta and score), DIR/learning_curve.png,
  DIR/train.yaml and DIR/state.pkl (the CMA state) are each written to a temporary file and
  renamed. Ctrl-C loses at most the generation in flight; rerunning the same command (a larger
  ``--generations`` too) resumes after the last finished generation. Another suite, seed,
  population, hidden size, sigma0 or u_max in the same folder is refused.
"""

from __future__ import annotations

import csv
import hashlib
import io
import json
import math
import pickle
import shutil
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from mjbench.errors import MjbenchInputError
from mjbench.io.atomic import write_text_atomic
from mjbench.laws.arms import Arm, arm_scenario
from mjbench.learn.defaults import DEFAULT_GENERATIONS, DEFAULT_POPULATION, DEFAULT_SIGMA0
from mjbench.laws.learned import DEFAULT_HIDDEN, DEFAULT_U_MAX_V, n_parameters, networks_from_vector, save_weights
from mjbench.suite.objective import FAILURE_PENALTY, OBJECTIVE_TEXT, run_score
from mjbench.sweep.executors import RunTask

POLICY_FILE = "policy.npz"
STATE_FILE = "state.pkl"
CANDIDATE_DIR = "candidates"
INSTALL_HINT = 'pip install "mjbench[train]"'


def require_cma():
    """The ``cma`` module, or a one-line MjbenchInputError (exit 2) naming the extra."""
    try:
        import cma
    except ImportError:
        raise MjbenchInputError(f"mjbench train needs CMA-ES from the cma package: {INSTALL_HINT} (or pip install cma)") from None
    return cma


@dataclass(frozen=True)
class TrainConfig:
    """The search's settings (``identity`` is what a resumed folder must have been made with)."""

    generations: int = DEFAULT_GENERATIONS
    population: int = DEFAULT_POPULATION
    seed: int = 0
    sigma0: float = DEFAULT_SIGMA0
    hidden: int = DEFAULT_HIDDEN
    u_max_v: float = DEFAULT_U_MAX_V
    jobs: int = 2

    def check(self) -> None:
        for name, value, low in (("--generations", self.generations, 1), ("--population", self.population, 2),
                                 ("--hidden", self.hidden, 1), ("--jobs", self.jobs, 1)):
            if not isinstance(value, int) or value < low:
                raise MjbenchInputError(f"{name} {value}: give a whole number >= {low}")
        if not 0 <= self.seed < 2**31 - 1:
            raise MjbenchInputError(f"--seed {self.seed}: give a seed from 0 to 2**31 - 2")
        for name, value in (("--sigma0", self.sigma0), ("--u-max", self.u_max_v)):
            if not (math.isfinite(value) and value > 0.0):
                raise MjbenchInputError(f"{name} {value}: give a finite number > 0")


def prepare(suite: str | Path, split: str = "train"):
    """The suite's runs for the ``learned`` law and its baseline (:func:`mjbench.tune.study.prepare`)."""
    from mjbench.tune.study import prepare as prepare_tune

    return prepare_tune(suite, "learned", split=split)


def _fingerprint(setup) -> str:
    from mjbench.tune.study import scenario_fingerprint

    return scenario_fingerprint(setup.runs)


def identity(setup, config: TrainConfig) -> dict:
    return {"suite": setup.suite_name, "split": setup.split, "scenarios": _fingerprint(setup),
            "runs": [f"{r.scenario_name}__s{r.seed}" for r in setup.runs], "seed": config.seed,
            "population": config.population, "sigma0": config.sigma0, "hidden": config.hidden,
            "u_max_v": config.u_max_v}


def _versions() -> dict:
    from importlib.metadata import PackageNotFoundError, version

    from mjbench import __version__

    out = {"mjbench": __version__, "python": sys.version.split()[0]}
    for package in ("mujoco", "cma", "numpy"):
        try:
            out[package] = version(package)
        except PackageNotFoundError:
            out[package] = None
    return out


def command_line(setup, config: TrainConfig) -> str:
    suite = setup.suite_path.name if setup.suite_path else setup.suite_name
    text = (f"mjbench train {suite} --generations {config.generations} --population {config.population} "
            f"--seed {config.seed}")
    if config.hidden != DEFAULT_HIDDEN:
        text += f" --hidden {config.hidden}"
    if config.sigma0 != DEFAULT_SIGMA0:
        text += f" --sigma0 {config.sigma0:g}"
    if config.u_max_v != DEFAULT_U_MAX_V:
        text += f" --u-max {config.u_max_v:g}"
    if setup.split != "train":
        text += f" --split {setup.split}"
    return text


class Evaluator:
    """Scores parameter vectors on the split's runs with a persistent pool of ``jobs`` workers."""

    def __init__(self, setup, out: Path, config: TrainConfig, log: Callable[[str], None]):
        from mjbench.tune.pool import make_pool

        self.setup = setup
        self.out = out
        self.config = config
        self.log = log
        self.pool = make_pool("local", config.jobs)
        self.runs_done = 0
        self.simulated_s = 0.0

    def close(self, *, interrupted: bool = False) -> None:
        self.pool.close(interrupted=interrupted)

    def records(self, tasks: list[RunTask]) -> dict[str, dict]:
        """{run_id: outcome} of every task, at most ``jobs`` at once, whatever order they finish in."""
        pending = list(tasks)
        results: dict[str, dict] = {}
        state = np.random.get_state()  # a run in this process (jobs 1) must not move cma's generator
        try:
            while len(results) < len(tasks):
                while pending and self.pool.free > 0:
                    task = pending.pop(0)
                    self.pool.submit(task.run_id, task)
                for key, outcome in self.pool.wait(0.5):
                    if outcome.get("status") == "lost":  # a worker died: run it again (deterministic)
                        pending.append(next(t for t in tasks if t.run_id == key))
                        continue
                    results[key] = outcome
        finally:
            np.random.set_state(state)
        self.runs_done += len(tasks)
        self.simulated_s += sum(float(t.scenario.duration) for t in tasks)
        return results

    def baseline(self) -> dict:
        """{(scenario, seed): the baseline arm's outcome}."""
        arm = self.setup.baseline
        tasks = {(r.scenario_name, r.seed): RunTask(f"base__{r.scenario_name}__s{r.seed}", r.baseline_scenario)
                 for r in self.setup.runs}
        records = self.records(list(tasks.values()))
        out = {key: records[task.run_id] for key, task in tasks.items()}
        for key, record in out.items():
            if record.get("status") not in ("ok", "stopped", "diverged"):
                raise MjbenchInputError(f"the baseline {arm.label}'s run {key} did not finish ({record.get('error')})")
        return out

    def score_arms(self, arms: list[Arm], baselines: dict) -> list[tuple[float, list[float]]]:
        """(objective, per-run scores) of each arm, the runs in the split's order."""
        from mjbench.suite.leaderboard import run_summary

        tasks = []
        for k, arm in enumerate(arms):
            for r in self.setup.runs:
                tasks.append((k, r, RunTask(f"{arm.label}__{r.scenario_name}__s{r.seed}", arm_scenario(r.law_scenario, arm))))
        records = self.records([t for _, _, t in tasks])
        scores: list[list[float]] = [[] for _ in arms]
        for k, r, task in tasks:
            scores[k].append(run_score(run_summary(records[task.run_id], baselines[(r.scenario_name, r.seed)])))
        return [(sum(s) / len(s), s) for s in scores]

    def score_vectors(self, thetas, generation: int, baselines: dict) -> list[tuple[float, list[float]]]:
        """Write each candidate's weights to DIR/candidates/ and score it; the files are removed after."""
        folder = self.out / CANDIDATE_DIR
        folder.mkdir(parents=True, exist_ok=True)
        arms = []
        for k, theta in enumerate(thetas):
            path = save_weights(folder / f"g{generation:03d}_c{k:03d}.npz", networks_from_vector(theta, self.config.hidden),
                                self.config.u_max_v, {"generation": generation, "candidate": k})
            arms.append(Arm(f"g{generation:03d}_c{k:03d}", "learned", {"weights": str(path.resolve())}))
        try:
            return self.score_arms(arms, baselines)
        finally:
            shutil.rmtree(folder, ignore_errors=True)


def score_candidate(setup, theta, config: TrainConfig, baselines: dict, out: Path) -> tuple[float, list[float]]:
    """One parameter vector's objective, scored afresh (tests re-score a logged candidate with it)."""
    evaluator = Evaluator(setup, Path(out), config, lambda line: None)
    try:
        return evaluator.score_vectors([np.asarray(theta, dtype=float)], 0, baselines)[0]
    finally:
        evaluator.close()


def _bar(done: int, total: int, width: int = 20) -> str:
    filled = int(round(width * done / max(total, 1)))
    return "[" + "#" * filled + "." * (width - filled) + "]"


def train(setup, out: str | Path, config: TrainConfig, *, log: Callable[[str], None] | None = None) -> dict:
    """Run (or resume) the search to ``config.generations`` generations; returns train.yaml's object."""
    cma = require_cma()
    config.check()
    out = Path(out)
    log = log or (lambda line: print(line, flush=True))
    out.mkdir(parents=True, exist_ok=True)
    ident = identity(setup, config)
    dim = n_parameters(config.hidden)
    state = _read_state(out, ident)
    start = time.perf_counter()
    evaluator = Evaluator(setup, out, config, log)
    interrupted = False
    try:
        if state is None:
            log(f"train: the baseline {setup.baseline.label} and the consensus law (theta = 0) on the "
                f"{setup.split} split ({2 * len(setup.runs)} runs)")
            baselines = evaluator.baseline()
            consensus_score, consensus_runs = evaluator.score_arms([Arm("consensus", "consensus", {})], baselines)[0]
            np.random.seed(config.seed + 1)
            es = cma.CMAEvolutionStrategy(np.zeros(dim), config.sigma0,
                                          {"seed": config.seed + 1, "popsize": config.population, "verbose": -9})
            state = {"identity": ident, "es": es, "generation": 0, "rows": [], "thetas": [], "scores": [],
                     "baselines": baselines, "consensus": (consensus_score, consensus_runs),
                     "best": (consensus_score, np.zeros(dim), -1, -1), "wall_s": 0.0, "runs": evaluator.runs_done,
                     "simulated_s": evaluator.simulated_s, "rng": np.random.get_state()}
            _write_all(out, setup, config, state, finished=False)
            log(f"train: consensus (all residual weights 0) scores {consensus_score:.4f} "
                f"(runs {', '.join(f'{s:.3f}' for s in consensus_runs)})")
        else:
            log(f"train: resuming {out} after generation {state['generation']} of {config.generations}")
            np.random.set_state(state["rng"])
        es = state["es"]
        baselines = state["baselines"]
        evaluator.runs_done, evaluator.simulated_s = state["runs"], state["simulated_s"]
        consensus_score = state["consensus"][0]
        while state["generation"] < config.generations:
            g = state["generation"]
            tick = time.perf_counter()
            thetas = [np.asarray(x, dtype=float) for x in es.ask()]
            results = evaluator.score_vectors(thetas, g, baselines)
            scores = [s for s, _ in results]
            es.tell(thetas, scores)
            for k, (theta, (score, runs)) in enumerate(zip(thetas, results)):
                state["rows"].append({"generation": g, "candidate": k, "score": score,
                                      "run_scores": runs, "failed_runs": sum(s >= FAILURE_PENALTY for s in runs)})
                if score < state["best"][0]:
                    state["best"] = (score, theta.copy(), g, k)
            state["thetas"].append(np.array(thetas))
            state["scores"].append(np.array(scores))
            state["generation"] = g + 1
            state["wall_s"] += time.perf_counter() - tick
            state["runs"], state["simulated_s"] = evaluator.runs_done, evaluator.simulated_s
            state["rng"] = np.random.get_state()
            state["es"] = es
            _write_all(out, setup, config, state, finished=state["generation"] >= config.generations)
            best = state["best"][0]
            log(f"train {_bar(g + 1, config.generations)} generation {g + 1}/{config.generations}: best {min(scores):.4f} "
                f"mean {float(np.mean(scores)):.4f}, best so far {best:.4f} (consensus {consensus_score:.4f}); "
                f"sigma {es.sigma:.3f}; {time.perf_counter() - tick:.1f} s")
        _write_all(out, setup, config, state, finished=True)  # also when resumed with nothing left to run
    except KeyboardInterrupt:
        interrupted = True  # one line, printed by the command line (the pool's signal rule)
        raise KeyboardInterrupt(f"{state['generation'] if state else 0} generation(s) are finished and kept in {out}; "
                                "rerun the same command to go on") from None
    finally:
        evaluator.close(interrupted=interrupted)
        shutil.rmtree(out / CANDIDATE_DIR, ignore_errors=True)
    summary = _summary(setup, config, state, finished=True)
    log(f"train: best score {summary['score']:.4f} on the {setup.split} split (consensus {consensus_score:.4f}, "
        f"baseline 1) after {summary['budget']['candidates']} candidates, {summary['budget']['runs']} runs, "
        f"{time.perf_counter() - start:.1f} s")
    return summary


def _read_state(out: Path, ident: dict):
    path = out / STATE_FILE
    if not path.is_file():
        return None
    with path.open("rb") as stream:
        state = pickle.load(stream)
    stored = state.get("identity", {})
    if stored != ident:
        differs = sorted(k for k in ident if stored.get(k) != ident[k])
        raise MjbenchInputError(f"{path}: this folder holds a training made with other arguments ({', '.join(differs)} "
                                "differ); give another --out, or the same suite, split, seed, population, hidden, "
                                "sigma0 and u_max")
    return state


def _summary(setup, config: TrainConfig, state: dict, *, finished: bool) -> dict:
    best_score, _, best_g, best_k = state["best"]
    candidates = len(state["rows"])
    return {
        "command": command_line(setup, config),
        "suite": setup.suite_name, "split": setup.split,
        "runs": [f"{r.scenario_name}__s{r.seed}" for r in setup.runs],
        "baseline": setup.baseline.label,
        "objective": OBJECTIVE_TEXT,
        "policy": {"law": "learned", "hidden": config.hidden, "parameters": n_parameters(config.hidden),
                   "u_max_v": config.u_max_v, "start": "all residual weights 0 (the consensus law)"},
        "search": {"method": "CMA-ES (cma)", "seed": config.seed, "cma_seed": config.seed + 1,
                   "population": config.population, "sigma0": config.sigma0,
                   "generations": config.generations, "generations_done": state["generation"]},
        "score": float(best_score), "consensus_score": float(state["consensus"][0]),
        "consensus_run_scores": [float(s) for s in state["consensus"][1]],
        "best": {"generation": int(best_g), "candidate": int(best_k),
                 "note": "generation -1: no candidate beat the consensus law; policy.npz is all zeros"},
        "budget": {"candidates": candidates, "runs": int(state["runs"]),
                   "simulated_s": float(state["simulated_s"]), "wall_s": round(float(state["wall_s"]), 1),
                   "jobs": config.jobs},
        "finished": bool(finished),
        "versions": _versions(),
    }


def _write_all(out: Path, setup, config: TrainConfig, state: dict, *, finished: bool) -> None:
    """policy.npz, candidates.npz, train.csv, learning_curve.png, train.yaml, state.pkl: each atomically."""
    import yaml

    summary = _summary(setup, config, state, finished=finished)
    best_theta = state["best"][1]
    save_weights(out / POLICY_FILE, networks_from_vector(best_theta, config.hidden), config.u_max_v,
                 {k: summary[k] for k in ("command", "suite", "split", "score", "consensus_score", "search", "budget",
                                          "versions")})
    if state["thetas"]:
        tmp = out / ".candidates.tmp.npz"
        np.savez(tmp, theta=np.array(state["thetas"]), score=np.array(state["scores"]))
        tmp.replace(out / "candidates.npz")
    write_text_atomic(out / "train.csv", _csv(state["rows"], len(setup.runs)))
    if state["rows"]:
        plot_learning_curve(state, out / "learning_curve.png", f"mjbench train {setup.suite_name} ({setup.split} split)")
    write_text_atomic(out / "train.yaml", yaml.safe_dump(summary, sort_keys=False))
    tmp = out / f".{STATE_FILE}.tmp"
    with tmp.open("wb") as stream:
        pickle.dump(state, stream)
    tmp.replace(out / STATE_FILE)


def _csv(rows: list[dict], n_runs: int) -> str:
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["generation", "candidate", "score", "failed_runs"] + [f"run{k}" for k in range(n_runs)])
    for row in rows:
        writer.writerow([row["generation"], row["candidate"], repr(float(row["score"])), row["failed_runs"]]
                        + [repr(float(s)) for s in row["run_scores"]])
    return buffer.getvalue()


def plot_learning_curve(state: dict, path: Path, title: str) -> Path:
    """Best and mean objective per generation, the best so far, the consensus law's score, the baseline."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    scores = np.array(state["scores"])  # (G, P)
    gens = np.arange(1, scores.shape[0] + 1)
    fig, ax = plt.subplots(figsize=(7, 4))
    ax.plot(gens, scores.mean(axis=1), "o-", color="#c44e52", ms=4, lw=1, label="generation mean")
    ax.plot(gens, scores.min(axis=1), "s-", color="#4c72b0", ms=4, lw=1, label="generation best")
    ax.step(gens, np.minimum.accumulate(np.minimum(scores.min(axis=1), state["consensus"][0])), where="post",
            color="k", lw=1.2, label="best so far")
    ax.axhline(state["consensus"][0], color="#55a868", ls="--", lw=1,
               label=f"consensus, theta = 0 ({state['consensus'][0]:.3f})")
    ax.axhline(1.0, color="0.5", ls=":", lw=1, label="baseline adaptive_off (1)")
    from mjbench.tune.outputs import finish_score_figure

    return finish_score_figure(fig, ax, scores.reshape(-1).tolist(), xlabel="generation",
                               ylabel="objective (mean RMS ratio, failed run = 10)", title=title, path=path)


__all__ = ["TrainConfig", "prepare", "require_cma", "score_candidate", "train"]
