"""Velocity commands (geometry_msgs/Twist's linear.x and angular.z): limits, validation and the command timeout; no ROS."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple


class VelocityCommand(NamedTuple):
    """What the dog is asked to do: forward speed along its heading and yaw rate (counter-clockwise positive)."""

    forward_mps: float = 0.0
    yaw_rate_radps: float = 0.0

    @property
    def is_stop(self) -> bool:
        return self.forward_mps == 0.0 and self.yaw_rate_radps == 0.0


STOP = VelocityCommand(0.0, 0.0)


class InvalidCommand(ValueError):
    """A command with a non-finite value: rejected whole."""


@dataclass(frozen=True)
class CommandLimits:
    """The command range; values outside it are clamped."""

    max_forward_mps: float = 1.0
    """Largest forward speed (m/s); the smallest is 0 (the dog does not walk backwards)."""
    max_yaw_rate_radps: float = 0.5
    """Largest yaw rate either way (rad/s)."""

    def __post_init__(self) -> None:
        if not (math.isfinite(self.max_forward_mps) and 0 < self.max_forward_mps <= 1.5):
            raise ValueError(f"max_forward_mps must be in (0, 1.5], got {self.max_forward_mps!r}")
        if not (math.isfinite(self.max_yaw_rate_radps) and 0 < self.max_yaw_rate_radps <= 1.0):
            raise ValueError(f"max_yaw_rate_radps must be in (0, 1.0], got {self.max_yaw_rate_radps!r}")


def validate_command(forward_mps: float, yaw_rate_radps: float, limits: CommandLimits) -> tuple[VelocityCommand, bool]:
    """(the command clamped into `limits`, whether it was clamped); InvalidCommand when a value is not finite."""
    forward, yaw = float(forward_mps), float(yaw_rate_radps)
    if not (math.isfinite(forward) and math.isfinite(yaw)):
        raise InvalidCommand(f"non-finite command (linear.x={forward!r}, angular.z={yaw!r})")
    clamped = VelocityCommand(min(max(forward, 0.0), limits.max_forward_mps),
                              min(max(yaw, -limits.max_yaw_rate_radps), limits.max_yaw_rate_radps))
    return clamped, clamped != (forward, yaw)


class CommandInput:
    """The newest valid command and when it came; a command older than timeout_s means stop (teleop convention)."""

    def __init__(self, limits: CommandLimits, timeout_s: float) -> None:
        if not (math.isfinite(timeout_s) and timeout_s > 0):
            raise ValueError(f"cmd_timeout_s must be > 0, got {timeout_s!r}")
        self.limits, self.timeout_s = limits, timeout_s
        self.command, self.received_s = STOP, -math.inf
        self.received = self.rejected = self.clamped = 0

    def receive(self, forward_mps: float, yaw_rate_radps: float, now_s: float) -> VelocityCommand:
        """Take a command (InvalidCommand when not finite: the previous one stays); return it as clamped."""
        try:
            command, clamped = validate_command(forward_mps, yaw_rate_radps, self.limits)
        except InvalidCommand:
            self.rejected += 1
            raise
        self.clamped += int(clamped)
        self.received += 1
        self.command, self.received_s = command, now_s
        return command

    def current(self, now_s: float) -> VelocityCommand:
        """The command to follow at `now_s`: the newest one, or STOP when it is older than timeout_s (or none came)."""
        # The tolerance: sim times are multiples of the physics step, with float rounding.
        return self.command if now_s - self.received_s <= self.timeout_s + 1e-9 else STOP

    def restart_clock(self, now_s: float) -> None:
        """The clock starts again from 0 at what was `now_s` (a new episode's sim time): the command keeps its age."""
        self.received_s -= now_s
