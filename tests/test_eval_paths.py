"""dog-eval --commands, dog-eval --matrix, make demo's script and dog-train's command line, by value: each figure they
print is recomputed here from the env's own step info on the same seeds, by code that shares none of theirs."""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from dog_common.command import CommandLimits, VelocityCommand
from dog_learning import checkpoint as ckpt
from dog_learning.command_eval import SETTLE_S, SegmentMetrics, summarize_segments, trace_row
from dog_learning.env import BionicDogEnv, EnvConfig
from dog_learning.evaluate import EvalConfig, command_schedule, eval_seed, evaluate_commands, main
from dog_learning.matrix import Cell, HEADER, evaluate_matrix, format_matrix, format_row, run_cell
from dqn_decision.command import FIXED_SCHEDULE, Segment, random_schedule
from dqn_decision.policies import OpenLoopTrot
from test_eval import TrotAsPolicy as _Trot  # the trot action every decision: the baseline without the roll reflex

torch.set_num_threads(1)


def _segment(label="s", **values) -> SegmentMetrics:
    fields = {f.name: 0.0 for f in dataclasses.fields(SegmentMetrics)}
    fields.update(label=label, **values)
    return SegmentMetrics(**fields)


def test_segments_are_summarized_per_label_with_the_worst_episode():
    nan = math.nan
    per_episode = [
        [_segment("go", command_forward_mps=0.6, speed_mean_mps=0.5, speed_error_mean_mps=-0.1, time_to_stop_s=nan,
                  drift_per_10m_m=0.2, roll_p95_rad=0.01),
         _segment("stop", time_to_stop_s=0.4, standing_pitch_p95_rad=0.02)],
        [_segment("go", command_forward_mps=0.6, speed_mean_mps=0.7, speed_error_mean_mps=0.3, time_to_stop_s=nan,
                  drift_per_10m_m=-0.6, roll_p95_rad=0.03)],
        [_segment("go", command_forward_mps=0.6, speed_mean_mps=0.6, speed_error_mean_mps=-0.5, time_to_stop_s=nan,
                  drift_per_10m_m=nan, roll_p95_rad=0.02),
         _segment("stop", time_to_stop_s=nan, standing_pitch_p95_rad=0.04)],
    ]
    go, stop = summarize_segments(per_episode)
    assert (go["label"], go["episodes"], stop["label"], stop["episodes"]) == ("go", 3, "stop", 2)
    assert go["command_forward_mps"] == 0.6 and go["command_yaw_rate_radps"] == 0.0
    assert go["speed_mean_mps"] == pytest.approx(0.6) and go["speed_error_mean_mps"] == pytest.approx(-0.1)
    assert go["speed_error_mean_mps_worst"] == pytest.approx(0.5), "the largest |mean error| of an episode"
    assert go["drift_per_10m_m"] == pytest.approx(-0.2) and go["drift_per_10m_m_worst"] == pytest.approx(0.6)
    assert go["roll_p95_rad_worst"] == pytest.approx(0.03) and go["roll_p95_rad"] == pytest.approx(0.02)
    assert math.isnan(go["time_to_stop_s"]) and math.isnan(go["time_to_stop_s_worst"]) and go["never_stopped"] == 3
    assert stop["time_to_stop_s"] == 0.4 == stop["time_to_stop_s_worst"] and stop["never_stopped"] == 1
    assert stop["standing_pitch_p95_rad"] == pytest.approx(0.03) and stop["standing_pitch_p95_rad_worst"] == 0.04
    assert set(go) == set(stop)
    keys = ("speed_mean_mps", "speed_error_mean_mps", "speed_rmse_mps", "yaw_rate_mean_radps",
            "yaw_rate_error_mean_radps", "yaw_rate_rmse_radps", "distance_m", "drift_per_10m_m", "time_to_stop_s",
            "standing_roll_p95_rad", "standing_pitch_p95_rad", "roll_p95_rad", "pitch_p95_rad")
    worst = ("speed_error_mean_mps", "yaw_rate_error_mean_radps", "drift_per_10m_m", "time_to_stop_s",
             "standing_roll_p95_rad", "standing_pitch_p95_rad", "roll_p95_rad", "pitch_p95_rad")
    assert set(go) == {"label", "command_forward_mps", "command_yaw_rate_radps", "episodes", "never_stopped",
                       *keys, *(k + "_worst" for k in worst)}


def test_a_trace_row_is_the_step_infos_fields_in_order():
    info = {"time_s": 1.0, "command_forward_mps": 2.0, "command_yaw_rate_radps": 3.0, "forward_speed_mps": 4.0,
            "yaw_rate_radps": 5.0, "x_m": 6.0, "y_m": 7.0, "yaw_rad": 8.0, "roll_rad": 9.0, "pitch_rad": 10.0, "z": 0}
    assert trace_row(info) == (1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0)


def test_each_command_mode_has_its_schedule():
    limits = CommandLimits(max_forward_mps=0.8)
    assert command_schedule("fixed", 5, 3.0, limits) is FIXED_SCHEDULE
    assert command_schedule("straight", 5, 3.0, limits) == (Segment("straight 0.8", 3.0, VelocityCommand(0.8, 0.0)),)
    assert command_schedule("random", 5, 3.0, limits) == random_schedule(5, 3.0)
    assert command_schedule("random", 6, 3.0, limits) != random_schedule(5, 3.0)


def _drive(policy_factory, env_config, seed, schedule):
    """Step info of one command episode, driven here."""
    infos = []
    env = BionicDogEnv(env_config)
    policy = policy_factory(env)
    obs, _ = env.reset(seed=seed, options={"schedule": schedule})
    policy.reset()
    while True:
        obs, _, terminated, truncated, info = env.step(policy(obs))
        infos.append(info)
        if terminated or truncated:
            env.close()
            return infos


@pytest.fixture(scope="module")
def command_policy():
    return ckpt.load_policy(ckpt.named_policy_path("command"))


def test_dog_eval_commands_straight_reports_what_the_episodes_did(command_policy, capsys):
    episode_s = 2.5
    assert main(["--policy", "command", "--commands", "straight", "--episodes", "2", "--episode-s", str(episode_s),
                 "--seed", "3", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    (result,) = out["results"].values()
    env_config = ckpt.env_config_for(command_policy.contract, "", episode_s=episode_s)
    limits = env_config.command_limits
    for who, factory in (("dqn", lambda env: command_policy), ("baseline", OpenLoopTrot)):
        r = result[who]
        assert (r["episodes"], r["falls"]) == (2, 0)
        (seg,) = r["segments"]
        assert seg["label"] == f"straight {limits.max_forward_mps:.1f}" and seg["episodes"] == 2
        speeds, first = [], None
        for i in range(2):
            schedule = (Segment(seg["label"], episode_s, VelocityCommand(limits.max_forward_mps, 0.0)),)
            infos = _drive(factory, env_config, eval_seed(3, i), schedule)
            first = first or infos
            speeds.append(np.mean([x["forward_speed_mps"] for x in infos if x["time_s"] > SETTLE_S + 1e-9]))
        assert seg["speed_mean_mps"] == pytest.approx(np.mean(speeds), abs=1e-12)
        assert seg["speed_error_mean_mps"] == pytest.approx(np.mean(speeds) - limits.max_forward_mps, abs=1e-12)
        assert r["trace_first_episode"] == [list(trace_row(x)) for x in first]
    assert result["dqn"]["segments"][0]["speed_mean_mps"] != result["baseline"]["segments"][0]["speed_mean_mps"]


def test_dog_eval_commands_random_reports_the_rmse_of_every_decision(command_policy, capsys):
    assert main(["--policy", "command", "--commands", "random", "--episodes", "1", "--episode-s", "2.0",
                 "--no-baseline", "--json"]) == 0
    (result,) = json.loads(capsys.readouterr().out)["results"].values()
    assert result["baseline"] is None and "segments" not in result["dqn"]
    env_config = ckpt.env_config_for(command_policy.contract, "", episode_s=2.0)
    infos = _drive(lambda env: command_policy, env_config, eval_seed(0, 0), random_schedule(eval_seed(0, 0), 2.0))
    speed = [x["forward_speed_mps"] - x["command_forward_mps"] for x in infos]
    yaw = [x["yaw_rate_radps"] - x["command_yaw_rate_radps"] for x in infos]
    assert result["dqn"]["speed_rmse_mps"] == pytest.approx(math.sqrt(np.mean(np.square(speed))), abs=1e-12)
    assert result["dqn"]["yaw_rate_rmse_radps"] == pytest.approx(math.sqrt(np.mean(np.square(yaw))), abs=1e-12)
    assert len(result["dqn"]["trace_first_episode"]) == len(infos) == 2.0 / env_config.decision_period_s


def test_dog_eval_commands_table_and_refusals(command_policy, capsys):
    assert main(["--policy", "command", "--commands", "straight", "--episodes", "1", "--episode-s", "2.0"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "(1 episodes, straight commands, seed 0)" in lines[0]
    assert lines[1] == "  DQN: falls 0 of 1" and lines[4] == "  command map: falls 0 of 1"
    assert lines[2].split() == ["segment", "cmd", "v", "cmd", "w", "speed", "err", "rmse", "yaw", "err", "rmse",
                                "drift/10m", "stop", "s", "roll", "p95", "pitch", "p95"]
    row = lines[3].split()
    assert row[:4] == ["straight", "1.0", "1.00", "+0.00"] and row[11] == "-", "no stop segment: no time to stop"
    assert main(["--policy", "command", "--commands", "straight", "--episodes", "1", "--episode-s", "2.0", "--json"]) == 0
    (seg,) = next(iter(json.loads(capsys.readouterr().out)["results"].values()))["dqn"]["segments"]
    assert row[4:7] == [f"{seg['speed_mean_mps']:.3f}", f"{seg['speed_error_mean_mps']:+.3f}", f"{seg['speed_rmse_mps']:.3f}"]
    assert main(["--policy", "command", "--commands", "random", "--episodes", "1", "--episode-s", "1.0"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert main(["--policy", "command", "--commands", "random", "--episodes", "1", "--episode-s", "1.0", "--json"]) == 0
    r = next(iter(json.loads(capsys.readouterr().out)["results"].values()))
    for who, at in (("dqn", 2), ("baseline", 4)):
        assert lines[at] == (f"    speed RMSE {r[who]['speed_rmse_mps']:.3f} m/s, yaw-rate RMSE "
                             f"{r[who]['yaw_rate_rmse_radps']:.3f} rad/s")
    with pytest.raises(SystemExit, match="--commands needs a command-following policy"):
        evaluate_commands(ckpt.load_policy(ckpt.named_policy_path("shipped")), EvalConfig(commands="fixed"))
    with pytest.raises(SystemExit):
        main(["--policy", "command", "--commands", "sideways"])
    assert "--commands must be one of fixed, random, straight, got 'sideways'" in capsys.readouterr().err


def test_a_matrix_cell_is_what_its_episodes_did():
    from dog_learning.evaluate import run_episodes, summarize

    config = EnvConfig(observation="extended", episode_s=1.0, randomize=("all",))
    cell = run_cell(OpenLoopTrot, config, 2, lambda i: eval_seed(4, i))
    rows = run_episodes(OpenLoopTrot, config, 2, 4)
    s = summarize(rows)
    assert cell["episodes"] == 2 and cell["falls"] == s["falls"] == 0
    for key in ("forward_speed_mps", "roll_p95_rad", "pitch_p95_rad", "slip_ratio", "distance_m"):
        assert cell[key] == pytest.approx(s[key], abs=1e-12), key
    assert math.isnan(cell["uphill_speed_mps"]), "no uphill on flat ground"
    assert rows[0]["distance_m"] != rows[1]["distance_m"], "two seeds, two episodes"


def test_the_uphill_speed_of_a_slope_cell_is_measured():
    config = EnvConfig(observation="extended", episode_s=4.0, terrain="slope")
    cell = run_cell(OpenLoopTrot, config, 1, lambda i: eval_seed(0, i))
    assert math.isfinite(cell["uphill_speed_mps"]) and 0.0 < cell["uphill_speed_mps"] < cell["forward_speed_mps"]


def test_evaluate_matrix_runs_each_cell_and_its_open_loop_baseline():
    contract = ckpt.policy_contract(EnvConfig(observation="extended"))
    base = EnvConfig(observation="extended", episode_s=0.6)
    cells = [Cell("flat", 1.0, False), Cell("flat", 1.0, True, 80.0)]
    logged = []
    rows = evaluate_matrix(_Trot(contract), base, 1, lambda i: eval_seed(0, i), cells, log=logged.append)
    assert [r["label"] for r in rows] == ["flat nominal", "flat randomized + 80 N pushes"]
    assert rows[1]["cell"] == {"terrain": "flat", "difficulty": 1.0, "randomized": True, "push_force_n": 80.0}
    assert logged == [format_row(r) for r in rows]
    nominal = run_cell(OpenLoopTrot, dataclasses.replace(
        base, actions=dataclasses.replace(base.actions, roll_gain_m_per_rad=0.0)), 1, lambda i: eval_seed(0, i))
    assert rows[0]["baseline"] == nominal
    pushed = dataclasses.replace(base, randomize=("all",), push_force_n=80.0)
    assert rows[1]["dqn"] == run_cell(_Trot, pushed, 1, lambda i: eval_seed(0, i))
    assert rows[1]["dqn"] != rows[0]["dqn"]
    (alone,) = evaluate_matrix(_Trot(contract), base, 1, lambda i: eval_seed(0, i), cells[:1], baseline=False)
    assert alone["baseline"] is None and alone["dqn"] == rows[0]["dqn"]


def test_a_matrix_row_and_table_read_as_documented():
    row = {"label": "bumps ×2 randomized", "dqn": {"falls": 1, "episodes": 20, "forward_speed_mps": 0.81234,
                                                   "uphill_speed_mps": 0.4567, "roll_p95_rad": 0.0456,
                                                   "pitch_p95_rad": 0.0321, "slip_ratio": 0.1},
           "baseline": {"falls": 3, "episodes": 20, "forward_speed_mps": 0.5, "slip_ratio": 0.25}}
    assert format_row(row) == ("| bumps ×2 randomized | 1/20 | 3/20 | 0.812 | 0.500 | 0.457 | 0.046 | 0.032 | 0.100 | "
                               "0.250 |")
    alone = dict(row, baseline=None, dqn=dict(row["dqn"], uphill_speed_mps=math.nan, slip_ratio=math.inf))
    assert format_row(alone) == "| bumps ×2 randomized | 1/20 | – | 0.812 | – | – | 0.046 | 0.032 | – | – |"
    assert format_matrix([row, alone], "title") == "\n".join(["title", "", HEADER, format_row(row), format_row(alone)])
    assert Cell("steps", 1.5, False).label == "steps ×1.5 nominal"


def test_dog_eval_matrix_from_the_command_line(capsys, tmp_path):
    assert main(["--matrix", "--matrix-terrains", "flat", "--episodes", "1", "--episode-s", "0.4", "--push-force-n",
                 "60", "--no-baseline", "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert [r["label"] for r in out["matrix"]] == ["flat nominal", "flat randomized", "flat randomized + 60 N pushes"]
    assert all(r["baseline"] is None and r["dqn"]["episodes"] == 1 for r in out["matrix"])
    assert out["title"].endswith("1 episodes of 0.4 s per cell, seed 0; baseline = the policy's gait generator played "
                                 "open-loop")
    assert main(["--matrix", "--matrix-terrains", "bumps", "--matrix-difficulties", "0.5", "2", "--episodes", "1",
                 "--episode-s", "0.4", "--no-baseline"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[2:4] == HEADER.splitlines()
    assert [line.split(" | ")[0] for line in lines[4:]] == ["| bumps ×0.5 nominal", "| bumps ×0.5 randomized",
                                                            "| bumps ×2 nominal", "| bumps ×2 randomized"]
    (tmp_path / "policies").mkdir()
    for name in ("policy_ep000001.safetensors", "policy_ep000002.safetensors"):
        (tmp_path / "policies" / name).write_bytes(ckpt.named_policy_path("shipped").read_bytes())
    assert main(["--matrix", "--policy", str(tmp_path)]) == 2
    assert capsys.readouterr().err == "dog-eval --matrix takes one policy file\n"
    assert main(["--matrix", "--matrix-terrains", "lava", "--episodes", "1"]) == 2
    assert "dog-eval: terrain must be one of ('flat', 'bumps', 'slope', 'steps', 'mixed'), got 'lava'" in (
        capsys.readouterr().err), "refused before any cell runs"
    assert main(["--matrix", "--matrix-terrains", "flat", "steps", "--matrix-difficulties", "9", "--episodes", "1"]) == 2
    assert "dog-eval: " in capsys.readouterr().err


def test_make_demos_script_prints_the_trots_episode(capsys):
    from dog_learning import demo

    assert demo.main(["--seconds", "2.5", "--seed", "2"]) == 0
    out = capsys.readouterr().out
    env = BionicDogEnv(record=True, episode_s=2.5)
    policy = OpenLoopTrot(env)
    obs, _ = env.reset(seed=2)
    total, printed = 0.0, []
    while True:
        obs, reward, terminated, truncated, info = env.step(policy(obs))
        total += reward
        if env.decision % 20 == 0:
            printed.append(f"t={info['time_s']:5.2f} s  x={info['x_m']:6.3f} m  reward={reward:6.3f}  "
                           f"height={info['torso_height_m']:.3f} m")
        if terminated or truncated:
            break
    env.close()
    lines = out.splitlines()
    assert lines[:len(printed)] == printed and len(printed) == 2
    assert lines[len(printed) + 1] == f"open-loop trot, 2.5 s, return {total:.2f}"
    metrics = dict(line.split() for line in lines[len(printed) + 2:])
    assert metrics["fell"] == "False" and float(metrics["distance_m"]) == pytest.approx(info["x_m"], abs=0.05)
    assert all(len(v.split(".")[1]) == 4 for v in metrics.values() if "." in v), "floats to 4 decimals"
    assert float(metrics["duration_s"]) == pytest.approx(2.5)


def test_make_demos_script_defaults_and_help(capsys):
    from dog_learning import demo

    assert demo.main([]) == 0
    default = capsys.readouterr().out
    lines = default.splitlines()
    assert [line[:5] for line in lines[:10]] == [f"t={t:5.2f}"[:5] for t in range(1, 11)] and lines[10] == ""
    assert lines[11].startswith("open-loop trot, 10.0 s, return ")
    assert demo.main(["--seed", "0", "--seconds", "10"]) == 0 and capsys.readouterr().out == default
    assert demo.main(["--seed", "1", "--seconds", "10"]) == 0 and capsys.readouterr().out != default, "seeds differ"
    with pytest.raises(SystemExit):
        demo.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert " ".join(demo.__doc__.split()) in text
    assert "--seconds SECONDS episode length (s) --seed SEED reset seed" in text


def test_dog_train_from_the_command_line(tmp_path, capsys):
    from dog_learning.train import main as train_main

    out = tmp_path / "run"
    assert train_main(["--out", str(out), "--episodes", "2", "--episode-s", "0.2", "--learning-starts", "5",
                       "--learning-rate", "0.01", "--no-progress", "--no-tensorboard", "--checkpoint-every", "1"]) == 0
    assert (out / ckpt.POLICY_FILE).exists() and len((out / "metrics.csv").read_text().splitlines()) == 3
    assert json.loads((out / "config.json").read_text())["dqn"]["learning_rate"] == 0.01
    assert train_main(["--out", str(tmp_path / "part"), "--episodes", "3", "--episode-s", "0.2", "--no-progress",
                       "--no-tensorboard", "--stop-after-episodes", "1"]) == 0, "stopping early on purpose is no failure"
    with pytest.raises(SystemExit, match="dog-train: unknown preset 'fast'; choose one of"):
        train_main(["--preset", "fast"])
    with pytest.raises(SystemExit, match="dog-train: unknown task 'dance'; choose one of"):
        train_main(["--task", "dance"])


def test_dog_eval_forward_table_json_and_refusals(tmp_path, capsys, monkeypatch):
    shipped = ckpt.named_policy_path("shipped")
    monkeypatch.chdir(tmp_path)
    assert main(["--policy", "shipped", "--episodes", "1", "--episode-s", "0.5", "--push", "--push-force-n", "30"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"{shipped} (1 episodes of 0.5 s, seed 0, pushes up to 30 N)"
    assert lines[1].split() == ["metric", "DQN", "open-loop", "trot"] and lines[2].split()[0] == "falls"
    assert lines[2].split()[1:] == ["0", "0"] and float(lines[3].split()[-1]) > 0.0, "the trot's column beside"
    assert main(["--policy", "shipped", "--episodes", "1", "--episode-s", "0.5", "--seed", "4"]) == 0
    assert capsys.readouterr().out.splitlines()[0] == f"{shipped} (1 episodes of 0.5 s, seed 4)"
    (tmp_path / "run" / "policies").mkdir(parents=True)
    for name in ("policies/policy_ep000001.safetensors", "policies/policy_ep000002.safetensors", "policy.safetensors"):
        for suffix in (".safetensors", ".json"):
            (tmp_path / "run" / name).with_suffix(suffix).write_bytes(shipped.with_suffix(suffix).read_bytes())
    assert main(["--policy", "run", "--episodes", "1", "--episode-s", "0.5", "--json"]) == 0
    text = capsys.readouterr().out
    from dog_common import strict_json

    assert text == strict_json.dumps(json.loads(text), indent=1) + "\n"
    assert json.loads(text)["config"]["episode_s"] == 0.5
    results = json.loads(text)["results"]
    assert list(results) == ["run/policies/policy_ep000001.safetensors", "run/policies/policy_ep000002.safetensors",
                             "run/policy.safetensors"], "shown relative to the working folder"
    trots = [r["trot"] for r in results.values()]
    assert trots[0] is not None and trots[0] == trots[1] == trots[2], "the trot is run once and shown beside each"
    assert results["run/policy.safetensors"]["dqn"] == results["run/policies/policy_ep000001.safetensors"]["dqn"]
    assert main(["--policy", "run", "--episodes", "1", "--episode-s", "0.5", "--no-baseline", "--json"]) == 0
    assert all(r["trot"] is None for r in json.loads(capsys.readouterr().out)["results"].values())
    assert main(["--policy", "run", "--episodes", "1", "--episode-s", "0.5"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == "1 episodes of 0.5 s, seed 0" and lines[2].startswith("  open-loop trot")
    assert lines[1].split() == ["policy", "falls", "speed", "roll_p95", "pitch_p95", "height", "stride", "slip"]
    assert len({line.split()[1] for line in lines[3:]}) >= 1 and lines[2].split()[2] != "nan"
    assert [line.split()[0] for line in lines[3:]] == ["policy_ep000001.safetensors", "policy_ep000002.safetensors",
                                                       "policy.safetensors"]
    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as refused:
        main(["--policy", "empty"])
    assert str(refused.value) == "dog-eval: no policy files in empty"
    assert main(["--policy", "shipped", "--robot", "go1", "--episodes", "1"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"dog-eval: {shipped}: ") and "go1" in err
    assert main(["--policy", "command", "--robot", "go2", "--commands", "straight", "--episodes", "1"]) == 2
    assert "go2" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: dog-eval [-h] [--policy POLICY]")
    from dog_learning import evaluate as evaluation

    assert " ".join(evaluation.__doc__.split()) + " options:" in text


def test_dog_eval_commands_takes_each_snapshot_of_a_run(tmp_path, capsys):
    command = ckpt.named_policy_path("command")
    (tmp_path / "policies").mkdir()
    for name in ("policies/policy_ep000001", "policy"):
        for suffix in (".safetensors", ".json"):
            (tmp_path / (name + suffix)).write_bytes(command.with_suffix(suffix).read_bytes())
    assert main(["--policy", str(tmp_path), "--commands", "straight", "--episodes", "1", "--episode-s", "2.0",
                 "--no-baseline"]) == 0
    titles = [line for line in capsys.readouterr().out.splitlines() if not line.startswith(" ")]
    assert titles == [f"{tmp_path / 'policies' / 'policy_ep000001.safetensors'} (1 episodes, straight commands, seed 0)",
                      f"{tmp_path / 'policy.safetensors'} (1 episodes, straight commands, seed 0)"]


def test_the_matrix_cells_are_the_documented_grid():
    from dog_learning.matrix import cells

    assert cells(("flat", "bumps"), (0.5, 2.0), 50.0) == [
        Cell("flat", 1.0, False), Cell("flat", 1.0, True), Cell("flat", 1.0, True, 50.0),
        Cell("bumps", 0.5, False), Cell("bumps", 0.5, True), Cell("bumps", 2.0, False), Cell("bumps", 2.0, True)]
    assert [c.randomized for c in cells(("flat",), (1.0,), 0.0)] == [False, True], "no push cell without a push force"
    assert cells(("slope",), (1.0,), 1.0) == [Cell("slope", 1.0, False), Cell("slope", 1.0, True)], "pushes on flat only"
    assert cells(("flat",), (3.0,), 1.0)[-1] == Cell("flat", 1.0, True, 1.0)
    assert all(type(c.randomized) is bool for c in cells(("flat", "steps"), (1.0,), 5.0))


def test_each_matrix_cell_runs_on_its_own_ground_dynamics_and_pushes():
    contract = ckpt.policy_contract(EnvConfig(observation="extended"))
    base = EnvConfig(observation="extended", episode_s=3.0, push_interval_s=0.2, push_duration_s=0.1)
    base = dataclasses.replace(base, actions=dataclasses.replace(base.actions, roll_gain_m_per_rad=0.5))
    seeds = lambda i: eval_seed(2, i)  # noqa: E731
    cells = [Cell("bumps", 2.0, False), Cell("flat", 1.0, True, 300.0)]
    rows = evaluate_matrix(_Trot(contract), base, 1, seeds, cells)
    bumps = dataclasses.replace(base, terrain="bumps", terrain_difficulty=2.0)
    pushed = dataclasses.replace(base, randomize=("all",), push_force_n=300.0)
    assert rows[0]["dqn"] == run_cell(_Trot, bumps, 1, seeds)
    assert rows[1]["dqn"] == run_cell(_Trot, pushed, 1, seeds)
    for row, config in zip(rows, (bumps, pushed)):
        open_loop = dataclasses.replace(config, actions=dataclasses.replace(config.actions, roll_gain_m_per_rad=0.0))
        assert row["baseline"] == run_cell(OpenLoopTrot, open_loop, 1, seeds), "the gait open-loop: no roll reflex"
        assert row["baseline"] != run_cell(OpenLoopTrot, config, 1, seeds)
    assert rows[0]["dqn"] != run_cell(_Trot, dataclasses.replace(bumps, terrain_difficulty=1.0), 1, seeds)
    assert rows[1]["dqn"] != run_cell(_Trot, dataclasses.replace(pushed, push_force_n=0.0), 1, seeds)


def test_dog_eval_matrix_json_is_the_cells_run_with_the_flags_given(capsys):
    command = ckpt.load_policy(ckpt.named_policy_path("command"))
    argv = ["--matrix", "--policy", "command", "--matrix-terrains", "flat", "--episodes", "1", "--episode-s", "0.4",
            "--push-force-n", "200", "--push-interval-s", "0.15", "--push-duration-s", "0.05", "--seed", "3", "--json"]
    assert main(argv) == 0
    text = capsys.readouterr().out
    out = json.loads(text)
    from dog_common import strict_json

    assert text == strict_json.dumps(out, indent=1) + "\n"
    assert out["config"]["episodes"] == 1 and out["config"]["push_interval_s"] == 0.15
    push_row = out["matrix"][2]
    assert push_row["label"] == "flat randomized + 200 N pushes" and push_row["baseline"] is not None
    base = ckpt.env_config_for(command.contract, "", episode_s=0.4, push_duration_s=0.05, push_interval_s=0.15)
    config = dataclasses.replace(base, randomize=("all",), push_force_n=200.0)
    expected = run_cell(lambda env: command, config, 1, lambda i: eval_seed(3, i))
    assert push_row["dqn"] == json.loads(strict_json.dumps(expected))
    assert all(r["dqn"]["distance_m"] < 0.6 for r in out["matrix"]), "0.4 s episodes"
    assert main(["--matrix", "--robot", "go1", "--episodes", "1", "--episode-s", "0.2"]) == 2
    assert capsys.readouterr().err.startswith("dog-eval: ")
    assert main(["--matrix", "--policy", str(Path(ckpt.named_policy_path("shipped")).parent / "nope"), "--episodes", "1"]) == 2


def test_commands_follow_the_fixed_schedule_to_its_end_and_count_falls(command_policy):
    from dog_learning.command_eval import schedule_metrics
    from dqn_decision.command import schedule_duration_s

    result = evaluate_commands(command_policy, EvalConfig(commands="fixed", episodes=1, episode_s=1.0, baseline=False))
    trace = np.array(result["dqn"]["trace_first_episode"])
    assert len(trace) == round(schedule_duration_s(FIXED_SCHEDULE) / 0.05), "the whole 40 s schedule, not episode_s"
    per_episode = [schedule_metrics(trace, FIXED_SCHEDULE, 0.05)]
    assert json.dumps(result["dqn"]["segments"]) == json.dumps(summarize_segments(per_episode))
    assert [s["label"] for s in result["dqn"]["segments"]] == [s.label for s in FIXED_SCHEDULE]
    with pytest.raises(ckpt.CheckpointError):
        evaluate_commands(command_policy, EvalConfig(commands="straight", robot="go1", episodes=1, episode_s=0.2))
    with pytest.raises(SystemExit) as refused:
        evaluate_commands(ckpt.load_policy(ckpt.named_policy_path("shipped")), EvalConfig(commands="fixed"))
    assert str(refused.value) == ("dog-eval: --commands needs a command-following policy (task command); this one walks "
                                  "forward only")
    pushed = EvalConfig(commands="straight", episodes=3, episode_s=2.0, baseline=False, push=True, push_force_n=1500.0,
                        push_interval_s=0.3)
    falls = evaluate_commands(command_policy, pushed)["dqn"]["falls"]
    env_config = ckpt.env_config_for(command_policy.contract, "", episode_s=2.0, push_force_n=1500.0,
                                     push_duration_s=pushed.push_duration_s, push_interval_s=0.3)
    limits = env_config.command_limits
    schedule = (Segment(f"straight {limits.max_forward_mps:.1f}", 2.0, VelocityCommand(limits.max_forward_mps, 0.0)),)
    fell = [bool(_drive(lambda env: command_policy, env_config, eval_seed(0, i), schedule)[-1]["fell"]) for i in range(3)]
    assert falls == sum(fell) and falls >= 1, "1500 N pushes every 0.3 s"


def test_the_forward_table_shows_a_dash_without_the_trot(capsys):
    assert main(["--policy", "shipped", "--episodes", "1", "--episode-s", "0.3", "--no-baseline"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert all(line.split()[-1] == "-" for line in lines[2:]) and len(lines) == 2 + 20


def test_each_episodes_return_falls_and_toe_clearance_are_its_own():
    from dog_learning.evaluate import run_episodes, summarize
    from dog_learning.metrics import gait_metrics

    pushed = dataclasses.replace(EnvConfig.for_robot("go1", episode_s=1.5), push_force_n=900.0, push_interval_s=0.3)
    rows = run_episodes(OpenLoopTrot, pushed, 2, 3, keep_recordings=True)
    for i, row in enumerate(rows):
        env = BionicDogEnv(pushed)
        policy = OpenLoopTrot(env)
        obs, _ = env.reset(seed=eval_seed(3, i))
        total = 0.0
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            total += reward
            if terminated or truncated:
                break
        radius = env.physics.geometry.foot_radius_m
        env.close()
        assert row["return"] == pytest.approx(total, abs=1e-12) and row["fell"] == bool(info["fell"])
        expected = gait_metrics(row["recording"], info["fell"], foot_radius_m=radius).as_dict()
        assert row["foot_clearance_m"] == expected["foot_clearance_m"], "measured from go1's own foot radius"
    assert any(r["fell"] for r in rows), "900 N pushes every 0.3 s topple go1"
    assert "recording" not in run_episodes(OpenLoopTrot, EnvConfig(episode_s=0.2), 1, 0)[0]
    s = summarize([dict(r, height_mean_m=h) for r, h in zip(rows, (0.25, 0.31))])
    assert (s["height_mean_min_m"], s["height_mean_max_m"]) == (0.25, 0.31) and "fell" not in s
    assert s["falls"] == sum(r["fell"] for r in rows) and s["height_mean_m"] == pytest.approx(0.28)


def test_a_matrix_cell_counts_its_falls_and_takes_uphill_speed_on_slopes_only():
    from dog_learning.evaluate import run_episodes, summarize

    pushed = dataclasses.replace(EnvConfig.for_robot("go1", episode_s=1.5), push_force_n=900.0, push_interval_s=0.3)
    cell = run_cell(OpenLoopTrot, pushed, 2, lambda i: eval_seed(3, i))
    s = summarize(run_episodes(OpenLoopTrot, pushed, 2, 3))
    assert cell["falls"] == s["falls"] >= 1
    for key in ("forward_speed_mps", "slip_ratio", "roll_p95_rad", "distance_m"):
        assert cell[key] == pytest.approx(s[key], abs=1e-12), key
    bumps = run_cell(OpenLoopTrot, EnvConfig(episode_s=3.0, terrain="bumps", terrain_difficulty=2.0), 1, lambda i: 5)
    assert math.isnan(bumps["uphill_speed_mps"]), "uphill speed is a slope's figure"
