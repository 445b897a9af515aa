"""The ``/optimize_gait`` action server (``ros2 run gait_optimizer_node optimizer``).

One goal at a time. For a goal it takes the robot's initial gait (``/robot_gait``) and the
human reference (``/human_reference``), both transient-local, runs the requested optimiser
(:mod:`gait_optimizer_node.optimizers`) and judges every candidate on the simulator pool:
the candidate gait (Eq. 3) goes to an ``<ns>/execute_gait`` server, the verdict comes from
``/stability_verdict`` (the trial verdict, ``repetition == -1``, of that trial id). Independent
candidates run in parallel, one per sim worker. Feedback every iteration; a cancel returns
the best stable gait so far. Every goal is recorded to ``<bag_dir>/<run-name>/``.

The pool (:mod:`gait_optimizer_node.worker_pool`): the workers are discovered at run time, in
any namespace matching ``sim_namespaces`` (default ``["*"]``: every ``execute_gait`` server of
the ROS domain, also on other hosts and also those started after the optimizer), and a trial
whose worker dies or stops answering is re-dispatched to another worker; the result message and
the run's ``summary.txt`` list each re-dispatch, and the bag keeps every verdict.

Parameters: ``sim_namespaces`` (string[], ``["*"]``: namespaces or fnmatch patterns, ``""`` =
root; an empty list = ``["*"]``), ``bag_dir``, ``verdict_timeout_s`` (60: wall s to wait for a
trial's verdict after its result), ``worker_timeout_s`` (0 = auto: 4 x the slowest run seen,
at least 10 s; wall s without a sign of life from a worker before its trial is re-dispatched),
``worker_wait_s`` (30: wall s a goal waits for a usable worker).

Stopping: Ctrl-C (the context ends) or ``destroy_node`` stops an optimisation in progress at
once (:meth:`OptimizerNode.stopping`): the waits in ``wait_references`` / ``evaluate_gaits``
see it, running trials are cancelled and the goal is aborted with the best gait so far.

References: every /robot_gait and /human_reference message is checked when it arrives
(:mod:`gait_optimizer_node.references`: NaN / inf, empty, walking joints missing, duplicated or
unknown, points of the wrong length, times not increasing, human and robot not lining up). The
last good message of each is kept; while the latest one is bad, goals are rejected (the error log
names the reason) and the server stays up; good data makes goals acceptable again. A goal that
arrives before any reference (start-up) is accepted and waits for them (``wait_references``).

Threading: the execute callback is a coroutine that runs the optimisation on a thread of its own
(``gait_sim_node.spin.run_in_thread``), so the node's SingleThreadedExecutor serves the pool's
action clients, the verdicts and cancel requests meanwhile; that thread sleeps until a result or
a verdict wakes it (``WorkerPool.wake``). ``destroy_node`` waits for it (at most
``GOAL_STOP_WAIT_S``).
"""
from __future__ import annotations

import datetime as _dt
import os
import pathlib
import threading
import time

from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.action import ExecuteGait, OptimizeGait
from gait_interfaces.msg import OptimizationProgress, StabilityVerdict
from gait_sim_node.namespaces import declare_sim_namespaces
from gait_sim_node.qos import EVENT_QOS, LATCHED_QOS
from gait_optimizer_node import worker_pool
from gait_optimizer_node.executors import GraphExecutors
from gait_optimizer_node.goals import GoalError, resolve_goal
from gait_optimizer_node.optimizers import OptimizationCancelled
from gait_optimizer_node.problem import Evaluation
from gait_recorder.recorder_node import RunRecorder
from gait_optimizer_node.references import HUMAN_TOPIC, ROBOT_TOPIC, ReferenceState
from gait_optimizer_node.run import OptimizationRun, end_goal

VERDICT_QOS = EVENT_QOS
#: Seconds a finished goal's handle (its request and result, the optimised gait) stays in the
#: server. rclpy's default, 900 s, kept every goal of the last 15 minutes in memory
#: (benchmarks/soak.py); clients ask for the result when the goal is accepted, so they lose nothing.
RESULT_TIMEOUT_S = 60
#: Seconds ``destroy_node`` waits for a running goal's thread to stop (it cancels its trials,
#: closes its recording and aborts the goal; a trial in flight ends within one run).
GOAL_STOP_WAIT_S = 10.0


def default_bag_dir() -> pathlib.Path:
    root = os.environ.get("GAIT_PROJECT_ROOT")
    return pathlib.Path(root) / "bags" if root else pathlib.Path.cwd() / "bags"


class OptimizerNode(Node):
    def __init__(self, recorder, **kwargs):
        """``recorder``: the graph's RunRecorder node (gait_recorder), spun beside this one; each
        goal's run is recorded through it. ``kwargs`` go to ``rclpy.node.Node``."""
        super().__init__("gait_optimizer", **kwargs)
        self._patterns = declare_sim_namespaces(self, "to use (their execute_gait servers)", read_only=False)
        self.declare_parameter("bag_dir", "", ParameterDescriptor(
            description="where runs are recorded (default: $GAIT_PROJECT_ROOT/bags or ./bags)"))
        self.declare_parameter("verdict_timeout_s", 60.0, ParameterDescriptor(
            description="wall seconds to wait for a trial's /stability_verdict after its ExecuteGait result"))
        self.declare_parameter("worker_timeout_s", 0.0, ParameterDescriptor(
            description="wall seconds without a sign of life (goal response, run feedback, result) from a worker "
                        "before its trial is re-dispatched; 0 = 4 x the slowest run seen (>= 10 s; 60 s before any run)"))
        self.declare_parameter("worker_wait_s", 30.0, ParameterDescriptor(
            description="wall seconds a goal waits for a usable sim worker (and, at its start, for every listed one)"))
        bag_dir = self.get_parameter("bag_dir").value
        self._bag_dir = pathlib.Path(bag_dir) if bag_dir else default_bag_dir()
        self._verdict_timeout_s = float(self.get_parameter("verdict_timeout_s").value)
        if self._verdict_timeout_s <= 0:
            raise ValueError("verdict_timeout_s must be > 0")
        self._worker_timeout_s = float(self.get_parameter("worker_timeout_s").value)
        self._worker_wait_s = float(self.get_parameter("worker_wait_s").value)
        if self._worker_timeout_s < 0 or self._worker_wait_s <= 0:
            raise ValueError("worker_timeout_s must be >= 0 and worker_wait_s > 0")

        self._cb = ReentrantCallbackGroup()
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._goal_lock = threading.Lock()        # held by the thread that runs a goal
        self._references = ReferenceState()
        self._verdicts: dict[str, StabilityVerdict] = {}
        self._expected_trials: set[str] = set()   # trial ids evaluate_gaits is waiting for
        self._busy = False
        self.recorder = recorder
        self.pool = worker_pool.WorkerPool(
            self, self._patterns, callback_group=self._cb,
            ignore_subscribers=[(recorder.get_name(), recorder.get_namespace())])

        self.create_subscription(JointTrajectory, "/robot_gait", self._on_robot_gait, LATCHED_QOS,
                                 callback_group=self._cb)
        self.create_subscription(JointTrajectory, "/human_reference", self._on_human_reference, LATCHED_QOS,
                                 callback_group=self._cb)
        self.create_subscription(StabilityVerdict, "/stability_verdict", self._on_verdict, VERDICT_QOS,
                                 callback_group=self._cb)
        self._progress_pub = self.create_publisher(OptimizationProgress, "/optimization_progress", VERDICT_QOS)
        self._server = ActionServer(
            self, OptimizeGait, "/optimize_gait", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=MutuallyExclusiveCallbackGroup(), result_timeout=RESULT_TIMEOUT_S)
        self.get_logger().info(f"optimize_gait ready; sim workers: namespaces matching "
                               f"{[worker_pool.label(p) for p in self._patterns]} (discovered at run time); "
                               f"bags in {self._bag_dir}")

    # ---- stopping -----------------------------------------------------------------------
    def stopping(self) -> bool:
        """True once the node is being destroyed or its context has ended (Ctrl-C)."""
        return self._stop.is_set() or not self.context.ok()

    def should_stop(self, goal_handle) -> bool:
        """The goal was cancelled or the node is stopping: every wait of a goal polls this."""
        return self.stopping() or goal_handle.is_cancel_requested

    def destroy_node(self):
        """Stop a goal in progress (``stopping``), then destroy the action server and the pool's
        clients, which ``Node.destroy_node`` leaves alone (they hold the node's handle: the node
        stayed in the ROS graph after it was destroyed, for as long as the process lived)."""
        self._stop.set()
        if self._goal_lock.acquire(timeout=GOAL_STOP_WAIT_S):   # the goal's thread has seen it
            self._goal_lock.release()
        self._server.destroy()
        self.pool.destroy()
        return super().destroy_node()

    # ---- topics -------------------------------------------------------------------------
    def _on_robot_gait(self, msg):
        self._on_reference(ROBOT_TOPIC, msg)

    def _on_human_reference(self, msg):
        self._on_reference(HUMAN_TOPIC, msg)

    def _on_reference(self, topic: str, msg: JointTrajectory):
        with self._lock:
            reason = self._references.update(topic, msg)
        if reason is not None:
            self.get_logger().error(f"refused a {topic} message (goals are rejected until good data "
                                    f"arrives): {reason}")

    def references(self):
        """``(pair, reason)``: the (robot, human) JointTrajectory messages when both are good and
        line up, else None; ``reason``: why they cannot be used (None if usable or not yet in)."""
        with self._lock:
            return self._references.status()

    def _on_verdict(self, msg: StabilityVerdict):
        # Only verdicts of trials this node waits for: those of other clients' trials (ExecuteGait
        # goals sent straight to a worker) would otherwise pile up here for ever.
        if msg.repetition == -1:
            with self._lock:
                if msg.trial_id in self._expected_trials:
                    self._verdicts[msg.trial_id] = msg
                    self.pool.wake()

    # ---- goals --------------------------------------------------------------------------
    def _on_goal(self, goal: OptimizeGait.Goal):
        try:
            resolve_goal(goal)
        except GoalError as exc:
            self.get_logger().error(f"rejected OptimizeGait goal: {exc}")
            return GoalResponse.REJECT
        with self._lock:
            _, reason = self._references.status()
            if reason is not None:
                self.get_logger().error(f"rejected OptimizeGait goal: the references cannot be used: {reason}")
                return GoalResponse.REJECT
            if self._busy:
                self.get_logger().error("rejected OptimizeGait goal: another optimisation is running (one at a time)")
                return GoalResponse.REJECT
            self._busy = True
        return GoalResponse.ACCEPT

    def wait_references(self, goal_handle, timeout_s: float = 60.0):
        """(/robot_gait, /human_reference) once both are in, checked and lining up
        (``references.ReferenceState``). RuntimeError with the reason at once when the latest
        message of a topic was refused, or when no usable pair arrives within ``timeout_s``;
        OptimizationCancelled when the goal is cancelled or the node stops meanwhile."""
        deadline = time.monotonic() + timeout_s
        reason, absent = None, []
        while time.monotonic() < deadline:
            with self._lock:
                pair, reason = self._references.status()
                absent = self._references.absent()
                refused = self._references.refused()
            if pair is not None:
                return pair
            if refused is not None:
                raise RuntimeError(f"the references cannot be used: {refused}")
            if self.should_stop(goal_handle):
                raise OptimizationCancelled()
            time.sleep(0.05)
        raise RuntimeError(f"no usable /robot_gait and /human_reference within {timeout_s:.0f} s "
                           f"({reason or 'missing: ' + ', '.join(absent)}; are gait_sim_node and "
                           "mocap_preprocessor_node running?)")

    async def _execute(self, goal_handle):
        from gait_sim_node.spin import run_in_thread
        return await run_in_thread(self, self._execute_blocking, goal_handle, name="optimize_gait")

    def _execute_blocking(self, goal_handle):
        with self._goal_lock:
            return self._run_goal(goal_handle)

    def _run_goal(self, goal_handle):
        try:
            return OptimizationRun(self, goal_handle).execute()
        except OptimizationCancelled:
            # cancelled or stopped outside the optimiser's loop (waiting for the references or the
            # workers, the initial gait's evaluation, the final verification): no result gait
            self.get_logger().info("optimisation cancelled before it had a result")
            end_goal(goal_handle, canceled=True)
            return OptimizeGait.Result(message="cancelled before the optimisation had a result"
                                       + ("" if goal_handle.is_cancel_requested else " (the node is stopping)"))
        except Exception as exc:  # the server stays up; the client gets the reason
            self.get_logger().error(f"optimisation failed: {exc}")
            end_goal(goal_handle, canceled=False)
            return OptimizeGait.Result(message=f"failed: {exc}")
        finally:
            self.stop_recording()
            with self._lock:
                self._busy = False

    # ---- recording ----------------------------------------------------------------------
    def start_recording(self, run_name: str) -> pathlib.Path:
        """Open the bag ``<bag_dir>/<run_name>`` (a time suffix if it exists) in the recorder;
        returns its path. Called by a goal's run (``run.OptimizationRun``), graph_eval, benchmarks."""
        path = self._bag_dir / run_name
        if path.exists():
            path = self._bag_dir / f"{run_name}_{_dt.datetime.now():%H%M%S%f}"
        return self.recorder.start(path)

    def stop_recording(self) -> None:
        """Close the open bag, if any (idempotent)."""
        self.recorder.stop()

    # ---- candidate evaluation on the worker pool ------------------------------------------
    def wait_for_workers(self, goal_handle) -> int:
        """Usable workers once one is (and every listed namespace is, or ``worker_wait_s`` has
        passed); RuntimeError when none is usable within ``worker_wait_s``."""
        count = self.pool.wait(lambda: self.should_stop(goal_handle), self._worker_wait_s)
        if count == 0:
            raise RuntimeError(f"no usable ExecuteGait server within {self._worker_wait_s:.0f} s "
                               f"(namespaces {[worker_pool.label(p) for p in self._patterns]}; seen: "
                               f"{self.pool.describe()}; is gait_sim_node running, and a stability monitor?)")
        return count

    def evaluate_gaits(self, gaits: list[JointTrajectory], trial_ids: list[str], repetitions: int,
                       seeds: list[int], goal_handle, max_workers: int = 0,
                       stabilizer: str = "none") -> list[Evaluation]:
        """Run each gait on a free sim worker (in parallel), wait for its trial verdict. A trial
        whose worker is lost runs again elsewhere under ``<trial id>-rN`` (``worker_pool``);
        the Evaluation's ``trial_id`` is the id it was judged under. OptimizationCancelled when
        the goal is cancelled or the node stops (running trials are cancelled)."""
        def expect(trial_id):                      # _on_verdict keeps verdicts of these trials only
            with self._lock:
                self._expected_trials.add(trial_id)

        def make(k):
            def goal(trial_id):                    # called as the trial is sent (a new id on re-dispatch)
                expect(trial_id)
                return ExecuteGait.Goal(trial_id=trial_id, gait=gaits[k], repetitions=repetitions,
                                        seed=int(seeds[k]) % 2**32, use_seed=True, stabilizer=stabilizer)
            return goal
        trials = [worker_pool.Trial(k, trial_ids[k], make(k)) for k in range(len(gaits))]
        done: list = []                            # (trial, ExecuteGait.Result, monotonic time)
        incidents = len(self.pool.incidents)
        stop = lambda: self.should_stop(goal_handle)  # noqa: E731
        try:
            worker_pool.run_trials(
                self.pool, trials, should_stop=stop,
                on_result=lambda trial, res: done.append((trial, res, time.monotonic())),
                max_workers=max_workers, stall_timeout_s=self._worker_timeout_s, wait_s=self._worker_wait_s)
            results: list[Evaluation | None] = [None] * len(gaits)
            while any(r is None for r in results):
                self.pool.arm()
                if stop():
                    raise OptimizationCancelled()
                for trial, res, t_result in done:
                    if results[trial.index] is not None:
                        continue
                    with self._lock:
                        verdict = self._verdicts.pop(trial.trial_id, None)
                    if verdict is None and time.monotonic() - t_result <= self._verdict_timeout_s:
                        continue
                    if verdict is None:
                        self.get_logger().warning(f"no stability verdict for {trial.trial_id}: counted unstable")
                        stable, reason, min_reg = False, "no /stability_verdict received", float("nan")
                    else:
                        stable, reason, min_reg = verdict.stable, verdict.reason, verdict.min_regularity
                    if res.falls > 0:  # the sim saw a fall: never stable, whatever the monitor heard
                        stable = False
                    results[trial.index] = Evaluation(bool(stable), reason, int(res.falls), float(min_reg),
                                                      list(res.lateral_swing), list(res.forward_distance),
                                                      trial.trial_id)
                if any(r is None for r in results):
                    self.pool.sleep(0.1)     # until a verdict arrives (_on_verdict wakes it)
            return results
        finally:
            ids = set(trial_ids) | {t.trial_id for t in trials} | {i.trial_id for i in self.pool.incidents[incidents:]}
            with self._lock:
                self._expected_trials -= ids
                for trial_id in ids:          # a verdict of a cancelled / failed / lost trial
                    self._verdicts.pop(trial_id, None)

    def publish_progress(self, msg: OptimizationProgress):
        msg.header.stamp = self.get_clock().now().to_msg()
        self._progress_pub.publish(msg)

    @property
    def worker_count(self) -> int:
        """Workers usable now (discovered, judged by a monitor, not lost)."""
        self.pool.refresh()
        return len(self.pool.usable())


def main(args=None) -> int:
    """``ros2 run gait_optimizer_node optimizer [--ros-args -p sim_namespaces:=[...] ...]``: the
    /optimize_gait server and its run recorder until Ctrl-C / SIGTERM (exit 0; an open recording
    is closed first); bad parameters: one line, exit 2 (gait_sim_node.spin)."""
    from gait_sim_node.spin import node_parser, run_main
    prog = "ros2 run gait_optimizer_node optimizer"

    def make_nodes(_opts):
        # the process's --ros-args parameters apply to both (sim_namespaces: the workers to use
        # are the ones to record)
        recorder = RunRecorder()
        return [recorder, OptimizerNode(recorder=recorder)]

    return run_main(prog, make_nodes, args, runner=GraphExecutors, parser=node_parser(
        prog, "The /optimize_gait action server (one goal at a time), recording every goal to a bag."))


if __name__ == "__main__":
    raise SystemExit(main())
