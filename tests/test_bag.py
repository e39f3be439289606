"""dog-record / dog-play: a bag recorded over DDS reads back exactly with an independent reader (rosbags); Ctrl-C
closes it cleanly; after SIGKILL it reads up to the last flush and repairs; replay keeps order, timing and rate."""

from __future__ import annotations

import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from dog_tools.bag import BagError, BagReader, BagWriter, decoded, message_definition, read_metadata
from test_ros_harness import isolated_env, unique_namespace

N_STATES = 300
N_REWARDS = 60


class Peer:
    """A node in a private context on the test's DDS domain that publishes the dog's kind of messages."""

    def __init__(self, domain_id: int, namespace: str) -> None:
        import rclpy
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock
        from sensor_msgs.msg import JointState
        from nav_msgs.msg import Odometry
        from std_msgs.msg import Float32, String

        from dog_common.ros_common import DESCRIPTION_QOS

        self.rclpy = rclpy
        self.context = rclpy.Context()
        rclpy.init(context=self.context, domain_id=domain_id)
        self.node = Node("peer", namespace=namespace, context=self.context)
        deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)  # the test, not the recorder, must not drop
        self.types = {"joint_states": JointState, "reward": Float32, "clock": Clock, "description": String, "odom": Odometry}
        self.pubs = {"joint_states": self.node.create_publisher(JointState, "joint_states", deep),
                     "reward": self.node.create_publisher(Float32, "reward", deep),
                     "clock": self.node.create_publisher(Clock, "/clock", deep),
                     "odom": self.node.create_publisher(Odometry, "odom", deep),
                     "description": self.node.create_publisher(String, "robot_description", DESCRIPTION_QOS)}
        self.executor = SingleThreadedExecutor(context=self.context)
        self.executor.add_node(self.node)

    def spin(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            self.executor.spin_once(timeout_sec=0.005)

    def wait_for_subscribers(self, names, timeout_s: float = 30.0) -> None:
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            if all(self.pubs[n].get_subscription_count() > 0 for n in names):
                return
            self.spin(0.05)
        raise AssertionError(f"the recorder never subscribed to {names}")

    @staticmethod
    def joint_state_bytes(i: int) -> bytes:
        from rclpy.serialization import serialize_message

        return serialize_message(Peer.joint_state(None, i))

    def joint_state(self, i: int):
        from sensor_msgs.msg import JointState

        msg = JointState()
        msg.header.stamp.sec, msg.header.frame_id = i, "base_link"
        msg.name = list(robot.joint_names)
        msg.position = [i * 0.001 + j for j in range(12)]
        msg.velocity = [-float(i)] * 12
        return msg

    def publish_states(self, start: int, count: int, spacing_s: float) -> None:
        for i in range(start, start + count):
            self.pubs["joint_states"].publish(self.joint_state(i))
            odom = self.types["odom"]()
            odom.header.stamp.sec, odom.header.frame_id = i, "odom"
            odom.pose.pose.position.x, odom.pose.pose.position.z, odom.pose.pose.orientation.w = i * 0.001, 0.7, 1.0
            self.pubs["odom"].publish(odom)
            if i % 5 == 0:
                clock = self.types["clock"]()
                clock.clock.sec = i
                self.pubs["clock"].publish(clock)
                self.pubs["reward"].publish(self.types["reward"](data=float(i)))
            time.sleep(spacing_s)
            if i % 20 == 0:
                self.spin(0.0)

    def close(self) -> None:
        self.node.destroy_node()
        self.rclpy.try_shutdown(context=self.context)


def _recorder(bag: Path, namespace: str, env: dict, *extra: str) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "dog_tools.record_node", "--output", str(bag), "--namespace",
                             namespace, "--discovery-period-s", "0.1", "--progress-period-s", "0.3", *extra],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    """A bag recorded by dog-record from a peer, stopped with Ctrl-C (SIGINT)."""
    env = isolated_env()
    ns = "/" + unique_namespace()
    bag = tmp_path_factory.mktemp("rec") / "run1"
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    try:
        peer.pubs["description"].publish(peer.types["description"](data="<robot name='x'/>"))  # before the recorder
        rec = _recorder(bag, ns, env, "--scene-hz", "20")
        peer.wait_for_subscribers(["joint_states", "reward", "clock", "description", "odom"])
        peer.publish_states(0, N_STATES, 0.002)
        peer.spin(0.5)
        rec.send_signal(signal.SIGINT)
        out, err = rec.communicate(timeout=20)
    finally:
        peer.close()
    return {"bag": bag, "ns": ns, "rc": rec.returncode, "err": err}


def test_ctrl_c_closes_the_bag_and_rosbags_reads_it_back_exactly(recorded):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    assert recorded["rc"] == 0, recorded["err"]
    assert "messages," in recorded["err"] and "MB," in recorded["err"] and "msg/s" in recorded["err"], "no progress line"
    bag, ns = recorded["bag"], recorded["ns"]
    assert sorted(p.name for p in bag.iterdir()) == ["metadata.yaml", "run1_0.mcap"]
    reader = BagReader(bag)
    scenes = sum(1 for m in reader.messages() if m.topic == f"{ns}/scene_markers")
    total = 2 * N_STATES + 2 * N_REWARDS + 1 + scenes
    assert reader.complete, "footer written on Ctrl-C"
    assert scenes >= 5, "--scene-hz 20 adds the dog's markers while the states come"
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        types = {c.topic: c.msgtype for c in r.connections}
        assert counts == {f"{ns}/joint_states": N_STATES, f"{ns}/odom": N_STATES, f"{ns}/reward": N_REWARDS,
                          "/clock": N_REWARDS, f"{ns}/robot_description": 1, f"{ns}/scene_markers": scenes}
        assert types[f"{ns}/joint_states"] == "sensor_msgs/msg/JointState" and types["/clock"] == "rosgraph_msgs/msg/Clock"
        states, rewards, description, markers = [], [], None, None
        for conn, stamp_ns, raw in r.messages():
            msg = r.deserialize(raw, conn.msgtype)
            if conn.topic.endswith("joint_states"):
                states.append(msg)
            elif conn.topic.endswith("reward"):
                rewards.append(msg.data)
            elif conn.topic.endswith("robot_description"):
                description = msg.data
            elif conn.topic.endswith("scene_markers"):
                markers = msg.markers
        assert r.message_count == total
    torso = markers[0]
    assert len(markers) == 41 and torso.type == 1 and (torso.scale.x, torso.scale.y, torso.scale.z) == pytest.approx((0.8, 0.3, 0.1))
    assert torso.header.frame_id == "odom" and torso.pose.position.x == pytest.approx(torso.header.stamp.sec * 0.001)
    assert description == "<robot name='x'/>", "the latched description was recorded"
    assert rewards == [float(i) for i in range(0, N_STATES, 5)], "every reward, in order"
    assert [s.header.stamp.sec for s in states] == list(range(N_STATES))
    s = states[123]
    assert list(s.name) == list(robot.joint_names) and s.header.frame_id == "base_link"
    np.testing.assert_array_equal(s.position, [0.123 + j for j in range(12)])
    np.testing.assert_array_equal(s.velocity, [-123.0] * 12)
    info = read_metadata(bag)
    assert info["message_count"] == total and info["storage_identifier"] == "mcap"
    qos = {t["topic_metadata"]["name"]: t["topic_metadata"] for t in info["topics_with_message_count"]}
    assert qos[f"{ns}/joint_states"]["type_description_hash"].startswith("RIHS01_")
    # mcap_ros2 decodes the same messages from the schemas written into the file.
    first = next(m for t, _, m in decoded(bag, [f"{ns}/joint_states"]))
    assert list(first.name) == list(robot.joint_names) and list(first.position) == [float(j) for j in range(12)]


def _mcap_messages(path: Path) -> list:
    """The Message records of an MCAP file, read by the mcap library's stream reader up to where the file ends."""
    from mcap.records import Message
    from mcap.stream_reader import StreamReader

    out = []
    with open(path, "rb") as f:
        try:
            for record in StreamReader(f, record_size_limit=None).records:
                if isinstance(record, Message):
                    out.append(record)
        except Exception:  # the stream reader stops with whatever a file cut short makes it raise
            pass
    return out


def _record_ends(data: bytes, messages) -> list[int]:
    """Where each message's record ends in an uncompressed MCAP file (its bytes are unique: sequence and times)."""
    import struct

    ends, at = [], 0
    for m in messages:
        record = struct.pack("<BQHIQQ", 5, 22 + len(m.data), m.channel_id, m.sequence, m.log_time, m.publish_time) + m.data
        at = data.index(record, at)
        ends.append(at + len(record))
    return ends


@pytest.mark.parametrize("seed", [1, 2])
def test_sigkill_at_any_moment_leaves_every_flushed_message_readable_and_a_cut_inside_a_record_too(tmp_path, seed):
    import random

    from rosbags.highlevel import AnyReader, AnyReaderError
    from rosbags.typesys import Stores, get_typestore

    from dog_tools.record_node import main as record_main

    rng = random.Random(seed)
    env = isolated_env()
    ns = "/" + unique_namespace()
    bag = tmp_path / "killed"
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    try:
        rec = _recorder(bag, ns, env, "--flush-period-s", "0.05", "--chunk-size-kb", "4096",  # only flushes write chunks
                        "--compression", "none")
        peer.wait_for_subscribers(["joint_states", "reward", "clock"])
        peer.publish_states(0, 200, 0.001)
        deadline = time.monotonic() + rng.uniform(0.05, 0.5)  # killed while messages come, not after a quiet flush
        i = 200
        while time.monotonic() < deadline:
            peer.publish_states(i, 20, 0.001)
            i += 20
        rec.kill()
        rec.wait(timeout=10)
    finally:
        peer.close()
    assert rec.returncode == -signal.SIGKILL
    err = rec.stderr.read()
    reader = BagReader(bag)
    stamps = [int.from_bytes(m.data[4:8], "little") for m in reader.messages([f"{ns}/joint_states"])]
    assert not reader.complete, "a killed recorder writes no footer"
    assert stamps == list(range(len(stamps))), err
    info = read_metadata(bag)  # what the last flush wrote: every message it counts is in the file
    assert 0 < info["message_count"] <= reader.read, (info["message_count"], reader.read)
    assert info["starting_time"]["nanoseconds_since_epoch"] == next(reader.messages()).log_time_ns
    with pytest.raises(AnyReaderError):
        AnyReader([bag]).open()  # rosbags needs the footer, as ros2 bag needs `reindex`
    # A kill inside a write leaves a record cut short: cut the file inside its last chunk.
    path = bag / "killed_0.mcap"
    data = path.read_bytes()
    records = _mcap_messages(path)
    ends = _record_ends(data, records)
    cut = ends[rng.randrange(len(ends) // 2, len(ends))] - 1  # one byte short of a message: inside its chunk
    path.write_bytes(data[:cut])
    kept = [m for m, end in zip(records, ends) if end <= cut]
    cut_reader = BagReader(bag)
    got = [(m.log_time_ns, m.data) for m in cut_reader.messages()]
    assert got == [(m.log_time, m.data) for m in kept], "every message complete before the cut, no more"
    assert "cut inside" in cut_reader.report()
    assert record_main(["--repair", str(bag)]) == 0
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        assert r.message_count == len(kept)
        sec = [r.deserialize(raw, c.msgtype).header.stamp.sec for c, _, raw in r.messages() if c.topic.endswith("states")]
    assert sec == list(range(len(sec)))
    info = read_metadata(bag)
    assert info["message_count"] == len(kept)
    assert info["starting_time"]["nanoseconds_since_epoch"] == min(m.log_time for m in kept)
    assert info["duration"]["nanoseconds"] == max(m.log_time for m in kept) - min(m.log_time for m in kept)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["killed"], "the repair leaves nothing beside the bag"


def _data_section_bytes(path: Path) -> int:
    """Where an MCAP file's data section ends (its DataEnd record starts): the footer's summary start, less DataEnd."""
    import struct

    data = path.read_bytes()
    return struct.unpack_from("<Q", data, len(data) - 8 - 20)[0] - 13


def test_max_size_mb_stops_before_the_bag_passes_it_counting_the_open_chunk(tmp_path):
    env = isolated_env()
    ns = "/" + unique_namespace()
    bag = tmp_path / "sized"
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    try:
        # One chunk of 4 MB and a flush every 30 s: the file on disk stays small while the open chunk grows.
        rec = subprocess.Popen([sys.executable, "-m", "dog_tools.record_node", "-o", str(bag), f"{ns}/joint_states",
                                "--max-size-mb", "0.05", "--compression", "none", "--chunk-size-kb", "4096",
                                "--flush-period-s", "30", "--discovery-period-s", "0.1"],
                               env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        peer.wait_for_subscribers(["joint_states"])
        peer.publish_states(0, 300, 0.001)  # about 90 KB of joint states
        deadline = time.monotonic() + 20
        while rec.poll() is None and time.monotonic() < deadline:
            peer.spin(0.1)
    finally:
        peer.close()
        if rec.poll() is None:
            rec.send_signal(signal.SIGINT)
    out, err = rec.communicate(timeout=20)
    assert rec.returncode == 0 and "the size limit of 0.05 MB" in err, err
    size = _data_section_bytes(bag / "sized_0.mcap")
    record = 9 + 22 + len(Peer.joint_state_bytes(0)) + 16 + 15
    assert 50_000 - record < size <= 50_000, f"data section {size} B for a 50,000 B limit (one message: {record} B)"
    stamps = [int.from_bytes(m.data[4:8], "little") for m in BagReader(bag).messages()]
    assert stamps == list(range(len(stamps))), "every message until the limit"


def test_queue_depth_is_each_subscriptions_history_and_all_topics_takes_every_topic(tmp_path):
    import rclpy

    from dog_tools.record_node import RecordConfig, RecorderNode

    env = isolated_env()
    ns = "/" + unique_namespace()
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        nodes = [RecorderNode(RecordConfig(output=str(tmp_path / name), queue_depth=37, all_topics=everything,
                                           namespace=ns), context=context)
                 for name, everything in (("ns", False), ("all", True))]
        deadline = time.monotonic() + 20
        while time.monotonic() < deadline and not all(f"{ns}/joint_states" in n._recorded for n in nodes):
            for n in nodes:
                n.discover()
            peer.spin(0.05)
        subscription = nodes[0]._recorded[f"{ns}/joint_states"]
        assert subscription.qos_profile.depth == 37 and nodes[1]._recorded[f"{ns}/joint_states"].qos_profile.depth == 37
        assert nodes[1].wanted("/rosout") and nodes[1].wanted("/other/topic") and not nodes[0].wanted("/other/topic")
        for n in nodes:
            n.close()
            n.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
        peer.close()


def test_recorder_compression_splits_and_an_unknown_type(tmp_path):
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore
    from std_srvs.srv import SetBool_Event

    env = isolated_env()
    ns = "/" + unique_namespace()
    bags = {c: tmp_path / c for c in ("none", "zstd")}
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    weird = peer.node.create_publisher(SetBool_Event, "weird", 10)  # a service event type: no .msg definition
    try:
        recs = {c: subprocess.Popen([sys.executable, "-m", "dog_tools.record_node", "-o", str(bag), "--namespace", ns,
                                     "-s", "mcap", "--compression", c, "-b", "20000", "--flush-period-s", "0.2",
                                     "--chunk-size-kb", "4", "--discovery-period-s", "0.1", "--progress-period-s", "0"],
                                    env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                for c, bag in bags.items()}
        deadline = time.monotonic() + 30
        while time.monotonic() < deadline and not all(
                peer.pubs[t].get_subscription_count() == 2 for t in ("joint_states", "odom", "reward", "clock")):
            weird.publish(SetBool_Event())
            peer.spin(0.05)
        peer.publish_states(0, N_STATES, 0.002)
        weird.publish(SetBool_Event())
        deadline = time.monotonic() + 30  # each recorder has written all (metadata.yaml is rewritten at every flush)
        while time.monotonic() < deadline and not all(
                read_metadata(bag)["message_count"] >= 2 * N_STATES + 2 * N_REWARDS for bag in bags.values()):
            peer.spin(0.2)
        for rec in recs.values():
            rec.send_signal(signal.SIGINT)
        results = {c: rec.communicate(timeout=20) + (rec.returncode,) for c, rec in recs.items()}
    finally:
        peer.close()
    for compression, bag in bags.items():
        _, err, rc = results[compression]
        assert rc == 0, err
        assert f"1 topics not recorded: {ns}/weird (std_srvs/srv/SetBool_Event" in err, err
        files = sorted(bag.glob("*.mcap"))
        assert len(files) >= 3, "-b 20000 splits the bag"
        kinds = set()
        for path in files:
            with open(path, "rb") as f:
                kinds |= {r.compression for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)}
        assert kinds == {"" if compression == "none" else compression}
        with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
            counts = {c.topic: c.msgcount for c in r.connections}
            stamps = [r.deserialize(raw, c.msgtype).header.stamp.sec for c, _, raw in r.messages()
                      if c.topic.endswith("joint_states")]
        assert counts[f"{ns}/joint_states"] == N_STATES == counts[f"{ns}/odom"] and stamps == list(range(N_STATES))
        assert f"{ns}/weird" not in counts


def test_record_and_play_refuse_bad_command_lines_before_ros_starts(tmp_path):
    from dog_tools.play_node import main as play_main
    from dog_tools.record_node import main as record_main

    assert record_main(["-a", "/dog/a"]) == 2, "all topics or some, not both"
    assert record_main(["-s", "sqlite3"]) == 2
    assert record_main(["--chunk-size-kb", "1000000"]) == 2
    bag = tmp_path / "tiny"
    writer = BagWriter(bag)
    writer.add_topic("/dog/reward", "std_msgs/msg/Float32")
    writer.write("/dog/reward", b"\x00\x01\x00\x00\x00\x00\x00\x00", 10**18)
    writer.write("/dog/reward", b"\x00\x01\x00\x00\x00\x00\x00\x00", 10**18 + 10**9)
    writer.close()
    assert play_main([str(bag), "-r", "0"]) == 2, "-r is --rate"
    assert play_main([str(bag), "--start-offset", "5"]) == 2, "past the bag's end (1 s long)"
    assert play_main([str(bag), "--start-offset", "-1"]) == 2


def test_duration_limit_and_bad_input(tmp_path):
    env = isolated_env()
    rec = _recorder(tmp_path / "short", "/nobody", env, "--max-duration-s", "0.5")
    _, err = rec.communicate(timeout=30)
    assert rec.returncode == 0 and "duration limit of 0.5 s" in err and read_metadata(tmp_path / "short")["message_count"] == 0
    with pytest.raises(BagError, match="exists and is not an empty folder"):
        BagWriter(tmp_path / "short")
    with pytest.raises(BagError, match="no such bag"):
        BagReader(tmp_path / "absent")
    (tmp_path / "junk").mkdir()
    (tmp_path / "junk" / "junk_0.mcap").write_bytes(b"this is not an mcap file at all")
    with pytest.raises(BagError, match="not an MCAP file"):
        list(BagReader(tmp_path / "junk").messages())
    with pytest.raises(BagError, match="not a message type"):
        message_definition("sensor_msgs/JointState")
    from dog_tools.play_node import main as play_main
    from dog_tools.record_node import main as record_main

    assert record_main(["--compression", "rar"]) == 2
    assert record_main(["--topics", "joint_states"]) == 2
    assert play_main([str(tmp_path / "absent")]) == 2
    assert play_main([str(tmp_path / "short"), "--rate", "0"]) == 2


def test_message_definitions_parse_with_an_independent_parser():
    from rosbags.typesys import get_types_from_msg

    for kind in ("sensor_msgs/msg/JointState", "nav_msgs/msg/Odometry", "diagnostic_msgs/msg/DiagnosticArray"):
        text = message_definition(kind)
        names = set(get_types_from_msg(text.split("=" * 80)[0], kind))
        assert kind in names
        deps = [line[5:] for line in text.splitlines() if line.startswith("MSG: ")]
        assert len(deps) == len(set(deps))
    odom = message_definition("nav_msgs/msg/Odometry")
    assert "MSG: geometry_msgs/PoseWithCovariance" in odom and "MSG: builtin_interfaces/Time" in odom


def test_replay_keeps_order_spacing_and_rate(recorded):
    import rclpy
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock
    from std_msgs.msg import Float32, String

    from dog_tools.play_node import PlayConfig, PlayerNode
    from dog_common.ros_common import DESCRIPTION_QOS

    bag, ns = recorded["bag"], recorded["ns"]
    recorded_ns = [m.log_time_ns for m in BagReader(bag).messages([f"{ns}/reward"])]
    env = isolated_env()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    got, description, clocks = [], [], []
    try:
        listener = Node("listener", namespace=ns, context=context)
        listener.create_subscription(Float32, "reward", lambda m: got.append((time.monotonic(), m.data)),
                                     QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
        listener.create_subscription(String, "robot_description", lambda m: description.append(m.data), DESCRIPTION_QOS)
        listener.create_subscription(Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec), 100)
        player = PlayerNode(PlayConfig(bag=str(bag), rate=2.0, loop=True, delay_s=0.5, clock_hz=50.0,
                                       topics=(f"{ns}/reward", f"{ns}/robot_description")), context=context)
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(listener)
        executor.add_node(player)
        deadline = time.monotonic() + 20.0
        while player.loops < 2 and time.monotonic() < deadline:
            executor.spin_once(timeout_sec=min(player.poll(), 0.01))
        executor.spin_once(timeout_sec=0.2)
    finally:
        rclpy.try_shutdown(context=context)
    assert player.loops >= 2, "the bag is played again with --loop"
    values = [v for _, v in got]
    first = values[:N_REWARDS]
    assert first == [float(i) for i in range(0, N_STATES, 5)], "in order, none lost"
    assert values[N_REWARDS:2 * N_REWARDS] == first, "the second pass repeats the bag"
    assert description and description[0] == "<robot name='x'/>"
    # Timing: at rate 2 each gap is half the recorded one.
    played = np.diff([t for t, _ in got[:N_REWARDS]])
    expected = np.diff(recorded_ns) / 1e9 / 2.0
    assert abs(played.sum() - expected.sum()) < 0.1 * expected.sum() + 0.02, (played.sum(), expected.sum())
    assert np.median(np.abs(played - expected)) < 0.005
    # --clock-hz: /clock from the bag's time, which runs at twice the wall rate and starts at the bag's start.
    start_ns = next(BagReader(bag).messages([f"{ns}/reward", f"{ns}/robot_description"])).log_time_ns
    first_pass = clocks[:np.argmin(np.diff(clocks)) + 1] if np.any(np.diff(clocks) < 0) else clocks
    assert len(first_pass) >= 10 and 0 <= first_pass[0] - start_ns < 0.2e9
    span_bag_s, span_wall_s = (first_pass[-1] - first_pass[0]) / 1e9, len(first_pass) / 50.0
    assert 1.5 < span_bag_s / span_wall_s < 2.5, (span_bag_s, span_wall_s)


def test_a_damaged_bag_plays_what_was_recovered_and_says_what_was_lost(recorded, tmp_path):
    import shutil

    import rclpy

    from dog_tools.play_node import PlayConfig, PlayerNode

    bag = tmp_path / "damaged"
    shutil.copytree(recorded["bag"], bag)
    path = bag / "run1_0.mcap"
    data = path.read_bytes()
    path.write_bytes(data[:len(data) * 2 // 3])  # cut inside a chunk
    recovered = BagReader(bag)
    count = sum(1 for _ in recovered.messages())
    assert 0 < count and "cut inside" in recovered.report()
    env = isolated_env()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        player = PlayerNode(PlayConfig(bag=str(bag), rate=1000.0), context=context)
        deadline = time.monotonic() + 20
        while not player.done and time.monotonic() < deadline:
            time.sleep(min(player.poll(), 0.01))
        assert player.done and player.published == count and "cut inside" in player.report
        skip = PlayerNode(PlayConfig(bag=str(bag), rate=1000.0, start_offset=0.2), context=context)
        while not skip.done and time.monotonic() < deadline:
            time.sleep(min(skip.poll(), 0.01))
        first = next(recovered.messages()).log_time_ns
        later = sum(1 for m in recovered.messages() if m.log_time_ns >= first + 200_000_000)
        assert skip.done and skip.published == later < count, "--start-offset skips the bag's first 0.2 s"
    finally:
        rclpy.try_shutdown(context=context)


def test_the_recorders_scene_matches_joints_by_name_and_skips_unusable_states(tmp_path):
    import rclpy
    from nav_msgs.msg import Odometry
    from rclpy.serialization import serialize_message
    from sensor_msgs.msg import JointState

    from dog_tools.record_node import RecordConfig, RecorderNode

    env = isolated_env()
    context = rclpy.Context()
    rclpy.init(context=context, domain_id=int(env["ROS_DOMAIN_ID"]))
    try:
        node = RecorderNode(RecordConfig(output=str(tmp_path / "scene"), scene_hz=10.0, namespace="/dog"), context=context)
        odom = Odometry()
        odom.pose.pose.position.z, odom.pose.pose.orientation.w = 0.7, 1.0
        angles = [0.1 * (j + 1) for j in range(12)]
        names = list(robot.joint_names)
        markers = []
        for order in (list(range(12)), list(reversed(range(12)))):
            node._latest = {"/dog/odom": serialize_message(odom), "/dog/joint_states": serialize_message(
                JointState(name=[names[j] for j in order], position=[angles[j] for j in order]))}
            node.write_scene()
            markers.append([(p.position_m, p.orientation_wxyz) for p in node.scene.primitives()])
        assert node.scenes_written == 2 and markers[0] == markers[1], "the same pose, whatever the joints' order"
        for bad in (JointState(name=names[:11], position=angles[:11]),
                    JointState(name=names, position=angles[:11] + [float("nan")])):
            node._latest = {"/dog/odom": serialize_message(odom), "/dog/joint_states": serialize_message(bad)}
            node.write_scene()
        node._latest = {"/dog/odom": b"\x00\x01\x00\x00garbage", "/dog/joint_states": serialize_message(bad)}
        node.write_scene()
        assert node.scenes_written == 2 and node.scene_errors == 3
        node.close()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)
