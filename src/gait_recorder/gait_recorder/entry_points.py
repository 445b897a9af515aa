"""The console scripts of gait_recorder (setup.py ``entry_points``), light on purpose: each tool
has its Ctrl-C handling in place (``gait_sim_node.spin.launch_cli``) before rclpy, rosbags or its
own module are imported. gait_optimizer_node keeps ``replay`` and ``bag_info`` under its own name
too (DESIGN.md's executables), through these same modules."""
from gait_sim_node.spin import launch_cli


def replay() -> int:
    """``ros2 run gait_recorder replay``: :func:`gait_recorder.replay.main`."""
    return launch_cli("gait_recorder.replay:main", "replay")


def bag_info() -> int:
    """``ros2 run gait_recorder bag_info``: :func:`gait_recorder.bag_info.main`."""
    return launch_cli("gait_recorder.bag_info:main", "bag_info")
