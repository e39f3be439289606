"""Transitions of online training over DDS: each decision's observation and action matched with the state and the
reward of its period's end, which arrive on two topics in either order (ROS-free; the dqn_train node feeds it)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

from dog_common.messages import MessageRejected
from sim_bridge.reward import TASKS

TERM_LABELS = TASKS["forward"].term_labels
"""reward_terms' layout: the terms of the forward task (r_total, fell and truncated among them)."""


class Transition(NamedTuple):
    """One decision period, complete."""

    obs: np.ndarray
    action: int
    reward: float
    next_obs: np.ndarray
    fell: bool
    truncated: bool


def period_reward(data: np.ndarray) -> tuple[float, bool, bool]:
    """(r_total, fell, truncated) of a reward_terms message's data; MessageRejected unless it holds the forward task's
    terms, all finite."""
    if data.shape != (len(TERM_LABELS),):
        raise MessageRejected("length", f"reward_terms with {data.size} terms, not {len(TERM_LABELS)}")
    if not np.all(np.isfinite(data)):
        raise MessageRejected("non_finite", "reward_terms with a term that is not finite")
    return (float(data[TERM_LABELS.index("r_total")]), bool(data[TERM_LABELS.index("fell")]),
            bool(data[TERM_LABELS.index("truncated")]))


class TransitionMatcher:
    """Decisions waiting for the end of their period, keyed by the physics step at which it ends."""

    def __init__(self, steps_per_decision: int) -> None:
        self.steps_per_decision = steps_per_decision
        self.open: dict[int, tuple[np.ndarray, int]] = {}
        """end step → (observation, action) of a decision."""
        self.obs_at: dict[int, np.ndarray] = {}
        self.reward_at: dict[int, tuple[float, bool, bool]] = {}
        self.episode_return = 0.0
        self.ended = False
        """The episode's last period is complete (it fell or ran out of time): no decision opens until a new one."""

    def new_episode(self) -> None:
        self.open.clear()
        self.obs_at.clear()
        self.reward_at.clear()
        self.episode_return = 0.0
        self.ended = False

    def state(self, step: int, obs: np.ndarray) -> Transition | None:
        """The observation at `step`; the transition it completes, if any."""
        self.obs_at[step] = obs
        return self._complete(step)

    def decided(self, step: int, obs: np.ndarray, action: int) -> None:
        """The action taken on the observation at `step`; its period ends steps_per_decision later."""
        if not self.ended:
            self.open[step + self.steps_per_decision] = (obs, action)

    def reward(self, step: int, reward: float, fell: bool, truncated: bool) -> Transition | None:
        """The reward of the period that ended at `step`; the transition it completes, if any."""
        self.reward_at[step] = (reward, fell, truncated)
        return self._complete(step)

    def _complete(self, step: int) -> Transition | None:
        if step not in self.open or step not in self.obs_at or step not in self.reward_at:
            return None
        obs, action = self.open.pop(step)
        next_obs = self.obs_at.pop(step)
        reward, fell, truncated = self.reward_at.pop(step)
        self.episode_return += reward
        if fell or truncated:
            self.ended = True
        return Transition(obs, action, reward, next_obs, fell, truncated)
