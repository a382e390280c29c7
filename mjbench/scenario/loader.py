"""Load a scenario file, apply ``--set key.path=value`` overrides, validate, and explain errors.

Errors are :class:`mjbench.errors.MjbenchInputError` with one line each naming the file,
the key path and what is allowed; the CLI prints them and exits with code 2.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any, Iterable

import pydantic
import yaml

from mjbench.errors import MjbenchInputError
from mjbench.resources import resolve_input_path
from mjbench.scenario.problems import located, problem_lines, problem_message, strip_union_tags
from mjbench.scenario.schema import Scenario
from mjbench.scenario.yaml_io import parse_yaml, parse_yaml_mapping, read_yaml_file



def load_scenario(path: str | Path, overrides: Iterable[str] = ()) -> Scenario:
    """Read, override and validate a scenario file.

    Args:
        path: the YAML file.
        overrides: ``"key.path=value"`` strings; the value is parsed as YAML (never evaluated).
            List items are addressed by index (``platform.carts.0.mass_kg``) or, for carts,
            by name (``platform.carts.agent1.mass_kg``).
    """
    path = resolve_input_path(path, what="scenario")
    document = read_document(path)
    document = resolve_base(document, path, chain=())
    document = apply_overrides(document, overrides, source=str(path))
    return validate_document(document, source=str(path))


def read_document(path: Path) -> dict:
    """Read and parse one scenario file into a mapping (clear errors for every way it can fail)."""
    return parse_document(read_yaml_file(path), source=str(path), empty_ok=False)


MAX_BASE_DEPTH = 8


def scenario_root(path: Path) -> Path:
    """The folder a scenario's ``base`` must stay inside: the nearest ancestor named ``scenarios``,
    else the scenario's own folder."""
    for parent in path.resolve().parents:
        if parent.name == "scenarios":
            return parent
    return path.resolve().parent


def resolve_base(document: dict, path: Path, *, chain: tuple) -> dict:
    """Merge ``base: other.yaml`` (relative to this file) under this document, recursively.

    Mappings merge key by key; any other value (lists included) replaces the base's. The
    base must stay inside :func:`scenario_root`; cycles and chains deeper than 8 are refused.
    """
    if "base" not in document:
        return document
    base = document.pop("base")
    if not isinstance(base, str) or not base:
        raise MjbenchInputError(f"{path}: base: must be a relative path to another scenario file, got {base!r}")
    if Path(base).is_absolute():
        raise MjbenchInputError(f"{path}: base: {base!r} is absolute; give a path relative to {path.parent}")
    target = (path.parent / base).resolve()
    root = scenario_root(path)
    if root not in target.parents:
        raise MjbenchInputError(f"{path}: base: {base!r} points outside {root}; a base scenario must live under it")
    if not target.is_file():
        raise MjbenchInputError(f"{path}: base: {base!r}: scenario file not found (looked for {target})")
    if target in chain or len(chain) >= MAX_BASE_DEPTH:
        raise MjbenchInputError(f"{path}: base: {base!r} makes a cycle or a chain deeper than {MAX_BASE_DEPTH}")
    parent = resolve_base(read_document(target), target, chain=chain + (target,))
    return _merge(parent, document)


def _merge(base: dict, override: dict) -> dict:
    merged = copy.deepcopy(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(merged.get(key), dict):
            merged[key] = _merge(merged[key], value)
        else:
            merged[key] = copy.deepcopy(value)
    return merged


def load_scenario_text(text: str, *, source: str = "<scenario>", overrides: Iterable[str] = ()) -> Scenario:
    """Validate a scenario given as YAML text; ``source`` names it in error messages."""
    document = parse_document(text, source=source)
    if "base" in document:
        raise MjbenchInputError(f"{source}: base: is only allowed in scenario files (it is resolved relative to the file)")
    document = apply_overrides(document, overrides, source=source)
    return validate_document(document, source=source)


def parse_document(text: str, *, source: str, empty_ok: bool = True) -> dict:
    """Parse YAML text into a scenario mapping. An empty text is the default scenario when
    ``empty_ok`` (:func:`load_scenario_text`); an empty *file* is refused (:func:`read_document`):
    it is far more likely a mistake than a request for every default, which ``{}`` spells."""
    return parse_yaml_mapping(text, source=source, empty_ok=empty_ok)


def validate_document(document: dict, *, source: str) -> Scenario:
    """Validate a parsed document into a frozen :class:`Scenario`."""
    if document.get("kind") == "network":  # the misbehaving-agent network's own schema (mjbench.network)
        raise MjbenchInputError(f"{source}: a network scenario (kind: network), not a cart scenario: "
                                f"run it with mjbench network {source}")
    try:
        return Scenario.model_validate(document)
    except pydantic.ValidationError as error:
        raise MjbenchInputError(format_validation_error(error, source)) from None


def format_validation_error(error: pydantic.ValidationError, source: str) -> str:
    """One line per problem: ``source: key.path: message (got value)``."""
    items = error.errors(include_url=False)
    locations = [strip_union_tags(tuple(item["loc"]), _is_union_tag) for item in items]
    lines = []
    for item, loc in zip(items, locations):
        if item["type"] == "too_short" and any(len(other) > len(loc) and other[: len(loc)] == loc for other in locations):
            continue  # a list emptied by its items' own errors: those errors say it better
        lines.append(located(loc, problem_message(item, lambda: _allowed_keys(loc[:-1]))))
    return problem_lines(lines, source)


def _allowed_keys(loc: tuple) -> list[str]:
    """The field names of the model at ``loc`` in the Scenario schema (best effort)."""
    model: Any = Scenario
    for part in loc:
        if isinstance(part, int) or model is None:
            continue
        field = model.model_fields.get(part) if hasattr(model, "model_fields") else None
        if field is None:
            return []
        model = _model_in(field.annotation)
    return list(model.model_fields) if model is not None and hasattr(model, "model_fields") else []


def _model_in(annotation: Any) -> Any:
    import typing

    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return annotation
    for arg in typing.get_args(annotation):
        found = _model_in(arg)
        if found is not None:
            return found
    return None


def _is_union_tag(part: Any) -> bool:
    # pydantic puts the union member's type in the location (e.g. 'literal[...]', 'PendulumConfig')
    return isinstance(part, str) and (part.startswith("literal[") or part[:1].isupper())


def override_text(value) -> str:
    """A value as ``key=value`` override text that :func:`apply_overrides` parses back to the same
    value: JSON, which is YAML (None -> null, the string "1e3" stays a string, floats exact).
    The one serializer of sweeps, suites and Monte Carlo variations."""
    import json

    return json.dumps(value, allow_nan=False)


def apply_overrides(document: dict, overrides: Iterable[str], *, source: str) -> dict:
    """Return a copy of ``document`` with each ``key.path=value`` applied (value parsed as YAML)."""
    result = copy.deepcopy(document)
    for override in overrides:
        if "=" not in override:
            raise MjbenchInputError(f"--set {override!r}: expected key.path=value, e.g. --set duration=20")
        key_path, raw_value = override.split("=", 1)
        keys = [k for k in key_path.strip().split(".")]
        if not key_path.strip() or any(not k for k in keys):
            raise MjbenchInputError(f"--set {override!r}: empty key in path; write it like platform.motor.resistance_ohm")
        try:
            value = parse_yaml(raw_value)
        except yaml.YAMLError:
            raise MjbenchInputError(f"--set {override!r}: the value is not valid YAML") from None
        _set_path(result, keys, value, override=override)
    return result


def _set_path(node: Any, keys: list[str], value: Any, *, override: str) -> None:
    for depth, key in enumerate(keys):
        last = depth == len(keys) - 1
        where = ".".join(keys[: depth + 1])
        if isinstance(node, dict):
            if last:
                node[key] = value
                return
            if key not in node:
                if key == "carts" and where == "platform.carts":
                    node[key] = [dict(c) for c in _default_cart_documents()]
                else:
                    node[key] = {}
            node = node[key]
        elif isinstance(node, list):
            index = _list_index(node, key)
            if index is None:
                raise MjbenchInputError(
                    f"--set {override!r}: {where}: no list item {key!r}; use an index 0..{len(node) - 1}"
                    + (" or a cart name" if any(isinstance(i, dict) and "name" in i for i in node) else "")
                )
            if last:
                node[index] = value
                return
            node = node[index]
        else:
            raise MjbenchInputError(
                f"--set {override!r}: {'.'.join(keys[:depth])} is a value, not a section; it has no key {key!r}"
            )


def _list_index(items: list, key: str) -> int | None:
    if key.isdigit():
        index = int(key)
        return index if index < len(items) else None
    for index, item in enumerate(items):
        if isinstance(item, dict) and item.get("name") == key:
            return index
    return None


def _default_cart_documents() -> list[dict]:
    return [c.model_dump(mode="json") for c in Scenario().platform.carts]
