"""`skatesim ablation`: named recipes (``train/experiments/recipes.py``) x training seeds, each run evaluated
on the same held-out terrains, one table row per recipe (issue 18).

Every run trains skate-to-goal on fs-cs (IK table) in the first of ``backends``; every policy is
then evaluated on the held-out set of reproduce's part 3 (terrain seed 10000, amplitude
[0, 0.2] m, mu [0.5, 1], one episode per terrain, evaluation seed ``HELDOUT_EVAL_SEED``):
sampled and deterministic in its training engine, sampled in the others. The open-loop gait
runs on the same terrains. Resumable like ``reproduce``: finished runs (``runs/.done``) and
finished evaluation cells (``.cells``) are kept; training and evaluations are units on
``JobRunner`` (progress with ETA on stderr). A second-stage recipe (``Recipe.start_from``) trains
after its first stage, from that run's final checkpoint, and its row counts both stages' steps
and wall-clock; a first stage not named in ``variants`` is trained for it but gets no row. One
that chooses among first stages (``Recipe.first_stage_candidates``) has each candidate
evaluated on validation terrains (terrain seed ``VALIDATION_TERRAIN_SEED``, the
held-out distribution, never the held-out set), continues the best, and counts every
candidate's cost; ``first_stages.json`` records each choice. One with
``Recipe.second_stage_candidates`` trains that many second stages per seed from the chosen
first stage, evaluates each on the validation terrains in every engine of ``backends``, keeps
the one whose worst engine there is best (``second_stages.json``), and counts them all.
Writes ``ablation.json``, ``ablation.md`` and ``ablation.png`` in the output directory.
"""
from __future__ import annotations

import json
import os
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import numpy as np

from skatesim import validation as v
from skatesim.backends.engines import BACKENDS
from skatesim.terrain import load_terrain_set
from skatesim.train.report.evidence import NEAR_MISS_RADII, failure_breakdown, off_terrain_note, successes_by_bin
from skatesim.train.jobs.units import JobRunner, Unit, unit_resources
from skatesim.train.experiments.recipes import CANDIDATE_SEED_STRIDE, RECIPES, candidate_seeds, recipe_config, second_stage_seeds
from skatesim.train.experiments.reproduce import (HELDOUT_EVAL_SEED, ReproduceConfig, _cells_or_raise, gait_unit,
                                      goal_env_config, goal_terrain_set, heldout_terrain_set)
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.train.runs.figures import pyplot, save_figure
from skatesim.train.runs.rundir import atomic_write_bytes, hold_run_dir
from skatesim.train.jobs.training import _done_mark, train_runs
from skatesim.train.evaluation.sweep import Cell

PAPER_GOAL_STEPS = ReproduceConfig().goal_steps  # the paper's skate-to-goal budget: a recipe's default
AMPLITUDE_EDGES = (0.0, 0.05, 0.1, 0.15, 0.2)  # quartiles of the held-out amplitude range (m)
SIZE_FIELDS = ("steps", "terrains", "num_envs", "episode_length")  # what a resumed ablation must keep
# where a recipe chooses among first stages: the held-out distribution, another terrain seed (the
# held-out set's is 10000) and another evaluation seed, so no choice has seen a held-out terrain
VALIDATION_TERRAIN_SEED = 20000
VALIDATION_EVAL_SEED = 20000


def _csv(text: str, parse=str) -> tuple:
    return tuple(parse(x.strip()) for x in text.split(",") if x.strip())


@dataclass(frozen=True)
class AblationConfig:
    """What an ablation trains and evaluates."""

    variants: tuple[str, ...] = ("paper", "curriculum", "randomised", "perceptive", "robust")
    seeds: tuple[int, ...] = (0, 1, 2)
    steps: int | None = None  # env steps per run; None: each recipe's own budget (the paper's 2 M)
    backends: tuple[str, ...] = ("mujoco", "pybullet")  # runs train in the first; all evaluate
    terrains: int = 100  # held-out terrains (one evaluation episode each)
    num_envs: int = 64
    episode_length: int = 1000
    jobs: int | None = None  # CPUs of the local Ray instance (None: every core; 1: in process, no Ray)

    def __post_init__(self):
        where = "AblationConfig"
        for name, options in (("variants", tuple(RECIPES)), ("backends", BACKENDS)):
            object.__setattr__(self, name, v.distinct_items(where, name, getattr(self, name),
                                                            lambda x, n=name, o=options: v.choice(where, n, x, o)))
        object.__setattr__(self, "seeds", v.distinct_items(where, "seeds", self.seeds,
                                                           lambda s: v.integer(where, "seeds", s, minimum=0)))
        for name in ("terrains", "num_envs", "episode_length") + (("steps",) if self.steps is not None else ()):
            object.__setattr__(self, name, v.integer(where, name, getattr(self, name), minimum=1))
        if self.jobs is not None:
            object.__setattr__(self, "jobs", v.integer(where, "jobs", self.jobs, minimum=1))
        for x in self.variants:  # a second-stage candidate's run would be another seed's own run
            clash = [(s, c) for s in self.seeds for c in second_stage_seeds(RECIPES[x], s)[1:] if c in self.seeds]
            if clash:
                v.fail(where, "seeds", ",".join(map(str, self.seeds)),
                       f"include {clash[0][1]}, the training seed of seed {clash[0][0]}'s second-stage candidate "
                       f"of '{x}' (both would be run {run_name(x, clash[0][1])}); choose seeds that differ by "
                       f"other than a multiple of {CANDIDATE_SEED_STRIDE}")

    @property
    def train_engine(self) -> str:
        """The engine every run trains in."""
        return self.backends[0]

    def reproduce_config(self) -> ReproduceConfig:
        """The reproduction sizes whose held-out set and goal environment this ablation shares."""
        return ReproduceConfig(goal_terrains=self.terrains, num_envs=self.num_envs,
                               episode_length=self.episode_length, backends=self.backends)

    def train_config(self, variant: str, seed: int, init_from: str | None = None):
        """The TrainConfig of one run: recipe ``variant`` on reproduce's goal environment;
        ``init_from`` (a second stage's start: its first stage's final checkpoint)."""
        env = goal_env_config(self.reproduce_config(), self.train_engine)
        cfg = recipe_config(variant, backend=self.train_engine, seed=seed, total_steps=self.steps or PAPER_GOAL_STEPS,
                            steps_given=self.steps is not None, num_envs=env.num_envs,
                            episode_length=env.episode_length, ik_mode=env.ik_mode)
        return replace(cfg, init_from=init_from)

    def command(self) -> str:
        """The ``skatesim ablation`` command line of this config (the report names it)."""
        opt = [f"--variants {','.join(self.variants)}", f"--seeds {','.join(map(str, self.seeds))}"]
        opt += [f"--steps {self.steps}"] if self.steps else []
        opt += [f"--backends {','.join(self.backends)}", f"--terrains {self.terrains}",
                f"--num-envs {self.num_envs}", f"--episode-length {self.episode_length}"]
        return "skatesim ablation " + " ".join(opt) + " --out DIR"


def run_name(variant: str, seed: int) -> str:
    """A run's directory name under ``runs/``."""
    return f"{variant}_s{seed}"


def _say(msg: str) -> None:
    import sys

    print(f"[ablation] {msg}", file=sys.stderr, flush=True)


def run_seeds(ac: AblationConfig, variant: str) -> tuple[int, ...]:
    """The seeds ``variant``'s runs train with: the ablation's, then every first-stage candidate
    a second stage of the ablation chooses among (``Recipe.first_stage_candidates``)."""
    seeds = list(ac.seeds)
    for x in ac.variants:
        if RECIPES[x].start_from == variant:
            seeds += [c for s in ac.seeds for c in candidate_seeds(RECIPES[x], s) if c not in seeds]
    return tuple(seeds)


def first_stage_recipes(ac: AblationConfig) -> list[str]:
    """The recipes trained from scratch: the named first stages, then those a named second stage
    continues without naming them (trained for it, but given no row or held-out evaluation)."""
    named = [x for x in ac.variants if RECIPES[x].start_from is None]
    return list(dict.fromkeys(named + [RECIPES[x].start_from for x in ac.variants if RECIPES[x].start_from]))


def candidate_runs(variant: str, seed: int) -> list[str]:
    """The first-stage runs second stage ``variant`` of training seed ``seed`` chooses among
    (one, the seed's own, unless it has ``first_stage_candidates``)."""
    r = RECIPES[variant]
    return [run_name(r.start_from, c) for c in candidate_seeds(r, seed)]


def second_stage_runs(variant: str, seed: int) -> list[str]:
    """The runs of ``variant`` for training seed ``seed``: the seed's own, then its other
    second-stage candidates (``Recipe.second_stage_candidates``), all from the same first stage."""
    return [run_name(variant, c) for c in second_stage_seeds(RECIPES[variant], seed)]


def validation_cells(ac: AblationConfig, names, engines: tuple[str, ...] | None = None) -> list[Cell]:
    """The evaluations a recipe chooses its runs ``names`` by: each final policy, sampled, on the
    validation terrains, in each of ``engines`` (default: the training engine)."""
    return [Cell("validation", n, ac.train_engine, f"runs/{n}", e, episodes=ac.terrains,
                 seed=VALIDATION_EVAL_SEED, stochastic=True, terrains="validation")
            for n in dict.fromkeys(names) for e in engines or (ac.train_engine,)]


def best_candidate(names: list[str], successes: list[int]) -> str:
    """The first stage to continue: the most validation successes; a tie keeps the earlier
    candidate (the seed's own run first)."""
    return names[int(np.argmax(successes))]


def best_worst_engine(names: list[str], by_engine: dict[str, list[int]]) -> tuple[list[int], str]:
    """Each candidate's fewest validation successes over the engines of ``by_engine`` (engine ->
    successes per candidate), and the candidate whose fewest are the most (a tie keeps the earlier)."""
    fewest = [min(counts[k] for counts in by_engine.values()) for k in range(len(names))]
    return fewest, best_candidate(names, fewest)


def _validate(out: Path, ac: AblationConfig, runner: JobRunner, cells: list[Cell], what: str) -> dict:
    """Validation successes of ``cells`` by (run, engine), on the validation set (made once)."""
    index = goal_terrain_set(out / "validation_terrains", ac.terrains, VALIDATION_TERRAIN_SEED)
    terrains = load_terrain_set(index)[:ac.terrains]
    _say(f"evaluating {len(cells)} cells of {what} on {ac.terrains} validation terrains to choose among them")
    return {(c.policy, c.engine): r.metrics["successes"] for c, r in zip(cells, _cells_or_raise(
        cells, runner, {"validation": terrains}, done_dir=out / ".cells", root=out))}


def _write_choices(path: Path, ac: AblationConfig, choices: dict, engines: tuple[str, ...]) -> None:
    atomic_write_bytes(path, json.dumps(
        {"validation": {"terrain_seed": VALIDATION_TERRAIN_SEED, "eval_seed": VALIDATION_EVAL_SEED,
                        "terrains": ac.terrains, "amplitude": [0.0, 0.2], "friction": [0.5, 1.0],
                        "engines": list(engines)},
         "choices": choices}, indent=1).encode())


def choose_first_stages(out: Path, ac: AblationConfig, runner: JobRunner) -> dict[str, list[dict]]:
    """Per second stage that chooses among first stages, per seed: its candidates' validation
    successes and the run it continues (the most successes; a tie keeps the seed's own run).
    Written to ``first_stages.json``."""
    choosers = [x for x in ac.variants if RECIPES[x].first_stage_candidates > 1]
    choices = {}
    for x in choosers:
        found = _validate(out, ac, runner, validation_cells(ac, [n for s in ac.seeds for n in candidate_runs(x, s)]),
                          f"'{x}''s first stages")
        choices[x] = []
        for s in ac.seeds:
            names = candidate_runs(x, s)
            counts = [found[(n, ac.train_engine)] for n in names]
            choices[x].append({"seed": s, "candidates": names, "validation_successes": counts,
                               "chosen": best_candidate(names, counts)})
    if choices:
        _write_choices(out / "first_stages.json", ac, choices, (ac.train_engine,))
    return choices


def choose_second_stages(out: Path, ac: AblationConfig, runner: JobRunner) -> dict[str, list[dict]]:
    """Per recipe with second-stage candidates, per seed: each candidate's validation successes in
    every engine of the ablation, the fewest of them, and the run kept (the most of those fewest:
    its worst engine is the best worst; a tie keeps the seed's own run). Written to
    ``second_stages.json``."""
    choosers = [x for x in ac.variants if RECIPES[x].second_stage_candidates > 1]
    choices = {}
    for x in choosers:
        found = _validate(out, ac, runner, validation_cells(
            ac, [n for s in ac.seeds for n in second_stage_runs(x, s)], ac.backends), f"'{x}''s second stages")
        choices[x] = []
        for s in ac.seeds:
            names = second_stage_runs(x, s)
            by_engine = {e: [found[(n, e)] for n in names] for e in ac.backends}
            fewest, chosen = best_worst_engine(names, by_engine)
            choices[x].append({"seed": s, "candidates": names, "validation_successes": by_engine,
                               "fewest": fewest, "chosen": chosen})
    if choices:
        _write_choices(out / "second_stages.json", ac, choices, ac.backends)
    return choices


def chosen_runs(ac: AblationConfig, second_stages: dict[str, list[dict]] | None = None) -> dict[tuple, str]:
    """The run of each (variant, seed) the table reports: the seed's own, or the second stage
    ``choose_second_stages`` kept."""
    kept = {(x, c["seed"]): c["chosen"] for x, cs in (second_stages or {}).items() for c in cs}
    return {(x, s): kept.get((x, s), run_name(x, s)) for x in ac.variants for s in ac.seeds}


def _check_sizes(out: Path, ac: AblationConfig) -> None:
    """Refuse to resume an ablation of other sizes or another training engine in the same
    directory (its rows would mix). The engines it evaluates in after the first may change:
    finished evaluations are kept per engine, so adding one (``--backends pybullet,mujoco,warp``
    after ``pybullet,mujoco``) evaluates only the new engine's cells."""
    path = out / "ablation_config.json"
    if path.is_file():
        prev = json.loads(path.read_text())
        prev["training engine"] = (prev.get("backends") or [None])[0]
        now = {**{f: getattr(ac, f) for f in SIZE_FIELDS}, "training engine": ac.train_engine}
        changed = [f for f in now if prev.get(f) != now[f]]
        if changed:
            raise ValueError(f"'{out}' holds an ablation with other {', '.join(changed)} "
                             f"({', '.join(f'{f}={prev.get(f)}' for f in changed)}); use another --out")
    atomic_write_bytes(path, json.dumps(asdict(ac), indent=1).encode())


def eval_cells(ac: AblationConfig, second_stages: dict[str, list[dict]] | None = None) -> list[Cell]:
    """Every reported policy's held-out evaluations (``chosen_runs``): sampled and deterministic
    in its training engine, sampled in each other engine. A cell names its run relative to the
    ablation directory, so a copied or moved ablation keeps its finished cells."""
    cells, chosen = [], chosen_runs(ac, second_stages)
    for variant in ac.variants:
        for seed in ac.seeds:
            name = chosen[(variant, seed)]
            for engine in ac.backends:
                for stochastic in (True, False) if engine == ac.train_engine else (True,):
                    cells.append(Cell("ablation", name, ac.train_engine, f"runs/{name}", engine,
                                      episodes=ac.terrains, seed=HELDOUT_EVAL_SEED, stochastic=stochastic,
                                      terrains="heldout", keep_episodes=True))
    return cells


def _spread(values: list[float]) -> dict:
    return {"mean": float(np.mean(values)), "std": float(np.std(values)), "per_seed": list(values)}


def ablation_table(ac: AblationConfig, summaries: dict[str, dict], cells: list[Cell], records, gait: dict,
                   amplitudes, first_stages: dict[str, list[dict]] | None = None,
                   second_stages: dict[str, list[dict]] | None = None) -> dict:
    """The table (a JSON-ready dict): one row per variant from its runs' training summaries (by
    run name) and the records of its evaluation ``cells``, the gait's row (its evaluation
    summary), and how many of the paper recipe's seeds beat the gait; ``amplitudes`` are the
    held-out terrains'; ``first_stages`` and ``second_stages`` the choices of
    ``choose_first_stages`` and ``choose_second_stages``."""
    first_stages, second_stages = first_stages or {}, second_stages or {}
    goal_cfg = goal_env_config(ac.reproduce_config(), ac.train_engine)
    by = {(r.policy, r.evaluated_on, c.stochastic): r.metrics for c, r in zip(cells, records)}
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
        rows.append({
            "variant": variant, "description": RECIPES[variant].description, "seeds": list(ac.seeds),
            "stochastic": _spread([m["successes"] for m in home]),
            "deterministic": _spread([m["successes"] for m in det]),
            "mean_return_stochastic": [m["mean_return"] for m in home],
            "by_amplitude_quartile": [
                {"amplitude": [AMPLITUDE_EDGES[b], AMPLITUDE_EDGES[b + 1]], "terrains": bins[0][b][1],
                 **_spread([s[b][0] for s in bins])} for b in range(len(AMPLITUDE_EDGES) - 1)],
            "failures": {k: None if any(f[k] is None for f in fails) else int(sum(f[k] for f in fails))
                         for k in fails[0]},  # summed over seeds (None: not recorded for some seed)
            "other_engines": {e: _spread([by[(n, e, True)]["successes"] for n in names])
                              for e in ac.backends[1:]},
            "train_steps": _spread([int(spent("env_steps", n, s)) for n, s in zip(names, ac.seeds)]),
            "train_wall_clock_s": _spread([spent("wall_clock_s", n, s) for n, s in zip(names, ac.seeds)]),
            "starts_from": start,
            "first_stages": first_stages.get(variant),
            "second_stages": second_stages.get(variant),
            "seeds_beating_gait": sum(m["successes"] > gait["successes"] for m in home),
        })
    paper = next((r for r in rows if r["variant"] == "paper"), None)
    return {"config": asdict(ac), "command": ac.command(), "terrains": ac.terrains,
            "heldout": {"terrain_seed": ac.reproduce_config().goal_terrain_seed, "amplitude": [0.0, 0.2],
                        "friction": [0.5, 1.0], "eval_seed": HELDOUT_EVAL_SEED},
            "gait": {"successes": gait["successes"], "by_amplitude_quartile": [
                k for k, _ in successes_by_bin(gait["per_episode"], amplitudes, AMPLITUDE_EDGES)]},
            "paper_seeds_beating_gait": None if paper is None else paper["seeds_beating_gait"],
            "rows": rows}


def _pm(s: dict, digits: int = 1) -> str:
    return f"{s['mean']:.{digits}f} ± {s['std']:.{digits}f} ({', '.join(f'{x:g}' for x in s['per_seed'])})"


def ablation_markdown(table: dict) -> str:
    """``ablation.md``: the table with what each column means."""
    n, rows = table["terrains"], table["rows"]
    others = list(rows[0]["other_engines"]) if rows else []
    head = (["variant", f"stochastic /{n}", f"deterministic /{n}", "by amplitude quartile (stochastic)",
             "failures: fell / timed out; where they stopped (past, short, beside)",
             f"near misses (within {NEAR_MISS_RADII} radii)"]
            + [f"{e} /{n}" for e in others] + ["train steps", "wall-clock (s)"])
    L = ["# Ablation: recipes on the held-out terrains", "",
         f"Every variant trained skate-to-goal on fs-cs in {table['config']['backends'][0]} with seeds "
         f"{', '.join(map(str, table['config']['seeds']))}, and evaluated on the same {n} held-out terrains "
         f"(terrain seed {table['heldout']['terrain_seed']}, amplitude [0, 0.2] m, mu [0.5, 1]). Successes are "
         "mean ± std over seeds, then each seed; quartiles and failures are from the sampled policy in the "
         "training engine (failures summed over seeds; past, short and beside say where every failure, fallen or "
         "timed out, stopped relative to the goal circle; 'off the terrain' counts those that ended beyond the height "
         f"field's edge, most of them falls after skating off it; a near miss came within {NEAR_MISS_RADII} success radii "
         "of the goal but never inside the circle). A second stage's train steps and wall-clock include "
         "its first stage's. 'perceptive' observes terrain heights: the paper's policy is blind.", "",
         f"Made by `{table['command']}`.", "",
         "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for r in rows:
        f = r["failures"]
        quart = " / ".join(f"{q['mean']:.1f}/{q['terrains']}" for q in r["by_amplitude_quartile"])
        cells = [r["variant"], _pm(r["stochastic"]), _pm(r["deterministic"]), quart,
                 f"{f['fell']}{off_terrain_note(f)} / {f['timed_out']}"
                 + (f" / {f['diverged']} diverged" if f.get("diverged") else "")
                 + f"; {f['past']}, {f['short']}, {f['beside']}",
                 "n/a" if f.get("near_miss") is None else str(f["near_miss"])]
        cells += [_pm(r["other_engines"][e]) for e in others]
        cells += [f"{r['train_steps']['mean']:,.0f}", f"{r['train_wall_clock_s']['mean']:,.0f}"]
        L.append("| " + " | ".join(cells) + " |")
    g = table["gait"]
    L += ["", f"Open-loop gait on the same terrains: {g['successes']}/{n} "
          f"(by quartile {' / '.join(map(str, g['by_amplitude_quartile']))})."]
    if table["paper_seeds_beating_gait"] is not None:
        L.append(f"Seeds of the paper's recipe that beat the gait (sampled): {table['paper_seeds_beating_gait']} "
                 f"of {len(table['config']['seeds'])}.")
    for r in rows:
        if r.get("first_stages"):
            L.append(f"`{r['variant']}` continued, per seed, the first stage with the most validation successes "
                     f"(sampled, terrain seed {VALIDATION_TERRAIN_SEED}): " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} ("
                         + " vs ".join(f"{n} {k}" for n, k in zip(c["candidates"], c["validation_successes"])) + ")"
                         for c in r["first_stages"]) + ".")
    for r in rows:
        if r.get("second_stages"):
            L.append(f"`{r['variant']}` kept, per seed, the second stage whose fewest validation successes in "
                     f"any engine ({', '.join(table['config']['backends'])}) were the most: " + "; ".join(
                         f"seed {c['seed']}: {c['chosen']} (" + " vs ".join(
                             f"{n} {'/'.join(str(c['validation_successes'][e][k]) for e in c['validation_successes'])}"
                             for k, n in enumerate(c["candidates"])) + ")" for c in r["second_stages"]) + ".")
    L += ["", "Variants:", ""] + [f"- `{r['variant']}`: {r['description']}" for r in rows]
    return "\n".join(L) + "\n"


def ablation_figure(table: dict, out: Path) -> str:
    """``ablation.png``: successes per variant (mean, std, each seed) per evaluation, and the gait."""
    plt = pyplot()
    rows = table["rows"]
    series = [("stochastic", lambda r: r["stochastic"]), ("deterministic", lambda r: r["deterministic"])]
    series += [(f"{e} (stochastic)", lambda r, e=e: r["other_engines"][e]) for e in rows[0]["other_engines"]]
    fig, ax = plt.subplots(figsize=(max(5.0, 1.6 * len(rows) + 2), 3.8))
    w = 0.8 / len(series)
    for k, (label, get) in enumerate(series):
        x = np.arange(len(rows)) + (k - (len(series) - 1) / 2) * w
        ax.bar(x, [get(r)["mean"] for r in rows], w, yerr=[get(r)["std"] for r in rows], label=label, capsize=3)
        for xi, r in zip(x, rows):
            ax.plot([xi] * len(get(r)["per_seed"]), get(r)["per_seed"], "k.", ms=4)
    ax.axhline(table["gait"]["successes"], color="grey", ls="--", label="open-loop gait")
    names = [r["variant"] for r in rows]
    slanted = max(map(len, names)) * len(rows) > 60  # long names side by side would overlap
    ax.set_xticks(np.arange(len(rows)), names, rotation=15 if slanted else 0, ha="right" if slanted else "center",
                  fontsize=8 if slanted else None)
    ax.set_ylabel(f"successes / {table['terrains']} held-out terrains")
    ax.set_ylim(0, table["terrains"] * 1.05)
    ax.legend(fontsize=7)
    save_figure(fig, Path(out) / "ablation.png")
    return "ablation.png"


def _train_stages(out: Path, ac: AblationConfig, runner: JobRunner) -> tuple[dict[str, dict], dict]:
    """Train every run (first stages, then the second stages from their final checkpoints, or
    from the candidates ``choose_first_stages`` chose); their summaries by run name, and the
    choices of both stages."""
    summaries = {}

    def train(jobs, what):
        if jobs:
            todo = sum(not _done_mark(d).is_file() for d, _ in jobs)
            _say(f"training {todo} of {len(jobs)} runs ({what}; the rest finished) in {ac.train_engine}")
            summaries.update({Path(d).name: s for (d, _), s in zip(jobs, train_runs(jobs, runner))})

    firsts = first_stage_recipes(ac)
    train([(out / "runs" / run_name(x, s), ac.train_config(x, s)) for x in firsts for s in run_seeds(ac, x)],
          f"{len(firsts)} variants x their seeds")
    choices = choose_first_stages(out, ac, runner)
    start = {(x, c["seed"]): c["chosen"] for x, cs in choices.items() for c in cs}
    seconds = [x for x in ac.variants if RECIPES[x].start_from is not None]
    train([(out / "runs" / run_name(x, c), ac.train_config(x, c, init_from=str(checkpoint_path(
        out / "runs" / start.get((x, s), run_name(RECIPES[x].start_from, s))))))
           for x in seconds for s in ac.seeds for c in second_stage_seeds(RECIPES[x], s)],
          f"{len(seconds)} variants x {len(ac.seeds)} seeds (and their second-stage candidates), "
          "each from its first stage's final policy")
    return summaries, choices, choose_second_stages(out, ac, runner)


def ablation(out, ac: AblationConfig, address: str | None = None) -> Path:
    """Train, evaluate and tabulate (or finish doing so) in ``out``; returns ``ablation.md``'s path."""
    out = Path(out)
    address = address or os.environ.get("RAY_ADDRESS") or None
    with hold_run_dir(out, "ablation directory"), JobRunner(
            address=address, num_cpus=ac.jobs, in_process=ac.jobs == 1 and not address, what="runs") as runner:
        _check_sizes(out, ac)
        summaries, first_stages, second_stages = _train_stages(out, ac, runner)
        index = heldout_terrain_set(out / "terrains", ac.reproduce_config())
        terrains = load_terrain_set(index)[:ac.terrains]
        gait_path = out / "gait.json"
        if not gait_path.is_file():
            _say(f"open-loop gait on {ac.terrains} held-out terrains")
            cfg = goal_env_config(ac.reproduce_config(), ac.train_engine).replace(
                seed=HELDOUT_EVAL_SEED, **({} if runner.in_process else {"num_threads": 1}))
            [g] = runner.run([Unit("gait on the held-out terrains", gait_unit, (cfg, ac.terrains, runner.put(terrains)),
                                   **unit_resources(ac.train_engine))])
            atomic_write_bytes(gait_path, json.dumps(g.value).encode())
        gait = json.loads(gait_path.read_text())
        cells = eval_cells(ac, second_stages)
        _say(f"evaluating {len(cells)} cells on {ac.terrains} held-out terrains ({', '.join(ac.backends)})")
        records = _cells_or_raise(cells, runner, {"heldout": terrains}, done_dir=out / ".cells", root=out)
    table = ablation_table(ac, summaries, cells, records, gait, [t.amplitude for t in terrains], first_stages,
                           second_stages)
    atomic_write_bytes(out / "ablation.json", json.dumps(table, indent=1).encode())
    ablation_figure(table, out)
    path = out / "ablation.md"
    atomic_write_bytes(path, ablation_markdown(table).encode())
    _say(f"written: {path}")
    return path


def config_from_args(variants: str, seeds: str, steps: int | None, backends: str, terrains: int,
                     num_envs: int, episode_length: int, jobs: int | None) -> AblationConfig:
    """An AblationConfig from the command line's comma-separated lists."""
    try:
        seed_values = _csv(seeds, int)
    except ValueError:
        v.fail("ablation", "seeds", seeds, "must be comma-separated integers such as 0,1,2")
    return AblationConfig(variants=_csv(variants), seeds=seed_values, steps=steps, backends=_csv(backends),
                          terrains=terrains, num_envs=num_envs, episode_length=episode_length, jobs=jobs)

