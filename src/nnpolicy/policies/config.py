"""The settings of an NN-1 or NN-2 run: the paper's protocol, and the option groups beyond it.

``NNConfig()`` is the paper's method. Its plain fields are the paper's protocol (tau, episode
counts, the OU noise, the state history, the seed); each option group beyond the paper
(``nnpolicy.policies.options``) is absent by default, and absent means the paper's behaviour.
Every check on a config, across fields and groups, is made here, once, when it is built.

The flat names (``NNConfig.flat``, ``NNConfig.with_options``) are each field's command-line
name, the vocabulary of ``nnpolicy train`` flags and of JSON option lists; they are also the
form the run folders under ``docs/results/`` were saved in, which ``from_dict`` still reads.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.policies.options import (
    SWITCH_RULES,
    Admission,
    Engine,
    Exploration,
    KeyScale,
    NN1Retrieval,
    NN2Retrieval,
    flag_of,
    group,
    option,
)
from nnpolicy.policies.presets import preset_named
from nnpolicy.validation import BIG, COUNT, Field

POLICY_KINDS = ("nn1", "nn2")


@dataclass(frozen=True)
class NNConfig:
    """Everything that decides what an NN-1 or NN-2 run does, apart from the environment."""

    threshold: float = option(
        1.0,
        "tau: an episode enters the buffer when its return is >= tau (with threshold_rule top-k, "
        "the floor of a bar that rises); success in the metrics is always return >= tau (with "
        "success return).",
        Field("float"),
    )
    train_episodes: int = option(
        100, "Training episodes (noise on, buffer updated) in one iteration.", COUNT
    )
    eval_episodes: int = option(
        100,
        "Evaluation episodes (noise off, buffer frozen) after each iteration's training.",
        COUNT,
    )
    noise_sigma: float = option(
        0.2,
        "Scale of the exploration noise, on the normalised action (gaussian and coloured noise: "
        "each step's standard deviation).",
        Field("float", minimum=0.0, maximum=1e3),
    )
    ou_theta: float = option(
        0.15,
        "Mean reversion rate of the OU process (DDPG's common setting).",
        Field("float", minimum=0.0, maximum=1e3),
    )
    ou_dt: float = option(
        0.01,
        "Time step of the OU process, x[t] = (1 - theta dt) x[t-1] + sigma sqrt(dt) e[t]. 0.01, "
        "DDPG's common setting: over a few hundred steps close to a random walk. 1, the per-step "
        "form x[t] = (1 - theta) x[t-1] + sigma e[t].",
        Field("float", above=0.0, maximum=1e3),
    )
    history: int = option(
        4,
        "NN-2: observations in a state history (the current one and the ones before it).",
        Field("int", minimum=1, maximum=10_000),
    )
    buffer_size: int | None = option(
        None,
        "Largest buffer (NN-1: episodes; NN-2: tuples, at least one episode's horizon); the "
        "oldest episodes leave first.",
        Field("int", minimum=1, maximum=BIG, optional=True),
    )
    batch_episodes: int = option(
        10,
        "Episodes advanced together; the buffer takes in a batch's successes when it ends.",
        Field("int", minimum=1, maximum=100_000),
    )
    seed: int = option(
        0,
        "Root seed: fixes every episode's start, noise and random action.",
        Field("int", minimum=0, below=2**63),
    )
    action_repeat: int = option(
        1,
        "Issue each action this many times (the paper's Cart Pole used 4).",
        Field("int", minimum=1, maximum=10_000),
    )
    max_episode_steps: int | None = option(
        None,
        "Horizon in environment steps; unset keeps the environment's registered one.",
        Field("int", minimum=1, maximum=BIG, optional=True),
    )
    exploration: Exploration | None = group(Exploration, "exploration")
    """Other noise, held actions, exploration while the buffer is empty (absent: the paper)."""
    admission: Admission | None = group(Admission, "admission")
    """Success from info, a threshold that climbs, a budget of steps (absent: the paper)."""
    nn1: NN1Retrieval | None = group(NN1Retrieval, "NN-1 retrieval")
    """NN-1's choice among candidates, pruning, replanning, replacement (absent: the paper)."""
    nn2: NN2Retrieval | None = group(NN2Retrieval, "NN-2 retrieval")
    """NN-2's several neighbours and history weights (absent: the paper)."""
    keys: KeyScale | None = group(KeyScale, "keys", switch=("key_scale", "none", None))
    """Per-dimension key weights (absent: plain Euclidean distance, the paper)."""
    engine: Engine = dataclasses.field(
        default=Engine(), metadata={"group": Engine, "title": "engine", "help": ""}
    )
    """The index and the simulator: the same method, at another speed."""

    def __post_init__(self) -> None:
        problems = list(_field_problems(self))
        if not problems:
            problems = self._cross_problems()
        if problems:
            raise NNPolicyError("NNConfig: " + "; ".join(problems))

    def _cross_problems(self) -> list[str]:
        """What a combination of valid fields makes no sense of, one line each."""
        problems = []
        e, a, nn1 = self.exploration, self.admission, self.nn1
        if e is not None and e.repeat_min > e.repeat_max:
            problems.append(
                f"explore_repeat_min {e.repeat_min} is above explore_repeat_max {e.repeat_max}"
            )
        if e is not None and e.empty_buffer is not None:
            empty = e.empty_buffer
            if empty.ou_dt is not None and e.noise != "ou":
                problems.append(
                    f"empty_buffer_ou_dt is the OU process's; with noise {e.noise} leave it unset"
                )
            sigma = self.noise_sigma if empty.sigma is None else empty.sigma
            if e.noise == "none" or sigma == 0.0:
                problems.append(
                    "empty_buffer noise explores with the noise process alone, and noise "
                    f"{e.noise} at sigma {sigma:g} is none; choose ou, gaussian or coloured "
                    "and a sigma above 0"
                )
        if a is not None and a.success == "info" and a.rule != "fixed":
            problems.append(
                f"threshold_rule {a.rule} ranks episodes by return; with success info use "
                "threshold_rule fixed"
            )
        if a is not None and a.until_success and (a.success != "return" or a.rule != "fixed"):
            problems.append(
                "until_success cuts an episode where its return reaches tau, so it needs "
                "success return and threshold_rule fixed"
            )
        guidance = self.engine.guidance
        if guidance and self.nn2 is not None and self.nn2.neighbours > 1:
            problems.append(
                "guidance follows the one nearest history; with neighbours above 1 leave it 0 "
                "or unset"
            )
        if self.engine.guide_ef > 0 and not guidance:
            problems.append(
                "guide_ef starts the searches of successor-guided search; set guidance above 0 "
                "too, or leave guide_ef 0"
            )
        if self.engine.guide_gap > 0 and (guidance or 0) < 2:
            problems.append(
                "guide_gap sets the nearest successor against the next nearest, so it needs "
                "guidance of 2 or more; raise guidance, or leave guide_gap 0"
            )
        if 0 < self.engine.guide_gap < 1:
            problems.append(
                f"guide_gap {self.engine.guide_gap} is below 1, which every nearest successor "
                "passes (the next nearest is never nearer); use 1 or more, or 0 for no such test"
            )
        if nn1 is not None and nn1.replan_drift is not None:
            judged = [flag for flag in ("choose", "prune_unreliable") if _changed(nn1, flag)]
            if judged:
                problems.append(
                    f"{', '.join(judged)} judge whole replays, and replan_drift follows several "
                    "stored episodes in one episode; use one or the other"
                )
        return problems

    def refusal(self, kind: str) -> str | None:
        """Why the policy ``kind`` (nn1 or nn2) cannot run this config, or None."""
        if kind == "nn1" and self.engine.guidance:
            return (
                "guidance applies to NN-2 only, which searches at every step; NN-1 retrieves "
                "once an episode (leave it unset or 0, or use --policy nn2)"
            )
        if kind == "nn1" and self.nn2 is not None:
            return (
                f"{', '.join(_changed_flags(self.nn2))} apply to NN-2 only; NN-1 retrieves one "
                "whole episode (leave them at their defaults, or use --policy nn2)"
            )
        if kind == "nn2" and self.nn1 is not None:
            if self.nn1.replan_drift is not None:
                return (
                    "replan_drift applies to NN-1 only; NN-2 retrieves at every step already "
                    "(leave it unset, or use --policy nn1)"
                )
            return (
                f"{', '.join(_changed_flags(self.nn1))} apply to NN-1 only, which replays whole "
                "stored episodes (leave them at their defaults, or use --policy nn1)"
            )
        return None

    # ----- the groups, absent or present ----------------------------------------------------
    @property
    def exploring(self) -> Exploration:
        """The exploration group, or its defaults (the paper's) when absent."""
        return self.exploration or Exploration()

    @property
    def admitting(self) -> Admission:
        """The admission group, or its defaults (the paper's) when absent."""
        return self.admission or Admission()

    @property
    def success(self) -> str:
        """What makes an episode successful: return (the paper) or info."""
        return self.admitting.success

    @property
    def train_steps(self) -> int | None:
        """A budget of training steps per iteration (None: ``train_episodes`` episodes)."""
        return self.admitting.train_steps

    # ----- plain data -----------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """Plain data, for JSON: the paper's fields, then each group present."""
        return _group_dict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> NNConfig:
        """Rebuild from ``to_dict`` output, or from the flat form (``flat``), refusing unknowns.

        The flat form is what run folders were saved in before the option groups; a dict that
        names any flat option beyond the paper's fields is read as one. A config without
        ``guidance`` was saved before the option existed, when every step searched the index,
        and is read with guidance 0 so that it goes on the way it ran (``to_dict`` writes it).
        """
        if not isinstance(data, dict):
            raise NNPolicyError(f"a config must be a JSON object, got {type(data).__name__}")
        names = {f.name for f in dataclasses.fields(cls)}
        flat = [
            name
            for name, value in data.items()
            if name not in names or (name in _FLAT_CLASHES and not isinstance(value, dict | None))
        ]
        if flat:
            groups = sorted(
                set(data) & {f.name for f in dataclasses.fields(cls) if "group" in f.metadata}
            )
            if groups and not cls.unknown_fields(flat):
                raise NNPolicyError(
                    f"a config holds options by flag name ({', '.join(sorted(flat))}) beside "
                    f"option groups ({', '.join(groups)}); write it in one form or the other"
                )
            return cls().with_options(**{"guidance": 0, **data})
        engine = data.get("engine", {})
        if isinstance(engine, dict) and "guidance" not in engine:
            data = {**data, "engine": {**engine, "guidance": 0}}
        unknown = sorted(set(data) - names)
        if unknown:
            raise NNPolicyError(f"unknown config fields: {', '.join(unknown)}")
        values = {}
        for f in dataclasses.fields(cls):
            if f.name not in data:
                continue
            value = data[f.name]
            if "group" in f.metadata and value is not None:
                value = _group_from_dict(f.metadata["group"], value, f.name)
            values[f.name] = value
        return cls(**values)

    # ----- the flat form: each field by its command-line name --------------------------------
    def flat(self) -> dict[str, Any]:
        """Every option by its flag name, absent groups at their defaults (the flat form)."""
        return dict(_flat_items(self))

    def with_options(self, **options: Any) -> NNConfig:
        """A copy with the options named by their flag names changed (``flat``'s names).

        ``NNConfig().with_options(neighbours=5, key_scale="std")`` builds the groups that the
        options belong to; an option left at its default leaves its group absent.
        """
        unknown = self.unknown_fields(options)
        if unknown:
            raise NNPolicyError(f"unknown config fields: {', '.join(unknown)}")
        values = {**self.flat(), **options}
        problems = [
            f"{name} {problem}"
            for name, rule in SWITCH_RULES.items()
            if (problem := rule.problem(values[name])) is not None
        ]
        if problems:
            raise NNPolicyError("NNConfig: " + "; ".join(problems))
        built = _from_flat(type(self), values, problems)
        if problems:
            raise NNPolicyError("NNConfig: " + "; ".join(problems))
        return type(self)(**built)

    def changed(self) -> dict[str, Any]:
        """The options set away from the paper's defaults, by flag name."""
        paper = NNConfig().flat()
        return {name: value for name, value in self.flat().items() if paper[name] != value}

    @classmethod
    def preset(cls, name: str, policy: str | None = None, **options: Any) -> NNConfig:
        """The preset ``name`` (``nnpolicy.policies.presets``), with ``options`` (by flag name)
        overriding its values: ``NNConfig.preset("nn2-std", "nn2", seed=3)``.

        ``policy`` (nn1 or nn2), when given, must be a kind the preset is made for; a preset
        whose options differ between the kinds (``recommended``) needs it.
        """
        found = preset_named(name)
        if policy is None:
            if found.per_policy is not None:
                raise NNPolicyError(
                    f"preset {found.name} differs between NN-1 and NN-2: name the policy, "
                    f'NNConfig.preset("{found.name}", "nn1")'
                )
            chosen = dict(found.options)
        else:
            chosen = found.options_for(policy)
        return cls().with_options(**{**chosen, **options})

    @classmethod
    def option_names(cls) -> list[str]:
        """Every flag name, in the order of the fields and groups."""
        return list(NNConfig().flat())

    @classmethod
    def group_flags(cls, name: str) -> list[str]:
        """The flag names of the option group ``name`` (a field of the config)."""
        found = {f.name: f for f in dataclasses.fields(cls)}[name]
        return [flag for flag, _ in _flat_items(None, found.metadata["group"])]

    @classmethod
    def unknown_fields(cls, names: Iterable[str]) -> list[str]:
        """Those of ``names`` that are no option (flag name) of the config, sorted."""
        return sorted(set(names) - set(cls.option_names()))


PAPER = "the paper's protocol"
"""The section of the plain fields of ``NNConfig``."""


@dataclass(frozen=True)
class Option:
    """One option as the command line and the docs present it (a row of ``OPTIONS``)."""

    flag: str
    default: Any
    rule: Field
    help: str
    section: str
    """``PAPER``, or the title of the option group it belongs to."""


def _options(cls: type, section: str) -> Iterator[Option]:
    defaults = dict(_flat_items(None, cls))
    for f in dataclasses.fields(cls):
        if "group" not in f.metadata:
            flag = flag_of(f)
            yield Option(flag, defaults[flag], f.metadata["rule"], f.metadata["help"], section)
            continue
        title, switch = f.metadata["title"], f.metadata.get("switch")
        if switch is not None and switch[2] is not None:
            flag = switch[0]
            yield Option(flag, switch[1], SWITCH_RULES[flag], f.metadata["help"], title)
        for found in _options(f.metadata["group"], title):
            if switch is not None and found.flag == switch[0]:
                found = dataclasses.replace(found, default=switch[1], rule=SWITCH_RULES[found.flag])
            yield found


_FLAT_CLASHES = {"empty_buffer"}
"""Names that are both a flat option (a string) and a group (an object)."""


def _leaves(cls: type) -> Iterator[dataclasses.Field[Any]]:
    return (f for f in dataclasses.fields(cls) if "group" not in f.metadata)


def _changed(instance: Any, flag: str) -> bool:
    for f in _leaves(type(instance)):
        if flag_of(f) == flag:
            return bool(getattr(instance, f.name) != f.default)
    raise KeyError(flag)


def _changed_flags(instance: Any) -> list[str]:
    """The flags of a group set away from their defaults (all of them if none is)."""
    flags = [flag_of(f) for f in _leaves(type(instance))]
    return [flag for flag in flags if _changed(instance, flag)] or flags


def _field_problems(instance: Any) -> Iterator[str]:
    """Each leaf of ``instance`` and of its present groups checked against its rule."""
    for f in dataclasses.fields(instance):
        value = getattr(instance, f.name)
        if "group" in f.metadata:
            if value is None:
                continue
            if not isinstance(value, f.metadata["group"]):
                yield f"{f.name} must be a {f.metadata['group'].__name__}, got {value!r}"
            else:
                yield from _field_problems(value)
            continue
        problem = f.metadata["rule"].problem(value)
        if problem is not None:
            yield f"{flag_of(f)} {problem}"


def _group_dict(value: Any) -> dict[str, Any]:
    """A config or group as plain data: its plain fields, and each group present, nested."""
    data = {}
    for f in dataclasses.fields(value):
        inner = getattr(value, f.name)
        if "group" not in f.metadata:
            data[f.name] = inner
        elif inner is not None:
            data[f.name] = _group_dict(inner)
    return data


def _group_from_dict(cls: type, data: Any, where: str) -> Any:
    if not isinstance(data, dict):
        raise NNPolicyError(f"config field {where} must be an object, got {data!r}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(data) - names)
    if unknown:
        raise NNPolicyError(f"unknown fields of config field {where}: {', '.join(unknown)}")
    values = {}
    for f in dataclasses.fields(cls):
        if f.name in data:
            value = data[f.name]
            if "group" in f.metadata and value is not None:
                value = _group_from_dict(f.metadata["group"], value, f"{where}.{f.name}")
            values[f.name] = value
    return cls(**values)


def _flat_items(instance: Any, cls: type | None = None) -> Iterator[tuple[str, Any]]:
    """(flag, value) of every leaf, an absent group's at its class's defaults."""
    cls = cls or type(instance)
    for f in dataclasses.fields(cls):
        value = None if instance is None else getattr(instance, f.name)
        if "group" not in f.metadata:
            yield flag_of(f), value if instance is not None else f.default
            continue
        switch = f.metadata.get("switch")
        if switch is not None and switch[2] is not None:  # a flag of its own turns it on
            yield switch[0], switch[1] if value is None else switch[2]
        items = _flat_items(value, f.metadata["group"])
        if value is None and switch is not None and switch[2] is None:
            # the switch is a leaf of the group: absent, it holds the off value
            items = ((k, switch[1] if k == switch[0] else v) for k, v in items)
        yield from items


def _from_flat(cls: type, values: dict[str, Any], problems: list[str]) -> dict[str, Any]:
    """The constructor arguments of ``cls`` from flat ``values``; groups present as needed.

    A group with a switch is present when its switch is on; flags of it set while it is off
    are refused (added to ``problems``). Any other group is present when one of its flags is
    set away from its default, or one of its own groups is present.
    """
    built: dict[str, Any] = {}
    for f in dataclasses.fields(cls):
        if "group" not in f.metadata:
            built[f.name] = values[flag_of(f)]
            continue
        inner_cls = f.metadata["group"]
        inner = _from_flat(inner_cls, values, problems)
        switch = f.metadata.get("switch")
        if switch is None:
            present = f.name == "engine" or any(
                inner.get(g.name) is not None
                if "group" in g.metadata
                else inner[g.name] != g.default
                for g in dataclasses.fields(inner_cls)
            )
        else:
            present = values[switch[0]] != switch[1]
            if not present:
                defaults = dict(_flat_items(inner_cls()))
                problems.extend(
                    f"{flag} applies only with {switch[0]} "
                    + (f"above {switch[1]}" if switch[2] is None else str(switch[2]))
                    for flag, value in _flat_items(inner_cls(**inner))
                    if flag != switch[0] and value != defaults[flag]
                )
        if present:
            built[f.name] = inner_cls(**inner)
    return built


OPTIONS: tuple[Option, ...] = tuple(_options(NNConfig, PAPER))
"""Every option of ``NNConfig`` by its flag name: its flat default, rule, help and section."""
