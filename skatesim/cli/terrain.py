"""``terrain`` commands: generate a terrain set, mesh one, and show one terrain as a PNG.

    terrain generate --count N --seed S --amplitude LO:HI --period P
                     [--friction LO:HI] [--spacing D] [--mesh stl|obj] [--quiet] --out DIR
    terrain mesh INDEX [--format stl|obj] [--quiet]
    terrain show INDEX_OR_NPZ [--index K] [--out PNG]

A set holds heights and metadata only unless ``--mesh`` (or ``terrain mesh``
later) asks for meshes too.

The project CLI mounts these with :func:`add_terrain_commands` and dispatches
``args.func(args)``; :func:`main` runs them standalone. Bad arguments end with
exit status 2 and one line naming the problem, never a traceback.
"""
from __future__ import annotations

import argparse
import functools
import math
import sys
from pathlib import Path
from typing import Sequence

from skatesim import validation as v
from skatesim.systems import DEFAULT_GOAL
from skatesim.terrain.heightfield import DEFAULT_PERIOD

START = (0.0, 0.0)
_positive = v.arg_type(v.number, float, minimum=0, open_min=True)


def _range_arg(text: str) -> tuple[float, float]:
    """``LO:HI`` (or a single value V, meaning V:V) as a (low, high) pair."""
    parts = text.split(":")
    if len(parts) not in (1, 2):
        raise argparse.ArgumentTypeError(f"expected LO:HI, got {text!r}")
    try:
        values = [float(p) for p in parts]
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected LO:HI with numbers, got {text!r}") from None
    if not all(math.isfinite(v) for v in values):
        raise argparse.ArgumentTypeError(f"expected finite numbers, got {text!r}")
    lo, hi = values[0], values[-1]
    if lo > hi:
        raise argparse.ArgumentTypeError(f"range {text!r} is inverted (LO must be <= HI)")
    return lo, hi


def _generate(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from skatesim.progress import Progress
    from skatesim.terrain.sets import generate_terrain_set, read_index

    try:
        index_path = generate_terrain_set(args.out, args.count, args.seed, amplitude=args.amplitude,
                                          period=args.period, friction=args.friction,
                                          spacing=args.spacing, mesh_format=args.mesh, force=args.force,
                                          progress=Progress("terrain generate", args.count, "terrains",
                                                            quiet=args.quiet))
    except (ValueError, OSError) as e:
        parser.error(str(e))
    print(index_path)
    for e in read_index(index_path)["terrains"]:
        px, py = e["phase"]
        print(f"{e['file']}: amplitude {e['amplitude']:.4f} m, period {e['period']:.4f} m, "
              f"friction {e['friction']:.3f}, phase ({px:.3f}, {py:.3f}) rad, seed {e['seed']}, "
              f"grid {e['shape'][1]}x{e['shape'][0]}")
    return 0


def _mesh(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    from skatesim.progress import Progress
    from skatesim.terrain.sets import mesh_terrain_set

    if not Path(args.index).is_file():
        parser.error(f"argument INDEX: no such file {args.index!r}")
    try:
        written = mesh_terrain_set(args.index, args.format,
                                   progress=Progress("terrain mesh", 0, "terrains", quiet=args.quiet))
    except (ValueError, OSError) as e:
        parser.error(str(e))
    for path in written:
        print(path)
    return 0


def _resolve(source: Path, index: int, parser: argparse.ArgumentParser):
    """The terrain to show (one of a set: verified against its index) and its default PNG stem."""
    from skatesim.terrain.sets import load_set_entry, load_terrain, read_index

    try:
        if source.suffix == ".npz":
            return load_terrain(source), source.stem
        found = read_index(source)
        entries = found["terrains"]
        if not 0 <= index < len(entries):
            parser.error(f"argument --index: {index} is out of range for a set of {len(entries)} terrains")
        return load_set_entry(source, found, index), Path(entries[index]["file"]).stem
    except (ValueError, OSError) as e:
        parser.error(str(e))


def render_terrain_png(terrain, out: str | Path, title: str = "") -> Path:
    """Heat map of the heights (m) over x, y (m), start and goal marked."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from skatesim.terrain.sets import _atomic

    (x0, x1), (y0, y1) = terrain.x_range, terrain.y_range
    heights = np.zeros((2, 2)) if terrain.heights is None else terrain.heights
    # pixel centres on the grid points: pad the extent by half a cell
    hx, hy = (x1 - x0) / (heights.shape[1] - 1) / 2, (y1 - y0) / (heights.shape[0] - 1) / 2
    fig = Figure(figsize=(8, 6), dpi=100)
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    # rows run from -y to +y, so the first row belongs at the bottom
    im = ax.imshow(heights, origin="lower", extent=(x0 - hx, x1 + hx, y0 - hy, y1 + hy), cmap="terrain", aspect="equal")
    fig.colorbar(im, ax=ax, label="height (m)")
    ax.plot(*START, "o", color="tab:blue", markeredgecolor="k", markersize=9, label="start (0, 0)")
    ax.plot(*DEFAULT_GOAL, "*", color="tab:red", markeredgecolor="k", markersize=14,
            label=f"goal ({DEFAULT_GOAL[0]:g}, {DEFAULT_GOAL[1]:g})")
    ax.legend(loc="upper right")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_title(title or f"{terrain.kind}: A = {terrain.amplitude:.3f} m, P = {terrain.period:.3f} m, "
                          f"mu = {terrain.friction:.2f}")
    out = Path(out)
    out.parent.mkdir(parents=True, exist_ok=True)
    with _atomic(out) as f:
        fig.savefig(f, format="png")
    return out


def _show(args: argparse.Namespace, parser: argparse.ArgumentParser) -> int:
    source = Path(args.source)
    if not source.is_file():
        parser.error(f"argument INDEX_OR_NPZ: no such file {str(source)!r}")
    terrain, stem = _resolve(source, args.index, parser)
    out = Path(args.out) if args.out else source.parent / f"{stem}.png"
    try:
        title = f"{stem}: A = {terrain.amplitude:.3f} m, P = {terrain.period:.3f} m, mu = {terrain.friction:.2f}"
        print(render_terrain_png(terrain, out, title=title))
    except (ValueError, OSError) as e:
        parser.error(str(e))
    return 0


def add_terrain_commands(subparsers) -> argparse.ArgumentParser:
    """Add ``terrain generate``, ``terrain mesh`` and ``terrain show`` to an argparse subparsers
    object; each leaf sets ``func`` so the caller runs ``args.func(args)``."""
    t = subparsers.add_parser("terrain", help="generate and inspect sinusoid terrain sets",
                              description="Generate and inspect sinusoid terrain sets.")
    tsub = t.add_subparsers(dest="terrain_command", required=True, metavar="{generate,mesh,show}")

    g = tsub.add_parser("generate", help="write a seeded set of sinusoid terrains (heights and metadata)",
                        description="Write a seeded set of sinusoid terrains: heights and metadata "
                                    "(.npz) and index.json; meshes only with --mesh.",
                        formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    g.add_argument("--count", type=v.positive_int_arg(), required=True, help="number of terrains")
    g.add_argument("--seed", type=v.arg_type(v.integer, int, minimum=0), default=0, help="seed of the whole set")
    g.add_argument("--amplitude", type=_range_arg, default=(0.0, 0.2), metavar="LO:HI",
                   help="amplitude range (m), drawn uniformly per terrain")
    g.add_argument("--period", type=_positive, default=DEFAULT_PERIOD, help="period (m) in x and y")
    g.add_argument("--friction", type=_range_arg, default=(0.5, 1.0), metavar="LO:HI",
                   help="friction coefficient range, drawn uniformly per terrain")
    g.add_argument("--spacing", type=_positive, default=0.1, help="grid spacing (m)")
    g.add_argument("--mesh", choices=("stl", "obj"), default=None,
                   help="also write each terrain's mesh in this format (none by default)")
    g.add_argument("--quiet", action="store_true", help="no progress on stderr")
    g.add_argument("--out", required=True, metavar="DIR", help="output folder")
    g.add_argument("--force", action="store_true",
                   help="replace a set already in DIR, and write a set larger than 1 GiB")
    g.set_defaults(func=functools.partial(_generate, parser=g))

    m = tsub.add_parser("mesh", help="write meshes for an existing terrain set",
                        description="Write a mesh (trimesh) beside every terrain of a set and name it in "
                                    "the index.", formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    m.add_argument("index", metavar="INDEX", help="the set's index.json")
    m.add_argument("--format", choices=("stl", "obj"), default="stl", help="mesh file format")
    m.add_argument("--quiet", action="store_true", help="no progress on stderr")
    m.set_defaults(func=functools.partial(_mesh, parser=m))

    s = tsub.add_parser("show", help="write a PNG heat map of one terrain",
                        description="Write a PNG heat map of one terrain, start and goal marked.")
    s.add_argument("source", metavar="INDEX_OR_NPZ", help="a set's index.json or one terrain .npz")
    s.add_argument("--index", type=v.arg_type(v.integer, int, minimum=0), default=0,
                   help="which terrain of an index (default 0)")
    s.add_argument("--out", metavar="PNG", help="output image (default: next to the source)")
    s.set_defaults(func=functools.partial(_show, parser=s))
    return t


def main(argv: Sequence[str] | None = None) -> int:
    """Standalone entry point: ``python -m skatesim.cli.terrain [terrain] generate|show ...``
    (the leading ``terrain`` is optional here). Returns the exit status."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if argv and argv[0] in ("generate", "mesh", "show"):
        argv.insert(0, "terrain")
    parser = argparse.ArgumentParser(prog="skatesim-terrain", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", required=True)
    add_terrain_commands(sub)
    args = parser.parse_args(argv)
    return int(args.func(args) or 0)


def register(sub) -> argparse.ArgumentParser:
    """``skatesim terrain generate | mesh | show`` (each leaf sets its own ``func``)."""
    return add_terrain_commands(sub)


if __name__ == "__main__":
    sys.exit(main())
