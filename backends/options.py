"""Each engine's own options, one typed dataclass per engine.

A config holds the settings a user chooses (threads, worker processes, a device, Warp's
limits); :meth:`EngineOptions.from_settings` takes from them the fields its engine
declares and ignores the rest, so the env core builds any engine's options the same way.
"""
from __future__ import annotations

from dataclasses import dataclass, fields
from typing import ClassVar


@dataclass(frozen=True)
class EngineOptions:
    """What every engine's options have: ``workers`` > 1 spreads the envs over that many
    processes (:class:`~skatesim.backends.parallel.WorkerBatch`) where the engine allows it."""
    workers: ClassVar[int] = 1

    @classmethod
    def from_settings(cls, **settings) -> "EngineOptions":
        """The options named in ``settings`` that this engine has (the others are another
        engine's, so ignored); None values leave a field at its default."""
        own = {f.name for f in fields(cls)}
        return cls(**{k: v for k, v in settings.items() if k in own and v is not None})

    def engine_kwargs(self) -> dict:
        """The keyword arguments of the engine's Backend class (everything but ``workers``)."""
        return {f.name: getattr(self, f.name) for f in fields(self) if f.name != "workers"}


@dataclass(frozen=True)
class MujocoOptions(EngineOptions):
    """MuJoCo C: ``num_threads`` rollout threads (None: one per core, at most one per env)."""
    num_threads: int | None = None
    workers: int = 1


@dataclass(frozen=True)
class PyBulletOptions(EngineOptions):
    """PyBullet: one DIRECT client per env, stepped in ``workers`` processes."""
    workers: int = 1


@dataclass(frozen=True)
class WarpOptions(EngineOptions):
    """MuJoCo Warp: the device (None: Warp's preferred one), contacts per world pooled over
    the worlds (``nconmax``), constraint rows per world (``njmax``), height-field copies for
    per-world amplitudes (``amplitude_slots``; None: min(num_envs, 64)). One device: no workers."""
    device: str | None = None
    nconmax: int = 64
    njmax: int = 256
    amplitude_slots: int | None = None


@dataclass(frozen=True)
class WarpLimits:
    """MJWarp's sizes a run chooses (the ``warp`` section of an env config: ``EnvConfig.warp``,
    ``warp: {nconmax: 64, njmax: 256}`` in config.yaml); they become :class:`WarpOptions`' fields
    of the same names. The other engines ignore them, so a config sets them whatever its backend."""
    nconmax: int = 64  # contacts per world, pooled over the worlds
    njmax: int = 256  # constraint rows per world (an env over it is reset as diverged)
