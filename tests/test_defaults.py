"""One place for each default (issue 10): the launcher restates none of the nodes' defaults.

``ros2 run gait_optimizer_node graph`` (and the launch file, which takes its defaults from it)
passes every node its parameters explicitly. If one of its option defaults drifted from the
node's declared default, the graph would run differently from ``ros2 run <pkg> <node>`` with no
parameters, and nothing else would notice. So: each parameter the graph sets with its options
at their defaults equals what the node declares when nobody sets it.
"""
from __future__ import annotations

import pytest

#: Parameters the launcher decides itself, by design (with why).
LAUNCHER_DECIDES = {
    "sim_namespaces": "the launcher lists the workers it starts (and --external-workers)",
    "input_files": "[''] = no file: an empty list would be typed BYTE_ARRAY by rclpy; the node has no default",
}


def _declared_defaults(spec, context) -> dict:
    """The node of ``spec`` made with no parameter overrides: {parameter: value} for spec.params."""
    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_recorder.recorder_node import RunRecorder
    from gait_sim_node.sim_node import SimNode
    from mocap_preprocessor_node.preprocessor_node import PreprocessorNode
    from stability_monitor_node.monitor_node import StabilityMonitor

    classes = {"gait_sim": SimNode, "mocap_preprocessor": PreprocessorNode,
               "stability_monitor": StabilityMonitor, "run_recorder": RunRecorder}
    extra = {"namespace": spec.namespace} if spec.namespace else {}
    if spec.name == "gait_optimizer":
        recorder = RunRecorder(context=context)
        node = OptimizerNode(recorder=recorder, context=context, **extra)
        made = [node, recorder]
    else:
        node = classes[spec.name](context=context, **extra)
        made = [node]
    try:
        return {name: node.get_parameter(name).value for name in spec.params if name not in LAUNCHER_DECIDES}
    finally:
        for n in made:
            n.destroy_node()


@pytest.mark.parametrize("workers", [1, 2])
def test_the_graphs_defaults_are_the_nodes_own(own_domain, ros_context, workers):
    from gait_optimizer_node.graph import build_parser, node_specs

    specs = node_specs(build_parser().parse_args(["--workers", str(workers)]))
    checked = 0
    for k, spec in enumerate(s for s in specs if s.name == "gait_sim"):
        # worker k draws its noise from seed + 1000 k: the launcher's offset, on the node's default
        assert spec.params["seed"] - 1000 * k == _declared_defaults(spec, ros_context)["seed"]
    for spec in specs:
        declared = _declared_defaults(spec, ros_context)
        launcher = {name: value for name, value in spec.params.items()
                    if name not in LAUNCHER_DECIDES and not (spec.name == "gait_sim" and name == "seed")}
        assert launcher == {name: declared[name] for name in launcher}, spec.label
        checked += len(launcher)
    assert checked >= 10          # the sims' stream rates, noise, initial gait, threshold, format, ...


def test_every_sim_option_of_the_graph_maps_to_a_parameter_of_the_sim():
    """The graph's sim options reach the node as parameters of the same name (so the test above
    covers them): --initial-gait, --noise, --seed, --real-time-factor and the three rates."""
    from gait_optimizer_node.graph import build_parser, node_specs

    args = build_parser().parse_args([])
    sim = next(s for s in node_specs(args) if s.name == "gait_sim")
    for option in ("initial_gait", "noise", "seed", "real_time_factor", "publish_rate", "joint_states_rate",
                   "tf_rate"):
        assert sim.params[option] == getattr(args, option), option
