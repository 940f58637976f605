"""One path for randomness: ``set_seed`` seeds Python, numpy and torch (when present)."""

from __future__ import annotations

import random

import numpy as np


def check_seed(seed) -> int:
    """``seed`` as an int; a ValueError naming it unless it is a non-negative integer."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative integer, got {seed!r}")
    return int(seed)


def set_seed(seed: int) -> np.random.Generator:
    """Seed every global RNG the project uses and return a fresh numpy Generator."""
    check_seed(seed)
    random.seed(int(seed))
    np.random.seed(int(seed) % 2**32)
    try:
        import torch
    except ImportError:
        pass
    else:
        torch.manual_seed(int(seed))
    return np.random.default_rng(int(seed))
