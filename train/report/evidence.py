"""Numbers derived from a reproduction's records, shared by its tables, figures and claims."""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from skatesim.envs.config import EnvConfig
from skatesim.systems import get_system
from skatesim.train.evaluation.results import GOAL_CONTROLLERS, Results

PARTS = ("straight", "transfer", "goal", "skates", "engines", "amplitude")


def training_groups(results: Results) -> dict[str, list[dict]]:
    """Part 1's runs by system (fs-cs by IK mode), each run's metrics with its curve as arrays."""
    groups: dict[str, list] = {}
    for r in results.rows("training"):
        m = r.metrics
        key = f"{m['system']} ({m['ik']})" if get_system(m["system"]).needs_ik else m["system"]
        curve = {k: np.array(v, dtype=float) for k, v in m["curve"].items()}
        groups.setdefault(key, []).append({**m, "curve": curve})
    return groups


@dataclass(frozen=True)
class TrainingStats:
    """One group's end-of-training figures, over its seeds."""

    mean_return: float
    mean_length: float
    wall_clock_s: float  # mean per run
    steps_per_s: float
    return_std: float = 0.0
    seeds: int = 1


def training_stats(groups: dict[str, list[dict]]) -> dict[str, TrainingStats]:
    """Final return and length (NaN-aware mean over seeds), wall-clock and env steps/s per group."""
    stats = {}
    for g, runs in groups.items():
        r_ = [float(r["final_mean_return"]) for r in runs]
        l_ = [float(r["final_mean_length"]) for r in runs]
        w_ = [float(r["wall_clock_s"]) for r in runs]
        steps = runs[0]["curve"]["env_steps"][-1]
        stats[g] = TrainingStats(np.nanmean(r_), np.nanmean(l_), np.mean(w_), steps / np.mean(w_),
                                 return_std=np.nanstd(r_), seeds=len(runs))
    return stats


def goal_env(results: Results) -> EnvConfig:
    """The environment part 3's policy was trained and evaluated in (goal, success radius)."""
    return EnvConfig.from_dict(results.rows("goal")[0].metrics["env"])  # a results file of any layout


def goal_rows(results: Results) -> dict[str, dict]:
    """Part 3's evaluation summaries by controller key (``policy``, ``policy_deterministic``, ``gait``),
    the first training seed's."""
    out = {}
    for key, name in GOAL_CONTROLLERS.items():
        r = results.one("goal", policy=name, knob=None)
        if r is not None:
            out[key] = r.metrics
    return out


def goal_seed_rows(results: Results) -> list[tuple[int, dict, dict | None]]:
    """Part 3's learned policy per training seed: (seed, sampled summary, deterministic summary
    or None), the first seed (``goal_rows``) first; empty while part 3 is pending."""
    head = goal_rows(results)
    if "policy" not in head:
        return []
    seeds = tuple(results.config.get("goal_seeds", (0,)))  # a results file from before seeds: seed 0
    rows = [(int(seeds[0]), head["policy"], head.get("policy_deterministic"))]
    for seed in seeds[1:]:
        sampled = results.one("goal", policy=GOAL_CONTROLLERS["policy"], knob="seed", value=seed)
        det = results.one("goal", policy=GOAL_CONTROLLERS["policy_deterministic"], knob="seed", value=seed)
        if sampled is not None:
            rows.append((int(seed), sampled.metrics, det.metrics if det is not None else None))
    return rows


NEAR_MISS_RADII = 2  # a failure whose closest approach came within this many success radii is a near miss


def failure_breakdown(episodes: list[dict], cfg: EnvConfig) -> dict:
    """Unsuccessful skate-to-goal episodes (run in ``cfg``) by how they ended: fell or
    ran out of time, and where the body stopped relative to the goal circle. ``near_miss``:
    those that came within ``NEAR_MISS_RADII`` success radii of the goal but never inside
    the circle (None for episodes recorded without their closest approach). ``off_terrain``:
    those that ended off the height field, most of them "fell" after skating off its edge
    (None for episodes recorded without it)."""
    gx, r = cfg.goal[0], cfg.success_radius
    failed = [e for e in episodes if not e["success"]]
    x = np.array([e["end_position"][0] for e in failed])
    closest = [e.get("closest_goal_distance") for e in failed]
    near = None if any(c is None for c in closest) else sum(c < NEAR_MISS_RADII * r for c in closest)
    off = [e.get("off_terrain") for e in failed]
    return {"failures": len(failed), "fell": sum(bool(e["fell"]) for e in failed),
            "diverged": sum(bool(e.get("diverged")) for e in failed),  # the core reset a blown-up simulation
            "off_terrain": None if any(o is None for o in off) else sum(off),
            "timed_out": sum(e["length"] >= cfg.episode_length and not e["fell"] for e in failed),
            "past": int((x > gx + r).sum()), "short": int((x < gx - r).sum()),
            "beside": int((np.abs(x - gx) <= r).sum()), "near_miss": near}


def off_terrain_note(failures: dict) -> str:
    """' (N off the terrain)' for a failure table's fell cell; '' where episodes did not record it."""
    off = failures.get("off_terrain")
    return "" if off is None else f" ({off} off the terrain)"


def successes_by_bin(episodes: list[dict], values, edges) -> list[tuple[int, int]]:
    """(successes, episodes) per bin of ``values`` (one per episode, e.g. each terrain's amplitude)
    between consecutive ``edges``; the outer bins take everything below or above the inner edges."""
    edges = np.asarray(edges, dtype=float)
    ok = np.array([bool(e["success"]) for e in episodes])
    bins = np.clip(np.digitize(np.asarray(values, dtype=float), edges[1:-1]), 0, len(edges) - 2)
    return [(int(ok[bins == b].sum()), int((bins == b).sum())) for b in range(len(edges) - 1)]


def engine_success_loss(results: Results, backends) -> dict[str, float]:
    """Skate-to-goal success points lost when a policy moves from its training engine to the
    other: on the training distribution (matrix) and on the held-out terrains."""
    def rates(kind, rate):
        return {(r.trained_on, r.evaluated_on): rate(r.metrics) for r in results.rows(kind)
                if r.policy == "goal_fs-cs" and rate(r.metrics) is not None}

    out = {}
    matrix = rates("matrix", lambda m: None if m.get("success_rate") is None else 100 * m["success_rate"])
    held = rates("heldout", lambda m: 100 * m["successes"] / m["episodes"])
    for label, table in (("", matrix), (", held-out", held)):
        for trn in backends:
            home = table.get((trn, trn))
            for ev in backends:
                away = table.get((trn, ev))
                if ev != trn and home is not None and away is not None:
                    out[f"{trn} -> {ev}{label}"] = home - away
    return out


def engine_transfer_losses(results: Results, backends) -> list[dict]:
    """Part 5's transfer loss for every policy and every ordered pair of engines (any number
    of engines: E x (E - 1) rows per policy): the policy's figure in its training engine
    minus the same figure in the other (success points for skate-to-goal, forward speed in
    m/s for skate-straight), on the training distribution (the matrix records)."""
    matrix = {(r.policy, r.trained_on, r.evaluated_on): r.metrics for r in results.rows("matrix")}
    rows = []
    for g in sorted({r.policy for r in results.rows("matrix")}):
        goal = g.startswith("goal")
        metric = "success points" if goal else "forward speed (m/s)"

        def value(m):
            v = m.get("success_rate") if goal else m.get("mean_forward_speed_mps")
            return None if v is None else (100 * v if goal else v)
        for trn in backends:
            home = matrix.get((g, trn, trn))
            for ev in backends:
                away = matrix.get((g, trn, ev))
                if ev == trn or home is None or away is None or value(home) is None or value(away) is None:
                    continue
                rows.append({"policy": g, "trained_on": trn, "evaluated_on": ev, "metric": metric,
                             "home": value(home), "away": value(away), "loss": value(home) - value(away)})
    return rows


@dataclass(frozen=True)
class Evidence:
    """Everything the claims are judged from (build it from results, or by hand in a test)."""

    training: dict[str, TrainingStats] = field(default_factory=dict)
    transfer: dict = field(default_factory=dict)  # the transfer record's metrics; empty: part 2 pending
    goal_counts: tuple[int, int, int] | None = None  # policy successes, gait successes, terrains
    goal_deterministic_successes: int | None = None
    # the paper's recipe per training seed: (seed, sampled successes, deterministic successes or
    # None), out of goal_counts' terrains; empty: one seed (goal_counts alone)
    goal_seed_successes: tuple[tuple[int, int, int | None], ...] = ()
    engine_loss: dict[str, float] | None = None  # None: part 5 pending
    timings: dict = field(default_factory=dict)  # seconds per finished part
    episode_length: int = 1000
    amplitude: list = field(default_factory=list)  # part 6's rows (amplitude.amplitude_sweep); empty: pending

    @classmethod
    def from_results(cls, results: Results) -> "Evidence":
        """The evidence in a results file."""
        tr = results.one("transfer")
        goal = goal_rows(results)
        counts = None
        if "policy" in goal:
            counts = (goal["policy"].get("successes", 0), goal["gait"].get("successes", 0),
                      goal["policy"]["episodes"])
        det = goal.get("policy_deterministic")
        per_seed = tuple((seed, p.get("successes", 0), d.get("successes", 0) if d else None)
                         for seed, p, d in goal_seed_rows(results))
        return cls(training=training_stats(training_groups(results)), transfer=tr.metrics if tr else {},
                   goal_counts=counts, goal_deterministic_successes=det["successes"] if det else None,
                   goal_seed_successes=per_seed if len(per_seed) > 1 else (),
                   engine_loss=engine_success_loss(results, results.config["backends"])
                   if results.has("matrix") else None,
                   timings=results.timings, episode_length=results.config["episode_length"],
                   amplitude=[r.metrics for r in results.rows("amplitude")])

    def final(self, group: str, field_name: str) -> float:
        """A group's final figure, NaN when the group did not run."""
        s = self.training.get(group)
        return getattr(s, field_name) if s is not None else math.nan
