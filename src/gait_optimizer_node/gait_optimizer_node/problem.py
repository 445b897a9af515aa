"""The optimisation problem of one run: robot gait, human reference, Eq. 3/4 ingredients.

Plain Python (numpy), shared by the action server and the offline experiment.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from gait_optimizer_node.similarity import (GROUP_NAMES, blend_groups, correlation_matrix,
                                            group_weights)


@dataclass
class Evaluation:
    """Stability of one candidate gait: the trial verdict and the simulator's per-run figures."""
    stable: bool
    reason: str
    falls: int
    min_regularity: float
    lateral_swing: list = field(default_factory=list)     # metres, per run
    forward_distance: list = field(default_factory=list)  # metres, per run
    trial_id: str = ""


@dataclass
class GaitProblem:
    """Robot gait and human reference on the same joints and time base.

    Attributes:
        joint_names: (J,) joint names, the robot gait's order.
        times: (T,) seconds from the start of the five cycles.
        robot: (T, J) radians, the initial stable robot gait.
        human: (T, J) radians, the preprocessed human reference (same T and joints).
        weights: (G,) rad^2, Eq. 4 weights per joint group.
    """
    joint_names: tuple
    times: np.ndarray
    robot: np.ndarray
    human: np.ndarray
    weights: np.ndarray

    @classmethod
    def from_arrays(cls, joint_names, times, robot, human_names, human) -> "GaitProblem":
        joint_names = tuple(joint_names)
        human = np.asarray(human, dtype=float)
        robot = np.asarray(robot, dtype=float)
        missing = [j for j in joint_names if j not in human_names]
        if missing:
            raise ValueError(f"human reference lacks robot joints {missing}")
        order = [list(human_names).index(j) for j in joint_names]
        human = human[:, order]
        if human.shape != robot.shape:
            raise ValueError(f"human reference has {human.shape[0]} points, robot gait {robot.shape[0]}: "
                             "they must have the same length (preprocessing step 6)")
        weights = group_weights(robot, human, joint_names)
        return cls(joint_names, np.asarray(times, dtype=float), robot, human, weights)

    @property
    def group_names(self) -> tuple:
        return GROUP_NAMES

    def gait(self, alpha_groups) -> np.ndarray:
        """Eq. 3 trajectory (T, J) for change factors (G,) in [0, 1]."""
        return blend_groups(self.robot, self.human, np.clip(alpha_groups, 0.0, 1.0), self.joint_names)

    def correlation_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(Cor_rob, Cor_hum), each (G, G), for the correlation-based optimiser."""
        return (correlation_matrix(self.robot, self.joint_names),
                correlation_matrix(self.human, self.joint_names))

    def optimizer_params(self, method: str) -> dict:
        """Method-specific inputs the problem provides (correlation matrices for Cor)."""
        if method == "correlation":
            cor_robot, cor_human = self.correlation_matrices()
            return {"cor_robot": cor_robot, "cor_human": cor_human}
        return {}
