"""The simulator node ``gait_sim`` (``ros2 run gait_sim_node sim``): one MuJoCo HOAP-2 worker.

Namespace it to make a pool of workers (``--ros-args -r __ns:=/sim1``); every name below except
``/robot_gait`` is relative, so worker ``/sim1`` serves ``/sim1/execute_gait`` and publishes
``/sim1/joint_states`` and ``/sim1/foot_pressure``. Several ``SimNode`` objects may live in one
process (each owns its own ``MjModel``/``MjData``/``TrialRunner``; there is no module state).

Interface
---------
``execute_gait`` (gait_interfaces/ExecuteGait, action server)
    Goal: ``trial_id`` (non-empty), ``gait`` (JointTrajectory: HOAP-2 joint names, radians, one point per
    control sample at 100 Hz, a whole number of the initial gait's cycles; the first point's
    ``time_from_start`` is taken as t = 0), ``repetitions`` (0 = parameter ``repetitions_default``),
    ``seed``/``use_seed``. The goal callback REJECTS (reason logged, node stays up) unknown or
    duplicate joint names, points whose ``positions`` length differs from ``joint_names``, NaN/inf,
    wrong sampling, a length that is not whole cycles, and out-of-limit angles
    (``trial.validate_gait`` names the problem). Joints the gait lacks follow the initial gait.
    Execution: run k (0-based) is one ``TrialRunner.run(candidate, repetitions=1, seed=s_k)``
    with ``s_k = goal.seed + k`` (mod 2**32) if ``use_seed``, else the next seed of the node's
    own sequence (``SeedSequence([seed, n])`` for the node's n-th run; deterministic per node).
    Feedback after every run; cancellable between runs and within a run (the runner polls every
    10 control samples). Trials of one node run one at a time (later goals wait in turn).
``joint_states`` (sensor_msgs/JointState, sensor-data QoS) — only while a trial runs
    All 25 HOAP-2 joints (``model.ALL_JOINTS`` order), position [rad], velocity [rad/s],
    effort = actuator force [N·m]; stamp = the node's simulated time [s].
``foot_pressure`` (gait_interfaces/FootPressure) — only while a trial runs
    Published RELIABLE, KEEP_LAST depth 2000: the stability verdicts depend on every sample,
    and a reliable writer still serves best-effort (sensor-data) subscribers, so either kind of
    subscriber works. Per published control sample: ``trial_id``, ``repetition`` (= k),
    ``phase`` (the runner's phase), the four sole forces [N] (LF, LB, RF, RB).
    Boundaries (FootPressure.msg semantics):
      * after every COMPLETED run k, one extra sample with ``run_end = true``, ``fell`` = that
        run fell, ``repetition = k``, carrying the run's last control sample (phase, forces,
        stamp) — so it is the last sample of run k;
      * after the last run, one sample with ``phase = PHASE_IDLE``, ``run_end = true``,
        ``repetition`` = number of runs executed: it closes the trial.
      A run interrupted by a cancel (or node shutdown) has no outcome: it gets no ``run_end``
      and is not counted in the closing sample's ``repetition``; the trial is still closed.
``/robot_gait`` (trajectory_msgs/JointTrajectory, ABSOLUTE name, transient-local, reliable,
    depth 1) — published once at start-up: the initial gait's five cycles over the 21 walking
    joints, one point per control sample, ``time_from_start`` from 0. Every worker publishes the
    same gait there (same parameters), so a late subscriber gets it from any of them.

Time stamps: the node keeps its own simulated clock [s], starting at 0 and advancing by each
run's simulated duration, so stamps increase monotonically over runs and trials (our choice;
MuJoCo's ``data.time`` restarts at 0 every run). No ``/clock`` is published (several workers
would fight over it).

Parameters (see ``_declare_parameters``; read-only ones are fixed at start-up, the others may be
changed at run time and take effect at the next trial; bad values are rejected with a reason):
``model``, ``initial_gait``, ``cpg.<field>`` (one per ``gait.CPGParams`` field), ``noise``,
``seed``, ``publish_rate``, ``joint_states_rate`` (our addition, 0 = publish_rate),
``real_time_factor``, ``repetitions_default``.

Threading: the action's execute callback blocks while it simulates, so spin the node with a
MultiThreadedExecutor; the action server is in a ReentrantCallbackGroup so goal and cancel
requests are served by other executor threads meanwhile (each busy worker holds one executor
thread: give the executor at least workers + 2 threads).
"""
from __future__ import annotations

import array
import dataclasses
import math
import pathlib
import threading
import time
from typing import Optional

import numpy as np
import rclpy
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import (DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy,
                       qos_profile_sensor_data)
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gait_interfaces.action import ExecuteGait
from gait_interfaces.msg import FootPressure

from . import gait as gait_mod
from . import model as model_mod
from . import trial as trial_mod
from .trial import scaled_noise  # noqa: F401  (part of this module's API; tested here)

#: Control rate of the trial runner and of every gait [Hz] (docs/API.md default).
CONTROL_RATE_HZ = 100.0
#: Cycles of the initial gait published on /robot_gait (the method's five-cycle sequences).
INITIAL_CYCLES = 5
#: Upper bound on a goal's repetitions (guards against a typo keeping a worker busy for hours).
MAX_REPETITIONS = 1000

#: /foot_pressure: reliable so no verdict-relevant sample is dropped by the writer; depth 2000
#: holds more than one run (~1500 samples at 100 Hz) should a reader fall behind.
FOOT_PRESSURE_QOS = QoSProfile(depth=2000, reliability=ReliabilityPolicy.RELIABLE,
                               history=HistoryPolicy.KEEP_LAST)
#: /robot_gait: latched for late subscribers.
ROBOT_GAIT_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                            durability=DurabilityPolicy.TRANSIENT_LOCAL,
                            history=HistoryPolicy.KEEP_LAST)

_DYNAMIC_PARAMS = ("noise", "seed", "publish_rate", "joint_states_rate", "real_time_factor",
                   "repetitions_default")


# ------------------------------------------------------------------------------------------
# helpers without node state (unit-testable)
# ------------------------------------------------------------------------------------------

def gait_to_trajectory(g: gait_mod.Gait) -> JointTrajectory:
    """A JointTrajectory with one point per row of ``g.positions`` (T, J) [rad] at ``g.times``."""
    msg = JointTrajectory(joint_names=list(g.joint_names))
    ns = np.round(np.asarray(g.times, dtype=float) * 1e9).astype(np.int64)
    msg.points = [JointTrajectoryPoint(positions=row.tolist(),
                                       time_from_start=Duration(sec=int(t // 1_000_000_000),
                                                                nanosec=int(t % 1_000_000_000)))
                  for row, t in zip(np.asarray(g.positions, dtype=float), ns)]
    return msg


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
    names = list(msg.joint_names)
    if not names:
        raise ValueError("gait has no joint names")
    if len(msg.points) == 0:
        raise ValueError("gait has no points")
    J = len(names)
    bad = [k for k, p in enumerate(msg.points) if len(p.positions) != J]
    if bad:
        k = bad[0]
        raise ValueError(f"wrong length: point {k} has {len(msg.points[k].positions)} positions "
                         f"for {J} joint names ({len(bad)} such point(s))")
    positions = np.array([p.positions for p in msg.points], dtype=float).reshape(len(msg.points), J)
    t = np.array([p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points])
    t = t - t[0]
    # time_from_start is quantised to ns: snap to the control grid when it is within 1 us, so
    # validate_gait's strict uniformity check judges the sampling, not the rounding.
    grid = np.arange(len(t)) / control_rate
    if np.all(np.abs(t - grid) < 1e-6):
        t = grid
    spc = reference.samples_per_cycle
    n_cycles = max(1, int(round(len(t) / spc)))
    g = gait_mod.Gait(joint_names=tuple(names), times=t, positions=positions,
                      cycle_period=spc / control_rate, n_cycles=n_cycles,
                      source="ExecuteGait goal")
    if model is not None:
        trial_mod.validate_gait(model, g, control_rate)
    return g


def validate_parameter(name: str, value) -> Optional[str]:
    """Reason why ``value`` is not acceptable for parameter ``name``, or None if it is fine."""
    if name == "noise":
        if not (isinstance(value, float) and math.isfinite(value) and value >= 0.0):
            return f"noise must be a finite scale >= 0 (1 = the trial runner's default noise), got {value!r}"
    elif name == "seed":
        if not (isinstance(value, int) and 0 <= value < 2 ** 63):
            return f"seed must be an integer >= 0, got {value!r}"
    elif name == "publish_rate":
        if not (isinstance(value, float) and math.isfinite(value) and 0.0 < value <= CONTROL_RATE_HZ):
            return (f"publish_rate must be in (0, {CONTROL_RATE_HZ:g}] Hz of simulated time "
                    f"(the control rate), got {value!r}")
    elif name == "joint_states_rate":
        if not (isinstance(value, float) and math.isfinite(value) and 0.0 <= value <= CONTROL_RATE_HZ):
            return (f"joint_states_rate must be in [0, {CONTROL_RATE_HZ:g}] Hz of simulated time "
                    f"(0 = publish_rate), got {value!r}")
    elif name == "real_time_factor":
        if not (isinstance(value, float) and math.isfinite(value) and value >= 0.0):
            return f"real_time_factor must be >= 0 (0 = as fast as possible, 1 = real time), got {value!r}"
    elif name == "repetitions_default":
        if not (isinstance(value, int) and 1 <= value <= MAX_REPETITIONS):
            return f"repetitions_default must be an integer in [1, {MAX_REPETITIONS}], got {value!r}"
    elif name == "model":
        p = pathlib.Path(str(value)).expanduser()
        if not p.is_file():
            return f"model: no such MJCF file: {value!r}"
    elif name == "initial_gait":
        if value != "cpg" and not pathlib.Path(str(value)).expanduser().is_file():
            return f"initial_gait must be 'cpg' or the path of a HOAP-2 CSV motion file, got {value!r} (no such file)"
    elif name.startswith("cpg."):
        if not (isinstance(value, float) and math.isfinite(value)):
            return f"{name} must be a finite number, got {value!r}"
        field = name[4:]
        if field == "cycle_period" and not value >= 0.2:
            return f"cpg.cycle_period must be >= 0.2 s, got {value}"
        if field == "hip_height" and not 0.0 < value < gait_mod.THIGH + gait_mod.SHANK:
            return (f"cpg.hip_height must be in (0, {gait_mod.THIGH + gait_mod.SHANK:.3f}) m "
                    f"(the leg length), got {value}")
        if field in ("step_length", "lateral_sway", "step_height", "sway_shape") and value < 0:
            return f"{name} must be >= 0, got {value}"
        if field == "double_support" and not 0.0 <= value < 0.5:
            return f"cpg.double_support must be in [0, 0.5), got {value}"
    return None


def _run_seed(base: int, n: int) -> int:
    """Seed (uint32) of a node's n-th run in its own sequence: decorrelated over n and base."""
    return int(np.random.SeedSequence([int(base), int(n)]).generate_state(1)[0])


# ------------------------------------------------------------------------------------------
# the node
# ------------------------------------------------------------------------------------------

class _CdrTemplate:
    """A message serialized once (CDR bytes) with writable numpy views on chosen fields, so a
    per-sample publish is: write a few numbers into the buffer, ``publish(bytes(buffer))``.

    ``fields`` maps a name to (sentinel values (n,), numpy dtype) already set in ``msg``: the
    sentinel bytes are searched in the serialization to find each field's offset. The template
    verifies itself by deserializing a patched copy; ``ValueError`` if the layout is not as
    expected (the caller then publishes message objects instead).
    """

    def __init__(self, msg, fields: dict):
        from rclpy.serialization import serialize_message
        self.msg_type = type(msg)
        self.buf = bytearray(serialize_message(msg))
        self.views = {}
        self.offsets = {}
        for name, (values, dtype) in fields.items():
            raw = np.asarray(values, dtype=dtype).tobytes()
            off = self.buf.find(raw)
            if off < 0 or self.buf.find(raw, off + 1) >= 0:
                raise ValueError(f"cannot locate field {name} in the serialized message")
            self.offsets[name] = off
            self.views[name] = np.frombuffer(self.buf, dtype=dtype, count=len(values), offset=off)

    def stamp_view(self) -> np.ndarray:
        """(2,) uint32 view on [sec, nanosec] (adjacent in CDR; sec >= 0 for sim time)."""
        off = self.offsets["sec"]
        if self.offsets["nanosec"] != off + 4:
            raise ValueError("stamp fields are not adjacent")
        return np.frombuffer(self.buf, dtype="<u4", count=2, offset=off)

    def payload(self) -> bytes:
        return bytes(self.buf)

    def decode(self):
        from rclpy.serialization import deserialize_message
        return deserialize_message(self.payload(), self.msg_type)


def _sentinels(n: int, k: int) -> np.ndarray:
    """n distinct float64 sentinel values (k-th family), unlikely to occur in a message."""
    return 1.0e200 * (k + 1) + 1.0e185 * np.arange(1, n + 1)


class _Publisher:
    """Per-sample publishing of one trial, built to cost the simulation as little as possible.

    The per-sample JointState and FootPressure are serialized ONCE into CDR templates (the
    FootPressure per trial, as its trial_id fixes the layout); a sample only writes the stamp,
    the 3 x 25 joint values, phase and forces into the bytes and publishes them raw — no message
    object conversion (~80 us per publish otherwise). If the template cannot be verified on this
    RMW, message objects with reused array buffers are published instead.
    """

    def __init__(self, node: "SimNode", joint_names):
        self.node = node
        self.names = list(joint_names)
        n = len(self.names)
        self.js_tpl = None
        try:
            self.js_tpl = self._joint_state_template(n)
        except (ValueError, AssertionError) as exc:
            node.get_logger().warn(f"publishing JointState objects (no CDR template: {exc})")
        # fallback / marker messages
        self.js = JointState()
        self.js.name = list(self.names)
        self.js.position, self.js.velocity, self.js.effort = (array.array("d", bytes(8 * n)) for _ in range(3))
        # the setters may copy (they do when field checks are off): take the message's own buffers
        self._pos_np = np.frombuffer(self.js.position, dtype=float)
        self._vel_np = np.frombuffer(self.js.velocity, dtype=float)
        self._eff_np = np.frombuffer(self.js.effort, dtype=float)
        self.fp = FootPressure()
        self.fp_tpl = None
        self._fp_views = None
        self._js_views = None
        if self.js_tpl is not None:
            v = self.js_tpl.views
            self._js_views = (self.js_tpl.stamp_view(), v["position"], v["velocity"], v["effort"])
        self._js_publish = node._js_pub.publish
        self._fp_publish = node._fp_pub.publish
        # per trial / per run state
        self.every = 1
        self.every_js = 1
        self.trial_id = ""
        self.repetition = 0
        self.base_time = 0.0          # node sim clock [s] at the start of the current run
        self.last = None              # last Sample of the current run (for the run_end marker)
        self.count = 0                # samples seen in the current run
        self.rtf = 0.0
        self.wall0 = 0.0              # wall clock [s] at the trial start (pacing)
        self.sim0 = 0.0               # node sim clock [s] at the trial start (pacing)

    # -------------------------------------------------------------- templates
    def _joint_state_template(self, n: int) -> _CdrTemplate:
        m = JointState()
        m.name = list(self.names)
        m.header.stamp.sec, m.header.stamp.nanosec = 0x1A2B3C4D, 0x2B3C4D5E
        pos, vel, eff = _sentinels(n, 0), _sentinels(n, 1), _sentinels(n, 2)
        m.position, m.velocity, m.effort = pos.tolist(), vel.tolist(), eff.tolist()
        tpl = _CdrTemplate(m, {"sec": ([0x1A2B3C4D], "<i4"), "nanosec": ([0x2B3C4D5E], "<u4"),
                               "position": (pos, "<f8"), "velocity": (vel, "<f8"), "effort": (eff, "<f8")})
        # self-test: patch and decode
        q = np.linspace(-1.0, 1.0, n)
        tpl.views["position"][:] = q
        tpl.views["velocity"][:] = 2 * q
        tpl.views["effort"][:] = 3 * q
        tpl.views["sec"][0], tpl.views["nanosec"][0] = 12, 345
        back = tpl.decode()
        assert list(back.name) == self.names and back.header.stamp.sec == 12 and back.header.stamp.nanosec == 345
        assert np.array_equal(back.position, q) and np.array_equal(back.effort, 3 * q)
        return tpl

    def _foot_pressure_template(self, trial_id: str) -> _CdrTemplate:
        m = FootPressure(trial_id=trial_id, repetition=0x3C4D5E6F, phase=0, run_end=False, fell=False)
        m.header.stamp.sec, m.header.stamp.nanosec = 0x1A2B3C4D, 0x2B3C4D5E
        f = _sentinels(4, 3)
        m.left_front, m.left_back, m.right_front, m.right_back = (float(x) for x in f)
        tpl = _CdrTemplate(m, {"sec": ([0x1A2B3C4D], "<i4"), "nanosec": ([0x2B3C4D5E], "<u4"),
                               "repetition": ([0x3C4D5E6F], "<u4"), "forces": (f, "<f8")})
        # phase is the uint8 right after repetition (CDR: no padding before a 1-byte field)
        tpl.views["phase"] = np.frombuffer(tpl.buf, dtype=np.uint8, count=1,
                                           offset=tpl.offsets["repetition"] + 4)
        tpl.views["phase"][0] = 2
        tpl.views["repetition"][0] = 7
        tpl.views["forces"][:] = [1.0, 2.0, 3.0, 4.0]
        tpl.views["sec"][0], tpl.views["nanosec"][0] = 5, 6
        back = tpl.decode()
        assert (back.trial_id == trial_id and back.phase == 2 and back.repetition == 7 and not back.run_end
                and not back.fell and back.header.stamp.sec == 5 and back.header.stamp.nanosec == 6
                and [back.left_front, back.left_back, back.right_front, back.right_back] == [1.0, 2.0, 3.0, 4.0])
        return tpl

    # -------------------------------------------------------------- publishing
    def _stamp(self, header, t: float) -> None:
        ns = int(round(t * 1e9))
        header.stamp.sec = ns // 1_000_000_000
        header.stamp.nanosec = ns % 1_000_000_000

    def on_sample(self, s: trial_mod.Sample) -> None:
        """TrialRunner callback, every control sample: publish every ``every``-th one."""
        self.last = s
        i = self.count
        self.count = i + 1
        pub_fp = not i % self.every
        pub_js = not i % self.every_js
        if not (pub_fp or pub_js):
            return
        t = self.base_time + s.time
        ns = int(round(t * 1e9))
        stamp = (ns // 1_000_000_000, ns % 1_000_000_000)
        jv = self._js_views
        if not pub_js:
            pass
        elif jv is not None:
            st, pos, vel, eff = jv
            st[:] = stamp
            pos[:] = s.qpos
            vel[:] = s.qvel
            eff[:] = s.torque
            self._js_publish(bytes(self.js_tpl.buf))
        else:
            js = self.js
            js.header.stamp.sec, js.header.stamp.nanosec = stamp
            self._pos_np[:] = s.qpos
            self._vel_np[:] = s.qvel
            self._eff_np[:] = s.torque
            self._js_publish(js)
        fv = self._fp_views
        if not pub_fp:
            pass
        elif fv is not None:
            st, phase, forces = fv
            st[:] = stamp
            phase[0] = s.phase
            forces[:] = s.pressures
            self._fp_publish(bytes(self.fp_tpl.buf))
        else:
            fp = self.fp
            fp.header.stamp.sec, fp.header.stamp.nanosec = stamp
            fp.phase = int(s.phase)
            p = s.pressures
            fp.left_front, fp.left_back, fp.right_front, fp.right_back = (
                float(p[0]), float(p[1]), float(p[2]), float(p[3]))
            self._fp_publish(fp)
        if self.rtf > 0.0:
            # pace: wall time since the trial start must reach simulated time / rtf
            ahead = (t - self.sim0) / self.rtf - (time.perf_counter() - self.wall0)
            if ahead > 0.0:
                time.sleep(ahead)

    def start_trial(self, trial_id: str, every: int, rtf: float, sim_clock: float,
                    every_js: Optional[int] = None) -> None:
        """``every``/``every_js``: publish foot_pressure / joint_states every k-th control sample."""
        self.trial_id = trial_id
        self.every = max(1, int(every))
        self.every_js = self.every if every_js is None else max(1, int(every_js))
        self.rtf = float(rtf)
        self.fp.trial_id = trial_id
        self.fp.run_end = False
        self.fp.fell = False
        try:
            self.fp_tpl = self._foot_pressure_template(trial_id)
            self._fp_views = (self.fp_tpl.stamp_view(), self.fp_tpl.views["phase"], self.fp_tpl.views["forces"])
        except (ValueError, AssertionError) as exc:
            self.fp_tpl = self._fp_views = None
            self.node.get_logger().warn(f"publishing FootPressure objects (no CDR template: {exc})")
        self.sim0 = sim_clock
        self.wall0 = time.perf_counter()

    def start_run(self, k: int, sim_clock: float) -> None:
        self.repetition = k
        self.fp.repetition = k
        if self.fp_tpl is not None:
            self.fp_tpl.views["repetition"][0] = k
        self.base_time = sim_clock
        self.last = None
        self.count = 0

    def end_run(self, fell: bool) -> float:
        """Publish run k's ``run_end`` marker; return the node sim clock after the run [s]."""
        s = self.last
        t = self.base_time + (s.time if s is not None else 0.0)
        self._marker(t, phase=int(s.phase) if s is not None else trial_mod.PHASE_IDLE,
                     repetition=self.repetition, fell=fell,
                     pressures=s.pressures if s is not None else np.zeros(4))
        return t

    def abandon_run(self) -> float:
        """A run interrupted before its end: no marker; return the sim clock reached [s]."""
        s = self.last
        return self.base_time + (s.time if s is not None else 0.0)

    def close_trial(self, runs: int, t: float) -> None:
        """Publish the trial-closing sample (PHASE_IDLE, run_end, repetition = runs)."""
        p = self.last.pressures if self.last is not None else np.zeros(4)
        self._marker(t, phase=trial_mod.PHASE_IDLE, repetition=runs, fell=False, pressures=p)

    def _marker(self, t, phase, repetition, fell, pressures) -> None:
        m = FootPressure(trial_id=self.trial_id, repetition=int(repetition), phase=int(phase),
                         run_end=True, fell=bool(fell),
                         left_front=float(pressures[0]), left_back=float(pressures[1]),
                         right_front=float(pressures[2]), right_back=float(pressures[3]))
        self._stamp(m.header, t)
        self.node._fp_pub.publish(m)


class SimNode(Node):
    """The ``gait_sim`` node: a HOAP-2 MuJoCo worker serving ``execute_gait`` (see module doc).

    ``kwargs`` go to ``rclpy.node.Node`` (``namespace=``, ``parameter_overrides=``,
    ``context=``, ...). Raises ``ValueError`` naming the parameter when a parameter is invalid.
    """

    def __init__(self, **kwargs):
        super().__init__("gait_sim", **kwargs)
        self._declare_parameters()
        self._check_initial_parameters()
        p = self._param
        # --- model, initial gait, trial runner (all per node: a pool lives in one process)
        model_path = str(pathlib.Path(p("model")).expanduser())
        try:
            self.model = model_mod.load_model(model_path)
        except Exception as exc:  # mujoco raises ValueError with the XML error text
            raise ValueError(f"model: cannot load {model_path}: {exc}") from exc
        try:
            model_mod.joint_ids(self.model, model_mod.ALL_JOINTS)
        except ValueError as exc:
            raise ValueError(f"model {model_path} is not a HOAP-2 model: {exc}") from exc
        self.initial_gait = self._make_initial_gait()
        try:
            trial_mod.validate_gait(self.model, self.initial_gait, CONTROL_RATE_HZ)
        except ValueError as exc:
            raise ValueError(f"initial_gait {p('initial_gait')!r} does not fit the model: {exc}") from exc
        self._noise_scale = float(p("noise"))
        self.runner = trial_mod.TrialRunner(model=self.model, initial_gait=self.initial_gait,
                                            noise=scaled_noise(self._noise_scale),
                                            control_rate=CONTROL_RATE_HZ,
                                            timing=trial_mod.TrialTiming.for_gait(self.initial_gait))
        self._seed_base = int(p("seed"))
        self._seed_count = 0            # runs drawn from the node's own seed sequence
        self._sim_clock = 0.0           # the node's simulated time [s] (stamps)
        self._trial_lock = threading.Lock()
        self.last_rejection = ""        # reason of the last rejected goal (also logged)
        self._stop = threading.Event()

        # --- topics (relative names, except the shared /robot_gait)
        self._js_pub = self.create_publisher(JointState, "joint_states", qos_profile_sensor_data)
        self._fp_pub = self.create_publisher(FootPressure, "foot_pressure", FOOT_PRESSURE_QOS)
        self._gait_pub = self.create_publisher(JointTrajectory, "/robot_gait", ROBOT_GAIT_QOS)
        self._pub = _Publisher(self, self.runner.joint_names)
        self.robot_gait_msg = gait_to_trajectory(self.initial_gait)
        self._gait_pub.publish(self.robot_gait_msg)

        self.add_on_set_parameters_callback(self._on_set_parameters)
        self._action = ActionServer(
            self, ExecuteGait, "execute_gait", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _req: CancelResponse.ACCEPT,
            callback_group=ReentrantCallbackGroup())
        g = self.initial_gait
        self.get_logger().info(
            f"ready: {self.resolve_topic_name('execute_gait')} | initial gait {p('initial_gait')!r}: "
            f"{g.n_cycles} cycles x {g.cycle_period:.3f} s, {len(g.times)} points, "
            f"{len(g.joint_names)} joints | noise x{self._noise_scale:g}, seed {self._seed_base}, "
            f"publish {p('publish_rate'):g} Hz, real-time factor {p('real_time_factor'):g}")

    # ---------------------------------------------------------------- parameters
    def _declare_parameters(self) -> None:
        ro = dict(read_only=True)
        self.declare_parameter("model", str(model_mod.SCENE_XML), ParameterDescriptor(
            description="MJCF scene of the HOAP-2 (path); default the package's models/scene.xml", **ro))
        self.declare_parameter("initial_gait", "cpg", ParameterDescriptor(
            description="the robot's initial stable gait: 'cpg' (central pattern generator, "
                        "cpg.* parameters) or the path of a HOAP-2 CSV motion file", **ro))
        for f in dataclasses.fields(gait_mod.CPGParams):
            default = float(getattr(gait_mod.CPGParams(), f.name))
            self.declare_parameter(f"cpg.{f.name}", default, ParameterDescriptor(
                description=f"CPG parameter {f.name} (gait.CPGParams; SI units: s, m, rad); "
                            "used when initial_gait = 'cpg'", **ro))
        self.declare_parameter("noise", 1.0, ParameterDescriptor(
            description="scale of the trial runner's seeded run noise: 1 = its default "
                        "(trial.NoiseConfig), 0 = deterministic runs",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=100.0, step=0.0)]))
        self.declare_parameter("seed", 0, ParameterDescriptor(
            description="base of the node's own run-seed sequence (goals with use_seed=false)",
            integer_range=[IntegerRange(from_value=0, to_value=2 ** 62, step=1)]))
        self.declare_parameter("publish_rate", 100.0, ParameterDescriptor(
            description="Hz of SIMULATED time for joint_states/foot_pressure (every k-th control "
                        f"sample, k = round({CONTROL_RATE_HZ:g} / publish_rate))",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=CONTROL_RATE_HZ, step=0.0)]))
        self.declare_parameter("joint_states_rate", 0.0, ParameterDescriptor(
            description="Hz of simulated time for joint_states only; 0 = publish_rate (a lower rate "
                        "halves the message load on same-process subscribers; foot_pressure keeps "
                        "publish_rate)",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=CONTROL_RATE_HZ, step=0.0)]))
        self.declare_parameter("real_time_factor", 0.0, ParameterDescriptor(
            description="simulated seconds per wall second: 0 = as fast as possible, 1 = real time",
            floating_point_range=[FloatingPointRange(from_value=0.0, to_value=1000.0, step=0.0)]))
        self.declare_parameter("repetitions_default", 5, ParameterDescriptor(
            description="runs per trial when a goal asks for repetitions = 0",
            integer_range=[IntegerRange(from_value=1, to_value=MAX_REPETITIONS, step=1)]))

    def _param(self, name: str):
        return self.get_parameter(name).value

    def _check_initial_parameters(self) -> None:
        names = ["model", "initial_gait", *_DYNAMIC_PARAMS,
                 *(f"cpg.{f.name}" for f in dataclasses.fields(gait_mod.CPGParams))]
        for n in names:
            why = validate_parameter(n, self._param(n))
            if why:
                raise ValueError(f"parameter {why}")

    def _on_set_parameters(self, params) -> SetParametersResult:
        for prm in params:
            why = validate_parameter(prm.name, prm.value)
            if why:
                self.get_logger().warn(f"rejected parameter change: {why}")
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    def _make_initial_gait(self) -> gait_mod.Gait:
        src = self._param("initial_gait")
        if src == "cpg":
            kw = {f.name: float(self._param(f"cpg.{f.name}")) for f in dataclasses.fields(gait_mod.CPGParams)}
            return gait_mod.cpg_gait(gait_mod.CPGParams(**kw), n_cycles=INITIAL_CYCLES,
                                     control_rate=CONTROL_RATE_HZ)
        try:
            return gait_mod.load_motion_file(pathlib.Path(src).expanduser(), control_rate=CONTROL_RATE_HZ,
                                             n_cycles=INITIAL_CYCLES)
        except (OSError, ValueError) as exc:
            raise ValueError(f"initial_gait: cannot use motion file {src!r}: {exc}") from exc

    # ---------------------------------------------------------------- action
    def _on_goal(self, goal: ExecuteGait.Goal) -> GoalResponse:
        """Accept a goal only if its gait can be executed; log the reason otherwise."""
        try:
            if not goal.trial_id:
                # "" marks idle samples on foot_pressure: the stability monitor would ignore the trial
                raise ValueError("trial_id must not be empty")
            trial_mod.stabilizer_config(goal.stabilizer)
            if goal.repetitions > MAX_REPETITIONS:
                raise ValueError(f"repetitions {goal.repetitions} > {MAX_REPETITIONS}")
            trajectory_to_gait(goal.gait, self.initial_gait, self.model)
        except ValueError as exc:
            self.last_rejection = str(exc)
            self.get_logger().error(f"rejected goal (trial {goal.trial_id!r}): {exc}")
            return GoalResponse.REJECT
        return GoalResponse.ACCEPT

    def _should_stop(self, goal_handle) -> bool:
        return goal_handle.is_cancel_requested or self._stop.is_set() or not self.context.ok()

    def _execute(self, goal_handle):
        with self._trial_lock:        # one trial at a time per worker; later goals wait here
            return self._run_trial(goal_handle)

    def _run_trial(self, goal_handle) -> ExecuteGait.Result:
        goal = goal_handle.request
        log = self.get_logger()
        result = ExecuteGait.Result()
        candidate = trajectory_to_gait(goal.gait, self.initial_gait)   # validated in _on_goal
        reps = int(goal.repetitions) or int(self._param("repetitions_default"))
        self.runner.stabilizer = trial_mod.stabilizer_config(goal.stabilizer)   # validated in _on_goal
        noise = float(self._param("noise"))
        if noise != self._noise_scale:
            self.runner.noise = scaled_noise(noise)
            self._noise_scale = noise
        if int(self._param("seed")) != self._seed_base:
            self._seed_base, self._seed_count = int(self._param("seed")), 0
        every = max(1, int(round(CONTROL_RATE_HZ / float(self._param("publish_rate")))))
        js_rate = float(self._param("joint_states_rate"))
        every_js = max(1, int(round(CONTROL_RATE_HZ / js_rate))) if js_rate > 0 else every
        pub = self._pub
        pub.start_trial(goal.trial_id, every, float(self._param("real_time_factor")), self._sim_clock,
                        every_js=every_js)
        outcomes = []
        error = ""
        t0 = time.perf_counter()
        try:
            for k in range(reps):
                if self._should_stop(goal_handle):
                    break
                if goal.use_seed:
                    seed = (int(goal.seed) + k) % 2 ** 32
                else:
                    seed = _run_seed(self._seed_base, self._seed_count)
                    self._seed_count += 1
                pub.start_run(k, self._sim_clock)
                runs = self.runner.run(candidate, repetitions=1, seed=seed, on_sample=pub.on_sample,
                                       should_stop=lambda: self._should_stop(goal_handle))
                if not runs:                       # interrupted within the run
                    self._sim_clock = pub.abandon_run()
                    break
                out = runs[0]
                self._sim_clock = pub.end_run(out.fell)
                outcomes.append(out)
                goal_handle.publish_feedback(ExecuteGait.Feedback(
                    repetition=k, repetitions=reps, fell=bool(out.fell),
                    lateral_swing=float(out.lateral_swing), forward_distance=float(out.forward_distance)))
        except Exception as exc:  # a simulator error must not take the worker down
            if self._shutting_down():
                pass                  # publishing failed because the context went away (Ctrl-C)
            else:
                error = f"{type(exc).__name__}: {exc}"
                log.error(f"trial {goal.trial_id!r} failed: {error}")
        if self._shutting_down():
            # Ctrl-C / destroy_node: the middleware may be gone; close what can still be closed
            # and do not raise out of the executor thread
            try:
                pub.close_trial(len(outcomes), self._sim_clock)
                goal_handle.abort()
            except Exception:  # context invalid: nothing can be published any more
                pass
            return self._result(result, outcomes, f"node shutting down after {len(outcomes)}/{reps} runs")
        # close the trial whatever happened (the stability monitor waits for this sample)
        try:
            pub.close_trial(len(outcomes), self._sim_clock)
        except Exception as exc:
            log.warn(f"could not publish the trial close of {goal.trial_id!r}: {exc}")
        wall = time.perf_counter() - t0
        summary = f"{len(outcomes)}/{reps} runs, {sum(o.fell for o in outcomes)} fell, {wall:.2f} s wall"
        if error:
            message = f"aborted after {summary}: {error}"
            goal_handle.abort()
        elif goal_handle.is_cancel_requested:
            message = f"cancelled after {summary}"
            goal_handle.canceled()
        else:
            message = summary
            goal_handle.succeed()
        log.info(f"trial {goal.trial_id!r}: {message}")
        return self._result(result, outcomes, message)

    def _shutting_down(self) -> bool:
        return self._stop.is_set() or not self.context.ok()

    @staticmethod
    def _result(result: ExecuteGait.Result, outcomes, message: str) -> ExecuteGait.Result:
        """Fill ``result`` from the completed runs' outcomes."""
        result.runs = len(outcomes)
        result.fell = [bool(o.fell) for o in outcomes]
        result.falls = sum(result.fell)
        result.lateral_swing = [float(o.lateral_swing) for o in outcomes]
        result.forward_distance = [float(o.forward_distance) for o in outcomes]
        result.fall_time = [float(o.fall_time) for o in outcomes]
        result.fall_reason = [str(o.fall_reason) for o in outcomes]
        result.message = message
        return result

    # ---------------------------------------------------------------- shutdown
    def destroy_node(self) -> None:
        """Stop a running trial (it is closed and its goal aborted), then destroy the node."""
        self._stop.set()
        if self._trial_lock.acquire(timeout=10.0):
            self._trial_lock.release()
        self._action.destroy()
        super().destroy_node()


def main(args=None) -> None:
    """``ros2 run gait_sim_node sim [--ros-args -r __ns:=/sim1 -p noise:=0.5 ...]``."""
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor

    rclpy.init(args=args)
    node = None
    executor = None
    try:
        node = SimNode()
        # one thread simulates; the others serve goal/cancel requests and parameters meanwhile
        executor = MultiThreadedExecutor(num_threads=4)
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ValueError as exc:          # invalid parameters: say which, no traceback
        print(f"gait_sim: {exc}", flush=True)
        raise SystemExit(2)
    finally:
        if node is not None:
            node.destroy_node()        # stops a running trial first
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
