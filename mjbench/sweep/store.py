"""A sweep's results folder: ``runs.jsonl`` appended as runs finish, tables rewritten at the end.

``DIR/runs.jsonl`` holds one JSON object per finished run, appended with one ``write`` and an
``fsync`` while SIGINT / SIGTERM are held back, so Ctrl-C or a kill never loses a run that was
recorded and never leaves half a line (a line cut short by a power loss is dropped when the
file is next opened, and that run runs again). When a run id occurs twice, the last record wins.

Resume semantics (:func:`runs_to_skip`): a run is done, and skipped, when its latest record has
status ``ok``, ``stopped`` or ``diverged`` (what the simulation gave; it would give it again) or
``failed`` (an exception or a refused design check, deterministic too; ``--retry-failed`` runs
those again). ``lost`` (the worker died: killed, out of memory, a Ray node gone) is always run
again, and so is a run that was in flight when the sweep was interrupted (it has no record).

``DIR/runs.csv`` (and ``DIR/runs.parquet`` when pyarrow is installed) is one row per recorded run
of the plan, in plan order: the run's description, status, error, times, axis values
(``axis:NAME``), the keys they set (``param:KEY``) and the metrics (``AGENT.METRIC``).
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import signal
from contextlib import contextmanager
from pathlib import Path

from mjbench.io.atomic import write_text_atomic

FINAL_STATUSES = ("ok", "stopped", "diverged", "failed")
STATUSES = FINAL_STATUSES + ("lost",)
RUNS_FILE = "runs.jsonl"
FIXED_COLUMNS = ("run_id", "index", "point", "repetition", "seed", "arm", "status", "error", "started_at",
                 "wall_time_s", "sim_time_s", "executor")


class RunStore:
    """The append-only run log of one sweep folder."""

    def __init__(self, out: str | Path):
        self.out = Path(out)
        self.path = self.out / RUNS_FILE
        self.warnings: list[str] = []
        self._fd: int | None = None

    def read(self) -> dict[str, dict]:
        """The latest record of every run id (a missing file is an empty log)."""
        self.warnings = []
        if not self.path.is_file():
            return {}
        data = self.path.read_bytes()
        lines = data.split(b"\n")
        if lines and lines[-1] == b"":
            lines.pop()
        elif lines:
            lines.pop()  # cut short (the process died mid-write): that run runs again
            self.warnings.append(f"{self.path}: the last line is incomplete and is ignored")
        records: dict[str, dict] = {}
        for number, line in enumerate(lines, start=1):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except (json.JSONDecodeError, UnicodeDecodeError):
                record = None
            if not (isinstance(record, dict) and isinstance(record.get("run_id"), str)
                    and record.get("status") in STATUSES):
                self.warnings.append(f"{self.path}: line {number} is not a run record and is ignored")
                continue
            records[record["run_id"]] = record
        return records

    def open(self) -> None:
        """Create the folder, drop an incomplete last line, and open the log for appending."""
        self.out.mkdir(parents=True, exist_ok=True)
        if self.path.is_file():
            data = self.path.read_bytes()
            if data and not data.endswith(b"\n"):
                with open(self.path, "r+b") as stream:
                    stream.truncate(data.rfind(b"\n") + 1)
        self._fd = os.open(self.path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)

    def append(self, record: dict) -> None:
        """Append one record durably (one write + fsync, signals held back meanwhile)."""
        if self._fd is None:
            self.open()
        line = (json.dumps(_json_safe(record), sort_keys=True, allow_nan=False, default=str) + "\n").encode("utf-8")
        with signals_held():
            written = 0
            while written < len(line):
                written += os.write(self._fd, line[written:])
            os.fsync(self._fd)

    def close(self) -> None:
        if self._fd is not None:
            os.close(self._fd)
            self._fd = None


def _json_safe(value):
    """The value with every non-finite float replaced by None (strict JSON has no NaN)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: _json_safe(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_json_safe(v) for v in value]
    return value


def runs_to_skip(records: dict[str, dict], *, retry_failed: bool = False) -> set[str]:
    """Run ids whose latest record is final (see the module docstring)."""
    final = set(FINAL_STATUSES) - ({"failed"} if retry_failed else set())
    return {run_id for run_id, record in records.items() if record.get("status") in final}


@contextmanager
def signals_held():
    """Hold SIGINT and SIGTERM back until the block ends (main thread only; elsewhere a no-op)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held = {signal.SIGINT, signal.SIGTERM}
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def table_rows(plan, records: dict[str, dict]) -> list[dict]:
    """One flat row per recorded run of the plan, in plan order."""
    rows = []
    for spec in plan.runs:
        record = records.get(spec.run_id)
        if record is None:
            continue
        row = {name: record.get(name) for name in FIXED_COLUMNS}
        row.update({name: getattr(spec, name) for name in ("run_id", "index", "point", "repetition", "seed", "arm")})
        for label, value in spec.axes.items():
            row[f"axis:{label}"] = value
        for key, value in spec.params.items():
            row[f"param:{key}"] = value
        for agent, values in ((record.get("metrics") or {}).get("agents") or {}).items():
            for metric, value in values.items():
                row[f"{agent}.{metric}"] = value
        rows.append(row)
    return rows


def write_tables(out: str | Path, plan, records: dict[str, dict]) -> list[Path]:
    """Rewrite ``runs.csv`` (and ``runs.parquet`` with pyarrow); returns the files written."""
    out = Path(out)
    rows = table_rows(plan, records)
    columns = list(FIXED_COLUMNS)
    for row in rows:
        columns += [c for c in row if c not in columns]
    written = [write_text_atomic(out / "runs.csv", _csv_text(rows, columns))]
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        return written
    written.append(_write_parquet(out / "runs.parquet", rows, columns))
    return written


def _cell(value):
    if isinstance(value, (list, dict)):
        return json.dumps(value, sort_keys=True)
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _csv_text(rows: list[dict], columns: list[str]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns, lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({c: ("" if _cell(row.get(c)) is None else _cell(row.get(c))) for c in columns})
    return buffer.getvalue()


def _write_parquet(path: Path, rows: list[dict], columns: list[str]) -> Path:
    import tempfile

    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = {}
    for column in columns:
        values = [_cell(row.get(column)) for row in rows]
        present = [v for v in values if v is not None]
        if not present and column not in FIXED_COLUMNS and not column.startswith(("axis:", "param:")):
            arrays[column] = pa.array(values, type=pa.float64())  # a metric that is null in every row
        elif present and all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in present):
            kind = pa.int64() if all(isinstance(v, int) for v in present) else pa.float64()
            arrays[column] = pa.array(values, type=kind)
        elif present and all(isinstance(v, bool) for v in present):
            arrays[column] = pa.array(values, type=pa.bool_())
        else:
            arrays[column] = pa.array([None if v is None else str(v) for v in values], type=pa.string())
    table = pa.table(arrays)
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    os.close(handle)
    try:
        pq.write_table(table, temporary)
        os.replace(temporary, path)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return path
