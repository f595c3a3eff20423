"""ss policies on the full robot (issue 49, item 5), in MuJoCo and PyBullet, per ss run (latest checkpoint):

    nice -n 10 python benchmarks/transfer_study.py --runs RUN [RUN ...] --out FOLDER

1. zero-shot: deterministic flat skate-straight on the run's own system and on fs-cs, joint slew and task slew;
2. transfer: fs-cs (task slew) trained 200,704 steps from the policy in MuJoCo, as ``skatesim train --system
   fs-cs --init-from RUN --steps 200704 --set env.reference_slew=task``, beside the shipped fs-cs curve;
3. the amplitude sweep (train/evaluation/amplitude.py) on the own system and on fs-cs (task slew), and the
   steep-terrain claim judged on every seed's episodes together.
Writes FOLDER/transfer.json (each cell as it ends: a re-run skips the cells it holds; processes given other
--backends may share a FOLDER), transfer.md and transfer.png; progress and ETA on stderr.
"""
from __future__ import annotations

import argparse
import fcntl
import json
import math
import os
import sys
import time
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np
from skatesim.train.evaluation.amplitude import SYSTEMS as SWEEP_ROWS
from skatesim.train.evaluation.amplitude import amplitude_claim, amplitude_sweep
from skatesim.train.evaluation.evaluate import evaluate
from skatesim.train.ppo.config_io import read_config
from skatesim.train.ppo.training import train
from skatesim.train.report.sources import read_curve as progress_columns
from skatesim.train.runs.checkpoints import latest_checkpoint
from skatesim.train.runs.figures import pyplot, save_figure
from skatesim.train.runs.provenance import read_environment, software_environment
from skatesim.train.runs.rundir import atomic_write_bytes

from skatesim.pretrained import curve_path
from skatesim.progress import format_eta

CASES = {"own": {}, "fs-cs-joint": {"system": "fs-cs", "reference_slew": "joint"},
         "fs-cs-task": {"system": "fs-cs", "reference_slew": "task"}}
PARTS = ("zero-shot", "transfer", "amplitude")
SCRATCH = "straight_fs-cs_mujoco_paper"  # fs-cs from scratch: the full reproduction's part 1, seed 0
WANT_SPEED, WANT_RETURN = 0.6, 0.5  # issue 49's acceptance: fs-cs / own system, seed means
# relative cost of one cell (for the ETA only): what one took on the 2-core machine
COST = {("zero-shot", "mujoco"): 1.0, ("zero-shot", "pybullet"): 2.7, ("amplitude", "mujoco"): 0.8,
        ("amplitude", "pybullet"): 1.7, ("transfer", "mujoco"): 5.0}


@dataclass(frozen=True)
class StudyConfig:
    """What the study measures; the defaults are the issue's (the test shrinks them)."""
    episodes: int = 10
    backends: tuple[str, ...] = ("mujoco", "pybullet")
    parts: tuple[str, ...] = PARTS
    amplitudes: tuple[float, ...] = (0.0, 0.1, 0.25)
    transfer_backend: str = "mujoco"
    transfer_steps: int = 200_704
    env: dict = field(default_factory=dict)  # EnvConfig fields set in every evaluation (a test's short episodes)
    train_dir: str | None = None  # where the transfer runs go (default FOLDER/runs)
    scratch_curve: str | None = None  # progress.csv of fs-cs from scratch (default: the shipped policy's)


def _say(msg: str) -> None:
    print(f"[transfer-study] {msg}", file=sys.stderr, flush=True)


def _load(path: Path) -> dict:
    return json.loads(path.read_text()) if path.is_file() else {}


@contextmanager
def _held(out: Path):
    """FOLDER held against the other processes writing into it (a lock on the folder: no file left behind)."""
    out.mkdir(parents=True, exist_ok=True)
    fd = os.open(out, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)


def record_cell(out: Path, key: str, value: dict) -> None:
    """Add a finished cell to FOLDER/transfer.json, re-read while held: another process's cells survive."""
    with _held(out):
        data = _load(out / "transfer.json")
        data.setdefault("cells", {})[key] = value
        atomic_write_bytes(out / "transfer.json", json.dumps(data, indent=1).encode())


def run_info(run: Path) -> dict:
    """A run's name, system, seed, latest checkpoint and the machine it trained on (environment.json)."""
    cfg = read_config(run / "config.yaml")
    if (ck := latest_checkpoint(run)) is None:
        raise FileNotFoundError(f"run '{run}' has no checkpoint")
    return {"name": run.name, "run_dir": str(run), "system": cfg.env.system, "seed": cfg.seed, "checkpoint": str(ck),
            "total_steps": cfg.total_steps, "environment": (read_environment(run) or [None])[-1]}


def plan(runs: list[dict], sc: StudyConfig) -> list[tuple[str, str, dict, str]]:
    """Every cell: (key, part, run, engine)."""
    cells = []
    for r in runs:
        if "zero-shot" in sc.parts:
            cells += [(f"zero-shot/{r['name']}/{b}/{c}", "zero-shot", r, b) for b in sc.backends for c in CASES]
        if "transfer" in sc.parts and sc.transfer_backend in sc.backends:
            cells.append((f"transfer/{r['name']}", "transfer", r, sc.transfer_backend))
        if "amplitude" in sc.parts:
            cells += [(f"amplitude/{r['name']}/{b}/{a:g}", "amplitude", r, b) for b in sc.backends for a in sc.amplitudes]
    return cells


def _zero_shot(r: dict, backend: str, case: str, sc: StudyConfig) -> dict:
    e = evaluate(r["checkpoint"], backend=backend, episodes=sc.episodes, overrides={**CASES[case], **sc.env})
    return {"run": r["name"], "backend": backend, "case": case, "trained_on": e["trained_on"],
            "evaluated_on": e["evaluated_on"], "reference_slew": e["reference_slew"],
            "speed": e["mean_forward_speed_mps"], "return": e["mean_return"], "fell_rate": e["fell_rate"],
            "episodes": e["episodes"], "diverged": e["diverged"]}


def _amplitude(r: dict, backend: str, amp: float, sc: StudyConfig) -> dict:
    over = {"ss": {"system": r["system"], **sc.env}, "fs-cs": {"reference_slew": "task", **sc.env}}
    rows = amplitude_sweep(r["checkpoint"], [amp], backends=(backend,), episodes=sc.episodes, overrides=over)
    return {"run": r["name"], "rows": rows, "own_system": r["system"], "fs-cs_reference_slew": "task"}


def read_curve(progress_csv: Path) -> list[tuple[int, float]]:
    """(env steps, training mean return) of every row whose return is known."""
    c = progress_columns(progress_csv)
    return [(int(s), v) for s, v in zip(c["env_steps"], c["mean_return"]) if math.isfinite(v)]


def return_at(curve: list[tuple[int, float]], steps: int) -> float | None:
    """The training mean return of the last row at or before ``steps``."""
    return before[-1] if (before := [v for s, v in curve if s <= steps]) else None


def _transfer(r: dict, sc: StudyConfig, out: Path) -> dict:
    run_dir = Path(sc.train_dir or out / "runs") / f"{r['name']}_to_fs-cs"
    src = read_config(Path(r["run_dir"]) / "config.yaml")
    cfg = replace(src, env=src.env.replace(system="fs-cs", reference_slew="task", backend=sc.transfer_backend),
                  total_steps=sc.transfer_steps, init_from=r["checkpoint"], average_from=None)
    resume = (run_dir / "config.yaml").is_file() and latest_checkpoint(run_dir) is not None
    s = train(None if resume else cfg, run_dir, resume=resume, label=f"transfer {r['name']}")
    after = evaluate(str(latest_checkpoint(run_dir)), backend=sc.transfer_backend, episodes=sc.episodes,
                     overrides=sc.env)
    curve = read_curve(run_dir / "progress.csv")
    first = curve[0] if curve else (None, None)  # the first finished episodes' mean (1000-step episodes: 64 k steps)
    return {"run": r["name"], "run_dir": str(run_dir), "source": r["checkpoint"], "env_steps": s.env_steps,
            "environment": (read_environment(run_dir) or [None])[-1], "wall_clock_s": s.wall_clock_s,
            "first_training_return": first[1], "first_training_return_steps": first[0],
            "final_training_return": return_at(curve, s.env_steps), "after_return": after["mean_return"],
            "after_speed": after["mean_forward_speed_mps"], "after_fell_rate": after["fell_rate"], "curve": curve}


def run_cell(part: str, key: str, r: dict, backend: str, sc: StudyConfig, out: Path) -> dict:
    """Measure one cell."""
    return (_zero_shot(r, backend, key.rsplit("/", 1)[1], sc) if part == "zero-shot" else _transfer(r, sc, out)
            if part == "transfer" else _amplitude(r, backend, float(key.rsplit("/", 1)[1]), sc))


def run_study(runs, out, sc: StudyConfig = StudyConfig()) -> dict:
    """Measure every cell not yet in FOLDER/transfer.json, then write the summary, tables and figure."""
    out = Path(out)
    infos = [run_info(Path(r)) for r in runs]
    names = [i["name"] for i in infos]
    if len(set(names)) != len(names):
        raise ValueError(f"--runs: two runs share a folder name ({', '.join(names)}); the cells are named by it")
    cells = plan(infos, sc)
    done = _load(out / "transfer.json").get("cells", {})
    todo = [c for c in cells if c[0] not in done]
    _say(f"{len(cells)} cells, {len(cells) - len(todo)} already in {out / 'transfer.json'}, {len(todo)} to run")
    left = sum(COST.get((p, b), 1.0) for _, p, _, b in todo)
    spent_cost, t0 = 0.0, time.time()
    for k, (key, part, r, backend) in enumerate(todo, 1):
        t = time.time()
        value = run_cell(part, key, r, backend, sc, out)
        value["wall_s"] = round(time.time() - t, 1)
        record_cell(out, key, value)
        cost = COST.get((part, backend), 1.0)
        spent_cost, left = spent_cost + cost, left - cost
        eta = (time.time() - t0) / spent_cost * left
        _say(f"{k}/{len(todo)} {key} ({value['wall_s']:.0f} s) | ETA {format_eta(eta)}")
    return finish(out, infos, sc)


def finish(out: Path, infos: list[dict], sc: StudyConfig) -> dict:
    """Summaries, transfer.md and transfer.png from the cells in FOLDER/transfer.json."""
    with _held(out):
        data = _load(out / "transfer.json")
        data.update({"study": asdict(sc), "runs": {i["name"]: i for i in infos}, "machine": software_environment()})
        data["summary"] = summarise(data, _scratch(sc))
        atomic_write_bytes(out / "transfer.json", json.dumps(data, indent=1).encode())
    write_markdown(data, out / "transfer.md")
    draw_figure(data, out / "transfer.png")
    return data


def _mean(values) -> float | None:
    return float(np.mean(kept)) if (kept := [v for v in values if v is not None]) else None


def _ratio(a, b) -> float | None:
    return None if a is None or not b else a / b


def zero_shot_summary(cells: dict, names: list[str], backend: str) -> dict:
    """Per seed and seed means of speed and return per case, and fs-cs / own system of the means."""
    per = {n: {c: cells.get(f"zero-shot/{n}/{backend}/{c}") for c in CASES} for n in names}
    per = {n: v for n, v in per.items() if all(v.values())}
    if not per:
        return {}
    means = {c: {q: _mean(per[n][c][q] for n in per) for q in ("speed", "return", "fell_rate")} for c in CASES}
    out = {"seeds": sorted(per), "means": means}
    for c in ("fs-cs-joint", "fs-cs-task"):
        out[f"speed_ratio_{c}"] = _ratio(means[c]["speed"], means["own"]["speed"])
        out[f"return_ratio_{c}"] = _ratio(means[c]["return"], means["own"]["return"])
        out[f"seed_speed_ratios_{c}"] = {n: _ratio(per[n][c]["speed"], per[n]["own"]["speed"]) for n in per}
    return out


def pooled_rows(cells: dict, names: list[str], backend: str | None = None) -> list[dict]:
    """The amplitude rows of every seed merged per engine, system and amplitude: the mean and
    std over all their episodes (what one policy's rows would be with the seeds' episodes)."""
    groups: dict[tuple, list[dict]] = {}
    for key, cell in cells.items():
        if key.startswith("amplitude/") and cell["run"] in names:
            for row in cell["rows"]:
                if backend in (None, row["backend"]):
                    groups.setdefault((row["backend"], row["system"], row["amplitude"]), []).append(row)
    out = []
    for (b, system, amp), rows in sorted(groups.items()):
        ok = [r for r in rows if r["speed"] is not None]
        n = sum(r["episodes"] for r in ok)
        mean = sum(r["episodes"] * r["speed"] for r in ok) / n if n else None
        var = sum(r["episodes"] * (r["speed_std"] ** 2 + r["speed"] ** 2) for r in ok) / n - mean ** 2 if n else None
        out.append({"backend": b, "system": system, "amplitude": amp, "speed": mean,
                    "speed_std": None if var is None else math.sqrt(max(var, 0.0)), "episodes": n,
                    "fell_rate": float(np.mean([r["fell_rate"] for r in rows])),
                    "diverged": sum(r["diverged"] for r in rows), "seeds": len(rows)})
    return out


def summarise(data: dict, scratch: dict) -> dict:
    """Zero-shot ratios per engine, the transfer beside fs-cs from scratch, the steep-terrain claim."""
    cells, names, study = data.get("cells", {}), list(data["runs"]), data["study"]
    zs = {b: zero_shot_summary(cells, names, b) for b in study["backends"]}
    acceptance = {b: {"speed_ratio": z.get("speed_ratio_fs-cs-task"), "return_ratio": z.get("return_ratio_fs-cs-task"),
                      "speed_ok": (z.get("speed_ratio_fs-cs-task") or 0) >= WANT_SPEED,
                      "return_ok": (z.get("return_ratio_fs-cs-task") or 0) >= WANT_RETURN} for b, z in zs.items() if z}
    tb = study["transfer_backend"]
    transfer = {n: {**{k: v for k, v in cells[f"transfer/{n}"].items() if k != "curve"},  # the curve stays in cells
                    "start_return": (cells.get(f"zero-shot/{n}/{tb}/fs-cs-task") or {}).get("return")}
                for n in names if f"transfer/{n}" in cells}
    claims = {"per_seed": {}}
    for n in names:
        rows = sorted((row for k, c in cells.items() if k.startswith(f"amplitude/{n}/") for row in c["rows"]),
                      key=lambda row: study["backends"].index(row["backend"]))  # the engines in the study's order
        if rows:
            claims["per_seed"][n] = dict(zip(("measured", "verdict"), amplitude_claim(rows)))
    claims["per_engine"] = {b: dict(zip(("measured", "verdict"), amplitude_claim(rows))) for b in study["backends"]
                            if (rows := pooled_rows(cells, names, b))}
    claims["all_engines"] = dict(zip(("measured", "verdict"), amplitude_claim(pooled_rows(cells, names))))
    return {"zero_shot": zs, "acceptance": acceptance, "wanted": {"speed_ratio": WANT_SPEED, "return_ratio": WANT_RETURN},
            "transfer": {"runs": transfer, "start_return_mean": _mean(t["start_return"] for t in transfer.values()),
                         "final_training_return_mean": _mean(t["final_training_return"] for t in transfer.values()),
                         "after_return_mean": _mean(t["after_return"] for t in transfer.values()),
                         "scratch": {k: v for k, v in scratch.items() if k != "curve"}},
            "amplitude": {"pooled": pooled_rows(cells, names), "claim": claims}}


def _f(v, fmt="{:.2f}") -> str:
    return "n/a" if v is None else fmt.format(v)


def _tables(data: dict) -> list[str]:
    cells, sm = data["cells"], data["summary"]
    lines = [("## Zero-shot, flat skate-straight (deterministic, "
             f"{data['study']['episodes']} episodes; speed m/s, return)"), "",
             ("| run | engine | own system speed | fs-cs joint speed | fs-cs task speed | own return "
             "| fs-cs joint return | fs-cs task return | fell (own / joint / task) |"), "| --- " * 9 + "|"]
    for b, z in sm["zero_shot"].items():
        for n in z.get("seeds", []):
            c = [cells[f"zero-shot/{n}/{b}/{k}"] for k in CASES]
            lines.append(f"| {n} | {b} | " + " | ".join(_f(x["speed"]) for x in c) + " | "
                         + " | ".join(_f(x["return"], "{:.1f}") for x in c) + " | "
                         + " / ".join(_f(x["fell_rate"]) for x in c) + " |")
    lines += ["", ("Seed means and the acceptance (fs-cs / own system of the seed means; wanted: speed >= "
              f"{WANT_SPEED:.0%}, return >= {WANT_RETURN:.0%}):"), "",
              ("| engine | seeds | own speed | fs-cs joint: speed ratio, return ratio | fs-cs task: speed ratio, "
              "return ratio | meets (task slew) |"), "| --- " * 6 + "|"]
    for b, z in sm["zero_shot"].items():
        if not z:
            continue
        a = sm["acceptance"][b]
        meets = ("speed " + ("yes" if a["speed_ok"] else "no") + ", return " + ("yes" if a["return_ok"] else "no"))
        lines.append(f"| {b} | {len(z['seeds'])} | {_f(z['means']['own']['speed'])} | "
                     f"{_f(z['speed_ratio_fs-cs-joint'], '{:.0%}')}, {_f(z['return_ratio_fs-cs-joint'], '{:.0%}')} | "
                     f"{_f(z['speed_ratio_fs-cs-task'], '{:.0%}')}, {_f(z['return_ratio_fs-cs-task'], '{:.0%}')} "
                     f"| {meets} |")
    tr = sm["transfer"]
    lines += ["", f"## Transfer: fs-cs (task slew) trained from the ss policy, {data['study']['transfer_backend']}",
              "", ("| run | start (deterministic) | first training return (steps) | training return at the end "
              "(steps) | after (deterministic) |"), "| --- " * 5 + "|"]
    for n, t in tr["runs"].items():
        lines.append(f"| {n} | {_f(t['start_return'], '{:.1f}')} | {_f(t['first_training_return'], '{:.1f}')} "
                     f"({_f(t['first_training_return_steps'], '{:,}')}) | {_f(t['final_training_return'], '{:.1f}')} "
                     f"({t['env_steps']:,}) | {_f(t['after_return'], '{:.1f}')} |")
    sc = tr["scratch"]
    lines += [(f"| seed mean | {_f(tr['start_return_mean'], '{:.1f}')} | | {_f(tr['final_training_return_mean'], '{:.1f}')}"
              f" | {_f(tr['after_return_mean'], '{:.1f}')} |"),
              f"| fs-cs from scratch (joint slew) | | | {_f(sc['training_return'], '{:.1f}')} ({sc['env_steps']:,}) | |",
              "", f"fs-cs from scratch: the training mean return at {sc['env_steps']:,} env steps of `{sc['progress_csv']}`."]
    return lines


def write_markdown(data: dict, path: Path) -> None:
    """FOLDER/transfer.md: the tables of every part and the claim's verdicts."""
    runs = data["runs"]
    lines = ["# ss policies on the full robot (issue 49)", "",
             "Runs: " + ", ".join(f"`{r['run_dir']}` ({r['system']}, seed {r['seed']}, {r['total_steps']:,} steps)"
                                  for r in runs.values()), "", "![transfer.png](transfer.png)", ""]
    lines += _tables(data)
    lines += ["", "## Amplitude sweep: forward speed (m/s) on own system and on fs-cs (task slew)", "",
              "| engine | system | amplitude (m) | " + " | ".join(runs) + " | all seeds (mean +- std) |",
              "| --- " * (4 + len(runs)) + "|"]
    cells = data["cells"]
    for row in data["summary"]["amplitude"]["pooled"]:
        per = []
        for n in runs:
            c = cells.get(f"amplitude/{n}/{row['backend']}/{row['amplitude']:g}")
            match = [r for r in (c or {}).get("rows", []) if r["system"] == row["system"]]
            per.append(_f(match[0]["speed"]) if match else "n/a")
        system = next(iter(runs.values()))["system"] if row["system"] == "ss" else "fs-cs"
        lines.append(f"| {row['backend']} | {system} | {row['amplitude']:g} | " + " | ".join(per)
                     + f" | {_f(row['speed'])} +- {_f(row['speed_std'])} |")
    claim = data["summary"]["amplitude"]["claim"]
    lines += ["", "Steep-terrain claim (train/evaluation/amplitude.py's criterion; 'ss' is the run's own system):", "",
              "| over | verdict | measured |", "| --- | --- | --- |"]
    lines += [f"| {n} | {c['verdict']} | {c['measured']} |" for n, c in claim["per_seed"].items()]
    lines += [f"| every seed, {b} | {c['verdict']} | {c['measured']} |" for b, c in claim["per_engine"].items()]
    lines.append(f"| every seed, every engine | {claim['all_engines']['verdict']} | {claim['all_engines']['measured']} |")
    atomic_write_bytes(path, ("\n".join(lines) + "\n").encode())


def draw_figure(data: dict, path: Path) -> None:
    """Speed on the own system, fs-cs joint and fs-cs task per seed and engine; the amplitude curves."""
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5))
    groups = [(b, n) for b, z in data["summary"]["zero_shot"].items() for n in z.get("seeds", [])]
    for k, case in enumerate(CASES):
        ax.bar(np.arange(len(groups)) + (k - 1) * 0.27, [data["cells"][f"zero-shot/{n}/{b}/{case}"]["speed"] or 0
                                                         for b, n in groups], 0.27, label=case)
    ax.set_xticks(np.arange(len(groups)), [f"{n}\n{b}" for b, n in groups], fontsize=8)
    ax.set_ylabel("forward speed, flat (m/s)")
    ax.set_title("zero-shot: own system, fs-cs joint slew, fs-cs task slew")
    ax.legend(fontsize=8)
    pooled = data["summary"]["amplitude"]["pooled"]
    for b in dict.fromkeys(r["backend"] for r in pooled):
        for system, colour in zip(SWEEP_ROWS, ("tab:blue", "tab:orange")):
            pts = [(r["amplitude"], r["speed"], r["speed_std"]) for r in pooled
                   if r["backend"] == b and r["system"] == system and r["speed"] is not None]
            if pts:
                a, s, e = (np.array(v) for v in zip(*pts))
                bx.errorbar(a, s, e, ls="-" if b == "mujoco" else "--", color=colour, marker="o", capsize=3,
                            label=f"on {'own system' if system == 'ss' else 'fs-cs (task slew)'}, {b}")
    bx.axhline(0, color="grey", lw=0.5)
    bx.set_xlabel("terrain amplitude (m), period 2 pi m")
    bx.set_ylabel("forward speed (m/s), every seed's episodes")
    bx.set_title("amplitude sweep")
    bx.legend(fontsize=8)
    save_figure(fig, path, dpi=110)


def _scratch(sc: StudyConfig) -> dict:
    path = Path(sc.scratch_curve) if sc.scratch_curve else curve_path(SCRATCH)
    curve = read_curve(path)
    return {"progress_csv": str(path), "env_steps": sc.transfer_steps,
            "training_return": return_at(curve, sc.transfer_steps), "curve": curve}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--runs", nargs="+", required=True, metavar="DIR", help="ss run directories")
    p.add_argument("--out", required=True, metavar="FOLDER")
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--backends", nargs="+", default=["mujoco", "pybullet"])
    p.add_argument("--parts", nargs="+", choices=PARTS, default=list(PARTS))
    p.add_argument("--train-dir", default=None, help="where the transfer runs go (default FOLDER/runs)")
    args = p.parse_args()
    sc = StudyConfig(episodes=args.episodes, backends=tuple(args.backends), parts=tuple(args.parts),
                     train_dir=args.train_dir)
    print(json.dumps(run_study(args.runs, args.out, sc)["summary"]["acceptance"]))


if __name__ == "__main__":
    main()
