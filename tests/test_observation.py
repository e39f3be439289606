"""Observations by value: the blocks a deployment reads from the contract, and what each holds."""

from __future__ import annotations

import numpy as np

from dqn_decision.observation import (SENSOR_SLICES, build_observation, command_features, observation_layout,
                                      sensor_slices)

COMMAND_TAIL = [("stride_difference", 1, "m, (right − left)/2"), ("swing_scale", 1, "0–1"),
                ("command_forward", 1, "m/s"), ("command_yaw_rate", 1, "rad/s"),
                ("heading_error", 1, "rad, clipped to ±0.5")]


def test_the_command_observation_layout_names_every_block_and_its_unit():
    layout = observation_layout("command")
    assert [(b["name"], b["size"], b["unit"]) for b in layout] == [
        ("joint_targets_now", 12, "rad, joint order"), ("joint_targets_previous", 12, "rad, joint order"),
        ("imu_roll_pitch", 2, "rad"), ("imu_angular_velocity", 3, "rad/s, body x y z"),
        ("joint_positions", 12, "rad, joint order"), ("joint_velocities_x0.1", 12, "0.1 rad/s, joint order"),
        ("phase_sin_cos_stride", 3, "sin, cos of 2π·phase; stride m"), *COMMAND_TAIL]
    assert [b["start"] for b in layout] == [0, 12, 24, 26, 29, 41, 53, 56, 57, 58, 59, 60]
    assert observation_layout("extended") == layout[:7] and observation_layout("paper") == layout[:2]


def test_sensor_slices_point_at_the_sensor_blocks():
    assert sensor_slices() == SENSOR_SLICES == {"roll_pitch": slice(24, 26), "gyro": slice(26, 29),
                                                 "joint_positions": slice(29, 41), "joint_velocities": slice(41, 53)}


def test_the_command_observation_holds_its_features_and_a_default_phase_of_zero():
    features = command_features(0.01, 0.5, 0.6, -0.2, -0.3)
    assert features == (0.01, 0.5, 0.6, -0.2, -0.3)
    assert command_features(0, 0, 0, 0, -0.9)[4] == -0.5 and command_features(0, 0, 0, 0, 0.9)[4] == 0.5
    obs = build_observation("command", np.zeros(12), np.zeros(12), (1.0, 0.0, 0.0, 0.0), np.zeros(3), np.zeros(12),
                            np.zeros(12), command_features=features)
    assert obs.dtype == np.float32 and obs.shape == (61,)
    assert obs[53:56].tolist() == [0.0, 1.0, 0.0], "phase 0: sin 0, cos 1; stride 0"
    np.testing.assert_array_equal(obs[56:], np.float32(features))
