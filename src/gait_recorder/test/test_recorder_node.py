"""RunRecorder: the drained per-sample streams land in the bag, in order, only while recording."""

import rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState

from gait_interfaces.msg import FootPressure, StabilityVerdict
from gait_recorder.recorder_node import EVENT_QOS, RunRecorder
from gait_recorder.recording import deserialize, summarize


def test_streams_are_drained_into_the_bag_in_order(ros_context, spin, tmp_path):
    from rclpy.parameter import Parameter
    # the root namespace listed: no series publisher here for a pattern to find it by
    rec = RunRecorder(context=ros_context, parameter_overrides=[Parameter("sim_namespaces", value=[""])])
    src = rclpy.create_node("stream_source", context=ros_context)
    fp_pub = src.create_publisher(FootPressure, "/foot_pressure", qos_profile_sensor_data)
    js_pub = src.create_publisher(JointState, "/joint_states", qos_profile_sensor_data)
    v_pub = src.create_publisher(StabilityVerdict, "/stability_verdict", EVENT_QOS)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(rec)
    try:
        assert spin(ex, lambda: fp_pub.get_subscription_count() >= 1 and js_pub.get_subscription_count() >= 1
                    and v_pub.get_subscription_count() >= 1, 10.0)
        fp_pub.publish(FootPressure(trial_id="before"))          # not recorded: no bag open
        spin(ex, lambda: False, 0.2)
        path = rec.start(tmp_path / "bag")
        n = 600                                                   # a burst, faster than the drain period
        for i in range(n):
            fp_pub.publish(FootPressure(trial_id="t", repetition=0, left_front=float(i)))
            js_pub.publish(JointState(name=["a"], position=[float(i)]))
        v_pub.publish(StabilityVerdict(trial_id="t", repetition=-1))
        assert spin(ex, lambda: rec._recorder.message_count >= 2 * n + 1, 10.0)
        rec.stop()
        fp_pub.publish(FootPressure(trial_id="after"))            # not recorded: bag closed
        spin(ex, lambda: False, 0.2)
    finally:
        ex.shutdown()
        src.destroy_node()
        rec.destroy_node()
    counts = {t.name: t.count for t in summarize(path).topics}
    assert counts["/foot_pressure"] == n and counts["/joint_states"] == n and counts["/stability_verdict"] == 1
    fps = deserialize(path, "/foot_pressure")
    assert [m.left_front for m in fps] == [float(i) for i in range(n)]      # all, in order
    assert {m.trial_id for m in fps} == {"t"}
    assert [m.position[0] for m in deserialize(path, "/joint_states")] == [float(i) for i in range(n)]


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
