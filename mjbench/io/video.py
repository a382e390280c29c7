"""Off-screen MP4 clips from a run log: the logged MuJoCo states, never a re-simulation.

* GL: MuJoCo picks its OpenGL backend from ``MUJOCO_GL`` when ``mujoco`` is first imported,
  so :func:`probe_gl_backend` tries ``egl`` then ``osmesa`` each in a fresh subprocess (one
  tiny off-screen render). The clip is rendered in this process when ``mujoco`` is not yet
  imported (``MUJOCO_GL`` is then set here) or was imported with the working backend;
  otherwise in a subprocess (``python -m mjbench.io.video``) with ``MUJOCO_GL`` set.
  When neither works, :class:`RenderUnavailable` says what to install.
* Frames: frame k shows the logged state nearest to t_k = start + k / fps, k = 0 .. n - 1,
  n = round((end - start) fps); a free camera frames the whole track (both stops, the
  tallest pendulum); green markers show where the leader asks each cart to be (start + y0);
  an overlay gives the time, the leader's y0 and c, and whether adaptation is on.
* Encoding: H.264 (libx264, yuv420p) through PyAV, which ships its own FFmpeg libraries.
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjbench.errors import MjbenchInputError

BACKENDS = ("egl", "osmesa")
DEFAULT_FPS = 30
DEFAULT_SIZE = (640, 480)
INSTALL_HINT = (
    "no off-screen OpenGL for MuJoCo: neither MUJOCO_GL=egl nor MUJOCO_GL=osmesa works here. "
    "Install EGL with Mesa (Debian/Ubuntu: apt-get install libegl1 libgl1-mesa-dri; GPU drivers also provide EGL) "
    "or OSMesa (apt-get install libosmesa6), then try again"
)

_PROBE = """
import mujoco
model = mujoco.MjModel.from_xml_string('<mujoco><worldbody><geom size="0.1"/></worldbody></mujoco>')
renderer = mujoco.Renderer(model, 16, 16)
renderer.update_scene(mujoco.MjData(model))
assert renderer.render().shape == (16, 16, 3)
renderer.close()
print("ok")
"""


class RenderUnavailable(RuntimeError):
    """No OpenGL backend for off-screen rendering; the message says what to install."""


_probe_cache: dict[str, tuple[bool, str]] = {}


def probe_backend(backend: str, timeout_s: float = 60.0) -> tuple[bool, str]:
    """(works, why not) for one ``MUJOCO_GL`` backend, tried in a fresh subprocess."""
    if backend not in _probe_cache:
        env = dict(os.environ, MUJOCO_GL=backend)
        if backend == "osmesa":
            env.setdefault("PYOPENGL_PLATFORM", "osmesa")
        elif backend == "egl":
            env.setdefault("PYOPENGL_PLATFORM", "egl")
        try:
            result = subprocess.run([sys.executable, "-c", _PROBE], env=env, capture_output=True, text=True, timeout=timeout_s)
            ok = result.returncode == 0 and "ok" in result.stdout
            lines = (result.stderr or result.stdout).strip().splitlines()
            _probe_cache[backend] = (ok, "" if ok else (lines[-1] if lines else f"exit code {result.returncode}"))
        except (OSError, subprocess.TimeoutExpired) as error:
            _probe_cache[backend] = (False, f"{type(error).__name__}: {error}")
    return _probe_cache[backend]


def probe_gl_backend() -> str:
    """The first of ``MUJOCO_GL`` (if set to egl/osmesa), egl, osmesa that renders; else RenderUnavailable."""
    requested = os.environ.get("MUJOCO_GL", "").strip().lower()
    order = ([requested] if requested in BACKENDS else []) + [b for b in BACKENDS if b != requested]
    reasons = []
    for backend in order:
        ok, why = probe_backend(backend)
        if ok:
            return backend
        reasons.append(f"{backend}: {why}")
    raise RenderUnavailable(INSTALL_HINT + " (" + "; ".join(reasons) + ")")


def _imported_backend() -> str | None:
    """The backend ``mujoco`` was imported with in this process, or None if not imported."""
    mujoco = sys.modules.get("mujoco")
    if mujoco is None:
        return None
    module = getattr(getattr(mujoco, "GLContext", None), "__module__", "") or ""
    return module.rsplit(".", 1)[-1] or "none"


@dataclass(frozen=True)
class ClipInfo:
    path: Path
    frames: int
    fps: int
    size: tuple[int, int]
    start_s: float
    end_s: float
    backend: str
    ms_per_frame: float


def parse_size(text: str) -> tuple[int, int]:
    try:
        width, height = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise MjbenchInputError(f"--size {text!r}: give WIDTHxHEIGHT, e.g. 640x480") from None
    if width < 16 or height < 16 or width > 3840 or height > 2160 or width % 2 or height % 2:
        raise MjbenchInputError(f"--size {text}: width and height must be even, 16..3840 x 16..2160 (H.264 yuv420p)")
    return width, height


def clip_window(log, start: float | None, end: float | None, fps: int) -> tuple[float, float, int]:
    """(start, end, frames) inside the logged time range."""
    t = log.states.time_s
    if t.size < 1:
        raise MjbenchInputError(f"{log.path}: the log holds no plant states to render")
    first, last = float(t[0]), float(t[-1])
    start = first if start is None else float(start)
    end = min(last, start + 10.0) if end is None else float(end)
    if not (first - 1e-9 <= start < last):
        raise MjbenchInputError(f"--start {start:g}: the log covers t = {first:g} .. {last:g} s")
    if end <= start:
        raise MjbenchInputError(f"--end {end:g}: must be after --start {start:g}")
    period = float(log.metadata.get("record_period_s", "0.01"))
    if end > last + period + 1e-9:
        end = last  # a clip cannot go past the last logged state
    if fps < 1 or fps > 240:
        raise MjbenchInputError(f"--fps {fps}: give 1..240")
    frames = int(round((end - start) * fps))
    if frames < 1:
        raise MjbenchInputError(f"--start {start:g} --end {end:g} at {fps} fps gives no frame")
    return start, end, frames


def default_window(scenario, end_time_s: float) -> tuple[float, float]:
    """The ``run --video`` clip: from 1 s before the leader's first command change, 10 s long."""
    command_start = float(scenario.leader.command.start_s)
    start = max(0.0, command_start - 1.0) if command_start < end_time_s - 1.0 else 0.0
    return start, min(end_time_s, start + 10.0)


def render_clip(source, out, *, start=None, end=None, fps: int = DEFAULT_FPS, size=DEFAULT_SIZE) -> ClipInfo:
    """Render ``source`` (a run folder or its run.mcap) to the MP4 ``out``; see the module docstring."""
    from mjbench.io.replay import read_log

    out = Path(out)
    if out.suffix.lower() != ".mp4":
        raise MjbenchInputError(f"--out {out}: give a file name ending in .mp4")
    log = read_log(source)
    window = clip_window(log, start, end, fps)
    backend = probe_gl_backend()
    imported = _imported_backend()
    if imported is None:
        os.environ["MUJOCO_GL"] = backend
        if backend == "osmesa":
            os.environ.setdefault("PYOPENGL_PLATFORM", "osmesa")
        imported = backend
    if imported == backend:
        return _render(log, out, window, fps, tuple(size), backend)
    # mujoco already runs with another (unusable here) GL backend: render in a fresh process
    env = dict(os.environ, MUJOCO_GL=backend)
    command = [
        sys.executable, "-m", "mjbench.io.video", str(log.path), str(out),
        "--start", repr(window[0]), "--end", repr(window[1]), "--fps", str(fps), "--size", f"{size[0]}x{size[1]}",
    ]
    result = subprocess.run(command, env=env, capture_output=True, text=True)
    if result.returncode != 0:
        raise RuntimeError(f"rendering in a subprocess failed: {result.stderr.strip()[-2000:]}")
    info = json.loads(result.stdout.strip().splitlines()[-1])
    return ClipInfo(Path(info["path"]), info["frames"], info["fps"], tuple(info["size"]), info["start_s"], info["end_s"],
                    info["backend"], info["ms_per_frame"])


def _font(size: int):
    from PIL import ImageFont

    try:
        import matplotlib

        path = Path(matplotlib.get_data_path()) / "fonts" / "ttf" / "DejaVuSansMono.ttf"
        return ImageFont.truetype(str(path), size)
    except Exception:
        try:
            return ImageFont.load_default(size=size)
        except TypeError:
            return ImageFont.load_default()


class _Overlay:
    def __init__(self, width: int, height: int, scenario_name: str):
        from PIL import Image, ImageDraw

        self._image, self._draw = Image, ImageDraw
        self.size = max(12, height // 24)
        self.font = _font(self.size)
        self.small = _font(max(10, int(self.size * 0.75)))
        self.name = scenario_name

    def apply(self, frame: np.ndarray, t: float, y0: float, c: float, on: bool) -> np.ndarray:
        image = self._image.fromarray(frame)
        draw = self._draw.Draw(image, "RGBA")
        s = self.size
        lines = [(f"t = {t:7.2f} s", (255, 255, 255)), (f"leader y0 = {100 * y0:+6.2f} cm  (c = {100 * c:+.0f} cm)", (255, 255, 255))]
        status = ("adaptation ON", (90, 230, 90)) if on else ("adaptation OFF", (235, 235, 235))
        lines.append(status)
        width = max(draw.textlength(text, font=self.font) for text, _ in lines)
        pad = s // 2
        draw.rectangle([pad // 2, pad // 2, pad + width + pad, pad + len(lines) * (s + 4) + pad // 2], fill=(0, 0, 0, 150))
        for k, (text, color) in enumerate(lines):
            draw.text((pad, pad // 2 + pad // 2 + k * (s + 4)), text, font=self.font, fill=color)
        footer = f"mjbench {self.name}   green marks: start + y0"
        draw.text((pad, frame.shape[0] - pad - self.small.size), footer, font=self.small, fill=(220, 220, 220))
        return np.asarray(image)


def _camera(model, data, width: int, height: int):
    """A free camera that frames every non-plane geom (the stops, carts and pendulums)."""
    import mujoco

    mujoco.mj_kinematics(model, data)
    low, high = np.full(3, np.inf), np.full(3, -np.inf)
    for g in range(model.ngeom):
        if int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_PLANE):
            continue
        r = float(model.geom_rbound[g]) if model.geom_rbound[g] > 0 else 0.05
        if int(model.geom_type[g]) in (int(mujoco.mjtGeom.mjGEOM_CAPSULE), int(mujoco.mjtGeom.mjGEOM_CYLINDER)):
            r = float(model.geom_size[g][0])
            axis = data.geom_xmat[g].reshape(3, 3)[:, 2] * float(model.geom_size[g][1])
            for end in (data.geom_xpos[g] + axis, data.geom_xpos[g] - axis):
                low, high = np.minimum(low, end - r), np.maximum(high, end + r)
        elif int(model.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_BOX):
            half = np.abs(data.geom_xmat[g].reshape(3, 3)) @ model.geom_size[g]
            low, high = np.minimum(low, data.geom_xpos[g] - half), np.maximum(high, data.geom_xpos[g] + half)
        else:
            low, high = np.minimum(low, data.geom_xpos[g] - r), np.maximum(high, data.geom_xpos[g] + r)
    # the content fills the lower ~70 % of the frame; the overlay sits in the band above it
    content_height = high[2] - low[2]
    half_view_height = 0.5 * content_height / 0.70
    half_width = 0.5 * (high[0] - low[0]) * 1.06
    fovy = math.radians(float(model.vis.global_.fovy))
    aspect = width / height
    half_view_height = max(half_view_height, half_width / aspect)
    distance = half_view_height / math.tan(fovy / 2) + 0.5 * (high[1] - low[1])
    center = 0.5 * (low + high)
    center[2] = low[2] - 0.06 * 2 * half_view_height + half_view_height
    camera = mujoco.MjvCamera()
    camera.type = mujoco.mjtCamera.mjCAMERA_FREE
    camera.lookat[:] = center
    camera.distance = distance
    camera.azimuth = 90.0
    camera.elevation = -8.0
    return camera


def _render(log, out: Path, window, fps: int, size: tuple[int, int], backend: str) -> ClipInfo:
    import time

    import av
    import mujoco

    start, end, frames = window
    width, height = size
    model = mujoco.MjModel.from_xml_string(log.mjcf)
    model.vis.global_.offwidth = max(int(model.vis.global_.offwidth), width)
    model.vis.global_.offheight = max(int(model.vis.global_.offheight), height)
    data = mujoco.MjData(model)
    states = log.states
    data.qpos[:] = states.qpos[0]
    camera = _camera(model, data, width, height)
    overlay = _Overlay(width, height, log.metadata.get("scenario_name", ""))
    layout = log.agents
    leader_y0, leader_c, on = log.series.leader_output_m, log.series.command_m, log.series.adaptation_on
    out.parent.mkdir(parents=True, exist_ok=True)
    temporary = out.with_name(f".{out.stem}.tmp.mp4")
    renderer = mujoco.Renderer(model, height, width)
    option = mujoco.MjvOption()
    began = time.perf_counter()
    try:
        with av.open(str(temporary), mode="w", format="mp4") as container:
            stream = container.add_stream("libx264", rate=fps)
            stream.width, stream.height, stream.pix_fmt = width, height, "yuv420p"
            stream.options = {"crf": "23", "preset": "veryfast"}
            for k in range(frames):
                t = start + k / fps
                i = states.index_at(t)
                data.time = float(states.time_s[i])
                data.qpos[:] = states.qpos[i]
                data.qvel[:] = states.qvel[i]
                if model.na:
                    data.act[:] = states.act[i]
                mujoco.mj_kinematics(model, data)
                mujoco.mj_camlight(model, data)
                renderer.update_scene(data, camera=camera, scene_option=option)
                _add_targets(renderer.scene, model, data, layout, float(leader_y0[i]))
                image = overlay.apply(renderer.render(), float(states.time_s[i]), float(leader_y0[i]), float(leader_c[i]), bool(on[i]))
                for packet in stream.encode(av.VideoFrame.from_ndarray(np.ascontiguousarray(image), format="rgb24")):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        temporary.replace(out)
    except BaseException:
        temporary.unlink(missing_ok=True)
        raise
    finally:
        renderer.close()
    elapsed = time.perf_counter() - began
    return ClipInfo(out, frames, fps, (width, height), start, end, backend, 1000.0 * elapsed / frames)


def _add_targets(scene, model, data, layout, y0: float) -> None:
    """Thin green markers where the leader asks each cart to be (its start + y0)."""
    import mujoco

    for entry in layout:
        if scene.ngeom >= scene.maxgeom:
            return
        geom = int(entry["cart_geom"])
        half = model.geom_size[geom]
        position = data.geom_xpos[geom].copy()
        position[0] = float(entry["start_position_m"]) + y0
        position[1] -= half[1] + 0.004
        mujoco.mjv_initGeom(
            scene.geoms[scene.ngeom],
            int(mujoco.mjtGeom.mjGEOM_BOX),
            np.array([0.003, 0.002, half[2] + 0.02]),
            position,
            np.eye(3).reshape(-1),
            np.array([0.15, 0.85, 0.2, 0.9], dtype=np.float32),
        )
        scene.ngeom += 1


def decode_frames(path) -> tuple[list[np.ndarray], float]:
    """Every frame of an MP4 as RGB arrays, and its frame rate (for tests and checks)."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        rate = float(stream.average_rate) if stream.average_rate else float("nan")
        frames = [frame.to_ndarray(format="rgb24") for frame in container.decode(stream)]
    return frames, rate


def _main(argv=None) -> int:
    import argparse

    parser = argparse.ArgumentParser(prog="python -m mjbench.io.video", description="render a clip in this process (MUJOCO_GL set)")
    parser.add_argument("log")
    parser.add_argument("out")
    parser.add_argument("--start", type=float)
    parser.add_argument("--end", type=float)
    parser.add_argument("--fps", type=int, default=DEFAULT_FPS)
    parser.add_argument("--size", default="640x480")
    args = parser.parse_args(argv)
    from mjbench.io.replay import read_log

    log = read_log(args.log)
    window = clip_window(log, args.start, args.end, args.fps)
    backend = os.environ.get("MUJOCO_GL", "")
    info = _render(log, Path(args.out), window, args.fps, parse_size(args.size), backend)
    print(json.dumps({"path": str(info.path), "frames": info.frames, "fps": info.fps, "size": list(info.size),
                      "start_s": info.start_s, "end_s": info.end_s, "backend": info.backend, "ms_per_frame": info.ms_per_frame}))
    return 0


if __name__ == "__main__":
    sys.exit(_main())


__all__ = ["render_clip", "probe_gl_backend", "probe_backend", "RenderUnavailable", "decode_frames", "default_window", "parse_size"]
