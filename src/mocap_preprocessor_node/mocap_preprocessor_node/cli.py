"""``preprocess``: run the human-reference pipeline on files and write CSV (or NPZ) + plots.

    preprocess FILE... -o OUT.csv [--robot-gait CSV] [--cycles K] [--format auto|bvh|mvnx]
               [--plots DIR] [--average tree|dba] [--strict-cycles] [--shoulder-frame neck|chest]

With no FILE the built-in normative reference is used. The robot gait comes from
``--robot-gait`` (CSV with header ``time_s|t_s,<joint names>`` in radians, or a HOAP-2
motion file read with gait_sim_node) or, without it, from ``gait_sim_node.gait.cpg_gait()``.
Exit status 0 on success, 2 on bad input (the message names file, frame and step).
"""
from __future__ import annotations

import argparse
import logging
import pathlib
import sys
import warnings

import numpy as np

from gait_sim_node.method import SEQUENCE_CYCLES

from .errors import MocapError
from .options import AVERAGING, DEFAULT_AVERAGING, DEFAULT_FORMAT, DEFAULT_SHOULDER_FRAME, FORMATS, SHOULDER_FRAMES


def read_gait_csv(path):
    """(joint_names tuple, times (T,), positions (T, J)) from a CSV with header
    ``time_s,<joints>`` (``t_s`` and ``time`` accepted), radians. Raises MocapError."""
    path = pathlib.Path(path)
    try:
        with open(path) as fh:
            header = fh.readline().strip().split(",")
        data = np.loadtxt(path, delimiter=",", skiprows=1, ndmin=2)
    except (OSError, ValueError) as exc:
        raise MocapError(f"cannot read robot gait CSV: {exc}", file=str(path), step="robot_gait") from None
    if header[0].strip().lower() not in ("time_s", "t_s", "time", "t"):
        raise MocapError(f"first CSV column is {header[0]!r}, expected time_s", file=str(path),
                         step="robot_gait")
    if data.shape[1] != len(header):
        raise MocapError(f"{data.shape[1]} columns but {len(header)} header names", file=str(path),
                         step="robot_gait")
    return tuple(h.strip() for h in header[1:]), data[:, 0] - data[0, 0], data[:, 1:]


def load_robot_gait(path: str | None):
    """Robot gait for the CLI: a CSV (``read_gait_csv``), a HOAP-2 motion file, or the CPG."""
    if path:
        p = pathlib.Path(path)
        with open(p) as fh:
            first = fh.readline()
        if first[:1].isalpha():
            return read_gait_csv(p)
        try:
            from gait_sim_node.gait import load_motion_file
        except ImportError:
            raise MocapError("not a time_s CSV and gait_sim_node (HOAP-2 motion files) is not "
                             "importable", file=str(p), step="robot_gait") from None
        g = load_motion_file(p)
        return tuple(g.joint_names), g.times, g.positions
    try:
        from gait_sim_node.gait import cpg_gait
    except ImportError:
        raise MocapError("no --robot-gait given and gait_sim_node.gait.cpg_gait is not "
                         "importable: pass --robot-gait CSV", step="robot_gait") from None
    g = cpg_gait()
    return tuple(g.joint_names), g.times, g.positions


def write_output(path, reference) -> None:
    """CSV (header ``time_s,<joints>``, radians) or, for a ``.npz`` path, an NPZ with
    ``joint_names``, ``times``, ``positions``."""
    path = pathlib.Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if path.suffix.lower() == ".npz":
        np.savez(path, joint_names=np.array(reference.joint_names), times=reference.times,
                 positions=reference.positions, n_cycles=reference.n_cycles)
        return
    from gait_sim_node.gait import write_trajectory_csv
    write_trajectory_csv(path, reference.joint_names, reference.times, reference.positions)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="preprocess", description=__doc__.split("\n\n")[0])
    p.add_argument("files", nargs="*", metavar="FILE",
                   help="BVH / MVNX recordings (none: the built-in normative human gait)")
    p.add_argument("-o", "--output", required=True, help="output .csv (or .npz)")
    p.add_argument("--robot-gait", default="", help="robot gait CSV (time_s,<joints>) or HOAP-2 motion file")
    p.add_argument("--cycles", type=int, default=SEQUENCE_CYCLES, help="gait cycles K per sequence (default %(default)s)")
    p.add_argument("--format", default=DEFAULT_FORMAT, choices=FORMATS)
    p.add_argument("--plots", default="", metavar="DIR", help="write PNG plots of every stage here")
    p.add_argument("--average", default=DEFAULT_AVERAGING, choices=AVERAGING,
                   help="DTW averaging: the paper's tree-like averaging or DBA")
    p.add_argument("--strict-cycles", action="store_true",
                   help="fail instead of using fewer cycles than --cycles")
    p.add_argument("--shoulder-frame", default=DEFAULT_SHOULDER_FRAME, choices=SHOULDER_FRAMES,
                   help="frame the upper-arm direction is measured in (METHOD.md: neck)")
    return p


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.WARNING, format="preprocess: %(message)s")
    from . import pipeline
    if args.cycles < 1:
        print("preprocess: --cycles must be >= 1", file=sys.stderr)
        return 2
    try:
        names, times, positions = load_robot_gait(args.robot_gait or None)
        opts = dict(allow_fewer=not args.strict_cycles, average=args.average,
                    keep_trace=bool(args.plots))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the same notes are printed from ref.warnings
            if args.files:
                ref = pipeline.preprocess_files(args.files, names, times, positions,
                                                cycles=args.cycles, fmt=args.format,
                                                shoulder_frame=args.shoulder_frame, **opts)
            else:
                ref = pipeline.default_reference(names, times, positions, cycles=args.cycles, **opts)
    except MocapError as exc:
        print(f"preprocess: error: {exc}", file=sys.stderr)
        return 2
    for note in ref.warnings:
        print(f"preprocess: warning: {note}", file=sys.stderr)
    write_output(args.output, ref)
    print(f"wrote {args.output}: {len(ref.times)} points x {len(ref.joint_names)} joints, "
          f"K = {ref.n_cycles}")
    if args.plots:
        from .plots import plot_trace
        for path in plot_trace(ref, times, positions, args.plots):
            print(f"plot {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
