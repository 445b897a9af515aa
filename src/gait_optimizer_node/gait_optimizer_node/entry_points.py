"""The console scripts of gait_optimizer_node (setup.py ``entry_points``), light on purpose.

A console script imports the module it names before it calls anything in it. This module
imports nothing heavy, so each executable has its Ctrl-C handling in place before rclpy, MuJoCo
or its own module are imported (issue 10):

- the node executables go through ``gait_sim_node.spin.launch`` (flag-only handlers, then
  ``run_main``'s clean shutdown);
- the command-line tools through ``gait_sim_node.spin.launch_cli`` (one line, exit code 130).
"""
from gait_sim_node.spin import launch, launch_cli


def optimizer() -> int:
    """``ros2 run gait_optimizer_node optimizer``: :func:`gait_optimizer_node.optimizer_node.main`."""
    return launch("gait_optimizer_node.optimizer_node:main")


def graph() -> int:
    """``ros2 run gait_optimizer_node graph``: :func:`gait_optimizer_node.graph.main`."""
    return launch("gait_optimizer_node.graph:main")


def optimize() -> int:
    """``ros2 run gait_optimizer_node optimize``: :func:`gait_optimizer_node.optimize_client.main`."""
    return launch_cli("gait_optimizer_node.optimize_client:main", "optimize")


def replay() -> int:
    """``ros2 run gait_optimizer_node replay`` (DESIGN.md's name; also ``ros2 run gait_recorder
    replay``): :func:`gait_recorder.replay.main`."""
    return launch_cli("gait_recorder.replay:main", "replay")


def experiment() -> int:
    """``ros2 run gait_optimizer_node experiment``: :func:`gait_optimizer_node.experiment.main`."""
    return launch_cli("gait_optimizer_node.experiment:main", "experiment")


def margin() -> int:
    """``ros2 run gait_optimizer_node margin``: :func:`gait_optimizer_node.margin.main`."""
    return launch_cli("gait_optimizer_node.margin:main", "margin")


def bag_info() -> int:
    """``ros2 run gait_optimizer_node bag_info`` (also ``ros2 run gait_recorder bag_info``):
    :func:`gait_recorder.bag_info.main`."""
    return launch_cli("gait_recorder.bag_info:main", "bag_info")


def calibrate() -> int:
    """``ros2 run gait_optimizer_node calibrate``: :func:`gait_optimizer_node.calibrate.main`."""
    return launch_cli("gait_optimizer_node.calibrate:main", "calibrate")
