"""Fidelity check: does the real HOAP-2 walk (Webots ``walk.csv``, first 13.2 s) walk in our model?

The Webots HOAP-2 walks with this file, so a model that reproduces the robot should walk with it
too. The walk is played as it is on the robot: from its own first line (a crouched stance) with no
ramp or blend in (``TrialTiming.recorded_walk()``), its five cycles, then
our blend back to standing still (the file part has no stop sequence of its own, so the stop is
ours: ``ramp_out_cycles`` cycles of amplitude ramp-down). Each configuration is run on ``seeds``
noise seeds (``NoiseConfig`` defaults) and reports:

  walk_falls   runs that fell during the file's five cycles (the fidelity question proper)
  stop_falls   runs that fell afterwards, while stopping (a property of our stop, not of the file)
  speed        mean forward speed over the five cycles [m/s]
  swing        mean lateral torso swing amplitude [m]
  yaw          mean |heading change| over the whole run [deg]

Usage: ``python -m gait_sim_node.fidelity [--csv PATH] [--seeds 10]``
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import os
import pathlib
import time

import numpy as np

from .gait import load_motion_file
from .model import load_model
from .trial import NoiseConfig, TrialRunner, TrialTiming

DEFAULT_CSV = pathlib.Path(os.environ.get("GAIT_SHARED_DIR", pathlib.Path(__file__).resolve().parents[4] / "shared")) \
    / "hoap2" / "webots_walk_part.csv"


def evaluate(csv: pathlib.Path, seeds: int = 10, playback_speed: float = 1.0, kp: float | None = None,
             friction: float | None = None, ramp_out_cycles: float = 3.0,
             noise: NoiseConfig | None = None) -> dict:
    """Run the motion file ``seeds`` times; ``kp`` [N·m/rad] overrides every servo gain (kv kept),
    ``friction`` the sliding friction of every geom, ``noise`` the run noise (default
    ``NoiseConfig()``). Returns the summary dict described above."""
    gait = load_motion_file(csv, playback_speed=playback_speed)
    model = load_model()
    if kp is not None:
        model.actuator_gainprm[:, 0] = kp
        model.actuator_biasprm[:, 1] = -kp
    if friction is not None:
        model.geom_friction[:, 0] = friction
    timing = dataclasses.replace(TrialTiming.recorded_walk(), ramp_out_cycles=ramp_out_cycles)
    runner = TrialRunner(model=model, initial_gait=gait, noise=NoiseConfig() if noise is None else noise,
                         timing=timing)
    walk_falls = stop_falls = 0
    speeds, swings, yaws = [], [], []
    for s in range(seeds):
        o = runner.run(gait, repetitions=1, seed=s)[0]
        full = o.n_cycles == gait.n_cycles
        if o.fell and not full:
            walk_falls += 1
        elif o.fell:
            stop_falls += 1
        if full:
            speeds.append(o.forward_distance / (gait.n_cycles * gait.cycle_period))
            swings.append(o.lateral_swing)
        q = runner.data.qpos[3:7]
        yaws.append(abs(math.degrees(2 * math.atan2(q[3], q[0]))))
    return dict(playback_speed=playback_speed, kp=kp, friction=friction, seeds=seeds,
                walk_falls=walk_falls, stop_falls=stop_falls,
                speed=float(np.mean(speeds)) if speeds else float("nan"),
                swing=float(np.mean(swings)) if swings else float("nan"),
                yaw=float(np.mean(yaws)))


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--csv", type=pathlib.Path, default=DEFAULT_CSV)
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--configs", default="1.0,,;0.9,,;1.0,90,;1.0,,1.5",
                    help="semicolon-separated 'speed,kp,friction' (empty = model default)")
    args = ap.parse_args(argv)
    print(f"{'speed':>5} {'kp':>5} {'mu':>4} | walk_falls stop_falls | speed[m/s] swing[m] |yaw|[deg]  wall[s]")
    for cfg in args.configs.split(";"):
        sp, kp, fr = (cfg.split(",") + ["", ""])[:3]
        t = time.perf_counter()
        r = evaluate(args.csv, args.seeds, float(sp or 1.0), float(kp) if kp else None,
                     float(fr) if fr else None)
        print(f"{r['playback_speed']:5.2f} {kp or '-':>5} {fr or '-':>4} | {r['walk_falls']:4d}/{r['seeds']:<5d}"
              f" {r['stop_falls']:4d}/{r['seeds']:<5d} | {r['speed']:9.3f} {r['swing']:8.4f} | {r['yaw']:8.1f}"
              f"  {time.perf_counter() - t:6.1f}", flush=True)


if __name__ == "__main__":
    main()
