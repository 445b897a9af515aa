"""Xsens MVNX (MVN Studio XML export) reading and writing, with the standard library's XML
parser (``xml.etree.ElementTree``). The PyPI ``mvnx`` package (0.2, 2021) was looked at and
not used: it finds a frame's data by child *position* (orientation = child 0, position = 1,
...), so it breaks on exports with a different set of fields, and it has no validation;
here every element is found by its tag and every value count is checked.

The structure used (MVN User Manual, "MVNX file format"; MVNX version 4):

    <mvnx xmlns="http://www.xsens.com/mvn/mvnx" version="4">
      <mvn version="..." build="..."/>
      <comment>...</comment>
      <subject label="..." frameRate="100" segmentCount="23" ...>
        <segments>
          <segment label="Pelvis" id="1"><points>...</points></segment> ... (23)
        </segments>
        <sensors><sensor label="Pelvis"/> ...</sensors>
        <joints>
          <joint label="jL5S1"><connector1>Pelvis/jL5S1</connector1>
                               <connector2>L5/jL5S1</connector2></joint> ... (22)
        </joints>
        <frames segmentCount="23" sensorCount="..." jointCount="22">
          <frame time="0" type="identity"> <orientation>..</orientation> <position>..</position></frame>
          <frame time="0" type="tpose">    ... </frame>
          <frame time="0" index="0" tc="00:00:00:00" ms="..." type="normal">
            <orientation> 4 x 23 values: segment -> global quaternion, w x y z </orientation>
            <position>    3 x 23 values: segment origin, metres, global frame </position>
            <jointAngle>  3 x 22 values: Euler ZXY, degrees, ISB-style joint frames </jointAngle>
            ... (velocity, acceleration, ... are ignored)
          </frame> ...
        </frames>
      </subject>
    </mvnx>

The MVN global frame is x forward (heading), y left, z up; in the calibration T-pose every
segment frame is aligned with it, so the 'tpose' frame is this importer's reference pose.
"""
from __future__ import annotations

import math
import pathlib
import xml.etree.ElementTree as ET

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import MocapError
from .motion import Motion

NS = "http://www.xsens.com/mvn/mvnx"

#: The 23 MVN segments (ids 1..23) and their parents.
MVN_SEGMENTS = (
    ("Pelvis", None), ("L5", "Pelvis"), ("L3", "L5"), ("T12", "L3"), ("T8", "T12"),
    ("Neck", "T8"), ("Head", "Neck"),
    ("RightShoulder", "T8"), ("RightUpperArm", "RightShoulder"), ("RightForeArm", "RightUpperArm"),
    ("RightHand", "RightForeArm"),
    ("LeftShoulder", "T8"), ("LeftUpperArm", "LeftShoulder"), ("LeftForeArm", "LeftUpperArm"),
    ("LeftHand", "LeftForeArm"),
    ("RightUpperLeg", "Pelvis"), ("RightLowerLeg", "RightUpperLeg"), ("RightFoot", "RightLowerLeg"),
    ("RightToe", "RightFoot"),
    ("LeftUpperLeg", "Pelvis"), ("LeftLowerLeg", "LeftUpperLeg"), ("LeftFoot", "LeftLowerLeg"),
    ("LeftToe", "LeftFoot"),
)
#: The 22 MVN joints: label -> (parent segment, child segment).
MVN_JOINTS = {
    "jL5S1": ("Pelvis", "L5"), "jL4L3": ("L5", "L3"), "jL1T12": ("L3", "T12"),
    "jT9T8": ("T12", "T8"), "jT1C7": ("T8", "Neck"), "jC1Head": ("Neck", "Head"),
    "jRightT4Shoulder": ("T8", "RightShoulder"), "jRightShoulder": ("RightShoulder", "RightUpperArm"),
    "jRightElbow": ("RightUpperArm", "RightForeArm"), "jRightWrist": ("RightForeArm", "RightHand"),
    "jLeftT4Shoulder": ("T8", "LeftShoulder"), "jLeftShoulder": ("LeftShoulder", "LeftUpperArm"),
    "jLeftElbow": ("LeftUpperArm", "LeftForeArm"), "jLeftWrist": ("LeftForeArm", "LeftHand"),
    "jRightHip": ("Pelvis", "RightUpperLeg"), "jRightKnee": ("RightUpperLeg", "RightLowerLeg"),
    "jRightAnkle": ("RightLowerLeg", "RightFoot"), "jRightBallFoot": ("RightFoot", "RightToe"),
    "jLeftHip": ("Pelvis", "LeftUpperLeg"), "jLeftKnee": ("LeftUpperLeg", "LeftLowerLeg"),
    "jLeftAnkle": ("LeftLowerLeg", "LeftFoot"), "jLeftBallFoot": ("LeftFoot", "LeftToe"),
}

# FLU (x fwd, y left, z up) -> ISB (x fwd, y up, z right) axes, for jointAngle.
_FLU_TO_ISB = Rotation.from_matrix(np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]))


def isb_joint_angles(q_parent: Rotation, q_child: Rotation) -> np.ndarray:
    """MVN-style joint angle (T, 3) degrees: ZXY Euler angles of the child relative to the
    parent, expressed in ISB axes (z = right-pointing flexion axis, x = forward, y = up)."""
    rel = q_parent.inv() * q_child
    return (_FLU_TO_ISB * rel * _FLU_TO_ISB.inv()).as_euler("ZXY", degrees=True)


def _tag(el) -> str:
    return el.tag.split("}", 1)[-1]


def _child(el, name):
    for c in el:
        if _tag(c) == name:
            return c
    return None


def _floats(text, n_expected, what, source, frame):
    try:
        vals = np.array([float(v) for v in (text or "").split()])
    except ValueError:
        raise MocapError(f"<{what}> holds a non-number", file=source, frame=frame) from None
    if len(vals) != n_expected:
        raise MocapError(f"<{what}> has {len(vals)} values, expected {n_expected}",
                         file=source, frame=frame)
    if not np.all(np.isfinite(vals)):
        raise MocapError(f"<{what}> holds NaN/inf", file=source, frame=frame)
    return vals


def load_mvnx(path) -> Motion:
    """Read an MVNX file into a ``Motion`` (world = MVN global frame, metres).

    Reference pose: the 'tpose' frame (orientations + positions); if the file has none, the
    identity orientations with the first normal frame's positions (a warning-free fallback
    that assumes MVN's aligned-in-T-pose segment frames). ``joint_angles`` holds the file's
    jointAngle per joint label, (T, 3) degrees, when present.
    """
    path = pathlib.Path(path)
    src = str(path)
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        line = exc.position[0] if getattr(exc, "position", None) else "?"
        raise MocapError(f"malformed XML at line {line}: {exc} (truncated file?)", file=src) from None
    except OSError as exc:
        raise MocapError(f"cannot read: {exc}", file=src) from None
    if _tag(root) != "mvnx":
        raise MocapError(f"root element is <{_tag(root)}>, not <mvnx>", file=src)
    subject = _child(root, "subject")
    if subject is None:
        raise MocapError("no <subject> element", file=src)
    try:
        rate = float(subject.get("frameRate", "nan"))
    except ValueError:
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        raise MocapError(f"subject frameRate {subject.get('frameRate')!r} is not a positive number",
                         file=src)
    segs_el = _child(subject, "segments")
    if segs_el is None:
        raise MocapError("no <segments> element", file=src)
    seg_names = [s.get("label") for s in segs_el if _tag(s) == "segment"]
    S = len(seg_names)
    if S == 0 or any(n is None for n in seg_names):
        raise MocapError("segments without labels", file=src)
    # Parents from <joints> connectors (connector1 = parent segment), else the MVN table.
    parents = {n: None for n in seg_names}
    joints_el = _child(subject, "joints")
    joint_labels = []
    if joints_el is not None:
        for j in joints_el:
            c1, c2 = _child(j, "connector1"), _child(j, "connector2")
            if c1 is None or c2 is None:
                continue
            p, c = (c1.text or "").split("/")[0], (c2.text or "").split("/")[0]
            if p in parents and c in parents:
                parents[c] = p
                joint_labels.append((j.get("label"), p, c))
    else:
        table = dict(MVN_SEGMENTS)
        for n in seg_names:
            parents[n] = table.get(n)
        joint_labels = [(k, p, c) for k, (p, c) in MVN_JOINTS.items()
                        if p in parents and c in parents]
    frames_el = _child(subject, "frames")
    if frames_el is None:
        raise MocapError("no <frames> element", file=src)
    tpose = None
    quats, poss, jangles = [], [], []
    n_normal = 0
    for fr in frames_el:
        if _tag(fr) != "frame":
            continue
        kind = fr.get("type", "normal")
        if kind in ("identity", "tpose-isb"):
            continue
        idx = n_normal if kind == "normal" else None
        o, p = _child(fr, "orientation"), _child(fr, "position")
        if o is None or p is None:
            raise MocapError(f"{kind} frame lacks <orientation> or <position>", file=src, frame=idx)
        q = _floats(o.text, 4 * S, "orientation", src, idx).reshape(S, 4)
        x = _floats(p.text, 3 * S, "position", src, idx).reshape(S, 3)
        norms = np.linalg.norm(q, axis=1)
        if np.any(norms < 1e-6):
            raise MocapError("zero quaternion", file=src, frame=idx)
        q = q / norms[:, None]
        q_xyzw = q[:, [1, 2, 3, 0]]  # MVNX writes w x y z; scipy wants x y z w
        if kind == "tpose":
            tpose = (q_xyzw, x)
            continue
        if kind != "normal":
            continue
        quats.append(q_xyzw)
        poss.append(x)
        ja = _child(fr, "jointAngle")
        if ja is not None and joint_labels:
            # jointAngle is informational (the retargeting uses the orientations): a count that
            # does not match <joints> (other export options) drops it instead of the file.
            try:
                jangles.append(_floats(ja.text, 3 * len(joint_labels), "jointAngle", src, idx)
                               .reshape(-1, 3))
            except MocapError:
                jangles = None
                joint_labels = []
        n_normal += 1
    if n_normal < 2:
        raise MocapError(f"only {n_normal} normal frame(s)", file=src)
    quats, poss = np.array(quats), np.array(poss)
    if tpose is None:
        tpose = (np.tile([0.0, 0.0, 0.0, 1.0], (S, 1)), poss[0])
    jdict = {}
    if jangles is not None and len(jangles) == n_normal:
        arr = np.array(jangles)
        jdict = {lab: arr[:, k] for k, (lab, _, _) in enumerate(joint_labels)}
    par_idx = tuple(-1 if parents[n] is None else seg_names.index(parents[n]) for n in seg_names)
    return Motion(segment_names=tuple(seg_names), parents=par_idx, frame_rate=rate,
                  quats=quats, positions=poss, ref_quats=tpose[0], ref_positions=tpose[1],
                  source=src, joint_angles=jdict)


def write_mvnx(path, frame_rate: float, quats: np.ndarray, positions: np.ndarray,
               tpose_quats: np.ndarray, tpose_positions: np.ndarray,
               segment_names=tuple(n for n, _ in MVN_SEGMENTS), label: str = "subject",
               comment: str = "") -> None:
    """Write an MVNX file with the 23-segment MVN layout.

    quats (T, S, 4) scalar-last segment -> global (MVN frame: x fwd, y left, z up);
    positions (T, S, 3) m; tpose_* (S, 4) / (S, 3) the calibration pose. jointAngle is
    computed with ``isb_joint_angles`` for the 22 MVN joints. Values are written with 9
    significant digits.
    """
    S = len(segment_names)
    T = quats.shape[0]
    root = ET.Element("mvnx", {"xmlns": NS, "version": "4"})
    ET.SubElement(root, "mvn", {"version": "2022.0.0", "build": "written by mocap_preprocessor_node"})
    ET.SubElement(root, "comment").text = comment
    subj = ET.SubElement(root, "subject", {"label": label, "frameRate": f"{frame_rate:g}",
                                           "segmentCount": str(S), "configuration": "FullBody"})
    segs = ET.SubElement(subj, "segments")
    for i, n in enumerate(segment_names):
        seg = ET.SubElement(segs, "segment", {"label": n, "id": str(i + 1)})
        ET.SubElement(seg, "points")
    sens = ET.SubElement(subj, "sensors")
    for n in ("Pelvis", "T8", "Head"):
        ET.SubElement(sens, "sensor", {"label": n})
    joints = [(k, p, c) for k, (p, c) in MVN_JOINTS.items()
              if p in segment_names and c in segment_names]
    jel = ET.SubElement(subj, "joints")
    for k, p, c in joints:
        j = ET.SubElement(jel, "joint", {"label": k})
        ET.SubElement(j, "connector1").text = f"{p}/{k}"
        ET.SubElement(j, "connector2").text = f"{c}/{k}"
    frames = ET.SubElement(subj, "frames", {"segmentCount": str(S), "sensorCount": "3",
                                            "jointCount": str(len(joints))})

    def fmt(a):
        return " ".join(f"{v:.9g}" for v in np.ravel(a))

    def wxyz(q):
        return q[..., [3, 0, 1, 2]]

    ident = ET.SubElement(frames, "frame", {"time": "0", "type": "identity"})
    ET.SubElement(ident, "orientation").text = fmt(np.tile([1.0, 0, 0, 0], S))
    ET.SubElement(ident, "position").text = fmt(tpose_positions)
    tp = ET.SubElement(frames, "frame", {"time": "0", "type": "tpose"})
    ET.SubElement(tp, "orientation").text = fmt(wxyz(tpose_quats))
    ET.SubElement(tp, "position").text = fmt(tpose_positions)
    rots = [Rotation.from_quat(quats[:, s]) for s in range(S)]
    ja = np.stack([isb_joint_angles(rots[segment_names.index(p)], rots[segment_names.index(c)])
                   for _, p, c in joints], axis=1) if joints else np.zeros((T, 0, 3))
    for t in range(T):
        ms = int(round(1000.0 * t / frame_rate))
        fr = ET.SubElement(frames, "frame", {"time": str(ms), "index": str(t), "ms": str(ms),
                                             "tc": "", "type": "normal"})
        ET.SubElement(fr, "orientation").text = fmt(wxyz(quats[t]))
        ET.SubElement(fr, "position").text = fmt(positions[t])
        ET.SubElement(fr, "jointAngle").text = fmt(ja[t])
    ET.ElementTree(root).write(path, encoding="utf-8", xml_declaration=True)


#: MVN segment -> retargeting role used to take its orientation from another Motion.
_MVN_FROM_ROLE = {
    "Pelvis": "pelvis", "T8": "chest", "Neck": "neck",
    "LeftUpperLeg": "l_thigh", "LeftLowerLeg": "l_shank", "LeftFoot": "l_foot",
    "RightUpperLeg": "r_thigh", "RightLowerLeg": "r_shank", "RightFoot": "r_foot",
}
_MVN_FROM_BVH_ROLE = {
    "Head": "head", "LeftUpperArm": "l_upperarm", "LeftForeArm": "l_forearm", "LeftHand": "l_hand",
    "RightUpperArm": "r_upperarm", "RightForeArm": "r_forearm", "RightHand": "r_hand",
    "LeftToe": "l_toe", "RightToe": "r_toe",
}


def motion_to_mvnx(motion: Motion, path, unit_m: float = 1.0, comment: str = "") -> None:
    """Convert a Motion (e.g. a BVH recording) to an MVNX file in the MVN conventions.

    Every MVN segment gets the anatomical frame of the matching retargeting role (see
    ``retarget.anatomical_frames``), expressed in the reference pose's heading frame H0, so it
    is identity in the reference pose as MVN's segment frames are in the T-pose; segments with
    no anatomical role (arms, head, toes, clavicles, lumbar) use their rest pose as neutral.
    Lumbar segments L5/L3/T12 take the pelvis frame, the clavicles the chest frame (CMU has
    no separate equivalents). Positions are metres = file units x ``unit_m``, relative to the
    reference pelvis, in H0 axes.
    """
    from .retarget import anatomical_frames, heading_frame, resolve_segments
    roles = resolve_segments(motion.segment_names, None, motion.source)
    if "chest" not in roles:
        roles["chest"] = motion.parents[roles["neck"]]
    A = anatomical_frames(motion, roles)
    H0 = heading_frame(motion, roles)
    origin = motion.ref_positions[roles["pelvis"]]
    T = motion.n_frames
    names = [n for n, _ in MVN_SEGMENTS]
    quats = np.zeros((T, len(names), 4))
    pos = np.zeros((T, len(names), 3))
    tq = np.zeros((len(names), 4))
    tp = np.zeros((len(names), 3))
    fallback = {"L5": "pelvis", "L3": "pelvis", "T12": "pelvis",
                "LeftShoulder": "chest", "RightShoulder": "chest"}
    for k, n in enumerate(names):
        role = _MVN_FROM_ROLE.get(n) or fallback.get(n)
        if role is not None:
            frame_t = A[role]
            s = roles[role]
        else:
            role = _MVN_FROM_BVH_ROLE[n]
            s = roles[role]
            frame_t = Rotation.from_quat(motion.quats[:, s]) * \
                Rotation.from_quat(motion.ref_quats[s]).inv() * H0
        # reference (calibration) orientation of the same frame
        ref_s = Rotation.from_quat(motion.ref_quats[s])
        frame_ref = ref_s * Rotation.from_quat(motion.quats[0, s]).inv() * frame_t[0]
        quats[:, k] = (H0.inv() * frame_t).as_quat()
        tq[k] = (H0.inv() * frame_ref).as_quat()
        pos[:, k] = H0.inv().apply(motion.positions[:, s] - origin) * unit_m
        tp[k] = H0.inv().apply(motion.ref_positions[s] - origin) * unit_m
    write_mvnx(path, motion.frame_rate, quats, pos, tq, tp, tuple(names), comment=comment)
