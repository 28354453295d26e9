"""Checks shared by every task on the action it is given."""

from __future__ import annotations

from typing import Any

import numpy as np
from gymnasium import spaces

from nnpolicy.errors import NNPolicyError


def checked_action(action: object, space: spaces.Space[Any]) -> np.ndarray:
    """Return ``action`` as a float array clipped to ``space``.

    Out-of-range actions are clipped (rllab's normalised tasks did the same); a wrong shape or a
    NaN is the caller's bug, so it is an error that says what was expected.
    """
    assert isinstance(space, spaces.Box)
    array = np.asarray(action, dtype=np.float64)
    if array.shape != space.shape:
        raise NNPolicyError(
            f"action has shape {array.shape}, expected {space.shape} "
            f"(one value in [-1, 1] per actuator)"
        )
    if not np.all(np.isfinite(array)):
        raise NNPolicyError(f"action contains NaN or infinity: {array.tolist()}")
    return np.clip(array, space.low, space.high)
