"""Bad peers: a foreign node publishes malformed /robot_gait and /human_reference.

The graph (one sim worker, preprocessor, monitor, recorder, optimizer; in one process, as in
test_graph.py) runs in the test's ROS domain; a foreign rclpy node in a context of its own (its
own DDS participant, same domain) publishes NaN, wrong joints, wrong length, empty trajectories
and a human reference that does not line up, with the latched QoS the optimizer subscribes with.
For each one the optimizer refuses the message, rejects an OptimizeGait goal and logs the reason;
it stays up (every goal gets an answer), and once good data arrives again a goal is accepted.
"""
import math
import threading
import time

import pytest
import rclpy
from action_msgs.msg import GoalStatus
from rclpy.action import ActionClient
from rclpy.context import Context
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.action import OptimizeGait
from gait_optimizer_node.conversions import arrays_to_trajectory, trajectory_to_arrays
from gait_optimizer_node.optimizer_node import LATCHED_QOS

pytestmark = pytest.mark.slow


def _wait(future, timeout_s):
    done = threading.Event()
    future.add_done_callback(lambda _: done.set())
    assert done.wait(timeout_s) or future.done(), f"timed out after {timeout_s} s"
    return future.result()


def _until(predicate, timeout_s, what):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError(f"timed out after {timeout_s} s waiting for {what}")


@pytest.fixture
def graph(ros_context, tmp_path):
    from gait_optimizer_node.graph import GraphExecutors, build_parser, make_nodes
    args = build_parser().parse_args(["--workers", "1", "--seed", "3", "--bag-dir", str(tmp_path / "bags"),
                                      "--publish-rate", "0", "--joint-states-rate", "0"])
    nodes = make_nodes(args, context=ros_context)
    client_node = rclpy.create_node("bad_peer_test_client", context=ros_context)
    runner = GraphExecutors(nodes + [client_node]).start()
    foreign_ctx = Context()
    rclpy.init(context=foreign_ctx)          # a participant of its own, in the same ROS domain
    foreign = rclpy.create_node("bad_peer", context=foreign_ctx)
    try:
        yield nodes[-1], client_node, foreign
        assert runner.alive() and not runner.errors, f"a node's executor died: {runner.errors}"
    finally:
        foreign.destroy_node()
        rclpy.shutdown(context=foreign_ctx)
        runner.shutdown()


# --- malformed copies of the good messages ---------------------------------------------------
def _copy(msg, names=None, n=None):
    j, t, q = trajectory_to_arrays(msg)
    n = len(t) if n is None else n
    return arrays_to_trajectory(names or j, t[:n], q[:n])


def with_nan(msg):
    out = _copy(msg)
    out.points[17].positions[4] = math.nan
    return out


def renamed_joint(msg):
    return _copy(msg, names=["lleg_joint_9"] + list(msg.joint_names[1:]))


def duplicated_joint(msg):
    return _copy(msg, names=list(msg.joint_names[:-1]) + [msg.joint_names[0]])


def short_point(msg):
    out = _copy(msg)
    out.points[3].positions = list(out.points[3].positions)[:-2]
    return out


def empty(msg):
    return JointTrajectory(joint_names=list(msg.joint_names))


def fewer_points(msg):               # a good trajectory in itself, shorter than the robot gait
    return _copy(msg, n=len(msg.points) - 10)


def test_malformed_references_are_refused_and_good_data_restores_goals(graph, capfd):
    optimizer, client_node, foreign = graph
    pubs = {topic: foreign.create_publisher(JointTrajectory, topic, LATCHED_QOS)
            for topic in ("/robot_gait", "/human_reference")}
    client = ActionClient(client_node, OptimizeGait, "/optimize_gait")
    assert client.wait_for_server(timeout_sec=30.0)
    robot_good, human_good = _until(lambda: optimizer.references()[0], 60, "the graph's references")
    quick = dict(method="hill_climbing", max_iterations=1, candidates=1, repetitions=1, confirmations=-1,
                 balance="none", stabilizer="none", run_name="bad_peer_test")

    def publish_and_expect_rejection(topic, msg, words):
        pubs[topic].publish(msg)
        reason = _until(lambda: (optimizer.references()[1] or "") if words in (optimizer.references()[1] or "")
                        else None, 15, f"the optimizer to refuse the {topic} message ({words})")
        handle = _wait(client.send_goal_async(OptimizeGait.Goal(**quick)), 15)  # an answer, not a hang
        assert not handle.accepted, f"goal accepted although {reason}"
        return reason

    cases = [
        ("/human_reference", with_nan(human_good), "NaN or inf at point 17"),
        ("/human_reference", renamed_joint(human_good), "unknown joint names ['lleg_joint_9']"),
        ("/human_reference", short_point(human_good), "wrong length: point 3 has 19 positions for 21 joints"),
        ("/human_reference", empty(human_good), "empty trajectory"),
        ("/human_reference", fewer_points(human_good), "they must have the same length"),
        ("/robot_gait", with_nan(robot_good), "NaN or inf at point 17"),
        ("/robot_gait", duplicated_joint(robot_good), "duplicated joint names"),
        ("/robot_gait", short_point(robot_good), "wrong length"),
        ("/robot_gait", empty(robot_good), "empty trajectory"),
    ]
    for k, (topic, msg, words) in enumerate(cases):
        if k and topic != cases[k - 1][0]:
            pubs[cases[k - 1][0]].publish(human_good)      # the human side good again
            _until(lambda: optimizer.references()[0], 15, "the good human reference")
        reason = publish_and_expect_rejection(topic, msg, words)
        assert reason.startswith(topic) or f"; {topic}" in reason or "same length" in reason, reason

    # The reasons are in the node's log (refused message, rejected goal).
    time.sleep(0.3)
    log = capfd.readouterr().err
    for _, _, words in cases:
        assert words in log, f"'{words}' not in the optimizer's log"
    assert log.count("rejected OptimizeGait goal: the references cannot be used") >= len(cases)

    # Good data again (the foreign node republishes the graph's own messages): goals are accepted.
    pubs["/robot_gait"].publish(robot_good)
    pubs["/human_reference"].publish(human_good)
    _until(lambda: optimizer.references()[0], 15, "the references to be usable again")
    handle = _wait(client.send_goal_async(OptimizeGait.Goal(**quick)), 15)
    assert handle.accepted, "a goal with good references was rejected"
    handle.cancel_goal_async()
    wrapped = _wait(handle.get_result_async(), 60)
    assert wrapped.status == GoalStatus.STATUS_CANCELED, (wrapped.status, wrapped.result.message)
    assert "references" not in wrapped.result.message, wrapped.result.message
