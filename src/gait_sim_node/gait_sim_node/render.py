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

Rendering is offscreen through MuJoCo's ``mujoco.Renderer``: ``MUJOCO_GL=osmesa`` (software,
the default here, needs libosmesa6) or ``MUJOCO_GL=egl`` if set in the environment. OSMesa is slow
with shadows and reflections (~0.2 s per 480x360 frame vs ~0.03 s without), so both are off unless
``--shadows`` is given. The written paths are printed, one per line.
"""
from __future__ import annotations

import os

# MuJoCo picks its OpenGL backend when it is first imported: choose before importing it.
os.environ.setdefault("MUJOCO_GL", "osmesa")

import argparse  # noqa: E402
import pathlib  # noqa: E402
import sys  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402
from typing import Optional, Sequence  # noqa: E402

import numpy as np  # noqa: E402

DEFAULT_OUT = pathlib.Path("out") / "render"
PHASE_NAMES = {0: "standing", 1: "blend in", 2: "gait", 3: "blend out"}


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


def load_gait(source: str, control_rate: float = 100.0):
    """The initial gait: ``'cpg'`` (default CPG, five cycles) or a HOAP-2 CSV motion file."""
    from gait_sim_node import gait as gait_mod
    if source == "cpg":
        return gait_mod.cpg_gait(n_cycles=5, control_rate=control_rate)
    path = pathlib.Path(source).expanduser()
    if not path.is_file():
        raise ValueError(f"--gait must be 'cpg' or a HOAP-2 CSV motion file; {source!r} does not exist")
    return gait_mod.load_motion_file(path, control_rate=control_rate)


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


def render_gait(gait_source: str = "cpg", cycles: int = 3, out_dir=DEFAULT_OUT, width: int = 400,
                height: int = 300, fps: float = 20.0, n_snapshots: int = 4, seed: int = 0,
                noise: float = 0.0, shadows: bool = False, mp4: bool = False) -> RenderResult:
    """Simulate ``cycles`` cycles of the gait and render front and side views.

    width/height: pixels per view; fps: frames per simulated second (<= the 100 Hz control rate);
    noise: scale of the trial runner's run noise (0 = deterministic pictures), seeded by ``seed``.
    Returns the written paths (see the module docstring).
    """
    import mujoco
    from PIL import Image

    from gait_sim_node import model as model_mod
    from gait_sim_node import trial as trial_mod
    from gait_sim_node.trial import scaled_noise

    if cycles < 1:
        raise ValueError("--cycles must be >= 1")
    if not 0 < fps <= 100.0:
        raise ValueError("--fps must be in (0, 100] (frames per simulated second)")
    if width < 16 or height < 16:
        raise ValueError("--width/--height must be >= 16 pixels")
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    gait = load_gait(gait_source)
    model = model_mod.load_model()
    # the offscreen framebuffer must be at least the image size
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, height)
    if shadows:
        model.vis.quality.shadowsize = 1024     # 4096 (MuJoCo's default) costs ~0.6 s/frame on OSMesa
    runner = trial_mod.TrialRunner(model=model, initial_gait=gait, noise=scaled_noise(noise),
                                   timing=trial_mod.TrialTiming.for_gait(gait))
    every = max(1, int(round(runner.control_rate / fps)))
    cams = _cameras(model)
    frames: list = []            # (H, 2W, 3) uint8, front | side
    phases: list = []
    times: list = []

    renderer = mujoco.Renderer(model, height=height, width=width)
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
            front = _label(grab("front"), f"front  t={s.time:5.2f}s  {PHASE_NAMES.get(s.phase, '')}")
            side = _label(grab("side"), f"side  t={s.time:5.2f}s")
            frames.append(np.concatenate([front, side], axis=1))
            phases.append(int(s.phase))
            times.append(float(s.time))

        outcome = runner.run(gait.repeat(cycles), repetitions=1, seed=seed, on_sample=on_sample)[0]
    finally:
        renderer.close()    # explicitly: PyOpenGL errors out of __del__ at interpreter exit otherwise

    if not frames:
        raise RuntimeError("no frames were rendered")
    gif = out / "walk.gif"
    images = [Image.fromarray(f) for f in frames]
    # GIF frame durations are whole centiseconds in most viewers: round to 10 ms
    duration = int(round(1000.0 * every / runner.control_rate / 10.0)) * 10
    # 128 colours without dithering: the flat rendered surfaces compress ~3x better than with
    # Pillow's default dithered palette, at no visible cost
    gif_frames = [im.quantize(colors=128, method=Image.Quantize.FASTOCTREE, dither=Image.Dither.NONE)
                  for im in images]
    gif_frames[0].save(gif, save_all=True, append_images=gif_frames[1:], duration=max(duration, 20),
                       loop=0)
    result = RenderResult(gif=gif, frames=len(frames), fell=bool(outcome.fell),
                          fall_reason=outcome.fall_reason)

    # stills: evenly over the executed gait cycles (or over the whole run if the robot fell early)
    gait_idx = [k for k, p in enumerate(phases) if p == trial_mod.PHASE_CANDIDATE] or list(range(len(frames)))
    n = max(1, min(int(n_snapshots), len(gait_idx)))
    picks = [gait_idx[int(round(j))] for j in np.linspace(0, len(gait_idx) - 1, n)]
    for j, k in enumerate(picks):
        p = out / f"snapshot_{j}.png"
        images[k].save(p)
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="render", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--gait", default="cpg", help="'cpg' (default) or a HOAP-2 CSV motion file")
    p.add_argument("--cycles", type=int, default=3, help="gait cycles to walk (default 3)")
    p.add_argument("--out", default=str(DEFAULT_OUT), help="output directory (default ./out/render)")
    p.add_argument("--width", type=int, default=400, help="pixels per view (default 400)")
    p.add_argument("--height", type=int, default=300, help="pixels (default 300)")
    p.add_argument("--fps", type=float, default=20.0, help="frames per simulated second (default 20)")
    p.add_argument("--snapshots", type=int, default=4, help="number of PNG stills (default 4)")
    p.add_argument("--seed", type=int, default=0, help="noise seed (default 0)")
    p.add_argument("--noise", type=float, default=0.0, help="run-noise scale (default 0: deterministic)")
    p.add_argument("--shadows", action="store_true", help="shadows and floor reflection (slow on OSMesa)")
    p.add_argument("--mp4", action="store_true", help="also write walk.mp4 (needs imageio[ffmpeg])")
    return p


def main(argv: Optional[Sequence[str]] = None) -> int:
    try:
        from rclpy.utilities import remove_ros_args
        argv = remove_ros_args(list(sys.argv if argv is None else ["render", *argv]))[1:]
    except ImportError:   # usable without ROS too
        argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    try:
        res = render_gait(args.gait, cycles=args.cycles, out_dir=args.out, width=args.width,
                          height=args.height, fps=args.fps, n_snapshots=args.snapshots, seed=args.seed,
                          noise=args.noise, shadows=args.shadows, mp4=args.mp4)
    except (ValueError, RuntimeError) as exc:
        print(f"render: {exc}", file=sys.stderr)
        return 2
    if res.fell:
        print(f"render: note: the robot fell ({res.fall_reason}); the pictures show it", file=sys.stderr)
    for path in res.paths():
        print(pathlib.Path(path).resolve())
    return 0


if __name__ == "__main__":
    sys.exit(main())
