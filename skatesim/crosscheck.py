"""`skatesim crosscheck`: the same physics checks in every engine, side by side.

Each check compares an engine to something independent (the description, an
analytic result) and the engines to each other, so a user sees where they
agree and where they differ (contact, friction model, PD realisation).
"""
from __future__ import annotations

import math

import numpy as np

from skatesim.backends.engines import BACKENDS, REFERENCE_ENGINE, make_backend
from skatesim.description import Scene
from skatesim.progress import Progress
from skatesim.robots import load_robot
from skatesim.robots.probes import free_ball, free_wheel, rolling_acceleration
from skatesim.openloop import run_openloop
from skatesim.terrain import analytic_height, interpolation_bound, sinusoid_heightfield

ENGINES = BACKENDS  # every engine, MuJoCo C (the reference) first
G = 9.81  # m/s^2, the scenes' default gravity
# what each check must meet (the same bounds tests/test_reproduce.py asserts)
FREE_FALL_MAX = 0.01
SLOPE_MAX = 0.05
TERRAIN_SLACK_M = 0.002  # beyond the grid's interpolation bound
FK_MAX_M = {"pybullet": 1e-6, "warp": 1e-5}  # against MuJoCo C; warp is float32
OPENLOOP_RATIO = (0.75, 1.25)


def mass_error(engine: str, robot_name: str) -> float:
    """Largest relative error of masses and inertia matrices read back from the engine."""
    robot = load_robot(robot_name)
    with make_backend(engine, Scene(robot), 1) as sim:
        props = sim.mass_properties()
        stand_in = sim.inertia_stand_in
    worst = 0.0
    for b in robot.bodies:
        if b.inertial is None:
            continue
        m, inertia = props[b.name]
        inertia = inertia - stand_in(b)  # what the engine adds in place of what it cannot say
        worst = max(worst, abs(m - b.inertial.mass) / b.inertial.mass,
                    float(np.abs(inertia - b.inertial.matrix).max() / np.abs(b.inertial.matrix).max()))
    return worst


def fk_disagreement(n: int = 100, seed: int = 0, engines=ENGINES) -> dict:
    """Per engine, the largest distance (m) of its skate site positions from MuJoCo C's
    at random configurations."""
    robot = load_robot("robosimian")
    rng = np.random.default_rng(seed)
    ranges = np.array([j.range if j.range else (-math.pi, math.pi) for j in robot.joints])
    q = rng.uniform(ranges[:, 0], ranges[:, 1], size=(n, len(ranges)))
    pos = {}
    for engine in engines:
        with make_backend(engine, Scene(robot, gravity=(0, 0, 0)), 1) as sim:
            out = []
            for k in range(n):
                sim.reset([0], base_pos=(0, 0, 3.0), joint_pos=q[k])
                out.append([p for _, p in sim.site_poses(0, robot.skate_sites)])
            pos[engine] = np.array(out)
    return {e: float(np.abs(pos[e] - pos[REFERENCE_ENGINE]).max()) for e in engines if e != REFERENCE_ENGINE}


def terrain_errors(n: int = 200, seed: int = 0, engines=ENGINES) -> dict:
    """Ray-cast heights vs the analytic formula (m), after a shift and amplitude change."""
    terrain = sinusoid_heightfield(0.1, seed=3)
    rng = np.random.default_rng(seed)
    xy = np.column_stack([rng.uniform(2.0, 9.0, n), rng.uniform(-5.0, 5.0, n)])
    out = {"bound_m": interpolation_bound(terrain, 1.5)}
    heights = {}
    for engine in engines:
        with make_backend(engine, Scene(load_robot("simple"), terrain=terrain), 1) as sim:
            sim.set_terrain_params([0], shift=(0.5, -0.3), amplitude_scale=1.5)
            h = sim.ray_heights(0, xy)
        ref = analytic_height(terrain, xy[:, 0], xy[:, 1], shift=(0.5, -0.3), amplitude_scale=1.5)
        out[engine] = float(np.nanmax(np.abs(h - ref)))
        heights[engine] = h
    out["between_engines_m"] = max((float(np.nanmax(np.abs(heights[a] - heights[b])))
                                    for a in engines for b in engines if a < b), default=0.0)  # one engine: none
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


def openloop_distances(steps: int = 1000, engines=ENGINES, tick=lambda: None) -> dict:
    """Distance (m) the open-loop gait covers on each engine, per skate system, and ratios to
    MuJoCo C; ``tick()`` after each gait run."""
    def distance(system, e):
        d = run_openloop(system, e, steps).distance_x_m
        tick()
        return d

    out = {}
    for system in ("ss", "fs-cs"):
        d = {e: distance(system, e) for e in engines}
        for e in engines:
            if e != REFERENCE_ENGINE:
                ref = d[REFERENCE_ENGINE]
                d[f"ratio_{e}_over_{REFERENCE_ENGINE}"] = d[e] / ref if ref else math.nan
        out[system] = d
    return out


def failures(res: dict) -> list[str]:
    """The checks of ``res`` that miss their bound (empty: every engine passes)."""
    bad = []
    for e, err in res["free_fall_rel_error"].items():
        if not err < FREE_FALL_MAX:
            bad.append(f"free fall {e}: {err:.2%} >= {FREE_FALL_MAX:.0%}")
    for e, s in res["slope_acceleration"].items():
        if not abs(s["rel_error"]) < SLOPE_MAX:
            bad.append(f"slope {e}: {s['rel_error']:+.2%}")
    t = res["terrain_height_error_m"]
    for e in res["free_fall_rel_error"]:
        if not t[e] < t["bound_m"] + TERRAIN_SLACK_M:
            bad.append(f"terrain height {e}: {t[e]:.1e} m")
    for e, d in res["fk_disagreement_m"].items():
        if not d < FK_MAX_M.get(e, 1e-6):
            bad.append(f"FK {e}: {d:.1e} m from MuJoCo C")
    for system, d in res["openloop_distance_m"].items():
        for k, ratio in d.items():
            if k.startswith("ratio_") and not OPENLOOP_RATIO[0] < ratio < OPENLOOP_RATIO[1]:
                bad.append(f"open-loop {system} {k}: {ratio:.2f}")
    return bad


def run_crosscheck(steps: int = 1000, engines=ENGINES, quiet: bool = False) -> dict:
    """Every check in every engine of ``engines`` (MuJoCo C first: the others are compared to it);
    checks done / total and the ETA on stderr unless ``quiet``."""
    engines = tuple(engines)
    if engines[:1] != (REFERENCE_ENGINE,):
        raise ValueError(f"crosscheck engines must start with '{REFERENCE_ENGINE}' (the reference), got {engines}")
    E = len(engines)
    progress = Progress("crosscheck", total=2 * E + 2 + E + 2 * E + E, unit="checks", quiet=quiet)

    def ticked(value):
        progress.update()
        return value

    res = {"engines": list(engines),
           "mass_rel_error": {f"{r}/{e}": ticked(mass_error(e, r)) for r in ("simple", "robosimian") for e in engines},
           "fk_disagreement_m": ticked(fk_disagreement(engines=engines)),
           "terrain_height_error_m": ticked(terrain_errors(engines=engines)),
           "free_fall_rel_error": {e: ticked(free_fall_error(e)) for e in engines},
           "slope_acceleration": {}, "openloop_distance_m": openloop_distances(steps, engines, progress.update)}
    for e in engines:
        a, ref = ticked(slope_acceleration(e))
        res["slope_acceleration"][e] = {"measured": a, "analytic": ref, "rel_error": (a - ref) / ref}
    res["failures"] = failures(res)
    res["passed"] = not res["failures"]
    return res


def format_table(res: dict) -> str:
    """:func:`run_crosscheck`'s results as an aligned text table."""
    engines = res["engines"]
    rows = [("check", *engines, "reference")]

    def row(label, cell, ref):
        rows.append((label, *(cell(e) for e in engines), ref))

    for r in ("simple", "robosimian"):
        row(f"mass/inertia rel. error ({r})", lambda e: f"{res['mass_rel_error'][f'{r}/{e}']:.1e}", "description")
    fk = res["fk_disagreement_m"]
    row("FK skate sites from MuJoCo C (m)", lambda e: f"{fk[e]:.1e}" if e in fk else "", "MuJoCo C")
    t = res["terrain_height_error_m"]
    row("terrain height error (m)", lambda e: f"{t[e]:.1e}", f"formula, bound {t['bound_m']:.1e}")
    f = res["free_fall_rel_error"]
    row("free fall rel. error", lambda e: f"{f[e]:.2%}", "0.5 g t^2")
    s = res["slope_acceleration"]
    row("wheel on 10 deg slope (m/s^2)", lambda e: f"{s[e]['measured']:.4f}", f"{s['mujoco']['analytic']:.4f} analytic")
    for system, d in res["openloop_distance_m"].items():
        ratios = ", ".join(f"{k[6:-12]} {v:.2f}" for k, v in d.items() if k.startswith("ratio_"))
        row(f"open-loop gait distance, {system} (m)", lambda e: f"{d[e]:.2f}", f"over mujoco: {ratios}")
    rows.append(("passed", *[""] * len(engines), "yes" if res["passed"] else "; ".join(res["failures"])))
    w = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    return "\n".join("  ".join(c.ljust(w[i]) for i, c in enumerate(r)) for r in rows)
