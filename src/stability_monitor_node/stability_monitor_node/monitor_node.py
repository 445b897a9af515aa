"""``ros2 run stability_monitor_node monitor``: the stability monitor node ``stability_monitor``.

Subscribes, for every simulator worker namespace ``ns`` in the parameter ``sim_namespaces``
(default ``[""]``, i.e. the root topics):
- ``<ns>/foot_pressure`` (gait_interfaces/FootPressure): the four sole forces of every control
  sample, with trial_id / repetition / phase / run_end / fell. Run and trial boundaries follow the
  protocol in :mod:`stability_monitor_node.tracker` (a run ends at ``run_end``; a sample with
  ``phase == PHASE_IDLE`` and ``run_end`` closes trial ``trial_id`` and its ``repetition`` is
  the number of runs). Each namespace has its own tracker, so parallel workers never mix.
- ``<ns>/joint_states`` (sensor_msgs/JointState, only with ``watch_joint_states``; off by default
  because the simulator already reports falls and every callback costs GIL time in a one-process
  graph): divergence guard. A non-finite joint position
  or velocity while a run is open marks that run fallen ("simulation diverged"). (Whether the
  robot fell is otherwise the simulator's call, from the torso pose the topics do not carry; it
  arrives as FootPressure.fell.)

Publishes ``/stability_verdict`` (gait_interfaces/StabilityVerdict): one per run
(``repetition >= 0``) at its ``run_end`` and one per trial (``repetition == -1``) when the trial
is closed; stamps are the closing sample's (simulation time).

QoS (our choice): the simulator publishes /foot_pressure with the sensor-data profile (best
effort, keep last). Best effort never blocks the simulator, but a reader whose history is full
drops samples, and a single-threaded process lets the sim publish a whole trial (thousands of
samples) before this node's callback runs. So the monitor subscribes best effort (compatible with
best-effort and reliable publishers) with a deep keep-last history, parameter ``queue_depth``
(default 20000 samples ~ 200 s at 100 Hz, several trials): in one process nothing is lost then,
since FastDDS hands intra-process samples straight into the reader's history. Verdicts are
published reliable, keep last 1000.

Parameters (validated; invalid values are rejected with a reason):
- ``threshold`` (double, 0.5, > 0): g; changeable at run time, applies to runs judged afterwards.
- ``cycles`` (int, 5, >= 1): gait cycles in a run's candidate phase (Eq. 2's n).
- ``sim_namespaces`` (string[], [""]), ``queue_depth`` (int, 20000, >= 10): read-only.
"""
from __future__ import annotations

import math
import sys

import numpy as np
import rclpy
from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult, IntegerRange
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from gait_interfaces.msg import FootPressure, StabilityVerdict
from stability_monitor_node.regularity import DEFAULT_CYCLES, DEFAULT_THRESHOLD
from stability_monitor_node.tracker import PressureSample, TrialTracker, VerdictEvent

VERDICT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                         history=HistoryPolicy.KEEP_LAST)


def sample_qos(depth: int) -> QoSProfile:
    """Best-effort, keep-last ``depth`` reader profile for the sensor streams (see module doc)."""
    return QoSProfile(depth=int(depth), reliability=ReliabilityPolicy.BEST_EFFORT,
                      history=HistoryPolicy.KEEP_LAST)


def _stamp_s(header) -> float:
    return header.stamp.sec + 1e-9 * header.stamp.nanosec


class StabilityMonitor(Node):
    """Judges every run and trial from the foot-pressure stream(s); see the module docstring."""

    def __init__(self, **kwargs):
        super().__init__("stability_monitor", **kwargs)
        # Validation callback first, so declare_parameter already rejects bad overrides.
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.declare_parameter("threshold", DEFAULT_THRESHOLD, ParameterDescriptor(
            type=ParameterType.PARAMETER_DOUBLE,
            description="g: a run is unstable when the smallest foot-pressure regularity ratio "
                        "(Eq. 2, dimensionless) is below it; must be > 0"))
        self.declare_parameter("cycles", DEFAULT_CYCLES, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER,
            description="gait cycles (double steps) in a run's candidate phase",
            integer_range=[IntegerRange(from_value=1, to_value=1000, step=1)]))
        self.declare_parameter("sim_namespaces", [""], ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING_ARRAY, read_only=True,
            description="namespaces of the simulator workers whose foot_pressure/joint_states to judge"))
        self.declare_parameter("queue_depth", 20000, ParameterDescriptor(
            type=ParameterType.PARAMETER_INTEGER, read_only=True,
            description="keep-last depth of the best-effort sensor subscriptions (samples)",
            integer_range=[IntegerRange(from_value=10, to_value=10_000_000, step=1)]))
        threshold = float(self.get_parameter("threshold").value)
        cycles = int(self.get_parameter("cycles").value)
        namespaces = [ns.rstrip("/") for ns in (self.get_parameter("sim_namespaces").value or [""])]
        if len(set(namespaces)) != len(namespaces):
            raise ValueError(f"sim_namespaces has duplicates: {namespaces}")
        self.declare_parameter("watch_joint_states", False, ParameterDescriptor(
            type=ParameterType.PARAMETER_BOOL, read_only=True,
            description="also subscribe <ns>/joint_states as a divergence guard (costs a callback per sample)"))
        depth = int(self.get_parameter("queue_depth").value)
        watch_joints = bool(self.get_parameter("watch_joint_states").value)

        self._trackers: dict[str, TrialTracker] = {}
        self._pub = self.create_publisher(StabilityVerdict, "/stability_verdict", VERDICT_QOS)
        qos = sample_qos(depth)
        for ns in namespaces:
            self._trackers[ns] = TrialTracker(n_cycles=cycles, threshold=threshold)
            self.create_subscription(FootPressure, f"{ns}/foot_pressure",
                                     lambda m, ns=ns: self._on_pressure(ns, m), qos)
            if watch_joints:
                self.create_subscription(JointState, f"{ns}/joint_states",
                                         lambda m, ns=ns: self._on_joint_state(ns, m), qos)
        self.verdicts_published = 0
        self.get_logger().info(
            f"judging {[f'{ns}/foot_pressure' for ns in namespaces]}: g={threshold:g}, "
            f"{cycles} cycles, queue depth {depth}")

    # ---- parameters ---------------------------------------------------------------------
    def _on_set_parameters(self, params) -> SetParametersResult:
        for p in params:
            if p.name == "threshold":
                try:
                    g = float(p.value)
                except (TypeError, ValueError):
                    return SetParametersResult(successful=False, reason="threshold must be a number")
                if not (math.isfinite(g) and g > 0):
                    return SetParametersResult(successful=False,
                                               reason=f"threshold must be a finite number > 0, got {p.value}")
            elif p.name == "cycles":
                if not isinstance(p.value, int) or p.value < 1:
                    return SetParametersResult(successful=False,
                                               reason=f"cycles must be an integer >= 1, got {p.value}")
        for p in params:
            # Trackers exist only after construction; the initial values are read there.
            for tracker in getattr(self, "_trackers", {}).values():
                if p.name == "threshold":
                    tracker.threshold = float(p.value)
                elif p.name == "cycles":
                    tracker.n_cycles = int(p.value)
        return SetParametersResult(successful=True)

    # ---- topics -------------------------------------------------------------------------
    def _on_pressure(self, ns: str, msg: FootPressure) -> None:
        sample = PressureSample(
            trial_id=msg.trial_id, repetition=int(msg.repetition), phase=int(msg.phase),
            pressures=np.array([msg.left_front, msg.left_back, msg.right_front, msg.right_back]),
            stamp=_stamp_s(msg.header), run_end=bool(msg.run_end), fell=bool(msg.fell))
        try:
            events = self._trackers[ns].feed(sample)
        except Exception as exc:  # never let one bad sample take the monitor down
            self.get_logger().error(f"{ns}/foot_pressure sample of {msg.trial_id!r} not judged: {exc!r}")
            return
        for event in events:
            self._publish(event, msg.header)

    def _on_joint_state(self, ns: str, msg: JointState) -> None:
        values = np.concatenate([np.asarray(msg.position, dtype=float), np.asarray(msg.velocity, dtype=float)])
        if values.size and not np.all(np.isfinite(values)):
            self._trackers[ns].mark_diverged("simulation diverged: non-finite joint state")

    def _publish(self, event: VerdictEvent, header) -> None:
        v = event.verdict
        msg = StabilityVerdict()
        msg.header = header
        msg.trial_id = event.trial_id
        msg.repetition = int(event.repetition)
        msg.fell = bool(v.fell)
        msg.regularity = [float(x) for x in np.asarray(v.regularity, dtype=float).reshape(4)]
        msg.min_regularity = float(v.min_regularity)
        msg.threshold = float(v.threshold)
        msg.stable = bool(v.stable)
        msg.reason = str(v.reason)
        msg.runs = int(event.runs)
        msg.falls = int(event.falls)
        self._pub.publish(msg)
        self.verdicts_published += 1
        # rclpy forbids two severities from one call site: one call per severity.
        if event.repetition >= 0:
            self.get_logger().debug(f"{event.trial_id} run {event.repetition}: {v.reason}")
        elif v.stable:
            self.get_logger().info(f"{event.trial_id}: stable ({v.reason})")
        else:
            self.get_logger().warning(f"{event.trial_id}: UNSTABLE ({v.reason})")

def main(args=None) -> int:
    rclpy.init(args=args)
    node = None
    try:
        node = StabilityMonitor()
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        if node is not None:
            node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
