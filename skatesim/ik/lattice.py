"""The action lattice: the box of skate offsets, its integer coordinates, and
the IK table over it (one connected solution family, swept out from nominal)."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from skatesim.arrays import array_namespace
from skatesim.description import Robot
from skatesim.ik.chain import task_error
from skatesim.ik.solver import SkateIK

DIM_NAMES = ("x", "y", "z", "phi")
LATTICE_TOL = 1e-6  # in lattice units: how far off a multiple of eps a ref may be


@dataclass(frozen=True)
class SkateBox:
    """Offsets (dx, dy, dz, dphi) around each skate's nominal state.

    The lattice is nominal + k * eps per dimension for the integers k with
    lo <= k eps <= hi; a dimension with lo == hi == 0 is fixed. The default is
    the straight-skating task box: x and z fixed, y in +-0.1 m, phi in +-0.3 rad.
    """

    lo: tuple[float, float, float, float] = (0.0, -0.1, 0.0, -0.3)
    hi: tuple[float, float, float, float] = (0.0, 0.1, 0.0, 0.3)
    eps: tuple[float, float, float, float] = (0.01, 0.01, 0.01, 0.01)

    def __post_init__(self):
        for f in ("lo", "hi", "eps"):
            v = np.asarray(getattr(self, f), dtype=float)
            if v.shape != (4,) or not np.all(np.isfinite(v)):
                raise ValueError(f"SkateBox.{f} = {getattr(self, f)!r} must be 4 finite numbers "
                                 f"(one per {DIM_NAMES})")
            object.__setattr__(self, f, tuple(float(a) for a in v))
        for d, n in enumerate(DIM_NAMES):
            if not self.lo[d] <= 0.0 <= self.hi[d]:
                raise ValueError(f"SkateBox: {n} range [{self.lo[d]}, {self.hi[d]}] "
                                 "must contain the nominal offset 0")
            if not self.eps[d] > 0:
                raise ValueError(f"SkateBox: eps_{n} = {self.eps[d]} must be positive")

    @classmethod
    def wide(cls, eps: float | Sequence[float] = 0.01) -> "SkateBox":
        """x, y, z +-0.1 m and phi +-0.3 rad."""
        return cls((-0.1, -0.1, -0.1, -0.3), (0.1, 0.1, 0.1, 0.3), _eps4(eps))

    def with_eps(self, eps: float | Sequence[float]) -> "SkateBox":
        """The same ranges on another lattice step (one number or one per dimension)."""
        return SkateBox(self.lo, self.hi, _eps4(eps))

    @property
    def k_lo(self) -> np.ndarray:
        """Lowest lattice integer per dimension."""
        return np.ceil(np.array(self.lo) / np.array(self.eps) - 1e-9).astype(int)

    @property
    def k_hi(self) -> np.ndarray:
        """Highest lattice integer per dimension."""
        return np.floor(np.array(self.hi) / np.array(self.eps) + 1e-9).astype(int)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """Lattice points per dimension."""
        return tuple(int(n) for n in self.k_hi - self.k_lo + 1)

    @property
    def size(self) -> int:
        """Lattice points per skate."""
        return int(np.prod(self.shape))

    def offsets(self) -> np.ndarray:
        """All lattice offsets, (*shape, 4)."""
        axes = [(np.arange(a, b + 1) * e) for a, b, e in zip(self.k_lo, self.k_hi, self.eps)]
        return np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)


def _eps4(eps: float | Sequence[float]) -> tuple[float, float, float, float]:
    """One eps per dimension from a number or a sequence of four."""
    e = np.broadcast_to(np.asarray(eps, dtype=float), (4,))
    return tuple(float(a) for a in e)


def check_refs(refs, n_skates: int, skate_names: Sequence[str]) -> np.ndarray:
    """Skate references as a float (N, n_skates, 4) array, or ValueError naming the bad entry.
    A torch tensor stays one on its device (float64), checked there; the message is
    built on the host only when the check fails."""
    xp = array_namespace(refs)
    if not xp.is_numpy:
        r = xp.asarray(refs, dtype=xp.float64)
        if r.ndim != 3 or tuple(r.shape[1:]) != (n_skates, 4) or r.shape[0] < 1 or not bool(xp.isfinite(r).all()):
            check_refs(xp.host(r), n_skates, skate_names)  # raises, naming what is wrong
        return r
    r = np.asarray(refs, dtype=float)
    if r.ndim != 3 or r.shape[1:] != (n_skates, 4) or r.shape[0] < 1:
        raise ValueError(f"refs must have shape (N, {n_skates}, 4) = per env, per skate "
                         f"(x, y, z, phi); got {r.shape}")
    bad = ~np.isfinite(r)
    if bad.any():
        n, s, d = np.argwhere(bad)[0]
        raise ValueError(f"skate '{skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]} "
                         "is not finite")
    return r


def lattice_index(box: SkateBox, nominal: np.ndarray, refs, skate_names: Sequence[str]) -> np.ndarray:
    """Integer lattice coordinates (N, n_skates, 4) from 0 at the box's low
    corner; raises ValueError for a ref off the lattice or outside the box. On torch
    tensors (``refs``; ``nominal`` may stay numpy) the coordinates are a tensor there."""
    r = check_refs(refs, len(nominal), skate_names)
    xp = array_namespace(r)
    eps = xp.asarray(np.array(box.eps))
    off = r - xp.asarray(nominal)
    k = xp.rint(off / eps)
    bad = xp.abs(off / eps - k) > LATTICE_TOL
    if bad.any():
        r, off, eps, nominal = (xp.host(x) for x in (r, off, eps, nominal))
        n, s, d = np.argwhere(xp.host(bad))[0]
        raise ValueError(
            f"skate '{skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]:.9g} is off "
            f"the action lattice: offset {off[n, s, d]:.9g} from nominal "
            f"{nominal[s, d]:.9g} is not a multiple of eps_{DIM_NAMES[d]} = {eps[d]}")
    k_lo = xp.asarray(box.k_lo)
    out = (k < k_lo) | (k > xp.asarray(box.k_hi))
    if out.any():
        r, off = xp.host(r), xp.host(off)
        n, s, d = np.argwhere(xp.host(out))[0]
        raise ValueError(
            f"skate '{skate_names[s]}' (env {n}): {DIM_NAMES[d]} = {r[n, s, d]:.9g} is outside "
            f"the box: offset {off[n, s, d]:.9g} not in [{box.lo[d]}, {box.hi[d]}]")
    return xp.astype(k, xp.int64) - k_lo


def flat_index(box: SkateBox, k: np.ndarray) -> np.ndarray:
    """(N, S, 4) lattice coordinates -> (N, S) flat index into the per-skate grid
    (numpy arrays or torch tensors)."""
    xp = array_namespace(k)
    return xp.ravel_multi_index(tuple(xp.moveaxis(k, -1, 0)), box.shape)


def build_table(robot: Robot, box: SkateBox, solver: SkateIK | None = None) -> np.ndarray:
    """IK over the whole lattice, (n_skates, *box.shape, J).

    Sweeps outward from the nominal pose one lattice step at a time, one
    dimension after the other, each step a single batched solve warm-started
    from the already-solved neighbour one step closer to nominal: the table is
    one connected family by construction. Raises ValueError if any target
    cannot be reached to 1e-9 within the joint ranges.
    """
    solver = solver or SkateIK(robot, tol=1e-12, max_iters=200)
    kin = solver.kin
    S, J = kin.n_skates, kin.n_joints
    shape = box.shape
    centre = tuple(int(c) for c in -box.k_lo)
    offsets = box.offsets()  # (*shape, 4)
    # built as (*shape, S, J) so the skate axis lines up with the chain constants
    Q = np.full(shape + (S, J), np.nan)
    targets_all = offsets[..., None, :] + kin.nominal_states  # (*shape, S, 4)
    Q[centre] = solver.solve(targets_all[centre], kin.nominal_q).q
    done: list[int] = []
    order = sorted(range(4), key=lambda d: -shape[d])  # longest first: fewest sequential solves
    for d in order:
        for step in (1, -1):
            stop = shape[d] if step > 0 else -1
            for k in range(centre[d] + step, stop, step):
                dst, src = [], []
                for e in range(4):
                    if e == d:
                        dst.append(k), src.append(k - step)
                    elif e in done:
                        dst.append(slice(None)), src.append(slice(None))
                    else:
                        dst.append(centre[e]), src.append(centre[e])
                Q[tuple(dst)] = solver.solve(targets_all[tuple(dst)], Q[tuple(src)]).q
        done.append(d)
    # verify the finished table against its targets (FK of the solutions)
    R, p = kin.forward(Q)
    err = np.abs(task_error(targets_all, R, p)).max(-1)
    worst = np.unravel_index(int(np.argmax(err)), err.shape)
    if not err[worst] < 1e-9:
        s = worst[-1]
        raise ValueError(f"IK table: skate '{robot.skate_sites[s]}' cannot reach offset "
                         f"{offsets[worst[:-1]]} (task error {err[worst]:.3g}) within its "
                         f"joint ranges; shrink the box {box}")
    return np.moveaxis(Q, -2, 0)
