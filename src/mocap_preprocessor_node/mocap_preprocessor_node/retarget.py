"""Retargeting: human segment orientations -> HOAP-2 joint angles (radians, HOAP-2 signs).

How the neutral pose is handled (our choice, METHOD.md leaves it open)
---------------------------------------------------------------------
Every importer delivers global segment rotations G_s(t) and the same for a reference pose
G0_s (BVH: the rest pose, all channels zero -- for CMU files that is a pose with the legs 20°
spread and arms sideways; MVNX: the file's T-pose frame). From the reference pose we build,
for each segment, an *anatomical* frame A0_s with the HOAP-2 axis convention (x forward,
y left, z up, ``HOAP2_SPEC.md`` §1):

* heading frame H0: up = pelvis -> neck/head, left = right hip -> left hip, forward = left × up;
* pelvis, chest and neck: A0 = H0 (the reference pose is taken to have an upright trunk);
* thigh, then shank: the parent's neutral frame rotated by the smallest rotation that lays its
  −z axis along the bone (hip -> knee, knee -> ankle) of the reference pose. This removes
  rest-pose offsets such as spread legs (CMU rest pose: 20° abducted; A-poses): a straight
  vertical leg is neutral, whatever pose the file calls "rest";
* foot: the shank's neutral frame, i.e. the reference pose's ankle is neutral (a foot's roll
  about its own long axis cannot be seen in bone geometry; CMU's rest feet are flat only
  relative to the spread shank).

The anatomical frame moves rigidly with its segment: A_s(t) = G_s(t) · G0_s⁻¹ · A0_s. A joint
rotation is the child's frame seen from the parent, J = A_parent⁻¹ · A_child, i.e. identity
in neutral standing, which therefore maps to the robot's zero pose. Because every HOAP-2 axis
is expressed in the same x-forward/y-left/z-up frame, the robot's joint angles are the Euler
angles of J in the robot's kinematic order with the robot's axes:

* hip (lleg/rleg_joint_1, _3, _2 = yaw z, pitch y, roll x): J = Rz(yaw) Ry(pitch) Rx(roll);
  about +y a positive angle swings the foot backwards, so pitch − = flexion as on the robot;
* knee (_4): pitch of thigh->shank (+ = flexion); ankle (_5, _6): J = Ry(pitch) Rx(roll),
  + pitch = toes down;
* waist (body_joint_1, axis (0, −1, 0), pelvis child of chest): −pitch of chest->pelvis,
  + = trunk bends forward. Torso yaw and roll are ignored (METHOD.md §1).
* shoulders and elbows (joints the human does not have as such): approximated from the upper
  arm and forearm directions expressed in the *neck* frame (METHOD.md: "shoulder from the
  upper-arm and neck orientations"). The robot arm is Ry(pitch) Rz(roll) Rx(yaw) Ry(elbow)
  with the arm along +x at zero, so an upper-arm direction u gives pitch = atan2(−u_z, u_x)
  (+90° = hanging), roll = asin(u_y) (+ = out to the left, negative on the right as on the
  robot); the forearm direction f, seen after pitch and roll, gives elbow = −angle(u, f)
  (− = flexion) and the humeral yaw = atan2(−f_y, f_z); the yaw is undefined for a straight
  elbow, so frames with less than 15° elbow flexion take it by interpolation from the others.
Human joints the robot lacks (toes, fingers, head, spine twist, clavicles) are ignored.
"""
from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from gait_sim_node.joints import WALKING_JOINTS

from .errors import MocapError
from .motion import Motion
from .options import DEFAULT_SHOULDER_FRAME

#: The HOAP-2's 21 walking joints in the Webots controller enum order (HOAP2_SPEC.md §5), from
#: ``gait_sim_node.joints``. Only a default: the run-time list comes from the /robot_gait message.
DEFAULT_ROBOT_JOINTS = WALKING_JOINTS

#: Retargeting table: robot joint -> (quantity, side, hinge axis of the robot joint).
#: The axis letter decides the mirror sign used by the symmetry step (x/z axes flip sign
#: between left and right in a sagittal-plane mirror, y axes do not).
RETARGET_TABLE = {
    "body_joint_1": ("waist_pitch", None, "y"),
    **{f"{s}leg_joint_1": ("hip_yaw", s, "z") for s in "lr"},
    **{f"{s}leg_joint_3": ("hip_pitch", s, "y") for s in "lr"},
    **{f"{s}leg_joint_2": ("hip_roll", s, "x") for s in "lr"},
    **{f"{s}leg_joint_4": ("knee", s, "y") for s in "lr"},
    **{f"{s}leg_joint_5": ("ankle_pitch", s, "y") for s in "lr"},
    **{f"{s}leg_joint_6": ("ankle_roll", s, "x") for s in "lr"},
    **{f"{s}arm_joint_1": ("shoulder_pitch", s, "y") for s in "lr"},
    **{f"{s}arm_joint_2": ("shoulder_roll", s, "z") for s in "lr"},
    **{f"{s}arm_joint_3": ("humeral_yaw", s, "x") for s in "lr"},
    **{f"{s}arm_joint_4": ("elbow", s, "y") for s in "lr"},
}


def mirror_partner(joint: str) -> str | None:
    """Left/right counterpart of a robot joint name (``lleg_joint_2`` <-> ``rleg_joint_2``)."""
    m = re.match(r"^([lr])(leg|arm)_joint_(\d+)$", joint)
    if not m:
        return None
    return f"{'r' if m.group(1) == 'l' else 'l'}{m.group(2)}_joint_{m.group(3)}"


def mirror_sign(joint: str) -> float:
    """+1 for joints whose angle keeps its sign under a left/right mirror (pitch axes along y),
    −1 for roll/yaw joints (axes x or z): e.g. left hip roll + = abduction, right − = abduction."""
    entry = RETARGET_TABLE.get(joint)
    if entry is None:
        return 1.0
    return 1.0 if entry[2] == "y" else -1.0


# --- segment name resolution ------------------------------------------------------------
_ALIASES = {
    "pelvis": ["hips", "pelvis", "hip", "root"],
    "neck": ["neck", "neck1", "lowerneck", "neck01"],
    "head": ["head"],
    "thigh": ["{s}upleg", "{s}thigh", "{s}upperleg", "{s}hip", "{s}femur", "{s}uleg"],
    "shank": ["{s}leg", "{s}shin", "{s}lowerleg", "{s}knee", "{s}tibia", "{s}calf", "{s}lleg"],
    "foot": ["{s}foot", "{s}ankle"],
    "toe": ["{s}toebase", "{s}toe", "{s}toes", "{s}toe0", "{s}ball"],
    "upperarm": ["{s}arm", "{s}upperarm", "{s}uparm", "{s}humerus", "{s}shldr", "{s}uarm"],
    "forearm": ["{s}forearm", "{s}lowerarm", "{s}elbow", "{s}radius", "{s}farm"],
    "hand": ["{s}hand", "{s}wrist"],
}
_SIDE_WORDS = {"l": ["left", "l"], "r": ["right", "r"]}


def _norm(name: str) -> str:
    name = re.split(r"[:|]", name)[-1]
    return re.sub(r"[\s_\-.]", "", name).lower()


def resolve_segments(names, overrides: dict | None = None, source: str = "<memory>") -> dict:
    """Map anatomical roles to segment indices.

    names : sequence of S segment names; overrides : {role: segment name} (roles as the keys
    below) for unusual skeletons. Returns {role: index} with roles ``pelvis``, ``chest``,
    ``neck``, ``head`` and ``{l,r}_{thigh,shank,foot,toe,upperarm,forearm,hand}``
    (``toe``/``head``/``hand`` may be absent: End Sites are used instead).
    Raises MocapError (step 'retarget') when a required role has no segment.
    """
    normed = [_norm(n) for n in names]
    found: dict[str, int] = {}
    for role, pats in _ALIASES.items():
        sides = ["l", "r"] if "{s}" in pats[0] else [None]
        for side in sides:
            key = role if side is None else f"{side}_{role}"
            for pat in pats:
                cands = [pat] if side is None else [pat.format(s=w) for w in _SIDE_WORDS[side]]
                hit = next((i for c in cands for i, n in enumerate(normed) if n == c), None)
                if hit is not None:
                    found[key] = hit
                    break
    for role, seg in (overrides or {}).items():
        if seg not in names:
            raise MocapError(f"segment override {role}={seg!r} names no segment", file=source,
                             step="retarget")
        found[role] = list(names).index(seg)
    required = ["pelvis", "neck"] + [f"{s}_{r}" for s in "lr"
                                     for r in ("thigh", "shank", "foot", "upperarm", "forearm")]
    missing = [r for r in required if r not in found]
    if missing:
        raise MocapError(f"no segment found for {missing}; segments are {list(names)} "
                         "(pass segment_map overrides)", file=source, step="retarget")
    return found


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.where(n > 1e-12, n, 1.0)


def _min_rotation(a: np.ndarray, b: np.ndarray) -> Rotation:
    """Smallest rotation taking unit vector a (3,) to unit vector b (3,)."""
    axis = np.cross(a, b)
    s, c = np.linalg.norm(axis), float(np.dot(a, b))
    if s < 1e-12:
        return Rotation.identity()
    return Rotation.from_rotvec(axis / s * np.arctan2(s, c))


def _bone_end(motion: Motion, roles: dict, seg_role: str, child_role: str, ref: bool):
    """Positions (T, 3) or (3,) of the distal end of a segment: the child segment's origin,
    else the End Site."""
    s = roles[seg_role]
    if child_role in roles:
        c = roles[child_role]
        return motion.ref_positions[c] if ref else motion.positions[:, c]
    kids = [i for i, p in enumerate(motion.parents) if p == s]
    if kids:
        return motion.ref_positions[kids[0]] if ref else motion.positions[:, kids[0]]
    if s in motion.end_offsets:
        off = motion.end_offsets[s]
        if ref:
            return motion.ref_positions[s] + Rotation.from_quat(motion.ref_quats[s]).apply(off)
        return motion.positions[:, s] + Rotation.from_quat(motion.quats[:, s]).apply(off)
    raise MocapError(f"segment {motion.segment_names[s]!r} has no child or End Site to give "
                     "its direction", file=motion.source, step="retarget")


def heading_frame(motion: Motion, roles: dict) -> Rotation:
    """H0: the reference pose's body frame (x forward, y left, z up) as a rotation to world.

    up = pelvis -> head (or neck), left = right hip -> left hip made orthogonal to up,
    forward = left × up."""
    P0 = motion.ref_positions
    top = roles.get("head", roles["neck"])
    up = _unit(P0[top] - P0[roles["pelvis"]])
    left = P0[roles["l_thigh"]] - P0[roles["r_thigh"]]
    left = left - np.dot(left, up) * up
    if np.linalg.norm(left) < 1e-9 or np.linalg.norm(up) < 0.5:
        raise MocapError("reference pose: hips coincide or lie on the vertical; cannot find "
                         "left/right", file=motion.source, step="retarget")
    left = _unit(left)
    return Rotation.from_matrix(np.column_stack([np.cross(left, up), left, up]))


def anatomical_frames(motion: Motion, roles: dict) -> dict:
    """Anatomical frames A_s(t) (scipy Rotation of length T, anatomical -> world) per role.

    See the module docstring for the construction from the reference pose.
    """
    P0 = motion.ref_positions
    H0 = heading_frame(motion, roles)
    # Neutral frames, proximal to distal: the pelvis/trunk/neck take the heading frame, the
    # thigh and shank are laid along their bones, the foot keeps the rest-pose ankle (its roll
    # about its own long axis is not visible in bone geometry, so the rest ankle is neutral).
    A0 = {r: H0 for r in roles}
    for s in "lr":
        prev = H0
        for seg, child in (("thigh", "shank"), ("shank", "foot")):
            role = f"{s}_{seg}"
            bone = _unit(_bone_end(motion, roles, role, f"{s}_{child}", ref=True) - P0[roles[role]])
            prev = _min_rotation(prev.apply([0.0, 0.0, -1.0]), bone) * prev
            A0[role] = prev
        A0[f"{s}_foot"] = prev
    frames = {}
    for role, s in roles.items():
        if role.endswith(("toe", "hand", "head")):
            continue
        C = Rotation.from_quat(motion.ref_quats[s]).inv() * A0[role]
        frames[role] = Rotation.from_quat(motion.quats[:, s]) * C
    return frames


@dataclass
class HumanAngles:
    """Retargeted human joint angles.

    joint_names : tuple (J,) robot joint names; times : (T,) s; angles : (T, J) rad;
    source : file name; frame_rate : Hz; first_frame : file frame index of row 0.
    """
    joint_names: tuple
    times: np.ndarray
    angles: np.ndarray
    source: str = "<memory>"
    frame_rate: float = 100.0
    first_frame: int = 0

    def column(self, joint: str) -> np.ndarray:
        return self.angles[:, self.joint_names.index(joint)]


def _interp_masked(x: np.ndarray, ok: np.ndarray) -> np.ndarray:
    if ok.all():
        return x
    if not ok.any():
        return np.zeros_like(x)
    idx = np.arange(len(x))
    return np.interp(idx, idx[ok], x[ok])


def arm_angles(u: np.ndarray, f: np.ndarray):
    """HOAP-2 arm angles from upper-arm and forearm directions in the shoulder reference frame.

    u, f : (T, 3) directions (need not be unit) in the x-forward/y-left/z-up frame.
    Returns (pitch, roll, yaw, elbow), each (T,) rad, for the chain Ry(pitch) Rz(roll) Rx(yaw)
    Ry(elbow) with the arm along +x at zero (HOAP2_SPEC.md §2).
    """
    u, f = _unit(u), _unit(f)
    pitch = np.arctan2(-u[:, 2], u[:, 0])
    roll = np.arcsin(np.clip(u[:, 1], -1, 1))
    base = Rotation.from_euler("YZ", np.column_stack([pitch, roll]))
    fl = base.inv().apply(f)
    elbow = -np.arccos(np.clip(np.sum(u * f, axis=1), -1, 1))
    yaw = np.arctan2(-fl[:, 1], fl[:, 2])
    yaw = _interp_masked(np.unwrap(yaw), np.abs(elbow) > np.radians(15.0))
    return pitch, roll, yaw, elbow


def retarget(motion: Motion, joint_names=DEFAULT_ROBOT_JOINTS, segment_map: dict | None = None,
             shoulder_frame: str = DEFAULT_SHOULDER_FRAME) -> HumanAngles:
    """Joint angles of the human recording for the given robot joints.

    motion : Motion (T frames); joint_names : robot joints (names of RETARGET_TABLE; others
    raise); segment_map : role -> segment-name overrides; shoulder_frame : ``neck`` (METHOD.md)
    or ``chest``. Returns HumanAngles with angles (T, J) in radians.
    """
    roles = resolve_segments(motion.segment_names, segment_map, motion.source)
    if "chest" not in roles:
        # The chest is the segment the neck hangs from (CMU Spine1, Mixamo Spine2, MVNX T8).
        p = motion.parents[roles["neck"]]
        roles["chest"] = p if p >= 0 else roles["pelvis"]
    A = anatomical_frames(motion, roles)
    T = motion.n_frames
    q: dict[str, np.ndarray] = {}

    def rel(parent, child):
        return A[parent].inv() * A[child]

    for s in "lr":
        hip = rel("pelvis", f"{s}_thigh").as_euler("ZYX")
        q[f"hip_yaw_{s}"], q[f"hip_pitch_{s}"], q[f"hip_roll_{s}"] = hip.T
        q[f"knee_{s}"] = rel(f"{s}_thigh", f"{s}_shank").as_euler("YXZ")[:, 0]
        ank = rel(f"{s}_shank", f"{s}_foot").as_euler("YXZ")
        q[f"ankle_pitch_{s}"], q[f"ankle_roll_{s}"] = ank[:, 0], ank[:, 1]
        ref = A["neck"] if shoulder_frame == "neck" else A["chest"]
        P = motion.positions
        u = ref.inv().apply(_bone_end(motion, roles, f"{s}_upperarm", f"{s}_forearm", False)
                            - P[:, roles[f"{s}_upperarm"]])
        f = ref.inv().apply(_bone_end(motion, roles, f"{s}_forearm", f"{s}_hand", False)
                            - P[:, roles[f"{s}_forearm"]])
        (q[f"shoulder_pitch_{s}"], q[f"shoulder_roll_{s}"], q[f"humeral_yaw_{s}"],
         q[f"elbow_{s}"]) = arm_angles(u, f)
    q["waist_pitch_None"] = -rel("chest", "pelvis").as_euler("YXZ")[:, 0]

    cols = []
    for j in joint_names:
        if j not in RETARGET_TABLE:
            raise MocapError(f"robot joint {j!r} has no retargeting rule", file=motion.source,
                             step="retarget")
        kind, side, _ = RETARGET_TABLE[j]
        cols.append(np.unwrap(q[f"{kind}_{side}"]))
    angles = np.column_stack(cols) if cols else np.zeros((T, 0))
    if not np.all(np.isfinite(angles)):
        bad = int(np.flatnonzero(~np.all(np.isfinite(angles), axis=1))[0])
        raise MocapError("retargeted angles are not finite", file=motion.source,
                         frame=bad + motion.first_frame, step="retarget")
    return HumanAngles(tuple(joint_names), motion.times, angles, motion.source,
                       motion.frame_rate, motion.first_frame)
