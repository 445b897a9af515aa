"""JointTrajectory messages -> the optimisation problem.

The JointTrajectory <-> array conversion itself lives in ``gait_sim_node.trajectories``
(re-exported here: ``trajectory_to_arrays`` returns ``(joint_names tuple, times (T,),
positions (T, J))`` and raises ``TrajectoryError`` on bad input).
"""
from __future__ import annotations

from trajectory_msgs.msg import JointTrajectory

from gait_sim_node.method import SEQUENCE_CYCLES
from gait_sim_node.trajectories import (TrajectoryError, arrays_to_trajectory,  # noqa: F401  (re-exported)
                                        trajectory_to_arrays)


def problem_from_trajectories(robot_msg: JointTrajectory, human_msg: JointTrajectory,
                              balance: str = "none", n_cycles: int = SEQUENCE_CYCLES):
    """The optimisation problem (GaitProblem) of a /robot_gait and a /human_reference message
    (``n_cycles`` cycles, DESIGN.md: five) with the blend mode ``balance``."""
    from gait_optimizer_node.problem import GaitProblem
    names, times, robot = trajectory_to_arrays(robot_msg)
    human_names, _, human = trajectory_to_arrays(human_msg)
    spc = len(times) // n_cycles if n_cycles > 0 and len(times) % n_cycles == 0 else None
    return GaitProblem.from_arrays(names, times, robot, human_names, human, balance=balance,
                                   samples_per_cycle=spc)
