"""Physical parameters of the Quanser IP02 three-cart platform (thesis Sec. 2.5, Table 2.3).

All values in SI units. Sources and checks: docs/platform.md (each value with its thesis table or its source).

Pitfall in thesis Table 2.3: the listed pendulum "l_p" (0.6413 m, 0.3365 m) are the
*full* lengths L (J_p = m_p L^2 / 12 matches them exactly). Eq. 2.22-2.24 need the
pivot-to-centre-of-mass distance, which is L / 2 here (``PendulumParameters.com_distance_m``).
"""

from __future__ import annotations

from dataclasses import dataclass

GRAVITY_M_S2 = 9.79
"""Gravitational acceleration used by the thesis, m/s^2."""


@dataclass(frozen=True)
class MotorParameters:
    """DC motor, gearbox and pinion of one IP02 cart (Table 2.3).

    Attributes:
        gear_ratio: planetary gearbox ratio K_g (-).
        gearbox_efficiency: eta_g (-).
        motor_efficiency: eta_m (-).
        torque_constant_nm_per_a: K_t (N m / A).
        back_emf_constant_v_s_per_rad: K_m (V s / rad).
        resistance_ohm: armature resistance R_m (ohm).
        pinion_radius_m: motor pinion radius r_mp (m).
        rotor_inertia_kg_m2: rotor moment of inertia J_m (kg m^2).
        voltage_limit_v: DAC / amplifier range, symmetric (V).
    """

    gear_ratio: float = 3.71
    gearbox_efficiency: float = 1.0
    motor_efficiency: float = 1.0
    torque_constant_nm_per_a: float = 7.68e-3
    back_emf_constant_v_s_per_rad: float = 7.68e-3
    resistance_ohm: float = 2.6
    pinion_radius_m: float = 6.35e-3
    rotor_inertia_kg_m2: float = 3.9e-7
    voltage_limit_v: float = 10.0

    @property
    def transmission_rad_per_m(self) -> float:
        """Motor shaft angle per metre of cart travel, K_g / r_mp (rad/m); the MuJoCo actuator gear."""
        return self.gear_ratio / self.pinion_radius_m

    @property
    def reflected_inertia_kg(self) -> float:
        """Rotor inertia seen at the cart, eta_g K_g^2 J_m / r_mp^2 (kg)."""
        return self.gearbox_efficiency * self.rotor_inertia_kg_m2 * self.transmission_rad_per_m**2

    @property
    def force_per_volt_n(self) -> float:
        """Stall force per volt on the cart, eta_g K_g eta_m K_t / (r_mp R_m) (N/V)."""
        return (
            self.gearbox_efficiency * self.gear_ratio * self.motor_efficiency * self.torque_constant_nm_per_a
        ) / (self.pinion_radius_m * self.resistance_ohm)

    @property
    def back_emf_damping_n_s_per_m(self) -> float:
        """Electrical damping on the cart, eta_g K_g^2 eta_m K_t K_m / (r_mp^2 R_m) (N s/m)."""
        return (
            self.gearbox_efficiency
            * self.gear_ratio**2
            * self.motor_efficiency
            * self.torque_constant_nm_per_a
            * self.back_emf_constant_v_s_per_rad
        ) / (self.pinion_radius_m**2 * self.resistance_ohm)


@dataclass(frozen=True)
class CartParameters:
    """One IP02 cart (Table 2.3).

    Attributes:
        mass_kg: cart mass M (kg).
        viscous_damping_n_s_per_m: equivalent viscous damping at the cart B_eq (N s/m).
        length_m: cart body length along the track (m); geometry only, not in the thesis.
    """

    mass_kg: float = 0.507
    viscous_damping_n_s_per_m: float = 4.3
    length_m: float = 0.10


@dataclass(frozen=True)
class PendulumParameters:
    """A uniform rod pendulum on the cart's pivot (Table 2.3, read as full lengths; see module doc).

    Attributes:
        name: ``"long"`` or ``"medium"`` or a user name.
        mass_kg: pendulum mass with T fitting m_p (kg).
        length_m: full rod length L (m).
        inertia_about_com_kg_m2: J_p about the centre of mass (kg m^2).
        pivot_damping_n_m_s_per_rad: B_p (N m s / rad).
    """

    name: str
    mass_kg: float
    length_m: float
    inertia_about_com_kg_m2: float
    pivot_damping_n_m_s_per_rad: float = 0.0024

    @property
    def com_distance_m(self) -> float:
        """Pivot-to-centre-of-mass distance l_p = L / 2 (m), the l_p of eq. 2.22-2.24."""
        return 0.5 * self.length_m


LONG_PENDULUM = PendulumParameters(name="long", mass_kg=0.230, length_m=0.6413, inertia_about_com_kg_m2=7.88e-3)
MEDIUM_PENDULUM = PendulumParameters(name="medium", mass_kg=0.127, length_m=0.3365, inertia_about_com_kg_m2=1.20e-3)
PENDULUMS = {p.name: p for p in (LONG_PENDULUM, MEDIUM_PENDULUM)}

TRACK_LENGTH_M = 1.02
"""Length of the one track between its end stops (m)."""

CART_ENCODER_M_PER_COUNT = 22.7485e-6
"""IP02 cart encoder resolution (m/count)."""

PENDULUM_ENCODER_RAD_PER_COUNT = 2.0 * 3.141592653589793 / 4096.0
"""Pendulum encoder resolution, 4096 counts per revolution (rad/count)."""
