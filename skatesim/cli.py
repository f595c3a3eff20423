"""skatesim: train a skating quadruped in task space or joint space, evaluate it in
MuJoCo and PyBullet, export it, and reproduce Bellegarda & Byl's comparison.

Subcommands import their modules lazily. Bad input ends with one line naming the
problem and exit status 2. Long work reports progress on stderr (``--quiet``
silences it); results go to stdout.
"""
from __future__ import annotations

import argparse
import json
import math
import sys

from skatesim import __version__
from skatesim.backends.base import BACKENDS, SimulationError
from skatesim.systems import IK_MODES, SYSTEMS
from skatesim.train.runs.rundir import RunDirLocked
from skatesim.validation import positive_int_arg



class CliError(ValueError):
    """A command line that cannot be honoured as written (exit 2, one line)."""


def _json_safe(x):
    """``x`` with NaN and infinities as None, so the output is strict JSON."""
    if isinstance(x, float) and not math.isfinite(x):
        return None
    if isinstance(x, dict):
        return {k: _json_safe(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_json_safe(v) for v in x]
    return x


def print_json(obj) -> None:
    """Print one strict-JSON object (null, never NaN)."""
    print(json.dumps(_json_safe(obj), allow_nan=False))


def _summary(d: dict) -> dict:
    """Train and eval summaries name success the same way: ``success_rate``, null
    where the task has none."""
    d = dict(d)
    if d.get("success_rate", "") == "":
        d["success_rate"] = None
    return d


def _given(parser: argparse.ArgumentParser, argv: list[str]) -> set[str]:
    """The dests of the options written on the command line (abbreviations are off)."""
    out = set()
    for a in parser._actions:
        if any(tok == o or tok.startswith(o + "=") for o in a.option_strings for tok in argv):
            out.add(a.dest)
    return out


def _flag(dest: str) -> str:
    return "--" + dest.replace("_", "-")


# -- openloop ------------------------------------------------------------------

def _openloop(args) -> int:
    from skatesim.openloop import plot_skates, run_openloop

    res = run_openloop(args.system, args.backend, args.steps, record=bool(args.plot))
    if args.plot:
        plot_skates(res, args.plot)
    if args.json:
        print_json(res.summary())
    else:
        s = res.summary()
        print(f"{s['system']} on {s['backend']}: {s['distance_x_m']:.2f} m forward in {s['seconds']:.1f} s "
              f"({s['mean_speed_mps']:.2f} m/s), lateral {s['lateral_y_m']:+.2f} m, "
              f"heading drift {s['heading_drift_rad']:+.3f} rad, fell: {s['fell']}")
    return 0


# -- train -----------------------------------------------------------------------

# flags that set a field of the run's TrainConfig: dest -> (section, field)
TRAIN_FIELDS = {"task": ("env", "task"), "system": ("env", "system"), "backend": ("env", "backend"),
                "num_envs": ("env", "num_envs"), "ik": ("env", "ik_mode"), "workers": ("env", "num_workers"),
                "terrain_amplitude": ("env", "terrain_amplitude"), "steps": ("", "total_steps"),
                "seed": ("", "seed"), "init_from": ("", "init_from"), "save_interval": ("", "save_interval"),
                "device": ("env", "device"), "steps_per_env": ("ppo", "steps_per_update")}
# what a resumed run may change: its length, and how many processes step it (same results)
RESUMABLE = {"steps", "workers"}


def _with_flags(cfg, args, dests):
    """``cfg`` with the given train flags applied (then the --set assignments)."""
    from dataclasses import replace

    from skatesim.train.ppo.config import apply_overrides

    env, top = {}, {}
    for d in dests - {"steps_per_env"}:
        section, name = TRAIN_FIELDS[d]
        (env if section == "env" else top)[name] = getattr(args, d)
    if "seed" in top:  # the run's seed seeds its envs too (the runner does the same)
        env["seed"] = top["seed"]
    if "task" in env and env["task"] != cfg.env.task:  # the task's own defaults (terrain, friction)
        from skatesim.envs.config import EnvConfig

        base = {k: v for k, v in cfg.env.to_dict().items() if k not in ("task", "friction_range", "terrain_amplitude")}
        cfg = replace(cfg, env=EnvConfig.for_task(env.pop("task"), **base))
    try:
        cfg = replace(cfg, env=cfg.env.replace(**env), **top)
        if "steps_per_env" in dests and args.steps_per_env is not None:
            # thousands of GPU envs: keep each env's rollout long instead of the paper's
            # 2048-step batch split over the envs (1 step each at 2048+ envs)
            cfg = replace(cfg, ppo=replace(cfg.ppo, steps_per_update=args.steps_per_env * cfg.env.num_envs))
    except (TypeError, ValueError) as e:
        raise CliError(str(e)) from None
    return apply_overrides(cfg, args.set or [])


def _note_steps(cfg) -> None:
    """Say how many steps will run when --steps is not a whole number of iterations."""
    run = cfg.iterations * cfg.steps_per_iteration
    if run != cfg.total_steps:
        per = f"{cfg.env.num_envs} envs x {cfg.steps_per_env} steps"
        print(f"skatesim train: note: --steps {cfg.total_steps:,} is not a whole number of iterations of "
              f"{cfg.steps_per_iteration:,} env steps ({per}); {run:,} steps will run "
              f"({cfg.iterations} iteration{'s' if cfg.iterations > 1 else ''})", file=sys.stderr)


def _train(args) -> int:
    from pathlib import Path

    from skatesim.envs.config import EnvConfig
    from skatesim.train.ppo.config import TrainConfig
    from skatesim.train.ppo.training import train
    from skatesim.train.runs.files import read_config, write_config

    flags = args.given & set(TRAIN_FIELDS)
    if args.resume:
        refused = sorted((flags - RESUMABLE) | ({"config"} if args.config else set()) | (
            {"set"} if args.set else set()) | ({"recipe"} if args.recipe else set()))
        if refused:
            raise CliError(f"--resume continues the run in --out as its config.yaml says; "
                           f"{', '.join(_flag(d) for d in refused)} cannot change it (only --steps and "
                           f"--workers can; start a new run with --config {args.out}/config.yaml instead)")
        saved_path = Path(args.out) / "config.yaml"
        if flags:
            saved = read_config(saved_path)
            cfg = _with_flags(saved, args, flags)
            if cfg.total_steps < saved.total_steps:
                raise CliError(f"--steps {cfg.total_steps:,} is below the run's {saved.total_steps:,}: "
                               "a resumed run can only be extended")
            _note_steps(cfg)
            write_config(cfg, saved_path)  # the run's config says how long it now is
            print(f"skatesim train: resuming {args.out} with "
                  + ", ".join(f"{_flag(d)} {getattr(args, d)}" for d in sorted(flags)), file=sys.stderr)
        summary = _train_to_stderr(train, None, args.out, resume=True, quiet=args.quiet)
    else:
        if args.config:  # repeat a run as its config.yaml says, with the flags given on top
            base = read_config(args.config)
        else:
            base = TrainConfig(env=EnvConfig.for_task(args.task))
            flags |= set(TRAIN_FIELDS) - {"task", "terrain_amplitude"}
            if args.terrain_amplitude is not None:
                flags.add("terrain_amplitude")
            if args.recipe and "steps" not in args.given:
                flags.discard("steps")  # the recipe's own budget
        if args.recipe:  # before the flags and --set, which apply on top of it
            from skatesim.train.experiments.recipes import apply_recipe

            try:
                base = apply_recipe(base, args.recipe, steps_given=False)
            except ValueError as e:
                raise CliError(str(e)) from None
        cfg = _with_flags(base, args, flags)
        if args.recipe and cfg.init_from is None:
            from skatesim.train.experiments.recipes import RECIPES, candidate_seeds, second_stage_seeds

            r = RECIPES[args.recipe]
            if r.start_from is not None:
                pick = (f"; it continues the best of {r.first_stage_candidates} such runs (seeds "
                        f"{', '.join(map(str, candidate_seeds(r, cfg.seed)))}) on validation terrains, which "
                        "'skatesim ablation' chooses for you" if r.first_stage_candidates > 1 else "")
                pick += (f"; the ablation also trains {r.second_stage_candidates} second stages from it (seeds "
                         f"{', '.join(map(str, second_stage_seeds(r, cfg.seed)))}) and keeps the one whose worst "
                         "engine on validation is best" if r.second_stage_candidates > 1 else "")
                raise CliError(f"recipe '{args.recipe}' continues a finished run of recipe '{r.start_from}': "
                               f"pass --init-from RUN_DIR (e.g. one trained with --recipe {r.start_from} and the same "
                               f"--seed){pick}")
        if cfg.env.device is not None and cfg.env.backend != "warp":
            raise CliError(f"--device {cfg.env.device} is for --backend warp (got --backend {cfg.env.backend})")
        _note_steps(cfg)
        summary = _train_to_stderr(train, cfg, args.out, quiet=args.quiet)
    print_json(_summary(summary))
    return 0


def _train_to_stderr(train, *args, **kwargs) -> dict:
    """Run ``train`` with its progress lines on stderr, so stdout holds the JSON summary alone."""
    import contextlib

    with contextlib.redirect_stdout(sys.stderr):
        return train(*args, **kwargs)


# -- eval, export, play, view ------------------------------------------------------

def _eval(args) -> int:
    from skatesim.progress import Progress
    from skatesim.train.evaluation.evaluate import evaluate

    bar = Progress("eval", args.episodes, "episodes", quiet=args.quiet)
    res = evaluate(args.checkpoint, backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                   stochastic=args.stochastic, seed=args.seed, overrides={"num_workers": args.workers},
                   on_episode=bar.update)
    res = _summary(res)
    if args.json:
        print_json(res)
    else:
        succ = f", success {res['success_rate']:.2f}" if res["success_rate"] is not None else ""
        print(f"{res['episodes']} episodes on {res['backend']}: mean return {res['mean_return']:.2f}, "
              f"forward speed {res['mean_forward_speed_mps']:.2f} m/s{succ}")
    return 0


def _eval_checkpoints(args) -> int:
    from skatesim.progress import Progress
    from skatesim.train.evaluation.checkpoint_curve import CurveSettings, checkpoint_curve, run_checkpoints

    total = sum(len(run_checkpoints(r, args.every, args.from_iteration)) for r in args.runs)
    bar = Progress("eval-checkpoints", total, "checkpoints", quiet=args.quiet)
    settings = CurveSettings(backend=args.backend, episodes=args.episodes, terrains=args.terrains,
                             stochastic=args.stochastic, seed=args.seed)
    curve = checkpoint_curve(args.runs, args.out, settings, every=args.every, start=args.from_iteration,
                             jobs=args.jobs, progress=bar.update)
    print(f"{args.out}/curve.md, curve.json, curve.png: {total} checkpoints of {len(curve['runs'])} runs")
    return 0


def _average(args) -> int:
    from pathlib import Path

    from skatesim.train.runs.rundir import atomic_torch_save
    from skatesim.train.ppo.averaging import averaged_checkpoint

    final = averaged_checkpoint(Path(args.run), args.average_from, args.every)
    its = final["infos"]["skatesim"]["averaged_iterations"]
    atomic_torch_save(final, Path(args.out))
    print(f"{args.out}: the mean of {len(its)} checkpoints of {args.run} (iterations {', '.join(map(str, its))})")
    return 0


def _export(args) -> int:
    from skatesim.progress import Progress

    targets = [t for t in ("onnx", "mjcf", "urdf") if getattr(args, t)]
    if not targets:
        raise CliError("nothing to export: give --onnx FILE, --mjcf DIR or --urdf FILE")
    if args.onnx and not args.checkpoint:
        raise CliError("--onnx needs --checkpoint (the policy to export)")
    robot_flags = [f for f, v in (("--system", args.system), ("--terrain", args.terrain)) if v is not None]
    if robot_flags and not (args.mjcf or args.urdf):
        raise CliError(f"{', '.join(robot_flags)} only apply to --mjcf / --urdf")
    if args.terrain and not args.mjcf:
        raise CliError("--terrain only applies to --mjcf (URDF holds the robot alone)")
    if args.action_convention != "rsl_rl" and not args.onnx:
        raise CliError("--action-convention only applies to --onnx")
    if args.checkpoint and not args.onnx:
        raise CliError("--checkpoint only applies to --onnx (the scene and robot come from --system)")
    bar = Progress("export", len(targets), "files", quiet=args.quiet)
    if args.onnx:
        from skatesim.train.deploy.onnx_export import describe_onnx, export_onnx

        path = export_onnx(args.checkpoint, args.onnx, action_convention=args.action_convention)
        bar.update()
        print(path)
        for line in describe_onnx(path):
            print("  " + line)
    if args.mjcf or args.urdf:
        from skatesim.robots import load_robot
        from skatesim.systems import ROBOT_OF_SYSTEM

        robot = load_robot(ROBOT_OF_SYSTEM[args.system or "ss"])
    if args.mjcf:
        from skatesim.backends.mjcf_export import write_mjcf

        print(write_mjcf(_export_scene(robot, args.terrain), args.mjcf))
        bar.update()
    if args.urdf:
        from skatesim.urdf import write_urdf

        print(write_urdf(robot, args.urdf))
        bar.update()
    return 0


def _export_scene(robot, terrain_arg: str | None):
    """The scene the envs compile (EnvConfig's dt and decimation) on the --terrain asked for."""
    from pathlib import Path

    from skatesim.description import Scene, Terrain
    from skatesim.envs.config import EnvConfig

    if terrain_arg is None:
        terrain = Terrain()
    elif Path(terrain_arg).suffix == ".npz":
        from skatesim.terrain import load_terrain

        if not Path(terrain_arg).is_file():
            raise CliError(f"--terrain: no such file '{terrain_arg}'")
        terrain = load_terrain(terrain_arg)
    else:
        try:
            amplitude = float(terrain_arg)
        except ValueError:
            raise CliError(f"--terrain: expected a terrain .npz or an amplitude in m, got {terrain_arg!r}") from None
        from skatesim.terrain import flat_terrain, sinusoid_heightfield

        terrain = sinusoid_heightfield(amplitude, seed=0) if amplitude > 0 else flat_terrain()
    return Scene(robot, terrain=terrain, dt=EnvConfig.dt, decimation=EnvConfig.decimation)


def _play(args) -> int:
    from skatesim.progress import Progress
    from skatesim.train.deploy.video import play

    if args.checkpoint and "system" in args.given:
        raise CliError("--system picks the open-loop gait's robot; with --checkpoint the policy's run fixes it")
    bar = Progress("play", 0, "frames", quiet=args.quiet)
    res = play(args.checkpoint, backend=args.backend, video=args.video, seconds=args.seconds,
               stochastic=args.stochastic, system=args.system, progress=bar)
    print_json(res)
    return 0


def _view(args) -> int:
    from skatesim.train.deploy.view import NoDisplayError, view

    try:
        view(args.checkpoint, backend=args.backend, seconds=args.seconds, stochastic=args.stochastic)
    except NoDisplayError as e:
        print(f"skatesim view: {e}", file=sys.stderr)
        return 1
    return 0


# -- crosscheck, reproduce ------------------------------------------------------------

def _crosscheck(args) -> int:
    from skatesim.crosscheck import format_table, run_crosscheck

    res = run_crosscheck(args.steps, engines=("mujoco", *[e for e in args.engines if e != "mujoco"]))
    if args.json:
        print_json(res)
    else:
        print(format_table(res))
    return 0


def _warp_warmup(args) -> int:
    from skatesim.backends.warp_batch import default_cache_dir, warmup

    rows = warmup(device=args.device, cache_dir=args.cache_dir, progress=lambda line: print(line, file=sys.stderr))
    print_json({"cache_dir": args.cache_dir or default_cache_dir(), "scenes": rows})
    return 0


def _reproduce(args) -> int:
    from skatesim.train.experiments.reproduce import reproduce

    preset = "smoke" if args.smoke else "quick" if args.quick else args.preset
    print(reproduce(args.out, preset, backends=args.backends, report_only=args.report_only, jobs=args.jobs,
                    address=args.address, device=args.device))
    return 0


def _ablation(args) -> int:
    from skatesim.train.experiments.ablation import ablation, config_from_args

    cfg = config_from_args(args.variants, args.seeds, args.steps, args.backends, args.terrains, args.num_envs,
                           args.episode_length, args.jobs)
    print(ablation(args.out, cfg, address=args.address))
    return 0


def _sweep(args) -> int:
    from skatesim.train.jobs.units import JobRunner
    from skatesim.train.evaluation.sweep import sweep

    knobs = {k: v for k, v in (("friction", args.friction), ("amplitude", args.amplitude),
                               ("mass", args.mass_scale), ("gain", args.gain_scale)) if v}
    rows = sweep(args.checkpoints, args.engines, knobs, args.out, episodes=args.episodes, seed=args.seed,
                 stochastic=args.stochastic, terrains=args.terrains, shard_size=args.shard_size,
                 runner=JobRunner(address=args.address, what="cells"))
    failed = sum("error" in r.metrics for r in rows)
    print(f"{len(rows)} cells ({failed} failed): {args.out}/sweep.csv, sweep.json, sweep.png")
    return 0


# -- the parser ---------------------------------------------------------------------------

_positive_int = positive_int_arg()


class _DefaultsFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """Appends "(default: ...)" unless the help text already says what the default is."""

    def _get_help_string(self, action):
        text = action.help or ""
        return text if "default" in text.lower() else super()._get_help_string(action)


def _command(sub, name: str, summary: str, func) -> argparse.ArgumentParser:
    """A subcommand whose --help shows its one-line summary and every default."""
    p = sub.add_parser(name, help=summary, description=summary[0].upper() + summary[1:] + ".",
                       formatter_class=_DefaultsFormatter, allow_abbrev=False)
    p.set_defaults(func=func, subparser=p)
    return p


def _evaluation_flags(p: argparse.ArgumentParser, episodes: int) -> None:
    """How a policy is evaluated: eval's flags, shared by eval-checkpoints."""
    p.add_argument("--backend", choices=BACKENDS, default="mujoco")
    p.add_argument("--episodes", type=_positive_int, default=episodes)
    p.add_argument("--terrains", metavar="DIR", help="a terrain set (skatesim terrain generate)")
    p.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    p.add_argument("--seed", type=int, default=0)


def build_parser() -> argparse.ArgumentParser:
    """The ``skatesim`` argument parser: every subcommand with its options and defaults."""
    p = argparse.ArgumentParser(prog="skatesim", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter, allow_abbrev=False)
    p.add_argument("--version", action="version", version=f"skatesim {__version__}")
    sub = p.add_subparsers(dest="command", required=True, metavar="COMMAND")

    o = _command(sub, "openloop", "run the hand-designed open-loop gait", _openloop)
    o.add_argument("--system", choices=("ss", "fs-cs"), default="ss")
    o.add_argument("--backend", choices=BACKENDS, default="mujoco")
    o.add_argument("--steps", type=_positive_int, default=1000, help="control steps")
    o.add_argument("--json", action="store_true", help="print one JSON object")
    o.add_argument("--plot", metavar="PNG", help="plot skate y and phi over the first 15 s")

    t = _command(sub, "train", "train a policy with rsl_rl PPO", _train)
    t.add_argument("--task", choices=("skate-straight", "skate-to-goal"), default="skate-straight")
    t.add_argument("--system", choices=SYSTEMS, default="ss")
    t.add_argument("--backend", choices=BACKENDS, default="mujoco")
    t.add_argument("--steps", type=_positive_int, default=100_000,
                   help="env steps in total (rounded up to whole iterations; with --resume: extend the run to this; with --recipe: the recipe's budget unless given)")
    from skatesim.train.experiments.recipes import RECIPES  # the help lists every recipe, not a copy that goes stale

    t.add_argument("--recipe", default=None, help="a named variant of the paper's recipe (train/experiments/recipes.py): "
                   + ", ".join(RECIPES))
    t.add_argument("--seed", type=int, default=0)
    t.add_argument("--num-envs", type=_positive_int, default=64)
    t.add_argument("--ik", choices=IK_MODES, default="table", help="IK mode (fs-cs)")
    t.add_argument("--terrain-amplitude", type=float, default=None, help="m (skate-to-goal default 0.1)")
    t.add_argument("--init-from", metavar="CHECKPOINT", help="start from this policy (transfer, e.g. ss -> fs-cs)")
    t.add_argument("--save-interval", type=_positive_int, default=10, help="iterations between checkpoints")
    t.add_argument("--workers", type=_positive_int, default=1,
                   help="processes stepping the simulator (PyBullet runs on one core otherwise)")
    t.add_argument("--steps-per-env", type=_positive_int, default=None,
                   help="PPO rollout length per env and update (default: the paper's 2048-step batch "
                        "split over the envs, which is 1 step each at 2048+ envs)")
    t.add_argument("--device", default=None, help="Warp device for --backend warp: cuda:0, cpu (PPO follows a CUDA one)")
    t.add_argument("--set", action="append", metavar="SECTION.FIELD=VALUE",
                   help="override any config field, e.g. ppo.learning_rate=3e-4 or env.num_envs=128 "
                        "(sections env, ppo; total_steps, seed, ... without one); repeatable")
    t.add_argument("--config", metavar="CONFIG_YAML",
                   help="start from a run's config.yaml (flags and --set given as well apply on top)")
    t.add_argument("--resume", action="store_true",
                   help="continue the run in --out from its last checkpoint (--steps N extends it)")
    t.add_argument("--quiet", action="store_true", help="no per-iteration progress lines")
    t.add_argument("--out", required=True, metavar="RUN_DIR")

    e = _command(sub, "eval", "evaluate a checkpoint for whole episodes", _eval)
    e.add_argument("--checkpoint", required=True, help="a model_*.pt file, a run directory or its checkpoints/")
    _evaluation_flags(e, episodes=10)
    e.add_argument("--workers", type=_positive_int, default=1, help="processes stepping the simulator")
    e.add_argument("--json", action="store_true", help="print one JSON object")
    e.add_argument("--quiet", action="store_true", help="no progress on stderr")

    a = _command(sub, "average", "average a run's saved weights into one checkpoint (as TrainConfig.average_from "
                 "does when training ends); the run is untouched", _average)
    a.add_argument("--run", required=True, help="a run directory")
    a.add_argument("--average-from", type=float, default=0.5,
                   help="average the checkpoints saved from this fraction of the way to the newest one on")
    a.add_argument("--every", type=positive_int_arg, default=None,
                   help="iterations between the checkpoints averaged (default: the run's save_interval)")
    a.add_argument("--out", required=True, help="the checkpoint file to write")
    c = _command(sub, "eval-checkpoints", "evaluate a run's checkpoints one by one on the same terrains "
                 "(curve.json / .md / .png)", _eval_checkpoints)
    c.add_argument("--runs", nargs="+", required=True, metavar="RUN", help="run directories (distinct names)")
    c.add_argument("--out", required=True, metavar="DIR", help="where the curve and its kept cells go")
    c.add_argument("--every", type=_positive_int, help="every N-th iteration's checkpoint (default: all on disk); "
                   "the last is always included")
    c.add_argument("--from-iteration", type=int, default=0, metavar="IT", help="skip checkpoints before IT")
    _evaluation_flags(c, episodes=100)  # each checkpoint evaluated as eval would
    c.add_argument("--jobs", type=_positive_int, default=1, help="CPUs of a local Ray instance the evaluations share (1: in this "
                   "process; RAY_ADDRESS joins a cluster)")
    c.add_argument("--quiet", action="store_true", help="no progress on stderr")

    x = _command(sub, "export", "export a policy to ONNX, or the robot and scene to MJCF / URDF", _export)
    x.add_argument("--checkpoint", help="the policy for --onnx: a model_*.pt, a run directory or its checkpoints/")
    x.add_argument("--onnx", metavar="FILE", help="write the policy as one self-contained ONNX file")
    x.add_argument("--action-convention", choices=("rsl_rl", "gymnasium"), default="rsl_rl",
                   help="ONNX actions: rsl_rl float {-1, 0, +1}, or gymnasium int64 MultiDiscrete {0, 1, 2}")
    x.add_argument("--mjcf", metavar="DIR", help="write the compiled MuJoCo scene (scene.xml + height field)")
    x.add_argument("--urdf", metavar="FILE", help="write the robot as URDF")
    x.add_argument("--system", choices=SYSTEMS, default=None, help="robot of --mjcf / --urdf (default ss)")
    x.add_argument("--terrain", metavar="NPZ_OR_AMPLITUDE",
                   help="--mjcf terrain: a terrain .npz, or an amplitude in m for a sinusoid (default flat)")
    x.add_argument("--quiet", action="store_true", help="no progress on stderr")

    v = _command(sub, "play", "render a policy (or the open-loop gait) to a video", _play)
    v.add_argument("--checkpoint", help="omit to play the open-loop gait")
    v.add_argument("--system", choices=SYSTEMS, default="ss", help="robot of the open-loop gait")
    v.add_argument("--backend", choices=BACKENDS, default="mujoco")
    v.add_argument("--video", required=True, metavar="OUT.mp4")
    v.add_argument("--seconds", type=float, default=10.0)
    v.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")
    v.add_argument("--quiet", action="store_true", help="no progress on stderr")

    w = _command(sub, "view", "run a policy live in MuJoCo's interactive viewer (needs a display)", _view)
    w.add_argument("--checkpoint", required=True, help="a model_*.pt, a run directory or its checkpoints/")
    w.add_argument("--backend", choices=BACKENDS, default="mujoco",
                   help="engine stepping the physics (the viewer draws MuJoCo's model of the state)")
    w.add_argument("--seconds", type=float, default=None, help="stop after this long (default: until closed)")
    w.add_argument("--stochastic", action="store_true", help="sample actions instead of the most likely")

    c = _command(sub, "crosscheck", "the physics checks in every engine, side by side", _crosscheck)
    c.add_argument("--steps", type=_positive_int, default=1000, help="open-loop gait control steps")
    c.add_argument("--engines", nargs="+", choices=BACKENDS, default=list(BACKENDS),
                   help="engines to check (MuJoCo C always runs: it is the reference)")
    c.add_argument("--json", action="store_true", help="print one JSON object")

    ww = _command(sub, "warp-warmup", "compile the MuJoCo Warp kernels once (cached for later runs)", _warp_warmup)
    ww.add_argument("--device", default=None, help="Warp device: cpu, cuda:0 (default: Warp's preferred one)")
    ww.add_argument("--cache-dir", default=None, help="kernel cache (default $WARP_CACHE_PATH or ~/.cache/warp)")

    r = _command(sub, "reproduce", "run the paper's comparison end to end and write DIR/report.md", _reproduce)
    size = r.add_mutually_exclusive_group()
    size.add_argument("--quick", action="store_true", help="small sizes (about 15 minutes on 2 cores)")
    size.add_argument("--smoke", action="store_true", help="tiny sizes, for tests (about a minute)")
    size.add_argument("--preset", choices=("full", "quick", "smoke", "gpu"), default="full",
                      help="named sizes (default full; gpu: full size on the Warp backend, 4096 envs per run)")
    r.add_argument("--device", default=None,
                   help="Warp device of the warp runs (the gpu preset's default: cuda:0)")
    r.add_argument("--backends", nargs="+", choices=BACKENDS, default=None,
                   help="engines for the cross-engine part (default both)")
    r.add_argument("--jobs", type=_positive_int, default=None,
                   help="train part 1's runs this many at a time, one core each (default: one per core)")
    r.add_argument("--report-only", action="store_true",
                   help="write DIR/report.md from the parts finished so far; run nothing")
    r.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    r.add_argument("--out", required=True, metavar="DIR")

    a = _command(sub, "ablation", "train recipes x seeds, evaluate each on the held-out terrains, write "
                 "DIR/ablation.md, .json, .png", _ablation)
    a.add_argument("--variants", default="paper,curriculum,randomised,perceptive,robust",
                   help="comma-separated recipes (train/experiments/recipes.py)")
    a.add_argument("--seeds", default="0,1,2", help="comma-separated training seeds")
    a.add_argument("--steps", type=_positive_int, default=None,
                   help="env steps per run (default: each recipe's budget, the paper's 2 M unless it names one)")
    a.add_argument("--backends", default="mujoco,pybullet",
                   help="comma-separated engines: runs train in the first, every one evaluates")
    a.add_argument("--terrains", type=_positive_int, default=100, help="held-out terrains (one episode each)")
    a.add_argument("--num-envs", type=_positive_int, default=64)
    a.add_argument("--episode-length", type=_positive_int, default=1000, help="control steps per episode")
    a.add_argument("--jobs", type=_positive_int, default=None,
                   help="units at once, one core each (default: one per core; 1: in this process, no Ray)")
    a.add_argument("--address", help="a running Ray cluster (default: RAY_ADDRESS, else Ray started here)")
    a.add_argument("--out", required=True, metavar="DIR")

    w = sub.add_parser("sweep", help="evaluate checkpoints x engines x knob values on Ray: CSV, JSON, heat map",
                       description="Evaluate checkpoints x engines x knob values on Ray: CSV, JSON, heat map.")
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
    _show_defaults(p)
    return p


def _show_defaults(parser: argparse.ArgumentParser) -> None:
    """Every subcommand's --help lists each option's default, help text or not."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for child in action.choices.values():
                if child.formatter_class in (argparse.HelpFormatter, argparse.ArgumentDefaultsHelpFormatter):
                    child.formatter_class = _DefaultsFormatter
                _show_defaults(child)
        elif action.help is None and action.default is not argparse.SUPPRESS and action.option_strings:
            action.help = "(default: %(default)s)"


def main(argv=None) -> int:
    """Run the ``skatesim`` command; returns its exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parser.parse_args(argv)
    sp = getattr(args, "subparser", None)
    args.given = _given(sp, argv) if sp is not None else set()
    try:
        return int(args.func(args) or 0)
    except (ValueError, OSError, RunDirLocked, SimulationError) as e:  # OSError: one line with the path and errno
        parser.exit(2, f"skatesim {args.command}: error: {e}\n")


if __name__ == "__main__":
    sys.exit(main())
