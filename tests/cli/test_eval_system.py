"""`skatesim eval --system`: an ss policy zero-shot on the full robot (fs-cs, through IK) in
every engine, the JSON naming the system it trained on and the one it ran on; a system whose
observation or action shape differs is refused in one line naming both; flags that do not
apply to what is evaluated are refused by name."""
import json

import pytest

from skatesim.cli import main
from skatesim.train.evaluation.evaluate import evaluate

SS = "pretrained:straight_ss_mujoco_paper"
SHORT = ["--episodes", "1", "--episode-length", "40", "--json", "--quiet"]  # one short episode


def _ok(argv, capsys) -> dict:
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)



@pytest.mark.parametrize("backend", ["mujoco", "pybullet"])
def test_ss_policy_runs_zero_shot_on_fs_cs_as_the_library_runs_it(backend, capsys):
    res = _ok(["eval", "--checkpoint", SS, "--system", "fs-cs", "--backend", backend, *SHORT], capsys)
    assert (res["trained_on"], res["evaluated_on"], res["ik_mode"], res["backend"]) == ("ss", "fs-cs", "table",
                                                                                       backend)
    lib = evaluate(SS, backend=backend, episodes=1, overrides={"system": "fs-cs", "ik_mode": "table",
                                                               "episode_length": 40})
    assert res["per_episode"] == lib["per_episode"]
    own = _ok(["eval", "--checkpoint", SS, "--backend", backend, *SHORT], capsys)
    assert (own["trained_on"], own["evaluated_on"], own["ik_mode"]) == ("ss", "ss", None)
    # the same policy moves a different robot: not the ss episode relabelled
    assert own["per_episode"][0]["end_position"] != res["per_episode"][0]["end_position"]


def test_ik_mode_is_the_one_asked_for(capsys):
    res = _ok(["eval", "--checkpoint", SS, "--system", "fs-cs", "--ik", "function", *SHORT], capsys)
    assert (res["evaluated_on"], res["ik_mode"]) == ("fs-cs", "function")


def test_ss_policy_runs_zero_shot_on_fs_cs_in_warp(capsys):
    res = _ok(["eval", "--checkpoint", SS, "--system", "fs-cs", "--backend", "warp", "--episodes", "1",
               "--episode-length", "10", "--json", "--quiet"], capsys)
    assert (res["trained_on"], res["evaluated_on"], res["backend"], res["episodes"]) == ("ss", "fs-cs", "warp", 1)
    assert res["per_episode"][0]["length"] == 10 and not res["per_episode"][0]["diverged"]


def test_a_system_with_other_shapes_is_refused_naming_both_systems_and_shapes(capsys, refused):
    err = refused(["eval", "--checkpoint", SS, "--system", "fs-js", "--episodes", "1"])
    assert err.startswith("skatesim eval: error: checkpoint for ss ")
    assert "system fs-js" in err and "(45,)" in err and "(8,)" in err and "(69,)" in err and "(28,)" in err


@pytest.mark.parametrize("argv, words", [
    (["--checkpoint", SS, "--system", "ss", "--ik", "cache"], "--ik applies to a system that uses IK"),
    (["--checkpoint", SS, "--task", "skate-to-goal"], "--task applies to --gait only"),
    (["--gait", "--ik", "function"], "--ik applies to a --checkpoint only"),
    (["--gait", "--stochastic"], "--stochastic applies to a --checkpoint only"),
    (["--gait", "--system", "fs-js"], "the open-loop gait is defined in skate space"),
])
def test_flags_that_do_not_apply_are_refused_by_name(argv, words, capsys, refused):
    assert words in refused(["eval", *argv, "--episodes", "1"])


def test_eval_needs_a_checkpoint_or_the_gait_and_not_both(capsys):
    for argv in ([], ["--checkpoint", SS, "--gait"]):
        with pytest.raises(SystemExit) as e:
            main(["eval", *argv])
        assert e.value.code == 2 and "--checkpoint" in capsys.readouterr().err
