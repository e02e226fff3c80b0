"""The Fast DDS transport of a one-machine swarm: shared memory with room for a swarm's bursts. No ROS.

Fast DDS's default shared-memory transport gives each participant a 512 KiB segment and each
listening port a queue of 512 messages. A lockstep step is a burst: the sim writes every drone's
reading and true level at once, and every drone's decision comes back at once. At 500 drones, 50
per process, readings were lost in 51 of 51 steps (each waited for the sim's re-send, 0.5 s and
more); with an 8 MiB segment and 8192-message queues, in 6 (docs/guide/swarm.md "Scaling"). The
profile (an XML file in the run directory, `FASTRTPS_DEFAULT_PROFILES_FILE`) keeps UDPv4 beside the
shared memory, as the default transport does. The runner gives it to the processes that carry every
drone's messages (sim, monitor, recorder); the belief processes keep the default (a process's own
segment holds what it sends, its port what it receives: a group's share of a step fits).

A user's own transport choice wins: with `FASTRTPS_DEFAULT_PROFILES_FILE`,
`FASTDDS_DEFAULT_PROFILES_FILE` or `FASTDDS_BUILTIN_TRANSPORTS` in the environment, no profile is
written.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

SEGMENT_BYTES = 8 * 2**20
PORT_QUEUE_MESSAGES = 8192
USER_SETTINGS = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE", "FASTDDS_BUILTIN_TRANSPORTS")

def profile_xml(name: str, descriptors: list[str], rtps_extra: str = "") -> str:
    """A Fast DDS profiles file: the transport descriptors (XML bodies, in order) as the only transports of
    the default participant profile `name`; `rtps_extra`: more <rtps> elements."""
    ids = [f"{name}_{i}" for i in range(len(descriptors))]
    blocks = "".join(f"""
      <transport_descriptor>
        <transport_id>{tid}</transport_id>{body}
      </transport_descriptor>""" for tid, body in zip(ids, descriptors, strict=True))
    users = "".join(f"""
          <transport_id>{tid}</transport_id>""" for tid in ids)
    return f"""<?xml version="1.0" encoding="UTF-8" ?>
<dds xmlns="http://www.eprosima.com/XMLSchemas/fastRTPS_Profiles">
  <profiles>
    <transport_descriptors>{blocks}
    </transport_descriptors>
    <participant profile_name="{name}" is_default_profile="true">
      <rtps>
        <userTransports>{users}
        </userTransports>
        <useBuiltinTransports>false</useBuiltinTransports>{rtps_extra}
      </rtps>
    </participant>
  </profiles>
</dds>
"""


#: One machine: the big shared memory, and UDPv4 beside it as in the default transport.
PROFILE = profile_xml("drone_energy_swarm", [f"""
        <type>SHM</type>
        <segment_size>{SEGMENT_BYTES}</segment_size>
        <port_queue_capacity>{PORT_QUEUE_MESSAGES}</port_queue_capacity>""", """
        <type>UDPv4</type>"""])


def transport_env(base: Mapping[str, str], run_dir: Path) -> dict[str, str]:
    """The environment entries that give the run's children the swarm transport ({} if the user chose one)."""
    if any(base.get(k) for k in USER_SETTINGS):
        return {}
    path = run_dir / "fastdds_swarm_transport.xml"
    path.write_text(PROFILE)
    return {"FASTRTPS_DEFAULT_PROFILES_FILE": str(path)}
