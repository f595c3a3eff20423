"""Issue 49: which factor costs the ss policy its speed on fs-cs, one at a time.

Runs the shipped ss policy (straight_ss_mujoco_paper, deterministic, one 1000-step episode,
seed 0) in closed loop on variants of the simple system that take one factor from the full
robot's limbs (robots/derive.py) and on variants of fs-cs, and prints the mean forward speed
of each. Then replays the policy's own ss references open loop on ss, simple-derived and
fs-cs and prints the tracking table. Usage:
    nice -n 10 python benchmarks/compare_systems_factors.py [--backend mujoco] [--steps 1000]
"""
from __future__ import annotations

import argparse
import dataclasses
import time
import warnings

from skatesim.analysis import References, compare, format_table
from skatesim.analysis.closed_loop import run_policy
from skatesim.description import Robot
from skatesim.train.ppo.policy import load_pretrained as load
from skatesim.robots import load_robot
from skatesim.robots.derive import derived_simple_params
from skatesim.robots.simple import SimpleParams, simple


def ss_variants() -> dict[str, Robot]:
    d, s = derived_simple_params(load_robot("robosimian")), SimpleParams()

    def slides(f):
        return tuple({**a, f: b[f]} for a, b in zip(s.slides, d.slides))

    def mix(**kw):
        return simple("simple", dataclasses.replace(s, **kw))

    return {
        "ss (stiff)": simple(),
        "speed limits": mix(slides=slides("velocity_limit"), yaw={**s.yaw, "velocity_limit": d.yaw["velocity_limit"]}),
        "y/phi speed limits only": mix(slides=(s.slides[0], {**s.slides[1], "velocity_limit": d.slides[1]["velocity_limit"]}, s.slides[2]),
                                       yaw={**s.yaw, "velocity_limit": d.yaw["velocity_limit"]}),
        "stiffness+damping": mix(slides=tuple({**a, "kp": b["kp"], "kd": b["kd"]} for a, b in zip(s.slides, d.slides)),
                                 yaw={**s.yaw, "kp": d.yaw["kp"], "kd": d.yaw["kd"]}),
        "z compliance only": mix(slides=(s.slides[0], s.slides[1], {**s.slides[2], "kp": d.slides[2]["kp"], "kd": d.slides[2]["kd"]})),
        "force limits": mix(slides=slides("torque_limit"), yaw={**s.yaw, "torque_limit": d.yaw["torque_limit"]}),
        "masses (reflected)": mix(upper_mass=d.upper_mass, lower_mass=d.lower_mass, lower_izz=d.lower_izz,
                                  torso_masses=d.torso_masses),
        "all (simple-derived)": simple("simple", d),
    }


def fs_variants() -> dict[str, Robot]:
    full = load_robot("robosimian")

    def scaled(f, k):
        return dataclasses.replace(full, actuators=tuple(dataclasses.replace(a, **{f: getattr(a, f) * k})
                                                         for a in full.actuators))

    return {"fs-cs": full, "fs-cs joint speed x3": scaled("velocity_limit", 3.0),
            "fs-cs joint kp x2": scaled("kp", 2.0), "fs-cs joint torque x2": scaled("torque_limit", 2.0)}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--backend", default="mujoco")
    ap.add_argument("--steps", type=int, default=1000)
    ap.add_argument("--skip-fs", action="store_true")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    policy, env = load("straight_ss_mujoco_paper", num_envs=1, backend=args.backend)
    env.close()
    cfg = policy.config.env.replace(num_envs=1, backend=args.backend, num_threads=1)
    act = policy.act
    print(f"| variant ({args.backend}) | mean vx (m/s) | return | fell | s |\n| --- | --- | --- | --- | --- |")
    base = None
    for name, robot in ss_variants().items():
        t0 = time.time()
        r = run_policy(act, cfg, robot, args.steps)
        base = base or r
        print(f"| {name} | {r.mean_vx:.3f} | {r.episode_return:.1f} | {r.fell} | {time.time() - t0:.0f} |", flush=True)
    if not args.skip_fs:
        for ik in ("table", "function"):
            for name, robot in fs_variants().items():
                if ik == "function" and name != "fs-cs":
                    continue
                t0 = time.time()
                r = run_policy(act, cfg.replace(system="fs-cs", ik_mode=ik), robot, args.steps)
                print(f"| {name} ({ik} IK) | {r.mean_vx:.3f} | {r.episode_return:.1f} | {r.fell} | {time.time() - t0:.0f} |",
                      flush=True)
    refs = References("ss-policy", cfg.dt * cfg.decimation, base.offsets)
    for other in ("simple-derived", "fs-cs-table"):
        print()
        print(format_table(compare(refs, "ss", other, args.backend)))


if __name__ == "__main__":
    main()
