"""The runner's side of the monitor (`swarm.monitor`, a child process): what it has seen, no ROS here.

A reader thread turns the monitor's JSON lines into per-drone beliefs and true levels, and calls
`on_decision(drone, step)` on every belief at once (fault injection acts on it).
"""

from __future__ import annotations

import contextlib
import json
import socket
import subprocess
import sys
import threading
from collections.abc import Callable, Mapping

import numpy as np

from drone_energy.supervisor import Child, Supervisor


class MonitorLink:
    """Start the monitor child under `sup` with `env`, and keep what it reports."""

    def __init__(self, sup: Supervisor, n: int, announce: bool, want: dict[str, tuple[int, int]],
                 env: Mapping[str, str]) -> None:
        self.n = n
        self.lock = threading.Lock()
        self.beliefs: list[dict[int, dict[str, float]]] = [{} for _ in range(n)]
        self.truth: list[dict[int, dict[str, float]]] = [{} for _ in range(n)]
        self.first_reading_at: float | None = None
        self.bad: list[str] = []
        self.missing: list[str] | None = None  # the first of them; None: no graph report yet
        self.missing_count = -1
        #: Called as on_decision(drone, step) from the reader thread (fault injection acts at once).
        self.on_decision: Callable[[int, int], None] | None = None
        self.sock, theirs = socket.socketpair()
        try:
            argv = [sys.executable, "-m", "drone_energy.swarm.monitor", "--drones", str(n), "--fd", str(theirs.fileno()),
                    "--want", json.dumps(want)] + (["--announce"] if announce else [])
            self.child: Child = sup.start("swarm_monitor", argv, env=env, pass_fds=(theirs.fileno(),))
        finally:
            theirs.close()
        self.thread = threading.Thread(target=self._read, name="swarm-monitor-link", daemon=True)
        self.thread.start()

    def _read(self) -> None:
        with contextlib.suppress(OSError), self.sock.makefile("r") as lines:
            for line in lines:
                kind, *rest = json.loads(line)
                if kind == "belief":
                    i, b = rest
                    with self.lock:
                        self.beliefs[i].setdefault(int(b["step"]), b)  # the sim applies the first decision of a step
                    if self.on_decision is not None:
                        self.on_decision(i, int(b["step"]))
                elif kind == "truth":
                    i, t = rest
                    with self.lock:
                        self.truth[i][int(t["step"])] = t
                elif kind == "first_reading":
                    self.first_reading_at = float(rest[0])
                elif kind == "missing":
                    self.missing_count, self.missing = int(rest[0]), list(rest[1])
                elif kind == "bad":
                    self.bad.append(str(rest[0]))

    def missing_endpoints(self) -> tuple[int, list[str]]:
        """How many endpoints the monitor last found missing, and the first of them (before its first report: one,
        the report)."""
        if self.missing is None:
            return 1, ["(the monitor has not reported the graph yet)"]
        return self.missing_count, self.missing

    def start_mission(self) -> None:
        """Have the monitor publish the go the sim waits for before step 0."""
        with contextlib.suppress(OSError):
            self.sock.sendall(b"start\n")

    def drop_announcers(self) -> None:
        with contextlib.suppress(OSError):
            self.sock.sendall(b"drop_announcers\n")

    def last_belief(self, i: int) -> dict[str, float] | None:
        with self.lock:
            return self.beliefs[i][max(self.beliefs[i])] if self.beliefs[i] else None

    def decided(self, i: int, step: int) -> bool:
        with self.lock:
            return step in self.beliefs[i]

    def close(self, timeout: float = 5.0) -> None:
        """End the link: the monitor exits at end of file; waited for here, so that the supervisor's
        stop signal does not catch it in its own clean exit (the supervisor stops it if it hangs)."""
        with contextlib.suppress(OSError):
            self.sock.shutdown(socket.SHUT_WR)
        self.thread.join(timeout=timeout)
        self.sock.close()
        with contextlib.suppress(subprocess.TimeoutExpired):
            self.child.popen.wait(timeout=timeout)


def series(d: dict[int, dict[str, float]], key: str, steps: int) -> np.ndarray:
    """One field of a drone's messages by step; NaN for a step (or a field) not received, which matches nothing."""
    return np.array([d[t].get(key, np.nan) if t in d else np.nan for t in range(steps)], dtype=float)
