"""Gait metrics from a recorded trajectory: speed, falls, attitude, height, stride, clearance, foot range, slip."""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from dog_common.robots import BIONIC_DOG, NUM_LEGS


class GaitRecorder:
    """Collects one sample of the dog per physics step."""

    def __init__(self) -> None:
        self.clear()

    def clear(self) -> None:
        self.time_s: list[float] = []
        self.torso_m: list[np.ndarray] = []
        self.rpy_rad: list[tuple[float, float, float]] = []
        self.feet_m: list[np.ndarray] = []
        self.hips_m: list[np.ndarray] = []
        self.contacts: list[np.ndarray] = []

    def record(self, physics) -> None:
        self.time_s.append(physics.time_s)
        self.torso_m.append(physics.torso_position_m)
        self.rpy_rad.append(physics.rpy_rad)
        self.feet_m.append(physics.foot_positions_world_m)
        self.hips_m.append(physics.hip_positions_world_m)
        self.contacts.append(physics.foot_contacts)

    def arrays(self) -> dict[str, np.ndarray]:
        """The recording as arrays: time (T), torso (T×3), rpy (T×3), feet and hips (T×4×3), contacts (T×4)."""
        return {
            "time_s": np.asarray(self.time_s),
            "torso_m": np.asarray(self.torso_m).reshape(-1, 3),
            "rpy_rad": np.asarray(self.rpy_rad).reshape(-1, 3),
            "feet_m": np.asarray(self.feet_m).reshape(-1, NUM_LEGS, 3),
            "hips_m": np.asarray(self.hips_m).reshape(-1, NUM_LEGS, 3),
            "contacts": np.asarray(self.contacts, dtype=bool).reshape(-1, NUM_LEGS),
        }


@dataclass(frozen=True)
class GaitMetrics:
    """Summary of one episode's gait; lengths in m, angles in rad, rates in 1/s."""

    duration_s: float
    distance_m: float
    forward_speed_mps: float
    lateral_drift_m: float
    fell: bool
    fall_time_s: float
    roll_mean_rad: float
    roll_max_rad: float
    roll_p95_rad: float
    pitch_mean_rad: float
    pitch_max_rad: float
    pitch_p95_rad: float
    height_mean_m: float
    height_std_m: float
    stride_length_m: float
    """Mean world-frame distance a toe travels between lift-off and touchdown."""
    foot_clearance_m: float
    """Mean peak toe height above the ground per swing."""
    foot_x_min_m: float
    """Mean over legs of the 5th percentile of toe x relative to its hip (heading frame)."""
    foot_x_max_m: float
    """Mean over legs of the 95th percentile of toe x relative to its hip."""
    touchdown_rate_hz: float
    """Touchdowns per second per leg."""
    stance_slip_mps: float
    """Mean horizontal toe speed while the toe is on the ground (0 for a foot that does not slide)."""
    slip_ratio: float
    """stance_slip_mps / forward_speed_mps: near 0 for real steps, near 1 when the torso skids on chattering feet."""

    def as_dict(self) -> dict:
        return asdict(self)


def _abs_stats(values: np.ndarray) -> tuple[float, float, float]:
    a = np.abs(values)
    return float(a.mean()), float(a.max()), float(np.percentile(a, 95))


def gait_metrics(rec: dict[str, np.ndarray], fell: bool, min_contact_steps: int = 5,
                 foot_radius_m: float = BIONIC_DOG.geometry.foot_radius_m) -> GaitMetrics:
    """Metrics of one recorded episode (`rec` from GaitRecorder.arrays(), one sample per physics step); toe clearance
    is measured from the foot sphere's lowest point (`foot_radius_m` below its centre)."""
    t, torso, rpy, feet, hips, contact = (rec[k] for k in ("time_s", "torso_m", "rpy_rad", "feet_m", "hips_m", "contacts"))
    duration = float(t[-1] - t[0]) if len(t) > 1 else 0.0
    distance = float(torso[-1, 0] - torso[0, 0])
    speed = distance / duration if duration > 0 else 0.0
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    roll = _abs_stats(rpy[:, 0])
    pitch = _abs_stats(rpy[:, 1])

    # Debounce contacts: a touchdown is a contact that lasts min_contact_steps samples.
    strides, clearances, touchdowns = [], [], 0
    for leg in range(4):
        c = _debounce(contact[:, leg], min_contact_steps)
        edges = np.diff(c.astype(np.int8))
        liftoffs = np.flatnonzero(edges == -1) + 1
        lands = np.flatnonzero(edges == 1) + 1
        touchdowns += len(lands)
        for lo in liftoffs:
            later = lands[lands > lo]
            if len(later) == 0:
                break
            td = later[0]
            strides.append(float(feet[td, leg, 0] - feet[lo, leg, 0]))
            clearances.append(float(feet[lo:td + 1, leg, 2].max() - foot_radius_m))

    yaw = rpy[:, 2]
    rel = feet - hips
    rel_x = rel[:, :, 0] * np.cos(yaw)[:, None] + rel[:, :, 1] * np.sin(yaw)[:, None]
    x_min = float(np.mean(np.percentile(rel_x, 5, axis=0)))
    x_max = float(np.mean(np.percentile(rel_x, 95, axis=0)))

    if len(t) > 1:
        foot_speed = np.linalg.norm(np.diff(feet[:, :, 0:2], axis=0), axis=2) / dt
        on_ground = contact[1:] & contact[:-1]
        slip = float(foot_speed[on_ground].mean()) if on_ground.any() else 0.0
    else:
        slip = 0.0
    fall_time = duration if fell else float("nan")
    return GaitMetrics(
        duration_s=duration,
        distance_m=distance,
        forward_speed_mps=speed,
        lateral_drift_m=float(torso[-1, 1] - torso[0, 1]),
        fell=bool(fell),
        fall_time_s=fall_time,
        roll_mean_rad=roll[0], roll_max_rad=roll[1], roll_p95_rad=roll[2],
        pitch_mean_rad=pitch[0], pitch_max_rad=pitch[1], pitch_p95_rad=pitch[2],
        height_mean_m=float(torso[:, 2].mean()),
        height_std_m=float(torso[:, 2].std()),
        stride_length_m=float(np.mean(strides)) if strides else 0.0,
        foot_clearance_m=float(np.mean(clearances)) if clearances else 0.0,
        foot_x_min_m=x_min,
        foot_x_max_m=x_max,
        touchdown_rate_hz=touchdowns / (4 * duration) if duration > 0 else 0.0,
        stance_slip_mps=slip,
        slip_ratio=slip / abs(speed) if abs(speed) > 1e-3 else float("inf") if slip > 1e-3 else 0.0,
    )


def _debounce(contact: np.ndarray, min_steps: int) -> np.ndarray:
    """Contact with runs shorter than `min_steps` (either state) removed."""
    c = contact.copy()
    if len(c) == 0:
        return c
    change = np.flatnonzero(np.diff(c.astype(np.int8))) + 1
    bounds = np.concatenate(([0], change, [len(c)]))
    for a, b in zip(bounds[:-1], bounds[1:]):
        if b - a < min_steps and a > 0:
            c[a:b] = c[a - 1]
    return c
