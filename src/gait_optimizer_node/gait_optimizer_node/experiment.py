"""``ros2 run gait_optimizer_node experiment``: the paper's comparison of the optimisers.

R restarts (default 10) of every method from the same initial CPG gait toward the same human
reference, each with its own seed, judged by the same stability evaluation as the graph (trial
runner + monitor verdicts, :mod:`gait_optimizer_node.local_eval`), run offline on a process
pool for speed; with ``--graph``, through the ROS graph itself (sim worker processes, stability
monitor, the optimizer's worker pool: :mod:`gait_optimizer_node.graph_eval`), with the same
seeds and so the same verdicts. Every restart of every method gets the same budget of stability evaluations
(our choice: the paper reports iterations, but PG spends 25 evaluations per iteration and SC
one, so an evaluation budget is the fair comparison on a fixed compute budget).

Writes to ``--out``: ``results.csv`` (one row per restart), ``table.md`` (mean final similarity
with 95 % confidence intervals per method, Student t), ``fig5_similarity.png`` (the paper's
Fig. 5), ``fig6_alpha_hill_climbing.png`` (alpha per joint group over iterations of the best
HC restart, Fig. 6), ``lateral_swing.png`` (initial vs optimised lateral torso swing) and
``summary.txt`` (including whether the paper's ordering HC ≈ PG > SC, Cor holds: Welch t-tests);
with ``--graph`` also ``bags/experiment/`` (every ExecuteGait run's /foot_pressure_series and
every /stability_verdict of the experiment, one bag) and ``bags/graph_nodes.log`` (the node
processes' output).
"""
from __future__ import annotations

import argparse
import csv
import datetime as _dt
import math
import pathlib
import sys

import numpy as np

from gait_optimizer_node.goals import DEFAULT_REPETITIONS
from gait_optimizer_node.graph import DEFAULT_WORKERS
from gait_optimizer_node.optimizers import METHODS, method_defaults
from gait_optimizer_node.problem import BALANCE_MODES
from gait_sim_node.method import SEQUENCE_CYCLES
from gait_sim_node.sim_params import STABILIZERS
from stability_monitor_node.regularity import DEFAULT_THRESHOLD
from gait_optimizer_node.verification import VERIFY_RUNS, verified_best

PAPER_METHODS = ("single_component", "correlation", "hill_climbing", "policy_gradient")


def mean_ci95(values) -> tuple[float, float, float]:
    """(mean, lower, upper) of the 95 % confidence interval of the mean (Student t)."""
    from scipy import stats
    v = np.asarray(values, dtype=float)
    m = float(v.mean()) if v.size else math.nan
    if v.size < 2:
        return m, math.nan, math.nan
    half = float(stats.t.ppf(0.975, v.size - 1) * v.std(ddof=1) / math.sqrt(v.size))
    return m, m - half, m + half


def welch_greater(a, b) -> float:
    """One-sided p-value of mean(a) > mean(b) (Welch's t-test)."""
    from scipy import stats
    a, b = np.asarray(a, float), np.asarray(b, float)
    if a.size < 2 or b.size < 2 or (a.std() == 0 and b.std() == 0):
        return 0.0 if a.mean() > b.mean() else 1.0
    return float(stats.ttest_ind(a, b, equal_var=False, alternative="greater").pvalue)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ros2 run gait_optimizer_node experiment",
                                description="R restarts of each optimiser; table and plots (Fig. 5/6).")
    p.add_argument("--restarts", type=int, default=10, help="restarts per method (paper: 10)")
    p.add_argument("--methods", nargs="*", default=list(METHODS), choices=METHODS)
    p.add_argument("--max-evaluations", type=int, default=60, help="stability evaluations per restart")
    p.add_argument("--max-iterations", type=int, default=200, help="iteration cap per restart")
    p.add_argument("--repetitions", type=int, default=DEFAULT_REPETITIONS, help="runs per stability evaluation (paper: 5)")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS,
                   help="evaluation processes (with --graph: sim worker processes)")
    p.add_argument("--seed", type=int, default=0, help="restart r of every method uses seed + r")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="regularity threshold g")
    p.add_argument("--verify-runs", type=int, default=VERIFY_RUNS,
                   help="fresh-noise runs that re-verify every final gait (default 20)")
    p.add_argument("--reference", nargs="*", default=[], metavar="FILE",
                   help="human recordings (BVH/MVNX); default: the built-in normative human gait")
    p.add_argument("--cycles", type=int, default=SEQUENCE_CYCLES, help="gait cycles K of the human sequences")
    p.add_argument("--balance", default="none", choices=BALANCE_MODES,
                   help="none: Eq. 3 as published; com: Eq. 3 + the balance filter (gait_sim_node.balance)")
    p.add_argument("--stabilizer", default="none", choices=STABILIZERS,
                   help="none: open-loop trials as in the paper; ankle: IMU ankle stabiliser (gait_sim_node.trial)")
    p.add_argument("--confirmations", type=int, default=0,
                   help="further fresh-noise evaluations a stable candidate must pass before it is "
                        "accepted (0 = none, the paper; counted in --max-evaluations)")
    p.add_argument("--graph", action="store_true",
                   help="run every evaluation through the ROS graph (sim worker processes, stability monitor, "
                        "worker pool) instead of the offline pool; same seeds, same verdicts")
    p.add_argument("--out", default="", help="output folder (default: out/experiment/<time>)")
    return p


def load_problem(reference_files, cycles: int, balance: str = "none"):
    """(GaitProblem, initial Gait) for the CPG gait and the given / default human reference;
    ``balance`` is the problem's blend mode (``problem.BALANCE_MODES``)."""
    from gait_sim_node.gait import cpg_gait
    from mocap_preprocessor_node import pipeline

    from gait_optimizer_node.problem import GaitProblem
    gait = cpg_gait()
    names, times, robot = list(gait.joint_names), gait.times, gait.positions
    if reference_files:
        ref = pipeline.preprocess_files(reference_files, names, times, robot, cycles=cycles)
    else:
        ref = pipeline.default_reference(names, times, robot)
    return GaitProblem.from_arrays(names, times, robot, list(ref.joint_names), ref.positions,
                                   balance=balance, samples_per_cycle=gait.samples_per_cycle), gait


#: ``--graph``: the sim workers' streams (/foot_pressure, /joint_states, /tf) are off, because
#: the experiment's bag records them: verdicts come from /foot_pressure_series (one message per
#: run) whatever the rates, at the same evaluation rate with or without them (2 workers,
#: 2026-12-25). With the graph's 25 Hz samples a run added about 0.6 MB to the bag; the paper's
#: comparison (--restarts 10 --max-evaluations 50, 14,130 runs) with /tf alone at 5 Hz wrote
#: 2.7 GB, 796,485 /tf messages of 827,368. Without streams a run adds about 0.03 MB (the
#: series and its verdicts): some 0.4 GB for that comparison.
GRAPH_STREAMS = {"publish_rate": 0.0, "joint_states_rate": 0.0, "tf_rate": 0.0}


def make_evaluator(args, problem, gait, out: pathlib.Path):
    """The experiment's stability evaluator: LocalEvaluator (offline process pool), or with
    ``args.graph`` a GraphEvaluator (the ROS graph, ``args.workers`` sim worker processes;
    recorded to ``out/bags/experiment``). Same arguments, same seeds."""
    common = dict(repetitions=args.repetitions, threshold=args.threshold, workers=args.workers,
                  seed=args.seed * 7919 + 17, stabilizer=args.stabilizer)
    if not args.graph:
        from gait_optimizer_node.local_eval import LocalEvaluator
        return LocalEvaluator(problem, gait, **common)
    from gait_optimizer_node.graph_eval import GraphEvaluator
    return GraphEvaluator(problem, gait, **common, bag_dir=out / "bags", record="experiment",
                          reference=args.reference, cycles=args.cycles, **GRAPH_STREAMS)


def run_experiment(args) -> pathlib.Path:
    from tqdm import tqdm

    from gait_optimizer_node.optimizers import make_optimizer
    from gait_optimizer_node.report import plot_alpha_history

    for name, v, lo in (("--restarts", args.restarts, 1), ("--max-evaluations", args.max_evaluations, 1),
                        ("--max-iterations", args.max_iterations, 1), ("--repetitions", args.repetitions, 1),
                        ("--workers", args.workers, 1), ("--verify-runs", args.verify_runs, 1),
                        ("--confirmations", args.confirmations, 0)):
        if v < lo:
            raise SystemExit(f"experiment: {name} must be >= {lo}, got {v}")
    out = pathlib.Path(args.out or f"out/experiment/{_dt.datetime.now():%Y%m%d_%H%M%S}")
    out.mkdir(parents=True, exist_ok=True)
    problem, gait = load_problem(args.reference, args.cycles, args.balance)
    rows, histories = [], {}
    total = len(args.methods) * args.restarts
    # One process pool (or one graph) for the whole experiment; every restart resets it to its own seed.
    with make_evaluator(args, problem, gait, out) as evaluator:
        base = evaluator.evaluate_full([np.zeros(len(problem.group_names))])[0]
        swing0 = float(np.mean(base.lateral_swing))
        bar = tqdm(total=total, desc="restarts", unit="run", dynamic_ncols=True)
        for mi, method in enumerate(args.methods):
            d_alpha, d_cand, d_eta = method_defaults(method)
            for r in range(args.restarts):
                seed = args.seed + r
                evaluator.reset(seed * 7919 + 101 * (mi + 1))
                opt = make_optimizer(method, problem.weights, delta_alpha=d_alpha, seed=seed,
                                     batch_size=args.workers, candidates=d_cand, step_size=d_eta,
                                     confirmations=args.confirmations, **problem.optimizer_params(method))
                res = opt.optimize(evaluator, max_iterations=args.max_iterations,
                                   max_evaluations=args.max_evaluations)
                # re-verified on fresh noise (a seed stream no optimisation run uses), stepping back
                # through the accepted gaits as the action server does (verification.verified_best)
                evaluator.reset(seed * 7919 + 101 * (mi + 1) + 500_009)
                v = verified_best(res.alpha, res.similarity, res.history,
                                  lambda a: evaluator.evaluate_full([a], repetitions=args.verify_runs)[0],
                                  runs=args.verify_runs)
                final = v.tried[0][2]           # the search's own best gait
                swing1 = float(np.mean(final.lateral_swing))
                swing_v = float(np.mean(v.evaluation.lateral_swing)) if v.stable else math.nan
                rows.append({"method": method, "restart": r, "seed": seed, "similarity": res.similarity,
                             "iterations": res.iterations, "evaluations": res.evaluations,
                             "final_stable": final.stable, "final_falls": final.falls,
                             "verify_runs": args.verify_runs, "lateral_swing_initial_m": swing0,
                             "lateral_swing_final_m": swing1,
                             "lateral_swing_change_pct": 100 * (swing1 - swing0) / swing0 if swing0 > 0 else math.nan,
                             "verified_similarity": v.similarity if v.stable else 0.0,
                             "verified_tries": len(v.tried),
                             "verified_lateral_swing_change_pct": 100 * (swing_v - swing0) / swing0 if swing0 > 0 else math.nan,
                             **{f"alpha_{g}": a for g, a in zip(problem.group_names, res.alpha)},
                             **{f"verified_alpha_{g}": (a if v.stable else 0.0)
                                for g, a in zip(problem.group_names, v.alpha)}})
                histories[(method, r)] = res.history
                write_rows(out, rows)
                bar.set_postfix(method=method, similarity=f"{res.similarity:.3f}")
                bar.update(1)
    bar.close()
    _write_outputs(out, rows, histories, problem, args, plot_alpha_history)
    return out


def _mean_ci_text(values) -> str:
    mean, lo, hi = mean_ci95(values)
    return f"{mean:.4f} [{lo:.4f}, {hi:.4f}]"


def _nanmean_pct(values) -> str:
    v = np.asarray(values, dtype=float)
    return f"{np.nanmean(v):+.2f} %" if np.any(np.isfinite(v)) else "—"


def write_rows(out: pathlib.Path, rows: list) -> pathlib.Path:
    """``out/results.csv``, one row per finished restart. Written after every restart, so an
    experiment stopped part-way (Ctrl-C, a lost machine) keeps the restarts it finished."""
    path = out / "results.csv"
    tmp = path.with_suffix(".csv.part")
    with open(tmp, "w", newline="") as f:
        w = csv.DictWriter(f, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    tmp.replace(path)
    return path


def _write_outputs(out, rows, histories, problem, args, plot_alpha_history):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    write_rows(out, rows)
    by = {m: [r for r in rows if r["method"] == m] for m in args.methods}
    sims = {m: [r["similarity"] for r in rs] for m, rs in by.items()}
    lines = [f"| method | restarts | mean similarity | 95 % CI | mean evaluations | final gait stable ({args.verify_runs} fresh runs) | lateral swing change "
             f"| mean verified similarity [95 % CI] | verified >= 0.30 with knee >= 0.5 | verified swing change |",
             "|---|---|---|---|---|---|---|---|---|---|"]
    stats = {}
    for m, rs in by.items():
        mean, lo, hi = mean_ci95(sims[m])
        stats[m] = (mean, lo, hi)
        swing = np.nanmean([r["lateral_swing_change_pct"] for r in rs])
        lines.append(f"| {m} | {len(rs)} | {mean:.4f} | [{lo:.4f}, {hi:.4f}] | "
                     f"{np.mean([r['evaluations'] for r in rs]):.1f} | "
                     f"{sum(r['final_stable'] for r in rs)}/{len(rs)} | {swing:+.2f} % | "
                     f"{_mean_ci_text([r['verified_similarity'] for r in rs])} | "
                     f"{sum(r['verified_similarity'] >= 0.30 and r['verified_alpha_knee'] >= 0.5 for r in rs)}/{len(rs)} | "
                     f"{_nanmean_pct([r['verified_lateral_swing_change_pct'] for r in rs])} |")
    (out / "table.md").write_text("\n".join(lines) + "\n")

    fig, ax = plt.subplots(figsize=(7, 4))
    ms = list(by)
    means = [stats[m][0] for m in ms]
    err = np.array([[stats[m][0] - stats[m][1], stats[m][2] - stats[m][0]] for m in ms]).T
    ax.bar(range(len(ms)), means, yerr=np.nan_to_num(err), capsize=6, color="tab:blue", alpha=0.8)
    for k, m in enumerate(ms):
        ax.scatter(np.full(len(sims[m]), k) + np.linspace(-0.15, 0.15, len(sims[m])), sims[m], color="black", s=10, zorder=3)
    ax.set_xticks(range(len(ms)), [m.replace("_", "\n") for m in ms], fontsize=8)
    ax.set_ylabel("final similarity (Eq. 4)")
    ax.set_title(f"mean final similarity, 95 % CI ({args.restarts} restarts, {args.max_evaluations} evaluations each)")
    ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "fig5_similarity.png", dpi=110)
    plt.close(fig)

    hc = [r for r in rows if r["method"] == "hill_climbing"]
    if hc:
        best = max(hc, key=lambda r: r["similarity"])
        hist = histories[("hill_climbing", best["restart"])]
        alphas = [np.zeros(len(problem.group_names))] + [h.alpha for h in hist]
        plot_alpha_history(out / "fig6_alpha_hill_climbing.png", problem.group_names, alphas,
                           [0.0] + [h.similarity for h in hist],
                           title=f"best hill-climbing restart (seed {best['seed']}): alpha per joint group")

    fig, ax = plt.subplots(figsize=(7, 4))
    swing0 = rows[0]["lateral_swing_initial_m"]
    ax.axhline(swing0 * 100, color="tab:gray", ls="--", label="initial CPG gait")
    for k, m in enumerate(ms):
        ax.scatter(np.full(len(by[m]), k), [r["lateral_swing_final_m"] * 100 for r in by[m]], label=None)
    ax.set_xticks(range(len(ms)), [m.replace("_", "\n") for m in ms], fontsize=8)
    ax.set_ylabel("lateral torso swing [cm]")
    ax.set_title("lateral torso swing: initial vs optimised")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(out / "lateral_swing.png", dpi=110)
    plt.close(fig)

    summary = ["Experiment: " + " ".join(sys.argv[1:]), "", *lines, ""]
    if all(m in sims for m in PAPER_METHODS):
        p = {f"{a} > {b}": welch_greater(sims[a], sims[b]) for a in ("hill_climbing", "policy_gradient")
             for b in ("single_component", "correlation")}
        p_pg_hc = welch_greater(sims["policy_gradient"], sims["hill_climbing"])
        holds = all(v < 0.05 for v in p.values()) and p_pg_hc >= 0.05
        summary += ["Ordering of the paper (HC ≈ PG > SC, Cor), one-sided Welch t-tests, alpha = 0.05:"]
        summary += [f"  p({k}) = {v:.4f}" for k, v in p.items()]
        summary += [f"  p(policy_gradient > hill_climbing) = {p_pg_hc:.4f} (the paper: PG not better than HC)",
                    f"  ordering holds: {holds}"]
    if "cma_es" in sims and "hill_climbing" in sims:
        summary += [f"  p(cma_es > hill_climbing) = {welch_greater(sims['cma_es'], sims['hill_climbing']):.4f}"]
    best_swing = min(rows, key=lambda r: r["lateral_swing_change_pct"])
    summary += ["", f"largest lateral swing reduction: {best_swing['lateral_swing_change_pct']:+.2f} % "
                    f"({best_swing['method']}, restart {best_swing['restart']}); paper: up to -12.23 %"]
    (out / "summary.txt").write_text("\n".join(summary) + "\n")
    print("\n".join(summary))
    print(f"\nwritten: {', '.join(sorted(p.name for p in out.iterdir()))} in {out}")


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    run_experiment(args)
    return 0


if __name__ == "__main__":
    sys.exit(main())
