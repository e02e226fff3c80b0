"""The runtime's Float64MultiArray layouts as plain data (no ROS): field names and parsing.

`belief` and `true_level` are std_msgs/Float64MultiArray with one dimension
whose label lists the fields, so any tool can parse them by name:

    belief:      step|mean|variance|charge|accepted|reading|missed_in_a_row|failsafe|risk_critical|risk_failure|
                 pad_mode|bought
    true_level:  step|level|reading|cost

`pad_mode` and `bought` are NaN unless the node is a pad client (docs/guide/pads.md): what the drone
does this step (pads.client: 0 fly, 1 hover in the queue, 2 wait on the ground, 3 charge on a pad,
4 take off) and the charge bought this step (K + c a is paid then); `charge` is then what is added
this step.

These layouts are a published interface (docs/guide/runtime.md): append new
fields at the end, never reorder. `msg_adapters.runtime` builds the ROS
messages from these names; the offline readers (mission, replay) parse decoded
messages with `unpack`, which needs only the label and the data.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

BELIEF_FIELDS = ("step", "mean", "variance", "charge", "accepted", "reading", "missed_in_a_row", "failsafe",
                 "risk_critical", "risk_failure", "pad_mode", "bought")
#: Fields every belief message has: those recorded before the risk fields were appended have only these.
BELIEF_REQUIRED = 8
TRUE_LEVEL_FIELDS = ("step", "level", "reading", "cost")


def unpack(fields: Sequence[str], label: str, data: Sequence[float], required: int | None = None) -> dict[str, float]:
    """{field: value} from a layout label and its data; ValueError if the layout is not `fields`.

    The first `required` fields (default: all) must be there: a message written before later fields were
    appended parses too, with those fields absent.
    """
    names = label.split("|") if label else list(fields)
    n = max(required or len(fields), min(len(names), len(fields)))
    if list(names[:n]) != list(fields[:n]) or len(data) < n:
        raise ValueError(f"unexpected layout {label!r} with {len(data)} values (expected {'|'.join(fields)})")
    return dict(zip(names, (float(v) for v in data), strict=False))


def unpack_msg(fields: Sequence[str], msg: Any, required: int | None = None) -> dict[str, float]:
    """`unpack` of any Float64MultiArray-shaped object (a rclpy message or a decoded bag message)."""
    dims = msg.layout.dim
    return unpack(fields, dims[0].label if dims else "", msg.data, required)


def parse_belief(msg: Any) -> dict[str, float]:
    """The `belief` message as {field: value}; `step` is exact (an integer in a float64)."""
    return unpack_msg(BELIEF_FIELDS, msg, BELIEF_REQUIRED)


def parse_true_level(msg: Any) -> dict[str, float]:
    return unpack_msg(TRUE_LEVEL_FIELDS, msg)
