"""Joint groups, Eq. 1, Eq. 3 and the closed form of Eq. 4 (gait_optimizer_node.similarity)."""
import numpy as np
import pytest

from gait_optimizer_node import similarity as sim

# HOAP2_SPEC.md §5 walking joints (all 25 minus head_joint_1/2 and the hands larm/rarm_joint_5).
SPEC_ALL = (["body_joint_1"] + [f"lleg_joint_{k}" for k in range(1, 7)]
            + [f"rleg_joint_{k}" for k in range(1, 7)]
            + [f"larm_joint_{k}" for k in range(1, 6)] + [f"rarm_joint_{k}" for k in range(1, 6)]
            + ["head_joint_2", "head_joint_1"])
SPEC_WALKING = [j for j in SPEC_ALL if j not in ("head_joint_1", "head_joint_2",
                                                 "larm_joint_5", "rarm_joint_5")]


def _pair(seed=0, T=50, J=len(SPEC_ALL)):
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2 * np.pi, T)[:, None]
    robot = np.sin(t * rng.uniform(1, 3, J)) * rng.uniform(0.1, 0.5, J)
    human = robot + rng.normal(0, 0.2, (T, J))
    return robot, human


def test_eleven_groups_cover_the_21_walking_joints_once():
    assert len(sim.JOINT_GROUPS) == 11 == len(sim.GROUP_NAMES)
    assert len(SPEC_WALKING) == 21
    assert sorted(sim.GROUPED_JOINTS) == sorted(SPEC_WALKING)
    assert len(set(sim.GROUPED_JOINTS)) == 21
    singles = [g for g, m in sim.JOINT_GROUPS.items() if len(m) == 1]
    assert singles == ["waist_pitch"]
    for g, members in sim.JOINT_GROUPS.items():
        if len(members) == 2:  # a left/right pair with the same joint index
            left, right = members
            assert left[0] == "l" and right[0] == "r" and left[1:] == right[1:]


def test_dist_is_eq1():
    m = np.array([[0.0, 1.0], [2.0, 3.0]])
    n = np.array([[1.0, 1.0], [0.0, 0.0]])
    assert sim.dist(m, n) == pytest.approx(1 + 0 + 4 + 9)
    assert sim.dist(m, m) == 0.0
    with pytest.raises(ValueError):
        sim.dist(m, n[:1])


def test_blend_into_is_eq3_and_validates():
    robot, human = _pair()
    alpha = np.linspace(0, 1, robot.shape[1])
    out = sim.blend_into(robot, human, alpha)
    for j in (0, 7, robot.shape[1] - 1):
        np.testing.assert_allclose(out[:, j], robot[:, j] + alpha[j] * (human[:, j] - robot[:, j]))
    np.testing.assert_allclose(sim.blend_into(robot, human, np.zeros(robot.shape[1])), robot)
    np.testing.assert_allclose(sim.blend_into(robot, human, np.ones(robot.shape[1])), human)
    with pytest.raises(ValueError, match=r"\[0, 1\]"):
        sim.blend_into(robot, human, np.full(robot.shape[1], 1.2))
    with pytest.raises(ValueError):
        sim.blend_into(robot, human, np.zeros(3))


def test_expand_alpha_shares_alpha_between_symmetric_joints_and_leaves_head_hands():
    alpha = np.arange(11) / 10.0
    per_joint = sim.expand_alpha(alpha, SPEC_ALL)
    idx = {n: k for k, n in enumerate(SPEC_ALL)}
    for g, (name, members) in enumerate(sim.JOINT_GROUPS.items()):
        for j in members:
            assert per_joint[idx[j]] == alpha[g]
    for j in ("head_joint_1", "head_joint_2", "larm_joint_5", "rarm_joint_5"):
        assert per_joint[idx[j]] == 0.0
    with pytest.raises(ValueError, match="not in joint_names"):
        sim.expand_alpha(alpha, SPEC_ALL[1:])


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_closed_form_similarity_equals_explicit_eq4(seed):
    robot, human = _pair(seed)
    # Head and hands differ between robot and human too: they are never blended.
    w = sim.group_weights(robot, human, SPEC_ALL)
    rng = np.random.default_rng(100 + seed)
    for _ in range(5):
        alpha = rng.uniform(0, 1, 11)
        current = sim.blend_groups(robot, human, alpha, SPEC_ALL)
        # Explicit Eq. 4 over the grouped (optimisable) joints.
        cols = [SPEC_ALL.index(j) for j in sim.GROUPED_JOINTS]
        explicit = sim.explicit_similarity(robot[:, cols], human[:, cols], current[:, cols])
        assert sim.similarity(alpha, w) == pytest.approx(explicit, rel=1e-12)
    assert sim.similarity(np.zeros(11), w) == 0.0
    assert sim.similarity(np.ones(11), w) == pytest.approx(1.0)


def test_similarity_with_only_walking_joints_matches_full_explicit():
    # When the trajectories hold exactly the 21 walking joints, Eq. 4 is the plain ratio.
    robot, human = _pair(5, J=21)
    w = sim.group_weights(robot, human, SPEC_WALKING)
    assert w.sum() == pytest.approx(sim.dist(robot, human))
    alpha = np.full(11, 0.5)
    cur = sim.blend_groups(robot, human, alpha, SPEC_WALKING)
    assert sim.similarity(alpha, w) == pytest.approx(sim.explicit_similarity(robot, human, cur))
    assert sim.similarity(alpha, w) == pytest.approx(0.25)


def test_similarity_rejects_identical_gaits():
    with pytest.raises(ValueError, match="zero"):
        sim.similarity(np.ones(11), np.zeros(11))


def test_correlation_matrix_properties():
    T = 200
    t = np.linspace(0, 4 * np.pi, T)
    rng = np.random.default_rng(0)
    pos = rng.normal(0, 1, (T, len(SPEC_WALKING)))
    i_lk = SPEC_WALKING.index("lleg_joint_4")
    i_rk = SPEC_WALKING.index("rleg_joint_4")
    i_lh = SPEC_WALKING.index("lleg_joint_3")
    i_rh = SPEC_WALKING.index("rleg_joint_3")
    pos[:, i_lk] = np.sin(t)
    pos[:, i_rk] = -np.sin(t)  # antiphase partner: |corr| = 1
    pos[:, i_lh] = 2 * np.sin(t) + 0.1
    pos[:, i_rh] = -np.sin(t)
    pos[:, SPEC_WALKING.index("body_joint_1")] = 0.3  # constant joint
    c = sim.correlation_matrix(pos, SPEC_WALKING)
    g = list(sim.GROUP_NAMES)
    assert c.shape == (11, 11)
    np.testing.assert_allclose(c, c.T)
    np.testing.assert_allclose(np.diag(c), 1.0)
    assert c[g.index("knee"), g.index("hip_pitch")] == pytest.approx(1.0)
    assert c[g.index("waist_pitch"), g.index("knee")] == 0.0
    assert 0.0 <= c.min() and c.max() <= 1.0
    assert c[g.index("elbow"), g.index("knee")] < 0.3  # noise vs sine
