"""The stability_monitor node in a SingleThreadedExecutor, fed synthetic FootPressureSeries
messages by a fake simulator that publishes no per-sample stream at all."""
import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from gait_interfaces.msg import FootPressureSeries, StabilityVerdict  # noqa: E402
from stability_monitor_node.monitor_node import StabilityMonitor, series_qos  # noqa: E402


def to_msg(s):
    """A conftest RunSeries as the simulator would publish it."""
    m = FootPressureSeries()
    m.header.stamp.sec = int(s.stamp)
    m.header.stamp.nanosec = int(round((s.stamp - int(s.stamp)) * 1e9)) % 1_000_000_000
    m.trial_id = s.trial_id
    m.repetition = int(s.repetition)
    m.runs_in_trial = int(s.runs_in_trial)
    m.last_in_trial = bool(s.last_in_trial)
    m.stamps = s.stamps.tolist()
    m.phase = s.phase.astype(np.uint8).tolist()
    p = np.asarray(s.pressures, dtype=float).reshape(-1, 4)
    m.left_front, m.left_back, m.right_front, m.right_back = (p[:, k].tolist() for k in range(4))
    m.fell = bool(s.fell)
    m.fall_time = float(s.fall_time)
    m.fall_reason = s.fall_reason
    m.n_cycles = int(s.n_cycles)
    return m


class _LogSpy:
    """Wraps a node's logger and keeps what was logged at error level."""

    def __init__(self, logger):
        self._logger = logger
        self.errors = []

    def error(self, text, **kw):
        self.errors.append(text)
        return self._logger.error(text, **kw)

    def __getattr__(self, name):
        return getattr(self._logger, name)


class Harness:
    def __init__(self, context, spin, namespaces=("",), **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        if namespaces != ("",):
            overrides.append(Parameter("sim_namespaces", value=list(namespaces)))
        self.monitor = StabilityMonitor(context=context, parameter_overrides=overrides)
        self.log = _LogSpy(self.monitor.get_logger())
        self.monitor._logger = self.log        # Node.get_logger() returns this attribute
        self.sim = rclpy.create_node("fake_sim", context=context)
        # The simulator's publisher profile; no /foot_pressure or /joint_states publisher exists.
        self.pubs = {ns: self.sim.create_publisher(FootPressureSeries, f"{ns}/foot_pressure_series", series_qos())
                     for ns in namespaces}
        self.verdicts = []
        self.sim.create_subscription(StabilityVerdict, "/stability_verdict", self.verdicts.append,
                                     QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        self.executor = SingleThreadedExecutor(context=context)
        self.executor.add_node(self.monitor)
        self.executor.add_node(self.sim)
        self.spin = spin
        ok = spin(self.executor, lambda: all(p.get_subscription_count() >= 1 for p in self.pubs.values())
                  and self.monitor.count_publishers("/stability_verdict") >= 1
                  and self.sim.count_subscribers("/stability_verdict") >= 1
                  and len(self.monitor.get_publisher_names_and_types_by_node("fake_sim", "/")) > 0, 10.0)
        assert ok, "discovery did not complete"
        spin(self.executor, lambda: False, 0.3)  # let the verdict reader match too

    def publish(self, series, ns=""):
        for s in series:
            self.pubs[ns].publish(s if isinstance(s, FootPressureSeries) else to_msg(s))

    def wait_for(self, n, timeout=15.0):
        return self.spin(self.executor, lambda: len(self.verdicts) >= n, timeout)

    def close(self):
        self.executor.shutdown()
        self.monitor.destroy_node()
        self.sim.destroy_node()


@pytest.fixture
def harness(ros_context, spin):
    made = []

    def make(**kw):
        h = Harness(ros_context, spin, **kw)
        made.append(h)
        return h
    yield make
    for h in made:
        h.close()


def test_verdicts_for_stable_fallen_and_irregular_trials(harness, streams):
    h = harness()
    rng = np.random.default_rng(0)
    series = (streams.trial_series("ok", ["regular", "regular"], rng)
              + streams.trial_series("fall", ["regular", "fell"], rng)
              + streams.trial_series("wobbly", ["noisy"], rng))
    # All series are published before the monitor's callback ever runs, as when the simulator
    # shares the single-threaded executor: the reliable keep-last queue must hold them.
    h.publish(series)
    assert h.wait_for(8), [(v.trial_id, v.repetition) for v in h.verdicts]
    h.spin(h.executor, lambda: False, 0.3)  # no extra verdicts may follow
    got = [(v.trial_id, v.repetition, v.stable, v.fell) for v in h.verdicts]
    assert got == [("ok", 0, True, False), ("ok", 1, True, False), ("ok", -1, True, False),
                   ("fall", 0, True, False), ("fall", 1, False, True), ("fall", -1, False, True),
                   ("wobbly", 0, False, False), ("wobbly", -1, False, False)]
    ok_trial = h.verdicts[2]
    assert ok_trial.runs == 2 and ok_trial.falls == 0 and ok_trial.threshold == 0.5
    assert ok_trial.min_regularity >= 0.5 and len(ok_trial.regularity) == 4
    fall_trial = h.verdicts[5]
    assert fall_trial.runs == 2 and fall_trial.falls == 1
    assert h.verdicts[6].min_regularity < 0.5
    assert math.isnan(h.verdicts[4].min_regularity) and "torso tilt" in h.verdicts[4].reason
    # the verdict carries the series' header stamp (simulation time at the run's end)
    assert h.verdicts[0].header.stamp.sec == int(series[0].stamp)
    # the monitor reads no per-sample stream
    assert h.monitor.count_publishers("/foot_pressure") == 0
    assert not any(t.endswith("foot_pressure") for t, _ in h.monitor.get_subscriber_names_and_types_by_node(
        "stability_monitor", "/"))


def test_threshold_parameter_and_validation(harness, streams):
    h = harness(threshold=1e6)
    res = h.monitor.set_parameters([Parameter("threshold", value=-0.5)])
    assert not res[0].successful and "threshold" in res[0].reason
    res = h.monitor.set_parameters([Parameter("cycles", value=0)])
    assert not res[0].successful
    h.publish(streams.trial_series("strict", ["regular"], np.random.default_rng(1)))
    assert h.wait_for(2)
    assert not h.verdicts[0].stable and h.verdicts[0].threshold == 1e6
    assert h.monitor.set_parameters([Parameter("threshold", value=0.5)])[0].successful
    h.publish(streams.trial_series("normal", ["regular"], np.random.default_rng(1)))
    assert h.wait_for(4)
    assert h.verdicts[2].stable and h.verdicts[3].stable and h.verdicts[3].threshold == 0.5


def test_invalid_initial_threshold_is_rejected(ros_context):
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException):
        StabilityMonitor(context=ros_context, parameter_overrides=[Parameter("threshold", value=0.0)])


def test_two_workers_interleaved_series_do_not_mix(harness, streams):
    h = harness(namespaces=("/w0", "/w1"))
    rng = np.random.default_rng(2)
    a = streams.trial_series("A", ["regular", "regular"], rng)
    b = streams.trial_series("B", ["regular", "fell"], rng)
    for sa, sb in zip(a, b):
        h.publish([sa], "/w0")
        h.publish([sb], "/w1")
    assert h.wait_for(6)
    trials = {v.trial_id: v for v in h.verdicts if v.repetition == -1}
    assert trials["A"].stable and trials["A"].runs == 2
    assert not trials["B"].stable and trials["B"].falls == 1


def test_series_with_nan_or_mismatched_lengths_is_refused_and_monitor_stays_up(harness, streams):
    h = harness()
    rng = np.random.default_rng(3)
    nan_series = streams.run_series("nan", 0, "regular", rng, last=True)
    nan_series.pressures[17, 1] = np.nan
    short = to_msg(streams.run_series("short", 0, "regular", rng, last=True))
    short.right_back = list(short.right_back)[:-3]         # one column 3 samples short
    no_trial = to_msg(streams.run_series("", 0, "regular", rng, last=True))
    h.publish([nan_series, short, no_trial])
    assert h.wait_for(4)
    h.spin(h.executor, lambda: False, 0.3)
    got = [(v.trial_id, v.repetition, v.stable) for v in h.verdicts]
    # refused runs count unstable, so their trials still close; the unattributable one is dropped
    assert got == [("nan", 0, False), ("nan", -1, False), ("short", 0, False), ("short", -1, False)]
    assert "series refused" in h.verdicts[0].reason and "non-finite" in h.verdicts[0].reason
    assert "series refused" in h.verdicts[2].reason and "different lengths" in h.verdicts[2].reason
    assert h.monitor.series_refused == 3
    assert len(h.log.errors) == 3
    assert "non-finite" in h.log.errors[0] and "'nan'" in h.log.errors[0]
    assert "different lengths" in h.log.errors[1] and "right_back 497" in h.log.errors[1]
    assert "trial_id" in h.log.errors[2]
    # still serving: a good trial afterwards is judged normally
    h.publish(streams.trial_series("after", ["regular"], rng))
    assert h.wait_for(6)
    assert [(v.trial_id, v.stable) for v in h.verdicts[4:]] == [("after", True), ("after", True)]


def test_a_worker_namespace_matching_a_pattern_is_judged_once_it_appears(ros_context, spin, streams):
    """sim_namespaces ["/lab*"]: nothing is subscribed at start-up; a worker's series publisher
    that appears later in /lab3 is found (gait_sim_node.namespaces.SeriesWatcher) and its runs
    judged, while /other's series (no match) are not."""
    monitor = StabilityMonitor(context=ros_context, parameter_overrides=[Parameter("sim_namespaces", value=["/lab*"])])
    sim = rclpy.create_node("late_fake_sim", context=ros_context)
    verdicts = []
    sim.create_subscription(StabilityVerdict, "/stability_verdict", verdicts.append,
                            QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(monitor)
    executor.add_node(sim)
    try:
        spin(executor, lambda: False, 1.0)
        assert monitor.watcher.namespaces == [] and monitor.count_subscribers("/lab3/foot_pressure_series") == 0
        lab = sim.create_publisher(FootPressureSeries, "/lab3/foot_pressure_series", series_qos())
        other = sim.create_publisher(FootPressureSeries, "/other/foot_pressure_series", series_qos())
        assert spin(executor, lambda: lab.get_subscription_count() >= 1
                    and sim.count_subscribers("/stability_verdict") >= 1, 10.0), monitor.watcher.namespaces
        spin(executor, lambda: False, 0.5)      # the reader's side of the match, the verdict reader
        assert monitor.watcher.namespaces == ["/lab3"] and other.get_subscription_count() == 0
        series = streams.trial_series("late", ["regular", "regular"], np.random.default_rng(1))
        for s in series:
            other.publish(to_msg(s))
            lab.publish(to_msg(s))
        assert spin(executor, lambda: len(verdicts) >= 3, 15.0), verdicts
        spin(executor, lambda: False, 0.3)
        assert [(v.trial_id, v.repetition, v.stable) for v in verdicts] == [
            ("late", 0, True), ("late", 1, True), ("late", -1, True)]
    finally:
        executor.shutdown()
        monitor.destroy_node()
        sim.destroy_node()


def test_an_entry_that_is_neither_a_namespace_nor_a_pattern_is_refused(ros_context):
    with pytest.raises(ValueError, match="neither a namespace"):
        StabilityMonitor(context=ros_context, parameter_overrides=[Parameter("sim_namespaces", value=["lab3"])])
