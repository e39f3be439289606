"""DQN agent: network shape, presets, replay, n-step targets, bootstrapping rules, schedule, learning."""

import dataclasses

import numpy as np
import pytest
import torch

from dog_learning.agent import PRESETS, DQNAgent, DQNConfig, QNetwork, ReplayBatch, ReplayBuffer, preset

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared


def test_network_is_24_128_128_12_relu():
    net = QNetwork(24, 12)
    linears = [m for m in net.modules() if isinstance(m, torch.nn.Linear)]
    assert [(m.in_features, m.out_features) for m in linears] == [(24, 128), (128, 128), (128, 12)]
    assert sum(isinstance(m, torch.nn.ReLU) for m in net.modules()) == 2
    assert net(torch.zeros(5, 24)).shape == (5, 12)


def test_dueling_head_shape_and_mean_zero_advantage():
    net = QNetwork(56, 12, dueling=True)
    x = torch.randn(3, 56)
    q = net(x)
    assert q.shape == (3, 12)
    v = net.value(net.body(x))
    assert torch.allclose(q.mean(dim=1, keepdim=True), v, atol=1e-5)


def test_paper_preset_is_the_papers_table():
    p = PRESETS["paper"]
    assert (p.learning_rate, p.gamma, p.buffer_size, p.batch_size, p.target_update_episodes) == (0.01, 0.9, 2000, 32, 30)
    assert (p.epsilon_start, p.epsilon_end, p.exploration_fraction, p.episodes, p.loss) == (0.9, 0.1, 1.0, 400, "mse")
    assert p.observation == "paper" and not p.double_dqn and not p.bootstrap_timeouts
    t = PRESETS["tuned"]
    assert t.loss == "huber" and t.double_dqn and t.bootstrap_timeouts and t.learning_rate == 1e-3
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.gamma = 0.5
    with pytest.raises(ValueError):
        preset("nope")
    with pytest.raises(ValueError):
        DQNConfig(loss="l1")


def test_replay_buffer_wraps_and_samples_namedtuple():
    buf = ReplayBuffer(4, 3)
    for i in range(6):
        buf.add(np.full(3, i), i, float(i), np.full(3, i + 1), 0.9)
    assert len(buf) == 4 and buf.pos == 2
    assert sorted(buf.actions.tolist()) == [2, 3, 4, 5]
    batch = buf.sample(8, np.random.default_rng(0), torch.device("cpu"))
    assert isinstance(batch, ReplayBatch)
    assert batch.observations.shape == (8, 3) and batch.actions.shape == (8, 1) and batch.discounts.shape == (8, 1)
    assert torch.all(batch.next_observations[:, 0] == batch.observations[:, 0] + 1)


def _agent(**kw):
    return DQNAgent(2, 3, dataclasses.replace(PRESETS["tuned"], **{"n_step": 1, **kw}), seed=0)


def _fill(agent, rewards, terminated=False, truncated=False):
    for i, r in enumerate(rewards):
        last = i == len(rewards) - 1
        agent.remember(np.array([i, 0.0]), 1, r, np.array([i + 1, 0.0]), terminated and last, truncated and last)


def test_terminal_never_bootstraps_timeout_does_when_configured():
    a = _agent(gamma=0.5)
    _fill(a, [1.0, 1.0], terminated=True)
    assert a.replay.discounts[:2].tolist() == [0.5, 0.0]
    b = _agent(gamma=0.5, bootstrap_timeouts=True)
    _fill(b, [1.0, 1.0], truncated=True)
    assert b.replay.discounts[:2].tolist() == [0.5, 0.5]
    c = _agent(gamma=0.5, bootstrap_timeouts=False)
    _fill(c, [1.0, 1.0], truncated=True)
    assert c.replay.discounts[:2].tolist() == [0.5, 0.0]


def test_n_step_returns_and_flush_at_episode_end():
    a = _agent(gamma=0.5, n_step=3)
    _fill(a, [1.0, 2.0, 4.0, 8.0], terminated=True)
    assert len(a.replay) == 4
    np.testing.assert_allclose(a.replay.rewards[:4], [1 + 1 + 1, 2 + 2 + 2, 4 + 4, 8])
    np.testing.assert_allclose(a.replay.discounts[:4], [0.125, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(a.replay.observations[:4, 0], [0, 1, 2, 3])
    np.testing.assert_array_equal(a.replay.next_observations[:4, 0], [3, 4, 4, 4])


def test_non_finite_next_state_is_treated_as_terminal():
    a = _agent()
    a.remember(np.zeros(2), 0, 1.0, np.array([np.nan, 0.0]), False, False)
    assert a.replay.discounts[0] == 0.0 and np.all(np.isfinite(a.replay.next_observations[0]))


def test_epsilon_schedule_over_first_half():
    a = _agent(episodes=10, exploration_fraction=0.5, epsilon_start=0.9, epsilon_end=0.1)
    seen = []
    for _ in range(10):
        seen.append(a.epsilon)
        a.end_episode()
    np.testing.assert_allclose(seen, [0.9, 0.74, 0.58, 0.42, 0.26, 0.1, 0.1, 0.1, 0.1, 0.1])
    assert a.act(np.zeros(2), epsilon=0.0) == int(a.q_values(np.zeros(2)).argmax())


def test_target_network_copied_on_schedule():
    a = _agent(target_update_episodes=2, learning_starts=0, batch_size=4)
    _fill(a, [1.0] * 8)
    for _ in range(8):
        a.update()
    differs = lambda: any((p - q).abs().sum() > 0 for p, q in zip(a.q.parameters(), a.target.parameters()))  # noqa: E731
    assert differs()
    a.end_episode()
    assert differs()
    a.end_episode()
    assert not differs()


@pytest.mark.parametrize("kw", [dict(), dict(double_dqn=False, loss="mse"), dict(dueling=True, n_step=2)])
def test_learns_a_contextual_bandit(kw):
    """Reward 1 for action = argmax of the observation, else 0; every step terminal."""
    cfg = dataclasses.replace(PRESETS["tuned"], learning_starts=64, batch_size=32, learning_rate=3e-3,
                              train_freq=1, **kw)
    agent = DQNAgent(3, 3, cfg, seed=1)
    rng = np.random.default_rng(0)
    for _ in range(1500):
        obs = np.eye(3)[rng.integers(3)].astype(np.float32)
        action = agent.act(obs, epsilon=1.0)
        agent.remember(obs, action, float(action == obs.argmax()), obs, True, False)
        agent.update()
    assert all(agent.act(np.eye(3)[k], epsilon=0.0) == k for k in range(3))
    assert agent.updates > 1000


def _reference_learn(agent: DQNAgent, optimizer: torch.optim.Optimizer, idx: np.ndarray) -> float:
    """One gradient step the plain way: autograd's backward() and torch's Adam."""
    c, batch = agent.config, agent.replay.rows(idx, agent.device)
    with torch.no_grad():
        next_target = agent.target(batch.next_observations)
        if c.double_dqn:
            next_value = next_target.gather(1, agent.q(batch.next_observations).argmax(dim=1, keepdim=True))
        else:
            next_value = next_target.max(dim=1, keepdim=True).values
        td_target = batch.rewards + batch.discounts * next_value
    q = agent.q(batch.observations).gather(1, batch.actions)
    loss = torch.nn.functional.mse_loss(q, td_target) if c.loss == "mse" else torch.nn.functional.smooth_l1_loss(q, td_target)
    agent.q.zero_grad(set_to_none=False)
    loss.backward()
    if c.max_grad_norm > 0:
        torch.nn.utils.clip_grad_norm_(agent.q.parameters(), c.max_grad_norm)
    optimizer.step()
    agent.updates += 1
    return loss.item()


@pytest.mark.parametrize("kw", [dict(), dict(loss="mse", double_dqn=False, batch_size=24), dict(max_grad_norm=0.5),
                                dict(hidden_sizes=(40, 30, 20), batch_size=7, learning_rate=0.01)])
def test_gradient_step_is_bit_identical_to_autograd_and_torch_adam(kw):
    """learn() writes the gradient itself and steps FlatAdam; the losses, weights and Adam state (its state_dict
    included) stay those of loss.backward() + torch.optim.Adam(fused=True).step(), to the bit, over many steps."""
    cfg = dataclasses.replace(PRESETS["tuned"], **kw)
    fast, slow = DQNAgent(9, 5, cfg, seed=3), DQNAgent(9, 5, cfg, seed=3)
    adam = torch.optim.Adam([slow._flat], lr=cfg.learning_rate, fused=True)
    rng = np.random.default_rng(0)
    for _ in range(300):
        row = (*rng.normal(size=(2, 9)).astype(np.float32) * 3, int(rng.integers(5)), float(rng.normal() * 4),
               0.9 if rng.random() > 0.1 else 0.0)
        for a in (fast, slow):
            a.replay.add(row[0], row[2], row[3], row[1], row[4])
    for step in range(400):
        idx = fast.replay.draw(cfg.batch_size, rng)
        assert fast.learn(idx) == _reference_learn(slow, adam, idx)
        if step % 50 == 49:
            fast.sync_target(), slow.sync_target()
    assert torch.equal(fast._flat, slow._flat)
    fs, ss = fast.optimizer.state_dict(), adam.state_dict()
    assert fs["param_groups"] == ss["param_groups"] and set(fs["state"][0]) == set(ss["state"][0])
    assert all(torch.equal(fs["state"][0][k], ss["state"][0][k]) for k in ss["state"][0])
    assert fast.updates == slow.updates == 400
