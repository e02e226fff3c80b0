"""Fault injection during a swarm run: which drone processes died when asked to, and the recorder's SIGKILL."""

from __future__ import annotations

import contextlib
import os
import signal
import threading
from collections.abc import Callable

from drone_energy.supervisor import Child
from drone_energy.swarm.options import Fault


class FaultInjector:
    """A drone's process kills itself after publishing the fault's step (belief_group --crash-after);
    the recorder is SIGKILLed the moment drone 0's decision for the step arrives (`on_decision`)."""

    def __init__(self, faults: list[Fault], drone_child: dict[int, Child], recorder: Child | None,
                 say: Callable[[str], None]) -> None:
        self.drone_faults = [f for f in faults if f.target == "drone"]
        self.recorder_faults = [f for f in faults if f.target == "recorder"]
        self.drone_child = drone_child
        self.recorder = recorder
        self.say = say
        self.lock = threading.Lock()
        self.killed: list[Child] = []

    def on_decision(self, drone: int, step: int) -> None:
        with self.lock:
            for f in list(self.recorder_faults):
                if drone == 0 and step >= f.step and self.recorder is not None:
                    self.recorder_faults.remove(f)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(self.recorder.pid, signal.SIGKILL)
                    self.killed.append(self.recorder)
                    self.say(f"fault: recorder SIGKILLed after drone 0 decided step {step}")

    def crashed(self) -> list[Fault]:
        """Drone faults whose process has died since the last call."""
        out = []
        with self.lock:
            for f in list(self.drone_faults):
                child = self.drone_child[f.drone]
                if not child.alive():
                    self.drone_faults.remove(f)
                    self.killed.append(child)
                    self.say(f"fault: {child.name} died (SIGKILL after publishing step {f.step})")
                    out.append(f)
        return out
