"""The named hooks of the collect loop (``protocol.run_episodes``), and who fills them.

The paper's loop asks four questions of every batch of episodes; each extension answers one
of them, in a module of its own, and ``hooks_for`` picks the answers a policy's config asks for:

- how the episodes explore (``Explore``: the paper's plans, ``exploring.paper_plans``, then
  each exploration extension in turn: ``empty_buffer``, ``archive``);
- what is recorded of the finished batch (``Record``: ``archive.offer_to_archive``, NN-1's
  replay counts, ``NNPolicy.record_replays``);
- which finished episodes are admitted to the buffer (``admission.Admission``);
- how a policy retrieves: its own ``begin`` and ``act`` (``NNPolicy``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from nnpolicy.policies import admission, archive, empty_buffer
from nnpolicy.policies.exploring import BatchPlan

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy
    from nnpolicy.rollout.episodes import Episode

Explore = Callable[["NNPolicy", BatchPlan, int, int], BatchPlan]
"""Changes the plans of an exploring batch: (policy, batch, phase, iteration) -> batch."""
Record = Callable[["NNPolicy", BatchPlan, list["Episode"]], None]
"""Learns from an exploring batch that just ended, before its successes are stored."""


@dataclass(frozen=True)
class Hooks:
    """What a policy does at each hook of the collect loop, beyond the paper's plans."""

    explore: tuple[Explore, ...] = ()
    record: tuple[Record, ...] = ()
    admit: admission.Admission = field(default_factory=admission.Admission)


def hooks_for(policy: NNPolicy) -> Hooks:
    """The hooks that ``policy``'s config asks for (none but the paper's when it is the paper's)."""
    c = policy.config
    explore: list[Explore] = []
    record: list[Record] = []
    if c.exploring.empty_buffer is not None:
        explore.append(empty_buffer.explore_with_noise_alone)
    if c.exploring.archive is not None:
        explore.append(archive.return_then_explore)
        record.append(archive.offer_to_archive)
    record.append(_record_replays)
    return Hooks(tuple(explore), tuple(record), admission.admission_for(c))


def _record_replays(policy: NNPolicy, batch: BatchPlan, episodes: list[Episode]) -> None:
    """Tell the policy how the episodes it retrieved for fared (NN-1 counts its replays)."""
    if batch.from_buffer:
        c = policy.config
        policy.record_replays(
            np.array([admission.succeeded(e, c.threshold, c.success) for e in episodes], bool)
        )
