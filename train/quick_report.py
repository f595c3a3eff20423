"""The quick reproduction's report: figures, tables and a claims table whose every row
names the source of its numbers and is judged only where the numbers can decide it."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skatesim import pretrained
from skatesim.train.amplitude import CLAIM as AMPLITUDE_CLAIM
from skatesim.train.amplitude import amplitude_claim, amplitude_table, plot_amplitude_sweep
from skatesim.train.quick import FSCS, FSJS, GOAL, SHIPPED, SS, TRAINED_NOW, TRANSFER, full_run_source

UNDECIDED = "undecided at this size"


def separated(a: float, sa: float, na: int, b: float, sb: float, nb: int) -> str:
    """'greater', 'smaller' or 'undecided': a - b against two standard errors of the two means."""
    margin = 2 * math.hypot(sa / math.sqrt(max(na - 1, 1)), sb / math.sqrt(max(nb - 1, 1)))
    return "greater" if a - b > margin else "smaller" if b - a > margin else "undecided"


def proportions_differ(k1: int, n1: int, k2: int, n2: int) -> str:
    """'greater', 'smaller' or 'undecided' for success counts: two standard errors of the difference."""
    p = (k1 + k2) / (n1 + n2)
    se = math.sqrt(max(p * (1 - p) * (1 / n1 + 1 / n2), 1e-12))
    d = k1 / n1 - k2 / n2
    return "greater" if d > 2 * se else "smaller" if d < -2 * se else "undecided"


def _full_curve(name: str) -> dict:
    from skatesim.train.quick import _read_curve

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
                       TRAINED_NOW, "yes" if f else (UNDECIDED if best["speed"] >= g["speed"] else "no")))
    st = R.get("straight_mujoco")
    L += ["", "## 2. Shipped skate-straight policies (evaluated now)", ""]
    if st:
        L += ["| policy | engine | mean return (deterministic) | episode length | forward speed (m/s) |",
              "| --- | --- | --- | --- | --- |"]
        for backend in ("mujoco", "pybullet"):
            for name, r in (R.get(f"straight_{backend}") or {}).items():
                L.append(f"| {name} | {backend} | {r['mean_return']:.1f} +- {r['return_std']:.1f} | "
                         f"{r['mean_length']:.0f} | {r['mean_forward_speed_mps']:.2f} |")
        ss, cs, js = st[SS], st[FSCS], st[FSJS]
        low = min((ss, cs), key=lambda r: r["mean_return"])
        v = separated(low["mean_return"], low["return_std"], low["episodes"], js["mean_return"], js["return_std"],
                      js["episodes"])
        curves = {n: _full_curve(n)["mean_return"][-1] for n in (SS, FSCS, FSJS)}
        claims.append(("returns much higher in Cartesian space (ss, fs-cs) than joint space (fs-js)",
                       f"final policies, MuJoCo: ss {ss['mean_return']:.0f}, fs-cs {cs['mean_return']:.0f}, fs-js "
                       f"{js['mean_return']:.0f}; final training returns {curves[SS]:.0f} / {curves[FSCS]:.0f} / "
                       f"{curves[FSJS]:.0f}", f"{SHIPPED}; {full_run_source()}",
                       {"greater": "yes", "smaller": "no"}.get(v, UNDECIDED)))
        js_len = _full_curve(FSJS)["mean_length"][-1]
        claims.append(("fs-js episodes end early (self-collision, non-skate contact)",
                       f"fs-js final training episode length {js_len:.0f} of 1000", full_run_source(),
                       "yes" if js_len < 990 else "no"))
    tm = R.get("timing")
    if tm:
        rates = tm["steps_per_s"]
        L += ["", f"Training throughput, timed now ({tm['iterations']} PPO iterations each, the first not timed, one core): " +
              ", ".join(f"{k} {v:,.0f} env steps/s" for k, v in rates.items()) + "."]
        straight3 = {k: rates[k] for k in ("ss", "fs-cs (table)", "fs-js")}
        claims.append(("ss is fastest in wall-clock", ", ".join(f"{k} {v:,.0f}" for k, v in straight3.items()) +
                       " env steps/s", TRAINED_NOW + " (timed)",
                       "yes" if max(straight3, key=straight3.get) == "ss" else "no"))
        claims.append(("IK table overhead small, live IK large",
                       f"fs-cs table {rates['fs-cs (table)']:,.0f}, live IK {rates['fs-cs (function)']:,.0f} env steps/s",
                       TRAINED_NOW + " (timed)",
                       "yes" if rates["fs-cs (table)"] > rates["fs-cs (function)"] else "no"))
    tr = R.get("transfer")
    L += ["", "## 3. Transfer ss -> fs-cs (shipped policies, evaluated now)", ""]
    if tr:
        L += ["| quantity | deterministic return |", "| --- | --- |",
              f"| ss policy on ss | {tr['ss_on_ss']['mean_return']:.1f} |",
              f"| ss policy on fs-cs, zero-shot | {tr['ss_on_fscs']['mean_return']:.1f} |",
              f"| after {pretrained.manifest(TRANSFER)['env_steps']:,} more steps on fs-cs (shipped {TRANSFER}) | "
              f"{tr['transfer_on_fscs']['mean_return']:.1f} |"]
        pre, own = tr["ss_on_fscs"], tr["ss_on_ss"]
        v = separated(own["mean_return"], own["return_std"], own["episodes"], pre["mean_return"], pre["return_std"],
                      pre["episodes"])
        holds = "yes" if pre["mean_return"] > 0 and v == "greater" else UNDECIDED if v == "undecided" else "no"
        claims.append(("transfer ss -> fs-cs starts well above zero, below ss on ss",
                       f"{pre['mean_return']:.1f} vs {own['mean_return']:.1f}; after training "
                       f"{tr['transfer_on_fscs']['mean_return']:.1f}", SHIPPED, holds))
    gp, gg = R.get("goal_policy_mujoco"), R.get("goal_gait_mujoco")
    L += ["", "## 4. Skate to goal on the full run's held-out terrains (evaluated now)", ""]
    if gp and gg:
        L += ["| controller | engine | successes | fell rate |", "| --- | --- | --- | --- |",
              f"| shipped {GOAL} (stochastic, as the paper) | mujoco | {gp['successes']}/{gp['episodes']} | "
              f"{gp['fell_rate']:.2f} |", f"| open-loop gait | mujoco | {gg['successes']}/{gg['episodes']} | "
              f"{gg['fell_rate']:.2f} |"]
        v = proportions_differ(gp["successes"], gp["episodes"], gg["successes"], gg["episodes"])
        claims.append(("skate to goal: 57 vs 23 successes of 100 (policy vs open-loop)",
                       f"{gp['successes']} vs {gg['successes']} of {gp['episodes']}", f"{SHIPPED} (gait: run now)",
                       {"greater": "yes", "smaller": "no"}.get(v, UNDECIDED)))
    gb = R.get("goal_policy_pybullet")
    if gp and gb:
        n = gb["episodes"]
        home = sum(e["success"] for e in gp["per_episode"][:n])
        L.append(f"| shipped {GOAL} (stochastic) | pybullet | {gb['successes']}/{n} (MuJoCo on the same {n}: "
                 f"{home}/{n}) | {gb['fell_rate']:.2f} |")
        loss = 100 * (home - gb["successes"]) / n
        se = 100 * math.sqrt(max(home / n * (1 - home / n), 1 / n) / n) * math.sqrt(2)
        verdict = "yes" if loss + 2 * se <= 15 else "no" if loss - 2 * se > 15 else UNDECIDED
        claims.append(("project goal: the goal policy loses <= 15 success points in the other engine",
                       f"MuJoCo-trained, first {n} held-out terrains: {home} in MuJoCo, {gb['successes']} in "
                       f"PyBullet ({loss:+.0f} points, +- {2 * se:.0f})", SHIPPED, verdict))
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
    L += ["", f"Judged {UNDECIDED!r} where the difference lies inside two standard errors of the episodes; "
          "`skatesim reproduce --out DIR` (full size) trains everything anew."]
    path = out / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path
