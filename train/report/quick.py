"""The quick reproduction's report: figures, tables and a claims table whose every row
names the source of its numbers and is judged only where the numbers can decide it."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skatesim import pretrained
from skatesim.train.evaluation.amplitude import CLAIM as AMPLITUDE_CLAIM
from skatesim.train.evaluation.amplitude import amplitude_claim, amplitude_table, plot_amplitude_sweep
from skatesim.train.report.sources import (FSCS, FSJS, GOAL, GOAL_PYBULLET, SHIPPED, SS, TRAINED_NOW, TRANSFER,
                                          full_run_source, shipped)

UNDECIDED = "undecided at this size"
ENGINE_CLAIM = "project goal: the goal policy loses <= 15 success points in the other engine"


# every claim is directional (a above b): decided at 95 % one-sided, z = 1.645 standard errors
Z = 1.645
MIN_EPISODES_FOR_COUNTS = 10  # fewer episodes: a success count decides nothing


def separated(a: float, sa: float, na: int, b: float, sb: float, nb: int) -> str:
    """'greater', 'smaller' or 'undecided': a - b against Z standard errors of the two means
    (``sa``, ``sb``: the episodes' standard deviations); one episode a side decides nothing."""
    if min(na, nb) < 2:
        return "undecided"
    margin = Z * math.hypot(sa / math.sqrt(max(na - 1, 1)), sb / math.sqrt(max(nb - 1, 1)))
    return "greater" if a - b > margin else "smaller" if b - a > margin else "undecided"


def proportions_differ(k1: int, n1: int, k2: int, n2: int) -> str:
    """'greater', 'smaller' or 'undecided' for success counts k of n: Z standard errors of
    the difference of the two rates (pooled), and at least MIN_EPISODES_FOR_COUNTS each."""
    if min(n1, n2) < MIN_EPISODES_FOR_COUNTS:
        return "undecided"
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(max(p * (1 - p) * (1 / n1 + 1 / n2), 1e-12))
    d = k1 / n1 - k2 / n2
    return "greater" if d > Z * se else "smaller" if d < -Z * se else "undecided"


def cross_engine_matrix(R: dict) -> list[dict]:
    """The shipped goal policies x engines on the first held-out terrains: per policy its
    successes in each engine, the points lost away from home and their standard error."""
    cells = [(GOAL, "mujoco", R.get("goal_policy_mujoco"), R.get("goal_policy_pybullet")),
             (GOAL_PYBULLET, "pybullet", R.get("goal_pybullet_policy_mujoco"), R.get("goal_pybullet_policy_pybullet"))]
    out = []
    for policy, trained, on_mj, on_pb in cells:
        if not (on_mj and on_pb):
            continue
        n = min(on_mj["episodes"], on_pb["episodes"])  # the MuJoCo policy at home ran all 100: its first n
        counts = {"mujoco": sum(e["success"] for e in on_mj["per_episode"][:n]),
                  "pybullet": sum(e["success"] for e in on_pb["per_episode"][:n])}
        other = "pybullet" if trained == "mujoco" else "mujoco"
        home = counts[trained]
        se = math.sqrt(max(home / n * (1 - home / n), 1 / n) / n) * math.sqrt(2)  # a difference of two counts
        out.append({"policy": policy, "trained": trained, "other": other, "episodes": n, **counts,
                    "loss": 100 * (home - counts[other]) / n, "se": 100 * se})
    return out


def engine_verdict(matrix: list[dict], limit: float = 15.0) -> str:
    """The engine goal over every policy of the matrix: 'no' if one loss is decidedly above
    ``limit`` points, 'yes' if every loss is decidedly at most that, else undecided."""
    if any(m["episodes"] < MIN_EPISODES_FOR_COUNTS for m in matrix):
        return UNDECIDED
    if any(m["loss"] - Z * m["se"] > limit for m in matrix):
        return "no"
    return "yes" if all(m["loss"] + Z * m["se"] <= limit for m in matrix) else UNDECIDED


def _full_curve(name: str) -> dict:
    from skatesim.train.report.sources import read_curve as _read_curve

    return _read_curve(pretrained.curve_path(name))


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    return plt


def fig_ss_live(live: dict, out: Path) -> str:
    """Left: training return, live and the full run's; right: checkpoint speed against the gait's."""
    plt = _plt()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    full = _full_curve(SS)
    a.plot(np.array(full["env_steps"]) / 1e3, full["mean_return"], color="grey", lw=1,
           label=f"full run ({full_run_source().split('of ', 1)[1]})")
    a.plot(np.array(live["curve"]["env_steps"]) / 1e3, live["curve"]["mean_return"], color="tab:blue", lw=2,
           label="trained now")
    a.set_xlabel("env steps (thousands)")
    a.set_ylabel("training mean return")
    a.legend(fontsize=8)
    pts = live["checkpoints"]
    x = np.array([p["env_steps"] for p in pts]) / 1e3
    b.errorbar(x, [p["speed"] for p in pts], yerr=[p["speed_std"] for p in pts], marker="o", color="tab:blue",
               label="ss policy trained now (deterministic)")
    b.axhline(live["gait"]["speed"], color="tab:red", ls="--", label="open-loop gait")
    b.set_xlabel("env steps (thousands)")
    b.set_ylabel("forward speed (m/s)")
    b.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(out / "quick_ss_live.png", dpi=110)
    plt.close(fig)
    return "quick_ss_live.png"


def first_faster(live: dict) -> dict | None:
    """The first checkpoint faster than the gait beyond two standard errors, or None."""
    g = live["gait"]
    for p in live["checkpoints"]:
        if separated(p["speed"], p["speed_std"], p["episodes"], g["speed"], g["speed_std"], g["episodes"]) == "greater":
            return p
    return None


def _prefix_match(live: dict) -> str:
    """Whether the live curve repeats the full run's first iterations (same config and seed)."""
    full = _full_curve(SS)
    n = min(len(live["curve"]["mean_return"]), len(full["mean_return"]))
    a, b = np.array(live["curve"]["mean_return"][:n]), np.array(full["mean_return"][:n])
    same = np.isclose(a, b, equal_nan=True)
    if same.all():
        return f"the same as the full run's first {n} iterations (mean return per iteration, to the digit)"
    return f"differs from the full run's from iteration {int(np.argmin(same))} of {n}"


def not_measured(claim: str, *names: str) -> tuple[str, str, str, str]:
    """A claims row for a claim whose shipped policy this build lacks."""
    lacking = ", ".join(n for n in names if not shipped(n))
    return (claim, f"not measured: {lacking} not shipped in this build (the full run's own figures: "
            f"docs/results-2026-12-14/report.md)", "none", "undecided: not measured")


def _steps_note(name: str) -> str:
    """' (policy trained N of M configured steps)' where a shipped run was stopped early."""
    m = pretrained.manifest(name)
    total = m["training_config"]["total_steps"]
    return "" if m["env_steps"] >= total else f" (policy trained {m['env_steps']:,} of {total:,} configured steps)"


def write_quick_report(out, qc, results: dict, walls: dict) -> Path:
    """DIR/report.md of the quick reproduction."""
    out = Path(out)
    R = results
    L = ["# skatesim reproduction (quick)", "",
         "Bellegarda and Byl, *Training in Task Space to Speed Up and Guide Reinforcement Learning*. The quick "
         "preset trains live what minutes allow and evaluates the policies the full run trained (shipped in the "
         "package, `skatesim pretrained list`) with today's code, in both engines. Every claims row says where "
         f"its numbers come from: \"{TRAINED_NOW}\", \"{SHIPPED}\", or \"{full_run_source()}\".", "",
         "## Settings", "", "| setting | value |", "| --- | --- |"]
    L += [f"| {k} | {v} |" for k, v in qc.__dict__.items()]
    L += ["", "## Wall-clock of every task (each on one core, two at a time)", "", "| task | seconds |",
          "| --- | --- |"] + [f"| {k} | {v:.0f} |" for k, v in walls.items()] + [
          f"| sum (cores x seconds) | {sum(walls.values()):.0f} |"]
    claims = []
    live = R.get("ss_live")
    L += ["", "## 1. A skating policy in minutes (trained now)", ""]
    if live:
        L += [f"![ss live]({fig_ss_live(live, out)})", "",
              f"ss skate-straight with the full run's config and seed, {qc.ss_steps:,} env steps "
              f"({live['train_session_s']:.0f} s of training here); its curve is {_prefix_match(live)}.", "",
              "| checkpoint iteration | env steps | training wall-clock (s) | forward speed (m/s) |",
              "| --- | --- | --- | --- |"]
        L += [f"| {p['iteration']} | {p['env_steps']:,} | {p['wall_clock_s']:.0f} | {p['speed']:.2f} +- "
              f"{p['speed_std']:.2f} |" for p in live["checkpoints"]]
        g = live["gait"]
        L.append(f"| open-loop gait | | | {g['speed']:.2f} +- {g['speed_std']:.2f} |")
        f = first_faster(live)
        best = max(live["checkpoints"], key=lambda p: p["speed"])
        claims.append(("ss learns to skate in minutes, faster than the hand-designed gait",
                       (f"first faster at {f['env_steps']:,} steps ({f['wall_clock_s']:.0f} s of training): "
                        f"{f['speed']:.2f} vs gait {g['speed']:.2f} m/s" if f else
                        f"best {best['speed']:.2f} m/s at {best['env_steps']:,} steps vs gait {g['speed']:.2f} m/s"),
                       TRAINED_NOW, "yes" if f else f"{UNDECIDED}: not faster within {qc.ss_steps:,} steps"))
    st = R.get("straight_mujoco")
    L += ["", "## 2. Shipped skate-straight policies (evaluated now)", ""]
    if st:
        L += ["| policy | engine | mean return (deterministic) | episode length | forward speed (m/s) |",
              "| --- | --- | --- | --- | --- |"]
        for backend in ("mujoco", "pybullet"):
            for name, r in (R.get(f"straight_{backend}") or {}).items():
                L.append(f"| {name} | {backend} | {r['mean_return']:.1f} +- {r['return_std']:.1f} | "
                         f"{r['mean_length']:.0f} | {r['mean_forward_speed_mps']:.2f} |")
    claim = "returns much higher in Cartesian space (ss, fs-cs) than joint space (fs-js)"
    if st and FSCS in st and FSJS in st:
        ss, cs, js = st[SS], st[FSCS], st[FSJS]
        low = min((ss, cs), key=lambda r: r["mean_return"])
        v = separated(low["mean_return"], low["return_std"], low["episodes"], js["mean_return"], js["return_std"],
                      js["episodes"])
        curves = {n: _full_curve(n)["mean_return"][-1] for n in (SS, FSCS, FSJS)}
        claims.append((claim, f"final policies, MuJoCo: ss {ss['mean_return']:.0f}, fs-cs {cs['mean_return']:.0f}, "
                       f"fs-js {js['mean_return']:.0f}; final training returns {curves[SS]:.0f} / {curves[FSCS]:.0f} / "
                       f"{curves[FSJS]:.0f}", f"{SHIPPED}; {full_run_source()}",
                       {"greater": "yes", "smaller": "no"}.get(v, UNDECIDED)))
    else:
        claims.append(not_measured(claim, FSCS, FSJS))
    claim = "fs-js episodes end early (self-collision, non-skate contact)"
    if shipped(FSJS):
        js_len = _full_curve(FSJS)["mean_length"][-1]
        claims.append((claim, f"fs-js final training episode length {js_len:.0f} of 1000", full_run_source(),
                       "yes" if js_len < 990 else "no"))
    else:
        claims.append(not_measured(claim, FSJS))
    tm = R.get("timing")
    if tm:
        per = {k: (float(np.mean(v)), float(np.std(v)), len(v)) for k, v in tm["steps_per_s_per_iteration"].items()}
        L += ["", f"Training throughput, timed now ({tm['iterations']} PPO iterations each, the first not timed, one "
              "core, env steps/s per iteration): " + ", ".join(f"{k} {m:,.0f} +- {sd:,.0f}" for k, (m, sd, _) in
                                                               per.items()) + "."]

        def faster(a, b):
            return {"greater": "yes", "smaller": "no"}.get(separated(*per[a], *per[b]), UNDECIDED)
        others = [faster("ss", k) for k in ("fs-cs (table)", "fs-js")]
        claims.append(("ss is fastest in wall-clock", ", ".join(f"{k} {per[k][0]:,.0f}" for k in
                                                                ("ss", "fs-cs (table)", "fs-js")) + " env steps/s",
                       TRAINED_NOW + " (timed)", "yes" if all(v == "yes" for v in others) else
                       "no" if "no" in others else UNDECIDED))
        claims.append(("IK table overhead small, live IK large",
                       f"fs-cs table {per['fs-cs (table)'][0]:,.0f}, live IK {per['fs-cs (function)'][0]:,.0f} "
                       "env steps/s", TRAINED_NOW + " (timed)", faster("fs-cs (table)", "fs-cs (function)")))
    tr = R.get("transfer")
    L += ["", "## 3. Transfer ss -> fs-cs (shipped policies, evaluated now)", ""]
    if tr:
        L += ["| quantity | deterministic return |", "| --- | --- |",
              f"| ss policy on ss | {tr['ss_on_ss']['mean_return']:.1f} |",
              f"| ss policy on fs-cs, zero-shot | {tr['ss_on_fscs']['mean_return']:.1f} |"]
        after = tr.get("transfer_on_fscs")
        if after:
            L.append(f"| after {pretrained.manifest(TRANSFER)['env_steps']:,} more steps on fs-cs (shipped "
                     f"{TRANSFER}) | {after['mean_return']:.1f} |")
        pre, own = tr["ss_on_fscs"], tr["ss_on_ss"]
        v = separated(own["mean_return"], own["return_std"], own["episodes"], pre["mean_return"], pre["return_std"],
                      pre["episodes"])
        holds = "yes" if pre["mean_return"] > 0 and v == "greater" else UNDECIDED if v == "undecided" else "no"
        claims.append(("transfer ss -> fs-cs starts well above zero, below ss on ss",
                       f"{pre['mean_return']:.1f} vs {own['mean_return']:.1f}" +
                       (f"; after training {after['mean_return']:.1f}" if after else ""), SHIPPED, holds))
    gp, gg = R.get("goal_policy_mujoco"), R.get("goal_gait_mujoco")
    L += ["", "## 4. Skate to goal on the full run's held-out terrains (evaluated now)", ""]
    if gp and gg:
        L += ["| controller | engine | successes | fell rate |", "| --- | --- | --- | --- |",
              f"| shipped {GOAL} (stochastic, as the paper) | mujoco | {gp['successes']}/{gp['episodes']} | "
              f"{gp['fell_rate']:.2f} |", f"| open-loop gait | mujoco | {gg['successes']}/{gg['episodes']} | "
              f"{gg['fell_rate']:.2f} |"]
        v = proportions_differ(gp["successes"], gp["episodes"], gg["successes"], gg["episodes"])
        verdict = {"greater": "yes", "smaller": "no"}.get(v, UNDECIDED)
        if verdict == "no" and _steps_note(GOAL):  # a policy stopped early cannot refute the full recipe
            verdict = f"{UNDECIDED}: the shipped policy was not trained to the full budget"
        claims.append(("skate to goal: 57 vs 23 successes of 100 (policy vs open-loop)",
                       f"{gp['successes']} vs {gg['successes']} of {gp['episodes']}" + _steps_note(GOAL),
                       f"{SHIPPED} (gait: run now)", verdict))
    else:
        claims.append(not_measured("skate to goal: 57 vs 23 successes of 100 (policy vs open-loop)", GOAL))
    matrix = cross_engine_matrix(R)
    if matrix:
        n = matrix[0]["episodes"]
        L += ["", f"The cross-engine matrix on the first {n} held-out terrains (successes of {n}, stochastic):", "",
              "| policy (trained in) | mujoco | pybullet | lost in the other engine |", "| --- | --- | --- | --- |"]
        for m in matrix:
            L.append(f"| shipped {m['policy']} ({m['trained']}) | {m['mujoco']}/{n} | {m['pybullet']}/{n} | "
                     f"{m['loss']:+.0f} points +- {Z * m['se']:.0f} |")
        claims.append((ENGINE_CLAIM, "; ".join(f"{m['trained']}-trained: {m[m['trained']]} at home, {m[m['other']]} "
                                               f"in {m['other']} ({m['loss']:+.0f} points, +- {Z * m['se']:.0f})"
                                               for m in matrix) + f", first {n} held-out terrains", SHIPPED,
                       engine_verdict(matrix)))
    elif not shipped(GOAL):
        claims.append(not_measured(ENGINE_CLAIM, GOAL))
    rows = (R.get("amplitude_mujoco") or {}).get("rows", []) + (R.get("amplitude_pybullet") or {}).get("rows", [])
    L += ["", "## 5. ss policy on ss and on fs-cs over terrain amplitude (shipped policy, evaluated now)", ""]
    if rows:
        fig = plot_amplitude_sweep(rows, out / "amplitude_sweep.png").name
        L += [f"![amplitude]({fig})", ""] + amplitude_table(rows)
        measured, verdict = amplitude_claim(rows)
        claims.append((AMPLITUDE_CLAIM, measured, SHIPPED, verdict))
    L += ["", "## The paper's claims, measured here", "", "| paper's claim | measured here | source | holds? |",
          "| --- | --- | --- | --- |"]
    L += [f"| {c} | {m} | {s} | {h} |" for c, m, s, h in claims]
    L += ["", f"Each claim is directional and judged at 95 % one-sided ({Z} standard errors of the episodes); "
          f"{UNDECIDED!r} where the difference lies inside that, or a success count has fewer than "
          f"{MIN_EPISODES_FOR_COUNTS} episodes; "
          "`skatesim reproduce --out DIR` (full size) trains everything anew."]
    path = out / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path
