"""Gait generators (trot, walk, bound, stand): a phase oscillator, swing/stance foot trajectories, and the robot's leg
inverse kinematics; no ROS."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dog_common.robots import BIONIC_DOG, RobotSpec

GAIT_PHASE_OFFSETS = {
    "trot": (0.0, 0.5, 0.5, 0.0),
    "walk": (0.0, 0.5, 0.25, 0.75),
}
"""Each leg's phase offset, in leg order. trot: diagonal pairs (fl, hr) and (fr, hl) half a cycle apart. walk: one leg
at a time in the order fl, hl, fr, hr (a lateral-sequence walk; with a duty factor above 0.75 three feet stay down)."""
GAITS = tuple(GAIT_PHASE_OFFSETS)


@dataclass(frozen=True)
class TrotConfig:
    """Shape of the hand-tuned trot."""

    frequency_hz: float = 2.0
    """Gait cycles per second at phase rate 1."""
    stride_m: float = 0.2
    """Fore-aft sweep of each foot relative to its hip (the foot moves from +stride/2 to −stride/2 in stance)."""
    swing_height_m: float = 0.08
    """Peak toe lift during swing."""
    duty_factor: float = 0.5
    """Fraction of the cycle each foot is in stance."""
    stance_height_m: float = BIONIC_DOG.stance_height_m
    """Vertical hip-to-toe-centre distance in stance."""
    foot_x_offset_m: float = 0.0
    """Fore-aft offset of the stride centre from the hip."""
    gait: str = "trot"
    """Leg phasing: trot (diagonal pairs) or walk (one leg at a time); see GAIT_PHASE_OFFSETS."""

    def __post_init__(self) -> None:
        if self.gait not in GAIT_PHASE_OFFSETS:
            raise ValueError(f"TrotConfig.gait must be one of {GAITS}, got {self.gait!r}")
        checks = {
            "frequency_hz": self.frequency_hz > 0,
            "stride_m": 0 <= self.stride_m <= 0.5,
            "swing_height_m": 0 <= self.swing_height_m <= 0.2,
            "duty_factor": 0.2 <= self.duty_factor <= 0.8,
            "stance_height_m": self.stance_height_m > 0,
            "foot_x_offset_m": abs(self.foot_x_offset_m) <= 0.2,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if not (math.isfinite(value) and ok):
                raise ValueError(f"TrotConfig.{name}={value!r} is out of range")


def check_reach(config: TrotConfig, robot: RobotSpec) -> None:
    """ValueError unless `robot`'s legs can stand at the gait's stance height (from 5/12 of their reach up to it)."""
    reach = robot.kinematics.reach_m
    if not (reach * 5.0 / 12.0 <= config.stance_height_m < reach):
        raise ValueError(f"TrotConfig.stance_height_m={config.stance_height_m!r} is out of range for {robot.name} "
                         f"(legs reach {reach:g} m)")


def foot_offset(leg_phase: float, stride_m: float, config: TrotConfig) -> tuple[float, float]:
    """Toe (x, z) relative to the hip for a leg at `leg_phase` in [0, 1): stance first, then swing."""
    duty = config.duty_factor
    half = 0.5 * stride_m
    if leg_phase < duty:
        s = leg_phase / duty
        x = half - stride_m * s
        z = 0.0
    else:
        s = (leg_phase - duty) / (1.0 - duty)
        x = -half + stride_m * (0.5 - 0.5 * math.cos(math.pi * s))
        z = config.swing_height_m * math.sin(math.pi * s)
    return x + config.foot_x_offset_m, z - config.stance_height_m


def _extension(robot: RobotSpec, leg: int, right_extension_m: float) -> float:
    """How much longer the roll reflex makes `leg` (m): the right legs by right_extension_m, the left ones shorter."""
    return -right_extension_m if robot.leg_is_left[leg] else right_extension_m


def trot_targets(phase: float, stride_m: float, config: TrotConfig, right_extension_m: float = 0.0,
                 robot: RobotSpec = BIONIC_DOG) -> np.ndarray:
    """The joint targets (rad, joint order) of the trot at gait `phase` and `stride_m`, feet under the hips.

    `right_extension_m` lengthens the right legs and shortens the left ones by that much (the roll reflex)."""
    kin = robot.kinematics
    targets = np.empty(robot.num_joints)
    if right_extension_m != 0.0 or kin.layout != "pitch_pitch_pitch":
        feet = {}
        for leg, (offset, left) in enumerate(zip(GAIT_PHASE_OFFSETS[config.gait], robot.leg_is_left)):
            if offset not in feet:  # legs sharing a phase share the foot's path
                feet[offset] = foot_offset((phase + offset) % 1.0, stride_m, config)
            x, z = feet[offset]
            longer = -right_extension_m if left else right_extension_m
            targets[3 * leg : 3 * leg + 3] = kin.ik(leg, x, 0.0, z - longer)
        return targets
    angles = {}
    for leg, offset in enumerate(GAIT_PHASE_OFFSETS[config.gait]):
        if offset not in angles:  # planar legs of a diagonal pair share their phase, hence their angles
            angles[offset] = kin.ik_planar(*foot_offset((phase + offset) % 1.0, stride_m, config))
        targets[3 * leg : 3 * leg + 3] = angles[offset]
    return targets


BOUND_PHASE_OFFSETS = (0.0, 0.0, 0.5, 0.5)
"""The bound: both front feet, then both hind feet. A pair of feet side by side can pivot the body about the line
through them without sliding sideways, which the diagonal pairs of a trot cannot: the gait that turns this dog."""


def steering_targets(phase: float, stride_left_m: float, stride_right_m: float, swing_scale: float,
                     config: TrotConfig, bound_mix: float = 0.0, bound_duty_factor: float = 0.4,
                     bound_swing_height_m: float = 0.12, right_extension_m: float = 0.0,
                     robot: RobotSpec = BIONIC_DOG) -> np.ndarray:
    """Trot targets with one stride for the left legs and another for the right ones, and the toe lift scaled.

    A negative stride sweeps the foot forward in stance (that side steps backwards); unequal strides turn the dog;
    zero strides with swing_scale 0 are a stand on all four feet. `bound_mix` (0 to 1) blends the leg phases, duty
    factor and toe lift from the generator's gait to the bound's.
    """
    duty = config.duty_factor + bound_mix * (bound_duty_factor - config.duty_factor)
    lift = (config.swing_height_m + bound_mix * (bound_swing_height_m - config.swing_height_m)) * swing_scale
    kin = robot.kinematics
    targets = np.empty(robot.num_joints)
    for leg, base in enumerate(GAIT_PHASE_OFFSETS[config.gait]):
        offset = base + bound_mix * (BOUND_PHASE_OFFSETS[leg] - base)
        stride = stride_left_m if robot.leg_is_left[leg] else stride_right_m
        leg_phase, half = (phase + offset) % 1.0, 0.5 * stride
        if leg_phase < duty:
            x, z = half - stride * leg_phase / duty, 0.0
        else:
            s = (leg_phase - duty) / (1.0 - duty)
            x, z = -half + stride * (0.5 - 0.5 * math.cos(math.pi * s)), lift * math.sin(math.pi * s)
        targets[3 * leg : 3 * leg + 3] = kin.ik(leg, x + config.foot_x_offset_m, 0.0,
                                                z - config.stance_height_m - _extension(robot, leg, right_extension_m))
    return targets
