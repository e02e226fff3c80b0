"""Each recorder_node parameter changes what docs/guide/recording.md says, on a real RecorderNode in-process.

The node is built in its own rclpy context beside a helper node that publishes; its graph polling, its
subscriptions and the bag it writes (through the writer it built from its parameters) are checked.
The whole recording path over processes is test_recorder_node.py's and test_recorded_mission.py's.
"""

from __future__ import annotations

import contextlib
import json

import pytest
import rclpy
from mcap.reader import make_reader
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from ros_probe import spin_until
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32

from drone_energy import bag
from drone_energy.nodes.recorder_node import RecorderNode

SEC = 1_000_000_000
T0 = 1_700_000_000 * SEC


@contextlib.contextmanager
def recorder(tmp_path, wait_until, **params):
    context = rclpy.Context()
    rclpy.init(context=context)
    helper = rclpy.create_node("publisher", context=context)
    params.setdefault("output", str(tmp_path / "bag"))
    node = RecorderNode(context=context, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()])
    executor = SingleThreadedExecutor(context=context)
    for n in (helper, node):
        executor.add_node(n)

    def wait(cond, what: str, timeout: float = 20.0):
        return spin_until(executor, wait_until, cond, timeout, what)

    try:
        yield node, helper, wait
    finally:
        executor.shutdown()
        with contextlib.suppress(bag.BagError):
            node.writer.close()
        for n in (node, helper):
            n.destroy_node()
        rclpy.shutdown(context=context)


def fill(writer: bag.BagWriter, n: int, seconds: float = 10.0) -> None:
    """n identical (compressible) battery messages over `seconds` of log time, through the node's writer."""
    writer.add_topic("/drone_0/battery_state", "sensor_msgs/msg/BatteryState")
    msg = {"header": {"stamp": {"sec": 1, "nanosec": 0}, "frame_id": "drone_0"}, "percentage": 0.5, "present": True,
           "location": "slot0" * 20}
    for i in range(n):
        writer.write_message("/drone_0/battery_state", msg, T0 + int(i * seconds / n * SEC))


def chunks(path) -> int:
    with open(path, "rb") as f:
        return len(make_reader(f).get_summary().chunk_indexes)


def test_output_is_the_bag_directory(tmp_path, wait_until):
    with recorder(tmp_path, wait_until, output=str(tmp_path / "run_7")) as (n, _, _):
        assert n.writer.path == tmp_path / "run_7" and (tmp_path / "run_7" / "run_7_0.mcap").exists()


@pytest.mark.parametrize(("topics", "exclude", "recorded"), [
    (["/drone_*/battery_state"], [""], {"/drone_0/battery_state", "/drone_1/battery_state"}),
    (["/drone_*/battery_state"], ["/drone_1/*"], {"/drone_0/battery_state"}),
    (["/drone_*"], ["*battery_state"], {"/drone_0/recharge_cmd"}),
])
def test_topics_and_exclude_choose_what_is_recorded(tmp_path, wait_until, topics, exclude, recorded):
    with recorder(tmp_path, wait_until, topics=topics, exclude=exclude, poll_period=0.05) as (n, helper, wait):
        for topic, kind in (("/drone_0/battery_state", BatteryState), ("/drone_1/battery_state", BatteryState),
                            ("/drone_0/recharge_cmd", Float32)):
            helper.create_publisher(kind, topic, 10)
        everything = {"/drone_0/battery_state", "/drone_1/battery_state", "/drone_0/recharge_cmd"}
        wait(lambda: everything <= {t for t, _ in n.get_topic_names_and_types()}, "the topics in the graph")
        n.poll()
        assert {t for t, s in n.subs.items() if s is not None} == recorded


@pytest.mark.parametrize("depth", [1, 64])
def test_queue_depth_is_each_subscriptions_keep_last_depth(tmp_path, wait_until, depth):
    with recorder(tmp_path, wait_until, queue_depth=depth, expect_drones=1) as (n, _, _):
        assert n.subs and all(n.qos[t].depth == depth and s.qos_profile.depth == depth for t, s in n.subs.items())


@pytest.mark.parametrize(("drones", "prefix"), [(0, "/drone_"), (2, "/drone_"), (1, "/uav")])
def test_expect_drones_and_namespace_prefix_subscribe_before_any_publisher(tmp_path, wait_until, drones, prefix):
    with recorder(tmp_path, wait_until, expect_drones=drones, namespace_prefix=prefix,
                  topics=["*battery_state", "*belief", "/diagnostics"]) as (n, _, _):
        want = {f"{prefix}{i}/{t}" for i in range(drones) for t in ("battery_state", "belief")}
        assert set(n.subs) == (want | {"/diagnostics"} if drones else set())


def test_status_file_says_when_a_subscription_is_matched(tmp_path, wait_until):
    status = tmp_path / "status.json"
    with recorder(tmp_path, wait_until, expect_drones=1, status_file=str(status)) as (n, helper, wait):
        assert not status.exists()  # nothing matched yet
        helper.create_publisher(BatteryState, "/drone_0/battery_state", 10)
        wait(lambda: status.exists() and "/drone_0/battery_state" in json.loads(status.read_text())["matched"],
             "the status file naming the match")
        assert "/drone_0/belief" in json.loads(status.read_text())["waiting"]


@pytest.mark.parametrize(("poll", "flush"), [(0.5, 0.5), (0.1, 2.0)])
def test_poll_period_and_flush_period_are_the_timers_periods(tmp_path, wait_until, poll, flush):
    with recorder(tmp_path, wait_until, poll_period=poll, flush_period=flush) as (n, _, _):
        assert sorted(t.timer_period_ns for t in n.timers) == sorted([int(poll * SEC), int(flush * SEC)])
        assert n.writer.flush_period == flush  # and the writer flushes on writes at that age


@pytest.mark.parametrize("chunk_size", [2048, 262144])
def test_chunk_size_is_the_bytes_per_chunk(tmp_path, wait_until, chunk_size):
    with recorder(tmp_path, wait_until, chunk_size=chunk_size) as (n, _, _):
        fill(n.writer, 400)
        n.writer.close()
        count = chunks(n.writer.path / "bag_0.mcap")
    assert count > 10 if chunk_size == 2048 else count == 1


def test_compression_compresses_the_chunks(tmp_path, wait_until):
    sizes = {}
    for kind in ("none", "zstd", "lz4"):
        with recorder(tmp_path, wait_until, compression=kind, output=str(tmp_path / kind)) as (n, _, _):
            fill(n.writer, 400)
            n.writer.close()
            path = n.writer.path / f"{kind}_0.mcap"
            with open(path, "rb") as f:
                sizes[kind] = (path.stat().st_size, {c.compression for c in make_reader(f).get_summary().chunk_indexes})
    assert sizes["none"][1] == {""} and sizes["zstd"][1] == {"zstd"} and sizes["lz4"][1] == {"lz4"}
    assert sizes["zstd"][0] < sizes["none"][0] / 3 and sizes["lz4"][0] < sizes["none"][0] / 2


@pytest.mark.parametrize(("size", "duration", "files"), [(0, 0.0, 1), (8000, 0.0, 3), (0, 2.0, 5)])
def test_max_bag_size_and_max_bag_duration_split_the_files(tmp_path, wait_until, size, duration, files):
    with recorder(tmp_path, wait_until, max_bag_size=size, max_bag_duration=duration, chunk_size=2048) as (n, _, _):
        fill(n.writer, 400, seconds=10.0)
        n.writer.close()
        got = len(n.writer.files)
    assert got >= files if size else got == files


def test_min_free_mb_refuses_to_start_without_that_much_space(tmp_path, wait_until):
    with pytest.raises(bag.BagError, match="MiB free"), recorder(tmp_path, wait_until, min_free_mb=2**40):
        pass
    with recorder(tmp_path, wait_until, min_free_mb=0, output=str(tmp_path / "ok")) as (n, _, _):
        assert n.writer.path.exists()
