"""``ros2 run gait_optimizer_node graph``: the whole node graph, in one process or a process per node.

Starts ``--workers`` gait_sim_node workers (namespace ``/`` for one worker, ``/sim0``,
``/sim1``, ... for a pool), the mocap preprocessor (the built-in normative human reference,
or ``--reference FILE...``), the stability monitor, the run recorder and the OptimizeGait action
server, and keeps them up until Ctrl-C (or SIGTERM), then shuts every node down cleanly (an
optimisation in progress is closed and its bag finalised).

Two layouts, one table of nodes and parameters (:func:`node_specs`), so they cannot drift:

- ``--processes`` (the default): each node in a process of its own, the node's own executable
  (``sim``, ``preprocessor``, ``monitor``, ``optimizer``; the run recorder lives in the
  optimizer's process), the way ``launch/graph.launch.py`` starts them on a full ROS 2 install.
  The launcher supervises them (:func:`run_processes`): a child that dies is logged with its exit
  code; if the optimizer dies, everything is stopped and the launcher exits 1. On SIGINT /
  SIGTERM (the handlers only set a flag, ``gait_sim_node.spin``) it sends every child one
  SIGINT, waits up to ``STOP_TIMEOUT_S``, then SIGTERM, then SIGKILL, and exits 0 after a clean
  stop. Each child is the leader of a process group of its own, so a terminal's Ctrl-C reaches
  the launcher only and each node gets exactly one SIGINT; a child gets SIGTERM should the
  launcher itself be killed (``PR_SET_PDEATHSIG``).
- ``--single-process``: every node in this process, an executor per node in its own thread
  (:class:`GraphExecutors`); what the integration tests use (:func:`make_nodes`). In one
  process every node shares one GIL: ``benchmarks/bench_graph.py`` (2026-12-25, quiet machine,
  12 candidates x 5 runs, best of 3 rounds) measured 2 workers at 3.29 evaluations/s with a
  process per node against 2.40 in one process, 1 worker at 2.01 against 1.75.
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import signal
import subprocess
import sys
import time

from gait_optimizer_node.executors import GraphExecutors  # noqa: F401 (graph.GraphExecutors)
from gait_sim_node import spin
# the nodes' own defaults (one place each; light modules: numpy at most)
from gait_sim_node.method import SEQUENCE_CYCLES
from mocap_preprocessor_node.options import DEFAULT_FORMAT, FORMATS
from gait_sim_node.sim_params import (DEFAULT_INITIAL_GAIT, DEFAULT_JOINT_STATES_RATE_HZ, DEFAULT_NOISE_SCALE,
                                      DEFAULT_PUBLISH_RATE_HZ, DEFAULT_REAL_TIME_FACTOR, DEFAULT_SEED,
                                      DEFAULT_TF_RATE_HZ)
from stability_monitor_node.regularity import DEFAULT_THRESHOLD

PROG = "ros2 run gait_optimizer_node graph"
#: The layout of ``graph`` without --processes / --single-process (see the module doc).
DEFAULT_SINGLE_PROCESS = False
#: Simulator workers of the graph (and evaluation processes of ``experiment`` and ``margin``): one
#: per core of the 2-core machines this was built on.
DEFAULT_WORKERS = 2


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
                                        "monitor, optimizer + recorder) until Ctrl-C (or SIGTERM): a process "
                                        "per node (default) or all in one process.")
    mode = p.add_mutually_exclusive_group()
    mode.add_argument("--processes", dest="single_process", action="store_false",
                      help="each node in a process of its own, supervised by this launcher"
                           + ("" if DEFAULT_SINGLE_PROCESS else " (default)"))
    mode.add_argument("--single-process", dest="single_process", action="store_true",
                      help="every node in this process, an executor per node (the integration tests' layout)"
                           + (" (default)" if DEFAULT_SINGLE_PROCESS else ""))
    p.set_defaults(single_process=DEFAULT_SINGLE_PROCESS)
    p.add_argument("--workers", type=_workers, default=DEFAULT_WORKERS, help="simulator workers evaluating candidates in parallel")
    p.add_argument("--reference", nargs="*", default=[], metavar="FILE",
                   help="human recordings (BVH / MVNX); default: the built-in normative human gait")
    p.add_argument("--format", default=DEFAULT_FORMAT, choices=FORMATS, help="format of --reference files")
    p.add_argument("--cycles", type=int, default=SEQUENCE_CYCLES, help="gait cycles K of the human sequences")
    p.add_argument("--initial-gait", default=DEFAULT_INITIAL_GAIT, help="'cpg' or a HOAP-2 CSV motion file")
    p.add_argument("--seed", type=int, default=DEFAULT_SEED, help="seed of the simulation noise of the workers")
    p.add_argument("--noise", type=float, default=DEFAULT_NOISE_SCALE, help="simulation noise scale (0 = deterministic)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="regularity threshold g of the stability monitor")
    p.add_argument("--bag-dir", default="", help="where optimisation runs are recorded (default: bags/)")
    p.add_argument("--real-time-factor", type=float, default=DEFAULT_REAL_TIME_FACTOR, help="0 = simulate as fast as possible")
    p.add_argument("--publish-rate", type=float, default=DEFAULT_PUBLISH_RATE_HZ,
                   help="Hz (sim time) of the workers' per-sample /foot_pressure (and /joint_states unless "
                        "--joint-states-rate is set); 0 = no streams. Verdicts come from "
                        "/foot_pressure_series (one message per run) whatever the rate")
    p.add_argument("--joint-states-rate", type=float, default=DEFAULT_JOINT_STATES_RATE_HZ,
                   help="Hz (sim time) of the workers' /joint_states; default 0 = --publish-rate (the sim's "
                        "joint_states_rate default), so --publish-rate 0 turns both streams off")
    p.add_argument("--tf-rate", type=float, default=DEFAULT_TF_RATE_HZ,
                   help="Hz (sim time) of the workers' link poses on /tf (with the latched "
                        "<ns>/robot_description: what RViz2 / Foxglove draw); 0 = off")
    p.add_argument("--external-workers", nargs="*", default=[], metavar="NS",
                   help="namespaces or patterns ('/sim2', '/lab*', '*') of sim workers started outside the "
                        "graph (e.g. on another host): the graph's monitor judges them, its recorder records "
                        "them and the optimizer uses them, as they appear (README: Worker pool)")
    p.add_argument("--bag-format", default=None, choices=("mcap", "sqlite3"),
                   help="storage of the recorder's bags (its bag_format parameter); default: the "
                        "recorder's, mcap, or --ros-args -p bag_format:=...")
    return p


@dataclasses.dataclass(frozen=True)
class NodeSpec:
    """One node of the graph: which executable runs it, in which namespace, with which parameters.

    ``executable`` None: the node is created inside the process of the node named ``host``
    (the run recorder, in the optimizer's process). ``params``: parameter name -> value, typed
    as the node declares it (int, float, str, list of str).
    """
    name: str
    package: str
    executable: "str | None"
    namespace: str = ""
    params: dict = dataclasses.field(default_factory=dict)
    host: str = ""

    @property
    def label(self) -> str:
        """The node's full name, e.g. ``/sim0/gait_sim``."""
        return f"{self.namespace.rstrip('/')}/{self.name}"


def node_specs(args) -> list:
    """The graph's nodes and their parameters, used by both layouts (and the launch file):
    the sim workers, the preprocessor, the monitor, the recorder and the optimizer, in that order."""
    namespaces = worker_namespaces(args.workers)
    specs = []
    for k, ns in enumerate(namespaces):
        specs.append(NodeSpec("gait_sim", "gait_sim_node", "sim", ns, {
            "initial_gait": str(args.initial_gait),
            "seed": int(args.seed) + 1000 * k,
            "noise": float(args.noise),
            "real_time_factor": float(args.real_time_factor),
            "publish_rate": float(args.publish_rate),
            "joint_states_rate": float(args.joint_states_rate),
            "tf_rate": float(args.tf_rate),
        }))
    # [""] = no file (the built-in reference): an empty list would be typed BYTE_ARRAY by rclpy.
    specs.append(NodeSpec("mocap_preprocessor", "mocap_preprocessor_node", "preprocessor", "", {
        "format": str(args.format), "cycles": int(args.cycles),
        "input_files": [str(f) for f in args.reference] or [""]}))
    # one sim_namespaces list for the monitor, the recorder and the optimizer (namespaces and
    # patterns alike, gait_sim_node.namespaces): an external worker is judged, recorded and used
    external = [ns for ns in getattr(args, "external_workers", None) or [] if ns not in namespaces]
    watched = list(namespaces) + external
    specs.append(NodeSpec("stability_monitor", "stability_monitor_node", "monitor", "", {
        "threshold": float(args.threshold), "sim_namespaces": watched}))
    recorder = {"sim_namespaces": watched}
    if getattr(args, "bag_format", None):
        recorder["bag_format"] = str(args.bag_format)
    specs.append(NodeSpec("run_recorder", "gait_recorder", None, "", recorder, host="gait_optimizer"))
    specs.append(NodeSpec("gait_optimizer", "gait_optimizer_node", "optimizer", "", {
        "sim_namespaces": watched, "bag_dir": str(args.bag_dir)}))
    return specs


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


def make_nodes(args, context=None, only=None) -> list:
    """The graph's nodes in this process (not yet added to an executor), from :func:`node_specs`;
    the optimizer, last, records through the recorder made before it. ``only``: the node names
    to make (default all), e.g. the recorder and the optimizer beside the other nodes' processes."""
    from rclpy.parameter import Parameter

    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_recorder.recorder_node import RunRecorder
    from gait_sim_node.sim_node import SimNode
    from mocap_preprocessor_node.preprocessor_node import PreprocessorNode
    from stability_monitor_node.monitor_node import StabilityMonitor

    classes = {"gait_sim": SimNode, "mocap_preprocessor": PreprocessorNode,
               "stability_monitor": StabilityMonitor, "run_recorder": RunRecorder}
    common = {"context": context} if context is not None else {}
    nodes, recorder = [], None
    for spec in node_specs(args):
        if only is not None and spec.name not in only:
            continue
        overrides = [Parameter(k, value=v) for k, v in spec.params.items()]
        if spec.namespace:
            common_ns = {**common, "namespace": spec.namespace}
        else:
            common_ns = dict(common)
        if spec.name == "gait_optimizer":
            node = OptimizerNode(recorder=recorder, parameter_overrides=overrides, **common_ns)
        else:
            node = classes[spec.name](parameter_overrides=overrides, **common_ns)
            if spec.name == "run_recorder":
                recorder = node
        nodes.append(node)
    return nodes


# ---- a process per node ---------------------------------------------------------------------
#: After the SIGINT to every child: how long to wait before SIGTERM, and after SIGTERM before SIGKILL.
STOP_TIMEOUT_S = 10.0
TERM_TIMEOUT_S = 5.0
#: The child whose death ends the graph (it serves /optimize_gait and holds the recording).
ESSENTIAL = "gait_optimizer"


def yaml_value(value) -> str:
    """A parameter value as ``-p name:=VALUE`` text that rcl parses back to the same type
    (strings quoted, so that "1" stays a string; floats always with a point)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isnan(value):
            return ".nan"
        if math.isinf(value):
            return ".inf" if value > 0 else "-.inf"
        text = repr(value)
        return text if any(c in text for c in ".eE") else text + ".0"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(yaml_value(v) for v in value) + "]"
    raise TypeError(f"unsupported parameter value {value!r}")


def ros_args_of(argv: list) -> list:
    """The ROS arguments of ``argv`` (every ``--ros-args ... [--]`` segment, ``--ros-args`` kept)."""
    out, inside = [], False
    for arg in argv:
        if arg == "--ros-args":
            inside = True
            out.append(arg)
        elif inside and arg == "--":
            inside = False
        elif inside:
            out.append(arg)
    return out


def entry_point(package: str, executable: str) -> str:
    """``module:function`` of a console script, from the package's installed metadata."""
    from importlib.metadata import PackageNotFoundError, distribution
    try:
        for ep in distribution(package).entry_points:
            if ep.group == "console_scripts" and ep.name == executable:
                return ep.value
    except PackageNotFoundError:
        pass
    raise RuntimeError(f"no executable {executable!r} in package {package!r} (is the workspace built and sourced?)")


#: The child's program. SIGINT / SIGTERM arrive blocked (set by the launcher before exec, so one
#: sent during interpreter start-up stays pending) and are unblocked once spin's flag-only
#: handlers are in place, before the node module's imports (as ``spin.launch`` does). Those
#: imports take seconds (MuJoCo, SciPy; five processes importing at once on 2 cores) and cannot
#: be interrupted; a process asked to stop before its ``main()`` holds nothing yet, so a watcher
#: thread that polls the flag meanwhile ends it at once (exit 0). From ``main()`` on, spin's
#: clean shutdown applies.
CHILD_CODE = """\
import importlib, os, signal, sys, threading, time
from gait_sim_node import spin
spin.install_signal_handlers()
signal.pthread_sigmask(signal.SIG_UNBLOCK, spin.HANDLED)
importing = [True]
def _watch():
    while importing[0]:
        if spin.stop_requested():
            os._exit(0)
        time.sleep(0.05)
threading.Thread(target=_watch, name="stop-while-importing", daemon=True).start()
module, _, name = {target!r}.partition(":")
main = getattr(importlib.import_module(module), name)
importing[0] = False
sys.argv[0] = {prog!r}
sys.exit(main())
"""


def process_commands(args, ros_args=()) -> list:
    """``(spec, argv)`` for every process of the graph: the node's executable (its entry point,
    run through ``gait_sim_node.spin.launch``) with ``--ros-args`` for its namespace and the
    parameters of :func:`node_specs` (a hosted node's parameters go to its host's process).
    ``ros_args``: the launcher's own ROS arguments, passed to every process first (so the
    table's values win, as they do in one process)."""
    specs = node_specs(args)
    hosted = {}
    for spec in specs:
        if spec.executable is None:
            hosted.setdefault(spec.host, []).append(spec)
    out = []
    for spec in specs:
        if spec.executable is None:
            continue
        params = {}
        for extra in hosted.get(spec.name, []):
            params.update(extra.params)
        params.update(spec.params)
        argv = [sys.executable, "-c", CHILD_CODE.format(prog=f"ros2 run {spec.package} {spec.executable}",
                                                        target=entry_point(spec.package, spec.executable))]
        argv += list(ros_args)
        argv += ["--ros-args"]
        if spec.namespace:
            argv += ["-r", f"__ns:={spec.namespace}"]
        for name, value in params.items():
            argv += ["-p", f"{name}:={yaml_value(value)}"]
        out.append((spec, argv))
    return out


def _log(text: str) -> None:
    print(f"[graph] {text}", file=sys.stderr, flush=True)


def _child_setup(parent_pid: int):
    """The launcher's pre-exec set-up of a child: SIGINT / SIGTERM blocked (see CHILD_CODE),
    SIGTERM when the launcher dies (Linux)."""
    try:
        import ctypes
        libc = ctypes.CDLL(None, use_errno=True)
    except OSError:
        libc = None

    def setup():
        signal.pthread_sigmask(signal.SIG_BLOCK, spin.HANDLED)
        if libc is not None:
            libc.prctl(1, signal.SIGTERM)        # PR_SET_PDEATHSIG
        if os.getppid() != parent_pid:           # the launcher died before prctl
            os._exit(1)
    return setup


class Child:
    """One supervised node process."""

    def __init__(self, spec: NodeSpec, argv: list, setup):
        self.spec = spec
        self.proc = subprocess.Popen(argv, stdin=subprocess.DEVNULL, process_group=0, preexec_fn=setup)
        self.returncode = None
        self.stopping = False           # we asked it to stop

    @property
    def pid(self) -> int:
        return self.proc.pid

    def poll(self):
        if self.returncode is None:
            self.returncode = self.proc.poll()
        return self.returncode

    def signal(self, sig: int) -> None:
        if self.poll() is None:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass


def stop_children(children, stop_timeout_s: float = STOP_TIMEOUT_S, term_timeout_s: float = TERM_TIMEOUT_S,
                  poll_s: float = 0.05) -> bool:
    """SIGINT to every live child, up to ``stop_timeout_s`` for them to end (a second signal to
    the launcher cuts it short), then SIGTERM, ``term_timeout_s``, then SIGKILL. True when every
    child ended on the SIGINT alone."""
    for c in children:
        c.stopping = c.poll() is None
        c.signal(signal.SIGINT)
    count = spin.SIGNALS.count

    def wait(timeout_s):
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if all([c.poll() is not None for c in children]):     # (a list: reap every child)
                return True
            if spin.SIGNALS.count > max(count, 1):    # another Ctrl-C / SIGTERM: escalate now
                return False
            time.sleep(poll_s)
        return all([c.poll() is not None for c in children])

    if wait(stop_timeout_s):
        return True
    late = [c for c in children if c.poll() is None]
    _log("still running after SIGINT, sending SIGTERM: " + ", ".join(c.spec.label for c in late))
    for c in late:
        c.signal(signal.SIGTERM)
    count = spin.SIGNALS.count
    if not wait(term_timeout_s):
        for c in children:
            if c.poll() is None:
                _log(f"{c.spec.label} (pid {c.pid}) still running after SIGTERM: SIGKILL")
                c.signal(signal.SIGKILL)
    for c in children:
        c.proc.wait()
        c.poll()
    return False


def run_processes(args, ros_args=(), poll_s: float = 0.1) -> int:
    """Start a process per node (:func:`process_commands`), supervise them until SIGINT /
    SIGTERM or the optimizer's death, then stop them all (:func:`stop_children`). Exit code 0
    after a clean stop, 1 when a child died unexpectedly or had to be terminated."""
    spin.install_signal_handlers(force_exit=False)      # the launcher escalates itself
    commands = process_commands(args, ros_args)
    setup = _child_setup(os.getpid())
    children, failed = [], False
    try:
        for spec, argv in commands:
            if spin.stop_requested():
                break
            children.append(Child(spec, argv, setup))
        if not spin.stop_requested():
            _log(f"graph started: {len(children)} processes ("
                 + ", ".join(f"{c.spec.label} pid {c.pid}" for c in children)
                 + "); send goals with `ros2 run gait_optimizer_node optimize`; Ctrl-C to stop")
        while not spin.stop_requested():
            for c in children:
                if c.returncode is None and c.poll() is not None:
                    failed = True
                    _log(f"{c.spec.label} (pid {c.pid}) exited unexpectedly with code {c.returncode}")
                    if c.spec.name == ESSENTIAL:
                        _log("the optimizer is gone: stopping the graph")
            if any(c.spec.name == ESSENTIAL and c.returncode is not None for c in children) \
                    or all(c.returncode is not None for c in children):
                break
            time.sleep(poll_s)
    finally:
        clean = stop_children(children)
    for c in children:
        if c.stopping and c.returncode != 0:
            _log(f"{c.spec.label} (pid {c.pid}) ended with code {c.returncode}")
    return 0 if clean and not failed and all(c.returncode == 0 for c in children) else 1


def main(argv=None) -> int:
    """``ros2 run gait_optimizer_node graph [options] [--ros-args ...]``: exit code 0 after Ctrl-C /
    SIGTERM, 2 for bad options or parameters (one line), 1 when the graph cannot start or (a
    process per node) a node died (``gait_sim_node.spin.run_main``, :func:`run_processes`)."""
    argv = sys.argv if argv is None else ["graph", *argv]
    parser = build_parser()
    spin.install_signal_handlers(force_exit=False)
    try:
        opts = parser.parse_args(spin.non_ros_args(argv)[1:])
    except spin.UsageError as exc:
        print(f"{PROG}: {exc}", file=sys.stderr)
        return 2
    if not opts.single_process:
        try:
            return run_processes(opts, ros_args_of(argv[1:]))
        except RuntimeError as exc:
            print(f"{PROG}: cannot start: {exc}", file=sys.stderr)
            return 1

    def make(args):
        nodes = make_nodes(args)
        nodes[-1].get_logger().info(f"graph up: {len(nodes)} nodes in one process; send goals with "
                                    "`ros2 run gait_optimizer_node optimize`; Ctrl-C to stop")
        return nodes

    return spin.run_main(PROG, make, argv, parser=parser, runner=GraphExecutors)


if __name__ == "__main__":
    sys.exit(main())
