"""The whole human-reference pipeline: import -> retarget -> despike -> segment -> DTW average
-> symmetry -> Fourier -> uniform length. Plain Python (no rclpy)."""
from __future__ import annotations

import logging
import pathlib
import warnings
from dataclasses import dataclass, field

import numpy as np

from gait_sim_node.method import SEQUENCE_CYCLES

from . import preprocess as pp
from .errors import MocapError
from .normative import normative_angles
from .options import (DEFAULT_AVERAGING, DEFAULT_KNEE_JOINT, DEFAULT_SHOULDER_FRAME,  # noqa: F401
                      FORMATS)
from .retarget import RETARGET_TABLE, HumanAngles, retarget

_LOG = logging.getLogger(__name__)


@dataclass
class Reference:
    """The preprocessed human gait on the robot's time axis.

    joint_names : tuple (J,) = the robot gait's joints, in its order; times : (T,) s = the
    robot's times; positions : (T, J) rad; n_cycles : K used for averaging / Eq. 2;
    sources : input files; warnings : human-readable notes (fewer cycles, copied joints);
    trace : intermediate stages for plots (see ``preprocess_angles``), None unless asked.
    """
    joint_names: tuple
    times: np.ndarray
    positions: np.ndarray
    n_cycles: int
    sources: tuple = ()
    warnings: list = field(default_factory=list)
    trace: dict | None = None


def guess_format(path, fmt: str | None = None) -> str:
    """'bvh' or 'mvnx' from ``fmt`` (auto/None = by extension). Raises MocapError."""
    if fmt not in (None, "auto"):
        if fmt not in FORMATS:
            raise MocapError(f"unknown format {fmt!r} (auto, bvh, mvnx)", file=str(path))
        return fmt
    ext = pathlib.Path(path).suffix.lower()
    if ext == ".bvh":
        return "bvh"
    if ext in (".mvnx", ".xml"):
        return "mvnx"
    raise MocapError(f"cannot guess the format from extension {ext!r}; give format bvh or mvnx",
                     file=str(path))


def load_angles(path, fmt: str | None = None, joint_names=None, segment_map=None,
                shoulder_frame: str = DEFAULT_SHOULDER_FRAME) -> HumanAngles:
    """Import one recording and retarget it to ``joint_names`` (default: the 21 walking
    joints). Returns HumanAngles (T, J) rad."""
    kind = guess_format(path, fmt)
    if not pathlib.Path(path).is_file():
        raise MocapError("file does not exist", file=str(path))
    if kind == "bvh":
        from .bvh import load_bvh
        motion = load_bvh(path)
    else:
        from .mvnx import load_mvnx
        motion = load_mvnx(path)
    kw = {} if joint_names is None else {"joint_names": joint_names}
    return retarget(motion, segment_map=segment_map, shoulder_frame=shoulder_frame, **kw)


def check_robot_gait(joint_names, times, positions, knee_joint: str):
    """Validate a robot gait: names (J,), times (T,) strictly increasing s, positions (T, J)
    finite rad, containing ``knee_joint``. Returns (names tuple, times, positions) arrays."""
    names = tuple(str(n) for n in joint_names)
    t = np.asarray(times, float).reshape(-1)
    q = np.asarray(positions, float)
    src = "<robot gait>"
    if q.ndim != 2 or q.shape != (len(t), len(names)):
        raise MocapError(f"positions shape {q.shape} does not match {len(t)} times x "
                         f"{len(names)} joints", file=src, step="robot_gait")
    if len(t) < 4:
        raise MocapError(f"only {len(t)} points", file=src, step="robot_gait")
    if not np.all(np.isfinite(q)) or not np.all(np.isfinite(t)):
        bad = int(np.flatnonzero(~(np.all(np.isfinite(q), axis=1) & np.isfinite(t)))[0])
        raise MocapError("non-finite value", file=src, frame=bad, step="robot_gait")
    if np.any(np.diff(t) <= 0):
        bad = int(np.flatnonzero(np.diff(t) <= 0)[0]) + 1
        raise MocapError("times are not strictly increasing", file=src, frame=bad,
                         step="robot_gait")
    if knee_joint not in names:
        raise MocapError(f"robot gait has no knee joint {knee_joint!r}", file=src,
                         step="robot_gait")
    if len(set(names)) != len(names):
        raise MocapError("duplicate joint names", file=src, step="robot_gait")
    return names, t, q


def preprocess_angles(recordings: list, robot_joint_names, robot_times, robot_positions,
                      cycles: int = SEQUENCE_CYCLES, allow_fewer: bool = True, average: str = DEFAULT_AVERAGING,
                      despike: bool = True, knee_joint: str = DEFAULT_KNEE_JOINT,
                      keep_trace: bool = False) -> Reference:
    """Run steps 2-6 on already retargeted recordings.

    recordings : list of HumanAngles (each (T_i, J_h) rad with at least the robot's
    retargetable joints); robot_* : the robot gait (names (J,), times (T,) s, positions (T, J)
    rad); cycles : K; allow_fewer : accept fewer cycles than K (warning) instead of an error;
    average : ``tree`` (paper) or ``dba``; knee_joint : segmentation / peak-matching knee.
    Robot joints without a retargeting rule keep the robot's own trajectory (so Eq. 3 leaves
    them unchanged) and are listed in ``warnings``. Returns a Reference on the robot's times.
    The trace (keep_trace) holds: ``retargeted`` [HumanAngles], ``peaks`` [index arrays],
    ``segments`` [(N, J)], ``averaged``, ``symmetric``, ``regular`` ((N, J) each),
    ``joint_names`` (the human columns), ``rate`` (Hz of the sequences), ``final`` (T, J).
    """
    names, rt, rq = check_robot_gait(robot_joint_names, robot_times, robot_positions, knee_joint)
    notes: list[str] = []
    if not recordings:
        raise MocapError("no recordings given", step="import")
    human_joints = tuple(j for j in names if j in RETARGET_TABLE)
    copied = [j for j in names if j not in RETARGET_TABLE]
    if copied:
        notes.append(f"robot joints without a human counterpart keep the robot trajectory: {copied}")
    if knee_joint not in human_joints:
        raise MocapError(f"knee joint {knee_joint!r} has no retargeting rule", step="segment")
    kcol = human_joints.index(knee_joint)

    # Step 2: per recording, swing peaks of the knee, then one common K for all recordings
    # (DTW averaging and Eq. 2 need sequences of the same number of cycles).
    per_rec, peaks_all = [], []
    for rec in recordings:
        missing = [j for j in human_joints if j not in rec.joint_names]
        if missing:
            raise MocapError(f"recording lacks joints {missing}", file=rec.source, step="retarget")
        a = rec.angles[:, [rec.joint_names.index(j) for j in human_joints]]
        if not np.all(np.isfinite(a)):
            bad = int(np.flatnonzero(~np.all(np.isfinite(a), axis=1))[0])
            raise MocapError("NaN angle", file=rec.source, frame=bad + rec.first_frame,
                             step="retarget")
        if despike:
            a = pp.despike(a)
        peaks = pp.find_knee_peaks(a[:, kcol], rec.frame_rate, source=rec.source,
                                   first_frame=rec.first_frame)
        per_rec.append(a)
        peaks_all.append(peaks)
    available = min(pp.cycles_available(p) for p in peaks_all)
    worst = recordings[int(np.argmin([pp.cycles_available(p) for p in peaks_all]))].source
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        K = pp.choose_cycles(available, int(cycles), allow_fewer, worst)
    notes += [str(w.message) for w in caught]
    for w in caught:
        warnings.warn(w.message, w.category, stacklevel=2)
    segments = []
    durations = []
    for rec, a, peaks in zip(recordings, per_rec, peaks_all):
        segs = pp.segment_cycles(a, peaks, K)
        segments += segs
        durations += [len(s) / rec.frame_rate for s in segs]
    # Step 3: DTW averaging (tree-like or DBA) onto a length that is a multiple of 2K, so
    # that a cycle and half a cycle are whole numbers of samples (exact Eq. 2 cycles and
    # exact half-cycle shifts in step 4).
    L = 2 * K * max(1, int(round(np.median([len(s) for s in segments]) / (2 * K))))
    averaged = pp.dtw_average(segments, method=average, length=L)
    # The averaged sequence's sample rate: its L samples span K cycles of the mean duration.
    seq_rate = L / float(np.mean(durations))
    # Step 4: symmetry; step 5: Eq. 2.
    symmetric = pp.symmetrize(averaged, human_joints, K)
    regular = pp.fourier_regularize(symmetric, K)
    # Step 6: uniform length against the robot's knee peaks.
    rknee = rq[:, names.index(knee_joint)]
    rrate = (len(rt) - 1) / (rt[-1] - rt[0])
    try:
        rpeaks = pp.find_knee_peaks(rknee, rrate, source="<robot gait>")
    except MocapError as exc:
        raise MocapError(exc.detail, file="<robot gait>", step="length") from None
    human_on_robot = pp.match_robot_length(regular, K, kcol, rt, rknee, rpeaks)
    out = rq.copy()
    for c, j in enumerate(human_joints):
        out[:, names.index(j)] = human_on_robot[:, c]
    trace = None
    if keep_trace:
        trace = dict(retargeted=recordings, peaks=peaks_all, segments=segments, averaged=averaged,
                     symmetric=symmetric, regular=regular, joint_names=human_joints,
                     rate=seq_rate, final=out, robot_peaks=rpeaks)
    return Reference(names, rt.copy(), out, K, tuple(r.source for r in recordings), notes, trace)


def preprocess_files(paths, robot_joint_names, robot_times, robot_positions, cycles: int = SEQUENCE_CYCLES,
                     fmt: str | None = None, segment_map=None, shoulder_frame: str = DEFAULT_SHOULDER_FRAME,
                     **opts) -> Reference:
    """Import + retarget every file in ``paths`` (BVH/MVNX, format guessed unless ``fmt``),
    then ``preprocess_angles`` (``opts``: allow_fewer, average, despike, knee_joint,
    keep_trace). Raises MocapError naming file / frame / step on bad input."""
    paths = [str(p) for p in paths]
    if not paths:
        raise MocapError("no input files", step="import")
    names = tuple(robot_joint_names)
    joints = tuple(j for j in names if j in RETARGET_TABLE)
    recs = [load_angles(p, fmt, joints, segment_map, shoulder_frame) for p in paths]
    return preprocess_angles(recs, names, robot_times, robot_positions, cycles=cycles, **opts)


def default_reference(robot_joint_names, robot_times, robot_positions, cycles: int = SEQUENCE_CYCLES,
                      **opts) -> Reference:
    """The built-in normative human gait (``normative.py``) through the same steps 2-6."""
    names = tuple(robot_joint_names)
    joints = tuple(j for j in names if j in RETARGET_TABLE)
    rec = normative_angles(joints, n_cycles=cycles)
    return preprocess_angles([rec], names, robot_times, robot_positions, cycles=cycles, **opts)
