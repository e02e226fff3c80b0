"""`experiment table2 --quick` (the CI run of the Table 2 reproduction)."""

import csv

from drone_energy.cli import main


def test_table2_quick_writes_every_row(tmp_path, capsys):
    assert main(["experiment", "table2", "--quick", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "table2.csv")))
    names = [r["approach"] for r in rows]
    assert names[:3] == ["Discretization D=2", "Discretization D=1", "Discretization D=0.5"]
    assert names[3:7] == ["DDPG histories", "DDPG belief states", "DDPG belief means", "DDPG belief mean + t/T (ours)"]
    assert names[7].startswith("Exact DP") and names[8].startswith("Autopilot failsafe")
    exact = rows[7]
    assert float(exact["gap_to_exact"]) == 0.0 and abs(float(exact["test_cost"]) - 88.04) < 0.5
    assert rows[0]["paper_cost"] == "245.8" and rows[5]["paper_time_s"] == "1238.5"
    for r in rows[3:7]:
        assert float(r["time_s"]) > 0 and r["preset"] == "fast" and r["note"] == "640 episodes"
    # even 640 episodes of training beat the failsafe by far
    assert float(rows[6]["test_cost"]) < float(rows[8]["test_cost"]) - 20
    text = (tmp_path / "table2.md").read_text()
    assert "--quick" in text and "How our numbers differ" in text
    assert (tmp_path / "table2.png").stat().st_size > 10_000
