"""A robot as a value (dog_common.robots.spec): what a spec and a model must hold, the geometry read from the model, and
the leg kinematics of both layouts at exact angles."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from dog_common.robots import BIONIC_DOG, LegKinematics, RobotGeometry
from dog_common.robots.spec import check_model

DOWN = [[0.0, 0.0, -0.30], [0.0, 0.0, -0.25], [0.0, 0.0, -0.10]]
"""A planar leg of unequal links: thigh 0.30 m, shank 0.25 m, foot 0.10 m."""


def _abduction_legs(forward_m=0.05, lateral_m=0.08, thigh_m=0.21, calf_m=0.20):
    """roll_pitch_pitch link offsets: the thigh joint beside the abduction axis, thigh and calf straight down."""
    return np.array([[[forward_m if front else -forward_m, lateral_m if left else -lateral_m, 0.0],
                      [0.0, 0.0, -thigh_m], [0.0, 0.0, -calf_m]]
                     for front, left in ((True, True), (True, False), (False, True), (False, False))])


def _model(edit):
    import mujoco

    return mujoco.MjModel.from_xml_string(edit(BIONIC_DOG.model_file.read_text()))


@pytest.mark.parametrize("change, message", [
    ({"leg_layout": "x"}, "bionic_dog: leg_layout must be one of ('pitch_pitch_pitch', 'roll_pitch_pitch'), got 'x'"),
    ({"legs": BIONIC_DOG.legs[:3]}, "bionic_dog: a robot has 4 legs of three joints, got 3 legs"),
    ({"decision_period_s": 0.0}, "bionic_dog: decision_period_s must be a finite number > 0, got 0.0"),
    ({"fall_height_m": math.inf}, "bionic_dog: fall_height_m must be a finite number > 0, got inf"),
    ({"pd_kd_nms_per_rad": "8"}, "bionic_dog: pd_kd_nms_per_rad must be a finite number > 0, got '8'"),
])
def test_a_spec_is_refused_with_the_reason(change, message):
    with pytest.raises(ValueError) as info:
        dataclasses.replace(BIONIC_DOG, **change)
    assert str(info.value) == message


def test_the_geometry_holds_the_models_limits_home_pose_and_foot():
    import mujoco

    model = mujoco.MjModel.from_xml_path(str(BIONIC_DOG.model_file))
    g = RobotGeometry.from_model(BIONIC_DOG, model)
    ids = [model.joint(name).id for name in BIONIC_DOG.joint_names]
    assert np.array_equal(g.joint_lower_rad, model.jnt_range[ids, 0])
    assert np.array_equal(g.joint_upper_rad, model.jnt_range[ids, 1])
    assert g.joint_lower_rad[:3].tolist() == [-1.5, -0.2, -1.8] and g.joint_upper_rad[:3].tolist() == [1.5, 2.5, 1.2]
    assert np.array_equal(g.home_joint_positions_rad, model.keyframe("home").qpos[7:19])
    assert g.home_torso_height_m == 0.70 and g.foot_radius_m == 0.025
    assert np.array_equal(g.link_offsets_m[0], [[0, 0, -0.30], [0, 0, -0.30], [0, 0, -0.12]])
    for array in (g.hip_offsets_m, g.link_offsets_m, g.joint_lower_rad, g.joint_upper_rad, g.home_joint_positions_rad):
        assert array.dtype == np.float64 and not array.flags.writeable


def test_each_link_offset_is_read_from_its_own_body():
    def shorter_shanks(xml):
        for leg in BIONIC_DOG.leg_names:
            xml = xml.replace(f'<body name="{leg}_foot" pos="0 0 -0.30">', f'<body name="{leg}_foot" pos="0 0 -0.28">')
        return xml

    g = RobotGeometry.from_model(BIONIC_DOG, _model(shorter_shanks))
    assert np.array_equal(g.link_offsets_m[:, :, 2], [[-0.30, -0.28, -0.12]] * 4)


def _swap_first_joints(xml):
    """fl_hip and fl_knee swapped in the tree; the actuators still list fl_hip first."""
    xml = xml.replace('<joint name="fl_hip" class="hip"/>', '<joint name="swap" class="hip"/>')
    xml = xml.replace('<joint name="fl_knee" class="knee"/>', '<joint name="fl_hip" class="knee"/>')
    return xml.replace('<joint name="swap" class="hip"/>', '<joint name="fl_knee" class="hip"/>')


@pytest.mark.parametrize("edit, message", [
    (lambda xml: xml.replace('<joint name="fl_knee" class="knee"/>',
                             '<joint name="fl_knee" class="knee" pos="0 0 0.01"/>'),
     "bionic_dog: joint of body fl_shank is not at its body's origin"),
    (lambda xml: xml.replace('<geom name="fl_toe" class="toe" pos="0 0 -0.12"/>',
                             '<geom name="fl_toe" class="toe" pos="0 0 -0.12" size="0.03"/>'),
     f"bionic_dog: stance_height_m {BIONIC_DOG.stance_height_m} is not the home keyframe's torso height 0.7 less the "
     "foot radius 0.03"),
    (_swap_first_joints, "bionic_dog: model joints ('fl_knee', 'fl_hip', 'fl_ankle', 'fr_hip', "),
])
def test_a_model_that_does_not_fit_the_spec_is_refused(edit, message):
    with pytest.raises(ValueError) as info:
        RobotGeometry.from_model(BIONIC_DOG, _model(edit))
    assert str(info.value).startswith(message)


def test_a_model_is_refused_with_what_it_lacks():
    import mujoco

    with pytest.raises(ValueError) as info:
        check_model(BIONIC_DOG, mujoco.MjModel.from_xml_string("<mujoco/>"))
    assert str(info.value) == "bionic_dog: the model's first joint must be the torso's free joint"
    with pytest.raises(ValueError) as info:
        check_model(BIONIC_DOG, _model(lambda xml: xml.replace('<joint name="fl_hip" class="hip"/>',
                                                                '<joint name="fl_hip" class="hip" type="slide"/>')))
    assert str(info.value) == "bionic_dog: every joint but the torso's free joint must be a hinge"
    with pytest.raises(ValueError) as info:
        check_model(BIONIC_DOG, _model(lambda xml: xml.replace('name="imu_gyro"', 'name="gyro"')))
    assert str(info.value) == f"bionic_dog: the model {BIONIC_DOG.model_file} has no sensor 'imu_gyro'"
    lopsided = _model(lambda xml: xml.replace('<motor ctrlrange="-80 80"/>', '<motor ctrlrange="-70 80"/>'))
    with pytest.raises(ValueError, match=r"^bionic_dog: the model's actuator ranges \[\[-70\.0, 80\.0\]"):
        check_model(BIONIC_DOG, lopsided)


@pytest.mark.parametrize("layout, legs, message", [
    ("x", [DOWN] * 4, "leg layout must be one of ('pitch_pitch_pitch', 'roll_pitch_pitch'), got 'x'"),
    ("pitch_pitch_pitch", [[[0.01, 0, -0.3], DOWN[1], DOWN[2]]] + [DOWN] * 3, "planar"),
    ("pitch_pitch_pitch", [[DOWN[0], DOWN[1], [0, 0, 0.0]]] * 4, "planar"),
    ("pitch_pitch_pitch", [[DOWN[0], DOWN[1], [0, 0, 0.5]]] * 4, "planar"),
    ("pitch_pitch_pitch", [DOWN] * 3 + [[DOWN[0], [0, 0, -0.26], DOWN[2]]], "planar"),
])
def test_planar_legs_must_hang_straight_down_and_equal(layout, legs, message):
    planar = "pitch_pitch_pitch legs need equal links straight down from each joint"
    with pytest.raises(ValueError) as info:
        LegKinematics(layout, np.array(legs, dtype=float))
    assert str(info.value) == (planar if message == "planar" else message)


@pytest.mark.parametrize("leg, link, value", [
    (0, (0, 2), -0.01),  # the thigh joint below the abduction axis
    (1, (0, 1), 0.0),  # the thigh joint on the abduction axis
    (2, (1, 0), 0.01),  # the thigh leans forwards
    (3, (2, 1), 0.01),  # the calf leans sideways
    (None, (1, 2), 0.21),  # the thighs point up
    (None, (2, 2), 0.20),  # the calves point up
    (None, (2, 2), 0.0),  # no calves
    (3, (1, 2), -0.22),  # one thigh longer
    (0, (2, 2), -0.19),  # one calf shorter
])
def test_abduction_legs_must_have_the_thigh_beside_and_links_straight_down(leg, link, value):
    legs = _abduction_legs()
    legs[(slice(None) if leg is None else leg, *link)] = value
    with pytest.raises(ValueError) as info:
        LegKinematics("roll_pitch_pitch", legs)
    assert str(info.value) == ("roll_pitch_pitch legs need the thigh joint beside the abduction axis (level with it) "
                               "and thigh and calf links straight down, equal on every leg")


def test_abduction_leg_kinematics_at_exact_angles():
    kin = LegKinematics("roll_pitch_pitch", _abduction_legs())
    assert (kin.thigh_m, kin.shank_m, kin.foot_m) == (0.21, 0.20, 0.0)
    assert kin.hip_lateral_m.tolist() == [0.08] * 4 and kin.hip_forward_m.tolist() == [0.05, 0.05, -0.05, -0.05]
    assert kin.fk(0, 0.0, 0.0, 0.0) == pytest.approx((0.05, 0.0, -0.41), abs=1e-15)
    roll = 0.1  # the whole leg turns about the x axis through the hip: the foot swings left and up
    y0, z0 = 0.08, -0.41
    expected = (0.05, math.cos(roll) * y0 - math.sin(roll) * z0 - y0, math.sin(roll) * y0 + math.cos(roll) * z0)
    assert kin.fk(0, roll, 0.0, 0.0) == pytest.approx(expected, abs=1e-15)
    assert kin.fk(3, roll, 0.0, 0.0) == pytest.approx((-0.05, math.cos(roll) * -y0 - math.sin(roll) * z0 + y0,
                                                       math.sin(roll) * -y0 + math.cos(roll) * z0), abs=1e-15)
    for leg in range(4):
        target = (0.1 if leg < 2 else -0.12, 0.03, -0.33)
        assert kin.fk(leg, *kin.ik(leg, *target)) == pytest.approx(target, abs=1e-9)
    roll, thigh, knee = kin.ik(1, 5.0, 0.0, -0.39)
    assert knee < -1e-3, "a target out of reach leaves the knee bent, off the straight-leg singularity"
    _, _, knee = kin.ik(0, 0.05, 0.0, -0.001)
    assert knee == pytest.approx(-math.pi), "a target at the hip folds the knee fully"


def test_planar_leg_kinematics_of_unequal_links_at_exact_angles():
    kin = LegKinematics("pitch_pitch_pitch", np.array([DOWN] * 4))
    assert (kin.thigh_m, kin.shank_m, kin.foot_m) == (0.30, 0.25, 0.10)
    assert kin.fk_planar(0.0, 0.0, 0.5) == pytest.approx((-0.10 * math.sin(0.5), -(0.55 + 0.10 * math.cos(0.5))),
                                                         abs=1e-15)
    assert kin.fk(2, 0.0, 0.0, 0.5) == pytest.approx((-0.10 * math.sin(0.5), 0.0, -(0.55 + 0.10 * math.cos(0.5))))
    hip, knee, ankle = kin.ik_planar(0.0, -0.10)
    assert knee == pytest.approx(math.pi), "the toe at the hip height of the foot: the knee folds fully"
    hip, knee, ankle = kin.ik_planar(3.0, -0.10)
    assert 0.0 < knee < 0.01, "out of reach: pulled onto the boundary, the knee just bent"


@pytest.mark.parametrize("method, args", [("ik_planar", (0.0, -0.3)), ("fk_planar", (0.0, 0.5, -1.0))])
def test_the_planar_leg_functions_refuse_a_leg_with_abduction_naming_what_to_call(method, args):
    from dog_common.robots import ROBOTS

    kinematics = ROBOTS["go1"].kinematics
    with pytest.raises(ValueError, match=rf"^{method} is the paper's planar leg \(pitch_pitch_pitch\), not a "
                                         r"roll_pitch_pitch leg: use ik\(leg, x, y, z\) and fk\(leg, q0, q1, q2\)$"):
        getattr(kinematics, method)(*args)
