"""`experiment pads --quick` (the CI run of the shared-pads comparison)."""

import csv

import pytest

from drone_energy.cli import main


def test_pads_quick_writes_every_policy_paired_with_the_queue_blind_one(tmp_path, capsys):
    assert main(["experiment", "pads", "--quick", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "pads.csv")))
    by = {(int(r["drones"]), r["policy"]): r for r in rows}
    for n in (2, 4):
        assert {k for (m, k) in by if m == n} == {"a", "b0", "b", "c", "bc", "d"}  # the rollout runs for N <= 4
        a = by[(n, "a")]
        assert float(a["vs_a"]) == 0.0 and float(a["vs_a_se"]) == 0.0
        assert float(by[(n, "d")]["swarms"]) == 12 and by[(n, "d")]["b_minus_d"] != ""
    # 2 drones on 2 pads never queue: the mean-field table is the pad-aware one
    assert by[(2, "b")]["cost"] == by[(2, "b0")]["cost"] and float(by[(2, "a")]["mean_wait"]) == 0.0
    # 4 drones on 2 pads at 5 %/step need more than the pads give: the queue-blind table pays for it
    q = by[(4, "b")]
    assert float(by[(4, "a")]["load"]) == pytest.approx(1.2)
    assert float(q["vs_a"]) < -3 * float(q["vs_a_se"])
    assert float(q["critical_vs_a"]) < -3 * float(q["critical_vs_a_se"])
    assert float(by[(4, "a")]["mean_wait"]) > 0 and 0 < float(by[(4, "a")]["utilization"]) <= 1
    text = (tmp_path / "pads.md").read_text()
    assert "--quick" in text and "What we find" in text and "Mean-field fixed points" in text
    assert (tmp_path / "pads.png").stat().st_size > 10_000


def test_pads_experiment_rejects_bad_lists(tmp_path, capsys):
    assert main(["experiment", "pads", "--drones", "x", "--out", str(tmp_path)]) == 2
    assert "--drones" in capsys.readouterr().err
