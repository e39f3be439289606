"""dqn_train node: the dqn_decision node in mode:=train, learning online over DDS with the DQN agent."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
from std_srvs.srv import Trigger

from dog_common.ros_common import float64_array, run_node
from dqn_decision.node import DecisionNode
from dqn_decision.observation import observation_size

from . import checkpoint as ckpt
from .agent import DQNAgent, preset
from .online import Transition, TransitionMatcher, period_reward


class OnlineTrainer:
    """mode:=train: transitions from joint states + reward_terms over DDS into the core DQN agent."""

    def __init__(self, node: DecisionNode) -> None:
        self.node = node
        cfg = node.config
        self.out = Path(cfg.train_output_dir)
        self.dqn = preset(cfg.train_preset, episodes=cfg.train_episodes, observation=node.env_config.observation)
        self.agent = DQNAgent(observation_size(node.env_config.observation), node.actions.n, self.dqn, seed=cfg.train_seed)
        self.contract = ckpt.policy_contract(node.env_config, cfg.train_preset)
        if cfg.train_resume:
            latest = ckpt.latest_valid_checkpoint(self.out / "checkpoints")
            if latest is not None:
                self.agent.load(latest, self.contract)
                node.get_logger().info(f"resumed training from {latest} (episode {self.agent.episodes})")
        self.reset_client = node.create_client(Trigger, "reset")
        self.started = False
        """Training starts with a reset of the sim (whatever it did before this node came up)."""
        self._start_future = None
        self.transitions = TransitionMatcher(node.steps_per_decision)
        self.done = self.agent.episodes >= cfg.train_episodes

    def new_episode(self) -> None:
        self.transitions.new_episode()

    def poll(self) -> None:
        """Ask the sim for a fresh episode once its reset service is there; training begins with its first state."""
        if self.started:
            return
        if self._start_future is None:
            if self.reset_client.service_is_ready():
                self._start_future = self.reset_client.call_async(Trigger.Request())
            return
        if self._start_future.done():
            self.started = True
            self.node.last_step = -1
            self.node._new_episode()
            self.node.get_logger().info("the sim started a fresh episode: training begins")

    def act(self, step: int, obs: np.ndarray) -> int | None:
        if not self.started:
            return None
        self._learn(self.transitions.state(step, obs))
        action = self.agent.act(obs, epsilon=0.0 if self.done else None)
        self.transitions.decided(step, obs, action)
        return action

    def on_reward_terms(self, serialized: bytes) -> None:
        """A serialized std_msgs/Float64MultiArray of reward_terms; MessageRejected unless 7 finite terms."""
        step, data = float64_array(serialized)
        reward, fell, truncated = period_reward(data)
        if not self.started:
            return
        self._learn(self.transitions.reward(int(step), reward, fell, truncated))

    def _learn(self, t: Transition | None) -> None:
        if t is None:
            return
        if not self.done:
            self.agent.remember(t.obs, t.action, t.reward, t.next_obs, t.fell, t.truncated)
            self.agent.update()
        if t.fell or t.truncated:
            self._end_episode(t.fell)

    def _end_episode(self, fell: bool) -> None:
        agent, cfg, log = self.agent, self.node.config, self.node.get_logger()
        episode_return = self.transitions.episode_return
        if self.done:
            log.info(f"greedy episode: return {episode_return:.2f}, {'fell' if fell else 'time limit'}")
            self._reset_sim()
            return
        agent.end_episode()
        log.info(f"train episode {agent.episodes}: return {episode_return:.2f}, {'fell' if fell else 'time limit'}, "
                 f"epsilon {agent.epsilon:.2f}, {agent.steps} steps, {agent.updates} updates")
        if agent.episodes % cfg.train_checkpoint_every == 0 or agent.episodes >= cfg.train_episodes:
            agent.save(self.out / "checkpoints" / ckpt.checkpoint_name(agent.episodes), self.contract,
                       {"episodes": agent.episodes, "source": "dqn_decision node"})
            ckpt.save_policy(agent, self.out / ckpt.POLICY_FILE, self.contract, {"episodes": agent.episodes})
            ckpt.prune_checkpoints(self.out / "checkpoints", cfg.train_keep_checkpoints)
        if agent.episodes >= cfg.train_episodes:
            self.done = True
            log.info(f"trained {agent.episodes} episodes; acting greedily from now on")
        self._reset_sim()

    def _reset_sim(self) -> None:
        if self.reset_client.service_is_ready():
            self.reset_client.call_async(Trigger.Request())
        else:
            self.node.get_logger().warning("the sim's reset service is not available; waiting for the sim to reset by itself")


class TrainingDecisionNode(DecisionNode):
    """The decision node with the online trainer (mode:=train); acts like dqn_decision in mode:=policy."""

    def __init__(self, **kwargs) -> None:
        super().__init__(trainer_factory=OnlineTrainer, **kwargs)


def main(args=None) -> int:
    return run_node("dqn_decision", TrainingDecisionNode, args=args)


if __name__ == "__main__":
    sys.exit(main())
