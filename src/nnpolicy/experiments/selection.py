"""The recommended presets' selection: every candidate preset beside the paper's, on each task.

The protocol (``docs/results/recommended/protocol.md``), written before any of these runs, fixes
the candidates (``nnpolicy.policies.presets.CANDIDATES``), the tasks and their iterations
(``ROWS``), the seeds and the criterion. ``nnpolicy reproduce --only selection`` runs them;
the paper's variants whose settings equal a committed run's are that run
(``BASELINES``, copied in by ``scripts/selection_baselines.py``), not run again.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from nnpolicy.policies.presets import CANDIDATES, PAPER, PRESETS

STICKY = (0.0, 0.05, 0.25, 0.5)
"""Table 1's sticky-action chances (0 for reference), asked of Sparse Reacher's final
policies: the protocol's sticky row is those runs, evaluated so."""


@dataclass(frozen=True)
class Row:
    """One of the protocol's training tasks: a registered task, under a protocol of its own."""

    task: str
    iterations: dict[str, int]
    """Per policy kind (nn1, nn2): the iterations every setting of it runs."""
    protocol: dict[str, Any] = field(default_factory=dict)
    """Options every setting on the row shares, the paper's included (an action repeat)."""
    nn2_protocol: dict[str, Any] = field(default_factory=dict)
    """Options NN-2's settings share here (Half-Cheetah's graph index, as Fig. 2)."""
    sticky: tuple[float, ...] = ()
    suffix: str = ""
    """Tells a row apart from another row of the same task (``repeat4``)."""

    @property
    def name(self) -> str:
        """The row's folder under ``runs/selection/``."""
        return f"{self.task}-{self.suffix}" if self.suffix else self.task


ROWS: tuple[Row, ...] = (
    Row("SparseReacher", {"nn1": 100, "nn2": 60}, sticky=STICKY),
    Row("SparseHalfCheetah", {"nn1": 40, "nn2": 25}, nn2_protocol={"index": "hnsw"}),
    Row("SparseCartpoleSwingup", {"nn1": 40, "nn2": 40}, {"action_repeat": 4}, suffix="repeat4"),
    Row("SparseCartpoleSwingup", {"nn1": 30, "nn2": 30}),
    Row("SparseDoublePendulum", {"nn1": 15, "nn2": 15}),
    Row("SparseMountainCar", {"nn1": 30, "nn2": 30}),
)
"""The protocol's tasks, in its table's order; the sticky row is Sparse Reacher's runs."""


@dataclass(frozen=True)
class Setting:
    """One preset of one policy on one row, run on every selection seed."""

    row: Row
    policy: str
    preset: str
    experiment: str = "selection"
    """The experiment it belongs to (the selection, or the confirmation), its runs' prefix."""

    @property
    def variant(self) -> str:
        """The setting's folder under its row: the preset's name (``nn1-paper`` for the
        paper's, which both policies share).
        """
        return f"{self.policy}-{PAPER}" if self.preset == PAPER else self.preset

    @property
    def iterations(self) -> int:
        """The row's iterations for this policy."""
        return self.row.iterations[self.policy]

    @property
    def overrides(self) -> dict[str, Any]:
        """``NNConfig`` options by flag name: the preset's, then the row's protocol."""
        protocol = {**self.row.protocol, **(self.row.nn2_protocol if self.policy == "nn2" else {})}
        return {**PRESETS[self.preset].options_for(self.policy), **protocol}

    def run_name(self, seed: int) -> str:
        """The run's folder under ``runs/``."""
        return f"{self.experiment}/{self.row.name}/{self.variant}/seed{seed}"


SETTINGS: tuple[Setting, ...] = tuple(
    Setting(row, policy, preset)
    for row in ROWS
    for policy in ("nn1", "nn2")
    for preset in (PAPER, *(c.name for c in CANDIDATES if c.policy == policy))
)
"""Every setting of the selection: per row, NN-1's paper variant and candidates, then NN-2's."""

SEEDS = range(5)
"""The selection's seeds; the confirmation's, 5 to 9, are never used to choose."""

BASELINES: dict[tuple[str, str], str] = {
    ("SparseReacher", "nn1"): "paper/runs/fig2/SparseReacher/nn1",
    ("SparseReacher", "nn2"): "paper/runs/fig2/SparseReacher/nn2",
    ("SparseHalfCheetah", "nn1"): "paper/runs/fig2/SparseHalfCheetah/nn1",
    ("SparseHalfCheetah", "nn2"): "paper/runs/fig2/SparseHalfCheetah/nn2",
    ("SparseCartpoleSwingup-repeat4", "nn1"): (
        "beyond/runs/beyond/retrieval-under-drift-and-sticky-actions-nn-1/SparseCartpoleSwingup/paper"
    ),
    ("SparseCartpoleSwingup-repeat4", "nn2"): "paper/runs/fig2/SparseCartpoleSwingup/nn2-repeat4",
    (
        "SparseCartpoleSwingup",
        "nn2",
    ): "beyond/runs/beyond/first-success/SparseCartpoleSwingup/paper",
    ("SparseDoublePendulum", "nn1"): "paper/runs/fig2/SparseDoublePendulum/nn1",
    ("SparseDoublePendulum", "nn2"): "paper/runs/fig2/SparseDoublePendulum/nn2",
    ("SparseMountainCar", "nn2"): "beyond/runs/beyond/first-success/SparseMountainCar/paper",
}
"""Per (row, policy), the committed runs (under ``docs/results/``, one folder per seed) with the
same settings, seeds and iterations as the selection's paper variant there. NN-1's paper
variant on Cart Pole without repeat and on Mountain Car has none (Fig. 2 ran them 20 and 15
iterations), so the selection runs it."""
