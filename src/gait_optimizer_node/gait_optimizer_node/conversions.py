"""JointTrajectory <-> numpy arrays (rclpy message types, no node).

Arrays: ``times`` (T,) seconds from start, ``positions`` (T, J) radians, joints in
``joint_names`` order.
"""
from __future__ import annotations

import numpy as np
from builtin_interfaces.msg import Duration
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def trajectory_to_arrays(msg: JointTrajectory) -> tuple[list[str], np.ndarray, np.ndarray]:
    """``(joint_names, times (T,), positions (T, J))`` of a JointTrajectory."""
    names = list(msg.joint_names)
    times = np.array([p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points])
    positions = np.array([list(p.positions) for p in msg.points], dtype=float).reshape(len(msg.points), len(names))
    return names, times, positions


def arrays_to_trajectory(joint_names, times, positions, frame_id: str = "", stamp=None) -> JointTrajectory:
    """A JointTrajectory with one point per row of ``positions`` (T, J) at ``times`` (T,) seconds."""
    positions = np.asarray(positions, dtype=float)
    msg = JointTrajectory(joint_names=list(joint_names))
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    ns = np.round(np.asarray(times, dtype=float) * 1e9).astype(np.int64)
    msg.points = [JointTrajectoryPoint(positions=row.tolist(),
                                       time_from_start=Duration(sec=int(t // 1_000_000_000), nanosec=int(t % 1_000_000_000)))
                  for row, t in zip(positions, ns)]
    return msg


def problem_from_trajectories(robot_msg: JointTrajectory, human_msg: JointTrajectory,
                              balance: str = "none", n_cycles: int = 5):
    """The optimisation problem (GaitProblem) of a /robot_gait and a /human_reference message
    (``n_cycles`` cycles, DESIGN.md: five) with the blend mode ``balance``."""
    from gait_optimizer_node.problem import GaitProblem
    names, times, robot = trajectory_to_arrays(robot_msg)
    human_names, _, human = trajectory_to_arrays(human_msg)
    spc = len(times) // n_cycles if n_cycles > 0 and len(times) % n_cycles == 0 else None
    return GaitProblem.from_arrays(names, times, robot, human_names, human, balance=balance,
                                   samples_per_cycle=spc)
