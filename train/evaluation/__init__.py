"""Evaluating policies: episodes on any engine, checkpoint curves, sweeps of knobs, the amplitude sweep."""
