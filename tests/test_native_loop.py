"""The kernel's watched stepping loop (kernel.c ``mjb_step_watched``, :meth:`RunCore._native_periods`)
against the one-watch-period-at-a-time Python loop: the same trajectory, events, end and log
bytes, on scenarios where the loop must stop early (fault events due, the safety filter acting,
contacts, saturation, a pendulum past its limit)."""

from __future__ import annotations

import numpy as np
import pytest

from fast_path import fast_path_or_skip

from mjbench.io.mcap_log import McapSink
from mjbench.runner import run_scenario
from mjbench.scenario import load_scenario

fast_path_or_skip()


def _run(scenario, log, *, native: bool, monkeypatch):
    from mjbench.fast.dispatcher import FastNetworkDispatcher

    with monkeypatch.context() as patch:
        if not native:
            patch.setattr(FastNetworkDispatcher, "native_watch", lambda self, faults, filtered: None)
        return run_scenario(scenario, progress=False, sinks=(McapSink(log),))


@pytest.mark.parametrize("name, duration", [
    ("adverse/combined", 110.0),          # faults on sensors, actuators and links: events due at fault ticks
    ("adverse/safety_filter", 90.0),     # the filter's episodes (its ring counter)
    ("adverse/sensor_stuck", 60.0),      # contacts between carts, a pendulum past its limit
    ("adverse/actuator_saturation", 60.0),
])
def test_native_loop_equals_the_python_loop(name, duration, tmp_path, monkeypatch):
    scenario = load_scenario(f"scenarios/{name}.yaml", [f"duration={duration}"])
    python = _run(scenario, tmp_path / "python.mcap", native=False, monkeypatch=monkeypatch)
    native = _run(scenario, tmp_path / "native.mcap", native=True, monkeypatch=monkeypatch)
    assert native.steps == python.steps
    assert native.metrics == python.metrics  # its events and how the run ended included
    for key in ("time_s", "output_m", "angle_rad", "voltage_v", "weight_norm"):
        assert np.array_equal(getattr(native.series, key), getattr(python.series, key), equal_nan=True), key
    assert (tmp_path / "native.mcap").read_bytes() == (tmp_path / "python.mcap").read_bytes()
    kinds = {e["kind"] for e in native.metrics["events"]}
    assert kinds - {"adaptation_on"}, "the scenario should produce events for the loop to stop at"


def test_native_loop_is_used_and_takes_many_periods(monkeypatch):
    """The paper scenario steps through the kernel's loop, many watch periods per call."""
    from mjbench.stepping import core

    calls = []
    original = core.RunCore._native_periods

    def counted(self, periods):
        taken, look = original(self, periods)
        calls.append(taken)
        return taken, look

    monkeypatch.setattr(core.RunCore, "_native_periods", counted)
    scenario = load_scenario("scenarios/paper.yaml", ["duration=15"])
    result = run_scenario(scenario, progress=False)
    assert result.steps == 15000
    assert sum(calls) == 15000 and max(calls) == core.NATIVE_PERIODS * 10


def test_the_log_written_in_its_own_thread_is_the_same_file(tmp_path):
    """McapSink(threaded=True), the default, writes the bytes the run's own thread writes; an
    error in the writer thread reaches the run."""
    scenario = load_scenario("scenarios/adverse/combined.yaml", ["duration=70"])
    run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "thread.mcap"),))
    run_scenario(scenario, progress=False, sinks=(McapSink(tmp_path / "inline.mcap", threaded=False),))
    assert (tmp_path / "thread.mcap").read_bytes() == (tmp_path / "inline.mcap").read_bytes()

    class Broken(McapSink):
        def _write_block(self, block):
            raise OSError("no space left on device (test)")

    with pytest.raises(OSError, match="no space left"):
        run_scenario(scenario, progress=False, sinks=(Broken(tmp_path / "broken.mcap"),))
