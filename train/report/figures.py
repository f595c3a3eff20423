"""The reproduction's figures (PNG), each drawn from the records of a results file."""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

from skatesim.envs.config import EnvConfig
from skatesim.train.runs.figures import pyplot, save_figure
from skatesim.train.evaluation.results import Results


def _plt():
    return pyplot()


def _save(fig, plt, out: Path, fname: str) -> str:
    save_figure(fig, out / fname)
    return fname


def _mean_std(runs: list[dict], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = min(len(r["curve"]["env_steps"]) for r in runs)
    x = runs[0]["curve"]["env_steps"][:n]
    ys = np.stack([r["curve"][key][:n] for r in runs])
    # iterations before any run finished an episode are NaN in every run: a gap in the curve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return x, np.nanmean(ys, axis=0), np.nanstd(ys, axis=0)


def fig_curves(groups: dict[str, list[dict]], transfer_curve: dict | None, out: Path) -> list[str]:
    """Part 1's return and episode length against env steps (mean +- std), and return against wall-clock."""
    plt = _plt()
    figs = []
    main = ["ss", "fs-cs (table)", "fs-js"]
    for key, fname, ylabel in (("mean_return", "straight_return_vs_steps.png", "mean episode return"),
                               ("mean_length", "straight_length_vs_steps.png", "mean episode length")):
        fig, ax = plt.subplots(figsize=(7, 4))
        for g in main:
            if g not in groups:
                continue
            x, m, s = _mean_std(groups[g], key)
            ax.plot(x, m, label=f"{g} ({len(groups[g])} seeds)")
            ax.fill_between(x, m - s, m + s, alpha=0.2)
        if transfer_curve and key == "mean_return":
            c = {k: np.array(v, dtype=float) for k, v in transfer_curve.items()}
            ax.plot(c["env_steps"], c[key], color="tab:pink", label="ss -> fs-cs transfer")
        ax.set_xlabel("env steps")
        ax.set_ylabel(ylabel)
        ax.legend()
        ax.set_title(f"skate straight: {ylabel} (mean +- std over seeds)")
        figs.append(_save(fig, plt, out, fname))
    fig, ax = plt.subplots(figsize=(7, 4))
    for g, runs in groups.items():
        c = runs[0]["curve"]
        ax.plot(c["wall_clock_s"], c["mean_return"], label=g)
    ax.set_xlabel("wall-clock (s)")
    ax.set_ylabel("mean episode return")
    ax.set_title("skate straight: return vs wall-clock (seed 0)")
    ax.legend()
    figs.append(_save(fig, plt, out, "straight_return_vs_wallclock.png"))
    return figs


def fig_goal(goal: dict[str, dict], cfg: EnvConfig, out: Path) -> str:
    """Part 3's end positions of the policy and the gait around the goal circle."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    for key, color, label in (("policy", "tab:blue", "learned fs-cs policy"), ("gait", "tab:orange", "open-loop gait")):
        ends = np.array([e["end_position"] for e in goal[key]["per_episode"]])
        n = goal[key].get("successes", 0)
        ax.scatter(ends[:, 0], ends[:, 1], s=14, color=color, alpha=0.7,
                   label=f"{label}: {n}/{len(ends)} successes")
    ax.add_patch(plt.Circle(cfg.goal, cfg.success_radius, fill=False, color="k"))
    ax.plot([0], [0], "k^", label="start")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title(f"skate to goal ({cfg.goal[0]:g}, {cfg.goal[1]:g}): end positions")
    return _save(fig, plt, out, "goal_end_positions.png")


def fig_goal_seeds(seed_rows: list[tuple[int, dict, dict | None]], gait: dict, out: Path) -> str:
    """Part 3's successes per training seed (sampled and deterministic) against the gait's."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4))
    x = np.arange(len(seed_rows))
    n = seed_rows[0][1]["episodes"]
    sampled = [p.get("successes", 0) for _, p, _ in seed_rows]
    det = [d.get("successes", 0) if d else np.nan for _, _, d in seed_rows]
    ax.bar(x - 0.2, sampled, 0.4, color="tab:blue", label="learned, sampled (as the paper)")
    ax.bar(x + 0.2, det, 0.4, color="tab:cyan", label="learned, deterministic")
    ax.axhline(gait.get("successes", 0), color="tab:orange", ls="--", label="open-loop gait")
    ax.axhline(np.mean(sampled), color="tab:blue", ls=":", label=f"sampled, seed mean {np.mean(sampled):.1f}")
    ax.set_xticks(x, [f"seed {seed}" for seed, _, _ in seed_rows])
    ax.set_ylim(0, n)
    ax.set_ylabel(f"successes of {n} held-out terrains")
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title("skate to goal: the paper's recipe over training seeds")
    return _save(fig, plt, out, "goal_seeds.png")


# an issue-18 results directory's columns per seed: key in its results.json rows, and legend label
SEED_ENGINE_COLUMNS = (("mujoco", "MuJoCo (sampled)"), ("deterministic", "MuJoCo (deterministic)"),
                       ("pybullet", "PyBullet"), ("warp", "Warp (CPU device)"))


def fig_seed_engines(seeds: list[dict], title: str, out: Path, fname: str = "results.png", bar: int = 95) -> str:
    """Held-out successes per training seed in each engine (rows with ``seed``, ``from`` and the
    ``SEED_ENGINE_COLUMNS`` keys, as the best-of-n results directories write them), beside the issue's bar."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 4.3))
    w = 0.2
    for k, (col, label) in enumerate(SEED_ENGINE_COLUMNS):
        ax.bar(np.arange(len(seeds)) + (k - 1.5) * w, [r[col] for r in seeds], w, label=label)
    ax.axhline(bar, color="k", ls="--", lw=1, label=f"issue's bar ({bar})")
    ax.set_xticks(range(len(seeds)), [f"seed {r['seed']}\n({r['from']})" for r in seeds])
    ax.set_ylim(40, 101)
    ax.set_ylabel("successes / 100 held-out terrains")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.2), ncol=3)  # below: the bars reach the top
    return _save(fig, plt, out, fname)


def fig_skates(sk: dict, out: Path) -> str:
    """Part 4's skate y and phi over time, learned policy beside the gait."""
    plt = _plt()
    fig, axes = plt.subplots(2, 2, figsize=(11, 5), sharex=True)
    names = ["1 FR", "2 RR", "3 RL", "4 FL"]
    for col, (tkey, okey, title) in enumerate((("policy_t", "policy_offsets", "learned fs-cs policy"),
                                               ("gait_t", "gait_offsets", "open-loop gait"))):
        t = np.array(sk[tkey])
        off = np.array(sk[okey])
        if len(t) == 0:
            continue
        for i, n in enumerate(names):
            axes[0, col].plot(t, off[:, i, 1], label=f"skate {n}")
            axes[1, col].plot(t, off[:, i, 3], label=f"skate {n}")
        axes[0, col].set_title(title)
        axes[1, col].set_xlabel("time (s)")
    axes[0, 0].set_ylabel("y offset (m)")
    axes[1, 0].set_ylabel("phi (rad)")
    axes[0, 1].legend(fontsize=7, ncol=2)
    return _save(fig, plt, out, "skates_policy_vs_gait.png")


def _value(metrics: dict, key: str) -> float:
    """A metric for a plot; NaN where absent or None (a cell whose every episode diverged has no speed)."""
    v = metrics.get(key)
    return np.nan if v is None else v


def fig_engines(results: Results, backends, out: Path) -> list[str]:
    """Part 5's train-engine x eval-engine matrices, and the friction / amplitude sweeps."""
    plt = _plt()
    matrix = {(r.policy, r.trained_on, r.evaluated_on): r.metrics for r in results.rows("matrix")}
    groups = sorted({r.policy for r in results.rows("matrix")})
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4), squeeze=False)
    for ax, g in zip(axes[0], groups):
        metric = "success_rate" if g.startswith("goal") else "mean_forward_speed_mps"
        M = np.array([[_value(matrix.get((g, tr, ev), {}), metric) for ev in backends] for tr in backends])
        im = ax.imshow(M, cmap="viridis")
        for i in range(len(backends)):
            for j in range(len(backends)):
                ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", color="w")
        ax.set_xticks(range(len(backends)), [f"eval {b}" for b in backends])
        ax.set_yticks(range(len(backends)), [f"trained {b}" for b in backends])
        ax.set_title(f"{g}: {metric}")
        fig.colorbar(im, ax=ax)
    figs = [_save(fig, plt, out, "crossengine_matrix.png")]
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for row, g in enumerate(groups[:2]):
        val = "success_rate" if g.startswith("goal") else "mean_forward_speed_mps"
        for col, knob in enumerate(("friction", "amplitude")):
            ax = axes[row, col]
            for tr in backends:
                for ev in backends:
                    pts = sorted((float(r.value), _value(r.metrics, val))
                                 for r in results.rows("sweep", policy=g, trained_on=tr, evaluated_on=ev, knob=knob))
                    if pts:
                        ax.plot(*zip(*pts), "o-", label=f"trained {tr}, eval {ev}")
            ax.set_xlabel("friction mu" if knob == "friction" else "terrain amplitude (m)")
            ax.set_ylabel("success rate" if val == "success_rate" else "forward speed (m/s)")
            ax.set_title(f"{g}: {knob} sweep")
            if ax.lines:  # a results file without this sweep: an empty panel, no legend
                ax.legend(fontsize=7)
    figs.append(_save(fig, plt, out, "mismatch_sweep.png"))
    return figs
