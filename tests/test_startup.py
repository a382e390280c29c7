"""Start-up: what the CLI imports, never how long it takes (timed tests are forbidden here).

* Building the parser and printing any ``--help`` loads none of the heavy libraries: each
  check runs in a fresh interpreter and prints the heavy modules it finds in ``sys.modules``.
* ``mjbench run`` reaches its first physics step without the libraries only needed after it
  (figures, video, progress bars when stderr is no terminal, Ray, dm_control).
* Run as the ``mjbench`` process, ``run`` and ``model`` load MuJoCo without its GLFW context
  and leave ``MUJOCO_GL`` as they found it; called from Python, ``main`` changes nothing.
* The light ``mjbench bench`` parser (:mod:`mjbench.bench_cli`) is the one of
  :mod:`mjbench.bench`.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]

# none of these may be loaded to build the parsers or print a help text
HEAVY = ("mujoco", "numpy", "scipy", "matplotlib", "pydantic", "mcap", "yaml", "ray",
         "tqdm", "imageio", "dm_control", "av", "PIL", "pandas", "pyarrow", "zstandard")
# loaded by nothing that ``mjbench run`` does before its first step (stderr is no terminal)
NOT_BEFORE_FIRST_STEP = ("matplotlib", "tqdm", "ray", "imageio", "dm_control", "av", "PIL", "pandas", "pyarrow",
                         "mjbench.io.figures", "mjbench.io.video", "mjbench.io.replay", "mjbench.bench",
                         "mjbench.sweep.plan", "mjbench.sweep.run", "mjbench.suite.plan", "mjbench.network.run")

_HELP = """
import contextlib, io, json, sys
from mjbench.cli import main
with contextlib.redirect_stdout(io.StringIO()) as text:
    try:
        main(json.loads(sys.argv[1]))
    except SystemExit as end:
        code = end.code
    else:
        code = None
heavy = sorted(m for m in json.loads(sys.argv[2]) if m in sys.modules)
print(json.dumps({"code": code, "heavy": heavy, "help": text.getvalue()}))
"""


def _python(code: str, *args: str, env: dict | None = None) -> dict:
    result = subprocess.run([sys.executable, "-c", code, *args], cwd=REPO, capture_output=True, text=True,
                            env=env, timeout=600)
    assert result.returncode == 0, result.stderr
    return json.loads(result.stdout.strip().splitlines()[-1])


def _commands() -> list[str]:
    from mjbench.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return sorted(sub.choices)


COMMANDS = _commands()


def test_every_command_is_checked():
    assert {"model", "design", "run", "compare", "replay", "render", "laws", "suite", "network", "sweep",
            "bench"} <= set(COMMANDS)


@pytest.mark.parametrize("argv", [["--help"]] + [[c, "--help"] for c in COMMANDS], ids=lambda a: " ".join(a))
def test_help_loads_no_heavy_module(argv):
    report = _python(_HELP, json.dumps(argv), json.dumps(HEAVY))
    assert report["code"] == 0
    assert "usage: mjbench" in report["help"]
    assert report["heavy"] == [], f"mjbench {' '.join(argv)} imported {report['heavy']}"


def test_sweep_module_help_loads_no_heavy_module():
    code = ("import contextlib, io, json, sys\nfrom mjbench.sweep.cli import main\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n    try:\n        main(['--help'])\n"
            "    except SystemExit:\n        pass\n"
            "print(json.dumps({'heavy': sorted(m for m in json.loads(sys.argv[1]) if m in sys.modules)}))")
    assert _python(code, json.dumps(HEAVY))["heavy"] == []


def test_sweep_package_names_still_import():
    import mjbench.sweep as sweep
    from mjbench.sweep.plan import load_plan
    from mjbench.sweep.run import run_sweep

    assert sweep.load_plan is load_plan and sweep.run_sweep is run_sweep
    assert set(sweep.__all__) <= set(dir(sweep))
    with pytest.raises(AttributeError):
        sweep.no_such_name


_FIRST_STEP = """
import json, os, sys
import mujoco
step = mujoco.mj_step

def first_step(*args, **kwargs):
    print(json.dumps({"loaded": sorted(m for m in json.loads(sys.argv[1]) if m in sys.modules)}), flush=True)
    os._exit(0)

mujoco.mj_step = first_step
from mjbench.stepping.core import RunCore
RunCore._native_periods = first_step  # the kernel's stepping loop (mjb_step_watched)
from mjbench.cli import main
main(json.loads(sys.argv[2]))
print("no physics step was taken", file=sys.stderr)
sys.exit(1)
"""


def test_run_reaches_its_first_step_without_what_it_needs_later(tmp_path):
    argv = ["run", "scenarios/paper.yaml", "--set", "duration=0.01", "--set", "analysis.window_start_s=0",
            "--out", str(tmp_path / "run")]
    report = _python(_FIRST_STEP, json.dumps(NOT_BEFORE_FIRST_STEP), json.dumps(argv))
    assert report["loaded"] == [], f"loaded before the first physics step: {report['loaded']}"


_AS_COMMAND = """
import json, os, sys
sys.argv = ["mjbench"] + json.loads(sys.argv[1])
from mjbench.cli import main
code = main() if sys.argv[1:2] != ["--from-python"] else main(sys.argv[2:])
import mujoco
print(json.dumps({"code": code, "glfw": "glfw" in sys.modules, "gl_context": getattr(mujoco, "GLContext", None) is not None,
                  "MUJOCO_GL": os.environ.get("MUJOCO_GL")}))
"""


def _without_mujoco_gl() -> dict:
    return {k: v for k, v in os.environ.items() if k != "MUJOCO_GL"}


def test_the_mjbench_process_loads_mujoco_without_gl(tmp_path):
    report = _python(_AS_COMMAND, json.dumps(["model", "scenarios/paper.yaml", "--out", str(tmp_path / "p.xml")]),
                     env=_without_mujoco_gl())
    assert report == {"code": 0, "glfw": False, "gl_context": False, "MUJOCO_GL": None}


def test_main_called_from_python_leaves_mujoco_gl_alone(tmp_path):
    argv = ["--from-python", "model", "scenarios/paper.yaml", "--out", str(tmp_path / "p.xml")]
    report = _python(_AS_COMMAND, json.dumps(argv), env=_without_mujoco_gl())
    assert report["code"] == 0 and report["gl_context"] and report["MUJOCO_GL"] is None
    report = _python(_AS_COMMAND, json.dumps(argv[1:]), env=dict(_without_mujoco_gl(), MUJOCO_GL="egl"))
    assert report["code"] == 0 and report["MUJOCO_GL"] == "egl" and not report["glfw"]


def _bench_parser(register) -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="mjbench")
    register(parser.add_subparsers(dest="command"))
    return parser


@pytest.mark.parametrize("argv", [["--steps", "0"], ["--carts", "1,x"], ["--graph", "foo"], ["--repeat", "abc"]])
def test_the_bench_parser_refuses_bad_options_in_one_line(argv, capsys):
    """One parser (mjbench.bench_cli) serves ``mjbench bench`` and ``python -m mjbench.bench``."""
    from mjbench import bench, bench_cli

    with pytest.raises(SystemExit) as end:
        _bench_parser(bench.register_bench_command).parse_args(["bench", *argv])
    assert end.value.code == 2
    assert "error:" in capsys.readouterr().err.strip().splitlines()[-1]
    parsed = vars(_bench_parser(bench_cli.register_bench_command).parse_args(["bench"]))
    assert parsed["handler"] is bench_cli.command_bench and parsed["pipeline"] is False
    assert vars(_bench_parser(bench.register_bench_command).parse_args(["bench"]))["handler"] is bench.command_bench
