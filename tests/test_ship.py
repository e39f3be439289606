"""dog_learning.ship: the snapshot of a run that is shipped, by the rule in docs/results.md, on validation episodes only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from dog_learning import checkpoint as ckpt
from dqn_decision import policy as policy_files
from dog_learning import ship
from dog_learning.agent import DQNAgent, DQNConfig
from dog_learning.env import EnvConfig

TROT_SPEED = 0.9

# Per snapshot episode: flat falls, pushed falls, flat speed, worst flat |roll| p95, worst flat |pitch| p95,
# mean pushed |roll| p95.
SNAPSHOTS = {
    10: (1, 0, 1.0, 0.02, 0.01, 0.010),     # falls on flat ground
    20: (0, 0, TROT_SPEED, 0.05, 0.05, 0.030),  # qualifies: speed = trot and angles = 0.05 are allowed
    30: (0, 0, 1.1, 0.03, 0.01, 0.030),     # qualifies, same pushed roll as 20: the later one wins the tie
    40: (0, 0, 0.89, 0.02, 0.01, 0.020),    # slower than the trot
    50: (0, 0, 1.2, 0.051, 0.01, 0.015),    # flat roll above 0.05
    60: (0, 0, 1.2, 0.02, 0.06, 0.015),     # flat pitch above 0.05
    70: (0, 1, 1.2, 0.02, 0.01, 0.005),     # falls when pushed
}


def _run_folder(tmp_path, episodes=SNAPSHOTS):
    run = tmp_path / "run"
    contract = ckpt.policy_contract(EnvConfig(observation="paper"))
    agent = DQNAgent(24, 12, DQNConfig(observation="paper", hidden_sizes=(4,)), seed=0)
    for ep in episodes:
        ckpt.save_policy(agent, run / "policies" / f"policy_ep{ep:06d}.safetensors", contract, {"episodes": ep})
    ckpt.save_policy(agent, run / ckpt.POLICY_FILE, contract, {"episodes": max(episodes)})
    return run


@pytest.fixture
def fake_evaluate(monkeypatch):
    """ship's evaluate() replaced by the table above; records the configurations it was called with."""
    calls = []

    def evaluate(policy, config):
        calls.append(config)
        flat_falls, push_falls, speed, roll, pitch, push_roll = SNAPSHOTS[policy.meta["extra"]["episodes"]]
        dqn = {"falls": push_falls if config.push else flat_falls, "forward_speed_mps": speed,
               "roll_p95_rad_worst": roll, "pitch_p95_rad_worst": pitch, "roll_p95_rad": push_roll}
        trot = {"falls": 3 if config.push else 0, "forward_speed_mps": TROT_SPEED}
        return {"dqn": dqn, "trot": trot if config.baseline else None}

    monkeypatch.setattr(ship, "evaluate", evaluate)
    return calls


def test_ships_the_qualifying_snapshot_with_the_lowest_pushed_roll(tmp_path, fake_evaluate, capsys):
    run = _run_folder(tmp_path)
    dest = tmp_path / "pkg" / "policy.safetensors"
    assert ship.main([str(run), "--dest", str(dest), "--seed", "1", "--episodes", "2", "--episode-s", "3.0"]) == 0
    table = json.loads((dest.parent / "policy_selection.json").read_text())
    chosen = run / "policies" / "policy_ep000030.safetensors"
    assert table["chosen"]["policy"] == str(chosen)
    assert [r["qualifies"] for r in table["snapshots"]] == [False, True, True, False, False, False, False]
    assert [r["policy"] for r in table["snapshots"]] == [str(run / "policies" / f"policy_ep{e:06d}.safetensors")
                                                        for e in SNAPSHOTS], "the final policy.safetensors is not scored"
    assert table["trot"]["flat"]["forward_speed_mps"] == TROT_SPEED and table["trot"]["push"]["falls"] == 3
    # The copy is the chosen snapshot's tensors, with a sidecar that names it and the selection settings.
    assert dest.read_bytes() == chosen.read_bytes()
    meta = json.loads(ckpt.sidecar_path(dest).read_text())
    assert meta["tensors_file"] == "policy.safetensors"
    assert meta["extra"]["snapshot"] == chosen.name and meta["extra"]["run"] == str(run)
    assert meta["extra"]["selection"]["seed"] == 1 and meta["extra"]["selection"]["episodes"] == 2
    assert meta["extra"]["selection"]["episode_s"] == 3.0 and meta["extra"]["selection"]["push_force_n"] == 50.0
    assert "lowest" in meta["extra"]["selection"]["rule"]
    assert ckpt.load_policy(dest).meta["extra"]["snapshot"] == chosen.name
    # Validation episodes: the given seed, count and length; flat, then pushed at the default peak force; the
    # trot baseline only once per condition.
    assert len(fake_evaluate) == 2 * len(SNAPSHOTS)
    flat, pushed = fake_evaluate[0::2], fake_evaluate[1::2]
    assert all(c.seed == 1 and c.episodes == 2 and c.episode_s == 3.0 for c in fake_evaluate)
    assert not any(c.push for c in flat) and all(c.push and c.push_force_n == 50.0 for c in pushed)
    assert [c.baseline for c in flat] == [True] + [False] * (len(SNAPSHOTS) - 1)
    assert [c.baseline for c in pushed] == [True] + [False] * (len(SNAPSHOTS) - 1)
    out = capsys.readouterr().out
    assert f"shipped {chosen} -> {dest}" in out and out.count("qualifies") == 2


def test_nothing_is_shipped_when_no_snapshot_qualifies(tmp_path, fake_evaluate, capsys):
    run = _run_folder(tmp_path, episodes={10: None, 40: None, 70: None})
    dest = tmp_path / "pkg" / "policy.safetensors"
    assert ship.main([str(run), "--dest", str(dest)]) == 1
    assert capsys.readouterr().out.splitlines()[-1] == "no snapshot qualifies; nothing shipped"
    assert not dest.exists() and not (dest.parent / "policy_selection.json").exists()
    assert all(c.seed == 1 and c.episodes == 5 and c.episode_s == 20.0 for c in fake_evaluate), "the documented defaults"


def test_angle_limit_is_the_readmes():
    assert ship.ANGLE_LIMIT_RAD == 0.05
    assert np.isclose(ship.EvalConfig.push_force_n, 50.0)


def test_robust_ships_the_fewest_falls_on_the_randomized_rough_cells_then_the_fastest(tmp_path, monkeypatch):
    from dog_learning import matrix

    # Per snapshot episode: falls in each of the four cells, and the speed of every cell.
    results = {10: ((0, 1, 2, 3), 0.9), 20: ((0, 0, 1, 2), 0.6), 30: ((0, 1, 0, 2), 0.7), 40: ((1, 1, 1, 1), 1.0),
               50: ((0, 0, 0, 0), 0.49)}  # 50 falls least but barely walks
    seen = []

    def evaluate_matrix(policy, base, episodes, seeds, cells, baseline=True, log=None):
        seen.append(([c.label for c in cells], episodes, seeds(0), baseline))
        falls, speed = results[policy.meta["extra"]["episodes"]]
        return [{"label": c.label, "dqn": {"falls": f, "forward_speed_mps": speed}} for c, f in zip(cells, falls)]

    monkeypatch.setattr(matrix, "evaluate_matrix", evaluate_matrix)
    run = _run_folder(tmp_path, episodes=results)
    dest = tmp_path / "pkg" / "policy_robust.safetensors"
    assert ship.main([str(run), "--robust", "--dest", str(dest), "--episodes", "3"]) == 0
    table = json.loads((dest.parent / "policy_robust_selection.json").read_text())
    assert table["chosen"]["policy"] == str(run / "policies" / "policy_ep000030.safetensors"), "3 falls, faster than 20"
    assert seen[0][0] == ["flat randomized + 50 N pushes", "bumps ×1 randomized", "slope ×1 randomized",
                          "steps ×1 randomized"]
    assert all(s[1] == 3 and not s[3] for s in seen) and len(seen) == len(results)
    assert seen[0][2] == __import__("dog_learning.evaluate", fromlist=["x"]).eval_seed(1, 0), "validation seed 1"
    assert "fewest falls" in json.loads(ckpt.sidecar_path(dest).read_text())["extra"]["selection"]["rule"]
    # A lower speed floor lets the snapshot that falls least but walks slowly win; --dest may name a shipped policy.
    monkeypatch.setattr(policy_files, "default_policy_path", lambda: tmp_path / "pkg2" / ckpt.POLICY_FILE)
    assert ship.main([str(run), "--robust", "--min-speed-mps", "0.45", "--dest", "careful", "--episodes", "3"]) == 0
    careful = tmp_path / "pkg2" / "policy_careful.safetensors"
    table = json.loads(careful.with_name("policy_careful_selection.json").read_text())
    assert table["chosen"]["policy"] == str(run / "policies" / "policy_ep000050.safetensors")
    assert "Minimum mean speed: 0.45 m/s" in json.loads(ckpt.sidecar_path(careful).read_text())["extra"]["selection"]["rule"]
    for bad in ("-1", "nan"):
        with pytest.raises(SystemExit):
            ship.main([str(run), "--robust", "--min-speed-mps", bad])


def _segments(speed_errors, yaw_errors):
    """A fixed-schedule result's segments: straights with speed errors, turns with yaw-rate errors, then a stop."""
    segs = [{"command_forward_mps": 0.3 * (i + 1), "command_yaw_rate_radps": 0.0, "speed_error_mean_mps": e,
             "yaw_rate_error_mean_radps": 0.0} for i, e in enumerate(speed_errors)]
    segs += [{"command_forward_mps": 0.5, "command_yaw_rate_radps": w, "speed_error_mean_mps": 0.3,
              "yaw_rate_error_mean_radps": e} for w, e in zip((0.3, -0.3), yaw_errors)]
    return segs + [{"command_forward_mps": 0.0, "command_yaw_rate_radps": 0.0, "speed_error_mean_mps": 0.9,
                    "yaw_rate_error_mean_radps": 0.0}]


def test_command_ships_the_smallest_worst_segment_error_among_the_snapshots_that_never_fall(tmp_path, monkeypatch):
    from dog_learning import evaluate as evaluation

    # Per snapshot episode: fixed falls, random falls, straight speed errors, turn yaw-rate errors, fast straight
    # (falls, worst roll p95).
    results = {10: (0, 0, (0.01, 0.02, 0.04), (0.04, -0.03), (0, 0.01)),  # worst: 0.04 / 0.05 = 0.8 of the target
               20: (0, 0, (0.01, -0.06, 0.0), (0.01, 0.0), (0, 0.02)),    # worst: 0.06 / 0.08 = 0.75: shipped
               30: (0, 1, (0.0, 0.0, 0.0), (0.0, 0.0), (0, 0.0)),         # perfect, but falls on the random schedule
               40: (1, 0, (0.0, 0.0, 0.0), (0.0, 0.0), (0, 0.0)),         # falls on the fixed one
               50: (0, 0, (0.0, 0.0, 0.0), (0.2, 0.0), (0, 0.0)),         # does not turn as asked
               60: (0, 0, (0.0, 0.0, 0.0), (0.0, 0.0), (1, 0.0)),         # falls walking fast
               70: (0, 0, (0.0, 0.0, 0.0), (0.0, 0.0), (0, 0.045))}       # rolls 0.045 / 0.05 = 0.9 walking fast
    seen = []

    def evaluate_commands(policy, config):
        seen.append((config.commands, config.episodes, config.seed, config.baseline))
        fixed_falls, random_falls, speed, yaw, (fast_falls, roll) = results[policy.meta["extra"]["episodes"]]
        if config.commands == "straight":
            return {"dqn": {"falls": fast_falls, "segments": [{"command_forward_mps": 1.0, "command_yaw_rate_radps": 0.0,
                                                               "speed_error_mean_mps_worst": -0.01,
                                                               "roll_p95_rad_worst": roll}]}, "baseline": None}
        falls = fixed_falls if config.commands == "fixed" else random_falls
        return {"dqn": {"falls": falls, "segments": _segments(speed, yaw)}, "baseline": None}

    monkeypatch.setattr(evaluation, "evaluate_commands", evaluate_commands)
    run = _run_folder(tmp_path, episodes=results)
    dest = tmp_path / "pkg" / "policy_command.safetensors"
    assert ship.main([str(run), "--command", "--dest", str(dest), "--episodes", "3"]) == 0
    table = json.loads((dest.parent / "policy_command_selection.json").read_text())
    assert table["chosen"]["policy"] == str(run / "policies" / "policy_ep000020.safetensors")
    assert table["chosen"]["worst_error"] == pytest.approx(0.75)
    assert sorted(set(s[0] for s in seen)) == ["fixed", "random", "straight"] and all(s[1:] == (3, 1, False) for s in seen)
    assert "no falls in any" in json.loads(ckpt.sidecar_path(dest).read_text())["extra"]["selection"]["rule"]
    assert ckpt.named_policy_path("command").name == "policy_command.safetensors"
    with pytest.raises(SystemExit):
        ship.main([str(run), "--command", "--robust"])


def test_command_error_counts_drift_the_stop_and_the_fast_straight_in_units_of_their_targets():
    segs = _segments((0.0, 0.0, 0.04), (0.0, 0.0))  # worst so far: 0.04 / 0.08 = 0.5
    assert ship.command_error(segs) == pytest.approx(0.5)
    segs[1]["drift_per_10m_m_worst"] = 0.12
    assert ship.command_error(segs) == pytest.approx(1.2)
    segs[1]["drift_per_10m_m_worst"] = 0.0
    segs[-1]["time_to_stop_s_worst"] = 2.1
    assert ship.command_error(segs) == pytest.approx(1.4)
    segs[-1]["time_to_stop_s_worst"] = float("nan")  # did not reach the stop: not scored here
    fast = [{"speed_error_mean_mps_worst": -0.06, "roll_p95_rad_worst": 0.01, "pitch_p95_rad_worst": 0.07}]
    assert ship.command_error(segs, fast) == pytest.approx(1.4)
    segs[-1]["never_stopped"] = 1
    assert ship.command_error(segs) == float("inf")


def _norm(text: str) -> str:
    return " ".join(text.split())


def test_ship_help_states_each_option_and_the_rules(capsys):
    with pytest.raises(SystemExit) as done:
        ship.main(["--help"])
    assert done.value.code == 0
    out = capsys.readouterr().out
    assert out.index(ship.__doc__.split("\n")[0]) < out.index("\n    python -m dog_learning.ship runs/tuned_s0"), \
        "the docstring as written, its examples indented"
    text = _norm(out)
    assert text.endswith(_norm(
        "positional arguments: run_dir run folder written by dog-train options: -h, --help show this help message and "
        "exit --seed SEED validation seed (the reported evaluation uses seed 0) --episodes EPISODES validation episodes "
        "per snapshot and condition --episode-s EPISODE_S validation episode length (s) --push-force-n PUSH_FORCE_N "
        "peak push force (N) --dest DEST where the chosen policy is copied, a path or a shipped policy's name (default: "
        "data/'s policy, or data/'s robust policy with --robust) --min-speed-mps MIN_SPEED_MPS --robust: the least mean "
        "validation speed of a snapshot that may be shipped (default 0.5) --robust "
        + ship.ROBUST_RULE.removeprefix("--robust: ") + " --command " + ship.COMMAND_RULE.removeprefix("--command: ")
        + " Default --dest: data/'s command policy."))
    assert _norm(ship.__doc__) in text


def test_the_selection_table_and_the_log_give_each_snapshots_figures(tmp_path, fake_evaluate, capsys):
    run = _run_folder(tmp_path)
    dest = tmp_path / "a" / "b" / "policy.safetensors"
    argv = [str(run), "--dest", str(dest), "--episodes", "2", "--push-force-n", "80"]
    assert ship.main(argv) == 0
    assert ship.main(argv) == 0, "shipping again into the same folder"
    assert all(c.push_force_n == 80.0 for c in fake_evaluate if c.push)
    selection = (dest.parent / "policy_selection.json").read_text()
    table = json.loads(selection)
    assert selection == json.dumps(table, indent=1) + "\n"
    assert table["snapshots"][1] == {"policy": str(run / "policies" / "policy_ep000020.safetensors"), "qualifies": True,
                                     "flat_falls": 0, "push_falls": 0, "flat_speed_mps": TROT_SPEED,
                                     "flat_roll_p95_worst_rad": 0.05, "flat_pitch_p95_worst_rad": 0.05,
                                     "push_roll_p95_rad": 0.03}
    assert table["snapshots"][6]["push_falls"] == 1 and table["snapshots"][0]["flat_falls"] == 1
    sidecar = ckpt.sidecar_path(dest).read_text()
    meta = json.loads(sidecar)
    assert sidecar == json.dumps(meta, indent=1) + "\n"
    assert meta["extra"]["episodes"] == 30, "the snapshot's own extra is kept"
    assert meta["extra"]["selection"]["push_force_n"] == 80.0
    assert meta["extra"]["selection"]["rule"] == _norm(ship.__doc__.split("\n\n")[1])
    lines = capsys.readouterr().out.splitlines()
    assert lines[:2] == [
        f"  {'policy_ep000010.safetensors':32s} flat falls 1 speed 1.000 roll p95 worst 0.0200 | pushed falls 0 roll "
        "p95 0.0100 | -",
        f"  {'policy_ep000020.safetensors':32s} flat falls 0 speed 0.900 roll p95 worst 0.0500 | pushed falls 0 roll "
        "p95 0.0300 | qualifies"]
    assert lines[7] == "  trot: flat speed 0.900, pushed falls 3/2"


def test_each_kind_ships_to_its_data_file_by_default(tmp_path, monkeypatch, fake_evaluate):
    from dog_learning import evaluate as evaluation, matrix

    monkeypatch.setattr(policy_files, "default_policy_path", lambda: tmp_path / "pkg" / ckpt.POLICY_FILE)
    monkeypatch.setattr(matrix, "evaluate_matrix", lambda policy, base, episodes, seeds, cells, baseline=True, log=None: [
        {"label": c.label, "dqn": {"falls": 0, "forward_speed_mps": 1.0}} for c in cells])
    monkeypatch.setattr(evaluation, "evaluate_commands", lambda policy, config: {"dqn": {"falls": 0, "segments": []}})
    run = _run_folder(tmp_path, episodes={20: None, 30: None})
    assert ship.main([str(run)]) == 0 and ship.main([str(run), "--robust"]) == 0 and ship.main([str(run), "--command"]) == 0
    assert sorted(p.name for p in (tmp_path / "pkg").glob("*.safetensors")) == [
        "policy.safetensors", "policy_command.safetensors", "policy_robust.safetensors"]


def test_robust_rows_log_and_speed_floor(tmp_path, monkeypatch, capsys):
    from dog_learning import matrix

    results = {10: ((0, 1, 2, 3), 0.9), 20: ((0, 0, 0, 0), 0.49)}
    seen = []

    def evaluate_matrix(policy, base, episodes, seeds, cells, baseline=True, log=None):
        seen.append((base, cells, baseline))
        falls, speed = results[policy.meta["extra"]["episodes"]]
        return [{"label": c.label, "dqn": {"falls": f, "forward_speed_mps": speed}} for c, f in zip(cells, falls)]

    monkeypatch.setattr(matrix, "evaluate_matrix", evaluate_matrix)
    run = _run_folder(tmp_path, episodes=results)
    dest = tmp_path / "pkg" / "r.safetensors"
    assert ship.main([str(run), "--robust", "--dest", str(dest), "--episode-s", "3", "--min-speed-mps", "0.49"]) == 0
    table = json.loads(dest.with_name("r_selection.json").read_text())
    assert table["chosen"] == {"policy": str(run / "policies" / "policy_ep000020.safetensors"),
                               "falls": {"flat randomized + 50 N pushes": 0, "bumps ×1 randomized": 0,
                                         "slope ×1 randomized": 0, "steps ×1 randomized": 0},
                               "total_falls": 0, "mean_speed_mps": 0.49}, "exactly the floor's speed walks"
    assert table["snapshots"][0]["total_falls"] == 6
    base, cells, baseline = seen[0]
    assert base.episode_s == 3.0 and base.observation == "paper" and baseline is False
    assert [(c.terrain, c.difficulty, c.randomized, c.push_force_n) for c in cells] == [
        ("flat", 1.0, True, 50.0), ("bumps", 1.0, True, 0.0), ("slope", 1.0, True, 0.0), ("steps", 1.0, True, 0.0)]
    lines = capsys.readouterr().out.splitlines()
    assert lines[:2] == [f"  {'policy_ep000010.safetensors':32s} falls [0, 1, 2, 3] (total 6), mean speed 0.900",
                         f"  {'policy_ep000020.safetensors':32s} falls [0, 0, 0, 0] (total 0), mean speed 0.490"]
    assert ship.main([str(run), "--robust", "--dest", str(dest), "--min-speed-mps", "0"]) == 0, "no floor"
    assert ship.main([str(run), "--robust", "--dest", str(tmp_path / "no.safetensors"), "--min-speed-mps", "1.5"]) == 1
    assert capsys.readouterr().out.splitlines()[-1] == "no snapshot walks at 1.5 m/s or more; nothing shipped"
    assert not (tmp_path / "no.safetensors").exists()
    with pytest.raises(SystemExit):
        ship.main([str(run), "--robust", "--min-speed-mps", "-1"])
    assert "--min-speed-mps must be a finite number >= 0, got -1.0" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        ship.main([str(run), "--robust", "--command"])
    assert capsys.readouterr().err.splitlines()[-1].endswith(": error: --robust and --command exclude each other")


def test_command_rows_log_and_refusal(tmp_path, monkeypatch, capsys):
    from dog_learning import evaluate as evaluation

    results = {20: (0, 0, 0), 30: (0, 1, 0), 40: (1, 0, 0), 50: (0, 0, 1)}
    seen = []

    def evaluate_commands(policy, config):
        seen.append(config)
        falls = results[policy.meta["extra"]["episodes"]][("fixed", "random", "straight").index(config.commands)]
        segments = _segments((0.01, -0.06, 0.0), (0.01, 0.0)) if config.commands != "straight" else []
        return {"dqn": {"falls": falls, "segments": segments}, "baseline": None}

    monkeypatch.setattr(evaluation, "evaluate_commands", evaluate_commands)
    run = _run_folder(tmp_path, episodes=results)
    dest = tmp_path / "pkg" / "c.safetensors"
    assert ship.main([str(run), "--command", "--dest", str(dest), "--episode-s", "4"]) == 0
    assert all(c.episode_s == 4.0 and c.baseline is False and c.seed == 1 and c.episodes == 5 for c in seen)
    rows = json.loads(dest.with_name("c_selection.json").read_text())["snapshots"]
    assert rows[0] == {"policy": str(run / "policies" / "policy_ep000020.safetensors"), "qualifies": True,
                       "fixed_falls": 0, "random_falls": 0, "straight_falls": 0, "worst_error": pytest.approx(0.75)}
    assert [(r["fixed_falls"], r["random_falls"], r["straight_falls"], r["qualifies"]) for r in rows[1:]] == [
        (0, 1, 0, False), (1, 0, 0, False), (0, 0, 1, False)]
    assert all(r["worst_error"] == float("inf") for r in rows[1:]), "a snapshot that falls has no finite error"
    lines = capsys.readouterr().out.splitlines()
    assert lines[0] == f"  {'policy_ep000020.safetensors':32s} falls fixed 0 random 0 straight 0; worst error 0.75 of the target"
    assert lines[1] == f"  {'policy_ep000030.safetensors':32s} falls fixed 0 random 1 straight 0; worst error inf of the target"
    assert lines[3] == f"  {'policy_ep000050.safetensors':32s} falls fixed 0 random 0 straight 1; worst error inf of the target"
    falling = _run_folder(tmp_path / "f", episodes={30: None, 40: None})
    assert ship.main([str(falling), "--command", "--dest", str(tmp_path / "f.safetensors")]) == 1
    assert capsys.readouterr().out.splitlines()[-1] == "no snapshot qualifies; nothing shipped"


def test_every_fast_straight_counts_each_of_its_errors():
    segs = _segments((0.0, 0.0, 0.0), (0.0, 0.0))
    calm = {"speed_error_mean_mps_worst": 0.0, "roll_p95_rad_worst": 0.0, "pitch_p95_rad_worst": 0.0}
    assert ship.command_error(segs, [calm, dict(calm, speed_error_mean_mps_worst=-0.06)]) == pytest.approx(1.2)
    assert ship.command_error(segs, [calm, dict(calm, roll_p95_rad_worst=0.07)]) == pytest.approx(1.4)
    assert ship.command_error(segs, [{"speed_error_mean_mps_worst": 0.04}]) == pytest.approx(0.8)
    assert ship.command_error(segs, [{"pitch_p95_rad_worst": 0.06}]) == pytest.approx(1.2)


def test_a_stop_is_scored_and_the_segments_after_it_too():
    stop = {"command_forward_mps": 0.0, "command_yaw_rate_radps": 0.0, "speed_error_mean_mps": 0.0,
            "yaw_rate_error_mean_radps": 0.0, "time_to_stop_s_worst": 0.3}
    late = {"command_forward_mps": 0.6, "command_yaw_rate_radps": 0.0, "speed_error_mean_mps": -0.12,
            "yaw_rate_error_mean_radps": 0.0}
    assert ship.command_error([stop, late]) == pytest.approx(1.5), "the straight after the stop: 0.12 / 0.08"
    assert ship.command_error([stop]) == pytest.approx(0.2)
