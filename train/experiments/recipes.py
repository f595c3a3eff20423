"""Named training recipes (issue 18): variants of the paper's recipe as configs, not code forks.

A recipe changes only the fields it names; everything else is the paper's recipe
(``TrainConfig``'s defaults, ``EnvConfig.for_task``). ``skatesim train --recipe NAME``
applies one; ``recipe_config`` builds its ``TrainConfig`` in Python. The paper's
recipe already normalises observations (rsl_rl's empirical normaliser, as Baselines'
VecNormalize did), so the normaliser's variant is its ablation (``no-obs-norm``).
The variants beyond the paper are env fields too (``EnvConfig``): ``curriculum`` opens the
per-episode amplitude range with the env steps, ``randomised`` draws each episode's mass
and servo gain scale (and a wider friction range), ``perceptive`` observes the terrain
heights around each skate (the paper's policy is blind), ``staged-bonus`` adds a reward for
reaching the goal, ``staged-anneal`` anneals the second stage's learning rate, ``staged-tight`` trains on a goal circle
half the one it is judged on, ``staged-averaged`` makes the final policy the mean of the
weights saved over the second stage's second half (``staged-long-averaged`` and
``staged-3m-averaged`` over 2 M and 3 M stages, ``staged-long-averaged-late`` over a 2 M
stage's last quarter), and ``robust`` combines what is
expected to help a blind policy. A recipe with ``start_from`` is a second stage: it continues
the final policy of that recipe's run of the same seed (``TrainConfig.init_from``), so its cost
is both stages' steps. With ``first_stage_candidates`` n > 1 it continues the best of n first
stages (seeds s, s + CANDIDATE_SEED_STRIDE, ...), judged on validation terrains that are not the
held-out ones (``staged-long-averaged-best-of-2``); its cost is all n first stages. With
``second_stage_candidates`` m > 1 it also trains m second stages from that first stage (training
seeds s, s + CANDIDATE_SEED_STRIDE, ...) and keeps the one whose worst engine on validation is best.
``wide-staged-long-averaged`` is ``staged-long-averaged``'s second stage on ``wide``'s networks,
continuing a ``wide`` run (``-best-of-2``: the better of two; ``-best-of-3`` and ``-best-of-4``: the best
of three and four; ``-best-of-4x2``: then the better of two second stages; ``-randomised-best-of-4``: its
second stage on randomised dynamics). ``wide-continued-long-averaged``,
``wide-staged-entropy-long-averaged`` and ``wide-continued-no-entropy-long-averaged`` are that second stage's 2 x 2
(neither change, the range alone, the entropy removal alone).
``skatesim ablation`` (``train/experiments/ablation.py``) compares them.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace

from skatesim.train.ppo.config import PPOConfig, TrainConfig


@dataclass(frozen=True)
class Recipe:
    """A named change to the paper's recipe: PPO fields, env fields and a step budget."""

    name: str
    description: str
    ppo: dict = field(default_factory=dict)  # PPOConfig fields that differ
    env: dict = field(default_factory=dict)  # EnvConfig fields that differ
    total_steps: int | None = None  # None: the command's --steps
    start_from: str | None = None  # the recipe whose final policy (same seed) this one continues
    average_from: float | None = None  # TrainConfig.average_from: the final policy averages the saved weights
    first_stage_candidates: int = 1  # start_from's runs per seed; the second stage continues the best on validation
    # second stages per seed, from the same chosen first stage (seeds s, s + CANDIDATE_SEED_STRIDE, ...); the final
    # policy is the one whose fewest validation successes in any evaluated engine is the most
    second_stage_candidates: int = 1


# candidate k of seed s trains start_from with seed s + k * CANDIDATE_SEED_STRIDE (k = 0 is the seed's own run)
CANDIDATE_SEED_STRIDE = 1000


def _strided(seed: int, n: int) -> tuple[int, ...]:
    return tuple(seed + k * CANDIDATE_SEED_STRIDE for k in range(n))


def candidate_seeds(recipe: Recipe, seed: int) -> tuple[int, ...]:
    """The seeds of the first-stage runs ``recipe`` chooses among for training seed ``seed``."""
    return _strided(seed, recipe.first_stage_candidates)


def second_stage_seeds(recipe: Recipe, seed: int) -> tuple[int, ...]:
    """The training seeds of ``recipe``'s second-stage runs for training seed ``seed``, all from the
    same chosen first stage (one, ``seed``, unless it has ``second_stage_candidates``)."""
    return _strided(seed, recipe.second_stage_candidates)


# env fields shared by the variants that use them: the held-out range, the curriculum, the randomisation
HELDOUT_RANGE = {"terrain_amplitude": 0.2, "terrain_amplitude_range": (0.0, 0.2)}  # the held-out terrains' range
CURRICULUM = {**HELDOUT_RANGE, "amplitude_curriculum_steps": 1_000_000}
RANDOMISED = {"mass_scale_range": (0.8, 1.2), "gain_scale_range": (0.8, 1.2), "friction_range": (0.4, 1.2)}
# the second stage of 'wide-staged-long-averaged' and its best-of-n: staged-long-averaged's on 'wide''s networks
WIDE_SECOND_STAGE = {"ppo": {"entropy_coef": 0.0, "hidden_dims": (256, 256)}, "env": HELDOUT_RANGE,
                     "total_steps": 2_000_000, "start_from": "wide", "average_from": 0.5}

RECIPES: dict[str, Recipe] = {r.name: r for r in (
    Recipe("paper", "the paper's recipe (Baselines PPO2 defaults, 2 x 64 tanh, observation normaliser)"),
    Recipe("no-obs-norm", "the paper's recipe without the observation normaliser (what the normaliser buys)",
           ppo={"obs_normalization": False}),
    Recipe("wide", "networks of 2 x 256 (actor and critic)", ppo={"hidden_dims": (256, 256)}),
    Recipe("long", "10 M env steps (5x the paper's skate-to-goal budget)", total_steps=10_000_000),
    Recipe("wide-long", "2 x 256 networks and 10 M env steps", ppo={"hidden_dims": (256, 256)},
           total_steps=10_000_000),
    Recipe("amplitude-range", "trained on the held-out amplitude range [0, 0.2] m per episode instead of 0.1 m",
           env=HELDOUT_RANGE),
    Recipe("curriculum", "amplitude curriculum: per-episode amplitude from [0, a], a opening linearly from 0 to "
           "0.2 m over the first 1 M env steps (half the paper's budget)", env=CURRICULUM),
    Recipe("randomised", "per episode: total mass scale and servo kp scale in [0.8, 1.2], friction mu in "
           "[0.4, 1.2] (the paper's [0.5, 1] widened), for robustness across engines", env=RANDOMISED),
    Recipe("perceptive", "perceptive (the paper's policy is blind): also observes the terrain height under "
           "each skate and 0.1 m around it (20 heights from the height field)", env={"height_scan_radius": 0.1}),
    Recipe("robust", "the best-blind-variant candidate: curriculum (over 5 M steps) + randomised + 2 x 256 "
           "networks + 10 M env steps", ppo={"hidden_dims": (256, 256)},
           env={**CURRICULUM, "amplitude_curriculum_steps": 5_000_000, **RANDOMISED}, total_steps=10_000_000),
    Recipe("staged", "the paper's recipe (2 M steps), then 1 M more from its final policy on the held-out amplitude "
           "range [0, 0.2] m per episode, without the entropy bonus (ppo2's default ent_coef 0), which lets the "
           "sampled policy sharpen toward the deterministic one", ppo={"entropy_coef": 0.0},
           env=HELDOUT_RANGE, total_steps=1_000_000,
           start_from="paper"),
    Recipe("staged-bonus", "'staged' with a success bonus: the reward of the step that reaches the goal gains 2 "
           "(about 40 % of the 5 m progress an episode can earn), since progress alone pays a near miss of the "
           "0.2 m circle almost as well as a hit", ppo={"entropy_coef": 0.0},
           env={**HELDOUT_RANGE, "success_bonus": 2.0},
           total_steps=1_000_000, start_from="paper"),
    Recipe("staged-long", "'staged' with a second stage twice as long: 2 M more steps from the paper's final policy "
           "(4 M in all) on the held-out amplitude range, without the entropy bonus; what a longer second stage buys",
           ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE,
           total_steps=2_000_000, start_from="paper"),
    Recipe("staged-entropy", "'staged' keeping the paper's entropy bonus (entropy_coef 0.01): the held-out amplitude "
           "range alone; beside 'continued' and 'staged' it separates the range from the entropy removal",
           env=HELDOUT_RANGE, total_steps=1_000_000,
           start_from="paper"),
    Recipe("staged-anneal", "'staged' with its second stage's learning rate annealed linearly from 3e-4 to 0 (what "
           "Baselines' MuJoCo defaults do): does the second stage settle, where the fixed rate kept it moving by up "
           "to 16 points between checkpoints", ppo={"entropy_coef": 0.0, "schedule": "linear"}, env=HELDOUT_RANGE,
           total_steps=1_000_000, start_from="paper"),
    Recipe("staged-tight", "'staged' whose second stage ends an episode only within 0.1 m of the goal (half the "
           "0.2 m circle it is judged on): its failures are lateral misses of 0.2-0.4 m that skate on past; does a "
           "tighter circle aim the policy at the goal's centre, and teach it to come back by keeping the episodes "
           "that pass it going", ppo={"entropy_coef": 0.0}, env={**HELDOUT_RANGE, "success_radius": 0.1},
           total_steps=1_000_000, start_from="paper"),
    Recipe("staged-tight-0.15", "'staged-tight' with a training circle of 0.15 m, between 'staged' (0.2 m: its "
           "failures skate on past the goal) and 'staged-tight' (0.1 m: most of its failures stall short of it)",
           ppo={"entropy_coef": 0.0}, env={**HELDOUT_RANGE, "success_radius": 0.15},
           total_steps=1_000_000, start_from="paper"),
    Recipe("staged-slippery", "'staged' whose second stage draws each episode's friction from [0.3, 1.0] instead of "
           "the held-out [0.5, 1.0]: half the terrains that fail repeatedly have mu < 0.61, so the policy trains "
           "where grip is scarcer than it is ever judged on (0.3 chosen, not tuned)", ppo={"entropy_coef": 0.0},
           env={**HELDOUT_RANGE, "friction_range": (0.3, 1.0)}, total_steps=1_000_000, start_from="paper"),
    Recipe("staged-big-batch", "'staged' whose second stage collects 8192 env steps per update instead of 2048 (4 "
           "mini-batches of 2048, not 512): its checkpoints moved by up to 16 points from one to the next even under "
           "an annealed rate, so does a less noisy gradient, from fewer updates, settle at a better point",
           ppo={"entropy_coef": 0.0, "steps_per_update": 8192}, env=HELDOUT_RANGE, total_steps=1_000_000,
           start_from="paper"),
    Recipe("staged-averaged", "'staged' whose final policy is the mean of the weights its second stage saved over "
           "its second half (every 25 updates, 11 checkpoints; train/ppo/averaging.py): its held-out count moves by up "
           "to 16 points from one checkpoint to the next, so take the centre of where the updates wander, not "
           "where the last one stopped", ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE, total_steps=1_000_000,
           start_from="paper", average_from=0.5),
    Recipe("staged-long-averaged", "'staged-long' (a 2 M second stage) whose final policy is the mean of the weights "
           "saved over its second half (every 25 updates, 21 checkpoints): 'staged-long''s end points fell to 85.0 while "
           "its best checkpoints reached the 90s, so does the longer stage pay once its wandering is averaged out",
           ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE, total_steps=2_000_000, start_from="paper", average_from=0.5),
    Recipe("staged-long-averaged-late", "'staged-long-averaged' averaged over its last quarter instead (1.5-2 M: 11 "
           "checkpoints), the window the validation terrains (seed 20000) chose on set 3's runs (95.3 against the "
           "half's 93.3); fixed before any run of it was trained, to judge that choice on first stages it was not "
           "made on", ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE, total_steps=2_000_000, start_from="paper",
           average_from=0.75),
    Recipe("staged-3m-averaged", "'staged-long-averaged' with a 3 M second stage (5 M in all, the issue's lower "
           "budget), averaged over its second half (1.5-3 M: 30 checkpoints): on set 3 the 2 M stage averaged beat the 1 M "
           "one by 2 points and its own end point by 4, so does a still longer stage keep paying",
           ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE, total_steps=3_000_000, start_from="paper", average_from=0.5),
    Recipe("staged-long-averaged-best-of-2", "'staged-long-averaged' continuing the better of two of the paper's "
           "first stages (seeds s and s + 1000), the one with more successes on 100 validation terrains (seed "
           "20000, never the held-out ones): one first stage in three ends weak, and set 4's (31 held-out) stayed weak "
           "through 'staged-long-averaged' (43), so pay a second first stage (2 M steps) to skip such a one",
           ppo={"entropy_coef": 0.0}, env=HELDOUT_RANGE, total_steps=2_000_000, start_from="paper", average_from=0.5,
           first_stage_candidates=2),
    Recipe("wide-staged-long-averaged", "'staged-long-averaged' with 2 x 256 networks in both stages: its 2 M "
           "second stage (held-out amplitude range, no entropy bonus, the mean of the weights saved over its second "
           "half) continues a 'wide' first stage instead of a 'paper' one: does the wider network, the issue's "
           "variant, make the better start (fixed while the 'wide' runs were training, before any was evaluated)",
           **WIDE_SECOND_STAGE),
    Recipe("wide-staged-long-averaged-best-of-2", "'wide-staged-long-averaged' continuing the better of two 'wide' "
           "first stages (seeds s and s + 1000) on the 100 validation terrains (seed 20000, never the held-out "
           "ones): one 'wide' first stage in three ended weak (63 held-out, against 92 and 96) and its second stage "
           "stayed the weakest (86), as 'paper''s did before 'staged-long-averaged-best-of-2'",
           **WIDE_SECOND_STAGE, first_stage_candidates=2),
    Recipe("wide-staged-long-averaged-best-of-3", "'wide-staged-long-averaged' continuing the best of three 'wide' "
           "first stages (seeds s, s + 1000 and s + 2000) on the 100 validation terrains: with two candidates the "
           "second stage still kept the order of its starts (90 held-out from a first stage of 81 on validation, "
           "against 97 from 97), and two 'wide' first stages in six scored under 60, so does a third candidate "
           "lift the weakest seed (fixed while the s + 2000 runs were training, before any was evaluated)",
           **WIDE_SECOND_STAGE, first_stage_candidates=3),
    Recipe("wide-staged-long-averaged-best-of-4", "'wide-staged-long-averaged' continuing the best of four 'wide' "
           "first stages (seeds s to s + 3000) on the 100 validation terrains: with three the weakest seed's start "
           "was still one of 92 on validation (94 held-out after its second stage, 91 in PyBullet), and two 'wide' "
           "first stages in nine scored over 92, so does a fourth candidate lift it (fixed while the s + 3000 runs "
           "were training, before any was evaluated)",
           **WIDE_SECOND_STAGE, first_stage_candidates=4),
    Recipe("wide-staged-long-averaged-best-of-4x2", "'wide-staged-long-averaged-best-of-4' with two second stages "
           "per seed from the chosen first stage (training seeds s and s + 1000), keeping the one whose fewest "
           "validation successes in any engine of the ablation is the most (a tie keeps seed s): best-of-4's weak "
           "seed met the bar in MuJoCo (97) and missed it in PyBullet (94) from a first stage no candidate beat, so "
           "does choosing the second stage on every engine lift it (fixed while the new second stages were training, "
           "before any was evaluated)",
           **WIDE_SECOND_STAGE, first_stage_candidates=4, second_stage_candidates=2),
    Recipe("wide-staged-long-averaged-randomised-best-of-4", "'wide-staged-long-averaged-best-of-4' whose second "
           "stage also draws each episode's mass and servo gain scales from [0.8, 1.2] and friction from [0.4, 1.2] "
           "('randomised''s ranges): best-of-4's weak seed misses the bar in PyBullet only (94.2 % on 400 fresh "
           "terrains, 97.0 % in MuJoCo), by near misses that skate past the goal, so does a second stage trained "
           "on varied dynamics finish its approach in engines it never trained in (fixed before any run of it was "
           "trained)", **{**WIDE_SECOND_STAGE, "env": {**HELDOUT_RANGE, **RANDOMISED}}, first_stage_candidates=4),
    # from a strong 'wide' start the 2 M second stage lost on another machine (99 -> 87 held-out): the 2 x 2 of its
    # two changes, each run with the same start, training seed and averaging as the second stage, says which loses
    # (docs/results-2026-12-14/ablation-wide-second-stage-2x2/: neither alone; the training seed moves a corner as far)
    Recipe("wide-continued-long-averaged", "the control for 'wide-staged-long-averaged''s second stage: 2 M more "
           "steps of the 'wide' recipe, unchanged (0.1 m amplitude, entropy bonus 0.01), averaged over the second "
           "half: does any more training lose a strong first stage's successes, or do the stage's changes",
           **{**WIDE_SECOND_STAGE, "ppo": {"hidden_dims": (256, 256)}, "env": {}}),
    Recipe("wide-staged-entropy-long-averaged", "'wide-staged-long-averaged''s second stage keeping the entropy "
           "bonus (0.01): the held-out amplitude range alone, beside 'wide-continued-long-averaged' (neither "
           "change) and 'wide-continued-no-entropy-long-averaged' (the entropy removal alone)",
           **{**WIDE_SECOND_STAGE, "ppo": {"hidden_dims": (256, 256)}}),
    Recipe("wide-continued-no-entropy-long-averaged", "'wide-staged-long-averaged''s second stage on the paper's "
           "0.1 m amplitude: the entropy removal alone, the fourth corner of the second stage's 2 x 2",
           **{**WIDE_SECOND_STAGE, "env": {}}),
    Recipe("continued-no-entropy", "the paper's recipe, then 1 M more steps without the entropy bonus, on the paper's "
           "0.1 m amplitude: the entropy removal alone, the fourth corner beside 'continued' (neither change), "
           "'staged-entropy' (the range alone) and 'staged' (both)", ppo={"entropy_coef": 0.0},
           total_steps=1_000_000, start_from="paper"),
    Recipe("continued", "the control for 'staged': the paper's recipe, then 1 M more steps of it, unchanged, from its "
           "final policy (as many steps as 'staged', nothing else changed)", total_steps=1_000_000, start_from="paper"),
)}
for _r in RECIPES.values():  # a second stage continues a first stage: one that starts from scratch
    if _r.start_from is not None and RECIPES[_r.start_from].start_from is not None:
        raise ValueError(f"recipe '{_r.name}' continues '{_r.start_from}', itself a second stage")
    for _f in ("first_stage_candidates", "second_stage_candidates"):
        if getattr(_r, _f) < 1 or (getattr(_r, _f) > 1 and _r.start_from is None):
            raise ValueError(f"recipe '{_r.name}': {_f} {getattr(_r, _f)} needs a start_from and at least one "
                             "candidate")


def apply_recipe(cfg: TrainConfig, name: str, steps_given: bool = False) -> TrainConfig:
    """``cfg`` with recipe ``name``'s changes; its step budget unless ``steps_given``."""
    if name not in RECIPES:
        raise ValueError(f"unknown recipe '{name}'; choose one of {', '.join(RECIPES)}")
    r = RECIPES[name]
    ppo = PPOConfig(**{**cfg.ppo.__dict__, **r.ppo})
    env = cfg.env.replace(**r.env)
    steps = cfg.total_steps if steps_given or r.total_steps is None else r.total_steps
    average_from = cfg.average_from if r.average_from is None else r.average_from
    return replace(cfg, ppo=ppo, env=env, total_steps=steps, average_from=average_from)


def recipe_config(name: str, task: str = "skate-to-goal", system: str = "fs-cs", backend: str = "mujoco",
                  seed: int = 0, total_steps: int = 2_000_000, steps_given: bool = False,
                  **env_overrides) -> TrainConfig:
    """The TrainConfig of recipe ``name`` for a task (default: the paper's skate-to-goal on fs-cs);
    ``total_steps`` replaces the recipe's own budget only if ``steps_given``."""
    from skatesim.envs.config import EnvConfig

    env = EnvConfig.for_task(task, system=system, backend=backend, seed=seed, **env_overrides)
    return apply_recipe(TrainConfig(env=env, total_steps=total_steps, seed=seed, save_interval=25), name,
                        steps_given=steps_given)
