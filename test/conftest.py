"""Shared fixtures.

* Every pytest session takes its own ROS_DOMAIN_ID (a lock file per id, so that
  concurrent runs on one machine never share a domain) and localhost-only
  discovery; child processes inherit both through os.environ.
* `wait_until` polls a condition with a timeout: tests never sleep a fixed time.
* `procs` starts child processes in their own process group and always tears
  them down (SIGINT, a grace period, then SIGKILL), even when the test fails.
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
