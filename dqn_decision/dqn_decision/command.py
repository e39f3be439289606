"""Velocity commands for learning and evaluation: per-episode sampling, the heading reference, schedules; no ROS."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from dog_common.command import STOP, CommandLimits, VelocityCommand
from sim_bridge.reward import HeadingReference  # noqa: F401  (re-exported: the env and the node hold one)


@dataclass(frozen=True)
class CommandSampling:
    """How training episodes draw their commands (seeded per episode)."""

    stop_probability: float = 0.15
    """Chance that a drawn command is a stop (0, 0)."""
    straight_probability: float = 0.45
    """Chance that a walking command has zero yaw rate (heading hold)."""
    min_forward_mps: float = 0.2
    """Walking commands draw their speed uniformly from [min_forward_mps, max_forward_mps]."""
    turn_in_place_probability: float = 0.05
    """Chance that a turning command has zero forward speed (a turn on the spot)."""
    mean_change_interval_s: float = 4.0
    """Commands change at exponentially distributed moments with this mean (s)."""
    min_change_interval_s: float = 1.5
    """... but never sooner than this after the previous change (s)."""

    def __post_init__(self) -> None:
        for name in ("stop_probability", "straight_probability", "turn_in_place_probability"):
            if not 0.0 <= getattr(self, name) <= 1.0:
                raise ValueError(f"{name} must be in [0, 1], got {getattr(self, name)!r}")
        if not (0 <= self.min_forward_mps <= 1.0 and 0 < self.min_change_interval_s <= self.mean_change_interval_s):
            raise ValueError("need 0 <= min_forward_mps <= 1 and 0 < min_change_interval_s <= mean_change_interval_s")


class CommandSampler:
    """Draws an episode's commands and the moments they change, from one seed."""

    def __init__(self, sampling: CommandSampling, limits: CommandLimits, seed: int) -> None:
        self.sampling, self.limits = sampling, limits
        self.rng = np.random.default_rng(seed)

    def draw(self) -> VelocityCommand:
        s, rng = self.sampling, self.rng
        if rng.random() < s.stop_probability:
            return STOP
        forward = float(rng.uniform(s.min_forward_mps, self.limits.max_forward_mps))
        if rng.random() < s.straight_probability:
            return VelocityCommand(round(forward, 3), 0.0)
        yaw = float(rng.uniform(-self.limits.max_yaw_rate_radps, self.limits.max_yaw_rate_radps))
        if rng.random() < s.turn_in_place_probability:
            forward = 0.0
        return VelocityCommand(round(forward, 3), round(yaw, 3))

    def next_change_s(self, now_s: float) -> float:
        s = self.sampling
        return now_s + max(s.min_change_interval_s, float(self.rng.exponential(s.mean_change_interval_s)))


class Segment(NamedTuple):
    """One piece of an evaluation schedule."""

    label: str
    duration_s: float
    command: VelocityCommand


FIXED_SCHEDULE = (
    Segment("straight 0.3", 5.0, VelocityCommand(0.3, 0.0)),
    Segment("straight 0.6", 5.0, VelocityCommand(0.6, 0.0)),
    Segment("straight 0.9", 5.0, VelocityCommand(0.9, 0.0)),
    Segment("turn left", 5.0, VelocityCommand(0.5, 0.3)),
    Segment("turn right", 5.0, VelocityCommand(0.5, -0.3)),
    Segment("stop", 10.0, STOP),
    Segment("restart", 5.0, VelocityCommand(0.6, 0.0)),
)
"""dog-eval --commands fixed: 40 s; straight at 0.3 / 0.6 / 0.9 m/s, turns of ±0.3 rad/s at 0.5 m/s, stop, restart."""


def schedule_duration_s(schedule) -> float:
    return float(sum(seg.duration_s for seg in schedule))


def command_at(schedule, time_s: float) -> tuple[int, VelocityCommand]:
    """(segment index, command) of `schedule` at `time_s` (the last segment goes on after its end)."""
    end = 0.0
    for i, seg in enumerate(schedule):
        end += seg.duration_s
        if time_s < end - 1e-9:
            return i, seg.command
    return len(schedule) - 1, schedule[-1].command


def random_schedule(seed: int, duration_s: float, sampling: CommandSampling = CommandSampling(),
                    limits: CommandLimits = CommandLimits(), grid_s: float = 0.05) -> tuple[Segment, ...]:
    """A schedule drawn like the training commands (dog-eval --commands random); changes fall on a grid_s grid."""
    sampler = CommandSampler(sampling, limits, seed)
    segments, now = [], 0.0
    while now < duration_s - 1e-9:
        end = min(duration_s, round(sampler.next_change_s(now) / grid_s) * grid_s)
        command = sampler.draw()
        segments.append(Segment("stop" if command.is_stop else f"v {command.forward_mps:.2f} w {command.yaw_rate_radps:+.2f}",
                                round(end - now, 6), command))
        now = end
    return tuple(segments)
