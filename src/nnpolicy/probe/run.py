"""Running a probe: random exploration, NN-1, NN-2 and PPO at one budget, over several seeds.

Layout of a probe folder::

    probe.json                   the settings (a later probe of the folder must agree)
    runs/random/seed0/random.json  every exploring episode's return, length and is_success
    runs/nn1/seed0/              an NN-1 run folder (``nnpolicy train``'s), with sticky.json
    runs/nn2/seed0/              the same for NN-2
    runs/ppo/seed0/result.json   Stable-Baselines3 PPO at the same budget (nnpolicy[baselines])
    runs/PRESET/nn1/seed0/       with a preset: its NN-1 (and NN-2) beside the paper's
    card.md, card.json, card.png the difficulty card, written from the files above alone

Every part is written whole or resumed: the NN runs are run folders (checkpointed every
iteration, resumed where they stopped), the random and PPO results are written atomically when
they end, so a stopped probe run again does only what is missing.
"""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.export import LIGHT_FILES, PlainFiles
from nnpolicy.experiments.paper_runs import STICKY_LEVELS
from nnpolicy.files import LOCK_FILE, locked, write_json_atomic
from nnpolicy.policies.config import NNConfig
from nnpolicy.policies.options import SUCCESS_SIGNALS
from nnpolicy.policies.presets import PAPER, PRESETS, preset_named
from nnpolicy.validation import BIG, POSITIVE, Field, check_fields, check_value

PROBE_FILE = "probe.json"
PROBE_FORMAT = "nnpolicy-probe"
RANDOM_FILE = "random.json"
KINDS = ("random", "nn1", "nn2", "ppo")
PROBE_FILES = PlainFiles(files=(PROBE_FILE,), run_files=(*LIGHT_FILES, RANDOM_FILE), every_run=True)
"""A probe's plain results: its settings and each part's results, without checkpoints."""


@dataclass(frozen=True)
class ProbeSettings:
    """What a probe runs; ``horizon``, ``train_episodes`` and ``train_steps`` follow from the rest.

    Each seed's NN-1, NN-2 and random exploration get ``iterations`` iterations, each of whole
    batches of exploring episodes until ``train_steps = budget // iterations`` environment steps
    are used (``NNConfig.train_steps``): about ``budget`` steps of experience each, whatever the
    episodes' length. PPO trains for ``budget`` steps. A probe written before ``train_steps``
    (none in its file) explored ``train_episodes = budget // (iterations * horizon)`` episodes an
    iteration instead: at most ``budget`` steps, far fewer where episodes end early.
    """

    env_id: str
    success: str
    """return (an episode succeeds when its return is >= ``threshold``) or info
    (``info["is_success"]`` held on one of its steps)."""
    threshold: float | None
    budget: int
    """Environment steps of experience per seed and method."""
    seeds: int
    iterations: int
    eval_episodes: int
    """Evaluation episodes after every iteration (noise off, buffer frozen), as in training."""
    sticky_episodes: int
    """Episodes of each sticky-action evaluation of the final policies."""
    ppo: bool
    """Whether the PPO reference runs (asked for, and Stable-Baselines3 installed)."""
    horizon: int
    """Environment steps of the longest episode."""
    train_episodes: int
    env_kwargs: dict[str, Any] = field(default_factory=dict)
    train_steps: int | None = None
    nn_options: dict[str, Any] = field(default_factory=dict)
    """``NNConfig`` fields that NN-1 and NN-2 both take (``index``, ``history``, ...); the
    paper's defaults for the rest. Random exploration keeps uniform random actions."""
    preset: str | None = None
    """A preset (``nnpolicy.policies.presets``) whose NN-1 and NN-2, those of the two it is
    made for, run beside the paper's (in ``runs/PRESET/``); None: the paper's alone."""

    @property
    def preset_kinds(self) -> tuple[str, ...]:
        """The NN kinds the preset runs (none without one): those it is made for and sets an
        option of (where it sets none, its policy is the paper's, already run).
        """
        if self.preset is None:
            return ()
        found = preset_named(self.preset)
        return tuple(
            kind
            for kind in ("nn1", "nn2")
            if found.policy in (None, kind) and found.options_for(kind)
        )

    def config(
        self,
        seed: int,
        options: bool = True,
        preset: str | None = None,
        kind: str = "nn1",
    ) -> NNConfig:
        """The NN config of one seed: the paper's defaults, then ``preset``'s options for
        ``kind``, then ``nn_options`` (``options``), which override the preset's as explicit
        flags do.
        """
        chosen = {} if preset is None else preset_named(preset).options_for(kind)
        return NNConfig().with_options(
            **{**chosen, **(self.nn_options if options else {})},
            threshold=1.0 if self.threshold is None else self.threshold,
            success=self.success,
            train_episodes=self.train_episodes,
            train_steps=self.train_steps,
            eval_episodes=self.eval_episodes,
            seed=seed,
        )

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``probe.json`` (``nn_options`` and ``preset`` only when set, so a
        probe written before them reads and writes the same).
        """
        data = {"format": PROBE_FORMAT, **dataclasses.asdict(self)}
        if not self.nn_options:
            del data["nn_options"]
        if self.preset is None:
            del data["preset"]
        return data

    @classmethod
    def from_dict(cls, data: Any, where: Path) -> ProbeSettings:
        """Rebuild from ``probe.json``, with errors that name the file and the field."""
        if not isinstance(data, dict) or data.get("format") != PROBE_FORMAT:
            raise NNPolicyError(f"{where} is not an nnpolicy probe file")
        check_fields(data, SETTINGS_FIELDS, str(where))
        if data.get("preset") is not None and data["preset"] not in PRESETS:
            raise NNPolicyError(
                f"{where}: preset {data['preset']!r} is none of this installation's "
                f"({', '.join(PRESETS)})"
            )
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{name: data[name] for name in names if name in data})


SETTINGS_FIELDS = {
    "env_id": Field("str"),
    "success": Field("str", choices=SUCCESS_SIGNALS),
    "threshold": Field("float", optional=True),
    "budget": POSITIVE,
    "seeds": Field("int", minimum=1, maximum=1000),
    "iterations": Field("int", minimum=1, maximum=10_000),
    "eval_episodes": POSITIVE,
    "sticky_episodes": POSITIVE,
    "ppo": Field("bool"),
    "horizon": POSITIVE,
    "train_episodes": POSITIVE,
    "env_kwargs": Field("dict"),
    "train_steps": Field("int", minimum=1, maximum=BIG, optional=True),
    "nn_options": Field("dict", optional=True),
    "preset": Field("str", optional=True),
}
PROBE_OWNED = {
    "threshold": "--threshold",
    "success": "--success",
    "train_episodes": "--budget and --iterations",
    "train_steps": "--budget and --iterations",
    "eval_episodes": "--eval-episodes",
    "seed": "--seeds",
    "max_episode_steps": "the task's registered time limit (--env-kwargs to change the task)",
    "action_repeat": "the task as registered",
}
"""NN config fields a probe sets itself (or keeps as the task has them), and what sets them:
``nn_options`` may not name them, so every method sees the same task and budget."""
COMPARED = (
    "env_id",
    "success",
    "threshold",
    "budget",
    "iterations",
    "eval_episodes",
    "sticky_episodes",
    "horizon",
    "train_episodes",
    "env_kwargs",
    "train_steps",
    "nn_options",
    "preset",
)
"""The settings a probe folder's runs depend on: a later probe of the folder must agree on
them (it may ask for more or fewer seeds, and for PPO or not)."""


@dataclass(frozen=True)
class Job:
    """One part of a probe: a method on one seed (under a preset), in its own folder."""

    kind: str
    seed: int
    preset: str | None = None
    """The preset of an NN run beside the paper's; None: the paper's own."""

    @property
    def name(self) -> str:
        """Its folder, relative to the probe folder."""
        under = "runs" if self.preset is None else f"runs/{self.preset}"
        return f"{under}/{self.kind}/seed{self.seed}"


def baselines_installed() -> bool:
    """Whether Stable-Baselines3 and torch can be imported (``nnpolicy[baselines]``)."""
    return all(
        importlib.util.find_spec(name) is not None for name in ("stable_baselines3", "torch")
    )


def plan_probe(
    env_id: str,
    *,
    threshold: float | None = None,
    success: str = "return",
    budget: int = 100_000,
    seeds: int = 5,
    iterations: int = 10,
    eval_episodes: int = 20,
    sticky_episodes: int = 20,
    ppo: bool = True,
    env_kwargs: dict[str, Any] | None = None,
    nn_options: dict[str, Any] | None = None,
    preset: str | None = None,
) -> ProbeSettings:
    """Check a probe's arguments against the task and derive its settings (writes nothing).

    Refused: a success signal other than return or info; success return without a threshold,
    or info with one; a task the NN policies cannot drive (a discrete action space, say); with
    success info, a task whose steps give no ``info["is_success"]``; a budget smaller than
    one episode per iteration; ``nn_options`` that are not ``NNConfig`` fields, break their
    rules, or name a field the probe sets itself (``PROBE_OWNED``); an unknown ``preset``
    (``paper`` is the paper's alone, as None).
    """
    from nnpolicy.rollout.make import check_success_info, horizon, make_env

    check_value(success, Field("str", choices=SUCCESS_SIGNALS), "--success")
    if success == "return" and threshold is None:
        raise NNPolicyError(
            "say what success is: --threshold X (an episode's return >= X) or --success info "
            "(the task's info['is_success'])"
        )
    if success == "info" and threshold is not None:
        raise NNPolicyError(
            "--threshold judges success by return; leave it out with --success info"
        )
    if threshold is not None:
        check_value(threshold, Field("float"), "--threshold")
    for value, rule, name in (
        (budget, Field("int", minimum=1, maximum=BIG), "--budget"),
        (seeds, SETTINGS_FIELDS["seeds"], "--seeds"),
        (iterations, SETTINGS_FIELDS["iterations"], "--iterations"),
        (eval_episodes, Field("int", minimum=1, maximum=100_000), "--eval-episodes"),
        (sticky_episodes, Field("int", minimum=1, maximum=100_000), "--sticky-episodes"),
    ):
        check_value(value, rule, name)
    options = _checked_options(nn_options)
    if preset is not None:
        preset = None if preset_named(preset).name == PAPER else preset
    kwargs = dict(env_kwargs or {})
    env = make_env(env_id, kwargs)
    steps = horizon(env, 1)
    env.close()
    if success == "info":
        check_success_info(env_id, kwargs)
    per_iteration = budget // iterations
    if per_iteration < steps:
        raise NNPolicyError(
            f"a budget of {budget:,} environment steps is less than one episode ({steps:,} "
            f"steps) per iteration over {iterations} iterations; give --budget "
            f"{steps * iterations} or more, or fewer --iterations"
        )
    settings = ProbeSettings(
        env_id=env_id,
        success=success,
        threshold=None if threshold is None else float(threshold),
        budget=int(budget),
        seeds=int(seeds),
        iterations=int(iterations),
        eval_episodes=int(eval_episodes),
        sticky_episodes=int(sticky_episodes),
        ppo=bool(ppo) and baselines_installed(),
        horizon=steps,
        train_episodes=per_iteration // steps,
        env_kwargs=kwargs,
        train_steps=per_iteration,
        nn_options=options,
        preset=preset,
    )
    if preset is not None and not settings.preset_kinds:
        raise NNPolicyError(
            f"preset {preset} changes neither NN-1 nor NN-2 here ({preset_named(preset).summary})"
            ": the probe would run the paper's policies alone; leave --preset out"
        )
    try:
        config = settings.config(0)
        for kind in settings.preset_kinds:
            settings.config(0, preset=preset, kind=kind)
    except NNPolicyError as error:
        raise NNPolicyError(f"--nn-options: {error}".replace("NNConfig: ", "")) from None
    for group, other in (("nn2", "NN-2"), ("nn1", "NN-1")):
        wrong = [flag for flag in config.changed() if flag in NNConfig.group_flags(group)]
        if wrong:
            raise NNPolicyError(
                f"--nn-options: {', '.join(wrong)} {'apply' if len(wrong) > 1 else 'applies'} "
                f"to {other} only, and a probe runs NN-1 "
                "and NN-2 with the same options; leave them out (`nnpolicy train` runs one "
                "policy with them)"
            )
    return settings


def _checked_options(nn_options: dict[str, Any] | None) -> dict[str, Any]:
    """``nn_options`` as a plain dict, refused if it names an unknown or probe-owned field."""
    if nn_options is None:
        return {}
    if not isinstance(nn_options, dict):
        raise NNPolicyError(
            f"--nn-options must be a JSON object of NN config fields, for example "
            f'\'{{"index": "hnsw"}}\', got {type(nn_options).__name__}'
        )
    unknown = NNConfig.unknown_fields(nn_options)
    if unknown:
        raise NNPolicyError(
            f"--nn-options: unknown NN config fields {', '.join(unknown)} (the fields are "
            "NNConfig's, listed by `nnpolicy train --help`)"
        )
    owned = [f"{name} (set by {PROBE_OWNED[name]})" for name in nn_options if name in PROBE_OWNED]
    if owned:
        raise NNPolicyError(f"--nn-options may not set {', '.join(owned)}")
    return dict(nn_options)


def read_settings(folder: Path) -> ProbeSettings:
    """The settings of the probe in ``folder``."""
    path = folder / PROBE_FILE
    if not path.is_file():
        raise NNPolicyError(f"{folder} is not a probe folder: it has no {PROBE_FILE}")
    try:
        data = json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{path} is not valid JSON ({error}); the file is damaged") from None
    return ProbeSettings.from_dict(data, path)


def jobs(settings: ProbeSettings) -> list[Job]:
    """Every part of the probe, seed by seed: the paper's, then the preset's NN runs."""
    kinds = [kind for kind in KINDS if kind != "ppo" or settings.ppo]
    preset_kinds = settings.preset_kinds  # looked up once, not once a seed
    return [
        job
        for seed in range(settings.seeds)
        for job in (
            *(Job(kind, seed) for kind in kinds),
            *(Job(kind, seed, settings.preset) for kind in preset_kinds),
        )
    ]


def _check_folder(out: Path, settings: ProbeSettings) -> None:
    """Refuse a folder that holds something other than a probe of the same settings."""
    from nnpolicy.experiments.run_folder import check_out

    check_out(out)
    if (out / PROBE_FILE).is_file():
        stored = read_settings(out)
        differ = [
            f"{name} {_shown(getattr(stored, name))} (asked: {_shown(getattr(settings, name))})"
            for name in COMPARED
            if getattr(stored, name) != getattr(settings, name)
        ]
        if differ:
            raise NNPolicyError(
                f"{out} holds a probe with {', '.join(differ)}; run it again with its settings, "
                "or choose another --out"
            )
    elif out.is_dir() and any(path.name != LOCK_FILE for path in out.iterdir()):
        raise NNPolicyError(f"{out} already holds files but no {PROBE_FILE}; choose another --out")


def _shown(value: object) -> str:
    """A setting as a refusal names it: None, the absent preset, reads "none"."""
    return "none" if value is None else repr(value)


def is_done(settings: ProbeSettings, job: Job, folder: Path) -> bool:
    """Whether ``job``'s folder holds its finished result."""
    if job.kind == "random":
        return (folder / RANDOM_FILE).is_file()
    from nnpolicy.experiments.backends import is_done as request_done

    return request_done(request(settings, job), folder)


def request(settings: ProbeSettings, job: Job) -> Any:
    """The sweep request (``nnpolicy.experiments.paper_runs.RunRequest``) of an NN or PPO job."""
    from nnpolicy.experiments.paper_runs import RunRequest

    return RunRequest(
        name=job.name,
        experiment="probe",
        task=settings.env_id,
        variant=job.kind if job.preset is None else f"{job.preset}/{job.kind}",
        seed=job.seed,
        env_id=settings.env_id,
        policy=job.kind,
        config=settings.config(job.seed, preset=job.preset, kind=job.kind),
        iterations=settings.iterations if job.kind != "ppo" else 0,
        env_kwargs=settings.env_kwargs,
        sticky=STICKY_LEVELS if job.kind != "ppo" else (),
        sticky_episodes=settings.sticky_episodes,
        ppo_steps=settings.budget if job.kind == "ppo" else 0,
    )


def run_random(settings: ProbeSettings, seed: int, folder: Path) -> None:
    """Uniform random exploration at the probe's budget: ``random.json`` in ``folder``.

    These are the exploring episodes of an NN policy whose buffer stays empty (an empty buffer
    takes each episode's uniform random actions): the same starts and the same actions as the
    NN runs of the seed until their first success, whose episode is the same (unless
    ``nn_options`` change how an empty buffer explores: random stays uniform random).
    """
    from nnpolicy.experiments.exploration import explore_empty
    from nnpolicy.policies import NN1
    from nnpolicy.rollout.episodes import TRAIN

    config = settings.config(seed, options=False)  # uniform random, whatever the NN options
    policy = NN1(settings.env_id, config, env_kwargs=settings.env_kwargs)
    returns: list[float] = []
    lengths: list[int] = []
    reached: list[bool] = []
    walls: list[float] = []
    counts: list[int] = []
    for iteration in range(settings.iterations):
        started = time.perf_counter()
        episodes = explore_empty(
            policy,
            settings.train_episodes if settings.train_steps is None else settings.train_steps,
            TRAIN,
            iteration,
            until_steps=settings.train_steps,
            width=settings.config(seed).batch_episodes,  # batches as the NN runs explore them
        )
        walls.append(time.perf_counter() - started)
        counts.append(len(episodes))
        returns += [e.total_return for e in episodes]
        lengths += [len(e.actions) for e in episodes]
        reached += [e.reached_success for e in episodes]
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(
        folder / RANDOM_FILE,
        {
            "seed": seed,
            "iterations": settings.iterations,
            "train_episodes": settings.train_episodes,
            "episodes_per_iteration": counts,
            "returns": returns,
            "lengths": lengths,
            "is_success": reached,
            "iteration_wall_time_s": walls,
        },
    )


def run_job(
    settings_data: dict[str, Any], kind: str, seed: int, folder: str, preset: str | None = None
) -> str:
    """Do one job (in a worker, or in this process): its files appear in ``folder``."""
    settings = ProbeSettings.from_dict(settings_data, Path(folder))
    job = Job(kind, seed, preset)
    if kind == "random":
        from nnpolicy.experiments.backends import limit_threads

        limit_threads()
        if not is_done(settings, job, Path(folder)):
            run_random(settings, seed, Path(folder))
        return job.name
    from nnpolicy.experiments.backends import execute

    return execute(request(settings, job), folder)


def probe(
    env_id: str,
    out: Path,
    *,
    threshold: float | None = None,
    success: str = "return",
    budget: int = 100_000,
    seeds: int = 5,
    iterations: int = 10,
    eval_episodes: int = 20,
    sticky_episodes: int = 20,
    ppo: bool = True,
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    env_kwargs: dict[str, Any] | None = None,
    nn_options: dict[str, Any] | None = None,
    preset: str | None = None,
    on_plan: Callable[[list[Job]], None] | None = None,
    on_done: Callable[[Job], None] | None = None,
) -> Path:
    """Probe how hard ``env_id`` is without optimisation; write its difficulty card in ``out``.

    Runs, for each of ``seeds`` seeds and within ``budget`` environment steps of experience
    each (``ProbeSettings``): uniform random exploration, NN-1 and NN-2 (``iterations``
    iterations, ``eval_episodes`` evaluation episodes after each), the final NN policies under
    sticky actions (``STICKY_LEVELS``, ``sticky_episodes`` episodes each), and with ``ppo``
    and Stable-Baselines3 installed PPO for ``budget`` steps. ``nn_options`` (``NNConfig``
    fields, ``ProbeSettings.nn_options``) change NN-1 and NN-2. With ``preset`` (a name of
    ``nnpolicy.policies.presets``), that preset's NN-1 and NN-2 (those it is made for) run
    beside the paper's, ``nn_options`` overriding its values. Parts already done in ``out``
    are kept, unfinished NN runs resumed. ``workers`` parts run at a time (1: in this
    process), on ``backend`` at ``ray_address`` as every sweep's
    (``nnpolicy.experiments.backends.schedule``). Then writes the card
    (``nnpolicy.probe.card.write_card``) and returns the path of ``card.md``.
    """
    from nnpolicy.experiments.backends import check_workers, schedule
    from nnpolicy.probe.card import write_card

    check_workers(workers, backend)
    settings = plan_probe(
        env_id,
        threshold=threshold,
        success=success,
        budget=budget,
        seeds=seeds,
        iterations=iterations,
        eval_episodes=eval_episodes,
        sticky_episodes=sticky_episodes,
        ppo=ppo,
        env_kwargs=env_kwargs,
        nn_options=nn_options,
        preset=preset,
    )
    _check_folder(out, settings)
    out.mkdir(parents=True, exist_ok=True)
    with locked(out):
        _check_folder(out, settings)  # another probe may have written it meanwhile
        write_json_atomic(out / PROBE_FILE, settings.to_dict())
        planned = jobs(settings)
        if on_plan is not None:
            on_plan(planned)
        data = settings.to_dict()
        schedule(
            planned,
            run_job,
            lambda job: (data, job.kind, job.seed, str(out / job.name), job.preset),
            done=lambda job: is_done(settings, job, out / job.name),
            workers=workers,
            backend=backend,
            ray_address=ray_address,
            in_process=True,
            on_done=on_done,
        )
        return write_card(out)


def export_probe(folder: Path, target: Path) -> Path:
    """Copy a finished probe's plain results (``PROBE_FILES``, no checkpoints) to ``target``;
    its card's path.

    What is copied is all the card is computed from, so the copy can be committed and its card
    redrawn anywhere with ``nnpolicy report TARGET``. ``target`` must be a new
    folder or an earlier export of a probe with the same settings.
    """
    from nnpolicy.experiments.export import export_folder
    from nnpolicy.probe.card import write_card

    settings = read_settings(folder)

    def check() -> None:
        unfinished = [
            job.name for job in jobs(settings) if not is_done(settings, job, folder / job.name)
        ]
        if unfinished:
            raise NNPolicyError(
                f"{folder} has unfinished parts ({', '.join(unfinished[:3])}"
                f"{', ...' if len(unfinished) > 3 else ''}); run the same probe again to finish it"
            )
        _check_folder(target, settings)

    return export_folder(
        folder,
        target,
        PROBE_FILES,
        write_card,
        runs=[job.name for job in jobs(settings)],
        what="--out",
        check=check,
    )
