"""The controller around a policy: its documented defaults and the combinations it refuses."""

from __future__ import annotations

import math
import re

import pytest

from dog_common.robots import BIONIC_DOG
from dqn_decision.actions import ActionSetConfig, SteeringConfig
from dqn_decision.controller import CONTROLLER_FIELDS, ControllerConfig
from dqn_decision.gait import TrotConfig
from joint_executor.pd import PDGains


def test_the_default_controller_is_the_papers_forward_walk():
    c = ControllerConfig()
    assert (c.robot, c.task, c.action_set, c.observation, c.decision_period_s) == (
        "bionic_dog", "forward", "phase_stride", "paper", 0.05)
    assert c.spec is BIONIC_DOG
    assert (c.pd, c.trot, c.actions, c.steering) == (PDGains(), TrotConfig(), ActionSetConfig(), SteeringConfig())
    assert CONTROLLER_FIELDS == ("robot", "task", "action_set", "observation", "decision_period_s", "pd", "trot",
                                 "actions", "steering")
    fields = c.fields()
    assert list(fields) == list(CONTROLLER_FIELDS) and fields["trot"] is c.trot and fields["task"] == "forward"
    assert ControllerConfig(**fields) == c


def test_the_command_task_goes_with_steering_and_the_command_observation():
    command = ControllerConfig(task="command", action_set="steering", observation="command")
    assert command.task == "command"
    for bad in ({"task": "command"}, {"task": "command", "action_set": "steering"},
                {"task": "command", "observation": "command"}, {"action_set": "steering"},
                {"observation": "command"}, {"action_set": "steering", "observation": "command"}):
        with pytest.raises(ValueError, match="^the command task goes with action_set steering and observation "
                                             "command, and only it$"):
            ControllerConfig(**bad)


@pytest.mark.parametrize("name, value, message", [
    ("task", "sprint", "task must be one of ('forward', 'command'), got 'sprint'"),
    ("action_set", "joystick", "action_set must be one of ('phase_stride', 'paper', 'steering'), got 'joystick'"),
    ("observation", "camera", "observation must be one of ('paper', 'extended', 'command'), got 'camera'"),
    ("robot", "cat", "unknown robot 'cat'"),
    ("decision_period_s", 0.0, "decision_period_s must be a finite number > 0, got 0.0"),
    ("decision_period_s", -0.05, "decision_period_s must be a finite number > 0, got -0.05"),
    ("decision_period_s", math.inf, "decision_period_s must be a finite number > 0, got inf"),
    ("decision_period_s", math.nan, "decision_period_s must be a finite number > 0, got nan"),
])
def test_bad_settings_are_refused_with_what_is_wrong(name, value, message):
    with pytest.raises(ValueError, match="^" + re.escape(message)):
        ControllerConfig(**{name: value})


def test_other_kinds_and_periods_are_accepted():
    config = ControllerConfig(action_set="paper", observation="extended", decision_period_s=1e-6)
    assert config.decision_period_s == 1e-6
