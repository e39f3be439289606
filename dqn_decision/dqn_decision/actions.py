"""Discrete action sets: each action index becomes a 12-joint target vector once per decision period."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


from .gait import TrotConfig, trot_targets

ACTION_SETS = ("phase_stride", "paper")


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

    def __post_init__(self) -> None:
        if len(self.phase_rates) * len(self.stride_levels_m) != 12:
            raise ValueError("phase_rates × stride_levels_m must give 12 actions (the paper's 12 outputs)")
        values = (*self.phase_rates, *self.stride_levels_m, self.max_stride_change_m, self.paper_stride_m, self.paper_swing_height_m)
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
        """Advance one decision period under `action` and return the 12 joint targets (rad)."""
        raise NotImplementedError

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

    def __init__(self, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float) -> None:
        if trot.stride_m not in config.stride_levels_m or 1.0 not in config.phase_rates:
            raise ValueError("the trot's stride and rate 1.0 must be among the actions")
        self.trot = trot
        self.config = config
        self.decision_period_s = decision_period_s
        self.n = len(config.phase_rates) * len(config.stride_levels_m)
        self._trot_action = config.phase_rates.index(1.0) * len(config.stride_levels_m) + config.stride_levels_m.index(trot.stride_m)
        self.reset()

    def reset(self) -> None:
        self._phase = 0.0
        self._stride = 0.0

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
        return trot_targets(self._phase, self._stride, self.trot)

    @property
    def phase(self) -> float:
        return self._phase

    @property
    def stride_m(self) -> float:
        return self._stride

    def trot_action(self, decision: int) -> int:
        return self._trot_action


class PaperPoseActions(ActionSet):
    """The literal reading of the paper: 12 full-body poses taken at 12 evenly spaced phases of a trot cycle."""

    name = "paper"

    def __init__(self, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float) -> None:
        pose_trot = TrotConfig(
            frequency_hz=trot.frequency_hz,
            stride_m=config.paper_stride_m,
            swing_height_m=config.paper_swing_height_m,
            duty_factor=trot.duty_factor,
            stance_height_m=trot.stance_height_m,
            foot_x_offset_m=trot.foot_x_offset_m,
        )
        self.poses = np.stack([trot_targets(k / 12.0, pose_trot.stride_m, pose_trot) for k in range(12)])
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


def make_action_set(name: str, trot: TrotConfig, config: ActionSetConfig, decision_period_s: float) -> ActionSet:
    """The action set called `name` (one of ACTION_SETS)."""
    if name == "phase_stride":
        return PhaseStrideActions(trot, config, decision_period_s)
    if name == "paper":
        return PaperPoseActions(trot, config, decision_period_s)
    raise ValueError(f"unknown action set {name!r}; choose one of {ACTION_SETS}")
