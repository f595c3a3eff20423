"""One generator for a results folder's tables and figures: ``rebuild(DIR)`` rewrites, from the
committed data (JSON) alone, every ablation.md, results.md, summary.* and PNG the registry below names.

Each generator is a function (folder) -> files written. The JSON is data: an ablation folder's
ablation.json is what `skatesim ablation` wrote, and a folder's results.json that came from raw
evaluations and runs that are not committed is listed in `DERIVED`; no generator writes either."""
from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from skatesim.train.experiments import results_best_of as best_of
from skatesim.train.experiments import results_probes as probes
from skatesim.train.experiments import results_second_stage as second
from skatesim.train.experiments.ablation_table import AblationTable, ablation_figure, ablation_markdown
from skatesim.train.experiments.results_files import read_json
from skatesim.train.experiments.results_summary import ABLATION_DIRS, summary_folder
from skatesim.train.runs.rundir import atomic_write_bytes

Generator = Callable[[Path], list[Path]]


@dataclass(frozen=True)
class Folder:
    """A results folder (relative to the results directory) and its generator."""
    name: str
    make: Generator


def ablation_folder(folder: Path) -> list[Path]:
    """A `skatesim ablation` folder's ablation.md and ablation.png, drawn from its ablation.json as the
    command draws them when it finishes."""
    table = AblationTable.from_dict(read_json(folder / "ablation.json"))
    ablation_figure(table, folder)
    atomic_write_bytes(folder / "ablation.md", ablation_markdown(table).encode())
    return [folder / "ablation.md", folder / "ablation.png"]


# the summary reads the other folders' JSON (data), not their tables or figures
FOLDERS = tuple(Folder(name, ablation_folder) for name in ABLATION_DIRS) + (
    Folder("ablation-wide-best-of-2", best_of.best_of_2),
    Folder("ablation-wide-best-of-3", best_of.best_of_n),
    Folder("ablation-wide-best-of-4", best_of.best_of_n),
    Folder("ablation-wide-best-of-4x2", best_of.best_of_4x2),
    Folder("ablation-wide-randomised-best-of-4", best_of.randomised_best_of_4),
    Folder("ablation-pybullet-finish", best_of.pybullet_finish),
    Folder("heldout-400", probes.heldout_400),
    Folder("ablation-wide-best-of-4-seed1-again", probes.best_of_4_seed1_again),
    Folder("ablation-wide-best-of-4x2-seed1-again", second.best_of_4x2_seed1_again),
    Folder("ablation-wide-second-stage-2x2", second.second_stage_2x2),
    Folder("ablation-summary", summary_folder),
)

# committed outputs made from raw evaluations or runs that are not in the repository: kept as data
DERIVED = tuple(f"{f.name}/results.json" for f in FOLDERS if f.make not in (ablation_folder, summary_folder)) + (
    "ablation-no-obs-norm/training_curves.md", "ablation-no-obs-norm/training_curves.png")


def rebuild(results: Path, only: tuple[str, ...] = ()) -> list[Path]:
    """Rewrites every registered folder of ``results`` (or those named in ``only``); returns the files
    written. A folder or data file that is missing is named in the error."""
    results = Path(results)
    if not results.is_dir():
        raise NotADirectoryError(f"{results}: not a results directory")
    names = {f.name for f in FOLDERS}
    if unknown := [n for n in only if n not in names]:
        raise ValueError(f"no generator for {', '.join(unknown)} (known: {', '.join(sorted(names))})")
    written: list[Path] = []
    for f in FOLDERS:
        if only and f.name not in only:
            continue
        if not (results / f.name).is_dir():
            raise FileNotFoundError(f"missing {results / f.name} (a results folder the generator rebuilds)")
        written += f.make(results / f.name)
    return written
