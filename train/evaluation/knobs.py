"""The dynamics-mismatch knobs a sweep sets per environment (friction, terrain amplitude,
total mass, servo gains) and the metrics each sweep row carries."""
from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class Knob:
    """A mismatch setting: its EnvConfig overrides for one value, with and without a terrain set."""

    name: str
    label: str  # axis label, with unit

    def overrides(self, value: float, on_terrain_set: bool) -> dict:
        """The EnvConfig fields this knob sets to ``value``."""
        if self.name == "friction":
            return {"friction_range": (value, value)}
        if self.name == "amplitude":
            # on a terrain set each terrain is scaled to the amplitude; alone, the policy's
            # own sinusoid is made at it (amplitude 0 as a flat-looking 1 um sinusoid)
            return ({"terrain_amplitude_range": (value, value)} if on_terrain_set else
                    {"terrain_amplitude": max(value, 1e-6), "terrain_amplitude_range": None})
        return {f"{self.name}_scale": value}


KNOBS = {k.name: k for k in (Knob("friction", "friction mu"), Knob("amplitude", "terrain amplitude (m)"),
                             Knob("mass", "total mass scale"), Knob("gain", "servo gain scale"))}


def check_knobs(knobs: dict[str, list[float]]) -> None:
    """A clear error for an unknown knob, a value it cannot take, or a value given twice
    (refused, not merged: a repeated value is a typo more often than a wish for twice the cells)."""
    for name, values in knobs.items():
        if name not in KNOBS:
            raise ValueError(f"unknown knob '{name}'; choose from {tuple(KNOBS)}")
        for v in values:
            if not (isinstance(v, (int, float)) and math.isfinite(v) and (v >= 0 if name == "amplitude" else v > 0)):
                raise ValueError(f"{name} values must be {'>= 0' if name == 'amplitude' else 'positive'} and finite, "
                                 f"got {v!r}")
        repeated = sorted({float(v) for v in values if sum(float(w) == float(v) for w in values) > 1})
        if repeated:
            raise ValueError(f"{name} values {list(values)} repeat {', '.join(f'{v:g}' for v in repeated)}: "
                             "give each value once")


METRICS = ("episodes", "mean_return", "mean_forward_speed_mps", "success_rate", "successes", "fell_rate", "diverged",
           "divergence_reasons")
