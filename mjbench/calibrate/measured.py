"""A measured log of the carts, read from CSV, an mjbench run.mcap or a QUARC .mat file.

Whatever the source, a log is the same :class:`MeasuredLog`: sample times (s, strictly
increasing, uniform or not) and per cart the applied motor voltage (V), the cart position
(m, the encoder's reading: displacement from where the cart stood at start-up, i.e. from the
scenario's ``platform.carts.NAME.position_m``) and, for a pendulum cart, the pendulum angle
(rad, from upright, mjbench's sign convention). Samples are taken as the encoders gave them:
quantized, with noise.

Formats (docs/calibration.md):

* CSV: a header row; a ``time_s`` column and per cart ``NAME.voltage_v``, ``NAME.position_m``
  and, for a pendulum cart, ``NAME.angle_rad``. Other columns are ignored.
* MCAP: an mjbench ``run.mcap``; the voltages, outputs y and angles at the record instants.
* MAT: a MATLAB file as QUARC's "To File" blocks write it (a matrix per block, row 0 the time,
  one row per signal). ``columns`` maps each log column to ``VARIABLE:ROW``
  (e.g. ``agent1.position_m=cart1:1``); ``time_s`` defaults to row 0 of the first variable named.

Every reader checks the log before anything is fitted or written: a missing column, an
unknown cart, a time that does not increase, a NaN or an empty log is a
:class:`~mjbench.errors.MjbenchInputError` naming the problem.
"""

from __future__ import annotations

import csv
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mjbench.errors import MjbenchInputError

SIGNALS = ("voltage_v", "position_m", "angle_rad")
MIN_SAMPLES = 20


@dataclass(frozen=True)
class CartLog:
    """One cart's measured signals at the log's sample times.

    Attributes:
        voltage_v: (T,) applied motor voltage (V), held until the next sample.
        position_m: (T,) cart displacement from its start position (m).
        angle_rad: (T,) pendulum angle from upright (rad), or None for a bare cart.
    """

    voltage_v: np.ndarray
    position_m: np.ndarray
    angle_rad: np.ndarray | None


@dataclass(frozen=True)
class MeasuredLog:
    """A measured log: sample times (T,) in s and one :class:`CartLog` per cart, by name."""

    time_s: np.ndarray
    carts: dict[str, CartLog]
    source: str
    notes: tuple[str, ...] = ()  # what the reader wants the user to know (printed as warnings)

    @property
    def duration_s(self) -> float:
        return float(self.time_s[-1] - self.time_s[0])

    def to_csv(self, path: str | Path) -> Path:
        """Write the log in the CSV format :func:`read_csv` reads (full float precision)."""
        from mjbench.io.atomic import write_text_atomic

        names, columns = ["time_s"], [self.time_s]
        for name, cart in self.carts.items():
            names += [f"{name}.voltage_v", f"{name}.position_m"]
            columns += [cart.voltage_v, cart.position_m]
            if cart.angle_rad is not None:
                names.append(f"{name}.angle_rad")
                columns.append(cart.angle_rad)
        table = np.column_stack(columns)
        lines = [",".join(names)] + [",".join(repr(float(v)) for v in row) for row in table]
        return write_text_atomic(path, "\n".join(lines) + "\n")


def read_measured_log(path: str | Path, scenario, *, columns: dict[str, str] | None = None) -> MeasuredLog:
    """Read a log by its extension (.csv, .mcap or a run folder, .mat) and check it against
    the scenario's carts."""
    path = Path(path)
    if path.is_dir() and (path / "run.mcap").is_file():
        path = path / "run.mcap"
    if not path.is_file():
        raise MjbenchInputError(f"{path}: no such log file (give a .csv, an mjbench run.mcap or a QUARC .mat file)")
    suffix = path.suffix.lower()
    if columns and suffix != ".mat":
        raise MjbenchInputError(f"--column maps the variables of a .mat file; {path.name} is not one")
    if suffix == ".csv":
        table = _read_csv_table(path)
    elif suffix == ".mcap":
        table, notes = _read_mcap_table(path)
    elif suffix == ".mat":
        table = _read_mat_table(path, columns or {})
    else:
        raise MjbenchInputError(f"{path}: unknown log format {suffix!r}; give a .csv, .mcap or .mat file")
    log = _checked_log(table, scenario, source=str(path))
    if suffix == ".mcap" and notes:
        log = MeasuredLog(log.time_s, log.carts, log.source, tuple(notes))
    return log


def _read_csv_table(path: Path) -> dict[str, np.ndarray]:
    try:
        with open(path, newline="") as handle:
            reader = csv.reader(handle)
            try:
                header = [name.strip() for name in next(reader)]
            except StopIteration:
                raise MjbenchInputError(f"{path}: the file is empty; a header row with time_s and the carts' columns is needed") from None
            rows = []
            for line, row in enumerate(reader, start=2):
                if not row or all(not cell.strip() for cell in row):
                    continue
                if len(row) != len(header):
                    raise MjbenchInputError(f"{path}: line {line} has {len(row)} values, the header {len(header)}")
                try:
                    rows.append([float(cell) for cell in row])
                except ValueError:
                    bad = next(cell for cell in row if not _is_float(cell))
                    raise MjbenchInputError(f"{path}: line {line}: {bad!r} is not a number") from None
    except UnicodeDecodeError:
        raise MjbenchInputError(f"{path}: not a text CSV file") from None
    if len(set(header)) != len(header):
        twice = sorted({n for n in header if header.count(n) > 1})
        raise MjbenchInputError(f"{path}: column(s) {twice} appear twice in the header")
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {name: data[:, k] for k, name in enumerate(header)}


def _is_float(text: str) -> bool:
    try:
        float(text)
        return True
    except ValueError:
        return False


def _read_mcap_table(path: Path) -> tuple[dict[str, np.ndarray], list[str]]:
    """The log's columns, and a note when its records are sparser than the control period (the
    voltage changed between records, and the replay holds it)."""
    from mjbench.io.replay import read_log

    log = read_log(path)
    series = log.series
    notes = []
    try:
        run = log.scenario()
        period, record = run.control.period_s, float(np.median(np.diff(series.time_s))) if series.time_s.size > 1 else 0.0
        if record > 1.5 * period:
            notes.append(f"{path}: records every {record * 1e3:g} ms, the controller ran every {period * 1e3:g} ms: "
                         "the voltage between records is taken as held, which the fit cannot tell from friction; "
                         "record at the control period (--set outputs.record_period_s=" + f"{period:g})")
    except Exception:  # noqa: BLE001 - a log from another mjbench version: no note
        pass
    table = {"time_s": np.asarray(series.time_s, dtype=float)}
    for k, name in enumerate(series.agents):
        table[f"{name}.voltage_v"] = series.voltage_v[:, k]
        table[f"{name}.position_m"] = series.output_m[:, k]
        if not np.all(np.isnan(series.angle_rad[:, k])):  # NaN for a bare cart
            table[f"{name}.angle_rad"] = series.angle_rad[:, k]
    return table, notes


def _read_mat_table(path: Path, columns: dict[str, str]) -> dict[str, np.ndarray]:
    import scipy.io

    if not columns:
        raise MjbenchInputError(
            f"{path}: a .mat log needs the column mapping: --column NAME.position_m=VARIABLE:ROW for each "
            "signal (QUARC's To File writes row 0 as the time)"
        )
    try:
        variables = scipy.io.loadmat(path)
    except Exception as error:  # scipy raises several types for a file that is not MATLAB's
        raise MjbenchInputError(f"{path}: not a readable MATLAB .mat file ({error})") from None
    table, first_variable = {}, None
    for column, where in columns.items():
        variable, _, row_text = where.partition(":")
        if variable not in variables or variable.startswith("__"):
            known = sorted(k for k in variables if not k.startswith("__"))
            raise MjbenchInputError(f"--column {column}={where}: {path.name} has no variable {variable!r}; it has {known}")
        matrix = np.atleast_2d(np.asarray(variables[variable], dtype=float))
        try:
            row = int(row_text) if row_text else (0 if column == "time_s" else 1)
        except ValueError:
            raise MjbenchInputError(f"--column {column}={where}: the row {row_text!r} is not a whole number") from None
        if not 0 <= row < matrix.shape[0]:
            raise MjbenchInputError(f"--column {column}={where}: {variable} has rows 0..{matrix.shape[0] - 1}")
        table[column] = matrix[row]
        first_variable = first_variable or (variable if column != "time_s" else None)
    if "time_s" not in table and first_variable is not None:
        table["time_s"] = np.atleast_2d(np.asarray(variables[first_variable], dtype=float))[0]
    return table


def _checked_log(table: dict[str, np.ndarray], scenario, *, source: str) -> MeasuredLog:
    """The log's columns checked against the scenario (each problem is one clear error)."""
    if "time_s" not in table:
        raise MjbenchInputError(f"{source}: no time_s column")
    carts = {c.name: c for c in scenario.platform.carts}
    prefixes = {}
    for column in table:
        if column == "time_s" or "." not in column:
            continue
        name, _, signal = column.partition(".")
        if signal not in SIGNALS:
            continue
        if name not in carts:
            raise MjbenchInputError(f"{source}: column {column!r} names cart {name!r}, which the scenario does not have; "
                                    f"its carts are {sorted(carts)}")
        prefixes.setdefault(name, set()).add(signal)
    if not prefixes:
        raise MjbenchInputError(f"{source}: no cart columns; expected NAME.voltage_v and NAME.position_m for carts of "
                                f"{sorted(carts)}")
    time = np.asarray(table["time_s"], dtype=float)
    if time.size < MIN_SAMPLES:
        raise MjbenchInputError(f"{source}: {time.size} sample{'' if time.size == 1 else 's'}; at least {MIN_SAMPLES} are needed")
    _check_finite(time, "time_s", source)
    steps = np.diff(time)
    if np.any(steps <= 0):
        k = int(np.argmax(steps <= 0)) + 1
        raise MjbenchInputError(f"{source}: time_s does not increase at sample {k} ({float(time[k - 1])!r} then {float(time[k])!r}); "
                                "samples must be in time order without repeats")
    logs = {}
    for name in [c.name for c in scenario.platform.carts if c.name in prefixes]:
        has = prefixes[name]
        pendulum = carts[name].pendulum != "none"
        needed = {"voltage_v", "position_m"} | ({"angle_rad"} if pendulum else set())
        missing = sorted(needed - has)
        if missing:
            raise MjbenchInputError(f"{source}: cart {name!r} lacks column(s) {[f'{name}.{s}' for s in missing]}")
        if not pendulum and "angle_rad" in has:
            raise MjbenchInputError(f"{source}: cart {name!r} has no pendulum in the scenario, but the log has {name}.angle_rad")
        values = {}
        for signal in sorted(needed):
            column = np.asarray(table[f"{name}.{signal}"], dtype=float)
            if column.shape != time.shape:
                raise MjbenchInputError(f"{source}: {name}.{signal} has {column.size} samples, time_s {time.size}")
            _check_finite(column, f"{name}.{signal}", source)
            values[signal] = column
        logs[name] = CartLog(values["voltage_v"], values["position_m"], values.get("angle_rad"))
    return MeasuredLog(time_s=time, carts=logs, source=source)


def _check_finite(values: np.ndarray, column: str, source: str) -> None:
    bad = ~np.isfinite(values)
    if bad.any():
        k = int(np.argmax(bad))
        raise MjbenchInputError(f"{source}: {column} is {float(values[k])!r} at sample {k}; every sample must be a finite number")


__all__ = ["CartLog", "MeasuredLog", "read_measured_log"]
