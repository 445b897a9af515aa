"""trajectory_msgs/JointTrajectory <-> numpy arrays, and builtin_interfaces Time / Duration <->
seconds, in one place each (message types only: no rclpy node, no MuJoCo).

Arrays: ``joint_names`` tuple (J,), ``times`` (T,) seconds from start, ``positions`` (T, J)
radians, joints in ``joint_names`` order. ``trajectory_to_arrays`` is strict: it raises
``TrajectoryError`` (a ``ValueError``) naming the problem -- no joints or no points, duplicated
joint names, a point with the wrong number of positions, NaN/inf, missing ``required`` joints.
"""
from __future__ import annotations

import array
from typing import Sequence

import numpy as np
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint


def stamp_to_s(stamp) -> float:
    """builtin_interfaces/Time or Duration -> seconds."""
    return stamp.sec + 1e-9 * stamp.nanosec


def set_stamp(stamp, t: float) -> None:
    """Write ``t`` [s, >= 0] into a builtin_interfaces/Time or Duration (whole nanoseconds)."""
    ns = int(round(t * 1e9))
    stamp.sec, stamp.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


class TrajectoryError(ValueError):
    """A JointTrajectory that cannot be turned into arrays; ``point`` = index of the bad point
    (None when the problem is not one point's)."""

    def __init__(self, message: str, point: int | None = None):
        super().__init__(message)
        self.point = point


def trajectory_to_arrays(msg: JointTrajectory, required: Sequence[str] = ()
                         ) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
    """``(joint_names tuple (J,), times (T,) s, positions (T, J) rad)`` of a JointTrajectory.

    Raises ``TrajectoryError`` for an empty trajectory, duplicated joint names, joints of
    ``required`` that are missing, a point with the wrong number of positions, or NaN/inf."""
    names = tuple(str(n) for n in msg.joint_names)
    if not names or not msg.points:
        raise TrajectoryError(f"empty trajectory ({len(names)} joints, {len(msg.points)} points)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise TrajectoryError(f"duplicated joint names {dup}")
    missing = [n for n in required if n not in names]
    if missing:
        raise TrajectoryError(f"joints missing: {missing}")
    J = len(names)
    bad = [k for k, p in enumerate(msg.points) if len(p.positions) != J]
    if bad:
        k = bad[0]
        raise TrajectoryError(f"wrong length: point {k} has {len(msg.points[k].positions)} positions "
                              f"for {J} joint names ({len(bad)} such point(s))", point=k)
    positions = np.array([p.positions for p in msg.points], dtype=float).reshape(len(msg.points), J)
    finite = np.isfinite(positions)
    if not finite.all():
        k = int(np.argmax(~finite.all(axis=1)))
        cols = [names[j] for j in np.flatnonzero(~finite[k])]
        raise TrajectoryError(f"NaN or inf at point {k} (joints {cols[:3]}{' ...' if len(cols) > 3 else ''})",
                              point=k)
    times = np.array([stamp_to_s(p.time_from_start) for p in msg.points])
    return names, times, positions


def arrays_to_trajectory(joint_names, times, positions, frame_id: str = "", stamp=None) -> JointTrajectory:
    """A JointTrajectory with one point per row of ``positions`` (T, J) at ``times`` (T,) seconds
    (rounded to whole nanoseconds)."""
    positions = np.ascontiguousarray(positions, dtype=float)
    msg = JointTrajectory(joint_names=list(joint_names))
    msg.header.frame_id = frame_id
    if stamp is not None:
        msg.header.stamp = stamp
    ns = np.round(np.asarray(times, dtype=float) * 1e9).astype(np.int64).tolist()
    # Every ExecuteGait goal is built here (600 points): the positions go in as array.array from
    # raw bytes, which the message setter takes as is (a list is checked element by element),
    # and the Duration is written in place: 4.4 ms instead of 8.8 ms per gait.
    points = []
    for row, t in zip(positions, ns):
        p = JointTrajectoryPoint()
        p.positions = array.array("d", row.tobytes())
        d = p.time_from_start
        d.sec, d.nanosec = t // 1_000_000_000, t % 1_000_000_000
        points.append(p)
    msg.points = points
    return msg
