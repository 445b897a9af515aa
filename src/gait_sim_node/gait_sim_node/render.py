"""Offscreen pictures of a gait: ``ros2 run gait_sim_node render [options]``.

Simulates the robot walking the gait (one trial run of ``trial.TrialRunner``: stand, walk into the
gait, ``--cycles`` cycles of it, walk out, stand) and renders it from two cameras that follow the
robot's torso (the model's ``front`` and ``side`` trackcom cameras; a tracking camera on the root
body if the model has none):

* ``<out>/walk.gif``             animated GIF, front | side side by side, ``--fps`` frames per
                                 simulated second (real-time playback)
* ``<out>/walk.mp4``             the same as MP4, only with ``--mp4`` and imageio[ffmpeg] installed
* ``<out>/snapshot_<k>.png``     ``--snapshots`` stills (front | side) evenly spread over the
                                 gait's executed cycles (phase 2)
* ``<out>/filmstrip_side.png``   the side-view stills in one row (the picture for a paper)

``--gait`` is ``cpg`` (the CPG gait), a gait CSV (header ``time_s,<HOAP-2 joint names>``, one row
per control sample in radians, ``--n-cycles`` gait cycles; the optimiser's and the ``preprocess``
CLI's format) or a HOAP-2 motion file.

``--compare CSV`` renders the paper's Fig. 7 instead: the initial gait (``--gait``) and the
optimised gait (CSV) next to each other. Each is walked, as the candidate, in its own trial run
from the CPG initial gait (same seed, noise and ``--stabilizer`` for both), and

* ``<out>/compare.gif``                2x2 grid per frame: initial (front | side) on top, optimised
                                       (front | side) below, on one simulated clock; a trial that
                                       fell (or ended) earlier holds its last frame, labelled FELL
* ``<out>/compare.mp4``                the same as MP4, only with ``--mp4`` (skipped with a warning
                                       if imageio[ffmpeg] is missing)
* ``<out>/compare_snapshot_<k>.png``   ``--snapshots`` 2x2 stills evenly spread over the
                                       candidate phase (phase 2)
* ``<out>/compare_filmstrip_side.png`` two rows (initial, optimised) of side-view stills at the
                                       snapshot times

Rendering is offscreen through MuJoCo's ``mujoco.Renderer``: ``MUJOCO_GL=osmesa`` (software,
the default here, needs libosmesa6) or ``MUJOCO_GL=egl`` if set in the environment. OSMesa is slow
with shadows and reflections (~0.2 s per 480x360 frame vs ~0.03 s without), so both are off unless
``--shadows`` is given. The written paths are printed, one per line. Bad input (missing file, bad
CSV, bad option) is one line on stderr and exit status 2.
"""
from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported: choose before importing it.
os.environ.setdefault("MUJOCO_GL", "osmesa")

import argparse  # noqa: E402
import csv  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Iterator, Optional, Sequence  # noqa: E402

import numpy as np  # noqa: E402

DEFAULT_OUT = pathlib.Path("out") / "render"
PHASE_NAMES = {0: "standing", 1: "blend in", 2: "gait", 3: "blend out"}
#: First header field of a gait CSV (a HOAP-2 motion file starts with a number instead).
CSV_TIME_FIELD = "time_s"


@dataclass
class RenderResult:
    """Paths written by ``render_gait`` and what was rendered."""

    gif: pathlib.Path
    snapshots: list = field(default_factory=list)
    filmstrip: Optional[pathlib.Path] = None
    mp4: Optional[pathlib.Path] = None
    frames: int = 0
    fell: bool = False
    fall_reason: str = ""

    def paths(self) -> list:
        out = [self.gif, *self.snapshots]
        if self.filmstrip is not None:
            out.append(self.filmstrip)
        if self.mp4 is not None:
            out.append(self.mp4)
        return out


@dataclass
class ComparisonResult(RenderResult):
    """Paths written by ``render_comparison``. ``fell`` is True if either trial fell;
    ``fall_reason`` names the trials that fell (``"<label>: <reason>"``, ``"; "``-joined).
    labels: the two row labels (initial, optimised); outcomes: their ``trial.RunOutcome``s."""

    labels: tuple = ()
    outcomes: tuple = ()


# ----------------------------------------------------------------------------------------------
# Loading gaits
# ----------------------------------------------------------------------------------------------

def is_trajectory_csv(path) -> bool:
    """True if the file's first header field is ``time_s`` (a gait CSV); a HOAP-2 motion file
    starts with its numeric sampling period instead."""
    with open(path, "r", newline="", encoding="utf-8-sig") as fh:
        first = fh.readline()
    return first.split(",", 1)[0].strip() == CSV_TIME_FIELD


def _read_csv_table(path: pathlib.Path) -> tuple[list[str], np.ndarray]:
    """(joint names (J,), table (T, 1 + J) float: time [s], angles [rad]) of a gait CSV.

    Raises ValueError naming the file, line and problem: header not ``time_s,...``, no / empty /
    unknown / duplicate joint names, ragged rows, non-numeric or non-finite values, < 2 rows."""
    from gait_sim_node.model import ALL_JOINTS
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


def load_trajectory_csv(path, control_rate: float = 100.0, n_cycles: int = 5):
    """A ``gait.Gait`` from a gait CSV: header ``time_s,<joint names>`` (a subset of
    ``model.ALL_JOINTS``), one row per control sample, angles in radians, times in seconds
    stepping by 1/``control_rate`` [Hz] (any start; the gait's times start at 0).

    The trajectory holds ``n_cycles`` gait cycles: cycle_period = T / (n_cycles control_rate) [s]
    for T rows. The gait spans the 21 ``WALKING_JOINTS`` (plus any held joint the CSV has, in
    ``ALL_JOINTS`` order); ``standing`` is the CPG's standing pose by joint name, and walking joints
    the CSV lacks are held at it throughout. Raises ValueError naming the problem.
    """
    from gait_sim_node import gait as gait_mod
    from gait_sim_node.model import ALL_JOINTS, WALKING_JOINTS

    path = pathlib.Path(path)
    if not (isinstance(n_cycles, int) and n_cycles >= 1):
        raise ValueError(f"n_cycles must be an integer >= 1, got {n_cycles!r}")
    names, table = _read_csv_table(path)
    t, q = table[:, 0], table[:, 1:]
    dt = 1.0 / float(control_rate)
    steps = np.diff(t)
    # CSV writers round the times (%.9g here): allow 0.1 % of a step, far below any other rate
    if np.any(np.abs(steps - dt) > 1e-3 * dt):
        raise ValueError(f"{path}: {CSV_TIME_FIELD} must step by 1/{control_rate:g} s (the control rate); "
                         f"found steps of {steps.min():.6g} to {steps.max():.6g} s")
    T = len(t)
    if T % n_cycles:
        raise ValueError(f"{path}: {T} rows are not {n_cycles} whole gait cycles (set n_cycles / --n-cycles)")
    # held joints have no CPG value: 0 rad, the value TrialRunner holds them at
    cpg_stand = dict(zip(WALKING_JOINTS, gait_mod.cpg_standing()))
    out_names = tuple(n for n in ALL_JOINTS if n in WALKING_JOINTS or n in names)
    standing = np.array([cpg_stand.get(n, 0.0) for n in out_names])
    positions = np.tile(standing, (T, 1))
    for k, n in enumerate(names):
        positions[:, out_names.index(n)] = q[:, k]
    return gait_mod.Gait(joint_names=out_names, times=np.arange(T) * dt, positions=positions,
                         cycle_period=T * dt / n_cycles, n_cycles=n_cycles, standing=standing,
                         source=f"csv {path.name}")


def load_gait(source: str, control_rate: float = 100.0, n_cycles: int = 5, what: str = "--gait"):
    """A gait: ``'cpg'`` (default CPG, five cycles), a gait CSV (first header field ``time_s``,
    ``n_cycles`` cycles; see ``load_trajectory_csv``) or a HOAP-2 CSV motion file.
    ``what`` names the option in the error raised for a missing file (ValueError)."""
    from gait_sim_node import gait as gait_mod
    if source == "cpg":
        return gait_mod.cpg_gait(n_cycles=5, control_rate=control_rate)
    path = pathlib.Path(source).expanduser()
    if not path.is_file():
        raise ValueError(f"{what} must be 'cpg', a gait CSV ({CSV_TIME_FIELD},<joints>) or a HOAP-2 "
                         f"motion file; {source!r} does not exist")
    if is_trajectory_csv(path):
        return load_trajectory_csv(path, control_rate=control_rate, n_cycles=n_cycles)
    return gait_mod.load_motion_file(path, control_rate=control_rate)


# ----------------------------------------------------------------------------------------------
# Simulating and grabbing frames (shared by render_gait and render_comparison)
# ----------------------------------------------------------------------------------------------

def _cameras(model):
    """Two camera specs (front, side) for ``Renderer.update_scene``: model camera names when the
    model has ``front``/``side`` cameras, else tracking ``MjvCamera``s on the root body."""
    import mujoco
    names = {model.camera(i).name for i in range(model.ncam)}
    if {"front", "side"} <= names:
        return {"front": "front", "side": "side"}
    cams = {}
    # azimuth 180: looking along -x at the robot's face; 90: from its right side (-y), along +y
    for view, az in (("front", 180.0), ("side", 90.0)):
        cam = mujoco.MjvCamera()
        cam.type = mujoco.mjtCamera.mjCAMERA_TRACKING
        cam.trackbodyid = 1
        cam.distance, cam.azimuth, cam.elevation = 0.9, az, -10.0
        cams[view] = cam
    return cams


def _label(img: np.ndarray, text: str) -> np.ndarray:
    """Write ``text`` into the top-left corner of an (H, W, 3) uint8 image (Pillow)."""
    from PIL import Image, ImageDraw
    im = Image.fromarray(img)
    d = ImageDraw.Draw(im)
    d.rectangle([0, 0, 7 * len(text) + 8, 16], fill=(0, 0, 0))
    d.text((4, 2), text, fill=(255, 255, 255))
    return np.asarray(im)


def _check_options(cycles: int, fps: float, width: int, height: int) -> None:
    """ValueError naming the command-line option if cycles, fps [frames per simulated second] or
    the view size [pixels] is out of range."""
    if cycles < 1:
        raise ValueError("--cycles must be >= 1")
    if not 0 < fps <= 100.0:
        raise ValueError("--fps must be in (0, 100] (frames per simulated second)")
    if width < 16 or height < 16:
        raise ValueError("--width/--height must be >= 16 pixels")


def _render_model(width: int, height: int, shadows: bool):
    """The scene model set up for offscreen views of width x height pixels."""
    from gait_sim_node import model as model_mod
    model = model_mod.load_model()
    # the offscreen framebuffer must be at least the image size
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    if shadows:
        model.vis.quality.shadowsize = 1024     # 4096 (MuJoCo's default) costs ~0.6 s/frame on OSMesa
    return model


@dataclass
class _Clip:
    """Unlabelled frames of one simulated trial run.

    front, side: F views each (H, W, 3) uint8; phases: F trial phases (``trial.PHASE_*``);
    times: F times [s since the run started]; every: control samples per frame;
    outcome: the run's ``trial.RunOutcome``.
    """

    front: list
    side: list
    phases: list
    times: list
    every: int
    outcome: object

    def __len__(self) -> int:
        return len(self.front)


def _film(runner, candidate, width: int, height: int, fps: float, seed: int, shadows: bool) -> _Clip:
    """Run ``candidate`` once on ``runner`` (seeded by ``seed``) and grab the front and side views
    at ``fps`` frames per simulated second, width x height pixels each. Raises RuntimeError if no
    frame was grabbed."""
    import mujoco
    every = max(1, int(round(runner.control_rate / fps)))
    cams = _cameras(runner.model)
    clip = _Clip(front=[], side=[], phases=[], times=[], every=every, outcome=None)

    renderer = mujoco.Renderer(runner.model, height=height, width=width)
    try:
        def grab(view):
            renderer.update_scene(runner.data, camera=cams[view])
            flags = renderer.scene.flags
            flags[mujoco.mjtRndFlag.mjRND_SHADOW] = bool(shadows)
            flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = bool(shadows)
            return renderer.render()

        count = [0]

        def on_sample(s):
            i = count[0]
            count[0] += 1
            if i % every:
                return
            clip.front.append(grab("front"))
            clip.side.append(grab("side"))
            clip.phases.append(int(s.phase))
            clip.times.append(float(s.time))

        clip.outcome = runner.run(candidate, repetitions=1, seed=seed, on_sample=on_sample)[0]
    finally:
        renderer.close()    # explicitly: PyOpenGL errors out of __del__ at interpreter exit otherwise
    if not clip.front:
        raise RuntimeError("no frames were rendered")
    return clip


def _save_gif(path: pathlib.Path, frames, frame_period: float) -> None:
    """Write (H, W, 3) uint8 frames (any iterable) as a looping GIF, ``frame_period`` [s] apart."""
    from PIL import Image
    # 128 colours without dithering: the flat rendered surfaces compress ~3x better than with
    # Pillow's default dithered palette, at no visible cost. Quantised one by one so that only the
    # palette images (1 byte per pixel) are held.
    gif_frames = [Image.fromarray(f).quantize(colors=128, method=Image.Quantize.FASTOCTREE,
                                              dither=Image.Dither.NONE) for f in frames]
    # GIF frame durations are whole centiseconds in most viewers: round to 10 ms
    duration = int(round(1000.0 * frame_period / 10.0)) * 10
    gif_frames[0].save(path, save_all=True, append_images=gif_frames[1:], duration=max(duration, 20),
                       loop=0)


def _even_picks(indices: Sequence[int], n: int) -> list:
    """``n`` (at least 1, at most len(indices)) entries of ``indices`` evenly spread, ends included."""
    n = max(1, min(int(n), len(indices)))
    return [indices[int(round(j))] for j in np.linspace(0, len(indices) - 1, n)]


# ----------------------------------------------------------------------------------------------
# One gait
# ----------------------------------------------------------------------------------------------

def render_gait(gait_source: str = "cpg", cycles: int = 3, out_dir=DEFAULT_OUT, width: int = 400,
                height: int = 300, fps: float = 20.0, n_snapshots: int = 4, seed: int = 0,
                noise: float = 0.0, shadows: bool = False, mp4: bool = False,
                stabilizer: str = "none", n_cycles: int = 5) -> RenderResult:
    """Simulate ``cycles`` cycles of the gait and render front and side views.

    width/height: pixels per view; fps: frames per simulated second (<= the 100 Hz control rate);
    noise: scale of the trial runner's run noise (0 = deterministic pictures), seeded by ``seed``;
    stabilizer: ``trial.STABILIZERS`` name; n_cycles: cycles in a gait CSV (``load_gait``).
    Returns the written paths (see the module docstring).
    """
    from PIL import Image

    from gait_sim_node import trial as trial_mod
    from gait_sim_node.trial import scaled_noise

    _check_options(cycles, fps, width, height)
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gait = load_gait(gait_source, n_cycles=n_cycles)
    model = _render_model(width, height, shadows)
    runner = trial_mod.TrialRunner(model=model, initial_gait=gait, noise=scaled_noise(noise),
                                   timing=trial_mod.TrialTiming.for_gait(gait),
                                   stabilizer=trial_mod.stabilizer_config(stabilizer))
    clip = _film(runner, gait.repeat(cycles), width, height, fps, seed, shadows)
    outcome = clip.outcome
    frames = []            # (H, 2W, 3) uint8, front | side
    for front, side, phase, t in zip(clip.front, clip.side, clip.phases, clip.times):
        front = _label(front, f"front  t={t:5.2f}s  {PHASE_NAMES.get(phase, '')}")
        side = _label(side, f"side  t={t:5.2f}s")
        frames.append(np.concatenate([front, side], axis=1))
    phases, every = clip.phases, clip.every
    del clip               # the unlabelled views: W*H*6 bytes per frame

    gif = out / "walk.gif"
    _save_gif(gif, frames, every / runner.control_rate)
    result = RenderResult(gif=gif, frames=len(frames), fell=bool(outcome.fell),
                          fall_reason=outcome.fall_reason)

    # stills: evenly over the executed gait cycles (or over the whole run if the robot fell early)
    gait_idx = [k for k, p in enumerate(phases) if p == trial_mod.PHASE_CANDIDATE] or list(range(len(frames)))
    picks = _even_picks(gait_idx, n_snapshots)
    for j, k in enumerate(picks):
        p = out / f"snapshot_{j}.png"
        Image.fromarray(frames[k]).save(p)
        result.snapshots.append(p)
    strip = np.concatenate([frames[k][:, width:] for k in picks], axis=1)
    result.filmstrip = out / "filmstrip_side.png"
    Image.fromarray(strip).save(result.filmstrip)

    if mp4:
        try:
            import imageio.v2 as imageio
        except ImportError as exc:
            raise RuntimeError("--mp4 needs imageio and imageio-ffmpeg (pip install imageio[ffmpeg])") from exc
        result.mp4 = out / "walk.mp4"
        # even sizes for yuv420p
        h2, w2 = frames[0].shape[0] // 2 * 2, frames[0].shape[1] // 2 * 2
        imageio.mimsave(result.mp4, [f[:h2, :w2] for f in frames], fps=runner.control_rate / every)
    return result
