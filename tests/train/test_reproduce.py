"""The reproduction pipeline end to end at smoke size: its report, a resume, a report of
the parts finished so far (killed at random points: test_fault_injection.py)."""
import json
import shutil
import subprocess
import sys

import pytest

from skatesim.cli import main
from skatesim.train.evaluation.results import Results


@pytest.mark.slow  # the shared smoke reproduction: about a minute
def test_smoke_reproduction_resumes_without_redoing_finished_parts(smoke_reproduction, tmp_path):
    """A reproduction whose last part is missing (what a kill during it leaves: the fault
    injection tests kill at random points) runs only that part again."""
    out = tmp_path / "smoke"
    shutil.copytree(smoke_reproduction, out)
    (out / "parts" / "amplitude.json").unlink()
    (out / "report.md").unlink()
    runs = [p for p in out.rglob("*") if p.name in ("progress.csv", "latest.json") or p.suffix == ".pt"]
    stamp = {p: p.stat().st_mtime_ns for p in runs}
    res = subprocess.run([sys.executable, "-m", "skatesim.cli", "reproduce", "--smoke", "--out", str(out)],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    for part in ("straight", "transfer", "goal", "skates", "engines"):
        assert f"{part}: already done, skipped" in res.stderr  # progress on stderr, the report's path on stdout
    assert "amplitude: already done" not in res.stderr
    assert len(runs) > 20 and {p: p.stat().st_mtime_ns for p in runs} == stamp, "finished runs were recomputed"
    again, first = (json.loads((d / "parts" / "amplitude.json").read_text()) for d in (out, smoke_reproduction))
    assert again == first  # the same seeds: the same speeds
    report = (out / "report.md").read_text()
    assert "](amplitude_sweep.png)" in report and "| ss policy stalls on steep terrain" in report


@pytest.mark.slow  # the shared smoke reproduction: about a minute
def test_smoke_reproduction_report_has_every_part_figure_and_claim(smoke_reproduction):
    out = smoke_reproduction
    report = (out / "report.md").read_text()
    for fig in ("straight_return_vs_steps.png", "straight_length_vs_steps.png", "straight_return_vs_wallclock.png",
                "goal_end_positions.png", "skates_policy_vs_gait.png", "crossengine_matrix.png",
                "mismatch_sweep.png", "amplitude_sweep.png"):
        assert f"]({fig})" in report
        assert (out / fig).stat().st_size > 5_000
    assert "The paper's claims, measured here" in report
    results = Results.load(out)
    assert len(results.rows("matrix")) == 8  # 2 policies x 2 training engines x 2 evaluation engines
    assert len(results.rows("heldout")) == 4  # 2 goal policies x 2 engines on part 3's terrains
    assert all(r.metrics["episodes"] == 2 for r in results.rows("heldout"))
    assert len(results.rows("sweep")) == 32  # 4 policies x 2 engines x (2 frictions + 2 amplitudes)
    # part 6: the ss policy on ss and on fs-cs x 2 engines x 2 amplitudes, and its claims row
    assert sorted({(r.evaluated_on, r.metrics["system"]) for r in results.rows("amplitude")}) == [
        ("mujoco", "fs-cs"), ("mujoco", "ss"), ("pybullet", "fs-cs"), ("pybullet", "ss")]
    assert len(results.rows("amplitude")) == 8
    assert "| ss policy stalls on steep terrain" in report
    assert "held-out terrains" in report
    # part 3 trains the paper's recipe once per goal seed (smoke: 2), each evaluated on the held-out set
    from skatesim.train.report.evidence import goal_seed_rows

    seeds = goal_seed_rows(results)
    assert [s for s, _, _ in seeds] == [0, 1] and all(p["episodes"] == 2 and d is not None for _, p, d in seeds)
    assert (out / "goal" / "fs-cs_mujoco_s1" / "progress.csv").is_file()
    assert "](goal_seeds.png)" in report and "| mean +- std |" in report
    paper_goal = next(r for r in report.splitlines() if r.startswith("| skate to goal: 57 vs 23"))
    assert "seed mean" in paper_goal and "of 2 seeds beat the gait" in paper_goal
    goal_row = next(r for r in report.splitlines() if r.startswith("| policy reaches the goal in >= 85"))
    det = json.loads((out / "parts" / "goal.json").read_text())["policy_deterministic"]["successes"]
    assert f"(deterministic {det})" in goal_row


@pytest.mark.slow  # the shared smoke reproduction: about a minute
def test_report_only_reports_the_parts_finished_so_far_and_runs_nothing(smoke_reproduction, tmp_path):
    out = tmp_path / "smoke"
    shutil.copytree(smoke_reproduction, out)
    (out / "parts" / "engines.json").unlink()
    assert main(["reproduce", "--smoke", "--out", str(out), "--report-only"]) == 0
    partial = (out / "report.md").read_text()
    assert "Not finished yet" in partial and "straight_return_vs_steps.png" in partial
    assert not (out / "parts" / "engines.json").exists()
    assert not Results.load(out).has("matrix") and Results.load(out).has("training")


def test_crosscheck_reports_every_engine(capsys):
    assert main(["crosscheck", "--steps", "200", "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["engines"] == ["mujoco", "pybullet", "warp"]
    assert res["passed"], res["failures"]
    for engine in ("mujoco", "pybullet", "warp"):
        assert res["free_fall_rel_error"][engine] < 0.01
        assert abs(res["slope_acceleration"][engine]["rel_error"]) < 0.05
        assert res["terrain_height_error_m"][engine] < 0.002 + res["terrain_height_error_m"]["bound_m"]
    assert res["fk_disagreement_m"]["pybullet"] < 1e-6
    assert res["fk_disagreement_m"]["warp"] < 1e-5  # float32
    for system in ("ss", "fs-cs"):
        d = res["openloop_distance_m"][system]
        assert d["mujoco"] > 0 and d["pybullet"] > 0 and d["warp"] > 0
        assert 0.75 < d["ratio_pybullet_over_mujoco"] < 1.25
        assert 0.75 < d["ratio_warp_over_mujoco"] < 1.25


def test_claims_table_judges_from_the_numbers():
    """The 'holds?' column follows the measured values, signs included."""
    from skatesim.train.report.claims import judge_claims
    from skatesim.train.report.evidence import Evidence, TrainingStats

    def claims(final, tr):
        ev = Evidence(training={g: TrainingStats(*v) for g, v in final.items()}, transfer=tr,
                      goal_counts=(57, 23, 100), episode_length=50)
        return {v.claim: v.holds for v in judge_claims(ev, "paper")}

    row = "returns much higher in Cartesian space (ss, fs-cs) than joint space (fs-js)"
    mixed = {"ss": (5.0, 50, 1, 900), "fs-cs (table)": (-3.0, 50, 1, 700), "fs-js": (-1.0, 20, 1, 800)}
    assert claims(mixed, {})[row] == "no"  # fs-cs below fs-js though fs-js is negative
    good = {"ss": (900.0, 50, 1, 900), "fs-cs (table)": (700.0, 50, 1, 700), "fs-js": (300.0, 35, 1, 800)}
    c = claims(good, {"ss_policy_on_fscs_return_before_training": 150.0, "ss_policy_on_ss_return": 1400.0})
    assert c[row] == "yes" and c["transfer ss -> fs-cs starts well above zero, below ss on ss"] == "yes"
    assert c["fs-js episodes end early (self-collision, non-skate contact)"] == "yes"
    assert c["ss is fastest in wall-clock"] == "yes"
    odd = claims(good, {"ss_policy_on_fscs_return_before_training": 2.8, "ss_policy_on_ss_return": -2.0})
    assert odd["transfer ss -> fs-cs starts well above zero, below ss on ss"] == "above zero, not below ss on ss"


@pytest.mark.parametrize("per_seed, holds, above", [
    (((0, 70, 72), (1, 49, 74), (2, 50, 60)), "no", 1),  # one seed far above the gait, the mean below it
    (((0, 70, 72), (1, 65, 74), (2, 62, 60)), "yes", 3),
    (((0, 90, 72), (1, 40, 74), (2, 60, 60)), "yes", 1),  # mean 63.3 above 61 though 2 seeds are not
])
def test_paper_goal_claim_is_judged_on_the_seed_mean(per_seed, holds, above):
    from skatesim.train.report.claims import judge_claims
    from skatesim.train.report.evidence import Evidence

    ev = Evidence(goal_counts=(per_seed[0][1], 61, 100), goal_seed_successes=per_seed)
    [row] = [v for v in judge_claims(ev, "paper") if v.claim.startswith("skate to goal")]
    assert row.holds == holds
    assert f"{above} of 3 seeds beat the gait" in row.measured
    assert f"seed mean {sum(s for _, s, _ in per_seed) / 3:.1f}" in row.measured


def test_paper_goal_claim_of_one_seed_compares_its_count():
    from skatesim.train.report.claims import judge_claims
    from skatesim.train.report.evidence import Evidence

    [row] = [v for v in judge_claims(Evidence(goal_counts=(57, 61, 100)), "paper") if v.claim.startswith("skate to")]
    assert (row.measured, row.holds) == ("57 vs 61 of 100", "no")


def test_goal_failures_are_counted_by_how_they_end():
    from skatesim.envs.config import EnvConfig
    from skatesim.train.report.evidence import failure_breakdown

    def ep(x, y=0.0, length=1000, fell=False, success=False, closest=None):
        return {"end_position": [x, y, 0.8], "length": length, "fell": fell, "success": success,
                "closest_goal_distance": closest}

    eps = [ep(5.0, 0.05, length=240, success=True, closest=0.05), ep(7.2, closest=0.39),
           ep(6.0, fell=True, length=300, closest=0.41), ep(1.0, closest=4.0), ep(5.1, 0.6, closest=0.2)]
    cfg = EnvConfig.for_task("skate-to-goal", episode_length=1000)  # goal (5, 0), radius 0.2
    # near misses: closest approach under 2 radii (0.4 m), the circle itself never reached
    assert failure_breakdown(eps, cfg) == {"failures": 4, "fell": 1, "diverged": 0, "off_terrain": None, "timed_out": 3, "past": 2,
                                            "short": 1, "beside": 1, "near_miss": 2}  # edges not recorded: None
    edged = [{**e, "off_terrain": e["end_position"][0] > 7} for e in eps]
    assert failure_breakdown(edged, cfg)["off_terrain"] == 1
    old = [{k: v for k, v in e.items() if k != "closest_goal_distance"} for e in eps]  # recorded before it
    assert failure_breakdown(old, cfg)["near_miss"] is None


def test_goal_claims_are_judged_against_the_thresholds_in_the_claims_table():
    """The project goals use CLAIMS' thresholds: 85 of 100 meets the goal, 84 does not, and
    a run over the time limit fails it; each row's text shows its threshold."""
    from dataclasses import replace

    from skatesim.train.report.claims import CLAIMS, judge_claims
    from skatesim.train.report.evidence import Evidence

    from skatesim.train.report.evidence import PARTS

    parts = {p: 60.0 for p in PARTS}  # every part, the amplitude sweep (part 6) included

    def goals(successes, timings, claims=CLAIMS):
        ev = Evidence(goal_counts=(successes, 23, 100), engine_loss={"mujoco -> pybullet": 15.0}, timings=timings)
        return {v.claim: v.holds for v in judge_claims(ev, "goals", claims)}

    goal = "policy reaches the goal in >= 85 of 100 (stochastic, as the paper), gait far below"
    assert goals(85, parts)[goal] == "yes" and goals(84, parts)[goal] == "no"
    assert goals(85, parts)["skate-to-goal policy loses <= 15 success points in every other engine"] == "yes"
    assert goals(85, parts)["full reproduction within 90 minutes"] == "yes"
    assert goals(85, {**parts, "engines": 5401 - 240.0})["full reproduction within 90 minutes"] == "no"
    assert goals(85, {"straight": 60.0})["full reproduction within 90 minutes"] == "pending"
    stricter = tuple(replace(c, threshold=90) if c.threshold == 85 else c for c in CLAIMS)
    assert goals(85, parts, stricter)["policy reaches the goal in >= 90 of 100 (stochastic, as the paper), "
                                      "gait far below"] == "no"


def test_results_file_round_trips_records_and_config(tmp_path):
    """Records written by reproduce come back equal; config tuples come back as tuples."""
    from dataclasses import asdict

    from skatesim.train.experiments.presets import ReproduceConfig
    from skatesim.train.evaluation.results import Record

    rc = ReproduceConfig.preset("smoke")
    recs = (Record("sweep", "goal_fs-cs", "mujoco", "pybullet", "friction", 0.5, {"speed": 0.1, "success": None}),
            Record("training", "ss_s0", "mujoco", metrics={"curve": {"env_steps": [512.0, float("nan")]}}))
    Results(asdict(rc), {"straight": 1.5}, recs).save(tmp_path)
    back = Results.load(tmp_path)
    assert back.config == asdict(rc) and back.config["backends"] == ("mujoco", "pybullet")
    assert back.rows("sweep", knob="friction", evaluated_on="pybullet") == [recs[0]]
    assert back.one("training").metrics["curve"]["env_steps"][0] == 512.0


@pytest.mark.parametrize("field, value", [
    ("steps_per_update", 0), ("warp_steps_per_update", 0), ("warp_num_envs", -4096), ("jobs", True),
    ("goal_steps", 0), ("num_envs", 2.5), ("seeds", ()), ("seeds", 3), ("goal_seeds", (1, 1)),
    ("goal_terrain_seed", -1), ("backends", ("mujoco", "bullet")), ("backends", ("mujoco", "mujoco")),
    ("train_backend", "ode"), ("sweep_frictions", "1"), ("sweep_frictions", (0.0,)),
    ("sweep_amplitudes", (-0.1,)), ("name", ""), ("device", 0)])
def test_reproduce_config_refuses_a_bad_field_and_names_it(field, value):
    """A bad size fails when the config is made, naming the field: 0 is not "the default"."""
    from dataclasses import replace

    from skatesim.train.experiments.presets import ReproduceConfig

    with pytest.raises(ValueError, match=f"ReproduceConfig: field '{field}' = "):
        replace(ReproduceConfig.preset("smoke"), **{field: value})


def test_reproduce_config_presets_are_valid_and_sequences_become_tuples():
    from skatesim.train.experiments.presets import ReproduceConfig

    for name in ("smoke", "quick", "full", "gpu"):
        assert ReproduceConfig.preset(name).name == name
    rc = ReproduceConfig(seeds=[0, 1], backends=["mujoco", "warp"], sweep_frictions=[1])
    assert (rc.seeds, rc.backends, rc.sweep_frictions) == ((0, 1), ("mujoco", "warp"), (1.0,))


def test_gpu_preset_builds_valid_full_size_warp_configs(tmp_path):
    """--preset gpu: the paper's sizes and settings, parts 1-4 on Warp (cuda:0) with 4096 envs
    and the PPO batch grown with them (8 steps per env, mini-batches of the paper's 512);
    part 5's CPU engines at the paper's 64 envs and PPO. Built, not run."""
    from skatesim.train.ppo.config import PPOConfig
    from skatesim.train.experiments.presets import ReproduceConfig, goal_env_config
    from skatesim.train.experiments.reproduce import engine_jobs, straight_jobs

    rc, full = ReproduceConfig.preset("gpu"), ReproduceConfig.preset("full")
    assert (rc.straight_steps, rc.goal_steps, rc.seeds, rc.episode_length) == (
        full.straight_steps, full.goal_steps, full.seeds, full.episode_length)
    assert rc.backends == ("warp", "mujoco", "pybullet") and rc.train_backend == "warp"
    specs, names, jobs = straight_jobs(tmp_path, rc)
    assert len(jobs) == 3 * len(rc.seeds) + 2
    paper = PPOConfig()
    for (_, cfg), (system, ik, _, _) in zip(jobs, specs):
        env = cfg.env
        assert (env.backend, env.device, env.num_envs, env.episode_length) == ("warp", "cuda:0", 4096, 1000)
        assert (env.eps_y, env.eps_phi, env.eps_joint) == (0.01, 0.01, 0.01) and env.ik_mode == ik
        assert cfg.steps_per_env == 8 and cfg.ppo.steps_per_update // cfg.ppo.num_mini_batches == 512
        assert (cfg.ppo.hidden_dims, cfg.ppo.activation, cfg.ppo.num_learning_epochs, cfg.ppo.learning_rate) == (
            paper.hidden_dims, paper.activation, paper.num_learning_epochs, paper.learning_rate)
        # the same gradient steps per env step as the paper's 4 epochs x 4 mini-batches per 2048
        assert cfg.ppo.num_mini_batches / cfg.ppo.steps_per_update == paper.num_mini_batches / paper.steps_per_update
    goal = goal_env_config(rc, "warp")
    assert (goal.task, goal.terrain_amplitude, goal.num_envs, goal.device) == ("skate-to-goal", 0.1, 4096, "cuda:0")
    straight = {"runs": {n: {"run_dir": str(d)} for n, (d, _) in zip(names, jobs)}}
    policies, ejobs = engine_jobs(tmp_path, rc, straight, {"run_dir": str(tmp_path / "goal")})
    assert sorted((p[0], p[1]) for p in policies) == sorted(
        (g, b) for g in ("straight_ss", "goal_fs-cs") for b in rc.backends)
    assert len(ejobs) == 4  # warp's two policies are parts 1 and 3's runs
    for _, cfg in ejobs:
        assert cfg.env.backend in ("mujoco", "pybullet") and cfg.env.num_envs == 64 and cfg.ppo == paper


def test_gpu_preset_is_a_cli_choice_and_device_overrides_it():
    from skatesim.cli import build_parser

    args = build_parser().parse_args(["reproduce", "--preset", "gpu", "--device", "cuda:1", "--out", "x"])
    assert (args.preset, args.device) == ("gpu", "cuda:1")


def _three_engine_results():
    """Synthetic part-5 records for mujoco, pybullet and warp: 2 policies x 3 x 3 matrix cells."""
    from skatesim.train.evaluation.results import Record

    engines = ("mujoco", "pybullet", "warp")
    speed = {"mujoco": 1.0, "pybullet": 0.8, "warp": 0.9}
    recs = []
    for i, trn in enumerate(engines):
        for j, ev in enumerate(engines):
            recs.append(Record("matrix", "straight_ss", trn, ev, metrics={
                "mean_return": 10.0, "mean_forward_speed_mps": speed[ev] - 0.1 * (i != j), "success_rate": None,
                "fell_rate": 0.0}))
            recs.append(Record("matrix", "goal_fs-cs", trn, ev, metrics={
                "mean_return": 5.0, "mean_forward_speed_mps": 0.5, "success_rate": 0.9 - 0.1 * (i != j) * (j + 1),
                "fell_rate": 0.1}))
    return engines, recs


def test_three_engine_matrix_report_has_every_ordered_pair(tmp_path):
    from dataclasses import asdict

    from skatesim.train.report.evidence import engine_success_loss, engine_transfer_losses
    from skatesim.train.report.markdown import write_report
    from skatesim.train.experiments.presets import ReproduceConfig

    engines, recs = _three_engine_results()
    cfg = {**asdict(ReproduceConfig.preset("gpu")), "backends": engines}
    Results(cfg, {"engines": 1.0}, tuple(recs)).save(tmp_path)
    res = Results.load(tmp_path)
    losses = engine_transfer_losses(res, engines)
    pairs = {(r["policy"], r["trained_on"], r["evaluated_on"]) for r in losses}
    assert pairs == {(g, a, b) for g in ("goal_fs-cs", "straight_ss") for a in engines for b in engines if a != b}
    by = {(r["policy"], r["trained_on"], r["evaluated_on"]): r["loss"] for r in losses}
    assert by[("goal_fs-cs", "mujoco", "warp")] == pytest.approx(30.0)  # 90 % at home, 60 % in warp
    assert by[("straight_ss", "warp", "pybullet")] == pytest.approx(0.9 - 0.7)
    assert set(engine_success_loss(res, engines)) == {f"{a} -> {b}" for a in engines for b in engines if a != b}
    report = write_report(tmp_path).read_text()
    section = report.split("## 5.")[1].split("\n## ")[0]
    assert section.count("| straight_ss | ") == 9 + 6  # the 3 x 3 matrix rows, then 6 ordered-pair losses
    assert "| goal_fs-cs | mujoco | warp | success points | 90.00 | 60.00 | +30.00 |" in section
    assert (tmp_path / "crossengine_matrix.png").stat().st_size > 5_000
    assert "4096 environments" in report and "32768" in report  # the gpu preset's PPO batch note


@pytest.mark.parametrize("backend", ["mujoco", "pybullet", "warp"])
def test_an_episode_ended_beyond_the_height_fields_edge_is_marked_off_the_terrain(backend):
    """Spawned where the height field is not, the robot drops with nothing beneath it (upright, so
    the episode is no "fell" but a time-out far below the surface) and ends off the terrain. On a
    field around the start it stands until the time limit, on the terrain."""
    import numpy as np

    from skatesim.envs.batch import SkateBatchEnv
    from skatesim.envs.config import EnvConfig
    from skatesim.terrain import sinusoid_heightfield
    from skatesim.train.evaluation.evaluate import run_episodes

    cfg = EnvConfig.for_task("skate-to-goal", num_envs=2, episode_length=40, backend=backend, seed=0)
    hold = lambda env, obs, t: ("actions", np.zeros((env.num_envs, env.num_actions)))  # noqa: E731
    results = {}
    for where, x_range in (("far", (20.0, 24.0)), ("around the start", (-4.0, 10.0))):
        env = SkateBatchEnv(cfg, terrain=sinusoid_heightfield(0.05, seed=0, x_range=x_range, y_range=(-6.0, 6.0)))
        results[where], _ = run_episodes(env, hold)
        env.close()
    assert all(e.off_terrain is True and e.end_position[2] < -1.0 for e in results["far"])
    assert all(e.off_terrain is False and not e.fell and e.length == 40 and e.end_position[2] > 0.5
               for e in results["around the start"])
