"""Experiments: the paper's reproduction (full, quick and smoke presets), the ablation, named recipes."""
