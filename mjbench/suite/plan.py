"""Expand a suite into runs: scenario x law (arm) x seed, each a scenario with a stable id."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import pydantic

from mjbench.errors import MjbenchInputError
from mjbench.laws.arms import Arm, arm_scenario, parse_arm
from mjbench.scenario.seeding import with_seed  # noqa: F401 (also imported from here)
from mjbench.suite.schema import Suite
from mjbench.sweep.plan import override_value  # the sweep's override text: JSON, parsed back exactly

RANDOM_FAULTS = ("sensor_noise", "sensor_dropout", "link_loss")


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
    """The suite, its arms, and its runs in order."""

    suite: Suite
    path: Path
    arms: tuple[Arm, ...]
    runs: tuple[SuiteRun, ...]
    seeded: dict  # scenario name -> whether its seeds differ (False: one run stands for every seed)

    @property
    def name(self) -> str:
        return self.suite.name


def read_suite(path: str | Path) -> Suite:
    """The validated suite file; a clear MjbenchInputError otherwise."""
    from mjbench.scenario.problems import located, problem_message
    from mjbench.scenario.yaml_io import parse_yaml_mapping, read_yaml_file

    from mjbench.resources import resolve_input_path

    path = resolve_input_path(path, what="suite")
    text = read_yaml_file(path, what="suite", where="scenarios/suites/")
    document = parse_yaml_mapping(text, source=str(path), what="suite", keys="name, scenarios, laws, seeds, ...")
    try:
        return Suite.model_validate(document)
    except pydantic.ValidationError as error:
        allowed = lambda: sorted(Suite.model_fields)  # noqa: E731
        messages = list(dict.fromkeys(located(tuple(str(p) for p in item["loc"]), problem_message(item, allowed))
                                      for item in error.errors(include_url=False)))
        more = f" (and {len(messages) - 1} more problems)" if len(messages) > 1 else ""
        raise MjbenchInputError(f"{path}: {messages[0]}{more}".replace("\n", " ")) from None


def load_suite_plan(path: str | Path) -> SuitePlan:
    """Read the suite and expand it (every scenario and law checked before anything runs)."""
    from mjbench.resources import resolve_input_path
    from mjbench.scenario import load_scenario

    path = resolve_input_path(path, what="suite")
    suite = read_suite(path)
    arms = tuple(parse_arm(spec) for spec in suite.laws)
    labels = [a.label for a in arms]
    if len(set(labels)) != len(labels):
        raise MjbenchInputError(f"{path}: laws: an arm appears twice ({labels})")
    if suite.baseline not in labels:
        raise MjbenchInputError(f"{path}: baseline {suite.baseline!r} is not one of the laws ({', '.join(labels)})")
    runs, seeded = [], {}
    for entry in suite.scenarios:
        scenario_path = (path.parent / entry.scenario).resolve()
        overrides = [f"{key}={override_value(value)}" for key, value in entry.set.items()]
        if suite.duration is not None:
            overrides.append(f"duration={override_value(suite.duration)}")
        try:
            base = load_scenario(scenario_path, overrides)
        except MjbenchInputError as error:
            raise MjbenchInputError(f"{path}: scenario {entry.name!r}: {error}") from None
        random_faults = any(f.kind in RANDOM_FAULTS for f in base.faults)
        jitter = suite.initial_angle_jitter_rad
        seeded[entry.name] = bool(random_faults or jitter > 0.0)
        seeds = suite.seeds if seeded[entry.name] else suite.seeds[:1]
        for seed in seeds:
            seeded_scenario = with_seed(base, seed, jitter)
            for arm in arms:
                scenario = arm_scenario(seeded_scenario, arm)
                scenario = scenario.model_copy(update={"name": _name(entry.name, arm.label)})
                runs.append(SuiteRun(f"{entry.name}__{arm.label}__s{seed}", entry.name, arm.label, arm.law, seed, scenario))
    return SuitePlan(suite, path, arms, tuple(runs), seeded)


def _name(scenario_name: str, label: str) -> str:
    return f"{scenario_name}-{label}"[:64]
