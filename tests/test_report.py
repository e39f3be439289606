"""dog-report figures and summary on a tiny run; dog-video writes an animated GIF."""

import numpy as np
import pytest
import torch

from dqn_decision.agent import preset
from dqn_decision.report import ReportConfig, plateau_episode, report, settle_episode
from dqn_decision.train import TrainConfig, train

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


def test_settle_and_plateau_detection():
    loss = np.concatenate([np.linspace(10, 1, 50), np.ones(100)])
    assert 40 <= settle_episode(loss, window=5) <= 55
    reward = np.concatenate([np.linspace(0, 100, 100), np.full(100, 100.0)])
    assert 85 <= plateau_episode(reward, window=5) <= 100
    assert plateau_episode(np.linspace(10, 0, 100), window=5) is None


def test_video_gif(tmp_path):
    pytest.importorskip("PIL")
    from dqn_decision.video import VideoConfig, render_frames, write_video

    try:
        frames, fps = render_frames(VideoConfig(policy="trot", seconds=0.3, width=64, height=48, every=1))
    except RuntimeError as exc:  # no offscreen GL on this machine (mujoco.FatalError is a RuntimeError)
        pytest.skip(f"offscreen rendering unavailable: {exc}")
    assert len(frames) == 6 and frames[0].shape == (48, 64, 3) and fps == 20
    write_video(frames, fps, tmp_path / "g.gif")
    assert (tmp_path / "g.gif").read_bytes()[:6] == b"GIF89a"
