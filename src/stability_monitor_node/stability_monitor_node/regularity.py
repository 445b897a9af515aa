"""Foot-pressure regularity (Eq. 2 of METHOD.md) and the run / trial stability verdicts.

Plain Python + numpy, no rclpy. Forces in newtons; a run's pressures are an array of shape
(N, 4), one row per control sample of exactly the executed candidate cycles (phase
PHASE_CANDIDATE), columns in ``SENSORS`` order: left front, left back, right front, right back.

Regularity ratio of one signal x (N,) over ``n_cycles`` gait cycles (double steps):

    X_f = |rfft(x)|_f,   f = 0 .. N//2  (cycles per sequence length)
    regular   <=>  f mod n_cycles == 0          (Eq. 2)
    ratio = sum_{f regular, f > 0} X_f / sum_{f irregular} X_f          (dimensionless)

Our choice on the DC term (f = 0): METHOD.md classes it as regular, but we leave it out of
the ratio (it is neither regular nor irregular here). The DC amplitude is N times the mean force
on the sensor, i.e. a share of the robot's weight (~17 N per sensor for a 7 kg HOAP-2). It says
nothing about how regularly the robot steps, and it would dwarf every other term: with it, even
pure noise on a loaded sensor would score far above 0.5 and g would measure the robot's mass,
not its gait. Without it the threshold has a meaning independent of units and load: for
unstructured (white) noise the amplitude is spread evenly over the bins, and a fraction
1/n_cycles of the non-DC bins is regular, so the ratio is ~ 1/(n_cycles - 1) = 0.25 for five
cycles; a signal that repeats exactly every N/n_cycles samples has (numerically) no irregular
amplitude, ratio -> inf. g = 0.5 then demands twice as much amplitude at the gait frequency and
its harmonics as noise would put there. The one-sided spectrum (rfft) gives the same ratio as the
two-sided one for real signals whose length is a multiple of n_cycles, and counts f per sequence
length directly. No window and no detrending: the candidate segment holds whole cycles, so an
exactly periodic signal has no leakage; leakage from a drift is irregularity we want to see.

A signal with no oscillation at all (sum of non-DC amplitudes ~ 0, e.g. a sensor that never
changes contact) has ratio 0/0: we define it as +inf ("nothing irregular"), because Eq. 2 judges
irregularity, and a sensor that never loses contact does not signal a stumble (falls are caught
by the fall criterion).

Run verdict: a run that fell is unstable (its regularity is not computed: NaN); otherwise it is
stable iff the smallest of the four ratios >= threshold g (paper: 0.5). Trial verdict: stable
only if it has at least one run, no run fell and every run passed.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Sequence

import numpy as np

from gait_sim_node.method import SEQUENCE_CYCLES

#: Sensor order of the (N, 4) pressure arrays and of StabilityVerdict.regularity.
SENSORS: tuple[str, ...] = ("left_front", "left_back", "right_front", "right_back")

DEFAULT_THRESHOLD = 0.5
DEFAULT_CYCLES = SEQUENCE_CYCLES

# Relative floor below which a spectral sum counts as zero: FFT round-off of an exactly
# periodic signal leaves irregular amplitudes ~1e-16 of the signal's scale.
_REL_EPS = 1e-12


def amplitude_spectrum(signal) -> np.ndarray:
    """One-sided amplitude spectrum |rfft(signal)|, shape (N//2 + 1,), index = cycles per sequence."""
    x = np.asarray(signal, dtype=float).reshape(-1)
    return np.abs(np.fft.rfft(x))


def regular_mask(n_samples: int, n_cycles: int) -> np.ndarray:
    """Eq. 2 over the one-sided spectrum of N samples: True where f mod n_cycles == 0, (N//2+1,)."""
    f = np.arange(n_samples // 2 + 1)
    return f % n_cycles == 0


def regularity_ratio(signal, n_cycles: int = DEFAULT_CYCLES) -> float:
    """Eq. 2 ratio of one pressure signal: sum of regular / sum of irregular amplitudes (DC excluded).

    Args:
        signal: (N,) samples over exactly ``n_cycles`` gait cycles (newtons; any unit works,
            the ratio is dimensionless and scale invariant).
        n_cycles: number of gait cycles (double steps) in the signal, >= 1.
    Returns:
        The ratio, >= 0; +inf when there is no irregular amplitude (see module docstring).
    Raises:
        ValueError: non-finite samples, n_cycles < 1, or fewer than 2 * n_cycles samples (then
            the spectrum has no bin at the gait frequency).
    """
    x = np.asarray(signal, dtype=float).reshape(-1)
    n_cycles = int(n_cycles)
    if n_cycles < 1:
        raise ValueError(f"n_cycles must be >= 1, got {n_cycles}")
    if x.size < 2 * n_cycles:
        raise ValueError(f"need at least 2 * n_cycles = {2 * n_cycles} samples, got {x.size}")
    if not np.all(np.isfinite(x)):
        raise ValueError("signal contains NaN or inf")
    amp = amplitude_spectrum(x)
    mask = regular_mask(x.size, n_cycles)
    mask_dc = mask.copy()
    mask_dc[0] = False  # DC excluded from both sums (our choice, module docstring)
    regular = float(amp[mask_dc].sum())
    irregular = float(amp[~mask].sum())
    if irregular <= _REL_EPS * float(amp.sum()):
        return math.inf
    return regular / irregular


@dataclasses.dataclass
class RunVerdict:
    """Verdict on one run.

    Attributes:
        regularity: (4,) ratio per sensor in ``SENSORS`` order (NaN when not computed).
        min_regularity: smallest of the four (NaN when not computed).
        stable: the run passed (did not fall and min_regularity >= threshold).
        reason: human-readable why.
        fell: the robot fell (run aborted).
        threshold: g used.
        weakest_sensor: name of the sensor with the smallest ratio ("" when not computed).
    """
    regularity: np.ndarray
    min_regularity: float
    stable: bool
    reason: str
    fell: bool = False
    threshold: float = DEFAULT_THRESHOLD
    weakest_sensor: str = ""


@dataclasses.dataclass
class TrialVerdict:
    """Verdict over all runs of one candidate (one ExecuteGait trial).

    Attributes:
        runs: runs judged; falls: runs that fell; fell: any run fell.
        regularity: (4,) per-sensor minimum over the runs that did not fall (NaN if none).
        min_regularity: smallest ratio over those runs (NaN if none).
        stable: no run fell, every run passed, and there was at least one run.
        reason: why (first failing run, or the weakest run when stable).
        threshold: g used.
    """
    runs: int
    falls: int
    fell: bool
    regularity: np.ndarray
    min_regularity: float
    stable: bool
    reason: str
    threshold: float = DEFAULT_THRESHOLD


def _check_threshold(threshold) -> float:
    g = float(threshold)
    if not (math.isfinite(g) and g > 0):
        raise ValueError(f"threshold must be a finite number > 0, got {threshold!r}")
    return g


def run_verdict(pressures, n_cycles: int = DEFAULT_CYCLES, threshold: float = DEFAULT_THRESHOLD,
                fell: bool = False, fall_reason: str = "") -> RunVerdict:
    """Judge one run from its candidate-phase pressures.

    Args:
        pressures: (N, 4) newtons, exactly the executed candidate cycles, ``SENSORS`` order.
            Ignored (may be empty) when ``fell``.
        n_cycles: gait cycles in the candidate phase (5).
        threshold: g, > 0.
        fell: the robot fell in this run; fall_reason: why (from the simulator).
    Returns:
        ``RunVerdict``. A run that did not fall but has too few samples for Eq. 2 (fewer than
        2 * n_cycles, e.g. samples lost in transport) or non-finite pressures is unstable with
        that reason: it cannot be shown to be regular.
    """
    g = _check_threshold(threshold)
    nan4 = np.full(4, np.nan)
    if fell:
        why = "fell" + (f": {fall_reason}" if fall_reason else "")
        return RunVerdict(nan4, math.nan, False, why, fell=True, threshold=g)
    p = np.asarray(pressures, dtype=float)
    if p.size == 0:
        p = p.reshape(0, 4)
    if p.ndim != 2 or p.shape[1] != 4:
        raise ValueError(f"pressures must have shape (N, 4), got {p.shape}")
    if p.shape[0] < 2 * int(n_cycles):
        return RunVerdict(nan4, math.nan, False,
                          f"only {p.shape[0]} candidate-phase samples (need >= {2 * int(n_cycles)})",
                          threshold=g)
    if not np.all(np.isfinite(p)):
        return RunVerdict(nan4, math.nan, False, "non-finite foot pressure", threshold=g)
    reg = np.array([regularity_ratio(p[:, k], n_cycles) for k in range(4)])
    k = int(np.argmin(reg))
    mn = float(reg[k])
    stable = mn >= g
    rel = ">=" if stable else "<"
    reason = f"min regularity {mn:.3g} ({SENSORS[k]}) {rel} g={g:g}"
    return RunVerdict(reg, mn, bool(stable), reason, fell=False, threshold=g, weakest_sensor=SENSORS[k])


def trial_verdict(runs: Sequence[RunVerdict], threshold: float | None = None) -> TrialVerdict:
    """Combine run verdicts: stable only if there are runs, none fell and every run passed.

    Args:
        runs: the trial's run verdicts, in run order.
        threshold: g to report (default: the first run's).
    """
    runs = list(runs)
    g = _check_threshold(threshold if threshold is not None else
                         (runs[0].threshold if runs else DEFAULT_THRESHOLD))
    n = len(runs)
    falls = sum(1 for r in runs if r.fell)
    judged = [r for r in runs if not r.fell and not np.any(np.isnan(r.regularity))]
    if judged:
        reg = np.min(np.stack([r.regularity for r in judged]), axis=0)
        mn = float(reg.min())
    else:
        reg, mn = np.full(4, np.nan), math.nan
    if n == 0:
        return TrialVerdict(0, 0, False, reg, mn, False, "no runs", g)
    failed = [(k, r) for k, r in enumerate(runs) if not r.stable]
    if failed:
        k, r = failed[0]
        lead = f"{falls}/{n} runs fell" if falls else f"{len(failed)}/{n} runs failed"
        reason = f"{lead}; first: run {k}: {r.reason}"
        return TrialVerdict(n, falls, falls > 0, reg, mn, False, reason, g)
    return TrialVerdict(n, 0, False, reg, mn, True,
                        f"all {n} runs stable; min regularity {mn:.3g} >= g={g:g}", g)
