"""replay: republishes MCAP and sqlite3 bags (and a killed MCAP bag after recovery)."""
import time

import pytest
import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import serialize_message

from gait_interfaces.msg import FootPressure, StabilityVerdict
from gait_recorder.recording import BAG_FORMATS, BagRecorder
from gait_recorder.replay import replay_bag


def _bag(path, storage, n=20, step_ns=10_000_000):
    with BagRecorder(path, storage=storage) as rec:
        for i in range(n):
            rec.write("/stability_verdict", "gait_interfaces/msg/StabilityVerdict",
                      serialize_message(StabilityVerdict(trial_id=f"t{i}")), 10**9 + i * step_ns)
            rec.write("/foot_pressure", "gait_interfaces/msg/FootPressure",
                      serialize_message(FootPressure(left_front=float(i))), 10**9 + i * step_ns + 1)
    return path


class _Publisher:
    def __init__(self, log, topic):
        self.log, self.topic = log, topic

    def publish(self, data):
        self.log.append((self.topic, data))

    def get_subscription_count(self):
        return 1


class _Node:
    """What replay_bag needs of a node: create_publisher."""

    def __init__(self):
        self.log, self.created = [], {}

    def create_publisher(self, cls, topic, qos):
        self.created[topic] = (cls.__name__, qos.durability.name)
        return _Publisher(self.log, topic)


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_replay_reads_both_formats_in_time_order(tmp_path, storage):
    node = _Node()
    assert replay_bag(node, _bag(tmp_path / "bag", storage), rate=0.0) == 40
    assert node.created == {"/stability_verdict": ("StabilityVerdict", "VOLATILE"),
                            "/foot_pressure": ("FootPressure", "VOLATILE")}
    assert [t for t, _ in node.log] == ["/stability_verdict", "/foot_pressure"] * 20
    only = _Node()
    assert replay_bag(only, tmp_path / "bag", rate=0.0, topics=["/foot_pressure"]) == 20
    assert set(only.created) == {"/foot_pressure"}


def test_replay_keeps_the_recorded_timing(tmp_path):
    path = _bag(tmp_path / "bag", "mcap", n=11, step_ns=20_000_000)     # 0.2 s of bag time
    t0 = time.monotonic()
    replay_bag(_Node(), path, rate=1.0)
    assert 0.18 <= time.monotonic() - t0 < 2.0
    t0 = time.monotonic()
    replay_bag(_Node(), path, rate=4.0)
    assert time.monotonic() - t0 < 0.2


def test_replay_of_a_killed_bag(tmp_path):
    path = _bag(tmp_path / "bag", "mcap")
    (path / "metadata.yaml").unlink()       # as SIGKILL leaves it (the storage here is complete)
    node = _Node()
    assert replay_bag(node, path, rate=0.0) == 40


@pytest.mark.parametrize("storage", BAG_FORMATS)
def test_replayed_verdicts_reach_a_subscriber(ros_context, spin, tmp_path, storage):
    path = _bag(tmp_path / "bag", storage)
    node = rclpy.create_node("replay_test", context=ros_context)
    received = []
    node.create_subscription(StabilityVerdict, "/stability_verdict", received.append,
                             QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                        history=HistoryPolicy.KEEP_LAST))
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    try:
        sent = replay_bag(node, path, rate=0.0, topics=["/stability_verdict"], wait_for_subscribers_s=10.0)
        assert sent == 20
        assert spin(ex, lambda: len(received) >= 20, 10.0)
    finally:
        ex.shutdown()
        node.destroy_node()
    assert [m.trial_id for m in received] == [f"t{i}" for i in range(20)]
