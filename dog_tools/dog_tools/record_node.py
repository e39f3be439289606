"""dog-record: record topics over DDS into a rosbag2 folder with MCAP storage (what `ros2 bag record` writes)."""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import os
import sys
import time
from dataclasses import dataclass
from functools import partial

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dog_common.flags import add_dataclass_flags
from dog_common.params import check_choice
from dog_common.robots import DEFAULT_ROBOT, get_robot
from dog_common.ros_common import run_node

from .bag import COMPRESSIONS, MAX_CHUNK_SIZE_BYTES, BagError, BagWriter, message_definition, repair


@dataclass(frozen=True)
class RecordConfig:
    """What dog-record records, where, and when it stops."""

    output: str = ""
    """Bag folder to create (must not exist or be empty); empty = dog_YYYYmmdd_HHMMSS in the working folder."""
    topics: tuple[str, ...] = ()
    """Topics to record (absolute names; also as positional arguments); empty = every topic under --namespace plus /clock."""
    all_topics: bool = False
    """Record every topic there is (ros2 bag record -a), not only those under --namespace."""
    namespace: str = "/dog"
    """With no --topics: record the topics under this namespace."""
    robot: str = DEFAULT_ROBOT
    """Robot of the scene markers: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml)."""
    storage: str = "mcap"
    """Storage format (ros2 bag record -s): mcap, the only one written."""
    compression: str = "lz4"
    """Chunk compression: none, lz4 or zstd."""
    chunk_size_kb: int = 512
    """A chunk is closed and written when it holds this much (and at every flush)."""
    flush_period_s: float = 1.0
    """Close the open chunk, put it on disk and rewrite metadata.yaml this often (wall s): the most a SIGKILL loses."""
    max_duration_s: float = 0.0
    """Stop after this many wall seconds of recording (0 = no limit)."""
    max_size_mb: float = 0.0
    """Stop before the bag's data would pass this size (MB, the open chunk counted; 0 = no limit); the summary written on close comes on top."""
    max_bag_size: int = 0
    """Go on in a new MCAP file (NAME_1.mcap, ...) before a file's data would pass this many bytes (ros2 bag record -b; 0 = one file)."""
    max_bag_duration: float = 0.0
    """Go on in a new MCAP file after this many seconds of recording in one (ros2 bag record -d; 0 = one file)."""
    queue_depth: int = 1000
    """Subscription history per topic: how far the recorder can fall behind before the oldest message is lost."""
    discovery_period_s: float = 0.5
    """Look for new topics this often (wall s)."""
    progress_period_s: float = 1.0
    """Print the progress line this often (wall s; 0 = never)."""
    scene_hz: float = 0.0
    """Also record the dog as a MarkerArray on NAMESPACE/scene_markers this often (wall Hz, from the recorded odometry and joint states; 0 = no)."""
    nice: int = 10
    """Lower the recorder's CPU priority by this much (os.nice): on a busy machine the recorded nodes get the CPU first."""
    executor: str = "events"
    """rclpy executor: events or single."""

    def __post_init__(self) -> None:
        get_robot(self.robot)
        check_choice("compression", self.compression, COMPRESSIONS)
        check_choice("executor", self.executor, ("events", "single"))
        check_choice("storage", self.storage, ("mcap",))
        if not 1 <= self.chunk_size_kb <= MAX_CHUNK_SIZE_BYTES // 1024 or self.queue_depth < 1:
            raise ValueError(f"chunk_size_kb must be in 1..{MAX_CHUNK_SIZE_BYTES // 1024} and queue_depth >= 1")
        if not 0 <= self.nice <= 19:
            raise ValueError("nice must be in 0..19")
        if not (self.flush_period_s > 0 and self.discovery_period_s > 0):
            raise ValueError("flush_period_s and discovery_period_s must be > 0")
        if min(self.max_duration_s, self.max_size_mb, self.max_bag_size, self.max_bag_duration, self.progress_period_s,
               self.scene_hz) < 0:
            raise ValueError("max_duration_s, max_size_mb, max_bag_size, max_bag_duration, progress_period_s and scene_hz "
                             "must be >= 0")
        if self.all_topics and self.topics:
            raise ValueError("give topics or --all-topics (-a), not both")
        for topic in self.topics:
            if not topic.startswith("/"):
                raise ValueError(f"topic {topic!r}: give absolute names (/dog/joint_states)")


def message_class(type_name: str):
    """The rclpy message class of `pkg/msg/Type`."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


class RecordClock:
    """Log times for the bag: the wall clock read once at the start, advanced by the monotonic clock (a jump of the
    system clock while recording moves no message)."""

    def __init__(self) -> None:
        self._wall_ns, self._start_ns = time.time_ns(), time.monotonic_ns()

    def now_ns(self) -> int:
        return self._wall_ns + time.monotonic_ns() - self._start_ns


def _duration(d) -> dict:
    ns = d.nanoseconds
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def offered_qos_yaml(endpoints) -> str:
    """The publishers' QoS profiles as rosbag2 writes them into metadata.yaml."""
    import yaml

    profiles = [{"history": int(q.history), "depth": int(q.depth), "reliability": int(q.reliability),
                 "durability": int(q.durability), "deadline": _duration(q.deadline), "lifespan": _duration(q.lifespan),
                 "liveliness": int(q.liveliness), "liveliness_lease_duration": _duration(q.liveliness_lease_duration),
                 "avoid_ros_namespace_conventions": bool(q.avoid_ros_namespace_conventions)}
                for q in (e.qos_profile for e in endpoints)]
    return yaml.safe_dump(profiles, sort_keys=False)


def subscription_qos(endpoints, depth: int) -> QoSProfile:
    """A QoS that matches every publisher: reliable and transient-local only when all of them offer it."""
    reliable = all(e.qos_profile.reliability == ReliabilityPolicy.RELIABLE for e in endpoints)
    latched = all(e.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL for e in endpoints)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=ReliabilityPolicy.RELIABLE if reliable else ReliabilityPolicy.BEST_EFFORT,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE)


SCENE_TOPIC = "scene_markers"
MARKER_TYPES = {"cube": 1, "sphere": 2, "cylinder": 3}
"""visualization_msgs/Marker type of each scene primitive (CUBE, SPHERE, CYLINDER)."""


def scene_markers(scene, stamp, frame_id: str = "odom"):
    """The dog's scene (dog_tools.scene) as a MarkerArray: one marker per primitive, in `frame_id`."""
    from visualization_msgs.msg import Marker, MarkerArray

    markers = []
    for i, p in enumerate(scene.primitives()):
        m = Marker(ns="dog", id=i, type=MARKER_TYPES[p.kind], action=Marker.ADD, frame_locked=False)
        m.header.stamp, m.header.frame_id = stamp, frame_id
        m.pose.position.x, m.pose.position.y, m.pose.position.z = p.position_m
        m.pose.orientation.w, m.pose.orientation.x, m.pose.orientation.y, m.pose.orientation.z = p.orientation_wxyz
        m.scale.x, m.scale.y, m.scale.z = p.size_m
        m.color.r, m.color.g, m.color.b, m.color.a = p.rgba
        markers.append(m)
    return MarkerArray(markers=markers)


class RecorderNode(Node):
    """Subscribes (raw CDR) to the chosen topics as they appear and appends every message to the bag."""

    def __init__(self, config: RecordConfig, **kwargs) -> None:
        super().__init__("dog_record", **kwargs)
        self.config = config
        folder = config.output or time.strftime("dog_%Y%m%d_%H%M%S")
        self.bag = BagWriter(folder, config.compression, config.chunk_size_kb * 1024, config.max_bag_size,
                             int(config.max_bag_duration * 1e9))
        self.clock = RecordClock()
        self.skipped_topics: dict[str, str] = {}
        """topic → why it is not recorded (its type is not installed here, or has no message definition)."""
        self.dropped = 0
        """Messages received after --max-size-mb was reached (not written)."""
        self.scene_errors = 0
        self.done = False
        """A limit was reached: the spin loop ends and the bag is closed."""
        self.stop_reason = ""
        self._recorded = {}
        now = time.monotonic()
        self._start = now
        self._next_discovery = now
        self._next_flush = now + config.flush_period_s
        self._next_progress = now + config.progress_period_s
        self._progress_count = 0
        self._progress_time = now
        self._tty = sys.stderr.isatty()
        ns = config.namespace.rstrip("/")
        self._scene_inputs = (f"{ns}/odom", f"{ns}/joint_states")
        self._scene_topic = f"{ns}/{SCENE_TOPIC}"
        self._latest = {}
        self._next_scene = now
        self.scene = None
        if config.scene_hz:
            from .scene import DogScene

            self.scene = DogScene(robot=config.robot)
            self.scenes_written = 0

    def wanted(self, topic: str) -> bool:
        if self.config.all_topics:
            return True
        if self.config.topics:
            return topic in self.config.topics
        return topic == "/clock" or topic.startswith(self.config.namespace.rstrip("/") + "/")

    def discover(self) -> None:
        """Subscribe to every wanted topic that has a publisher and no subscription yet."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self._recorded or not self.wanted(topic) or len(types) != 1:
                continue
            endpoints = self.get_publishers_info_by_topic(topic)
            if not endpoints:
                continue  # only subscribers so far: its QoS is not known yet
            try:
                cls = message_class(types[0])
                message_definition(types[0])
            except (ImportError, AttributeError, ValueError) as exc:
                self._recorded[topic] = None
                self.skipped_topics[topic] = f"{types[0]}: {exc}" if isinstance(exc, BagError) else f"{types[0]} is not installed here"
                self.get_logger().warning(f"{topic} not recorded: {self.skipped_topics[topic]} "
                                          f"({len(self.skipped_topics)} topics not recorded so far)")
                continue
            self.bag.add_topic(topic, types[0], offered_qos_yaml(endpoints), str(endpoints[0].topic_type_hash))
            self._recorded[topic] = self.create_subscription(
                cls, topic, partial(self._on_message, topic), subscription_qos(endpoints, self.config.queue_depth), raw=True)

    def _write(self, topic: str, data: bytes) -> bool:
        """Append a message unless it would take the bag past --max-size-mb (then the recording stops)."""
        limit = self.config.max_size_mb * 1e6
        if self.done or (limit and self.bag.bytes_after(len(data)) > limit):
            if not self.done:
                self.done, self.stop_reason = True, f"the size limit of {self.config.max_size_mb:g} MB"
            self.dropped += 1
            return False
        self.bag.write(topic, data, self.clock.now_ns())
        return True

    def _on_message(self, topic: str, data: bytes) -> None:
        if self._write(topic, data) and self.scene is not None and topic in self._scene_inputs:
            self._latest[topic] = data

    def write_scene(self) -> None:
        """One MarkerArray of the dog from the newest recorded odometry and joint states."""
        from nav_msgs.msg import Odometry
        from rclpy.serialization import deserialize_message, serialize_message
        from sensor_msgs.msg import JointState

        from .scene import joint_positions, odometry_pose

        odom_topic, joints_topic = self._scene_inputs
        if odom_topic not in self._latest or joints_topic not in self._latest:
            return
        try:
            odom = deserialize_message(self._latest[odom_topic], Odometry)
            joints = deserialize_message(self._latest[joints_topic], JointState)
            position, orientation = odometry_pose(odom)
            angles = joint_positions(joints.name, joints.position, self.scene.robot)
        except (RuntimeError, ValueError) as exc:  # rclpy's RMWError (a RuntimeError) for bytes that do not deserialize
            del self._latest[odom_topic], self._latest[joints_topic]  # counted once, not at every scene period
            self.scene_errors += 1
            self.get_logger().warning(f"scene skipped: {exc} ({self.scene_errors} so far)", throttle_duration_sec=5.0)
            return
        self.scene.set_state(position, orientation, angles)
        if self._scene_topic not in self.bag.topics:
            self.bag.add_topic(self._scene_topic, "visualization_msgs/msg/MarkerArray")
        markers = scene_markers(self.scene, odom.header.stamp, odom.header.frame_id or "odom")
        if self._write(self._scene_topic, serialize_message(markers)):
            self.scenes_written += 1

    def poll(self) -> float:
        """Discovery, flushing, progress and limits; returns the seconds until the next of them is due."""
        cfg, now = self.config, time.monotonic()
        if now >= self._next_discovery:
            self.discover()
            self._next_discovery = now + cfg.discovery_period_s
        if now >= self._next_flush:
            self.bag.flush()
            self._next_flush = now + cfg.flush_period_s
        if self.scene is not None and now >= self._next_scene:
            self.write_scene()
            self._next_scene = now + 1.0 / cfg.scene_hz
        if cfg.progress_period_s and now >= self._next_progress:
            self._print_progress(now)
            self._next_progress = now + cfg.progress_period_s
        if cfg.max_duration_s and now - self._start >= cfg.max_duration_s:
            self.done, self.stop_reason = True, f"the duration limit of {cfg.max_duration_s:g} s"
        due = ([self._next_discovery, self._next_flush] + ([self._next_progress] if cfg.progress_period_s else [])
               + ([self._next_scene] if self.scene is not None else []))
        return max(0.0, min(due) - time.monotonic())

    def _print_progress(self, now: float) -> None:
        st = self.bag.stats
        rate = (st.messages - self._progress_count) / max(now - self._progress_time, 1e-9)
        self._progress_count, self._progress_time = st.messages, now
        line = (f"dog-record: {st.messages} messages, {st.bytes_in / 1e6:.2f} MB, {rate:.0f} msg/s, "
                f"{len(self.bag.topics)} topics, {now - self._start:.0f} s")
        print(("\r" + line) if self._tty else line, end="" if self._tty else "\n", file=sys.stderr, flush=True)

    def close(self) -> None:
        """Finish the bag (on Ctrl-C, SIGTERM or a limit)."""
        self.bag.close()
        st = self.bag.stats
        why = f" ({self.stop_reason})" if self.stop_reason else ""
        files = f" in {len(self.bag.files)} files" if len(self.bag.files) > 1 else ""
        print(("\n" if self._tty else "") + f"dog-record: wrote {self.bag.folder}: {st.messages} messages on "
              f"{len(self.bag.topics)} topics, {self.bag.file_bytes / 1e6:.2f} MB{files}{why}", file=sys.stderr, flush=True)
        if self.skipped_topics:
            print(f"dog-record: warning: {len(self.skipped_topics)} topics not recorded: "
                  + "; ".join(f"{t} ({why})" for t, why in sorted(self.skipped_topics.items())), file=sys.stderr, flush=True)
        if self.scene_errors:
            print(f"dog-record: warning: {self.scene_errors} scenes skipped (odometry or joint states unusable)",
                  file=sys.stderr, flush=True)


def _parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="dog-record", description=__doc__)
    add_dataclass_flags(parser, RecordConfig)
    hands = parser.add_argument_group("ros2 bag record's spellings")
    hands.add_argument("positional_topics", nargs="*", metavar="TOPIC", help="topics to record (as --topics)")
    hands.add_argument("-o", dest="output", default=argparse.SUPPRESS, metavar="NAME", help="= --output")
    hands.add_argument("-a", "--all", dest="all_topics", action="store_true", default=argparse.SUPPRESS, help="= --all-topics")
    hands.add_argument("-d", dest="max_bag_duration", type=float, default=argparse.SUPPRESS, metavar="S",
                       help="= --max-bag-duration")
    hands.add_argument("-b", dest="max_bag_size", type=int, default=argparse.SUPPRESS, metavar="BYTES",
                       help="= --max-bag-size")
    hands.add_argument("-s", dest="storage", default=argparse.SUPPRESS, metavar="mcap", help="= --storage")
    parser.add_argument("--repair", metavar="BAG", help="rewrite a bag cut short or damaged (every complete message, a "
                        "summary, a footer, metadata.yaml) so that every reader opens it, say what was lost, then exit")
    return parser


def record_config(args: argparse.Namespace) -> RecordConfig:
    """The RecordConfig of parsed arguments (--topics and positional topics together)."""
    values = {f.name: getattr(args, f.name) for f in dataclasses.fields(RecordConfig)}
    values["topics"] = tuple(args.topics or ()) + tuple(args.positional_topics)
    return RecordConfig(**values)


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.repair:
            report = repair(args.repair)
            print(f"dog-record: repaired {args.repair}: {report}", file=sys.stderr)
            return 0
        config = record_config(args)
    except (BagError, ValueError, OSError) as exc:
        print(f"dog-record: {exc}", file=sys.stderr)
        return 2
    if config.nice:
        os.nice(config.nice)
    return run_node("dog-record", lambda: RecorderNode(config), lambda node: node.close())


if __name__ == "__main__":
    sys.exit(main())
