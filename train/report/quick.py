"""The quick reproduction's report, from its ``results.json`` only: figures, tables and the
claims table (``claims.CLAIMS``, judged by their quick judges), every row naming the
source of its numbers and judged only where the numbers can decide it."""
from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from skatesim import pretrained
from skatesim.train.evaluation.amplitude import amplitude_table, plot_amplitude_sweep
from skatesim.train.evaluation.results import Results
from skatesim.train.report.claims import LIVE_CLAIM, judge_quick
from skatesim.train.report.quick_evidence import (GAIT, QuickEvidence, cross_engine_matrix,  # noqa: F401
                                                 engine_verdict, live_seed_text)
from skatesim.train.report.significance import (MIN_EPISODES_FOR_COUNTS, UNDECIDED, Z,  # noqa: F401
                                               proportions_differ, separated)
from skatesim.train.report.sources import GOAL, SHIPPED, SS, TRAINED_NOW, TRANSFER, full_curve, full_run_source
from skatesim.train.runs.figures import pyplot, save_figure
from skatesim.train.runs.rundir import atomic_write_bytes

def fig_ss_live(qe: QuickEvidence, target: float, out: Path) -> str:
    """Left: training return of each live seed and the full run's; right: each seed's checked
    speed against the target and the gait's."""
    plt = pyplot()
    fig, (a, b) = plt.subplots(1, 2, figsize=(11, 4))
    full = full_curve(SS)
    a.plot(np.array(full["env_steps"]) / 1e3, full["mean_return"], color="grey", lw=1,
           label=f"full run, seed {pretrained.manifest(SS)['seed']} ({full_run_source().split('of ', 1)[1]})")
    for m in qe.live:
        a.plot(np.array(m["curve"]["env_steps"]) / 1e3, m["curve"]["mean_return"], lw=2,
               label=f"trained now, seed {m['seed']}")
        pts = m["checks"]
        b.errorbar(np.array([p["env_steps"] for p in pts]) / 1e3, [p["speed"] for p in pts],
                   yerr=[p["speed_std"] for p in pts], marker="o", label=f"seed {m['seed']} (deterministic)")
    a.set_xlabel("env steps (thousands)")
    a.set_ylabel("training mean return")
    a.legend(fontsize=8)
    b.axhline(target, color="k", ls=":", label=f"criterion: {target:g} m/s")
    if qe.live_gait:
        b.axhline(qe.live_gait["speed"], color="tab:red", ls="--", label="open-loop gait")
    b.set_xlabel("env steps (thousands)")
    b.set_ylabel("forward speed (m/s)")
    b.legend(fontsize=8)
    save_figure(fig, out / "quick_ss_live.png", dpi=110)
    return "quick_ss_live.png"


def curve_check(curve: dict) -> str:
    """What an exact comparison of a seed's training curve with the full run's shows: the
    iterations whose mean return is the same number, and the first that is not."""
    full = full_curve(SS)["mean_return"]
    a = curve["mean_return"]
    n = min(len(a), len(full))
    same = [a[i] == full[i] or (math.isnan(a[i]) and math.isnan(full[i])) for i in range(n)]
    first = next((i for i in range(n) if not math.isnan(full[i])), n)  # episodes first finish there
    if all(same):
        return (f"its training curve (mean return per iteration) is the full run's, compared exactly, over all "
                f"{n} iterations (episodes first finish at iteration {first})")
    k = same.index(False)
    return (f"its training curve (mean return per iteration, compared exactly) is the full run's up to iteration "
            f"{k - 1} and differs from iteration {k} of {n} (episodes first finish at iteration {first}); a "
            "last-digit difference in this machine's floating point is enough to move a run, so the row judges "
            "the criterion on every seed, not one curve")


def live_criterion(qc: dict, ss_rate: float | None) -> str:
    """The live row's criterion, as the report states it before any number (``ss_rate``: the ss
    training env steps/s timed now, to say the cap in minutes)."""
    cap, every = qc["live_cap_steps"], qc["live_check_iterations"]
    minutes = (f" At the ss training rate timed now (section 2, {ss_rate:,.0f} env steps/s on one core) the cap "
               f"is {cap / ss_rate / 60:.1f} minutes of training per core." if ss_rate else "")
    return (f"**Criterion, fixed before the run:** the paper says these policies \"can be produced in just a few "
            f"minutes, trained on a single laptop\". Each of the seeds {', '.join(map(str, qc['live_seeds']))} "
            f"trains ss skate-straight with the shipped run's config (`{SS}`), one seed per core at once, and its "
            f"deterministic policy is checked every {every} PPO iterations on flat ground ({qc['speed_episodes']} "
            f"episodes). The row reads **yes** only if every seed skates at least {LIVE_CLAIM.threshold:g} m/s "
            f"within {cap:,} env steps (twice the full run's ss budget); **no** if a seed reaches the cap "
            f"without. "
            f"The verdict counts env steps, not seconds, so a loaded machine takes longer but reads the same.{minutes}")


def _section_live(L: list, qe: QuickEvidence, qc: dict, out: Path) -> None:
    rate = float(np.mean(qe.timing["ss"])) if qe.timing.get("ss") else None
    L += ["", "## 1. A skating policy in minutes (trained now)", "", live_criterion(qc, rate), ""]
    if not qe.live:
        L.append("*Not finished yet: run the same command again.*")
        return
    L += [f"![ss live]({fig_ss_live(qe, LIVE_CLAIM.threshold, out)})", ""]
    for m in qe.live:
        text = live_seed_text(m, LIVE_CLAIM.threshold)
        same = f" It is the full run's seed: {curve_check(m['curve'])}." if m["seed"] == pretrained.manifest(SS)[
            "seed"] else ""
        L += [f"{text[0].upper()}{text[1:]}; {m['session_s']:.0f} s in this session with the speed checks.{same}", ""]
    L += ["| seed | checkpoint iteration | env steps | training wall-clock (s) | forward speed (m/s) |",
          "| --- | --- | --- | --- | --- |"]
    L += [f"| {m['seed']} | {p['iteration']} | {p['env_steps']:,} | {p['wall_clock_s']:.0f} | {p['speed']:.2f} +- "
          f"{p['speed_std']:.2f} |" for m in qe.live for p in m["checks"]]
    if qe.live_gait:
        g = qe.live_gait
        L.append(f"| open-loop gait | | | | {g['speed']:.2f} +- {g['speed_std']:.2f} |")


def _section_straight(L: list, qe: QuickEvidence) -> None:
    L += ["", "## 2. Shipped skate-straight policies (evaluated now)", ""]
    if qe.straight:
        L += ["| policy | engine | mean return (deterministic) | episode length | forward speed (m/s) |",
              "| --- | --- | --- | --- | --- |"]
        for backend in ("mujoco", "pybullet"):
            L += [f"| {name} | {backend} | {r['mean_return']:.1f} +- {r['return_std']:.1f} | {r['mean_length']:.0f} "
                  f"| {r['mean_forward_speed_mps']:.2f} |" for (name, engine), r in qe.straight.items()
                  if engine == backend]
    if qe.timing:
        per = ", ".join(f"{k} {np.mean(v):,.0f} +- {np.std(v):,.0f}" for k, v in qe.timing.items())
        L += ["", f"Training throughput, timed now ({qe.timing_iterations} PPO iterations each, the first not timed, "
              f"one core, env steps/s per iteration): {per}."]


def _section_transfer(L: list, qe: QuickEvidence) -> None:
    L += ["", "## 3. Transfer ss -> fs-cs (shipped policies, evaluated now)", ""]
    own, pre = qe.transfer.get((SS, "ss")), qe.transfer.get((SS, "fs-cs"))
    if not (own and pre):
        return
    L += ["| quantity | deterministic return |", "| --- | --- |", f"| ss policy on ss | {own['mean_return']:.1f} |",
          f"| ss policy on fs-cs, zero-shot | {pre['mean_return']:.1f} |"]
    after = qe.transfer.get((TRANSFER, "fs-cs"))
    if after:
        L.append(f"| after {pretrained.manifest(TRANSFER)['env_steps']:,} more steps on fs-cs (shipped {TRANSFER}) | "
                 f"{after['mean_return']:.1f} |")


def _section_goal(L: list, qe: QuickEvidence) -> None:
    L += ["", "## 4. Skate to goal on the full run's held-out terrains (evaluated now)", ""]
    gp, gg = qe.goal.get((GOAL, "mujoco")), qe.goal.get((GAIT, "mujoco"))
    if gp and gg:
        L += ["| controller | engine | successes | fell rate |", "| --- | --- | --- | --- |",
              f"| shipped {GOAL} (stochastic, as the paper) | mujoco | {gp['successes']}/{gp['episodes']} | "
              f"{gp['fell_rate']:.2f} |",
              f"| open-loop gait | mujoco | {gg['successes']}/{gg['episodes']} | {gg['fell_rate']:.2f} |"]
    matrix = cross_engine_matrix(qe.goal)
    if matrix:
        n = matrix[0]["episodes"]
        L += ["", f"The cross-engine matrix on the first {n} held-out terrains (successes of {n}, stochastic):", "",
              "| policy (trained in) | mujoco | pybullet | lost in the other engine |", "| --- | --- | --- | --- |"]
        L += [f"| shipped {m['policy']} ({m['trained']}) | {m['mujoco']}/{n} | {m['pybullet']}/{n} | "
              f"{m['loss']:+.0f} points +- {Z * m['se']:.0f} |" for m in matrix]


def _section_amplitude(L: list, qe: QuickEvidence, out: Path) -> None:
    L += ["", "## 5. ss policy on ss and on fs-cs over terrain amplitude (shipped policy, evaluated now)", ""]
    if qe.amplitude:
        fig = plot_amplitude_sweep(qe.amplitude, out / "amplitude_sweep.png").name
        L += [f"![amplitude]({fig})", ""] + amplitude_table(qe.amplitude)


def _section_claims(L: list, qe: QuickEvidence) -> None:
    L += ["", "## The paper's claims, measured here", "", "| paper's claim | measured here | source | holds? |",
          "| --- | --- | --- | --- |"]
    L += [f"| {v.claim} | {v.measured} | {v.source} | {v.holds} |" for v in judge_quick(qe)]
    L += ["", f"The live row is judged by its criterion (section 1). Every other claim is directional and judged at "
          f"95 % one-sided ({Z} standard errors of the episodes); {UNDECIDED!r} where the difference lies inside "
          f"that, or a success count has fewer than {MIN_EPISODES_FOR_COUNTS} episodes; "
          "`skatesim reproduce --out DIR` (full size) trains everything anew."]


def write_quick_report(out) -> Path:
    """DIR/report.md of the quick reproduction, from DIR/results.json."""
    out = Path(out)
    res = Results.load(out)
    qc = res.config["quick"]
    qe = QuickEvidence.from_results(res)
    L = ["# skatesim reproduction (quick)", "",
         "Bellegarda and Byl, *Training in Task Space to Speed Up and Guide Reinforcement Learning*. The quick "
         "preset trains live what minutes allow and evaluates the policies the full run trained (shipped in the "
         "package, `skatesim pretrained list`) with today's code, in both engines. Every claims row says where "
         f"its numbers come from: \"{TRAINED_NOW}\", \"{SHIPPED}\", or \"{full_run_source()}\".", "",
         "## Settings", "", "| setting | value |", "| --- | --- |"]
    L += [f"| {k} | {v} |" for k, v in qc.items()]
    L += [f"| jobs | {res.config.get('jobs') or 'one per core'} |", "",
          "## Wall-clock of every task (each on one core, one per core at a time)", "", "| task | seconds |",
          "| --- | --- |"] + [f"| {k} | {v:.0f} |" for k, v in res.timings.items()]
    L.append(f"| sum (cores x seconds) | {sum(res.timings.values()):.0f} |")
    _section_live(L, qe, qc, out)
    _section_straight(L, qe)
    _section_transfer(L, qe)
    _section_goal(L, qe)
    _section_amplitude(L, qe, out)
    _section_claims(L, qe)
    path = out / "report.md"
    atomic_write_bytes(path, ("\n".join(L) + "\n").encode())
    return path
