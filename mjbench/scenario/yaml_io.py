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
