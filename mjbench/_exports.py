"""The one idiom for a package's public names: imported on first use (PEP 562).

A package ``__init__`` that exports names writes its table once::

    from mjbench._exports import lazy_exports

    __getattr__, __dir__, __all__ = lazy_exports(__name__, {
        "run_sweep": "mjbench.sweep.run:run_sweep",      # public name: "module.path:attribute"
    }, extras={"envs": ("parallel_env",)})               # optional extra -> the names that need it

``pkg.name`` (and ``from pkg import name``) imports ``module.path`` the first time and keeps
the value in the package, so ``import pkg`` stays cheap (``import mjbench`` loads no MuJoCo,
numpy or pydantic). ``dir(pkg)`` and ``pkg.__all__`` list every name of the table, also one whose
extra is not installed; asking for that one raises an ImportError that names the extra to
install. An unknown name raises the usual AttributeError, naming the module.

The table may name any module of mjbench: it is a deferred import, and tests/test_layering.py
reads the tables as such (docs/architecture.md).
"""

from __future__ import annotations

import sys
from importlib import import_module

TYPE_CHECKING = False  # annotations only: typing is not imported at run time (import mjbench stays cheap)
if TYPE_CHECKING:
    from collections.abc import Callable, Iterable, Mapping


def lazy_exports(package: str, table: Mapping[str, str], *, extras: Mapping[str, Iterable[str]] | None = None
                 ) -> tuple[Callable[[str], object], Callable[[], list[str]], list[str]]:
    """The ``__getattr__``, ``__dir__`` and ``__all__`` of the package named ``package``.

    Args:
        package: the package's ``__name__`` (the package must be importing: it is looked up in
            ``sys.modules`` to keep each value once resolved).
        table: public name -> ``"module.path:attribute"`` (the attribute of that module).
        extras: optional extra of ``pyproject.toml`` -> the public names that need it; an
            ImportError while resolving one of these names says ``pip install "mjbench[EXTRA]"``.

    Returns:
        ``(__getattr__, __dir__, __all__)``, ``__all__`` the table's names, sorted.

    Raises:
        ValueError: a table entry is not ``"module.path:attribute"``, or ``extras`` names a
            name the table lacks (a mistake in the package, found when it is imported).
    """
    module = sys.modules[package]
    where = {}
    for name, target in table.items():
        module_name, _, attribute = target.partition(":")
        if not module_name or not attribute.isidentifier():
            raise ValueError(f"{package}: the export {name!r} -> {target!r} is not 'module.path:attribute'")
        where[name] = (module_name, attribute)
    extra_of = {name: extra for extra, names in (extras or {}).items() for name in names}
    if set(extra_of) - set(where):
        raise ValueError(f"{package}: extras name {sorted(set(extra_of) - set(where))}, which the table lacks")
    public = sorted(where)

    def __getattr__(name: str) -> object:
        if name not in where:
            raise AttributeError(f"module {package!r} has no attribute {name!r}", name=name, obj=module)
        module_name, attribute = where[name]
        try:
            value = getattr(import_module(module_name), attribute)
        except ImportError as error:
            if name not in extra_of:
                raise
            extra = extra_of[name]
            raise ImportError(f'{package}.{name} needs the optional extra {extra!r}: pip install "mjbench[{extra}]" '
                              f"({error})", name=getattr(error, "name", None)) from error
        setattr(module, name, value)  # later lookups find it without __getattr__
        return value

    def __dir__() -> list[str]:
        return sorted(set(vars(module)) | set(public))

    return __getattr__, __dir__, public
