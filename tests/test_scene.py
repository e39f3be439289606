"""The dog as a Foxglove scene, decoded as a viewer decodes it: shapes where the pose puts them, the URDF's frames, and
the joint states and odometry the scene is drawn from."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG
from dog_tools.scene import DogScene, joint_positions, odometry_pose

YAW_90 = tuple(np.array([0.7, 0.1, 0.0, 0.7]) / np.linalg.norm([0.7, 0.1, 0.0, 0.7]))
"""The torso turned about 90° to the left and rolled 0.2 rad."""
TORSO_M = (1.0, 2.0, 0.6)


def decoded(message):
    """A foxglove message as the protobuf a viewer receives."""
    from google.protobuf import descriptor_pb2, descriptor_pool, message_factory

    schema = message.get_schema()
    pool = descriptor_pool.DescriptorPool()
    for f in descriptor_pb2.FileDescriptorSet.FromString(bytes(schema.data)).file:
        pool.Add(f)
    return message_factory.GetMessageClass(pool.FindMessageTypeByName(schema.name)).FromString(bytes(message.encode()))


@pytest.fixture(scope="module")
def scene():
    scene = DogScene(frame_id="world")
    q = BIONIC_DOG.geometry.home_joint_positions_rad + np.linspace(-0.2, 0.2, 12)
    scene.set_state(TORSO_M, YAW_90, q)
    return scene, q


def xyz(v):
    return np.array([v.x, v.y, v.z])


def rotate(wxyz, v):
    w, x, y, z = wxyz
    u = np.array([x, y, z])
    return v + 2.0 * np.cross(u, np.cross(u, v) + w * v)


def test_joint_states_are_matched_by_name():
    names = list(reversed(BIONIC_DOG.joint_names)) + ["tail"]
    q = joint_positions(names, [*range(12, 0, -1), 99])
    assert q.tolist() == [float(v) for v in range(1, 13)] and q.dtype == np.float64, "integers become angles"
    with pytest.raises(ValueError, match=r"^3 positions for 2 joint names$"):
        joint_positions(["a", "b"], [1.0, 2.0, 3.0])
    with pytest.raises(ValueError, match=r"^joint 'fl_hip' named twice$"):
        joint_positions([*BIONIC_DOG.joint_names, "fl_hip"], np.zeros(13))
    with pytest.raises(ValueError, match=r"^joint states lack \['hr_ankle'\]$"):
        joint_positions(BIONIC_DOG.joint_names[:11], np.zeros(11))
    with pytest.raises(ValueError, match=r"^a joint angle is not finite$"):
        joint_positions(BIONIC_DOG.joint_names, [0.0] * 11 + [math.nan])
    assert joint_positions(names, [0.0] * 12 + [math.nan]).tolist() == [0.0] * 12, "an extra joint may be anything"


def odometry(x, y, z, w, qx, qy, qz):
    return SimpleNamespace(pose=SimpleNamespace(pose=SimpleNamespace(
        position=SimpleNamespace(x=x, y=y, z=z), orientation=SimpleNamespace(w=w, x=qx, y=qy, z=qz))))


def test_the_odometry_pose_is_normalised_and_checked():
    position, wxyz = odometry_pose(odometry(1, 2, 3, 0.0, 0.0, 0.0, 1.2))
    assert position == (1.0, 2.0, 3.0) and wxyz == (0.0, 0.0, 0.0, 1.0)
    assert odometry_pose(odometry(0, 0, 0, 0.51, 0, 0, 0))[1] == (1.0, 0.0, 0.0, 0.0)
    assert odometry_pose(odometry(0, 0, 0, 1.49, 0, 0, 0))[1] == (1.0, 0.0, 0.0, 0.0)
    for bad in ((0.5, 0, 0, 0), (1.5, 0, 0, 0), (0, 0, 0, 0)):
        with pytest.raises(ValueError, match=r"^the odometry orientation has norm .*, not a rotation$"):
            odometry_pose(odometry(0, 0, 0, *bad))
    for bad in ((math.nan, 0, 0, 1, 0, 0, 0), (0, 0, math.inf, 1, 0, 0, 0), (0, 0, 0, 1, 0, math.nan, 0)):
        with pytest.raises(ValueError, match=r"^the odometry pose is not finite$"):
            odometry_pose(odometry(*bad))


def test_the_dogs_shapes_are_where_the_pose_puts_them(scene):
    scene, _ = scene
    update = decoded(scene.update(1_500_000_123))
    assert [e.id for e in update.entities] == ["dog"]
    late = decoded(scene.update(1_700_000_000_999_999_999)).entities[0].timestamp
    assert (late.seconds, late.nanos) == (1_700_000_000, 999_999_999), "an epoch stamp, to the nanosecond"
    dog = update.entities[0]
    assert dog.frame_id == "world" and not dog.frame_locked
    assert (dog.timestamp.seconds, dog.timestamp.nanos) == (1, 500_000_123)
    assert len(dog.cubes) == 1 and len(dog.cylinders) == 12 and len(dog.spheres) == 4 + 2 * 12
    torso = dog.cubes[0]
    assert xyz(torso.pose.position).tolist() == pytest.approx(TORSO_M, abs=1e-12)
    o = torso.pose.orientation
    assert (o.w, o.x, o.y, o.z) == pytest.approx(YAW_90, abs=1e-12)
    assert xyz(torso.size).tolist() == pytest.approx([0.8, 0.3, 0.1])
    assert (torso.color.r, torso.color.g, torso.color.b, torso.color.a) == pytest.approx((0.8, 0.5, 0.2, 1.0))
    spheres = [(xyz(s.pose.position), s.size.x) for s in dog.spheres]
    assert all(s.size.x == s.size.y == s.size.z for s in dog.spheres)
    for c in dog.cylinders:
        d, length = c.size.x, c.size.z
        assert c.size.y == d and (c.bottom_scale, c.top_scale) == (1.0, 1.0)
        assert (round(d, 6), round(length, 6)) in {(0.06, 0.3), (0.05, 0.3), (0.04, 0.12)}
        axis = rotate((c.pose.orientation.w, c.pose.orientation.x, c.pose.orientation.y, c.pose.orientation.z),
                      np.array([0.0, 0.0, 1.0]))
        for end in (-1.0, 1.0):
            cap = xyz(c.pose.position) + end * length / 2 * axis
            assert any(np.allclose(p, cap, atol=1e-9) and size == pytest.approx(d) for p, size in spheres), \
                "an end cap at each end of a capsule"
    hip = np.array(TORSO_M) + rotate(YAW_90, np.array([0.33, 0.17, 0.0]))
    assert any(np.allclose(p, hip, atol=1e-9) and size == pytest.approx(0.06) for p, size in spheres), \
        "the front left thigh starts at its hip"
    assert sum(size == pytest.approx(0.05) for _, size in spheres) == 4 + 2 * 4, "toes (0.025 m) and the shanks' caps"


def test_the_terrain_is_the_floor_plane_as_a_thin_square(scene):
    scene, _ = scene
    update = decoded(scene.update(7, terrain=True))
    assert [e.id for e in update.entities] == ["dog", "terrain"]
    terrain = update.entities[1]
    assert terrain.frame_id == "world" and (terrain.timestamp.seconds, terrain.timestamp.nanos) == (0, 7)
    assert len(terrain.cubes) == 1 and not terrain.spheres and not terrain.cylinders
    floor = terrain.cubes[0]
    assert xyz(floor.size).tolist() == pytest.approx([50.0, 50.0, 0.002])
    assert xyz(floor.pose.position).tolist() == pytest.approx([0.0, 0.0, -0.001]), "its top face is the plane"
    assert (floor.color.r, floor.color.g, floor.color.b) == pytest.approx((0.25, 0.35, 0.55))


def test_the_urdf_frames_are_posed_from_the_joint_angles(scene):
    scene, q = scene
    links = scene.link_transforms()
    assert links[0] == ("world", "base_link", pytest.approx(TORSO_M), pytest.approx(YAW_90))
    assert links[1] == ("base_link", "torso", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    by_child = {child: (parent, t, r) for parent, child, t, r in links}
    assert len(links) == 2 + 12 + 1 + 4 and len(by_child) == len(links)
    for i, leg in enumerate(BIONIC_DOG.leg_names):
        parent, t, r = by_child[f"{leg}_thigh"]
        assert parent == "torso" and t == pytest.approx(tuple(BIONIC_DOG.geometry.hip_offsets_m[i]), abs=1e-12), \
            "in the torso's frame, whatever the torso's pose"
        assert 2 * math.atan2(math.hypot(*r[1:]), r[0]) == pytest.approx(abs(q[3 * i]), abs=1e-9)
        for child, parent_link, angle in ((f"{leg}_shank", f"{leg}_thigh", q[3 * i + 1]),
                                          (f"{leg}_foot", f"{leg}_shank", q[3 * i + 2])):
            parent, t, r = by_child[child]
            assert parent == parent_link and t == pytest.approx((0.0, 0.0, -0.3), abs=1e-12)
            assert 2 * math.atan2(math.hypot(*r[1:]), r[0]) == pytest.approx(abs(angle), abs=1e-9)
        assert by_child[f"{leg}_toe"] == (f"{leg}_foot", (0.0, 0.0, -0.12), (1.0, 0.0, 0.0, 0.0))
    assert by_child["imu_link"] == ("torso", (0.0, 0.0, 0.0), (1.0, 0.0, 0.0, 0.0))
    renamed = {child for _, child, _, _ in scene.link_transforms("base", "imu", "_tip")}
    assert {"base", "imu", "fl_tip", "hr_tip"} <= renamed and "imu_link" not in renamed


def test_frame_transforms_carry_the_links_with_the_stamp(scene):
    scene, _ = scene
    message = decoded(scene.frame_transforms(3_000_000_002))
    links = scene.link_transforms()
    assert len(message.transforms) == len(links)
    for t, (parent, child, translation, rotation) in zip(message.transforms, links):
        assert (t.parent_frame_id, t.child_frame_id) == (parent, child)
        assert (t.timestamp.seconds, t.timestamp.nanos) == (3, 2)
        assert xyz(t.translation).tolist() == pytest.approx(translation, abs=1e-12)
        assert (t.rotation.w, t.rotation.x, t.rotation.y, t.rotation.z) == pytest.approx(rotation, abs=1e-12)
    late = decoded(scene.frame_transforms(1_700_000_000_999_999_999)).transforms[0].timestamp
    assert (late.seconds, late.nanos) == (1_700_000_000, 999_999_999), "an epoch stamp, to the nanosecond"


def test_a_scene_of_the_default_model_and_a_floor_of_its_own_size(tmp_path):
    from collections import Counter

    scene = DogScene()
    kinds = Counter(p.kind for p in scene.primitives())
    assert kinds == {"cube": 1, "sphere": 28, "cylinder": 12}
    torso = next(p for p in scene.primitives() if p.kind == "cube")
    assert torso.size_m == pytest.approx((0.8, 0.3, 0.1)) and torso.position_m == pytest.approx((0.0, 0.0, 0.7))
    assert [p.kind for p in scene.primitives("terrain")] == ["cube"]
    assert decoded(scene.update(0)).entities[0].frame_id == "odom"
    xml = BIONIC_DOG.model_file.read_text().replace('name="floor" type="plane" size="0 0 0.05"',
                                                    'name="floor" type="plane" size="3 5 0.05"')
    (tmp_path / "dog.xml").write_text(xml)
    floor = DogScene(str(tmp_path / "dog.xml")).primitives("terrain")
    assert len(floor) == 1 and floor[0].size_m == (6.0, 10.0, 0.002)
