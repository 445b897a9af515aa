"""The MuJoCo HOAP-2 model: file locations, loading, joint names and limits.

The model files (``models/hoap2.xml`` = the robot, ``models/scene.xml`` = robot + floor + light)
are package data. Joint names are the Webots / Fujitsu names of ``HOAP2_SPEC.md``; every joint has
a position actuator of the same name.
"""
from __future__ import annotations

import pathlib
from typing import Iterable, Sequence

import mujoco
import numpy as np

from .joints import ALL_JOINTS, HELD_JOINTS, WALKING_JOINTS  # noqa: F401  (re-exported; defined without mujoco)

MODELS_DIR: pathlib.Path = pathlib.Path(__file__).resolve().parent / "models"
SCENE_XML: pathlib.Path = MODELS_DIR / "scene.xml"
ROBOT_XML: pathlib.Path = MODELS_DIR / "hoap2.xml"

#: Body names whose geoms are allowed to touch the floor while walking (feet and sole plates).
FOOT_BODIES: tuple[str, ...] = ("l_foot", "l_sole", "r_foot", "r_sole")

#: Touch-sensor names under the soles, in the order [LF, LB, RF, RB] used everywhere for pressures.
PRESSURE_SENSORS: tuple[str, ...] = ("l_sole_front", "l_sole_back", "r_sole_front", "r_sole_back")

#: HOAP-2 headline figures (HOAP2_SPEC.md): total mass [kg], height [m] (sole to head top, zero pose).
HOAP2_MASS_KG: float = 7.160
HOAP2_HEIGHT_M: float = 0.50

#: Servo figures (HOAP2_SPEC.md §1): every motor maxTorque 9 N·m, maxVelocity 5 rad/s.
MAX_TORQUE_NM: float = 9.0
MAX_VELOCITY_RAD_S: float = 5.0


def load_model(path: str | pathlib.Path = SCENE_XML) -> mujoco.MjModel:
    """Compile an MJCF file (default: the scene with floor) into an ``mujoco.MjModel``."""
    return mujoco.MjModel.from_xml_path(str(path))


def joint_ids(model: mujoco.MjModel, names: Iterable[str]) -> np.ndarray:
    """Joint ids (J,) int for ``names``; raises ``ValueError`` naming any unknown joint."""
    ids = []
    unknown = []
    for n in names:
        i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n)
        (unknown.append(n) if i < 0 else ids.append(i))
    if unknown:
        raise ValueError(f"unknown joint name(s): {', '.join(unknown)}")
    return np.asarray(ids, dtype=int)


def qpos_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Addresses (J,) of the hinge joints ``names`` in ``data.qpos``."""
    return model.jnt_qposadr[joint_ids(model, names)].astype(int)


def dof_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Addresses (J,) of the hinge joints ``names`` in ``data.qvel``."""
    return model.jnt_dofadr[joint_ids(model, names)].astype(int)


def actuator_indices(model: mujoco.MjModel, names: Sequence[str]) -> np.ndarray:
    """Ids (J,) of the position actuators driving the joints ``names`` (actuator i drives joint names[i])."""
    jids = joint_ids(model, names)
    by_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    missing = [n for n, j in zip(names, jids) if int(j) not in by_joint]
    if missing:
        raise ValueError(f"joint(s) without actuator: {', '.join(missing)}")
    return np.asarray([by_joint[int(j)] for j in jids], dtype=int)


def joint_limits(model: mujoco.MjModel, names: Sequence[str] = ALL_JOINTS) -> np.ndarray:
    """Joint range (J, 2) [min, max] in radians for ``names``."""
    return np.array(model.jnt_range[joint_ids(model, names)], dtype=float)


def sensor_slice(model: mujoco.MjModel, name: str) -> slice:
    """Slice of ``data.sensordata`` holding sensor ``name``."""
    i = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)
    if i < 0:
        raise ValueError(f"unknown sensor: {name}")
    a = int(model.sensor_adr[i])
    return slice(a, a + int(model.sensor_dim[i]))


def pressure_indices(model: mujoco.MjModel) -> np.ndarray:
    """Addresses (4,) in ``data.sensordata`` of the sole touch sensors [LF, LB, RF, RB] (newtons)."""
    return np.asarray([sensor_slice(model, n).start for n in PRESSURE_SENSORS], dtype=int)


def fall_sensor_slice(model: mujoco.MjModel) -> slice | None:
    """Slice of ``data.sensordata`` holding the scene's ``fall_*`` contact sensors (one per non-foot
    body, value > 0 while it touches the floor); None if the model has none (e.g. ROBOT_XML)."""
    adr = sorted(int(model.sensor_adr[i]) for i in range(model.nsensor)
                 if model.sensor(i).name.startswith("fall_"))
    if not adr:
        return None
    if adr != list(range(adr[0], adr[0] + len(adr))):
        raise ValueError("fall_* sensors are not contiguous in sensordata")
    return slice(adr[0], adr[-1] + 1)


def foot_geom_mask(model: mujoco.MjModel) -> np.ndarray:
    """Bool (ngeom,): True for geoms on foot/sole bodies and for the floor (contacts allowed)."""
    mask = np.zeros(model.ngeom, dtype=bool)
    feet = {mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, b) for b in FOOT_BODIES}
    mask[np.isin(model.geom_bodyid, list(feet))] = True
    floor = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "floor")
    if floor >= 0:
        mask[floor] = True
    return mask
