"""The monitor judging the real simulator's series: SimNode + StabilityMonitor in one process."""
import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")
sim_node = pytest.importorskip("gait_sim_node.sim_node")
from rclpy.action import ActionClient  # noqa: E402
from rclpy.executors import SingleThreadedExecutor  # noqa: E402
from rclpy.parameter import Parameter  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data  # noqa: E402

from gait_interfaces.action import ExecuteGait  # noqa: E402
from gait_interfaces.msg import FootPressure, FootPressureSeries, StabilityVerdict  # noqa: E402
from stability_monitor_node.monitor_node import StabilityMonitor, series_qos  # noqa: E402
from stability_monitor_node.regularity import regularity_ratio  # noqa: E402


def _judge_one_trial(ros_context, spin, repetitions, sim_params=()):
    """Run one trial of the robot's own five-cycle gait; return (result, verdicts, series, stream)."""
    sim = sim_node.SimNode(context=ros_context, parameter_overrides=list(sim_params))
    monitor = StabilityMonitor(context=ros_context)
    client = rclpy.create_node("monitor_test_client", context=ros_context)
    verdicts, series, stream = [], [], []
    client.create_subscription(StabilityVerdict, "/stability_verdict", verdicts.append,
                               QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
    client.create_subscription(FootPressureSeries, "/foot_pressure_series", series.append, series_qos())
    client.create_subscription(FootPressure, "/foot_pressure", stream.append, qos_profile_sensor_data)
    action = ActionClient(client, ExecuteGait, "/execute_gait")
    ex = SingleThreadedExecutor(context=ros_context)
    for n in (sim, monitor, client):
        ex.add_node(n)
    try:
        assert spin(ex, lambda: action.server_is_ready() and sim.count_subscribers("/foot_pressure_series") >= 2
                    and sim.count_subscribers("/foot_pressure") >= 1, 10.0)
        goal = ExecuteGait.Goal(trial_id="sim-trial", repetitions=repetitions, seed=3, use_seed=True,
                                gait=sim_node.gait_to_trajectory(sim.initial_gait.repeat(5)))
        fut = action.send_goal_async(goal)
        assert spin(ex, fut.done, 10.0) and fut.result().accepted
        res = fut.result().get_result_async()
        assert spin(ex, res.done, 120.0)
        assert spin(ex, lambda: any(v.repetition == -1 for v in verdicts), 10.0)
        spin(ex, lambda: False, 0.2)
        return res.result().result, verdicts, series, stream, sim.initial_gait.samples_per_cycle
    finally:
        ex.shutdown(timeout_sec=5.0)
        for n in (sim, monitor, client):
            n.destroy_node()


@pytest.mark.slow
def test_monitor_judges_sim_trial(ros_context, spin):
    result, verdicts, series, _, spc = _judge_one_trial(ros_context, spin, 2)
    runs = [v for v in verdicts if v.repetition >= 0]
    trial = [v for v in verdicts if v.repetition == -1][0]
    assert [v.repetition for v in runs] == [0, 1]
    assert trial.runs == 2 and trial.falls == result.falls
    assert [v.fell for v in runs] == list(result.fell)
    # The robot's own gait walks five cycles regularly.
    assert result.falls == 0 and trial.stable and trial.min_regularity >= 0.5
    # The monitor's numbers are Eq. 2 over exactly the candidate-phase samples of each run's series.
    for v, m in zip(runs, series):
        assert len(m.stamps) == 5 * spc and m.n_cycles == 5
        p = np.column_stack([m.left_front, m.left_back, m.right_front, m.right_back])
        np.testing.assert_allclose(v.regularity, [regularity_ratio(p[:, k], 5) for k in range(4)])
        assert v.header.stamp == m.header.stamp


@pytest.mark.slow
def test_verdict_needs_no_stream_publish_rate_zero(ros_context, spin):
    """publish_rate 0: no /foot_pressure sample at all, the verdicts come from the series alone."""
    result, verdicts, series, stream, spc = _judge_one_trial(
        ros_context, spin, 1, [Parameter("publish_rate", value=0.0)])
    assert stream == []
    assert [(v.repetition, v.stable) for v in verdicts] == [(0, True), (-1, True)]
    assert result.runs == 1 and result.falls == 0
    assert len(series) == 1 and len(series[0].stamps) == 5 * spc and series[0].last_in_trial
