"""Units of work on a real multi-node Ray cluster started here (``ray.cluster_utils.Cluster``,
nodes of one CPU each): sweeps give the same table on one node and on two, survive a
node removed mid-sweep, report an unreadable checkpoint as a row, and the smoke
reproduction on Ray gives the numbers it gives in process."""
import itertools
import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import ray
from ray.cluster_utils import Cluster

from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.jobs.units import JobRunner
from skatesim.train.jobs.training import SCRATCH_ENV, train_runs
from skatesim.train.evaluation.sweep import grid, run_cells, sweep
from skatesim.train.evaluation.sweep_table import write_sweep

# The tests on the module's Ray cluster run on one xdist worker, so it starts once; the others run anywhere.
on_the_cluster = pytest.mark.xdist_group("ray_cluster")

NODE = {"num_cpus": 1, "num_gpus": 0, "object_store_memory": 80 * 1024**2}  # no GPU, even on a GPU machine


@pytest.fixture(scope="module")
def cluster():
    c = Cluster(initialize_head=True, head_node_args={**NODE, "include_dashboard": False})
    ray.init(address=c.address, logging_level="WARNING")
    yield c
    ray.shutdown()
    c.shutdown()


@pytest.fixture(scope="module")
def checkpoints(tmp_path_factory):
    """Two tiny ss policies (seeds 0 and 1), trained in this process."""
    root = tmp_path_factory.mktemp("policies")
    jobs = [(root / f"ss_s{s}", TrainConfig(env=EnvConfig(num_envs=8, episode_length=50), total_steps=512, seed=s))
            for s in (0, 1)]
    train_runs(jobs, JobRunner(in_process=True))
    return [str(d) for d, _ in jobs]


SHIPPED = "pretrained:straight_ss_mujoco_paper"  # a checkpoint every build has

def _cells(checkpoints):
    return grid([(f"p{k}", "mujoco", ck) for k, ck in enumerate(checkpoints)], ["mujoco", "pybullet"],
                {"friction": [0.4, 0.7, 1.0]}, episodes=2, seed=3)


@pytest.fixture(scope="module")
def table(checkpoints):
    """The sweep's table computed in this process, one cell after another."""
    return run_cells(_cells(checkpoints), {ck: ck for ck in checkpoints}, JobRunner(in_process=True))


def _alive():
    return sum(n["Alive"] for n in ray.nodes())


def _two_nodes(cluster):
    if len(cluster.worker_nodes) == 0:
        cluster.add_node(**NODE)
        cluster.wait_for_nodes()


@on_the_cluster
def test_sweep_table_is_the_same_on_one_node_and_on_two(cluster, checkpoints, table):
    cells = _cells(checkpoints)
    inputs = {ck: ck for ck in checkpoints}
    assert _alive() == 1
    one = run_cells(cells, inputs, JobRunner().start())
    _two_nodes(cluster)
    assert _alive() == 2
    two = run_cells(cells, inputs, JobRunner().start())
    assert len(one) == 12 and all("error" not in r.metrics and r.metrics["episodes"] == 2 for r in one)
    assert len({r.metrics["mean_return"] for r in one}) > 1  # the cells do differ
    assert one == two == table  # and the same as in this process, one cell after another


@on_the_cluster
def test_removing_a_node_mid_sweep_completes_every_cell_exactly_once(cluster, checkpoints, table):
    _two_nodes(cluster)
    cells = _cells(checkpoints)
    inputs = {ck: ck for ck in checkpoints}
    removed = []

    def remove_the_worker_node(i, record):
        if not removed:  # the first finished cell: the other node is busy with its own
            removed.append(next(iter(cluster.worker_nodes)))
            cluster.remove_node(removed[0])

    rows = run_cells(cells, inputs, JobRunner().start(), on_record=remove_the_worker_node)
    assert removed and _alive() == 1
    assert rows == table  # every cell once, in order, with the numbers it has anywhere


@on_the_cluster
def test_unreadable_checkpoint_is_a_row_with_its_error_and_the_rest_completes(cluster, checkpoints, tmp_path):
    bad = tmp_path / "model_0.pt"
    bad.write_bytes(b"not a checkpoint")
    with pytest.raises(ValueError, match="cannot be read"):  # sweep itself refuses it before a unit is sent
        sweep([checkpoints[0], str(bad)], ["mujoco"], {"friction": [0.5, 1.0]}, tmp_path / "out", episodes=2,
              runner=JobRunner())
    specs = [checkpoints[0], str(bad)]
    cells = grid([(ck, "mujoco", ck) for ck in specs], ["mujoco"], {"friction": [0.5, 1.0]}, episodes=2)
    rows = run_cells(cells, {ck: ck for ck in specs}, JobRunner())
    write_sweep(tmp_path / "out", rows)
    assert len(rows) == 4
    good, failed = rows[:2], rows[2:]
    assert all("error" not in r.metrics and r.metrics["episodes"] == 2 for r in good)
    assert all("cannot be read" in r.metrics["error"] and str(bad) in r.metrics["error"] for r in failed)
    table = (tmp_path / "out" / "sweep.csv").read_text().splitlines()
    assert len(table) == 5 and table[3].count("cannot be read") == 1
    assert len(json.loads((tmp_path / "out" / "sweep.json").read_text())) == 4
    assert (tmp_path / "out" / "sweep.png").stat().st_size > 5_000


@on_the_cluster
def test_training_units_come_back_in_order_and_are_not_trained_again(cluster, tmp_path):
    """Runs trained on the cluster come back in job order; the driver writes each run
    directory, which records the one simulator thread and torch thread of its unit; calling
    again trains nothing and rewrites nothing."""
    _two_nodes(cluster)
    jobs = [(tmp_path / name, TrainConfig(env=EnvConfig(system=system, num_envs=8, episode_length=50),
                                          total_steps=2048, seed=seed, torch_threads=2))
            for name, system, seed in (("a", "ss", 0), ("b", "fs-js", 1), ("c", "ss", 2))]
    out = train_runs(jobs, JobRunner().start())
    assert [o["run_dir"] for o in out] == [str(d) for d, _ in jobs]
    assert all(o["env_steps"] == 2048 for o in out)
    for d, _ in jobs:
        assert "num_threads: 1" in (d / "config.yaml").read_text()
        assert "torch_threads: 1" in (d / "config.yaml").read_text()
        assert (d / "checkpoints" / "latest.json").is_file()
    stamps = [(d / "progress.csv").stat().st_mtime_ns for d, _ in jobs]
    again = train_runs(jobs, JobRunner().start())
    assert [(d / "progress.csv").stat().st_mtime_ns for d, _ in jobs] == stamps
    assert [a["mean_return"] for a in again] == [o["mean_return"] for o in out]
    # the same run in this process gives the same numbers
    solo = train_runs([(tmp_path / "a-here", jobs[0][1])], JobRunner(in_process=True))
    assert solo[0]["mean_return"] == out[0]["mean_return"]


@pytest.mark.slow
@on_the_cluster
def test_smoke_reproduction_on_ray_gives_the_numbers_it_gives_in_process(cluster, smoke_reproduction, tmp_path):
    from skatesim.train.experiments.reproduce import reproduce
    from skatesim.train.evaluation.results import Results

    _two_nodes(cluster)
    reproduce(tmp_path / "ray", "smoke")
    here, there = Results.load(smoke_reproduction), Results.load(tmp_path / "ray")

    def numbers(rec):  # what was measured, less wall-clock and where files are
        skip = {"wall_clock_s", "session_wall_s", "run_dir", "source", "terrains", "checkpoint", "train_wall_clock_s"}
        m = {k: v for k, v in rec.metrics.items() if k not in skip}
        if "curve" in m:
            m["curve"] = {k: v for k, v in m["curve"].items() if k != "wall_clock_s"}
        return rec.kind, rec.policy, rec.trained_on, rec.evaluated_on, rec.knob, rec.value, json.dumps(m)

    assert len(here.records) == len(there.records) > 50
    assert [numbers(r) for r in here.records] == [numbers(r) for r in there.records]


def test_killed_driver_leaves_no_unit_training(tmp_path):
    """SIGKILL to a driver with training units in flight on its local Ray: no unit keeps
    training (it would race the resumed driver's)."""
    script = tmp_path / "driver.py"
    script.write_text(f"""
from pathlib import Path
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.jobs.units import JobRunner
from skatesim.train.jobs.training import train_runs
cfg = TrainConfig(env=EnvConfig(num_envs=16, episode_length=100), total_steps=400_000, save_interval=1)
train_runs([(Path(r"{tmp_path}") / "a", cfg), (Path(r"{tmp_path}") / "b", cfg)], JobRunner(num_cpus=2).start())
""")
    scratch = tmp_path / "scratch"
    env = {**__import__("os").environ, SCRATCH_ENV: str(scratch)}
    env.pop("RAY_ADDRESS", None)
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=env)

    def started(logs):
        return len(logs) == 2 and all(p.is_file() and p.read_text().count("\n") >= 2 for p in logs)
    deadline = time.time() + 180
    while time.time() < deadline and not started(sorted(scratch.rglob("progress.csv"))):
        time.sleep(0.5)
    logs = sorted(scratch.rglob("progress.csv"))
    assert started(logs), "the units did not start"
    proc.send_signal(signal.SIGKILL)
    proc.wait()

    def sizes():  # a unit that stopped may have had its scratch directory removed: -1
        return [p.stat().st_size if p.exists() else -1 for p in logs]
    time.sleep(5)  # Ray notices its driver is gone
    before = sizes()
    time.sleep(5)  # an iteration here takes about a second: a live unit would have logged more
    assert sizes() == before, "a unit outlived its driver"


def test_terrain_set_cells_are_the_same_however_the_set_is_sliced(checkpoints, tmp_path):
    """Terrain k of a set gets seed + k in whichever unit evaluates it: shards of one
    terrain, or all in one, give the same rows, knobs applied per terrain."""
    from skatesim.terrain import generate_terrain_set, load_terrain_set

    generate_terrain_set(tmp_path / "t", 2, 7, amplitude=(0.05, 0.15), friction=(0.6, 1.0))
    terrains = {"t": load_terrain_set(tmp_path / "t" / "index.json")}
    cells = grid([("p0", "mujoco", checkpoints[0])], ["mujoco"], {"amplitude": [0.1], "mass": [1.3]}, episodes=2,
                 terrains="t")
    runner = JobRunner(in_process=True)
    whole = run_cells(cells, {checkpoints[0]: checkpoints[0]}, runner, terrains, shard_size=16)
    sliced = run_cells(cells, {checkpoints[0]: checkpoints[0]}, runner, terrains, shard_size=1)
    assert whole == sliced and all(r.metrics["episodes"] == 2 for r in whole)
    assert whole[0].metrics != whole[1].metrics


def test_a_killed_sweep_keeps_its_finished_shards_and_evaluates_only_the_rest(checkpoints, tmp_path, monkeypatch):
    """A sweep killed in the middle of a cell (here: while its second shard runs) keeps the
    shard it finished; run again with the same done_dir it evaluates only the other shards,
    gives the rows of a sweep never killed, and leaves no shard file once the cell's file is written."""
    from skatesim.terrain import generate_terrain_set, load_terrain_set
    from skatesim.train.evaluation import sweep as sweep_module

    generate_terrain_set(tmp_path / "t", 3, 7, amplitude=(0.05, 0.15), friction=(0.6, 1.0))
    terrains = {"t": load_terrain_set(tmp_path / "t" / "index.json")}
    cells = grid([("p0", "mujoco", checkpoints[0])], ["mujoco"], episodes=3, terrains="t", keep_episodes=True)
    inputs, runner, done = {checkpoints[0]: checkpoints[0]}, JobRunner(in_process=True), tmp_path / "done"
    real, evaluated = sweep_module.evaluate_shard, []

    def killed_on_the_second_shard(cell, checkpoint, terrain_slice, first, threads):
        if evaluated:
            raise KeyboardInterrupt  # what a killed driver sees: not an Exception, so not a row's error
        evaluated.append(first)
        return real(cell, checkpoint, terrain_slice, first, threads)

    monkeypatch.setattr(sweep_module, "evaluate_shard", killed_on_the_second_shard)
    with pytest.raises(KeyboardInterrupt):
        run_cells(cells, inputs, runner, terrains, shard_size=1, done_dir=done)
    assert len(list((done / "shards").glob("*.json"))) == 1 and not list(done.glob("*.json"))

    def counted(cell, checkpoint, terrain_slice, first, threads):
        evaluated.append(first)
        return real(cell, checkpoint, terrain_slice, first, threads)

    evaluated.clear()
    monkeypatch.setattr(sweep_module, "evaluate_shard", counted)
    resumed = run_cells(cells, inputs, runner, terrains, shard_size=1, done_dir=done)
    assert evaluated == [1, 2], "the kept shard (terrain 0) was evaluated again"
    assert not list((done / "shards").glob("*.json")) and len(list(done.glob("*.json"))) == 1
    never_killed = run_cells(cells, inputs, runner, terrains, shard_size=1)
    assert resumed == never_killed and resumed[0].metrics["episodes"] == 3


def test_units_go_to_ray_costliest_first_and_come_back_in_the_order_given(tmp_path):
    from skatesim.train.jobs.units import ENGINE_STEP_COST, Unit, submission_order
    from skatesim.train.evaluation.sweep import _plan

    units = [Unit(f"u{k}", abs, (k,), cost=c) for k, c in enumerate([1.0, 5.0, 2.0, 5.0])]
    assert submission_order(units) == [1, 3, 2, 0]  # ties keep their order
    # a sweep's shards cost their episodes times their engine's step cost: PyBullet's go first
    cells = grid([("p", "mujoco", "ck")], ["mujoco", "pybullet"], episodes=4)
    # planning reads and checks each checkpoint once (nothing is evaluated): a shipped one will do
    _, planned, _, _ = _plan(cells, {"ck": SHIPPED}, JobRunner(in_process=True), {}, 16, None)
    assert [u.cost for u in planned] == [4 * ENGINE_STEP_COST["mujoco"], 4 * ENGINE_STEP_COST["pybullet"]]
    assert [planned[i].label.split(" on ")[1].split()[0] for i in submission_order(planned)] == ["pybullet", "mujoco"]


def test_a_sweeps_cells_complete_one_after_another_within_an_engine(tmp_path):
    """Shards of one cell differ in size by one at most and are priced alike, so Ray gets
    them cell by cell (costliest engine first): the first cell is done after its own shards,
    not after every cell's."""
    from skatesim.train.jobs.units import submission_order
    from skatesim.train.evaluation.sweep import _plan

    cells = grid([("p", "mujoco", "ck")], ["mujoco", "pybullet"], {"amplitude": [0.05, 0.1]}, episodes=10,
                 terrains="t")
    _, planned, owner, _ = _plan(cells, {"ck": SHIPPED}, JobRunner(in_process=True), {"t": list(range(10))}, 4,
                                 None)
    sizes = [len(u.args[2]) for u in planned]  # each unit's terrain slice
    assert sorted(set(sizes)) == [3, 4] and sum(sizes) == 10 * len(cells)
    order = [owner[i][0] for i in submission_order(planned)]
    # the costlier engine's cells first, each engine's in the order given
    assert order == sorted(order, key=lambda c: (cells[c].engine != "pybullet", c)), order
    assert [len(list(g)) for _, g in itertools.groupby(order)] == [3] * len(cells)  # each cell's shards together


def _interrupt(*_):
    raise TimeoutError("Ray still waits for a node that can hold the unit")


@on_the_cluster
def test_units_asking_more_than_any_node_has_run_with_what_the_largest_node_has(cluster, capsys):
    """Ray waits forever for a task no node can hold: a Warp unit (one GPU) on GPU-less nodes and a
    unit of 4 threads on 1-CPU nodes run instead, and stderr says so."""
    from skatesim.train.jobs.units import Unit, fitted_resources, unit_resources

    units = [Unit("warp", abs, (-2,), **unit_resources("warp")), Unit("threads", abs, (-3,), **unit_resources("mujoco", 4)),
             Unit("plain", abs, (-4,))]
    assert fitted_resources(units, ray.nodes()) == [(1.0, 0.0), (1.0, 0.0), (1.0, 0.0)]
    gpu_node = [{"Alive": True, "Resources": {"CPU": 8.0, "GPU": 1.0}}, {"Alive": False, "Resources": {"CPU": 64.0}}]
    assert fitted_resources(units, gpu_node) == [(1.0, 1.0), (4.0, 0.0), (1.0, 0.0)]  # dead nodes do not count
    capsys.readouterr()
    before = signal.signal(signal.SIGALRM, _interrupt)
    signal.alarm(120)
    try:
        outcomes = JobRunner().start().run(units)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, before)
    assert [o.value for o in outcomes] == [2, 3, 4]
    err = capsys.readouterr().err
    assert "no node has a GPU: 1 Warp unit(s) run on Warp's CPU device" in err
    assert "1 unit(s) asked for more CPUs than any node has (1): they get 1" in err


@pytest.mark.parametrize("elsewhere", [False, True])
def test_training_unit_trains_in_place_on_the_drivers_host_and_comes_back_as_bytes_elsewhere(tmp_path, elsewhere,
                                                                                             monkeypatch):
    """On the driver's host a unit writes the run directory itself (a kill keeps its
    checkpoints); on another host it trains in scratch and returns the directory packed."""
    import socket

    from skatesim.train.jobs.units import unpack_dir
    from skatesim.train.jobs.training import train_unit

    monkeypatch.delenv(SCRATCH_ENV, raising=False)
    cfg = TrainConfig(env=EnvConfig(num_envs=4, episode_length=20, num_threads=1), total_steps=4096, save_interval=1)
    run = tmp_path / "run"
    host = "another-node" if elsewhere else socket.gethostname()
    summary, packed = train_unit("run", cfg, None, None, (host, str(run)))
    assert summary["env_steps"] == 4096
    if elsewhere:
        assert not run.exists() and packed is not None
        unpack_dir(packed, run)
    else:
        assert packed is None
    assert sorted(p.name for p in (run / "checkpoints").glob("model_*.pt")) == ["model_0.pt", "model_1.pt"]


def test_killed_in_process_driver_resumes_its_runs_from_their_checkpoints(tmp_path):
    """SIGKILL mid-run, then the same call again: the checkpoints written before the kill
    are kept (not rewritten by a fresh start) and the run completes to its budget."""
    script = tmp_path / "driver.py"
    script.write_text(f"""
from pathlib import Path
from skatesim.envs.config import EnvConfig
from skatesim.train.ppo.config import TrainConfig
from skatesim.train.jobs.units import JobRunner
from skatesim.train.jobs.training import train_runs
from skatesim.train.ppo.config import PPOConfig
cfg = TrainConfig(env=EnvConfig(num_envs=16, episode_length=100, num_threads=1), ppo=PPOConfig(steps_per_update=256),
                  total_steps=10_240, save_interval=1)  # 40 short iterations, a checkpoint each
train_runs([(Path(r"{tmp_path}") / "a", cfg)], JobRunner(in_process=True))
""")
    env = {k: v for k, v in __import__("os").environ.items() if k not in (SCRATCH_ENV, "RAY_ADDRESS")}
    proc = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            env=env)
    ck = tmp_path / "a" / "checkpoints"
    deadline = time.time() + 300
    while time.time() < deadline and not (ck / "model_3.pt").is_file() and proc.poll() is None:
        time.sleep(0.1)
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert (ck / "model_2.pt").is_file(), "no checkpoints before the kill"
    before = {p.name: p.stat().st_mtime_ns for p in ck.glob("model_*.pt") if p.name in ("model_0.pt", "model_1.pt")}
    res = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=600)
    assert res.returncode == 0, res.stderr[-2000:]
    assert {n: (ck / n).stat().st_mtime_ns for n in before} == before, "the run started again from zero"
    assert (ck / "model_39.pt").is_file() and (tmp_path / ".done" / "a.json").is_file()
    assert json.loads((tmp_path / ".done" / "a.json").read_text())["env_steps"] == 10_240


@on_the_cluster
def test_a_second_stage_named_by_a_relative_path_trains_on_workers_in_another_directory(cluster, tmp_path,
                                                                                         monkeypatch):
    """The cluster's workers run in the directory it started in, not the driver's: a run
    continuing a relative ``init_from`` still finds its source, and records it absolutely."""
    from dataclasses import replace

    from skatesim.train.ppo.config_io import read_config

    monkeypatch.delenv(SCRATCH_ENV, raising=False)
    monkeypatch.chdir(tmp_path)  # after the cluster started: its workers' directory is another
    cfg = TrainConfig(env=EnvConfig(num_envs=4, episode_length=20), total_steps=256)
    [first] = train_runs([(Path("first"), cfg)], JobRunner())
    [second] = train_runs([(Path("second"), replace(cfg, init_from="first"))], JobRunner())
    assert second["env_steps"] == first["env_steps"] > 0
    assert read_config(tmp_path / "second" / "config.yaml").init_from == str(tmp_path / "first")
