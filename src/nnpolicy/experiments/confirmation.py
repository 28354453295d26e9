"""The recommended presets' confirmation: each policy's recommended preset beside the paper's,
on seeds the selection never saw.

The protocol (``docs/results/recommended/protocol.md``) fixes it: the selection's tasks and
iterations (``selection.ROWS``), seeds 5 to 9, and per policy the preset the selection chose
(``nnpolicy.policies.presets.RECOMMENDED``) and the paper's variant. Where a policy's
recommended preset is the paper's (NN-1), the two are one setting, run once. A policy whose
preset is not chosen yet has no runs here. ``TARGETS`` are the final success levels the
recommended presets were asked to reach.
"""

from __future__ import annotations

from nnpolicy.experiments.selection import ROWS, Setting
from nnpolicy.policies.presets import PAPER, RECOMMENDED

SEEDS = range(5, 10)
"""The confirmation's seeds: none of the selection's."""


def settings() -> tuple[Setting, ...]:
    """Per row, for each policy with a chosen preset: the paper's variant, then the chosen
    preset (none when it is the paper's).
    """
    return tuple(
        Setting(row, policy, preset, "confirmation")
        for row in ROWS
        for policy in ("nn1", "nn2")
        if policy in RECOMMENDED
        for preset in dict.fromkeys((PAPER, RECOMMENDED[policy]))
    )


TARGETS: dict[tuple[str, str], float] = {
    ("SparseReacher", "nn1"): 0.95,
    ("SparseReacher", "nn2"): 0.95,
    ("SparseReacher, 50% sticky", "nn1"): 0.80,
    ("SparseReacher, 50% sticky", "nn2"): 0.80,
    ("SparseHalfCheetah", "nn1"): 0.90,
    ("SparseHalfCheetah", "nn2"): 0.80,
    ("SparseCartpoleSwingup-repeat4", "nn2"): 0.97,
    ("SparseCartpoleSwingup", "nn2"): 0.90,
    ("SparseDoublePendulum", "nn1"): 0.99,
    ("SparseDoublePendulum", "nn2"): 0.99,
    ("SparseMountainCar", "nn1"): 0.90,
    ("SparseMountainCar", "nn2"): 0.90,
}
"""Per (task, policy), the final success the recommended preset was set to reach on the
confirmation's seeds (tasks as the selection's report labels them); every task besides: its
paired difference from the paper's variant above -0.03 at the lower end of its interval."""
