"""The plant parameters a calibration can fit, named by their ``--set`` paths.

Per cart NAME (docs/calibration.md has what reveals each one):

==========================================================  =========  ==========================
key                                                         unit       what
==========================================================  =========  ==========================
``uncertainty.carts.NAME.friction.coulomb_n``               N          kinetic (Coulomb) friction
``uncertainty.carts.NAME.friction.static_n``                N          breakaway (static) friction
``uncertainty.carts.NAME.friction.stribeck_velocity_m_s``   m/s        Stribeck decay speed
``platform.carts.NAME.viscous_damping_n_s_per_m``           N s/m      viscous damping B_eq
``uncertainty.carts.NAME.cable.stiffness_n_per_m``          N/m        cable spring
``uncertainty.carts.NAME.cable.damping_n_s_per_m``          N s/m      cable viscous drag
``uncertainty.carts.NAME.cable.dry_friction_n``             N          cable dry drag
==========================================================  =========  ==========================

A fitted parameter set is applied by writing full per-cart ``friction`` and ``cable``
sections (``uncertainty.carts.NAME``) and the cart's damping into the scenario document and
validating it again, so the plant is built by :func:`mjbench.platform.builder.build_plant`
exactly as every other command builds it: there is no second mapping onto MuJoCo's fields.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

from mjbench.errors import MjbenchInputError
from mjbench.scenario.schema import CableConfig, FrictionConfig, Scenario


@dataclass(frozen=True)
class Quantity:
    """One kind of fitted parameter: its key pattern, unit, bounds and typical size (for scaling)."""

    suffix: str  # the key after the cart: e.g. "friction.coulomb_n"
    section: str  # "friction", "cable" or "cart"
    field: str
    unit: str
    lower: float
    upper: float
    typical: float  # the scale of the optimizer's variable when the initial value is 0


QUANTITIES = (
    # the lower bounds keep friction and the cable in the model: a plant built without them has
    # other sizes (no LuGre state, no tendon), and one batched rollout needs one size for all
    Quantity("friction.coulomb_n", "friction", "coulomb_n", "N", 1e-3, 20.0, 1.0),
    Quantity("friction.static_n", "friction", "static_n", "N", 1e-3, 30.0, 1.0),
    Quantity("friction.stribeck_velocity_m_s", "friction", "stribeck_velocity_m_s", "m/s", 1e-4, 1.0, 0.01),
    Quantity("viscous_damping_n_s_per_m", "cart", "viscous_damping_n_s_per_m", "N s/m", 0.0, 50.0, 4.0),
    Quantity("cable.stiffness_n_per_m", "cable", "stiffness_n_per_m", "N/m", 1e-4, 50.0, 0.5),
    Quantity("cable.damping_n_s_per_m", "cable", "damping_n_s_per_m", "N s/m", 0.0, 20.0, 0.5),
    Quantity("cable.dry_friction_n", "cable", "dry_friction_n", "N", 0.0, 10.0, 0.1),
)
_BY_SUFFIX = {q.suffix: q for q in QUANTITIES}
_KEY = re.compile(r"^(?:uncertainty\.carts|platform\.carts)\.([A-Za-z][A-Za-z0-9_]*)\.(.+)$")


@dataclass(frozen=True)
class FitKey:
    """A fitted parameter: the cart it belongs to and its quantity; ``key`` is its ``--set`` path."""

    cart: str
    quantity: Quantity

    @property
    def key(self) -> str:
        prefix = "platform.carts" if self.quantity.section == "cart" else "uncertainty.carts"
        return f"{prefix}.{self.cart}.{self.quantity.suffix}"


def default_keys(carts) -> list[FitKey]:
    """Every fittable parameter of every cart in ``carts`` (names)."""
    return [FitKey(cart, q) for cart in carts for q in QUANTITIES]


def parse_keys(texts, scenario: Scenario, logged_carts) -> list[FitKey]:
    """``--fit`` keys checked against the scenario and the log (one clear error per bad key)."""
    names = [c.name for c in scenario.platform.carts]
    keys = []
    for text in texts:
        match = _KEY.match(text.strip())
        quantity = _BY_SUFFIX.get(match.group(2)) if match else None
        if quantity is not None and text.startswith("platform.") != (quantity.section == "cart"):
            quantity = None
        if quantity is None:
            allowed = ", ".join(FitKey("NAME", q).key for q in QUANTITIES)
            raise MjbenchInputError(f"--fit {text!r}: not a fittable parameter; the keys are {allowed}")
        cart = match.group(1)
        if cart not in names:
            raise MjbenchInputError(f"--fit {text!r}: the scenario has no cart {cart!r}; its carts are {names}")
        if cart not in logged_carts:
            raise MjbenchInputError(f"--fit {text!r}: the log has no columns for cart {cart!r}; it has {sorted(logged_carts)}")
        key = FitKey(cart, quantity)
        if key not in keys:
            keys.append(key)
    return keys


def current_value(scenario: Scenario, key: FitKey) -> float:
    """The parameter's value in ``scenario`` (the schema default where its effect is switched off)."""
    q = key.quantity
    if q.section == "cart":
        return float(getattr(_cart(scenario, key.cart), q.field))
    return float(getattr(_effective_section(scenario, key.cart, q.section), q.field))


def with_values(scenario: Scenario, values: dict[FitKey, float]) -> Scenario:
    """``scenario`` with the fitted parameters set (validated again: a bad set raises ValueError)."""
    document = scenario.model_dump(mode="json")
    document["uncertainty"]["enabled"] = True
    carts = {key.cart for key in values}
    for name in sorted(carts):
        entry = document["uncertainty"]["carts"].setdefault(name, {})
        for section in ("friction", "cable"):
            entry[section] = _effective_section(scenario, name, section).model_dump(mode="json")
    for key, value in values.items():
        q = key.quantity
        if q.section == "cart":
            for cart in document["platform"]["carts"]:
                if cart["name"] == key.cart:
                    cart[q.field] = float(value)
        else:
            document["uncertainty"]["carts"][key.cart][q.section][q.field] = float(value)
    return Scenario.model_validate(document)


def _cart(scenario: Scenario, name: str):
    return next(c for c in scenario.platform.carts if c.name == name)


def _effective_section(scenario: Scenario, name: str, section: str):
    """The friction or cable section that applies to cart ``name`` (its own, else the common one)."""
    uncertainty = scenario.uncertainty
    override = uncertainty.carts.get(name)
    chosen = getattr(override, section, None) if override is not None else None
    if chosen is not None:
        return chosen
    common = getattr(uncertainty, section)
    if common is not None:
        return common
    return FrictionConfig() if section == "friction" else CableConfig()


__all__ = ["QUANTITIES", "Quantity", "FitKey", "default_keys", "parse_keys", "current_value", "with_values"]
