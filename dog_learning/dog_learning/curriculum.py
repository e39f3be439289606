"""Terrain curriculum: each training environment climbs difficulty levels as it walks well and drops as it falls.

The rule is legged_gym's terrain curriculum, per environment instead of per robot: after an episode that ended without a
fall and covered at least `promote_fraction` of `promote_speed_mps` × the episode's length, the level goes up by one;
after a fall it goes down by one; otherwise it stays. Level k of `levels` is the difficulty max_difficulty · k / levels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class CurriculumConfig:
    """Levels and the promotion rule of the terrain curriculum."""

    levels: int = 10
    """Number of steps from level ground to the full difficulty."""
    start_level: int = 0
    """Level of the first episode."""
    promote_speed_mps: float = 0.5
    """An episode counts as walked well when it covered promote_fraction × this speed × its length without a fall."""
    promote_fraction: float = 0.8
    """See promote_speed_mps."""

    def __post_init__(self) -> None:
        if self.levels < 1 or not 0 <= self.start_level <= self.levels:
            raise ValueError(f"need levels >= 1 and 0 <= start_level <= levels, got {self.levels}, {self.start_level}")
        for name in ("promote_speed_mps", "promote_fraction"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")


class TerrainCurriculum:
    """The level of one training environment."""

    def __init__(self, config: CurriculumConfig, max_difficulty: float) -> None:
        self.config = config
        self.max_difficulty = float(max_difficulty)
        self.level = config.start_level

    @property
    def difficulty(self) -> float:
        return self.max_difficulty * self.level / self.config.levels

    def update(self, fell: bool, distance_m: float, episode_s: float) -> int:
        """Move the level after an episode; returns the new level."""
        c = self.config
        if fell:
            self.level = max(0, self.level - 1)
        elif distance_m >= c.promote_fraction * c.promote_speed_mps * episode_s:
            self.level = min(c.levels, self.level + 1)
        return self.level

    def state_dict(self) -> dict:
        return {"level": self.level}

    def load_state_dict(self, state: dict) -> None:
        level = int(state["level"])
        if not 0 <= level <= self.config.levels:
            raise ValueError(f"curriculum level {level} is outside 0..{self.config.levels}")
        self.level = level
