"""A law's tuned settings on disk: the ``tuned.yaml`` that ``mjbench tune`` writes and that a
suite's ``laws:`` entry ``NAME@PATH`` (or ``compare --arms NAME@PATH``) reads.

The file (docs/laws.md, "Tuning")::

    law: sigma_mod                # the registered law
    arm: sigma_mod                # the arm that was tuned (adaptive_on for the thesis law with adaptation on)
    settings: {sigma: 0.012, gamma_scale: 1.7, reference_time_scale: 1.1}
    score: 0.71                   # the objective on the train split (lower is better)
    default_score: 0.95           # the same objective at the law's defaults (trial 0)
    ...                           # trials, split, objective, seed, versions, command

Only ``law``, ``arm`` and ``settings`` are needed to run it; the rest is the record.
"""

from __future__ import annotations

from pathlib import Path

from mjbench.errors import MjbenchInputError

TUNED_FILE = "tuned.yaml"


def read_tuned(path: str | Path) -> dict:
    """The tuned.yaml at ``path`` (a file, or a folder holding one), checked: ``law`` and ``arm``
    strings, ``settings`` a mapping. MjbenchInputError naming the file otherwise."""
    import yaml

    path = Path(path)
    if path.is_dir():
        path = path / TUNED_FILE
    if not path.is_file():
        raise MjbenchInputError(f"{path}: no such tuned.yaml; give the file mjbench tune wrote (DIR/tuned.yaml)")
    try:
        document = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as error:
        raise MjbenchInputError(f"{path}: not valid YAML ({' '.join(str(error).split())})") from None
    if not isinstance(document, dict):
        raise MjbenchInputError(f"{path}: expected a mapping with law, arm and settings (a tuned.yaml of mjbench tune)")
    for key in ("law", "arm"):
        if not isinstance(document.get(key), str) or not document[key]:
            raise MjbenchInputError(f"{path}: {key}: missing or not a name (a tuned.yaml of mjbench tune has law, arm, settings)")
    if not isinstance(document.get("settings"), dict):
        raise MjbenchInputError(f"{path}: settings: missing or not a mapping of the law's settings")
    return {**document, "path": str(path)}


def tuned_for(name: str, path: str | Path) -> dict:
    """The tuned.yaml at ``path``, refused unless it was made for arm or law ``name``."""
    tuned = read_tuned(path)
    if name not in (tuned["arm"], tuned["law"]):
        raise MjbenchInputError(f"{name}@{path}: that tuned.yaml is for {tuned['arm']!r} (law {tuned['law']!r}), "
                                f"not {name!r}; give {tuned['arm']}@{path}, or the tuned.yaml of {name}")
    return tuned
