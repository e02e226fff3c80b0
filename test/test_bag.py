"""drone_energy.bag offline: schemas, round trips through three readers, splits, crashes, bad paths."""

from __future__ import annotations

import os
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory
from rosbags.rosbag2 import Reader as RosbagsReader
from rosbags.typesys import Stores, get_typestore

from drone_energy import bag

TYPESTORE = get_typestore(Stores.ROS2_JAZZY)
T0 = 1_700_000_000 * bag.SEC


def battery(i: int) -> dict:
    return {
        "header": {"stamp": {"sec": 100 + i, "nanosec": 7 * i}, "frame_id": f"drone_{i % 3}"},
        "voltage": 11.1 + 0.01 * i,
        "percentage": 0.9 - 0.003 * i,
        "present": True,
        "cell_voltage": [3.7, 3.71, 3.72],
        "location": "slot0",
        "serial_number": f"sn{i}",
    }


def write_sample(path: Path, n: int = 60, **kw) -> bag.BagWriter:
    w = bag.BagWriter(path, **kw)
    w.add_topic("/drone_0/battery_state", "sensor_msgs/msg/BatteryState", [bag.SENSOR_DATA_QOS])
    w.add_topic("/drone_0/recharge_cmd", "std_msgs/msg/Float32")
    for i in range(n):
        w.write_message("/drone_0/battery_state", battery(i), T0 + i * bag.SEC // 10)
        w.write_message("/drone_0/recharge_cmd", {"data": float(i % 7)}, T0 + i * bag.SEC // 10 + 1000)
    return w


def test_schema_has_dependencies_in_ros2msg_form():
    text = bag.message_definition("sensor_msgs/msg/BatteryState")
    assert text.startswith("# Constants are chosen to match the enums in the linux kernel") or "float32 percentage" in text
    sections = text.split("=" * 80 + "\n")
    names = [s.splitlines()[0] for s in sections[1:]]
    assert names == ["MSG: std_msgs/msg/Header", "MSG: builtin_interfaces/msg/Time"]
    diag = bag.message_definition("diagnostic_msgs/msg/DiagnosticArray")
    assert "MSG: diagnostic_msgs/msg/DiagnosticStatus" in diag and "MSG: diagnostic_msgs/msg/KeyValue" in diag
    assert bag.type_hash("std_msgs/msg/Float32").startswith("RIHS01_")
    with pytest.raises(bag.BagError, match="no msg/Nope.msg"):
        bag.message_definition("std_msgs/msg/Nope")


def test_round_trip_three_readers(tmp_path):
    path = tmp_path / "mission"
    write_sample(path, 60).close()
    # 1. our reader (mcap_ros2 decoding)
    got = list(bag.BagReader(path).messages(["/drone_0/battery_state"]))
    assert len(got) == 60
    for i, (rec, m) in enumerate(got):
        want = battery(i)
        assert rec.log_time == T0 + i * bag.SEC // 10
        assert m.header.stamp.sec == want["header"]["stamp"]["sec"] and m.header.frame_id == want["header"]["frame_id"]
        assert m.percentage == np.float32(want["percentage"]) and m.serial_number == want["serial_number"]
        assert list(m.cell_voltage) == [np.float32(v) for v in want["cell_voltage"]]
    # 2. rosbags, an independent implementation of rosbag2 + MCAP + CDR
    with RosbagsReader(path) as r:
        conns = {c.topic: c for c in r.connections}
        assert conns["/drone_0/battery_state"].msgcount == 60
        assert conns["/drone_0/battery_state"].ext.offered_qos_profiles[0].reliability.name == "BEST_EFFORT"
        cmds = [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in r.messages([conns["/drone_0/recharge_cmd"]])]
        assert cmds == [float(i % 7) for i in range(60)]
    # 3. the mcap library's own reader with the mcap_ros2 decoder
    with open(path / "mission_0.mcap", "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert all("offered_qos_profiles" in c.metadata and c.message_encoding == "cdr" for c in summary.channels.values())
        pcts = [m.percentage for _, _, _, m in reader.iter_decoded_messages(topics=["/drone_0/battery_state"])]
    assert pcts == [np.float32(battery(i)["percentage"]) for i in range(60)]


def test_split_by_size_and_duration(tmp_path):
    w = write_sample(tmp_path / "by_size", 400, chunk_size=2048, split_size=8000)
    w.close()
    assert len(w.files) >= 3
    with RosbagsReader(tmp_path / "by_size") as r:
        assert r.message_count == 800 and sum(1 for _ in r.messages()) == 800
    w = write_sample(tmp_path / "by_time", 100, split_duration=2.0)  # 10 s of log time
    w.close()
    assert len(w.files) == 5
    assert [f.count for f in w.files] == [40] * 5
    assert sum(1 for _ in bag.BagReader(tmp_path / "by_time").records()) == 200


def test_crash_keeps_every_flushed_chunk(tmp_path):
    """Cut the file at every byte offset: what is read is exactly the messages of whole chunks."""
    src = tmp_path / "src"
    w = write_sample(src, 0, flush_period=1e9)
    flushed_counts = []
    for i in range(30):
        w.write_message("/drone_0/recharge_cmd", {"data": float(i)}, T0 + i)
        if i % 5 == 4:
            w.flush()
            flushed_counts.append((os.path.getsize(src / "src_0.mcap"), i + 1))
    f = src / "src_0.mcap"
    data = f.read_bytes()  # not finished: as a kill -9 leaves it
    assert bag.BagReader(src).incomplete == [f]
    for cut in range(0, len(data) + 1, 7):
        shutil.rmtree(tmp_path / "cut", ignore_errors=True)
        (tmp_path / "cut").mkdir()
        (tmp_path / "cut" / "src_0.mcap").write_bytes(data[:cut])
        want = max([n for size, n in flushed_counts if size <= cut], default=0)
        got = [m.data for _, m in bag.BagReader(tmp_path / "cut").messages()]
        # everything flushed before the cut, in order; more only by whole chunks
        assert got == [float(i) for i in range(len(got))], cut
        assert len(got) >= want and len(got) in {0} | {n for _, n in flushed_counts}, cut
    # recover() finishes the file so that rosbags reads it too
    shutil.copytree(src, tmp_path / "rec")
    assert bag.recover(tmp_path / "rec") == [tmp_path / "rec" / "src_0.mcap"]
    with RosbagsReader(tmp_path / "rec") as r:
        assert [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in r.messages()] == [float(i) for i in range(30)]
    w.close()


def test_bad_output_is_a_clear_error_at_start(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(bag.BagError, match="cannot write the bag here"):
        bag.BagWriter(blocker / "bag")
    (tmp_path / "used").mkdir()
    (tmp_path / "used" / "x").write_text("x")
    with pytest.raises(bag.BagError, match="not an empty directory"):
        bag.BagWriter(tmp_path / "used")
    with pytest.raises(bag.BagError, match="MiB free"):
        bag.BagWriter(tmp_path / "big", min_free=2**62)


def _tmpfs(where: Path, size: str) -> bool:
    where.mkdir()
    return subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(where)],
                          capture_output=True).returncode == 0


def test_full_disk_mid_recording_keeps_flushed_data(tmp_path):
    disk = tmp_path / "disk"
    if not _tmpfs(disk, "256k"):
        pytest.skip("mounting a small tmpfs needs root")
    try:
        with pytest.raises(bag.BagError, match="MiB free"):
            bag.BagWriter(disk / "a")  # 16 MiB required by default
        w = bag.BagWriter(disk / "b", min_free=0, compression="none", chunk_size=4096, flush_period=1e9)
        w.add_topic("/x", "std_msgs/msg/String")
        written = 0
        with pytest.raises(bag.BagError, match="No space left"):
            for i in range(100000):
                w.write_message("/x", {"data": f"{i:08d}" * 16}, T0 + i)
                if i % 20 == 19:
                    w.flush()
                    written = i + 1
        w.abort()
        got = [m.data for _, m in bag.BagReader(disk / "b").messages()]
        assert len(got) >= written > 0
        assert got == [f"{i:08d}" * 16 for i in range(len(got))]
    finally:
        subprocess.run(["umount", "-l", str(disk)], check=False)


def test_crash_after_splits_reads_every_file(tmp_path):
    """A crash with several files, metadata.yaml older than the newest: nothing flushed is lost."""
    path = tmp_path / "split"
    w = write_sample(path, 0, chunk_size=1024, split_size=3000, flush_period=1e9, metadata_period=1e9)
    for i in range(300):
        w.write_message("/drone_0/recharge_cmd", {"data": float(i)}, T0 + i)
        if i % 25 == 24:
            w.flush()
    assert len(w.files) >= 3
    # no close(): the last file has no footer, and metadata.yaml may not list it
    got = [m.data for _, m in bag.BagReader(path).messages()]
    assert got == [float(i) for i in range(300)]
    assert bag.recover(path) == [path / w.files[-1].path]
    with RosbagsReader(path) as r:
        assert r.message_count == 300
        assert [TYPESTORE.deserialize_cdr(raw, c.msgtype).data for c, _, raw in r.messages()] == got
    w.abort()
