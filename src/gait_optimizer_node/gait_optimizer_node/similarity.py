"""Joint groups, gait blending (Eq. 3) and similarity (Eqs. 1 and 4) of Wehner & Bennewitz (2011).

Plain Python + numpy, no rclpy. Angles in radians; a trajectory is an array of shape (T, J):
T samples (rows, one per control sample) by J joints (columns, in the order of a
``joint_names`` sequence), the layout of ``gait_sim_node.gait.Gait.positions``.

The HOAP-2 has 21 joints relevant for walking (HOAP2_SPEC.md §5: all but head_joint_1/2 and
larm_joint_5/rarm_joint_5, the hands). Symmetric left/right joints share one change factor, so
the search space has 11 dimensions: the waist plus 10 left/right pairs (6 leg + 4 arm joints)::

    1 (waist) + 6 (hip yaw, hip roll, hip pitch, knee, ankle pitch, ankle roll)
              + 4 (shoulder pitch, shoulder roll, upper-arm yaw, elbow) = 11 groups, 21 joints.

Eq. 1  dist(M, N) = sum_j sum_t (M[t, j] - N[t, j])^2                       [rad^2]
Eq. 3  theta_hat_j = theta_rob_j + alpha_j (theta_hum_j - theta_rob_j)  per time step
Eq. 4  similarity  = dist(M_rob, M_hat) / dist(M_rob, M_hum)                 [dimensionless]

Because M_hat - M_rob = alpha_j (M_hum - M_rob) column by column, Eq. 4 equals
sum_g w_g alpha_g^2 / sum_g w_g with w_g = dist over the joints of group g between robot and
human (``group_weights``). ``similarity`` uses that closed form, so an optimiser can rank
candidates without generating a single trajectory; ``explicit_similarity`` computes Eq. 4 from
trajectories (used by the tests to prove the two agree).
"""
from __future__ import annotations

import types
from typing import Mapping, Sequence

import numpy as np

#: The 11 joint groups of the HOAP-2's 21 walking joints, in the order of the search vector
#: alpha (G = 11,). Joint names are the Webots / HOAP2_SPEC.md §5 names. Read-only mapping:
#: group name -> member joints (left first).
JOINT_GROUPS: Mapping[str, tuple[str, ...]] = types.MappingProxyType({
    "waist_pitch": ("body_joint_1",),
    "hip_yaw": ("lleg_joint_1", "rleg_joint_1"),
    "hip_roll": ("lleg_joint_2", "rleg_joint_2"),
    "hip_pitch": ("lleg_joint_3", "rleg_joint_3"),
    "knee": ("lleg_joint_4", "rleg_joint_4"),
    "ankle_pitch": ("lleg_joint_5", "rleg_joint_5"),
    "ankle_roll": ("lleg_joint_6", "rleg_joint_6"),
    "shoulder_pitch": ("larm_joint_1", "rarm_joint_1"),
    "shoulder_roll": ("larm_joint_2", "rarm_joint_2"),
    "upper_arm_yaw": ("larm_joint_3", "rarm_joint_3"),
    "elbow": ("larm_joint_4", "rarm_joint_4"),
})

#: Group names in search-vector order (len 11).
GROUP_NAMES: tuple[str, ...] = tuple(JOINT_GROUPS)

#: The 21 grouped joints (every walking joint exactly once).
GROUPED_JOINTS: tuple[str, ...] = tuple(j for members in JOINT_GROUPS.values() for j in members)


def _as_trajectory(x, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim != 2:
        raise ValueError(f"{name} must be a (T, J) array, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ValueError(f"{name} contains NaN or inf")
    return a


def _check_same_shape(a: np.ndarray, b: np.ndarray, na: str, nb: str) -> None:
    if a.shape != b.shape:
        raise ValueError(f"{na} {a.shape} and {nb} {b.shape} must have the same (T, J) shape "
                         "(resample the human reference to the robot's length first)")


def dist(m, n) -> float:
    """Eq. 1: sum over joints and time of squared angle differences.

    Args:
        m, n: trajectories, shape (T, J), radians.
    Returns:
        The distance in rad^2 (float >= 0).
    """
    a = _as_trajectory(m, "m")
    b = _as_trajectory(n, "n")
    _check_same_shape(a, b, "m", "n")
    return float(np.sum((a - b) ** 2))


def joint_distances(robot, human) -> np.ndarray:
    """Eq. 1 restricted to each joint: shape (J,), rad^2; sums to ``dist(robot, human)``."""
    r = _as_trajectory(robot, "robot")
    h = _as_trajectory(human, "human")
    _check_same_shape(r, h, "robot", "human")
    return np.sum((h - r) ** 2, axis=0)


def group_indices(joint_names: Sequence[str],
                  groups: Mapping[str, Sequence[str]] = JOINT_GROUPS) -> list[np.ndarray]:
    """Column indices (into ``joint_names``) of each group's members, in group order.

    Raises ``ValueError`` if a group member is missing from ``joint_names`` or a joint belongs
    to two groups. Joints of ``joint_names`` in no group (head, hands) are simply not listed:
    they keep the robot's trajectory (alpha = 0).
    """
    index = {name: k for k, name in enumerate(joint_names)}
    if len(index) != len(joint_names):
        raise ValueError("joint_names contains duplicates")
    seen: set[str] = set()
    out = []
    for gname, members in groups.items():
        missing = [j for j in members if j not in index]
        if missing:
            raise ValueError(f"joint group {gname!r}: joints {missing} are not in joint_names")
        dup = seen.intersection(members)
        if dup:
            raise ValueError(f"joint group {gname!r}: joints {sorted(dup)} are in another group too")
        seen.update(members)
        out.append(np.array([index[j] for j in members], dtype=int))
    return out


def expand_alpha(alpha_groups, joint_names: Sequence[str],
                 groups: Mapping[str, Sequence[str]] = JOINT_GROUPS) -> np.ndarray:
    """Per-group change factors (G,) -> per-joint change factors (J,) for ``joint_names``.

    Symmetric joints get their group's alpha; ungrouped joints (head, hands) get 0.
    """
    a = np.asarray(alpha_groups, dtype=float).reshape(-1)
    idx = group_indices(joint_names, groups)
    if a.shape[0] != len(idx):
        raise ValueError(f"alpha has {a.shape[0]} entries, expected one per joint group ({len(idx)})")
    out = np.zeros(len(joint_names))
    for g, cols in enumerate(idx):
        out[cols] = a[g]
    return out


def blend_into(robot, human, alpha_per_joint) -> np.ndarray:
    """Eq. 3: theta_hat = theta_rob + alpha (theta_hum - theta_rob) at every time step.

    Args:
        robot: initial robot trajectory, (T, J), radians.
        human: preprocessed human trajectory, (T, J), radians, same joints and length.
        alpha_per_joint: change factor per joint, (J,), each in [0, 1] (use ``expand_alpha`` to
            get it from the 11 group factors). Values outside [0, 1] raise ``ValueError``:
            the method only interpolates, never extrapolates.
    Returns:
        The blended trajectory, (T, J), radians (a new array).
    """
    r = _as_trajectory(robot, "robot")
    h = _as_trajectory(human, "human")
    _check_same_shape(r, h, "robot", "human")
    a = np.asarray(alpha_per_joint, dtype=float).reshape(-1)
    if a.shape[0] != r.shape[1]:
        raise ValueError(f"alpha_per_joint has {a.shape[0]} entries, trajectories have {r.shape[1]} joints")
    if not np.all(np.isfinite(a)) or np.any(a < 0.0) or np.any(a > 1.0):
        raise ValueError("alpha_per_joint must lie in [0, 1]")
    return r + a[np.newaxis, :] * (h - r)


def blend_groups(robot, human, alpha_groups, joint_names: Sequence[str],
                 groups: Mapping[str, Sequence[str]] = JOINT_GROUPS) -> np.ndarray:
    """Eq. 3 from the 11 group factors: ``blend_into(robot, human, expand_alpha(...))``."""
    return blend_into(robot, human, expand_alpha(alpha_groups, joint_names, groups))


def group_weights(robot, human, joint_names: Sequence[str],
                  groups: Mapping[str, Sequence[str]] = JOINT_GROUPS) -> np.ndarray:
    """Eq. 1 distance between robot and human summed over each group's joints: (G,), rad^2.

    These are the weights of the closed form of Eq. 4 (see ``similarity``). Ungrouped joints
    are excluded: alpha never changes them, so they contribute to neither numerator nor
    denominator of the optimisable part (our choice; with them included the similarity could
    never reach 1 and would just be rescaled).
    """
    per_joint = joint_distances(robot, human)
    if per_joint.shape[0] != len(joint_names):
        raise ValueError(f"trajectories have {per_joint.shape[0]} joints, joint_names has {len(joint_names)}")
    return np.array([per_joint[cols].sum() for cols in group_indices(joint_names, groups)])


def similarity(alpha_groups, weights) -> float:
    """Eq. 4 without trajectories: sum_g w_g alpha_g^2 / sum_g w_g.

    Args:
        alpha_groups: change factors, (G,), in [0, 1] (not checked here: the optimisers clip).
        weights: ``group_weights(robot, human, ...)``, (G,), rad^2, >= 0, not all zero.
    Returns:
        Similarity in [0, 1]: 0 = the initial robot gait, 1 = the human gait.
    """
    a = np.asarray(alpha_groups, dtype=float).reshape(-1)
    w = np.asarray(weights, dtype=float).reshape(-1)
    if a.shape != w.shape:
        raise ValueError(f"alpha {a.shape} and weights {w.shape} must have the same length")
    total = w.sum()
    if not total > 0.0:
        raise ValueError("weights sum to zero: robot and human gaits are identical on every "
                         "grouped joint, Eq. 4 is undefined")
    return float(np.dot(w, a * a) / total)


def explicit_similarity(robot, human, current) -> float:
    """Eq. 4 from trajectories: dist(robot, current) / dist(robot, human), each (T, J)."""
    denom = dist(robot, human)
    if not denom > 0.0:
        raise ValueError("robot and human trajectories are identical: Eq. 4 is undefined")
    return dist(robot, current) / denom


def correlation_matrix(positions, joint_names: Sequence[str],
                       groups: Mapping[str, Sequence[str]] = JOINT_GROUPS) -> np.ndarray:
    """Correlation of the joint trajectories (each joint's trajectory a data vector), per group.

    The correlation-based optimiser needs Cor[r, i] for joint groups r, i. The paper gives it
    per joint; with symmetric joints sharing one alpha we aggregate (our choice): the group
    entry is the mean of |Pearson correlation| over all member-joint pairs (j in r, k in i),
    so a left/right pair that moves in antiphase (correlation -1) still counts as strongly
    coupled. The diagonal is 1 (a group is fully coupled to itself). A joint whose trajectory
    is constant has no defined correlation: it counts as uncorrelated (0) with every other.

    Args:
        positions: trajectory (T, J), radians, columns in ``joint_names`` order.
    Returns:
        (G, G) symmetric matrix with entries in [0, 1].
    """
    p = _as_trajectory(positions, "positions")
    if p.shape[1] != len(joint_names):
        raise ValueError(f"positions has {p.shape[1]} columns, joint_names has {len(joint_names)}")
    idx = group_indices(joint_names, groups)
    cols = np.concatenate(idx)
    x = p[:, cols] - p[:, cols].mean(axis=0)
    norm = np.sqrt(np.sum(x * x, axis=0))
    # Constant columns: leave them at zero correlation instead of NaN.
    safe = np.where(norm > 1e-12, norm, np.inf)
    xn = x / safe
    c = np.abs(xn.T @ xn)
    # Map group -> positions inside the concatenated column list.
    starts = np.cumsum([0] + [len(i) for i in idx])
    G = len(idx)
    out = np.empty((G, G))
    for r in range(G):
        for i in range(G):
            out[r, i] = c[starts[r]:starts[r + 1], starts[i]:starts[i + 1]].mean()
    np.fill_diagonal(out, 1.0)
    return np.clip(out, 0.0, 1.0)
