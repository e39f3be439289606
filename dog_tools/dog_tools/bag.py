"""rosbag2 folders with MCAP storage: raw CDR with schemas written by `mcap`, read back (every complete message of a
file cut short or damaged, and what was lost), repaired, decoded."""

from __future__ import annotations

import functools
import os
import re
import struct
import sys
from dataclasses import dataclass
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
        line = line.partition("#")[0].strip()
        if not line:
            continue
        base = re.match(r"[\w/]*", line)[0]  # the type, without its array or string bound
        if base in BUILTIN_TYPES:
            continue  # constants too: they are always of a builtin type
        if base == "Header":
            out.append(("std_msgs", "Header"))
        elif "/" in base:
            parts = base.split("/")
            out.append((parts[0], parts[-1]))
        else:
            out.append((package, base))
    return out


@functools.lru_cache(maxsize=None)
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
_MESSAGE_RECORD = 9 + 22
"""Opcode, length and a Message record's fixed fields (channel, sequence, log and publish times)."""
_INDEX_ENTRY = 16
_INDEX_RECORD = 9 + 2 + 4
_CHUNK_RECORD = 9 + 8 + 8 + 8 + 4 + 4 + 8
CHUNK_SIZE_BYTES = 512 * 1024
"""The chunk size a writer collects by default (and a repair rewrites with)."""
MAX_CHUNK_SIZE_BYTES = 64 * 2**20
"""The largest chunk a writer collects: well within what a reader takes in (MAX_RECORD_BYTES)."""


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
    """What a writer has written so far (to the bag, or to one of its files)."""

    messages: int = 0
    bytes_in: int = 0
    start_ns: int = 0
    end_ns: int = 0

    def add(self, size: int, log_time_ns: int) -> None:
        self.messages += 1
        self.bytes_in += size
        self.start_ns = log_time_ns if self.messages == 1 else min(self.start_ns, log_time_ns)
        self.end_ns = max(self.end_ns, log_time_ns)  # times are unsigned: the first one is above the 0 it starts at


def _atomic_text(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp")
    with open(tmp, "w") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _compressed_bound(size: int) -> int:
    """The most an lz4 or zstd frame of `size` bytes takes: lz4's of incompressible data, whose blocks are stored raw
    (a 15-byte frame header, 4 bytes before each 64 KiB block, a 4-byte end mark); zstd's raw blocks take less."""
    return size + 19 + 4 * -(-size // 65536)


_NO_SCHEMA = object()
"""A channel written without a schema (schema id 0), as in the file repaired."""


class McapFileWriter:
    """One chunked MCAP file of a bag, with the bytes it would hold if closed now (the open chunk counted)."""

    def __init__(self, path: Path, compression: str, chunk_size_bytes: int) -> None:
        from mcap.writer import CompressionType, Writer

        self.path = path
        self.compression = compression
        self._stream = open(path, "xb")
        kind = {"none": CompressionType.NONE, "lz4": CompressionType.LZ4, "zstd": CompressionType.ZSTD}[compression]
        self._mcap = Writer(self._stream, chunk_size=chunk_size_bytes, compression=kind)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}
        self._channels: dict[str, int] = {}
        self.stats = BagStats()
        self.closed = False
        self._written = self._stream.tell()
        self._open_bytes = 0
        self._open_channels: set[int] = set()
        self._open_messages = 0

    def _added(self, record_bytes: int, channel: int | None = None) -> None:
        # The mcap writer closes a chunk inside the call that overflows it (the new record included): the file grows.
        if self._stream.tell() != self._written:
            self._written, self._open_bytes, self._open_messages = self._stream.tell(), 0, 0
            self._open_channels.clear()
            return
        self._open_bytes += record_bytes
        if channel is not None:
            self._open_channels.add(channel)
            self._open_messages += 1

    def channel(self, topic: TopicRecord, schema=None) -> int:
        """The channel id of `topic` in this file (its schema and channel registered on first use); `schema`: an mcap
        Schema record to copy (a repair) instead of the installed definition, or _NO_SCHEMA."""
        if topic.name in self._channels:
            return self._channels[topic.name]
        if schema is _NO_SCHEMA:
            schema_id = 0
        elif schema is not None or topic.type_name:
            name = schema.name if schema is not None else topic.type_name
            if name not in self._schemas:
                encoding = schema.encoding if schema is not None else SCHEMA_ENCODING
                definition = schema.data if schema is not None else message_definition(name).encode()
                self._schemas[name] = self._mcap.register_schema(name, encoding, definition)
                self._added(9 + 2 + 4 + len(name.encode()) + 4 + len(encoding.encode()) + 4 + len(definition))
            schema_id = self._schemas[name]
        else:
            schema_id = 0
        meta = {"offered_qos_profiles": topic.offered_qos_yaml, "topic_type_hash": topic.type_hash}
        channel = self._mcap.register_channel(topic.name, MESSAGE_ENCODING, schema_id, meta)
        self._added(9 + 2 + 2 + 4 + len(topic.name.encode()) + 4 + len(MESSAGE_ENCODING) + 4
                    + sum(8 + len(k.encode()) + len(v.encode()) for k, v in meta.items()))
        self._channels[topic.name] = channel
        return channel

    def data_bytes(self, extra_message_bytes: int = -1) -> int:
        """The data section's size once the open chunk is written (with one more message of that many bytes, if >= 0)."""
        size, messages, channels = self._open_bytes, self._open_messages, len(self._open_channels)
        if extra_message_bytes >= 0:
            size, messages, channels = size + _MESSAGE_RECORD + extra_message_bytes, messages + 1, channels + 1
        if not messages:
            return self._written
        body = _compressed_bound(size) if self.compression != "none" else size
        return (self._written + _CHUNK_RECORD + len(self.compression if self.compression != "none" else "") + body
                + messages * _INDEX_ENTRY + channels * _INDEX_RECORD)

    def write(self, topic: TopicRecord, data: bytes, log_time_ns: int, publish_time_ns: int, sequence: int) -> None:
        channel = self.channel(topic)
        self._mcap.add_message(channel, log_time_ns, data, publish_time_ns, sequence=sequence)
        self._added(_MESSAGE_RECORD + len(data), channel)
        self.stats.add(len(data), log_time_ns)

    @property
    def file_bytes(self) -> int:
        return self.path.stat().st_size if self.closed else self._stream.tell()

    def flush(self) -> None:
        self._mcap.flush()
        os.fsync(self._stream.fileno())
        self._added(0)

    def close(self) -> None:
        if self.closed:
            return
        self._mcap.finish()
        self._stream.flush()
        os.fsync(self._stream.fileno())
        self._stream.close()
        self.closed = True


class BagWriter:
    """Writes a rosbag2 folder: `NAME_0.mcap` (chunked, each chunk on disk once closed; NAME_1.mcap... when split)
    and `metadata.yaml`."""

    def __init__(self, folder, compression: str = "lz4", chunk_size_bytes: int = CHUNK_SIZE_BYTES, split_bytes: int = 0, split_duration_ns: int = 0) -> None:
        if compression not in COMPRESSIONS:
            raise BagError(f"compression must be one of {COMPRESSIONS}, got {compression!r}")
        if not 1024 <= chunk_size_bytes <= MAX_CHUNK_SIZE_BYTES:
            raise BagError(f"the chunk size must be between 1 KB and {MAX_CHUNK_SIZE_BYTES // 2**20} MiB")
        if split_bytes < 0 or split_duration_ns < 0:
            raise BagError("split sizes and durations must be >= 0")
        self.folder = Path(folder)
        if self.folder.exists() and (not self.folder.is_dir() or any(self.folder.iterdir())):
            raise BagError(f"{self.folder}: exists and is not an empty folder (a bag is never overwritten)")
        self.folder.mkdir(parents=True, exist_ok=True)
        self.compression = compression
        self.chunk_size_bytes = chunk_size_bytes
        self.split_bytes = split_bytes
        self.split_duration_ns = split_duration_ns
        self.topics: dict[str, TopicRecord] = {}
        self.stats = BagStats()
        self.files: list[McapFileWriter] = []
        self.closed = False
        self._open_file()
        self.write_metadata()

    def _open_file(self) -> None:
        name = f"{self.folder.name}_{len(self.files)}.mcap"
        self.files.append(McapFileWriter(self.folder / name, self.compression, self.chunk_size_bytes))

    @property
    def current(self) -> McapFileWriter:
        return self.files[-1]

    @property
    def file(self) -> Path:
        """The MCAP file being written."""
        return self.current.path

    def add_topic(self, name: str, type_name: str, offered_qos_yaml: str = "", type_hash: str = "") -> TopicRecord:
        """Register a topic (its schema once per type); messages on it can then be written."""
        if name in self.topics:
            return self.topics[name]
        record = TopicRecord(name, type_name, offered_qos_yaml, type_hash)
        record.channel_id = self.current.channel(record)
        self.topics[name] = record
        return record

    def bytes_after(self, size: int) -> int:
        """What the bag's data would take with one more message of `size` bytes (every file, open chunks counted)."""
        return sum(f.data_bytes() for f in self.files[:-1]) + self.current.data_bytes(size)

    def _split_due(self, size: int, log_time_ns: int) -> bool:
        st = self.current.stats
        if not st.messages:
            return False
        if self.split_bytes and self.current.data_bytes(size) > self.split_bytes:
            return True
        return bool(self.split_duration_ns) and log_time_ns - st.start_ns >= self.split_duration_ns

    def write(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Append one serialized message (in a new file first when a split is due)."""
        record = self.topics[topic]
        if self._split_due(len(data), log_time_ns):
            self.current.close()
            self._open_file()
            self.write_metadata()
        self.current.write(record, data, log_time_ns, log_time_ns if publish_time_ns is None else publish_time_ns,
                           record.count)
        record.count += 1
        self.stats.add(len(data), log_time_ns)

    @property
    def file_bytes(self) -> int:
        """Bytes in the MCAP files so far (written or buffered; the open chunk not counted, see bytes_after)."""
        return sum(f.file_bytes for f in self.files)

    def flush(self) -> None:
        """Close the open chunk, put it on disk and rewrite metadata.yaml: what a crash can lose ends here."""
        self.current.flush()
        self.write_metadata()

    def close(self) -> None:
        """Finish the MCAP file (summary, footer) and write the final metadata.yaml."""
        if self.closed:
            return
        self.current.close()
        self.closed = True
        self.write_metadata()

    def write_metadata(self) -> None:
        files = [(f.path.name, f.stats) for f in self.files]
        _atomic_text(self.folder / METADATA_FILE, metadata_yaml(files, list(self.topics.values()), self.stats))


def _times(stats: BagStats) -> tuple[dict, dict]:
    start = stats.start_ns if stats.messages else 0
    duration = stats.end_ns - stats.start_ns if stats.messages else 0
    return {"nanoseconds_since_epoch": start}, {"nanoseconds": duration}


def metadata_yaml(files: list[tuple[str, BagStats]], topics: list[TopicRecord], stats: BagStats) -> str:
    """rosbag2's metadata.yaml of a bag: (name, stats) of each MCAP file, the topics, and the whole bag's stats."""
    import yaml

    start, duration = _times(stats)
    info = {
        "version": BAG_VERSION,
        "storage_identifier": "mcap",
        "duration": duration,
        "starting_time": start,
        "message_count": stats.messages,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t.name, "type": t.type_name, "serialization_format": MESSAGE_ENCODING,
                                "offered_qos_profiles": t.offered_qos_yaml, "type_description_hash": t.type_hash},
             "message_count": t.count} for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [name for name, _ in files],
        "files": [{"path": name, "starting_time": _times(st)[0], "duration": _times(st)[1], "message_count": st.messages}
                  for name, st in files],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }
    return yaml.safe_dump({"rosbag2_bagfile_information": info}, sort_keys=False)


# --------------------------------------------------------------------- metadata.yaml
_RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3, "best_available": 4}
_DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3, "best_available": 4}


@dataclass(frozen=True)
class TopicMetadata:
    """One topic as metadata.yaml describes it."""

    name: str
    type_name: str
    offered_qos_yaml: str
    offered_qos: tuple
    """The publishers' QoS profiles (dicts, reliability and durability as rmw's integers)."""
    type_hash: str
    message_count: int


def _policy(value, names: dict, what: str) -> int:
    if isinstance(value, bool):
        raise ValueError(f"{what} {value!r} is neither an integer nor one of {sorted(names)}")
    if isinstance(value, int):
        return value
    if isinstance(value, str) and value.strip().lower() in names:
        return names[value.strip().lower()]
    raise ValueError(f"{what} {value!r} is neither an integer nor one of {sorted(names)}")


def offered_qos_profiles(value) -> tuple:
    """The QoS profiles of a topic_metadata's offered_qos_profiles (a YAML string, as Jazzy writes it, or a list)."""
    import yaml

    if value is None:
        return ()
    if isinstance(value, str):
        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError as exc:
            raise ValueError(f"offered_qos_profiles is not YAML ({_first_line(exc)})") from None
        except RecursionError:
            raise ValueError("offered_qos_profiles is nested too deep") from None
        if value is None:  # an empty or null string
            return ()
    if not isinstance(value, list):
        raise ValueError(f"offered_qos_profiles is a {type(value).__name__}, not a list of QoS profiles")
    profiles = []
    for i, profile in enumerate(value):
        if not isinstance(profile, dict):
            raise ValueError(f"offered_qos_profiles[{i}] is a {type(profile).__name__}, not a QoS profile")
        profile = dict(profile)
        for key, names in (("reliability", _RELIABILITY), ("durability", _DURABILITY)):
            if key in profile:
                profile[key] = _policy(profile[key], names, f"offered_qos_profiles[{i}].{key}")
        profiles.append(profile)
    return tuple(profiles)


def _first_line(exc) -> str:
    return " ".join(str(exc).split())[:200]


def read_metadata(folder) -> dict:
    """The rosbag2_bagfile_information of a bag folder, checked: BagError names what is wrong in a malformed one."""
    import yaml

    path = Path(folder) / METADATA_FILE
    if not path.is_file():
        raise BagError(f"{folder}: no {METADATA_FILE} (not a rosbag2 folder)")
    try:
        doc = yaml.safe_load(path.read_bytes())
    except yaml.YAMLError as exc:
        raise BagError(f"{path}: not YAML ({_first_line(exc)})") from None
    except RecursionError:
        raise BagError(f"{path}: not rosbag2 metadata (nested too deep)") from None
    except OSError as exc:
        raise BagError(f"{path}: {exc.strerror}") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagError(f"{path}: not rosbag2 metadata (no rosbag2_bagfile_information mapping)")
    try:
        metadata_topics(info)
    except ValueError as exc:
        raise BagError(f"{path}: {exc}") from None
    return info


def metadata_topics(info: dict) -> dict[str, TopicMetadata]:
    """name → TopicMetadata of each topic in a rosbag2_bagfile_information; ValueError for a malformed entry."""
    entries = info.get("topics_with_message_count") or []
    if not isinstance(entries, list):
        raise ValueError(f"topics_with_message_count is a {type(entries).__name__}, not a list")
    topics = {}
    for i, entry in enumerate(entries):
        meta = entry.get("topic_metadata") if isinstance(entry, dict) else None
        if not isinstance(meta, dict):
            raise ValueError(f"topics_with_message_count[{i}] has no topic_metadata mapping")
        name, type_name = meta.get("name"), meta.get("type")
        if not isinstance(name, str) or not name:
            raise ValueError(f"topics_with_message_count[{i}] has no topic name")
        if not isinstance(type_name, str) or not type_name:
            raise ValueError(f"topic {name}: no message type")
        try:
            qos = offered_qos_profiles(meta.get("offered_qos_profiles"))
        except ValueError as exc:
            raise ValueError(f"topic {name}: {exc}") from None
        count = entry.get("message_count", 0)
        if isinstance(count, bool) or not isinstance(count, int) or count < 0:
            raise ValueError(f"topic {name}: message_count {count!r} is not a count")
        raw = meta.get("offered_qos_profiles")
        type_hash = meta.get("type_description_hash")
        topics[name] = TopicMetadata(name, type_name, raw if isinstance(raw, str) else "", qos,
                                     type_hash if isinstance(type_hash, str) else "", count)
    return topics


# --------------------------------------------------------------------- reading
MAGIC = b"\x89MCAP0\r\n"
MAX_RECORD_BYTES = 256 * 2**20
"""The largest record, or decompressed chunk, a reader takes in: a corrupt length beyond it is damage, never an
allocation (and no read asks for more than the file holds)."""
_READ_PIECE = 1 << 20
_HEAD = struct.Struct("<BQ")
_MESSAGE_FIELDS = struct.Struct("<HIQQ")


@dataclass(frozen=True)
class BagMessage:
    """One message as stored: topic, type, receive time and CDR bytes."""

    topic: str
    type_name: str
    log_time_ns: int
    data: bytes
    publish_time_ns: int = 0
    sequence: int = 0
    """The writer's sequence number of the message on its topic (a repair keeps it: a gap shows what was lost)."""


@dataclass(frozen=True)
class Damage:
    """A stretch of a bag file that could not be read: where, how long, the messages known lost there, and why."""

    file: str
    offset: int
    length: int
    messages: int
    """Messages known to be lost (those of a chunk that fails its CRC); what a cut chunk held past the cut is unknown."""
    reason: str

    def __str__(self) -> str:
        lost = f", {self.messages} messages lost" if self.messages else ""
        return f"{self.file}: {self.reason} (bytes {self.offset}..{self.offset + self.length}{lost})"


def _natural(path: Path):
    stem, _, index = path.stem.rpartition("_")
    return (stem, int(index)) if index.isdigit() else (path.stem,)  # NAME before NAME_0


def mcap_files(folder) -> list[Path]:
    """The MCAP files of a bag folder in recording order (NAME_0, NAME_1, ...), or the .mcap file itself."""
    path = Path(folder)
    if path.is_file() and path.suffix == ".mcap":
        return [path]
    if not path.is_dir():
        raise BagError(f"{path}: no such bag (a rosbag2 folder or an .mcap file)")
    files = sorted((p for p in path.glob("*.mcap") if p.is_file()), key=_natural)
    if not files:
        raise BagError(f"{path}: no .mcap file in this folder (not an MCAP rosbag2 bag)")
    return files


def mcap_file(folder) -> Path:
    """The first MCAP file of a bag folder (or the file itself); BagError when there is none."""
    return mcap_files(folder)[0]


def _decompress(compression: str, data: bytes, limit: int) -> bytes:
    """At most `limit` bytes of a chunk's data, in pieces (never an allocation of what the chunk claims); a cut frame
    gives what its complete blocks hold."""
    if compression == "":
        return bytes(data[:limit])
    out, total = [], 0
    if compression == "lz4":
        import lz4.frame

        decoder, pending = lz4.frame.LZ4FrameDecompressor(), bytes(data)
        # A piece is empty once `limit` bytes are out (max_length 0), past the frame's end, or at a cut.
        while piece := decoder.decompress(pending, max_length=min(_READ_PIECE, limit - total)):
            pending = b""
            out.append(piece)
            total += len(piece)
    else:
        import io

        import zstandard

        with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as reader:
            while piece := reader.read(min(_READ_PIECE, limit - total)):
                out.append(piece)
                total += len(piece)
    return b"".join(out)


def _decompress_errors() -> tuple:
    import zstandard

    return (RuntimeError, zstandard.ZstdError, ValueError, EOFError)


class BagReader:
    """Messages of a bag in file order, with the schema of every channel; recovers every complete message of a file
    cut short or damaged, and says in `damage` what it could not read."""

    def __init__(self, folder) -> None:
        self.paths = mcap_files(folder)
        self.path = self.paths[0]
        self.complete = False
        """True once every file's footer was read (False: the recorder did not finish it)."""
        self.channels: dict[int, tuple[str, str, dict]] = {}
        """channel id → (topic, type name, channel metadata), of the file being read."""
        self.schemas: dict[int, object] = {}
        self.damage: list[Damage] = []
        self.read = 0
        """Messages read so far (all topics)."""
        self.orphans = 0
        """Messages on a channel the file never declared (lost with the chunk that did): skipped."""
        self.undecodable = 0
        """Messages (or whole topics' messages) that decoded() could not decode: skipped."""
        self.compression = ""
        """The first chunk's compression (none, lz4 or zstd)."""
        self._topics: dict[str, str] = {}
        self._schema_of: dict[int, int] = {}

    # ----------------------------------------------------------------- results
    @property
    def lost(self) -> int:
        """Messages known to be lost (damaged chunks, undeclared channels)."""
        return sum(d.messages for d in self.damage) + self.orphans

    def report(self) -> str:
        """What was dropped, one line (empty when every byte was read)."""
        if not self.damage and not self.orphans:
            return ""
        parts = [str(d) for d in self.damage[:3]] + ([f"{len(self.damage) - 3} more"] if len(self.damage) > 3 else [])
        if self.orphans:
            parts.append(f"{self.orphans} messages on undeclared channels skipped")
        return f"damaged bag: {self.read} messages recovered, {self.lost} known lost; " + "; ".join(parts)

    def schema_of(self, channel_id: int):
        """The mcap Schema record of a channel of the file being read (None: none, or lost)."""
        return self.schemas.get(self._schema_of.get(channel_id))

    def topics(self) -> dict[str, str]:
        """topic → type of every channel seen so far (all of them once messages() has run to the end)."""
        return dict(self._topics)

    # ----------------------------------------------------------------- reading
    def messages(self, topics=None) -> Iterator[BagMessage]:
        """Every complete message on `topics` (all when None), in the order it was written."""
        wanted = None if topics is None else set(topics)
        self.damage, self.read, self.orphans, self.complete = [], 0, 0, False
        finished = 0
        for path in self.paths:
            self.channels, self.schemas, self._schema_of = {}, {}, {}
            try:
                stream = open(path, "rb")
            except OSError as exc:
                raise BagError(f"{path}: {exc.strerror}") from None
            with stream:
                size = os.fstat(stream.fileno()).st_size
                self._file, self._finished = path.name, False
                for channel_id, sequence, log_time, publish_time, data in self._file_messages(stream, size):
                    channel = self.channels.get(channel_id)
                    if channel is None:
                        self.orphans += 1
                        continue
                    self.read += 1
                    if wanted is None or channel[0] in wanted:
                        yield BagMessage(channel[0], channel[1], log_time, data, publish_time, sequence)
                finished += self._finished
        self.complete = finished == len(self.paths)

    def _lose(self, offset: int, length: int, reason: str, messages: int = 0) -> None:
        self.damage.append(Damage(self._file, offset, length, messages, reason))

    def _file_messages(self, stream, size: int):
        """(channel, sequence, log time, publish time, data) of each message of one file; schemas and channels as they
        come."""
        import io

        from mcap.data_stream import ReadDataStream
        from mcap.exceptions import McapError
        from mcap.opcode import Opcode
        from mcap.records import Statistics

        head = stream.read(len(MAGIC))
        if head != MAGIC:
            if MAGIC.startswith(head):  # shorter than the magic
                self._lose(0, len(head), "cut inside the file's magic")
                return
            raise BagError(f"{self._file}: not an MCAP file")
        pos, summary, statistics = len(MAGIC), False, None
        self._parsed = 0
        while pos < size:
            if size - pos < _HEAD.size:
                self._lose(pos, size - pos, "cut inside a record's opcode and length" + (" (index only)" if summary else ""))
                return
            opcode, length = _HEAD.unpack(stream.read(_HEAD.size))
            body, left = pos + _HEAD.size, size - pos - _HEAD.size
            if opcode == Opcode.FOOTER:
                end = body + length + len(MAGIC)
                stream.seek(min(body + length, size))
                if end == size and stream.read(len(MAGIC)) == MAGIC:
                    self._finished = True
                    if statistics is not None and statistics.message_count != self._parsed:
                        self._lose(pos, 0, f"the summary counts {statistics.message_count} messages, the data section "
                                   f"holds {self._parsed}", max(0, statistics.message_count - self._parsed))
                elif end < size:
                    self._lose(pos, size - pos, "a footer before the end of the file: corrupt, the rest is unread")
                else:
                    self._lose(pos, size - pos, "cut inside the footer or the closing magic (index only)")
                return
            if length > left:
                if length > MAX_RECORD_BYTES:
                    self._lose(pos, size - pos, f"a record claims {length} bytes: corrupt, the rest is unreadable")
                elif opcode == Opcode.CHUNK and not summary:
                    yield from self._chunk(pos, stream.read(left), length)  # its complete messages, then the loss
                else:
                    what = "an index record (index only)" if summary else f"a {_name(opcode)} record"
                    self._lose(pos, size - pos, f"cut inside {what}")
                return
            if summary and opcode in (Opcode.MESSAGE, Opcode.CHUNK):
                self._lose(pos, _HEAD.size + length, f"a {_name(opcode)} record in the summary section: corrupt")
                stream.seek(body + length)
            elif not summary and opcode in (Opcode.CHUNK, Opcode.MESSAGE, Opcode.SCHEMA, Opcode.CHANNEL):
                if length > MAX_RECORD_BYTES:
                    self._lose(pos, size - pos, f"a record claims {length} bytes: corrupt, the rest is unreadable")
                    return
                data = stream.read(length)  # at most MAX_RECORD_BYTES, and there in the file
                if opcode == Opcode.CHUNK:
                    yield from self._chunk(pos, data, length)
                else:
                    yield from self._records([(opcode, memoryview(data))], pos)
            elif opcode == Opcode.STATISTICS and length <= 1 << 20:
                try:
                    statistics = Statistics.read(ReadDataStream(io.BytesIO(stream.read(length))))
                except (McapError, struct.error, ValueError, OverflowError):  # a length past what an index can hold
                    self._lose(pos, _HEAD.size + length, "a statistics record that does not parse (index only)")
            else:
                stream.seek(body + length)  # header, indexes, summary repeats: what reading needs is in the data section
            summary = summary or opcode == Opcode.DATA_END
            pos = body + length

    def _chunk(self, pos: int, body: bytes, length: int):
        import io
        import zlib

        from mcap.data_stream import ReadDataStream
        from mcap.exceptions import McapError
        from mcap.records import Chunk

        cut = len(body) < length
        span = _HEAD.size + len(body)
        try:
            chunk = Chunk.read(ReadDataStream(io.BytesIO(body)))
        except (McapError, struct.error, ValueError, OverflowError):  # a length past what an index can hold
            self._lose(pos, span, "a chunk cut or corrupt inside its header")
            return
        header = _CHUNK_RECORD - _HEAD.size + len(chunk.compression.encode())
        if not cut and int.from_bytes(body[header - 8:header], "little") != length - header:  # its records' length
            self._lose(pos, span, "a chunk whose lengths do not agree: corrupt")
            return
        if chunk.compression not in ("", "lz4", "zstd"):
            self._lose(pos, span, f"a chunk compressed with unknown {chunk.compression[:20]!r}")
            return
        if chunk.uncompressed_size > MAX_RECORD_BYTES:
            self._lose(pos, span, f"a chunk claims {chunk.uncompressed_size} bytes uncompressed: corrupt")
            return
        self.compression = self.compression or (chunk.compression or "none")
        try:
            raw = _decompress(chunk.compression, chunk.data, chunk.uncompressed_size)
        except _decompress_errors() as exc:
            self._lose(pos, span, f"a chunk that does not decompress ({_first_line(exc)[:80]})")
            return
        if not cut and (len(raw) != chunk.uncompressed_size
                        or (chunk.uncompressed_crc and zlib.crc32(raw) != chunk.uncompressed_crc)):
            lost = sum(1 for opcode, _ in _framed(raw) if opcode == 5)
            self._parsed += lost
            self._lose(pos, span, "a chunk that fails its CRC: its messages are dropped", lost)
            return
        before = self.read
        yield from self._records(_framed(raw), pos)
        if cut:
            self._lose(pos, span, f"cut inside a chunk ({self.read - before} complete messages recovered from it, "
                       f"{len(raw)} of its {chunk.uncompressed_size} bytes decompressed)")

    def _records(self, items, pos: int):
        """Schemas, channels (kept) and messages (yielded) of (opcode, body) records: a chunk's, or one top-level."""
        import io

        from mcap.data_stream import ReadDataStream
        from mcap.exceptions import McapError
        from mcap.records import Channel, Schema

        for kind, body in items:
            if kind == 5:
                self._parsed += 1
                if len(body) < _MESSAGE_FIELDS.size:
                    self._lose(pos, len(body), "a message record too short: corrupt", 1)
                    continue
                yield *_MESSAGE_FIELDS.unpack_from(body), bytes(body[_MESSAGE_FIELDS.size:])
            elif kind in (3, 4):
                try:
                    record = (Schema if kind == 3 else Channel).read(ReadDataStream(io.BytesIO(body)))
                except (McapError, struct.error, ValueError, OverflowError):  # a length past what an index can hold
                    self._lose(pos, len(body), f"a {'schema' if kind == 3 else 'channel'} record that does not parse")
                    continue
                if kind == 3:
                    self.schemas[record.id] = record
                else:
                    schema = self.schemas.get(record.schema_id)
                    type_name = schema.name if schema is not None else ""
                    self.channels[record.id] = (record.topic, type_name, dict(record.metadata))
                    self._schema_of[record.id] = record.schema_id
                    self._topics[record.topic] = type_name

    # ----------------------------------------------------------------- decoding
    def decoded(self, topics=None) -> Iterator[tuple[str, int, object]]:
        """(topic, receive time ns, decoded message) for each message on `topics`, decoded by mcap_ros2 from the
        schemas; a message (or a topic's schema) that does not decode is counted in `undecodable` and skipped."""
        from mcap_ros2.decoder import DecoderFactory

        factory = DecoderFactory()
        decoders: dict[str, object] = {}
        self.undecodable = 0
        for message in self.messages(topics):
            if message.topic not in decoders:  # the channel of each message is in the file being read
                channel = next(i for i, c in self.channels.items() if c[0] == message.topic)
                try:
                    decoders[message.topic] = factory.decoder_for(MESSAGE_ENCODING, self.schema_of(channel))
                except Exception:  # mcap_ros2 raises what its .msg parser hits on a damaged schema
                    decoders[message.topic] = None
            decode = decoders[message.topic]
            if decode is None:  # no schema, or one that does not parse
                self.undecodable += 1
                continue
            try:
                value = decode(message.data)
            except Exception:  # the CDR decoder raises whatever its reads hit on damaged bytes
                self.undecodable += 1
                continue
            yield message.topic, message.log_time_ns, value


def _name(opcode: int) -> str:
    from mcap.opcode import Opcode

    try:
        return Opcode(opcode).name.lower().replace("_", " ")
    except ValueError:
        return f"unknown (opcode {opcode})"


def _framed(data):
    """(opcode, body) of each complete record in a chunk's data; stops at the first that does not fit."""
    view, at, end = memoryview(data), 0, len(data)
    while end - at >= _HEAD.size:
        opcode, length = _HEAD.unpack_from(view, at)
        if length > end - at - _HEAD.size:
            return
        yield opcode, view[at + _HEAD.size:at + _HEAD.size + length]
        at += _HEAD.size + length


def decoded(folder, topics) -> Iterator[tuple[str, int, object]]:
    """(topic, receive time ns, decoded message) for each message on `topics` (BagReader.decoded)."""
    yield from BagReader(folder).decoded(topics)


# --------------------------------------------------------------------- repair
@dataclass(frozen=True)
class RepairReport:
    """What a repair kept and dropped."""

    kept: int
    lost: int
    """Messages known to be lost (damaged chunks, undeclared channels); what a cut chunk held past the cut is unknown."""
    rewritten: tuple[str, ...]
    """The MCAP files rewritten (the others were sound and are untouched)."""
    damage: tuple[Damage, ...]
    note: str = ""

    def __str__(self) -> str:
        files = ", ".join(self.rewritten) if self.rewritten else "none (every file was sound)"
        text = f"{self.kept} messages kept, {self.lost} known lost; files rewritten: {files}"
        if self.damage:
            text += "; dropped: " + "; ".join(str(d) for d in self.damage[:3])
            text += f"; {len(self.damage) - 3} more" if len(self.damage) > 3 else ""
        return text + (f"; {self.note}" if self.note else "")


_STAGING_SUFFIXES = (".mcap", ".yaml", ".tmp")


def _clear_staging(staging: Path) -> None:
    import shutil

    if not staging.exists():
        return
    entries = list(staging.iterdir()) if staging.is_dir() else [staging]
    if not staging.is_dir() or any(not e.is_file() or e.suffix not in _STAGING_SUFFIXES for e in entries):
        raise BagError(f"{staging} exists and is not what a repair leaves: move it away first")
    shutil.rmtree(staging)  # left by a repair that was killed: only a repair writes there


def repair(folder) -> RepairReport:
    """Rewrite each MCAP file of a bag that was cut short or damaged (its complete messages, a summary, a footer) and
    metadata.yaml. A sound bag keeps its files; a failed repair leaves the bag as it was and nothing beside it."""
    import shutil

    folder = Path(folder)
    if not folder.is_dir():
        raise BagError(f"{folder}: no such bag folder")
    sources = mcap_files(folder)
    note, known = "", {}
    if (folder / METADATA_FILE).is_file():
        try:
            known = metadata_topics(read_metadata(folder))
        except BagError as exc:
            note = f"{exc}: rebuilt from the MCAP files"
    staging = folder.parent / f".{folder.name}.repair"
    _clear_staging(staging)
    staging.mkdir()
    try:
        topics: dict[str, TopicRecord] = {}
        total, files, rewritten, damage, lost = BagStats(), [], [], [], 0
        for source in sources:
            stats, sound, reader = _rewrite(source, staging / source.name, topics, known)
            files.append((source.name, stats))
            damage += reader.damage
            lost += reader.lost
            if not sound:
                rewritten.append(source.name)
            total.messages += stats.messages
            if stats.messages:
                total.start_ns = stats.start_ns if total.messages == stats.messages else min(total.start_ns, stats.start_ns)
                total.end_ns = max(total.end_ns, stats.end_ns)
        for name in rewritten:
            os.replace(staging / name, folder / name)
        _atomic_text(folder / METADATA_FILE, metadata_yaml(files, list(topics.values()), total))
        stale = folder / f".{METADATA_FILE}.tmp"
        if stale.exists():
            stale.unlink()
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return RepairReport(total.messages, lost, tuple(rewritten), tuple(damage), note)


def _rewrite(source: Path, target: Path, topics: dict, known: dict) -> tuple[BagStats, bool, BagReader]:
    """Read `source`; write its complete messages to `target` unless it is sound. (stats, sound, reader)."""
    reader = BagReader(source)
    messages, schemas = [], {}
    for m in reader.messages():
        messages.append(m)
        if m.topic not in schemas:  # the schema in force when the topic's first message was read
            channel = next(i for i, c in reader.channels.items() if c[0] == m.topic)
            schemas[m.topic] = (reader.channels[channel][2], reader.schema_of(channel))
    sound = reader.complete and not reader.damage and not reader.orphans
    for topic, (meta, schema) in schemas.items():
        if topic not in topics:
            info = known.get(topic)
            topics[topic] = TopicRecord(topic, schema.name if schema is not None else (info.type_name if info else ""),
                                        meta.get("offered_qos_profiles") or (info.offered_qos_yaml if info else ""),
                                        meta.get("topic_type_hash") or (info.type_hash if info else ""))
    stats = BagStats()
    if not sound:
        out = McapFileWriter(target, reader.compression or "lz4", CHUNK_SIZE_BYTES)
        try:
            for m in messages:
                out.channel(topics[m.topic], schemas[m.topic][1] or _NO_SCHEMA)  # registered with its schema once
                out.write(topics[m.topic], m.data, m.log_time_ns, m.publish_time_ns, m.sequence)
        finally:
            out.close()
    for m in messages:
        stats.add(len(m.data), m.log_time_ns)
        topics[m.topic].count += 1
    return stats, sound, reader
