"""Checks of the optimiser's inputs, /robot_gait and /human_reference (plain Python, no rclpy).

Any node may publish on those topics, so the optimiser checks every message it receives before
it uses it (issue 11: "bad peers"): a NaN, a missing or duplicated walking joint, a point with
the wrong number of positions, times that do not increase, an empty trajectory, a human
reference that does not line up with the robot gait. ``ReferenceState`` keeps the last good
message of each topic and the reason of the last bad one; the optimiser refuses goals while
``ReferenceState.status()`` names a problem and accepts them again once good data has arrived.

Messages are read by duck typing (``joint_names``, ``points[k].positions``,
``points[k].time_from_start.sec / .nanosec``), so trajectory_msgs/JointTrajectory and plain
stand-ins both work.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any, Optional, Sequence

from gait_sim_node.joints import ALL_JOINTS, WALKING_JOINTS

ROBOT_TOPIC = "/robot_gait"
HUMAN_TOPIC = "/human_reference"
#: Fewer points than this cannot be a gait (the preprocessor needs 4 as well).
MIN_POINTS = 4


def trajectory_arrays(msg) -> tuple[list[str], list[float], list[list[float]]]:
    """``(joint_names, times [s], positions rows)`` of a JointTrajectory-like message; rows may be
    ragged (that is for ``trajectory_problem`` to report)."""
    names = [str(n) for n in msg.joint_names]
    times = [p.time_from_start.sec + p.time_from_start.nanosec * 1e-9 for p in msg.points]
    rows = [list(p.positions) for p in msg.points]
    return names, times, rows


def trajectory_problem(names: Sequence[str], times: Sequence[float], rows: Sequence[Sequence[float]],
                       topic: str, required: Sequence[str] = WALKING_JOINTS,
                       allowed: Sequence[str] = ALL_JOINTS) -> Optional[str]:
    """Why one trajectory cannot be used, or None if it can.

    ``names`` (J,) joint names, ``times`` (T,) seconds from start, ``rows`` T rows of J radians.
    Every joint of ``required`` must be there exactly once; no joint outside ``allowed``."""
    names = [str(n) for n in names]
    if not names or not len(rows):
        return f"{topic}: empty trajectory ({len(names)} joints, {len(rows)} points)"
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        return f"{topic}: duplicated joint names {dup}"
    unknown = [n for n in names if n not in allowed]
    if unknown:
        return f"{topic}: unknown joint names {unknown} (not HOAP-2 joints)"
    missing = [n for n in required if n not in names]
    if missing:
        return f"{topic}: walking joints missing: {missing}"
    if len(rows) < MIN_POINTS:
        return f"{topic}: only {len(rows)} points (at least {MIN_POINTS})"
    if len(times) != len(rows):
        return f"{topic}: {len(times)} times for {len(rows)} points"
    for k, row in enumerate(rows):
        if len(row) != len(names):
            return f"{topic}: wrong length: point {k} has {len(row)} positions for {len(names)} joints"
    for k, row in enumerate(rows):
        bad = [names[j] for j, v in enumerate(row) if not math.isfinite(float(v))]
        if bad:
            return f"{topic}: NaN or inf at point {k} (joints {bad[:3]}{' ...' if len(bad) > 3 else ''})"
    for k, t in enumerate(times):
        if not math.isfinite(float(t)) or t < 0:
            return f"{topic}: time_from_start of point {k} is {t} (must be finite and >= 0)"
        if k and t <= times[k - 1]:
            return (f"{topic}: times not increasing at point {k} "
                    f"({times[k - 1]:.6f} s then {t:.6f} s)")
    return None


def pair_problem(robot_names: Sequence[str], robot_times: Sequence[float],
                 human_names: Sequence[str], human_times: Sequence[float]) -> Optional[str]:
    """Why a (good) robot gait and a (good) human reference do not line up, or None (DESIGN.md:
    same joint names and number of points)."""
    if set(robot_names) != set(human_names):
        only_r = sorted(set(robot_names) - set(human_names))
        only_h = sorted(set(human_names) - set(robot_names))
        return (f"{HUMAN_TOPIC} and {ROBOT_TOPIC} have different joints "
                f"(only in the robot gait: {only_r}; only in the human reference: {only_h})")
    if len(robot_times) != len(human_times):
        return (f"{HUMAN_TOPIC} has {len(human_times)} points, {ROBOT_TOPIC} {len(robot_times)}: "
                "they must have the same length")
    return None


@dataclass
class _Topic:
    good: Any = None            # the last good message
    arrays: Any = None          # its (names, times, rows)
    bad_reason: Optional[str] = None   # reason of the last message, if it was bad
    received: int = 0
    rejected: int = 0


class ReferenceState:
    """The last good /robot_gait and /human_reference, and why the latest message was refused.

    Not thread-safe: the optimiser calls it under its own lock."""

    def __init__(self, required: Sequence[str] = WALKING_JOINTS, allowed: Sequence[str] = ALL_JOINTS):
        self.required = tuple(required)
        self.allowed = tuple(allowed)
        self._topics = {ROBOT_TOPIC: _Topic(), HUMAN_TOPIC: _Topic()}

    def update(self, topic: str, msg) -> Optional[str]:
        """Check ``msg`` received on ``topic``; keep it if good. Returns the reason if it is bad."""
        state = self._topics[topic]
        state.received += 1
        try:
            arrays = trajectory_arrays(msg)
            reason = trajectory_problem(*arrays, topic=topic, required=self.required, allowed=self.allowed)
        except (AttributeError, TypeError, ValueError) as exc:  # not even trajectory-shaped
            arrays, reason = None, f"{topic}: unreadable message ({type(exc).__name__}: {exc})"
        if reason is None:
            state.good, state.arrays, state.bad_reason = msg, arrays, None
        else:
            state.bad_reason = reason
            state.rejected += 1
        return reason

    def status(self) -> tuple[Optional[tuple[Any, Any]], Optional[str]]:
        """``(pair, reason)``: ``pair`` = (robot, human) messages when both are good and line up,
        else None; ``reason`` = why they cannot be used now, None when they can or when nothing
        bad was received and a topic is merely still absent (``absent()``)."""
        robot, human = self._topics[ROBOT_TOPIC], self._topics[HUMAN_TOPIC]
        reasons = [s.bad_reason for s in (robot, human) if s.bad_reason]
        if reasons:
            return None, "; ".join(reasons)
        if robot.good is None or human.good is None:
            return None, None
        mismatch = pair_problem(robot.arrays[0], robot.arrays[1], human.arrays[0], human.arrays[1])
        if mismatch:
            return None, mismatch
        return (robot.good, human.good), None

    def refused(self) -> Optional[str]:
        """The reasons of the latest messages that were refused (None if none is pending): unlike
        a mismatch of two good messages, which the next /human_reference usually fixes."""
        reasons = [s.bad_reason for s in self._topics.values() if s.bad_reason]
        return "; ".join(reasons) if reasons else None

    def absent(self) -> list[str]:
        """Topics of which no good message has been received yet (and no bad one is pending)."""
        return [t for t, s in self._topics.items() if s.good is None and s.bad_reason is None]

    def counts(self) -> dict[str, tuple[int, int]]:
        """topic -> (messages received, messages refused)."""
        return {t: (s.received, s.rejected) for t, s in self._topics.items()}
