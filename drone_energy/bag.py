"""rosbag2-compatible MCAP bags without ROS: write, read back, recover.

A bag is a directory in the layout of rosbag2 (storage `mcap`, metadata
version 9): `NAME_0.mcap`, `NAME_1.mcap`, ... and `metadata.yaml`. Each file
follows the MCAP ROS 2 profile: header profile `ros2`, schemas `ros2msg` with
their dependencies (read from the `.msg` files of the ament share directory,
so no ROS import is needed), CDR message data, and channel metadata
`offered_qos_profiles` (rosbag2's YAML).

Reading: a finished file through mcap's public seeking reader (`make_reader`,
its summary and chunk index, CRCs checked); a file a crash left without a
footer record by record (`StreamReader`, up to the first torn record);
messages decoded by mcap_ros2's `DecoderFactory` from the stored schema.
rosbag2's other storage, sqlite3 (`.db3`, the default before Iron and still a
`ros2 bag record -s sqlite3` choice), is read too, through the standard
library's sqlite3: its `topics` and `messages` tables, the definitions from its
`message_definitions` table (schema 4, Iron and later) or, in older bags that
lack it, from the installed `.msg` files. Only MCAP is written.

Durability: messages go into chunks; `flush()` closes the open chunk, writes
it and fsyncs (metadata.yaml is replaced atomically every few seconds). After a crash (kill -9)
every message of a flushed chunk is readable by `BagReader`, which tolerates a
file cut in the middle of a record, and `recover()` rewrites such files with
a summary and footer so that other readers (rosbags, `ros2 bag`) accept them.

The writer is single-threaded: callers serialize their calls.

Size (over 450 lines): the writer, the metadata, the finished-file reader and the torn-file
recovery share the record layout and the file scan; split, each would re-derive them.
"""

from __future__ import annotations

import io
import json
import math
import os
import re
import shutil
import sqlite3
import time
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import EndOfFile
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import MCAP0_MAGIC as MAGIC
from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter
from mcap_ros2.decoder import DecoderFactory

from drone_energy.config import package_share
from drone_energy.errors import DroneEnergyError

METADATA = "metadata.yaml"
ROSBAG2_VERSION = 9
SEPARATOR = "=" * 80
#: One second in nanoseconds.
SEC = 1_000_000_000
#: rmw's "infinite" duration, as rosbag2 writes it.
INFINITE = {"sec": 9223372036, "nsec": 854775807}

_PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}


class BagError(DroneEnergyError):
    """A bag cannot be written or read (bad path, full disk, corrupt file)."""


# --------------------------------------------------------------------------- QoS


@dataclass(frozen=True)
class Qos:
    """One publisher's offered QoS, in rosbag2's metadata form (enum names lower-case)."""

    reliability: str = "reliable"
    durability: str = "volatile"
    history: str = "keep_last"
    depth: int = 10
    deadline: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    lifespan: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    liveliness: str = "automatic"
    liveliness_lease_duration: tuple[int, int] = (INFINITE["sec"], INFINITE["nsec"])
    avoid_ros_namespace_conventions: bool = False

    def to_dict(self) -> dict[str, Any]:
        def dur(v: tuple[int, int]) -> dict[str, int]:
            return {"sec": int(v[0]), "nsec": int(v[1])}

        return {
            "history": self.history,
            "depth": int(self.depth),
            "reliability": self.reliability,
            "durability": self.durability,
            "deadline": dur(self.deadline),
            "lifespan": dur(self.lifespan),
            "liveliness": self.liveliness,
            "liveliness_lease_duration": dur(self.liveliness_lease_duration),
            "avoid_ros_namespace_conventions": bool(self.avoid_ros_namespace_conventions),
        }


SENSOR_DATA_QOS = Qos(reliability="best_effort", depth=5)


def qos_yaml(profiles: Iterable[Qos]) -> str:
    """The `offered_qos_profiles` channel metadata string."""
    items = [q.to_dict() for q in profiles]
    return yaml.safe_dump(items, default_flow_style=False, sort_keys=False).strip() if items else ""


# --------------------------------------------------------------------------- schemas


def _msg_file(msgtype: str, ext: str = "msg") -> Path:
    pkg, kind, name = _split_type(msgtype)
    share = package_share(pkg)
    f = share / kind / f"{name}.{ext}"
    if not f.is_file():
        raise BagError(f"{msgtype}: no {kind}/{name}.{ext} in {share} (share/{pkg} from the ament index, "
                       "else under sys.prefix)")
    return f


def _split_type(msgtype: str) -> tuple[str, str, str]:
    parts = msgtype.split("/")
    if len(parts) == 2:
        return parts[0], "msg", parts[1]
    if len(parts) == 3:
        return parts[0], parts[1], parts[2]
    raise BagError(f"{msgtype!r}: a message type is pkg/msg/Type")


def _field_types(text: str, package: str) -> list[str]:
    """Non-primitive field types of a .msg text, as pkg/msg/Type."""
    deps: list[str] = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        tokens = line.split()
        if len(tokens) < 2 or "=" in tokens[1] or (len(tokens) > 2 and tokens[2].startswith("=")):
            continue  # a constant
        base = re.sub(r"\[.*\]$", "", tokens[0])
        base = re.sub(r"<=\d+$", "", base)
        if base in _PRIMITIVES:
            continue
        if "/" not in base:
            base = f"{package}/{base}"
        pkg, _, name = _split_type(base)
        full = f"{pkg}/msg/{name}"
        if full not in deps:
            deps.append(full)
    return deps


def message_definition(msgtype: str) -> str:
    """The ros2msg schema text: the type's .msg, then every dependency after a separator."""
    pkg, kind, name = _split_type(msgtype)
    top = _msg_file(msgtype).read_text()
    parts = [top.rstrip("\n")]
    seen = {f"{pkg}/{kind}/{name}"}
    queue = _field_types(top, pkg)
    while queue:
        dep = queue.pop(0)
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_file(dep).read_text()
        parts.append(f"{SEPARATOR}\nMSG: {dep}\n{text.rstrip(chr(10))}")
        queue.extend(_field_types(text, dep.split("/")[0]))
    return "\n".join(parts) + "\n"


def type_hash(msgtype: str) -> str:
    """The RIHS01 type description hash from the share's .json (empty if absent)."""
    try:
        data = json.loads(_msg_file(msgtype, "json").read_text())
    except (BagError, OSError, ValueError):
        return ""
    full = "/".join(_split_type(msgtype))
    for item in data.get("type_hashes", []):
        if item.get("type_name") == full:
            return str(item.get("hash_string", ""))
    return ""


# --------------------------------------------------------------------------- writer


@dataclass
class _Topic:
    name: str
    msgtype: str
    definition: str
    qos: tuple[Qos, ...]
    hash: str
    count: int = 0
    encoder: Any = None


@dataclass
class FileStats:
    path: str
    count: int = 0
    start: int | None = None
    end: int | None = None

    def add(self, t: int) -> None:
        self.count += 1
        self.start = t if self.start is None else min(self.start, t)
        self.end = t if self.end is None else max(self.end, t)


class BagWriter:
    """Write a rosbag2 bag directory of MCAP files.

    path: the bag directory (created; it must not exist or be empty).
    chunk_size: bytes of uncompressed messages per chunk before it is written.
    flush_period: seconds; `write` flushes when the last flush is older (0: every message).
    split_size: bytes per file before a new one is started (None: no limit).
    split_duration: seconds of log time per file (None: no limit).
    min_free: bytes that must be free on the file system at start.
    metadata_period: seconds between metadata.yaml refreshes at flushes (also at splits and close).
    """

    def __init__(
        self,
        path: str | Path,
        *,
        chunk_size: int = 256 * 1024,
        compression: str = "zstd",
        flush_period: float = 0.5,
        split_size: int | None = None,
        split_duration: float | None = None,
        min_free: int = 16 * 1024 * 1024,
        custom_data: Mapping[str, str] | None = None,
        metadata_period: float = 5.0,
    ) -> None:
        self.path = Path(path)
        self.chunk_size = int(chunk_size)
        comp = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4, "none": CompressionType.NONE, "": CompressionType.NONE}
        if compression not in comp:
            raise BagError(f"compression must be one of zstd, lz4, none (got {compression!r})")
        self.compression = comp[compression]
        self.flush_period = float(flush_period)
        self.split_size = split_size
        self.split_duration = split_duration
        self.custom_data = {str(k): str(v) for k, v in (custom_data or {}).items()}
        self.metadata_period = float(metadata_period)
        self._last_metadata = -math.inf
        self.topics: dict[str, _Topic] = {}
        self.files: list[FileStats] = []
        self._closed = False
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._prepare_dir(min_free)
        self._open_file()
        self._last_flush = time.monotonic()
        self.flushes = 0

    # -- set-up

    def _prepare_dir(self, min_free: int) -> None:
        p = self.path
        try:
            if p.exists() and (not p.is_dir() or any(p.iterdir())):
                raise BagError(f"{p}: output exists and is not an empty directory (choose a new bag path)")
            p.mkdir(parents=True, exist_ok=True)
            probe = p / ".write-test"
            with open(probe, "wb") as f:
                f.write(b"x")
                f.flush()
                os.fsync(f.fileno())
            probe.unlink()
        except BagError:
            raise
        except OSError as exc:
            raise BagError(f"{p}: cannot write the bag here ({exc.strerror or exc})") from None
        free = shutil.disk_usage(p).free
        if free < min_free:
            raise BagError(f"{p}: only {free / 2**20:.1f} MiB free on this file system, need at least {min_free / 2**20:.1f} MiB")

    def _open_file(self) -> None:
        name = f"{self.path.name}_{len(self.files)}.mcap"
        try:
            self._stream = open(self.path / name, "wb")  # noqa: SIM115 - closed in _close_file
        except OSError as exc:
            raise BagError(f"{self.path / name}: cannot create ({exc.strerror or exc})") from None
        self._mcap = McapWriter(self._stream, chunk_size=self.chunk_size, compression=self.compression)
        self._mcap.start(profile="ros2", library="drone_energy.bag")
        self._mcap.add_metadata("ROS_DISTRO", {"ROS_DISTRO": "jazzy"})  # as rosbag2's MCAP plugin writes it
        self._channels = {}
        self._schemas = {}
        self.files.append(FileStats(name))
        for topic in self.topics.values():
            self._register(topic)
        self._sync()

    def _register(self, t: _Topic) -> None:
        if t.msgtype not in self._schemas:
            self._schemas[t.msgtype] = self._mcap.register_schema(t.msgtype, "ros2msg", t.definition.encode())
        meta = {"offered_qos_profiles": qos_yaml(t.qos)}
        if t.hash:
            meta["topic_type_hash"] = t.hash
        self._channels[t.name] = self._mcap.register_channel(t.name, "cdr", self._schemas[t.msgtype], meta)

    def add_topic(self, topic: str, msgtype: str, qos: Iterable[Qos] = (Qos(),), definition: str | None = None) -> None:
        """Declare a topic before writing to it (a repeat with the same type is a no-op)."""
        if topic in self.topics:
            if self.topics[topic].msgtype != msgtype:
                raise BagError(f"{topic}: already recorded as {self.topics[topic].msgtype}, not {msgtype}")
            return
        pkg, kind, name = _split_type(msgtype)
        msgtype = f"{pkg}/{kind}/{name}"
        t = _Topic(topic, msgtype, definition or message_definition(msgtype), tuple(qos), type_hash(msgtype))
        self.topics[topic] = t
        self._register(t)

    # -- writing

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None) -> None:
        """Append one CDR-serialized message (times in ns since the epoch)."""
        t = self.topics.get(topic)
        if t is None:
            raise BagError(f"{topic}: not declared (call add_topic first)")
        if self._should_split(log_time):
            self._split()
        try:
            sent = log_time if publish_time is None else publish_time
            self._mcap.add_message(self._channels[topic], log_time, bytes(data), sent)
        except OSError as exc:
            raise BagError(f"{self.path}: write failed ({exc.strerror or exc})") from None
        t.count += 1
        self.files[-1].add(log_time)
        if time.monotonic() - self._last_flush >= self.flush_period:
            self.flush()

    def write_message(self, topic: str, message: Any, log_time: int, publish_time: int | None = None) -> None:
        """Serialize a message (dict or object with the fields) to CDR and append it."""
        t = self.topics.get(topic)
        if t is None:
            raise BagError(f"{topic}: not declared (call add_topic first)")
        if t.encoder is None:
            from mcap_ros2._dynamic import serialize_dynamic

            t.encoder = serialize_dynamic(t.msgtype, t.definition)[t.msgtype]
        self.write(topic, t.encoder(message), log_time, publish_time)

    def _should_split(self, log_time: int) -> bool:
        f = self.files[-1]
        if f.count == 0:
            return False
        if self.split_duration is not None and f.start is not None and log_time - f.start >= self.split_duration * SEC:
            return True
        return self.split_size is not None and self._stream.tell() >= self.split_size

    def _split(self) -> None:
        self._close_file()
        self._open_file()
        self.write_metadata()

    def flush(self) -> None:
        """Write the open chunk and fsync: every message so far survives a crash.

        metadata.yaml is refreshed at most every `metadata_period` seconds (rendering
        it for hundreds of topics costs more than the chunk); readers and `recover`
        do not need it to be current.
        """
        try:
            self._mcap.flush()
            self._sync()
            if time.monotonic() - self._last_metadata >= self.metadata_period:
                self.write_metadata()
        except OSError as exc:
            raise BagError(f"{self.path}: flush failed ({exc.strerror or exc})") from None
        self._last_flush = time.monotonic()
        self.flushes += 1

    def _sync(self) -> None:
        self._stream.flush()
        os.fsync(self._stream.fileno())

    def _close_file(self) -> None:
        # rosbag2 keeps a copy of the bag metadata inside each file.
        info = yaml.safe_dump(self._metadata()["rosbag2_bagfile_information"])
        self._mcap.add_metadata("rosbag2", {"serialized_metadata": info})
        self._mcap.finish()
        self._sync()
        self._stream.close()

    def close(self) -> None:
        """Finish the current file (summary, footer) and write the final metadata.yaml."""
        if self._closed:
            return
        self._closed = True
        try:
            self._close_file()
            self.write_metadata()
        except OSError as exc:
            self.abort()
            raise BagError(f"{self.path}: finishing the bag failed ({exc.strerror or exc})") from None

    def abort(self) -> None:
        """Close the file without finishing it (after a write failure); flushed data stays readable."""
        self._closed = True
        try:
            self._stream.close()
        except OSError:
            pass

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    # -- metadata

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self.topics.values())

    def _metadata(self) -> dict[str, Any]:
        return build_metadata(
            [(t.name, t.msgtype, t.qos, t.hash, t.count) for t in self.topics.values()],
            self.files,
            self.custom_data,
        )

    def write_metadata(self) -> None:
        write_metadata_file(self.path, self._metadata())
        self._last_metadata = time.monotonic()


def build_metadata(
    topics: Iterable[tuple[str, str, Iterable[Qos] | str, str, int]],
    files: list[FileStats],
    custom_data: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """rosbag2 metadata (version 9) for these topics and files."""
    starts = [f.start for f in files if f.start is not None]
    ends = [f.end for f in files if f.end is not None]
    start = min(starts) if starts else 0
    end = max(ends) if ends else 0

    def qos_list(q: Iterable[Qos] | str) -> Any:
        return yaml.safe_load(q) or [] if isinstance(q, str) else [x.to_dict() for x in q]

    info = {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": end - start},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.count for f in files),
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": name,
                    "type": msgtype,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": qos_list(qos),
                    "type_description_hash": h,
                },
                "message_count": count,
            }
            for name, msgtype, qos, h, count in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [
            {
                "path": f.path,
                "starting_time": {"nanoseconds_since_epoch": f.start or 0},
                "duration": {"nanoseconds": (f.end or 0) - (f.start or 0)},
                "message_count": f.count,
            }
            for f in files
        ],
        "custom_data": dict(custom_data or {}),
        "ros_distro": "jazzy",
    }
    return {"rosbag2_bagfile_information": info}


def write_metadata_file(path: Path, data: dict[str, Any]) -> None:
    """Atomically replace metadata.yaml (a crash leaves the old or the new one)."""
    dumper = getattr(yaml, "CSafeDumper", yaml.SafeDumper)
    text = yaml.dump(data, Dumper=dumper, default_flow_style=False, sort_keys=False)
    tmp = path / (METADATA + ".tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path / METADATA)


# --------------------------------------------------------------------------- reader


@dataclass(frozen=True)
class Record:
    """One message as stored: topic, type, times (ns) and CDR bytes."""

    topic: str
    msgtype: str
    log_time: int
    publish_time: int
    data: bytes
    definition: str = field(repr=False, default="")
    qos: str = field(repr=False, default="")


@dataclass
class _FileScan:
    path: Path
    schemas: dict[int, Schema]
    channels: dict[int, Channel]
    messages: list[Message]
    finished: bool  # has a footer
    error: str  # why the scan stopped early ("" if it did not)
    metadata: dict[str, dict[str, str]]


def _scan_file(path: Path) -> _FileScan:
    """Every message of a file: a finished one through its index, an unfinished one record by record."""
    if path.suffix == ".db3":
        return _scan_sqlite(path)
    try:
        with open(path, "rb") as f:
            indexed = _read_indexed(path, f)
    except OSError as exc:
        raise BagError(f"{path}: cannot read ({exc.strerror or exc})") from None
    return indexed if indexed is not None else _scan_stream(path)


def _read_indexed(path: Path, f: Any) -> _FileScan | None:
    """A finished file (footer and summary) through mcap's public seeking reader; None if it has no summary."""
    try:
        reader = make_reader(f, validate_crcs=True)
        header = reader.get_header()
        summary = reader.get_summary()
    except Exception:  # noqa: BLE001 - no readable summary (a crash): the stream scan takes over
        return None
    if header.profile != "ros2":
        raise BagError(f"{path}: MCAP profile is {header.profile!r}, not ros2")
    if summary is None:
        return None
    try:
        messages = [m for _, _, m in reader.iter_messages(log_time_order=True)]
        metadata = {rec.name: dict(rec.metadata) for rec in reader.iter_metadata()}
    except Exception:  # noqa: BLE001 - an index that does not match the data: read it record by record
        return None
    return _FileScan(path, dict(summary.schemas), dict(summary.channels), messages, True, "", metadata)


def _scan_stream(path: Path) -> _FileScan:
    """Every record up to the end, or up to the first incomplete or corrupt one (a file a crash left open)."""
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    metadata: dict[str, dict[str, str]] = {}
    finished = False
    error = ""
    with open(path, "rb") as f:
        data = f.read()
    stream = io.BytesIO(data)
    try:
        reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
        for rec in reader.records:
            if isinstance(rec, Header):
                if rec.profile != "ros2":
                    raise BagError(f"{path}: MCAP profile is {rec.profile!r}, not ros2")
            elif isinstance(rec, Chunk):
                # A chunk is taken whole or not at all (its CRC is checked).
                for inner in breakup_chunk(rec, validate_crc=True):
                    _take(inner, schemas, channels, messages)
            elif isinstance(rec, Footer):
                finished = True
            elif isinstance(rec, Metadata):
                metadata[rec.name] = dict(rec.metadata)
            else:
                _take(rec, schemas, channels, messages)
    except BagError:
        raise
    except EndOfFile:
        # The reader needed more bytes than the file has: the last record is torn.
        if not finished and len(data) > len(MAGIC):
            error = f"torn record at the end of {len(data)} bytes"
    except Exception as exc:  # noqa: BLE001 - any decoding failure ends the readable part
        error = f"{type(exc).__name__}: {exc}" if str(exc) else type(exc).__name__
    messages.sort(key=lambda m: m.log_time)
    return _FileScan(path, schemas, channels, messages, finished, error, metadata)


def _scan_sqlite(path: Path) -> _FileScan:
    """A rosbag2 sqlite3 file as the scan of an MCAP file: its topics as schemas and channels, its rows as messages.

    sqlite3 commits whole transactions, so a file a crash left behind is still finished (its rows are all there)."""
    if not path.is_file():
        raise BagError(f"{path}: no such file")
    try:
        db = sqlite3.connect(f"file:{path}?mode=ro", uri=True)
    except sqlite3.Error as exc:
        raise BagError(f"{path}: cannot open as sqlite3 ({exc})") from None
    try:
        tables = {r[0] for r in db.execute("SELECT name FROM sqlite_master WHERE type = 'table'")}
        if not {"topics", "messages"} <= tables:
            raise BagError(f"{path}: not a rosbag2 sqlite3 bag (no topics/messages tables)")
        stored: dict[str, str] = {}
        if "message_definitions" in tables:  # schema 4 (Iron+): the recording machine's own definitions
            for msgtype, encoding, text in db.execute(
                    "SELECT topic_type, encoding, encoded_message_definition FROM message_definitions"):
                if encoding == SchemaEncoding.ROS2 and text:
                    stored[msgtype] = text
        columns = {r[1] for r in db.execute("PRAGMA table_info(topics)")}
        qos_column = "offered_qos_profiles" if "offered_qos_profiles" in columns else "''"
        schemas: dict[int, Schema] = {}
        channels: dict[int, Channel] = {}
        for tid, name, msgtype, fmt, qos in db.execute(
                f"SELECT id, name, type, serialization_format, {qos_column} FROM topics"):
            if fmt != MessageEncoding.CDR:
                raise BagError(f"{path}: topic {name} is serialized as {fmt!r}, not cdr")
            text = stored.get(msgtype)
            if text is None:
                try:
                    text = message_definition(msgtype)
                except DroneEnergyError as exc:
                    raise BagError(f"{path}: topic {name}: the bag has no definition of {msgtype} and "
                                   f"this machine neither ({exc})") from None
            schemas[tid] = Schema(id=tid, name=msgtype, encoding=SchemaEncoding.ROS2, data=text.encode())
            channels[tid] = Channel(id=tid, topic=name, message_encoding=MessageEncoding.CDR, schema_id=tid,
                                    metadata={"offered_qos_profiles": qos or ""})
        messages = [Message(channel_id=tid, sequence=0, log_time=t, publish_time=t, data=bytes(data))
                    for tid, t, data in db.execute("SELECT topic_id, timestamp, data FROM messages ORDER BY timestamp")]
    except sqlite3.Error as exc:
        raise BagError(f"{path}: unreadable sqlite3 bag ({exc})") from None
    finally:
        db.close()
    return _FileScan(path, schemas, channels, messages, True, "", {})


def _take(rec: object, schemas: dict, channels: dict, messages: list) -> None:
    if isinstance(rec, Schema):
        schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        channels[rec.id] = rec
    elif isinstance(rec, Message):
        messages.append(rec)


def bag_files(path: str | Path) -> list[Path]:
    """The storage files of a bag (MCAP or sqlite3): metadata.yaml's list, plus later files a crash left unlisted."""
    p = Path(path)
    if p.is_file():
        return [p]
    if not p.is_dir():
        raise BagError(f"{p}: no such bag (a directory with {METADATA}, or an .mcap or .db3 file)")
    listed: list[Path] = []
    meta = p / METADATA
    if meta.is_file():
        try:
            info = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"]
            listed = [p / Path(x).name for x in info.get("relative_file_paths", [])]
        except (yaml.YAMLError, KeyError, TypeError) as exc:
            raise BagError(f"{meta}: not rosbag2 metadata ({exc})") from None
    def index(f: Path) -> tuple[int, str]:
        m = re.search(r"_(\d+)\.(mcap|db3)$", f.name)
        return (int(m.group(1)) if m else -1, f.name)

    extra = sorted((f for f in [*p.glob("*.mcap"), *p.glob("*.db3")] if f not in listed), key=index)
    files = [f for f in listed if f.exists()] + extra
    if not files:
        raise BagError(f"{p}: no .mcap or .db3 files in the bag")
    return files


class BagReader:
    """Read every stored message of a bag (directory or single .mcap), in log-time order per file.

    Files cut short by a crash are read up to their last complete chunk;
    `incomplete` names them (run `recover` to finish them for other readers).
    """

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)
        self.scans = [_scan_file(f) for f in bag_files(self.path)]

    @property
    def incomplete(self) -> list[Path]:
        return [s.path for s in self.scans if not s.finished]

    @property
    def topics(self) -> dict[str, str]:
        """topic -> message type."""
        out: dict[str, str] = {}
        for s in self.scans:
            for ch in s.channels.values():
                out.setdefault(ch.topic, s.schemas[ch.schema_id].name if ch.schema_id in s.schemas else "")
        return out

    def records(self, topics: Iterable[str] | None = None) -> Iterator[Record]:
        wanted = set(topics) if topics is not None else None
        for s in self.scans:
            for m in s.messages:  # in log-time order (sorted when read)
                ch = s.channels.get(m.channel_id)
                if ch is None or (wanted is not None and ch.topic not in wanted):
                    continue
                schema = s.schemas.get(ch.schema_id)
                yield Record(
                    ch.topic,
                    schema.name if schema else "",
                    m.log_time,
                    m.publish_time,
                    m.data,
                    schema.data.decode() if schema else "",
                    ch.metadata.get("offered_qos_profiles", ""),
                )

    def messages(self, topics: Iterable[str] | None = None) -> Iterator[tuple[Record, Any]]:
        """(record, decoded message) pairs, decoded from the stored schema by mcap_ros2's DecoderFactory."""
        factory = DecoderFactory()
        decoders: dict[tuple[str, str], Any] = {}
        for r in self.records(topics):
            key = (r.msgtype, r.definition)
            if key not in decoders:
                # The factory caches by schema id, which differs per file: one Schema per (type, text).
                schema = Schema(id=len(decoders) + 1, name=r.msgtype, encoding=SchemaEncoding.ROS2,
                                data=r.definition.encode())
                decoder = factory.decoder_for(MessageEncoding.CDR, schema)
                if decoder is None:
                    raise BagError(f"{r.topic}: no ROS 2 decoder for type {r.msgtype!r}")
                decoders[key] = decoder
            yield r, decoders[key](r.data)

    def count(self) -> dict[str, int]:
        out: dict[str, int] = {}
        for r in self.records():
            out[r.topic] = out.get(r.topic, 0) + 1
        return out


def recover(path: str | Path) -> list[Path]:
    """Rewrite the bag's unfinished MCAP files with a summary and footer, and rebuild metadata.yaml.

    Keeps every complete chunk; drops the torn tail. Returns the files rewritten.
    """
    p = Path(path)
    if not p.is_dir():
        raise BagError(f"{p}: recover works on a bag directory")
    fixed: list[Path] = []
    if any(f.suffix == ".db3" for f in bag_files(p)):
        return fixed  # sqlite3 commits whole transactions: its files need no recovery, nor new metadata
    scans = [_scan_file(f) for f in bag_files(p)]
    for s in scans:
        if s.finished:
            continue
        tmp = s.path.with_suffix(".mcap.recover")
        with open(tmp, "wb") as out:
            w = McapWriter(out, compression=CompressionType.ZSTD)
            w.start(profile="ros2", library="drone_energy.bag recover")
            schema_ids = {sid: w.register_schema(sc.name, sc.encoding, sc.data) for sid, sc in s.schemas.items()}
            chan_ids = {cid: w.register_channel(ch.topic, ch.message_encoding, schema_ids.get(ch.schema_id, 0), ch.metadata)
                        for cid, ch in s.channels.items()}
            for m in s.messages:
                if m.channel_id in chan_ids:
                    w.add_message(chan_ids[m.channel_id], m.log_time, m.data, m.publish_time, m.sequence)
            w.finish()
            out.flush()
            os.fsync(out.fileno())
        os.replace(tmp, s.path)
        fixed.append(s.path)
    _rebuild_metadata(p)
    return fixed


def _rebuild_metadata(p: Path) -> None:
    reader = BagReader(p)
    files: list[FileStats] = []
    topics: dict[str, list] = {}
    old_custom: dict[str, str] = {}
    meta = p / METADATA
    if meta.is_file():
        try:
            old_custom = yaml.safe_load(meta.read_text())["rosbag2_bagfile_information"].get("custom_data") or {}
        except (yaml.YAMLError, KeyError, TypeError):
            old_custom = {}
    for s in reader.scans:
        fs = FileStats(s.path.name)
        for ch in s.channels.values():
            if ch.topic not in topics:
                sc = s.schemas.get(ch.schema_id)
                topics[ch.topic] = [ch.topic, sc.name if sc else "", ch.metadata.get("offered_qos_profiles", ""),
                                    ch.metadata.get("topic_type_hash", ""), 0]
        for m in s.messages:
            ch = s.channels.get(m.channel_id)
            if ch is None:
                continue
            fs.add(m.log_time)
            topics[ch.topic][4] += 1
        files.append(fs)
    write_metadata_file(p, build_metadata([tuple(v) for v in topics.values()], files, old_custom))
