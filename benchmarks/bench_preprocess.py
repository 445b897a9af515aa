#!/usr/bin/env python3
"""Benchmark of the human-reference preprocessing (mocap_preprocessor_node).

Prints
  1. wall time of the whole pipeline (import + retarget + steps 2-6) per CMU file and for all
     four files together, against the CPG robot gait (or a synthetic one if gait_sim_node is
     not importable);
  2. the DTW averaging step (step 3) with dtaidistance's C DTW against the same step with a
     pure-numpy DTW (anti-diagonal vectorised, same Eq. 1 cost and band) on the same
     segmented inputs, and their ratio; the two averages are compared as a check.

Usage:  . ./env.sh && python benchmarks/bench_preprocess.py [--shared DIR] [--repeat N]
"""
from __future__ import annotations

import argparse
import os
import pathlib
import statistics
import sys
import time
import warnings

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src" / "mocap_preprocessor_node"))

from mocap_preprocessor_node import preprocess as pp  # noqa: E402
from mocap_preprocessor_node.pipeline import load_angles, preprocess_angles  # noqa: E402
from mocap_preprocessor_node.retarget import RETARGET_TABLE  # noqa: E402


def robot_gait():
    try:
        from gait_sim_node.gait import cpg_gait
        g = cpg_gait()
        return tuple(g.joint_names), g.times, g.positions, "gait_sim_node.gait.cpg_gait()"
    except ImportError:
        from mocap_preprocessor_node.testing import synthetic_robot_gait
        return (*synthetic_robot_gait(), "synthetic robot gait")


def best_of(fn, repeat):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), statistics.median(times), out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--shared", default=os.environ.get("GAIT_SHARED_DIR", str(ROOT.parent / "shared")))
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    cmu = pathlib.Path(args.shared) / "mocap" / "cmu"
    files = sorted(cmu.glob("*.bvh"))
    if not files:
        print(f"no CMU BVH files in {cmu}", file=sys.stderr)
        return 2
    warnings.simplefilter("ignore", pp.FewerCyclesWarning)
    names, t, q, gait_src = robot_gait()
    joints = tuple(j for j in names if j in RETARGET_TABLE)
    print(f"robot gait: {gait_src}, {len(t)} points x {len(names)} joints")
    print(f"repeats: {args.repeat} (best / median wall time)\n")

    print("1. whole pipeline (import + retarget + segment + DTW + symmetry + Fourier + length)")
    for f in files:
        best, med, ref = best_of(lambda: preprocess_angles([load_angles(f, None, joints)], names, t, q),
                                 args.repeat)
        print(f"   {f.name:10s} {best * 1e3:8.1f} ms / {med * 1e3:8.1f} ms   K = {ref.n_cycles}")
    best, med, ref = best_of(lambda: preprocess_angles([load_angles(f, None, joints) for f in files],
                                                       names, t, q), args.repeat)
    print(f"   all {len(files)}      {best * 1e3:8.1f} ms / {med * 1e3:8.1f} ms   K = {ref.n_cycles}")
    best_imp, _, recs = best_of(lambda: [load_angles(f, None, joints) for f in files], args.repeat)
    best_pp, _, _ = best_of(lambda: preprocess_angles(recs, names, t, q), args.repeat)
    print(f"   split (all {len(files)}): import + retarget {best_imp * 1e3:.1f} ms, "
          f"steps 2-6 {best_pp * 1e3:.1f} ms\n")

    # The DTW step's inputs exactly as the pipeline builds them.
    ref = preprocess_angles(recs, names, t, q, keep_trace=True)
    segs = ref.trace["segments"]
    K = ref.n_cycles
    L = 2 * K * max(1, int(round(np.median([len(s) for s in segs]) / (2 * K))))
    print(f"2. DTW averaging step: {len(segs)} sequences of ~{L} samples x {segs[0].shape[1]} joints, "
          f"band 10 %")
    c_best, c_med, avg_c = best_of(lambda: pp.dtw_average(segs, length=L), args.repeat)
    n_best, n_med, avg_n = best_of(lambda: pp.dtw_average(segs, length=L, path_fn=pp.dtw_numpy_path),
                                   args.repeat)
    print(f"   dtaidistance (C)  {c_best * 1e3:9.2f} ms / {c_med * 1e3:9.2f} ms")
    print(f"   pure numpy        {n_best * 1e3:9.2f} ms / {n_med * 1e3:9.2f} ms")
    print(f"   ratio numpy / dtaidistance = {n_best / c_best:.1f} x (best times)")
    diff = np.degrees(np.abs(avg_c - avg_n).max())
    print(f"   max difference of the two averages: {diff:.2e} deg "
          "(paths may differ only where DTW costs tie)")
    # The paths alone, without the averaging bookkeeping around them.
    a, b = pp.resample(segs[0], L), pp.resample(segs[1], L)
    w = max(2, int(round(0.1 * L)))
    pc, _, _ = best_of(lambda: pp.dtw_path(a, b, w), args.repeat * 3)
    pn, _, _ = best_of(lambda: pp.dtw_numpy_path(a, b, w), args.repeat)
    print(f"   one warping path: C {pc * 1e3:.2f} ms, numpy {pn * 1e3:.2f} ms, ratio {pn / pc:.1f} x")
    return 0


if __name__ == "__main__":
    sys.exit(main())
