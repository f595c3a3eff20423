"""Training recipes as data: a recipe is a YAML file of typed partial config, checked when it is loaded.

A recipe changes only the fields it names; everything else is the paper's recipe
(``TrainConfig``'s defaults, ``EnvConfig.for_task``). The package ships a few under plain
names (``skatesim/recipes/NAME.yaml``: ``paper``, the recommended ``reliable`` and the ones the
documentation discusses); every other ablation row keeps its file next to its results
(``docs/results-2026-12-14/<folder>/NAME.yaml``). ``skatesim train --recipe NAME|FILE.yaml``
applies one; ``recipe_config`` builds its ``TrainConfig`` in Python. A file holds

    description: what it changes, one paragraph
    aliases: [other-name]          # shipped recipes only: older names that keep working
    ppo: {entropy_coef: 0.0}       # PPOConfig fields that differ
    env: {success_radius: 0.1}     # EnvConfig fields that differ
    total_steps: 2000000           # this stage's env steps (absent: the command's --steps)
    average_from: 0.5              # TrainConfig.average_from
    start_from: paper              # a second stage: continues that shipped recipe's run of the same seed
    first_stage_candidates: 4      # ... the best of 4 such runs on validation terrains
    second_stage_candidates: 2     # ... and keeps the better of 2 second stages from it

A second stage's cost is both stages' steps (every candidate's). ``skatesim ablation``
(``train/experiments/ablation.py``) trains and compares them by name.
"""
from __future__ import annotations

import re
import types
import typing
from collections.abc import Iterator, MutableMapping
from dataclasses import dataclass, field, fields, replace
from importlib import resources
from pathlib import Path

import yaml

from skatesim import validation as v
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig

SUFFIXES = (".yaml", ".yml")
KEYS = ("description", "aliases", "ppo", "env", "total_steps", "average_from", "start_from",
        "first_stage_candidates", "second_stage_candidates")
MAX_CANDIDATES = 64  # each candidate is a full training run
MAX_STEPS = 10**12

# candidate k of seed s trains start_from with seed s + k * CANDIDATE_SEED_STRIDE (k = 0 is the seed's own run)
CANDIDATE_SEED_STRIDE = 1000


class _Loader(yaml.SafeLoader):
    """YAML as a user writes numbers: ``3e-4`` is a float (PyYAML's YAML 1.1 reads it as text)."""


_Loader.add_implicit_resolver("tag:yaml.org,2002:float", re.compile(r"^[-+]?(\d[\d_]*\.?\d*|\.\d+)[eE][-+]?\d+$"),
                              list("-+0123456789."))


def _typed(where: str, key: str, value, hint):
    """``value`` as a value of field type ``hint`` (int, float, bool, str, tuples, optionals), or a
    one-line error naming ``key``."""
    args = typing.get_args(hint)
    if typing.get_origin(hint) in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        [hint] = [a for a in args if a is not type(None)]
        args = typing.get_args(hint)
    if typing.get_origin(hint) is typing.Literal:
        return v.choice(where, key, value, args)
    if typing.get_origin(hint) is tuple:
        n = None if args[-1] is Ellipsis else len(args)
        if not isinstance(value, (list, tuple)) or (n is not None and len(value) != n) or not value:
            v.fail(where, key, value, f"must be a list of {n or 'one or more'} numbers, e.g. {[1, 2][:n or 2]}")
        return tuple(_typed(where, key, x, args[0]) for x in value)
    if hint is bool:
        if not isinstance(value, bool):
            v.fail(where, key, value, "must be true or false")
        return value
    if hint is int:
        return v.integer(where, key, value)
    if hint is float:
        return v.number(where, key, value)
    if hint is str:
        if not isinstance(value, str):
            v.fail(where, key, value, "must be text")
        return value
    v.fail(where, key, value, f"is a field a recipe cannot set (of type {hint})")


def _fields(where: str, section: str, given, owner) -> dict:
    """A recipe's ``ppo`` or ``env`` section, each key a field of ``owner`` with a value of its type."""
    if not isinstance(given, dict):
        v.fail(where, section, given, f"must be a mapping of {owner.__name__} fields")
    hints = typing.get_type_hints(owner)
    known = [f.name for f in fields(owner)]
    out = {}
    for key, value in given.items():
        if key not in known:
            v.fail(where, f"{section}.{key}", value, f"is not a field of {owner.__name__} (fields: {', '.join(known)})")
        out[key] = _typed(where, f"{section}.{key}", value, hints[key])
    return out


@dataclass(frozen=True)
class Recipe:
    """A named change to the paper's recipe: PPO fields, env fields, a step budget and, for a
    second stage, the recipe it continues; every field is checked when the recipe is made."""

    name: str
    description: str
    ppo: dict = field(default_factory=dict)  # PPOConfig fields that differ
    env: dict = field(default_factory=dict)  # EnvConfig fields that differ
    total_steps: int | None = None  # None: the command's --steps
    start_from: str | None = None  # the shipped recipe whose final policy (same seed) this one continues
    average_from: float | None = None  # TrainConfig.average_from: the final policy averages the saved weights
    first_stage_candidates: int = 1  # start_from's runs per seed; the second stage continues the best on validation
    # second stages per seed, from the same chosen first stage (seeds s, s + CANDIDATE_SEED_STRIDE, ...); the final
    # policy is the one whose fewest validation successes in any evaluated engine is the most
    second_stage_candidates: int = 1
    aliases: tuple[str, ...] = ()
    source: Path | None = None  # the YAML file it was read from

    def __post_init__(self):
        where = f"recipe {self.source or self.name!s}"
        keep = lambda name, value: object.__setattr__(self, name, value)  # noqa: E731 (frozen)
        for key in ("name", "description"):
            if not isinstance(getattr(self, key), str) or not getattr(self, key).strip():
                v.fail(where, key, getattr(self, key), "must be non-empty text")
        keep("ppo", _fields(where, "ppo", self.ppo, PPOConfig))
        keep("env", _fields(where, "env", self.env, EnvConfig))
        try:  # the dataclasses' own range checks, on the paper's goal set-up
            PPOConfig(**self.ppo)
            EnvConfig.for_task("skate-to-goal", system="fs-cs", **self.env)
        except ValueError as e:
            raise ValueError(f"{where}: {e}") from None
        if self.total_steps is not None:
            keep("total_steps", v.integer(where, "total_steps", self.total_steps, minimum=1, maximum=MAX_STEPS))
        if self.average_from is not None:
            keep("average_from", v.number(where, "average_from", self.average_from, minimum=0.0))
            if not self.average_from < 1.0:
                v.fail(where, "average_from", self.average_from, "must lie in [0, 1) (the fraction of the run "
                       "after which saved weights are averaged)")
        if self.start_from is not None and (not isinstance(self.start_from, str) or not self.start_from):
            v.fail(where, "start_from", self.start_from, "must name a shipped recipe")
        for key in ("first_stage_candidates", "second_stage_candidates"):
            n = v.integer(where, key, getattr(self, key), minimum=1, maximum=MAX_CANDIDATES)
            if n > 1 and self.start_from is None:
                v.fail(where, key, n, "needs a start_from (candidates are first or second stages)")
            keep(key, n)
        if not isinstance(self.aliases, (list, tuple)) or not all(isinstance(a, str) and a for a in self.aliases):
            v.fail(where, "aliases", self.aliases, "must be a list of names")
        keep("aliases", tuple(self.aliases))


def read_recipe(path: str | Path) -> Recipe:
    """The recipe in YAML file ``path``, its name the file's stem; a one-line error naming the
    file and the key for an unreadable file, an unknown key, a wrong type or a value out of range."""
    path = Path(path)
    try:
        data = yaml.load(path.read_text(), Loader=_Loader)
    except OSError as e:
        raise ValueError(f"recipe {path}: cannot read it ({e.strerror or e})") from None
    except yaml.YAMLError as e:
        raise ValueError(f"recipe {path}: not YAML ({' '.join(str(e).split())})") from None
    if not isinstance(data, dict):
        raise ValueError(f"recipe {path}: must be a mapping of {', '.join(KEYS)}")
    for key in data:
        if key not in KEYS:
            v.fail(f"recipe {path}", str(key), data[key], f"is not a recipe key (keys: {', '.join(KEYS)})")
    return Recipe(name=path.stem, source=path, **{"description": "", **data})


def is_recipe_file(spec) -> bool:
    """True for a ``--recipe`` argument that names a YAML file rather than a shipped recipe."""
    return isinstance(spec, Path) or str(spec).endswith(SUFFIXES)


def _check_stage(r: Recipe, book: dict[str, Recipe]) -> None:
    """A second stage continues a recipe of ``book`` that starts from scratch."""
    if r.start_from is None:
        return
    where = f"recipe {r.source or r.name}"
    first = book.get(r.start_from)
    if first is None:
        v.fail(where, "start_from", r.start_from,
               f"must name a shipped recipe ({', '.join(sorted({x.name for x in book.values()}))})")
    if first.start_from is not None:
        v.fail(where, "start_from", r.start_from, f"is itself a second stage (of '{first.start_from}'); "
               "a second stage continues a first stage")


class RecipeBook(MutableMapping):
    """The recipes by name (shipped names and their aliases, read from ``skatesim/recipes/`` on
    first use, then any set here); a key that is a YAML file's path reads that file."""

    def __init__(self, folder):
        self._folder = folder
        self._shipped: dict[str, Recipe] | None = None
        self._extra: dict[str, Recipe] = {}

    def _load(self) -> dict[str, Recipe]:
        if self._shipped is None:
            shipped: dict[str, Recipe] = {}
            for f in sorted(self._folder.iterdir(), key=lambda f: f.name):
                if f.name.endswith(SUFFIXES):
                    r = read_recipe(Path(str(f)))
                    for n in (r.name, *r.aliases):
                        if n in shipped:
                            raise ValueError(f"recipe {r.source}: name '{n}' is also {shipped[n].source}'s")
                        shipped[n] = r
            for r in shipped.values():
                _check_stage(r, shipped)
            self._shipped = shipped
        return {**self._shipped, **self._extra}

    def names(self) -> list[str]:
        """The shipped recipes' own names (no aliases), sorted."""
        return sorted({r.name for r in self._load().values()})

    def __getitem__(self, key) -> Recipe:
        book = self._load()
        if not is_recipe_file(key):
            return book[key]
        r = read_recipe(key)
        _check_stage(r, book)
        return r

    def __setitem__(self, key: str, recipe: Recipe) -> None:
        _check_stage(recipe, self._load())
        self._extra[key] = recipe

    def __delitem__(self, key: str) -> None:
        del self._extra[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._load())

    def __len__(self) -> int:
        return len(self._load())


RECIPES = RecipeBook(resources.files("skatesim") / "recipes")


def recipe(spec) -> Recipe:
    """Recipe ``spec``: a shipped name (or alias) or a YAML file's path."""
    try:
        return RECIPES[spec]
    except KeyError:
        raise ValueError(f"unknown recipe '{spec}'; choose one of {', '.join(RECIPES)}, "
                         "or give a recipe file (NAME.yaml)") from None


def _strided(seed: int, n: int) -> tuple[int, ...]:
    return tuple(seed + k * CANDIDATE_SEED_STRIDE for k in range(n))


def candidate_seeds(recipe: Recipe, seed: int) -> tuple[int, ...]:
    """The seeds of the first-stage runs ``recipe`` chooses among for training seed ``seed``."""
    return _strided(seed, recipe.first_stage_candidates)


def second_stage_seeds(recipe: Recipe, seed: int) -> tuple[int, ...]:
    """The training seeds of ``recipe``'s second-stage runs for training seed ``seed``, all from the
    same chosen first stage (one, ``seed``, unless it has ``second_stage_candidates``)."""
    return _strided(seed, recipe.second_stage_candidates)


def apply_recipe(cfg: TrainConfig, spec, steps_given: bool = False) -> TrainConfig:
    """``cfg`` with recipe ``spec``'s changes (a shipped name or a YAML file); its step budget
    unless ``steps_given``."""
    r = spec if isinstance(spec, Recipe) else recipe(spec)
    ppo = replace(cfg.ppo, **r.ppo)
    env = cfg.env.replace(**r.env)
    steps = cfg.total_steps if steps_given or r.total_steps is None else r.total_steps
    average_from = cfg.average_from if r.average_from is None else r.average_from
    return replace(cfg, ppo=ppo, env=env, total_steps=steps, average_from=average_from)


def recipe_config(spec, task: str = "skate-to-goal", system: str = "fs-cs", backend: str = "mujoco",
                  seed: int = 0, total_steps: int = 2_000_000, steps_given: bool = False,
                  **env_overrides) -> TrainConfig:
    """The TrainConfig of recipe ``spec`` (a shipped name or a YAML file) for a task (default: the
    paper's skate-to-goal on fs-cs); ``total_steps`` replaces the recipe's own budget only if ``steps_given``."""
    env = EnvConfig.for_task(task, system=system, backend=backend, seed=seed, **env_overrides)
    return apply_recipe(TrainConfig(env=env, total_steps=total_steps, seed=seed, save_interval=25), spec,
                        steps_given=steps_given)
