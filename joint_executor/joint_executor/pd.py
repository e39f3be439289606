"""PD control law τ = Kp·(q* − q) − Kd·q̇, clamped to the torque limit; no ROS."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dog_common.robots import BIONIC_DOG, NUM_JOINTS


class InvalidCommand(ValueError):
    """A joint vector that is not 12 finite numbers (or, for targets, lies outside the joint ranges)."""

    def __init__(self, message: str, reason: str = "invalid") -> None:
        super().__init__(message)
        self.reason = reason
        """Short key of what is wrong: not_numeric, length, non_finite or out_of_range."""


@dataclass(frozen=True)
class PDGains:
    """Gains and limit of the joint PD law, the same for all 12 joints unless given per joint."""

    kp_nm_per_rad: float | tuple[float, ...] = BIONIC_DOG.pd_kp_nm_per_rad
    """Proportional gain (N·m/rad), one value or 12."""
    kd_nms_per_rad: float | tuple[float, ...] = BIONIC_DOG.pd_kd_nms_per_rad
    """Derivative gain (N·m·s/rad), one value or 12."""
    torque_limit_nm: float | tuple[float, ...] = BIONIC_DOG.torque_limit_nm
    """Effort clamp (N·m), one value or 12."""

    def __post_init__(self) -> None:
        for name in ("kp_nm_per_rad", "kd_nms_per_rad", "torque_limit_nm"):
            values = np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (NUM_JOINTS,))
            if not np.all(np.isfinite(values)) or np.any(values < 0):
                raise ValueError(f"{name} must be finite and >= 0 (one value or {NUM_JOINTS}), got {getattr(self, name)!r}")
            if name == "torque_limit_nm" and np.any(values == 0):
                raise ValueError("torque_limit_nm must be > 0")

    def vector(self, name: str) -> np.ndarray:
        """One gain as a 12-vector."""
        return np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (NUM_JOINTS,)).copy()


def validate_joint_vector(values, what: str = "joint targets") -> np.ndarray:
    """Return `values` as a float64 12-vector, or raise InvalidCommand if it is the wrong size or not finite."""
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InvalidCommand(f"{what}: not numeric ({exc})", "not_numeric") from None
    if array.shape != (NUM_JOINTS,):
        raise InvalidCommand(f"{what}: expected {NUM_JOINTS} values, got shape {array.shape}", "length")
    if not math.isfinite(float(array.sum())):
        raise InvalidCommand(f"{what}: non-finite values at indices {np.flatnonzero(~np.isfinite(array)).tolist()}",
                             "non_finite")
    return array


class PDController:
    """The joint PD law with target validation; shared by the Gymnasium env and the executor node."""

    def __init__(self, gains: PDGains, joint_lower_rad, joint_upper_rad) -> None:
        self.gains = gains
        self.kp = gains.vector("kp_nm_per_rad")
        self.kd = gains.vector("kd_nms_per_rad")
        self.limit = gains.vector("torque_limit_nm")
        self._neg_limit = -self.limit
        self.lower = np.asarray(joint_lower_rad, dtype=np.float64).copy()
        self.upper = np.asarray(joint_upper_rad, dtype=np.float64).copy()
        if self.lower.shape != (NUM_JOINTS,) or self.upper.shape != (NUM_JOINTS,) or np.any(self.lower > self.upper):
            raise ValueError("joint ranges must be two 12-vectors with lower <= upper")
        self._err = np.zeros(NUM_JOINTS)
        self._damp = np.zeros(NUM_JOINTS)

    def validate_targets(self, targets) -> np.ndarray:
        """12 finite target angles, clamped to the joint ranges; raises InvalidCommand otherwise."""
        return np.minimum(np.maximum(validate_joint_vector(targets, "joint targets"), self.lower), self.upper)

    def check_targets(self, targets, tolerance_rad: float) -> np.ndarray:
        """12 finite targets within the joint ranges widened by `tolerance_rad`, clamped to the ranges; else InvalidCommand."""
        array = validate_joint_vector(targets, "joint targets")
        outside = (array < self.lower - tolerance_rad) | (array > self.upper + tolerance_rad)
        if outside.any():
            i = int(np.flatnonzero(outside)[0])
            raise InvalidCommand(f"joint targets: {int(outside.sum())} outside the joint ranges by more than {tolerance_rad} rad "
                                 f"(first: index {i}, {array[i]:.6g} rad, range [{self.lower[i]:.4f}, {self.upper[i]:.4f}])",
                                 "out_of_range")
        return np.minimum(np.maximum(array, self.lower), self.upper)

    def compute(self, targets_rad: np.ndarray, q_rad: np.ndarray, qd_radps: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Efforts τ = Kp·(q* − q) − Kd·q̇, clamped; `targets_rad` must already be validated."""
        if out is None:
            out = np.empty(NUM_JOINTS)
        err = self._err
        np.subtract(targets_rad, q_rad, out=err)
        err *= self.kp
        np.multiply(self.kd, qd_radps, out=self._damp)
        err -= self._damp
        # maximum/minimum ufuncs: np.clip costs several times more on a 12-vector.
        np.maximum(err, self._neg_limit, out=err)
        return np.minimum(err, self.limit, out=out)
