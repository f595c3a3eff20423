"""What `skatesim pretrained list` and `show` print: typed rows read from the shipped manifests.

A manifest names its ``recipe``, its ``stages`` (each stage's env steps: a second stage's
policy also cost its first stage's, a best-of-n one its unchosen candidates'), its ``heldout``
successes (k of N held-out terrains per engine) and whether it is the ``recommended`` policy
for its task and system. A manifest without these keys (an own policy exported before them)
lists its own run as the only stage and no held-out counts.
"""
from __future__ import annotations

import json
import textwrap
from dataclasses import asdict, dataclass

import yaml

from skatesim import pretrained

ENGINE_NAMES = {"mujoco": "MuJoCo", "pybullet": "PyBullet", "warp": "Warp"}


@dataclass(frozen=True)
class Stage:
    """One training stage in a shipped policy's lineage."""
    description: str
    env_steps: int


@dataclass(frozen=True)
class HeldOut:
    """A shipped policy's successes on the held-out terrains in one engine."""
    engine: str
    successes: int
    terrains: int
    deterministic: bool  # the mean action instead of a sample from the policy

    def text(self) -> str:
        return f"{ENGINE_NAMES.get(self.engine, self.engine)} {self.successes} of {self.terrains}"


@dataclass(frozen=True)
class PolicyRow:
    """One shipped policy as `pretrained list` shows it."""
    name: str
    task: str
    system: str
    trained_in: str
    recipe: str | None
    seed: int
    stages: tuple[Stage, ...]
    unchosen_env_steps: int  # env steps of the first-stage candidates a best-of-n recipe did not continue
    heldout: tuple[HeldOut, ...]
    heldout_source: str | None
    figures: tuple[str, ...]  # the figures `pretrained check` measures again
    recommended: bool
    commit: str
    description: str

    @property
    def total_env_steps(self) -> int:
        """Env steps over every stage of this policy's lineage."""
        return sum(s.env_steps for s in self.stages)

    def to_dict(self) -> dict:
        return {**asdict(self), "total_env_steps": self.total_env_steps}


def _figure(entry: dict) -> str:
    spec = entry["spec"]
    where = ENGINE_NAMES.get(spec["backend"], spec["backend"])
    return f"{spec['key']} {entry['value']:.3g} ({where}, {spec['episodes']} episodes, {entry['tolerance']})"


def row(name: str) -> PolicyRow:
    """The listing row of shipped policy ``name``."""
    m = pretrained.manifest(name)
    stages = tuple(Stage(s["stage"], int(s["env_steps"])) for s in m.get("stages") or ()) or (
        Stage("this run", int(m["env_steps"])),)
    held = m.get("heldout") or {}
    heldout = tuple(HeldOut(e, int(k), int(held["terrains"]), det)
                    for det, key in ((False, "sampled"), (True, "deterministic"))
                    for e, k in (held.get(key) or {}).items())
    return PolicyRow(name=m["name"], task=m["task"], system=m["system"], trained_in=m["trained_in"],
                     recipe=m.get("recipe"), seed=int(m["seed"]), stages=stages,
                     unchosen_env_steps=int(m.get("unchosen_candidates_env_steps") or 0), heldout=heldout,
                     heldout_source=held.get("source"), figures=tuple(_figure(e) for e in m["metrics"]),
                     recommended=bool(m.get("recommended")), commit=(m.get("commit") or "?")[:10],
                     description=m.get("description") or "")


def rows() -> list[PolicyRow]:
    """Every shipped policy's row, by name; a second recommended policy for one task and system
    is an error naming both (the listing marks one)."""
    out = [row(n) for n in pretrained.names()]
    seen: dict[tuple[str, str], str] = {}
    for r in out:
        if r.recommended:
            key = (r.task, r.system)
            if key in seen:
                raise ValueError(f"shipped policies '{seen[key]}' and '{r.name}' are both marked recommended for "
                                 f"{r.task} on {r.system}; a manifest's 'recommended' marks one")
            seen[key] = r.name
    return out


def listing_json(policies: list[PolicyRow]) -> list[dict]:
    """`pretrained list --json`: per policy the row's fields, its total steps, and (as before the
    stages) ``env_steps`` of its last stage and its measured figures in one ``metrics`` text."""
    return json.loads(json.dumps([{**r.to_dict(), "env_steps": r.stages[-1].env_steps, "metrics": "; ".join(r.figures),
                                   "heldout_text": heldout_text(r)} for r in policies]))  # tuples as lists


def steps_text(r: PolicyRow) -> str:
    """``4,001,792 env steps (2,000,896 + 2,000,896)``, with a best-of-n recipe's unchosen candidates."""
    text = f"{r.total_env_steps:,} env steps"
    if len(r.stages) > 1:
        text += f" ({' + '.join(f'{s.env_steps:,}' for s in r.stages)})"
    if r.unchosen_env_steps:
        text += f"; its recipe also trained {r.unchosen_env_steps:,} in the first stages it was chosen over"
    return text


def heldout_text(r: PolicyRow) -> str | None:
    """``held-out terrains, sampled: MuJoCo 99 of 100, ...; deterministic: ...``, or None."""
    if not r.heldout:
        return None
    parts = []
    for det, label in ((False, "sampled"), (True, "deterministic")):
        counts = [h.text() for h in r.heldout if h.deterministic == det]
        if counts:
            parts.append(f"{label}: {', '.join(counts)}")
    return "held-out terrains, " + "; ".join(parts)


def listing_lines(policies: list[PolicyRow]) -> list[str]:
    """The text of `skatesim pretrained list`: per policy a line of what it is, then its steps,
    its held-out successes (or its measured figures) and a mark on the recommended ones."""
    out = []
    for r in policies:
        mark = f"  <- recommended for {r.task} on {r.system}" if r.recommended else ""
        out.append(f"{r.name}{mark}")
        out.append(f"    {r.task}, {r.system}, trained in {ENGINE_NAMES.get(r.trained_in, r.trained_in)}, "
                   f"recipe {r.recipe or '(not recorded)'}, seed {r.seed}, commit {r.commit}")
        out.append(f"    {steps_text(r)}")
        out.append(f"    {heldout_text(r) or 'measured: ' + '; '.join(r.figures)}")
    n = sum(r.recommended for r in policies)
    out.append(f"{len(policies)} shipped policies ({n} recommended), {pretrained.total_size_bytes() / 1e6:.2f} MB; "
               "use one as --checkpoint pretrained:NAME, details: skatesim pretrained show NAME")
    return out


def show_text(name: str) -> str:
    """The text of `skatesim pretrained show NAME`: the listing's lines, the description, then
    the whole manifest as YAML."""
    r = row(name)
    head = listing_lines([r])[:-1]
    if r.heldout_source:
        head.append(f"    held-out counts: {r.heldout_source}, seed {r.seed}")
    head += [f"    {s.env_steps:>12,}  {s.description}" for s in r.stages]
    head += ["", *textwrap.wrap(r.description, 100)] if r.description else []
    manifest = json.loads(json.dumps(pretrained.manifest(name)))
    body = yaml.safe_dump(manifest, sort_keys=False, width=100, allow_unicode=True, default_flow_style=None)
    return "\n".join(head + ["", "manifest:", textwrap.indent(body.rstrip(), "  ")]) + "\n"
