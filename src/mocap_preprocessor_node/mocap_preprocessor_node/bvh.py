"""BVH import: any hierarchy, any channel order / rotation order, any frame rate.

BVH semantics used (the de-facto standard of Biovision / MotionBuilder exporters):
* every JOINT's rotation channels are applied in the order they are listed, as intrinsic
  rotations: ``CHANNELS 3 Zrotation Yrotation Xrotation`` means R = Rz · Ry · Rx
  (``Rotation.from_euler('ZYX', [z, y, x], degrees=True)``); angles are degrees;
* a joint's position channels are added to its OFFSET (in the parent frame);
* the child's global rotation is ``G_parent · R_local`` and its origin
  ``p_parent + G_parent · (OFFSET + translation)``;
* the rest pose (all channels 0, only OFFSETs) is the importer's reference pose; the
  retargeting then builds anatomical frames from its bone directions (see ``retarget``).
"""
from __future__ import annotations

import logging
import math
import pathlib

import numpy as np
from scipy.spatial.transform import Rotation

from .errors import MocapError
from .motion import Motion

_LOG = logging.getLogger(__name__)
_VALID_CHANNELS = {"Xposition", "Yposition", "Zposition", "Xrotation", "Yrotation", "Zrotation"}


def _tokens_with_lines(text: str):
    for lineno, line in enumerate(text.splitlines(), start=1):
        for tok in line.split():
            yield lineno, tok


def parse_bvh_text(text: str, source: str = "<memory>"):
    """Parse BVH text into hierarchy + raw channel matrix.

    Returns a dict with keys ``names`` (S,), ``parents`` (S,), ``offsets`` (S, 3),
    ``channels`` (list of S lists of channel names), ``end_offsets`` {segment: (3,)},
    ``frame_time`` (s), ``data`` (F, C) float64 (C = total channel count, degrees / units).
    Raises ``MocapError`` naming the line or frame of any defect (truncated file, wrong channel
    count, non-numeric or non-finite values).
    """
    lines = text.splitlines()
    # Split HIERARCHY / MOTION by line so frame errors can name their frame index.
    motion_line = None
    for i, line in enumerate(lines):
        if line.strip().upper() == "MOTION":
            motion_line = i
            break
    if not text.lstrip().upper().startswith("HIERARCHY"):
        raise MocapError("not a BVH file: it does not start with HIERARCHY", file=source)
    if motion_line is None:
        raise MocapError("no MOTION section (truncated file?)", file=source)

    names, parents, offsets, channels = [], [], [], []
    end_offsets: dict[int, np.ndarray] = {}
    stack: list[int] = []
    toks = list(_tokens_with_lines("\n".join(lines[:motion_line])))
    i = 0

    def need(n: int, what: str):
        if i + n > len(toks):
            raise MocapError(f"hierarchy ends early while reading {what}", file=source)

    def number(tok, lineno, what):
        try:
            v = float(tok)
        except ValueError:
            raise MocapError(f"line {lineno}: {what}: '{tok}' is not a number", file=source) from None
        if not math.isfinite(v):
            raise MocapError(f"line {lineno}: {what} is not finite", file=source)
        return v

    pending = None  # ('joint', name) or ('end',)
    while i < len(toks):
        lineno, tok = toks[i]
        up = tok.upper()
        if up == "HIERARCHY":
            i += 1
        elif up in ("ROOT", "JOINT"):
            need(2, "a joint name")
            if up == "ROOT" and stack:
                raise MocapError(f"line {lineno}: ROOT inside another joint", file=source)
            pending = ("joint", toks[i + 1][1])
            i += 2
        elif up == "END":
            need(2, "End Site")
            pending = ("end",)
            i += 2
        elif tok == "{":
            if pending is None:
                raise MocapError(f"line {lineno}: '{{' without a joint", file=source)
            if pending[0] == "joint":
                names.append(pending[1])
                if stack and stack[-1] < 0:
                    raise MocapError(f"line {lineno}: joint inside an End Site", file=source)
                parents.append(stack[-1] if stack else -1)
                offsets.append(np.zeros(3))
                channels.append([])
                stack.append(len(names) - 1)
            else:
                if not stack or stack[-1] < 0:
                    raise MocapError(f"line {lineno}: End Site outside a joint", file=source)
                stack.append(-(stack[-1] + 2))  # marker: end site of joint stack[-1]
            pending = None
            i += 1
        elif tok == "}":
            if not stack:
                raise MocapError(f"line {lineno}: unbalanced '}}'", file=source)
            stack.pop()
            i += 1
        elif up == "OFFSET":
            need(4, "OFFSET")
            vec = np.array([number(toks[i + k][1], toks[i + k][0], "OFFSET") for k in (1, 2, 3)])
            if not stack:
                raise MocapError(f"line {lineno}: OFFSET outside a joint", file=source)
            if stack[-1] >= 0:
                offsets[stack[-1]] = vec
            else:
                end_offsets[-stack[-1] - 2] = vec
            i += 4
        elif up == "CHANNELS":
            need(2, "CHANNELS")
            try:
                n = int(toks[i + 1][1])
            except ValueError:
                raise MocapError(f"line {lineno}: channel count '{toks[i + 1][1]}' is not an integer",
                                 file=source) from None
            need(2 + n, f"{n} channel names")
            chans = [toks[i + 2 + k][1] for k in range(n)]
            bad = [c for c in chans if c not in _VALID_CHANNELS]
            if bad:
                raise MocapError(f"line {lineno}: CHANNELS {n} lists unknown channel(s) {bad} "
                                 "(wrong channel count?)", file=source)
            if not stack or stack[-1] < 0:
                raise MocapError(f"line {lineno}: CHANNELS outside a joint", file=source)
            channels[stack[-1]] = chans
            i += 2 + n
        else:
            raise MocapError(f"line {lineno}: unexpected token '{tok}' in HIERARCHY", file=source)
    if stack:
        raise MocapError("hierarchy has unbalanced braces (truncated file?)", file=source)
    if not names:
        raise MocapError("hierarchy holds no joints", file=source)
    n_channels = sum(len(c) for c in channels)

    # --- MOTION section
    rest = [ln for ln in lines[motion_line + 1:]]
    k = 0
    header = {}
    while k < len(rest) and len(header) < 2:
        s = rest[k].strip()
        k += 1
        if not s:
            continue
        key, _, val = s.partition(":")
        key = key.strip().lower()
        if key == "frames":
            try:
                header["frames"] = int(val.strip())
            except ValueError:
                raise MocapError(f"'Frames:' value '{val.strip()}' is not an integer", file=source) from None
        elif key == "frame time":
            try:
                header["dt"] = float(val.strip())
            except ValueError:
                raise MocapError(f"'Frame Time:' value '{val.strip()}' is not a number", file=source) from None
        else:
            raise MocapError(f"expected 'Frames:' and 'Frame Time:' after MOTION, found '{s[:40]}'",
                             file=source)
    if "frames" not in header or "dt" not in header:
        raise MocapError("MOTION section lacks 'Frames:' or 'Frame Time:' (truncated file?)", file=source)
    if not (header["dt"] > 0 and math.isfinite(header["dt"])):
        raise MocapError(f"Frame Time {header['dt']} is not a positive number", file=source)
    frame_lines = [ln for ln in rest[k:] if ln.strip()]
    n_frames = header["frames"]
    if len(frame_lines) < n_frames:
        raise MocapError(f"file declares {n_frames} frames but holds only {len(frame_lines)} "
                         "(truncated file?)", file=source, frame=len(frame_lines))
    if len(frame_lines) > n_frames:
        _LOG.warning("%s: %d frame lines after the declared %d frames are ignored",
                     source, len(frame_lines) - n_frames, n_frames)
    data = np.empty((n_frames, n_channels))
    for f in range(n_frames):
        parts = frame_lines[f].split()
        if len(parts) != n_channels:
            raise MocapError(f"frame has {len(parts)} values but the hierarchy declares "
                             f"{n_channels} channels (wrong channel count or truncated line)",
                             file=source, frame=f)
        try:
            row = np.array([float(p) for p in parts])
        except ValueError:
            bad = next(p for p in parts if not _is_float(p))
            raise MocapError(f"value '{bad}' is not a number", file=source, frame=f) from None
        if not np.all(np.isfinite(row)):
            col = int(np.flatnonzero(~np.isfinite(row))[0])
            raise MocapError(f"channel {col} ({_channel_label(names, channels, col)}) is NaN/inf",
                             file=source, frame=f)
        data[f] = row
    return dict(names=tuple(names), parents=tuple(parents), offsets=np.array(offsets),
                channels=channels, end_offsets=end_offsets, frame_time=header["dt"], data=data)


def _is_float(s: str) -> bool:
    try:
        float(s)
        return True
    except ValueError:
        return False


def _channel_label(names, channels, col: int) -> str:
    c = 0
    for n, ch in zip(names, channels):
        if col < c + len(ch):
            return f"{n} {ch[col - c]}"
        c += len(ch)
    return "?"


def forward_kinematics(parsed: dict, data: np.ndarray):
    """Global segment rotations and origins for each frame of ``data`` (F, C).

    Returns ``quats`` (F, S, 4) scalar-last and ``positions`` (F, S, 3) in file units.
    Pure function of the parsed hierarchy.
    """
    names, parents, offsets, channels = (parsed["names"], parsed["parents"], parsed["offsets"],
                                         parsed["channels"])
    F, S = data.shape[0], len(names)
    glob_rot: list[Rotation] = [None] * S
    pos = np.zeros((F, S, 3))
    col = 0
    for s in range(S):
        chans = channels[s]
        cols = data[:, col:col + len(chans)]
        col += len(chans)
        trans = np.tile(offsets[s], (F, 1))
        rot_axes, rot_idx = "", []
        for k, c in enumerate(chans):
            if c.endswith("position"):
                trans[:, "XYZ".index(c[0])] += cols[:, k]
            else:
                rot_axes += c[0]
                rot_idx.append(k)
        if rot_axes:
            local = Rotation.from_euler(rot_axes.upper(), cols[:, rot_idx], degrees=True)
        else:
            local = Rotation.identity(F)
        p = parents[s]
        if p < 0:
            glob_rot[s] = local
            pos[:, s] = trans
        else:
            glob_rot[s] = glob_rot[p] * local
            pos[:, s] = pos[:, p] + glob_rot[p].apply(trans)
    quats = np.stack([r.as_quat() for r in glob_rot], axis=1)
    return quats, pos


def is_artificial_tpose(parsed: dict) -> bool:
    """True when frame 0 looks like an added calibration pose (the CMU/cgspeed conversion's
    signature): every rotation value of frame 0 is a whole number of degrees while frame 1 has
    fractional (captured) values, and some rotation channel jumps by more than 5° from frame 0
    to frame 1. Needs at least two frames."""
    data = parsed["data"]
    if data.shape[0] < 2:
        return False
    rot_cols = []
    c = 0
    for ch in parsed["channels"]:
        for name in ch:
            if name.endswith("rotation"):
                rot_cols.append(c)
            c += 1
    r0, r1 = data[0, rot_cols], data[1, rot_cols]
    return bool(np.all(r0 == np.round(r0)) and not np.all(r1 == np.round(r1))
                and np.max(np.abs(r0 - r1)) > 5.0)


def load_bvh(path, drop_tpose="auto") -> Motion:
    """Read a BVH file into a ``Motion`` (world = the file's axes and units).

    drop_tpose : "auto" | bool   drop frame 0 when it is an artificial T-pose (CMU files);
                                 "auto" uses ``is_artificial_tpose``.
    The reference pose (``ref_quats``/``ref_positions``) is the rest pose: all channels zero.
    """
    path = pathlib.Path(path)
    try:
        text = path.read_text(errors="strict")
    except (OSError, UnicodeDecodeError) as exc:
        raise MocapError(f"cannot read: {exc}", file=str(path)) from None
    parsed = parse_bvh_text(text, source=str(path))
    data = parsed["data"]
    first = 0
    if drop_tpose is True or (drop_tpose == "auto" and is_artificial_tpose(parsed)):
        data = data[1:]
        first = 1
    if data.shape[0] < 2:
        raise MocapError("fewer than 2 motion frames", file=str(path), frame=first)
    quats, pos = forward_kinematics(parsed, data)
    rate = 1.0 / parsed["frame_time"]
    # "Frame Time: .0083333" is 1/120 s written with 7 digits: snap rates within 0.01 % of a
    # whole number so that times do not drift by a frame over a long take.
    if abs(rate - round(rate)) < 1e-4 * rate:
        rate = float(round(rate))
    rq, rp = forward_kinematics(parsed, np.zeros((1, data.shape[1])))
    return Motion(segment_names=parsed["names"], parents=parsed["parents"],
                  frame_rate=rate, quats=quats, positions=pos,
                  ref_quats=rq[0], ref_positions=rp[0], end_offsets=parsed["end_offsets"],
                  source=str(path), first_frame=first)
