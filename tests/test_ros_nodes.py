"""The three nodes in one process over DDS (private Context + executor): walking, parity with the env, bad input."""

from __future__ import annotations

import math

import numpy as np
import pytest

from test_ros_harness import InProcessDog

SIM_10S = {"auto_reset": False, "episode_s": 10.0}


def test_walks_under_the_default_policy_for_10_sim_seconds():
    with InProcessDog(sim=SIM_10S) as dog:
        assert dog.spin_until(lambda: dog.sim.finished, 120.0), f"stopped at step {dog.sim.step}"
        dog.spin(0.2)
        sim, probe = dog.sim, dog.probe
        x, _, z = sim.physics.torso_position_m
        assert sim.step == 5000 and sim.falls == 0
        assert x >= 2.0, f"walked only {x:.2f} m in 10 sim-seconds"
        assert len(probe.rewards) == 200 and all(math.isfinite(r) for r in probe.rewards)
        tags, values, label = probe.reward_terms[-1]
        assert tags == 5000 and label.split(",") == ["r_forward", "r_roll", "r_pitch", "r_step", "r_total", "fell", "truncated"]
        assert values[5] == 0.0 and values[6] == 1.0
        # Sign and value: r_forward = 3·Δx per period, so over the episode it sums to 3 × the distance walked
        # (the episode starts at x = 0); the total is the weighted sum; /reward carries the same total.
        from sim_bridge.reward import RewardConfig, total_reward

        terms = np.array([v for _, v, _ in probe.reward_terms])
        assert [t for t, _, _ in probe.reward_terms] == list(range(25, 5001, 25))
        assert terms[:, 0].sum() == pytest.approx(RewardConfig().forward_scale * x, rel=1e-9, abs=1e-12)
        cfg = RewardConfig()
        assert np.allclose(terms[:, 4], [total_reward(*t[:4], cfg) for t in terms], rtol=0, atol=1e-12)
        assert np.array_equal(np.float32(probe.rewards), np.float32(terms[:, 4]))
        assert terms[:, 4].sum() > 0.3 * 200, "walking earns more than standing still (0.30 per period)"
        assert len({t.tobytes() for _, t in probe.targets}) > 10, "the targets never changed"
        assert [tag for tag, _ in probe.targets[:3]] == [0, 25, 50]
        assert dog.executor.rejected_targets == 0 and sim.rejected_efforts == 0
        assert probe.joint_names == tuple(__import__("dog_common.robots", fromlist=["x"]).BIONIC_DOG.joint_names)
        assert probe.imu_frame == "imu_link" and probe.clock_s > 0


@pytest.mark.parametrize("seed, terrain", [(3, {}), (4, {"terrain": "bumps", "terrain_difficulty": 0.5})])
def test_lockstep_trajectory_equals_the_gymnasium_env(seed, terrain):
    from dog_learning.env import BionicDogEnv, EnvConfig
    from dqn_decision.policies import OpenLoopTrot

    with InProcessDog(sim={**SIM_10S, "seed": seed, **terrain}) as dog:
        assert dog.spin_until(lambda: dog.sim.finished, 120.0)
        assert dog.spin_until(lambda: len(dog.probe.reward_terms) == 200 and len(dog.probe.rewards) == 200, 10.0)
        ros_xyz = dog.sim.physics.torso_position_m
        ros_q = dog.sim.physics.joint_positions_rad
        ros_terms = list(dog.probe.reward_terms)
        ros_rewards = list(dog.probe.rewards)
        decision = dog.decision
        env = BionicDogEnv(config=EnvConfig.from_controller(decision.env_config, episode_s=10.0, **terrain))
        policy = OpenLoopTrot(env) if decision.policy is None else decision.policy
    obs, _ = env.reset(seed=seed)
    done = False
    env_rows = []
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        env_rows.append([info["r_forward"], info["r_roll"], info["r_pitch"], info["r_step"], reward,
                         float(terminated), float(truncated)])
    assert env.decision == 200
    if terrain:
        assert np.ptp(env.physics.terrain.heights_m) > 0.01, "the terrain case must run on rough ground"
    env_xyz = env.physics.torso_position_m
    assert np.max(np.abs(ros_xyz - env_xyz)) < 1e-3, f"DDS {ros_xyz} vs env {env_xyz}"
    assert np.max(np.abs(ros_q - env.physics.joint_positions_rad)) < 1e-6
    # The reward of every period, each term and the episode-end flags, as the env computes them.
    assert [tag for tag, _, _ in ros_terms] == [25 * (i + 1) for i in range(200)]
    np.testing.assert_allclose(np.array([v for _, v, _ in ros_terms]), np.array(env_rows), rtol=0, atol=1e-9)
    np.testing.assert_array_equal(np.float32(ros_rewards), np.float32([row[4] for row in env_rows]))


def test_lockstep_roll_reflex_of_the_phase_stride_actions_equals_the_env(tmp_path):
    """An untrained policy whose action set has the roll reflex, on bumps: the node feeds it the roll the env does."""
    from dog_learning import checkpoint as ckpt
    from dqn_decision.actions import ActionSetConfig
    from dog_learning.agent import DQNAgent, DQNConfig
    from dog_learning.env import BionicDogEnv, EnvConfig
    from dqn_decision.observation import observation_size

    seed, ground = 5, {"terrain": "bumps", "terrain_difficulty": 1.0}
    config = EnvConfig(observation="extended", actions=ActionSetConfig(roll_gain_m_per_rad=0.3))
    agent = DQNAgent(observation_size("extended"), 12, DQNConfig(hidden_sizes=(16,)), seed=2)
    path = ckpt.save_policy(agent, tmp_path / "reflex.safetensors", ckpt.policy_contract(config))
    with InProcessDog(sim={"auto_reset": False, "episode_s": 3.0, "seed": seed, **ground},
                      decision={"policy": str(path)}) as dog:
        assert dog.spin_until(lambda: dog.sim.finished, 60.0)
        assert dog.spin_until(lambda: dog.probe.reward_terms and max(dog.probe.reward_terms[-1][1][5:7]) == 1.0, 10.0)
        ros_xyz, ros_q = dog.sim.physics.torso_position_m, dog.sim.physics.joint_positions_rad
        ros_terms = [v for _, v, _ in dog.probe.reward_terms]
        env = BionicDogEnv(EnvConfig.from_controller(dog.decision.env_config, episode_s=3.0, **ground))
        policy = dog.decision.policy
    assert env.config.actions.roll_gain_m_per_rad == 0.3
    obs, _ = env.reset(seed=seed)
    rows, rolls, done = [], [], False
    while not done:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        done = terminated or truncated
        rows.append([info["r_forward"], info["r_roll"], info["r_pitch"], info["r_step"], reward, float(terminated),
                     float(truncated)])
        rolls.append(abs(info["roll_rad"]))
    assert max(rolls) > 0.02, "the reflex had a roll to act on"
    assert np.max(np.abs(ros_xyz - env.physics.torso_position_m)) < 1e-3
    assert np.max(np.abs(ros_q - env.physics.joint_positions_rad)) < 1e-6
    np.testing.assert_allclose(np.array(ros_terms), np.array(rows), rtol=0, atol=1e-9)


BAD_VECTORS = [[0.0] * 11, [0.0] * 13, [], [math.nan] + [0.0] * 11, [math.inf] + [0.0] * 11, [0.0] * 11 + [-math.inf]]


def test_malformed_commands_are_rejected_and_nothing_crashes(capfd):
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        assert dog.spin_until(lambda: sim.step >= 500, 60.0)
        good_targets = ex.targets_rad.copy()
        x_before = sim.physics.torso_position_m[0]
        for i in range(1000):
            bad = BAD_VECTORS[i % len(BAD_VECTORS)]
            probe.publish(probe.pub_targets, bad, tag=sim.step)
            probe.publish(probe.pub_efforts, bad, tag=sim.step)
            if i % 50 == 0:
                dog.spin(0.01)
        assert dog.spin_until(lambda: sim.step >= 2500, 60.0)
        assert ex.rejected_targets > 0 and sim.rejected_efforts > 0
        assert np.all(np.isfinite(ex.targets_rad)) and ex.targets_step > 0
        assert np.all(np.isfinite(sim.physics.applied_efforts_nm))
        assert sim.falls == 0 and sim.physics.torso_position_m[0] > x_before + 1.0
        # What the executor tracks is exactly what the decision node sent last, never one of the bad vectors.
        assert dog.spin_until(lambda: ex.targets_step == dog.decision.decided_step, 5.0)
        assert np.array_equal(ex.targets_rad, dog.decision.targets_now)
        assert not np.array_equal(ex.targets_rad, good_targets), "the targets must have moved on since the flood began"
    err = capfd.readouterr().err
    assert 1 <= err.count("rejected joint targets") <= 20, "rejections must be logged, at most once per second"
    assert 1 <= err.count("rejected joint_efforts") <= 20


def test_bad_targets_and_efforts_are_each_rejected_and_change_nothing():
    """One bad message at a time, with no decision node: every one is counted and none is used."""
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}, nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        assert dog.spin_until(lambda: sim.step >= 50, 30.0)
        good = sim.physics.home_joint_positions_rad + 0.01
        probe.publish(probe.pub_targets, good, tag=sim.step)
        assert dog.spin_until(lambda: not ex.holding, 10.0)
        held, held_step = ex.targets_rad.copy(), ex.targets_step
        assert np.array_equal(held, np.clip(good, ex.lower_rad, ex.upper_rad))
        for n, bad in enumerate(BAD_VECTORS * 2, start=1):
            probe.publish(probe.pub_targets, bad, tag=sim.step)
            assert dog.spin_until(lambda: ex.rejected_targets == n, 5.0), f"joint_targets {bad} was not rejected"
            assert np.array_equal(ex.targets_rad, held) and ex.targets_step == held_step, f"{bad} changed the targets"
        assert dog.spin_until(lambda: sim.step >= 200, 30.0)
        assert np.all(np.isfinite(probe.efforts[-1])) and sim.rejected_efforts == 0 and ex.rejected_targets == 12

    with InProcessDog(nodes=("sim",)) as dog:  # lockstep, no executor: the sim waits for the efforts of step 0
        sim, probe = dog.sim, dog.probe
        dog.spin(0.1)
        assert sim.step == 0
        before = sim.physics.applied_efforts_nm
        for n, bad in enumerate(BAD_VECTORS * 2, start=1):
            probe.publish(probe.pub_efforts, bad, tag=0)
            assert dog.spin_until(lambda: sim.rejected_efforts == n, 5.0), f"joint_efforts {bad} was not rejected"
            assert sim.step == 0 and np.array_equal(sim.physics.applied_efforts_nm, before), f"{bad} was applied"
        probe.publish(probe.pub_efforts, np.full(12, 1e6), tag=0)
        assert dog.spin_until(lambda: sim.step == 1, 5.0), "valid efforts step the sim"
        assert np.array_equal(sim.physics.applied_efforts_nm, sim.physics.torque_limit_nm)


def test_executor_holds_the_measured_pose_before_the_first_target_and_resumes():
    with InProcessDog(sim={"auto_reset": False, "episode_s": 60.0}, nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        q0 = sim.physics.joint_positions_rad
        assert dog.spin_until(lambda: sim.step >= 1000, 60.0), "the sim must keep running on held efforts"
        assert ex.holding and np.array_equal(ex.hold_pose_rad, q0)
        assert sim.physics.torso_height_m > 0.6 and sim.falls == 0
        assert probe.efforts and np.any(np.abs(probe.efforts[-1]) > 0.1), "holding is never zero effort"
        target = sim.physics.home_joint_positions_rad + 0.05
        probe.publish(probe.pub_targets, target, tag=sim.step)
        assert dog.spin_until(lambda: not ex.holding, 10.0)
        assert np.allclose(ex.targets_rad, np.clip(target, ex.lower_rad, ex.upper_rad))


def test_realtime_executor_times_out_to_a_hold_and_resumes():
    with InProcessDog(sim={"mode": "realtime", "auto_reset": False, "episode_s": 60.0},
                      executor={"mode": "realtime", "target_timeout_s": 0.3}, nodes=("sim", "executor")) as dog:
        sim, ex, probe = dog.sim, dog.executor, dog.probe
        assert dog.spin_until(lambda: sim.step > 50, 10.0)
        home = sim.physics.home_joint_positions_rad
        probe.publish(probe.pub_targets, home, tag=sim.step)
        assert dog.spin_until(lambda: not ex.holding, 5.0)
        assert dog.spin_until(lambda: ex.timed_out, 5.0), "no targets for the timeout must hold the pose"
        held = ex.hold_pose_rad.copy()
        assert np.all(np.isfinite(held))
        dog.spin(0.3)
        assert sim.physics.torso_height_m > 0.6
        probe.publish(probe.pub_targets, home, tag=sim.step)
        assert dog.spin_until(lambda: not ex.holding, 5.0)


def test_bad_parameters_are_refused_clearly():
    with pytest.raises(ValueError, match="mode must be one of"):
        InProcessDog(sim={"mode": "warp"}, nodes=("sim",), probe=False)
    with pytest.raises(ValueError, match="decision_period_s"):
        InProcessDog(executor={"decision_period_s": 0.0031}, nodes=("executor",), probe=False)
    from rclpy.parameter import Parameter

    with InProcessDog(nodes=("sim", "executor"), probe=False) as dog:
        result = dog.executor.set_parameters([Parameter("target_timeout_s", value=-1.0)])[0]
        assert not result.successful and "target_timeout_s" in result.reason
        result = dog.executor.set_parameters([Parameter("kp_nm_per_rad", value=-5.0)])[0]
        assert not result.successful and "kp_nm_per_rad" in result.reason
        assert dog.executor.set_parameters([Parameter("kp_nm_per_rad", value=250.0)])[0].successful
        assert dog.executor.pd.kp[0] == 250.0
        assert not dog.sim.set_parameters([Parameter("mode", value="realtime")])[0].successful
        assert not dog.sim.set_parameters([Parameter("reward.angle_threshold_rad", value=0.0)])[0].successful


def test_reset_service_starts_a_new_episode():
    from std_srvs.srv import Trigger

    with InProcessDog(sim={"auto_reset": False}) as dog:
        assert dog.spin_until(lambda: dog.sim.step >= 300, 60.0)
        client = dog.probe.node.create_client(Trigger, "reset")
        assert dog.spin_until(client.service_is_ready, 10.0)
        future = client.call_async(Trigger.Request())
        assert dog.spin_until(future.done, 10.0) and future.result().success
        assert dog.sim.episode == 1
        assert dog.spin_until(lambda: dog.sim.step >= 100 and dog.decision.decisions > 12, 30.0)
        assert dog.decision.last_step < 300 and dog.sim.falls == 0


def test_realtime_sim_waits_for_the_first_efforts():
    with InProcessDog(sim={"mode": "realtime", "auto_reset": False, "episode_s": 60.0}, nodes=("sim",)) as dog:
        sim, probe = dog.sim, dog.probe
        dog.spin(0.5)
        assert sim.step == 0 and probe.joint_states > 0, "no efforts yet: the sim republishes its state and stands still"
        hold = sim.physics.home_joint_positions_rad
        probe.publish(probe.pub_efforts, 300.0 * (hold - sim.physics.joint_positions_rad), tag=0)
        assert dog.spin_until(lambda: sim.step > 100, 10.0), "the first valid efforts start the realtime clock"
