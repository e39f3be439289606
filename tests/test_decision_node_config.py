"""The decision node's settings: the documented defaults, and each refusal at the edge of its range."""

from __future__ import annotations

import dataclasses
import math

import pytest

from dqn_decision.node_config import AUTO, DECISION_MODES, DecisionNodeConfig

DOCUMENTED = {
    "mode": "run", "policy": "shipped", "observation": "auto", "action_set": "auto", "executor": "events",
    "train_preset": "tuned", "train_episodes": 400, "train_seed": 0, "train_output_dir": "runs/ros_train",
    "train_checkpoint_every": 10, "train_resume": True, "train_keep_checkpoints": 2, "hold_after_s": 0.1,
    "restart_stand_s": 3.0, "restart_still_s": 0.1, "still_joint_velocity_radps": 0.1,
    "still_angular_velocity_radps": 0.05, "restart_tracking_error_rad": 0.5, "restart_tracking_error_decisions": 3,
    "resubscribe_after_s": 2.0, "diagnostics_period_s": 1.0,
}
"""The defaults of docs/parameters.md's dqn_decision table (test_ros_harness.py checks the table is the node's)."""


def test_the_defaults_are_the_documented_ones():
    config = DecisionNodeConfig()
    assert {f.name: getattr(config, f.name) for f in dataclasses.fields(config)} == DOCUMENTED
    assert all(type(getattr(config, name)) is type(value) for name, value in DOCUMENTED.items())
    assert AUTO == "auto" and DECISION_MODES == ("run", "train")


EDGES = [
    # (field, accepted values, refused values)
    ("train_episodes", (1,), (0,)),
    ("train_checkpoint_every", (1,), (0,)),
    ("train_seed", (0,), (-1,)),
    ("train_keep_checkpoints", (1,), (0,)),
    ("hold_after_s", (1e-9,), (0.0, -0.1)),
    ("restart_stand_s", (0.0, 59.9), (60.0, -1e-9)),
    ("diagnostics_period_s", (0.0,), (-1e-9, math.inf, math.nan)),
    ("resubscribe_after_s", (0.0, 3600.0), (3600.1, -1e-9)),
    ("restart_still_s", (1e-9, 10.0), (0.0, 10.01)),
    ("still_joint_velocity_radps", (1e-9, 10.0), (0.0, 10.01)),
    ("still_angular_velocity_radps", (1e-9, 10.0), (0.0, 10.01)),
    ("restart_tracking_error_rad", (1e-9, 10.0), (0.0, 10.01)),
    ("restart_tracking_error_decisions", (1, 100), (0, 101)),
]


@pytest.mark.parametrize("name, accepted, refused", EDGES, ids=[e[0] for e in EDGES])
def test_each_setting_is_refused_just_outside_its_range_and_only_there(name, accepted, refused):
    for value in accepted:
        assert getattr(DecisionNodeConfig(**{name: value}), name) == value
    for value in refused:
        with pytest.raises(ValueError, match=f"^{name} must" if name not in ("train_episodes", "train_checkpoint_every",
                                                                           "train_seed")
                           else "^train_episodes and train_checkpoint_every must be >= 1 and train_seed >= 0$"):
            DecisionNodeConfig(**{name: value})


@pytest.mark.parametrize("name, good, bad", [
    ("mode", "train", "learn"), ("executor", "single", "multi"),
    ("observation", "extended", "camera"), ("action_set", "paper", "joystick"),
])
def test_choices_are_checked_by_name(name, good, bad):
    assert getattr(DecisionNodeConfig(**{name: good}), name) == good
    assert getattr(DecisionNodeConfig(**{name: AUTO if name in ("observation", "action_set") else good}), name)
    with pytest.raises(ValueError, match=f"^{name} must be one of"):
        DecisionNodeConfig(**{name: bad})


def test_empty_paths_are_refused():
    with pytest.raises(ValueError, match="^policy must be trot, shipped or a checkpoint path$"):
        DecisionNodeConfig(policy="")
    with pytest.raises(ValueError, match="^train_output_dir must not be empty$"):
        DecisionNodeConfig(train_output_dir="")
