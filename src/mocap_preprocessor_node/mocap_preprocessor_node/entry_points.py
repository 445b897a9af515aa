"""The console scripts of mocap_preprocessor_node (setup.py ``entry_points``), light on purpose.

A console script imports the module it names before it calls anything in it. These functions'
module imports nothing heavy, so each executable has its Ctrl-C handling in place before SciPy,
rclpy or the node module are imported (``gait_sim_node.spin.launch`` / ``launch_cli``, issue 10).
"""
from gait_sim_node.spin import launch, launch_cli


def preprocessor() -> int:
    """``ros2 run mocap_preprocessor_node preprocessor``: :func:`mocap_preprocessor_node.preprocessor_node.main`."""
    return launch("mocap_preprocessor_node.preprocessor_node:main")


def preprocess() -> int:
    """``ros2 run mocap_preprocessor_node preprocess``: :func:`mocap_preprocessor_node.cli.main`."""
    return launch_cli("mocap_preprocessor_node.cli:main", "preprocess")
