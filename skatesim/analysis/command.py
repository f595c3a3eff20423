"""What ``skatesim compare-systems`` computes (its flags and output are in skatesim/cli/compare_systems.py).

``comparison(args, load_policy)`` takes the parsed flags (a, b, backend, references, seconds,
amplitude, quantise, figure); ``load_policy(name, **env_overrides)`` -> (policy, env) is the
training layer's ``load_pretrained``, passed in so this core module never imports it.
"""
from __future__ import annotations

import dataclasses
from typing import Callable

from skatesim.analysis.figures import plot_comparison
from skatesim.analysis.references import (AXES, References, chirp_references, gait_references, policy_references,
                                          quantised, step_references)
from skatesim.analysis.tracking import Comparison, compare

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


def comparison(args, load_policy: Callable | None = None) -> Comparison:
    """The comparison ``args`` describe (and its figure, if ``args.figure`` names one)."""
    refs = build_references(args.references, args.seconds, args.amplitude, load_policy)
    if args.quantise is not None:
        refs = quantised(refs, args.quantise)
    c = compare(refs, args.a, args.b, args.backend)
    if args.figure:
        plot_comparison(c, args.figure)
    return c


def comparison_data(c: Comparison) -> dict:
    """The comparison as plain data (NaN stays NaN: the printer makes it strict JSON)."""
    return {"references": c.references, "backend": c.backend,
            "reports": [dataclasses.asdict(r) for r in c.reports], "gap_rms": c.gap_rms.tolist()}
