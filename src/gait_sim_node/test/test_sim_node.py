"""SimNode in an executor with test clients: a short trial end to end (FootPressureSeries per run
with the trial boundaries, the decimated JointState / FootPressure streams, feedback, result),
goal rejection, the latched /robot_gait, cancellation, parameter validation, and a two-worker
pool in one process.

The trials are shortened to one gait cycle of the robot gait (the runner accepts any whole
number of cycles) to keep the suite's run time modest.
"""
from __future__ import annotations

import math
import time

import numpy as np
import pytest
import rclpy
from rclpy.action import ActionClient
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import JointState
from trajectory_msgs.msg import JointTrajectory

from gait_interfaces.action import ExecuteGait
from gait_interfaces.msg import FootPressure, FootPressureSeries
from gait_sim_node import model as model_mod
from gait_sim_node import trial as trial_mod
from gait_sim_node.sim_node import (FOOT_PRESSURE_SERIES_QOS, ROBOT_GAIT_QOS, SimNode,
                                    gait_to_trajectory, outcome_to_series, scaled_noise, stream_every,
                                    trajectory_to_gait)
from gait_sim_node.streams import StreamPublisher

#: A best-effort reader (matches the sensor-data writer) deep enough that, in one process,
#: no sample of a burst is dropped from its history before the test's callback runs.
DEEP_SENSOR_QOS = QoSProfile(depth=20000, reliability=ReliabilityPolicy.BEST_EFFORT,
                             history=HistoryPolicy.KEEP_LAST)


class Client:
    """A test client node: subscribes to a worker's topics and talks to its action server."""

    def __init__(self, context, ns: str = "", name: str = "test_client"):
        self.node = rclpy.create_node(name, context=context)
        self.js: list[JointState] = []
        self.fp: list[FootPressure] = []
        self.series: list[FootPressureSeries] = []
        prefix = f"/{ns}" if ns else ""
        self.node.create_subscription(JointState, f"{prefix}/joint_states", self.js.append,
                                      qos_profile_sensor_data)
        self.node.create_subscription(FootPressure, f"{prefix}/foot_pressure", self.fp.append,
                                      DEEP_SENSOR_QOS)
        self.node.create_subscription(FootPressureSeries, f"{prefix}/foot_pressure_series", self.series.append,
                                      FOOT_PRESSURE_SERIES_QOS)
        self.action = ActionClient(self.node, ExecuteGait, f"{prefix}/execute_gait")
        self.feedback: list = []

    def closed(self, trial_id: str) -> bool:
        """The trial's last series (last_in_trial) has arrived."""
        return any(m.trial_id == trial_id and m.last_in_trial for m in self.series)

    def send(self, executor, spin, goal, timeout=10.0):
        """Send ``goal``; return the goal handle once accepted/rejected."""
        assert self.action.wait_for_server(timeout_sec=5.0)
        fut = self.action.send_goal_async(goal, feedback_callback=lambda m: self.feedback.append(m.feedback))
        assert spin(executor, fut.done, timeout)
        return fut.result()

    def result(self, executor, spin, handle, timeout=60.0):
        fut = handle.get_result_async()
        assert spin(executor, fut.done, timeout), "no action result in time"
        return fut.result()


def short_goal(node: SimNode, trial_id: str, repetitions=1, seed=7, cycles=1) -> ExecuteGait.Goal:
    """The robot gait itself, shortened to ``cycles`` cycles, as a goal."""
    return ExecuteGait.Goal(trial_id=trial_id, gait=gait_to_trajectory(node.initial_gait.repeat(cycles)),
                            repetitions=repetitions, seed=seed, use_seed=True)


@pytest.fixture
def executor(ros_context):
    ex = SingleThreadedExecutor(context=ros_context)
    yield ex
    ex.shutdown(timeout_sec=5.0)


def _run_samples(fp, trial_id, k):
    return [m for m in fp if m.trial_id == trial_id and m.repetition == k]


def _t(stamp) -> float:
    return stamp.sec + 1e-9 * stamp.nanosec


# ------------------------------------------------------------------------------------------

def test_helpers_roundtrip_and_noise_scale():
    from gait_sim_node.gait import cpg_gait
    g = cpg_gait(n_cycles=2)
    msg = gait_to_trajectory(g)
    assert len(msg.points) == len(g.times) and list(msg.joint_names) == list(g.joint_names)
    back = trajectory_to_gait(msg, g, model_mod.load_model())
    np.testing.assert_allclose(back.positions, g.positions)
    np.testing.assert_allclose(back.times, g.times)
    assert back.n_cycles == 2 and back.cycle_period == pytest.approx(g.cycle_period)
    assert scaled_noise(0.0) == trial_mod.NoiseConfig.none()
    assert scaled_noise(1.0) == trial_mod.NoiseConfig()
    half = scaled_noise(0.5)
    assert half.actuator_std == pytest.approx(0.5 * trial_mod.NoiseConfig().actuator_std)
    lo, hi = trial_mod.NoiseConfig().friction_range
    assert half.friction_range == pytest.approx((1 + 0.5 * (lo - 1), 1 + 0.5 * (hi - 1)))
    with pytest.raises(ValueError):
        scaled_noise(-1.0)


def test_short_trial_streams_topics_and_returns_result(ros_context, executor, spin):
    # the streams at the full control rate, so they can be checked sample by sample against the series
    node = SimNode(context=ros_context, parameter_overrides=[Parameter("publish_rate", value=100.0)])
    client = Client(ros_context)
    executor.add_node(node)
    executor.add_node(client.node)
    # let discovery match the subscriptions before the trial starts streaming
    spin(executor, lambda: node.count_subscribers("foot_pressure") >= 1 and
         node.count_subscribers("joint_states") >= 1 and node.count_subscribers("foot_pressure_series") >= 1, 5.0)
    goal = short_goal(node, "trial-a", repetitions=2, seed=11)
    handle = client.send(executor, spin, goal)
    assert handle.accepted
    res = client.result(executor, spin, handle).result
    assert spin(executor, lambda: client.closed("trial-a"), 10.0), "last series of the trial not received"

    # --- result
    assert res.runs == 2 and len(res.fell) == 2 and len(res.lateral_swing) == 2
    assert len(res.forward_distance) == 2 and len(res.fall_time) == 2 and len(res.fall_reason) == 2
    assert res.falls == sum(res.fell)
    for fell, ft, why in zip(res.fell, res.fall_time, res.fall_reason):
        assert (math.isnan(ft) and why == "") if not fell else (ft > 0 and why)
    # --- feedback: one per run, in order
    assert [f.repetition for f in client.feedback] == [0, 1]
    assert all(f.repetitions == 2 for f in client.feedback)
    assert [f.fell for f in client.feedback] == list(res.fell)

    # --- foot_pressure_series: one per run, the last one closes the trial; no extra close message
    series = [m for m in client.series if m.trial_id == "trial-a"]
    assert [(m.repetition, m.runs_in_trial, m.last_in_trial) for m in series] == [(0, 2, False), (1, 2, True)]
    assert [m.fell for m in series] == list(res.fell)
    assert [m.fall_reason for m in series] == list(res.fall_reason)
    spc = node.initial_gait.samples_per_cycle
    for m in series:
        n = len(m.stamps)
        assert len(m.phase) == len(m.left_front) == len(m.left_back) == len(m.right_front) == len(m.right_back) == n
        assert set(m.phase) <= {FootPressureSeries.PHASE_CANDIDATE}
        if not m.fell:
            assert n == spc and m.n_cycles == 1 and math.isnan(m.fall_time)
        assert np.all(np.diff(m.stamps) == pytest.approx(0.01, abs=1e-9))
        assert _t(m.header.stamp) > _t(m.run_start) + m.stamps[-1] - 1e-9
    assert _t(series[1].run_start) == pytest.approx(_t(series[0].header.stamp), abs=1e-9)

    # --- foot_pressure: best effort (sensor data), so a fast trial may lose samples in transport;
    # the ones received are run k's control samples in order, on the 10 ms grid, and every
    # candidate-phase one is exactly a sample of the run's series (same stamp, same forces)
    fp = [m for m in client.fp if m.trial_id == "trial-a"]
    full_len = len(node.runner.schedule(node.initial_gait.repeat(1))[0])
    assert len(fp) > 0 and not any(m.run_end or m.fell for m in fp)
    for k in range(2):
        samples = _run_samples(fp, "trial-a", k)
        expected = round(res.fall_time[k] * 100) if res.fell[k] else full_len
        assert len(samples) <= expected
        if not samples:
            continue
        phases = [s.phase for s in samples]
        assert phases == sorted(phases)                    # idle -> blend in -> candidate -> out
        m = series[k]
        t0 = _t(m.run_start)
        steps = (np.array([_t(s.header.stamp) for s in samples]) - t0) / 0.01
        np.testing.assert_allclose(steps, np.round(steps), atol=1e-6)
        steps = np.round(steps)                            # stamps are ns: whole steps up to rounding
        assert steps.min() >= 1 and steps.max() <= expected
        by_step = {int(round(t / 0.01)): row for t, row in zip(
            m.stamps, np.column_stack([m.left_front, m.left_back, m.right_front, m.right_back]))}
        cand = [(int(round(st)), s) for st, s in zip(steps, samples) if s.phase == FootPressure.PHASE_CANDIDATE]
        assert len(cand) <= len(m.stamps)
        for st, s in cand:
            np.testing.assert_array_equal([s.left_front, s.left_back, s.right_front, s.right_back], by_step[st])
        # standing/walking: the sole sensors carry the robot (~7 kg); in the series too
        assert max(s.left_front + s.left_back + s.right_front + s.right_back
                   for s in samples) > 0.5 * model_mod.HOAP2_MASS_KG * 9.81
    for m in series:
        load = np.array(m.left_front) + np.array(m.left_back) + np.array(m.right_front) + np.array(m.right_back)
        assert load.max() > 0.5 * model_mod.HOAP2_MASS_KG * 9.81
    stamps = [_t(m.header.stamp) for m in fp]
    assert all(b >= a for a, b in zip(stamps, stamps[1:])), "sim-time stamps must not go back"

    # --- joint_states: best effort, so some may be lost; the ones received are complete
    assert len(client.js) > 10
    m = client.js[-1]
    assert list(m.name) == list(model_mod.ALL_JOINTS)
    assert len(m.position) == len(m.velocity) == len(m.effort) == 25
    assert np.all(np.isfinite(m.position)) and np.any(np.asarray(m.effort) != 0.0)
    lim = model_mod.joint_limits(node.model, model_mod.ALL_JOINTS)
    assert np.all(np.asarray(m.position) > lim[:, 0] - 0.1) and np.all(np.asarray(m.position) < lim[:, 1] + 0.1)
    node.destroy_node()
    client.node.destroy_node()


def test_series_helpers_and_stream_decimation():
    out = trial_mod.RunOutcome(fell=True, fall_time=2.5, fall_reason="torso tilt",
                               pressures=np.arange(12.0).reshape(3, 4), pressure_times=np.arange(3) * 0.01,
                               torso=np.zeros((250, 3)), lateral_swing=float("nan"), forward_distance=0.1,
                               n_cycles=0, torso_times=np.arange(1, 251) * 0.01)
    m = outcome_to_series(out, "t", 2, 5, last_in_trial=False, run_start=10.0, candidate_offset=1.21)
    assert (m.trial_id, m.repetition, m.runs_in_trial, m.last_in_trial) == ("t", 2, 5, False)
    assert list(m.left_front) == [0.0, 4.0, 8.0] and list(m.right_back) == [3.0, 7.0, 11.0]
    np.testing.assert_allclose(m.stamps, [1.21, 1.22, 1.23])
    assert list(m.phase) == [FootPressureSeries.PHASE_CANDIDATE] * 3
    assert m.fell and m.fall_time == 2.5 and m.fall_reason == "torso tilt" and m.n_cycles == 0
    assert _t(m.run_start) == 10.0 and _t(m.header.stamp) == pytest.approx(12.5)
    assert [stream_every(r) for r in (100.0, 25.0, 10.0, 0.0)] == [1, 4, 10, 0]


def test_bad_goals_are_rejected_and_node_keeps_serving(ros_context, executor, spin):
    node = SimNode(context=ros_context)
    client = Client(ros_context)
    executor.add_node(node)
    executor.add_node(client.node)
    good = node.initial_gait.repeat(1)

    def goal_with(names=None, mutate=None, drop_last_value=False):
        traj = gait_to_trajectory(good)
        if names is not None:
            traj.joint_names = names
        if mutate is not None:
            p = list(traj.points[3].positions)
            p[mutate[0]] = mutate[1]
            traj.points[3].positions = p
        if drop_last_value:
            traj.points[5].positions = list(traj.points[5].positions)[:-1]
        return ExecuteGait.Goal(trial_id="bad", gait=traj, repetitions=1)

    names = list(good.joint_names)
    knee = names.index("lleg_joint_4")
    hi = model_mod.joint_limits(node.model, ["lleg_joint_4"])[0, 1]
    # (goal, words the logged reason must contain)
    bad_goals = {
        "unknown joint": (goal_with(names=names[:-1] + ["tail_joint_1"]), ["unknown joint", "tail_joint_1"]),
        "NaN": (goal_with(mutate=(knee, float("nan"))), ["NaN", "lleg_joint_4"]),
        "out of limit": (goal_with(mutate=(knee, hi + 0.2)), ["out-of-limit", "lleg_joint_4"]),
        "wrong point length": (goal_with(drop_last_value=True), ["wrong length", "point 5"]),
        "empty trial_id": (ExecuteGait.Goal(trial_id="", gait=gait_to_trajectory(good), repetitions=1),
                           ["trial_id"]),
        "too many repetitions": (ExecuteGait.Goal(trial_id="bad", gait=gait_to_trajectory(good),
                                                  repetitions=100000), ["repetitions"]),
        "unknown stabilizer": (ExecuteGait.Goal(trial_id="bad", gait=gait_to_trajectory(good), repetitions=1,
                                                stabilizer="hip"), ["unknown stabilizer", "hip"]),
        "not whole cycles": (ExecuteGait.Goal(trial_id="bad", repetitions=1, gait=gait_to_trajectory(
            type(good)(joint_names=good.joint_names, times=good.times[:-7], positions=good.positions[:-7],
                       cycle_period=good.cycle_period, n_cycles=1))), ["wrong length"]),
    }
    for what, (goal, words) in bad_goals.items():
        handle = client.send(executor, spin, goal)
        assert not handle.accepted, f"goal with {what} was accepted"
        assert all(w in node.last_rejection for w in words), (what, node.last_rejection)
    # no trial was started by a rejected goal
    assert not any(m.trial_id == "bad" for m in client.fp)
    handle = client.send(executor, spin, short_goal(node, "good", repetitions=1, seed=5))
    assert handle.accepted
    res = client.result(executor, spin, handle).result
    assert res.runs == 1 and len(res.fell) == 1
    # seeded noise: the same seed reproduces the run exactly, another seed does not; and
    # real_time_factor paces the run (set at run time: takes effect at the next trial)
    assert node.set_parameters([Parameter("real_time_factor", value=10.0)])[0].successful
    sim_s = len(node.runner.schedule(good)[0]) / 100.0
    t0 = time.monotonic()
    same = client.result(executor, spin, client.send(executor, spin, short_goal(node, "good2", seed=5))).result
    wall = time.monotonic() - t0
    assert same.runs == 1 and wall >= 0.95 * sim_s / 10.0
    assert node.set_parameters([Parameter("real_time_factor", value=0.0)])[0].successful
    other = client.result(executor, spin, client.send(executor, spin, short_goal(node, "good3", seed=6))).result
    assert (list(same.fell), list(same.forward_distance)) == (list(res.fell), list(res.forward_distance))
    assert other.forward_distance[0] != res.forward_distance[0]
    node.destroy_node()
    client.node.destroy_node()


def test_robot_gait_is_latched_for_late_subscribers(ros_context, executor, spin):
    node = SimNode(context=ros_context)
    executor.add_node(node)
    spin(executor, lambda: False, 0.3)   # published at start-up, before anyone subscribed
    late = rclpy.create_node("late_subscriber", context=ros_context)
    got: list[JointTrajectory] = []
    late.create_subscription(JointTrajectory, "/robot_gait", got.append, ROBOT_GAIT_QOS)
    executor.add_node(late)
    assert spin(executor, lambda: bool(got), 10.0), "late subscriber did not get /robot_gait"
    msg = got[0]
    g = node.initial_gait
    assert list(msg.joint_names) == list(model_mod.WALKING_JOINTS)
    assert len(msg.points) == len(g.times) == 5 * g.samples_per_cycle
    t = [p.time_from_start.sec + 1e-9 * p.time_from_start.nanosec for p in msg.points]
    np.testing.assert_allclose(t, g.times, atol=1e-9)
    np.testing.assert_allclose(np.array([p.positions for p in msg.points]), g.positions)
    node.destroy_node()
    late.destroy_node()


def test_cancel_closes_trial_and_publish_rate_decimates(ros_context, executor, spin):
    node = SimNode(context=ros_context, parameter_overrides=[Parameter("publish_rate", value=25.0),
                                                             Parameter("joint_states_rate", value=10.0)])
    client = Client(ros_context)
    executor.add_node(node)
    executor.add_node(client.node)
    spin(executor, lambda: node.count_subscribers("foot_pressure") >= 1, 5.0)
    handle = client.send(executor, spin, short_goal(node, "to-cancel", repetitions=4))
    assert handle.accepted
    assert spin(executor, lambda: len(client.feedback) >= 1, 30.0)
    cancel = handle.cancel_goal_async()
    assert spin(executor, cancel.done, 10.0)
    res = client.result(executor, spin, handle)
    assert res.status == 5  # GoalStatus.STATUS_CANCELED
    assert 1 <= res.result.runs < 4
    assert spin(executor, lambda: client.closed("to-cancel"), 10.0)
    # one series per completed run, then the close message (repetition -1, runs_in_trial = runs)
    series = [m for m in client.series if m.trial_id == "to-cancel"]
    assert [m.repetition for m in series] == list(range(res.result.runs)) + [-1]
    assert [m.last_in_trial for m in series] == [False] * res.result.runs + [True]
    close = series[-1]
    assert close.runs_in_trial == res.result.runs and len(close.stamps) == 0
    # every 4th control sample of run 0 (25 Hz of 100 Hz), starting with the first: the received
    # ones (best effort: some may be lost) lie on the 40 ms grid from the run's first sample
    n0 = (round(res.result.fall_time[0] * 100) if res.result.fell[0]
          else len(node.runner.schedule(node.initial_gait.repeat(1))[0]))
    samples = _run_samples(client.fp, "to-cancel", 0)
    assert len(samples) <= math.ceil(n0 / 4)
    idx = (np.array([_t(s.header.stamp) for s in samples]) - _t(series[0].run_start)) / 0.01 - 1
    np.testing.assert_allclose(idx, np.round(idx), atol=1e-6)
    assert np.all(np.round(idx) % 4 == 0) and np.all(idx < n0)
    # joint_states at their own 10 Hz: received stamps (best effort: some may be lost) on a 0.1 s grid
    js_t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for m in client.js])
    assert len(js_t) >= 5
    steps = np.diff(js_t) / 0.1
    assert np.allclose(steps, np.round(steps), atol=1e-4) and np.all(np.round(steps) >= 1)
    # run-time parameter validation: a bad value is refused with a reason, a good one accepted
    r = node.set_parameters([Parameter("publish_rate", value=-1.0)])[0]
    assert not r.successful and "publish_rate" in r.reason
    assert node.set_parameters([Parameter("publish_rate", value=0.0)])[0].successful   # 0 = no stream
    r = node.set_parameters([Parameter("real_time_factor", value=-1.0)])[0]
    assert not r.successful and "real_time_factor" in r.reason
    assert node.set_parameters([Parameter("noise", value=0.5)])[0].successful
    node.destroy_node()
    client.node.destroy_node()


@pytest.mark.parametrize("override, word", [
    (Parameter("noise", value=-0.5), "noise"),
    (Parameter("initial_gait", value="/nonexistent/walk.csv"), "initial_gait"),
    (Parameter("model", value="/nonexistent/scene.xml"), "model"),
    (Parameter("cpg.hip_height", value=0.5), "hip_height"),
])
def test_invalid_parameters_fail_with_clear_error(ros_context, override, word):
    with pytest.raises(Exception) as info:
        SimNode(context=ros_context, parameter_overrides=[override])
    assert word in str(info.value)


def test_two_namespaced_workers_serve_in_parallel(ros_context, executor, spin):
    nodes = [SimNode(namespace=ns, context=ros_context,
                     parameter_overrides=[Parameter("seed", value=100 * k)])
             for k, ns in enumerate(("sim1", "sim2"))]
    clients = [Client(ros_context, ns, name=f"client_{ns}") for ns in ("sim1", "sim2")]
    for n in nodes:
        executor.add_node(n)
    for c in clients:
        executor.add_node(c.node)
    spin(executor, lambda: all(n.count_subscribers("foot_pressure") >= 1 for n in nodes), 5.0)
    assert nodes[0].resolve_topic_name("execute_gait") == "/sim1/execute_gait"
    # record, inside each worker, the wall time of every simulated control sample
    sim_wall = [[], []]
    for k, n in enumerate(nodes):
        inner = n._pub.on_sample
        n._pub.on_sample = lambda s, inner=inner, rec=sim_wall[k]: (rec.append(time.monotonic()), inner(s))
    handles = [c.send(executor, spin, short_goal(n, f"par-{k}", repetitions=1, seed=k))
               for k, (n, c) in enumerate(zip(nodes, clients))]
    assert all(h.accepted for h in handles)
    results = [c.result(executor, spin, h).result for c, h in zip(clients, handles)]
    for k, c in enumerate(clients):
        assert spin(executor, lambda: c.closed(f"par-{k}"), 10.0)
        # each worker's topics carry only its own trial
        assert {m.trial_id for m in c.fp} == {f"par-{k}"}
        assert {m.trial_id for m in c.series} == {f"par-{k}"}
    assert all(r.runs == 1 for r in results)
    # parallel: each worker simulated while the other one did (the intervals overlap)
    assert all(len(w) > 100 for w in sim_wall)
    assert max(w[0] for w in sim_wall) < min(w[-1] for w in sim_wall)
    for n in nodes:
        n.destroy_node()
    for c in clients:
        c.node.destroy_node()


@pytest.mark.shared_data
def test_real_walk_csv_as_initial_gait(ros_context, executor, spin, shared_dir):
    """initial_gait = the real HOAP-2's CSV walk: loaded with gait.load_motion_file, five cycles
    published on /robot_gait, and goals are judged against its time base."""
    from gait_sim_node.gait import load_motion_file
    csv = shared_dir / "hoap2" / "webots_walk_part.csv"
    if not csv.is_file():
        pytest.skip(f"{csv} is absent")
    node = SimNode(context=ros_context, parameter_overrides=[Parameter("initial_gait", value=str(csv))])
    ref = load_motion_file(csv, control_rate=100.0, n_cycles=5)
    assert node.initial_gait.n_cycles == 5
    np.testing.assert_allclose(node.initial_gait.positions, ref.positions)
    assert len(node.robot_gait_msg.points) == len(ref.times)
    # a CPG-length candidate (1.2 s cycles) is not a whole number of the real walk's cycles
    client = Client(ros_context)
    executor.add_node(node)
    executor.add_node(client.node)
    from gait_sim_node.gait import cpg_gait
    bad = ExecuteGait.Goal(trial_id="cpg-on-real", gait=gait_to_trajectory(cpg_gait(n_cycles=1)), repetitions=1)
    handle = client.send(executor, spin, bad)
    assert not handle.accepted and "wrong length" in node.last_rejection
    node.destroy_node()
    client.node.destroy_node()


class _FakePublisher:
    """Records (stamp, content) of every message published (the publisher reuses its messages);
    ``subscribers``: what ``get_subscription_count`` reports."""

    def __init__(self, subscribers=1):
        self.got = []
        self.subscribers = subscribers

    def get_subscription_count(self):
        return self.subscribers

    def publish(self, msg):
        stamp = (msg.header.stamp.sec, msg.header.stamp.nanosec)
        if isinstance(msg, JointState):
            self.got.append((stamp, tuple(msg.position), tuple(msg.velocity), tuple(msg.effort)))
        else:
            self.got.append((stamp, msg.trial_id, msg.repetition, msg.phase, msg.left_front,
                             msg.left_back, msg.right_front, msg.right_back))


def _streams(runner, every_fp, every_js, sample_every, subscribers=1):
    """What StreamPublisher publishes for one run (seed 2, two cycles) fed with sample_every,
    with ``subscribers`` on each stream, as the node runs it (on_sample only while someone
    listens, the states captured for the batch): (foot_pressure, joint_states, publisher, outcome)."""
    class Node:
        _js_pub, _fp_pub = _FakePublisher(subscribers), _FakePublisher(subscribers)
    node = Node()
    pub = StreamPublisher(node, runner.joint_names)
    pub.start_trial("t", every_fp, every_js, 0.0, 0.0)
    pub.start_run(0, 12.5)
    if sample_every is None:
        sample_every = pub.sample_every
    (out,) = runner.run(runner.initial_gait.repeat(2), repetitions=1, seed=2,
                        on_sample=pub.on_sample if pub.wants_samples else None,
                        sample_every=sample_every, capture=True)
    return node._fp_pub.got, node._js_pub.got, pub, out


@pytest.mark.parametrize("every_fp,every_js,k", [(4, 4, 4), (4, 10, 2), (0, 4, 4), (5, 0, 5), (3, 2, 1)])
def test_stream_publisher_asks_for_the_gcd_and_publishes_as_with_every_sample(every_fp, every_js, k):
    runner = trial_mod.TrialRunner()
    fp1, js1, _, out1 = _streams(runner, every_fp, every_js, 1)    # a callback at every sample
    fp, js, pub, out = _streams(runner, every_fp, every_js, None)  # the node's sample_every
    assert pub.sample_every == k
    assert fp == fp1 and js == js1                                 # same stamps, same content
    n = len(runner.schedule(runner.initial_gait.repeat(2))[0])
    assert len(fp) == (math.ceil(n / every_fp) if every_fp else 0)
    assert len(js) == (math.ceil(n / every_js) if every_js else 0)
    assert pub.last_time == n / runner.control_rate                # the run's last sample was seen
    if fp:   # the first sample is published, stamped run start + 10 ms
        assert fp[0][0] == (12, 510_000_000)
    # the run's RobotStateSeries (from the runner's captured states) holds exactly the samples
    # the streams carried (gait_recorder's tests rebuild the very messages from it)
    series = pub.run_series(out)
    assert (series.joint_states_every, series.foot_pressure_every) == (every_js, every_fp)
    assert tuple(series.name) == tuple(runner.joint_names)
    idx = np.asarray(series.index)
    pos = np.asarray(series.position).reshape(len(idx), len(series.name))
    on_js = np.flatnonzero(idx % every_js == 0) if every_js else []
    on_fp = np.flatnonzero(idx % every_fp == 0) if every_fp else []
    assert [tuple(pos[k]) for k in on_js] == [m[1] for m in js]
    assert [series.left_front[k] for k in on_fp] == [m[4] for m in fp]
    assert [series.phase[k] for k in on_fp] == [m[3] for m in fp]
    assert list(pub.run_series(out1).position) == list(series.position)   # captured alike at every k


def test_stream_publisher_publishes_live_only_with_a_subscriber_and_batches_either_way():
    runner = trial_mod.TrialRunner()
    fp, js, pub, out = _streams(runner, 4, 4, None)
    fp0, js0, pub0, out0 = _streams(runner, 4, 4, None, subscribers=0)
    assert fp and js and fp0 == [] and js0 == []                   # nobody listens: nothing published
    assert not pub0.wants_samples                                  # ... and the runner calls nobody
    a, b = pub.run_series(out), pub0.run_series(out0)
    assert len(a.stamps) == len(b.stamps) == len(js) and list(a.position) == list(b.position)
    assert list(a.stamps) == list(b.stamps) and list(a.phase) == list(b.phase)


def test_stream_publisher_without_streams_wants_no_samples_unless_paced():
    pub = StreamPublisher(None, model_mod.ALL_JOINTS)
    pub.start_trial("t", 0, 0, 0.0, 0.0)
    assert not pub.wants_samples and pub.run_series(None) is None
    pub.start_trial("t", 0, 0, 2.0, 0.0)
    assert pub.wants_samples and pub.sample_every == 1            # pacing alone: every sample
