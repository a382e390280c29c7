"""``mjbench model``: writes a reloadable MJCF; bad input exits 2 with one line and writes nothing."""

import subprocess
import sys

import mujoco
import numpy as np

from mjbench.platform.builder import build_plant
from mjbench.scenario import load_scenario
from mjbench.scenario.parts import plant_parts


def _run(*args, cwd):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *args], cwd=cwd, capture_output=True, text=True)


def test_model_writes_mjcf_that_reloads_bit_identical(tmp_path, repo_root):
    out = tmp_path / "plant.xml"
    result = _run("model", "scenarios/paper.yaml", "--out", str(out), cwd=repo_root)
    assert result.returncode == 0, result.stderr
    assert "agent1" in result.stdout and "design-model poles" in result.stdout
    reloaded = mujoco.MjModel.from_xml_path(str(out))
    plant = build_plant(plant_parts(load_scenario(f"{repo_root}/scenarios/paper.yaml")))
    a, b = plant.make_data(), mujoco.MjData(reloaded)
    mujoco.mj_resetDataKeyframe(reloaded, b, 0)
    rng = np.random.default_rng(0)
    for _ in range(300):
        u = rng.uniform(-3, 3, size=3)
        a.ctrl[:] = u
        b.ctrl[:] = u
        mujoco.mj_step(plant.model, a)
        mujoco.mj_step(reloaded, b)
    assert np.array_equal(a.qpos, b.qpos) and np.array_equal(a.act, b.act)


def test_nominal_model_has_no_friction_state_and_no_cable(tmp_path, repo_root):
    out = tmp_path / "nominal.xml"
    result = _run("model", "scenarios/paper.yaml", "--out", str(out), "--nominal", cwd=repo_root)
    assert result.returncode == 0, result.stderr
    model = mujoco.MjModel.from_xml_path(str(out))
    assert model.na == 0 and model.ntendon == 0


def test_bad_input_exits_2_with_one_line_and_writes_nothing(tmp_path, repo_root):
    out = tmp_path / "plant.xml"
    cases = [
        ("model", str(tmp_path / "missing.yaml"), "--out", str(out)),
        ("model", "scenarios/paper.yaml", "--out", str(out), "--set", "platform.carts.agent1.mass_kg=-1"),
        ("model", "scenarios/paper.yaml", "--out", str(out), "--set", "physics.timestep_s=0.003"),
        ("model", "scenarios/paper.yaml", "--out", str(out), "--set", "uncertainty.friction.coulomb_n=-0.1"),
    ]
    for args in cases:
        result = _run(*args, cwd=repo_root)
        assert result.returncode == 2, (args, result.stderr)
        assert "Traceback" not in result.stderr
        assert len(result.stderr.strip().splitlines()) == 1, result.stderr
        assert not out.exists()
    malformed = tmp_path / "bad.yaml"
    malformed.write_text("platform: {carts: [\n")
    result = _run("model", str(malformed), "--out", str(out), cwd=repo_root)
    assert result.returncode == 2 and "malformed YAML" in result.stderr and not out.exists()
