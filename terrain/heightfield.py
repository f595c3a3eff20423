"""Sinusoidal height fields: the analytic formula, its grid, and its mesh.

The paper's skate-to-goal terrain is "smooth, sinusoidal" with amplitude A and
period P in both x and y, shifted by (dx, dy) per episode. The one formula,
used by the grid generator, by the backends' per-environment shift and scale,
and by every test, is

    h(x, y) = A/2 * ( sin(2 pi (x - dx) / P + px) + sin(2 pi (y - dy) / P + py) )

so |h| <= A everywhere (each sine contributes at most A/2), and the peak-to-peak
height is 2A. The phase (px, py) is what makes terrains of one family differ.

Engines do not see the formula: they see the grid, triangulated. Each grid cell
[x0, x0+dx] x [y0, y0+dy] is cut along the diagonal from (x0, y0) to
(x0+dx, y0+dy) into two triangles, which is how MuJoCo's height field splits a
cell; :func:`interpolate_height` and :func:`terrain_mesh` use the same split,
so the mesh, the interpolation and the engine describe one surface.
"""
from __future__ import annotations

import math
from typing import Sequence

import numpy as np
import trimesh

from skatesim import validation as v
from skatesim.description import DescriptionError, Terrain

# Region the skate-to-goal task uses (start (0, 0), goal (5, 0), with room to
# stray), and the margin added around it for the per-episode shift in [-1, 1] m.
TASK_X = (-3.0, 9.0)
TASK_Y = (-5.0, 5.0)
SHIFT_MARGIN = 1.0
DEFAULT_X_RANGE = (TASK_X[0] - SHIFT_MARGIN, TASK_X[1] + SHIFT_MARGIN)
DEFAULT_Y_RANGE = (TASK_Y[0] - SHIFT_MARGIN, TASK_Y[1] + SHIFT_MARGIN)
DEFAULT_PERIOD = 2 * math.pi
SINUSOID = "sinusoid"
# A grid must resolve the sinusoid (at least this many points per period) and
# fit in memory (at most this many points: 32 MB of float64 heights).
MIN_POINTS_PER_PERIOD = 4
MAX_GRID_POINTS = 4_000_000


def _number(where: str, name: str, value, **bounds) -> float:
    return v.number(where, name, value, error=DescriptionError, kind="argument", **bounds)


def _pair(where: str, name: str, value, ordered: bool = False) -> tuple[float, float]:
    if ordered:
        return v.interval(where, name, value, strict=True, error=DescriptionError, kind="argument")
    return v.vector(where, name, value, 2, error=DescriptionError, kind="argument")


def sinusoid_height(x, y, amplitude: float, period: float = DEFAULT_PERIOD,
                    phase: Sequence[float] = (0.0, 0.0),
                    shift: Sequence[float] = (0.0, 0.0)) -> np.ndarray:
    """The analytic terrain height at (x, y) (arrays broadcast together).

    h = A/2 * (sin(2 pi (x - dx)/P + px) + sin(2 pi (y - dy)/P + py)), hence
    |h| <= A. ``shift`` = (dx, dy) moves the whole terrain by +dx, +dy, which
    is what a backend's per-environment shift does to the grid.
    """
    where = "sinusoid_height"
    a = _number(where, "amplitude", amplitude, minimum=0)
    p = _number(where, "period", period, minimum=0, open_min=True)
    px, py = _pair(where, "phase", phase)
    sx, sy = _pair(where, "shift", shift)
    k = 2 * math.pi / p
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    return 0.5 * a * (np.sin(k * (x - sx) + px) + np.sin(k * (y - sy) + py))


def grid_points(x_range: Sequence[float], y_range: Sequence[float], spacing: float) -> int:
    """How many grid points :func:`sinusoid_heightfield` makes for these ranges and spacing."""
    nx, ny = (max(int(math.ceil((hi - lo) / spacing - 1e-9)) + 1, 2) for lo, hi in (x_range, y_range))
    return nx * ny


def _axis(where: str, name: str, lo: float, hi: float, spacing: float) -> np.ndarray:
    """Grid coordinates from ``lo`` with exactly ``spacing`` between them,
    reaching at least ``hi`` (the range is extended, never cut, so the
    requested region is always covered)."""
    n = int(math.ceil((hi - lo) / spacing - 1e-9)) + 1
    if n > 20001:
        raise DescriptionError(f"{where}: argument '{name}' = {(lo, hi)!r} at spacing {spacing} "
                               f"needs {n} grid points (more than 20001)")
    return lo + spacing * np.arange(max(n, 2))


def sinusoid_heightfield(amplitude: float, period: float = DEFAULT_PERIOD, seed: int | None = None,
                         x_range: Sequence[float] = DEFAULT_X_RANGE,
                         y_range: Sequence[float] = DEFAULT_Y_RANGE,
                         spacing: float = 0.1, friction: float = 1.0) -> Terrain:
    """A sinusoid terrain sampled on a grid with ``spacing`` (m) in x and y.

    The phase is drawn uniformly in [0, 2 pi)^2 from
    ``numpy.random.default_rng(seed)``, so one seed always gives the same
    heights; ``seed=None`` means phase (0, 0) (deterministic, not random).
    The default ranges are the task region x in [-3, 9], y in [-5, 5] plus a
    1 m margin for the per-environment shift. If a range is not a multiple of
    ``spacing`` its upper end is extended to the next grid line.
    """
    where = "sinusoid_heightfield"
    a = _number(where, "amplitude", amplitude, minimum=0)
    p = _number(where, "period", period, minimum=0, open_min=True)
    h_step = _number(where, "spacing", spacing, minimum=0, open_min=True, maximum=p / MIN_POINTS_PER_PERIOD)
    mu = _number(where, "friction", friction, minimum=0, open_min=True)
    xr = _pair(where, "x_range", x_range, ordered=True)
    yr = _pair(where, "y_range", y_range, ordered=True)
    points = grid_points(xr, yr, h_step)
    if points > MAX_GRID_POINTS:
        v.fail(where, "spacing", spacing, f"makes a grid of {points:,} points over x {xr}, y {yr} "
               f"(at most {MAX_GRID_POINTS:,})", DescriptionError, "argument")
    if seed is None:
        phase = (0.0, 0.0)
    else:
        seed = v.integer(where, "seed", seed, minimum=0, error=DescriptionError, kind="argument")
        px, py = np.random.default_rng(seed).uniform(0.0, 2 * math.pi, size=2)
        phase = (float(px), float(py))
    xs = _axis(where, "x_range", *xr, h_step)
    ys = _axis(where, "y_range", *yr, h_step)
    heights = sinusoid_height(xs[None, :], ys[:, None], a, p, phase)  # rows: y, columns: x
    return Terrain(heights=heights, x_range=(float(xs[0]), float(xs[-1])),
                   y_range=(float(ys[0]), float(ys[-1])), friction=mu, kind=SINUSOID,
                   amplitude=a, period=p, phase=phase, seed=seed)


def terrain_of_amplitude(amplitude: float, seed: int = 0, **kwargs) -> Terrain:
    """Flat ground for amplitude 0, else the seeded sinusoid (:func:`sinusoid_heightfield`,
    ``kwargs`` passed on): what a command given "an amplitude in m" builds. A non-finite or
    negative amplitude is refused (DescriptionError naming it), never read as flat ground."""
    a = _number("terrain_of_amplitude", "amplitude", amplitude, minimum=0)
    if a == 0:
        return flat_terrain(kwargs.get("friction", 1.0))
    return sinusoid_heightfield(a, seed=seed, **kwargs)


def flat_terrain(friction: float = 1.0) -> Terrain:
    """Flat ground at z = 0 (no grid: backends use an infinite plane)."""
    return Terrain(heights=None, friction=_number("flat_terrain", "friction", friction, minimum=0, open_min=True),
                   kind="flat")


def grid_coordinates(terrain: Terrain) -> tuple[np.ndarray, np.ndarray]:
    """The x of every column and the y of every row of the terrain's grid."""
    if terrain.heights is None:
        raise DescriptionError("grid_coordinates: argument 'terrain' is flat (heights is None) and has no grid")
    nrow, ncol = terrain.heights.shape
    return (np.linspace(*terrain.x_range, ncol), np.linspace(*terrain.y_range, nrow))


def analytic_height(terrain: Terrain, x, y, shift: Sequence[float] = (0.0, 0.0),
                    amplitude_scale: float = 1.0) -> np.ndarray:
    """The formula this terrain was sampled from, optionally shifted and
    scaled as a backend does per environment (flat ground: zeros)."""
    if terrain.kind == "flat":
        return np.zeros(np.broadcast(np.asarray(x), np.asarray(y)).shape)
    if terrain.kind != SINUSOID:
        raise DescriptionError(f"analytic_height: terrain kind {terrain.kind!r} has no analytic formula")
    scale = _number("analytic_height", "amplitude_scale", amplitude_scale, minimum=0)
    return sinusoid_height(x, y, terrain.amplitude * scale, terrain.period, terrain.phase, shift)


def interpolate_height(terrain: Terrain, x, y) -> np.ndarray:
    """Height of the triangulated grid at (x, y): what an engine's ray or
    contact sees (cells split along the (x0, y0)-(x0+dx, y0+dy) diagonal).
    Points outside the grid give NaN; flat terrain gives zeros."""
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    x, y = np.broadcast_arrays(x, y)
    if terrain.heights is None:
        return np.zeros(x.shape)
    h = terrain.heights
    nrow, ncol = h.shape
    dx, dy = terrain.spacing
    fx = (x - terrain.x_range[0]) / dx
    fy = (y - terrain.y_range[0]) / dy
    inside = (fx >= -1e-9) & (fx <= ncol - 1 + 1e-9) & (fy >= -1e-9) & (fy <= nrow - 1 + 1e-9)
    c = np.clip(np.floor(np.nan_to_num(fx)), 0, ncol - 2).astype(int)
    r = np.clip(np.floor(np.nan_to_num(fy)), 0, nrow - 2).astype(int)
    u = np.clip(fx - c, 0.0, 1.0)
    v = np.clip(fy - r, 0.0, 1.0)
    h00, h10 = h[r, c], h[r, c + 1]
    h01, h11 = h[r + 1, c], h[r + 1, c + 1]
    lower = u >= v  # triangle (0,0), (1,0), (1,1)
    out = np.where(lower, h00 + u * (h10 - h00) + v * (h11 - h10),
                   h00 + v * (h01 - h00) + u * (h11 - h01))
    return np.where(inside, out, np.nan)


def interpolation_bound(terrain: Terrain, amplitude_scale: float = 1.0) -> float:
    """A true upper bound (m) on |triangulated grid - analytic formula|.

    For linear interpolation over a right triangle with legs dx, dy of a
    separable function h = f(x) + g(y) (the sinusoid is one: h_xy = 0), the
    interpolant of f on either triangle of a cell is exactly f's 1-D linear
    interpolant in x (two of the three vertices share an x), and likewise for
    g in y. The 1-D linear interpolation error is at most s^2 / 8 * max|f''|,
    hence

        |err| <= (dx^2 * max|h_xx| + dy^2 * max|h_yy|) / 8
               = (A/2) * (2 pi / P)^2 * (dx^2 + dy^2) / 8,

    with A the amplitude times ``amplitude_scale``. Flat ground: 0.
    """
    if terrain.kind == "flat" or terrain.heights is None:
        return 0.0
    if terrain.kind != SINUSOID:
        raise DescriptionError(f"interpolation_bound: terrain kind {terrain.kind!r} has no analytic formula to bound")
    scale = _number("interpolation_bound", "amplitude_scale", amplitude_scale, minimum=0)
    dx, dy = terrain.spacing
    curvature = 0.5 * terrain.amplitude * scale * (2 * math.pi / terrain.period) ** 2  # max|h_xx| = max|h_yy|
    return curvature * (dx * dx + dy * dy) / 8.0


def terrain_mesh(terrain: Terrain) -> trimesh.Trimesh:
    """The grid as a triangle surface (one vertex per grid point, two
    upward-facing triangles per cell, split as the engines split it).
    Flat terrain: two triangles spanning its x and y ranges at z = 0."""
    if terrain.heights is None:
        (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
        vertices = np.array([[x0, y0, 0.0], [x1, y0, 0.0], [x1, y1, 0.0], [x0, y1, 0.0]])
        return trimesh.Trimesh(vertices, np.array([[0, 1, 2], [0, 2, 3]]), process=False)
    xs, ys = grid_coordinates(terrain)
    nrow, ncol = terrain.heights.shape
    gx, gy = np.meshgrid(xs, ys)  # (nrow, ncol), row i at ys[i]
    vertices = np.column_stack([gx.ravel(), gy.ravel(), terrain.heights.ravel()])
    idx = np.arange(nrow * ncol).reshape(nrow, ncol)
    v00, v10 = idx[:-1, :-1].ravel(), idx[:-1, 1:].ravel()
    v01, v11 = idx[1:, :-1].ravel(), idx[1:, 1:].ravel()
    faces = np.concatenate([np.column_stack([v00, v10, v11]), np.column_stack([v00, v11, v01])])
    return trimesh.Trimesh(vertices, faces, process=False)
