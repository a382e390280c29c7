"""``mjbench report``: one self-contained HTML page for a run, compare, suite or tune folder.

Real outputs (12 s runs: a compare, a run with a small clip when there is off-screen GL, a
two-law suite) are written once; the page of each is checked for content (every figure's
bytes embedded, the table's values equal to metrics.json's as formatted, every logged event
listed, the scenario text, nothing loaded from elsewhere) and, when Chromium (the system's
package, /usr/bin/chromium) and playwright are installed, in headless Chromium: no console
error or page error, no request that is not the page itself or a data: URI, every figure
decoded (naturalWidth > 0), the table's rows, the leaderboard sorted by a click on a header.
Hand-made folders (no simulation) check the suite page's rank against leaderboard.json's and a
tune folder's page (tuned.yaml, trials.csv, history.png).
"""

from __future__ import annotations

import base64
import html
import json
import os
import shutil
import subprocess
import sys
import tempfile
from html.parser import HTMLParser
from pathlib import Path

import pytest

from mjbench.io import html_report
from mjbench.io.html_report import REPORT_COLUMNS, folder_kind, write_report, write_report_page
from mjbench.io.replay import read_log

REPO = Path(__file__).resolve().parents[1]
SHORT = ["--set", "duration=12"]
CHROMIUM_FLAGS = ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
                  "--disable-background-networking", "--disable-component-update", "--disable-sync"]
SUITE_YAML = """\
name: tiny
description: two laws, one scenario, one seed (tests/test_html_report.py)
duration: 12.0
seeds: [0]
baseline: adaptive_off
scenarios:
  - {{name: paper, scenario: {paper}, description: "the paper experiment"}}
laws:
  - adaptive_off
  - adaptive_on
"""


def _cli(*args, cwd=REPO):
    return subprocess.run([sys.executable, "-m", "mjbench.cli", *args], cwd=cwd, capture_output=True, text=True)


def _gl_works() -> bool:
    from mjbench.io import video
    from mjbench.io.video import RenderUnavailable

    try:
        video.probe_gl_backend()
        return True
    except RenderUnavailable:
        return False


@pytest.fixture(scope="module")
def outputs(tmp_path_factory):
    """{"compare", "run", "suite"}: folders written by the real commands (12 s runs)."""
    root = tmp_path_factory.mktemp("report")
    done = _cli("compare", "scenarios/paper.yaml", *SHORT, "--out", str(root / "compare"))
    assert done.returncode == 0, done.stderr
    video = ["--video", "--fps", "5", "--size", "160x120"] if _gl_works() else []
    done = _cli("run", "scenarios/paper.yaml", *SHORT, "--out", str(root / "run"), *video)
    assert done.returncode == 0, done.stderr
    suite = root / "tiny.yaml"
    suite.write_text(SUITE_YAML.format(paper=json.dumps(str(REPO / "scenarios" / "paper.yaml"))), encoding="utf-8")
    done = _cli("suite", str(suite), "--out", str(root / "suite"), "--jobs", "1")
    assert done.returncode == 0, done.stderr
    folders = {"compare": root / "compare", "run": root / "run", "suite": root / "suite"}
    written_by_the_commands.update({kind: (folder / "report.html").is_file() for kind, folder in folders.items()})
    return folders


written_by_the_commands: dict[str, bool] = {}  # whether compare and suite wrote DIR/report.html themselves


# ----------------------------------------------------------------------------- reading the page


class _Tables(HTMLParser):
    """Every <table id=...>: its rows as lists of (text, attributes) cells; and every data-m cell."""

    def __init__(self):
        super().__init__()
        self.tables, self.cells, self._table, self._row, self._cell = {}, {}, None, None, None
        self.tags = []

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        self.tags.append((tag, attrs))
        if tag == "table":
            self._table = self.tables.setdefault(attrs.get("id", ""), [])
        elif tag == "tr" and self._table is not None:
            self._row = []
        elif tag in ("td", "th") and self._row is not None:
            self._cell = [tag, attrs, ""]

    def handle_data(self, data):
        if self._cell is not None:
            self._cell[2] += data

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._cell is not None:
            kind, attrs, text = self._cell
            self._row.append((text, attrs, kind))
            if "data-m" in attrs:
                self.cells[attrs["data-m"]] = text
            self._cell = None
        elif tag == "tr" and self._row is not None:
            if self._row and self._row[0][2] == "td":
                self._table.append(self._row)
            self._row = None
        elif tag == "table":
            self._table = None


def _parse(text: str) -> _Tables:
    parser = _Tables()
    parser.feed(text)
    return parser


def _outside_pre(text: str) -> str:
    out, rest = [], text
    while "<pre" in rest:
        before, _, after = rest.partition("<pre")
        out.append(before)
        rest = after.partition("</pre>")[2]
    return "".join(out) + rest


def _assert_self_contained(text: str, parsed: _Tables, allowed_links=()):
    """No URL to anywhere: none in the markup (plain text in a <pre>, e.g. a scenario's comment,
    would be allowed, and these scenarios have none), no <script src>, no <link>, no <iframe>
    or <object>, every src a data: URI, every href an anchor on the page (or ``allowed_links``),
    no url(...) or @import in the CSS, and a Content-Security-Policy that forbids other loads."""
    for scheme in ("http://", "https://", "//cdn", "file://"):
        assert scheme not in _outside_pre(text).lower(), scheme
    assert "http://" not in text and "https://" not in text
    for tag, attrs in parsed.tags:
        assert tag not in ("link", "iframe", "object", "embed", "base"), tag
        if tag == "script":
            assert "src" not in attrs
        if "src" in attrs:
            assert attrs["src"].startswith("data:"), (tag, attrs["src"][:60])
        if "href" in attrs:
            assert attrs["href"].startswith("#") or attrs["href"] in allowed_links, attrs["href"]
    style = text.partition("<style>")[2].partition("</style>")[0]
    assert "url(" not in style and "@import" not in style
    assert "default-src 'none'" in text


def _figures_of(folder: Path) -> list[Path]:
    return sorted(folder.rglob("*.png"))


def _assert_figures_embedded(text: str, page, figures: list[Path]):
    assert figures, "the folder has figures"
    assert sorted(page.figures) == figures
    for figure in figures:
        assert base64.b64encode(figure.read_bytes()).decode("ascii") in text, figure


def _assert_metrics(cells: dict, metrics_by_arm: dict):
    count = 0
    for arm, metrics in metrics_by_arm.items():
        for agent, values in metrics["agents"].items():
            for key, _, scale in REPORT_COLUMNS:
                value = values.get(key)
                expected = "-" if value is None else f"{value * scale:.4f}"
                assert cells[f"{agent}/{arm}/{key}"] == expected, (agent, arm, key)
                count += 1
    assert count == len(cells)


def _assert_events(parsed: _Tables, arm: str, log: Path):
    events = read_log(log).events  # the full reader: the report reads the log's index only
    assert events, "every run logs at least its run_end"
    rows = {tuple(text for text, _, _ in row) for row in parsed.tables["events"]}
    for event in events:
        assert (arm, f"{event['time_s']:.3f}", event["kind"], event.get("agent", ""), event.get("detail", "")) in rows, event


# ----------------------------------------------------------------------------- content


def test_compare_report(outputs):
    folder = outputs["compare"]
    assert folder_kind(folder) == "compare"
    path, page = write_report_page(folder)
    assert path == folder / "report.html"
    assert not [p for p in folder.iterdir() if p.name.startswith(".report.html")]  # atomic: no temporary left
    text = path.read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed)
    _assert_figures_embedded(text, page, _figures_of(folder))
    comparison = json.loads((folder / "comparison.json").read_text())["arms"]
    assert list(comparison) == ["adaptive_off", "adaptive_on"]
    _assert_metrics(parsed.cells, comparison)
    agents = list(comparison["adaptive_off"]["agents"])
    assert len(parsed.tables["metrics"]) == 3 * len(agents)  # off, on and on/off per agent
    ratio = {row[0][0]: row[3][0] for row in parsed.tables["metrics"] if row[1][0] == "on/off"}
    for agent in agents:
        off, on = (comparison[a]["agents"][agent]["rms_reference_error_m"] for a in ("adaptive_off", "adaptive_on"))
        assert ratio[agent] == f"{on / off:.3f}"
    for arm in comparison:
        _assert_events(parsed, arm, folder / arm / "run.mcap")
    assert any(row[2][0] == "adaptation_on" and row[0][0] == "adaptive_on" for row in parsed.tables["events"])
    for arm in comparison:  # the first arm's scenario in full, the second's as a diff and in full
        assert html.escape((folder / arm / "scenario.yaml").read_text()) in text
    assert html.escape("-  mode: 'off'") in text and "+  mode: switch" in text
    assert "<video" not in text  # compare renders no clip


def test_run_report_with_clip(outputs):
    folder = outputs["run"]
    assert folder_kind(folder) == "run"
    path, page = write_report_page(folder)
    text = path.read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed)
    _assert_figures_embedded(text, page, _figures_of(folder))
    metrics = json.loads((folder / "metrics.json").read_text())
    _assert_metrics(parsed.cells, {"run": metrics})
    assert len(parsed.tables["metrics"]) == len(metrics["agents"])
    _assert_events(parsed, "run", folder / "run.mcap")
    assert html.escape((folder / "scenario.yaml").read_text()) in text
    run = json.loads((folder / "run.json").read_text())
    assert f"{run['steps']}" in text and run["mujoco_version"] in text
    clip = folder / "clip.mp4"
    if not clip.is_file():
        pytest.skip("no off-screen OpenGL here (MUJOCO_GL egl/osmesa): no clip to embed; the rest was checked")
    assert page.clip == clip and page.clip_embedded
    assert f'src="data:video/mp4;base64,{base64.b64encode(clip.read_bytes()).decode("ascii")}"' in text


def test_a_clip_over_the_limit_is_linked_not_embedded(outputs, tmp_path, monkeypatch):
    folder = tmp_path / "run"
    shutil.copytree(outputs["run"], folder, ignore=shutil.ignore_patterns("timeseries.npz", "report.html"))
    (folder / "clip.mp4").write_bytes(b"\x00" * 5000)  # never decoded: linked only
    monkeypatch.setattr(html_report, "CLIP_EMBED_LIMIT_BYTES", 4000)
    text = write_report(folder).read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed, allowed_links=("clip.mp4",))
    assert "data:video" not in text and '<a href="clip.mp4">' in text and "embedding limit" in text
    elsewhere = tmp_path / "pages" / "deep"
    out = write_report(folder, elsewhere / "mine.html")
    assert out == elsewhere / "mine.html" and not (folder / "mine.html").exists()
    relative = os.path.relpath(folder / "clip.mp4", elsewhere)
    assert relative == "../../run/clip.mp4"
    assert f'<a href="{relative}">' in out.read_text(encoding="utf-8")


def test_replay_folder_report_uses_events_json(outputs, tmp_path):
    done = _cli("replay", str(outputs["run"] / "run.mcap"), "--out", str(tmp_path / "replay"))
    assert done.returncode == 0, done.stderr
    folder = tmp_path / "replay"
    assert not (folder / "run.mcap").exists() and folder_kind(folder) == "run"
    text = write_report(folder).read_text(encoding="utf-8")
    parsed = _parse(text)
    events = json.loads((folder / "events.json").read_text())
    assert len(parsed.tables["events"]) == len(events) and "from events.json" in text
    _assert_metrics(parsed.cells, {"run": json.loads((folder / "metrics.json").read_text())})


def test_many_events_are_cut_and_say_so(outputs, tmp_path):
    folder = tmp_path / "run"
    shutil.copytree(outputs["run"], folder, ignore=shutil.ignore_patterns("timeseries.npz", "report.html", "clip.mp4"))
    events = [{"time_s": 10 + k * 0.01, "kind": "cart_contact", "agent": "agent1", "detail": f"contact {k}"} for k in range(620)]
    (folder / "events.json").write_text(json.dumps(events))
    text = write_report(folder).read_text(encoding="utf-8")
    rows = _parse(text).tables["events"]
    assert len(rows) == html_report.EVENT_ROWS_LIMIT == 500 and rows[-1][4][0] == "contact 499"
    assert "620 events from events.json (cart_contact x620); the first 500 shown" in text


def test_suite_report(outputs):
    from mjbench.suite.leaderboard import TITLES, ranked

    assert html_report.SUITE_TITLES == TITLES  # the copy the io layer keeps (it may not import the suite)
    folder = outputs["suite"]
    assert folder_kind(folder) == "suite"
    path, page = write_report_page(folder)
    text = path.read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed)
    _assert_figures_embedded(text, page, sorted(folder.glob("*.png")))
    assert (folder / "tradeoff.png").is_file()
    board = json.loads((folder / "leaderboard.json").read_text())
    rows = parsed.tables["leaderboard"]
    assert [row[1][1]["data-v"] for row in rows] == ranked(board) == html_report.ranked_laws(board)
    assert [int(row[0][0]) for row in rows] == [board["laws"][label]["rank"] for label in ranked(board)]
    for label, entry in board["laws"].items():
        for key, item in entry["summary"].items():
            digits = 2 if key in ("control_energy_v2_s", "monitor_failures") else 3
            expected = "-" if item["mean"] is None else f"{item['mean']:.{digits}f}"
            if item["mean"] is not None and item["ci95"] is not None:
                expected += f" [{item['ci95'][0]:.{digits}f}, {item['ci95'][1]:.{digits}f}]"
            if key == "failed_run_fraction":
                expected = f"{item['count']}/{item['n']} {expected}"
            assert parsed.cells[f"{label}/{key}"] == expected
    assert html.escape(board["rank_rule"]) in text and "Wilson" in text
    records = [json.loads(line) for line in (folder / "runs.jsonl").read_text().splitlines()]
    assert len(parsed.tables["runs"]) == len(records) == 2
    assert any("adaptation_on x1" in row[7][0] for row in parsed.tables["runs"])
    assert html.escape((folder / "suite.yaml").read_text()) in text


# ----------------------------------------------------------------------------- hand-made folders


def _hand_made_suite(folder: Path) -> dict:
    """A suite folder written by write_leaderboard from hand-made records (tests/test_leaderboard_rank.py):
    "risky" tracks best but fails a run, "twin_a" and "twin_b" tie."""
    from test_leaderboard_rank import plan_of, run

    from mjbench.suite.leaderboard import write_leaderboard

    same = [run(0.8, energy=20.0), run(0.7, energy=25.0)]
    laws = {"risky": [run(0.4), run(0.4, events={"cart_contact": 1})], "twin_a": list(same), "twin_b": list(same),
            "lqr": [run(0.6, energy=50.0), run(0.65, energy=52.0)]}
    write_leaderboard(folder, *plan_of(laws), information={"lqr": "global"})
    return json.loads((folder / "leaderboard.json").read_text())


def test_suite_page_ranks_as_the_leaderboard_says(tmp_path):
    folder = tmp_path / "suite"
    board = _hand_made_suite(folder)
    assert {label: e["rank"] for label, e in board["laws"].items()} == {"base": 4, "risky": 5, "twin_a": 2, "twin_b": 2,
                                                                       "lqr": 1}
    path, page = write_report_page(folder)
    text = path.read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed)
    assert [p.name for p in page.figures] == ["leaderboard.png", "tradeoff.png"]
    rows = parsed.tables["leaderboard"]
    assert [(row[0][0], row[1][1]["data-v"]) for row in rows] == [("1", "lqr"), ("2", "twin_a"), ("2", "twin_b"),
                                                                  ("4", "base"), ("5", "risky")]
    assert rows[0][1][0] == "lqr (centralized)"
    assert parsed.cells["risky/failed_run_fraction"].startswith("1/2 0.500 [")
    assert html.escape(board["rank_rule"]) in text and html.escape(board["objective"]) in text
    assert "Wilson score" in text and "percentile bootstrap" in text and "Student-t" in text
    # an older leaderboard.json without ranks: the old order (mean tracking ratio) and a note saying so
    for entry in board["laws"].values():
        del entry["rank"]
    for key in ("rank_rule", "objective", "intervals"):
        del board[key]
    (folder / "leaderboard.json").write_text(json.dumps(board))
    text = write_report(folder).read_text(encoding="utf-8")
    rows = _parse(text).tables["leaderboard"]
    assert [row[1][1]["data-v"] for row in rows] == ["risky", "lqr", "twin_a", "twin_b", "base"]
    assert [row[0][0] for row in rows] == ["1", "2", "3", "4", "5"]
    assert "has no ranks" in text


TUNED_YAML = """\
# mjbench tune: a hand-made tuned.yaml (mjbench/tune/outputs.py writes the real one)
law: sigma_mod
arm: sigma_mod_tuned
settings: {sigma: 0.125, gamma_scale: 2.5}
score: 0.8125
default_score: 0.9312
best_trial: 1
trials: 5
split: {tune: [paper, stiction], test: [cut]}
objective: "mean over runs of score_r; score_r = 10 if the run failed, else the RMS(y - y0) ratio"
seed: 7
versions: {mjbench: 0.1.0, mujoco: 4.1.0, optuna: 4.1.0}
"""
TRIALS_CSV = """\
number,state,score,duration_s,pruned_after_runs,param_sigma,param_gamma_scale
0,complete,0.9312,12.500,,0.5,1.0
1,complete,0.8125,11.750,,0.125,2.5
2,fail,,3.000,,0.01,9.0
3,complete,10.0,12.000,,0.001,8.0
4,pruned,0.95,6.250,2,0.25,1.5
"""


def _hand_made_tune(folder: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True)
    (folder / "tuned.yaml").write_text(TUNED_YAML, encoding="utf-8")
    (folder / "trials.csv").write_text(TRIALS_CSV, encoding="utf-8")
    fig, ax = plt.subplots(figsize=(4, 3))
    ax.plot([0, 1, 3, 4], [0.9312, 0.8125, 10.0, 0.95], "o-")
    fig.savefig(folder / "history.png", dpi=60)
    plt.close(fig)
    return folder


def test_tune_report(tmp_path):
    folder = _hand_made_tune(tmp_path / "tune")
    assert folder_kind(folder) == "tune"
    path, page = write_report_page(folder)
    assert page.kind == "tune" and path == folder / "report.html"
    text = path.read_text(encoding="utf-8")
    parsed = _parse(text)
    _assert_self_contained(text, parsed)
    _assert_figures_embedded(text, page, [folder / "history.png"])
    assert parsed.cells == {"settings/sigma": "0.125", "settings/gamma_scale": "2.5"}
    assert "tune sigma_mod (sigma_mod_tuned)" in text and "<dt>score</dt><dd>0.8125</dd>" in text
    assert html.escape("mean over runs of score_r; score_r = 10 if the run failed") in text
    for fact in ("optuna", "stiction", "sigma_mod_tuned"):
        assert fact in text
    header = text.partition('<table id="trials"')[2].partition("</thead>")[0]
    columns = ["number", "state", "score", "duration_s", "pruned_after_runs", "sigma", "gamma_scale"]
    assert [h for h in columns if f">{h}</th>" in header] == columns
    trials = parsed.tables["trials"]
    assert [row[0][0] for row in trials] == ["0", "1", "2", "3", "4"]
    assert trials[2][1][0] == "fail" and trials[2][2][0] == "" and trials[1][5][0] == "0.125" and trials[4][4][0] == "2"
    best = [tag for tag, attrs in parsed.tags if tag == "tr" and attrs.get("class") == "best"]
    assert len(best) == 1 and 'class=best data-trial="1"' in text  # the lowest finished score
    assert html.escape(TUNED_YAML) in text
    # without trials.csv or history.png: the page says so
    (folder / "trials.csv").unlink()
    (folder / "history.png").unlink()
    text = write_report(folder).read_text(encoding="utf-8")
    assert "no trials.csv" in text and "no figures in this folder" in text
    # before its first complete trial a tune folder has trials.csv and study.db, no tuned.yaml
    (folder / "tuned.yaml").unlink()
    (folder / "trials.csv").write_text(TRIALS_CSV.splitlines()[0] + "\n2,fail,,3.000,,0.01,9.0\n", encoding="utf-8")
    (folder / "study.db").write_bytes(b"")
    assert folder_kind(folder) == "tune"
    text = write_report(folder).read_text(encoding="utf-8")
    assert "no tuned.yaml yet" in text and len(_parse(text).tables["trials"]) == 1


def test_a_broken_tuned_yaml_is_one_clear_error(tmp_path, capsys):
    from mjbench.io.report_cli import main

    folder = tmp_path / "tune"
    folder.mkdir()
    (folder / "tuned.yaml").write_text("law: [unclosed\n", encoding="utf-8")
    assert main([str(folder)]) == 2
    lines = capsys.readouterr().err.strip().splitlines()
    assert len(lines) == 1 and "tuned.yaml: not readable YAML" in lines[0]
    (folder / "tuned.yaml").write_text("- a list\n", encoding="utf-8")
    assert main([str(folder)]) == 2
    assert "not a mapping" in capsys.readouterr().err
    assert not (folder / "report.html").exists()


# ----------------------------------------------------------------------------- bad input


def _listing(folder: Path):
    return sorted((str(p.relative_to(folder)), p.stat().st_size) for p in folder.rglob("*"))


@pytest.mark.parametrize("case", ["empty", "metrics_only", "missing", "a_file", "broken_comparison", "out_is_a_folder"])
def test_bad_input_exit_2_one_line_nothing_written(case, outputs, tmp_path, capsys):
    from mjbench.io.report_cli import main

    folder = tmp_path / "in"
    folder.mkdir()
    extra = []
    if case == "metrics_only":
        shutil.copy(outputs["run"] / "metrics.json", folder)
    elif case == "missing":
        folder = tmp_path / "nothing_here"
    elif case == "a_file":
        folder = tmp_path / "in" / "metrics.json"
        shutil.copy(outputs["run"] / "metrics.json", folder)
    elif case == "broken_comparison":
        (folder / "comparison.json").write_text('{"arms": ')
    elif case == "out_is_a_folder":
        for name in ("metrics.json", "run.mcap", "scenario.yaml"):
            shutil.copy(outputs["run"] / name, folder)
        (tmp_path / "outdir").mkdir()
        extra = ["--out", str(tmp_path / "outdir")]
    before = _listing(tmp_path)
    assert main([str(folder), *extra]) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("mjbench report: error: "), captured.err
    assert "Traceback" not in captured.err
    assert _listing(tmp_path) == before


def test_the_command_as_a_process(outputs, tmp_path):
    done = subprocess.run([sys.executable, "-m", "mjbench.io.report_cli", str(tmp_path)], capture_output=True, text=True)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1 and done.stdout == ""
    out = tmp_path / "page.html"
    done = subprocess.run([sys.executable, "-m", "mjbench.io.report_cli", str(outputs["run"]), "--out", str(out)],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert done.stdout.startswith(f"wrote {out}: run report, ") and out.is_file()


def test_mjbench_report_subcommand_and_the_default_reports(outputs, tmp_path):
    assert written_by_the_commands == {"compare": True, "run": False, "suite": True}
    done = _cli("report", str(tmp_path))
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    done = _cli("report", str(outputs["suite"]), "--out", str(tmp_path / "suite.html"))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "suite.html").is_file()


# ----------------------------------------------------------------------------- in a real browser


@pytest.fixture(scope="module")
def browser():
    chromium = shutil.which("chromium")
    if chromium is None:
        pytest.skip("no chromium on PATH (Debian/Ubuntu: apt-get install chromium): the page is not checked in a browser")
    try:
        from playwright.sync_api import sync_playwright
    except ImportError:
        pytest.skip("playwright is not installed (pip install playwright; it drives the system's chromium, "
                    "no browser download): the page is not checked in a browser")
    with tempfile.TemporaryDirectory() as profile, sync_playwright() as driver:
        context = driver.chromium.launch_persistent_context(
            profile, executable_path=chromium, headless=True, args=CHROMIUM_FLAGS, viewport={"width": 1280, "height": 900},
            timeout=90_000)
        yield context
        context.close()


def _open(browser, path: Path):
    """The page, loaded; and what it said: console errors, page errors, requests elsewhere."""
    page = browser.new_page()
    page.set_default_timeout(30_000)
    said = {"console": [], "errors": [], "requests": []}
    page.on("console", lambda m: said["console"].append(f"{m.type}: {m.text}") if m.type in ("error", "warning") else None)
    page.on("pageerror", lambda e: said["errors"].append(str(e)))
    page.on("request", lambda r: said["requests"].append(r.url) if not r.url.startswith(("data:", path.as_uri())) else None)
    page.goto(path.as_uri(), wait_until="load")
    return page, said


def _check_page(page, said, figures: int, table: str, rows: int, screenshot: Path):
    assert page.evaluate("Array.from(document.images).every(i => i.complete)")
    widths = page.evaluate("Array.from(document.querySelectorAll('img.zoomable')).map(i => i.naturalWidth)")
    assert len(widths) == figures and all(w > 0 for w in widths), widths
    assert page.locator(f"table#{table} tbody tr").count() == rows
    assert page.locator(f"table#{table}").is_visible()
    page.screenshot(path=str(screenshot))
    assert screenshot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert said["console"] == [] and said["errors"] == [] and said["requests"] == [], said


def test_compare_page_in_chromium(browser, outputs, tmp_path):
    path, report = write_report_page(outputs["compare"])
    page, said = _open(browser, path)
    agents = len(json.loads((outputs["compare"] / "comparison.json").read_text())["arms"]["adaptive_off"]["agents"])
    page.click("img.zoomable >> nth=0")  # the zoom view opens, zooms with the wheel and closes with Esc
    assert page.locator("#zoom").is_visible()
    page.mouse.move(640, 450)
    page.mouse.wheel(0, -400)
    assert "scale(" in page.locator("#zoom img").get_attribute("style")
    page.keyboard.press("Escape")
    assert page.locator("#zoom").is_hidden()
    _check_page(page, said, len(report.figures), "metrics", 3 * agents, tmp_path / "compare.png")
    page.close()


def test_run_page_in_chromium(browser, outputs, tmp_path):
    path, report = write_report_page(outputs["run"])
    page, said = _open(browser, path)
    agents = len(json.loads((outputs["run"] / "metrics.json").read_text())["agents"])
    if report.clip_embedded and page.evaluate("document.createElement('video').canPlayType('video/mp4; codecs=\"avc1.42E01E\"')"):
        page.wait_for_function("document.querySelector('video').readyState >= 1")
        assert page.evaluate("document.querySelector('video').duration") > 0
        assert page.evaluate("document.querySelector('video').error") is None
    _check_page(page, said, len(report.figures), "metrics", agents, tmp_path / "run.png")
    page.close()


def test_suite_page_in_chromium_sorts_the_leaderboard(browser, outputs, tmp_path):
    path, report = write_report_page(outputs["suite"])
    board = json.loads((outputs["suite"] / "leaderboard.json").read_text())
    page, said = _open(browser, path)
    order = lambda: page.evaluate("Array.from(document.querySelectorAll('#leaderboard tbody tr')).map(r => r.dataset.law)")
    energy = {law: e["summary"]["control_energy_v2_s"]["mean"] for law, e in board["laws"].items()}
    assert len(set(energy.values())) == len(energy)
    header = page.locator("#leaderboard th", has_text="energy")
    header.click()
    assert order() == sorted(energy, key=energy.get)
    assert header.get_attribute("aria-sort") == "ascending"
    header.click()
    assert order() == sorted(energy, key=energy.get, reverse=True)
    assert header.get_attribute("aria-sort") == "descending"
    page.locator("#leaderboard th", has_text="law").first.click()
    assert order() == sorted(board["laws"])
    _check_page(page, said, len(report.figures), "leaderboard", len(board["laws"]), tmp_path / "suite.png")
    page.close()


def test_tune_page_in_chromium_sorts_the_trials(browser, tmp_path):
    folder = _hand_made_tune(tmp_path / "tune")
    path, report = write_report_page(folder)
    page, said = _open(browser, path)
    order = lambda: page.evaluate("Array.from(document.querySelectorAll('#trials tbody tr')).map(r => r.dataset.trial)")
    assert order() == ["0", "1", "2", "3", "4"]
    header = page.locator("#trials th", has_text="score")
    header.click()
    assert order() == ["1", "0", "4", "3", "2"]  # the FAIL trial has no score: last
    header.click()
    assert order() == ["3", "4", "0", "1", "2"]
    _check_page(page, said, len(report.figures), "trials", 5, tmp_path / "tune.png")
    page.close()
