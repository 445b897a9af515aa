#!/usr/bin/env python3
"""Stability evaluations per second: offline vs through the whole graph, 1 and 2 workers.

    . ./env.sh && python benchmarks/bench_graph.py [--evaluations 12] [--repetitions 5] [--rounds 3]

All variants judge the same candidates (the initial gait and small uniform steps toward the
human reference, alpha = 0, 0.02, 0.04, ...), ``--repetitions`` runs each, with the same noise
seeds (the offline evaluator's, ``offline_seeds``), so every path executes identical runs:

1. offline-1:  LocalEvaluator, one process (TrialRunner + the monitor's verdict functions);
2. offline-2:  LocalEvaluator on two worker processes;
3. graph-1:    the whole graph in one process (sim worker, preprocessor, monitor, recorder,
               optimizer's evaluation path) with one sim worker, via the optimizer node's
               ``evaluate_gaits`` (ExecuteGait goals + /stability_verdict), recording on;
4. graph-2:    the same with two sim workers evaluating candidates in parallel;
5. process-graph-1 / -2: the graph's default layout, a process per node (``graph --processes``:
               the same commands and parameters, ``graph.process_commands``) for the sim
               workers, the preprocessor and the monitor; the optimizer and its recorder in this
               process, driven through ``evaluate_gaits`` exactly as in 3. and 4.

Printed: evaluations per second of each, and ratios in one run (graph / offline; 2 / 1 workers).

``--paired``: instead, for 1 and then 2 workers, ONE offline evaluator and ONE process graph stay
up, and ``--rounds`` rounds alternate the two on the same candidates (which goes first
alternates too). This machine's speed drifts by 10-30 % within minutes, so ratios of adjacent
chunks are steadier than a best round of each; printed are the ratio of the totals and the
median of the per-round ratios, and the CPU the idle graph's child processes used while the
offline chunks ran (what they may have taken from offline).
"""
from __future__ import annotations

import argparse
import os
import tempfile
import time

import numpy as np


def offline(problem, gait, alphas, repetitions, workers):
    from gait_optimizer_node.local_eval import LocalEvaluator
    with LocalEvaluator(problem, gait, repetitions=repetitions, workers=workers, seed=SEED) as ev:
        ev([alphas[0]])  # warm up the pool (process start, model load)
        ev.reset(SEED)
        t = time.perf_counter()
        out = ev(alphas)
        return len(alphas) / (time.perf_counter() - t), out


class _Handle:  # the evaluation path only polls for cancellation
    is_cancel_requested = False


def _warm_graph(optimizer, alphas, repetitions, workers, run_name):
    """The candidates' goal gaits (from the graph's references), a recording named ``run_name``
    started, and one trial on every worker done: the gaits (JointTrajectory each)."""
    from gait_optimizer_node.conversions import arrays_to_trajectory, problem_from_trajectories
    problem = problem_from_trajectories(*optimizer.wait_references(_Handle()))
    gaits = [arrays_to_trajectory(problem.joint_names, problem.times, problem.gait(a)) for a in alphas]
    optimizer.start_recording(run_name)
    warm = optimizer.evaluate_gaits(gaits[:workers], [f"warm{k}" for k in range(workers)], repetitions,
                                    list(range(workers)), _Handle())
    assert len(warm) == workers
    return gaits


#: The offline evaluator's seed (``LocalEvaluator(seed=...)`` and ``reset``), whose seeds the
#: graph's chunks take too, so both paths execute the same noisy runs.
SEED = 1


def offline_seeds(n: int, repetitions: int) -> list[int]:
    """The run-0 noise seeds the offline evaluator draws for its first ``n`` evaluations after
    ``reset(SEED)`` (``run.seed_of``): the ``seeds`` of the graph's ``evaluate_gaits``."""
    from gait_optimizer_node.run import seed_of
    return [seed_of(SEED, k, repetitions) for k in range(n)]


def _evaluate(optimizer, alphas, repetitions, workers):
    """Warm up every worker, then time ``evaluate_gaits`` over ``alphas``: (evaluations/s, stable flags)."""
    gaits = _warm_graph(optimizer, alphas, repetitions, workers, f"bench_{workers}")
    t = time.perf_counter()
    out = optimizer.evaluate_gaits(gaits, [f"e{k}" for k in range(len(gaits))], repetitions,
                                   offline_seeds(len(gaits), repetitions), _Handle())
    rate = len(gaits) / (time.perf_counter() - t)
    return rate, [e.stable for e in out]


def through_processes(alphas, repetitions, workers, rates=()):
    """The process-per-node layout: sim workers, preprocessor and monitor as the launcher starts
    them (``graph.process_commands``, supervised children), optimizer + recorder here
    (``graph_eval.ProcessGraph``, which ``experiment --graph`` uses too)."""
    from gait_optimizer_node import graph
    from gait_optimizer_node.graph_eval import ProcessGraph

    bag_dir = tempfile.mkdtemp(prefix="bench_graph_proc_")
    args = graph.build_parser().parse_args(["--workers", str(workers), "--bag-dir", bag_dir, *rates])
    with ProcessGraph(args) as g:
        return _evaluate(g.optimizer, alphas, repetitions, workers)


def cpu_seconds(pid: int) -> float:
    """User + system CPU seconds used so far by process ``pid`` (Linux /proc; 0 once it is gone)."""
    try:
        with open(f"/proc/{pid}/stat") as f:
            fields = f.read().rsplit(")", 1)[1].split()
    except OSError:
        return 0.0
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")      # utime, stime (fields 14, 15)


def paired(problem, gait, alphas, repetitions, workers, rounds, rates=()):
    """Offline and the process graph side by side, alternating chunks of ``alphas``: the two
    lists of chunk wall times [s] and the graph children's CPU share [cores] during offline."""
    from gait_optimizer_node import graph
    from gait_optimizer_node.graph_eval import ProcessGraph
    from gait_optimizer_node.local_eval import LocalEvaluator

    bag_dir = tempfile.mkdtemp(prefix="bench_graph_paired_")
    args = graph.build_parser().parse_args(["--workers", str(workers), "--bag-dir", bag_dir, *rates])
    times = {"offline": [], "graph": []}
    idle_cpu, idle_wall = 0.0, 0.0
    busy: dict = {}                  # process label -> CPU s during the graph chunks
    with LocalEvaluator(problem, gait, repetitions=repetitions, workers=workers, seed=SEED) as ev, \
            ProcessGraph(args) as g:
        opt = g.optimizer
        gaits = _warm_graph(opt, alphas, repetitions, workers, f"paired_{workers}")
        ev([alphas[0]])                                   # warm up: pool start, model load
        pids = [c.proc.pid for c in g.children] + [os.getpid()]      # the children, then this process
        labels = [c.spec.label for c in g.children] + ["optimizer + recorder (this process)"]
        for r in range(rounds):
            for variant in (("offline", "graph") if r % 2 == 0 else ("graph", "offline")):
                t = time.perf_counter()
                per = [cpu_seconds(pid) for pid in pids]
                if variant == "offline":
                    ev.reset(SEED)
                    ev(alphas)
                else:
                    out = opt.evaluate_gaits(gaits, [f"r{r}e{k}" for k in range(len(gaits))], repetitions,
                                             offline_seeds(len(gaits), repetitions), _Handle())
                    assert len(out) == len(gaits)
                wall = time.perf_counter() - t
                times[variant].append(wall)
                used = [cpu_seconds(pid) - before for pid, before in zip(pids, per)]
                if variant == "offline":          # the graph's children only (offline-1 runs here)
                    idle_cpu += sum(used[:-1])
                    idle_wall += wall
                else:
                    for label, u in zip(labels, used):
                        busy[label] = busy.get(label, 0.0) + u
            print(f"  {workers} worker(s), round {r + 1}/{rounds}: offline {len(alphas) / times['offline'][-1]:.2f}, "
                  f"graph {len(alphas) / times['graph'][-1]:.2f} evaluations/s", flush=True)
    n = rounds * len(alphas)
    return times, idle_cpu / idle_wall if idle_wall else 0.0, {k: v / n for k, v in busy.items()}


def report_paired(n_eval, results) -> None:
    rate = {}
    for w, (times, idle, busy) in results.items():
        off, gr = n_eval * len(times["offline"]) / sum(times["offline"]), n_eval * len(times["graph"]) / sum(times["graph"])
        per_round = [o / g for o, g in zip(times["offline"], times["graph"])]     # graph rate / offline rate
        rate[w] = (off, gr)
        print(f"  {w} worker(s): offline {off:.3f}, process graph {gr:.3f} evaluations/s (totals over "
              f"{len(times['graph'])} rounds); graph / offline = {gr / off:.3f} (totals), "
              f"{float(np.median(per_round)):.3f} (median of rounds, range {min(per_round):.3f}-{max(per_round):.3f}); "
              f"{1 / gr:.3f} s per evaluation through the graph; the idle graph's children used "
              f"{idle:.3f} cores during the offline chunks")
        print("    CPU ms per evaluation through the graph: " + ", ".join(f"{k} {1e3 * v:.0f}" for k, v in busy.items()))
    if 1 in rate and 2 in rate:
        print(f"  2 / 1 workers: offline {rate[2][0] / rate[1][0]:.2f}, process graph {rate[2][1] / rate[1][1]:.2f}")


def through_graph(alphas, repetitions, workers, rates=()):
    import rclpy
    from rclpy.context import Context

    from gait_optimizer_node.graph import GraphExecutors, build_parser, make_nodes

    ctx = Context()
    rclpy.init(context=ctx)
    bag_dir = tempfile.mkdtemp(prefix="bench_graph_")
    args = build_parser().parse_args(["--workers", str(workers), "--bag-dir", bag_dir, *rates])
    nodes = make_nodes(args, context=ctx)
    optimizer = nodes[-1]
    runner = GraphExecutors(nodes).start()

    try:
        return _evaluate(optimizer, alphas, repetitions, workers)
    finally:
        runner.shutdown()
        rclpy.try_shutdown(context=ctx)


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--evaluations", type=int, default=12)
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (best reported)")
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--publish-rate", type=float, default=None,
                   help="graph's --publish-rate (Hz sim time; 0 = no streams); default the graph's (25)")
    p.add_argument("--joint-states-rate", type=float, default=None,
                   help="graph's --joint-states-rate (Hz; 0 = --publish-rate); default the graph's (0: --publish-rate)")
    p.add_argument("--tf-rate", type=float, default=None,
                   help="graph's --tf-rate (Hz sim time; 0 = no /tf); default the graph's (5)")
    p.add_argument("--no-processes", action="store_true", help="skip the process-per-node variants")
    p.add_argument("--no-single-process", action="store_true", help="skip the one-process graph variants")
    p.add_argument("--paired", action="store_true",
                   help="offline vs the process graph only, both kept up, alternating chunks (module doc)")
    args = p.parse_args()
    from gait_optimizer_node.graph_eval import stream_arguments
    rates_args = stream_arguments(args.publish_rate, args.joint_states_rate, args.tf_rate)
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    from gait_optimizer_node.experiment import load_problem
    from gait_sim_node.method import SEQUENCE_CYCLES
    problem, gait = load_problem([], SEQUENCE_CYCLES)
    alphas = [np.full(len(problem.group_names), 0.02 * k) for k in range(args.evaluations)]
    if args.paired:
        results = {w: paired(problem, gait, alphas, args.repetitions, w, args.rounds, rates_args) for w in (1, 2)}
        print(f"\n{args.evaluations} candidates x {args.repetitions} runs each per chunk, graph streams "
              f"{' '.join(rates_args) or 'at the graph defaults'}; offline and process graph alternating:")
        report_paired(args.evaluations, results)
        return
    variants = {
        "offline-1": lambda: offline(problem, gait, alphas, args.repetitions, 1),
        "offline-2": lambda: offline(problem, gait, alphas, args.repetitions, 2),
    }
    if not args.no_single_process:
        variants["graph-1"] = lambda: through_graph(alphas, args.repetitions, 1, rates_args)
        variants["graph-2"] = lambda: through_graph(alphas, args.repetitions, 2, rates_args)
    if not args.no_processes:
        variants["process-graph-1"] = lambda: through_processes(alphas, args.repetitions, 1, rates_args)
        variants["process-graph-2"] = lambda: through_processes(alphas, args.repetitions, 2, rates_args)
    # interleaved rounds, best round reported (other load on a shared machine only slows a
    # measurement down), median beside it
    measured = {k: [] for k in variants}
    stable = {}
    for r in range(args.rounds):
        for k, run in variants.items():
            rate, flags = run()
            measured[k].append(rate)
            stable[k] = sum(bool(f) for f in flags)
        print(f"round {r + 1}/{args.rounds}: " + ", ".join(f"{k} {v[-1]:.2f}" for k, v in measured.items()),
              flush=True)
    rates = {k: max(v) for k, v in measured.items()}
    print(f"\n{args.evaluations} candidates x {args.repetitions} runs each, graph streams "
          f"{' '.join(rates_args) or 'at the graph defaults'}; best of {args.rounds} interleaved rounds "
          f"(median in brackets); stable candidates: " + ", ".join(f"{k} {v}" for k, v in stable.items()))
    for k, v in rates.items():
        print(f"  {k:16s} {v:6.3f} evaluations/s  ({float(np.median(measured[k])):.3f})  "
              f"{1 / v:.3f} s per evaluation")
    print(f"  ratios: offline-2 / offline-1 = {rates['offline-2'] / rates['offline-1']:.2f}")
    if "graph-1" in rates:
        print(f"  graph-1 / offline-1 = {rates['graph-1'] / rates['offline-1']:.3f}, "
              f"graph-2 / offline-2 = {rates['graph-2'] / rates['offline-2']:.3f}, "
              f"graph-2 / graph-1 = {rates['graph-2'] / rates['graph-1']:.2f}")
    if "process-graph-1" in rates:
        p1, p2 = rates["process-graph-1"], rates["process-graph-2"]
        print(f"  process-graph-1 / offline-1 = {p1 / rates['offline-1']:.3f}, "
              f"process-graph-2 / offline-2 = {p2 / rates['offline-2']:.3f}, "
              f"process-graph-2 / process-graph-1 = {p2 / p1:.2f}; one evaluation ({args.repetitions} runs) "
              f"through the process graph: {1 / p1:.3f} s wall with 1 worker, {1 / p2:.3f} s per "
              f"evaluation with 2")


if __name__ == "__main__":
    main()
