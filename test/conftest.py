"""Shared fixtures.

* Every pytest session takes its own ROS_DOMAIN_ID (a lock file per id, so that
  concurrent runs on one machine never share a domain) and localhost-only
  discovery; child processes inherit both through os.environ.
* `wait_until` polls a condition with a timeout: tests never sleep a fixed time.
* `procs` starts child processes in their own process group and always tears
  them down (SIGINT, a grace period, then SIGKILL), even when the test fails.
* Reruns: a test runs once. Only a test marked `flaky_ros(reason="...")` (a
  multi-process test whose race lies in DDS discovery or the machine, not in
  our code) is re-run, up to FLAKY_RERUNS times; the summary lists each rerun
  with its reason (README "Tests").
* Parallel runs (pytest-xdist, `scripts/test.sh`): every worker is a pytest
  process of its own, so it claims its own ROS domain below. Each test module
  stays on one worker (its module fixtures are made once, its tests keep their
  order); GROUPS put modules that must not overlap on the same worker.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from drone_energy.domain import claim_domain

REPO = Path(__file__).resolve().parent.parent


_DOMAIN, _DOMAIN_LOCK = claim_domain()
os.environ["ROS_DOMAIN_ID"] = str(_DOMAIN)
os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.pop("ROS_LOCALHOST_ONLY", None)
# ament_index and `ros2 run`-style lookups need the venv as an ament prefix.
os.environ["AMENT_PREFIX_PATH"] = os.pathsep.join(
    p for p in (sys.prefix, os.environ.get("AMENT_PREFIX_PATH", "")) if p
)


#: Reruns of a flaky_ros test (the first run included, at most 1 + FLAKY_RERUNS runs).
FLAKY_RERUNS = 2
#: Modules that share one xdist group (so one worker, one after the other), and why.
GROUPS = {
    # Both make network namespaces as root, and "the next run removes a crashed run's namespaces" is
    # checked in each: another worker's --hosts run would remove them first. Also the heaviest CPU users.
    "test_hosts.py": "netns",
    "test_multihost.py": "netns",
}
#: Modules whose tests go to the workers one by one: independent (no costly module fixture, own domain,
#: free ports, own tmp dirs) and long, so that one worker would otherwise run them end to end.
SPLIT = {"test_journeys.py", "test_logs.py", "test_safety.py", "test_ddpg.py"}
#: Started first, longest first (the full parallel run of 1aa83ab on a machine at load 8-22: the netns group
#: about 300 s; test_table2 227 s, test_logs, test_flight_logs, test_ddpg, test_safety, test_scaling and the
#: calibrate journey over 100 s each), so that no long one is left for the end. A prefix of "file::test"
#: matches; everything else follows in collection order.
LONGEST_FIRST = (
    "test_multihost.py", "test_hosts.py", "test_table2.py", "test_logs.py", "test_flight_logs.py",
    "test_journeys.py::test_journey_runs[calibrate]", "test_scaling.py", "test_ddpg.py", "test_safety.py",
    "test_journeys.py::test_journey_runs[autopilot]", "test_journeys.py", "test_swarm.py", "test_recorded_mission.py",
    "test_docs.py", "test_pads_experiment.py", "test_ros_runtime.py", "test_mavlink_bridge.py", "test_belief_faults.py",
    "test_mavlink_autopilot.py", "test_colcon_install.py", "test_swarm_pads.py",
)


def _name(item: pytest.Item) -> str:
    """'test_x.py::test_y[param]': the file's name and the test."""
    return f"{Path(str(item.path)).name}::{item.nodeid.split('::', 1)[-1]}"


def _rank(item: pytest.Item) -> int:
    name = _name(item)
    return next((i for i, prefix in enumerate(LONGEST_FIRST) if name.startswith(prefix)), len(LONGEST_FIRST))


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        marker = item.get_closest_marker("flaky_ros")
        if marker is not None:
            if not str(marker.kwargs.get("reason", "")).strip():
                raise pytest.UsageError(f"{item.nodeid}: flaky_ros needs reason='...' (what race, and why it is not ours)")
            item.add_marker(pytest.mark.flaky(reruns=FLAKY_RERUNS))
            item.user_properties.append(("flaky_ros", marker.kwargs["reason"]))  # reports carry it to the summary
        if item.get_closest_marker("xdist_group") is None:
            module = Path(str(item.path)).name
            item.add_marker(pytest.mark.xdist_group(_name(item) if module in SPLIT else GROUPS.get(module, module)))
    items.sort(key=_rank)  # stable: else as collected


_RERUNS: dict[str, tuple[int, str]] = {}  # nodeid -> (reruns, the marker's reason)


def pytest_runtest_logreport(report: pytest.TestReport) -> None:
    if report.outcome == "rerun":
        n, _ = _RERUNS.get(report.nodeid, (0, ""))
        _RERUNS[report.nodeid] = (n + 1, dict(report.user_properties).get("flaky_ros", "?"))


def pytest_terminal_summary(terminalreporter, exitstatus: int, config: pytest.Config) -> None:
    """One line: how many reruns (0 is the goal), then each rerun test and the reason its marker gives."""
    terminalreporter.write_line(f"reruns: {sum(n for n, _ in _RERUNS.values())} (only tests marked flaky_ros re-run)")
    for nodeid, (n, reason) in sorted(_RERUNS.items()):
        terminalreporter.write_line(f"  rerun x{n} {nodeid}: {reason}")


@pytest.fixture(scope="session")
def ros_domain_id() -> int:
    return _DOMAIN


def _wait_until(cond: Callable[[], object], timeout: float = 10.0, interval: float = 0.02, what: str = "condition"):
    deadline = time.monotonic() + timeout
    while True:
        value = cond()
        if value:
            return value
        if time.monotonic() > deadline:
            raise TimeoutError(f"timed out after {timeout:.1f} s waiting for {what}")
        time.sleep(interval)


@pytest.fixture
def wait_until() -> Callable[..., object]:
    """wait_until(cond, timeout=10, what='...') -> the first truthy value of cond()."""
    return _wait_until


class Processes:
    """Child processes of one test, each in its own process group."""

    def __init__(self) -> None:
        self.children: list[subprocess.Popen] = []

    def start(self, args: list[str], **kwargs) -> subprocess.Popen:
        kwargs.setdefault("stdout", subprocess.PIPE)
        kwargs.setdefault("stderr", subprocess.STDOUT)
        kwargs.setdefault("text", True)
        proc = subprocess.Popen(args, start_new_session=True, **kwargs)
        self.children.append(proc)
        return proc

    def stop(self, proc: subprocess.Popen, sig: int = signal.SIGINT, timeout: float = 10.0) -> int:
        """Signal, wait up to timeout, then SIGKILL the group; returns the exit code."""
        if proc.poll() is None:
            try:
                proc.send_signal(sig)
                return proc.wait(timeout=timeout)
            except subprocess.TimeoutExpired:
                pass
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
            return proc.wait(timeout=10)
        return proc.returncode

    def stop_all(self) -> None:
        for proc in reversed(self.children):
            self.stop(proc)
            time.sleep(0.05)  # stagger: Fast DDS can deadlock when many participants leave at once


@pytest.fixture
def procs() -> Iterator[Processes]:
    group = Processes()
    try:
        yield group
    finally:
        group.stop_all()


@pytest.fixture
def probe(wait_until):
    """An in-process rclpy node on the session's domain (test/ros_probe.py), closed after the test."""
    from ros_probe import RosProbe

    p = RosProbe(wait_until)
    try:
        yield p
    finally:
        p.close()


@pytest.fixture(scope="session")
def dp_table(tmp_path_factory) -> Path:
    """The DP (s_t, S_t) table of the embedded defaults, solved once per session, as a policy file."""
    from drone_energy.config import load_file
    from drone_energy.policies import policy_from_spec

    params, options = load_file(None)
    path = tmp_path_factory.mktemp("policy") / "dp.json"
    policy_from_spec("dp", params, options).save(path)
    return path
