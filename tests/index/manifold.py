"""Keys near a low-dimensional set, as state histories are: what approximate search is built for."""

import numpy as np


def manifold_keys(count, dim=20, seed=0):
    rng = np.random.default_rng(seed)
    basis = rng.standard_normal((3, dim))
    return np.tanh(rng.standard_normal((count, 3))) @ basis + 0.01 * rng.standard_normal(
        (count, dim)
    )
