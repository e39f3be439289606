"""dog-record: record topics over DDS into a rosbag2 folder with MCAP storage (what `ros2 bag record` writes)."""

from __future__ import annotations

import importlib
import os
import sys
import time
from functools import partial

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from dog_common.ros_common import run_node

from .bag import BagError, BagWriter, message_definition, repair
from .node_config import RecordClock, RecordConfig, offered_qos_yaml, record_config, record_parser, subscription_policy


def message_class(type_name: str):
    """The rclpy message class of `pkg/msg/Type`."""
    package, kind, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.{kind}"), name)


def subscription_qos(endpoints, depth: int) -> QoSProfile:
    """A QoS that matches every publisher (node_config.subscription_policy)."""
    reliability, durability = subscription_policy(endpoints)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy(reliability),
                      durability=DurabilityPolicy(durability))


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


def main(argv: list[str] | None = None) -> int:
    args = record_parser().parse_args(argv)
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
