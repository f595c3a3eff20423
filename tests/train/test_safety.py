"""Nothing lost, nothing silently wrong (#14): one test per item of the fault
probe (locking, the divergence guard, exact resume, configs, checkpoints, bad
input, disk errors), plus the single validation module and the rsl_rl
extension points (#13 items 5 and 6). The kill-at-random-points runs are in
test_fault_injection.py."""
import contextlib
import csv
import errno
import io
import json
import os
import shutil
import subprocess
import sys
import textwrap
from types import SimpleNamespace

import numpy as np
import pytest
import torch
import yaml

from skatesim.description import DescriptionError, Terrain
from skatesim.envs.batch import SkateBatchEnv
from skatesim.envs.config import EnvConfig
from skatesim.envs.vec_env import SkateVecEnv
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.runs.rundir import RunDirLocked, atomic_write_bytes, hold_run_dir
from skatesim.train.ppo.logger import SkateLogger
from skatesim.train.ppo.runner import SkateRunner
from skatesim.train.ppo.training import train
from skatesim.train.runs.checkpoints import CheckpointError, load_checkpoint
from skatesim.train.ppo.config_io import ConfigError, read_config, write_config

# 64 env steps per iteration, episodes of 20 control steps: iterations take a second
TINY = TrainConfig(env=EnvConfig(num_envs=4, episode_length=20), ppo=PPOConfig(steps_per_update=64),
                   total_steps=64 * 4, save_interval=1)
TIMING = ("wall_clock_s", "steps_per_s")


def cli(*args, timeout=None):
    """``skatesim ARGS`` in this process (a subprocess would spend most of its
    time importing torch): exit status, stdout and stderr. An uncaught
    exception propagates, so a traceback fails the test."""
    from skatesim.cli import main

    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main([str(a) for a in args])
        except SystemExit as e:
            code = e.code
    return SimpleNamespace(returncode=code, stdout=out.getvalue(), stderr=err.getvalue())


def one_line_error(res, *names):
    """Exit 2, no traceback, the last stderr line names each of ``names``."""
    assert res.returncode == 2, (res.returncode, res.stderr[-2000:])
    assert "Traceback" not in res.stderr, res.stderr
    line = res.stderr.strip().splitlines()[-1]
    for n in names:
        assert str(n) in line, line
    return line


@pytest.fixture(scope="module")
def tiny_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("tiny") / "run"
    train(TINY, out, quiet=True)
    return out


def rows(run):
    return list(csv.DictReader(open(run / "progress.csv")))


def without_timing(rs):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rs]


# -- 1: one process per run directory ---------------------------------------------
HOLDER = textwrap.dedent("""
    import sys, time
    from skatesim.train.runs.rundir import hold_run_dir
    with hold_run_dir(sys.argv[1]):
        print("held", flush=True)
        time.sleep(120)
""")


@pytest.mark.parametrize("command", [["train", "--steps", "64", "--num-envs", "4"], ["reproduce", "--smoke"]])
def test_1_second_process_on_a_held_directory_exits_2_naming_the_holder(tmp_path, command):
    out = tmp_path / "held"
    holder = subprocess.Popen([sys.executable, "-c", HOLDER, str(out)], stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "held"
        res = cli(*command, "--out", out, timeout=120)
        one_line_error(res, f"in use by process {holder.pid}", str(out))
        assert not (out / "config.yaml").exists() and not (out / "reproduce_config.json").exists()
    finally:
        holder.kill()
        holder.wait()
    with hold_run_dir(out):  # the OS released the dead holder's lock
        with pytest.raises(RunDirLocked, match=f"process {os.getpid()}"):
            with hold_run_dir(out):
                pass


# -- 2: the divergence guard sees MuJoCo's own resets ------------------------------
@pytest.mark.parametrize("fault", ["base_lin_vel", "joint_vel"])
def test_2_same_injected_fault_same_count_and_reward_in_both_engines(fault, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo appends its warning to ./MUJOCO_LOG.TXT
    seen = {}
    for backend in ("mujoco", "pybullet"):
        env = SkateBatchEnv(EnvConfig(num_envs=3, backend=backend, num_threads=1 if backend == "mujoco" else None))
        env.step(np.zeros((3, env.num_actions), dtype=int))
        s = env.sim.state()
        width = 3 if fault == "base_lin_vel" else s.joint_vel.shape[1]
        huge = np.zeros((3, width))
        huge[1] = 1e200  # env 1 only
        env.sim.reset(None, base_pos=s.base_pos, base_quat=s.base_quat, joint_pos=s.joint_pos, **{fault: huge})
        _, reward, terminated, _, info = env.step(np.zeros((3, env.num_actions), dtype=int))
        seen[backend] = (info["diverged"].tolist(), env.divergence_count, reward[1], bool(terminated[1]))
        if backend == "mujoco":  # MuJoCo's own counter says why
            assert env.sim._engine_warnings[1].get("mjWARN_BADQVEL", 0) >= 1
        env.close()
    assert seen["mujoco"] == seen["pybullet"] == ([False, True, False], 1, 0.0, True)


# -- 3: --resume continues the uninterrupted run ------------------------------------
def _rewind(run, to_it: int) -> None:
    """The run as a kill right after checkpoint ``to_it`` leaves it."""
    ck = run / "checkpoints"
    for p in ck.glob("model_*.pt"):
        if int(p.stem.split("_")[1]) > to_it:
            p.unlink()
    (ck / "latest.json").write_text(json.dumps({"checkpoint": f"model_{to_it}.pt", "iteration": to_it}))
    with open(run / "progress.csv", "a") as f:
        f.write("99,123")  # and a row the kill cut short


def test_3_resumed_run_equals_the_uninterrupted_one_mujoco(tiny_run, tmp_path):
    run = tmp_path / "resumed"
    shutil.copytree(tiny_run, run)
    _rewind(run, 1)
    train(None, run, resume=True, quiet=True)
    a, b = rows(tiny_run), rows(run)
    assert [r["iteration"] for r in b] == ["0", "1", "2", "3"]
    assert without_timing(a) == without_timing(b)
    assert float(b[-1]["mean_return"]) == float(a[-1]["mean_return"])  # finite, the same
    ka, kb = (load_checkpoint(r / "checkpoints" / "model_3.pt") for r in (tiny_run, run))
    for name, t in ka["actor_state_dict"].items():
        assert torch.equal(t, kb["actor_state_dict"][name]), name


def test_3_resumed_run_follows_the_uninterrupted_one_pybullet(tmp_path):
    """PyBullet restores positions and velocities exactly but not its contact
    solver's warm start, so the continuation is not bit-exact: the curve after
    the resume must stay within 0.1 % of the uninterrupted run's returns over
    the two iterations after it (measured: 1e-13 relative)."""
    cfg = TINY.__class__(**{**TINY.__dict__, "env": TINY.env.replace(backend="pybullet")})
    a, b = tmp_path / "a", tmp_path / "b"
    train(cfg, a, quiet=True)
    shutil.copytree(a, b)
    _rewind(b, 1)
    train(None, b, resume=True, quiet=True)
    ra, rb = rows(a), rows(b)
    assert [r["iteration"] for r in rb] == ["0", "1", "2", "3"]
    assert without_timing(ra[:2]) == without_timing(rb[:2])
    for x, y in zip(ra[2:], rb[2:]):
        assert x["env_steps"] == y["env_steps"]
        assert float(y["mean_return"]) == pytest.approx(float(x["mean_return"]), rel=1e-3, abs=1e-6)


# -- 4 and 11: config.yaml ----------------------------------------------------------
def _config_text(tmp_path, edit) -> str:
    p = tmp_path / "config.yaml"
    write_config(TINY, p)
    d = yaml.safe_load(p.read_text())
    edit(d)
    return yaml.safe_dump(d)


@pytest.mark.parametrize("case, text, names", [
    ("missing", lambda t: _config_text(t, lambda d: d["env"].pop("num_envs")), ["missing key 'env.num_envs'"]),
    ("unknown", lambda t: _config_text(t, lambda d: d.update(lr=1)), ["unknown key 'lr'"]),
    ("bad value", lambda t: _config_text(t, lambda d: d["env"].update(num_envs="x")), ["'num_envs'"]),
    ("bad yaml", lambda t: "env: [unclosed\n", ["not valid YAML"]),
    ("empty", lambda t: "", ["is empty"]),
    ("list", lambda t: "- 1\n- 2\n", ["must be a mapping"]),
])
def test_4_11_bad_config_yaml_is_one_line_naming_file_and_key(tmp_path, case, text, names):
    cfg = tmp_path / "bad.yaml"
    cfg.write_text(text(tmp_path))
    with pytest.raises(ConfigError):
        read_config(cfg)
    res = cli("train", "--config", cfg, "--out", tmp_path / "run", timeout=120)
    one_line_error(res, str(cfg), *names)
    run = tmp_path / "resumed"  # the same through --resume, and the file is left as it was
    run.mkdir()
    shutil.copy(cfg, run / "config.yaml")
    one_line_error(cli("train", "--resume", "--out", run, timeout=120), "config.yaml", *names)
    assert (run / "config.yaml").read_text() == cfg.read_text()


# -- 5: checkpoints with NaN weights, episodes vs terrains ---------------------------
def _forged(tiny_run, tmp_path, edit, name="forged.pt"):
    ck = torch.load(tiny_run / "checkpoints" / "model_3.pt", weights_only=True)
    ck = edit(ck)
    path = tmp_path / name
    torch.save(ck, path)
    return path


def test_5_nan_weights_are_refused_naming_the_tensor(tiny_run, tmp_path):
    def poison(ck):
        name = next(iter(ck["actor_state_dict"]))
        ck["actor_state_dict"][name][0] = float("nan")
        return ck
    path = _forged(tiny_run, tmp_path, poison)
    name = next(iter(torch.load(path, weights_only=True)["actor_state_dict"]))
    with pytest.raises(CheckpointError, match=f"actor_state_dict.{name}.*NaN"):
        load_checkpoint(path)
    one_line_error(cli("eval", "--checkpoint", path, "--episodes", 1, timeout=120), str(path), name)


def test_5_more_episodes_than_terrains_cycles_and_says_so(tmp_path):
    from skatesim.terrain import generate_terrain_set
    from skatesim.train.evaluation.evaluate import evaluation_configs

    index = generate_terrain_set(tmp_path / "set", 3, 0, spacing=0.5)
    cfg = EnvConfig.for_task("skate-to-goal", system="ss")
    configs = evaluation_configs(cfg, 7, index)
    assert len(configs) == 7
    assert [c.seed for c, _ in configs] == list(range(7))
    assert [t.seed for _, t in configs] == [t.seed for _, t in configs[:3]] * 2 + [configs[0][1].seed]


# -- 6: nonsense is refused at construction, naming the field ------------------------
@pytest.mark.parametrize("make, name", [
    (lambda: EnvConfig(goal=(float("nan"), 0.0)), "goal"),
    (lambda: Terrain(heights=np.full((3, 3), 1e30)), "heights[0, 0]"),
    (lambda: Terrain(phase=(float("nan"), 0.0)), "phase"),
    (lambda: __import__("skatesim.terrain", fromlist=["x"]).sinusoid_heightfield(0.1, spacing=100.0), "spacing"),
    (lambda: _robot(duplicate_actuator=True), "actuators"),
    (lambda: _robot(standing_height=float("nan")), "standing_height"),
])
def test_6_nonsense_is_refused_naming_the_field(make, name):
    with pytest.raises(ValueError, match=f"'{name}'".replace("[", r"\[").replace("]", r"\]")):
        make()


def _robot(duplicate_actuator=False, standing_height=0.5):
    from dataclasses import replace

    from skatesim.robots import load_robot

    r = load_robot("simple")
    acts = r.actuators + ((r.actuators[0],) if duplicate_actuator else ())
    return replace(r, actuators=acts, standing_height=standing_height)


def test_6_terrain_generate_spacing_that_loses_the_sinusoid_exits_2(tmp_path):
    from skatesim.cli.terrain import main as terrain_main

    with pytest.raises(SystemExit) as exc:
        terrain_main(["generate", "--count", "1", "--spacing", "100", "--out", str(tmp_path / "s")])
    assert exc.value.code == 2
    assert not (tmp_path / "s" / "index.json").exists()


# -- 7: report timings, partial CSV rows, terrain-set overwrite -----------------------
def test_7_partial_trailing_csv_line_does_not_survive_a_resume(tiny_run, tmp_path):
    run = tmp_path / "r"
    shutil.copytree(tiny_run, run)
    with open(run / "progress.csv", "a") as f:
        f.write("2")  # what a kill leaves one byte into the row of, say, iteration 23
    train(None, run, resume=True, quiet=True)  # nothing left to train: the CSV is still cleaned
    text = (run / "progress.csv").read_text()
    assert text.endswith("\n") and not text.endswith("\n2\n")
    assert [r["iteration"] for r in rows(run)] == ["0", "1", "2", "3"]


def test_7_terrain_set_is_not_overwritten_without_force(tmp_path):
    from skatesim.terrain import generate_terrain_set, load_terrain_set

    out = tmp_path / "set"
    generate_terrain_set(out, 3, 0, spacing=0.5)
    with pytest.raises(FileExistsError, match="force"):
        generate_terrain_set(out, 2, 1, spacing=0.5)
    generate_terrain_set(out, 2, 1, spacing=0.5, force=True)  # replaced whole: no stale terrain_002
    assert len(load_terrain_set(out / "index.json")) == 2
    assert sorted(p.name for p in out.glob("terrain_*")) == ["terrain_000.npz", "terrain_001.npz"]


# -- 9: malformed terrain files give one line naming the file ------------------------
@pytest.mark.parametrize("breakage", ["truncated npz", "terrains is 5", "entry without file", "file null"])
def test_9_malformed_terrain_files_one_line_naming_the_file(tmp_path, breakage):
    from skatesim.terrain import generate_terrain_set

    index = generate_terrain_set(tmp_path / "set", 2, 0, spacing=0.5)
    d = json.loads(index.read_text())
    npz = index.parent / "terrain_000.npz"
    if breakage == "truncated npz":
        npz.write_bytes(npz.read_bytes()[:100])
        bad = npz
    else:
        d["terrains"] = 5 if breakage == "terrains is 5" else (
            [{"index": 0}] if breakage == "entry without file" else [{"index": 0, "file": None}])
        index.write_text(json.dumps(d))
        bad = index
    one_line_error(cli("terrain", "show", index, "--out", tmp_path / "x.png", timeout=120), str(bad))
    ck = tmp_path / "missing.pt"  # eval reads the set before anything else fails
    res = cli("eval", "--checkpoint", ck, "--terrains", index.parent, timeout=120)
    assert res.returncode == 2 and "Traceback" not in res.stderr


# -- 10: disk and permission errors ---------------------------------------------------
def test_10_unwritable_out_is_one_line_with_path_and_errno(tmp_path):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    one_line_error(cli("train", "--steps", "64", "--out", blocker / "run", timeout=120), "Errno", str(blocker))


def test_10_failed_write_leaves_no_temporary_and_names_the_path(tmp_path, monkeypatch):
    target = tmp_path / "model_1.pt"

    def disk_full(fd):
        raise OSError(errno.ENOSPC, "No space left on device")
    monkeypatch.setattr(os, "fsync", disk_full)
    with pytest.raises(OSError, match=r"Errno 28.*model_1\.pt"):
        atomic_write_bytes(target, b"x" * 1000)
    assert list(tmp_path.iterdir()) == []


def test_10_stale_temporaries_are_removed_on_the_next_start(tiny_run, tmp_path):
    run = tmp_path / "r"
    shutil.copytree(tiny_run, run)
    stale = [run / ".progress.csv.4242-1.tmp", run / "checkpoints" / ".model_4.pt.4242-1.tmp"]
    for p in stale:
        p.write_bytes(b"partial")
    train(None, run, resume=True, quiet=True)
    assert not any(p.exists() for p in stale)


# -- 12: values that used to fail deep inside numpy or MuJoCo ------------------------
@pytest.mark.parametrize("field, value", [
    ("seed", -1), ("seed", "x"), ("num_envs", True), ("friction_range", (0.5, float("inf"))),
    ("decimation", 10**9), ("dt", 1.0), ("goal", (1.0, 2.0, 3.0)),
])
def test_12_env_config_refuses_values_that_fail_later(field, value):
    with pytest.raises(ValueError, match=f"EnvConfig: field '{field}'"):
        EnvConfig(**{field: value})


def test_12_numpy_integers_are_accepted_and_stored_plain():
    cfg = EnvConfig(num_envs=np.int64(4), seed=np.int32(3))
    assert type(cfg.num_envs) is int and type(cfg.seed) is int


def test_12_vec_env_step_takes_numpy_refuses_complex_and_after_close():
    from skatesim.action_spaces import ActionError

    env = SkateVecEnv(EnvConfig(num_envs=2, episode_length=5))
    env.step(np.zeros((2, env.num_actions)))  # a numpy array, not only a tensor
    with pytest.raises(ActionError, match="real"):
        env.step(np.zeros((2, env.num_actions), dtype=complex))
    env.close()
    with pytest.raises(RuntimeError, match="after close"):
        env.step(np.zeros((2, env.num_actions)))


@pytest.mark.parametrize("args, words", [
    (["--count", "1000000000"], ["MiB", "--force"]),
    (["--count", "1", "--spacing", "0.001"], ["spacing", "points"]),
])
def test_12_terrain_generate_estimates_before_writing(tmp_path, args, words):
    out = tmp_path / "s"
    res = cli("terrain", "generate", *args, "--out", out, timeout=120)
    one_line_error(res, *words)
    assert not out.exists() or not any(out.iterdir())


def test_12_terrain_index_is_written_as_it_goes_and_a_cut_set_is_finished(tmp_path):
    from skatesim.terrain import generate_terrain_set, load_terrain_set, read_index

    out = tmp_path / "set"
    index = generate_terrain_set(out, 3, 0, spacing=0.5)
    full = read_index(index)
    cut = dict(full, complete=False, terrains=full["terrains"][:1])  # as a kill after terrain 0 leaves it
    index.write_text(json.dumps(cut))
    (out / "terrain_001.npz").unlink()
    with pytest.raises(DescriptionError, match="unfinished"):
        load_terrain_set(index)
    generate_terrain_set(out, 3, 0, spacing=0.5)  # the same arguments finish it
    assert read_index(index) == full


# -- 13: checkpoint fallbacks and --init-from a run directory ------------------------
def test_13_truncated_latest_checkpoint_falls_back_to_the_previous(tiny_run, tmp_path):
    run = tmp_path / "r"
    shutil.copytree(tiny_run, run)
    latest = run / "checkpoints" / "model_3.pt"
    latest.write_bytes(latest.read_bytes()[:500])
    res = cli("train", "--resume", "--quiet", "--out", run, timeout=300)
    assert res.returncode == 0, res.stderr
    assert "model_3.pt" in res.stderr and "model_2.pt" in res.stderr  # it says so
    assert [r["iteration"] for r in rows(run)] == ["0", "1", "2", "3"]
    load_checkpoint(latest)  # rewritten whole


def test_13_init_from_a_run_directory_and_no_orphan_config(tiny_run, tmp_path):
    out = tmp_path / "t"
    cfg = TrainConfig(env=TINY.env, ppo=TINY.ppo, total_steps=64, init_from=str(tiny_run))
    train(cfg, out, quiet=True)
    assert (out / "checkpoints" / "model_0.pt").is_file()
    bad = tmp_path / "bad"
    res = cli("train", "--init-from", tmp_path / "nothing_here", "--steps", "64", "--out", bad, timeout=120)
    one_line_error(res, "nothing_here")
    assert not (bad / "config.yaml").exists()


# -- 14: checkpoints from others cannot run code --------------------------------------
class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (open, (self.marker, "w"))  # creating the marker file is the payload running


def test_14_a_checkpoint_carrying_a_payload_is_refused_and_the_payload_does_not_run(tiny_run, tmp_path):
    marker = tmp_path / "payload_ran"
    path = _forged(tiny_run, tmp_path, lambda ck: {**ck, "infos": {**ck["infos"], "x": _Payload(str(marker))}})
    assert not marker.exists()
    with pytest.raises(CheckpointError, match="plain data"):
        load_checkpoint(path)
    one_line_error(cli("eval", "--checkpoint", path, "--episodes", 1, timeout=120), str(path), "plain data")
    assert not marker.exists()


def test_14_written_checkpoints_load_as_plain_data(tiny_run):
    ck = torch.load(tiny_run / "checkpoints" / "model_3.pt", weights_only=True)  # raises on any object
    assert ck["infos"]["skatesim"]["config"]["env"]["num_envs"] == 4


# -- broken checkpoints (11) -----------------------------------------------------------
@pytest.mark.parametrize("edit, words", [
    (lambda ck: [1, 2], ["list"]),
    (lambda ck: {k: v for k, v in ck.items() if k != "actor_state_dict"}, ["actor_state_dict"]),
    (lambda ck: {**ck, "actor_state_dict": {k: v[:1] if v.dim() else v
                                                               for k, v in ck["actor_state_dict"].items()}}, ["fit"]),
])
def test_11_structurally_broken_checkpoints_one_line(tiny_run, tmp_path, edit, words):
    path = _forged(tiny_run, tmp_path, edit)
    one_line_error(cli("eval", "--checkpoint", path, "--episodes", 1, timeout=120), str(path), *words)


# -- #13 item 6: rsl_rl's extension points, no patches ---------------------------------
def test_runner_extends_rsl_rl_without_patching_or_printing(capfd, tmp_path):
    from rsl_rl.runners import OnPolicyRunner
    from rsl_rl.utils.logger import Logger

    env = SkateVecEnv(TINY.env)
    runner = SkateRunner(env, TINY, tmp_path, quiet=True)
    assert isinstance(runner, OnPolicyRunner) and isinstance(runner.logger, SkateLogger)
    assert isinstance(runner.logger, Logger) and "log" not in vars(runner.logger)  # a method, not a patch
    runner.learn(1)
    env.close()
    out = capfd.readouterr().out
    assert out == "", out  # no model summary, no console block
    assert not (tmp_path / "tb" / "git").exists()  # no git diff of the library's install
    lines = (tmp_path / "progress.csv").read_text().splitlines()
    assert len(lines) == 1 and lines[0].startswith("0,64,")  # the logger's CSV row for iteration 0


# -- #13 item 5: one validation module ------------------------------------------------
def test_one_message_format_for_every_validated_input():
    from skatesim import validation as v

    msgs = []
    for make in (lambda: EnvConfig(num_envs=0), lambda: Terrain(friction=-1.0),
                 lambda: __import__("skatesim.terrain", fromlist=["x"]).sinusoid_heightfield(-1.0)):
        with pytest.raises(ValueError) as e:
            make()
        msgs.append(str(e.value))
    for m in msgs:
        assert ": field '" in m or ": argument '" in m, m
        assert " = " in m and "must be" in m, m
    conv = v.positive_int_arg()
    assert conv("3") == 3
    with pytest.raises(Exception, match="'0' must be an integer >= 1"):
        conv("0")
    assert v.integer("w", "n", np.int64(2)) == 2
    with pytest.raises(ValueError, match="must be an integer"):
        v.integer("w", "n", True)
    with pytest.raises(ValueError, match="real number"):
        v.number("w", "x", 1 + 2j)


def test_constants_are_defined_once():
    from skatesim import cli, systems
    from skatesim.backends.engines import BACKENDS
    from skatesim.envs import config
    from skatesim.cli import terrain as terrain_cli

    parser = cli.build_parser()
    train_p = parser._subparsers._group_actions[0].choices["train"]
    choices = {a.dest: a.choices for a in train_p._actions}
    assert tuple(choices["ik_mode" if "ik_mode" in choices else "ik"]) == systems.IK_MODES
    assert tuple(choices["backend"]) == BACKENDS
    assert config.IK_MODES is systems.IK_MODES
    assert EnvConfig().goal == systems.DEFAULT_GOAL
    assert not hasattr(terrain_cli, "GOAL")
