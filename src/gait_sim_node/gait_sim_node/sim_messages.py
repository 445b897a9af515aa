"""Conversions between the trial runner's data and the sim node's messages, without a node:
candidate gaits (JointTrajectory <-> ``Gait``), a run's ``FootPressureSeries`` and
``RobotStateSeries``, stamps, and the /tf message template. Message types only (no rclpy node, no MuJoCo)."""
from __future__ import annotations

import array
import math
from typing import Optional

import numpy as np
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.msg import FootPressureSeries, RobotStateSeries

try:        # ROS 2's tf2_msgs, or the workspace's vendor/tf2_msgs (setup.sh builds it where missing)
    from tf2_msgs.msg import TFMessage
except ImportError:     # pragma: no cover - a workspace built without it: no /tf (the node logs it)
    TFMessage = None

from . import gait as gait_mod
from . import trial as trial_mod
from .sim_params import CONTROL_RATE_HZ
from .trajectories import arrays_to_trajectory, set_stamp, trajectory_to_arrays

def gait_to_trajectory(g: gait_mod.Gait) -> JointTrajectory:
    """A JointTrajectory with one point per row of ``g.positions`` (T, J) [rad] at ``g.times``."""
    return arrays_to_trajectory(g.joint_names, g.times, g.positions)


def trajectory_to_gait(msg: JointTrajectory, reference: gait_mod.Gait,
                       model: Optional[object] = None,
                       control_rate: float = CONTROL_RATE_HZ) -> gait_mod.Gait:
    """Convert a goal's JointTrajectory into a ``Gait`` and validate it; raise ``ValueError``
    naming the problem.

    ``reference`` (the initial gait) gives the cycle period [s]: a candidate is a variation of
    the initial gait on its time base (Eq. 3), so it must be a whole number of its cycles.
    Times are taken relative to the first point. With ``model`` the gait is checked against it
    (``trial.validate_gait``: names, NaN, sampling, length, joint limits).
    """
    names, t, positions = trajectory_to_arrays(msg)    # TrajectoryError (a ValueError) names the problem
    t = t - t[0]
    # time_from_start is quantised to ns: snap to the control grid when it is within 1 us, so
    # validate_gait's strict uniformity check judges the sampling, not the rounding.
    grid = np.arange(len(t)) / control_rate
    if np.all(np.abs(t - grid) < 1e-6):
        t = grid
    spc = reference.samples_per_cycle
    n_cycles = max(1, int(round(len(t) / spc)))
    g = gait_mod.Gait(joint_names=names, times=t, positions=positions,
                      cycle_period=spc / control_rate, n_cycles=n_cycles,
                      source="ExecuteGait goal")
    if model is not None:
        trial_mod.validate_gait(model, g, control_rate)
    return g


def run_duration(out: trial_mod.RunOutcome) -> float:
    """Simulated s from a run's start to its last executed control sample (0 if none ran)."""
    return float(out.torso_times[-1]) if len(out.torso_times) else 0.0


def outcome_to_series(out: trial_mod.RunOutcome, trial_id: str, repetition: int, runs_in_trial: int,
                      last_in_trial: bool, run_start: float, candidate_offset: float) -> FootPressureSeries:
    """The FootPressureSeries of one completed run (FootPressureSeries.msg).

    Args:
        out: the run's outcome; ``out.pressures`` (N, 4) [N] over exactly the executed
            candidate samples, ``out.pressure_times`` (N,) [s since the candidate start].
        run_start: the node's simulated time [s] at the run's start.
        candidate_offset: s from the run start to the first candidate sample (its stamp on
            /foot_pressure is run_start + candidate_offset).
    Returns:
        The message; header stamp = run_start + the run's simulated duration [s].
    """
    p = np.asarray(out.pressures, dtype=float).reshape(-1, 4)
    n = p.shape[0]
    duration = run_duration(out)
    msg = FootPressureSeries(trial_id=trial_id, repetition=int(repetition), runs_in_trial=int(runs_in_trial),
                             last_in_trial=bool(last_in_trial), fell=bool(out.fell),
                             fall_time=float(out.fall_time), fall_reason=str(out.fall_reason),
                             n_cycles=int(out.n_cycles))
    set_stamp(msg.header.stamp, run_start + duration)
    set_stamp(msg.run_start, run_start)
    # array.array from raw bytes: no per-element conversion or checks in the message setters
    msg.stamps = array.array("d", (candidate_offset + np.asarray(out.pressure_times, dtype=float)).tobytes())
    msg.phase = array.array("B", bytes([FootPressureSeries.PHASE_CANDIDATE]) * n)
    cols = np.ascontiguousarray(p.T)
    msg.left_front, msg.left_back, msg.right_front, msg.right_back = (
        array.array("d", cols[k].tobytes()) for k in range(4))
    return msg


def trial_close_series(trial_id: str, runs_completed: int, stamp: float) -> FootPressureSeries:
    """The message that closes a trial which ended early (cancel, error, shutdown): no samples,
    ``repetition = -1``, ``runs_in_trial`` = runs completed; ``stamp`` [s] sim time."""
    msg = FootPressureSeries(trial_id=trial_id, repetition=-1, runs_in_trial=int(runs_completed),
                             last_in_trial=True, fall_time=math.nan)
    set_stamp(msg.header.stamp, stamp)
    set_stamp(msg.run_start, stamp)
    return msg


def state_series(trial_id: str, repetition: int, run_start: float, duration: float, joint_names, every_js: int,
                 every_fp: int, index, times, phase, qpos, qvel, torque, pressures, every_tf: int = 0,
                 tf_frames=(), tf_transforms=None) -> RobotStateSeries:
    """The RobotStateSeries of one run (RobotStateSeries.msg): the samples the streams are
    decimated to, in one message.

    Args:
        run_start: the node's simulated time [s] at the run's start.
        duration: s from the run's start to its last executed sample (``run_duration``).
        joint_names: (J,) names of the columns of ``qpos`` / ``qvel`` / ``torque``.
        every_js, every_fp, every_tf: the /joint_states, /foot_pressure and /tf decimations (0 =
            that stream off).
        index: (N,) control sample indices within the run; times: (N,) [s since run_start];
        phase: (N,) FootPressure.PHASE_*; qpos, qvel, torque: (N, J) [rad, rad/s, N m];
        pressures: (N, 4) [N] LF, LB, RF, RB.
        tf_frames: (F,) ``(parent, child)`` frame pairs; tf_transforms: (M, F, 7) x y z qx qy qz qw
            of the M samples with ``index % every_tf == 0``.
    Returns:
        The message; header stamp = run_start + duration (as the run's FootPressureSeries).
    """
    msg = RobotStateSeries(trial_id=trial_id, repetition=int(repetition), name=list(joint_names),
                           joint_states_every=int(every_js), foot_pressure_every=int(every_fp),
                           tf_every=int(every_tf), tf_parent=[p for p, _ in tf_frames],
                           tf_child=[c for _, c in tf_frames])
    set_stamp(msg.header.stamp, run_start + duration)
    set_stamp(msg.run_start, run_start)

    # array.array from raw bytes: no per-element conversion or checks in the message setters
    def col(values, code: str, dtype) -> array.array:
        return array.array(code, np.ascontiguousarray(values, dtype=dtype).tobytes())
    msg.index = col(index, "I", np.uint32)
    msg.stamps = col(times, "d", float)
    msg.phase = col(phase, "B", np.uint8)
    msg.position, msg.velocity, msg.effort = (col(v, "d", float) for v in (qpos, qvel, torque))
    p = np.asarray(pressures, dtype=float).reshape(-1, 4)
    msg.left_front, msg.left_back, msg.right_front, msg.right_back = (col(p[:, k], "d", float) for k in range(4))
    if tf_transforms is not None:
        msg.tf_transforms = col(tf_transforms, "d", float)
    return msg


class TfTemplate:
    """The serialized ``tf2_msgs/TFMessage`` of a robot's poses, rewritten in place per publish.

    A TFMessage holds one TransformStamped per link (28 for the HOAP-2): building and
    converting 28 Python sub-messages costs several hundred microseconds per message, so the
    message is serialized once (rclpy's serializer, CDR) with distinct sentinel values and only
    the bytes of the stamps and of the 7 numbers per transform are overwritten afterwards (one
    numpy assignment each); ``publish`` hands the bytes to rclpy's raw publish. The layout is
    found, not assumed: every sentinel must occur exactly once in the template.
    """

    def __init__(self, frames) -> None:
        import struct

        from geometry_msgs.msg import TransformStamped
        from rclpy.serialization import serialize_message
        msg = TFMessage()
        n = len(frames)
        for k, (parent, child) in enumerate(frames):
            ts = TransformStamped()
            ts.header.frame_id, ts.child_frame_id = parent, child
            ts.header.stamp.sec, ts.header.stamp.nanosec = 1_000_000 + k, 2_000_000 + k
            t, r = ts.transform.translation, ts.transform.rotation
            t.x, t.y, t.z, r.x, r.y, r.z, r.w = (float(1000 + 7 * k + f) for f in range(7))
            msg.transforms.append(ts)
        self.buffer = bytearray(serialize_message(msg))
        raw = bytes(self.buffer)
        if raw[:2] != b"\x00\x01":
            raise RuntimeError(f"unexpected CDR encapsulation {raw[:4]!r} (expected little-endian CDR)")

        def find(pattern: bytes) -> int:
            at = raw.find(pattern)
            if at < 0 or raw.find(pattern, at + 1) >= 0:
                raise RuntimeError("TFMessage template: sentinel not found exactly once")
            return at

        values = np.empty((n, 7), dtype=np.int64)
        stamps = np.empty(n, dtype=np.int64)
        for k in range(n):
            stamps[k] = find(struct.pack("<iI", 1_000_000 + k, 2_000_000 + k))
            for f in range(7):
                values[k, f] = find(struct.pack("<d", float(1000 + 7 * k + f)))
        self.n = n
        self._u8 = np.frombuffer(self.buffer, dtype=np.uint8)
        # byte indices: (n * 7 * 8) for the values, (n, 8) for the stamps (one stamp broadcast)
        self._value_idx = (values[:, :, None] + np.arange(8)).reshape(-1)
        self._stamp_idx = stamps[:, None] + np.arange(8)
        self._stamp = np.zeros(2, dtype="<u4")
        self._stamp_u8 = self._stamp.view(np.uint8)

    def fill(self, transforms: np.ndarray, stamp_s: float) -> bytes:
        """The serialized message: ``transforms`` (n, 7) [x y z qx qy qz qw] per frame, every
        header stamped ``stamp_s`` [s]."""
        ns = int(round(stamp_s * 1e9))
        self._stamp[0], self._stamp[1] = ns // 1_000_000_000, ns % 1_000_000_000
        self._u8[self._stamp_idx] = self._stamp_u8
        self._u8[self._value_idx] = np.ascontiguousarray(transforms, dtype="<f8").reshape(-1).view(np.uint8)
        return bytes(self.buffer)

    def fill_rows(self, transforms: np.ndarray, stamps_ns: np.ndarray) -> list[bytes]:
        """Many serialized messages at once (the run recorder's /tf from a RobotStateSeries):
        ``transforms`` (M, n, 7) as in :meth:`fill`, message m's headers stamped ``stamps_ns[m]``
        [int ns]."""
        m = len(stamps_ns)
        rows = np.tile(self._u8, (m, 1))
        ns = np.asarray(stamps_ns, dtype=np.int64)
        stamp = np.empty((m, 2), dtype="<u4")
        stamp[:, 0], stamp[:, 1] = ns // 1_000_000_000, ns % 1_000_000_000
        rows[:, self._stamp_idx.reshape(-1)] = np.tile(stamp.view(np.uint8), (1, self.n))
        rows[:, self._value_idx] = np.ascontiguousarray(transforms, dtype="<f8").reshape(m, -1).view(np.uint8)
        return [r.tobytes() for r in rows]
