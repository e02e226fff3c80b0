import json
import subprocess
import sys

import pytest

from drone_energy.cli import main

CLI = [sys.executable, "-m", "drone_energy.cli"]


def run(args, **kw):
    return subprocess.run(CLI + args, capture_output=True, text=True, timeout=120, **kw)


def test_solve_json(capsys, tmp_path):
    out = tmp_path / "table.json"
    assert main(["solve", "--dx", "0.1", "--json", "--out", str(out)]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert {"value", "thresholds", "sigma2", "solve_seconds"} <= set(doc)
    assert len(doc["thresholds"]) == 50 and {"t", "s", "S"} == set(doc["thresholds"][0])
    assert out.exists()
    assert main(["evaluate", "--policy", str(out), "--episodes", "300", "--json"]) == 0
    ev = json.loads(capsys.readouterr().out)
    assert {"mean", "stderr", "failures", "critical_events", "episodes_with_failure", "episodes"} <= set(ev)
    assert ev["episodes"] == 300


def test_evaluate_against(capsys):
    assert main(["evaluate", "--policy", "static:25,40", "--against", "failsafe:30", "--episodes", "200", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["difference"]["mean"] == pytest.approx(doc["mean"] - doc["against"]["mean"])


@pytest.mark.parametrize(
    "content, needle",
    [
        ("model:\n  fixed_cost: -1\n", "model.fixed_cost"),
        ("model:\n  horizon: 0\n", "model.horizon"),
        ("model:\n  bogus: 1\n", "model.bogus"),
        ("model: [1, 2\n", "not valid YAML"),
        ("solver:\n  dx: 0\n", "solver.dx"),
    ],
)
def test_bad_config_is_one_line_error(tmp_path, content, needle):
    cfg = tmp_path / "c.yaml"
    cfg.write_text(content)
    r = run(["solve", "--config", str(cfg)])
    assert r.returncode == 2
    assert needle in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_bad_policy_file_is_one_line_error(tmp_path):
    bad = tmp_path / "p.json"
    bad.write_text("{not json")
    r = run(["evaluate", "--policy", str(bad), "--episodes", "10"])
    assert r.returncode == 2 and "corrupted" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1
    r = run(["evaluate", "--policy", "static:80,10", "--episodes", "10"])
    assert r.returncode == 2 and "Traceback" not in r.stderr


def test_a_reader_that_goes_away_stops_the_command_quietly():
    """`drone-energy solve --json | head -c 10`: the pipe closes before the output is written. The command stops
    with 141 (128 + SIGPIPE, as a shell reports a Unix tool killed by it) and no traceback."""
    proc = subprocess.Popen([sys.executable, "-m", "drone_energy.cli", "solve", "--json"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first write
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 141
    assert "Traceback" not in err and "BrokenPipe" not in err, err
