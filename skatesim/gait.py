"""The hand-designed open-loop skating gait, as skate-space offsets.

Each skate moves sideways, y_i = s_i A_y sin(w t + theta_i), and turns,
phi_i = s_i A_phi cos(w t + theta_i): the skate points outward while it moves
outward and inward while it moves inward, so a wheel that cannot slip sideways
rolls forward at about v = ydot / tan(phi) ~= A_y w / A_phi for every skate at
once. s_i = +1 for the left skates and -1 for the right ones (mirror symmetry);
the rear pair lags the front pair by ``rear_lag`` (pi/2, as in the paper's
Fig. 6). The amplitude ramps in over ``ramp_s`` so the first references start at
the nominal pose.

Defaults (tuned until it skates forward on flat ground in both systems): A_y
0.1 m and A_phi 0.2 rad at 0.6 Hz keep the skate yaw rate (0.75 rad/s) and the
limb joint rates under the 1 rad/s servo rating; the paper's ICRA 2018 gait
parameters are not public.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

# skate order fr, rr, rl, fl: right skates mirror the left ones
SIDE = np.array([-1.0, -1.0, 1.0, 1.0])
FRONT = np.array([True, False, False, True])


@dataclass(frozen=True)
class OpenLoopGait:
    """Parameters of the open-loop skating gait (amplitudes, frequency, rear lag, ramp)."""
    amplitude_y: float = 0.1  # m, lateral skate excursion
    amplitude_phi: float = 0.2  # rad, skate yaw excursion
    frequency_hz: float = 0.6
    rear_lag: float = math.pi / 2  # rad, phase of the rear pair behind the front pair
    ramp_s: float = 1.0  # s, amplitude ramp at the start

    def __post_init__(self):
        for f in ("amplitude_y", "amplitude_phi", "frequency_hz", "ramp_s"):
            v = getattr(self, f)
            if not (math.isfinite(v) and v >= 0):
                raise ValueError(f"OpenLoopGait: '{f}' = {v!r} must be a finite number >= 0")

    def offsets(self, t: float) -> np.ndarray:
        """Skate (dx, dy, dz, dphi) offsets from the nominal pose at time t, (4, 4)."""
        w = 2 * math.pi * self.frequency_hz
        theta = np.where(FRONT, 0.0, -self.rear_lag)
        ramp = 1.0 if self.ramp_s <= 0 else min(1.0, t / self.ramp_s)
        ramp = 0.5 - 0.5 * math.cos(math.pi * ramp)  # smooth start
        out = np.zeros((4, 4))
        out[:, 1] = SIDE * self.amplitude_y * ramp * np.sin(w * t + theta)
        out[:, 3] = SIDE * self.amplitude_phi * ramp * np.cos(w * t + theta)
        return out

    def predicted_speed(self) -> float:
        """The no-slip kinematic estimate A_y w / tan(A_phi)."""
        return self.amplitude_y * 2 * math.pi * self.frequency_hz / max(math.tan(self.amplitude_phi), 1e-9)
