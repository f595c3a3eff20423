"""The terrain (a height grid and the metadata that made it) and the scene: a robot on a
terrain with the physics step, decimation, gravity and contact options."""
from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from skatesim import validation as v
from skatesim.description.robot import DescriptionError, Robot

_fail = functools.partial(v.fail, error=DescriptionError)
_vec = functools.partial(v.vector, error=DescriptionError)
# |height| past this is not terrain but a unit or data error (engines put such a
# robot at -0.03 m or 1e30 m, never the same)
MAX_TERRAIN_HEIGHT = 1000.0  # m


@dataclass(frozen=True)
class Terrain:
    """A height grid plus the metadata that made it.

    ``heights[i, j]`` is the ground height (m) at
    x = x_min + j * dx, y = y_min + i * dy (rows run from -y to +y, columns
    from -x to +x). A terrain with ``heights is None`` is flat ground at z=0.
    """

    heights: np.ndarray | None = None
    x_range: tuple[float, float] = (-4.0, 10.0)
    y_range: tuple[float, float] = (-6.0, 6.0)
    friction: float = 1.0
    # Metadata (what generated it), stored with every terrain set.
    kind: str = "flat"
    amplitude: float = 0.0
    period: float = 2 * math.pi
    phase: tuple[float, float] = (0.0, 0.0)
    seed: int | None = None

    def __post_init__(self):
        where = "Terrain"
        object.__setattr__(self, "phase", _vec(where, "phase", self.phase, 2))
        if self.seed is not None:
            object.__setattr__(self, "seed", v.integer(where, "seed", self.seed, minimum=0, error=DescriptionError))
        if not (math.isfinite(self.friction) and self.friction > 0):
            _fail(where, "friction", self.friction, "must be positive")
        if not (math.isfinite(self.period) and self.period > 0):
            _fail(where, "period", self.period, "must be positive")
        if not (math.isfinite(self.amplitude) and self.amplitude >= 0):
            _fail(where, "amplitude", self.amplitude, "must be >= 0")
        for f in ("x_range", "y_range"):
            lo, hi = _vec(where, f, getattr(self, f), 2)
            if not lo < hi:
                _fail(where, f, getattr(self, f), "must be (low, high) with low < high")
            object.__setattr__(self, f, (lo, hi))
        if self.heights is not None:
            h = np.asarray(self.heights, dtype=float)
            if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
                _fail(where, "heights", f"array of shape {h.shape}",
                      "must be a 2-D grid of at least 2 x 2 (empty terrain grid)")
            bad = ~np.isfinite(h)
            if bad.any():
                i, j = np.argwhere(bad)[0]
                _fail(where, f"heights[{i}, {j}]", h[i, j], "must be finite")
            high = np.abs(h) > MAX_TERRAIN_HEIGHT
            if high.any():
                i, j = np.argwhere(high)[0]
                _fail(where, f"heights[{i}, {j}]", h[i, j], f"must be within +-{MAX_TERRAIN_HEIGHT:g} m")
            h.setflags(write=False)
            object.__setattr__(self, "heights", h)

    @property
    def is_flat(self) -> bool:
        """True for flat ground at z=0 (no height grid)."""
        return self.heights is None

    @property
    def spacing(self) -> tuple[float, float]:
        """Grid spacing (dx, dy)."""
        assert self.heights is not None
        nrow, ncol = self.heights.shape
        return ((self.x_range[1] - self.x_range[0]) / (ncol - 1),
                (self.y_range[1] - self.y_range[0]) / (nrow - 1))


@dataclass(frozen=True)
class ContactOptions:
    """Contact model settings shared by both engines."""
    # MuJoCo's friction cone and impedance ratio; PyBullet uses its own solver
    # with the same friction coefficients (the one inherent difference).
    cone: str = "elliptic"
    impratio: float = 10.0
    condim: int = 3
    rolling_friction: float = 0.0  # kept 0: rolling friction brakes a passive wheel

    def __post_init__(self):
        if self.cone not in ("elliptic", "pyramidal"):
            _fail("ContactOptions", "cone", self.cone, "must be 'elliptic' or 'pyramidal'")
        if self.condim not in (1, 3, 4, 6):
            _fail("ContactOptions", "condim", self.condim, "must be 1, 3, 4 or 6")
        if not (self.impratio >= 1):
            _fail("ContactOptions", "impratio", self.impratio, "must be >= 1")


@dataclass(frozen=True)
class Scene:
    """A robot on a terrain with the physics step, control decimation, gravity and contact model."""
    robot: Robot
    terrain: Terrain = field(default_factory=Terrain)
    dt: float = 0.002  # physics step (s)
    decimation: int = 10  # physics steps per control step
    gravity: tuple[float, float, float] = (0.0, 0.0, -9.81)
    contact: ContactOptions = field(default_factory=ContactOptions)

    def __post_init__(self):
        where = "Scene"
        if not (math.isfinite(self.dt) and 0 < self.dt <= 0.05):
            _fail(where, "dt", self.dt, "must be in (0, 0.05] s")
        if not (isinstance(self.decimation, int) and self.decimation >= 1):
            _fail(where, "decimation", self.decimation, "must be an integer >= 1")
        object.__setattr__(self, "gravity", _vec(where, "gravity", self.gravity, 3))

    @property
    def control_dt(self) -> float:
        """Control period (s): physics step times decimation."""
        return self.dt * self.decimation
