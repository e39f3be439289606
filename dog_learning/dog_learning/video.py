"""`dog-video`: render the greedy policy's gait offscreen to a GIF (or an MP4 when ffmpeg is installed)."""

from __future__ import annotations

import argparse
import dataclasses
import os
import shutil
import subprocess
import sys
from dataclasses import dataclass
from pathlib import Path

from dog_common.flags import add_dataclass_flags
from dqn_decision.policies import OpenLoopTrot

from . import checkpoint as ckpt
from .env import BionicDogEnv, EnvConfig
from .evaluate import eval_seed


@dataclass(frozen=True)
class VideoConfig:
    """Settings of dog-video."""

    policy: str = ""
    """Policy file or a shipped policy's name (shipped, robust, careful, command; default: shipped); 'trot' renders the open-loop trot."""
    robot: str = ""
    """Robot the policy drives: a name in dog_common.robots.ROBOTS or a robot spec file (.yaml); empty = the one its contract names (another is refused)."""
    out: str = "gait.gif"
    """Output file: .gif, or .mp4 (needs ffmpeg on PATH)."""
    seconds: float = 10.0
    """Length of the rendered episode (s)."""
    seed: int = 0
    """Seed of the episode."""
    width: int = 480
    """Frame width (pixels)."""
    height: int = 270
    """Frame height (pixels)."""
    every: int = 2
    """Render every this many decisions (1 = 20 frames/s of simulated time)."""
    terrain: str = "flat"
    """Ground: flat, bumps, slope, steps or mixed (sim_bridge.terrain), as in dog-eval."""
    terrain_difficulty: float = 1.0
    """Scale of the terrain's features, 0–3."""
    randomize: bool = False
    """Randomized dynamics, as dog-eval --randomize draws them for the same seed."""


def render_frames(config: VideoConfig) -> tuple[list, float]:
    """RGB frames of one greedy episode, and their rate in frames per second of simulated time."""
    os.environ.setdefault("MUJOCO_GL", "osmesa")
    import mujoco

    ground = {"terrain": config.terrain, "terrain_difficulty": config.terrain_difficulty,
              "randomize": ("all",) if config.randomize else ()}
    if config.policy == "trot":
        policy, env_cfg = None, EnvConfig.for_robot(config.robot or EnvConfig.robot, episode_s=config.seconds, **ground)
    else:
        policy = ckpt.load_policy(ckpt.named_policy_path(config.policy) or config.policy or None)
        env_cfg = ckpt.env_config_for(policy.contract, config.robot, episode_s=config.seconds, **ground)
    env = BionicDogEnv(env_cfg)
    act = OpenLoopTrot(env) if policy is None else policy
    renderer = mujoco.Renderer(env.physics.model, height=config.height, width=config.width)
    frames = []
    try:
        obs, _ = env.reset(seed=eval_seed(config.seed, 0))
        if env.physics.hfield_id >= 0:
            mujoco.mjr_uploadHField(env.physics.model, renderer._mjr_context, env.physics.hfield_id)
        while True:
            if env.decision % config.every == 0:
                renderer.update_scene(env.physics.data, camera="track")
                frames.append(renderer.render().copy())
            obs, _, terminated, truncated, _ = env.step(act(obs))
            if terminated or truncated:
                break
    finally:
        renderer.close()
        env.close()
    return frames, 1.0 / (env_cfg.decision_period_s * config.every)


def write_video(frames: list, fps: float, out: Path) -> None:
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".gif":
        from PIL import Image

        images = [Image.fromarray(f) for f in frames]
        images[0].save(out, save_all=True, append_images=images[1:], duration=int(round(1000 / fps)), loop=0, optimize=True)
        return
    ffmpeg = shutil.which("ffmpeg")
    if ffmpeg is None:
        raise SystemExit(f"dog-video: writing {out.suffix} needs ffmpeg on PATH; use a .gif output instead")
    h, w = frames[0].shape[:2]
    cmd = [ffmpeg, "-y", "-loglevel", "error", "-f", "rawvideo", "-pix_fmt", "rgb24", "-s", f"{w}x{h}", "-r", f"{fps:g}",
           "-i", "-", "-pix_fmt", "yuv420p", "-vcodec", "libx264", str(out)]
    subprocess.run(cmd, input=b"".join(f.tobytes() for f in frames), check=True)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="dog-video", description=__doc__)
    add_dataclass_flags(parser, VideoConfig)
    args = parser.parse_args(argv)
    config = VideoConfig(**{f.name: getattr(args, f.name) for f in dataclasses.fields(VideoConfig)})
    try:
        frames, fps = render_frames(config)
    except ckpt.CheckpointError as exc:
        print(f"dog-video: {exc}", file=sys.stderr)
        return 2
    write_video(frames, fps, Path(config.out))
    print(f"{len(frames)} frames at {fps:g} fps -> {config.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
