"""The second-stage diagnostics of best-of-4's seed 1 on another machine (which second-stage rule would
have kept it; the 2 x 2 of the wide second stage's two changes), rebuilt from each folder's
results.json. That JSON is derived from raw evaluations and runs that are not committed."""
from __future__ import annotations

from pathlib import Path

import numpy as np
from skatesim.train.experiments.ablation_plan import AMPLITUDE_EDGES
from skatesim.train.experiments.results_files import read_json, write_lines, write_png
from skatesim.train.experiments.results_probes import NEAR_MISS
from skatesim.train.runs.figures import pyplot

ENGINES = ("mujoco", "pybullet", "warp")
HELD = ("mujoco", "mujoco_det", "pybullet", "warp")
RECIPE_4X2 = "wide-staged-long-averaged-best-of-4x2"
FIRST, OWN, ALT = "wide_s3001", "again_s1", "alt_s1001"
LABEL = {FIRST: "first stage `wide_s3001`", OWN: "second stage, training seed 1 (best-of-4's)",
         ALT: "second stage, training seed 1001"}
GUARD = "best worst engine of the first and both second stages (not a recipe)"


def _cell(d: dict, e: str) -> str:
    return str(d[e]) if e in d else "not run"


def _rules_lines(d: dict) -> list[str]:
    val, held, quartiles = d["validation"], d["heldout"], d["heldout_by_amplitude_quartile_mujoco"]
    lines = ["# Best-of-4's seed 1 on another machine: the second-stage rules", "",
             "Validation (100 terrains, terrain and evaluation seed 20000, sampled) and held-out (100 terrains, seed "
             "10000, evaluation seed 0) successes; the first stage is the one best-of-4's validation chose here.", "",
             "| policy | validation MuJoCo | PyBullet | Warp (CPU) | worst | held-out MuJoCo | deterministic | PyBullet | "
             "Warp (CPU) |", "| --- |" + " --- |" * 8]
    lines += [f"| {LABEL[n]} | " + " | ".join(str(val[n][e]) for e in ENGINES) + f" | {min(val[n].values())} | "
              + " | ".join(_cell(held[n], e) for e in HELD) + " |" for n in (FIRST, OWN, ALT)]
    lines += ["", "Held-out successes per amplitude quartile (MuJoCo, sampled; edges "
              + ", ".join(f"{a:g}" for a in AMPLITUDE_EDGES) + " m):", ""]
    lines += [f"- {LABEL[n]}: " + " / ".join(f"{k} of {m}" for k, m in q) for n, q in quartiles.items()]
    lines += ["", "What each rule keeps:", "",
              f"- best-of-4 (its one second stage): {LABEL[OWN]};",
              f"- best-of-4x2 (the second stage whose worst engine on validation is best, a tie keeping training seed "
              f"1): {LABEL[d['kept'][RECIPE_4X2]]};",
              f"- the same over the first stage and both second stages, a tie keeping a second stage (not a recipe): "
              f"{LABEL[d['kept'][GUARD]]}."]
    return lines


def _rules_400(big: dict) -> list[str]:
    lines = ["", "The first stage on the 400 fresh terrains of ../heldout-400 (terrain seed 40000, evaluation seed 0, "
             "sampled):", "", "| engine | successes | rate (95 % interval) | failures: fell / timed out / other | "
             "stopped past / short / beside | near misses | successes per amplitude quartile |", "| --- |" + " --- |" * 6]
    lines += [f"| {e} | {b['successes']} of {b['episodes']} | {100 * b['successes'] / b['episodes']:.1f} % "
              f"({100 * b['wilson95'][0]:.1f}-{100 * b['wilson95'][1]:.1f}) | {b['fell']} / {b['timed_out']} / "
              f"{b['failures'] - b['fell'] - b['timed_out']} | {b['past']} / "
              f"{b['short']} / {b['beside']} | {b['near_miss']} | "
              + " / ".join(f"{k} of {n}" for k, n in b["by_amplitude_quartile"]) + " |" for e, b in big.items()]
    return lines + ["", f"{NEAR_MISS}. \"Other\": ended early without a fall, by the reset of a diverged simulation "
                    "(the evaluation logs each one)."]


def _rules_figure(d: dict, path: Path) -> Path:
    val, held, big = d["validation"], d["heldout"], d["heldout_400_first_stage"]
    fig, axes = pyplot().subplots(1, 2, figsize=(9, 4), sharey=True)
    x = np.arange(len(ENGINES))
    for ax, data, title in ((axes[0], val, "validation"), (axes[1], held, "held-out")):
        for k, n in enumerate((FIRST, OWN, ALT)):
            ax.bar(x + (k - 1) * 0.27, [data[n].get(e, 0) for e in ENGINES], 0.27, label=LABEL[n].replace("`", ""))
        ax.axhline(95, color="k", ls="--", lw=1, label="issue's bar (95)")
        ax.set_xticks(x, ENGINES)
        ax.set_title(f"{title} (a missing bar: not run)", fontsize=9)
    if big:  # the first stage's rate on 400 fresh terrains, as successes per 100
        on = [k for k, e in enumerate(ENGINES) if e in big]
        rate = np.array([100 * big[ENGINES[k]]["successes"] / big[ENGINES[k]]["episodes"] for k in on])
        lo, hi = (np.array([100 * big[ENGINES[k]]["wilson95"][j] for k in on]) for j in (0, 1))
        axes[1].errorbar(x[on] - 0.27, rate, yerr=[rate - lo, hi - rate], fmt="kx", capsize=3,
                         label="first stage on 400 fresh terrains (per 100, 95 % interval)")
    axes[0].set_ylim(70, 101)
    axes[0].set_ylabel("successes / 100 terrains (sampled)")
    handles = {lb: h for ax in axes for h, lb in zip(*ax.get_legend_handles_labels())}
    fig.legend(handles.values(), handles.keys(), fontsize=7, loc="lower center", ncol=3)
    fig.suptitle("Seed 1 on another machine: first stage, and its two second stages", fontsize=10)
    fig.tight_layout(rect=(0, 0.1, 1, 1))
    return write_png(fig, path)


def best_of_4x2_seed1_again(folder: Path) -> list[Path]:
    """Would best-of-4x2's second-stage rule have kept best-of-4's seed 1 on the other machine?"""
    d = read_json(folder / "results.json")
    lines = _rules_lines(d)
    if d["heldout_400_first_stage"]:
        lines += _rules_400(d["heldout_400_first_stage"])
    a = d["alt_training"]
    lines += ["", f"The seed-1001 second stage: {a['env_steps']:,} env steps in {a['wall_clock_s']:,} s (sharing the two "
              f"cores with evaluations); its training success (the last 100 finished episodes) stayed between "
              f"{a['training_success_min']:.2f} and {a['training_success_max']:.2f}."]
    return [write_lines(folder / "results.md", lines), _rules_figure(d, folder / "results.png")]


SHORT_2X2 = {"wide_s3001": "start", "cont_s1": "neither", "range_s1": "range", "noent_s1": "no entropy",
             "again_s1": "both", "noent_s1001": "no entropy\n(seed 1001)", "alt_s1001": "both\n(seed 1001)",
             "wide_s1": "weak\nstart", "noentW1_s1": "no entropy\n(weak)", "bothW1_s1": "both\n(weak)"}
INTRO_2X2 = (
    "Every second stage: 2 M env steps from `wide_s3001` (the last rows: from `wide_s1`) with training seed 1 unless "
    "said, the final policy the mean of the weights saved over its second half; they differ only in the amplitude "
    "range (the paper's 0.1 m or the held-out [0, 0.2] m per episode) and the entropy bonus (0.01 or 0). Validation: "
    "100 terrains, terrain and evaluation seed 20000; held-out: the 100 terrains of seed 10000, evaluation seed 0; "
    "sampled unless said.")


def _two_by_two_lines(out: dict) -> list[str]:
    lines = ["# The wide second stage's two changes, one at a time, from a strong start and a weak one (seed 1)", "",
             "On the machine of ../ablation-wide-best-of-4-seed1-again (a 2-core AMD EPYC, family 25, model 17, "
             "AVX-512).", "", INTRO_2X2, "",
             "| policy | validation MuJoCo | PyBullet | Warp (CPU) | held-out MuJoCo | deterministic | PyBullet | Warp "
             "(CPU) | held-out successes per amplitude quartile (MuJoCo) | success speed (m/s) |", "| --- |" + " --- |" * 9]
    for r in out.values():
        lines.append(f"| {r['label']} | " + " | ".join(_cell(r["validation"], e) for e in ENGINES)
                     + " | " + " | ".join(_cell(r["heldout"], e) for e in HELD) + " | "
                     + " / ".join(f"{k} of {m}" for k, m in r["heldout_by_amplitude_quartile_mujoco"])
                     + f" | {r['success_speed_mujoco_mps']:.3f} |")
    lines += ["", "Amplitude quartile edges: " + ", ".join(f"{a:g}" for a in AMPLITUDE_EDGES) + " m.", "",
              "How the held-out MuJoCo episodes fail, and the second stages' training:", "",
              "| policy | failures | fell | timed out | stopped past / short / beside | near misses | training success "
              "/ fell rate, last tenth of updates | diverged resets | wall-clock (s) |", "| --- |" + " --- |" * 8]
    for r in out.values():
        f, t = r["heldout_failures_mujoco"], r["training"]
        lines.append(f"| {r['label']} | {f['failures']} | {f['fell']} | {f['timed_out']} | {f['past']} / {f['short']} "
                     f"/ {f['beside']} | {f['near_miss']} | "
                     + (f"{t['success_last_tenth']:.2f} / {t['fell_last_tenth']:.2f} | {t['diverged_resets']} | "
                        f"{t['wall_clock_s']:,}" if t else "(the first stage) | | ") + " |")
    lines += ["", "Training success and fall rates are over each update's last 100 finished episodes, on the stage's "
              "own amplitude range, so the corners on the held-out range train on steeper terrain than the others. "
              "Wall-clock is each run's own, beside other work (the first three were killed at update 75-90 and "
              "resumed)."]
    if any(r["heldout_400"] for r in out.values()):
        lines += ["", "On the 400 fresh terrains of ../heldout-400 (terrain seed 40000, evaluation seed 0, sampled):",
                  "", "| policy | engine | successes | rate (95 % interval) | successes per amplitude quartile |",
                  "| --- |" + " --- |" * 4]
        lines += [f"| {r['label']} | {e} | {b['successes']} of {b['episodes']} | "
                  f"{100 * b['successes'] / b['episodes']:.1f} % ({100 * b['wilson95'][0]:.1f}-"
                  f"{100 * b['wilson95'][1]:.1f}) | " + " / ".join(f"{k} of {m}" for k, m in b["by_amplitude_quartile"])
                  + " |" for r in out.values() for e, b in r["heldout_400"].items()]
    return lines


def _two_by_two_figure(out: dict, path: Path) -> Path:
    fig, axes = pyplot().subplots(1, 2, figsize=(14, 4.5), gridspec_kw={"width_ratios": (2, 1)})
    x = np.arange(len(out))
    for k, e in enumerate(HELD):
        axes[0].bar(x + (k - 1.5) * 0.2, [r["heldout"].get(e, 0) for r in out.values()], 0.2,
                    label=e.replace("mujoco_det", "MuJoCo deterministic"))
    big_label = "on 400 fresh terrains (per 100, 95 % interval)"
    for k, e in enumerate(HELD):  # the 400-terrain rates, per 100, over the same engine's bar
        on = [j for j, r in enumerate(out.values()) if e in r["heldout_400"]]
        if on:
            b = [list(out.values())[j]["heldout_400"][e] for j in on]
            rate = np.array([100 * c["successes"] / c["episodes"] for c in b])
            lo, hi = (np.array([100 * c["wilson95"][i] for c in b]) for i in (0, 1))
            axes[0].errorbar(x[on] + (k - 1.5) * 0.2, rate, yerr=[rate - lo, hi - rate], fmt="kx", capsize=2,
                             label=big_label)
            big_label = None
    axes[0].axhline(95, color="k", ls="--", lw=1, label="issue's bar (95)")
    axes[0].set_xticks(x, [SHORT_2X2[n] for n in out], fontsize=7)
    axes[0].set_ylim(40, 101)
    axes[0].set_ylabel("held-out successes / 100 (a missing bar: not run)")
    axes[0].legend(fontsize=7, loc="lower left")
    for r in list(out.values())[:5]:  # the strong start's 2 x 2
        q = r["heldout_by_amplitude_quartile_mujoco"]
        axes[1].plot([f"q{k + 1}" for k in range(len(q))], [100 * k / max(m, 1) for k, m in q], "o-",
                     label=r["label"].replace("`", ""))
    axes[1].set_ylabel("held-out successes per quartile, MuJoCo (%)")
    axes[1].set_xlabel("amplitude quartile (q4 steepest)")
    axes[1].legend(fontsize=7)
    axes[1].set_title("from wide_s3001, training seed 1", fontsize=9)
    fig.suptitle("The wide second stage's two changes one at a time: which loses a strong start (wide_s3001), and "
                 "from a weak one (wide_s1)", fontsize=10)
    fig.tight_layout()
    return write_png(fig, path)


def second_stage_2x2(folder: Path) -> list[Path]:
    """The wide second stage's two changes (amplitude range, entropy removal) one at a time, from `wide_s3001`."""
    out = read_json(folder / "results.json")
    return [write_lines(folder / "results.md", _two_by_two_lines(out)), _two_by_two_figure(out, folder / "results.png")]
