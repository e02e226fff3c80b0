"""recorder_node on real rclpy: patterns, late topics, read-back by rosbags and mcap, kill -9, bad paths."""

from __future__ import annotations

import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from rclpy.serialization import deserialize_message, serialize_message
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore
from sensor_msgs.msg import BatteryState
from std_msgs.msg import Float32, Float64MultiArray, String

from drone_energy import bag
from drone_energy.nodes.recorder_node import matches
from msg_adapters.qos import SIM_BATTERY_QOS, TRUTH_QOS
from msg_adapters.runtime import true_level_msg

RECORDER = str(Path(sys.prefix) / "bin" / "recorder_node")
TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
RELIABLE = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)


@pytest.fixture
def node():
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    n = rclpy.create_node("test_publisher", context=ctx)
    try:
        yield n
    finally:
        n.destroy_node()
        rclpy.shutdown(context=ctx)


def start_recorder(procs, out: Path, *params: str):
    args = [RECORDER, "--ros-args", "-p", f"output:={out}", "-p", "flush_period:=0.2", "-p", "poll_period:=0.2"]
    for p in params:
        args += ["-p", p]
    return procs.start(args)


def reading(drone: int, i: int) -> BatteryState:
    m = BatteryState()
    m.header.stamp.sec = i
    m.header.frame_id = f"drone_{drone}"
    m.percentage = 0.95 - 0.004 * i - 0.01 * drone
    m.voltage = 12.6 - 0.01 * i
    m.cell_voltage = [4.2, 4.1, 4.0]
    m.present = True
    return m


def flushed(out: Path, topic: str) -> int:
    try:
        return bag.BagReader(out).count().get(topic, 0)
    except bag.BagError:
        return 0


def test_topic_patterns():
    inc, exc = ["/drone_*/battery_state", "/diagnostics"], ["/drone_9*"]
    assert matches("/drone_0/battery_state", inc, exc) and matches("/drone_12/battery_state", inc, exc)
    assert matches("/diagnostics", inc, exc)
    assert not matches("/drone_0/recharge_cmd", inc, exc) and not matches("/drone_95/battery_state", inc, exc)
    assert not matches("/rosout", inc, [""])


def test_records_patterns_and_late_topics_read_back_by_rosbags_and_mcap(node, procs, tmp_path, wait_until):
    out = tmp_path / "mission"
    # a diagnostics topic of our own: a stray node elsewhere on the machine may publish /diagnostics
    diag = "/drone_0/test_diagnostics"
    rec = start_recorder(procs, out, f"topics:=['/drone_*/battery_state', '/drone_*/recharge_cmd', '{diag}']")
    pubs = {
        "/drone_0/battery_state": node.create_publisher(BatteryState, "/drone_0/battery_state", RELIABLE),
        "/drone_0/recharge_cmd": node.create_publisher(Float32, "/drone_0/recharge_cmd", RELIABLE),
        diag: node.create_publisher(DiagnosticArray, diag, RELIABLE),
    }
    ignored = node.create_publisher(String, "/drone_0/chatter", RELIABLE)  # matches no pattern
    for topic, pub in pubs.items():
        wait_until(lambda p=pub: p.get_subscription_count() > 0, timeout=20, what=f"recorder on {topic}")
    sent: dict[str, list] = {t: [] for t in pubs}
    for i in range(40):
        for topic, msg in (("/drone_0/battery_state", reading(0, i)), ("/drone_0/recharge_cmd", Float32(data=0.25 * i))):
            pubs[topic].publish(msg)
            sent[topic].append(msg)
        ignored.publish(String(data="x"))
    d = DiagnosticArray(status=[DiagnosticStatus(level=DiagnosticStatus.WARN, name="drone_0", message="low",
                                                 values=[KeyValue(key="mean", value="31.5")])])
    pubs[diag].publish(d)
    sent[diag].append(d)
    # a drone that joins after the recorder started
    late = node.create_publisher(BatteryState, "/drone_7/battery_state", RELIABLE)
    wait_until(lambda: late.get_subscription_count() > 0, timeout=20, what="recorder on the late topic")
    sent["/drone_7/battery_state"] = [reading(7, i) for i in range(10)]
    for m in sent["/drone_7/battery_state"]:
        late.publish(m)
    for topic, msgs in sent.items():
        wait_until(lambda t=topic, n=len(msgs): flushed(out, t) == n, timeout=20, what=f"{topic} flushed")
    assert procs.stop(rec, signal.SIGINT) == 0

    # rclpy's own deserializer turns the stored bytes back into exactly the published messages
    # (bytes are not compared: CDR alignment padding is not initialized by every serializer)
    stored: dict[str, list] = {}
    for r in bag.BagReader(out).records():
        stored.setdefault(r.topic, []).append(r.data)
    assert set(stored) == set(sent)
    for topic, msgs in sent.items():
        cls = type(msgs[0])
        as_sent = [deserialize_message(serialize_message(m), cls) for m in msgs]  # float32 fields rounded
        assert [deserialize_message(raw, cls) for raw in stored[topic]] == as_sent, topic

    # rosbags (independent implementation) deserializes every message to what was published
    with RosbagsReader(out) as r:
        assert r.message_count == sum(len(v) for v in sent.values())
        got: dict[str, list] = {}
        for c, _, raw in r.messages():
            got.setdefault(c.topic, []).append(TYPESTORE.deserialize_cdr(raw, c.msgtype))
    for topic in ("/drone_0/battery_state", "/drone_7/battery_state"):
        for a, b in zip(got[topic], sent[topic], strict=True):
            assert (a.percentage, a.voltage, a.header.frame_id, a.header.stamp.sec) == (
                np.float32(b.percentage), np.float32(b.voltage), b.header.frame_id, b.header.stamp.sec)
            assert list(a.cell_voltage) == list(np.float32(b.cell_voltage))
    assert [m.data for m in got["/drone_0/recharge_cmd"]] == [np.float32(m.data) for m in sent["/drone_0/recharge_cmd"]]
    s = got[diag][0].status[0]
    assert (int(s.level), s.name, s.message, s.values[0].key, s.values[0].value) == (1, "drone_0", "low", "mean", "31.5")

    # the mcap reader with the mcap_ros2 decoder agrees
    files = bag.bag_files(out)
    decoded: dict[str, list] = {}
    for f in files:
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _, ch, _, m in reader.iter_decoded_messages():
                decoded.setdefault(ch.topic, []).append(m)
            qos = {c.topic: c.metadata["offered_qos_profiles"] for c in reader.get_summary().channels.values()}
    assert {t: len(v) for t, v in decoded.items()} == {t: len(v) for t, v in sent.items()}
    late_sent = sent["/drone_7/battery_state"]
    assert [m.percentage for m in decoded["/drone_7/battery_state"]] == [np.float32(m.percentage) for m in late_sent]
    assert "reliability: reliable" in qos["/drone_0/battery_state"]


def test_kill_9_keeps_everything_up_to_the_last_flushed_chunk(node, procs, tmp_path, wait_until):
    out = tmp_path / "crash"
    rec = start_recorder(procs, out)
    topic = "/drone_0/recharge_cmd"
    pub = node.create_publisher(Float32, topic, RELIABLE)
    wait_until(lambda: pub.get_subscription_count() > 0, timeout=20, what="recorder subscribed")
    for i in range(300):
        pub.publish(Float32(data=float(i)))
    wait_until(lambda: flushed(out, topic) == 300, timeout=20, what="first 300 flushed")
    for i in range(300, 600):  # in flight and in the open chunk when the kill comes
        pub.publish(Float32(data=float(i)))
    rec.send_signal(signal.SIGKILL)
    rec.wait(timeout=10)

    reader = bag.BagReader(out)
    assert reader.incomplete  # no footer: the kill was real
    values = [m.data for _, m in reader.messages()]
    assert len(values) >= 300
    assert values == [float(i) for i in range(len(values))]  # a prefix, in order, nothing corrupt
    # recovery finishes the file for other readers, with the same messages
    bag.recover(out)
    with RosbagsReader(out) as r:
        assert [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in r.messages()] == values


@pytest.mark.parametrize("expect", [True, False], ids=["expected-topics", "graph-discovered"])
def test_sim_topics_sent_before_the_recorder_matched_are_recorded(expect, node, procs, tmp_path, wait_until):
    """The sim's topics keep history (msg_adapters.qos): a recorder that matches late still gets step 0.

    This is the strongest form of the late-match race: every message is published before the
    recorder even exists. A volatile reader would record none of them.
    """
    truth = "/drone_0/true_level"
    gauge = "/drone_0/battery_state"
    pub_truth = node.create_publisher(Float64MultiArray, truth, TRUTH_QOS)
    pub_gauge = node.create_publisher(BatteryState, gauge, SIM_BATTERY_QOS)
    for i in range(5):
        pub_truth.publish(true_level_msg(i, 90.0 - i, 89.0 - i, 0.5))
        pub_gauge.publish(reading(0, i))
    out = tmp_path / "late"
    params = ["expect_drones:=1", "topics:=['/drone_*/true_level', '/drone_*/battery_state']"] if expect else \
        ["topics:=['/drone_*/true_level', '/drone_*/battery_state']"]
    start_recorder(procs, out, *params)
    wait_until(lambda: flushed(out, truth) == 5 and flushed(out, gauge) == 5, timeout=30,
               what="the 5 messages sent before the recorder started")
    steps = [m.data[0] for _, m in bag.BagReader(out).messages([truth])]  # field 0 of true_level is the step
    assert steps == [0.0, 1.0, 2.0, 3.0, 4.0]


def test_expected_topic_with_a_best_effort_volatile_publisher_is_recorded(node, procs, tmp_path, wait_until):
    """A MAVROS-style gauge (best effort, volatile) is not what expect_drones guessed: re-subscribed, recorded."""
    out = tmp_path / "mavros_like"
    start_recorder(procs, out, "expect_drones:=1", "topics:=['/drone_*/battery_state']")
    pub = node.create_publisher(BatteryState, "/drone_0/battery_state", qos_profile_sensor_data)
    wait_until(lambda: pub.get_subscription_count() > 0, timeout=20, what="recorder re-subscribed best effort")
    for i in range(20):
        pub.publish(reading(0, i))
    wait_until(lambda: flushed(out, "/drone_0/battery_state") > 0, timeout=20, what="best-effort readings recorded")


def test_bad_output_fails_at_start(procs, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    p = start_recorder(procs, blocker / "bag")
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 2 and "cannot write the bag here" in out
    p = start_recorder(procs, tmp_path / "ok", "min_free_mb:=1000000000")
    out, _ = p.communicate(timeout=30)
    assert p.returncode == 2 and "MiB free" in out


def test_sigterm_finishes_the_bag(procs, tmp_path, wait_until):
    out = tmp_path / "term"
    rec = start_recorder(procs, out)
    wait_until(lambda: (out / "metadata.yaml").is_file(), timeout=20, what="bag created")
    assert procs.stop(rec, signal.SIGTERM) == 0
    reader = bag.BagReader(out)
    assert not reader.incomplete
    with RosbagsReader(out) as r:
        assert r.message_count == 0


def test_disk_full_mid_recording_exits_1_and_keeps_what_was_flushed(node, procs, tmp_path, wait_until):
    disk = tmp_path / "disk"
    disk.mkdir()
    if subprocess.run(["mount", "-t", "tmpfs", "-o", "size=512k", "tmpfs", str(disk)], capture_output=True).returncode:
        pytest.skip("mounting a small tmpfs needs root")
    try:
        out = disk / "bag"
        rec = start_recorder(procs, out, "min_free_mb:=0", "compression:=none", "topics:=['/drone_0/big']")
        pub = node.create_publisher(String, "/drone_0/big", RELIABLE)
        wait_until(lambda: pub.get_subscription_count() > 0, timeout=20, what="recorder subscribed")
        for i in range(40):  # 40 x 4 KiB, flushed
            pub.publish(String(data=f"{i:06d}" + "x" * 4096))
        wait_until(lambda: flushed(out, "/drone_0/big") == 40, timeout=20, what="first messages flushed")
        i = 40
        while rec.poll() is None and i < 400:  # then fill the disk
            pub.publish(String(data=f"{i:06d}" + "x" * 4096))
            i += 1
        assert rec.wait(timeout=30) == 1
        text = rec.stdout.read()
        assert "recording stopped" in text and "No space left" in text
        got = [m.data[:6] for _, m in bag.BagReader(out).messages()]
        assert len(got) >= 40 and got == [f"{k:06d}" for k in range(len(got))]
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)
