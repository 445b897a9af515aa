"""``ros2 run gait_optimizer_node graph``: the whole node graph in one process.

Starts ``--workers`` gait_sim_node workers (namespace ``/`` for one worker, ``/sim0``,
``/sim1``, ... for a pool), the mocap preprocessor (the built-in normative human reference,
or ``--reference FILE...``), the stability monitor, the run recorder and the OptimizeGait action
server, in one process (an executor per node, see GraphExecutors), and keeps them up until Ctrl-C (or SIGTERM), then shuts every node
down cleanly (an optimisation in progress is closed and its bag finalised).

There is no ros2 launch on PyPI-only machines; this launcher is also the reference for a
launch file on a full ROS 2 install (same nodes, same parameters).
"""
from __future__ import annotations

import argparse
import sys

from gait_sim_node import spin

PROG = "ros2 run gait_optimizer_node graph"


def worker_namespaces(workers: int) -> list[str]:
    """Root namespace for a single worker (DESIGN.md's topic names), /simK for a pool."""
    if workers < 1:
        raise ValueError(f"--workers must be >= 1, got {workers}")
    return [""] if workers == 1 else [f"/sim{k}" for k in range(workers)]


def _workers(text: str) -> int:
    """``--workers``: an integer >= 1 (checked before rclpy is initialised)."""
    try:
        workers = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"not an integer: {text!r}") from None
    if workers < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {workers}")
    return workers


def build_parser() -> argparse.ArgumentParser:
    """The graph's options; an error is one line (``<prog>: error: ...``), exit code 2."""
    p = spin.ArgumentParser(prog=PROG,
                            description="Run the gait optimisation graph (sim workers, preprocessor, "
                                        "monitor, optimizer) in one process until Ctrl-C (or SIGTERM).")
    p.add_argument("--workers", type=_workers, default=2, help="simulator workers evaluating candidates in parallel")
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
    p.add_argument("--publish-rate", type=float, default=25.0,
                   help="Hz (sim time) of the workers' per-sample /foot_pressure (and /joint_states unless "
                        "--joint-states-rate is set); 0 = no streams. Verdicts come from "
                        "/foot_pressure_series (one message per run) whatever the rate")
    p.add_argument("--joint-states-rate", type=float, default=25.0,
                   help="Hz (sim time) of the workers' /joint_states; 0 = --publish-rate")
    return p


#: Nodes whose callbacks block (action execute callbacks run a whole trial / optimisation)
#: and must still serve cancels and results meanwhile: they get a small thread pool.
BLOCKING_NODE_NAMES = ("gait_sim", "gait_optimizer")


class GraphExecutors:
    """Spin each node of the graph with an executor of its own, each in its own thread.

    Why not one executor for all: rclpy's MultiThreadedExecutor costs about 1-2 ms of GIL time
    per callback with many entities (the recorder drains /foot_pressure and /joint_states from a
    timer instead of one callback per sample, the monitor takes one per run, from
    /foot_pressure_series), so one shared executor slows the whole graph. A SingleThreadedExecutor per node keeps
    each wait set small; the nodes whose action callbacks block get a MultiThreadedExecutor of
    three threads.
    """

    def __init__(self, nodes, context=None):
        from rclpy.executors import MultiThreadedExecutor, SingleThreadedExecutor
        self.nodes = list(nodes)
        self.executors = []
        for node in self.nodes:
            if node.get_name() in BLOCKING_NODE_NAMES:
                ex = MultiThreadedExecutor(num_threads=3, context=context or node.context)
            else:
                ex = SingleThreadedExecutor(context=context or node.context)
            ex.add_node(node)
            self.executors.append(ex)
        self.threads = []
        self.errors = []

    def _spin(self, executor):
        try:
            executor.spin()
        except Exception as exc:  # ExternalShutdownException at shutdown, or a node's bug
            from rclpy.executors import ExternalShutdownException
            if not isinstance(exc, ExternalShutdownException):
                self.errors.append(exc)
                import traceback
                traceback.print_exc()

    def start(self) -> "GraphExecutors":
        import threading
        for node, ex in zip(self.nodes, self.executors):
            t = threading.Thread(target=self._spin, args=(ex,), name=f"spin:{node.get_name()}", daemon=True)
            t.start()
            self.threads.append(t)
        return self

    def alive(self) -> bool:
        return all(t.is_alive() for t in self.threads)

    def shutdown(self, timeout_s: float = 5.0) -> None:
        for node in self.nodes:
            stop = getattr(node, "stop", None) if node.get_name() == "run_recorder" else None
            if stop is not None:
                stop()
        for ex in self.executors:
            ex.shutdown(timeout_sec=timeout_s)
        for t in self.threads:
            t.join(timeout=timeout_s)
        for node in self.nodes:
            node.destroy_node()


def init_ros(args=None) -> None:
    """``rclpy.init`` with SIGINT / SIGTERM handlers that only set a flag (``gait_sim_node.spin``:
    a handler that calls rclpy can deadlock on a lock its own thread holds, issue 10);
    ``spin_nodes`` sees the flag and shuts everything down in order."""
    spin.install_signal_handlers()
    spin.init_ros(args)


def spin_nodes(nodes) -> int:
    """Spin ``nodes`` with GraphExecutors until SIGINT / SIGTERM or the end of the context, then
    end the context and shut every node down in order (an open recording is closed first); see
    ``gait_sim_node.spin.spin_nodes``."""
    return spin.spin_nodes(nodes, runner=GraphExecutors)


def make_nodes(args, context=None) -> list:
    """The graph's nodes (not yet added to an executor)."""
    from rclpy.parameter import Parameter

    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_optimizer_node.recorder_node import RunRecorder
    from gait_sim_node.sim_node import SimNode
    from mocap_preprocessor_node.preprocessor_node import PreprocessorNode
    from stability_monitor_node.monitor_node import StabilityMonitor

    namespaces = worker_namespaces(args.workers)
    common = {"context": context} if context is not None else {}
    nodes = []
    for k, ns in enumerate(namespaces):
        nodes.append(SimNode(namespace=ns or "/", parameter_overrides=[
            Parameter("initial_gait", value=args.initial_gait),
            Parameter("seed", value=int(args.seed) + 1000 * k),
            Parameter("noise", value=float(args.noise)),
            Parameter("real_time_factor", value=float(args.real_time_factor)),
            Parameter("publish_rate", value=float(args.publish_rate)),
            Parameter("joint_states_rate", value=float(args.joint_states_rate)),
        ], **common))
    # [""] = no file (the built-in reference): an empty list would be typed BYTE_ARRAY by rclpy.
    pre_params = [Parameter("format", value=args.format), Parameter("cycles", value=int(args.cycles)),
                  Parameter("input_files", value=list(args.reference) or [""])]
    nodes.append(PreprocessorNode(parameter_overrides=pre_params, **common))
    nodes.append(StabilityMonitor(parameter_overrides=[
        Parameter("threshold", value=float(args.threshold)),
        Parameter("sim_namespaces", value=namespaces),
    ], **common))
    recorder = RunRecorder(parameter_overrides=[Parameter("sim_namespaces", value=namespaces)], **common)
    nodes.append(recorder)
    nodes.append(OptimizerNode(recorder=recorder, parameter_overrides=[
        Parameter("sim_namespaces", value=namespaces),
        Parameter("bag_dir", value=args.bag_dir),
    ], **common))
    return nodes


def main(argv=None) -> int:
    """``ros2 run gait_optimizer_node graph [options] [--ros-args ...]``: exit code 0 after Ctrl-C /
    SIGTERM, 2 for bad options or parameters (one line), 1 when the graph cannot start
    (``gait_sim_node.spin.run_main``)."""
    def make(args):
        nodes = make_nodes(args)
        nodes[-1].get_logger().info(f"graph up: {len(nodes)} nodes; send goals with "
                                    "`ros2 run gait_optimizer_node optimize`; Ctrl-C to stop")
        return nodes

    return spin.run_main(PROG, make, sys.argv if argv is None else ["graph", *argv], parser=build_parser(),
                         runner=GraphExecutors)


if __name__ == "__main__":
    sys.exit(main())
