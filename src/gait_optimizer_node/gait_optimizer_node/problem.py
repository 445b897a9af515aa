"""The optimisation problem of one run: robot gait, human reference, Eq. 3/4 ingredients.

Plain Python (numpy), shared by the action server and the offline experiment.

``balance`` chooses how a change-factor vector becomes the trajectory that is executed:

- ``"none"``: Eq. 3 exactly as published; Eq. 4 in its closed form (``similarity.similarity``).
- ``"com"``: Eq. 3 followed by ``gait_sim_node.balance.BalanceFilter`` (flat, coplanar feet in
  double support, CoM over the support like the initial gait). Eq. 4 is then computed from the
  filtered trajectory itself (``similarity.explicit_similarity``), because the filter moves joints.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from gait_optimizer_node.similarity import (GROUP_NAMES, blend_groups, correlation_matrix,
                                            explicit_similarity, group_weights,
                                            similarity)

#: How alpha becomes the executed trajectory (see the module docstring). "none" = the paper.
BALANCE_MODES: tuple[str, ...] = ("none", "com")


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
    balance: str = "none"
    samples_per_cycle: Optional[int] = None
    _filter: object = field(default=None, repr=False, compare=False)
    _cache: dict = field(default_factory=dict, repr=False, compare=False)

    def __post_init__(self) -> None:
        if self.balance not in BALANCE_MODES:
            raise ValueError(f"unknown balance mode '{self.balance}': expected one of {', '.join(BALANCE_MODES)}")

    @classmethod
    def from_arrays(cls, joint_names, times, robot, human_names, human, balance: str = "none",
                    samples_per_cycle: Optional[int] = None) -> "GaitProblem":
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
        return cls(joint_names, np.asarray(times, dtype=float), robot, human, weights, balance,
                   samples_per_cycle)

    @property
    def group_names(self) -> tuple:
        return GROUP_NAMES

    def blend(self, alpha_groups) -> np.ndarray:
        """Eq. 3 trajectory (T, J) for change factors (G,) in [0, 1] (clipped)."""
        return blend_groups(self.robot, self.human, np.clip(alpha_groups, 0.0, 1.0), self.joint_names)

    def gait(self, alpha_groups) -> np.ndarray:
        """The trajectory (T, J) [rad] executed for change factors (G,): Eq. 3, then the balance
        filter when ``balance`` is "com" (cached per alpha: the filter costs ~0.1-0.5 s)."""
        if self.balance == "none":
            return self.blend(alpha_groups)
        key = tuple(np.round(np.clip(np.asarray(alpha_groups, float), 0.0, 1.0), 12))
        if key not in self._cache:
            if len(self._cache) > 4096:
                self._cache.clear()
            self._cache[key] = self.balance_filter()(self.blend(key), period=self.samples_per_cycle)
        return self._cache[key].copy()

    def balance_filter(self):
        """The ``gait_sim_node.balance.BalanceFilter`` of this problem (built on first use)."""
        if self._filter is None:
            from gait_sim_node.balance import BalanceFilter
            from gait_sim_node.model import load_model
            self._filter = BalanceFilter(load_model(), self.joint_names, self.robot)
        return self._filter

    def similarity(self, alpha_groups) -> float:
        """Eq. 4 of the executed trajectory for change factors (G,): the closed form for
        ``balance`` "none", the explicit form of the filtered trajectory otherwise."""
        if self.balance == "none":
            return similarity(np.clip(alpha_groups, 0.0, 1.0), self.weights)
        return explicit_similarity(self.robot, self.human, self.gait(alpha_groups))

    def correlation_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(Cor_rob, Cor_hum), each (G, G), for the correlation-based optimiser."""
        return (correlation_matrix(self.robot, self.joint_names),
                correlation_matrix(self.human, self.joint_names))

    def optimizer_params(self, method: str) -> dict:
        """Inputs the problem provides to ``make_optimizer``: correlation matrices for Cor, and the
        explicit Eq. 4 of the executed trajectory when a balance filter changes it."""
        out = {}
        if method == "correlation":
            cor_robot, cor_human = self.correlation_matrices()
            out.update(cor_robot=cor_robot, cor_human=cor_human)
        if self.balance != "none":
            out["similarity_fn"] = self.similarity
        return out
