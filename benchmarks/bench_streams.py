#!/usr/bin/env python3
"""What the per-sample streams cost a sim worker: its CPU per evaluation with them off and on.

    . ./env.sh && python benchmarks/bench_streams.py [--rounds 16] [--candidates 4]

One ``sim`` worker process (``gait_sim_node.entry_points.sim``, as ``ros2 run gait_sim_node
sim`` starts it) serves ExecuteGait goals from this process: the bench_graph candidates (the
CPG gait blended toward the default human reference, alpha = 0, 0.02, ...), 5 runs each, seeded
as the offline evaluator seeds them. Each round runs the candidates under three settings, in an
order that alternates between rounds:

- ``off``: ``publish_rate`` = ``tf_rate`` = 0 (what ``experiment --graph`` uses): no
  RobotStateSeries, no stream;
- ``on``: the sim's defaults (25 Hz /joint_states and /foot_pressure, 5 Hz /tf) with nobody
  subscribed: the runs' samples are captured and one RobotStateSeries per run is made and
  published, but DDS sends it nowhere;
- ``on + reader``: the same with a subscriber to ``robot_state_series`` in this process (what
  the run recorder is): DDS delivers each run's series (about 0.28 MB) to another process.

Printed: the sim process's CPU ms per evaluation (``/proc``) for each setting (median of the
rounds) and the per-round ratios to ``off`` (median): this machine's speed drifts by 10-30 %
within minutes, so only ratios of adjacent chunks mean much. The ROS domain is one of its own.
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

import numpy as np

from bench_graph import cpu_seconds, offline_seeds   # this folder: run as a script

SETTINGS = ("off", "on", "on + reader")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=16)
    p.add_argument("--candidates", type=int, default=4, help="evaluations per setting per round")
    args = p.parse_args()
    os.environ["ROS_DOMAIN_ID"] = str(102 + os.getpid() % 100)

    import rclpy
    from rcl_interfaces.srv import SetParameters
    from rclpy.action import ActionClient
    from rclpy.parameter import Parameter

    from gait_interfaces.action import ExecuteGait
    from gait_interfaces.msg import RobotStateSeries
    from gait_optimizer_node.conversions import arrays_to_trajectory
    from gait_optimizer_node.experiment import load_problem
    from gait_sim_node.method import SEQUENCE_CYCLES
    from gait_sim_node.namespaces import STATE_SERIES_TOPIC
    from gait_sim_node.qos import SERIES_QOS
    from gait_sim_node.sim_params import DEFAULT_PUBLISH_RATE_HZ, DEFAULT_TF_RATE_HZ

    problem, _gait = load_problem([], SEQUENCE_CYCLES)
    gaits = [arrays_to_trajectory(problem.joint_names, problem.times,
                                  problem.gait(np.full(len(problem.group_names), 0.02 * k)))
             for k in range(args.candidates)]
    sim = subprocess.Popen([sys.executable, "-c", "from gait_sim_node.entry_points import sim; sim()",
                            "--ros-args", "--log-level", "warn"])
    rclpy.init()
    node = rclpy.create_node("bench_streams")
    try:
        client = ActionClient(node, ExecuteGait, "execute_gait")
        params = node.create_client(SetParameters, "gait_sim/set_parameters")
        if not (client.wait_for_server(timeout_sec=60) and params.wait_for_service(timeout_sec=30)):
            raise SystemExit("bench_streams: the sim worker did not come up")

        def call(future):
            rclpy.spin_until_future_complete(node, future)
            return future.result()

        def set_streams(on: bool) -> None:
            rates = (DEFAULT_PUBLISH_RATE_HZ, DEFAULT_TF_RATE_HZ) if on else (0.0, 0.0)
            req = SetParameters.Request(parameters=[Parameter("publish_rate", value=rates[0]).to_parameter_msg(),
                                                    Parameter("tf_rate", value=rates[1]).to_parameter_msg()])
            assert all(r.successful for r in call(params.call_async(req)).results)

        seeds = offline_seeds(len(gaits), 5)

        def evaluate(k: int, gait) -> None:
            goal = ExecuteGait.Goal(trial_id=f"c{k}", gait=gait, repetitions=5, seed=seeds[k], use_seed=True)
            handle = call(client.send_goal_async(goal))
            assert handle.accepted
            call(handle.get_result_async())

        received = [0]
        evaluate(0, gaits[0])                                   # warm-up
        cpu = {s: [] for s in SETTINGS}
        for r in range(args.rounds):
            for setting in (SETTINGS if r % 2 == 0 else SETTINGS[::-1]):
                set_streams(setting != "off")
                reader = None
                if setting == "on + reader":
                    reader = node.create_subscription(RobotStateSeries, STATE_SERIES_TOPIC,
                                                      lambda _m: received.__setitem__(0, received[0] + 1), SERIES_QOS)
                    deadline = time.monotonic() + 5.0
                    while node.count_publishers(STATE_SERIES_TOPIC) and reader.get_publisher_count() < 1 \
                            and time.monotonic() < deadline:
                        rclpy.spin_once(node, timeout_sec=0.05)
                before = cpu_seconds(sim.pid)
                for k, gait in enumerate(gaits):
                    evaluate(k, gait)
                cpu[setting].append(1e3 * (cpu_seconds(sim.pid) - before) / len(gaits))
                if reader is not None:
                    node.destroy_subscription(reader)
            print(f"  round {r + 1}/{args.rounds}: " + ", ".join(f"{s} {cpu[s][-1]:.0f}" for s in SETTINGS)
                  + " ms sim CPU per evaluation", flush=True)
        print(f"\n{args.candidates} candidates x 5 runs per setting and round, {args.rounds} rounds; "
              f"{received[0]} RobotStateSeries received by the reader")
        for s in SETTINGS:
            ratio = [a / b for a, b in zip(cpu[s], cpu["off"])]
            print(f"  {s:12s} {np.median(cpu[s]):6.0f} ms sim CPU per evaluation (median); "
                  f"x{np.median(ratio):.3f} off (median of rounds), mean x{np.mean(ratio):.3f}")
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
        sim.terminate()
        sim.wait(timeout=30)


if __name__ == "__main__":
    main()
