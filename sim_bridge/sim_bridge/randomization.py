"""Randomized dynamics per episode: friction, payload, motor strength, PD gain error, sensor noise, action latency; no ROS.

Ranges follow legged_gym's and MuJoCo Playground's quadruped defaults, scaled to this 20 kg dog (15 kg torso):
friction 0.5–1.25 (legged_gym friction_range), payload −1…+3 kg and centre of mass ±2 cm (legged_gym added_mass_range
[−1, 1] kg on a 12 kg robot; Playground's Go1 moves the torso CoM by up to 5 cm), motor strength 0.9–1.1
(legged_gym), PD gains ±10 %, encoder noise 0.01 rad and 0.5 rad/s, IMU noise 0.02 rad and 0.2 rad/s (legged_gym's
noise_scales at noise_level 1), and an action latency of 0–4 physics steps (0–8 ms; Playground's Go1 uses up to one
20 ms control step on a 50 Hz loop, this loop runs at 20 Hz with a 500 Hz PD).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dog_common.robots import BIONIC_DOG, NUM_JOINTS

COMPONENTS = ("friction", "payload", "motor_strength", "gains", "sensor_noise", "latency")
"""What can be randomized; each is switched on by naming it."""


@dataclass(frozen=True)
class RandomizationRanges:
    """Ranges of the randomized dynamics (each drawn uniformly, once per episode unless it is noise)."""

    friction: tuple[float, float] = (0.5, 1.25)
    """Sliding friction of the ground and the toes (nominal 1.0)."""
    payload_kg: tuple[float, float] = BIONIC_DOG.payload_kg
    """Mass added to the torso (nominal torso 15 kg)."""
    com_offset_m: float = BIONIC_DOG.com_offset_m
    """Torso centre of mass moved by up to this much in x and in y (with the payload); this dog has no hip abduction
    to move its support sideways, and the shipped policy fell 2 of 10 times at 3 cm."""
    motor_strength: tuple[float, float] = (0.9, 1.1)
    """Scale of each joint's effort, drawn per joint (torque limit scales with it)."""
    gain_error: float = 0.1
    """Relative error of each joint's kp and kd, drawn per joint in ±this."""
    joint_position_noise_rad: float = 0.01
    """Encoder noise on joint angles (uniform ±, every reading; the PD law and the observation see it)."""
    joint_velocity_noise_radps: float = 0.5
    """Noise on joint velocities (uniform ±, every reading)."""
    imu_angle_noise_rad: float = 0.02
    """Noise on the IMU's roll and pitch (uniform ±, every observation)."""
    gyro_noise_radps: float = 0.2
    """Noise on the gyro (uniform ±, every observation)."""
    latency_steps: tuple[int, int] = (0, 4)
    """New targets reach the PD law this many physics steps late (drawn per episode, inclusive)."""

    def __post_init__(self) -> None:
        for name in ("friction", "payload_kg", "motor_strength", "latency_steps"):
            low, high = getattr(self, name)
            if not (math.isfinite(low) and math.isfinite(high) and low <= high):
                raise ValueError(f"{name} must be (low, high) with low <= high, got {getattr(self, name)!r}")
        if self.friction[0] <= 0 or self.motor_strength[0] <= 0 or self.latency_steps[0] < 0:
            raise ValueError("friction and motor_strength must stay > 0 and latency_steps >= 0")
        for name in ("com_offset_m", "gain_error", "joint_position_noise_rad", "joint_velocity_noise_radps",
                     "imu_angle_noise_rad", "gyro_noise_radps"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if self.gain_error >= 1:
            raise ValueError("gain_error must be < 1")


def check_components(components: tuple[str, ...]) -> tuple[str, ...]:
    """`components` with "all" expanded; ValueError on an unknown name."""
    out = COMPONENTS if "all" in components else tuple(components)
    unknown = sorted(set(out) - set(COMPONENTS))
    if unknown:
        raise ValueError(f"unknown randomization {unknown}; choose from {COMPONENTS} or all")
    return out


@dataclass(frozen=True)
class EpisodeDynamics:
    """One episode's draw (nominal values where a component is off)."""

    friction: float = 1.0
    payload_kg: float = 0.0
    com_offset_m: tuple[float, float] = (0.0, 0.0)
    motor_strength: tuple[float, ...] = (1.0,) * NUM_JOINTS
    kp_scale: tuple[float, ...] = (1.0,) * NUM_JOINTS
    kd_scale: tuple[float, ...] = (1.0,) * NUM_JOINTS
    latency_steps: int = 0
    sensor_noise: bool = False


def draw_dynamics(components: tuple[str, ...], ranges: RandomizationRanges, rng: np.random.Generator) -> EpisodeDynamics:
    """Draw the switched-on components; every component draws from `rng` in a fixed order, so switching one off
    leaves the others' values unchanged."""
    n = NUM_JOINTS
    friction = rng.uniform(*ranges.friction)
    payload = rng.uniform(*ranges.payload_kg)
    com = rng.uniform(-ranges.com_offset_m, ranges.com_offset_m, 2)
    strength = rng.uniform(*ranges.motor_strength, n)
    kp = 1.0 + rng.uniform(-ranges.gain_error, ranges.gain_error, n)
    kd = 1.0 + rng.uniform(-ranges.gain_error, ranges.gain_error, n)
    latency = int(rng.integers(ranges.latency_steps[0], ranges.latency_steps[1] + 1))
    on = set(components)
    nominal = EpisodeDynamics()
    return EpisodeDynamics(
        friction=float(friction) if "friction" in on else nominal.friction,
        payload_kg=float(payload) if "payload" in on else nominal.payload_kg,
        com_offset_m=tuple(float(v) for v in com) if "payload" in on else nominal.com_offset_m,
        motor_strength=tuple(float(v) for v in strength) if "motor_strength" in on else nominal.motor_strength,
        kp_scale=tuple(float(v) for v in kp) if "gains" in on else nominal.kp_scale,
        kd_scale=tuple(float(v) for v in kd) if "gains" in on else nominal.kd_scale,
        latency_steps=latency if "latency" in on else nominal.latency_steps,
        sensor_noise="sensor_noise" in on,
    )


class DynamicsApplier:
    """Writes an EpisodeDynamics into a DogPhysics' model, and restores the nominal model."""

    def __init__(self, physics) -> None:
        m = physics.model
        self.physics = physics
        self._friction_geoms = sorted(physics.ground_geom_ids | set(physics.toe_geom_ids))
        self._nominal_friction = m.geom_friction[self._friction_geoms, 0].copy()
        self._torso = physics.torso_body_id
        self._mass = float(m.body_mass[self._torso])
        self._inertia = m.body_inertia[self._torso].copy()
        self._ipos = m.body_ipos[self._torso].copy()
        self._gear = m.actuator_gear[:, 0].copy()

    def apply(self, dynamics: EpisodeDynamics) -> None:
        import mujoco

        m = self.physics.model
        m.geom_friction[self._friction_geoms, 0] = self._nominal_friction * dynamics.friction
        mass = self._mass + dynamics.payload_kg
        m.body_mass[self._torso] = mass
        m.body_inertia[self._torso] = self._inertia * (mass / self._mass)
        m.body_ipos[self._torso] = self._ipos + (dynamics.com_offset_m[0], dynamics.com_offset_m[1], 0.0)
        m.actuator_gear[:, 0] = self._gear * np.asarray(dynamics.motor_strength)
        # Mass-dependent constants (subtree masses, the stance's gravity load) follow the new body mass.
        mujoco.mj_setConst(m, self.physics.data)


class SensorNoise:
    """Uniform noise on what the PD law and the policy read (seeded per episode)."""

    def __init__(self, ranges: RandomizationRanges, rng: np.random.Generator) -> None:
        self.ranges = ranges
        self.rng = rng

    def joints(self, q: np.ndarray, qd: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        r, n = self.ranges, NUM_JOINTS
        return (q + self.rng.uniform(-r.joint_position_noise_rad, r.joint_position_noise_rad, n),
                qd + self.rng.uniform(-r.joint_velocity_noise_radps, r.joint_velocity_noise_radps, n))

    def imu(self, roll_rad: float, pitch_rad: float, gyro_radps: np.ndarray) -> tuple[float, float, np.ndarray]:
        r = self.ranges
        da, db = self.rng.uniform(-r.imu_angle_noise_rad, r.imu_angle_noise_rad, 2)
        return (roll_rad + da, pitch_rad + db, gyro_radps + self.rng.uniform(-r.gyro_noise_radps, r.gyro_noise_radps, 3))


class LatencyBuffer:
    """Targets that reach the PD law `delay_steps` physics steps after they were decided."""

    def __init__(self, delay_steps: int, initial: np.ndarray) -> None:
        if delay_steps < 0:
            raise ValueError("delay_steps must be >= 0")
        self.delay_steps = delay_steps
        self._queue: list[tuple[int, np.ndarray]] = []
        self._current = np.array(initial, dtype=np.float64)
        self._step = 0

    def push(self, targets: np.ndarray) -> None:
        """New targets decided now (at the current physics step)."""
        self._queue.append((self._step + self.delay_steps, np.array(targets, dtype=np.float64)))

    def advance(self) -> np.ndarray:
        """The targets in force for the coming physics step; then one step passes."""
        while self._queue and self._queue[0][0] <= self._step:
            self._current = self._queue.pop(0)[1]
        self._step += 1
        return self._current
