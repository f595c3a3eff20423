"""The `skatesim` command: flags applied or refused by name, --set overrides, strict
JSON, help, version, progress on stderr, the viewer's headless path."""
import json
import os
import subprocess
import sys

import numpy as np
import pytest
import yaml

from skatesim.cli import build_parser, main

# one iteration of 8 envs x 8 steps: a run in a few seconds
TINY = ["--num-envs", "8", "--set", "ppo.steps_per_update=64", "--set", "env.episode_length=20",
        "--save-interval", "1", "--quiet"]


def _strict_json(text: str):
    def refuse(name):
        raise AssertionError(f"not strict JSON: {name}")
    return json.loads(text, parse_constant=refuse)


def _run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


def _exit(argv, capsys) -> tuple[int, str]:
    with pytest.raises(SystemExit) as e:
        main(argv)
    return e.value.code, capsys.readouterr().err


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cli") / "run"
    assert main(["train", *TINY, "--steps", "64", "--out", str(out)]) == 0
    return out


def test_train_summary_is_strict_json_with_success_rate(run_dir, tmp_path, capsys):
    rc, out, _ = _run(["train", *TINY, "--steps", "64", "--out", str(tmp_path / "r")], capsys)
    summary = _strict_json(out)
    assert rc == 0 and "success_rate" in summary and summary["success_rate"] is None
    assert summary["env_steps"] == 64


def test_config_with_steps_and_seed_applies_them_and_records_them(run_dir, tmp_path, capsys):
    out = tmp_path / "again"
    rc, _, _ = _run(["train", "--config", str(run_dir / "config.yaml"), "--steps", "128", "--seed", "7",
                     "--set", "ppo.learning_rate=1e-3", "--quiet", "--out", str(out)], capsys)
    saved = yaml.safe_load((out / "config.yaml").read_text())
    assert rc == 0 and saved["total_steps"] == 128 and saved["seed"] == 7
    assert saved["ppo"]["learning_rate"] == 1e-3 and saved["env"]["num_envs"] == 8  # the rest from the config
    assert len((out / "progress.csv").read_text().splitlines()) == 1 + 2


def test_resume_with_steps_extends_a_finished_run_and_refuses_other_flags(tmp_path, capsys):
    out = tmp_path / "ext"
    assert main(["train", *TINY, "--steps", "64", "--out", str(out)]) == 0
    capsys.readouterr()
    rc, stdout, err = _run(["train", "--resume", "--steps", "192", "--quiet", "--out", str(out)], capsys)
    assert rc == 0 and _strict_json(stdout)["env_steps"] == 192
    assert yaml.safe_load((out / "config.yaml").read_text())["total_steps"] == 192
    assert len((out / "progress.csv").read_text().splitlines()) == 1 + 3
    code, err = _exit(["train", "--resume", "--seed", "3", "--num-envs", "4", "--out", str(out)], capsys)
    assert code == 2 and "--num-envs, --seed" in err and len(err.strip().splitlines()) == 1


@pytest.mark.parametrize("assignment, named", [
    ("ppo.gamma=2", "gamma"), ("env.bogus=1", "'bogus'"), ("env.num_envs=1.5", "env.num_envs"),
    ("nosection.x=1", "'nosection'"), ("ppo.learning_rate", "section.field=value")])
def test_set_is_validated_and_names_the_field(assignment, named, tmp_path, capsys):
    code, err = _exit(["train", "--set", assignment, "--out", str(tmp_path / "bad")], capsys)
    assert code == 2 and named in err and len(err.strip().splitlines()) == 1, err
    assert not (tmp_path / "bad").exists()


def test_steps_below_one_iteration_says_how_many_will_run(tmp_path, capsys):
    rc, _, err = _run(["train", *TINY, "--steps", "10", "--out", str(tmp_path / "short")], capsys)
    assert rc == 0 and "64 steps will run" in err


def test_eval_accepts_the_checkpoints_folder_strict_json_and_progress(run_dir, capsys):
    rc, out, err = _run(["eval", "--checkpoint", str(run_dir / "checkpoints"), "--episodes", "2", "--json"], capsys)
    res = _strict_json(out)
    assert rc == 0 and res["episodes"] == 2 and res["success_rate"] is None
    train_keys = set(_strict_json(json.dumps({"success_rate": None, "mean_return": 0, "mean_length": 0,
                                              "fell_rate": 0})))
    assert train_keys <= set(res)  # the quantities train reports, under the same keys
    assert "[eval] 2/2 episodes" in err and "ETA" in err
    rc, _, err = _run(["eval", "--checkpoint", str(run_dir), "--episodes", "1", "--quiet"], capsys)
    assert rc == 0 and err == ""


def test_export_prints_names_and_shapes_and_no_third_party_warnings(run_dir, tmp_path):
    res = subprocess.run([sys.executable, "-m", "skatesim", "export", "--checkpoint", str(run_dir),
                          "--onnx", str(tmp_path / "p.onnx"), "--action-convention", "gymnasium"],
                         capture_output=True, text=True, timeout=600)
    assert res.returncode == 0, res.stderr
    assert "input obs: float32 [batch, 45]" in res.stdout and "output actions: int64 [batch, 8]" in res.stdout
    assert [ln for ln in res.stderr.splitlines() if not ln.startswith("[export]")] == [], res.stderr


def test_play_offers_fs_js_and_shows_progress(tmp_path, capsys):
    rc, out, err = _run(["play", "--system", "fs-js", "--seconds", "0.1", "--video", str(tmp_path / "g.mp4")],
                        capsys)
    assert rc == 0 and _strict_json(out)["frames"] == 5 and "[play] 5/5 frames" in err


def test_every_subcommand_help_has_a_description_and_defaults(capsys):
    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    pending = [([name], p) for name, p in sub.choices.items()]
    while pending:
        path, p = pending.pop()
        nested = [a for a in p._actions if a.__class__.__name__ == "_SubParsersAction"]
        if nested:
            pending += [(path + [n], c) for n, c in nested[0].choices.items()]
            continue
        text = p.format_help()
        assert p.description, path
        for a in p._actions:
            if a.option_strings and a.dest != "help":
                assert "default" in (a.help or "") or "(default:" in text.split(a.option_strings[-1], 1)[1], (path, a.dest)
    res = subprocess.run([sys.executable, "-m", "skatesim", "--version"], capture_output=True, text=True)
    assert res.returncode == 0 and res.stdout.startswith("skatesim ")


def test_train_help_names_every_recipe():
    from skatesim.train.experiments.recipes import RECIPES

    sub = next(a for a in build_parser()._actions if a.__class__.__name__ == "_SubParsersAction")
    [recipe] = [a for a in sub.choices["train"]._actions if a.dest == "recipe"]
    assert recipe.help.split(": ", 1)[1].removesuffix(" (default: %(default)s)").split(", ") == list(RECIPES)


def test_view_without_a_display_exits_with_one_line(run_dir):
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    res = subprocess.run([sys.executable, "-m", "skatesim", "view", "--checkpoint", str(run_dir)],
                         capture_output=True, text=True, env=env, timeout=300)
    assert res.returncode == 1 and len(res.stderr.strip().splitlines()) == 1 and "no display" in res.stderr


@pytest.mark.parametrize("task, logged", [("skate-straight", False), ("skate-to-goal", True)])
def test_episode_success_is_logged_only_where_the_task_has_success(task, logged):
    import torch

    from skatesim.envs.config import EnvConfig
    from skatesim.envs.vec_env import SkateVecEnv

    env = SkateVecEnv(EnvConfig.for_task(task, num_envs=2, episode_length=2))
    for _ in range(2):
        _, _, dones, extras = env.step(torch.zeros(2, env.num_actions))
    assert dones.all() and ("episode_success" in extras["log"]) == logged
    env.close()
