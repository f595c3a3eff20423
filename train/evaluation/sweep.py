"""Cross-engine evaluation at scale: checkpoints x engines x knob values (x a terrain set),
one row per cell, each cell a fixed number of seeded episodes.

A cell is evaluated by one or more units (``jobs.py``): a cell on a terrain set is cut
into slices of ``shard_size`` terrains, each slice a unit; terrain k always gets seed
``seed + k``, so the table is the same whatever the slicing, the number of machines
or the order in which units finish; a killed sweep keeps its finished cells and shards
(``run_cells``'s ``done_dir``) and evaluates only the rest. ``sweep`` takes every checkpoint
argument ``skatesim eval`` takes (a file, a run directory, a shipped folder, ``pretrained:NAME``)
and reads and checks each once in the driver (``resolve_checkpoints``): one it cannot read is an
error before Ray starts. Checkpoints and terrain sets go to the units as bytes through the
object store (one ``put`` each). A cell whose unit keeps failing is a row with its ``error``;
the other cells complete, the table counts the failed cells, and a sweep whose every cell
failed raises. Knob values are refused when repeated (``check_knobs``). Each row carries its
diverged episodes (``diverged``, ``divergence_reasons``), and its speed is over the others.

Knobs (``KNOBS``) are set per environment on the built batch, nothing is recompiled:
friction and terrain amplitude through the backend's terrain parameters, total mass
and servo gains through its dynamics parameters (``EnvConfig.mass_scale``,
``gain_scale``).
"""
from __future__ import annotations

import hashlib
import json
import tempfile
from dataclasses import asdict, dataclass
from pathlib import Path

from skatesim.progress import format_eta
from skatesim.backends.engines import engine as engine_entry
from skatesim.terrain import load_terrain_set
from skatesim.train.jobs.units import ENGINE_STEP_COST, JobRunner, Outcome, Unit, unit_resources
from skatesim.train.evaluation.evaluate import Episode, evaluate, summarise
from skatesim.train.evaluation.knobs import KNOBS, METRICS, check_knobs
from skatesim.train.evaluation.results import EvaluationMetrics, Record
from skatesim.train.evaluation.sweep_table import check_failures, write_sweep
from skatesim.train.runs.rundir import atomic_write_bytes


@dataclass(frozen=True)
class Cell:
    """One row of a sweep: a policy evaluated on one engine at one knob value."""

    kind: str  # the record kind of its row ("sweep"; reproduce also uses "matrix", "heldout", "goal")
    policy: str  # label of the policy
    trained_on: str | None
    checkpoint: str  # key of its checkpoint in the sweep's inputs
    engine: str
    knob: str | None = None
    value: float | None = None
    episodes: int = 10  # on a terrain set: one per terrain, the first ``episodes`` terrains
    seed: int = 0
    stochastic: bool = False
    terrains: str | None = None  # key of a terrain set in the sweep's inputs
    keep_episodes: bool = False  # per-episode rows in the metrics
    overrides: tuple = ()  # (EnvConfig field, value) pairs set before the knob (e.g. another system)

    def key(self) -> str:
        """A stable name for the cell (its finished-cell file)."""
        return hashlib.sha1(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:16]


def grid(policies, engines, knobs: dict[str, list[float]] | None = None, kind: str = "sweep", **cell) -> list[Cell]:
    """Cells for every (label, trained on, checkpoint key) policy x engine x knob value,
    in that order; no knobs: one cell per policy x engine."""
    settings = [(k, v) for k, values in (knobs or {}).items() for v in values] or [(None, None)]
    return [Cell(kind, label, trained, ck, engine, knob, value, **cell)
            for label, trained, ck in policies for engine in engines for knob, value in settings]


def evaluate_shard(cell: Cell, checkpoint: bytes, terrains, first: int, threads: int | None) -> dict:
    """Evaluate one cell's episodes (``terrains``, a slice of a terrain set starting at
    terrain ``first``, or None) on this worker, MuJoCo on ``threads`` threads (None: as they are)
    and the policy on one torch thread; returns the evaluation summary with per-episode rows."""
    engine = {}
    if threads is not None:  # a unit holds one CPU: one MuJoCo thread, no worker processes (torch: evaluate's 1)
        threaded = "num_threads" in engine_entry(cell.engine).option_names
        engine = {"num_workers": 1, **({"num_threads": threads} if threaded else {})}
    knob = {} if cell.knob is None else KNOBS[cell.knob].overrides(cell.value, terrains is not None)
    with tempfile.TemporaryDirectory(prefix="skatesim-cell-") as tmp:
        path = Path(tmp) / "model.pt"
        path.write_bytes(checkpoint)
        try:
            return evaluate(path, backend=cell.engine, episodes=cell.episodes if terrains is None else len(terrains),
                            terrains=terrains, stochastic=cell.stochastic, seed=cell.seed,
                            overrides={**dict(cell.overrides), **engine, **(knob if terrains is None else {})},
                            terrain_overrides=knob if terrains is not None else None, terrain_offset=first)
        except Exception as e:  # name the checkpoint as the sweep knows it, not the scratch copy
            raise type(e)(str(e).replace(str(path), cell.checkpoint)) from None


def merge_shards(cell: Cell, parts: list[dict]) -> dict:
    """One cell's summary from its shards' summaries (episodes in terrain order)."""
    eps = [Episode.from_dict(e) for p in parts for e in p["per_episode"]]
    out = summarise(eps, parts[0]["task"])
    if not cell.keep_episodes:
        out.pop("per_episode")
    return {**{k: v for k, v in parts[0].items() if k in ("system", "task", "deterministic", "seed")}, **out}


def _slices(cell: Cell, num_terrains: int | None, shard_size: int) -> list[tuple[int, int]]:
    if cell.terrains is None:
        return [(0, cell.episodes)]
    n = min(cell.episodes, num_terrains)
    k = -(-n // shard_size)  # as few shards as shard_size allows, their sizes within one of each other
    return [(n * i // k, n * (i + 1) // k) for i in range(k)]


def _shard_file(done_dir: Path, cell: Cell, a: int, b: int) -> Path:
    return done_dir / "shards" / f"{cell.key()}_{a}-{b}.json"


def _plan(cells, checkpoints, runner, terrain_sets, shard_size, done_dir):
    """Records already known (kept cells, unreadable checkpoints), the units for the rest,
    and the shards a killed sweep kept (kept[c][k]: shard k's summary); owner[i] is unit
    i's (cell, shard, its shard file or None)."""
    records: list[Record | None] = [None] * len(cells)
    refs: dict = {}  # checkpoint bytes and terrain slices, each put in the object store once
    units, owner, kept = [], [], {}
    threads = None if runner.in_process else 1  # in process: leave the threads as they are
    for c, cell in enumerate(cells):
        mark = done_dir / f"{cell.key()}.json" if done_dir else None
        if mark is not None and mark.is_file():
            records[c] = Record.from_dict(json.loads(mark.read_text()))
            continue
        if cell.checkpoint not in refs:
            data = _read_bytes(checkpoints[cell.checkpoint])
            refs[cell.checkpoint] = data if isinstance(data, str) else runner.put(data)
        if isinstance(refs[cell.checkpoint], str):  # the driver could not even read it
            records[c] = _record(cell, error=refs[cell.checkpoint])
            continue
        terrains = terrain_sets[cell.terrains] if cell.terrains else None
        slices = _slices(cell, None if terrains is None else len(terrains), shard_size)
        kept[c] = [None] * len(slices)
        # every shard of a cell is priced at the cell's mean shard: the stable costliest-first
        # order then keeps a cell's shards together, so cells complete one after another (a
        # small last shard priced by its size waited behind every other cell's, and no cell
        # was done until the very end)
        shard_cost = sum(b - a for a, b in slices) / max(len(slices), 1) * ENGINE_STEP_COST.get(cell.engine, 1.0)
        for k, (a, b) in enumerate(slices):
            shard = _shard_file(done_dir, cell, a, b) if done_dir is not None and len(slices) > 1 else None
            if shard is not None and shard.is_file():  # finished before the sweep was killed
                kept[c][k] = json.loads(shard.read_text())
                continue
            if terrains is not None and (cell.terrains, a, b) not in refs:
                refs[(cell.terrains, a, b)] = runner.put(terrains[a:b])
            chunk = None if terrains is None else refs[(cell.terrains, a, b)]
            units.append(Unit(f"{cell.policy} on {cell.engine} {cell.knob or ''}={cell.value} [{a}:{b}]",
                              evaluate_shard, (cell, refs[cell.checkpoint], chunk, a, threads),
                              cost=shard_cost, **unit_resources(cell.engine)))
            owner.append((c, k, shard))
    return records, units, owner, kept


def run_cells(cells: list[Cell], checkpoints: dict[str, str], runner: JobRunner, terrain_sets: dict | None = None,
              shard_size: int = 16, done_dir=None, on_record=None) -> list[Record]:
    """One record per cell, in the cells' order (errors as rows with ``metrics['error']``).
    ``checkpoints`` maps a cell's key to a checkpoint file; ``terrain_sets`` to lists of
    Terrain. With ``done_dir``, finished cells are kept there and not run again, and so
    are the finished shards of a cell the sweep was killed in (``done_dir/shards``, removed
    once their cell's file is written): a killed evaluation resumes where it stopped.
    ``on_record(c, record)`` sees each cell's record as it completes."""
    done_dir = Path(done_dir) if done_dir else None
    records, units, owner, parts = _plan(cells, checkpoints, runner, terrain_sets or {}, shard_size, done_dir)

    left = {c: 0 for c in parts}  # a cell's units still out
    for c, _, _ in owner:
        left[c] += 1
    errors: dict[int, str] = {}

    def complete(c: int) -> None:
        rec = _record(cells[c], error=errors.get(c), summary=None if c in errors else merge_shards(cells[c], parts[c]))
        records[c] = rec
        if on_record is not None:
            on_record(c, rec)
        if done_dir is not None:
            done_dir.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(done_dir / f"{cells[c].key()}.json", json.dumps(rec.to_dict()).encode())
            for f in (done_dir / "shards").glob(f"{cells[c].key()}_*.json"):  # the cell's file holds them now
                f.unlink()

    def arrived(i: int, outcome: Outcome) -> None:
        c, k, shard = owner[i]
        parts[c][k] = outcome.value
        if outcome.error is not None:
            errors.setdefault(c, outcome.error)
        elif shard is not None:  # kept, so that a killed sweep does not evaluate this shard again
            shard.parent.mkdir(parents=True, exist_ok=True)
            atomic_write_bytes(shard, json.dumps(outcome.value).encode())
        left[c] -= 1
        if left[c] == 0:
            complete(c)

    for c, n in left.items():
        if n == 0:  # every shard kept: killed after its last shard, before its cell's file
            complete(c)

    def progress(done_units: int, eta: float) -> str:
        finished = sum(r is not None for r in records)
        failed = sum(1 for r in records if r is not None and "error" in r.metrics)
        return (f"{finished}/{len(cells)} cells done" + (f" ({failed} failed)" if failed else "")
                + f" ({done_units}/{len(units)} shards), ETA {format_eta(eta)}")

    if units:
        runner.run(units, on_result=arrived, raise_errors=False, progress=progress)
    return records


def _read_bytes(source) -> bytes | str:
    """A checkpoint's bytes (``source``: bytes a driver resolved, or anything
    ``checkpoint_bytes`` takes), or the error text."""
    # checkpoints imports torch: only the driver reads checkpoints, and importing sweep (each
    # worker does, to run evaluate_shard) stays free of torch until a policy is loaded
    from skatesim.train.runs.checkpoints import checkpoint_bytes

    if isinstance(source, bytes):
        return source
    try:
        return checkpoint_bytes(source)[0]
    except (OSError, ValueError) as e:
        return f"{type(e).__name__}: {e}"


def resolve_checkpoints(specs) -> dict[str, tuple[bytes, str]]:
    """Each checkpoint argument (what ``skatesim eval`` takes: a file, a run directory, a
    shipped folder, ``pretrained:NAME``) read and checked once, in the driver: its (bytes,
    trained-on engine), by the argument as given. An argument that names nothing readable,
    or one given twice, is an error here, before any unit is sent."""
    from skatesim.train.runs.checkpoints import checkpoint_bytes  # torch: see _read_bytes

    out: dict[str, tuple[bytes, str]] = {}
    for spec in map(str, specs):
        if spec in out:
            raise ValueError(f"--checkpoints names '{spec}' twice: give each checkpoint once")
        data, meta = checkpoint_bytes(spec)  # its errors name the checkpoint
        out[spec] = (data, meta.config["env"]["backend"])
    return out


def _record(cell: Cell, error: str | None = None, summary: dict | None = None) -> Record:
    metrics: EvaluationMetrics = {"error": error} if error is not None else {
        k: v for k, v in summary.items() if k in METRICS or k == "per_episode"}
    return Record(cell.kind, cell.policy, cell.trained_on, cell.engine, cell.knob, cell.value, metrics)


def sweep(checkpoints: list[str], engines: list[str], knobs: dict[str, list[float]], out, episodes: int = 10,
          seed: int = 0, stochastic: bool = False, terrains=None, runner: JobRunner | None = None,
          shard_size: int = 16) -> list[Record]:
    """Evaluate every checkpoint on every engine at every knob value; writes the table to ``out``.
    Every input is checked before a unit is sent (or Ray started); a sweep in which every cell
    failed raises (after writing its table), one in which some failed says how many on stderr."""
    check_knobs(knobs)
    resolved = resolve_checkpoints(checkpoints)
    terrain_sets = {}
    if terrains is not None:
        index = Path(terrains)
        terrain_sets["set"] = load_terrain_set(index / "index.json" if index.is_dir() else index)
        episodes = min(episodes, len(terrain_sets["set"])) if episodes else len(terrain_sets["set"])
    policies = [(spec, engine, spec) for spec, (_, engine) in resolved.items()]
    cells = grid(policies, engines, knobs, episodes=episodes, seed=seed, stochastic=stochastic,
                 terrains="set" if terrains is not None else None)
    runner = runner or JobRunner(what="cells")
    with runner:
        records = run_cells(cells, {spec: data for spec, (data, _) in resolved.items()}, runner, terrain_sets,
                            shard_size)
    check_failures(records, write_sweep(out, records)["md"])
    return records
