"""What the run report and the bag report draw alike: the leg shown, the foot trajectory, saving a figure."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from dog_common.robots import BIONIC_DOG, RobotSpec

LEG = 0
"""Leg whose foot trajectory is drawn (front-left)."""


def save_figure(plt, path: Path, fig) -> None:
    """Lay out, write and close a matplotlib figure."""
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def foot_relative(rec: dict, leg: int, robot: RobotSpec = BIONIC_DOG) -> tuple[np.ndarray, np.ndarray]:
    """Toe x relative to its hip in the heading frame, and toe height above the ground."""
    yaw = rec["rpy_rad"][:, 2]
    rel = rec["feet_m"][:, leg] - rec["hips_m"][:, leg]
    x = rel[:, 0] * np.cos(yaw) + rel[:, 1] * np.sin(yaw)
    return x, rec["feet_m"][:, leg, 2] - robot.geometry.foot_radius_m
