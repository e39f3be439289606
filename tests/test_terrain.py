"""Terrain generation, the height-above-ground fall rule, randomized dynamics and the latency buffer."""

from __future__ import annotations

import dataclasses
import math

import mujoco
import numpy as np
import pytest

from dog_learning.curriculum import CurriculumConfig, TerrainCurriculum
from dog_learning.env import BionicDogEnv, EnvConfig
from sim_bridge.physics import DogPhysics, PhysicsConfig
from dog_common.attitude import has_fallen
from sim_bridge.randomization import (COMPONENTS, EpisodeDynamics, LatencyBuffer, RandomizationRanges, check_components,
                                      draw_dynamics)
from sim_bridge.terrain import (CELL_M, TAPER_M, TERRAINS, X_MAX_M, Terrain, TerrainConfig, generate_heights, grid_axes,
                                model_xml)

ROUGH = [k for k in TERRAINS if k != "flat"]


@pytest.mark.parametrize("kind", ROUGH)
def test_same_seed_same_ground_and_heights_within_bounds(kind):
    config = TerrainConfig(kind=kind)
    a, b = generate_heights(config, 7), generate_heights(config, 7)
    np.testing.assert_array_equal(a, b)
    assert a.min() >= 0.0 and a.max() <= config.max_height_m + 1e-12
    assert a.max() > 0.5 * config.max_height_m, "the asked size must be reached somewhere"
    x, _ = grid_axes()
    assert np.all(a[:, x < config.start_flat_m] == 0.0), "the dog starts on level ground"
    assert np.all(a[:, x >= X_MAX_M] == 0.0), "the far end tapers back to the plane"
    half = generate_heights(dataclasses.replace(config, difficulty=0.5), 7)
    assert half.max() <= 0.5 * config.max_height_m + 1e-12
    assert np.all(generate_heights(dataclasses.replace(config, difficulty=0.0), 7) == 0.0)


def test_bumps_and_mixed_change_with_the_seed_and_features_have_their_sizes():
    for kind in ("bumps", "mixed"):
        assert not np.array_equal(generate_heights(TerrainConfig(kind=kind), 1), generate_heights(TerrainConfig(kind=kind), 2))
    slope = TerrainConfig(kind="slope")
    x, _ = grid_axes()
    row = generate_heights(slope, 0)[0][x < X_MAX_M - TAPER_M]
    grade = np.diff(row) / CELL_M
    assert np.max(np.abs(grade)) == pytest.approx(np.tan(np.radians(slope.slope_deg)), rel=1e-6)
    steps = TerrainConfig(kind="steps")
    rises = np.diff(generate_heights(steps, 0)[0][x < X_MAX_M - TAPER_M])
    assert set(np.round(np.abs(rises[rises != 0]), 9)) == {steps.step_rise_m}
    with pytest.raises(ValueError, match="terrain must be one of"):
        TerrainConfig(kind="lava")
    with pytest.raises(ValueError, match="terrain_difficulty"):
        TerrainConfig(kind="bumps", difficulty=float("nan"))


def test_height_at_is_the_heightfield_mujoco_collides_with():
    physics = DogPhysics(PhysicsConfig(), terrain=TerrainConfig(kind="bumps"))
    physics.reset(11)
    rng = np.random.default_rng(0)
    geomgroup = np.zeros(6, dtype=np.uint8)
    geomgroup[0] = 1
    for x, y in zip(rng.uniform(1.0, 20.0, 50), rng.uniform(-2.0, 2.0, 50)):
        geom_id = np.array([-1], dtype=np.int32)
        distance = mujoco.mj_ray(physics.model, physics.data, np.array([x, y, 2.0]), np.array([0.0, 0.0, -1.0]),
                                 geomgroup, 1, physics.torso_body_id, geom_id)
        assert geom_id[0] in physics.ground_geom_ids
        assert 2.0 - distance == pytest.approx(physics.ground_height_m(x, y), abs=1.5e-3)
    assert physics.ground_height_m(-10.0, 0.0) == 0.0, "outside the heightfield the plane is the ground"


def test_the_fall_rule_measures_height_above_the_local_ground():
    physics = DogPhysics(PhysicsConfig(), terrain=TerrainConfig(kind="slope"))
    physics.reset(0)
    x = 3.5
    ground = physics.ground_height_m(x, 0.0)
    assert ground > 0.3
    physics.data.qpos[0], physics.data.qpos[2] = x, ground + 0.35
    assert physics.torso_height_m > 0.40 and physics.torso_height_above_ground_m == pytest.approx(0.35)
    assert has_fallen(physics.torso_height_above_ground_m, 0.0, 0.0, 0.40, 0.7), "0.35 m above the slope is a fall"
    physics.data.qpos[2] = ground + 0.6
    assert not has_fallen(physics.torso_height_above_ground_m, 0.0, 0.0, 0.40, 0.7)
    assert has_fallen(0.6, 0.0, -0.71, 0.40, 0.7) and has_fallen(0.6, 0.71, 0.0, 0.40, 0.7)


def test_env_and_terrain_model_share_the_ground_and_flat_stays_the_plain_model():
    assert model_xml("<x/>", TerrainConfig()) == "<x/>"
    env = BionicDogEnv(EnvConfig(terrain="steps", terrain_difficulty=0.5))
    _, info = env.reset(seed=5)
    again = BionicDogEnv(EnvConfig(terrain="steps", terrain_difficulty=0.5))
    again.reset(seed=5)
    np.testing.assert_array_equal(env.physics.terrain.heights_m, again.physics.terrain.heights_m)
    assert info["ground_height_m"] == pytest.approx(0.001)
    assert BionicDogEnv().physics.hfield_id == -1


def test_randomization_draws_within_ranges_and_is_nominal_when_off():
    ranges = RandomizationRanges()
    for seed in range(30):
        d = draw_dynamics(COMPONENTS, ranges, np.random.default_rng(seed))
        assert ranges.friction[0] <= d.friction <= ranges.friction[1]
        assert ranges.payload_kg[0] <= d.payload_kg <= ranges.payload_kg[1]
        assert max(abs(v) for v in d.com_offset_m) <= ranges.com_offset_m
        assert all(ranges.motor_strength[0] <= v <= ranges.motor_strength[1] for v in d.motor_strength)
        assert all(abs(v - 1) <= ranges.gain_error for v in d.kp_scale + d.kd_scale)
        assert ranges.latency_steps[0] <= d.latency_steps <= ranges.latency_steps[1] and d.sensor_noise
    assert draw_dynamics((), ranges, np.random.default_rng(3)) == EpisodeDynamics()
    everything = draw_dynamics(COMPONENTS, ranges, np.random.default_rng(3))
    only_friction = draw_dynamics(("friction",), ranges, np.random.default_rng(3))
    assert only_friction == EpisodeDynamics(friction=everything.friction), "switching others off keeps this draw"
    assert check_components(("all",)) == COMPONENTS
    with pytest.raises(ValueError, match="unknown randomization"):
        EnvConfig(randomize=("gravity",))


def test_randomized_env_applies_the_draw_and_is_reproducible():
    env = BionicDogEnv(EnvConfig(randomize=("all",), observation="extended"))
    nominal = BionicDogEnv(EnvConfig(observation="extended"))
    torso = env.physics.torso_body_id
    base_mass = float(nominal.physics.model.body_mass[torso])
    runs = []
    for _ in range(2):
        obs, _ = env.reset(seed=9)
        d = env.dynamics
        assert env.physics.model.body_mass[torso] == pytest.approx(base_mass + d.payload_kg)
        np.testing.assert_allclose(env.physics.model.actuator_gear[:, 0], d.motor_strength)
        np.testing.assert_allclose(env.pd.kp, 300.0 * np.array(d.kp_scale))
        assert env.physics.model.geom_friction[env.physics.toe_geom_ids[0], 0] == pytest.approx(d.friction)
        trajectory = [obs]
        for _ in range(10):
            trajectory.append(env.step(env.trot_action())[0])
        runs.append(np.array(trajectory))
    np.testing.assert_array_equal(runs[0], runs[1])
    nominal.reset(seed=9)
    clean = [nominal.step(nominal.trot_action())[0] for _ in range(10)]
    assert not np.allclose(runs[0][1:], clean)


def test_latency_buffer_delays_targets_by_whole_physics_steps():
    start, new = np.zeros(12), np.ones(12)
    buffer = LatencyBuffer(3, start)
    buffer.push(new)
    applied = [buffer.advance()[0] for _ in range(5)]
    assert applied == [0.0, 0.0, 0.0, 1.0, 1.0]
    now = LatencyBuffer(0, start)
    now.push(new)
    assert now.advance()[0] == 1.0
    with pytest.raises(ValueError):
        LatencyBuffer(-1, start)


def test_terrain_object_outside_grid_and_flat():
    flat = Terrain(TerrainConfig())
    assert flat.height_at(3.0, 1.0) == 0.0 and flat.lift_m == 0.0


def test_uphill_speed_counts_only_the_rising_ground():
    from dog_learning.matrix import cells, uphill_speed_mps

    config = TerrainConfig(kind="slope")
    terrain = Terrain.generate(config, 0)
    t = np.arange(0.0, 12.0, 0.01)
    x = np.where(t < 6.0, 1.0 * t, 6.0 + 0.25 * (t - 6.0))  # 1 m/s over the first ramp up, then 0.25 m/s
    torso = np.stack([x, np.zeros_like(x), np.full_like(x, 0.7)], axis=1)
    speed = uphill_speed_mps({"time_s": t, "torso_m": torso}, terrain, config.slope_deg)
    # Up from x = 1 to 4 m at 1 m/s, down to 6.75 m, then up from 7 m at 0.25 m/s: mostly the fast climb.
    up_fast, up_slow = 3.0 / 1.0, 0.5 / 0.25
    assert speed == pytest.approx((3.0 + 0.5) / (up_fast + up_slow), rel=0.05)
    labels = [c.label for c in cells(("flat", "slope"), (0.5, 1.0), 50.0)]
    assert labels == ["flat nominal", "flat randomized", "flat randomized + 50 N pushes", "slope ×0.5 nominal",
                      "slope ×0.5 randomized", "slope ×1 nominal", "slope ×1 randomized"]


def test_walk_gait_keeps_three_feet_down_and_old_contracts_read_as_trot():
    from dog_learning.checkpoint import default_policy_path, load_policy
    from dqn_decision.gait import GAIT_PHASE_OFFSETS, TrotConfig, foot_offset, trot_targets

    walk = TrotConfig(gait="walk", duty_factor=0.75)
    for phase in np.linspace(0.0, 1.0, 40, endpoint=False):
        lifted = [foot_offset((phase + o) % 1.0, 0.2, walk)[1] > -walk.stance_height_m + 1e-9 for o in GAIT_PHASE_OFFSETS["walk"]]
        assert sum(lifted) <= 1
    assert not np.allclose(trot_targets(0.1, 0.2, walk), trot_targets(0.1, 0.2, dataclasses.replace(walk, gait="trot")))
    with pytest.raises(ValueError, match="gait"):
        TrotConfig(gait="gallop")
    assert load_policy(default_policy_path()).contract.trot["gait"] == "trot"


def test_training_flags_set_the_walks_phase_rates_and_roll_reflex_and_the_contract_keeps_them():
    from dog_learning import checkpoint as ckpt
    from dog_learning.agent import preset
    from dog_learning.env import BionicDogEnv
    from dog_learning.train import TrainConfig, WALK_ACTIONS, env_config_for_training

    dqn = preset("tuned")
    plain = env_config_for_training(TrainConfig(gait="walk"), dqn)
    assert plain.actions == WALK_ACTIONS
    slow = env_config_for_training(TrainConfig(gait="walk", phase_rates=(0.75, 1.0, 1.5), roll_reflex_m_per_rad=0.3), dqn)
    assert slow.actions.phase_rates == (0.75, 1.0, 1.5) and slow.actions.roll_gain_m_per_rad == 0.3
    assert slow.trot == plain.trot
    back = ckpt.env_config_for(ckpt.policy_contract(slow, "tuned"))
    assert back.actions == slow.actions, "a policy trained so is played with the same action set"
    assert env_config_for_training(TrainConfig(phase_rates=(0.5, 1.0, 2.0)), dqn).actions.phase_rates == (0.5, 1.0, 2.0)
    without_1 = env_config_for_training(TrainConfig(phase_rates=(0.5, 0.75, 2.0)), dqn)
    with pytest.raises(ValueError, match="rate 1.0"):
        BionicDogEnv(without_1)


def test_stride_band_flag_sets_the_rewarded_toe_travel_and_defaults_to_the_papers():
    from dog_learning.agent import preset
    from dog_learning.train import TrainConfig, build_parser, env_config_for_training
    from sim_bridge.reward import RewardConfig, step_term

    dqn = preset("tuned")
    assert env_config_for_training(TrainConfig(gait="walk"), dqn).reward == RewardConfig()
    args = build_parser().parse_args(["--gait", "walk", "--stride-band-m", "0.08", "0.25"])
    wide = env_config_for_training(TrainConfig(gait="walk", stride_band_m=tuple(args.stride_band_m)), dqn).reward
    assert (wide.stride_min_m, wide.stride_max_m) == (0.08, 0.25)
    assert step_term(0.2, wide) > 0 > step_term(0.2, RewardConfig()), "0.2 m of toe travel is rewarded only in the wide band"
    for bad in ((0.1,), (0.1, 0.2, 0.3), (0.3, 0.1)):
        with pytest.raises(ValueError, match="stride_band_m must be MIN MAX|stride_min_m <= stride_max_m"):
            env_config_for_training(TrainConfig(gait="walk", stride_band_m=bad), dqn)
    with pytest.raises(ValueError, match="forward task"):
        env_config_for_training(TrainConfig(task="command", stride_band_m=(0.08, 0.25)), dqn)


def test_curriculum_climbs_on_good_episodes_and_drops_on_falls():
    from dog_learning.curriculum import CurriculumConfig, TerrainCurriculum

    c = TerrainCurriculum(CurriculumConfig(levels=4), max_difficulty=1.0)
    assert c.difficulty == 0.0
    assert c.update(False, 4.0, 10.0) == 1 and c.difficulty == 0.25  # 4 m in 10 s ≥ 0.8 × 0.5 m/s × 10 s
    assert c.update(False, 3.9, 10.0) == 1, "too short a walk keeps the level"
    for _ in range(6):
        c.update(False, 9.0, 10.0)
    assert c.level == 4 and c.difficulty == 1.0
    assert c.update(True, 9.0, 10.0) == 3
    restored = TerrainCurriculum(CurriculumConfig(levels=4), 1.0)
    restored.load_state_dict(c.state_dict())
    assert restored.level == 3
    with pytest.raises(ValueError):
        restored.load_state_dict({"level": 9})
    env = BionicDogEnv(EnvConfig(terrain="bumps", terrain_difficulty=1.0))
    env.reset(seed=1, options={"terrain_difficulty": 0.25})
    assert env.physics.terrain.heights_m.max() <= 0.25 * 0.04 + 1e-12
    with pytest.raises(ValueError, match="terrain_difficulty"):
        env.reset(seed=1, options={"terrain_difficulty": 2.0})


def test_env_pool_passes_the_terrain_difficulty_to_its_workers():
    from dog_learning.vector import EnvPool

    config = EnvConfig(terrain="steps", terrain_difficulty=1.0, episode_s=5.0, observation="extended")
    trajectories = []
    for workers, difficulty in ((True, 0.5), (False, 0.5), (False, 1.0)):
        with EnvPool(config, 1, workers=workers) as pool:
            pool.reset({0: 3}, {0: difficulty})
            if not workers:
                assert pool._local[0].env.physics.terrain.config.difficulty == difficulty
            rows = []
            for _ in range(40):  # 2 s: the front feet reach the first step at x = 1 m
                pool.step_async([0], [11])
                rows.append(pool.step_wait()[0].obs)
            trajectories.append(np.array(rows))
    np.testing.assert_array_equal(trajectories[0], trajectories[1])
    assert not np.array_equal(trajectories[1], trajectories[2]), "the difficulty must change the ground"


def test_short_curriculum_run_moves_levels_by_the_rule_and_resumes_exactly(tmp_path):
    from dog_learning.agent import preset
    from dog_learning.curriculum import CurriculumConfig, TerrainCurriculum
    from dog_learning.train import TrainConfig, read_metrics, train

    dqn = preset("tuned", episodes=6, learning_starts=20, buffer_size=500)
    run = dict(terrain="bumps", curriculum=True, randomize=("latency",), gait="walk", episode_s=1.5, checkpoint_every=3,
               progress=False, tensorboard=False, num_envs=2)
    whole = train(TrainConfig(out=str(tmp_path / "whole"), **run), dqn, log=lambda *a: None)
    train(TrainConfig(out=str(tmp_path / "cut"), stop_after_episodes=3, **run), dqn, log=lambda *a: None)
    train(TrainConfig(out=str(tmp_path / "cut"), resume=True, **run), dqn, log=lambda *a: None)
    a, b = read_metrics(tmp_path / "whole" / "metrics.csv"), read_metrics(tmp_path / "cut" / "metrics.csv")
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    expected = TerrainCurriculum(CurriculumConfig(), 1.0)
    for fell, distance in zip(a["fell"], a["distance_m"]):
        expected.update(bool(fell), float(distance), 1.5)
    summary = __import__("json").loads((tmp_path / "whole" / "summary.json").read_text())
    assert summary["curriculum_level"] == expected.level
    assert whole.finished


def test_the_robust_policy_is_shipped_and_the_decision_node_drives_its_walk():
    from dog_learning import checkpoint as ckpt
    from dqn_decision.node_config import resolve_policy
    from dqn_decision.node_config import DecisionNodeConfig

    policy, env_config = resolve_policy(DecisionNodeConfig(policy="robust"), EnvConfig())
    assert policy.contract.trot["gait"] == "walk" and env_config.trot.gait == "walk"
    assert env_config.actions.phase_rates == (1.0, 1.25, 1.5)
    shipped, flat_config = resolve_policy(DecisionNodeConfig(policy="shipped"), EnvConfig())
    assert flat_config.trot.gait == "trot" and ckpt.named_policy_path("robust").name == "policy_robust.safetensors"
    selection = __import__("json").loads(ckpt.named_policy_path("robust").with_name("policy_robust_selection.json").read_text())
    assert selection["chosen"]["mean_speed_mps"] >= 0.5


def test_the_careful_policy_is_shipped_with_its_slower_walk_and_roll_reflex():
    from dog_learning import checkpoint as ckpt
    from dqn_decision.node_config import resolve_policy
    from dqn_decision.node_config import DecisionNodeConfig

    policy, env_config = resolve_policy(DecisionNodeConfig(policy="careful"), EnvConfig())
    assert env_config.trot.gait == "walk" and env_config.actions.phase_rates == (0.75, 1.0, 1.5)
    assert env_config.actions.roll_gain_m_per_rad == 0.3 and env_config.actions == ckpt.env_config_for(policy.contract).actions
    path = ckpt.named_policy_path("careful")
    selection = __import__("json").loads(path.with_name("policy_careful_selection.json").read_text())
    assert selection["chosen"]["mean_speed_mps"] >= 0.35
    assert "Minimum mean speed: 0.35 m/s" in __import__("json").loads(ckpt.sidecar_path(path).read_text())["extra"]["selection"]["rule"]


def test_the_slope_under_the_dog_is_the_grade_of_the_ramp():
    terrain = Terrain.generate(TerrainConfig(kind="slope"), 0)
    grade = math.tan(math.radians(8.0))
    assert terrain.slope_along_x(2.5, 0.0) == pytest.approx(grade, rel=1e-6), "3 m up from x = 1 m"
    assert terrain.slope_along_x(5.5, 0.3) == pytest.approx(-grade, rel=1e-6), "then 3 m down"
    assert terrain.slope_along_x(0.5, 0.0) == 0.0


def test_stairs_start_at_the_end_of_the_flat_and_climb_a_step_per_run():
    x, _ = grid_axes()
    heights = generate_heights(TerrainConfig(kind="steps"), 0)[0]
    at = {round(float(v), 3): float(h) for v, h in zip(x, heights)}
    # 4 steps of 0.04 m over 0.4 m runs up from x = 1 m, then 4 down.
    assert [at[v] for v in (0.975, 1.0, 1.2, 1.6, 2.0, 2.4, 2.8, 3.2)] == pytest.approx(
        [0.0, 0.04, 0.04, 0.08, 0.12, 0.16, 0.12, 0.08])


@pytest.mark.parametrize("levels, start", [(0, 0), (3, 4), (3, -1)])
def test_curriculum_levels_and_start_are_checked(levels, start):
    with pytest.raises(ValueError, match=rf"^need levels >= 1 and 0 <= start_level <= levels, got {levels}, {start}$"):
        CurriculumConfig(levels=levels, start_level=start)


@pytest.mark.parametrize("name", ["promote_speed_mps", "promote_fraction"])
@pytest.mark.parametrize("bad", [0.0, -0.5, math.inf, math.nan])
def test_curriculum_promotion_settings_are_finite_and_positive(name, bad):
    with pytest.raises(ValueError, match=rf"^{name} must be a finite number > 0, got {bad!r}$"):
        CurriculumConfig(**{name: bad})


def test_a_curriculum_of_one_level_may_start_at_the_top_and_drops_no_lower_than_0():
    config = CurriculumConfig(levels=1, start_level=1)
    curriculum = TerrainCurriculum(config, 2.0)
    assert curriculum.difficulty == 2.0
    assert curriculum.update(fell=True, distance_m=0.0, episode_s=10.0) == 0
    assert curriculum.update(fell=True, distance_m=0.0, episode_s=10.0) == 0, "a fall at level 0 stays at 0"


@pytest.mark.parametrize("level", [0, 10])
def test_a_curriculum_resumes_at_any_level_from_0_to_levels(level):
    curriculum = TerrainCurriculum(CurriculumConfig(), 1.0)
    curriculum.load_state_dict({"level": level})
    assert curriculum.level == level and curriculum.state_dict() == {"level": level}


@pytest.mark.parametrize("level", [-1, 11])
def test_a_curriculum_refuses_a_level_outside_its_range(level):
    with pytest.raises(ValueError, match=rf"^curriculum level {level} is outside 0\.\.10$"):
        TerrainCurriculum(CurriculumConfig(), 1.0).load_state_dict({"level": level})
