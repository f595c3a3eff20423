"""Figures (PNG) and ``report.md`` for a reproduction, from the parts' results
and the runs' progress.csv files. Every figure has a table with its numbers."""
from __future__ import annotations

import csv
import math
import warnings
from pathlib import Path

import numpy as np

from skatesim.envs.config import EnvConfig

SYSTEM_LABEL = {"ss": "SS", "fs-cs": "FS in CS", "fs-js": "FS in JS"}


def _curve(run_dir) -> dict[str, np.ndarray]:
    with open(Path(run_dir) / "progress.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    num = lambda v: float(v) if v not in ("", None) else math.nan  # noqa: E731
    return {k: np.array([num(r[k]) for r in rows]) for k in ("env_steps", "wall_clock_s", "mean_return",
                                                              "mean_length")}


def _group(straight: dict) -> dict[str, list[dict]]:
    groups: dict[str, list] = {}
    for name, r in straight["runs"].items():
        key = r["system"] if r["system"] != "fs-cs" else f"fs-cs ({r['ik']})"
        groups.setdefault(key, []).append({**r, "curve": _curve(r["run_dir"])})
    return groups


def _mean_std(runs: list[dict], key: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n = min(len(r["curve"]["env_steps"]) for r in runs)
    x = runs[0]["curve"]["env_steps"][:n]
    ys = np.stack([r["curve"][key][:n] for r in runs])
    # iterations before any run finished an episode are NaN in every run: a gap in the curve
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        return x, np.nanmean(ys, axis=0), np.nanstd(ys, axis=0)


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _fig_curves(groups, transfer, out: Path) -> list[str]:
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
        if transfer and key == "mean_return":
            c = _curve(transfer["run_dir"])
            ax.plot(c["env_steps"], c[key], color="tab:pink", label="ss -> fs-cs transfer")
        ax.set_xlabel("env steps")
        ax.set_ylabel(ylabel)
        ax.legend()
        ax.set_title(f"skate straight: {ylabel} (mean +- std over seeds)")
        fig.tight_layout()
        fig.savefig(out / fname, dpi=120)
        plt.close(fig)
        figs.append(fname)
    fig, ax = plt.subplots(figsize=(7, 4))
    for g, runs in groups.items():
        c = runs[0]["curve"]
        ax.plot(c["wall_clock_s"], c["mean_return"], label=g)
    ax.set_xlabel("wall-clock (s)")
    ax.set_ylabel("mean episode return")
    ax.set_title("skate straight: return vs wall-clock (seed 0)")
    ax.legend()
    fig.tight_layout()
    fig.savefig(out / "straight_return_vs_wallclock.png", dpi=120)
    plt.close(fig)
    figs.append("straight_return_vs_wallclock.png")
    return figs


def _goal_env(rc) -> EnvConfig:
    from skatesim.train.reproduce import goal_env_config

    return goal_env_config(rc, "mujoco")


def _fig_goal(goal, out: Path, rc) -> str:
    plt = _plt()
    fig, ax = plt.subplots(figsize=(6, 5))
    for key, color, label in (("policy", "tab:blue", "learned fs-cs policy"), ("gait", "tab:orange", "open-loop gait")):
        ends = np.array([e["end_position"] for e in goal[key]["per_episode"]])
        n = goal[key].get("successes", 0)
        ax.scatter(ends[:, 0], ends[:, 1], s=14, color=color, alpha=0.7,
                   label=f"{label}: {n}/{len(ends)} successes")
    cfg = _goal_env(rc)
    ax.add_patch(plt.Circle(cfg.goal, cfg.success_radius, fill=False, color="k"))
    ax.plot([0], [0], "k^", label="start")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_aspect("equal", adjustable="datalim")
    ax.legend(fontsize=8)
    ax.set_title(f"skate to goal ({cfg.goal[0]:g}, {cfg.goal[1]:g}): end positions")
    fig.tight_layout()
    fig.savefig(out / "goal_end_positions.png", dpi=120)
    plt.close(fig)
    return "goal_end_positions.png"


def _fig_skates(sk, out: Path) -> str:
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
    fig.tight_layout()
    fig.savefig(out / "skates_policy_vs_gait.png", dpi=120)
    plt.close(fig)
    return "skates_policy_vs_gait.png"


def _fig_engines(eng, backends, out: Path) -> list[str]:
    plt = _plt()
    figs = []
    groups = sorted({k.split("|")[0].rsplit("_", 1)[0] for k in eng["matrix"]})
    fig, axes = plt.subplots(1, len(groups), figsize=(5 * len(groups), 4), squeeze=False)
    for ax, g in zip(axes[0], groups):
        metric = "success_rate" if g.startswith("goal") else "mean_forward_speed_mps"
        M = np.array([[eng["matrix"].get(f"{g}_{tr}|{ev}", {}).get(metric, np.nan) for ev in backends]
                      for tr in backends])
        im = ax.imshow(M, cmap="viridis")
        for i in range(len(backends)):
            for j in range(len(backends)):
                ax.text(j, i, f"{M[i, j]:.2f}", ha="center", va="center", color="w")
        ax.set_xticks(range(len(backends)), [f"eval {b}" for b in backends])
        ax.set_yticks(range(len(backends)), [f"trained {b}" for b in backends])
        ax.set_title(f"{g}: {metric}")
        fig.colorbar(im, ax=ax)
    fig.tight_layout()
    fig.savefig(out / "crossengine_matrix.png", dpi=120)
    plt.close(fig)
    figs.append("crossengine_matrix.png")
    fig, axes = plt.subplots(2, 2, figsize=(11, 7))
    for row, g in enumerate(groups[:2]):
        val = "success" if g.startswith("goal") else "speed"
        for col, knob in enumerate(("friction", "amplitude")):
            ax = axes[row, col]
            for tr in backends:
                for ev in backends:
                    pts = sorted((float(k.split("|")[3]), v[val]) for k, v in eng["sweep"].items()
                                 if k.startswith(f"{g}_{tr}|{ev}|{knob}|"))
                    if pts:
                        ax.plot(*zip(*pts), "o-", label=f"trained {tr}, eval {ev}")
            ax.set_xlabel("friction mu" if knob == "friction" else "terrain amplitude (m)")
            ax.set_ylabel("success rate" if val == "success" else "forward speed (m/s)")
            ax.set_title(f"{g}: {knob} sweep")
            ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(out / "mismatch_sweep.png", dpi=120)
    plt.close(fig)
    figs.append("mismatch_sweep.png")
    return figs


def _fmt(v, nd=2):
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "n/a"
    return f"{v:.{nd}f}" if isinstance(v, float) else str(v)


PENDING = "*Not finished yet: run the same `skatesim reproduce` command again to complete this part.*"


def write_report(out, rc, results: dict, timings: dict) -> Path:
    """The report from whatever parts have finished (missing ones are marked pending)."""
    out = Path(out)
    L = [f"# skatesim reproduction ({rc.name})", "",
         "Bellegarda and Byl, *Training in Task Space to Speed Up and Guide Reinforcement Learning*, "
         "reproduced with skatesim. Measured values are what they are; where they differ from the paper, the "
         "table says so.", "", "## Settings", "", "| setting | value |", "| --- | --- |"]
    for k, v in rc.__dict__.items():
        L.append(f"| {k} | {v} |")
    L += ["", "## Wall-clock of every part", "", "| part | seconds |", "| --- | --- |"]
    for k, v in timings.items():
        L.append(f"| {k} | {v:.0f} |")
    L.append(f"| total | {sum(timings.values()):.0f} |")
    final: dict = {}
    L += ["", "## 1. Skate straight: sample complexity and wall-clock (paper Figs. 2-4)", ""]
    if "straight" in results:
        final = _section_straight(L, results, out)
    else:
        L.append(PENDING)
    tr = results.get("transfer", {})
    L += ["", "## 2. Transfer ss -> fs-cs (Fig. 2's pink line)", ""]
    if tr:
        L += ["| quantity | value |", "| --- | --- |",
              f"| ss policy on ss, deterministic return | {_fmt(tr.get('ss_policy_on_ss_return'), 1)} |",
              f"| ss policy on fs-cs before further training | "
              f"{_fmt(tr.get('ss_policy_on_fscs_return_before_training'), 1)} |",
              f"| after {rc.transfer_steps:,} more steps (training mean return) | "
              f"{_fmt(tr.get('final_mean_return'), 1)} |"]
    else:
        L.append(PENDING)
    L += ["", "## 3. Skate to goal under uncertainty (Fig. 5)", ""]
    goal_counts = _section_goal(L, results["goal"], rc, out) if "goal" in results else None
    if goal_counts is None:
        L.append(PENDING)
    L += ["", "## 4. Learned policy beside the open-loop gait (Fig. 6)", ""]
    if "skates" in results:
        sk_fig = _fig_skates(results["skates"], out)
        L += [f"![{sk_fig}]({sk_fig})", "",
              f"Open-loop gait speed on fs-cs: {results['skates']['gait_speed_mps']:.2f} m/s."]
    else:
        L.append(PENDING)
    L += ["", "## 5. Cross-engine matrix and mismatch sweep", ""]
    if "engines" in results:
        _section_engines(L, results["engines"], rc, out)
    else:
        L.append(PENDING)
    L += ["", "## 6. The ss policy on ss and on fs-cs over terrain amplitude (paper Sec. on terrain)", ""]
    amp_rows = (results.get("amplitude") or {}).get("rows")
    if amp_rows:
        _section_amplitude(L, amp_rows, out)
    else:
        L.append(PENDING)
    _section_claims(L, final, tr, goal_counts, rc)
    if amp_rows:
        from skatesim.train.amplitude import CLAIM, amplitude_claim

        L.append(f"| {CLAIM} | " + " | ".join(amplitude_claim(amp_rows)) + " |")
    _section_goals(L, final, goal_counts, results.get("engines"), timings, rc, results.get("goal"))
    path = out / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path


def _section_straight(L, results, out) -> dict:
    groups = _group(results["straight"])
    figs = _fig_curves(groups, results.get("transfer"), out)
    L += [f"![{f}]({f})" for f in figs]
    L += ["", "| system | seeds | final mean return (mean +- std) | final mean episode length | "
          "wall-clock per run (s) | env steps/s |", "| --- | --- | --- | --- | --- | --- |"]
    final = {}
    for g, runs in groups.items():
        r_ = [float(r["final_mean_return"]) for r in runs]
        l_ = [float(r["final_mean_length"]) for r in runs]
        w_ = [float(r["wall_clock_s"]) for r in runs]
        steps = runs[0]["curve"]["env_steps"][-1]
        final[g] = (np.nanmean(r_), np.nanmean(l_), np.mean(w_), steps / np.mean(w_))
        L.append(f"| {g} | {len(runs)} | {np.nanmean(r_):.1f} +- {np.nanstd(r_):.1f} | {np.nanmean(l_):.0f} | "
                 f"{np.mean(w_):.0f} | {steps / np.mean(w_):,.0f} |")
    return final


def _section_goal(L, goal, rc, out) -> tuple[int, int, int]:
    goal_fig = _fig_goal(goal, out, rc)
    ps, gs = goal["policy"].get("successes", 0), goal["gait"].get("successes", 0)
    n = goal["policy"]["episodes"]
    L += [f"![{goal_fig}]({goal_fig})", "",
          f"Trained {rc.goal_steps:,} steps on amplitude 0.1 m, period 2 pi m, mu in [0.5, 1], shift in [-1, 1] m; "
          f"evaluated (stochastic policy, as the paper) on {n} held-out terrains with amplitude in [0, 0.2] m and "
          f"mu in [0.5, 1].", "", "| controller | successes | mean return | fell rate |", "| --- | --- | --- | --- |",
          f"| learned fs-cs policy | {ps}/{n} | {goal['policy']['mean_return']:.2f} | {goal['policy']['fell_rate']:.2f} |",
          f"| open-loop gait | {gs}/{goal['gait']['episodes']} | {goal['gait']['mean_return']:.2f} | "
          f"{goal['gait']['fell_rate']:.2f} |"]
    det = goal.get("policy_deterministic")
    if det:
        L.insert(len(L) - 1, f"| learned fs-cs policy, deterministic (its mode) | {det['successes']}/{det['episodes']} "
                             f"| {det['mean_return']:.2f} | {det['fell_rate']:.2f} |")
    L += ["", "How the failures end (x measured along the start-goal line):", "",
          "| controller | failures | fell | timed out | ended past the goal | ended short of it | ended beside it |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for key, label in (("policy", "learned fs-cs policy"), ("policy_deterministic", "learned, deterministic"),
                       ("gait", "open-loop gait")):
        if key in goal:
            f = failure_breakdown(goal[key]["per_episode"], _goal_env(rc))
            L.append(f"| {label} | {f['failures']} | {f['fell']} | {f['timed_out']} | {f['past']} | "
                     f"{f['short']} | {f['beside']} |")
    return ps, gs, n


def failure_breakdown(episodes: list[dict], cfg: EnvConfig) -> dict:
    """Unsuccessful skate-to-goal episodes (run in ``cfg``) by how they ended: fell or
    ran out of time, and where the body stopped relative to the goal circle."""
    gx, r = cfg.goal[0], cfg.success_radius
    failed = [e for e in episodes if not e["success"]]
    x = np.array([e["end_position"][0] for e in failed])
    return {"failures": len(failed), "fell": sum(bool(e["fell"]) for e in failed),
            "timed_out": sum(e["length"] >= cfg.episode_length and not e["fell"] for e in failed),
            "past": int((x > gx + r).sum()), "short": int((x < gx - r).sum()),
            "beside": int((np.abs(x - gx) <= r).sum())}


def _section_engines(L, eng, rc, out) -> None:
    L += [f"![{f}]({f})" for f in _fig_engines(eng, rc.backends, out)]
    L += ["", "| policy | trained on | evaluated on | mean return | forward speed (m/s) | success rate | fell rate |",
          "| --- | --- | --- | --- | --- | --- | --- |"]
    for k, v in eng["matrix"].items():
        name, ev = k.split("|")
        pol, trn = name.rsplit("_", 1)
        L.append(f"| {pol} | {trn} | {ev} | {v['mean_return']:.2f} | {v['mean_forward_speed_mps']:.2f} | "
                 f"{_fmt(v.get('success_rate'))} | {v['fell_rate']:.2f} |")
    if eng.get("heldout"):
        L += ["", "Skate-to-goal policies on part 3's held-out terrains (stochastic, as part 3):", "",
              "| policy / trained on | evaluated on | successes | fell rate |", "| --- | --- | --- | --- |"]
        for k, v in eng["heldout"].items():
            name, ev = k.split("|")
            L.append(f"| {name} | {ev} | {v['successes']}/{v['episodes']} | {v['fell_rate']:.2f} |")
    L += ["", "| policy / trained on | evaluated on | knob | value | speed (m/s) | success |",
          "| --- | --- | --- | --- | --- | --- |"]
    for k, v in eng["sweep"].items():
        name, ev, knob, val = k.split("|")
        L.append(f"| {name} | {ev} | {knob} | {val} | {v['speed']:.2f} | {_fmt(v['success'])} |")


def _section_amplitude(L, rows, out) -> None:
    from skatesim.train.amplitude import amplitude_table, plot_amplitude_sweep

    fig = plot_amplitude_sweep(rows, Path(out) / "amplitude_sweep.png").name
    L += [f"![{fig}]({fig})", "", "The ss skate-straight policy of part 1 (first seed), deterministic, on ss and "
          "on fs-cs through the IK table without further training:", ""] + amplitude_table(rows)


def _section_claims(L, final, tr, goal_counts, rc) -> None:
    L += ["", "## The paper's claims, measured here", "", "| paper's claim | measured here | holds? |",
          "| --- | --- | --- |"]
    ss_r, fscs_r, js_r = (final.get(g, (math.nan,) * 4)[0] for g in ("ss", "fs-cs (table)", "fs-js"))
    ratio = min(ss_r, fscs_r) / js_r if js_r and js_r > 0 else math.inf
    L.append(f"| returns much higher in Cartesian space (ss, fs-cs) than joint space (fs-js) | final returns "
             f"ss {ss_r:.1f}, fs-cs {fscs_r:.1f}, fs-js {js_r:.1f} (min CS / JS = {_fmt(ratio)}) | "
             f"{'yes' if ss_r > js_r and fscs_r > js_r else 'no'} |")
    js_len = final.get("fs-js", (0, math.nan))[1]
    L.append(f"| fs-js episodes end early (self-collision, non-skate contact) | fs-js mean length {js_len:.0f} "
             f"of {rc.episode_length} | {'yes' if js_len < 0.99 * rc.episode_length else 'no'} |")
    rates = {g: final[g][3] for g in ("ss", "fs-cs (table)", "fs-js") if g in final}
    fastest = max(rates, key=rates.get) if rates else "n/a"
    L.append("| ss is fastest in wall-clock | training env steps/s (same steps for all three): "
             + ", ".join(f"{g} {r:,.0f}" for g, r in rates.items()) + f" | {'yes' if fastest == 'ss' else 'no'} |")
    t_tab = final.get("fs-cs (table)", (0, 0, 0, math.nan))[3]
    t_fun = final.get("fs-cs (function)", (0, 0, 0, math.nan))[3]
    t_cache = final.get("fs-cs (cache)", (0, 0, 0, math.nan))[3]
    L.append(f"| IK table overhead small, live IK large | fs-cs env steps/s: table {t_tab:,.0f}, cache "
             f"{t_cache:,.0f}, function {t_fun:,.0f} | "
             f"{'table faster than live IK' if t_tab > t_fun else 'live IK as fast as the table here'} |")
    pre, own = tr.get("ss_policy_on_fscs_return_before_training"), tr.get("ss_policy_on_ss_return")
    holds = "no" if pre is None or own is None else (
        "yes" if 0 < pre < own else "above zero, not below ss on ss" if pre > 0 else "no")
    L.append(f"| transfer ss -> fs-cs starts well above zero, below ss on ss | {_fmt(pre, 1)} vs "
             f"{_fmt(own, 1)} | {holds} |")
    if goal_counts is not None:
        ps, gs, n = goal_counts
        L.append(f"| skate to goal: 57 vs 23 successes of 100 (policy vs open-loop) | {ps} vs {gs} of {n} | "
                 f"{'yes' if ps > gs else 'no'} |")
    else:
        L.append("| skate to goal: 57 vs 23 successes of 100 (policy vs open-loop) | pending | |")


def engine_success_loss(eng: dict, backends) -> dict[str, float]:
    """Skate-to-goal success points lost when a policy moves from its training engine to the
    other: on the training distribution (matrix) and on the held-out terrains."""
    out = {}
    held = {k: 100 * v["successes"] / v["episodes"] for k, v in eng.get("heldout", {}).items()}
    match = {k: 100 * v["success_rate"] for k, v in eng["matrix"].items() if v.get("success_rate") is not None}
    for label, rates in (("", match), (", held-out", held)):
        for trn in backends:
            home = rates.get(f"goal_fs-cs_{trn}|{trn}")
            for ev in backends:
                away = rates.get(f"goal_fs-cs_{trn}|{ev}")
                if ev != trn and home is not None and away is not None:
                    out[f"{trn} -> {ev}{label}"] = home - away
    return out


def _section_goals(L, final, goal_counts, eng, timings, rc, goal=None) -> None:
    """The project's own targets for this reproduction, met or not."""
    L += ["", "## Project goals for the full run", "", "| goal | measured | met? |", "| --- | --- | --- |"]
    if goal_counts is not None:
        ps, gs, n = goal_counts
        det = (goal or {}).get("policy_deterministic")
        shown = f"{ps} (deterministic {det['successes']})" if det else f"{ps}"
        L.append(f"| policy reaches the goal in >= 85 of 100 (stochastic, as the paper), gait far below | "
                 f"{shown} vs {gs} of {n} | "
                 f"{'yes' if ps >= 0.85 * n else 'no'} |")
    js = final.get("fs-js", (math.nan,))[0]
    cs = {g: final[g][0] for g in ("ss", "fs-cs (table)") if g in final}
    if cs and js > 0:
        L.append("| ss and fs-cs returns >= 3x fs-js at the end | " + ", ".join(
            f"{g} {v / js:.2f}x" for g, v in cs.items()) + f" | {'yes' if min(cs.values()) >= 3 * js else 'no'} |")
    if eng:
        loss = engine_success_loss(eng, rc.backends)
        if loss:
            L.append("| skate-to-goal policy loses <= 15 success points in the other engine | " + ", ".join(
                f"{k}: {v:+.0f}" for k, v in loss.items()) + f" | {'yes' if max(loss.values()) <= 15 else 'no'} |")
    total = sum(timings.values())
    finished = all(p in timings for p in ("straight", "transfer", "goal", "skates", "engines"))
    L.append(f"| full reproduction within 90 minutes | {total / 60:.0f} min (sum of parts"
             f"{'' if finished else ' finished so far'}) | "
             f"{('yes' if total <= 5400 else 'no') if finished else ('no' if total > 5400 else 'pending')} |")
