"""Exploration noise, drawn for a whole episode at its start.

Drawing an episode's noise in one go from that episode's own generator makes it independent of
how many episodes run beside it, and costs one vectorised filter instead of a Python call a step.
"""

from __future__ import annotations

import numpy as np
from scipy.signal import lfilter

STEPWISE_KINDS = ("ou", "gaussian", "none")
"""The noise kinds that can be drawn one step at a time, continued from their last value."""


def episode_noise(
    kind: str,
    rng: np.random.Generator,
    steps: int,
    size: int,
    sigma: float,
    theta: float = 0.15,
    dt: float = 0.01,
    start: np.ndarray | None = None,
    beta: float = 1.0,
) -> np.ndarray:
    """Noise for ``steps`` steps of a ``size``-dimensional action, shape (steps, size).

    ``ou`` is the Ornstein-Uhlenbeck process of DDPG, x[t] = (1 - theta dt) x[t-1] +
    sigma sqrt(dt) e[t], continued from x[-1] = ``start`` (size,), or started at 0 when None;
    ``gaussian`` is sigma e[t]; ``none`` is zeros. e[t] are standard normal draws, so drawing
    an episode's noise in one call or step by step (passing each last value as ``start``)
    gives the same numbers.

    ``coloured`` is Gaussian noise whose power spectrum falls as 1/f^``beta`` (beta 1: pink,
    0: white, 2: brown), each action dimension its own sequence over the ``steps`` steps (see
    ``coloured_noise``), times ``sigma``: every step's standard deviation is ``sigma`` (over
    episodes). The whole sequence is one draw: it cannot be continued from a last value
    (``start`` must be None), and a sequence of one step is white.
    """
    if kind == "none" or sigma == 0.0:
        return np.zeros((steps, size))
    if kind == "coloured":
        if start is not None:
            raise ValueError("coloured noise is drawn for a whole episode, not continued")
        if steps < 2:  # one sample has no spectrum; the library divides by zero there
            return sigma * rng.standard_normal((steps, size))
        return sigma * coloured_noise(rng, beta, steps, size)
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


def coloured_noise(rng: np.random.Generator, beta: float, steps: int, size: int) -> np.ndarray:
    """Unit-variance Gaussian noise with power spectrum 1/f^beta, shape (steps >= 2, size).

    Timmer and Koenig's method (1995), as the ``colorednoise`` package draws it: each
    frequency k/steps of the real FFT gets a Gaussian coefficient of standard deviation
    f^(-beta/2) in its real and imaginary parts (real only at 0 and, for even ``steps``, at the
    Nyquist frequency, scaled by sqrt 2 there), the zero frequency taking the scale of the
    lowest non-zero one 1/steps; one inverse FFT gives the sequence. It is then divided by its
    exact standard deviation, the same at every step: (2 s_0^2 + 4 sum s_k^2 + 2 s_nyq^2) /
    steps^2 summed over the coefficients' scales s. (``colorednoise`` 2.2 divides by a value
    that leaves out the zero frequency and half the Nyquist one, so its sequences of an
    episode's length come out about 5% (pink, 200 steps) to 14% (brown) above unit standard
    deviation.) The real parts are drawn before the imaginary ones, (frequencies, size) each.
    """
    frequencies = np.fft.rfftfreq(steps)
    frequencies[0] = frequencies[1]
    scale = frequencies ** (-beta / 2.0)
    real = rng.standard_normal((len(scale), size)) * scale[:, None]
    imaginary = rng.standard_normal((len(scale), size)) * scale[:, None]
    weight = np.full(len(scale), 4.0)  # each coefficient's share of the variance, times steps^2
    real[0] *= np.sqrt(2.0)
    imaginary[0] = 0.0
    weight[0] = 2.0
    if steps % 2 == 0:
        real[-1] *= np.sqrt(2.0)
        imaginary[-1] = 0.0
        weight[-1] = 2.0
    sequence = np.fft.irfft(real + 1j * imaginary, n=steps, axis=0)
    return sequence / (np.sqrt(np.sum(weight * scale**2)) / steps)
