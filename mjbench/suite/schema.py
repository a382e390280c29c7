"""The suite file (strict YAML)::

    name: thesis
    description: every baseline law on the paper experiment, friction levels and faults
    duration: 150.0                  # replaces each scenario's duration (optional; or per split:
                                     # {train: 80.0, test: 150.0})
    seeds: [0, 1, 2]                 # scenario seed; with initial_angle_jitter_rad also the start
                                     # (or per split: {train: [0, 1], test: [10, 11, 12, 13, 14]})
    initial_angle_jitter_rad: 0.002  # each pendulum starts at a seeded uniform +/- this angle
    baseline: adaptive_off           # the arm every ratio is taken against
    scenarios:
      - {name: paper, scenario: ../paper.yaml}
      - {name: friction_low, scenario: paper, set: {uncertainty.friction.coulomb_n: 0.5}}
      - name: tr_paper                 # tuning sees only the train split (mjbench tune)
        scenario: paper
        split: train
      - name: plants                   # 4 plants drawn near the paper's (uniform, seeded)
        scenario: paper
        variants: {count: 4, seed: 7, ranges: {uncertainty.friction.coulomb_n: [0.6, 1.6]}}
    laws:                            # arms: NAME[:key=value...] as for compare --arms,
      - adaptive_off                 # or NAME@PATH: NAME with a tuned.yaml's settings
      - adaptive_on
      - sigma_mod:sigma=0.05
      - sigma_mod@tuned/sigma_mod.yaml

A suite may start from another: ``base: thesis.yaml`` takes that suite's keys, and each
top-level key given here replaces the base's (``laws:`` alone, say, for the same scenarios).
``scenario`` is a path relative to the suite file or a built-in name (``paper``,
``adverse/link_cut``); ``set`` holds ``--set`` style overrides. ``split`` is ``train`` or
``test`` (the default): ``mjbench tune`` tunes on the train split only, ``mjbench suite``
reports the test split unless told otherwise (``--split``). With ``seeds`` per split the two
must share no seed. ``variants`` expands one entry into ``count`` scenarios named
``NAME.v0``, ``NAME.v1``, ..., each key of ``ranges`` drawn uniformly in [low, high] with
``numpy.random.default_rng(seed)`` (one row of draws per variant, keys in the order given),
on top of ``set``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, model_validator

from mjbench.scenario.schema_base import Strict

Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]


SPLITS = ("train", "test")


class Variants(Strict):
    """``count`` plants drawn near one scenario (module docstring)."""

    count: Annotated[int, Field(ge=1, le=100)]
    seed: Annotated[int, Field(ge=0, le=2**62)] = 0
    ranges: Annotated[dict[str, Annotated[list[float], Field(min_length=2, max_length=2)]], Field(min_length=1)]

    @model_validator(mode="after")
    def _ordered(self) -> "Variants":
        for key, (low, high) in self.ranges.items():
            if not low <= high:
                raise ValueError(f"ranges.{key}: [{low}, {high}] needs low <= high")
        return self


class SuiteScenario(Strict):
    """One scenario of the suite."""

    name: Name
    scenario: str
    set: dict[str, Any] = Field(default={}, strict=False)
    description: str = ""
    split: Literal["train", "test"] = "test"
    variants: Variants | None = None


Seeds = Annotated[list[Annotated[int, Field(ge=0, le=2**62)]], Field(min_length=1, max_length=100)]


Duration = Annotated[float, Field(gt=0.0, le=1e5)]


class SplitDurations(Strict):
    """A duration per split (s): tuning may use shorter runs than the held-out report."""

    train: Duration
    test: Duration


class SplitSeeds(Strict):
    """Seeds per split: the test split's must be other seeds than the train split's."""

    train: Seeds
    test: Seeds


class Suite(Strict):
    """A benchmark suite (module docstring)."""

    name: Name
    description: str = ""
    duration: Duration | SplitDurations | None = None
    seeds: Seeds | SplitSeeds = [0]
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
        for split in SPLITS:
            seeds = self.split_seeds(split)
            if len(set(seeds)) != len(seeds):
                raise ValueError(f"seeds must differ ({split} split: {seeds})")
        if isinstance(self.seeds, SplitSeeds):
            shared = sorted(set(self.seeds.train) & set(self.seeds.test))
            if shared:
                raise ValueError(f"seeds: the test split must not reuse the train split's seeds ({shared} in both); "
                                 "give the test split other seeds")
        return self

    def split_seeds(self, split: str) -> list[int]:
        """The seeds of the ``train`` or ``test`` split."""
        return list(getattr(self.seeds, split)) if isinstance(self.seeds, SplitSeeds) else list(self.seeds)

    def split_duration(self, split: str) -> float | None:
        """The duration (s) that replaces the scenarios' own in ``split``; None: their own."""
        if isinstance(self.duration, SplitDurations):
            return float(getattr(self.duration, split))
        return self.duration

    def has_split(self, split: str) -> bool:
        return any(entry.split == split for entry in self.scenarios)
