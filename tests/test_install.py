"""Installing and running mjbench anywhere (issue 13).

* the built-in scenarios, sweeps and suites are found by name from any folder, and a wheel
  carries them and the MJCF parts: a wheel is built (once per session), installed in a fresh
  virtual environment made by the running interpreter and in one made by the base interpreter
  (from a venv and from a system interpreter, issue 22), and ``mjbench run paper`` runs from a
  temporary folder, reading the wheel's own files;
* ``mjbench scenarios`` lists every shipped file with its description;
* an empty scenario file is refused (exit 2), not run with every default;
* without a C compiler the ``auto`` controller falls back to the reference one, and
  ``implementation: fast`` is refused in one line with exit 2.
"""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

from mjbench.cli import main
from mjbench.errors import MjbenchInputError
from mjbench.resources import builtin_scenarios, models_dir, resolve_input_path, scenarios_dir

REPO = Path(__file__).resolve().parents[1]


def _clean_environment() -> dict:
    """os.environ without PYTHONPATH: an interpreter sees only its own environment's packages."""
    return {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}


def _mjbench(args, cwd, env=None, python=sys.executable, timeout=300):
    environment = dict(_clean_environment(), **(env or {}))
    return subprocess.run([python, "-m", "mjbench.cli", *args], cwd=cwd, env=environment, capture_output=True,
                          text=True, timeout=timeout)


# --- built-in names ------------------------------------------------------------------------------

def test_a_checkout_reads_the_repositorys_own_folders():
    assert scenarios_dir() == REPO / "scenarios" and models_dir() == REPO / "models"


@pytest.mark.parametrize("argument, what, expected", [
    ("paper", "scenario", "paper.yaml"),
    ("paper.yaml", "scenario", "paper.yaml"),
    ("scenarios/paper.yaml", "scenario", "paper.yaml"),
    ("adverse/link_cut", "scenario", "adverse/link_cut.yaml"),
    ("thesis_fig37_driver5", "network scenario", "network/thesis_fig37_driver5.yaml"),
    ("network/thesis_fig37_driver5", "network scenario", "network/thesis_fig37_driver5.yaml"),
    ("friction", "sweep", "sweeps/friction.yaml"),
    ("sweeps/friction", "sweep", "sweeps/friction.yaml"),
    ("thesis", "suite", "suites/thesis.yaml"),
])
def test_built_in_names_resolve_from_any_folder(argument, what, expected, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert resolve_input_path(argument, what=what) == REPO / "scenarios" / expected


def test_a_file_that_exists_wins_over_a_built_in_name(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "paper.yaml").write_text("name: mine\n")
    assert resolve_input_path("paper.yaml") == Path("paper.yaml")


def test_an_unknown_name_says_so_and_suggests_the_closest(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    with pytest.raises(MjbenchInputError, match=r"no built-in scenario has that name.*mjbench scenarios.*did you mean paper"):
        resolve_input_path("papper")


def test_run_by_name_from_another_folder(tmp_path):
    result = _mjbench(["run", "paper", "--set", "duration=11", "--out", "out"], cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    metrics = json.loads((tmp_path / "out" / "metrics.json").read_text())
    assert set(metrics["agents"]) == {"agent1", "agent2", "agent3"}


def test_an_unknown_name_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    result = _mjbench(["run", "no_such_scenario", "--out", "out"], cwd=tmp_path)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines() == [result.stderr.strip()]
    assert "no_such_scenario: scenario file not found" in result.stderr and "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


# --- mjbench scenarios -----------------------------------------------------------------------------

def test_scenarios_lists_every_shipped_file_with_a_description(capsys):
    shipped = sorted(p.relative_to(REPO / "scenarios").with_suffix("").as_posix() for p in (REPO / "scenarios").rglob("*.yaml"))
    assert main(["scenarios"]) == 0
    rows = capsys.readouterr().out.splitlines()[1:]
    listed = [row.split()[0] for row in rows]
    assert listed == shipped
    for built_in in builtin_scenarios():
        assert built_in.description, f"{built_in.name} has no description: line"
    kinds = {b.name: b.kind for b in builtin_scenarios()}
    assert kinds["paper"] == "scenario" and kinds["sweeps/friction"] == "sweep" and kinds["suites/thesis"] == "suite"
    assert kinds["network/ring_nonunique_path"] == "network scenario"


def test_scenarios_kind_filter_and_show(capsys):
    assert main(["scenarios", "--kind", "sweep"]) == 0
    rows = capsys.readouterr().out.splitlines()[1:]
    assert rows and all(row.startswith("sweeps/") for row in rows)
    assert main(["scenarios", "adverse/link_cut"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[0] == f"# {REPO / 'scenarios' / 'adverse' / 'link_cut.yaml'}"
    assert out.split("\n", 1)[1] == (REPO / "scenarios" / "adverse" / "link_cut.yaml").read_text()


def test_every_built_in_loads_by_name_with_its_loader():
    from mjbench.network.loader import load_network_scenario
    from mjbench.scenario import load_scenario
    from types import SimpleNamespace

    from mjbench.laws.tuned import read_tuned
    from mjbench.suite.plan import read_suite
    from mjbench.sweep.plan import read_sweep

    loaders = {"scenario": load_scenario, "network scenario": load_network_scenario,
               "sweep": lambda name: read_sweep(resolve_input_path(name, what="sweep")),
               "suite": read_suite,
               "tuned settings": lambda name: SimpleNamespace(name=read_tuned(resolve_input_path(name))["law"])}
    for built_in in builtin_scenarios():
        loaded = loaders[built_in.kind](built_in.name)
        assert loaded.name, built_in.name


# --- empty input ---------------------------------------------------------------------------------

@pytest.mark.parametrize("text", ["", "\n\n", "# only a comment\n"])
def test_an_empty_scenario_file_is_refused(text, tmp_path, capsys):
    path = tmp_path / "empty.yaml"
    path.write_text(text)
    code = main(["run", str(path), "--out", str(tmp_path / "out")])
    err = capsys.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1
    assert "the file is empty" in err and str(path) in err
    assert not (tmp_path / "out").exists()


def test_an_empty_mapping_still_means_every_default(tmp_path):
    from mjbench.scenario import load_scenario

    path = tmp_path / "defaults.yaml"
    path.write_text("{}\n")
    assert load_scenario(path).duration > 0


# --- no C compiler -------------------------------------------------------------------------------

NO_COMPILER = {"CC": "no-such-cc", "MJBENCH_FAST_REBUILD": "1"}


def test_without_a_compiler_auto_falls_back_to_the_reference_controller(tmp_path):
    env = dict(NO_COMPILER, MJBENCH_CACHE_DIR=str(tmp_path / "cache"))
    result = _mjbench(["run", "paper", "--set", "duration=11", "--out", "out"], cwd=tmp_path, env=env)
    assert result.returncode == 0, result.stderr
    assert "the compiled controller is not available, using the reference one" in result.stderr
    assert "no C compiler found" in result.stderr
    assert (tmp_path / "out" / "metrics.json").is_file()


def test_without_a_compiler_implementation_fast_is_refused_in_one_line(tmp_path):
    env = dict(NO_COMPILER, MJBENCH_CACHE_DIR=str(tmp_path / "cache"))
    result = _mjbench(["run", "paper", "--set", "duration=11", "--set", "controller.implementation=fast",
                       "--out", "out"], cwd=tmp_path, env=env)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in result.stderr
    assert "controller.implementation: fast is not available" in lines[0] and "no C compiler found" in lines[0]
    assert not (tmp_path / "out").exists()


def test_without_a_compiler_the_fast_tests_skip_and_say_why(tmp_path):
    """The collection that errored with pytest 9 (importorskip does not skip FastPathUnavailable)."""
    env = dict(os.environ, **NO_COMPILER, MJBENCH_CACHE_DIR=str(tmp_path / "cache"))
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-rs", "-p", "no:cacheprovider",
                             str(REPO / "tests" / "test_sensors.py"), str(REPO / "tests" / "test_fast_faults.py")],
                            cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stdout[-2000:]
    summary = result.stdout.strip().splitlines()[-1]
    assert "passed" in summary and "skipped" in summary and "error" not in summary, summary
    skips = [line for line in result.stdout.splitlines() if line.startswith("SKIPPED")]
    assert skips and all("needs a C compiler: no C compiler found" in line for line in skips), skips
    assert any("test_fast_faults" in line or "fast_path.py" in line for line in skips)


# --- a wheel, installed elsewhere ----------------------------------------------------------------
#
# Installed from a virtual environment (the usual case) and from a system interpreter: the
# wheel's environment is made by the running interpreter ("running": a venv made with
# --system-site-packages sees the *base* interpreter's packages, so a .pth adds the running
# environment's site folders) and by the base interpreter itself ("base": it sees the base's
# packages, the system-interpreter case). The wheel is built once per test session.

_ABOUT = ("import json, sys, sysconfig; paths = sysconfig.get_paths(); print(json.dumps({'venv': sys.prefix != sys.base_prefix, "
          "'site': list(dict.fromkeys((paths['purelib'], paths['platlib'])))}))")
_FOUND = "import json, mujoco, numpy; print(json.dumps({'mujoco': mujoco.__file__, 'numpy': numpy.__file__}))"


def _json_of(python, code: str) -> dict:
    result = subprocess.run([str(python), "-c", code], capture_output=True, text=True, timeout=120,
                            env=_clean_environment())
    assert result.returncode == 0, f"{python}: {result.stderr[-2000:]}"
    return json.loads(result.stdout.strip().splitlines()[-1])


@pytest.fixture(scope="session")
def built_wheel(tmp_path_factory) -> Path:
    """The wheel of this checkout, built once per test session (once for all xdist workers)."""
    import fcntl

    shared = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        shared = shared.parent  # the workers' common folder of this session
    dist = shared / "mjbench-wheel"
    with open(shared / "mjbench-wheel.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if not list(dist.glob("mjbench-*.whl")):
            build = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist), str(REPO)],
                                   capture_output=True, text=True, timeout=600, env=_clean_environment())
            assert build.returncode == 0, build.stderr[-3000:]
    return next(dist.glob("mjbench-*.whl"))


def _outer_interpreter(way: str) -> str:
    """The interpreter that makes the wheel's environment, or a skip saying why this way cannot
    be tried on this machine."""
    if way == "running":
        return sys.executable
    if sys.prefix == sys.base_prefix:
        pytest.skip("pytest runs from the base interpreter itself (no virtual environment): "
                    "the 'running' way is that case")
    base = getattr(sys, "_base_executable", "")
    if not base or not Path(base).is_file():
        pytest.skip(f"no separate base interpreter to try (sys._base_executable = {base!r})")
    import tomllib

    requirements = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["dependencies"]
    names = [re.match(r"[A-Za-z0-9_.-]+", r).group(0) for r in requirements]
    probe = subprocess.run([base, "-c", "import importlib.metadata as m, sys\nimport mujoco, numpy\n"
                            "missing = []\nfor name in sys.argv[1:]:\n    try:\n        m.version(name)\n"
                            "    except m.PackageNotFoundError:\n        missing.append(name)\nprint(' '.join(missing))",
                            *names], capture_output=True, text=True, timeout=120, env=_clean_environment())
    if probe.returncode != 0 or probe.stdout.strip():
        why = probe.stdout.strip() or probe.stderr.strip().splitlines()[-1]
        pytest.skip(f"the base interpreter {base} lacks what the wheel needs: {why}")
    return base


def _environment_for_the_wheel(outer: str, folder: Path) -> Path:
    """A fresh virtual environment made by ``outer`` that sees ``outer``'s packages; its python."""
    made = subprocess.run([outer, "-m", "venv", "--system-site-packages", "--without-pip", str(folder)],
                          capture_output=True, text=True, timeout=300, env=_clean_environment())
    assert made.returncode == 0, made.stderr[-3000:]
    python = folder / "bin" / "python"
    about = _json_of(outer, _ABOUT)
    if about["venv"]:
        # outer is a virtual environment: --system-site-packages sees the base interpreter's
        # packages, not outer's, so a .pth file adds outer's site folders after the new one's
        # own (outer's .pth files, the editable install of mjbench among them, are not read there)
        inner = _json_of(python, _ABOUT)["site"][0]
        (Path(inner) / "_outer_environment.pth").write_text("\n".join(about["site"]) + "\n")
    return python


@pytest.fixture(scope="module", params=["running", "base"], ids=["from-the-running-interpreter", "from-the-base-interpreter"])
def installed_wheel(request, built_wheel, tmp_path_factory):
    """The wheel installed (without its dependencies, which the outer interpreter has) into a
    fresh virtual environment made by the running or the base interpreter; (python, folder, outer)."""
    outer = _outer_interpreter(request.param)
    where = tmp_path_factory.mktemp(f"wheel-{request.param}")
    python = _environment_for_the_wheel(outer, where / "venv")
    # without PYTHONPATH: pip must see the new environment's packages only (with the checkout on
    # PYTHONPATH it took mjbench for installed and the checkout's copy ran)
    install = subprocess.run([sys.executable, "-m", "pip", "--python", str(python), "install", "-q", "--no-deps",
                              "--no-index", str(built_wheel)], capture_output=True, text=True, timeout=300,
                             env=_clean_environment())
    if install.returncode != 0 and "no such option: --python" in install.stderr:  # pip < 22.3
        pytest.skip("this pip cannot install into another environment (pip >= 22.3 needed)")
    assert install.returncode == 0, install.stderr[-3000:]
    return python, where, outer


def test_the_wheel_runs_a_built_in_scenario_from_a_temporary_folder(installed_wheel, tmp_path, request):
    python, where, outer = installed_wheel
    outer_is_a_venv = _json_of(outer, _ABOUT)["venv"]
    if request.node.callspec.params["installed_wheel"] == "base":
        assert not outer_is_a_venv, f"the base way's environment must be made outside any venv, not by {outer}"
    added = Path(_json_of(python, _ABOUT)["site"][0]) / "_outer_environment.pth"
    assert added.is_file() == outer_is_a_venv
    assert _json_of(python, _FOUND) == _json_of(outer, _FOUND), "the wheel's environment must see the outer packages"
    found = subprocess.run([str(python), "-c", "import mjbench, mjbench.resources as r; print(mjbench.__file__); "
                            "print(r.models_dir()); print(r.scenarios_dir())"], cwd=tmp_path, capture_output=True, text=True,
                           env=_clean_environment())
    assert found.returncode == 0, found.stderr[-3000:]
    package, models, scenarios = found.stdout.split()
    site = Path(package).parent
    assert (where / "venv") in Path(package).parents, f"the wheel's copy must run, not {package}"
    assert Path(models) == site / "_data" / "models" and Path(scenarios) == site / "_data" / "scenarios"
    result = _mjbench(["run", "paper", "--set", "duration=11", "--out", "out"], cwd=tmp_path, python=str(python))
    assert result.returncode == 0, result.stderr[-3000:]
    assert json.loads((tmp_path / "out" / "metrics.json").read_text())["agents"]["agent1"]["rms_reference_error_m"] >= 0
    listing = _mjbench(["scenarios"], cwd=tmp_path, python=str(python))
    assert listing.returncode == 0 and "adverse/link_cut" in listing.stdout and "suites/thesis" in listing.stdout


def test_the_wheel_carries_every_model_and_scenario(built_wheel):
    import zipfile

    names = set(zipfile.ZipFile(built_wheel).namelist())
    for folder in ("models", "scenarios"):
        for path in (REPO / folder).rglob("*"):
            if path.is_file() and "__pycache__" not in path.parts:
                assert f"mjbench/_data/{path.relative_to(REPO).as_posix()}" in names
    assert "mjbench/fast/kernel.c" in names
    assert "mjbench/laws/data/learned_policy.npz" in names  # the learned law's shipped weights
    assert "mjbench/_exports.py" in names  # the lazy-export idiom every package __init__ uses


def test_a_resolved_copy_stands_alone_and_is_the_same_scenario(tmp_path, capsys):
    from mjbench.scenario import load_scenario

    assert main(["scenarios", "adverse/link_cut", "--resolved"]) == 0
    copy = tmp_path / "elsewhere" / "mine.yaml"
    copy.parent.mkdir()
    copy.write_text(capsys.readouterr().out)
    assert "\nbase:" not in copy.read_text()
    assert load_scenario(copy) == load_scenario("adverse/link_cut")


def test_version_names_mjbench_and_the_installed_mujoco(capsys):
    import mujoco

    import mjbench

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.startswith(f"mjbench {mjbench.__version__} (MuJoCo {mujoco.__version__},")


def test_ci_runs_exactly_the_readme_test_command():
    readme = (REPO / "README.md").read_text()
    block = readme.split("```bash", 1)[1].split("```", 1)[0]
    command = [line for line in block.splitlines() if "pytest" in line]
    assert len(command) == 1
    ci = [line for line in (REPO / ".ci" / "run").read_text().splitlines() if line and not line.startswith(("#", "set ", "cd "))]
    assert ci == command


def test_no_test_uses_importorskip_on_the_fast_path():
    """pytest.importorskip does not skip FastPathUnavailable (pytest 9 warns, 9.1 errors):
    every test reaches the compiled controller through tests/fast_path.py."""
    offenders = [p.name for p in (REPO / "tests").glob("test_*.py")
                 if p.name != "test_install.py" and 'importorskip("mjbench.fast' in p.read_text()]
    assert offenders == []


def test_the_all_extra_is_every_user_extra():
    """pip install 'mjbench[all]' gets what calibrate, envs, ray, tune, train and parquet each ask for."""
    import tomllib

    extras = tomllib.loads((REPO / "pyproject.toml").read_text())["project"]["optional-dependencies"]
    users = {name: set(reqs) for name, reqs in extras.items() if name not in ("all", "test")}
    assert set(users) == {"calibrate", "envs", "ray", "tune", "train", "parquet"}
    assert set(extras["all"]) == set().union(*users.values())
