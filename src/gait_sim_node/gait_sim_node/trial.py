"""Trial execution: run a candidate gait N times in MuJoCo the way the method evaluates stability.

One run (repetition), our schedule after Wehner & Bennewitz (2011), all at ``control_rate``:

  phase 0 idle       stand still in the initial gait's standing pose (``TrialTiming.settle``)
  phase 1 blend in   ramp the initial gait's amplitude up from standing (``ramp_in_cycles``), walk it
                     at full amplitude (``lead_cycles``), then blend linearly-smoothly from the
                     initial gait into the candidate (``blend_in_cycles``); both are phase aligned
                     (each starts its cycle at phase 0), so the blend is between matching postures
  phase 2 candidate  the candidate's cycles, sample by sample (pressures are recorded here only)
  phase 3 blend out  blend back from the candidate (its last cycle, continued periodically) into the
                     initial gait's last cycle (``blend_out_cycles``), ramp its amplitude down to standing
                     (``ramp_out_cycles``) and stand still (``final_settle``)

Blending weights follow w(s) = (1 - cos(pi s)) / 2, s in [0, 1] (zero slope at both ends).
Targets are precomputed for the whole run (vectorised), clipped to the joint ranges and
rate-limited to the servo's 5 rad/s; the loop then only writes ``ctrl``, calls
``mujoco.mj_step(model, data, nstep=k)`` and copies a few sensor values per control sample.

The run is aborted at the first fall (see ``FallConfig``).
"""
from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Callable, Optional

import mujoco
import numpy as np
from scipy.signal import lfilter

from .gait import Gait, cpg_gait, CPGParams
from .method import CONTROL_RATE_HZ, RUNS_PER_EVALUATION
from .sim_params import STABILIZERS  # noqa: F401  (re-exported; defined without MuJoCo for the CLIs)
from .model import (ALL_JOINTS, MAX_VELOCITY_RAD_S, actuator_indices, dof_indices, fall_sensor_slice,
                    foot_geom_mask, sensor_slice,
                    joint_limits, load_model, pressure_indices, qpos_indices)

PHASE_IDLE, PHASE_BLEND_IN, PHASE_CANDIDATE, PHASE_BLEND_OUT = 0, 1, 2, 3


@dataclass
class NoiseConfig:
    """Seeded per-run noise (our choice of what a real run perturbs). All draws come from
    ``numpy.random.default_rng([seed, repetition])``, so a (seed, repetition) pair is reproducible.

    joint_std: rad, Gaussian noise on the initial joint angles (the robot never stands exactly
        the same way); the servos then pull toward the standing targets.
    yaw_std: rad, Gaussian initial heading of the whole robot.
    drop_max: m, the robot starts 0..drop_max (uniform) above its resting height and drops onto
        the floor (the feet do not rest exactly the same).
    friction_range: (lo, hi), per-run uniform scale of the floor's sliding friction (contact noise).
    actuator_std: rad, std of Gaussian noise added to every control target (servo resolution /
        backlash / tracking error).
    actuator_tau: s, correlation time of that noise (first-order low-pass filtered, stationary
        std = actuator_std); 0 (default) = white noise at the control rate. Correlated noise
        (slowly wandering servo offsets) is the harsher perturbation for the pressure signals
        (measured at joint damping 0.2: the initial gait's regularity fell from ~0.8 to ~0.7);
        we keep white noise as the default "simulation noise" of the method.
    kp_std: relative Gaussian spread of each servo's position gain per run (servo-to-servo
        variation); kv is scaled with it.
    """

    joint_std: float = 0.01
    yaw_std: float = 0.02
    drop_max: float = 0.002
    friction_range: tuple[float, float] = (0.8, 1.2)
    actuator_std: float = 0.003
    actuator_tau: float = 0.0
    kp_std: float = 0.03

    @classmethod
    def none(cls) -> "NoiseConfig":
        """No noise at all (deterministic runs)."""
        return cls(joint_std=0.0, yaw_std=0.0, drop_max=0.0, friction_range=(1.0, 1.0),
                   actuator_std=0.0, kp_std=0.0)


def scaled_noise(scale: float) -> NoiseConfig:
    """The trial runner's default ``NoiseConfig`` scaled by ``scale`` (>= 0, dimensionless).

    Every numeric field (standard deviations, maxima) is multiplied by ``scale``; a (lo, hi)
    range field is scaled about its neutral value (1 for a multiplicative range containing 1,
    such as the floor-friction factor, else 0): (n + scale (lo - n), n + scale (hi - n)), kept
    positive when multiplicative. 0 = ``NoiseConfig.none()`` (deterministic runs); 1 = default.
    """
    if not (isinstance(scale, (int, float)) and math.isfinite(scale) and scale >= 0.0):
        raise ValueError(f"noise scale must be a finite number >= 0, got {scale}")
    if scale == 0.0:
        return NoiseConfig.none()
    base = NoiseConfig()
    changes = {}
    for f in dataclasses.fields(base):
        v = getattr(base, f.name)
        if isinstance(v, bool):
            continue
        if isinstance(v, (int, float)):
            changes[f.name] = type(v)(v * scale) if isinstance(v, float) else v
        elif isinstance(v, tuple) and len(v) == 2 and all(isinstance(x, (int, float)) for x in v):
            lo, hi = float(v[0]), float(v[1])
            n = 1.0 if lo <= 1.0 <= hi else 0.0
            lo, hi = n + scale * (lo - n), n + scale * (hi - n)
            if n == 1.0:
                lo, hi = max(0.05, lo), max(0.05, hi)
            changes[f.name] = (lo, hi)
    return dataclasses.replace(base, **changes)


@dataclass
class TrialTiming:
    """Schedule of one run (see module docstring). Cycle counts are in cycles of the initial gait,
    times in seconds. Defaults suit the CPG initial gait; for a recorded walk that starts from its
    own stance (the HOAP-2 motion file) use ``TrialTiming.recorded_walk()``."""

    settle: float = 0.5
    ramp_in_cycles: float = 1.0
    lead_cycles: float = 0.0
    blend_in_cycles: float = 1.0
    blend_out_cycles: float = 1.0
    ramp_out_cycles: float = 1.0
    final_settle: float = 0.5

    @classmethod
    def for_gait(cls, gait: Gait) -> "TrialTiming":
        """The schedule an initial gait needs: ``recorded_walk()`` for a gait loaded from a
        HOAP-2 motion file (``load_motion_file``), the default for the CPG gait."""
        return cls.recorded_walk() if gait.source.startswith("motion file") else cls()

    @classmethod
    def recorded_walk(cls) -> "TrialTiming":
        """Schedule for a recorded walk as the initial gait: no ramp/blend in (the walk's first
        cycle is its own start from standing; the candidate, derived from it, starts there too),
        three cycles of amplitude ramp-down to stop (its steps are long: ~0.2 m per cycle)."""
        return cls(ramp_in_cycles=0.0, lead_cycles=0.0, blend_in_cycles=0.0,
                   blend_out_cycles=1.0, ramp_out_cycles=3.0)


@dataclass
class FallConfig:
    """Fall detection, checked at every control sample (our thresholds).

    min_height_ratio: fall when the root (chest) height < ratio * its standing height.
    max_tilt: rad, fall when the chest's up-axis tilts more than this from vertical.
    nonfoot_contact: fall when any geom not on a foot/sole body touches the floor.
    """

    min_height_ratio: float = 0.6
    max_tilt: float = math.radians(45.0)
    nonfoot_contact: bool = True


def stabilizer_config(name: str) -> "Optional[StabilizerConfig]":
    """The ``StabilizerConfig`` of a stabiliser name ("" counts as "none"); ValueError if unknown."""
    name = (name or "none").strip()
    if name not in STABILIZERS:
        raise ValueError(f"unknown stabilizer '{name}': expected one of {', '.join(STABILIZERS)}")
    return None if name == "none" else StabilizerConfig()


@dataclass(frozen=True)
class StabilizerConfig:
    """An ankle-strategy stabiliser under the joint trajectories (our design, off by default).

    Small servo humanoids do not walk open loop: the stance leg's servos give way under load by a
    few degrees, and the body rocks. The real HOAP-2 and its kind close a loop from the chest
    IMU to the ankles. At every control sample, e is the torso tilt (pitch, roll) read from the IMU
    minus the tilt the commanded trajectory plans relative to the stance sole (``planned_tilt``),
    and w is the gyro rate. The ankles get

        stance ankle += k_p e + k_d w      pushes the body back over the foot
        swing ankle  += -k_level e         keeps the swing sole as level as planned, so it lands flat

    The two are mixed per foot by its share of the measured sole load (LF+LB vs RF+RB). Both act
    on ankle pitch and ankle roll. A correction is limited to ``max_correction`` [rad]. Gains are
    in rad/rad and rad/(rad/s).
    """

    k_p: float = 0.5
    k_d: float = 0.05
    k_level: float = 1.0
    max_correction: float = 0.2

    def __post_init__(self) -> None:
        vals = (self.k_p, self.k_d, self.k_level, self.max_correction)
        if not all(math.isfinite(v) and v >= 0 for v in vals) or self.max_correction <= 0:
            raise ValueError(f"stabilizer gains must be finite and >= 0 (max_correction > 0), got {vals}")


@dataclass
class Sample:
    """One control sample of a run, passed to ``on_sample`` (for publishing).

    qpos, qvel, torque: (25,) in ``joint_names`` order [rad, rad/s, N·m];
    pressures: (4,) [N] in order LF, LB, RF, RB; time: s since the run started (sim time), i.e.
    (index + 1) / control_rate; index: the control sample's 0-based index within the run;
    base: (7,) the free root joint's qpos (chest position [m] and orientation w, x, y, z in the
    world), for the poses on /tf; None where the producer has no root (older callers).
    """

    repetition: int
    phase: int
    time: float
    joint_names: tuple[str, ...]
    qpos: np.ndarray
    qvel: np.ndarray
    torque: np.ndarray
    pressures: np.ndarray
    index: int = -1
    base: Optional[np.ndarray] = None


@dataclass
class CapturedStates:
    """The states a run captured on its ``sample_every`` grid (``TrialRunner.run(capture=True)``),
    up to and including a fall: M samples with control sample ``index`` (M,), ``times`` (M,) [s
    since the run started, (index + 1) / control rate, as ``Sample.time``], ``phase`` (M,),
    ``qpos`` / ``qvel`` / ``torque`` (M, 25) in ``joint_names`` order [rad, rad/s, N·m],
    ``pressures`` (M, 4) [N] LF, LB, RF, RB, ``base`` (M, 7) the free root joint's qpos: the
    grid's samples and the run's last one, as ``on_sample`` sees them."""

    index: np.ndarray
    times: np.ndarray
    phase: np.ndarray
    qpos: np.ndarray
    qvel: np.ndarray
    torque: np.ndarray
    pressures: np.ndarray
    base: np.ndarray


@dataclass
class RunOutcome:
    """Result of one run.

    fell: True if the run was aborted by a fall; fall_time [s since run start] (nan if no fall);
    fall_reason: text ('' if no fall).
    pressures: (N, 4) [N] LF, LB, RF, RB over exactly the executed candidate samples (N = all the
        candidate's samples unless it fell); pressure_times: (N,) [s since candidate start].
    torso: (M, 3) [m] chest (root) position over the whole run at the control rate;
    torso_times: (M,) [s since run start] (our addition).
    lateral_swing: m, mean over the executed candidate cycles of half the peak-to-peak lateral
        (perpendicular to the initial heading) torso displacement; nan if no whole cycle ran.
    forward_distance: m, torso displacement along the initial heading over the executed candidate
        samples.
    n_cycles: number of candidate cycles executed completely.
    """

    fell: bool
    fall_time: float
    fall_reason: str
    pressures: np.ndarray
    pressure_times: np.ndarray
    torso: np.ndarray
    lateral_swing: float
    forward_distance: float
    n_cycles: int
    torso_times: np.ndarray = field(default_factory=lambda: np.zeros(0))
    repetition: int = 0
    seed: int = 0
    captured: Optional[CapturedStates] = None


def validate_gait(model: mujoco.MjModel, gait: Gait, control_rate: Optional[float] = None,
                  min_samples_per_cycle: int = 10) -> None:
    """Check that ``gait`` can be executed on ``model``; raise ``ValueError`` naming the problem.

    Checks: joint names known (HOAP-2 joints with actuators) and unique; positions shape (T, J)
    matching times (T,); finite values; at least one cycle, at least ``min_samples_per_cycle``
    samples per cycle, T a whole number of cycles; uniform times starting at 0 (and matching
    ``control_rate`` [Hz] if given); every angle within its joint's limits.
    """
    names = tuple(gait.joint_names)
    if len(names) == 0:
        raise ValueError("gait has no joints")
    unknown = [n for n in names if n not in ALL_JOINTS
               or mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) < 0]
    if unknown:
        raise ValueError(f"unknown joint name(s): {', '.join(unknown)}")
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise ValueError(f"duplicate joint name(s): {', '.join(dup)}")
    pos = np.asarray(gait.positions, dtype=float)
    times = np.asarray(gait.times, dtype=float)
    if pos.ndim != 2 or pos.shape[1] != len(names):
        raise ValueError(f"positions must have shape (T, {len(names)}), got {pos.shape}")
    if times.ndim != 1 or len(times) != pos.shape[0]:
        raise ValueError(f"times has {times.size} entries but positions has {pos.shape[0]} rows")
    bad = ~np.isfinite(pos)
    if bad.any():
        cols = sorted({names[j] for j in np.nonzero(bad)[1]})
        raise ValueError(f"positions contain NaN/inf for joint(s): {', '.join(cols)}")
    if not np.all(np.isfinite(times)):
        raise ValueError("times contain NaN/inf")
    if not (np.isfinite(gait.cycle_period) and gait.cycle_period > 0):
        raise ValueError(f"cycle_period must be positive, got {gait.cycle_period}")
    if int(gait.n_cycles) < 1:
        raise ValueError(f"n_cycles must be >= 1, got {gait.n_cycles}")
    if len(times) < 2:
        raise ValueError(f"too few points: {len(times)}")
    dt = np.diff(times)
    if abs(times[0]) > 1e-9 or np.any(dt <= 0) or np.ptp(dt) > 1e-6 * max(1.0, dt.mean()):
        raise ValueError("times must start at 0 and be uniformly spaced")
    dt0 = float(dt.mean())
    if control_rate is not None and abs(dt0 * control_rate - 1.0) > 1e-6:
        raise ValueError(f"gait sampled at {1 / dt0:.4g} Hz but the simulator runs at {control_rate:.4g} Hz")
    spc_f = gait.cycle_period / dt0
    spc = int(round(spc_f))
    if abs(spc_f - spc) > 1e-6:
        raise ValueError(f"cycle_period {gait.cycle_period} s is not a whole number of samples ({spc_f:.4f})")
    if spc < min_samples_per_cycle:
        raise ValueError(f"too few points per cycle: {spc} < {min_samples_per_cycle}")
    if len(times) != spc * int(gait.n_cycles):
        raise ValueError(f"wrong length: {len(times)} points is not {gait.n_cycles} whole cycles "
                         f"of {spc} points ({spc * int(gait.n_cycles)})")
    lim = joint_limits(model, names)
    tol = 1e-6
    lo = pos < lim[:, 0] - tol
    hi = pos > lim[:, 1] + tol
    if lo.any() or hi.any():
        msgs = []
        for j, n in enumerate(names):
            if lo[:, j].any() or hi[:, j].any():
                msgs.append(f"{n} [{pos[:, j].min():.4f}, {pos[:, j].max():.4f}] outside "
                            f"[{lim[j, 0]:.4f}, {lim[j, 1]:.4f}] rad")
        raise ValueError("out-of-limit angles: " + "; ".join(msgs))


def clip_to_limits(model: mujoco.MjModel, gait: Gait) -> Gait:
    """A copy of ``gait`` with every angle clipped into its joint's range (for candidates built by
    blending toward data that leaves the robot's range, e.g. a human knee at -5 deg)."""
    lim = joint_limits(model, gait.joint_names)
    return dataclasses.replace(gait, positions=np.clip(gait.positions, lim[:, 0], lim[:, 1]))


def check_sample_every(sample_every) -> int:
    """``sample_every`` of ``TrialRunner.run`` as an int; ``ValueError`` unless an integer >= 1."""
    if isinstance(sample_every, (bool, np.bool_)) or not isinstance(sample_every, (int, np.integer)):
        raise ValueError(f"sample_every must be an integer >= 1 (call on_sample every k-th control "
                         f"sample), got {sample_every!r}")
    if sample_every < 1:
        raise ValueError(f"sample_every must be >= 1 (call on_sample every k-th control sample), "
                         f"got {sample_every}")
    return int(sample_every)


def _smooth(s: np.ndarray) -> np.ndarray:
    """Blend weight (1 - cos(pi s)) / 2 for s in [0, 1]."""
    return 0.5 - 0.5 * np.cos(np.pi * np.clip(s, 0.0, 1.0))


class TrialRunner:
    """Executes candidate gaits on one MuJoCo model (one ``MjData``; not thread-safe).

    The model must have the sensors of ``hoap2.xml`` (``torso_pos``, ``imu_quat``, the four sole
    touch sensors); non-foot floor contacts are detected through the ``fall_*`` contact sensors of
    ``scene.xml`` (a scene without them gets no contact-based fall detection). Recorded signals
    are sensor values, i.e. the state at the start of the last physics step of each control
    period (one physics step, 5 ms, before the control sample's end).

    model: compiled scene (default ``load_model()``); its servo gains and floor friction at
    construction are the nominal values the per-run noise perturbs (and restores after ``run``),
    so a model must not be shared by runners that run concurrently (give each worker its own).
    initial_gait: the robot's stable initial
    gait (default ``cpg_gait()`` at ``control_rate``), which every run walks into first and
    returns to; noise: ``NoiseConfig``; control_rate: Hz, the rate of gait samples and of the
    controller (must divide into whole physics steps).
    """

    def __init__(self, model: Optional[mujoco.MjModel] = None, initial_gait: Optional[Gait] = None,
                 noise: NoiseConfig = NoiseConfig(), control_rate: float = CONTROL_RATE_HZ,
                 timing: TrialTiming = TrialTiming(), fall: FallConfig = FallConfig(),
                 stabilizer: Optional[StabilizerConfig] = None):
        self.model = load_model() if model is None else model
        self.data = mujoco.MjData(self.model)
        self.stabilizer = stabilizer
        self.control_rate = float(control_rate)
        self.noise = noise
        self.timing = timing
        self.fall = fall
        m = self.model
        steps = 1.0 / (self.control_rate * m.opt.timestep)
        self.nstep = int(round(steps))
        if self.nstep < 1 or abs(steps - self.nstep) > 1e-6:
            raise ValueError(f"control period 1/{control_rate} s is not a whole number of "
                             f"physics steps of {m.opt.timestep} s")
        self.joint_names = ALL_JOINTS
        self.act = actuator_indices(m, ALL_JOINTS)
        self.qadr = qpos_indices(m, ALL_JOINTS)
        self.vadr = dof_indices(m, ALL_JOINTS)
        free = [j for j in range(m.njnt) if m.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        #: qpos slice of the free root joint (position + quaternion), for Sample.base
        self.base_qadr = slice(int(m.jnt_qposadr[free[0]]), int(m.jnt_qposadr[free[0]]) + 7) if free else slice(0, 0)
        self.padr = pressure_indices(m)
        self.limits = joint_limits(m, ALL_JOINTS)
        self.ctrl_lo = np.where(m.actuator_ctrllimited[self.act].astype(bool),
                                m.actuator_ctrlrange[self.act, 0], -np.inf)
        self.ctrl_hi = np.where(m.actuator_ctrllimited[self.act].astype(bool),
                                m.actuator_ctrlrange[self.act, 1], np.inf)
        self.foot_mask = foot_geom_mask(m)
        self.fall_sensors = fall_sensor_slice(m)
        self._torso_cols = np.arange(sensor_slice(m, "torso_pos").start, sensor_slice(m, "torso_pos").stop)
        self._quat_cols = np.arange(sensor_slice(m, "imu_quat").start, sensor_slice(m, "imu_quat").stop)
        self._gyro_cols = np.arange(sensor_slice(m, "imu_gyro").start, sensor_slice(m, "imu_gyro").stop)
        # stabiliser: ankle actuators (pitch, roll) of each foot, sole sites for the planned tilt
        self._ankle_act = {side: np.asarray([self.act[ALL_JOINTS.index(f"{side}leg_joint_5")],
                                             self.act[ALL_JOINTS.index(f"{side}leg_joint_6")]])
                           for side in ("l", "r")}
        self._sole_sites = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, s) for s in ("l_foot", "r_foot")]
        # sensor ids in sensordata order (for naming the body in the fall reason)
        self._fall_sensor_ids = sorted((i for i in range(m.nsensor) if m.sensor(i).name.startswith("fall_")),
                                       key=lambda i: int(m.sensor_adr[i]))
        self.floor_geom = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        self.root_body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "chest")
        # nominal values restored before every run (noise modifies them in place)
        self._friction0 = m.geom_friction[self.floor_geom].copy()
        self._gain0 = m.actuator_gainprm[:, 0].copy()
        self._bias0 = m.actuator_biasprm[:, :3].copy()
        if initial_gait is None:
            initial_gait = cpg_gait(CPGParams(), n_cycles=1, control_rate=self.control_rate)
        validate_gait(m, initial_gait, self.control_rate)
        self.initial_gait = initial_gait
        self.standing = self._standing_full(initial_gait)       # (25,) in ALL_JOINTS order
        self._init_full = self._full(initial_gait)              # (Ng, 25) in ALL_JOINTS order
        self.standing_height = self._resting_height(self.standing)

    # ------------------------------------------------------------------ set-up helpers
    def _standing_full(self, gait: Gait) -> np.ndarray:
        stand = np.zeros(len(ALL_JOINTS))
        sp = gait.standing_pose()
        for k, n in enumerate(gait.joint_names):
            stand[ALL_JOINTS.index(n)] = sp[k]
        return np.clip(stand, self.limits[:, 0], self.limits[:, 1])

    def _full(self, gait: Gait, fill: Optional[np.ndarray] = None) -> np.ndarray:
        """(T, 25) trajectory in ALL_JOINTS order; joints the gait lacks come from ``fill``
        ((T, 25), default the standing pose of the initial gait / zeros)."""
        T = len(gait.times)
        if fill is None:
            out = np.tile(self.standing, (T, 1))
        else:
            out = fill.copy()
        cols = [ALL_JOINTS.index(n) for n in gait.joint_names]
        out[:, cols] = gait.positions
        return out

    def _resting_height(self, pose: np.ndarray) -> float:
        """Root height [m] at which the pose's lowest sole point touches z = 0 (upright root)."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        d.qpos[self.qadr] = pose
        d.qpos[2] = 1.0
        mujoco.mj_kinematics(m, d)
        low = np.inf
        for g in np.nonzero(self.foot_mask)[0]:
            if g == self.floor_geom:
                continue
            # lowest point of a capsule/box geom: centre z minus its vertical half extent
            R = d.geom_xmat[g].reshape(3, 3)
            size = m.geom_size[g]
            if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_CAPSULE:
                ext = size[0] + abs(R[2, 2]) * size[1]
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_BOX:
                ext = float(np.abs(R[2]) @ size)
            elif m.geom_type[g] == mujoco.mjtGeom.mjGEOM_SPHERE:
                ext = size[0]
            else:
                ext = m.geom_rbound[g]
            low = min(low, d.geom_xpos[g, 2] - ext)
        return 1.0 - low

    def planned_tilt(self, targets: np.ndarray) -> np.ndarray:
        """(N, 2) [rad] torso (chest) pitch and roll that the targets (N, 25, ALL_JOINTS order) plan
        relative to the stance sole (the lower of the two soles), from forward kinematics on a
        private MjData. Pitch + = chest leaning forward; roll + = rotation about +x."""
        m = self.model
        d = mujoco.MjData(m)
        d.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)
        out = np.empty((len(targets), 2))
        sl, sr = self._sole_sites
        for i, q in enumerate(targets):
            d.qpos[self.qadr] = q
            mujoco.mj_kinematics(m, d)
            s = sl if d.site_xpos[sl, 2] <= d.site_xpos[sr, 2] else sr
            up = d.site_xmat[s].reshape(3, 3).T[:, 2]          # chest up axis in the sole frame
            out[i] = (math.atan2(up[0], up[2]), math.atan2(-up[1], up[2]))
        return out

    def schedule(self, candidate: Gait, rng: Optional[np.random.Generator] = None
                 ) -> tuple[np.ndarray, np.ndarray, slice]:
        """Control targets of one run.

        Returns (targets (N, 25) [rad] in ALL_JOINTS order, phase (N,) int, candidate slice).
        With ``rng`` the actuator noise is added. Targets are clipped to the control range and
        rate-limited to ``MAX_VELOCITY_RAD_S``.
        """
        rate = self.control_rate
        S = self.standing
        G = self._init_full
        NG = len(G)
        spcG = self.initial_gait.samples_per_cycle
        # the candidate, with joints it lacks taken from the initial gait at the same phase
        Cfill = G[np.arange(len(candidate.times)) % NG]
        C = self._full(candidate, fill=Cfill)
        NC = len(C)
        spcC = candidate.samples_per_cycle
        tm = self.timing
        n_idle = int(round(tm.settle * rate))
        n_ramp = int(round(tm.ramp_in_cycles * spcG))
        n_lead = int(round(tm.lead_cycles * spcG))
        n_bin = int(round(tm.blend_in_cycles * spcG))
        n_bout = int(round(tm.blend_out_cycles * spcG))
        n_rout = int(round(tm.ramp_out_cycles * spcG))
        n_fin = int(round(tm.final_settle * rate))

        segs, phases = [], []
        # idle
        segs.append(np.tile(S, (n_idle, 1))); phases.append(np.full(n_idle, PHASE_IDLE))
        # ramp in + lead + blend in: initial gait from its phase 0, candidate phase-aligned so that
        # its sample 0 falls on the first candidate sample
        n_pre = n_ramp + n_lead + n_bin
        k = np.arange(n_pre)
        g = G[k % NG]
        e = _smooth(k / max(n_ramp, 1)) if n_ramp else np.ones(n_pre)
        pre = S + e[:, None] * (g - S)
        if n_bin:
            kb = np.arange(n_bin)
            w = _smooth((kb + 1) / n_bin)[:, None]
            c_idx = (kb - n_bin) % spcC                      # candidate's first cycle, wrapped
            pre[n_ramp + n_lead:] = (1 - w) * pre[n_ramp + n_lead:] + w * C[c_idx]
        segs.append(pre); phases.append(np.full(n_pre, PHASE_BLEND_IN))
        # candidate
        segs.append(C); phases.append(np.full(NC, PHASE_CANDIDATE))
        # blend out: candidate -> initial gait -> standing. Both continue periodically with their
        # LAST cycle (a recorded walk's first cycle is a start-up transient, its last cycle is
        # the steady state that the motion actually ends in).
        n_post = n_bout + n_rout
        k = np.arange(n_post)
        gk = G[NG - spcG + (k % spcG)]
        ck = C[NC - spcC + (k % spcC)]
        w = _smooth((k + 1) / max(n_bout, 1))[:, None] if n_bout else np.ones((n_post, 1))
        walk = (1 - w) * ck + w * gk
        e = 1.0 - _smooth((k - n_bout + 1) / max(n_rout, 1)) if n_rout else np.ones(n_post)
        e = np.where(k < n_bout, 1.0, e)
        post = S + e[:, None] * (walk - S)
        segs.append(post); phases.append(np.full(n_post, PHASE_BLEND_OUT))
        segs.append(np.tile(S, (n_fin, 1))); phases.append(np.full(n_fin, PHASE_BLEND_OUT))

        # Idle and final settle: hold the standing pose for their first half, and in the idle's
        # second half move smoothly to the first walking target (and in the final settle from the
        # last walking target). With the default schedule both ends are the standing pose
        # already; with ramp/blend cycles set to 0 (e.g. a recorded walk that starts from its
        # own stance) this avoids a step change of the targets.
        walk = [x for x in segs[1:-1] if len(x)]
        if walk and n_idle:
            first = walk[0][0]
            h = n_idle // 2
            w = _smooth((np.arange(n_idle - h) + 1) / max(n_idle - h, 1))[:, None]
            segs[0][h:] = S + w * (first - S)
        if walk and n_fin:
            last = walk[-1][-1]
            h = n_fin - n_fin // 2
            w = _smooth((np.arange(h) + 1) / h)[:, None]
            segs[-1][:h] = last + w * (S - last)
        targets = np.concatenate(segs, axis=0)
        phase = np.concatenate(phases)
        if rng is not None and self.noise.actuator_std > 0:
            targets = targets + self._actuator_noise(rng, targets.shape)
        targets = np.clip(targets, self.ctrl_lo, self.ctrl_hi)
        targets = self._rate_limit(targets, S)
        start = n_idle + n_pre
        return targets, phase, slice(start, start + NC)

    def _actuator_noise(self, rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
        """(N, 25) target noise [rad]: AR(1) y[n] = a y[n-1] + sqrt(1 - a^2) x[n], x ~ N(0, std^2),
        a = exp(-dt / tau), started from its stationary distribution."""
        nz = self.noise
        x = rng.normal(0.0, nz.actuator_std, shape)
        if nz.actuator_tau <= 0:
            return x
        a = math.exp(-1.0 / (self.control_rate * nz.actuator_tau))
        b = math.sqrt(1.0 - a * a)
        zi = ((1.0 - b) * x[0])[None, :]   # y[0] = b x[0] + zi = x[0]: stationary start
        y, _ = lfilter([b], [1.0, -a], x, axis=0, zi=zi)
        return y

    def _rate_limit(self, targets: np.ndarray, start: np.ndarray) -> np.ndarray:
        """Limit target changes to MAX_VELOCITY_RAD_S / control_rate per sample (sequential clip;
        only rows that exceed the limit cost a Python iteration beyond the vectorised check)."""
        step = MAX_VELOCITY_RAD_S / self.control_rate
        d = np.diff(targets, axis=0, prepend=start[None])
        if np.all(np.abs(d) <= step + 1e-12):
            return targets
        out = targets.copy()
        prev = start.copy()
        for i in range(len(out)):
            prev = prev + np.clip(out[i] - prev, -step, step)
            out[i] = prev
        return out

    # ------------------------------------------------------------------ running
    #: control samples between vectorised fall checks (without a per-sample callback)
    FALL_CHECK_EVERY = 25

    def _first_fall(self, blk: np.ndarray) -> tuple[int, str]:
        """First fallen row of a block of recorded sensordata rows (k, reason) or (-1, '')."""
        z = blk[:, self._torso_cols[2]]
        qx, qy = blk[:, self._quat_cols[1]], blk[:, self._quat_cols[2]]
        up_z = 1.0 - 2.0 * (qx * qx + qy * qy)      # z-component of the chest's up axis
        z_min = self.fall.min_height_ratio * self.standing_height
        low = z < z_min
        tilted = up_z < math.cos(self.fall.max_tilt)
        bad = low | tilted
        touch = None
        if self.fall.nonfoot_contact and self.fall_sensors is not None:
            touch = blk[:, self.fall_sensors] > 0
            bad = bad | touch.any(axis=1)
        if not bad.any():
            return -1, ""
        k = int(np.argmax(bad))
        if low[k]:
            return k, f"torso height {z[k]:.3f} m below {z_min:.3f} m"
        if tilted[k]:
            return k, f"torso tilt {math.degrees(math.acos(max(-1.0, min(1.0, up_z[k])))):.1f} deg"
        sid = self._fall_sensor_ids[int(np.argmax(touch[k]))]
        name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_SENSOR, sid)
        return k, f"non-foot body '{name[len('fall_'):]}' touched the floor"

    def _reset(self, rng: Optional[np.random.Generator]) -> None:
        m, d = self.model, self.data
        nz = self.noise
        self._restore_nominal()
        mujoco.mj_resetData(m, d)
        q = self.standing.copy()
        yaw, drop = 0.0, 0.0
        if rng is not None:
            q = q + rng.normal(0.0, nz.joint_std, q.shape) if nz.joint_std > 0 else q
            q = np.clip(q, self.limits[:, 0], self.limits[:, 1])
            yaw = rng.normal(0.0, nz.yaw_std) if nz.yaw_std > 0 else 0.0
            drop = rng.uniform(0.0, nz.drop_max) if nz.drop_max > 0 else 0.0
            lo, hi = nz.friction_range
            m.geom_friction[self.floor_geom, 0] = self._friction0[0] * rng.uniform(lo, hi)
            if nz.kp_std > 0:
                scale = np.clip(1.0 + rng.normal(0.0, nz.kp_std, m.nu), 0.5, 1.5)
                m.actuator_gainprm[:, 0] = self._gain0 * scale
                m.actuator_biasprm[:, 1:3] = self._bias0[:, 1:3] * scale[:, None]
        d.qpos[self.qadr] = q
        d.qpos[0:2] = 0.0
        d.qpos[2] = self.standing_height + 0.0005 + drop   # 0.5 mm above: no initial penetration
        d.qpos[3:7] = [math.cos(yaw / 2), 0.0, 0.0, math.sin(yaw / 2)]
        d.ctrl[self.act] = self.standing
        mujoco.mj_forward(m, d)
        self._heading = np.array([math.cos(yaw), math.sin(yaw)])

    def run(self, candidate: Gait, repetitions: int = RUNS_PER_EVALUATION, seed: int = 0,
            on_sample: Optional[Callable[[Sample], None]] = None,
            should_stop: Optional[Callable[[], bool]] = None,
            sample_every: int = 1, capture: bool = False) -> list[RunOutcome]:
        """Execute ``candidate`` ``repetitions`` times (noise seeded by (seed, repetition)).

        on_sample(Sample) is called for every ``sample_every``-th control sample of a run
        (indices 0, k, 2k, ...) and for the run's last sample (index N - 1); the default 1 =
        after every control sample. A run that falls ends at its fall sample: on_sample never
        sees a sample after it (with k = 1 it sees the fall sample itself; with k > 1 the grid
        samples up to and including it). With k > 1 the calls for a block of
        ``FALL_CHECK_EVERY`` samples are made after that block has been checked for a fall
        (vectorised, as without a callback), so they lag the simulation by < 1 block; the
        outcome is the same for every k. should_stop() is polled every 10 control samples and,
        when it returns True, the current run is abandoned and the runs completed so far are
        returned. ``capture``: each outcome's ``captured`` holds the states of those same samples
        (what on_sample would see), with or without ``on_sample``: a caller that needs them
        only at the run's end (the sim node's per-run batch) pays no Python call per sample.
        Raises ``ValueError`` for an invalid candidate or ``sample_every``.
        """
        sample_every = check_sample_every(sample_every)
        validate_gait(self.model, candidate, self.control_rate)
        outcomes = []
        try:
            for rep in range(int(repetitions)):
                rng = np.random.default_rng([int(seed), rep])
                out = self._run_once(candidate, rng, rep, seed, on_sample, should_stop, sample_every, capture)
                if out is None:
                    break
                outcomes.append(out)
        finally:
            self._restore_nominal()
        return outcomes

    def _restore_nominal(self) -> None:
        """Undo the per-run noise on the model (floor friction, servo gains)."""
        m = self.model
        m.geom_friction[self.floor_geom] = self._friction0
        m.actuator_gainprm[:, 0] = self._gain0
        m.actuator_biasprm[:, :3] = self._bias0

    def _run_once(self, candidate: Gait, rng, rep: int, seed: int, on_sample, should_stop,
                  sample_every: int = 1, capture: bool = False) -> Optional[RunOutcome]:
        m, d = self.model, self.data
        targets, phase, cand = self.schedule(candidate, rng)
        stab = self.stabilizer
        plan = self.planned_tilt(targets) if stab is not None else None
        self._reset(rng)
        N = len(targets)
        nstep = self.nstep
        dt_c = 1.0 / self.control_rate
        act = self.act
        if not np.array_equal(act, np.arange(m.nu)):
            targets = targets[:, np.argsort(act)]         # columns in actuator order
        ctrl = d.ctrl
        sensordata = d.sensordata
        # The loop only copies the whole sensordata row (pressures, torso position, IMU quaternion,
        # fall contact flags: all computed in C) per control sample; fall tests run vectorised on
        # blocks of ``FALL_CHECK_EVERY`` samples. A fall is therefore located at its exact sample,
        # and at most FALL_CHECK_EVERY - 1 samples are simulated after it (then discarded).
        rec = np.empty((N, m.nsensordata))
        # With a callback at every sample (sample_every = 1) check every sample before the next
        # one, so nothing after a fall is ever passed on. With sample_every = k > 1 the state of
        # every k-th sample (and of the last) is captured into per-run buffers and handed to
        # on_sample only after its block has been checked for a fall (blocks stay vectorised).
        # ``capture`` uses the same buffers (with k = 1 too), handed over in the outcome.
        calls = on_sample is not None
        every = check_sample_every(sample_every) if (calls or capture) else 0
        inline = every == 1 and calls and not capture
        buffered = every >= 1 and not inline
        block = 1 if inline else self.FALL_CHECK_EVERY
        last = N - 1
        if buffered:
            n_slots = last // every + 2
            b_q = np.empty((n_slots, len(self.qadr)))
            b_v = np.empty((n_slots, len(self.vadr)))
            b_f = np.empty((n_slots, len(act)))
            b_i = np.empty(n_slots, dtype=np.int64)
            b_b = np.empty((n_slots, self.base_qadr.stop - self.base_qadr.start))
            badr = self.base_qadr
            qadr, vadr = self.qadr, self.vadr
            qpos, qvel, afrc = d.qpos, d.qvel, d.actuator_force
            take = np.take
            padr, names = self.padr, self.joint_names
            cap = [0, 0]          # slots captured, slots delivered
            nxt = 0               # next sample index on the grid

            def deliver(upto: int) -> None:
                """Call on_sample for the captured samples with index <= upto, in order."""
                if not calls:               # capture only: the outcome hands the buffers over
                    return
                j, n = cap[1], cap[0]
                while j < n and b_i[j] <= upto:
                    i_ = int(b_i[j])
                    on_sample(Sample(rep, int(phase[i_]), (i_ + 1) * dt_c, names, b_q[j], b_v[j], b_f[j],
                                     rec[i_, padr], i_, b_b[j]))
                    j += 1
                cap[1] = j
        fell, fall_time, reason = False, float("nan"), ""
        n_done = N
        step = mujoco.mj_step
        i0 = 0
        if stab is not None:
            qc, gc, pc = self._quat_cols, self._gyro_cols, self.padr
            al, ar = self._ankle_act["l"], self._ankle_act["r"]
            lim = stab.max_correction
            lo, hi = self.ctrl_lo[np.argsort(act)], self.ctrl_hi[np.argsort(act)]
        for i in range(N):
            ctrl[:] = targets[i]
            if stab is not None and i:
                # ankle strategy from the IMU (see StabilizerConfig); sensordata is the last sample's
                w_, x_, y_, z_ = sensordata[qc]
                up = (2 * (x_ * z_ + w_ * y_), 2 * (y_ * z_ - w_ * x_), 1 - 2 * (x_ * x_ + y_ * y_))
                e = np.array((math.atan2(up[0], up[2]), math.atan2(-up[1], up[2]))) - plan[i - 1]
                rate = np.array((sensordata[gc[1]], sensordata[gc[0]]))
                p_ = sensordata[pc]
                load = p_.sum()
                f_l = (p_[0] + p_[1]) / load if load > 1e-6 else 0.5
                u_st = np.clip(stab.k_p * e + stab.k_d * rate, -lim, lim)
                u_sw = np.clip(-stab.k_level * e, -lim, lim)
                ctrl[al] += f_l * u_st + (1 - f_l) * u_sw
                ctrl[ar] += (1 - f_l) * u_st + f_l * u_sw
                np.clip(ctrl, lo, hi, out=ctrl)
            step(m, d, nstep=nstep)
            rec[i] = sensordata
            if inline:
                on_sample(Sample(rep, int(phase[i]), (i + 1) * dt_c, self.joint_names,
                                 d.qpos[self.qadr].copy(), d.qvel[self.vadr].copy(),
                                 d.actuator_force[act].copy(), sensordata[self.padr].copy(), i,
                                 d.qpos[self.base_qadr].copy()))
            elif buffered and (i == nxt or i == last):
                c = cap[0]
                take(qpos, qadr, out=b_q[c])
                take(qvel, vadr, out=b_v[c])
                take(afrc, act, out=b_f[c])
                b_b[c] = qpos[badr]
                b_i[c] = i
                cap[0] = c + 1
                if i == nxt:
                    nxt += every
            if i - i0 + 1 == block or i == N - 1:
                k, why = self._first_fall(rec[i0:i + 1])
                if k >= 0:
                    fell, reason = True, why
                    n_done = i0 + k + 1                 # samples up to and including the fall
                    fall_time = n_done * dt_c
                    if buffered:
                        deliver(n_done - 1)
                    break
                if buffered:
                    deliver(i)
                i0 = i + 1
            if should_stop is not None and i % 10 == 9 and should_stop():
                if buffered:             # pass on what ran before the stop (up to a fall)
                    k, _ = self._first_fall(rec[i0:i + 1])
                    deliver(i if k < 0 else i0 + k)
                return None
        sd = rec[:n_done]
        press = sd[:, self.padr]
        torso = sd[:, self._torso_cols]
        # --- outcome over the executed candidate samples
        c0, c1 = cand.start, min(cand.stop, n_done)
        n_exec = max(0, c1 - c0)
        spc = candidate.samples_per_cycle
        pr = press[c0:c0 + n_exec].copy()
        tor = torso[:n_done].copy()
        n_cyc = n_exec // spc
        heading = self._heading
        lateral_axis = np.array([-heading[1], heading[0]])
        if n_exec > 0:
            seg = torso[c0:c0 + n_exec, :2]
            fwd = float((seg[-1] - seg[0]) @ heading) if n_exec > 1 else 0.0
            lat = seg @ lateral_axis
            if n_cyc:
                amps = [np.ptp(lat[k * spc:(k + 1) * spc]) / 2 for k in range(n_cyc)]
                swing = float(np.mean(amps))
            else:
                swing = float("nan")
        else:
            fwd, swing = 0.0, float("nan")
        captured = None
        if capture:     # the captured slots up to and including the last executed sample
            # (views: the buffers are this run's own)
            m_ = int(np.searchsorted(b_i[:cap[0]], n_done - 1, side="right"))
            idx = b_i[:m_]
            captured = CapturedStates(index=idx, times=(idx + 1) * dt_c, phase=np.asarray(phase)[idx],
                                      qpos=b_q[:m_], qvel=b_v[:m_], torque=b_f[:m_],
                                      pressures=rec[idx][:, self.padr], base=b_b[:m_])
        return RunOutcome(fell=fell, fall_time=fall_time, fall_reason=reason, pressures=pr,
                          pressure_times=np.arange(n_exec) * dt_c, torso=tor,
                          lateral_swing=swing, forward_distance=fwd, n_cycles=int(n_cyc),
                          torso_times=np.arange(1, n_done + 1) * dt_c, repetition=rep, seed=int(seed),
                          captured=captured)

    def run_initial(self, n_cycles: int = 5, repetitions: int = 1, seed: int = 0, **kw) -> list[RunOutcome]:
        """Run the initial gait itself as the candidate (``n_cycles`` cycles)."""
        return self.run(self.initial_gait.repeat(n_cycles), repetitions=repetitions, seed=seed, **kw)
