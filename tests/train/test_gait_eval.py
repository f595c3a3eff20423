"""The hand-designed gait (the paper's Fig. 5 baseline) from the command line scores exactly what
the reproduction's gait unit scores on the same terrains: `skatesim eval --gait` and
train/experiments/heldout.py's gait_unit give the same episodes, successes included."""
import json

import pytest

from skatesim.cli import main
from skatesim.terrain import load_terrain_set
from skatesim.train.experiments.presets import HELDOUT_EVAL_SEED, ReproduceConfig, goal_env_config
from skatesim.train.experiments.heldout import gait_unit, goal_terrain_set

STEPS = 300  # control steps: the gait reaches the 5 m goal in about 150 on flat ground
WARP_STEPS = 40  # Warp on the CPU: one short episode (its comparison is of the episode, not a success)


@pytest.fixture(scope="module")
def terrains(tmp_path_factory):
    # three terrains of the reproduction's held-out distribution (seed 10000, its held-out set)
    return goal_terrain_set(tmp_path_factory.mktemp("gait") / "terrains", 3, 10000)


@pytest.mark.parametrize("backend, count, steps", [("mujoco", 3, STEPS), ("pybullet", 2, STEPS),
                                                   ("warp", 1, WARP_STEPS)])
def test_cli_gait_successes_equal_the_reproductions_on_the_same_terrains(backend, count, steps, terrains, capsys):
    argv = ["eval", "--gait", "--system", "fs-cs", "--task", "skate-to-goal", "--terrains", str(terrains.parent),
            "--backend", backend, "--episodes", str(count), "--episode-length", str(steps),
            "--seed", str(HELDOUT_EVAL_SEED), "--json", "--quiet"]
    assert main(argv) == 0
    cli = json.loads(capsys.readouterr().out)
    cfg = goal_env_config(ReproduceConfig.preset("full"), backend).replace(seed=HELDOUT_EVAL_SEED,
                                                                           episode_length=steps)
    rep = gait_unit(cfg, count, load_terrain_set(terrains))
    assert cli["successes"] == rep["successes"] and cli["per_episode"] == rep["per_episode"]
    assert (cli["trained_on"], cli["evaluated_on"], cli["task"], cli["episodes"]) == (None, "fs-cs", "skate-to-goal",
                                                                                      count)
    if backend == "mujoco":  # not a 0 == 0 comparison: the gait reaches some goals and misses others
        assert 0 < cli["successes"] < count
