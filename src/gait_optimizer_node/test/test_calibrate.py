"""Misclassification curves and the calibrate CLI (gait_optimizer_node.calibrate)."""
import json
import math

import numpy as np
import pytest

from gait_optimizer_node import calibrate as cal


def rec(i, regs, fell, long_fell):
    return cal.GaitRecord(i, "blend", {}, list(fell), [None if f else r for r, f in zip(regs, fell)],
                          list(long_fell), [20] * len(long_fell))


def synthetic():
    # Really stable gaits have regularity 0.8..1.2, really unstable ones 0.2..0.4 or fall.
    return [rec(0, [0.8, 1.0, 1.2], [False] * 3, [False]),
            rec(1, [0.9, 0.85, 1.1], [False] * 3, [False, False]),
            rec(2, [0.3, 0.4, 0.2], [False] * 3, [True]),
            rec(3, [0.35, 0.0, 0.3], [False, True, False], [False, True])]


def test_misclassification_rates_by_hand():
    c = cal.misclassification(synthetic(), thresholds=[0.1, 0.5, 1.0, 1.5])
    assert (c["n_gaits_stable"], c["n_gaits_unstable"]) == (2, 2)
    assert (c["n_runs_stable"], c["n_runs_unstable"]) == (6, 6)
    # g = 0.1: every non-fallen run passes -> 5 of the 6 unstable runs accepted, gait 2 accepted.
    assert c["run_unstable_accepted"][0] == pytest.approx(5 / 6)
    assert c["gait_unstable_accepted"][0] == pytest.approx(1 / 2)
    assert c["run_stable_rejected"][0] == 0.0
    # g = 0.5 separates perfectly.
    for k in ("run_unstable_accepted", "run_stable_rejected", "run_total",
              "gait_unstable_accepted", "gait_stable_rejected", "gait_total"):
        assert c[k][1] == 0.0, k
    # g = 1.0: stable runs with 0.8, 0.9, 0.85 rejected (3/6); both stable gaits rejected.
    assert c["run_stable_rejected"][2] == pytest.approx(3 / 6)
    assert c["gait_stable_rejected"][2] == 1.0
    assert c["run_total"][2] == pytest.approx(3 / 12)
    # g = 1.5: everything judged unstable.
    assert c["run_stable_rejected"][3] == 1.0 and c["run_unstable_accepted"][3] == 0.0


def test_best_threshold_is_middle_of_widest_minimum():
    c = cal.misclassification(synthetic())
    best = cal.best_threshold(c)
    assert 0.4 < best <= 0.8  # any g in (0.4, 0.8] separates the synthetic set
    k = int(np.argmin(np.abs(c["thresholds"] - best)))
    assert c["gait_total"][k] == 0.0


def test_plot_and_json_roundtrip(tmp_path):
    records = synthetic()
    path = cal.plot_curves(cal.misclassification(records), tmp_path / "fig4.png", title="t")
    assert path.stat().st_size > 5000 and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    cal.save_records(records, tmp_path / "r.json", cal.CalibrationConfig())
    back = cal.load_records(tmp_path / "r.json")
    assert [r.really_unstable for r in back] == [False, False, True, True]
    assert json.loads((tmp_path / "r.json").read_text())["config"]["long_cycles"] == 20
    # The CLI re-plots saved data without simulating.
    assert cal.main(["--from-json", str(tmp_path / "r.json"), "--out", str(tmp_path / "again.png")]) == 0
    assert (tmp_path / "again.png").exists()


def test_cli_rejects_bad_arguments(capsys):
    assert cal.main(["--gaits", "0"]) == 2
    assert "--gaits" in capsys.readouterr().err
    assert cal.main(["--budget", "0"]) == 2


def test_draw_gaits_is_seeded_and_mixed():
    cfg = cal.CalibrationConfig(seed=3)
    a = cal.draw_gaits(7, cfg)
    assert a == cal.draw_gaits(7, cfg)
    assert a != cal.draw_gaits(7, cal.CalibrationConfig(seed=4))
    assert a[0][0] == "initial" and {k for k, _ in a[1:]} == {"blend", "cpg"}
    for kind, p in a:
        if kind == "blend":
            assert len(p["alpha"]) == 11 and all(0 <= x <= 1 for x in p["alpha"])


@pytest.mark.slow
def test_calibration_in_the_simulator(tmp_path):
    pytest.importorskip("gait_sim_node.trial")
    pytest.importorskip("mocap_preprocessor_node.pipeline")
    out = tmp_path / "cal.png"
    rc = cal.main(["--gaits", "3", "--runs", "1", "--long-runs", "1", "--long-cycles", "6",
                   "--seed", "2", "--out", str(out), "--no-progress"])
    assert rc == 0 and out.exists()
    records = cal.load_records(str(out) + ".json")
    assert len(records) == 3 and records[0].kind == "initial"
    # The robot's own CPG gait walks: its test run did not fall and is regular.
    assert records[0].fell == [False] and not records[0].really_unstable
    assert records[0].min_regularity[0] >= 0.5
    for r in records:
        assert len(r.fell) == 1 and len(r.long_fell) == 1
        assert all(m is None or (math.isfinite(m) and m >= 0) for m in r.min_regularity)


def test_equal_error_threshold():
    c = {"thresholds": np.array([0.0, 0.5, 1.0]),
         "run_stable_rejected": np.array([0.0, 0.1, 0.6]),
         "run_unstable_accepted": np.array([0.5, 0.3, 0.0])}
    # d = -0.5, -0.2, 0.6 -> crossing between 0.5 and 1.0 at 0.5 + 0.5 * 0.2 / 0.8
    assert cal.equal_error_threshold(c, "run") == pytest.approx(0.625)
    c["run_stable_rejected"] = np.zeros(3)
    c["run_unstable_accepted"] = np.ones(3)
    assert math.isnan(cal.equal_error_threshold(c, "run"))
