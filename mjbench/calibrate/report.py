"""Write a calibration: DIR/calibration.json, DIR/fitted.yaml (+ its base), DIR/figures/.

* ``calibration.json``: ``{"parameters": {KEY: {"value", "ci95": [lo, hi], "initial", "unit",
  "identifiable"}}, "combinations": {CART.NAME: {...}}, "residual_rms": {"before": {CART: m},
  "after": {CART: m}}, "noise_floor_m": {CART: m}, "segments": N, "segment_s": s,
  "warnings": [...], "method": ...}``.
* ``fitted.yaml``: ``base: BASE.yaml`` and the fitted values (full per-cart friction and cable
  sections, and the carts' damping). A scenario's base must sit inside its scenario folder
  (mjbench.scenario.loader), so the given scenario is written next to it, resolved, as
  ``BASE.yaml`` (named after the scenario): the pair loads with every command, from anywhere.
* ``figures/CART.png``: measured against simulated positions (initial and fitted parameters)
  over the segments, and the residuals.

Everything is written to a temporary folder first and moved into place at the end, so an
interrupted or failed calibration leaves nothing half-written.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import yaml

from mjbench.calibrate.calibration import Calibration

METHOD = ("multiple shooting: segments restarted from the measured state, the logged voltage held between "
          "samples, least squares on predicted positions (mujoco.sysid / mujoco.minimize), 95 % intervals widened "
          "for the residuals' autocorrelation")


def calibration_document(result: Calibration) -> dict:
    """The calibration.json document."""
    parameters = {}
    for fit in result.fits:
        for i, key in enumerate(fit.keys):
            lo, hi = result.ci95[key]
            parameters[key.key] = {
                "value": float(fit.value[i]), "ci95": [float(lo), float(hi)], "initial": float(fit.initial[i]),
                "unit": key.quantity.unit, "identifiable": bool(result.identifiable[key]),
            }
    combinations = {
        f"{c.cart}.{c.name}": {"value": c.value, "ci95": list(c.ci95), "initial": c.initial, "members": list(c.members)}
        for c in result.combinations
    }
    return {
        "parameters": parameters,
        "combinations": combinations,
        "residual_rms": {
            "before": {fit.cart: fit.residual_rms_before_m for fit in result.fits},
            "after": {fit.cart: fit.residual_rms_after_m for fit in result.fits},
            "unit": "m",
        },
        "angle_residual_rms": {
            "before": {f.cart: f.residual_rms_before_rad for f in result.fits if f.residual_rms_before_rad is not None},
            "after": {f.cart: f.residual_rms_after_rad for f in result.fits if f.residual_rms_after_rad is not None},
            "unit": "rad",
        },
        "noise_floor_m": dict(result.noise_floor_m),
        "segments": int(sum(fit.segments for fit in result.fits)),
        "segments_per_cart": {fit.cart: fit.segments for fit in result.fits},
        "segment_s": result.segment_s,
        "simulations": {fit.cart: fit.evaluations for fit in result.fits},
        "warnings": list(result.warnings),
        "method": METHOD,
    }


def fitted_documents(result: Calibration) -> tuple[str, str, str]:
    """(base file name, base YAML, fitted YAML)."""
    from mjbench.io.report import scenario_yaml

    base_name = f"{result.scenario.name}.yaml"
    if base_name == "fitted.yaml":
        base_name = "base.yaml"
    fitted = result.fitted_scenario()
    document = fitted.model_dump(mode="json")
    overlay = {
        "base": base_name,
        "name": f"{result.scenario.name}_fitted"[:64],
        "description": f"{result.scenario.name} with its plant calibrated by mjbench calibrate",
        "uncertainty": {"enabled": True, "carts": {fit.cart: document["uncertainty"]["carts"][fit.cart] for fit in result.fits}},
    }
    if any(k.quantity.section == "cart" for fit in result.fits for k in fit.keys):
        overlay["platform"] = {"carts": document["platform"]["carts"]}  # a list replaces the base's whole
    header = "# written by mjbench calibrate: the fitted plant parameters over the scenario next to this file\n"
    return base_name, scenario_yaml(result.scenario), header + yaml.safe_dump(overlay, sort_keys=False)


def write_calibration(result: Calibration, out: Path, *, figures: bool = True) -> list[Path]:
    """Write everything into ``out`` (created; replaced files only at the end). Returns the files."""
    from mjbench.io.atomic import write_text_atomic

    out = Path(out)
    staging = out.parent / f".{out.name}.calibrating"
    if staging.exists():
        shutil.rmtree(staging)
    staging.mkdir(parents=True)
    try:
        write_text_atomic(staging / "calibration.json", json.dumps(calibration_document(result), indent=2) + "\n")
        base_name, base_yaml, fitted_yaml = fitted_documents(result)
        write_text_atomic(staging / base_name, base_yaml)
        write_text_atomic(staging / "fitted.yaml", fitted_yaml)
        if figures:
            (staging / "figures").mkdir()
            for fit in result.fits:
                _figure(fit, staging / "figures" / f"{fit.cart}.png")
        out.mkdir(parents=True, exist_ok=True)
        written = []
        for path in sorted(staging.rglob("*")):
            if path.is_file():
                target = out / path.relative_to(staging)
                target.parent.mkdir(parents=True, exist_ok=True)
                path.replace(target)
                written.append(target)
        return written
    finally:
        shutil.rmtree(staging, ignore_errors=True)


def _figure(fit, path: Path) -> None:
    """Measured against simulated positions (and angles), initial and fitted parameters, and the residuals."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seg = fit.problem.segments
    mask = seg.mask()
    dt = fit.problem.scenario.physics.timestep_s
    t = (seg.start_s[:, None] + (seg.sample_step + 1) * dt)[mask]
    order = np.argsort(t)
    t = t[order]
    panels = [("cart position (mm)", 1e3, seg.position_m, fit.position_before, fit.position_after, "mm",
               fit.residual_rms_before_m, fit.residual_rms_after_m)]
    if fit.angle_after is not None:
        panels.append(("pendulum angle (deg)", 180 / np.pi, seg.angle_rad, fit.angle_before, fit.angle_after, "deg",
                       fit.residual_rms_before_rad, fit.residual_rms_after_rad))
    figure, axes = plt.subplots(2 * len(panels), 1, figsize=(10, 3.3 * 2 * len(panels)), sharex=True)
    for k, (label, unit_scale, measured, before, after, unit, rms_before, rms_after) in enumerate(panels):
        measured, before, after = (np.asarray(a)[mask][order] * unit_scale for a in (measured, before, after))
        top, bottom = axes[2 * k], axes[2 * k + 1]
        top.plot(t, measured, ".", color="black", markersize=1.5, label="measured")
        top.plot(t, before, ".", color="tab:orange", markersize=1.0, label="simulated, initial parameters")
        top.plot(t, after, ".", color="tab:blue", markersize=1.0, label="simulated, fitted parameters")
        top.set_ylabel(label)
        top.legend(loc="upper right", markerscale=6, fontsize=8)
        bottom.plot(t, before - measured, ".", color="tab:orange", markersize=1.0,
                    label=f"initial: RMS {rms_before * unit_scale:.3g} {unit}")
        bottom.plot(t, after - measured, ".", color="tab:blue", markersize=1.0,
                    label=f"fitted: RMS {rms_after * unit_scale:.3g} {unit}")
        bottom.set_ylabel(f"simulated - measured ({unit})")
        bottom.legend(loc="upper right", markerscale=6, fontsize=8)
        limit = np.percentile(np.abs(after - measured), 99.5) * 4
        if np.isfinite(limit) and limit > 0:
            bottom.set_ylim(-limit, limit)
    axes[0].set_title(f"{fit.cart}: {fit.segments} segments of {seg.nstep * dt:g} s, each from its measured state")
    axes[-1].set_xlabel("time (s)")
    figure.tight_layout()
    figure.savefig(path, dpi=110)
    plt.close(figure)


__all__ = ["calibration_document", "fitted_documents", "write_calibration"]
