"""DogPhysics: standing, effort validation, clamping, divergence, determinism."""

import mujoco
import numpy as np
import pytest

from joint_executor.pd import PDController, PDGains
from sim_bridge import robot
from sim_bridge.physics import DogPhysics, InvalidEfforts, PhysicsConfig, SimulationDiverged, quat_to_rpy


def hold_home(physics, seconds):
    pd = PDController(PDGains(), physics.joint_lower_rad, physics.joint_upper_rad)
    heights = []
    for _ in range(int(round(seconds / physics.dt_s))):
        physics.step(pd.compute(physics.home_joint_positions_rad, physics.joint_positions_rad, physics.joint_velocities_radps))
        heights.append(physics.torso_height_m)
    return np.array(heights)


def test_stands_ten_seconds_under_pd_hold():
    physics = DogPhysics()
    heights = hold_home(physics, 10.0)
    assert physics.time_s == pytest.approx(10.0)
    assert np.all(np.abs(heights - 0.70) <= 0.03)
    roll, pitch, _ = physics.rpy_rad
    assert abs(roll) < 0.02 and abs(pitch) < 0.02
    assert physics.foot_contacts.all()


def test_zero_effort_collapses():
    physics = DogPhysics()
    for _ in range(1500):
        physics.step(np.zeros(12))
    assert physics.torso_height_m < 0.5


@pytest.mark.parametrize("bad", [np.full(12, np.nan), np.r_[np.zeros(11), np.inf], np.zeros(11), np.zeros(13), np.zeros((2, 6))])
def test_bad_efforts_rejected_and_previous_kept(bad):
    physics = DogPhysics()
    good = np.linspace(-5.0, 5.0, 12)
    physics.set_efforts(good)
    with pytest.raises(InvalidEfforts):
        physics.step(bad)
    assert np.array_equal(physics.applied_efforts_nm, good)
    physics.step()
    assert np.array_equal(physics.applied_efforts_nm, good)


def test_nan_message_names_the_joint():
    physics = DogPhysics()
    efforts = np.zeros(12)
    efforts[4] = np.nan
    with pytest.raises(InvalidEfforts, match="fl_knee|fr_knee"):
        physics.set_efforts(efforts)


def test_efforts_clamped_to_torque_limit():
    physics = DogPhysics()
    physics.set_efforts(np.r_[1e6, -1e6, np.zeros(10)])
    assert physics.applied_efforts_nm[0] == robot.TORQUE_LIMIT_NM
    assert physics.applied_efforts_nm[1] == -robot.TORQUE_LIMIT_NM


def test_divergence_is_reported_not_silently_reset():
    physics = DogPhysics()
    for _ in range(10):
        physics.step()
    physics.data.qvel[6] = 1e12
    with pytest.raises(SimulationDiverged, match="diverged"):
        physics.step()
    assert physics.diverged
    with pytest.raises(SimulationDiverged):
        physics.step()
    physics.reset()
    physics.step()
    assert not physics.diverged


def test_same_seed_same_trajectory():
    def run(seed):
        physics = DogPhysics(PhysicsConfig(reset_joint_noise_rad=0.05, reset_height_noise_m=0.01))
        physics.reset(seed)
        start = physics.joint_positions_rad
        hold_home(physics, 0.5)
        return start, physics.torso_position_m, physics.joint_positions_rad

    a, b, c = run(7), run(7), run(8)
    for x, y in zip(a, b):
        assert np.array_equal(x, y)
    assert not np.array_equal(a[0], c[0])


def test_read_outs_are_consistent():
    physics = DogPhysics()
    hold_home(physics, 0.2)
    w, x, y, z = physics.imu_orientation_wxyz
    assert quat_to_rpy(w, x, y, z) == pytest.approx(physics.rpy_rad, abs=1e-12)
    mujoco.mj_forward(physics.model, physics.data)
    assert np.allclose(physics.imu_sensor_orientation_wxyz, physics.imu_orientation_wxyz, atol=1e-9)
    assert np.allclose(physics.imu_angular_velocity_radps, physics.angular_velocity_body_radps, atol=1e-9)
    assert physics.imu_linear_acceleration_mps2[2] == pytest.approx(9.81, abs=0.5)
    assert physics.joint_positions_rad.shape == (12,) and physics.foot_positions_world_m.shape == (4, 3)


def test_rpy_convention():
    physics = DogPhysics()
    physics.data.qpos[3:7] = [np.cos(0.1), np.sin(0.1), 0.0, 0.0]  # 0.2 rad about x
    mujoco.mj_forward(physics.model, physics.data)
    roll, pitch, yaw = physics.rpy_rad
    assert roll == pytest.approx(0.2) and pitch == pytest.approx(0.0, abs=1e-12)


def test_bad_config_rejected():
    with pytest.raises(ValueError):
        PhysicsConfig(reset_joint_noise_rad=-1.0)
    with pytest.raises(ValueError):
        PhysicsConfig(reset_height_noise_m=float("nan"))
