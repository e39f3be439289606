"""The numpy forward pass of a trained Q-network: exact Q-values of a hand-made network, plain and dueling."""

from __future__ import annotations

import numpy as np
import pytest

from dqn_decision.contract import CheckpointError, policy_contract
from dqn_decision.controller import ControllerConfig
from dqn_decision.network import network_from

CONTRACT = policy_contract(ControllerConfig())
"""24 inputs (the paper observation), 12 actions."""


def tensors(prefix=""):
    """torch's layout: body.0 (2 hidden units reading inputs 0 and 1), head, value."""
    w0 = np.zeros((2, 24), dtype=np.float32)
    w0[0, 0], w0[1, 1] = 1.0, -1.0
    head = np.zeros((12, 2), dtype=np.float32)
    head[:, 0] = np.arange(12)  # action i: i × unit 0
    head[3, 1] = 20.0
    return {f"{prefix}body.0.weight": w0, f"{prefix}body.0.bias": np.array([0.0, 0.5], dtype=np.float32),
            f"{prefix}head.weight": head, f"{prefix}head.bias": np.full(12, 0.25, dtype=np.float32),
            f"{prefix}value.weight": np.array([[2.0, 4.0]], dtype=np.float32),
            f"{prefix}value.bias": np.array([-1.0], dtype=np.float32)}


META = {"network": {"hidden_sizes": [2], "dueling": False}}


def test_a_plain_network_gives_relu_then_the_head():
    policy = network_from(tensors(), "", CONTRACT, META)
    assert policy.name == "DQN" and policy.meta is META
    obs = np.zeros(24)
    obs[0], obs[1] = 2.0, 3.0  # hidden: relu(2) = 2, relu(−3 + 0.5) = 0
    assert policy.q_values(obs).tolist() == (np.arange(12) * 2.0 + 0.25).tolist()
    assert policy(obs) == 11
    obs[1] = -1.0  # hidden unit 1: relu(1 + 0.5) = 1.5 → action 3 gets 3·2 + 30
    assert policy.q_values(obs)[3] == 36.25 and policy(obs) == 3
    policy.reset()
    assert policy(obs) == 3


def test_a_dueling_network_adds_the_value_to_the_centred_advantages():
    policy = network_from(tensors("q."), "q.", CONTRACT, {"network": {"hidden_sizes": [2], "dueling": True}})
    obs = np.zeros(24)
    obs[0], obs[1] = 2.0, -1.0  # hidden (2, 1.5): value 2·2 + 4·1.5 − 1 = 9
    advantages = np.arange(12) * 2.0 + 0.25
    advantages[3] += 30.0
    expected = 9.0 + advantages - advantages.mean()
    np.testing.assert_allclose(policy.q_values(obs), expected, rtol=1e-6)
    batch = np.stack([obs, np.zeros(24)])  # the second: hidden (0, 0.5), value 1, advantages 0.25 and 10.25
    zero = np.full(12, 0.25)
    zero[3] += 10.0
    np.testing.assert_allclose(policy.q_values(batch), [expected, 1.0 + zero - zero.mean()], rtol=1e-6)


def test_observations_of_the_wrong_size_and_incomplete_files_are_refused():
    policy = network_from(tensors(), "", CONTRACT, META)
    with pytest.raises(ValueError, match=r"^observation of size 23, the policy needs 24$"):
        policy.q_values(np.zeros(23))
    incomplete = tensors()
    del incomplete["body.0.bias"]
    with pytest.raises(CheckpointError, match=r"^checkpoint lacks network entry 'body.0.bias'$"):
        network_from(incomplete, "", CONTRACT, META)
    with pytest.raises(CheckpointError, match=r"^checkpoint lacks network entry 'value.weight'$"):
        network_from({k: v for k, v in tensors().items() if not k.startswith("value")}, "", CONTRACT,
                     {"network": {"hidden_sizes": [2], "dueling": True}})
    with pytest.raises(CheckpointError, match=r"^checkpoint lacks network entry 'network'$"):
        network_from(tensors(), "", CONTRACT, {})
    with pytest.raises(CheckpointError, match=r"^checkpoint lacks network entry "):
        network_from(tensors(), "", CONTRACT, {"network": {"hidden_sizes": None, "dueling": False}})
    with pytest.raises(CheckpointError, match=r"^checkpoint lacks network entry 'q.body.0.weight'$"):
        network_from(tensors(), "q.", CONTRACT, META)
