"""Checks of /robot_gait and /human_reference messages (references.py): every kind of bad message
is refused with a reason naming the topic and the problem; the last good pair is kept; good data
makes the references usable again."""
import math

import numpy as np
import pytest

from gait_optimizer_node.conversions import arrays_to_trajectory
from gait_optimizer_node.references import (HUMAN_TOPIC, ROBOT_TOPIC, ReferenceState, pair_problem,
                                            trajectory_arrays, trajectory_problem)
from gait_sim_node.model import WALKING_JOINTS

T = 40


def traj(names=WALKING_JOINTS, n=T, offset=0.0):
    times = np.arange(n) * 0.01
    positions = offset + 0.1 * np.sin(np.outer(times, np.arange(1, len(names) + 1)))
    return arrays_to_trajectory(list(names), times, positions)


def problem(msg, topic=ROBOT_TOPIC):
    return trajectory_problem(*trajectory_arrays(msg), topic=topic)


def test_a_good_trajectory_passes_in_any_joint_order():
    assert problem(traj()) is None
    assert problem(traj(names=tuple(reversed(WALKING_JOINTS)))) is None
    # a held joint (head, hands) may come along
    assert problem(traj(names=WALKING_JOINTS + ("head_joint_1",))) is None


def _with_nan(msg):
    msg.points[7].positions[3] = math.nan
    return msg


def _with_inf(msg):
    msg.points[0].positions[0] = -math.inf
    return msg


def _short_point(msg):
    msg.points[5].positions = list(msg.points[5].positions)[:-1]
    return msg


def _time_back(msg):
    msg.points[10].time_from_start = msg.points[9].time_from_start
    return msg


def _renamed(msg):
    msg.joint_names = ["lleg_joint_9"] + list(msg.joint_names[1:])
    return msg


def _dropped(msg):
    msg.joint_names = list(msg.joint_names[:-1])
    for p in msg.points:
        p.positions = list(p.positions)[:-1]
    return msg


def _duplicated(msg):
    msg.joint_names = list(msg.joint_names[:-1]) + [msg.joint_names[0]]
    return msg


def _empty(msg):
    msg.points = []
    return msg


def _no_names(msg):
    msg.joint_names = []
    return msg


def _too_few(msg):
    msg.points = msg.points[:3]
    return msg


@pytest.mark.parametrize("spoil, words", [
    (_with_nan, "NaN or inf at point 7"),
    (_with_inf, "NaN or inf at point 0"),
    (_short_point, "wrong length: point 5 has 20 positions for 21 joints"),
    (_time_back, "times not increasing at point 10"),
    (_renamed, "unknown joint names ['lleg_joint_9']"),
    (_dropped, "walking joints missing"),
    (_duplicated, "duplicated joint names"),
    (_empty, "empty trajectory"),
    (_no_names, "empty trajectory"),
    (_too_few, "only 3 points"),
])
def test_bad_trajectories_are_refused_with_the_reason(spoil, words):
    reason = problem(spoil(traj()), topic=HUMAN_TOPIC)
    assert reason is not None and reason.startswith(HUMAN_TOPIC + ": ")
    assert words in reason


def test_a_pair_must_have_the_same_joints_and_length():
    r = trajectory_arrays(traj())
    assert pair_problem(r[0], r[1], *trajectory_arrays(traj(names=tuple(reversed(WALKING_JOINTS))))[:2]) is None
    h = trajectory_arrays(traj(n=T + 5))
    assert "45 points" in pair_problem(r[0], r[1], h[0], h[1])
    h = trajectory_arrays(traj(names=WALKING_JOINTS + ("head_joint_1",)))
    assert "only in the human reference: ['head_joint_1']" in pair_problem(r[0], r[1], h[0], h[1])


def test_state_keeps_the_last_good_pair_and_recovers():
    state = ReferenceState()
    assert state.status() == (None, None) and state.absent() == [ROBOT_TOPIC, HUMAN_TOPIC]
    robot, human = traj(), traj(offset=0.2)
    assert state.update(ROBOT_TOPIC, robot) is None
    assert state.status() == (None, None) and state.absent() == [HUMAN_TOPIC]   # still waiting
    assert state.update(HUMAN_TOPIC, human) is None
    pair, reason = state.status()
    assert reason is None and pair[0] is robot and pair[1] is human

    # a bad human reference: refused, the goal would be rejected, the good pair is kept
    reason = state.update(HUMAN_TOPIC, _with_nan(traj()))
    assert "NaN" in reason
    assert state.status() == (None, reason) and state.refused() == reason and not state.absent()
    # a bad robot gait on top: both reasons
    state.update(ROBOT_TOPIC, _empty(traj()))
    _, both = state.status()
    assert both.startswith(ROBOT_TOPIC) and "empty" in both and "NaN" in both
    # good data again: usable again
    state.update(ROBOT_TOPIC, robot)
    state.update(HUMAN_TOPIC, human)
    assert state.status() == ((robot, human), None) and state.refused() is None
    assert state.counts() == {ROBOT_TOPIC: (3, 1), HUMAN_TOPIC: (3, 1)}


def test_state_reports_a_mismatch_of_two_good_messages():
    state = ReferenceState()
    state.update(ROBOT_TOPIC, traj())
    state.update(HUMAN_TOPIC, traj(n=T + 5))
    pair, reason = state.status()
    assert pair is None and "same length" in reason
    assert state.refused() is None          # neither message was bad: the next one may fix it


def test_an_unreadable_message_is_refused_not_raised():
    class Garbage:
        joint_names = ["body_joint_1"]
        points = [object()]
    state = ReferenceState()
    assert "unreadable message" in state.update(ROBOT_TOPIC, Garbage())
