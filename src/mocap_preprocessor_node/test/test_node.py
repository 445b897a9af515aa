"""The mocap_preprocessor node in a single-process executor: /robot_gait in, /human_reference out."""
import numpy as np
import pytest
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter

from mocap_preprocessor_node.preprocessor_node import LATCHED_QOS, PreprocessorNode
from mocap_preprocessor_node.testing import synthetic_robot_gait, walking_bvh_rotations, write_bvh


def _robot_gait_msg(n_cycles=5, period=1.6, rate=100.0):
    """A /robot_gait message: gait_sim_node's CPG gait if importable, else a synthetic one."""
    from builtin_interfaces.msg import Duration
    from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint
    try:
        from gait_sim_node.gait import cpg_gait
        g = cpg_gait(n_cycles=n_cycles, control_rate=rate)
        names, t, q = g.joint_names, g.times, g.positions
    except ImportError:
        names, t, q = synthetic_robot_gait(n_cycles, period, rate)
    msg = JointTrajectory()
    msg.joint_names = list(names)
    for k in range(len(t)):
        p = JointTrajectoryPoint()
        p.positions = [float(v) for v in q[k]]
        sec = int(t[k])
        p.time_from_start = Duration(sec=sec, nanosec=int(round((t[k] - sec) * 1e9)))
        msg.points.append(p)
    return msg


@pytest.fixture
def graph(ros_context):
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory
    node = PreprocessorNode(context=ros_context)
    peer = Node("test_peer", context=ros_context)
    received = []
    pub = peer.create_publisher(JointTrajectory, "/robot_gait", LATCHED_QOS)
    peer.create_subscription(JointTrajectory, "/human_reference", received.append, LATCHED_QOS)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(peer)
    yield node, pub, received, ex
    ex.shutdown()
    node.destroy_node()
    peer.destroy_node()


def _check_matches(ref_msg, robot_msg):
    assert ref_msg.joint_names == robot_msg.joint_names
    assert len(ref_msg.points) == len(robot_msg.points)
    for a, b in zip(ref_msg.points, robot_msg.points):
        assert (a.time_from_start.sec, a.time_from_start.nanosec) == \
               (b.time_from_start.sec, b.time_from_start.nanosec)
    q = np.array([p.positions for p in ref_msg.points])
    assert q.shape == (len(robot_msg.points), len(robot_msg.joint_names)) and np.all(np.isfinite(q))
    return q


def test_publishes_reference_for_robot_gait_and_republishes_on_change(graph, spin):
    node, pub, received, ex = graph
    robot = _robot_gait_msg()
    pub.publish(robot)
    assert spin(ex, lambda: len(received) >= 1, 20.0), node.last_error
    q = _check_matches(received[0], robot)
    knee = np.degrees(q[:, robot.joint_names.index("lleg_joint_4")])
    assert 55 < knee.max() < 65 and knee.min() < 10   # the normative human knee, not the robot's
    # the same gait again: nothing new; a different gait: a new reference of its length
    pub.publish(robot)
    spin(ex, lambda: len(received) >= 2, 1.0)
    assert len(received) == 1
    robot2 = _robot_gait_msg(n_cycles=4)
    pub.publish(robot2)
    assert spin(ex, lambda: len(received) >= 2, 20.0), node.last_error
    _check_matches(received[1], robot2)


def test_bad_input_is_logged_and_node_stays_up(graph, spin, tmp_path):
    node, pub, received, ex = graph
    pub.publish(_robot_gait_msg())
    assert spin(ex, lambda: len(received) >= 1, 20.0)
    bad = tmp_path / "broken.bvh"
    rots, _ = walking_bvh_rotations(400)
    bad.write_text("\n".join(write_bvh(rots, 400).splitlines()[:-20]))    # truncated
    res = node.set_parameters([Parameter("input_files", value=[str(bad)])])
    assert res[0].successful
    spin(ex, lambda: False, 0.3)
    assert node.last_error and "broken.bvh" in node.last_error and "truncated" in node.last_error
    assert len(received) == 1                 # nothing (wrong) was published
    # invalid parameter values are rejected with a reason
    res = node.set_parameters([Parameter("format", value="fbx")])
    assert not res[0].successful and "format" in res[0].reason
    assert not node.set_parameters([Parameter("cycles", value=0)])[0].successful
    # still alive: a good file is processed and published
    good = tmp_path / "walk.bvh"
    good.write_text(write_bvh(rots, 400, rate=100.0))
    assert node.set_parameters([Parameter("input_files", value=[str(good)]),
                                Parameter("cycles", value=2)])[0].successful
    assert spin(ex, lambda: len(received) >= 2, 20.0), node.last_error
    assert node.last_error is None and node.last_reference.n_cycles == 2
    q = np.array([p.positions for p in received[1].points])
    knee = np.degrees(q[:, list(received[1].joint_names).index("lleg_joint_4")])
    assert knee.max() == pytest.approx(60.0, abs=3.0)      # walking_bvh_rotations' 60° peak


@pytest.mark.shared_data
def test_node_with_cmu_files(ros_context, shared_dir, spin):
    from rclpy.node import Node
    from trajectory_msgs.msg import JointTrajectory
    files = [str(shared_dir / "mocap/cmu" / f"{n}.bvh") for n in ("35_04", "35_28")]
    node = PreprocessorNode(context=ros_context, parameter_overrides=[
        Parameter("input_files", value=files), Parameter("cycles", value=5)])
    peer = Node("test_peer2", context=ros_context)
    got = []
    pub = peer.create_publisher(JointTrajectory, "/robot_gait", LATCHED_QOS)
    peer.create_subscription(JointTrajectory, "/human_reference", got.append, LATCHED_QOS)
    ex = SingleThreadedExecutor(context=ros_context)
    ex.add_node(node)
    ex.add_node(peer)
    try:
        robot = _robot_gait_msg()
        pub.publish(robot)
        assert spin(ex, lambda: bool(got), 30.0), node.last_error
        _check_matches(got[0], robot)
        assert node.last_reference.n_cycles == 2     # fewer cycles than asked: warned, used
    finally:
        ex.shutdown()
        node.destroy_node()
        peer.destroy_node()


def test_main_shuts_down_cleanly_on_ctrl_c():
    """``ros2 run mocap_preprocessor_node preprocessor`` + Ctrl-C: exit status 0, no traceback."""
    import os
    import signal
    import subprocess
    import sys
    import time
    code = "from mocap_preprocessor_node.preprocessor_node import main; raise SystemExit(main())"
    p = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                         stderr=subprocess.STDOUT, text=True, env=dict(os.environ))
    seen = []
    try:
        # wait until the node is up (its first log line), then Ctrl-C
        for line in p.stdout:
            seen.append(line)
            if "waiting for /robot_gait" in line:
                break
        time.sleep(0.5)
        p.send_signal(signal.SIGINT)
        rest, _ = p.communicate(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
    out = "".join(seen) + rest
    assert p.returncode == 0, out
    assert "Traceback" not in out and "waiting for /robot_gait" in out


def test_malformed_robot_gait_is_rejected(graph, spin):
    node, pub, received, ex = graph
    bad = _robot_gait_msg()
    bad.points[7].positions = bad.points[7].positions[:-1]     # ragged point
    pub.publish(bad)
    assert spin(ex, lambda: node.last_error is not None, 10.0)
    assert "robot gait" in node.last_error and "frame 7" in node.last_error
    spin(ex, lambda: False, 0.3)
    assert received == []
    good = _robot_gait_msg()
    pub.publish(good)
    assert spin(ex, lambda: len(received) == 1, 20.0), node.last_error
