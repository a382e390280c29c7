"""Where mjbench's own data lives: the part MJCF files and the built-in scenarios.

The repository keeps them at its top (``models/`` and ``scenarios/``); a wheel ships copies
inside the package (``mjbench/_data/models`` and ``mjbench/_data/scenarios``, copied there by
``setup.py`` at build time). The same lookup serves both: the packaged copy when it exists
(an installed wheel), else the repository's folders (a source checkout or an editable
install).

A scenario, network scenario, sweep or suite argument is a file path or the name of a
built-in one: ``paper``, ``adverse/link_cut``, ``sweeps/friction``, with or without
``.yaml`` and with or without a leading ``scenarios/``; a file that exists always wins.
``mjbench scenarios`` lists the built-ins with their descriptions.

This module imports nothing from mjbench but :mod:`mjbench.errors` (it sits below every other layer).
"""

from __future__ import annotations

import difflib
import os
from dataclasses import dataclass
from pathlib import Path

from mjbench.errors import MjbenchInputError

PACKAGE_DIR = Path(__file__).resolve().parent
PACKAGED_DATA = PACKAGE_DIR / "_data"
REPOSITORY_ROOT = PACKAGE_DIR.parent

# what an input file is -> the subfolder of scenarios/ where built-ins of that kind live
SUBFOLDER = {"scenario": "", "network scenario": "network", "sweep": "sweeps", "suite": "suites"}


def _data_folder(name: str) -> Path:
    packaged = PACKAGED_DATA / name
    if packaged.is_dir():
        return packaged
    return REPOSITORY_ROOT / name


def models_dir() -> Path:
    """The folder with the part MJCF files (``$MJBENCH_MODELS``, else the packaged or repository ``models/``)."""
    override = os.environ.get("MJBENCH_MODELS")
    if override:
        return Path(override)
    return _data_folder("models")


def scenarios_dir() -> Path:
    """The folder of the built-in scenarios, sweeps and suites (packaged or the repository's ``scenarios/``)."""
    return _data_folder("scenarios")


@dataclass(frozen=True)
class BuiltinScenario:
    """One built-in input file.

    Attributes:
        name: what to type (``adverse/link_cut``): its path under :func:`scenarios_dir` without ``.yaml``.
        kind: ``scenario``, ``network scenario``, ``sweep``, ``suite`` or ``tuned settings`` (a
            ``tuned.yaml`` of ``mjbench tune`` shipped under ``suites/tuned/``).
        description: its ``description:`` (one line), else its first comment line.
        path: the file.
    """

    name: str
    kind: str
    description: str
    path: Path


def _kind_of(relative: Path, document: dict) -> str:
    top = relative.parts[0] if len(relative.parts) > 1 else ""
    if top == "sweeps":
        return "sweep"
    if top == "suites":
        return "tuned settings" if len(relative.parts) > 2 and relative.parts[1] == "tuned" else "suite"
    if document.get("kind") == "network":
        return "network scenario"
    return "scenario"


def _describe(path: Path, document: dict) -> str:
    text = document.get("description")
    if isinstance(text, str) and text.strip():
        return " ".join(text.split())
    for line in path.read_text(encoding="utf-8").splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def builtin_scenarios() -> list[BuiltinScenario]:
    """Every built-in scenario, network scenario, sweep and suite, sorted by name."""
    import yaml  # only the description: and kind: strings are read, so plain safe_load will do

    root = scenarios_dir()
    found = []
    for path in sorted(root.rglob("*.yaml")):
        relative = path.relative_to(root)
        try:
            document = yaml.safe_load(path.read_text(encoding="utf-8"))
        except Exception:  # a broken built-in is still listed; loading it gives the real error
            document = None
        document = document if isinstance(document, dict) else {}
        name = relative.with_suffix("").as_posix()
        found.append(BuiltinScenario(name, _kind_of(relative, document), _describe(path, document), path))
    return found


def _candidates(argument: str, what: str) -> list[Path]:
    root = scenarios_dir()
    text = argument.replace("\\", "/")
    if text.startswith("./"):
        text = text[2:]
    if text.startswith("scenarios/"):
        text = text[len("scenarios/"):]
    names = [text] if text.endswith((".yaml", ".yml")) else [text + ".yaml", text]
    subfolder = SUBFOLDER.get(what, "")
    prefixed = [f"{subfolder}/{n}" for n in names] if subfolder and not text.startswith(subfolder + "/") else []
    return [root / n for n in names + prefixed]


def resolve_input_path(argument: str | Path, *, what: str = "scenario") -> Path:
    """The file a scenario (or network scenario, sweep, suite) argument names.

    An existing file is returned as given; otherwise the argument is looked up among the
    built-ins (module docstring). Neither: :class:`MjbenchInputError` naming the closest
    built-in names.

    Args:
        argument: a path, or a built-in name such as ``paper`` or ``adverse/link_cut``.
        what: ``scenario``, ``network scenario``, ``sweep`` or ``suite`` (for the lookup folder and messages).
    """
    path = Path(argument)
    if path.exists():
        return path
    text = str(argument)
    if not Path(text).is_absolute():
        for candidate in _candidates(text, what):
            if candidate.is_file():
                return candidate
    found = builtin_scenarios()
    names = [b.name for b in found if b.kind == what] or [b.name for b in found]
    bare = Path(text).with_suffix("").as_posix().removeprefix("scenarios/") if text.endswith(".yaml") else text
    close = difflib.get_close_matches(bare, names, n=3, cutoff=0.5)
    hint = f"; did you mean {', '.join(close)}?" if close else ""
    raise MjbenchInputError(
        f"{text}: {what} file not found, and no built-in {what} has that name; give the path to a .yaml file "
        f"or a built-in name (mjbench scenarios lists them){hint}"
    )
