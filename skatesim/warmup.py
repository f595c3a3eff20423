"""The scenes whose MuJoCo Warp kernels the envs, the crosscheck and the tests compile, and
compiling them once (``skatesim warp-warmup``): each robot on flat ground and on the
sinusoid, and the single-body probes. Here, not in the backend: a backend imports only the
description, never the robots or the terrain."""
from __future__ import annotations

from skatesim.backends.warp_batch import compile_kernels
from skatesim.description import Scene, Terrain
from skatesim.robots import load_robot
from skatesim.robots.probes import free_ball, free_wheel
from skatesim.terrain import sinusoid_heightfield


def warmup_scenes() -> list[tuple[str, Scene]]:
    """(label, Scene) of every scene the kernels are compiled for."""
    rough = sinusoid_heightfield(0.1, seed=3)
    out = []
    for name in ("simple", "robosimian"):
        out += [(f"{name}/flat", Scene(load_robot(name), terrain=Terrain())),
                (f"{name}/sinusoid", Scene(load_robot(name), terrain=rough))]
    return out + [("free_ball/flat", Scene(free_ball())), ("free_ball/sinusoid", Scene(free_ball(), terrain=rough)),
                  ("free_wheel/flat", Scene(free_wheel()))]


def warmup(device: str | None = None, cache_dir: str | None = None, progress=None) -> list[dict]:
    """Compile (or load from the kernel cache) every kernel of :func:`warmup_scenes`, one
    captured control step each. Returns seconds per scene; ``progress(line)`` is told of each."""
    return compile_kernels(warmup_scenes(), device=device, cache_dir=cache_dir, progress=progress)
