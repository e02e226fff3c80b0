"""Launch-free swarm runner: a sim_node, N belief_nodes, a recorder_node and a monitor as OS processes.

One run (`run_swarm`, swarm/runner.py):
1. claim a free ROS_DOMAIN_ID (drone_energy.domain), localhost discovery, or a
   Fast DDS discovery server for more than `SERVER_ABOVE` participants;
2. solve the policy once (for `dp`) into the run directory, so every node
   loads the very same table;
3. start the belief processes (one per drone, or `group` drones per process
   on a shared executor), the recorder and the monitor (swarm/children.py,
   swarm/monitor.py), each with its environment given explicitly; wait until
   the ROS graph shows every endpoint (publisher and subscriber counts), never
   a fixed sleep; then start the sim_node, which runs the lockstep mission and
   writes its per-drone costs; fault injection (swarm/faults.py) acts on the
   decisions as the monitor reports them;
4. tear everything down through the Supervisor (staggered SIGINT, SIGKILL,
   /dev/shm clean-up) on success, failure, timeout, Ctrl-C or SIGTERM;
5. check (swarm/verify.py): run the offline evaluator `evaluate.simulate` on the
   same seed's draws with the predict-only and uncharged steps that the runner's
   record of its faults expects (swarm/expected.py): every decision, every drone's
   cost and every predict-only step must equal the mission's; and replay every
   drone's recorded readings through `onboard.DroneController` (identical decisions);
6. report (swarm/report.py): a typed `SwarmSummary`, its JSON and the table.

Only swarm/monitor.py imports rclpy, and it runs as a child process. The names below are
imported on first use, so that starting the monitor (`python -m drone_energy.swarm.monitor`)
does not load the runner, the solver and the bag writer first.
"""

from __future__ import annotations

import importlib
from typing import Any

_EXPORTS = {
    "PREFIX": "options", "RECORDED": "options", "SERVER_ABOVE": "options", "START_STAMP": "options",
    "Fault": "options", "SwarmOptions": "options", "groups": "options",
    "SwarmSummary": "report", "format_table": "report",
    "bag_counts": "runner", "run_swarm": "runner",
}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> Any:
    if name not in _EXPORTS:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    return getattr(importlib.import_module(f"{__name__}.{_EXPORTS[name]}"), name)
