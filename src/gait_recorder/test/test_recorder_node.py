"""RunRecorder: each run's RobotStateSeries lands in the bag as the /joint_states and
/foot_pressure messages it batches, /tf is drained into it, in order, only while recording."""

import numpy as np
import rclpy
from rclpy.executors import SingleThreadedExecutor

from gait_interfaces.msg import RobotStateSeries, StabilityVerdict
from gait_recorder.recorder_node import EVENT_QOS, RunRecorder
from gait_recorder.recording import deserialize, summarize
from gait_sim_node.qos import SERIES_QOS
from gait_sim_node.sim_messages import state_series

try:
    from tf2_msgs.msg import TFMessage
except ImportError:     # pragma: no cover - built without tf2_msgs
    TFMessage = None


def _series(trial_id: str, rep: int, n: int, first: float) -> RobotStateSeries:
    """A run of ``n`` samples on a 4-sample grid; joint 0's position and left_front count up
    from ``first``."""
    idx = np.arange(n) * 4
    values = first + np.arange(n, dtype=float)
    return state_series(trial_id, rep, 10.0 * rep, ["a", "b"], 4, 8, idx, (idx + 1) / 100.0,
                        np.full(n, 2), np.c_[values, -values], np.zeros((n, 2)), np.zeros((n, 2)),
                        np.c_[values, values, values, values])


def test_state_series_and_tf_go_into_the_bag_in_order(ros_context, spin, tmp_path):
    from rclpy.parameter import Parameter
    # the root namespace listed: no series publisher here for a pattern to find it by
    rec = RunRecorder(context=ros_context, parameter_overrides=[Parameter("sim_namespaces", value=[""])])
    src = rclpy.create_node("stream_source", context=ros_context)
    state_pub = src.create_publisher(RobotStateSeries, "/robot_state_series", SERIES_QOS)
    v_pub = src.create_publisher(StabilityVerdict, "/stability_verdict", EVENT_QOS)
    tf_pub = src.create_publisher(TFMessage, "/tf", 100) if TFMessage is not None else None
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(rec)
    runs, n = 5, 60
    try:
        assert spin(ex, lambda: state_pub.get_subscription_count() >= 1 and v_pub.get_subscription_count() >= 1
                    and (tf_pub is None or tf_pub.get_subscription_count() >= 1), 10.0)
        # the recorder does not subscribe to the per-sample streams: a worker need not publish them
        assert src.count_subscribers("/joint_states") == 0 and src.count_subscribers("/foot_pressure") == 0
        state_pub.publish(_series("before", 0, n, 0.0))            # not recorded: no bag open
        spin(ex, lambda: False, 0.2)
        path = rec.start(tmp_path / "bag")
        for k in range(runs):                                      # a burst of runs
            state_pub.publish(_series("t", k, n, k * n))
        if tf_pub is not None:
            for i in range(300):                                   # a burst, faster than the drain period
                tf_pub.publish(TFMessage())
        v_pub.publish(StabilityVerdict(trial_id="t", repetition=-1))
        expected = runs * n + runs * n // 2 + 1 + (300 if tf_pub is not None else 0)
        assert spin(ex, lambda: rec._recorder.message_count >= expected, 10.0)
        rec.stop()
        state_pub.publish(_series("after", 0, n, 0.0))            # not recorded: bag closed
        spin(ex, lambda: False, 0.2)
    finally:
        ex.shutdown()
        src.destroy_node()
        rec.destroy_node()
    counts = {t.name: t.count for t in summarize(path).topics}
    assert counts["/joint_states"] == runs * n                     # every sample (grid 4)
    assert counts["/foot_pressure"] == runs * n // 2              # every other one (grid 8)
    assert counts["/stability_verdict"] == 1 and counts.get("/tf", 300) == 300
    js = deserialize(path, "/joint_states")
    assert [m.position[0] for m in js] == [float(i) for i in range(runs * n)]     # all, in order
    assert list(js[0].name) == ["a", "b"] and js[0].position[1] == -0.0
    assert (js[1].header.stamp.sec, js[1].header.stamp.nanosec) == (0, 50_000_000)   # run_start + 0.05 s
    assert (js[n].header.stamp.sec, js[n].header.stamp.nanosec) == (10, 10_000_000)  # run 1 starts at 10 s
    fps = deserialize(path, "/foot_pressure")
    assert [m.left_front for m in fps] == [float(i) for i in range(0, runs * n, 2)]
    assert {m.trial_id for m in fps} == {"t"} and [m.repetition for m in fps[::n // 2]] == list(range(runs))
    assert {m.phase for m in fps} == {2}


def test_bag_format_parameter(ros_context, tmp_path):
    """``bag_format``: mcap by default, sqlite3 on request (at start or at run time), nothing else."""
    import pytest
    from rclpy.parameter import Parameter

    from gait_recorder.recording import storage_files
    rec = RunRecorder(context=ros_context)
    try:
        assert rec.bag_format == "mcap"
        desc = rec.describe_parameter("bag_format")
        assert "mcap, sqlite3" in desc.additional_constraints and desc.description
        rec.start(tmp_path / "a")
        rec.stop()
        assert [f.name for f in storage_files(tmp_path / "a")] == ["a.mcap"]
        refused = rec.set_parameters([Parameter("bag_format", value="db3")])[0]
        assert not refused.successful and "mcap, sqlite3" in refused.reason and rec.bag_format == "mcap"
        assert rec.set_parameters([Parameter("bag_format", value="sqlite3")])[0].successful
        rec.start(tmp_path / "b")
        rec.stop()
        assert [f.name for f in storage_files(tmp_path / "b")] == ["b.db3"]
        assert summarize(tmp_path / "b").storage == "sqlite3"
    finally:
        rec.destroy_node()
    with pytest.raises(ValueError, match="bag format must be one of"):
        RunRecorder(context=ros_context, parameter_overrides=[Parameter("bag_format", value="bag")])
    rec = RunRecorder(context=ros_context, parameter_overrides=[Parameter("bag_format", value="sqlite3")])
    try:
        assert rec.bag_format == "sqlite3"
    finally:
        rec.destroy_node()
