"""``ros2 run gait_optimizer_node margin``: how far toward the human each joint group can go and stay stable.

For each *study* (one joint group alone, the sagittal chain, the lateral chain, all groups), the
study's groups get one common alpha and every other group stays at 0. The largest stable alpha is
found by bisection on [0, 1] to ``--resolution``. alpha = 0 is the initial gait, which is assumed
stable, and alpha = 1 is tried first. Stability is judged the way the optimiser judges it
(``local_eval.judge``: ``--repetitions`` noisy runs, falls plus the Eq. 2 regularity at g).

Each study is run for every ``--balance`` mode (``none`` = Eq. 3 as published, ``com`` = the balance
filter), every ``--stabilizer`` (``none`` = open-loop trials as in the paper, ``ankle`` = the IMU
ankle stabiliser) and every ``--noise`` scale (1 = the simulator's default noise, 0 = none). For the largest
stable alpha (``alpha_max``) and for the first unstable alpha above it (``alpha_fail``) the study
records:

- the Eq. 4 similarity of the executed trajectory;
- the fall reason and the median fall time, counted from the start of the run. The candidate starts
  at 2.9 s: 0.5 s settle, one cycle of ramp-in, one cycle of blend-in;
- the stance sole's pitch and roll, the 95th percentile of |angle| of the loaded sole in the world
  frame while the candidate runs, from one noise-free run;
- the lateral torso swing.

It writes to ``--out``: ``margin.csv`` (one row per study, blend and noise), ``margin.md``
(the table) and ``margin.png`` (alpha_max per study, one bar per blend and noise).
"""
from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import multiprocessing as mp
import pathlib
import sys

import numpy as np

from gait_optimizer_node.goals import DEFAULT_REPETITIONS
from gait_optimizer_node.graph import DEFAULT_WORKERS
from gait_optimizer_node.similarity import GROUP_NAMES
from gait_optimizer_node.verification import VERIFY_RUNS
from gait_sim_node.method import SEQUENCE_CYCLES
from stability_monitor_node.regularity import DEFAULT_THRESHOLD

#: Studies: name -> joint groups that share the study's alpha.
STUDIES: dict[str, tuple[str, ...]] = {
    **{g: (g,) for g in GROUP_NAMES},
    "sagittal_chain": ("hip_pitch", "knee", "ankle_pitch"),
    "lateral_chain": ("hip_roll", "ankle_roll"),
    "all_groups": tuple(GROUP_NAMES),
    "knee_ankle_pitch": ("knee", "ankle_pitch"),
    "knee_ankle_pitch_at_hip_pitch_1": ("knee", "ankle_pitch"),
}
#: Groups a study holds at a fixed alpha while its own groups move (0 for every other group).
#: The pair below asks whether the human's hip pitch carries the knee and ankle: the main job's
#: hill climbing ended at hip pitch 1.0, knee 0.7, ankle pitch 0.8, stable in 20 of 20 runs, while
#: knee 0.7 + ankle pitch 0.8 with the robot's own hip pitch fell in 19 of 20.
STUDY_BASE: dict[str, dict[str, float]] = {"knee_ankle_pitch_at_hip_pitch_1": {"hip_pitch": 1.0}}


@dataclasses.dataclass
class Probe:
    """One candidate judged: alpha, stability and what the runs showed."""
    alpha: float
    stable: bool
    reason: str = ""
    fall_time: float = math.nan         # s since run start, median over fallen runs
    similarity: float = 0.0             # Eq. 4 of the executed trajectory
    lateral_swing: float = math.nan     # m, mean over runs
    sole_pitch: float = math.nan        # deg, 95th percentile |pitch| of the loaded sole (noise-free run)
    sole_roll: float = math.nan         # deg


def study_alpha(groups, alpha: float, base: dict[str, float] | None = None) -> np.ndarray:
    """(G,) change factors: ``alpha`` on ``groups``, ``base``'s values on its groups, 0 elsewhere."""
    a = np.zeros(len(GROUP_NAMES))
    for g, v in (base or {}).items():
        a[GROUP_NAMES.index(g)] = v
    for g in groups:
        a[GROUP_NAMES.index(g)] = alpha
    return a


def stance_sole_tilt(runner, gait) -> tuple[float, float]:
    """(pitch, roll) [deg]: the 95th percentile of |tilt| in the world frame of the more loaded sole,
    over the candidate samples of one run of ``gait`` on ``runner``. The runner should be noise-free."""
    import mujoco
    from gait_sim_node.trial import PHASE_CANDIDATE
    m, d = runner.model, runner.data
    sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("l_foot", "r_foot")]
    rows = []

    def on_sample(s):
        if s.phase != PHASE_CANDIDATE:
            return
        p = s.pressures
        k = 0 if p[0] + p[1] >= p[2] + p[3] else 1
        R = d.site_xmat[sites[k]].reshape(3, 3)
        n = R[:, 2]
        rows.append((math.degrees(math.atan2(n[0], n[2])), math.degrees(math.atan2(-n[1], n[2]))))

    runner.run(gait, repetitions=1, seed=0, on_sample=on_sample)
    if not rows:
        return math.nan, math.nan
    a = np.abs(np.asarray(rows))
    return float(np.percentile(a[:, 0], 95)), float(np.percentile(a[:, 1], 95))


def probe(problem, runner, quiet_runner, initial_gait, alpha_vec, alpha: float, repetitions: int,
          threshold: float, seed: int) -> Probe:
    from gait_optimizer_node.local_eval import judge
    pos = problem.gait(alpha_vec)
    gait = dataclasses.replace(initial_gait, positions=pos, source="candidate")
    from gait_sim_node.trial import clip_to_limits
    gait = clip_to_limits(runner.model, gait)
    outcomes = []
    ev = judge(runner, gait, repetitions, seed, threshold, outcomes=outcomes)
    falls = [o.fall_time for o in outcomes if o.fell]
    pitch, roll = stance_sole_tilt(quiet_runner, gait)
    swings = [s for s in ev.lateral_swing if math.isfinite(s)]
    return Probe(alpha=alpha, stable=ev.stable, reason="" if ev.stable else ev.reason,
                 fall_time=float(np.median(falls)) if falls else math.nan,
                 similarity=float(problem.similarity(alpha_vec)),
                 lateral_swing=float(np.mean(swings)) if swings else math.nan,
                 sole_pitch=pitch, sole_roll=roll)


def largest_stable(judge_at, resolution: float) -> tuple[Probe, Probe | None, int]:
    """Bisection for the largest stable alpha in [0, 1].

    judge_at(alpha) -> Probe. Returns (probe at alpha_max, probe of the first unstable alpha above
    it or None if alpha = 1 is stable, number of probes). alpha = 0 counts as stable unjudged.
    """
    top = judge_at(1.0)
    if top.stable:
        return top, None, 1
    lo, hi = Probe(alpha=0.0, stable=True), top
    n = 1
    while hi.alpha - lo.alpha > resolution + 1e-9:
        mid = round(0.5 * (lo.alpha + hi.alpha) / resolution) * resolution
        if mid <= lo.alpha + 1e-9 or mid >= hi.alpha - 1e-9:
            mid = 0.5 * (lo.alpha + hi.alpha)
        p = judge_at(mid)
        n += 1
        if p.stable:
            lo = p
        else:
            hi = p
    return lo, hi, n


# one problem and runner per worker process (process-local cache, built by the initializer)
_WORKER = {}


def _init_worker(balance_modes, noise_scales, stabilizers, reference, cycles):
    from gait_optimizer_node.experiment import load_problem
    from gait_optimizer_node.local_eval import make_runner
    problems = {b: load_problem(reference, cycles, b) for b in balance_modes}
    gait = next(iter(problems.values()))[1]
    _WORKER["problems"] = {b: p for b, (p, _) in problems.items()}
    _WORKER["gait"] = gait
    _WORKER["runners"] = {(s, st): make_runner(gait, s, st) for s in set(noise_scales) | {0.0}
                          for st in stabilizers}


def _run_study(job):
    study, balance, stabilizer, noise, repetitions, threshold, resolution, seed = job
    problem = _WORKER["problems"][balance]
    gait = _WORKER["gait"]
    runner, quiet = _WORKER["runners"][(noise, stabilizer)], _WORKER["runners"][(0.0, stabilizer)]
    groups = STUDIES[study]

    def judge_at(a):
        return probe(problem, runner, quiet, gait, study_alpha(groups, a, STUDY_BASE.get(study)), a,
                     repetitions, threshold, seed)

    ok, fail, n = largest_stable(judge_at, resolution)
    return study, balance, stabilizer, noise, ok, fail, n


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="ros2 run gait_optimizer_node margin",
                                description="Largest stable alpha per joint group / chain (bisection), "
                                            "with fall reasons, stance-sole tilt, table and plot.")
    p.add_argument("--studies", nargs="*", default=list(STUDIES), choices=list(STUDIES))
    p.add_argument("--balance", nargs="*", default=["none", "com"], choices=["none", "com"])
    p.add_argument("--stabilizer", nargs="*", default=["none", "ankle"], choices=["none", "ankle"],
                   help="none = open-loop trials (the paper), ankle = IMU ankle stabiliser")
    p.add_argument("--noise", nargs="*", type=float, default=[1.0],
                   help="noise scales (1 = default simulator noise, 0 = none)")
    p.add_argument("--repetitions", type=int, default=DEFAULT_REPETITIONS, help="runs per stability evaluation (paper: 5)")
    p.add_argument("--threshold", type=float, default=DEFAULT_THRESHOLD, help="regularity threshold g")
    p.add_argument("--resolution", type=float, default=0.05, help="bisection resolution in alpha")
    p.add_argument("--workers", type=int, default=DEFAULT_WORKERS, help="evaluation processes")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--reference", nargs="*", default=[], metavar="FILE",
                   help="human recordings (BVH/MVNX); default: the built-in normative human gait")
    p.add_argument("--cycles", type=int, default=SEQUENCE_CYCLES)
    p.add_argument("--out", default="out/margin", help="output folder")
    p.add_argument("--sweep", default="", metavar="GROUP",
                   help="instead of the bisection: judge GROUP at each of --values, the other groups at --at "
                        "(or 0), on --verify-runs runs each; writes sweep.csv / sweep.md")
    p.add_argument("--at", nargs="*", default=[], metavar="GROUP=ALPHA",
                   help="the fixed point of --sweep, e.g. hip_pitch=1 knee=0.7 ankle_pitch=0.8")
    p.add_argument("--values", nargs="*", type=float, default=[0.0, 0.2, 0.4, 0.6, 0.8, 1.0],
                   help="the alphas --sweep judges")
    p.add_argument("--verify-runs", type=int, default=VERIFY_RUNS, help="noisy runs per --sweep point (default %(default)s)")
    return p


def _check_args(args) -> None:
    if args.repetitions < 1 or args.workers < 1:
        raise SystemExit("margin: --repetitions and --workers must be >= 1")
    if not (0.0 < args.resolution <= 0.5):
        raise SystemExit(f"margin: --resolution must be in (0, 0.5], got {args.resolution}")
    if any(not (math.isfinite(s) and s >= 0) for s in args.noise) or not args.noise:
        raise SystemExit("margin: --noise scales must be finite and >= 0")
    if not args.studies or not args.balance:
        raise SystemExit("margin: give at least one study and one balance mode")


def run_margin(args) -> list[dict]:
    from tqdm import tqdm
    _check_args(args)
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [(s, b, st, float(n), args.repetitions, args.threshold, args.resolution, args.seed)
            for b in args.balance for st in args.stabilizer for n in args.noise for s in args.studies]
    initargs = (tuple(args.balance), tuple(float(n) for n in args.noise), tuple(args.stabilizer),
                list(args.reference), args.cycles)
    rows = []
    bar = tqdm(total=len(jobs), desc="margin studies", unit="study", dynamic_ncols=True)
    if args.workers > 1:
        from gait_sim_node.spin import children_ignore_sigint
        with children_ignore_sigint():      # the workers leave a terminal's Ctrl-C to this process
            pool = mp.get_context("spawn").Pool(args.workers, initializer=_init_worker, initargs=initargs)
        results = pool.imap(_run_study, jobs)
    else:
        pool = None
        _init_worker(*initargs)
        results = map(_run_study, jobs)
    finished = False
    try:
        for study, balance, stabilizer, noise, ok, fail, n in results:
            rows.append(_row(study, balance, stabilizer, noise, ok, fail, n))
            bar.set_postfix(study=study, balance=balance, alpha_max=f"{ok.alpha:.2f}")
            bar.update(1)
        finished = True
    finally:
        bar.close()
        if pool is not None:
            # after a Ctrl-C or an error, stop the workers now (join alone waits for their studies)
            pool.close() if finished else pool.terminate()
            pool.join()
    _write(out, rows)
    return rows


def _row(study, balance, stabilizer, noise, ok: Probe, fail: Probe | None, n: int) -> dict:
    f = fail or Probe(alpha=math.nan, stable=True)
    held = "".join(f", {g} at {v:g}" for g, v in STUDY_BASE.get(study, {}).items())
    return {"study": study, "groups": "+".join(STUDIES[study]) + held, "balance": balance,
            "stabilizer": stabilizer, "noise": noise,
            "alpha_max": ok.alpha, "similarity_at_max": ok.similarity, "lateral_swing_at_max_m": ok.lateral_swing,
            "sole_pitch_at_max_deg": ok.sole_pitch, "sole_roll_at_max_deg": ok.sole_roll,
            "alpha_fail": f.alpha, "fail_reason": f.reason, "fall_time_s": f.fall_time,
            "sole_pitch_at_fail_deg": f.sole_pitch, "sole_roll_at_fail_deg": f.sole_roll, "probes": n}


def _fmt(v) -> str:
    if isinstance(v, float):
        return "—" if not math.isfinite(v) else f"{v:.3g}"
    return str(v).replace("|", "/")


def _write_csv(path: pathlib.Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


def _markdown_table(rows: list[dict], cols: list[str]) -> str:
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_fmt(r[c]) for c in cols) + " |" for r in rows]
    return "\n".join(lines) + "\n"


def _write(out: pathlib.Path, rows: list[dict]) -> None:
    _write_csv(out / "margin.csv", rows)
    cols = ["study", "balance", "stabilizer", "noise", "alpha_max", "similarity_at_max", "sole_pitch_at_max_deg",
            "sole_roll_at_max_deg", "alpha_fail", "fall_time_s", "sole_pitch_at_fail_deg", "fail_reason"]
    (out / "margin.md").write_text(_markdown_table(rows, cols))
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    studies = list(dict.fromkeys(r["study"] for r in rows))
    configs = list(dict.fromkeys((r["balance"], r["stabilizer"], r["noise"]) for r in rows))
    fig, ax = plt.subplots(figsize=(max(8, 0.7 * len(studies) * max(1, len(configs)) / 2), 4.5))
    width = 0.8 / len(configs)
    for k, (b, st, n) in enumerate(configs):
        vals = [next((r["alpha_max"] for r in rows if r["study"] == s and r["balance"] == b
                      and r["stabilizer"] == st and r["noise"] == n), np.nan) for s in studies]
        ax.bar(np.arange(len(studies)) + (k - (len(configs) - 1) / 2) * width, vals, width,
               label=f"balance {b}, stabilizer {st}, noise x{n:g}")
    ax.set_xticks(np.arange(len(studies)))
    ax.set_xticklabels(studies, rotation=40, ha="right")
    ax.set_ylabel("largest stable alpha")
    ax.set_ylim(0, 1.05)
    ax.set_title("Stability margin toward the human gait per joint group")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "margin.png", dpi=110)
    plt.close(fig)


def parse_base(items) -> dict[str, float]:
    """``["hip_pitch=1", "knee=0.7"]`` -> {group: alpha}; names must be groups, values in [0, 1]."""
    base = {}
    for item in items or []:
        name, sep, value = str(item).partition("=")
        if not sep or name not in GROUP_NAMES:
            raise SystemExit(f"margin: --at takes GROUP=ALPHA with GROUP one of {', '.join(GROUP_NAMES)}; "
                             f"got {item!r}")
        try:
            alpha = float(value)
        except ValueError:
            alpha = math.nan
        if not 0.0 <= alpha <= 1.0:
            raise SystemExit(f"margin: --at {name}: alpha must be in [0, 1], got {value!r}")
        base[name] = alpha
    return base


def run_sweep(args) -> list[dict]:
    """Stability, regularity, lateral swing and similarity along one group's alpha at a fixed point.

    Where the bisection asks "how far", the sweep asks "what does this group do to the swing here":
    ``--sweep hip_yaw --at hip_pitch=1 knee=0.7 ankle_pitch=0.8`` judges hip yaw alpha =
    ``--values`` on ``--verify-runs`` fresh noisy runs each (the final-gait verification's count),
    every other group at ``--at`` or 0. Writes ``sweep.csv`` and ``sweep.md`` to ``--out``.
    One balance mode and one stabilizer (the first given)."""
    from gait_optimizer_node.experiment import load_problem
    from gait_optimizer_node.local_eval import LocalEvaluator
    _check_args(args)
    if args.sweep not in GROUP_NAMES:
        raise SystemExit(f"margin: --sweep takes one group of {', '.join(GROUP_NAMES)}, got {args.sweep!r}")
    base = parse_base(args.at)
    values = list(args.values)
    if not values or any(not 0.0 <= v <= 1.0 for v in values):
        raise SystemExit("margin: --values must be alphas in [0, 1]")
    if args.verify_runs < 1:
        raise SystemExit("margin: --verify-runs must be >= 1")
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    balance, stabilizer = args.balance[0], args.stabilizer[0]
    problem, gait = load_problem(args.reference, args.cycles, balance)
    rows = []
    with LocalEvaluator(problem, gait, repetitions=args.verify_runs, threshold=args.threshold,
                        workers=args.workers, noise_scale=float(args.noise[0]), seed=args.seed,
                        stabilizer=stabilizer) as evaluator:
        alphas = [study_alpha((args.sweep,), v, base) for v in values]
        # one call: the points run in parallel on the workers (one point per process)
        print(f"margin: sweep {args.sweep} over {len(values)} alphas, {args.verify_runs} runs each", flush=True)
        evals = evaluator.evaluate_full([np.zeros(len(GROUP_NAMES))] + alphas)
        swing0 = float(np.nanmean(evals[0].lateral_swing))
        for v, a, e in zip(values, alphas, evals[1:]):
            swing = float(np.nanmean(e.lateral_swing)) if e.lateral_swing else math.nan
            rows.append({"group": args.sweep, "alpha": v,
                         "at": " ".join(f"{g}={x:g}" for g, x in base.items()) or "-",
                         "balance": balance, "stabilizer": stabilizer, "runs": args.verify_runs,
                         "stable": e.stable, "reason": e.reason, "falls": e.falls,
                         "min_regularity": e.min_regularity, "similarity": float(problem.similarity(a)),
                         "lateral_swing_m": swing,
                         "lateral_swing_change_pct": 100 * (swing - swing0) / swing0 if swing0 > 0 else math.nan})
    _write_csv(out / "sweep.csv", rows)
    cols = ["group", "alpha", "at", "stable", "falls", "min_regularity", "similarity", "lateral_swing_change_pct",
            "reason"]
    (out / "sweep.md").write_text(f"initial lateral swing {swing0:.4f} m ({args.verify_runs} runs)\n\n"
                                  + _markdown_table(rows, cols))
    return rows


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.sweep:
            rows = run_sweep(args)
            print((pathlib.Path(args.out) / "sweep.md").read_text())
            print(f"wrote {args.out}/sweep.csv, sweep.md ({len(rows)} rows)")
            return 0
        rows = run_margin(args)
    except KeyboardInterrupt:
        print("margin: interrupted", file=sys.stderr)
        return 130
    print((pathlib.Path(args.out) / "margin.md").read_text())
    print(f"wrote {args.out}/margin.csv, margin.md, margin.png ({len(rows)} rows)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
