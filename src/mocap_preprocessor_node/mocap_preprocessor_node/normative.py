"""Default human reference from published normative gait kinematics (no data file needed).

Sources (mean curves of healthy adults at self-selected speed, one gait cycle from ipsilateral
initial contact = 0 % to the next = 100 %):

* Sagittal hip, knee, ankle: D. A. Winter, *Biomechanics and Motor Control of Human Movement*,
  4th ed., Wiley 2009, Appendix A (normal-cadence walking) and Ch. 1 figures; the event values
  agree with J. Perry & J. M. Burnfield, *Gait Analysis: Normal and Pathological Function*,
  2nd ed., SLACK 2010, Ch. 4-6 (hip ~+30° flexion at contact, peak extension ~−10° to −15°
  in terminal stance, peak ~+30-35° in mid swing; knee ~5° at contact, ~15-20° loading
  response wave, ~60° swing peak at ~73 %; ankle ~−5° plantar flexion in loading, ~+10°
  dorsiflexion in terminal stance, ~−20° plantar flexion just after toe-off at ~62 %).
* Frontal / transverse hip and ankle: M. P. Kadaba, H. K. Ramakrishnan, M. E. Wootten,
  "Measurement of lower extremity kinematics during level walking", J. Orthop. Res. 8(3),
  383-392, 1990 (hip adduction ~+5-8° in stance, abduction ~−5° in swing; hip rotation and
  foot inversion/eversion within a few degrees).
* Arms: M. P. Murray, S. B. Sepic, E. J. Barnard, "Patterns of sagittal rotation of the upper
  limbs in walking", Phys. Ther. 47(4), 272-284, 1967 (shoulder swings from ~−15° extension at
  ipsilateral heel strike to ~+10° flexion half a cycle later; the elbow flexes more when the
  arm is forward).
* Trunk forward lean over the pelvis: a few degrees, oscillating twice per cycle (Winter 2009).

How the coefficients were obtained (honest account): the key points below are the event
values of those published mean curves, written down from the sources' descriptions and
figures at the listed gait-cycle percentages -- they were *not* digitised point by point from
the tables. In code, a periodic cubic spline is passed through each set of key points and
its first ``N_HARMONICS`` Fourier harmonics are kept (``fourier_coefficients``); the reference
is the resulting short Fourier series, so it is smooth and exactly periodic. Amplitudes are
therefore good to a few degrees, timing to a few percent of the cycle -- enough for a
reference the optimiser moves *toward* by a fraction α, not a clinical norm.

Angles below are clinical conventions in degrees (flexion, adduction, internal rotation,
dorsiflexion, inversion positive) for the LEFT side; ``normative_angles`` converts them to the
HOAP-2's conventions (HOAP2_SPEC.md §2) and makes the right side the mirror of the left half a
cycle later.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline

from gait_sim_node.method import CONTROL_RATE_HZ, SEQUENCE_CYCLES

from .retarget import DEFAULT_ROBOT_JOINTS, RETARGET_TABLE, HumanAngles

N_HARMONICS = 6
#: Duration of one normative gait cycle (s): ~1.1 s at ~108 steps/min (Winter 2009).
CYCLE_S = 1.1

#: quantity -> list of (percent of gait cycle, degrees, clinical sign convention)
KEYPOINTS = {
    "hip_flexion": [(0, 28), (12, 26), (30, 10), (50, -10), (60, -4), (72, 16), (87, 32), (100, 28)],
    "knee_flexion": [(0, 5), (15, 19), (38, 5), (50, 10), (62, 40), (73, 60), (86, 35), (97, 3), (100, 5)],
    "ankle_dorsiflexion": [(0, 0), (7, -5), (30, 6), (46, 10), (55, 2), (62, -18), (72, -8), (85, 0), (100, 0)],
    "hip_adduction": [(0, 1), (16, 7), (40, 4), (55, 0), (68, -6), (85, -3), (100, 1)],
    "hip_internal_rotation": [(0, 3), (20, 4), (50, 0), (70, -6), (88, 0), (100, 3)],
    "ankle_inversion": [(0, 2), (12, -4), (40, -2), (62, 5), (80, 2), (100, 2)],
    "trunk_flexion": [(0, 4), (25, 2), (50, 4), (75, 2), (100, 4)],
    "shoulder_flexion": [(0, -15), (25, -3), (50, 10), (75, -3), (100, -15)],
    "shoulder_abduction": [(0, 8), (25, 7), (50, 8), (75, 7), (100, 8)],
    "elbow_flexion": [(0, 15), (25, 24), (50, 35), (75, 24), (100, 15)],
    "humeral_rotation": [(0, 0), (100, 0)],
}

#: robot quantity -> (normative curve, sign for the LEFT joint, offset in degrees)
#: robot signs (HOAP2_SPEC.md §2): hip pitch − = flexion; knee + = flexion; ankle pitch + =
#: toes down (= −dorsiflexion); left hip roll + = abduction (= −adduction); left hip yaw + =
#: toes out (= −internal rotation); ankle roll about +x, left inversion lifts the medial (−y)
#: edge = negative; shoulder pitch = 90° − flexion (90° = hanging); left shoulder roll + =
#: abduction; elbow − = flexion; waist + = trunk forward.
_TO_ROBOT = {
    "hip_pitch": ("hip_flexion", -1.0, 0.0),
    "knee": ("knee_flexion", 1.0, 0.0),
    "ankle_pitch": ("ankle_dorsiflexion", -1.0, 0.0),
    "hip_roll": ("hip_adduction", -1.0, 0.0),
    "hip_yaw": ("hip_internal_rotation", -1.0, 0.0),
    "ankle_roll": ("ankle_inversion", -1.0, 0.0),
    "waist_pitch": ("trunk_flexion", 1.0, 0.0),
    "shoulder_pitch": ("shoulder_flexion", -1.0, 90.0),
    "shoulder_roll": ("shoulder_abduction", 1.0, 0.0),
    "humeral_yaw": ("humeral_rotation", 1.0, 0.0),
    "elbow": ("elbow_flexion", -1.0, 0.0),
}


def fourier_coefficients(keypoints, n_harmonics: int = N_HARMONICS) -> np.ndarray:
    """Complex Fourier coefficients c_0..c_H (H+1,) in degrees of a periodic curve through
    ``keypoints`` [(percent, deg), ...] (first and last percent 0 and 100 with equal values):
    periodic cubic spline, sampled at 400 points, rfft, first H harmonics kept."""
    pct = np.array([p for p, _ in keypoints], float)
    val = np.array([v for _, v in keypoints], float)
    if len(pct) < 3:
        return np.array([val.mean()] + [0j] * n_harmonics)
    spline = CubicSpline(pct / 100.0, val, bc_type="periodic")
    n = 400
    F = np.fft.rfft(spline(np.arange(n) / n)) / n
    return F[:n_harmonics + 1]


def evaluate_fourier(coeffs: np.ndarray, phase: np.ndarray) -> np.ndarray:
    """Real curve value at ``phase`` (cycles, any shape) from rfft-style coefficients (H+1,)."""
    phase = np.asarray(phase, float)
    out = np.full(phase.shape, coeffs[0].real)
    for h in range(1, len(coeffs)):
        out += 2.0 * np.real(coeffs[h] * np.exp(2j * np.pi * h * phase))
    return out


NORMATIVE_COEFFS = {name: fourier_coefficients(kp) for name, kp in KEYPOINTS.items()}


def normative_angles(joint_names=DEFAULT_ROBOT_JOINTS, n_cycles: int = SEQUENCE_CYCLES, rate: float = CONTROL_RATE_HZ,
                     cycle_s: float = CYCLE_S, start_phase: float = 0.5) -> HumanAngles:
    """A synthetic 'recording' of the normative gait in HOAP-2 joint angles.

    Returns HumanAngles with (n_cycles + 1) cycles plus the remainder of the cycle the
    recording starts in (``start_phase``, fraction of the left cycle at t = 0), sampled at
    ``rate`` Hz; angles (T, J) rad. The right side is the mirrored left side half a cycle
    later. It is fed to the same pipeline as a real recording.
    """
    total = (n_cycles + 1.0 + (1.0 - start_phase)) * cycle_s
    t = np.arange(int(round(total * rate))) / rate
    phase_l = start_phase + t / cycle_s
    cols = []
    for j in joint_names:
        kind, side, axis = RETARGET_TABLE[j]
        curve, sign, offset = _TO_ROBOT[kind]
        ph = phase_l if side in (None, "l") else phase_l - 0.5
        mirror = 1.0 if (side in (None, "l") or axis == "y") else -1.0
        deg = offset + sign * mirror * evaluate_fourier(NORMATIVE_COEFFS[curve], ph)
        cols.append(np.radians(deg))
    return HumanAngles(tuple(joint_names), t, np.column_stack(cols), "<default reference>", rate, 0)
