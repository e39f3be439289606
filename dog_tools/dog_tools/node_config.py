"""Settings, command lines and QoS choices of dog-record, dog-play and dog-view (ROS-free; the nodes build on them)."""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from dataclasses import dataclass

from dog_common.flags import add_dataclass_flags
from dog_common.params import EXECUTORS, check_choice
from dog_common.robots import DEFAULT_ROBOT, get_robot

from .bag import COMPRESSIONS, MAX_CHUNK_SIZE_BYTES, metadata_topics, read_metadata

RELIABLE, BEST_EFFORT = 1, 2
"""rmw_qos_reliability_policy_t values (rclpy.qos.ReliabilityPolicy), as rosbag2 writes them into metadata.yaml."""
TRANSIENT_LOCAL, VOLATILE = 1, 2
"""rmw_qos_durability_policy_t values (rclpy.qos.DurabilityPolicy)."""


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
        check_choice("executor", self.executor, EXECUTORS)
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


def subscription_policy(endpoints) -> tuple[int, int]:
    """(reliability, durability) that matches every publisher: reliable and transient-local only when all offer it."""
    reliable = all(e.qos_profile.reliability == RELIABLE for e in endpoints)
    latched = all(e.qos_profile.durability == TRANSIENT_LOCAL for e in endpoints)
    return (RELIABLE if reliable else BEST_EFFORT), (TRANSIENT_LOCAL if latched else VOLATILE)


def record_parser() -> argparse.ArgumentParser:
    """dog-record's command line."""
    parser = argparse.ArgumentParser(prog="dog-record", description="dog-record: record topics over DDS into a rosbag2 "
                                     "folder with MCAP storage (what `ros2 bag record` writes).")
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


@dataclass(frozen=True)
class PlayConfig:
    """What dog-play publishes and how fast."""

    bag: str = ""
    """Bag folder (or .mcap file) to play."""
    rate: float = 1.0
    """Playback speed: 2 plays twice as fast as recorded."""
    loop: bool = False
    """Start again from the beginning at the end of the bag."""
    topics: tuple[str, ...] = ()
    """Play only these topics (empty = all)."""
    start_offset: float = 0.0
    """Start this many seconds (bag time) after the bag's first message, on every pass."""
    clock_hz: float = 0.0
    """Publish /clock from the bag's time at this rate (0 = no; the bag's own /clock, if recorded, is played as is)."""
    delay_s: float = 0.0
    """Wait this long (wall s) after creating the publishers, so subscribers match before the first message."""
    queue_depth: int = 100
    """History depth of each publisher."""
    executor: str = "events"
    """rclpy executor: events or single."""

    def __post_init__(self) -> None:
        if not self.bag:
            raise ValueError("give the bag to play")
        if not self.rate > 0:
            raise ValueError("rate must be > 0")
        if self.clock_hz < 0 or self.delay_s < 0 or self.queue_depth < 1 or not self.start_offset >= 0:
            raise ValueError("clock_hz, delay_s and start_offset must be >= 0, queue_depth >= 1")
        check_choice("executor", self.executor, EXECUTORS)


def replay_policy(profiles) -> tuple[int, int]:
    """(reliability, durability) to replay a topic with (`profiles`: bag.offered_qos_profiles): reliable and
    transient-local when every recorded publisher offered it; reliable and volatile when none was recorded."""
    reliable = bool(profiles) and all(int(p.get("reliability", 0)) == RELIABLE for p in profiles)
    latched = bool(profiles) and all(int(p.get("durability", 0)) == TRANSIENT_LOCAL for p in profiles)
    return (RELIABLE if reliable or not profiles else BEST_EFFORT), (TRANSIENT_LOCAL if latched else VOLATILE)


def bag_topics(bag) -> dict:
    """name → bag.TopicMetadata of a bag folder's metadata.yaml ({} for a bare .mcap file); BagError if malformed."""
    if str(bag).endswith(".mcap"):
        return {}
    return metadata_topics(read_metadata(bag))


def play_parser() -> argparse.ArgumentParser:
    """dog-play's command line."""
    parser = argparse.ArgumentParser(prog="dog-play", description="dog-play: publish a recorded rosbag2 MCAP bag back onto "
                                     "DDS with its original timing (what `ros2 bag play` does).")
    parser.add_argument("bag", help="bag folder (or .mcap file) to play")
    add_dataclass_flags(parser, PlayConfig, skip=("bag",))
    hands = parser.add_argument_group("ros2 bag play's spellings")
    hands.add_argument("-r", dest="rate", type=float, default=argparse.SUPPRESS, metavar="RATE", help="= --rate")
    hands.add_argument("-l", dest="loop", action="store_true", default=argparse.SUPPRESS, help="= --loop")
    return parser


def play_config(args: argparse.Namespace) -> PlayConfig:
    """The PlayConfig of parsed arguments."""
    return PlayConfig(**{f.name: tuple(getattr(args, f.name)) if f.name == "topics" else getattr(args, f.name)
                         for f in dataclasses.fields(PlayConfig)})


@dataclass(frozen=True)
class ViewConfig:
    """Where dog-view listens and what it shows."""

    robot: str = DEFAULT_ROBOT
    """Robot drawn: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml)."""
    host: str = "127.0.0.1"
    """Address the WebSocket server listens on (0.0.0.0 for other computers)."""
    port: int = 8765
    """WebSocket port (Foxglove's default; 0 = any free port)."""
    namespace: str = "/dog"
    """Namespace of the dog's topics."""
    scene_hz: float = 30.0
    """Scene and attitude updates per wall second."""
    terrain_period_s: float = 2.0
    """Send the terrain again this often, so a client that connects later gets it."""
    executor: str = "events"
    """rclpy executor: events or single."""
    diagnostics_period_s: float = 1.0
    """Publish /diagnostics (rejected messages per topic and reason) every this many wall seconds (0 = never)."""

    def __post_init__(self) -> None:
        get_robot(self.robot)
        if not 0 <= self.port <= 65535:
            raise ValueError("port must be in 0..65535")
        if not (self.scene_hz > 0 and self.terrain_period_s > 0):
            raise ValueError("scene_hz and terrain_period_s must be > 0")
        if not (math.isfinite(self.diagnostics_period_s) and self.diagnostics_period_s >= 0):
            raise ValueError("diagnostics_period_s must be >= 0")
        check_choice("executor", self.executor, EXECUTORS)
