"""One gradient step of the tuned preset (56 → 128 → 128 → 12, batch 32): autograd + torch.optim.Adam(fused=True)
against DQNAgent.learn (the hand-written gradient and FlatAdam), on the same replay rows, and what constructing
torch's Adam costs in a fresh process (it imports torch._dynamo) against FlatAdam.

The two learners are checked to end with the same weights. Rounds alternate between them so that the machine's
drift falls on both; the figure of each is its median round. Figures go to bench/results/learner_step.json.
Run: .venv/bin/python bench/probes/probe_learner_step.py
"""

from __future__ import annotations

import argparse
import json
import platform
import statistics
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F

from dog_learning.agent import DQNAgent, preset

RESULTS = Path(__file__).resolve().parents[1] / "results"

CONSTRUCT = """
import time, torch
from dog_learning.agent import FlatAdam
p = torch.nn.Parameter(torch.zeros(25356))
t0 = time.perf_counter()
{make}
print(time.perf_counter() - t0)
"""


def _agent() -> DQNAgent:
    agent = DQNAgent(56, 12, preset("tuned"), seed=0)
    rng = np.random.default_rng(1)
    for _ in range(5000):
        agent.replay.add(rng.normal(size=56).astype(np.float32), int(rng.integers(12)), float(rng.normal()),
                         rng.normal(size=56).astype(np.float32), 0.97 ** 3 if rng.random() > 0.05 else 0.0)
    return agent


def _autograd_learn(agent: DQNAgent, optimizer: torch.optim.Optimizer, idx: np.ndarray) -> float:
    batch = agent.replay.rows(idx, agent.device)
    with torch.no_grad():
        next_action = agent.q(batch.next_observations).argmax(dim=1, keepdim=True)
        td_target = batch.rewards + batch.discounts * agent.target(batch.next_observations).gather(1, next_action)
    loss = F.smooth_l1_loss(agent.q(batch.observations).gather(1, batch.actions), td_target)
    agent._flat.grad.zero_()
    loss.backward()
    optimizer.step()
    return loss.item()


def _construct_s(make: str) -> float:
    out = subprocess.run([sys.executable, "-c", CONSTRUCT.format(make=make)], capture_output=True, text=True, check=True)
    return float(out.stdout.split()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--steps", type=int, default=500, help="gradient steps per round")
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--out", type=Path, default=RESULTS / "learner_step.json")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    torch.set_flush_denormal(True)
    fast, plain = _agent(), _agent()
    adam = torch.optim.Adam([plain._flat], lr=plain.config.learning_rate, fused=True)
    rng = np.random.default_rng(2)
    times: dict[str, list[float]] = {"autograd_torch_adam": [], "learn": []}
    for _ in range(args.rounds):
        idxs = [fast.replay.draw(32, rng) for _ in range(args.steps)]
        for name in times:
            t0 = time.perf_counter()
            for idx in idxs:
                fast.learn(idx) if name == "learn" else _autograd_learn(plain, adam, idx)
            times[name].append((time.perf_counter() - t0) / args.steps)
    assert torch.equal(fast._flat, plain._flat), "the two learners drifted apart"
    step = {name: statistics.median(values) * 1e3 for name, values in times.items()}
    construct = {"torch_adam_s": _construct_s("torch.optim.Adam([p], lr=1e-3, fused=True)"),
                 "flat_adam_s": _construct_s("FlatAdam(p, lr=1e-3)")}
    result = {"gradient_step_ms": step, "ratio": step["autograd_torch_adam"] / step["learn"], "construct": construct,
              "same_weights": True, "steps_per_round": args.steps, "rounds": args.rounds,
              "machine": f"{platform.machine()}, Python {platform.python_version()}, torch {torch.__version__}"}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=1) + "\n")
    print(json.dumps(result, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
