"""A learned policy: a small residual network on the consensus law, trained by ``mjbench train``.

Residual policy learning (T. Silver, K. Allen, J. Tenenbaum and L. Kaelbling, "Residual Policy
Learning", arXiv:1812.06298, 2018; T. Johannink et al., "Residual Reinforcement Learning for
Robot Control", ICRA 2019): the learned part adds a bounded voltage to a working controller,
here the distributed consensus law of :mod:`mjbench.laws.consensus` with the agent's own
nominal gains K1, K2:

    r_i   = (sum_j a_ij y_j + k_i y0) / (d_i + k_i)                 the target (m)
    u_c   = -K1 x_i + (K1 C^T) r_i - K2 z_i                         consensus (V)
    f     = [s_1 v_1, ..., s_m v_m],  v = (y_i - r_i, the readings but x, z_i)   features (-)
    h     = tanh(W1 f + b1)                                         hidden layer, (H,)
    u_res = g tanh(w2 . h + b2),   g = residual_scale * u_max       (V), |u_res| <= g
    u_i   = u_c + u_res
    z_i+  = z_i + T (y_i - r_i)                                      forward Euler (m s)

and it broadcasts y_i = C x_i (m), as consensus. f uses only what a law is given: the agent's
own readings (for a pendulum cart theta (rad), xdot (m/s), thetadot (rad/s); for a bare cart
xdot), its in-neighbours' messages and y0 (through r_i), and its own integrator z_i. The
scales s_k (1/unit) are stored with the weights.

**One network per cart type** (``pendulum_cart`` for an agent whose nominal states are
(x, theta, xdot, thetadot), ``bare_cart`` for (x, xdot)): both pendulum carts share one. No
agent-specific input (its pendulum length, its place in the graph) enters, so the policy runs
on any network of these carts.

With every residual weight zero u_res = g tanh(0) = 0 exactly and the law is the consensus
law bit for bit (tests/test_learned.py).

**Arithmetic.** The products are :func:`mjbench.control.ordered.dot` (left to right, no FMA)
and the tanh is libm's (``math.tanh``), so the compiled kernel (``kernel.c``, law kind
L_LEARNED) gives the same voltages bit for bit.

:class:`ResidualPolicy` is the per-agent policy itself: ``act(observation)`` takes the
PettingZoo environment's observation of the agent (:func:`mjbench.envs.parallel.parallel_env`,
``message="output"``: [readings | in-neighbour messages | y0 if heard]) and returns the voltage;
:class:`LearnedPolicyLaw` (``learned``) is the same policy as a law of the law API.

The weights file (``.npz``, :func:`save_weights` / :func:`load_weights`): for each cart type
``C`` in :data:`CART_TYPES`, ``C__W1`` (H, m), ``C__b1`` (H,), ``C__w2`` (H,), ``C__b2`` (1,),
``C__scales`` (m,), ``C__features`` (m,) (the feature names, :data:`FEATURES`); ``u_max_v`` (1,);
``metadata`` (a JSON string: how it was trained). The shipped file is
``mjbench/laws/data/learned_policy.npz`` (:data:`SHIPPED_WEIGHTS`).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjbench.control.ordered import dot
from mjbench.laws.api import AgentContext, Command, Inputs, Law, LogField, Tunable
from mjbench.laws.consensus import ConsensusLaw

SHIPPED_WEIGHTS = Path(__file__).resolve().parent / "data" / "learned_policy.npz"
DEFAULT_HIDDEN = 8
DEFAULT_U_MAX_V = 2.0

# the cart types, by the nominal model's state names, and their features with their scales:
# e = y - r (m), the readings other than x, z (m s); scale = 1 / typical magnitude
CART_TYPES = {
    "pendulum_cart": ("x", "theta", "xdot", "thetadot"),
    "bare_cart": ("x", "xdot"),
}
FEATURE_SCALES = {"e": 1.0 / 0.05, "theta": 1.0 / 0.05, "xdot": 1.0 / 0.2, "thetadot": 1.0 / 1.0, "z": 1.0 / 0.05}
FEATURES = {cart: ("e",) + states[1:] + ("z",) for cart, states in CART_TYPES.items()}


def cart_type(state_names) -> str:
    """The cart type of an agent from its nominal model's state names (a ValueError for another model)."""
    names = tuple(state_names)
    for cart, states in CART_TYPES.items():
        if names == states:
            return cart
    raise ValueError(f"the learned policy has a network for state names {list(CART_TYPES.values())}, "
                     f"not {list(names)}")


def feature_sources(cart: str) -> tuple[int, ...]:
    """Where each feature comes from: -1 e = y - r, -2 z, i >= 0 the reading x[i] (the kernel's feat_src)."""
    states = CART_TYPES[cart]
    return tuple(-1 if name == "e" else -2 if name == "z" else states.index(name) for name in FEATURES[cart])


@dataclass(frozen=True)
class Network:
    """One cart type's network: W1 (H, m), b1 (H,), w2 (H,), b2 (float), scales (m,)."""

    W1: np.ndarray
    b1: np.ndarray
    w2: np.ndarray
    b2: float
    scales: np.ndarray

    @property
    def hidden(self) -> int:
        return int(self.W1.shape[0])

    @property
    def n_features(self) -> int:
        return int(self.W1.shape[1])

    def n_parameters(self) -> int:
        return self.W1.size + self.b1.size + self.w2.size + 1

    def pre_activation(self, f) -> float:
        """w2 . tanh(W1 f + b1) + b2 (-) for features f (m,), in the kernel's order."""
        a = 0.0
        for row, b, w in zip(self._rows, self._b1, self._w2):
            s = 0.0
            for wk, fk in zip(row, f):  # ordered.dot, inlined
                s = s + wk * fk
            a = a + w * math.tanh(s + b)
        return a + self.b2

    def __post_init__(self) -> None:
        object.__setattr__(self, "_rows", np.asarray(self.W1, dtype=float).tolist())
        object.__setattr__(self, "_b1", np.asarray(self.b1, dtype=float).tolist())
        object.__setattr__(self, "_w2", np.asarray(self.w2, dtype=float).tolist())


def zero_network(cart: str, hidden: int = DEFAULT_HIDDEN) -> Network:
    """All weights zero (u_res = 0: the consensus law) for a cart type."""
    m = len(FEATURES[cart])
    scales = np.array([FEATURE_SCALES[name] for name in FEATURES[cart]])
    return Network(np.zeros((hidden, m)), np.zeros(hidden), np.zeros(hidden), 0.0, scales)


def n_parameters(hidden: int = DEFAULT_HIDDEN) -> int:
    """Length of the flat parameter vector over every cart type (:func:`networks_from_vector`)."""
    return sum(zero_network(cart, hidden).n_parameters() for cart in CART_TYPES)


def networks_from_vector(theta, hidden: int = DEFAULT_HIDDEN) -> dict[str, Network]:
    """The networks of a flat vector: per cart type in :data:`CART_TYPES` order, W1 row-major, b1, w2, b2."""
    theta = np.asarray(theta, dtype=float).reshape(-1)
    if theta.size != n_parameters(hidden):
        raise ValueError(f"a parameter vector of {n_parameters(hidden)} numbers (hidden {hidden}), got {theta.size}")
    out, p = {}, 0
    for cart in CART_TYPES:
        base = zero_network(cart, hidden)
        H, m = base.W1.shape
        W1 = theta[p:p + H * m].reshape(H, m).copy()
        p += H * m
        b1 = theta[p:p + H].copy()
        p += H
        w2 = theta[p:p + H].copy()
        p += H
        b2 = float(theta[p])
        p += 1
        out[cart] = Network(W1, b1, w2, b2, base.scales)
    return out


def vector_from_networks(networks: dict[str, Network]) -> np.ndarray:
    """The inverse of :func:`networks_from_vector`."""
    parts = []
    for cart in CART_TYPES:
        net = networks[cart]
        parts += [net.W1.reshape(-1), net.b1, net.w2, [net.b2]]
    return np.concatenate([np.asarray(p, dtype=float) for p in parts])


def save_weights(path, networks: dict[str, Network], u_max_v: float = DEFAULT_U_MAX_V, metadata: dict | None = None) -> Path:
    """Write the weights file (module docstring) to ``path`` via a temporary file and a rename."""
    path = Path(path)
    arrays = {"u_max_v": np.array([float(u_max_v)]),
              "metadata": np.array(json.dumps(metadata or {}, sort_keys=True, default=str))}
    for cart in CART_TYPES:
        net = networks[cart]
        arrays.update({f"{cart}__W1": net.W1, f"{cart}__b1": net.b1, f"{cart}__w2": net.w2,
                       f"{cart}__b2": np.array([net.b2]), f"{cart}__scales": net.scales,
                       f"{cart}__features": np.array(FEATURES[cart])})
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp.npz")
    np.savez(tmp, **arrays)
    tmp.replace(path)
    return path


def load_weights(path) -> tuple[dict[str, Network], float, dict]:
    """(networks by cart type, u_max (V), metadata) of a weights file; a one-line ValueError if it
    is missing, unreadable or of the wrong shapes."""
    path = Path(path).expanduser()
    if not path.is_file():
        raise ValueError(f"weights: no file {path} (the learned policy's .npz; default {SHIPPED_WEIGHTS})")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
    except Exception as error:  # noqa: BLE001 - any unreadable file is the same user error
        raise ValueError(f"weights: {path} is not a readable .npz ({type(error).__name__}: {error})") from None
    networks = {}
    try:
        u_max = float(np.asarray(arrays["u_max_v"], dtype=float).reshape(()))
        for cart in CART_TYPES:
            m = len(FEATURES[cart])
            W1 = np.asarray(arrays[f"{cart}__W1"], dtype=float)
            b1 = np.asarray(arrays[f"{cart}__b1"], dtype=float).reshape(-1)
            w2 = np.asarray(arrays[f"{cart}__w2"], dtype=float).reshape(-1)
            b2 = np.asarray(arrays[f"{cart}__b2"], dtype=float).reshape(-1)
            scales = np.asarray(arrays[f"{cart}__scales"], dtype=float).reshape(-1)
            features = tuple(str(s) for s in np.asarray(arrays[f"{cart}__features"]).reshape(-1))
            H = W1.shape[0] if W1.ndim == 2 else -1
            if (W1.ndim != 2 or W1.shape[1] != m or H < 1 or b1.shape != (H,) or w2.shape != (H,) or b2.shape != (1,)
                    or scales.shape != (m,) or features != FEATURES[cart]):
                raise ValueError(f"{cart}: W1 {W1.shape}, b1 {b1.shape}, w2 {w2.shape}, b2 {b2.shape}, scales "
                                 f"{scales.shape}, features {features}; expected W1 (H, {m}), b1 (H,), w2 (H,), "
                                 f"b2 (1,), scales ({m},), features {FEATURES[cart]}")
            if not all(np.isfinite(a).all() for a in (W1, b1, w2, b2, scales)):
                raise ValueError(f"{cart}: a weight is not finite")
            networks[cart] = Network(W1, b1, w2, float(b2[0]), scales)
        metadata = json.loads(str(arrays.get("metadata", np.array("{}"))))
    except KeyError as error:
        raise ValueError(f"weights: {path} lacks the array {error.args[0]!r} (see mjbench/laws/learned.py)") from None
    except ValueError as error:
        raise ValueError(f"weights: {path}: wrong shapes or values ({error})") from None
    if not (math.isfinite(u_max) and u_max > 0.0):
        raise ValueError(f"weights: {path}: u_max_v must be a finite number > 0, got {u_max}")
    return networks, u_max, metadata


class ResidualPolicy:
    """One agent's residual policy (module docstring), from its context alone.

    Args:
        context: the agent's :class:`~mjbench.laws.api.AgentContext` (own gains K1 (1, n), K2,
            C (1, n), in-neighbour weights, k_i, period).
        network: its cart type's :class:`Network`.
        gain_v: g = residual_scale * u_max (V), the bound of |u_res|.

    ``act(observation)`` (the env's unpadded observation, ``message="output"``) and
    ``control(x, messages, y0)`` return the voltage (V) and advance z; ``reset()`` sets z = 0.
    """

    def __init__(self, context: AgentContext, network: Network, gain_v: float):
        self.context = context
        self.network = network
        self.gain_v = float(gain_v)
        self.consensus = ConsensusLaw()  # its K1, K2, C, feedforward = K1 C^T and z are this policy's
        self.consensus.setup(context)
        self.cart = cart_type(context.state_names)
        self.sources = feature_sources(self.cart)
        self.scales = network.scales.tolist()
        self._split = (context.n_states, len(context.in_neighbours), context.hears_leader)
        self.reset()

    K1 = property(lambda self: self.consensus.K1)
    K2 = property(lambda self: self.consensus.K2)
    C = property(lambda self: self.consensus.C)
    feedforward = property(lambda self: self.consensus.feedforward)
    z = property(lambda self: self.consensus.z)

    def reset(self) -> None:
        self.consensus.z = 0.0
        self.r = 0.0
        self.y = 0.0
        self.u_res = 0.0

    def features(self, x, e: float, z: float) -> list[float]:
        """f_k = v_k * s_k: v = e, z or the reading x[i] (:func:`feature_sources`)."""
        out = []
        for source, scale in zip(self.sources, self.scales):
            v = e if source == -1 else z if source == -2 else float(x[source])
            out.append(v * scale)
        return out

    def control(self, x, messages, leader) -> float:
        """u_i (V) from the readings x (n,), the in-neighbours' messages and y0 (None if not heard);
        advances z; keeps y (the message), r (the target) and u_res."""
        u, y, r = self.consensus.control(x, messages, leader)
        f = self.features(x, y - r, self.consensus.z)
        u_res = self.gain_v * math.tanh(self.network.pre_activation(f))
        u = u + u_res
        self.consensus.advance(y, r)
        self.r, self.y, self.u_res = r, y, u_res
        return u

    def act(self, observation) -> float:
        """The voltage (V) for the env's observation [readings (n) | messages (d) | y0 if heard]."""
        n, d, hears_leader = self._split
        values = np.asarray(observation, dtype=np.float64).reshape(-1)
        leader = float(values[n + d]) if hears_leader else None
        return self.control(values[:n], tuple(float(m) for m in values[n:n + d]), leader)


class LearnedPolicyLaw(Law):
    """The residual policy of ``mjbench train`` as a law (module docstring).

    Settings:
        weights: path of the weights file (.npz), default the shipped one
            (mjbench/laws/data/learned_policy.npz).
        residual_scale: k (-), multiplies the residual: g = k u_max (default 1.0; 0 is the
            consensus law).
    """

    name = "learned"
    kind = "learned"
    summary = "learned: consensus + a CMA-ES-trained residual MLP per cart type, u_res = g tanh(w2.tanh(W1 f + b1) + b2)"
    fields = (
        LogField("z", "m s", "integrator of y_i - r_i"),
        LogField("r_m", "m", "target r_i: weighted average of the received outputs (and y0)"),
        LogField("u_res_v", "V", "the learned residual voltage"),
    )
    tunables = (Tunable("residual_scale", 0.0, 2.0, description="multiplies the learned residual voltage (-)"),)

    def __init__(self, weights: str | None = None, residual_scale: float = 1.0):
        if isinstance(residual_scale, bool) or not isinstance(residual_scale, (int, float)) \
                or not math.isfinite(residual_scale) or residual_scale < 0.0:
            raise ValueError(f"residual_scale must be a finite number >= 0, got {residual_scale!r}")
        path = SHIPPED_WEIGHTS if weights in (None, "") else Path(str(weights)).expanduser()
        self.networks, self.u_max_v, self.metadata = load_weights(path)
        self.weights = str(path)
        self.residual_scale = float(residual_scale)
        self._settings = {"weights": None if weights in (None, "") else str(weights),
                          "residual_scale": self.residual_scale}

    def setup(self, context: AgentContext) -> None:
        self.context = context
        try:
            cart = cart_type(context.state_names)
        except ValueError as error:
            raise ValueError(f"law 'learned', agent {context.name!r}: {error}") from None
        self.policy = ResidualPolicy(context, self.networks[cart], self.residual_scale * self.u_max_v)

    # what the compiled kernel reads (mjbench/fast/layout.py)
    K1 = property(lambda self: self.policy.K1)
    K2 = property(lambda self: self.policy.K2)
    C = property(lambda self: self.policy.C)
    feedforward = property(lambda self: self.policy.feedforward)
    z = property(lambda self: self.policy.z)
    r = property(lambda self: self.policy.r)

    def step(self, inputs: Inputs) -> Command:
        p = self.policy
        u = p.control(inputs.measurement, inputs.neighbour_messages, inputs.leader_message)
        return Command(u, p.y, p.r)

    def log(self) -> dict:
        p = self.policy
        return {"z": p.z, "r_m": p.r, "u_res_v": p.u_res}


__all__ = ["CART_TYPES", "FEATURES", "LearnedPolicyLaw", "Network", "ResidualPolicy", "SHIPPED_WEIGHTS",
           "load_weights", "networks_from_vector", "save_weights", "vector_from_networks", "zero_network"]
