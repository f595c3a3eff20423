"""MuJoCo Warp batch: one MJWarp world per environment, on a GPU or Warp's CPU device.

The model is the same ``compile_scene`` output MujocoBatch steps, put on the
device once. What differs per environment lives in per-world arrays, written in
place (a captured graph holds their addresses, so they are never replaced):

- friction: a per-world ``geom_friction`` (MJWarp batches it natively);
- terrain shift: the terrain geom's ``d.geom_xpos`` per world. MJWarp computes
  the pose of world-attached geoms once, in ``put_data``, so editing
  ``geom_pos`` would silently do nothing; ``geom_xpos`` survives ``step``;
- amplitude: ``hfield_size`` is one array shared by all worlds, so the model is
  compiled with K identical height-field copies ("slots", ``amplitude_slots``)
  and each world points at one through a per-world ``geom_dataid``; a slot's
  elevation is set when a world asks for a new scale and no other world uses
  it. With more distinct scales in use than slots, a world gets the nearest slot's
  scale (logged once; ``amplitude_scale`` then holds the scale really in force).
  The terrain's bounding box (``geom_aabb``, ``geom_rbound``) is per world too,
  so a taller field is not culled by the broad phase.

One control step is ``decimation`` x (servo references slewed on the device ->
``mjw.step``, whose general actuators with affine bias are the PD law ->
contact sensors max-accumulated), recorded once as a Warp graph and replayed
(``use_graph=False`` runs the same launches one by one).

Limits: ``njmax`` (constraint rows) is per world; an overflow there makes that
environment's state non-finite in :meth:`state`, so the env's divergence guard
resets and counts it, or (``on_overflow="raise"``) raises. ``nconmax`` is
pooled over all worlds; MJWarp flags its overflow in every world, so it always
raises a SimulationError naming the limit to raise.

Differences from MuJoCo C the tests bound: float32 throughout (flat-ground
states agree within 1e-5), and height-field contacts (MJWarp keeps at most 4
per geom pair and drops near-duplicates), so on a sinusoid trajectories agree
statistically, not bit for bit.
"""
from __future__ import annotations

import logging
import time

import mujoco
import numpy as np

from skatesim.arrays import is_tensor
from skatesim.backends.base import Backend, SimulationError
from skatesim.backends.servo import BatchState, ServoPlan
from skatesim.backends.mujoco_compile import (batch_state, compile_scene, mass_table, terrain_elevation,
                                              terrain_positions)
from skatesim.backends.warp_kernels import default_cache_dir, init_warp, kernels
from skatesim.description import Scene
from skatesim.rotations import rotate_inverse

__all__ = ["OVERFLOW_MODES", "WarpBatch", "compile_kernels", "default_cache_dir", "init_warp"]

log = logging.getLogger("skatesim.warp")

OVERFLOW_MODES = ("reset", "raise")
DEFAULT_AMPLITUDE_SLOTS = 64
_SLOT_MATCH = 1e-12  # two amplitude scales closer than this share a slot


def _host(arr) -> np.ndarray:
    """A host copy of a Warp array (never a view of it, on any device)."""
    return np.array(arr.numpy(), copy=True)


class WarpBatch(Backend):
    """N environments as N MJWarp worlds of one compiled scene.

    Args:
        scene: the scene to compile (the same ``compile_scene`` as MujocoBatch).
        num_envs: worlds.
        device: Warp device, e.g. ``"cuda:0"`` or ``"cpu"`` (default: Warp's preferred one).
        nconmax: contacts per world, pooled over the worlds (default 64).
        njmax: constraint rows per world, a hard per-world limit (default 256).
        amplitude_slots: height-field copies for per-world amplitudes
            (default ``min(num_envs, 64)``; ignored on flat ground).
        use_graph: replay one captured graph per control step (False: plain launches).
        on_overflow: ``"reset"`` (the env treats the world as diverged) or ``"raise"``.
        cache_dir: Warp kernel cache (default ``$WARP_CACHE_PATH`` or ``~/.cache/warp``).
    """

    name = "warp"
    has_device_state = True  # device_state(): wp.to_torch views copied on the device

    def __init__(self, scene: Scene, num_envs: int, device: str | None = None, nconmax: int = 64,
                 njmax: int = 256, amplitude_slots: int | None = None, use_graph: bool = True,
                 on_overflow: str = "reset", cache_dir: str | None = None):
        super().__init__(scene, num_envs)
        for name, v in (("nconmax", nconmax), ("njmax", njmax)):
            if not (isinstance(v, (int, np.integer)) and v >= 1):
                raise SimulationError(f"{name} must be a positive integer, got {v!r}")
        if on_overflow not in OVERFLOW_MODES:
            raise SimulationError(f"on_overflow must be one of {OVERFLOW_MODES}, got {on_overflow!r}")
        wp = self._wp = init_warp(cache_dir)
        import mujoco_warp as mjw

        self._mjw = mjw
        try:
            self.device = wp.get_device(device) if device is not None else wp.get_preferred_device()
        except (RuntimeError, ValueError) as e:
            raise SimulationError(f"unknown Warp device {device!r}: {e}") from None
        self._K = kernels()
        n = self.num_envs
        flat = scene.terrain.is_flat
        slots = 1 if flat else int(amplitude_slots or min(n, DEFAULT_AMPLITUDE_SLOTS))
        if slots < 1:
            raise SimulationError(f"amplitude_slots must be >= 1, got {amplitude_slots!r}")
        self.compiled = c = compile_scene(scene, hfield_copies=slots)
        self.model = mjm = c.model
        self.nconmax, self.njmax, self.on_overflow, self.use_graph = int(nconmax), int(njmax), on_overflow, use_graph
        self._nq, self._nv, self._nu, self._nsens = mjm.nq, mjm.nv, mjm.nu, mjm.nsensordata
        batched = {"geom_friction": n}
        if not flat:
            batched.update(geom_dataid=n, geom_aabb=n, geom_rbound=n)
        mjd = mujoco.MjData(mjm)
        # put_data starts every world from this state, clear of the ground so that no
        # contact limit is checked before reset() places the robots
        mjd.qpos[2] = scene.robot.standing_height + 10.0
        mjd.qpos[c.qpos_index] = scene.robot.default_joint_vector()
        mujoco.mj_forward(mjm, mjd)
        with wp.ScopedDevice(self.device):
            self.m = mjw.put_model(mjm, batch_sizes=batched)
            self.m.opt.warn_overflow = 0  # reported through d.overflow instead of printf
            self.d = mjw.put_data(mjm, mjd, nworld=n, nconmax=self.nconmax, njmax=self.njmax)
            f32 = wp.float32
            self._ref0 = wp.zeros((n, self._nu), dtype=f32)
            self._target = wp.zeros((n, self._nu), dtype=f32)
            self._vmax_dt = wp.array((self.vmax * scene.dt).astype(np.float32), dtype=f32)
            self._acc = wp.zeros((n, self._nsens), dtype=f32)
            self._reset_mask = wp.zeros(n, dtype=bool)
            self._terrain_xpos = wp.zeros(n, dtype=wp.vec3)
        # host mirrors of the per-world model fields, written back whole with assign()
        # (copies: on the CPU device numpy() is a view, which would hide a missing assign)
        self._friction = _host(self.m.geom_friction)
        self._slot_scale = np.ones(slots)
        self._world_slot = np.zeros(n, dtype=int)
        if not flat:
            self._dataid = _host(self.m.geom_dataid)
            self._aabb = _host(self.m.geom_aabb)
            self._rbound = _host(self.m.geom_rbound)
            self._hsize = _host(self.m.hfield_size)
        self._slot_warned = False
        self.overflowed = np.zeros(n, dtype=bool)  # worlds whose last control step overflowed njmax
        self.overflow_count = 0
        self._graph = None
        self._torch_views: dict[int, object] = {}  # torch views of the reference arrays (_put)
        self._apply_terrain_params(np.arange(n))
        self.reset()

    # -- terrain parameters: per-world arrays, updated in place --------------
    def _slot_for(self, i: int, scale: float) -> int:
        """A height-field copy for world ``i`` at ``scale``: the one already at that scale,
        a free one (set to it), or the nearest (the scale actually used is written back)."""
        ss = self._slot_scale
        match = np.flatnonzero(np.abs(ss - scale) < _SLOT_MATCH)
        if match.size:
            return int(match[0])
        use = np.bincount(np.delete(self._world_slot, i), minlength=len(ss))
        free = np.flatnonzero(use == 0)
        if free.size:
            k = int(free[0])
            ss[k] = scale
            return k
        k = int(np.argmin(np.abs(ss - scale)))
        if not self._slot_warned:
            log.warning("warp: more distinct amplitude scales than amplitude_slots=%d; worlds get the "
                        "nearest slot's scale (raise amplitude_slots for exact amplitudes)", len(ss))
            self._slot_warned = True
        self.amplitude_scale[i] = ss[k]
        return k

    def _apply_terrain_params(self, ids):
        c = self.compiled
        tid = c.terrain_geom_id
        self._friction[ids, tid, 0] = self.friction[ids]
        self.m.geom_friction.assign(self._friction)
        if c.hfield_id >= 0:
            for i in ids:
                self._world_slot[i] = self._slot_for(int(i), float(self.amplitude_scale[i]))
            base = self.model.hfield_size[c.hfield_id, 3]
            elev = terrain_elevation(c, self._slot_scale)
            self._hsize[:, 2] = elev
            self.m.hfield_size.assign(self._hsize)
            w_elev = elev[self._world_slot]
            self._dataid[:, tid] = np.asarray(c.hfield_ids)[self._world_slot]
            # MuJoCo's box for a height field: z from -base to +elevation
            self._aabb[:, tid, 0, 2] = 0.5 * (w_elev - base)
            self._aabb[:, tid, 1, 2] = 0.5 * (w_elev + base)
            half = self._aabb[:, tid, 1]
            self._rbound[:, tid] = np.sqrt(half[:, 0] ** 2 + half[:, 1] ** 2 + np.maximum(w_elev, base) ** 2)
            for arr, host in ((self.m.geom_dataid, self._dataid), (self.m.geom_aabb, self._aabb),
                              (self.m.geom_rbound, self._rbound)):
                arr.assign(host)
        # after the slots: a world may have been given the nearest slot's scale
        pos = terrain_positions(c, self.shift, self.amplitude_scale)
        self._terrain_xpos.assign(pos.astype(np.float32))
        self._write_terrain_pose()

    def _write_terrain_pose(self):
        wp = self._wp
        wp.launch(self._K.set_geom_xpos, dim=self.num_envs, device=self.device,
                  inputs=[self._terrain_xpos, self.compiled.terrain_geom_id], outputs=[self.d.geom_xpos])

    # -- state -------------------------------------------------------------
    def _reset(self, ids, pos, quat, q, qd, lin_vel, ang_vel):
        c, wp = self.compiled, self._wp
        mask = np.zeros(self.num_envs, dtype=bool)
        mask[ids] = True
        self._reset_mask.assign(mask)
        with wp.ScopedDevice(self.device):
            self._mjw.reset_data(self.m, self.d, reset=self._reset_mask)
        qpos, qvel = _host(self.d.qpos), _host(self.d.qvel)
        qpos[ids, :3], qpos[ids, 3:7] = pos, quat
        qpos[np.ix_(ids, c.qpos_index)] = q
        qvel[ids, :3] = lin_vel
        qvel[ids, 3:6] = rotate_inverse(quat, ang_vel)  # the free joint's angular velocity is body-frame
        qvel[np.ix_(ids, c.qvel_index)] = qd
        self.d.qpos.assign(qpos)
        self.d.qvel.assign(qvel)
        acc = _host(self._acc)
        acc[ids] = 0.0
        self._acc.assign(acc)
        self._write_terrain_pose()  # reset_data recomputes nothing for world geoms, but be explicit
        self.overflowed[ids] = False

    def _launch_control_step(self):
        """The launches of one control step (captured once into a graph, or run as they are)."""
        wp, K, n = self._wp, self._K, self.num_envs
        wp.launch(K.clear_step, dim=(n, max(self._nsens, 1)), inputs=[self._acc, self.d.overflow])
        for k in range(1, self.scene.decimation + 1):
            wp.launch(K.slew, dim=(n, self._nu), inputs=[self._ref0, self._target, self._vmax_dt, float(k)],
                      outputs=[self.d.ctrl])
            self._mjw.step(self.m, self.d)
            if self._nsens:
                wp.launch(K.accumulate_max, dim=(n, self._nsens), inputs=[self.d.sensordata, self._acc])

    def _put(self, dst, x) -> None:
        """Write servo references ``x`` (N, n_actuators) into the float32 Warp array ``dst``: a
        device tensor on the device (no host copy), a host array by ``assign``."""
        if is_tensor(x):
            wp = self._wp
            view = self._torch_views.get(id(dst))
            if view is None:  # the graph holds dst's address: one view of it, kept
                view = self._torch_views[id(dst)] = wp.to_torch(dst)
            view.copy_(x)  # on torch's stream; the last step's launches are done (overflow read)
            if self.device.is_cuda:  # Warp's launches wait for that copy
                wp.get_stream(self.device).wait_stream(wp.stream_from_torch(x.device))
        else:
            dst.assign(np.asarray(x, dtype=np.float32))

    def _step(self, plan: ServoPlan) -> BatchState:
        """The references of every physics step are slewed on the device from the plan's start
        reference and target (explicit rows, ``step_references``, are not supported)."""
        if plan.explicit:
            raise SimulationError("WarpBatch slews the servo references on the device: step_references "
                                  "(explicit rows) is not supported; use step(targets)")
        self._put(self._ref0, plan.start)
        self._put(self._target, plan.target)
        wp = self._wp
        with wp.ScopedDevice(self.device):
            if not self.use_graph:
                self._launch_control_step()
            elif self._graph is None:
                # this step runs plainly (compiling every kernel); then its launches are
                # recorded, not run, into the graph the next steps replay
                self._launch_control_step()
                with wp.ScopedCapture(device=self.device) as cap:
                    self._launch_control_step()
                self._graph = cap.graph
            else:
                wp.capture_launch(self._graph)
        self._check_overflow()
        # reading the state waits for the device
        return self.device_state() if self.state_on_device else self.state()

    def _check_overflow(self):
        from mujoco_warp import OverflowType as O

        flags = self.d.overflow.numpy()
        pooled = int(np.bitwise_or.reduce(flags)) & int(O.BROADPHASE | O.NARROWPHASE)
        if pooled:
            raise SimulationError(
                f"MJWarp contact overflow: more than nconmax={self.nconmax} contacts per world "
                f"(pooled over {self.num_envs} worlds); raise nconmax (WarpBatch(nconmax=...), "
                f"--set env.warp.nconmax=...)")
        per_world = (flags & int(O.NEFC | O.NJMAX_NNZ)) != 0
        if per_world.any():
            if self.on_overflow == "raise":
                raise SimulationError(
                    f"MJWarp constraint overflow in env(s) {np.flatnonzero(per_world).tolist()}: more than "
                    f"njmax={self.njmax} constraint rows; raise njmax (WarpBatch(njmax=...), --set env.warp.njmax=...)")
            self.overflow_count += int(per_world.sum())
            log.warning("warp: njmax=%d exceeded in env(s) %s; their state is reported as diverged",
                        self.njmax, np.flatnonzero(per_world).tolist())
        self.overflowed = per_world

    def device_state(self) -> BatchState:
        """The current state of all worlds as float64 torch tensors on the Warp device (read
        through ``wp.to_torch``, no host copy); overflowed worlds get NaN base velocity."""
        wp = self._wp
        qpos, qvel, acc = (wp.to_torch(a) for a in (self.d.qpos, self.d.qvel, self._acc))
        s = batch_state(self.compiled, qpos.double(), qvel.double(), acc)
        if self.overflowed.any():  # host flags, read by _check_overflow every step
            s.base_lin_vel[qpos.new_tensor(self.overflowed, dtype=bool)] = float("nan")
        return s

    def state(self) -> BatchState:
        """The current state of all worlds, copied to the host; overflowed worlds get NaN base velocity."""
        qpos = self.d.qpos.numpy().astype(np.float64)
        qvel = self.d.qvel.numpy().astype(np.float64)
        s = batch_state(self.compiled, qpos, qvel, self._acc.numpy())
        s.base_lin_vel[self.overflowed] = np.nan  # an overflowed world's physics is wrong: the env resets it
        return s

    # -- probes for tests and cross-checks ---------------------------------
    def ray_heights(self, env_id: int, xy: np.ndarray) -> np.ndarray:
        """Ground height under each (x, y) in one world by downward rays; a ray that hits the
        robot first is cast again from just below that hit (up to 8 times)."""
        wp, mjw = self._wp, self._mjw
        env_id = self.env_index(env_id)
        xy = np.asarray(xy, dtype=float).reshape(-1, 2)
        nray, tid = len(xy), self.compiled.terrain_geom_id
        z = np.full(nray, 50.0)
        out = np.full(nray, np.nan)
        todo = np.arange(nray)
        with wp.ScopedDevice(self.device):
            mjw.kinematics(self.m, self.d)
            for _ in range(8):
                if not todo.size:
                    break
                k = len(todo)
                pnt = np.zeros((1, k, 3), dtype=np.float32)  # the same rays in every world
                pnt[0, :, :2], pnt[0, :, 2] = xy[todo], z[todo]
                vec = np.zeros_like(pnt)
                vec[..., 2] = -1.0
                dist = wp.zeros((self.num_envs, k), dtype=wp.float32)
                geomid = wp.zeros((self.num_envs, k), dtype=wp.int32)
                normal = wp.zeros((self.num_envs, k), dtype=wp.vec3)
                mjw.rays(self.m, self.d, wp.array(pnt, dtype=wp.vec3), wp.array(vec, dtype=wp.vec3),
                         wp.types.vector(6, wp.int32)(-1, -1, -1, -1, -1, -1), True,
                         wp.full(k, -1, dtype=wp.int32), dist, geomid, normal)
                dist, geomid = dist.numpy()[env_id].astype(float), geomid.numpy()[env_id]
                terrain = (dist >= 0) & (geomid == tid)
                out[todo[terrain]] = z[todo[terrain]] - dist[terrain]
                again = (dist >= 0) & (geomid != tid)  # the robot was in the way
                z[todo[again]] -= dist[again] + 1e-4
                todo = todo[again]
        return out

    def mass_properties(self):
        """Per body: (mass, COM inertia in the body frame) from world 0's model arrays."""
        mass, inertia, iquat = (a.numpy()[0] for a in (self.m.body_mass, self.m.body_inertia, self.m.body_iquat))
        return mass_table(self.scene.robot, self.model, mass, inertia, iquat)

    def site_poses(self, env_id: int, names) -> list[tuple[np.ndarray, np.ndarray]]:
        """World rotation and position of the named sites in one environment (forward kinematics)."""
        wp = self._wp
        env_id, names = self.env_index(env_id), self._site_names(names)
        with wp.ScopedDevice(self.device):
            self._mjw.kinematics(self.m, self.d)
        xpos, xmat = self.d.site_xpos.numpy()[env_id], self.d.site_xmat.numpy()[env_id]
        ids = [self.model.site(n).id for n in names]
        return [(xmat[i].reshape(3, 3).astype(float), xpos[i].astype(float)) for i in ids]

    def close(self):
        """Drop the captured CUDA graph."""
        self._graph = None


def compile_kernels(scenes, device: str | None = None, cache_dir: str | None = None, progress=None) -> list[dict]:
    """Compile (or load from the kernel cache) every kernel of ``scenes`` ((label, Scene)
    pairs; ``skatesim.warmup`` gives the envs' own), one captured control step each.
    Returns seconds per scene; ``progress(line)`` is told of each."""
    rows = []
    for label, scene in scenes:
        t0 = time.perf_counter()
        with WarpBatch(scene, 2, device=device, cache_dir=cache_dir) as b:
            b.step(b.references.copy())
            b.step(b.references.copy())  # the graph replay
            dev = str(b.device)
        rows.append({"scene": label, "seconds": round(time.perf_counter() - t0, 2), "device": dev})
        if progress:
            progress(f"warp-warmup: {label} on {dev} in {rows[-1]['seconds']:.1f} s")
    return rows
