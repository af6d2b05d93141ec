"""Recorder node: writes topics to a rosbag2-compatible MCAP file (rosbag2 is not on PyPI).

Messages are taken as serialized CDR straight from DDS (``raw=True``), so what is stored is
byte for byte what crossed the wire; each channel carries the ``ros2msg`` schema built from the
installed ``.msg`` files under rosbag2's name (``hopper_msgs/msg/ServoStates``), and the file
ends with rosbag2's ``serialized_metadata``, so ``ros2 bag``, Foxglove, ``mcap_ros2`` and
``rosbags`` read it as they read a bag recorded by ``ros2 bag record -s mcap``.

Records survive a power cut: a chunk is closed after ``chunk_duration_s`` (steady clock) and
written, flushed and fsync'd, so a ``kill -9`` loses at most the chunk being filled (about a
second). Such a file has no summary and most readers refuse it;

    python -m hopper_bringup.recorder recover IN.mcap OUT.mcap

rewrites every complete chunk into a valid file with its summary.
"""

from __future__ import annotations

import io
import os
import re
import struct
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any

import yaml
from ament_index_python.packages import get_package_share_directory
from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import Channel, Chunk, Header, Message, Schema
from mcap.stream_reader import breakup_chunk
from mcap.writer import CompressionType, Writer
from rclpy.clock import Clock, ClockType

from hopper_core.config import check, param
from hopper_core.errors import ConfigError
from hopper_ros.msgconv import message_class
from hopper_ros.node import Node
from hopper_ros.parameters import declare_config
from hopper_ros.runner import run

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
}  # fmt: skip
SEPARATOR = "=" * 80
MCAP_MAGIC = b"\x89MCAP0\r\n"


def _msg_file(type_name: str) -> Path:
    package, _, name = type_name.partition("/msg/")
    return Path(get_package_share_directory(package)) / "msg" / f"{name}.msg"


def message_definition(type_name: str) -> str:
    """The ``ros2msg`` schema text of ``pkg/msg/Type``: its .msg file, then every dependency."""
    order: list[str] = []
    texts: dict[str, str] = {}

    def visit(full: str) -> None:
        if full in texts:
            return
        text = _msg_file(full).read_text(encoding="utf-8")
        texts[full] = text
        package = full.split("/", maxsplit=1)[0]
        for line in text.splitlines():
            code = line.split("#", 1)[0].strip()
            if not code or "=" in code.split()[0] or len(code.split()) < 2:
                continue
            field_type = re.sub(r"\[.*\]$", "", code.split()[0]).split("<=")[0]
            if field_type in PRIMITIVES:
                continue
            if "/" in field_type:
                dep_pkg, dep_name = field_type.split("/")[0], field_type.split("/")[-1]
            else:
                dep_pkg, dep_name = package, field_type
            dep = f"{dep_pkg}/msg/{dep_name}"
            if dep not in order:
                order.append(dep)
            visit(dep)

    visit(type_name)
    parts = [texts[type_name]]
    for dep in order:
        parts.append(f"{SEPARATOR}\nMSG: {dep.replace('/msg/', '/')}\n{texts[dep]}")
    return "\n".join(parts)


#: rosbag2's bag-file version written in ``serialized_metadata`` (Jazzy and Kilted write 9).
ROSBAG2_VERSION = 9


#: Messages each subscription holds while the executor is busy (a chunk's fsync on a slow disk):
#: a reader's KEEP_LAST history overwrites its oldest sample when full, so at ``hopper/state``'s
#: 100 Hz of wall time with the sim at 4x a depth of 50 loses a message to a 0.5 s stall
#: (suspected in one CI run: the bag of a one-hop mission had no LANDING state).
#: Raw CDR, so a full queue of the largest stream is well under a megabyte.
RECORD_DEPTH = 1000


@dataclass
class TopicStats:
    """What :func:`rosbag2_metadata` needs to know about one channel."""

    topic: str
    type_name: str
    count: int = 0


def rosbag2_metadata(file_name: str, topics: list[TopicStats], start_ns: int, end_ns: int) -> str:
    """rosbag2's ``metadata.yaml`` content, as its MCAP plugin stores it in the file itself."""
    total = sum(t.count for t in topics)
    start = start_ns if total else 0
    duration = end_ns - start_ns if total else 0
    info = {
        "version": ROSBAG2_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {
                "topic_metadata": {
                    "name": t.topic,
                    "type": t.type_name,
                    "serialization_format": "cdr",
                    "offered_qos_profiles": "",
                    "type_description_hash": "",
                },
                "message_count": t.count,
            }
            for t in topics
        ],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [
            {
                "path": file_name,
                "starting_time": {"nanoseconds_since_epoch": start},
                "duration": {"nanoseconds": duration},
                "message_count": total,
            }
        ],
        "custom_data": {},
        "ros_distro": os.environ.get("ROS_DISTRO", "kilted"),
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)


def _sync(stream: IO[bytes]) -> None:
    stream.flush()
    os.fsync(stream.fileno())


class McapBag:
    """An MCAP file laid out as rosbag2 writes it: ros2 profile, ros2msg schemas, CDR messages.

    :meth:`sync` closes the chunk in progress and makes it durable (flush + fsync); the caller
    decides when (the recorder: every ``chunk_duration_s``). ``chunk_bytes`` bounds a chunk's
    size as well, for bursts.
    """

    def __init__(
        self,
        stream: IO[bytes],
        file_name: str = "",
        chunk_bytes: int = 4 * 1024 * 1024,
        library: str = "hopper_bringup.recorder",
    ) -> None:
        self._stream = stream
        self._file_name = file_name
        self._writer = Writer(stream, chunk_size=chunk_bytes, compression=CompressionType.ZSTD)
        self._writer.start(profile="ros2", library=library)
        self._channels: dict[str, int] = {}
        self._stats: dict[int, TopicStats] = {}
        self._sequence = 0
        self._pending = 0
        self._start_ns: int | None = None
        self._end_ns = 0
        self.count = 0
        self.syncs = 0

    def add_schema(self, type_name: str, definition: bytes) -> int:
        """Register the ``ros2msg`` schema of ``pkg/msg/Type``; returns its id."""
        return self._writer.register_schema(name=type_name, encoding="ros2msg", data=definition)

    def add_channel(
        self, topic: str, type_name: str, schema_id: int, metadata: dict[str, str] | None = None
    ) -> int:
        channel = self._writer.register_channel(
            topic=topic,
            message_encoding="cdr",
            schema_id=schema_id,
            metadata=metadata if metadata is not None else {"offered_qos_profiles": ""},
        )
        self._channels[topic] = channel
        self._stats[channel] = TopicStats(topic, type_name)
        return channel

    def add_topic(self, topic: str, type_name: str) -> None:
        schema = self.add_schema(type_name, message_definition(type_name).encode("utf-8"))
        self.add_channel(topic, type_name, schema)

    def write(self, topic: str, cdr: bytes, log_time_ns: int) -> None:
        self.write_channel(self._channels[topic], cdr, log_time_ns, log_time_ns)

    def write_channel(
        self, channel_id: int, data: bytes, log_time_ns: int, publish_time_ns: int
    ) -> None:
        self._writer.add_message(
            channel_id=channel_id,
            log_time=log_time_ns,
            publish_time=publish_time_ns,
            data=data,
            sequence=self._sequence,
        )
        self._sequence += 1
        self._pending += 1
        self.count += 1
        self._stats[channel_id].count += 1
        self._start_ns = log_time_ns if self._start_ns is None else min(self._start_ns, log_time_ns)
        self._end_ns = max(self._end_ns, log_time_ns)

    @property
    def pending(self) -> int:
        """Messages written since the last :meth:`sync` (lost if the power goes now)."""
        return self._pending

    def sync(self) -> bool:
        """Close the chunk in progress and fsync it; False when there was nothing to write."""
        if not self._pending:
            return False
        self._writer.flush()
        _sync(self._stream)
        self._pending = 0
        self.syncs += 1
        return True

    def close(self) -> None:
        """Write the last chunk, rosbag2's metadata and the summary; fsync."""
        self._writer.add_metadata(
            "rosbag2",
            {
                "serialized_metadata": rosbag2_metadata(
                    self._file_name,
                    list(self._stats.values()),
                    self._start_ns or 0,
                    self._end_ns,
                )
            },
        )
        self._writer.finish()
        _sync(self._stream)
        self._pending = 0


@dataclass
class Recovery:
    """What :func:`recover` found in a file that was never finished."""

    messages: int = 0
    chunks: int = 0
    lost_bytes: int = 0  # bytes after the last complete record (the torn chunk)
    reason: str = ""  # why reading stopped
    last_log_time_ns: int | None = None


def _records(data: bytes, start: int) -> Iterator[tuple[int, int, bytes]]:
    """(offset, opcode, body) of each complete top-level record from ``start``."""
    offset = start
    while offset + 9 <= len(data):
        opcode = data[offset]
        (length,) = struct.unpack_from("<Q", data, offset + 1)
        end = offset + 9 + length
        if end > len(data):
            return
        yield offset, opcode, data[offset + 9 : end]
        offset = end


def recover(src: Path, dst: Path) -> Recovery:
    """Rewrite every complete chunk of ``src`` (e.g. cut by ``kill -9``) into a valid ``dst``.

    Reads the data section record by record and stops at the first record that is torn,
    fails its CRC or does not parse; whatever came before it is kept, with its schemas and
    channels, and ``dst`` gets a fresh summary and rosbag2 metadata. A finished file is
    copied record for record, so recovering a good file is harmless.
    """
    data = src.read_bytes()
    if not data.startswith(MCAP_MAGIC):
        raise ValueError(f"{src} is not an MCAP file (bad magic)")
    report = Recovery()
    header: Header | None = None
    schemas: dict[int, Schema] = {}
    channels: dict[int, Channel] = {}
    messages: list[Message] = []
    consumed = len(MCAP_MAGIC)
    for offset, opcode, body in _records(data, len(MCAP_MAGIC)):
        stream = ReadDataStream(io.BytesIO(body))
        try:
            if opcode == Opcode.HEADER:
                header = Header.read(stream)
                records: list[Any] = []
            elif opcode == Opcode.CHUNK:
                records = breakup_chunk(Chunk.read(stream), validate_crc=True)
                report.chunks += 1
            elif opcode == Opcode.SCHEMA:
                records = [Schema.read(stream)]
            elif opcode == Opcode.CHANNEL:
                records = [Channel.read(stream)]
            elif opcode == Opcode.MESSAGE:
                records = [Message.read(stream, len(body))]
            elif opcode in (Opcode.DATA_END, Opcode.FOOTER):
                consumed = offset + 9 + len(body)
                report.reason = "finished file"
                break
            else:  # message indexes, metadata, attachments: rebuilt or not needed
                records = []
        except Exception as e:  # a torn or corrupt record ends the readable part
            report.reason = f"record at byte {offset} unreadable: {type(e).__name__}: {e}"
            break
        for record in records:
            if isinstance(record, Schema):
                schemas[record.id] = record
            elif isinstance(record, Channel):
                channels[record.id] = record
            elif isinstance(record, Message):
                messages.append(record)
        consumed = offset + 9 + len(body)
    else:
        report.reason = "end of data (torn or missing tail)"
    if header is None or header.profile != "ros2":
        raise ValueError(f"{src}: no ros2 MCAP header in its readable part")
    report.lost_bytes = len(data) - consumed if report.reason != "finished file" else 0

    dst.parent.mkdir(parents=True, exist_ok=True)
    with dst.open("wb") as out:
        bag = McapBag(out, file_name=dst.name, library=f"{header.library} (recovered)")
        schema_ids = {sid: bag.add_schema(s.name, s.data) for sid, s in sorted(schemas.items())}
        channel_ids = {
            cid: bag.add_channel(
                c.topic, schemas[c.schema_id].name, schema_ids[c.schema_id], c.metadata
            )
            for cid, c in sorted(channels.items())
            if c.schema_id in schemas
        }
        for m in messages:
            if m.channel_id in channel_ids:
                bag.write_channel(channel_ids[m.channel_id], m.data, m.log_time, m.publish_time)
                report.messages += 1
                last = report.last_log_time_ns
                report.last_log_time_ns = m.log_time if last is None else max(last, m.log_time)
        bag.close()
    return report


@dataclass(frozen=True)
class RecorderConfig:
    """What the recorder writes, where, and how much a power cut may lose."""

    topics: list[str] = param(
        ["servo/states", "board/state"],
        "",
        "topics to record (relative names resolve in the namespace)",
    )
    types: list[str] = param(
        ["hopper_msgs/msg/ServoStates", "hopper_msgs/msg/BoardState"],
        "",
        "message type of each entry of topics",
    )
    output_dir: str = param("out", "", "directory of the MCAP files")
    prefix: str = param("hopper", "", "file name prefix")
    chunk_duration_s: float = param(
        1.0,
        "s",
        "longest time a message waits in memory before its chunk is written and fsync'd "
        "(steady clock): what a power cut can lose",
        0.05,
        60.0,
    )

    def __post_init__(self) -> None:
        check(self)
        if len(self.topics) != len(self.types):
            raise ConfigError(
                f"topics ({len(self.topics)}) and types ({len(self.types)}) differ in length"
            )


class RecorderNode(Node):
    """Subscribes to ``topics`` (raw CDR) and writes them to ``<output_dir>/<prefix>-<time>.mcap``."""

    def __init__(self, **kwargs: Any) -> None:
        super().__init__("recorder", **kwargs)
        c = declare_config(self, RecorderConfig)
        topics, types = list(c.topics), list(c.types)
        output_dir, prefix = Path(c.output_dir), c.prefix
        # The file name is the one place a wall-clock date belongs: when the recording was made.
        self.path = output_dir / f"{prefix}-{time.strftime('%Y%m%d-%H%M%S')}.mcap"
        self._topics = [
            (self.resolve_topic_name(t), ty) for t, ty in zip(topics, types, strict=True)
        ]
        self._stream: IO[bytes] | None = None
        self._bag: McapBag | None = None
        # Chunks are bounded in wall time, not the node clock: a sim's /clock may stop or race.
        self._steady = Clock(clock_type=ClockType.STEADY_TIME)
        self._chunk_ns = int(c.chunk_duration_s * 1e9)
        self._chunk_opened_ns = 0
        self.create_timer(c.chunk_duration_s / 4, self._maybe_sync, clock=self._steady)
        for (resolved, type_name), topic in zip(self._topics, topics, strict=True):
            self.create_subscription(
                message_class(type_name),
                topic,
                lambda data, t=resolved: self._write(t, data),
                RECORD_DEPTH,
                raw=True,
            )

    def _write(self, topic: str, cdr: bytes) -> None:
        if self._bag is None:
            # Opened with the first message, not in the constructor: building the node (tests,
            # parameter checks) leaves nothing on disk.
            self.path.parent.mkdir(parents=True, exist_ok=True)
            self._stream = self.path.open("wb")
            self._bag = McapBag(self._stream, file_name=self.path.name)
            for resolved, type_name in self._topics:
                self._bag.add_topic(resolved, type_name)
            names = ", ".join(t for t, _ in self._topics)
            self.get_logger().info(f"recording {names} to {self.path}")
        if not self._bag.pending:
            self._chunk_opened_ns = self._steady.now().nanoseconds
        self._bag.write(topic, cdr, self.get_clock().now().nanoseconds)
        self._maybe_sync()

    def _maybe_sync(self) -> None:
        """Write and fsync the chunk in progress once it is ``chunk_duration_s`` old."""
        if self._bag is None or not self._bag.pending:
            return
        if self._steady.now().nanoseconds - self._chunk_opened_ns >= self._chunk_ns:
            self._bag.sync()

    def close(self) -> None:
        """Finish the file (index and summary); safe to call twice."""
        if self._bag is not None and self._stream is not None and not self._stream.closed:
            self._bag.close()
            self._stream.close()

    @property
    def recorded(self) -> int:
        """Messages written so far."""
        return 0 if self._bag is None else self._bag.count

    def summary(self) -> str:
        if self._bag is None:
            return "nothing recorded"
        return f"{self._bag.count} messages in {self.path}"

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def recover_main(argv: list[str]) -> int:
    """``recorder recover IN OUT``: see :func:`recover`."""
    if len(argv) != 2:
        print("usage: recorder recover IN.mcap OUT.mcap", file=sys.stderr)
        return 2
    src, dst = Path(argv[0]), Path(argv[1])
    if src.resolve() == dst.resolve():
        print("recorder recover: OUT must differ from IN", file=sys.stderr)
        return 2
    try:
        report = recover(src, dst)
    except (OSError, ValueError) as e:
        print(f"recorder recover: {e}", file=sys.stderr)
        return 1
    print(
        f"recovered {report.messages} messages from {report.chunks} chunks into {dst}; "
        f"{report.lost_bytes} bytes after the last complete record dropped ({report.reason})",
        flush=True,
    )
    return 0


def main(args: list[str] | None = None) -> None:
    argv = sys.argv[1:] if args is None else args
    if argv[:1] == ["recover"]:
        raise SystemExit(recover_main(argv[1:]))
    run(RecorderNode, args, summary=True)


if __name__ == "__main__":
    main()
