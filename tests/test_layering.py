"""The import graph of mjbench is layered one way (docs/architecture.md): a module imports
its own package and the packages of lower layers only, and no set of modules imports each
other in a circle. Imports are read with ast from every file under mjbench/ (inside functions
too: a deferred import is still a dependency); imports under ``if TYPE_CHECKING:`` are for
annotations only and do not count.

A package ``__init__``'s lazy-export table (``lazy_exports(__name__, {name: "module:attribute"})``,
mjbench/_exports.py) is a deferred import of each module it names: it may name any module of
mjbench, whatever its layer (``mjbench.compare`` is the runner's layer's), and is read from the
file as a dict literal. Everything else in an ``__init__`` follows the layers like any module."""

import ast
import re
from collections import defaultdict
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1] / "mjbench"

# Low to high. A package (or top-level module) may import those of earlier layers; two of
# the same layer do not import each other. "mjbench" is the package's own __init__ (the version,
# the top-level names) and its private helper modules (mjbench/_exports.py: the lazy-export idiom).
LAYERS = (
    ("mjbench", "errors"),
    ("workers",),      # the one worker pool and its signal rule (imports only mjbench.errors)
    ("resources",),
    ("adverse",),      # fault kinds, the reference fault injector, run monitors
    ("platform",),     # physical parameters, design model, MjSpec plant, sensors
    ("control",),      # graph, design checks, projection, the Table 2.1 agent
    ("safety",),       # the CBF safety filter between a law and its actuator (plain parts, no schema)
    ("scenario",),     # the schema (its defaults from platform, its graph checks from control)
    ("laws",),         # the law API, registry and built-in laws
    ("sim",),          # leader, reference dispatcher, recorder, metrics
    ("fast",),         # the compiled controller (a dispatcher of sim's protocol)
    ("stepping",),     # the one stepping core: protocols, the run's watch (monitor, stop rule, summary), RunCore
    ("runner",),       # run_scenario (a RunCore to the end), run_many, compare
    ("io",),           # the run log, replay, figures, video, run folders, logged runs
    ("envs", "batch"),
    ("sweep",),
    ("suite", "calibrate", "network"),
    ("tune",),         # mjbench tune: Optuna studies of one law on a suite's train split
    ("learn",),        # mjbench train: CMA-ES over the learned law's weights on a suite's train split
    ("pipeline_bench",),
    ("bench_cli",),
    ("bench",),
    ("cli",),
)

# The upward imports left, each a deliberate deferred import, by (importer, imported) and the
# modules doing it. Remove an entry when its import goes; a new upward import fails the test.
ALLOWED_UPWARD = {
    # mjbench.laws.run / compare (the Python API, also mjbench.run / compare through the lazy-export
    # tables) run the simulator and write the log
    ("laws", "runner"): {"mjbench.laws.python_api"},
    ("laws", "io"): {"mjbench.laws.python_api"},
    # the `mjbench bench` handler of the light parser imports the benchmark when it runs
    # (so that `mjbench --help` does not import MuJoCo); the benchmark reuses that parser
    ("bench_cli", "bench"): {"mjbench.bench_cli"},
}
# the one circle of modules, the bench parser and the benchmark (see above)
ALLOWED_MODULE_CYCLES = [{"mjbench.bench", "mjbench.bench_cli"}]


def _modules() -> dict[str, Path]:
    modules = {}
    for path in ROOT.rglob("*.py"):
        parts = list(path.relative_to(ROOT.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        modules[".".join(parts)] = path
    return modules


def _imports(path: Path):
    """(line, imported module or module.name) of every import outside ``if TYPE_CHECKING:``."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    skip = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.If) and getattr(node.test, "id", getattr(node.test, "attr", None)) == "TYPE_CHECKING":
            skip.update(id(n) for n in ast.walk(node))
    for node in ast.walk(tree):
        if id(node) in skip:
            continue
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            assert node.level == 0, f"{path}:{node.lineno}: relative import"
            if node.module:
                yield node.lineno, node.module
                for alias in node.names:
                    yield node.lineno, f"{node.module}.{alias.name}"


def _unit(module: str) -> str:
    """The layer unit of a module: its top-level package or top-level module (a private top-level
    module, ``mjbench._exports``, is the package's own: "mjbench")."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and not parts[1].startswith("_") else "mjbench"


def _lazy_exports(path: Path):
    """(line, public name, "module:attribute") of each entry of the lazy-export tables in a file;
    a table that is not a dict literal of strings fails (the layering must be readable here)."""
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "lazy_exports":
            table = node.args[1] if len(node.args) > 1 else None
            assert isinstance(table, ast.Dict) and all(
                isinstance(part, ast.Constant) and isinstance(part.value, str) for part in table.keys + table.values
            ), f"{path}:{node.lineno}: the lazy-export table must be a dict literal of strings"
            for key, value in zip(table.keys, table.values):
                yield value.lineno, key.value, value.value


def _edges():
    modules = _modules()
    edges = []
    for module, path in modules.items():
        for line, target in _imports(path):
            if target in modules and target != module:
                edges.append((module, target, f"{path.relative_to(ROOT.parent)}:{line}"))
    return modules, edges


def test_every_package_is_in_one_layer():
    modules, _ = _modules(), None
    units = {_unit(m) for m in modules}
    listed = [unit for layer in LAYERS for unit in layer]
    assert len(listed) == len(set(listed))
    assert units == set(listed), f"not in LAYERS: {sorted(units - set(listed))}; gone: {sorted(set(listed) - units)}"


def test_imports_go_down_the_layers():
    _, edges = _edges()
    level = {unit: k for k, layer in enumerate(LAYERS) for unit in layer}
    upward = defaultdict(set)
    bad = []
    for module, target, where in edges:
        a, b = _unit(module), _unit(target)
        if a == b or level[b] < level[a]:
            continue
        if module in ALLOWED_UPWARD.get((a, b), ()):
            upward[(a, b)].add(module)
            continue
        bad.append(f"{where}: {module} ({a}, layer {level[a]}) imports {target} ({b}, layer {level[b]})")
    assert not bad, "imports against the layer order (docs/architecture.md):\n" + "\n".join(sorted(set(bad)))
    stale = {pair: modules - upward.get(pair, set()) for pair, modules in ALLOWED_UPWARD.items()}
    stale = {pair: modules for pair, modules in stale.items() if modules}
    assert not stale, f"ALLOWED_UPWARD lists imports that are gone (remove them): {stale}"


def test_lazy_exports_are_in_package_inits_and_name_modules_of_mjbench():
    """The rule for the deferred imports of the lazy-export tables: only a package's __init__ has
    one, each entry names an existing module of mjbench (any layer), and no allowance of
    ALLOWED_UPWARD is for an __init__ (nothing else in an __init__ imports upward)."""
    modules = _modules()
    tables = 0
    for module, path in modules.items():
        for line, name, target in _lazy_exports(path):
            tables += 1
            where = f"{path.relative_to(ROOT.parent)}:{line}"
            assert path.name == "__init__.py", f"{where}: lazy exports belong in a package __init__"
            target_module, _, attribute = target.partition(":")
            assert target_module in modules, f"{where}: {name} -> {target}: no such mjbench module"
            assert attribute.isidentifier(), f"{where}: {name} -> {target}: not 'module.path:attribute'"
    assert tables > 0
    inits = {m for m, p in modules.items() if p.name == "__init__.py"}
    assert not inits & set().union(*ALLOWED_UPWARD.values()), "an __init__ imports upward outside its lazy exports"


def test_no_module_imports_itself_in_a_circle():
    modules, edges = _edges()
    graph = defaultdict(set)
    for module, target, _ in edges:
        graph[module].add(target)
    index, low, stack, on, cycles = {}, {}, [], set(), []

    def visit(v):  # Tarjan's strongly connected components
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in graph[v]:
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            component = set()
            while True:
                w = stack.pop()
                on.discard(w)
                component.add(w)
                if w == v:
                    break
            if len(component) > 1:
                cycles.append(component)

    for module in sorted(modules):
        if module not in index:
            visit(module)
    assert [c for c in cycles if c not in ALLOWED_MODULE_CYCLES] == []


def test_only_public_mcap_names_are_used():
    """The run log uses mcap's public API only: no name-mangled attribute (``x._Writer__y``,
    mcap.writer.Writer's privates before issue 11), no ``mcap._...`` module."""
    mangled = re.compile(r"^_[A-Za-z]\w*__\w+")
    for module, path in _modules().items():
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if isinstance(node, ast.Attribute):
                assert not mangled.match(node.attr), f"{module}:{node.lineno} uses the mangled name {node.attr}"
        for line, target in _imports(path):
            if target.startswith("mcap."):
                assert not any(part.startswith("_") for part in target.split(".")[1:]), f"{module}:{line} {target}"


def _mentions_of_the_schema(path: Path):
    """(line, text) of every import of ``mjbench.scenario`` in a file, ``if TYPE_CHECKING:`` ones
    included, and every use of a ``Scenario`` name."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("mjbench.scenario"):
            yield node.lineno, f"from {node.module} import ..."
        elif isinstance(node, ast.Import) and any(a.name.startswith("mjbench.scenario") for a in node.names):
            yield node.lineno, "import mjbench.scenario..."
        elif isinstance(node, ast.Name) and node.id == "Scenario":
            yield node.lineno, "Scenario"
        elif isinstance(node, ast.Constant) and isinstance(node.value, str) and re.fullmatch(r"Scenario\b.*", node.value):
            yield node.lineno, repr(node.value)  # a string annotation


def test_the_platform_control_and_safety_layers_take_plain_parts_not_the_schema():
    """A scenario is resolved once (scenario/parts.py) into the parts these layers take: none of
    their modules imports the schema or names the Scenario type, even for annotations."""
    found = []
    for module, path in _modules().items():
        if _unit(module) in ("platform", "control", "safety"):
            found += [f"{path.relative_to(ROOT.parent)}:{line}: {text}" for line, text in _mentions_of_the_schema(path)]
    assert not found, "\n".join(found)
