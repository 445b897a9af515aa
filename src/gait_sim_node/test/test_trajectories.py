"""gait_sim_node.trajectories: the one JointTrajectory <-> arrays conversion."""
import numpy as np
import pytest

from gait_sim_node.joints import WALKING_JOINTS
from gait_sim_node.trajectories import TrajectoryError, arrays_to_trajectory, trajectory_to_arrays


def _msg(T=6, names=WALKING_JOINTS):
    t = np.arange(T) / 100.0
    q = np.random.default_rng(0).normal(size=(T, len(names)))
    return t, q, arrays_to_trajectory(names, t, q)


def test_round_trip():
    t, q, msg = _msg()
    names, t2, q2 = trajectory_to_arrays(msg, required=WALKING_JOINTS)
    assert names == WALKING_JOINTS and isinstance(names, tuple)
    np.testing.assert_allclose(t2, t, atol=1e-9)
    np.testing.assert_array_equal(q2, q)


@pytest.mark.parametrize("spoil, words", [
    (lambda m: setattr(m, "points", []), "empty trajectory"),
    (lambda m: setattr(m, "joint_names", []), "empty trajectory"),
    (lambda m: setattr(m.points[4], "positions", list(m.points[4].positions)[:-1]), "wrong length: point 4"),
    (lambda m: setattr(m.points[2], "positions", [float("nan")] + list(m.points[2].positions)[1:]),
     "NaN or inf at point 2 (joints ['body_joint_1'])"),
    (lambda m: setattr(m, "joint_names", ["body_joint_1"] + list(m.joint_names)[:-1]), "duplicated joint names"),
])
def test_strict_errors_name_the_problem(spoil, words):
    msg = _msg()[2]
    spoil(msg)
    with pytest.raises(TrajectoryError, match=None) as err:
        trajectory_to_arrays(msg)
    assert words in str(err.value)


def test_missing_required_joints():
    msg = _msg(names=WALKING_JOINTS[:-1])[2]
    with pytest.raises(ValueError, match=r"joints missing: \['rarm_joint_4'\]"):
        trajectory_to_arrays(msg, required=WALKING_JOINTS)
