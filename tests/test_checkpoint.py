"""Checkpoints: round trip, atomic pair, and a clear error for every kind of bad file."""

import json
import os
import pickle

import numpy as np
import pytest
import torch

from dog_learning import checkpoint as ckpt
from dog_learning.agent import PRESETS, DQNAgent, DQNConfig, FlatAdam
from dog_learning.env import EnvConfig

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared


def _agent(observation="extended", dueling=False):
    import dataclasses

    cfg = dataclasses.replace(PRESETS["tuned"], observation=observation, dueling=dueling)
    size = 56 if observation == "extended" else 24
    return DQNAgent(size, 12, cfg, seed=3), ckpt.policy_contract(EnvConfig(observation=observation), "tuned")


@pytest.mark.parametrize("dueling", [False, True])
def test_policy_round_trip_matches_torch(tmp_path, dueling):
    agent, contract = _agent(dueling=dueling)
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    policy = ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="extended")))
    obs = np.random.default_rng(0).normal(size=(7, 56)).astype(np.float32)
    np.testing.assert_allclose(policy.q_values(obs), agent.q_values(obs), rtol=1e-5, atol=1e-5)
    assert all(policy(o) == agent.act(o, epsilon=0.0) for o in obs)
    assert policy.contract == contract
    side = json.loads(ckpt.sidecar_path(path).read_text())
    assert side["contract"]["observation"] == "extended" and side["contract"]["joint_names"][0] == "fl_hip"
    assert side["contract"]["decision_period_s"] == 0.05 and side["contract"]["pd_kp_nm_per_rad"][0] == 300.0
    assert not list(tmp_path.glob(".*.tmp"))


def test_training_checkpoint_is_also_a_policy(tmp_path):
    agent, contract = _agent()
    path = tmp_path / "ckpt_000001.safetensors"
    agent.save(path, contract)
    obs = np.ones(56, dtype=np.float32)
    assert ckpt.load_policy(path)(obs) == agent.act(obs, 0.0)
    assert ckpt.latest_valid_checkpoint(tmp_path) == path


def test_missing_file(tmp_path):
    with pytest.raises(ckpt.CheckpointError, match="no such"):
        ckpt.load_policy(tmp_path / "nope.safetensors")


def test_missing_sidecar(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    ckpt.sidecar_path(path).unlink()
    with pytest.raises(ckpt.CheckpointError, match="sidecar is missing"):
        ckpt.load_policy(path)


def test_truncated_file(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(ckpt.CheckpointError, match="truncated"):
        ckpt.load_policy(path)
    # Even when the sidecar's hash is made to agree, a cut safetensors file is refused.
    side = json.loads(ckpt.sidecar_path(path).read_text())
    import hashlib

    side["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    ckpt.sidecar_path(path).write_text(json.dumps(side))
    with pytest.raises(ckpt.CheckpointError, match="not a valid safetensors"):
        ckpt.load_policy(path)


def test_non_finite_weights(tmp_path):
    agent, contract = _agent()
    with torch.no_grad():
        agent.q.head.weight[0, 0] = float("nan")
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    with pytest.raises(ckpt.CheckpointError, match="non-finite"):
        ckpt.load_policy(path)


def test_contract_mismatch(tmp_path):
    agent, contract = _agent(observation="paper")
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    with pytest.raises(ckpt.PolicyContractError, match="observation"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="extended")))
    with pytest.raises(ckpt.PolicyContractError, match="decision_period_s"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper", decision_period_s=0.1)))
    with pytest.raises(ckpt.PolicyContractError, match="preset"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper"), "paper"))
    assert ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="paper"))).contract.preset == "tuned"


class _Exploit:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))


@pytest.mark.parametrize("how", ["pickle", "torch.save", "torch.save legacy"])
def test_pickle_file_is_refused_and_runs_nothing(tmp_path, how):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    marker = tmp_path / "pwned"
    payload = {"weights": _Exploit(str(marker))}
    if how == "pickle":
        path.write_bytes(pickle.dumps(payload))
    elif how == "torch.save":
        torch.save(payload, path)
    else:
        torch.save(payload, path, _use_new_zipfile_serialization=False)
    # A valid-looking sidecar (right format, kind and SHA-256): only the pickle check itself can refuse the file.
    _vouch_for(path)
    with pytest.raises(ckpt.CheckpointError, match=r"a pickle / torch\.save file; refused, since unpickling can run code"):
        ckpt.load_policy(path)
    assert not marker.exists()


def _vouch_for(path):
    """Make the sidecar of `path` agree with the file's current bytes."""
    import hashlib

    side = ckpt.sidecar_path(path)
    meta = json.loads(side.read_text())
    meta["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    side.write_text(json.dumps(meta))


def test_latest_valid_skips_a_half_written_checkpoint(tmp_path):
    agent, contract = _agent()
    good = tmp_path / ckpt.checkpoint_name(5)
    agent.save(good, contract)
    bad = tmp_path / ckpt.checkpoint_name(10)
    agent.save(bad, contract)
    bad.write_bytes(bad.read_bytes()[:100])
    (tmp_path / ckpt.checkpoint_name(15)).write_bytes(b"no sidecar")
    assert ckpt.latest_valid_checkpoint(tmp_path) == good


def _recording_replace(monkeypatch, fail_at=None):
    """Record the destination of every os.replace; raise (a crash) at call number `fail_at` (1-based)."""
    real = os.replace
    calls = []

    def replace(src, dst):
        calls.append(os.path.basename(dst))
        if len(calls) == fail_at:
            raise OSError("power cut")
        real(src, dst)

    monkeypatch.setattr(os, "replace", replace)
    return calls


def test_the_sidecar_is_written_after_the_tensors(tmp_path, monkeypatch):
    agent, contract = _agent()
    calls = _recording_replace(monkeypatch)
    ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    agent.save(tmp_path / ckpt.checkpoint_name(1), contract)
    assert calls == ["p.safetensors", "p.json", "ckpt_000001.safetensors", "ckpt_000001.json"]


def test_a_crash_between_the_two_writes_never_validates(tmp_path, monkeypatch):
    agent, contract = _agent()
    good = tmp_path / ckpt.checkpoint_name(5)
    agent.save(good, contract)
    half = tmp_path / ckpt.checkpoint_name(10)
    _recording_replace(monkeypatch, fail_at=2)  # the first file lands, the process dies before the second
    with pytest.raises(OSError, match="power cut"):
        agent.save(half, contract)
    monkeypatch.undo()
    assert half.exists() and not ckpt.sidecar_path(half).exists(), "the tensors must land first, the sidecar last"
    assert ckpt.latest_valid_checkpoint(tmp_path) == good
    with pytest.raises(ckpt.CheckpointError, match="sidecar is missing"):
        ckpt.load_policy(half)
    assert not list(tmp_path.glob(".*.tmp"))


def test_a_crash_while_overwriting_leaves_a_file_that_never_validates(tmp_path, monkeypatch):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    with torch.no_grad():
        agent.q.head.bias += 1.0
    _recording_replace(monkeypatch, fail_at=2)
    with pytest.raises(OSError):
        ckpt.save_policy(agent, path, contract)
    monkeypatch.undo()
    with pytest.raises(ckpt.CheckpointError, match="do not match the sidecar's SHA-256"):
        ckpt.load_policy(path)


def test_write_atomic_keeps_old_file_when_writing_fails(tmp_path, monkeypatch):
    target = tmp_path / "f.bin"
    ckpt.write_atomic(target, b"old")

    def boom(*a):
        raise OSError("disk full")

    monkeypatch.setattr(os, "fsync", boom)
    with pytest.raises(OSError):
        ckpt.write_atomic(target, b"new")
    assert target.read_bytes() == b"old"
    assert not list(tmp_path.glob(".*.tmp"))


def test_shipped_policy_loads_with_the_default_contract():
    from safetensors.numpy import load_file

    path = ckpt.default_policy_path()
    assert path.exists() and ckpt.sidecar_path(path).exists(), "the shipped policy is missing from the package data"
    policy = ckpt.load_policy(expected=ckpt.policy_contract(EnvConfig(observation=policy_observation(path))))
    # The same network computed independently, in float64, from the raw tensors of the file.
    raw = {k: v.astype(np.float64) for k, v in load_file(str(path)).items()}
    hidden = json.loads(ckpt.sidecar_path(path).read_text())["network"]["hidden_sizes"]
    obs = np.random.default_rng(5).normal(size=(64, policy.contract.observation_size))
    obs[0] = 0.0
    h = obs
    for i in range(len(hidden)):
        h = np.maximum(h @ raw[f"body.{2 * i}.weight"].T + raw[f"body.{2 * i}.bias"], 0.0)
    q = h @ raw["head.weight"].T + raw["head.bias"]
    np.testing.assert_allclose(policy.q_values(obs.astype(np.float32)), q, rtol=1e-4, atol=1e-4)
    margin = np.sort(q, axis=1)[:, -1] - np.sort(q, axis=1)[:, -2]
    clear = margin > 1e-3  # argmax compared where float32 rounding cannot flip it
    assert clear.sum() >= 50
    assert [policy(o) for o in obs.astype(np.float32)[clear]] == list(np.argmax(q[clear], axis=1))


def _hand_made_policy(tmp_path, dueling):
    """A 24 → 2 → 12 network with weights chosen so that its Q-values are known by hand."""
    agent = DQNAgent(24, 12, DQNConfig(observation="paper", hidden_sizes=(2,), dueling=dueling), seed=0)
    with torch.no_grad():
        agent.q.body[0].weight.zero_()
        agent.q.body[0].weight[0, 0] = 1.0     # h0 = relu(x0)
        agent.q.body[0].weight[1, 1] = -1.0    # h1 = relu(0.5 - x1)
        agent.q.body[0].bias.copy_(torch.tensor([0.0, 0.5]))
        k = torch.arange(12, dtype=torch.float32)
        agent.q.head.weight.copy_(torch.stack([k, -2.0 * k], dim=1))   # q_k = k·h0 − 2k·h1 + b_k
        agent.q.head.bias.copy_(torch.tensor([0, 0, 0, 0, 6.0, 0, 0, 0, 0, 0, 0, 0]))
        if dueling:
            agent.q.value.weight.copy_(torch.tensor([[10.0, 0.0]]))   # V = 10·h0 + 1
            agent.q.value.bias.fill_(1.0)
    contract = ckpt.policy_contract(EnvConfig(observation="paper"))
    return ckpt.load_policy(ckpt.save_policy(agent, tmp_path / "hand.safetensors", contract))


@pytest.mark.parametrize("dueling", [False, True])
def test_greedy_policy_computes_the_known_q_values(tmp_path, dueling):
    policy = _hand_made_policy(tmp_path, dueling)
    k = np.arange(12.0)
    bias = np.where(k == 4, 6.0, 0.0)
    cases = []
    x = np.zeros(24, dtype=np.float32)
    x[0], x[1] = 2.0, 3.0                   # h = (2, 0): q_k = 2k + b_k, the largest k wins
    cases.append((x.copy(), 2.0 * k + bias, 11))
    x[0], x[1] = -1.0, 0.0                  # h = (0, 0.5): q_k = −k + b_k, the bias of action 4 wins
    cases.append((x.copy(), -k + bias, 4))
    x[0], x[1] = -1.0, 3.0                  # h = (0, 0): q = b
    cases.append((x.copy(), bias, 4))
    for obs, advantage, best in cases:
        expected = advantage
        if dueling:
            h0 = max(float(obs[0]), 0.0)
            expected = (10.0 * h0 + 1.0) + advantage - advantage.mean()
        np.testing.assert_allclose(policy.q_values(obs), expected, rtol=0, atol=1e-5)
        assert policy(obs) == best
    batch = np.stack([c[0] for c in cases])
    assert policy.q_values(batch).shape == (3, 12)
    with pytest.raises(ValueError, match="observation of size 23, the policy needs 24"):
        policy.q_values(np.zeros(23, dtype=np.float32))


def policy_observation(path):
    return json.loads(ckpt.sidecar_path(path).read_text())["contract"]["observation"]


# --------------------------------------------------------------------- training state, sidecar contents, refusals
def _trained_agent(seed=3):
    """A small agent part-way through training: replay filled, Adam stepped, counters and RNGs moved on."""
    import dataclasses

    cfg = dataclasses.replace(PRESETS["tuned"], hidden_sizes=(16,), learning_starts=5, batch_size=4, buffer_size=64,
                              n_step=3, episodes=10)
    agent = DQNAgent(56, 12, cfg, seed=seed)
    rng = np.random.default_rng(seed)
    for episode in range(2):
        for step in range(8):
            obs, nxt = rng.normal(size=56), rng.normal(size=56)
            agent.remember(obs, agent.act(obs), float(rng.normal()), nxt, False, step == 7)
            agent.update()
        agent.end_episode()
    return agent


def _continue(agent, seed=11, steps=6):
    rng = np.random.default_rng(seed)
    out = []
    for step in range(steps):
        obs, nxt = rng.normal(size=56), rng.normal(size=56)
        action = agent.act(obs)
        agent.remember(obs, action, float(rng.normal()), nxt, False, False)
        out.append((action, agent.update()))
    return out


def test_training_checkpoint_restores_the_whole_state(tmp_path):
    agent = _trained_agent()
    contract = ckpt.policy_contract(EnvConfig(observation="extended"), "tuned")
    path = tmp_path / ckpt.checkpoint_name(2)
    agent.save(path, contract, {"episodes": 2, "note": np.float32(1.5)})
    side = json.loads(ckpt.sidecar_path(path).read_text())
    assert side["kind"] == "training" and side["seed"] == 3 and side["tensors_file"] == path.name
    assert side["counters"] == {"steps": agent.steps, "updates": agent.updates, "episodes": 2}
    assert side["replay"] == {"pos": agent.replay.pos, "size": agent.replay.size, "capacity": 64}
    assert side["network"] == {"obs_size": 56, "n_actions": 12, "hidden_sizes": [16], "dueling": False}
    assert side["dqn"]["n_step"] == 3 and side["extra"] == {"episodes": 2, "note": 1.5}
    assert side["contract"]["observation"] == "extended"
    expected = _continue(agent)  # what the saved agent does next

    fresh = DQNAgent(56, 12, agent.config, seed=99)
    assert fresh.load(path, contract) == {"episodes": 2, "note": 1.5}
    saved = DQNAgent(56, 12, agent.config, seed=99)
    saved.load(path, contract)
    assert (saved.steps, saved.updates, saved.episodes) == (side["counters"]["steps"], side["counters"]["updates"], 2)
    assert saved.replay.pos == side["replay"]["pos"] and len(saved.replay) == side["replay"]["size"]
    state = saved.optimizer.state_dict()["state"][0]
    assert int(state["step"]) == side["counters"]["updates"] and state["exp_avg"].abs().sum() > 0
    assert _continue(saved) == expected, "a restored agent continues exactly like the one that was saved"


def test_a_checkpoint_of_torchs_adam_resumes_under_flat_adam(tmp_path):
    """Runs checkpointed while the agent stepped torch.optim.Adam (fused) resume exactly under FlatAdam."""
    import dataclasses

    import torch

    cfg = dataclasses.replace(PRESETS["tuned"], hidden_sizes=(16,), learning_starts=5, batch_size=4, buffer_size=64,
                              n_step=3, episodes=10)
    agent = DQNAgent(56, 12, cfg, seed=3)
    agent.optimizer = torch.optim.Adam([agent._flat], lr=cfg.learning_rate, fused=True)
    rng = np.random.default_rng(3)
    for step in range(16):
        obs, nxt = rng.normal(size=56), rng.normal(size=56)
        agent.remember(obs, agent.act(obs), float(rng.normal()), nxt, False, step % 8 == 7)
        agent.update()
        if step % 8 == 7:
            agent.end_episode()
    contract = ckpt.policy_contract(EnvConfig(observation="extended"), "tuned")
    path = tmp_path / ckpt.checkpoint_name(2)
    agent.save(path, contract)
    resumed = DQNAgent(56, 12, cfg, seed=99)
    resumed.load(path, contract)
    assert isinstance(resumed.optimizer, FlatAdam)
    assert _continue(resumed) == _continue(agent)
    assert torch.equal(resumed._flat, agent._flat)


def test_training_checkpoint_refusals(tmp_path):
    import dataclasses
    import hashlib

    from safetensors.numpy import load_file, save_file

    agent = _trained_agent()
    path = tmp_path / ckpt.checkpoint_name(2)
    agent.save(path)
    other = DQNAgent(56, 12, dataclasses.replace(agent.config, gamma=0.5), seed=0)
    with pytest.raises(ckpt.PolicyContractError, match="trained with other hyperparameters than this run's$"):
        other.load(path)
    smaller = DQNAgent(24, 12, agent.config, seed=0)
    with pytest.raises(ckpt.PolicyContractError, match=r"network 56→12, agent 24→12$"):
        smaller.load(path)
    with pytest.raises(ckpt.CheckpointError, match=r"holds a 'policy' checkpoint, a 'training' one is needed$"):
        agent.load(ckpt.save_policy(agent, tmp_path / "p.safetensors", ckpt.policy_contract(EnvConfig())))
    tensors = load_file(str(path))
    del tensors["rng.torch"]
    save_file(tensors, str(path))
    meta = json.loads(ckpt.sidecar_path(path).read_text())
    meta["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    ckpt.sidecar_path(path).write_text(json.dumps(meta))
    with pytest.raises(ckpt.CheckpointError, match=r"incomplete training checkpoint \('rng.torch'\)$"):
        DQNAgent(56, 12, agent.config, seed=0).load(path)
    agent.remember(np.zeros(56), 0, 1.0, np.zeros(56), False, False)
    with pytest.raises(RuntimeError, match=r"^training checkpoints are taken between episodes \(n-step buffer not empty\)$"):
        agent.save(tmp_path / "mid.safetensors")


def test_checkpoints_are_listed_newest_first_and_policies_are_not_training_states(tmp_path):
    agent, contract = _agent()
    for episode in (5, 15, 10):
        agent.save(tmp_path / ckpt.checkpoint_name(episode), contract)
    assert [p.name for p in ckpt.list_checkpoints(tmp_path)] == [ckpt.checkpoint_name(e) for e in (15, 10, 5)]
    assert ckpt.latest_valid_checkpoint(tmp_path) == tmp_path / ckpt.checkpoint_name(15)
    ckpt.save_policy(agent, tmp_path / ckpt.checkpoint_name(20), contract)  # a policy file under a checkpoint's name
    assert ckpt.latest_valid_checkpoint(tmp_path) == tmp_path / ckpt.checkpoint_name(15)
    assert ckpt.list_checkpoints(tmp_path / "nowhere") == [] and ckpt.latest_valid_checkpoint(tmp_path / "nowhere") is None


def test_policy_sidecar_contents_and_format(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "a" / "b" / "p.safetensors", contract, {"episodes": np.int64(7)})
    text = ckpt.sidecar_path(path).read_text()
    assert text.startswith('{\n "format": "bionic-dog-dqn",\n "version": 1,\n "tensors_file": "p.safetensors",\n')
    assert text.endswith("}\n")
    side = json.loads(text)
    assert side["kind"] == "policy" and side["extra"] == {"episodes": 7}
    assert side["dqn"] == json.loads(json.dumps(__import__("dataclasses").asdict(agent.config)))
    assert side["network"] == {"obs_size": 56, "n_actions": 12, "hidden_sizes": [128, 128], "dueling": False}
    assert ckpt.load_policy(path).meta["extra"] == {"episodes": 7}
    assert ckpt.save_policy(agent, tmp_path / "q.safetensors", contract) and \
        json.loads((tmp_path / "q.json").read_text())["extra"] == {}
    with pytest.raises(TypeError, match=r"^object is not JSON serializable$"):
        ckpt.save_policy(agent, tmp_path / "r.safetensors", contract, {"bad": object()})


@pytest.mark.parametrize("change,message", [
    ({"format": "other"}, r"not a bionic-dog-dqn v1 sidecar$"),
    ({"version": 2}, r"not a bionic-dog-dqn v1 sidecar$"),
    ({"kind": "weights"}, r"holds a 'weights' checkpoint, a 'policy' one is needed$"),
])
def test_sidecars_of_another_format_version_or_kind_are_refused(tmp_path, change, message):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    meta = json.loads(ckpt.sidecar_path(path).read_text())
    meta.update(change)
    ckpt.sidecar_path(path).write_text(json.dumps(meta))
    with pytest.raises(ckpt.CheckpointError, match=message):
        ckpt.load_policy(path)


def test_unreadable_or_non_object_sidecars_are_refused(tmp_path):
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    ckpt.sidecar_path(path).write_text("[1, 2]")
    with pytest.raises(ckpt.CheckpointError, match=r"not a bionic-dog-dqn v1 sidecar$"):
        ckpt.load_policy(path)
    ckpt.sidecar_path(path).write_text("{not json")
    with pytest.raises(ckpt.CheckpointError, match=r"unreadable sidecar \("):
        ckpt.load_policy(path)


def test_contract_comparison(tmp_path):
    import dataclasses

    base = ckpt.policy_contract(EnvConfig(observation="paper"))
    trot = dict(base.trot)
    near = dataclasses.replace(base, pd_kp_nm_per_rad=tuple(v * (1 + 1e-10) for v in base.pd_kp_nm_per_rad),
                               trot={**trot, "foot_x_offset_m": 1e-13})
    assert near.mismatches(base) == [], "float fields compare within 1e-9 (relative) or 1e-12 (absolute)"
    assert dataclasses.replace(base, trot={**trot, "foot_x_offset_m": 0}).mismatches(
        dataclasses.replace(base, trot={**trot, "foot_x_offset_m": 1e-13})) == []
    far = dataclasses.replace(base, pd_kp_nm_per_rad=tuple(v + 1e-3 for v in base.pd_kp_nm_per_rad))
    assert [m.split(":")[0] for m in far.mismatches(base)] == ["pd_kp_nm_per_rad"]
    swapped = dataclasses.replace(base, joint_names=base.joint_names[::-1])
    assert [m.split(":")[0] for m in swapped.mismatches(base)] == ["joint_names"]
    other_level = dataclasses.replace(base, actions={**base.actions, "stride_levels_m": [0.0, 0.1, 0.2, 0.25]})
    assert [m.split(":")[0] for m in other_level.mismatches(base)] == ["actions"]
    problems = ckpt.policy_contract(EnvConfig(observation="paper")).mismatches(ckpt.policy_contract(EnvConfig(observation="extended")))
    assert problems == ["observation: checkpoint has 'paper', expected 'extended'",
                        "observation_size: checkpoint has 24, expected 56"]
    # A contract without a preset (older files) is read with preset None; one without other fields is refused.
    data = base.to_json()
    del data["preset"]
    assert ckpt.PolicyContract.from_json(data).preset is None
    del data["n_actions"], data["trot"]
    with pytest.raises(ckpt.CheckpointError, match=r"^contract lacks \['n_actions', 'trot'\]$"):
        ckpt.PolicyContract.from_json(data)
    # Through a file: every difference is listed, joined by '; ', after the file's name; a null field is a mismatch.
    agent = DQNAgent(24, 12, DQNConfig(observation="paper", hidden_sizes=(4,)), seed=0)
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", base)
    with pytest.raises(ckpt.PolicyContractError, match=r"p\.safetensors: policy contract mismatch: observation: .*; "
                                                       r"observation_size: checkpoint has 24, expected 56$"):
        ckpt.load_policy(path, expected=ckpt.policy_contract(EnvConfig(observation="extended")))
    meta = json.loads(ckpt.sidecar_path(path).read_text())
    meta["contract"]["joint_names"] = None
    meta["contract"]["actions"] = None
    ckpt.sidecar_path(path).write_text(json.dumps(meta))
    with pytest.raises(ckpt.PolicyContractError, match=r"joint_names: checkpoint has None, .*; actions: checkpoint has None"):
        ckpt.load_policy(path, expected=base)


def test_env_config_for_a_contract_round_trips():
    import dataclasses

    from dqn_decision.actions import ActionSetConfig
    from dqn_decision.gait import TrotConfig
    from joint_executor.pd import PDGains

    config = EnvConfig(observation="extended", action_set="paper", decision_period_s=0.04,
                       pd=PDGains(tuple(float(250 + i) for i in range(12)), 6.0, 70.0),
                       actions=ActionSetConfig(stride_levels_m=(0.0, 0.1, 0.15, 0.3), paper_stride_m=0.25),
                       trot=TrotConfig(frequency_hz=1.5, stride_m=0.15, duty_factor=0.6))
    contract = ckpt.policy_contract(config, "paper")
    rebuilt = ckpt.env_config_for(contract, episode_s=3.0)
    assert rebuilt.episode_s == 3.0
    assert ckpt.policy_contract(rebuilt, "paper") == contract
    for name in ("observation", "action_set", "decision_period_s", "actions", "trot"):
        assert getattr(rebuilt, name) == getattr(config, name), name
    for gain in ("kp_nm_per_rad", "kd_nms_per_rad", "torque_limit_nm"):
        assert np.array_equal(rebuilt.pd.vector(gain), config.pd.vector(gain)), gain
    assert isinstance(rebuilt.actions.stride_levels_m, tuple)
    assert dataclasses.replace(rebuilt, episode_s=config.episode_s).observation == "extended"


def test_greedy_policy_details(tmp_path):
    policy = _hand_made_policy(tmp_path, dueling=False)
    assert policy.name == "DQN"
    obs = np.zeros(24)
    obs[0] = 2.0
    assert policy.q_values(obs).dtype == np.float32, "the numpy forward pass is float32, like the torch network"
    # A network without hidden layers reads its input size from the head.
    contract = ckpt.policy_contract(EnvConfig(observation="paper"))
    w = np.arange(12 * 24, dtype=np.float32).reshape(12, 24) / 100.0
    linear = ckpt.GreedyPolicy([], (w, np.zeros(12, dtype=np.float32)), None, contract)
    assert linear(np.eye(24)[3]) == 11 and linear.meta == {}
    with pytest.raises(ckpt.CheckpointError, match=r"^network 24→11 does not fit the contract 24→12$"):
        ckpt.GreedyPolicy([], (w[:11], np.zeros(11, dtype=np.float32)), None, contract)
    with pytest.raises(ckpt.CheckpointError, match=r"^network 23→12 does not fit the contract 24→12$"):
        ckpt.GreedyPolicy([], (w[:, :23], np.zeros(12, dtype=np.float32)), None, contract)


def test_more_refusals_and_defaults(tmp_path):
    import hashlib

    from safetensors.numpy import load_file, save_file

    dueling = _hand_made_policy(tmp_path, dueling=True)
    assert dueling.q_values(np.ones(24)).dtype == np.float32
    # A file that lacks one of the network's tensors.
    agent, contract = _agent()
    path = ckpt.save_policy(agent, tmp_path / "p.safetensors", contract)
    tensors = load_file(str(path))
    del tensors["head.bias"]
    save_file(tensors, str(path))
    meta = json.loads(ckpt.sidecar_path(path).read_text())
    meta["tensors_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()
    ckpt.sidecar_path(path).write_text(json.dumps(meta))
    with pytest.raises(ckpt.CheckpointError, match=r"^checkpoint lacks network entry 'head.bias'$"):
        ckpt.load_policy(path)
    # A training checkpoint is checked against the run's contract, and the error names the file.
    trained = _trained_agent()
    train_path = tmp_path / ckpt.checkpoint_name(3)
    trained.save(train_path, ckpt.policy_contract(EnvConfig(observation="extended"), "tuned"))
    with pytest.raises(ckpt.PolicyContractError, match=r"ckpt_000003\.safetensors: policy contract mismatch: decision_period_s"):
        DQNAgent(56, 12, trained.config, seed=0).load(train_path, ckpt.policy_contract(
            EnvConfig(observation="extended", decision_period_s=0.1), "tuned"))
    # An older sidecar without 'extra' gives {}.
    meta = json.loads(ckpt.sidecar_path(train_path).read_text())
    del meta["extra"]
    ckpt.sidecar_path(train_path).write_text(json.dumps(meta))
    assert DQNAgent(56, 12, trained.config, seed=0).load(train_path) == {}


def test_prune_keeps_the_newest_checkpoints(tmp_path):
    agent, contract = _agent()
    for episode in (1, 2, 3, 4):
        agent.save(tmp_path / ckpt.checkpoint_name(episode), contract)
    (tmp_path / ckpt.checkpoint_name(1)).unlink()  # a checkpoint left half-removed: only its sidecar is there
    ckpt.prune_checkpoints(tmp_path, keep=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt_000003.json", "ckpt_000003.safetensors",
                                                         "ckpt_000004.json", "ckpt_000004.safetensors"]
    ckpt.prune_checkpoints(tmp_path, keep=0)  # at least one stays
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ckpt_000004.json", "ckpt_000004.safetensors"]
