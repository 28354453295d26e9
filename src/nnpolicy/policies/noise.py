"""Exploration noise, drawn for a whole episode at its start.

Drawing an episode's noise in one go from that episode's own generator makes it independent of
how many episodes run beside it, and costs one vectorised filter instead of a Python call a step.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter


def episode_noise(
    kind: str,
    rng: np.random.Generator,
    steps: int,
    size: int,
    sigma: float,
    theta: float = 0.15,
    dt: float = 0.01,
) -> np.ndarray:
    """Noise for ``steps`` steps of a ``size``-dimensional action, shape (steps, size).

    ``ou`` is the Ornstein-Uhlenbeck process of DDPG started at 0,
    x[t] = (1 - theta dt) x[t-1] + sigma sqrt(dt) e[t]; ``gaussian`` is sigma e[t];
    ``none`` is zeros. e[t] are standard normal draws.
    """
    if kind == "none" or sigma == 0.0:
        return np.zeros((steps, size))
    shocks = rng.standard_normal((steps, size))
    if kind == "gaussian":
        return sigma * shocks
    if kind == "ou":
        return lfilter([sigma * np.sqrt(dt)], [1.0, -(1.0 - theta * dt)], shocks, axis=0)
    raise ValueError(f"unknown noise kind {kind!r}")
