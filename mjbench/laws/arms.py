"""Comparison arms: a law with its settings (and, for the thesis law, its adaptation), by label.

An arm spec is ``NAME`` or ``NAME:key=value[:key=value...]``, values parsed as YAML (never
evaluated), for example ``sigma_mod:sigma=0.1`` or ``friction_comp:coulomb_guess_n=0.5``, or
``NAME@PATH``: NAME with the settings of the ``tuned.yaml`` at PATH (:mod:`mjbench.laws.tuned`;
relative to ``base``, the suite file's folder in a suite), labelled ``NAME@tuned`` (or
``NAME@STEM`` for a file named otherwise than ``NAME.yaml`` or ``tuned.yaml``).
Two names are arms of the thesis law rather than laws: ``adaptive_off`` (Table 2.1 with the
adaptive part off) and ``adaptive_on`` (on, as the scenario's ``adaptation`` says, or from
t = 0 if it says off). Every other arm keeps the scenario's ``adaptation`` section.

An arm becomes a scenario (``controller.law``, ``controller.law_settings`` and possibly
``adaptation.mode`` replaced), so a worker process or a Ray node gets only a scenario.
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import yaml

from mjbench.errors import MjbenchInputError

BUILTIN_ARMS = ("adaptive_off", "adaptive_on")
DEFAULT_ARMS = BUILTIN_ARMS


@dataclass(frozen=True)
class Arm:
    """One arm: ``label`` (its folder and key in comparison.json), the law and its settings."""

    label: str
    law: str
    settings: dict = field(default_factory=dict)
    adaptation: str | None = None  # "off" / "on" for the built-in arms, None: as the scenario says


def parse_arm(spec: str, base: str | Path | None = None) -> Arm:
    """An Arm from ``NAME[:key=value...]`` or ``NAME@PATH`` (module docstring)."""
    text = spec.strip()
    if not text:
        raise MjbenchInputError("--arms: an empty arm; give law names separated by commas, e.g. adaptive_off,sigma_mod")
    if "@" in text:
        return _tuned_arm(text, Path(base) if base is not None else Path.cwd())
    name, *pairs = text.split(":")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name):
        raise MjbenchInputError(f"--arms: {name!r} is not a law name (letters, digits and _)")
    settings = {}
    for pair in pairs:
        key, sep, value = pair.partition("=")
        if not sep or not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]*", key):
            raise MjbenchInputError(f"--arms {spec}: {pair!r} is not key=value")
        if key in settings:
            raise MjbenchInputError(f"--arms {spec}: the setting {key} is given twice; give it once")
        try:
            settings[key] = yaml.safe_load(value) if value else None
        except yaml.YAMLError as error:
            raise MjbenchInputError(f"--arms {spec}: the value of {key} is not valid YAML ({error})") from None
    if name in BUILTIN_ARMS:
        return Arm(text if not settings else _label(name, settings), "thesis", settings, "off" if name == "adaptive_off" else "on")
    return Arm(_label(name, settings), name, settings)


def _tuned_arm(text: str, base: Path) -> Arm:
    from mjbench.laws.tuned import tuned_for

    name, _, where = text.partition("@")
    if not re.fullmatch(r"[A-Za-z_][A-Za-z0-9_]{0,63}", name) or not where:
        raise MjbenchInputError(f"{text!r}: NAME@PATH needs a law name and the path of a tuned.yaml, e.g. sigma_mod@tuned/sigma_mod.yaml")
    path = Path(where).expanduser()
    path = path if path.is_absolute() else base / path
    tuned = tuned_for(name, path)
    stem = Path(tuned["path"]).stem
    suffix = "tuned" if stem in (name, "tuned") else re.sub(r"[^A-Za-z0-9_.-]", "", stem)[:40]
    label = f"{name}@{suffix}"
    if name in BUILTIN_ARMS:
        return Arm(label, "thesis", dict(tuned["settings"]), "off" if name == "adaptive_off" else "on")
    if tuned["law"] != name:
        raise MjbenchInputError(f"{text}: that tuned.yaml is for law {tuned['law']!r}, not {name!r}")
    return Arm(label, name, dict(tuned["settings"]))


def parse_arms(text: str | None) -> list[Arm]:
    """The arms of ``--arms A,B,...`` (default: adaptive_off, adaptive_on); labels must differ."""
    if text is not None and not text.strip():
        raise MjbenchInputError("--arms: empty; give law names separated by commas, e.g. adaptive_off,sigma_mod "
                                "(or leave --arms out for adaptive_off,adaptive_on)")
    specs = [s for s in (text.split(",") if text is not None else DEFAULT_ARMS)]
    arms = [parse_arm(s) for s in specs]
    labels = [a.label for a in arms]
    duplicated = sorted({x for x in labels if labels.count(x) > 1})
    if duplicated:
        raise MjbenchInputError(f"--arms: {', '.join(duplicated)} given twice")
    return arms


def _label(name: str, settings: dict) -> str:
    if not settings:
        return name
    parts = [name] + [f"{k}{v}" for k, v in settings.items()]
    return re.sub(r"[^A-Za-z0-9_.-]", "", "_".join(parts))[:100]


def arm_scenario(scenario, arm: Arm):
    """The scenario of one arm (the law, its settings, and the built-in arms' adaptation)."""
    from mjbench.laws.api import LawError
    from mjbench.laws.registry import get_law, instantiate

    try:
        law_class = get_law(arm.law)
    except LawError as error:  # name the arm, not the scenario key the arm sets
        raise LawError(f"arm {arm.label}: {str(error).removeprefix('controller.law: ')}") from None
    instantiate(law_class, arm.settings, where=f"arm {arm.label}")  # refuse bad settings before any run
    settings = arm.settings
    if arm.law == scenario.controller.law and not arm.settings:
        settings = dict(scenario.controller.law_settings)
    controller = scenario.controller.model_copy(update={"law": arm.law, "law_settings": settings})
    update = {"controller": controller}
    if arm.adaptation is not None:
        mode = scenario.adaptation.mode
        if arm.adaptation == "off":
            mode = "off"
        elif mode not in ("on", "switch"):
            mode = "on"
        update["adaptation"] = scenario.adaptation.model_copy(update={"mode": mode})
    return scenario.model_copy(update=update)


def arm_scenarios(scenario, arms: list[Arm]) -> dict:
    """{label: scenario} for every arm, in order."""
    return {arm.label: arm_scenario(scenario, arm) for arm in arms}
