"""What RViz2 / Foxglove need to draw the walking robot, live and from a bag (issue 11, part 3).

A real sim worker (namespace /sim0, as in the main job's pool) and the run recorder in one
process, over DDS in a domain of this test's own: a subscriber with tf2's listener QoS
(reliable) and a late subscriber to the latched ``/sim0/robot_description`` see what RViz2
would; the bag of the same short trial (MCAP) must carry the URDF and poses that move, readable
by rosbags and by the ``mcap`` library (what Foxglove reads).
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pytest

pytest.importorskip("tf2_msgs")


def _t(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


def test_robot_description_and_poses_live_and_in_the_bag(own_domain, ros_context, spin, tmp_path):
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
    from std_msgs.msg import String
    from tf2_msgs.msg import TFMessage

    from gait_interfaces.action import ExecuteGait
    from gait_recorder.recorder_node import RunRecorder
    from gait_recorder.recording import deserialize, summarize
    from gait_sim_node import model as model_mod
    from gait_sim_node.sim_node import SimNode, gait_to_trajectory

    sim = SimNode(context=ros_context, namespace="/sim0",
                  parameter_overrides=[Parameter("tf_rate", value=20.0), Parameter("publish_rate", value=0.0)])
    recorder = RunRecorder(context=ros_context, parameter_overrides=[
        Parameter("sim_namespaces", value=["/sim0"]), Parameter("record_joint_states", value=False)])
    viewer = rclpy.create_node("viewer", context=ros_context)
    tf_live: list[TFMessage] = []
    # reliable, as tf2_ros' TransformListener (RViz2) subscribes (a best-effort writer would not
    # match it); deeper than its 100, so that no pose of the trial's burst is overwritten here
    viewer.create_subscription(TFMessage, "/tf", tf_live.append,
                               QoSProfile(depth=5000, reliability=ReliabilityPolicy.RELIABLE))
    client = ActionClient(viewer, ExecuteGait, "/sim0/execute_gait")
    executor = SingleThreadedExecutor(context=ros_context)
    for n in (sim, recorder, viewer):
        executor.add_node(n)
    late = None
    try:
        assert client.wait_for_server(timeout_sec=10.0)
        assert spin(executor, lambda: sim.count_subscribers("/tf") >= 1, 10.0), "viewer not on /tf"
        # the recorder bags /tf from the run's robot_state_series, without a subscription of its own
        assert spin(executor, lambda: sim.count_subscribers("/sim0/robot_state_series") >= 1, 10.0)
        assert sim.count_subscribers("/tf") == 1
        # --- the URDF is latched: a subscriber that comes late still gets it
        descriptions: list[String] = []
        late = rclpy.create_node("late_viewer", context=ros_context)
        late.create_subscription(String, "/sim0/robot_description", descriptions.append, QoSProfile(
            depth=1, reliability=ReliabilityPolicy.RELIABLE, durability=DurabilityPolicy.TRANSIENT_LOCAL))
        executor.add_node(late)
        assert spin(executor, lambda: bool(descriptions), 10.0), "late subscriber got no robot_description"
        urdf = ET.fromstring(descriptions[0].data)
        assert sorted(j.get("name") for j in urdf.findall("joint") if j.get("type") == "revolute") \
            == sorted(model_mod.ALL_JOINTS)
        links = {el.get("name") for el in urdf.findall("link")}
        assert "sim0/chest" in links and all(name.startswith("sim0/") for name in links)

        path = recorder.start(tmp_path / "view")
        n_before = len(tf_live)
        goal = ExecuteGait.Goal(trial_id="view", gait=gait_to_trajectory(sim.initial_gait.repeat(2)),
                                repetitions=1, seed=3, use_seed=True)
        fut = client.send_goal_async(goal)
        assert spin(executor, fut.done, 10.0) and fut.result().accepted
        res = fut.result().get_result_async()
        assert spin(executor, res.done, 30.0), "no trial result"
        assert res.result().result.runs == 1
        expected = sim.tf_published - 1                      # all but the start-up pose
        assert spin(executor, lambda: len(tf_live) - n_before >= expected, 10.0)
        spin(executor, lambda: False, 0.2)                   # the run's robot_state_series
        recorder.stop()
    finally:
        executor.shutdown(timeout_sec=5.0)
        for n in (sim, recorder, viewer, late):
            if n is not None:
                n.destroy_node()

    # --- live: every link of the robot in each message, the walk moves it
    live = tf_live[n_before:]
    sim_s = 2 * sim.initial_gait.cycle_period + 3.0       # at least the candidate plus blending
    assert len(live) >= 20 * sim_s * 0.9
    frames = [(t.header.frame_id, t.child_frame_id) for t in live[0].transforms]
    assert len(frames) == 28 and frames[0] == ("world", "sim0/chest")
    assert {c for _, c in frames} | {"world"} >= {"world", "sim0/l_foot", "sim0/r_hand", "sim0/head"}
    stamps = [_t(m.transforms[0].header.stamp) for m in live]
    assert all(b > a for a, b in zip(stamps, stamps[1:]))
    np.testing.assert_allclose(np.diff(stamps), 0.05, atol=1e-6)       # 20 Hz of simulated time
    chest = np.array([[m.transforms[0].transform.translation.x, m.transforms[0].transform.translation.y,
                       m.transforms[0].transform.translation.z] for m in live])
    assert np.ptp(chest[:, 0]) > 0.02            # it walks forward (the CPG gait: ~0.04 m/s)
    assert np.ptp(chest[:, 1]) > 0.005           # and sways
    knee = frames.index(("sim0/l_thigh", "sim0/l_shank"))
    knee_y = np.array([m.transforms[knee].transform.rotation.y for m in live])
    assert np.ptp(knee_y) > 0.02                 # the knee bends and stretches

    # --- the bag: URDF (latched, written at the start) + the same poses
    summary = {t.name: t for t in summarize(path).topics}
    assert summary["/sim0/robot_description"].msgtype == "std_msgs/msg/String"
    assert summary["/sim0/robot_description"].count == 1
    assert summary["/tf"].msgtype == "tf2_msgs/msg/TFMessage"
    assert summary["/tf"].count == len(live)
    (desc,) = deserialize(path, "/sim0/robot_description")
    assert desc.data == descriptions[0].data
    bag_tf = deserialize(path, "/tf")
    bag_chest = np.array([[m.transforms[0].transform.translation.x, m.transforms[0].transform.translation.y,
                           m.transforms[0].transform.translation.z] for m in bag_tf])
    np.testing.assert_allclose(bag_chest, chest)
    # Foxglove's view of it: the mcap library decodes /tf from the schema the bag carries
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory
    with open(path / f"{path.name}.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        decoded = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/tf"])]
        latched = [d for _, _, _, d in reader.iter_decoded_messages(topics=["/sim0/robot_description"])]
    assert len(decoded) == len(live) and decoded[-1].transforms[0].child_frame_id == "sim0/chest"
    assert latched[0].data == descriptions[0].data
