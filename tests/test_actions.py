"""Action sets, the trot generator and observations."""

import re

import numpy as np
import pytest

from dqn_decision.actions import ActionSetConfig, PaperPoseActions, PhaseStrideActions, make_action_set
from dqn_decision.gait import TrotConfig, foot_offset, trot_targets
from dqn_decision.observation import build_observation, observation_size
from dog_common.robots import BIONIC_DOG as robot

TROT = TrotConfig()


def test_phase_stride_has_twelve_actions_and_the_trot():
    actions = PhaseStrideActions(TROT, ActionSetConfig(), 0.05)
    assert actions.n == 12
    assert actions.decode(actions.trot_action(0)) == (1.0, TROT.stride_m)
    assert {actions.decode(a) for a in range(12)} == {(r, s) for r in (0.75, 1.0, 1.25) for s in (0.0, 0.1, 0.2, 0.3)}


def test_stride_change_is_rate_limited_and_phase_advances():
    actions = PhaseStrideActions(TROT, ActionSetConfig(max_stride_change_m=0.05), 0.05)
    biggest = 11  # rate 1.25, stride 0.3
    strides = []
    for _ in range(8):
        actions.targets(biggest)
        strides.append(actions.stride_m)
    assert strides == pytest.approx([0.05, 0.1, 0.15, 0.2, 0.25, 0.3, 0.3, 0.3])
    assert actions.phase == pytest.approx((8 * 1.25 * TROT.frequency_hz * 0.05) % 1.0)
    actions.reset()
    assert actions.phase == 0.0 and actions.stride_m == 0.0


def test_zero_stride_trot_marches_in_place():
    x, z = foot_offset(0.75, 0.0, TROT)
    assert x == pytest.approx(0.0) and z == pytest.approx(TROT.swing_height_m - TROT.stance_height_m)


def test_trot_pairs_are_diagonal():
    targets = trot_targets(0.3, 0.2, TROT).reshape(4, 3)
    fl, fr, hl, hr = targets
    assert np.allclose(fl, hr) and np.allclose(fr, hl) and not np.allclose(fl, fr)


def test_paper_pose_library():
    actions = PaperPoseActions(TROT, ActionSetConfig(), 0.05)
    assert actions.poses.shape == (12, 12)
    assert len({tuple(np.round(p, 6)) for p in actions.poses}) == 12
    assert np.array_equal(actions.targets(3), actions.poses[3])
    assert [actions.trot_action(k) for k in range(13)] == [1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11, 0, 1]


@pytest.mark.parametrize("bad", [-1, 12, 2.5, "x"])
def test_bad_action_rejected(bad):
    actions = make_action_set("phase_stride", TROT, ActionSetConfig(), 0.05)
    with pytest.raises((ValueError, TypeError)):
        actions.targets(bad)


def test_unknown_action_set():
    with pytest.raises(ValueError, match="unknown action set"):
        make_action_set("nope", TROT, ActionSetConfig(), 0.05)


def test_bad_configs():
    with pytest.raises(ValueError):
        ActionSetConfig(phase_rates=(1.0,))
    with pytest.raises(ValueError):
        TrotConfig(frequency_hz=0.0)
    with pytest.raises(ValueError):
        PhaseStrideActions(TrotConfig(stride_m=0.25), ActionSetConfig(), 0.05)


def quat_from_rpy(roll, pitch, yaw):
    """Unit quaternion (w, x, y, z) of intrinsic Z-Y-X angles: yaw about z, then pitch about y, then roll about x."""
    cr, sr = np.cos(roll / 2), np.sin(roll / 2)
    cp, sp = np.cos(pitch / 2), np.sin(pitch / 2)
    cy, sy = np.cos(yaw / 2), np.sin(yaw / 2)
    return (cr * cp * cy + sr * sp * sy, sr * cp * cy - cr * sp * sy, cr * sp * cy + sr * cp * sy, cr * cp * sy - sr * sp * cy)


def test_observations():
    a, b = np.arange(12.0), -np.arange(12.0)
    paper = build_observation("paper", a, b)
    assert paper.shape == (observation_size("paper"),) == (24,)
    assert paper.dtype == np.float32
    assert np.array_equal(paper[:12], a) and np.array_equal(paper[12:], b)
    with pytest.raises(ValueError, match="unknown observation 'x'"):
        observation_size("x")
    with pytest.raises(ValueError, match="unknown observation 'x'"):
        build_observation("x", a, b)


def test_extended_observation_has_every_block_at_its_documented_index():
    """docs/walking_core.md: [a_t, a_{t-1}], IMU roll and pitch, gyro, joint positions, joint velocities x0.1, sin/cos phase, stride."""
    targets_now = 0.01 * np.arange(12.0) + 0.5
    targets_prev = -0.02 * np.arange(12.0) - 0.3
    roll, pitch, yaw = 0.12, -0.07, 0.9          # distinct magnitudes and signs: a swap or a sign error shows
    gyro = np.array([0.4, -0.6, 0.8])
    q = 0.1 * np.arange(12.0) - 0.45
    qd = np.linspace(-3.0, 5.0, 12)
    phase, stride = 0.1, 0.15
    obs = build_observation("extended", targets_now, targets_prev, quat_from_rpy(roll, pitch, yaw), gyro, q, qd,
                            phase, stride)
    assert obs.shape == (observation_size("extended"),) == (56,)
    assert obs.dtype == np.float32
    blocks = {
        "a_t": (slice(0, 12), targets_now),
        "a_t-1": (slice(12, 24), targets_prev),
        "roll, pitch": (slice(24, 26), [roll, pitch]),
        "gyro": (slice(26, 29), gyro),
        "joint positions": (slice(29, 41), q),
        "joint velocities x0.1": (slice(41, 53), 0.1 * qd),
        "sin, cos of the phase": (slice(53, 55), [np.sin(2 * np.pi * phase), np.cos(2 * np.pi * phase)]),
        "stride": (slice(55, 56), [stride]),
    }
    for name, (where, expected) in blocks.items():
        np.testing.assert_allclose(obs[where], np.asarray(expected, dtype=np.float32), rtol=0, atol=1e-6, err_msg=name)
    # Roll and pitch read from a pure rotation about each axis keep their sign.
    only_roll = build_observation("extended", targets_now, targets_prev, quat_from_rpy(0.2, 0.0, 0.0), gyro, q, qd)
    only_pitch = build_observation("extended", targets_now, targets_prev, quat_from_rpy(0.0, -0.2, 0.0), gyro, q, qd)
    assert only_roll[24:26] == pytest.approx([0.2, 0.0], abs=1e-6)
    assert only_pitch[24:26] == pytest.approx([0.0, -0.2], abs=1e-6)
    assert only_roll[53:56] == pytest.approx([0.0, 1.0, 0.0], abs=1e-6)  # phase and stride default to 0


def test_trot_targets_within_joint_ranges():
    from sim_bridge.physics import DogPhysics

    physics = DogPhysics()
    for phase in np.linspace(0.0, 1.0, 25, endpoint=False):
        for stride in (0.0, 0.3):
            t = trot_targets(phase, stride, TrotConfig(stride_m=0.3))
            assert np.all(t >= physics.joint_lower_rad) and np.all(t <= physics.joint_upper_rad)
    assert len(robot.joint_names) == 12


def test_action_set_config_errors():
    with pytest.raises(ValueError, match=r"^phase_rates × stride_levels_m must give 12 actions \(the paper's 12 outputs\)$"):
        ActionSetConfig(phase_rates=(1.0,))
    with pytest.raises(ValueError, match=r"^action-set values must be finite and >= 0$"):
        ActionSetConfig(paper_stride_m=-0.1)
    with pytest.raises(ValueError, match=r"^action-set values must be finite and >= 0$"):
        ActionSetConfig(paper_swing_height_m=float("nan"))
    with pytest.raises(ValueError, match=r"^max_stride_change_m must be > 0$"):
        ActionSetConfig(max_stride_change_m=0.0)
    with pytest.raises(ValueError, match=r"^the trot's stride and rate 1.0 must be among the actions$"):
        PhaseStrideActions(TrotConfig(stride_m=0.25), ActionSetConfig(), 0.05)
    with pytest.raises(ValueError, match=r"^the trot's stride and rate 1.0 must be among the actions$"):
        PhaseStrideActions(TROT, ActionSetConfig(phase_rates=(0.5, 0.75, 1.25)), 0.05)
    with pytest.raises(ValueError, match=r"^action must be an integer in \[0, 12\), got 12$"):
        make_action_set("paper", TROT, ActionSetConfig(), 0.05).targets(12)


def test_paper_poses_follow_the_trot_shape_and_the_paper_settings():
    trot = TrotConfig(frequency_hz=1.5, duty_factor=0.6, stance_height_m=0.62, foot_x_offset_m=0.03)
    config = ActionSetConfig(paper_stride_m=0.25, paper_swing_height_m=0.04)
    actions = make_action_set("paper", trot, config, 0.05)
    assert actions.phase == 0.0  # before any action
    pose_trot = TrotConfig(frequency_hz=1.5, stride_m=0.25, swing_height_m=0.04, duty_factor=0.6, stance_height_m=0.62,
                           foot_x_offset_m=0.03)
    for k in range(12):
        assert np.array_equal(actions.poses[k], trot_targets(k / 12.0, 0.25, pose_trot)), k
    actions.targets(5)
    assert actions.phase == pytest.approx(5 / 12)
    actions.reset()
    assert actions.phase == 0.0


def test_trot_config_ranges_include_their_ends():
    ok = [{"frequency_hz": 0.5}, {"stride_m": 0.0}, {"stride_m": 0.5}, {"swing_height_m": 0.0}, {"swing_height_m": 0.2},
          {"duty_factor": 0.2}, {"duty_factor": 0.8}, {"stance_height_m": 0.3}, {"foot_x_offset_m": 0.2},
          {"foot_x_offset_m": -0.2}]
    for kwargs in ok:
        TrotConfig(**kwargs)
    bad = [{"frequency_hz": 0.0}, {"stride_m": 0.51}, {"stride_m": -0.01}, {"swing_height_m": 0.21},
           {"duty_factor": 0.19}, {"duty_factor": 0.81}, {"stance_height_m": 0.0},
           {"foot_x_offset_m": 0.21}, {"frequency_hz": float("nan")}]
    for kwargs in bad:
        (name, value), = kwargs.items()
        with pytest.raises(ValueError, match=rf"^TrotConfig\.{name}={value!r} is out of range$"):
            TrotConfig(**kwargs)


def test_the_stance_height_must_suit_the_robots_legs():
    from dqn_decision.gait import check_reach

    reach = robot.kinematics.thigh_m + robot.kinematics.shank_m + robot.kinematics.foot_m
    assert robot.kinematics.reach_m == reach == pytest.approx(0.72)
    check_reach(TrotConfig(stance_height_m=0.3), robot)
    check_reach(TrotConfig(stance_height_m=reach - 1e-9), robot)
    for stance in (0.29, reach):
        with pytest.raises(ValueError, match=rf"^TrotConfig\.stance_height_m={stance!r} is out of range for bionic_dog "
                                             r"\(legs reach 0\.72 m\)$"):
            check_reach(TrotConfig(stance_height_m=stance), robot)
        with pytest.raises(ValueError, match="out of range for bionic_dog"):
            make_action_set("phase_stride", TrotConfig(stance_height_m=stance), ActionSetConfig(), 0.05)


def test_foot_path_in_swing_and_the_fore_aft_offset():
    config = TrotConfig(foot_x_offset_m=0.05)
    x, z = foot_offset(0.6, 0.2, config)  # 20 % into the swing (duty 0.5)
    s = 0.2
    assert x == pytest.approx(-0.1 + 0.2 * (0.5 - 0.5 * np.cos(np.pi * s)) + 0.05, abs=1e-12)
    assert z == pytest.approx(config.swing_height_m * np.sin(np.pi * s) - config.stance_height_m, abs=1e-12)
    x, z = foot_offset(0.25, 0.2, config)  # half-way through stance: under the hip, plus the offset
    assert x == pytest.approx(0.05, abs=1e-12) and z == pytest.approx(-config.stance_height_m)


def test_swing_path_with_another_duty_factor():
    config = TrotConfig(duty_factor=0.6)
    x, z = foot_offset(0.7, 0.2, config)  # a quarter into the swing (0.6 .. 1.0)
    assert x == pytest.approx(-0.1 + 0.2 * (0.5 - 0.5 * np.cos(np.pi * 0.25)), abs=1e-12)
    assert z == pytest.approx(config.swing_height_m * np.sin(np.pi * 0.25) - config.stance_height_m, abs=1e-12)
    x, _ = foot_offset(0.3, 0.2, config)  # half-way through the stance
    assert x == pytest.approx(0.0, abs=1e-12)


def test_phase_stride_roll_reflex_lengthens_the_low_sides_legs_and_is_off_by_default():
    def heights(targets):
        return np.array([robot.kinematics.fk_planar(*targets[3 * i:3 * i + 3])[1] for i in range(4)])

    right = np.array([leg[1] == "r" for leg in robot.leg_names])
    config = ActionSetConfig(roll_gain_m_per_rad=0.2)
    reflex, plain, default = (PhaseStrideActions(TrotConfig(), c, 0.05) for c in (config, ActionSetConfig(), ActionSetConfig()))
    for _ in range(5):
        for acts in (reflex, plain, default):
            acts.set_roll(0.1)
        a, b, c = reflex.targets(7), plain.targets(7), default.targets(7)
        dz = heights(a) - heights(b)
        np.testing.assert_allclose(dz[right], -0.02, atol=1e-9)  # right side down (roll > 0): its feet reach lower
        np.testing.assert_allclose(dz[~right], 0.02, atol=1e-9)
        assert np.array_equal(b, c) and np.array_equal(b, trot_targets(plain.phase, plain.stride_m, TrotConfig()))
    reflex.set_roll(-1.0)
    assert heights(reflex.targets(7))[right] - heights(plain.targets(7))[right] == pytest.approx([0.03, 0.03])
    with pytest.raises(ValueError):
        ActionSetConfig(roll_gain_m_per_rad=-0.1)


@pytest.fixture(scope="module")
def long_shanks(tmp_path_factory):
    """A user's robot: the bundled dog with 0.34 m shanks (its legs' inverse kinematics differ)."""
    from test_robots import _custom_robot

    from dog_common.robots import get_robot

    path = _custom_robot(tmp_path_factory.mktemp("robot"), lambda xml: xml.replace(
        '_foot" pos="0 0 -0.30"', '_foot" pos="0 0 -0.34"').replace('fromto="0 0 0 0 0 -0.30" size="0.025"',
                                                                   'fromto="0 0 0 0 0 -0.34" size="0.025"'))
    return get_robot(str(path))


def test_phase_stride_targets_follow_the_phase_and_the_robots_legs(long_shanks):
    assert long_shanks.kinematics.reach_m > robot.kinematics.reach_m
    for spec in (robot, long_shanks):
        actions = PhaseStrideActions(TROT, ActionSetConfig(), 0.05, spec)
        for k in range(3):
            targets = actions.targets(11)  # rate 1.25: the phase moves 1.25 × 2 Hz × 0.05 s a decision
        assert actions.phase == pytest.approx(0.375) and actions.stride_m == pytest.approx(0.15)
        np.testing.assert_allclose(targets, trot_targets(0.375, 0.15, TROT, robot=spec), atol=1e-12)
    assert not np.allclose(trot_targets(0.375, 0.15, TROT, robot=long_shanks), trot_targets(0.375, 0.15, TROT))


def test_paper_poses_are_the_robots_own(long_shanks):
    mine = PaperPoseActions(TROT, ActionSetConfig(), 0.05, long_shanks)
    pose_trot = TrotConfig(stride_m=0.3, swing_height_m=0.05)
    for k in (0, 5):
        np.testing.assert_allclose(mine.poses[k], trot_targets(k / 12, 0.3, pose_trot, robot=long_shanks), atol=1e-12)
    assert not np.allclose(mine.poses, PaperPoseActions(TROT, ActionSetConfig(), 0.05).poses)


def test_the_steering_set_starts_standing_and_walks_off_at_its_rate_limits():
    from dog_common.command import STOP, VelocityCommand
    from dqn_decision.actions import SteeringActions, SteeringConfig

    acts = make_action_set("steering", TROT, ActionSetConfig(), 0.05, SteeringConfig(stride_correction_m=0.02))
    assert isinstance(acts, SteeringActions) and acts.config.stride_correction_m == 0.02, "its own steering settings"
    assert acts.command == STOP and acts.trot_action(7) == acts.NO_CORRECTION == 4
    for _ in range(2):
        assert (acts.phase, acts.stride_m, acts.stride_difference_m, acts.swing_scale, acts.bound_mix) == (0, 0, 0, 0, 0)
        acts.set_command(VelocityCommand(0.9, 0.0))
        acts.targets(4)
        assert acts.phase == pytest.approx(0.1) and acts.stride_m == pytest.approx(0.05), "0.05 m a decision"
        assert acts.swing_scale == 0.25 and acts.stride_difference_m == 0.0
        acts.targets(4)
        assert acts.stride_m == pytest.approx(0.1) and acts.swing_scale == 0.5
        acts.reset()
        acts.set_command(STOP)
    assert [acts.decode(a) for a in (0, 2, 3, 5, 6, 8)] == [(-1, -1), (-1, 1), (0, -1), (0, 1), (1, -1), (1, 1)]


@pytest.mark.parametrize("heading_gain, rate_gain, bound_hz", [(0.0, 1.0, 3.5), (1.0, 0.0, 3.5), (0.0, 1.0, 20.0)])
def test_the_bounds_heading_loop_by_value(heading_gain, rate_gain, bound_hz):
    """In the bound, the half-difference is the map's plus heading gain × (the yaw command integrated since the bound
    began − the yaw) plus rate gain × (the yaw command − the yaw rate over the last bound cycle)."""
    from dog_common.command import VelocityCommand
    from dqn_decision.actions import SteeringActions, SteeringConfig

    config = SteeringConfig(turn_gait="bound", bound_heading_gain_m_per_rad=heading_gain,
                            bound_yaw_rate_gain_m_per_radps=rate_gain, bound_frequency_hz=bound_hz)
    acts = SteeringActions(TROT, config, 0.05)
    turn = VelocityCommand(0.5, 0.3)
    mapped = 0.3 / config.bound_yaw_rate_per_difference_radps_per_m
    cycle = max(1, round(1.0 / (bound_hz * 0.05)))

    def yaw(k):
        return 0.27 * (0.05 * k) + 0.01 * (0.05 * k) ** 2

    acts.set_command(turn)
    start = compared = None
    for k in range(120):
        acts.set_yaw(yaw(k))
        acts.targets(4)
        if acts.bound_mix == 1.0 and acts.swing_scale > 0.0:
            start = k if start is None else start
            heading_error = min(max(yaw(start) + 0.3 * 0.05 * (k - start) - yaw(k), -0.5), 0.5)
            rate_error = 0.3 - (yaw(k) - yaw(k - cycle)) / (cycle * 0.05)
            expected = min(max(mapped + heading_gain * heading_error + rate_gain * rate_error, -0.1), 0.1)
            if k - start >= 6:
                assert acts.stride_difference_m == pytest.approx(expected, abs=1e-9), k
                compared = k
    assert compared is not None and compared > start + 20


def test_steering_config_ranges_include_their_ends():
    from dqn_decision.actions import SteeringConfig

    for good in ({"min_stride_m": -0.1}, {"min_stride_m": 0.0}, {"max_stride_m": 0.4}, {"bound_duty_factor": 0.2},
                 {"bound_duty_factor": 0.8}, {"stand_damping_s": 0.06}, {"stand_damping_s": 0.0}):
        SteeringConfig(**good)
    for bad, message in (
            ({"min_stride_m": -0.1001}, "need -0.1 <= min_stride_m <= 0 < max_stride_m <= 0.4"),
            ({"max_stride_m": 0.41}, "need -0.1 <= min_stride_m <= 0 < max_stride_m <= 0.4"),
            ({"bound_duty_factor": 0.81}, "need 0.2 <= bound_duty_factor <= 0.8"),
            ({"bound_duty_factor": 0.19}, "need 0.2 <= bound_duty_factor <= 0.8"),
            ({"stride_correction_m": 0.0}, "SteeringConfig.stride_correction_m must be finite and > 0, got 0.0"),
            ({"stride_correction_m": np.inf}, "SteeringConfig.stride_correction_m must be finite and > 0, got inf"),
            ({"bound_frequency_hz": 0.0}, "SteeringConfig.bound_frequency_hz must be finite and > 0, got 0.0"),
            ({"max_leg_extension_m": -1.0}, "SteeringConfig.max_leg_extension_m must be finite and > 0, got -1.0")):
        with pytest.raises(ValueError, match="^" + re.escape(message) + "$"):
            SteeringConfig(**bad)


def test_the_phase_stride_reflex_starts_level():
    actions = PhaseStrideActions(TROT, ActionSetConfig(roll_gain_m_per_rad=0.1), 0.05)
    np.testing.assert_allclose(actions.targets(5), trot_targets(0.1, 0.05, TROT), atol=1e-12)


def test_the_steering_maps_ramps_limits_and_stand_damping():
    from dog_common.command import STOP, VelocityCommand
    from dqn_decision.actions import SteeringActions, SteeringConfig

    c = SteeringConfig(turn_gait="bound", stop_stride_change_m=0.02, gait_change_stride_change_m=0.01)
    acts = SteeringActions(TROT, c, 0.05)
    assert acts.turning(VelocityCommand(0.5, 0.05)) and not acts.turning(VelocityCommand(0.5, 0.0499))
    assert acts.open_loop(VelocityCommand(0.0, 0.04))[1] == pytest.approx(0.01)
    trot = SteeringActions(TROT, SteeringConfig(), 0.05)
    assert trot.open_loop(VelocityCommand(0.0, 0.5))[1] == 0.1, "on the spot: max_difference_in_place_m"
    assert trot.open_loop(VelocityCommand(1.0, 0.5))[1] == 0.03
    assert trot.open_loop(VelocityCommand(0.5, -0.5))[1] == -0.03
    acts.set_command(VelocityCommand(0.9, 0.0))
    strides = []
    for k in range(13):
        acts.targets(4)
        strides.append(acts.stride_m)
    assert strides[:3] == pytest.approx([0.05, 0.1, 0.15]) and acts.phase == pytest.approx(0.3), "13 × 0.1 cycles"
    acts.set_command(STOP)
    acts.targets(4)
    assert acts.stride_m == pytest.approx(strides[-1] - 0.02), "stopping ramps at stop_stride_change_m"
    # Stand damping: only once the feet lower (toe lift below 1), by stand_damping_s × (1 − lift) × the velocities.
    damped, plain = SteeringActions(TROT, SteeringConfig(), 0.05), SteeringActions(TROT, SteeringConfig(), 0.05)
    qd = np.linspace(-1.0, 1.0, 12)
    for a in (damped, plain):
        a.set_command(VelocityCommand(0.9, 0.0))
        for _ in range(8):
            a.targets(4)
        a.set_command(STOP)
    damped.set_joint_velocities(qd)
    seen = set()
    for _ in range(12):
        t_damped, t_plain = damped.targets(4), plain.targets(4)
        expected = t_plain - (0.053 * (1.0 - plain.swing_scale)) * qd if plain.swing_scale < 1.0 else t_plain
        np.testing.assert_allclose(t_damped, expected, atol=1e-12)
        seen.add(plain.swing_scale < 1.0)
    assert seen == {True, False}


def test_a_bound_stops_at_the_stop_ramp_and_its_targets_are_the_robots(long_shanks):
    from dog_common.command import STOP, VelocityCommand
    from dqn_decision.actions import SteeringActions, SteeringConfig
    from dqn_decision.gait import steering_targets

    c = SteeringConfig(turn_gait="bound", stop_stride_change_m=0.04, gait_change_stride_change_m=0.01)
    acts = SteeringActions(TROT, c, 0.05, long_shanks)
    acts.set_command(VelocityCommand(0.5, 0.3))
    for _ in range(40):
        targets = acts.targets(4)
    assert acts.bound_mix == 1.0 and acts.stride_m == pytest.approx(c.bound_stride_m)
    left, right = acts.stride_m - acts.stride_difference_m, acts.stride_m + acts.stride_difference_m
    np.testing.assert_allclose(targets, steering_targets(acts.phase, left, right, acts.swing_scale, TROT, 1.0,
                                                         c.bound_duty_factor, c.bound_swing_height_m, 0.0, long_shanks),
                               atol=1e-12)
    before = acts.stride_m
    acts.set_command(STOP)
    acts.targets(4)
    assert acts.stride_m == pytest.approx(before - 0.04), "out of the bound into a stop: the stop's ramp"


def test_the_heading_loop_without_a_yaw_and_right_after_one_returns():
    from dog_common.command import VelocityCommand
    from dqn_decision.actions import SteeringActions, SteeringConfig

    c = SteeringConfig(turn_gait="bound", bound_heading_gain_m_per_rad=0.0, bound_yaw_rate_gain_m_per_radps=0.05)
    acts = SteeringActions(TROT, c, 0.05)
    turn = VelocityCommand(0.5, 0.3)
    mapped = acts.open_loop(turn)[1]
    acts.set_command(turn)
    for k in range(40):
        acts.set_yaw(0.1 * 0.05 * k)  # slower than asked: the rate loop adds 0.05 × 0.2
        acts.targets(4)
    assert acts.bound_mix == 1.0 and acts.stride_difference_m == pytest.approx(mapped + 0.01)
    acts.set_yaw(None)
    for _ in range(3):
        acts.targets(4)
        assert acts.stride_difference_m == pytest.approx(mapped), "no yaw: the map"
    for k in range(3):
        acts.set_yaw(1.0 + 0.1 * 0.05 * k)
        acts.targets(4)
        assert acts.stride_difference_m == pytest.approx(mapped), "the yaw is back: no rate until a cycle is in"
