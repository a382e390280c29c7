"""The sweep document: a base scenario, fixed overrides and axes over any scenario key.

A sweep file is strict YAML like a scenario (unknown keys are errors, numbers are not read
from strings, nothing is ever evaluated)::

    name: friction
    base: ../paper.yaml              # relative to this file, inside the nearest ``scenarios`` folder
    overrides: ["analysis.window_start_s=10"]   # fixed --set strings, applied to every run
    duration: 150                    # optional; same as the override duration=150
    method: grid                     # grid | random | lhs
    axes:
      - name: friction               # several keys at once: zipped, all lists the same length
        keys:
          uncertainty.friction.coulomb_n: [0.5, 1.0, 1.5]
          uncertainty.friction.static_n: [0.7, 1.4, 2.1]
      - key: uncertainty.cable.stiffness_n_per_m
        values: [0.0, 0.5, 2.0]
    repetitions: 1                   # or seeds: [0, 7, 11]
    seed: 0                          # repetition r runs with scenario seed ``seed + r``
    arms: [adaptive_off, adaptive_on]   # or [as_is]

For ``method: random`` or ``lhs`` (Latin hypercube) give ``samples``; an axis is then either
``key`` + ``low`` + ``high`` (+ ``log: true``) or a values list drawn from uniformly.
"""

from __future__ import annotations

import math
from typing import Annotated, Literal

from pydantic import Field, JsonValue, model_validator

from mjbench.scenario.schema_base import FiniteFloat, Strict

MAX_RUNS = 20_000
MAX_AXES = 8
MAX_AXIS_VALUES = 10_000

KeyPath = Annotated[str, Field(pattern=r"^[A-Za-z0-9_]+(\.[A-Za-z0-9_]+)*$", max_length=200)]
Name = Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")]
ARM_NAMES = ("adaptive_off", "adaptive_on", "as_is")
RESERVED_KEYS = ("seed", "base", "name", "description")


def _finite(value) -> bool:
    """False for a non-finite float anywhere inside a value (JSON, and so the run record, has none)."""
    if isinstance(value, float):
        return math.isfinite(value)
    if isinstance(value, list):
        return all(_finite(v) for v in value)
    if isinstance(value, dict):
        return all(_finite(v) for v in value.values())
    return True


class Axis(Strict):
    """One axis of the sweep: a key and its values, several keys zipped, or a sampled range.

    Exactly one of: ``key`` + ``values``; ``keys`` (mapping key -> values, zipped: the n-th
    point sets every key to its n-th value); ``key`` + ``low`` + ``high`` (random / lhs only,
    ``log: true`` samples uniformly in log space).
    """

    name: Name | None = None
    key: KeyPath | None = None
    values: Annotated[list[JsonValue], Field(min_length=1, max_length=MAX_AXIS_VALUES)] | None = None
    keys: Annotated[dict[KeyPath, Annotated[list[JsonValue], Field(min_length=1, max_length=MAX_AXIS_VALUES)]],
                    Field(min_length=1, max_length=16)] | None = None
    low: FiniteFloat | None = None
    high: FiniteFloat | None = None
    log: bool = False

    @model_validator(mode="after")
    def _one_form(self) -> "Axis":
        has_range = self.low is not None or self.high is not None
        forms = [self.key is not None and self.values is not None, self.keys is not None,
                 self.key is not None and has_range]
        if sum(forms) != 1 or (self.keys is not None and self.key is not None) or (self.values is not None and has_range):
            raise ValueError(
                "an axis is key + values, keys: {KEY: [values], ...} (zipped), or key + low + high (random/lhs)"
            )
        for values in ([self.values] if self.values is not None else []) + list((self.keys or {}).values()):
            bad = next((v for v in values if not _finite(v)), None)
            if bad is not None:
                raise ValueError(f"values must be finite (no .inf or .nan), got {bad!r}")
        if self.keys is not None:
            lengths = {k: len(v) for k, v in self.keys.items()}
            if len(set(lengths.values())) != 1:
                raise ValueError(f"the lists under keys are zipped and must have the same length, got {lengths}")
        if has_range:
            if self.low is None or self.high is None:
                raise ValueError("a range axis needs both low and high")
            if not self.low < self.high:
                raise ValueError(f"low ({self.low}) must be below high ({self.high})")
            if self.log and self.low <= 0:
                raise ValueError(f"log: true needs low > 0, got {self.low}")
        elif self.log:
            raise ValueError("log: true applies to a low/high range axis only")
        return self

    @property
    def label(self) -> str:
        """The axis' name in tables and plots: ``name``, else its (first) key."""
        return self.name or self.key or next(iter(self.keys))

    @property
    def key_paths(self) -> tuple[str, ...]:
        return tuple(self.keys) if self.keys is not None else (self.key,)

    @property
    def size(self) -> int | None:
        """Number of grid values (None for a range axis)."""
        if self.keys is not None:
            return len(next(iter(self.keys.values())))
        return len(self.values) if self.values is not None else None


class Sweep(Strict):
    """A sweep over a base scenario (see the module docstring for an example)."""

    name: Name | None = None
    description: str = ""
    base: Annotated[str, Field(min_length=1, max_length=500)]
    overrides: Annotated[list[Annotated[str, Field(max_length=2000)]], Field(max_length=200)] = []
    duration: Annotated[float, Field(gt=0.0, le=1e6)] | None = None
    method: Literal["grid", "random", "lhs"] = "grid"
    samples: Annotated[int, Field(ge=1, le=MAX_RUNS)] | None = None
    axes: Annotated[list[Axis], Field(max_length=MAX_AXES)] = []
    repetitions: Annotated[int, Field(ge=1, le=1000)] = 1
    seed: Annotated[int, Field(ge=0, le=2**62)] = 0
    seeds: Annotated[list[Annotated[int, Field(ge=0, le=2**63 - 1)]], Field(min_length=1, max_length=1000)] | None = None
    arms: Annotated[list[Literal[ARM_NAMES]], Field(min_length=1, max_length=2)] = ["adaptive_off", "adaptive_on"]
    claims: Literal["thesis"] | None = None

    @model_validator(mode="after")
    def _consistent(self) -> "Sweep":
        if len(set(self.arms)) != len(self.arms):
            raise ValueError(f"arms: {self.arms} lists an arm twice")
        if "as_is" in self.arms and len(self.arms) > 1:
            raise ValueError("arms: as_is runs the scenario unchanged and cannot be combined with other arms")
        if self.seeds is not None:
            if len(set(self.seeds)) != len(self.seeds):
                raise ValueError(f"seeds: {self.seeds} repeats a seed; repetitions need different seeds")
            if "repetitions" in self.model_fields_set and self.repetitions != len(self.seeds):
                raise ValueError(f"repetitions ({self.repetitions}) must equal the number of seeds ({len(self.seeds)}), "
                                 "or leave repetitions out")
            if "seed" in self.model_fields_set:
                raise ValueError("give either seed (repetition r uses seed + r) or an explicit seeds list, not both")
        if self.method == "grid":
            if self.samples is not None:
                raise ValueError("samples applies to method random or lhs; a grid runs every combination of values")
            for index, axis in enumerate(self.axes):
                if axis.size is None:
                    raise ValueError(f"axes.{index} ({axis.label}): a grid axis needs values (low/high is for random or lhs)")
        elif self.samples is None:
            raise ValueError(f"method {self.method} needs samples: the number of points to draw")
        elif not self.axes:
            raise ValueError(f"method {self.method} needs at least one axis to sample")
        for override in self.overrides:
            if override.split("=", 1)[0].strip() in ("seed", "base"):
                raise ValueError(f"overrides: {override!r}: the seed is set by seed / seeds (repetition r uses seed + r)"
                                 if override.startswith("seed") else f"overrides: {override!r}: base is not a scenario key")
        labels = [axis.label for axis in self.axes]
        if len(set(labels)) != len(labels):
            raise ValueError(f"axes: names {labels} repeat; give each axis a distinct name")
        seen: set[str] = set()
        for axis in self.axes:
            for key in axis.key_paths:
                if key in seen:
                    raise ValueError(f"axes: key {key} is set by two axes")
                seen.add(key)
                if key.split(".")[0] in RESERVED_KEYS:
                    raise ValueError(f"axes: key {key} cannot be swept here (use seeds/repetitions for seeds)")
                if key == "duration" and self.duration is not None:
                    raise ValueError("duration is set both by the sweep's duration and by an axis; keep one")
                if key.startswith("adaptation.mode") and "as_is" not in self.arms:
                    raise ValueError("axes: adaptation.mode is set by the arms; use arms: [as_is] to sweep it yourself")
        n = self.run_count
        if n > MAX_RUNS:
            raise ValueError(f"the sweep has {n} runs, more than {MAX_RUNS}; use fewer values, samples or repetitions")
        return self

    @property
    def seed_list(self) -> list[int]:
        """The scenario seed of each repetition: ``seeds``, else ``seed + r``."""
        if self.seeds is not None:
            return list(self.seeds)
        return [self.seed + r for r in range(self.repetitions)]

    @property
    def point_count(self) -> int:
        if self.method != "grid":
            return int(self.samples)
        return math.prod(axis.size for axis in self.axes) if self.axes else 1

    @property
    def run_count(self) -> int:
        return self.point_count * len(self.seed_list) * len(self.arms)
