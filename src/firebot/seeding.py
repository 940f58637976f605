"""One path for randomness: ``set_seed`` seeds Python, numpy and torch (when present)."""

from __future__ import annotations

import random

import numpy as np


def set_seed(seed: int) -> np.random.Generator:
    """Seed every global RNG the project uses and return a fresh numpy Generator."""
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    random.seed(int(seed))
    np.random.seed(int(seed) % 2**32)
    try:
        import torch
    except ImportError:
        pass
    else:
        torch.manual_seed(int(seed))
    return np.random.default_rng(int(seed))
