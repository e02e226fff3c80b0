"""`drone-energy experiment scaling` on a tiny plan: real missions, the table, the plot."""

import csv

from drone_energy.cli import main
from drone_energy.experiments.scaling import MULTIHOST_MARKERS, replace_marked


def test_scaling_writes_table_and_plot(tmp_path, capsys):
    # The multi-host section (bench/bench_multihost.py) outlives a rewrite; the rest is replaced.
    (tmp_path / "scaling.md").write_text(replace_marked("old table\n", MULTIHOST_MARKERS, "multi-host rows"))
    code = main(["experiment", "scaling", "--sizes", "1", "--grouped", "2:2", "--steps", "5", "--no-record",
                 "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().out[-2000:]
    rows = list(csv.DictReader(open(tmp_path / "scaling.csv")))
    assert [(r["drones"], r["group"], r["belief_processes"]) for r in rows] == [("1", "1", "1"), ("2", "2", "1")]
    assert all(r["decisions_match"] == "True" and r["total_cost"] == r["offline_total_cost"] for r in rows)
    assert all(float(r["pss_total_mib"]) > 50 and float(r["cpu_total_s"]) > 0 for r in rows)
    md = (tmp_path / "scaling.md").read_text()
    assert "Scaling with Swarm Size" in md or "paper's table" in md
    assert "11,840.0" in md  # the paper's N = 50 row sits beside ours
    assert "old table" not in md and f"{MULTIHOST_MARKERS[0]}\nmulti-host rows\n{MULTIHOST_MARKERS[1]}" in md
    assert replace_marked(md, MULTIHOST_MARKERS, "new rows").count("multi-host rows") == 0
    assert (tmp_path / "scaling.png").stat().st_size > 20_000
