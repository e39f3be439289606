"""Settings of the dqn_decision and dog-patrol nodes (ROS-free): their ROS parameters are generated from these
dataclasses; the policy a decision node's settings name, with the controller it acts in."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path

from dog_common.command import CommandLimits
from dog_common.params import EXECUTORS, ParamSpec, check_choice, check_positive, specs_from_dataclass
from joint_executor.node_config import ExecutorNodeConfig

from .actions import ACTION_SETS, SteeringConfig
from .contract import PolicyContractError, check_robot, controller_config_for, policy_contract
from .controller import ControllerConfig
from .observation import OBSERVATIONS
from .patrol import PatrolConfig
from .policy import load_policy, named_policy_path

DECISION_MODES = ("run", "train")
AUTO = "auto"
"""observation / action_set value meaning: whatever the loaded policy was trained with."""


@dataclass(frozen=True)
class DecisionNodeConfig:
    """How the dqn_decision node runs."""

    mode: str = "run"
    """run: act with the policy; train: learn online from reward_terms (ε-greedy, replay, target network), resetting through the sim's service."""
    policy: str = "shipped"
    """trot (the open-loop trot: the action set's trot action), steering (the command map: its strides, roll reflex and heading loop, no learning), steering_bound (the same, turning with the bound gait), shipped (the policy in the package's data/), robust (data/'s policy trained on terrain with randomized dynamics; it walks instead of trotting), careful (data/'s other such policy: a slower walk with the roll reflex, fewer falls on steps and slopes, slow uphill), command (data/'s command-following policy: cmd_vel, turning with the bound), or the path of a policy or training checkpoint."""
    observation: str = AUTO
    """Policy observation (paper or extended); auto takes the policy's; any other value must match the policy's contract."""
    action_set: str = AUTO
    """Discrete action set (phase_stride or paper); auto takes the policy's; any other value must match the policy's contract."""
    executor: str = "events"
    """rclpy executor driving the node through spin_once: events (rclpy.experimental.EventsExecutor) or single."""
    train_preset: str = "tuned"
    """train: DQN hyperparameter preset (dog_learning.agent.PRESETS)."""
    train_episodes: int = 400
    """train: episodes to learn for (the ε schedule spans them); afterwards the node acts greedily."""
    train_seed: int = 0
    """train: seed of the network initialisation and of exploration."""
    train_output_dir: str = "runs/ros_train"
    """train: folder for the atomic training checkpoints (checkpoints/) and the greedy policy (policy.safetensors)."""
    train_checkpoint_every: int = 10
    """train: write a training checkpoint every this many episodes."""
    train_resume: bool = True
    """train: continue from the newest valid training checkpoint in train_output_dir/checkpoints when there is one."""
    train_keep_checkpoints: int = 2
    """train: keep only this many newest training checkpoints (each holds the replay buffer), as dog-train --keep-checkpoints."""
    hold_after_s: float = ExecutorNodeConfig().hold_after_s
    """The executor's hold_after_s: a state this much sim time after the last decision means the executor held the dog, so the gait restarts from the stance."""
    restart_stand_s: float = 3.0
    """After a hold (the node starts mid-episode, or its decisions stopped for hold_after_s) it publishes nothing for at most this long (sim s), so the executor's hold lets the dog settle before the gait restarts."""
    restart_still_s: float = 0.1
    """The gait restarts sooner, once the held dog has been still for this long (sim s): every joint slower than still_joint_velocity_radps and the IMU's angular velocity below still_angular_velocity_radps."""
    still_joint_velocity_radps: float = 0.1
    """Stillness before a restart: the largest joint speed (rad/s)."""
    still_angular_velocity_radps: float = 0.05
    """Stillness before a restart: the largest IMU angular velocity component (rad/s)."""
    restart_tracking_error_rad: float = 0.5
    """run: when the joint state is farther than this (rad, any joint) from the last targets on restart_tracking_error_decisions decisions in a row (after a hold: from the stance, on the first), the node publishes nothing and restarts the gait as after a hold: the dog is not following them (no executor, the drives in damping)."""
    restart_tracking_error_decisions: int = 3
    """run: decisions in a row past restart_tracking_error_rad before the gait restarts; a single one is a fast gait's peak (the bound reaches 0.51 rad in realtime), not a dog that does not follow."""
    resubscribe_after_s: float = 2.0
    """Make the joint_states or imu subscription anew after this many wall seconds without a message while the topic has a publisher: a reader that discovery did not match after a respawn (0 = never)."""
    diagnostics_period_s: float = 1.0
    """Publish /diagnostics (rejected messages per topic and reason, decisions, restarts) every this many wall seconds (0 = never)."""

    def __post_init__(self) -> None:
        check_choice("mode", self.mode, DECISION_MODES)
        check_choice("executor", self.executor, EXECUTORS)
        check_choice("observation", self.observation, (AUTO, *OBSERVATIONS))
        check_choice("action_set", self.action_set, (AUTO, *ACTION_SETS))
        if not self.policy:
            raise ValueError("policy must be trot, shipped or a checkpoint path")
        if self.train_episodes < 1 or self.train_checkpoint_every < 1 or self.train_seed < 0:
            raise ValueError("train_episodes and train_checkpoint_every must be >= 1 and train_seed >= 0")
        if self.train_keep_checkpoints < 1:
            raise ValueError(f"train_keep_checkpoints must be >= 1, got {self.train_keep_checkpoints}")
        if not self.hold_after_s > 0:
            raise ValueError(f"hold_after_s must be > 0, got {self.hold_after_s!r}")
        if not 0 <= self.restart_stand_s < 60:
            raise ValueError(f"restart_stand_s must be >= 0 (and < 60), got {self.restart_stand_s!r}")
        check_positive("diagnostics_period_s", self.diagnostics_period_s, allow_zero=True)
        if not 0 <= self.resubscribe_after_s <= 3600:
            raise ValueError(f"resubscribe_after_s must be >= 0 (and <= 3600; 0 = never), got {self.resubscribe_after_s!r}")
        if not 0 < self.restart_still_s <= 10:
            raise ValueError(f"restart_still_s must be > 0 (and <= 10), got {self.restart_still_s!r}")
        for name in ("still_joint_velocity_radps", "still_angular_velocity_radps"):
            if not 0 < getattr(self, name) <= 10:
                raise ValueError(f"{name} must be > 0 (and <= 10), got {getattr(self, name)!r}")
        if not 0 < self.restart_tracking_error_rad <= 10:
            raise ValueError(f"restart_tracking_error_rad must be > 0 (and <= 10), got {self.restart_tracking_error_rad!r}")
        if not 1 <= self.restart_tracking_error_decisions <= 100:
            raise ValueError("restart_tracking_error_decisions must be 1..100, got "
                             f"{self.restart_tracking_error_decisions!r}")
        if not self.train_output_dir:
            raise ValueError("train_output_dir must not be empty")


OPEN_LOOP_STEERING = {"steering": "trot", "steering_bound": "bound"}
"""policy values of the command map (no learning), and the gait each turns with."""


def parameter_specs() -> list[ParamSpec]:
    """All parameters of the node, generated from its dataclasses."""
    return (specs_from_dataclass(DecisionNodeConfig) + specs_from_dataclass(ControllerConfig, fields=("robot", "decision_period_s"))
            + specs_from_dataclass(CommandLimits))


def resolve_policy(config: DecisionNodeConfig, base: ControllerConfig):
    """(greedy policy or None for the trot, ControllerConfig it acts in); refuses a checkpoint whose contract differs."""
    def env_for(observation: str, action_set: str) -> ControllerConfig:
        return dataclasses.replace(base, observation=base.observation if observation == AUTO else observation,
                                   action_set=base.action_set if action_set == AUTO else action_set)

    if config.policy == "trot":
        return None, env_for(config.observation, config.action_set)
    if config.policy in OPEN_LOOP_STEERING:
        return None, dataclasses.replace(base, task="command", observation="command", action_set="steering",
                                         steering=SteeringConfig(turn_gait=OPEN_LOOP_STEERING[config.policy]))
    path = named_policy_path(config.policy) or Path(config.policy)
    policy = load_policy(path)
    have = policy.contract
    check_robot(have, base.robot, f"{path} (parameter robot)")
    if have.task == "command":
        env_config = controller_config_for(have, robot=base.robot)
        for name in ("observation", "action_set"):
            if getattr(config, name) not in (AUTO, getattr(have, name)):
                raise PolicyContractError(f"{path}: the policy's {name} is {getattr(have, name)!r}, "
                                               f"not {getattr(config, name)!r}")
        return policy, env_config
    env_config = env_for(have.observation if config.observation == AUTO else config.observation,
                         have.action_set if config.action_set == AUTO else config.action_set)
    # The gait generator the policy drives is the policy's (the shipped robust policy walks instead of trotting).
    from_contract = controller_config_for(have)
    env_config = dataclasses.replace(env_config, trot=from_contract.trot, actions=from_contract.actions)
    problems = have.mismatches(policy_contract(env_config))
    if problems:
        raise PolicyContractError(f"{path}: policy contract mismatch: " + "; ".join(problems))
    return policy, env_config


@dataclass(frozen=True)
class PatrolNodeConfig:
    """How the patrol node runs."""

    rate_hz: float = 10.0
    """cmd_vel messages per wall second (teleop convention: 10)."""
    stop_for_s: float = 1.0
    """At the end, publish the stop command for this long (wall seconds), then exit 0."""
    odom_timeout_s: float = 0.5
    """Odometry not advancing for this long (wall seconds) stops the patrol: one stop command, then silence until it moves."""
    executor: str = "single"
    """rclpy executor: events or single."""
    diagnostics_period_s: float = 1.0
    """Publish /diagnostics (rejected messages per topic and reason) every this many wall seconds (0 = never)."""

    def __post_init__(self) -> None:
        check_positive("rate_hz", self.rate_hz)
        check_positive("stop_for_s", self.stop_for_s, allow_zero=True)
        check_positive("odom_timeout_s", self.odom_timeout_s)
        check_choice("executor", self.executor, EXECUTORS)
        check_positive("diagnostics_period_s", self.diagnostics_period_s, allow_zero=True)


def patrol_parameter_specs() -> list[ParamSpec]:
    """All parameters of the patrol node, generated from its dataclasses."""
    return specs_from_dataclass(PatrolNodeConfig) + specs_from_dataclass(PatrolConfig)
