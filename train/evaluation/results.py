"""A reproduction's results as typed records in one file, ``DIR/results.json``.

``reproduce`` writes it (atomically, after every part); the report, its figures and
its claims read only it. One :class:`Record` is one row: what ran (``policy``), where
it was trained and where it was run, the setting varied (``knob`` = ``value``) and
what was measured (``metrics``). ``kind`` names the table a row belongs to:

============  =====================================================================
kind          one row per
============  =====================================================================
training      part 1 run (metrics: system, ik, seed, wall-clock, final return and
              length, ``curve`` = the run's progress.csv columns)
transfer      part 2's ss -> fs-cs run (returns before and after, ``curve``)
goal          part 3 controller on the held-out terrains (``GOAL_CONTROLLERS``;
              metrics: an evaluation summary with per-episode rows, ``env``); the
              first training seed's rows have no knob, the other seeds' policy rows
              have ``knob`` = "seed", ``value`` = the seed
skates        part 4's skate traces, policy and gait
matrix        part 5 policy x engine it was evaluated on
heldout       part 5 goal policy x engine on part 3's held-out terrains
sweep         a policy x engine x knob value (part 5, and ``skatesim sweep``)
============  =====================================================================

Evaluation rows (matrix, heldout, sweep, goal) hold ``knobs.METRICS`` (episodes,
mean_return, mean_forward_speed_mps, success_rate and successes for skate-to-goal,
fell_rate), or ``error`` alone for a cell that failed.

New kinds and knobs need no change here: a record is plain data, and readers pick
rows with :meth:`Results.rows`.
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path

from skatesim.train.runs.rundir import atomic_write_bytes

RESULTS_FILE = "results.json"
FORMAT = 1
# part 3's rows, by ``policy``: the learned policy sampled (as the paper), its mode, the gait
GOAL_CONTROLLERS = {"policy": "goal_fs-cs", "policy_deterministic": "goal_fs-cs (deterministic)",
                    "gait": "open-loop gait"}


@dataclass(frozen=True)
class Record:
    """One row of results: ``policy`` trained on one engine, run on another, at ``knob`` = ``value``."""

    kind: str
    policy: str
    trained_on: str | None = None  # engine it was trained in (None: not a trained policy)
    evaluated_on: str | None = None  # engine these metrics were measured in (None: training metrics)
    knob: str | None = None  # the setting varied ("friction", "amplitude", ...), None: none
    value: float | None = None
    metrics: dict = field(default_factory=dict)

    def to_dict(self) -> dict:
        """Plain JSON-ready data."""
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "Record":
        """The record :meth:`to_dict` wrote."""
        return cls(**d)


def _tuples(value):
    """JSON turns tuples into lists; configs hold tuples, so turn them back."""
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    if isinstance(value, dict):
        return {k: _tuples(v) for k, v in value.items()}
    return value


def typed(cls, d: dict):
    """A config dataclass back from the plain dict a results file holds (lists become tuples)."""
    return cls(**_tuples(d))


@dataclass(frozen=True)
class Results:
    """The whole results file: the reproduction's settings, each part's wall-clock, the records."""

    config: dict
    timings: dict
    records: tuple[Record, ...]

    def rows(self, kind: str, **match) -> list[Record]:
        """Records of ``kind`` whose fields equal ``match``, in the order they were written."""
        return [r for r in self.records if r.kind == kind and all(getattr(r, k) == v for k, v in match.items())]

    def one(self, kind: str, **match) -> Record | None:
        """The single record of ``kind`` matching ``match``, or None."""
        found = self.rows(kind, **match)
        return found[0] if found else None

    def has(self, kind: str) -> bool:
        """Whether any record of ``kind`` was written (its part finished)."""
        return any(r.kind == kind for r in self.records)

    def save(self, directory) -> Path:
        """Write ``directory/results.json`` atomically; returns its path."""
        path = Path(directory) / RESULTS_FILE
        data = {"format": FORMAT, "config": self.config, "timings": self.timings,
                "records": [r.to_dict() for r in self.records]}
        atomic_write_bytes(path, json.dumps(data, indent=1).encode())
        return path

    @classmethod
    def load(cls, directory) -> "Results":
        """Read ``directory/results.json``."""
        path = Path(directory) / RESULTS_FILE
        if not path.is_file():
            raise FileNotFoundError(f"no results file '{path}' (run skatesim reproduce first)")
        data = json.loads(path.read_text())
        if data.get("format") != FORMAT:
            raise ValueError(f"'{path}' has results format {data.get('format')!r}, this skatesim reads {FORMAT}")
        return cls(config=_tuples(data["config"]), timings=data["timings"],
                   records=tuple(Record.from_dict(r) for r in data["records"]))
