"""rosbag2 folders with MCAP storage: raw CDR with schemas written by `mcap`, read back (after a crash too), repaired, decoded."""

from __future__ import annotations

import os
import re
import sys
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterator

METADATA_FILE = "metadata.yaml"
BAG_VERSION = 8
"""rosbag2 metadata version written (Jazzy's: QoS as a YAML string, type hashes, ros_distro)."""
ROS_DISTRO = "jazzy"
COMPRESSIONS = ("none", "lz4", "zstd")
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
LIBRARY = "bionic-dog dog-record"
BUILTIN_TYPES = {"bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32", "uint32",
                 "int64", "uint64", "string", "wstring"}
SEPARATOR = "=" * 80


class BagError(ValueError):
    """A bag folder that is missing, not a rosbag2 MCAP bag, or unreadable."""


# --------------------------------------------------------------------- message definitions
def _definition_dirs() -> list[Path]:
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p] + [sys.prefix]
    return [Path(p) / "share" for p in prefixes]


def _msg_text(package: str, name: str) -> str:
    for share in _definition_dirs():
        path = share / package / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise BagError(f"no message definition {package}/msg/{name}.msg under {[str(d) for d in _definition_dirs()]}")


def _field_types(text: str, package: str) -> list[tuple[str, str]]:
    """(package, name) of each non-builtin field type in a .msg text, in order."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        if "=" in line and len(line.split("=", 1)[0].split()) == 2:
            continue  # a constant (always of a builtin type)
        kind = line.split()[0]
        base = re.split(r"[\[<]", kind, maxsplit=1)[0]
        if base in BUILTIN_TYPES:
            continue
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            parts = base.split("/")
            out.append((parts[0], parts[-1]))
        else:
            out.append((package, base))
    return out


def message_definition(type_name: str) -> str:
    """The ros2msg schema of `type_name` (pkg/msg/Type): its .msg text, then each type it uses, as rosbag2 writes it."""
    parts = type_name.split("/")
    if len(parts) != 3 or parts[1] != "msg":
        raise BagError(f"{type_name!r} is not a message type (package/msg/Type)")
    package, name = parts[0], parts[2]
    main = _msg_text(package, name)
    seen, order = {(package, name)}, []
    stack = list(reversed(_field_types(main, package)))
    while stack:
        dep = stack.pop()
        if dep in seen:
            continue
        seen.add(dep)
        text = _msg_text(*dep)
        order.append((dep, text))
        stack.extend(reversed(_field_types(text, dep[0])))
    pieces = [main.rstrip("\n")]
    for (pkg, msg), text in order:
        pieces.append(f"{SEPARATOR}\nMSG: {pkg}/{msg}\n{text.rstrip(chr(10))}")
    return "\n".join(pieces) + "\n"


# --------------------------------------------------------------------- writing
@dataclass
class TopicRecord:
    """One topic of a bag: its type, QoS, channel and count."""

    name: str
    type_name: str
    offered_qos_yaml: str = ""
    type_hash: str = ""
    channel_id: int = 0
    count: int = 0


@dataclass
class BagStats:
    """What a writer has written so far."""

    messages: int = 0
    bytes_in: int = 0
    start_ns: int = 0
    end_ns: int = 0
    per_topic: dict = field(default_factory=dict)


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


class BagWriter:
    """Writes a rosbag2 folder: `NAME_0.mcap` (chunked, each chunk on disk once closed) and `metadata.yaml`."""

    def __init__(self, folder, compression: str = "lz4", chunk_size_bytes: int = 512 * 1024, file_name: str = "") -> None:
        from mcap.writer import CompressionType, Writer

        if compression not in COMPRESSIONS:
            raise BagError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
        if chunk_size_bytes < 1024:
            raise BagError("the chunk size must be at least 1 KB")
        self.folder = Path(folder)
        if self.folder.exists() and (not self.folder.is_dir() or any(self.folder.iterdir())):
            raise BagError(f"{self.folder}: exists and is not an empty folder (a bag is never overwritten)")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.file = self.folder / (file_name or f"{self.folder.name}_0.mcap")
        self._stream = open(self.file, "wb")
        kind = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}[compression]
        self._mcap = Writer(self._stream, chunk_size=chunk_size_bytes, compression=kind)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self.topics: dict[str, TopicRecord] = {}
        self.stats = BagStats()
        self.closed = False
        self.write_metadata()

    def add_topic(self, name: str, type_name: str, offered_qos_yaml: str = "", type_hash: str = "") -> TopicRecord:
        """Register a topic (its schema once per type); messages on it can then be written."""
        if name in self.topics:
            return self.topics[name]
        if type_name not in self._schemas:
            self._schemas[type_name] = self._mcap.register_schema(type_name, SCHEMA_ENCODING,
                                                                   message_definition(type_name).encode())
        meta = {"offered_qos_profiles": offered_qos_yaml, "topic_type_hash": type_hash}
        channel = self._mcap.register_channel(name, MESSAGE_ENCODING, self._schemas[type_name], meta)
        record = TopicRecord(name, type_name, offered_qos_yaml, type_hash, channel)
        self.topics[name] = record
        return record

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message."""
        record = self.topics[topic]
        self._mcap.add_message(record.channel_id, log_time_ns, data, log_time_ns if publish_time_ns is None else publish_time_ns,
                               sequence=record.count)
        record.count += 1
        st = self.stats
        st.messages += 1
        st.bytes_in += len(data)
        st.start_ns = log_time_ns if st.messages == 1 else min(st.start_ns, log_time_ns)
        st.end_ns = max(st.end_ns, log_time_ns)

    @property
    def file_bytes(self) -> int:
        """Bytes in the MCAP file so far (written or buffered)."""
        return self.file.stat().st_size if self.closed else self._stream.tell()

    def flush(self) -> None:
        """Close the open chunk, put it on disk and rewrite metadata.yaml: what a crash can lose ends here."""
        self._mcap.flush()
        os.fsync(self._stream.fileno())
        self.write_metadata()

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write the final metadata.yaml."""
        if self.closed:
            return
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self.closed = True
        self.write_metadata()

    def write_metadata(self) -> None:
        _atomic_text(self.folder / METADATA_FILE, metadata_yaml(self.file.name, list(self.topics.values()), self.stats))


def metadata_yaml(file_name: str, topics: list[TopicRecord], stats: BagStats) -> str:
    """rosbag2's metadata.yaml for one MCAP file."""
    import yaml

    duration = max(stats.end_ns - stats.start_ns, 0) if stats.messages else 0
    start = stats.start_ns if stats.messages else 0
    info = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": stats.messages,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": MESSAGE_ENCODING,
                                "offered_qos_profiles": t.offered_qos_yaml, "type_description_hash": t.type_hash},
             "message_count": t.count} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": stats.messages}],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)


# --------------------------------------------------------------------- reading
@dataclass(frozen=True)
class BagMessage:
    """One message as stored: topic, type, receive time and CDR bytes."""

    topic: str
    type_name: str
    log_time_ns: int
    data: bytes


def mcap_file(folder) -> Path:
    """The MCAP file of a bag folder (or the file itself); BagError when there is none."""
    path = Path(folder)
    if path.is_file() and path.suffix == ".mcap":
        return path
    if not path.is_dir():
        raise BagError(f"{path}: no such bag (a rosbag2 folder or an .mcap file)")
    files = sorted(path.glob("*.mcap"))
    if not files:
        raise BagError(f"{path}: no .mcap file in this folder (not an MCAP rosbag2 bag)")
    return files[0]


class BagReader:
    """Messages of a bag in file order, with the schema of every channel; tolerates a file cut short by a crash."""

    def __init__(self, folder) -> None:
        self.path = mcap_file(folder)
        self.complete = False
        """True once the file's footer was read (False: the recorder did not finish it)."""
        self.channels: dict[int, tuple[str, str, dict]] = {}
        """channel id → (topic, type name, channel metadata)."""
        self.schemas: dict[int, object] = {}

    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every complete message on `topics` (all when None), in the order it was written."""
        from mcap.exceptions import EndOfFile, InvalidMagic, McapError
        from mcap.records import Channel, Footer, Message, Schema
        from mcap.stream_reader import StreamReader

        wanted = None if topics is None else set(topics)
        try:
            stream = open(self.path, "rb")
        except OSError as exc:
            raise BagError(f"{self.path}: {exc.strerror}") from None
        with stream:
            reader = StreamReader(stream, record_size_limit=1 << 30)
            try:
                for record in reader.records:
                    if isinstance(record, Message):
                        topic, type_name, _ = self.channels[record.channel_id]
                        if wanted is None or topic in wanted:
                            yield BagMessage(topic, type_name, record.log_time, record.data)
                    elif isinstance(record, Schema):
                        self.schemas[record.id] = record
                    elif isinstance(record, Channel):
                        schema = self.schemas.get(record.schema_id)
                        self.channels[record.id] = (record.topic, schema.name if schema else "", dict(record.metadata))
                    elif isinstance(record, Footer):
                        self.complete = True
            except InvalidMagic:
                if stream.tell() <= 8:
                    raise BagError(f"{self.path}: not an MCAP file") from None
                return  # the end magic is missing: cut short
            except (EndOfFile, McapError, ValueError, KeyError, EOFError):
                return  # the last record is incomplete: the file ends at the previous one

    def topics(self) -> dict[str, str]:
        """topic → type of every channel seen so far (all of them once messages() has run to the end)."""
        return {topic: type_name for topic, type_name, _ in self.channels.values()}


def read_metadata(folder) -> dict:
    """The rosbag2_bagfile_information of a bag folder."""
    import yaml

    path = Path(folder) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{folder}: no {METADATA_FILE} (not a rosbag2 folder)")
    try:
        info = yaml.safe_load(path.read_text())["rosbag2_bagfile_information"]
    except (yaml.YAMLError, KeyError, TypeError) as exc:
        raise BagError(f"{path}: not rosbag2 metadata ({exc})") from None
    return info


def repair(folder) -> int:
    """Rewrite a bag cut short by a crash (its complete messages, a summary, a footer, metadata.yaml); returns the count kept."""
    folder = Path(folder)
    source = mcap_file(folder)
    info = read_metadata(folder) if (folder / METADATA_FILE).is_file() else {"topics_with_message_count": []}
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in info.get("topics_with_message_count", [])}
    reader = BagReader(source)
    staging = folder.parent / f".{folder.name}.repair"
    writer = BagWriter(staging, file_name=f"{folder.name}_0.mcap")
    for message in reader.messages():
        if message.topic not in writer.topics:
            meta = qos.get(message.topic, {})
            writer.add_topic(message.topic, message.type_name, meta.get("offered_qos_profiles", ""),
                             meta.get("type_description_hash", ""))
        writer.write(message.topic, message.data, message.log_time_ns)
    writer.close()
    os.replace(writer.file, folder / writer.file.name)
    if source.name != writer.file.name:
        source.unlink()
    os.replace(staging / METADATA_FILE, folder / METADATA_FILE)
    staging.rmdir()
    return writer.stats.messages


def decoded(folder, topics) -> Iterator[tuple[str, int, object]]:
    """(topic, receive time ns, decoded message) for each message on `topics`, decoded by mcap_ros2 from the schemas."""
    from mcap_ros2.decoder import DecoderFactory

    factory = DecoderFactory()
    reader = BagReader(folder)
    decoders = {}
    for message in reader.messages(topics):
        decode = decoders.get(message.topic)
        if decode is None:
            channel = next(c for c in reader.channels.values() if c[0] == message.topic)
            schema = next(s for s in reader.schemas.values() if s.name == channel[1])
            decode = decoders[message.topic] = factory.decoder_for(MESSAGE_ENCODING, schema)
        yield message.topic, message.log_time_ns, decode(message.data)

