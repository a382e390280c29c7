"""Each fault kind's exact transform, against values worked out by hand.

Part 1 drives :class:`mjbench.adverse.faults.FaultInjector` (the reference, Python) directly,
tick by tick, in the dispatcher's order (begin_tick, corrupt_readings, sent_messages, deliver,
actuate), with a control period T = 0.01 s and a fault window [0.1, 0.2) s: ticks 10..19.

Part 2 runs one scenario with every kind at once through both controllers, the reference
(mjbench.sim.dispatcher) and the compiled kernel (mjbench/fast/kernel.c), recording every tick
(T = 1 ms, window [0.8, 2.6) s: ticks 800..2599) on ideal sensors (the exact positions are the
encoder readings), and checks in the records of each that what the laws measured, what they
received and the voltages applied are the hand transforms of the plant's true state, the
messages sent and the voltages commanded. The consensus law is used there because it logs what
it received (r_m) and broadcasts its measured position.
"""

from __future__ import annotations

import numpy as np
import pytest
from fast_path import fast_path_or_skip

from mjbench.adverse.faults import FaultInjector
from mjbench.scenario import load_scenario

NAMES = ("agent1", "agent2", "agent3")
CHANNELS = {"agent1": {"position": 0, "angle": 1}, "agent2": {"position": 2}, "agent3": {"position": 3, "angle": 4}}
T = 0.01  # s, the control period of part 1
WINDOW = "start_s: 0.1, end_s: 0.2"  # ticks 10 .. 19
ACTIVE = range(10, 20)


def _faults(*entries: str) -> tuple:
    """The scenario's fault objects for these YAML entries (validated by the schema)."""
    return load_scenario("scenarios/paper.yaml", [f"faults=[{', '.join(entries)}]"]).faults


def _injector(*entries: str, seed: int = 0) -> FaultInjector:
    return FaultInjector(_faults(*entries), NAMES, CHANNELS, T, seed)


def _own_generator(seed: int, count: int, k: int) -> np.random.Generator:
    """Fault k's generator as the docstring of mjbench/adverse/faults.py specifies it: one per
    fault, spawned from the scenario seed with SeedSequence."""
    return np.random.default_rng(np.random.SeedSequence(seed).spawn(count)[k])


def _sensor_run(injector, ticks=40, channel=2):
    """Readings r_k = 1 + k on ``channel`` (other channels 0.5) through the sensor faults."""
    out = []
    for k in range(ticks):
        t = k * T
        injector.begin_tick(t)
        readings = np.full(5, 0.5)
        readings[channel] = 1.0 + k
        out.append(injector.corrupt_readings(t, readings).copy())
    return np.array(out)


# --- part 1: the reference injector, tick by tick -----------------------------------------


@pytest.mark.parametrize("fault, transform", [
    ("{kind: actuator_deadzone, agent: agent2, width_v: 1.0, %s}",
     {-3.0: -2.0, -1.0: 0.0, -0.5: 0.0, 0.0: 0.0, 0.5: 0.0, 1.0: 0.0, 1.5: 0.5, 3.0: 2.0, 12.0: 11.0}),
    ("{kind: actuator_gain, agent: agent2, gain: 0.3, %s}", {-3.0: -0.9, 0.0: 0.0, 2.0: 0.6, 12.0: 3.6}),
    ("{kind: actuator_bias, agent: agent2, volts: 1.5, %s}", {-3.0: -1.5, 0.0: 1.5, 9.5: 11.0}),  # before the DAC clip
    ("{kind: actuator_saturation, agent: agent2, limit_v: 1.0, %s}", {-3.0: -1.0, -1.0: -1.0, -0.5: -0.5, 0.0: 0.0, 0.7: 0.7, 3.0: 1.0}),
])
def test_actuator_faults_transform_the_commanded_voltage_inside_their_window_only(fault, transform):
    injector = _injector(fault % WINDOW)
    for u, expected in transform.items():
        for tick in (9, 10, 19, 20):  # the last tick before, the first and last inside, the first after
            got = injector.actuate(tick * T, np.array([7.0, u, -7.0]))
            assert got[0] == 7.0 and got[2] == -7.0  # only agent 2's actuator
            assert got[1] == pytest.approx(expected if tick in ACTIVE else u, abs=1e-15), (u, tick)


def test_a_dead_zone_just_past_its_width_passes_the_excess():
    injector = _injector("{kind: actuator_deadzone, agent: agent1, width_v: 0.25, %s}" % WINDOW)
    assert injector.actuate(0.1, np.array([0.25 + 2**-20, 5.0, 0.0])).tolist() == [2**-20, 5.0, 0.0]
    assert injector.actuate(0.1, np.array([-(0.25 + 2**-20), 5.0, 0.0])).tolist() == [-(2**-20), 5.0, 0.0]


def test_sensor_bias_adds_its_value_and_drift_its_rate_times_the_time_since_start():
    bias = _sensor_run(_injector("{kind: sensor_bias, agent: agent2, channel: position, value: 0.25, %s}" % WINDOW))
    drift = _sensor_run(_injector("{kind: sensor_drift, agent: agent2, channel: position, rate_per_s: 0.5, %s}" % WINDOW))
    for k in range(40):
        inside = k in ACTIVE
        assert bias[k, 2] == (1.0 + k + 0.25 if inside else 1.0 + k)
        # rate x (t - start_s): 0 at the first tick, 0.5 x 0.09 = 0.045 at the last
        assert drift[k, 2] == pytest.approx(1.0 + k + (0.5 * (k * T - 0.1) if inside else 0.0), abs=1e-14), k
        assert np.all(np.delete(bias[k], 2) == 0.5) and np.all(np.delete(drift[k], 2) == 0.5)
    assert drift[10, 2] == 11.0 and drift[19, 2] == pytest.approx(20.0 + 0.045, abs=1e-14)


def test_stuck_holds_the_last_reading_before_its_window_then_lets_go():
    out = _sensor_run(_injector("{kind: sensor_stuck, agent: agent2, channel: position, %s}" % WINDOW))
    assert out[9, 2] == 10.0
    assert out[10:20, 2].tolist() == [10.0] * 10  # r_9, not the new reading r_10 = 11
    assert out[20:, 2].tolist() == [1.0 + k for k in range(20, 40)]
    # stuck from t = 0: there is no earlier reading, so the first one is held
    first = _sensor_run(_injector("{kind: sensor_stuck, agent: agent2, channel: position, start_s: 0.0}"))
    assert first[:, 2].tolist() == [1.0] * 40


def test_a_second_stuck_window_holds_the_reading_before_it_not_the_old_held_value():
    out = _sensor_run(_injector("{kind: sensor_stuck, agent: agent2, channel: position, %s}" % WINDOW,
                                "{kind: sensor_stuck, agent: agent2, channel: position, start_s: 0.3, end_s: 0.35}"))
    assert out[10:20, 2].tolist() == [10.0] * 10 and out[30:35, 2].tolist() == [30.0] * 5 and out[35, 2] == 36.0


def test_dropout_holds_the_last_good_value_on_the_ticks_its_own_generator_loses():
    out = _sensor_run(_injector("{kind: sensor_bias, agent: agent1, channel: angle, value: 1.0, %s}" % WINDOW,
                                "{kind: sensor_dropout, agent: agent2, channel: position, probability: 0.5, %s}" % WINDOW,
                                seed=7))
    rng = _own_generator(7, 2, 1)
    lost = []
    for k in range(40):
        if k in ACTIVE and rng.random() < 0.5:
            lost.append(k)
            assert out[k, 2] == out[k - 1, 2]  # held: the last value that got through
        else:
            assert out[k, 2] == 1.0 + k
    assert 1 <= len(lost) <= 9, lost  # this seed loses some and keeps some
    # with probability 1 every reading in the window is lost: the last one before it is held
    always = _sensor_run(_injector("{kind: sensor_dropout, agent: agent2, channel: position, probability: 1.0, %s}" % WINDOW))
    assert always[10:20, 2].tolist() == [10.0] * 10 and always[20, 2] == 21.0
    never = _sensor_run(_injector("{kind: sensor_dropout, agent: agent2, channel: position, probability: 0.0, %s}" % WINDOW))
    assert never[:, 2].tolist() == [1.0 + k for k in range(40)]


def test_noise_is_its_own_generators_normal_draws_with_the_stated_spread():
    entry = "{kind: sensor_noise, agent: agent2, channel: position, std: 0.004, start_s: 0.1, end_s: 100.1}"
    out = _sensor_run(_injector(entry, seed=3), ticks=10020)
    noise = out[:, 2] - (1.0 + np.arange(10020))
    assert np.all(noise[:10] == 0.0) and np.all(noise[10010:] == 0.0)
    rng = _own_generator(3, 1, 0)
    expected = np.array([rng.normal(0.0, 0.004) for _ in range(10000)])
    np.testing.assert_allclose(noise[10:10010], expected, rtol=0, atol=1e-11)  # (1 + k + n) - (1 + k): rounding only
    inside = noise[10:10010]
    assert inside.std() == pytest.approx(0.004, rel=0.03)  # 10000 samples: the spread of s is 0.7 %
    assert abs(inside.mean()) < 4 * 0.004 / np.sqrt(inside.size)


def _link_run(injector, sender="agent1", receiver="agent2", ticks=40):
    """Messages m_k = 100 + k broadcast at tick k - 1, y0_k = -k; what the receiver gets at tick k."""
    got = []
    for k in range(ticks):
        t = k * T
        injector.begin_tick(t)
        sent = injector.sent_messages(t, [100.0 + k, 200.0 + k, 300.0 + k], -float(k))
        value = -float(k) if sender == "leader" else sent[NAMES.index(sender)]
        got.append(injector.deliver(t, sender, receiver, value))
    return got


@pytest.mark.parametrize("delay_s, ticks", [(0.05, 5), (0.049, 5), (0.054, 5), (0.03, 3), (0.001, 1)])
def test_link_delay_is_exactly_the_whole_number_of_control_ticks(delay_s, ticks):
    got = _link_run(_injector(f"{{kind: link_delay, sender: agent1, receiver: agent2, delay_s: {delay_s}, {WINDOW}}}"))
    for k, value in enumerate(got):
        assert value == (100.0 + k - ticks if k in ACTIVE else 100.0 + k), (k, value)


def test_link_delay_from_the_start_gives_zero_before_the_first_message_and_delays_the_leader_too():
    got = _link_run(_injector("{kind: link_delay, sender: agent1, receiver: agent2, delay_s: 0.05, start_s: 0.0}"))
    assert got[:5] == [0.0] * 5 and got[5:] == [100.0 + k - 5 for k in range(5, 40)]
    leader = _link_run(_injector("{kind: link_delay, sender: leader, receiver: agent1, delay_s: 0.02, %s}" % WINDOW),
                       sender="leader", receiver="agent1")
    assert leader == [-float(k - 2) if k in ACTIVE else -float(k) for k in range(40)]


def test_link_cut_holds_the_last_message_delivered_before_it():
    got = _link_run(_injector("{kind: link_cut, sender: agent1, receiver: agent2, %s}" % WINDOW))
    assert got[:10] == [100.0 + k for k in range(10)] and got[10:20] == [109.0] * 10
    assert got[20:] == [100.0 + k for k in range(20, 40)]
    assert _link_run(_injector("{kind: link_cut, sender: agent1, receiver: agent2, start_s: 0.0}"))[:3] == [0.0] * 3


def test_link_loss_holds_the_last_message_on_the_ticks_its_own_generator_loses():
    got = _link_run(_injector("{kind: link_cut, sender: agent2, receiver: agent3, %s}" % WINDOW,
                              "{kind: link_loss, sender: agent1, receiver: agent2, probability: 0.4, %s}" % WINDOW, seed=5))
    rng = _own_generator(5, 2, 1)
    lost = 0
    for k, value in enumerate(got):
        if k in ACTIVE and rng.random() < 0.4:
            lost += 1
            assert value == got[k - 1]
        else:
            assert value == 100.0 + k
    assert 1 <= lost <= 9


def test_false_reference_sends_an_offset_or_a_fixed_value():
    injector = _injector("{kind: false_reference, agent: agent1, offset_m: 0.05, %s}" % WINDOW,
                         "{kind: false_reference, agent: agent3, value_m: -0.03, %s}" % WINDOW)
    for k in (9, 10, 19, 20):
        sent = injector.sent_messages(k * T, [0.5, 0.25, 0.125], 0.0)
        assert sent == ([0.55, 0.25, -0.03] if k in ACTIVE else [0.5, 0.25, 0.125])


def test_fault_events_mark_the_first_and_the_first_inactive_tick():
    injector = _injector("{kind: sensor_bias, agent: agent2, channel: position, value: 1.0, %s}" % WINDOW,
                         "{kind: link_cut, sender: leader, receiver: agent1, start_s: 0.15}")
    for k in range(40):
        injector.begin_tick(k * T)
    assert [(e.kind, e.fault, e.target, round(e.time_s, 12)) for e in injector.events] == [
        ("fault_start", "sensor_bias", "agent2/position", 0.1),
        ("fault_start", "link_cut", "leader->agent1", 0.15),
        ("fault_end", "sensor_bias", "agent2/position", 0.2),
    ]


# --- part 2: both controllers, every tick recorded ------------------------------------------

RUN_WINDOW = "start_s: 0.8, end_s: 2.6"
EVERY_KIND = "[" + ", ".join(entry % RUN_WINDOW if "%s" in entry else entry for entry in (
    "{kind: sensor_dropout, agent: agent1, channel: angle, probability: 0.5, %s}",
    "{kind: sensor_noise, agent: agent1, channel: position, std: 0.002, %s}",
    "{kind: sensor_bias, agent: agent2, channel: position, value: 0.01, %s}",
    "{kind: sensor_drift, agent: agent3, channel: position, rate_per_s: 0.02, %s}",
    "{kind: sensor_stuck, agent: agent3, channel: angle, %s}",
    "{kind: actuator_gain, agent: agent1, gain: 0.3, %s}",
    "{kind: actuator_saturation, agent: agent2, limit_v: 0.5, start_s: 2.6, end_s: 4.0}",  # after the bias
    "{kind: actuator_bias, agent: agent2, volts: 1.5, %s}",
    "{kind: actuator_deadzone, agent: agent3, width_v: 1.0, %s}",
    "{kind: link_cut, sender: leader, receiver: agent1, %s}",
    "{kind: link_delay, sender: agent1, receiver: agent2, delay_s: 0.05, %s}",
    "{kind: link_loss, sender: agent2, receiver: agent3, probability: 0.5, %s}",
)) + "]"
RUN = ["duration=4", "analysis.window_start_s=0.5", "leader.command.start_s=0.2", "leader.command.half_period_s=1.0",
       "controller.law=consensus", "sensors.ideal=true", "outputs.record_period_s=0.001", f"faults={EVERY_KIND}"]


class _EveryRow:
    """A run sink that keeps every recorded row (mjbench.sim.recorder.RecordBlock), concatenated."""

    def start(self, context):
        self.count, self.blocks = 0, []

    def advance(self, store):
        if store.count > self.count:
            block = store.block(self.count, store.count)
            self.blocks.append({
                "time_s": np.array(block.time_s), "y0": np.array(block.leader_output_m), "y": np.array(block.output_m),
                "theta": np.array(block.angle_rad), "u": np.array(block.voltage_v),
                "u_cmd": np.array(block.commanded_voltage_v), "meas": [np.array(m) for m in block.measurements],
                "r": [np.array(f["r_m"]) for f in block.fields],
            })
            self.count = store.count

    def event(self, event):
        pass  # the events are not what this sink checks

    def finish(self, status):
        self.status = status

    def rows(self) -> dict:
        out = {key: np.concatenate([b[key] for b in self.blocks]) for key in ("time_s", "y0", "y", "theta", "u", "u_cmd")}
        out["meas"] = [np.concatenate([b["meas"][k] for b in self.blocks]) for k in range(3)]
        out["r"] = [np.concatenate([b["r"][k] for b in self.blocks]).reshape(-1) for k in range(3)]
        return out


_RUNS: dict = {}


def _every_kind_run(implementation: str) -> dict:
    """The rows of the every-kind scenario on one controller (run once per module)."""
    if implementation == "fast":
        fast_path_or_skip("the compiled controller needs a C compiler")
    if implementation not in _RUNS:
        from mjbench.runner import run_scenario

        sink = _EveryRow()
        result = run_scenario(load_scenario("scenarios/paper.yaml", RUN + [f"controller.implementation={implementation}"]),
                              progress=False, sinks=(sink,))
        assert result.implementation == implementation and sink.status.state == "completed"
        _RUNS[implementation] = sink.rows()
    rows = _RUNS[implementation]
    t = rows["time_s"]
    assert t.size == 4000 and np.array_equal(t, np.arange(4000) * 0.001)  # every tick, t = k T
    return rows


@pytest.fixture(params=["reference", "fast"])
def every_kind(request):
    return _every_kind_run(request.param)


def _inside(t, start=0.8, end=2.6):
    inside = (t >= start - 1e-12) & (t < end - 1e-12)
    assert np.count_nonzero(inside) == int(round((end - start) / 0.001))  # 1800 ticks for [0.8, 2.6)
    return inside


def test_every_run_sensor_fault_is_its_transform_of_the_true_state(every_kind):
    rows = every_kind
    t, y, theta = rows["time_s"], rows["y"], rows["theta"]
    m1, m2, m3 = rows["meas"]  # [x, theta, xdot, thetadot] / [x, xdot]
    inside = _inside(t)
    outside = ~inside
    # agent 2's position: bias 0.01 m
    np.testing.assert_allclose(m2[inside, 0] - y[inside, 1], 0.01, rtol=0, atol=1e-15)
    assert np.array_equal(m2[outside, 0], y[outside, 1])
    # agent 1's position: N(0, 0.002^2) noise, nothing outside
    noise = m1[inside, 0] - y[inside, 0]
    assert noise.std() == pytest.approx(0.002, rel=0.1) and abs(noise.mean()) < 4 * 0.002 / np.sqrt(noise.size)
    assert np.array_equal(m1[outside, 0], y[outside, 0])
    # agent 3's position: drift 0.02 m/s x (t - 0.8 s)
    np.testing.assert_allclose(m3[inside, 0] - y[inside, 2], 0.02 * (t[inside] - 0.8), rtol=0, atol=1e-15)
    assert np.array_equal(m3[outside, 0], y[outside, 2])
    # agent 3's angle: stuck at the reading of the tick before the window (t = 0.799 s)
    first = int(np.flatnonzero(inside)[0])
    assert first == 800 and np.all(m3[inside, 1] == theta[first - 1, 2])
    assert np.ptp(theta[inside, 2]) > 1e-3  # the true angle moved meanwhile
    assert np.array_equal(m3[outside, 1], theta[outside, 2])
    # agent 1's angle: each tick in the window is the true reading or the previous one held
    fresh = m1[:, 1] == theta[:, 0]
    held = np.zeros_like(fresh)
    held[1:] = m1[1:, 1] == m1[:-1, 1]
    assert np.all(fresh[outside]) and np.all((fresh | held)[inside])
    assert 0.4 < np.mean(~fresh[inside]) < 0.6  # probability 0.5


def test_every_run_actuator_fault_is_its_transform_of_the_commanded_voltage(every_kind):
    rows = every_kind
    t, u, u_cmd = rows["time_s"], rows["u"], rows["u_cmd"]
    inside = _inside(t)
    saturating = _inside(t, 2.6, 4.0)
    dac = lambda v: np.clip(v, -10.0, 10.0)  # noqa: E731 - the +/-10 V DAC after the faults
    expected = dac(u_cmd.copy())
    expected[inside, 0] = dac(0.3 * u_cmd[inside, 0])  # agent 1: gain 0.3
    expected[saturating, 1] = dac(np.clip(u_cmd[saturating, 1], -0.5, 0.5))  # agent 2: saturation at 0.5 V
    expected[inside, 1] = dac(u_cmd[inside, 1] + 1.5)  # agent 2: bias 1.5 V
    v = u_cmd[inside, 2]
    expected[inside, 2] = dac(np.where(np.abs(v) <= 1.0, 0.0, v - np.sign(v) * 1.0))  # agent 3: dead zone 1 V
    np.testing.assert_allclose(u, expected, rtol=0, atol=1e-15)
    # each fault acted on this run: the saturation had voltages to cut both ways, the dead zone
    # voltages inside and outside its width
    assert np.any(u_cmd[saturating, 1] > 0.5) and np.any(u_cmd[saturating, 1] < -0.5)
    assert np.any(np.abs(v) <= 1.0) and np.any(np.abs(v) > 1.0)


def test_every_run_link_fault_is_its_transform_of_the_messages_sent(every_kind):
    """Consensus: agent i broadcasts its measured position at tick k, delivered at k + 1;
    agent 1 hears only the leader (r_1 = y0 of the tick), agent 2 only agent 1, agent 3 only agent 2."""
    rows = every_kind
    t, y0, (m1, m2, _), (r1, r2, r3) = rows["time_s"], rows["y0"], rows["meas"], rows["r"]
    inside = _inside(t)
    k = np.arange(t.size)
    first = int(np.flatnonzero(inside)[0])
    # leader -> agent 1 cut: y0 of the last tick before the window, held
    assert np.array_equal(r1[~inside], y0[~inside]) and np.all(r1[inside] == y0[first - 1])
    assert np.ptp(y0[inside]) > 0.01
    # agent 1 -> agent 2 delayed 0.05 s: exactly 50 ticks more than the one-tick delivery
    later = k[1:]
    nominal = later[~inside[1:]]
    assert np.array_equal(r2[nominal], m1[nominal - 1, 0])
    delayed = k[inside]
    assert np.array_equal(r2[delayed], m1[delayed - 1 - 50, 0])
    assert not np.array_equal(r2[delayed], m1[delayed - 1 - 49, 0]) and not np.array_equal(r2[delayed], m1[delayed - 1 - 51, 0])
    # agent 2 -> agent 3 lossy (0.5): the newest message or, when lost, the last one delivered
    fresh = r3[1:] == m2[:-1, 0]
    held = r3[1:] == r3[:-1]
    assert np.all(fresh[~inside[1:]]) and np.all((fresh | held)[inside[1:]])
    assert 0.4 < np.mean(~fresh[inside[1:]]) < 0.6
