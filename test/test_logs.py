"""Missions from readings: rosbags-written bags with only battery_state (and recharge_cmd), fit, check, replay."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from logdata import DATA, TRUE, simulate, write_rosbags_bag
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore
from scipy.stats import multivariate_normal

from drone_energy import fit, gof, mission
from drone_energy.logs.charges import fit_flights
from drone_energy.policies import policy_from_spec
from drone_energy.replay import what_if
from msg_adapters import logs

CLI = [sys.executable, "-m", "drone_energy.cli"]
OPTS = logs.ReadOptions(step_seconds=10.0)
WANT = {"mean_consumption": 3.0, "sd_consumption": 1.0, "sd_observation": 2.0, "initial_mean": 50.0, "initial_sd": 4.0}


@pytest.fixture(scope="module")
def sim():
    return simulate(50, 50, seed=2026)


@pytest.fixture(scope="module")
def bags(sim, tmp_path_factory):
    tmp = tmp_path_factory.mktemp("bags")
    return write_rosbags_bag(tmp / "cmd", sim, commands=True), write_rosbags_bag(tmp / "battery", sim, commands=False)


def _errors(f: fit.Fit) -> dict[str, float]:
    return {k: f.estimates[k] / v - 1 for k, v in WANT.items()}


def test_commands_bag_gives_what_the_controller_saw_and_the_same_fit(sim, bags):
    flights = logs.load([bags[0]], OPTS)
    assert [f.name for f in flights] == [f"/drone_{i}" for i in range(50)] and all(f.commanded for f in flights)
    y, a = mission.arrays(flights)
    tr = sim.trajectory
    # every reading as decoded on board (NaN where none was sent or it said unknown, the voltage where -0.01)
    assert np.array_equal(np.isnan(y), np.isnan(tr.reading)) and np.array_equal(y[np.isfinite(y)], tr.reading[np.isfinite(y)])
    assert np.array_equal(a, np.float32(tr.action).astype(float))  # the recorded float32 commands
    f = fit.fit(y, a)
    same = fit.fit(tr.reading, np.float32(tr.action).astype(float))
    assert f.estimates == same.estimates
    err = _errors(f)  # the tolerances of test_fit's recovery test (the belief-topic bag fit)
    assert abs(err["mean_consumption"]) < 0.02 and abs(err["sd_consumption"]) < 0.15 and abs(err["sd_observation"]) < 0.15
    for k, v in WANT.items():
        assert abs(f.estimates[k] - v) < 4 * f.stderr[k], k


def test_battery_only_bag_detects_the_charges_and_recovers_the_parameters(sim, bags):
    flights = logs.load([bags[1]], OPTS)
    assert not any(f.commanded for f in flights)
    f, found, rounds = fit_flights(flights)
    assert rounds >= 2
    err = _errors(f)
    assert abs(err["mean_consumption"]) < 0.02 and abs(err["sd_consumption"]) < 0.15 and abs(err["sd_observation"]) < 0.15
    for k, v in WANT.items():
        assert abs(f.estimates[k] - v) < 4 * f.stderr[k], k
    # the detected charges are the true ones (a charge between two readings is placed anywhere between them)
    y, a = mission.arrays(found)
    true, det = sim.trajectory.action > 0, np.isnan(a)
    missed = sum(1 for i, j in np.argwhere(true) if _next_seen(y[i], j) is not None and not det[i, j:_next_seen(y[i], j)].any())
    assert missed <= 0.02 * true.sum()
    assert det.sum() <= 1.1 * true.sum()


def _next_seen(row: np.ndarray, j: int) -> int | None:
    return next((k for k in range(j + 1, row.size) if math.isfinite(row[k])), None)


def test_unknown_charge_restarts_the_filter_from_a_flat_prior():
    """log_likelihood with a NaN charge = segment 1 + segment 2 given its first reading (a very wide prior's limit)."""
    p = TRUE.replace(initial_mean=60.0, initial_sd=3.0)
    y1, y2 = np.array([61.0, 57.5, np.nan, 52.0]), np.array([80.0, 77.5, 74.0, np.nan, 69.0])
    y = np.concatenate([y1, y2])[None, :]
    a = np.zeros_like(y)
    a[0, 3] = np.nan
    got = fit.log_likelihood(p, y, a)

    def joint(ys: np.ndarray, m0: float, v0: float) -> float:
        t = np.arange(ys.size)
        cov = v0 + np.minimum.outer(t, t) * p.sd_consumption**2 + np.eye(t.size) * p.sd_observation**2
        seen = np.isfinite(ys)
        return multivariate_normal((m0 - t * p.mean_consumption)[seen], cov[np.ix_(seen, seen)]).logpdf(ys[seen])

    wide = 1e8
    second = joint(y2, 0.0, wide) - multivariate_normal(0.0, wide + p.sd_observation**2).logpdf(y2[0])
    assert got == pytest.approx(joint(y1, p.initial_mean, p.initial_sd**2) + second, rel=1e-6)


def test_goodness_of_fit_flags_what_the_gaussian_model_does_not_describe():
    rng = np.random.default_rng(5)
    n, steps = 40, 60

    def levels(dbar: np.ndarray) -> np.ndarray:
        d = dbar + 0.5 * rng.standard_normal((n, steps))
        return 95.0 + 2.0 * rng.standard_normal((n, 1)) - np.concatenate([np.zeros((n, 1)), np.cumsum(d, 1)[:, :-1]], 1)

    def check(y: np.ndarray) -> gof.Goodness:
        a = np.zeros_like(y)
        f = fit.fit(y, a)
        return gof.check(fit.innovations(f.params, y, a), f.params.sd_observation, f.params.sd_consumption, y)

    white = check(levels(np.full(steps, 1.2)) + 1.5 * rng.standard_normal((n, steps)))
    assert white.ok, white.warnings
    # a coulomb counter: smooth errors that persist (AR(1), rho 0.95) and no reading noise of its own
    e = np.zeros((n, steps))
    for t in range(1, steps):
        e[:, t] = 0.95 * e[:, t - 1] + 0.3 * rng.standard_normal(n)
    smooth = check(levels(np.full(steps, 1.2)) + e)
    assert not smooth.ok and any("coulomb" in w for w in smooth.warnings), smooth.warnings
    # SITL's gauge: a steady discharge in whole percents (coulomb counting, no noise, rounded)
    steady = 95.0 - np.arange(steps)[None, :] * (1.2 + 0.05 * rng.standard_normal((n, 1)))
    rounded = check(np.round(steady))
    assert any("whole percents" in w for w in rounded.warnings) and any("light tails" in w for w in rounded.warnings)
    heavy = check(levels(np.full(steps, 1.2)) + 1.0 * rng.standard_t(2.5, (n, steps)))
    assert heavy.stats["kurtosis"].flagged and any("heavy tails" in w for w in heavy.warnings)
    drift = check(levels(np.linspace(0.6, 2.4, steps)) + 1.0 * rng.standard_normal((n, steps)))
    assert any("changes as the flight goes on" in w or "consumption does not fit" in w for w in drift.warnings), drift.warnings


def test_what_if_with_the_recording_policy_does_what_was_recorded(bags):
    flights = logs.load([bags[0]], OPTS)
    dp = policy_from_spec("dp", TRUE, {})
    for f in flights[:10]:
        r = what_if(f, TRUE, dp)
        assert [k for k, _ in r.ours.charges] == [k for k, _ in r.recorded.charges]
        assert [x for _, x in r.ours.charges] == pytest.approx([x for _, x in r.recorded.charges], abs=1e-4)
        assert r.ours.cost == pytest.approx(r.recorded.cost, rel=1e-6)
    lazy = policy_from_spec("static:10,40", TRUE, {})
    worse = [what_if(f, TRUE, lazy) for f in flights[:10]]
    assert sum(r.ours.critical for r in worse) > sum(r.recorded.critical for r in worse)


def _battery(ts, stamp: int, pct: float, volt: float, status: int = 2):
    T = ts.types
    sec, nsec = divmod(stamp, 10**9)
    empty = np.array([], dtype=np.float32)
    return T["sensor_msgs/msg/BatteryState"](
        header=T["std_msgs/msg/Header"](stamp=T["builtin_interfaces/msg/Time"](sec=sec, nanosec=nsec), frame_id=""),
        voltage=volt, temperature=math.nan, current=math.nan, charge=math.nan, capacity=math.nan,
        design_capacity=math.nan, percentage=pct, power_supply_status=status, power_supply_health=1,
        power_supply_technology=3, present=True, cell_voltage=empty, cell_temperature=empty, location="", serial_number="")


def test_battery_state_conventions_as_the_node_reads_them(tmp_path):
    """MAVROS -0.01 and NaN use the voltage, 0 V is unknown, stamp 0 is the receive time, a repeated step is
    out of order, a CHARGING period is on the ground (a charge at its end)."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    s = 10**9
    t0 = 1_700_000_000 * s
    rows = [  # (header stamp, receive time, percentage, voltage, status)
        (t0, t0, 0.80, 16.0, 2),
        (t0 + s, t0 + s, -0.01, 4 * 3.98, 2),  # MAVROS unknown: 3.98 V per cell is 75 %
        (t0 + 2 * s, t0 + 2 * s, math.nan, 0.0, 2),  # nothing known: a missed reading
        (0, t0 + 3 * s, 0.74, 16.0, 2),  # unstamped: the receive time is its stamp
        (t0 + 3 * s + 10**8, t0 + 3 * s + 10**8, 0.10, 16.0, 2),  # same step again: out of order, ignored
        (t0 + 5 * s, t0 + 5 * s, 0.70, 16.0, 1),  # CHARGING: on the ground
        (t0 + 6 * s, t0 + 6 * s, 0.99, 16.0, 1),
        (t0 + 7 * s, t0 + 7 * s, 0.97, 16.0, 2),  # flying again, full
        (t0 + 8 * s, t0 + 8 * s, 0.95, 16.0, 2),
    ]
    with Writer(tmp_path / "mavros", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/mavros/battery", "sensor_msgs/msg/BatteryState", typestore=ts)
        for stamp, recv, pct, volt, status in rows:
            w.write(c, recv, ts.serialize_cdr(_battery(ts, stamp, pct, volt, status), "sensor_msgs/msg/BatteryState"))
    (f,) = logs.load([tmp_path / "mavros"], logs.ReadOptions(step_seconds=1.0))
    assert f.name == "/mavros" and not f.commanded
    want = [80.0, 75.0, math.nan, 74.0, 97.0, 95.0]  # the time on the ground (CHARGING) is no mission step
    got = f.readings()
    assert np.allclose(got[np.isfinite(got)], [w_ for w_ in want if math.isfinite(w_)], atol=1e-4)
    assert np.array_equal(np.isnan(got), np.isnan(want))
    assert f.kinds == {3: "landing"} and f.estimated[3] > 20


def test_committed_bags_fit_and_replay_from_the_command_line(tmp_path):
    for name in ("rosbags_cmd", "rosbags_battery_only"):
        path = DATA / name
        assert sum(p.stat().st_size for p in path.iterdir()) < 2 * 2**20
        with RosbagsReader(path) as r:  # an ordinary rosbag2 bag
            assert {c.topic.rsplit("/", 1)[1] for c in r.connections} <= {"battery_state", "recharge_cmd"}
    cfg = tmp_path / "fitted.yaml"
    p = subprocess.run([*CLI, "fit", str(DATA / "rosbags_battery_only"), "--step-seconds", "10", "--out", str(cfg),
                        "--qq", str(tmp_path / "qq.png"), "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    out = json.loads(p.stdout)
    assert out["missions"] == 40 and out["belief_missions"] == 0
    assert abs(out["estimates"]["mean_consumption"] - 3.0) < 4 * out["stderr"]["mean_consumption"]
    assert out["goodness_of_fit"]["stats"]["autocorrelation"]["flagged"] is False
    assert all(len(out["interval95"][k]) == 2 for k in WANT)
    assert (tmp_path / "qq.png").stat().st_size > 10_000
    p = subprocess.run([*CLI, "replay", str(DATA / "rosbags_cmd"), "--step-seconds", "10", "--json"],
                       capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    rep = json.loads(p.stdout)["what_if"]
    assert len(rep) == 40 and all(m["ours"]["charges"] == m["recorded"]["charges"] for m in rep)
    p = subprocess.run([*CLI, "replay", str(DATA / "rosbags_cmd"), "--step-seconds", "10", "--policy", "static:10,40"],
                       capture_output=True, text=True)
    assert p.returncode == 0 and "ours" in p.stdout and "discounted cost recorded" in p.stdout


def test_no_readings_is_a_one_line_error(tmp_path):
    ts = get_typestore(Stores.ROS2_JAZZY)
    with Writer(tmp_path / "empty", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/x", "std_msgs/msg/Float32", typestore=ts)
        w.write(c, 1, ts.serialize_cdr(ts.types["std_msgs/msg/Float32"](data=1.0), "std_msgs/msg/Float32"))
    p = subprocess.run([*CLI, "fit", str(tmp_path / "empty")], capture_output=True, text=True)
    assert p.returncode == 2 and "no mission in" in p.stderr and "Traceback" not in p.stderr
    p = subprocess.run([*CLI, "fit", str(tmp_path / "nope.bin")], capture_output=True, text=True)
    assert p.returncode == 2 and "no such recording" in p.stderr


def test_offline_readers_import_no_ros(tmp_path):
    """mission, replay, fit, gof, the extraction and the bag reader work with every ROS package unimportable."""
    code = (
        "import sys, importlib.abc\n"
        "class Block(importlib.abc.MetaPathFinder):\n"
        "    def find_spec(self, name, path=None, target=None):\n"
        "        if name.split('.')[0] in {'rclpy', 'std_msgs', 'sensor_msgs', 'diagnostic_msgs', 'builtin_interfaces',"
        " 'rosidl_runtime_py', 'torch', 'pymavlink'}:\n"
        "            raise ImportError('blocked: ' + name)\n"
        "sys.meta_path.insert(0, Block())\n"
        "from drone_energy import mission, replay, fit, gof, calibration\n"
        "from drone_energy.logs import charges, series\n"
        f"logs = mission.load([{str(DATA / 'rosbags_cmd')!r}])\n"
        "from msg_adapters import logs as L\n"  # the bag reader too: BatteryState decoded without ROS
        f"print(len(L.load([{str(DATA / 'rosbags_cmd')!r}], L.ReadOptions(step_seconds=10.0))))\n"
    )
    p = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert p.stdout.strip() == "40"


def test_sample_bag_from_readings_matches_its_belief_topics():
    """Our own recorder's bag read the foreign way (--from-readings): the readings the belief_nodes used."""
    sample = Path(__file__).resolve().parent.parent / "bags" / "sample_4drones_seed1"
    beliefs = [m for log in mission.load([sample]).values() for m in mission.missions(log)]
    flights = logs.load([sample], logs.ReadOptions(step_seconds=1.0))
    assert len(flights) == len(beliefs) == 4
    for b, f in zip(beliefs, flights, strict=True):
        assert f.commanded and f.steps == b.steps
        assert np.array_equal(f.readings(), b.readings(), equal_nan=True)
        assert np.array_equal(f.charges(), np.float32(b.charges()).astype(float))


def test_a_standard_deviation_at_zero_leaves_the_others_their_standard_errors():
    """A steady discharge (no consumption noise): sigma_D is fitted at 0 and the rest keep finite SEs."""
    rng = np.random.default_rng(11)
    y = 95.0 + 2.0 * rng.standard_normal((20, 1)) - 1.2 * np.arange(40)[None, :] + 0.5 * rng.standard_normal((20, 40))
    f = fit.fit(y, np.zeros_like(y))
    assert f.at_bound == ("sd_consumption",) and math.isnan(f.stderr["sd_consumption"])
    assert abs(f.estimates["mean_consumption"] - 1.2) < 4 * f.stderr["mean_consumption"] < 0.05
    assert abs(f.estimates["sd_observation"] - 0.5) < 4 * f.stderr["sd_observation"]


def test_sparse_commands_count_at_the_step_of_the_reading_they_answer(tmp_path):
    """A planner that only sends a command when it charges: the step of the last reading before it."""
    ts = get_typestore(Stores.ROS2_JAZZY)
    s, t0 = 10**9, 1_700_000_000 * 10**9
    with Writer(tmp_path / "sparse", version=9, storage_plugin=StoragePlugin.MCAP) as w:
        b = w.add_connection("/uav1/battery_state", "sensor_msgs/msg/BatteryState", typestore=ts)
        c = w.add_connection("/uav1/recharge_cmd", "std_msgs/msg/Float32", typestore=ts)
        for k in range(10):
            level = 0.60 - 0.03 * k + (0.30 if k >= 5 else 0.0)
            w.write(b, t0 + k * s + 1000, ts.serialize_cdr(_battery(ts, t0 + k * s, level, 16.0),
                                                           "sensor_msgs/msg/BatteryState"))
        w.write(c, t0 + 4 * s + 2 * 10**8, ts.serialize_cdr(ts.types["std_msgs/msg/Float32"](data=30.0),
                                                            "std_msgs/msg/Float32"))
    (f,) = logs.load([tmp_path / "sparse"], logs.ReadOptions(step_seconds=1.0))
    assert f.commanded and f.steps == 10 and f.kinds == {4: "command"}
    assert f.charges().tolist() == [0.0] * 4 + [30.0] + [0.0] * 5


def test_sqlite3_bags_read_as_their_mcap_twins(sim, bags, tmp_path):
    """rosbag2's sqlite3 storage (.db3): with its message_definitions table (Iron+) and without (Humble)."""
    import sqlite3

    db_bag = write_rosbags_bag(tmp_path / "sqlite", sim, commands=True, storage="sqlite3")
    db3 = next(db_bag.glob("*.db3"))
    humble = tmp_path / "humble"
    humble.mkdir()
    old = humble / "humble_0.db3"
    old.write_bytes(db3.read_bytes())
    with sqlite3.connect(old) as con:  # a Humble bag: no definitions stored, no metadata.yaml either
        con.execute("DROP TABLE message_definitions")
    mcap_flights = logs.load([bags[0]], OPTS)
    for path in (db_bag, db3, humble):
        flights = logs.load([path], OPTS)
        assert [f.name for f in flights] == [f.name for f in mcap_flights]
        y, a = mission.arrays(flights)
        y0, a0 = mission.arrays(mcap_flights)
        assert np.array_equal(y, y0, equal_nan=True) and np.array_equal(a, a0)
    p = subprocess.run([*CLI, "fit", str(db_bag), "--step-seconds", "10", "--json"], capture_output=True, text=True)
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["estimates"] == fit.fit(*mission.arrays(mcap_flights)).estimates
    not_a_bag = tmp_path / "other.db3"
    with sqlite3.connect(not_a_bag) as con:
        con.execute("CREATE TABLE t (x)")
    p = subprocess.run([*CLI, "fit", str(not_a_bag)], capture_output=True, text=True)
    assert p.returncode == 2 and "not a rosbag2 sqlite3 bag" in p.stderr and "Traceback" not in p.stderr
