import csv

from drone_energy.cli import main


def test_paper_comparison_writes_table_and_plot(tmp_path, capsys):
    assert main(["experiment", "paper-comparison", "--episodes", "400", "--out", str(tmp_path)]) == 0
    rows = list(csv.DictReader(open(tmp_path / "paper_comparison.csv")))
    names = [r["approach"] for r in rows]
    assert names[:3] == ["Discretization D=2", "Discretization D=1", "Discretization D=0.5"]
    exact = next(r for r in rows if r["approach"].startswith("Exact DP"))
    assert abs(float(exact["model_value"]) - 88.04) < 0.01
    assert float(exact["gap_to_exact"]) == 0.0
    paper = next(r for r in rows if r["approach"].startswith("Paper"))
    assert float(paper["gap_to_exact"]) > 10 * float(paper["gap_se"])  # the paper's thresholds are far from optimal here
    assert (tmp_path / "paper_comparison.png").stat().st_size > 10_000
    assert "What we find" in (tmp_path / "paper_comparison.md").read_text()
