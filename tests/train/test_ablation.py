"""`skatesim ablation` end to end at smoke size: 2 recipes x 2 seeds trained for one iteration,
each evaluated on 2 held-out terrains in MuJoCo and PyBullet, in this process (no Ray). The
table has one row per recipe with every column, its numbers are the evaluations' own (a
direct evaluation of one cell gives them again), and a second run resumes without training."""
import json
from dataclasses import replace

import pytest

from skatesim.cli import main
from skatesim.train.experiments.ablation_plan import AMPLITUDE_EDGES, AblationConfig

# One xdist worker runs these tests, so their module fixtures (a trained ablation) are built once.
pytestmark = pytest.mark.xdist_group("ablation")

ARGS = ["ablation", "--variants", "paper,robust", "--seeds", "0,1", "--steps", "64", "--terrains", "2",
        "--num-envs", "4", "--episode-length", "20", "--backends", "mujoco,pybullet", "--jobs", "1"]


@pytest.fixture(scope="module")
def ablated(tmp_path_factory):
    out = tmp_path_factory.mktemp("ablation")
    assert main(ARGS + ["--out", str(out)]) == 0
    return out, json.loads((out / "ablation.json").read_text())


def test_the_table_has_one_row_per_variant_with_every_column(ablated):
    out, table = ablated
    assert [r["variant"] for r in table["rows"]] == ["paper", "robust"]
    assert table["heldout"] == {"terrain_seed": 10000, "amplitude": [0.0, 0.2], "friction": [0.5, 1.0], "eval_seed": 0}
    for r in table["rows"]:
        assert r["seeds"] == [0, 1]
        for col in (r["stochastic"], r["deterministic"], r["other_engines"]["pybullet"], r["train_wall_clock_s"]):
            assert set(col) == {"mean", "std", "per_seed"} and len(col["per_seed"]) == 2
        assert list(r["other_engines"]) == ["pybullet"]  # the training engine is not an "other" one
        quart = r["by_amplitude_quartile"]
        assert [q["amplitude"] for q in quart] == [list(p) for p in zip(AMPLITUDE_EDGES, AMPLITUDE_EDGES[1:])]
        assert sum(q["terrains"] for q in quart) == 2
        assert [sum(q["per_seed"][k] for q in quart) for k in range(2)] == r["stochastic"]["per_seed"]
        f = r["failures"]
        assert f["failures"] == 4 - sum(r["stochastic"]["per_seed"]) == f["fell"] + f["timed_out"]
        assert f["past"] + f["short"] + f["beside"] == f["failures"]
        assert 0 <= f["near_miss"] <= f["failures"]
        assert all(s >= 64 for s in r["train_steps"]["per_seed"])
    assert table["paper_seeds_beating_gait"] == table["rows"][0]["seeds_beating_gait"]
    md = (out / "ablation.md").read_text()
    assert "| paper |" in md and "| robust |" in md and "Open-loop gait on the same terrains" in md
    f = table["rows"][0]["failures"]  # past / short / beside place every failure, not only the time-outs
    assert 0 <= f["off_terrain"] <= f["failures"]
    assert (f"| {f['fell']} ({f['off_terrain']} off the terrain) / {f['timed_out']}; {f['past']}, {f['short']}, "
            f"{f['beside']} |") in md
    assert "fell / timed out; where they stopped (past, short, beside)" in md
    assert (out / "ablation.png").read_bytes()[:4] == b"\x89PNG"


def test_the_numbers_are_a_direct_evaluation_of_the_cell(ablated):
    from skatesim.train.evaluation.evaluate import evaluate, evaluate_gait
    from skatesim.train.experiments.presets import goal_env_config

    out, table = ablated
    robust = table["rows"][1]
    direct = evaluate(out / "runs" / "robust_s1", backend="mujoco", episodes=2, terrains=out / "terrains",
                      stochastic=True, seed=0)
    assert robust["stochastic"]["per_seed"][1] == direct["successes"]
    assert robust["mean_return_stochastic"][1] == direct["mean_return"]
    other = evaluate(out / "runs" / "robust_s1", backend="pybullet", episodes=2, terrains=out / "terrains",
                     stochastic=True, seed=0)
    assert robust["other_engines"]["pybullet"]["per_seed"][1] == other["successes"]
    ac = AblationConfig(variants=("paper", "robust"), seeds=(0, 1), steps=64, terrains=2, num_envs=4,
                        episode_length=20)
    gait = evaluate_gait(goal_env_config(ac.reproduce_config(), "mujoco"), episodes=2, terrains=out / "terrains")
    assert table["gait"]["successes"] == gait["successes"]


def test_a_second_run_resumes_without_training_and_other_sizes_are_refused(ablated, capsys):
    out, table = ablated
    capsys.readouterr()
    assert main(ARGS + ["--out", str(out)]) == 0
    assert "[paper_s0]" not in capsys.readouterr().err  # no training line: every run was marked done
    assert json.loads((out / "ablation.json").read_text()) == table
    with pytest.raises(SystemExit) as e:
        main([a if a != "20" else "30" for a in ARGS] + ["--out", str(out)])
    assert e.value.code == 2 and "other episode_length" in capsys.readouterr().err


def test_a_copied_ablation_keeps_its_finished_cells(ablated, tmp_path, capsys):
    """Cells name their runs relative to the ablation directory: a copy evaluates nothing again."""
    import shutil

    out, table = ablated
    moved = tmp_path / "moved"
    shutil.copytree(out, moved)
    kept = {p.name: p.stat().st_mtime_ns for p in (moved / ".cells").iterdir()}
    capsys.readouterr()
    assert main(ARGS + ["--out", str(moved)]) == 0
    assert "cells done" not in capsys.readouterr().err  # no evaluation unit ran
    assert {p.name: p.stat().st_mtime_ns for p in (moved / ".cells").iterdir()} == kept
    assert json.loads((moved / "ablation.json").read_text())["rows"] == table["rows"]


def test_an_engine_added_to_a_finished_ablation_evaluates_only_its_cells(ablated, capsys):
    """Runs last on the module's directory: adding warp keeps every finished evaluation (same
    files, same numbers) and evaluates the 4 policies in warp alone; another training engine is refused."""
    out, table = ablated
    kept = {p.name: p.stat().st_mtime_ns for p in (out / ".cells").iterdir()}
    assert len(kept) == 4 * 3  # 4 policies x (sampled, deterministic, pybullet)
    assert main([a if a != "mujoco,pybullet" else "mujoco,pybullet,warp" for a in ARGS] + ["--out", str(out)]) == 0
    assert "[paper_s0]" not in capsys.readouterr().err  # nothing trained again
    now = {p.name: p.stat().st_mtime_ns for p in (out / ".cells").iterdir()}
    assert len(now) == 4 * 4 and all(now[k] == t for k, t in kept.items())
    grown = json.loads((out / "ablation.json").read_text())
    for before, after in zip(table["rows"], grown["rows"]):
        assert list(after["other_engines"]) == ["pybullet", "warp"]
        assert after["other_engines"]["pybullet"] == before["other_engines"]["pybullet"]
        assert (after["stochastic"], after["deterministic"]) == (before["stochastic"], before["deterministic"])
        assert len(after["other_engines"]["warp"]["per_seed"]) == 2
    assert "| pybullet /2 | warp /2 |" in (out / "ablation.md").read_text()
    with pytest.raises(SystemExit) as e:
        main([a if a != "mujoco,pybullet" else "pybullet,mujoco" for a in ARGS] + ["--out", str(out)])
    assert e.value.code == 2 and "other training engine" in capsys.readouterr().err


def test_a_second_stage_trains_from_its_first_stages_final_policy_and_counts_both(tmp_path):
    """``staged`` continues ``paper``'s run of the same seed: its config names that run's final
    checkpoint, and its row's steps and wall-clock are both stages' sums."""
    from skatesim.train.runs.checkpoints import checkpoint_path
    from skatesim.train.ppo.config_io import read_config

    out = tmp_path / "staged"
    assert main(["ablation", "--variants", "paper,staged", "--seeds", "3", "--steps", "64", "--terrains", "1",
                 "--num-envs", "4", "--episode-length", "20", "--backends", "mujoco", "--jobs", "1",
                 "--out", str(out)]) == 0
    first = checkpoint_path(out / "runs" / "paper_s3")
    cfg = read_config(out / "runs" / "staged_s3" / "config.yaml")
    assert cfg.init_from == str(first) and first.is_file()
    assert cfg.ppo.entropy_coef == 0.0 and cfg.env.terrain_amplitude_range == (0.0, 0.2)
    done = {n: json.loads((out / "runs" / ".done" / f"{n}.json").read_text()) for n in ("paper_s3", "staged_s3")}
    paper, staged = json.loads((out / "ablation.json").read_text())["rows"]
    assert staged["starts_from"] == "paper" and paper["starts_from"] is None
    assert staged["train_steps"]["per_seed"] == [done["paper_s3"]["env_steps"] + done["staged_s3"]["env_steps"]]
    assert paper["train_steps"]["per_seed"] == [done["paper_s3"]["env_steps"]]
    assert staged["train_wall_clock_s"]["mean"] == pytest.approx(
        done["paper_s3"]["wall_clock_s"] + done["staged_s3"]["wall_clock_s"])


def test_a_second_stage_named_alone_trains_its_first_stage_but_gives_it_no_row(tmp_path):
    """``--variants staged`` trains ``paper``'s run too (staged continues it), but evaluates and
    tabulates only ``staged``: one row, whose cost still counts both stages."""
    from skatesim.train.runs.checkpoints import checkpoint_path
    from skatesim.train.ppo.config_io import read_config

    out = tmp_path / "alone"
    assert main(["ablation", "--variants", "staged", "--seeds", "3", "--steps", "64", "--terrains", "1",
                 "--num-envs", "4", "--episode-length", "20", "--backends", "mujoco", "--jobs", "1",
                 "--out", str(out)]) == 0
    assert read_config(out / "runs" / "staged_s3" / "config.yaml").init_from == str(
        checkpoint_path(out / "runs" / "paper_s3"))
    [row] = json.loads((out / "ablation.json").read_text())["rows"]
    done = {n: json.loads((out / "runs" / ".done" / f"{n}.json").read_text())["env_steps"]
            for n in ("paper_s3", "staged_s3")}
    assert row["variant"] == "staged" and row["train_steps"]["per_seed"] == [sum(done.values())]
    assert sorted(json.loads(p.read_text())["policy"] for p in (out / ".cells").iterdir()) == ["staged_s3"] * 2


def test_bad_variants_and_seeds_are_one_line_errors_naming_them(tmp_path, capsys):
    for flag, value, says in (("--variants", "paper,nope", "'variants' = 'nope' must be one of"),
                              ("--seeds", "0,x", "'seeds' = '0,x' must be comma-separated integers"),
                              ("--backends", "mujoco,mujoco", "must name each one once")):
        with pytest.raises(SystemExit) as e:
            main(["ablation", flag, value, "--out", str(tmp_path / "x")])
        assert e.value.code == 2 and says in capsys.readouterr().err


def test_best_candidate_takes_the_most_validation_successes_and_a_tie_keeps_the_seeds_own_run():
    from skatesim.train.experiments.ablation_plan import best_candidate

    assert best_candidate(["paper_s3", "paper_s1003"], [31, 72]) == "paper_s1003"
    assert best_candidate(["paper_s3", "paper_s1003"], [80, 68]) == "paper_s3"
    assert best_candidate(["paper_s3", "paper_s1003"], [50, 50]) == "paper_s3"


def test_a_best_of_2_second_stage_trains_both_first_stages_and_continues_the_one_validation_chose(tmp_path):
    """``staged-long-averaged-best-of-2`` trains ``paper`` with seeds 3 and 1003, evaluates both
    on validation terrains that are not the held-out ones, continues the one with more successes
    (the counts a direct evaluation gives), and counts both first stages in its cost."""
    from skatesim.terrain import load_terrain_set
    from skatesim.train.experiments.ablation_plan import VALIDATION_EVAL_SEED, best_candidate
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.runs.checkpoints import checkpoint_path
    from skatesim.train.ppo.config_io import read_config

    out = tmp_path / "best"
    assert main(["ablation", "--variants", "paper,staged-long-averaged-best-of-2", "--seeds", "3", "--steps", "64",
                 "--terrains", "2", "--num-envs", "4", "--episode-length", "20", "--backends", "mujoco", "--jobs",
                 "1", "--out", str(out)]) == 0
    [choice] = json.loads((out / "first_stages.json").read_text())["choices"]["staged-long-averaged-best-of-2"]
    assert choice["candidates"] == ["paper_s3", "paper_s1003"]
    direct = [evaluate(out / "runs" / n, backend="mujoco", episodes=2, terrains=out / "validation_terrains",
                       stochastic=True, seed=VALIDATION_EVAL_SEED)["successes"] for n in choice["candidates"]]
    assert choice["validation_successes"] == direct
    assert choice["chosen"] == best_candidate(choice["candidates"], direct)
    cfg = read_config(out / "runs" / "staged-long-averaged-best-of-2_s3" / "config.yaml")
    assert cfg.init_from == str(checkpoint_path(out / "runs" / choice["chosen"]))
    held = {(t.amplitude, t.friction) for t in load_terrain_set(out / "terrains" / "index.json")}
    val = {(t.amplitude, t.friction) for t in load_terrain_set(out / "validation_terrains" / "index.json")}
    assert not held & val  # chosen without seeing a held-out terrain
    done = {n: json.loads((out / "runs" / ".done" / f"{n}.json").read_text())["env_steps"]
            for n in ("paper_s3", "paper_s1003", "staged-long-averaged-best-of-2_s3")}
    paper, best = json.loads((out / "ablation.json").read_text())["rows"]
    assert best["train_steps"]["per_seed"] == [sum(done.values())]
    assert paper["seeds"] == [3] and paper["train_steps"]["per_seed"] == [done["paper_s3"]]  # no candidate row
    assert best["first_stages"] == [choice]


def test_seed_engine_figure_draws_every_seed_and_refuses_a_row_missing_an_engine(tmp_path):
    """The best-of-n results directories' figure: one PNG from per-seed rows; a row without
    one of the four columns is an error naming it, not a missing bar."""
    from skatesim.train.report.figures import SEED_ENGINE_COLUMNS, fig_seed_engines

    rows = [{"seed": s, "from": f"wide_s{s}", **{c: 90 + s for c, _ in SEED_ENGINE_COLUMNS}} for s in (0, 1)]
    assert fig_seed_engines(rows, "t", tmp_path) == "results.png"
    assert (tmp_path / "results.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    del rows[1]["warp"]
    with pytest.raises(KeyError, match="warp"):
        fig_seed_engines(rows, "t", tmp_path, fname="bad.png")


def test_a_second_stage_with_two_candidates_keeps_the_one_whose_worst_engine_on_validation_is_best(
        tmp_path, monkeypatch):
    """A recipe with ``second_stage_candidates = 2`` (a test recipe: ``staged`` with two) trains
    seeds 3 and 1003 from seed 3's first stage, evaluates both on the validation terrains in
    every engine (the counts a direct evaluation gives), keeps the one whose fewest successes
    are the most, evaluates only that one on the held-out terrains, and counts all three runs."""
    from skatesim.train.experiments import ablation_plan as plan
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.experiments.recipes import RECIPES
    from skatesim.train.runs.checkpoints import checkpoint_path
    from skatesim.train.ppo.config_io import read_config

    monkeypatch.setitem(RECIPES, "staged-x2", replace(RECIPES["staged"], name="staged-x2", second_stage_candidates=2))
    out = tmp_path / "x2"
    assert main(["ablation", "--variants", "staged-x2", "--seeds", "3", "--steps", "64", "--terrains", "2",
                 "--num-envs", "4", "--episode-length", "20", "--backends", "mujoco,pybullet", "--jobs", "1",
                 "--out", str(out)]) == 0
    [choice] = json.loads((out / "second_stages.json").read_text())["choices"]["staged-x2"]
    assert choice["candidates"] == ["staged-x2_s3", "staged-x2_s1003"]
    for n, seed in zip(choice["candidates"], (3, 1003)):
        cfg = read_config(out / "runs" / n / "config.yaml")
        assert cfg.seed == seed and cfg.init_from == str(checkpoint_path(out / "runs" / "paper_s3"))
    for e in ("mujoco", "pybullet"):
        assert choice["validation_successes"][e] == [
            evaluate(out / "runs" / n, backend=e, episodes=2, terrains=out / "validation_terrains", stochastic=True,
                     seed=plan.VALIDATION_EVAL_SEED)["successes"] for n in choice["candidates"]]
    fewest = [min(choice["validation_successes"][e][k] for e in ("mujoco", "pybullet")) for k in range(2)]
    assert choice["fewest"] == fewest and choice["chosen"] == plan.best_candidate(choice["candidates"], fewest)
    assert {json.loads(p.read_text())["policy"] for p in (out / ".cells").iterdir()
            if json.loads(p.read_text())["kind"] == "ablation"} == {choice["chosen"]}
    [row] = json.loads((out / "ablation.json").read_text())["rows"]
    done = [json.loads((out / "runs" / ".done" / f"{n}.json").read_text())["env_steps"]
            for n in ("paper_s3", "staged-x2_s3", "staged-x2_s1003")]
    assert row["train_steps"]["per_seed"] == [sum(done)] and row["second_stages"] == [choice]


def test_best_worst_engine_keeps_the_candidate_whose_worst_engine_is_best_and_a_tie_keeps_the_first():
    from skatesim.train.experiments.ablation_plan import best_worst_engine

    names = ["x_s1", "x_s1001"]
    # seed 0's measured counts: 97 / 97 / 98 against 98 / 98 / 96 keeps the first (worst 97 against 96)
    assert best_worst_engine(names, {"mujoco": [97, 98], "pybullet": [97, 98], "warp": [98, 96]}) == ([97, 96], "x_s1")
    assert best_worst_engine(names, {"mujoco": [97, 96], "pybullet": [94, 95]}) == ([94, 95], "x_s1001")
    assert best_worst_engine(names, {"mujoco": [95, 99], "pybullet": [99, 95]}) == ([95, 95], "x_s1")


def test_seeds_that_are_each_others_second_stage_candidates_are_refused_by_name(monkeypatch):
    from pathlib import Path

    from skatesim.train.experiments.recipes import RECIPES, read_recipe

    name = "wide-staged-long-averaged-best-of-4x2"  # an ablation row: its file is next to its results
    row = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14" / "ablation-wide-best-of-4x2"
    monkeypatch.setitem(RECIPES, name, read_recipe(row / f"{name}.yaml"))
    with pytest.raises(ValueError, match=r"'seeds' = '0,1000' include 1000, the training seed of seed 0's "
                                         r"second-stage candidate of 'wide-staged-long-averaged-best-of-4x2'"):
        AblationConfig(variants=("wide-staged-long-averaged-best-of-4x2",), seeds=(0, 1000))
