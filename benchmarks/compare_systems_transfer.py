"""Issue 49: the ss policy on fs-cs with and without the task-space joint-rate slew.

    nice -n 10 python benchmarks/compare_systems_transfer.py seeds --backend mujoco
        closed loop, episode seeds 0-2: ss, simple-derived, ss + TaskSpaceSlew on the full robot's
        IK, fs-cs, fs-cs + TaskSpaceSlew
    nice -n 10 python benchmarks/compare_systems_transfer.py gaps --backend mujoco
        open loop on the policy's own ss references: body speed and the RMS y / phi gap of each
        ss variant to fs-cs, plain and slewed
    python benchmarks/compare_systems_transfer.py clipping
        one policy step through the IK with each joint clipped to its rate on its own (the
        backends' joint-space slew): where the fr skate actually goes in the first control step
    nice -n 10 python benchmarks/compare_systems_transfer.py gait --backend mujoco
        the open-loop gait (20 s) continuous and on the 0.01 lattice (the IK table's quantisation)
"""
from __future__ import annotations

import argparse
import warnings

import numpy as np

from skatesim.analysis import References, gait_references, quantised, replay, tracking_report
from skatesim.analysis.closed_loop import run_policy
from skatesim.analysis.references import joint_rate_slewed
from skatesim.ik import make_ik
from skatesim.kinematics import ForwardKinematics
from skatesim.robots import load_robot
from skatesim.train.ppo.policy import load_pretrained

POLICY = "straight_ss_mujoco_paper"


def _policy(backend):
    policy, env = load_pretrained(POLICY, num_envs=1, backend=backend)
    env.close()
    return policy, policy.config.env.replace(num_envs=1, backend=backend, num_threads=1)


def seeds(backend):
    policy, cfg = _policy(backend)
    print(f"| closed loop, {POLICY} ({backend}), episode seeds 0-2 | mean vx per seed (m/s) | mean | share of ss |\n"
          "| --- | --- | --- | --- |")
    base = None
    for label, c, kw in (("ss", cfg, {}), ("simple-derived", cfg, {"robot": load_robot("simple-derived")}),
                         ("ss + the full robot's joint-rate slew", cfg,
                          {"task_space_slew": True, "slew_limbs": load_robot("robosimian")}),
                         ("fs-cs table IK", cfg.replace(system="fs-cs"), {}),
                         ("fs-cs + task-space joint-rate slew", cfg.replace(system="fs-cs"), {"task_space_slew": True})):
        v = [run_policy(policy.act, c.replace(seed=s), **kw).mean_vx for s in range(3)]
        base = base or np.mean(v)
        print(f"| {label} | {' / '.join(f'{x:.3f}' for x in v)} | {np.mean(v):.3f} | {np.mean(v) / base:.0%} |",
              flush=True)


def gaps(backend):
    policy, cfg = _policy(backend)
    cfg = cfg.replace(init_joint_noise=0.0, init_velocity_noise=0.0)
    refs = References("ss-policy", cfg.dt * cfg.decimation, run_policy(policy.act, cfg).offsets)
    sl = joint_rate_slewed(refs, make_ik(load_robot("robosimian"), "function"))
    plain, slewed = replay("fs-cs", refs, backend), replay("fs-cs", sl, backend)
    print(f"| open loop, the policy's references ({backend}) | body vx | y gap to fs-cs (m) | phi gap to fs-cs (rad) "
          "| y gap to fs-cs+slew | phi gap to fs-cs+slew |\n| --- | --- | --- | --- | --- | --- |")
    for label, tr in (("ss (stiff)", replay("ss", refs, backend)),
                      ("simple-derived", replay("simple-derived", refs, backend)),
                      ("ss, slewed refs", replay("ss", sl, backend)),
                      ("simple-derived, slewed refs", replay("simple-derived", sl, backend)),
                      ("fs-cs", plain), ("fs-cs, slewed refs", slewed)):
        g = [np.sqrt(np.mean((tr.achieved[..., k] - o.achieved[..., k]) ** 2)) for o in (plain, slewed) for k in (1, 3)]
        print(f"| {label} | {tracking_report(tr).mean_body_vx:.3f} | " + " | ".join(f"{x:.4f}" for x in g) + " |",
              flush=True)


def clipping():
    full = load_robot("robosimian")
    ik, fk = make_ik(full, "function"), ForwardKinematics(full)
    act = [full.joint_names.index(a.joint) for a in full.actuators]
    q_nom = full.default_joint_vector()
    print("| asked (dx, dy, dz, dphi) | largest joint step (rad) | control steps at 1 rad/s | "
          "first step moves the fr skate by |\n| --- | --- | --- | --- |")
    for d in ((0, 0.01, 0, 0), (0, 0, 0, 0.01), (0, 0.01, 0, 0.01), (0, 0.01, 0, -0.01)):
        off = np.zeros((1, 4, 4))
        off[0, :] = d
        q0, q1 = ik.solve(ik.nominal[None])[0], ik.solve(ik.nominal[None] + off)[0]
        q = q_nom.copy()
        q[act] = q0 + np.clip(q1 - q0, -0.02, 0.02)
        moved = fk.skate_states(q)[0] - fk.skate_states(q_nom)[0]
        big = np.abs(q1 - q0)[:7].max()
        print(f"| {d} | {big:.4f} | {big / 0.02:.1f} | {tuple(round(float(x), 4) for x in moved)} |")


def gait(backend):
    g = gait_references(20.0)
    print(f"| open-loop gait, 20 s ({backend}) | body vx |\n| --- | --- |")
    for label, system, refs in (("ss", "ss", g), ("ss, on the 0.01 lattice", "ss", quantised(g, 0.01)),
                                ("fs-cs function IK, continuous", "fs-cs", g),
                                ("fs-cs table IK, on the 0.01 lattice", "fs-cs-table", quantised(g, 0.01))):
        print(f"| {label} | {tracking_report(replay(system, refs, backend, probe_loads=False)).mean_body_vx:.3f} |",
              flush=True)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("what", choices=("seeds", "gaps", "clipping", "gait"))
    ap.add_argument("--backend", default="mujoco")
    args = ap.parse_args()
    warnings.simplefilter("ignore")
    if args.what == "clipping":
        clipping()
    else:
        globals()[args.what](args.backend)


if __name__ == "__main__":
    main()
