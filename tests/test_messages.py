"""dog_common.messages by value: the fast readers give the deserializer's values for the layouts the nodes send and
None for every other (each cut, each other name, each other length), the CDR walk says what the deserializer takes,
and each check refuses exactly at its documented bound, under its documented reason."""

from __future__ import annotations

import array
import math
import struct

import numpy as np
import pytest
from geometry_msgs.msg import Twist
from nav_msgs.msg import Odometry
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import Imu, JointState, RegionOfInterest
from std_msgs.msg import Bool, Float64MultiArray, MultiArrayDimension, String

from dog_common.messages import (CDR_LE, JOINT_VALUE_LIMIT, POSITION_LIMIT_M, JointOrder, JointStateReader,
                                 MessageRejected, as_doubles, as_vector, cdr_complete, cdr_string_sequence,
                                 check_joint_values, check_odometry, read_float64_array, read_imu, read_odom, stamp_step)
from dog_common.robots import BIONIC_DOG

NAMES = BIONIC_DOG.joint_names
FRAMES = ["", "a", "ab", "abc", "abcd", "base_link", "odom_frame_x"]
"""frame_id lengths 0..12: every alignment of what follows the header."""


def _accepts(data: bytes, msg_type) -> bool:
    """Whether rclpy's deserializer takes `data` as a `msg_type`."""
    try:
        deserialize_message(data, msg_type)
    except RuntimeError:
        return False
    return True


def _fields_end(data: bytes, msg_type) -> int:
    """The shortest cut of `data` the deserializer takes: where the last field ends (the serializer pads after it)."""
    end = next(cut for cut in range(len(data) + 1) if _accepts(data[:cut], msg_type))
    assert len(data) - 8 <= end <= len(data)
    return end


def _joint_state(names=NAMES, frame="", efforts=(), sec=3, nanosec=500):
    msg = JointState(name=list(names), position=[0.1 * i - 0.5 for i in range(len(names))],
                     velocity=[1.0 + 0.25 * i for i in range(len(names))], effort=list(efforts))
    msg.header.stamp.sec, msg.header.stamp.nanosec, msg.header.frame_id = sec, nanosec, frame
    return msg


@pytest.fixture(autouse=True)
def fresh_layouts(monkeypatch):
    """Each test compiles the message layouts the CDR walk uses anew (the module caches them per type)."""
    from dog_common import messages

    monkeypatch.setattr(messages, "_LAYOUTS", {})


def _rejected(reason: str, match: str = ""):
    """MessageRejected with `reason` and, when given, a message that `match` matches in full."""
    class _Check:
        def __enter__(self):
            self.raises = pytest.raises(MessageRejected, match=f"^{match}$" if match else None)
            self.info = self.raises.__enter__()
            return self

        def __exit__(self, *exc):
            out = self.raises.__exit__(*exc)
            assert self.info.value.reason == reason
            return out

    return _Check()


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("efforts", [(), tuple(range(12))])
def test_the_joint_state_reader_gives_the_deserializers_values(frame, efforts):
    msg = _joint_state(frame=frame, efforts=efforts, sec=-2, nanosec=999_999_999)
    sec, nanosec, q, qd = JointStateReader(NAMES).read(serialize_message(msg))
    assert (sec, nanosec) == (-2, 999_999_999)
    assert np.array_equal(q, msg.position) and np.array_equal(qd, msg.velocity)
    assert q.dtype == qd.dtype == np.float64 and q.shape == qd.shape == (12,)


@pytest.mark.parametrize("efforts", [(), (1.0,) * 12])
def test_the_joint_state_reader_refuses_every_cut(efforts):
    data = serialize_message(_joint_state(frame="abc", efforts=efforts))
    reader = JointStateReader(NAMES)
    assert reader.read(data) is not None
    end = _fields_end(data, JointState)
    for cut in range(len(data)):
        got = reader.read(data[:cut])
        assert (got is None) == (cut < end), f"a JointState cut at byte {cut} of {len(data)} (fields end at {end})"
    assert reader.read(data + b"\0" * 8) is not None, "bytes after the message are not read"


def test_the_joint_state_reader_takes_only_its_names_in_its_order():
    reader = JointStateReader(NAMES)
    others = [
        _joint_state(names=NAMES[::-1]),
        _joint_state(names=NAMES[:11]),
        _joint_state(names=NAMES + ("extra",)),
        _joint_state(names=[n + "x" for n in NAMES]),
        _joint_state(names=(NAMES[1], NAMES[0]) + NAMES[2:]),
    ]
    for msg in others:
        assert reader.read(serialize_message(msg)) is None, msg.name
    short = _joint_state()
    short.velocity = short.velocity[:11]
    assert reader.read(serialize_message(short)) is None, "11 velocities"
    short = _joint_state()
    short.position = short.position[:11]
    assert reader.read(serialize_message(short)) is None, "11 positions"
    data = bytearray(serialize_message(_joint_state()))
    data[1] = 0  # big-endian CDR
    assert reader.read(bytes(data)) is None
    assert JointStateReader(["a", "bcd"]).read(serialize_message(_joint_state(names=["a", "bcd"])))[2].tolist() == [-0.5, -0.4]


def test_a_string_sequence_is_laid_out_as_cdr():
    length, runs = cdr_string_sequence(["a", "bcd", ""])
    # count 3; "a\0" (len 2) → 4+2 = 10, pad 2 → 12; "bcd\0" → 12+8 = 20; "\0" → 20+5 = 25
    assert length == 25
    assert runs == [(0, struct.pack("<I", 3) + struct.pack("<I", 2) + b"a\0"),
                    (12, struct.pack("<I", 4) + b"bcd\0" + struct.pack("<I", 1) + b"\0")]
    assert cdr_string_sequence([]) == (4, [(0, b"\0\0\0\0")])
    assert cdr_string_sequence(["abc"]) == (12, [(0, struct.pack("<II", 1, 4) + b"abc\0")])


@pytest.mark.parametrize("frame", FRAMES)
def test_read_imu_gives_orientation_wxyz_and_the_gyro(frame):
    msg = Imu()
    msg.header.frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = frame, 7, 11
    msg.orientation.x, msg.orientation.y, msg.orientation.z, msg.orientation.w = 0.1, 0.2, 0.3, 0.9
    msg.angular_velocity.x, msg.angular_velocity.y, msg.angular_velocity.z = -1.5, 2.5, -3.5
    msg.linear_acceleration.x, msg.linear_acceleration.z = 4.0, 9.81
    msg.orientation_covariance = [5.0] * 9
    msg.angular_velocity_covariance = [6.0] * 9
    msg.linear_acceleration_covariance = [8.0] * 9
    data = serialize_message(msg)
    sec, nanosec, values = read_imu(data)
    assert (sec, nanosec) == (7, 11) and values.tolist() == [0.9, 0.1, 0.2, 0.3, -1.5, 2.5, -3.5]
    end = _fields_end(data, Imu)
    for cut in range(len(data)):
        assert (read_imu(data[:cut]) is None) == (cut < end), f"cut at {cut} of {len(data)}, fields end at {end}"
    assert read_imu(b"\x00\x00" + data[2:]) is None, "big-endian"


@pytest.mark.parametrize("frame", FRAMES)
@pytest.mark.parametrize("child", ["", "abc", "base", "basexyz", "base_link"])
def test_read_odom_gives_the_pose_and_twist(frame, child):
    msg = Odometry()
    msg.header.frame_id, msg.child_frame_id, msg.header.stamp.sec, msg.header.stamp.nanosec = frame, child, 9, 13
    p, o = msg.pose.pose.position, msg.pose.pose.orientation
    p.x, p.y, p.z, o.x, o.y, o.z, o.w = 1.0, 2.0, 3.0, 0.0, 0.6, 0.0, 0.8
    v, w = msg.twist.twist.linear, msg.twist.twist.angular
    v.x, v.y, v.z, w.x, w.y, w.z = 0.5, -0.25, 0.125, 0.01, 0.02, 0.03
    msg.pose.covariance = [7.0] * 36
    msg.twist.covariance = [9.0] * 36
    data = serialize_message(msg)
    sec, nanosec, values = read_odom(data)
    assert (sec, nanosec) == (9, 13)
    assert values.tolist() == [1.0, 2.0, 3.0, 0.0, 0.6, 0.0, 0.8, 0.5, -0.25, 0.125, 0.01, 0.02, 0.03]
    end = _fields_end(data, Odometry)
    for cut in range(len(data)):
        assert (read_odom(data[:cut]) is None) == (cut < end), f"cut at {cut} of {len(data)}, fields end at {end}"
    assert read_odom(b"\x00\x00" + data[2:]) is None


ARRAYS = [
    ([], [], 0),
    ([], [1.5], 3),
    ([], [1.0, 2.0, 3.0], 0),
    ([("joints", 12, 12)], [float(i) for i in range(12)], 7),
    ([("a", 2, 4), ("bc", 2, 2)], [0.5, 1.5, 2.5, 3.5], 2**32 - 1),
    ([("", 0, 0)], [], 5),
    ([("xyz", 1, 1)], [-1.0], 1),
]


@pytest.mark.parametrize("dims, data, offset", ARRAYS)
def test_read_float64_array_gives_the_offset_and_data(dims, data, offset):
    msg = Float64MultiArray(data=data)
    msg.layout.data_offset = offset
    msg.layout.dim = [MultiArrayDimension(label=label, size=size, stride=stride) for label, size, stride in dims]
    raw = serialize_message(msg)
    got_offset, values = read_float64_array(raw)
    assert got_offset == offset and values.tolist() == data and values.dtype == np.float64
    end = _fields_end(raw, Float64MultiArray)
    for cut in range(len(raw)):
        assert (read_float64_array(raw[:cut]) is None) == (cut < end), f"cut at {cut} of {len(raw)}, fields end at {end}"
    assert read_float64_array(b"\x00\x00" + raw[2:]) is None


CDR_MESSAGES = [
    _joint_state(frame="ab", efforts=(1.0, 2.0)),
    _joint_state(names=[], frame=""),
    Float64MultiArray(data=[1.0, 2.0]),
    String(data="hello"),
    String(data=""),
    Twist(),
    Bool(data=True),
    RegionOfInterest(x_offset=1, height=2, width=3, do_rectify=True),
]


@pytest.mark.parametrize("msg", CDR_MESSAGES, ids=lambda m: type(m).__name__)
def test_the_cdr_walk_takes_a_whole_message_and_no_cut_of_it(msg):
    data = serialize_message(msg)
    assert cdr_complete(data, type(msg)) is True
    assert cdr_complete(data + b"\0\0\0\0", type(msg)) is True, "trailing bytes are not the walk's business"
    end = _fields_end(data, type(msg))
    for cut in range(4):
        assert cdr_complete(data[:cut], type(msg)) is None, "no encapsulation"
    for cut in range(4, len(data)):
        assert cdr_complete(data[:cut], type(msg)) is (cut >= end), f"cut at {cut} of {len(data)}, fields end at {end}"
    assert deserialize_message(data[:end], type(msg)) == msg


def test_the_cdr_walk_refuses_bad_booleans_and_hostile_counts_and_answers_none_otherwise():
    data = bytearray(serialize_message(Bool(data=True)))
    data[4] = 2
    assert cdr_complete(bytes(data), Bool) is False, "a boolean is 0 or 1"
    roi = bytearray(serialize_message(RegionOfInterest(do_rectify=False)))
    roi[20] = 7
    assert cdr_complete(bytes(roi), RegionOfInterest) is False
    hostile = bytearray(serialize_message(Float64MultiArray(data=[1.0])))
    hostile[12:16] = struct.pack("<I", 2**31)  # the data's count
    assert cdr_complete(bytes(hostile), Float64MultiArray) is False
    names = bytearray(serialize_message(_joint_state(names=["a"])))
    names[20:24] = struct.pack("<I", 2**31)  # the names' count, after the header's empty frame_id
    assert cdr_complete(bytes(names), JointState) is False
    big = bytearray(serialize_message(String(data="abc")))
    big[1] = 0  # big-endian: the length 4 read as 0x04000000
    assert cdr_complete(bytes(big), String) is False
    big[4:8] = struct.pack(">I", 4)
    assert cdr_complete(bytes(big), String) is True, "big-endian CDR is walked with big-endian counts"
    assert cdr_complete(CDR_LE + b"\0\0" + b"\0" * 4, String) is True, "a length of 0 the deserializer reads as ''"
    assert deserialize_message(CDR_LE + b"\0\0" + b"\0" * 4, String) == String(data="")
    hostile_be = b"\x00\x00\x00\x00" + struct.pack(">I", 2**31 + 1) + b"abc\0"
    assert cdr_complete(hostile_be, String) is False, "a big-endian length past 2**31 is a length, not a negative"
    assert cdr_complete(b"\x00\x02\x00\x00hello", String) is None, "another encapsulation: left to the deserializer"
    assert cdr_complete(b"\x01\x01\x00\x00hello", String) is None
    assert cdr_complete(b"\x00\x01\x00", String) is None, "shorter than an encapsulation"


def test_the_cdr_walk_leaves_unsupported_fields_to_the_deserializer():
    from rosidl_parser import definition as idl

    class Bounded:
        SLOT_TYPES = (idl.BoundedString(8),)

    class Wide:
        SLOT_TYPES = (idl.BasicType("int32"), idl.UnboundedWString())

    class LongDouble:
        SLOT_TYPES = (idl.BasicType("long double"),)

    class Ints:
        SLOT_TYPES = (idl.BasicType("int8"), idl.BasicType("int64"), idl.Array(idl.BasicType("uint16"), 3),
                      idl.UnboundedSequence(idl.BasicType("boolean")), idl.Array(idl.UnboundedString(), 2),
                      idl.UnboundedSequence(idl.UnboundedString()))

    class Flags:
        SLOT_TYPES = (idl.Array(idl.BasicType("boolean"), 3), idl.BasicType("uint8"))

    flags = CDR_LE + b"\0\0" + b"\x01\x00\x01" + b"\x07"
    assert cdr_complete(flags, Flags) is True and cdr_complete(flags[:7], Flags) is False
    assert cdr_complete(flags[:4] + b"\x01\x02\x01\x07", Flags) is False, "each boolean of an array is 0 or 1"

    for kind in (Bounded, Wide, LongDouble):
        assert cdr_complete(CDR_LE + b"\0\0" + b"\0" * 16, kind) is None
    # Offsets from the body's start (CDR aligns from there): int8 at 0, pad to 8, int64 8..16, 3 uint16 16..22, pad,
    # bool count 24..28 and 1 bool, pad to 32, 2 strings "a" (length 2, "a\0") 32..38 and 40..46, a sequence of 1
    # string "" 48..57.
    body = (b"\x05" + b"\0" * 7 + struct.pack("<q", -1) + struct.pack("<3H", 1, 2, 3) + b"\0\0" + struct.pack("<I", 1)
            + b"\x01" + b"\0" * 3 + struct.pack("<I", 2) + b"a\0" + b"\0\0" + struct.pack("<I", 2) + b"a\0"
            + b"\0\0" + struct.pack("<II", 1, 1) + b"\0")
    data = CDR_LE + b"\0\0" + body
    assert cdr_complete(data, Ints) is True
    assert [cut for cut in range(len(data)) if cdr_complete(data[:cut], Ints)] == []
    assert cdr_complete(data[:32] + b"\x02" + data[33:], Ints) is False, "a bool in a sequence is 0 or 1"


def test_joint_values_are_refused_beyond_the_limit_and_when_not_finite():
    at_limit = np.array([JOINT_VALUE_LIMIT, 0.0])
    check_joint_values(at_limit)
    check_joint_values(np.array([JOINT_VALUE_LIMIT * 0.6]), np.array([JOINT_VALUE_LIMIT * 0.8]))
    with _rejected("out_of_range", r"joint values beyond 1e\+06 \(root sum of squares\)"):
        check_joint_values(np.array([JOINT_VALUE_LIMIT * 0.6]), np.array([JOINT_VALUE_LIMIT * 0.81]))
    with _rejected("out_of_range"):
        check_joint_values(np.array([np.nextafter(JOINT_VALUE_LIMIT, math.inf)]))
    for bad in (math.nan, math.inf, -math.inf):
        with _rejected("non_finite", "a joint value is not finite"):
            check_joint_values(np.zeros(12), np.array([0.0, bad]))
    check_joint_values()


def test_a_stamp_is_a_step_of_an_episode_or_refused():
    dt = BIONIC_DOG.physics_dt_ns
    assert stamp_step(0, 0, dt) == 0 and stamp_step(1, 0, dt) == 1_000_000_000 // dt
    assert stamp_step(0, dt, dt) == 1 and stamp_step(0, 999_999_999, 1) == 999_999_999
    last_sec, last_ns = divmod((2**32 - 1) * dt, 1_000_000_000)
    assert stamp_step(last_sec, last_ns, dt) == 2**32 - 1
    over_sec, over_ns = divmod(2**32 * dt, 1_000_000_000)
    for sec, nanosec in [(over_sec, over_ns), (-1, 0), (0, 1_000_000_000), (0, -dt)]:
        with _rejected("stamp", f"stamp {sec} s {nanosec} ns is no physics step of an episode"):
            stamp_step(sec, nanosec, dt)


def test_joint_order_matches_by_name():
    order = JointOrder(["a", "b", "c"])
    q = np.array([1.0, 2.0, 3.0])
    assert [v.tolist() for v in order.select(["a", "b", "c"], q, q * 10)] == [[1, 2, 3], [10, 20, 30]]
    assert order.select(["c", "a", "b"], q)[0].tolist() == [2.0, 3.0, 1.0]
    assert order.select(["c", "a", "b"], q * 2)[0].tolist() == [4.0, 6.0, 2.0], "the same names again"
    assert order.select(["x", "b", "a", "c"], np.array([9.0, 2.0, 1.0, 3.0]))[0].tolist() == [1.0, 2.0, 3.0]
    assert order.select(["a", "b", "c"], q)[0] is q, "the robot's own order is not copied"
    with _rejected("joint_names", r"the joint names lack \['c'\]"):
        order.select(["a", "b"], q[:2])
    with _rejected("joint_names", "joint 'a' named twice"):
        order.select(["a", "b", "c", "a"], np.zeros(4))
    with _rejected("length", "2 values for 3 joint names"):
        order.select(["a", "b", "c"], q, q[:2])
    with _rejected("length", "4 values for 3 joint names"):
        order.select(["c", "b", "a"], np.zeros(4))
    with _rejected("non_finite"):
        order.select(["b", "a", "c"], np.array([0.0, math.nan, 0.0]))
    with _rejected("out_of_range"):
        order.select(["b", "a", "c"], np.array([0.0, 2e6, 0.0]))
    got = order.select(["b", "c", "a", "z"], np.array([2.0, 3.0, 1.0, math.nan]))[0]
    assert got.tolist() == [1.0, 2.0, 3.0], "an extra joint is ignored, also when its value is not finite"
    assert order.names == ("a", "b", "c")


def _odom(**at):
    values = np.array([1.0, 2.0, 0.3, 0.0, 0.0, 0.0, 1.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])
    for i, v in at.items():
        values[int(i[1:])] = v
    return (1, 2, values)


def test_odometry_is_refused_when_it_is_no_pose_of_the_dog():
    odom = _odom()
    assert check_odometry(odom) is odom
    check_odometry(_odom(i0=POSITION_LIMIT_M, i1=-POSITION_LIMIT_M, i2=POSITION_LIMIT_M))
    check_odometry(_odom(i8=math.nan, i12=math.inf))  # the lateral, vertical and angular speeds are not read
    check_odometry(_odom(i6=0.51))
    check_odometry(_odom(i6=1.49))
    for i in range(8):
        with _rejected("non_finite", "a pose or forward speed that is not finite"):
            check_odometry(_odom(**{f"i{i}": math.nan}))
    with _rejected("not_a_rotation", "an orientation that is not a unit quaternion"):
        check_odometry(_odom(i3=2e6))  # not a position beyond the limit: qx is checked as a rotation
    for i in range(3):
        with _rejected("out_of_range", r"a position beyond 1e\+06 m"):
            check_odometry(_odom(**{f"i{i}": -np.nextafter(POSITION_LIMIT_M, math.inf)}))
    for w in (0.5, 1.5, 0.0, 2.0):
        with _rejected("not_a_rotation", "an orientation that is not a unit quaternion"):
            check_odometry(_odom(i6=w))
    check_odometry(_odom(i3=1.0, i6=0.0))


def test_vectors_pass_between_numpy_and_messages_without_copies():
    source = array.array("d", [1.0, 2.5])
    view = as_vector(source)
    source[0] = 7.0
    assert view.tolist() == [7.0, 2.5] and view.dtype == np.float64, "an array.array is viewed, not copied"
    assert as_vector([1, 2]).dtype == np.float64 and as_vector(array.array("f", [1.5])).tolist() == [1.5]
    doubles = as_doubles(np.array([1, 2, 3], dtype=np.int32))
    assert doubles.typecode == "d" and doubles.tolist() == [1.0, 2.0, 3.0]
    assert as_doubles(np.arange(6.0)[::2]).tolist() == [0.0, 2.0, 4.0], "a strided view"


def test_a_rejection_names_its_reason():
    exc = MessageRejected("length", "3 values for 12 joint names")
    assert isinstance(exc, ValueError) and exc.reason == "length" and str(exc) == "3 values for 12 joint names"


def test_rejections_are_counted_per_topic_and_reason_and_warned_of_once_a_throttle_period():
    from dog_common.messages import Rejections

    r = Rejections(throttle_s=1.0)
    short, nan = MessageRejected("length", "3 values for 12 joint names"), MessageRejected("non_finite", "a NaN")
    assert r.add("joint_states", short, 10.0) == "3 values for 12 joint names; ignored (1 rejected so far: length 1)"
    assert r.add("joint_states", nan, 10.5) is None, "within a second of the topic's last warning"
    assert r.add("imu", nan, 10.6) == "a NaN; ignored (1 rejected so far: non_finite 1)", "each topic has its own"
    assert r.add("joint_states", nan, 10.99) is None
    assert r.add("joint_states", short, 11.0) == ("3 values for 12 joint names; ignored (4 rejected so far: length 2, "
                                                   "non_finite 2, 3 since the last warning)"), "a second after the last"
    assert r.add("joint_states", nan, 11.5) is None
    assert r.add("joint_states", nan, 13.0).endswith("(6 rejected so far: length 2, non_finite 4, 2 since the last warning)")
    assert (r.total, r.topic_total("joint_states"), r.topic_total("imu"), r.topic_total("odom")) == (7, 6, 1, 0)
    assert r.by_reason("joint_states") == {"length": 2, "non_finite": 4} and r.by_reason("odom") == {}
    assert r.diagnostic_values() == {"rejected_messages": 7, "rejected/imu/non_finite": 1,
                                     "rejected/joint_states/length": 2, "rejected/joint_states/non_finite": 4}
    r.add("/dog/cmd_vel/", nan, 20.0)
    assert r.diagnostic_values()["rejected/dog/cmd_vel//non_finite"] == 1, "the leading slash only is dropped"
    r.add("/XYZ/odom", nan, 21.0)
    assert r.diagnostic_values()["rejected/XYZ/odom/non_finite"] == 1
    assert Rejections().throttle_s == 1.0
    quiet = Rejections(throttle_s=0.0)
    assert all(quiet.add("/dog/cmd_vel", nan, 5.0) is not None for _ in range(3)), "no throttle: every one is warned of"
    assert list(Rejections().diagnostic_values()) == ["rejected_messages"]
    assert Rejections(throttle_s=2.0).add("t", nan, -1e9) is not None, "the first is warned of at any clock reading"


def test_a_type_is_named_as_ros_names_it():
    from dog_common.messages import _type_name

    assert (_type_name(JointState), _type_name(Float64MultiArray), _type_name(Odometry)) == (
        "sensor_msgs/JointState", "std_msgs/Float64MultiArray", "nav_msgs/Odometry")
