"""Named training recipes (issue 18): variants of the paper's recipe as configs, not code forks.

A recipe changes only the fields it names; everything else is the paper's recipe
(``TrainConfig``'s defaults, ``EnvConfig.for_task``). ``skatesim train --recipe NAME``
applies one; ``recipe_config`` builds its ``TrainConfig`` in Python. The paper's
recipe already normalises observations (rsl_rl's empirical normaliser, as Baselines'
VecNormalize did), so the normaliser's variant is its ablation (``no-obs-norm``).
Variants that need new code (a terrain curriculum over amplitude, randomised mass and
gains per episode, a perceptive observation) are not here yet.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from skatesim.train.config import PPOConfig, TrainConfig


@dataclass(frozen=True)
class Recipe:
    """A named change to the paper's recipe: PPO fields, env fields and a step budget."""

    name: str
    description: str
    ppo: dict = field(default_factory=dict)  # PPOConfig fields that differ
    env: dict = field(default_factory=dict)  # EnvConfig fields that differ
    total_steps: int | None = None  # None: the command's --steps


RECIPES: dict[str, Recipe] = {r.name: r for r in (
    Recipe("paper", "the paper's recipe (Baselines PPO2 defaults, 2 x 64 tanh, observation normaliser)"),
    Recipe("no-obs-norm", "the paper's recipe without the observation normaliser (what the normaliser buys)",
           ppo={"obs_normalization": False}),
    Recipe("wide", "networks of 2 x 256 (actor and critic)", ppo={"hidden_dims": (256, 256)}),
    Recipe("long", "10 M env steps (5x the paper's skate-to-goal budget)", total_steps=10_000_000),
    Recipe("wide-long", "2 x 256 networks and 10 M env steps", ppo={"hidden_dims": (256, 256)},
           total_steps=10_000_000),
    Recipe("amplitude-range", "trained on the held-out amplitude range [0, 0.2] m per episode instead of 0.1 m",
           env={"terrain_amplitude": 0.2, "terrain_amplitude_range": (0.0, 0.2)}),
)}


def apply_recipe(cfg: TrainConfig, name: str, steps_given: bool = False) -> TrainConfig:
    """``cfg`` with recipe ``name``'s changes; its step budget unless ``steps_given``."""
    if name not in RECIPES:
        raise ValueError(f"unknown recipe '{name}'; choose one of {', '.join(RECIPES)}")
    r = RECIPES[name]
    ppo = PPOConfig(**{**cfg.ppo.__dict__, **r.ppo})
    env = cfg.env.replace(**r.env)
    steps = cfg.total_steps if steps_given or r.total_steps is None else r.total_steps
    return replace(cfg, ppo=ppo, env=env, total_steps=steps)


def recipe_config(name: str, task: str = "skate-to-goal", system: str = "fs-cs", backend: str = "mujoco",
                  seed: int = 0, total_steps: int = 2_000_000, **env_overrides) -> TrainConfig:
    """The TrainConfig of recipe ``name`` for a task (default: the paper's skate-to-goal on fs-cs)."""
    from skatesim.envs.config import EnvConfig

    env = EnvConfig.for_task(task, system=system, backend=backend, seed=seed, **env_overrides)
    return apply_recipe(TrainConfig(env=env, total_steps=total_steps, seed=seed, save_interval=25), name)
