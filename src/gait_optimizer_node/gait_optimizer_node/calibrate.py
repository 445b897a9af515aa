"""``ros2 run gait_optimizer_node calibrate``: choose g from simulated stable and unstable gaits.

(It lived in stability_monitor_node until issue 10: it needs the optimiser's blend, Eq. 3, and
mocap_preprocessor_node's human reference, both uphill of the monitor. It calibrates the
monitor's threshold from this package, beside the other offline studies, ``experiment`` and
``margin``; ``ros2 run stability_monitor_node calibrate`` now only says where it went.)

Reproduces the paper's Fig. 4 for our simulator: misclassification rates of the foot-pressure
regularity criterion as a function of the threshold g.

Procedure (our design; the paper only says it used a test set of stable and unstable runs):
1. Test gaits, seeded (``--seed``): gait 0 is the robot's initial CPG gait; the others alternate
   between two families that cover both sides of the stability boundary:
   - ``blend``: the initial gait blended toward the human reference (Eq. 3) with change factors
     alpha = clip(2 s u), u ~ U(0, 1)^11, s ~ U(0, ``--max-scale``), i.e. the kind of candidate
     the optimisers propose (needs mocap_preprocessor_node's default reference);
   - ``cpg``: CPG gaits with random step length (0-8 cm), lateral sway (0-3.5 cm) and step
     height (1-4 cm) at the initial gait's cycle period.
2. Label ("ground truth") by long runs: each gait is walked for ``--long-cycles`` (20) cycles in
   ``--long-runs`` (2) independently seeded runs; it is *really unstable* if it falls in any.
3. Test runs: each gait is executed as a normal five-cycle trial, ``--runs`` (5) seeded runs; each
   run gives (fell, min regularity of the four sensors, Eq. 2).
4. For every g on a grid a run is judged stable iff it did not fall and min regularity >= g; a
   gait (trial) iff all its runs are. Rates: *unstable accepted* = fraction of really-unstable
   runs/gaits judged stable (the dangerous error), *stable rejected* = fraction of really-stable
   ones judged unstable, *total* = all misjudged / all. Shown per run and per gait, with g = 0.5
   and the g of the smallest total per-gait error marked.

Outputs: the PNG (``--out``, default ``calibration.png``), the raw data as JSON next to it
(``<out>.json``: per gait alpha / CPG parameters, short-run results, long-run labels; re-plot
without simulating via ``--from-json``), and a summary on stdout. ``--budget`` (wall seconds)
stops starting new gaits once spent; ``--gaits`` caps their number; ``--workers`` runs gaits in
parallel processes (each with its own MuJoCo model).
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import math
import multiprocessing as mp
import pathlib
import sys
import time
from typing import Optional, Sequence

import numpy as np

from gait_sim_node.method import RUNS_PER_EVALUATION
from stability_monitor_node.regularity import DEFAULT_CYCLES, run_verdict

#: Threshold grid of the curves (dimensionless).
DEFAULT_GRID = np.round(np.arange(0.0, 2.0001, 0.02), 4)


@dataclasses.dataclass
class GaitRecord:
    """Everything measured for one test gait.

    kind: 'initial' | 'blend' | 'cpg'; params: alpha (11,) or CPG parameters (dict);
    fell: (runs,) bools of the five-cycle test runs; min_regularity: (runs,) (NaN if fell);
    long_fell: (long_runs,) bools; long_cycles_done: (long_runs,) completed cycles;
    really_unstable: any long run fell.
    """
    index: int
    kind: str
    params: dict
    fell: list
    min_regularity: list
    long_fell: list
    long_cycles_done: list

    @property
    def really_unstable(self) -> bool:
        return bool(any(self.long_fell))


# ---------------------------------------------------------------------------- classification
def misclassification(records: Sequence[GaitRecord], thresholds=DEFAULT_GRID) -> dict:
    """Misclassification rates over ``thresholds`` (K,).

    Returns a dict of (K,) arrays: ``run_unstable_accepted``, ``run_stable_rejected``,
    ``run_total``, ``gait_unstable_accepted``, ``gait_stable_rejected``, ``gait_total`` (NaN where
    a class is empty), plus counts ``n_runs_stable``, ``n_runs_unstable``, ``n_gaits_stable``,
    ``n_gaits_unstable`` and ``thresholds``.
    """
    g = np.asarray(thresholds, dtype=float).reshape(-1)
    run_truth, run_fell, run_reg, run_gait = [], [], [], []
    for k, r in enumerate(records):
        for f, m in zip(r.fell, r.min_regularity):
            run_truth.append(r.really_unstable)
            run_fell.append(bool(f))
            run_reg.append(np.nan if f or m is None else float(m))
            run_gait.append(k)
    truth = np.array(run_truth, dtype=bool)
    fell = np.array(run_fell, dtype=bool)
    reg = np.array(run_reg, dtype=float)
    gait_idx = np.array(run_gait, dtype=int)
    # judged stable: (K, R)
    with np.errstate(invalid="ignore"):
        judged = (~fell)[None, :] & (reg[None, :] >= g[:, None])
    gtruth = np.array([r.really_unstable for r in records], dtype=bool)
    gjudged = np.ones((len(g), len(records)), dtype=bool)
    for k in range(len(records)):
        cols = gait_idx == k
        gjudged[:, k] = judged[:, cols].all(axis=1) if cols.any() else False

    def rates(j, t):
        n_u, n_s = int(t.sum()), int((~t).sum())
        ua = j[:, t].sum(axis=1) / n_u if n_u else np.full(len(g), np.nan)
        sr = (~j[:, ~t]).sum(axis=1) / n_s if n_s else np.full(len(g), np.nan)
        tot = ((j & t[None, :]) | (~j & ~t[None, :])).sum(axis=1) / max(1, len(t)) if len(t) else np.full(len(g), np.nan)
        return ua, sr, tot, n_s, n_u

    rua, rsr, rtot, nrs, nru = rates(judged, truth)
    gua, gsr, gtot, ngs, ngu = rates(gjudged, gtruth)
    return dict(thresholds=g, run_unstable_accepted=rua, run_stable_rejected=rsr, run_total=rtot,
                gait_unstable_accepted=gua, gait_stable_rejected=gsr, gait_total=gtot,
                n_runs_stable=nrs, n_runs_unstable=nru, n_gaits_stable=ngs, n_gaits_unstable=ngu)


def best_threshold(curves: dict, key: str = "gait_total") -> float:
    """g with the smallest ``key`` rate; ties -> the middle of the widest tied interval (robust)."""
    v = np.asarray(curves[key], dtype=float)
    g = curves["thresholds"]
    if not np.any(np.isfinite(v)):
        return math.nan
    best = np.nanmin(v)
    idx = np.flatnonzero(np.isclose(v, best))
    # split into runs of consecutive indices, pick the longest
    groups = np.split(idx, np.flatnonzero(np.diff(idx) > 1) + 1)
    longest = max(groups, key=len)
    return float(g[longest[len(longest) // 2]])


def equal_error_threshold(curves: dict, level: str = "run") -> float:
    """Smallest g where "stable judged unstable" reaches "unstable judged stable" (the curves
    cross; the first rises and the second falls with g), linearly interpolated; NaN if never."""
    g = np.asarray(curves["thresholds"], dtype=float)
    d = np.asarray(curves[f"{level}_stable_rejected"]) - np.asarray(curves[f"{level}_unstable_accepted"])
    ok = np.isfinite(d)
    g, d = g[ok], d[ok]
    idx = np.flatnonzero(d >= 0)
    if idx.size == 0:
        return math.nan
    k = int(idx[0])
    if k == 0 or d[k] == d[k - 1]:
        return float(g[k])
    return float(g[k - 1] + (g[k] - g[k - 1]) * (-d[k - 1]) / (d[k] - d[k - 1]))


def plot_curves(curves: dict, path, title: str = "") -> pathlib.Path:
    """Fig. 4-style plot of the misclassification rates vs g to ``path`` (PNG)."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    g = curves["thresholds"]
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2), sharey=True)
    best = best_threshold(curves)
    for ax, level in zip(axes, ("run", "gait")):
        ax.plot(g, curves[f"{level}_unstable_accepted"], color="tab:red", label="unstable judged stable")
        ax.plot(g, curves[f"{level}_stable_rejected"], color="tab:blue", label="stable judged unstable")
        ax.plot(g, curves[f"{level}_total"], color="black", ls="--", label="total misclassification")
        ax.axvline(0.5, color="grey", ls=":", label="g = 0.5 (paper)")
        if math.isfinite(best):
            ax.axvline(best, color="tab:green", ls="-.", label=f"min total per gait: g = {best:.2f}")
        eer = equal_error_threshold(curves, level)
        if math.isfinite(eer):
            ax.plot([eer], [np.interp(eer, g, curves[f"{level}_stable_rejected"])], "o", color="tab:purple",
                    label="equal error rates")
        n_s, n_u = curves[f"n_{level}s_stable"], curves[f"n_{level}s_unstable"]
        ax.set_title(f"per {level} ({n_s} stable, {n_u} unstable)")
        ax.set_xlabel("threshold g (min regularity ratio, Eq. 2)")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
    axes[0].set_ylabel("misclassification rate")
    axes[1].legend(loc="center right", fontsize=8)
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


# ---------------------------------------------------------------------------- simulation
@dataclasses.dataclass
class CalibrationConfig:
    runs: int = RUNS_PER_EVALUATION
    long_runs: int = 2
    long_cycles: int = 20
    max_scale: float = 0.15
    source: str = "mixed"   # blend | cpg | mixed
    seed: int = 0


class _Lab:
    """Builds test gaits and runs them (one per process)."""

    def __init__(self):
        from gait_sim_node.gait import cpg_gait
        from gait_sim_node.trial import TrialRunner
        self.initial = cpg_gait(n_cycles=DEFAULT_CYCLES)
        self.runner = TrialRunner()
        self._human = None

    def human(self):
        if self._human is None:
            from mocap_preprocessor_node.pipeline import default_reference
            g = self.initial
            self._human = default_reference(g.joint_names, g.times, g.positions).positions
        return self._human

    def gait(self, kind: str, params: dict):
        if kind == "initial":
            return self.initial
        if kind == "blend":
            from gait_optimizer_node.similarity import blend_groups
            g = self.initial
            pos = blend_groups(g.positions, self.human(), np.asarray(params["alpha"]), g.joint_names)
            return dataclasses.replace(g, positions=pos, source="calibration blend")
        if kind == "cpg":
            from gait_sim_node.gait import CPGParams, cpg_gait
            p = dataclasses.replace(CPGParams(), **params)
            return cpg_gait(p, n_cycles=DEFAULT_CYCLES)
        raise ValueError(f"unknown gait kind {kind!r}")

    def measure(self, index: int, kind: str, params: dict, cfg: CalibrationConfig) -> GaitRecord:
        gait = self.gait(kind, params)
        base = (cfg.seed * 1_000_003 + index * 1009) % 2**31
        short = self.runner.run(gait, repetitions=cfg.runs, seed=base)
        fell, regs = [], []
        for o in short:
            v = run_verdict(o.pressures, DEFAULT_CYCLES, fell=o.fell, fall_reason=o.fall_reason)
            fell.append(bool(o.fell))
            regs.append(None if not math.isfinite(v.min_regularity) else float(v.min_regularity))
        long_gait = gait.repeat(cfg.long_cycles)
        long_fell, long_done = [], []
        for k in range(cfg.long_runs):
            # Seeds disjoint from the short runs' (base + rep): a label independent of the test.
            o = self.runner.run(long_gait, repetitions=1, seed=base + 500 + k)[0]
            long_fell.append(bool(o.fell))
            long_done.append(int(o.n_cycles))
        return GaitRecord(index, kind, params, fell, regs, long_fell, long_done)


def draw_gaits(n: int, cfg: CalibrationConfig) -> list[tuple[str, dict]]:
    """The seeded list of (kind, params) test gaits; gait 0 is the initial gait."""
    rng = np.random.default_rng(cfg.seed)
    out: list[tuple[str, dict]] = [("initial", {})]
    kinds = {"blend": ["blend"], "cpg": ["cpg"], "mixed": ["blend", "cpg"]}[cfg.source]
    from gait_sim_node.gait import CPGParams  # for the nominal cycle period
    period = CPGParams().cycle_period
    k = 0
    while len(out) < n:
        kind = kinds[k % len(kinds)]
        k += 1
        if kind == "blend":
            s = rng.uniform(0.0, cfg.max_scale)
            alpha = np.clip(2.0 * s * rng.uniform(0.0, 1.0, 11), 0.0, 1.0)
            out.append(("blend", {"alpha": [float(a) for a in alpha]}))
        else:
            out.append(("cpg", {"step_length": float(rng.uniform(0.0, 0.08)),
                                "lateral_sway": float(rng.uniform(0.0, 0.035)),
                                "step_height": float(rng.uniform(0.01, 0.04)),
                                "cycle_period": float(period)}))
    return out[:n]


_PROCESS_LAB: Optional[_Lab] = None


def _init_worker():
    global _PROCESS_LAB
    _PROCESS_LAB = _Lab()


def _measure_in_worker(args):
    index, kind, params, cfg = args
    return _PROCESS_LAB.measure(index, kind, params, cfg)


def run_calibration(n_gaits: int, cfg: CalibrationConfig, budget_s: float = math.inf,
                    workers: int = 1, progress: bool = True) -> list[GaitRecord]:
    """Measure up to ``n_gaits`` test gaits within ``budget_s`` wall seconds (started gaits finish)."""
    from tqdm import tqdm
    plan = draw_gaits(n_gaits, cfg)
    t0 = time.monotonic()
    records: list[GaitRecord] = []
    bar = tqdm(total=len(plan), desc="calibration gaits", unit="gait", disable=not progress)
    try:
        if workers <= 1:
            lab = _Lab()
            for i, (kind, params) in enumerate(plan):
                if time.monotonic() - t0 > budget_s:
                    break
                records.append(lab.measure(i, kind, params, cfg))
                bar.update(1)
                bar.set_postfix(unstable=sum(r.really_unstable for r in records), refresh=False)
        else:
            from gait_sim_node.spin import children_ignore_sigint
            with children_ignore_sigint():      # the workers leave a terminal's Ctrl-C to this process
                pool = mp.get_context("spawn").Pool(workers, initializer=_init_worker)
            with pool:
                pending = {}
                it = iter(enumerate(plan))
                done = False
                while True:
                    while not done and len(pending) < workers and time.monotonic() - t0 <= budget_s:
                        try:
                            i, (kind, params) = next(it)
                        except StopIteration:
                            done = True
                            break
                        pending[i] = pool.apply_async(_measure_in_worker, ((i, kind, params, cfg),))
                    if not pending:
                        break
                    finished = [i for i, r in pending.items() if r.ready()]
                    if not finished:
                        time.sleep(0.05)
                        continue
                    for i in finished:
                        records.append(pending.pop(i).get())
                        bar.update(1)
                    if time.monotonic() - t0 > budget_s:
                        done = True
    finally:
        bar.close()
    records.sort(key=lambda r: r.index)
    return records


def save_records(records: Sequence[GaitRecord], path, cfg: Optional[CalibrationConfig] = None) -> None:
    data = {"config": dataclasses.asdict(cfg) if cfg else None,
            "gaits": [dataclasses.asdict(r) for r in records]}
    pathlib.Path(path).write_text(json.dumps(data, indent=1))


def load_records(path) -> list[GaitRecord]:
    data = json.loads(pathlib.Path(path).read_text())
    return [GaitRecord(**g) for g in data["gaits"]]


def summary(curves: dict, records: Sequence[GaitRecord]) -> str:
    g = curves["thresholds"]
    best = best_threshold(curves)
    lines = [f"{len(records)} gaits: {curves['n_gaits_stable']} really stable, "
             f"{curves['n_gaits_unstable']} really unstable (long runs); "
             f"{curves['n_runs_stable'] + curves['n_runs_unstable']} test runs",
             f"{'g':>6} {'run: unst.acc':>13} {'stab.rej':>9} {'total':>6} | {'gait: unst.acc':>14} {'stab.rej':>9} {'total':>6}"]
    for gv in sorted({0.5} | ({best} if math.isfinite(best) else set())):
        k = int(np.argmin(np.abs(g - gv)))
        lines.append(f"{g[k]:6.2f} {curves['run_unstable_accepted'][k]:13.2f} {curves['run_stable_rejected'][k]:9.2f} "
                     f"{curves['run_total'][k]:6.2f} | {curves['gait_unstable_accepted'][k]:14.2f} "
                     f"{curves['gait_stable_rejected'][k]:9.2f} {curves['gait_total'][k]:6.2f}")
    lines.append(f"smallest total per-gait misclassification at g = {best:.2f}")
    lines.append(f"equal error rates (curves cross): per run at g = {equal_error_threshold(curves, 'run'):.2f}, "
                 f"per gait at g = {equal_error_threshold(curves, 'gait'):.2f}")
    return "\n".join(lines)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="ros2 run gait_optimizer_node calibrate",
        description="Run stable and unstable gaits in MuJoCo, label them by long runs and plot the "
                    "misclassification rates of the regularity criterion against g (Fig. 4).")
    p.add_argument("--gaits", type=int, default=40, help="test gaits to measure at most (default %(default)s)")
    p.add_argument("--budget", type=float, default=600.0,
                   help="wall-clock seconds; no new gait is started after that (default %(default)s)")
    d = CalibrationConfig()       # the defaults, in one place
    p.add_argument("--seed", type=int, default=d.seed, help="seed of the test gaits and of the runs' noise")
    p.add_argument("--runs", type=int, default=d.runs, help="five-cycle test runs per gait (default %(default)s)")
    p.add_argument("--long-runs", type=int, default=d.long_runs, help="labelling runs per gait (default %(default)s)")
    p.add_argument("--long-cycles", type=int, default=d.long_cycles,
                   help="cycles of a labelling run; a gait that falls within them is really unstable")
    p.add_argument("--max-scale", type=float, default=d.max_scale,
                   help="blend gaits: mean change factor up to this (default %(default)s)")
    p.add_argument("--source", choices=("mixed", "blend", "cpg"), default=d.source, help="test gait family")
    p.add_argument("--workers", type=int, default=1, help="parallel simulation processes")
    p.add_argument("--out", default="calibration.png", help="PNG path (the raw data go to <out>.json)")
    p.add_argument("--from-json", default=None, help="re-plot saved raw data instead of simulating")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    return p


def main(argv=None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if "--ros-args" in argv:
        argv = argv[:argv.index("--ros-args")]
    args = build_parser().parse_args(argv)
    for name in ("gaits", "runs", "long_runs", "long_cycles", "workers"):
        if getattr(args, name) < 1:
            print(f"calibrate: --{name.replace('_', '-')} must be >= 1", file=sys.stderr)
            return 2
    if not args.budget > 0 or not 0 < args.max_scale <= 0.5:
        print("calibrate: --budget must be > 0 and --max-scale in (0, 0.5]", file=sys.stderr)
        return 2
    out = pathlib.Path(args.out)
    if args.from_json:
        records = load_records(args.from_json)
    else:
        cfg = CalibrationConfig(runs=args.runs, long_runs=args.long_runs, long_cycles=args.long_cycles,
                                max_scale=args.max_scale, source=args.source, seed=args.seed)
        records = run_calibration(args.gaits, cfg, budget_s=args.budget, workers=args.workers,
                                  progress=not args.no_progress)
        out.parent.mkdir(parents=True, exist_ok=True)
        save_records(records, out.with_suffix(out.suffix + ".json"), cfg)
    if not records:
        print("calibrate: no gait measured (budget too small?)", file=sys.stderr)
        return 1
    curves = misclassification(records)
    plot_curves(curves, out, title=f"Regularity threshold calibration ({len(records)} gaits, seed {args.seed})")
    print(summary(curves, records))
    print(f"plot: {out}")
    if not args.from_json:
        print(f"data: {out.with_suffix(out.suffix + '.json')}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
