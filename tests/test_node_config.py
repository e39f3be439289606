"""The nodes' settings (joint_executor's and sim_bridge's node_config): what each refuses, and the message why."""

from __future__ import annotations

import pytest

from joint_executor.node_config import ExecutorNodeConfig


def _fast_robot(tmp_path):
    """The bundled dog stepped at 1 ms instead of 2 ms, as a spec file."""
    import yaml

    from dog_common.robots import BIONIC_DOG

    (tmp_path / "fast_dog.xml").write_text(BIONIC_DOG.model_file.read_text().replace('timestep="0.002"',
                                                                                      'timestep="0.001"'))
    spec = {"name": "fast_dog", "model": "fast_dog.xml", "leg_layout": BIONIC_DOG.leg_layout, "physics_dt_s": 0.001,
            "legs": [{"name": leg.name, "left": leg.left, "front": leg.front, "joints": list(leg.joints),
                      "foot_site": leg.foot_site, "foot_geom": leg.foot_geom} for leg in BIONIC_DOG.legs],
            "paper_joint_names": list(BIONIC_DOG.paper_joint_names)}
    path = tmp_path / "fast_dog.yaml"
    path.write_text(yaml.safe_dump(spec, sort_keys=False))
    return str(path)


@pytest.mark.parametrize("field, value, message", [
    ("mode", "fast", "mode must be one of ('lockstep', 'realtime'), got 'fast'"),
    ("executor", "multi", "executor must be one of ('events', 'single'), got 'multi'"),
    ("target_timeout_s", 0.0, "target_timeout_s must be a finite number > 0, got 0.0"),
    ("hold_settle_s", -0.1, "hold_settle_s must be a finite number >= 0, got -0.1"),
    ("diagnostics_period_s", -1.0, "diagnostics_period_s must be a finite number >= 0, got -1.0"),
    ("decision_period_s", 0.0, "decision_period_s must be a finite number > 0, got 0.0"),
    ("target_tolerance_rad", -0.01, "target_tolerance_rad must be a finite number >= 0, got -0.01"),
    ("hold_after_s", 0.05, "hold_after_s must be longer than one decision period (0.05 s), got 0.05"),
])
def test_executor_settings_refused_with_the_reason(field, value, message):
    with pytest.raises(ValueError) as info:
        ExecutorNodeConfig(**{field: value})
    assert str(info.value) == message


def test_executor_settings_that_may_be_zero():
    config = ExecutorNodeConfig(hold_settle_s=0.0, diagnostics_period_s=0.0, target_tolerance_rad=0.0)
    assert (config.hold_settle_s, config.diagnostics_period_s, config.target_tolerance_rad) == (0.0, 0.0, 0.0)


def test_executor_step_counts_are_the_robots_physics_steps(tmp_path):
    robot = _fast_robot(tmp_path)
    with pytest.raises(ValueError) as info:
        ExecutorNodeConfig(robot=robot)
    assert str(info.value) == ("max_target_age_steps must be 0 (off) or at least one decision period (50 steps) and "
                               "fewer than hold_after_s (100 steps), got 30")
    config = ExecutorNodeConfig(robot=robot, decision_period_s=0.051, max_target_age_steps=60)
    assert config.decision_period_s == 0.051


@pytest.mark.parametrize("field, value, message", [
    ("robot", "go7", "unknown robot 'go7': one of ('bionic_dog', 'go1', 'go2') or a spec file (.yaml)"),
    ("mode", "fast", "mode must be one of ('lockstep', 'realtime'), got 'fast'"),
    ("executor", "multi", "executor must be one of ('events', 'single'), got 'multi'"),
    ("task", "dance", "task must be one of ('forward', 'command'), got 'dance'"),
    ("cmd_timeout_s", 0.0, "cmd_timeout_s must be a finite number > 0, got 0.0"),
    ("realtime_factor", 0.0, "realtime_factor must be a finite number > 0, got 0.0"),
    ("lockstep_resend_s", 0.0, "lockstep_resend_s must be a finite number > 0, got 0.0"),
    ("status_period_s", -1.0, "status_period_s must be a finite number >= 0, got -1.0"),
    ("diagnostics_period_s", -1.0, "diagnostics_period_s must be a finite number >= 0, got -1.0"),
    ("effort_timeout_s", 0.0, "effort_timeout_s must be a finite number > 0, got 0.0"),
    ("damping_nms_per_rad", 0.0, "damping_nms_per_rad must be a finite number > 0, got 0.0"),
    ("max_catch_up_steps", 0, "max_catch_up_steps must be >= 1, got 0"),
    ("max_effort_age_steps", -1, "max_effort_age_steps must be >= 0, got -1"),
    ("seed", -1, "seed must be >= 0, got -1"),
    ("seed", 2**63, f"seed must be >= 0, got {2**63}"),
    ("odom_frame", "", "odom_frame must not be empty"),
    ("base_frame", "", "base_frame must not be empty"),
    ("imu_frame", "", "imu_frame must not be empty"),
])
def test_sim_settings_refused_with_the_reason(field, value, message):
    from sim_bridge.node_config import SimNodeConfig

    with pytest.raises(ValueError) as info:
        SimNodeConfig(**{field: value})
    assert str(info.value) == message


def test_sim_settings_at_their_limits():
    from sim_bridge.node_config import SimNodeConfig

    config = SimNodeConfig(status_period_s=0.0, diagnostics_period_s=0.0, max_catch_up_steps=1,
                           max_effort_age_steps=0, seed=2**63 - 1)
    assert (config.status_period_s, config.max_catch_up_steps, config.seed) == (0.0, 1, 2**63 - 1)


@pytest.mark.parametrize("field, value, message", [
    ("decision_period_s", 0.0, "decision_period_s must be a finite number > 0, got 0.0"),
    ("episode_s", 0.0, "episode_s must be a finite number > 0, got 0.0"),
    ("fall_height_m", 0.0, "fall_height_m must be a finite number > 0, got 0.0"),
    ("fall_angle_rad", 0.0, "fall_angle_rad must be a finite number > 0, got 0.0"),
    ("reset_joint_noise_rad", -0.01, "reset_joint_noise_rad must be a finite number >= 0, got -0.01"),
    ("decision_period_s", 0.051, "decision_period_s=0.051 is not a multiple of the physics step 0.002"),
    ("terrain", "lava", "terrain must be one of ('flat', 'bumps', 'slope', 'steps', 'mixed'), got 'lava'"),
    ("terrain_difficulty", 3.5, "terrain_difficulty must lie in [0, 3], got 3.5"),
])
def test_episode_settings_refused_with_the_reason(field, value, message):
    from sim_bridge.node_config import EpisodeConfig

    with pytest.raises(ValueError) as info:
        EpisodeConfig(**{field: value})
    assert str(info.value) == message
    assert EpisodeConfig(reset_joint_noise_rad=0.0).reset_joint_noise_rad == 0.0
