"""The stability_monitor node in a SingleThreadedExecutor, fed synthetic FootPressure streams."""
import math

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402
from sensor_msgs.msg import JointState  # noqa: E402

from gait_interfaces.msg import FootPressure, StabilityVerdict  # noqa: E402
from stability_monitor_node.monitor_node import StabilityMonitor  # noqa: E402


def to_msg(s):
    m = FootPressure()
    m.header.stamp.sec = int(s["stamp"])
    m.header.stamp.nanosec = int(round((s["stamp"] - int(s["stamp"])) * 1e9)) % 1_000_000_000
    m.trial_id = s["trial_id"]
    m.repetition = int(s["repetition"])
    m.phase = int(s["phase"])
    m.run_end = bool(s["run_end"])
    m.fell = bool(s["fell"])
    m.left_front, m.left_back, m.right_front, m.right_back = (float(x) for x in s["pressures"])
    return m


class Harness:
    def __init__(self, context, spin, namespaces=("",), **params):
        overrides = [Parameter(k, value=v) for k, v in params.items()]
        if namespaces != ("",):
            overrides.append(Parameter("sim_namespaces", value=list(namespaces)))
        self.monitor = StabilityMonitor(context=context, parameter_overrides=overrides)
        self.sim = rclpy.create_node("fake_sim", context=context)
        # The simulator's publisher profile: sensor data (best effort, keep last 5).
        self.pubs = {ns: self.sim.create_publisher(FootPressure, f"{ns}/foot_pressure", qos_profile_sensor_data)
                     for ns in namespaces}
        self.js_pubs = {ns: self.sim.create_publisher(JointState, f"{ns}/joint_states", qos_profile_sensor_data)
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

    def publish(self, samples, ns=""):
        for s in samples:
            self.pubs[ns].publish(to_msg(s))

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
    samples = (streams.trial_samples("ok", ["regular", "regular"], rng)
               + streams.trial_samples("fall", ["regular", "fell"], rng)
               + streams.trial_samples("wobbly", ["noisy"], rng))
    # The whole burst (~1900 samples) is published before the monitor's callback ever runs,
    # as when the simulator shares the single-threaded executor: the deep queue must hold it.
    h.publish(samples)
    assert h.wait_for(8), [(v.trial_id, v.repetition) for v in h.verdicts]
    h.spin(h.executor, lambda: False, 0.3)  # no extra verdicts may follow
    got = [(v.trial_id, v.repetition, v.stable, v.fell) for v in h.verdicts]
    assert got == [("ok", 0, True, False), ("ok", 1, True, False), ("ok", -1, True, False),
                   ("fall", 0, True, False), ("fall", 1, False, True), ("fall", -1, False, True),
                   ("wobbly", 0, False, False), ("wobbly", -1, False, False)]
    ok_trial = h.verdicts[2]
    assert ok_trial.runs == 2 and ok_trial.falls == 0 and ok_trial.threshold == 0.5
    assert ok_trial.min_regularity >= 0.5 and len(ok_trial.regularity) == 4
    assert "lost" not in h.verdicts[0].reason  # nothing was dropped in transport
    fall_trial = h.verdicts[5]
    assert fall_trial.runs == 2 and fall_trial.falls == 1
    assert h.verdicts[6].min_regularity < 0.5
    assert math.isnan(h.verdicts[4].min_regularity)


def test_threshold_parameter_and_validation(harness, streams):
    h = harness(threshold=1e6)
    res = h.monitor.set_parameters([Parameter("threshold", value=-0.5)])
    assert not res[0].successful and "threshold" in res[0].reason
    res = h.monitor.set_parameters([Parameter("cycles", value=0)])
    assert not res[0].successful
    h.publish(streams.trial_samples("strict", ["regular"], np.random.default_rng(1)))
    assert h.wait_for(2)
    assert not h.verdicts[0].stable and h.verdicts[0].threshold == 1e6
    assert h.monitor.set_parameters([Parameter("threshold", value=0.5)])[0].successful
    h.publish(streams.trial_samples("normal", ["regular"], np.random.default_rng(1)))
    assert h.wait_for(4)
    assert h.verdicts[2].stable and h.verdicts[3].stable and h.verdicts[3].threshold == 0.5


def test_invalid_initial_threshold_is_rejected(ros_context):
    from rclpy.exceptions import InvalidParameterValueException
    with pytest.raises(InvalidParameterValueException):
        StabilityMonitor(context=ros_context, parameter_overrides=[Parameter("threshold", value=0.0)])


def test_two_workers_interleaved_streams_do_not_mix(harness, streams):
    h = harness(namespaces=("/w0", "/w1"))
    rng = np.random.default_rng(2)
    a = streams.trial_samples("A", ["regular", "regular"], rng)
    b = streams.trial_samples("B", ["regular", "fell"], rng)
    for k in range(max(len(a), len(b))):
        if k < len(a):
            h.publish([a[k]], "/w0")
        if k < len(b):
            h.publish([b[k]], "/w1")
    assert h.wait_for(6)
    trials = {v.trial_id: v for v in h.verdicts if v.repetition == -1}
    assert trials["A"].stable and trials["A"].runs == 2
    assert not trials["B"].stable and trials["B"].falls == 1


def test_nonfinite_joint_state_marks_run_fallen(harness, streams):
    h = harness(watch_joint_states=True)
    s = streams.trial_samples("nan", ["regular"], np.random.default_rng(3))
    h.publish(s[:200])
    h.spin(h.executor, lambda: False, 0.3)
    js = JointState(name=["lleg_joint_4"], position=[float("nan")], velocity=[0.0])
    h.js_pubs[""].publish(js)
    h.spin(h.executor, lambda: False, 0.3)
    h.publish(s[200:])
    assert h.wait_for(2)
    assert h.verdicts[0].fell and "diverged" in h.verdicts[0].reason
    assert not h.verdicts[1].stable
