"""Turn a finished training run into a shipped policy, and check shipped policies.

``export_pretrained(run_dir, name)`` writes ``skatesim/pretrained/<name>/``: the
final checkpoint's networks (plain tensors), the run's progress.csv, and a
manifest whose metrics are measured right then by ``measure`` on the shipped
file itself. ``check(name)`` measures the same metrics again with the current
code and compares them with the manifest within each metric's stated tolerance
(``tests/test_pretrained.py`` runs it for every shipped policy).
"""
from __future__ import annotations

import json
import platform
import shutil
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from skatesim import pretrained
from skatesim.systems import ROBOT_OF_SYSTEM
from skatesim.tasks import task_type
from skatesim.terrain import generate_terrain_set
from skatesim.train.evaluation.evaluate import evaluate
from skatesim.train.runs.checkpoints import checkpoint_meta, latest_checkpoint, load_checkpoint
from skatesim.train.runs.rundir import atomic_write_bytes
from skatesim.train.runs.provenance import read_environment

# the goal policy's check terrains: the first 10 of the reproduction's held-out set
# (terrain k of a set depends only on (seed, k), so these are terrains 0-9 of the 100)
CHECK_TERRAINS = {"count": 10, "seed": 10_000, "amplitude": (0.0, 0.2), "friction": (0.5, 1.0)}
STRAIGHT_EPISODES = 4
SPEED_TOLERANCE = 0.10  # relative
GOAL_TOLERANCE = 1  # successes of 10 the count may move

REGENERATE = ("skatesim reproduce --out runs/full (full size), then "
              "skatesim pretrained export --run RUN_DIR --name NAME --commit SHA for each shipped policy")


@dataclass(frozen=True)
class MetricSpec:
    """One figure a shipped policy must keep: what is measured, how, and how far it may move."""

    key: str  # the evaluate() result field
    backend: str
    episodes: int
    seed: int = 0
    stochastic: bool = False
    terrains: bool = False  # on CHECK_TERRAINS (one episode per terrain)
    overrides: tuple = ()  # EnvConfig overrides as (field, value) pairs, e.g. zero-shot on fs-cs
    relative_tolerance: float | None = None
    absolute_tolerance: float | None = None  # for counts

    def to_dict(self) -> dict:
        """The spec as plain JSON data (for the manifest)."""
        return {k: (list(map(list, v)) if k == "overrides" else v) for k, v in self.__dict__.items()}

    @classmethod
    def from_dict(cls, d: dict) -> "MetricSpec":
        """The spec a manifest holds (see :meth:`to_dict`)."""
        return cls(**{**d, "overrides": tuple(tuple(p) for p in d.get("overrides", ()))})

    def tolerance_text(self) -> str:
        """How far the figure may move, in words (for messages and the manifest)."""
        return (f"within {100 * self.relative_tolerance:.0f} %" if self.relative_tolerance is not None
                else f"within {self.absolute_tolerance:g}")

    def holds(self, shipped: float, now: float) -> bool:
        """Both ways: a change that makes a policy better also means the physics it was trained in moved."""
        tol = self.relative_tolerance * abs(shipped) if self.relative_tolerance is not None else self.absolute_tolerance
        return abs(now - shipped) <= tol


def metric_specs(task: str, backend: str) -> list[MetricSpec]:
    """What a shipped policy of ``task`` trained in ``backend`` is checked on."""
    if task_type(task).has_success:
        return [MetricSpec("successes", backend, CHECK_TERRAINS["count"], terrains=True, absolute_tolerance=GOAL_TOLERANCE)]
    return [MetricSpec("mean_forward_speed_mps", backend, STRAIGHT_EPISODES, relative_tolerance=SPEED_TOLERANCE)]


def command_of(name: str, spec: MetricSpec) -> str:
    """The shell command that measures ``spec`` for shipped policy ``name``."""
    if spec.overrides:
        return (f"python -c \"from skatesim.train.deploy.pretrained import *; "
                f"print(measure('{name}', MetricSpec.from_dict({spec.to_dict()!r})))\"")
    cmd = (f"skatesim eval --checkpoint pretrained:{name} --backend {spec.backend} --episodes {spec.episodes} "
           f"--seed {spec.seed}{' --stochastic' if spec.stochastic else ''}")
    if spec.terrains:
        t = CHECK_TERRAINS
        gen = (f"skatesim terrain generate --count {t['count']} --seed {t['seed']} --amplitude "
               f"{t['amplitude'][0]}:{t['amplitude'][1]} --friction {t['friction'][0]}:{t['friction'][1]} "
               f"--mesh obj --out T && ")
        cmd = gen + cmd + " --terrains T"
    return f"{cmd} --json  # field {spec.key}"


def check_terrains(directory: Path) -> Path:
    """CHECK_TERRAINS written in ``directory`` (unless there already); its index.json."""
    index = Path(directory) / "index.json"
    if not index.is_file():
        t = CHECK_TERRAINS
        generate_terrain_set(directory, t["count"], t["seed"], amplitude=t["amplitude"], friction=t["friction"],
                             mesh_format="obj")
    return index


def measure(checkpoint, spec: MetricSpec, terrains_dir: Path | None = None) -> float:
    """``spec``'s figure for a checkpoint (``pretrained:NAME``, a file or a run directory), now."""
    with tempfile.TemporaryDirectory(prefix="skatesim-check-") as tmp:
        index = check_terrains(Path(terrains_dir or tmp)) if spec.terrains else None
        r = evaluate(checkpoint, backend=spec.backend, episodes=spec.episodes, terrains=index, stochastic=spec.stochastic,
                     seed=spec.seed, overrides=dict(spec.overrides))
    return float(r[spec.key])


def _git_head() -> str | None:
    try:
        return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, check=True,
                              cwd=Path(__file__).resolve().parent).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return None


def export_pretrained(run_dir, name: str, commit: str | None = None, description: str = "",
                      trained_wall_clock_s: float | None = None, note: str = "") -> Path:
    """Ship the final checkpoint of ``run_dir`` as pretrained policy ``name``; returns its manifest path.
    ``commit``: the commit the run was trained at (default: this checkout's HEAD, noted as such);
    ``note``: anything a reader of the figures should know (e.g. how loaded the machine was)."""
    import re

    import torch

    if not re.fullmatch(r"[A-Za-z0-9][A-Za-z0-9._-]*", name):
        raise ValueError(f"pretrained name {name!r} must be letters, digits, '.', '_' or '-' (no path)")
    run_dir = Path(run_dir)
    ck = latest_checkpoint(run_dir)
    if ck is None:
        raise FileNotFoundError(f"run directory '{run_dir}' has no checkpoints to export")
    loaded = load_checkpoint(ck)
    meta = checkpoint_meta(loaded).to_dict()
    trained_with = read_environment(run_dir) or None  # before anything is written; None: a run from before it
    cfg = meta["config"]
    env = cfg["env"]
    out = pretrained.ROOT / name
    out.mkdir(parents=True, exist_ok=True)
    nets = {k: {p: t.clone() for p, t in loaded[k].items()} for k in ("actor_state_dict", "critic_state_dict")}
    torch.save(nets, out / pretrained.WEIGHTS)
    shutil.copyfile(run_dir / "progress.csv", out / pretrained.CURVE)
    env_now = pretrained.canonical_env_config(env)
    m = {"name": name, "description": description, "task": env["task"], "system": env["system"],
         "trained_in": env["backend"], "training_config": cfg, "env_steps": meta["env_steps"],
         "iterations": meta["iteration"] + 1, "seed": cfg["seed"],
         "training_wall_clock_s": round(trained_wall_clock_s or meta["wall_clock_s"], 1),
         "commit": commit or _git_head(), "commit_is": "trained at" if commit else "exported at (HEAD)",
         "source_checkpoint": str(ck), "exported": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
         "machine": f"{platform.machine()}, {platform.python_version()}",
         "trained_with": trained_with,
         # every load checks policy.pt against it (skatesim.pretrained.verified_weights)
         pretrained.WEIGHTS_HASH: pretrained.file_sha256(out / pretrained.WEIGHTS),
         "expects": {"robot": _robot(env["system"]), "robot_description_sha256":
                     pretrained.robot_description_hash(env["system"]),
                     "env_config_sha256": pretrained.env_config_hash(env_now), "env_config": env_now},
         "checkpoint_meta": json.loads(json.dumps(meta)), "note": note, "regenerate": REGENERATE, "metrics": []}
    atomic_write_bytes(out / pretrained.MANIFEST, json.dumps(m, indent=1).encode())
    for spec in metric_specs(env["task"], env["backend"]):
        m["metrics"].append({"spec": spec.to_dict(), "value": measure(pretrained.PREFIX + name, spec),
                             "tolerance": spec.tolerance_text(), "command": command_of(name, spec)})
    atomic_write_bytes(out / pretrained.MANIFEST, json.dumps(m, indent=1).encode())
    return out / pretrained.MANIFEST


def _robot(system: str) -> str:
    return ROBOT_OF_SYSTEM[system]


@dataclass
class CheckResult:
    """One manifest figure measured again now."""

    name: str
    key: str
    shipped: float
    now: float
    tolerance: str
    ok: bool
    command: str

    def message(self) -> str:
        """One line saying what moved, by how much, how it was measured and how to regenerate."""
        return (f"shipped policy '{self.name}': {self.key} = {self.now:.4g} now, {self.shipped:.4g} in its manifest "
                f"(must be {self.tolerance}; measured by: {self.command}). If the physics or env changed on "
                f"purpose, regenerate the shipped policies: {REGENERATE}")


def check(name: str) -> list[CheckResult]:
    """Every manifest metric of shipped policy ``name``, measured now with the current code."""
    m = pretrained.manifest(name)
    out = []
    for entry in m["metrics"]:
        spec = MetricSpec.from_dict(entry["spec"])
        now = measure(pretrained.PREFIX + name, spec)
        out.append(CheckResult(name, spec.key, entry["value"], now, entry["tolerance"], spec.holds(entry["value"], now),
                               entry["command"]))
    return out
