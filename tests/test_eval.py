"""dog-eval: greedy policy metrics beside the open-loop trot on the same seeds; pushes; several checkpoints."""

import json

import numpy as np
import pytest
import torch

from dog_learning import checkpoint as ckpt
from dog_learning.agent import PRESETS, DQNAgent
from dog_learning.env import EnvConfig
from dog_learning.evaluate import EvalConfig, evaluate, main, summarize

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared


class TrotAsPolicy:
    """A 'policy' that always picks the trot action: it must reproduce the trot baseline exactly."""

    def __init__(self, contract):
        self.contract = contract

    def reset(self):
        pass

    def __call__(self, obs):
        return 6


def test_trot_action_policy_matches_the_baseline_on_the_same_seeds():
    contract = ckpt.policy_contract(EnvConfig(observation="extended"))
    result = evaluate(TrotAsPolicy(contract), EvalConfig(episodes=2, episode_s=1.0))
    assert result["dqn"] == result["trot"]
    assert result["dqn"]["episodes"] == 2 and result["dqn"]["falls"] == 0
    assert result["dqn"]["forward_speed_mps"] > 0.3


def test_pushes_change_the_episode():
    contract = ckpt.policy_contract(EnvConfig(observation="extended"))
    calm = evaluate(TrotAsPolicy(contract), EvalConfig(episodes=1, episode_s=3.0, baseline=False))["dqn"]
    pushed = evaluate(TrotAsPolicy(contract), EvalConfig(episodes=1, episode_s=3.0, baseline=False, push=True,
                                                         push_force_n=400.0, push_interval_s=0.5))["dqn"]
    assert pushed["roll_max_rad"] > calm["roll_max_rad"]


def test_summarize_counts_falls_and_worst_angles():
    rows = [dict(r, fell=f, roll_p95_rad=p, **{"return": 1.0}) for f, p in ((True, 0.2), (False, 0.01))
            for r in [{k: 0.5 for k in ("duration_s", "distance_m", "forward_speed_mps", "lateral_drift_m", "fall_time_s",
                                        "roll_mean_rad", "roll_max_rad", "pitch_mean_rad", "pitch_max_rad", "pitch_p95_rad",
                                        "height_mean_m", "height_std_m", "stride_length_m", "foot_clearance_m", "foot_x_min_m",
                                        "foot_x_max_m", "touchdown_rate_hz", "stance_slip_mps", "slip_ratio")}]]
    s = summarize(rows)
    assert s["falls"] == 1 and s["roll_p95_rad_worst"] == 0.2 and s["roll_p95_rad"] == pytest.approx(0.105)


def _policy_file(tmp_path, name="policy.safetensors"):
    agent = DQNAgent(56, 12, PRESETS["tuned"], seed=0)
    return ckpt.save_policy(agent, tmp_path / name, ckpt.policy_contract(EnvConfig(observation="extended"), "tuned"))


def test_cli_json_output(tmp_path, capsys):
    path = _policy_file(tmp_path)
    assert main(["--policy", str(path), "--episodes", "1", "--episode-s", "0.5", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    res = out["results"][str(path)]
    assert set(res) == {"dqn", "trot"} and res["trot"]["episodes"] == 1
    for key in ("forward_speed_mps", "roll_p95_rad", "pitch_max_rad", "height_std_m", "stride_length_m",
                "foot_clearance_m", "foot_x_min_m", "stance_slip_mps"):
        assert np.isfinite(res["dqn"][key]) and key in res["trot"]


def test_cli_table_and_run_folder(tmp_path, capsys):
    (tmp_path / "policies").mkdir()
    _policy_file(tmp_path / "policies", "policy_ep000002.safetensors")
    _policy_file(tmp_path)
    assert main(["--policy", str(tmp_path), "--episodes", "1", "--episode-s", "0.5"]) == 0
    out = capsys.readouterr().out
    assert "open-loop trot" in out and "policy_ep000002.safetensors" in out and "policy.safetensors" in out


def test_cli_reports_a_bad_file(tmp_path, capsys):
    bad = tmp_path / "bad.safetensors"
    bad.write_bytes(b"\x80\x04junk")
    assert main(["--policy", str(bad), "--episodes", "1"]) == 2
    assert "sidecar" in capsys.readouterr().err


def test_shipped_policy_walks_a_short_episode():
    policy = ckpt.load_policy()
    result = evaluate(policy, EvalConfig(episodes=1, episode_s=3.0))
    assert result["dqn"]["falls"] == 0
    assert result["dqn"]["forward_speed_mps"] > 0.8 * result["trot"]["forward_speed_mps"]
    assert result["dqn"]["touchdown_rate_hz"] > 1.0 and result["dqn"]["slip_ratio"] < 0.3
