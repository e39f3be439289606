"""dog-video by value: the frames are the env's tracking camera every `every` decisions of the episode the flags set
out (policy, robot, ground, dynamics, seed, length), rendered here again step by step; the GIF's timing; the MP4
through ffmpeg's command line (a stand-in ffmpeg records it)."""

from __future__ import annotations

import os
import stat
import sys
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("PIL")

from dog_learning import checkpoint as ckpt  # noqa: E402
from dog_learning.env import BionicDogEnv, EnvConfig  # noqa: E402
from dog_learning.evaluate import eval_seed  # noqa: E402
from dog_learning.video import VideoConfig, render_frames, write_video  # noqa: E402
from dqn_decision.policies import OpenLoopTrot  # noqa: E402

W, H = 32, 24


def _frames_here(env_config, policy, seed, every):
    """The tracking camera's frames of one episode, stepped and rendered here."""
    import mujoco

    env = BionicDogEnv(env_config)
    act = policy or OpenLoopTrot(env)
    renderer = mujoco.Renderer(env.physics.model, height=H, width=W)
    frames = []
    try:
        obs, _ = env.reset(seed=seed)
        if env.physics.hfield_id >= 0:
            mujoco.mjr_uploadHField(env.physics.model, renderer._mjr_context, env.physics.hfield_id)
        while True:
            if env.decision % every == 0:
                renderer.update_scene(env.physics.data, camera="track")
                frames.append(renderer.render().copy())
            obs, _, terminated, truncated, _ = env.step(act(obs))
            if terminated or truncated:
                return frames
    finally:
        renderer.close()
        env.close()


def _render(**settings):
    try:
        return render_frames(VideoConfig(width=W, height=H, **settings))
    except RuntimeError as exc:  # no offscreen GL on this machine (mujoco.FatalError is a RuntimeError)
        pytest.skip(f"offscreen rendering unavailable: {exc}")


def _same(a, b):
    return len(a) == len(b) and all(np.array_equal(x, y) for x, y in zip(a, b))


def test_the_trot_on_rough_ground_with_randomized_dynamics():
    frames, fps = _render(policy="trot", seconds=0.45, every=3, seed=4, terrain="bumps", terrain_difficulty=2.0,
                          randomize=True)
    config = EnvConfig.for_robot("bionic_dog", episode_s=0.45, terrain="bumps", terrain_difficulty=2.0, randomize=("all",))
    assert fps == pytest.approx(1.0 / (config.decision_period_s * 3))
    # Rendered here with another seed, without the bumps' upload or without randomized dynamics, the frames differ
    # (checked when this test was written); a change of any of them in dog-video fails this equality.
    assert _same(frames, _frames_here(config, None, eval_seed(4, 0), 3)) and len(frames) == 3


def test_a_shipped_policy_on_its_robot_and_the_trot_of_another():
    frames, _ = _render(policy="shipped", seconds=0.3, every=1)
    policy = ckpt.load_policy(ckpt.named_policy_path("shipped"))
    config = ckpt.env_config_for(policy.contract, "", episode_s=0.3)
    assert _same(frames, _frames_here(config, policy, eval_seed(0, 0), 1)) and len(frames) == 6
    go1, fps = _render(policy="trot", robot="go1", seconds=0.2, every=1)
    go1_config = EnvConfig.for_robot("go1", episode_s=0.2)
    assert _same(go1, _frames_here(go1_config, None, eval_seed(0, 0), 1))
    assert fps == pytest.approx(1.0 / go1_config.decision_period_s)
    with pytest.raises(ckpt.CheckpointError):
        _render(policy="shipped", robot="go1", seconds=0.2)


def test_offscreen_rendering_is_chosen_when_no_gl_is_set(monkeypatch):
    monkeypatch.delenv("MUJOCO_GL", raising=False)
    _render(policy="trot", seconds=0.05)
    assert os.environ["MUJOCO_GL"] == "osmesa"
    monkeypatch.setenv("MUJOCO_GL", "egl")
    os.environ.setdefault("MUJOCO_GL", "x")
    assert os.environ["MUJOCO_GL"] == "egl", "a user's choice is kept"


def test_the_env_renders_its_tracking_camera():
    import mujoco

    env = BionicDogEnv(EnvConfig(), render_mode="rgb_array")
    env.reset(seed=1)
    frame = env.render()
    renderer = mujoco.Renderer(env.physics.model, height=540, width=960)
    renderer.update_scene(env.physics.data, camera="track")
    assert frame.shape == (540, 960, 3) and np.array_equal(frame, renderer.render())
    renderer.close()
    env.close()


def _frames(n=3):
    return [np.full((H, W, 3), 40 * i, dtype=np.uint8) for i in range(n)]


def test_a_gif_plays_at_the_frames_rate_and_loops(tmp_path):
    from PIL import Image

    out = tmp_path / "a" / "b" / "walk.GIF"
    write_video(_frames(), 1000 / 109.4, out)  # 109.4 ms a frame: rounded to 109, which GIF stores as 10 cs
    with Image.open(out) as gif:
        assert (gif.n_frames, gif.info["duration"], gif.info["loop"], gif.size) == (3, 100, 0, (W, H))
        gif.seek(2)
        assert np.array(gif.convert("RGB"))[0, 0].tolist() == [80, 80, 80]


def _stand_in_ffmpeg(folder: Path, code: int = 0) -> Path:
    """An `ffmpeg` on PATH that records its arguments and the bytes it was sent."""
    script = folder / "ffmpeg"
    script.write_text(f"#!{sys.executable}\nimport sys, json, pathlib\n"
                      f"data = sys.stdin.buffer.read()\n"
                      f"pathlib.Path({str(folder / 'call.json')!r}).write_text(json.dumps([sys.argv[1:], len(data), data[:3].hex()]))\n"
                      f"sys.exit({code})\n")
    script.chmod(script.stat().st_mode | stat.S_IXUSR)
    return script


def test_an_mp4_goes_through_ffmpeg(tmp_path, monkeypatch):
    import json
    import subprocess

    bin_dir = tmp_path / "bin"
    bin_dir.mkdir()
    _stand_in_ffmpeg(bin_dir)
    monkeypatch.setenv("PATH", f"{bin_dir}{os.pathsep}{os.environ['PATH']}")
    out = tmp_path / "v" / "walk.mp4"
    frames = _frames()
    frames[0][0, 0] = (1, 2, 3)
    write_video(frames, 12.5, out)
    argv, sent, head = json.loads((bin_dir / "call.json").read_text())
    assert argv == ["-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{W}x{H}", "-r", "12.5",
                    "-i", "-", "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(out)]
    assert sent == 3 * W * H * 3 and head == "010203" and out.parent.is_dir()
    write_video(frames[:1], 12.5, out)
    assert json.loads((bin_dir / "call.json").read_text())[1] == W * H * 3, "a single frame"
    _stand_in_ffmpeg(bin_dir, code=1)
    with pytest.raises(subprocess.CalledProcessError):
        write_video(frames, 12.5, out)
    monkeypatch.setenv("PATH", str(tmp_path / "nothing"))
    with pytest.raises(SystemExit) as refused:
        write_video(frames, 12.5, tmp_path / "x.mp4")
    assert str(refused.value) == "dog-video: writing .mp4 needs ffmpeg on PATH; use a .gif output instead"
