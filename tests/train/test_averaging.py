"""Weight averaging (TrainConfig.average_from): the final policy is the mean of the saved weights."""
import json
import shutil
from dataclasses import replace
from pathlib import Path

import pytest
import torch

from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.averaging import averaged_iterations
from skatesim.train.runs.checkpoints import AVERAGED_NAME
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.experiments.recipes import RECIPES, recipe_config
from skatesim.train.ppo.training import train
from skatesim.train.runs.checkpoints import CheckpointError, checkpoint_path, load_checkpoint

# One xdist worker runs these tests, so their module fixtures (a trained run) are built once.
pytestmark = pytest.mark.xdist_group("averaging")

SMALL = dict(num_envs=16, episode_length=100)
RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14"


def _recipe(name: str):
    """A shipped recipe's name, or an ablation row's file next to its results."""
    return name if name in RECIPES else next(RESULTS.rglob(f"{name}.yaml"))


@pytest.fixture(scope="module")
def averaged_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "averaged"
    # 4 updates (iterations 0..3), each saved: the second half is iterations 2 and 3
    cfg = TrainConfig(env=EnvConfig(**SMALL), total_steps=4 * 2048, save_interval=1, average_from=0.5)
    train(cfg, out, quiet=True)
    return out


@pytest.mark.parametrize("last, every, start, expected", [
    (488, 25, 0.5, [250, 275, 300, 325, 350, 375, 400, 425, 450, 475, 488]),  # staged-averaged's 11
    (3, 1, 0.5, [2, 3]),
    (3, 1, 0.0, [0, 1, 2, 3]),
    (10, 4, 0.95, [10]),  # the last is always among them
])
def test_averaged_iterations_are_those_saved_from_the_fraction_on(last, every, start, expected):
    assert averaged_iterations(last, every, start) == expected


@pytest.mark.parametrize("bad", [1.0, -0.1, 2.0])
def test_an_average_from_outside_zero_to_one_is_refused_by_name(bad):
    with pytest.raises(ValueError, match=f"average_from = {bad} must lie in \\[0, 1\\)"):
        TrainConfig(average_from=bad)


def test_the_final_policy_is_the_mean_of_the_saved_weights(averaged_run):
    ckdir = averaged_run / "checkpoints"
    two, three, avg = (load_checkpoint(ckdir / n) for n in ("model_2.pt", "model_3.pt", AVERAGED_NAME))
    assert checkpoint_path(averaged_run) == ckdir / AVERAGED_NAME
    assert json.loads((ckdir / "latest.json").read_text())["averaged_iterations"] == [2, 3]
    for part in ("actor_state_dict", "critic_state_dict"):
        for name, t in avg[part].items():
            if "obs_normalizer" in name:  # the last checkpoint's statistics, not a mean of them
                assert torch.equal(t, three[part][name]), name
            else:
                assert torch.allclose(t, (two[part][name] + three[part][name]) / 2, atol=1e-7), name
    # the weights moved between the two, so the mean is neither of them
    w = "mlp.0.weight"
    assert not torch.equal(avg["actor_state_dict"][w], three["actor_state_dict"][w])
    assert avg["infos"]["skatesim"]["averaged_iterations"] == [2, 3]
    assert avg["iter"] == 3 and avg["infos"]["skatesim"]["env_steps"] == 4 * 2048


def test_evaluating_the_run_evaluates_its_averaged_policy(averaged_run):
    from skatesim.train.evaluation.evaluate import evaluate

    of_run = evaluate(averaged_run, episodes=2, seed=3)
    of_file = evaluate(averaged_run / "checkpoints" / AVERAGED_NAME, episodes=2, seed=3)
    assert of_run["checkpoint"].endswith(AVERAGED_NAME)
    assert {k: v for k, v in of_run.items() if k != "checkpoint"} == {k: v for k, v in of_file.items()
                                                                       if k != "checkpoint"}


def test_a_run_killed_before_averaging_averages_on_resume(averaged_run, tmp_path):
    """Killed after its last update but before averaged.pt: resuming trains nothing and writes the same policy."""
    out = tmp_path / "killed"
    shutil.copytree(averaged_run, out)
    (out / "checkpoints" / AVERAGED_NAME).unlink()
    (out / "checkpoints" / "latest.json").write_text(json.dumps({"checkpoint": "model_3.pt", "iteration": 3}))
    train(None, out, resume=True, quiet=True)
    whole, again = (load_checkpoint(d / "checkpoints" / AVERAGED_NAME) for d in (averaged_run, out))
    for name, t in whole["actor_state_dict"].items():
        assert torch.equal(t, again["actor_state_dict"][name]), name
    assert checkpoint_path(out) == out / "checkpoints" / AVERAGED_NAME


def test_an_averaged_run_extended_continues_from_its_trained_weights_not_the_average(averaged_run, tmp_path):
    """--resume --steps on a finished averaged run: updates 4-5 follow update 3 exactly as in a
    6-update run, and the new average covers the new second half (iterations 3-5)."""
    from skatesim.train.ppo.config_io import read_config, write_config

    whole = tmp_path / "whole"
    train(TrainConfig(env=EnvConfig(**SMALL), total_steps=6 * 2048, save_interval=1, average_from=0.5), whole,
          quiet=True)
    out = tmp_path / "extended"
    shutil.copytree(averaged_run, out)
    cfg = read_config(out / "config.yaml")
    write_config(TrainConfig(**{**cfg.__dict__, "total_steps": 6 * 2048}), out / "config.yaml")
    train(None, out, resume=True, quiet=True)
    a, b = (load_checkpoint(d / "checkpoints" / "model_5.pt") for d in (whole, out))
    for name, t in a["actor_state_dict"].items():
        assert torch.equal(t, b["actor_state_dict"][name]), name
    assert json.loads((out / "checkpoints" / "latest.json").read_text())["averaged_iterations"] == [3, 4, 5]


def test_averaging_names_the_checkpoints_it_lacks(averaged_run, tmp_path):
    out = tmp_path / "pruned"
    shutil.copytree(averaged_run, out)
    (out / "checkpoints" / "model_2.pt").unlink()
    with pytest.raises(CheckpointError, match="lacks model_2.pt"):
        train(None, out, resume=True, quiet=True)


def test_a_config_written_before_averaging_existed_reads_as_unaveraged(averaged_run, tmp_path):
    import yaml

    from skatesim.train.ppo.config_io import ConfigError, read_config

    data = yaml.safe_load((averaged_run / "config.yaml").read_text())
    del data["average_from"]
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data))
    assert read_config(tmp_path / "config.yaml").average_from is None
    del data["save_interval"]  # any other setting missing is still refused by name
    (tmp_path / "config.yaml").write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match="missing key 'save_interval'"):
        read_config(tmp_path / "config.yaml")


def test_average_command_writes_what_training_would_and_leaves_the_run(averaged_run, tmp_path):
    from skatesim.cli import main

    before = sorted(p.name for p in (averaged_run / "checkpoints").iterdir())
    assert main(["average", "--run", str(averaged_run), "--average-from", "0.5", "--out", str(tmp_path / "a.pt")]) == 0
    made, trained = load_checkpoint(tmp_path / "a.pt"), load_checkpoint(averaged_run / "checkpoints" / AVERAGED_NAME)
    for part in ("actor_state_dict", "critic_state_dict"):
        for name, t in trained[part].items():
            assert torch.equal(t, made[part][name]), name
    assert sorted(p.name for p in (averaged_run / "checkpoints").iterdir()) == before


def test_average_command_refuses_a_fraction_outside_zero_to_one_in_one_line(averaged_run, tmp_path, capsys):
    from skatesim.cli import main

    with pytest.raises(SystemExit) as e:
        main(["average", "--run", str(averaged_run), "--average-from", "1.5", "--out", str(tmp_path / "a.pt")])
    assert e.value.code == 2
    assert capsys.readouterr().err.strip() == "skatesim average: error: average_from = 1.5 must lie in [0, 1)"
    assert not (tmp_path / "a.pt").exists()


def test_average_command_names_a_run_without_checkpoints(tmp_path, capsys):
    from skatesim.cli import main

    with pytest.raises(SystemExit) as e:
        main(["average", "--run", str(tmp_path / "nothing"), "--out", str(tmp_path / "a.pt")])
    assert e.value.code == 2 and "has no checkpoints to average" in capsys.readouterr().err


def test_staged_averaged_is_staged_with_its_second_half_averaged():
    staged, averaged = recipe_config("staged"), recipe_config(_recipe("staged-averaged"))
    assert averaged.average_from == 0.5 and staged.average_from is None
    assert averaged.ppo == staged.ppo and averaged.env == staged.env and averaged.total_steps == staged.total_steps
    last = averaged.iterations - 1
    assert len(averaged_iterations(last, averaged.save_interval, averaged.average_from)) == 11
    long = recipe_config("staged-long-averaged")
    assert long.total_steps == 2_000_000 and long.average_from == 0.5
    assert len(averaged_iterations(long.iterations - 1, long.save_interval, long.average_from)) == 21


def test_staged_3m_averaged_is_staged_long_averaged_with_a_3m_stage():
    long, longer = recipe_config("staged-long-averaged"), recipe_config(_recipe("staged-3m-averaged"))
    assert longer.total_steps == 3_000_000 and longer.average_from == 0.5
    assert replace(longer, total_steps=2_000_000) == long  # its first 2 M steps are staged-long-averaged's
    assert len(averaged_iterations(longer.iterations - 1, longer.save_interval, longer.average_from)) == 30


def test_staged_long_averaged_late_is_the_same_runs_averaged_over_the_last_quarter():
    long, late = recipe_config("staged-long-averaged"), recipe_config(_recipe("staged-long-averaged-late"))
    assert replace(late, average_from=0.5) == long  # the same runs: only the window differs
    assert averaged_iterations(late.iterations - 1, late.save_interval, late.average_from)[:2] == [750, 775]
    assert len(averaged_iterations(late.iterations - 1, late.save_interval, late.average_from)) == 11


@pytest.mark.parametrize("single, n", [("staged-long-averaged", 2), ("wide-staged-long-averaged", 2),
                                       ("wide-staged-long-averaged", 3), ("wide-staged-long-averaged", 4)])
def test_a_best_of_n_recipe_is_its_single_first_stage_recipe_choosing_among_n_first_stages(single, n):
    from skatesim.train.experiments.recipes import candidate_seeds

    one, best = recipe_config(_recipe(single)), recipe_config(_recipe(f"{single}-best-of-{n}"))
    assert best == one  # the same second stage: where its own first stage wins, the runs are shared
    assert RECIPES[_recipe(f"{single}-best-of-{n}")].start_from == RECIPES[_recipe(single)].start_from
    assert candidate_seeds(RECIPES[_recipe(f"{single}-best-of-{n}")], 3) == tuple(3 + 1000 * k for k in range(n))
    assert candidate_seeds(RECIPES[_recipe(single)], 3) == (3,)


def test_wide_staged_long_averaged_is_staged_long_averaged_on_a_wide_first_stages_networks():
    long, wide = recipe_config("staged-long-averaged"), recipe_config(_recipe("wide-staged-long-averaged"))
    assert wide.ppo.hidden_dims == recipe_config("wide").ppo.hidden_dims == (256, 256)
    assert replace(wide, ppo=replace(wide.ppo, hidden_dims=long.ppo.hidden_dims)) == long
    assert RECIPES[_recipe("wide-staged-long-averaged")].start_from == "wide"
