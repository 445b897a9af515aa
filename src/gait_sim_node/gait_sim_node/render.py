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
import pathlib  # noqa: E402
import sys  # noqa: E402
import warnings  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import TYPE_CHECKING, Iterable, Iterator, Optional, Sequence  # noqa: E402

import numpy as np  # noqa: E402

from .method import CONTROL_RATE_HZ, SEQUENCE_CYCLES  # noqa: E402

if TYPE_CHECKING:   # imported lazily at run time: ``--help`` should not load MuJoCo
    import mujoco

    from gait_sim_node.gait import Gait
    from gait_sim_node.trial import RunOutcome, TrialRunner

DEFAULT_OUT = pathlib.Path("out") / "render"
PHASE_NAMES = {0: "standing", 1: "blend in", 2: "gait", 3: "blend out"}
#: First header field of a gait CSV (a HOAP-2 motion file starts with a number instead).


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


def offscreen_gl_missing() -> str:
    """'' if the offscreen GL backend of ``MUJOCO_GL`` (osmesa by default) looks installed, else
    what is missing (for a clear skip or error before MuJoCo fails deep inside the renderer)."""
    import ctypes.util
    backend = os.environ.get("MUJOCO_GL", "osmesa")
    if backend == "osmesa" and ctypes.util.find_library("OSMesa") is None:
        return "MUJOCO_GL=osmesa but libOSMesa is not installed (apt-get install libosmesa6)"
    if backend == "egl" and ctypes.util.find_library("EGL") is None:
        return "MUJOCO_GL=egl but libEGL is not installed"
    return ""


# ----------------------------------------------------------------------------------------------
# Loading gaits
# ----------------------------------------------------------------------------------------------

def load_trajectory_csv(path, control_rate: float = CONTROL_RATE_HZ, n_cycles: int = SEQUENCE_CYCLES) -> "Gait":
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
    if not (isinstance(n_cycles, (int, np.integer)) and n_cycles >= 1):
        raise ValueError(f"n_cycles must be an integer >= 1, got {n_cycles!r}")
    names, table = gait_mod.read_trajectory_csv(path)
    t, q = table[:, 0], table[:, 1:]
    dt = 1.0 / float(control_rate)
    steps = np.diff(t)
    # CSV writers round the times (%.9g here): allow 0.1 % of a step, far below any other rate
    if np.any(np.abs(steps - dt) > 1e-3 * dt):
        raise ValueError(f"{path}: {gait_mod.CSV_TIME_FIELD} must step by 1/{control_rate:g} s (the control rate); "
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
                         cycle_period=T * dt / n_cycles, n_cycles=int(n_cycles), standing=standing,
                         source=f"csv {path.name}")


def load_gait(source: str, control_rate: float = CONTROL_RATE_HZ, n_cycles: int = SEQUENCE_CYCLES,
              what: str = "--gait") -> "Gait":
    """A gait: ``'cpg'`` (default CPG, five cycles), a gait CSV (first header field ``time_s``,
    ``n_cycles`` cycles; see ``load_trajectory_csv``) or a HOAP-2 CSV motion file.
    ``what`` names the option in the error raised for a missing file (ValueError)."""
    from gait_sim_node import gait as gait_mod
    if source == "cpg":
        return gait_mod.cpg_gait(n_cycles=5, control_rate=control_rate)
    path = pathlib.Path(source).expanduser()
    if not path.is_file():
        why = "is not a file" if path.exists() else "does not exist"
        raise ValueError(f"{what} must be 'cpg', a gait CSV ({gait_mod.CSV_TIME_FIELD},<joints>) or a HOAP-2 "
                         f"motion file; {source!r} {why}")
    if gait_mod.is_trajectory_csv(path):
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


def _render_model(width: int, height: int, shadows: bool) -> "mujoco.MjModel":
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
    outcome: "Optional[RunOutcome]"

    def __len__(self) -> int:
        return len(self.front)


def _film(runner: "TrialRunner", candidate: "Gait", width: int, height: int, fps: float, seed: int,
          shadows: bool) -> _Clip:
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


def _save_gif(path: pathlib.Path, frames: Iterable[np.ndarray], frame_period: float) -> None:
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


# ----------------------------------------------------------------------------------------------
# Two gaits side by side (the paper's Fig. 7)
# ----------------------------------------------------------------------------------------------

class RenderWarning(UserWarning):
    """Something optional was skipped (e.g. the MP4 without imageio[ffmpeg]); the CLI prints it."""


def _cells(clip: _Clip, k: int, name: str) -> tuple[np.ndarray, np.ndarray]:
    """Labelled (front, side) views, each (H, W, 3) uint8, of ``clip`` at frame ``k`` of the
    shared timeline. Past its end a clip holds its last frame (labelled FELL if it fell there)."""
    i = min(k, len(clip) - 1)
    fell_here = bool(clip.outcome.fell) and k >= len(clip) - 1
    status = "FELL" if fell_here else PHASE_NAMES.get(clip.phases[i], "")
    t = clip.times[i]
    return (_label(clip.front[i], f"{name} front  t={t:.1f} s  {status}"),
            _label(clip.side[i], f"{name} side  t={t:.1f} s  {status}"))


def _grid(clips: Sequence[_Clip], names: Sequence[str], k: int) -> np.ndarray:
    """(2H, 2W, 3) uint8 frame ``k``: one row (front | side) per clip."""
    return np.concatenate([np.concatenate(_cells(c, k, n), axis=1) for c, n in zip(clips, names)], axis=0)


def _write_comparison_mp4(path: pathlib.Path, frames: Iterator[np.ndarray], fps: float) -> bool:
    """Write (H, W, 3) uint8 frames (even H and W) as MP4 at ``fps`` [frames per second].
    Returns False, after a ``RenderWarning``, if imageio[ffmpeg] is not installed."""
    try:
        import imageio.v2 as imageio
        writer = imageio.get_writer(path, fps=fps)
    except (ImportError, ValueError, RuntimeError, OSError) as exc:
        # ImportError: no imageio; the others: imageio without its ffmpeg plugin/binary
        why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
        warnings.warn(f"compare.mp4 skipped: MP4 needs imageio and imageio-ffmpeg "
                      f"(pip install imageio[ffmpeg]): {why}", RenderWarning, stacklevel=3)
        return False
    with writer:
        for f in frames:
            writer.append_data(f)
    return True


def render_comparison(initial_source: str = "cpg", optimised_source: Optional[str] = None,
                      out_dir=DEFAULT_OUT, cycles: int = 3, width: int = 400, height: int = 300,
                      fps: float = 20.0, snapshots: int = 4, seed: int = 0, noise: float = 0.0,
                      stabilizer: str = "none", labels: Sequence[str] = ("initial", "optimised"),
                      shadows: bool = False, mp4: bool = False, n_cycles: int = 5) -> ComparisonResult:
    """Render the initial and the optimised gait next to each other (the paper's Fig. 7).

    initial_source / optimised_source: ``load_gait`` sources (``'cpg'``, gait CSV, motion file;
    gait CSVs hold ``n_cycles`` cycles). Each gait, repeated to ``cycles`` cycles, is the candidate
    of one trial run of a ``TrialRunner`` whose initial gait is ``cpg_gait()``; both runs use the
    same ``seed``, run-noise scale ``noise`` and ``stabilizer`` (``trial.STABILIZERS``).
    width/height: pixels per view (a grid frame is 2*width x 2*height); fps: frames per simulated
    second; snapshots: number of stills; labels: row names (initial, optimised).
    Writes the ``compare*`` files of the module docstring into ``out_dir``; returns their paths.
    """
    from PIL import Image

    from gait_sim_node import gait as gait_mod
    from gait_sim_node import trial as trial_mod

    _check_options(cycles, fps, width, height)
    if not optimised_source:
        raise ValueError("render_comparison needs the optimised gait (--compare CSV)")
    labels = tuple(str(x) for x in labels)
    if len(labels) != 2:
        raise ValueError(f"labels must be two names (initial, optimised), got {labels!r}")
    stab = trial_mod.stabilizer_config(stabilizer)
    noise_cfg = trial_mod.scaled_noise(noise)
    # load and check both gaits before simulating either: a bad CSV fails in a second, not after
    # the first trial has been filmed
    gaits = [load_gait(initial_source, n_cycles=n_cycles, what="--gait"),
             load_gait(optimised_source, n_cycles=n_cycles, what="--compare")]
    model = _render_model(width, height, shadows)
    runner = trial_mod.TrialRunner(model=model, initial_gait=gait_mod.cpg_gait(), noise=noise_cfg,
                                   stabilizer=stab)
    candidates = [g.repeat(cycles) for g in gaits]
    for name, src, cand in zip(labels, (initial_source, optimised_source), candidates):
        try:
            trial_mod.validate_gait(model, cand, runner.control_rate)
        except ValueError as exc:
            raise ValueError(f"{name} gait {src!r}: {exc}") from None
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)

    clips = [_film(runner, cand, width, height, fps, seed, shadows) for cand in candidates]
    n_frames = max(len(c) for c in clips)
    period = clips[0].every / runner.control_rate       # the same runner and fps: equal for both
    outcomes = tuple(c.outcome for c in clips)
    fell = [(n, o) for n, o in zip(labels, outcomes) if o.fell]
    result = ComparisonResult(gif=out / "compare.gif", frames=n_frames, fell=bool(fell),
                              fall_reason="; ".join(f"{n}: {o.fall_reason}" for n, o in fell),
                              labels=labels, outcomes=outcomes)
    # grid frames are composed on the fly: holding them all would double the memory of the clips
    _save_gif(result.gif, (_grid(clips, labels, k) for k in range(n_frames)), period)

    # stills over the candidate phase; it starts at the same time in both runs (same initial gait
    # and schedule) but may be longer in one of them, so take the frames where either is in it
    in_gait = [k for k in range(n_frames)
               if any(k < len(c) and c.phases[k] == trial_mod.PHASE_CANDIDATE for c in clips)]
    picks = _even_picks(in_gait or list(range(n_frames)), snapshots)
    strip_rows: list = [[] for _ in clips]
    for j, k in enumerate(picks):
        cells = [_cells(c, k, n) for c, n in zip(clips, labels)]
        grid = np.concatenate([np.concatenate(fs, axis=1) for fs in cells], axis=0)
        p = out / f"compare_snapshot_{j}.png"
        Image.fromarray(grid).save(p)
        result.snapshots.append(p)
        for row, (_, side) in zip(strip_rows, cells):
            row.append(side)
    result.filmstrip = out / "compare_filmstrip_side.png"
    strip = np.concatenate([np.concatenate(row, axis=1) for row in strip_rows], axis=0)
    Image.fromarray(strip).save(result.filmstrip)

    if mp4:
        p = out / "compare.mp4"
        # 2H x 2W is always even, as yuv420p needs
        if _write_comparison_mp4(p, (_grid(clips, labels, k) for k in range(n_frames)),
                                 fps=runner.control_rate / clips[0].every):
            result.mp4 = p
    return result


# ----------------------------------------------------------------------------------------------
# Command line
# ----------------------------------------------------------------------------------------------

def build_parser() -> argparse.ArgumentParser:
    from gait_sim_node.trial import STABILIZERS
    p = argparse.ArgumentParser(prog="render", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gait", default="cpg",
                   help="'cpg' (default), a gait CSV (time_s,<joints>) or a HOAP-2 CSV motion file; "
                        "with --compare: the initial gait")
    p.add_argument("--compare", default=None, metavar="CSV",
                   help="optimised gait: render it next to --gait (compare.gif, compare_*.png)")
    p.add_argument("--n-cycles", type=int, default=SEQUENCE_CYCLES,
                   help="gait cycles in a gait CSV given to --gait/--compare (default 5)")
    p.add_argument("--stabilizer", choices=STABILIZERS, default="none",
                   help="trial stabiliser (default none: open loop, as in the paper)")
    p.add_argument("--cycles", type=int, default=3, help="gait cycles to walk (default 3)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default ./out/render)")
    p.add_argument("--width", type=int, default=400, help="pixels per view (default 400)")
    p.add_argument("--height", type=int, default=300, help="pixels (default 300)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per simulated second (default 20)")
    p.add_argument("--snapshots", type=int, default=4, help="number of PNG stills (default 4)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--noise", type=float, default=0.0, help="run-noise scale (default 0: deterministic)")
    p.add_argument("--shadows", action="store_true", help="shadows and floor reflection (slow on OSMesa)")
    p.add_argument("--mp4", action="store_true",
                   help="also write walk.mp4 / compare.mp4 (needs imageio[ffmpeg])")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    try:
        from rclpy.utilities import remove_ros_args
        argv = remove_ros_args(list(sys.argv if argv is None else ["render", *argv]))[1:]
    except ImportError:   # usable without ROS too
        argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", RenderWarning)
            if args.compare is not None:
                res = render_comparison(args.gait, args.compare, out_dir=args.out, cycles=args.cycles,
                                        width=args.width, height=args.height, fps=args.fps,
                                        snapshots=args.snapshots, seed=args.seed, noise=args.noise,
                                        stabilizer=args.stabilizer, shadows=args.shadows, mp4=args.mp4,
                                        n_cycles=args.n_cycles)
            else:
                res = render_gait(args.gait, cycles=args.cycles, out_dir=args.out, width=args.width,
                                  height=args.height, fps=args.fps, n_snapshots=args.snapshots,
                                  seed=args.seed, noise=args.noise, shadows=args.shadows, mp4=args.mp4,
                                  stabilizer=args.stabilizer, n_cycles=args.n_cycles)
    except (ValueError, RuntimeError, OSError) as exc:
        print(f"render: {exc}", file=sys.stderr)
        return 2
    for w in caught:
        if issubclass(w.category, RenderWarning):
            print(f"render: warning: {w.message}", file=sys.stderr)
        else:   # not ours: as Python would have shown it
            warnings.showwarning(w.message, w.category, w.filename, w.lineno)
    if res.fell:
        print(f"render: note: the robot fell ({res.fall_reason}); the pictures show it", file=sys.stderr)
    for path in res.paths():
        print(pathlib.Path(path).resolve())
    return 0


if __name__ == "__main__":
    sys.exit(main())
