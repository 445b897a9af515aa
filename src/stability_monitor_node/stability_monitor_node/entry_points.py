"""The console scripts of stability_monitor_node (setup.py ``entry_points``), light on purpose.

A console script imports the module it names before it calls anything in it. This module
imports nothing heavy, so the executable has its Ctrl-C handling in place before rclpy or the
node module are imported (``gait_sim_node.spin.launch``, issue 10).
"""
import sys

from gait_sim_node.spin import launch


def monitor() -> int:
    """``ros2 run stability_monitor_node monitor``: :func:`stability_monitor_node.monitor_node.main`."""
    return launch("stability_monitor_node.monitor_node:main")


def calibrate() -> int:
    """``ros2 run stability_monitor_node calibrate``: moved to gait_optimizer_node (it needs the
    optimiser's blend, Eq. 3, and the human reference, which this package must not import)."""
    print("ros2 run stability_monitor_node calibrate: moved; run `ros2 run gait_optimizer_node calibrate`",
          file=sys.stderr)
    return 2
