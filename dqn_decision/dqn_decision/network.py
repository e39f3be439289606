"""The greedy action of a trained Q-network, computed in numpy (no torch at run time)."""

from __future__ import annotations

import numpy as np

from .contract import CheckpointError, PolicyContract


class GreedyPolicy:
    """The greedy (ε = 0) action of a trained Q-network, computed in numpy: callable obs → action index."""

    def __init__(self, weights: list[tuple[np.ndarray, np.ndarray]], head: tuple[np.ndarray, np.ndarray],
                 value: tuple[np.ndarray, np.ndarray] | None, contract: PolicyContract, meta: dict | None = None) -> None:
        self.layers = [(w.T.astype(np.float32).copy(), b.astype(np.float32)) for w, b in weights]
        self.head = (head[0].T.astype(np.float32).copy(), head[1].astype(np.float32))
        self.value = None if value is None else (value[0].T.astype(np.float32).copy(), value[1].astype(np.float32))
        self.contract = contract
        self.meta = meta or {}
        self.name = "DQN"
        in_size = self.layers[0][0].shape[0] if self.layers else self.head[0].shape[0]
        if in_size != contract.observation_size or self.head[0].shape[1] != contract.n_actions:
            raise CheckpointError(f"network {in_size}→{self.head[0].shape[1]} does not fit the contract "
                                  f"{contract.observation_size}→{contract.n_actions}")

    def q_values(self, obs) -> np.ndarray:
        h = np.asarray(obs, dtype=np.float32)
        if h.shape[-1] != self.contract.observation_size:
            raise ValueError(f"observation of size {h.shape[-1]}, the policy needs {self.contract.observation_size}")
        for w, b in self.layers:
            h = np.maximum(h @ w + b, 0.0)
        q = h @ self.head[0] + self.head[1]
        if self.value is not None:
            q = (h @ self.value[0] + self.value[1]) + q - q.mean(axis=-1, keepdims=True)
        return q

    def __call__(self, obs) -> int:
        return int(np.argmax(self.q_values(obs)))

    def reset(self) -> None:
        pass


def network_from(tensors: dict[str, np.ndarray], prefix: str, contract: PolicyContract, meta: dict) -> GreedyPolicy:
    """The GreedyPolicy of a file's tensors (prefix `q.` in a training checkpoint) and network metadata."""
    try:
        hidden = [int(h) for h in meta["network"]["hidden_sizes"]]
        dueling = bool(meta["network"]["dueling"])
        layers = [(tensors[f"{prefix}body.{2 * i}.weight"], tensors[f"{prefix}body.{2 * i}.bias"]) for i in range(len(hidden))]
        head = (tensors[f"{prefix}head.weight"], tensors[f"{prefix}head.bias"])
        value = (tensors[f"{prefix}value.weight"], tensors[f"{prefix}value.bias"]) if dueling else None
    except (KeyError, TypeError) as exc:
        raise CheckpointError(f"checkpoint lacks network entry {exc}") from None
    return GreedyPolicy(layers, head, value, contract, meta)
