"""The MJCF HOAP-2 model against the robot's figures (HOAP2_SPEC.md)."""
import mujoco
import numpy as np
import pytest

from gait_sim_node.gait import cpg_standing, WALKING_JOINTS
from gait_sim_node.model import (ALL_JOINTS, HOAP2_HEIGHT_M, HOAP2_MASS_KG, PRESSURE_SENSORS,
                                 ROBOT_XML, SCENE_XML, WALKING_JOINTS as MODEL_WALKING, joint_limits,
                                 load_model, pressure_indices, qpos_indices, sensor_slice)


@pytest.fixture(scope="module")
def model():
    return load_model()


def test_files_are_package_data():
    assert SCENE_XML.is_file() and ROBOT_XML.is_file()
    # the robot file alone compiles too (no floor)
    m = load_model(ROBOT_XML)
    assert m.njnt == 26


def test_25_named_joints_with_actuators(model):
    hinge = [model.joint(i).name for i in range(model.njnt)
             if model.jnt_type[i] == mujoco.mjtJoint.mjJNT_HINGE]
    assert len(hinge) == 25
    assert set(hinge) == set(ALL_JOINTS)
    assert len(ALL_JOINTS) == 25 and len(MODEL_WALKING) == 21
    assert not {"head_joint_1", "head_joint_2", "larm_joint_5", "rarm_joint_5"} & set(MODEL_WALKING)
    acts = [model.actuator(i).name for i in range(model.nu)]
    assert acts == list(ALL_JOINTS)        # actuator i drives ALL_JOINTS[i]
    for a in range(model.nu):
        assert model.joint(int(model.actuator_trnid[a, 0])).name == acts[a]
    # torque limit of the HOAP-2 servo
    assert np.allclose(model.actuator_forcerange, [[-9.0, 9.0]] * model.nu)


def test_total_mass_within_5_percent(model):
    mass = float(model.body_subtreemass[0])
    assert abs(mass - HOAP2_MASS_KG) / HOAP2_MASS_KG < 0.05
    assert mass == pytest.approx(7.160, abs=0.002)     # we carry every body mass of the spec


def test_height_within_5_percent(model):
    """Zero pose (legs straight), standing on the floor: sole bottom to top of the head."""
    d = mujoco.MjData(model)
    mujoco.mj_kinematics(model, d)
    head_top = d.site("head_top").xpos[2]
    sole = d.site("l_foot").xpos[2]
    height = head_top - sole
    assert abs(height - HOAP2_HEIGHT_M) / HOAP2_HEIGHT_M < 0.05
    # the spec's derived figure: root origin to sole with straight legs 0.2955 m
    assert d.body("chest").xpos[2] - sole == pytest.approx(0.2955, abs=1e-4)


def test_joint_limits_match_spec(model):
    lim = joint_limits(model, ["lleg_joint_4", "rleg_joint_2", "larm_joint_1"])
    assert np.allclose(lim, [[-0.017453, 2.26893], [-0.541052, 0.36652], [-1.5882, 2.6354]])


def test_backpack_puts_com_behind_hips(model):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("home").id)
    mujoco.mj_forward(model, d)
    com_x = d.subtree_com[model.body("chest").id][0]
    hip_x = 0.5 * (d.body("l_hip_yaw").xpos[0] + d.body("r_hip_yaw").xpos[0])
    chest_front = d.body("chest").xpos[0]
    assert com_x < chest_front          # CoM behind the body axis (root frame origin)
    assert abs(com_x - hip_x) < 0.02


def test_home_keyframe_is_the_cpg_standing_pose(model):
    key = model.key("home")
    q = key.qpos[qpos_indices(model, WALKING_JOINTS)]
    assert np.allclose(q, cpg_standing(), atol=2e-4)
    assert np.allclose(key.ctrl[[ALL_JOINTS.index(n) for n in WALKING_JOINTS]], cpg_standing(), atol=2e-4)


def test_sensors_present(model):
    for n in PRESSURE_SENSORS + ("imu_acc", "imu_gyro", "imu_quat"):
        sensor_slice(model, n)
    assert len(pressure_indices(model)) == 4


def test_two_sensors_per_foot_carry_body_weight_in_double_support(model):
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("home").id)
    mujoco.mj_step(model, d, nstep=int(1.0 / model.opt.timestep))     # settle 1 s
    p = d.sensordata[pressure_indices(model)]          # LF, LB, RF, RB
    weight = float(model.body_subtreemass[0]) * -model.opt.gravity[2]
    assert p.sum() == pytest.approx(weight, rel=0.02)
    left, right = p[0] + p[1], p[2] + p[3]
    assert left == pytest.approx(weight / 2, rel=0.1) and right == pytest.approx(weight / 2, rel=0.1)
    assert np.all(p > 0.2 * weight / 4)                 # every sensor (front and back) is loaded
    # accelerometer reads +g upward while standing still
    acc = d.sensordata[sensor_slice(model, "imu_acc")]
    assert acc[2] == pytest.approx(9.81, rel=0.05)


def test_pressure_moves_to_the_front_when_leaning_forward(model):
    """Front and back sensors distinguish where the load is: push the chest forward."""
    d = mujoco.MjData(model)
    mujoco.mj_resetDataKeyframe(model, d, model.key("home").id)
    mujoco.mj_step(model, d, nstep=200)
    base = d.sensordata[pressure_indices(model)].copy()
    chest = model.body("chest").id
    d.xfrc_applied[chest, 0] = 3.0           # 3 N forward push on the chest
    mujoco.mj_step(model, d, nstep=200)
    p = d.sensordata[pressure_indices(model)]
    assert p[0] > base[0] and p[2] > base[2]       # fronts up
    assert p[1] < base[1] and p[3] < base[3]       # backs down
