"""The ablation's table: one row per recipe (held-out successes per seed and engine, their
spread, failures by kind, amplitude quartiles, training cost), and its markdown and figure.

The table is typed (:class:`AblationTable`, :class:`AblationRow`, :class:`Spread`); ``to_dict`` is
the ``ablation.json`` layout and ``from_dict`` reads every one committed, older ones included (a
key added later is None where it is missing: no ``starts_from``, no stage choices)."""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from skatesim.train.evaluation.results import EvaluationMetrics, Record
from skatesim.train.evaluation.sweep import Cell
from skatesim.train.experiments.ablation_plan import (AMPLITUDE_EDGES, VALIDATION_TERRAIN_SEED, AblationConfig,
                                                      candidate_runs, chosen_runs, second_stage_runs)
from skatesim.train.experiments.presets import HELDOUT_EVAL_SEED, goal_env_config
from skatesim.train.experiments.recipes import RECIPES
from skatesim.train.report.evidence import NEAR_MISS_RADII, failure_breakdown, off_terrain_note, successes_by_bin
from skatesim.train.runs.figures import pyplot, save_figure


@dataclass(frozen=True)
class Spread:
    """A figure over seeds: mean, standard deviation and each seed's value, in seed order."""
    mean: float
    std: float
    per_seed: tuple[float, ...]  # as measured: counts stay integers

    @classmethod
    def of(cls, values) -> "Spread":
        return cls(float(np.mean(values)), float(np.std(values)), tuple(values))

    def to_dict(self) -> dict:
        return {"mean": self.mean, "std": self.std, "per_seed": list(self.per_seed)}

    @classmethod
    def from_dict(cls, d: dict) -> "Spread":
        return cls(d["mean"], d["std"], tuple(d["per_seed"]))


@dataclass(frozen=True)
class Quartile:
    """Successes on the held-out terrains of one amplitude bin."""
    amplitude: tuple[float, float]  # the bin's edges (m)
    terrains: int  # held-out terrains in the bin
    successes: Spread

    def to_dict(self) -> dict:
        return {"amplitude": list(self.amplitude), "terrains": self.terrains, **self.successes.to_dict()}

    @classmethod
    def from_dict(cls, d: dict) -> "Quartile":
        return cls(tuple(d["amplitude"]), d["terrains"], Spread.from_dict(d))


@dataclass(frozen=True)
class AblationRow:
    """One recipe's row: its successes (sampled, deterministic, in the other engines), by amplitude
    quartile, its failures summed over seeds (a count is None where some seed did not record
    it), its training cost, and, for a staged recipe, the stages it continued or kept."""
    variant: str
    description: str
    seeds: tuple[int, ...]
    stochastic: Spread
    deterministic: Spread
    mean_return_stochastic: tuple[float, ...]
    by_amplitude_quartile: tuple[Quartile, ...]
    failures: dict[str, int | None]  # evidence.failure_breakdown's kinds, summed over seeds
    other_engines: dict[str, Spread]  # sampled successes per evaluation engine other than the training one
    train_steps: Spread
    train_wall_clock_s: Spread
    starts_from: str | None  # the recipe whose final policy a second stage continues
    first_stages: tuple[dict, ...] | None  # choose_first_stages's choices, per seed
    second_stages: tuple[dict, ...] | None  # choose_second_stages's choices, per seed
    seeds_beating_gait: int

    def to_dict(self) -> dict:
        return {"variant": self.variant, "description": self.description, "seeds": list(self.seeds),
                "stochastic": self.stochastic.to_dict(), "deterministic": self.deterministic.to_dict(),
                "mean_return_stochastic": list(self.mean_return_stochastic),
                "by_amplitude_quartile": [q.to_dict() for q in self.by_amplitude_quartile],
                "failures": dict(self.failures),
                "other_engines": {e: s.to_dict() for e, s in self.other_engines.items()},
                "train_steps": self.train_steps.to_dict(), "train_wall_clock_s": self.train_wall_clock_s.to_dict(),
                "starts_from": self.starts_from, "first_stages": _listed(self.first_stages),
                "second_stages": _listed(self.second_stages), "seeds_beating_gait": self.seeds_beating_gait}

    @classmethod
    def from_dict(cls, d: dict) -> "AblationRow":
        return cls(variant=d["variant"], description=d["description"], seeds=tuple(d["seeds"]),
                   stochastic=Spread.from_dict(d["stochastic"]), deterministic=Spread.from_dict(d["deterministic"]),
                   mean_return_stochastic=tuple(d["mean_return_stochastic"]),
                   by_amplitude_quartile=tuple(Quartile.from_dict(q) for q in d["by_amplitude_quartile"]),
                   failures=dict(d["failures"]),
                   other_engines={e: Spread.from_dict(s) for e, s in (d.get("other_engines") or {}).items()},
                   train_steps=Spread.from_dict(d["train_steps"]),
                   train_wall_clock_s=Spread.from_dict(d["train_wall_clock_s"]), starts_from=d.get("starts_from"),
                   first_stages=_tupled(d.get("first_stages")), second_stages=_tupled(d.get("second_stages")),
                   seeds_beating_gait=d["seeds_beating_gait"])


@dataclass(frozen=True)
class AblationTable:
    """``ablation.json``: the ablation's settings and command, the held-out terrains, the gait's row and
    one :class:`AblationRow` per recipe."""
    config: dict  # asdict(AblationConfig)
    command: str
    terrains: int
    heldout: dict  # terrain_seed, amplitude, friction, eval_seed
    gait: dict  # successes, by_amplitude_quartile
    paper_seeds_beating_gait: int | None  # None: the paper recipe is not among the rows
    rows: tuple[AblationRow, ...]

    def to_dict(self) -> dict:
        return {"config": self.config, "command": self.command, "terrains": self.terrains, "heldout": self.heldout,
                "gait": self.gait, "paper_seeds_beating_gait": self.paper_seeds_beating_gait,
                "rows": [r.to_dict() for r in self.rows]}

    @classmethod
    def from_dict(cls, d: dict) -> "AblationTable":
        return cls(config=d["config"], command=d["command"], terrains=d["terrains"], heldout=d["heldout"],
                   gait=d["gait"], paper_seeds_beating_gait=d["paper_seeds_beating_gait"],
                   rows=tuple(AblationRow.from_dict(r) for r in d["rows"]))


def _listed(choices):
    return None if choices is None else list(choices)


def _tupled(choices):
    return None if choices is None else tuple(choices)


def ablation_table(ac: AblationConfig, summaries: dict[str, dict], cells: list[Cell], records: list[Record], gait: dict,
                   amplitudes, first_stages: dict[str, list[dict]] | None = None,
                   second_stages: dict[str, list[dict]] | None = None) -> AblationTable:
    """The table: one row per variant from its runs' training summaries (by run name) and the
    records of its evaluation ``cells``, the gait's row (its evaluation summary), and how many of
    the paper recipe's seeds beat the gait; ``amplitudes`` are the held-out terrains';
    ``first_stages`` and ``second_stages`` the choices of ``choose_first_stages`` and
    ``choose_second_stages``."""
    first_stages, second_stages = first_stages or {}, second_stages or {}
    goal_cfg = goal_env_config(ac.reproduce_config(), ac.train_engine)
    by: dict[tuple, EvaluationMetrics] = {(r.policy, r.evaluated_on, c.stochastic): r.metrics
                                          for c, r in zip(cells, records)}
    chosen = chosen_runs(ac, second_stages)
    rows = []
    for variant in ac.variants:
        names = [chosen[(variant, s)] for s in ac.seeds]
        start = RECIPES[variant].start_from  # a second stage costs its first stage too (every candidate)

        def spent(field: str, n: str, seed: int) -> float:  # every candidate of both stages
            runs = (second_stage_runs(variant, seed) + candidate_runs(variant, seed)) if start else [n]
            return sum(float(summaries[r][field]) for r in runs)
        home = [by[(n, ac.train_engine, True)] for n in names]
        det = [by[(n, ac.train_engine, False)] for n in names]
        bins = [successes_by_bin(m["per_episode"], amplitudes, AMPLITUDE_EDGES) for m in home]
        fails = [failure_breakdown(m["per_episode"], goal_cfg) for m in home]
        rows.append(AblationRow(
            variant=variant, description=RECIPES[variant].description, seeds=tuple(ac.seeds),
            stochastic=Spread.of([m["successes"] for m in home]),
            deterministic=Spread.of([m["successes"] for m in det]),
            mean_return_stochastic=tuple(m["mean_return"] for m in home),
            by_amplitude_quartile=tuple(
                Quartile((AMPLITUDE_EDGES[b], AMPLITUDE_EDGES[b + 1]), bins[0][b][1],
                         Spread.of([s[b][0] for s in bins])) for b in range(len(AMPLITUDE_EDGES) - 1)),
            failures={k: None if any(f[k] is None for f in fails) else int(sum(f[k] for f in fails))
                      for k in fails[0]},  # summed over seeds (None: not recorded for some seed)
            other_engines={e: Spread.of([by[(n, e, True)]["successes"] for n in names]) for e in ac.backends[1:]},
            train_steps=Spread.of([int(spent("env_steps", n, s)) for n, s in zip(names, ac.seeds)]),
            train_wall_clock_s=Spread.of([spent("wall_clock_s", n, s) for n, s in zip(names, ac.seeds)]),
            starts_from=start, first_stages=_tupled(first_stages.get(variant)),
            second_stages=_tupled(second_stages.get(variant)),
            seeds_beating_gait=sum(m["successes"] > gait["successes"] for m in home)))
    paper = next((r for r in rows if r.variant == "paper"), None)
    return AblationTable(
        config=asdict(ac), command=ac.command(), terrains=ac.terrains,
        heldout={"terrain_seed": ac.reproduce_config().goal_terrain_seed, "amplitude": [0.0, 0.2],
                 "friction": [0.5, 1.0], "eval_seed": HELDOUT_EVAL_SEED},
        gait={"successes": gait["successes"], "by_amplitude_quartile": [
            k for k, _ in successes_by_bin(gait["per_episode"], amplitudes, AMPLITUDE_EDGES)]},
        paper_seeds_beating_gait=None if paper is None else paper.seeds_beating_gait, rows=tuple(rows))


def _pm(s: Spread, digits: int = 1) -> str:
    return f"{s.mean:.{digits}f} ± {s.std:.{digits}f} ({', '.join(f'{x:g}' for x in s.per_seed)})"


def ablation_markdown(table: AblationTable) -> str:
    """``ablation.md``: the table with what each column means."""
    n, rows = table.terrains, table.rows
    others = list(rows[0].other_engines) if rows else []
    head = (["variant", f"stochastic /{n}", f"deterministic /{n}", "by amplitude quartile (stochastic)",
             "failures: fell / timed out; where they stopped (past, short, beside)",
             f"near misses (within {NEAR_MISS_RADII} radii)"]
            + [f"{e} /{n}" for e in others] + ["train steps", "wall-clock (s)"])
    L = ["# Ablation: recipes on the held-out terrains", "",
         f"Every variant trained skate-to-goal on fs-cs in {table.config['backends'][0]} with seeds "
         f"{', '.join(map(str, table.config['seeds']))}, and evaluated on the same {n} held-out terrains "
         f"(terrain seed {table.heldout['terrain_seed']}, amplitude [0, 0.2] m, mu [0.5, 1]). Successes are "
         "mean ± std over seeds, then each seed; quartiles and failures are from the sampled policy in the "
         "training engine (failures summed over seeds; past, short and beside say where every failure, fallen or "
         "timed out, stopped relative to the goal circle; 'off the terrain' counts those that ended beyond the height "
         f"field's edge, most of them falls after skating off it; a near miss came within {NEAR_MISS_RADII} success radii "
         "of the goal but never inside the circle). A second stage's train steps and wall-clock include "
         "its first stage's. 'perceptive' observes terrain heights: the paper's policy is blind.", "",
         f"Made by `{table.command}`.", "",
         "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        f = r.failures
        quart = " / ".join(f"{q.successes.mean:.1f}/{q.terrains}" for q in r.by_amplitude_quartile)
        cells = [r.variant, _pm(r.stochastic), _pm(r.deterministic), quart,
                 f"{f['fell']}{off_terrain_note(f)} / {f['timed_out']}"
                 + (f" / {f['diverged']} diverged" if f.get("diverged") else "")
                 + f"; {f['past']}, {f['short']}, {f['beside']}",
                 "n/a" if f.get("near_miss") is None else str(f["near_miss"])]
        cells += [_pm(r.other_engines[e]) for e in others]
        cells += [f"{r.train_steps.mean:,.0f}", f"{r.train_wall_clock_s.mean:,.0f}"]
        L.append("| " + " | ".join(cells) + " |")
    g = table.gait
    L += ["", f"Open-loop gait on the same terrains: {g['successes']}/{n} "
          f"(by quartile {' / '.join(map(str, g['by_amplitude_quartile']))})."]
    if table.paper_seeds_beating_gait is not None:
        L.append(f"Seeds of the paper's recipe that beat the gait (sampled): {table.paper_seeds_beating_gait} "
                 f"of {len(table.config['seeds'])}.")
    L += _stage_notes(table)
    L += ["", "Variants:", ""] + [f"- `{r.variant}`: {r.description}" for r in rows]
    return "\n".join(L) + "\n"


def _stage_notes(table: AblationTable) -> list[str]:
    """The markdown's lines on which first and second stages the staged recipes continued or kept."""
    L = []
    for r in table.rows:
        if r.first_stages:
            L.append(f"`{r.variant}` continued, per seed, the first stage with the most validation successes "
                     f"(sampled, terrain seed {VALIDATION_TERRAIN_SEED}): " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} ("
                         + " vs ".join(f"{n} {k}" for n, k in zip(c["candidates"], c["validation_successes"])) + ")"
                         for c in r.first_stages) + ".")
    for r in table.rows:
        if r.second_stages:
            L.append(f"`{r.variant}` kept, per seed, the second stage whose fewest validation successes in "
                     f"any engine ({', '.join(table.config['backends'])}) were the most: " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} (" + " vs ".join(
                             f"{n} {'/'.join(str(c['validation_successes'][e][k]) for e in c['validation_successes'])}"
                             for k, n in enumerate(c["candidates"])) + ")" for c in r.second_stages) + ".")
    return L


def ablation_figure(table: AblationTable, out: Path) -> str:
    """``ablation.png``: successes per variant (mean, std, each seed) per evaluation, and the gait."""
    plt = pyplot()
    rows = table.rows
    series = [("stochastic", lambda r: r.stochastic), ("deterministic", lambda r: r.deterministic)]
    series += [(f"{e} (stochastic)", lambda r, e=e: r.other_engines[e]) for e in rows[0].other_engines]
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(rows) + 2), 3.8))
    w = 0.8 / len(series)
    for k, (label, get) in enumerate(series):
        x = np.arange(len(rows)) + (k - (len(series) - 1) / 2) * w
        ax.bar(x, [get(r).mean for r in rows], w, yerr=[get(r).std for r in rows], label=label, capsize=3)
        for xi, r in zip(x, rows):
            ax.plot([xi] * len(get(r).per_seed), list(get(r).per_seed), "k.", ms=4)
    ax.axhline(table.gait["successes"], color="grey", ls="--", label="open-loop gait")
    names = [r.variant for r in rows]
    slanted = max(map(len, names)) * len(rows) > 60  # long names side by side would overlap
    ax.set_xticks(np.arange(len(rows)), names, rotation=15 if slanted else 0, ha="right" if slanted else "center",
                  fontsize=8 if slanted else None)
    ax.set_ylabel(f"successes / {table.terrains} held-out terrains")
    ax.set_ylim(0, table.terrains * 1.05)
    ax.legend(fontsize=7)
    save_figure(fig, Path(out) / "ablation.png")
    return "ablation.png"
