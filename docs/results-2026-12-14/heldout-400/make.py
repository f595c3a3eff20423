"""How much of the bar is the draw of 100 terrains: best-of-4's three policies (seeds 0, 1 and 2) on 400 fresh
terrains of the held-out distribution (terrain seed 40000, amplitude [0, 0.2] m, mu [0.5, 1]), beside
their counts on the 100 held-out terrains. Builds results.json, results.md and results.png here from
`skatesim eval --json` outputs in EVAL_DIR:

    python make.py EVAL_DIR

EVAL_DIR holds `big_POLICY_ENGINE.json` (`skatesim eval --checkpoint RUN --backend ENGINE --episodes 400
--terrains BIG --stochastic --seed 0 --json`, BIG = `skatesim terrain generate --count 400 --seed 40000`),
`held_POLICY_ENGINE.json` (the same on the 100 held-out terrains, seed 10000) and `big/index.json`."""
import json
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))
from best_of_n import BAR, chance_of_bar, wilson  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import AMPLITUDE_EDGES  # noqa: E402
from skatesim.train.report.evidence import failure_breakdown, off_terrain_note, successes_by_bin  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

POLICIES = {"seed0": "seed 0 (`wide-staged-long-averaged-best-of-4_s0`, trained again)",
            "seed1": "seed 1 (`wide-staged-long-averaged_s1`, trained again)",
            "seed2": "seed 2 (`goal_fs-cs_mujoco_wide-staged-long-averaged-best-of-3`, shipped)"}
ENGINES = ("mujoco", "pybullet", "warp")


def main(src: Path) -> dict:
    amps = [t.amplitude for t in load_terrain_set(src / "big" / "index.json")]
    goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
    rows, failed = [], {p: [] for p in POLICIES}  # failed: per policy, the terrains each engine fails
    for policy in POLICIES:
        for engine in ENGINES:
            big = json.loads((src / f"big_{policy}_{engine}.json").read_text())
            failed[policy].append({i for i, e in enumerate(big["per_episode"]) if not e["success"]})
            held = json.loads((src / f"held_{policy}_{engine}.json").read_text())
            k, n = big["successes"], big["episodes"]
            lo, hi = wilson(k, n)
            rows.append({"policy": policy, "engine": engine, "successes_400": k, "episodes": n,
                         "rate": k / n, "wilson95": [lo, hi], "heldout_100": held["successes"],
                         "chance_of_95_on_100": chance_of_bar(k / n),
                         "by_amplitude_quartile": successes_by_bin(big["per_episode"], amps, AMPLITUDE_EDGES),
                         "failures": failure_breakdown(big["per_episode"], goal)})
    shared = {p: {"in_every_engine": len(set.intersection(*f)), "in_any_engine": len(set.union(*f))}
              for p, f in failed.items()}
    (HERE / "results.json").write_text(json.dumps({"terrain_seed": 40000, "eval_seed": 0, "rows": rows,
                                                   "failed_terrains": shared}, indent=1) + "\n")
    lines = ["# 400 fresh terrains against the 100 held-out ones (sampled, evaluation seed 0)", "",
             "| policy | engine | held-out (of 100) | fresh (of 400) | rate, 95 % interval | P(>= 95 of 100) | "
             "by amplitude quartile | failures: fell / past / short / beside; near misses |",
             "| --- | --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        f = r["failures"]
        quart = " / ".join(f"{k}/{m}" for k, m in r["by_amplitude_quartile"])
        lines.append(f"| {POLICIES[r['policy']]} | {r['engine']} | {r['heldout_100']} | {r['successes_400']} | "
                     f"{100 * r['rate']:.1f} % ({100 * r['wilson95'][0]:.1f}-{100 * r['wilson95'][1]:.1f}) | "
                     f"{r['chance_of_95_on_100']:.2f} | {quart} | "
                     f"{f['fell']}{off_terrain_note(f)} / {f['past']} / {f['short']} / {f['beside']}; {f['near_miss']} |")
    lines += [""] + [f"- {POLICIES[p]} fails {c['in_any_engine']} of the 400 terrains in at least one engine and "
                     f"{c['in_every_engine']} in every one." for p, c in shared.items()]
    lines += ["", "A near miss came within two success radii (0.4 m) of the goal but never inside its circle; 'off the "
              "terrain' counts failures that ended beyond the height field's edge.", "",
              "P(>= 95 of 100) is the chance that a policy with the 400-terrain rate scores at least 95 on a new "
              "draw of 100 terrains (binomial)."]
    (HERE / "results.md").write_text("\n".join(lines) + "\n")

    fig, ax = plt.subplots(figsize=(8.5, 3.6))
    for i, r in enumerate(rows):
        lo, hi = r["wilson95"]
        ax.errorbar(i, 100 * r["rate"], yerr=[[100 * (r["rate"] - lo)], [100 * (hi - r["rate"])]], fmt="o",
                    color="C0", capsize=4, label="400 fresh terrains, 95 % interval" if i == 0 else None)
        ax.plot(i, r["heldout_100"], "s", color="C1", label="100 held-out terrains" if i == 0 else None)
    ax.axhline(BAR, color="k", lw=0.8, ls="--", label="the bar (95)")
    ax.set_xticks(range(len(rows)), [f"{r['policy']}\n{r['engine']}" for r in rows])
    ax.set_ylabel("successes (%)")
    ax.set_ylim(85, 100.5)
    ax.set_title("Sampled successes: 400 fresh terrains vs the 100 held-out")
    ax.legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    fig.savefig(HERE / "results.png", dpi=120)
    return {"rows": rows}


if __name__ == "__main__":
    if len(sys.argv) != 2:
        sys.exit("usage: python make.py EVAL_DIR")
    main(Path(sys.argv[1]))
