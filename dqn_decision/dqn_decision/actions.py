"""Discrete action sets: each action index becomes the robot's joint targets once per decision period.

ACTION_SETS maps each name to its constructor, registered next to its class."""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from dog_common.command import STOP, VelocityCommand
from dog_common.robots import BIONIC_DOG, RobotSpec

from .gait import TrotConfig, check_reach, steering_targets, trot_targets

ACTION_SETS: dict = {}
"""Action set name → constructor(trot, config, decision_period_s, steering, robot); each entry beside its class."""


MAX_LEG_EXTENSION_M = 0.03
"""Default largest change of a leg's length by a roll reflex (m)."""


def roll_extension_m(gain_m_per_rad: float, roll_rad: float, limit_m: float) -> float:
    """A roll reflex's lengthening of the right legs (and shortening of the left ones): gain × roll within ±limit."""
    return min(max(gain_m_per_rad * roll_rad, -limit_m), limit_m)


@dataclass(frozen=True)
class ActionSetConfig:
    """Settings of the discrete action sets."""

    phase_rates: tuple[float, ...] = (0.75, 1.0, 1.25)
    """phase_stride: gait-phase rates, as multiples of the trot frequency."""
    stride_levels_m: tuple[float, ...] = (0.0, 0.1, 0.2, 0.3)
    """phase_stride: stride lengths the policy can ask for (must include the trot's stride)."""
    max_stride_change_m: float = 0.05
    """phase_stride: largest change of the stride between two decisions (rate limit)."""
    paper_stride_m: float = 0.3
    """paper: stride of the trot cycle the 12 poses are taken from (the paper's foot x from −0.15 to 0.15 m)."""
    paper_swing_height_m: float = 0.05
    """paper: toe lift of those poses (the paper's ~0.05 m clearance)."""
    roll_gain_m_per_rad: float = 0.0
    """phase_stride: roll reflex, the right legs longer and the left ones shorter by this × the observed roll (m/rad; 0 = off, the shipped policies' setting)."""
    max_leg_extension_m: float = MAX_LEG_EXTENSION_M
    """phase_stride: the roll reflex's largest change of a leg's length (m)."""

    def __post_init__(self) -> None:
        if len(self.phase_rates) * len(self.stride_levels_m) != 12:
            raise ValueError("phase_rates × stride_levels_m must give 12 actions (the paper's 12 outputs)")
        values = (*self.phase_rates, *self.stride_levels_m, self.max_stride_change_m, self.paper_stride_m, self.paper_swing_height_m,
                  self.roll_gain_m_per_rad, self.max_leg_extension_m)
        if not all(math.isfinite(v) and v >= 0 for v in values):
            raise ValueError("action-set values must be finite and >= 0")
        if self.max_stride_change_m <= 0:
            raise ValueError("max_stride_change_m must be > 0")


class ActionSet:
    """Turns an action index into joint targets, one decision period at a time."""

    name = ""
    n = 12

    def reset(self) -> None:
        raise NotImplementedError

    def targets(self, action: int) -> np.ndarray:
        """Advance one decision period under `action` and return the joint targets (rad, joint order)."""
        raise NotImplementedError

    def set_roll(self, roll_rad: float) -> None:
        """The roll the policy observes at this decision (rad), for a roll reflex; ignored by sets without one."""

    @property
    def phase(self) -> float:
        """Gait phase in [0, 1) (0 when the set has none)."""
        return 0.0

    @property
    def stride_m(self) -> float:
        return 0.0

    def trot_action(self, decision: int) -> int:
        """The action the open-loop trot takes at the `decision`-th step of an episode."""
        raise NotImplementedError

    def _check(self, action) -> int:
        index = int(action)
        if index != action or not 0 <= index < self.n:
            raise ValueError(f"action must be an integer in [0, {self.n}), got {action!r}")
        return index


class PhaseStrideActions(ActionSet):
    """12 actions = phase rates × stride levels over the trot generator; the stride change is rate-limited."""

    name = "phase_stride"

    def __init__(self, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float,
                 robot: RobotSpec = BIONIC_DOG) -> None:
        if trot.stride_m not in config.stride_levels_m or 1.0 not in config.phase_rates:
            raise ValueError("the trot's stride and rate 1.0 must be among the actions")
        check_reach(trot, robot)
        self.robot = robot
        self.trot = trot
        self.config = config
        self.decision_period_s = decision_period_s
        self.n = len(config.phase_rates) * len(config.stride_levels_m)
        self._trot_action = config.phase_rates.index(1.0) * len(config.stride_levels_m) + config.stride_levels_m.index(trot.stride_m)
        self.reset()

    def reset(self) -> None:
        self._phase = 0.0
        self._stride = 0.0
        self._roll_rad = 0.0

    def set_roll(self, roll_rad: float) -> None:
        self._roll_rad = float(roll_rad)

    def decode(self, action: int) -> tuple[float, float]:
        """(phase rate, stride level) of an action index."""
        index = self._check(action)
        levels = self.config.stride_levels_m
        return self.config.phase_rates[index // len(levels)], levels[index % len(levels)]

    def targets(self, action: int) -> np.ndarray:
        rate, level = self.decode(action)
        step = self.config.max_stride_change_m
        self._stride += min(step, max(-step, level - self._stride))
        self._phase = (self._phase + rate * self.trot.frequency_hz * self.decision_period_s) % 1.0
        c = self.config
        extension = roll_extension_m(c.roll_gain_m_per_rad, self._roll_rad, c.max_leg_extension_m)
        return trot_targets(self._phase, self._stride, self.trot, extension, self.robot)

    @property
    def phase(self) -> float:
        return self._phase

    @property
    def stride_m(self) -> float:
        return self._stride

    def trot_action(self, decision: int) -> int:
        return self._trot_action


ACTION_SETS["phase_stride"] = lambda trot, config, period, steering, robot: PhaseStrideActions(trot, config, period, robot)


class PaperPoseActions(ActionSet):
    """The literal reading of the paper: 12 full-body poses taken at 12 evenly spaced phases of a trot cycle."""

    name = "paper"

    def __init__(self, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float,
                 robot: RobotSpec = BIONIC_DOG) -> None:
        check_reach(trot, robot)
        pose_trot = TrotConfig(
            frequency_hz=trot.frequency_hz,
            stride_m=config.paper_stride_m,
            swing_height_m=config.paper_swing_height_m,
            duty_factor=trot.duty_factor,
            stance_height_m=trot.stance_height_m,
            foot_x_offset_m=trot.foot_x_offset_m,
        )
        self.poses = np.stack([trot_targets(k / 12.0, pose_trot.stride_m, pose_trot, robot=robot) for k in range(12)])
        self._last = 0
        self.reset()

    def reset(self) -> None:
        self._last = 0

    def targets(self, action: int) -> np.ndarray:
        self._last = self._check(action)
        return self.poses[self._last].copy()

    @property
    def phase(self) -> float:
        return self._last / 12.0

    def trot_action(self, decision: int) -> int:
        return (decision + 1) % 12


ACTION_SETS["paper"] = lambda trot, config, period, steering, robot: PaperPoseActions(trot, config, period, robot)


TURN_GAITS = ("trot", "bound")


LEGACY_STEERING = {"bound_heading_gain_m_per_rad": 0.0, "bound_yaw_rate_gain_m_per_radps": 0.0, "roll_gain_m_per_rad": 0.0}
"""SteeringConfig fields added after policies were shipped, with the values that reproduce a contract without them."""
OFF_AT_ZERO = ("min_stride_m", "stand_damping_s", *LEGACY_STEERING)
"""SteeringConfig fields that may be 0 (or, min_stride_m, negative)."""


@dataclass(frozen=True)
class SteeringConfig:
    """The steering action set: the command mapped to left and right strides, corrected by the policy's choice."""

    speed_at_zero_stride_mps: float = 0.19
    """Open-loop map: the trot's forward speed when it marches in place (m/s; measured, docs/velocity_commands.md)."""
    speed_per_stride_mps_per_m: float = 3.63
    """Open-loop map: extra forward speed per metre of stride (measured, docs/velocity_commands.md)."""
    yaw_rate_per_difference_radps_per_m: float = 4.0
    """Open-loop map: yaw rate per metre of (right − left)/2 stride while walking (measured, docs/velocity_commands.md)."""
    max_difference_walking_m: float = 0.03
    """Open-loop map: the largest (right − left)/2 stride it asks for while walking (more rolled the dog over)."""
    max_difference_in_place_m: float = 0.1
    """... and when turning on the spot (zero forward command)."""
    stride_correction_m: float = 0.03
    """How far one action moves both strides from the map's (−, 0, +)."""
    turn_correction_m: float = 0.015
    """How far one action moves the half-difference of the strides from the map's (−, 0, +)."""
    min_stride_m: float = -0.06
    """Smallest stride (negative: the feet sweep forward in stance, against the march-in-place creep)."""
    max_stride_m: float = 0.3
    """Largest stride of either side."""
    max_stride_change_m: float = 0.05
    """Largest change of a side's stride between two decisions (rate limit)."""
    stop_stride_change_m: float = 0.05
    """... while stopping."""
    gait_change_stride_change_m: float = 0.02
    """... while changing gait (faster fell more often on random schedules)."""
    stand_damping_s: float = 0.053
    """While the feet lower into a stop's stand and while it lasts: −this × the measured joint velocities is added to the
    targets, damping the body's fore-and-aft sway (s; with kp 300 N·m/rad, 16 N·m·s/rad more damping; 0 = off;
    above 0.06 the delay of a decision period makes it unstable)."""
    swing_change: float = 0.25
    """Largest change of the toe-lift scale (0 = feet down, 1 = the trot's lift) between two decisions."""
    turn_gait: str = "trot"
    """Gait of turn commands: trot (the strides' difference; at most ~0.15 rad/s, and it rolls over) or bound (front feet together, then hind feet: ~0.4 rad/s, varying from seed to seed; the dog stands between the gaits; docs/velocity_commands.md)."""
    turn_min_yaw_rate_radps: float = 0.05
    """turn_gait bound: yaw-rate commands at least this large (either way) walk the bound; smaller ones trot."""
    bound_frequency_hz: float = 3.5
    """Bound: gait cycles per second."""
    bound_duty_factor: float = 0.4
    """Bound: fraction of the cycle each foot is in stance."""
    bound_swing_height_m: float = 0.12
    """Bound: peak toe lift."""
    bound_stride_m: float = 0.1
    """Bound: the stride of both sides before the turn's difference, whatever the forward command (about 0.5 m/s)."""
    bound_yaw_rate_per_difference_radps_per_m: float = 7.0
    """Open-loop map: the bound's yaw rate per metre of (right − left)/2 stride (measured, docs/velocity_commands.md)."""
    bound_max_difference_m: float = 0.1
    """Open-loop map: the largest (right − left)/2 stride of the bound."""
    bound_turn_correction_m: float = 0.03
    """How far one action moves the half-difference from the map's in the bound (its yaw rate varies more)."""
    gait_change_stand_s: float = 0.5
    """Between the trot and the bound the dog stands (strides 0, feet down) this long (s)."""
    bound_heading_gain_m_per_rad: float = 0.2
    """Bound's heading loop: half-difference added per radian of (the yaw command integrated since the bound began − the measured yaw) (m/rad; 0 = off)."""
    bound_yaw_rate_gain_m_per_radps: float = 0.05
    """... plus this × (the yaw command − the yaw rate measured over the last bound cycle) (m per rad/s; 0 = off)."""
    bound_heading_error_limit_rad: float = 0.5
    """... the heading error the loop sees is clipped to ±this (rad)."""
    roll_gain_m_per_rad: float = 0.15
    """Roll reflex while trotting: the right legs longer and the left ones shorter by this × the observed roll (m/rad; 0 = off)."""
    max_leg_extension_m: float = MAX_LEG_EXTENSION_M
    """Roll reflex: the largest change of a leg's length (m)."""

    def __post_init__(self) -> None:
        if self.turn_gait not in TURN_GAITS:
            raise ValueError(f"SteeringConfig.turn_gait must be one of {TURN_GAITS}, got {self.turn_gait!r}")
        for name, value in self.__dict__.items():
            if name == "turn_gait":
                continue
            if not math.isfinite(value) or (value <= 0 and name not in OFF_AT_ZERO):
                raise ValueError(f"SteeringConfig.{name} must be finite and > 0, got {value!r}")
        if not -0.1 <= self.min_stride_m <= 0 < self.max_stride_m <= 0.4:
            raise ValueError("need -0.1 <= min_stride_m <= 0 < max_stride_m <= 0.4")
        if not 0.2 <= self.bound_duty_factor <= 0.8:
            raise ValueError("need 0.2 <= bound_duty_factor <= 0.8")
        if not 0.0 <= self.stand_damping_s <= 0.06:
            raise ValueError(f"need 0 <= stand_damping_s <= 0.06, got {self.stand_damping_s!r}")
        for name in LEGACY_STEERING:
            if getattr(self, name) < 0:
                raise ValueError(f"SteeringConfig.{name} must be >= 0 (0 = off), got {getattr(self, name)!r}")


class SteeringActions(ActionSet):
    """9 actions = stride correction × turn correction (each −, 0, +) around the command map's strides.

    The command (set_command) gives a stride s and a half-difference d through the open-loop map; the right legs
    stride s + d, the left ones s − d. A stop command ramps both strides to 0 and then lowers the feet (toe lift
    0): a stand on all four feet, whatever the action, damped by the joint velocities (set_joint_velocities).
    Two reflexes close the map's loop: while trotting, the observed roll (set_roll) lengthens the low side's legs;
    in the bound, the heading error from the measured yaw (set_yaw) adds to d. Action 4 (no correction) is the map.
    """

    name = "steering"
    n = 9
    NO_CORRECTION = 4

    def __init__(self, trot: TrotConfig, config: SteeringConfig, decision_period_s: float,
                 robot: RobotSpec = BIONIC_DOG) -> None:
        check_reach(trot, robot)
        self.robot = robot
        self.trot = trot
        self.config = config
        self.decision_period_s = decision_period_s
        self.command = STOP
        self.reset()

    def reset(self) -> None:
        self._phase = 0.0
        self._left = self._right = 0.0
        self._swing = 0.0
        self._mix = 0.0
        self._settle = 0
        self._qd = None
        self._yaw = None
        cycle_decisions = max(1, round(1.0 / (self.config.bound_frequency_hz * self.decision_period_s)))
        self._yaws = deque(maxlen=cycle_decisions + 1)  # one bound cycle of yaws, for its yaw rate
        self._yaw_ref = None
        self._roll_rad = 0.0

    def set_joint_velocities(self, qd_radps) -> None:
        """The joint velocities measured at this decision (rad/s, joint order), for the stand's damping; None = none."""
        self._qd = None if qd_radps is None else np.array(qd_radps, dtype=np.float64)

    def set_roll(self, roll_rad: float) -> None:
        """The roll the policy observes at this decision (rad), for the roll reflex."""
        self._roll_rad = float(roll_rad)

    def set_yaw(self, yaw_rad) -> None:
        """The yaw measured at this decision (rad, from the IMU), for the bound's heading loop; None = none."""
        if yaw_rad is None:
            self._yaw = None
            self._yaws.clear()
            return
        if self._yaw is not None:
            yaw_rad = self._yaw + math.remainder(yaw_rad - self._yaw, 2.0 * math.pi)
        self._yaw = float(yaw_rad)
        self._yaws.append(self._yaw)

    def _cycle_yaw_rate(self) -> float | None:
        """Yaw rate over the last bound cycle (rad/s), or None before a cycle's yaws are in."""
        if len(self._yaws) < self._yaws.maxlen:
            return None
        return (self._yaws[-1] - self._yaws[0]) / ((self._yaws.maxlen - 1) * self.decision_period_s)

    def _heading_correction(self) -> float:
        """The bound's heading loop: the half-difference to add at this decision (m)."""
        c = self.config
        if self._yaw is None or (c.bound_heading_gain_m_per_rad == 0.0 and c.bound_yaw_rate_gain_m_per_radps == 0.0):
            return 0.0
        if self._yaw_ref is None:
            self._yaw_ref = self._yaw
        else:
            self._yaw_ref += self.command.yaw_rate_radps * self.decision_period_s
        error = min(max(self._yaw_ref - self._yaw, -c.bound_heading_error_limit_rad), c.bound_heading_error_limit_rad)
        rate = self._cycle_yaw_rate()
        rate_error = 0.0 if rate is None else self.command.yaw_rate_radps - rate
        return c.bound_heading_gain_m_per_rad * error + c.bound_yaw_rate_gain_m_per_radps * rate_error

    def turning(self, command: VelocityCommand) -> bool:
        """Whether `command` asks for a turn, which the bound walks."""
        return (self.config.turn_gait == "bound" and not command.is_stop
                and abs(command.yaw_rate_radps) >= self.config.turn_min_yaw_rate_radps)

    def set_command(self, command: VelocityCommand) -> None:
        self.command = command

    def decode(self, action: int) -> tuple[int, int]:
        """(stride correction, turn correction) of an action index, each −1, 0 or +1."""
        index = self._check(action)
        return index // 3 - 1, index % 3 - 1

    def open_loop(self, command: VelocityCommand) -> tuple[float, float]:
        """(stride, half-difference) of the open-loop map for a walking `command`."""
        c = self.config
        if self.turning(command):
            limit = c.bound_max_difference_m
            diff = command.yaw_rate_radps / c.bound_yaw_rate_per_difference_radps_per_m
            return c.bound_stride_m, min(max(diff, -limit), limit)
        stride = (command.forward_mps - c.speed_at_zero_stride_mps) / c.speed_per_stride_mps_per_m
        stride = min(max(stride, c.min_stride_m), c.max_stride_m)
        limit = c.max_difference_in_place_m if command.forward_mps == 0.0 else c.max_difference_walking_m
        diff = min(max(command.yaw_rate_radps / c.yaw_rate_per_difference_radps_per_m, -limit), limit)
        return stride, diff

    def targets(self, action: int) -> np.ndarray:
        ds, dd = self.decode(action)
        c = self.config
        bounding = self.turning(self.command) and self._mix == 1.0 and self._settle == 0
        if not bounding:
            self._yaw_ref = None  # the heading loop starts afresh with each bound
        if self.command.is_stop:
            left = right = 0.0
        else:
            stride, diff = self.open_loop(self.command)
            if bounding:
                diff = min(max(diff + self._heading_correction(), -c.bound_max_difference_m), c.bound_max_difference_m)
            stride += ds * c.stride_correction_m
            diff += dd * (c.bound_turn_correction_m if self.turning(self.command) else c.turn_correction_m)
            left = min(max(stride - diff, c.min_stride_m), c.max_stride_m)
            right = min(max(stride + diff, c.min_stride_m), c.max_stride_m)
        step = c.stop_stride_change_m if self.command.is_stop else c.max_stride_change_m
        stand = self.command.is_stop
        gait = 1.0 if self.turning(self.command) else 0.0
        if gait != self._mix or self._settle > 0:
            # Change gait through a stand (strides 0, feet down), where the trot's and the bound's targets are the
            # same: changed while moving, the dog kept the other gait's momentum and rolled or pitched over.
            left = right = 0.0
            step = c.stop_stride_change_m if self.command.is_stop else c.gait_change_stride_change_m
            stand = True
        self._left += min(step, max(-step, left - self._left))
        self._right += min(step, max(-step, right - self._right))
        moving = not stand or max(abs(self._left), abs(self._right)) > 1e-9
        self._swing = min(1.0, self._swing + c.swing_change) if moving else max(0.0, self._swing - c.swing_change)
        if gait != self._mix and self._swing == 0.0 and not moving:
            self._mix, self._settle = gait, round(c.gait_change_stand_s / self.decision_period_s)
        elif self._settle > 0:
            self._settle -= 1
        frequency = self.trot.frequency_hz + self._mix * (c.bound_frequency_hz - self.trot.frequency_hz)
        self._phase = (self._phase + frequency * self.decision_period_s) % 1.0
        # A pitch-only leg can still push its side up: longer legs on the low side right the trot's slow roll.
        extension = roll_extension_m(c.roll_gain_m_per_rad, self._roll_rad, c.max_leg_extension_m)
        extension *= (1.0 - self._mix) * self._swing
        targets = steering_targets(self._phase, self._left, self._right, self._swing, self.trot, self._mix,
                                   c.bound_duty_factor, c.bound_swing_height_m, extension, self.robot)
        if self.command.is_stop and self._swing < 1.0 and self._qd is not None and c.stand_damping_s > 0.0:
            targets -= (c.stand_damping_s * (1.0 - self._swing)) * self._qd
        return targets

    @property
    def phase(self) -> float:
        return self._phase

    @property
    def stride_m(self) -> float:
        return 0.5 * (self._left + self._right)

    @property
    def stride_difference_m(self) -> float:
        """(right − left)/2 stride now (m)."""
        return 0.5 * (self._right - self._left)

    @property
    def swing_scale(self) -> float:
        return self._swing

    @property
    def bound_mix(self) -> float:
        """0 = the trot, 1 = the bound (turning), in between while changing gait."""
        return self._mix

    def trot_action(self, decision: int) -> int:
        return self.NO_CORRECTION


ACTION_SETS["steering"] = lambda trot, config, period, steering, robot: SteeringActions(
    trot, steering or SteeringConfig(), period, robot)


def make_action_set(name: str, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float,
                    steering: SteeringConfig | None = None, robot: RobotSpec = BIONIC_DOG) -> ActionSet:
    """The action set called `name` (one of ACTION_SETS) for `robot`."""
    if name not in ACTION_SETS:
        raise ValueError(f"unknown action set {name!r}; choose one of {tuple(ACTION_SETS)}")
    return ACTION_SETS[name](trot, config, decision_period_s, steering, robot)
