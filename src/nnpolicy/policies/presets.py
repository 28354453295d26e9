"""Presets: named compositions of options, ``--preset NAME`` and ``NNConfig.preset(NAME)``.

A preset is a set of options by their flag names (``NNConfig.with_options``'s vocabulary) for
NN-1, NN-2 or both; an option given explicitly overrides the preset's value. ``paper`` is the
paper's method, no option set. ``recommended`` is, per policy, the candidate the selection chose
(``RECOMMENDED``). The others are the candidates, as the selection protocol lists them
(``docs/results/recommended/protocol.md``): the paper's policy with options measured one at a
time in Beyond the paper, composed. Each is the same on every task; what a task's registration
fixes (its horizon, its action repeat) stays the task's.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from nnpolicy.errors import NNPolicyError

OU_FIRST: dict[str, Any] = {
    "empty_buffer": "noise",
    "empty_buffer_sigma": 1.0,
    "empty_buffer_ou_dt": 1.0,
}
"""While nothing is stored, explore with the OU process alone at full range and per-step theta
(dt 1): of the processes ``nnpolicy explore`` measured, the one that reached Mountain Car's goal.
Once an episode is stored, exploration is the paper's (OU at sigma 0.2, dt 0.01)."""
OU_HALF: dict[str, Any] = {**OU_FIRST, "empty_buffer_share": 0.5}
"""As ``OU_FIRST`` for half of the exploring episodes, the paper's uniform actions for the
others: where uniform actions find the first success (Half-Cheetah), half of them still do."""
OU_HALF_RETURN: dict[str, Any] = {**OU_HALF, "archive_size": 100}
"""``OU_HALF``, and half of the exploring episodes first return, open loop, to the most novel
state an archived episode reached (return-then-explore), while nothing is stored."""

PAPER = "paper"
"""The preset of the paper's method: no option set, for either policy."""
RECOMMENDED_NAME = "recommended"


@dataclass(frozen=True)
class Preset:
    """A named set of options for one policy kind (or both)."""

    name: str
    summary: str
    """What it is, in a line (``nnpolicy train --help`` and the docs show it)."""
    policy: str | None = None
    """``nn1`` or ``nn2``: the only kind it applies to; None: both."""
    options: dict[str, Any] = field(default_factory=dict)
    """Options by flag name, as ``NNConfig.with_options`` takes them."""
    per_policy: dict[str, dict[str, Any]] | None = None
    """Options per policy kind, for a preset whose options differ between them (``options``
    is then unused)."""

    def check_policy(self, policy: str) -> None:
        """Refuse a policy kind this preset is not made for, naming the presets that are."""
        if self.policy is None or self.policy == policy:
            return
        fitting = ", ".join(p.name for p in PRESETS.values() if p.policy in (None, policy))
        raise NNPolicyError(
            f"preset {self.name} is one of {_kind(self.policy)}'s; for {_kind(policy)} choose "
            f"one of {fitting}, or use --policy {self.policy}"
        )

    def options_for(self, policy: str) -> dict[str, Any]:
        """The options it sets for ``policy`` (nn1 or nn2), refused for a kind it is not for."""
        self.check_policy(policy)
        chosen = self.options if self.per_policy is None else self.per_policy[policy]
        return dict(chosen)


def _kind(policy: str) -> str:
    return policy.upper().replace("NN", "NN-")


def _candidate(name: str, policy: str, summary: str, *options: dict[str, Any]) -> Preset:
    merged: dict[str, Any] = {}
    for part in options:
        merged.update(part)
    return Preset(name, summary, policy, merged)


RELIABLE = {"choose": "reliable"}
KEY_STD = {"key_scale": "std"}
UNTIL_SUCCESS = {"until_success": True}

CANDIDATES: tuple[Preset, ...] = (
    _candidate(
        "nn1-reliable",
        "nn1",
        "ou-half exploration while the buffer is empty; replay the most reliable of the 5 "
        "nearest episodes",
        OU_HALF,
        RELIABLE,
    ),
    _candidate(
        "nn1-reliable-return",
        "nn1",
        "nn1-reliable, and half of the empty-buffer episodes first return to an archived novel "
        "state",
        OU_HALF_RETURN,
        RELIABLE,
    ),
    _candidate(
        "nn1-reliable-pruned",
        "nn1",
        "nn1-reliable, and episodes replayed 4 times or more that succeed in under half leave "
        "the buffer",
        OU_HALF,
        RELIABLE,
        {"prune_unreliable": 0.5},
    ),
    _candidate(
        "nn2-std",
        "nn2",
        "ou-half exploration while the buffer is empty; each key dimension divided by its spread",
        OU_HALF,
        KEY_STD,
    ),
    _candidate(
        "nn2-std-until",
        "nn2",
        "nn2-std, and each admitted episode stored only up to its success",
        OU_HALF,
        KEY_STD,
        UNTIL_SUCCESS,
    ),
    _candidate(
        "nn2-std-decay-until",
        "nn2",
        "nn2-std-until, and each older observation of the history weighted by half the newer's",
        OU_HALF,
        KEY_STD,
        {"history_decay": 0.5},
        UNTIL_SUCCESS,
    ),
    _candidate(
        "nn2-std-until-return",
        "nn2",
        "nn2-std-until, and half of the empty-buffer episodes first return to an archived "
        "novel state",
        OU_HALF_RETURN,
        KEY_STD,
        UNTIL_SUCCESS,
    ),
)
"""The recommended presets' candidates, in the protocol's order."""

RECOMMENDED: dict[str, str] = {"nn1": PAPER, "nn2": PAPER}
"""Per policy kind, the preset the selection chose
(``docs/results/recommended/selection/report.md``, by the protocol's criterion): the paper's
for both, since no candidate qualified. Each candidate was ruled out on a task where its paired
interval reached below -0.03; NN-2's last two on Sparse Half-Cheetah with a mean above the
paper's, the interval over 5 seeds being too wide."""


def _recommended(chosen: dict[str, str]) -> Preset:
    """``recommended``: for each policy kind, the options of the preset chosen for it."""
    options = {PAPER: {}, **{c.name: c.options for c in CANDIDATES}}
    labels = {PAPER: "the paper's"}
    names = ", ".join(f"{_kind(kind)} {labels.get(name, name)}" for kind, name in chosen.items())
    return Preset(
        RECOMMENDED_NAME,
        f"the selection's choice per policy: {names}",
        per_policy={kind: options[name] for kind, name in chosen.items()},
    )


PRESETS: dict[str, Preset] = {
    preset.name: preset
    for preset in (
        Preset(PAPER, "the paper's method: no option beyond it"),
        _recommended(RECOMMENDED),
        *CANDIDATES,
    )
}
"""Every preset by name: ``paper``, ``recommended``, then the candidates."""


def preset_named(name: str) -> Preset:
    """The preset ``name``, or a one-line refusal that names the known ones."""
    found = PRESETS.get(name)
    if found is None:
        raise NNPolicyError(f"unknown preset {name!r}; known presets: {', '.join(PRESETS)}")
    return found
