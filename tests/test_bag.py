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

    def joint_state(self, i: int):
        msg = self.types["joint_states"]()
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


def test_sigkill_leaves_the_bag_readable_up_to_the_last_flush_and_repairable(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    from dog_tools.record_node import main as record_main

    env = isolated_env()
    ns = "/" + unique_namespace()
    bag = tmp_path / "killed"
    peer = Peer(int(env["ROS_DOMAIN_ID"]), ns)
    try:
        rec = _recorder(bag, ns, env, "--flush-period-s", "0.1", "--chunk-size-kb", "4096")  # only flushes write chunks
        peer.wait_for_subscribers(["joint_states", "reward", "clock"])
        peer.publish_states(0, 400, 0.0005)
        peer.spin(0.5)  # several flushes: all 400 are on disk
        peer.publish_states(400, 100, 0.0)
        rec.kill()
        rec.wait(timeout=10)
    finally:
        peer.close()
    assert rec.returncode == -signal.SIGKILL
    err = rec.stderr.read()
    reader = BagReader(bag)
    stamps = [int.from_bytes(m.data[4:8], "little") for m in reader.messages([f"{ns}/joint_states"])]
    assert not reader.complete, "a killed recorder writes no footer"
    assert 400 <= len(stamps) <= 500 and stamps == list(range(len(stamps))), err
    with pytest.raises(Exception):
        AnyReader([bag]).open()  # rosbags needs the footer, as ros2 bag needs `reindex`
    assert record_main(["--repair", str(bag)]) == 0
    with AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_JAZZY)) as r:
        counts = {c.topic: c.msgcount for c in r.connections}
        assert counts[f"{ns}/joint_states"] == len(stamps)
        sec = [r.deserialize(raw, c.msgtype).header.stamp.sec for c, _, raw in r.messages() if c.topic.endswith("states")]
    assert sec == stamps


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
