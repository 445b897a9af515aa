"""The margin study: bisection for the largest stable alpha, and one real study end to end."""
import math

import pytest

from gait_optimizer_node import margin
from gait_optimizer_node.margin import Probe, largest_stable


@pytest.mark.parametrize("limit", [0.0, 0.12, 0.37, 0.99, 1.0])
def test_bisection_finds_the_largest_stable_alpha_to_the_resolution(limit):
    calls = []

    def judge_at(a):
        calls.append(a)
        return Probe(alpha=a, stable=a <= limit + 1e-12, reason="" if a <= limit else "fell")

    ok, fail, n = largest_stable(judge_at, 0.05)
    assert calls[0] == 1.0 and n == len(calls)
    assert ok.alpha <= limit + 1e-12
    if limit >= 1.0:
        assert fail is None and ok.alpha == 1.0
    else:
        assert not fail.stable and fail.alpha > limit
        assert fail.alpha - ok.alpha <= 0.05 + 1e-9


def test_margin_command_writes_table_csv_and_plot(tmp_path):
    rows = margin.run_margin(margin.build_parser().parse_args(
        ["--studies", "hip_pitch", "--balance", "none", "com", "--noise", "0", "--repetitions", "1",
         "--resolution", "0.25", "--workers", "1", "--out", str(tmp_path)]))
    assert {(r["balance"], r["stabilizer"]) for r in rows} == {(b, s) for b in ("none", "com")
                                                              for s in ("none", "ankle")}
    for r in rows:
        assert 0.0 <= r["alpha_max"] <= 1.0
        if r["alpha_max"] < 1.0:
            assert r["fail_reason"] and r["alpha_fail"] > r["alpha_max"]
        if r["alpha_max"] > 0:          # alpha 0 is the initial gait, taken as stable unjudged
            assert math.isfinite(r["sole_pitch_at_max_deg"])
    for f in ("margin.csv", "margin.md", "margin.png"):
        assert (tmp_path / f).stat().st_size > 100


@pytest.mark.parametrize("argv, message", [(["--resolution", "0"], "resolution"),
                                           (["--noise", "-1"], "noise"), (["--workers", "0"], "workers")])
def test_margin_refuses_bad_arguments(tmp_path, argv, message):
    with pytest.raises(SystemExit, match=message):
        margin.run_margin(margin.build_parser().parse_args(argv + ["--out", str(tmp_path)]))


def test_a_study_can_hold_other_groups_at_a_fixed_alpha():
    from gait_optimizer_node.similarity import GROUP_NAMES
    a = margin.study_alpha(margin.STUDIES["knee_ankle_pitch_at_hip_pitch_1"], 0.3,
                           margin.STUDY_BASE["knee_ankle_pitch_at_hip_pitch_1"])
    expect = {"hip_pitch": 1.0, "knee": 0.3, "ankle_pitch": 0.3}
    assert list(a) == [expect.get(g, 0.0) for g in GROUP_NAMES]
    row = margin._row("knee_ankle_pitch_at_hip_pitch_1", "com", "ankle", 1.0, Probe(alpha=0.3, stable=True), None, 3)
    assert row["groups"] == "knee+ankle_pitch, hip_pitch at 1"


def test_sweep_judges_one_group_at_a_fixed_point(tmp_path):
    rows = margin.run_sweep(margin.build_parser().parse_args(
        ["--sweep", "hip_yaw", "--at", "hip_pitch=0.2", "--values", "0", "0.5", "--balance", "none",
         "--stabilizer", "none", "--noise", "0", "--verify-runs", "1", "--workers", "1", "--out", str(tmp_path)]))
    assert [r["alpha"] for r in rows] == [0.0, 0.5]
    assert all(r["at"] == "hip_pitch=0.2" and r["runs"] == 1 for r in rows)
    # hip yaw adds to the hip pitch's similarity; the point itself is the study's base
    assert 0 < rows[0]["similarity"] < rows[1]["similarity"]
    assert all(math.isfinite(r["lateral_swing_change_pct"]) for r in rows if r["falls"] == 0)
    assert "hip_yaw" in (tmp_path / "sweep.md").read_text() and (tmp_path / "sweep.csv").exists()


@pytest.mark.parametrize("argv, message", [
    (["--sweep", "tail"], "--sweep"), (["--sweep", "knee", "--at", "knee"], "--at"),
    (["--sweep", "knee", "--at", "hip_pitch=2"], "alpha must be in"), (["--sweep", "knee", "--values", "1.5"], "--values")])
def test_sweep_refuses_bad_arguments_by_name(tmp_path, argv, message):
    with pytest.raises(SystemExit, match=message):
        margin.run_sweep(margin.build_parser().parse_args(argv + ["--out", str(tmp_path)]))
