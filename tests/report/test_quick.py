"""`reproduce --quick`: every claims row names its source, and a claim its numbers cannot
decide is marked undecided instead of "no"."""
import pytest

from skatesim import pretrained
from skatesim.train.experiments import quick as Q
from skatesim.train.report.quick import UNDECIDED, proportions_differ, separated


def test_two_standard_errors_decide_or_leave_undecided():
    assert separated(1.0, 0.1, 10, 0.5, 0.1, 10) == "greater"
    assert separated(0.5, 0.1, 10, 1.0, 0.1, 10) == "smaller"
    assert separated(1.0, 0.5, 3, 0.8, 0.5, 3) == "undecided"  # 0.2 apart, margin 1.645 x 0.5
    assert proportions_differ(74, 100, 61, 100) == "greater"  # the full run's 74 vs 61: 1.96 se apart
    assert proportions_differ(70, 100, 61, 100) == "undecided"  # 1.34 se
    assert proportions_differ(0, 4, 4, 4) == "undecided"  # the old quick preset judged 0 vs 4 of 10 "no"
    assert proportions_differ(2, 10, 9, 10) == "smaller"


def _evaluated(successes: list[bool]) -> dict:
    return {"episodes": len(successes), "successes": sum(successes), "per_episode": [{"success": s} for s in successes]}


def test_cross_engine_matrix_pairs_each_policy_on_the_same_terrains():
    """Each shipped goal policy's loss away from home, on the first n terrains both engines ran."""
    from skatesim.train.report.quick import cross_engine_matrix, engine_verdict

    R = {"goal_policy_mujoco": _evaluated([True] * 25 + [False] * 5 + [True] * 70),  # 100 terrains; 25/30 first
         "goal_policy_pybullet": _evaluated([True] * 22 + [False] * 8),
         "goal_pybullet_policy_pybullet": _evaluated([True] * 24 + [False] * 6),
         "goal_pybullet_policy_mujoco": _evaluated([True] * 12 + [False] * 18)}
    mj, pb = cross_engine_matrix(R)
    assert (mj["trained"], mj["episodes"], mj["mujoco"], mj["pybullet"]) == ("mujoco", 30, 25, 22)
    assert mj["loss"] == pytest.approx(10.0) and pb["loss"] == pytest.approx(40.0)
    assert (pb["trained"], pb["mujoco"], pb["pybullet"]) == ("pybullet", 12, 24)
    assert engine_verdict([pb]) == "no"  # 40 points lost, well past 15 + 1.645 se
    assert engine_verdict([mj]) == UNDECIDED  # 10 +- 15: cannot say it is within 15
    assert engine_verdict([mj, pb]) == "no"  # one decided failure is enough
    assert len(cross_engine_matrix({k: v for k, v in R.items() if "pybullet_policy" not in k})) == 1


@pytest.fixture(scope="module")
def tiny_shipped(tmp_path_factory):
    """Six tiny policies of the shipped names and kinds, exported into a folder of their own."""
    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import PPOConfig, TrainConfig
    from skatesim.train.deploy.pretrained import export_pretrained
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import latest_checkpoint

    root = tmp_path_factory.mktemp("shipped")
    mp = pytest.MonkeyPatch()
    mp.setenv("SKATESIM_PRETRAINED_DIR", str(root))  # the spawned workers read it
    mp.setattr(pretrained, "ROOT", root)
    base = dict(num_envs=4, episode_length=20, num_threads=1)
    runs = root.parent / "runs"
    for name, env, init in ((Q.SS, EnvConfig(system="ss", **base), None),
                            (Q.FSCS, EnvConfig(system="fs-cs", **base), None),
                            (Q.FSJS, EnvConfig(system="fs-js", **base), None),
                            (Q.TRANSFER, EnvConfig(system="fs-cs", **base), "ss"),
                            (Q.GOAL, EnvConfig.for_task("skate-to-goal", system="fs-cs", **base), None),
                            (Q.GOAL_PYBULLET, EnvConfig.for_task("skate-to-goal", system="fs-cs", backend="pybullet",
                                                                 **base), None)):
        init_from = str(latest_checkpoint(runs / Q.SS)) if init else None
        # one update each; the quick pipeline trains ss again with the shipped ss's PPO settings
        # (2048 per update), the others' 128 (32 steps per env) complete 20-step episodes too
        ppo = PPOConfig() if name == Q.SS else PPOConfig(steps_per_update=128)
        train(TrainConfig(env=env, ppo=ppo, total_steps=64, save_interval=1, init_from=init_from), runs / name,
              quiet=True)
        export_pretrained(runs / name, name, commit="0" * 40)
    yield root
    mp.undo()


@pytest.mark.slow
def test_quick_report_rows_name_their_source_and_undecided_is_not_no(tiny_shipped, tmp_path):
    from skatesim.train.report.quick import write_quick_report

    qc = Q.QuickConfig(ss_steps=2048, speed_episodes=1, straight_episodes=2, goal_terrains=2, engine_terrains=1,
                       amplitudes=(0.0, 0.25), amplitude_episodes=2, timing_iterations=2)
    results, walls = Q.run_quick(tmp_path, qc)
    assert set(results) == {t[0] for t in Q.tasks()}
    text = write_quick_report(tmp_path, qc, results, walls).read_text()
    rows = text.split("## The paper's claims, measured here")[1].strip().splitlines()[2:]
    rows = [r for r in rows if r.startswith("|")]
    assert len(rows) == 9
    sources = (Q.TRAINED_NOW, Q.SHIPPED, "curve from the full run of ")
    for r in rows:
        claim, measured, source, holds = [c.strip() for c in r.strip("|").split("|")]
        assert any(s in source for s in sources), r
        assert holds in ("yes", "no") or holds.startswith("undecided"), r
    goal = next(r for r in rows if r.startswith("| skate to goal"))
    assert goal.rstrip(" |").endswith(UNDECIDED)  # 2 terrains cannot decide 57 vs 23
    again, _ = Q.run_quick(tmp_path, qc)  # every task saved: nothing recomputed
    assert again == results
