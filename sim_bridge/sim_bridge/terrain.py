"""Ground the dog walks on: a MuJoCo heightfield generated per seed (bumps, slopes, steps, mixed); no ROS.

The heightfield spans x ∈ [X_MIN_M, X_MAX_M] and y ∈ [−HALF_WIDTH_M, HALF_WIDTH_M] on square cells of CELL_M and lies
GROUND_LIFT_M above the model's floor plane, which stays the ground outside it. Heights are 0 up to x = start_flat_m
(the dog starts on level ground) and taper back to 0 over the last TAPER_M.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

TERRAINS = ("flat", "bumps", "slope", "steps", "mixed")
"""flat is the model's plane alone; the others add the heightfield."""

X_MIN_M = -3.0
X_MAX_M = 57.0
HALF_WIDTH_M = 3.0
CELL_M = 0.025
"""Heightfield resolution: one toe (radius 2.5 cm) spans about two cells."""
GROUND_LIFT_M = 0.001
"""The heightfield floats this far above the plane, so that toes never touch both at once."""
TAPER_M = 1.0
BUMPS_RAMP_IN_M = 0.5
"""bumps grow from 0 to full size over this length after start_flat_m."""
HFIELD_NAME = "terrain"
GEOM_NAME = "terrain"
_MIXED_KINDS = ("flat", "bumps", "slope", "steps")


@dataclass(frozen=True)
class TerrainConfig:
    """Which ground and how rough; `difficulty` scales every feature size (0 = level, 1 = the sizes below)."""

    kind: str = "flat"
    """flat, bumps (random smooth bumps up to bump_height_m), slope (up and down at slope_deg), steps (up and down
    flights of step_rise_m × step_run_m) or mixed (segments of each, in a seeded order)."""
    difficulty: float = 1.0
    """Scale of the feature sizes: heights and slope tangent are multiplied by it (0 = level ground)."""
    bump_height_m: float = 0.04
    """bumps: the highest bump at difficulty 1 (heights drawn uniformly in [0, this] on a lattice)."""
    bump_spacing_m: float = 0.2
    """bumps: lattice spacing of the drawn heights, interpolated bilinearly in between."""
    slope_deg: float = 8.0
    """slope: incline of the up and down ramps at difficulty 1."""
    slope_length_m: float = 3.0
    """slope: horizontal length of each ramp (up, then down, repeated)."""
    step_rise_m: float = 0.04
    """steps: height of one step at difficulty 1."""
    step_run_m: float = 0.4
    """steps: depth of one step."""
    steps_per_flight: int = 4
    """steps: steps up, then as many down, repeated."""
    start_flat_m: float = 1.0
    """Level ground from the heightfield's start to this x, where the dog stands at reset."""
    mixed_segment_m: float = 4.0
    """mixed: length of each segment (each kind starts and ends at height 0)."""

    def __post_init__(self) -> None:
        if self.kind not in TERRAINS:
            raise ValueError(f"terrain must be one of {TERRAINS}, got {self.kind!r}")
        if not (math.isfinite(self.difficulty) and 0.0 <= self.difficulty <= 3.0):
            raise ValueError(f"terrain_difficulty must lie in [0, 3], got {self.difficulty!r}")
        for name in ("bump_height_m", "bump_spacing_m", "slope_length_m", "step_rise_m", "step_run_m", "mixed_segment_m"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {value!r}")
        if not (math.isfinite(self.slope_deg) and 0 < self.slope_deg < 30):
            raise ValueError(f"slope_deg must lie in (0, 30), got {self.slope_deg!r}")
        if self.steps_per_flight < 1:
            raise ValueError(f"steps_per_flight must be >= 1, got {self.steps_per_flight!r}")
        if not (math.isfinite(self.start_flat_m) and X_MIN_M < self.start_flat_m < X_MAX_M - TAPER_M):
            raise ValueError(f"start_flat_m must lie in ({X_MIN_M}, {X_MAX_M - TAPER_M}), got {self.start_flat_m!r}")

    @property
    def rough(self) -> bool:
        """Whether the model needs the heightfield."""
        return self.kind != "flat"

    @property
    def max_height_m(self) -> float:
        """The highest point any seed can produce (the heightfield's elevation range), lift excluded."""
        d = self.difficulty
        slope = math.tan(math.radians(self.slope_deg)) * d
        tops = {"flat": 0.0, "bumps": self.bump_height_m * d, "slope": slope * self.slope_length_m,
                "steps": self.step_rise_m * d * self.steps_per_flight}
        tops["mixed"] = max(self.bump_height_m * d, slope * self.mixed_segment_m / 2,
                            self.step_rise_m * d * min(self.steps_per_flight, _steps_fitting(self, self.mixed_segment_m)))
        return tops[self.kind]


def grid_shape() -> tuple[int, int]:
    """(rows along y, columns along x) of the heightfield."""
    return round(2 * HALF_WIDTH_M / CELL_M) + 1, round((X_MAX_M - X_MIN_M) / CELL_M) + 1


def grid_axes() -> tuple[np.ndarray, np.ndarray]:
    """x of each column and y of each row (m)."""
    rows, cols = grid_shape()
    return np.linspace(X_MIN_M, X_MAX_M, cols), np.linspace(-HALF_WIDTH_M, HALF_WIDTH_M, rows)


def _steps_fitting(config: TerrainConfig, length_m: float) -> int:
    return max(1, int(length_m / (2 * config.step_run_m)))


def _ramp(x: np.ndarray, length_m: float, tangent: float) -> np.ndarray:
    """Up for length_m, down for length_m, repeated, from x = 0."""
    phase = np.mod(x, 2 * length_m)
    return tangent * np.where(phase < length_m, phase, 2 * length_m - phase)


def _stairs(x: np.ndarray, config: TerrainConfig, rise_m: float, per_flight: int) -> np.ndarray:
    """per_flight steps up, then per_flight down, repeated, from x = 0."""
    n = np.floor(x / config.step_run_m).astype(np.int64)
    phase = np.mod(n, 2 * per_flight)
    level = np.where(phase < per_flight, phase + 1, 2 * per_flight - phase - 1)
    return rise_m * np.where(x >= 0, level, 0)


def _bumps(x: np.ndarray, y: np.ndarray, config: TerrainConfig, height_m: float, rng: np.random.Generator) -> np.ndarray:
    """Heights uniform in [0, height_m] on a lattice of bump_spacing_m, bilinear in between (rows y, columns x)."""
    s = config.bump_spacing_m
    lx = np.arange(X_MIN_M, X_MAX_M + s, s)
    ly = np.arange(-HALF_WIDTH_M, HALF_WIDTH_M + s, s)
    lattice = rng.uniform(0.0, height_m, (len(ly), len(lx)))
    fx, fy = (x - X_MIN_M) / s, (y + HALF_WIDTH_M) / s
    ix, iy = np.minimum(fx.astype(np.int64), len(lx) - 2), np.minimum(fy.astype(np.int64), len(ly) - 2)
    tx, ty = (fx - ix)[None, :], (fy - iy)[:, None]
    a, b = lattice[iy][:, ix], lattice[iy][:, ix + 1]
    c, d = lattice[iy + 1][:, ix], lattice[iy + 1][:, ix + 1]
    return (1 - ty) * ((1 - tx) * a + tx * b) + ty * ((1 - tx) * c + tx * d)


def generate_heights(config: TerrainConfig, seed: int) -> np.ndarray:
    """Ground heights (m, above the plane, lift excluded) on the grid: rows along y, columns along x."""
    rows, cols = grid_shape()
    x, y = grid_axes()
    if not config.rough or config.difficulty == 0.0:
        return np.zeros((rows, cols))
    rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x7E44]))
    d = config.difficulty
    tangent = math.tan(math.radians(config.slope_deg)) * d
    u = x - config.start_flat_m
    if config.kind == "bumps":
        heights = _bumps(x, y, config, config.bump_height_m * d, rng) * np.clip(u / BUMPS_RAMP_IN_M, 0.0, 1.0)[None, :]
    elif config.kind == "slope":
        heights = np.broadcast_to(_ramp(u, config.slope_length_m, tangent), (rows, cols))
    elif config.kind == "steps":
        heights = np.broadcast_to(_stairs(u, config, config.step_rise_m * d, config.steps_per_flight), (rows, cols))
    else:
        heights = np.zeros((rows, cols))
        seg = config.mixed_segment_m
        bumps = _bumps(x, y, config, config.bump_height_m * d, rng)
        per_flight = min(config.steps_per_flight, _steps_fitting(config, seg))
        edge = min(0.3, seg / 4)
        for start in np.arange(0.0, X_MAX_M - config.start_flat_m, seg):
            inside = (u >= start) & (u < start + seg)
            kind = _MIXED_KINDS[int(rng.integers(len(_MIXED_KINDS)))]
            v = u[inside] - start
            if kind == "bumps":
                window = np.clip(np.minimum(v, seg - v) / edge, 0.0, 1.0)
                heights[:, inside] = bumps[:, inside] * window
            elif kind == "slope":
                heights[:, inside] = _ramp(v, seg / 2, tangent)
            elif kind == "steps":
                flight_m = 2 * per_flight * config.step_run_m
                w = v - (seg - flight_m) / 2
                heights[:, inside] = _stairs(w, config, config.step_rise_m * d, per_flight) * (w < flight_m)
    heights = np.array(heights, dtype=np.float64)
    heights[:, u < 0] = 0.0
    taper = np.clip((X_MAX_M - x) / TAPER_M, 0.0, 1.0)
    return heights * taper[None, :]


class Terrain:
    """One generated ground: its heights, and the ground height under any point."""

    def __init__(self, config: TerrainConfig, heights_m: np.ndarray | None = None) -> None:
        self.config = config
        self.heights_m = np.zeros(grid_shape()) if heights_m is None else heights_m
        self.lift_m = GROUND_LIFT_M if config.rough else 0.0

    @classmethod
    def generate(cls, config: TerrainConfig, seed: int) -> "Terrain":
        return cls(config, generate_heights(config, seed))

    def height_at(self, x_m: float, y_m: float) -> float:
        """Ground height (m, world z) under (x, y): the heightfield's bilinear height inside it, the plane (0) outside."""
        if not self.config.rough:
            return 0.0
        fx, fy = (x_m - X_MIN_M) / CELL_M, (y_m + HALF_WIDTH_M) / CELL_M
        rows, cols = self.heights_m.shape
        if not (0.0 <= fx <= cols - 1 and 0.0 <= fy <= rows - 1):
            return 0.0
        ix, iy = min(int(fx), cols - 2), min(int(fy), rows - 2)
        tx, ty = fx - ix, fy - iy
        h = self.heights_m
        low = (1 - tx) * h[iy, ix] + tx * h[iy, ix + 1]
        high = (1 - tx) * h[iy + 1, ix] + tx * h[iy + 1, ix + 1]
        return float((1 - ty) * low + ty * high) + self.lift_m

    def slope_along_x(self, x_m: float, y_m: float, dx_m: float = 0.1) -> float:
        """d(ground height)/dx under (x, y), by a central difference over ±dx_m."""
        return (self.height_at(x_m + dx_m, y_m) - self.height_at(x_m - dx_m, y_m)) / (2 * dx_m)


def heightfield_xml(config: TerrainConfig) -> tuple[str, str]:
    """(asset element, worldbody geom element) that add the heightfield of `config` to the dog's MJCF."""
    rows, cols = grid_shape()
    half_x = (X_MAX_M - X_MIN_M) / 2
    elevation = max(config.max_height_m, 1e-3)
    asset = (f'<hfield name="{HFIELD_NAME}" nrow="{rows}" ncol="{cols}" '
             f'size="{half_x} {HALF_WIDTH_M} {elevation} 0.1"/>')
    geom = (f'<geom name="{GEOM_NAME}" type="hfield" hfield="{HFIELD_NAME}" pos="{X_MIN_M + half_x} 0 {GROUND_LIFT_M}" '
            'material="grid" contype="1" conaffinity="1" friction="1.0 0.02 0.01"/>')
    return asset, geom


def model_xml(base_xml: str, config: TerrainConfig) -> str:
    """The dog's MJCF text with the heightfield of `config` added (unchanged for flat ground)."""
    if not config.rough:
        return base_xml
    asset, geom = heightfield_xml(config)
    if "</asset>" not in base_xml or "<worldbody>" not in base_xml:
        raise ValueError("the model needs an <asset> section and a <worldbody> to take a heightfield")
    return base_xml.replace("</asset>", f"  {asset}\n  </asset>", 1).replace("<worldbody>", f"<worldbody>\n    {geom}", 1)


def normalized_heights(terrain: Terrain, max_height_m: float) -> np.ndarray:
    """The heights as MuJoCo's hfield_data wants them: float32 in [0, 1] of the model's elevation range
    (heightfield_xml's, from `max_height_m`), row-major."""
    elevation = max(max_height_m, 1e-3)
    return np.clip(terrain.heights_m / elevation, 0.0, 1.0).astype(np.float32).ravel()
