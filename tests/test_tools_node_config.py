"""dog-record, dog-play and dog-view settings without DDS: each refusal by its message, the command lines as ros2 bag's
spellings, the QoS the recorder subscribes and the player publishes with, what metadata.yaml gets."""

from __future__ import annotations

import time
from types import SimpleNamespace

import pytest
import yaml

from dog_tools.bag import BagError, BagWriter
from dog_tools.node_config import (BEST_EFFORT, RELIABLE, TRANSIENT_LOCAL, VOLATILE, PlayConfig, RecordClock,
                                   RecordConfig, ViewConfig, bag_topics, offered_qos_yaml, play_config, play_parser,
                                   record_config, record_parser, replay_policy, subscription_policy)


def _record(*argv: str) -> RecordConfig:
    return record_config(record_parser().parse_args(list(argv)))


def _play(*argv: str) -> PlayConfig:
    return play_config(play_parser().parse_args(list(argv)))


def test_record_takes_ros2_bag_record_spellings():
    config = _record("-o", "run", "/dog/a", "/dog/b", "-d", "30", "-b", "1000000", "-s", "mcap")
    assert (config.output, config.topics, config.max_bag_duration, config.max_bag_size, config.storage) == (
        "run", ("/dog/a", "/dog/b"), 30.0, 1_000_000, "mcap")
    assert _record("--topics", "/dog/a", "--", "/dog/b").topics == ("/dog/a", "/dog/b"), "flag topics first"
    assert _record("/dog/b", "--topics", "/dog/a").topics == ("/dog/a", "/dog/b")
    assert _record("-a").all_topics and _record("--all").all_topics and _record("--all-topics").all_topics
    assert _record("--max-bag-duration", "5", "--max-bag-size", "7").max_bag_size == 7
    assert _record("--chunk-size-kb", "64", "--nice", "0", "--scene-hz", "5").chunk_size_kb == 64
    assert _record() == RecordConfig(), "no arguments: the documented defaults"
    with pytest.raises(ValueError) as refused:
        _record("-s", "sqlite3")
    assert str(refused.value) == "storage must be one of ('mcap',), got 'sqlite3'", "-s is --storage"


def test_record_defaults_are_the_documented_ones():
    c = RecordConfig()
    assert (c.output, c.topics, c.all_topics, c.namespace, c.robot, c.storage, c.compression) == (
        "", (), False, "/dog", "bionic_dog", "mcap", "lz4")
    assert (c.chunk_size_kb, c.flush_period_s, c.max_duration_s, c.max_size_mb, c.max_bag_size, c.max_bag_duration) == (
        512, 1.0, 0.0, 0.0, 0, 0.0)
    assert (c.queue_depth, c.discovery_period_s, c.progress_period_s, c.scene_hz, c.nice, c.executor) == (
        1000, 0.5, 1.0, 0.0, 10, "events")


def _refused(make, message: str, **values) -> None:
    """`make(**values)` raises ValueError with exactly `message`."""
    with pytest.raises(ValueError) as refused:
        make(**values)
    assert str(refused.value) == message


CHUNK_OR_QUEUE = "chunk_size_kb must be in 1..65536 and queue_depth >= 1"
LIMITS = ("max_duration_s, max_size_mb, max_bag_size, max_bag_duration, progress_period_s and scene_hz must be >= 0")
RECORD_REFUSALS = [
    ("compression must be one of ('none', 'lz4', 'zstd'), got 'rar'", dict(compression="rar")),
    ("executor must be one of ('events', 'single'), got 'multi'", dict(executor="multi")),
    ("storage must be one of ('mcap',), got 'sqlite3'", dict(storage="sqlite3")),
    (CHUNK_OR_QUEUE, dict(chunk_size_kb=0)),
    (CHUNK_OR_QUEUE, dict(queue_depth=0)),
    ("nice must be in 0..19", dict(nice=20)),
    ("flush_period_s and discovery_period_s must be > 0", dict(flush_period_s=0.0)),
    (LIMITS, dict(max_size_mb=-1.0)),
    ("give topics or --all-topics (-a), not both", dict(all_topics=True, topics=("/dog/a",))),
    ("topic 'joint_states': give absolute names (/dog/joint_states)", dict(topics=("/dog/a", "joint_states"))),
    ("unknown robot 'no_such_dog': one of ('bionic_dog', 'go1', 'go2') or a spec file (.yaml)", dict(robot="no_such_dog")),
]


@pytest.mark.parametrize("message, values", RECORD_REFUSALS, ids=lambda x: str(x)[:40])
def test_record_refuses_each_bad_setting_by_name(message, values):
    _refused(RecordConfig, message, **values)


@pytest.mark.parametrize("field", ["max_duration_s", "max_size_mb", "max_bag_size", "max_bag_duration",
                                   "progress_period_s", "scene_hz"])
def test_each_limit_may_be_zero_but_not_negative(field):
    RecordConfig(**{field: 0})
    _refused(RecordConfig, LIMITS, **{field: -1})


def test_record_bounds_are_inclusive():
    from dog_tools.bag import MAX_CHUNK_SIZE_BYTES

    top = MAX_CHUNK_SIZE_BYTES // 1024
    assert RecordConfig(chunk_size_kb=1).chunk_size_kb == 1 and RecordConfig(chunk_size_kb=top).chunk_size_kb == top
    assert top == 65536
    _refused(RecordConfig, CHUNK_OR_QUEUE, chunk_size_kb=top + 1)
    RecordConfig(queue_depth=1, nice=0, discovery_period_s=1e-3)
    RecordConfig(nice=19)
    _refused(RecordConfig, "nice must be in 0..19", nice=-1)
    _refused(RecordConfig, "flush_period_s and discovery_period_s must be > 0", discovery_period_s=0.0)
    RecordConfig(all_topics=True)
    RecordConfig(topics=("/dog/a",), robot="go1", compression="zstd", executor="single")


def test_the_recording_clock_starts_at_the_wall_clock_and_ignores_its_jumps(monkeypatch):
    before = time.time_ns()
    clock = RecordClock()
    start = clock.now_ns()
    assert before <= start <= time.time_ns() + 1, "log times are wall-clock times"
    real = time.time_ns
    monkeypatch.setattr(time, "time_ns", lambda: real() - 3600 * 10**9)  # the wall clock set back an hour
    time.sleep(0.01)
    later = clock.now_ns()
    assert 10**7 <= later - start < 10**9, "log times follow the monotonic clock once recording has started"


def _endpoint(reliability: int, durability: int, depth: int = 10) -> SimpleNamespace:
    from rclpy.qos import QoSProfile

    return SimpleNamespace(qos_profile=QoSProfile(depth=depth, reliability=reliability, durability=durability))


def test_the_recorder_subscribes_with_what_every_publisher_offers():
    assert subscription_policy([_endpoint(RELIABLE, VOLATILE)]) == (RELIABLE, VOLATILE)
    assert subscription_policy([_endpoint(RELIABLE, TRANSIENT_LOCAL)]) == (RELIABLE, TRANSIENT_LOCAL)
    assert subscription_policy([_endpoint(BEST_EFFORT, TRANSIENT_LOCAL)]) == (BEST_EFFORT, TRANSIENT_LOCAL)
    mixed = [_endpoint(RELIABLE, TRANSIENT_LOCAL), _endpoint(BEST_EFFORT, VOLATILE)]
    assert subscription_policy(mixed) == (BEST_EFFORT, VOLATILE), "one best-effort publisher makes it best effort"
    assert subscription_policy(mixed[::-1]) == (BEST_EFFORT, VOLATILE)
    assert subscription_policy([_endpoint(RELIABLE, TRANSIENT_LOCAL), _endpoint(RELIABLE, VOLATILE)]) == (
        RELIABLE, VOLATILE)


def test_the_policy_values_are_rmws():
    from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

    assert (RELIABLE, BEST_EFFORT) == (ReliabilityPolicy.RELIABLE, ReliabilityPolicy.BEST_EFFORT)
    assert (TRANSIENT_LOCAL, VOLATILE) == (DurabilityPolicy.TRANSIENT_LOCAL, DurabilityPolicy.VOLATILE)


def test_metadata_gets_each_publishers_profile_as_rosbag2_writes_it():
    from rclpy.duration import Duration

    zero = {"sec": 0, "nsec": 0}
    one = _endpoint(RELIABLE, VOLATILE)
    two = _endpoint(BEST_EFFORT, TRANSIENT_LOCAL, depth=3)
    two.qos_profile.deadline = Duration(seconds=2, nanoseconds=5)
    two.qos_profile.lifespan = Duration(seconds=9223372036, nanoseconds=854775807)  # what discovery reports for "none"
    two.qos_profile.liveliness_lease_duration = Duration(nanoseconds=7)
    two.qos_profile.liveliness = 1
    two.qos_profile.avoid_ros_namespace_conventions = True
    profiles = yaml.safe_load(offered_qos_yaml([one, two]))
    assert profiles[0] == {"history": 1, "depth": 10, "reliability": 1, "durability": 2, "deadline": zero,
                           "lifespan": zero, "liveliness": 0, "liveliness_lease_duration": zero,
                           "avoid_ros_namespace_conventions": False}
    assert profiles[1] == {"history": 1, "depth": 3, "reliability": 2, "durability": 1, "deadline": {"sec": 2, "nsec": 5},
                           "lifespan": {"sec": 9223372036, "nsec": 854775807}, "liveliness": 1,
                           "liveliness_lease_duration": {"sec": 0, "nsec": 7}, "avoid_ros_namespace_conventions": True}
    assert list(profiles[0]) == ["history", "depth", "reliability", "durability", "deadline", "lifespan", "liveliness",
                                 "liveliness_lease_duration", "avoid_ros_namespace_conventions"], "rosbag2's order"
    assert offered_qos_yaml([]) == "[]\n"


def test_the_player_replays_with_what_was_recorded():
    assert replay_policy(()) == (RELIABLE, VOLATILE), "nothing recorded: reliable, volatile (ros2 bag play's default)"
    assert replay_policy([{"reliability": 1, "durability": 2}]) == (RELIABLE, VOLATILE)
    assert replay_policy([{"reliability": 1, "durability": 1}]) == (RELIABLE, TRANSIENT_LOCAL)
    assert replay_policy([{"reliability": 2, "durability": 1}]) == (BEST_EFFORT, TRANSIENT_LOCAL)
    assert replay_policy([{"reliability": "1", "durability": "1"}]) == (RELIABLE, TRANSIENT_LOCAL), "YAML strings"
    assert replay_policy([{}]) == (BEST_EFFORT, VOLATILE), "a profile that names neither"
    both = [{"reliability": 1, "durability": 1}, {"reliability": 2, "durability": 2}]
    assert replay_policy(both) == (BEST_EFFORT, VOLATILE) == replay_policy(both[::-1])


def test_play_takes_ros2_bag_play_spellings():
    config = _play("run", "-r", "2", "-l", "--topics", "/dog/a", "/dog/b", "--start-offset", "1.5")
    assert (config.bag, config.rate, config.loop, config.topics, config.start_offset) == (
        "run", 2.0, True, ("/dog/a", "/dog/b"), 1.5)
    assert _play("run", "--rate", "0.5", "--loop").rate == 0.5 and _play("run", "--loop").loop
    assert _play("run") == PlayConfig(bag="run"), "the documented defaults"
    c = PlayConfig(bag="run")
    assert (c.rate, c.loop, c.topics, c.start_offset, c.clock_hz, c.delay_s, c.queue_depth, c.executor) == (
        1.0, False, (), 0.0, 0.0, 0.0, 100, "events")
    assert isinstance(_play("run", "--topics", "/dog/a").topics, tuple)


PLAY_REFUSALS = {
    "give the bag to play": dict(bag=""),
    "rate must be > 0": dict(rate=0.0),
    "clock_hz, delay_s and start_offset must be >= 0, queue_depth >= 1": dict(clock_hz=-1.0),
    "executor must be one of ('events', 'single'), got 'x'": dict(executor="x"),
}


@pytest.mark.parametrize("message", PLAY_REFUSALS)
def test_play_refuses_each_bad_setting_by_name(message):
    _refused(PlayConfig, message, **{"bag": "run", **PLAY_REFUSALS[message]})


@pytest.mark.parametrize("field, value", [("delay_s", -1.0), ("queue_depth", 0), ("start_offset", -0.5),
                                          ("start_offset", float("nan"))])
def test_play_refuses_each_bad_number(field, value):
    _refused(PlayConfig, "clock_hz, delay_s and start_offset must be >= 0, queue_depth >= 1", bag="run", **{field: value})


def test_play_refuses_a_rate_that_is_not_a_number():
    _refused(PlayConfig, "rate must be > 0", bag="run", rate=float("nan"))


def test_play_bounds_are_inclusive():
    PlayConfig(bag="run", clock_hz=0.0, delay_s=0.0, queue_depth=1, start_offset=0.0, rate=1e-3, executor="single")


def test_bag_topics_reads_a_folders_metadata_and_nothing_of_a_bare_file(tmp_path):
    writer = BagWriter(tmp_path / "bag")
    writer.add_topic("/dog/reward", "std_msgs/msg/Float32", "- reliability: 1\n  durability: 1\n")
    writer.write("/dog/reward", b"\x00\x01\x00\x00\x00\x00\x00\x00", 10**18)
    writer.close()
    topics = bag_topics(tmp_path / "bag")
    assert list(topics) == ["/dog/reward"] and topics["/dog/reward"].type_name == "std_msgs/msg/Float32"
    assert replay_policy(topics["/dog/reward"].offered_qos) == (RELIABLE, TRANSIENT_LOCAL)
    mcap = next((tmp_path / "bag").glob("*.mcap"))
    assert bag_topics(mcap) == {} and bag_topics(str(mcap)) == {}
    with pytest.raises(BagError):
        bag_topics(tmp_path / "absent")


def test_view_defaults_and_refusals():
    c = ViewConfig()
    assert (c.robot, c.host, c.port, c.namespace, c.scene_hz, c.terrain_period_s, c.executor,
            c.diagnostics_period_s) == ("bionic_dog", "127.0.0.1", 8765, "/dog", 30.0, 2.0, "events", 1.0)
    ViewConfig(port=0, diagnostics_period_s=0.0, robot="go2", executor="single")
    ViewConfig(port=65535, scene_hz=0.5, terrain_period_s=0.5)
    for bad, message in [(dict(port=-1), "port must be in 0..65535"), (dict(port=65536), "port must be in 0..65535"),
                         (dict(scene_hz=0.0), "scene_hz and terrain_period_s must be > 0"),
                         (dict(terrain_period_s=0.0), "scene_hz and terrain_period_s must be > 0"),
                         (dict(diagnostics_period_s=-1.0), "diagnostics_period_s must be >= 0"),
                         (dict(diagnostics_period_s=float("inf")), "diagnostics_period_s must be >= 0"),
                         (dict(diagnostics_period_s=float("nan")), "diagnostics_period_s must be >= 0"),
                         (dict(executor="x"), "executor must be one of ('events', 'single'), got 'x'"),
                         (dict(robot="nobody"), "unknown robot 'nobody': one of ('bionic_dog', 'go1', 'go2') or a spec "
                                                "file (.yaml)")]:
        _refused(ViewConfig, message, **bad)


def _help(parser) -> str:
    return " ".join(parser.format_help().split())


def test_dog_record_help_names_ros2_bag_records_spellings():
    text = _help(record_parser())
    assert text.startswith("usage: dog-record [-h] [--output OUTPUT] ")
    assert " [-o NAME] [-a] [-d S] [-b BYTES] [-s mcap] [--repair BAG] [TOPIC ...] dog-record: record topics over DDS " \
           "into a rosbag2 folder with MCAP storage (what `ros2 bag record` writes). options: " in text
    assert text.endswith(
        "--repair BAG rewrite a bag cut short or damaged (every complete message, a summary, a footer, metadata.yaml) "
        "so that every reader opens it, say what was lost, then exit ros2 bag record's spellings: TOPIC topics to "
        "record (as --topics) -o NAME = --output -a, --all = --all-topics -d S = --max-bag-duration -b BYTES = "
        "--max-bag-size -s mcap = --storage")
    assert "--output OUTPUT Bag folder to create" in text and "(default: 512)" in text


def test_dog_play_help_names_ros2_bag_plays_spellings():
    text = _help(play_parser())
    assert text.startswith("usage: dog-play [-h] [--rate RATE] [--loop | --no-loop] [--topics TOPICS [TOPICS ...]] "
                           "[--start-offset START_OFFSET] [--clock-hz CLOCK_HZ] [--delay-s DELAY_S] [--queue-depth "
                           "QUEUE_DEPTH] [--executor EXECUTOR] [-r RATE] [-l] bag dog-play: publish a recorded rosbag2 "
                           "MCAP bag back onto DDS with its original timing (what `ros2 bag play` does). positional "
                           "arguments: bag bag folder (or .mcap file) to play options: ")
    assert text.endswith("--executor EXECUTOR rclpy executor: events or single. (default: 'events') ros2 bag play's "
                         "spellings: -r RATE = --rate -l = --loop")
