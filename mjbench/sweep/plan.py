"""Expand a sweep file into a deterministic list of runs, each with a stable id.

The plan is a pure function of the sweep file and the base scenario it names: the points
(grid product in axis order, first axis outermost; or ``samples`` random / Latin-hypercube
draws from ``numpy.random.default_rng(seed)``), times the repetitions (scenario seed
``seed + r`` or the explicit ``seeds``), times the arms. Every run's scenario is validated
here, so a sweep with one bad point is refused before anything runs or is written.

A run id is the first 16 hex digits of the SHA-256 of the run's complete scenario (as
validated, without ``name`` and ``description``) and its arm: the same sweep file gives the
same ids on any machine and executor, and a resumed sweep matches finished runs exactly.
Change anything that reaches the scenario (the base file, an override, a value) and the run
is a new run.
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pydantic

from mjbench.errors import MjbenchInputError
from mjbench.resources import resolve_input_path
from mjbench.scenario.loader import (
    apply_overrides,
    override_text,
    read_document,
    resolve_base,
    scenario_root,
    validate_document,
)
from mjbench.scenario.problems import located, problem_message, strip_union_tags
from mjbench.scenario.schema import Scenario
from mjbench.scenario.yaml_io import parse_yaml_mapping, read_yaml_file
from mjbench.runner import with_adaptation
from mjbench.sweep.schema import Axis, Sweep



@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep.

    Attributes:
        run_id: stable id (hash of the scenario as run and the arm).
        index: position in the plan (0-based).
        point: index of the sweep point (one combination of axis values).
        repetition: repetition index r.
        seed: the scenario seed of this run.
        arm: ``adaptive_off``, ``adaptive_on`` or ``as_is``.
        axes: axis label -> value at this point (for a zipped axis, its first key's value).
        params: scenario key path -> value set by the axes at this point.
        scenario: the validated scenario to run.
    """

    run_id: str
    index: int
    point: int
    repetition: int
    seed: int
    arm: str
    axes: dict
    params: dict
    scenario: Scenario = field(repr=False)

    def describe(self) -> dict:
        """The run without its scenario (what a record and ``plan.json`` carry)."""
        return {"run_id": self.run_id, "index": self.index, "point": self.point, "repetition": self.repetition,
                "seed": self.seed, "arm": self.arm, "axes": self.axes, "params": self.params}


@dataclass(frozen=True)
class SweepPlan:
    """A sweep file expanded into its runs."""

    path: Path
    sweep: Sweep
    name: str
    axis_labels: tuple[str, ...]
    runs: tuple[RunSpec, ...]

    @property
    def points(self) -> int:
        return self.sweep.point_count

    def to_dict(self) -> dict:
        return {
            "sweep": str(self.path), "name": self.name, "method": self.sweep.method,
            "axes": list(self.axis_labels), "arms": list(self.sweep.arms), "seeds": self.sweep.seed_list,
            "points": self.points, "runs": [r.describe() for r in self.runs],
        }


def load_plan(path: str | Path) -> SweepPlan:
    """Read, validate and expand a sweep file. Bad input raises :class:`MjbenchInputError` (one line)."""
    path = resolve_input_path(path, what="sweep")
    sweep = read_sweep(path)
    base_document = read_base(sweep, path)
    return expand(sweep, base_document, path)


def read_sweep(path: Path) -> Sweep:
    """Read and validate the sweep document."""
    text = read_yaml_file(path, what="sweep", where="scenarios/sweeps/")
    document = parse_yaml_mapping(text, source=str(path), what="sweep", keys="base, axes, method, ...")
    try:
        return Sweep.model_validate(document)
    except pydantic.ValidationError as error:
        raise MjbenchInputError(format_sweep_error(error, path)) from None


def format_sweep_error(error: pydantic.ValidationError, path: Path) -> str:
    """The first problem as one line ``path: key.path: message``, with a count of the others."""
    messages = []
    for item in error.errors(include_url=False):
        loc = [str(p) for p in strip_union_tags(tuple(item["loc"]), _is_union_tag)]
        messages.append(located(tuple(loc), problem_message(item, lambda: _allowed_sweep_keys(loc[:-1]))))
    messages = list(dict.fromkeys(messages))
    more = f" (and {len(messages) - 1} more problems)" if len(messages) > 1 else ""
    return f"{path}: {messages[0]}{more}".replace("\n", " ")


def _is_union_tag(part) -> bool:
    return isinstance(part, str) and (part.startswith(("literal[", "function-", "list[", "dict[")) or part[:1].isupper()
                                      or part in ("str", "int", "float", "bool", "none"))


def _allowed_sweep_keys(loc: list[str]) -> list[str]:
    if loc and loc[0] == "axes":
        return list(Axis.model_fields)
    return list(Sweep.model_fields)


def read_base(sweep: Sweep, path: Path) -> dict:
    """The base scenario document (its own ``base:`` chain resolved), not yet validated."""
    base = sweep.base
    if Path(base).is_absolute():
        raise MjbenchInputError(f"{path}: base: {base!r} is absolute; give a path relative to {path.parent}")
    target = (path.parent / base).resolve()
    root = scenario_root(path)
    if root not in target.parents:
        raise MjbenchInputError(f"{path}: base: {base!r} points outside {root}; the base scenario must live under it")
    if not target.is_file():
        raise MjbenchInputError(f"{path}: base: {base!r}: scenario file not found (looked for {target})")
    try:
        document = read_document(target)
        return resolve_base(document, target, chain=(target,))
    except MjbenchInputError as error:
        raise MjbenchInputError(f"{path}: base scenario: {_one_line(str(error))}") from None


def expand(sweep: Sweep, base_document: dict, path: Path) -> SweepPlan:
    """The deterministic list of runs (see the module docstring)."""
    common = list(sweep.overrides)
    if sweep.duration is not None:
        common.append(f"duration={override_value(sweep.duration)}")
    try:
        document = apply_overrides(base_document, common, source=str(path))
    except MjbenchInputError as error:
        raise MjbenchInputError(f"{path}: overrides: {_one_line(str(error))}") from None
    points = _points(sweep)
    seeds = sweep.seed_list
    runs: list[RunSpec] = []
    seen: dict[str, int] = {}
    for point_index, (axes_values, params) in enumerate(points):
        settings = [f"{key}={override_value(value)}" for key, value in params.items()]
        where = f"{path}: point {point_index} ({_describe(axes_values)})"
        try:
            point_document = apply_overrides(document, settings, source=where)
        except MjbenchInputError as error:
            raise MjbenchInputError(f"{where}: {_one_line(str(error))}") from None
        scenario = _validate(point_document, where)
        for repetition, seed in enumerate(seeds):
            seeded = scenario.model_copy(update={"seed": seed})
            arms = {"as_is": seeded} if sweep.arms == ["as_is"] else adaptation_arms(seeded)
            for arm in sweep.arms:
                arm_scenario = arms[arm]
                run_id = run_id_of(arm_scenario, arm)
                if run_id in seen:
                    raise MjbenchInputError(
                        f"{path}: point {point_index} ({_describe(axes_values)}) gives the same run as point "
                        f"{seen[run_id]}; remove the duplicate axis values"
                    )
                seen[run_id] = point_index
                runs.append(RunSpec(run_id, len(runs), point_index, repetition, seed, arm, dict(axes_values),
                                    dict(params), arm_scenario))
    name = sweep.name or _safe_name(path.stem)
    return SweepPlan(path, sweep, name, tuple(a.label for a in sweep.axes), tuple(runs))


def adaptation_arms(scenario: Scenario) -> dict[str, Scenario]:
    """A sweep's arms: the scenario's own law (``controller.law``, which may be an axis) with
    its adaptation off, and on as the scenario says (or from t = 0)."""
    on_mode = scenario.adaptation.mode if scenario.adaptation.mode in ("on", "switch") else "on"
    return {"adaptive_off": with_adaptation(scenario, "off"), "adaptive_on": with_adaptation(scenario, on_mode)}


def run_id_of(scenario: Scenario, arm: str) -> str:
    """16 hex digits of SHA-256 over the scenario as run (less name, description) and the arm."""
    content = scenario.model_dump(mode="json", exclude={"name", "description"})
    canonical = json.dumps({"scenario": content, "arm": arm}, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(canonical.encode("utf-8")).hexdigest()[:16]


def _validate(document: dict, where: str) -> Scenario:
    try:
        return validate_document(document, source=where)
    except MjbenchInputError as error:
        raise MjbenchInputError(_one_line(str(error))) from None


def _points(sweep: Sweep) -> list[tuple[dict, dict]]:
    """(axis label -> value, key path -> value) for every point, in plan order."""
    if not sweep.axes:
        return [({}, {})]
    if sweep.method == "grid":
        choices = [range(axis.size) for axis in sweep.axes]
        combos = [[(axis, _value_at(axis, i)) for axis, i in zip(sweep.axes, combo)]
                  for combo in itertools.product(*choices)]
    else:
        unit = _unit_samples(sweep.method, int(sweep.samples), len(sweep.axes), sweep.seed)
        combos = [[(axis, _sample(axis, u)) for axis, u in zip(sweep.axes, row)] for row in unit]
    points = []
    for combo in combos:
        labels, params = {}, {}
        for axis, (label_value, settings) in combo:
            labels[axis.label] = label_value
            params.update(settings)
        points.append((labels, params))
    return points


def _value_at(axis: Axis, i: int) -> tuple:
    if axis.keys is not None:
        settings = {key: values[i] for key, values in axis.keys.items()}
        return next(iter(settings.values())), settings
    return axis.values[i], {axis.key: axis.values[i]}


def _sample(axis: Axis, u: float) -> tuple:
    if axis.size is not None:
        return _value_at(axis, min(int(u * axis.size), axis.size - 1))
    if axis.log:
        value = math.exp(math.log(axis.low) + u * (math.log(axis.high) - math.log(axis.low)))
    else:
        value = axis.low + u * (axis.high - axis.low)
    value = float(f"{value:.12g}")
    return value, {axis.key: value}


def _unit_samples(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """(n, d) points in [0, 1): independent uniform (random) or one per stratum per axis (lhs)."""
    rng = np.random.default_rng(seed)
    if method == "random":
        return rng.random((n, d))
    strata = np.stack([rng.permutation(n) for _ in range(d)], axis=1)
    return (strata + rng.random((n, d))) / n


def override_value(value) -> str:
    """A value as override text (:func:`mjbench.scenario.loader.override_text`)."""
    return override_text(value)


def _describe(axes_values: dict) -> str:
    return ", ".join(f"{k}={v}" for k, v in axes_values.items()) or "no axes"


def _one_line(message: str) -> str:
    lines = [line for line in message.splitlines() if line.strip()]
    if len(lines) <= 1:
        return message.strip()
    return f"{lines[0]} (and {len(lines) - 1} more problems)"


def _safe_name(stem: str) -> str:
    import re

    cleaned = re.sub(r"[^A-Za-z0-9_.-]", "_", stem).lstrip("_.-") or "sweep"
    return cleaned[:64]
