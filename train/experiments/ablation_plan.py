"""What an ablation trains and reports: its config (recipes x seeds, sizes, engines), the
names of its runs and candidates, and the rules that pick a candidate."""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from skatesim import validation as v
from skatesim.backends.engines import BACKENDS
from skatesim.train.experiments.presets import ReproduceConfig, goal_env_config
from skatesim.train.experiments.recipes import (CANDIDATE_SEED_STRIDE, RECIPES, candidate_seeds, recipe_config,
                                               second_stage_seeds)

PAPER_GOAL_STEPS = ReproduceConfig().goal_steps  # the paper's skate-to-goal budget: a recipe's default
AMPLITUDE_EDGES = (0.0, 0.05, 0.1, 0.15, 0.2)  # quartiles of the held-out amplitude range (m)
SIZE_FIELDS = ("steps", "terrains", "num_envs", "episode_length")  # what a resumed ablation must keep
# where a recipe chooses among first stages: the held-out distribution, another terrain seed (the
# held-out set's is 10000) and another evaluation seed, so no choice has seen a held-out terrain
VALIDATION_TERRAIN_SEED = 20000
VALIDATION_EVAL_SEED = 20000


def csv_items(text: str, parse=str) -> tuple:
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


def best_candidate(names: list[str], successes: list[int]) -> str:
    """The first stage to continue: the most validation successes; a tie keeps the earlier
    candidate (the seed's own run first)."""
    return names[int(np.argmax(successes))]


def best_worst_engine(names: list[str], by_engine: dict[str, list[int]]) -> tuple[list[int], str]:
    """Each candidate's fewest validation successes over the engines of ``by_engine`` (engine ->
    successes per candidate), and the candidate whose fewest are the most (a tie keeps the earlier)."""
    fewest = [min(counts[k] for counts in by_engine.values()) for k in range(len(names))]
    return fewest, best_candidate(names, fewest)


def chosen_runs(ac: AblationConfig, second_stages: dict[str, list[dict]] | None = None) -> dict[tuple, str]:
    """The run of each (variant, seed) the table reports: the seed's own, or the second stage
    ``choose_second_stages`` kept."""
    kept = {(x, c["seed"]): c["chosen"] for x, cs in (second_stages or {}).items() for c in cs}
    return {(x, s): kept.get((x, s), run_name(x, s)) for x in ac.variants for s in ac.seeds}
