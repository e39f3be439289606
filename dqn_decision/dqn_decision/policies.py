"""Policies that need no learning: the open-loop trot baseline and a random policy."""

from __future__ import annotations

import numpy as np


class OpenLoopTrot:
    """The hand-tuned trot played open-loop: the action set's trot action at every decision."""

    name = "open-loop trot"

    def __init__(self, env) -> None:
        self.env = env.unwrapped

    def reset(self) -> None:
        pass

    def __call__(self, observation) -> int:
        return self.env.trot_action()


class RandomPolicy:
    """Uniformly random actions (seeded)."""

    name = "random"

    def __init__(self, n_actions: int, seed: int = 0) -> None:
        self.n = n_actions
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        pass

    def __call__(self, observation) -> int:
        return int(self.rng.integers(self.n))
