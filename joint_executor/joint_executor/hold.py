"""The safe hold used when no valid targets arrive: latch the measured pose, then settle to the stance."""

from __future__ import annotations

import math

import numpy as np


def hold_targets(latched_rad: np.ndarray, stance_rad: np.ndarray, elapsed_s: float, settle_s: float) -> np.ndarray:
    """Targets `elapsed_s` into a hold: the latched pose blended (half-cosine) into the stance over `settle_s`."""
    if settle_s <= 0.0 or elapsed_s <= 0.0:
        return latched_rad
    s = min(1.0, elapsed_s / settle_s)
    w = 0.5 - 0.5 * math.cos(math.pi * s)
    return latched_rad + (stance_rad - latched_rad) * w
