"""The whole graph in one process: sim worker, preprocessor (built-in human reference),
stability monitor and optimizer in one executor, driven by an OptimizeGait client.

A short hill-climbing optimisation must improve the similarity above 0 with a final gait the
monitor verifies stable; the run's bag must exist and open with rosbags; replaying it must
deliver /stability_verdict messages to a subscriber.
"""
import threading

import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from gait_interfaces.action import OptimizeGait
from gait_interfaces.msg import StabilityVerdict

pytestmark = pytest.mark.slow


@pytest.fixture
def graph(ros_context, tmp_path):
    from gait_optimizer_node.graph import GraphExecutors, build_parser, make_nodes
    args = build_parser().parse_args(["--workers", "1", "--seed", "3", "--bag-dir", str(tmp_path / "bags")])
    nodes = make_nodes(args, context=ros_context)
    client_node = rclpy.create_node("graph_test_client", context=ros_context)
    # The graph's own executors (as `ros2 run gait_optimizer_node graph` spins them), one process.
    runner = GraphExecutors(nodes + [client_node]).start()
    try:
        yield client_node, tmp_path
        assert runner.alive() and not runner.errors, f"a node's executor died: {runner.errors}"
    finally:
        runner.shutdown()


def test_hill_climbing_through_the_graph_records_and_replays(graph, wait_future):
    from gait_recorder.recording import deserialize, summarize
    from gait_recorder.replay import replay_bag
    client_node, tmp_path = graph
    client = ActionClient(client_node, OptimizeGait, "/optimize_gait")
    assert client.wait_for_server(timeout_sec=30.0)
    feedback = []
    goal = OptimizeGait.Goal(method="hill_climbing", delta_alpha=0.1, candidates=6, max_iterations=3,
                             seed=2, repetitions=2, run_name="graph_test")
    handle = wait_future(client.send_goal_async(goal, feedback_callback=lambda m: feedback.append(m.feedback)), 30)
    assert handle.accepted
    wrapped = wait_future(handle.get_result_async(), 600)
    res = wrapped.result
    assert wrapped.status == 4, res.message  # SUCCEEDED
    assert res.similarity > 0.0, "hill climbing found no stable improvement"
    assert res.stable, "the optimised gait was not verified stable by the monitor"
    assert len(res.alpha) == len(res.joint_groups) == 11
    assert len(res.optimized_gait.points) > 0 and len(res.optimized_gait.joint_names) == 21
    assert feedback and feedback[-1].iteration >= 1 and feedback[-1].similarity == pytest.approx(res.similarity)

    summary = summarize(res.bag_path)
    topics = {t.name: t.count for t in summary.topics}
    for name in ("/joint_states", "/foot_pressure", "/foot_pressure_series", "/stability_verdict", "/human_reference",
                 "/robot_gait", "/optimization_progress"):
        assert topics.get(name, 0) > 0, f"{name} missing from the bag: {topics}"
    verdicts = deserialize(res.bag_path, "/stability_verdict")
    assert any(v.repetition == -1 for v in verdicts), "no trial verdict recorded"
    for png in ("trajectories.png", "summary.txt", "optimized_gait.csv", "initial_gait.csv"):
        assert (tmp_path / "bags" / "graph_test" / png).exists()
    # a goal that names only the method gets the server's options: balance filter + ankle stabiliser,
    # and the final gait is verified on 20 fresh-noise runs
    text = (tmp_path / "bags" / "graph_test" / "summary.txt").read_text()
    assert "balance, stabilizer: com, ankle" in text
    assert "20 fresh-noise runs, 0 falls" in text

    # Replay: a subscriber receives the recorded verdicts again.
    received = []
    client_node.create_subscription(StabilityVerdict, "/stability_verdict", received.append,
                                    QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                                               history=HistoryPolicy.KEEP_LAST))
    sent = replay_bag(client_node, res.bag_path, rate=0.0, topics=["/stability_verdict"],
                      wait_for_subscribers_s=10.0)
    assert sent == topics["/stability_verdict"]
    deadline = threading.Event()
    for _ in range(100):
        if len(received) >= sent:
            break
        deadline.wait(0.1)
    assert len(received) >= sent and {v.trial_id for v in received} >= {v.trial_id for v in verdicts}
