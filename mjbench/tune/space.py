"""A law's declared tunables (:attr:`mjbench.laws.Law.tunables`) as an Optuna search space."""

from __future__ import annotations

from mjbench.errors import MjbenchInputError


def search_space(law_class, fixed: dict) -> tuple[dict, dict]:
    """``(distributions, defaults)``: an Optuna distribution and the untuned default (the
    ``__init__`` default) per tunable that ``fixed`` (settings given with ``--law NAME:key=value``)
    does not set. MjbenchInputError for a law without tunables."""
    import optuna

    from mjbench.laws.registry import law_tunables

    declared = law_tunables(law_class)
    name = getattr(law_class, "name", law_class.__name__)
    if not declared:
        raise MjbenchInputError(f"--law {name}: the law declares no tunables (class attribute tunables = "
                                f"(Tunable(...), ...)); 'mjbench laws --tunables' lists the laws that do")
    distributions, defaults = {}, {}
    for key, (tunable, default) in declared.items():
        if key in fixed:
            continue
        if tunable.integer:
            distributions[key] = optuna.distributions.IntDistribution(int(tunable.low), int(tunable.high), log=tunable.log)
            defaults[key] = int(default)
        else:
            distributions[key] = optuna.distributions.FloatDistribution(float(tunable.low), float(tunable.high), log=tunable.log)
            defaults[key] = float(default)
    if not distributions:
        raise MjbenchInputError(f"--law {name}: every tunable is fixed by the --law settings; nothing is left to tune")
    return distributions, defaults


def describe_space(distributions: dict) -> dict:
    """A JSON-able description: ``{name: {"low", "high", "log", "integer"}}``."""
    import optuna

    return {name: {"low": d.low, "high": d.high, "log": bool(d.log),
                   "integer": isinstance(d, optuna.distributions.IntDistribution)}
            for name, d in distributions.items()}
