"""HOAP-2 joint names (no MuJoCo: importable by any package).

Names are the Webots / Fujitsu names of ``HOAP2_SPEC.md``; ``gait_sim_node.model`` re-exports them.
"""
from __future__ import annotations

#: All 25 HOAP-2 joints in the Webots controller enum order (HOAP2_SPEC.md §5, index 0..24).
ALL_JOINTS: tuple[str, ...] = (
    "body_joint_1",
    "lleg_joint_1", "lleg_joint_3", "lleg_joint_2", "lleg_joint_4", "lleg_joint_5", "lleg_joint_6",
    "rleg_joint_1", "rleg_joint_3", "rleg_joint_2", "rleg_joint_4", "rleg_joint_5", "rleg_joint_6",
    "larm_joint_1", "larm_joint_2", "larm_joint_3", "larm_joint_4", "larm_joint_5",
    "rarm_joint_1", "rarm_joint_2", "rarm_joint_3", "rarm_joint_4", "rarm_joint_5",
    "head_joint_2", "head_joint_1",
)

#: Joints the controller never commands (head and hands): held at their standing value.
HELD_JOINTS: tuple[str, ...] = ("larm_joint_5", "rarm_joint_5", "head_joint_2", "head_joint_1")

#: The 21 walking joints, controller enum order (= the order of the CSV motion-file columns' joints).
WALKING_JOINTS: tuple[str, ...] = tuple(j for j in ALL_JOINTS if j not in HELD_JOINTS)
