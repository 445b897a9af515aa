"""A kinematic balance filter under blended joint trajectories: flat feet, closed double support, CoM over the support.

Why: Eq. 3 blends joint angles. A human stance foot rolls from heel to toe, and human steps are
several times longer than the CPG's. Blending such joint angles into a robot with rigid flat soles
breaks three things the initial gait keeps exactly:

1. the two soles are parallel when they touch down (a blended swing foot lands on its heel or toe);
2. in double support both soles are on one plane (a blend changes the two legs' lengths by different
   amounts, so one foot would have to be under the floor);
3. the centre of mass (CoM) stays over the support (the blended body leans off the sole).

Measured on the HOAP-2 model, the knee alone at alpha = 0.5 puts both soles 13-33 deg toes-up
against the pelvis, and the two soles are up to 15 deg apart at touchdown. The robot tips over within
two cycles. The classic fix when a humanoid imitates human motion is a balance filter under the
imitated joint trajectories, as in Nakaoka et al. (2005) and Yamane & Nakamura (2003). It changes the
joints as little as possible so that the contact and balance conditions of a known stable motion
hold. Ours does this per sample, for an open-loop trial:

    minimise  sum_j  W_j (q_j - q_cand_j)^2        over the 10 leg joints below the hip yaw
    subject to  R_rel = R_target, p_rel = p_target   (pose of the swing sole in the stance sole's frame)
                c_x   = c_x_ref,  c_y = c_y_ref      (CoM over the support, see below)

- R_rel and p_rel are the swing sole's orientation and position relative to the stance sole.
- Which foot is the stance foot, and when both are, comes from the *initial* gait. Its contact
  schedule is what the candidate's timing was aligned to (preprocessing step 6).
  w_l = 1/2 + 1/2 tanh((z_r - z_l) / contact_scale), with the sole heights taken from the initial gait.
- In double support the target is R = I and z = 0: both soles flat on one plane. The step length
  (x) and the width (y) stay the candidate's.
- In single support the swing sole keeps the candidate's own tilt, scaled by the lift the initial
  gait has at that instant, so it is flat again at touchdown. Its height is at least the initial
  gait's lift, so the foot clears the floor.
- c_x_ref follows the cart-table (ZMP) solution over the candidate's own footsteps
  (``BalanceFilter.com_target``); with ``com_target="static"`` it is the initial gait's CoM in the
  same support frame. The lateral CoM c_y is held at the initial gait's profile (axis "roll").
- The joint weights W_j are uniform by default. Weighting by each joint's share of the Eq. 4
  distance was tried. It lets the filter balance a sagittal blend with 20-50 deg of hip roll and
  ankle roll (they carry almost no distance), which tips the robot over sideways.
- The waist and arm joints are never changed.

The solver is a Gauss-Newton step on a weighted minimum-norm problem with MuJoCo's analytic
Jacobians (mj_jacSite, mj_jacSubtreeCom), warm-started from the previous sample. The filter is
written by hand because no library of the field offers a kinematic balance filter for MJCF models.
It is purely kinematic: it runs on a private MjData, with the root upright at the origin. It is
deterministic, and the identity for the initial gait. A periodic candidate, which is what Eq. 3
makes of two periodic gaits, is filtered over one cycle and tiled.

Its output is the trajectory that is executed, so the Eq. 4 similarity must be computed from it
(``explicit_similarity``), not from the closed form in alpha.

Units: radians, metres. Trajectories are (T, J) arrays, columns in ``joint_names`` order.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional, Sequence

import mujoco
import numpy as np

from .model import joint_ids, joint_limits

#: The joints the filter may change, left leg then right leg (hip roll, hip pitch, knee, ankle pitch,
#: ankle roll). Hip yaw is kept: a yaw is no way to balance a sagittal CoM.
LEG_JOINTS: tuple[str, ...] = tuple(f"{s}leg_joint_{k}" for s in ("l", "r") for k in (2, 3, 4, 5, 6))
#: Sole sites (centre of each sole plate, on its bottom face), left and right.
SOLE_SITES: tuple[str, str] = ("l_foot", "r_foot")


@dataclass(frozen=True)
class BalanceFilterConfig:
    """Options of the balance filter.

    axes: CoM coordinates the filter holds: "pitch" the sagittal CoM (on the ``com_target``), "roll" the
        lateral CoM (on the initial gait's profile). Both by default: with the sagittal one alone,
        the knee at alpha 0.5 fell sideways in 5 of 5 runs; with both it held (ankle stabiliser on).
    com_target: "zmp" (default): the sagittal CoM follows the cart-table solution over the candidate's
        own footsteps (``BalanceFilter.com_target``); "static": the initial gait's CoM profile.
    contact_scale: m, the sole height difference over which support passes from one foot to the
        other (tanh scale). The CPG lifts its feet by 20 mm.
    iterations: at most this many Gauss-Newton steps per sample (each sample is warm-started
        from the last one; a sample stops once its residuals are below 1e-5 m / rad).
    max_step: rad, the largest change of one joint in one step (damping).
    weight_floor: the smallest joint weight, as a fraction of the mean weight. It keeps joints that
        carry no Eq. 4 distance from absorbing the whole correction.
    """

    axes: tuple[str, ...] = ("pitch", "roll")
    contact_scale: float = 0.004
    com_target: str = "zmp"
    lateral_target: str = "initial"
    iterations: int = 12
    weight_floor: float = 0.05
    max_step: float = 0.1

    def __post_init__(self) -> None:
        if self.lateral_target not in ("initial", "candidate"):
            raise ValueError(f"lateral_target must be 'initial' or 'candidate', got {self.lateral_target!r}")
        if self.com_target not in ("zmp", "static"):
            raise ValueError(f"com_target must be 'zmp' or 'static', got {self.com_target!r}")
        if not self.axes or any(a not in ("pitch", "roll") for a in self.axes):
            raise ValueError(f"balance axes must be a non-empty subset of ('pitch', 'roll'), got {self.axes}")
        if not (self.contact_scale > 0 and self.iterations >= 1 and self.weight_floor > 0):
            raise ValueError("contact_scale and weight_floor must be > 0 and iterations >= 1")


def _skew(v: np.ndarray) -> np.ndarray:
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


class BalanceFilter:
    """The balance filter for one initial gait (the reference whose contacts and CoM are kept).

    model: a HOAP-2 model (``load_model()``). Only kinematics are used, on a private MjData.
    joint_names: (J,) the columns of every trajectory passed in. They must include ``LEG_JOINTS``.
    reference: (T, J) radians, the initial (stable) gait.
    dt: s, sample spacing of the trajectories (the control period).
    joint_weights: optional (J,) weights of the cost. The default is uniform; pass Eq. 4 distances
        (``similarity.joint_distances(robot, human)``) to keep the similarity.
    """

    def __init__(self, model: mujoco.MjModel, joint_names: Sequence[str], reference: np.ndarray,
                 joint_weights: Optional[np.ndarray] = None,
                 config: BalanceFilterConfig = BalanceFilterConfig(), dt: float = 0.01):
        self.model = model
        if not (np.isfinite(dt) and dt > 0):
            raise ValueError(f"dt must be > 0, got {dt}")
        self.dt = float(dt)
        self.data = mujoco.MjData(model)
        self.config = config
        self.joint_names = tuple(joint_names)
        missing = [j for j in LEG_JOINTS if j not in self.joint_names]
        if missing:
            raise ValueError(f"trajectories lack the leg joints {missing}")
        self._qadr = model.jnt_qposadr[joint_ids(model, self.joint_names)].astype(int)
        self._leg_cols = np.array([self.joint_names.index(j) for j in LEG_JOINTS])
        self._leg_dofs = model.jnt_dofadr[joint_ids(model, LEG_JOINTS)].astype(int)
        self._sites = [mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, s) for s in SOLE_SITES]
        if min(self._sites) < 0:
            raise ValueError(f"model lacks the sole sites {SOLE_SITES}")
        # the floating base's body: the whole robot's subtree
        free = [j for j in range(model.njnt) if model.jnt_type[j] == mujoco.mjtJoint.mjJNT_FREE]
        self._root = int(model.jnt_bodyid[free[0]]) if free else 1
        # CoM coordinates in the support frame that the configured axes hold: pitch -> x, roll -> y
        self._coords = [c for a, c in (("pitch", 0), ("roll", 1)) if a in config.axes]
        lim = joint_limits(model, LEG_JOINTS)
        self._lo, self._hi = lim[:, 0], lim[:, 1]
        w = np.ones(len(self.joint_names)) if joint_weights is None else np.asarray(joint_weights, float)
        if w.shape != (len(self.joint_names),) or not np.all(np.isfinite(w)) or np.any(w < 0):
            raise ValueError(f"joint_weights must be ({len(self.joint_names)},) finite and >= 0")
        wl = w[self._leg_cols]
        wl = wl / wl.mean() if wl.mean() > 0 else np.ones_like(wl)
        self._winv = 1.0 / np.maximum(wl, config.weight_floor)
        ref = np.asarray(reference, dtype=float)
        if ref.ndim != 2 or ref.shape[1] != len(self.joint_names):
            raise ValueError(f"reference must be (T, {len(self.joint_names)}), got {ref.shape}")
        self.reference = ref
        self._reset()
        heights = np.array([self._sole_heights(q) for q in ref])
        self.support_weight = 0.5 + 0.5 * np.tanh((heights[:, 1] - heights[:, 0]) / config.contact_scale)
        #: (T,) m, lift of the initial gait's swing sole above the stance sole (0 in double support)
        self.reference_lift = np.abs(heights[:, 1] - heights[:, 0])
        self.reference_com = np.array([self._support_com(q, w) for q, w in zip(ref, self.support_weight)])
        self._reference_cart_table: dict[int, np.ndarray] = {}    # period -> _cart_table(reference)

    # ------------------------------------------------------------------ kinematics
    def _reset(self) -> None:
        mujoco.mj_resetData(self.model, self.data)
        self.data.qpos[3:7] = (1.0, 0.0, 0.0, 0.0)

    def _fk(self, q: np.ndarray) -> None:
        self.data.qpos[self._qadr] = q
        mujoco.mj_kinematics(self.model, self.data)
        mujoco.mj_comPos(self.model, self.data)

    def _sole_heights(self, q: np.ndarray) -> np.ndarray:
        self._fk(q)
        return self.data.site_xpos[self._sites, 2].copy()

    def _support_com(self, q: np.ndarray, w_l: float) -> np.ndarray:
        """(3,) CoM relative to the support point, in the stance sole's frame (after ``q``)."""
        self._fk(q)
        d = self.data
        sl, sr = self._sites
        p = w_l * d.site_xpos[sl] + (1 - w_l) * d.site_xpos[sr]
        R = d.site_xmat[sl if w_l >= 0.5 else sr].reshape(3, 3)
        return R.T @ (d.subtree_com[self._root] - p)

    def support_com(self, positions: np.ndarray) -> np.ndarray:
        """(T, 3) [m] CoM relative to the support point, in the stance sole's frame, per sample of a
        (T, J) trajectory with the initial gait's contact schedule (same T as the reference)."""
        pos = self._check(positions)
        self._reset()
        return np.array([self._support_com(q, w) for q, w in zip(pos, self.support_weight)])

    def relative_sole_pose(self, positions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pose of the swing sole in the stance sole's frame per sample (stance = the initial gait's
        support foot): (T, 3) position [m] and (T, 3) tilt of its normal [rad] (about y, about x, 0)."""
        return self._relative_pose(self._check(positions), self.support_weight)

    def _check(self, positions) -> np.ndarray:
        pos = np.asarray(positions, dtype=float)
        if pos.shape != self.reference.shape:
            raise ValueError(f"trajectory {pos.shape} and initial gait {self.reference.shape} differ in shape")
        if not np.all(np.isfinite(pos)):
            raise ValueError("trajectory contains NaN or inf")
        return pos

    # ------------------------------------------------------------------ filter
    def __call__(self, positions: np.ndarray, period: Optional[int] = None) -> np.ndarray:
        """The filtered trajectory (T, J) [rad] (leg joints changed, clipped to their limits).

        period: samples per cycle. When given, and when both the trajectory and the initial gait
        repeat with it, one cycle is filtered and tiled.
        """
        pos = self._check(positions)
        T = len(pos)
        if period and T % period == 0 and T > period:
            reps = T // period
            if (np.allclose(pos, np.tile(pos[:period], (reps, 1)), atol=1e-9)
                    and np.allclose(self.reference, np.tile(self.reference[:period], (reps, 1)), atol=1e-9)):
                # the cycle's last tenth first, so that sample 0 starts warm from its predecessor
                lead = max(1, period // 10)
                cyc = np.concatenate([pos[period - lead:period], pos[:period]])
                target = self.com_target(pos[:period], period)
                once = self._filter(cyc, period - lead, 2 * period, period, offset=period - lead,
                                    com_target=target)
                return np.tile(once[lead:], (reps, 1))
        return self._filter(pos, 0, T, T)

    def com_target(self, cycle: np.ndarray, period: int) -> np.ndarray:
        """(period, 3) [m] the CoM target in the support frame for one periodic cycle (period, J).

        With ``com_target`` "static" this is the initial gait's support-relative CoM. With "zmp"
        (cart-table model, our choice), the support point is followed through the cycle in world
        coordinates: each touchdown advances the stance foot by the candidate's step. The ZMP is
        then kept where the initial gait keeps it relative to the support. The sagittal CoM that
        produces that ZMP is the periodic solution of x - (h/g) x'' = x_zmp, found by FFT,
        X(w) = X_zmp(w) / (1 + (h/g) w^2), after removing the walk's mean progression (a ramp
        solves the equation by itself). The result is applied as a change against the same
        construction for the initial gait, so the initial gait keeps its own CoM exactly. Longer
        human-like steps thus move the CoM smoothly from foot to foot, instead of keeping the
        CPG's +-1.5 cm over each foot and jumping in double support.
        """
        ref = self.reference_com[:period].copy()
        if self.config.lateral_target == "candidate":
            # the lateral CoM the candidate's own (human-like) hip and ankle roll produce
            ref[:, 1] = np.array([self._support_com(q, w) for q, w in zip(cycle, self.support_weight[:period])])[:, 1]
        if self.config.com_target == "static":
            return ref
        if period not in self._reference_cart_table:          # the same for every candidate
            self._reference_cart_table[period] = self._cart_table(self.reference[:period], period)
        delta = self._cart_table(cycle, period) - self._reference_cart_table[period]
        ref[:, 0] += delta
        return ref

    def _cart_table(self, cycle: np.ndarray, period: int) -> np.ndarray:
        """(period,) [m] support-relative sagittal CoM of the cart-table walk over the candidate's
        footsteps (see ``com_target``)."""
        w = self.support_weight[:period]
        stance_left = w >= 0.5
        p_rel, _ = self._relative_pose(cycle, w)
        step_x = p_rel[:, 0]
        # world x of the stance foot: advances by the swing foot's relative x at every change of stance
        switch = np.flatnonzero(stance_left != np.roll(stance_left, 1))
        x_stance = np.zeros(period)
        for k in switch:
            x_stance[k:] += step_x[k - 1]
        advance = float(sum(step_x[k - 1] for k in switch))
        w_s = np.where(stance_left, w, 1.0 - w)
        support = x_stance + (1.0 - w_s) * step_x
        zmp = support + self.reference_com[:period, 0]
        t = np.arange(period)
        ramp = advance * t / period
        h = float(np.mean(self.reference_com[:period, 2]))
        omega = 2 * np.pi * np.fft.rfftfreq(period, d=self.dt)
        com = np.fft.irfft(np.fft.rfft(zmp - ramp) / (1.0 + (h / 9.81) * omega ** 2), n=period) + ramp
        return com - support

    def _relative_pose(self, positions: np.ndarray, weights: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        self._reset()
        out_p, out_r = [], []
        for q, w in zip(positions, weights):
            self._fk(q)
            s, o = (self._sites if w >= 0.5 else self._sites[::-1])
            Rs = self.data.site_xmat[s].reshape(3, 3)
            Ro = self.data.site_xmat[o].reshape(3, 3)
            out_p.append(Rs.T @ (self.data.site_xpos[o] - self.data.site_xpos[s]))
            n = Rs.T @ Ro[:, 2]
            out_r.append(np.array([np.arctan2(n[0], n[2]), -np.arctan2(n[1], n[2]), 0.0]))
        return np.array(out_p), np.array(out_r)

    def _filter(self, pos: np.ndarray, start: int, stop: int, period: int, offset: int = 0,
                com_target: Optional[np.ndarray] = None) -> np.ndarray:
        """Filter rows of ``pos``; row t - offset is schedule sample t (t in [start, stop)), whose
        contact schedule and CoM target are the reference's sample t mod period."""
        cfg = self.config
        d, m = self.data, self.model
        self._reset()
        out = pos.copy()
        nv = m.nv
        jp = [np.zeros((3, nv)), np.zeros((3, nv))]
        jr = [np.zeros((3, nv)), np.zeros((3, nv))]
        jc = np.zeros((3, nv))
        dofs = self._leg_dofs
        sl, sr = self._sites
        h_max = max(float(self.reference_lift.max()), 1e-6)
        warm = np.zeros(len(LEG_JOINTS))
        for t in range(start, stop):
            k = t % period
            w_l = float(self.support_weight[k])
            stance, swing = (0, 1) if w_l >= 0.5 else (1, 0)
            q_cand = pos[t - offset]
            leg_cand = q_cand[self._leg_cols]
            # the targets from the candidate itself
            self._fk(q_cand)
            Rs = d.site_xmat[self._sites[stance]].reshape(3, 3).copy()
            Rw = d.site_xmat[self._sites[swing]].reshape(3, 3).copy()
            p_rel = Rs.T @ (d.site_xpos[self._sites[swing]] - d.site_xpos[self._sites[stance]])
            lift = float(self.reference_lift[k])
            # target normal of the swing sole in the stance frame: the candidate's own tilt, scaled
            # by the initial gait's lift (flat at touchdown and lift-off); yaw about it stays free
            n_t = _scaled_tilt(Rs.T @ Rw[:, 2], min(1.0, lift / h_max))
            p_t = np.array([p_rel[0], p_rel[1], max(p_rel[2], lift) if lift > 1e-4 else 0.0])
            c_t = (self.reference_com if com_target is None else com_target)[k, self._coords]
            q = q_cand.copy()
            q[self._leg_cols] = np.clip(leg_cand + warm, self._lo, self._hi)
            for _ in range(cfg.iterations):
                self._fk(q)
                ids = (self._sites[stance], self._sites[swing])
                for i, s in enumerate(ids):
                    mujoco.mj_jacSite(m, d, jp[i], jr[i], s)
                mujoco.mj_jacSubtreeCom(m, d, jc, self._root)
                Rs = d.site_xmat[ids[0]].reshape(3, 3)
                Rw = d.site_xmat[ids[1]].reshape(3, 3)
                ps, pw = d.site_xpos[ids[0]], d.site_xpos[ids[1]]
                # orientation: tilt of the swing sole's normal against the target normal, in the
                # stance sole's frame (x, y: the two tilt directions; yaw about the normal is free)
                e_r = (Rs.T @ np.cross(Rw[:, 2], Rs @ n_t))[:2]
                J_r = (Rs.T @ (jr[1] - jr[0]))[:2][:, dofs]
                # position of the swing sole relative to the stance sole
                target_w = ps + Rs @ p_t
                e_p = target_w - pw
                J_p = (jp[1] - jp[0] + _skew(Rs @ p_t) @ jr[0])[:, dofs]
                # CoM in the support frame (support point weighted; stance-sole axes)
                sup = w_l * d.site_xpos[sl] + (1 - w_l) * d.site_xpos[sr]
                jp_l, jp_r = (jp[0], jp[1]) if stance == 0 else (jp[1], jp[0])   # jp is (stance, swing)
                js = w_l * jp_l + (1 - w_l) * jp_r
                v = d.subtree_com[self._root] - sup
                c = (Rs.T @ v)[self._coords]
                J_c = (Rs.T @ (jc - js + _skew(v) @ jr[0]))[self._coords][:, dofs]
                e_c = c_t - c
                J = np.vstack([J_r, J_p, J_c])
                e = np.concatenate([e_r, e_p, e_c])
                # weighted minimum-norm step toward the candidate under the constraints
                x = q[self._leg_cols]
                g = leg_cand - x
                Wi = self._winv
                A = (J * Wi) @ J.T + 1e-9 * np.eye(len(e))
                step = g + Wi * (J.T @ np.linalg.solve(A, e - J @ g))
                big = float(np.abs(step).max())
                if big > cfg.max_step:                  # damped: stay where the linearisation holds
                    step *= cfg.max_step / big
                q[self._leg_cols] = np.clip(x + step, self._lo, self._hi)
                if float(np.abs(e).max()) < 1e-5 and big < 1e-5:
                    break
            out[t - offset] = q
            warm = q[self._leg_cols] - leg_cand
        return out


def _scaled_tilt(n: np.ndarray, f: float) -> np.ndarray:
    """The unit vector at ``f`` (0..1) of the way from e_z to the unit vector ``n`` (3,), on the great circle."""
    ez = np.array([0.0, 0.0, 1.0])
    v = np.cross(ez, n)
    s = float(np.linalg.norm(v))
    if s < 1e-12 or f <= 0.0:
        return ez
    ang = f * np.arctan2(s, float(n[2]))
    axis = v / s
    # Rodrigues for e_z rotated by ang about an axis perpendicular to it
    return np.cos(ang) * ez + np.sin(ang) * np.cross(axis, ez)
