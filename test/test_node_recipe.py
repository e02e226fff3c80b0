"""The node recipe (drone_energy.nodes.recipe): typed tables, one-line start-up errors, --help, ros2 param set.

The parameter checks run on the pure functions; the start-up errors, --help and
run-time changes on the real executables (what `ros2 run` starts) and a real
rclpy parameter client (what `ros2 param set` calls).
"""

from __future__ import annotations

import signal
import subprocess
import sys

import pytest
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient
from ros_probe import exe

from drone_energy.config import load_file
from drone_energy.nodes.belief_node import PARAMETERS as BELIEF
from drone_energy.nodes.recipe import Param, ParameterError, at_least, positive, usage, validate, wants_help
from drone_energy.nodes.recorder_node import PARAMETERS as RECORDER
from sim.sim_node import PARAMETERS as SIM


def test_validate_widens_ints_for_doubles_and_names_the_parameter_in_every_error():
    rate = Param("rate", 10.0, "", positive)
    assert validate(rate, 5) == 5.0 and isinstance(validate(rate, 5), float)
    with pytest.raises(ParameterError, match=r"^parameter rate: must be > 0 \(got -1.0\)$"):
        validate(rate, -1.0)
    with pytest.raises(ParameterError, match=r"^parameter rate: expected a number, got 'abc' \(string\)$"):
        validate(rate, "abc")
    with pytest.raises(ParameterError, match="must be finite"):
        validate(rate, float("inf"))
    n = Param("n", 5, "", at_least(1))
    with pytest.raises(ParameterError, match="expected an integer, got 2.5"):
        validate(n, 2.5)
    with pytest.raises(ParameterError, match="expected an integer, got True"):
        validate(n, True)  # a bool is not an int here
    curve = Param("curve", [1.0, 2.0], "")
    assert validate(curve, [1, 2]) == [1.0, 2.0]
    with pytest.raises(ParameterError, match="expected a list"):
        validate(curve, 3.0)
    name = Param("name", "x", "")
    with pytest.raises(ParameterError, match="quote it"):
        validate(name, 123)


@pytest.mark.parametrize("table", [BELIEF, SIM, RECORDER])
def test_every_default_passes_its_own_check(table):
    for p in table:
        assert validate(p, p.default) == p.default


def test_help_is_found_only_before_ros_args_and_lists_every_parameter():
    assert wants_help(["x", "--help"]) and wants_help(["x", "-h", "--ros-args", "-p", "a:=1"])
    assert not wants_help(["x", "--ros-args", "-p", "help:=1", "--help"])
    text = usage("belief_node", BELIEF, "belief_node: one drone.\n\nSECOND PARAGRAPH")
    assert all(p.name in text for p in BELIEF) and "SECOND PARAGRAPH" not in text
    assert "silence_steps (int, default 5) *" in text and "step_period (float, default 1.0):" in text


@pytest.mark.parametrize("name", ["belief_node", "sim_node", "recorder_node"])
def test_help_prints_usage_and_starts_nothing(name):
    out = subprocess.run([exe(name), "--help"], capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and out.stdout.startswith(f"usage: {name}") and "parameters" in out.stdout


def test_belief_group_help_lists_the_belief_node_parameters():
    out = subprocess.run([sys.executable, "-m", "drone_energy.nodes.belief_group", "--help"],
                         capture_output=True, text=True, timeout=60)
    assert out.returncode == 0 and "--first" in out.stdout and "silence_steps (int, default 5) *" in out.stdout


BAD = [
    ("belief_node", "silence_steps:=abc", "parameter silence_steps: expected an integer, got 'abc' (string)"),
    ("belief_node", "qos_depth:=-3", "parameter qos_depth: must be >= 1 (got -3)"),
    ("belief_node", "diagnostics_period:=-1.0", "parameter diagnostics_period: must be >= 0.05 (got -1.0)"),
    ("belief_node", "diagnostics_period:=0.0", "parameter diagnostics_period: must be >= 0.05 (got 0.0)"),
    ("belief_node", "max_gap_steps:=-1", "parameter max_gap_steps: must be >= 1 (got -1)"),
    ("belief_node", "miss_after:=-1.0", "parameter miss_after: must be 0 or >= 0.5 (got -1.0)"),
    ("belief_node", "max_age:=-1.0", "parameter max_age: must be >= 0 (got -1.0)"),
    ("sim_node", "drones:=0", "parameter drones: must be >= 1 (got 0)"),
    ("sim_node", "mode:=fast", "parameter mode: must be one of lockstep, free (got 'fast')"),
    ("recorder_node", "compression:=gzip", "parameter compression: must be one of zstd, lz4, none (got 'gzip')"),
]


def test_bad_start_up_values_are_one_line_and_exit_2(procs):
    started = [(procs.start([exe(name), "--ros-args", "-r", "__ns:=/bad", "-p", arg]), line) for name, arg, line in BAD]
    for proc, line in started:
        out, _ = proc.communicate(timeout=60)
        errors = [x for x in out.splitlines() if "error" in x.lower() or "Traceback" in x]
        assert proc.returncode == 2 and errors == [f"{proc.args[0].rsplit('/', 1)[-1]}: error: {line}"], out


def test_run_time_parameters_change_the_rest_are_read_only_and_the_model_is_visible(procs, probe, dp_table):
    node = procs.start([exe("belief_node"), "--ros-args", "-r", "__ns:=/drone_5", "-p", "policy:=static:20,80",
                        "-p", "step_period:=1", "-p", "miss_after:=0.0"])  # an int for a double: accepted
    client = AsyncParameterClient(probe.node, "/drone_5/belief_node")
    probe.wait(client.services_are_ready, 30, "the belief_node's parameter services")

    def call(future):
        probe.wait(future.done, 20, "a parameter service answer")
        return future.result()

    params, _ = load_file(None)
    model = {f"model.{k}": v for k, v in params.to_dict().items() if isinstance(v, (int, float))}
    got = call(client.get_parameters(["step_period", *model]))
    assert got.values[0].double_value == 1.0
    assert [v.double_value if v.type == 3 else v.integer_value for v in got.values[1:]] == list(model.values())

    def set_one(name: str, value):
        return call(client.set_parameters([Parameter(name, value=value)])).results[0]

    assert set_one("silence_steps", 3).successful
    assert set_one("diagnostics_period", 2).successful  # an int for a double, at run time too
    refused = set_one("silence_steps", 0)
    assert not refused.successful and refused.reason == "parameter silence_steps: must be >= 1 (got 0)"
    refused = set_one("policy", "static:90,10")
    assert not refused.successful and "static:90,10" in refused.reason
    assert set_one("policy", str(dp_table)).successful
    for name, value in (("step_period", 2.0), ("max_age", 1.0), ("model.sd_observation", 1.0)):
        r = set_one(name, value)
        assert not r.successful and "read-only" in r.reason, name
    got = call(client.get_parameters(["silence_steps", "policy", "step_period"]))
    assert (got.values[0].integer_value, got.values[1].string_value, got.values[2].double_value) == (
        3, str(dp_table), 1.0)
    assert procs.stop(node, signal.SIGINT) == 0
