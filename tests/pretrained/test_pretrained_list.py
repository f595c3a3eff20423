"""`skatesim pretrained list` and `show`: per shipped policy its task, system, engine, recipe, env
steps over every stage, held-out successes as k of N per engine, and one recommended policy per
task and system; the counts are the ablation results' own (docs/results-2026-12-14, read as data)."""
import json
import shutil
from pathlib import Path

import pytest

from skatesim import pretrained
from skatesim.pretrained import listing
from skatesim.train.experiments.recipes import RECIPES, recipe_config

RESULTS = Path(__file__).resolve().parents[2] / "docs" / "results-2026-12-14"
# the policies README.md's "Which shipped policy to use" names, one per task and system
RECOMMENDED = {("skate-straight", "ss"): "straight_ss_mujoco_paper",
               ("skate-straight", "ss-derived"): "straight_ss-derived_mujoco_paper",
               ("skate-straight", "fs-cs"): "transfer_ss-to-fs-cs_mujoco_paper",
               ("skate-to-goal", "fs-cs"): "goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3"}


@pytest.fixture(scope="module")
def rows():
    return {r.name: r for r in listing.rows()}


def test_every_shipped_policy_has_a_row_naming_its_task_system_engine_and_shipped_recipe(rows):
    assert list(rows) == pretrained.names()
    for name, r in rows.items():
        task, system, engine = name.split("_")[:3]
        assert engine == r.trained_in and (system == r.system or task == "transfer")
        assert r.recipe in RECIPES, name  # `skatesim train --recipe` takes it


def test_one_recommended_policy_per_task_and_system_the_readme_names(rows):
    assert {(r.task, r.system): n for n, r in rows.items() if r.recommended} == RECOMMENDED
    readme = (Path(__file__).resolve().parents[2] / "README.md").read_text()
    assert all(f"`{n}`" in readme for n in RECOMMENDED.values())


def test_the_steps_count_every_stage_and_the_last_is_the_runs_own(rows):
    for name, r in rows.items():
        m = pretrained.manifest(name)
        assert r.stages[-1].env_steps == m["env_steps"] == m["checkpoint_meta"]["env_steps"]
        assert r.total_env_steps == sum(s.env_steps for s in r.stages)
        start = RECIPES[r.recipe].start_from
        if start is not None:  # a second stage: its first stage ran its recipe's budget (whole iterations)
            first = recipe_config(start)
            assert len(r.stages) == 2 and r.stages[0].env_steps == first.iterations * first.steps_per_iteration
            n = RECIPES[r.recipe].first_stage_candidates
            assert r.unchosen_env_steps == (n - 1) * r.stages[0].env_steps
    assert rows["goal_fs-cs_mujoco_staged-long-averaged"].total_env_steps == 4_001_792
    assert rows["transfer_ss-to-fs-cs_mujoco_paper"].total_env_steps == 1_001_472 + 200_704


def test_the_held_out_counts_are_the_ablation_results_of_that_seed(rows):
    summary = json.loads((RESULTS / "ablation-summary" / "summary.json").read_text())["recipes"]
    goal = [r for r in rows.values() if r.task == "skate-to-goal"]
    assert goal and all(r.heldout for r in goal)
    for r in goal:
        folder = r.heldout_source.removeprefix("docs/results-2026-12-14/")
        [row] = [x for x in summary if x["source"] == folder and x["recipe"].split(" (")[0] == r.recipe]
        k = row["seeds"].index(r.seed)
        assert {h.engine: h.successes for h in r.heldout if not h.deterministic} == {
            e: row["successes"][e][k] for e in ("mujoco", "pybullet", "warp")}
        assert [(h.engine, h.successes) for h in r.heldout if h.deterministic] == [
            (r.trained_in, row["successes"]["deterministic"][k])]
        assert {h.terrains for h in r.heldout} == {100}


def test_the_listing_shows_counts_with_their_denominators_and_marks_the_recommended(rows):
    text = "\n".join(listing.listing_lines(list(rows.values())))
    assert "MuJoCo 99 of 100, PyBullet 100 of 100, Warp 98 of 100; deterministic: MuJoCo 99 of 100" in text
    assert "4,001,792 env steps (2,000,896 + 2,000,896)" in text
    assert "also trained 4,001,792 in the first stages it was chosen over" in text
    assert text.count("<- recommended for") == len(RECOMMENDED)
    assert "goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3  <- recommended for skate-to-goal on fs-cs" in text
    assert "mean_forward_speed_mps 2.14 (MuJoCo, 4 episodes" in text  # no held-out set: the measured figure


def test_show_prints_the_summary_then_the_whole_manifest():
    import yaml

    text = listing.show_text("goal_fs-cs_mujoco_staged")
    head, manifest = text.split("\nmanifest:\n")
    assert "3,002,368 env steps (2,000,896 + 1,001,472)" in head and "ablation-head/, seed 2" in head
    assert yaml.safe_load(manifest) == json.loads(json.dumps(pretrained.manifest("goal_fs-cs_mujoco_staged")))


def _own_policies(tmp_path, monkeypatch, edit):
    src = pretrained.folder("goal_fs-cs_mujoco_paper")
    for name in ("mine_a", "mine_b"):
        shutil.copytree(src, tmp_path / name)
        m = json.loads((tmp_path / name / "manifest.json").read_text())
        (tmp_path / name / "manifest.json").write_text(json.dumps(edit({**m, "name": name})))
    monkeypatch.setattr(pretrained, "ROOT", tmp_path)


def test_a_manifest_without_stages_lists_its_own_run_and_no_held_out_counts(tmp_path, monkeypatch):
    drop = ("recipe", "stages", "heldout", "recommended", "unchosen_candidates_env_steps")
    _own_policies(tmp_path, monkeypatch, lambda m: {k: v for k, v in m.items() if k not in drop})
    [a, b] = listing.rows()
    assert a.stages == (listing.Stage("this run", 2_000_896),) and a.heldout == () and not a.recommended
    assert "recipe (not recorded)" in "\n".join(listing.listing_lines([a, b]))


def test_two_policies_recommended_for_one_task_and_system_are_refused_naming_both(tmp_path, monkeypatch):
    _own_policies(tmp_path, monkeypatch, lambda m: {**m, "recommended": True})
    says = "'mine_a' and 'mine_b' are both marked recommended for skate-to-goal on fs-cs"
    with pytest.raises(ValueError, match=says):
        listing.rows()


def test_the_json_rows_keep_the_last_stage_steps_and_add_the_totals(rows):
    by_name = {d["name"]: d for d in listing.listing_json(list(rows.values()))}
    staged = by_name["goal_fs-cs_mujoco_staged"]
    assert staged["env_steps"] == 1_001_472 and staged["total_env_steps"] == 3_002_368
    assert staged["recipe"] == "staged" and staged["recommended"] is False
    assert {"engine": "pybullet", "successes": 96, "terrains": 100, "deterministic": False} in staged["heldout"]
    assert json.loads(json.dumps(by_name)) == by_name  # plain JSON


def test_the_commands_print_the_listing_and_a_manifest_and_name_an_unknown_policy(capsys):
    from skatesim.cli import main

    assert main(["pretrained", "list"]) == 0
    out = capsys.readouterr().out
    assert out.count("<- recommended for") == len(RECOMMENDED) and "Warp 98 of 100" in out
    assert "11 shipped policies (4 recommended)" in out
    assert main(["pretrained", "list", "--json"]) == 0
    assert [r["name"] for r in json.loads(capsys.readouterr().out)] == pretrained.names()
    assert main(["pretrained", "show", "transfer_ss-to-fs-cs_mujoco_paper"]) == 0
    out = capsys.readouterr().out
    assert "1,202,176 env steps (1,001,472 + 200,704)" in out and "\nmanifest:\n  name: transfer_ss-to-fs-cs" in out
    with pytest.raises(SystemExit) as e:
        main(["pretrained", "show", "nope"])
    err = capsys.readouterr().err
    assert e.value.code == 2 and "no shipped policy 'nope'" in err and len(err.strip().splitlines()) == 1
