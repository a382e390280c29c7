"""The public API a newcomer finds (issue 22): ``import mjbench`` and every package's names.

* every package that exports names does it with the one lazy-export idiom
  (mjbench/_exports.py): each name of ``__all__`` resolves and is in ``dir()``, an unknown name
  is an AttributeError naming the module, a name whose optional extra is missing says which
  extra to install (and is still listed);
* docs/api.md is the reference: every name it lists exists with the signature it shows
  (compared with ``inspect.signature``: names, kinds, defaults, annotations), an alias it gives
  is the same object, and every exported name is on it;
* the examples in examples/ use only names the page calls public (walked with ``ast``);
* ``import mjbench`` loads no MuJoCo (a fresh interpreter's ``sys.modules``).
"""

from __future__ import annotations

import ast
import importlib
import inspect
import json
import re
import subprocess
import sys
import typing
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
API_DOC = REPO / "docs" / "api.md"

# mjbench and every package under it (the ones with names to export are those with __all__)
PACKAGES = sorted(".".join(p.relative_to(REPO).parent.parts) for p in (REPO / "mjbench").rglob("__init__.py"))
EXPORTING = [name for name in PACKAGES if hasattr(importlib.import_module(name), "__all__")]


def _resolve(dotted: str):
    """The object a dotted name means: the longest importable module, then attributes."""
    parts = dotted.split(".")
    for cut in range(len(parts), 0, -1):
        module_name = ".".join(parts[:cut])
        try:
            value = importlib.import_module(module_name)
        except ModuleNotFoundError as error:
            if error.name is None or not module_name.startswith(error.name):
                raise  # a module this one imports is missing: a real import error
            continue
        for attribute in parts[cut:]:
            value = getattr(value, attribute)
        return value
    raise ModuleNotFoundError(dotted)


def _fast_path_unavailable():
    from mjbench.fast.build import FastPathUnavailable

    return FastPathUnavailable


# --- the lazy exports --------------------------------------------------------------------------

def test_the_exporting_packages_are_the_expected_ones():
    """A package that gains names gains them in its lazy-export table (and on docs/api.md)."""
    assert set(EXPORTING) >= {"mjbench", "mjbench.scenario", "mjbench.laws", "mjbench.envs", "mjbench.calibrate",
                              "mjbench.sweep", "mjbench.suite", "mjbench.tune", "mjbench.network", "mjbench.io",
                              "mjbench.batch", "mjbench.fast", "mjbench.control"}
    for name in PACKAGES:  # one idiom: no package keeps a hand-written __getattr__
        text = (REPO / name.replace(".", "/") / "__init__.py").read_text()
        assert "def __getattr__" not in text and "def __dir__" not in text, name
        assert ("lazy_exports(__name__" in text) == (name in EXPORTING), name


@pytest.mark.parametrize("package", EXPORTING)
def test_every_exported_name_resolves_and_is_in_dir(package):
    module = importlib.import_module(package)
    assert list(module.__all__) == sorted(module.__all__) and module.__all__
    assert set(module.__all__) <= set(dir(module))
    submodules = {info.name for info in __import__("pkgutil").iter_modules(module.__path__)}
    assert not set(module.__all__) & submodules, "an exported name that a submodule would shadow"
    unavailable = []
    for name in module.__all__:
        try:
            value = getattr(module, name)
        except _fast_path_unavailable() as error:
            unavailable.append(f"{name} ({error})")
            continue
        assert value is getattr(module, name) and name in vars(module)  # resolved once, then kept
    with pytest.raises(AttributeError, match=rf"^module '{re.escape(package)}' has no attribute 'no_such_name'$"):
        module.no_such_name
    if unavailable:
        pytest.skip(f"every other name resolved; the compiled controller is unavailable: {unavailable}")


def test_the_learning_environments_and_the_fit_keys_are_listed():
    """The two gaps issue 22 names: dir(mjbench.envs) lacked parallel_env and GymnasiumEnv, and
    mjbench.calibrate did not export the FitKey its calibrate() takes."""
    import mjbench.calibrate
    import mjbench.envs

    assert {"parallel_env", "GymnasiumEnv", "CartsParallelEnv", "LawPolicy", "run_episode", "load"} <= set(dir(mjbench.envs))
    assert "FitKey" in dir(mjbench.calibrate) and "FitKey" in mjbench.calibrate.__all__
    from mjbench.calibrate.parameters import FitKey

    assert mjbench.calibrate.FitKey is FitKey
    assert inspect.signature(mjbench.calibrate.calibrate).parameters["keys"].annotation == "list[FitKey]"


_WITHOUT_THE_EXTRA = """
import json, sys
sys.modules["pettingzoo"] = None   # as if the envs extra were not installed
sys.modules["gymnasium"] = None
import mjbench.envs as envs
report = {"listed": [n for n in ("parallel_env", "GymnasiumEnv", "CartsParallelEnv") if n in dir(envs) and n in envs.__all__]}
for name in ("parallel_env", "GymnasiumEnv"):
    try:
        getattr(envs, name)
    except ImportError as error:
        report[name] = [type(error).__name__, str(error)]
print(json.dumps(report))
"""


def test_a_name_whose_extra_is_missing_is_listed_and_says_what_to_install():
    result = subprocess.run([sys.executable, "-c", _WITHOUT_THE_EXTRA], cwd=REPO, capture_output=True, text=True,
                            timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    report = json.loads(result.stdout.strip().splitlines()[-1])
    assert report["listed"] == ["parallel_env", "GymnasiumEnv", "CartsParallelEnv"]
    for name in ("parallel_env", "GymnasiumEnv"):
        kind, message = report[name]
        assert kind == "ImportError" and "\n" not in message
        assert message.startswith(f"mjbench.envs.{name} needs the optional extra 'envs': pip install \"mjbench[envs]\"")


def test_the_idiom_refuses_a_malformed_table():
    import types

    from mjbench._exports import lazy_exports

    sys.modules["_mjbench_probe"] = types.ModuleType("_mjbench_probe")
    try:
        with pytest.raises(ValueError, match="'module.path:attribute'"):
            lazy_exports("_mjbench_probe", {"x": "mjbench.errors.MjbenchInputError"})
        with pytest.raises(ValueError, match="extras name \\['y'\\]"):
            lazy_exports("_mjbench_probe", {"x": "mjbench.errors:MjbenchInputError"}, extras={"envs": ("y",)})
    finally:
        del sys.modules["_mjbench_probe"]


_IMPORT_ONLY = """
import json, sys
import mjbench
names = dir(mjbench), mjbench.__all__, mjbench.__version__, mjbench.MjbenchInputError
print(json.dumps(sorted(m for m in ("mujoco", "numpy", "scipy", "pydantic", "dm_control", "yaml") if m in sys.modules)))
"""


def test_import_mjbench_loads_no_mujoco():
    result = subprocess.run([sys.executable, "-c", _IMPORT_ONLY], cwd=REPO, capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads(result.stdout.strip().splitlines()[-1]) == []


def test_the_top_level_names_are_the_documented_functions():
    """mjbench.compare / run are the Python API that writes the CLI's folders (mjbench.laws'),
    run_scenario the runner's core."""
    import mjbench
    import mjbench.laws.python_api as python_api
    import mjbench.runner as runner

    assert mjbench.compare is python_api.compare and mjbench.run is python_api.run
    assert mjbench.run_scenario is runner.run_scenario and mjbench.RunResult is runner.RunResult
    for function in (mjbench.run, mjbench.compare):
        parameters = list(inspect.signature(function).parameters.values())
        assert parameters[0].name == "scenario" and all(p.kind is p.KEYWORD_ONLY for p in parameters[1:])
        assert all(p.annotation is not p.empty for p in parameters) and function.__annotations__["return"]


# --- docs/api.md ---------------------------------------------------------------------------------

_ENTRY = re.compile(r"^- `([^`]+)`(?: \(also ([^)]*)\))?:", re.MULTILINE)
_DECLARATION = re.compile(r"^(class )?([A-Za-z_][\w.]*)(.*)$")


def _documented():
    """[(line, is_class, dotted name, signature text or '', [aliases])] of docs/api.md's entries."""
    text = API_DOC.read_text()
    entries = []
    for match in _ENTRY.finditer(text):
        declaration = _DECLARATION.match(match.group(1))
        assert declaration, match.group(0)
        line = text.count("\n", 0, match.start()) + 1
        aliases = re.findall(r"`([\w.]+)`", match.group(2) or "")
        entries.append((line, bool(declaration.group(1)), declaration.group(2), declaration.group(3).strip(), aliases))
    return entries


DOCUMENTED = _documented()


def _normal(text: str) -> str:
    """Source text in one spelling (spaces, quotes) where it parses; as it is otherwise."""
    try:
        return ast.unparse(ast.parse(text, mode="eval"))
    except SyntaxError:
        return text


def _annotation_text(annotation) -> str | None:
    if annotation is inspect.Parameter.empty:
        return None
    if isinstance(annotation, typing.ForwardRef):
        annotation = annotation.__forward_arg__
    return _normal(annotation if isinstance(annotation, str) else inspect.formatannotation(annotation))


def _shown_signature(text: str):
    """(parameters, return) of a signature as the page shows it: [(name, kind, annotation, default)]."""
    function = ast.parse(f"def f{text}: pass").body[0]
    args = function.args
    kind = inspect.Parameter
    positional = [(a, kind.POSITIONAL_ONLY) for a in args.posonlyargs] + [(a, kind.POSITIONAL_OR_KEYWORD) for a in args.args]
    defaults = [None] * (len(positional) - len(args.defaults)) + list(args.defaults)
    shown = [(a.arg, k, a.annotation and ast.unparse(a.annotation), d and ast.unparse(d))
             for (a, k), d in zip(positional, defaults)]
    if args.vararg:
        shown.append((args.vararg.arg, kind.VAR_POSITIONAL, args.vararg.annotation and ast.unparse(args.vararg.annotation), None))
    for a, d in zip(args.kwonlyargs, args.kw_defaults):
        shown.append((a.arg, kind.KEYWORD_ONLY, a.annotation and ast.unparse(a.annotation), d and ast.unparse(d)))
    if args.kwarg:
        shown.append((args.kwarg.arg, kind.VAR_KEYWORD, args.kwarg.annotation and ast.unparse(args.kwarg.annotation), None))
    return shown, function.returns and ast.unparse(function.returns)


def _real_signature(value):
    signature = inspect.signature(value)
    real = [(p.name, p.kind, _annotation_text(p.annotation),
             None if p.default is p.empty else _normal(repr(p.default))) for p in signature.parameters.values()]
    return real, _annotation_text(signature.return_annotation)


@pytest.mark.parametrize("line, is_class, name, signature, aliases", DOCUMENTED, ids=[e[2] for e in DOCUMENTED])
def test_every_documented_name_exists_with_the_signature_shown(line, is_class, name, signature, aliases):
    try:
        value = _resolve(name)
    except _fast_path_unavailable() as error:
        pytest.skip(f"the compiled controller is unavailable: {error}")
    except (AttributeError, ModuleNotFoundError) as error:
        pytest.fail(f"docs/api.md:{line}: {name} does not exist ({error})")
    assert inspect.isclass(value) == is_class, f"docs/api.md:{line}: {name} is{'' if inspect.isclass(value) else ' not'} a class"
    for alias in aliases:
        assert _resolve(alias) is value, f"docs/api.md:{line}: {alias} is not {name}"
    if not signature:
        return
    assert callable(value), f"docs/api.md:{line}: {name} shows a signature but is not callable"
    shown, shown_return = _shown_signature(signature)
    real, real_return = _real_signature(value)
    assert shown == real, f"docs/api.md:{line}: {name}{signature}\n  the code: {inspect.signature(value)}"
    if not is_class:
        assert shown_return == real_return, f"docs/api.md:{line}: {name} returns {real_return}, the page says {shown_return}"


def test_every_exported_name_is_on_the_page():
    listed = {name for _, _, name, _, _ in DOCUMENTED} | {a for *_, aliases in DOCUMENTED for a in aliases}
    missing = [f"{package}.{name}" for package in EXPORTING for name in importlib.import_module(package).__all__
               if f"{package}.{name}" not in listed]
    assert missing == [], f"exported but not on docs/api.md: {missing}"


def test_the_page_is_linked_from_the_readme():
    assert "`docs/api.md`" in (REPO / "README.md").read_text()


# --- the examples ----------------------------------------------------------------------------------

def _first_name(module: str, attributes: list[str]) -> str:
    """The dotted name of the first non-module along ``module.a.b...`` (``laws.run(...).metrics``
    uses ``mjbench.laws.run``); the module itself if every step is one."""
    dotted = module
    for attribute in attributes:
        dotted = f"{dotted}.{attribute}"
        try:
            if not inspect.ismodule(_resolve(dotted)):
                return dotted
        except (AttributeError, ModuleNotFoundError):
            return dotted  # not there at all: reported by the caller
    return dotted


def _used_names(path: Path) -> set[tuple[int, str]]:
    """(line, dotted mjbench name) of every name an example imports from mjbench or reads off a
    module of it (``import mjbench.laws as laws``, then ``laws.run``)."""
    tree = ast.parse(path.read_text())
    modules = {}  # local name -> the mjbench module bound to it
    used = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] == "mjbench":
                    modules[alias.asname or "mjbench"] = alias.name if alias.asname else "mjbench"
        elif isinstance(node, ast.ImportFrom) and (node.module or "").split(".")[0] == "mjbench":
            for alias in node.names:
                dotted = f"{node.module}.{alias.name}"
                try:
                    if inspect.ismodule(_resolve(dotted)):  # from mjbench import envs
                        modules[alias.asname or alias.name] = dotted
                        continue
                except (AttributeError, ModuleNotFoundError):
                    pass  # not there at all: reported by the caller
                used.add((node.lineno, dotted))
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute):
            chain, inner = [], node
            while isinstance(inner, ast.Attribute):
                chain.append(inner.attr)
                inner = inner.value
            if isinstance(inner, ast.Name) and inner.id in modules:
                dotted = _first_name(modules[inner.id], list(reversed(chain)))
                if dotted != modules[inner.id]:
                    used.add((node.lineno, dotted))
    return used


EXAMPLES = sorted((REPO / "examples").rglob("*.py"))


@pytest.mark.parametrize("example", EXAMPLES, ids=[p.relative_to(REPO).as_posix() for p in EXAMPLES])
def test_the_examples_use_only_public_names(example):
    listed = {name for _, _, name, _, _ in DOCUMENTED} | {a for *_, aliases in DOCUMENTED for a in aliases}
    public = {}
    for name in listed:
        try:
            value = _resolve(name)
        except (AttributeError, ImportError):
            continue
        if inspect.isclass(value) or inspect.isfunction(value):
            public[id(value)] = name
    used = sorted(_used_names(example))
    assert used, f"{example.name} uses no mjbench name"
    private = []
    for line, name in used:
        try:
            value = _resolve(name)
        except (AttributeError, ModuleNotFoundError):
            value = None
        if name in listed or (value is not None and id(value) in public):
            continue  # a listed name, or a listed class or function reached by another path
        private.append(f"{example.relative_to(REPO)}:{line}: {name}")
    assert private == [], "the examples use names docs/api.md does not list:\n" + "\n".join(private)
