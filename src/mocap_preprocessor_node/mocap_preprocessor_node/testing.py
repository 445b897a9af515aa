"""Synthetic inputs for tests and the benchmark: a robot-like gait and small BVH files.

These are *inputs* with known properties (never expected outputs): the tests check that the
pipeline recovers what was put in, e.g. a 30° hip flexion written into a BVH reads back as a
hip pitch of −30° on the robot.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial.transform import Rotation

from .retarget import DEFAULT_ROBOT_JOINTS


def synthetic_robot_gait(n_cycles: int = 5, period: float = 1.6, rate: float = 100.0,
                         joint_names=DEFAULT_ROBOT_JOINTS):
    """A CPG-like robot gait: (names (J,), times (T,) s, positions (T, J) rad).

    Crouched (hip −20°, knee 40°, ankle −20°, arms hanging at 90°) like the HOAP-2 walk;
    the knee flexes twice per cycle (a small wave and a 25° swing wave), hip roll sways ±8°,
    the right side is the mirrored left half a cycle later.
    """
    t = np.arange(int(round(n_cycles * period * rate))) / rate
    ph = 2 * np.pi * t / period
    q = np.zeros((len(t), len(joint_names)))

    def side(phase, sgn):
        knee = np.radians(40 + 25 * np.exp(-((np.angle(np.exp(1j * (phase - 1.0)))) / 0.5) ** 2)
                          + 6 * np.exp(-((np.angle(np.exp(1j * (phase - 4.0)))) / 0.4) ** 2))
        return {"joint_3": np.radians(-20) - 0.15 * np.sin(phase) - 0.5 * (knee - np.radians(40)),
                "joint_4": knee,
                "joint_5": np.radians(-20) - 0.5 * (knee - np.radians(40)),
                "joint_2": sgn * np.radians(8) * np.sin(phase + 0.3),
                "joint_6": -sgn * np.radians(8) * np.sin(phase + 0.3),
                "joint_1": np.zeros_like(phase)}

    legs = {"l": side(ph, 1.0), "r": side(ph - np.pi, -1.0)}
    for k, j in enumerate(joint_names):
        if j.startswith(("lleg", "rleg")):
            q[:, k] = legs[j[0]][j[5:]]
        elif j.endswith("arm_joint_1"):
            q[:, k] = np.radians(90) + 0.1 * np.sin(ph if j[0] == "l" else ph - np.pi)
        elif j.endswith("arm_joint_2"):
            q[:, k] = np.radians(10) * (1 if j[0] == "l" else -1)
        elif j.endswith("arm_joint_4"):
            q[:, k] = np.radians(-25)
    return tuple(joint_names), t, q


# --------------------------------------------------------------------------- BVH writer
# A minimal Y-up skeleton facing +Z (left = +X), lengths in cm-like units.
_SKELETON = [  # name, parent, offset
    ("Hips", None, (0, 0, 0)),
    ("LeftUpLeg", "Hips", (9, -5, 0)), ("LeftLeg", "LeftUpLeg", (0, -42, 0)),
    ("LeftFoot", "LeftLeg", (0, -42, 0)), ("LeftToeBase", "LeftFoot", (0, -6, 14)),
    ("RightUpLeg", "Hips", (-9, -5, 0)), ("RightLeg", "RightUpLeg", (0, -42, 0)),
    ("RightFoot", "RightLeg", (0, -42, 0)), ("RightToeBase", "RightFoot", (0, -6, 14)),
    ("Spine", "Hips", (0, 10, 0)), ("Spine1", "Spine", (0, 20, 0)), ("Neck", "Spine1", (0, 20, 0)),
    ("Head", "Neck", (0, 10, 0)),
    ("LeftArm", "Spine1", (18, 17, 0)), ("LeftForeArm", "LeftArm", (28, 0, 0)),
    ("LeftHand", "LeftForeArm", (25, 0, 0)),
    ("RightArm", "Spine1", (-18, 17, 0)), ("RightForeArm", "RightArm", (-28, 0, 0)),
    ("RightHand", "RightForeArm", (-25, 0, 0)),
]
_END_SITES = {"LeftToeBase": (0, 0, 5), "RightToeBase": (0, 0, 5), "Head": (0, 10, 0),
              "LeftHand": (8, 0, 0), "RightHand": (-8, 0, 0)}


def skeleton_names():
    return [n for n, _, _ in _SKELETON]


def write_bvh(local_rotations: dict, n_frames: int, rate: float = 100.0, order: str = "ZXY",
              root_positions: np.ndarray | None = None, tpose_frame: bool = False,
              world: Rotation | None = None, prefix: str = "") -> str:
    """BVH text of the built-in skeleton.

    local_rotations : {joint name: scipy Rotation of length n_frames} local (parent-frame)
    rotations of that joint, others identity; order : rotation channel order (e.g. "ZXY",
    "XYZ"), written as intrinsic Euler angles in degrees; root_positions (n_frames, 3).
    tpose_frame: prepend an artificial whole-degree frame as the CMU conversion does.
    world: re-express the whole file in other world axes (offsets, root positions and local
    rotations conjugated), e.g. a Z-up file; prefix: prepended to every joint name (e.g.
    "mixamorig:").
    """
    W = Rotation.identity() if world is None else world
    lines = ["HIERARCHY"]
    children = {n: [c for c, p, _ in _SKELETON if p == n] for n, _, _ in _SKELETON}

    def emit(name, level):
        ind = "\t" * level
        _, parent, off = next(s for s in _SKELETON if s[0] == name)
        off = W.apply(np.asarray(off, float))
        lines.append(f"{ind}{'ROOT' if parent is None else 'JOINT'} {prefix}{name}")
        lines.append(f"{ind}{{")
        lines.append(f"{ind}\tOFFSET {off[0]:.5f} {off[1]:.5f} {off[2]:.5f}")
        rot = " ".join(f"{a}rotation" for a in order)
        if parent is None:
            lines.append(f"{ind}\tCHANNELS 6 Xposition Yposition Zposition {rot}")
        else:
            lines.append(f"{ind}\tCHANNELS 3 {rot}")
        for c in children[name]:
            emit(c, level + 1)
        if name in _END_SITES:
            e = W.apply(np.asarray(_END_SITES[name], float))
            lines.extend([f"{ind}\tEnd Site", f"{ind}\t{{", f"{ind}\t\tOFFSET {e[0]} {e[1]} {e[2]}",
                          f"{ind}\t}}"])
        lines.append(f"{ind}}}")

    emit("Hips", 0)
    order_names = []

    def walk(name):
        order_names.append(name)
        for c in children[name]:
            walk(c)
    walk("Hips")
    if root_positions is None:
        root_positions = np.tile([0.0, 90.0, 0.0], (n_frames, 1))
    cols = [W.apply(root_positions)]
    for name in order_names:
        r = local_rotations.get(name, Rotation.identity(n_frames))
        cols.append((W * r * W.inv()).as_euler(order.upper(), degrees=True))
    data = np.hstack(cols)
    if tpose_frame and np.all(data[0, 3:] == np.round(data[0, 3:], 0)):
        data[0, 3:] += 0.123  # the captured frames that follow a T-pose are never whole degrees
    if tpose_frame:
        t0 = np.zeros_like(data[:1])
        t0[0, :3] = data[0, :3]
        t0[0, 4] = 21.0
        data = np.vstack([t0, data])
    lines += ["MOTION", f"Frames: {data.shape[0]}", f"Frame Time: {1.0 / rate:.7f}"]
    lines += [" ".join(f"{v:.5f}" for v in row) for row in data]
    return "\n".join(lines) + "\n"


def walking_bvh_rotations(n_frames: int, rate: float = 100.0, period: float = 1.1,
                          hip_amp_deg: float = 20.0, knee_peak_deg: float = 60.0):
    """Local rotations for a crude walk on the built-in skeleton (Y-up, facing +Z): the hips
    flex/extend sinusoidally (flexion = rotation about −X), the knees flex twice per cycle
    (a 15° loading wave and a ``knee_peak_deg`` swing wave; flexion = rotation about +X), the
    right side half a cycle after the left. Returns ({joint: Rotation}, dict of the written
    clinical angles in degrees: hip_flexion_l, knee_flexion_l, ...)."""
    t = np.arange(n_frames) / rate
    out, truth = {}, {}
    for side, shift in (("Left", 0.0), ("Right", 0.5)):
        ph = (t / period - shift) % 1.0
        hip = hip_amp_deg * np.cos(2 * np.pi * (ph - 0.85))
        knee = 5 + 15 * np.exp(-((ph - 0.15) / 0.07) ** 2) + \
            (knee_peak_deg - 5) * np.exp(-((ph - 0.72) / 0.09) ** 2)
        out[f"{side}UpLeg"] = Rotation.from_euler("x", -np.radians(hip)[:, None])
        out[f"{side}Leg"] = Rotation.from_euler("x", np.radians(knee)[:, None])
        truth[f"hip_flexion_{side[0].lower()}"] = hip
        truth[f"knee_flexion_{side[0].lower()}"] = knee
    return out, truth
