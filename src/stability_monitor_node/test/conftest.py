"""Synthetic foot-pressure series for the monitor tests (a stand-in for the simulator)."""
import numpy as np
import pytest

from stability_monitor_node.series import PHASE_CANDIDATE, RunSeries

CYCLE = 100          # samples per gait cycle (1 s at 100 Hz)
CYCLES = 5
DT = 0.01            # s
BLEND = 30           # samples of blend-in before the candidate phase


def stance_pattern(rng, n=CYCLE):
    """One gait cycle of four sole forces (N), (n, 4): each sensor loaded for part of the cycle."""
    t = np.arange(n) / n
    out = np.empty((n, 4))
    for k, (phase, width) in enumerate([(0.1, 0.45), (0.0, 0.5), (0.6, 0.45), (0.5, 0.5)]):
        d = np.mod(t - phase, 1.0)
        out[:, k] = np.where(d < width, 17.0 * np.sin(np.pi * d / width) ** 2, 0.0) + rng.uniform(0.5, 1.5)
    return out


def run_series(trial_id, rep, kind, rng, runs_in_trial=1, last=False, t0=0.0):
    """The series of one run as gait_sim_node sends it: candidate samples only.

    kind: 'regular' | 'noisy' (stumbling) | 'fell' (falls 230 samples into the candidate phase)
    | 'fell_early' (falls in the blend-in: no candidate sample).
    """
    pattern = stance_pattern(rng)
    cand = np.tile(pattern, (CYCLES, 1)) + rng.normal(0, 0.2, (CYCLES * CYCLE, 4))
    if kind == "noisy":
        # Stumbling: every step lands at a random time with a random force.
        cand = np.abs(rng.normal(8.0, 6.0, cand.shape))
    n = {"fell": 230, "fell_early": 0}.get(kind, cand.shape[0])
    fell = kind.startswith("fell")
    stamps = (BLEND + 1 + np.arange(n)) * DT
    return RunSeries(trial_id=trial_id, repetition=rep, runs_in_trial=runs_in_trial, last_in_trial=last,
                     stamps=stamps, phase=np.full(n, PHASE_CANDIDATE), pressures=cand[:n].copy(),
                     fell=fell, fall_time=(BLEND + n) * DT if fell else float("nan"),
                     fall_reason="torso tilt" if fell else "", n_cycles=n // CYCLE,
                     stamp=t0 + (BLEND + n + (0 if fell else BLEND)) * DT)


def trial_series(trial_id, kinds, rng):
    """One series per run, the last one closing the trial."""
    return [run_series(trial_id, rep, kind, rng, runs_in_trial=len(kinds), last=rep == len(kinds) - 1,
                       t0=20.0 * rep)
            for rep, kind in enumerate(kinds)]


@pytest.fixture
def streams():
    class S:
        pass
    s = S()
    s.run_series = run_series
    s.trial_series = trial_series
    s.stance_pattern = stance_pattern
    return s
