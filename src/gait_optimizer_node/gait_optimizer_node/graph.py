"""``ros2 run gait_optimizer_node graph``: the whole node graph in one process.

Starts ``--workers`` gait_sim_node workers (namespace ``/`` for one worker, ``/sim0``,
``/sim1``, ... for a pool), the mocap preprocessor (the built-in normative human reference,
or ``--reference FILE...``), the stability monitor and the OptimizeGait action server, all in
one MultiThreadedExecutor, and keeps them up until Ctrl-C (or SIGTERM), then shuts every node
down cleanly (an optimisation in progress is closed and its bag finalised).

There is no ros2 launch on PyPI-only machines; this launcher is also the reference for a
launch file on a full ROS 2 install (same nodes, same parameters).
"""
from __future__ import annotations

import argparse
import signal
import sys


def worker_namespaces(workers: int) -> list[str]:
    """Root namespace for a single worker (DESIGN.md's topic names), /simK for a pool."""
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    return [""] if workers == 1 else [f"/sim{k}" for k in range(workers)]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ros2 run gait_optimizer_node graph",
                                description="Run the gait optimisation graph (sim workers, preprocessor, "
                                            "monitor, optimizer) in one process until Ctrl-C.")
    p.add_argument("--workers", type=int, default=2, help="simulator workers evaluating candidates in parallel")
    p.add_argument("--reference", nargs="*", default=[], metavar="FILE",
                   help="human recordings (BVH / MVNX); default: the built-in normative human gait")
    p.add_argument("--format", default="auto", choices=("auto", "bvh", "mvnx"), help="format of --reference files")
    p.add_argument("--cycles", type=int, default=5, help="gait cycles K of the human sequences")
    p.add_argument("--initial-gait", default="cpg", help="'cpg' or a HOAP-2 CSV motion file")
    p.add_argument("--seed", type=int, default=0, help="seed of the simulation noise of the workers")
    p.add_argument("--noise", type=float, default=1.0, help="simulation noise scale (0 = deterministic)")
    p.add_argument("--threshold", type=float, default=0.5, help="regularity threshold g of the stability monitor")
    p.add_argument("--bag-dir", default="", help="where optimisation runs are recorded (default: bags/)")
    p.add_argument("--real-time-factor", type=float, default=0.0, help="0 = simulate as fast as possible")
    return p


def make_nodes(args, context=None) -> list:
    """The graph's nodes (not yet added to an executor)."""
    from rclpy.parameter import Parameter

    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_sim_node.sim_node import SimNode
    from mocap_preprocessor_node.preprocessor_node import PreprocessorNode
    from stability_monitor_node.monitor_node import StabilityMonitorNode

    namespaces = worker_namespaces(args.workers)
    common = {"context": context} if context is not None else {}
    nodes = []
    for k, ns in enumerate(namespaces):
        nodes.append(SimNode(namespace=ns or "/", parameter_overrides=[
            Parameter("initial_gait", value=args.initial_gait),
            Parameter("seed", value=int(args.seed) + 1000 * k),
            Parameter("noise", value=float(args.noise)),
            Parameter("real_time_factor", value=float(args.real_time_factor)),
        ], **common))
    nodes.append(PreprocessorNode(parameter_overrides=[
        Parameter("input_files", value=list(args.reference) or [""]),
        Parameter("format", value=args.format),
        Parameter("cycles", value=int(args.cycles)),
    ], **common))
    nodes.append(StabilityMonitorNode(parameter_overrides=[
        Parameter("threshold", value=float(args.threshold)),
        Parameter("sim_namespaces", value=namespaces),
    ], **common))
    nodes.append(OptimizerNode(parameter_overrides=[
        Parameter("sim_namespaces", value=namespaces),
        Parameter("bag_dir", value=args.bag_dir),
    ], **common))
    return nodes


def main(argv=None) -> int:
    import rclpy
    from rclpy.executors import ExternalShutdownException, MultiThreadedExecutor
    from rclpy.utilities import remove_ros_args

    args = build_parser().parse_args(remove_ros_args(sys.argv if argv is None else ["graph", *argv])[1:])
    try:
        worker_namespaces(args.workers)
    except ValueError as exc:
        print(f"graph: {exc}", file=sys.stderr)
        return 2
    rclpy.init()
    # SIGTERM (kill, CI, a supervisor) shuts down like Ctrl-C: bags are closed, nodes destroyed.
    signal.signal(signal.SIGTERM, lambda *_: rclpy.try_shutdown())
    nodes = []
    executor = None
    try:
        nodes = make_nodes(args)
        executor = MultiThreadedExecutor(num_threads=2 * len(nodes) + 2)
        for node in nodes:
            executor.add_node(node)
        nodes[-1].get_logger().info(f"graph up: {len(nodes)} nodes; send goals with "
                                    "`ros2 run gait_optimizer_node optimize`; Ctrl-C to stop")
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for node in reversed(nodes):
            stop = getattr(node, "_stop_recording", None)
            if stop is not None:
                stop()
        if executor is not None:
            executor.shutdown(timeout_sec=5.0)
        for node in nodes:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
