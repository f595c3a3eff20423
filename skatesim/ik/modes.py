"""The three IK modes behind one interface, and the table's disk cache.

Every mode maps absolute skate references (N, n_skates, 4) to joint targets
(N, n_actuated) by :meth:`SkateIKMode.solve`; a mode with per-environment warm
starts restarts them in :meth:`SkateIKMode.reset` (a no-op for the table).

Every mode runs in the array namespace of its input (``skatesim/arrays.py``): numpy
arrays, or torch tensors on their device. The table and the cache's memo are then
tensors there, and the live modes' Newton solves and warm starts stay there too.

The table's cache file is verified when a :class:`TableIK` loads it, never trusted
(``skatesim/ik/table_cache.py``): a file whose values, builder (description, box,
solver settings, IK code) or format differ from what this process builds is rebuilt
with a warning naming it.
"""
from __future__ import annotations

import hashlib
import logging
import os
from abc import ABC, abstractmethod
from pathlib import Path
from typing import Sequence

import numpy as np

from skatesim.arrays import NUMPY, array_namespace
from skatesim.description import Robot
from skatesim.ik.chain import SkateKinematics, _matvec, chain_kinematics
from skatesim.ik.lattice import SkateBox, build_table, check_refs, flat_index, lattice_index
from skatesim.ik.solver import IKResult, SkateIK
from skatesim.ik.table_cache import (TABLE_FORMAT, builder_sha256, default_cache_dir, describe_key, read_table,
                                     write_table)

__all__ = ["MODES", "STALE_CHECK_POINTS", "TABLE_FORMAT", "CacheIK", "FunctionIK", "SkateIKMode", "TableIK",
           "WarmStarts", "default_cache_dir", "make_ik"]
# the IK modes, defined once here (skatesim.systems re-exports them as IK_MODES)
MODES = ("function", "table", "cache")
STALE_CHECK_POINTS = 32  # lattice points per skate re-solved when a table is loaded from disk

log = logging.getLogger("skatesim.ik")


class SkateIKMode(ABC):
    """Common interface: ``solve(refs (N, n_skates, 4)) -> (N, n_actuated)``, ``reset``."""

    mode: str = ""

    def __init__(self, robot: Robot, box: SkateBox):
        self.robot = robot
        self.box = box
        self.kin = chain_kinematics(robot)
        self.nominal = self.kin.nominal_states
        self.skate_names = list(robot.skate_sites)
        self._lattice_eps = np.array(box.eps)

    @abstractmethod
    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        """Like :meth:`solve` but (N, S, J) per-skate joint vectors."""

    def solve(self, refs: np.ndarray) -> np.ndarray:
        """Joint targets (N, n_actuated), in ``robot.actuated_joint_names`` order."""
        return self.kin.actuated(self.solve_limbs(refs))

    def solve_index(self, index, nominal: np.ndarray):
        """Joint targets (N, n_actuated) of lattice indices (N, S, 4) counted from ``nominal``
        (the caller's nominal skate states): :meth:`solve` of ``nominal + index * eps``, in
        the namespace of ``index`` (a numpy array or a torch tensor; ``nominal`` may be numpy)."""
        xp = array_namespace(index)
        return self.solve(xp.asarray(nominal)[None] + index * xp.const(self._lattice_eps))

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        """Restart the warm starts of some (default all) envs; modes without any ignore it."""

    def lattice_index(self, refs: np.ndarray) -> np.ndarray:
        """Integer lattice coordinates (N, n_skates, 4) of ``refs`` (see :func:`lattice_index`)."""
        return lattice_index(self.box, self.nominal, refs, self.skate_names)

    def _flat_index(self, k: np.ndarray) -> np.ndarray:
        return flat_index(self.box, k)


class WarmStarts:
    """Per-environment last solutions (N, S, J), their references and sensitivities.

    They start at the nominal pose, and restart there when the number of
    environments or the array namespace (numpy, torch on a device) changes, or on
    :meth:`reset`; they live in the namespace of the solves that use them.
    """

    def __init__(self, kin: SkateKinematics):
        self.kin = kin
        self.q: np.ndarray | None = None  # (N, S, J) last solutions
        self.refs: np.ndarray | None = None  # (N, S, 4) their references
        self.sens: np.ndarray | None = None  # (N, S, J, 4) their sensitivities

    def get(self, n: int, xp=NUMPY) -> np.ndarray:
        """The warm starts of ``n`` envs in namespace ``xp`` (the nominal pose after a
        change of n or of namespace)."""
        if self.q is None or self.q.shape[0] != n or array_namespace(self.q) is not xp:
            self.set(xp.tile(xp.const(self.kin.nominal_q), (n, 1, 1)))
        return self.q

    def set(self, q_limbs: np.ndarray) -> None:
        """Warm starts (N, S, J) without a predictor (zero sensitivity), in the namespace
        of ``q_limbs``."""
        xp = array_namespace(q_limbs)
        self.q = xp.array(q_limbs, dtype=xp.float64)
        self.refs = xp.zeros(self.q.shape[:-1] + (4,))
        self.sens = xp.zeros(self.q.shape + (4,))

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        """Some (default all) envs back to the nominal pose or to given actuated joints."""
        if self.q is None:
            return
        xp = array_namespace(self.q)
        ids = slice(None) if env_ids is None else xp.asarray(env_ids)
        self.q[ids] = (xp.const(self.kin.nominal_q) if q_actuated is None
                       else self.kin.limb_q(xp.asarray(q_actuated)))
        self.sens[ids] = 0.0

    def predict(self, refs: np.ndarray) -> np.ndarray:
        """First-order predictor: last solution + sensitivity x change of reference, in range."""
        xp = array_namespace(self.q)
        return xp.clip(self.q + _matvec(self.sens, refs - self.refs),
                       xp.const(self.kin.lower), xp.const(self.kin.upper))


class FunctionIK(SkateIKMode):
    """Solve every call, warm-started from each environment's last solution.

    The warm start is a first-order predictor (continuation): the last
    solution plus its sensitivity d q / d ref times the change of reference,
    which is the first Newton step at the last solution without paying for its
    kinematics. Per-environment state starts at the nominal pose, and restarts
    there when the number of environments changes or on :meth:`reset`.
    """

    mode = "function"

    def __init__(self, robot: Robot, box: SkateBox | None = None, tol: float = 1e-9,
                 max_iters: int = 50, predictor: bool = True, **solver_kw):
        super().__init__(robot, box or SkateBox())
        self.solver = SkateIK(robot, tol=tol, max_iters=max_iters, **solver_kw)
        self.predictor = bool(predictor)
        self.warm = WarmStarts(self.kin)
        self.last: IKResult | None = None

    @property
    def q(self) -> np.ndarray | None:
        """The last solutions (N, S, J), or None before the first solve."""
        return self.warm.q

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        """Restart the warm start of some (default all) envs at the nominal pose
        or at given actuated joint positions (e.g. the robot's measured pose)."""
        self.warm.reset(env_ids, q_actuated)

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        """Per-skate joint vectors (N, S, J), solved from the predicted warm starts."""
        r = check_refs(refs, self.kin.n_skates, self.skate_names)
        xp = array_namespace(r)
        q0 = self.warm.get(r.shape[0], xp)
        if self.predictor:
            q0 = self.warm.predict(r)
        res = self.solver.solve(r, q0, sensitivity=self.predictor)
        self.warm.q, self.warm.refs, self.last = res.q, xp.copy(r), res
        if self.predictor:
            self.warm.sens = res.sensitivity
        return xp.copy(res.q)


class TableIK(SkateIKMode):
    """Lookup in a table precomputed over the action lattice (built once, kept on disk).

    The file (``cache_dir/ik_table_<robot>_<key>.npz``) is named by the hash of what the
    table depends on and holds the sha256 of its values and of their builder; at load
    :func:`~skatesim.ik.table_cache.read_table` checks those, then a seeded sample of
    lattice points is re-solved. Any difference rebuilds the table, with a warning naming
    the file on the ``skatesim.ik`` logger, and rewrites it. ``loaded_from_disk`` says
    whether the verified file was used.
    """

    mode = "table"

    def __init__(self, robot: Robot, box: SkateBox | None = None,
                 cache_dir: str | os.PathLike | None = None, **solver_kw):
        super().__init__(robot, box or SkateBox())
        solver_kw.setdefault("tol", 1e-12)
        solver_kw.setdefault("max_iters", 200)
        solver = SkateIK(robot, **solver_kw)
        key = describe_key(robot, self.box, solver)
        self.key = hashlib.sha256(key.encode()).hexdigest()[:20]
        self.builder = builder_sha256(key)
        self.cache_dir = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        self.path = self.cache_dir / f"ik_table_{robot.name}_{self.key}.npz"
        self.loaded_from_disk = False
        self.table = self._load()
        if self.table is not None and not self._solver_agrees(solver):
            # the key covers the description and settings, not the code: an IK whose
            # solution definition changed without a TABLE_FORMAT bump would otherwise
            # be served from an old table
            log.warning("IK table %s was not built by this IK (spot check of %d points per skate "
                        "moved them); rebuilding it", self.path, STALE_CHECK_POINTS)
            self.table, self.loaded_from_disk = None, False
        if self.table is None:
            self.table = build_table(robot, self.box, solver)
            self._save()
        self.table.setflags(write=False)
        S, J = self.kin.n_skates, self.kin.n_joints
        self._flat = self.table.reshape(S, -1, J)
        self._skate = np.arange(S)[None, :]
        # row-major strides of the per-skate grid, so a lattice index maps to its row by
        # integer arithmetic alone (the same on numpy and on torch)
        shape = self.box.shape
        self._strides = np.array([int(np.prod(shape[d + 1:])) for d in range(4)], dtype=np.int64)
        self._k_lo = np.asarray(self.box.k_lo, dtype=np.int64)

    def _load(self) -> np.ndarray | None:
        """The verified table on disk, or None (see :func:`~skatesim.ik.table_cache.read_table`)."""
        expect = (self.kin.n_skates,) + self.box.shape + (self.kin.n_joints,)
        q = read_table(self.path, self.key, self.builder, self.box, expect)
        self.loaded_from_disk = q is not None
        return q

    def _solver_agrees(self, solver: SkateIK, tol: float = 1e-6) -> bool:
        """Seeded sample of lattice points: the current solver, started at the
        stored solutions, must leave them where they are (they solve its conditions)."""
        S, J = self.kin.n_skates, self.kin.n_joints
        flat = self.table.reshape(S, -1, J)
        rng = np.random.default_rng(0)
        idx = rng.integers(flat.shape[1], size=(STALE_CHECK_POINTS, S))
        q0 = flat[np.arange(S)[None, :], idx]  # (P, S, J)
        targets = self.box.offsets().reshape(-1, 4)[idx] + self.kin.nominal_states
        q = solver.solve(targets, q0, max_iters=20).q
        return bool(np.abs(q - q0).max() < tol)

    def _save(self) -> None:
        """Write the table and its hashes (atomic; see :func:`~skatesim.ik.table_cache.write_table`)."""
        write_table(self.path, self.table, self.key, self.builder, self.box)

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        """Per-skate joint vectors (N, S, J), looked up (on torch: in the table's device copy)."""
        flat = self._flat_index(self.lattice_index(refs))
        xp = array_namespace(flat)
        return xp.const(self._flat)[xp.const(self._skate), flat]

    def solve_index(self, index, nominal: np.ndarray | None = None):
        """Joint targets (N, n_actuated) of lattice indices (N, S, 4), looked up by the
        integers alone (``nominal`` is not needed): the same entries :meth:`solve`
        returns for ``nominal + index * eps``, without a round trip through float
        references. ``index`` may be a numpy array or a torch tensor (the table is then
        a tensor on its device, moved there once)."""
        xp = array_namespace(index)
        flat = ((index - xp.const(self._k_lo)) * xp.const(self._strides)).sum(-1)
        return self.kin.actuated(xp.const(self._flat)[xp.const(self._skate), flat])


class CacheIK(SkateIKMode):
    """Lattice-keyed memo of the function solver, filled on demand.

    A miss is solved (to ``tol``, default 1e-10: an entry is reused many
    times), warm-started from that environment's last solution, so stored
    entries are the same solutions a table holds. ``hits``, ``misses`` and
    ``hit_rate`` count skate lookups (N x n_skates per call). The memo lives in the
    namespace of the references (moved, entries kept, when that changes).
    """

    mode = "cache"

    def __init__(self, robot: Robot, box: SkateBox | None = None, tol: float = 1e-10,
                 max_iters: int = 50, **solver_kw):
        super().__init__(robot, box or SkateBox())
        self.solver = SkateIK(robot, tol=tol, max_iters=max_iters, **solver_kw)
        self.warm = WarmStarts(self.kin)
        S, J = self.kin.n_skates, self.kin.n_joints
        self._flat = np.zeros((S, self.box.size, J))
        self._filled = np.zeros((S, self.box.size), dtype=bool)
        self._skate = np.broadcast_to(np.arange(S)[None, :], (1, S))
        self.hits = 0
        self.misses = 0

    @property
    def lookups(self) -> int:
        """Skate lookups so far (hits + misses)."""
        return self.hits + self.misses

    @property
    def hit_rate(self) -> float:
        """Fraction of lookups served from the memo (0 before any)."""
        return self.hits / self.lookups if self.lookups else 0.0

    @property
    def filled(self) -> int:
        """Lattice entries solved so far, over all skates."""
        return int(self._filled.sum())

    def _memo(self, xp):
        """The memo (solutions, filled flags) in namespace ``xp``, moved there if it is elsewhere."""
        here = array_namespace(self._flat)
        if here is not xp:
            self._flat, self._filled = (xp.asarray(here.host(a)) for a in (self._flat, self._filled))
        return self._flat, self._filled

    def reset_stats(self) -> None:
        """Zero the hit and miss counters (the memo stays)."""
        self.hits = self.misses = 0

    def reset(self, env_ids=None, q_actuated: np.ndarray | None = None) -> None:
        """Restart the warm starts the misses are solved from (see :meth:`WarmStarts.reset`)."""
        self.warm.reset(env_ids, q_actuated)

    def solve_limbs(self, refs: np.ndarray) -> np.ndarray:
        """Per-skate joint vectors (N, S, J): memo hits, and misses solved and stored."""
        xp = array_namespace(refs)
        r = xp.asarray(refs, dtype=xp.float64)
        flat = self._flat_index(self.lattice_index(r))
        n = r.shape[0]
        memo, filled = self._memo(xp)
        skate = xp.broadcast_to(xp.const(self._skate), (n, self.kin.n_skates))
        hit = filled[skate, flat]
        warm = self.warm.get(n, xp)
        out = memo[skate, flat]
        miss = ~hit
        n_miss = int(miss.sum())
        if n_miss:
            res = self.solver.solve(r[miss], warm[miss], skate_index=skate[miss])
            out[miss] = res.q
            memo[skate[miss], flat[miss]] = res.q
            filled[skate[miss], flat[miss]] = True
        self.warm.set(out)
        self.hits += n * self.kin.n_skates - n_miss
        self.misses += n_miss
        return out


def make_ik(robot: Robot, mode: str = "function", box: SkateBox | None = None,
            eps: float | Sequence[float] | None = None,
            cache_dir: str | os.PathLike | None = None, **solver_kw) -> SkateIKMode:
    """One interface for the three modes; ``eps`` (a number or one per
    (x, y, z, phi)) overrides the box's lattice step; ``cache_dir`` is where
    the table mode keeps its tables (default :func:`default_cache_dir`)."""
    if mode not in MODES:
        raise ValueError(f"unknown IK mode '{mode}'; choose one of {MODES}")
    box = box or SkateBox()
    if eps is not None:
        box = box.with_eps(eps)
    if mode == "function":
        return FunctionIK(robot, box, **solver_kw)
    if mode == "table":
        return TableIK(robot, box, cache_dir=cache_dir, **solver_kw)
    return CacheIK(robot, box, **solver_kw)
