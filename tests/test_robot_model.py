"""The MJCF model: units, joints, actuators, home keyframe, sensors, and the leg kinematics."""

import math

import mujoco
import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG as robot
from sim_bridge.physics import DogPhysics


@pytest.fixture(scope="module")
def model():
    return mujoco.MjModel.from_xml_path(str(robot.model_file))


def test_model_ships_as_package_data():
    assert robot.model_file.is_file()
    assert robot.model_file.parents[2].name == "dog_common" and robot.model_file.parent.name == "bionic_dog"


def test_joint_ranges_are_radians(model):
    hip = model.joint("fl_hip")
    assert np.allclose(hip.range, [-1.5, 1.5])
    assert model.jnt_limited[hip.id]


def test_twelve_torque_actuators_in_joint_order(model):
    assert model.nu == 12
    names = tuple(model.actuator(i).name for i in range(model.nu))
    assert names == robot.joint_names
    for i in range(model.nu):
        assert model.actuator_trntype[i] == mujoco.mjtTrn.mjTRN_JOINT
        assert model.joint(model.actuator_trnid[i, 0]).name == robot.joint_names[i]
        assert model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED
        assert model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE
        assert model.actuator_gainprm[i, 0] == 1.0
        assert np.allclose(model.actuator_ctrlrange[i], [-robot.torque_limit_nm, robot.torque_limit_nm])


def test_mass_and_geometry(model):
    """docs/walking_core.md: a 23.2 kg dog, torso box 0.8 x 0.3 x 0.1 m (15 kg), hips at (±0.33, ±0.17) m, thigh 0.30 m 1.2 kg,
    shank 0.30 m 0.6 kg, foot segment 0.12 m 0.2 kg, 0.025 m toe sphere; timestep 2 ms, implicitfast."""
    assert model.body_subtreemass[model.body("torso").id] == pytest.approx(23.2, abs=1e-9)
    assert model.body_mass.sum() == pytest.approx(23.2, abs=1e-9)
    assert model.body("torso").mass[0] == pytest.approx(15.0)
    assert np.allclose(model.geom("torso").size, [0.4, 0.15, 0.05])  # half-sizes of the 0.8 x 0.3 x 0.1 m box
    assert model.body("torso").pos[2] == pytest.approx(robot.geometry.home_torso_height_m) == pytest.approx(0.70)
    for i, leg in enumerate(robot.leg_names):
        assert np.allclose(model.body(f"{leg}_thigh").pos, robot.geometry.hip_offsets_m[i])
        assert np.allclose(np.abs(robot.geometry.hip_offsets_m[i]), [0.33, 0.17, 0.0])
        assert model.body(f"{leg}_thigh").mass[0] == pytest.approx(1.2)
        assert model.body(f"{leg}_shank").mass[0] == pytest.approx(0.6)
        assert model.body(f"{leg}_foot").mass[0] == pytest.approx(0.2 + 0.05)  # foot segment + toe sphere
        assert np.allclose(model.body(f"{leg}_shank").pos, [0.0, 0.0, -robot.kinematics.thigh_m])
        assert np.allclose(model.body(f"{leg}_foot").pos, [0.0, 0.0, -robot.kinematics.shank_m])
        assert np.allclose(model.site(f"{leg}_foot").pos, [0.0, 0.0, -robot.kinematics.foot_m])
        assert model.geom(f"{leg}_toe").size[0] == pytest.approx(robot.geometry.foot_radius_m)
    assert len({tuple(np.sign(o[:2])) for o in robot.geometry.hip_offsets_m}) == 4  # one hip in each quadrant
    assert (robot.kinematics.thigh_m, robot.kinematics.shank_m, robot.kinematics.foot_m, robot.geometry.foot_radius_m) == (0.30, 0.30, 0.12, 0.025)
    assert model.opt.timestep == robot.physics_dt_s == 0.002
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST


def test_joint_classes_and_home_pose(model):
    ranges = {"hip": (-1.5, 1.5), "knee": (-0.2, 2.5), "ankle": (-1.8, 1.2)}
    for name in robot.joint_names:
        joint = model.joint(name)
        assert np.allclose(joint.range, ranges[name.split("_")[1]]), name
        assert np.allclose(model.jnt_axis[joint.id], [0.0, 1.0, 0.0]), f"{name} turns about +y"
    home = model.keyframe(robot.home_keyframe).qpos
    assert np.allclose(home[:7], [0.0, 0.0, 0.70, 1.0, 0.0, 0.0, 0.0])
    assert np.allclose(home[7:].reshape(4, 3)[:, 1], 0.78, atol=0.005)  # knee bent 0.78 rad
    assert robot.torque_limit_nm == 80.0


def test_imu_sensors(model):
    for name in ("imu_orientation", "imu_gyro", "imu_accel"):
        assert model.sensor(name).dim[0] in (3, 4)


def test_home_keyframe_is_the_ik_stand(model):
    key = model.keyframe(robot.home_keyframe)
    assert key.qpos[2] == pytest.approx(robot.geometry.home_torso_height_m)
    expected = robot.kinematics.ik_planar(0.0, -(robot.geometry.home_torso_height_m - robot.geometry.foot_radius_m))
    for leg in range(4):
        assert np.allclose(key.qpos[7 + 3 * leg: 10 + 3 * leg], expected, atol=1e-3)


def test_home_toes_touch_the_floor():
    physics = DogPhysics()
    assert np.allclose(physics.foot_positions_world_m[:, 2], robot.geometry.foot_radius_m, atol=2e-3)


@pytest.mark.parametrize("x,z", [(0.0, -0.675), (0.15, -0.675), (-0.15, -0.6), (0.1, -0.55)])
def test_leg_ik_fk_round_trip(x, z):
    angles = robot.kinematics.ik_planar(x, z)
    assert robot.kinematics.fk_planar(*angles) == pytest.approx((x, z), abs=1e-9)
    assert sum(angles) == pytest.approx(0.0, abs=1e-12)


def test_leg_ik_matches_simulated_foot():
    physics = DogPhysics()
    angles = robot.kinematics.ik_planar(0.12, -0.62)
    physics.data.qpos[7:10] = angles
    mujoco.mj_forward(physics.model, physics.data)
    foot = physics.foot_positions_world_m[0] - physics.hip_positions_world_m[0]
    assert foot[0] == pytest.approx(0.12, abs=1e-9)
    assert foot[2] == pytest.approx(-0.62, abs=1e-9)


def test_leg_ik_out_of_reach_is_clamped():
    angles = robot.kinematics.ik_planar(0.0, -2.0)
    assert all(math.isfinite(a) for a in angles)


def test_joint_limits_and_home_match_the_physics():
    lower, upper, home = robot.joint_limits_and_home()
    physics = DogPhysics()
    assert np.array_equal(lower, physics.joint_lower_rad) and np.array_equal(upper, physics.joint_upper_rad)
    assert np.array_equal(home, physics.home_joint_positions_rad)
