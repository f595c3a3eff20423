"""``skatesim compare-systems``: the parser and the run, for the CLI package to mount.

The CLI module (skatesim/cli/compare_systems.py) makes the parser with its ``command`` helper,
calls ``add_arguments(parser)`` on it, and runs ``run(args, load_policy)`` (``register(sub)``
does both parser steps with plain argparse); ``load_policy(name, **env_overrides)`` -> (policy, env) is the
training layer's ``load_pretrained``, passed in so this core module never imports it.
"""
from __future__ import annotations

import dataclasses
import json
import math
from typing import Callable

from skatesim.analysis.references import (AXES, References, chirp_references, gait_references, policy_references,
                                          quantised, step_references)
from skatesim.analysis.tracking import compare, format_table
from skatesim.backends.base import BACKENDS

HELP = "replay one sequence of skate references on two systems and compare how each tracks it"


def register(sub):
    """Add the ``compare-systems`` parser to an argparse subparsers object; returns it."""
    p = sub.add_parser("compare-systems", help=HELP, description=HELP)
    add_arguments(p)
    return p


def add_arguments(p) -> None:
    """The command's options, on parser ``p``."""
    p.add_argument("--a", default="ss", help="first system: ss, fs-cs, fs-cs-table, or ROBOT[:IK_MODE]")
    p.add_argument("--b", default="fs-cs", help="second system (as --a)")
    p.add_argument("--backend", default="mujoco", choices=BACKENDS)
    p.add_argument("--references", default="gait",
                   help="gait | chirp-AXIS | step-AXIS (AXIS in x, y, z, phi) | policy:NAME (a shipped ss policy)")
    p.add_argument("--seconds", type=float, default=10.0,
                   help="length of the gait, chirp or step, or of the policy's episode at most (s)")
    p.add_argument("--amplitude", type=float, default=0.05, help="chirp amplitude / step size (m or rad)")
    p.add_argument("--quantise", type=float, default=None, help="round the references to this lattice step")
    p.add_argument("--figure", default=None, help="write the comparison plot (PNG) here")
    p.add_argument("--json", action="store_true", help="print the reports as JSON instead of the table")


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
        from skatesim.analysis.figures import plot_comparison

        plot_comparison(c, args.figure)
    if args.json:
        print(json.dumps(_plain({"references": c.references, "backend": c.backend,
                                 "reports": [dataclasses.asdict(r) for r in c.reports],
                                 "gap_rms": c.gap_rms.tolist()}), indent=1))
    else:
        print(format_table(c))
    return 0
