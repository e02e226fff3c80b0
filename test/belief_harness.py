"""A real BeliefNode in-process, in its own rclpy context: `process()` called with the arrival time.

The node is not spun (no timer or callback runs unless a test calls it), so a test of its input handling
needs no waiting and its decisions are exactly those of the arrival times it gives.
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Iterator

import rclpy
from rclpy.parameter import Parameter
from sensor_msgs.msg import BatteryState

from drone_energy.nodes.belief_node import BeliefNode
from msg_adapters.battery import fill_battery_state

SEC = 1_000_000_000


@contextlib.contextmanager
def belief_node(**params) -> Iterator[BeliefNode]:
    context = rclpy.Context()
    rclpy.init(context=context)
    node = BeliefNode(context=context, start_parameter_services=False,
                      parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    try:
        yield node
    finally:
        node.destroy_node()
        rclpy.shutdown(context=context)


def battery(stamp_ns: int, fraction: float, voltage: float = math.nan, **fields) -> BatteryState:
    """A reading as the sim's gauge fills it, with `fields` set on top (present, power_supply_health, ...)."""
    msg = BatteryState()
    fill_battery_state(msg, stamp_ns, fraction, voltage)
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg
