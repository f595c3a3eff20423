"""Builds results.json, results.md and results.png of this directory (python make.py EVAL_DIR RUNS_DIR) for
session 32's diagnostic: from a strong `wide` first stage (`wide_s3001`, 99 held-out on the machine of
../ablation-wide-best-of-4-seed1-again), best-of-4's 2 M second stage lost 12 points. It makes two changes at
once, the held-out amplitude range and no entropy bonus; the 2 x 2 of them, every corner the same start,
training seed (1), step budget and weight averaging, says which of them loses, or whether 2 M more steps of
anything do. A second training seed of two corners says how far the training seed alone moves a corner, and
the entropy removal alone from the weak `wide_s1` says whether the range is what lifts a weak start.

EVAL_DIR holds `heldout/index.json` and `skatesim eval --json` outputs `SET_NAME_ENGINE`, SET `val` (the 100
validation terrains, terrain and evaluation seed 20000, sampled) or `held` (the 100 held-out terrains, seed
10000, evaluation seed 0) or `big` (the 400 fresh terrains of ../heldout-400, terrain seed 40000, evaluation
seed 0, with their `big/index.json`), ENGINE mujoco, pybullet, warp or mujoco_det (MuJoCo deterministic), NAME one of
`NAMES` below; a missing file is a cell not run. RUNS_DIR holds `runs/RUN` for each second stage in `NAMES` (its
`progress.csv`): `wide-staged-long-averaged_s1` is best-of-4's seed-1 second stage from `wide_s3001`, `_s1001`
best-of-4x2's other (../ablation-wide-best-of-4x2-seed1-again) and `_s1-from-wide_s1` session 29's from `wide_s1`
(../ablation-pybullet-finish), each the same config as `wide-staged-long-averaged`'s."""
import csv
import json
import sys
from pathlib import Path

import numpy as np

here = Path(__file__).resolve().parent
sys.path.insert(0, str(here.parent))
from best_of_n import rate_cell  # noqa: E402

from skatesim.terrain import load_terrain_set  # noqa: E402
from skatesim.train.experiments.ablation import AMPLITUDE_EDGES  # noqa: E402
from skatesim.train.report.evidence import failure_breakdown, successes_by_bin  # noqa: E402
from skatesim.train.experiments.reproduce import ReproduceConfig, goal_env_config  # noqa: E402

ENGINES = ("mujoco", "mujoco_det", "pybullet", "warp")
# eval name -> (run directory under RUNS_DIR/runs, label). From `wide_s3001`: the start first, then the corners
# neither, range, entropy removal, both; then rows shown only where their held-out MuJoCo cell was run (OPTIONAL):
# a second training seed of two corners, and the same two corners from the weak start `wide_s1` (44 on validation)
NAMES = {"wide_s3001": (None, "start: first stage `wide_s3001` (2 M)"),
         "cont_s1": ("wide-continued-long-averaged_s1", "neither change (2 M more of `wide`)"),
         "range_s1": ("wide-staged-entropy-long-averaged_s1", "held-out range alone"),
         "noent_s1": ("wide-continued-no-entropy-long-averaged_s1", "entropy removal alone"),
         "again_s1": ("wide-staged-long-averaged_s1", "both (best-of-4's second stage)"),
         "noent_s1001": ("wide-continued-no-entropy-long-averaged_s1001", "entropy removal alone, training seed 1001"),
         "alt_s1001": ("wide-staged-long-averaged_s1001", "both, training seed 1001 (best-of-4x2's other)"),
         "wide_s1": (None, "weak start: first stage `wide_s1` (2 M)"),
         "noentW1_s1": ("wide-continued-no-entropy-long-averaged_s1-from-wide_s1", "from `wide_s1`: entropy removal alone"),
         "bothW1_s1": ("wide-staged-long-averaged_s1-from-wide_s1", "from `wide_s1`: both (session 29's)")}
OPTIONAL = ("noent_s1001", "alt_s1001", "wide_s1", "noentW1_s1", "bothW1_s1")
if len(sys.argv) != 3 or not all(Path(a).is_dir() for a in sys.argv[1:]):
    sys.exit(f"usage: python make.py EVAL_DIR RUNS_DIR (got {sys.argv[1:]}: both must be directories)")
src, runs = Path(sys.argv[1]), Path(sys.argv[2]) / "runs"
NAMES = {n: v for n, v in NAMES.items() if n not in OPTIONAL or (src / f"held_{n}_mujoco.json").is_file()}
needed = [src / "heldout" / "index.json"] + [src / f"held_{n}_mujoco.json" for n in NAMES] + [
    runs / r / "progress.csv" for r, _ in NAMES.values() if r]
if missing := [str(f) for f in needed if not f.is_file()]:
    sys.exit("make.py: missing " + ", ".join(missing))


def load(name: str) -> dict | None:
    f = src / f"{name}.json"
    return json.loads(f.read_text()) if f.is_file() else None


def training(run: str) -> dict:
    """Wall-clock, and the training success and fall rates over the stage's last tenth of updates."""
    rows = list(csv.DictReader((runs / run / "progress.csv").open()))
    tail = [r for r in rows[-max(1, len(rows) // 10):] if r["success_rate"] not in ("", "nan")]
    mean = lambda k: round(float(np.mean([float(r[k]) for r in tail])), 3)  # noqa: E731
    return {"env_steps": int(rows[-1]["env_steps"]), "wall_clock_s": round(float(rows[-1]["wall_clock_s"])),
            "success_last_tenth": mean("success_rate"), "fell_last_tenth": mean("fell_rate"),
            "diverged_resets": int(rows[-1]["diverged_resets"])}


goal = goal_env_config(ReproduceConfig(goal_terrains=100, num_envs=64, episode_length=1000), "mujoco")
amps = [t.amplitude for t in load_terrain_set(src / "heldout" / "index.json")]
big_index = src / "big" / "index.json"
big_amps = [t.amplitude for t in load_terrain_set(big_index)] if big_index.is_file() else []


def on_400(name: str) -> dict:
    """The cells run on the 400 fresh terrains: successes, the 95 % interval, per amplitude quartile."""
    return {e: rate_cell(d, big_amps) for e in ("mujoco", "pybullet", "warp") if big_amps and (d := load(f"big_{name}_{e}"))}


out = {}
for name, (run, label) in NAMES.items():
    held = {e: d for e in ENGINES if (d := load(f"held_{name}_{e}"))}
    ok = [ep for ep in held["mujoco"]["per_episode"] if ep["success"]]
    out[name] = {"run": run, "label": label,
                 "validation": {e: d["successes"] for e in ENGINES if (d := load(f"val_{name}_{e}"))},
                 "heldout": {e: d["successes"] for e, d in held.items()},
                 "heldout_by_amplitude_quartile_mujoco": successes_by_bin(held["mujoco"]["per_episode"], amps,
                                                                         AMPLITUDE_EDGES),
                 "heldout_failures_mujoco": failure_breakdown(held["mujoco"]["per_episode"], goal),
                 "success_speed_mujoco_mps": round(float(np.mean([ep["forward_speed_mps"] for ep in ok])), 3),
                 "heldout_400": on_400(name), "training": training(run) if run else None}
(here / "results.json").write_text(json.dumps(out, indent=1) + "\n")

cell = lambda d, e: str(d[e]) if e in d else "not run"  # noqa: E731
L = ["# The wide second stage's two changes, one at a time, from a strong start and a weak one (seed 1)", "",
     "On the machine of ../ablation-wide-best-of-4-seed1-again (a 2-core AMD EPYC, family 25, model 17, AVX-512).", "",
     "Every second stage: 2 M env steps from `wide_s3001` (the last rows: from `wide_s1`) with training seed 1 unless "
     "said, the final policy the mean of the "
     "weights saved over its second half; they differ only in the amplitude range (the paper's 0.1 m or the "
     "held-out [0, 0.2] m per episode) and the entropy bonus (0.01 or 0). Validation: 100 terrains, terrain and "
     "evaluation seed 20000; held-out: the 100 terrains of seed 10000, evaluation seed 0; sampled unless said.", "",
     "| policy | validation MuJoCo | PyBullet | Warp (CPU) | held-out MuJoCo | deterministic | PyBullet | Warp (CPU) "
     "| held-out successes per amplitude quartile (MuJoCo) | success speed (m/s) |", "| --- |" + " --- |" * 9]
for r in out.values():
    L.append(f"| {r['label']} | " + " | ".join(cell(r["validation"], e) for e in ("mujoco", "pybullet", "warp"))
             + " | " + " | ".join(cell(r["heldout"], e) for e in ENGINES) + " | "
             + " / ".join(f"{k} of {m}" for k, m in r["heldout_by_amplitude_quartile_mujoco"])
             + f" | {r['success_speed_mujoco_mps']:.3f} |")
L += ["", "Amplitude quartile edges: " + ", ".join(f"{a:g}" for a in AMPLITUDE_EDGES) + " m.", "",
      "How the held-out MuJoCo episodes fail, and the second stages' training:", "",
      "| policy | failures | fell | timed out | stopped past / short / beside | near misses | training success / "
      "fell rate, last tenth of updates | diverged resets | wall-clock (s) |", "| --- |" + " --- |" * 8]
for r in out.values():
    f, t = r["heldout_failures_mujoco"], r["training"]
    L.append(f"| {r['label']} | {f['failures']} | {f['fell']} | {f['timed_out']} | {f['past']} / {f['short']} / "
             f"{f['beside']} | {f['near_miss']} | "
             + (f"{t['success_last_tenth']:.2f} / {t['fell_last_tenth']:.2f} | {t['diverged_resets']} | "
                f"{t['wall_clock_s']:,}" if t else "(the first stage) | | ") + " |")
L += ["", "Training success and fall rates are over each update's last 100 finished episodes, on the stage's own "
      "amplitude range, so the corners on the held-out range train on steeper terrain than the others. Wall-clock "
      "is each run's own, beside other work (the first three were killed at update 75-90 and resumed)."]
if any(r["heldout_400"] for r in out.values()):
    L += ["", "On the 400 fresh terrains of ../heldout-400 (terrain seed 40000, evaluation seed 0, sampled):", "",
          "| policy | engine | successes | rate (95 % interval) | successes per amplitude quartile |",
          "| --- |" + " --- |" * 4]
    L += [f"| {r['label']} | {e} | {b['successes']} of {b['episodes']} | {100 * b['successes'] / b['episodes']:.1f} % "
          f"({100 * b['wilson95'][0]:.1f}-{100 * b['wilson95'][1]:.1f}) | "
          + " / ".join(f"{k} of {m}" for k, m in b["by_amplitude_quartile"]) + " |"
          for r in out.values() for e, b in r["heldout_400"].items()]
(here / "results.md").write_text("\n".join(L) + "\n")

import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

fig, axes = plt.subplots(1, 2, figsize=(14, 4.5), gridspec_kw={"width_ratios": (2, 1)})
x = np.arange(len(out))
for k, e in enumerate(ENGINES):
    axes[0].bar(x + (k - 1.5) * 0.2, [r["heldout"].get(e, 0) for r in out.values()], 0.2,
                label=e.replace("mujoco_det", "MuJoCo deterministic"))
big_label = "on 400 fresh terrains (per 100, 95 % interval)"
for k, e in enumerate(ENGINES):  # the 400-terrain rates, per 100, over the same engine's bar
    on = [j for j, r in enumerate(out.values()) if e in r["heldout_400"]]
    if on:
        b = [list(out.values())[j]["heldout_400"][e] for j in on]
        rate = np.array([100 * c["successes"] / c["episodes"] for c in b])
        lo, hi = (np.array([100 * c["wilson95"][i] for c in b]) for i in (0, 1))
        axes[0].errorbar(x[on] + (k - 1.5) * 0.2, rate, yerr=[rate - lo, hi - rate], fmt="kx", capsize=2,
                         label=big_label)
        big_label = None
axes[0].axhline(95, color="k", ls="--", lw=1, label="issue's bar (95)")
short = {"wide_s3001": "start", "cont_s1": "neither", "range_s1": "range", "noent_s1": "no entropy", "again_s1": "both",
         "noent_s1001": "no entropy\n(seed 1001)", "alt_s1001": "both\n(seed 1001)", "wide_s1": "weak\nstart",
         "noentW1_s1": "no entropy\n(weak)", "bothW1_s1": "both\n(weak)"}
axes[0].set_xticks(x, [short[n] for n in out], fontsize=7)
axes[0].set_ylim(40, 101)
axes[0].set_ylabel("held-out successes / 100 (a missing bar: not run)")
axes[0].legend(fontsize=7, loc="lower left")
for r in list(out.values())[:5]:  # the strong start's 2 x 2
    q = r["heldout_by_amplitude_quartile_mujoco"]
    axes[1].plot([f"q{k + 1}" for k in range(len(q))], [100 * k / max(m, 1) for k, m in q], "o-", label=r["label"].replace("`", ""))
axes[1].set_ylabel("held-out successes per quartile, MuJoCo (%)")
axes[1].set_xlabel("amplitude quartile (q4 steepest)")
axes[1].legend(fontsize=7)
axes[1].set_title("from wide_s3001, training seed 1", fontsize=9)
fig.suptitle("The wide second stage's two changes one at a time: which loses a strong start (wide_s3001), and from a "
             "weak one (wide_s1)", fontsize=10)
fig.tight_layout()
fig.savefig(here / "results.png", dpi=120)
plt.close(fig)
