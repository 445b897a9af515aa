"""The paper's preprocessing steps (METHOD.md §Data preprocessing), each a pure function.

Conventions: a *sequence* is an array (N, J) of joint angles in radians, rows = time samples
at a fixed rate, columns = joints in the order of a ``joint_names`` tuple. A K-cycle sequence
runs from one knee swing peak up to (not including) the (K+1)-th, so it is periodic with
period N: sample N would be the next cycle's first sample. That makes the FFT of step 5
leakage-free and lets half-cycle shifts wrap around.
"""
from __future__ import annotations

import warnings

import numpy as np
from scipy.signal import find_peaks, medfilt

from .errors import MocapError
from .options import DEFAULT_AVERAGING
from .retarget import mirror_partner, mirror_sign



class FewerCyclesWarning(UserWarning):
    """A recording holds fewer gait cycles than asked; a smaller K is used."""


# ---------------------------------------------------------------- noise: isolated spikes
def despike(angles: np.ndarray, window: int = 7, n_sigma: float = 4.0) -> np.ndarray:
    """Hampel-type filter: replace samples far from the running median by that median.

    angles : (N, J) rad -> (N, J) rad; window : odd number of samples (up to window//2
    consecutive bad frames are removed). A sample is bad when its distance to the running
    median exceeds the largest of n_sigma robust standard deviations of that distance (whole
    signal), 0.5°, and three times the local median frame-to-frame change (so a fast but
    smooth movement, whose running median lags by about one frame's change, is never touched).
    Our choice, not the paper's: the CMU recordings have single-frame capture spikes
    (toe/foot channels, README "Oddities") that DTW would otherwise treat as motion.
    """
    a = np.asarray(angles, dtype=float)
    if a.shape[0] < window + 2:
        return a.copy()
    out = a.copy()
    half = window // 2
    for j in range(a.shape[1]):
        x = a[:, j]
        med = medfilt(x, window)
        # medfilt zero-pads the ends: keep the raw values there.
        med[:half], med[-half:] = x[:half], x[-half:]
        dev = np.abs(x - med)
        step = np.abs(np.diff(x, prepend=x[0]))
        local_step = medfilt(step, window)
        tol = np.maximum.reduce([np.full_like(x, n_sigma * 1.4826 * np.median(dev)),
                                 np.full_like(x, np.radians(0.5)), 3.0 * local_step])
        bad = dev > tol
        out[bad, j] = med[bad]
    return out


# ---------------------------------------------------------------- step 2: segmentation
def estimate_period(knee: np.ndarray, rate: float, min_s: float = 0.4, max_s: float = 4.0) -> float:
    """Gait cycle period in seconds from the autocorrelation of a knee angle (N,) sampled at
    ``rate`` Hz: the highest autocorrelation peak with lag in [min_s, max_s]. NaN if none."""
    x = np.asarray(knee, float) - np.mean(knee)
    n = len(x)
    if n < 4 or not np.any(x):
        return float("nan")
    # Biased autocorrelation (no 1/(n - lag) rescaling): it decays with lag, so the fundamental
    # period wins over its multiples, and for a biphasic knee (small loading-response wave,
    # large swing wave) the full cycle wins over the half cycle.
    ac = np.correlate(x, x, mode="full")[n - 1:] / n
    lo, hi = int(min_s * rate), min(int(max_s * rate), n - 2)
    if hi <= lo + 1:
        return float("nan")
    peaks, _ = find_peaks(ac[lo:hi + 1])
    if len(peaks) == 0:
        return float("nan")
    best = peaks[np.argmax(ac[lo:hi + 1][peaks])] + lo
    return best / rate


def find_knee_peaks(knee: np.ndarray, rate: float, min_range: float = np.radians(15.0),
                    source: str = "<memory>", first_frame: int = 0) -> np.ndarray:
    """Indices of the knee's swing-phase flexion peaks (one per gait cycle).

    knee : (N,) rad, + = flexion; rate : Hz. A walking knee flexes twice per cycle (loading
    response, ~15-20°, and swing, ~60°); a swing peak is a maximum with a prominence of at
    least 25 % of the knee's range, and of maxima closer than 0.6 periods (period from
    ``estimate_period``) only the highest is kept, so the loading-response wave, about half a
    cycle from the swing peaks, is never taken for a cycle boundary. Raises MocapError (step
    'segment') if the knee hardly moves or fewer than two peaks are found ("no walking").
    """
    knee = np.asarray(knee, float)
    rng = float(np.ptp(knee)) if len(knee) else 0.0
    if rng < min_range:
        raise MocapError(f"no walking found: knee range {np.degrees(rng):.1f}° is below "
                         f"{np.degrees(min_range):.0f}°", file=source, step="segment")
    period = estimate_period(knee, rate)
    if not np.isfinite(period):
        raise MocapError("no walking found: the knee angle shows no periodicity between 0.4 "
                         "and 4 s", file=source, step="segment")
    peaks, _ = find_peaks(knee, distance=max(1, int(0.6 * period * rate)),
                          prominence=0.25 * rng)
    if len(peaks) < 2:
        raise MocapError(f"no walking found: {len(peaks)} knee swing peak(s), need at least 2 "
                         "for one gait cycle", file=source, step="segment",
                         frame=(int(peaks[0]) + first_frame) if len(peaks) else None)
    return peaks


def segment_cycles(angles: np.ndarray, peaks: np.ndarray, n_cycles: int) -> list:
    """Cut (N, J) angles into non-overlapping sequences of ``n_cycles`` cycles.

    peaks : swing-peak indices (from ``find_knee_peaks``). Each sequence is
    ``angles[peaks[i] : peaks[i + n_cycles]]`` (half-open, see module docstring), i steps by
    ``n_cycles`` (non-overlapping so averaged sequences carry independent noise; our choice).
    Returns a list of (N_i, J) arrays; empty if there are fewer than n_cycles + 1 peaks.
    """
    out = []
    for i in range(0, len(peaks) - n_cycles, n_cycles):
        out.append(np.asarray(angles[peaks[i]:peaks[i + n_cycles]], float).copy())
    return out


def cycles_available(peaks: np.ndarray) -> int:
    """Number of complete peak-to-peak cycles for a peak index array."""
    return max(0, len(peaks) - 1)


def choose_cycles(available: int, asked: int, allow_fewer: bool, source: str) -> int:
    """K to use: ``asked`` if available, else (allow_fewer) the available number with a
    FewerCyclesWarning, else MocapError (step 'segment')."""
    if available >= asked:
        return asked
    if available < 1:
        raise MocapError("no complete gait cycle found", file=source, step="segment")
    if not allow_fewer:
        raise MocapError(f"only {available} complete gait cycle(s), {asked} asked "
                         "(allow fewer cycles to use them anyway)", file=source, step="segment")
    msg = (f"{source}: only {available} complete gait cycle(s) found, {asked} asked; "
           f"using sequences of {available}")
    warnings.warn(msg, FewerCyclesWarning, stacklevel=2)
    return available


# ---------------------------------------------------------------- step 3: DTW averaging
def resample(seq: np.ndarray, n: int) -> np.ndarray:
    """Periodic linear resampling of an (N, J) sequence to (n, J): sample k of the result is at
    fraction k/n of the period (the sequence is periodic, see module docstring)."""
    seq = np.asarray(seq, float)
    N = seq.shape[0]
    src = np.arange(N + 1) / N
    ext = np.vstack([seq, seq[:1]])
    dst = np.arange(n) / n
    return np.column_stack([np.interp(dst, src, ext[:, j]) for j in range(seq.shape[1])])


def dtw_path(a: np.ndarray, b: np.ndarray, window: int | None = None) -> np.ndarray:
    """Warping path (P, 2) of index pairs minimising Eq. 1 (sum over joints and matched time
    points of squared differences), via dtaidistance's C multi-dimensional DTW.

    a : (N, J), b : (M, J); window : Sakoe-Chiba band in samples (None = full), dtaidistance's
    definition: row i may match columns i - (w-1) - max(0, N-M) ... i + (w-1) + max(0, M-N)."""
    from dtaidistance import dtw_ndim
    kw = {"use_c": True}
    if window is not None:
        kw["window"] = int(window)
    path = dtw_ndim.warping_path(np.ascontiguousarray(a, dtype=np.double),
                                 np.ascontiguousarray(b, dtype=np.double), **kw)
    return np.asarray(path, dtype=int)


def dtw_numpy_path(a: np.ndarray, b: np.ndarray, window: int | None = None) -> np.ndarray:
    """Pure-numpy DTW with the same cost (Eq. 1) and band as ``dtw_path``: the benchmark's
    baseline and the tests' cross-check. The accumulated-cost matrix is filled one
    anti-diagonal at a time (cells with equal i + j do not depend on each other), so numpy
    vectorises each diagonal. a : (N, J), b : (M, J) -> path (P, 2)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    N, M = len(a), len(b)
    w = max(N, M) + 1 if window is None else int(window)
    cost = ((a[:, None, :] - b[None, :, :]) ** 2).sum(axis=2)
    D = np.full((N + 1, M + 1), np.inf)
    D[0, 0] = 0.0
    for k in range(2, N + M + 1):
        i = np.arange(max(1, k - M), min(N, k - 1) + 1)
        j = k - i
        # the same band as dtaidistance (around both diagonals when the lengths differ)
        ok = (j >= i - (w - 1) - max(0, N - M)) & (j <= i + (w - 1) + max(0, M - N))
        i, j = i[ok], j[ok]
        D[i, j] = cost[i - 1, j - 1] + np.minimum(np.minimum(D[i - 1, j], D[i, j - 1]),
                                                  D[i - 1, j - 1])
    i, j, path = N, M, [(N - 1, M - 1)]
    while i > 1 or j > 1:
        steps = ((D[i - 1, j - 1], i - 1, j - 1), (D[i - 1, j], i - 1, j), (D[i, j - 1], i, j - 1))
        _, i, j = min(steps, key=lambda s: s[0])
        path.append((i - 1, j - 1))
    return np.asarray(path[::-1], dtype=int)


def dtw_average(seqs: list, method: str = DEFAULT_AVERAGING, window_frac: float = 0.1,
                max_iter: int = 10, length: int | None = None, path_fn=None) -> np.ndarray:
    """Average several K-cycle sequences with DTW (METHOD.md step 3).

    seqs : list of (N_i, J) rad. Returns (L, J) rad with L = ``length`` or the median N_i.
    ``tree`` (the paper's): the running result is matched with each further sequence and the
    two are averaged point by point along the path; the running result is weighted by the
    number of sequences already in it, so every recording counts equally (our choice: the paper
    does not give weights), and the merged path is resampled back to L samples.
    ``dba``: DTW barycenter averaging (Petitjean et al. 2011, dtaidistance), starting from
    the tree result. Before matching, every sequence is linearly resampled to L so DTW only
    corrects timing *within* cycles (walking speed differences are removed by the resampling;
    our choice), and the band is ``window_frac`` · L samples. ``path_fn(a, b, window)``
    replaces the DTW path function (default ``dtw_path``; the benchmark passes
    ``dtw_numpy_path``).
    """
    path_fn = dtw_path if path_fn is None else path_fn
    if not seqs:
        raise MocapError("no sequences to average", step="dtw")
    J = seqs[0].shape[1]
    if any(s.shape[1] != J for s in seqs):
        raise MocapError("sequences to average have different joint counts", step="dtw")
    L = int(length) if length else int(np.median([len(s) for s in seqs]))
    rs = [resample(s, L) for s in seqs]
    if len(rs) == 1:
        return rs[0]
    window = max(2, int(round(window_frac * L)))
    avg = rs[0]
    for k, s in enumerate(rs[1:], start=2):
        p = path_fn(avg, s, window)
        merged = ((k - 1) * avg[p[:, 0]] + s[p[:, 1]]) / k
        # Back to L samples on a clock that averages the two time axes with the same weights
        # as the values, so the result's timing is the mean timing of all sequences so far.
        clock = ((k - 1) * p[:, 0] + p[:, 1]) / k
        # average the path points that fall on the same clock value
        u, inv = np.unique(clock, return_inverse=True)
        vals = np.zeros((len(u), J))
        np.add.at(vals, inv, merged)
        vals /= np.bincount(inv, minlength=len(u))[:, None]
        grid = np.linspace(u[0], u[-1], L)
        avg = np.column_stack([np.interp(grid, u, vals[:, j]) for j in range(J)])
    if method == "tree":
        return avg
    if method == "dba":
        from dtaidistance import dtw_barycenter
        c = dtw_barycenter.dba_loop([np.ascontiguousarray(s) for s in rs], c=avg.copy(),
                                    max_it=max_iter, use_c=True, window=window)
        return np.asarray(c, float).reshape(L, J)
    raise MocapError(f"unknown averaging method {method!r} (tree, dba)", step="dtw")


# ---------------------------------------------------------------- step 4: symmetry
def shift_periodic(x: np.ndarray, shift: float) -> np.ndarray:
    """x(t + shift) for a periodic (N,) or (N, J) array, shift in (fractional) samples, linear
    interpolation with wrap-around."""
    x = np.asarray(x, float)
    N = x.shape[0]
    t = (np.arange(N) + shift) % N
    ext = np.concatenate([x, x[:1]], axis=0)
    src = np.arange(N + 1)
    if x.ndim == 1:
        return np.interp(t, src, ext)
    return np.column_stack([np.interp(t, src, ext[:, j]) for j in range(x.shape[1])])


def symmetrize(seq: np.ndarray, joint_names, n_cycles: int) -> np.ndarray:
    """Left/right symmetry averaging (METHOD.md step 4; pairing and signs are our choice).

    seq : (N, J) K-cycle sequence. For each left joint L and its right counterpart R,
    with half a cycle h = N / (2K) samples and mirror sign m (−1 for roll/yaw joints whose
    axes are x or z, +1 for pitch joints, see ``retarget.mirror_sign``):
        L'(t) = (L(t) + m R(t + h)) / 2,   R'(t) = (R(t) + m L(t − h)) / 2,
    so that afterwards R'(t) = m L'(t − h): the right side does what the left did half a cycle
    earlier, mirrored -- exactly when h is a whole number of samples (N a multiple of 2K, as
    the pipeline arranges), else up to the linear interpolation. Unpaired joints (waist) are
    unchanged. Returns (N, J).
    """
    seq = np.asarray(seq, float)
    out = seq.copy()
    names = list(joint_names)
    h = seq.shape[0] / (2.0 * n_cycles)
    for j, name in enumerate(names):
        if not name.startswith(("lleg", "larm")):
            continue
        partner = mirror_partner(name)
        if partner not in names:
            continue
        r = names.index(partner)
        m = mirror_sign(name)
        L, R = seq[:, j], seq[:, r]
        out[:, j] = 0.5 * (L + m * shift_periodic(R, h))
        out[:, r] = 0.5 * (R + m * shift_periodic(L, -h))
    return out


# ---------------------------------------------------------------- step 5: Fourier (Eq. 2)
def regular_mask(n: int, n_cycles: int) -> np.ndarray:
    """Boolean (n//2 + 1,) over rfft frequency indices: True where f mod K == 0 (Eq. 2), DC
    included."""
    return (np.arange(n // 2 + 1) % n_cycles) == 0


def fourier_regularize(seq: np.ndarray, n_cycles: int) -> np.ndarray:
    """Zero the irregular frequencies of every joint of a K-cycle sequence (Eq. 2).

    seq : (N, J); frequencies counted per sequence length; index f is kept iff f mod K == 0.
    The result is exactly periodic with period N / K (all K cycles identical). Returns (N, J).
    """
    seq = np.asarray(seq, float)
    F = np.fft.rfft(seq, axis=0)
    F[~regular_mask(seq.shape[0], n_cycles)] = 0.0
    return np.fft.irfft(F, n=seq.shape[0], axis=0)


def regularity_ratio(x: np.ndarray, n_cycles: int) -> float:
    """Sum of |regular| / sum of |irregular| rfft amplitudes of a (N,) signal, DC excluded
    (a measure of periodicity used by the tests; same Eq. 2 split)."""
    A = np.abs(np.fft.rfft(np.asarray(x, float) - np.mean(x)))
    m = regular_mask(len(x), n_cycles)
    m[0] = False
    irr = A[~regular_mask(len(x), n_cycles)].sum()
    return float(A[m].sum() / irr) if irr > 0 else float("inf")


# ---------------------------------------------------------------- step 6: uniform lengths
def cycle_peak_phase(knee_cycle: np.ndarray) -> float:
    """Phase (fraction of a cycle in [0, 1)) of the knee maximum of one periodic cycle (n,),
    refined by a parabola through the top three samples."""
    k = np.asarray(knee_cycle, float)
    n = len(k)
    i = int(np.argmax(k))
    y0, y1, y2 = k[(i - 1) % n], k[i], k[(i + 1) % n]
    den = y0 - 2 * y1 + y2
    d = 0.5 * (y0 - y2) / den if den != 0 else 0.0
    return ((i + float(np.clip(d, -0.5, 0.5))) / n) % 1.0


def match_robot_length(human_seq: np.ndarray, n_cycles: int, knee_col: int,
                       robot_times: np.ndarray, robot_knee: np.ndarray,
                       robot_peaks: np.ndarray) -> np.ndarray:
    """Time-warp the regular human gait onto the robot's time axis (METHOD.md step 6).

    human_seq : (N, J) regular K-cycle sequence (all cycles equal after step 5), one cycle is
    taken; knee_col : its knee column; robot_times (T,) s; robot_knee (T,) rad;
    robot_peaks : indices of the robot knee's swing peaks (>= 2). The human phase is made to
    pass through its knee peak exactly at every robot knee peak, linearly in time between
    peaks (before the first / after the last peak at the rate of the nearest robot cycle), and
    the human cycle is linearly interpolated at that phase: the robot's length is the
    reference. Returns (T, J) rad.
    """
    N = human_seq.shape[0]
    P = N / n_cycles
    n = int(round(P))
    cycle = resample(human_seq, n * n_cycles)[:n]
    phi0 = cycle_peak_phase(cycle[:, knee_col])
    rp = np.asarray(robot_times, float)[np.asarray(robot_peaks, int)]
    t = np.asarray(robot_times, float)
    k = np.interp(t, rp, np.arange(len(rp)))
    first, last = rp[1] - rp[0], rp[-1] - rp[-2]
    k = np.where(t < rp[0], (t - rp[0]) / first, k)
    k = np.where(t > rp[-1], len(rp) - 1 + (t - rp[-1]) / last, k)
    phase = (phi0 + k) % 1.0
    src = np.arange(n + 1) / n
    ext = np.vstack([cycle, cycle[:1]])
    return np.column_stack([np.interp(phase, src, ext[:, j]) for j in range(cycle.shape[1])])
