#!/usr/bin/env python3
"""Soak: N stability evaluations through the whole graph; memory, file descriptors and speed.

    . ./env.sh && python benchmarks/soak.py [--evaluations 1000] [--workers 1] [--repetitions 1]

The graph (sim workers, preprocessor, monitor, recorder, optimizer: ``graph.make_nodes``) runs
in this process, spun by ``GraphExecutors`` as ``ros2 run gait_optimizer_node graph`` spins it,
in a ROS domain of its own (``--domain-id``, default 200 + pid % 30; discovery on localhost).
A client node sends OptimizeGait goals one after another (hill climbing, ``--max-iterations``
iterations of D = ``--candidates``, ``--repetitions`` runs per evaluation, server defaults
otherwise: balance filter, ankle stabiliser, confirmations, the 20-run final verification), so
every part of the product's path is exercised: ExecuteGait trials, /foot_pressure_series,
verdicts, a bag, a report and plots per goal. An evaluation is one trial verdict on
/stability_verdict (``repetition == -1``), counted by the client. When N are done the running
goal is cancelled.

Every ``--every`` evaluations it prints: evaluations, wall time, RSS (MiB), open file
descriptors and threads of the process (/proc/self), evaluations/s over the last block and
overall. At the end: RSS growth between evaluation ``--every`` (after warm-up) and N, in %, and
the change in file descriptors and threads. ``--tracemalloc`` adds the 10 largest Python
allocation growths between the same two points (very slow); ``--malloc-trim`` hands the memory
glibc's allocator keeps after a free back to the system (``malloc_trim(0)``) before each sample, a
diagnostic that separates retained objects from the allocator's high-water mark. Bags go to a
temporary folder, deleted after each goal unless ``--keep-bags``.
"""
from __future__ import annotations

import argparse
import os
import shutil
import sys
import tempfile
import threading
import time


def proc_stats() -> dict:
    """RSS (MiB), open fds and threads of this process, from /proc (no psutil here)."""
    rss_kib = 0
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                rss_kib = int(line.split()[1])
    return {"rss_mib": rss_kib / 1024.0, "fds": len(os.listdir("/proc/self/fd")),
            "threads": len(os.listdir("/proc/self/task"))}


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--evaluations", type=int, default=1000, help="stability evaluations to run (N)")
    p.add_argument("--every", type=int, default=100, help="print a line every this many evaluations")
    p.add_argument("--workers", type=int, default=1, help="sim workers of the graph")
    p.add_argument("--repetitions", type=int, default=1, help="runs per evaluation")
    p.add_argument("--max-iterations", type=int, default=3, help="hill-climbing iterations per goal")
    p.add_argument("--candidates", type=int, default=2, help="hill climbing's D per goal")
    p.add_argument("--publish-rate", type=float, default=25.0, help="graph's --publish-rate (Hz sim time)")
    p.add_argument("--domain-id", type=int, default=None,
                   help="ROS_DOMAIN_ID of the soak's graph (default: $ROS_DOMAIN_ID, else 200 + pid %% 30)")
    p.add_argument("--keep-bags", action="store_true", help="keep the goals' bags (printed folder)")
    p.add_argument("--tracemalloc", action="store_true", help="report Python allocation growth (very slow)")
    p.add_argument("--malloc-trim", action="store_true",
                   help="diagnostic: glibc malloc_trim(0) before each sample (RSS without freed heap)")
    args = p.parse_args(argv)
    if args.evaluations < args.every or args.every < 1:
        p.error("--evaluations must be >= --every >= 1")

    domain = args.domain_id if args.domain_id is not None else int(
        os.environ.get("ROS_DOMAIN_ID", 200 + os.getpid() % 30))
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    if args.tracemalloc:
        import tracemalloc
        tracemalloc.start(12)

    import rclpy
    from rclpy.action import ActionClient
    from rclpy.context import Context
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from gait_interfaces.action import OptimizeGait
    from gait_interfaces.msg import StabilityVerdict
    from gait_optimizer_node.graph import GraphExecutors, build_parser, make_nodes

    bag_dir = tempfile.mkdtemp(prefix="soak_bags_")
    ctx = Context()
    rclpy.init(context=ctx)
    graph_args = build_parser().parse_args(["--workers", str(args.workers), "--bag-dir", bag_dir,
                                            "--publish-rate", str(args.publish_rate)])
    nodes = make_nodes(graph_args, context=ctx)
    client_node = rclpy.create_node("soak_client", context=ctx)
    count = [0]
    lock = threading.Lock()

    def on_verdict(msg):
        if msg.repetition == -1:
            with lock:
                count[0] += 1

    client_node.create_subscription(StabilityVerdict, "/stability_verdict", on_verdict, QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.RELIABLE, history=HistoryPolicy.KEEP_LAST))
    client = ActionClient(client_node, OptimizeGait, "/optimize_gait")
    runner = GraphExecutors(nodes + [client_node]).start()
    print(f"soak: {args.evaluations} evaluations x {args.repetitions} run(s), {args.workers} worker(s), "
          f"ROS_DOMAIN_ID={domain}, pid {os.getpid()}, bags in {bag_dir}", flush=True)

    def evaluations() -> int:
        with lock:
            return count[0]

    rows = []                  # (evaluations, wall s, stats)
    snapshots = {}
    t0 = time.monotonic()
    next_mark = args.every

    def sample():
        nonlocal next_mark
        n = evaluations()
        while n >= next_mark and next_mark <= args.evaluations:
            if args.malloc_trim:
                import ctypes
                ctypes.CDLL("libc.so.6").malloc_trim(0)
            st, now = proc_stats(), time.monotonic() - t0
            prev_n, prev_t = (rows[-1][0], rows[-1][1]) if rows else (0, 0.0)
            rows.append((n, now, st))
            block = (n - prev_n) / max(now - prev_t, 1e-9)
            print(f"  {n:5d} evaluations  {now:7.1f} s  RSS {st['rss_mib']:7.1f} MiB  fds {st['fds']:4d}  "
                  f"threads {st['threads']:3d}  {block:5.2f} eval/s (last {n - prev_n}), "
                  f"{n / now:5.2f} eval/s overall", flush=True)
            if args.tracemalloc and next_mark in (args.every, args.evaluations):
                import tracemalloc
                snapshots[next_mark] = tracemalloc.take_snapshot()
            next_mark += args.every

    goals = failures = 0
    try:
        if not client.wait_for_server(timeout_sec=60.0):
            print("soak: no /optimize_gait server", file=sys.stderr)
            return 1
        done = False
        while not done:
            goal = OptimizeGait.Goal(method="hill_climbing", candidates=args.candidates,
                                     max_iterations=args.max_iterations, seed=goals, repetitions=args.repetitions,
                                     run_name=f"soak_{goals:04d}")
            send = client.send_goal_async(goal)
            while not send.done():
                time.sleep(0.05)
            handle = send.result()
            if not handle.accepted:      # e.g. references not in yet: try again shortly
                failures += 1
                if failures > 20:
                    print("soak: goals keep being rejected (see the optimizer's log)", file=sys.stderr)
                    return 1
                time.sleep(1.0)
                continue
            goals += 1
            result = handle.get_result_async()
            cancelled = False
            while not result.done():
                sample()
                if evaluations() >= args.evaluations and not cancelled:
                    handle.cancel_goal_async()
                    cancelled = True
                time.sleep(0.1)
            wrapped = result.result()
            if wrapped.status not in (4, 5):            # succeeded / canceled
                print(f"soak: goal {goals} ended with status {wrapped.status}: {wrapped.result.message}",
                      file=sys.stderr)
            sample()
            done = evaluations() >= args.evaluations
            if not args.keep_bags:
                for entry in os.listdir(bag_dir):
                    shutil.rmtree(os.path.join(bag_dir, entry), ignore_errors=True)
        assert runner.alive() and not runner.errors, f"a node's executor died: {runner.errors}"
    finally:
        runner.shutdown()
        rclpy.try_shutdown(context=ctx)
        if not args.keep_bags:
            shutil.rmtree(bag_dir, ignore_errors=True)

    first, last = rows[0], rows[-1]
    growth = 100.0 * (last[2]["rss_mib"] - first[2]["rss_mib"]) / first[2]["rss_mib"]
    wall = last[1]
    print(f"\nsoak: {last[0]} evaluations in {goals} goals, {wall:.0f} s, {last[0] / wall:.2f} evaluations/s "
          f"({(last[0] - first[0]) / (last[1] - first[1]):.2f} from evaluation {first[0]} to {last[0]})")
    print(f"  RSS at evaluation {first[0]}: {first[2]['rss_mib']:.1f} MiB, at {last[0]}: "
          f"{last[2]['rss_mib']:.1f} MiB: growth {growth:+.1f} %")
    print(f"  open fds: {first[2]['fds']} -> {last[2]['fds']} ({last[2]['fds'] - first[2]['fds']:+d}); "
          f"threads: {first[2]['threads']} -> {last[2]['threads']}")
    if len(snapshots) == 2:
        stats = snapshots[args.evaluations].compare_to(snapshots[args.every], "traceback")
        print("  largest Python allocation growths:")
        for s in stats[:10]:
            print(f"    {s.size_diff / 1024:+9.1f} KiB {s.count_diff:+7d} blocks  "
                  f"{s.traceback.format()[-1].strip() if s.traceback else ''}")
            for line in s.traceback.format()[-6:-1]:
                print(f"        {line.strip()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
