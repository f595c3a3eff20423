"""Random-stream state as plain data, for checkpoints that resume exactly."""
from __future__ import annotations

import random

import numpy as np
import torch

from skatesim.validation import plain


def seed_everything(seed: int) -> None:
    """Seed Python's, numpy's global and torch's random streams."""
    random.seed(seed)
    np.random.seed(seed % 2**32)
    torch.manual_seed(seed)


def to_plain_state(x):
    """numpy arrays as tensors and numpy scalars as numbers, recursively: what
    ``torch.load(weights_only=True)`` accepts."""
    if isinstance(x, np.ndarray):
        return torch.from_numpy(x.copy())
    if isinstance(x, dict):
        return {k: to_plain_state(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(to_plain_state(v) for v in x)
    return plain(x)


def from_plain_state(x):
    """The inverse of :func:`to_plain_state` (tensors back to numpy arrays)."""
    if isinstance(x, torch.Tensor):
        return x.numpy()
    if isinstance(x, dict):
        return {k: from_plain_state(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return type(x)(from_plain_state(v) for v in x)
    return x


def rng_streams_state() -> dict:
    """Python's, numpy's global and torch's random streams, as plain data."""
    kind, keys, pos, has_gauss, gauss = np.random.get_state()
    return {"python": random.getstate(), "numpy": [kind, keys.tolist(), pos, has_gauss, gauss],
            "torch": torch.get_rng_state()}


def restore_rng_streams(state: dict) -> None:
    """Put back what :func:`rng_streams_state` saved."""
    py = state["python"]
    random.setstate((py[0], tuple(py[1]), py[2]))
    kind, keys, pos, has_gauss, gauss = state["numpy"]
    np.random.set_state((kind, np.array(keys, dtype=np.uint32), pos, has_gauss, gauss))
    torch.set_rng_state(state["torch"])
