"""Unitree Go1 and Go2 beside the paper's dog: each MJCF matches its spec, stands under the spec's PD, its leg
kinematics agree with MuJoCo, its URDF puts the feet where MuJoCo does, its mass and links are the published ones."""

from __future__ import annotations

import io

import mujoco
import numpy as np
import pytest

from dog_common.robots import DEFAULT_ROBOT, ROBOTS, get_robot

UNITREE = ("go1", "go2")

PUBLISHED = {
    # Unitree's own totals (about 12 kg and 15 kg with battery); the models sum Menagerie's link masses (12.743 kg,
    # 15.206 kg), hence the Go1's looser bound.
    "go1": {"mass_kg": 12.0, "mass_rel": 0.07, "hip_m": (0.1881, 0.04675), "thigh_offset_m": 0.08,
            "torques_nm": (23.7, 23.7, 35.55), "menagerie_mass_kg": 12.743448, "foot_radius_m": 0.023},
    "go2": {"mass_kg": 15.0, "mass_rel": 0.03, "hip_m": (0.1934, 0.0465), "thigh_offset_m": 0.0955,
            "torques_nm": (23.7, 23.7, 45.43), "menagerie_mass_kg": 15.206408, "foot_radius_m": 0.022},
}
"""Figures of MuJoCo Menagerie's unitree_go1/go1.xml and unitree_go2/go2.xml (Unitree's URDFs) and Unitree's totals."""


def _model(spec):
    return mujoco.MjModel.from_xml_path(str(spec.model_file))


def test_the_registry_holds_both_beside_the_default():
    assert DEFAULT_ROBOT == "bionic_dog" and tuple(ROBOTS) == ("bionic_dog", "go1", "go2")
    for name in UNITREE:
        spec = get_robot(name)
        assert spec.name == name and spec.leg_layout == "roll_pitch_pitch" and spec.paper_joint_names == ()
        assert spec.model_file.parent.name == name and spec.model_file.name == f"{name}.xml"


@pytest.mark.parametrize("name", UNITREE)
def test_the_model_is_laid_out_as_its_spec_names_it(name):
    spec, figures = get_robot(name), PUBLISHED[name]
    model = _model(spec)
    assert spec.leg_names == ("FL", "FR", "RL", "RR") and spec.leg_is_left == (True, False, True, False)
    assert spec.joint_names[:3] == ("FL_hip_joint", "FL_thigh_joint", "FL_calf_joint")
    assert tuple(model.joint(i).name for i in range(1, model.njnt)) == spec.joint_names
    assert tuple(model.actuator(i).name for i in range(model.nu)) == spec.joint_names
    for i, joint in enumerate(spec.joint_names):
        assert model.joint(model.actuator_trnid[i, 0]).name == joint
        assert model.actuator_gaintype[i] == mujoco.mjtGain.mjGAIN_FIXED and model.actuator_gainprm[i, 0] == 1.0
        assert model.actuator_biastype[i] == mujoco.mjtBias.mjBIAS_NONE, "a torque motor, not a servo"
        axis = [1.0, 0.0, 0.0] if i % 3 == 0 else [0.0, 1.0, 0.0]
        assert np.array_equal(model.jnt_axis[model.joint(joint).id], axis)
    assert np.array_equal(model.actuator_ctrlrange[:, 1], np.tile(figures["torques_nm"], 4))
    assert np.array_equal(model.actuator_ctrlrange[:, 0], -np.tile(figures["torques_nm"], 4))
    assert np.array_equal(spec.torque_limits_nm, model.actuator_ctrlrange[:, 1])
    # Radians: the calf's range lies below -0.8 (degrees would give about -0.015 rad).
    assert np.all(model.jnt_range[[model.joint(f"{leg}_calf_joint").id for leg in spec.leg_names], 1] < -0.8)
    sensors = {model.sensor(i).name: model.sensor(i) for i in range(model.nsensor)}
    imu = model.site(spec.imu_site).id
    kinds = {"imu_orientation": mujoco.mjtSensor.mjSENS_FRAMEQUAT, "imu_gyro": mujoco.mjtSensor.mjSENS_GYRO,
             "imu_accel": mujoco.mjtSensor.mjSENS_ACCELEROMETER,
             "imu_local_linvel": mujoco.mjtSensor.mjSENS_VELOCIMETER}
    assert set(sensors) == set(kinds)
    for sensor, kind in kinds.items():
        assert sensors[sensor].type[0] == kind and sensors[sensor].objid[0] == imu
    assert np.array_equal(model.site_quat[imu], [1, 0, 0, 0]), "IMU axes are the torso's"
    assert model.site_bodyid[imu] == model.body(spec.torso_body).id == 1
    assert model.camera("track").mode[0] == mujoco.mjtCamLight.mjCAMLIGHT_TRACKCOM
    assert model.opt.timestep == spec.physics_dt_s == 0.004
    assert model.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert spec.decision_period_s == 0.02
    for leg in spec.legs:
        foot = model.geom(leg.foot_geom)
        assert foot.type[0] == mujoco.mjtGeom.mjGEOM_SPHERE and foot.size[0] == figures["foot_radius_m"]
        assert np.array_equal(foot.pos, model.site(leg.foot_site).pos)
        assert model.geom_bodyid[foot.id] == model.jnt_bodyid[model.joint(leg.joints[2]).id]
    assert model.nmesh == 0, "primitive shapes only"


@pytest.mark.parametrize("name", UNITREE)
def test_mass_and_links_are_the_published_figures(name):
    spec, figures = get_robot(name), PUBLISHED[name]
    model = _model(spec)
    total_kg = float(model.body_mass.sum())
    assert total_kg == pytest.approx(figures["menagerie_mass_kg"], abs=1e-6)
    assert total_kg == pytest.approx(figures["mass_kg"], rel=figures["mass_rel"])
    g, kin = spec.geometry, spec.kinematics
    forward, lateral = figures["hip_m"]
    for i, leg in enumerate(spec.legs):
        sign_x, sign_y = (1 if leg.front else -1), (1 if leg.left else -1)
        assert np.array_equal(g.hip_offsets_m[i], [sign_x * forward, sign_y * lateral, 0.0])
        assert np.array_equal(g.link_offsets_m[i, 0], [0.0, sign_y * figures["thigh_offset_m"], 0.0])
    assert (kin.thigh_m, kin.shank_m) == (0.213, 0.213)
    assert g.foot_radius_m == figures["foot_radius_m"] and spec.stance_height_m == pytest.approx(0.265)


@pytest.mark.parametrize("name", UNITREE)
def test_the_home_pose_stands_still_for_two_seconds_under_the_specs_pd(name):
    from joint_executor.pd import PDController, PDGains
    from sim_bridge.physics import DogPhysics

    spec = get_robot(name)
    physics = DogPhysics(robot=spec)
    pd = PDController(PDGains(spec.pd_kp_nm_per_rad, spec.pd_kd_nms_per_rad, spec.torque_limit_nm),
                      physics.joint_lower_rad, physics.joint_upper_rad)
    home = physics.home_joint_positions_rad.copy()
    start_xy_m, steps = physics.torso_position_m[:2], round(2.0 / physics.dt_s)
    heights_m, speeds_radps = [], []
    for k in range(steps):
        pd.compute(home, physics.joint_positions_view, physics.joint_velocities_view, out=physics.ctrl_view)
        physics.step()
        if k >= steps // 2:
            heights_m.append(physics.torso_height_m)
            speeds_radps.append(np.abs(physics.joint_velocities_view).max())
    assert physics.foot_contacts.all()
    assert max(abs(a) for a in physics.rpy_rad) < 0.01
    assert 0.0 < physics.geometry.home_torso_height_m - physics.torso_height_m < 0.015
    assert np.linalg.norm(physics.torso_position_m[:2] - start_xy_m) < 0.02
    assert np.abs(physics.joint_positions_rad - home).max() < 0.08
    assert np.ptp(heights_m) < 1e-3 and max(speeds_radps) < 0.01, "still over the second second"
    assert np.allclose(physics.foot_positions_world_m[:, 2], spec.geometry.foot_radius_m, atol=2e-3)


def _random_angles(spec, rng):
    """Joint angles of one leg within its limits, abduction within ±0.5 rad and the thigh within -0.5…1.5 rad."""
    lower, upper, _ = spec.joint_limits_and_home()
    return np.array([rng.uniform(max(lower[0], -0.5), min(upper[0], 0.5)),
                     rng.uniform(max(lower[1], -0.5), min(upper[1], 1.5)), rng.uniform(lower[2], upper[2])])


@pytest.mark.parametrize("name", UNITREE)
def test_leg_kinematics_round_trip_and_agree_with_mujoco(name):
    spec = get_robot(name)
    kin, g = spec.kinematics, spec.geometry
    model = _model(spec)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(7)
    sites = [model.site(s).id for s in spec.foot_sites]
    worst_m, round_trips = 0.0, 0
    for _ in range(50):
        target = (rng.uniform(-0.15, 0.15), rng.uniform(-0.1, 0.1), rng.uniform(-0.38, -0.15))
        leg = int(rng.integers(len(spec.legs)))
        assert np.allclose(kin.fk(leg, *kin.ik(leg, *target)), target, atol=1e-6), (leg, target)
        q = np.concatenate([_random_angles(spec, rng) for _ in spec.legs])
        data.qpos[:3] = rng.uniform(-1.0, 1.0, 3)
        quat = rng.normal(size=4)
        data.qpos[3:7] = quat / np.linalg.norm(quat)
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        rot = data.xmat[1].reshape(3, 3)
        for leg in range(len(spec.legs)):
            angles = q[3 * leg:3 * leg + 3]
            foot = np.array(kin.fk(leg, *angles))
            if foot[2] < -0.1:  # the IK's branch: the foot below the hip (at hip height the abduction is ambiguous)
                assert np.allclose(kin.ik(leg, *foot), angles, atol=1e-6), (leg, angles)
                round_trips += 1
            # The leg frame's origin: the hip joint, moved sideways to the thigh joint at zero abduction.
            in_torso = rot.T @ (data.site_xpos[sites[leg]] - data.xpos[1])
            expected = g.hip_offsets_m[leg] + [0.0, g.link_offsets_m[leg, 0, 1], 0.0] + foot
            worst_m = max(worst_m, float(np.linalg.norm(in_torso - expected)))
    assert worst_m < 1e-3, f"feet differ from MuJoCo's by up to {worst_m * 1000:.3f} mm"
    assert round_trips > 100
    # The home keyframe is the stance's IK: feet under the thigh joints, the stance height down.
    _, _, home = spec.joint_limits_and_home()
    for leg in range(len(spec.legs)):
        assert np.allclose(kin.fk(leg, *home[3 * leg:3 * leg + 3]), (0.0, 0.0, -spec.stance_height_m), atol=1e-5)


@pytest.mark.parametrize("name", UNITREE)
def test_the_urdf_puts_the_feet_where_mujoco_does(name, tmp_path):
    import yourdfpy

    from sim_bridge.urdf import main

    spec = get_robot(name)
    out = tmp_path / f"{name}.urdf"
    assert main(["--robot", name, "-o", str(out)]) == 0
    urdf = yourdfpy.URDF.load(io.StringIO(out.read_text()), load_meshes=False, build_collision_scene_graph=False)
    assert tuple(urdf.actuated_joint_names) == spec.joint_names
    lower, upper, _ = spec.joint_limits_and_home()
    for i, joint in enumerate(spec.joint_names):
        limit = urdf.joint_map[joint].limit
        assert (limit.lower, limit.upper, limit.effort) == pytest.approx((lower[i], upper[i], spec.torque_limits_nm[i]))
    model = _model(spec)
    urdf_mass_kg = sum(link.inertial.mass for link in urdf.link_map.values() if link.inertial)
    assert urdf_mass_kg == pytest.approx(model.body_mass.sum())
    data = mujoco.MjData(model)
    rng = np.random.default_rng(3)
    sites = [model.site(s).id for s in spec.foot_sites]
    worst_m = 0.0
    for _ in range(8):
        q = np.concatenate([_random_angles(spec, rng) for _ in spec.legs])
        data.qpos[:7] = [0, 0, 0, 1, 0, 0, 0]
        data.qpos[7:] = q
        mujoco.mj_kinematics(model, data)
        urdf.update_cfg(dict(zip(spec.joint_names, q)))
        for leg, site in zip(spec.legs, sites):
            toe = urdf.get_transform(f"{leg.name}_toe", "base_link")[:3, 3]
            worst_m = max(worst_m, float(np.linalg.norm(toe - data.site_xpos[site])))
        imu = urdf.get_transform("imu_link", "base_link")[:3, 3]
        assert np.linalg.norm(imu - data.site_xpos[model.site(spec.imu_site).id]) < 1e-6
    assert worst_m < 1e-3, f"toes differ by up to {worst_m * 1000:.3f} mm"


@pytest.mark.parametrize("name", UNITREE)
def test_the_env_of_the_robot_takes_its_spec_and_trots_five_seconds(name):
    from dog_learning.env import BionicDogEnv, EnvConfig

    spec = get_robot(name)
    env = BionicDogEnv(EnvConfig.for_robot(name, episode_s=5.0))
    assert env.n_substeps == 5 and env.robot is spec
    assert np.array_equal(env.pd.kp, np.full(12, spec.pd_kp_nm_per_rad))
    assert np.array_equal(env.pd.limit, spec.torque_limits_nm)
    env.reset(seed=0)
    start_x_m = env.physics.torso_position_m[0]
    for k in range(env.max_decisions):
        _, _, fell, truncated, info = env.step(env.actions.trot_action(k))
        assert not fell and not info.get("diverged", False), f"fell at decision {k}"
    assert truncated and env.physics.torso_position_m[0] - start_x_m > 1.0


def test_what_cannot_drive_an_abduction_leg_yet_refuses_it():
    from joint_executor.node_config import ExecutorNodeConfig, check_gain_ranges
    from joint_executor.pd import PDGains
    from sim_bridge.node_config import EpisodeConfig

    go1 = get_robot("go1")
    with pytest.raises(ValueError, match=r"^ik_planar is the paper.s planar leg \(pitch_pitch_pitch\), not a roll"):
        go1.kinematics.ik_planar(0.0, -0.25)
    with pytest.raises(ValueError, match=r"^fk_planar is the paper's planar leg"):
        go1.kinematics.fk_planar(0.0, 0.9, -1.8)
    # The nodes' defaults are the paper's dog's: another robot needs its own in the parameter file.
    with pytest.raises(ValueError, match=r"decision_period_s=0\.05 is not a multiple of the physics step 0\.004"):
        ExecutorNodeConfig(robot="go1")
    with pytest.raises(ValueError, match=r"parameter kp_nm_per_rad: every value must lie in \[35, 150\], got 300\.0"):
        check_gain_ranges(PDGains(), go1)
    with pytest.raises(ValueError, match=r"^fall_height_m=0\.4 is not below go1's standing torso height 0\.288 m "
                                         r"\(its spec's fall height: 0\.16 m\)$"):
        EpisodeConfig(decision_period_s=0.02).check_robot(go1)
    EpisodeConfig(decision_period_s=0.02, fall_height_m=go1.fall_height_m).check_robot(go1)
    EpisodeConfig().check_robot(get_robot("bionic_dog"))
    ExecutorNodeConfig(robot="go1", decision_period_s=go1.decision_period_s, hold_after_s=0.04, max_target_age_steps=0)
    check_gain_ranges(PDGains(go1.pd_kp_nm_per_rad, go1.pd_kd_nms_per_rad, go1.torque_limit_nm), go1)
