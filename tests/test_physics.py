"""DogPhysics: standing, effort validation, clamping, divergence, determinism."""

import mujoco
import numpy as np
import pytest

from joint_executor.pd import PDController, PDGains
from dog_common.robots import BIONIC_DOG as robot
from sim_bridge.physics import DogPhysics, InvalidEfforts, PhysicsConfig, SimulationDiverged
from dog_common.attitude import quat_to_rpy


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
    assert physics.applied_efforts_nm[0] == robot.torque_limit_nm
    assert physics.applied_efforts_nm[1] == -robot.torque_limit_nm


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


def _quat(roll, pitch, yaw):
    cr, sr, cp, sp, cy, sy = (f(a / 2) for a in (roll, pitch, yaw) for f in (np.cos, np.sin))
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


@pytest.mark.parametrize("rpy", [(0.3, -0.2, 1.1), (-0.5, 0.4, -2.0), (1.2, 0.7, 2.9), (0.0, 0.0, 0.0)])
def test_quat_to_rpy_recovers_every_angle(rpy):
    assert quat_to_rpy(*_quat(*rpy)) == pytest.approx(rpy, abs=1e-12)
    # The same rotation as MuJoCo composes it: world → torso, yaw then pitch then roll about the body axes.
    q = np.zeros(4)
    mujoco.mju_euler2Quat(q, np.array(rpy[::-1]), "zyx")  # lower case: intrinsic (moving) axes
    assert quat_to_rpy(*q) == pytest.approx(rpy, abs=1e-12)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_quat_to_rpy_at_pitch_ninety_degrees(sign):
    half = np.sqrt(0.5)
    assert 2.0 * half * half > 1.0  # 2(wy − zx) rounds to just above 1: asin must get it clamped
    _, pitch, _ = quat_to_rpy(half, 0.0, sign * half, 0.0)
    assert pitch == sign * np.pi / 2


def test_reset_noise_is_the_seeded_draw_within_the_joint_ranges():
    physics = DogPhysics(PhysicsConfig(reset_joint_noise_rad=0.05, reset_height_noise_m=0.01))
    physics.set_efforts(np.full(12, 3.0))
    physics.reset(7)
    rng = np.random.default_rng(7)
    joints = np.clip(physics.home_joint_positions_rad + rng.uniform(-1.0, 1.0, 12) * 0.05,
                     physics.joint_lower_rad, physics.joint_upper_rad)
    height = 0.70 + rng.uniform(-1.0, 1.0) * 0.01
    assert np.array_equal(physics.joint_positions_rad, joints)
    assert physics.torso_height_m == height
    assert np.array_equal(physics.torso_position_m[:2], [0.0, 0.0]) and np.array_equal(physics.torso_quat_wxyz, [1, 0, 0, 0])
    assert np.array_equal(physics.applied_efforts_nm, np.zeros(12)), "reset applies no effort"
    # Height noise alone draws only the height.
    only_height = DogPhysics(PhysicsConfig(reset_height_noise_m=0.01))
    only_height.reset(7)
    assert only_height.torso_height_m == 0.70 + np.random.default_rng(7).uniform(-1.0, 1.0) * 0.01
    assert np.array_equal(only_height.joint_positions_rad, only_height.home_joint_positions_rad)
    # Noise larger than the ranges is clamped at both ends.
    wild = DogPhysics(PhysicsConfig(reset_joint_noise_rad=5.0))
    wild.reset(1)
    q = wild.joint_positions_rad
    assert np.any(q == wild.joint_lower_rad) and np.any(q == wild.joint_upper_rad)
    assert np.all(q >= wild.joint_lower_rad) and np.all(q <= wild.joint_upper_rad)


def test_effort_errors_name_the_joints_and_the_shape():
    physics = DogPhysics()
    with pytest.raises(InvalidEfforts, match=r"^expected 12 efforts, got shape \(11,\)$") as info:
        physics.validate_efforts(np.zeros(11))
    assert info.value.reason == "length", "the reason the sim node counts the rejection under"
    efforts = np.zeros(12)
    efforts[[0, 11]] = [np.nan, -np.inf]
    with pytest.raises(InvalidEfforts, match=r"^non-finite efforts for fl_hip, hr_ankle$") as info:
        physics.validate_efforts(efforts)
    assert info.value.reason == "non_finite"
    checked = physics.validate_efforts(list(range(12)))
    assert checked.dtype == np.float64 and np.array_equal(checked, np.arange(12.0))
    with pytest.raises(ValueError, match=r"^reset_joint_noise_rad must be a finite number >= 0, got -1.0$"):
        PhysicsConfig(reset_joint_noise_rad=-1.0)


@pytest.mark.parametrize("warnings", [("BADQPOS",), ("BADQVEL",), ("BADQACC",), ("BADQPOS", "BADQVEL"),
                                      ("BADQVEL", "BADQACC"), ("BADQPOS", "BADQACC")])
def test_any_bad_state_warning_in_a_step_is_a_divergence(warnings):
    physics = DogPhysics()
    physics.step()
    for name in warnings:  # as if MuJoCo had counted these warnings (and reset its state) during the step
        physics.data.warning[int(getattr(mujoco.mjtWarning, f"mjWARN_{name}"))].number += 1
    with pytest.raises(SimulationDiverged, match=r"\(bad qpos: \d+, bad qvel: \d+, bad qacc: \d+\); MuJoCo reset its state$"):
        physics.step()
    with pytest.raises(SimulationDiverged, match=r"^the simulation diverged earlier; call reset\(\) first$"):
        physics.step(np.zeros(12))
    physics.reset()
    physics.step()
    assert not physics.diverged


def test_a_model_whose_actuators_are_out_of_order_is_refused(tmp_path):
    text = robot.model_file.read_text()
    swapped = text.replace('<motor name="fl_hip" joint="fl_hip"/>\n    <motor name="fl_knee" joint="fl_knee"/>',
                           '<motor name="fl_knee" joint="fl_knee"/>\n    <motor name="fl_hip" joint="fl_hip"/>')
    assert swapped != text
    path = tmp_path / "swapped.xml"
    path.write_text(swapped)
    with pytest.raises(ValueError, match=r"^model actuators \('fl_knee', 'fl_hip', .*\) do not follow the joint order of bionic_dog \(.*\)$"):
        DogPhysics(model_file=str(path))


def test_drive_damping_safe_state_and_reset():
    physics = DogPhysics()
    base = physics.joint_damping_nms_per_rad.copy()
    assert np.allclose(base, 0.5)  # the model's joint damping
    physics.set_efforts(np.full(12, 4.0))
    physics.set_drive_damping(0.0)
    assert np.array_equal(physics.applied_efforts_nm, np.full(12, 4.0)), "0 restores the drives, efforts stay"
    physics.set_drive_damping(0.5)
    assert np.array_equal(physics.model.dof_damping[6:], base + 0.5)
    assert np.array_equal(physics.applied_efforts_nm, np.zeros(12)), "the safe state applies no effort"
    physics.set_drive_damping(20.0)
    assert np.array_equal(physics.model.dof_damping[6:], base + 20.0) and np.array_equal(physics.model.dof_damping[:6], np.zeros(6))
    physics.reset()
    assert np.array_equal(physics.model.dof_damping[6:], base), "reset restores the drives"


def test_check_state_catches_a_bad_state_from_steps_taken_elsewhere():
    physics = DogPhysics()
    physics.check_state()
    mujoco.mj_step(physics.model, physics.data)
    physics.check_state()  # a good step elsewhere is no divergence
    physics.data.warning[int(mujoco.mjtWarning.mjWARN_BADQACC)].number += 1
    with pytest.raises(SimulationDiverged, match=r"bad qacc: 1\); MuJoCo reset its state$"):
        physics.check_state()
    assert physics.diverged
    with pytest.raises(SimulationDiverged, match=r"^the simulation diverged earlier; call reset\(\) first$"):
        physics.check_state()
    physics.reset()
    physics.check_state()
    assert not physics.diverged
