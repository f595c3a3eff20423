"""Builds training_curves.png and training_curves.md of this directory: the training success rate
(``progress.csv``'s ``success_rate``, the last 100 finished episodes) and mean return along the
`no-obs-norm` runs, beside the shipped `goal_fs-cs_mujoco_paper` run (the paper's recipe with its
normaliser, seed 0). python make_curves.py ABLATION_DIR, where ABLATION_DIR is the `skatesim
ablation --variants no-obs-norm` directory (its runs/no-obs-norm_sS/progress.csv)."""
import csv
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import skatesim.pretrained  # noqa: E402

here, src = Path(__file__).parent, Path(sys.argv[1])
MARKS = (500_000, 1_000_000, 1_500_000, 2_000_000)


def curve(path: Path) -> dict[str, list[float]]:
    rows = list(csv.DictReader(path.open()))
    return {k: [float(r[k]) for r in rows] for k in ("env_steps", "success_rate", "mean_return")}


def at(c: dict, field: str, steps: int) -> float:
    """The value logged at the last iteration at or before ``steps`` env steps."""
    i = max(j for j, s in enumerate(c["env_steps"]) if s <= steps)
    return c[field][i]


runs = {f"no-obs-norm, seed {s}": curve(src / "runs" / f"no-obs-norm_s{s}" / "progress.csv") for s in (0, 1, 2)}
paper = Path(skatesim.pretrained.__file__).parent / "goal_fs-cs_mujoco_paper" / "progress.csv"
runs["paper (normaliser on), seed 0: shipped goal_fs-cs_mujoco_paper"] = curve(paper)

fig, axes = plt.subplots(1, 2, figsize=(11, 4))
for name, c in runs.items():
    style = dict(color="k", lw=2) if name.startswith("paper") else dict(lw=1.2)
    for ax, field in zip(axes, ("success_rate", "mean_return")):
        ax.plot([s / 1e6 for s in c["env_steps"]], c[field], label=name, **style)
for ax, title in zip(axes, ("training success rate (last 100 episodes)", "mean episode return")):
    ax.set_xlabel("env steps (M)")
    ax.set_title(title)
    ax.grid(alpha=0.3)
handles, labels = axes[0].get_legend_handles_labels()
fig.legend(handles, labels, loc="lower center", ncol=2, fontsize=8)
fig.suptitle("skate-to-goal, fs-cs, MuJoCo, 2 M steps: the paper's recipe with and without the observation normaliser")
fig.tight_layout(rect=(0, 0.1, 1, 1))
fig.savefig(here / "training_curves.png", dpi=120)

L = ["# Training success rate along the runs (last 100 finished episodes; `progress.csv`)", "",
     "| run | " + " | ".join(f"{m / 1e6:.1f} M" for m in MARKS) + " |",
     "| --- |" + " --- |" * len(MARKS)]
for name, c in runs.items():
    L.append(f"| {name} | " + " | ".join(f"{at(c, 'success_rate', m):.2f}" for m in MARKS) + " |")
(here / "training_curves.md").write_text("\n".join(L) + "\n")
print("\n".join(L))
