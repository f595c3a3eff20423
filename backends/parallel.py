"""One batch of environments stepped by several worker processes.

PyBullet steps its clients one after another in the calling thread, so a
64-environment batch uses one core however many the machine has. ``WorkerBatch``
splits the environments into contiguous slices, one per worker process, each
holding an ordinary backend of its slice. The parent keeps the servo references
and the terrain parameters (the base class does that), sends each worker its
slice of the per-physics-step references, and joins the states in env order.

Environments never interact, so a worker batch gives the same states as one
process would, bit for bit (``tests/test_parallel.py``). Workers are started
with the ``spawn`` method: the calling script needs the usual
``if __name__ == "__main__":`` guard, as with any multiprocessing code.
"""
from __future__ import annotations

import multiprocessing as mp
import traceback
from dataclasses import fields

import numpy as np

from skatesim.backends.base import Backend, SimulationError, check_workers
from skatesim.backends.servo import BatchState, ServoPlan
from skatesim.description import Scene


def _serve(conn, backend_class: type[Backend], scene: Scene, num_envs: int, kwargs: dict) -> None:
    """Worker loop: one backend of ``num_envs`` environments, driven over ``conn``."""
    try:
        sim = backend_class(scene, num_envs, **kwargs)
    except BaseException:  # noqa: BLE001 - reported to the parent, which raises
        conn.send(("error", traceback.format_exc()))
        return
    conn.send(("ok", None))
    while True:
        try:
            cmd, args = conn.recv()
        except EOFError:  # parent gone
            break
        try:
            if cmd == "close":
                sim.close()
                conn.send(("ok", None))
                break
            if cmd == "_step":  # the parent slewed: the worker steps its slice of the rows
                out = sim._step(ServoPlan.from_rows(args[0], sim.vmax, sim.scene.dt))
            elif cmd in ("_reset", "set_terrain_params", "set_dynamics_params", "state", "ray_heights",
                       "mass_properties", "site_poses", "engine_resets", "get_physics_state", "set_physics_state"):
                out = getattr(sim, cmd)(*args)
            else:
                raise SimulationError(f"unknown worker command '{cmd}'")
            conn.send(("ok", out))
        except BaseException:  # noqa: BLE001
            conn.send(("error", traceback.format_exc()))


class WorkerBatch(Backend):
    """``num_envs`` environments of backend ``name`` spread over ``workers`` processes.

    Args:
        name: the engine each worker runs ('mujoco' or 'pybullet'), for messages.
        scene: the scene every environment holds.
        num_envs: total environments; worker k holds a contiguous slice.
        workers: number of processes (at most ``num_envs``).
        backend_class: that engine's Backend class (``engines.make_backend`` passes it).
        **kwargs: passed to each worker's backend.
    """

    def __init__(self, name: str, scene: Scene, num_envs: int, workers: int = 2, *,
                 backend_class: type[Backend], **kwargs):
        super().__init__(scene, num_envs)
        workers = min(check_workers(workers), self.num_envs)
        self.name = name
        bounds = np.linspace(0, self.num_envs, workers + 1).round().astype(int)
        self._slices = [(int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:])]
        ctx = mp.get_context("spawn")
        self._conns, self._procs = [], []
        try:
            for a, b in self._slices:
                parent, child = ctx.Pipe()
                p = ctx.Process(target=_serve, args=(child, backend_class, scene, b - a, kwargs), daemon=True)
                p.start()
                child.close()
                self._conns.append(parent)
                self._procs.append(p)
            for k in range(len(self._conns)):
                self._receive(k)
            self.reset()  # as every backend starts: standing, references at the joints
        except BaseException:
            self.close()
            raise

    # -- messaging ---------------------------------------------------------
    def _receive(self, k: int):
        try:
            status, out = self._conns[k].recv()
        except (EOFError, OSError) as e:
            raise SimulationError(f"{self.name} worker {k} (envs {self._slices[k]}) died: {e!r}") from None
        if status == "error":
            raise SimulationError(f"{self.name} worker {k} (envs {self._slices[k]}) failed:\n{out}")
        return out

    def _all(self, cmd: str, per_worker_args) -> list:
        """Send every worker its command first, then collect: the workers run in parallel."""
        sent = []
        for k, args in enumerate(per_worker_args):
            if args is not None:
                self._conns[k].send((cmd, args))
                sent.append(k)
        return [self._receive(k) for k in sent]

    def _local(self, ids: np.ndarray):
        """For each worker: the positions in ``ids`` it holds and their local indices (None if none)."""
        out = []
        for a, b in self._slices:
            sel = np.flatnonzero((ids >= a) & (ids < b))
            out.append((sel, ids[sel] - a) if sel.size else None)
        return out

    def _owner(self, env_id: int) -> tuple[int, int]:
        env_id = self.env_index(env_id)
        for k, (a, b) in enumerate(self._slices):
            if a <= env_id < b:
                return k, env_id - a
        raise SimulationError(f"env id {env_id} out of range")  # unreachable after _ids

    @staticmethod
    def _join(states: list[BatchState]) -> BatchState:
        return BatchState(**{f.name: np.concatenate([getattr(s, f.name) for s in states])
                             for f in fields(BatchState)})

    # -- the Backend API ---------------------------------------------------
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel) -> None:
        parts = self._local(ids)
        self._all("_reset", [None if p is None else
                             (p[1], pos[p[0]], quat[p[0]], q[p[0]], qd[p[0]], lin_vel[p[0]], ang_vel[p[0]])
                             for p in parts])

    def _step(self, plan: ServoPlan) -> BatchState:
        refs = plan.rows_per_step()
        return self._join(self._all("_step", [(refs[a:b],) for a, b in self._slices]))

    def _apply_terrain_params(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=int)
        self._all("set_terrain_params", [None if p is None else
                              (p[1], self.friction[ids[p[0]]], self.shift[ids[p[0]]],
                               self.amplitude_scale[ids[p[0]]]) for p in self._local(ids)])

    def _apply_dynamics_params(self, ids: np.ndarray) -> None:
        ids = np.asarray(ids, dtype=int)
        self._all("set_dynamics_params", [None if p is None else
                  (p[1], self.mass_scale[ids[p[0]]], self.gain_scale[ids[p[0]]]) for p in self._local(ids)])

    def state(self) -> BatchState:
        """All environments' state, joined in env order."""
        return self._join(self._all("state", [() for _ in self._slices]))

    def _one(self, env_id: int, cmd: str, *args):
        k, local = self._owner(env_id)
        return self._all(cmd, [(local, *args) if j == k else None for j in range(len(self._slices))])[0]

    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        """The owning worker's :meth:`Backend.ray_heights`."""
        return self._one(env_id, "ray_heights", xy)

    def site_poses(self, env_id: int, names):
        """The owning worker's :meth:`Backend.site_poses`."""
        return self._one(env_id, "site_poses", names)

    def mass_properties(self):
        """Worker 0's :meth:`Backend.mass_properties` (every worker holds the same scene)."""
        return self._all("mass_properties", [()] + [None] * (len(self._slices) - 1))[0]

    def engine_resets(self) -> np.ndarray:
        """Every worker's :meth:`Backend.engine_resets`, in env order."""
        return np.concatenate(self._all("engine_resets", [() for _ in self._slices]))

    def get_physics_state(self) -> dict:
        """Every worker's physics state, joined in env order."""
        parts = self._all("get_physics_state", [() for _ in self._slices])
        return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}

    def set_physics_state(self, saved: dict) -> None:
        """Split a saved state over the workers and put each part back."""
        self._all("set_physics_state", [({k: v[a:b] for k, v in saved.items()},) for a, b in self._slices])
        for k in ("references", "friction", "shift", "amplitude_scale"):
            getattr(self, k)[:] = saved[k]

    def close(self) -> None:
        """Close every worker's backend and join the processes."""
        for c in getattr(self, "_conns", []):
            try:
                c.send(("close", ()))
                c.recv()
            except (EOFError, OSError, BrokenPipeError):
                pass
            c.close()
        for p in getattr(self, "_procs", []):
            p.join(timeout=5)
            if p.is_alive():
                p.terminate()
        self._conns, self._procs = [], []
