"""PNG plots of the preprocessing stages, human vs robot, one panel per joint (matplotlib Agg)."""
from __future__ import annotations

import pathlib

import numpy as np


def _grid(names, title):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    n = len(names)
    cols = 4
    rows = int(np.ceil(n / cols))
    fig, axes = plt.subplots(rows, cols, figsize=(4.2 * cols, 2.4 * rows), squeeze=False)
    fig.suptitle(title)
    for k, ax in enumerate(axes.flat):
        if k >= n:
            ax.axis("off")
            continue
        ax.set_title(names[k], fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(alpha=0.3)
    return fig, axes.flat


def _save(fig, path):
    import matplotlib.pyplot as plt
    # fixed margins: tight_layout measures every tick label and dominates the run time
    fig.subplots_adjust(left=0.05, right=0.985, bottom=0.05, top=0.93, hspace=0.75, wspace=0.25)
    fig.savefig(path, dpi=80)
    plt.close(fig)
    return path


def plot_trace(reference, robot_times, robot_positions, out_dir) -> list:
    """Write the stage plots of a Reference made with ``keep_trace=True``.

    robot_times (T,) s, robot_positions (T, J) rad in ``reference.joint_names`` order.
    Files (degrees on the y axes): 1_retargeted.png (each recording, knee swing peaks marked),
    2_segments_dtw.png (segmented K-cycle sequences on a 0..K cycle axis and their DTW
    average), 3_symmetry.png (before / after), 4_fourier.png (before / after Eq. 2),
    5_final_vs_robot.png (human reference vs robot gait on the robot's time axis).
    Returns the list of written paths.
    """
    tr = reference.trace
    if tr is None:
        raise ValueError("reference has no trace (use keep_trace=True)")
    out = pathlib.Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    names = list(tr["joint_names"])
    K = reference.n_cycles
    deg = np.degrees
    paths = []

    fig, axes = _grid(names, "1. retargeted human joint angles (deg) per recording; x = knee swing peaks")
    axes = list(axes)
    for rec, peaks in zip(tr["retargeted"], tr["peaks"]):
        cols = [rec.joint_names.index(j) for j in names]
        for k, c in enumerate(cols):
            line, = axes[k].plot(rec.times, deg(rec.angles[:, c]), lw=0.8,
                                 label=pathlib.Path(rec.source).name)
            if names[k].endswith("leg_joint_4") and names[k].startswith("l"):
                axes[k].plot(rec.times[peaks], deg(rec.angles[peaks, c]), "x", color=line.get_color())
    axes[0].legend(fontsize=6)
    paths.append(_save(fig, out / "1_retargeted.png"))

    fig, axes = _grid(names, f"2. segmented {K}-cycle sequences (thin) and DTW average (black), deg")
    axes = list(axes)
    for seg in tr["segments"]:
        x = np.arange(len(seg)) / len(seg) * K
        for k in range(len(names)):
            axes[k].plot(x, deg(seg[:, k]), lw=0.6, alpha=0.7)
    avg = tr["averaged"]
    x = np.arange(len(avg)) / len(avg) * K
    for k in range(len(names)):
        axes[k].plot(x, deg(avg[:, k]), color="k", lw=1.4)
        axes[k].set_xlabel("gait cycles", fontsize=7)
    paths.append(_save(fig, out / "2_segments_dtw.png"))

    for fname, title, before, after in (
            ("3_symmetry.png", "3. left/right symmetry: before (grey) / after (blue), deg",
             tr["averaged"], tr["symmetric"]),
            ("4_fourier.png", "4. Fourier regularisation Eq. 2: before (grey) / after (blue), deg",
             tr["symmetric"], tr["regular"])):
        fig, axes = _grid(names, title)
        axes = list(axes)
        x = np.arange(len(before)) / len(before) * K
        for k in range(len(names)):
            axes[k].plot(x, deg(before[:, k]), color="0.6", lw=1.0)
            axes[k].plot(x, deg(after[:, k]), color="tab:blue", lw=1.0)
            axes[k].set_xlabel("gait cycles", fontsize=7)
        paths.append(_save(fig, out / fname))

    allnames = list(reference.joint_names)
    fig, axes = _grid(allnames, "5. human reference (blue) vs robot gait (red) on the robot's time axis, deg")
    axes = list(axes)
    for k in range(len(allnames)):
        axes[k].plot(robot_times, deg(robot_positions[:, k]), color="tab:red", lw=1.0)
        axes[k].plot(reference.times, deg(reference.positions[:, k]), color="tab:blue", lw=1.0)
        axes[k].set_xlabel("s", fontsize=7)
    rp = tr.get("robot_peaks")
    if rp is not None and "lleg_joint_4" in allnames:
        k = allnames.index("lleg_joint_4")
        for t in np.asarray(robot_times)[rp]:
            axes[k].axvline(t, color="k", lw=0.5, ls=":")
    paths.append(_save(fig, out / "5_final_vs_robot.png"))
    return paths
