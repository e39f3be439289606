"""The values a user of a bag relies on: the schema text each topic is written with (checked against the installed
.msg files and rosidl's parser), the metadata.yaml rosbag2 reads, what a reader and a repair give back and say."""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest
import yaml

from dog_tools.bag import BagError, BagReader, BagWriter, message_definition, read_metadata

T0_NS = 1_700_000_000_000_000_000
SEPARATOR = "=" * 80


@pytest.fixture(autouse=True)
def fresh_definitions():
    """Each test computes the definitions it writes (message_definition caches them per process)."""
    message_definition.cache_clear()
    yield
    message_definition.cache_clear()


def _installed_text(package: str, name: str) -> str:
    return (Path(sys.prefix) / "share" / package / "msg" / f"{name}.msg").read_text()


def _expected_definition(type_name: str, text_of=_installed_text) -> str:
    """rosbag2's schema of a type, built with rosidl's .msg parser: the type's text, then each type it uses (depth
    first, in field order, each once) under a separator and `MSG: pkg/Type`."""
    from rosidl_adapter.parser import parse_message_string

    package, _, name = type_name.split("/")
    seen, pieces = {(package, name)}, [text_of(package, name).rstrip("\n")]

    def visit(package: str, name: str) -> None:
        for field in parse_message_string(package, name, text_of(package, name)).fields:
            if field.type.is_primitive_type():
                continue
            dep = ("std_msgs", "Header") if field.type.type == "Header" else (field.type.pkg_name, field.type.type)
            if dep not in seen:
                seen.add(dep)
                pieces.append(f"{SEPARATOR}\nMSG: {dep[0]}/{dep[1]}\n{text_of(*dep).rstrip(chr(10))}")
                visit(*dep)

    visit(package, name)
    return "\n".join(pieces) + "\n"


def _schemas(folder: Path) -> dict[str, tuple[str, str, str]]:
    """topic → (schema name, encoding, text) as the mcap library reads them from a bag's first file."""
    from mcap.reader import make_reader

    with open(sorted(folder.glob("*.mcap"))[0], "rb") as f:
        summary = make_reader(f).get_summary()
    return {c.topic: (summary.schemas[c.schema_id].name, summary.schemas[c.schema_id].encoding,
                      summary.schemas[c.schema_id].data.decode()) for c in summary.channels.values()}


# --------------------------------------------------------------------- message definitions
INSTALLED_TYPES = ("std_msgs/msg/Header", "sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry",
                   "diagnostic_msgs/msg/DiagnosticArray", "sensor_msgs/msg/Imu", "std_msgs/msg/Float64MultiArray",
                   "rosgraph_msgs/msg/Clock", "geometry_msgs/msg/PoseWithCovarianceStamped")


def test_a_bag_holds_the_schema_rosbag2_writes_for_each_installed_type(tmp_path):
    bag = BagWriter(tmp_path / "types", "none")
    for i, kind in enumerate(INSTALLED_TYPES):
        bag.add_topic(f"/t{i}", kind)
    bag.close()
    schemas = _schemas(tmp_path / "types")
    for i, kind in enumerate(INSTALLED_TYPES):
        assert schemas[f"/t{i}"] == (kind, "ros2msg", _expected_definition(kind)), kind
    header = _installed_text("std_msgs", "Header").rstrip("\n")
    time = _installed_text("builtin_interfaces", "Time").rstrip("\n")
    assert schemas["/t0"][2] == f"{header}\n{SEPARATOR}\nMSG: builtin_interfaces/Time\n{time}\n"


FAKE_MSGS = {
    ("fake_msgs", "Outer"): "# an outer message\n"
                            "  \n"
                            "Header header  # ROS 1 spelling of std_msgs/Header\n"
                            "int32 LIMIT=5\n"
                            "string NAME = \"a=b\"\n"
                            "string<=8 label \"x=y\"\n"
                            "float64[<=3] gains\n"
                            "Inner[] inners\n"
                            "Inner[2] pair\n"
                            "other_msgs/Bud[<=4] buds  # only here\n"
                            "string<=5[<=3] names\n"
                            "## a comment # with two\n"
                            "other_msgs/msg/Twig twig\n"
                            "   # an indented comment\n"
                            "Inner last\n",
    ("fake_msgs", "Inner"): "other_msgs/Leaf leaf\nbuiltin_interfaces/Time stamp\n",
    ("other_msgs", "Leaf"): "uint8 value\n",
    ("other_msgs", "Bud"): "bool open\n",
    ("other_msgs", "Twig"): "Leaf tip\nwstring name\n",
}


@pytest.fixture()
def fake_prefixes(tmp_path, monkeypatch):
    """Two install prefixes on AMENT_PREFIX_PATH (an empty entry between them): fake_msgs in the first, other_msgs
    and a shadowed fake_msgs/Inner in the second; std_msgs and builtin_interfaces from sys.prefix."""
    first, second = tmp_path / "first", tmp_path / "second"
    for (package, name), text in FAKE_MSGS.items():
        folder = (first if package == "fake_msgs" else second) / "share" / package / "msg"
        folder.mkdir(parents=True, exist_ok=True)
        (folder / f"{name}.msg").write_text(text)
    (second / "share" / "fake_msgs" / "msg").mkdir(parents=True)
    (second / "share" / "fake_msgs" / "msg" / "Inner.msg").write_text("int8 shadowed\n")
    monkeypatch.setenv("AMENT_PREFIX_PATH", f"{first}{os.pathsep}{os.pathsep}{second}")
    return first, second


def _fake_text(package: str, name: str) -> str:
    if (package, name) in FAKE_MSGS:
        return FAKE_MSGS[(package, name)]
    return _installed_text(package, name)


def test_the_schema_of_a_type_from_the_ament_prefixes_lists_each_type_it_uses_once(fake_prefixes, tmp_path):
    inner, leaf = FAKE_MSGS[("fake_msgs", "Inner")], FAKE_MSGS[("other_msgs", "Leaf")]
    twig = FAKE_MSGS[("other_msgs", "Twig")]
    header, time = _installed_text("std_msgs", "Header"), _installed_text("builtin_interfaces", "Time")
    expected = "\n".join([
        FAKE_MSGS[("fake_msgs", "Outer")].rstrip("\n"),
        f"{SEPARATOR}\nMSG: std_msgs/Header\n{header.rstrip()}",
        f"{SEPARATOR}\nMSG: builtin_interfaces/Time\n{time.rstrip()}",
        f"{SEPARATOR}\nMSG: fake_msgs/Inner\n{inner.rstrip()}",
        f"{SEPARATOR}\nMSG: other_msgs/Leaf\n{leaf.rstrip()}",
        f"{SEPARATOR}\nMSG: other_msgs/Bud\nbool open",
        f"{SEPARATOR}\nMSG: other_msgs/Twig\n{twig.rstrip()}",
    ]) + "\n"
    bag = BagWriter(tmp_path / "fake", "lz4")
    bag.add_topic("/outer", "fake_msgs/msg/Outer")
    bag.add_topic("/twig", "other_msgs/msg/Twig")
    bag.close()
    schemas = _schemas(tmp_path / "fake")
    assert schemas["/outer"] == ("fake_msgs/msg/Outer", "ros2msg", expected)
    assert schemas["/twig"][2] == f"{twig.rstrip()}\n{SEPARATOR}\nMSG: other_msgs/Leaf\n{leaf.rstrip()}\n"
    assert message_definition("fake_msgs/msg/Inner") == _expected_definition("fake_msgs/msg/Inner", _fake_text)


def test_the_installed_prefix_is_searched_after_the_ament_prefixes(tmp_path, monkeypatch):
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    monkeypatch.setattr(sys, "prefix", str(tmp_path / "no_prefix"))
    with pytest.raises(BagError) as exc:
        message_definition("std_msgs/msg/Header")
    searched = [str(tmp_path / "no_prefix" / "share")]
    assert str(exc.value) == f"no message definition std_msgs/msg/Header.msg under {searched}"
    (tmp_path / "no_prefix" / "share" / "std_msgs" / "msg").mkdir(parents=True)
    (tmp_path / "no_prefix" / "share" / "std_msgs" / "msg" / "Header.msg").write_text("uint32 seq\n")
    message_definition.cache_clear()
    assert message_definition("std_msgs/msg/Header") == "uint32 seq\n"


def test_a_type_that_is_not_installed_or_not_a_message_is_a_bag_error(fake_prefixes):
    first, second = fake_prefixes
    with pytest.raises(BagError) as exc:
        message_definition("fake_msgs/msg/Absent")
    searched = [str(first / "share"), str(second / "share"), str(Path(sys.prefix) / "share")]
    assert "fake_msgs/msg/Absent.msg" in str(exc.value) and str(searched) in str(exc.value)
    (first / "share" / "fake_msgs" / "msg" / "Broken.msg").write_text("NotThere field\n")
    with pytest.raises(BagError, match="fake_msgs/msg/NotThere.msg"):
        message_definition("fake_msgs/msg/Broken")
    (first / "share" / "fake_msgs" / "msg" / "Dir.msg").mkdir()
    with pytest.raises(BagError, match="fake_msgs/msg/Dir.msg"):
        message_definition("fake_msgs/msg/Dir")
    for name in ("std_msgs/msg", "std_msgs/Header", "std_msgs/srv/Header", "std_msgs/msg/Header/x"):
        with pytest.raises(BagError, match="is not a message type"):
            message_definition(name)


# --------------------------------------------------------------------- metadata.yaml
QOS_YAML = "- history: 1\n  depth: 10\n  reliability: 1\n  durability: 2\n"


def test_metadata_yaml_is_what_rosbag2_reads_for_a_split_bag(tmp_path):
    folder = tmp_path / "meta"
    bag = BagWriter(folder, "zstd", 1024, split_duration_ns=1_000_000_000)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32", QOS_YAML, "RIHS01_abc")
    bag.add_topic("/dog/note", "std_msgs/msg/String")
    bag.add_topic("/dog/quiet", "std_msgs/msg/Bool")
    times = {"/dog/reward": [T0_NS + 500, T0_NS + 100, T0_NS + 1_500_000_000, T0_NS + 1_200_000_000],
             "/dog/note": [T0_NS + 200, T0_NS + 1_300_000_000]}
    order = sorted((t, topic) for topic, ts in times.items() for t in ts)
    order[0], order[1] = order[1], order[0]  # one message out of time order
    for t, topic in order:
        bag.write(topic, b"\x00\x01\x00\x00" + bytes(4 + len(topic)), t)
    bag.close()
    assert (bag.stats.messages, bag.stats.bytes_in) == (6, 4 * (8 + 11) + 2 * (8 + 9)), "dog-record's progress line"
    text = (folder / "metadata.yaml").read_text()
    assert text.startswith("rosbag2_bagfile_information:\n  version: 8\n  storage_identifier: mcap\n")
    first_end, second_start = T0_NS + 500, T0_NS + 1_200_000_000
    assert yaml.safe_load(text) == {"rosbag2_bagfile_information": {
        "version": 8,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": 1_500_000_000 - 100},
        "starting_time": {"nanoseconds_since_epoch": T0_NS + 100},
        "message_count": 6,
        "topics_with_message_count": [
            {"topic_metadata": {"name": "/dog/reward", "type": "std_msgs/msg/Float32", "serialization_format": "cdr",
                                "offered_qos_profiles": QOS_YAML, "type_description_hash": "RIHS01_abc"},
             "message_count": 4},
            {"topic_metadata": {"name": "/dog/note", "type": "std_msgs/msg/String", "serialization_format": "cdr",
                                "offered_qos_profiles": "", "type_description_hash": ""},
             "message_count": 2},
            {"topic_metadata": {"name": "/dog/quiet", "type": "std_msgs/msg/Bool", "serialization_format": "cdr",
                                "offered_qos_profiles": "", "type_description_hash": ""},
             "message_count": 0}],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": ["meta_0.mcap", "meta_1.mcap"],
        "files": [{"path": "meta_0.mcap", "starting_time": {"nanoseconds_since_epoch": T0_NS + 100},
                   "duration": {"nanoseconds": first_end - (T0_NS + 100)}, "message_count": 3},
                  {"path": "meta_1.mcap", "starting_time": {"nanoseconds_since_epoch": second_start},
                   "duration": {"nanoseconds": 1_500_000_000 - 1_200_000_000}, "message_count": 3}],
        "custom_data": {},
        "ros_distro": "jazzy",
    }}


def _info(*entries) -> dict:
    return {"topics_with_message_count": list(entries)}


def _entry(name="/dog/odom", type_name="nav_msgs/msg/Odometry", count=3, **meta) -> dict:
    return {"topic_metadata": {"name": name, "type": type_name, **meta}, "message_count": count}


def test_the_topics_of_metadata_yaml_are_read_with_their_qos_hash_and_count():
    from dog_tools.bag import TopicMetadata, metadata_topics

    topics = metadata_topics(_info(
        _entry(offered_qos_profiles=QOS_YAML, type_description_hash="RIHS01_abc"),
        _entry("/dog/listed", "std_msgs/msg/String", 0, offered_qos_profiles=[{"reliability": "Best_Effort "}],
               type_description_hash=7),
        {"topic_metadata": {"name": "/dog/uncounted", "type": "std_msgs/msg/Bool"}}))
    assert topics == {
        "/dog/odom": TopicMetadata("/dog/odom", "nav_msgs/msg/Odometry", QOS_YAML,
                                   ({"history": 1, "depth": 10, "reliability": 1, "durability": 2},), "RIHS01_abc", 3),
        "/dog/listed": TopicMetadata("/dog/listed", "std_msgs/msg/String", "", ({"reliability": 2},), "", 0),
        "/dog/uncounted": TopicMetadata("/dog/uncounted", "std_msgs/msg/Bool", "", (), "", 0),
    }
    assert list(topics) == ["/dog/odom", "/dog/listed", "/dog/uncounted"]
    assert metadata_topics({}) == {} and metadata_topics({"topics_with_message_count": None}) == {}


MALFORMED_TOPICS = {
    "topics_with_message_count is a dict, not a list": {"topics_with_message_count": {"a": 1}},
    "topics_with_message_count[1] has no topic_metadata mapping": _info(_entry(), {"message_count": 1}),
    "topics_with_message_count[0] has no topic_metadata mapping": _info(["topic_metadata"]),
    "topics_with_message_count[2] has no topic_metadata mapping":
        _info(_entry(), _entry("/b"), {"topic_metadata": "x"}),
    "topics_with_message_count[1] has no topic name": _info(_entry(), _entry(name="")),
    "topics_with_message_count[0] has no topic name": _info(_entry(name=5)),
    "topic /dog/odom: no message type": _info(_entry(type_name="")),
    "topic /dog/x: no message type": _info(_entry("/dog/x", type_name=["nav_msgs/msg/Odometry"])),
    "topic /dog/odom: message_count -1 is not a count": _info(_entry(count=-1)),
    "topic /dog/odom: message_count True is not a count": _info(_entry(count=True)),
    "topic /dog/odom: message_count '3' is not a count": _info(_entry(count="3")),
    "topic /dog/odom: offered_qos_profiles is a dict, not a list of QoS profiles":
        _info(_entry(offered_qos_profiles="reliability: 1\n")),
    "topic /dog/q: offered_qos_profiles[1] is a int, not a QoS profile":
        _info(_entry("/dog/q", offered_qos_profiles="- {}\n- 3\n")),
    "topic /dog/odom: offered_qos_profiles[0].reliability 'sometimes' is neither an integer nor one of "
    "['best_available', 'best_effort', 'reliable', 'system_default', 'unknown']":
        _info(_entry(offered_qos_profiles=[{"reliability": "sometimes"}])),
    "topic /dog/odom: offered_qos_profiles[1].durability True is neither an integer nor one of "
    "['best_available', 'system_default', 'transient_local', 'unknown', 'volatile']":
        _info(_entry(offered_qos_profiles=[{}, {"durability": True}])),
    "topic /dog/odom: offered_qos_profiles[0].durability 1.0 is neither an integer nor one of "
    "['best_available', 'system_default', 'transient_local', 'unknown', 'volatile']":
        _info(_entry(offered_qos_profiles=[{"durability": 1.0}])),
}


@pytest.mark.parametrize("message", sorted(MALFORMED_TOPICS))
def test_a_malformed_topic_entry_is_refused_with_what_is_wrong_where(tmp_path, message):
    from dog_tools.bag import metadata_topics

    with pytest.raises(ValueError) as exc:
        metadata_topics(MALFORMED_TOPICS[message])
    assert str(exc.value) == message
    (tmp_path / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": MALFORMED_TOPICS[message]}))
    with pytest.raises(BagError) as exc:
        read_metadata(tmp_path)
    assert str(exc.value) == f"{tmp_path / 'metadata.yaml'}: {message}"


def test_qos_policies_are_read_by_name_or_number_in_any_case():
    from dog_tools.bag import offered_qos_profiles

    reliability = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3, "best_available": 4}
    durability = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3, "best_available": 4}
    for name, value in reliability.items():
        assert offered_qos_profiles([{"reliability": f" {name.upper()} "}]) == ({"reliability": value},)
    for name, value in durability.items():
        assert offered_qos_profiles(f"- durability: {name}\n  depth: 5\n") == ({"durability": value, "depth": 5},)
    assert offered_qos_profiles([{"reliability": 7, "durability": 0, "history": "keep_last"}]) == (
        {"reliability": 7, "durability": 0, "history": "keep_last"},)
    given = [{"reliability": "reliable"}]
    assert offered_qos_profiles(given) == ({"reliability": 1},) and given == [{"reliability": "reliable"}]
    for empty in (None, "", "~\n", "null", []):
        assert offered_qos_profiles(empty) == ()
    for bad, message in (("- [unclosed", "offered_qos_profiles is not YAML (while parsing"),
                         ("[" * 5000 + "]" * 5000, "offered_qos_profiles is nested too deep"),
                         (5, "offered_qos_profiles is a int, not a list of QoS profiles"),
                         ([{}, "reliable"], "offered_qos_profiles[1] is a str, not a QoS profile")):
        with pytest.raises(ValueError) as exc:
            offered_qos_profiles(bad)
        assert str(exc.value).startswith(message), (bad, str(exc.value))


def test_read_metadata_refuses_what_is_not_rosbag2_metadata(tmp_path, monkeypatch):
    path = tmp_path / "metadata.yaml"
    with pytest.raises(BagError) as exc:
        read_metadata(tmp_path)
    assert str(exc.value) == f"{tmp_path}: no metadata.yaml (not a rosbag2 folder)"
    for text in ("- a list\n", "rosbag2_bagfile_information: 3\n", "other: {}\n"):
        path.write_text(text)
        with pytest.raises(BagError) as exc:
            read_metadata(tmp_path)
        assert str(exc.value) == f"{path}: not rosbag2 metadata (no rosbag2_bagfile_information mapping)"
    path.write_text("rosbag2_bagfile_information: {message_count: 0}\n")
    assert read_metadata(tmp_path) == {"message_count": 0}

    def unreadable(self):
        raise OSError(5, "Input/output error")

    monkeypatch.setattr(Path, "read_bytes", unreadable)
    with pytest.raises(BagError) as exc:
        read_metadata(tmp_path)
    assert str(exc.value) == f"{path}: Input/output error"


# --------------------------------------------------------------------- repair
def _payload(topic: str, i: int) -> bytes:
    return f"{topic}:{i}:".encode() * (1 + i % 5)


def _write_bag(folder: Path, compression: str, messages: int, **split) -> list[tuple[str, int, int, bytes]]:
    """A bag of two topics (QoS and hash on one); (topic, log time, publish time, data) of each message sent."""
    bag = BagWriter(folder, compression, 1024, **split)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32", QOS_YAML, "RIHS01_reward")
    bag.add_topic("/dog/note", "std_msgs/msg/String")
    sent = []
    for i in range(messages):
        topic = "/dog/note" if i % 4 == 3 else "/dog/reward"
        log_ns = T0_NS - 3_000 if i == 1 else T0_NS + i * 1_000_000  # one message out of time order
        sent.append((topic, log_ns, log_ns - 7, _payload(topic, i)))
        bag.write(topic, sent[-1][3], log_ns, log_ns - 7)
    bag.close()
    return sent


def _file_records(path: Path) -> list[tuple[str, str, str, int, int, int, bytes]]:
    """(topic, schema name, schema text, sequence, log time, publish time, data) of each message (the mcap library)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(c.topic, s.name if s else "", s.data.decode() if s else "", m.sequence, m.log_time, m.publish_time,
                 m.data) for s, c, m in make_reader(f).iter_messages(log_time_order=False)]


def _chunks(path: Path) -> list[tuple[int, int, str]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [(i.chunk_start_offset, i.chunk_start_offset + i.chunk_length, i.compression)
                for i in make_reader(f).get_summary().chunk_indexes]


def _topic_entries(folder: Path) -> dict[str, tuple[str, str, str, int]]:
    info = read_metadata(folder)
    return {e["topic_metadata"]["name"]: (e["topic_metadata"]["type"], e["topic_metadata"]["offered_qos_profiles"],
                                          e["topic_metadata"]["type_description_hash"], e["message_count"])
            for e in info["topics_with_message_count"]}


@pytest.mark.parametrize("compression", ["none", "zstd"])
def test_a_repair_rewrites_only_the_damaged_file_as_it_was_written_up_to_the_damage(tmp_path, compression):
    from dog_tools.bag import repair

    folder = tmp_path / "bag"
    sent = _write_bag(folder, compression, 60, split_duration_ns=30_000_000)
    files = sorted(folder.glob("*.mcap"))
    assert [p.name for p in files] == ["bag_0.mcap", "bag_1.mcap"]
    first, last = files[0].read_bytes(), files[1].read_bytes()
    original = _file_records(files[1])
    start, end, _ = _chunks(files[1])[-1]
    files[1].write_bytes(last[:end - 20])  # the recorder killed inside the last chunk
    reader = BagReader(folder)
    kept = list(reader.messages())
    assert len(reader.damage) == 1 and 0 < len(kept) < len(sent)

    report = repair(folder)
    assert report.kept == len(kept) and report.lost == 0 and report.rewritten == ("bag_1.mcap",)
    assert report.damage == tuple(reader.damage) and report.note == ""
    assert str(report) == (f"{len(kept)} messages kept, 0 known lost; files rewritten: bag_1.mcap; "
                           f"dropped: {reader.damage[0]}")
    assert files[0].read_bytes() == first, "the sound file is untouched"
    repaired = _file_records(files[1])
    assert repaired == original[:len(repaired)] and len(repaired) == len(kept) - len(_file_records(files[0]))
    assert {c for _, _, c in _chunks(files[1])} == {"" if compression == "none" else compression}
    after = BagReader(folder)
    assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in after.messages()] == sent[:len(kept)]
    assert after.complete and after.damage == []

    info = read_metadata(folder)
    first_n = len(_file_records(files[0]))
    assert info["message_count"] == len(kept)
    assert info["starting_time"] == {"nanoseconds_since_epoch": min(t for _, t, _, _ in sent[:len(kept)])}
    assert info["duration"] == {"nanoseconds": sent[len(kept) - 1][1] - min(t for _, t, _, _ in sent)}
    assert [(f["path"], f["message_count"], f["starting_time"]["nanoseconds_since_epoch"], f["duration"]["nanoseconds"])
            for f in info["files"]] == [
        ("bag_0.mcap", first_n, sent[1][1], sent[first_n - 1][1] - sent[1][1]),
        ("bag_1.mcap", len(kept) - first_n, sent[first_n][1], sent[len(kept) - 1][1] - sent[first_n][1])]
    counts = {topic: sum(1 for m in sent[:len(kept)] if m[0] == topic) for topic in ("/dog/reward", "/dog/note")}
    assert _topic_entries(folder) == {
        "/dog/reward": ("std_msgs/msg/Float32", QOS_YAML, "RIHS01_reward", counts["/dog/reward"]),
        "/dog/note": ("std_msgs/msg/String", "", "", counts["/dog/note"])}
    assert sorted(p.name for p in folder.iterdir()) == ["bag_0.mcap", "bag_1.mcap", "metadata.yaml"]


def _corrupt_chunks(path: Path, which: list[int]) -> None:
    """Flip a byte of the last message in each of those (uncompressed) chunks: they fail their CRC."""
    data = bytearray(path.read_bytes())
    for i in which:
        data[_chunks(path)[i][1] - 1] ^= 0xFF  # the last byte of its last message
    path.write_bytes(bytes(data))


def test_a_repair_says_what_every_damaged_file_lost_and_that_metadata_yaml_was_rebuilt(tmp_path):
    from dog_tools.bag import repair

    folder = tmp_path / "bag"
    sent = _write_bag(folder, "none", 120, split_duration_ns=60_000_000)
    files = sorted(folder.glob("*.mcap"))
    assert len(files) == 2 and len(_chunks(files[0])) >= 5 and len(_chunks(files[1])) >= 3
    _corrupt_chunks(files[0], [1, 2, 3, 4])
    _corrupt_chunks(files[1], [2])
    (folder / "metadata.yaml").write_text("rosbag2_bagfile_information: [unclosed\n")
    before = BagReader(folder)
    kept = [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in before.messages()]
    damage = before.damage
    assert [d.file for d in damage] == ["bag_0.mcap"] * 4 + ["bag_1.mcap"] and all(d.messages for d in damage)
    assert len(kept) + before.lost == len(sent) and set(kept) <= set(sent)

    report = repair(folder)
    note = f"{folder / 'metadata.yaml'}: not YAML ("
    assert report.note.startswith(note) and report.note.endswith("): rebuilt from the MCAP files")
    assert (report.kept, report.lost, report.rewritten, report.damage) == (
        len(kept), before.lost, ("bag_0.mcap", "bag_1.mcap"), tuple(damage))
    assert str(report) == (f"{len(kept)} messages kept, {before.lost} known lost; "
                           f"files rewritten: bag_0.mcap, bag_1.mcap; "
                           f"dropped: {damage[0]}; {damage[1]}; {damage[2]}; 2 more; {report.note}")
    after = BagReader(folder)
    assert [(m.topic, m.log_time_ns, m.publish_time_ns, m.data) for m in after.messages()] == kept
    assert after.complete and not after.damage and read_metadata(folder)["message_count"] == len(kept)


def test_a_repair_report_lists_up_to_three_drops_and_a_sound_bag_none(tmp_path):
    from dog_tools.bag import repair

    folder = tmp_path / "bag"
    sent = _write_bag(folder, "none", 100)
    report = repair(folder)
    assert str(report) == f"{len(sent)} messages kept, 0 known lost; files rewritten: none (every file was sound)"
    _corrupt_chunks(folder / "bag_0.mcap", [0, 1, 2])
    damage = BagReader(folder)
    lost = len(sent) - len(list(damage.messages()))
    report = repair(folder)
    assert str(report) == (f"{len(sent) - lost} messages kept, {lost} known lost; files rewritten: bag_0.mcap; "
                           f"dropped: {damage.damage[0]}; {damage.damage[1]}; {damage.damage[2]}")
    folder = tmp_path / "again" / "bag"
    _write_bag(folder, "none", 100)
    _corrupt_chunks(folder / "bag_0.mcap", [0, 1, 2, 3])
    damage = BagReader(folder)
    kept = len(list(damage.messages()))
    assert str(repair(folder)) == (f"{kept} messages kept, {damage.lost} known lost; files rewritten: bag_0.mcap; "
                                   f"dropped: {damage.damage[0]}; {damage.damage[1]}; {damage.damage[2]}; 1 more")
    assert damage.orphans and damage.report() == (
        f"damaged bag: {kept} messages recovered, {damage.lost} known lost; {damage.damage[0]}; {damage.damage[1]}; "
        f"{damage.damage[2]}; 1 more; {damage.orphans} messages on undeclared channels skipped")


def test_a_failed_repair_raises_what_stopped_it_even_when_its_staging_folder_is_gone(tmp_path, monkeypatch):
    import shutil

    from dog_tools import bag as bag_module

    folder = tmp_path / "bag"
    _write_bag(folder, "none", 30)
    _corrupt_chunks(folder / "bag_0.mcap", [-1])

    def full_disk(self, *args, **kwargs):
        shutil.rmtree(self.path.parent)  # and someone cleared it away
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(bag_module.McapFileWriter, "write", full_disk)
    with pytest.raises(OSError) as exc:
        bag_module.repair(folder)
    assert exc.value.errno == 28


def _refused(folder: Path, staging: Path, kept: Path) -> None:
    from dog_tools.bag import repair

    with pytest.raises(BagError) as exc:
        repair(folder)
    assert str(exc.value) == f"{staging} exists and is not what a repair leaves: move it away first"
    assert kept.exists(), "left as it was"


def test_a_repair_refuses_a_missing_bag_and_a_staging_path_it_did_not_leave(tmp_path):
    from dog_tools.bag import repair

    with pytest.raises(BagError) as exc:
        repair(tmp_path / "absent")
    assert str(exc.value) == f"{tmp_path / 'absent'}: no such bag folder"
    folder, staging = tmp_path / "bag", tmp_path / ".bag.repair"
    _write_bag(folder, "lz4", 10)
    staging.write_text("a file")
    _refused(folder, staging, staging)
    staging.unlink()
    staging.mkdir()
    (staging / "notes.txt").write_text("mine")
    _refused(folder, staging, staging / "notes.txt")
    (staging / "notes.txt").unlink()
    (staging / "old.mcap").mkdir()
    _refused(folder, staging, staging / "old.mcap")
    (staging / "old.mcap").rmdir()
    for name in ("bag_0.mcap", "metadata.yaml", ".metadata.yaml.tmp"):
        (staging / name).write_text("left by a killed repair")
    assert repair(folder).kept == 10 and not staging.exists()


def test_a_repaired_bag_spans_from_its_earliest_kept_message_to_its_latest_in_any_file(tmp_path):
    from dog_tools.bag import repair

    folder = tmp_path / "bag"
    bag = BagWriter(folder, "none", 1024, split_bytes=1800)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32")
    times = [T0_NS + 10_000_000_000] + [T0_NS + i * 1_000_000 for i in range(1, 60)]  # a clock jump, then back
    for t in times:
        bag.write("/dog/reward", bytes(40), t)
    bag.close()
    files = sorted(folder.glob("*.mcap"), key=lambda p: int(p.stem.rpartition("_")[2]))
    assert len(files) >= 3
    counts = [len(_file_records(p)) for p in files]
    files[-1].write_bytes(files[-1].read_bytes()[:_chunks(files[-1])[-1][1] - 10])
    kept = len(list(BagReader(folder).messages()))
    assert sum(counts[:-1]) <= kept < sum(counts)
    repair(folder)
    info = read_metadata(folder)
    assert info["starting_time"] == {"nanoseconds_since_epoch": T0_NS + 1_000_000}
    assert info["duration"] == {"nanoseconds": 10_000_000_000 - 1_000_000}
    assert info["message_count"] == kept

    files[0].write_bytes(files[0].read_bytes()[:8])  # a first file with nothing in it
    files[-1].write_bytes(files[-1].read_bytes()[:_chunks(files[-1])[0][1] - 10])
    repair(folder)
    info = read_metadata(folder)
    second = times[counts[0]:counts[0] + counts[1]]
    assert info["files"][0] == {"path": files[0].name, "starting_time": {"nanoseconds_since_epoch": 0},
                                "duration": {"nanoseconds": 0}, "message_count": 0}
    assert info["starting_time"] == {"nanoseconds_since_epoch": second[0]}
    assert info["message_count"] == len(list(BagReader(folder).messages())) >= len(second)


# --------------------------------------------------------------------- the size a recording stops at
def test_the_size_bound_of_a_compressed_chunk_is_what_lz4_takes_for_incompressible_data():
    import random

    import lz4.frame
    import zstandard

    from dog_tools.bag import _compressed_bound

    rng = random.Random(3)
    for size in (1, 31, 4000, 65535, 65536, 65537, 131072, 131073, 300000):
        data = rng.randbytes(size)
        assert _compressed_bound(size) == len(lz4.frame.compress(data)) >= len(zstandard.compress(data)), size


@pytest.mark.parametrize("compression", ["none", "lz4", "zstd"])
def test_bytes_after_is_the_data_a_recording_takes_exactly_when_nothing_compresses(tmp_path, compression):
    import random

    rng = random.Random(5)
    bag = BagWriter(tmp_path / "size", compression, 1024)
    bag.add_topic("/dog/camera", "sensor_msgs/msg/Image")
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32", QOS_YAML, "RIHS01_reward")  # channel metadata counted too
    predicted = bag.bytes_after(8)
    bag.write("/dog/reward", bytes(8), T0_NS)  # the schemas' text compresses: in a chunk of its own
    bag.flush()
    assert compression != "none" or bag.file_bytes == predicted, "schemas and channels counted"
    bag.flush()  # nothing open: nothing written
    sizes = (70_000, 65_536 - 31, 140_000, 3_000) + ((0,) if compression == "none" else ())  # 31 field bytes compress
    for i, size in enumerate(sizes):
        data = rng.randbytes(size)
        predicted = bag.bytes_after(size)
        assert isinstance(predicted, int)
        bag.write("/dog/camera", data, T0_NS + i + 1)
        bag.flush()
        if compression == "zstd":
            assert predicted - 40 <= bag.file_bytes <= predicted, (size, predicted - bag.file_bytes)
        else:
            assert bag.file_bytes == predicted, (size, predicted - bag.file_bytes)
    if compression == "none":  # three channels in one chunk: each counted
        bag.add_topic("/dog/note", "std_msgs/msg/String")
        bag.write("/dog/camera", bytes(10), T0_NS + 10)
        bag.write("/dog/reward", bytes(10), T0_NS + 11)
        predicted = bag.bytes_after(10)
        bag.write("/dog/note", bytes(10), T0_NS + 12)
        bag.flush()
        assert bag.file_bytes == predicted
    bag.close()


def _foreign_bag(folder: Path, orphan: bool = False) -> list[tuple[int, int, bytes, int]]:
    """A bag another tool wrote: unchunked, a schema-less channel without QoS and one with its schema; unfinished, or
    (`orphan`) finished with a message on a channel it never declared. metadata.yaml names the schema-less topic's
    type, QoS and hash (and another type for the other: the file's schema wins). (topic, log time, data, sequence) of
    each message on a declared channel."""
    from mcap.writer import Writer

    folder.mkdir()
    stream = open(folder / "foreign_0.mcap", "wb")
    mcap = Writer(stream, use_chunking=False)
    mcap.start(profile="ros2", library="another recorder")
    schema = mcap.register_schema("std_msgs/msg/Float32", "ros2idl", b"float32 data\n")  # an encoding kept as it is
    bare = mcap.register_channel("/bare", "cdr", 0)
    unknown = mcap.register_channel("/unknown", "cdr", 0)
    typed = mcap.register_channel("/typed", "cdr", schema,
                                  {"offered_qos_profiles": QOS_YAML, "topic_type_hash": "RIHS01_t"})
    sent = []
    for i in range(7):
        topic, channel = ("/unknown", unknown) if i == 6 else ("/bare", bare) if i % 2 else ("/typed", typed)
        sent.append((topic, T0_NS + i, b"\x00\x01\x00\x00" + bytes([i]) * 4, 10 + i))
        mcap.add_message(channel, sent[-1][1], sent[-1][2], sent[-1][1], sequence=sent[-1][3])
        if orphan and i == 2:
            mcap.add_message(99, T0_NS + 100, b"lost", T0_NS + 100)
    mcap.finish() if orphan else stream.flush()  # else killed before the summary and footer
    info = {"topics_with_message_count": [
        {"topic_metadata": {"name": "/bare", "type": "std_msgs/msg/String", "offered_qos_profiles": "- depth: 3\n",
                            "type_description_hash": "RIHS01_bare"}, "message_count": 3},
        {"topic_metadata": {"name": "/typed", "type": "std_msgs/msg/Float64", "offered_qos_profiles": "- depth: 9\n",
                            "type_description_hash": "RIHS01_typed"}, "message_count": 3}]}
    (folder / "metadata.yaml").write_text(yaml.safe_dump({"rosbag2_bagfile_information": info}))
    return sent


def test_a_repair_of_another_tools_bag_keeps_what_it_declared_and_takes_the_rest_from_metadata_yaml(tmp_path):
    from mcap.reader import make_reader

    from dog_tools.bag import repair

    folder = tmp_path / "foreign"
    sent = _foreign_bag(folder)
    report = repair(folder)
    assert (report.kept, report.lost, report.rewritten) == (7, 0, ("foreign_0.mcap",))
    with open(folder / "foreign_0.mcap", "rb") as f:
        reader = make_reader(f)
        channels = {c.topic: c for c in reader.get_summary().channels.values()}
        got = [(c.topic, m.log_time, m.data, m.sequence, (s.name, s.encoding, s.data) if s else None)
               for s, c, m in reader.iter_messages(log_time_order=False)]
        chunks = {i.compression for i in reader.get_summary().chunk_indexes}
    its_schema = ("std_msgs/msg/Float32", "ros2idl", b"float32 data\n")  # the file's, not the installed one
    assert got == [(topic, t, d, seq, its_schema if topic == "/typed" else None) for topic, t, d, seq in sent]
    assert channels["/bare"].schema_id == 0, "still without a schema"
    assert channels["/typed"].metadata == {"offered_qos_profiles": QOS_YAML, "topic_type_hash": "RIHS01_t"}, "its own"
    assert channels["/bare"].metadata == {"offered_qos_profiles": "- depth: 3\n", "topic_type_hash": "RIHS01_bare"}
    assert chunks == {"lz4"}, "an unchunked file is rewritten in lz4 chunks"
    reader = BagReader(folder)
    assert {m.topic: m.type_name for m in reader.messages()} == {"/typed": "std_msgs/msg/Float32", "/bare": "",
                                                                 "/unknown": ""}
    assert reader.topics() == {"/typed": "std_msgs/msg/Float32", "/bare": "", "/unknown": ""}
    entries = yaml.safe_load((folder / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert [(e["topic_metadata"]["name"], e["topic_metadata"]["type"], e["topic_metadata"]["offered_qos_profiles"],
             e["topic_metadata"]["type_description_hash"], e["message_count"])
            for e in entries["topics_with_message_count"]] == [
        ("/typed", "std_msgs/msg/Float32", QOS_YAML, "RIHS01_t", 3),
        ("/bare", "std_msgs/msg/String", "- depth: 3\n", "RIHS01_bare", 3),
        ("/unknown", "", "", "", 1)]  # nothing names its type or hash


def test_a_repair_drops_messages_on_undeclared_channels_and_counts_them_lost(tmp_path):
    from dog_tools.bag import repair

    folder = tmp_path / "foreign"
    _foreign_bag(folder, orphan=True)
    assert BagReader(folder).report() == ""
    reader = BagReader(folder)
    list(reader.messages())
    assert reader.complete and reader.damage == [] and reader.orphans == 1
    report = repair(folder)
    assert (report.kept, report.lost, report.rewritten) == (7, 1, ("foreign_0.mcap",))
    after = BagReader(folder)
    assert len(list(after.messages())) == 7 and after.orphans == 0 and after.complete
    assert str(report).startswith("7 messages kept, 1 known lost; files rewritten: foreign_0.mcap")


def _data_end(path: Path) -> int:
    """Where a finished MCAP file's data section ends: the offset of its Data End record."""
    import struct

    data, at = path.read_bytes(), 8
    while data[at] != 0x0F:
        at += 9 + struct.unpack_from("<Q", data, at + 1)[0]
    return at


def test_bytes_after_counts_every_file_of_a_split_bag(tmp_path):
    bag = BagWriter(tmp_path / "split", "none", 1024, split_bytes=3000)
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32")
    for i in range(40):
        data = bytes(100 + i)
        predicted, files = bag.bytes_after(len(data)), len(bag.files)
        bag.write("/dog/reward", data, T0_NS + i)
        bag.flush()
        if len(bag.files) == files:  # else the message went to a new file, with its own header
            assert predicted == sum(_data_end(f.path) for f in bag.files[:-1]) + bag.files[-1].file_bytes, i
    assert len(bag.files) >= 3
    bag.close()


def test_a_yaml_error_is_told_on_one_line_of_at_most_200_characters(tmp_path):
    text = ("rosbag2_bagfile_information:\n  version: 8\n"
            "  starting_time: {nanoseconds_since_epoch: 1700000000000000000}\n"
            " extra: [1, 2]\n")  # one space short of its indent
    with pytest.raises(yaml.YAMLError) as raised:
        yaml.safe_load(text.encode())  # as read_metadata reads it
    words = " ".join(str(raised.value).split())
    assert len(words) > 200
    (tmp_path / "metadata.yaml").write_text(text)
    with pytest.raises(BagError) as exc:
        read_metadata(tmp_path)
    assert str(exc.value) == f"{tmp_path / 'metadata.yaml'}: not YAML ({words[:200]})"


# --------------------------------------------------------------------- what a reader says it lost
def _top_level(data: bytes) -> list[tuple[int, int, int]]:
    """(offset, opcode, length) of each top-level record of an MCAP file, up to its footer."""
    import struct

    out, at = [], 8
    while at < len(data) - 8:
        opcode, length = struct.unpack_from("<BQ", data, at)
        out.append((at, opcode, length))
        at += 9 + length
    return out


def _read_damaged(path: Path, data: bytes) -> tuple[int, list[tuple[int, int, int, str]], BagReader]:
    path.write_bytes(data)
    reader = BagReader(path)
    read = len(list(reader.messages()))
    assert all(d.file == path.name for d in reader.damage)
    return read, [(d.offset, d.length, d.messages, d.reason) for d in reader.damage], reader


@pytest.fixture(scope="module")
def sound_file(tmp_path_factory):
    """An uncompressed bag file of 20 messages in three chunks: its bytes, top-level records and messages per chunk."""
    folder = tmp_path_factory.mktemp("sound") / "bag"
    _write_bag(folder, "none", 20)
    data = (folder / "bag_0.mcap").read_bytes()
    records = _top_level(data)
    chunks = [(at, length) for at, opcode, length in records if opcode == 6]
    counts = [len(_file_records(folder / "bag_0.mcap"))]
    return data, records, chunks, counts[0]


def _first(records, opcode: int) -> tuple[int, int]:
    return next((at, length) for at, op, length in records if op == opcode)


def test_the_damage_of_a_cut_file_is_told_where_and_why(sound_file, tmp_path):
    data, records, chunks, total = sound_file
    path = tmp_path / "cut.mcap"
    assert _read_damaged(path, data[:5])[:2] == (0, [(0, 5, 0, "cut inside the file's magic")])
    assert _read_damaged(path, b"")[:2] == (0, [(0, 0, 0, "cut inside the file's magic")])
    for junk in (b"\x89MX", b"not an mcap file at all"):
        path.write_bytes(junk)
        with pytest.raises(BagError) as exc:
            list(BagReader(path).messages())
        assert str(exc.value) == "cut.mcap: not an MCAP file"
    chunk, _ = chunks[1]
    read, damage, _ = _read_damaged(path, data[:chunk + 4])
    assert damage == [(chunk, 4, 0, "cut inside a record's opcode and length")]
    statistics, _ = _first(records, 11)
    read, damage, reader = _read_damaged(path, data[:statistics + 4])
    assert (read, damage) == (total, [(statistics, 4, 0, "cut inside a record's opcode and length (index only)")])
    header, header_length = _first(records, 1)
    assert _read_damaged(path, data[:header + 20])[1] == [(header, 20, 0, "cut inside a header record")]
    index, index_length = _first(records, 7)
    assert _read_damaged(path, data[:index + 12])[1] == [(index, 12, 0, "cut inside a message index record")]
    chunk_index, _ = _first(records, 8)
    assert _read_damaged(path, data[:chunk_index + 12])[1] == [
        (chunk_index, 12, 0, "cut inside an index record (index only)")]
    read, damage, _ = _read_damaged(path, data[:chunk] + bytes([0x80]) + bytes(8))
    assert damage == [] and not _read_damaged(path, data[:chunk] + bytes([0x80]) + bytes(7))[2].complete
    unknown = bytearray(data[:chunk + 30])
    unknown[chunk] = 0x80
    assert _read_damaged(path, bytes(unknown))[1] == [(chunk, 30, 0, "cut inside a unknown (opcode 128) record")]
    footer, _ = _first(records, 2)
    for cut in (footer + 9 + 5, len(data) - 1):
        assert _read_damaged(path, data[:cut])[1] == [(footer, cut - footer, 0,
                                                       "cut inside the footer or the closing magic (index only)")]
    read, damage, reader = _read_damaged(path, data)
    assert (read, damage, reader.complete) == (total, [], True)


def test_the_damage_of_a_corrupt_file_is_told_where_and_why(sound_file, tmp_path):
    import struct

    data, records, chunks, total = sound_file
    path = tmp_path / "corrupt.mcap"
    footer, _ = _first(records, 2)
    read, damage, reader = _read_damaged(path, data + b"tail")
    assert damage == [
        (footer, len(data) + 4 - footer, 0, "a footer before the end of the file: corrupt, the rest is unread")]
    assert read == total and not reader.complete

    second, _ = chunks[1]
    unknown = bytearray(data)
    unknown[second] = 0x80  # an opcode no reader knows: skipped, and its messages missed
    read, damage, reader = _read_damaged(path, bytes(unknown))
    missed = total - read
    assert missed > 0 and reader.complete
    assert damage == [(footer, 0, missed, f"the summary counts {total} messages, the data section holds {read}")]

    huge = bytearray(data)
    struct.pack_into("<Q", huge, second + 1, 2**40)
    assert _read_damaged(path, bytes(huge))[1] == [
        (second, len(data) - second, 0, "a record claims 1099511627776 bytes: corrupt, the rest is unreadable")]

    chunk_index, length = _first(records, 8)
    moved = bytearray(data)
    moved[chunk_index] = 5
    read, damage, _ = _read_damaged(path, bytes(moved))
    assert (read, damage) == (total, [(chunk_index, 9 + length, 0, "a message record in the summary section: corrupt")])
    moved[chunk_index] = 6
    assert _read_damaged(path, bytes(moved))[1] == [
        (chunk_index, 9 + length, 0, "a chunk record in the summary section: corrupt")]

    statistics, length = _first(records, 11)
    bad = bytearray(data)
    struct.pack_into("<I", bad, statistics + 9 + 8 + 4 * 4 + 8 * 2, 2**31)  # its map of counts claims 2 GB
    read, damage, _ = _read_damaged(path, bytes(bad))
    assert (read, damage) == (
        total, [(statistics, 9 + length, 0, "a statistics record that does not parse (index only)")])


def test_a_record_longer_than_any_reader_takes_is_damage_even_when_the_file_holds_it(sound_file, tmp_path):
    import struct

    from dog_tools.bag import MAX_RECORD_BYTES

    data, records, chunks, total = sound_file
    second, _ = chunks[1]
    claimed = MAX_RECORD_BYTES + 1
    path = tmp_path / "sparse.mcap"
    with open(path, "wb") as f:
        f.write(data[:second] + struct.pack("<BQ", 5, claimed))
        f.truncate(second + 9 + claimed + 100)  # sparse: the bytes are there, never written
    reader = BagReader(path)
    assert len(list(reader.messages())) < total
    assert [(d.offset, d.length, d.reason) for d in reader.damage] == [
        (second, 9 + claimed + 100, f"a record claims {claimed} bytes: corrupt, the rest is unreadable")]
    with open(path, "wb") as f:  # the most a reader takes: read (a schema record of zeros, then a cut record)
        f.write(data[:second] + struct.pack("<BQ", 3, MAX_RECORD_BYTES))
        f.truncate(second + 9 + MAX_RECORD_BYTES + 4)
    reader = BagReader(path)
    list(reader.messages())
    assert [(d.offset, d.length, d.reason) for d in reader.damage] == [
        (second + 9 + MAX_RECORD_BYTES, 4, "cut inside a record's opcode and length")]


def test_a_closing_magic_that_is_wrong_is_told_and_a_statistics_record_over_1_mib_is_not_parsed(sound_file, tmp_path):
    import struct

    data, records, chunks, total = sound_file
    path = tmp_path / "end.mcap"
    footer, _ = _first(records, 2)
    bad = bytearray(data)
    bad[-1] ^= 0xFF
    assert _read_damaged(path, bytes(bad))[1] == [(footer, len(data) - footer,  0,
                                                   "cut inside the footer or the closing magic (index only)")]
    zeros = f"the summary counts 0 messages, the data section holds {total}"
    for length, damage in ((1 << 20, [(footer + 9 + (1 << 20), 0, 0, zeros)]), ((1 << 20) + 1, [])):
        extra = struct.pack("<BQ", 11, length) + bytes(length)  # a statistics record of zeros, after the real one
        read, got, _ = _read_damaged(path, data[:footer] + extra + data[footer:])
        assert (read, got) == (total, damage), length


def _chunk_damage(data: bytes, chunk: int, path: Path, edit) -> tuple[int, list[tuple[int, int, int, str]]]:
    damaged = bytearray(data)
    edit(damaged, chunk + 9)
    return _read_damaged(path, bytes(damaged))[:2]


def test_the_damage_of_a_chunk_is_told_with_the_messages_it_lost(sound_file, tmp_path):
    import struct

    from dog_tools.bag import MAX_RECORD_BYTES

    data, records, chunks, total = sound_file
    path = tmp_path / "chunk.mcap"
    (chunk, length), (second, second_length) = chunks[1], chunks[2]
    span = 9 + length
    in_chunk = sum(1 for opcode, _ in _framed_records(data[chunk + 9 + 40:chunk + span]) if opcode == 5)
    assert in_chunk > 0

    def records_length(b, body):
        struct.pack_into("<Q", b, body + 32, length - 40 + 1)

    def too_big(b, body):
        struct.pack_into("<Q", b, body + 16, MAX_RECORD_BYTES + 1)

    def at_most(b, body):
        struct.pack_into("<QI", b, body + 16, MAX_RECORD_BYTES, 0)

    def crc(b, body):
        b[chunk + span - 1] ^= 0xFF

    def no_crc_size_off(b, body):
        struct.pack_into("<I", b, body + 24, 0)
        struct.pack_into("<Q", b, body + 16, length - 40 + 5)

    footer, _ = _first(records, 2)
    counted = (footer, 0, in_chunk, f"the summary counts {total} messages, the data section holds {total - in_chunk}")
    assert _chunk_damage(data, chunk, path, records_length) == (
        total - in_chunk, [(chunk, span, 0, "a chunk whose lengths do not agree: corrupt"), counted])
    assert _chunk_damage(data, chunk, path, too_big) == (
        total - in_chunk,
        [(chunk, span, 0, f"a chunk claims {MAX_RECORD_BYTES + 1} bytes uncompressed: corrupt"), counted])
    for edit in (crc, no_crc_size_off, at_most):  # at_most: as much as a reader takes, and more than the chunk holds
        assert _chunk_damage(data, chunk, path, edit) == (
            total - in_chunk, [(chunk, span, in_chunk, "a chunk that fails its CRC: its messages are dropped")])
    read, damage = _read_damaged(path, data[:chunk + 20])[:2]
    assert damage == [(chunk, 20, 0, "a chunk cut or corrupt inside its header")]
    cut = chunk + span - 10
    read, damage = _read_damaged(path, data[:cut])[:2]
    recovered = f"{in_chunk - 1} complete messages recovered from it"
    assert damage == [(chunk, cut - chunk, 0, f"cut inside a chunk ({recovered}, "
                                              f"{cut - chunk - 9 - 40} of its {length - 40} bytes decompressed)")]
    assert read == total - sum(1 for opcode, _ in _framed_records(data[second + 9 + 40:second + 9 + second_length])
                               if opcode == 5) - 1

    damaged = bytearray(data)
    crc(damaged, chunk + 9)
    path.write_bytes(bytes(damaged))
    reader = BagReader(path)
    list(reader.messages())
    assert str(reader.damage[0]) == (f"chunk.mcap: a chunk that fails its CRC: its messages are dropped "
                                     f"(bytes {chunk}..{chunk + span}, {in_chunk} messages lost)")
    assert str(reader.damage[0].__class__("a.mcap", 3, 4, 0, "why")) == "a.mcap: why (bytes 3..7)"


def _framed_records(data: bytes) -> list[tuple[int, bytes]]:
    import struct

    out, at = [], 0
    while at + 9 <= len(data):
        opcode, length = struct.unpack_from("<BQ", data, at)
        if at + 9 + length > len(data):
            break
        out.append((opcode, data[at + 9:at + 9 + length]))
        at += 9 + length
    return out


def test_a_compressed_chunk_that_is_not_lz4_or_zstd_or_does_not_decompress_is_told(tmp_path):
    import struct

    folder = tmp_path / "lz4"
    _write_bag(folder, "lz4", 20)
    data = (folder / "lz4_0.mcap").read_bytes()
    chunks = [(at, length) for at, opcode, length in _top_level(data) if opcode == 6]
    chunk, length = chunks[1]
    body = chunk + 9
    assert data[body + 32:body + 35] == b"lz4"
    path = tmp_path / "damaged.mcap"
    renamed = bytearray(data)
    renamed[body + 32:body + 35] = b"lzz"
    read, damage, _ = _read_damaged(path, bytes(renamed))
    assert damage[0] == (chunk, 9 + length, 0, "a chunk compressed with unknown 'lzz'")
    footer = _first(_top_level(data), 2)[0]
    assert damage[1:] == [(footer, 0, 20 - read, f"the summary counts 20 messages, the data section holds {read}")]
    garbled = bytearray(data)
    garbled[body + 35 + 8:body + 35 + 12] = b"\x00\x00\x00\x00"  # the lz4 frame's magic
    read, damage, reader = _read_damaged(path, bytes(garbled))
    assert [(d[0], d[1], d[2]) for d in damage] == [(chunk, 9 + length, 0), (footer, 0, 20 - read)]
    assert damage[0][3].startswith("a chunk that does not decompress (") and "\n" not in damage[0][3]
    assert reader.compression == "lz4"
    assert struct.unpack_from("<I", data, body + 28)[0] == 3


def test_top_level_records_that_do_not_parse_are_told(tmp_path):
    import struct

    from mcap.writer import Writer

    path = tmp_path / "flat.mcap"
    with open(path, "wb") as f:
        mcap = Writer(f, use_chunking=False)
        mcap.start(profile="ros2", library="test")
        schema = mcap.register_schema("std_msgs/msg/Bool", "ros2msg", b"bool data\n")
        channel = mcap.register_channel("/flag", "cdr", schema)
        mcap.add_message(channel, T0_NS, b"\x00\x01\x00\x00\x01", T0_NS)
        f.flush()
        at = f.tell()
    bad = [struct.pack("<BQ", 5, 10) + bytes(10), struct.pack("<BQH", 3, 6, 7) + struct.pack("<I", 1000),
           struct.pack("<BQH", 4, 6, 8) + struct.pack("<I", 1000)]
    with open(path, "ab") as f:
        f.write(b"".join(bad))
    reader = BagReader(path)
    assert [(m.topic, m.type_name, m.data) for m in reader.messages()] == [
        ("/flag", "std_msgs/msg/Bool", b"\x00\x01\x00\x00\x01")]
    assert [(d.offset, d.length, d.messages, d.reason) for d in reader.damage] == [
        (at, 10, 1, "a message record too short: corrupt"),
        (at + 19, 6, 0, "a schema record that does not parse"),
        (at + 34, 6, 0, "a channel record that does not parse")]
    assert reader.report() == (f"damaged bag: 1 messages recovered, 1 known lost; flat.mcap: a message record too "
                               f"short: corrupt (bytes {at}..{at + 10}, 1 messages lost); flat.mcap: a schema record "
                               f"that does not parse (bytes {at + 19}..{at + 25}); flat.mcap: a channel record that "
                               f"does not parse (bytes {at + 34}..{at + 40})")
    assert reader.topics() == {"/flag": "std_msgs/msg/Bool"} and reader.schema_of(channel).data == b"bool data\n"


def test_an_unknown_compression_is_named_in_at_most_20_characters(sound_file, tmp_path):
    import struct

    data, records, chunks, total = sound_file
    chunk, length = chunks[1]
    body = data[chunk + 9:chunk + 9 + length]
    name = b"a-compression-nobody-knows"
    renamed = struct.pack("<BQ", 6, length + len(name)) + body[:28] + struct.pack("<I", len(name)) + name + body[32:]
    path = tmp_path / "named.mcap"
    read, damage, _ = _read_damaged(path, data[:chunk] + renamed + data[chunk + 9 + length:])
    assert damage[0] == (chunk, 9 + length + len(name), 0, f"a chunk compressed with unknown {name.decode()[:20]!r}")


# --------------------------------------------------------------------- the files of a bag, decoded messages
def test_the_files_of_a_bag_are_found_in_recording_order(tmp_path):
    from dog_tools.bag import mcap_file, mcap_files

    folder = tmp_path / "dog_run"
    folder.mkdir()
    for name in ("dog_run_10.mcap", "dog_run_2.mcap", "dog_run_0.mcap", "notes.txt", "extra.mcap", "dog_run.mcap",
                 "dog_run_x.mcap"):
        (folder / name).write_bytes(b"")
    (folder / "dir.mcap").mkdir()
    assert [p.name for p in mcap_files(folder)] == [
        "dog_run.mcap", "dog_run_0.mcap", "dog_run_2.mcap", "dog_run_10.mcap", "dog_run_x.mcap", "extra.mcap"]
    assert mcap_file(folder) == folder / "dog_run.mcap"
    assert mcap_files(folder / "dog_run_2.mcap") == [folder / "dog_run_2.mcap"]
    assert mcap_file(folder / "dog_run_10.mcap") == folder / "dog_run_10.mcap"
    for bad, message in ((tmp_path / "absent", "no such bag (a rosbag2 folder or an .mcap file)"),
                         (folder / "notes.txt", "no such bag (a rosbag2 folder or an .mcap file)"),
                         (folder / "dir.mcap", "no .mcap file in this folder (not an MCAP rosbag2 bag)")):
        for find in (mcap_files, mcap_file):
            with pytest.raises(BagError) as exc:
                find(bad)
            assert str(exc.value) == f"{bad}: {message}"


def test_decoded_gives_the_values_of_the_topics_asked_for(tmp_path):
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float32, String

    from dog_tools.bag import decoded

    bag = BagWriter(tmp_path / "values", "zstd")
    bag.add_topic("/dog/reward", "std_msgs/msg/Float32")
    bag.add_topic("/dog/note", "std_msgs/msg/String")
    for i in range(4):
        bag.write("/dog/reward", serialize_message(Float32(data=i / 2)), T0_NS + i)
        bag.write("/dog/note", serialize_message(String(data=f"n{i}")), T0_NS + i)
    bag.close()
    assert [(topic, t, m.data) for topic, t, m in decoded(tmp_path / "values", ["/dog/reward"])] == [
        ("/dog/reward", T0_NS + i, i / 2) for i in range(4)]
    assert [m.data for _, _, m in decoded(tmp_path / "values", None)] == [v for i in range(4) for v in (i / 2, f"n{i}")]


def test_decoded_skips_and_counts_what_does_not_decode(tmp_path):
    from mcap.writer import Writer
    from rclpy.serialization import serialize_message
    from std_msgs.msg import Float32

    path = tmp_path / "mixed.mcap"
    with open(path, "wb") as f:
        mcap = Writer(f)
        mcap.start(profile="ros2", library="test")
        float32 = mcap.register_schema("std_msgs/msg/Float32", "ros2msg", b"float32 data\n")
        good = mcap.register_channel("/good", "cdr", float32)
        damaged = mcap.register_schema("x/msg/Y", "ros2msg", b"no_such/Type z\n")
        broken = mcap.register_channel("/broken", "cdr", damaged)
        bare = mcap.register_channel("/bare", "cdr", 0)
        for i in range(3):
            mcap.add_message(good, T0_NS + i, serialize_message(Float32(data=float(i))) if i != 1 else b"\x00", T0_NS)
            mcap.add_message(broken, T0_NS + i, b"\x00\x01\x00\x00" + bytes(4), T0_NS)
            mcap.add_message(bare, T0_NS + i, b"\x00\x01\x00\x00" + bytes(4), T0_NS)
        mcap.finish()
    reader = BagReader(path)
    assert [(topic, t, m.data) for topic, t, m in reader.decoded()] == [
        ("/good", T0_NS, 0.0), ("/good", T0_NS + 2, 2.0)]
    assert reader.undecodable == 7
    assert [m.data for _, _, m in reader.decoded(["/good"])] == [0.0, 2.0] and reader.undecodable == 1


# --------------------------------------------------------------------- writing
def test_a_writer_refuses_bad_settings_and_a_folder_in_use(tmp_path):
    from dog_tools.bag import MAX_CHUNK_SIZE_BYTES

    chunk_size = "the chunk size must be between 1 KB and 64 MiB"
    for kwargs, message in (({"compression": "rar"}, "compression must be one of ('none', 'lz4', 'zstd'), got 'rar'"),
                            ({"chunk_size_bytes": 1023}, chunk_size),
                            ({"chunk_size_bytes": MAX_CHUNK_SIZE_BYTES + 1}, chunk_size),
                            ({"split_bytes": -1}, "split sizes and durations must be >= 0"),
                            ({"split_duration_ns": -1}, "split sizes and durations must be >= 0")):
        with pytest.raises(BagError) as exc:
            BagWriter(tmp_path / "bad", **kwargs)
        assert str(exc.value) == message and not (tmp_path / "bad").exists()
    for size in (1024, MAX_CHUNK_SIZE_BYTES):
        BagWriter(tmp_path / f"ok{size}", chunk_size_bytes=size).close()
    (tmp_path / "empty").mkdir()
    BagWriter(tmp_path / "empty").close()
    (tmp_path / "file").write_text("x")
    for used in (tmp_path / "empty", tmp_path / "file"):
        with pytest.raises(BagError) as exc:
            BagWriter(used)
        assert str(exc.value) == f"{used}: exists and is not an empty folder (a bag is never overwritten)"
    assert BagWriter(tmp_path / "deep" / "er" / "bag").file == tmp_path / "deep" / "er" / "bag" / "bag_0.mcap"


def test_a_writer_numbers_each_topics_messages_across_files_and_keeps_publish_times(tmp_path):
    bag = BagWriter(tmp_path / "seq", "none", 1024, split_duration_ns=10)
    first = bag.add_topic("/a", "std_msgs/msg/Bool")
    assert bag.add_topic("/a", "std_msgs/msg/Float32") is first and first.type_name == "std_msgs/msg/Bool"
    bag.add_topic("/b", "std_msgs/msg/Bool")
    for i in range(12):
        bag.write("/a" if i % 3 else "/b", bytes([i]), T0_NS + i, None if i % 2 else T0_NS - i if i else 0)
    bag.write("/a", b"late", T0_NS + 12)
    bag.close()
    assert bag.closed
    bag.close()
    files = sorted((tmp_path / "seq").glob("*.mcap"), key=lambda p: int(p.stem.rpartition("_")[2]))
    assert [p.name for p in files] == ["seq_0.mcap", "seq_1.mcap"], "a new file once 10 ns have passed"
    got = [r for p in files for r in _file_records(p)]
    counts = {"/a": 0, "/b": 0}
    expected = []
    for i in range(12):
        topic = "/a" if i % 3 else "/b"
        expected.append((topic, counts[topic], T0_NS + i, T0_NS + i if i % 2 else T0_NS - i if i else 0, bytes([i])))
        counts[topic] += 1
    expected.append(("/a", counts["/a"], T0_NS + 12, T0_NS + 12, b"late"))
    assert [(t, seq, log, pub, d) for t, _, _, seq, log, pub, d in got] == expected
    assert [len(_file_records(p)) for p in files] == [10, 3]
    second = BagReader(files[1]).messages()
    assert [(m.topic, m.sequence, m.log_time_ns, m.publish_time_ns, m.data) for m in second] == expected[10:]


@pytest.mark.parametrize("compression", ["lz4", "zstd"])
def test_a_chunk_of_several_mib_reads_back_whole(tmp_path, compression):
    import random

    rng = random.Random(7)
    bag = BagWriter(tmp_path / "big", compression, 8 * 2**20)
    bag.add_topic("/dog/camera", "sensor_msgs/msg/Image")
    sent = [rng.randbytes(100_000) + bytes(200_000) for _ in range(10)]  # 3 MB, in one chunk
    for i, data in enumerate(sent):
        bag.write("/dog/camera", data, T0_NS + i)
    bag.close()
    assert len(_chunks(bag.file)) == 1
    reader = BagReader(tmp_path / "big")
    assert [m.data for m in reader.messages()] == sent and reader.damage == []


def test_a_bag_file_that_went_away_is_a_bag_error(tmp_path):
    folder = tmp_path / "gone"
    _write_bag(folder, "lz4", 5)
    reader = BagReader(folder)
    (folder / "gone_0.mcap").unlink()
    with pytest.raises(BagError) as exc:
        list(reader.messages())
    assert str(exc.value) == f"{folder / 'gone_0.mcap'}: No such file or directory"


def test_a_split_is_due_once_the_file_would_pass_its_size_and_never_for_its_first_message(tmp_path):
    bag = BagWriter(tmp_path / "sizes", "none", 1024, split_bytes=1)
    bag.add_topic("/a", "std_msgs/msg/Bool")
    bag.write("/a", bytes(50), T0_NS)
    assert len(bag.files) == 1, "a file's first message stays in it, however big"
    bag.write("/a", bytes(50), T0_NS + 1)
    assert len(bag.files) == 2
    bag.close()
    probe = BagWriter(tmp_path / "probe", "none", 1024)
    probe.add_topic("/a", "std_msgs/msg/Bool")
    probe.write("/a", bytes(50), T0_NS)
    limit = probe.current.data_bytes(50)
    probe.close()
    for split_bytes, files in ((limit, 1), (limit - 1, 2)):
        bag = BagWriter(tmp_path / f"at{split_bytes}", "none", 1024, split_bytes=split_bytes)
        bag.add_topic("/a", "std_msgs/msg/Bool")
        bag.write("/a", bytes(50), T0_NS)
        bag.write("/a", bytes(50), T0_NS + 1)
        assert len(bag.files) == files, split_bytes
        bag.close()


def test_a_bag_file_is_what_rosbag2_writes_a_profile_channels_and_size_for(tmp_path):
    from mcap.reader import make_reader

    folder = tmp_path / "file"
    _write_bag(folder, "lz4", 8, split_duration_ns=4_000_000)
    with open(folder / "file_0.mcap", "rb") as f:
        reader = make_reader(f)
        header, summary = reader.get_header(), reader.get_summary()
    assert (header.profile, header.library) == ("ros2", "bionic-dog dog-record")
    assert sorted((c.topic, c.message_encoding, c.metadata["offered_qos_profiles"], c.metadata["topic_type_hash"])
                  for c in summary.channels.values()) == [("/dog/note", "cdr", "", ""),
                                                          ("/dog/reward", "cdr", QOS_YAML, "RIHS01_reward")]
    bag = BagWriter(tmp_path / "open", "none")
    bag.add_topic("/a", "std_msgs/msg/Bool")
    bag.add_topic("/b", "std_msgs/msg/Bool")
    bag.add_topic("/untyped", "")
    bag.write("/a", bytes(10), T0_NS)
    bag.flush()
    assert bag.file_bytes == bag.file.stat().st_size
    bag.close()
    assert bag.file_bytes == bag.file.stat().st_size > 0
    with open(bag.file, "rb") as f:
        summary = make_reader(f).get_summary()
    assert [(s.name, s.encoding) for s in summary.schemas.values()] == [("std_msgs/msg/Bool", "ros2msg")], "one a type"
    assert {c.topic: c.schema_id for c in summary.channels.values()} == {
        "/a": next(iter(summary.schemas)), "/b": next(iter(summary.schemas)), "/untyped": 0}


def test_decoded_builds_each_topics_decoder_once(tmp_path, monkeypatch):
    from mcap_ros2.decoder import DecoderFactory

    folder = tmp_path / "bag"
    _write_bag(folder, "lz4", 12, split_duration_ns=5_000_000)
    built = []
    decoder_for = DecoderFactory.decoder_for
    monkeypatch.setattr(DecoderFactory, "decoder_for", lambda self, encoding, schema: (
        built.append(schema.name), decoder_for(self, encoding, schema))[1])
    reader = BagReader(folder)
    values = list(reader.decoded())
    assert len(values) + reader.undecodable == 12 and len({p.name for p in folder.glob("*.mcap")}) == 3
    assert built == ["std_msgs/msg/Float32", "std_msgs/msg/String"]


def test_an_empty_message_record_at_the_end_of_a_chunk_is_told_and_counted(sound_file, tmp_path):
    import struct
    import zlib

    data, records, chunks, total = sound_file
    chunk, length = chunks[1]
    body = data[chunk + 9:chunk + 9 + length]
    raw = body[40:] + struct.pack("<BQ", 5, 0)  # a message record of no bytes closes the chunk
    rebuilt = (struct.pack("<BQ", 6, length + 9) + body[:16] + struct.pack("<QI", len(raw), zlib.crc32(raw))
               + body[28:32] + struct.pack("<Q", len(raw)) + raw)
    path = tmp_path / "empty.mcap"
    read, damage, reader = _read_damaged(path, data[:chunk] + rebuilt + data[chunk + 9 + length:])
    assert damage[0] == (chunk, 0, 1, "a message record too short: corrupt")  # at its chunk, its own length
    flipped = bytearray(rebuilt)
    flipped[-10] ^= 0xFF  # the chunk fails its CRC: the empty record counted among its messages
    in_chunk = sum(1 for opcode, _ in _framed_records(raw) if opcode == 5)
    read, damage, reader = _read_damaged(path, data[:chunk] + bytes(flipped) + data[chunk + 9 + length:])
    assert damage[0] == (chunk, 9 + length + 9, in_chunk, "a chunk that fails its CRC: its messages are dropped")


def _chunk_claiming(data: bytes, chunk: int, uncompressed_size: int) -> bytes:
    """The file with that chunk claiming `uncompressed_size` bytes and no CRC (0: none computed)."""
    import struct

    damaged = bytearray(data)
    struct.pack_into("<QI", damaged, chunk + 9 + 16, uncompressed_size, 0)
    return bytes(damaged)


@pytest.mark.parametrize("compression", ["lz4", "zstd"])
def test_a_chunk_is_decompressed_no_further_than_it_claims(tmp_path, compression):
    import random
    import struct
    import tracemalloc

    import lz4.frame
    import zstandard

    rng = random.Random(11)
    bag = BagWriter(tmp_path / "big", compression, 8 * 2**20)
    bag.add_topic("/dog/camera", "sensor_msgs/msg/Image")
    for i in range(30):
        bag.write("/dog/camera", rng.randbytes(50_000) + bytes(50_000), T0_NS + i)
    bag.close()
    data = bag.file.read_bytes()
    (chunk, length), = [(at, length) for at, opcode, length in _top_level(data) if opcode == 6]
    name = struct.unpack_from("<I", data, chunk + 9 + 28)[0]
    compressed = data[chunk + 9 + 32 + name + 8:chunk + 9 + length]
    raw = lz4.frame.decompress(compressed) if compression == "lz4" else zstandard.decompress(compressed)
    claimed = 3 * 2**19  # 1.5 MiB of the 3 MB it holds
    ends, at = [], 0
    for opcode, body in _framed_records(raw):
        at += 9 + len(body)
        ends.append((opcode, at))
    within = sum(1 for opcode, end in ends if opcode == 5 and end <= claimed)
    path = tmp_path / "claims.mcap"
    read, damage, _ = _read_damaged(path, _chunk_claiming(data, chunk, claimed))
    assert 0 < read == within < 30, "the messages within what it claims, and no more"
    assert [d[3] for d in damage] == [f"the summary counts 30 messages, the data section holds {within}"]
    read, damage, _ = _read_damaged(path, _chunk_claiming(data, chunk, len(raw) + 100))
    assert (read, damage) == (0, [(chunk, 9 + length, 30, "a chunk that fails its CRC: its messages are dropped")])

    zeros = bytes(64 * 2**20)  # compresses to next to nothing
    bomb = lz4.frame.compress(zeros) if compression == "lz4" else zstandard.compress(zeros)
    del zeros
    record = (struct.pack("<QQQI", T0_NS, T0_NS, 1000, 0) + struct.pack("<I", len(compression)) + compression.encode()
              + struct.pack("<Q", len(bomb)) + bomb)
    tracemalloc.start()
    try:
        read, damage, _ = _read_damaged(path, data[:chunk] + struct.pack("<BQ", 6, len(record)) + record)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    assert peak < 16 * 2**20, f"{peak / 2**20:.0f} MiB for a chunk claiming 1000 bytes"
    assert (read, damage) == (0, []), "1000 zero bytes: records of an unknown opcode, skipped"


def test_a_cut_lz4_chunk_gives_what_its_frame_holds_up_to_the_cut(tmp_path):
    import random
    import struct

    import lz4.frame

    rng = random.Random(13)
    bag = BagWriter(tmp_path / "cut", "lz4", 8 * 2**20)
    bag.add_topic("/dog/camera", "sensor_msgs/msg/Image")
    sent = [rng.randbytes(30_000) for _ in range(10)]  # incompressible: the frame's blocks are stored as they are
    for i, data in enumerate(sent):
        bag.write("/dog/camera", data, T0_NS + i)
    bag.close()
    data = bag.file.read_bytes()
    (chunk, length), = [(at, length) for at, opcode, length in _top_level(data) if opcode == 6]
    start = chunk + 9 + 32 + 3 + 8
    raw_size = struct.unpack_from("<Q", data, chunk + 9 + 16)[0]
    cut = chunk + 9 + length // 2
    held = lz4.frame.LZ4FrameDecompressor().decompress(data[start:cut])
    complete = sum(1 for opcode, _ in _framed_records(held) if opcode == 5)
    read, damage, _ = _read_damaged(tmp_path / "cut.mcap", data[:cut])
    assert 0 < read == complete < 10
    assert damage == [(chunk, cut - chunk, 0, f"cut inside a chunk ({complete} complete messages recovered from it, "
                                              f"{len(held)} of its {raw_size} bytes decompressed)")]


def test_a_decompression_error_is_quoted_on_one_line_of_at_most_80_characters(tmp_path, monkeypatch):
    import lz4.frame

    folder = tmp_path / "lz4"
    _write_bag(folder, "lz4", 10)
    data = (folder / "lz4_0.mcap").read_bytes()
    (chunk, length), = [(at, length) for at, opcode, length in _top_level(data) if opcode == 6][:1]
    error = "LZ4F_decompress failed\n  with code: " + "ERROR_" * 20

    class Failing:
        def decompress(self, data, max_length):
            raise RuntimeError(error)

    monkeypatch.setattr(lz4.frame, "LZ4FrameDecompressor", Failing)
    read, damage, _ = _read_damaged(tmp_path / "failing.mcap", data)
    quoted = " ".join(error.split())[:80]
    assert damage[0] == (chunk, 9 + length, 0, f"a chunk that does not decompress ({quoted})")


def test_records_after_one_that_does_not_parse_in_a_chunk_are_still_read(sound_file, tmp_path):
    import struct
    import zlib

    data, records, chunks, total = sound_file
    chunk, length = chunks[1]
    body = data[chunk + 9:chunk + 9 + length]
    claims_1000 = struct.pack("<BQH", 3, 6, 9) + struct.pack("<I", 1000)  # a name longer than the record
    for bad, reason, lost in ((struct.pack("<BQ", 5, 3) + bytes(3), "a message record too short: corrupt", 1),
                              (claims_1000, "a schema record that does not parse", 0),
                              (b"\x04" + claims_1000[1:], "a channel record that does not parse", 0)):
        raw = bad + body[40:]
        rebuilt = (struct.pack("<BQ", 6, 40 + len(raw)) + body[:16] + struct.pack("<QI", len(raw), zlib.crc32(raw))
                   + body[28:32] + struct.pack("<Q", len(raw)) + raw)
        read, damage, _ = _read_damaged(tmp_path / "bad.mcap", data[:chunk] + rebuilt + data[chunk + 9 + length:])
        assert read == total and damage[0] == (chunk, len(bad) - 9, lost, reason), reason


def test_a_chunk_claiming_the_most_a_reader_takes_is_cut_and_the_summary_declares_nothing(sound_file, tmp_path):
    import struct

    from dog_tools.bag import MAX_RECORD_BYTES

    data, records, chunks, total = sound_file
    path = tmp_path / "claims.mcap"
    chunk, _ = chunks[1]
    claims = bytearray(data)
    struct.pack_into("<Q", claims, chunk + 1, MAX_RECORD_BYTES)  # past the end of the file, and no more than allowed
    read, damage, _ = _read_damaged(path, bytes(claims))
    assert len(damage) == 1 and damage[0][:3] == (chunk, len(data) - chunk, 0)
    assert damage[0][3].startswith("cut inside a chunk (")
    lost = bytearray(data)
    lost[chunks[0][0] + 9 + chunks[0][1] - 1] ^= 0xFF  # the chunk that declares the channels fails its CRC
    read, damage, reader = _read_damaged(path, bytes(lost))
    assert read == 0 and reader.orphans == total - damage[0][2]
    assert reader.topics() == {}, "the channels the summary repeats are not read"


def test_a_repair_writes_each_file_with_its_own_schema_of_a_topic(tmp_path):
    from mcap.reader import make_reader
    from mcap.writer import Writer

    from dog_tools.bag import repair

    folder = tmp_path / "changed"
    folder.mkdir()
    for i, (name, text) in enumerate((("std_msgs/msg/Float32", b"float32 data\n"),
                                       ("std_msgs/msg/Float64", b"float64 data\n"))):
        stream = open(folder / f"changed_{i}.mcap", "wb")
        mcap = Writer(stream)
        mcap.start(profile="ros2", library="another recorder")
        channel = mcap.register_channel("/value", "cdr", mcap.register_schema(name, "ros2msg", text))
        mcap.add_message(channel, T0_NS + i, b"\x00\x01\x00\x00" + bytes(8), T0_NS + i)
        mcap.flush()
        stream.flush()  # killed before its summary and footer
    repair(folder)
    for i, name in enumerate(("std_msgs/msg/Float32", "std_msgs/msg/Float64")):
        with open(folder / f"changed_{i}.mcap", "rb") as f:
            assert [s.name for s in make_reader(f).get_summary().schemas.values()] == [name]


def test_a_reader_is_complete_only_once_it_has_read_every_file_to_its_footer(tmp_path):
    folder = tmp_path / "bag"
    _write_bag(folder, "lz4", 6, split_duration_ns=3_000_000)
    reader = BagReader(folder)
    assert (reader.path, reader.channels, reader.complete) == (folder / "bag_0.mcap", {}, False)
    for _ in reader.messages():
        assert not reader.complete
        break
    assert not reader.complete, "stopped before the end"
    list(reader.messages())
    assert reader.complete


def test_a_reader_not_yet_read_reports_nothing_read_lost_or_seen(tmp_path):
    _write_bag(tmp_path / "bag", "lz4", 5)
    reader = BagReader(tmp_path / "bag")
    assert (reader.read, reader.orphans, reader.undecodable, reader.lost, reader.report()) == (0, 0, 0, 0, "")
    assert (reader.damage, reader.compression, reader.topics(), reader.schema_of(1)) == ([], "", {}, None)
    assert not reader.complete
