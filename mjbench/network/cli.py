"""``mjbench network SCENARIO --out DIR``: the Chapter 3 network (simulation, closed forms, figures).

Wire it into the main parser with ``register_network_command(subparsers)``; the handler returns
the exit code (0 = done and every check passed, 1 = a check failed, e.g. the simulation does not
match Theorem 1). Bad input raises :class:`mjbench.errors.MjbenchInputError`, which the main CLI
prints as one line (exit 2) before anything is written.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from mjbench.errors import MjbenchInputError


def register_network_command(subparsers) -> argparse.ArgumentParser:
    """Add the ``network`` subcommand to an ``argparse`` subparsers object; returns its parser."""
    parser = subparsers.add_parser(
        "network",
        help="simulate a Chapter 3 network (misbehaving agent, PI driver); write steady_state.json and figures",
        description="Simulate a kind: network scenario (thesis Ch. 3), evaluate Theorems 1-2 and Corollaries 1, 3, "
        "and write DIR/steady_state.json, report.json, trajectories.npz, trajectories.png, graph.png "
        "(and placement.json when the scenario has a placement section).",
    )
    parser.add_argument("scenario", help="network scenario YAML file, or a built-in name such as network/thesis_fig37_driver5 (mjbench scenarios --kind network)")
    parser.add_argument(
        "--set", dest="overrides", action="append", default=[], metavar="KEY.PATH=VALUE",
        help="override a scenario key; the value is parsed as YAML, never evaluated (repeatable)",
    )
    parser.add_argument("--out", help="output folder (default runs/network/NAME)")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument(
        "--place", type=int, metavar="K",
        help="also place K drivers (same as --set placement.drivers=K; misbehaving set and mode from the scenario)",
    )
    parser.set_defaults(handler=command_network)
    return parser


def command_network(args: argparse.Namespace) -> int:
    """Handler: load, run, write, print a summary. Returns the exit code."""
    from mjbench.network.loader import load_network_scenario
    from mjbench.network.run import run_network, write_network_run

    overrides = list(args.overrides)
    if args.no_figures:
        overrides.append("output.figures=false")
    if args.place is not None:
        if args.place < 1:
            raise MjbenchInputError(f"--place {args.place}: give a number of drivers >= 1")
        overrides.append(f"placement.drivers={args.place}")
    scenario = load_network_scenario(args.scenario, overrides)
    out = Path(args.out or f"runs/network/{scenario.name}")
    if out.exists() and not out.is_dir():
        raise MjbenchInputError(f"--out {out}: exists and is not a folder; give a folder for the results")
    run = run_network(scenario)
    write_network_run(run, out)
    print(format_summary(run))
    print(f"wrote {out}/steady_state.json, report.json, trajectories.npz"
          + (", trajectories.png, graph.png" if scenario.output.figures else "")
          + (", placement.json" if run.placement is not None else ""))
    return 0 if not failed_checks(run) else 1


def failed_checks(run) -> list[str]:
    """Names of the internal consistency checks that failed (empty = all good)."""
    rep, bad = run.report, []
    if "theorem1" in rep:
        t1 = rep["theorem1"]
        scale = 1.0 + max(abs(v) for v in t1["x_star"].values())
        if t1["eq320_max_difference"] > 1e-8 * scale:
            bad.append("Theorem 1 vs (3.20)")
        if t1["grounded_laplacian_max_difference"] > 1e-8 * scale:
            bad.append("Theorem 1 vs grounded Laplacian")
        if t1["simulation_settled"] and t1["simulated_max_difference"] > 1e-6 * scale:
            bad.append("simulation vs Theorem 1")
    if not rep.get("lemma1", {"hurwitz": True})["hurwitz"]:
        bad.append("Lemma 1 (A_g Hurwitz)")
    if rep.get("theorem2") and rep["theorem2"]["max_difference_to_theorem1"] > 1e-8 * (1 + abs(rep["deviation"]["max"])):
        bad.append("Theorem 2 vs Theorem 1")
    if "corollary1" in rep and not rep["corollary1"].get("bound_holds", True):
        bad.append("Corollary 1 bound")
    if "uncontrolled" in rep and rep["uncontrolled"]["average_max_difference"] > 1e-6 * (1 + abs(rep["uncontrolled"]["average_final"])):
        bad.append("average vs (3.6)")
    return bad


def format_summary(run) -> str:
    """A short human-readable summary of a run."""
    rep, st = run.report, run.steady_state
    lines = [f"{rep['scenario']}: {rep['graph']['nodes']} agents, {rep['graph']['edges']} edges"
             f"{' (tree)' if rep['graph']['is_tree'] else ''}; drivers {rep['drivers'] or 'none'}, misbehaving {rep['misbehaving']}; "
             f"{rep['integrator']['method']} integration over {rep['integrator']['duration_s']:g} s"]
    if "uncontrolled" in rep:
        u = rep["uncontrolled"]
        lines.append(f"no control input: average {u['average_final']:.6g} (eq. 3.6 predicts {u['average_predicted_eq36']:.6g}); "
                     f"x(t) grows without bound")
    else:
        l1 = rep["lemma1"]
        lines.append(f"Lemma 1: A_g {'Hurwitz' if l1['hurwitz'] else 'NOT Hurwitz'}, slowest mode {l1['max_real_part']:.4g} 1/s")
        groups: dict[float, list[int]] = {}
        for label, v in st["theorem1"].items():
            groups.setdefault(round(v, 9), []).append(int(label))
        lines.append("Theorem 1 x* (at the final inputs): " + "; ".join(
            f"{v:.6g} on {sorted(members)}" for v, members in sorted(groups.items(), reverse=True)))
        t1 = rep["theorem1"]
        lines.append(f"simulated vs Theorem 1: max |x(T) - x*| = {t1['simulated_max_difference']:.3g}"
                     f"{'' if t1['simulation_settled'] else ' (inputs not constant or run too short: not a steady state)'}")
        if st["theorem2"] is not None:
            lines.append(f"Theorem 2 (tree) = Theorem 1 to {rep['theorem2']['max_difference_to_theorem1']:.2g}")
        lines.append(f"largest deviation |x* - c| = {st['max_deviation']:.6g} at {st['argmax']}")
        if "corollary1" in rep and "bound_holds" in rep["corollary1"]:
            c1 = rep["corollary1"]
            lines.append(f"Corollary 1: bound on |x - x_ref| {'holds' if c1['bound_holds'] else 'VIOLATED'} "
                         f"(min margin {c1['bound_margin_min']:.3g})")
    if run.placement is not None:
        p = run.placement
        lines.append(f"placement ({p['drivers']} driver(s), {p['mode']}, {p['method']}): best {p['best']['drivers']} "
                     f"with max deviation {p['best']['max_deviation']:.6g}")
        for entry in p["ranking"][:5]:
            lines.append(f"    {entry['drivers']}: {entry['max_deviation']:.6g}")
    bad = failed_checks(run)
    if bad:
        lines.append("FAILED checks: " + ", ".join(bad))
    return "\n".join(lines)
