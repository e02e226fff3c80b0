"""Play a bag's messages onto ROS 2 topics at the recorded timing times a rate.

Used by `drone-energy replay BAG --publish`: the serialized messages are
published as they are (no deserialization), each topic with the reliability,
durability and depth its recorded publishers offered, message k at
start + (log_time_k - log_time_0) / rate on the steady clock. Before it
exits it waits until every reliable subscriber has acknowledged every message.
"""

from __future__ import annotations

import importlib
import time
from collections.abc import Iterable
from pathlib import Path

import yaml

from drone_energy.bag import BagReader, Record


def _qos(offered: str):
    from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

    try:
        items = yaml.safe_load(offered) or []
    except yaml.YAMLError:
        items = []
    q = items[0] if items and isinstance(items[0], dict) else {}
    best_effort = str(q.get("reliability", "reliable")).lower() in ("best_effort", "2")
    latched = str(q.get("durability", "volatile")).lower() in ("transient_local", "1")
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=max(1000, int(q.get("depth", 10) or 10)),  # played faster than recorded: room for bursts
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def play(path: str | Path, rate: float = 1.0, topics: Iterable[str] | None = None,
         wait_subscribers: float = 0.0, progress: bool = True) -> tuple[int, float]:
    """Publish the bag's messages (optionally only `topics`); returns (messages, seconds)."""
    import rclpy
    from tqdm import tqdm

    if not rate > 0:
        raise ValueError(f"rate must be > 0 (got {rate})")
    records: list[Record] = sorted(BagReader(path).records(topics), key=lambda r: r.log_time)
    rclpy.init()
    try:
        node = rclpy.create_node("bag_player")
        pubs = {}
        for r in records:
            if r.topic not in pubs:
                pkg, kind, name = r.msgtype.split("/")
                cls = getattr(importlib.import_module(f"{pkg}.{kind}"), name)
                pubs[r.topic] = node.create_publisher(cls, r.topic, _qos(r.qos))
        deadline = time.monotonic() + wait_subscribers
        while wait_subscribers > 0 and time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs.values()):
                break
            time.sleep(0.02)
        start = time.monotonic()
        t0 = records[0].log_time if records else 0
        for r in tqdm(records, desc="publishing", disable=not progress, unit="msg"):
            due = start + (r.log_time - t0) / 1e9 / rate
            delay = due - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            pubs[r.topic].publish(bytes(r.data))
        elapsed = time.monotonic() - start
        from rclpy.duration import Duration

        for p in pubs.values():  # reliable: let every matched subscriber take everything before leaving
            p.wait_for_all_acked(Duration(seconds=10))
        node.destroy_node()
    finally:
        rclpy.try_shutdown()
    return len(records), elapsed
