"""Recipes are YAML data (skatesim/recipes/ and next to each ablation result), checked when they
are read, and each builds the config the code of commit 897f180 built for its name
(tests/train/recipes_897f180.json, written once from that commit's train/experiments/recipes.py)."""
import json
from pathlib import Path

import pytest

from skatesim.envs.config import old_layout
from skatesim.train.experiments.recipes import RECIPES, Recipe, apply_recipe, read_recipe, recipe, recipe_config
from skatesim.train.ppo.config import TrainConfig

ROOT = Path(__file__).resolve().parents[2]
RESULTS = ROOT / "docs" / "results-2026-12-14"
OLD = json.loads((Path(__file__).with_name("recipes_897f180.json")).read_text())["recipes"]
RESULT_FILES = sorted(RESULTS.rglob("*.yaml"))
STAGE_FIELDS = ("total_steps", "start_from", "average_from", "first_stage_candidates", "second_stage_candidates")


def _flat(d: dict) -> dict:
    d = json.loads(json.dumps(d))  # tuples as lists, as the fixture holds them
    # the env's sections spread into the keys the fixture has (warp.njmax was warp_njmax)
    return {**{f"env.{k}": v for k, v in old_layout(d.pop("env")).items()}, **{f"ppo.{k}": v for k, v in d.pop("ppo").items()}, **d}


def _same_as_before(name: str, spec) -> None:
    """``spec``'s config and stages are what name ``name`` gave at 897f180 (fields both know)."""
    now, then = _flat(recipe_config(spec).to_dict()), _flat(OLD[name]["config"])
    assert set(then) <= set(now), f"fields the old config had and this one lacks: {set(then) - set(now)}"
    assert {k: now[k] for k in then} == then
    r = recipe(spec)
    assert {f: getattr(r, f) for f in STAGE_FIELDS} == {f: OLD[name]["recipe"][f] for f in STAGE_FIELDS}


def _shipped_as(name: str) -> str | None:
    """The shipped name (or alias) that stands for old recipe ``name``, if it ships."""
    return name if name in RECIPES else None


@pytest.mark.parametrize("name", sorted(OLD))
def test_every_recipe_of_897f180_is_a_file_that_builds_the_same_config(name):
    files = [f for f in RESULT_FILES if f.stem == name]
    shipped = _shipped_as(name)
    assert shipped or files, f"recipe '{name}' is neither shipped nor next to a result"
    for spec in ([shipped] if shipped else []) + files:
        _same_as_before(name, spec)


def test_the_package_ships_paper_and_the_recommended_recipe_under_plain_names():
    paper, reliable = RECIPES["paper"], RECIPES["reliable"]
    assert paper.source.parent.name == reliable.source.parent.name == "recipes"
    assert RECIPES["wide-staged-long-averaged-best-of-4"] is reliable  # the ablation's name keeps working
    _same_as_before("wide-staged-long-averaged-best-of-4", "reliable")
    assert recipe_config("paper") == recipe_config("paper", steps_given=True)  # the paper's recipe changes nothing
    assert len(set(RECIPES.names())) < len(OLD) / 2  # the rest are ablation rows, next to their results


def test_no_recipe_is_defined_in_code():
    assert all(isinstance(r, Recipe) and r.source is not None and r.source.suffix == ".yaml"
               for r in RECIPES.values())
    source = (ROOT / "train" / "experiments" / "recipes.py").read_text()
    assert "Recipe(" not in source.replace("return Recipe(name=path.stem", "")
    assert not any(f'"{n}"' in source for n in OLD)


def test_a_file_next_to_its_result_is_the_recipe_its_name_had():
    for f in RESULT_FILES:
        assert f.stem in OLD, f
        assert read_recipe(f).name == f.stem


def test_every_row_of_the_ablation_summary_names_a_recipe_file_train_accepts(tmp_path):
    rows = json.loads((RESULTS / "ablation-summary" / "summary.json").read_text())["recipes"]
    assert rows
    for row in rows:
        f = RESULTS / row["source"] / f"{row['recipe'].split(' (')[0]}.yaml"
        assert f.is_file(), f"row {row['recipe']} ({row['source']}) has no recipe file {f}"
        assert recipe_config(str(f)).env.task == "skate-to-goal" and read_recipe(f).description


def test_train_recipe_takes_a_file_and_reproduces_the_row(tmp_path, capsys):
    from skatesim.cli import main
    from skatesim.train.ppo.config_io import read_config

    first = RESULTS / "ablation-no-obs-norm" / "no-obs-norm.yaml"
    out = tmp_path / "run"
    assert main(["train", "--task", "skate-to-goal", "--system", "fs-cs", "--recipe", str(first), "--steps", "64",
                 "--num-envs", "4", "--quiet", "--out", str(out)]) == 0
    cfg = read_config(out / "config.yaml")
    assert cfg.ppo == recipe_config(first).ppo and cfg.ppo.obs_normalization is False and cfg.total_steps == 64
    second = RESULTS / "ablation-wide-best-of-4x2" / "wide-staged-long-averaged-best-of-4x2.yaml"
    with pytest.raises(SystemExit) as e:
        main(["train", "--recipe", str(second), "--seed", "4", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "continues a finished run of recipe 'wide'" in err
    assert "best of 4 such runs (seeds 4, 1004, 2004, 3004)" in err and "2 second stages from it" in err


def _write(tmp_path, text: str) -> Path:
    f = tmp_path / "mine.yaml"
    f.write_text(text)
    return f


@pytest.mark.parametrize("text, says", [
    ("description: x\nppo_fields: {}\n", "'ppo_fields' = {} is not a recipe key"),
    ("description: x\nppo: {entropy: 0.0}\n", "'ppo.entropy' = 0.0 is not a field of PPOConfig"),
    ("description: x\nenv: {terrain_amplitude: high}\n", "'env.terrain_amplitude' = 'high' must be a real number"),
    ("description: x\nppo: {hidden_dims: 256}\n", "'ppo.hidden_dims' = 256 must be a list"),
    ("description: x\nppo: {obs_normalization: 1}\n", "'ppo.obs_normalization' = 1 must be true or false"),
    ("description: x\ntotal_steps: 2.5e6\n", "'total_steps' = 2500000.0 must be an integer"),
    ("description: x\ntotal_steps: 0\n", "'total_steps' = 0 must be an integer in [1, "),
    ("description: x\naverage_from: 1.0\n", "'average_from' = 1.0 must lie in [0, 1)"),
    ("description: x\nenv: {terrain_amplitude: -0.1}\n", "field 'terrain_amplitude' = -0.1 must be >= 0"),
    ("description: x\nppo: {schedule: cosine}\n", "schedule 'cosine' is not one of"),
    ("description: x\nfirst_stage_candidates: 2\n", "'first_stage_candidates' = 2 needs a start_from"),
    ("description: x\nstart_from: staged\n", "'start_from' = 'staged' is itself a second stage"),
    ("description: x\nstart_from: nope\n", "'start_from' = 'nope' must name a shipped recipe"),
    ("ppo: {}\n", "'description' = '' must be non-empty text"),
    ("description: [x\n", "not YAML"),
    ("- description\n", "must be a mapping"),
])
def test_a_bad_recipe_file_is_a_one_line_error_naming_the_file_and_the_key(tmp_path, text, says):
    f = _write(tmp_path, text)
    with pytest.raises(ValueError) as e:
        apply_recipe(TrainConfig(), str(f))
    msg = str(e.value)
    assert says in msg and str(f) in msg and "\n" not in msg


def test_a_number_in_exponent_form_is_a_number(tmp_path):
    f = _write(tmp_path, "description: x\nppo: {learning_rate: 1e-4}\ntotal_steps: 2_000_000\n")
    cfg = apply_recipe(TrainConfig(), f)
    assert cfg.ppo.learning_rate == 1e-4 and cfg.total_steps == 2_000_000


def test_a_missing_file_or_name_is_one_line(tmp_path, capsys):
    from skatesim.cli import main

    with pytest.raises(ValueError, match=r"recipe .*nothing\.yaml: cannot read it"):
        recipe(tmp_path / "nothing.yaml")
    with pytest.raises(SystemExit) as e:
        main(["train", "--recipe", str(tmp_path / "nothing.yaml"), "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "nothing.yaml: cannot read it" in err and len(err.strip().splitlines()) == 1
    with pytest.raises(ValueError, match="unknown recipe 'nope'; choose one of .*reliable"):
        recipe("nope")
