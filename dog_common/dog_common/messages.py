"""Serialized ROS messages read and checked without ROS: fast CDR readers, the CDR completeness walk, joint and
odometry validation (the nodes deserialize with rclpy only what these leave to it)."""

from __future__ import annotations

import array
import math
import struct
from collections import Counter

import numpy as np

from .params import stamp_to_step


def as_doubles(values: np.ndarray) -> array.array:
    """A float64 numpy vector as the array.array rclpy stores double sequences in (no per-element checks)."""
    return array.array("d", np.ascontiguousarray(values, dtype=np.float64).tobytes())


def as_vector(data) -> np.ndarray:
    """A message's double sequence as a float64 numpy array (no copy when it is an array.array)."""
    if isinstance(data, array.array) and data.typecode == "d":
        return np.frombuffer(data, dtype=np.float64)
    return np.asarray(data, dtype=np.float64)


CDR_LE = b"\x00\x01"
"""Encapsulation of little-endian plain CDR (XCDR1), as Fast DDS and Cyclone DDS serialize ROS messages."""
_HEADER = struct.Struct("<iII")
"""std_msgs/Header at the start of a CDR message: stamp.sec, stamp.nanosec, then frame_id's length (with its NUL)."""
_COUNT = struct.Struct("<I")


def _aligned(offset: int, size: int) -> int:
    """`offset` in a serialized message moved on to a multiple of `size` (CDR aligns from after the encapsulation)."""
    return offset + (-(offset - 4) % size)


def cdr_string_sequence(strings) -> tuple[int, list[tuple[int, bytes]]]:
    """A sequence<string> in little-endian CDR from a 4-aligned offset: its length and its [(offset, bytes)] runs."""
    # The runs leave the alignment padding out: a serializer may leave those bytes uninitialised.
    runs = [[0, _COUNT.pack(len(strings))]]
    length = 4
    for text in strings:
        pad = -length % 4
        raw = text.encode() + b"\0"
        if pad:
            runs.append([length + pad, b""])
        runs[-1][1] += _COUNT.pack(len(raw)) + raw
        length += pad + 4 + len(raw)
    return length, [(offset, bytes(run)) for offset, run in runs]


class JointStateReader:
    """Stamp, positions and velocities of a serialized sensor_msgs/JointState naming `names`, not deserialized."""

    def __init__(self, names) -> None:
        self.n = len(names)
        self._names_length, self._names = cdr_string_sequence(names)

    def read(self, data: bytes):
        """(sec, nanosec, positions, velocities), views into `data`; None for any other layout (deserialize it then)."""
        if not data.startswith(CDR_LE) or len(data) < 16:
            return None
        sec, nanosec, frame_len = _HEADER.unpack_from(data, 4)
        at = _aligned(16 + frame_len, 4)
        for offset, run in self._names:
            if not data.startswith(run, at + offset):
                return None
        at = _aligned(at + self._names_length, 4)
        n, size = self.n, 8 * self.n
        if len(data) < at + 4 or _COUNT.unpack_from(data, at)[0] != n:
            return None
        positions = _aligned(at + 4, 8)
        at = positions + size
        if len(data) < at + 4 or _COUNT.unpack_from(data, at)[0] != n:
            return None
        velocities = _aligned(at + 4, 8)
        at = velocities + size
        if len(data) < at + 4:
            return None
        efforts = _COUNT.unpack_from(data, at)[0]
        # The efforts are not read, but a message cut inside them is not a JointState.
        if efforts and len(data) < _aligned(at + 4, 8) + 8 * efforts:
            return None
        return (sec, nanosec, np.frombuffer(data, np.float64, n, positions),
                np.frombuffer(data, np.float64, n, velocities))


_IMU_DOUBLES = 4 + 9 + 3 + 9 + 3 + 9
_IMU_WXYZ_GYRO = np.array([3, 0, 1, 2, 13, 14, 15])
"""Orientation as w, x, y, z and the angular velocity, among an Imu's doubles (orientation is stored x, y, z, w)."""


def read_imu(data: bytes):
    """(sec, nanosec, [w, x, y, z, wx, wy, wz]) of a serialized sensor_msgs/Imu; None for any other layout."""
    if not data.startswith(CDR_LE) or len(data) < 16:
        return None
    sec, nanosec, frame_len = _HEADER.unpack_from(data, 4)
    at = _aligned(16 + frame_len, 8)
    if len(data) < at + 8 * _IMU_DOUBLES:
        return None
    return sec, nanosec, np.frombuffer(data, np.float64, _IMU_DOUBLES, at)[_IMU_WXYZ_GYRO]


_ODOM_DOUBLES = 7 + 36 + 6 + 36
_ODOM_POSE_TWIST = np.r_[0:7, 43:49]
"""Pose (position, orientation x, y, z, w) and twist among an Odometry's doubles, without the covariances."""


def read_odom(data: bytes):
    """(sec, nanosec, [x, y, z, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz]) of a serialized nav_msgs/Odometry (pose, then
    twist); None for any other layout."""
    if not data.startswith(CDR_LE) or len(data) < 16:
        return None
    sec, nanosec, frame_len = _HEADER.unpack_from(data, 4)
    at = _aligned(16 + frame_len, 4)
    if len(data) < at + 4:
        return None
    at = _aligned(at + 4 + _COUNT.unpack_from(data, at)[0], 8)
    if len(data) < at + 8 * _ODOM_DOUBLES:
        return None
    return sec, nanosec, np.frombuffer(data, np.float64, _ODOM_DOUBLES, at)[_ODOM_POSE_TWIST]

_ARRAY_HEAD = struct.Struct("<II")


def read_float64_array(data: bytes):
    """(layout.data_offset, data) of a serialized std_msgs/Float64MultiArray, data a view; None for any other layout."""
    if not data.startswith(CDR_LE) or len(data) < 8:
        return None
    (dims,), at = _COUNT.unpack_from(data, 4), 8
    for _ in range(dims):
        if len(data) < at + 4:
            return None
        at = _aligned(at + 4 + _COUNT.unpack_from(data, at)[0], 4) + 8
    if len(data) < at + 8:
        return None
    offset, n = _ARRAY_HEAD.unpack_from(data, at)
    at = _aligned(at + 8, 8) if n else at + 8
    if len(data) < at + 8 * n:
        return None
    return offset, np.frombuffer(data, np.float64, n, at)


class MessageRejected(ValueError):
    """A message a subscription handler refuses; `reason` (undeserializable, length, non_finite, ...) is what it is counted under."""

    def __init__(self, reason: str, text: str) -> None:
        super().__init__(text)
        self.reason = reason


_BASIC_SIZES = {"boolean": 1, "octet": 1, "char": 1, "uint8": 1, "int8": 1, "uint16": 2, "int16": 2, "uint32": 4,
                "int32": 4, "float": 4, "uint64": 8, "int64": 8, "double": 8}
_LAYOUTS: dict = {}


class _Unsupported(Exception):
    """A field kind the CDR walk leaves to the deserializer (wide strings, bounded types, long double)."""


class _Short(Exception):
    """The serialized message ends before the field (or holds an invalid boolean)."""


def _cdr_field(kind):
    """A compiled field: ("basic", size, count), ("bool", count), ("string",), ("seq", field), ("array", n, field),
    ("struct", fields)."""
    from rosidl_parser import definition as idl

    if isinstance(kind, idl.BasicType):
        if kind.typename == "boolean":
            return ("bool", 1)
        if kind.typename not in _BASIC_SIZES:
            raise _Unsupported(kind.typename)
        return ("basic", _BASIC_SIZES[kind.typename], 1)
    if isinstance(kind, idl.UnboundedString):
        return ("string",)
    if isinstance(kind, idl.NamespacedType):
        import importlib

        return ("struct", _cdr_layout(getattr(importlib.import_module(".".join(kind.namespaces)), kind.name)))
    if isinstance(kind, idl.Array):
        inner = _cdr_field(kind.value_type)
        if inner[0] == "basic":
            return ("basic", inner[1], kind.size)
        return ("bool", kind.size) if inner[0] == "bool" else ("array", kind.size, inner)
    if isinstance(kind, idl.UnboundedSequence):
        return ("seq", _cdr_field(kind.value_type))
    raise _Unsupported(type(kind).__name__)


def _cdr_layout(msg_type):
    """The compiled fields of a message type (cached); None when a field is not supported."""
    if msg_type not in _LAYOUTS:
        try:
            _LAYOUTS[msg_type] = tuple(_cdr_field(kind) for kind in msg_type.SLOT_TYPES)
        except _Unsupported:
            _LAYOUTS[msg_type] = None
    return _LAYOUTS[msg_type]


def _cdr_walk(data: bytes, at: int, field, count: struct.Struct) -> int:
    """The offset after `field` serialized at `at`; _Short when the message ends first."""
    kind = field[0]
    if kind == "basic":
        size, n = field[1], field[2]
        at = _aligned(at, size) + size * n
    elif kind == "bool":
        if len(data) < at + field[1] or any(b > 1 for b in data[at:at + field[1]]):
            raise _Short
        at += field[1]
    elif kind == "string":
        at = _aligned(at, 4)
        if len(data) < at + 4:
            raise _Short
        at += 4 + count.unpack_from(data, at)[0]
    elif kind == "struct":
        for inner in field[1]:
            at = _cdr_walk(data, at, inner, count)
    elif kind == "array":
        for _ in range(field[1]):
            at = _cdr_walk(data, at, field[2], count)
    else:
        at = _aligned(at, 4)
        if len(data) < at + 4:
            raise _Short
        n, inner = count.unpack_from(data, at)[0], field[1]
        at += 4
        if n > len(data) - at:
            raise _Short  # every element takes a byte at least: no loop or allocation for a hostile count
        if n and inner[0] == "basic":
            at = _aligned(at, inner[1]) + inner[1] * n
        elif inner[0] == "bool":
            at = _cdr_walk(data, at, ("bool", n), count)
        else:
            for _ in range(n):
                at = _cdr_walk(data, at, inner, count)
    if at > len(data):
        raise _Short
    return at


def cdr_complete(data: bytes, msg_type) -> bool | None:
    """Whether `data` holds a whole `msg_type` in plain CDR (every field within the bytes, booleans 0 or 1), as the
    deserializer requires; None for another encapsulation or a type with fields the walk leaves to the deserializer."""
    layout = _cdr_layout(msg_type)
    if layout is None or len(data) < 4 or data[0] != 0 or data[1] > 1:
        return None
    count = _COUNT if data[1] == 1 else struct.Struct(">I")
    try:
        _cdr_walk(data, 4, ("struct", layout), count)
    except _Short:
        return False
    return True


def _type_name(msg_type) -> str:
    return f"{msg_type.__module__.split('.')[0]}/{msg_type.__name__}"


JOINT_VALUE_LIMIT = 1e6
"""The most a state's joint values (rad, rad/s) may hold, as the root sum of squares of its positions and velocities:
more is no state of a joint, and would overflow the PD law's arithmetic into NaN efforts."""


_JOINT_LIMIT_SQUARED = JOINT_VALUE_LIMIT ** 2


def check_joint_values(*arrays: np.ndarray) -> None:
    """MessageRejected (non_finite, out_of_range) unless every value is finite and their root sum of squares is at most
    JOINT_VALUE_LIMIT."""
    # One dot product per array: NaN and inf fail the comparison too, and this runs for every 500 Hz state.
    total = 0.0
    for values in arrays:
        total += float(values @ values)
    if not total <= _JOINT_LIMIT_SQUARED:
        if all(np.all(np.isfinite(values)) for values in arrays):
            raise MessageRejected("out_of_range", f"joint values beyond {JOINT_VALUE_LIMIT:g} (root sum of squares)")
        raise MessageRejected("non_finite", "a joint value is not finite")


def stamp_step(sec: int, nanosec: int, physics_dt_ns: int) -> int:
    """The physics step of a state's header stamp; MessageRejected (stamp) unless 0 <= step < 2**32, the range of the
    step tag (layout.data_offset, a uint32) the nodes answer a state with."""
    step = stamp_to_step(sec, nanosec, physics_dt_ns)
    if not (0 <= step < 2**32 and nanosec < 1_000_000_000):
        raise MessageRejected("stamp", f"stamp {sec} s {nanosec} ns is no physics step of an episode")
    return step


class JointOrder:
    """Arrays of a JointState in the robot's joint order, matched by name (any order; extra joints are ignored)."""

    def __init__(self, joint_names) -> None:
        self.names = tuple(joint_names)
        self._seen = self.names
        self._index: np.ndarray | None = None
        """Positions of the robot's joints among the names last seen; None when they are the robot's, in its order."""

    def _match(self, names: tuple[str, ...]) -> None:
        index = {}
        for i, name in enumerate(names):
            if name in index:
                raise MessageRejected("joint_names", f"joint {name!r} named twice")
            index[name] = i
        missing = [name for name in self.names if name not in index]
        if missing:
            raise MessageRejected("joint_names", f"the joint names lack {missing}")
        self._index = None if names == self.names else np.array([index[name] for name in self.names])
        self._seen = names

    def select(self, names, *arrays: np.ndarray) -> tuple[np.ndarray, ...]:
        """`arrays` (one value per name each) in the robot's joint order; MessageRejected when a name is missing or
        repeated, a length differs from the names' or the selected values fail check_joint_values."""
        names = tuple(names)
        if names != self._seen:
            self._match(names)
        for values in arrays:
            if values.shape != (len(names),):
                raise MessageRejected("length", f"{values.size} values for {len(names)} joint names")
        if self._index is not None:
            arrays = tuple(values[self._index] for values in arrays)
        check_joint_values(*arrays)
        return arrays


POSITION_LIMIT_M = 1e6
"""The farthest an odometry position may lie from its origin along each axis (m): farther is no pose of the dog, and
would overflow a pursuit's arithmetic into NaN commands."""


def check_odometry(odom):
    """`odom` ((sec, nanosec, [x, y, z, qx, qy, qz, qw, vx, vy, vz, wx, wy, wz])) when it is a pose of the dog;
    MessageRejected when its pose or forward speed is not finite, its position is beyond POSITION_LIMIT_M or its
    orientation is not a rotation."""
    values = odom[2]
    if not np.all(np.isfinite(values[:8])):
        raise MessageRejected("non_finite", "a pose or forward speed that is not finite")
    if not np.all(np.abs(values[:3]) <= POSITION_LIMIT_M):
        raise MessageRejected("out_of_range", f"a position beyond {POSITION_LIMIT_M:g} m")
    if not 0.5 < float(np.linalg.norm(values[3:7])) < 1.5:
        raise MessageRejected("not_a_rotation", "an orientation that is not a unit quaternion")
    return odom


class Rejections:
    """Messages refused per topic and reason, and when to warn of them: at most once per throttle_s per topic."""

    def __init__(self, throttle_s: float = 1.0) -> None:
        self.throttle_s = throttle_s
        self.counts: Counter[tuple[str, str]] = Counter()
        """(topic as subscribed, reason) → messages rejected."""
        self._warned: dict[str, tuple[float, int]] = {}
        """topic → (time of its last warning, its total then)."""

    def add(self, topic: str, exc: MessageRejected, now_s: float) -> str | None:
        """Count a refused message at `now_s` (monotonic s); the warning to log, or None within throttle_s of the
        topic's last one."""
        self.counts[topic, exc.reason] += 1
        total = self.topic_total(topic)
        last_s, last_total = self._warned.get(topic, (-math.inf, 0))
        if now_s - last_s < self.throttle_s:
            return None
        self._warned[topic] = (now_s, total)
        reasons = ", ".join(f"{reason} {n}" for reason, n in sorted(self.by_reason(topic).items()))
        since = f", {total - last_total} since the last warning" if last_total else ""
        return f"{exc}; ignored ({total} rejected so far: {reasons}{since})"

    def topic_total(self, topic: str) -> int:
        return sum(n for (t, _), n in self.counts.items() if t == topic)

    def by_reason(self, topic: str) -> dict[str, int]:
        return {reason: n for (t, reason), n in self.counts.items() if t == topic}

    @property
    def total(self) -> int:
        return sum(self.counts.values())

    def diagnostic_values(self) -> dict:
        """rejected_messages and rejected/TOPIC/REASON counts, for a DiagnosticStatus."""
        values = {"rejected_messages": self.total}
        values.update({f"rejected/{topic.lstrip('/')}/{reason}": n for (topic, reason), n in sorted(self.counts.items())})
        return values
