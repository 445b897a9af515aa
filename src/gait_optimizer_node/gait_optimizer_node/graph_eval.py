"""Stability evaluation through the ROS graph, for ``experiment --graph`` and benchmarks.

:class:`GraphEvaluator` has :class:`gait_optimizer_node.local_eval.LocalEvaluator`'s interface,
but every candidate is judged by the real graph: ``workers`` sim worker processes, the mocap
preprocessor and the stability monitor, started as the launcher starts them (``graph
--processes``: :func:`gait_optimizer_node.graph.process_commands`, supervised children), and
an :class:`OptimizerNode` (+ its run recorder) in this process that sends the candidates to the
worker pool (``evaluate_gaits``: ExecuteGait goals, /stability_verdict).

Same judgement as the offline path: each evaluation's noise seed is
``run.seed_of(seed, count, repetitions)`` (run k uses seed + k on the worker, as
``local_eval.judge`` does), so a candidate gets the same verdict, falls and lateral swing on both
paths for the same evaluator seed and stabiliser (``tests/test_paths_agree.py``,
``test/test_graph_eval.py``).

:class:`ProcessGraph` is the set-up alone (children + optimizer on an rclpy Context of its own),
shared with ``benchmarks/bench_graph.py``.
"""
from __future__ import annotations

import collections
import os
import pathlib
import tempfile

from gait_optimizer_node.goals import DEFAULT_REPETITIONS
from gait_optimizer_node.local_eval import Evaluator
from gait_optimizer_node.problem import Evaluation, GaitProblem
from gait_sim_node.method import SEQUENCE_CYCLES
from gait_sim_node.sim_params import DEFAULT_INITIAL_GAIT, DEFAULT_NOISE_SCALE
from stability_monitor_node.regularity import DEFAULT_THRESHOLD


class _Watch:
    """The goal handle the optimizer's waits poll (``OptimizerNode.should_stop``): "cancelled"
    as soon as a node process of the graph has ended, so that a dead monitor or worker stops the
    evaluation at once instead of every verdict timing out (each would count as unstable)."""

    def __init__(self, children: list) -> None:
        self.children = children

    def dead(self) -> list:
        """The children that have exited (``graph.Child``; ``returncode`` set)."""
        return [c for c in self.children if c.poll() is not None]

    @property
    def is_cancel_requested(self) -> bool:
        return bool(self.dead())


def _redirected(setup, fd: int):
    """``setup`` (the launcher's pre-exec function) preceded by pointing the child's stdout and
    stderr at ``fd``: three nodes' logs would otherwise interleave with the caller's output."""
    def child_setup():
        os.dup2(fd, 1)
        os.dup2(fd, 2)
        setup()
    return child_setup


class ProcessGraph:
    """The graph's process-per-node layout, minus the optimizer's process: the sim workers, the
    preprocessor and the monitor as supervised children (``graph.process_commands``), and the
    optimizer + run recorder here on an rclpy Context of their own, spun by GraphExecutors.

    ``args``: ``graph.build_parser().parse_args([...])``. ``log_path``: where the children's
    stdout / stderr go (appended); None = this process's. ``close()`` (or leaving the ``with``)
    stops the recording, the executors, the context and then every child (``graph.stop_children``).
    """

    def __init__(self, args, log_path: "str | pathlib.Path | None" = None) -> None:
        from gait_optimizer_node import graph
        self.args = args
        self.log_path = pathlib.Path(log_path) if log_path else None
        self.children: list = []
        self.context = None
        self.recorder = None
        self.optimizer = None
        self.runner = None
        self._closed = False
        self.handle = _Watch(self.children)
        try:
            self._start_children(graph)
            self._start_optimizer(graph)
        except BaseException:        # also a Ctrl-C during start-up: leave no process behind
            self.close()
            raise

    def _start_children(self, graph) -> None:
        setup = graph._child_setup(os.getpid())
        commands = [(spec, argv) for spec, argv in graph.process_commands(self.args) if spec.name != graph.ESSENTIAL]
        log = open(self.log_path, "ab") if self.log_path else None
        try:
            for spec, argv in commands:
                self.children.append(graph.Child(spec, argv, _redirected(setup, log.fileno()) if log else setup))
        finally:
            if log is not None:        # each child holds its own copy of the descriptor
                log.close()

    def _start_optimizer(self, graph) -> None:
        import rclpy
        from rclpy.context import Context
        from rclpy.signals import SignalHandlerOptions

        self.context = Context()
        # no rclpy signal handlers: Ctrl-C stays the caller's (a KeyboardInterrupt in the CLIs)
        rclpy.init(context=self.context, signal_handler_options=SignalHandlerOptions.NO)
        self.recorder, self.optimizer = graph.make_nodes(self.args, context=self.context,
                                                         only=("run_recorder", graph.ESSENTIAL))
        self.runner = graph.GraphExecutors([self.recorder, self.optimizer]).start()

    def failure(self) -> str:
        """One line naming the children that have exited ('' while all run), with where their log is."""
        dead = self.handle.dead()
        if not dead:
            return ""
        where = f"; their output is in {self.log_path}" if self.log_path else ""
        return ("graph node process ended: " + ", ".join(f"{c.spec.label} (exit code {c.returncode})" for c in dead)
                + where)

    def close(self) -> None:
        """Stop the recording (the bag is finalised and opens), end the context, shut the
        executors and nodes down, then stop every child. Idempotent; each step runs even if an
        earlier one failed."""
        if self._closed:
            return
        self._closed = True
        import rclpy

        from gait_optimizer_node import graph
        try:
            if self.recorder is not None:
                self.recorder.stop()
        finally:
            try:
                # the context first, as spin.spin_nodes does: each executor's spin then ends by
                # itself, before GraphExecutors.shutdown destroys what it waits on
                if self.context is not None:
                    rclpy.try_shutdown(context=self.context)
                if self.runner is not None:
                    self.runner.shutdown()
                else:                     # start-up failed before the executors existed
                    for node in (self.optimizer, self.recorder):
                        if node is not None:
                            node.destroy_node()
            finally:
                graph.stop_children(self.children)

    def __enter__(self) -> "ProcessGraph":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def stream_arguments(publish_rate: "float | None" = None, joint_states_rate: "float | None" = None,
                     tf_rate: "float | None" = None) -> list:
    """The graph's stream options (``--publish-rate``, ``--joint-states-rate``, ``--tf-rate``,
    Hz of sim time) for the rates given; None = the graph's default (the option is left out)."""
    argv = []
    for option, value in (("--publish-rate", publish_rate), ("--joint-states-rate", joint_states_rate),
                          ("--tf-rate", tf_rate)):
        if value is not None:
            argv += [option, repr(float(value))]
    return argv


def graph_arguments(workers: int, threshold: float, noise_scale: float, bag_dir: str, initial_gait: str = DEFAULT_INITIAL_GAIT,
                    reference=(), cycles: int = SEQUENCE_CYCLES, publish_rate: "float | None" = None,
                    joint_states_rate: "float | None" = None, tf_rate: "float | None" = None) -> list:
    """The graph's command line (``graph.build_parser``) for these settings. Rates in Hz of sim
    time; None = the graph's default. ``threshold``: the monitor's regularity threshold g;
    ``noise_scale``: the workers' noise scale (0 = deterministic)."""
    argv = ["--processes", "--workers", str(int(workers)), "--threshold", repr(float(threshold)),
            "--noise", repr(float(noise_scale)), "--bag-dir", str(bag_dir), "--initial-gait", str(initial_gait),
            "--cycles", str(int(cycles))]
    if reference:
        argv += ["--reference", *[str(f) for f in reference]]
    return argv + stream_arguments(publish_rate, joint_states_rate, tf_rate)


def _initial_gait_source(initial_gait) -> str:
    """The sim workers' ``initial_gait`` parameter for ``initial_gait``: a Gait made by
    ``cpg_gait`` -> 'cpg' (its parameters are checked against /robot_gait once the workers are
    up), a string ('cpg' or a HOAP-2 CSV path) as it is."""
    if isinstance(initial_gait, (str, pathlib.Path)):
        return str(initial_gait)
    if initial_gait is None or str(getattr(initial_gait, "source", "")).startswith("cpg"):
        return "cpg"
    raise ValueError("GraphEvaluator: the sim workers start from 'cpg' or a HOAP-2 CSV file; pass the file's "
                     f"path as initial_gait (got a gait from {getattr(initial_gait, 'source', '?')!r})")


def check_robot_gait(problem: GaitProblem, robot_msg) -> None:
    """RuntimeError unless the workers' /robot_gait is the problem's robot gait (joints, times
    to 1 us, positions to 1e-9 rad): candidates are blends of it (Eq. 3), and the sim takes the
    cycle period and standing pose from its own initial gait."""
    import numpy as np

    from gait_optimizer_node.conversions import trajectory_to_arrays
    names, times, positions = trajectory_to_arrays(robot_msg)
    if tuple(names) != tuple(problem.joint_names) or positions.shape != problem.robot.shape \
            or not np.allclose(times - times[0], problem.times - problem.times[0], atol=1e-6, rtol=0) \
            or not np.allclose(positions, problem.robot, atol=1e-9, rtol=0):
        raise RuntimeError("the sim workers' initial gait (/robot_gait) is not the problem's robot gait: "
                           "GraphEvaluator's initial_gait must be the gait the problem was built from")


class GraphEvaluator(Evaluator):
    """``evaluate(list of alpha (G,)) -> list[bool]`` through the ROS graph; keeps every evaluation.

    LocalEvaluator's arguments, plus (keywords): ``bag_dir`` (the optimizer's, default a new
    temporary folder), ``record`` (run name: record the whole evaluator's life to
    ``<bag_dir>/<record>/``; '' = no bag), ``publish_rate`` / ``joint_states_rate`` / ``tf_rate``
    (the workers' streams, Hz of sim time; None = the graph's defaults), ``reference`` /
    ``cycles`` (the preprocessor's human recordings; default the built-in reference), and
    ``log_path`` (the node processes' output; default ``<bag_dir>/graph_nodes.log``).
    ``workers``: sim worker processes; ``threshold``: the monitor's g.

    One per ROS domain: its workers take the graph's names (``/`` for one, ``/sim0``, ... for a
    pool), and the optimizer would use another graph's workers of those names as well.
    """

    def __init__(self, problem: GaitProblem, initial_gait, repetitions: int = DEFAULT_REPETITIONS,
                 threshold: float = DEFAULT_THRESHOLD, workers: int = 1, noise_scale: float = DEFAULT_NOISE_SCALE,
                 seed: int = 0, stabilizer: str = "none", *,
                 bag_dir: "str | pathlib.Path" = "", record: str = "", publish_rate: "float | None" = None,
                 joint_states_rate: "float | None" = None, tf_rate: "float | None" = None, reference=(),
                 cycles: int = SEQUENCE_CYCLES, log_path: "str | pathlib.Path | None" = None):
        from gait_sim_node.trial import STABILIZERS

        from gait_optimizer_node import graph
        if int(repetitions) < 1:
            raise ValueError(f"GraphEvaluator: repetitions must be >= 1, got {repetitions}")
        if int(workers) < 1:
            raise ValueError(f"GraphEvaluator: workers must be >= 1, got {workers}")
        if stabilizer not in STABILIZERS:
            raise ValueError(f"GraphEvaluator: unknown stabilizer {stabilizer!r}; expected one of {', '.join(STABILIZERS)}")
        if float(noise_scale) < 0:
            raise ValueError(f"GraphEvaluator: noise_scale must be >= 0, got {noise_scale}")
        super().__init__(problem, initial_gait, repetitions, threshold, seed)
        self.stabilizer = str(stabilizer)
        self.bag_path: "pathlib.Path | None" = None
        self._resets = collections.Counter({self.seed: 1})   # times each seed started a sequence
        bag_dir = pathlib.Path(bag_dir) if bag_dir else pathlib.Path(tempfile.mkdtemp(prefix="graph_eval_"))
        bag_dir.mkdir(parents=True, exist_ok=True)
        args = graph.build_parser().parse_args(graph_arguments(
            workers, threshold, noise_scale, str(bag_dir), _initial_gait_source(initial_gait), reference, cycles,
            publish_rate, joint_states_rate, tf_rate))
        self._graph = ProcessGraph(args, log_path or bag_dir / "graph_nodes.log")
        optimizer, handle = self._graph.optimizer, self._graph.handle
        try:
            # 120 s: on 2 cores the node processes import MuJoCo / SciPy at the same time
            robot_msg, _ = self._guarded(lambda: optimizer.wait_references(handle, timeout_s=120.0))
            check_robot_gait(problem, robot_msg)
            self._guarded(lambda: optimizer.wait_for_workers(handle))
            if record:
                self.bag_path = self._graph.optimizer.start_recording(record)
        except BaseException:
            self._graph.close()
            raise

    def _guarded(self, call):
        """``call()`` (an optimizer wait or evaluation, polling the graph's handle); a dead node
        process of the graph, which the optimizer sees as a cancel, becomes a RuntimeError naming it."""
        from gait_optimizer_node.optimizers import OptimizationCancelled
        try:
            return call()
        except OptimizationCancelled:
            failure = self._graph.failure()
            if failure:
                raise RuntimeError(f"GraphEvaluator: {failure}") from None
            raise

    def reset(self, seed: int) -> None:
        """Start a new, independent sequence of evaluations (a restart) on the same graph."""
        super().reset(seed)
        self._resets[self.seed] += 1

    def _trial_id(self) -> str:
        """``exp/<seed>/<count>``; a seed that started a sequence before gets ``exp/<seed>.<n>/...``:
        the monitor ignores a trial id it has closed already."""
        n = self._resets[self.seed]
        return f"exp/{self.seed}/{self.count}" if n <= 1 else f"exp/{self.seed}.{n}/{self.count}"

    def evaluate_full(self, alphas, repetitions: int | None = None) -> list[Evaluation]:
        """Judge each alpha (G,) with ``repetitions`` runs (default: the evaluator's), the
        candidates in parallel on the sim workers; same seeds as LocalEvaluator."""
        from gait_optimizer_node.conversions import arrays_to_trajectory
        from gait_optimizer_node.run import seed_of
        reps = self.repetitions if repetitions is None else int(repetitions)
        if reps < 1:
            raise ValueError(f"GraphEvaluator: repetitions must be >= 1, got {reps}")
        gaits, ids, seeds = [], [], []
        for a in alphas:
            gaits.append(arrays_to_trajectory(self.problem.joint_names, self.problem.times, self.problem.gait(a)))
            ids.append(self._trial_id())
            seeds.append(seed_of(self.seed, self.count, reps))
            self.count += 1
        if not gaits:
            return []
        optimizer = self._graph.optimizer
        out = self._guarded(lambda: optimizer.evaluate_gaits(gaits, ids, reps, seeds, self._graph.handle,
                                                          stabilizer=self.stabilizer))
        self.history.extend(out)
        return out

    def close(self, terminate: bool = False) -> None:
        """Stop the recording, the optimizer's executors and context and every node process
        (``ProcessGraph.close``). ``terminate`` (after an error or a Ctrl-C) changes nothing
        here: the SIGINT each process gets ends a trial in progress at once."""
        self._graph.close()
