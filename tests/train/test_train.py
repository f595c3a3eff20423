"""Training with rsl_rl PPO end to end on CPU: run directory, checkpoints, resume,
transfer, evaluation, ONNX export and video (killed and resumed: test_fault_injection.py)."""
import csv
import json
import subprocess
import sys

import numpy as np
import pytest
import torch

from skatesim.envs.config import EnvConfig
from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.ppo.runner import SkateRunner
from skatesim.train.ppo.training import train
from skatesim.train.runs.checkpoints import CheckpointError, load_checkpoint

# One xdist worker runs these tests, so their module fixtures (trained runs) are built once.
pytestmark = pytest.mark.xdist_group("train")

SMALL = dict(num_envs=16, episode_length=100)


@pytest.fixture(scope="module")
def ss_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "ss"
    cfg = TrainConfig(env=EnvConfig(**SMALL), total_steps=4096, save_interval=2)
    train(cfg, out, quiet=True)
    return out


def test_training_writes_run_directory(ss_run):
    assert (ss_run / "config.yaml").is_file()
    rows = list(csv.DictReader(open(ss_run / "progress.csv")))
    assert len(rows) == 2 and int(rows[-1]["env_steps"]) == 4096
    assert float(rows[-1]["mean_length"]) == 100.0  # time-outs at the configured length
    assert any(p.name.startswith("events.out.tfevents") for p in (ss_run / "tb").iterdir())
    ck = sorted((ss_run / "checkpoints").glob("model_*.pt"))
    assert ck, "no checkpoint written"
    meta = load_checkpoint(ck[-1])["infos"]["skatesim"]
    assert meta["system"] == "ss" and meta["env_steps"] == 4096


def test_stored_actions_are_exactly_ternary():
    cfg = TrainConfig(env=EnvConfig(**SMALL), total_steps=512)
    runner = SkateRunner(SkateVecEnv(cfg.env), cfg, None)
    runner.learn(1)
    acts = runner.alg.storage.actions
    assert acts.numel() > 0
    assert set(torch.unique(acts).tolist()) <= {-1.0, 0.0, 1.0}


def test_train_config_repeats_a_run_exactly(ss_run, tmp_path):
    """`skatesim train --config RUN/config.yaml` repeats the run: same config, same curve (same seed, backend)."""
    out = tmp_path / "again"
    res = subprocess.run([sys.executable, "-m", "skatesim.cli", "train", "--config", str(ss_run / "config.yaml"),
                          "--quiet", "--out", str(out)], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0, res.stderr
    assert (out / "config.yaml").read_text() == (ss_run / "config.yaml").read_text()
    cols = ("env_steps", "mean_return", "mean_length")
    first = [[r[c] for c in cols] for r in csv.DictReader(open(ss_run / "progress.csv"))]
    again = [[r[c] for c in cols] for r in csv.DictReader(open(out / "progress.csv"))]
    assert again == first


def test_resuming_a_finished_run_trains_nothing_and_returns_its_summary(ss_run):
    """reproduce resumes every run of a part after a kill, finished ones included."""
    rows = (ss_run / "progress.csv").read_text()
    first = dict(list(csv.DictReader(open(ss_run / "progress.csv")))[-1])
    summary = train(None, ss_run, resume=True, quiet=True)
    assert (ss_run / "progress.csv").read_text() == rows
    assert summary.env_steps == 4096 and summary.wall_clock_s == float(first["wall_clock_s"])
    assert summary.mean_return == float(first["mean_return"])


def test_evaluation_is_reproducible(ss_run):
    from skatesim.train.evaluation.evaluate import evaluate

    a = evaluate(ss_run, episodes=3, seed=5)
    b = evaluate(ss_run, episodes=3, seed=5)
    assert a == b
    assert a["episodes"] == 3 and len(a["per_episode"]) == 3
    for key in ("mean_return", "mean_forward_speed_mps"):
        assert np.isfinite(a[key])


def test_stochastic_evaluation_does_not_depend_on_torch_global_stream(ss_run):
    # reproduce evaluates right after training in the same process: a sampled
    # policy must not inherit whatever torch's global random stream holds then
    import torch

    from skatesim.train.evaluation.evaluate import evaluate

    torch.manual_seed(1)
    a = evaluate(ss_run, episodes=2, seed=5, stochastic=True)
    torch.manual_seed(2)
    torch.rand(1000)
    state = torch.get_rng_state()
    b = evaluate(ss_run, episodes=2, seed=5, stochastic=True)
    assert torch.equal(torch.get_rng_state(), state)  # the global stream is left as it was
    assert a["per_episode"] == b["per_episode"]
    c = evaluate(ss_run, episodes=2, seed=6, stochastic=True)
    assert c["per_episode"] != a["per_episode"]  # the seed does pick the samples


def test_video_is_written_with_non_blank_frames(ss_run, tmp_path):
    import imageio.v2 as imageio

    from skatesim.train.deploy.video import play

    out = play(ss_run, video=tmp_path / "play.mp4", seconds=2.0, width=160, height=120)
    assert out["seconds"] >= 2.0
    frames = imageio.mimread(tmp_path / "play.mp4", memtest=False)
    assert len(frames) >= 100  # a frame per 20 ms control step
    assert float(np.var(np.stack(frames[::10]))) > 50.0


def test_transfer_ss_to_fscs_and_refusal_of_another_space(ss_run, tmp_path):
    ck = sorted((ss_run / "checkpoints").glob("model_*.pt"))[-1]
    # a learning rate so small that the one update moves no weight by more than 1e-9:
    # the transferred run's networks must then be the source checkpoint's
    cfg = TrainConfig(env=EnvConfig(system="fs-cs", ik_mode="cache", **SMALL), total_steps=512, init_from=str(ck),
                      ppo=PPOConfig(learning_rate=1e-12))
    summary = train(cfg, tmp_path / "transfer", quiet=True)
    assert summary.env_steps == cfg.iterations * cfg.steps_per_iteration
    got = load_checkpoint(tmp_path / "transfer" / "checkpoints" / "model_0.pt")
    meta = got["infos"]["skatesim"]
    assert meta["system"] == "fs-cs" and meta["config"]["init_from"] == str(ck)
    source = load_checkpoint(ck)
    for net in ("actor_state_dict", "critic_state_dict"):
        # the observation normaliser keeps counting on the new system's observations
        weights = [k for k in source[net] if "normalizer" not in k]
        assert weights and set(source[net]) == set(got[net])
        for k in weights:
            torch.testing.assert_close(got[net][k], source[net][k], rtol=0, atol=1e-9, msg=f"{net}[{k}]")
    bad = TrainConfig(env=EnvConfig(system="fs-js", **SMALL), total_steps=512, init_from=str(ck))
    with pytest.raises(CheckpointError, match=r"observation shape \(45,\).*action shape \(8,\).*observation shape \(69,\).*action shape \(28,\)"):
        train(bad, tmp_path / "refused", quiet=True)


@pytest.fixture(scope="module")
def annealed_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "annealed"
    cfg = TrainConfig(env=EnvConfig(**SMALL), ppo=PPOConfig(schedule="linear"), total_steps=4 * 2048, save_interval=1)
    train(cfg, out, quiet=True)
    return out


def test_linear_schedule_anneals_the_rate_update_by_update(annealed_run):
    """Baselines' anneal: update k of N runs at lr * (1 - k / N), as TensorBoard logs it."""
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    acc = EventAccumulator(str(annealed_run / "tb"))
    acc.Reload()
    rates = [e.value for e in acc.Scalars("Loss/learning_rate")]
    assert rates == pytest.approx([3e-4 * (1 - k / 4) for k in range(4)], rel=1e-6)


def test_a_resumed_annealed_run_ends_where_an_uninterrupted_one_does(annealed_run, tmp_path):
    """The rate follows the iteration, not the restart: resuming from iteration 1 gives the same weights."""
    import shutil

    out = tmp_path / "resumed"
    shutil.copytree(annealed_run, out)
    for it in (2, 3, 4):
        (out / "checkpoints" / f"model_{it}.pt").unlink(missing_ok=True)
    (out / "checkpoints" / "latest.json").write_text(json.dumps({"checkpoint": "model_1.pt", "iteration": 1}))
    train(None, out, resume=True, quiet=True)
    whole, again = (load_checkpoint(d / "checkpoints" / "model_3.pt") for d in (annealed_run, out))
    for name, t in whole["actor_state_dict"].items():
        assert torch.equal(t, again["actor_state_dict"][name]), name
    assert again["optimizer_state_dict"]["param_groups"][0]["lr"] == pytest.approx(3e-4 / 4)


def test_an_unknown_schedule_is_refused_by_name():
    with pytest.raises(ValueError, match="schedule 'cosine' is not one of fixed, adaptive, linear"):
        PPOConfig(schedule="cosine")


@pytest.fixture(scope="module")
def goal_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "goal"
    env = EnvConfig.for_task("skate-to-goal", system="ss", num_envs=16, episode_length=100)
    train(TrainConfig(env=env, total_steps=4 * 2048, save_interval=1), out, quiet=True)
    return out


def test_eval_checkpoints_evaluates_each_chosen_checkpoint_as_eval_does(goal_run, tmp_path):
    """Every 2nd checkpoint and the last; each point is `evaluate` of that checkpoint; kept cells are reused."""
    from skatesim.cli import main
    from skatesim.train.evaluation.evaluate import evaluate

    out = tmp_path / "curve"
    args = ["eval-checkpoints", "--runs", str(goal_run), "--every", "2", "--episodes", "3", "--stochastic",
            "--out", str(out), "--quiet"]
    assert main(args) == 0
    curve = json.loads((out / "curve.json").read_text())
    points = curve["runs"]["goal"]
    assert [p["iteration"] for p in points] == [0, 2, 3]  # model_3, the final save, is always included
    direct = evaluate(goal_run / "checkpoints" / "model_2.pt", episodes=3, stochastic=True)
    assert curve["metric"] == "successes" and points[1]["successes"] == direct["successes"]
    assert points[1]["mean_return"] == direct["mean_return"] and points[2]["env_steps"] == 4 * 2048
    assert (out / "curve.png").stat().st_size > 0 and "| goal |" in (out / "curve.md").read_text()
    kept = {p: p.stat().st_mtime_ns for p in (out / "cells").iterdir()}
    assert main(args) == 0  # nothing evaluated again
    assert {p: p.stat().st_mtime_ns for p in (out / "cells").iterdir()} == kept
    assert json.loads((out / "curve.json").read_text()) == curve


def test_eval_checkpoints_names_a_run_without_checkpoints(tmp_path, capsys):
    from skatesim.cli import main

    (tmp_path / "empty").mkdir()
    with pytest.raises(SystemExit) as e:
        main(["eval-checkpoints", "--runs", str(tmp_path / "empty"), "--out", str(tmp_path / "c")])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert "has no checkpoints" in err and str(tmp_path / "empty") in err


def test_eval_checkpoints_side_by_side_gives_the_same_curve(goal_run, tmp_path):
    from skatesim.train.evaluation.checkpoint_curve import CurveSettings, checkpoint_curve

    s = CurveSettings(episodes=2, stochastic=True)
    one = checkpoint_curve([goal_run], tmp_path / "one", s, start=2)
    two = checkpoint_curve([goal_run], tmp_path / "two", s, start=2, jobs=2)
    assert [p["iteration"] for p in one["runs"]["goal"]] == [2, 3] and one == two


def test_a_run_records_the_software_and_cpu_it_trained_on(ss_run):
    import mujoco

    from skatesim.train.runs.provenance import software_environment

    [entry] = json.loads((ss_run / "environment.json").read_text())
    assert entry["packages"]["mujoco"] == mujoco.__version__ and entry["packages"]["torch"] == torch.__version__
    assert entry["packages"]["rsl-rl-lib"] == "5.5.1" and entry == software_environment()


@pytest.mark.parametrize("cpuinfo, identity", [
    ("processor\t: 0\nvendor_id\t: AuthenticAMD\ncpu family\t: 25\nmodel\t\t: 17\nmodel name\t: AMD EPYC\n"
     "stepping\t: 1\nflags\t\t: fpu sse4_2 fma avx2 avx512f avx\n\nprocessor\t: 1\ncpu family\t: 23\n",
     "family 25 model 17 stepping 1; sse4_2 avx avx2 fma avx512f"),  # the first block only
    ("processor\t: 0\nFeatures\t: fp asimd sve\nCPU part\t: 0xd0c\n", "asimd sve"),  # aarch64 names no family
    ("", ""),
])
def test_the_environment_record_tells_cpus_of_one_model_name_apart(cpuinfo, identity):
    from skatesim.train.runs.provenance import cpu_identity, software_environment

    assert cpu_identity(cpuinfo) == identity
    now = software_environment()
    assert now["cpu_identity"] == cpu_identity() and now["torch_cpu_capability"] == torch.backends.cpu.get_cpu_capability()


def test_a_run_resumed_in_another_software_environment_appends_it_and_says_which_differ(tmp_path, capsys):
    out = tmp_path / "run"
    train(TrainConfig(env=EnvConfig(**SMALL), total_steps=1024, save_interval=1), out, quiet=True)
    path = out / "environment.json"
    [entry] = json.loads(path.read_text())
    path.write_text(json.dumps([{**entry, "packages": {**entry["packages"], "mujoco": "3.3.0"}}]))
    capsys.readouterr()
    train(None, out, resume=True, quiet=True)  # finished: resumes nothing, but records where it ran
    older, now = json.loads(path.read_text())
    assert older["packages"]["mujoco"] == "3.3.0" and now == entry
    assert "another software environment (mujoco differ)" in capsys.readouterr().err
    train(None, out, resume=True, quiet=True)  # the same environment again: nothing appended
    assert len(json.loads(path.read_text())) == 2


def test_an_unreadable_environment_file_is_kept_aside_and_does_not_stop_a_resume(tmp_path, capsys):
    out = tmp_path / "run"
    train(TrainConfig(env=EnvConfig(**SMALL), total_steps=512, save_interval=1), out, quiet=True)
    (out / "environment.json").write_text('[{"python": ')  # cut short
    capsys.readouterr()
    train(None, out, resume=True, quiet=True)
    assert "environment.json: unreadable (Expecting value" in capsys.readouterr().err
    assert (out / "environment.json.unreadable").read_text() == '[{"python": '
    assert len(json.loads((out / "environment.json").read_text())) == 1


@pytest.mark.parametrize("threads", [0, -1, 1.5, True])
def test_torch_threads_out_of_range_are_refused_by_name(threads):
    with pytest.raises(ValueError, match="torch_threads"):
        TrainConfig(torch_threads=threads)


def test_training_runs_on_its_configured_torch_threads_and_restores_the_count_after(tmp_path, monkeypatch):
    seen = []
    learn = SkateRunner.learn
    monkeypatch.setattr(SkateRunner, "learn", lambda self, *a, **k: (seen.append(torch.get_num_threads()),
                                                                     learn(self, *a, **k))[1])
    before = torch.get_num_threads()
    train(TrainConfig(env=EnvConfig(**SMALL), total_steps=2048, torch_threads=3), tmp_path / "r", quiet=True)
    assert seen == [3]
    assert torch.get_num_threads() == before


def test_torch_threads_do_not_change_the_trained_weights(ss_run, tmp_path):
    """ss_run trained on the default one thread; the same config on two threads ends on the same weights."""
    from skatesim.train.ppo.config_io import read_config

    cfg = read_config(ss_run / "config.yaml")
    assert cfg.torch_threads == 1
    out = tmp_path / "two"
    train(TrainConfig(**{**cfg.__dict__, "torch_threads": 2}), out, quiet=True)
    a, b = (load_checkpoint(sorted((d / "checkpoints").glob("model_*.pt"))[-1]) for d in (ss_run, out))
    for name, t in a["actor_state_dict"].items():
        assert torch.equal(t, b["actor_state_dict"][name]), name


def test_a_config_written_before_torch_threads_existed_reads_as_torch_default(ss_run, tmp_path):
    """Runs written before the setting trained on torch's default thread count in process."""
    from skatesim.train.ppo.config_io import read_config

    old = tmp_path / "config.yaml"
    old.write_text("".join(line for line in (ss_run / "config.yaml").read_text().splitlines(keepends=True)
                           if not line.startswith("torch_threads:")))
    assert "torch_threads" not in old.read_text()
    assert read_config(old).torch_threads is None


def test_evaluation_runs_the_policy_on_one_torch_thread_by_default_and_restores_the_count(ss_run, monkeypatch):
    from skatesim.train.evaluation import evaluate as evaluation

    seen = []
    run_episodes = evaluation.run_episodes
    monkeypatch.setattr(evaluation, "run_episodes", lambda *a, **k: (seen.append(torch.get_num_threads()),
                                                                     run_episodes(*a, **k))[1])
    before = torch.get_num_threads()
    torch.set_num_threads(2)
    try:
        evaluation.evaluate(ss_run, episodes=2)
        evaluation.evaluate(ss_run, episodes=2, torch_threads=None)
        assert seen == [1, 2]
        assert torch.get_num_threads() == 2
    finally:
        torch.set_num_threads(before)
