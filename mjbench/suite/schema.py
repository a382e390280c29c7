"""The suite file (strict YAML)::

    name: thesis
    description: every baseline law on the paper experiment, friction levels and faults
    duration: 150.0                  # replaces each scenario's duration (optional)
    seeds: [0, 1, 2]                 # scenario seed; with initial_angle_jitter_rad also the start
    initial_angle_jitter_rad: 0.002  # each pendulum starts at a seeded uniform +/- this angle
    baseline: adaptive_off           # the arm every ratio is taken against
    scenarios:
      - {name: paper, scenario: ../paper.yaml}
      - {name: friction_low, scenario: ../paper.yaml, set: {uncertainty.friction.coulomb_n: 0.5}}
    laws:                            # arms: NAME[:key=value...] as for compare --arms
      - adaptive_off
      - adaptive_on
      - sigma_mod:sigma=0.05

``scenario`` paths are relative to the suite file; ``set`` holds ``--set`` style overrides.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, model_validator

from mjbench.scenario.schema_base import Strict

Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]


class SuiteScenario(Strict):
    """One scenario of the suite."""

    name: Name
    scenario: str
    set: dict[str, Any] = Field(default={}, strict=False)
    description: str = ""


class Suite(Strict):
    """A benchmark suite (module docstring)."""

    name: Name
    description: str = ""
    duration: Annotated[float, Field(gt=0.0, le=1e5)] | None = None
    seeds: Annotated[list[Annotated[int, Field(ge=0, le=2**62)]], Field(min_length=1, max_length=100)] = [0]
    initial_angle_jitter_rad: Annotated[float, Field(ge=0.0, le=0.2)] = 0.0
    baseline: str = "adaptive_off"
    scenarios: Annotated[list[SuiteScenario], Field(min_length=1, max_length=200)]
    laws: Annotated[list[str], Field(min_length=1, max_length=100)]

    @model_validator(mode="after")
    def _consistent(self) -> "Suite":
        names = [s.name for s in self.scenarios]
        duplicated = sorted({n for n in names if names.count(n) > 1})
        if duplicated:
            raise ValueError(f"scenario names must differ; {', '.join(duplicated)} appear twice")
        if len(set(self.seeds)) != len(self.seeds):
            raise ValueError("seeds must differ")
        return self
