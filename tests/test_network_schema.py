"""The kind: network scenario schema, signals, generators, and bad input (one line, exit 2, nothing written)."""

from pathlib import Path

import numpy as np
import pytest

from mjbench.errors import MjbenchInputError
from mjbench.network import graphs as G
from mjbench.network.loader import load_network_scenario, load_network_text
from mjbench.network.model import build_graph, initial_state, system_from_scenario
from mjbench.network.run import run_network
from mjbench.network.signals import Signal

SCENARIOS = Path(__file__).resolve().parent.parent / "scenarios" / "network"
BASE = "kind: network\ngraph: {edges: [[1, 2], [2, 3]]}\ndriver: 1\nmisbehaving: 3\n"


def _error(text, overrides=()):
    with pytest.raises(MjbenchInputError) as info:
        s = load_network_text(text, source="n.yaml", overrides=overrides)
        run_network(s)
    return str(info.value)


def test_every_shipped_scenario_validates():
    files = sorted(SCENARIOS.glob("*.yaml"))
    assert len(files) >= 10
    for path in files:
        scenario = load_network_scenario(path)
        system = system_from_scenario(scenario)
        assert system.n >= 2


@pytest.mark.parametrize(
    "text, expected",
    [
        (BASE + "gama1: 2", "n.yaml: gama1: unknown key; allowed here: kind, name, description, graph, driver"),
        (BASE + "gamma1: 0", "n.yaml: gamma1: Input should be greater than 0"),
        (BASE + "gamma1: '2'", "n.yaml: gamma1: Input should be a valid number"),
        (BASE + "graph: {edges: [[1, 2]], generator: {type: path, n: 3}}", "give exactly one of edges"),
        (BASE + "graph: {generator: {type: lattice, n: 3}}", "graph.generator: type 'lattice' is not one of: path, star, ring, grid, random_tree, random_connected"),
        (BASE + "graph: {generator: {type: path, n: 3, m: 2}}", "graph.generator.m: unknown key; allowed here: type, n"),
        (BASE + "graph: {edges: [[1, 2, 3]]}", "edges[0] must be a pair"),
        (BASE + "graph: {edges: [[1, 1], [1, 3]]}", "self-loop"),
        (BASE + "graph: {edges: [[1, 2], [2, 1], [2, 3]]}", "edge [2, 1] is listed twice"),
        (BASE + "graph: {edges: [[1, 2], [3, 4]]}", "graph: is not connected (2 components"),
        (BASE + "driver: 7", "driver: node 7 is not in the graph; its nodes are 1..3"),
        (BASE + "driver: [1, 1]", "repeats a node"),
        (BASE + "misbehaving: []", "misbehaving: name at least one agent"),
        (BASE + "disturbance: {type: sine, amplitud: 1}", "disturbance.0.amplitud: unknown key"),
        (BASE + "disturbance: {type: chirp}", "disturbance.0: type 'chirp' is not one of: constant, step"),
        (BASE + "disturbance: {value: 1}", "disturbance.0: needs a type: key (constant, step, sine, ramp"),
        (BASE + "command: {type: piecewise_linear, points: [[2, 0], [1, 1]]}", "strictly increasing times"),
        (BASE + "disturbance: [1, {type: step, value: 1, time_s: -1}]", "disturbance.1.time_s: Input should be greater than or equal to 0"),
        (BASE + "disturbance_by_node: {2: 1.0}", "disturbance_by_node names [2], which are not misbehaving agents [3]"),
        (BASE + "initial_state: {x: {type: values, values: {1: 0.5}}}", "give a value for every node; missing [2, 3]"),
        (BASE + "duration_s: 0", "duration_s: Input should be greater than 0"),
        (BASE + "integrator: {method: rk4}", "integrator.method: Input should be 'exact' or 'adaptive'"),
        ("kind: cart\n", "kind: 'cart'; a Chapter 3 network scenario starts with kind: network"),
        ("graph: {}\n", "kind: is missing"),
        ("[1, 2]", "must be a mapping"),
        ("kind: network\ngraph: [", "malformed YAML at line"),
        ("kind: network\nx: !!python/object/apply:os.system [echo hi]", "malformed YAML"),
        (BASE, None),
    ],
)
def test_bad_scenarios_are_refused_with_the_key_path(text, expected):
    if expected is None:
        load_network_text(text, source="n.yaml")
        return
    message = _error(text)
    assert expected in message, message
    assert "Traceback" not in message


def test_overrides_use_the_main_cli_syntax():
    s = load_network_text(BASE, overrides=["gamma1=2.5", "graph.generator={type: star, n: 6}", "graph.edges=null",
                                           "disturbance=[1, {type: sine, amplitude: 1}]"])
    assert s.gamma1 == 2.5
    assert build_graph(s.graph).n == 6
    assert Signal(s.disturbance)(np.pi / 2) == pytest.approx(2.0)
    assert "expected key.path=value" in _error(BASE, ["gamma1"])


def test_yaml_12_numbers_and_bools():
    s = load_network_text(BASE + "duration_s: 1e3\noutput: {figures: false}\n")
    assert s.duration_s == 1000.0 and s.output.figures is False
    assert "output.figures: Input should be a valid boolean" in _error(BASE + "output: {figures: off}\n")


def test_seeded_initial_states_and_generators_are_reproducible():
    s = load_network_text(BASE + "graph: {generator: {type: random_connected, n: 12, extra_edges: 5, seed: 4}}\nseed: 9\n")
    g1, g2 = build_graph(s.graph), build_graph(s.graph)
    assert g1.edges == g2.edges and len(g1.edges) == 16 and g1.is_connected
    sys1 = system_from_scenario(s, g1)
    np.testing.assert_array_equal(initial_state(s, sys1), initial_state(s, sys1))
    other = load_network_text(BASE + "seed: 10\n")
    assert not np.array_equal(initial_state(other, system_from_scenario(other)),
                              initial_state(load_network_text(BASE), system_from_scenario(load_network_text(BASE))))


def test_generators():
    assert G.path_graph(5).is_tree and len(G.path_graph(5).edges) == 4
    star = G.star_graph(6)
    assert star.is_tree and star.adjacency[0].sum() == 5
    ring = G.ring_graph(7)
    assert not ring.is_tree and (ring.adjacency.sum(axis=1) == 2).all() and not ring.bridges
    grid = G.grid_graph(3, 4)
    assert grid.n == 12 and len(grid.edges) == 17 and grid.distance_matrix[0, 11] == 5
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 10, 40):
        tree = G.random_tree(n, rng)
        assert tree.is_tree and tree.n == n
        assert len(tree.bridges) == n - 1
    assert G.Graph.from_edges(G.prufer_edges([4, 4, 4, 5], 6)).adjacency[3].sum() == 4


def test_signals_values_jumps_integrals_and_segment_forms():
    from mjbench.network import schema as S

    terms = [S.ConstantTerm(type="constant", value=1.0),
             S.StepTerm(type="step", value=2.0, time_s=3.0),
             S.SineTerm(type="sine", amplitude=0.5, frequency_rad_s=2.0, phase_rad=0.3, start_s=1.0, end_s=6.0),
             S.RampTerm(type="ramp", slope=-0.2, time_s=4.0),
             S.PiecewiseConstantTerm(type="piecewise_constant", points=[[2.0, 1.0], [5.0, -1.0]]),
             S.PiecewiseLinearTerm(type="piecewise_linear", points=[[0.5, 0.0], [2.5, 4.0], [7.0, 1.0]])]
    sig = Signal(terms)
    assert sig.breakpoints(10.0) == [0.5, 1.0, 2.0, 2.5, 3.0, 4.0, 5.0, 6.0, 7.0]
    jumps = dict(sig.jumps(10.0))
    assert jumps[3.0] == pytest.approx(2.0) and jumps[2.0] == pytest.approx(1.0) and jumps[5.0] == pytest.approx(-2.0)
    assert jumps[1.0] == pytest.approx(0.5 * np.sin(2.3)) and jumps[6.0] == pytest.approx(-0.5 * np.sin(12.3))
    assert 4.0 not in jumps and 2.5 not in jumps  # kinks, not jumps
    t = np.linspace(0, 10, 20001)
    # the exact integral against a fine trapezoid, and the segment forms against the values
    np.testing.assert_allclose(sig.integral(t), np.concatenate([[0], np.cumsum(np.diff(t) * 0.5 * (sig(t)[1:] + sig(t)[:-1]))]), atol=2e-3)
    edges = [0.0, *sig.breakpoints(10.0), 10.0]
    for a, b in zip(edges, edges[1:]):
        form = sig.segment_form(a, b)
        tt = np.linspace(a, b, 7)[:-1]
        value = form.a0 + form.a1 * (tt - a) + sum(al * np.sin(w * tt) + be * np.cos(w * tt) for w, (al, be) in form.trig.items())
        np.testing.assert_allclose(value, sig(tt), atol=1e-12)
    mid = np.array([1.7, 3.3, 4.5, 6.5])
    h = 1e-6
    np.testing.assert_allclose(sig.derivative(mid), (sig(mid + h) - sig(mid - h)) / (2 * h), atol=1e-6)
    assert sig.derivative_bound() >= np.abs(sig.derivative(t)).max() - 1e-12


def _cli(argv):
    """``mjbench.cli.main`` itself (the real parser and error handling): (exit code, stderr)."""
    import contextlib
    import io

    from mjbench.cli import main

    err = io.StringIO()
    with contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


def _one_line(stderr: str) -> str:
    """The single line the CLI printed, with no traceback."""
    assert "Traceback" not in stderr and stderr.endswith("\n") and stderr.count("\n") == 1, stderr
    return stderr[:-1]


def test_cli_bad_input_writes_nothing(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text(BASE + "driver: 42\n")
    out = tmp_path / "out"
    code, err = _cli(["network", str(bad), "--out", str(out)])
    assert code == 2 and _one_line(err) == "mjbench network: error: driver: node 42 is not in the graph; its nodes are 1..3"
    assert not out.exists()
    missing = tmp_path / "missing.yaml"
    code, err = _cli(["network", str(missing), "--out", str(out)])
    assert code == 2 and _one_line(err).startswith(f"mjbench network: error: {missing}: network scenario file not found, ")
    assert not out.exists()
    fig37 = SCENARIOS / "thesis_fig37_driver5.yaml"
    code, err = _cli(["network", str(fig37), "--out", str(out), "--set", "gamma2=-1"])
    assert code == 2 and _one_line(err) == f"mjbench network: error: {fig37}: gamma2: Input should be greater than 0 (got -1)"
    assert not out.exists()
    (tmp_path / "afile").write_text("x")
    code, err = _cli(["network", str(fig37), "--out", str(tmp_path / "afile")])
    assert code == 2
    assert _one_line(err) == f"mjbench network: error: --out {tmp_path / 'afile'}: exists and is not a folder; give a folder for the results"
    assert (tmp_path / "afile").read_text() == "x"


def test_cli_place_option_and_no_figures(tmp_path, capsys):
    out = tmp_path / "o"
    code, err = _cli(["network", str(SCENARIOS / "thesis_fig39_driver9.yaml"), "--out", str(out), "--no-figures",
                      "--place", "2", "--set", "output.samples=3"])
    assert code == 0 and "Traceback" not in err
    assert (out / "placement.json").exists() and not (out / "graph.png").exists()
    printed = capsys.readouterr().out
    assert "placement (2 driver(s), any_one, exact)" in printed
