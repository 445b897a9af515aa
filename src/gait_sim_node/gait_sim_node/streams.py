"""The sim node's per-sample streams of one trial (``joint_states``, ``foot_pressure``, poses on
/tf), their per-run batch (``robot_state_series``) and the real-time pacing: the trial runner's
``on_sample`` callback. Publishes through the node's publishers; builds no node of its own.

rclpy's cost is per message (building it, converting it to C, serialising it into the DDS
writer's history), and it is paid whether or not anyone reads. So each run's stream samples go
out as ONE ``RobotStateSeries`` (what the run recorder bags), and a live stream is published
only while it has a subscriber (a viewer), which is checked every ``LIVE_CHECK_EVERY`` samples.
"""
from __future__ import annotations

import array
import math
import time

import numpy as np
from sensor_msgs.msg import JointState

from gait_interfaces.msg import FootPressure

from . import trial as trial_mod
from .sim_messages import run_duration, state_series
from .sim_params import on_grid
from .trajectories import set_stamp

#: Control samples between two checks whether a live stream has a subscriber: one fall-check
#: block (0.25 s simulated), so a viewer that subscribes mid-run gets samples from the next block.
LIVE_CHECK_EVERY = trial_mod.TrialRunner.FALL_CHECK_EVERY


class StreamPublisher:
    """The per-sample streams of one trial, for viewers and bags: every ``every_js``-th control
    sample on ``joint_states`` and every ``every_fp``-th on ``foot_pressure`` (0 = off) while
    the stream has a subscriber, the same samples batched per run (``run_series``), and the
    real-time pacing. No verdict depends on them (the monitor reads the series).

    Message objects are reused: the JointState's three arrays are the message's own
    ``array.array`` buffers, written through numpy views, so a publish converts nothing.

    ``node``: the sim node, whose ``_js_pub`` / ``_fp_pub`` / ``_tf_pub`` publishers and
    ``publish_poses`` are used (not imported here: the node module imports this one).
    """

    def __init__(self, node, joint_names) -> None:
        self.node = node
        n = len(joint_names)
        self.js = JointState()
        self.js.name = list(joint_names)
        self.js.position, self.js.velocity, self.js.effort = (array.array("d", bytes(8 * n)) for _ in range(3))
        # the setters may copy: take the message's own buffers
        self._pos_np = np.frombuffer(self.js.position, dtype=float)
        self._vel_np = np.frombuffer(self.js.velocity, dtype=float)
        self._eff_np = np.frombuffer(self.js.effort, dtype=float)
        self.fp = FootPressure()
        self.every_fp = 0
        self.every_js = 0
        self.every_tf = 0
        self.rtf = 0.0
        self.base_time = 0.0          # node sim clock [s] at the start of the current run
        self.last_time = 0.0          # run time [s] of the last sample seen in the current run
        self.wall0 = 0.0              # wall clock [s] at the trial start (pacing)
        self.sim0 = 0.0               # node sim clock [s] at the trial start (pacing)
        self.live_js = self.live_fp = self.live_tf = False   # the stream has a subscriber
        self._next_check = 0          # sample index of the next subscriber check
        self._joint_names = tuple(joint_names)

    @property
    def wants_samples(self) -> bool:
        """Whether the runner must call ``on_sample`` in the current run: a stream has a
        subscriber (checked at ``start_run``), or runs are paced."""
        return bool(self.live_js or self.live_fp or self.live_tf or self.rtf > 0.0)

    @property
    def sample_every(self) -> int:
        """The runner's ``sample_every``: the gcd of the streams' decimations (every sample a
        stream publishes is on its grid; 25 Hz streams at 100 Hz control: 4). Pacing alone
        (``rtf`` > 0, no stream) keeps a call per control sample."""
        ks = [k for k in (self.every_fp, self.every_js, self.every_tf) if k > 0]
        return math.gcd(*ks) if ks else 1

    def start_trial(self, trial_id: str, every_fp: int, every_js: int, rtf: float, sim_clock: float,
                    every_tf: int = 0) -> None:
        """``every_fp`` / ``every_js`` / ``every_tf``: publish foot_pressure / joint_states / the
        poses on /tf every k-th control sample (0 = not at all); ``rtf``: simulated s per wall s
        (0 = unpaced); ``sim_clock``: node sim time [s]."""
        self.every_fp, self.every_js = max(0, int(every_fp)), max(0, int(every_js))
        self.every_tf = max(0, int(every_tf)) if getattr(self.node, "_tf_pub", None) is not None else 0
        self.rtf = float(rtf)
        self.fp.trial_id = trial_id
        self.sim0 = sim_clock
        self.wall0 = time.perf_counter()

    @property
    def batching(self) -> bool:
        """Whether the runs' stream samples are batched into a RobotStateSeries (a stream is on)."""
        return bool(self.every_fp or self.every_js or self.every_tf)

    def start_run(self, k: int, sim_clock: float) -> None:
        self.fp.repetition = k
        self.base_time = sim_clock
        self.last_time = 0.0
        self._check_live()
        self._next_check = LIVE_CHECK_EVERY

    def _check_live(self) -> None:
        node = self.node
        self.live_js = bool(self.every_js) and node._js_pub.get_subscription_count() > 0
        self.live_fp = bool(self.every_fp) and node._fp_pub.get_subscription_count() > 0
        self.live_tf = bool(self.every_tf) and node._tf_pub.get_subscription_count() > 0

    def run_series(self, out: trial_mod.RunOutcome):
        """The RobotStateSeries of the run ``out`` (run with ``capture=True`` and this object's
        ``sample_every``); None when no stream is on. Every sample any stream is decimated to;
        header stamp = the run's last sample (as the run's FootPressureSeries)."""
        if not self.batching:
            return None
        c = out.captured
        if c is None:
            raise ValueError("run_series needs a run executed with capture=True")
        tf = on_grid(c.index, self.every_tf)
        rows = on_grid(c.index, self.every_js) | on_grid(c.index, self.every_fp) | tf
        index = c.index[rows]
        frames = self.node.frames.frames if self.every_tf else ()
        poses = None
        if frames:
            transforms = self.node.frames.transforms
            poses = np.array([transforms(b, q) for b, q in zip(c.base[tf], c.qpos[tf])]).reshape(-1, len(frames), 7)
        return state_series(self.fp.trial_id, self.fp.repetition, self.base_time, run_duration(out),
                            self._joint_names, self.every_js, self.every_fp, index, c.times[rows], c.phase[rows],
                            c.qpos[rows], c.qvel[rows], c.torque[rows], c.pressures[rows],
                            self.every_tf, frames, poses)

    def run_clock(self) -> float:
        """Node sim time [s] of the last sample seen in the current run."""
        return self.base_time + self.last_time

    def on_sample(self, s: trial_mod.Sample) -> None:
        """TrialRunner callback (every ``sample_every``-th control sample and the run's last):
        publish the decimated streams (control sample index i = 0, k, 2k, ... of the run), pace."""
        i = s.index
        self.last_time = s.time
        t = self.base_time + s.time
        if i >= self._next_check:
            self._check_live()
            self._next_check = i + LIVE_CHECK_EVERY
        on_js = self.live_js and not i % self.every_js
        on_fp = self.live_fp and not i % self.every_fp
        if on_js:
            js = self.js
            set_stamp(js.header.stamp, t)
            self._pos_np[:] = s.qpos
            self._vel_np[:] = s.qvel
            self._eff_np[:] = s.torque
            self.node._js_pub.publish(js)
        if on_fp:
            fp = self.fp
            set_stamp(fp.header.stamp, t)
            fp.phase = int(s.phase)
            p = s.pressures
            fp.left_front, fp.left_back, fp.right_front, fp.right_back = (
                float(p[0]), float(p[1]), float(p[2]), float(p[3]))
            self.node._fp_pub.publish(fp)
        if self.live_tf and not i % self.every_tf and s.base is not None:
            self.node.publish_poses(s.base, s.qpos, t)
        if self.rtf > 0.0:
            # pace: wall time since the trial start must reach simulated time / rtf
            ahead = (t - self.sim0) / self.rtf - (time.perf_counter() - self.wall0)
            if ahead > 0.0:
                time.sleep(ahead)
