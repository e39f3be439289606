"""dqn_decision mode:=train learns online over DDS: transitions from reward_terms, resets through the sim's service."""

from __future__ import annotations

import numpy as np

from test_ros_harness import InProcessDog


def record_published_rewards(sim) -> list[tuple[int, int, list[float]]]:
    """(sim episode, step, reward_terms data) of every reward the sim node publishes from now on."""
    published = []
    publish = sim._publish_reward

    def recording(terms, fell, truncated):
        published.append((sim.episode, sim.step, [float(v) for v in terms[:5]] + [float(fell), float(truncated)]))
        publish(terms, fell, truncated)

    sim._publish_reward = recording
    return published


def completed_episodes(published) -> list[list[list[float]]]:
    """The reward_terms of each episode that ended (fell or time limit), in order."""
    episodes = {}
    for episode, _, data in published:
        episodes.setdefault(episode, []).append(data)
    return [rows for _, rows in sorted(episodes.items()) if rows[-1][5] or rows[-1][6]]


def n_step_returns(rewards, gamma: float, n: int) -> list[float]:
    """What the agent stores for one episode: Σ_k γ^k r_{t+k} over up to n rewards, cut at the episode's end."""
    return [sum(gamma ** k * r for k, r in enumerate(rewards[t:t + n])) for t in range(len(rewards))]


def test_online_training_episodes_reset_the_sim_and_write_checkpoints(tmp_path):
    from dog_learning import checkpoint as ckpt

    out = tmp_path / "run"
    decision = {"mode": "train", "train_episodes": 3, "train_checkpoint_every": 2, "train_output_dir": str(out),
                "observation": "extended"}
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.5}, decision=decision) as dog:
        trainer = dog.decision.trainer
        published = record_published_rewards(dog.sim)
        assert dog.spin_until(lambda: trainer.agent.episodes >= 3, 120.0), f"{trainer.agent.episodes} episodes"
        assert trainer.done and trainer.agent.steps == 30
        trained = completed_episodes(published)[-3:]
        assert dog.spin_until(lambda: dog.sim.episode >= 3, 10.0), "episodes end through the sim's reset service"
        assert len(trainer.agent.replay) == 30
        # The learner learns from the sim's reward: its replay holds the n-step returns of exactly the totals the
        # sim published for those periods, in order (a negated, shifted or mispaired reward shows here).
        cfg = trainer.agent.config
        expected = [g for rows in trained for g in n_step_returns([row[4] for row in rows], cfg.gamma, cfg.n_step)]
        assert [len(rows) for rows in trained] == [10, 10, 10]
        np.testing.assert_allclose(trainer.agent.replay.rewards[:30], np.float32(expected), rtol=1e-6, atol=1e-6)
        # ... and those went over DDS: the probe received the same reward_terms.
        received = [values for _, values, _ in dog.probe.reward_terms]
        assert all(any(np.array_equal(row, got) for got in received) for rows in trained for row in rows)
    names = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert names == ["ckpt_000002.json", "ckpt_000002.safetensors", "ckpt_000003.json", "ckpt_000003.safetensors"]
    policy = ckpt.load_policy(out / ckpt.POLICY_FILE)
    assert policy.contract.observation == "extended"
    assert not [p for p in out.rglob("*.tmp")]


def test_training_resumes_from_the_newest_checkpoint(tmp_path):
    out = tmp_path / "run"
    decision = {"mode": "train", "train_episodes": 2, "train_checkpoint_every": 1, "train_output_dir": str(out)}
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.25}, decision=decision) as dog:
        assert dog.spin_until(lambda: dog.decision.trainer.agent.episodes >= 1, 120.0)
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.25}, decision=decision, probe=False) as dog:
        assert dog.decision.trainer.agent.episodes >= 1


def test_online_training_learns_from_the_sims_reward(monkeypatch, tmp_path):
    """A short run on a task that learns fast, beside the same run with the sim's reward negated.

    The reward is the stride term alone with its band opened (r = 6·Δq, the largest forward toe displacement of
    the period: faster and longer steps earn more) and the learner a contextual bandit (γ = 0), so that a few
    hundred decisions are enough. The learner that gets the reward must then step much further than the one that
    gets it negated. Lockstep runs are deterministic, so the margin is the same on every run.
    """
    from dog_learning import agent as agent_module

    monkeypatch.setitem(agent_module.PRESETS, "bandit", agent_module.DQNConfig(
        observation="extended", gamma=0.0, n_step=1, learning_starts=32, train_freq=1, learning_rate=3e-3,
        hidden_sizes=(64,), epsilon_start=1.0, epsilon_end=0.05, exploration_fraction=0.7, double_dqn=False,
        buffer_size=5000, target_update_episodes=1))

    def greedy_stride_terms(sign: float, name: str) -> np.ndarray:
        reward = {"reward.k_forward": 0.0, "reward.k_stability": 0.0, "reward.k_step": sign,
                  "reward.stride_min_m": 0.0, "reward.stride_max_m": 10.0}
        decision = {"mode": "train", "train_preset": "bandit", "train_episodes": 30, "train_checkpoint_every": 30,
                    "train_output_dir": str(tmp_path / name), "observation": "extended"}
        with InProcessDog(sim={"auto_reset": False, "episode_s": 1.0, **reward}, decision=decision, probe=False) as dog:
            trainer = dog.decision.trainer
            published = record_published_rewards(dog.sim)
            assert dog.spin_until(lambda: trainer.done, 180.0), f"{trainer.agent.episodes} episodes trained"
            n_trained = len(completed_episodes(published))
            assert dog.spin_until(lambda: len(completed_episodes(published)) >= n_trained + 2, 20.0)
            greedy = completed_episodes(published)[n_trained:n_trained + 2]
        rows = np.array([row for rows in greedy for row in rows])
        assert np.allclose(rows[:, 4], sign * rows[:, 3]), "the sim paid the (negated) stride term"
        return rows[:, 3]

    learner = greedy_stride_terms(+1.0, "reward")
    contrary = greedy_stride_terms(-1.0, "negated")
    assert learner.mean() > contrary.mean() + 0.15, f"stride term per period: {learner.mean():.3f} vs {contrary.mean():.3f}"


def test_the_runtime_node_refuses_train_mode_and_names_the_training_node():
    import subprocess
    import sys

    from test_ros_harness import isolated_env

    result = subprocess.run([sys.executable, "-m", "dqn_decision.node", "--ros-args", "-p", "mode:=train"],
                            env=isolated_env(), capture_output=True, text=True, timeout=60)
    assert result.returncode == 2, result.stderr
    assert "run dqn_train (dog_learning.train_node)" in result.stderr and "Traceback" not in result.stderr
