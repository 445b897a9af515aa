"""The optimizer's worker pool (issue 9 item 4): run-time discovery and re-dispatch.

- A sim worker process killed with SIGKILL in the middle of a trial: the OptimizeGait goal
  succeeds on the remaining worker, the lost trial runs again as ``<id>-r1``, the result and the
  run's summary.txt say so, and the bag opens with every verdict (a trial verdict for each of the
  result's evaluations, and the per-run verdicts of the lost trial's finished run).
- A worker started after the optimizer (in a namespace nobody listed) is discovered and used.
- The stall timeout (plain Python; the ``sim_namespaces`` patterns: gait_sim_node/test/test_namespaces.py).

Every test that starts processes runs in a ROS domain of its own (``own_domain``).
"""
import os
import pathlib
import shutil
import signal
import subprocess
import threading
import time

import pytest

ROS2 = shutil.which("ros2")
needs_ros2 = pytest.mark.skipif(ROS2 is None, reason="no ros2 on PATH: run ./setup.sh and . ./env.sh")


# ---- plain Python ---------------------------------------------------------------------------
def test_stall_timeout_follows_the_runs():
    from gait_optimizer_node import worker_pool as wp
    pool = wp.WorkerPool.__new__(wp.WorkerPool)
    pool._run_walls = __import__("collections").deque(maxlen=wp.RECENT_RUNS)
    assert pool.stall_timeout() == wp.FIRST_STALL_S
    pool.note_run_wall(0.5)
    assert pool.stall_timeout() == wp.MIN_STALL_S
    pool.note_run_wall(7.0)
    assert pool.stall_timeout() == pytest.approx(wp.STALL_FACTOR * 7.0)
    assert pool.stall_timeout(3.0) == 3.0


class _Done:
    """A completed rclpy-style future."""

    def __init__(self, value):
        self.value = value

    def done(self):
        return True

    def result(self):
        return self.value

    def add_done_callback(self, _cb):
        pass


class _Pending(_Done):
    def __init__(self):
        super().__init__(None)
        self.finished = False

    def done(self):
        return self.finished


class _FakeServer:
    """A worker that accepts every goal at once and runs them one at a time, one per pool sleep."""

    def __init__(self, log):
        self.queue, self.log = [], log

    def send_goal_async(self, goal, feedback_callback=None):
        server = self
        result = _Pending()

        class Handle:
            accepted = True

            def get_result_async(self):
                return result

            def cancel_goal_async(self):
                pass
        self.queue.append((goal.trial_id, result))
        self.log.append(("held", len(self.queue)))
        return _Done(Handle())

    def step(self):
        if self.queue:
            trial_id, result = self.queue.pop(0)
            from types import SimpleNamespace
            result.value = SimpleNamespace(status=4, result=SimpleNamespace(message="", trial_id=trial_id))
            result.finished = True


def _fake_pool(n_workers):
    from types import SimpleNamespace

    from gait_optimizer_node import worker_pool as wp
    log = []
    servers = [_FakeServer(log) for _ in range(n_workers)]
    workers = [wp.Worker(f"/w{k}", servers[k]) for k in range(n_workers)]
    for w in workers:
        w.present = w.judged = True
        w.judged_since = -1e9

    class Pool:
        incidents: list = []
        patterns = ("*",)
        node = SimpleNamespace(get_logger=lambda: SimpleNamespace(warning=print, info=print))

        def arm(self):
            pass

        def refresh(self):
            pass

        def usable(self):
            return workers

        def stall_timeout(self, _configured=0.0):
            return 60.0

        def note_run_wall(self, _s):
            pass

        def wake(self, *_a):
            pass

        def sleep(self, _s):
            for srv in servers:
                srv.step()
    return Pool(), servers, log


@pytest.mark.parametrize("n_trials,n_workers", [(6, 1), (5, 2), (1, 2)])
def test_a_worker_holds_the_next_trial_while_it_runs_one_but_not_at_a_batch_end(n_trials, n_workers):
    """PIPELINE_DEPTH: each worker gets the next trial's goal while it runs one (the goal is
    delivered and accepted meanwhile), but a batch's last trials are not queued behind one
    worker while another could take them."""
    from types import SimpleNamespace

    from gait_optimizer_node import worker_pool as wp
    pool, servers, log = _fake_pool(n_workers)
    trials = [wp.Trial(k, f"t{k}", lambda tid: SimpleNamespace(trial_id=tid)) for k in range(n_trials)]
    done = []
    wp.run_trials(pool, trials, should_stop=lambda: False, on_result=lambda t, r: done.append(t.trial_id))
    assert sorted(done) == sorted(t.trial_id for t in trials)             # every trial, once
    most = max(n for _, n in log)
    assert most == (min(wp.PIPELINE_DEPTH, 2) if n_trials > n_workers else 1)
    assert most <= wp.PIPELINE_DEPTH
    if n_workers == 2 and n_trials == 5:                                   # shared out, none idle
        assert all(w.trials >= 2 for w in [w for w in pool.usable()])


# ---- helpers for the process tests ----------------------------------------------------------

def _kill_group(proc):
    if proc is not None and proc.poll() is None:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        proc.wait()


def _series_qos():
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
    return QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST)


def _trial_verdicts(bag_path, run_name):
    """{trial id: [repetition, ...]} of the run's /stability_verdict messages in the bag."""
    from gait_recorder.recording import deserialize
    out = {}
    for v in deserialize(bag_path, "/stability_verdict"):
        if v.trial_id.startswith(run_name + "/"):
            out.setdefault(v.trial_id, []).append(int(v.repetition))
    return out


# ---- (a) a worker killed mid-trial ----------------------------------------------------------
@pytest.mark.slow
@needs_ros2
def test_a_killed_worker_has_its_trial_redispatched(own_domain, ros_context, tmp_path, proc_tree, wait_future):
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    from gait_interfaces.action import OptimizeGait
    from gait_interfaces.msg import FootPressureSeries, StabilityVerdict
    from gait_sim_node.qos import EVENT_QOS

    log = open(tmp_path / "graph.log", "w+")
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "graph", "--processes", "--workers", "2",
                             "--seed", "3", "--bag-dir", str(tmp_path / "bags"), "--publish-rate", "0"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    node = rclpy.create_node("worker_pool_test", context=ros_context)
    series = {"/sim0": [], "/sim1": []}
    killed = threading.Event()
    client = None
    kill_time = []
    sim1 = []

    first_runs = set()               # /sim1 trials whose first (not last) run has been published

    def on_series(ns, msg):
        series[ns].append((time.monotonic(), msg.trial_id, msg.repetition, msg.last_in_trial))
        if ns == "/sim1" and msg.repetition == 0 and not msg.last_in_trial:
            first_runs.add(msg.trial_id)

    def on_verdict(msg):
        # /sim1 has finished the first run of a multi-run trial and the monitor has judged it:
        # kill /sim1 during the next run. Waiting for the run's verdict, not a fixed delay after
        # its series, makes "the finished run's verdict is in the bag" hold by construction (a
        # killed writer's undelivered samples die with it: a 0.3 s delay lost the race once).
        if sim1 and not killed.is_set() and msg.repetition == 0 and msg.trial_id in first_runs:
            killed.set()
            kill()

    def kill():
        os.kill(sim1[0], signal.SIGKILL)
        kill_time.append(time.monotonic())
    for ns in series:
        node.create_subscription(FootPressureSeries, f"{ns}/foot_pressure_series",
                                 lambda m, ns=ns: on_series(ns, m), _series_qos())
    node.create_subscription(StabilityVerdict, "/stability_verdict", on_verdict, EVENT_QOS)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    try:
        deadline = time.monotonic() + 40
        while time.monotonic() < deadline and not sim1:
            for launcher in proc_tree.children(proc.pid):
                sim1 = [p for p in proc_tree.children(launcher) if "__ns:=/sim1" in proc_tree.cmdline(p)]
            time.sleep(0.2)
        assert sim1, "no /sim1 worker process"
        client = ActionClient(node, OptimizeGait, "/optimize_gait")
        assert client.wait_for_server(timeout_sec=40.0), "no /optimize_gait server"
        goal = OptimizeGait.Goal(method="hill_climbing", max_iterations=1, candidates=2, repetitions=4,
                                 confirmations=-1, seed=1, run_name="killed_worker")
        t0 = time.monotonic()
        handle = wait_future(client.send_goal_async(goal), 60)
        assert handle.accepted
        wrapped = wait_future(handle.get_result_async(), 150)
        t_end = time.monotonic()
        text = pathlib.Path(log.name).read_text()
        assert killed.is_set(), "the test never saw /sim1 in the middle of a trial"
        assert wrapped.status == 4, (wrapped.result.message, text[-3000:])          # SUCCEEDED
        res = wrapped.result
        assert "re-dispatched" in res.message and "/sim1" in res.message, res.message
        assert "/sim1/gait_sim" in text and "exited unexpectedly with code -9" in text, text[-3000:]

        # the lost trial: one finished run on /sim1, then all of it again on /sim0 as <id>-r1
        lost = [tid for _, tid, rep, last in series["/sim1"] if rep == 0 and not last][-1]
        rerun = [t for t, tid, rep, _ in series["/sim0"] if tid == lost + "-r1"]
        assert rerun, (lost, series["/sim0"][-10:])
        print(f"\nSIGKILL -> re-dispatched trial's first run done on /sim0: {rerun[0] - kill_time[0]:.1f} s; "
              f"goal {t_end - t0:.1f} s")

        summary = (pathlib.Path(res.bag_path) / "summary.txt").read_text()
        assert f"re-dispatched:       {lost} re-dispatched as {lost}-r1: worker /sim1" in summary, summary
        # the bag opens with every verdict: a trial verdict for every evaluation of the result
        # (the lost trial's under its new id), and the lost trial's finished run
        verdicts = _trial_verdicts(res.bag_path, pathlib.Path(res.bag_path).name)
        judged = sorted(t for t, reps in verdicts.items() if -1 in reps)
        assert len(judged) == res.evaluations, (len(judged), res.evaluations, sorted(verdicts))
        assert lost + "-r1" in judged and lost not in judged
        assert 0 in verdicts[lost], verdicts.get(lost)
        from gait_recorder.recording import summarize
        topics = {t.name: t.count for t in summarize(res.bag_path).topics}
        assert topics.get("/sim1/foot_pressure_series", 0) >= 1, topics       # recorded before the kill
    finally:
        executor.shutdown()
        if client is not None:
            client.destroy()           # Node.destroy_node leaves action clients (and the node) alive
        node.destroy_node()
        if proc.poll() is None:
            for launcher in proc_tree.children(proc.pid):
                os.kill(launcher, signal.SIGINT)
            try:
                proc.wait(timeout=20)
            except subprocess.TimeoutExpired:
                pass
        _kill_group(proc)
        log.close()


# ---- (b) a worker started after the optimizer -----------------------------------------------
@pytest.mark.slow
@needs_ros2
def test_a_worker_started_after_the_optimizer_is_used(own_domain, ros_context, tmp_path, wait_future):
    """No worker when the goal arrives: the optimizer, the monitor and the recorder
    (``sim_namespaces`` default: every namespace, gait_sim_node.namespaces) wait. Then the
    README's multi-host recipe: a worker in ``/lab7``, as another host would start it, and
    nothing else. The monitor and the recorder find its series topic, the optimizer finds its
    action server and runs the whole optimisation on it, every run judged and recorded."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter

    from gait_interfaces.action import OptimizeGait
    from gait_optimizer_node.executors import GraphExecutors
    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_recorder.recorder_node import RunRecorder
    from gait_recorder.recording import summarize
    from mocap_preprocessor_node.preprocessor_node import PreprocessorNode
    from stability_monitor_node.monitor_node import StabilityMonitor

    ctx = {"context": ros_context}
    recorder = RunRecorder(**ctx)
    nodes = [PreprocessorNode(**ctx), StabilityMonitor(**ctx), recorder,
             OptimizerNode(recorder=recorder, parameter_overrides=[
                 Parameter("bag_dir", value=str(tmp_path / "bags")), Parameter("worker_wait_s", value=90.0)], **ctx)]
    client_node = rclpy.create_node("late_worker_test", context=ros_context)
    runner = GraphExecutors(nodes + [client_node]).start()
    worker = None
    log = open(tmp_path / "worker.log", "w+")
    client = ActionClient(client_node, OptimizeGait, "/optimize_gait")
    try:
        assert client.wait_for_server(timeout_sec=20.0)
        # the references come from the preprocessor and (robot gait) a sim worker: the goal is
        # accepted now and waits for both
        goal = OptimizeGait.Goal(method="hill_climbing", max_iterations=1, candidates=2, repetitions=5,
                                 confirmations=-1, seed=2, run_name="late_worker")
        handle = wait_future(client.send_goal_async(goal), 30)
        assert handle.accepted
        assert nodes[-1].worker_count == 0
        worker = subprocess.Popen([ROS2, "run", "gait_sim_node", "sim", "--ros-args", "-r", "__ns:=/lab7",
                                   "-p", "publish_rate:=0.0"], stdout=log, stderr=subprocess.STDOUT,
                                  start_new_session=True)
        wrapped = wait_future(handle.get_result_async(), 150)
        assert wrapped.status == 4, wrapped.result.message
        res = wrapped.result
        summary = (pathlib.Path(res.bag_path) / "summary.txt").read_text()
        assert f"sim workers:         /lab7: {res.evaluations} trials" in summary, summary
        topics = {t.name: t.count for t in summarize(res.bag_path).topics}
        assert topics.get("/lab7/foot_pressure_series", 0) >= 5 * res.evaluations, topics
        verdicts = _trial_verdicts(res.bag_path, pathlib.Path(res.bag_path).name)
        assert sum(-1 in reps for reps in verdicts.values()) == res.evaluations
        # every run judged from its series, the first trial's first run too (worker_pool.JOIN_SETTLE_S)
        assert all(sorted(reps) == [-1, 0, 1, 2, 3, 4] for reps in verdicts.values()), verdicts
        assert runner.alive() and not runner.errors, runner.errors
        # destroyed nodes leave the graph (OptimizerNode.destroy_node destroys its action server
        # and clients, which Node.destroy_node does not): nothing is left for the next test
    finally:
        client.destroy()
        runner.shutdown()
        if worker is not None:
            if worker.poll() is None:
                worker.send_signal(signal.SIGINT)
            try:
                worker.wait(timeout=15)
            except subprocess.TimeoutExpired:
                pass
            _kill_group(worker)
        log.close()


# ---- issue 10: Ctrl-C in the middle of an optimisation ----------------------------------------
@pytest.mark.slow
@needs_ros2
@pytest.mark.parametrize("layout,target", [("--single-process", "group"), ("--processes", "optimizer")])
def test_ctrl_c_during_a_goal_stops_the_graph_cleanly(own_domain, ros_context, tmp_path, layout, target, proc_tree, wait_future):
    """SIGINT while a goal is evaluating candidates, to the graph's process group (a terminal's
    Ctrl-C) or to the optimizer process alone (its workers keep running): the optimizer stops
    at once (OptimizerNode.stopping), every process ends within 20 s, exit 0 (group) and the
    run's bag is closed (it opens)."""
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.executors import SingleThreadedExecutor

    from gait_interfaces.action import OptimizeGait
    from gait_recorder.recording import summarize

    log = open(tmp_path / "graph.log", "w+")
    proc = subprocess.Popen([ROS2, "run", "gait_optimizer_node", "graph", layout, "--workers", "1",
                             "--bag-dir", str(tmp_path / "bags"), "--publish-rate", "0"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    node = rclpy.create_node("ctrl_c_test", context=ros_context)
    executor = SingleThreadedExecutor(context=ros_context)
    executor.add_node(node)
    threading.Thread(target=executor.spin, daemon=True).start()
    feedback = threading.Event()
    client = ActionClient(node, OptimizeGait, "/optimize_gait")
    try:
        assert client.wait_for_server(timeout_sec=40.0), "no /optimize_gait server"
        goal = OptimizeGait.Goal(method="hill_climbing", max_iterations=30, candidates=4, repetitions=5,
                                 seed=1, run_name="ctrl_c")
        handle = wait_future(client.send_goal_async(goal, feedback_callback=lambda _: feedback.set()), 60)
        assert handle.accepted
        assert feedback.wait(90), "no iteration within 90 s"
        time.sleep(0.5)                        # in the middle of the next iteration's trials
        t0 = time.monotonic()
        if target == "group":
            os.killpg(proc.pid, signal.SIGINT)
        else:
            optimizer = [p for launcher in proc_tree.children(proc.pid) for p in proc_tree.children(launcher)
                         if "bag_dir:=" in proc_tree.cmdline(p)]
            assert len(optimizer) == 1
            os.kill(optimizer[0], signal.SIGINT)
        code = proc.wait(timeout=30)
        took = time.monotonic() - t0
        text = pathlib.Path(log.name).read_text()
        print(f"\n{layout} {target}: Ctrl-C mid-goal -> exit {code} after {took:.1f} s")
        # the optimizer alone: the launcher then stops the graph and exits 1 (a child died early)
        assert code == (0 if target == "group" else 1) and took < 20, text[-3000:]
        assert "Traceback" not in text, text[-3000:]
        bag = tmp_path / "bags" / "ctrl_c"
        assert (bag / "metadata.yaml").exists(), sorted(p.name for p in bag.iterdir())
        topics = {t.name: t.count for t in summarize(bag, recover_killed=False).topics}
        assert topics.get("/stability_verdict", 0) > 0 and topics.get("/optimization_progress", 0) >= 1, topics
    finally:
        executor.shutdown()
        client.destroy()
        node.destroy_node()
        _kill_group(proc)
        log.close()


def test_a_destroyed_optimizer_leaves_the_graph(own_domain, ros_context):
    """``Node.destroy_node`` leaves action servers and clients alive, and they hold the node:
    OptimizerNode destroys its server and its pool's clients, so that nothing of it stays in the
    ROS graph (a zombie optimizer answered the next test's graph queries)."""
    import rclpy
    from rclpy.context import Context

    from gait_optimizer_node.optimizer_node import OptimizerNode
    from gait_recorder.recorder_node import RunRecorder

    recorder = RunRecorder(context=ros_context)
    node = OptimizerNode(recorder=recorder, context=ros_context)
    assert node.worker_count == 0
    node.destroy_node()
    recorder.destroy_node()
    other = Context()
    rclpy.init(context=other)
    try:
        probe = rclpy.create_node("probe", context=other)
        deadline = time.monotonic() + 5
        names = []
        while time.monotonic() < deadline:
            names = [n for n, _ in probe.get_node_names_and_namespaces()]
            if "probe" in names:
                break
            time.sleep(0.1)
        time.sleep(1.0)
        names = [n for n, _ in probe.get_node_names_and_namespaces()]
        assert "gait_optimizer" not in names and "run_recorder" not in names, names
        probe.destroy_node()
    finally:
        rclpy.shutdown(context=other)
