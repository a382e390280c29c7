"""One self-contained HTML page for a run, compare, suite or tune folder (``mjbench report``).

The page needs nothing but itself to be viewed: CSS and JavaScript are inline, every figure
is a base64 ``data:image/png`` URI, a clip (``clip.mp4``) up to :data:`CLIP_EMBED_LIMIT_BYTES`
is a base64 ``data:video/mp4`` URI (a bigger one is linked by a relative path, and the page
says so), and a Content-Security-Policy ``<meta>`` forbids the browser any load that is not
a ``data:`` URI. It shows:

* run folder (``metrics.json`` + ``run.mcap``, or a ``mjbench replay`` folder with
  ``events.json``): the run's facts (``run.json``), the per-agent metrics table, the figures
  (click one to zoom: wheel, drag, double-click resets, Esc closes), the events (the log's
  ``/events`` channel, read through the MCAP index: no time series is decoded), the
  scenario YAML and the clip;
* compare folder (``comparison.json`` + one run folder per arm): the metrics table with
  every arm and the ratios to the first arm, the side-by-side figures, then each arm's own
  figures, events and facts, the first arm's scenario with each other arm's difference;
* suite folder (``leaderboard.json``): the leaderboard by rank (click a header to sort) with
  the rank rule and how each interval was made under it, the law x scenario table of
  tracking-error ratios, the runs (status, events, wall time), the figures
  (``leaderboard.png``, ``tradeoff.png``) and the suite YAML;
* tune folder (``tuned.yaml``, from ``mjbench tune``, with ``trials.csv``): the tuned law, its
  settings and score, the objective, the trials (sortable), the figures (``history.png``) and
  the tuned.yaml text.

Nothing here imports the suite package (it sits above ``mjbench.io``); the leaderboard is
read from its JSON.
"""

from __future__ import annotations

import base64
import difflib
import html
import json
import math
import os
import struct
import urllib.parse
from dataclasses import dataclass, field
from pathlib import Path

from mjbench.errors import MjbenchInputError
from mjbench.io.atomic import write_text_atomic
from mjbench.io.report import METRIC_COLUMNS

REPORT_NAME = "report.html"
CLIP_NAME = "clip.mp4"
CLIP_EMBED_LIMIT_BYTES = 3_000_000  # a bigger clip is linked, not embedded
EVENT_ROWS_LIMIT = 500  # per run; the log keeps them all
KINDS = ("run", "compare", "suite", "tune")

# the columns of the metrics table: key, title, scale (the terminal table's plus two)
REPORT_COLUMNS = METRIC_COLUMNS + (
    ("control_energy_v2_s", "energy [V^2 s]", 1.0),
    ("saturated_fraction", "saturated [%]", 100.0),
)
RATIO_KEYS = tuple(key for key, _, _ in METRIC_COLUMNS[:3])  # the RMS values

SUITE_TITLES = {  # mjbench.suite.leaderboard.TITLES (not imported: the suite sits above io)
    "score": "score",
    "failed_run_fraction": "failed runs",
    "rms_tracking_error_ratio": "RMS(y-y0) / base",
    "rms_reference_error_ratio": "RMS(y-yr) / base",
    "rms_pendulum_angle_ratio": "RMS theta / base",
    "control_energy_v2_s": "energy [V^2 s]",
    "saturated_fraction": "saturated",
    "monitor_failures": "failures",
    "safety_interventions_time_s": "filter active [s]",
    "safety_interventions_integral_v_s": "filter int|du| [V s]",
}
FIGURE_ORDER = ("leaderboard", "tradeoff", "history", "rms_bars", "tracking", "angles", "voltages", "weight_norms", "law_fields", "reference_")
IMAGE_TYPES = {".png": "image/png", ".jpg": "image/jpeg", ".jpeg": "image/jpeg", ".svg": "image/svg+xml"}

CSP = ("default-src 'none'; img-src data:; media-src data:; style-src 'unsafe-inline'; "
       "script-src 'unsafe-inline'; base-uri 'none'; form-action 'none'")


@dataclass
class ReportPage:
    """The page and what went into it."""

    kind: str
    html: str
    figures: list[Path] = field(default_factory=list)
    clip: Path | None = None
    clip_embedded: bool = False


# ----------------------------------------------------------------------------- the folder


def folder_kind(folder) -> str:
    """"run", "compare", "suite" or "tune"; MjbenchInputError for anything else."""
    folder = Path(folder)
    if folder.is_file():
        raise MjbenchInputError(f"{folder}: a file, not a folder; give the folder that mjbench run, compare, suite or "
                                "tune wrote (the one holding it, for a file it wrote)")
    if not folder.is_dir():
        raise MjbenchInputError(f"{folder}: no such folder; give a folder that mjbench run, compare, suite or tune wrote")
    if (folder / "tuned.yaml").is_file() or ((folder / "trials.csv").is_file() and (folder / "study.db").is_file()):
        return "tune"  # mjbench tune (before its first complete trial: trials.csv and study.db only)
    if (folder / "leaderboard.json").is_file():
        return "suite"
    if (folder / "comparison.json").is_file():
        return "compare"
    if (folder / "metrics.json").is_file() and ((folder / "run.mcap").is_file() or (folder / "events.json").is_file()):
        return "run"
    raise MjbenchInputError(
        f"{folder}: not a run, compare, suite or tune folder (no metrics.json with run.mcap, no comparison.json, "
        "no leaderboard.json, no tuned.yaml); give a folder that mjbench run, compare, suite or tune wrote"
    )


def _read_json(path: Path):
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as error:
        raise MjbenchInputError(f"{path}: not readable JSON ({type(error).__name__}: {error})") from None


def _read_text(path: Path) -> str | None:
    try:
        return path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError):
        return None


def read_events(run_folder) -> tuple[list[dict], str]:
    """(events, where they came from) of a run folder: ``events.json`` (a replay folder), else
    the ``/events`` channel of ``run.mcap`` (through the MCAP index: only the chunks that hold
    events are read; a log whose writer was killed is read as :func:`mjbench.io.replay.read_log`
    reads it), else the events in ``metrics.json``."""
    run_folder = Path(run_folder)
    events_json = run_folder / "events.json"
    if events_json.is_file():
        return list(_read_json(events_json)), "events.json"
    log = run_folder / "run.mcap"
    if log.is_file():
        from mjbench.io.mcap_log import TOPIC_EVENTS

        try:
            from mcap.reader import make_reader

            with open(log, "rb") as stream:
                reader = make_reader(stream)
                events = [json.loads(message.data) for _, _, message in reader.iter_messages(topics=[TOPIC_EVENTS])]
            return [{k: v for k, v in e.items() if k != "timestamp"} for e in events], "run.mcap"
        except Exception:  # not finalized (killed): the streaming reader keeps what is complete
            try:
                from mjbench.io.replay import read_log

                return list(read_log(log).events), "run.mcap (not finalized)"
            except Exception:
                pass
    metrics = run_folder / "metrics.json"
    if metrics.is_file():
        return list(_read_json(metrics).get("events") or []), "metrics.json"
    return [], "none"


def _figure_key(path: Path):
    stem = path.stem
    for rank, prefix in enumerate(FIGURE_ORDER):
        if stem == prefix or (prefix.endswith("_") and stem.startswith(prefix)):
            return (rank, stem)
    return (len(FIGURE_ORDER), stem)


def figure_files(folder: Path) -> list[Path]:
    """The images in ``folder`` (not below it), in the page's order."""
    if not folder.is_dir():
        return []
    return sorted((p for p in folder.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_TYPES
                   and not p.name.startswith(".")), key=_figure_key)


# ----------------------------------------------------------------------------- HTML pieces


def _e(text) -> str:
    return html.escape(str(text), quote=True)


def _data_uri(data: bytes, mime: str) -> str:
    return f"data:{mime};base64,{base64.b64encode(data).decode('ascii')}"


def _png_size(data: bytes) -> tuple[int, int] | None:
    if data[:8] == b"\x89PNG\r\n\x1a\n" and data[12:16] == b"IHDR":
        return struct.unpack(">II", data[16:24])
    return None


def _number(value, scale: float = 1.0, digits: int = 4) -> str:
    if value is None or not isinstance(value, (int, float)) or isinstance(value, bool):
        return "-" if value is None else str(value)
    if not math.isfinite(value):
        return str(value)
    return f"{value * scale:.{digits}f}"


def _cell(text, sort=None, *, attrs: str = "", tag: str = "td") -> str:
    """A table cell; ``sort`` (a number or text) becomes data-v, what the sorting script compares."""
    numeric = isinstance(sort, (int, float)) and not isinstance(sort, bool)
    value = "" if sort is None else (repr(float(sort)) if numeric else str(sort))
    css = ' class="n"' if numeric or (sort is None and text in ("-", "")) else ""
    return f'<{tag} data-v="{_e(value)}"{css}{attrs}>{_e(text)}</{tag}>'


def _table(headers: list[str], rows: list[str], *, table_id: str, sortable: bool = False, caption: str = "") -> str:
    classes = "sortable" if sortable else ""
    hint = ' title="click to sort"' if sortable else ""
    head = "".join(f'<th scope="col"{hint}>{_e(h)}</th>' for h in headers)
    cap = f"<caption>{_e(caption)}</caption>" if caption else ""
    return (f'<table id="{_e(table_id)}" class="{classes}">{cap}<thead><tr>{head}</tr></thead>'
            f"<tbody>{''.join(rows)}</tbody></table>")


def _figures_html(paths: list[Path], group: str) -> str:
    if not paths:
        return "<p class=\"note\">no figures in this folder</p>"
    items = []
    for path in paths:
        data = path.read_bytes()
        size = _png_size(data)
        dims = f' width="{size[0]}" height="{size[1]}"' if size else ""
        items.append(
            f'<figure><img class="zoomable" src="{_data_uri(data, IMAGE_TYPES[path.suffix.lower()])}" '
            f'alt="{_e(group + "/" + path.name)}"{dims}><figcaption>{_e(path.name)}'
            f' <span class="note">({len(data) / 1000:.0f} kB)</span></figcaption></figure>'
        )
    return f'<div class="figures">{"".join(items)}</div>'


def _pre(text: str, css: str = "") -> str:
    return f'<pre class="{css}">{_e(text)}</pre>'


def _facts(pairs: list[tuple[str, str]]) -> str:
    return "<dl class=\"facts\">" + "".join(f"<dt>{_e(k)}</dt><dd>{_e(v)}</dd>" for k, v in pairs) + "</dl>"


# ----------------------------------------------------------------------------- run and compare


def metrics_rows(metrics_by_arm: dict) -> list[str]:
    """One row per (agent, arm), then per other arm its RMS ratios to the first arm's."""
    arms = list(metrics_by_arm)
    first = metrics_by_arm[arms[0]]
    rows = []
    for agent in first.get("agents", {}):
        for arm in arms:
            values = metrics_by_arm[arm].get("agents", {}).get(agent, {})
            cells = [_cell(agent, agent), _cell(arm, arm)]
            for key, _, scale in REPORT_COLUMNS:
                value = values.get(key)
                cells.append(_cell(_number(value, scale), value, attrs=f' data-m="{_e(f"{agent}/{arm}/{key}")}"'))
            rows.append(f'<tr class="arm">{"".join(cells)}</tr>')
        off = first["agents"][agent]
        for arm in arms[1:]:
            on = metrics_by_arm[arm].get("agents", {}).get(agent, {})
            label = "on/off" if len(arms) == 2 else f"{arm}/{arms[0]}"  # as the terminal table
            cells = [_cell(agent, agent), _cell(label, label)]
            for key, _, _ in REPORT_COLUMNS:
                ratio = None
                if key in RATIO_KEYS and off.get(key) not in (None, 0.0) and on.get(key) is not None:
                    ratio = on[key] / off[key]
                cells.append(_cell("" if key not in RATIO_KEYS else _number(ratio, digits=3), ratio))
            rows.append(f'<tr class="ratio">{"".join(cells)}</tr>')
    return rows


def _metrics_section(metrics_by_arm: dict) -> str:
    first = next(iter(metrics_by_arm.values()))
    window = first.get("window_s") or ("?", "?")
    headers = ["agent", "arm"] + [title for _, title, _ in REPORT_COLUMNS]
    table = _table(headers, metrics_rows(metrics_by_arm), table_id="metrics", sortable=True,
                   caption=f"metrics over t = {window[0]:g} .. {window[1]:g} s" if all(isinstance(w, (int, float)) for w in window)
                   else "metrics")
    ended = []
    for arm, metrics in metrics_by_arm.items():
        end = metrics.get("ended") or {}
        if end:
            ended.append(f"{arm}: {end.get('state', '?')} at t = {_number(end.get('time_s'), digits=3)} s"
                         + (f" ({end['reason']})" if end.get("reason") else ""))
    note = f'<p class="note">{_e("; ".join(ended))}</p>' if ended else ""
    return (f'<section id="metrics"><h2>Metrics</h2>{table}{note}'
            '<p class="note">RMS over the analysis window'
            + ("; a ratio row (in italics) is the arm's RMS over the first arm's" if len(metrics_by_arm) > 1 else "")
            + ". Click a header to sort.</p>"
            f"{_law_fields(metrics_by_arm)}{_safety_filter_table(metrics_by_arm)}</section>")


SAFETY_COLUMNS = (
    ("interventions_time_s", "time active [s]", 1.0),
    ("interventions_fraction", "fraction active", 1.0),
    ("interventions_integral_v_s", "int |du| [V s]", 1.0),
    ("interventions_max_change_v", "max |du| [V]", 1.0),
    ("interventions_episodes", "episodes", 1.0),
    ("infeasible_time_s", "squeezed [s]", 1.0),
    ("min_end_margin_m", "min end margin [cm]", 100.0),
    ("min_spacing_m", "min spacing [cm]", 100.0),
)


def _safety_filter_table(metrics_by_arm: dict) -> str:
    """What the safety filter did, per arm and agent (metrics.json's ``safety_filter``)."""
    rows = []
    for arm, metrics in metrics_by_arm.items():
        report = metrics.get("safety_filter") or {}
        for agent, values in (report.get("agents") or {}).items():
            rows.append("<tr>" + _cell(agent, agent) + _cell(arm, arm)
                        + "".join(_cell(_number(values.get(key), scale), values.get(key)) for key, _, scale in SAFETY_COLUMNS)
                        + "</tr>")
    if not rows:
        return ""
    table = _table(["agent", "arm"] + [title for _, title, _ in SAFETY_COLUMNS], rows, table_id="safety-filter",
                   sortable=True, caption="the safety filter (safety.filter): how much it changed the laws' voltages")
    return (f'<h3 id="safety-filter-title">Safety filter</h3>{table}<p class="note">du = the filtered voltage minus '
            "the law's; margins are the true ones (between the cart bodies and to the end stops), over the whole run.</p>")


def _law_fields(metrics_by_arm: dict) -> str:
    rows = []
    for arm, metrics in metrics_by_arm.items():
        law = metrics.get("law") or {}
        for agent, fields in (law.get("fields") or {}).items():
            for name, summary in fields.items():
                rows.append("<tr>" + _cell(arm, arm) + _cell(law.get("name", ""), law.get("name", "")) + _cell(agent, agent)
                            + _cell(name, name) + _cell(summary.get("unit", ""), summary.get("unit", ""))
                            + _cell(_number(summary.get("final")), summary.get("final"))
                            + _cell(_number(summary.get("max_abs")), summary.get("max_abs")) + "</tr>")
    if not rows:
        return ""
    table = _table(["arm", "law", "agent", "field", "unit", "final", "max |.|"], rows, table_id="law-fields", sortable=True)
    return f"<details><summary>the law's logged fields ({len(rows)})</summary>{table}</details>"


def _events_rows(arm: str, events: list[dict]) -> list[str]:
    rows = []
    for event in events[:EVENT_ROWS_LIMIT]:
        t = event.get("time_s")
        rows.append("<tr>" + _cell(arm, arm) + _cell(_number(t, digits=3), t) + _cell(event.get("kind", ""), event.get("kind", ""))
                    + _cell(event.get("agent", ""), event.get("agent", "")) + _cell(event.get("detail", ""), event.get("detail", ""))
                    + "</tr>")
    return rows


def _counts(events: list[dict]) -> str:
    counts: dict[str, int] = {}
    for event in events:
        counts[event.get("kind", "?")] = counts.get(event.get("kind", "?"), 0) + 1
    return ", ".join(f"{kind} x{n}" for kind, n in counts.items()) or "none"


def _events_section(events_by_arm: dict[str, tuple[list, str]]) -> str:
    rows, notes = [], []
    for arm, (events, source) in events_by_arm.items():
        rows += _events_rows(arm, events)
        shown = "" if len(events) <= EVENT_ROWS_LIMIT else f"; the first {EVENT_ROWS_LIMIT} shown"
        notes.append(f"{arm}: {len(events)} events from {source} ({_counts(events)}){shown}")
    table = _table(["arm", "t [s]", "kind", "agent", "detail"], rows, table_id="events", sortable=True) if rows else \
        '<p class="note">no events</p>'
    return (f'<section id="events"><h2>Events</h2>{table}'
            f'<p class="note">{"<br>".join(_e(n) for n in notes)}</p></section>')


def _run_facts(run_json: dict | None) -> list[tuple[str, str]]:
    if not run_json:
        return []
    settings = run_json.get("law_settings") or {}
    adaptation = run_json.get("adaptation") or {}
    pairs = [
        ("scenario", run_json.get("scenario", "?")),
        ("law", run_json.get("law", "?") + (" " + json.dumps(settings, sort_keys=True) if settings else "")),
        ("adaptation", ", ".join(f"{k} {v}" for k, v in adaptation.items()) or "-"),
        ("seed", run_json.get("seed", "-")),
        ("controller", run_json.get("controller_implementation", "?")),
        ("steps", run_json.get("steps", "?")),
        ("wall time", f"{_number(run_json.get('wall_time_s'), digits=2)} s"),
        ("MuJoCo / mjbench", f"{run_json.get('mujoco_version', '?')} / {run_json.get('mjbench_version', '?')}"),
    ]
    return [(k, str(v)) for k, v in pairs]


FACT_COLUMNS = ("law", "adaptation", "seed", "controller", "steps", "wall time", "MuJoCo / mjbench")


def _clip_section(clips: list[tuple[str, Path]], out_dir: Path, page: ReportPage) -> str:
    if not clips:
        return ""
    parts = []
    for label, clip in clips:
        size = clip.stat().st_size
        if size <= CLIP_EMBED_LIMIT_BYTES:
            parts.append(f'<figure><video controls muted loop playsinline preload="metadata" '
                         f'src="{_data_uri(clip.read_bytes(), "video/mp4")}"></video>'
                         f'<figcaption>{_e(label)} ({size / 1e6:.2f} MB, embedded)</figcaption></figure>')
            page.clip_embedded = True
        else:
            relative = urllib.parse.quote(Path(os.path.relpath(clip.absolute(), out_dir)).as_posix())
            parts.append(f'<p>{_e(label)}: <a href="{_e(relative)}">{_e(clip.name)}</a> ({size / 1e6:.1f} MB, over the '
                         f"{CLIP_EMBED_LIMIT_BYTES / 1e6:g} MB embedding limit: linked by its relative path, so it plays only "
                         "beside this page; everything else here is embedded)</p>")
        page.clip = page.clip or clip
    return f'<section id="clip"><h2>Clip</h2>{"".join(parts)}</section>'


def _scenario_section(texts: dict[str, str | None]) -> str:
    known = {arm: text for arm, text in texts.items() if text is not None}
    if not known:
        return '<section id="scenario"><h2>Scenario</h2><p class="note">no scenario.yaml</p></section>'
    arms = list(known)
    base = known[arms[0]]
    label = "scenario.yaml" if len(texts) == 1 else f"{arms[0]}/scenario.yaml"
    parts = [f"<h3>{_e(label)}</h3>", _pre(base, "yaml")]
    for arm in arms[1:]:
        diff = list(difflib.unified_diff(base.splitlines(), known[arm].splitlines(), f"{arms[0]}/scenario.yaml",
                                         f"{arm}/scenario.yaml", n=2, lineterm=""))
        parts.append(f"<h3>{_e(arm)}/scenario.yaml</h3>")
        parts.append(_pre("\n".join(diff), "diff") if diff else '<p class="note">the same as above</p>')
        if diff:
            parts.append(f"<details><summary>all of {_e(arm)}/scenario.yaml</summary>{_pre(known[arm], 'yaml')}</details>")
    return f'<section id="scenario"><h2>Scenario</h2>{"".join(parts)}</section>'


def _run_page(folder: Path, out_dir: Path) -> tuple[str, str, list[str], ReportPage]:
    page = ReportPage(kind="run", html="")
    metrics = _read_json(folder / "metrics.json")
    run_json = _read_json(folder / "run.json") if (folder / "run.json").is_file() else None
    name = (run_json or {}).get("scenario") or folder.name
    figures = figure_files(folder / "figures")
    page.figures = figures
    sections = [
        f'<section id="run"><h2>Run</h2>{_facts(_run_facts(run_json))}</section>' if run_json else "",
        _metrics_section({"run": metrics}),
        f'<section id="figures"><h2>Figures</h2>{_figures_html(figures, "figures")}</section>',
        _events_section({"run": read_events(folder)}),
        _clip_section([("clip.mp4", folder / CLIP_NAME)] if (folder / CLIP_NAME).is_file() else [], out_dir, page),
        _scenario_section({"run": _read_text(folder / "scenario.yaml")}),
    ]
    return f"run {name}", f"run folder {folder.name}", sections, page


def _compare_page(folder: Path, out_dir: Path) -> tuple[str, str, list[str], ReportPage]:
    page = ReportPage(kind="compare", html="")
    comparison = _read_json(folder / "comparison.json")
    arms = comparison.get("arms") if isinstance(comparison, dict) else None
    if not isinstance(arms, dict) or not arms:
        raise MjbenchInputError(f"{folder / 'comparison.json'}: no arms (expected {{\"arms\": {{ARM: metrics}}}})")
    side = figure_files(folder / "figures")
    page.figures = list(side)
    runs, arm_parts, clips = {}, [], []
    for arm in arms:
        arm_folder = folder / arm
        run_json = _read_json(arm_folder / "run.json") if (arm_folder / "run.json").is_file() else None
        runs[arm] = run_json
        figures = figure_files(arm_folder / "figures")
        page.figures += figures
        if (arm_folder / CLIP_NAME).is_file():
            clips.append((f"{arm}/clip.mp4", arm_folder / CLIP_NAME))
        facts = _facts(_run_facts(run_json)) if run_json else '<p class="note">no run.json</p>'
        arm_parts.append(f'<details id="arm-{_e(arm)}"><summary>{_e(arm)}: {len(figures)} figures, run facts</summary>'
                         f"{facts}{_figures_html(figures, arm + '/figures')}</details>")
    if (folder / CLIP_NAME).is_file():
        clips.insert(0, ("clip.mp4", folder / CLIP_NAME))
    name = next((r.get("scenario") for r in runs.values() if r and r.get("scenario")), folder.name)
    events = {arm: read_events(folder / arm) if (folder / arm).is_dir() else
              (list(arms[arm].get("events") or []), "comparison.json") for arm in arms}
    fact_rows = []
    for arm, run_json in runs.items():
        facts = dict(_run_facts(run_json)) if run_json else {}
        fact_rows.append("<tr>" + _cell(arm, arm) + "".join(_cell(facts.get(k, "-"), facts.get(k, "-"))
                                                        for k in FACT_COLUMNS) + "</tr>")
    sections = [
        f'<section id="run"><h2>Arms</h2>{_table(["arm"] + list(FACT_COLUMNS), fact_rows, table_id="arms")}</section>',
        _metrics_section(arms),
        f'<section id="figures"><h2>Figures</h2><h3>all arms side by side</h3>{_figures_html(side, "figures")}'
        f'<h3>each arm</h3>{"".join(arm_parts)}</section>',
        _events_section(events),
        _clip_section(clips, out_dir, page),
        _scenario_section({arm: _read_text(folder / arm / "scenario.yaml") for arm in arms}),
    ]
    return f"compare {name}: {', '.join(arms)}", f"compare folder {folder.name}, {len(arms)} arms", sections, page


# ----------------------------------------------------------------------------- suite


def _interval_text(item: dict, digits: int) -> str:
    mean = item.get("mean")
    if mean is None:
        return "-"
    text = f"{mean:.{digits}f}"
    if item.get("ci95"):
        low, high = item["ci95"]
        text += f" [{low:.{digits}f}, {high:.{digits}f}]"
    return text


def _has_ranks(board: dict) -> bool:
    return all(isinstance(entry.get("rank"), int) for entry in board["laws"].values())


def ranked_laws(board: dict) -> list[str]:
    """Law labels by ``rank``, best first, ties in the suite's law order; a leaderboard.json
    without ranks (an older mjbench's): by mean tracking-error ratio
    (:func:`mjbench.suite.leaderboard.ranked`)."""
    laws = board["laws"]
    if _has_ranks(board):
        return sorted(laws, key=lambda label: laws[label]["rank"])

    def key(label):
        mean = (laws[label].get("summary", {}).get("rms_tracking_error_ratio") or {}).get("mean")
        return (mean is None, mean if mean is not None else 0.0)
    return sorted(laws, key=key)


def _summary_text(key: str, item: dict) -> str:
    digits = 2 if key in ("control_energy_v2_s", "monitor_failures") else 3
    text = _interval_text(item, digits)
    if key == "failed_run_fraction" and item.get("n") and item.get("count") is not None:
        text = f"{item['count']}/{item['n']} {text}"
    return text


def _leaderboard_notes(board: dict) -> str:
    """Under the table: the rank rule, the objective and how each column's interval was made."""
    if _has_ranks(board):
        rule = str(board.get("rank_rule") or "rank: as leaderboard.json says")
        lines = [rule.rstrip(".") + "."]  # the rule as mjbench.suite.objective.RANK_RULE_TEXT words it
        if board.get("objective"):
            lines.append(f"Score: {board['objective']}.")
    else:
        lines = ["Rank: by mean RMS(y - y0) ratio (this leaderboard.json has no ranks: an older mjbench wrote it)."]
    intervals = board.get("intervals")
    if isinstance(intervals, dict) and intervals:
        by_text: dict[str, list[str]] = {}
        for key, text in intervals.items():
            by_text.setdefault(str(text), []).append(SUITE_TITLES.get(key, key))
        lines.append("Intervals (95 %): " + "; ".join(f"{', '.join(keys)}: {text}" for text, keys in by_text.items()) + ".")
    else:
        lines.append("Intervals: Student-t 95 % intervals of the mean over the runs.")
    lines.append("Click a header to sort (again to reverse).")
    return "".join(f'<p class="note rule">{_e(line)}</p>' for line in lines)


def _mean_ratio(law_agents: dict, base_agents: dict, key: str) -> float | None:
    ratios = [v.get(key) / base_agents[a][key] for a, v in law_agents.items()
              if v.get(key) is not None and base_agents.get(a, {}).get(key) not in (None, 0.0)]
    return sum(ratios) / len(ratios) if ratios else None


def leaderboard_rows(board: dict) -> tuple[list[str], list[str]]:
    """(headers, rows) of the leaderboard, by rank (:func:`ranked_laws`)."""
    keys = list(dict.fromkeys(k for entry in board["laws"].values() for k in entry.get("summary", {})))
    headers = ["rank", "law", "information"] + [SUITE_TITLES.get(k, k) for k in keys] + ["runs"]
    rows = []
    with_ranks = _has_ranks(board)
    for position, label in enumerate(ranked_laws(board), 1):
        entry = board["laws"][label]
        rank = entry["rank"] if with_ranks else position
        summary = entry.get("summary", {})
        information = entry.get("information", "local")
        cells = [_cell(rank, rank), _cell(label + (" (centralized)" if information == "global" else ""), label),
                 _cell(information, information)]
        for key in keys:
            item = summary.get(key) or {}
            cells.append(_cell(_summary_text(key, item), item.get("mean"), attrs=f' data-m="{_e(f"{label}/{key}")}"'))
        n = (summary.get("monitor_failures") or {}).get("n")
        cells.append(_cell(n if n is not None else "-", n))
        rows.append(f'<tr data-law="{_e(label)}">{"".join(cells)}</tr>')
    return headers, rows


def _suite_page(folder: Path, out_dir: Path) -> tuple[str, str, list[str], ReportPage]:
    page = ReportPage(kind="suite", html="")
    board = _read_json(folder / "leaderboard.json")
    if not isinstance(board, dict) or not isinstance(board.get("laws"), dict) or not board["laws"]:
        raise MjbenchInputError(f"{folder / 'leaderboard.json'}: no laws (expected {{\"laws\": {{LAW: ...}}}})")
    headers, rows = leaderboard_rows(board)
    baseline = board.get("baseline", "?")
    leaderboard = _table(headers, rows, table_id="leaderboard", sortable=True,
                         caption=f"ratios against {baseline}, mean [95 % interval] over the runs, by rank")
    # law x scenario: mean over agents of RMS(y - y0) / the baseline's, from the seed-averaged metrics
    order = ranked_laws(board)
    scenarios = list(next(iter(board["laws"].values())).get("scenarios", {}))
    base = board["laws"].get(baseline, {}).get("scenarios", {})
    grid_rows = []
    for label in order:
        cells = [_cell(label, label)]
        for name in scenarios:
            agents = board["laws"][label]["scenarios"].get(name, {}).get("agents") or {}
            ratio = _mean_ratio(agents, (base.get(name) or {}).get("agents") or {}, "rms_tracking_error_m")
            cells.append(_cell(_number(ratio, digits=3), ratio))
        grid_rows.append(f"<tr>{''.join(cells)}</tr>")
    grid = _table(["law"] + scenarios, grid_rows, table_id="scenarios", sortable=True,
                  caption=f"RMS(y - y0) / {baseline} per scenario (mean over agents and seeds)")
    runs_rows = []
    runs_file = folder / "runs.jsonl"
    records = []
    if runs_file.is_file():
        for line in runs_file.read_text(encoding="utf-8").splitlines():
            try:
                records.append(json.loads(line))
            except ValueError:  # a line cut by a kill: the suite reruns that run
                continue
    for r in records:
        events = r.get("events") or {}
        text = ", ".join(f"{k} x{v}" for k, v in events.items()) or "none"
        runs_rows.append("<tr>" + "".join([
            _cell(r.get("run_id", ""), r.get("run_id", "")), _cell(r.get("scenario_name", ""), r.get("scenario_name", "")),
            _cell(r.get("arm", ""), r.get("arm", "")), _cell(r.get("seed", ""), r.get("seed")),
            _cell(r.get("status", ""), r.get("status", "")), _cell(_number(r.get("sim_time_s"), digits=1), r.get("sim_time_s")),
            _cell(_number(r.get("wall_time_s"), digits=2), r.get("wall_time_s")), _cell(text, sum(events.values()) if events else 0),
            _cell(r.get("error", ""), r.get("error", "")),
        ]) + "</tr>")
    runs = _table(["run", "scenario", "law", "seed", "status", "sim time [s]", "wall [s]", "events", "error"], runs_rows,
                  table_id="runs", sortable=True) if runs_rows else '<p class="note">no runs.jsonl</p>'
    figures = figure_files(folder)
    page.figures = figures
    suite_yaml = _read_text(folder / "suite.yaml")
    facts = _facts([("suite", board.get("suite", "?")), ("baseline", baseline),
                    ("seeds", ", ".join(str(s) for s in board.get("seeds", [])) or "-"),
                    ("laws", str(len(board["laws"]))), ("scenarios", str(len(scenarios))), ("runs recorded", str(len(records)))])
    sections = [
        f'<section id="suite"><h2>Suite</h2>{facts}</section>',
        f'<section id="metrics"><h2>Leaderboard</h2>{leaderboard}{_leaderboard_notes(board)}'
        f"{grid}</section>",
        f'<section id="figures"><h2>Figures</h2>{_figures_html(figures, "")}</section>',
        f'<section id="events"><h2>Runs and events</h2>{runs}</section>',
        f'<section id="scenario"><h2>Suite file</h2>'
        f'{_pre(suite_yaml, "yaml") if suite_yaml is not None else "<p class=note>no suite.yaml</p>"}</section>',
    ]
    return f"suite {board.get('suite', folder.name)}", f"suite folder {folder.name}", sections, page


# ----------------------------------------------------------------------------- tune

TUNE_FACTS = ("law", "arm", "score", "default_score", "best_trial", "trials", "split", "seed", "versions")


def _plain(value) -> str:
    if isinstance(value, float):
        return f"{value:.6g}"
    if isinstance(value, (dict, list, tuple)):
        return json.dumps(value, sort_keys=True, default=str)
    return "-" if value is None else str(value)


def _sort_value(text: str):
    try:
        number = float(text)
    except ValueError:
        return text
    return number if math.isfinite(number) else text


def _trial_text(text: str) -> str:
    """A trials.csv value as shown: a float with at most 6 significant digits, anything else as written."""
    value = _sort_value(text)
    if isinstance(value, float) and not text.lstrip("+-").isdigit():
        return f"{value:.6g}"
    return text


def read_trials(path: Path) -> tuple[list[str], list[dict]]:
    """(columns, rows) of a tune folder's trials.csv (``number, state, score, duration_s,
    param_NAME...``); ([], []) when there is none."""
    import csv

    text = _read_text(path)
    if text is None:
        return [], []
    reader = csv.DictReader(text.splitlines())
    rows = [row for row in reader if row]
    return list(reader.fieldnames or []), rows


def _tune_page(folder: Path, out_dir: Path) -> tuple[str, str, list[str], ReportPage]:
    import yaml

    page = ReportPage(kind="tune", html="")
    present = (folder / "tuned.yaml").is_file()
    text = _read_text(folder / "tuned.yaml") if present else None
    if present and text is None:
        raise MjbenchInputError(f"{folder / 'tuned.yaml'}: not readable as UTF-8 text")
    try:
        tuned = yaml.safe_load(text) if present else {}
    except yaml.YAMLError as error:
        first = str(error).strip().splitlines()[0] if str(error).strip() else type(error).__name__
        raise MjbenchInputError(f"{folder / 'tuned.yaml'}: not readable YAML ({first})") from None
    if not isinstance(tuned, dict):
        raise MjbenchInputError(f"{folder / 'tuned.yaml'}: not a mapping (expected law, arm, settings, score, trials, ...)")
    law = tuned.get("law", "?")
    facts = _facts([(key, _plain(tuned.get(key))) for key in TUNE_FACTS if key in tuned]
                   + [(key, _plain(value)) for key, value in tuned.items()
                      if key not in TUNE_FACTS and key not in ("settings", "objective")])
    settings = tuned.get("settings") or {}
    settings_rows = ["<tr>" + _cell(name, name) + _cell(_plain(value), value if isinstance(value, (int, float)) else _plain(value),
                                                     attrs=f' data-m="{_e(f"settings/{name}")}"') + "</tr>"
                     for name, value in (settings.items() if isinstance(settings, dict) else [])]
    settings_table = (_table(["setting", "tuned value"], settings_rows, table_id="settings") if settings_rows
                      else '<p class="note">no settings in tuned.yaml</p>' if present
                      else '<p class="note">no tuned.yaml yet: no trial is complete</p>')
    objective = tuned.get("objective")
    objective_note = (f'<p class="note objective">Objective (lower is better): {_e(_plain(objective))}</p>'
                      if objective is not None else "")
    columns, trials = read_trials(folder / "trials.csv")
    best = None  # the row of tuned.yaml's best_trial, else of the lowest complete score
    if tuned.get("best_trial") is not None:
        best = next((i for i, r in enumerate(trials) if r.get("number") == str(tuned["best_trial"])), None)
    finished = [(float(r["score"]), i) for i, r in enumerate(trials)
                if isinstance(_sort_value(r.get("score") or ""), float) and (r.get("state") or "").upper() in ("COMPLETE", "")]
    if best is None and finished:
        best = min(finished)[1]
    trial_rows = []
    for i, row in enumerate(trials):
        cells = "".join(_cell(_trial_text(row.get(c) or ""), _sort_value(row.get(c) or "") if row.get(c) else None)
                        for c in columns)
        trial_rows.append(f'<tr{" class=best" if i == best else ""} data-trial="{_e(row.get("number", i))}">{cells}</tr>')
    titles = [c[len("param_"):] if c.startswith("param_") else c for c in columns]
    trials_table = (_table(titles, trial_rows, table_id="trials", sortable=True,
                           caption=f"{len(trials)} trials from trials.csv (the best finished one in bold)")
                    if trial_rows else '<p class="note">no trials.csv (or no trials in it)</p>')
    figures = figure_files(folder)
    page.figures = figures
    sections = [
        f'<section id="run"><h2>Tuned</h2>{facts}{settings_table}{objective_note}</section>',
        f'<section id="metrics"><h2>Trials</h2>{trials_table}'
        '<p class="note">Click a header to sort (again to reverse); the param columns are the tunable settings.</p></section>',
        f'<section id="figures"><h2>Figures</h2>{_figures_html(figures, "")}</section>',
        f'<section id="scenario"><h2>tuned.yaml</h2>'
        f'{_pre(text, "yaml") if present else "<p class=note>no tuned.yaml yet</p>"}</section>',
    ]
    score = tuned.get("score")
    return (f"tune {law}" + (f" ({tuned['arm']})" if tuned.get("arm") and tuned.get("arm") != law else ""),
            f"tune folder {folder.name}; score {_plain(score)}", sections, page)


# ----------------------------------------------------------------------------- the page

STYLE = """
:root{--fg:#1d2330;--muted:#5b6475;--line:#d5dae3;--head:#eef1f6;--accent:#2f5fb3;--ratio:#f6f8fb}
*{box-sizing:border-box}
body{margin:0;font:14px/1.45 system-ui,-apple-system,"Segoe UI",Roboto,"DejaVu Sans",sans-serif;color:var(--fg);background:#fff}
header{padding:16px 24px 8px;border-bottom:1px solid var(--line);background:#fafbfd}
header h1{margin:0 0 4px;font-size:20px}
header p{margin:0;color:var(--muted)}
nav{position:sticky;top:0;z-index:5;background:#fff;border-bottom:1px solid var(--line);padding:6px 24px}
nav a{margin-right:14px;color:var(--accent);text-decoration:none}
main{padding:8px 24px 40px;max-width:1500px}
h2{font-size:17px;margin:22px 0 8px;border-bottom:1px solid var(--line);padding-bottom:3px}
h3{font-size:14px;margin:14px 0 6px}
table{border-collapse:collapse;margin:6px 0;font-variant-numeric:tabular-nums}
caption{text-align:left;color:var(--muted);padding:2px 0 4px;white-space:nowrap}
th,td{border:1px solid var(--line);padding:3px 8px;text-align:left;white-space:nowrap}
td.n{text-align:right}
th{background:var(--head);position:relative}
table.sortable th{cursor:pointer;user-select:none}
table.sortable th:hover{background:#e2e7f0}
th[aria-sort=ascending]::after{content:" \\25B2";font-size:10px}
th[aria-sort=descending]::after{content:" \\25BC";font-size:10px}
tr.ratio td{background:var(--ratio);color:var(--muted);font-style:italic}
tr.best td{font-weight:600}
p.rule{margin:2px 0;max-width:1100px}
#events td:last-child,#runs td:last-child{white-space:normal;min-width:240px}
.note{color:var(--muted);font-size:12.5px}
.facts{display:grid;grid-template-columns:max-content 1fr;gap:2px 14px;margin:4px 0}
.facts dt{color:var(--muted)}.facts dd{margin:0}
.figures{display:grid;grid-template-columns:repeat(auto-fill,minmax(520px,1fr));gap:12px;align-items:start}
figure{margin:0;border:1px solid var(--line);padding:6px;background:#fff}
figure img,figure video{display:block;max-width:100%;height:auto;cursor:zoom-in}
figure video{cursor:auto}
figcaption{color:var(--muted);font-size:12.5px;margin-top:3px}
details{margin:6px 0;border:1px solid var(--line);padding:4px 8px}
summary{cursor:pointer;color:var(--accent)}
pre{background:#f6f8fa;border:1px solid var(--line);padding:8px;overflow:auto;max-height:480px;font-size:12.5px}
#zoom{position:fixed;inset:0;background:rgba(20,24,32,.88);z-index:20;overflow:hidden;cursor:grab}
#zoom[hidden]{display:none}
#zoom img{position:absolute;left:0;top:0;transform-origin:0 0;max-width:none;user-select:none;-webkit-user-drag:none}
#zoom .help{position:absolute;right:12px;top:8px;z-index:1;color:#eef1f6;background:rgba(20,24,32,.85);padding:3px 8px;border-radius:3px;font-size:12.5px;cursor:pointer}
"""

SCRIPT = """
(function(){
function sortValue(cell){var v=cell.getAttribute('data-v');if(v===null||v==='')return null;var n=Number(v);return isNaN(n)?v.toLowerCase():n;}
function sortBy(th){
  var table=th.closest('table'),body=table.tBodies[0],index=Array.prototype.indexOf.call(th.parentNode.children,th);
  var dir=th.getAttribute('aria-sort')==='ascending'?-1:1;
  table.querySelectorAll('th').forEach(function(h){h.removeAttribute('aria-sort');});
  th.setAttribute('aria-sort',dir===1?'ascending':'descending');
  var rows=Array.prototype.slice.call(body.rows);
  rows.sort(function(a,b){
    var x=sortValue(a.cells[index]),y=sortValue(b.cells[index]);
    if(x===null&&y===null)return 0;if(x===null)return 1;if(y===null)return -1;
    if(typeof x!==typeof y)return typeof x==='number'?-1:1;
    return (x<y?-1:x>y?1:0)*dir;});
  rows.forEach(function(r){body.appendChild(r);});
}
document.querySelectorAll('table.sortable th').forEach(function(th){
  th.tabIndex=0;
  th.addEventListener('click',function(){sortBy(th);});
  th.addEventListener('keydown',function(e){if(e.key==='Enter'||e.key===' '){e.preventDefault();sortBy(th);}});
});
var box=document.getElementById('zoom'),big=box.querySelector('img'),s=1,x=0,y=0,drag=null;
function place(){big.style.transform='translate('+x+'px,'+y+'px) scale('+s+')';}
function fit(){var w=big.naturalWidth||1,h=big.naturalHeight||1;s=Math.min(box.clientWidth/w,box.clientHeight/h,2);
  x=(box.clientWidth-w*s)/2;y=(box.clientHeight-h*s)/2;place();}
function closeZoom(){box.hidden=true;big.removeAttribute('src');}
document.querySelectorAll('img.zoomable').forEach(function(img){
  img.addEventListener('click',function(){big.onload=fit;big.src=img.src;big.alt=img.alt;box.hidden=false;if(big.complete)fit();});});
box.addEventListener('wheel',function(e){e.preventDefault();var f=Math.exp(-e.deltaY*0.0015),n=Math.min(Math.max(s*f,0.05),40);
  x=e.clientX-(e.clientX-x)*n/s;y=e.clientY-(e.clientY-y)*n/s;s=n;place();},{passive:false});
box.addEventListener('mousedown',function(e){drag=[e.clientX-x,e.clientY-y];box.style.cursor='grabbing';e.preventDefault();});
window.addEventListener('mousemove',function(e){if(drag){x=e.clientX-drag[0];y=e.clientY-drag[1];place();}});
var down=null;
box.addEventListener('mousedown',function(e){down=[e.clientX,e.clientY];});
window.addEventListener('mouseup',function(e){if(drag){drag=null;box.style.cursor='';}
  if(down&&e.target===box&&Math.abs(e.clientX-down[0])+Math.abs(e.clientY-down[1])<4)closeZoom();down=null;});
box.addEventListener('dblclick',fit);
box.querySelector('.help').addEventListener('click',closeZoom);
document.addEventListener('keydown',function(e){if(e.key==='Escape'&&!box.hidden)closeZoom();});
})();
"""

def plural(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


PAGES = {"run": _run_page, "compare": _compare_page, "suite": _suite_page, "tune": _tune_page}


def build_report(folder, out_dir=None) -> ReportPage:
    """The page for ``folder`` (its kind from :func:`folder_kind`); ``out_dir``: where the page
    will lie (a clip too big to embed is linked relative to it; default ``folder``)."""
    from mjbench import __version__

    folder = Path(folder)
    kind = folder_kind(folder)
    out_dir = Path(out_dir) if out_dir is not None else folder
    title, subtitle, sections, page = PAGES[kind](folder, out_dir.absolute())
    anchors = [("run", {"compare": "Arms", "tune": "Tuned"}.get(kind, "Run")), ("suite", "Suite"),
               ("metrics", {"suite": "Leaderboard", "tune": "Trials"}.get(kind, "Metrics")),
               ("figures", "Figures"), ("events", "Runs and events" if kind == "suite" else "Events"),
               ("clip", "Clip"), ("scenario", {"suite": "Suite file", "tune": "tuned.yaml"}.get(kind, "Scenario"))]
    body = "".join(sections)
    nav = "".join(f'<a href="#{a}">{_e(t)}</a>' for a, t in anchors if f'<section id="{a}"' in body)
    page.html = (
        "<!DOCTYPE html>\n"
        '<html lang="en"><head><meta charset="utf-8">'
        f'<meta http-equiv="Content-Security-Policy" content="{CSP}">'
        '<meta name="viewport" content="width=device-width, initial-scale=1">'
        f'<meta name="generator" content="mjbench {_e(__version__)}">'
        f"<title>{_e(title)}</title><style>{STYLE}</style></head><body>"
        f"<header><h1>{_e(title)}</h1><p>{_e(subtitle)}; {plural(len(page.figures), 'figure')}; "
        f"written by mjbench {_e(__version__)} (mjbench report); one file, nothing loaded from elsewhere</p></header>"
        f"<nav>{nav}</nav><main>{body}</main>"
        '<div id="zoom" hidden><img alt=""><span class="help">wheel: zoom, drag: pan, double-click: fit, '
        "Esc or click here: close</span></div>"
        f"<script>{SCRIPT}</script></body></html>\n"
    )
    return page


def write_report(folder, out=None) -> Path:
    """Write the page of a run, compare, suite or tune folder to ``out`` (default
    FOLDER/report.html), atomically; returns its path. MjbenchInputError (nothing written) for
    a folder of none of the four kinds or an ``out`` that is a folder."""
    return write_report_page(folder, out)[0]


def write_report_page(folder, out=None) -> tuple[Path, ReportPage]:
    """:func:`write_report`, also returning the :class:`ReportPage`."""
    folder = Path(folder)
    folder_kind(folder)  # refuse before anything else
    out = Path(out) if out is not None else folder / REPORT_NAME
    if out.is_dir():
        raise MjbenchInputError(f"--out {out}: is a folder; give a file name such as {out / REPORT_NAME}")
    page = build_report(folder, out.parent)
    write_text_atomic(out, page.html)
    return out, page
