"""Which laws exist: built-ins, installed packages' entry points, and ``--plugin`` files.

* Built-ins: :data:`BUILTIN_LAWS`.
* Installed packages: a Python entry point in the group ``mjbench.laws`` whose object is a
  :class:`~mjbench.laws.api.Law` subclass, e.g. in the package's ``pyproject.toml``::

      [project.entry-points."mjbench.laws"]
      my_law = "my_package.laws:MyLaw"

* A local file: ``--plugin FILE.py`` on ``run``, ``compare``, ``sweep`` and ``suite`` imports
  the file and registers every Law subclass it defines with a ``name`` (or those it passes to
  :func:`register_law`). The CLI also puts the paths in ``MJBENCH_PLUGINS`` so that worker
  processes load the same files. A scenario file alone never imports code.

A law is chosen by name (``controller.law: NAME``, ``--set controller.law=NAME``) with
settings (``controller.law_settings``); ``adaptive_off`` and ``adaptive_on`` are arm names
of ``compare`` for ``thesis`` with adaptation off and on.
"""

from __future__ import annotations

import importlib.util
import inspect
import os
import sys
from pathlib import Path

from mjbench.laws.api import Law, LawError, Tunable

ENTRY_POINT_GROUP = "mjbench.laws"
PLUGINS_ENV = "MJBENCH_PLUGINS"

_registry: dict[str, type] = {}
_sources: dict[str, str] = {}
_loaded_plugins: set[str] = set()
_entry_points_loaded = False


def _builtins() -> dict[str, type]:
    from mjbench.laws.centralized import CentralizedLQRLaw
    from mjbench.laws.consensus import ConsensusLaw
    from mjbench.laws.dob import DisturbanceObserverLaw
    from mjbench.laws.learned import LearnedPolicyLaw
    from mjbench.laws.l1_adaptive import L1AdaptiveLaw
    from mjbench.laws.lqi import DistributedLQILaw
    from mjbench.laws.super_twisting import SuperTwistingLaw
    from mjbench.laws.thesis import EModificationLaw, FrictionCompensationLaw, SigmaModificationLaw, ThesisLaw

    return {cls.name: cls for cls in (ThesisLaw, SigmaModificationLaw, EModificationLaw, FrictionCompensationLaw,
                                       ConsensusLaw, CentralizedLQRLaw, DistributedLQILaw, DisturbanceObserverLaw,
                                       SuperTwistingLaw, L1AdaptiveLaw, LearnedPolicyLaw)}


def register_law(cls: type, *, source: str = "python") -> type:
    """Register a Law subclass under ``cls.name`` (usable as a decorator). Re-registering the
    same name with another class is an error, except from the same source file reloaded."""
    if not (isinstance(cls, type) and issubclass(cls, Law)):
        raise LawError(f"register_law: {cls!r} is not a subclass of mjbench.laws.Law")
    name = getattr(cls, "name", "")
    if not name or not name.replace("_", "a").isalnum() or name[0].isdigit():
        raise LawError(f"register_law: {cls.__name__} needs a class attribute name = 'identifier' (letters, digits, _)")
    if name in ("adaptive_off", "adaptive_on"):
        raise LawError(f"register_law: {name!r} is a built-in arm name of compare; choose another name")
    _ensure_builtins()
    existing = _registry.get(name)
    if existing is not None and existing is not cls and _sources.get(name) != source:
        raise LawError(f"law {name!r} is registered twice: by {_sources.get(name)} and by {source}; rename one")
    _registry[name] = cls
    _sources[name] = source
    return cls


def _ensure_builtins() -> None:
    if not _registry:
        for name, cls in _builtins().items():
            _registry[name] = cls
            _sources[name] = "built-in"


def _load_entry_points() -> None:
    global _entry_points_loaded
    if _entry_points_loaded:
        return
    _entry_points_loaded = True
    from importlib.metadata import entry_points

    for ep in entry_points(group=ENTRY_POINT_GROUP):
        try:
            cls = ep.load()
        except Exception as error:  # noqa: BLE001 - a broken package must not break mjbench
            print(f"mjbench: entry point {ep.name!r} ({ep.value}) of group {ENTRY_POINT_GROUP} failed to load: "
                  f"{type(error).__name__}: {error}", file=sys.stderr)
            continue
        register_law(cls, source=f"entry point {ep.value}")


def load_plugin(path: str | Path) -> list[str]:
    """Import a law file and register its Law subclasses; returns their names. The file is added
    to MJBENCH_PLUGINS, so that worker processes (:mod:`mjbench.workers`) load it too."""
    path = Path(path).expanduser().resolve()
    key = str(path)
    if not path.is_file():
        raise LawError(f"--plugin {path}: no such file; give the path of a Python file that defines a Law subclass")
    module_name = f"mjbench_plugin_{abs(hash(key)) & 0xFFFFFFFF:08x}_{path.stem}"
    _ensure_builtins()
    if key in _loaded_plugins and module_name in sys.modules:
        module = sys.modules[module_name]
    else:
        spec = importlib.util.spec_from_file_location(module_name, path)
        if spec is None or spec.loader is None:
            raise LawError(f"--plugin {path}: not a Python file")
        module = importlib.util.module_from_spec(spec)
        sys.modules[module_name] = module
        try:
            spec.loader.exec_module(module)
        except LawError:
            raise
        except Exception as error:  # noqa: BLE001
            del sys.modules[module_name]
            raise LawError(f"--plugin {path}: importing it raised {type(error).__name__}: {error}") from None
        _loaded_plugins.add(key)
    names = []
    classes: dict[str, str] = {}
    for _, obj in inspect.getmembers(module, inspect.isclass):
        if issubclass(obj, Law) and obj.__module__ == module_name and getattr(obj, "name", ""):
            if obj.name in classes and classes[obj.name] != obj.__qualname__:
                raise LawError(f"--plugin {path}: classes {classes[obj.name]} and {obj.__qualname__} are both named "
                               f"{obj.name!r}; give each law its own name")
            classes[obj.name] = obj.__qualname__
    for _, obj in inspect.getmembers(module, inspect.isclass):
        if issubclass(obj, Law) and obj.__module__ == module_name and getattr(obj, "name", ""):
            register_law(obj, source=f"plugin {path}")
            names.append(obj.name)
    if not names:
        raise LawError(f"--plugin {path}: defines no Law subclass with a name (class MyLaw(mjbench.laws.Law): name = 'my_law')")
    known = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
    os.environ[PLUGINS_ENV] = os.pathsep.join(dict.fromkeys(known + [key]))  # worker processes load it too
    return names


def load_plugins(paths) -> list[str]:
    """Load every plugin file (each exported to MJBENCH_PLUGINS for worker processes)."""
    names = []
    for path in paths:
        names.extend(load_plugin(path))
    return names


def _load_env_plugins() -> None:
    for path in os.environ.get(PLUGINS_ENV, "").split(os.pathsep):
        if path and str(Path(path).resolve()) not in _loaded_plugins:
            load_plugin(path)


def available_laws() -> dict[str, type]:
    """Every registered law by name (built-ins, entry points, loaded plugins)."""
    _ensure_builtins()
    _load_entry_points()
    _load_env_plugins()
    return dict(sorted(_registry.items()))


def law_source(name: str) -> str:
    available_laws()
    return _sources.get(name, "?")


def get_law(name: str) -> type:
    """The Law class registered as ``name``, or a LawError listing the known ones."""
    laws = available_laws()
    if name in laws:
        return laws[name]
    raise LawError(
        f"controller.law: no law named {name!r}; registered: {', '.join(laws)} "
        f"(load your own with --plugin FILE.py, or install a package with an '{ENTRY_POINT_GROUP}' entry point)"
    )


def law_tunables(cls: type) -> dict[str, tuple[Tunable, object]]:
    """{setting: (Tunable, its default)} of a law class, in the order it declares them.

    Checks the declaration (``cls.tunables``): a tuple of :class:`~mjbench.laws.api.Tunable`,
    each naming a keyword of ``cls.__init__`` (once) whose default lies inside its range.

    Raises:
        LawError: one line naming the law and the setting that is wrong.
    """
    label = getattr(cls, "name", "") or getattr(cls, "__name__", repr(cls))
    declared = getattr(cls, "tunables", ())
    if not isinstance(declared, (tuple, list)):
        raise LawError(f"law {label!r}: tunables must be a tuple of mjbench.laws.Tunable, got {type(declared).__name__}")
    try:
        params = inspect.signature(cls.__init__).parameters
    except (TypeError, ValueError):
        params = {}
    keywords = {k: p for k, p in params.items()
                if k != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)}
    out: dict[str, tuple[Tunable, object]] = {}
    for tunable in declared:
        if not isinstance(tunable, Tunable):
            raise LawError(f"law {label!r}: tunables must hold mjbench.laws.Tunable objects, got {tunable!r}")
        name = tunable.name
        if name in out:
            raise LawError(f"law {label!r}: tunable setting {name!r} is declared twice")
        param = keywords.get(name)
        if param is None:
            raise LawError(f"law {label!r}: tunable setting {name!r} is not a keyword of its __init__ "
                           f"(its settings: {', '.join(keywords) or '(none)'})")
        if param.default is param.empty:
            raise LawError(f"law {label!r}: tunable setting {name!r} has no default in __init__ (the untuned value)")
        if not tunable.contains(param.default):
            default = param.default
            inside = isinstance(default, (int, float)) and not isinstance(default, bool) \
                and tunable.low <= default <= tunable.high
            why = "is not a whole number (an integer setting)" if inside and tunable.integer else (
                f"outside its range [{tunable.low:g}, {tunable.high:g}]")
            raise LawError(f"law {label!r}: tunable setting {name!r} has default {default!r} {why}")
        out[name] = (tunable, param.default)
    return out


def instantiate(cls: type, settings: dict, where: str = "controller.law_settings") -> Law:
    """``cls(**settings)``, with a clear LawError for an unknown or invalid setting."""
    name = getattr(cls, "name", cls.__name__)
    try:
        signature = inspect.signature(cls.__init__)
        params = signature.parameters
        if not any(p.kind is p.VAR_KEYWORD for p in params.values()):
            allowed = [k for k, p in params.items() if k != "self" and p.kind in (p.POSITIONAL_OR_KEYWORD, p.KEYWORD_ONLY)]
            unknown = sorted(set(settings) - set(allowed))
            if unknown:
                raise LawError(f"{where}: law {name!r} has no setting {', '.join(map(repr, unknown))}; "
                               f"its settings: {', '.join(allowed) or '(none)'}")
    except (TypeError, ValueError):
        pass
    try:
        law = cls(**settings)
    except LawError:
        raise
    except (TypeError, ValueError) as error:
        raise LawError(f"{where}: law {name!r} refused its settings {settings}: {error}") from None
    if not isinstance(law, Law):
        raise LawError(f"law {name!r}: {cls.__name__} is not a subclass of mjbench.laws.Law")
    if not hasattr(law, "_settings"):
        law._settings = dict(settings)
    return law
