"""Plots and text summaries of optimisation runs (matplotlib, Agg backend)."""
from __future__ import annotations

import pathlib

import numpy as np

#: Joints shown in the trajectory figure (left side; right mirrors it half a cycle later).
PLOT_JOINTS = ("body_joint_1", "lleg_joint_3", "lleg_joint_2", "lleg_joint_4", "lleg_joint_5",
               "lleg_joint_6", "larm_joint_1", "larm_joint_4")
JOINT_LABELS = {"body_joint_1": "waist pitch", "lleg_joint_3": "L hip pitch", "lleg_joint_2": "L hip roll",
                "lleg_joint_4": "L knee", "lleg_joint_5": "L ankle pitch", "lleg_joint_6": "L ankle roll",
                "larm_joint_1": "L shoulder pitch", "larm_joint_4": "L elbow"}


def _pyplot():
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def plot_trajectories(path, joint_names, times, human, initial, optimized, title: str = "") -> pathlib.Path:
    """Human / initial / optimised trajectories (each (T, J), radians) of the main joints, in degrees."""
    plt = _pyplot()
    joints = [j for j in PLOT_JOINTS if j in joint_names]
    fig, axes = plt.subplots(len(joints) // 2 + len(joints) % 2, 2, figsize=(11, 2.2 * ((len(joints) + 1) // 2)),
                             sharex=True, squeeze=False)
    for ax, j in zip(axes.flat, joints):
        k = list(joint_names).index(j)
        ax.plot(times, np.degrees(human[:, k]), color="tab:green", label="human reference")
        ax.plot(times, np.degrees(initial[:, k]), color="tab:gray", ls="--", label="initial (CPG)")
        ax.plot(times, np.degrees(optimized[:, k]), color="tab:blue", label="optimised")
        ax.set_title(JOINT_LABELS.get(j, j), fontsize=9)
        ax.set_ylabel("deg")
        ax.grid(alpha=0.3)
    for ax in axes.flat[len(joints):]:
        ax.axis("off")
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    axes.flat[0].legend(fontsize=8, loc="best")
    if title:
        fig.suptitle(title)
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_alpha_history(path, group_names, alphas, similarities=None, title: str = "") -> pathlib.Path:
    """Change factor per joint group over iterations (the paper's Fig. 6). ``alphas``: (I, G)."""
    plt = _pyplot()
    alphas = np.asarray(alphas, dtype=float).reshape(-1, len(group_names))
    fig, ax = plt.subplots(figsize=(9, 4.5))
    it = np.arange(len(alphas))
    for g, name in enumerate(group_names):
        ax.plot(it, alphas[:, g], label=name, lw=2 if name == "knee" else 1.2)
    if similarities is not None:
        ax.plot(it, similarities, color="black", ls=":", lw=2, label="similarity (Eq. 4)")
    ax.set_xlabel("iteration")
    ax.set_ylabel("change factor alpha")
    ax.set_ylim(-0.02, 1.02)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, ncol=2, loc="upper left")
    if title:
        ax.set_title(title)
    fig.tight_layout()
    path = pathlib.Path(path)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path
