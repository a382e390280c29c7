"""Build the true plant, a MuJoCo model of N carts on one track, from its plain parts.

One MJCF file per part (``models/track.xml``, ``cart.xml``, ``pendulum.xml``); every
variant (number of carts, which pendulum, which uncertainty) is assembled here with
``mujoco.MjSpec`` attachments. Every number is set from the :class:`~mjbench.platform.parts.PlantParts`
a scenario resolves into (:func:`mjbench.scenario.parts.plant_parts`).

Mapping of the thesis' motor model onto MuJoCo 4's ``dcmotor`` (docs/platform.md):
the actuator acts on the slide joint with ``gear = K_g / r_mp`` (rad/m), so the force on
the cart is F = gear K (V - K gear xdot) / R. To carry the efficiencies eta_g eta_m of
eq. 2.22-2.24 exactly, ``motorconst = [K_m, K_m]`` and ``resistance = R_m K_m / (eta_g eta_m K_t)``
(identical to R_m, K_t, K_m when the efficiencies are 1 and K_t = K_m, as in Table 2.3);
``armature = eta_g J_m``.

Unmodeled uncertainty (off in the nominal plant):

* friction: dcmotor ``lugre`` = [sigma_0, sigma_1, F_c, F_s, v_s] given on the cart side
  (N/m, N s/m, N, N, m/s) and converted to the motor side: divide forces by the gear,
  stiffness and damping by gear^2, multiply the Stribeck speed by the gear. Steady
  sliding then follows F(v) = sign(v) [F_c + (F_s - F_c) exp(-(v/v_s)^2)].
* cable: a fixed tendon of length x (the cart's displacement) with stiffness k, damping
  b, frictionloss F_d and spring length x_n - x_start: F = -k (x - x_n) - b xdot - dry drag.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco

from mjbench.platform.parameters import MotorParameters
from mjbench.platform.parts import CableParts, CartParts, FrictionParts, PlantParts
from mjbench.resources import models_dir

STOP_HALF_THICKNESS_M = 0.01
CART_BODY_HALF_HEIGHT_M = 0.035
CABLE_DRY_FRICTION_SOLIMP = [0.9999, 0.9999, 0.001, 0.5, 2.0]




@dataclass(frozen=True)
class CartIndex:
    """Indices of one cart's elements in the compiled model, resolved once by name.

    Attributes:
        name: the cart's (agent's) name.
        start_position_m: where the cart starts on the track (m); outputs are displacements from it.
        slide_qpos, slide_dof: qpos / dof address of the slide joint.
        hinge_qpos, hinge_dof: qpos / dof address of the pendulum hinge, or None for a bare cart.
        actuator: the dcmotor actuator id (ctrl is the motor voltage, V).
        friction_act: address in ``data.act`` of the LuGre bristle state, or None.
        cable_tendon: tendon id of the cable, or None.
        cart_geom: the cart body's collision geom id.
        initial_angle_rad: initial pendulum angle (rad).
    """

    name: str
    start_position_m: float
    slide_qpos: int
    slide_dof: int
    hinge_qpos: int | None
    hinge_dof: int | None
    actuator: int
    friction_act: int | None
    cable_tendon: int | None
    cart_geom: int
    initial_angle_rad: float

    @property
    def has_pendulum(self) -> bool:
        return self.hinge_qpos is not None


@dataclass(frozen=True)
class Plant:
    """The compiled true plant and the index of its parts.

    Attributes:
        model: the compiled MuJoCo model.
        spec: the MjSpec it was compiled from (``spec.to_xml()`` gives the MJCF).
        carts: one :class:`CartIndex` per cart, in scenario order.
        stop_geoms: the two end stops' geom ids (left, right).
    """

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    carts: tuple[CartIndex, ...]
    stop_geoms: tuple[int, int]

    def cart(self, name: str) -> CartIndex:
        for cart in self.carts:
            if cart.name == name:
                return cart
        raise KeyError(f"no cart named {name!r}; carts are {[c.name for c in self.carts]}")

    def make_data(self) -> mujoco.MjData:
        """A fresh MjData at the scenario's initial state (carts at their starts, pendulum angles set)."""
        data = mujoco.MjData(self.model)
        self.reset(data)
        return data

    def reset(self, data: mujoco.MjData) -> None:
        """Reset ``data`` to the initial state and recompute derived quantities."""
        mujoco.mj_resetDataKeyframe(self.model, data, 0)
        mujoco.mj_forward(self.model, data)

    def to_xml(self) -> str:
        """The plant as one flat MJCF document that reloads to a bit-identical model.

        Saved with ``compiler.savecompiled = False``: MuJoCo then writes every value at full
        precision (the compiled form rounds to 6 digits, which changes trajectories at 1e-8).
        """
        self.spec.compiler.savecompiled = False
        return self.spec.to_xml()


def lugre_motor_side(friction: FrictionParts, gear_rad_per_m: float) -> list[float]:
    """dcmotor ``lugre`` = [stiffness, damping, coulomb, static, stribeck] in motor-side units."""
    g = gear_rad_per_m
    return [
        friction.bristle_stiffness_n_per_m / g**2,
        friction.bristle_damping_n_s_per_m / g**2,
        friction.coulomb_n / g,
        friction.static_n / g,
        friction.stribeck_velocity_m_s * g,
    ]


def dcmotor_constants(motor: MotorParameters) -> tuple[list[float], float]:
    """(motorconst, resistance) for dcmotor reproducing eq. 2.22-2.24's force law exactly."""
    efficiency = motor.gearbox_efficiency * motor.motor_efficiency
    k = motor.back_emf_constant_v_s_per_rad
    resistance = motor.resistance_ohm * k / (efficiency * motor.torque_constant_nm_per_a)
    return [k, k], resistance


def build_spec(parts: PlantParts) -> mujoco.MjSpec:
    """Assemble the MjSpec of the plant ``parts`` describe (not yet compiled)."""
    folder = models_dir()
    track = mujoco.MjSpec.from_file(str(folder / "track.xml"))
    track.modelname = f"mjbench_{parts.name}"
    _configure_physics(track, parts)
    _configure_track(track, parts.track_length_m)
    for cart in parts.carts:
        cart_spec = mujoco.MjSpec.from_file(str(folder / "cart.xml"))
        cart_spec.default.name = "cart"
        _configure_cart(cart_spec, cart, parts.motor)
        frame = track.worldbody.add_frame(pos=[cart.position_m, 0.0, 0.0])
        track.attach(cart_spec, frame=frame, prefix=f"{cart.name}/")
        pendulum = cart.pendulum
        if pendulum is not None:
            pendulum_spec = mujoco.MjSpec.from_file(str(folder / "pendulum.xml"))
            _configure_pendulum(pendulum_spec, pendulum)
            pendulum_spec.default.name = "pendulum"  # distinct from the cart's "main" class after prefixing
            track.attach(pendulum_spec, site=track.site(f"{cart.name}/pivot"), prefix=f"{cart.name}/")
        if cart.cable is not None:
            _add_cable(track, cart, cart.cable)
    return track


def build_plant(parts: PlantParts) -> Plant:
    """Compile the plant ``parts`` describe and resolve every part's indices by name.

    From a scenario: ``build_plant(plant_parts(scenario))`` (:mod:`mjbench.scenario.parts`)."""
    spec = build_spec(parts)
    model = spec.compile()
    # the initial state as a keyframe, so that the saved MJCF carries it too
    qpos0 = model.qpos0.copy()
    for cart in parts.carts:
        if cart.pendulum is not None:
            qpos0[model.joint(f"{cart.name}/hinge").qposadr[0]] = cart.initial_angle_rad
    spec.add_key(name="initial", qpos=qpos0.tolist(), time=0.0)
    model = spec.compile()
    carts = tuple(_index_cart(model, cart) for cart in parts.carts)
    stops = (model.geom("stop_left").id, model.geom("stop_right").id)
    return Plant(model=model, spec=spec, carts=carts, stop_geoms=stops)


def _configure_physics(spec: mujoco.MjSpec, parts: PlantParts) -> None:
    integrators = {
        "Euler": mujoco.mjtIntegrator.mjINT_EULER,
        "RK4": mujoco.mjtIntegrator.mjINT_RK4,
        "implicit": mujoco.mjtIntegrator.mjINT_IMPLICIT,
        "implicitfast": mujoco.mjtIntegrator.mjINT_IMPLICITFAST,
    }
    spec.option.timestep = parts.timestep_s
    spec.option.integrator = integrators[parts.integrator]
    spec.option.gravity = [0.0, 0.0, -parts.gravity_m_s2]


def _configure_track(spec: mujoco.MjSpec, length_m: float) -> None:
    half = 0.5 * length_m
    rail = spec.geom("rail")
    rail.size = [half + 2 * STOP_HALF_THICKNESS_M, rail.size[1], rail.size[2]]
    spec.geom("stop_left").pos = [-(half + STOP_HALF_THICKNESS_M), 0.0, 0.04]
    spec.geom("stop_right").pos = [half + STOP_HALF_THICKNESS_M, 0.0, 0.04]
    floor = spec.geom("floor")
    floor.size = [max(2.0, half + 1.0), floor.size[1], floor.size[2]]
    camera = spec.camera("track")
    distance = max(2.2, 2.2 * length_m)
    camera.pos = [0.0, -distance, 0.45]


def _configure_cart(spec: mujoco.MjSpec, cart: CartParts, motor: MotorParameters) -> None:
    params, friction = cart.cart, cart.friction
    spec.joint("slide").damping = [params.viscous_damping_n_s_per_m, 0.0, 0.0]
    body = spec.geom("body")
    body.size = [0.5 * params.length_m, body.size[1], CART_BODY_HALF_HEIGHT_M]
    body.mass = params.mass_kg
    actuator = spec.actuator("motor")
    gear = motor.transmission_rad_per_m
    motorconst, resistance = dcmotor_constants(motor)
    lugre = lugre_motor_side(friction, gear) if friction is not None else [0.0] * 5
    actuator.set_to_dcmotor(motorconst=motorconst, resistance=resistance, lugre=lugre)
    actuator.gear = [gear, 0, 0, 0, 0, 0]
    actuator.armature = motor.gearbox_efficiency * motor.rotor_inertia_kg_m2
    actuator.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
    actuator.ctrlrange = [-motor.voltage_limit_v, motor.voltage_limit_v]


def _configure_pendulum(spec: mujoco.MjSpec, pendulum) -> None:
    body = spec.body("pendulum")
    spec.joint("hinge").damping = [pendulum.pivot_damping_n_m_s_per_rad, 0.0, 0.0]
    body.mass = pendulum.mass_kg
    body.ipos = [0.0, 0.0, pendulum.com_distance_m]
    j = pendulum.inertia_about_com_kg_m2
    body.inertia = [j, j, 1e-3 * j]
    body.explicitinertial = True
    rod = spec.geom("rod")
    rod.fromto = [0.0, 0.0, 0.0, 0.0, 0.0, pendulum.length_m]
    spec.site("tip").pos = [0.0, 0.0, pendulum.length_m]


def _add_cable(spec: mujoco.MjSpec, cart: CartParts, cable: CableParts) -> None:
    tendon = spec.add_tendon(name=f"{cart.name}/cable")
    tendon.wrap_joint(f"{cart.name}/slide", 1.0)
    tendon.stiffness = [cable.stiffness_n_per_m, 0.0, 0.0]
    tendon.damping = [cable.damping_n_s_per_m, 0.0, 0.0]
    tendon.frictionloss = cable.dry_friction_n
    # MuJoCo's frictionloss is a soft constraint: below the limit it is a stiff damper, not
    # stiction (with the default solimp d0 = 0.9 a 0.05 N pull creeps at 8e-5 m/s, 7 encoder
    # counts in 2 s). Impedance near 1 makes the dry drag hold (creep ~1e-7 m/s).
    tendon.solimp_friction = CABLE_DRY_FRICTION_SOLIMP
    rest = cable.neutral_position_m - cart.position_m
    tendon.springlength = [rest, rest]


def _index_cart(model: mujoco.MjModel, cart: CartParts) -> CartIndex:
    slide = model.joint(f"{cart.name}/slide")
    actuator = model.actuator(f"{cart.name}/motor")
    has_pendulum = cart.pendulum is not None
    hinge = model.joint(f"{cart.name}/hinge") if has_pendulum else None
    friction_act = int(model.actuator_actadr[actuator.id]) if model.actuator_actnum[actuator.id] > 0 else None
    tendon_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_TENDON, f"{cart.name}/cable")
    return CartIndex(
        name=cart.name,
        start_position_m=cart.position_m,
        slide_qpos=int(slide.qposadr[0]),
        slide_dof=int(slide.dofadr[0]),
        hinge_qpos=int(hinge.qposadr[0]) if hinge is not None else None,
        hinge_dof=int(hinge.dofadr[0]) if hinge is not None else None,
        actuator=int(actuator.id),
        friction_act=friction_act,
        cable_tendon=tendon_id if tendon_id >= 0 else None,
        cart_geom=int(model.geom(f"{cart.name}/body").id),
        initial_angle_rad=cart.initial_angle_rad if has_pendulum else 0.0,
    )




__all__ = ["Plant", "CartIndex", "build_plant", "build_spec", "lugre_motor_side", "dcmotor_constants", "models_dir"]
