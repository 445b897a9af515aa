"""The paper's comparison (`experiment`): what a user reads after a (possibly interrupted) run."""
import csv

import pytest

from gait_optimizer_node import experiment


def _args(tmp_path, *extra):
    return experiment.build_parser().parse_args(
        ["--methods", "single_component", "hill_climbing", "--restarts", "2", "--max-evaluations", "2",
         "--max-iterations", "2", "--repetitions", "1", "--verify-runs", "1", "--workers", "1",
         "--seed", "3", "--out", str(tmp_path / "exp"), *extra])


def test_a_small_experiment_writes_one_row_per_restart_and_the_table(tmp_path):
    out = experiment.run_experiment(_args(tmp_path))
    rows = list(csv.DictReader(open(out / "results.csv")))
    assert [(r["method"], r["seed"]) for r in rows] == [
        ("single_component", "3"), ("single_component", "4"), ("hill_climbing", "3"), ("hill_climbing", "4")]
    for r in rows:
        assert 0.0 <= float(r["similarity"]) <= 1.0
        assert int(r["evaluations"]) <= 2 + 1       # the budget (an iteration may finish its batch)
        assert float(r["verified_similarity"]) <= float(r["similarity"]) + 1e-12
    table = (out / "table.md").read_text()
    assert "| single_component | 2 |" in table and "| hill_climbing | 2 |" in table
    assert (out / "fig5_similarity.png").stat().st_size > 0
    assert not list(out.glob("*.part"))


def test_rows_are_on_disk_after_every_restart(tmp_path):
    rows = [{"method": "hill_climbing", "restart": 0, "similarity": 0.25}]
    path = experiment.write_rows(tmp_path, rows)
    rows.append({"method": "hill_climbing", "restart": 1, "similarity": 0.5})
    experiment.write_rows(tmp_path, rows)
    assert [r["similarity"] for r in csv.DictReader(open(path))] == ["0.25", "0.5"]
    assert not list(tmp_path.glob("*.part"))


@pytest.mark.parametrize("option, value", [("--restarts", "0"), ("--max-evaluations", "0"), ("--workers", "0"),
                                           ("--confirmations", "-1")])
def test_out_of_range_arguments_stop_before_any_work(tmp_path, option, value):
    with pytest.raises(SystemExit, match=option):
        experiment.run_experiment(_args(tmp_path, option, value))
    assert not (tmp_path / "exp" / "results.csv").exists()
