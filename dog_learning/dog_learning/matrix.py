"""dog-eval --matrix: one policy and its open-loop baseline over terrain × difficulty × nominal/randomized dynamics."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from dqn_decision.policies import OpenLoopTrot
from sim_bridge.terrain import TerrainConfig

from .env import BionicDogEnv
from .metrics import gait_metrics

UPHILL_GRADE = 0.5
"""A sample counts as uphill where the ground under the torso rises by more than this fraction of the slope's grade."""


@dataclass(frozen=True)
class Cell:
    """One cell of the matrix."""

    terrain: str
    difficulty: float
    randomized: bool
    push_force_n: float = 0.0

    @property
    def label(self) -> str:
        ground = "flat" if self.terrain == "flat" else f"{self.terrain} ×{self.difficulty:g}"
        return ground + (" randomized" if self.randomized else " nominal") + (
            f" + {self.push_force_n:g} N pushes" if self.push_force_n else "")


def cells(terrains, difficulties, push_force_n: float) -> list[Cell]:
    """Flat (nominal, randomized, randomized with pushes), then each rough terrain × difficulty × nominal/randomized;
    ValueError for a terrain or difficulty TerrainConfig refuses."""
    out = []
    for terrain in terrains:
        for difficulty in (1.0,) if terrain == "flat" else difficulties:
            TerrainConfig(kind=terrain, difficulty=difficulty)
            out += [Cell(terrain, difficulty, False), Cell(terrain, difficulty, True)]
            if terrain == "flat" and push_force_n > 0:
                out.append(Cell(terrain, difficulty, True, push_force_n))
    return out


def uphill_speed_mps(recording: dict, terrain, slope_deg: float) -> float:
    """Mean forward speed over the samples where the ground under the torso rises (nan if there are none)."""
    torso, t = recording["torso_m"], recording["time_s"]
    if len(t) < 2:
        return math.nan
    grade = np.array([terrain.slope_along_x(float(x), float(y)) for x, y in torso[:-1, :2]])
    up = grade > UPHILL_GRADE * math.tan(math.radians(slope_deg))
    if not up.any():
        return math.nan
    dx, dt = np.diff(torso[:, 0]), np.diff(t)
    return float(dx[up].sum() / dt[up].sum())


def run_cell(make_policy, env_config, episodes: int, seeds) -> dict:
    """Falls, speed, roll/pitch p95, slip ratio and uphill speed of `make_policy(env)` over the cell's episodes."""
    env = BionicDogEnv(env_config, record=True)
    policy = make_policy(env)
    rows = []
    slope_deg = TerrainConfig().slope_deg
    for i in range(episodes):
        obs, info = env.reset(seed=seeds(i))
        policy.reset()
        while True:
            obs, reward, terminated, truncated, info = env.step(policy(obs))
            if terminated or truncated:
                break
        rec = env.recorder.arrays()
        row = gait_metrics(rec, info["fell"], foot_radius_m=env.physics.geometry.foot_radius_m).as_dict()
        row["uphill_speed_mps"] = (uphill_speed_mps(rec, env.physics.terrain, slope_deg)
                                   if env_config.terrain in ("slope", "mixed") else math.nan)
        rows.append(row)
    env.close()

    def mean(key):
        values = np.array([r[key] for r in rows], dtype=np.float64)
        values = values[np.isfinite(values)]
        return float(values.mean()) if len(values) else math.nan

    return {"episodes": episodes, "falls": int(sum(r["fell"] for r in rows)),
            "forward_speed_mps": mean("forward_speed_mps"), "roll_p95_rad": mean("roll_p95_rad"),
            "pitch_p95_rad": mean("pitch_p95_rad"), "slip_ratio": mean("slip_ratio"),
            "uphill_speed_mps": mean("uphill_speed_mps"), "distance_m": mean("distance_m")}


def evaluate_matrix(policy, base_env_config, episodes: int, seeds, matrix_cells, baseline: bool = True, log=None) -> list[dict]:
    """[{cell, dqn, baseline}] for each cell, the policy and the baseline on the same seeds.

    The baseline plays the policy's gait generator open-loop: its trot action, and no roll reflex."""
    out = []
    for cell in matrix_cells:
        env_config = dataclasses.replace(base_env_config, terrain=cell.terrain, terrain_difficulty=cell.difficulty,
                                         randomize=("all",) if cell.randomized else (), push_force_n=cell.push_force_n)
        open_loop = dataclasses.replace(env_config, actions=dataclasses.replace(env_config.actions, roll_gain_m_per_rad=0.0))
        row = {"cell": dataclasses.asdict(cell), "label": cell.label,
               "dqn": run_cell(lambda env: policy, env_config, episodes, seeds),
               "baseline": run_cell(OpenLoopTrot, open_loop, episodes, seeds) if baseline else None}
        out.append(row)
        if log is not None:
            log(format_row(row))
    return out


HEADER = ("| cell | DQN falls | baseline falls | DQN speed (m/s) | baseline speed | DQN uphill (m/s) | "
          "DQN roll p95 (rad) | DQN pitch p95 (rad) | DQN slip ratio | baseline slip ratio |\n"
          "|---|---|---|---|---|---|---|---|---|---|")


def _f(value, fmt: str) -> str:
    return "–" if value is None or (isinstance(value, float) and not math.isfinite(value)) else fmt.format(value)


def format_row(row: dict) -> str:
    d, b = row["dqn"], row["baseline"] or {}
    return (f"| {row['label']} | {d['falls']}/{d['episodes']} | {_f(b.get('falls'), '{}')}"
            f"{'/' + str(b['episodes']) if b else ''} | {_f(d['forward_speed_mps'], '{:.3f}')} | "
            f"{_f(b.get('forward_speed_mps'), '{:.3f}')} | {_f(d['uphill_speed_mps'], '{:.3f}')} | "
            f"{_f(d['roll_p95_rad'], '{:.3f}')} | {_f(d['pitch_p95_rad'], '{:.3f}')} | {_f(d['slip_ratio'], '{:.3f}')} | "
            f"{_f(b.get('slip_ratio'), '{:.3f}')} |")


def format_matrix(rows: list[dict], title: str) -> str:
    return "\n".join([title, "", HEADER, *(format_row(r) for r in rows)])
