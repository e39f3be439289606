"""ROS helpers every node shares: QoS profiles, deserializing guarded by dog_common.messages' readers and checks,
guarded subscriptions, parameter declaration, diagnostics, the Jazzy main()."""

from __future__ import annotations

import array
import os
import signal
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64MultiArray

from .messages import (_JOINT_LIMIT_SQUARED, JOINT_VALUE_LIMIT, POSITION_LIMIT_M, JointOrder,  # noqa: F401
                       JointStateReader, MessageRejected, Rejections, _type_name, as_doubles, as_vector, cdr_complete,
                       check_joint_values, check_odometry, read_float64_array, read_imu, read_odom, stamp_step)
from .params import ParamSpec

_RMWError = rclpy_implementation.RMWError
"""What rclpy raises for bytes that do not deserialize."""

STATE_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""joint_states, imu, odom: reliable so that lockstep loses no state; best-effort subscribers match it too."""
COMMAND_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                         durability=DurabilityPolicy.VOLATILE)
"""joint_efforts, joint_targets: reliable, only the newest command matters."""
EVENT_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=50, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""reward, reward_terms: reliable with a deep queue so that a learner misses no period."""
CLOCK_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                       durability=DurabilityPolicy.VOLATILE)
"""/clock: newest only; rclpy's best-effort time source matches it."""
DIAGNOSTICS_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=10, reliability=ReliabilityPolicy.RELIABLE,
                             durability=DurabilityPolicy.VOLATILE)
"""/diagnostics: as diagnostic_updater publishes it."""
DESCRIPTION_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.RELIABLE,
                              durability=DurabilityPolicy.TRANSIENT_LOCAL)
"""robot_description: latched as robot_state_publisher does, so a subscriber that joins later still gets it."""
CMD_VEL_QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1, reliability=ReliabilityPolicy.BEST_EFFORT,
                         durability=DurabilityPolicy.VOLATILE)
"""cmd_vel subscriptions: newest only; best effort, so that both reliable (ros2 topic pub, teleop, Nav2) and
best-effort publishers match."""
DIAGNOSTICS_TOPIC = "/diagnostics"
HARDWARE_ID = "bionic_dog"
FASTDDS_PROFILES = Path(__file__).resolve().parent / "dds" / "fastdds_profiles.xml"
"""Fast DDS participant profile of the nodes: announcements every 0.1 s, so late joiners discover them quickly."""


def dds_environment(environ=os.environ) -> None:
    """Defaults for DDS that a user's own settings override: localhost discovery, the nodes' Fast DDS profile."""
    environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    environ.setdefault("FASTRTPS_DEFAULT_PROFILES_FILE", str(FASTDDS_PROFILES))


def deserialize(data: bytes, msg_type):
    """`data` deserialized as `msg_type`; MessageRejected (undeserializable) when it is not one.

    Bytes the CDR walk finds short are refused before the deserializer sees them: it would print a line to stderr
    for each (a flood of them would flood the log) and allocate a sequence's claimed length first.
    """
    if cdr_complete(data, msg_type) is False:
        raise MessageRejected("undeserializable", f"{len(data)} bytes that are not a serialized {_type_name(msg_type)}")
    try:
        return deserialize_message(data, msg_type)
    except _RMWError:
        raise MessageRejected("undeserializable", f"{len(data)} bytes that are not a serialized {_type_name(msg_type)}") from None


def float64_array(data: bytes) -> tuple[int, np.ndarray]:
    """(layout.data_offset, data) of a serialized std_msgs/Float64MultiArray; MessageRejected when it is not one."""
    fast = read_float64_array(data)
    if fast is not None:
        return fast
    msg = deserialize(data, Float64MultiArray)
    return msg.layout.data_offset, as_vector(msg.data)


class JointStates:
    """Stamp, positions and velocities of serialized sensor_msgs/JointState messages in the robot's joint order: read
    from the bytes when they name the joints in that order (as the sim sends them), else deserialized and matched by name."""

    def __init__(self, names) -> None:
        self.reader = JointStateReader(names)
        self.order = JointOrder(names)
        self.deserialized = 0
        """Messages not in the layout the reader takes, so deserialized in full."""

    def read(self, data: bytes):
        """(sec, nanosec, q, qd); MessageRejected when undeserializable, unmatched by name or its values fail
        check_joint_values."""
        state = self.reader.read(data)
        if state is not None:
            q, qd = state[2], state[3]
            if not float(q @ q + qd @ qd) <= _JOINT_LIMIT_SQUARED:
                check_joint_values(q, qd)
            return state
        self.deserialized += 1
        msg = deserialize(data, JointState)
        q, qd = self.order.select(msg.name, as_vector(msg.position), as_vector(msg.velocity))
        return msg.header.stamp.sec, msg.header.stamp.nanosec, q, qd



class JointAngles:
    """The angles of serialized sensor_msgs/JointState messages in the robot's joint order, matched by name (velocities
    may be absent): what a view of the dog takes."""

    def __init__(self, names) -> None:
        self.reader = JointStateReader(names)
        self.order = JointOrder(names)

    def read(self, data: bytes) -> np.ndarray:
        """The angles; MessageRejected when undeserializable, unmatched by name or they fail check_joint_values."""
        state = self.reader.read(data)
        if state is None:
            msg = deserialize(data, JointState)
            return self.order.select(msg.name, as_vector(msg.position))[0]
        check_joint_values(state[2])
        return state[2]


def odometry(data: bytes):
    """(sec, nanosec, [x, y, z, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz]) of a serialized nav_msgs/Odometry; MessageRejected
    when it does not deserialize, its pose or forward speed is not finite, its position is beyond POSITION_LIMIT_M or
    its orientation is not a rotation."""
    odom = read_odom(data)
    if odom is None:
        from nav_msgs.msg import Odometry

        msg = deserialize(data, Odometry)
        p, o, v, w = msg.pose.pose.position, msg.pose.pose.orientation, msg.twist.twist.linear, msg.twist.twist.angular
        odom = (msg.header.stamp.sec, msg.header.stamp.nanosec,
                np.array([p.x, p.y, p.z, o.x, o.y, o.z, o.w, v.x, v.y, v.z, w.x, w.y, w.z]))
    return check_odometry(odom)


def declare_parameters(node: Node, specs: list[ParamSpec]) -> dict:
    """Declare every spec with its description; return {name: value}.

    A spec whose field takes one value or a list (e.g. per-joint gains) is dynamically typed, so that a double
    and a double array are both accepted from a parameter file and from `ros2 param set`.
    """
    values = {}
    for spec in specs:
        descriptor = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                         dynamic_typing=spec.scalar_or_list)
        values.update(parameter_values([node.declare_parameter(spec.name, spec.default, descriptor)]))
    return values


def parameter_values(params) -> dict:
    """{name: value} of rclpy Parameters, with arrays as lists."""
    values = {}
    for p in params:
        value = p.value
        if isinstance(value, (array.array, np.ndarray)):
            value = list(value)
        values[p.name] = value
    return values


def diagnostic_status(name: str, level: int, message: str, values: dict) -> DiagnosticStatus:
    """One DiagnosticStatus; `level` is 0 (OK), 1 (WARN) or 2 (ERROR), values are shown as strings."""
    status = DiagnosticStatus(level=bytes([level]), name=name, message=message, hardware_id=HARDWARE_ID)
    status.values = [KeyValue(key=k, value=f"{v:.4g}" if isinstance(v, float) else str(v)) for k, v in values.items()]
    return status


def diagnostic_array(node: Node, *statuses: DiagnosticStatus) -> DiagnosticArray:
    """A DiagnosticArray stamped with the node's clock."""
    msg = DiagnosticArray(status=list(statuses))
    msg.header.stamp = node.get_clock().now().to_msg()
    return msg


class ResubscribingSubscription:
    """A subscription made anew when it hears nothing for `after_s` wall seconds while its topic has a publisher.

    A node respawned beside running ones can come up with a reader that discovery never matches to the publisher
    it should hear; a new reader is matched afresh. The topic's own publishers resend (the sim publishes every step,
    and resends in lockstep), so silence with a publisher in the graph is such a reader, not a quiet topic.
    """

    def __init__(self, node: Node, msg_type, topic: str, callback, qos, after_s: float, **kwargs) -> None:
        def heard(msg) -> None:
            # A message the callback refused (it returns False) is no sign of the publisher this reader should hear.
            if callback(msg) is not False:
                self.heard = True

        self.node, self.after_s = node, after_s
        self._create = lambda: node.create_subscription(msg_type, topic, heard, qos, **kwargs)
        self.subscription = self._create()
        self.heard = False
        self.silent_since_s = time.monotonic()
        self.recreated = 0
        """Times the subscription was made anew."""

    def check(self, now_s: float) -> bool:
        """Make the subscription anew if it is due (see the class); whether it was."""
        if self.heard:
            self.heard, self.silent_since_s = False, now_s
            return False
        if self.after_s <= 0 or now_s - self.silent_since_s < self.after_s:
            return False
        self.silent_since_s = now_s
        topic = self.subscription.topic_name
        publishers = self.node.count_publishers(topic)
        if publishers == 0:
            return False
        matched = self.subscription.get_publisher_count()
        self.node.destroy_subscription(self.subscription)
        self.subscription = self._create()
        self.recreated += 1
        self.node.get_logger().warning(f"no {topic} for {self.after_s} s though {publishers} publisher(s) are in the "
                                       f"graph ({matched} matched to this node): subscribed anew")
        return True



class MessageGuard(Rejections):
    """The subscriptions of a node, each callback guarded: a message that does not deserialize or that its handler
    refuses (MessageRejected) is counted per topic and reason and warned of at most once per throttle_s per topic,
    and the node goes on."""

    def __init__(self, node: Node, throttle_s: float = 1.0) -> None:
        super().__init__(throttle_s)
        self.node = node

    def subscribe(self, msg_type, topic: str, handler, qos, raw_handler: bool = False, resubscribe_after_s: float | None = None):
        """A raw subscription whose bytes reach `handler` deserialized (or as bytes with raw_handler), guarded; with
        resubscribe_after_s, a ResubscribingSubscription."""
        callback = self.guarded(topic, msg_type, handler, raw_handler)
        if resubscribe_after_s is not None:
            return ResubscribingSubscription(self.node, msg_type, topic, callback, qos, resubscribe_after_s, raw=True)
        return self.node.create_subscription(msg_type, topic, callback, qos, raw=True)

    def guarded(self, topic: str, msg_type, handler, raw_handler: bool = False):
        """The subscription callback: True when `handler` took the message, False (counted, warned) when refused."""
        def callback(data: bytes) -> bool:
            try:
                handler(data if raw_handler else deserialize(data, msg_type))
            except MessageRejected as exc:
                self.reject(topic, exc)
                return False
            return True

        return callback

    def reject(self, topic: str, exc: MessageRejected) -> None:
        """Count a refused message; warn unless this topic was warned of less than throttle_s ago."""
        warning = self.add(topic, exc, time.monotonic())
        if warning is not None:
            self.node.get_logger().warning(f"{self.node.resolve_topic_name(topic)}: {warning}")


class MessageDiagnostics:
    """/diagnostics of a node that has no other status: its rejected messages every period_s wall seconds (0 = never);
    WARN while messages are being rejected."""

    def __init__(self, node: Node, guard: MessageGuard, period_s: float, values=None) -> None:
        """`values()`: more of the node's counts for the status."""
        self.node, self.guard, self.period_s, self.values = node, guard, period_s, values
        self._pub = node.create_publisher(DiagnosticArray, DIAGNOSTICS_TOPIC, DIAGNOSTICS_QOS) if period_s > 0 else None
        self._next_s = 0.0
        self._last_total = 0

    def poll(self, now_s: float) -> float:
        """Publish when due; return the seconds until the next."""
        if self._pub is None:
            return 1.0
        if now_s < self._next_s:
            return self._next_s - now_s
        self._next_s = now_s + self.period_s
        total = self.guard.total
        new, self._last_total = total - self._last_total, total
        level, message = (1, f"{new} messages rejected in the last {self.period_s:g} s") if new else (0, "ok")
        values = dict(self.values()) if self.values is not None else {}
        values.update(self.guard.diagnostic_values())
        status = diagnostic_status(f"{self.node.get_fully_qualified_name()}: messages", level, message, values)
        self._pub.publish(diagnostic_array(self.node, status))
        return self.period_s


def make_executor(kind: str, context=None):
    """The executor `kind` names (events or single), for driving with spin_once."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


class _StopFlag:
    """Set by SIGINT/SIGTERM; the spin loop ends at the next turn, with the context still valid."""

    def __init__(self) -> None:
        self.signal = None

    def __call__(self, signum, _frame) -> None:
        self.signal = signum


def run_node(name: str, make_node, on_exit=None, args=None) -> int:
    """Jazzy main(): init, spin `make_node()` with spin_once until a signal or `node.done`, exit 0 on Ctrl-C/SIGTERM, 2 on bad parameters.

    rclpy's own signal handler would shut the context down while a callback may be publishing (a traceback on
    Ctrl-C); here a signal only ends the loop, and the node is destroyed before the context is shut down.
    """
    dds_environment()
    stop = _StopFlag()
    previous = {sig: signal.signal(sig, stop) for sig in (signal.SIGINT, signal.SIGTERM)}
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    node = None
    executor = None
    code = 0
    try:
        node = make_node()
        executor = make_executor(node.config.executor)
        executor.add_node(node)
        while stop.signal is None and rclpy.ok() and not getattr(node, "done", False):
            executor.spin_once(timeout_sec=min(node.poll(), 0.1))
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except (ValueError, ParameterException) as exc:
        print(f"{name}: {exc}", file=sys.stderr)
        code = 2
    finally:
        for sig in (signal.SIGINT, signal.SIGTERM):
            signal.signal(sig, signal.SIG_IGN)
        try:
            if node is not None:
                if on_exit is not None:
                    on_exit(node)
                if executor is not None:
                    executor.remove_node(node)
                node.destroy_node()
            rclpy.try_shutdown()
        finally:
            # Restored whatever happens: an ignored SIGINT would be inherited by every process started later.
            for sig, handler in previous.items():
                signal.signal(sig, handler)
    return code


def take_cmd_vel(logger, command_input, msg, now_s: float) -> None:
    """Hand a geometry_msgs/Twist taken at `now_s` to `command_input` (dog_common.command.CommandInput), logging clamps;
    MessageRejected (non_finite) when it is refused."""
    from .command import InvalidCommand

    try:
        command = command_input.receive(msg.linear.x, msg.angular.z, now_s)
    except InvalidCommand as exc:
        raise MessageRejected("non_finite", f"rejected cmd_vel: {exc}; the previous command stays") from None
    if command != (msg.linear.x, msg.angular.z):
        limits = command_input.limits
        logger.warning(f"cmd_vel clamped to {command.forward_mps:.2f} m/s, {command.yaw_rate_radps:+.2f} rad/s (linear.x in "
                       f"[0, {limits.max_forward_mps}], angular.z within ±{limits.max_yaw_rate_radps}; "
                       f"{command_input.clamped} clamped so far)", throttle_duration_sec=1.0)
