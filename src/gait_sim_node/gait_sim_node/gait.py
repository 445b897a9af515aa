"""Gait trajectories: the ``Gait`` container, the central pattern generator (CPG) that produces the
robot's initial stable gait, and the loader for the real HOAP-2's CSV motion files.

Conventions: angles in radians, times in seconds, lengths in metres. Joint names are the Webots
HOAP-2 names (``gait_sim_node.model.ALL_JOINTS``); positive directions as in HOAP2_SPEC.md §2.
"""
from __future__ import annotations

import csv
import dataclasses
import math
import pathlib
from dataclasses import dataclass
from typing import Optional, Sequence

import numpy as np

from .method import CONTROL_RATE_HZ, SEQUENCE_CYCLES
from .model import ALL_JOINTS, WALKING_JOINTS

#: Leg segment lengths of the HOAP-2 [m]: hip centre -> knee, knee -> ankle (HOAP2_SPEC.md §2).
THIGH = 0.100
SHANK = 0.100
#: Half the distance between the hip centres [m].
HIP_HALF_WIDTH = 0.039


@dataclass
class Gait:
    """A joint-angle trajectory sampled at a fixed control rate.

    joint_names: J names (subset of ``ALL_JOINTS``; usually the 21 ``WALKING_JOINTS``).
    times: (T,) seconds, starting at 0, uniform spacing 1/control_rate.
    positions: (T, J) joint angles in radians; T = n_cycles * samples_per_cycle.
    cycle_period: seconds per gait cycle (one double step).
    n_cycles: number of gait cycles in the trajectory.
    standing: optional (J,) standing pose the trial blends from/to (radians). If None, the mean
        pose over the trajectory is used (our choice: the cycle-average posture is the natural
        "standing still" version of a periodic walk).
    source: free text describing where the gait came from.
    """

    joint_names: tuple[str, ...]
    times: np.ndarray
    positions: np.ndarray
    cycle_period: float
    n_cycles: int
    standing: Optional[np.ndarray] = None
    source: str = ""

    def __post_init__(self) -> None:
        self.joint_names = tuple(self.joint_names)
        self.times = np.asarray(self.times, dtype=float)
        self.positions = np.asarray(self.positions, dtype=float)
        if self.standing is not None:
            self.standing = np.asarray(self.standing, dtype=float)

    @property
    def dt(self) -> float:
        """Sample spacing [s]."""
        return float(self.times[1] - self.times[0]) if len(self.times) > 1 else float("nan")

    @property
    def control_rate(self) -> float:
        """Samples per second [Hz]."""
        return 1.0 / self.dt

    @property
    def samples_per_cycle(self) -> int:
        """Samples in one gait cycle (T / n_cycles when the gait is well formed)."""
        return int(round(self.cycle_period / self.dt))

    def standing_pose(self) -> np.ndarray:
        """(J,) standing pose [rad]: ``standing`` if given, else the mean pose of the trajectory."""
        if self.standing is not None:
            return self.standing.copy()
        return self.positions.mean(axis=0)

    def index(self, name: str) -> int:
        """Column of joint ``name`` in ``positions``."""
        return self.joint_names.index(name)

    def column(self, name: str) -> np.ndarray:
        """(T,) trajectory of joint ``name`` [rad]."""
        return self.positions[:, self.index(name)]

    def repeat(self, n_cycles: int) -> "Gait":
        """The same periodic gait with ``n_cycles`` cycles (cycles taken in order, wrapping around)."""
        spc = self.samples_per_cycle
        idx = np.arange(n_cycles * spc) % (self.n_cycles * spc)
        return dataclasses.replace(self, times=np.arange(len(idx)) * self.dt,
                                   positions=self.positions[idx].copy(), n_cycles=int(n_cycles))

    def with_joints(self, names: Sequence[str], fill: Optional[dict] = None) -> "Gait":
        """This gait re-ordered/extended to joint ``names``; missing joints are held at ``fill[name]``
        (default 0 rad)."""
        fill = fill or {}
        pos = np.empty((len(self.times), len(names)))
        stand = np.empty(len(names))
        mine = self.standing_pose()
        for k, n in enumerate(names):
            if n in self.joint_names:
                pos[:, k] = self.column(n)
                stand[k] = mine[self.index(n)]
            else:
                pos[:, k] = stand[k] = float(fill.get(n, 0.0))
        return dataclasses.replace(self, joint_names=tuple(names), positions=pos, standing=stand)


# ----------------------------------------------------------------------------------------------
# Leg inverse kinematics
# ----------------------------------------------------------------------------------------------

def leg_ik(px: np.ndarray, py: np.ndarray, pz: np.ndarray,
           thigh: float = THIGH, shank: float = SHANK) -> tuple[np.ndarray, ...]:
    """Analytic inverse kinematics of a HOAP-2 leg with the sole kept parallel to the pelvis.

    Inputs (N,) arrays: ankle position relative to the hip centre in the pelvis frame [m]
    (x forward, y left, z up; pz < 0). Chain (HOAP2_SPEC.md §2): hip pitch (y axis) -> hip roll
    (x axis) -> knee (y axis) -> ankle pitch (y) -> ankle roll (x), hip yaw = 0.
    Returns (hip_pitch, hip_roll, knee, ankle_pitch, ankle_roll), each (N,) [rad], in the joint
    sign conventions of the spec (knee + = flexion; hip pitch - = thigh forward).
    The ankle angles make the sole normal exactly vertical (two equations, two unknowns).
    """
    px, py, pz = (np.asarray(a, dtype=float) for a in (px, py, pz))
    d2 = px * px + py * py + pz * pz
    cos_k = np.clip((d2 - thigh ** 2 - shank ** 2) / (2 * thigh * shank), -1.0, 1.0)
    knee = np.arccos(cos_k)                       # >= 0: flexion
    # Leg-plane vector w = thigh + R_y(knee) shank = (wx, 0, wz)
    wx = -shank * np.sin(knee)
    wz = -thigh - shank * np.cos(knee)
    # Roll acts after pitch (pitch is the outer joint) and does not change the y-component under
    # the pitch rotation: p_y = -wz sin(roll).
    roll = np.arcsin(np.clip(py / -wz, -1.0, 1.0))
    qx, qz = wx, wz * np.cos(roll)
    pitch = np.arctan2(px, pz) - np.arctan2(qx, qz)
    pitch = (pitch + np.pi) % (2 * np.pi) - np.pi
    # Flat sole: n = R_x(-roll) R_y(-pitch) e_z must equal R_y(knee + ap) R_x(ar) e_z.
    nx = -np.sin(pitch)
    ny = np.cos(pitch) * np.sin(roll)
    nz = np.cos(pitch) * np.cos(roll)
    ankle_roll = -np.arcsin(np.clip(ny, -1.0, 1.0))
    ankle_pitch = np.arctan2(nx, nz) - knee
    return pitch, roll, knee, ankle_pitch, ankle_roll


# ----------------------------------------------------------------------------------------------
# Central pattern generator
# ----------------------------------------------------------------------------------------------

@dataclass
class CPGParams:
    """Parameters of the central pattern generator (our design, in the spirit of the phase-coupled
    oscillator walks used on small humanoids): one phase oscillator phi = 2*pi*t/cycle_period
    drives, in Cartesian space relative to the pelvis, (i) a lateral pelvis sway, (ii) alternating
    foot lift and forward swing, (iii) a constant-speed stance push; leg IK turns these into joint
    angles. Left foot swings in phi in [pi, 2pi], right foot in [0, pi]; the pelvis sways over the
    stance foot (toward +y while the right foot swings).

    The defaults give the gait the method starts from: a strong lateral torso swing and strongly
    bent knees, slow enough to be quasi-statically stable.
    """

    cycle_period: float = 1.2        #: s per gait cycle (double step)
    step_length: float = 0.03        #: m, foot travel relative to the pelvis per step
    hip_height: float = 0.165        #: m, hip-centre to ankle-axis height in stance (sets knee bend)
    lateral_sway: float = 0.020      #: m, amplitude of the pelvis' lateral sway over the feet
    sway_shape: float = 1.0          #: exponent p of sign(s)|s|^p, s = sin(phi); p < 1 dwells over the stance foot
    sway_lead: float = 0.0           #: rad, phase lead of the sway w.r.t. the foot-lift pattern
    step_height: float = 0.020       #: m, foot lift at mid-swing
    double_support: float = 0.20     #: fraction of each half cycle with both feet down (at each end of a swing)
    foot_x: float = -0.010           #: m, nominal ankle x relative to the hip (negative: feet behind hips, puts the backpack-shifted CoM over the sole centre: ~50 % front load while walking)
    foot_spread: float = 0.0         #: m, extra lateral distance of each foot beyond the hip width
    waist_pitch: float = 0.0         #: rad, body_joint_1 (+ = trunk forward)
    shoulder_pitch: float = math.radians(90.0)   #: rad, arms hanging down (as in the real walk)
    shoulder_roll: float = math.radians(10.0)    #: rad, arms slightly out (left +, right -)
    elbow: float = math.radians(-25.0)           #: rad, elbows slightly flexed
    arm_swing: float = math.radians(6.0)         #: rad, shoulder-pitch swing amplitude, opposite to the legs


def _swing_profile(phi: np.ndarray, start: float, end: float) -> tuple[np.ndarray, np.ndarray]:
    """For a swing window [start, end] of the phase (rad, wrapped to 2pi): progress psi in [0,1]
    (NaN outside the window) and stance progress sigma in [0,1) (NaN inside)."""
    two_pi = 2 * np.pi
    rel = (phi - start) % two_pi
    swing_len = end - start
    psi = np.where(rel <= swing_len, rel / swing_len, np.nan)
    sigma = np.where(rel > swing_len, (rel - swing_len) / (two_pi - swing_len), np.nan)
    return psi, sigma


def cpg_feet(params: CPGParams, phi: np.ndarray, amplitude: np.ndarray | float = 1.0):
    """Ankle positions relative to the hip centres, pelvis frame [m], for phases ``phi`` (N,).

    Returns dict side -> (px, py, pz), each (N,). ``amplitude`` (scalar or (N,)) in [0, 1] scales
    sway, step length and lift (0 = standing).
    """
    p = params
    a = np.broadcast_to(np.asarray(amplitude, dtype=float), phi.shape)
    s = np.sin(phi + p.sway_lead)
    sway = p.lateral_sway * np.sign(s) * np.abs(s) ** p.sway_shape * a   # pelvis y over the feet
    ds = p.double_support * np.pi
    out = {}
    # (y relative to each hip centre: feet straight under the hips plus the optional spread)
    for side, start, y0 in (("r", ds, -p.foot_spread), ("l", np.pi + ds, p.foot_spread)):
        psi, sigma = _swing_profile(phi, start, start + np.pi - 2 * ds)
        in_swing = ~np.isnan(psi)
        psi0 = np.nan_to_num(psi)
        sig0 = np.nan_to_num(sigma)
        half = 0.5 * p.step_length * a
        # swing: -S/2 -> +S/2 with zero velocity at both ends; stance: +S/2 -> -S/2 linearly.
        x_sw = -half + 2 * half * (psi0 - np.sin(2 * np.pi * psi0) / (2 * np.pi))
        x_st = half - 2 * half * sig0
        x = np.where(in_swing, x_sw, x_st) + p.foot_x
        lift = np.where(in_swing, p.step_height * a * 0.5 * (1 - np.cos(2 * np.pi * psi0)), 0.0)
        z = -p.hip_height + lift
        y = y0 - sway
        out[side] = (x, y, z)
    return out


def cpg_positions(params: CPGParams, phi: np.ndarray, amplitude: np.ndarray | float = 1.0
                  ) -> np.ndarray:
    """Joint angles (N, 21) in ``WALKING_JOINTS`` order for phases ``phi`` (N,) [rad]."""
    p = params
    feet = cpg_feet(p, phi, amplitude)
    a = np.broadcast_to(np.asarray(amplitude, dtype=float), phi.shape)
    q = np.zeros((len(phi), len(WALKING_JOINTS)))
    col = {n: i for i, n in enumerate(WALKING_JOINTS)}
    q[:, col["body_joint_1"]] = p.waist_pitch
    for side in ("l", "r"):
        hp, hr, kn, ap, ar = leg_ik(*feet[side])
        q[:, col[f"{side}leg_joint_1"]] = 0.0
        q[:, col[f"{side}leg_joint_3"]] = hp
        q[:, col[f"{side}leg_joint_2"]] = hr
        q[:, col[f"{side}leg_joint_4"]] = kn
        q[:, col[f"{side}leg_joint_5"]] = ap
        q[:, col[f"{side}leg_joint_6"]] = ar
    swing = p.arm_swing * a * np.sin(phi)
    q[:, col["larm_joint_1"]] = p.shoulder_pitch - swing   # left arm back while the left leg swings forward
    q[:, col["rarm_joint_1"]] = p.shoulder_pitch + swing
    q[:, col["larm_joint_2"]] = p.shoulder_roll
    q[:, col["rarm_joint_2"]] = -p.shoulder_roll
    q[:, col["larm_joint_3"]] = 0.0
    q[:, col["rarm_joint_3"]] = 0.0
    q[:, col["larm_joint_4"]] = p.elbow
    q[:, col["rarm_joint_4"]] = p.elbow
    return q


def cpg_standing(params: CPGParams = CPGParams()) -> np.ndarray:
    """(21,) standing pose of the CPG (zero amplitude) in ``WALKING_JOINTS`` order [rad]."""
    return cpg_positions(params, np.zeros(1), 0.0)[0]


def cpg_gait(params: CPGParams = CPGParams(), n_cycles: int = SEQUENCE_CYCLES,
             control_rate: float = CONTROL_RATE_HZ) -> Gait:
    """The CPG walk: ``n_cycles`` full-amplitude cycles sampled at ``control_rate`` [Hz].

    Returns a ``Gait`` over the 21 ``WALKING_JOINTS`` with T = n_cycles * round(cycle_period *
    control_rate) samples (the cycle period is rounded to a whole number of samples), starting at
    phase 0 (pelvis centred, moving toward the left foot), with ``standing`` = the zero-amplitude pose.
    """
    spc = int(round(params.cycle_period * control_rate))
    period = spc / control_rate
    t = np.arange(n_cycles * spc) / control_rate
    phi = 2 * np.pi * t / period
    q = cpg_positions(params, phi, 1.0)
    return Gait(joint_names=WALKING_JOINTS, times=t, positions=q, cycle_period=period,
                n_cycles=int(n_cycles), standing=cpg_standing(params),
                source=f"cpg {dataclasses.asdict(params)}")


#: First header field of a trajectory CSV (``write_trajectory_csv`` / ``read_trajectory_csv``).
CSV_TIME_FIELD = "time_s"


def write_trajectory_csv(path: str | pathlib.Path, joint_names: Sequence[str], times: np.ndarray,
                         positions: np.ndarray) -> None:
    """Write a trajectory as CSV: header ``time_s,<joint names>``, one row per sample; times (T,) in
    seconds, positions (T, J) in radians. The format of the ``preprocess`` CLI's output."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    table = np.column_stack([np.asarray(times, float), np.asarray(positions, float)])
    np.savetxt(path, table, delimiter=",", fmt="%.9g", header=CSV_TIME_FIELD + "," + ",".join(joint_names), comments="")


def is_trajectory_csv(path) -> bool:
    """True if the file's first header field is ``time_s`` (a gait CSV); a HOAP-2 motion file
    starts with its numeric sampling period instead."""
    with open(path, "r", newline="", encoding="utf-8-sig") as fh:
        first = fh.readline()
    return first.split(",", 1)[0].strip() == CSV_TIME_FIELD


def read_trajectory_csv(path: str | pathlib.Path) -> tuple[list[str], np.ndarray]:
    """(joint names (J,), table (T, 1 + J) float: time [s], angles [rad]) of a gait CSV, the format
    ``write_trajectory_csv`` writes.

    Raises ValueError naming the file, line and problem: header not ``time_s,...``, no / empty /
    unknown / duplicate joint names, ragged rows, non-numeric or non-finite values, < 2 rows."""
    path = pathlib.Path(path)
    with open(path, "r", newline="", encoding="utf-8-sig") as fh:
        # blank lines (e.g. a trailing newline pair) are not samples
        rows = [(n, r) for n, r in enumerate(csv.reader(fh), 1) if any(f.strip() for f in r)]
    if not rows or rows[0][1][0].strip() != CSV_TIME_FIELD:
        raise ValueError(f"{path}: not a gait CSV: the header must start with '{CSV_TIME_FIELD},'")
    header = [h.strip() for h in rows[0][1]]
    names = header[1:]
    if not names:
        raise ValueError(f"{path}: the header has no joint columns after '{CSV_TIME_FIELD}'")
    if "" in names:
        raise ValueError(f"{path}: empty joint name in header column {names.index('') + 2}")
    unknown = [n for n in names if n not in ALL_JOINTS]
    if unknown:
        raise ValueError(f"{path}: unknown joint name(s) in header: {', '.join(unknown)} "
                         f"(expected HOAP-2 names such as lleg_joint_4)")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"{path}: duplicate joint name(s) in header: {', '.join(dup)}")
    table = np.empty((len(rows) - 1, len(header)))
    for i, (lineno, row) in enumerate(rows[1:]):
        if len(row) != len(header):
            raise ValueError(f"{path}:{lineno}: ragged row: {len(row)} fields, the header has {len(header)}")
        for j, text in enumerate(row):
            try:
                table[i, j] = float(text)
            except ValueError:
                raise ValueError(f"{path}:{lineno}: {header[j]} is not a number: {text.strip()!r}") from None
        bad = ~np.isfinite(table[i])
        if bad.any():
            cols = ", ".join(header[j] for j in np.nonzero(bad)[0])
            raise ValueError(f"{path}:{lineno}: NaN/inf in {cols}")
    if len(table) < 2:
        raise ValueError(f"{path}: {len(table)} data row(s); a gait CSV needs at least 2")
    return names, table


# ----------------------------------------------------------------------------------------------
# HOAP-2 CSV motion files
# ----------------------------------------------------------------------------------------------

#: (joint, CSV field number (1-based), pulse per degree) from HOAP2_SPEC.md §5.
MOTION_FILE_COLUMNS: tuple[tuple[str, int, int], ...] = (
    ("body_joint_1", 23, 209),
    ("lleg_joint_1", 13, 209), ("lleg_joint_3", 15, 209), ("lleg_joint_2", 14, 209),
    ("lleg_joint_4", 16, -209), ("lleg_joint_5", 17, -209), ("lleg_joint_6", 18, -209),
    ("rleg_joint_1", 3, 209), ("rleg_joint_3", 5, -209), ("rleg_joint_2", 4, 209),
    ("rleg_joint_4", 6, 209), ("rleg_joint_5", 7, 209), ("rleg_joint_6", 8, -209),
    ("larm_joint_1", 19, -209), ("larm_joint_2", 20, 209), ("larm_joint_3", 21, -209),
    ("larm_joint_4", 22, 209),
    ("rarm_joint_1", 9, 209), ("rarm_joint_2", 10, 209), ("rarm_joint_3", 11, -209),
    ("rarm_joint_4", 12, -209),
)


def read_motion_file(path: str | pathlib.Path) -> tuple[np.ndarray, np.ndarray]:
    """Read a HOAP-2 CSV motion file (HOAP2_SPEC.md §5, hoap2/README.md).

    Each line: field 1 = sampling period [ms], field 2 ignored, fields 3..23 = 21 integer joint
    values (pulses), trailing fields ignored. angle [rad] = value * (pi/180) / pulse.
    Returns (times (N,) [s], positions (N, 21) [rad] in ``WALKING_JOINTS`` order).
    """
    rows = []
    periods = []
    with open(path, "r", newline="") as fh:
        for lineno, line in enumerate(fh, 1):
            line = line.strip()
            if not line:
                continue
            fields = line.split(",")
            if len(fields) < 23:
                raise ValueError(f"{path}:{lineno}: expected at least 23 fields, got {len(fields)}")
            try:
                periods.append(float(fields[0]))
                rows.append([int(fields[c - 1]) for _, c, _ in MOTION_FILE_COLUMNS])
            except ValueError as exc:
                raise ValueError(f"{path}:{lineno}: {exc}") from None
    if not rows:
        raise ValueError(f"{path}: no samples")
    raw = np.asarray(rows, dtype=float)
    pulse = np.asarray([p for _, _, p in MOTION_FILE_COLUMNS], dtype=float)
    positions = raw * (np.pi / 180.0) / pulse
    dt = np.asarray(periods) * 1e-3
    times = np.concatenate([[0.0], np.cumsum(dt[:-1])])
    order = [n for n, _, _ in MOTION_FILE_COLUMNS]
    idx = [order.index(n) for n in WALKING_JOINTS]
    return times, positions[:, idx]


def estimate_cycle_period(times: np.ndarray, signal: np.ndarray,
                          min_period: float = 0.5, max_period: float = 5.0) -> float:
    """Gait-cycle period [s] of a (N,) signal sampled at uniform ``times`` (N,): the lag of the
    highest autocorrelation peak within [min_period, max_period]."""
    dt = float(times[1] - times[0])
    x = signal - signal.mean()
    n = len(x)
    f = np.fft.rfft(x, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    ac /= np.arange(n, 0, -1)        # unbiased: longer lags average fewer products
    lo = max(1, int(min_period / dt))
    hi = min(n - 1, int(max_period / dt))
    if hi <= lo:
        raise ValueError("signal too short to estimate a gait cycle")
    k = lo + int(np.argmax(ac[lo:hi]))
    # parabolic refinement of the peak
    if 0 < k < n - 1:
        y0, y1, y2 = ac[k - 1], ac[k], ac[k + 1]
        den = y0 - 2 * y1 + y2
        if den != 0:
            return (k + 0.5 * (y0 - y2) / den) * dt
    return k * dt


def load_motion_file(path: str | pathlib.Path, control_rate: float = CONTROL_RATE_HZ,
                     cycle_period: Optional[float] = None, n_cycles: Optional[int] = None,
                     start: float = 0.0, playback_speed: float = 1.0) -> Gait:
    """Load a HOAP-2 CSV motion file as a ``Gait`` over the 21 walking joints.

    The file's own sampling (field 1, ms; 1 kHz for the Webots walk) is linearly resampled to
    ``control_rate`` [Hz] (the Webots controller instead takes every k-th line; linear
    interpolation is equivalent at these rates and also handles non-integer ratios).
    ``cycle_period`` [s] defaults to the autocorrelation period of the hip-roll joints (the lateral
    sway, the most regular signal of a walk); it is rounded to a whole number of control samples.
    ``n_cycles`` defaults to as many whole cycles as the file holds after ``start`` [s].
    ``playback_speed`` < 1 plays the motion slower (times stretched by 1/playback_speed).
    ``standing`` is set to the first sample (the file's initial crouched stance).
    """
    t_file, q_file = read_motion_file(path)
    if playback_speed <= 0:
        raise ValueError("playback_speed must be positive")
    t_file = t_file / playback_speed
    # resample the whole file uniformly first (period estimation needs uniform samples)
    dt = 1.0 / control_rate
    t_u = np.arange(0.0, t_file[-1] + 1e-9, dt)
    q_u = np.stack([np.interp(t_u, t_file, q_file[:, j]) for j in range(q_file.shape[1])], axis=1)
    if cycle_period is None:
        roll = [WALKING_JOINTS.index("lleg_joint_2"), WALKING_JOINTS.index("rleg_joint_2")]
        cycle_period = estimate_cycle_period(t_u, q_u[:, roll].mean(axis=1))
    spc = int(round(cycle_period * control_rate))
    k0 = int(round(start * control_rate))
    available = (len(t_u) - k0) // spc
    if n_cycles is None:
        n_cycles = available
    if n_cycles < 1 or n_cycles > available:
        raise ValueError(f"{path}: {n_cycles} cycles of {spc / control_rate:.3f} s requested after "
                         f"t={start} s but the file holds {available}")
    q = q_u[k0:k0 + n_cycles * spc]
    return Gait(joint_names=WALKING_JOINTS, times=np.arange(len(q)) * dt, positions=q,
                cycle_period=spc / control_rate, n_cycles=int(n_cycles), standing=q_u[0].copy(),
                source=f"motion file {pathlib.Path(path).name} (speed x{playback_speed})")
