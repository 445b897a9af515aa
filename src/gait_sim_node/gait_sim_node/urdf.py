"""The HOAP-2 as a URDF, generated from the MuJoCo model, and the link transforms of a sample.

No rclpy here (the node, ``sim_node.py``, publishes what this module computes): the URDF text
goes on ``robot_description``, the transforms on ``/tf``.

How the MJCF maps to the URDF (:class:`RobotFrames`):

- every MJCF body below the world is a URDF **link** of the same name (with an optional frame
  prefix for a worker of a pool, e.g. ``sim1/``); the root link is the body with the free joint
  (``chest``). A link's frame is its body's frame.
- every hinge is a ``revolute`` URDF **joint** of the same name (all 25 HOAP-2 joints), from the
  parent body's link to its own; origin = the body's position / orientation in its parent, axis
  = the hinge axis, limits = the joint range, effort = its actuator's force range, velocity =
  the servos' 5 rad/s. A body without a joint (the sole plates) hangs on a ``fixed`` joint
  ``<parent>_to_<body>``. The free joint is no URDF joint: a viewer gets the root's pose from the
  transform ``world`` -> root.
- geoms: the visual ones (group 2) become ``<visual>`` (box, sphere, cylinder, with the MJCF
  material's colour), the colliding ones ``<collision>`` (a capsule as a cylinder plus two
  spheres; URDF has no capsule), the body's inertia the ``<inertial>`` (principal axes).
  Geometry types URDF cannot express (meshes, ellipsoids, planes) are left out.

Supported MJCF: at most one joint per body, hinge joints anchored at the body origin (true for
``models/hoap2.xml``; anything else raises ``ValueError``).
"""
from __future__ import annotations

import math
from typing import Sequence
from xml.sax.saxutils import quoteattr

import mujoco
import numpy as np

from .model import ALL_JOINTS, MAX_VELOCITY_RAD_S

#: The fixed frame of the poses (MuJoCo's world: z up, the floor at z = 0).
WORLD_FRAME = "world"
#: MJCF geom groups of the HOAP-2 model: visual geoms are group 2.
VISUAL_GROUP = 2


def _num(v: float) -> str:
    v = float(v)
    return "0" if v == 0.0 else f"{v:.9g}"


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def quat_to_rpy(q_wxyz) -> tuple[float, float, float]:
    """URDF roll-pitch-yaw (fixed axes x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll)) of a unit
    quaternion (w, x, y, z)."""
    m = np.empty(9)
    mujoco.mju_quat2Mat(m, np.asarray(q_wxyz, dtype=float))
    r = m.reshape(3, 3)
    pitch = math.asin(max(-1.0, min(1.0, -r[2, 0])))
    if abs(r[2, 0]) < 1.0 - 1e-12:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    else:                      # gimbal lock: put all of the rotation about z into yaw
        roll = 0.0
        yaw = math.atan2(-r[0, 1], r[1, 1])
    return roll, pitch, yaw


def quat_mul(a, b) -> np.ndarray:
    """Hamilton products of quaternions (w, x, y, z), broadcast over leading axes."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    aw, ax, ay, az = np.moveaxis(a, -1, 0)
    bw, bx, by, bz = np.moveaxis(b, -1, 0)
    return np.stack([aw * bw - ax * bx - ay * by - az * bz,
                     aw * bx + ax * bw + ay * bz - az * by,
                     aw * by - ax * bz + ay * bw + az * bx,
                     aw * bz + ax * by - ay * bx + az * bw], axis=-1)


def _origin(pos, quat) -> str:
    return f'<origin xyz="{_vec(pos)}" rpy="{_vec(quat_to_rpy(quat))}"/>'


class RobotFrames:
    """The kinematic tree of a MuJoCo HOAP-2 model as URDF links and joints, and its transforms.

    Args:
        model: the MjModel (``model.load_model()``: scene or robot alone).
        prefix: prepended to every link (frame) name, e.g. ``"sim1/"``; joint names stay the
            MJCF's.
        joint_names: the order of the joint angles passed to :meth:`transforms` (default
            ``ALL_JOINTS``, the trial runner's and /joint_states' order).

    Attributes:
        links: link (frame) names, tree order (root first).
        frames: ``(parent_frame, child_frame)`` of every transform :meth:`transforms` returns:
            first ``(world, root)``, then one per non-root link in ``links`` order.
    """

    def __init__(self, model: mujoco.MjModel, prefix: str = "", joint_names: Sequence[str] = ALL_JOINTS):
        self.model = model
        self.prefix = str(prefix)
        self.joint_names = tuple(joint_names)
        m = model
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        if len(free) != 1:
            raise ValueError(f"the model needs exactly one free joint (the floating base), has {len(free)}")
        self.root_body = int(m.jnt_bodyid[free[0]])
        self.root_qposadr = int(m.jnt_qposadr[free[0]])
        # the root's subtree in tree order (MuJoCo numbers bodies depth-first)
        subtree = [self.root_body]
        for b in range(self.root_body + 1, m.nbody):
            if int(m.body_parentid[b]) in subtree:
                subtree.append(b)
        self.bodies = subtree
        self.links = [self.prefix + self._body_name(b) for b in subtree]
        col = {n: k for k, n in enumerate(self.joint_names)}
        self._joint_of_body: dict[int, int] = {}
        for b in subtree[1:]:
            n = int(m.body_jntnum[b])
            if n > 1:
                raise ValueError(f"body {self._body_name(b)!r} has {n} joints (one at most is supported)")
            if n == 1:
                j = int(m.body_jntadr[b])
                if m.jnt_type[j] != mujoco.mjtJoint.mjJNT_HINGE:
                    raise ValueError(f"joint {self._joint_name(j)!r} is not a hinge")
                if np.any(np.abs(m.jnt_pos[j]) > 1e-12):
                    raise ValueError(f"joint {self._joint_name(j)!r} is not at its body's origin")
                if self._joint_name(j) not in col:
                    raise ValueError(f"joint {self._joint_name(j)!r} is not in joint_names")
                self._joint_of_body[b] = j
        self.frames = [(WORLD_FRAME, self.links[0])] + [
            (self.prefix + self._body_name(int(m.body_parentid[b])), self.prefix + self._body_name(b))
            for b in subtree[1:]]
        children = subtree[1:]
        # fixed parts of the parent -> child transforms (vectorised in transforms())
        self._pos = np.array([m.body_pos[b] for b in children], dtype=float).reshape(-1, 3)
        self._quat = np.array([m.body_quat[b] for b in children], dtype=float).reshape(-1, 4)
        moving = [k for k, b in enumerate(children) if b in self._joint_of_body]
        self._moving = np.array(moving, dtype=np.int64)
        self._axis = np.array([m.jnt_axis[self._joint_of_body[children[k]]] for k in moving],
                              dtype=float).reshape(-1, 3)
        self._cols = np.array([col[self._joint_name(self._joint_of_body[children[k]])] for k in moving],
                              dtype=np.int64)
        self.hinge_names = tuple(self._joint_name(self._joint_of_body[children[k]]) for k in moving)
        self._moving_rows = 1 + self._moving
        self._identity = bool(np.allclose(self._quat[self._moving], [1.0, 0.0, 0.0, 0.0])) if moving else True
        # (n, 7) with every fixed part set: translations, the jointless links' rotations
        self._fixed = np.zeros((len(self.frames), 7))
        self._fixed[0, 6] = 1.0
        self._fixed[1:, :3] = self._pos
        self._fixed[1:, 3:6] = self._quat[:, 1:]
        self._fixed[1:, 6] = self._quat[:, 0]

    # ------------------------------------------------------------------ names
    def _body_name(self, b: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, b)

    def _joint_name(self, j: int) -> str:
        return mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_JOINT, j)

    # ------------------------------------------------------------------ transforms
    def transforms(self, base_qpos, joint_q, out: np.ndarray | None = None) -> np.ndarray:
        """The transforms of :attr:`frames` for one state.

        Args:
            base_qpos: the free joint's 7 qpos values: position [m] and orientation (w, x, y, z)
                of the root in the world.
            joint_q: joint angles [rad] in ``joint_names`` order.
            out: an (n, 7) float array to fill (n = ``len(frames)``), e.g. the previous call's
                result: the fixed links' rows are then left as they are.
        Returns:
            (n, 7): per row translation x, y, z [m] and rotation as a ROS quaternion x, y, z, w;
            row k is ``frames[k][1]`` in ``frames[k][0]``.
        """
        if out is None:
            out = self._fixed.copy()
        base = np.asarray(base_qpos, dtype=float)
        out[0, :3] = base[:3]
        norm = math.sqrt(float(base[3] ** 2 + base[4] ** 2 + base[5] ** 2 + base[6] ** 2)) or 1.0
        out[0, 3:6] = base[4:7] / norm
        out[0, 6] = base[3] / norm
        if len(self._moving):
            half = 0.5 * np.asarray(joint_q, dtype=float)[self._cols]
            s, c = np.sin(half), np.cos(half)
            rows = self._moving_rows
            if self._identity:          # body frames only translated (the HOAP-2 MJCF)
                out[rows, 3:6] = s[:, None] * self._axis
                out[rows, 6] = c
            else:
                rot = np.concatenate([c[:, None], s[:, None] * self._axis], axis=1)
                out[rows, 3:] = quat_mul(self._quat[self._moving], rot)[:, [1, 2, 3, 0]]
        return out

    def world_poses(self, base_qpos, joint_q) -> tuple[np.ndarray, np.ndarray]:
        """Every link's pose in the world (composing :meth:`transforms`): ``(positions (L, 3),
        quaternions (L, 4) as w, x, y, z)`` in :attr:`links` order (for checks against MuJoCo)."""
        tf = self.transforms(base_qpos, joint_q)
        trans, wxyz = tf[:, :3], tf[:, [6, 3, 4, 5]]
        index = {name: k for k, name in enumerate(self.links)}
        pos = np.zeros((len(self.links), 3))
        rot = np.zeros((len(self.links), 4))
        pos[0], rot[0] = trans[0], wxyz[0]
        for k, (parent, _child) in enumerate(self.frames[1:], start=1):
            p = index[parent]
            m = np.empty(9)
            mujoco.mju_quat2Mat(m, rot[p])
            pos[k] = pos[p] + m.reshape(3, 3) @ trans[k]
            rot[k] = quat_mul(rot[p], wxyz[k])
        return pos, rot

    # ------------------------------------------------------------------ URDF
    def urdf(self, robot_name: str = "hoap2") -> str:
        """The URDF document (text)."""
        m = self.model
        materials: dict[str, tuple] = {}
        link_xml = []
        for b, link in zip(self.bodies, self.links):
            parts = [f"  <link name={quoteattr(link)}>"]
            if m.body_mass[b] > 0:
                ii = m.body_inertia[b]
                parts += ["    <inertial>",
                          f"      {_origin(m.body_ipos[b], m.body_iquat[b])}",
                          f'      <mass value="{_num(m.body_mass[b])}"/>',
                          f'      <inertia ixx="{_num(ii[0])}" ixy="0" ixz="0" iyy="{_num(ii[1])}" '
                          f'iyz="0" izz="{_num(ii[2])}"/>',
                          "    </inertial>"]
            for g in range(m.ngeom):
                if int(m.geom_bodyid[g]) != b:
                    continue
                visual = int(m.geom_group[g]) == VISUAL_GROUP
                colliding = bool(m.geom_contype[g] or m.geom_conaffinity[g])
                if visual:
                    mat = self._material(g, materials)
                    for origin, shape in self._shapes(g):
                        parts += ["    <visual>", f"      {origin}", f"      <geometry>{shape}</geometry>",
                                  f"      <material name={quoteattr(mat)}/>", "    </visual>"]
                elif colliding:
                    for origin, shape in self._shapes(g):
                        parts += ["    <collision>", f"      {origin}",
                                  f"      <geometry>{shape}</geometry>", "    </collision>"]
            parts.append("  </link>")
            link_xml.append("\n".join(parts))
        joint_xml = []
        for b, (parent, child) in zip(self.bodies[1:], self.frames[1:]):
            origin = _origin(m.body_pos[b], m.body_quat[b])
            j = self._joint_of_body.get(b)
            if j is None:
                name = f"{parent[len(self.prefix):]}_to_{child[len(self.prefix):]}"
                joint_xml.append(f'  <joint name={quoteattr(name)} type="fixed">\n'
                                 f"    <parent link={quoteattr(parent)}/>\n    <child link={quoteattr(child)}/>\n"
                                 f"    {origin}\n  </joint>")
                continue
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-math.pi, math.pi)
            effort = self._effort(j)
            joint_xml.append(
                f'  <joint name={quoteattr(self._joint_name(j))} type="revolute">\n'
                f"    <parent link={quoteattr(parent)}/>\n    <child link={quoteattr(child)}/>\n"
                f"    {origin}\n"
                f'    <axis xyz="{_vec(m.jnt_axis[j])}"/>\n'
                f'    <limit lower="{_num(lo)}" upper="{_num(hi)}" effort="{_num(effort)}" '
                f'velocity="{_num(MAX_VELOCITY_RAD_S)}"/>\n'
                f'    <dynamics damping="{_num(m.dof_damping[m.jnt_dofadr[j]])}"/>\n'
                f"  </joint>")
        mats = [f"  <material name={quoteattr(name)}><color rgba=\"{_vec(rgba)}\"/></material>"
                for name, rgba in materials.items()]
        return "\n".join(['<?xml version="1.0"?>',
                          f"<!-- generated by gait_sim_node.urdf from the MuJoCo model (MJCF); "
                          f"{len(self.hinge_names)} revolute joints -->",
                          f"<robot name={quoteattr(robot_name)}>", *mats, *link_xml, *joint_xml,
                          "</robot>", ""])

    def _effort(self, j: int) -> float:
        m = self.model
        for a in range(m.nu):
            if int(m.actuator_trnid[a, 0]) == j and m.actuator_trntype[a] == mujoco.mjtTrn.mjTRN_JOINT:
                if m.actuator_forcelimited[a]:
                    return float(max(abs(m.actuator_forcerange[a, 0]), abs(m.actuator_forcerange[a, 1])))
        return 0.0

    def _material(self, g: int, materials: dict) -> str:
        m = self.model
        mat = int(m.geom_matid[g])
        if mat >= 0:
            name = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_MATERIAL, mat)
            rgba = tuple(round(float(x), 6) for x in m.mat_rgba[mat])    # float32 in MuJoCo
        else:
            rgba = tuple(round(float(x), 6) for x in m.geom_rgba[g])
            name = "rgba_" + "_".join(f"{x:.3g}" for x in rgba)
        materials.setdefault(name, rgba)
        return name

    def _shapes(self, g: int) -> list[tuple[str, str]]:
        """``(origin element, geometry element)`` pairs approximating geom ``g`` (empty when URDF
        has no such shape)."""
        m = self.model
        t = int(m.geom_type[g])
        size, pos, quat = m.geom_size[g], m.geom_pos[g], m.geom_quat[g]
        T = mujoco.mjtGeom
        if t == T.mjGEOM_BOX:
            return [(_origin(pos, quat), f'<box size="{_vec(2 * size[:3])}"/>')]
        if t == T.mjGEOM_SPHERE:
            return [(_origin(pos, quat), f'<sphere radius="{_num(size[0])}"/>')]
        if t == T.mjGEOM_CYLINDER:
            return [(_origin(pos, quat), f'<cylinder radius="{_num(size[0])}" length="{_num(2 * size[1])}"/>')]
        if t == T.mjGEOM_CAPSULE:
            r, h = float(size[0]), float(size[1])
            mat = np.empty(9)
            mujoco.mju_quat2Mat(mat, quat)
            axis = mat.reshape(3, 3)[:, 2]
            return [(_origin(pos, quat), f'<cylinder radius="{_num(r)}" length="{_num(2 * h)}"/>'),
                    (_origin(pos + h * axis, quat), f'<sphere radius="{_num(r)}"/>'),
                    (_origin(pos - h * axis, quat), f'<sphere radius="{_num(r)}"/>')]
        return []


def robot_description(model: mujoco.MjModel, prefix: str = "", robot_name: str = "hoap2") -> str:
    """The URDF of ``model`` (see :class:`RobotFrames`)."""
    return RobotFrames(model, prefix).urdf(robot_name)
