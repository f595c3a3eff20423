"""By hand (not a skatesim command): held-out successes per friction quartile, per variant and seed.

    python docs/results-2026-12-14/ablation-slippery/by_friction.py DIR [DIR2 ...]

reads each ablation directory's finished cells (``DIR/.cells/*.json``; of each run, the cell
of its sampled policy in the training engine, found by the ablation's own cell key) and its
held-out terrains (``DIR/terrains``), and prints one line per run: successes in each mu bin of
[0.5, 1] (4 equal bins) and the failed terrains' indices.
"""
import json
import sys
from pathlib import Path

from skatesim.terrain import load_terrain_set
from skatesim.train.experiments.ablation import eval_cells
from skatesim.train.experiments.ablation_plan import AblationConfig

EDGES = (0.5, 0.625, 0.75, 0.875, 1.0)


def mu_bin(mu: float) -> int:
    """Which of the 4 bins of [0.5, 1] holds mu (the last bin holds 1.0 too)."""
    return min(3, sum(mu >= e for e in EDGES[1:]))


def main(dirs):
    for d in map(Path, dirs):
        terrains = load_terrain_set(d / "terrains" / "index.json")
        mu = [t.friction for t in terrains]
        bins = [sum(mu_bin(m) == i for m in mu) for i in range(4)]
        print(f"{d}: terrains per mu bin {bins}")
        ac = AblationConfig(**json.loads((d / "ablation_config.json").read_text()))
        for cell in eval_cells(ac):
            if not cell.stochastic or cell.engine != ac.train_engine:
                continue
            eps = json.loads((d / ".cells" / f"{cell.key()}.json").read_text())["metrics"]["per_episode"]
            ok = [0] * 4
            for e, m in zip(eps, mu):
                ok[mu_bin(m)] += e["success"]
            failed = [k for k, e in enumerate(eps) if not e["success"]]
            print(f"  {cell.policy}: {sum(ok)}/{len(eps)}, by mu bin {ok}, failed {failed}")


if __name__ == "__main__":
    main(sys.argv[1:])
