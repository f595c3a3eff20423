"""Named recipes change only the fields they name (issue 18: variants as configs, not forks)."""
from pathlib import Path

import pytest

from skatesim.train.ppo.config import TrainConfig
from skatesim.train.experiments.recipes import RECIPES, recipe_config

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14"
# the ablation rows these tests use, in the files next to their results
BEST_OF_4 = "wide-staged-long-averaged-best-of-4"
RANDOMISED_BEST_OF_4 = (RESULTS / "ablation-wide-randomised-best-of-4"
                        / "wide-staged-long-averaged-randomised-best-of-4.yaml")
BEST_OF_4X2 = RESULTS / "ablation-wide-best-of-4x2" / "wide-staged-long-averaged-best-of-4x2.yaml"
SECOND_STAGE_2X2 = RESULTS / "ablation-wide-second-stage-2x2"


def _flat(cfg: TrainConfig) -> dict:
    d = cfg.to_dict()
    return {**{f"env.{k}": v for k, v in d.pop("env").items()}, **{f"ppo.{k}": v for k, v in d.pop("ppo").items()}, **d}


@pytest.mark.parametrize("name", sorted(RECIPES))
def test_a_recipe_differs_from_the_paper_only_where_it_says(name):
    paper, variant = _flat(recipe_config("paper")), _flat(recipe_config(name))
    r = RECIPES[name]
    named = {**{f"ppo.{k}": v for k, v in r.ppo.items()}, **{f"env.{k}": v for k, v in r.env.items()},
             **({"total_steps": r.total_steps} if r.total_steps else {}),
             **({"average_from": r.average_from} if r.average_from is not None else {})}
    assert {k for k in paper if paper[k] != variant[k]} <= set(named)
    # a named field may equal the paper's (staged-long's 2 M budget), but it holds the recipe's value
    as_list = lambda v: list(v) if isinstance(v, tuple) else v  # noqa: E731 (to_dict keeps some tuples)
    assert {k: as_list(variant[k]) for k in named} == {k: as_list(v) for k, v in named.items()}


def test_train_recipe_flag_applies_it_and_bad_names_are_one_line(tmp_path, capsys):
    from skatesim.cli import main
    from skatesim.train.ppo.config_io import read_config

    out = tmp_path / "wide"
    assert main(["train", "--recipe", "wide", "--steps", "64", "--num-envs", "4", "--quiet", "--out", str(out)]) == 0
    assert read_config(out / "config.yaml").ppo.hidden_dims == (256, 256)
    with pytest.raises(SystemExit) as e:
        main(["train", "--recipe", "nope", "--out", str(tmp_path / "x")])
    assert e.value.code == 2 and "unknown recipe 'nope'" in capsys.readouterr().err


def test_a_second_stage_recipe_needs_the_run_it_continues(tmp_path, capsys):
    from skatesim.cli import main
    from skatesim.train.runs.checkpoints import checkpoint_path
    from skatesim.train.ppo.config_io import read_config

    with pytest.raises(SystemExit) as e:
        main(["train", "--recipe", "staged", "--steps", "64", "--num-envs", "4", "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "recipe 'staged' continues a finished run of recipe 'paper'" in err
    assert "--init-from" in err and not (tmp_path / "x").exists()
    first = tmp_path / "paper"
    assert main(["train", "--recipe", "paper", "--steps", "64", "--num-envs", "4", "--quiet", "--out", str(first)]) == 0
    out = tmp_path / "staged"
    assert main(["train", "--recipe", "staged", "--steps", "64", "--num-envs", "4", "--init-from", str(first),
                 "--quiet", "--out", str(out)]) == 0
    cfg = read_config(out / "config.yaml")
    assert cfg.init_from == str(first) and checkpoint_path(cfg.init_from).is_file()
    assert cfg.ppo.entropy_coef == 0.0 and cfg.total_steps == 64


@pytest.mark.parametrize("recipe, says", [
    ("staged-long-averaged-best-of-2", ("best of 2 such runs (seeds 4, 1004)", "skatesim ablation")),
    (str(BEST_OF_4X2), ("best of 4 such runs (seeds 4, 1004, 2004, 3004)",
                                               "2 second stages from it (seeds 4, 1004)", "worst engine")),
])
def test_a_best_of_n_recipe_without_its_first_stage_names_the_candidate_seeds(recipe, says, tmp_path, capsys):
    from skatesim.cli import main

    with pytest.raises(SystemExit) as e:
        main(["train", "--recipe", recipe, "--seed", "4", "--steps", "64", "--num-envs", "4",
              "--out", str(tmp_path / "x")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and all(x in err for x in says)


def test_a_wide_first_stage_continues_only_into_a_run_with_its_networks(tmp_path, capsys):
    from skatesim.cli import main
    from skatesim.train.ppo.config_io import read_config

    first = tmp_path / "wide"
    assert main(["train", "--recipe", "wide", "--steps", "64", "--num-envs", "4", "--quiet", "--out", str(first)]) == 0
    with pytest.raises(SystemExit) as e:  # 'staged' keeps the paper's 2 x 64
        main(["train", "--recipe", "staged", "--steps", "64", "--num-envs", "4", "--init-from", str(first),
              "--quiet", "--out", str(tmp_path / "staged")])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "hidden layers [256, 256], but this run's have [64, 64]" in err
    assert "--set ppo.hidden_dims=[256, 256]" in err and not (tmp_path / "staged" / "config.yaml").exists()
    out = tmp_path / "wide-staged"
    assert main(["train", "--recipe", str(RESULTS / "ablation-variants" / "wide-staged-long-averaged.yaml"),
                 "--steps", "64", "--num-envs", "4",
                 "--init-from", str(first), "--quiet", "--out", str(out)]) == 0
    cfg = read_config(out / "config.yaml")
    assert cfg.ppo.hidden_dims == (256, 256) and cfg.init_from == str(first) and cfg.average_from == 0.5


def test_the_randomised_second_stage_is_best_of_4s_with_randomised_dynamics():
    from skatesim.train.experiments.recipes import candidate_seeds

    randomised = RECIPES["randomised"].env  # its ranges: mass and gain scales, friction
    base = _flat(recipe_config(BEST_OF_4))
    rand = _flat(recipe_config(RANDOMISED_BEST_OF_4))
    changed = {k for k in base if base[k] != rand[k]}
    assert changed == {f"env.{k}" for k in randomised}
    assert {k: tuple(rand[f"env.{k}"]) for k in randomised} == randomised
    r = RECIPES[RANDOMISED_BEST_OF_4]
    assert r.start_from == "wide" and candidate_seeds(r, 1) == (1, 1001, 2001, 3001)


@pytest.mark.parametrize("corner, changes", [
    ("wide-continued-long-averaged", {"env.terrain_amplitude", "env.terrain_amplitude_range", "ppo.entropy_coef"}),
    ("wide-staged-entropy-long-averaged", {"ppo.entropy_coef"}),
    ("wide-continued-no-entropy-long-averaged", {"env.terrain_amplitude", "env.terrain_amplitude_range"}),
])
def test_a_wide_second_stage_corner_undoes_only_its_changes(corner, changes):
    both = _flat(recipe_config(RESULTS / "ablation-variants" / "wide-staged-long-averaged.yaml"))
    one = _flat(recipe_config(SECOND_STAGE_2X2 / f"{corner}.yaml"))
    assert {k for k in both if both[k] != one[k]} == changes
    wide = _flat(recipe_config("wide"))  # an undone change takes the first stage's value back
    assert {k: one[k] for k in changes} == {k: wide[k] for k in changes}
    assert RECIPES[SECOND_STAGE_2X2 / f"{corner}.yaml"].start_from == "wide"
