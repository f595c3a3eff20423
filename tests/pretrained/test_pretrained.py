"""The policies shipped in the package: present, loadable everywhere a checkpoint is,
still reaching their manifests' figures with the current physics, inside the wheel."""
import json
import shutil
import subprocess
import sys
import warnings
import zipfile
from pathlib import Path

import pytest

from skatesim import pretrained
from skatesim.train.ppo.policy import load_pretrained

ROOT = Path(__file__).resolve().parents[2]
# the full run's policies: the three systems' skate-straight policies (ss is also the live
# training's reference, zero-shot on fs-cs and the amplitude sweep), the transfer, and the
# skate-to-goal policies trained in MuJoCo and in PyBullet, and the best variants of issue 18's ablation
PAPER_POLICIES = ("straight_ss_mujoco_paper", "straight_fs-cs_mujoco_paper", "straight_fs-js_mujoco_paper",
                  "transfer_ss-to-fs-cs_mujoco_paper", "goal_fs-cs_mujoco_paper", "goal_fs-cs_pybullet_paper",
                  "goal_fs-cs_mujoco_staged", "goal_fs-cs_mujoco_staged-long-averaged",
                  "goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3")
SIZE_LIMIT_BYTES = 5_000_000


def _missing(expected) -> list[str]:
    return [n for n in expected if n not in pretrained.names()]


def test_the_package_ships_every_paper_policy_under_5_mb():
    assert not _missing(PAPER_POLICIES), f"not shipped: {_missing(PAPER_POLICIES)}"
    assert pretrained.total_size_bytes() < SIZE_LIMIT_BYTES


def test_every_manifest_says_how_its_policy_was_made():
    for n in pretrained.names():
        m = pretrained.manifest(n)
        assert m["commit"] and m["env_steps"] > 0 and m["training_wall_clock_s"] > 0 and m["metrics"]
        assert (pretrained.folder(n) / "progress.csv").read_text().startswith("iteration,env_steps")


@pytest.mark.slow
@pytest.mark.parametrize("name", pretrained.names())
def test_shipped_policy_reaches_its_manifest_figures(name):
    """Each figure measured at export (seeded, deterministic episodes) measured again now must
    stay within the manifest's tolerance: speed within 10 %, goal successes of 10 within 1, both ways."""
    from skatesim.train.deploy.pretrained import check

    with warnings.catch_warnings():
        warnings.simplefilter("error", pretrained.PretrainedMismatchWarning)
        results = check(name)
    assert results
    for r in results:
        assert r.ok, r.message()


def _copy_to(tmp_path, monkeypatch, name="straight_ss_mujoco_paper") -> dict:
    shutil.copytree(pretrained.folder(name), tmp_path / name)
    monkeypatch.setattr(pretrained, "ROOT", tmp_path)
    return json.loads((tmp_path / name / "manifest.json").read_text())


def test_a_changed_robot_or_env_config_warns_naming_what_differs(tmp_path, monkeypatch):
    name = "straight_ss_mujoco_paper"
    m = _copy_to(tmp_path, monkeypatch, name)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        pretrained.checkpoint_dict(name)  # as shipped: no warning
    # as if exported by a code whose robot differed, which had a knob since removed and not yet eps_phi
    m["expects"]["robot_description_sha256"] = "0" * 64
    m["expects"]["env_config"]["old_knob"] = 1
    del m["expects"]["env_config"]["eps_phi"]
    (tmp_path / name / "manifest.json").write_text(json.dumps(m))
    with pytest.warns(pretrained.PretrainedMismatchWarning, match=r"robot description 'simple' \(sha256 000000000000 "
                      r".*env config .*eps_phi: '<absent>' -> 0\.01, old_knob: 1 -> '<absent>'"):
        pretrained.checkpoint_dict(name)


def test_pretrained_name_works_wherever_a_checkpoint_does(tmp_path):
    import torch

    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.evaluation.evaluate import evaluate
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.checkpoints import load_checkpoint

    name = "straight_ss_mujoco_paper"
    shipped = torch.load(pretrained.folder(name) / "policy.pt", weights_only=True)
    policy, env = load_pretrained(name, num_envs=1)
    actor = policy.runner.alg.actor.state_dict()
    assert all(torch.equal(actor[k], v) for k, v in shipped["actor_state_dict"].items())
    env.close()
    r = evaluate(f"pretrained:{name}", episodes=1, overrides={"episode_length": 20})
    assert r["system"] == "ss" and r["episodes"] == 1
    cfg = TrainConfig.from_dict(pretrained.manifest(name)["training_config"])
    cfg = TrainConfig(env=cfg.env.replace(system="fs-cs", num_envs=8, episode_length=20), total_steps=8,
                      init_from=f"pretrained:{name}", save_interval=1)
    train(cfg, tmp_path / "transfer", quiet=True)  # networks start from the shipped ss policy
    assert load_checkpoint(f"pretrained:{name}")["infos"]["skatesim"]["system"] == "ss"
    out = subprocess.run([sys.executable, "-m", "skatesim.cli", "export", "--checkpoint", f"pretrained:{name}",
                          "--onnx", str(tmp_path / "p.onnx")], capture_output=True, text=True)
    assert out.returncode == 0 and (tmp_path / "p.onnx").is_file(), out.stderr[-2000:]


def test_unknown_pretrained_name_is_one_line_exit_2():
    out = subprocess.run([sys.executable, "-m", "skatesim.cli", "eval", "--checkpoint", "pretrained:nope"],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "no shipped policy 'nope'" in out.stderr and "Traceback" not in out.stderr


def test_export_ships_a_finished_run_whose_figures_check(tmp_path, monkeypatch):
    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.deploy.pretrained import check, export_pretrained
    from skatesim.train.ppo.training import train

    run = tmp_path / "run"
    cfg = TrainConfig(env=EnvConfig(num_envs=8, episode_length=30), total_steps=64, save_interval=1)
    train(cfg, run, quiet=True)
    monkeypatch.setattr(pretrained, "ROOT", tmp_path / "shipped")
    m = json.loads(export_pretrained(run, "straight_ss_mujoco_tiny", commit="f" * 40).read_text())
    assert pretrained.names() == ["straight_ss_mujoco_tiny"]
    assert m["env_steps"] == cfg.steps_per_iteration and m["seed"] == 0 and m["commit"] == "f" * 40
    assert m["trained_with"] == json.loads((run / "environment.json").read_text())  # the run's software, kept
    assert m["metrics"][0]["command"].startswith("skatesim eval --checkpoint pretrained:straight_ss_mujoco_tiny")
    [r] = check("straight_ss_mujoco_tiny")
    assert r.ok and r.now == r.shipped  # same code, seeded deterministic episodes: the same figure
    (run / "environment.json").write_text("{")
    with pytest.raises(ValueError, match="environment.json: unreadable"):
        export_pretrained(run, "straight_ss_mujoco_other")
    assert "straight_ss_mujoco_other" not in pretrained.names()  # refused before anything is written


@pytest.mark.slow
def test_the_wheel_contains_the_shipped_policies(tmp_path):
    # an ordinary `pip wheel . --no-deps` (isolated build: this venv's setuptools 65 has no bdist_wheel)
    res = subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(tmp_path), str(ROOT)],
                         capture_output=True, text=True, cwd=tmp_path)
    assert res.returncode == 0, res.stderr[-3000:]
    [wheel] = tmp_path.glob("skatesim-*.whl")
    inside = set(zipfile.ZipFile(wheel).namelist())
    assert pretrained.names()
    for n in pretrained.names():
        for f in ("policy.pt", "manifest.json", "progress.csv"):
            assert f"skatesim/pretrained/{n}/{f}" in inside


def test_pretrained_list_shows_every_shipped_policy_with_its_figures(capsys):
    from skatesim.cli import main

    assert main(["pretrained", "list", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["name"] for r in rows] == pretrained.names()
    ss = next(r for r in rows if r["name"] == "straight_ss_mujoco_paper")
    assert ss["system"] == "ss" and ss["trained_in"] == "mujoco" and "mean_forward_speed_mps" in ss["metrics"]


@pytest.mark.parametrize("given", ["folder", "weights file"])
def test_a_shipped_policys_folder_or_weights_file_reads_as_its_pretrained_name(given):
    from skatesim.train.runs.checkpoints import checkpoint_path

    d = pretrained.folder("goal_fs-cs_mujoco_paper")
    assert checkpoint_path(d if given == "folder" else d / "policy.pt") == Path("pretrained:goal_fs-cs_mujoco_paper")


def test_a_shipped_policys_weights_copied_elsewhere_are_refused_naming_pretrained(tmp_path):
    copy = tmp_path / "goal_fs-cs_mujoco_paper"
    shutil.copytree(pretrained.folder("goal_fs-cs_mujoco_paper"), copy)
    out = subprocess.run([sys.executable, "-m", "skatesim.cli", "eval", "--checkpoint", str(copy / "policy.pt")],
                         capture_output=True, text=True)
    assert out.returncode == 2 and "shipped policy's weights" in out.stderr and "pretrained:NAME" in out.stderr
    assert "Traceback" not in out.stderr
