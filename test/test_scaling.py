"""`drone-energy experiment scaling` on a tiny plan: real missions, the table, the plot."""

import csv

from drone_energy.cli import main
from drone_energy.experiments.scaling import MULTIHOST_MARKERS, replace_marked


def test_scaling_writes_table_and_plot(tmp_path, capsys):
    # The multi-host section (bench/bench_multihost.py) outlives a rewrite; the rest is replaced.
    # So does any other section a command wrote (a note on a bench run).
    note = "<!-- scale-rerun:begin (bench/bench_swarm_scale.py --sizes 1000) -->\na re-run\n<!-- scale-rerun:end -->\n"
    (tmp_path / "scaling.md").write_text(replace_marked("old table\n" + note, MULTIHOST_MARKERS, "multi-host rows"))
    code = main(["experiment", "scaling", "--sizes", "1", "--grouped", "2:2", "--steps", "5", "--no-record",
                 "--out", str(tmp_path)])
    assert code == 0, capsys.readouterr().out[-2000:]
    rows = list(csv.DictReader(open(tmp_path / "scaling.csv")))
    assert [(r["drones"], r["group"], r["belief_processes"]) for r in rows] == [("1", "1", "1"), ("2", "2", "1")]
    assert all(r["decisions_match"] == "True" and r["total_cost"] == r["offline_total_cost"] for r in rows)
    assert all(float(r["pss_total_mib"]) > 50 and float(r["cpu_total_s"]) > 0 for r in rows)
    md = (tmp_path / "scaling.md").read_text()
    lines = md.splitlines()
    assert lines[0] == "# Scaling with swarm size: real ROS 2 missions beside the paper's table"
    assert "Made by `drone-energy experiment scaling --sizes 1 --grouped 2:2 --steps 5` --no-record" in md
    # every CSV row is a row of the table, the same figures (the md and the csv are one run)
    for r in rows:
        assert (f"| {r['drones']} | {r['group']} | {r['belief_processes']} ({r['participants']}) | {r['discovery']} "
                f"| {r['wall_s']} | {r['graph_s']} | {r['mission_s']} | {r['cost_per_drone']} ({r['cost_se']}) "
                f"| {r['total_cost']} | {r['offline_total_cost']} | yes |") in md
    # the paper's table "Scaling with Swarm Size" sits beside ours, whole
    at = lines.index("| N | training time (s) | avg cost per drone | total system cost |")
    assert lines[at + 2:at + 7] == ["| 1 | 1,238.5 | 235.4 | 235.4 |", "| 5 | 1,241.2 | 235.7 | 1,178.5 |",
                                    "| 10 | 1,246.8 | 236.1 | 2,361.0 |", "| 20 | 1,254.3 | 236.4 | 4,728.0 |",
                                    "| 50 | 1,268.9 | 236.8 | 11,840.0 |"]
    assert "old table" not in md and f"{MULTIHOST_MARKERS[0]}\nmulti-host rows\n{MULTIHOST_MARKERS[1]}" in md
    assert md.count(note) == 1 and md.index(note) < md.index(MULTIHOST_MARKERS[0])  # kept, in its place
    assert replace_marked(md, MULTIHOST_MARKERS, "new rows").count("multi-host rows") == 0
    assert (tmp_path / "scaling.png").stat().st_size > 20_000
