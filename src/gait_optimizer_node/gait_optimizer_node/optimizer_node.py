"""The ``/optimize_gait`` action server (``ros2 run gait_optimizer_node optimizer``).

One goal at a time. For a goal it takes the robot's initial gait (``/robot_gait``) and the
human reference (``/human_reference``), both transient-local, runs the requested optimiser
(:mod:`gait_optimizer_node.optimizers`) and judges every candidate on the simulator pool:
the candidate gait (Eq. 3) goes to an ``<ns>/execute_gait`` server, the verdict comes from
``/stability_verdict`` (the trial verdict, ``repetition == -1``, of that trial id). Independent
candidates run in parallel, one per sim worker. Feedback every iteration; a cancel returns
the best stable gait so far. Every goal is recorded to ``<bag_dir>/<run-name>/``.

References: every /robot_gait and /human_reference message is checked when it arrives
(:mod:`gait_optimizer_node.references`: NaN / inf, empty, walking joints missing, duplicated or
unknown, points of the wrong length, times not increasing, human and robot not lining up). The
last good message of each is kept; while the latest one is bad, goals are rejected (the error log
names the reason) and the server stays up; good data makes goals acceptable again. A goal that
arrives before any reference (start-up) is accepted and waits for them (``wait_references``).

Threading: the execute callback blocks while the optimiser runs, so the node needs a
MultiThreadedExecutor (``graph`` uses one); clients and subscriptions live in a reentrant
callback group and are served by the other executor threads meanwhile.
"""
from __future__ import annotations

import datetime as _dt
import os
import pathlib
import threading
import time

from action_msgs.msg import GoalStatus
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.action import ActionClient, ActionServer, CancelResponse, GoalResponse
from rclpy.callback_groups import MutuallyExclusiveCallbackGroup, ReentrantCallbackGroup
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.action import ExecuteGait, OptimizeGait
from gait_interfaces.msg import OptimizationProgress, StabilityVerdict
from gait_optimizer_node.goals import GoalError, resolve_goal
from gait_optimizer_node.optimizers import OptimizationCancelled
from gait_optimizer_node.problem import Evaluation
from gait_optimizer_node.references import HUMAN_TOPIC, ROBOT_TOPIC, ReferenceState

LATCHED_QOS = QoSProfile(depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.TRANSIENT_LOCAL, history=HistoryPolicy.KEEP_LAST)
VERDICT_QOS = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)
#: Seconds a finished goal's handle (its request and result, the optimised gait) stays in the
#: server. rclpy's default, 900 s, kept every goal of the last 15 minutes in memory
#: (benchmarks/soak.py); clients ask for the result when the goal is accepted, so they lose nothing.
RESULT_TIMEOUT_S = 60


class Cancelled(Exception):
    """The goal was cancelled while candidates were being evaluated."""


def default_bag_dir() -> pathlib.Path:
    root = os.environ.get("GAIT_PROJECT_ROOT")
    return pathlib.Path(root) / "bags" if root else pathlib.Path.cwd() / "bags"


class OptimizerNode(Node):
    def __init__(self, recorder=None, **kwargs):
        """``recorder``: the graph's RunRecorder node; None = make one (spun by ``main``)."""
        super().__init__("gait_optimizer", **kwargs)
        self.declare_parameter("sim_namespaces", [""], ParameterDescriptor(
            description="namespaces of the gait_sim_node workers ('' = root); one execute_gait server each"))
        self.declare_parameter("bag_dir", "", ParameterDescriptor(
            description="where runs are recorded (default: $GAIT_PROJECT_ROOT/bags or ./bags)"))
        self.declare_parameter("verdict_timeout_s", 60.0, ParameterDescriptor(
            description="wall seconds to wait for a trial's /stability_verdict after its ExecuteGait result"))
        namespaces = list(self.get_parameter("sim_namespaces").value) or [""]
        self._namespaces = [ns.rstrip("/") for ns in namespaces]
        if len(set(self._namespaces)) != len(self._namespaces):
            raise ValueError(f"sim_namespaces has duplicates: {namespaces}")
        bag_dir = self.get_parameter("bag_dir").value
        self._bag_dir = pathlib.Path(bag_dir) if bag_dir else default_bag_dir()
        self._verdict_timeout_s = float(self.get_parameter("verdict_timeout_s").value)
        if self._verdict_timeout_s <= 0:
            raise ValueError("verdict_timeout_s must be > 0")

        self._cb = ReentrantCallbackGroup()
        self._lock = threading.Lock()
        self._references = ReferenceState()
        self._verdicts: dict[str, StabilityVerdict] = {}
        self._expected_trials: set[str] = set()   # trial ids evaluate_gaits is waiting for
        self._busy = False
        if recorder is None:
            from rclpy.parameter import Parameter

            from gait_optimizer_node.recorder_node import RunRecorder
            recorder = RunRecorder(context=self.context, parameter_overrides=[
                Parameter("sim_namespaces", value=self._namespaces or [""])])
        self.recorder = recorder

        self.create_subscription(JointTrajectory, "/robot_gait", self._on_robot_gait, LATCHED_QOS,
                                 callback_group=self._cb)
        self.create_subscription(JointTrajectory, "/human_reference", self._on_human_reference, LATCHED_QOS,
                                 callback_group=self._cb)
        self.create_subscription(StabilityVerdict, "/stability_verdict", self._on_verdict, VERDICT_QOS,
                                 callback_group=self._cb)
        self._progress_pub = self.create_publisher(OptimizationProgress, "/optimization_progress", VERDICT_QOS)
        self._workers = [ActionClient(self, ExecuteGait, f"{ns}/execute_gait", callback_group=self._cb)
                         for ns in self._namespaces]
        self._server = ActionServer(
            self, OptimizeGait, "/optimize_gait", execute_callback=self._execute,
            goal_callback=self._on_goal, cancel_callback=lambda _: CancelResponse.ACCEPT,
            callback_group=MutuallyExclusiveCallbackGroup(), result_timeout=RESULT_TIMEOUT_S)
        self.get_logger().info(f"optimize_gait ready; sim workers: {[ns or '/' for ns in self._namespaces]}; "
                               f"bags in {self._bag_dir}")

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
        message of a topic was refused, or when no usable pair arrives within ``timeout_s``."""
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
            if goal_handle.is_cancel_requested:
                raise Cancelled()
            time.sleep(0.05)
        raise RuntimeError(f"no usable /robot_gait and /human_reference within {timeout_s:.0f} s "
                           f"({reason or 'missing: ' + ', '.join(absent)}; are gait_sim_node and "
                           "mocap_preprocessor_node running?)")

    def _execute(self, goal_handle):
        from gait_optimizer_node.run import OptimizationRun
        try:
            run = OptimizationRun(self, goal_handle)
            return run.execute()
        except (Cancelled, OptimizationCancelled):
            # cancelled outside the optimiser's loop (waiting for the references, the initial gait's
            # evaluation, the final verification): no result gait to return
            self.get_logger().info("optimisation cancelled before it had a result")
            if goal_handle.is_cancel_requested:
                goal_handle.canceled()
            else:
                goal_handle.abort()
            return OptimizeGait.Result(message="cancelled before the optimisation had a result")
        except Exception as exc:  # the server stays up; the client gets the reason
            self.get_logger().error(f"optimisation failed: {exc}")
            goal_handle.abort()
            return OptimizeGait.Result(message=f"failed: {exc}")
        finally:
            self._stop_recording()
            with self._lock:
                self._busy = False

    # ---- recording ----------------------------------------------------------------------
    def _start_recording(self, run_name: str) -> pathlib.Path:
        path = self._bag_dir / run_name
        if path.exists():
            path = self._bag_dir / f"{run_name}_{_dt.datetime.now():%H%M%S%f}"
        return self.recorder.start(path)

    def _stop_recording(self):
        self.recorder.stop()

    # ---- candidate evaluation on the worker pool ------------------------------------------
    def evaluate_gaits(self, gaits: list[JointTrajectory], trial_ids: list[str], repetitions: int,
                       seeds: list[int], goal_handle, max_workers: int = 0,
                       stabilizer: str = "none") -> list[Evaluation]:
        """Run each gait on a free sim worker (in parallel), wait for its trial verdict."""
        workers = self._workers[:max_workers] if max_workers > 0 else self._workers
        for w in workers:
            if not w.wait_for_server(timeout_sec=30.0):
                raise RuntimeError(f"ExecuteGait server {w._action_name} not available")
        ids = set(trial_ids)
        with self._lock:                      # _on_verdict keeps verdicts of these trials only
            self._expected_trials |= ids
        try:
            pending = list(range(len(gaits)))
            results: list[Evaluation | None] = [None] * len(gaits)
            inflight: dict[int, dict] = {}  # worker index -> state
            while pending or inflight:
                if goal_handle.is_cancel_requested:
                    for state in inflight.values():
                        if state.get("handle") is not None:
                            state["handle"].cancel_goal_async()
                    raise Cancelled()
                for wi, worker in enumerate(workers):
                    if wi in inflight or not pending:
                        continue
                    k = pending.pop(0)
                    goal = ExecuteGait.Goal(trial_id=trial_ids[k], gait=gaits[k], repetitions=repetitions,
                                            seed=int(seeds[k]) % 2**32, use_seed=True, stabilizer=stabilizer)
                    inflight[wi] = {"k": k, "send": worker.send_goal_async(goal), "handle": None,
                                    "result": None, "t_result": None}
                for wi in list(inflight):
                    state = inflight[wi]
                    k = state["k"]
                    if state["handle"] is None and state["send"].done():
                        handle = state["send"].result()
                        if not handle.accepted:
                            raise RuntimeError(f"sim worker {self._namespaces[wi] or '/'} rejected trial {trial_ids[k]}")
                        state["handle"] = handle
                        state["result"] = handle.get_result_async()
                    if state["result"] is not None and state["result"].done():
                        wrapped = state["result"].result()
                        res = wrapped.result
                        if wrapped.status != GoalStatus.STATUS_SUCCEEDED:
                            # A simulator failure is not a stability verdict: stop with its reason.
                            raise RuntimeError(f"sim worker {self._namespaces[wi] or '/'} did not execute trial "
                                               f"{trial_ids[k]} (status {wrapped.status}): {res.message}")
                        if state["t_result"] is None:
                            state["t_result"] = time.monotonic()
                        with self._lock:
                            verdict = self._verdicts.pop(trial_ids[k], None)
                        timed_out = time.monotonic() - state["t_result"] > self._verdict_timeout_s
                        if verdict is None and not timed_out:
                            continue
                        if verdict is None:
                            self.get_logger().warning(f"no stability verdict for {trial_ids[k]}: counted unstable")
                            stable, reason, min_reg = False, "no /stability_verdict received", float("nan")
                        else:
                            stable, reason, min_reg = verdict.stable, verdict.reason, verdict.min_regularity
                        if res.falls > 0:  # the sim saw a fall: never stable, whatever the monitor heard
                            stable = False
                        results[k] = Evaluation(bool(stable), reason, int(res.falls), float(min_reg),
                                                list(res.lateral_swing), list(res.forward_distance), trial_ids[k])
                        del inflight[wi]
                time.sleep(0.002)
            return results
        finally:
            with self._lock:
                self._expected_trials -= ids
                for trial_id in ids:          # a verdict of a cancelled / failed trial
                    self._verdicts.pop(trial_id, None)

    def publish_progress(self, msg: OptimizationProgress):
        msg.header.stamp = self.get_clock().now().to_msg()
        self._progress_pub.publish(msg)

    @property
    def worker_count(self) -> int:
        return len(self._workers)


def main(args=None) -> int:
    """``ros2 run gait_optimizer_node optimizer [--ros-args -p sim_namespaces:=[...] ...]``: the
    /optimize_gait server and its run recorder until Ctrl-C / SIGTERM (exit 0; an open recording
    is closed first); bad parameters: one line, exit 2 (gait_sim_node.spin)."""
    from gait_sim_node.spin import node_parser, run_main
    prog = "ros2 run gait_optimizer_node optimizer"

    def make_nodes(_opts):
        node = OptimizerNode()        # with a RunRecorder of its own
        return [node.recorder, node]

    def runner(nodes):                # imported once run_main has installed the signal handlers
        from gait_optimizer_node.graph import GraphExecutors
        return GraphExecutors(nodes)

    return run_main(prog, make_nodes, args, runner=runner, parser=node_parser(
        prog, "The /optimize_gait action server (one goal at a time), recording every goal to a bag."))


if __name__ == "__main__":
    raise SystemExit(main())
