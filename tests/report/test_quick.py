"""`reproduce --quick`: a preset of `reproduce` on the job runner, typed records in results.json,
judged by the one claims table; every row names its source, the live row is decided (yes or
no) on both seeds by the criterion the report states first, and a claim its numbers cannot
decide is marked undecided instead of "no"."""
import json
from dataclasses import replace

import pytest

from skatesim import pretrained
from skatesim.train.evaluation.results import Record, Results, shape_problems
from skatesim.train.experiments import quick as Q
from skatesim.train.experiments.presets import QuickConfig, ReproduceConfig
from skatesim.train.jobs.units import JobRunner
from skatesim.train.report.claims import CLAIMS, LIVE_CLAIM, judge_quick
from skatesim.train.report.quick_evidence import QuickEvidence, cross_engine_matrix, engine_verdict
from skatesim.train.report.significance import UNDECIDED, proportions_differ, separated

# One xdist worker runs these tests, so their module fixtures (a quick reproduction) are built once.
pytestmark = pytest.mark.xdist_group("quick")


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
    goal = {(Q.GOAL, "mujoco"): _evaluated([True] * 25 + [False] * 5 + [True] * 70),  # 100 terrains; 25/30 first
            (Q.GOAL, "pybullet"): _evaluated([True] * 22 + [False] * 8),
            (Q.GOAL_PYBULLET, "pybullet"): _evaluated([True] * 24 + [False] * 6),
            (Q.GOAL_PYBULLET, "mujoco"): _evaluated([True] * 12 + [False] * 18)}
    mj, pb = cross_engine_matrix(goal)
    assert (mj["trained"], mj["episodes"], mj["mujoco"], mj["pybullet"]) == ("mujoco", 30, 25, 22)
    assert mj["loss"] == pytest.approx(10.0) and pb["loss"] == pytest.approx(40.0)
    assert (pb["trained"], pb["mujoco"], pb["pybullet"]) == ("pybullet", 12, 24)
    assert engine_verdict([pb]) == "no"  # 40 points lost, well past 15 + 1.645 se
    assert engine_verdict([mj]) == UNDECIDED  # 10 +- 15: cannot say it is within 15
    assert engine_verdict([mj, pb]) == "no"  # one decided failure is enough
    assert len(cross_engine_matrix({k: v for k, v in goal.items() if k[0] == Q.GOAL})) == 1


def _live(seed: int, speeds: list[float], cap: int = 61_440) -> dict:
    checks = [{"iteration": 10 * (k + 1) - 1, "env_steps": 20_480 * (k + 1), "wall_clock_s": 12.0 * (k + 1),
               "speed": s, "speed_std": 0.0, "episodes": 2} for k, s in enumerate(speeds)]
    return {"seed": seed, "checks": checks, "cap_steps": cap}


@pytest.mark.parametrize("seeds, holds", [
    ([[0.2, 1.1], [0.3, 0.6, 1.4]], "yes"),  # both reach 1 m/s: yes
    ([[0.2, 1.1], [0.3, 0.6, 0.9]], "no"),  # seed 1 ran to the cap below it: no, never undecided
    ([[0.4, 0.5, 0.7], [0.3, 0.6, 0.9]], "no"),
    ([[0.2, 1.1]], "pending: 1 of 2 seeds finished"),  # a seed still training decides nothing yet
])
def test_live_row_is_yes_only_if_every_seed_meets_the_criterion(seeds, holds):
    qe = QuickEvidence(live=tuple(_live(k, s) for k, s in enumerate(seeds)), live_gait={"speed": 1.96},
                       live_expected=2)
    [row] = [v for v in judge_quick(qe) if v.claim == LIVE_CLAIM.label]
    assert (row.holds, row.source) == (holds, Q.TRAINED_NOW)
    assert "seed 0: 1.10 m/s at 40,960 steps (0.4 min of training)" in row.measured or holds == "no"
    assert "open-loop gait 1.96 m/s" in row.measured


def test_claims_texts_are_defined_once():
    """The quick rows are CLAIMS' rows: no claim text of its own in the quick modules."""
    import inspect

    from skatesim.train.report import quick as report_quick
    from skatesim.train.report import quick_evidence

    quick_rows = [c for c in CLAIMS if c.quick is not None]
    assert len(quick_rows) == 9
    for module in (report_quick, quick_evidence, Q):
        source = inspect.getsource(module)
        for c in CLAIMS:
            assert c.text not in source, (module.__name__, c.text)


def test_a_check_at_the_target_stops_the_training_before_it_starts(tmp_path):
    """A run whose kept speed checks already reached the target trains no further."""
    run = tmp_path / "s0"
    run.mkdir()
    (run / "checks.json").write_text(json.dumps([{"iteration": 9, "env_steps": 20_480, "speed": 1.2}]))
    qc = QuickConfig(live_target_speed=1.0)
    checks = Q.train_to_target(run, Q.live_config(qc, 0), qc, "test")
    assert [c["speed"] for c in checks] == [1.2] and not (run / "config.yaml").exists()


@pytest.fixture(scope="module")
def tiny_shipped(tmp_path_factory):
    """Six tiny policies of the shipped names and kinds, exported into a folder of their own."""
    from skatesim.envs.config import EnvConfig
    from skatesim.train.deploy.pretrained import export_pretrained
    from skatesim.train.ppo.config import PPOConfig, TrainConfig
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import latest_checkpoint

    root = tmp_path_factory.mktemp("shipped")
    mp = pytest.MonkeyPatch()
    mp.setenv("SKATESIM_PRETRAINED_DIR", str(root))  # Ray's workers would read it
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
        # one update of 128 steps each (32 per env): 20-step episodes finish
        train(TrainConfig(env=env, ppo=PPOConfig(steps_per_update=128), total_steps=64, save_interval=1,
                          init_from=init_from), runs / name, quiet=True)
        export_pretrained(runs / name, name, commit="0" * 40)
    yield root
    mp.undo()


# a quick preset small enough for a test: 2 live seeds of at most 2 iterations of 128 steps
# against an unreachable 50 m/s (so both run to the cap and the row reads "no")
TINY = QuickConfig(live_target_speed=50.0, live_cap_steps=256, live_check_iterations=1, live_steps_per_update=128,
                   speed_episodes=1, straight_episodes=2, goal_terrains=2, engine_terrains=1, amplitudes=(0.0, 0.25),
                   amplitude_episodes=2, timing_iterations=2)


@pytest.mark.slow
def test_quick_preset_runs_on_the_job_runner_into_results_and_the_one_claims_table(tiny_shipped, tmp_path, capsys):
    from skatesim.train.report.quick import write_quick_report

    rc = replace(ReproduceConfig.preset("quick"), quick=TINY, jobs=1)
    with JobRunner(in_process=True) as runner:
        results = Q.run_quick(tmp_path, rc, runner)
    err = capsys.readouterr()
    assert "quick: tasks 14/14, ETA" in err.err and "[quick ss s1] 256 steps" in err.err
    assert err.out == ""  # progress goes to stderr only
    assert Results.load(tmp_path) == results and all(isinstance(r, Record) for r in results.records)
    assert [p for r in results.records for p in shape_problems(r)] == []  # each kind's metrics as typed
    assert set(results.timings) == {t.name for t in Q.tasks(TINY)}
    live = results.rows("live")
    assert [(r.value, r.metrics["met"], [c["env_steps"] for c in r.metrics["checks"]]) for r in live] == [
        (0, False, [128, 256]), (1, False, [128, 256])]  # a check per iteration, up to the cap
    text = write_quick_report(tmp_path).read_text()
    section, claims = text.split("## 1. A skating policy in minutes")[1].split("## The paper's claims, measured here")
    assert section.index("**Criterion, fixed before the run:**") < section.index("| seed | checkpoint")
    assert "to the digit" not in text and "is differs" not in text
    rows = [r for r in claims.strip().splitlines()[2:] if r.startswith("|")]
    assert len(rows) == 9
    sources = (Q.TRAINED_NOW, Q.SHIPPED, "curve from the full run of ")
    for r in rows:
        claim, measured, source, holds = [c.strip() for c in r.strip("|").split("|")]
        assert any(s in source for s in sources), r
        assert holds in ("yes", "no") or holds.startswith("undecided"), r
    assert rows[0].startswith(f"| {LIVE_CLAIM.label} |") and rows[0].rstrip(" |").endswith("no")
    goal = next(r for r in rows if r.startswith("| skate to goal"))
    assert goal.rstrip(" |").endswith(UNDECIDED)  # 2 terrains cannot decide 57 vs 23
    with JobRunner(in_process=True) as runner:
        again = Q.run_quick(tmp_path, rc, runner)  # every task saved: nothing recomputed
    assert again == results and "tasks" not in capsys.readouterr().err


def test_reproduce_quick_is_the_quick_preset_of_reproduce(tmp_path, capsys):
    """`reproduce(preset="quick")` runs ReproduceConfig.preset("quick")'s QuickConfig through the
    quick pipeline: its config in results.json and reproduce_config.json; --report-only runs nothing."""
    from skatesim.train.experiments.reproduce import reproduce

    path = reproduce(tmp_path, "quick", report_only=True, jobs=1)
    saved = Results.load(tmp_path).config
    assert saved["name"] == "quick" and saved["quick"]["live_seeds"] == (0, 1)
    assert json.loads((tmp_path / "reproduce_config.json").read_text())["quick"]["live_cap_steps"] == QuickConfig().live_cap_steps
    assert ReproduceConfig(**Results.load(tmp_path).config).quick == QuickConfig()
    text = path.read_text()
    assert "**Criterion, fixed before the run:**" in text and "Not finished yet" in text
    assert capsys.readouterr().out == ""  # the report's path is the CLI's to print
    with pytest.raises(ValueError, match="holds a 'quick' reproduction"):
        reproduce(tmp_path, "smoke", report_only=True)
