#!/usr/bin/env python3
"""One candidate's five runs: the sequential TrialRunner loop vs ``mujoco.rollout``.

    . ./env.sh && python benchmarks/bench_rollout.py [--alpha 0.04] [--repetitions 5] [--seed 1] [--rounds 3]

Both variants run the same model, the same targets and the same per-run noise:

1. sequential: ``TrialRunner.run(candidate, repetitions=1, seed=seed + k)`` for k < repetitions,
   the offline path (``local_eval.judge``): Python loop of ``mj_step(nstep=2)`` per control
   sample, vectorised fall checks every 25 samples, a run stops at its fall;
2. rollout:    ``mujoco.rollout.rollout`` (C++ loop, GIL released) over the same runs as one
   batch, one MjModel copy per run carrying that run's noise (floor friction, servo gains),
   initial states (noisy joints, heading, drop) taken from the runner's own ``_reset``, the
   runner's noisy, clipped, rate-limited targets as open-loop controls (each repeated for the
   control period's physics steps); with 1 thread and with ``--threads`` threads (one MjData
   each). A rollout cannot stop at a fall: it always simulates the whole run, and the fall is
   located afterwards with the runner's own check.

The rollout variants include their preparation (schedule, reset, model copies), as the loop does.
Printed: wall time per candidate of each (best of ``--rounds``), the ratios measured in this
run, and whether the rollout reproduces the loop exactly (pressures, torso, fall sample and
reason, run and trial verdicts).

Not covered: the trial runner's stabiliser (``StabilizerConfig``, ``--stabilizer ankle``, the
optimisation server's default) closes a loop from the IMU at every control sample, which an
open-loop rollout cannot express; only ``stabilizer none`` (the paper's open loop) is comparable.
"""
from __future__ import annotations

import argparse
import copy
import dataclasses
import time

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout


def sequential(runner, cand, seed, reps):
    return [o for k in range(reps) for o in runner.run(cand, repetitions=1, seed=seed + k)]


def prepare(runner, cand, seed, reps):
    """Per run: (MjModel copy with the run's noise, initial state, warm start, targets)."""
    m, d = runner.model, runner.data
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    order = np.argsort(runner.act)
    models, states, warm, ctrls = [], [], [], []
    cs = None
    try:
        for k in range(reps):
            rng = np.random.default_rng([seed + k, 0])     # what run(repetitions=1, seed=seed+k) draws
            targets, phase, cs = runner.schedule(cand, rng)
            runner._reset(rng)                              # perturbs runner.model, sets runner.data
            models.append(copy.copy(m))
            st = np.empty(mujoco.mj_stateSize(m, spec))
            mujoco.mj_getState(m, d, st, spec)
            states.append(st)
            warm.append(d.qacc_warmstart.copy())
            ctrls.append(np.repeat(targets[:, order], runner.nstep, axis=0))
    finally:
        runner._restore_nominal()
    return models, np.array(states), np.array(warm), np.array(ctrls), cs


def with_rollout(runner, cand, seed, reps, datas):
    models, states, warm, ctrls, cs = prepare(runner, cand, seed, reps)
    _, sd = mj_rollout.rollout(models, datas, states, ctrls, initial_warmstart=warm)
    sd = sd[:, runner.nstep - 1::runner.nstep]             # the sample at the end of each control period
    runs = []
    dt = 1.0 / runner.control_rate
    spc = cand.samples_per_cycle
    for rec in sd:
        k, why = runner._first_fall(rec)
        n_done = len(rec) if k < 0 else k + 1
        c1 = min(cs.stop, n_done)
        n_exec = max(0, c1 - cs.start)
        runs.append(dict(fell=k >= 0, fall_time=n_done * dt if k >= 0 else float("nan"), fall_reason=why,
                         pressures=rec[cs.start:cs.start + n_exec, runner.padr],
                         torso=rec[:n_done][:, runner._torso_cols], n_cycles=n_exec // spc))
    return runs


def verdicts(runs, threshold=0.5):
    from stability_monitor_node.regularity import run_verdict, trial_verdict
    rv = [run_verdict(r["pressures"], r["n_cycles"], threshold=threshold, fell=r["fell"],
                      fall_reason=r["fall_reason"]) for r in runs]
    tv = trial_verdict(rv)
    return [(v.stable, v.reason, tuple(np.round(v.regularity, 12))) for v in rv], (tv.stable, tv.reason)


def as_dict(o):
    return dict(fell=o.fell, fall_time=o.fall_time, fall_reason=o.fall_reason, pressures=o.pressures,
                torso=o.torso, n_cycles=o.n_cycles)


def identical(a, b):
    same_t = a["fall_time"] == b["fall_time"] or (np.isnan(a["fall_time"]) and np.isnan(b["fall_time"]))
    return (a["fell"] == b["fell"] and same_t and a["fall_reason"] == b["fall_reason"]
            and a["n_cycles"] == b["n_cycles"] and np.array_equal(a["pressures"], b["pressures"])
            and np.array_equal(a["torso"], b["torso"]))


def best_of(rounds, fn):
    best, out = float("inf"), None
    for _ in range(rounds):
        t = time.perf_counter()
        out = fn()
        best = min(best, time.perf_counter() - t)
    return best, out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--alpha", type=float, default=0.04, help="change factor of every joint group")
    p.add_argument("--repetitions", type=int, default=5)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--rounds", type=int, default=3, help="timed rounds per variant (best is printed)")
    p.add_argument("--threads", type=int, default=2, help="rollout threads of the threaded variant")
    args = p.parse_args()

    from gait_optimizer_node.experiment import load_problem
    from gait_optimizer_node.local_eval import make_runner
    problem, gait = load_problem([], 5)
    cand = dataclasses.replace(gait, positions=problem.gait(np.full(len(problem.group_names), args.alpha)),
                               source="candidate")
    runner = make_runner(gait, stabilizer="none")
    reps, seed = args.repetitions, args.seed
    datas1 = [mujoco.MjData(runner.model)]
    datasN = [mujoco.MjData(runner.model) for _ in range(max(1, args.threads))]
    with_rollout(runner, cand, seed, 1, datas1)            # warm up (allocations, first calls)

    t_seq, seq = best_of(args.rounds, lambda: sequential(runner, cand, seed, reps))
    t_r1, r1 = best_of(args.rounds, lambda: with_rollout(runner, cand, seed, reps, datas1))
    t_rn, rn = best_of(args.rounds, lambda: with_rollout(runner, cand, seed, reps, datasN))
    t_prep, _ = best_of(args.rounds, lambda: prepare(runner, cand, seed, reps))

    seq_d = [as_dict(o) for o in seq]
    n = len(runner.schedule(cand)[0])
    print(f"\none candidate (alpha {args.alpha:g}), {reps} runs x {n} control samples "
          f"({n * runner.nstep} physics steps), stabilizer none (open loop); best of {args.rounds}")
    print(f"  sequential TrialRunner loop      {t_seq:7.3f} s")
    print(f"  rollout, 1 thread                {t_r1:7.3f} s   (of which preparation {t_prep:.3f} s)")
    print(f"  rollout, {len(datasN)} threads               {t_rn:7.3f} s")
    print(f"  ratios: rollout-1 / sequential = {t_r1 / t_seq:.3f}, rollout-{len(datasN)} / sequential = "
          f"{t_rn / t_seq:.3f} (time; < 1 = rollout faster)")
    falls = sum(r["fell"] for r in seq_d)
    same = [all(identical(a, b) for a, b in zip(seq_d, r)) and len(seq_d) == len(r) for r in (r1, rn)]
    vs = verdicts(seq_d)
    same_v = [verdicts(r) == vs for r in (r1, rn)]
    print(f"  falls {falls}/{reps}; trial verdict (sequential): stable={vs[1][0]} {vs[1][1]!r}")
    print(f"  identical to the loop (pressures, torso, fall sample/reason): 1 thread {same[0]}, "
          f"{len(datasN)} threads {same[1]}; identical verdicts: {same_v[0]}, {same_v[1]}")
    print("  note: the ankle stabiliser (StabilizerConfig, closed loop from the IMU at every control "
          "sample) cannot run as an open-loop rollout")


if __name__ == "__main__":
    main()
