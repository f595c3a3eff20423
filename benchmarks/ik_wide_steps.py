"""Joint steps between 1 cm / 0.01 rad neighbours over the whole fine wide box
(x, y, z +-0.1 m, phi +-0.3 rad), and what any IK could do at the worst ones.

    python benchmarks/ik_wide_steps.py [--sample 30] [--radial]

Builds the wide-box table at eps 0.01 (21 x 21 x 21 x 61 targets per skate,
about two minutes here; cached on disk), prints per lattice axis the largest
per-joint step and the share of neighbour pairs above 0.05 rad (and the largest
step with |y| <= 0.05 m), then for the
worst pairs and a random sample of the pairs above 0.05 the lower bound that
any solution of the same family must take (skatesim.redundancy.smallest_step).
With ``--radial`` it also takes, at the same pairs and at random pairs along
x, z and phi, the step of another resolution (skatesim.redundancy.radial_solution:
minimum-norm resolved rate from the nominal target), and how far it lies from ours.
"""
from __future__ import annotations

import argparse
import json
import time

import numpy as np

from skatesim.ik import SkateBox, make_ik
from skatesim.redundancy import radial_solution, smallest_step
from skatesim.robots import load_robot

LIMIT = 0.05


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=30, help="random pairs above the limit to bound")
    ap.add_argument("--radial", action="store_true", help="compare the radial resolved-rate resolution")
    args = ap.parse_args()
    robot = load_robot("robosimian")
    t0 = time.perf_counter()
    ik = make_ik(robot, "table", box=SkateBox.wide())
    print(f"wide table {ik.table.shape} ready in {time.perf_counter() - t0:.0f} s", flush=True)
    Q, offsets, nominal = ik.table, ik.box.offsets(), ik.kin.nominal_states
    out = {"limit_rad": LIMIT, "axes": {}}
    for axis, name in enumerate(("x", "y", "z", "phi"), start=1):
        d = np.abs(np.diff(Q, axis=axis)).max(-1)
        out["axes"][name] = {"worst_rad": float(d.max()), "share_above_limit": float((d > LIMIT).mean())}
        print(f"{name:>3}: worst step {d.max():.4f} rad, {100 * (d > LIMIT).mean():.2f} % of pairs above {LIMIT}",
              flush=True)
    ys = offsets[0, :, 0, 0, 1]
    narrow = Q[:, :, np.abs(ys) <= 0.05 + 1e-9]
    out["y_within_0.05_worst_rad"] = {name: float(np.abs(np.diff(narrow, axis=axis)).max())
                                      for axis, name in enumerate(("x", "y", "z", "phi"), start=1)}
    print("with |y| <= 0.05 m: worst step " + ", ".join(f"{k} {v:.4f}" for k, v in
                                                        out["y_within_0.05_worst_rad"].items()) + " rad", flush=True)
    d = np.abs(np.diff(Q, axis=2)).max(-1)  # y: the axis with most pairs above the limit
    above = np.argwhere(d > LIMIT)
    rng = np.random.default_rng(0)
    worst = above[np.argsort(-d[tuple(above.T)])[:4]]
    picks = [("worst", p) for p in worst] + [("random", p) for p in above[rng.choice(len(above), args.sample, False)]]
    rows = []
    for kind, (s, i, j, k, m) in picks:
        a, b = (s, i, j, k, m), (s, i, j + 1, k, m)
        bound = smallest_step(robot, int(s), nominal[s] + offsets[a[1:]], Q[a], nominal[s] + offsets[b[1:]], Q[b])
        rows.append({"kind": kind, "skate": int(s), "offset": offsets[a[1:]].round(3).tolist(),
                     "ours_rad": float(d[a]), "lower_bound_rad": bound})
    for kind in ("worst", "random"):
        r = [x for x in rows if x["kind"] == kind]
        lb = np.array([x["lower_bound_rad"] for x in r])
        print(f"{kind:>6} {len(r)} y pairs above {LIMIT}: ours {min(x['ours_rad'] for x in r):.4f}-"
              f"{max(x['ours_rad'] for x in r):.4f} rad, lower bound {lb.min():.4f}-{lb.max():.4f} rad, "
              f"{int((lb > LIMIT).sum())} of {len(r)} beyond any IK")
    out["pairs"] = rows
    if args.radial:
        out["radial"] = compare_radial(robot, ik, picks, d, rng)
    print(json.dumps(out))


def compare_radial(robot, ik, picks, d_y, rng, per_axis: int = 40) -> dict:
    Q, offsets = ik.table, ik.box.offsets()
    center = tuple(int(c) for c in -ik.box.k_lo)  # the nominal target's lattice index

    def radial(s, idx):
        return radial_solution(robot, int(s), offsets[tuple(idx)], Q[(int(s),) + center])

    steps, drift = [], []
    for kind, (s, i, j, k, m) in picks:
        qa, qb = radial(s, (i, j, k, m)), radial(s, (i, j + 1, k, m))
        steps.append(float(np.abs(qa - qb).max()))
        drift.append(float(np.abs(qa - Q[s, i, j, k, m]).max()))
    steps = np.array(steps)
    res = {"y_pairs": len(picks), "y_pairs_below_limit": int((steps < LIMIT).sum()),
           "y_worst_rad": float(steps.max()), "largest_distance_from_ours_rad": float(max(drift))}
    print(f"radial at the same {len(picks)} y pairs: {res['y_pairs_below_limit']} below {LIMIT}, worst "
          f"{steps.max():.4f} rad (ours there {min(d_y[tuple(p)] for _, p in picks):.4f}-"
          f"{max(d_y[tuple(p)] for _, p in picks):.4f}); up to {max(drift):.3f} rad from ours", flush=True)
    for axis, name in ((1, "x"), (3, "z"), (4, "phi")):
        worst = 0.0
        for _ in range(per_axis):
            s = int(rng.integers(Q.shape[0]))
            a = [int(rng.integers(n)) for n in Q.shape[1:5]]
            a[axis - 1] = min(a[axis - 1], Q.shape[axis] - 2)
            b = list(a)
            b[axis - 1] += 1
            worst = max(worst, float(np.abs(radial(s, a) - radial(s, b)).max()))
        ours = float(np.abs(np.diff(Q, axis=axis)).max())
        res[f"{name}_random_{per_axis}_worst_rad"] = worst
        print(f"radial at {per_axis} random {name} pairs: worst {worst:.4f} rad (ours over all {name} pairs "
              f"{ours:.4f})", flush=True)
    return res


if __name__ == "__main__":
    main()
