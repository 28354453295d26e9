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
    start: np.ndarray | None = None,
) -> np.ndarray:
    """Noise for ``steps`` steps of a ``size``-dimensional action, shape (steps, size).

    ``ou`` is the Ornstein-Uhlenbeck process of DDPG, x[t] = (1 - theta dt) x[t-1] +
    sigma sqrt(dt) e[t], continued from x[-1] = ``start`` (size,), or started at 0 when None;
    ``gaussian`` is sigma e[t]; ``none`` is zeros. e[t] are standard normal draws, so drawing
    an episode's noise in one call or step by step (passing each last value as ``start``)
    gives the same numbers.
    """
    if kind == "none" or sigma == 0.0:
        return np.zeros((steps, size))
    shocks = rng.standard_normal((steps, size))
    if kind == "gaussian":
        return sigma * shocks
    if kind == "ou":
        keep = 1.0 - theta * dt
        b, a = [sigma * np.sqrt(dt)], [1.0, -keep]
        if start is None:
            return lfilter(b, a, shocks, axis=0)
        noise, _ = lfilter(b, a, shocks, axis=0, zi=keep * np.asarray(start)[None, :])
        return noise
    raise ValueError(f"unknown noise kind {kind!r}")
