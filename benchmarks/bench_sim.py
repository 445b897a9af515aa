#!/usr/bin/env python3
"""Simulator throughput: bare ``mujoco.mj_step`` vs trial execution vs a trial through the node.

    . ./env.sh && python benchmarks/bench_sim.py [--repetitions 2] [--rounds 3] [--cycles 5]

Measured in one process on the same workload: the initial (CPG) gait's ``--cycles`` cycles
executed ``--repetitions`` times with the trial runner's schedule (stand, walk in, blend, cycles,
blend out, stand), i.e. the same control targets everywhere:

1. bare:    ``mujoco.mj_step(model, data, nstep)`` per control sample with ``data.ctrl`` set from
            the precomputed targets, nothing else (the physics alone);
2. trial:   ``TrialRunner.run`` (noise, fall detection, recording; no ``on_sample``);
3. node-0:  a ``SimNode`` in a SingleThreadedExecutor (as every node executable) serving the
            same trial as an ExecuteGait goal, publishing joint_states + foot_pressure at
            ``--publish-rate`` Hz and one foot_pressure_series per run, nobody subscribed (wall
            time from sending the goal to the result);
4. node:    the same with a subscriber counting every message in ANOTHER process;
5. node-in: the same with the counting subscriber in the node's own process and executor (it
            shares the GIL with the simulation, as the nodes of ``graph`` do).

The variants run in interleaved rounds and the best round of each is reported (on a shared
machine other processes only slow a measurement down), with the median beside it. Printed:
physics steps per second, the ratios to bare (targets: trial >= 0.9, node >= 0.7) and the
real-time factor (simulated seconds per wall second). Steps are counted from what was actually
simulated (a run aborted by a fall counts only its executed samples).
"""
from __future__ import annotations

import argparse
import os
import sys
import threading
import time

# A ROS domain of our own (before rclpy is imported; the subscriber process inherits it): other
# graphs on this machine must neither answer our goals nor subscribe to our topics (each extra
# reader costs the publisher), so the numbers are the node's alone.
os.environ.setdefault("ROS_DOMAIN_ID", str(102 + os.getpid() % 100))
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")

import mujoco
import numpy as np


def bare_steps_per_s(runner, candidate, repetitions: int) -> tuple[float, float, int]:
    """(steps/s, sim seconds, steps) of bare mj_step over the trial schedule's targets."""
    m = runner.model
    d = mujoco.MjData(m)
    targets, _, _ = runner.schedule(candidate)          # (N, 25) in ALL_JOINTS order
    act = runner.act
    nstep = runner.nstep
    total_wall, steps = 0.0, 0
    for _ in range(repetitions):
        mujoco.mj_resetDataKeyframe(m, d, 0)
        mujoco.mj_forward(m, d)
        t0 = time.perf_counter()
        for row in targets:
            d.ctrl[act] = row
            mujoco.mj_step(m, d, nstep=nstep)
        total_wall += time.perf_counter() - t0
        steps += len(targets) * nstep
    return steps / total_wall, steps * m.opt.timestep, steps


def executed_steps(runner, candidate, fell, fall_time) -> int:
    """Physics steps a run simulated: all its schedule or up to the fall."""
    n_sched = len(runner.schedule(candidate)[0])
    rate = runner.control_rate
    samples = sum(int(round(ft * rate)) if f else n_sched for f, ft in zip(fell, fall_time))
    return samples * runner.nstep


def trial_steps_per_s(runner, candidate, repetitions: int, seed: int) -> tuple[float, float, int, int]:
    """(steps/s, sim seconds, steps, falls) of TrialRunner.run."""
    t0 = time.perf_counter()
    outs = runner.run(candidate, repetitions=repetitions, seed=seed)
    wall = time.perf_counter() - t0
    steps = executed_steps(runner, candidate, [o.fell for o in outs], [o.fall_time for o in outs])
    return steps / wall, steps * runner.model.opt.timestep, steps, sum(o.fell for o in outs)


SUBSCRIBER_SCRIPT = r"""
import sys, threading, time, rclpy
from rclpy.executors import SingleThreadedExecutor
from rclpy.qos import qos_profile_sensor_data
from sensor_msgs.msg import JointState
from gait_interfaces.msg import FootPressure, FootPressureSeries
from gait_sim_node.sim_node import FOOT_PRESSURE_QOS, FOOT_PRESSURE_SERIES_QOS
rclpy.init()
node = rclpy.create_node("bench_subscriber_process")
counts = {"js": 0, "fp": 0}
done = threading.Event()
def on_fp(_msg):
    counts["fp"] += 1
def on_series(msg):
    if msg.last_in_trial:
        done.set()
def on_js(_msg):
    counts["js"] += 1
node.create_subscription(FootPressure, "foot_pressure", on_fp, FOOT_PRESSURE_QOS)
node.create_subscription(FootPressureSeries, "foot_pressure_series", on_series, FOOT_PRESSURE_SERIES_QOS)
node.create_subscription(JointState, "joint_states", on_js, qos_profile_sensor_data)
ex = SingleThreadedExecutor()
ex.add_node(node)
print("ready", flush=True)
deadline = time.monotonic() + float(sys.argv[1])
while not done.is_set() and time.monotonic() < deadline:
    ex.spin_once(timeout_sec=0.1)
end = time.monotonic() + 1.0
while time.monotonic() < end:
    ex.spin_once(timeout_sec=0.05)
print(counts["js"], counts["fp"], flush=True)
rclpy.shutdown()
"""


def node_steps_per_s(cycles: int, repetitions: int, seed: int, publish_rate: float, noise: float,
                     external_subscriber: bool = False, no_subscriber: bool = False):
    """(steps/s, sim s, steps, falls, joint_states received, foot_pressure received, published fp).

    The counting subscriber lives in this process (same executor as the node: it competes with
    the simulation for the GIL, as the nodes of ``graph`` do) or, with ``external_subscriber``,
    in a separate process (the node's own cost: publishing + executor); ``no_subscriber``:
    nobody listens (publishing into the void: the node's floor cost).
    """
    import subprocess
    import sys
    import rclpy
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import JointState

    from gait_interfaces.action import ExecuteGait
    from gait_interfaces.msg import FootPressure, FootPressureSeries
    from gait_sim_node.sim_node import (FOOT_PRESSURE_QOS, FOOT_PRESSURE_SERIES_QOS, SimNode,
                                        gait_to_trajectory, stream_every)

    ctx = Context()
    rclpy.init(context=ctx)
    node = SimNode(context=ctx, parameter_overrides=[
        Parameter("publish_rate", value=float(publish_rate)), Parameter("noise", value=float(noise))])
    sub = rclpy.create_node("bench_subscriber", context=ctx)
    counts = {"js": 0, "fp": 0}
    closed = threading.Event()
    proc = None
    if external_subscriber:
        proc = subprocess.Popen([sys.executable, "-c", SUBSCRIBER_SCRIPT, "120"], stdout=subprocess.PIPE, text=True)
        assert proc.stdout.readline().strip() == "ready"

    def on_js(_msg):
        counts["js"] += 1

    def on_fp(_msg):
        counts["fp"] += 1

    def on_series(msg):
        if msg.last_in_trial:
            closed.set()

    if not external_subscriber and not no_subscriber:
        sub.create_subscription(JointState, "joint_states", on_js, qos_profile_sensor_data)
        sub.create_subscription(FootPressure, "foot_pressure", on_fp, FOOT_PRESSURE_QOS)
        sub.create_subscription(FootPressureSeries, "foot_pressure_series", on_series, FOOT_PRESSURE_SERIES_QOS)
    client = ActionClient(sub, ExecuteGait, "execute_gait")
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    executor.add_node(sub)
    spinner = threading.Thread(target=executor.spin, daemon=True)
    spinner.start()
    try:
        assert client.wait_for_server(timeout_sec=10.0), "execute_gait not available"
        deadline = time.monotonic() + 5.0
        while node.count_subscribers("foot_pressure") < 1 and time.monotonic() < deadline:
            time.sleep(0.05)
        time.sleep(0.5)    # let the data readers match too (discovery is asynchronous)
        candidate = node.initial_gait.repeat(cycles)
        goal = ExecuteGait.Goal(trial_id="bench", gait=gait_to_trajectory(candidate),
                                repetitions=repetitions, seed=seed, use_seed=True)
        t0 = time.perf_counter()
        fut = client.send_goal_async(goal)
        while not fut.done():
            time.sleep(0.001)
        handle = fut.result()
        assert handle.accepted, "benchmark goal rejected"
        rfut = handle.get_result_async()
        while not rfut.done():
            time.sleep(0.001)
        wall = time.perf_counter() - t0
        res = rfut.result().result
        if proc is not None:
            js_n, fp_n = (int(x) for x in proc.communicate(timeout=180)[0].split())
            counts.update(js=js_n, fp=fp_n)
        elif no_subscriber:
            pass
        else:
            closed.wait(30.0)         # count what the subscriber received, late ones included
            time.sleep(0.5)
        steps = executed_steps(node.runner, candidate, list(res.fell), list(res.fall_time))
        every = stream_every(float(publish_rate))
        n_published = -(-(steps // node.runner.nstep) // every) if every else 0   # ~ stream samples
        return (steps / wall, steps * node.model.opt.timestep, steps, int(res.falls), counts["js"],
                counts["fp"], n_published)
    finally:
        if proc is not None and proc.poll() is None:
            proc.kill()
        executor.shutdown(timeout_sec=5.0)
        node.destroy_node()
        sub.destroy_node()
        rclpy.shutdown(context=ctx)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repetitions", type=int, default=2, help="runs per measurement (default 2)")
    ap.add_argument("--rounds", type=int, default=3, help="interleaved measurement rounds (default 3)")
    ap.add_argument("--cycles", type=int, default=5, help="candidate cycles per run (default 5)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--noise", type=float, default=1.0, help="run-noise scale (default 1 = the runner's)")
    ap.add_argument("--publish-rate", type=float, default=100.0, help="node publish rate, Hz sim time")
    ap.add_argument("--switch-interval", type=float, default=0.0,
                    help="sys.setswitchinterval for the node runs (s; 0 = Python's default 5 ms)")
    args = ap.parse_args(argv)

    from gait_sim_node import trial as trial_mod
    from gait_sim_node.gait import cpg_gait
    from gait_sim_node.model import load_model
    from gait_sim_node.sim_node import CONTROL_RATE_HZ, INITIAL_CYCLES
    from gait_sim_node.trial import scaled_noise

    initial = cpg_gait(n_cycles=INITIAL_CYCLES, control_rate=CONTROL_RATE_HZ)
    runner = trial_mod.TrialRunner(model=load_model(), initial_gait=initial, noise=scaled_noise(args.noise))
    candidate = initial.repeat(args.cycles)
    # warm-up (first-call allocations, caches)
    bare_steps_per_s(runner, candidate.repeat(1), 1)
    if args.switch_interval > 0:
        sys.setswitchinterval(args.switch_interval)

    # Interleaved rounds, best of each: on a shared machine other processes only ever slow a
    # measurement down, so the fastest round is the least disturbed one (the ratios compare
    # like with like); the median is printed too.
    rates = {"bare": [], "trial": [], "node-0": [], "node": [], "node-in": []}
    info = {}
    for r in range(args.rounds):
        b, _, b_n = bare_steps_per_s(runner, candidate, args.repetitions)
        rates["bare"].append(b)
        t, _, t_n, t_f = trial_steps_per_s(runner, candidate, args.repetitions, args.seed)
        rates["trial"].append(t)
        z, _, z_n, z_f, _, _, _ = node_steps_per_s(
            args.cycles, args.repetitions, args.seed, args.publish_rate, args.noise, no_subscriber=True)
        rates["node-0"].append(z)
        n, _, n_n, n_f, n_js, n_fp, n_pub = node_steps_per_s(
            args.cycles, args.repetitions, args.seed, args.publish_rate, args.noise, external_subscriber=True)
        rates["node"].append(n)
        i, _, i_n, i_f, i_js, i_fp, _ = node_steps_per_s(
            args.cycles, args.repetitions, args.seed, args.publish_rate, args.noise, external_subscriber=False)
        rates["node-in"].append(i)
        info = dict(steps={"bare": b_n, "trial": t_n, "node-0": z_n, "node": n_n, "node-in": i_n},
                    falls={"bare": "-", "trial": t_f, "node-0": z_f, "node": n_f, "node-in": i_f},
                    n_pub=n_pub, ext=(n_fp, n_js), inp=(i_fp, i_js))
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rates.items())
              + " steps/s", flush=True)

    dt = runner.model.opt.timestep
    best = {k: max(v) for k, v in rates.items()}
    notes = {"node-0": "node publishing, no subscriber (floor cost of the node path)",
             "node": "counting subscriber in another process (competes for the 2 cores)",
             "node-in": "counting subscriber in the node's process and executor (GIL shared, as in `graph`)"}
    print(f"\nROS_DOMAIN_ID {os.environ['ROS_DOMAIN_ID']}; model timestep {dt * 1e3:g} ms, control {runner.control_rate:g} Hz ({runner.nstep} steps/sample); "
          f"workload per measurement: {args.repetitions} runs x ({args.cycles} cycles of the CPG gait + "
          f"blend/stand), noise x{args.noise:g}; best of {args.rounds} interleaved rounds")
    print(f"{'':8s} {'steps/s':>9s} {'median':>9s} {'ratio':>6s} {'RTF':>6s} {'steps':>6s} {'falls':>5s}")
    for k, v in rates.items():
        print(f"{k:8s} {best[k]:9.0f} {float(np.median(v)):9.0f} {best[k] / best['bare']:6.3f} "
              f"{best[k] * dt:6.2f} {info['steps'][k]:6d} {info['falls'][k]!s:>5s}  {notes.get(k, '')}")
    print(f"published per trial: ~{info['n_pub']} foot_pressure at publish_rate {args.publish_rate:g} Hz "
          f"+ {args.repetitions} foot_pressure_series; last round received: other process {info['ext'][0]} "
          f"foot_pressure + {info['ext'][1]} joint_states (both best effort), same process "
          f"{info['inp'][0]} + {info['inp'][1]}")
    tr, nr = best["trial"] / best["bare"], best["node"] / best["bare"]
    print(f"targets: trial/bare = {tr:.3f} (>= 0.9: {'OK' if tr >= 0.9 else 'BELOW'}); "
          f"node/bare = {nr:.3f} (>= 0.7: {'OK' if nr >= 0.7 else 'BELOW'})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
