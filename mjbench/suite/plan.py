"""Expand a suite into runs: scenario x law (arm) x seed, each a scenario with a stable id."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pydantic

from mjbench.adverse.kinds import FAULT_KIND
from mjbench.errors import MjbenchInputError
from mjbench.laws.arms import Arm, arm_scenario, parse_arm
from mjbench.scenario.seeding import with_seed  # noqa: F401 (also imported from here)
from mjbench.suite.schema import Suite
from mjbench.sweep.plan import override_value  # the sweep's override text: JSON, parsed back exactly



@dataclass(frozen=True)
class SuiteRun:
    """One run of the suite."""

    run_id: str
    scenario_name: str
    arm: str
    law: str
    seed: int
    scenario: object

    def describe(self) -> dict:
        return {"scenario_name": self.scenario_name, "arm": self.arm, "law": self.law, "seed": self.seed}


@dataclass(frozen=True)
class SuitePlan:
    """The suite, its arms, and the runs of one split in order.

    ``scenario_names`` are the expanded scenarios of the split, in order (a ``variants`` entry
    gives ``NAME.v0``, ``NAME.v1``, ...); ``split`` is ``train``, ``test`` or ``all``."""

    suite: Suite
    path: Path
    arms: tuple[Arm, ...]
    runs: tuple[SuiteRun, ...]
    seeded: dict  # scenario name -> whether its seeds differ (False: one run stands for every seed)
    split: str = "all"
    scenario_names: tuple[str, ...] = ()

    @property
    def name(self) -> str:
        return self.suite.name

    @property
    def seeds(self) -> list[int]:
        """The seeds of the plan's split (both splits' for ``all``, train first)."""
        if self.split == "all":
            return list(dict.fromkeys(self.suite.split_seeds("train") + self.suite.split_seeds("test")))
        return self.suite.split_seeds(self.split)


def read_suite(path: str | Path) -> Suite:
    """The validated suite file (with its ``base:`` suite merged in); a clear MjbenchInputError otherwise."""
    from mjbench.resources import resolve_input_path
    from mjbench.scenario.problems import located, problem_message

    path = resolve_input_path(path, what="suite")
    document = _suite_document(path)
    try:
        return Suite.model_validate(document)
    except pydantic.ValidationError as error:
        allowed = lambda: sorted(Suite.model_fields)  # noqa: E731
        messages = list(dict.fromkeys(located(tuple(str(p) for p in item["loc"]), problem_message(item, allowed))
                                      for item in error.errors(include_url=False)))
        more = f" (and {len(messages) - 1} more problems)" if len(messages) > 1 else ""
        raise MjbenchInputError(f"{path}: {messages[0]}{more}".replace("\n", " ")) from None


def _suite_document(path: Path, chain: tuple[Path, ...] = ()) -> dict:
    """The suite file's mapping; with ``base: OTHER.yaml`` (a path relative to it or a built-in
    suite name) the other suite's keys first, each top-level key of this file replacing its
    (``scenarios`` and ``laws`` whole), the base's scenario paths kept relative to the base."""
    from mjbench.resources import resolve_input_path
    from mjbench.scenario.yaml_io import parse_yaml_mapping, read_yaml_file

    text = read_yaml_file(path, what="suite", where="scenarios/suites/")
    document = parse_yaml_mapping(text, source=str(path), what="suite", keys="name, scenarios, laws, seeds, ...")
    if "base" not in document:
        return document
    base = document.pop("base")
    if not isinstance(base, str) or not base:
        raise MjbenchInputError(f"{path}: base: give the path of another suite file (relative to this one) or a built-in suite name")
    relative = path.parent / base
    base_path = (relative if relative.is_file() else resolve_input_path(base, what="suite")).resolve()
    if base_path in chain or len(chain) > 8:
        raise MjbenchInputError(f"{path}: base: {base} leads back to itself; a suite's base chain must end")
    inherited = _suite_document(base_path, chain + (path.resolve(),))
    scenarios = inherited.get("scenarios")
    if isinstance(scenarios, list):
        for entry in scenarios:
            if isinstance(entry, dict) and isinstance(entry.get("scenario"), str):
                candidate = base_path.parent / entry["scenario"]
                if candidate.is_file():
                    entry["scenario"] = str(candidate.resolve())
    return {**inherited, **document}


SPLIT_CHOICES = ("train", "test", "all")


def load_suite_plan(path: str | Path, split: str = "test", arms: list[str] | None = None) -> SuitePlan:
    """Read the suite and expand the scenarios of ``split`` (``train``, ``test`` or ``all``):
    every scenario and law checked before anything runs.

    Args:
        arms: arm specs to run instead of the suite's ``laws`` (``mjbench tune`` runs one law and the baseline).
    """
    from mjbench.resources import resolve_input_path
    from mjbench.scenario import load_scenario

    if split not in SPLIT_CHOICES:
        raise MjbenchInputError(f"--split {split!r}: choose one of {', '.join(SPLIT_CHOICES)}")
    path = resolve_input_path(path, what="suite")
    suite = read_suite(path)
    if split != "all" and not suite.has_split(split):
        raise MjbenchInputError(f"{path}: has no {split} split (no scenario with split: {split}); "
                                f"give scenarios 'split: {split}' or choose --split "
                                f"{'test' if split == 'train' else 'train'}")
    arms = tuple(parse_arm(spec, base=path.parent) for spec in (suite.laws if arms is None else arms))
    labels = [a.label for a in arms]
    if len(set(labels)) != len(labels):
        raise MjbenchInputError(f"{path}: laws: an arm appears twice ({labels})")
    if suite.baseline not in labels:
        raise MjbenchInputError(f"{path}: baseline {suite.baseline!r} is not one of the laws ({', '.join(labels)})")
    runs, seeded, names = [], {}, []
    for entry in suite.scenarios:
        if split != "all" and entry.split != split:
            continue
        for name, values in expand_variants(entry):
            overrides = [f"{key}={override_value(value)}" for key, value in {**entry.set, **values}.items()]
            duration = suite.split_duration(entry.split)
            if duration is not None:
                overrides.append(f"duration={override_value(duration)}")
            try:
                base = load_scenario(_scenario_path(path, entry.scenario), overrides)
            except MjbenchInputError as error:
                raise MjbenchInputError(f"{path}: scenario {name!r}: {error}") from None
            random_faults = any(FAULT_KIND[f.kind].draws is not None for f in base.faults)  # the table's rule
            jitter = suite.initial_angle_jitter_rad
            seeded[name] = bool(random_faults or jitter > 0.0)
            names.append(name)
            all_seeds = suite.split_seeds(entry.split)
            for seed in (all_seeds if seeded[name] else all_seeds[:1]):
                seeded_scenario = with_seed(base, seed, jitter)
                for arm in arms:
                    try:
                        scenario = arm_scenario(seeded_scenario, arm)
                    except MjbenchInputError as error:
                        raise MjbenchInputError(f"{path}: laws: {error}") from None
                    scenario = scenario.model_copy(update={"name": _name(name, arm.label)})
                    runs.append(SuiteRun(f"{name}__{arm.label}__s{seed}", name, arm.label, arm.law, seed, scenario))
    return SuitePlan(suite, path, arms, tuple(runs), seeded, split, tuple(names))


def expand_variants(entry) -> list[tuple[str, dict]]:
    """``[(name, {key: value})]``: the entry itself with no extra keys, or its ``variants``
    (module docstring of :mod:`mjbench.suite.schema`): ``count`` rows of uniform draws in the
    ranges, keys in the order given, from ``numpy.random.default_rng(seed)``."""
    if entry.variants is None:
        return [(entry.name, {})]
    import numpy as np

    rng = np.random.default_rng(entry.variants.seed)
    out = []
    for k in range(entry.variants.count):
        values = {key: float(rng.uniform(low, high)) for key, (low, high) in entry.variants.ranges.items()}
        out.append((f"{entry.name}.v{k}"[:64], values))
    return out


def _scenario_path(suite_path: Path, scenario: str) -> Path:
    """A scenario entry: a file relative to the suite file, else a built-in name (``paper``)."""
    from mjbench.resources import resolve_input_path

    relative = (suite_path.parent / scenario)
    if relative.is_file():
        return relative.resolve()
    return resolve_input_path(scenario, what="scenario")


def _name(scenario_name: str, label: str) -> str:
    return f"{scenario_name}-{label}".replace("@", "-")[:64]
