"""Bag files that survive: a cut or damaged MCAP file gives back every message complete before the damage and says
what it lost; no corrupt length is allocated; repair is idempotent and leaves nothing behind; metadata.yaml holds the
right times and a malformed one is refused clearly. Cuts at every offset, and hypothesis's cuts, byte flips and
hostile sizes (a few hundred cases in make test, 10,000 each in make fuzz)."""

from __future__ import annotations

import struct
import tracemalloc
from pathlib import Path

import pytest
import yaml
from hypothesis import given, strategies as st

from dog_tools.bag import BagError, BagReader, BagWriter, read_metadata, repair

COMPRESSIONS = ("none", "lz4", "zstd")
T0_NS = 1_700_000_000_000_000_000
_INFINITE = {"sec": 9223372036, "nsec": 854775807}
QOS_YAML = yaml.safe_dump([{"history": 1, "depth": 10, "reliability": 1, "durability": 2, "deadline": _INFINITE,
                            "lifespan": _INFINITE, "liveliness": 1, "liveliness_lease_duration": _INFINITE,
                            "avoid_ros_namespace_conventions": False}], sort_keys=False)
"""What dog-record writes for a reliable, volatile publisher (record_node.offered_qos_yaml)."""
FLOAT32_HASH = "RIHS01_7170d3d8f841f7be3172ce5f4f59f3a4d7f63b0447e8b33327601ad64d83d6e2"


def mcap_files(folder: Path) -> list[Path]:
    return sorted(Path(folder).glob("*.mcap"), key=lambda p: int(p.stem.rpartition("_")[2]))


def _cdr(kind: str, i: int) -> bytes:
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float32, String

    return serialize_message(Float32(data=float(i)) if kind == "reward" else String(data=f"note {i} " * (1 + i % 7)))


def write_small_bag(folder: Path, compression: str, n: int = 30, **split) -> list[tuple[str, bytes, int]]:
    """A small bag (1 KB chunks, two topics) and its messages as (topic, CDR, log time ns)."""
    bag = BagWriter(folder, compression, 1024, **split)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32", QOS_YAML, FLOAT32_HASH)
    bag.add_topic("/dog/note", "std_msgs/msg/String")
    sent = []
    for i in range(n):
        for topic, kind in (("/dog/reward", "reward"), ("/dog/note", "note")) if i % 3 == 0 else (("/dog/reward", "reward"),):
            t = T0_NS + i * 10_000_000 + (kind == "note")
            data = _cdr(kind, i)
            bag.write(topic, data, t)
            sent.append((topic, data, t))
    bag.close()
    return sent


def record_ends(path: Path) -> list[int]:
    """The file offset where each message's record ends, in file order (uncompressed chunks), found with the mcap
    library's own reader: each record's bytes (opcode, length, channel, sequence, times, data) are unique."""
    from mcap.reader import make_reader

    data = path.read_bytes()
    ends, at = [], 0
    with open(path, "rb") as f:
        for _, channel, m in make_reader(f).iter_messages(log_time_order=False):
            record = struct.pack("<BQHIQQ", 5, 22 + len(m.data), channel.id, m.sequence, m.log_time, m.publish_time) + m.data
            at = data.index(record, at)
            ends.append(at + len(record))
    return ends


def chunk_ends(path: Path) -> list[tuple[int, int]]:
    """(end offset, messages) of each chunk, from the mcap library: its chunk index and its own chunk parser."""
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    with open(path, "rb") as f:
        indexes = make_reader(f).get_summary().chunk_indexes
    with open(path, "rb") as f:
        counts = [sum(isinstance(r, Message) for r in breakup_chunk(c))
                  for c in StreamReader(f, emit_chunks=True).records if isinstance(c, Chunk)]
    assert len(indexes) == len(counts)
    return [(i.chunk_start_offset + i.chunk_length, n) for i, n in zip(indexes, counts)]


def record_starts(path: Path) -> list[int]:
    """Offsets where each top-level record starts (opcode and length framing, up to the closing magic)."""
    data = path.read_bytes()
    at, out = 8, []
    while at < len(data) - 8:
        out.append(at)
        at += 9 + struct.unpack_from("<Q", data, at + 1)[0]
    return out


def top_level_boundaries(path: Path) -> set[int]:
    """The cuts that end the file cleanly: where a record starts, or at the end (not between footer and magic)."""
    return set(record_starts(path)) | {len(path.read_bytes())}


def read_all(path) -> tuple[list[tuple[str, bytes, int]], BagReader]:
    reader = BagReader(path)
    return [(m.topic, m.data, m.log_time_ns) for m in reader.messages()], reader


class SmallBags(dict):
    """compression → (mcap file, its bytes, the messages sent)."""

    def __repr__(self) -> str:
        return f"SmallBags({sorted(self)})"


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    """One small bag per compression: (mcap file, its bytes, the messages sent)."""
    out = SmallBags()
    for compression in COMPRESSIONS:
        folder = tmp_path_factory.mktemp("small") / compression
        sent = write_small_bag(folder, compression)
        path = mcap_files(folder)[0]
        out[compression] = (path, path.read_bytes(), sent)
    return out


@pytest.fixture(scope="module")
def cut_file(tmp_path_factory):
    return tmp_path_factory.mktemp("cuts") / "cut.mcap"


def _write(path: Path, data: bytes) -> Path:
    path.write_bytes(data)
    return path


# --------------------------------------------------------------------- cuts
def test_the_small_bags_read_back_whole(bags):
    for compression, (path, data, sent) in bags.items():
        got, reader = read_all(path)
        assert got == sent and reader.complete and reader.report() == "", compression
        assert reader.compression == compression
        assert len(chunk_ends(path)) >= 3, "several chunks: cuts land in every part of a chunked file"


def test_every_cut_of_an_uncompressed_bag_reads_back_every_message_complete_before_it(bags, cut_file):
    path, data, sent = bags["none"]
    ends, boundaries = record_ends(path), top_level_boundaries(path)
    recovered = 0
    for cut in range(len(data) + 1):
        got, reader = read_all(_write(cut_file, data[:cut]))
        complete = sum(1 for end in ends if end <= cut)
        assert got == sent[:complete], f"cut at {cut}: {len(got)} messages, {complete} were complete"
        assert (reader.report() == "") == (cut in boundaries), f"cut at {cut}: {reader.report()!r}"
        assert reader.complete == (cut == len(data))
        recovered += len(got)
    print(f"{len(data) + 1} cuts of a {len(data)}-byte bag: {recovered} messages recovered, each cut all complete ones")


@pytest.mark.parametrize("compression", ["lz4", "zstd"])
def test_every_cut_of_a_compressed_bag_reads_back_every_complete_chunk_and_no_more_than_was_sent(bags, cut_file,
                                                                                                compression):
    path, data, sent = bags[compression]
    chunks, boundaries = chunk_ends(path), top_level_boundaries(path)
    previous = 0
    for cut in range(len(data) + 1):
        got, reader = read_all(_write(cut_file, data[:cut]))
        whole = sum(n for end, n in chunks if end <= cut)
        assert got == sent[:len(got)] and len(got) >= whole, f"cut at {cut}: {len(got)} read, {whole} in whole chunks"
        assert len(got) >= previous, "a longer file never gives fewer messages"
        assert (reader.report() == "") == (cut in boundaries), f"cut at {cut}: {reader.report()!r}"
        previous = len(got)


def test_a_cut_inside_a_chunk_is_reported_with_what_was_recovered_from_it(bags, cut_file):
    path, data, sent = bags["none"]
    end, _ = chunk_ends(path)[1]
    got, reader = read_all(_write(cut_file, data[:end - 40]))
    assert 0 < len(got) < len(sent) and not reader.complete
    assert len(reader.damage) == 1 and "cut inside a chunk" in reader.damage[0].reason
    assert "complete messages recovered from it" in reader.report() and reader.damage[0].offset < end - 40


@pytest.mark.fuzz
@given(compression=st.sampled_from(COMPRESSIONS), fraction=st.floats(0.0, 1.0))
def test_property_a_cut_anywhere_keeps_every_message_before_it(bags, cut_file, compression, fraction):
    path, data, sent = bags[compression]
    cut = int(fraction * len(data))
    got, reader = read_all(_write(cut_file, data[:cut]))
    assert got == sent[:len(got)]
    if compression == "none":
        assert len(got) == sum(1 for end in record_ends(path) if end <= cut)
    else:
        assert len(got) >= sum(n for end, n in chunk_ends(path) if end <= cut)


# --------------------------------------------------------------------- flips and hostile sizes
@pytest.mark.fuzz
@given(compression=st.sampled_from(COMPRESSIONS), flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)),
                                                                 min_size=1, max_size=6))
def test_property_flipped_bytes_are_never_silent_and_never_a_traceback(bags, cut_file, compression, flips):
    path, data, sent = bags[compression]
    damaged = bytearray(data)
    for where, xor in flips:
        damaged[min(int(where * len(data)), len(data) - 1)] ^= xor
    try:
        got, reader = read_all(_write(cut_file, bytes(damaged)))
    except BagError as exc:
        assert "not an MCAP file" in str(exc) and damaged[:8] != data[:8]
        return
    if reader.report() == "":
        assert got == sent, "what the reader does not report as damaged is what was written"
    else:
        assert reader.read == len(got)


HOSTILE = st.sampled_from([0, 1, 8, 21, 22, 255, 2**16, 2**29, 2**31 - 1, 2**32, 2**40, 2**63 - 1, 2**64 - 1])


@pytest.mark.fuzz
@given(compression=st.sampled_from(COMPRESSIONS), record=st.floats(0.0, 1.0), field=st.sampled_from(["length", "inner"]),
       value=HOSTILE)
def test_property_hostile_sizes_are_damage_not_allocations(bags, cut_file, compression, record, field, value):
    path, data, sent = bags[compression]
    starts = record_starts(path)
    at = starts[min(int(record * len(starts)), len(starts) - 1)]
    damaged = bytearray(data)
    if field == "length":
        struct.pack_into("<Q", damaged, at + 1, value)
    elif at + 9 + 24 + 8 <= len(data):
        struct.pack_into("<Q", damaged, at + 9 + 16, value)  # a chunk's uncompressed size, or a field of another record
    tracemalloc.start()
    try:
        got, reader = read_all(_write(cut_file, bytes(damaged)))
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 8 * 2**20, f"{peak / 2**20:.0f} MiB allocated for a {len(data)}-byte file"
    assert got == sent[:len(got)] or reader.report()


def test_a_corrupt_chunk_length_allocates_nothing_like_it(bags, cut_file):
    from dog_tools.bag import MAX_RECORD_BYTES

    path, data, sent = bags["lz4"]
    first_chunk = min(b for b in record_starts(path) if data[b] == 6)
    for claimed in (200 * 2**20, 300 * 2**20, 2**62):
        damaged = bytearray(data)
        struct.pack_into("<Q", damaged, first_chunk + 1, claimed)
        tracemalloc.start()
        try:
            got, reader = read_all(_write(cut_file, bytes(damaged)))
            peak = tracemalloc.get_traced_memory()[1]
        finally:
            tracemalloc.stop()
        assert peak < 8 * 2**20, f"a chunk claiming {claimed} bytes: {peak / 2**20:.0f} MiB allocated"
        assert got == sent[:len(got)] and reader.report(), "the damage is said"
        if claimed > MAX_RECORD_BYTES:
            assert got == [], "a length no record can have: nothing after it is read"


@pytest.mark.parametrize("compression", COMPRESSIONS)
def test_a_length_field_past_what_an_index_holds_is_damage(bags, cut_file, tmp_path, compression):
    path, data, sent = bags[compression]
    first_chunk = next(b for b in record_starts(path) if data[b] == 6)
    name = struct.unpack_from("<I", data, first_chunk + 9 + 28)[0]
    for i, field in enumerate((first_chunk + 9 + 28, first_chunk + 9 + 32 + name)):  # compression's, data's lengths
        damaged = bytearray(data)
        damaged[field + (3 if field == first_chunk + 9 + 28 else 7)] ^= 0x80
        got, reader = read_all(_write(cut_file, bytes(damaged)))
        assert got == sent[:len(got)] and "a chunk cut or corrupt inside its header" in reader.report()
        (tmp_path / f"b{i}").mkdir()
        assert repair(_write(tmp_path / f"b{i}" / f"b{i}_0.mcap", bytes(damaged)).parent).kept == len(got)


def test_an_index_record_turned_into_a_message_is_caught_by_the_summary_count(bags, cut_file):
    path, data, sent = bags["none"]
    index = next(b for b in record_starts(path) if data[b] == 7)  # a message index after a chunk: no CRC covers it
    damaged = bytearray(data)
    damaged[index] = 5
    got, reader = read_all(_write(cut_file, bytes(damaged)))
    assert len(got) == len(sent) + 1, "its bytes parse as a message on a real channel"
    assert f"the summary counts {len(sent)} messages, the data section holds {len(sent) + 1}" in reader.report()


def test_a_chunk_claiming_a_huge_uncompressed_size_is_dropped_and_the_rest_read(bags, cut_file):
    path, data, sent = bags["zstd"]
    chunks = [b for b in record_starts(path) if data[b] == 6]
    damaged = bytearray(data)
    struct.pack_into("<Q", damaged, chunks[1] + 9 + 16, 2**40)
    got, reader = read_all(_write(cut_file, bytes(damaged)))
    assert got and set(got) < set(sent) and "uncompressed" in reader.report()


# --------------------------------------------------------------------- metadata.yaml
def test_metadata_holds_the_start_and_duration_of_the_bag_and_of_each_file(tmp_path):
    bag = BagWriter(tmp_path / "times", "none", 1024, split_bytes=1500)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32")
    times = [T0_NS + 5_000, T0_NS + 1_000, T0_NS + 9_000_000_000] + [T0_NS + 10_000_000_000 + i for i in range(40)]
    for t in times:  # not in time order: the start is the earliest, the end the latest
        bag.write("/dog/reward", _cdr("reward", 1), t)
    bag.flush()
    assert read_metadata(tmp_path / "times")["message_count"] == len(times), "rewritten at every flush"
    bag.close()
    info = read_metadata(tmp_path / "times")
    assert info["starting_time"] == {"nanoseconds_since_epoch": T0_NS + 1_000}
    assert info["duration"] == {"nanoseconds": times[-1] - (T0_NS + 1_000)}
    assert info["message_count"] == len(times) == sum(f["message_count"] for f in info["files"])
    assert len(info["files"]) >= 2 and info["relative_file_paths"] == [f["path"] for f in info["files"]]
    first = info["files"][0]
    assert first["starting_time"]["nanoseconds_since_epoch"] == T0_NS + 1_000
    ends = [f["starting_time"]["nanoseconds_since_epoch"] + f["duration"]["nanoseconds"] for f in info["files"]]
    assert ends[-1] == times[-1]
    got, reader = read_all(tmp_path / "times")
    assert [t for _, _, t in got] == times and reader.complete


def test_an_empty_bag_has_zero_times(tmp_path):
    BagWriter(tmp_path / "empty").close()
    info = read_metadata(tmp_path / "empty")
    assert info["duration"] == {"nanoseconds": 0} and info["starting_time"] == {"nanoseconds_since_epoch": 0}


def _metadata(folder: Path) -> dict:
    return yaml.safe_load((folder / "metadata.yaml").read_text())


MALFORMED = {
    "not YAML": "rosbag2_bagfile_information: [unclosed\n",
    "no mapping": "- just\n- a list\n",
    "qos not a list": None,
    "qos not YAML": None,
    "missing name": None,
    "topics not a list": None,
    "deep nesting": "[" * 5000 + "]" * 5000,
    "binary": "\x00\xff\xfe garbage",
}


def _malformed(kind: str, info: dict) -> str:
    if MALFORMED[kind] is not None:
        return MALFORMED[kind]
    meta = info["topics_with_message_count"][0]["topic_metadata"]
    if kind == "qos not a list":
        meta["offered_qos_profiles"] = "reliability: 1\n"
    elif kind == "qos not YAML":
        meta["offered_qos_profiles"] = "- [unclosed"
    elif kind == "missing name":
        del meta["name"]
    else:
        info["topics_with_message_count"] = {"a": 1}
    return yaml.safe_dump({"rosbag2_bagfile_information": info})


@pytest.mark.parametrize("kind", sorted(MALFORMED))
def test_a_malformed_metadata_yaml_is_a_clear_error_and_exit_2_everywhere(tmp_path, capsys, kind):
    from dog_learning.bag_report import main as report_main
    from dog_tools.play_node import main as play_main
    from dog_tools.record_node import main as record_main

    folder = tmp_path / "bag"
    sent = write_small_bag(folder, "lz4", n=6)
    (folder / "metadata.yaml").write_text(_malformed(kind, _metadata(folder)["rosbag2_bagfile_information"]))
    with pytest.raises(BagError, match="metadata.yaml: "):
        read_metadata(folder)
    assert play_main([str(folder)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dog-play: ") and "metadata.yaml" in err and "Traceback" not in err
    assert report_main(["--bag", str(folder), "--namespace", "/dog"]) == 2  # the bag holds no odometry
    assert "Traceback" not in capsys.readouterr().err
    # A repair does not need metadata.yaml: it rebuilds it from the MCAP file and says so.
    assert record_main(["--repair", str(folder)]) == 0
    err = capsys.readouterr().err
    assert "rebuilt from the MCAP files" in err and "Traceback" not in err
    assert read_metadata(folder)["message_count"] == len(sent)


YAML_VALUES = st.recursive(st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=12),
                           lambda inner: st.lists(inner, max_size=3) | st.dictionaries(st.text(max_size=8), inner, max_size=3),
                           max_leaves=8)


@pytest.fixture(scope="module")
def metadata_text(tmp_path_factory):
    folder = tmp_path_factory.mktemp("meta") / "bag"
    write_small_bag(folder, "none", n=3)
    return (folder / "metadata.yaml").read_text()


def _paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for key, value in node.items():
            yield from _paths(value, prefix + (key,))
    elif isinstance(node, list):
        for i, value in enumerate(node):
            yield from _paths(value, prefix + (i,))


@pytest.mark.fuzz
@given(where=st.floats(0.0, 1.0), value=YAML_VALUES)
def test_property_metadata_with_any_node_replaced_loads_or_is_a_bag_error(tmp_path_factory, metadata_text, where, value):
    from dog_tools.bag import metadata_topics

    doc = yaml.safe_load(metadata_text)
    paths = list(_paths(doc))[1:]
    path = paths[min(int(where * len(paths)), len(paths) - 1)]
    node = doc
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    folder = tmp_path_factory.getbasetemp() / "meta_fuzz"
    folder.mkdir(exist_ok=True)
    (folder / "metadata.yaml").write_text(yaml.safe_dump(doc))
    try:
        topics = metadata_topics(read_metadata(folder))
    except BagError as exc:
        assert str(exc).startswith(str(folder / "metadata.yaml"))
        return
    for topic in topics.values():
        assert isinstance(topic.name, str) and all(isinstance(p, dict) for p in topic.offered_qos)


@pytest.mark.fuzz
@given(flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), min_size=1, max_size=4))
def test_property_metadata_with_flipped_bytes_loads_or_is_a_bag_error(tmp_path_factory, metadata_text, flips):
    from dog_tools.bag import metadata_topics

    data = bytearray(metadata_text.encode())
    for where, xor in flips:
        data[min(int(where * len(data)), len(data) - 1)] ^= xor
    folder = tmp_path_factory.getbasetemp() / "meta_flips"
    folder.mkdir(exist_ok=True)
    (folder / "metadata.yaml").write_bytes(bytes(data))
    try:
        metadata_topics(read_metadata(folder))
    except BagError:
        pass


def test_jazzy_qos_names_are_read_as_rmw_integers():
    from dog_tools.bag import offered_qos_profiles

    assert offered_qos_profiles("- reliability: reliable\n  durability: transient_local\n") == (
        {"reliability": 1, "durability": 1},)
    assert offered_qos_profiles([{"reliability": 2}]) == ({"reliability": 2},) and offered_qos_profiles("") == ()
    for bad in ("reliability: 1", "- 3", [{"reliability": "sometimes"}], [{"durability": True}]):
        with pytest.raises(ValueError):
            offered_qos_profiles(bad)


# --------------------------------------------------------------------- repair
def _cut_bag(tmp_path: Path, compression: str = "none") -> tuple[Path, list]:
    folder = tmp_path / "cut"
    sent = write_small_bag(folder, compression)
    path = mcap_files(folder)[0]
    data = path.read_bytes()
    end, _ = chunk_ends(path)[2]
    path.write_bytes(data[:end - 30])
    return folder, sent


def test_repair_keeps_every_complete_message_says_what_it_dropped_and_rosbags_reads_it(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    folder, sent = _cut_bag(tmp_path)
    before, _ = read_all(folder)
    report = repair(folder)
    assert report.kept == len(before) < len(sent) and report.rewritten == ("cut_0.mcap",)
    assert "cut inside a chunk" in str(report) and report.damage
    after, reader = read_all(folder)
    assert after == before and reader.complete and reader.report() == ""
    with AnyReader([folder], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert r.message_count == len(before)
        assert [raw for _, _, raw in r.messages()] == [d for _, d, _ in before]
    info = read_metadata(folder)
    assert info["message_count"] == len(before)
    assert info["starting_time"]["nanoseconds_since_epoch"] == before[0][2]
    assert info["duration"]["nanoseconds"] == before[-1][2] - before[0][2]
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in info["topics_with_message_count"]}
    assert qos["/dog/reward"]["offered_qos_profiles"] == QOS_YAML, "QoS kept"
    assert qos["/dog/reward"]["type_description_hash"] == FLOAT32_HASH


def test_repair_is_idempotent_and_leaves_a_sound_bag_as_it_is(tmp_path):
    folder, _ = _cut_bag(tmp_path, "zstd")
    repair(folder)
    files = {p.name: p.read_bytes() for p in folder.iterdir()}
    again = repair(folder)
    assert again.rewritten == () and again.lost == 0 and not again.damage
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == files
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut"], "nothing left beside the bag"


def test_a_failed_repair_leaves_the_bag_as_it_was_and_nothing_beside_it_and_a_later_repair_works(tmp_path, monkeypatch):
    from dog_tools import bag as bag_module

    folder, _ = _cut_bag(tmp_path)
    files = {p.name: p.read_bytes() for p in folder.iterdir()}
    real_write = bag_module.McapFileWriter.write

    def full_disk(self, *args, **kwargs):
        if self.stats.messages >= 3:
            raise OSError(28, "No space left on device")
        return real_write(self, *args, **kwargs)

    monkeypatch.setattr(bag_module.McapFileWriter, "write", full_disk)
    with pytest.raises(OSError):
        repair(folder)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cut"], "no .cut.repair left behind"
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == files
    monkeypatch.setattr(bag_module.McapFileWriter, "write", real_write)
    assert repair(folder).rewritten == ("cut_0.mcap",)


def test_a_repair_killed_midway_does_not_block_the_next(tmp_path):
    folder, _ = _cut_bag(tmp_path)
    staging = tmp_path / ".cut.repair"
    staging.mkdir()
    (staging / "cut_0.mcap").write_bytes(b"\x89MCAP0\r\nhalf")
    assert repair(folder).kept > 0
    assert not staging.exists()
    staging.mkdir()
    (staging / "notes").mkdir()  # not what a repair leaves: refused, untouched
    with pytest.raises(BagError, match="is not what a repair leaves"):
        repair(folder)
    assert (staging / "notes").is_dir()


@pytest.mark.fuzz
@given(compression=st.sampled_from(COMPRESSIONS), cut=st.floats(0.0, 1.0),
       flips=st.lists(st.tuples(st.floats(0.0, 1.0), st.integers(1, 255)), max_size=3))
def test_property_repair_of_any_damage_keeps_what_the_reader_recovers(bags, tmp_path_factory, compression, cut, flips):
    import shutil

    path, data, sent = bags[compression]
    damaged = bytearray(data[:int(cut * len(data))])
    for where, xor in flips:
        if damaged:
            damaged[min(int(where * len(damaged)), len(damaged) - 1)] ^= xor
    folder = tmp_path_factory.getbasetemp() / "repair_fuzz" / "bag"
    shutil.rmtree(folder.parent, ignore_errors=True)
    folder.mkdir(parents=True)
    (folder / "bag_0.mcap").write_bytes(bytes(damaged))
    try:
        before, _ = read_all(folder)
        report = repair(folder)
    except BagError as exc:
        assert "not an MCAP file" in str(exc)
        return
    after, reader = read_all(folder)
    assert after == before and report.kept == len(before) and reader.complete and reader.report() == ""
    assert sorted(p.name for p in folder.parent.iterdir()) == ["bag"]


def test_dog_record_repair_of_bad_bags_is_a_clear_error(tmp_path, capsys):
    from dog_tools.record_node import main as record_main

    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"this is not an mcap file at all")
    for bag in (tmp_path / "junk", tmp_path / "absent"):
        assert record_main(["--repair", str(bag)]) == 2
        err = capsys.readouterr().err
        assert err.startswith("dog-record: ") and "Traceback" not in err
    assert not (tmp_path / ".junk.repair").exists()
    folder, sent = _cut_bag(tmp_path)
    assert record_main(["--repair", str(folder)]) == 0
    assert "messages kept" in capsys.readouterr().err


# --------------------------------------------------------------------- splitting and the size the writer counts
def test_a_split_bag_reads_back_across_its_files_and_rosbags_reads_it(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    sent = write_small_bag(tmp_path / "split", "lz4", n=60, split_bytes=2500)
    files = mcap_files(tmp_path / "split")
    assert [p.name for p in files[:3]] == ["split_0.mcap", "split_1.mcap", "split_2.mcap"]
    got, reader = read_all(tmp_path / "split")
    assert got == sent and reader.complete
    with AnyReader([tmp_path / "split"], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert r.message_count == len(sent) and [raw for _, _, raw in r.messages()] == [d for _, d, _ in sent]
    for path in files[:-1]:
        from mcap.reader import make_reader

        with open(path, "rb") as f:
            summary = make_reader(f).get_summary()
        data_end = summary.chunk_indexes[-1].chunk_start_offset + summary.chunk_indexes[-1].chunk_length
        assert data_end <= 2500 + 200, "each file's data stays near the split size"


def test_the_writer_counts_the_open_chunk_exactly(tmp_path):
    for compression in COMPRESSIONS:
        bag = BagWriter(tmp_path / compression, compression, 64 * 1024)
        bag.add_topic("/dog/note", "std_msgs/msg/String")
        bag.add_topic("/dog/reward", "std_msgs/msg/Float32")
        for i in range(200):
            data = _cdr("note" if i % 2 else "reward", i)
            predicted = bag.bytes_after(len(data))
            bag.write("/dog/note" if i % 2 else "/dog/reward", data, T0_NS + i)
        bag.flush()
        written = bag.file_bytes
        if compression == "none":
            assert predicted - 15 <= written <= predicted, (predicted, written)
        else:
            assert written <= predicted, (compression, predicted, written)
        bag.close()


def test_bag_errors_on_bad_writer_settings(tmp_path):
    with pytest.raises(BagError, match="chunk size"):
        BagWriter(tmp_path / "a", "lz4", 512)
    with pytest.raises(BagError, match="compression"):
        BagWriter(tmp_path / "b", "rar")
