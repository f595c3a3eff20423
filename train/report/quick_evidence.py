"""The quick reproduction's evidence (from its ``results.json`` records) and the judges that
turn it into rows of the one claims table (``claims.CLAIMS``' ``quick`` column): each gives
(measured, source, holds?), where source says what the numbers are (trained now, a shipped
policy evaluated now, the full run's curve)."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skatesim import pretrained
from skatesim.backends.engines import REFERENCE_ENGINE
from skatesim.train.evaluation.amplitude import amplitude_claim
from skatesim.train.evaluation.results import Results
from skatesim.train.report.significance import (MIN_EPISODES_FOR_COUNTS, UNDECIDED, Z, proportions_differ, separated,
                                               verdict)
from skatesim.train.report.sources import (FSCS, FSJS, GOAL, GOAL_PYBULLET, SHIPPED, SS, TRAINED_NOW, full_curve,
                                          full_run_source, shipped)

GAIT = "open-loop gait"


@dataclass(frozen=True)
class QuickEvidence:
    """Everything the quick claims are judged from, by the names the report uses."""

    live: tuple[dict, ...] = ()  # per live seed: the live record's metrics with its ``seed``
    live_gait: dict | None = None  # the gait's speed on the live runs' flat ground
    straight: dict = field(default_factory=dict)  # (policy, engine) -> deterministic summary
    transfer: dict = field(default_factory=dict)  # (policy, system) -> deterministic summary
    goal: dict = field(default_factory=dict)  # (policy or gait, engine) -> successes, per_episode
    timing: dict = field(default_factory=dict)  # label -> env steps/s per timed iteration
    timing_iterations: int = 0
    amplitude: list = field(default_factory=list)  # amplitude_sweep rows, every engine
    live_expected: int = 0  # live seeds the run was configured with

    @classmethod
    def from_results(cls, res: Results) -> "QuickEvidence":
        """The evidence in a quick results file."""
        gait = res.one("live_gait")
        timing = res.rows("timing")
        return cls(live=tuple({**r.metrics, "seed": int(r.value)} for r in res.rows("live")),
                   live_gait=gait.metrics if gait else None,
                   straight={(r.policy, r.evaluated_on): r.metrics for r in res.rows("shipped_straight")},
                   transfer={(r.policy, r.metrics["system"]): r.metrics for r in res.rows("shipped_transfer")},
                   goal={(r.policy, r.evaluated_on): r.metrics for r in res.rows("shipped_goal")},
                   timing={r.policy: r.metrics["steps_per_s_per_iteration"] for r in timing},
                   timing_iterations=timing[0].metrics["iterations"] if timing else 0,
                   amplitude=[r.metrics for r in res.rows("amplitude")],
                   live_expected=len((res.config.get("quick") or {}).get("live_seeds", ())))


def not_measured(*names: str) -> tuple[str, str, str]:
    """(measured, source, holds) of a claim whose shipped policy this build lacks."""
    lacking = ", ".join(n for n in names if not shipped(n))
    return (f"not measured: {lacking} not shipped in this build (the full run's own figures: "
            "docs/results-2026-12-14/report.md)", "none", "undecided: not measured")


def live_seed_text(m: dict, t: float) -> str:
    """One live seed's outcome: where it first skated ``t`` m/s, or its best within the cap."""
    hit = next((c for c in m["checks"] if c["speed"] >= t), None)
    if hit:
        return (f"seed {m['seed']}: {hit['speed']:.2f} m/s at {hit['env_steps']:,} steps "
                f"({hit['wall_clock_s'] / 60:.1f} min of training)")
    best = max(m["checks"], key=lambda c: c["speed"])
    return f"seed {m['seed']}: best {best['speed']:.2f} m/s, under {t:g} within {m['cap_steps']:,} steps"


def _produced_in_minutes(qe: QuickEvidence, t):
    """Yes only if every live seed skated ``t`` m/s within the cap; no if one ran to the cap without."""
    if not qe.live:
        return None
    met = [any(c["speed"] >= t for c in m["checks"]) for m in qe.live]
    gait = f"; open-loop gait {qe.live_gait['speed']:.2f} m/s" if qe.live_gait else ""
    holds = "yes" if all(met) else "no"
    if all(met) and len(qe.live) < qe.live_expected:  # a seed still training: no verdict from one
        holds = f"pending: {len(qe.live)} of {qe.live_expected} seeds finished"
    return "; ".join(live_seed_text(m, t) for m in qe.live) + gait, TRAINED_NOW, holds


def _cartesian_beats_joint(qe: QuickEvidence, t):
    st = {name: r for (name, engine), r in qe.straight.items() if engine == REFERENCE_ENGINE}
    if not (SS in st and FSCS in st and FSJS in st):
        return not_measured(FSCS, FSJS) if not (shipped(FSCS) and shipped(FSJS)) else None
    ss, cs, js = st[SS], st[FSCS], st[FSJS]
    low = min((ss, cs), key=lambda r: r["mean_return"])
    v = separated(low["mean_return"], low["return_std"], low["episodes"], js["mean_return"], js["return_std"],
                  js["episodes"])
    curves = {n: full_curve(n)["mean_return"][-1] for n in (SS, FSCS, FSJS)}
    return (f"final policies, MuJoCo: ss {ss['mean_return']:.0f}, fs-cs {cs['mean_return']:.0f}, fs-js "
            f"{js['mean_return']:.0f}; final training returns {curves[SS]:.0f} / {curves[FSCS]:.0f} / "
            f"{curves[FSJS]:.0f}", f"{SHIPPED}; {full_run_source()}", verdict(v))


def _joint_episodes_end_early(qe: QuickEvidence, t):
    if not shipped(FSJS):
        return not_measured(FSJS)
    full = pretrained.manifest(FSJS)["training_config"]["env"]["episode_length"]
    js_len = full_curve(FSJS)["mean_length"][-1]
    return (f"fs-js final training episode length {js_len:.0f} of {full}", full_run_source(),
            "yes" if js_len < t * full else "no")


def _rates(qe: QuickEvidence) -> dict[str, tuple[float, float, int]]:
    return {k: (float(np.mean(v)), float(np.std(v)), len(v)) for k, v in qe.timing.items()}


def _ss_fastest(qe: QuickEvidence, t):
    if not qe.timing:
        return None
    per = _rates(qe)
    others = [verdict(separated(*per["ss"], *per[k])) for k in ("fs-cs (table)", "fs-js")]
    holds = "yes" if all(v == "yes" for v in others) else "no" if "no" in others else UNDECIDED
    return (", ".join(f"{k} {per[k][0]:,.0f}" for k in ("ss", "fs-cs (table)", "fs-js")) + " env steps/s",
            TRAINED_NOW + " (timed)", holds)


def _table_ik_cheap(qe: QuickEvidence, t):
    if not qe.timing:
        return None
    per = _rates(qe)
    return (f"fs-cs table {per['fs-cs (table)'][0]:,.0f}, live IK {per['fs-cs (function)'][0]:,.0f} env steps/s",
            TRAINED_NOW + " (timed)", verdict(separated(*per["fs-cs (table)"], *per["fs-cs (function)"])))


def _transfer_starts_above_zero(qe: QuickEvidence, t):
    own, pre = qe.transfer.get((SS, "ss")), qe.transfer.get((SS, "fs-cs"))
    if own is None or pre is None:
        return None
    after = next((r for (name, _), r in qe.transfer.items() if name != SS), None)
    v = separated(own["mean_return"], own["return_std"], own["episodes"], pre["mean_return"], pre["return_std"],
                  pre["episodes"])
    holds = "yes" if pre["mean_return"] > 0 and v == "greater" else UNDECIDED if v == "undecided" else "no"
    return (f"{pre['mean_return']:.1f} vs {own['mean_return']:.1f}" +
            (f"; after training {after['mean_return']:.1f}" if after else ""), SHIPPED, holds)


def steps_note(name: str) -> str:
    """' (policy trained N of M configured steps)' where a shipped run was stopped early."""
    m = pretrained.manifest(name)
    total = m["training_config"]["total_steps"]
    return "" if m["env_steps"] >= total else f" (policy trained {m['env_steps']:,} of {total:,} configured steps)"


def _policy_beats_gait(qe: QuickEvidence, t):
    gp, gg = qe.goal.get((GOAL, "mujoco")), qe.goal.get((GAIT, "mujoco"))
    if not (gp and gg):
        return not_measured(GOAL) if not shipped(GOAL) else None
    v = verdict(proportions_differ(gp["successes"], gp["episodes"], gg["successes"], gg["episodes"]))
    if v == "no" and steps_note(GOAL):  # a policy stopped early cannot refute the full recipe
        v = f"{UNDECIDED}: the shipped policy was not trained to the full budget"
    return (f"{gp['successes']} vs {gg['successes']} of {gp['episodes']}" + steps_note(GOAL),
            f"{SHIPPED} (gait: run now)", v)


def _ss_stalls_fscs_climbs(qe: QuickEvidence, t):
    if not qe.amplitude:
        return None
    measured, holds = amplitude_claim(qe.amplitude)
    return measured, SHIPPED, holds


def cross_engine_matrix(goal: dict) -> list[dict]:
    """The shipped goal policies x engines on the first held-out terrains: per policy its
    successes in each engine, the points lost away from home and their standard error
    (``goal``: (policy, engine) -> an evaluation with per-episode rows)."""
    out = []
    for policy, trained in ((GOAL, "mujoco"), (GOAL_PYBULLET, "pybullet")):
        on_mj, on_pb = goal.get((policy, "mujoco")), goal.get((policy, "pybullet"))
        if not (on_mj and on_pb):
            continue
        n = min(on_mj["episodes"], on_pb["episodes"])  # the MuJoCo policy at home ran all 100: its first n
        counts = {"mujoco": sum(e["success"] for e in on_mj["per_episode"][:n]),
                  "pybullet": sum(e["success"] for e in on_pb["per_episode"][:n])}
        other = next(e for e in counts if e != trained)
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


def _engine_transfer_loss(qe: QuickEvidence, t):
    matrix = cross_engine_matrix(qe.goal)
    if not matrix:
        return not_measured(GOAL) if not shipped(GOAL) else None
    n = matrix[0]["episodes"]
    return ("; ".join(f"{m['trained']}-trained: {m[m['trained']]} at home, {m[m['other']]} in {m['other']} "
                      f"({m['loss']:+.0f} points, +- {Z * m['se']:.0f})" for m in matrix) +
            f", first {n} held-out terrains", SHIPPED, engine_verdict(matrix, t))
