"""The console scripts of gait_sim_node (setup.py ``entry_points``), light on purpose.

A console script imports the module it names before it calls anything in it. These functions'
module imports nothing heavy, so each executable has its Ctrl-C handling in place before MuJoCo,
rclpy or the node module are imported (``gait_sim_node.spin.launch`` / ``launch_cli``, issue 10).
"""
from gait_sim_node.spin import launch, launch_cli


def sim() -> int:
    """``ros2 run gait_sim_node sim``: :func:`gait_sim_node.sim_node.main`."""
    return launch("gait_sim_node.sim_node:main")


def render() -> int:
    """``ros2 run gait_sim_node render``: :func:`gait_sim_node.render.main`."""
    return launch_cli("gait_sim_node.render:main", "render", headless=False)   # it picks its own MUJOCO_GL
