"""MuJoCo physics of the Bionic Dog with named read-outs; no task, no reward, no ROS."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import mujoco
import numpy as np

from dog_common.attitude import quat_to_rpy
from dog_common.robots import DEFAULT_ROBOT, RobotGeometry, RobotSpec, get_robot

from .terrain import GEOM_NAME, HFIELD_NAME, Terrain, TerrainConfig, model_xml, normalized_heights

_mj_step = mujoco.mj_step


class SimulationDiverged(RuntimeError):
    """The MuJoCo state became non-finite or unstable; the episode must be reset."""


class InvalidEfforts(ValueError):
    """An effort vector that is not 12 finite numbers."""

    def __init__(self, message: str, reason: str) -> None:
        super().__init__(message)
        self.reason = reason
        """length or non_finite."""


@dataclass(frozen=True)
class PhysicsConfig:
    """Settings of the simulated dog."""

    reset_joint_noise_rad: float = 0.0
    """Half-width of the uniform noise added to each home joint angle at reset (0 = exact home pose)."""
    reset_height_noise_m: float = 0.0
    """Half-width of the uniform noise added to the home torso height at reset."""

    def __post_init__(self) -> None:
        for name in ("reset_joint_noise_rad", "reset_height_noise_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0.0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")


class DogPhysics:
    """The simulated dog: reset, apply efforts, step, and read named quantities."""

    def __init__(self, config: PhysicsConfig = PhysicsConfig(), model_file: str | None = None,
                 terrain: TerrainConfig = TerrainConfig(), robot: RobotSpec | str = DEFAULT_ROBOT) -> None:
        """`robot` names the joints, sites and keyframe; `model_file` replaces its model (same names)."""
        self.config = config
        self.terrain_config = terrain
        """The terrain the model was built for; a reset may ask for a lower difficulty."""
        self.terrain = Terrain(terrain)
        self.robot = get_robot(robot)
        path = str(model_file or self.robot.model_file)
        if terrain.rough:
            with open(path, encoding="utf-8") as f:
                self.model = mujoco.MjModel.from_xml_string(model_xml(f.read(), terrain))
        else:
            self.model = mujoco.MjModel.from_xml_path(path)
        self.data = mujoco.MjData(self.model)
        # The check makes qpos = [torso free joint (7), one angle per joint in joint order], hence the slices below.
        self.geometry = RobotGeometry.from_model(self.robot, self.model)
        self.dt_s = float(self.model.opt.timestep)
        self._key = self.model.keyframe(self.robot.home_keyframe)
        self.home_joint_positions_rad = np.array(self._key.qpos[7:], dtype=np.float64)
        self.joint_lower_rad = np.array(self.model.jnt_range[1:, 0], dtype=np.float64)
        self.joint_upper_rad = np.array(self.model.jnt_range[1:, 1], dtype=np.float64)
        self.torque_limit_nm = np.array(self.model.actuator_ctrlrange[:, 1], dtype=np.float64)
        self._foot_site_ids = np.array([self.model.site(s).id for s in self.robot.foot_sites])
        self._toe_geom_ids = {self.model.geom(leg.foot_geom).id: i for i, leg in enumerate(self.robot.legs)}
        self._floor_geom_id = self.model.geom(self.robot.floor_geom).id
        self._ground_geom_ids = {self._floor_geom_id}
        self._hfield_id = -1
        if terrain.rough:
            self._ground_geom_ids.add(self.model.geom(GEOM_NAME).id)
            self._hfield_id = self.model.hfield(HFIELD_NAME).id
        self.torso_body_id = self.model.body(self.robot.torso_body).id
        # Views into MuJoCo's own arrays; they stay valid for the life of self.data.
        self.joint_positions_view = self.data.qpos[7:]
        self.joint_velocities_view = self.data.qvel[6:]
        self.ctrl_view = self.data.ctrl
        self._sensor = {
            name: slice(self.model.sensor(name).adr[0], self.model.sensor(name).adr[0] + self.model.sensor(name).dim[0])
            for name in ("imu_orientation", "imu_gyro", "imu_accel")
        }
        self._bad_state_warnings = tuple(
            self.data.warning[int(w)]
            for w in (mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL, mujoco.mjtWarning.mjWARN_BADQACC)
        )
        self._bad_state_count = 0
        self.diverged = False
        self.joint_damping_nms_per_rad = np.array(self.model.dof_damping[6:], dtype=np.float64)
        """The model's own joint damping (passive), restored when the drives leave their damping state."""
        self.reset()

    # ----------------------------------------------------------------- episode control
    def reset(self, seed: int | None = None, terrain_difficulty: float | None = None) -> None:
        """Put the dog in the home pose (plus the configured noise, drawn from `seed`), at rest, time 0.

        Rough terrain is generated anew from `seed`, at `terrain_difficulty` (at most the model's; None = the model's).
        """
        mujoco.mj_resetDataKeyframe(self.model, self.data, self._key.id)
        rng = np.random.default_rng(seed)
        built = self.terrain_config
        if built.rough:
            difficulty = built.difficulty if terrain_difficulty is None else float(terrain_difficulty)
            if not 0.0 <= difficulty <= built.difficulty:
                raise ValueError(f"terrain_difficulty must lie in [0, {built.difficulty}] (the model's), got {difficulty!r}")
            terrain_seed = int(rng.integers(2**31)) if seed is None else seed
            self.terrain = Terrain.generate(dataclasses.replace(built, difficulty=difficulty), terrain_seed)
            adr = self.model.hfield_adr[self._hfield_id]
            self.model.hfield_data[adr:adr + self.terrain.heights_m.size] = normalized_heights(self.terrain, built.max_height_m)
        if self.config.reset_joint_noise_rad > 0.0:
            noise = rng.uniform(-1.0, 1.0, self.robot.num_joints) * self.config.reset_joint_noise_rad
            self.data.qpos[7:] = np.clip(self.data.qpos[7:] + noise, self.joint_lower_rad, self.joint_upper_rad)
        if self.config.reset_height_noise_m > 0.0:
            self.data.qpos[2] += rng.uniform(-1.0, 1.0) * self.config.reset_height_noise_m
        self.data.ctrl[:] = 0.0
        self.set_drive_damping(0.0)
        mujoco.mj_forward(self.model, self.data)
        self._bad_state_count = self._count_bad_state()
        self.diverged = False

    def set_drive_damping(self, damping_nms_per_rad: float) -> None:
        """Motor drives in their safe state (> 0): zero effort and joint damping raised by this much; 0 restores them.

        The damping goes into MuJoCo's joint damping, which implicitfast integrates implicitly, so it is stable at any
        value (an explicit -D·q̇ effort at 2 ms oscillates on the light lower legs beyond D ≈ 10 N·m·s/rad).
        """
        self.model.dof_damping[6:] = self.joint_damping_nms_per_rad + damping_nms_per_rad
        if damping_nms_per_rad > 0.0:
            self.data.ctrl[:] = 0.0

    def validate_efforts(self, efforts_nm) -> np.ndarray:
        """`efforts_nm` as a float64 vector, one per joint, or InvalidEfforts if it has the wrong size or a non-finite value."""
        efforts = np.asarray(efforts_nm, dtype=np.float64)
        if efforts.shape != (self.robot.num_joints,):
            raise InvalidEfforts(f"expected {self.robot.num_joints} efforts, got shape {efforts.shape}", "length")
        if not math.isfinite(float(efforts.sum())):
            bad = [self.robot.joint_names[i] for i in np.flatnonzero(~np.isfinite(efforts))]
            raise InvalidEfforts(f"non-finite efforts for {', '.join(bad)}", "non_finite")
        return efforts

    def set_efforts(self, efforts_nm) -> None:
        """Validate, clamp and apply 12 joint efforts (N·m); on bad input raise and keep the previous ones."""
        np.clip(self.validate_efforts(efforts_nm), -self.torque_limit_nm, self.torque_limit_nm, out=self.ctrl_view)

    def step(self, efforts_nm=None) -> None:
        """Advance one physics step, applying `efforts_nm` first if given (else the last applied efforts)."""
        if efforts_nm is not None or self.diverged:
            if self.diverged:
                raise SimulationDiverged("the simulation diverged earlier; call reset() first")
            self.set_efforts(efforts_nm)
        _mj_step(self.model, self.data)
        # MuJoCo answers a bad qpos/qvel/qacc by counting a warning and silently resetting the data.
        w0, w1, w2 = self._bad_state_warnings
        if w0.number + w1.number + w2.number != self._bad_state_count:
            self._diverge()

    def check_state(self) -> None:
        """Raise SimulationDiverged if MuJoCo counted a bad state since the last reset or check (steps taken elsewhere)."""
        if self.diverged:
            raise SimulationDiverged("the simulation diverged earlier; call reset() first")
        if self._count_bad_state() != self._bad_state_count:
            self._diverge()

    def _diverge(self) -> None:
        self.diverged = True
        counts = ", ".join(f"bad {n}: {x.number}" for n, x in zip(("qpos", "qvel", "qacc"), self._bad_state_warnings))
        raise SimulationDiverged(f"simulation diverged in a step before t={self.data.time:.4f} s ({counts}); MuJoCo reset its state")

    def _count_bad_state(self) -> int:
        w = self._bad_state_warnings
        return w[0].number + w[1].number + w[2].number

    # ----------------------------------------------------------------- read-outs
    @property
    def time_s(self) -> float:
        return float(self.data.time)

    @property
    def torso_position_m(self) -> np.ndarray:
        """Torso centre in the world frame (x forward at start, z up)."""
        return self.data.qpos[0:3].copy()

    @property
    def torso_height_m(self) -> float:
        return float(self.data.qpos[2])

    def ground_height_m(self, x_m: float, y_m: float) -> float:
        """Height of the ground (world z) under the point (x, y)."""
        return self.terrain.height_at(x_m, y_m)

    @property
    def torso_height_above_ground_m(self) -> float:
        """Torso-centre height above the ground right under it (the fall rule's height)."""
        q = self.data.qpos
        return float(q[2]) - self.terrain.height_at(float(q[0]), float(q[1]))

    @property
    def ground_geom_ids(self) -> set[int]:
        """Geoms that are ground: the floor plane, and the terrain heightfield when there is one."""
        return set(self._ground_geom_ids)

    @property
    def toe_geom_ids(self) -> tuple[int, ...]:
        """The toe geoms, in leg order."""
        return tuple(self._toe_geom_ids)

    @property
    def hfield_id(self) -> int:
        """MuJoCo id of the terrain heightfield (-1 on flat ground); renderers re-upload it after a reset."""
        return self._hfield_id

    @property
    def torso_quat_wxyz(self) -> np.ndarray:
        return self.data.qpos[3:7].copy()

    @property
    def rpy_rad(self) -> tuple[float, float, float]:
        """Torso roll, pitch, yaw in the world frame."""
        q = self.data.qpos
        return quat_to_rpy(q[3], q[4], q[5], q[6])

    @property
    def roll_rad(self) -> float:
        return self.rpy_rad[0]

    @property
    def pitch_rad(self) -> float:
        return self.rpy_rad[1]

    @property
    def yaw_rad(self) -> float:
        return self.rpy_rad[2]

    @property
    def linear_velocity_world_mps(self) -> np.ndarray:
        return self.data.qvel[0:3].copy()

    @property
    def angular_velocity_body_radps(self) -> np.ndarray:
        return self.data.qvel[3:6].copy()

    @property
    def joint_positions_rad(self) -> np.ndarray:
        return self.joint_positions_view.copy()

    @property
    def joint_velocities_radps(self) -> np.ndarray:
        return self.joint_velocities_view.copy()

    @property
    def applied_efforts_nm(self) -> np.ndarray:
        return self.ctrl_view.copy()

    @property
    def foot_positions_world_m(self) -> np.ndarray:
        """Toe-centre positions (4 × 3) in the world frame, in leg order."""
        return self.data.site_xpos[self._foot_site_ids].copy()

    @property
    def hip_positions_world_m(self) -> np.ndarray:
        """Hip joint positions (4 × 3) in the world frame, in leg order."""
        rot = self.data.xmat[self.torso_body_id].reshape(3, 3)
        return self.data.xpos[self.torso_body_id] + self.geometry.hip_offsets_m @ rot.T

    @property
    def foot_contacts(self) -> np.ndarray:
        """Whether each toe touches the ground (floor or terrain), in leg order."""
        touching = np.zeros(len(self.robot.legs), dtype=bool)
        ground, toes = self._ground_geom_ids, self._toe_geom_ids
        for i in range(self.data.ncon):
            c = self.data.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in ground and g2 in toes:
                touching[toes[g2]] = True
            elif g2 in ground and g1 in toes:
                touching[toes[g1]] = True
        return touching

    # The IMU site sits at the torso origin, axes aligned: orientation and gyro are read from the current
    # state (MuJoCo's sensordata is computed before integration, so it lags qpos/qvel by one step).
    @property
    def imu_orientation_wxyz(self) -> np.ndarray:
        """IMU orientation (world → torso) now."""
        return self.data.qpos[3:7].copy()

    @property
    def imu_angular_velocity_radps(self) -> np.ndarray:
        """Gyro reading in the IMU (torso) frame now."""
        return self.data.qvel[3:6].copy()

    @property
    def imu_linear_acceleration_mps2(self) -> np.ndarray:
        """Accelerometer (specific force, includes gravity) in the IMU frame, over the last step."""
        return self.data.sensordata[self._sensor["imu_accel"]].copy()

    @property
    def imu_sensor_orientation_wxyz(self) -> np.ndarray:
        """MuJoCo's framequat sensor at the IMU site (as of the start of the last step)."""
        return self.data.sensordata[self._sensor["imu_orientation"]].copy()
