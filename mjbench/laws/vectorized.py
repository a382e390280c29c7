"""A vectorized law run alone: the per-agent API around a law that steps R runs at once.

A law with ``vectorized = True`` (:mod:`mjbench.laws.api`) takes inputs with a leading run
axis. Run alone (``run_scenario``, ``mjbench run``, compare, the logs, the figures) it goes
through the reference dispatcher like any law, wrapped by :func:`one_run`: each period its
inputs are shaped (1, ...) (readings (1, n), messages (1, n_in), y0 (1,) or None), and
element 0 of its outputs and of its log fields is taken. So every pipeline that runs a plain
law runs a vectorized one unchanged, with the very arithmetic the lockstep path
(:mod:`mjbench.batch.lockstep`) runs it with for R runs.
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np

from mjbench.laws.api import Command, Inputs, Law, LawError, law_label


def is_vectorized(law) -> bool:
    """Whether a law (instance or class) declares ``vectorized = True``."""
    cls = law if isinstance(law, type) else type(law)
    return bool(getattr(cls, "vectorized", False))


def one_run(law: Law) -> Law:
    """The per-agent law that runs the set-up vectorized ``law`` for one run (R = 1)."""
    return _row_class(type(law))(law)


def row_of(value, what: str, shape: tuple = ()):
    """Element 0 of ``value`` broadcast to (1, *shape): a float for ``shape == ()``, else an
    array of ``shape``. A LawError names ``what`` if it does not broadcast."""
    if not shape and type(value) is np.ndarray and value.shape == (1,):  # the usual case, fast
        return float(value[0])
    try:
        row = np.broadcast_to(np.asarray(value, dtype=float), (1, *shape))[0]
    except (TypeError, ValueError) as error:
        raise LawError(f"{what}: expected an array of shape (R{''.join(f', {k}' for k in shape)}) with R = 1, "
                       f"got {np.shape(value)} ({error})") from None
    return float(row) if not shape else row.copy()


def context_key(context) -> tuple:
    """A hashable key of an :class:`~mjbench.laws.api.AgentContext`, equal for equal contexts
    (arrays by shape and bytes): runs whose agents have equal keys can share one vectorized law
    instance per agent (:mod:`mjbench.batch.lockstep`)."""
    return tuple((f.name, _hashable(getattr(context, f.name))) for f in dataclasses.fields(context))


def context_difference(a, b) -> str:
    """"" if two agent contexts are equal (:func:`context_key`), else the first field that differs."""
    if a is None or b is None:
        return "the agent is missing"
    for f in dataclasses.fields(a):
        if _hashable(getattr(a, f.name)) != _hashable(getattr(b, f.name)):
            return f"its {f.name}"
    return ""


def _hashable(value):
    if isinstance(value, np.ndarray):
        return ("array", value.shape, str(value.dtype), value.tobytes())
    if isinstance(value, (tuple, list)):
        return tuple(_hashable(v) for v in value)
    return value


class OneRun(Law):
    """A vectorized law as a per-agent law (module docstring); made by :func:`one_run`."""

    def __init__(self, law: Law):
        self.law = law
        self.context = getattr(law, "context", None)  # set by Law.setup (a setup of its own may not keep it)
        n = self.context.n_states if self.context is not None else 0
        agents = len(getattr(self.context, "all_agents", ())) or 1
        self._shapes = {f.name: (() if f.resolved_size(n, agents) == 1 else (f.resolved_size(n, agents),))
                        for f in type(law).fields}
        if hasattr(law, "adaptation_on"):
            self.adaptation_on = law.adaptation_on

    def setup(self, context) -> None:
        self.law.setup(context)
        self.context = context

    def initial_message(self) -> float:
        return row_of(self.law.initial_message(), f"law {law_label(self.law)!r}: initial_message()")

    def step(self, inputs: Inputs) -> Command:
        measurement = inputs.measurement.reshape(1, -1)
        messages = np.array((inputs.neighbour_messages,), dtype=float)
        messages.flags.writeable = False
        leader = None if inputs.leader_message is None else np.array((inputs.leader_message,))
        everyone = None if inputs.all_measurements is None else tuple(m.reshape(1, -1) for m in inputs.all_measurements)
        command = self.law.step(Inputs(inputs.time_s, measurement, messages, leader, everyone))
        where = f"law {law_label(self.law)!r}, agent {getattr(self.context, 'name', '?')!r}, t = {inputs.time_s:.3f} s: step()"
        try:
            voltage, message, *rest = command
        except (TypeError, ValueError):
            raise LawError(f"{where} must return Command(voltage_v, message[, reference_m]), got "
                           f"{type(command).__name__}") from None
        reference = rest[0] if rest else None
        return Command(row_of(voltage, f"{where} voltage_v"), row_of(message, f"{where} message"),
                       None if reference is None else row_of(reference, f"{where} reference_m"))

    def log(self) -> dict:
        shapes = self._shapes
        return {key: row_of(value, f"law {law_label(self.law)!r}: log() field {key!r}", shapes.get(key, ()))
                for key, value in self.law.log().items()}

    def get_state(self):
        return self.law.get_state()

    def set_state(self, state) -> None:
        self.law.set_state(state)

    def settings(self) -> dict:
        return self.law.settings()

    def __reduce__(self):
        return one_run, (self.law,)


@functools.lru_cache(maxsize=None)
def _row_class(cls: type) -> type:
    """OneRun with the law class's name, fields and information, so the dispatcher, the
    recorder and the log label it as the law itself."""
    return type(f"{cls.__name__}OneRun", (OneRun,), {
        "name": law_label(cls), "summary": getattr(cls, "summary", ""), "fields": tuple(getattr(cls, "fields", ())),
        "information": getattr(cls, "information", "local"), "tunables": tuple(getattr(cls, "tunables", ())),
        "__module__": __name__,
    })


__all__ = ["OneRun", "context_difference", "context_key", "is_vectorized", "one_run", "row_of"]
