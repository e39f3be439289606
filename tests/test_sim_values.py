"""Small sim_bridge pieces by value: the reward sample's read-outs, the heading a straight holds from a fresh
reference, the episode seeds, a reset's terrain from its seed, the fall height against the robot's standing height."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from dog_common.command import VelocityCommand
from dog_common.robots import BIONIC_DOG, get_robot
from sim_bridge.node_config import EpisodeConfig, draw_episode_seeds
from sim_bridge.physics import DogPhysics
from sim_bridge.reward import CommandRewardConfig, HeadingReference, sample_physics
from sim_bridge.terrain import TerrainConfig


def test_the_reward_sample_reads_the_torso_where_it_is():
    physics = DogPhysics()
    physics.reset(seed=0)
    physics.data.qpos[0:3] = (1.25, -0.5, 0.6)
    physics.data.qpos[3:7] = (math.cos(0.2), 0.0, 0.0, math.sin(0.2))  # 0.4 rad about z
    mujoco.mj_forward(physics.model, physics.data)
    s = sample_physics(physics)
    assert (s.torso_x_m, s.torso_y_m) == (1.25, -0.5) and s.yaw_rad == pytest.approx(0.4)
    assert s.yaw_rad == physics.yaw_rad and (s.roll_rad, s.pitch_rad) == tuple(physics.rpy_rad[:2])
    assert np.array_equal(s.foot_x_m, physics.foot_positions_world_m[:, 0])


def test_a_fresh_heading_reference_holds_the_heading_it_started_with():
    straight, turn = VelocityCommand(0.5, 0.0), VelocityCommand(0.3, 0.4)
    h = HeadingReference()
    assert h.update(straight, 0.3, 0.05) == pytest.approx(0.3), "the first straight holds heading 0"
    assert h.error(0.1) == pytest.approx(0.1)
    h.reset(1.0)
    assert h.update(straight, 1.2, 0.05) == pytest.approx(0.2)
    assert h.update(turn, 2.0, 0.05) == 0.0 and h.update(straight, 2.1, 0.05) == pytest.approx(0.1)


def test_the_tracking_sigmas_are_refused_word_for_word():
    for bad in (dict(forward_sigma_mps=0.0), dict(yaw_sigma_radps=0.0)):
        with pytest.raises(ValueError) as refused:
            CommandRewardConfig(**bad)
        assert str(refused.value) == "the tracking sigmas must be > 0"


def test_the_episode_seeds_of_a_generator():
    assert draw_episode_seeds(np.random.default_rng(7)) == (2029167941, 1342382292), "pinned: env and sim node draw these"
    rng = np.random.default_rng(11)
    seeds = [draw_episode_seeds(rng) for _ in range(200)]
    assert all(0 <= a < 2**31 and 0 <= b < 2**31 for a, b in seeds)
    assert max(max(a, b) for a, b in seeds) > 2**30, "the whole range is drawn"


def test_a_reset_builds_the_ground_of_its_seed():
    physics = DogPhysics(terrain=TerrainConfig(kind="bumps"))
    physics.reset(seed=5)
    first = physics.terrain.heights_m.copy()
    physics.reset(seed=6)
    assert not np.array_equal(physics.terrain.heights_m, first)
    physics.reset(seed=5)
    assert np.array_equal(physics.terrain.heights_m, first) and not physics.diverged


def test_the_fall_height_must_lie_below_the_standing_torso():
    standing = BIONIC_DOG.geometry.home_torso_height_m
    EpisodeConfig(fall_height_m=standing - 1e-6).check_robot(BIONIC_DOG)
    with pytest.raises(ValueError) as refused:
        EpisodeConfig(fall_height_m=standing).check_robot(BIONIC_DOG)
    assert str(refused.value) == (f"fall_height_m={standing!r} is not below bionic_dog's standing torso height {standing} m "
                                  f"(its spec's fall height: {BIONIC_DOG.fall_height_m} m)")
    go1 = get_robot("go1")
    with pytest.raises(ValueError, match="go1's standing torso height"):
        EpisodeConfig(fall_height_m=go1.geometry.home_torso_height_m + 0.1).check_robot(go1)


def test_an_unseeded_reset_draws_its_ground_seed_over_the_whole_range(monkeypatch):
    from sim_bridge import physics as physics_module
    from sim_bridge.terrain import Terrain, grid_shape

    seeds = []
    generate = Terrain.generate.__func__
    monkeypatch.setattr(physics_module.Terrain, "generate",
                        classmethod(lambda cls, config, seed: seeds.append(seed) or generate(cls, config, seed)))
    physics = DogPhysics(terrain=TerrainConfig(kind="bumps", difficulty=0.5))
    for _ in range(64):
        physics.reset()
    physics.reset(seed=12)
    assert seeds[-1] == 12, "a seeded reset builds the ground of its own seed"
    assert all(0 <= s < 2**31 for s in seeds) and max(seeds) > 2**30 and len(set(seeds)) == len(seeds)
    assert np.array_equal(Terrain(TerrainConfig()).heights_m, np.zeros(grid_shape())), "flat ground"


def _refused(make, message, **values):
    with pytest.raises(ValueError) as refused:
        make(**values)
    assert str(refused.value) == message


def test_terrain_settings_are_refused_at_their_edges_word_for_word():
    TerrainConfig(difficulty=0.0)
    TerrainConfig(difficulty=3.0, steps_per_flight=1, slope_deg=29.9, start_flat_m=-2.9)
    TerrainConfig(slope_deg=1e-3, start_flat_m=55.9)
    _refused(TerrainConfig, "terrain_difficulty must lie in [0, 3], got 3.0000001", difficulty=3.0000001)
    _refused(TerrainConfig, "terrain_difficulty must lie in [0, 3], got nan", difficulty=math.nan)
    for name in ("bump_height_m", "bump_spacing_m", "slope_length_m", "step_rise_m", "step_run_m", "mixed_segment_m"):
        _refused(TerrainConfig, f"{name} must be a finite number > 0, got 0.0", **{name: 0.0})
        _refused(TerrainConfig, f"{name} must be a finite number > 0, got inf", **{name: math.inf})
        TerrainConfig(**{name: 1e-3})
    for slope in (0.0, 30.0, math.nan, -1.0):
        _refused(TerrainConfig, f"slope_deg must lie in (0, 30), got {slope!r}", slope_deg=slope)
    _refused(TerrainConfig, "steps_per_flight must be >= 1, got 0", steps_per_flight=0)
    for start in (-3.0, 56.0, math.inf):
        _refused(TerrainConfig, f"start_flat_m must lie in (-3.0, 56.0), got {start!r}", start_flat_m=start)


def test_the_command_reward_settings_are_refused_word_for_word():
    _refused(CommandRewardConfig, "CommandRewardConfig.k_track_yaw must be finite and >= 0, got -1.0", k_track_yaw=-1.0)



def test_a_model_with_text_beyond_ascii_is_read_in_an_ascii_locale():
    import locale

    previous = locale.setlocale(locale.LC_CTYPE)
    try:
        locale.setlocale(locale.LC_CTYPE, "C")
        assert locale.getpreferredencoding(False) in ("ANSI_X3.4-1968", "ASCII", "US-ASCII")
        assert get_robot("go1").model_file.read_bytes().decode("utf-8") != get_robot("go1").model_file.read_bytes().decode(
            "ascii", "replace"), "go1.xml cites its figures with characters beyond ASCII"
        physics = DogPhysics(terrain=TerrainConfig(kind="bumps"), robot="go1")
        assert physics.terrain_config.kind == "bumps"
    finally:
        locale.setlocale(locale.LC_CTYPE, previous)
