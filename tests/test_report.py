"""dog-report figures and summary on a tiny run; dog-video writes an animated GIF."""

import math
from pathlib import Path

import numpy as np
import pytest
import torch

from dog_learning.agent import preset
from dog_learning.report import ReportConfig, plateau_episode, report, settle_episode
from dog_learning.train import TrainConfig, train

torch.set_num_threads(1)  # one thread is fastest for this small network, and the machine is shared

FIGURES = ("loss.png", "reward.png", "displacement.png", "height.png", "foot_trajectory.png", "attitude.png")


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    train(TrainConfig(out=str(out), episode_s=0.5, checkpoint_every=3, progress=False, tensorboard=False),
          preset("tuned", episodes=3, learning_starts=5, hidden_sizes=(16,)), log=lambda *a: None)
    return out


def test_report_writes_the_papers_figures_and_summary(tiny_run):
    out = report(tiny_run, ReportConfig(episode_s=1.0))
    for name in FIGURES:
        data = (out / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000, name
    text = (out / "summary.md").read_text()
    for words in ("loss settles", "reward plateaus", "torso height", "stride", "clearance", "roll", "pitch", "~0.7", "~80"):
        assert words in text


def _refuse_non_json(name: str):
    raise ValueError(f"summary.json holds {name}, which is not JSON")


def _table(summary_md: str) -> dict[str, list[str]]:
    """The rows of the summary's table: quantity → [this run, paper, comparison]."""
    rows = {}
    for line in summary_md.splitlines():
        if not line.startswith("| "):
            continue
        cells = line.strip()[1:-1].split("|")  # a quantity may hold '|' itself (|roll|): the last 3 cells are values
        rows["|".join(cells[:-3]).strip()] = [c.strip() for c in cells[-3:]]
    return rows


def test_report_numbers_are_those_of_the_run(tiny_run, tmp_path):
    """The summary's numbers come from the run's metrics and from a greedy episode of the given policy."""
    import json
    import shutil

    from dog_learning import checkpoint as ckpt
    from dog_learning.evaluate import run_episodes, summarize
    from dqn_decision.policies import OpenLoopTrot
    from dog_learning.train import METRIC_FIELDS, read_metrics

    run = tmp_path / "run"
    shutil.copytree(tiny_run, run)
    # 150 episodes with a known shape: the loss falls until episode 50 and stays flat, the return rises until
    # episode 100 and stays flat, and 7 of the last 50 episodes end in a fall.
    n = 150
    loss = np.r_[np.linspace(10.0, 1.0, 50), np.ones(100)]
    ret = np.r_[np.linspace(0.0, 100.0, 100), np.full(50, 100.0)]
    fell = np.zeros(n)
    fell[[101, 110, 120, 130, 140, 145, 149]] = 1
    lines = [",".join(METRIC_FIELDS)]
    for i in range(n):
        row = {"episode": i + 1, "return": ret[i], "r_forward": 1.0, "r_roll": 2.0, "r_pitch": 3.0, "r_step": -1.0,
               "mean_loss": loss[i], "epsilon": 0.5, "steps": 20, "fell": fell[i], "distance_m": 0.5}
        lines.append(",".join(repr(float(row[k])) for k in METRIC_FIELDS))
    (run / "metrics.csv").write_text("\n".join(lines) + "\n")
    out = report(run, ReportConfig(episode_s=1.0, window=5, out=str(tmp_path / "rep")))
    rows = _table((out / "summary.md").read_text())
    metrics = read_metrics(run / "metrics.csv")
    settle, plateau = settle_episode(metrics["mean_loss"], 5), plateau_episode(metrics["return"], 5)
    assert 45 <= settle <= 55 and 85 <= plateau <= 100
    assert rows["loss settles (episode)"][0] == str(settle)
    assert rows["total reward plateaus (episode)"][0] == str(plateau)
    assert rows["training falls, last 50 episodes"][0] == "7/50"
    assert rows["loss settles (episode)"][2] == "close"  # within ±40 of the paper's ~80
    assert rows["total reward plateaus (episode)"][2] == "close"
    summary = json.loads((out / "summary.json").read_text(), parse_constant=_refuse_non_json)
    assert summary["loss_settle_episode"] == settle and summary["reward_plateau_episode"] == plateau

    # The gait rows: one greedy 1 s episode of the run's policy (seed 0), the trot beside it.
    policy = ckpt.load_policy(run / ckpt.POLICY_FILE)
    env_cfg = ckpt.env_config_for(policy.contract, episode_s=1.0)
    dqn = summarize([{k: v for k, v in r.items() if k != "recording"}
                     for r in run_episodes(lambda env: policy, env_cfg, 1, 0, keep_recordings=True)])
    trot = summarize([{k: v for k, v in r.items() if k != "recording"}
                      for r in run_episodes(OpenLoopTrot, env_cfg, 1, 0, keep_recordings=True)])
    assert rows["torso height (m)"][0] == f"{dqn['height_mean_m']:.3f}"
    assert rows["stride, lift-off to touchdown (m)"][0] == f"{dqn['stride_length_m']:.3f}"
    assert rows["foot clearance (m)"][0] == f"{dqn['foot_clearance_m']:.3f}"
    assert rows["|roll| p95 / max (rad)"][0] == f"{dqn['roll_p95_rad']:.3f} / {dqn['roll_max_rad']:.3f}"
    assert rows["|pitch| p95 / max (rad)"][0] == f"{dqn['pitch_p95_rad']:.3f} / {dqn['pitch_max_rad']:.3f}"
    assert rows["forward speed (m/s)"] == [f"{dqn['forward_speed_mps']:.3f}", "not reported", f"trot {trot['forward_speed_mps']:.3f}"]
    assert rows["falls in the drawn episode"][0] == str(dqn["falls"])
    assert summary["dqn"]["height_mean_m"] == pytest.approx(dqn["height_mean_m"], abs=1e-12)
    assert summary["trot"]["forward_speed_mps"] == pytest.approx(trot["forward_speed_mps"], abs=1e-12)
    lo, hi = summary["foot_x_range_m"]
    assert rows["foot x range rel. hip, p5..p95 (m)"][0] == f"{lo:+.3f} .. {hi:+.3f}" and lo < hi


def test_settle_and_plateau_detection():
    loss = np.concatenate([np.linspace(10, 1, 50), np.ones(100)])
    assert 40 <= settle_episode(loss, window=5) <= 55
    reward = np.concatenate([np.linspace(0, 100, 100), np.full(100, 100.0)])
    assert 85 <= plateau_episode(reward, window=5) <= 100
    assert plateau_episode(np.linspace(10, 0, 100), window=5) is None


def test_video_gif(tmp_path):
    pytest.importorskip("PIL")
    from dog_learning.video import VideoConfig, render_frames, write_video

    try:
        frames, fps = render_frames(VideoConfig(policy="trot", seconds=0.3, width=64, height=48, every=1))
    except RuntimeError as exc:  # no offscreen GL on this machine (mujoco.FatalError is a RuntimeError)
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert len(frames) == 6 and frames[0].shape == (48, 64, 3) and fps == 20
    write_video(frames, fps, tmp_path / "g.gif")
    assert (tmp_path / "g.gif").read_bytes()[:6] == b"GIF89a"


def test_the_command_figure_shows_commanded_and_achieved_speed_and_yaw_rate(tmp_path, monkeypatch):
    import matplotlib.pyplot as plt

    from dog_learning import report as report_module

    drawn = {}
    real_save = report_module.save_figure

    def save(plt_, path, fig):
        drawn.update(path=path, fig=fig, size=tuple(fig.get_size_inches()), axes=[
            {"lines": [(line.get_xdata().tolist(), line.get_ydata().tolist(), line.get_linestyle(), line.get_color(),
                        line.get_linewidth(), line.get_alpha(), line.get_label()) for line in ax.get_lines()],
             "ylabel": ax.get_ylabel(), "xlabel": ax.get_xlabel(), "title": ax.get_title(),
             "grid_alpha": [g.get_alpha() for g in ax.xaxis.get_gridlines() if g.get_visible()][:1],
             "legend": None if ax.get_legend() is None else (ax.get_legend()._loc,
                                                            [t.get_text() for t in ax.get_legend().get_texts()])}
            for ax in fig.axes], shared=fig.axes[0].get_shared_x_axes().joined(fig.axes[0], fig.axes[1]))
        real_save(plt_, path, fig)

    monkeypatch.setattr(report_module, "save_figure", save)
    rng = np.random.default_rng(0)
    dqn, mapped = rng.normal(size=(6, 10)), rng.normal(size=(4, 10))
    dqn[:, 0], mapped[:, 0] = np.arange(1, 7) * 0.05, np.arange(1, 5) * 0.05 + 0.01
    path = report_module.command_figure(dqn, mapped, tmp_path)
    assert path == drawn["path"] == tmp_path / "command_tracking.png" and path.read_bytes()[:4] == b"\x89PNG"
    assert drawn["size"] == (10.0, 6.0) and len(drawn["axes"]) == 2 and drawn["shared"]
    assert not plt.fignum_exists(drawn["fig"].number), "closed once written"
    t, tm = dqn[:, 0].tolist(), mapped[:, 0].tolist()
    for ax, cmd, got, unit in zip(drawn["axes"], (1, 2), (3, 4), ("forward speed (m/s)", "yaw rate (rad/s)")):
        assert ax["lines"] == [(t, dqn[:, cmd].tolist(), "--", "k", 1.5, None, "commanded"),
                               (t, dqn[:, got].tolist(), "-", ax["lines"][1][3], 1.0, None, "DQN"),
                               (tm, mapped[:, got].tolist(), "-", ax["lines"][2][3], 1.0, 0.7, "command map (action 4)")]
        assert ax["ylabel"] == unit and ax["grid_alpha"] == [0.3]
    top, bottom = drawn["axes"]
    assert top["title"] == "Command following on the fixed schedule (per decision period)" and bottom["title"] == ""
    assert (top["xlabel"], bottom["xlabel"]) == ("", "time (s)")
    assert top["legend"] == (1, ["commanded", "DQN", "command map (action 4)"]) and bottom["legend"] is None, \
        "one legend, upper right (matplotlib's location code 1)"


def test_dog_video_from_the_command_line(tmp_path, capsys):
    pytest.importorskip("PIL")
    from dog_learning import video

    out = tmp_path / "walk.gif"
    try:
        code = video.main(["--policy", "trot", "--seconds", "0.2", "--width", "32", "--height", "24", "--every", "2",
                           "--out", str(out)])
    except RuntimeError as exc:  # no offscreen GL on this machine (mujoco.FatalError is a RuntimeError)
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert code == 0 and out.read_bytes()[:6] == b"GIF89a"
    assert capsys.readouterr().out == f"2 frames at 10 fps -> {out}\n"
    assert video.main(["--policy", str(tmp_path / "absent.safetensors"), "--out", str(tmp_path / "x.gif")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("dog-video: ") and "absent.safetensors" in err and not (tmp_path / "x.gif").exists()
    with pytest.raises(SystemExit):
        video.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert text.startswith("usage: dog-video [-h] [--policy POLICY]")
    assert " ".join(video.__doc__.split()) + " options:" in text


def _trailing_mean(values, window):
    out = []
    for i in range(len(values)):
        chunk = [v for v in values[max(0, i - window + 1): i + 1] if math.isfinite(v)]
        out.append(sum(chunk) / len(chunk) if chunk else math.nan)
    return out


def _same(a, b):
    return len(a) == len(b) and all((math.isnan(x) and math.isnan(y)) or x == pytest.approx(y, abs=1e-12) for x, y in zip(a, b))


def test_the_learning_figures_show_each_curve_and_its_rolling_mean(tmp_path, monkeypatch):
    from dog_learning import report as report_module
    from figure_spec import capture_figures

    drawn = capture_figures(monkeypatch, report_module)
    rng = np.random.default_rng(1)
    n = 12
    metrics = {"episode": np.arange(n, dtype=float), "mean_loss": np.r_[math.nan, rng.uniform(0.1, 1.0, n - 1)]}
    for key in ("return", "r_forward", "r_roll", "r_pitch", "r_step"):
        metrics[key] = rng.normal(size=n)
    paths = report_module.learning_figures(metrics, tmp_path, window=3)
    assert [p.name for p in paths] == ["loss.png", "reward.png"] and all(p.exists() for p in paths)
    ep = metrics["episode"].tolist()
    loss = drawn["loss.png"]
    assert loss["size"] == (7.0, 3.5) and loss["closed"] and len(loss["axes"]) == 1
    (ax,) = loss["axes"]
    raw, smooth = ax["lines"]
    assert raw["x"] == ep and _same(raw["y"], metrics["mean_loss"].tolist()) and (raw["lw"], raw["alpha"]) == (0.6, 0.5)
    assert smooth["x"] == ep and _same(smooth["y"], _trailing_mean(metrics["mean_loss"].tolist(), 3))
    assert (smooth["lw"], smooth["alpha"]) == (1.8, None)
    assert (raw["label"], smooth["label"]) == ("mean loss per episode", "rolling mean (3)")
    assert (ax["xlabel"], ax["ylabel"], ax["title"], ax["yscale"]) == ("episode", "TD loss", "Loss per episode", "log")
    assert ax["legend"]["texts"] == ["mean loss per episode", "rolling mean (3)"]
    reward = drawn["reward.png"]
    assert reward["size"] == (7.0, 9.0) and reward["sharex"] and reward["closed"]
    labels = ["total reward", "r_forward (sum)", "r_roll (sum)", "r_pitch (sum)", "r_step (sum)"]
    for ax, key, label in zip(reward["axes"], ("return", "r_forward", "r_roll", "r_pitch", "r_step"), labels, strict=True):
        raw, smooth = ax["lines"]
        assert raw["y"] == metrics[key].tolist() and (raw["lw"], raw["alpha"]) == (0.6, 0.5) and raw["x"] == ep
        assert _same(smooth["y"], _trailing_mean(metrics[key].tolist(), 3)) and smooth["lw"] == 1.8
        assert ax["ylabel"] == label and ax["ylabel_size"] == 8 and ax["legend"] is None
    assert reward["axes"][0]["title"] == "Reward per episode (total and each term, unweighted sums)"
    assert [a["title"] for a in reward["axes"][1:]] == [""] * 4
    assert [a["xlabel"] for a in reward["axes"]] == [""] * 4 + ["episode"]


def _recording(n, speed, seed):
    rng = np.random.default_rng(seed)
    t = np.arange(n) * 0.002
    torso = np.c_[0.3 + speed * t, rng.normal(size=n) * 0.01, 0.69 + 0.01 * np.sin(t)]
    rpy = rng.normal(size=(n, 3)) * 0.02
    hips = np.zeros((n, 4, 3))
    hips[:, :, 0], hips[:, :, 2] = torso[:, :1], 0.69
    feet = hips + rng.normal(size=(n, 4, 3)) * 0.05
    feet[:, :, 2] = 0.02 + np.abs(rng.normal(size=(n, 4))) * 0.03
    return {"time_s": t, "torso_m": torso, "rpy_rad": rpy, "hips_m": hips, "feet_m": feet}


def test_the_gait_figures_show_the_policy_beside_the_trot(tmp_path, monkeypatch):
    from dog_common.robots import BIONIC_DOG
    from dog_learning import report as report_module
    from dog_learning.figures import LEG, foot_relative
    from figure_spec import capture_figures

    drawn = capture_figures(monkeypatch, report_module)
    dqn, trot = _recording(50, 0.8, 1), _recording(40, 0.5, 2)
    paths = report_module.gait_figures(dqn, trot, tmp_path)
    assert [p.name for p in paths] == ["displacement.png", "height.png", "foot_trajectory.png", "attitude.png"]
    for name in ("displacement.png", "height.png", "foot_trajectory.png", "attitude.png"):
        assert drawn[name]["size"] == (7.0, 3.5) and drawn[name]["closed"] and len(drawn[name]["axes"]) == 1
    t, tt = dqn["time_s"].tolist(), trot["time_s"].tolist()
    (disp,) = drawn["displacement.png"]["axes"]
    a, b = disp["lines"]
    assert (a["x"], a["y"], a["style"], a["label"]) == (t, (dqn["torso_m"][:, 0] - 0.3).tolist(), "-", "DQN (greedy)")
    assert (b["x"], b["style"], b["lw"], b["label"]) == (tt, "--", 1.0, "open-loop trot")
    assert b["y"] == pytest.approx((trot["torso_m"][:, 0] - 0.3).tolist(), abs=1e-15)
    assert (disp["xlabel"], disp["ylabel"], disp["title"]) == ("time (s)", "x (m)", "Forward displacement")
    assert disp["legend"]["texts"] == ["DQN (greedy)", "open-loop trot"]
    (height,) = drawn["height.png"]["axes"]
    a, b, home = height["lines"]
    assert a["y"] == dqn["torso_m"][:, 2].tolist() and b["y"] == trot["torso_m"][:, 2].tolist() and b["style"] == "--"
    assert home["y"] == [BIONIC_DOG.geometry.home_torso_height_m] * 2 and (home["color"], home["lw"], home["style"]) == (
        "k", 0.6, ":") and home["label"] == "home height"
    assert (height["xlabel"], height["ylabel"], height["title"]) == ("time (s)", "z (m)", "Torso height")
    assert height["legend"]["texts"] == ["DQN (greedy)", "open-loop trot", "home height"]
    (foot,) = drawn["foot_trajectory.png"]["axes"]
    for line, rec, label, style in zip(foot["lines"], (dqn, trot), ("DQN (greedy)", "open-loop trot"), ("-", "--"),
                                       strict=True):
        x, z = foot_relative(rec, LEG)
        assert (line["x"], line["y"], line["style"], line["lw"], line["label"]) == (x.tolist(), z.tolist(), style, 0.8, label)
    assert (foot["xlabel"], foot["ylabel"]) == ("toe x relative to hip (m)", "toe height (m)")
    assert foot["title"] == f"Foot trajectory ({BIONIC_DOG.leg_names[LEG]} leg, x–z)" and foot["legend"] is not None
    (att,) = drawn["attitude.png"]["axes"]
    expected = [(t, dqn["rpy_rad"][:, 0], "-", "roll (DQN)"), (t, dqn["rpy_rad"][:, 1], "-", "pitch (DQN)"),
                (tt, trot["rpy_rad"][:, 0], "--", "roll (trot)"), (tt, trot["rpy_rad"][:, 1], "--", "pitch (trot)")]
    for line, (x, y, style, label) in zip(att["lines"], expected, strict=True):
        assert (line["x"], line["y"], line["style"], line["label"]) == (x, y.tolist(), style, label)
    assert [line["lw"] for line in att["lines"][2:]] == [0.8, 0.8]
    assert (att["xlabel"], att["ylabel"], att["title"]) == ("time (s)", "angle (rad)", "Roll and pitch")
    assert (att["legend"]["ncol"], att["legend"]["fontsize"]) == (2, 8)


def test_the_summary_compares_each_figure_with_the_papers():
    from dog_learning.report import summary_markdown

    n = 200
    metrics = {"episode": np.arange(n), "mean_loss": np.where(np.arange(n) < 120, 10.0, 1.0),
               "return": np.where(np.arange(n) < 150, 0.0, 10.0), "fell": (np.arange(n) % 20 == 0).astype(float)}
    gait = {"height_mean_m": 0.72, "stride_length_m": 0.36, "foot_clearance_m": 0.05, "roll_p95_rad": 0.05,
            "roll_max_rad": 0.09, "pitch_p95_rad": 0.0501, "pitch_max_rad": 0.1, "forward_speed_mps": 0.8123, "falls": 0}
    text = summary_markdown(Path("runs/x"), metrics, gait, {"forward_speed_mps": 0.6}, (-0.12, 0.2), 1, "policy.safetensors")
    assert text == "\n".join([
        "# Run report: `runs/x`", "",
        "200 episodes. Gait figures: one greedy episode of `policy.safetensors` beside the open-loop trot (same seed).",
        "Loss 'settles' = first episode after which the 1-episode rolling mean stays within ±25 % of its last value;",
        "reward 'plateau' = first episode where the rolling mean covers 90 % of its rise to the last-50-episode mean.", "",
        "| quantity | this run | paper | comparison |", "|---|---|---|---|",
        "| loss settles (episode) | 120 | ~80 | close |",
        "| total reward plateaus (episode) | 150 | ~100 | close |",
        "| torso height (m) | 0.720 | ~0.7 | close |",
        "| stride, lift-off to touchdown (m) | 0.360 | ~0.3 | **differs** (higher) |",
        "| foot x range rel. hip, p5..p95 (m) | -0.120 .. +0.200 | −0.15 .. +0.15 | close |",
        "| foot clearance (m) | 0.050 | ~0.05 | close |",
        "| |roll| p95 / max (rad) | 0.050 / 0.090 | small band | small (p95 ≤ 0.05) |",
        "| |pitch| p95 / max (rad) | 0.050 / 0.100 | small band | **differs**: p95 > 0.05 rad |",
        "| forward speed (m/s) | 0.812 | not reported | trot 0.600 |",
        "| falls in the drawn episode | 0 | none implied |  |",
        "| training falls, last 50 episodes | 2/50 | not reported | with exploration ε |",
        "",
        "Height relative to home (0.70 m): +2.9 %.", "",
        "Figures: loss.png, reward.png, displacement.png, height.png, foot_trajectory.png, attitude.png."]) + "\n"
    late = dict(metrics, mean_loss=np.where(np.arange(n) < 121, 10.0, 1.0), **{"return": np.full(n, 3.0)})
    rows = summary_markdown(Path("r"), late, dict(gait, stride_length_m=0.24, height_mean_m=math.nan), {"forward_speed_mps": 0.6},
                            (0.0, 0.1), 1).splitlines()
    assert rows[8] == "| loss settles (episode) | 121 | ~80 | **differs** (higher) |"
    assert rows[9] == "| total reward plateaus (episode) | n/a | ~100 | **differs**: not reached in this run |"
    assert rows[10] == "| torso height (m) | n/a | ~0.7 | **differs**: not reached in this run |"
    assert rows[11] == "| stride, lift-off to touchdown (m) | 0.240 | ~0.3 | **differs** (lower) |"
    assert rows[12] == "| foot x range rel. hip, p5..p95 (m) | +0.000 .. +0.100 | −0.15 .. +0.15 | **differs** (lower) |"
    assert "of `` beside" in rows[2], "no policy named"


def test_settle_and_plateau_episodes_at_their_edges():
    from dog_learning.report import plateau_episode, settle_episode

    assert settle_episode(np.array([10.0, 10.0, 2.0, 2.5, 2.0]), 1) == 2, "|2.5 − 2| is exactly 25 % of 2: settled"
    assert settle_episode(np.array([1.0, 1.0, 1.0, 1.0, 3.0]), 1) == 4, "the last value is the reference"
    assert settle_episode(np.array([1.0, 1.0, 1.0]), 1) == 0, "settled from the start"
    assert settle_episode(np.array([1.0, 1.3, 1.0]), 1) == 2, "30 % away is not settled at the default 25 %"
    assert settle_episode(np.array([math.nan, math.nan]), 1) is None
    assert plateau_episode(np.array([0.0, 0.0, 9.0] + [10.0] * 50), 1) == 2, "reaching exactly 90 % of the rise"
    assert plateau_episode(np.array([2.0, 2.0, 11.0] + [12.0] * 50), 1) == 2, "90 % of the rise from a start of 2"
    assert plateau_episode(np.array([0.0] * 49 + [-1000.0] + [10.0] * 50), 1) == 50, "the final mean is the last 50's"
    assert plateau_episode(np.array([0.0, 0.0, 0.0, 0.0, 0.0, 10.0]), 5) is None, "a window as long as the run"


def test_the_summary_says_how_far_from_the_paper():
    from dog_learning.report import summary_markdown

    n = 200
    metrics = {"episode": np.arange(n), "mean_loss": np.where(np.arange(n) < 120, 10.0, 1.0),
               "return": np.where(np.arange(n) < 151, 0.0, 10.0), "fell": (np.arange(n) % 20 == 9).astype(float)}
    gait = {"height_mean_m": 0.8, "stride_length_m": 0.3, "foot_clearance_m": 0.1, "roll_p95_rad": 0.01,
            "roll_max_rad": 0.02, "pitch_p95_rad": 0.01, "pitch_max_rad": 0.02, "forward_speed_mps": 0.5, "falls": 1}
    rows = summary_markdown(Path("r"), metrics, gait, {"forward_speed_mps": 0.6}, (-0.15, 0.15), 1).splitlines()
    assert rows[9] == "| total reward plateaus (episode) | 151 | ~100 | **differs** (higher) |"
    assert rows[10] == "| torso height (m) | 0.800 | ~0.7 | **differs** (higher) |"
    assert rows[13] == "| foot clearance (m) | 0.100 | ~0.05 | **differs** (higher) |"
    assert rows[18] == "| training falls, last 50 episodes | 2/50 | not reported | with exploration ε |"
    assert rows[20] == "Height relative to home (0.70 m): +14.3 %."


def test_the_report_goes_where_it_is_asked_or_into_the_run(tiny_run, tmp_path):
    assert report(tiny_run, ReportConfig(episode_s=0.3)) == tiny_run / "report"
    assert report(tiny_run, ReportConfig(episode_s=0.3, out=str(tmp_path / "r"))) == tmp_path / "r"
    assert (tmp_path / "r" / "summary.md").exists()
