"""The live IK on torch tensors against its numpy path: the solver, the modes, their state.

``SkateIK.step`` / ``solve`` (with the chain kinematics and ``task_error`` under them),
``FunctionIK`` and ``CacheIK`` run in the array namespace of their input
(``skatesim/arrays.py``). On CPU tensors in float64 they must give the numpy path's
results to 1e-9 after the same iterations, return tensors, and keep their state (warm
starts, the cache's memo) as tensors on the device.
"""
from __future__ import annotations

import numpy as np
import pytest
import torch

from skatesim.arrays import torch_namespace
from skatesim.ik import SkateBox, SkateIK, make_ik, nominal_skate_states, task_error
from skatesim.robots import load_robot

TOL = 1e-9
SCALE = np.array([0.05, 0.1, 0.05, 0.3])  # target spread (m, m, m, rad) around nominal


@pytest.fixture(scope="module")
def robot():
    return load_robot("robosimian")


@pytest.fixture(scope="module")
def solver(robot):
    return SkateIK(robot)


def _targets(robot, n: int, seed: int = 0) -> np.ndarray:
    """(n, 4, 4) skate targets spread around the nominal states."""
    rng = np.random.default_rng(seed)
    return nominal_skate_states(robot) + rng.uniform(-1, 1, size=(n, 4, 4)) * SCALE


def _close(on_torch, on_numpy, what: str):
    assert isinstance(on_torch, torch.Tensor) and on_torch.device.type == "cpu", what
    if on_torch.is_floating_point():
        assert on_torch.dtype == torch.float64, what
    np.testing.assert_allclose(on_torch.numpy(), on_numpy, rtol=0, atol=TOL, err_msg=what)


def test_task_error_on_torch_equals_numpy(robot, solver):
    targets = _targets(robot, 16)
    q = solver.kin.nominal_q + np.random.default_rng(1).normal(0, 0.2, size=(16, 4, 7))
    R, p = solver.kin.forward(q)
    _close(task_error(torch.as_tensor(targets), torch.as_tensor(R), torch.as_tensor(p)),
           task_error(targets, R, p), "task error")


@pytest.mark.parametrize("sensitivity", [False, True])
def test_one_newton_step_on_torch_equals_numpy(robot, solver, sensitivity):
    kin, targets = solver.kin, _targets(robot, 16)
    q = np.tile(kin.nominal_q, (16, 1, 1))
    args = (kin.consts, solver.posture, solver.null, kin.lower, kin.upper)
    ref = solver.step(targets, q, *args, sensitivity=sensitivity)
    xp = torch_namespace("cpu")
    dev = solver.step(xp.asarray(targets), xp.asarray(q), kin.consts.on(xp), *(xp.asarray(a) for a in args[1:]),
                      sensitivity=sensitivity)
    for name, a, b in zip(("q", "step size", "error", "sensitivity"), dev, ref):
        if b is None:
            assert a is None
        else:
            _close(a, b, name)


@pytest.mark.parametrize("iters", [1, 2, 3, 5, 50])
def test_solve_on_torch_equals_numpy_after_the_same_iterations(robot, solver, iters):
    """Iteration by iteration (the solve cut off after ``iters``), with the sensitivity."""
    targets = _targets(robot, 32)
    q0 = np.tile(solver.kin.nominal_q, (32, 1, 1))
    ref = solver.solve(targets, q0, max_iters=iters, sensitivity=True)
    dev = solver.solve(torch.as_tensor(targets), torch.as_tensor(q0), max_iters=iters, sensitivity=True)
    assert dev.iterations == ref.iterations
    _close(dev.q, ref.q, "q")
    _close(dev.error, ref.error, "error")
    _close(dev.sensitivity, ref.sensitivity, "sensitivity")
    np.testing.assert_array_equal(dev.converged.numpy(), ref.converged)


def test_solve_of_a_skate_subset_on_torch_equals_numpy(robot, solver):
    """skate_index (what the cache's misses use): each element names its chain."""
    rng = np.random.default_rng(2)
    skate = rng.integers(0, 4, size=40)
    targets = _targets(robot, 40)[np.arange(40), skate]
    q0 = solver.kin.nominal_q[skate]
    ref = solver.solve(targets, q0, skate_index=skate)
    dev = solver.solve(torch.as_tensor(targets), torch.as_tensor(q0), skate_index=torch.as_tensor(skate))
    assert dev.iterations == ref.iterations and bool(dev.converged.all()) and ref.converged.all()
    _close(dev.q, ref.q, "q")


def _walk(box: SkateBox, n_envs: int, steps: int, seed: int = 3):
    """Lattice indices (steps, N, 4, 4) of a random walk inside the box (y and phi)."""
    rng = np.random.default_rng(seed)
    index = np.zeros((steps, n_envs, 4, 4), dtype=np.int64)
    k = np.zeros((n_envs, 4, 4), dtype=np.int64)
    for t in range(steps):
        k[..., [1, 3]] += rng.integers(-1, 2, size=(n_envs, 4, 2))
        k = np.clip(k, box.k_lo, box.k_hi)
        index[t] = k
    return index


@pytest.mark.parametrize("mode", ["function", "cache"])
def test_live_mode_on_torch_equals_numpy_with_its_warm_starts(robot, mode):
    """solve_index along a walk, with a reset of some envs midway: the same joint targets,
    the warm starts (and the cache's memo) tensors, the cache's counters equal."""
    ref, dev = make_ik(robot, mode), make_ik(robot, mode)
    nominal = nominal_skate_states(robot)
    for t, index in enumerate(_walk(ref.box, 6, 40)):
        if t == 20:
            ref.reset(np.array([1, 4]))
            dev.reset(torch.tensor([1, 4]))
        _close(dev.solve_index(torch.as_tensor(index), nominal), ref.solve_index(index, nominal), f"targets, step {t}")
    assert isinstance(dev.warm.q, torch.Tensor) and isinstance(dev.warm.sens, torch.Tensor)
    _close(dev.warm.q, ref.warm.q, "warm starts")
    if mode == "cache":
        assert (dev.hits, dev.misses, dev.filled) == (ref.hits, ref.misses, ref.filled) and ref.hits > 0
        assert isinstance(dev._flat, torch.Tensor) and isinstance(dev._filled, torch.Tensor)


@pytest.mark.parametrize("mode", ["function", "cache", "table"])
def test_mode_solve_by_references_on_torch_equals_numpy(robot, mode, tmp_path):
    """solve(refs) on a tensor of references (on the lattice, for the table and the cache)."""
    ref = make_ik(robot, mode, cache_dir=tmp_path) if mode == "table" else make_ik(robot, mode)
    dev = make_ik(robot, mode, cache_dir=tmp_path) if mode == "table" else make_ik(robot, mode)
    refs = nominal_skate_states(robot) + _walk(ref.box, 5, 8)[-1] * np.array(ref.box.eps)
    _close(dev.solve(torch.as_tensor(refs)), ref.solve(refs), "joint targets")


@pytest.mark.parametrize("mode,bad,match", [
    ("function", (0, 1, 2, np.nan), r"skate '\w+' \(env 0\): z = nan is not finite"),
    ("cache", (2, 3, 1, 0.0123), r"\(env 2\): y = .* is off the action lattice"),
    ("cache", (1, 0, 3, 0.5), r"\(env 1\): phi = .* is outside the box"),
])
def test_bad_references_on_torch_are_refused_as_on_numpy(robot, mode, bad, match):
    n, s, d, value = bad
    refs = np.tile(nominal_skate_states(robot), (3, 1, 1))
    refs[n, s, d] = value if mode == "function" else refs[n, s, d] + value
    for r in (refs, torch.as_tensor(refs)):
        with pytest.raises(ValueError, match=match):
            make_ik(robot, mode).solve(r)
