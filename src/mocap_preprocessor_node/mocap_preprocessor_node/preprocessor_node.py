"""``mocap_preprocessor`` node: /robot_gait in, /human_reference out (both transient-local).

Parameters (validated; a bad value is rejected with a reason and the old value kept):
  input_files (string[], default empty = the built-in normative reference; blank entries are
               ignored, so ``[""]`` also means "default")
  format      (string: auto | bvh | mvnx, default auto = by file extension)
  cycles      (int >= 1, default 5: K gait cycles per sequence)
  allow_fewer_cycles (bool, default true: shorter recordings use fewer cycles, with a warning)
  averaging   (string: tree | dba, default tree = the paper's DTW averaging)
  shoulder_frame (string: neck | chest, default neck, see retarget.py)
  knee_joint  (string, default lleg_joint_4: segmentation and peak-matching knee)

On every new /robot_gait (a different trajectory than the last one processed) and after every
accepted parameter change, the pipeline runs and /human_reference is published with the robot
gait's joint names, number of points and time_from_start. Bad input is logged (the message
names file, frame and step); nothing is published for it and the node stays up.
"""
from __future__ import annotations

import sys

import rclpy
from builtin_interfaces.msg import Duration
from rcl_interfaces.msg import (IntegerRange, ParameterDescriptor,
                                SetParametersResult)
from rclpy.exceptions import ParameterUninitializedException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from gait_sim_node import trajectories
from gait_sim_node.method import SEQUENCE_CYCLES
from gait_sim_node.qos import LATCHED_QOS

from . import options, pipeline
from .errors import MocapError

_CHOICES = {"format": options.FORMATS, "averaging": options.AVERAGING,
            "shoulder_frame": options.SHOULDER_FRAMES}


def trajectory_to_arrays(msg: JointTrajectory):
    """(joint_names tuple, times (T,) s, positions (T, J) rad) of a JointTrajectory.
    Raises MocapError (step 'robot_gait') for empty or ragged trajectories."""
    try:
        return trajectories.trajectory_to_arrays(msg)
    except trajectories.TrajectoryError as exc:
        raise MocapError(str(exc), file="<robot gait>", frame=exc.point, step="robot_gait") from exc


def reference_to_trajectory(ref, template: JointTrajectory) -> JointTrajectory:
    """JointTrajectory of a Reference with the template's joint names, frame_id and
    time_from_start values (so the two line up point for point)."""
    out = JointTrajectory()
    out.header.frame_id = template.header.frame_id
    out.joint_names = list(ref.joint_names)
    for k, tp in enumerate(template.points):
        pt = JointTrajectoryPoint()
        pt.positions = [float(v) for v in ref.positions[k]]
        pt.time_from_start = Duration(sec=tp.time_from_start.sec, nanosec=tp.time_from_start.nanosec)
        out.points.append(pt)
    return out


class PreprocessorNode(Node):
    """Publishes the preprocessed human gait for the robot gait it receives."""

    def __init__(self, **kwargs):
        super().__init__("mocap_preprocessor", **kwargs)
        self.declare_parameter("input_files", Parameter.Type.STRING_ARRAY, ParameterDescriptor(
            description="BVH / MVNX recordings; empty = built-in normative human gait"))
        self.declare_parameter("format", options.DEFAULT_FORMAT, ParameterDescriptor(
            description="auto (by extension) | bvh | mvnx", additional_constraints=", ".join(options.FORMATS)))
        self.declare_parameter("cycles", SEQUENCE_CYCLES, ParameterDescriptor(
            description="gait cycles K per sequence",
            integer_range=[IntegerRange(from_value=1, to_value=50, step=1)]))
        self.declare_parameter("allow_fewer_cycles", True, ParameterDescriptor(
            description="use fewer cycles (with a warning) when a recording is too short"))
        self.declare_parameter("averaging", options.DEFAULT_AVERAGING, ParameterDescriptor(
            description="tree (paper: tree-like DTW averaging) | dba (DTW barycenter averaging)"))
        self.declare_parameter("shoulder_frame", options.DEFAULT_SHOULDER_FRAME, ParameterDescriptor(
            description="frame for the shoulder approximation: neck (METHOD.md) | chest"))
        self.declare_parameter("knee_joint", options.DEFAULT_KNEE_JOINT, ParameterDescriptor(
            description="robot knee used for segmentation and peak matching"))
        bad = self._validate([self.get_parameter(n) for n in
                              ("format", "cycles", "averaging", "shoulder_frame", "knee_joint")])
        if bad:
            raise ValueError(f"mocap_preprocessor: invalid parameter: {bad}")
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.add_post_set_parameters_callback(self._after_set_parameters)

        self._pub = self.create_publisher(JointTrajectory, "/human_reference", LATCHED_QOS)
        self.create_subscription(JointTrajectory, "/robot_gait", self._on_robot_gait, LATCHED_QOS)
        self._robot_msg: JointTrajectory | None = None
        self._robot_key = None
        self._cache_key = None
        self._cache = None
        self.last_error: str | None = None
        self.last_reference = None
        self.publish_count = 0
        self.get_logger().info(f"waiting for /robot_gait; input: {self._describe_input()}")

    # ------------------------------------------------------------------ parameters
    def _validate(self, params) -> str:
        for p in params:
            if p.name in _CHOICES and p.value not in _CHOICES[p.name]:
                return f"{p.name}={p.value!r} (one of {', '.join(_CHOICES[p.name])})"
            if p.name == "cycles" and (not isinstance(p.value, int) or p.value < 1):
                return f"cycles={p.value!r} (an integer >= 1)"
            if p.name == "knee_joint" and not str(p.value).endswith("leg_joint_4"):
                return f"knee_joint={p.value!r} (lleg_joint_4 or rleg_joint_4)"
            if p.name == "input_files" and p.value is not None and \
                    any(not isinstance(v, str) for v in p.value):
                return "input_files must be strings"
        return ""

    def _on_set_parameters(self, params):
        reason = self._validate(params)
        return SetParametersResult(successful=not reason, reason=reason)

    def _after_set_parameters(self, params):
        if self._robot_msg is not None:
            self._process(force=True)

    def _input_files(self) -> list:
        try:
            v = self.get_parameter("input_files").value
        except ParameterUninitializedException:  # declared typed, no value given = default
            v = []
        return [f for f in (v or []) if f.strip()]

    def _describe_input(self) -> str:
        files = self._input_files()
        return ", ".join(files) if files else "built-in normative human gait"

    # ------------------------------------------------------------------ pipeline
    def _on_robot_gait(self, msg: JointTrajectory):
        self._robot_msg = msg
        self._process(force=False)

    def _process(self, force: bool):
        msg = self._robot_msg
        try:
            names, times, positions = trajectory_to_arrays(msg)
            key = (names, times.tobytes(), positions.tobytes())
            if not force and key == self._robot_key:
                return  # the same gait again (e.g. a re-announced latched message)
            self._robot_key = key
            ref = self.compute(names, times, positions)
        except MocapError as exc:
            self.last_error = str(exc)
            self.get_logger().error(f"no /human_reference published: {exc}")
            return
        except Exception as exc:  # a bug must not take the graph down; say what happened
            self.last_error = f"{type(exc).__name__}: {exc}"
            self.get_logger().error(f"no /human_reference published (internal error): {self.last_error}")
            return
        for note in ref.warnings:
            self.get_logger().warning(note)
        out = reference_to_trajectory(ref, msg)
        out.header.stamp = self.get_clock().now().to_msg()
        self._pub.publish(out)
        self.last_reference = ref
        self.last_error = None
        self.publish_count += 1
        self.get_logger().info(f"published /human_reference: {len(out.points)} points x "
                               f"{len(out.joint_names)} joints, K = {ref.n_cycles} "
                               f"({self._describe_input()})")

    def compute(self, names, times, positions):
        """The Reference for a robot gait with the current parameters. Import and
        retargeting results are cached, so a new robot gait only reruns steps 2-6."""
        import warnings as _w
        files = self._input_files()
        fmt = self.get_parameter("format").value
        shoulder = self.get_parameter("shoulder_frame").value
        opts = dict(allow_fewer=bool(self.get_parameter("allow_fewer_cycles").value),
                    average=self.get_parameter("averaging").value,
                    knee_joint=self.get_parameter("knee_joint").value)
        K = int(self.get_parameter("cycles").value)
        joints = tuple(j for j in names if j in pipeline.RETARGET_TABLE)
        with _w.catch_warnings():
            _w.simplefilter("ignore")  # notes come back in Reference.warnings and are logged
            if not files:
                return pipeline.default_reference(names, times, positions, cycles=K, **opts)
            key = (tuple(files), fmt, shoulder, joints)
            if key != self._cache_key:
                recs = [pipeline.load_angles(f, fmt, joints, None, shoulder) for f in files]
                self._cache_key, self._cache = key, recs
            return pipeline.preprocess_angles(self._cache, names, times, positions, cycles=K, **opts)


def main(args=None) -> int:
    """``ros2 run mocap_preprocessor_node preprocessor [--ros-args -p input_files:=[...] ...]``: the
    preprocessor until Ctrl-C / SIGTERM (exit 0); bad parameters or input: one line, exit 2
    (gait_sim_node.spin)."""
    from gait_sim_node.spin import node_parser, run_main
    prog = "ros2 run mocap_preprocessor_node preprocessor"
    return run_main(prog, lambda _opts: [PreprocessorNode()], args, parser=node_parser(
        prog, "The mocap preprocessor: publishes /human_reference for the /robot_gait it receives."))


if __name__ == "__main__":
    sys.exit(main())
