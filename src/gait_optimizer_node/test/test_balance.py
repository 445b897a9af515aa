"""The balance filter option (gait_sim_node.balance through GaitProblem balance="com") and the
faithful Eq. 3/Eq. 4 path it must leave unchanged."""
import numpy as np
import pytest

from gait_sim_node import trial
from gait_sim_node.gait import cpg_gait
from gait_sim_node.model import load_model
from mocap_preprocessor_node.pipeline import default_reference

from gait_optimizer_node.problem import GaitProblem
from gait_optimizer_node.similarity import GROUP_NAMES, blend_groups, explicit_similarity, similarity


@pytest.fixture(scope="module")
def setting():
    from gait_sim_node.gait import cpg_gait
    from mocap_preprocessor_node.pipeline import default_reference
    g = cpg_gait()
    ref = default_reference(g.joint_names, g.times, g.positions)
    mk = lambda b: GaitProblem.from_arrays(g.joint_names, g.times, g.positions, ref.joint_names,  # noqa: E731
                                           ref.positions, balance=b, samples_per_cycle=g.samples_per_cycle)
    return g, mk("none"), mk("com")


def _alpha(**kw):
    a = np.zeros(len(GROUP_NAMES))
    for k, v in kw.items():
        a[GROUP_NAMES.index(k)] = v
    return a


def test_faithful_path_is_eq3_and_closed_form_eq4(setting):
    g, faithful, _ = setting
    a = _alpha(knee=0.4, hip_pitch=0.2, elbow=1.0)
    assert np.array_equal(faithful.gait(a), blend_groups(faithful.robot, faithful.human, a, g.joint_names))
    assert faithful.similarity(a) == similarity(a, faithful.weights)
    assert faithful.optimizer_params("hill_climbing") == {}


def test_filter_is_the_identity_on_the_initial_gait(setting):
    g, _, balanced = setting
    out = balanced.gait(np.zeros(len(GROUP_NAMES)))
    assert np.max(np.abs(out - g.positions)) < 1e-9
    assert balanced.similarity(np.zeros(len(GROUP_NAMES))) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("alpha", [dict(knee=0.5), dict(hip_pitch=0.5, knee=0.5, ankle_pitch=0.5),
                                   {n: 0.4 for n in GROUP_NAMES}])
def test_filtered_blend_has_flat_coplanar_feet_in_double_support_and_keeps_the_com(setting, alpha):
    g, faithful, balanced = setting
    a = _alpha(**alpha)
    bf = balanced.balance_filter()
    raw = faithful.gait(a)
    out = balanced.gait(a)
    ds = bf.reference_lift < 1e-4                     # double support of the initial gait
    assert ds.sum() > 50
    p_raw, tilt_raw = bf.relative_sole_pose(raw)
    p, tilt = bf.relative_sole_pose(out)
    # the unfiltered blend breaks the contact geometry; the filter restores it
    assert np.degrees(np.abs(tilt_raw[ds, :2]).max()) > 1.0
    assert np.degrees(np.abs(tilt[ds, :2]).max()) < 1.0          # soles parallel within 1 deg
    assert np.abs(p[ds, 2]).max() < 1e-3                          # on one plane within 1 mm
    com = bf.support_com(out)
    spc = g.samples_per_cycle
    target = np.tile(bf.com_target(raw[:spc], spc), (g.n_cycles, 1))
    err = np.abs(com[:, :2] - target[:, :2])
    # on its target within 1 mm at 99 % of the samples; a few samples where a joint limit binds miss by more
    assert np.percentile(err, 99) < 1e-3 and err.max() < 5e-3
    assert np.allclose(target[:, 1], bf.reference_com[:, 1], atol=1e-4)  # lateral: the initial gait's
    # only the leg joints below the hip yaw move; waist, hip yaw and arms keep the Eq. 3 values
    from gait_sim_node.balance import LEG_JOINTS
    others = [k for k, n in enumerate(g.joint_names) if n not in LEG_JOINTS]
    assert len(others) == 11
    assert np.allclose(out[:, others], raw[:, others], atol=1e-9, rtol=0)
    # the similarity is the explicit Eq. 4 of what is executed, not the closed form
    assert balanced.similarity(a) == pytest.approx(explicit_similarity(balanced.robot, balanced.human, out))
    assert balanced.similarity(a) != pytest.approx(similarity(a, balanced.weights), rel=1e-3)


def test_optimizer_ranks_by_the_explicit_similarity_of_the_filtered_gait(setting):
    from gait_optimizer_node.optimizers import make_optimizer
    _, _, balanced = setting
    params = balanced.optimizer_params("hill_climbing")
    assert params["similarity_fn"] == balanced.similarity
    opt = make_optimizer("hill_climbing", balanced.weights, seed=3, candidates=4, **params)
    seen = []

    def evaluate(alphas):
        seen.extend(alphas)
        return [True] * len(alphas)

    res = opt.optimize(evaluate, max_iterations=2)
    assert res.similarity == pytest.approx(balanced.similarity(res.alpha))
    assert res.similarity > 0


def test_unknown_balance_mode_is_refused(setting):
    g, faithful, _ = setting
    with pytest.raises(ValueError, match="unknown balance mode 'zmp'"):
        GaitProblem.from_arrays(g.joint_names, g.times, faithful.robot, g.joint_names, faithful.human,
                                balance="zmp")


def test_filter_refuses_bad_trajectories(setting):
    _, _, balanced = setting
    bf = balanced.balance_filter()
    with pytest.raises(ValueError, match="differ in shape"):
        bf(balanced.robot[:10])
    bad = balanced.robot.copy()
    bad[3, 4] = np.nan
    with pytest.raises(ValueError, match="NaN"):
        bf(bad)


def test_zmp_target_is_the_initial_gaits_com_for_the_initial_gait_and_moves_with_longer_steps(setting):
    g, faithful, balanced = setting
    bf = balanced.balance_filter()
    spc = g.samples_per_cycle
    assert np.allclose(bf.com_target(g.positions[:spc], spc), bf.reference_com[:spc], atol=1e-12)
    longer = faithful.gait(_alpha(hip_pitch=1.0, knee=1.0, ankle_pitch=1.0))[:spc]
    span = np.ptp(bf.com_target(longer, spc)[:, 0])
    assert span > np.ptp(bf.reference_com[:spc, 0]) + 0.005    # the CoM travels farther per step


# ----------------------------------------------------------------------------- ankle stabiliser
def test_stabilizer_keeps_the_initial_gait_stable_and_plans_an_upright_torso():
    from stability_monitor_node.regularity import run_verdict
    g = cpg_gait()
    runner = trial.TrialRunner(initial_gait=g, stabilizer=trial.StabilizerConfig())
    targets, _, _ = runner.schedule(g, None)
    plan = runner.planned_tilt(targets)
    assert np.degrees(np.abs(plan).max()) < 0.5          # the CPG keeps the chest upright
    outs = runner.run(g, repetitions=3, seed=11)
    assert not any(o.fell for o in outs)
    assert all(run_verdict(o.pressures, o.n_cycles).stable for o in outs)


def test_stabilizer_with_the_balance_filter_holds_a_knee_blend_that_falls_open_loop():
    """The option's reason to exist: the knee half way to the human (alpha 0.5), balance-filtered,
    falls in most open-loop runs and walks with the ankle stabiliser (measured over seeds 0-4:
    3/5 falls open loop, 0/5 with the stabiliser)."""
    import dataclasses
    from gait_sim_node.balance import BalanceFilter
    g = cpg_gait()
    ref = default_reference(g.joint_names, g.times, g.positions)
    alpha = np.zeros(len(g.joint_names))
    for j in ("lleg_joint_4", "rleg_joint_4"):
        alpha[g.joint_names.index(j)] = 0.5
    blend = g.positions + alpha * (ref.positions - g.positions)
    model = load_model()
    pos = BalanceFilter(model, g.joint_names, g.positions)(blend, period=g.samples_per_cycle)
    cand = trial.clip_to_limits(model, dataclasses.replace(g, positions=pos, source="candidate"))
    open_loop = [o for k in range(5) for o in trial.TrialRunner(model=model, initial_gait=g).run(cand, 1, seed=k)]
    closed_runner = trial.TrialRunner(initial_gait=g, stabilizer=trial.StabilizerConfig())
    closed = [o for k in range(5) for o in closed_runner.run(cand, 1, seed=k)]
    assert sum(o.fell for o in open_loop) >= 2
    assert not any(o.fell for o in closed)
