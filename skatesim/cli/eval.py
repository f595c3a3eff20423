"""``skatesim eval``: evaluate a checkpoint, or the hand-designed gait, for whole episodes.

``--system`` runs a policy on another system than the one it trained on (an ss policy on
fs-cs through IK, zero-shot, as the paper's transfer starts); ``--gait`` evaluates the
paper's Fig. 5 baseline the same way, on the same terrains, with the same JSON.
"""
from __future__ import annotations

import argparse

from skatesim.cli.common import (
    CliError,
    command,
    evaluation_flags,
    flag,
    positive_int,
    print_json,
    success_named,
)
from skatesim.progress import Progress
from skatesim.systems import IK_MODES, REFERENCE_SLEWS, SYSTEMS, get_system

GAIT_SYSTEM = "fs-cs"  # the paper's baseline runs on the full robot
POLICY_ONLY = ("stochastic", "reference_slew")  # flags a gait evaluation has no use for (it sets targets itself)
GAIT_ONLY = ("task",)  # a policy runs the task it trained on


def register(sub) -> argparse.ArgumentParser:
    e = command(sub, "eval", "evaluate a checkpoint, or the hand-designed gait, for whole episodes", run)
    what = e.add_mutually_exclusive_group(required=True)
    what.add_argument("--checkpoint", help="a model_*.pt file, a run directory or its checkpoints/")
    what.add_argument("--gait", action="store_true", help="the hand-designed open-loop gait (the paper's baseline)")
    evaluation_flags(e, episodes=10)
    e.add_argument("--system", choices=SYSTEMS, default=None,
                   help="the system to run on (default: the policy's own; fs-cs for --gait); a policy runs "
                        "zero-shot on a system with its observation and action shapes, others are refused")
    e.add_argument("--ik", choices=IK_MODES, default=None,
                   help="a policy's IK mode on a system that uses IK (default: the policy's own, else table; "
                        "the gait solves its IK live)")
    e.add_argument("--reference-slew", choices=REFERENCE_SLEWS, default=None,
                   help="a policy's reference slew on a system that uses IK (default: the policy's own): 'task' "
                        "slews the skate references before the IK so each joint keeps its speed rating")
    e.add_argument("--task", choices=("skate-straight", "skate-to-goal"), default=None,
                   help="--gait only: the task it is scored on (default: skate-straight)")
    e.add_argument("--episode-length", type=positive_int, default=None,
                   help="control steps per episode (default: the policy's own; the paper's 1000 for --gait)")
    e.add_argument("--workers", type=positive_int, default=1, help="processes stepping the simulator")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")
    return e


def run(args) -> int:
    given = getattr(args, "given", set())
    unused = [d for d in (GAIT_ONLY if args.checkpoint else POLICY_ONLY) if d in given]
    if unused:
        raise CliError(f"{flag(unused[0])} applies to {'--gait' if args.checkpoint else 'a --checkpoint'} only")
    overrides = env_overrides(args)
    bar = Progress("eval", args.episodes, "episodes", quiet=args.quiet)
    res = success_named(gait_result(args, overrides, bar) if args.gait else policy_result(args, overrides, bar))
    if args.json:
        print_json(res)
    else:
        print(one_line(res))
    return 0


def env_overrides(args) -> dict:
    """The EnvConfig fields the command line sets; an IK mode only on a system that uses IK."""
    over = {"num_workers": args.workers}
    if args.system is not None:
        over["system"] = args.system
    if args.ik is not None:
        if args.gait:
            raise CliError("--ik applies to a --checkpoint only: the gait solves its IK live (mode 'function')")
        if args.system is not None and not get_system(args.system).needs_ik:
            raise CliError(f"--ik applies to a system that uses IK (fs-cs), not '{args.system}'")
        over["ik_mode"] = args.ik
    if args.reference_slew is not None:
        over["reference_slew"] = args.reference_slew
    if args.episode_length is not None:
        over["episode_length"] = args.episode_length
    return over


def policy_result(args, overrides: dict, bar: Progress) -> dict:
    from skatesim.train.evaluation.evaluate import evaluate

    return evaluate(args.checkpoint, backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                    stochastic=args.stochastic, seed=args.seed, overrides=overrides, on_episode=bar.update)


def gait_result(args, overrides: dict, bar: Progress) -> dict:
    """The gait through the function the reproduction evaluates it with (evaluate_gait), on the
    paper's env for the task: the same terrains give the same episodes as the reproduction's."""
    from skatesim.envs.config import EnvConfig
    from skatesim.train.evaluation.evaluate import evaluate_gait

    system = overrides.pop("system", GAIT_SYSTEM)
    if not get_system(system).skate_space:
        raise CliError(f"the open-loop gait is defined in skate space: --system '{system}' is a joint-space system")
    cfg = EnvConfig.for_task(args.task or "skate-straight", system=system, backend=args.backend, seed=args.seed,
                             **overrides)
    res = evaluate_gait(cfg, episodes=args.episodes, terrains=args.terrains, on_episode=bar.update)
    return {"checkpoint": None, **res, "deterministic": True, "seed": args.seed}


def one_line(res: dict) -> str:
    """The evaluation in a line: who ran where, return, speed, success and divergences."""
    succ = f", success {res['success_rate']:.2f}" if res["success_rate"] is not None else ""
    speed = res["mean_forward_speed_mps"]
    speed = "none (every episode diverged)" if speed is None else f"{speed:.2f} m/s"
    n = res.get("diverged", 0)
    why = "; ".join(f"{k}: {c}" for k, c in (res.get("divergence_reasons") or {}).items())
    div = f"; {n} diverged ({why}), speed over the others" if n else ""
    who = "gait" if res.get("trained_on") is None else f"{res['trained_on']} policy"
    return (f"{res['episodes']} episodes, {who} on {res['evaluated_on']} in {res['backend']}: mean return "
            f"{res['mean_return']:.2f}, forward speed {speed}{succ}{div}")
