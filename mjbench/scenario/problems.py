"""Turn pydantic validation errors into the one-line problems mjbench prints.

Shared by the scenario, network and sweep loaders; each passes what only it knows (which
location parts are union tags, which keys its schema allows where). A problem reads
``key.path: message (got value)``; the loaders prefix the file.
"""

from __future__ import annotations

from typing import Any, Callable



def problem_message(item: dict, allowed_here: Callable[[], list[str]]) -> str:
    """The message of one pydantic error item (``error.errors()[k]``).

    ``allowed_here()`` lists the keys allowed where an unknown key was found (called only then).
    """
    kind = item["type"]
    if kind == "extra_forbidden":
        allowed = allowed_here()
        return "unknown key" + (f"; allowed here: {', '.join(allowed)}" if allowed else "")
    if kind == "missing":
        return "required key is missing"
    message = item["msg"].removeprefix("Value error, ")
    if kind != "value_error" and "input" in item and not isinstance(item["input"], (dict, list)):
        value = item["input"]
        value = value.item() if hasattr(value, "item") and hasattr(value, "dtype") else value  # a numpy scalar: its number
        message += f" (got {value!r})"
    return message


def located(location: tuple[Any, ...], message: str) -> str:
    """``a.b.0.c: message`` (just the message at the top level)."""
    path = ".".join(str(part) for part in location)
    return f"{path}: {message}" if path else message


def problem_lines(lines: list[str], source: str, *, limit: int = 8) -> str:
    """Distinct problems, one line each prefixed by ``source``, at most ``limit`` and a count."""
    unique = [f"{source}: {line}" for line in dict.fromkeys(lines)]
    if len(unique) > limit:
        unique = unique[:limit] + [f"{source}: ... and {len(unique) - limit} more problems"]
    return "\n".join(unique)


def strip_union_tags(location: tuple, is_union_tag: Callable[[Any], bool]) -> tuple:
    """The key path a user wrote: pydantic's union-member parts removed."""
    return tuple(part for part in location if not is_union_tag(part))


__all__ = ["problem_message", "located", "problem_lines", "strip_union_tags"]
