"""Ray on this machine: a local cluster of 2 nodes x 1 CPU against 1 node x 1 CPU, side by side.

Measures (one run, printed and written to --out/bench_ray.json):
  * Ray's start-up: ``ray.init`` of a local instance, and the first unit's round trip
    (a worker process importing skatesim), and a 2-node ``Cluster`` coming up;
  * a sweep of 2 checkpoints x 2 engines x 6 friction values (24 cells, 10 episodes each) on
    1 node and on 2, timed on warm workers (a worker per node started and timed first);
  * part 1 of the quick reproduction (8 training runs) on 1 node and on 2;
and the per-cell and per-env-step costs that the README's cost model uses.

    python benchmarks/bench_ray.py [--skip-part1] [--out runs/bench_ray]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

NODE = {"num_cpus": 1, "object_store_memory": 100 * 1024**2}


def _noop(x):
    import skatesim  # noqa: F401 - what every unit imports first

    return x


def _warm_worker(hold_s: float) -> str:
    """Import what an evaluation shard or a training run imports, then hold the CPU for
    ``hold_s`` so that the next warm-up unit lands on another node; returns the node id."""
    import ray
    import torch  # noqa: F401

    import skatesim.backends.mujoco_batch  # noqa: F401
    import skatesim.backends.pybullet_batch  # noqa: F401
    import skatesim.train.ppo.runner  # noqa: F401
    import skatesim.train.evaluation.sweep  # noqa: F401

    time.sleep(hold_s)
    return ray.get_runtime_context().get_node_id()


def warm_workers(nodes: int) -> float:
    """Seconds to start one worker process per node with the project imported (what the
    first units on a fresh cluster pay); asserts each node got one."""
    from skatesim.train.jobs.units import JobRunner, Unit

    t0 = time.perf_counter()
    out = JobRunner().run([Unit(f"warm-up {k}", _warm_worker, (2.0,)) for k in range(nodes)])
    assert len({o.value for o in out}) == nodes, "a node got no warm worker"
    return time.perf_counter() - t0 - 2.0


def startup_cost() -> dict:
    """Seconds for a local ray.init, and for the first unit (a fresh worker) to come back."""
    import ray

    from skatesim.train.jobs.units import JobRunner, Unit

    t0 = time.perf_counter()
    runner = JobRunner(num_cpus=1).start()
    t1 = time.perf_counter()
    runner.run([Unit("noop", _noop, (1,))])
    t2 = time.perf_counter()
    runner.run([Unit("noop", _noop, (2,))])
    t3 = time.perf_counter()
    runner.close()
    assert not ray.is_initialized()
    return {"ray_init_s": t1 - t0, "first_unit_s": t2 - t1, "warm_unit_s": t3 - t2}


def on_cluster(nodes: int, work) -> tuple[float, float, float, object]:
    """(cluster start-up s, worker warm-up s, work s, work's value) on a fresh local cluster
    of ``nodes`` x 1 CPU; the work is timed on warm workers, their start-up apart."""
    import ray
    from ray.cluster_utils import Cluster

    t0 = time.perf_counter()
    c = Cluster(initialize_head=True, head_node_args={**NODE, "include_dashboard": False})
    for _ in range(nodes - 1):
        c.add_node(**NODE)
    ray.init(address=c.address, logging_level="WARNING")
    c.wait_for_nodes()
    t1 = time.perf_counter()
    try:
        warm = warm_workers(nodes)
        t2 = time.perf_counter()
        value = work()
    finally:
        t3 = time.perf_counter()
        ray.shutdown()
        c.shutdown()
    return t1 - t0, warm, t3 - t2, value


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="runs/bench_ray")
    ap.add_argument("--skip-part1", action="store_true", help="only start-up and the sweep")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)

    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.jobs.units import JobRunner
    from skatesim.train.experiments.reproduce import ReproduceConfig, part_straight
    from skatesim.train.jobs.training import train_runs
    from skatesim.train.evaluation.sweep import grid, run_cells

    res: dict = {"machine": "2 cores shared with other work: figures vary from run to run"}
    res["startup"] = startup_cost()
    print(f"start-up: ray.init {res['startup']['ray_init_s']:.1f} s, first unit {res['startup']['first_unit_s']:.1f} s,"
          f" a warm unit {res['startup']['warm_unit_s']:.2f} s", flush=True)

    # the sweep's policies: two short ss runs (episodes of 100 control steps)
    pol = [(out / "policies" / f"ss_s{s}", TrainConfig(env=EnvConfig(num_envs=16, episode_length=100),
                                                       total_steps=4096, seed=s)) for s in (0, 1)]
    train_runs(pol, JobRunner(in_process=True))
    cks = {str(d): str(d) for d, _ in pol}
    frictions = [0.3, 0.5, 0.7, 0.9, 1.1, 1.3]
    episodes = 10  # per cell, as the full reproduction's sweep
    cells = grid([(f"ss_s{s}", "mujoco", str(d)) for s, (d, _) in enumerate(pol)], ["mujoco", "pybullet"],
                 {"friction": frictions}, episodes=episodes, seed=0)
    sweep = {}
    for nodes in (1, 2):
        up, warm, wall, rows = on_cluster(nodes, lambda: run_cells(cells, cks, JobRunner()))
        sweep[nodes] = {"cluster_startup_s": up, "worker_warmup_s": warm, "wall_s": wall,
                        "rows": [r.to_dict() for r in rows]}
        print(f"sweep of {len(cells)} cells on {nodes} node(s) x 1 CPU: {wall:.1f} s on warm workers"
              f" (cluster up in {up:.1f} s, a worker per node in {warm:.1f} s)", flush=True)
    assert sweep[1]["rows"] == sweep[2]["rows"], "the table depends on the number of nodes"
    steps = episodes * 100
    res["sweep"] = {"cells": len(cells), "episodes_per_cell": episodes, "control_steps_per_episode": 100,
                    "wall_s_1_node": sweep[1]["wall_s"], "wall_s_2_nodes": sweep[2]["wall_s"],
                    "speedup": sweep[1]["wall_s"] / sweep[2]["wall_s"],
                    "speedup_with_worker_startup": (sweep[1]["wall_s"] + sweep[1]["worker_warmup_s"])
                    / (sweep[2]["wall_s"] + sweep[2]["worker_warmup_s"]),
                    "cluster_startup_s": {n: sweep[n]["cluster_startup_s"] for n in (1, 2)},
                    "worker_warmup_s": {n: sweep[n]["worker_warmup_s"] for n in (1, 2)},
                    "s_per_cell_1_cpu": sweep[1]["wall_s"] / len(cells),
                    "s_per_env_step_1_cpu": sweep[1]["wall_s"] / (len(cells) * steps)}
    # per engine: the same cells, one engine at a time, in this process (no Ray overhead)
    per_engine = {}
    for engine in ("mujoco", "pybullet"):
        mine = [c for c in cells if c.engine == engine][:4]
        t0 = time.perf_counter()
        run_cells(mine, cks, JobRunner(in_process=True))
        per_engine[engine] = (time.perf_counter() - t0) / (len(mine) * steps)
    res["sweep"]["s_per_env_step_by_engine"] = per_engine
    print(f"sweep speedup 2 nodes / 1 node: {res['sweep']['speedup']:.2f}x on warm workers,"
          f" {res['sweep']['speedup_with_worker_startup']:.2f}x with their start-up; per env step (1 CPU): "
          + ", ".join(f"{e} {v * 1e3:.2f} ms" for e, v in per_engine.items()), flush=True)

    if not args.skip_part1:
        # part 1 at small sizes (8 runs: 3 systems x 2 seeds of 49,152 steps, 2 IK modes of 24,576)
        rc = ReproduceConfig(name="bench-part1", seeds=(0, 1), straight_steps=49_152, ik_mode_steps=24_576,
                             num_envs=32, episode_length=300)
        part1 = {}
        for nodes in (1, 2):
            d = out / f"part1_{nodes}node"
            up, warm, wall, _ = on_cluster(nodes, lambda: part_straight(d, rc, JobRunner()))
            part1[nodes] = {"cluster_startup_s": up, "worker_warmup_s": warm, "wall_s": wall}
            print(f"quick part 1 ({len(rc.seeds) * 3 + 2} runs) on {nodes} node(s) x 1 CPU: {wall:.0f} s"
                  f" on warm workers (a worker per node in {warm:.1f} s)", flush=True)
        res["part1_quick"] = {**{f"wall_s_{n}_node{'s' if n > 1 else ''}": part1[n]["wall_s"] for n in (1, 2)},
                              "speedup": part1[1]["wall_s"] / part1[2]["wall_s"],
                              "cluster_startup_s": {n: part1[n]["cluster_startup_s"] for n in (1, 2)},
                              "worker_warmup_s": {n: part1[n]["worker_warmup_s"] for n in (1, 2)}}
        print(f"part 1 speedup 2 nodes / 1 node: {res['part1_quick']['speedup']:.2f}x", flush=True)
    (out / "bench_ray.json").write_text(json.dumps(res, indent=1))
    print(f"written: {out / 'bench_ray.json'}")


if __name__ == "__main__":
    main()
