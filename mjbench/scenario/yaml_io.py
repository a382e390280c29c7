"""YAML reading that never constructs Python objects and reads ``1e5`` as a number.

PyYAML follows YAML 1.1, where ``1e5`` (no dot) is a *string*; people write it as a
number, so the YAML 1.2 float pattern is added to ``yaml.SafeLoader``. Nothing here
evaluates code: tags such as ``!!python/object`` are refused by the safe loader.
"""

from __future__ import annotations

import re

import yaml


class ScenarioYamlLoader(yaml.SafeLoader):
    """``yaml.SafeLoader`` with YAML 1.2 floats (``1e5``) and booleans (only true / false).

    YAML 1.1 reads ``on``, ``off``, ``yes``, ``no`` as booleans, so ``mode: off`` would
    arrive as False; here they stay strings.
    """


# a class-level copy, so that yaml.SafeLoader itself is not changed
ScenarioYamlLoader.yaml_implicit_resolvers = {
    first: [(tag, regexp) for tag, regexp in resolvers if tag != "tag:yaml.org,2002:bool"]
    for first, resolvers in yaml.SafeLoader.yaml_implicit_resolvers.items()
}
ScenarioYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:bool", re.compile(r"^(?:true|True|TRUE|false|False|FALSE)$"), list("tTfF")
)

ScenarioYamlLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(
        r"""^(?:[-+]?(?:[0-9][0-9_]*)\.[0-9_]*(?:[eE][-+]?[0-9]+)?
        |[-+]?(?:[0-9][0-9_]*)(?:[eE][-+]?[0-9]+)
        |\.[0-9_]+(?:[eE][-+]?[0-9]+)?
        |[-+]?\.(?:inf|Inf|INF)
        |\.(?:nan|NaN|NAN))$""",
        re.X,
    ),
    list("-+0123456789."),
)


def parse_yaml(text: str):
    """Parse one YAML document safely. Raises ``yaml.YAMLError`` on malformed input."""
    return yaml.load(text, Loader=ScenarioYamlLoader)  # noqa: S506 - a SafeLoader subclass


MAX_DOCUMENT_BYTES = 1_000_000


def read_yaml_file(path, *, what: str = "scenario", where: str = "scenarios/") -> str:
    """The text of a YAML input file, or a one-line :class:`MjbenchInputError` saying what is wrong.

    Args:
        path: the file.
        what: what the file should be ("scenario", "sweep", "network scenario"), for messages.
        where: where such files live, as a hint.
    """
    from pathlib import Path

    from mjbench.errors import MjbenchInputError

    path = Path(path)
    if not path.exists():
        raise MjbenchInputError(f"{path}: {what} file not found; give the path to a .yaml file (see {where})")
    if not path.is_file():
        raise MjbenchInputError(f"{path}: is not a file; give the path to a {what} .yaml file")
    if path.stat().st_size > MAX_DOCUMENT_BYTES:
        raise MjbenchInputError(f"{path}: file is larger than {MAX_DOCUMENT_BYTES} bytes; is it a {what}?")
    try:
        return path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise MjbenchInputError(f"{path}: is not UTF-8 text; a {what} is a YAML text file") from None


def parse_yaml_mapping(
    text: str, *, source: str, what: str = "scenario", keys: str = "name, duration, platform, ...", empty_ok: bool = False
) -> dict:
    """Parse YAML text that must be a mapping; malformed YAML or another type gives one line.
    ``empty_ok``: an empty document is the empty mapping (all defaults)."""
    from mjbench.errors import MjbenchInputError

    try:
        document = parse_yaml(text)
    except yaml.YAMLError as error:
        mark = getattr(error, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(error, "problem", None) or str(error).splitlines()[0]
        raise MjbenchInputError(f"{source}: malformed YAML{at}: {problem}") from None
    except ValueError as error:  # a scalar PyYAML's float pattern takes but float() refuses ('._', '.__e1')
        raise MjbenchInputError(f"{source}: a value cannot be read ({error}); quote it if it is text") from None
    if document is None and empty_ok:
        return {}
    if document is None:
        raise MjbenchInputError(
            f"{source}: the file is empty (or only comments); a {what} is a mapping of keys ({keys}); "
            "write {} to take every default"
        )
    if not isinstance(document, dict):
        raise MjbenchInputError(f"{source}: a {what} must be a mapping of keys ({keys}), got a {type(document).__name__}")
    return document
