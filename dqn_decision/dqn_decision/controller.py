"""The controller around a policy: task, action set, observation, decision period and PD gains; shared by the
decision node and the env, so that the node never imports the env."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field

from dog_common.robots import BIONIC_DOG, DEFAULT_ROBOT, RobotSpec, get_robot
from joint_executor.pd import PDGains
from sim_bridge.reward import TASKS

from .actions import ACTION_SETS, ActionSetConfig, SteeringConfig
from .gait import TrotConfig
from .observation import OBSERVATIONS


@dataclass(frozen=True)
class ControllerConfig:
    """What turns a policy's action into joint targets and its inputs into an observation."""

    robot: str = DEFAULT_ROBOT
    """Robot: a name in dog_common.robots.ROBOTS (bionic_dog: the paper's dog) or a robot spec file (.yaml beside its MJCF)."""
    task: str = "forward"
    """forward: walk ahead (the paper's reward); command: follow velocity commands (steering actions, command observation, tracking reward)."""
    action_set: str = "phase_stride"
    """Discrete action set: phase_stride (rates × strides over a trot generator), paper (12 poses) or steering (command task)."""
    observation: str = "paper"
    """Observation: paper ([a_t, a_{t−1}], 24-D), extended (adds IMU, joint states, gait phase) or command (adds the command)."""
    decision_period_s: float = BIONIC_DOG.decision_period_s
    """Time between two decisions (targets are held in between)."""
    pd: PDGains = field(default_factory=PDGains)
    trot: TrotConfig = field(default_factory=TrotConfig)
    actions: ActionSetConfig = field(default_factory=ActionSetConfig)
    steering: SteeringConfig = field(default_factory=SteeringConfig)

    def __post_init__(self) -> None:
        get_robot(self.robot)
        if self.task not in TASKS:
            raise ValueError(f"task must be one of {tuple(TASKS)}, got {self.task!r}")
        if (self.task == "command") != (self.action_set == "steering") or (self.task == "command") != (self.observation == "command"):
            raise ValueError("the command task goes with action_set steering and observation command, and only it")
        if self.action_set not in ACTION_SETS:
            raise ValueError(f"action_set must be one of {tuple(ACTION_SETS)}, got {self.action_set!r}")
        if self.observation not in OBSERVATIONS:
            raise ValueError(f"observation must be one of {tuple(OBSERVATIONS)}, got {self.observation!r}")
        if not (math.isfinite(self.decision_period_s) and self.decision_period_s > 0):
            raise ValueError(f"decision_period_s must be a finite number > 0, got {self.decision_period_s!r}")

    @property
    def spec(self) -> RobotSpec:
        """The robot's spec."""
        return get_robot(self.robot)

    def fields(self) -> dict:
        """The field values by name (not copied deeper)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}


CONTROLLER_FIELDS = tuple(f.name for f in dataclasses.fields(ControllerConfig))
"""Fields of ControllerConfig; EnvConfig has each of them, with the same meaning."""
