"""The monitor judging the real simulator's stream: SimNode + StabilityMonitor in one process."""
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
sim_node = pytest.importorskip("gait_sim_node.sim_node")
from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import MultiThreadedExecutor  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402

from gait_interfaces.action import ExecuteGait  # noqa: E402
from gait_interfaces.msg import FootPressure, StabilityVerdict  # noqa: E402
from stability_monitor_node.monitor_node import StabilityMonitor, sample_qos  # noqa: E402
from stability_monitor_node.regularity import regularity_ratio  # noqa: E402


@pytest.mark.slow
def test_monitor_judges_sim_trial(ros_context, spin):
    sim = sim_node.SimNode(context=ros_context)
    monitor = StabilityMonitor(context=ros_context)
    client = rclpy.create_node("monitor_test_client", context=ros_context)
    verdicts, samples = [], []
    client.create_subscription(StabilityVerdict, "/stability_verdict", verdicts.append,
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    client.create_subscription(FootPressure, "/foot_pressure", samples.append, sample_qos(20000))
    action = ActionClient(client, ExecuteGait, "/execute_gait")
    ex = MultiThreadedExecutor(num_threads=4, context=ros_context)
    for n in (sim, monitor, client):
        ex.add_node(n)
    try:
        assert spin(ex, lambda: action.server_is_ready() and sim.count_subscribers("/foot_pressure") >= 2, 10.0)
        goal = ExecuteGait.Goal(trial_id="sim-trial", repetitions=2, seed=3, use_seed=True,
                                gait=sim_node.gait_to_trajectory(sim.initial_gait.repeat(5)))
        fut = action.send_goal_async(goal)
        assert spin(ex, fut.done, 10.0) and fut.result().accepted
        res = fut.result().get_result_async()
        assert spin(ex, res.done, 120.0)
        assert spin(ex, lambda: any(v.repetition == -1 for v in verdicts), 10.0)
        result = res.result().result
        runs = [v for v in verdicts if v.repetition >= 0]
        trial = [v for v in verdicts if v.repetition == -1][0]
        assert [v.repetition for v in runs] == [0, 1]
        assert trial.runs == 2 and trial.falls == result.falls
        assert [v.fell for v in runs] == list(result.fell)
        # The robot's own gait walks five cycles regularly.
        assert result.falls == 0 and trial.stable and trial.min_regularity >= 0.5
        # The monitor's numbers are Eq. 2 over exactly the candidate-phase samples of each run.
        for v in runs:
            cand = [m for m in samples if m.repetition == v.repetition and m.phase == 2 and not m.run_end
                    and m.trial_id == "sim-trial"]
            assert len(cand) == 5 * sim.initial_gait.samples_per_cycle
            p = np.array([[m.left_front, m.left_back, m.right_front, m.right_back] for m in cand])
            np.testing.assert_allclose(v.regularity, [regularity_ratio(p[:, k], 5) for k in range(4)])
    finally:
        ex.shutdown(timeout_sec=5.0)
        for n in (sim, monitor, client):
            n.destroy_node()
