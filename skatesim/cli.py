"""The `skatesim` command line. Subcommands import their modules lazily."""
from __future__ import annotations

import argparse
import json
import sys

from skatesim.backends.base import BACKENDS
from skatesim.systems import SYSTEMS


def _openloop(args) -> int:
    from skatesim.openloop import plot_skates, run_openloop

    res = run_openloop(args.system, args.backend, args.steps, record=bool(args.plot))
    if args.plot:
        plot_skates(res, args.plot)
    if args.json:
        print(json.dumps(res.summary()))
    else:
        s = res.summary()
        print(f"{s['system']} on {s['backend']}: {s['distance_x_m']:.2f} m forward in {s['seconds']:.1f} s "
              f"({s['mean_speed_mps']:.2f} m/s), lateral {s['lateral_y_m']:+.2f} m, "
              f"heading drift {s['heading_drift_rad']:+.3f} rad, fell: {s['fell']}")
    return 0


def _train(args) -> int:
    from skatesim.envs.config import EnvConfig
    from skatesim.train.config import TrainConfig
    from skatesim.train.runner import train

    if args.resume:
        summary = train(None, args.out, resume=True, quiet=args.quiet)
    elif args.config:  # repeat a run exactly as its config.yaml says
        from skatesim.train.runner import read_config

        summary = train(read_config(args.config), args.out, quiet=args.quiet)
    else:
        overrides = {"system": args.system, "backend": args.backend, "num_envs": args.num_envs,
                     "ik_mode": args.ik, "seed": args.seed, "num_workers": args.workers}
        if args.terrain_amplitude is not None:
            overrides["terrain_amplitude"] = args.terrain_amplitude
        env = EnvConfig.for_task(args.task, **overrides)
        cfg = TrainConfig(env=env, total_steps=args.steps or 100_000, seed=args.seed, init_from=args.init_from,
                          save_interval=args.save_interval)
        if args.recipe:
            from skatesim.train.recipes import apply_recipe

            cfg = apply_recipe(cfg, args.recipe, steps_given=args.steps is not None)
        summary = train(cfg, args.out, quiet=args.quiet)
    print(json.dumps(summary))
    return 0


def _eval(args) -> int:
    from skatesim.train.evaluate import evaluate

    res = evaluate(args.checkpoint, backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                   stochastic=args.stochastic, seed=args.seed, overrides={"num_workers": args.workers})
    if args.json:
        print(json.dumps(res))
    else:
        succ = f", success {res['success_rate']:.2f}" if "success_rate" in res else ""
        print(f"{res['episodes']} episodes on {res['backend']}: mean return {res['mean_return']:.2f}, "
              f"forward speed {res['mean_forward_speed_mps']:.2f} m/s{succ}")
    return 0


def _export(args) -> int:
    from skatesim.train.export import export_onnx

    print(export_onnx(args.checkpoint, args.onnx))
    return 0


def _play(args) -> int:
    from skatesim.train.video import play

    res = play(args.checkpoint, backend=args.backend, video=args.video, seconds=args.seconds,
               stochastic=args.stochastic, system=args.system)
    print(json.dumps(res))
    return 0


def _crosscheck(args) -> int:
    from skatesim.crosscheck import format_table, run_crosscheck

    res = run_crosscheck(args.steps)
    print(json.dumps(res) if args.json else format_table(res))
    return 0


def _reproduce(args) -> int:
    from skatesim.train.reproduce import reproduce

    preset = "smoke" if args.smoke else "quick" if args.quick else "full"
    print(reproduce(args.out, preset, backends=args.backends, report_only=args.report_only, jobs=args.jobs,
                    address=args.address))
    return 0


def _sweep(args) -> int:
    from skatesim.train.jobs import JobRunner
    from skatesim.train.sweep import sweep

    knobs = {k: v for k, v in (("friction", args.friction), ("amplitude", args.amplitude),
                               ("mass", args.mass_scale), ("gain", args.gain_scale)) if v}
    rows = sweep(args.checkpoints, args.engines, knobs, args.out, episodes=args.episodes, seed=args.seed,
                 stochastic=args.stochastic, terrains=args.terrains, shard_size=args.shard_size,
                 runner=JobRunner(address=args.address, what="cells"))
    failed = sum("error" in r.metrics for r in rows)
    print(f"{len(rows)} cells ({failed} failed): {args.out}/sweep.csv, sweep.json, sweep.png")
    return 0


def _positive_int(text: str) -> int:
    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"expected a positive integer, got {text!r}")
    return v


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="skatesim", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True)

    o = sub.add_parser("openloop", help="run the hand-designed open-loop gait")
    o.add_argument("--system", choices=("ss", "fs-cs"), default="ss")
    o.add_argument("--backend", choices=BACKENDS, default="mujoco")
    o.add_argument("--steps", type=_positive_int, default=1000)
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", metavar="PNG", help="plot skate y and phi over the first 15 s")
    o.set_defaults(func=_openloop)

    t = sub.add_parser("train", help="train a policy with rsl_rl PPO")
    t.add_argument("--task", choices=("skate-straight", "skate-to-goal"), default="skate-straight")
    t.add_argument("--system", choices=SYSTEMS, default="ss")
    t.add_argument("--backend", choices=BACKENDS, default="mujoco")
    t.add_argument("--steps", type=_positive_int, default=None, help="env steps in total (default 100000, or "
                   "the recipe's)")
    t.add_argument("--recipe", default=None, help="a named variant of the paper's recipe (train/recipes.py): "
                   "paper, no-obs-norm, wide, long, wide-long, amplitude-range")
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--num-envs", type=_positive_int, default=64)
    t.add_argument("--ik", choices=("function", "table", "cache"), default="table", help="IK mode (fs-cs)")
    t.add_argument("--terrain-amplitude", type=float, default=None, help="m (skate-to-goal default 0.1)")
    t.add_argument("--init-from", metavar="CHECKPOINT", help="start from this policy (transfer, e.g. ss -> fs-cs)")
    t.add_argument("--save-interval", type=_positive_int, default=10, help="iterations between checkpoints")
    t.add_argument("--workers", type=_positive_int, default=1,
                   help="processes stepping the simulator (PyBullet runs on one core otherwise)")
    t.add_argument("--config", metavar="CONFIG_YAML", help="repeat a run from its config.yaml (other settings ignored)")
    t.add_argument("--resume", action="store_true", help="continue the run in --out from its last checkpoint")
    t.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    t.add_argument("--out", required=True, metavar="RUN_DIR")
    t.set_defaults(func=_train)

    e = sub.add_parser("eval", help="evaluate a checkpoint for whole episodes")
    e.add_argument("--checkpoint", required=True, help="a model_*.pt file or a run directory")
    e.add_argument("--backend", choices=BACKENDS, default="mujoco")
    e.add_argument("--episodes", type=_positive_int, default=10)
    e.add_argument("--terrains", metavar="DIR", help="a terrain set (skatesim terrain generate)")
    e.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    e.add_argument("--seed", type=int, default=0)
    e.add_argument("--workers", type=_positive_int, default=1, help="processes stepping the simulator")
    e.add_argument("--json", action="store_true")
    e.set_defaults(func=_eval)

    x = sub.add_parser("export", help="export a policy to ONNX")
    x.add_argument("--checkpoint", required=True)
    x.add_argument("--onnx", required=True, metavar="OUT")
    x.set_defaults(func=_export)

    v = sub.add_parser("play", help="render a policy (or the open-loop gait) to a video")
    v.add_argument("--checkpoint", help="omit to play the open-loop gait")
    v.add_argument("--system", choices=("ss", "fs-cs"), default="ss", help="for the open-loop gait")
    v.add_argument("--backend", choices=BACKENDS, default="mujoco")
    v.add_argument("--video", required=True, metavar="OUT.mp4")
    v.add_argument("--seconds", type=float, default=10.0)
    v.add_argument("--stochastic", action="store_true")
    v.set_defaults(func=_play)

    c = sub.add_parser("crosscheck", help="the physics checks in both engines, side by side")
    c.add_argument("--steps", type=_positive_int, default=1000, help="open-loop gait control steps")
    c.add_argument("--json", action="store_true")
    c.set_defaults(func=_crosscheck)

    r = sub.add_parser("reproduce", help="run the paper's comparison end to end and write DIR/report.md")
    size = r.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="small sizes (about 15 minutes on 2 cores)")
    size.add_argument("--smoke", action="store_true", help="tiny sizes, for tests (about a minute)")
    r.add_argument("--backends", nargs="+", choices=BACKENDS, default=None,
                   help="engines for the cross-engine part (default both)")
    r.add_argument("--jobs", type=_positive_int, default=None,
                   help="train part 1's runs this many at a time, one core each (default: one per core)")
    r.add_argument("--report-only", action="store_true",
                   help="write DIR/report.md from the parts finished so far; run nothing")
    r.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    r.add_argument("--out", required=True, metavar="DIR")
    r.set_defaults(func=_reproduce)

    w = sub.add_parser("sweep", help="evaluate checkpoints x engines x knob values on Ray: CSV, JSON, heat map")
    w.add_argument("--checkpoints", nargs="+", required=True, help="model_*.pt files or run directories")
    w.add_argument("--engines", nargs="+", choices=BACKENDS, default=list(BACKENDS))
    w.add_argument("--friction", nargs="+", type=float, metavar="MU", help="ground friction values")
    w.add_argument("--amplitude", nargs="+", type=float, metavar="M", help="terrain amplitudes (m)")
    w.add_argument("--mass-scale", nargs="+", type=float, metavar="S", help="total mass scales")
    w.add_argument("--gain-scale", nargs="+", type=float, metavar="S", help="servo gain (kp) scales")
    w.add_argument("--terrains", metavar="DIR", help="a terrain set: one episode per terrain in every cell")
    w.add_argument("--episodes", type=_positive_int, default=10, help="per cell (with --terrains: at most)")
    w.add_argument("--seed", type=int, default=0)
    w.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    w.add_argument("--shard-size", type=_positive_int, default=16, help="terrains per unit")
    w.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    w.add_argument("--out", required=True, metavar="DIR")
    w.set_defaults(func=_sweep)

    from skatesim.pretrained.cli import add_pretrained_commands

    add_pretrained_commands(sub)

    try:
        from skatesim.terrain.cli import add_terrain_commands
    except ImportError:  # pragma: no cover - terrain module missing
        pass
    else:
        add_terrain_commands(sub)
    return p


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return int(args.func(args) or 0)
    except (ValueError, FileNotFoundError, FileExistsError) as e:
        parser.exit(2, f"skatesim {args.command}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
