"""Gymnasium environment: physics + PD + reward + action set, with the timing the ROS 2 nodes use."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import gymnasium as gym
import numpy as np

from dog_common.attitude import has_fallen, quat_to_rpy
from dog_common.command import STOP, CommandLimits
from dog_common.robots import DEFAULT_ROBOT, get_robot
from dqn_decision.actions import make_action_set
from dqn_decision.command import CommandSampler, CommandSampling, HeadingReference, command_at
from dqn_decision.controller import CONTROLLER_FIELDS, ControllerConfig
from dqn_decision.gait import TrotConfig
from dqn_decision.observation import (JOINT_VELOCITY_SCALE, build_observation, command_features, observation_size,
                                      sensor_slices)
from joint_executor.pd import PDController, PDGains
from sim_bridge.node_config import EpisodeConfig, draw_episode_seeds, episode_rng
from sim_bridge.physics import DogPhysics, PhysicsConfig, SimulationDiverged
from sim_bridge.randomization import (DynamicsApplier, EpisodeDynamics, LatencyBuffer, RandomizationRanges, SensorNoise,
                                      check_components, draw_dynamics)
from sim_bridge.reward import (CommandRewardConfig, RewardConfig, RewardSample, compute_command_reward, compute_reward,
                               sample_physics)
from sim_bridge.terrain import TerrainConfig

from .metrics import GaitRecorder
from .substeps import PDSubsteps

_EPISODE = EpisodeConfig()
"""Episode timing and termination defaults, shared with the sim_bridge node."""


@dataclass(frozen=True)
class EnvConfig(ControllerConfig):
    """The controller (ControllerConfig's fields) and the episode around it; shared by the env, the trainer and the nodes."""

    episode_s: float = _EPISODE.episode_s
    """Episode length; reaching it truncates the episode."""
    fall_height_m: float = _EPISODE.fall_height_m
    """The dog has fallen when the torso is lower than this above the ground under it."""
    fall_angle_rad: float = _EPISODE.fall_angle_rad
    """... or when |roll| or |pitch| exceeds this."""
    reset_joint_noise_rad: float = _EPISODE.reset_joint_noise_rad
    """Half-width of uniform noise on the home joint angles at reset."""
    terrain: str = _EPISODE.terrain
    """Ground: flat, bumps, slope, steps or mixed (generated from each episode's seed; sim_bridge.terrain)."""
    terrain_difficulty: float = _EPISODE.terrain_difficulty
    """Scale of the terrain's features, 0–3 (1 = bumps up to 4 cm, ±8° slopes, 4 cm steps)."""
    randomize: tuple[str, ...] = ()
    """Dynamics randomized per episode: any of friction, payload, motor_strength, gains, sensor_noise, latency, or all
    (sim_bridge.randomization; empty = nominal)."""
    randomization: RandomizationRanges = field(default_factory=RandomizationRanges)
    push_force_n: float = 0.0
    """Peak horizontal force of random pushes on the torso (0 = no pushes)."""
    push_duration_s: float = 0.1
    """How long each push lasts."""
    push_interval_s: float = 2.0
    """Mean time between pushes."""
    reward: RewardConfig = field(default_factory=RewardConfig)
    command_limits: CommandLimits = field(default_factory=CommandLimits)
    command_sampling: CommandSampling = field(default_factory=CommandSampling)
    command_reward: CommandRewardConfig = field(default_factory=CommandRewardConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        for name in ("episode_s", "fall_height_m", "fall_angle_rad", "push_duration_s", "push_interval_s"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        self.terrain_config()
        object.__setattr__(self, "randomize", check_components(tuple(self.randomize)))
        for name in ("reset_joint_noise_rad", "push_force_n"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")

    @classmethod
    def for_robot(cls, robot: str = DEFAULT_ROBOT, **overrides) -> "EnvConfig":
        """The env of `robot` with the spec's own defaults (decision period, PD gains, fall rule, stride band,
        randomization scales, stance height), `overrides` on top; EnvConfig() is for_robot() of the paper's dog."""
        spec = get_robot(robot)
        defaults = {
            "robot": robot, "decision_period_s": spec.decision_period_s, "fall_height_m": spec.fall_height_m,
            "fall_angle_rad": spec.fall_angle_rad,
            "pd": PDGains(spec.pd_kp_nm_per_rad, spec.pd_kd_nms_per_rad, spec.torque_limit_nm),
            "reward": RewardConfig(stride_min_m=spec.stride_band_m[0], stride_max_m=spec.stride_band_m[1]),
            "randomization": RandomizationRanges(payload_kg=spec.payload_kg, com_offset_m=spec.com_offset_m),
            "trot": TrotConfig(stance_height_m=spec.stance_height_m),
        }
        return cls(**{**defaults, **overrides})

    @classmethod
    def from_controller(cls, controller: ControllerConfig, **overrides) -> "EnvConfig":
        """The env around `controller`; the other settings (episode, terrain, reward, ...) from `overrides`."""
        return cls(**{**controller.fields(), **overrides})

    @property
    def controller(self) -> ControllerConfig:
        """The controller these settings run the policy with (ValueError if they are invalid)."""
        return ControllerConfig(**{name: getattr(self, name) for name in CONTROLLER_FIELDS})

    def terrain_config(self) -> TerrainConfig:
        """The TerrainConfig of `terrain` and `terrain_difficulty`."""
        return TerrainConfig(kind=self.terrain, difficulty=self.terrain_difficulty)

    def substeps(self, physics_dt_s: float) -> int:
        """Physics steps per decision period; the period must be a whole number of physics steps."""
        n = round(self.decision_period_s / physics_dt_s)
        if n < 1 or abs(n * physics_dt_s - self.decision_period_s) > 1e-9:
            raise ValueError(f"decision_period_s={self.decision_period_s} is not a multiple of the physics step {physics_dt_s}")
        return n


def episode_seeds(seed: int) -> tuple[int, int]:
    """The seeds `BionicDogEnv.reset(seed=seed)` uses, for reproducing its first episode elsewhere."""
    return draw_episode_seeds(episode_rng(seed))


class BionicDogEnv(gym.Env):
    """The Bionic Dog walking task with a discrete action set and the paper's reward."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 20}

    def __init__(self, config: EnvConfig | None = None, render_mode: str | None = None, record: bool = False, **overrides) -> None:
        config = config or EnvConfig()
        if overrides:
            config = EnvConfig(**{**config.__dict__, **overrides})
        self.config = config
        self.render_mode = render_mode
        self.robot = config.controller.spec
        self.physics = DogPhysics(PhysicsConfig(reset_joint_noise_rad=config.reset_joint_noise_rad), robot=self.robot,
                                  terrain=config.terrain_config())
        self.pd = PDController(config.pd, self.physics.joint_lower_rad, self.physics.joint_upper_rad)
        self.actions = make_action_set(config.action_set, config.trot, config.actions, config.decision_period_s, config.steering,
                                       self.robot)
        self._substeps = PDSubsteps(self.physics)
        self.n_substeps = config.substeps(self.physics.dt_s)
        self.max_decisions = int(round(config.episode_s / config.decision_period_s))
        self.action_space = gym.spaces.Discrete(self.actions.n)
        size = observation_size(config.observation, self.robot)
        self._sensors = sensor_slices(self.robot)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(size,), dtype=np.float32)
        self.recorder = GaitRecorder() if record else None
        self._renderer = None
        self.command = STOP
        """The velocity command of the coming decision period (command task)."""
        self.heading = HeadingReference()
        self._reward_heading = HeadingReference()
        self._schedule = None
        self._sampler = None
        self._next_change_s = math.inf
        self._decision = 0
        self._targets = self.physics.home_joint_positions_rad.copy()
        self._prev_targets = self._targets.copy()
        self._push_rng = np.random.default_rng()
        self._push_until_s = -1.0
        self._next_push_s = math.inf
        self._applier = DynamicsApplier(self.physics) if config.randomize else None
        self.dynamics = EpisodeDynamics()
        """This episode's randomized dynamics (nominal when config.randomize is empty)."""
        self._noise: SensorNoise | None = None
        self._latency: LatencyBuffer | None = None

    # --------------------------------------------------------------------- gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        physics_seed, push_seed = draw_episode_seeds(self.np_random)
        if self._applier is not None:
            self._randomize(physics_seed)
        self.physics.reset(physics_seed, (options or {}).get("terrain_difficulty"))
        if self._renderer is not None and self.physics.hfield_id >= 0:
            import mujoco

            mujoco.mjr_uploadHField(self.physics.model, self._renderer._mjr_context, self.physics.hfield_id)
        self.actions.reset()
        self._decision = 0
        self._targets = self.physics.home_joint_positions_rad.copy()
        self._prev_targets = self._targets.copy()
        self._push_rng = np.random.default_rng(push_seed)
        self.physics.data.xfrc_applied[:] = 0.0
        self._push_until_s = -1.0
        self._next_push_s = self._draw_push_time(0.0)
        if self.config.task == "command":
            self._start_commands(options or {}, physics_seed)
        if self.recorder is not None:
            self.recorder.clear()
            self.recorder.record(self.physics)
        self._sample = sample_physics(self.physics)
        self._reward_heading.reset(self._sample.yaw_rad)
        return self._observation(), self._info()

    def step(self, action):
        start = self._sample
        command = self.command
        if self.config.task == "command":
            self.actions.set_command(command)
            self.actions.set_joint_velocities(self._observed_qd)
            self.actions.set_yaw(self._imu_yaw())
        if self.config.observation != "paper":
            self.actions.set_roll(self._observed_roll)
        self._prev_targets = self._targets
        self._targets = self.pd.validate_targets(self.actions.targets(action))
        physics, targets = self.physics, self._targets
        diverged = False
        try:
            if self._applier is not None:
                self._randomized_substeps(targets)
            elif self.recorder is None and self.config.push_force_n == 0.0:
                self._substeps.run(self.n_substeps, targets, self.pd)
            else:
                q, qd, ctrl = physics.joint_positions_view, physics.joint_velocities_view, physics.ctrl_view
                for _ in range(self.n_substeps):
                    if self.config.push_force_n > 0.0:
                        self._update_push()
                    self.pd.compute(targets, q, qd, out=ctrl)
                    physics.step()
                    if self.recorder is not None:
                        self.recorder.record(physics)
        except SimulationDiverged:
            diverged = True
        self._decision += 1
        if diverged:
            info = self._info()
            info.update(diverged=True, fell=True)
            return self._observation(), 0.0, True, False, info
        rpy = physics.rpy_rad
        x, y, z = physics.data.qpos[0:3].tolist()
        ground = physics.terrain.height_at(x, y)
        if self.config.task == "command":
            end = self._sample = RewardSample(physics.data.qpos[0], rpy[0], rpy[1], physics.foot_positions_world_m[:, 0],
                                              physics.data.qpos[1], rpy[2])
            heading_error = self._reward_heading.update(command, end.yaw_rad, self.config.decision_period_s)
            terms = compute_command_reward(start, end, command.forward_mps, command.yaw_rate_radps,
                                           self.config.decision_period_s, self.config.command_reward, self.config.reward,
                                           heading_error)
            self.heading.update(command, self._imu_yaw(), self.config.decision_period_s)
            self._advance_command(physics.data.time)
        else:
            end = self._sample = RewardSample(physics.data.qpos[0], rpy[0], rpy[1], physics.foot_positions_world_m[:, 0])
            terms = compute_reward(start, end, self.config.reward)
        fell = has_fallen(z - ground, rpy[0], rpy[1], self.config.fall_height_m, self.config.fall_angle_rad)
        truncated = not fell and self._decision >= self.max_decisions
        info = {"time_s": physics.data.time, "x_m": x, "y_m": y, "torso_height_m": z, "ground_height_m": ground,
                "roll_rad": rpy[0], "pitch_rad": rpy[1], "yaw_rad": rpy[2], "diverged": False,
                **terms._asdict(), "fell": fell}
        if self.config.task == "command":
            info.update(command_forward_mps=command.forward_mps, command_yaw_rate_radps=command.yaw_rate_radps)
        return self._observation(), float(terms.r_total), fell, truncated, info

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        import mujoco

        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.physics.model, height=540, width=960)
        self._renderer.update_scene(self.physics.data, camera="track")
        return self._renderer.render()

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    # --------------------------------------------------------------------- helpers
    @property
    def targets_rad(self) -> np.ndarray:
        """The joint targets applied in the last decision period."""
        return self._targets.copy()

    @property
    def decision(self) -> int:
        """Decisions taken so far in this episode."""
        return self._decision

    def trot_action(self) -> int:
        """The open-loop trot's action for the next decision."""
        return self.actions.trot_action(self._decision)

    def _randomize(self, physics_seed: int) -> None:
        """Draw and apply this episode's dynamics; the seed comes from the physics seed, as the sim node's would."""
        rng = np.random.default_rng(np.random.SeedSequence([physics_seed, 0xD1CE]))
        self.dynamics = d = draw_dynamics(self.config.randomize, self.config.randomization, rng)
        self._applier.apply(d)
        gains = self.config.pd
        self.pd = PDController(PDGains(tuple(gains.vector("kp_nm_per_rad") * d.kp_scale),
                                       tuple(gains.vector("kd_nms_per_rad") * d.kd_scale), gains.torque_limit_nm),
                               self.physics.joint_lower_rad, self.physics.joint_upper_rad)
        self._noise = SensorNoise(self.config.randomization, rng) if d.sensor_noise else None
        self._latency = LatencyBuffer(d.latency_steps, self.physics.home_joint_positions_rad)

    def _randomized_substeps(self, targets: np.ndarray) -> None:
        """One decision period with latency, sensor noise on what the PD law reads, pushes and recording."""
        physics, noise, latency = self.physics, self._noise, self._latency
        latency.push(targets)
        for _ in range(self.n_substeps):
            if self.config.push_force_n > 0.0:
                self._update_push()
            q, qd = physics.joint_positions_view, physics.joint_velocities_view
            if noise is not None:
                q, qd = noise.joints(q, qd)
            self.pd.compute(latency.advance(), q, qd, out=physics.ctrl_view)
            physics.step()
            if self.recorder is not None:
                self.recorder.record(physics)

    def _observation(self) -> np.ndarray:
        obs = self._clean_observation()
        if self.config.task == "command":
            self._observed_qd = self.physics.joint_velocities_view.copy()
        if self._noise is not None and self.config.observation != "paper":
            n = self._noise
            roll, pitch = obs[self._sensors["roll_pitch"]]
            roll, pitch, gyro = n.imu(float(roll), float(pitch), obs[self._sensors["gyro"]])
            obs[self._sensors["roll_pitch"]] = roll, pitch
            obs[self._sensors["gyro"]] = gyro
            q, qd = n.joints(obs[self._sensors["joint_positions"]], obs[self._sensors["joint_velocities"]] / JOINT_VELOCITY_SCALE)
            obs[self._sensors["joint_positions"]] = q
            obs[self._sensors["joint_velocities"]] = qd * JOINT_VELOCITY_SCALE
            self._observed_qd = qd
        if self.config.observation != "paper":
            self._observed_roll = float(obs[self._sensors["roll_pitch"]][0])
        return obs

    def _clean_observation(self) -> np.ndarray:
        if self.config.observation == "paper":
            return build_observation("paper", self._targets, self._prev_targets)
        p = self.physics
        return build_observation(
            self.config.observation,
            self._targets,
            self._prev_targets,
            p.imu_orientation_wxyz,
            p.imu_angular_velocity_radps,
            p.joint_positions_view,
            p.joint_velocities_view,
            self.actions.phase,
            self.actions.stride_m,
            self._command_features() if self.config.task == "command" else None,
        )

    def _command_features(self):
        c, a = self.command, self.actions
        return command_features(a.stride_difference_m, a.swing_scale, c.forward_mps, c.yaw_rate_radps,
                                self.heading.error(self._imu_yaw()))

    def _imu_yaw(self) -> float:
        """Yaw as the decision node reads it (from the IMU's orientation)."""
        return quat_to_rpy(*self.physics.imu_orientation_wxyz)[2]

    def _start_commands(self, options: dict, physics_seed: int) -> None:
        """The episode's first command: from options["schedule"] (Segments) or drawn with a seed of this reset.

        The command seed comes from the physics seed, so the episode seeds stay the ones the sim node draws.
        """
        command_seed = int(np.random.SeedSequence([physics_seed, 0xC0DE]).generate_state(1)[0])
        self._schedule = options.get("schedule")
        self._sampler = None
        if self._schedule is not None:
            self.command = command_at(self._schedule, 0.0)[1]
            self._next_change_s = math.inf
        else:
            cfg = self.config
            self._sampler = CommandSampler(cfg.command_sampling, cfg.command_limits, command_seed)
            self.command = self._sampler.draw()
            self._next_change_s = self._sampler.next_change_s(0.0)
        self.heading.reset(self._imu_yaw())

    def _advance_command(self, now_s: float) -> None:
        if self._schedule is not None:
            self.command = command_at(self._schedule, now_s)[1]
        elif now_s >= self._next_change_s - 1e-9:
            self.command = self._sampler.draw()
            self._next_change_s = self._sampler.next_change_s(now_s)

    def set_command(self, command) -> None:
        """Override the command from now on (until the schedule or the sampler changes it)."""
        self.command = command

    def _info(self, rpy: tuple[float, float, float] | None = None) -> dict:
        p = self.physics
        roll, pitch, yaw = rpy or p.rpy_rad
        x, y, z = p.data.qpos[0:3].tolist()
        return {"time_s": p.data.time, "x_m": x, "y_m": y, "torso_height_m": z, "ground_height_m": p.ground_height_m(x, y),
                "roll_rad": roll, "pitch_rad": pitch, "yaw_rad": yaw, "diverged": False}

    def _draw_push_time(self, now_s: float) -> float:
        if self.config.push_force_n <= 0.0:
            return math.inf
        return now_s + self._push_rng.uniform(0.5, 1.5) * self.config.push_interval_s

    def _update_push(self) -> None:
        now = self.physics.data.time
        torso = self.physics.torso_body_id
        if now >= self._next_push_s:
            heading = self._push_rng.uniform(0.0, 2.0 * math.pi)
            force = self.config.push_force_n * self._push_rng.uniform(0.5, 1.0)
            self.physics.data.xfrc_applied[torso, 0:2] = force * math.cos(heading), force * math.sin(heading)
            self._push_until_s = now + self.config.push_duration_s
            self._next_push_s = self._draw_push_time(now)
        elif self._push_until_s >= 0.0 and now >= self._push_until_s:
            self.physics.data.xfrc_applied[torso, :] = 0.0
            self._push_until_s = -1.0
