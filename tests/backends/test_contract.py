"""The one backend contract: every engine implements the ``_step`` hook and keeps the base
class's bookkeeping (step, step_references, last_references); options are one dataclass per
engine; references are set through a method; on Warp with the device state, the targets and
references stay torch tensors on the device; MuJoCo and Warp place the terrain by one function."""
from __future__ import annotations

import importlib.util

import numpy as np
import pytest
import torch

from skatesim.backends.base import Backend, SimulationError
from skatesim.backends.engines import ENGINES, engine, make_backend
from skatesim.backends.servo import ServoPlan, slewed_references
from skatesim.backends.mujoco_compile import terrain_positions
from skatesim.backends.options import MujocoOptions, PyBulletOptions, WarpOptions
from skatesim.backends.parallel import WorkerBatch
from skatesim.backends.warp_batch import WarpBatch
from skatesim.description import Scene, Terrain
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.robots import load_robot
from skatesim.terrain import sinusoid_heightfield

needs_warp = pytest.mark.skipif(importlib.util.find_spec("mujoco_warp") is None, reason="mujoco_warp not installed")

BOOKKEEPING = ("step", "step_references", "_run", "last_references", "set_references", "use_device_state",
               "_check_targets")


@pytest.mark.parametrize("name", sorted(ENGINES))
def test_every_engine_implements_the_hook_and_keeps_the_base_bookkeeping(name):
    cls = engine(name).backend_class()
    assert issubclass(cls, Backend) and cls.name == name
    assert "_step" in vars(cls), f"{cls.__name__} must implement _step"
    for attr in BOOKKEEPING:
        assert attr not in vars(cls), f"{cls.__name__} overrides the base class's {attr}"
    for attr in BOOKKEEPING:
        assert attr not in vars(WorkerBatch)
    assert ("device_state" in vars(cls)) == cls.has_device_state


def test_engine_options_are_one_dataclass_per_engine_and_the_wrong_one_is_refused():
    assert {n: e.options for n, e in ENGINES.items()} == {
        "mujoco": MujocoOptions, "pybullet": PyBulletOptions, "warp": WarpOptions}
    settings = dict(num_threads=3, workers=2, device="cpu", nconmax=80, njmax=300)
    assert MujocoOptions.from_settings(**settings) == MujocoOptions(num_threads=3, workers=2)
    assert PyBulletOptions.from_settings(**settings) == PyBulletOptions(workers=2)
    assert WarpOptions.from_settings(**settings) == WarpOptions(device="cpu", nconmax=80, njmax=300)
    assert WarpOptions().workers == 1
    scene = Scene(load_robot("simple"))
    with pytest.raises(SimulationError, match="backend 'mujoco' takes MujocoOptions, got PyBulletOptions"):
        make_backend("mujoco", scene, 1, options=PyBulletOptions())
    with pytest.raises(SimulationError, match="backend 'warp' runs on one device: workers must be 1"):
        make_backend("warp", scene, 2, workers=2)
    with make_backend("mujoco", scene, 2, options=MujocoOptions(num_threads=1)) as sim:
        assert sim.num_threads == 1


def test_references_are_set_through_a_method_that_checks_them():
    robot = load_robot("simple")
    with make_backend("mujoco", Scene(robot), 3, options=MujocoOptions(num_threads=1)) as sim:
        refs = np.arange(2 * sim.num_actuators, dtype=float).reshape(2, -1) * 1e-3
        sim.set_references([0, 2], refs)
        assert np.array_equal(sim.references[[0, 2]], refs)
        with pytest.raises(SimulationError, match=r"references must have shape \(2, 16\)"):
            sim.set_references([0, 1], refs[:, :3])
        with pytest.raises(SimulationError, match="out of range"):
            sim.set_references([3], refs[:1])
        with pytest.raises(SimulationError, match="keeps its state on the host"):
            sim.use_device_state()
        # the step slews from the set references: the first physics step's row moves at most vmax dt
        target = refs[[0]].repeat(3, axis=0) + 1.0
        sim.step(target)
        want = slewed_references(np.array([refs[0], np.zeros(16), refs[1]]), target, sim.vmax, sim.scene.dt,
                                 sim.scene.decimation)
        assert np.array_equal(sim.last_references, want)


def test_a_plan_ends_where_its_slew_ends():
    rng = np.random.default_rng(0)
    start, target = rng.normal(size=(4, 5)), rng.normal(size=(4, 5))
    vmax = rng.uniform(0.5, 2.0, size=5)
    plan = ServoPlan(start, target, vmax, 0.002, 10, vmax * 0.002 * 10)
    rows = slewed_references(start, target, vmax, 0.002, 10)
    assert np.array_equal(plan.end(), rows[:, -1])
    t_plan = ServoPlan(torch.as_tensor(start), torch.as_tensor(target), vmax, 0.002, 10, vmax * 0.002 * 10)
    assert torch.equal(t_plan.end(), torch.as_tensor(rows[:, -1]))
    assert np.array_equal(plan.rows_per_step(), rows)


def _terrain_scene(robot="simple"):
    return Scene(load_robot(robot), terrain=sinusoid_heightfield(0.1, seed=3))


@needs_warp
def test_mujoco_and_warp_place_the_terrain_by_the_one_function():
    shift, scale = np.array([[0.3, -0.2], [-0.7, 0.5]]), np.array([0.5, 1.5])
    with make_backend("mujoco", _terrain_scene(), 2, options=MujocoOptions(num_threads=1)) as mj:
        mj.set_terrain_params(None, shift=shift, amplitude_scale=scale)
        c = mj.compiled
        want = terrain_positions(c, shift, scale)
        assert np.array_equal(np.array([m.geom_pos[c.terrain_geom_id] for m in mj.models]), want)
    with WarpBatch(_terrain_scene(), 2, device="cpu") as wb:
        wb.set_terrain_params(None, shift=shift, amplitude_scale=scale)
        got = wb.d.geom_xpos.numpy()[:, wb.compiled.terrain_geom_id]
        assert np.array_equal(got, terrain_positions(wb.compiled, shift, scale).astype(np.float32))


class _Counting:
    """Counts the host copies of torch tensors (``numpy()`` and numpy's ``__array__``)."""

    def __init__(self, monkeypatch):
        self.copies = 0
        for name in ("numpy", "__array__"):
            real = getattr(torch.Tensor, name)

            def counted(t, *a, _real=real, **k):
                self.copies += 1
                return _real(t, *a, **k)

            monkeypatch.setattr(torch.Tensor, name, counted)


@needs_warp
def test_on_warp_the_targets_and_references_stay_on_the_device(monkeypatch):
    env = SkateBatchEnv(EnvConfig(system="fs-cs", backend="warp", device="cpu", num_envs=2), arrays="torch")
    sim = env.sim
    assert sim.state_on_device and isinstance(sim.references, torch.Tensor)
    assert sim.references.device == torch.device(str(sim.device))
    seen = []
    real_step = sim._step

    def observed(plan):  # the real engine step; the plan is what crossed the boundary
        seen.append(plan)
        return real_step(plan)

    monkeypatch.setattr(sim, "_step", observed)
    rng = np.random.default_rng(0)
    actions = [torch.as_tensor(rng.integers(-1, 2, size=(2, env.num_actions))) for _ in range(3)]
    targets = [env.actions.apply(a) for a in actions]
    counter = _Counting(monkeypatch)
    for t in targets:
        s = sim.step(t)
        assert isinstance(s.base_pos, torch.Tensor)
    assert counter.copies == 0, "a tensor was copied to the host at the backend boundary"
    for plan in seen:
        for x in (plan.start, plan.target):
            assert isinstance(x, torch.Tensor) and x.device == torch.device(str(sim.device))
    assert isinstance(sim.references, torch.Tensor)
    # the references kept on the device are the host slew's last row, and the host view of the
    # plan (for benchmarks) is that slew
    plan = seen[-1]
    rows = slewed_references(plan.start.numpy(), plan.target.numpy(), sim.vmax, sim.scene.dt, sim.scene.decimation)
    assert np.array_equal(sim.references.numpy(), rows[:, -1])
    assert np.array_equal(sim.last_references, rows)
    assert np.array_equal(env.get_state()["sim"]["references"], rows[:, -1])
    env.close()


@needs_warp
def test_warp_refuses_explicit_rows_and_accepts_host_targets():
    with WarpBatch(Scene(load_robot("simple"), terrain=Terrain()), 2, device="cpu") as wb:
        s = wb.step(np.zeros((2, wb.num_actuators)))
        assert isinstance(s.base_pos, np.ndarray) and isinstance(wb.references, np.ndarray)
        with pytest.raises(SimulationError, match="slews the servo references on the device"):
            wb.step_references(np.zeros((2, wb.scene.decimation, wb.num_actuators)))
