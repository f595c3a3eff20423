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
import sys
from dataclasses import asdict
from pathlib import Path

from skatesim import validation as v
from skatesim.terrain import load_terrain_set
from skatesim.train.jobs.units import JobRunner, Unit, unit_resources
from skatesim.train.experiments.recipes import RECIPES, second_stage_seeds
from skatesim.train.experiments.heldout import cells_or_raise, gait_unit, goal_terrain_set, heldout_terrain_set
from skatesim.train.experiments.presets import HELDOUT_EVAL_SEED, goal_env_config
from skatesim.train.runs.checkpoints import checkpoint_path
from skatesim.train.runs.rundir import atomic_write_bytes, hold_run_dir
from skatesim.train.jobs.training import _done_mark, train_runs
from skatesim.train.evaluation.sweep import Cell
from skatesim.train.experiments.ablation_plan import (SIZE_FIELDS, VALIDATION_EVAL_SEED, VALIDATION_TERRAIN_SEED,
                                                     AblationConfig, best_candidate, best_worst_engine, candidate_runs,
                                                     chosen_runs, csv_items, first_stage_recipes, run_name, run_seeds,
                                                     second_stage_runs)
from skatesim.train.experiments.ablation_table import ablation_figure, ablation_markdown, ablation_table


def _say(msg: str) -> None:
    print(f"[ablation] {msg}", file=sys.stderr, flush=True)


def validation_cells(ac: AblationConfig, names, engines: tuple[str, ...] | None = None) -> list[Cell]:
    """The evaluations a recipe chooses its runs ``names`` by: each final policy, sampled, on the
    validation terrains, in each of ``engines`` (default: the training engine)."""
    return [Cell("validation", n, ac.train_engine, f"runs/{n}", e, episodes=ac.terrains,
                 seed=VALIDATION_EVAL_SEED, stochastic=True, terrains="validation")
            for n in dict.fromkeys(names) for e in engines or (ac.train_engine,)]


def _validate(out: Path, ac: AblationConfig, runner: JobRunner, cells: list[Cell], what: str) -> dict:
    """Validation successes of ``cells`` by (run, engine), on the validation set (made once)."""
    index = goal_terrain_set(out / "validation_terrains", ac.terrains, VALIDATION_TERRAIN_SEED)
    terrains = load_terrain_set(index)[:ac.terrains]
    _say(f"evaluating {len(cells)} cells of {what} on {ac.terrains} validation terrains to choose among them")
    return {(c.policy, c.engine): r.metrics["successes"] for c, r in zip(cells, cells_or_raise(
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
    with hold_run_dir(out, "ablation directory"), JobRunner.for_jobs(ac.jobs, address, what="runs") as runner:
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
        records = cells_or_raise(cells, runner, {"heldout": terrains}, done_dir=out / ".cells", root=out)
    table = ablation_table(ac, summaries, cells, records, gait, [t.amplitude for t in terrains], first_stages,
                           second_stages)
    atomic_write_bytes(out / "ablation.json", json.dumps(table.to_dict(), indent=1).encode())
    ablation_figure(table, out)
    path = out / "ablation.md"
    atomic_write_bytes(path, ablation_markdown(table).encode())
    _say(f"written: {path}")
    return path


def config_from_args(variants: str, seeds: str, steps: int | None, backends: str, terrains: int,
                     num_envs: int, episode_length: int, jobs: int | None) -> AblationConfig:
    """An AblationConfig from the command line's comma-separated lists."""
    try:
        seed_values = csv_items(seeds, int)
    except ValueError:
        v.fail("ablation", "seeds", seeds, "must be comma-separated integers such as 0,1,2")
    return AblationConfig(variants=csv_items(variants), seeds=seed_values, steps=steps, backends=csv_items(backends),
                          terrains=terrains, num_envs=num_envs, episode_length=episode_length, jobs=jobs)

