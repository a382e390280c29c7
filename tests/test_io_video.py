"""Off-screen MP4 clips from a run log: frame count, size, motion where the carts are.

Tests that need an OpenGL context probe for one (MUJOCO_GL=egl, then osmesa, each in a
subprocess) and skip, saying why, when there is none.
"""

from __future__ import annotations

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from mjbench.io import video
from mjbench.io.video import RenderUnavailable, decode_frames

REPO = Path(__file__).resolve().parents[1]
MOVING = ["--set", "duration=4", "--set", "analysis.window_start_s=1", "--set", "leader.command.start_s=0.5",
          "--set", "leader.command.amplitude_m=0.3"]
CART_RGB = np.array([31, 89, 178])  # models/cart.xml material "cart" (0.12 0.35 0.70)


def _cli(*args, **kw):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *args], cwd=REPO, capture_output=True, text=True, **kw)


@pytest.fixture(scope="module")
def gl_backend():
    try:
        return video.probe_gl_backend()
    except RenderUnavailable as error:
        pytest.skip(f"no off-screen OpenGL here: {error}")


@pytest.fixture(scope="module")
def moving_run(tmp_path_factory, gl_backend):
    """A 4 s run whose leader steps by 30 cm at 0.5 s, with the default clip of ``run --video`` (5 fps, small)."""
    out = tmp_path_factory.mktemp("video") / "run"
    result = _cli("run", "scenarios/paper.yaml", "--out", str(out), *MOVING, "--video", "--fps", "5", "--size", "160x120")
    assert result.returncode == 0, result.stderr
    return out, result.stdout


def _cart_pixels(frame: np.ndarray) -> np.ndarray:
    distance = np.abs(frame.astype(int) - CART_RGB).sum(axis=2)
    return distance < 60


def test_render_gives_duration_times_fps_frames_that_move_where_the_carts_move(moving_run, tmp_path):
    run_dir, _ = moving_run
    clip = tmp_path / "clip.mp4"
    result = _cli("render", str(run_dir), "--start", "0.5", "--end", "3.5", "--out", str(clip), "--fps", "10", "--size", "320x240")
    assert result.returncode == 0, result.stderr
    assert "30 frames" in result.stdout and "ms per frame" in result.stdout
    frames, rate = decode_frames(clip)
    assert len(frames) == round((3.5 - 0.5) * 10) and rate == pytest.approx(10.0)
    assert frames[0].shape == (240, 320, 3)
    first, last = frames[0], frames[-1]
    # the carts are on screen, and after the leader's +30 cm step they are further right
    carts_first, carts_last = _cart_pixels(first), _cart_pixels(last)
    assert carts_first.sum() > 200 and carts_last.sum() > 200
    assert np.nonzero(carts_last)[1].mean() > np.nonzero(carts_first)[1].mean() + 3.0
    # the picture changes where the carts are (rows holding cart pixels) ...
    rows = np.nonzero(carts_first.any(axis=1) | carts_last.any(axis=1))[0]
    changed = np.abs(first.astype(int) - last.astype(int)).sum(axis=2) > 60
    assert changed[rows.min() : rows.max() + 1].sum() > 50
    # ... and not in the floor to the right of the track, where nothing moves
    assert changed[int(0.80 * 240) :, int(0.92 * 320) :].sum() <= 5
    # consecutive frames differ while the carts move
    assert sum(not np.array_equal(a, b) for a, b in zip(frames[:-1], frames[1:])) >= len(frames) - 2


def test_run_video_writes_the_default_clip(moving_run):
    run_dir, stdout = moving_run
    match = re.search(r"clip\.mp4: (\d+) frames, t = ([0-9.]+) \.\. ([0-9.]+) s at 5 fps, 160x120", stdout)
    assert match, stdout
    count, start, end = int(match.group(1)), float(match.group(2)), float(match.group(3))
    assert start == 0.0 and count == round((end - start) * 5)  # command starts at 0.5 s: the clip from 0
    frames, rate = decode_frames(run_dir / "clip.mp4")
    assert len(frames) == count and frames[0].shape == (120, 160, 3) and rate == pytest.approx(5.0)


def test_bad_render_options_exit_2(moving_run):
    run_dir, _ = moving_run
    for args, text in [
        (["--size", "321x240"], "even"),
        (["--start", "50"], "the log covers"),
        (["--start", "2", "--end", "1"], "must be after"),
        (["--out", str(run_dir / "clip.avi")], ".mp4"),
    ]:
        result = _cli("render", str(run_dir), *args)
        assert result.returncode == 2 and text in result.stderr and "Traceback" not in result.stderr, (args, result.stderr)


def test_without_gl_the_message_says_what_to_install(monkeypatch):
    monkeypatch.setattr(video, "probe_backend", lambda backend, timeout_s=60.0: (False, f"{backend} failed"))
    with pytest.raises(RenderUnavailable) as error:
        video.probe_gl_backend()
    message = str(error.value)
    assert "libegl1" in message and "libosmesa6" in message and "egl failed" in message and "osmesa failed" in message
