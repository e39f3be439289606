"""The URDF generated from the MJCF: same joints, limits, masses and inertias; a URDF library's forward
kinematics put the toes where MuJoCo puts them; the sim node publishes it on robot_description."""

import io
import math
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh
import yourdfpy

from dog_common.robots import BIONIC_DOG as robot
from sim_bridge.urdf import UrdfConfig, UrdfError, quat_to_rpy, robot_description, urdf_from_model

TOE_LINKS = tuple(f"{leg}_toe" for leg in robot.leg_names)


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(robot.model_file))


@pytest.fixture(scope="module")
def urdf(model):
    return yourdfpy.URDF.load(io.StringIO(urdf_from_model(model)), load_meshes=False, build_collision_scene_graph=False)


def _configurations(model, count=8, seed=0):
    """The home stance, both joint-limit corners and random poses within the limits."""
    lower, upper, home = robot.joint_limits_and_home()
    rng = np.random.default_rng(seed)
    return [home, lower, upper] + [rng.uniform(lower, upper) for _ in range(count)]


def _pose_matrix(xyz, wxyz):
    m = np.eye(4)
    rot = np.zeros(9)
    mujoco.mju_quat2Mat(rot, np.asarray(wxyz, dtype=np.float64))
    m[:3, :3], m[:3, 3] = rot.reshape(3, 3), xyz
    return m


def test_urdf_forward_kinematics_puts_the_toes_where_mujoco_does(model, urdf):
    data = mujoco.MjData(model)
    rng = np.random.default_rng(1)
    site_ids = [model.site(s).id for s in robot.foot_sites]
    worst_m = 0.0
    for q in _configurations(model):
        root_xyz = rng.uniform(-1.0, 1.0, 3)
        root_quat = rng.normal(size=4)
        root_quat /= np.linalg.norm(root_quat)
        data.qpos[:3], data.qpos[3:7], data.qpos[7:] = root_xyz, root_quat, q
        mujoco.mj_kinematics(model, data)
        urdf.update_cfg(dict(zip(robot.joint_names, q)))
        base = _pose_matrix(root_xyz, root_quat)  # base_link is the free body's frame (odometry child frame)
        for site, link in zip(site_ids, TOE_LINKS):
            toe = base @ urdf.get_transform(link, "base_link")
            worst_m = max(worst_m, float(np.linalg.norm(toe[:3, 3] - data.site_xpos[site])))
        imu = base @ urdf.get_transform("imu_link", "base_link")
        assert np.linalg.norm(imu[:3, 3] - data.site_xpos[model.site(robot.imu_site).id]) < 1e-6
    assert worst_m < 1e-3, f"toes differ by up to {worst_m * 1000:.3f} mm"
    assert worst_m < 1e-9  # the same arithmetic, so in fact exactly


def test_urdf_has_the_mjcf_joints_limits_masses_and_inertias(model, urdf):
    assert tuple(urdf.actuated_joint_names) == robot.joint_names
    lower, upper, _ = robot.joint_limits_and_home()
    for i, name in enumerate(robot.joint_names):
        joint = urdf.joint_map[name]
        assert joint.type == "revolute"
        np.testing.assert_array_equal(joint.axis, model.joint(name).axis)
        assert (joint.limit.lower, joint.limit.upper) == pytest.approx((lower[i], upper[i]), abs=1e-9)
        assert joint.limit.effort == robot.torque_limit_nm
        assert float(joint.dynamics.damping) == pytest.approx(model.dof_damping[model.joint(name).dofadr[0]])
    total_kg = 0.0
    for b in range(1, model.nbody):
        link = urdf.link_map[model.body(b).name]
        assert link.inertial.mass == pytest.approx(model.body_mass[b], rel=1e-9)
        np.testing.assert_allclose(np.diag(link.inertial.inertia), model.body_inertia[b], rtol=1e-8)
        np.testing.assert_allclose(link.inertial.origin[:3, 3], model.body_ipos[b], atol=1e-12)
        total_kg += link.inertial.mass
    assert total_kg == pytest.approx(23.2, abs=1e-9)
    torso = urdf.link_map["torso"]
    assert torso.visuals[0].geometry.box.size == pytest.approx([0.8, 0.3, 0.1])
    shank = urdf.link_map["fl_shank"].visuals[0]
    assert shank.geometry.cylinder.length == pytest.approx(robot.kinematics.shank_m)
    assert shank.origin[2, 3] == pytest.approx(-robot.kinematics.shank_m / 2)
    assert urdf.base_link == "base_link"


def test_quaternion_to_rpy_round_trips():
    rng = np.random.default_rng(2)
    for _ in range(50):
        q = rng.normal(size=4)
        q /= np.linalg.norm(q)
        r, p, y = quat_to_rpy(q)
        expected = np.zeros(9)
        mujoco.mju_quat2Mat(expected, q)
        urdf_matrix = trimesh.transformations.euler_matrix(r, p, y, "sxyz")[:3, :3]  # URDF: fixed axes x, y, z
        np.testing.assert_allclose(urdf_matrix, expected.reshape(3, 3), atol=1e-12)


def test_unsupported_joints_are_refused(tmp_path):
    xml = robot.model_file.read_text().replace('<joint name="fl_knee" class="knee"/>',
                                                  '<joint name="fl_knee" class="knee" type="slide"/>')
    path = tmp_path / "slide.xml"
    path.write_text(xml)
    with pytest.raises(UrdfError, match="fl_shank"):
        robot_description(model_file=str(path))


def test_dog_urdf_writes_the_file_and_refuses_a_missing_model(tmp_path, capsys):
    from sim_bridge.urdf import main

    out = tmp_path / "dog.urdf"
    assert main(["-o", str(out), "--imu-link", "imu"]) == 0
    assert out.read_text() == robot_description(UrdfConfig(imu_link="imu"))
    assert capsys.readouterr().err == f"dog-urdf: wrote {out}\n"
    assert main([]) == 0
    assert capsys.readouterr().out == robot_description(), "standard output by default"
    assert main(["--model", str(tmp_path / "none.xml")]) == 2
    err = capsys.readouterr().err
    assert "dog-urdf:" in err and "none.xml" in err


def test_dog_urdf_help(capsys):
    from sim_bridge.urdf import main

    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: dog-urdf [-h] [-o OUTPUT] [--model MODEL]")
    assert "Write the dog's URDF, generated from its MJCF model. options:" in text
    assert "-o OUTPUT, --output OUTPUT URDF file to write ('-' = standard output) --model MODEL MJCF file (default: the " \
           "robot's model) --robot ROBOT" in text


@pytest.mark.starts_nodes
def test_sim_node_latches_the_robot_description():
    from rclpy.node import Node
    from std_msgs.msg import String

    from dog_common.ros_common import DESCRIPTION_QOS
    from test_ros_harness import InProcessDog

    with InProcessDog(nodes=("sim",), probe=False) as dog:
        dog.spin(0.3)
        late = Node("late_listener", namespace=dog.namespace, context=dog.context)  # joins after the publication
        got = []
        late.create_subscription(String, "robot_description", lambda m: got.append(m.data), DESCRIPTION_QOS)
        dog.spinner.add_node(late)
        try:
            assert dog.spin_until(lambda: got, 10.0), "no robot_description for a late subscriber"
        finally:
            late.destroy_node()
    assert got[0] == robot_description() and len(got) == 1


TINY = Path(__file__).parent / "data" / "urdf_tiny.xml"
"""tests/data/urdf_tiny.urdf was checked by hand against it (a site that is neither the IMU nor a toe gets no link; a
float32 colour is written to 4 digits): masses (the plate's from its box at 1000 kg/m³),
inertias, box sizes doubled from MuJoCo's half sizes, capsules as their cylinder part, the plane left out (its colour
still counted), colours shared by value, the hinge range in radians from the MJCF's degrees, ±π for an unlimited
hinge, the effort limit as the sum of |ctrlrange| × |gear| of the joint's two motors (3 × 2 + 2 × 1.5 = 9 N·m), a
quarter turn about z as rpy 0 0 π/2, the free body and a static world body hanging from base_link."""


def _tiny_robot():
    from types import SimpleNamespace

    return SimpleNamespace(legs=[SimpleNamespace(foot_site="toe", name="fl")], imu_site="imu")


def test_each_part_of_a_model_in_the_urdf():
    model = mujoco.MjModel.from_xml_path(str(TINY))
    text = urdf_from_model(model, UrdfConfig(joint_velocity_limit_radps=12.5), _tiny_robot())
    assert text == (TINY.parent / "urdf_tiny.urdf").read_text()
    named = urdf_from_model(model, UrdfConfig(base_link="base", imu_link="imu_frame", toe_suffix="_foot"), _tiny_robot())
    assert '<joint name="base_to_torso" type="fixed">' in named and '<link name="imu_frame" />' in named
    assert '<link name="fl_foot" />' in named and '<joint name="fl_foot_joint" type="fixed">' in named
    assert 'velocity="30"' in named, "the default velocity limit"
    unnamed = mujoco.MjModel.from_xml_string(TINY.read_text().replace('<mujoco model="tiny">', '<mujoco model="">'))
    assert '<robot name="robot">' in urdf_from_model(unnamed, UrdfConfig(), _tiny_robot())
    assert yourdfpy.URDF.load(io.StringIO(text), load_meshes=False, build_collision_scene_graph=False).robot.name == "tiny"


@pytest.mark.parametrize("change, message", [
    (('<geom type="plane" size="1 1 0.1" rgba="0 0 1 1"/>', '<joint name="spin" type="hinge"/>'),
     "body 'plate' on the world must be free or fixed"),
    (('<joint name="knee" type="hinge" axis="1 0 0" limited="false"/>',
      '<joint name="knee" type="hinge" axis="1 0 0" limited="false"/><joint name="knee2" type="hinge"/>'),
     "body 'shin': only one hinge joint per body maps to a URDF joint"),
    (('<joint name="knee" type="hinge" axis="1 0 0" limited="false"/>', '<joint name="knee" type="ball"/>'),
     "body 'shin': only one hinge joint per body maps to a URDF joint"),
    (('<joint name="knee" type="hinge" axis="1 0 0" limited="false"/>',
      '<joint name="knee" type="hinge" axis="1 0 0" limited="false" pos="0 0 0.01"/>'),
     "joint 'knee': the joint must sit at its body's origin"),
])
def test_a_model_the_urdf_cannot_carry_is_refused_with_the_reason(change, message):
    model = mujoco.MjModel.from_xml_string(TINY.read_text().replace(*change))
    with pytest.raises(UrdfError) as refused:
        urdf_from_model(model, UrdfConfig(), _tiny_robot())
    assert str(refused.value) == message


def test_a_quarter_turn_in_pitch_is_read_despite_rounding():
    half = math.sqrt(0.5)
    assert 2 * half * half > 1.0, "the sine of the pitch rounds past 1"
    assert quat_to_rpy((half, 0.0, half, 0.0))[1] == pytest.approx(math.pi / 2)
    assert quat_to_rpy((half, 0.0, -half, 0.0))[1] == pytest.approx(-math.pi / 2)
