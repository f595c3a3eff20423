"""Analyses across systems: how ss and fs-cs track the same skate references (issue 49).

``references``: the reference sequences (gait, chirps, steps, a policy's rollout);
``tracking``: replay on a system in any engine, per-skate per-axis figures, two-system
comparison and its table; ``probes``: wheel loads and slip; ``figures``: the plot beside
the table. Core code: it never imports ``skatesim.train`` (a policy comes in as a callable).
"""
from skatesim.analysis.references import (References, chirp_references, gait_references, policy_references,
                                          quantised, step_references)
from skatesim.analysis.tracking import (AxisTracking, Comparison, SkateTracking, Trace, TrackedSystem,
                                        TrackingReport, compare, format_table, lag_seconds, replay,
                                        tracking_report)

__all__ = ["References", "gait_references", "chirp_references", "step_references", "policy_references",
           "quantised", "TrackedSystem", "Trace", "AxisTracking", "SkateTracking", "TrackingReport",
           "Comparison", "replay", "tracking_report", "compare", "format_table", "lag_seconds"]
