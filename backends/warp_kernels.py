"""Warp's start-up (its kernel cache) and the MuJoCo Warp backend's own kernels: the servo
reference slew, the contact-sensor max, the per-step clear and the terrain pose write."""
from __future__ import annotations

import logging
import os

log = logging.getLogger("skatesim.warp")


def default_cache_dir() -> str:
    """Where compiled Warp kernels are kept: ``$WARP_CACHE_PATH`` or ``~/.cache/warp``."""
    return os.environ.get("WARP_CACHE_PATH") or os.path.join(os.path.expanduser("~"), ".cache", "warp")


def init_warp(cache_dir: str | None = None):
    """Import and initialise Warp once, with its kernel cache in ``cache_dir``
    (default :func:`default_cache_dir`; Warp adds a version subfolder)."""
    import warp as wp
    from warp._src import context

    wp.config.quiet = True  # no start-up banner
    wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)  # no line per loaded kernel module
    if context.runtime is None:
        wp.config.kernel_cache_dir = cache_dir or default_cache_dir()
        wp.init()
    elif cache_dir and os.path.realpath(cache_dir) != os.path.realpath(os.path.dirname(wp.config.kernel_cache_dir or "")):
        log.warning("warp: already initialised with its kernel cache in %s; cache_dir=%s ignored",
                    wp.config.kernel_cache_dir, cache_dir)
    return wp


def kernels():
    """The backend's own Warp kernels (defined on first use, after :func:`init_warp`)."""
    global _K
    if _K is not None:
        return _K
    import warp as wp

    @wp.kernel
    def slew(ref0: wp.array2d(dtype=float), target: wp.array2d(dtype=float),
             vmax_dt: wp.array(dtype=float), k: float, ctrl: wp.array2d(dtype=float)):
        # the base class's slewed_references, for physics step k of the control step
        w, a = wp.tid()
        lim = vmax_dt[a] * k
        ctrl[w, a] = ref0[w, a] + wp.clamp(target[w, a] - ref0[w, a], -lim, lim)

    @wp.kernel
    def accumulate_max(src: wp.array2d(dtype=float), acc: wp.array2d(dtype=float)):
        w, i = wp.tid()
        acc[w, i] = wp.max(acc[w, i], src[w, i])

    @wp.kernel
    def clear_step(acc: wp.array2d(dtype=float), overflow: wp.array(dtype=int)):
        w, i = wp.tid()
        acc[w, i] = 0.0
        if i == 0:
            overflow[w] = 0

    @wp.kernel
    def set_geom_xpos(pos: wp.array(dtype=wp.vec3), geom: int, geom_xpos: wp.array2d(dtype=wp.vec3)):
        w = wp.tid()
        geom_xpos[w, geom] = pos[w]

    class K:
        pass

    K.slew, K.accumulate_max, K.clear_step, K.set_geom_xpos = slew, accumulate_max, clear_step, set_geom_xpos
    _K = K
    return K


_K = None
