"""The gait optimisation graph for a full ROS 2 install: ``ros2 launch gait_optimizer_node graph.launch.py``.

The same nodes, namespaces and parameters as ``ros2 run gait_optimizer_node graph`` (a process
per node): both take them from ``gait_optimizer_node.graph.node_specs``, so they cannot drift.
The sim workers are in the root namespace for ``workers:=1`` and in ``/sim0`` ... ``/simN-1``
otherwise; the run recorder lives in the optimizer's process (``ros2 run gait_optimizer_node
optimizer`` creates it) and gets its parameters there. Examples::

    ros2 launch gait_optimizer_node graph.launch.py
    ros2 launch gait_optimizer_node graph.launch.py workers:=4 seed:=7 bag_format:=sqlite3
    ros2 launch gait_optimizer_node graph.launch.py reference:="walk1.bvh walk2.bvh"
"""
from launch import LaunchDescription
from launch.actions import DeclareLaunchArgument, OpaqueFunction
from launch_ros.actions import Node

#: launch argument -> (the graph's option, description); each default is ``graph``'s own
#: (:func:`default`), so the two cannot disagree.
ARGUMENTS = {
    "workers": ("--workers", "simulator workers evaluating candidates in parallel"),
    "seed": ("--seed", "seed of the workers' simulation noise (worker k: seed + 1000 k)"),
    "noise": ("--noise", "simulation noise scale (0 = deterministic)"),
    "threshold": ("--threshold", "regularity threshold g of the stability monitor"),
    "initial_gait": ("--initial-gait", "'cpg' or a HOAP-2 CSV motion file"),
    "reference": ("--reference", "human recordings (BVH / MVNX), space-separated; "
                                 "empty = the built-in normative human gait"),
    "format": ("--format", "format of the reference files: auto, bvh or mvnx"),
    "cycles": ("--cycles", "gait cycles K of the human sequences"),
    "bag_dir": ("--bag-dir", "where optimisation runs are recorded (default: bags/)"),
    "bag_format": ("--bag-format", "storage of the bags: mcap or sqlite3"),
    "real_time_factor": ("--real-time-factor", "0 = simulate as fast as possible"),
    "publish_rate": ("--publish-rate", "Hz (sim time) of /foot_pressure (0 = off)"),
    "joint_states_rate": ("--joint-states-rate", "Hz (sim time) of /joint_states (0 = publish_rate)"),
    "tf_rate": ("--tf-rate", "Hz (sim time) of the link poses on /tf (0 = off)"),
}


def default(name: str) -> str:
    """The launch argument's default: ``graph``'s default of its option, as a string (a list
    space-separated; ``bag_format``: the recorder's, mcap)."""
    from gait_optimizer_node.graph import build_parser
    from gait_recorder.recording import DEFAULT_BAG_FORMAT
    option = ARGUMENTS[name][0]
    value = getattr(build_parser().parse_args([]), option.lstrip("-").replace("-", "_"))
    if name == "bag_format" and value is None:
        return DEFAULT_BAG_FORMAT
    return " ".join(map(str, value)) if isinstance(value, (list, tuple)) else str(value)


def graph_argv(values: dict) -> list:
    """The ``graph`` command line equivalent to the launch arguments ``values`` (strings)."""
    argv = []
    for name, (option, _help) in ARGUMENTS.items():
        value = str(values.get(name, default(name)))
        if name == "reference":
            files = value.split()
            if files:
                argv += [option, *files]
        elif value != "" or name != "bag_dir":
            argv += [option, value]
    return argv


def _nodes(context, *_args, **_kwargs):
    from gait_optimizer_node.graph import build_parser, node_specs

    values = {name: context.launch_configurations.get(name, default(name)) for name in ARGUMENTS}
    specs = node_specs(build_parser().parse_args(graph_argv(values)))
    hosted = {}
    for spec in specs:
        if spec.executable is None:
            hosted.setdefault(spec.host, {}).update(spec.params)
    actions = []
    for spec in specs:
        if spec.executable is None:
            continue
        # a dict of parameters applies to every node of the process (the recorder too)
        params = {**hosted.get(spec.name, {}), **spec.params}
        extra = {"namespace": spec.namespace} if spec.namespace else {}
        actions.append(Node(package=spec.package, executable=spec.executable, parameters=[params],
                            output="screen", emulate_tty=True, **extra))
    return actions


def generate_launch_description():
    return LaunchDescription([
        *(DeclareLaunchArgument(name, default_value=default(name), description=description)
          for name, (_option, description) in ARGUMENTS.items()),
        OpaqueFunction(function=_nodes),
    ])
