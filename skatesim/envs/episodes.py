"""Each new episode's randomisation and the terrain heights the env core reads itself.

A mixin of :class:`~skatesim.envs.batch.SkateBatchEnv` (it uses the core's ``cfg``,
``terrain``, ``robot``, ``sim``, ``state``, ``nominal_skates``, ``env_steps``): the draws of
friction, terrain shift and amplitude, joint noise and dynamics scales, in the order every
checkpoint's random stream depends on; the spawn height; the perceptive height scan.
"""
from __future__ import annotations

import numpy as np

from skatesim.description import Terrain
from skatesim.envs.config import EnvConfig
from skatesim.rotations import rotate
from skatesim.terrain import interpolate_height, sinusoid_heightfield


def build_terrain(cfg: EnvConfig) -> Terrain:
    """The terrain a config compiles to: flat, or the sinusoid at the highest amplitude it asks for."""
    amp_hi = cfg.terrain_amplitude_range[1] if cfg.terrain_amplitude_range else cfg.terrain_amplitude
    if amp_hi <= 0:
        return Terrain(friction=cfg.friction_range[0])
    # compiled at the configured amplitude (or 1 m if it is 0 and a range is set); per-episode
    # amplitudes are scale factors on it
    amp = cfg.terrain_amplitude if cfg.terrain_amplitude > 0 else 1.0
    return sinusoid_heightfield(amp, period=cfg.terrain_period, seed=cfg.terrain_seed,
                                friction=cfg.friction_range[0])


class EpisodeDraws:
    """Randomisation of new episodes and terrain heights for :class:`SkateBatchEnv`."""

    def _spawn_height(self, shift: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """Base height that puts the highest wheel just on the (shifted, scaled) terrain."""
        if self.terrain.is_flat:
            return np.full(len(shift), self.robot.standing_height)
        xy = self.nominal_skates[None, :, :2]  # (1, 4, 2) at the origin, heading +x
        return self._terrain_heights(xy, shift, scale).max(axis=1) + self.robot.standing_height + 0.01

    def _terrain_heights(self, xy: np.ndarray, shift: np.ndarray, scale: np.ndarray) -> np.ndarray:
        """World heights (N, P) at points ``xy`` (N or 1, P, 2) of each env's terrain, shifted by
        ``shift`` (N, 2) and scaled by ``scale`` (N,): 0 off the height field."""
        h = interpolate_height(self.terrain, xy[..., 0] - shift[:, None, 0], xy[..., 1] - shift[:, None, 1])
        return np.nan_to_num(h) * scale[:, None]

    def _draw_episodes(self, rng: np.random.Generator, k: int):
        """Friction, terrain shift, amplitude scale, joint and velocity noise of k
        new episodes, drawn from ``rng`` in this order."""
        cfg = self.cfg
        friction = rng.uniform(*cfg.friction_range, size=k)
        if self.terrain.is_flat:
            shift, scale = np.zeros((k, 2)), np.ones(k)
        else:
            shift = rng.uniform(*cfg.shift_range, size=(k, 2))
            if cfg.terrain_amplitude_range is not None:
                base = cfg.terrain_amplitude if cfg.terrain_amplitude > 0 else 1.0
                scale = rng.uniform(*self.amplitude_range(), size=k) / base
            else:
                scale = np.ones(k)
        n_act = len(self.sim.actuated_index)
        q_noise = rng.uniform(-cfg.init_joint_noise, cfg.init_joint_noise, size=(k, n_act))
        qd_noise = rng.uniform(-cfg.init_velocity_noise, cfg.init_velocity_noise, size=(k, n_act))
        return friction, shift, scale, q_noise, qd_noise

    def amplitude_range(self) -> tuple[float, float]:
        """The range new episodes draw their terrain amplitude from (m): ``terrain_amplitude_range``,
        opened linearly over ``amplitude_curriculum_steps`` env steps when that is set."""
        lo, hi = self.cfg.terrain_amplitude_range
        steps = self.cfg.amplitude_curriculum_steps
        return (lo, hi) if not steps else (lo, lo + (hi - lo) * min(1.0, self.env_steps / steps))

    def _draw_dynamics(self, rng: np.random.Generator, k: int) -> tuple[np.ndarray, np.ndarray] | None:
        """Mass and gain scales of k new episodes (``mass_scale_range``, ``gain_scale_range``), drawn
        after the other randomisation so that a config without them draws exactly as before; None
        when neither is set."""
        cfg = self.cfg
        if cfg.mass_scale_range is None and cfg.gain_scale_range is None:
            return None
        mass = rng.uniform(*cfg.mass_scale_range, size=k) if cfg.mass_scale_range else np.ones(k)
        gain = rng.uniform(*cfg.gain_scale_range, size=k) if cfg.gain_scale_range else np.ones(k)
        return mass * cfg.mass_scale, gain * cfg.gain_scale

    def scan_points(self, skates: np.ndarray) -> np.ndarray:
        """(N, 4, 5, 2) world (x, y) of the perceptive observation's points: under each skate
        (``skates``, body-frame states) and +-``height_scan_radius`` from it in world x and y."""
        s, n = self.state, self.num_envs
        quat = np.repeat(s.base_quat, 4, axis=0)
        world = s.base_pos[:, None, :] + rotate(quat, skates[..., :3].reshape(-1, 3)).reshape(n, 4, 3)
        r = self.cfg.height_scan_radius
        ring = np.array([[0.0, 0.0], [r, 0.0], [-r, 0.0], [0.0, r], [0.0, -r]])
        return world[:, :, None, :2] + ring[None, None]

    def height_scan(self, skates: np.ndarray) -> np.ndarray:
        """(N, 20) terrain heights (world z, m) at :meth:`scan_points`, from each env's shifted and
        scaled height field (0 off the field and on flat ground): the 'perceptive' observation."""
        pts = self.scan_points(skates).reshape(self.num_envs, -1, 2)
        if self.terrain.is_flat:
            return np.zeros(pts.shape[:2])
        return self._terrain_heights(pts, self.sim.shift, self.sim.amplitude_scale)
