"""Which finished exploring episodes enter the buffer: the paper's rule and its variants.

The paper: an episode is stored when its return reaches tau. ``success`` info stores those
whose ``info["is_success"]`` held on a step instead; ``threshold_rule`` top-k keeps the k best
stored episodes and raises the bar to the k-th best return (``TopK.after_store``).
"""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

import numpy as np

from nnpolicy.policies.config import NNConfig

if TYPE_CHECKING:
    from nnpolicy.policies.base import NNPolicy
    from nnpolicy.rollout.episodes import Episode


def succeeded(episode: Episode, threshold: float, success: str = "return") -> bool:
    """Whether ``episode`` succeeded (``NNConfig.success``).

    success "return": its return is >= ``threshold``; "info": ``info["is_success"]`` held on
    one of its steps.
    """
    if success == "info":
        return episode.reached_success
    return episode.total_return >= threshold


class Admission:
    """The paper's rule: an episode is stored when its return reaches the bar (tau)."""

    def admit(self, policy: NNPolicy, episodes: list[Episode]) -> list[Episode]:
        """The episodes of a finished batch that enter the buffer."""
        bar = policy.admission_threshold  # the bar at the batch's start
        return [e for e in episodes if e.total_return >= bar]

    def after_store(self, policy: NNPolicy) -> None:
        """What the rule does to the buffer once a batch is stored (the paper: nothing)."""
        return None


class SuccessInfo(Admission):
    """An episode is stored when ``info["is_success"]`` held on one of its steps."""

    def admit(self, policy: NNPolicy, episodes: list[Episode]) -> list[Episode]:
        """The episodes that reached success."""
        return [e for e in episodes if e.reached_success]


class TopK(Admission):
    """A bar that rises: the buffer keeps its k best episodes, the bar is the k-th best return."""

    def __init__(self, k: int):
        self.k = int(k)

    def after_store(self, policy: NNPolicy) -> None:
        """Keep the k stored episodes of highest return, and raise the bar with them.

        The k stored episodes of highest return stay, in their order, and the others leave (of
        equal returns, the newest stay); the index is then rebuilt from the buffer. Once k
        episodes are stored, the bar becomes max(bar, return of the k-th best), so it never
        falls and is never below tau.
        """
        if policy.buffer.episodes == 0:
            return
        returns = policy.buffer.episode_returns()
        count = len(returns)
        # highest return first; of equal returns, the newest (highest number) first
        ranked = np.lexsort((-np.arange(count), -returns))
        if count > self.k:
            kept = np.zeros(count, dtype=bool)
            kept[ranked[: self.k]] = True
            policy.buffer.keep_episodes(kept)
            policy.rebuild_index()
        if count >= self.k:
            kth = float(returns[ranked[self.k - 1]])
            policy.admission_threshold = max(policy.admission_threshold, kth)


class UntilSuccess(Admission):
    """The paper's rule, each admitted episode stored only up to the step its return reaches tau.

    The steps after success were never judged by the threshold (an episode is admitted for
    reaching tau, whatever it does next), and on Sparse Half-Cheetah they are where the
    stored cheetahs flip onto their backs (``scripts/until_success.py``).
    """

    def admit(self, policy: NNPolicy, episodes: list[Episode]) -> list[Episode]:
        """The admitted episodes, each cut after the step where its return first reaches tau."""
        threshold = policy.config.threshold
        cut = []
        for episode in super().admit(policy, episodes):
            steps = int(np.argmax(np.cumsum(episode.rewards) >= threshold)) + 1
            cut.append(
                replace(
                    episode,
                    observations=episode.observations[:steps],
                    actions=episode.actions[:steps],
                    rewards=episode.rewards[:steps],
                )
            )
        return cut


def admission_for(config: NNConfig) -> Admission:
    """The admission rule the config asks for (the paper's when it names none)."""
    rule = config.admitting
    if rule.until_success:
        return UntilSuccess()
    if rule.success == "info":
        return SuccessInfo()
    if rule.rule == "top-k":
        return TopK(rule.k)
    return Admission()
