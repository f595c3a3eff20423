"""`skatesim crosscheck`: the same physics checks in both engines, side by side.

Each check compares an engine to something independent (the description, an
analytic result) and the engines to each other, so a user sees where they
agree and where they differ (contact, friction model, PD realisation).
"""
from __future__ import annotations

import math

import numpy as np

from skatesim.backends.base import make_backend
from skatesim.description import Scene
from skatesim.robots import load_robot
from skatesim.robots.probes import free_ball, free_wheel, rolling_acceleration

ENGINES = ("mujoco", "pybullet")
G = 9.81  # m/s^2, the scenes' default gravity


def mass_error(engine: str, robot_name: str) -> float:
    """Largest relative error of masses and inertia matrices read back from the engine."""
    robot = load_robot(robot_name)
    with make_backend(engine, Scene(robot), 1) as sim:
        props = sim.mass_properties()
    if engine == "pybullet":
        from skatesim.backends.pybullet_batch import armature_augmentation
    worst = 0.0
    for b in robot.bodies:
        if b.inertial is None:
            continue
        m, inertia = props[b.name]
        if engine == "pybullet":
            inertia = inertia - armature_augmentation(b)  # the documented stand-in for armature
        worst = max(worst, abs(m - b.inertial.mass) / b.inertial.mass,
                    float(np.abs(inertia - b.inertial.matrix).max() / np.abs(b.inertial.matrix).max()))
    return worst


def fk_disagreement(n: int = 100, seed: int = 0) -> float:
    """Largest distance (m) between the engines' skate site positions at random configurations."""
    robot = load_robot("robosimian")
    rng = np.random.default_rng(seed)
    ranges = np.array([j.range if j.range else (-math.pi, math.pi) for j in robot.joints])
    q = rng.uniform(ranges[:, 0], ranges[:, 1], size=(n, len(ranges)))
    pos = {}
    for engine in ENGINES:
        with make_backend(engine, Scene(robot, gravity=(0, 0, 0)), 1) as sim:
            out = []
            for k in range(n):
                sim.reset([0], base_pos=(0, 0, 3.0), joint_pos=q[k])
                out.append([p for _, p in sim.site_poses(0, robot.skate_sites)])
            pos[engine] = np.array(out)
    return float(np.abs(pos["mujoco"] - pos["pybullet"]).max())


def terrain_errors(n: int = 200, seed: int = 0) -> dict:
    """Ray-cast heights vs the analytic formula (m), after a shift and amplitude change."""
    from skatesim.terrain import analytic_height, interpolation_bound, sinusoid_heightfield

    terrain = sinusoid_heightfield(0.1, seed=3)
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(2.0, 9.0, n), rng.uniform(-5.0, 5.0, n)])
    out = {"bound_m": interpolation_bound(terrain, 1.5)}
    heights = {}
    for engine in ENGINES:
        with make_backend(engine, Scene(load_robot("simple"), terrain=terrain), 1) as sim:
            sim.set_terrain_params([0], shift=(0.5, -0.3), amplitude_scale=1.5)
            h = sim.ray_heights(0, xy)
        ref = analytic_height(terrain, xy[:, 0], xy[:, 1], shift=(0.5, -0.3), amplitude_scale=1.5)
        out[engine] = float(np.nanmax(np.abs(h - ref)))
        heights[engine] = h
    out["between_engines_m"] = float(np.nanmax(np.abs(heights["mujoco"] - heights["pybullet"])))
    return out


def free_fall(engine: str, height: float = 0.5) -> dict[str, np.ndarray]:
    """A free ball dropped with its bottom ``height`` above flat ground, every physics step
    until the last one before the analytic contact time: time t (s), distance fallen (m),
    vertical velocity (m/s) and whether the ball touched the ground, one entry per step."""
    robot = free_ball()
    with make_backend(engine, Scene(robot, decimation=1), 1) as sim:
        z0 = robot.standing_height + height
        sim.reset([0], base_pos=(0, 0, z0))
        dt = sim.scene.dt
        steps = int(math.sqrt(2 * height / G) / dt) - 1
        out = {k: np.empty(steps) for k in ("t", "fallen", "vz")}
        out["touched"] = np.zeros(steps, dtype=bool)
        for k in range(steps):
            s = sim.step(np.zeros((1, 0)))
            out["t"][k] = (k + 1) * dt
            out["fallen"][k] = z0 - s.base_pos[0, 2]
            out["vz"][k] = s.base_lin_vel[0, 2]
            out["touched"][k] = s.torso_contact[0]
    return out


def free_fall_error(engine: str, height: float = 0.5) -> float:
    """Relative error of the fallen distance against 0.5 g t^2 at the last step before
    the ball has fallen 98 % of the height (the integrators' first-order error is dt/t,
    0.6 % there at dt = 2 ms)."""
    f = free_fall(engine, height)
    k = int(np.flatnonzero(f["fallen"] < 0.98 * height)[-1])
    exact = 0.5 * G * f["t"][k] ** 2
    return float(abs(f["fallen"][k] - exact) / exact)


def slope_acceleration(engine: str, slope_deg: float = 10.0) -> tuple[float, float]:
    """(measured, analytic) acceleration (m/s^2) of the wheel rolling down a slope."""
    slope = math.radians(slope_deg)
    robot = free_wheel()
    gravity = (G * math.sin(slope), 0.0, -G * math.cos(slope))  # the ground flat, gravity tilted
    with make_backend(engine, Scene(robot, gravity=gravity, decimation=5), 1) as sim:
        ts, xs = [], []
        for k in range(100):
            s = sim.step(np.zeros((1, 0)))
            ts.append((k + 1) * sim.scene.control_dt)
            xs.append(s.base_pos[0, 0])
    return float(2 * np.polyfit(ts[10:], xs[10:], 2)[0]), rolling_acceleration(robot, G, slope)


def openloop_distances(steps: int = 1000) -> dict:
    """Distance (m) the open-loop gait covers on each engine, per skate system, and their ratio."""
    from skatesim.openloop import run_openloop

    out = {}
    for system in ("ss", "fs-cs"):
        d = {e: run_openloop(system, e, steps).distance_x_m for e in ENGINES}
        d["ratio_pybullet_over_mujoco"] = d["pybullet"] / d["mujoco"] if d["mujoco"] else math.nan
        out[system] = d
    return out


def run_crosscheck(steps: int = 1000) -> dict:
    """Every check above on both engines, as one dict (what ``skatesim crosscheck --json`` prints)."""
    res = {"mass_rel_error": {f"{r}/{e}": mass_error(e, r) for r in ("simple", "robosimian") for e in ENGINES},
           "fk_disagreement_m": fk_disagreement(),
           "terrain_height_error_m": terrain_errors(),
           "free_fall_rel_error": {e: free_fall_error(e) for e in ENGINES},
           "slope_acceleration": {}, "openloop_distance_m": openloop_distances(steps)}
    for e in ENGINES:
        a, ref = slope_acceleration(e)
        res["slope_acceleration"][e] = {"measured": a, "analytic": ref, "rel_error": (a - ref) / ref}
    return res


def format_table(res: dict) -> str:
    """:func:`run_crosscheck`'s results as an aligned text table."""
    rows = [("check", "mujoco", "pybullet", "reference")]
    for r in ("simple", "robosimian"):
        rows.append((f"mass/inertia rel. error ({r})", f"{res['mass_rel_error'][f'{r}/mujoco']:.1e}",
                     f"{res['mass_rel_error'][f'{r}/pybullet']:.1e}", "description"))
    rows.append(("FK skate sites, engines apart (m)", "", f"{res['fk_disagreement_m']:.1e}", "each other"))
    t = res["terrain_height_error_m"]
    rows.append(("terrain height error (m)", f"{t['mujoco']:.1e}", f"{t['pybullet']:.1e}",
                 f"formula, bound {t['bound_m']:.1e}"))
    f = res["free_fall_rel_error"]
    rows.append(("free fall rel. error", f"{f['mujoco']:.2%}", f"{f['pybullet']:.2%}", "0.5 g t^2"))
    s = res["slope_acceleration"]
    rows.append(("wheel on 10 deg slope (m/s^2)", f"{s['mujoco']['measured']:.4f}", f"{s['pybullet']['measured']:.4f}",
                 f"{s['mujoco']['analytic']:.4f} analytic"))
    for system, d in res["openloop_distance_m"].items():
        rows.append((f"open-loop gait distance, {system} (m)", f"{d['mujoco']:.2f}", f"{d['pybullet']:.2f}",
                     f"ratio {d['ratio_pybullet_over_mujoco']:.2f}"))
    w = [max(len(r[i]) for r in rows) for i in range(4)]
    return "\n".join("  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows)
