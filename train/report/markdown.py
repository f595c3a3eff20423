"""``report.md`` for a reproduction, from its results file only (``DIR/results.json``).

Every figure (``figures.py``) has a table with its numbers; the claims and their
thresholds are ``claims.CLAIMS``."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from skatesim.train.report.claims import fmt, judge_claims
from skatesim.train.report.evidence import (Evidence, engine_transfer_losses, failure_breakdown, goal_env, goal_rows,
                                     goal_seed_rows, off_terrain_note, training_groups, training_stats)
from skatesim.train.report.figures import fig_curves, fig_engines, fig_goal, fig_goal_seeds, fig_skates
from skatesim.train.evaluation.results import Results
from skatesim.train.evaluation.amplitude import amplitude_table, plot_amplitude_sweep
from skatesim.train.ppo.config import PPOConfig

PENDING = "*Not finished yet: run the same `skatesim reproduce` command again to complete this part.*"


def _table(L: list, header: tuple[str, ...]) -> None:
    L += ["| " + " | ".join(header) + " |", "| " + " | ".join("---" for _ in header) + " |"]


def write_report(out) -> Path:
    """``out/report.md`` and its figures from ``out/results.json`` (parts not finished are marked pending)."""
    out = Path(out)
    res = Results.load(out)
    cfg, timings = res.config, res.timings
    L = [f"# skatesim reproduction ({cfg['name']})", "",
         "Bellegarda and Byl, *Training in Task Space to Speed Up and Guide Reinforcement Learning*, "
         "reproduced with skatesim. Measured values are what they are; where they differ from the paper, the "
         "table says so.", "", "## Settings", ""]
    _table(L, ("setting", "value"))
    L += [f"| {k} | {v} |" for k, v in cfg.items()]
    L += _ppo_batch_note(cfg)
    L += ["", "## Wall-clock of every part", ""]
    _table(L, ("part", "seconds"))
    L += [f"| {k} | {v:.0f} |" for k, v in timings.items()]
    L.append(f"| total | {sum(timings.values()):.0f} |")
    sections = (("## 1. Skate straight: sample complexity and wall-clock (paper Figs. 2-4)", "training",
                 _section_straight),
                ("## 2. Transfer ss -> fs-cs (Fig. 2's pink line)", "transfer", _section_transfer),
                ("## 3. Skate to goal under uncertainty (Fig. 5)", "goal", _section_goal),
                ("## 4. Learned policy beside the open-loop gait (Fig. 6)", "skates", _section_skates),
                ("## 5. Cross-engine matrix and mismatch sweep", "matrix", _section_engines),
                ("## 6. The ss policy on ss and on fs-cs over terrain amplitude", "amplitude", _section_amplitude))
    for title, kind, section in sections:
        L += ["", title, ""]
        if res.has(kind):
            section(L, res, out)
        else:
            L.append(PENDING)
    evidence = Evidence.from_results(res)
    for title, table in (("The paper's claims, measured here", "paper"), ("Project goals for the full run", "goals")):
        L += ["", f"## {title}", ""]
        _table(L, ("paper's claim", "measured here", "holds?") if table == "paper" else ("goal", "measured", "met?"))
        L += [f"| {v.claim} | {v.measured} |" + (f" {v.holds} |" if v.holds else " |")
              for v in judge_claims(evidence, table)]
    path = out / "report.md"
    path.write_text("\n".join(L) + "\n")
    return path


def _section_straight(L, res: Results, out: Path) -> None:
    groups = training_groups(res)
    tr = res.one("transfer")
    L += [f"![{f}]({f})" for f in fig_curves(groups, tr.metrics["curve"] if tr else None, out)]
    L.append("")
    _table(L, ("system", "seeds", "final mean return (mean +- std)", "final mean episode length",
               "wall-clock per run (s)", "env steps/s"))
    for g, s in training_stats(groups).items():
        L.append(f"| {g} | {s.seeds} | {s.mean_return:.1f} +- {s.return_std:.1f} | {s.mean_length:.0f} | "
                 f"{s.wall_clock_s:.0f} | {s.steps_per_s:,.0f} |")


def _section_transfer(L, res: Results, out: Path) -> None:
    tr = res.one("transfer").metrics
    _table(L, ("quantity", "value"))
    L += [f"| ss policy on ss, deterministic return | {fmt(tr.get('ss_policy_on_ss_return'), 1)} |",
          f"| ss policy on fs-cs before further training | "
          f"{fmt(tr.get('ss_policy_on_fscs_return_before_training'), 1)} |",
          f"| after {res.config['transfer_steps']:,} more steps (training mean return) | "
          f"{fmt(tr.get('final_mean_return'), 1)} |"]


def _goal_row(label: str, r: dict) -> str:
    return f"| {label} | {r.get('successes', 0)}/{r['episodes']} | {r['mean_return']:.2f} | {r['fell_rate']:.2f} |"


def _section_goal(L, res: Results, out: Path) -> None:
    goal, env = goal_rows(res), goal_env(res)
    goal_fig = fig_goal(goal, env, out)
    L += [f"![{goal_fig}]({goal_fig})", "",
          f"Trained {res.config['goal_steps']:,} steps on amplitude 0.1 m, period 2 pi m, mu in [0.5, 1], shift in "
          f"[-1, 1] m; evaluated (stochastic policy, as the paper) on {goal['policy']['episodes']} held-out terrains "
          f"with amplitude in [0, 0.2] m and mu in [0.5, 1].", ""]
    _table(L, ("controller", "successes", "mean return", "fell rate"))
    L.append(_goal_row("learned fs-cs policy", goal["policy"]))
    if goal.get("policy_deterministic"):
        L.append(_goal_row("learned fs-cs policy, deterministic (its mode)", goal["policy_deterministic"]))
    L += [_goal_row("open-loop gait", goal["gait"]), ""]
    _goal_seeds(L, res, goal, out)
    L += ["How the failures end (x measured along the start-goal line):", ""]
    _table(L, ("controller", "failures", "fell", "timed out", "ended past the goal", "ended short of it",
               "ended beside it"))
    for key, label in (("policy", "learned fs-cs policy"), ("policy_deterministic", "learned, deterministic"),
                       ("gait", "open-loop gait")):
        if key in goal:
            f = failure_breakdown(goal[key]["per_episode"], env)
            L.append(f"| {label} | {f['failures']} | {f['fell']}{off_terrain_note(f)} | {f['timed_out']} | {f['past']} | "
                     f"{f['short']} | {f['beside']} |")


def _goal_seeds(L, res: Results, goal: dict, out: Path) -> None:
    """The paper's recipe per training seed: one seed's count is not the recipe's result."""
    rows = goal_seed_rows(res)
    n, gait = goal["policy"]["episodes"], goal["gait"].get("successes", 0)
    if len(rows) > 1:
        L += [f"![goal_seeds]({fig_goal_seeds(rows, goal['gait'], out)})", ""]
    L += [f"The paper's recipe over {len(rows)} training seed{'s' if len(rows) > 1 else ''} (the table above is "
          f"seed {rows[0][0]}'s), on the same {n} held-out terrains:", ""]
    _table(L, ("training seed", "successes, sampled", "successes, deterministic", "sampled beats the gait"))
    for seed, p, d in rows:
        L.append(f"| {seed} | {p.get('successes', 0)}/{n} | {d.get('successes', 0) if d else '-'}/{n} | "
                 f"{'yes' if p.get('successes', 0) > gait else 'no'} |")
    sampled = [p.get("successes", 0) for _, p, _ in rows]
    dets = [d.get("successes", 0) for _, _, d in rows if d]
    if len(rows) > 1:
        L.append(f"| mean +- std | {np.mean(sampled):.1f} +- {np.std(sampled):.1f} | "
                 f"{np.mean(dets):.1f} +- {np.std(dets):.1f} | {sum(s > gait for s in sampled)} of {len(rows)} |")
    L.append("")


def _ppo_batch_note(cfg: dict) -> list[str]:
    """Which PPO batch settings the Warp runs changed with their number of environments, and why."""
    steps, mini, n = cfg.get("warp_steps_per_update"), cfg.get("warp_num_mini_batches"), cfg.get("warp_num_envs")
    if not (steps or mini or n):
        return []
    base = PPOConfig()
    steps, mini, n = steps or base.steps_per_update, mini or base.num_mini_batches, n or cfg["num_envs"]
    return ["", f"Runs on the Warp backend use {n} environments. Two PPO batch settings change with that "
            f"number, every other setting (network, discrete actions, eps, episode length, epochs, learning rate, "
            f"clip) is the paper's: transitions per update {base.steps_per_update} -> {steps} "
            f"({max(1, round(steps / n))} steps per env; the paper's {base.steps_per_update} would be under one "
            f"step per env, every return bootstrapped from the critic after one step), and mini-batches "
            f"{base.num_mini_batches} -> {mini} (a mini-batch of {steps // mini} transitions against the paper's "
            f"{base.steps_per_update // base.num_mini_batches}, and the same number of gradient steps per env "
            f"step, so the learning rate and clip range keep their meaning)."]


def _section_skates(L, res: Results, out: Path) -> None:
    sk = res.one("skates").metrics
    sk_fig = fig_skates(sk, out)
    L += [f"![{sk_fig}]({sk_fig})", "", f"Open-loop gait speed on fs-cs: {sk['gait_speed_mps']:.2f} m/s."]


def _section_engines(L, res: Results, out: Path) -> None:
    L += [f"![{f}]({f})" for f in fig_engines(res, res.config["backends"], out)]
    L.append("")
    _table(L, ("policy", "trained on", "evaluated on", "mean return", "forward speed (m/s)", "success rate",
               "fell rate", "diverged"))
    for r in res.rows("matrix"):
        v = r.metrics
        L.append(f"| {r.policy} | {r.trained_on} | {r.evaluated_on} | {v['mean_return']:.2f} | "
                 f"{fmt(v['mean_forward_speed_mps'])} | {fmt(v.get('success_rate'))} | {v['fell_rate']:.2f} | "
                 f"{v.get('diverged', 0)} |")
    losses = engine_transfer_losses(res, res.config["backends"])
    if losses:
        L += ["", "Transfer loss for every ordered pair of engines (the figure in the training engine minus the "
              "same figure in the other; positive: worse there):", ""]
        _table(L, ("policy", "trained on", "evaluated on", "figure", "in its engine", "there", "loss"))
        L += [f"| {r['policy']} | {r['trained_on']} | {r['evaluated_on']} | {r['metric']} | {r['home']:.2f} | "
              f"{r['away']:.2f} | {r['loss']:+.2f} |" for r in losses]
    if res.has("heldout"):
        L += ["", "Skate-to-goal policies on part 3's held-out terrains (stochastic, as part 3):", ""]
        _table(L, ("policy / trained on", "evaluated on", "successes", "fell rate"))
        L += [f"| {r.policy}_{r.trained_on} | {r.evaluated_on} | {r.metrics['successes']}/{r.metrics['episodes']} | "
              f"{r.metrics['fell_rate']:.2f} |" for r in res.rows("heldout")]
    L.append("")
    _table(L, ("policy / trained on", "evaluated on", "knob", "value", "speed (m/s)", "success", "diverged"))
    L += [f"| {r.policy}_{r.trained_on} | {r.evaluated_on} | {r.knob} | {r.value} | "
          f"{fmt(r.metrics['mean_forward_speed_mps'])} | {fmt(r.metrics.get('success_rate'))} | "
          f"{r.metrics.get('diverged', 0)} |" for r in res.rows("sweep")]



def _section_amplitude(L, res: Results, out: Path) -> None:
    rows = [r.metrics for r in res.rows("amplitude")]
    fig = plot_amplitude_sweep(rows, Path(out) / "amplitude_sweep.png").name
    L += [f"![{fig}]({fig})", "", "The ss skate-straight policy of part 1 (first seed), deterministic, on ss and "
          "on fs-cs through the IK table without further training:", ""] + amplitude_table(rows)
