"""The URDF generated from the MJCF (gait_sim_node.urdf) and the poses on /tf.

The URDF is parsed twice: with ``xml.etree`` for its structure (a tree of links, 25 revolute
joints with the MJCF's names, geometry on every link that has MJCF geoms) and with MuJoCo's own
URDF compiler (a real URDF parser; no urdfdom / urdf_parser_py is installed here), whose forward
kinematics must put every link where the MJCF model puts its body.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest

from gait_sim_node import model as model_mod
from gait_sim_node.urdf import WORLD_FRAME, RobotFrames, quat_to_rpy


@pytest.fixture(scope="module")
def model():
    return model_mod.load_model()


def _random_state(model, seed=0):
    rng = np.random.default_rng(seed)
    lim = model_mod.joint_limits(model)
    q = rng.uniform(lim[:, 0], lim[:, 1])
    quat = rng.normal(size=4)
    base = np.r_[0.3, -0.1, 0.25, quat / np.linalg.norm(quat)]
    return base, q


def _same_rotation(a, b):
    return np.abs(np.abs(np.sum(a * b, axis=-1)) - 1.0).max() < 1e-9


def test_urdf_structure_names_all_25_joints(model):
    frames = RobotFrames(model)
    root = ET.fromstring(frames.urdf())
    assert root.tag == "robot" and root.get("name") == "hoap2"
    links = [el.get("name") for el in root.findall("link")]
    assert len(links) == len(set(links)) == model.nbody - 1           # every MJCF body but the world
    joints = root.findall("joint")
    revolute = [j for j in joints if j.get("type") == "revolute"]
    assert sorted(j.get("name") for j in revolute) == sorted(model_mod.ALL_JOINTS)
    assert len(model_mod.ALL_JOINTS) == 25
    assert {j.get("type") for j in joints} == {"revolute", "fixed"}   # the sole plates are fixed
    # a tree: every link but the root is the child of exactly one joint, parents exist
    children = [j.find("child").get("link") for j in joints]
    assert len(children) == len(set(children)) == len(links) - 1
    assert set(links) - set(children) == {"chest"}
    assert all(j.find("parent").get("link") in links for j in joints)
    lim = model_mod.joint_limits(model)
    for j in revolute:
        k = model_mod.ALL_JOINTS.index(j.get("name"))
        axis = np.array(j.find("axis").get("xyz").split(), dtype=float)
        assert np.linalg.norm(axis) == pytest.approx(1.0)
        limit = j.find("limit")
        assert float(limit.get("lower")) == pytest.approx(lim[k, 0])
        assert float(limit.get("upper")) == pytest.approx(lim[k, 1])
        assert float(limit.get("effort")) == pytest.approx(model_mod.MAX_TORQUE_NM)
        assert float(limit.get("velocity")) == pytest.approx(model_mod.MAX_VELOCITY_RAD_S)
    # visual geometry approximating the MJCF's: every link with a visual geom has visuals of
    # the same shapes, every visual names a defined material
    materials = {m.get("name") for m in root.findall("material")}
    by_link = {el.get("name"): el for el in root.findall("link")}
    for b in range(1, model.nbody):
        name = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, b)
        n_visual = sum(1 for g in range(model.ngeom) if model.geom_bodyid[g] == b and model.geom_group[g] == 2)
        visuals = by_link[name].findall("visual")
        assert len(visuals) == n_visual, name
        for v in visuals:
            (shape,) = list(v.find("geometry"))
            assert shape.tag in ("box", "cylinder", "sphere")
            assert v.find("material").get("name") in materials
    assert len(by_link["chest"].findall("visual")) == 5
    total = sum(float(el.find("inertial/mass").get("value")) for el in root.findall("link"))
    assert total == pytest.approx(model_mod.HOAP2_MASS_KG, abs=0.01)


def test_urdf_parses_with_mujoco_and_its_kinematics_match_the_mjcf(model):
    frames = RobotFrames(model)
    urdf_model = mujoco.MjModel.from_xml_string(frames.urdf())      # MuJoCo's URDF parser
    names = [mujoco.mj_id2name(urdf_model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(urdf_model.njnt)]
    assert sorted(names) == sorted(model_mod.ALL_JOINTS)
    base, q = _random_state(model)
    d = mujoco.MjData(model)
    d.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]          # the URDF's root sits at the world origin
    d.qpos[model_mod.qpos_indices(model, model_mod.ALL_JOINTS)] = q
    mujoco.mj_kinematics(model, d)
    du = mujoco.MjData(urdf_model)
    du.qpos[model_mod.qpos_indices(urdf_model, model_mod.ALL_JOINTS)] = q
    mujoco.mj_kinematics(urdf_model, du)
    checked = 0
    for b in range(1, urdf_model.nbody):        # (MuJoCo fuses the fixed sole links into the feet)
        name = mujoco.mj_id2name(urdf_model, mujoco.mjtObj.mjOBJ_BODY, b)
        bm = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)
        np.testing.assert_allclose(du.xpos[b], d.xpos[bm], atol=1e-9)
        assert _same_rotation(du.xquat[b], d.xquat[bm])
        checked += 1
    assert checked >= 25


def test_transforms_compose_to_the_mjcf_body_poses(model):
    frames = RobotFrames(model)
    assert frames.frames[0] == (WORLD_FRAME, "chest") and len(frames.frames) == model.nbody - 1
    base, q = _random_state(model, seed=3)
    d = mujoco.MjData(model)
    d.qpos[:7] = base
    d.qpos[model_mod.qpos_indices(model, model_mod.ALL_JOINTS)] = q
    mujoco.mj_kinematics(model, d)
    pos, rot = frames.world_poses(base, q)
    np.testing.assert_allclose(pos, d.xpos[frames.bodies], atol=1e-12)
    assert _same_rotation(rot, d.xquat[frames.bodies])
    tf = frames.transforms(base, q)
    assert tf.shape == (len(frames.frames), 7)
    np.testing.assert_allclose(np.linalg.norm(tf[:, 3:], axis=1), 1.0)
    # the out= buffer is refilled in place, with the same values
    again = frames.transforms(base, q, out=np.zeros_like(tf) + frames.transforms(base, 0 * q))
    np.testing.assert_allclose(again, tf)


def test_frame_prefix_renames_links_not_joints(model):
    frames = RobotFrames(model, prefix="sim1/")
    root = ET.fromstring(frames.urdf())
    assert all(el.get("name").startswith("sim1/") for el in root.findall("link"))
    assert sorted(j.get("name") for j in root.findall("joint") if j.get("type") == "revolute") \
        == sorted(model_mod.ALL_JOINTS)
    assert frames.frames[0] == ("world", "sim1/chest")
    assert all(p.startswith("sim1/") and c.startswith("sim1/") for p, c in frames.frames[1:])


@pytest.mark.parametrize("rpy", [(0.1, -0.4, 2.0), (0.0, 0.0, 0.0), (-2.5, 1.2, -0.3)])
def test_quat_to_rpy_is_urdf_fixed_axis_order(rpy):
    r, p, y = rpy
    def axis_quat(axis, a):
        return np.r_[np.cos(a / 2), np.sin(a / 2) * np.asarray(axis, dtype=float)]
    from gait_sim_node.urdf import quat_mul
    q = quat_mul(axis_quat([0, 0, 1], y), quat_mul(axis_quat([0, 1, 0], p), axis_quat([1, 0, 0], r)))
    np.testing.assert_allclose(quat_to_rpy(q), rpy, atol=1e-12)


def test_tf_template_bytes_equal_rclpy_serialization(model):
    """The in-place rewritten CDR (sim_node.TfTemplate) decodes to the message rclpy would send."""
    pytest.importorskip("tf2_msgs")
    from geometry_msgs.msg import TransformStamped
    from rclpy.serialization import deserialize_message, serialize_message
    from tf2_msgs.msg import TFMessage

    from gait_sim_node.sim_node import TfTemplate
    frames = RobotFrames(model, prefix="sim0/")
    template = TfTemplate(frames.frames)
    base, q = _random_state(model, seed=5)
    values = frames.transforms(base, q)
    data = template.fill(values, 12.345678901)
    expected = TFMessage()
    for (parent, child), row in zip(frames.frames, values):
        ts = TransformStamped()
        ts.header.frame_id, ts.child_frame_id = parent, child
        ts.header.stamp.sec, ts.header.stamp.nanosec = 12, 345678901
        t, r = ts.transform.translation, ts.transform.rotation
        t.x, t.y, t.z, r.x, r.y, r.z, r.w = (float(v) for v in row)
        expected.transforms.append(ts)
    back = deserialize_message(data, TFMessage)
    # equal as messages (the bytes may differ in CDR alignment padding, which carries nothing)
    assert back == expected == deserialize_message(serialize_message(expected), TFMessage)
    assert len(data) == len(serialize_message(expected))
    assert back.transforms[0].child_frame_id == "sim0/chest"
    assert template.fill(values, 1.5) != data                      # the stamps changed
