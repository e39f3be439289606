"""The DQN agent: Q-network, replay buffer, ε schedule, target sync and loss; pure torch/numpy, no ROS."""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as F

LOSSES = ("mse", "huber")


@dataclass(frozen=True)
class DQNConfig:
    """Hyperparameters of one DQN run."""

    observation: str = "extended"
    """Observation the network reads: paper ([a_t, a_{t-1}], 24-D) or extended (+ IMU, joint states, phase; 56-D)."""
    episodes: int = 400
    """Training episodes; the ε schedule is laid over them."""
    learning_rate: float = 1e-3
    """Adam step size."""
    gamma: float = 0.97
    """Discount factor."""
    buffer_size: int = 50_000
    """Replay buffer capacity (transitions)."""
    batch_size: int = 32
    """Transitions per gradient update."""
    learning_starts: int = 1000
    """Environment steps before the first gradient update."""
    train_freq: int = 2
    """Environment steps per gradient update."""
    target_update_episodes: int = 5
    """Copy the online network into the target network every this many episodes."""
    epsilon_start: float = 0.9
    """Exploration rate at the first episode."""
    epsilon_end: float = 0.1
    """Exploration rate at the end of the decay."""
    exploration_fraction: float = 0.5
    """Fraction of the episodes over which ε decays linearly from start to end."""
    loss: str = "huber"
    """TD loss: mse (the paper's) or huber."""
    max_grad_norm: float = 0.0
    """Gradient-norm clip (0 = no clipping)."""
    double_dqn: bool = True
    """Pick the next action with the online network and value it with the target network."""
    dueling: bool = False
    """Dueling head: Q = V + A − mean(A)."""
    n_step: int = 3
    """Steps of reward summed before bootstrapping."""
    bootstrap_timeouts: bool = True
    """Treat the episode time limit as non-terminal (bootstrap from the last state)."""
    hidden_sizes: tuple[int, ...] = (128, 128)
    """Widths of the hidden ReLU layers."""

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise ValueError(f"loss must be one of {LOSSES}, got {self.loss!r}")
        for name in ("episodes", "buffer_size", "batch_size", "train_freq", "target_update_episodes", "n_step"):
            if getattr(self, name) < 1:
                raise ValueError(f"{name} must be >= 1, got {getattr(self, name)!r}")
        if self.learning_starts < 0 or not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ValueError("learning_starts must be >= 0 and hidden_sizes non-empty and positive")
        for name in ("learning_rate", "gamma", "epsilon_start", "epsilon_end", "exploration_fraction", "max_grad_norm"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"{name} must be a finite number >= 0, got {value!r}")
        if not (self.gamma <= 1 and self.epsilon_start <= 1 and self.epsilon_end <= 1 and self.learning_rate > 0):
            raise ValueError("need 0 < learning_rate, gamma <= 1, epsilons <= 1")


PRESETS: dict[str, DQNConfig] = {
    # The paper's table, exactly: MSE, lr 0.01, γ 0.9, replay 2000, batch 32, target every 30 episodes,
    # ε 0.9 → 0.1 over all 400 episodes; its 24-D state; nothing the paper does not name.
    "paper": DQNConfig(
        observation="paper", episodes=400, learning_rate=0.01, gamma=0.9, buffer_size=2000, batch_size=32,
        learning_starts=32, train_freq=1, target_update_episodes=30, epsilon_start=0.9, epsilon_end=0.1,
        exploration_fraction=1.0, loss="mse", max_grad_norm=0.0, double_dqn=False, dueling=False, n_step=1,
        bootstrap_timeouts=False,
    ),
    # Measured on this robot (docs/training.md): Huber, lr 1e-3, Double DQN, target every 5 episodes, ε decayed over the
    # first half, timeouts bootstrapped, γ 0.97 with 3-step returns (fewer falls), one update per 2 decisions.
    "tuned": DQNConfig(),
}
DEFAULT_PRESET = "tuned"


def preset(name: str, **overrides) -> DQNConfig:
    """The preset called `name`, with `overrides` replacing some of its values."""
    if name not in PRESETS:
        raise ValueError(f"unknown preset {name!r}; choose one of {tuple(PRESETS)}")
    return dataclasses.replace(PRESETS[name], **overrides)


class QNetwork(nn.Module):
    """MLP obs → hidden ReLU layers → one Q-value per action (optionally a dueling head)."""

    def __init__(self, obs_size: int, n_actions: int, hidden_sizes=(128, 128), dueling: bool = False) -> None:
        super().__init__()
        layers, width = [], obs_size
        for size in hidden_sizes:
            layers += [nn.Linear(width, size), nn.ReLU()]
            width = size
        self.body = nn.Sequential(*layers)
        self.dueling = dueling
        self.head = nn.Linear(width, n_actions)
        self.value = nn.Linear(width, 1) if dueling else None

        self._linears = [m for m in self.body if isinstance(m, nn.Linear)]
        self.layers = [*self._linears, self.head]
        """The linear layers in order, the head last (each hidden one followed by a ReLU)."""

    def forward_with_inputs(self, obs: torch.Tensor) -> tuple[list[torch.Tensor], torch.Tensor]:
        """Each of `layers`' inputs and the Q-values (no dueling head): what a hand-written backward pass needs."""
        if self.value is not None:
            raise ValueError("forward_with_inputs has no dueling head")
        inputs, h = [], obs
        for layer in self._linears:
            inputs.append(h)
            h = torch.relu(F.linear(h, layer.weight, layer.bias))
        inputs.append(h)
        return inputs, F.linear(h, self.head.weight, self.head.bias)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        # Same maths as self.body(obs), without the per-module call overhead (it dominates at this size).
        h = obs
        for layer in self._linears:
            h = torch.relu(F.linear(h, layer.weight, layer.bias))
        q = F.linear(h, self.head.weight, self.head.bias)
        if self.value is not None:
            q = F.linear(h, self.value.weight, self.value.bias) + q - q.mean(dim=-1, keepdim=True)
        return q


class ReplayBatch(NamedTuple):
    """A sampled minibatch; `discounts` is γ^k of the bootstrap, 0 where the episode really ended."""

    observations: torch.Tensor
    actions: torch.Tensor
    rewards: torch.Tensor
    next_observations: torch.Tensor
    discounts: torch.Tensor


class PreparedStep(NamedTuple):
    """The forward half of a gradient step (DQNAgent.prepare_learn), for DQNAgent.finish_learn."""

    idx: np.ndarray
    batch: ReplayBatch
    td_target: torch.Tensor
    inputs: list[torch.Tensor]
    """Each layer's input (the last entry: the head's), without the dueling head; empty with it."""
    output: torch.Tensor | None
    """Q-values of the batch's observations (None with the dueling head: autograd does that step)."""


class ReplayBuffer:
    """Fixed-size ring buffer of (obs, action, n-step return, obs after n steps, bootstrap discount)."""

    def __init__(self, capacity: int, obs_size: int) -> None:
        self.capacity = capacity
        self.observations = np.zeros((capacity, obs_size), dtype=np.float32)
        self.next_observations = np.zeros((capacity, obs_size), dtype=np.float32)
        self.actions = np.zeros(capacity, dtype=np.int64)
        self.rewards = np.zeros(capacity, dtype=np.float32)
        self.discounts = np.zeros(capacity, dtype=np.float32)
        self.pos = 0
        self.size = 0
        self.written = 0
        """Transitions added since construction (not saved: only differences of it are used)."""

    def __len__(self) -> int:
        return self.size

    def add(self, obs, action: int, reward: float, next_obs, discount: float) -> None:
        i = self.pos
        self.observations[i] = obs
        self.actions[i] = action
        self.rewards[i] = reward
        self.next_observations[i] = next_obs
        self.discounts[i] = discount
        self.pos = (i + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        self.written += 1

    def sample(self, batch_size: int, rng: np.random.Generator, device: torch.device) -> ReplayBatch:
        return self.rows(self.draw(batch_size, rng), device)

    def draw(self, batch_size: int, rng: np.random.Generator, size: int | None = None) -> np.ndarray:
        """Indices of a uniform minibatch over the first `size` slots (default: the filled part)."""
        return rng.integers(0, self.size if size is None else size, size=batch_size)

    def rows(self, idx: np.ndarray, device: torch.device) -> ReplayBatch:
        arrays = (self.observations[idx], self.actions[idx, None], self.rewards[idx, None],
                  self.next_observations[idx], self.discounts[idx, None])
        return ReplayBatch(*(torch.from_numpy(a).to(device) for a in arrays))

    def arrays(self) -> dict[str, np.ndarray]:
        """The filled part of the buffer, in storage order."""
        n = self.size
        return {"observations": self.observations[:n], "next_observations": self.next_observations[:n],
                "actions": self.actions[:n], "rewards": self.rewards[:n], "discounts": self.discounts[:n]}

    def restore(self, arrays: dict[str, np.ndarray], pos: int) -> None:
        n = len(arrays["actions"])
        if n > self.capacity or not 0 <= pos < self.capacity:
            raise ValueError(f"replay state of {n} transitions / pos {pos} does not fit capacity {self.capacity}")
        for name in ("observations", "next_observations", "actions", "rewards", "discounts"):
            getattr(self, name)[:n] = arrays[name]
        self.size, self.pos = n, pos


def _flatten_parameters(net: nn.Module) -> nn.Parameter:
    """Make every parameter and gradient of `net` a view into one flat tensor, returned as a Parameter.

    Adam then steps one tensor instead of one per layer: the same arithmetic per element, several times faster
    at this network size. The layers keep their names (body.0.weight, ...), so state dicts are unchanged.
    """
    params = list(net.parameters())
    flat = nn.Parameter(torch.cat([p.detach().reshape(-1) for p in params]))
    flat.grad = torch.zeros_like(flat)
    offset = 0
    for p in params:
        n = p.numel()
        p.data = flat.data[offset:offset + n].view_as(p)
        p.grad = flat.grad[offset:offset + n].view_as(p)  # backward accumulates into these in place
        offset += n
    return flat


class FlatAdam:
    """torch.optim.Adam(fused=True) over one parameter: the same kernel and state_dict, without its per-step
    bookkeeping or the torch._dynamo import (over a second) that constructing a torch optimizer costs."""

    def __init__(self, param: torch.Tensor, lr: float, betas: tuple[float, float] = (0.9, 0.999), eps: float = 1e-8) -> None:
        self.param = param
        self.param_groups = [{"lr": lr, "betas": tuple(betas), "eps": eps, "weight_decay": 0, "amsgrad": False,
                              "maximize": False, "foreach": None, "capturable": False, "differentiable": False,
                              "fused": True, "decoupled_weight_decay": False}]
        self.state: dict[torch.Tensor, dict[str, torch.Tensor]] = {}

    def step(self) -> None:
        state = self.state.get(self.param)
        if not state:
            state = self.state[self.param] = {"step": torch.zeros((), dtype=torch.float32, device=self.param.device),
                                              "exp_avg": torch.zeros_like(self.param), "exp_avg_sq": torch.zeros_like(self.param)}
        group, steps = self.param_groups[0], [state["step"]]
        torch._foreach_add_(steps, 1)
        beta1, beta2 = group["betas"]
        torch._fused_adam_([self.param], [self.param.grad], [state["exp_avg"]], [state["exp_avg_sq"]], [], steps,
                           amsgrad=False, lr=group["lr"], beta1=beta1, beta2=beta2, weight_decay=0.0, eps=group["eps"],
                           maximize=False, grad_scale=None, found_inf=None)

    def state_dict(self) -> dict:
        """The layout of torch.optim.Adam's state_dict (parameter index 0)."""
        state = self.state.get(self.param)
        return {"state": {0: dict(state)} if state else {}, "param_groups": [{**self.param_groups[0], "params": [0]}]}

    def load_state_dict(self, state_dict: dict) -> None:
        groups = state_dict["param_groups"]
        if len(groups) != 1 or list(groups[0].get("params", ())) != [0] or set(state_dict["state"]) - {0}:
            raise ValueError("optimizer state is not that of one flat parameter")
        group = groups[0]
        if group.get("amsgrad") or group.get("weight_decay") or group.get("maximize"):
            raise ValueError("optimizer state uses Adam options FlatAdam does not have (amsgrad, weight decay, maximize)")
        self.param_groups[0].update(lr=group["lr"], betas=tuple(group["betas"]), eps=group["eps"])
        self.state.clear()
        saved = state_dict["state"].get(0)
        if saved:
            device = self.param.device
            self.state[self.param] = {"step": saved["step"].to(dtype=torch.float32, device=device).reshape(()),
                                      "exp_avg": saved["exp_avg"].to(dtype=self.param.dtype, device=device).reshape(self.param.shape),
                                      "exp_avg_sq": saved["exp_avg_sq"].to(dtype=self.param.dtype, device=device).reshape(self.param.shape)}


def resolve_device(name: str) -> torch.device:
    """`auto` → CUDA when present, else CPU; otherwise the named torch device."""
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


class NStepQueues(dict):
    """Per-environment queues of the steps whose n-step return is not complete yet; false when all are empty."""

    def __missing__(self, env: int) -> deque:
        queue = self[env] = deque()
        return queue

    def __bool__(self) -> bool:
        return any(self.values())


class LearnerState(NamedTuple):
    """A copy of what one gradient step changes, to undo it (see DQNAgent.snapshot)."""

    params: torch.Tensor
    optimizer: dict
    rng: dict
    updates: int


class DQNAgent:
    """DQN with experience replay, a target network, ε-greedy exploration and Adam (+ Double, dueling, n-step)."""

    def __init__(self, obs_size: int, n_actions: int, config: DQNConfig = DQNConfig(), seed: int = 0,
                 device: str | torch.device = "cpu") -> None:
        self.obs_size, self.n_actions, self.config, self.seed = obs_size, n_actions, config, seed
        self.device = resolve_device(device) if isinstance(device, str) else device
        torch.manual_seed(seed)
        self.rng = np.random.default_rng(seed)
        self.q = QNetwork(obs_size, n_actions, config.hidden_sizes, config.dueling).to(self.device)
        self.target = QNetwork(obs_size, n_actions, config.hidden_sizes, config.dueling).to(self.device)
        self.target.load_state_dict(self.q.state_dict())
        self.target.requires_grad_(False)
        self._flat = _flatten_parameters(self.q)
        if self.device.type in ("cpu", "cuda"):
            self.optimizer = FlatAdam(self._flat, lr=config.learning_rate)
        else:
            self.optimizer = torch.optim.Adam([self._flat], lr=config.learning_rate)
        self.replay = ReplayBuffer(config.buffer_size, obs_size)
        self.steps = 0
        """Environment steps remembered."""
        self.updates = 0
        """Gradient updates done."""
        self.episodes = 0
        """Episodes ended."""
        self._pending = NStepQueues()
        self._rng_scratch: np.random.Generator | None = None

    # ----------------------------------------------------------------- acting
    @property
    def epsilon(self) -> float:
        """ε of the current episode: linear from start to end over exploration_fraction of the episodes."""
        return self.epsilon_at(self.episodes)

    def epsilon_at(self, episode: int) -> float:
        """ε of episode number `episode` (counted from 0) of the schedule."""
        c = self.config
        span = c.exploration_fraction * c.episodes
        frac = 1.0 if span <= 0 else min(1.0, episode / span)
        return c.epsilon_start + frac * (c.epsilon_end - c.epsilon_start)

    def q_values(self, obs) -> np.ndarray:
        with torch.no_grad():
            x = torch.as_tensor(np.asarray(obs, dtype=np.float32), device=self.device)
            return self.q(x).cpu().numpy()

    def act(self, obs, epsilon: float | None = None) -> int:
        """ε-greedy action (ε of the schedule unless given; 0 = greedy)."""
        eps = self.epsilon if epsilon is None else epsilon
        if eps > 0 and self.rng.random() < eps:
            return int(self.rng.integers(self.n_actions))
        return int(self.q_values(obs).argmax())

    def rng_after_act(self, epsilons) -> np.random.Generator:
        """A copy of the agent's RNG, advanced as act_batch with these ε will advance it (whatever the observations).

        The copy is one scratch generator, set anew by each call (seeding a fresh one would cost more than the rest).
        """
        rng = self._rng_scratch
        if rng is None or type(rng.bit_generator) is not type(self.rng.bit_generator):
            rng = self._rng_scratch = np.random.Generator(type(self.rng.bit_generator)(0))
        rng.bit_generator.state = self.rng.bit_generator.state
        for eps in epsilons:
            if eps > 0 and rng.random() < eps:
                rng.integers(self.n_actions)
        return rng

    def act_batch(self, obs, epsilons) -> list[int]:
        """ε-greedy actions for a sequence of observations, one ε each; the greedy ones from one forward pass.

        The random draws are those of act() called row by row; a single row is act() itself.
        """
        if len(epsilons) == 1:
            return [self.act(obs[0], epsilons[0])]
        actions = [int(self.rng.integers(self.n_actions)) if eps > 0 and self.rng.random() < eps else -1
                   for eps in epsilons]
        if -1 in actions:
            greedy = self.q_values(np.stack(obs)).argmax(axis=1)
            actions = [int(g) if a < 0 else a for a, g in zip(actions, greedy)]
        return actions

    # ----------------------------------------------------------------- learning
    def remember(self, obs, action: int, reward: float, next_obs, terminated: bool, truncated: bool, env: int = 0) -> None:
        """Store one step of environment `env`; n-step returns are assembled here and flushed at the episode's end.

        A terminal step (fall, divergence) or a non-finite next state is never bootstrapped from; a time-limit
        truncation is, when bootstrap_timeouts is set.
        """
        c = self.config
        next_obs = np.asarray(next_obs, dtype=np.float32)
        if not (np.all(np.isfinite(next_obs)) and math.isfinite(reward)):
            next_obs, reward, terminated = np.zeros_like(next_obs), (reward if math.isfinite(reward) else 0.0), True
        self.steps += 1
        pending = self._pending[env]
        pending.append((np.asarray(obs, dtype=np.float32), int(action), float(reward)))
        done = terminated or truncated
        bootstrap = not terminated and (not truncated or c.bootstrap_timeouts)
        while pending and (len(pending) >= c.n_step or done):
            ret = 0.0
            for k, (_, _, r) in enumerate(pending):
                ret += (c.gamma ** k) * r
            first_obs, first_action, _ = pending.popleft()
            k = len(pending) + 1
            discount = c.gamma ** k if bootstrap or not done else 0.0
            self.replay.add(first_obs, first_action, ret, next_obs, discount)

    def stored_by_step(self, env: int, ahead: int = 1) -> int:
        """Transitions the `ahead`-th coming step of environment `env` adds to the replay buffer if neither it nor
        the steps before it end the episode."""
        return 1 if len(self._pending.get(env, ())) + ahead >= self.config.n_step else 0

    def update(self) -> float | None:
        """One gradient step when due (after learning_starts, every train_freq steps); returns the loss."""
        if not self.update_due(self.steps, len(self.replay)):
            return None
        return self.learn(self.replay.draw(self.config.batch_size, self.rng))

    def update_due(self, steps: int, replay_size: int) -> bool:
        """Whether a gradient step follows the step that brings the counters to `steps` and `replay_size`."""
        c = self.config
        return steps >= c.learning_starts and replay_size >= c.batch_size and steps % c.train_freq == 0

    def learn(self, idx: np.ndarray) -> float:
        """One gradient step on the replay rows `idx`; returns the loss."""
        return self.finish_learn(self.prepare_learn(idx))

    @torch.no_grad()
    def prepare_learn(self, idx: np.ndarray) -> PreparedStep:
        """The first half of a gradient step, which reads the replay rows and the weights and changes nothing:
        the TD targets and the online network's forward pass."""
        c = self.config
        batch = self.replay.rows(idx, self.device)
        next_target = self.target(batch.next_observations)
        if c.double_dqn:
            next_action = self.q(batch.next_observations).argmax(dim=1, keepdim=True)
            next_value = next_target.gather(1, next_action)
        else:
            next_value = next_target.max(dim=1, keepdim=True).values
        td_target = batch.rewards + batch.discounts * next_value
        if self.q.dueling:
            return PreparedStep(idx, batch, td_target, [], None)
        return PreparedStep(idx, batch, td_target, *self.q.forward_with_inputs(batch.observations))

    def finish_learn(self, step: PreparedStep) -> float:
        """The second half: the loss, its gradient and the Adam step; returns the loss."""
        c = self.config
        if self.q.dueling:
            q = self.q(step.batch.observations).gather(1, step.batch.actions)
            loss = F.mse_loss(q, step.td_target) if c.loss == "mse" else F.smooth_l1_loss(q, step.td_target)
            self._flat.grad.zero_()
            loss.backward()
        else:
            loss = self._backward(step)
        if c.max_grad_norm > 0:
            nn.utils.clip_grad_norm_(self.q.parameters(), c.max_grad_norm)
        self.optimizer.step()
        self.updates += 1
        return loss.item()

    @torch.no_grad()
    def _backward(self, step: PreparedStep) -> torch.Tensor:
        """The TD loss, with its gradient written into the parameters' .grad: autograd's kernels, called in
        autograd's order, so the result is bit-identical to loss.backward() at a fraction of its overhead."""
        layers, inputs, actions, td_target = self.q.layers, step.inputs, step.batch.actions, step.td_target
        q = step.output.gather(1, actions)
        one = torch.ones((), dtype=q.dtype)
        if self.config.loss == "mse":
            loss, grad_q = F.mse_loss(q, td_target), torch.ops.aten.mse_loss_backward(one, q, td_target, 1)
        else:
            loss, grad_q = F.smooth_l1_loss(q, td_target), torch.ops.aten.smooth_l1_loss_backward(one, q, td_target, 1, 1.0)
        grad = torch.zeros_like(step.output).scatter_add_(1, actions, grad_q)
        for k in range(len(layers) - 1, -1, -1):
            layer = layers[k]
            torch.mm(grad.t(), inputs[k], out=layer.weight.grad)
            torch.sum(grad, 0, out=layer.bias.grad)
            if k:
                grad = torch.ops.aten.threshold_backward(grad.mm(layer.weight), inputs[k], 0)
        return loss

    def snapshot(self) -> LearnerState:
        """What a gradient step changes (weights, Adam state, RNG, update count), for restore()."""
        state = self.optimizer.state.get(self._flat, {})
        return LearnerState(self._flat.detach().clone(), {k: v.clone() for k, v in state.items()},
                            self.rng.bit_generator.state, self.updates)

    def restore(self, saved: LearnerState) -> None:
        """Undo the gradient steps taken since `saved` was taken."""
        with torch.no_grad():
            self._flat.copy_(saved.params)
        if saved.optimizer:
            for key, value in self.optimizer.state[self._flat].items():
                value.copy_(saved.optimizer[key])
        else:
            self.optimizer.state.pop(self._flat, None)
        self.rng.bit_generator.state = saved.rng
        self.updates = saved.updates

    def end_episode(self, env: int = 0) -> None:
        """Count the episode (of environment `env`) and copy the target network when it is due."""
        self._pending.pop(env, None)
        self.episodes += 1
        if self.episodes % self.config.target_update_episodes == 0:
            self.sync_target()

    def sync_target(self) -> None:
        self.target.load_state_dict(self.q.state_dict())

    # ----------------------------------------------------------------- persistence
    def save(self, path, contract=None, extra: dict | None = None) -> None:
        """Full training state (weights, optimizer, replay, counters, RNG), written atomically."""
        from .checkpoint import save_training_checkpoint

        save_training_checkpoint(self, path, contract, extra)

    def load(self, path, expected_contract=None) -> dict:
        """Restore the full training state written by save(); returns the checkpoint's extra dict."""
        from .checkpoint import load_training_checkpoint

        return load_training_checkpoint(self, path, expected_contract)
