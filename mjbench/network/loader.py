"""Load a ``kind: network`` scenario: read, ``--set`` overrides, validate, explain errors in one line each.

Reuses :func:`mjbench.scenario.yaml_io.parse_yaml` (safe, YAML 1.2 numbers) and
:func:`mjbench.scenario.loader.apply_overrides`. Validation errors are formatted like
:func:`mjbench.scenario.loader.format_validation_error` (``source: key.path: message``) but with the
allowed keys looked up in the network schema.
"""

from __future__ import annotations

import typing
from pathlib import Path
from typing import Any, Iterable

import pydantic

from mjbench.errors import MjbenchInputError
from mjbench.network.schema import NetworkScenario
from mjbench.resources import resolve_input_path
from mjbench.scenario.loader import apply_overrides
from mjbench.scenario.problems import located, problem_lines, problem_message, strip_union_tags
from mjbench.scenario.yaml_io import parse_yaml_mapping, read_yaml_file



def load_network_scenario(path: str | Path, overrides: Iterable[str] = ()) -> NetworkScenario:
    """Read, override and validate a network scenario file; MjbenchInputError on any problem."""
    path = resolve_input_path(path, what="network scenario")
    text = read_yaml_file(path, what="network scenario", where="scenarios/network/")
    return load_network_text(text, source=str(path), overrides=overrides)


def load_network_text(text: str, *, source: str = "<scenario>", overrides: Iterable[str] = ()) -> NetworkScenario:
    """Validate a network scenario given as YAML text; ``source`` names it in messages."""
    document = parse_yaml_mapping(
        text, source=source, what="network scenario", keys="kind: network, graph, driver, misbehaving, ..."
    )
    document = apply_overrides(document, overrides, source=source)
    if document.get("kind") != "network":
        got = document.get("kind")
        raise MjbenchInputError(
            f"{source}: kind: {'is missing' if got is None else repr(got)}; a Chapter 3 network scenario starts with kind: network"
        )
    try:
        return NetworkScenario.model_validate(document)
    except pydantic.ValidationError as error:
        raise MjbenchInputError(format_network_error(error, source)) from None


def format_network_error(error: pydantic.ValidationError, source: str) -> str:
    """One line per problem: ``source: key.path: message (got value)`` (at most 8 lines)."""
    lines = []
    for item in error.errors(include_url=False):
        raw = tuple(item["loc"])
        kind = item["type"]
        if kind == "union_tag_invalid":
            tag = (item.get("ctx") or {}).get("tag", "?")
            message = f"type {tag!r} is not one of: " + ", ".join(_tags(raw))
        elif kind == "union_tag_not_found":
            tags = _tags(raw)
            message = "needs a type: key" + (f" ({', '.join(tags)})" if tags else "")
        else:
            message = problem_message(item, lambda: _allowed_keys(raw[:-1]))
        lines.append(located(strip_union_tags(raw, _is_union_tag), message))
    return problem_lines(lines, source)


def _is_union_tag(part: Any) -> bool:
    """pydantic puts union members in the location ('constant', 'int', 'list[int]', 'PathGen')."""
    if not isinstance(part, str):
        return False
    return (
        part.startswith(("literal[", "list[", "dict[", "function-")) or part == "[key]"
        or part in ("int", "float", "str", "bool", "none", "constant", "step", "sine", "ramp", "piecewise_constant",
                    "piecewise_linear", "path", "star", "ring", "grid", "random_tree", "random_connected",
                    "uniform", "values")
        or part[:1].isupper()
    )


def _candidates(raw_loc: tuple) -> list:
    """The schema models that may sit at a raw pydantic location (union tags pick the member)."""
    models: list = [NetworkScenario]
    for part in raw_loc:
        if isinstance(part, int):
            continue
        picked = [m for m in models if _tag_of(m) == part or m.__name__ == part]
        if picked:
            models = picked
            continue
        found = []
        for m in models:
            field = getattr(m, "model_fields", {}).get(part)
            if field is not None:
                found.extend(_models_in(field.annotation))
        models = list(dict.fromkeys(found))
        if not models:
            return []
    return models


def _tag_of(model) -> str | None:
    field = getattr(model, "model_fields", {}).get("type")
    if field is None:
        return None
    args = typing.get_args(field.annotation)
    return str(args[0]) if len(args) == 1 else None


def _allowed_keys(raw_loc: tuple) -> list[str]:
    models = _candidates(raw_loc)
    return list(models[0].model_fields) if len(models) == 1 else []


def _tags(raw_loc: tuple) -> list[str]:
    return [t for t in (_tag_of(m) for m in _candidates(raw_loc)) if t is not None]


def _models_in(annotation: Any) -> list:
    if isinstance(annotation, type) and issubclass(annotation, pydantic.BaseModel):
        return [annotation]
    found = []
    for arg in typing.get_args(annotation):
        found.extend(_models_in(arg))
    return list(dict.fromkeys(found))
