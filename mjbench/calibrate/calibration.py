"""Calibrate a scenario's plant to a measured log: every cart's fit, the identifiable
combinations, the poor-fit check, and the fitted scenario.

``calibrate(scenario, log, keys)`` fits each cart that has keys (:mod:`mjbench.calibrate.fit`)
and returns a :class:`Calibration`; :mod:`mjbench.calibrate.report` writes it.

Identifiability (docs/calibration.md): the log shows only the force on the cart, so
parameters that act on it the same way are identified only together. Where a log's cart
has both members of a group fitted, the group's sum is reported with its interval, and each
member's interval is the range the sum allows (the log cannot tell how it splits):

* ``viscous_total`` = B_eq + cable damping (both -b xdot: exactly the same force);
* ``kinetic_total`` = Coulomb + cable dry friction (both a constant force against sliding);
* ``static_total`` = static + cable dry friction (both hold the cart at rest).

Weak excitation: when no segment starts at a cart speed above ``WEAK_SPEED_M_S``, the force
changes with speed too little for Coulomb friction, the Stribeck curve and viscous damping to
be told apart, and the fit is flagged. Measured (docs/calibration.md): on a 60 s log of the
paper's own closed loop the bare cart never exceeds 24 mm/s, and the fit there ends in a
wrong split (B_eq at 0, Coulomb 15 % high) with a residual 5 times that of the true values.

Poor fit: a plant the model explains leaves residuals near the encoder's noise (quantization
and noise, plus the small error of each segment's estimated initial state). The fit is
flagged when the after-fit position residual RMS exceeds ``POOR_FIT_RATIO`` times the noise
floor, max(local-fit RMS, resolution / sqrt 12); the ratio was measured on simulated logs
(docs/calibration.md: 0.8-1.4 for carts the model explains, 51 for one it does not).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from mjbench.calibrate.fit import DEFAULT_MAX_SEGMENTS, DEFAULT_SEGMENT_S, CartFit, CartProblem, fit_cart
from mjbench.calibrate.parameters import FitKey, with_values

POOR_FIT_RATIO = 5.0
WEAK_SPEED_M_S = 0.05  # below this top speed, Coulomb friction, the Stribeck curve and viscous damping trade off

GROUPS = (  # (name of the sum, its members' key suffixes)
    ("viscous_total_n_s_per_m", ("viscous_damping_n_s_per_m", "cable.damping_n_s_per_m")),
    ("kinetic_total_n", ("friction.coulomb_n", "cable.dry_friction_n")),
    ("static_total_n", ("friction.static_n", "cable.dry_friction_n")),
)


@dataclass(frozen=True)
class Combination:
    """An identified sum of parameters: its name, members, value and 95 % interval."""

    cart: str
    name: str
    members: tuple[str, ...]
    value: float
    initial: float
    ci95: tuple[float, float]


@dataclass
class Calibration:
    """The fits of every cart and what follows from them."""

    scenario: object
    fits: list[CartFit]
    segment_s: float
    combinations: list[Combination] = field(default_factory=list)
    ci95: dict = field(default_factory=dict)  # FitKey -> (lo, hi), after the identifiability rule
    identifiable: dict = field(default_factory=dict)  # FitKey -> bool
    warnings: list[str] = field(default_factory=list)
    noise_floor_m: dict = field(default_factory=dict)

    @property
    def values(self) -> dict[FitKey, float]:
        return {k: float(v) for fit in self.fits for k, v in zip(fit.keys, fit.value)}

    @property
    def initial(self) -> dict[FitKey, float]:
        return {k: float(v) for fit in self.fits for k, v in zip(fit.keys, fit.initial)}

    def fitted_scenario(self):
        return with_values(self.scenario, self.values)

    @property
    def poor(self) -> bool:
        return bool(self.warnings)


def calibrate(scenario, log, keys: list[FitKey], *, segment_s: float = DEFAULT_SEGMENT_S,
              max_segments: int | None = DEFAULT_MAX_SEGMENTS, max_iterations: int = 30, progress=None) -> Calibration:
    """Fit ``keys`` (grouped by cart) to ``log``; see the module docstring."""
    carts = [c.name for c in scenario.platform.carts if any(k.cart == c.name for k in keys)]
    fits = []
    for name in carts:
        cart_keys = [k for k in keys if k.cart == name]
        if progress:
            progress(f"{name}: fitting {len(cart_keys)} parameters")
        problem = CartProblem.build(scenario, name, cart_keys, log, segment_s, max_segments)
        fit = fit_cart(problem, max_iterations=max_iterations)
        fits.append(fit)
        if progress:
            progress(f"{name}: residual RMS {fit.residual_rms_before_m * 1e3:.3f} -> {fit.residual_rms_after_m * 1e3:.3f} mm "
                     f"over {fit.segments} segments ({fit.evaluations} simulations)")
    result = Calibration(scenario=scenario, fits=fits, segment_s=segment_s)
    _identifiability(result)
    _poor_fit_check(result)
    return result


def _identifiability(result: Calibration) -> None:
    for fit in result.fits:
        index = {k.quantity.suffix: i for i, k in enumerate(fit.keys)}
        for i, key in enumerate(fit.keys):
            result.ci95[key] = (float(fit.ci95[i, 0]), float(fit.ci95[i, 1]))
            result.identifiable[key] = True
        covariance = fit.covariance
        totals = {}
        for name, members in GROUPS:
            if not all(m in index for m in members):
                continue
            rows = [index[m] for m in members]
            a = np.zeros(len(fit.keys))
            a[rows] = 1.0
            value = float(a @ fit.value)
            half = float(1.959964 * math.sqrt(max(a @ covariance @ a, 0.0)))
            totals[name] = value
            result.combinations.append(Combination(fit.cart, name, tuple(m for m in members), value,
                                                   float(a @ fit.initial), (max(value - half, 0.0), value + half)))
        # each member of an identified sum: the range the sum allows
        for name, members in GROUPS:
            if name not in totals:
                continue
            for member in members:
                key = fit.keys[index[member]]
                result.identifiable[key] = False
        if "viscous_total_n_s_per_m" in totals:
            total = totals["viscous_total_n_s_per_m"]
            for member in ("viscous_damping_n_s_per_m", "cable.damping_n_s_per_m"):
                result.ci95[fit.keys[index[member]]] = (0.0, total)
        if "kinetic_total_n" in totals:
            kinetic = totals["kinetic_total_n"]
            for member in ("friction.coulomb_n", "cable.dry_friction_n"):
                result.ci95[fit.keys[index[member]]] = (0.0, kinetic)
            if "static_total_n" in totals:
                static_total = totals["static_total_n"]
                result.ci95[fit.keys[index["friction.static_n"]]] = (max(static_total - kinetic, 0.0), static_total)


def _poor_fit_check(result: Calibration) -> None:
    resolution = result.scenario.sensors.cart_encoder_m_per_count
    speed_keys = {"friction.coulomb_n", "friction.static_n", "friction.stribeck_velocity_m_s", "viscous_damping_n_s_per_m",
                  "cable.damping_n_s_per_m", "cable.dry_friction_n"}
    for fit in result.fits:
        problem = fit.problem
        top_speed = float(np.abs(problem.segments.qvel0[:, problem.index.slide_dof]).max())
        if top_speed < WEAK_SPEED_M_S and any(k.quantity.suffix in speed_keys for k in fit.keys):
            result.warnings.append(
                f"{fit.cart}: weak excitation: the cart never moves faster than {top_speed * 1e3:.0f} mm/s in the fitted "
                f"segments (below {WEAK_SPEED_M_S * 1e3:.0f} mm/s), so friction and damping cannot be told apart; "
                "record the identification experiment of mjbench excite"
            )
        floor = max(fit.noise_position_m, resolution / math.sqrt(12.0))
        result.noise_floor_m[fit.cart] = floor
        ratio = fit.residual_rms_after_m / floor
        if ratio > POOR_FIT_RATIO:
            result.warnings.append(
                f"{fit.cart}: poor fit: the residual RMS after fitting ({fit.residual_rms_after_m * 1e3:.3f} mm) is "
                f"{ratio:.1f} times the encoder noise floor ({floor * 1e6:.1f} um); the model does not explain this "
                "cart's log (an effect it lacks, e.g. friction that depends on position, or a wrong scenario). "
                "Look at the residual figures before using the values"
            )


__all__ = ["Calibration", "Combination", "calibrate", "POOR_FIT_RATIO", "GROUPS"]
