"""What ``skatesim compare-systems`` runs (its flags are in skatesim/cli/compare_systems.py).

``run(args, load_policy)`` takes the parsed flags (a, b, backend, references, seconds,
amplitude, quantise, figure, json); ``load_policy(name, **env_overrides)`` -> (policy, env) is
the training layer's ``load_pretrained``, passed in so this core module never imports it.
"""
from __future__ import annotations

import dataclasses
import json
import math
from typing import Callable

from skatesim.analysis.figures import plot_comparison
from skatesim.analysis.references import (AXES, References, chirp_references, gait_references, policy_references,
                                          quantised, step_references)
from skatesim.analysis.tracking import compare, format_table

def build_references(spec: str, seconds: float, amplitude: float,
                     load_policy: Callable | None = None) -> References:
    """The reference sequence named ``spec`` (see ``--references``)."""
    if spec == "gait":
        return gait_references(seconds)
    kind, _, rest = spec.partition("-")
    if kind in ("chirp", "step") and rest in AXES:
        return (chirp_references(rest, amplitude, seconds=seconds) if kind == "chirp"
                else step_references(rest, amplitude, seconds=seconds))
    if spec.startswith("policy:"):
        if load_policy is None:
            raise ValueError("--references policy:NAME needs the training layer's policy loader")
        policy, env = load_policy(spec[len("policy:"):], num_envs=1)
        env.close()
        cfg = policy.config.env.replace(init_joint_noise=0.0, init_velocity_noise=0.0)
        steps = min(cfg.episode_length, max(2, int(round(seconds / (cfg.dt * cfg.decimation)))))
        return policy_references(policy.act, cfg, steps=steps, name=spec)
    raise ValueError(f"--references '{spec}' must be gait, chirp-AXIS, step-AXIS (AXIS in {AXES}) or policy:NAME")


def _plain(x):
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    return x


def run(args, load_policy: Callable | None = None) -> int:
    """Run the comparison ``args`` describe; print the table (or JSON); 0 on success."""
    refs = build_references(args.references, args.seconds, args.amplitude, load_policy)
    if args.quantise is not None:
        refs = quantised(refs, args.quantise)
    c = compare(refs, args.a, args.b, args.backend)
    if args.figure:
        plot_comparison(c, args.figure)
    if args.json:
        print(json.dumps(_plain({"references": c.references, "backend": c.backend,
                                 "reports": [dataclasses.asdict(r) for r in c.reports],
                                 "gap_rms": c.gap_rms.tolist()}), indent=1))
    else:
        print(format_table(c))
    return 0
