"""`skatesim eval --reference-slew`: the EnvConfig field from the command line, as the library
runs it; refused for a system without IK and for the gait, in one line naming why."""
import json

import pytest

from skatesim.cli import main
from skatesim.train.evaluation.evaluate import evaluate

SS = "pretrained:straight_ss_mujoco_paper"
SHORT = ["--episodes", "1", "--episode-length", "30", "--json", "--quiet"]  # one short episode



def test_the_task_slew_runs_as_the_library_runs_it_and_changes_the_episode(capsys):
    assert main(["eval", "--checkpoint", SS, "--system", "fs-cs", "--reference-slew", "task", *SHORT]) == 0
    res = json.loads(capsys.readouterr().out)
    lib = evaluate(SS, episodes=1, overrides={"system": "fs-cs", "reference_slew": "task", "episode_length": 30})
    assert res["per_episode"] == lib["per_episode"]
    assert res["reference_slew"] == "task" and lib["reference_slew"] == "task"  # the JSON says which ran
    joint = evaluate(SS, episodes=1, overrides={"system": "fs-cs", "episode_length": 30})
    assert joint["reference_slew"] == "joint"
    assert joint["per_episode"][0]["end_position"] != res["per_episode"][0]["end_position"]


@pytest.mark.parametrize("argv, words", [
    (["--checkpoint", SS, "--reference-slew", "task"], "'reference_slew' = 'task' needs a system with IK"),
    (["--gait", "--reference-slew", "task"], "--reference-slew applies to a --checkpoint only"),
])
def test_the_task_slew_is_refused_where_it_does_not_apply(argv, words, capsys, refused):
    assert words in refused(["eval", *argv, "--episodes", "1"])
