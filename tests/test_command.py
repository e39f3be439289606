"""The command task's pure pieces: command validation and timeout, the tracking reward, the steering gait, the env,
and the command-following metrics on a synthetic trace."""

from __future__ import annotations

import math

import numpy as np
import pytest

from dqn_decision.actions import SteeringActions, SteeringConfig
from dqn_decision.command import (FIXED_SCHEDULE, CommandSampler, CommandSampling, HeadingReference, Segment, command_at,
                                  random_schedule, schedule_duration_s)
from dog_learning.command_eval import TRACE_FIELDS, schedule_metrics, segment_metrics
from dqn_decision.gait import TrotConfig, steering_targets
from dog_common.command import STOP, CommandInput, CommandLimits, InvalidCommand, VelocityCommand, validate_command
from sim_bridge.reward import (CommandRewardConfig, RewardConfig, RewardSample, body_velocity, compute_command_reward,
                               step_term)

LIMITS = CommandLimits()


def command_env(**overrides):
    from dog_learning.env import BionicDogEnv, EnvConfig

    return BionicDogEnv(EnvConfig(task="command", action_set="steering", observation="command", **overrides))


# --------------------------------------------------------------------- commands
@pytest.mark.parametrize("given, expected, clamped", [
    ((0.5, 0.3), (0.5, 0.3), False),
    ((1.0, -0.5), (1.0, -0.5), False),
    ((2.0, 0.0), (1.0, 0.0), True),
    ((-0.4, 0.0), (0.0, 0.0), True),
    ((0.2, 1.5), (0.2, 0.5), True),
    ((0.2, -9.0), (0.2, -0.5), True),
])
def test_commands_are_clamped_into_the_documented_range(given, expected, clamped):
    command, was = validate_command(*given, LIMITS)
    assert tuple(command) == expected and was is clamped


@pytest.mark.parametrize("bad", [(math.nan, 0.0), (0.0, math.inf), (-math.inf, 0.1)])
def test_non_finite_commands_are_rejected_whole_and_the_previous_one_stays(bad):
    inp = CommandInput(LIMITS, timeout_s=0.5)
    inp.receive(0.6, 0.1, now_s=10.0)
    with pytest.raises(InvalidCommand):
        inp.receive(*bad, now_s=10.1)
    assert inp.rejected == 1 and inp.current(10.2) == VelocityCommand(0.6, 0.1)


def test_a_command_older_than_the_timeout_means_stop():
    inp = CommandInput(LIMITS, timeout_s=0.5)
    assert inp.current(0.0) == STOP, "no command at all: stop"
    inp.receive(0.8, -0.2, now_s=100.0)
    assert inp.current(100.5) == VelocityCommand(0.8, -0.2)
    assert inp.current(100.51) == STOP
    with pytest.raises(ValueError, match="cmd_timeout_s"):
        CommandInput(LIMITS, timeout_s=0.0)


def test_command_counters_and_the_message_of_a_rejected_command():
    inp = CommandInput(LIMITS, timeout_s=0.5)
    for forward, yaw in [(0.5, 0.0), (2.0, 0.0), (0.3, 0.1), (0.1, -3.0)]:
        inp.receive(forward, yaw, now_s=1.0)
    for _ in range(2):
        with pytest.raises(InvalidCommand) as info:
            inp.receive(math.nan, 0.25, now_s=1.0)
    assert str(info.value) == "non-finite command (linear.x=nan, angular.z=0.25)"
    assert (inp.received, inp.clamped, inp.rejected) == (4, 2, 2)


def test_a_command_is_followed_up_to_exactly_its_timeout_and_keeps_its_age_across_a_clock_restart():
    inp = CommandInput(LIMITS, timeout_s=0.5)
    inp.receive(0.4, 0.0, now_s=0.0)
    assert inp.current(0.5 + 1e-9) == VelocityCommand(0.4, 0.0), "the float tolerance of sim times"
    inp.receive(0.7, 0.2, now_s=10.0)
    inp.restart_clock(10.2)
    assert inp.current(0.3) == VelocityCommand(0.7, 0.2), "0.5 s old"
    assert inp.current(0.31) == STOP


@pytest.mark.parametrize("field, good, bad, message", [
    ("max_forward_mps", (1.5, 1e-9), (0.0, 2.0, math.inf, math.nan), "max_forward_mps must be in (0, 1.5], got {}"),
    ("max_yaw_rate_radps", (1.0, 1e-9), (0.0, 1.5, math.inf, -0.5), "max_yaw_rate_radps must be in (0, 1.0], got {}"),
])
def test_command_limits_accept_their_documented_range_only(field, good, bad, message):
    for value in good:
        assert getattr(CommandLimits(**{field: value}), field) == value
    for value in bad:
        with pytest.raises(ValueError) as info:
            CommandLimits(**{field: value})
        assert str(info.value) == message.format(repr(value))


def test_training_commands_are_seeded_and_within_range():
    def draws(seed):
        sampler = CommandSampler(CommandSampling(), LIMITS, seed)
        return [sampler.draw() for _ in range(400)], [sampler.next_change_s(0.0) for _ in range(50)]

    commands, changes = draws(7)
    assert draws(7) == (commands, changes) and draws(8)[0] != commands
    assert all(0.0 <= c.forward_mps <= 1.0 and abs(c.yaw_rate_radps) <= 0.5 for c in commands)
    stops = sum(c.is_stop for c in commands) / len(commands)
    straight = sum(c.yaw_rate_radps == 0.0 and not c.is_stop for c in commands) / len(commands)
    assert 0.08 < stops < 0.25 and 0.25 < straight < 0.55
    assert min(changes) >= CommandSampling().min_change_interval_s


def test_schedules():
    assert schedule_duration_s(FIXED_SCHEDULE) == 40.0
    assert command_at(FIXED_SCHEDULE, 0.0) == (0, VelocityCommand(0.3, 0.0))
    assert command_at(FIXED_SCHEDULE, 15.0) == (3, VelocityCommand(0.5, 0.3))
    assert command_at(FIXED_SCHEDULE, 25.0)[1] == STOP and command_at(FIXED_SCHEDULE, 99.0)[0] == 6
    random = random_schedule(3, 20.0)
    assert random == random_schedule(3, 20.0) and schedule_duration_s(random) == pytest.approx(20.0)


def test_heading_reference_holds_the_heading_a_straight_began_with_and_follows_turns_and_stops():
    ref = HeadingReference()
    ref.reset(0.2)
    straight = VelocityCommand(0.5, 0.0)
    assert ref.update(straight, 0.25, 0.05) == pytest.approx(0.05), "held from the reset"
    assert ref.update(straight, 0.18, 0.05) == pytest.approx(-0.02) and ref.error(0.3) == pytest.approx(0.1)
    assert ref.update(VelocityCommand(0.5, 0.4), 0.5, 0.05) == 0.0 and ref.reference_rad == 0.5, "a turn: followed"
    assert ref.update(VelocityCommand(0.5, 0.4), 0.6, 0.05) == 0.0
    assert ref.update(straight, 0.62, 0.05) == pytest.approx(0.02), "a new straight holds the heading it began with"
    assert ref.update(STOP, 1.0, 0.05) == 0.0 and ref.reference_rad == 1.0
    assert ref.update(straight, 1.01, 0.05) == pytest.approx(0.01)
    ref.reset(3.1)
    assert ref.error(-3.1) == pytest.approx(2 * math.pi - 6.2), "wrapped"


# --------------------------------------------------------------------- reward
def sample(x=0.0, y=0.0, yaw=0.0, roll=0.0, pitch=0.0, feet=(0.0, 0.0, 0.0, 0.0)):
    return RewardSample(x, roll, pitch, np.array(feet, dtype=float), y, yaw)


def test_body_velocity_is_along_the_mean_heading():
    v, w = body_velocity(sample(yaw=math.pi / 2), sample(y=0.05, yaw=math.pi / 2 + 0.01), 0.05)
    assert v == pytest.approx(0.05 * math.cos(0.005) / 0.05) and w == pytest.approx(0.2)
    v, _ = body_velocity(sample(yaw=math.pi), sample(x=-0.03, yaw=math.pi), 0.05)
    assert v == pytest.approx(0.6), "walking along -x while facing -x is forward"


def test_command_reward_terms_at_known_inputs_and_the_weighted_total():
    cfg, paper = CommandRewardConfig(), RewardConfig()
    start = sample(feet=(0.0, 0.0, 0.0, 0.0))
    end = sample(x=0.03, yaw=0.01, roll=0.01, pitch=-0.02, feet=(0.1, 0.0, 0.0, 0.0))
    t = compute_command_reward(start, end, 0.5, 0.3, 0.05, cfg, paper)
    assert t.forward_speed_mps == pytest.approx(0.6 * math.cos(0.005)) and t.yaw_rate_radps == pytest.approx(0.2)
    assert t.r_track_forward == pytest.approx(math.exp(-((t.forward_speed_mps - 0.5) / cfg.forward_sigma_mps) ** 2))
    assert t.r_track_yaw == pytest.approx(math.exp(-(0.1 / cfg.yaw_sigma_radps) ** 2))
    assert t.r_roll == pytest.approx((0.05 - 0.01) * 20) and t.r_pitch == pytest.approx((0.05 - 0.02) * 20)
    assert t.r_step == step_term(0.1, paper) == pytest.approx(0.6)
    assert t.r_total == pytest.approx(cfg.k_track_forward * t.r_track_forward + cfg.k_track_yaw * t.r_track_yaw
                                      + paper.k_stability * (t.r_roll + t.r_pitch) + paper.k_step * t.r_step)
    exact = compute_command_reward(start, end, t.forward_speed_mps, 0.2, 0.05, cfg, paper)
    assert exact.r_track_forward == pytest.approx(1.0) and exact.r_track_yaw == pytest.approx(1.0)


def test_heading_hold_moves_the_yaw_rate_target_against_the_heading_error_within_its_limit():
    start, end = sample(), sample(x=0.03, yaw=0.01)  # yaw rate 0.2 rad/s
    off = compute_command_reward(start, end, 0.5, 0.0, 0.05, CommandRewardConfig(), RewardConfig(), 0.05)
    assert off.r_track_yaw == pytest.approx(math.exp(-(0.2 / 0.3) ** 2)), "off by default"
    cfg = CommandRewardConfig(heading_gain_per_s=2.0, heading_max_correction_radps=0.2)
    held = compute_command_reward(start, end, 0.5, 0.0, 0.05, cfg, RewardConfig(), 0.05)
    assert held.r_track_yaw == pytest.approx(math.exp(-((0.2 + 0.1) / cfg.yaw_sigma_radps) ** 2))
    turned_back = compute_command_reward(start, end, 0.5, 0.0, 0.05, cfg, RewardConfig(), -0.1)
    assert turned_back.r_track_yaw == pytest.approx(1.0), "turning back towards the heading is what it asks for"
    far = compute_command_reward(start, end, 0.5, 0.0, 0.05, cfg, RewardConfig(), -3.0)
    assert far.r_track_yaw == pytest.approx(1.0), "at most heading_max_correction_radps"
    with pytest.raises(ValueError):
        CommandRewardConfig(heading_gain_per_s=-1.0)


def test_under_a_stop_command_standing_still_is_not_penalised_by_the_stride_term():
    still = compute_command_reward(sample(), sample(), 0.0, 0.0, 0.05)
    assert still.r_step == 0.0 and still.r_track_forward == 1.0 and still.r_track_yaw == 1.0
    walking = compute_command_reward(sample(), sample(), 0.5, 0.0, 0.05)
    assert walking.r_step == RewardConfig().stride_penalty, "while walking is asked for, the paper's stride term applies"
    on = compute_command_reward(sample(), sample(), 0.0, 0.0, 0.05, CommandRewardConfig(step_when_stopped=True))
    assert on.r_step == RewardConfig().stride_penalty


# --------------------------------------------------------------------- steering gait
def test_steering_map_turns_with_the_stride_difference_and_stops_with_the_feet_down():
    acts = SteeringActions(TrotConfig(), SteeringConfig(), 0.05)
    c = acts.config
    acts.set_command(VelocityCommand(0.5, 0.04))  # below turn_min_yaw_rate_radps: the trot's map
    for _ in range(20):
        acts.targets(acts.NO_CORRECTION)
    stride, diff = acts.open_loop(VelocityCommand(0.5, 0.04))
    assert stride == pytest.approx((0.5 - c.speed_at_zero_stride_mps) / c.speed_per_stride_mps_per_m)
    assert diff == pytest.approx(0.01) and acts.stride_m == pytest.approx(stride) and acts.stride_difference_m == pytest.approx(diff)
    assert acts.swing_scale == 1.0 and acts.bound_mix == 0.0
    acts.targets(8)  # + stride, + turn
    assert acts.stride_m == pytest.approx(stride + c.stride_correction_m)
    assert acts.stride_difference_m == pytest.approx(diff + c.turn_correction_m)
    assert acts.open_loop(VelocityCommand(0.5, 0.049))[1] == pytest.approx(0.049 / c.yaw_rate_per_difference_radps_per_m)
    acts.set_command(STOP)
    for _ in range(20):
        final = acts.targets(0)
    assert acts.stride_m == 0.0 and acts.stride_difference_m == 0.0 and acts.swing_scale == 0.0
    from dog_common.robots import BIONIC_DOG as robot

    stance = np.array([robot.kinematics.ik_planar(TrotConfig().foot_x_offset_m, -TrotConfig().stance_height_m)] * 4).ravel()
    np.testing.assert_allclose(final, stance, atol=1e-12)
    assert acts.trot_action(0) == 4 and acts.decode(4) == (0, 0)


def test_a_turn_command_walks_the_bound_and_a_straight_one_trots_again():
    assert not SteeringActions(TrotConfig(), SteeringConfig(), 0.05).turning(VelocityCommand(0.5, 0.3)), "bound off by default"
    with pytest.raises(ValueError, match="turn_gait"):
        SteeringConfig(turn_gait="gallop")
    acts = SteeringActions(TrotConfig(), SteeringConfig(turn_gait="bound"), 0.05)
    c = acts.config
    turn = VelocityCommand(0.5, -0.3)
    assert acts.turning(turn) and not acts.turning(VelocityCommand(0.5, 0.0)) and not acts.turning(STOP)
    assert acts.open_loop(turn) == (c.bound_stride_m, pytest.approx(-0.3 / c.bound_yaw_rate_per_difference_radps_per_m))
    limited = SteeringActions(TrotConfig(), SteeringConfig(turn_gait="bound", bound_max_difference_m=0.05), 0.05)
    assert limited.open_loop(VelocityCommand(0.0, 0.5))[1] == 0.05, "the bound's turn is limited"
    settle = round(c.gait_change_stand_s / 0.05)
    acts.set_command(VelocityCommand(0.9, 0.0))
    for _ in range(20):
        acts.targets(acts.NO_CORRECTION)
    assert acts.bound_mix == 0.0 and acts.swing_scale == 1.0 and acts.stride_m > 0.15, "a fast trot"
    acts.set_command(turn)
    trace = []
    for _ in range(60):
        targets = acts.targets(acts.NO_CORRECTION)
        trace.append((acts.bound_mix, acts.swing_scale, acts.stride_m))
    switch = next(i for i, (mix, _, _) in enumerate(trace) if mix == 1.0)
    assert trace[switch - 1][2] == 0.0 and trace[switch][1:] == (0.0, 0.0), "the gait changes standing"
    assert all(mix == 0.0 for mix, _, _ in trace[:switch]) and all(mix == 1.0 for mix, _, _ in trace[switch:])
    assert np.diff([stride for _, _, stride in trace[:switch]]).min() >= -c.gait_change_stride_change_m - 1e-12, "gently"
    assert all(t[1:] == (0.0, 0.0) for t in trace[switch:switch + settle + 1]), "and stands gait_change_stand_s"
    assert trace[switch + settle + 1][1] > 0.0 and trace[-1][1:] == (1.0, pytest.approx(c.bound_stride_m))
    # Standing, the two gaits' targets are the same, so the change itself moves no joint.
    for phase in np.linspace(0.0, 1.0, 7, endpoint=False):
        assert np.array_equal(steering_targets(phase, 0.0, 0.0, 0.0, TrotConfig(), 0.0),
                              steering_targets(phase, 0.0, 0.0, 0.0, TrotConfig(), 1.0))
    # In the bound the two front legs (fl, fr) share their angles, and so do the hind ones.
    fl, fr, hl, hr = (targets[3 * i:3 * i + 3] for i in range(4))
    assert np.allclose(fl[1:], fr[1:], atol=0.2) and not np.allclose(fl, hl)
    before = acts.stride_difference_m
    acts.targets(5)  # 0 stride, + turn
    assert acts.stride_difference_m == pytest.approx(before + c.bound_turn_correction_m)
    phase = acts.phase
    acts.targets(4)
    assert (acts.phase - phase) % 1.0 == pytest.approx(c.bound_frequency_hz * 0.05), "the bound's own frequency"
    acts.set_command(VelocityCommand(0.6, 0.0))
    mixes = []
    for _ in range(60):
        acts.targets(4)
        mixes.append(acts.bound_mix)
    assert mixes[0] == 1.0 and mixes[-1] == 0.0 and acts.swing_scale == 1.0, "back to the trot, through a stand"


def test_a_stop_damps_the_stand_with_the_measured_joint_velocities_and_walking_ignores_them():
    qd = np.linspace(-2.0, 2.0, 12)

    def run(config, commands, velocities):
        acts = SteeringActions(TrotConfig(), config, 0.05)
        out = []
        for command in commands:
            acts.set_command(command)
            acts.set_joint_velocities(velocities)
            out.append((acts.targets(acts.NO_CORRECTION), acts.swing_scale))
        return out

    config = SteeringConfig(turn_gait="bound")
    commands = [VelocityCommand(0.6, 0.0)] * 20 + [STOP] * 30
    damped, plain = run(config, commands, qd), run(config, commands, None)
    for command, (a, swing), (b, _) in zip(commands, damped, plain):
        np.testing.assert_allclose(a - b, -config.stand_damping_s * (1.0 - swing) * qd if command.is_stop else 0.0, atol=1e-12)
    assert damped[-1][1] == 0.0 and not np.allclose(damped[-1][0], plain[-1][0]), "the stand is damped"
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(damped[:20], plain[:20])), "walking is not"
    off = run(SteeringConfig(turn_gait="bound", stand_damping_s=0.0), commands, qd)
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(off, plain))
    # A gait change's stand (a turn after a straight walk) is not damped: damped there, the dog fell more often.
    change = [VelocityCommand(0.6, 0.0)] * 20 + [VelocityCommand(0.5, 0.3)] * 30
    assert all(np.array_equal(a, b) for (a, _), (b, _) in zip(run(config, change, qd), run(config, change, None)))
    for bad in (-0.01, 0.07, math.nan):
        with pytest.raises(ValueError, match="stand_damping_s"):
            SteeringConfig(stand_damping_s=bad)


def _leg_heights(targets):
    from dog_common.robots import BIONIC_DOG as robot

    return np.array([robot.kinematics.fk_planar(*targets[3 * i:3 * i + 3])[1] for i in range(4)])


def test_the_roll_reflex_lengthens_the_low_sides_legs_while_trotting_only():
    from dog_common.robots import BIONIC_DOG as robot

    config = SteeringConfig(turn_gait="bound")
    rolled, level = SteeringActions(TrotConfig(), config, 0.05), SteeringActions(TrotConfig(), config, 0.05)
    right = np.array([leg[1] == "r" for leg in robot.leg_names])

    def step(command, roll_rad):
        rolled.set_command(command)
        level.set_command(command)
        rolled.set_roll(roll_rad)
        return _leg_heights(rolled.targets(4)) - _leg_heights(level.targets(4))

    for _ in range(10):
        step(VelocityCommand(0.6, 0.0), 0.0)
    dz = step(VelocityCommand(0.6, 0.0), 0.1)  # rolled right side down: the right feet reach lower
    np.testing.assert_allclose(dz[right], -config.roll_gain_m_per_rad * 0.1, atol=1e-9)
    np.testing.assert_allclose(dz[~right], config.roll_gain_m_per_rad * 0.1, atol=1e-9)
    np.testing.assert_allclose(step(VelocityCommand(0.6, 0.0), -1.0)[right], config.max_leg_extension_m, atol=1e-9)
    for _ in range(60):
        dz = step(VelocityCommand(0.5, 0.3), 0.1)
    assert rolled.bound_mix == 1.0 and np.allclose(dz, 0.0), "not in the bound"
    for _ in range(30):
        dz = step(STOP, 0.1)
    assert rolled.swing_scale == 0.0 and np.allclose(dz, 0.0), "nor in the stand"
    off = SteeringActions(TrotConfig(), SteeringConfig(roll_gain_m_per_rad=0.0), 0.05)
    plain = SteeringActions(TrotConfig(), SteeringConfig(), 0.05)
    for _ in range(10):
        off.set_command(VelocityCommand(0.6, 0.0))
        plain.set_command(VelocityCommand(0.6, 0.0))
        off.set_roll(0.2)
        assert np.array_equal(off.targets(4), plain.targets(4)), "gain 0 switches it off"
    for name in ("roll_gain_m_per_rad", "bound_heading_gain_m_per_rad", "bound_yaw_rate_gain_m_per_radps"):
        with pytest.raises(ValueError, match=f"{name} must be >= 0"):
            SteeringConfig(**{name: -0.1})


def test_a_positive_roll_puts_the_right_feet_lower():
    """The sign the roll reflex relies on: roll about the body's forward axis, right side down when positive."""
    from dog_common.robots import BIONIC_DOG as robot

    env = command_env(episode_s=1.0)
    env.reset(seed=0)
    p = env.physics
    p.data.qpos[3:7] = math.cos(0.05), math.sin(0.05), 0.0, 0.0  # roll +0.1 rad
    import mujoco

    mujoco.mj_forward(p.model, p.data)
    z = p.foot_positions_world_m[:, 2]
    right = np.array([leg[1] == "r" for leg in robot.leg_names])
    assert p.rpy_rad[0] == pytest.approx(0.1) and z[right].max() < z[~right].min()


def test_the_bounds_heading_loop_turns_harder_when_the_dog_lags_the_command_and_less_when_it_leads():
    turn = VelocityCommand(0.5, 0.3)

    def half_differences(config, yaw_of_time):
        acts = SteeringActions(TrotConfig(), config, 0.05)
        out = []
        for i in range(80):
            acts.set_command(turn)
            if yaw_of_time is not None:
                acts.set_yaw(yaw_of_time(0.05 * i))
            acts.targets(4)
            if acts.bound_mix == 1.0 and acts.swing_scale == 1.0:
                out.append(acts.stride_difference_m)
        return np.array(out)

    config = SteeringConfig(turn_gait="bound")
    mapped = SteeringActions(TrotConfig(), config, 0.05).open_loop(turn)[1]
    lagging = half_differences(config, lambda t: 0.0)
    leading = half_differences(config, lambda t: 2.0 * 0.3 * t)
    exact = half_differences(config, lambda t: 0.3 * t)
    assert lagging[-1] > mapped + 0.02 and leading[-1] < mapped - 0.01, (lagging[-1], leading[-1], mapped)
    assert np.all(lagging <= config.bound_max_difference_m + 1e-12), "within the bound's limit"
    assert np.allclose(exact[-10:], mapped, atol=0.005), "on course: the map"
    assert np.allclose(half_differences(config, None)[-10:], mapped), "no yaw measured: the map"
    off = SteeringConfig(turn_gait="bound", bound_heading_gain_m_per_rad=0.0, bound_yaw_rate_gain_m_per_radps=0.0)
    assert np.allclose(half_differences(off, lambda t: 0.0)[-10:], mapped), "gains 0: the map"
    # The yaw is unwrapped: crossing ±pi (at 1.8 s, in the bound) is no jump of 2 pi in the heading error.
    wrapped = half_differences(config, lambda t: math.remainder(2.6 + 0.3 * t, 2.0 * math.pi))
    assert np.allclose(wrapped[-10:], mapped, atol=0.005)


def test_a_policy_trained_before_the_maps_feedback_keeps_it_off():
    import dataclasses

    from dog_learning import checkpoint as ckpt
    from dqn_decision.actions import LEGACY_STEERING
    from dog_learning.env import EnvConfig

    fresh = ckpt.policy_contract(EnvConfig(task="command", action_set="steering", observation="command",
                                           steering=SteeringConfig(turn_gait="bound")))
    assert ckpt.env_config_for(fresh).steering == SteeringConfig(turn_gait="bound"), "a new one keeps its values"
    older = dataclasses.replace(fresh, steering={k: v for k, v in fresh.steering.items() if k not in LEGACY_STEERING})
    steering = ckpt.env_config_for(older).steering
    assert all(getattr(steering, name) == value == 0.0 for name, value in LEGACY_STEERING.items())
    assert steering == SteeringConfig(turn_gait="bound", **LEGACY_STEERING)


@pytest.mark.parametrize("policy, gait", [("steering", "trot"), ("steering_bound", "bound")])
def test_the_decision_node_runs_either_open_loop_steering_map(policy, gait):
    from dog_learning.env import EnvConfig
    from dqn_decision.node_config import resolve_policy
    from dqn_decision.node_config import DecisionNodeConfig

    greedy, env_config = resolve_policy(DecisionNodeConfig(policy=policy), EnvConfig())
    assert greedy is None and (env_config.task, env_config.action_set, env_config.observation) == (
        "command", "steering", "command")
    assert env_config.steering.turn_gait == gait


# --------------------------------------------------------------------- env
def test_command_env_passes_the_gymnasium_checker_and_is_deterministic():
    from gymnasium.utils.env_checker import check_env

    env = command_env(episode_s=2.0)
    check_env(env, skip_render_check=True)

    def rollout(seed):
        obs, info = env.reset(seed=seed)
        rows = [obs]
        for i in range(40):
            obs, reward, terminated, truncated, info = env.step(i % 9)
            rows.append(np.append(obs, [reward, info["command_forward_mps"], info["command_yaw_rate_radps"]]))
            if terminated or truncated:
                break
        return rows

    a, b = rollout(5), rollout(5)
    assert all(np.array_equal(x, y) for x, y in zip(a, b)) and len(a) == len(b)
    assert env.observation_space.shape == (61,) and env.action_space.n == 9


def test_command_env_follows_a_schedule_and_reports_every_term():
    env = command_env(episode_s=5.0)
    schedule = (Segment("a", 2.0, VelocityCommand(0.6, 0.0)), Segment("b", 3.0, STOP))
    obs, _ = env.reset(seed=1, options={"schedule": schedule})
    assert obs[-3:-1].tolist() == pytest.approx([0.6, 0.0])
    seen = []
    while True:
        obs, reward, terminated, truncated, info = env.step(4)
        cfg, paper = env.config.command_reward, env.config.reward
        assert reward == pytest.approx(cfg.k_track_forward * info["r_track_forward"] + cfg.k_track_yaw * info["r_track_yaw"]
                                       + paper.k_stability * (info["r_roll"] + info["r_pitch"]) + paper.k_step * info["r_step"])
        seen.append((info["time_s"], info["command_forward_mps"], info["forward_speed_mps"]))
        if terminated or truncated:
            break
    commands = {round(c, 3) for t, c, _ in seen if t <= 2.0 + 1e-9}
    assert commands == {0.6} and {c for t, c, _ in seen if t > 2.05} == {0.0}
    assert max(abs(v) for t, _, v in seen if t > 4.5) < 0.05, "stopped by the end of the stop segment"


def test_the_forward_task_is_unchanged_by_the_command_fields():
    from dog_learning.env import BionicDogEnv, EnvConfig

    with pytest.raises(ValueError, match="command task"):
        EnvConfig(task="command")
    with pytest.raises(ValueError, match="command task"):
        EnvConfig(action_set="steering", observation="command")
    env = BionicDogEnv(EnvConfig(observation="extended"))
    obs, _ = env.reset(seed=0)
    assert obs.shape == (56,) and "command_forward_mps" not in env.step(0)[4]


# --------------------------------------------------------------------- metrics
def synthetic_trace(schedule, speed_error=0.0, yaw_error=0.0, lateral_mps=0.0, stop_after_s=0.5, dt=0.05):
    """A dog that follows `schedule` with given errors, walking along +x, and stops `stop_after_s` into a stop."""
    rows, x, y, yaw, t = [], 0.0, 0.0, 0.0, 0.0
    for seg in schedule:
        for k in range(round(seg.duration_s / dt)):
            t += dt
            c = seg.command
            if c.is_stop:
                v = 0.3 if (k + 1) * dt <= stop_after_s + 1e-9 else 0.0
            else:
                v = c.forward_mps + speed_error
            w = c.yaw_rate_radps + (yaw_error if c.yaw_rate_radps else 0.0)
            yaw += w * dt
            x, y = x + v * dt * math.cos(yaw), y + v * dt * math.sin(yaw) + lateral_mps * dt
            rows.append((t, c.forward_mps, c.yaw_rate_radps, v, w, x, y, yaw, 0.01, -0.02))
    return np.array(rows)


def test_tracking_metrics_on_a_synthetic_trace():
    assert len(TRACE_FIELDS) == 10
    schedule = (Segment("straight", 10.0, VelocityCommand(0.5, 0.0)), Segment("turn", 5.0, VelocityCommand(0.5, 0.3)),
                Segment("stop", 5.0, STOP))
    trace = synthetic_trace(schedule, speed_error=0.04, yaw_error=-0.02, lateral_mps=0.01)
    straight, turn, stop = schedule_metrics(trace, schedule, 0.05)
    assert straight.speed_mean_mps == pytest.approx(0.54) and straight.speed_error_mean_mps == pytest.approx(0.04)
    assert straight.speed_rmse_mps == pytest.approx(0.04)
    # 0.01 m/s sideways for 10 s over 5.4 m walked: 0.1 m, i.e. 0.185 m per 10 m.
    assert straight.drift_per_10m_m == pytest.approx(0.1 / math.hypot(5.4, 0.1) * 10, rel=1e-3)
    assert math.isnan(turn.drift_per_10m_m) and turn.yaw_rate_error_mean_radps == pytest.approx(-0.02)
    assert stop.time_to_stop_s == pytest.approx(0.5) and stop.standing_pitch_p95_rad == pytest.approx(0.02)
    assert (straight.roll_p95_rad, straight.pitch_p95_rad) == (pytest.approx(0.01), pytest.approx(0.02))
    never = segment_metrics(synthetic_trace(schedule, stop_after_s=99.0), schedule[2], 15.0, 20.0, 0.05)
    assert math.isnan(never.time_to_stop_s)


def test_the_command_figure_is_drawn_from_traces(tmp_path):
    from dog_learning.report import command_figure

    trace = synthetic_trace(FIXED_SCHEDULE[:2])
    path = command_figure(trace, trace[:50], tmp_path)
    assert path.name == "command_tracking.png" and path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_training_commands_cover_the_limits_in_millimetre_steps():
    limits = CommandLimits(max_forward_mps=0.6, max_yaw_rate_radps=0.4)
    sampling = CommandSampling(turn_in_place_probability=0.3)
    sampler = CommandSampler(sampling, limits, 11)
    commands = [sampler.draw() for _ in range(600)]
    walking = [c for c in commands if not c.is_stop]
    forward = [c.forward_mps for c in walking if c.forward_mps != 0.0]
    yaws = [c.yaw_rate_radps for c in walking if c.yaw_rate_radps != 0.0]
    assert all(round(v, 3) == v for c in commands for v in c), "commands are rounded to 1e-3"
    assert any(round(v, 2) != v for v in forward) and any(round(v, 2) != v for v in yaws)
    assert 0.2 <= min(forward) < 0.22 and 0.58 < max(forward) <= 0.6, "forward speeds span [min_forward_mps, max]"
    assert -0.4 <= min(yaws) < -0.38 and 0.38 < max(yaws) <= 0.4, "yaw rates span ±max_yaw_rate_radps"
    in_place = [c for c in walking if c.forward_mps == 0.0]
    assert in_place and all(c.yaw_rate_radps != 0.0 for c in in_place), "turns on the spot have a yaw rate"
    assert all(type(v) is float for c in commands for v in c)


@pytest.mark.parametrize("field, value", [
    ("stop_probability", -0.01), ("stop_probability", 1.01), ("straight_probability", -0.01),
    ("straight_probability", 1.01), ("turn_in_place_probability", -0.01), ("turn_in_place_probability", 1.01),
])
def test_command_sampling_refuses_probabilities_outside_0_1(field, value):
    with pytest.raises(ValueError, match=rf"^{field} must be in \[0, 1\], got {value}$"):
        CommandSampling(**{field: value})
    for edge in (0.0, 1.0):
        assert getattr(CommandSampling(**{field: edge}), field) == edge


def test_command_sampling_refuses_bad_speeds_and_intervals():
    message = r"^need 0 <= min_forward_mps <= 1 and 0 < min_change_interval_s <= mean_change_interval_s$"
    for bad in ({"min_forward_mps": -0.01}, {"min_forward_mps": 1.01}, {"min_change_interval_s": 0.0},
                {"min_change_interval_s": 4.01}):
        with pytest.raises(ValueError, match=message):
            CommandSampling(**bad)
    for good in ({"min_forward_mps": 0.0}, {"min_forward_mps": 1.0}, {"min_change_interval_s": 4.0}):
        CommandSampling(**good)
    s = CommandSampling()
    assert (s.stop_probability, s.straight_probability, s.min_forward_mps, s.turn_in_place_probability,
            s.mean_change_interval_s, s.min_change_interval_s) == (0.15, 0.45, 0.2, 0.05, 4.0, 1.5)


def test_command_changes_wait_at_least_the_minimum_and_average_the_mean():
    sampler = CommandSampler(CommandSampling(mean_change_interval_s=3.0, min_change_interval_s=0.5), LIMITS, 2)
    gaps = [sampler.next_change_s(100.0) - 100.0 for _ in range(2000)]
    assert min(gaps) == 0.5 and 2.9 < float(np.mean(gaps)) < 3.3


def test_random_schedules_change_on_the_grid_and_label_their_commands():
    for seed in range(4):
        schedule = random_schedule(seed, 30.0212345)
        assert schedule == random_schedule(seed, 30.0212345, grid_s=0.05), "the default grid is 0.05 s"
        ends = np.cumsum([seg.duration_s for seg in schedule])
        assert ends[-1] == pytest.approx(30.0212345, abs=1e-6) and len(schedule) >= 5
        assert np.allclose(ends[:-1] / 0.05, np.round(ends[:-1] / 0.05), atol=1e-6), "changes fall on the grid"
        assert all(seg.duration_s >= 1.5 - 0.025 for seg in schedule[:-1])
        assert all(round(seg.duration_s, 6) == seg.duration_s for seg in schedule), "durations in µs"
        for seg in schedule:
            assert isinstance(seg.command, VelocityCommand)
            if seg.command.is_stop:
                assert seg.label == "stop"
            else:
                assert seg.label == f"v {seg.command.forward_mps:.2f} w {seg.command.yaw_rate_radps:+.2f}"
    labels = {seg.label for seed in range(8) for seg in random_schedule(seed, 60.0)}
    assert "stop" in labels and any(" w -" in label for label in labels)
    assert any(" w +0.00" in label for label in labels)
    coarse = random_schedule(1, 20.0, grid_s=1.0)
    assert all(seg.duration_s == int(seg.duration_s) for seg in coarse) and schedule_duration_s(coarse) == 20.0
    assert random_schedule(1, 0.0) == () == random_schedule(1, 1e-9), "no segment within 1e-9 of the end"
    assert schedule_duration_s(random_schedule(1, 0.01)) == pytest.approx(0.01)


def test_a_schedule_goes_on_with_its_last_command_and_changes_within_1e_9_of_a_boundary():
    schedule = tuple(Segment(f"s{i}", 1.0, VelocityCommand(0.1 * (i + 1), 0.0)) for i in range(3))
    assert command_at(schedule, 99.0) == (2, schedule[2].command), "after the end: the last command"
    assert command_at(schedule, 1.0 - 2e-9) == (0, VelocityCommand(0.1, 0.0))
    assert command_at(schedule, 1.0 - 1e-9) == (1, VelocityCommand(0.2, 0.0)), "within 1e-9 of a change: past it"
    assert command_at(schedule, 2.5) == (2, schedule[2].command)
