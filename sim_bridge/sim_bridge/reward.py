"""The paper's reward (forward progress, roll and pitch stability, stride regularity) and its velocity-command
variant (velocity tracking instead of forward progress); no ROS."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dog_common.robots import BIONIC_DOG


@dataclass(frozen=True)
class RewardConfig:
    """Weights and thresholds of r_total = k1·r_forward + k2·(r_roll + r_pitch) + k3·r_step."""

    k_forward: float = 0.4
    """k1: weight of the forward-progress term."""
    k_stability: float = 0.2
    """k2: weight of the roll and pitch terms."""
    k_step: float = 0.1
    """k3: weight of the stride-regularity term."""
    forward_scale: float = 3.0
    """r_forward = forward_scale · Δx (m)."""
    angle_threshold_rad: float = 0.05
    """|Δθ| up to this earns (threshold − |Δθ|)·angle_scale, beyond it the angle penalty."""
    angle_scale: float = 20.0
    """Slope of the roll/pitch reward inside the threshold."""
    angle_penalty: float = -1.0
    """Roll/pitch term when |Δθ| exceeds the threshold."""
    stride_min_m: float = BIONIC_DOG.stride_band_m[0]
    """Lower end of the rewarded stride band."""
    stride_max_m: float = BIONIC_DOG.stride_band_m[1]
    """Upper end of the rewarded stride band."""
    stride_scale: float = 6.0
    """r_step = stride_scale · Δq inside the band."""
    stride_penalty: float = -1.0
    """r_step outside the band."""

    def __post_init__(self) -> None:
        for name, value in self.__dict__.items():
            if not math.isfinite(value):
                raise ValueError(f"RewardConfig.{name} must be finite, got {value!r}")
        if self.angle_threshold_rad <= 0:
            raise ValueError("angle_threshold_rad must be > 0")
        if not 0 <= self.stride_min_m <= self.stride_max_m:
            raise ValueError("need 0 <= stride_min_m <= stride_max_m")


class RewardSample(NamedTuple):
    """What the reward needs of the dog at one instant."""

    torso_x_m: float
    roll_rad: float
    pitch_rad: float
    foot_x_m: np.ndarray
    """World-frame x of each toe, in leg order."""
    torso_y_m: float = 0.0
    yaw_rad: float = 0.0


class RewardTerms(NamedTuple):
    """The reward of one decision period, each term unweighted, plus the quantities behind them."""

    r_forward: float
    r_roll: float
    r_pitch: float
    r_step: float
    r_total: float
    dx_m: float
    droll_rad: float
    dpitch_rad: float
    stride_m: float


TERM_NAMES = ("r_forward", "r_roll", "r_pitch", "r_step", "r_total")
"""The labelled reward terms, in the order they are published."""


def angle_term(delta_rad: float, config: RewardConfig) -> float:
    """r_roll / r_pitch for an angle change of `delta_rad` over one decision period."""
    magnitude = abs(delta_rad)
    if magnitude <= config.angle_threshold_rad:
        return (config.angle_threshold_rad - magnitude) * config.angle_scale
    return config.angle_penalty


def step_term(stride_m: float, config: RewardConfig) -> float:
    """r_step for a stride of `stride_m`."""
    if config.stride_min_m <= stride_m <= config.stride_max_m:
        return stride_m * config.stride_scale
    return config.stride_penalty


def total_reward(r_forward: float, r_roll: float, r_pitch: float, r_step: float, config: RewardConfig) -> float:
    """The weighted sum k1·r_forward + k2·(r_roll + r_pitch) + k3·r_step."""
    return config.k_forward * r_forward + config.k_stability * (r_roll + r_pitch) + config.k_step * r_step


def wrap_angle(angle_rad: float) -> float:
    """Angle wrapped to [−π, π)."""
    return (angle_rad + math.pi) % (2.0 * math.pi) - math.pi


def stride_length(start: RewardSample, end: RewardSample) -> float:
    """Δq: the largest forward world-frame displacement of any toe over the decision period (m)."""
    return float((np.asarray(end.foot_x_m) - np.asarray(start.foot_x_m)).max())


def compute_reward(start: RewardSample, end: RewardSample, config: RewardConfig = RewardConfig()) -> RewardTerms:
    """The paper's reward for the decision period from `start` to `end`."""
    dx = end.torso_x_m - start.torso_x_m
    droll = wrap_angle(end.roll_rad - start.roll_rad)
    dpitch = wrap_angle(end.pitch_rad - start.pitch_rad)
    stride = stride_length(start, end)
    r_forward = config.forward_scale * dx
    r_roll = angle_term(droll, config)
    r_pitch = angle_term(dpitch, config)
    r_step = step_term(stride, config)
    total = total_reward(r_forward, r_roll, r_pitch, r_step, config)
    return RewardTerms(r_forward, r_roll, r_pitch, r_step, total, dx, droll, dpitch, stride)


def sample_physics(physics) -> RewardSample:
    """The reward sample of a DogPhysics (or anything with the same read-outs)."""
    roll, pitch, _ = physics.rpy_rad
    return RewardSample(float(physics.data.qpos[0]), roll, pitch, physics.foot_positions_world_m[:, 0],
                        float(physics.data.qpos[1]), physics.yaw_rad)


# --------------------------------------------------------------------- velocity-command task
@dataclass(frozen=True)
class CommandRewardConfig:
    """r_total = k_track_forward·r_track_forward + k_track_yaw·r_track_yaw + k2·(r_roll + r_pitch) + k3·r_step.

    The roll, pitch and step terms and k2, k3 are the paper's (RewardConfig); velocity tracking replaces forward
    progress with legged_gym's kernels exp(−error²/σ²).
    """

    k_track_forward: float = 0.4
    """Weight of the forward-speed tracking term (the paper's k1)."""
    k_track_yaw: float = 0.4
    """Weight of the yaw-rate tracking term."""
    forward_sigma_mps: float = 0.1
    """σ of the forward-speed kernel (m/s)."""
    yaw_sigma_radps: float = 0.3
    """σ of the yaw-rate kernel (rad/s)."""
    step_when_stopped: bool = False
    """Whether the paper's stride term also applies under a stop command (off: standing still earns 0 there)."""
    heading_gain_per_s: float = 0.0
    """Heading hold: the yaw-rate target is the command's minus this × the heading error (the commanded yaw rate
    integrated, against the torso's yaw; 0 = off)."""
    heading_max_correction_radps: float = 0.1
    """... by at most this much either way (rad/s)."""

    def __post_init__(self) -> None:
        for name in ("k_track_forward", "k_track_yaw", "forward_sigma_mps", "yaw_sigma_radps", "heading_gain_per_s",
                     "heading_max_correction_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"CommandRewardConfig.{name} must be finite and >= 0, got {value!r}")
        if self.forward_sigma_mps <= 0 or self.yaw_sigma_radps <= 0:
            raise ValueError("the tracking sigmas must be > 0")


class CommandRewardTerms(NamedTuple):
    """The command task's reward of one decision period, each term unweighted, plus the quantities behind them."""

    r_track_forward: float
    r_roll: float
    r_pitch: float
    r_step: float
    r_total: float
    r_track_yaw: float
    forward_speed_mps: float
    yaw_rate_radps: float
    droll_rad: float
    dpitch_rad: float
    stride_m: float


COMMAND_TERM_NAMES = ("r_track_forward", "r_roll", "r_pitch", "r_step", "r_total", "r_track_yaw")
"""The command task's labelled terms, in the order they are published (r_total at the forward task's place)."""


class HeadingReference:
    """The heading the dog should hold: on a straight command (yaw rate 0, forward > 0) the heading it had when the
    straight began; under a stop or a turn command it follows the dog (error 0), so a turn's yaw-rate error does not
    carry over into the next straight."""

    def __init__(self) -> None:
        self.reset(0.0)

    def reset(self, yaw_rad: float) -> None:
        self.reference_rad = self._start_rad = float(yaw_rad)
        self._straight = False

    def update(self, command, yaw_rad: float, dt_s: float) -> float:
        """Advance by one decision period of `command` ending at `yaw_rad`; return the heading error wrap(yaw − reference) (rad)."""
        straight = not command.is_stop and command.yaw_rate_radps == 0.0
        if not straight:
            self.reference_rad = float(yaw_rad)
        elif not self._straight:
            self.reference_rad = self._start_rad  # a straight begins: hold the heading it began with
        self._straight, self._start_rad = straight, float(yaw_rad)
        return wrap_angle(yaw_rad - self.reference_rad)

    def error(self, yaw_rad: float) -> float:
        return wrap_angle(yaw_rad - self.reference_rad)


def body_velocity(start: RewardSample, end: RewardSample, dt_s: float) -> tuple[float, float]:
    """(forward speed along the mean heading (m/s), yaw rate (rad/s)) over a period of `dt_s`."""
    dyaw = wrap_angle(end.yaw_rad - start.yaw_rad)
    heading = start.yaw_rad + 0.5 * dyaw
    dx, dy = end.torso_x_m - start.torso_x_m, end.torso_y_m - start.torso_y_m
    return (dx * math.cos(heading) + dy * math.sin(heading)) / dt_s, dyaw / dt_s


def compute_command_reward(start: RewardSample, end: RewardSample, forward_cmd_mps: float, yaw_cmd_radps: float,
                           dt_s: float, config: CommandRewardConfig = CommandRewardConfig(),
                           paper: RewardConfig = RewardConfig(), heading_error_rad: float = 0.0) -> CommandRewardTerms:
    """The command task's reward for the decision period from `start` to `end` under the given command.

    `heading_error_rad`: the torso's yaw minus the heading reference at `end` (HeadingReference), for heading hold.
    """
    forward, yaw_rate = body_velocity(start, end, dt_s)
    if config.heading_gain_per_s > 0.0:
        limit = config.heading_max_correction_radps
        yaw_cmd_radps -= min(limit, max(-limit, config.heading_gain_per_s * heading_error_rad))
    droll = wrap_angle(end.roll_rad - start.roll_rad)
    dpitch = wrap_angle(end.pitch_rad - start.pitch_rad)
    stride = stride_length(start, end)
    r_forward = math.exp(-((forward - forward_cmd_mps) / config.forward_sigma_mps) ** 2)
    r_yaw = math.exp(-((yaw_rate - yaw_cmd_radps) / config.yaw_sigma_radps) ** 2)
    r_roll, r_pitch = angle_term(droll, paper), angle_term(dpitch, paper)
    stopped = forward_cmd_mps == 0.0 and yaw_cmd_radps == 0.0
    r_step = step_term(stride, paper) if config.step_when_stopped or not stopped else 0.0
    total = (config.k_track_forward * r_forward + config.k_track_yaw * r_yaw
             + paper.k_stability * (r_roll + r_pitch) + paper.k_step * r_step)
    return CommandRewardTerms(r_forward, r_roll, r_pitch, r_step, total, r_yaw, forward, yaw_rate, droll, dpitch, stride)


REWARD_TERM_LABELS = TERM_NAMES + ("fell", "truncated")
"""Entries of reward_terms: the four unweighted terms, the weighted total, then the episode-end flags (0/1)."""
COMMAND_TERM_LABELS = COMMAND_TERM_NAMES[:5] + ("fell", "truncated") + COMMAND_TERM_NAMES[5:]
"""reward_terms of the command task: the same places (r_track_forward first, r_total fifth, the flags), then r_track_yaw."""


@dataclass(frozen=True)
class Task:
    """What a task rewards: its reward's terms and the entries of the reward_terms topic."""

    term_names: tuple[str, ...]
    """The reward's terms, the weighted total among them (RewardTerms / CommandRewardTerms order)."""
    term_labels: tuple[str, ...]
    """Entries of reward_terms (MultiArrayDimension label)."""


TASKS = {
    "forward": Task(TERM_NAMES, REWARD_TERM_LABELS),
    "command": Task(COMMAND_TERM_NAMES, COMMAND_TERM_LABELS),
}
"""forward: walk ahead (the paper's reward, compute_reward); command: follow velocity commands (compute_command_reward)."""

