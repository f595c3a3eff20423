"""What ``skatesim train`` starts: a new run's ``TrainConfig`` from a base (the paper's recipe
or a run's config.yaml), a recipe, the command's settings and ``--set`` assignments; or a
resumed run, which may change only its length and its worker count.

Settings are named as the command's options are (``num_envs`` is ``--num-envs``), so the
errors can name the option to change.
"""
from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path
from typing import Mapping

from skatesim.backends.engines import ENGINES
from skatesim.envs.config import EnvConfig
from skatesim.train.experiments.recipes import RECIPES, apply_recipe, candidate_seeds, second_stage_seeds
from skatesim.train.ppo.config import TrainConfig, apply_overrides
from skatesim.train.ppo.config_io import read_config, write_config

# settings that set a field of the run's TrainConfig: name -> (section, field); "" is the top level
TRAIN_FIELDS = {"task": ("env", "task"), "system": ("env", "system"), "backend": ("env", "backend"),
                "num_envs": ("env", "num_envs"), "ik": ("env", "ik_mode"), "workers": ("env", "num_workers"),
                "terrain_amplitude": ("env", "terrain_amplitude"), "steps": ("", "total_steps"),
                "seed": ("", "seed"), "init_from": ("", "init_from"), "save_interval": ("", "save_interval"),
                "device": ("env", "device"), "steps_per_env": ("ppo", "steps_per_update")}
# what a resumed run may change: its length, and how many processes step it (same results)
RESUMABLE = frozenset({"steps", "workers"})


@dataclass(frozen=True)
class TrainRequest:
    """What ``skatesim train`` was asked for: every setting's value (defaults included) and
    which were given explicitly, with the run directory and the rest of the command line."""
    settings: Mapping[str, object]  # TRAIN_FIELDS name -> value
    given: frozenset[str]  # the settings (and config, set, recipe) written on the command line
    out: str
    config: str | None = None  # a run's config.yaml to start from
    recipe: str | None = None
    overrides: tuple[str, ...] = ()  # SECTION.FIELD=VALUE assignments, applied last
    resume: bool = False


@dataclass(frozen=True)
class Launch:
    """The run to train: ``cfg`` None resumes the run in ``out`` as its config.yaml says;
    ``notes`` are lines for the user (how many steps will run, what a resume changes)."""
    cfg: TrainConfig | None
    resume: bool
    notes: tuple[str, ...] = ()


def option(name: str) -> str:
    """The option of setting ``name``: ``num_envs`` -> ``--num-envs``."""
    return "--" + name.replace("_", "-")


def with_settings(cfg: TrainConfig, settings: Mapping[str, object], overrides=()) -> TrainConfig:
    """``cfg`` with the given settings applied (then the ``SECTION.FIELD=VALUE`` overrides)."""
    env, top = {}, {}
    for name in settings.keys() - {"steps_per_env"}:
        section, field = TRAIN_FIELDS[name]
        (env if section == "env" else top)[field] = settings[name]
    if "seed" in top:  # the run's seed seeds its envs too (the runner does the same)
        env["seed"] = top["seed"]
    if "task" in env and env["task"] != cfg.env.task:  # the task's own defaults (terrain, friction)
        base = {k: v for k, v in cfg.env.to_dict().items() if k not in ("task", "friction_range", "terrain_amplitude")}
        cfg = replace(cfg, env=EnvConfig.for_task(env.pop("task"), **base))
    try:
        cfg = replace(cfg, env=cfg.env.replace(**env), **top)
        if settings.get("steps_per_env") is not None:
            # thousands of GPU envs: keep each env's rollout long instead of the paper's
            # 2048-step batch split over the envs (1 step each at 2048+ envs)
            cfg = replace(cfg, ppo=replace(cfg.ppo, steps_per_update=settings["steps_per_env"] * cfg.env.num_envs))
    except TypeError as e:
        raise ValueError(str(e)) from None
    return apply_overrides(cfg, list(overrides))


def steps_note(cfg: TrainConfig) -> str | None:
    """What runs when ``total_steps`` is not a whole number of iterations (None when it is)."""
    run = cfg.iterations * cfg.steps_per_iteration
    if run == cfg.total_steps:
        return None
    per = f"{cfg.env.num_envs} envs x {cfg.steps_per_env} steps"
    return (f"note: --steps {cfg.total_steps:,} is not a whole number of iterations of "
            f"{cfg.steps_per_iteration:,} env steps ({per}); {run:,} steps will run "
            f"({cfg.iterations} iteration{'s' if cfg.iterations > 1 else ''})")


def prepare_training(req: TrainRequest) -> Launch:
    """The run ``req`` asks for; a resume that extends a run writes its new length to its
    config.yaml. Raises ValueError naming the option that cannot be honoured."""
    return _resumed(req) if req.resume else _new_run(req)


def _resumed(req: TrainRequest) -> Launch:
    changed = req.given & TRAIN_FIELDS.keys()
    refused = sorted((changed - RESUMABLE) | ({"config"} if req.config else set())
                     | ({"set"} if req.overrides else set()) | ({"recipe"} if req.recipe else set()))
    if refused:
        raise ValueError(f"--resume continues the run in --out as its config.yaml says; "
                         f"{', '.join(option(d) for d in refused)} cannot change it (only --steps and "
                         f"--workers can; start a new run with --config {req.out}/config.yaml instead)")
    if not changed:
        return Launch(None, resume=True)
    saved_path = Path(req.out) / "config.yaml"
    saved = read_config(saved_path)
    cfg = with_settings(saved, {n: req.settings[n] for n in changed})
    if cfg.total_steps < saved.total_steps:
        raise ValueError(f"--steps {cfg.total_steps:,} is below the run's {saved.total_steps:,}: "
                         "a resumed run can only be extended")
    note = steps_note(cfg)
    write_config(cfg, saved_path)  # the run's config says how long it now is
    resuming = f"resuming {req.out} with " + ", ".join(f"{option(d)} {req.settings[d]}" for d in sorted(changed))
    return Launch(None, resume=True, notes=(*([note] if note else []), resuming))


def _new_run(req: TrainRequest) -> Launch:
    names = set(req.given & TRAIN_FIELDS.keys())
    if req.config:  # repeat a run as its config.yaml says, with the settings given on top
        base = read_config(req.config)
    else:  # the paper's recipe with every setting's value, defaults included
        base = TrainConfig(env=EnvConfig.for_task(req.settings["task"]))
        names |= TRAIN_FIELDS.keys() - {"task", "terrain_amplitude"}
        if req.settings["terrain_amplitude"] is not None:
            names.add("terrain_amplitude")
        if req.recipe and "steps" not in req.given:
            names.discard("steps")  # the recipe's own budget
    if req.recipe:  # before the settings and overrides, which apply on top of it
        base = apply_recipe(base, req.recipe, steps_given=False)
    cfg = with_settings(base, {n: req.settings[n] for n in names}, req.overrides)
    if req.recipe and cfg.init_from is None:
        missing = missing_first_stage(req.recipe, cfg.seed)
        if missing:
            raise ValueError(missing)
    if cfg.env.device is not None and "device" not in cfg.env.engine.option_names:
        with_device = [name for name, e in ENGINES.items() if "device" in e.option_names]
        raise ValueError(f"--device {cfg.env.device} is for --backend {' or '.join(with_device)} "
                         f"(got --backend {cfg.env.backend})")
    note = steps_note(cfg)
    return Launch(cfg, resume=False, notes=(note,) if note else ())


def missing_first_stage(recipe: str, seed: int) -> str | None:
    """Why recipe ``recipe`` cannot train without ``--init-from`` (it is a second stage), how its
    first stage is picked; None for a recipe that starts from scratch."""
    r = RECIPES[recipe]
    if r.start_from is None:
        return None
    pick = (f"; it continues the best of {r.first_stage_candidates} such runs (seeds "
            f"{', '.join(map(str, candidate_seeds(r, seed)))}) on validation terrains, which "
            "'skatesim ablation' chooses for you" if r.first_stage_candidates > 1 else "")
    pick += (f"; the ablation also trains {r.second_stage_candidates} second stages from it (seeds "
             f"{', '.join(map(str, second_stage_seeds(r, seed)))}) and keeps the one whose worst "
             "engine on validation is best" if r.second_stage_candidates > 1 else "")
    return (f"recipe '{recipe}' continues a finished run of recipe '{r.start_from}': "
            f"pass --init-from RUN_DIR (e.g. one trained with --recipe {r.start_from} and the same "
            f"--seed){pick}")
