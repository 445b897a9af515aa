"""Every gait_interfaces message and action builds, keeps the DESIGN.md fields, and survives
CDR serialization unchanged."""
import math

from builtin_interfaces.msg import Duration
from rclpy.serialization import deserialize_message, serialize_message
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gait_interfaces.action import ExecuteGait, OptimizeGait
from gait_interfaces.msg import FootPressure, FootPressureSeries, OptimizationProgress, StabilityVerdict


def _trajectory() -> JointTrajectory:
    traj = JointTrajectory(joint_names=["lleg_joint_4", "rleg_joint_4"])
    for k in range(3):
        traj.points.append(JointTrajectoryPoint(
            positions=[0.1 * k, -0.2 * k],
            time_from_start=Duration(sec=0, nanosec=10_000_000 * k)))
    return traj


def _round_trip(msg):
    data = serialize_message(msg)
    assert isinstance(data, bytes) and len(data) > 0
    return deserialize_message(data, type(msg))


def test_foot_pressure_round_trip():
    msg = FootPressure(trial_id="t-7", repetition=3, phase=FootPressure.PHASE_CANDIDATE,
                       left_front=12.5, left_back=20.25, right_front=0.0, right_back=37.0)
    msg.header.frame_id = "world"
    msg.header.stamp.sec = 12
    back = _round_trip(msg)
    assert back == msg
    assert (back.left_front, back.left_back, back.right_front, back.right_back) == (12.5, 20.25, 0.0, 37.0)


def test_foot_pressure_series_round_trip():
    msg = FootPressureSeries(trial_id="t-7", repetition=2, runs_in_trial=5, last_in_trial=True,
                             stamps=[1.21, 1.22], phase=[FootPressureSeries.PHASE_CANDIDATE] * 2,
                             left_front=[12.5, 13.0], left_back=[20.25, 0.0], right_front=[0.0, 1.0],
                             right_back=[37.0, 36.0], fell=False, fall_time=math.nan, n_cycles=5)
    msg.run_start.sec = 40
    msg.header.stamp.sec = 52
    back = _round_trip(msg)
    assert list(back.left_back) == [20.25, 0.0] and list(back.phase) == [2, 2] and back.run_start.sec == 40
    assert (back.trial_id, back.repetition, back.runs_in_trial, back.last_in_trial, back.n_cycles) == (
        "t-7", 2, 5, True, 5)
    assert math.isnan(back.fall_time)
    assert FootPressureSeries.PHASE_CANDIDATE == FootPressure.PHASE_CANDIDATE == 2


def test_stability_verdict_round_trip_and_fixed_array():
    msg = StabilityVerdict(trial_id="t", repetition=-1, fell=False, regularity=[1.0, 2.0, 3.0, 0.4],
                           min_regularity=0.4, threshold=0.5, stable=False, reason="LB irregular")
    back = _round_trip(msg)
    assert back == msg
    assert list(back.regularity) == [1.0, 2.0, 3.0, 0.4]
    assert len(StabilityVerdict().regularity) == 4  # fixed array: LF, LB, RF, RB


def test_optimization_progress_round_trip():
    msg = OptimizationProgress(method="hill_climbing", iteration=4, evaluations=9, similarity=0.25,
                               joint_groups=["knee", "hip_pitch"], alpha=[0.3, 0.1])
    assert _round_trip(msg) == msg


def test_execute_gait_goal_result_feedback_round_trip():
    goal = ExecuteGait.Goal(trial_id="abc", gait=_trajectory(), repetitions=5, seed=11, use_seed=True)
    back = _round_trip(goal)
    assert back == goal and back.gait.points[2].positions.tolist() == [0.2, -0.4]
    result = ExecuteGait.Result(falls=1, fell=[False, True], lateral_swing=[0.03, 0.05],
                                forward_distance=[0.4, 0.1], fall_time=[math.nan, 2.5],
                                fall_reason=["", "torso tilt"], runs=2)
    back = _round_trip(result)
    assert back.falls == 1 and list(back.fell) == [False, True]
    assert list(back.lateral_swing) == [0.03, 0.05] and math.isnan(back.fall_time[0])
    fb = ExecuteGait.Feedback(repetition=2, repetitions=5, fell=False, lateral_swing=0.04)
    assert _round_trip(fb) == fb


def test_optimize_gait_goal_result_feedback_round_trip():
    goal = OptimizeGait.Goal(method="policy_gradient", delta_alpha=0.1, candidates=25, step_size=0.2,
                             max_iterations=30, seed=3)
    assert _round_trip(goal) == goal
    result = OptimizeGait.Result(similarity=0.31, alpha=[0.5] * 11, joint_groups=[f"g{i}" for i in range(11)],
                                 optimized_gait=_trajectory(), evaluations=40, bag_path="bags/run")
    back = _round_trip(result)
    assert back == result and back.optimized_gait.joint_names == ["lleg_joint_4", "rleg_joint_4"]
    fb = OptimizeGait.Feedback(iteration=1, evaluations=3, similarity=0.1, alpha=[0.0, 0.1],
                               joint_groups=["knee", "hip_roll"])
    assert _round_trip(fb) == fb
