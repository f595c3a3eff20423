"""The paper's claims and the project's goals, each with its threshold, judged from :class:`Evidence`.

``CLAIMS`` is the one table, for the full reproduction and its quick preset: a row's
text (``{t:g}`` shows its threshold), the threshold, the judge that turns a full run's
evidence into (measured, holds?), and the one that turns the quick preset's
(:class:`QuickEvidence`) into (measured, source, holds?); either gives None when the
row does not apply (yet). Add a claim by adding a row.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from skatesim.systems.ss import SimpleSystem
from skatesim.train.evaluation.amplitude import CLAIM as AMPLITUDE_CLAIM, amplitude_claim
from skatesim.train.report import quick_evidence as quick
from skatesim.train.report.evidence import PARTS, Evidence
from skatesim.train.report.quick_evidence import QuickEvidence
from skatesim.train.report.sources import TRAINED_NOW

MAIN_GROUPS = ("ss", "fs-cs (table)", "fs-js")
# the live row's criterion: every seed's deterministic ss policy skates this fast (m/s) on
# flat ground within the quick preset's step cap (QuickConfig.live_target_speed's default)
LIVE_TARGET_SPEED = 1.0


def fmt(v, nd=2) -> str:
    """A number for a table cell: ``n/a`` for None, NaN and infinity."""
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


def yes(ok: bool) -> str:
    """The 'holds?' cell."""
    return "yes" if ok else "no"


def _cartesian_beats_joint(ev: Evidence, t):
    ss_r, fscs_r, js_r = (ev.final(g, "mean_return") for g in MAIN_GROUPS)
    ratio = min(ss_r, fscs_r) / js_r if js_r and js_r > 0 else math.inf
    return (f"final returns ss {ss_r:.1f}, fs-cs {fscs_r:.1f}, fs-js {js_r:.1f} (min CS / JS = {fmt(ratio)})",
            yes(ss_r > js_r and fscs_r > js_r))


def _joint_episodes_end_early(ev: Evidence, t):
    js_len = ev.final("fs-js", "mean_length")
    return f"fs-js mean length {js_len:.0f} of {ev.episode_length}", yes(js_len < t * ev.episode_length)


def _ss_fastest(ev: Evidence, t):
    rates = {g: ev.training[g].steps_per_s for g in MAIN_GROUPS if g in ev.training}
    fastest = max(rates, key=rates.get) if rates else "n/a"
    return ("training env steps/s (same steps for all three): " + ", ".join(f"{g} {r:,.0f}" for g, r in rates.items()),
            yes(fastest == SimpleSystem.name))


def _table_ik_cheap(ev: Evidence, t):
    t_tab, t_fun, t_cache = (ev.final(f"fs-cs ({m})", "steps_per_s") for m in ("table", "function", "cache"))
    return (f"fs-cs env steps/s: table {t_tab:,.0f}, cache {t_cache:,.0f}, function {t_fun:,.0f}",
            "table faster than live IK" if t_tab > t_fun else "live IK as fast as the table here")


def _transfer_starts_above_zero(ev: Evidence, t):
    pre, own = ev.transfer.get("ss_policy_on_fscs_return_before_training"), ev.transfer.get("ss_policy_on_ss_return")
    holds = "no" if pre is None or own is None else (
        "yes" if 0 < pre < own else "above zero, not below ss on ss" if pre > 0 else "no")
    return f"{fmt(pre, 1)} vs {fmt(own, 1)}", holds


def _policy_beats_gait(ev: Evidence, t):
    if ev.goal_counts is None:
        return "pending", ""
    ps, gs, n = ev.goal_counts
    if not ev.goal_seed_successes:
        return f"{ps} vs {gs} of {n}", yes(ps > gs)
    # over seeds: judged on the seed mean, and the count of seeds that beat the gait shown beside it
    sampled = [s for _, s, _ in ev.goal_seed_successes]
    mean, std = float(np.mean(sampled)), float(np.std(sampled))
    above = sum(s > gs for s in sampled)
    each = ", ".join(f"seed {seed}: {s}" for seed, s, _ in ev.goal_seed_successes)
    return (f"seed mean {mean:.1f} +- {std:.1f} ({each}) vs {gs} of {n}; {above} of {len(sampled)} seeds "
            f"beat the gait", yes(mean > gs))


def _ss_stalls_fscs_climbs(ev: Evidence, t):
    return amplitude_claim(ev.amplitude) if ev.amplitude else None


def _goal_success_rate(ev: Evidence, t):
    if ev.goal_counts is None:
        return None
    ps, gs, n = ev.goal_counts
    det = ev.goal_deterministic_successes
    shown = f"{ps} (deterministic {det})" if det is not None else f"{ps}"
    return f"{shown} vs {gs} of {n}", yes(ps >= t / 100 * n)


def _cartesian_return_ratio(ev: Evidence, t):
    js = ev.final("fs-js", "mean_return")
    cs = {g: ev.training[g].mean_return for g in MAIN_GROUPS[:2] if g in ev.training}
    if not (cs and js > 0):
        return None
    return ", ".join(f"{g} {v / js:.2f}x" for g, v in cs.items()), yes(min(cs.values()) >= t * js)


def _engine_transfer_loss(ev: Evidence, t):
    if not ev.engine_loss:
        return None
    return (", ".join(f"{k}: {v:+.0f}" for k, v in ev.engine_loss.items()),
            yes(max(ev.engine_loss.values()) <= t))


def _full_run_time(ev: Evidence, t):
    total = sum(ev.timings.values())
    finished = all(p in ev.timings for p in PARTS)
    limit_s = t * 60
    holds = yes(total <= limit_s) if finished else ("no" if total > limit_s else "pending")
    return f"{total / 60:.0f} min (sum of parts{'' if finished else ' finished so far'})", holds


@dataclass(frozen=True)
class Claim:
    """One row of a claims table: the claim, its threshold, and how it is judged."""

    table: str  # "paper": the paper's claims; "goals": this project's targets for the full run
    text: str  # ``{t:g}`` shows the threshold
    threshold: float | None
    judge: Callable[[Evidence, float | None], tuple[str, str] | None]
    # the quick preset's judge: (measured, source, holds?) or None; no judge: not a quick row
    quick: Callable[[QuickEvidence, float | None], tuple[str, str, str] | None] | None = None

    @property
    def label(self) -> str:
        """The claim's text with its threshold filled in."""
        return self.text.format(t=self.threshold)


def _not_judged_in_full(ev: Evidence, t):
    return None  # the full run trains to fixed budgets and does not time a policy to a speed


LIVE_CLAIM = Claim("paper", "policies produced in just a few minutes on a single laptop: the deterministic ss "
                   "policy skates >= {t:g} m/s on flat ground within the step cap, every seed", LIVE_TARGET_SPEED,
                   _not_judged_in_full, quick._produced_in_minutes)
CLAIMS: tuple[Claim, ...] = (
    LIVE_CLAIM,
    Claim("paper", "returns much higher in Cartesian space (ss, fs-cs) than joint space (fs-js)", None,
          _cartesian_beats_joint, quick._cartesian_beats_joint),
    # "early": a mean fs-js episode shorter than this fraction of the full length
    Claim("paper", "fs-js episodes end early (self-collision, non-skate contact)", 0.99, _joint_episodes_end_early,
          quick._joint_episodes_end_early),
    Claim("paper", "ss is fastest in wall-clock", None, _ss_fastest, quick._ss_fastest),
    Claim("paper", "IK table overhead small, live IK large", None, _table_ik_cheap, quick._table_ik_cheap),
    Claim("paper", "transfer ss -> fs-cs starts well above zero, below ss on ss", None, _transfer_starts_above_zero,
          quick._transfer_starts_above_zero),
    Claim("paper", "skate to goal: 57 vs 23 successes of 100 (policy vs open-loop)", None, _policy_beats_gait,
          quick._policy_beats_gait),
    Claim("paper", AMPLITUDE_CLAIM, None, _ss_stalls_fscs_climbs, quick._ss_stalls_fscs_climbs),
    Claim("goals", "policy reaches the goal in >= {t:g} of 100 (stochastic, as the paper), gait far below", 85,
          _goal_success_rate),
    Claim("goals", "ss and fs-cs returns >= {t:g}x fs-js at the end", 3, _cartesian_return_ratio),
    Claim("goals", "skate-to-goal policy loses <= {t:g} success points in every other engine", 15,
          _engine_transfer_loss, quick._engine_transfer_loss),
    Claim("goals", "full reproduction within {t:g} minutes", 90, _full_run_time),
)


@dataclass(frozen=True)
class Verdict:
    """A judged claim: its text, what was measured, and whether it holds."""

    claim: str
    measured: str
    holds: str
    source: str = TRAINED_NOW  # a full run trains every number it judges


def judge_claims(evidence: Evidence, table: str, claims: tuple[Claim, ...] = CLAIMS) -> list[Verdict]:
    """The rows of one claims table (``paper`` or ``goals``) that apply to this evidence."""
    out = []
    for c in claims:
        if c.table != table:
            continue
        judged = c.judge(evidence, c.threshold)
        if judged is not None:
            out.append(Verdict(c.label, *judged))
    return out


def judge_quick(evidence: QuickEvidence, claims: tuple[Claim, ...] = CLAIMS) -> list[Verdict]:
    """The quick preset's rows, paper's claims first, then the project goals (labelled so)."""
    out = []
    for table in ("paper", "goals"):
        for c in claims:
            judged = c.quick(evidence, c.threshold) if c.table == table and c.quick is not None else None
            if judged is not None:
                measured, source, holds = judged
                label = c.label if table == "paper" else f"project goal: {c.label}"
                out.append(Verdict(label, measured, holds, source))
    return out
