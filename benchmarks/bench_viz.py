#!/usr/bin/env python3
"""Cost of the robot's poses on /tf: the whole graph at several ``tf_rate`` values.

    . ./env.sh && python benchmarks/bench_viz.py [--rounds 3] [--rates 0 5 10 25] [--evaluations 8]

Runs ``bench_graph.through_graph`` (the whole graph in one process: sim workers, preprocessor,
monitor, recorder, the optimizer's evaluation path; recording on) with 1 and 2 workers, with the
sim node's ``tf_rate`` default set per variant (the graph's options do not carry it), in
interleaved rounds. Prints evaluations/s, the bag's size and its /tf message count per round,
then best and median per variant. On a shared machine the rounds scatter: compare medians.
"""
from __future__ import annotations

import argparse
import os
import pathlib
import sys
import tempfile


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--rounds", type=int, default=3)
    ap.add_argument("--rates", type=float, nargs="+", default=[0.0, 5.0, 10.0, 25.0],
                    help="tf_rate values, Hz of simulated time")
    ap.add_argument("--evaluations", type=int, default=8)
    ap.add_argument("--repetitions", type=int, default=5)
    args = ap.parse_args(argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    sys.path.insert(0, str(pathlib.Path(__file__).resolve().parent))
    import numpy as np

    import bench_graph
    import gait_sim_node.sim_node as sim_node
    from gait_optimizer_node.experiment import load_problem
    from gait_recorder.recording import summarize

    problem, _ = load_problem([], 5)
    alphas = [np.full(len(problem.group_names), 0.02 * k) for k in range(args.evaluations)]
    results: dict = {}
    for r in range(args.rounds):
        for workers in (1, 2):
            for rate in args.rates:
                sim_node.DEFAULT_TF_RATE_HZ = rate        # what SimNode declares tf_rate with
                tmp = tempfile.mkdtemp(prefix="bench_viz_")
                tempfile.tempdir = tmp                     # through_graph's bag_dir goes here
                try:
                    eps, _ = bench_graph.through_graph(alphas, args.repetitions, workers)
                finally:
                    tempfile.tempdir = None
                bags = [b for b in pathlib.Path(tmp).glob("bench_graph_*/*") if b.is_dir()]
                size = sum(f.stat().st_size for b in bags for f in b.iterdir())
                summary = summarize(bags[0])
                n_tf = sum(t.count for t in summary.topics if t.name == "/tf")
                results.setdefault((workers, rate), []).append(eps)
                print(f"round {r + 1} graph-{workers} tf_rate {rate:g}: {eps:.3f} evaluations/s, bag "
                      f"{size / 2 ** 20:.2f} MiB, /tf {n_tf} of {summary.message_count} messages", flush=True)
    for (workers, rate), v in sorted(results.items()):
        print(f"graph-{workers} tf_rate {rate:g}: best {max(v):.3f}, median {float(np.median(v)):.3f} "
              f"evaluations/s ({len(v)} rounds)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
