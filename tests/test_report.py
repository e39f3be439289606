"""dog-report figures and summary on a tiny run; dog-video writes an animated GIF."""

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
