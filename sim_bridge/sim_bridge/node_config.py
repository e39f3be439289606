"""Settings of the sim_bridge node (ROS-free); its ROS parameters are generated from these dataclasses."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dog_common.command import CommandLimits
from dog_common.params import (EXECUTORS, TIMINGS, ParamSpec, check_choice, check_positive, decision_steps,
                               specs_from_dataclass)
from dog_common.robots import BIONIC_DOG, DEFAULT_ROBOT, RobotSpec, get_robot

from .reward import TASKS, CommandRewardConfig, RewardConfig
from .terrain import TerrainConfig


def episode_rng(seed: int) -> np.random.Generator:
    """The generator gymnasium's Env.reset(seed=seed) creates (gymnasium.utils.seeding.np_random)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed)))


def draw_episode_seeds(rng: np.random.Generator) -> tuple[int, int]:
    """(physics reset seed, push seed) of the next episode; BionicDogEnv.reset and the sim node both draw them so."""
    return int(rng.integers(2**31)), int(rng.integers(2**31))


@dataclass(frozen=True)
class EpisodeConfig:
    """Task timing and termination as the sim runs them; dog_learning.env.EnvConfig takes its defaults from here."""

    decision_period_s: float = BIONIC_DOG.decision_period_s
    """Length of one decision period: the reward is published once per period (whole physics steps)."""
    episode_s: float = 10.0
    """Episode length in sim seconds; reaching it ends the episode (truncation)."""
    fall_height_m: float = BIONIC_DOG.fall_height_m
    """The dog has fallen when the torso is lower than this above the ground under it, at the end of a decision period."""
    fall_angle_rad: float = BIONIC_DOG.fall_angle_rad
    """... or when |roll| or |pitch| exceeds this."""
    reset_joint_noise_rad: float = 0.02
    """Half-width of uniform noise on the home joint angles at reset."""
    terrain: str = "flat"
    """Ground: flat, bumps, slope, steps or mixed (a heightfield generated from each episode's seed; sim_bridge.terrain)."""
    terrain_difficulty: float = 1.0
    """Scale of the terrain's features, 0–3 (1 = bumps up to 4 cm, ±8° slopes, 4 cm steps)."""

    def __post_init__(self) -> None:
        for name in ("decision_period_s", "episode_s", "fall_height_m", "fall_angle_rad"):
            check_positive(name, getattr(self, name))
        check_positive("reset_joint_noise_rad", self.reset_joint_noise_rad, allow_zero=True)
        decision_steps(self.decision_period_s)
        self.terrain_config()

    def terrain_config(self) -> TerrainConfig:
        """The TerrainConfig these settings select (ValueError if they are invalid)."""
        return TerrainConfig(kind=self.terrain, difficulty=self.terrain_difficulty)

    def check_robot(self, robot: RobotSpec) -> None:
        """ValueError unless the fall height lies below `robot`'s standing torso height (else every period is a fall)."""
        standing_m = robot.geometry.home_torso_height_m
        if self.fall_height_m >= standing_m:
            raise ValueError(f"fall_height_m={self.fall_height_m!r} is not below {robot.name}'s standing torso height "
                             f"{standing_m} m (its spec's fall height: {robot.fall_height_m} m)")




@dataclass(frozen=True)
class SimNodeConfig:
    """How the sim_bridge node runs."""

    robot: str = DEFAULT_ROBOT
    """Robot simulated: a name in dog_common.robots.ROBOTS (bionic_dog: the paper's dog) or a robot spec file (.yaml)."""
    mode: str = "lockstep"
    """lockstep: step only when the efforts computed from the latest published state arrived; realtime: wall-clock pace, latest efforts held."""
    seed: int = 0
    """Seed of the episode sequence: episode i uses the seeds of the env's reset(seed=seed) followed by i plain reset() calls."""
    auto_reset: bool = True
    """Start the next episode by itself after a fall or the time limit (false: wait for the reset service)."""
    realtime_factor: float = 1.0
    """realtime: sim seconds per wall second."""
    max_catch_up_steps: int = 5
    """realtime: how many physics steps sim time may fall behind the wall clock and catch up; older lag is given up (sim time slips; counted as slipped steps)."""
    max_effort_age_steps: int = 0
    """realtime: a physics step is integrated only with efforts computed from a state at most this many steps old (0: from the state it starts from, as the PD law of the env); later efforts make sim time wait (slip) instead of running open-loop. 1 lets a lagging executor put the PD law a step behind, which the dog does not survive for long."""
    effort_timeout_s: float = 1.0
    """realtime: with no usable joint_efforts for this long (wall seconds; e.g. the executor died) the sim stops waiting and runs on with the drives in damping; normal stepping resumes when efforts return."""
    damping_nms_per_rad: float = 40.0
    """Damping of the drives' safe state after effort_timeout_s (N·m·s/rad): zero effort, the joints damped by this much (MuJoCo joint damping), as motor drivers do on a lost command link."""
    lockstep_resend_s: float = 0.1
    """lockstep: republish the current state when its efforts have not come for this long (wall seconds)."""
    wait_for_efforts: bool = True
    """realtime: at the start of each episode keep the sim still (republishing its state) until valid joint_efforts arrive, instead of starting in the damping state."""
    status_period_s: float = 1.0
    """Log time, distance and reward every this many sim seconds (0 = never)."""
    executor: str = "events"
    """rclpy executor driving the node through spin_once: events (rclpy.experimental.EventsExecutor) or single."""
    task: str = "forward"
    """Reward: forward (the paper's, forward progress) or command (velocity tracking of cmd_vel instead of forward progress; reward_terms then holds r_track_forward first and r_track_yaw last)."""
    cmd_timeout_s: float = 0.5
    """A cmd_vel taken this much sim time (s) before a period's first step, or none at all, is a stop for the period: in the command task's reward and for the decision node (period_command)."""
    odom_frame: str = "odom"
    """frame_id of the odometry (world-fixed, the start pose's frame)."""
    base_frame: str = "base_link"
    """child_frame_id of the odometry (the torso)."""
    imu_frame: str = "imu_link"
    """frame_id of the IMU messages."""
    stats_path: str = ""
    """Write timing statistics (JSON: effort round trip, realtime lateness, real-time factor, slipped steps) here at shutdown; empty = none."""
    diagnostics_period_s: float = 1.0
    """Publish /diagnostics (achieved real-time factor, slipped steps, effort age, watchdog) every this many wall seconds (0 = never)."""

    def __post_init__(self) -> None:
        get_robot(self.robot)
        check_choice("mode", self.mode, TIMINGS)
        check_choice("executor", self.executor, EXECUTORS)
        check_choice("task", self.task, TASKS)
        check_positive("cmd_timeout_s", self.cmd_timeout_s)
        check_positive("realtime_factor", self.realtime_factor)
        check_positive("lockstep_resend_s", self.lockstep_resend_s)
        check_positive("status_period_s", self.status_period_s, allow_zero=True)
        check_positive("diagnostics_period_s", self.diagnostics_period_s, allow_zero=True)
        check_positive("effort_timeout_s", self.effort_timeout_s)
        check_positive("damping_nms_per_rad", self.damping_nms_per_rad)
        if self.max_catch_up_steps < 1:
            raise ValueError(f"max_catch_up_steps must be >= 1, got {self.max_catch_up_steps}")
        if self.max_effort_age_steps < 0:
            raise ValueError(f"max_effort_age_steps must be >= 0, got {self.max_effort_age_steps}")
        if not 0 <= self.seed < 2**63:
            raise ValueError(f"seed must be >= 0, got {self.seed}")
        for name in ("odom_frame", "base_frame", "imu_frame"):
            if not getattr(self, name):
                raise ValueError(f"{name} must not be empty")


def parameter_specs() -> list[ParamSpec]:
    """All parameters of the node, generated from its dataclasses."""
    return (specs_from_dataclass(SimNodeConfig, live=("realtime_factor", "status_period_s"))
            + specs_from_dataclass(EpisodeConfig)
            + specs_from_dataclass(RewardConfig, prefix="reward.", read_only=False)
            + specs_from_dataclass(CommandLimits)
            + specs_from_dataclass(CommandRewardConfig, prefix="command_reward.", read_only=False))
