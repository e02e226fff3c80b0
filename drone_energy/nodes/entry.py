"""Console-script entry points of the ROS executables.

Importing a node module (rclpy, numpy, scipy) takes about a second, before
rclpy.init installs its signal handlers; a SIGINT or SIGTERM in that window
would otherwise end the process with a traceback or -15. Here both signals
exit 0 until the module is imported; then the defaults are back and rclpy
takes over in the node's main().
"""

from __future__ import annotations

import importlib
import signal

_stopped = False


def _stop(signum, frame) -> None:
    global _stopped
    _stopped = True
    raise SystemExit(0)


def run(module: str) -> int:
    """Import `module` with early signal handling and return its main()."""
    previous = {sig: signal.signal(sig, _stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        mod = importlib.import_module(module)
    except BaseException:
        # Our SystemExit can surface as another error when it interrupts a C extension's init
        # (e.g. SystemError "... raised unreported exception"): after a stop request, still a clean stop.
        if _stopped:
            return 0
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
    if _stopped:  # the SystemExit may have been swallowed inside an import (e.g. in a __del__)
        return 0
    return mod.main()


def belief_node() -> int:
    return run("drone_energy.nodes.belief_node")


def sim_node() -> int:
    return run("sim.sim_node")


def charger_node() -> int:
    return run("drone_energy.nodes.charger_node")
