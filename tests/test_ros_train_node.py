"""dqn_decision mode:=train learns online over DDS: transitions from reward_terms, resets through the sim's service."""

from __future__ import annotations

from test_ros_harness import InProcessDog


def test_online_training_episodes_reset_the_sim_and_write_checkpoints(tmp_path):
    from dqn_decision import checkpoint as ckpt

    out = tmp_path / "run"
    decision = {"mode": "train", "train_episodes": 3, "train_checkpoint_every": 2, "train_output_dir": str(out),
                "observation": "extended"}
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.5}, decision=decision) as dog:
        trainer = dog.decision.trainer
        assert dog.spin_until(lambda: trainer.agent.episodes >= 3, 120.0), f"{trainer.agent.episodes} episodes"
        assert trainer.done and trainer.agent.steps == 30
        assert dog.spin_until(lambda: dog.sim.episode >= 3, 10.0), "episodes end through the sim's reset service"
        assert len(trainer.agent.replay) == 30
    names = sorted(p.name for p in (out / "checkpoints").iterdir())
    assert names == ["ckpt_000002.json", "ckpt_000002.safetensors", "ckpt_000003.json", "ckpt_000003.safetensors"]
    policy = ckpt.load_policy(out / ckpt.POLICY_FILE)
    assert policy.contract.observation == "extended"
    assert not [p for p in out.rglob("*.tmp")]


def test_training_resumes_from_the_newest_checkpoint(tmp_path):
    out = tmp_path / "run"
    decision = {"mode": "train", "train_episodes": 2, "train_checkpoint_every": 1, "train_output_dir": str(out)}
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.25}, decision=decision) as dog:
        assert dog.spin_until(lambda: dog.decision.trainer.agent.episodes >= 1, 120.0)
    with InProcessDog(sim={"auto_reset": False, "episode_s": 0.25}, decision=decision, probe=False) as dog:
        assert dog.decision.trainer.agent.episodes >= 1
