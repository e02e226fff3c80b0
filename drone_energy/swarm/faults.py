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
    the recorder (or the charger_node) is SIGKILLed the moment drone 0's decision for the step arrives
    (`on_decision`)."""

    def __init__(self, faults: list[Fault], drone_child: dict[int, Child], recorder: Child | None,
                 say: Callable[[str], None], charger: Child | None = None) -> None:
        self.drone_faults = [f for f in faults if f.target == "drone"]
        self.recorder_faults = [f for f in faults if f.target in ("recorder", "charger")]
        self.drone_child = drone_child
        self.victims = {"recorder": recorder, "charger": charger}
        self.say = say
        self.lock = threading.Lock()
        self.killed: list[Child] = []
        self.fired: list[Fault] = []  # the drone faults that took effect, in order (the runner's record)

    def on_decision(self, drone: int, step: int) -> None:
        with self.lock:
            for f in list(self.recorder_faults):
                victim = self.victims[f.target]
                if drone == 0 and step >= f.step and victim is not None:
                    self.recorder_faults.remove(f)
                    with contextlib.suppress(ProcessLookupError):
                        os.kill(victim.pid, signal.SIGKILL)
                    self.killed.append(victim)
                    self.say(f"fault: {victim.name} SIGKILLed after drone 0 decided step {step}")

    def crashed(self) -> list[Fault]:
        """Drone faults whose process has died since the last call."""
        out = []
        with self.lock:
            for f in list(self.drone_faults):
                child = self.drone_child[f.drone]
                if not child.alive():
                    self.drone_faults.remove(f)
                    self.killed.append(child)
                    self.fired.append(f)
                    self.say(f"fault: {child.name} died (SIGKILL after publishing step {f.step})")
                    out.append(f)
        return out
