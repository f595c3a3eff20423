"""The engines' registry: each engine's Backend class (imported on first use), options and
what a unit of work stepping it holds; :func:`make_backend` builds one by name.

Adding an engine: one :class:`Engine` entry here, its name in ``BackendName``.
"""
from __future__ import annotations

import importlib
from dataclasses import dataclass, fields
from typing import Literal


from skatesim.backends.base import Backend, SimulationError, check_workers
from skatesim.backends.parallel import WorkerBatch
from skatesim.backends.options import EngineOptions, MujocoOptions, PyBulletOptions, WarpOptions
from skatesim.description import Scene

BackendName = Literal["mujoco", "pybullet", "warp"]


@dataclass(frozen=True)
class Engine:
    """One engine of the registry: where its Backend class lives (imported on first use:
    each pulls in its simulator), its options dataclass, the array namespace an env core
    over it defaults to, and whether worker processes may split its batch."""
    name: str
    module: str
    cls: str
    options: type[EngineOptions]
    arrays: Literal["numpy", "torch"]  # "torch": its state can stay on its device (device_state)
    worker_processes: bool  # EnvConfig.num_workers > 1 spreads the batch over processes
    # what a unit of work stepping it holds on Ray: its rollout threads' CPUs ("threads") or
    # one CPU, and GPUs; and one env step's cost relative to MuJoCo C, which orders the units
    # (benchmarks/bench_ray.py: 0.60 ms MuJoCo, 1.53 ms PyBullet per env step on one CPU)
    unit_cpus: Literal["threads", "one"] = "one"
    unit_gpus: int = 0
    step_cost: float = 1.0

    @property
    def wants_worker_processes(self) -> bool:
        """It steps its batch on the calling thread alone (PyBullet): worker processes are how
        it uses more cores (MuJoCo uses rollout threads, Warp its device)."""
        return self.worker_processes and self.unit_cpus == "one"

    @property
    def option_names(self) -> frozenset[str]:
        """The settings its options dataclass takes (``device`` only where the engine has one)."""
        return frozenset(f.name for f in fields(self.options))

    def backend_class(self) -> type["Backend"]:
        """The engine's Backend subclass."""
        return getattr(importlib.import_module(self.module), self.cls)


ENGINES: dict[str, Engine] = {e.name: e for e in (
    Engine("mujoco", "skatesim.backends.mujoco_batch", "MujocoBatch", MujocoOptions, "numpy", True,
           unit_cpus="threads"),
    Engine("pybullet", "skatesim.backends.pybullet_batch", "PybulletBatch", PyBulletOptions, "numpy", True,
           step_cost=2.5),
    Engine("warp", "skatesim.backends.warp_batch", "WarpBatch", WarpOptions, "torch", False, unit_gpus=1))}
BACKENDS = tuple(ENGINES)
# the engine the cross-engine checks compare the others with (MuJoCo C, float64)
REFERENCE_ENGINE: BackendName = "mujoco"


def engine(name: str) -> Engine:
    """The engine called ``name``, or SimulationError naming the choices."""
    if name not in ENGINES:
        raise SimulationError(f"unknown backend '{name}'; choose one of {BACKENDS}")
    return ENGINES[name]


def make_backend(name: str, scene: Scene, num_envs: int, workers: int = 1, options: EngineOptions | None = None,
                 **kwargs) -> Backend:
    """Pick an engine by name (:data:`ENGINES`). ``options`` is the engine's options dataclass
    (its ``workers`` > 1 spreads the environments over that many processes,
    :class:`~skatesim.backends.parallel.WorkerBatch`); without it, ``workers`` and ``kwargs``
    (the engine class's keyword arguments) say the same."""
    spec = engine(name)
    if options is not None:
        if not isinstance(options, spec.options):
            raise SimulationError(f"backend '{name}' takes {spec.options.__name__}, got {type(options).__name__}")
        workers, kwargs = options.workers, {**options.engine_kwargs(), **kwargs}
    check_workers(workers)
    if min(workers, num_envs) > 1:
        if not spec.worker_processes:
            raise SimulationError(f"backend '{name}' runs on one device: workers must be 1, got {workers}")
        return WorkerBatch(name, scene, num_envs, workers=workers, backend_class=spec.backend_class(), **kwargs)
    return spec.backend_class()(scene, num_envs, **kwargs)
