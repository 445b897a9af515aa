#!/usr/bin/env python3
"""How independent are this machine's cores? One trial runner's speed alone and beside a neighbour.

    . ./env.sh && python benchmarks/bench_cores.py [--rounds 4]

The graph's 2-worker bar (issue 9: >= 0.9 x offline with 2 workers) assumes that work on one core
leaves the other core's simulation alone. On a virtual machine whose two vCPUs share a physical
core (SMT siblings on the host, which ``lscpu`` inside the guest does not show), that is not
true: whatever the graph spends on messages and bags then also slows the simulators. This prints
the time of 5 runs of the CPG gait (the work of one evaluation, ``TrialRunner.run``) in this
process, alone and with one neighbour process busy on the other core:

- another trial runner (what offline-2 and graph-2 have: two simulators);
- a pure-Python busy loop (what the optimizer, recorder and monitor look like to the CPU);
- the same loop at 20 % duty (about what the graph's non-simulator processes use per evaluation).

Each neighbour's figure is the ratio to the median of the "alone" rounds measured around it.
Then the same evaluation pinned to each core in turn (``os.sched_setaffinity``, alternating):
on a virtual machine the vCPUs need not run at one speed, and a benchmark that compares two
processes compares the cores the scheduler put them on too.
"""
from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time

NEIGHBOURS = {
    "another trial runner": [sys.executable, __file__, "--neighbour"],
    "pure-Python busy loop": [sys.executable, "-c", "while True: pass"],
    "busy loop at 20 % duty": [sys.executable, "-c",
                               "import time\nwhile True:\n t = time.perf_counter()\n"
                               " while time.perf_counter() - t < 0.005: pass\n time.sleep(0.02)"],
}


def _runner():
    from gait_optimizer_node.local_eval import make_runner
    from gait_sim_node.gait import cpg_gait
    return make_runner(), cpg_gait()


def evaluation_s(runner, gait) -> float:
    """Wall seconds of one evaluation's work: 5 seeded runs of ``gait``."""
    t = time.perf_counter()
    runner.run(gait, repetitions=5, seed=0)
    return time.perf_counter() - t


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=4, help="evaluations timed per condition (median)")
    p.add_argument("--neighbour", action="store_true", help=argparse.SUPPRESS)   # the child's loop
    args = p.parse_args()
    runner, gait = _runner()
    if args.neighbour:
        while True:
            evaluation_s(runner, gait)
    evaluation_s(runner, gait)                                    # warm-up
    alone = [evaluation_s(runner, gait) for _ in range(args.rounds)]
    print(f"alone: {1e3 * statistics.median(alone):.0f} ms per evaluation (5 runs)", flush=True)
    for label, cmd in NEIGHBOURS.items():
        child = subprocess.Popen(cmd)
        try:
            time.sleep(8.0 if "--neighbour" in cmd else 1.0)     # the runner child loads MuJoCo first
            beside = [evaluation_s(runner, gait) for _ in range(args.rounds)]
        finally:
            child.kill()
            child.wait()
        again = [evaluation_s(runner, gait) for _ in range(args.rounds)]
        ref = statistics.median(alone[-args.rounds:] + again)
        alone += again
        print(f"beside {label}: {1e3 * statistics.median(beside):.0f} ms, x{statistics.median(beside) / ref:.2f} "
              f"the time alone around it ({1e3 * ref:.0f} ms)", flush=True)
    cores = sorted(os.sched_getaffinity(0))
    if len(cores) > 1:
        per_core: dict = {c: [] for c in cores}
        for r in range(args.rounds):
            for c in (cores if r % 2 == 0 else cores[::-1]):
                os.sched_setaffinity(0, {c})
                per_core[c].append(evaluation_s(runner, gait))
        os.sched_setaffinity(0, set(cores))
        first = cores[0]
        print("pinned: " + ", ".join(
            f"core {c} {1e3 * statistics.median(v):.0f} ms (x{statistics.median([a / b for a, b in zip(v, per_core[first])]):.2f} "
            f"core {first}, median of rounds)" for c, v in per_core.items()), flush=True)


if __name__ == "__main__":
    main()
