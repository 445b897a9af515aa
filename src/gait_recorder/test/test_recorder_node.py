"""RunRecorder: each run's RobotStateSeries lands in the bag as the /joint_states,
/foot_pressure and /tf messages it batches, in order, only while recording."""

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


_FRAMES = [("world", "w/base"), ("w/base", "w/link")]


def _series(trial_id: str, rep: int, n: int, first: float) -> RobotStateSeries:
    """A run of ``n`` samples on a 4-sample grid (/joint_states every 4, /foot_pressure every 8,
    /tf every 12 samples); joint 0's position, left_front and the base's x count up from ``first``."""
    idx = np.arange(n) * 4
    values = first + np.arange(n, dtype=float)
    poses = np.zeros((len(idx[idx % 12 == 0]), len(_FRAMES), 7))
    poses[:, :, 6] = 1.0
    poses[:, 0, 0] = values[idx % 12 == 0]
    return state_series(trial_id, rep, 10.0 * rep, (idx[-1] + 1) / 100.0, ["a", "b"], 4, 8, idx, (idx + 1) / 100.0,
                        np.full(n, 2), np.c_[values, -values], np.zeros((n, 2)), np.zeros((n, 2)),
                        np.c_[values, values, values, values], 12 if TFMessage is not None else 0,
                        _FRAMES if TFMessage is not None else (), poses if TFMessage is not None else None)


def test_state_series_and_tf_go_into_the_bag_in_order(ros_context, spin, tmp_path):
    from rclpy.parameter import Parameter
    # the root namespace listed: no series publisher here for a pattern to find it by
    rec = RunRecorder(context=ros_context, parameter_overrides=[Parameter("sim_namespaces", value=[""])])
    src = rclpy.create_node("stream_source", context=ros_context)
    state_pub = src.create_publisher(RobotStateSeries, "/robot_state_series", SERIES_QOS)
    v_pub = src.create_publisher(StabilityVerdict, "/stability_verdict", EVENT_QOS)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(rec)
    runs, n = 5, 60
    try:
        assert spin(ex, lambda: state_pub.get_subscription_count() >= 1 and v_pub.get_subscription_count() >= 1, 10.0)
        # the recorder does not subscribe to the per-sample streams: a worker need not publish them
        assert all(src.count_subscribers(t) == 0 for t in ("/joint_states", "/foot_pressure", "/tf"))
        state_pub.publish(_series("before", 0, n, 0.0))            # not recorded: no bag open
        spin(ex, lambda: False, 0.2)
        path = rec.start(tmp_path / "bag")
        for k in range(runs):                                      # a burst of runs
            state_pub.publish(_series("t", k, n, k * n))
        v_pub.publish(StabilityVerdict(trial_id="t", repetition=-1))
        expected = runs * n + runs * n // 2 + 1 + (runs * n // 3 if TFMessage is not None else 0)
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
    assert counts["/stability_verdict"] == 1
    js = deserialize(path, "/joint_states")
    assert [m.position[0] for m in js] == [float(i) for i in range(runs * n)]     # all, in order
    assert list(js[0].name) == ["a", "b"] and js[0].position[1] == -0.0
    assert (js[1].header.stamp.sec, js[1].header.stamp.nanosec) == (0, 50_000_000)   # run_start + 0.05 s
    assert (js[n].header.stamp.sec, js[n].header.stamp.nanosec) == (10, 10_000_000)  # run 1 starts at 10 s
    fps = deserialize(path, "/foot_pressure")
    assert [m.left_front for m in fps] == [float(i) for i in range(0, runs * n, 2)]
    assert {m.trial_id for m in fps} == {"t"} and [m.repetition for m in fps[::n // 2]] == list(range(runs))
    assert {m.phase for m in fps} == {2}
    if TFMessage is not None:
        tfs = deserialize(path, "/tf")
        assert [m.transforms[0].transform.translation.x for m in tfs] == [float(i) for i in range(0, runs * n, 3)]
        assert [(t.header.frame_id, t.child_frame_id) for t in tfs[0].transforms] == _FRAMES
        assert all(t.header.stamp == tfs[1].transforms[0].header.stamp for t in tfs[1].transforms)
        assert (tfs[1].transforms[0].header.stamp.sec, tfs[1].transforms[0].header.stamp.nanosec) == (0, 130_000_000)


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
