"""``run_recorder``: records the graph's topics into the bag of the optimisation in progress.

Subscribes (serialized, no deserialization) to every worker's (``sim_namespaces``: namespaces or
patterns, default ``["*"]``, matched at run time, :mod:`gait_sim_node.namespaces`) ``<ns>/foot_pressure_series``
(one message per run: the run's whole pressure series, reliable), to ``/stability_verdict``,
``/optimization_progress`` and the latched ``/robot_gait`` and ``/human_reference``, and, for
viewers (RViz2, Foxglove), to every worker's latched ``<ns>/robot_description`` (the URDF) and
to each run's ``<ns>/robot_state_series`` (below); while a recording is open (``start(path)``
.. ``stop()``, called by the optimizer node in the same process) every message goes to a
:class:`~gait_recorder.recording.BagRecorder`. The latched topics' latest messages are written
when a recording starts, so every bag is self-contained (a bag opened in Foxglove has the URDF
from its first moment). ``tf2_msgs/msg/TFMessage`` and
``std_msgs/msg/String`` are in rosbags' Jazzy typestore, so they need no registration (the
gait_interfaces types are registered from their .msg files, ``recording.make_typestore``).

The per-sample streams ``<ns>/joint_states``, ``<ns>/foot_pressure`` and ``/tf`` are bagged
from each run's ``<ns>/robot_state_series`` (one reliable message per run that holds every
sample the streams are decimated to): :mod:`gait_recorder.stream_batch` rebuilds the stream
messages from it, so the bag has every sample (a best-effort stream may drop some), and the
recorder does not subscribe to the streams, which a worker then does not publish at all unless
a viewer listens (rclpy pays per published message whether or not anyone reads it:
``gait_sim_node.streams``). Their bag stamps are the series' receive time.

Parameter ``bag_format`` (string, ``mcap`` by default, or ``sqlite3``): the storage of the
next recording; may be changed at run time (``ros2 param set /run_recorder bag_format sqlite3``),
a value outside the choices is refused. MCAP keeps every complete 1 MiB chunk of a run whose
process is killed; sqlite3 keeps nothing then (see ``recording``'s docstring).

A node of its own (not subscriptions of the optimizer) so that the graph can spin it in a
lean single-threaded executor: one callback per run and per event, none per stream sample (an
executor callback costs a few hundred microseconds of GIL time; with a callback per stream
message the recorder was once the graph's largest cost: 0.39 evaluations/s with them vs 1.02
without, benchmarks/bench_graph.py).
"""
from __future__ import annotations

import pathlib
import threading

from rcl_interfaces.msg import ParameterDescriptor, ParameterType, SetParametersResult
from rclpy.node import Node
from sensor_msgs.msg import JointState
from std_msgs.msg import String
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.msg import (FootPressure, FootPressureSeries, OptimizationProgress, RobotStateSeries,
                                 StabilityVerdict)
from gait_recorder.stream_batch import StreamExpander
from gait_sim_node.namespaces import SERIES_TOPIC, STATE_SERIES_TOPIC, SeriesWatcher, declare_sim_namespaces
from gait_sim_node.qos import EVENT_QOS, LATCHED_QOS, SERIES_QOS

try:        # ROS 2's tf2_msgs or the workspace's vendor/tf2_msgs
    from tf2_msgs.msg import TFMessage
except ImportError:     # pragma: no cover - built without it: /tf is not recorded
    TFMessage = None

def _type_name(cls) -> str:
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


_JOINT_STATE_TYPE = _type_name(JointState)
_FOOT_PRESSURE_TYPE = _type_name(FootPressure)
_TF_TYPE = _type_name(TFMessage) if TFMessage is not None else ""


class RunRecorder(Node):
    def __init__(self, **kwargs):
        super().__init__("run_recorder", **kwargs)
        patterns = declare_sim_namespaces(self, "whose topics are recorded")   # ValueError names the entry
        self.declare_parameter("record_joint_states", True, ParameterDescriptor(
            read_only=True, description="record <ns>/joint_states (the largest stream; from each run's "
                                        "<ns>/robot_state_series) too"))
        from gait_recorder.recording import BAG_FORMATS, DEFAULT_BAG_FORMAT, check_bag_format
        self.declare_parameter("bag_format", DEFAULT_BAG_FORMAT, ParameterDescriptor(
            type=ParameterType.PARAMETER_STRING,
            description="storage of the next recording: mcap (Jazzy's default; a killed run keeps every "
                        "complete 1 MiB chunk) or sqlite3 (a killed run keeps nothing)",
            additional_constraints=f"one of: {', '.join(BAG_FORMATS)}"))
        check_bag_format(self.get_parameter("bag_format").value)   # an override outside the choices: refused
        self.add_on_set_parameters_callback(self._check_parameters)
        self._lock = threading.Lock()
        self._recorder = None
        self._latched: dict[str, tuple[str, bytes]] = {}     # topic -> (type, latest message)
        self._latched_topics: set = set()
        self.recorded_topics: list = []
        self._expander = StreamExpander()
        for topic, cls, qos in [("/stability_verdict", StabilityVerdict, EVENT_QOS),
                                ("/optimization_progress", OptimizationProgress, EVENT_QOS),
                                ("/robot_gait", JointTrajectory, LATCHED_QOS),
                                ("/human_reference", JointTrajectory, LATCHED_QOS)]:
            self._subscribe(topic, cls, qos)
        if TFMessage is not None:
            self.recorded_topics.append("/tf")      # from the workers' robot_state_series
        self.watcher = SeriesWatcher(self, patterns, self._record_namespace)

    def _subscribe(self, topic: str, cls, qos) -> None:
        if qos is LATCHED_QOS:
            self._latched_topics.add(topic)
        self.create_subscription(cls, topic, lambda data, t=topic, ty=_type_name(cls): self._on_message(t, ty, data),
                                 qos, raw=True)
        self.recorded_topics.append(topic)

    def _record_namespace(self, ns: str) -> None:
        """A worker's topics (SeriesWatcher: once per namespace, listed or found at run time)."""
        self._subscribe(f"{ns}/{SERIES_TOPIC}", FootPressureSeries, SERIES_QOS)
        self._subscribe(f"{ns}/robot_description", String, LATCHED_QOS)
        # the per-sample streams, from their per-run batch (a subscription to the streams
        # themselves would make every worker publish them: streams.StreamPublisher)
        js_topic = f"{ns}/joint_states" if self.get_parameter("record_joint_states").value else None
        fp_topic = f"{ns}/foot_pressure"
        self.create_subscription(RobotStateSeries, f"{ns}/{STATE_SERIES_TOPIC}",
                                 lambda msg: self._on_state_series(msg, js_topic, fp_topic), SERIES_QOS)
        self.recorded_topics += [t for t in (fp_topic, js_topic) if t]

    def _on_state_series(self, msg, js_topic: str | None, fp_topic: str) -> None:
        """Write a run's RobotStateSeries into the open bag as the stream messages it batches."""
        recorder = self._recorder
        if recorder is None:
            return
        stamp = self.get_clock().now().nanoseconds
        try:
            batches = [(fp_topic, _FOOT_PRESSURE_TYPE, self._expander.foot_pressure(msg))]
            if js_topic:
                batches.append((js_topic, _JOINT_STATE_TYPE, self._expander.joint_states(msg)))
            if TFMessage is not None:
                # one /tf for every worker (their frames carry the worker's prefix, e.g. sim1/chest)
                batches.append(("/tf", _TF_TYPE, self._expander.tf(msg)))
            for topic, msgtype, rows in batches:
                for data in rows:
                    recorder.write(topic, msgtype, data, stamp)
        except Exception as exc:  # a recording problem must not take the executor down
            self.get_logger().error(f"recording the streams of {msg.trial_id!r} run {msg.repetition} failed: "
                                    f"{exc}", throttle_duration_sec=5.0)

    @staticmethod
    def _check_parameters(params) -> SetParametersResult:
        from gait_recorder.recording import check_bag_format
        for p in params:
            if p.name == "bag_format":
                try:
                    check_bag_format(p.value)
                except ValueError as exc:
                    return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    @property
    def bag_format(self) -> str:
        """Storage of the next recording (the ``bag_format`` parameter)."""
        return self.get_parameter("bag_format").value

    def _on_message(self, topic: str, msgtype: str, data: bytes) -> None:
        if topic in self._latched_topics:
            with self._lock:
                self._latched[topic] = (msgtype, data)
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
        """Open a new bag at ``path`` (must not exist) in the ``bag_format`` storage and start
        writing into it."""
        from gait_recorder.recording import BagRecorder
        self.stop()
        recorder = BagRecorder(path, storage=self.bag_format)
        stamp = self.get_clock().now().nanoseconds
        with self._lock:
            latched = dict(self._latched)
        for topic, (msgtype, data) in latched.items():
            recorder.write(topic, msgtype, data, stamp)
        self._recorder = recorder
        self.get_logger().info(f"recording {len(self.recorded_topics)} topics to {recorder.path} ({recorder.storage})")
        return recorder.path

    def stop(self) -> None:
        """Finalise the open bag (idempotent)."""
        with self._lock:
            recorder, self._recorder = self._recorder, None
        if recorder is not None:
            try:
                recorder.close()
            except RuntimeError as exc:   # the bag holds what was written before the failure
                self.get_logger().error(str(exc))
            self.get_logger().info(f"bag closed: {recorder.path} ({recorder.message_count} messages)")

    def destroy_node(self) -> None:
        """Close an open bag, then destroy the node."""
        self.stop()
        super().destroy_node()
