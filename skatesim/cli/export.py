"""``skatesim export``: a policy to ONNX, or the robot and scene to MJCF / URDF."""
from __future__ import annotations

import argparse
from pathlib import Path

from skatesim.cli.common import CliError, command
from skatesim.description import Scene, Terrain
from skatesim.progress import Progress
from skatesim.systems import ROBOT_OF_SYSTEM, SYSTEMS


def register(sub) -> argparse.ArgumentParser:
    x = command(sub, "export", "export a policy to ONNX, or the robot and scene to MJCF / URDF", run)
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
    return x


def _check(args) -> list[str]:
    """The exports asked for; a flag that applies to none of them is an error."""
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
    return targets


def run(args) -> int:
    from skatesim.backends.mjcf_export import write_mjcf
    from skatesim.robots import load_robot
    from skatesim.train.deploy.onnx_export import describe_onnx, export_onnx
    from skatesim.urdf import write_urdf

    bar = Progress("export", len(_check(args)), "files", quiet=args.quiet)
    if args.onnx:
        path = export_onnx(args.checkpoint, args.onnx, action_convention=args.action_convention)
        bar.update()
        print(path)
        for line in describe_onnx(path):
            print("  " + line)
    robot = load_robot(ROBOT_OF_SYSTEM[args.system or "ss"]) if args.mjcf or args.urdf else None
    if args.mjcf:
        print(write_mjcf(export_scene(robot, args.terrain), args.mjcf))
        bar.update()
    if args.urdf:
        print(write_urdf(robot, args.urdf))
        bar.update()
    return 0


def export_scene(robot, terrain_arg: str | None) -> Scene:
    """The scene the envs compile (EnvConfig's dt and decimation) on the --terrain asked for."""
    from skatesim.envs.config import EnvConfig
    from skatesim.terrain import flat_terrain, load_terrain, sinusoid_heightfield

    if terrain_arg is None:
        terrain = Terrain()
    elif Path(terrain_arg).suffix == ".npz":
        if not Path(terrain_arg).is_file():
            raise CliError(f"--terrain: no such file '{terrain_arg}'")
        terrain = load_terrain(terrain_arg)
    else:
        try:
            amplitude = float(terrain_arg)
        except ValueError:
            raise CliError(f"--terrain: expected a terrain .npz or an amplitude in m, got {terrain_arg!r}") from None
        terrain = sinusoid_heightfield(amplitude, seed=0) if amplitude != 0 else flat_terrain()
    return Scene(robot, terrain=terrain, dt=EnvConfig.dt, decimation=EnvConfig.decimation)
