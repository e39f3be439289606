"""The ground's values: each course by its documented recipe, the mixed course segment by segment, height_at at the
heightfield's edges, and the heightfield as MuJoCo loads it."""

from __future__ import annotations

import dataclasses
import hashlib
import math

import mujoco
import numpy as np
import pytest

from dog_common.robots import ROBOTS
from sim_bridge.terrain import (CELL_M, GROUND_LIFT_M, HALF_WIDTH_M, TAPER_M, X_MAX_M, X_MIN_M, Terrain, TerrainConfig,
                                generate_heights, grid_axes, grid_shape, model_xml, normalized_heights)

KINDS = ("flat", "bumps", "slope", "steps")


def taper(x: np.ndarray) -> np.ndarray:
    """The fade back to the plane over the last TAPER_M."""
    return np.clip((X_MAX_M - x) / TAPER_M, 0.0, 1.0)


def full_bumps(config: TerrainConfig, seed: int) -> np.ndarray:
    """The bumps of `seed` at full size from the heightfield's start: the bumps course with its flat start moved off
    the grid, the taper divided out (where it is not 0)."""
    x, _ = grid_axes()
    heights = generate_heights(dataclasses.replace(config, kind="bumps", start_flat_m=X_MIN_M + 1e-9), seed)
    keep = taper(x) > 0
    out = np.zeros_like(heights)
    out[:, keep] = heights[:, keep] / taper(x)[keep]
    return out


def stairs_profile(w: np.ndarray, per_flight: int, rise_m: float, run_m: float) -> np.ndarray:
    """per_flight steps up from w = 0, then down to level 0 at the flight's last run, each run_m deep; 0 outside."""
    out = np.zeros_like(w)
    for i, wi in enumerate(w):
        if 0.0 <= wi < 2 * per_flight * run_m:
            n = math.floor(wi / run_m)
            out[i] = rise_m * (n + 1 if n < per_flight else 2 * per_flight - n - 1)
    return out


def segment_profile(kind: str, v: np.ndarray, config: TerrainConfig, bumps: np.ndarray) -> np.ndarray:
    """Heights (rows, len(v)) of a mixed-course segment of `kind` at distances v into it (bumps: the full field)."""
    seg, d = config.mixed_segment_m, config.difficulty
    rows = grid_shape()[0]
    if kind == "flat":
        return np.zeros((rows, len(v)))
    if kind == "bumps":  # faded in and out over min(0.3 m, a quarter segment) at the segment's ends
        edge = min(0.3, seg / 4)
        return bumps * np.clip(np.minimum(v, seg - v) / edge, 0.0, 1.0)[None, :]
    if kind == "slope":  # up over half the segment, down over the other half
        tangent = math.tan(math.radians(config.slope_deg)) * d
        return np.broadcast_to(tangent * np.minimum(v, seg - v), (rows, len(v)))
    per_flight = min(config.steps_per_flight, max(1, math.floor(seg / (2 * config.step_run_m))))
    flight = 2 * per_flight * config.step_run_m
    profile = stairs_profile(v - (seg - flight) / 2, per_flight, config.step_rise_m * d, config.step_run_m)
    return np.broadcast_to(profile, (rows, len(v)))


def mixed_kinds(config: TerrainConfig, seed: int) -> list[str]:
    """The kind of each segment of the mixed course of `seed`, checked against its profile on every cell."""
    heights = generate_heights(config, seed)
    x, _ = grid_axes()
    u = x - config.start_flat_m
    assert np.all(heights[:, u < 0] == 0.0), "level ground up to start_flat_m"
    bumps = full_bumps(config, seed)
    kinds, seg = [], config.mixed_segment_m
    k = 0
    while k * seg < X_MAX_M - config.start_flat_m:
        inside = (u >= k * seg) & (u < (k + 1) * seg)
        v = u[inside] - k * seg
        actual = heights[:, inside]
        fits = [kind for kind in KINDS if np.allclose(actual, segment_profile(kind, v, config, bumps[:, inside])
                                                      * taper(x[inside])[None, :], rtol=0.0, atol=1e-12)]
        assert len(fits) >= 1, f"segment {k} at x = {config.start_flat_m + k * seg} m is none of {KINDS}"
        kinds.append(fits[0])
        k += 1
    assert k == math.ceil((X_MAX_M - config.start_flat_m) / seg)
    return kinds


@pytest.mark.parametrize("difficulty", [1.0, 0.5, 2.0])
def test_flat_ground_is_level_at_any_difficulty(difficulty):
    assert np.all(generate_heights(TerrainConfig(kind="flat", difficulty=difficulty), 3) == 0.0)
    assert Terrain(TerrainConfig(kind="flat"), np.ones(grid_shape())).height_at(5.0, 0.0) == 0.0


def test_grid_axes_span_the_heightfield_cell_by_cell():
    x, y = grid_axes()
    assert (x[0], x[-1], y[0], y[-1]) == (X_MIN_M, X_MAX_M, -HALF_WIDTH_M, HALF_WIDTH_M)
    np.testing.assert_allclose(np.diff(x), CELL_M, rtol=1e-9)
    np.testing.assert_allclose(np.diff(y), CELL_M, rtol=1e-9)
    assert grid_shape() == (len(y), len(x))


@pytest.mark.parametrize("seed", [0, 5])
def test_bumps_are_uniform_lattice_heights_interpolated_bilinearly(seed):
    config = TerrainConfig(kind="bumps", difficulty=0.5)
    bumps = full_bumps(config, seed)
    step = round(config.bump_spacing_m / CELL_M)  # 8 cells between lattice points
    x, _ = grid_axes()
    first = 3  # lattice columns from x = -2.4 m, where the bumps have grown in
    lattice = bumps[::step, first * step :: step][:, : int(np.count_nonzero(taper(x) == 1.0) // step) - first]
    height = config.bump_height_m * config.difficulty
    assert lattice.min() >= 0.0 and lattice.max() <= height
    assert lattice.mean() == pytest.approx(height / 2, rel=0.03)
    assert lattice.std() == pytest.approx(height / math.sqrt(12), rel=0.03)
    for i in range(0, lattice.shape[0] - 1, 7):
        for j in range(0, lattice.shape[1] - 1, 13):
            a, b, c, d = lattice[i, j], lattice[i, j + 1], lattice[i + 1, j], lattice[i + 1, j + 1]
            t = np.arange(step + 1) / step
            expect = (1 - t)[:, None] * ((1 - t)[None, :] * a + t[None, :] * b) + t[:, None] * (
                (1 - t)[None, :] * c + t[None, :] * d)
            cells = bumps[i * step : (i + 1) * step + 1, (first + j) * step : (first + j + 1) * step + 1]
            np.testing.assert_allclose(cells, expect, rtol=0.0, atol=1e-12)


def test_bumps_grow_in_over_half_a_metre_after_the_flat_start():
    config = TerrainConfig(kind="bumps")
    x, _ = grid_axes()
    heights, bumps = generate_heights(config, 2), full_bumps(config, 2)
    u = x - config.start_flat_m
    np.testing.assert_allclose(heights, bumps * np.clip(u / 0.5, 0.0, 1.0)[None, :] * taper(x)[None, :],
                               rtol=0.0, atol=1e-12)
    assert heights[:, (u > 0.1) & (u < 0.4)].max() > 0.0


@pytest.mark.parametrize("segment_m, run_m, start_m", [(4.0, 0.4, 1.0), (1.0, 0.4, 1.0), (5.0, 0.5, 1.0),
                                                       (2.0, 0.4, 0.3)])
@pytest.mark.parametrize("difficulty", [1.0, 0.5])
def test_each_mixed_segment_is_one_course_that_starts_and_ends_level(segment_m, run_m, start_m, difficulty):
    config = TerrainConfig(kind="mixed", difficulty=difficulty, mixed_segment_m=segment_m, step_run_m=run_m,
                           start_flat_m=start_m)
    seen = set()
    for seed in range(4):
        seen.update(mixed_kinds(config, seed))
    assert seen == set(KINDS), "every kind appears within a few seeds"


def test_the_mixed_course_changes_with_the_seed_in_its_order_of_segments():
    config = TerrainConfig(kind="mixed")
    orders = {tuple(mixed_kinds(config, seed)) for seed in range(3)}
    assert len(orders) == 3


# sha256 of the float64 heights: the ground a seed gave when the shipped figures were measured on it (the same digests
# come from the code of the release before the packages were split).
GROUNDS = {("bumps", 0): "88cc646420835f5e4b73babec0d1ef9e15b80339075a876c1a3107536d98e321",
           ("mixed", 7): "d65dc18426824011b8ef0b33f2b016d782db629b952e948c3d17e8ff9e6f08f6"}


@pytest.mark.parametrize("kind, seed", list(GROUNDS))
def test_a_seed_gives_the_ground_it_gave_when_the_shipped_figures_were_measured(kind, seed):
    heights = generate_heights(TerrainConfig(kind=kind), seed)
    assert heights.dtype == np.float64
    assert hashlib.sha256(heights.tobytes()).hexdigest() == GROUNDS[(kind, seed)]


def sloped_terrain() -> Terrain:
    """A terrain whose heights rise 1 mm a column and 2 mm a row: height_at is exactly linear on it."""
    rows, cols = grid_shape()
    heights = 0.001 * np.arange(cols)[None, :] + 0.002 * np.arange(rows)[:, None]
    return Terrain(TerrainConfig(kind="bumps"), heights)


EDGES = [(X_MIN_M, 0.0), (X_MIN_M + CELL_M / 2, 0.0), (X_MAX_M, 0.0), (X_MAX_M - CELL_M / 2, 0.0), (0.0, -HALF_WIDTH_M),
         (0.0, -HALF_WIDTH_M + CELL_M / 2), (0.0, HALF_WIDTH_M), (0.0, HALF_WIDTH_M - CELL_M / 2), (X_MAX_M, HALF_WIDTH_M)]


@pytest.mark.parametrize("x_m, y_m", EDGES)
def test_height_at_is_bilinear_up_to_the_heightfield_edges(x_m, y_m):
    fx, fy = (x_m - X_MIN_M) / CELL_M, (y_m + HALF_WIDTH_M) / CELL_M
    assert sloped_terrain().height_at(x_m, y_m) == pytest.approx(0.001 * fx + 0.002 * fy + GROUND_LIFT_M, abs=1e-9)


@pytest.mark.parametrize("x_m, y_m", [(X_MIN_M - CELL_M / 2, 0.0), (X_MAX_M + CELL_M / 2, 0.0),
                                      (0.0, -HALF_WIDTH_M - CELL_M / 2), (0.0, HALF_WIDTH_M + CELL_M / 2)])
def test_height_at_is_the_plane_just_outside_the_heightfield(x_m, y_m):
    assert sloped_terrain().height_at(x_m, y_m) == 0.0


def test_normalized_heights_are_float32_fractions_of_the_elevation_clipped_to_it():
    rows, cols = grid_shape()
    heights = np.zeros((rows, cols))
    heights[0, :4] = -0.05, 0.02, 0.04, 0.09
    out = normalized_heights(Terrain(TerrainConfig(kind="bumps"), heights), 0.04)
    assert out.dtype == np.float32 and out.shape == (rows * cols,)
    np.testing.assert_array_equal(out[:4], np.float32([0.0, 0.5, 1.0, 1.0]))
    assert normalized_heights(Terrain(TerrainConfig(kind="bumps"), heights), 0.0)[2] == 1.0  # a 1 mm range at least


def test_a_model_with_its_sections_in_two_parts_takes_one_heightfield():
    base = ROBOTS["bionic_dog"].model_file.read_text()
    split = base.replace("</mujoco>", "  <asset>\n  </asset>\n  <worldbody>\n  </worldbody>\n</mujoco>")
    model = mujoco.MjModel.from_xml_string(model_xml(split, TerrainConfig(kind="bumps")))
    assert model.nhfield == 1
    assert [mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_GEOM, g) for g in range(model.ngeom)].count("terrain") == 1
    assert model_xml(split, TerrainConfig(kind="flat")) == split


@pytest.mark.parametrize("drop", ["</asset>", "<worldbody>"])
def test_a_model_without_an_asset_section_or_a_worldbody_is_refused(drop):
    base = ROBOTS["bionic_dog"].model_file.read_text()
    broken = base.replace(drop, "<!-- gone -->")
    refusal = r"^the model needs an <asset> section and a <worldbody> to take a heightfield$"
    with pytest.raises(ValueError, match=refusal):
        model_xml(broken, TerrainConfig(kind="bumps"))


def test_the_last_cells_interpolate_between_their_own_corners():
    rows, cols = grid_shape()
    heights = np.zeros((rows, cols))
    heights[:, -1] = 0.01  # a kink: the last column alone raised, then the last row
    ridge = Terrain(TerrainConfig(kind="bumps"), heights)
    assert ridge.height_at(X_MAX_M - CELL_M / 2, 0.0) == pytest.approx(0.005 + GROUND_LIFT_M, abs=1e-12)
    heights = np.zeros((rows, cols))
    heights[-1, :] = 0.01
    edge = Terrain(TerrainConfig(kind="bumps"), heights)
    assert edge.height_at(0.0, HALF_WIDTH_M - CELL_M / 2) == pytest.approx(0.005 + GROUND_LIFT_M, abs=1e-12)
