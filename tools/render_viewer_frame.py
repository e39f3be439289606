"""One frame of what dog-view shows (the shipped policy walking, its scene posed from the env), drawn offscreen by MuJoCo."""

from __future__ import annotations

import argparse
import os
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "osmesa")

ROOT = Path(__file__).resolve().parents[1]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", default=str(ROOT / "docs" / "images" / "viewer_frame.png"))
    parser.add_argument("--walk-s", type=float, default=3.0, help="sim seconds walked before the frame")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args(argv)

    import mujoco
    import numpy as np
    from matplotlib import image as mpimg

    from dog_learning import checkpoint as ckpt
    from dog_learning.env import BionicDogEnv
    from dog_tools.scene import DogScene

    policy = ckpt.load_policy()
    env = BionicDogEnv(ckpt.env_config_for(policy.contract, episode_s=args.walk_s + 1.0))
    obs, _ = env.reset(seed=args.seed)
    while env.physics.time_s < args.walk_s:
        obs, *_ = env.step(policy(obs))
    q = env.physics.data.qpos.copy()
    scene = DogScene()
    scene.set_state(q[:3], q[3:7], q[7:])
    update = scene.update(0, terrain=True).encode()  # the message dog-view would send for this state
    mujoco.mj_forward(scene.model, scene.data)
    renderer = mujoco.Renderer(scene.model, height=540, width=960)
    camera = mujoco.MjvCamera()
    camera.lookat[:] = q[:3] - [0.0, 0.0, 0.3]
    camera.distance, camera.azimuth, camera.elevation = 2.6, 125.0, -18.0
    renderer.update_scene(scene.data, camera=camera)
    image = renderer.render()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    mpimg.imsave(out, np.asarray(image))
    print(f"wrote {out}: t = {env.physics.time_s:.2f} s, x = {q[0]:.2f} m; the scene update of this state is "
          f"{len(update)} bytes")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
