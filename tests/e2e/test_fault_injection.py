"""Kill `skatesim train` and `skatesim reproduce --smoke` at seeded random points,
again and again, and resume: nothing duplicated, missing or truncated, no
stray temporary file, and the final numbers those of the uninterrupted run.
SIGKILL gives the process no chance to clean up, so this is what a crash,
an OOM kill or a pulled plug leaves."""
import csv
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import torch

from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import PPOConfig, TrainConfig
from skatesim.train.runs.checkpoints import load_checkpoint
from skatesim.train.ppo.config_io import write_config

pytestmark = pytest.mark.slow
# a few kills at random points: each lands in a different phase (start-up, mid-iteration, a
# checkpoint write, the resume); more kills repeat those phases at twice the test time
KILLS = 4
ITERATIONS = 24  # of the killed training run
TIMING_KEYS = ("wall", "steps_per_s", "seconds", "timings")  # keys whose values are clock readings


def skatesim(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "skatesim.cli", *map(str, args)], **kw)


def complete_rows(csv_path: Path) -> list[dict]:
    if not csv_path.is_file():
        return []
    lines = csv_path.read_text().split("\n")[:-1]  # a partial last line is the kill's, dropped on resume
    return [r for r in csv.DictReader(lines) if None not in r and None not in r.values()]


def check_run_dir(run: Path) -> list[int]:
    """Every checkpoint loads whole, iterations run 0, 1, 2, ... with no repeat."""
    for ck in (run / "checkpoints").glob("model_*.pt"):
        load_checkpoint(ck)
    its = [int(r["iteration"]) for r in complete_rows(run / "progress.csv")]
    assert its == list(range(len(its))), its
    return its


def stray_temporaries(folder: Path) -> list[Path]:
    return [p for p in folder.rglob(".*.tmp")]


def no_clock(x):
    """A result with every clock reading removed (they differ between runs by nature)."""
    if isinstance(x, dict):
        return {k: no_clock(v) for k, v in x.items() if not any(t in k for t in TIMING_KEYS)}
    if isinstance(x, list):
        return [no_clock(v) for v in x]
    return x


def test_train_killed_four_times_ends_with_the_uninterrupted_numbers(tmp_path):
    cfg = TrainConfig(env=EnvConfig(num_envs=4, episode_length=20), ppo=PPOConfig(steps_per_update=64),
                      total_steps=64 * ITERATIONS, save_interval=1)  # --save-interval 1
    cfg_file = tmp_path / "config.yaml"
    write_config(cfg, cfg_file)
    ref = tmp_path / "uninterrupted"
    assert skatesim("train", "--config", cfg_file, "--quiet", "--out", ref,
                    stdout=subprocess.DEVNULL).wait(timeout=900) == 0

    # one iteration's time on this machine, so that the kills land inside iterations (and not
    # several iterations later) however fast the machine is: a fixed delay let a fast CI machine
    # finish the run after 6 of 10 kills
    ref_rows = complete_rows(ref / "progress.csv")
    iteration_s = (float(ref_rows[-1]["wall_clock_s"]) - float(ref_rows[0]["wall_clock_s"])) / (len(ref_rows) - 1)
    rng = np.random.default_rng(14)
    run = tmp_path / "killed"
    kills = 0
    while kills < KILLS:
        done = len(complete_rows(run / "progress.csv"))
        has_checkpoint = any((run / "checkpoints").glob("model_*.pt"))  # latest.json may not be written yet
        args = ("--resume",) if has_checkpoint else ("--config", cfg_file)
        proc = skatesim("train", *args, "--quiet", "--out", run, stdout=subprocess.DEVNULL,
                        stderr=subprocess.DEVNULL)
        # kill once 0-2 more rows exist (0: while it starts up or resumes), then at a random
        # point of the next iteration: about 3 iterations an attempt at most, 12 of the run's 24
        target = done + int(rng.integers(0, 3))
        deadline = time.time() + 300
        while len(complete_rows(run / "progress.csv")) < target and proc.poll() is None and time.time() < deadline:
            time.sleep(0.005)
        time.sleep(float(rng.uniform(0.0, 0.9)) * iteration_s)
        assert proc.poll() is None, f"the run finished after {kills} kills"
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        check_run_dir(run)
    assert skatesim("train", "--resume", "--quiet", "--out", run, stdout=subprocess.DEVNULL).wait(timeout=900) == 0
    assert check_run_dir(run) == list(range(ITERATIONS))
    assert not stray_temporaries(run)
    a, b = (complete_rows(r / "progress.csv") for r in (ref, run))
    assert no_clock(a) == no_clock(b)
    ka, kb = (load_checkpoint(r / "checkpoints" / f"model_{ITERATIONS - 1}.pt") for r in (ref, run))
    for name, t in ka["actor_state_dict"].items():
        assert torch.equal(t, kb["actor_state_dict"][name]), name


def _parts(out: Path) -> dict:
    """The reproduction's results, its own folder's path written as OUT."""
    return {p.stem: json.loads(p.read_text().replace(str(out), "OUT"))
            for p in sorted((out / "parts").glob("*.json")) if p.stem != "timings"}


def test_reproduce_smoke_killed_up_to_four_times_ends_with_the_uninterrupted_results(tmp_path, smoke_reproduction):
    ref = smoke_reproduction  # the uninterrupted run, shared with the other reproduction tests
    total = sum(json.loads((ref / "parts" / "timings.json").read_text()).values())
    smoke = ("reproduce", "--smoke", "--jobs", "1")

    rng = np.random.default_rng(1414)
    out = tmp_path / "killed"
    kills = 0
    for _ in range(KILLS):
        proc = skatesim(*smoke, "--out", out, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        holds = out / ".lock"  # the attempt has imported everything and holds the folder: kill from here on
        deadline = time.time() + 300
        while proc.poll() is None and time.time() < deadline and not (
                holds.is_file() and holds.read_text().strip() == str(proc.pid)):
            time.sleep(0.05)
        # up to 12 % of the uninterrupted time per attempt: four attempts must not finish the
        # job even when the machine is faster than while the reference ran
        time.sleep(float(rng.uniform(0.0, 0.12)) * total)
        if proc.poll() is not None:
            # the job finished between kills: the machine ran faster than while the reference
            # did (CI beside other jobs); what follows still checks the results it left
            assert proc.returncode == 0, "an attempt that was not killed failed"
            break
        proc.send_signal(signal.SIGKILL)
        proc.wait()
        kills += 1
        for csv_path in out.rglob("progress.csv"):
            check_run_dir(csv_path.parent)
    assert kills >= KILLS // 2, f"only {kills} attempts were killed before the job finished"
    res = subprocess.run([sys.executable, "-m", "skatesim.cli", *smoke, "--out", str(out)], capture_output=True,
                         text=True, timeout=1800)
    assert res.returncode == 0, res.stderr[-3000:]
    assert not stray_temporaries(out)
    for run in (p for p in out.rglob("progress.csv")):
        check_run_dir(run.parent)
    assert no_clock(_parts(out)) == no_clock(_parts(ref))


def test_7_reproduce_timings_count_the_attempt_a_kill_ended(tmp_path):
    out = tmp_path / "r"
    log = tmp_path / "stderr.txt"
    with open(log, "w") as err:  # progress goes to stderr
        proc = skatesim("reproduce", "--smoke", "--backends", "mujoco", "--out", out, stdout=subprocess.DEVNULL,
                        stderr=err)
    deadline = time.time() + 300  # "[reproduce] straight: ..." once the part has started
    while "[reproduce]" not in log.read_text() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.05)
    assert "[reproduce]" in log.read_text(), log.read_text()[-2000:]
    t0 = time.perf_counter()
    time.sleep(8.0)
    assert proc.poll() is None, "the smoke reproduction finished before the kill"
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    killed_after = time.perf_counter() - t0
    timings = json.loads((out / "parts" / "timings.json").read_text())
    # whichever part the kill ended (a fast machine is past part 1 by then), the parts' times
    # add up to the time the attempt ran: the 2 s heartbeat may lag, the gaps between parts are short
    assert sum(timings.values()) >= killed_after - 2.5, timings
