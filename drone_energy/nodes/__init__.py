"""rclpy nodes: thin shells around the core (adapt the message, call the core, publish)."""

from __future__ import annotations

import gc
import sys
from collections.abc import Callable

from drone_energy.errors import DroneEnergyError


def freeze_startup_objects() -> None:
    """Move everything built at start-up (rclpy, numpy, the policy table) out of the GC's reach.

    Later collections then scan only the objects made while running, so none of them stalls a
    reading-to-command path (a small, measured gain in the latency p99: bench/bench_ros_latency.py).
    """
    gc.collect()
    gc.freeze()


def run_node(make: Callable[[], object], prog: str, argv: list[str] | None = None) -> int:
    """Init rclpy, build the node, spin it until shutdown (or until `node.done`).

    SIGINT and SIGTERM end the spin through rclpy's signal handling and exit 0;
    a bad parameter (DroneEnergyError, ValueError) prints one line and exits 2;
    otherwise the exit code is `node.exit_code` (default 0).
    """
    import rclpy
    from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

    node = None
    code = 0
    try:
        rclpy.init(args=argv)  # inside the try: a SIGINT before its handlers are in place is a clean stop too
        node = make()
        freeze_startup_objects()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=0.1)
        code = int(getattr(node, "exit_code", 0))
    except (KeyboardInterrupt, ExternalShutdownException):
        interrupted = getattr(node, "on_interrupt", None)
        if interrupted is not None:
            interrupted()
    except Exception as exc:
        if not rclpy.ok():
            pass  # a signal shut the context down while the node was being built: a clean stop
        elif isinstance(exc, (DroneEnergyError, ValueError)):
            print(f"{prog}: error: {exc}", file=sys.stderr)
            code = 2
        else:
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return code
