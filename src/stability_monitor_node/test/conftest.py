"""Synthetic foot-pressure streams for the monitor tests (a stand-in for the simulator)."""
import numpy as np
import pytest

CYCLE = 100          # samples per gait cycle (1 s at 100 Hz)
CYCLES = 5
DT = 0.01            # s


def stance_pattern(rng, n=CYCLE):
    """One gait cycle of four sole forces (N), (n, 4): each sensor loaded for part of the cycle."""
    t = np.arange(n) / n
    out = np.empty((n, 4))
    for k, (phase, width) in enumerate([(0.1, 0.45), (0.0, 0.5), (0.6, 0.45), (0.5, 0.5)]):
        d = np.mod(t - phase, 1.0)
        out[:, k] = np.where(d < width, 17.0 * np.sin(np.pi * d / width) ** 2, 0.0) + rng.uniform(0.5, 1.5)
    return out


def run_samples(trial_id, rep, kind, rng, blend=30):
    """Samples (dicts) of one run. kind: 'regular' | 'noisy' | 'fell' | 'fell_early'."""
    samples = []
    t = 0.0

    def add(phase, p, **flags):
        nonlocal t
        samples.append(dict(trial_id=trial_id, repetition=rep, phase=phase, pressures=np.asarray(p, float),
                            stamp=t, run_end=flags.get("run_end", False), fell=flags.get("fell", False)))
        t += DT

    pattern = stance_pattern(rng)
    for k in range(blend):
        add(1, pattern[k % CYCLE])
    if kind == "fell_early":
        samples[-1].update(run_end=True, fell=True)
        return samples
    cand = np.tile(pattern, (CYCLES, 1)) + rng.normal(0, 0.2, (CYCLES * CYCLE, 4))
    if kind == "noisy":
        # Stumbling: every step lands at a random time with a random force.
        cand = np.abs(rng.normal(8.0, 6.0, cand.shape))
    n = cand.shape[0] if kind != "fell" else 230
    for k in range(n):
        add(2, cand[k])
    if kind == "fell":
        samples[-1].update(run_end=True, fell=True)
        return samples
    for k in range(blend):
        add(3, pattern[0])
    samples[-1]["run_end"] = True
    return samples


def trial_samples(trial_id, kinds, rng, close=True):
    out = []
    for rep, kind in enumerate(kinds):
        out += run_samples(trial_id, rep, kind, rng)
    if close:
        out.append(dict(trial_id=trial_id, repetition=len(kinds), phase=0, pressures=np.zeros(4),
                        stamp=out[-1]["stamp"] + DT, run_end=True, fell=False))
    return out


@pytest.fixture
def streams():
    class S:
        pass
    s = S()
    s.run_samples = run_samples
    s.trial_samples = trial_samples
    s.stance_pattern = stance_pattern
    return s
