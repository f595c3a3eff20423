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

Each kind's metrics have a typed shape (``METRICS_OF``); they are TypedDicts, not dataclasses,
because results.json keeps a record's metrics as the dict its producer wrote (keys vary by producer).
"""
from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TypedDict, Union

from skatesim.train.runs.rundir import atomic_write_bytes

RESULTS_FILE = "results.json"
FORMAT = 1
# part 3's rows, by ``policy``: the learned policy sampled (as the paper), its mode, the gait
GOAL_CONTROLLERS = {"policy": "goal_fs-cs", "policy_deterministic": "goal_fs-cs (deterministic)",
                    "gait": "open-loop gait"}


class EvaluationMetrics(TypedDict, total=False):
    """An evaluation's figures (``evaluate.summarise``): an evaluation cell (matrix, heldout, sweep,
    checkpoint, ablation, validation) keeps ``knobs.METRICS`` and, when asked, ``per_episode``, or
    ``error`` alone; a goal row adds its ``env`` (a further seed's, its run), the gait's row is
    ``evaluate_gait``'s whole summary."""
    episodes: int
    mean_return: float
    mean_length: float
    mean_forward_speed_mps: float | None  # None: every episode diverged
    fell_rate: float
    diverged: int
    divergence_reasons: dict[str, int]
    success_rate: float | None  # None where the task has no success
    successes: int  # tasks with a success only
    per_episode: list[dict]  # Episode.to_dict() rows
    error: str  # a cell that failed: its error text, and nothing else
    # a goal row: what ran (evaluate's header), its env config, and for a further seed its run
    checkpoint: str
    controller: str
    backend: str
    system: str
    task: str
    deterministic: bool
    seed: int
    trained_on: str | None
    evaluated_on: str
    ik_mode: str | None
    reference_slew: str | None
    env: dict
    run_dir: str
    train_wall_clock_s: float


class TrainingMetrics(TypedDict):
    """Part 1's run: what trained, its final means and its progress.csv columns."""
    system: str
    ik: str | None  # None: a system without IK
    seed: int
    run_dir: str
    wall_clock_s: float
    final_mean_return: float
    final_mean_length: float
    curve: dict[str, list[float]]


class TransferMetrics(TypedDict):
    """Part 2: the ss policy's returns on ss and on fs-cs before training, and the trained run."""
    source: str
    ss_policy_on_ss_return: float
    ss_policy_on_fscs_return_before_training: float
    run_dir: str
    final_mean_return: float
    curve: dict[str, list[float]]


class SkatesMetrics(TypedDict):
    """Part 4: one sampled episode's skate offsets beside the gait's."""
    policy_t: list[float]
    policy_offsets: list
    gait_t: list[float]
    gait_offsets: list
    gait_speed_mps: float


class AmplitudeMetrics(TypedDict):
    """One engine x system x amplitude of the amplitude sweep (``amplitude.amplitude_sweep``)."""
    backend: str
    system: str
    amplitude: float
    speed: float | None  # over the episodes that did not diverge; None: all did
    speed_std: float | None
    episodes: int
    fell_rate: float
    diverged: int


class LiveMetrics(TypedDict):
    """The quick preset's live ss seed: its checks until the target speed or the cap."""
    run_dir: str
    target_speed: float
    cap_steps: int
    met: bool
    steps_to_target: int | None
    wall_clock_to_target_s: float | None
    checks: list[dict]
    session_s: float
    curve: dict[str, list[float]]


class SpeedMetrics(TypedDict):
    """The open-loop gait's speed on the live runs' flat ground."""
    speed: float
    speed_std: float
    episodes: int


class TimingMetrics(TypedDict):
    """Training throughput of one system, per iteration after the first."""
    steps_per_s_per_iteration: list[float]
    iterations: int


class BriefMetrics(TypedDict):
    """A shipped skate-straight policy, deterministic."""
    mean_return: float
    mean_length: float
    mean_forward_speed_mps: float | None
    fell_rate: float
    episodes: int
    return_std: float


class ShippedTransferMetrics(BriefMetrics):
    """A shipped policy of the transfer row, with the system it ran on."""
    system: str


class GoalCountMetrics(TypedDict):
    """A shipped goal policy or the gait on held-out terrains."""
    successes: int
    episodes: int
    fell_rate: float
    per_episode: list[dict]


Metrics = Union[EvaluationMetrics, TrainingMetrics, TransferMetrics, SkatesMetrics, AmplitudeMetrics, LiveMetrics,
                SpeedMetrics, TimingMetrics, BriefMetrics, ShippedTransferMetrics, GoalCountMetrics]
EVALUATION_KINDS = ("goal", "matrix", "heldout", "sweep", "checkpoint", "ablation", "validation")
METRICS_OF: dict[str, type] = {
    **dict.fromkeys(EVALUATION_KINDS, EvaluationMetrics), "transfer": TransferMetrics, "training": TrainingMetrics,
    "skates": SkatesMetrics, "amplitude": AmplitudeMetrics, "live": LiveMetrics, "live_gait": SpeedMetrics,
    "timing": TimingMetrics, "shipped_straight": BriefMetrics, "shipped_transfer": ShippedTransferMetrics,
    "shipped_goal": GoalCountMetrics}


def shape_problems(record: "Record") -> list[str]:
    """What in ``record.metrics`` does not fit its kind's shape: a key missing or one the shape does not name."""
    shape = METRICS_OF.get(record.kind)
    if shape is None:
        return [f"kind {record.kind!r} has no metrics shape in METRICS_OF"]
    keys = set(record.metrics)
    return ([f"{record.kind} metrics lack {k!r}" for k in sorted(shape.__required_keys__ - keys)]
            + [f"{record.kind} metrics have {k!r}, which {shape.__name__} does not name"
               for k in sorted(keys - shape.__required_keys__ - shape.__optional_keys__)])


@dataclass(frozen=True)
class Record:
    """One row of results: ``policy`` trained on one engine, run on another, at ``knob`` = ``value``."""

    kind: str
    policy: str
    trained_on: str | None = None  # engine it was trained in (None: not a trained policy)
    evaluated_on: str | None = None  # engine these metrics were measured in (None: training metrics)
    knob: str | None = None  # the setting varied ("friction", "amplitude", ...), None: none
    value: float | None = None
    metrics: Metrics = field(default_factory=dict)  # the shape METRICS_OF[kind] names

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
