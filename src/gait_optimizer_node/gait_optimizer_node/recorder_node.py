"""``run_recorder``: records the graph's topics into the bag of the optimisation in progress.

Subscribes (serialized, no deserialization) to every worker's ``<ns>/foot_pressure_series``
(one message per run: the run's whole pressure series, reliable), ``<ns>/foot_pressure`` and
``<ns>/joint_states`` (the decimated sensor-data streams), to ``/stability_verdict``, ``/optimization_progress`` and the latched
``/robot_gait`` and ``/human_reference``; while a recording is open (``start(path)`` ..
``stop()``, called by the optimizer node in the same process) every message goes to the
crash-safe :class:`~gait_optimizer_node.recording.BagRecorder`. The latched topics' latest
messages are written when a recording starts, so every bag is self-contained.

A node of its own (not subscriptions of the optimizer) so that the graph can spin it in a
lean single-threaded executor: it takes one callback per published stream sample.
"""
from __future__ import annotations

import pathlib
import threading

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.msg import FootPressure, FootPressureSeries, OptimizationProgress, StabilityVerdict

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
EVENT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: The series as gait_sim_node publishes it (reliable: the bag holds every run's full series).
SERIES_QOS = QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
# Best effort + deep queue: compatible with any publisher, drops nothing in a burst.
STREAM_QOS = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT, history=HistoryPolicy.KEEP_LAST)


class RunRecorder(Node):
    def __init__(self, **kwargs):
        super().__init__("run_recorder", **kwargs)
        self.declare_parameter("sim_namespaces", [""], ParameterDescriptor(
            read_only=True, description="simulator worker namespaces whose topics are recorded"))
        self.declare_parameter("record_joint_states", True, ParameterDescriptor(
            read_only=True, description="record <ns>/joint_states (the largest stream) too"))
        namespaces = [ns.rstrip("/") for ns in (self.get_parameter("sim_namespaces").value or [""])]
        self._lock = threading.Lock()
        self._recorder = None
        self._latched: dict[str, bytes] = {}
        topics = [("/stability_verdict", StabilityVerdict, EVENT_QOS),
                  ("/optimization_progress", OptimizationProgress, EVENT_QOS),
                  ("/robot_gait", JointTrajectory, LATCHED_QOS),
                  ("/human_reference", JointTrajectory, LATCHED_QOS)]
        for ns in namespaces:
            topics.append((f"{ns}/foot_pressure_series", FootPressureSeries, SERIES_QOS))
            topics.append((f"{ns}/foot_pressure", FootPressure, STREAM_QOS))
            if self.get_parameter("record_joint_states").value:
                topics.append((f"{ns}/joint_states", JointState, STREAM_QOS))
        for topic, cls, qos in topics:
            type_name = f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"
            self.create_subscription(cls, topic, lambda data, t=topic, ty=type_name: self._on_message(t, ty, data),
                                     qos, raw=True)
        self.recorded_topics = [t for t, _, _ in topics]

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        if topic in ("/robot_gait", "/human_reference"):
            with self._lock:
                self._latched[topic] = data
        recorder = self._recorder
        if recorder is None:
            return
        try:
            recorder.write(topic, msgtype, data, self.get_clock().now().nanoseconds)
        except Exception as exc:  # a recording problem must not take the executor down
            self.get_logger().error(f"recording {topic} failed: {exc}", throttle_duration_sec=5.0)

    @property
    def recording(self) -> bool:
        return self._recorder is not None

    def start(self, path: str | pathlib.Path) -> pathlib.Path:
        """Open a new bag at ``path`` (must not exist) and start writing into it."""
        from gait_optimizer_node.recording import BagRecorder
        self.stop()
        recorder = BagRecorder(path)
        stamp = self.get_clock().now().nanoseconds
        with self._lock:
            latched = dict(self._latched)
        for topic, data in latched.items():
            recorder.write(topic, "trajectory_msgs/msg/JointTrajectory", data, stamp)
        self._recorder = recorder
        self.get_logger().info(f"recording {len(self.recorded_topics)} topics to {recorder.path}")
        return recorder.path

    def stop(self) -> None:
        """Finalise the open bag (idempotent)."""
        recorder, self._recorder = self._recorder, None
        if recorder is not None:
            recorder.close()
            self.get_logger().info(f"bag closed: {recorder.path} ({recorder.message_count} messages)")
