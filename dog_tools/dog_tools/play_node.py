"""dog-play: publish a recorded rosbag2 MCAP bag back onto DDS with its original timing (what `ros2 bag play` does)."""

from __future__ import annotations

import sys
import time

from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from dog_common.ros_common import CLOCK_QOS, run_node

from .bag import BagError, BagReader
from .node_config import PlayConfig, bag_topics, play_config, play_parser, replay_policy
from .record_node import message_class


def recorded_qos(profiles, depth: int) -> QoSProfile:
    """The QoS to replay a topic with (node_config.replay_policy)."""
    reliability, durability = replay_policy(profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy(reliability),
                      durability=DurabilityPolicy(durability))


class PlayerNode(Node):
    """Publishes each message of the bag (raw CDR) when its recorded time, scaled by the rate, comes."""

    def __init__(self, config: PlayConfig, **kwargs) -> None:
        super().__init__("dog_play", **kwargs)
        self.config = config
        offered = {name: t.offered_qos for name, t in bag_topics(config.bag).items()}
        self.report = ""
        """What the bag's damage dropped (empty for a sound bag)."""
        self._topics = self._scan(config)
        if not self._topics:
            raise BagError(f"{config.bag}: no messages to play" + (f" on {list(config.topics)}" if config.topics else ""))
        self._outputs = {}
        for topic, (type_name, _) in self._topics.items():
            try:
                cls = message_class(type_name)
            except (ImportError, AttributeError, ValueError):
                raise BagError(f"{topic}: message type {type_name} is not installed here") from None
            self._outputs[topic] = self.create_publisher(cls, topic, recorded_qos(offered.get(topic, ()), config.queue_depth))
        self._clock = self.create_publisher(Clock, "/clock", CLOCK_QOS) if config.clock_hz else None
        self.done = False
        self.published = 0
        self.loops = 0
        self._messages = None
        self._next = None
        self._start_wall = time.monotonic() + config.delay_s
        self._next_clock = self._start_wall
        self._rewind()

    def _scan(self, config: PlayConfig) -> dict[str, tuple[str, int]]:
        """topic → (type, first time) of what will be played; reads the bag once (and says what its damage dropped)."""
        reader = BagReader(config.bag)
        topics, first, last = {}, None, None
        for message in reader.messages(config.topics or None):
            topics.setdefault(message.topic, (message.type_name, message.log_time_ns))
            first = message.log_time_ns if first is None else first
            last = message.log_time_ns
        if topics and (last - first) < config.start_offset * 1e9:
            raise BagError(f"--start-offset {config.start_offset:g} s is past the end of {config.bag} "
                           f"({(last - first) / 1e9:.3f} s long)")
        self.report = reader.report()
        if self.report:
            self.get_logger().warning(f"{config.bag}: {self.report}; playing what was recovered")
        return topics

    def _rewind(self) -> None:
        self._messages = BagReader(self.config.bag).messages(self.config.topics or None)
        self._next = next(self._messages, None)
        first = self._next.log_time_ns if self._next is not None else 0
        self._bag_start_ns = first + int(self.config.start_offset * 1e9)
        while self._next is not None and self._next.log_time_ns < self._bag_start_ns:
            self._next = next(self._messages, None)

    def bag_time_ns(self, now: float) -> int:
        """The bag time that plays at monotonic time `now`."""
        return self._bag_start_ns + int(max(now - self._start_wall, 0.0) * self.config.rate * 1e9)

    def poll(self) -> float:
        """Publish every message that is due; returns the seconds until the next one."""
        now = time.monotonic()
        if now < self._start_wall:
            return self._start_wall - now
        if self._clock is not None and now >= self._next_clock:
            ns = self.bag_time_ns(now)
            msg = Clock()
            msg.clock.sec, msg.clock.nanosec = ns // 1_000_000_000, ns % 1_000_000_000
            self._clock.publish(msg)
            self._next_clock = max(self._next_clock + 1.0 / self.config.clock_hz, now)
        due_ns = self.bag_time_ns(now)
        while self._next is not None and self._next.log_time_ns <= due_ns:
            if not (self._clock is not None and self._next.topic == "/clock"):
                self._outputs[self._next.topic].publish(self._next.data)
                self.published += 1
            self._next = next(self._messages, None)
        if self._next is None:
            self.loops += 1
            if not self.config.loop:
                self.done = True
                return 0.0
            self._start_wall = time.monotonic()
            self._rewind()
            return 0.0
        wait = (self._next.log_time_ns - due_ns) / 1e9 / self.config.rate
        if self._clock is not None:
            wait = min(wait, self._next_clock - now)
        return max(0.0, wait)


def main(argv: list[str] | None = None) -> int:
    args = play_parser().parse_args(argv)
    try:
        config = play_config(args)
        BagReader(config.bag)  # a missing bag, or a malformed metadata.yaml, is refused before ROS starts
        bag_topics(config.bag)
    except (BagError, ValueError) as exc:
        print(f"dog-play: {exc}", file=sys.stderr)
        return 2

    def finished(node) -> None:
        print(f"dog-play: published {node.published} messages from {config.bag}"
              + (f" ({node.loops} passes)" if config.loop else ""), file=sys.stderr)
        if node.report:
            print(f"dog-play: warning: {node.report}", file=sys.stderr)

    return run_node("dog-play", lambda: PlayerNode(config), finished)


if __name__ == "__main__":
    sys.exit(main())
