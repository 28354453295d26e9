"""A training run on disk: its config, its metrics and its latest checkpoint.

Layout of a run folder::

    config.json        what was asked for (env, policy, NNConfig, target iterations)
    metrics.jsonl      one JSON line per finished iteration (fields: METRIC_COLUMNS)
    metrics.csv        the same rows as a table, rewritten from metrics.jsonl after each row
    checkpoint/        the policy after the last finished iteration (policy.json and the
                       data files it names)
    evaluations.jsonl  one line per ``nnpolicy evaluate`` result (if any)
    .nnpolicy.lock     the lock of the command writing the folder, and who that is

What is guaranteed, whenever a process is killed:

- A new run appears whole or not at all: it is built in a hidden sibling folder and renamed
  into place. ``--force`` replaces only a run folder (one holding nnpolicy's ``config.json``).
- Each iteration appends its metrics row (synced to disk), then writes the checkpoint as one
  unit (see ``nnpolicy.policies.storage``). Rows past the checkpoint are ignored by readers and
  cut off, atomically, on resume, then recomputed: every episode's randomness depends only on
  the seed and the episode's place in the run, so the numbers come out the same.
- One command at a time writes a folder (an exclusive lock); a second is refused with the
  name of the first.
- A command that fails checks everything it reads before it writes anything, so a failed
  command leaves the folder as it was.
"""

from __future__ import annotations

import contextlib
import csv
import dataclasses
import io
import json
import os
import shutil
from collections.abc import Callable, Collection, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.files import (
    LOCK_FILE,
    FolderLock,
    append_line,
    is_locked,
    locked,
    remove_partials,
    sync_folder,
    write_json_atomic,
    write_text_atomic,
)
from nnpolicy.policies import METRIC_COLUMNS, POLICY_CLASSES, NNConfig, NNPolicy
from nnpolicy.policies.config import POLICY_KINDS
from nnpolicy.policies.storage import META_FILE, saved_iterations, tidy
from nnpolicy.validation import COUNT, Field, check_fields

CONFIG_FILE = "config.json"
METRICS_CSV = "metrics.csv"
METRICS_JSONL = "metrics.jsonl"
EVALUATIONS_FILE = "evaluations.jsonl"
CHECKPOINT = "checkpoint"
RUN_FORMAT = "nnpolicy-run"
NEW_MARK, OLD_MARK = ".nnpolicy-new-", ".nnpolicy-old-"
"""Hidden siblings of a run folder while it is created or replaced."""

RUN_FIELDS = {
    "env_id": Field("str"),
    "policy": Field("str", choices=POLICY_KINDS),
    "iterations": COUNT,
    "env_kwargs": Field("dict"),
    "config": Field("dict"),
    "preset": Field("str", optional=True),
}
METRIC_FIELD = Field("float")
LATER_COLUMNS = ("eval_env_steps",)
"""Metric columns added after runs were first written: a row of an older run may lack them
(its ``env_steps`` then counted the evaluation episodes too)."""
METRIC_FIELDS = {
    name: Field("float", optional=True) if name in LATER_COLUMNS else METRIC_FIELD
    for name in METRIC_COLUMNS
}


@dataclass(frozen=True)
class RunSpec:
    """What a run is: environment, policy kind, config and how many iterations in all."""

    env_id: str
    policy: str
    config: NNConfig
    iterations: int
    env_kwargs: dict[str, Any]
    preset: str | None = None
    """The preset the config was built from (``nnpolicy.policies.presets``), if one was named."""

    def __post_init__(self) -> None:
        fields = {
            name: rule
            for name, rule in RUN_FIELDS.items()
            if name != "config" and (name != "preset" or self.preset is not None)
        }
        check_fields({name: getattr(self, name) for name in fields}, fields, "run")
        if not isinstance(self.config, NNConfig):
            raise NNPolicyError(f"run config must be an NNConfig, got {type(self.config)}")

    def to_dict(self) -> dict[str, Any]:
        """Plain data for ``config.json``."""
        return {
            "format": RUN_FORMAT,
            "env_id": self.env_id,
            "policy": self.policy,
            "iterations": self.iterations,
            "env_kwargs": self.env_kwargs,
            "config": self.config.to_dict(),
            # only when named, so that the folders written before presets read the same
            **({} if self.preset is None else {"preset": self.preset}),
        }

    @classmethod
    def from_dict(cls, data: Any, where: Path) -> RunSpec:
        """Rebuild from ``config.json``, with errors that name the file and the field."""
        if not isinstance(data, dict) or data.get("format") != RUN_FORMAT:
            raise NNPolicyError(f"{where} is not an nnpolicy run config")
        check_fields(data, RUN_FIELDS, str(where))
        try:
            config = NNConfig.from_dict(data["config"])
        except NNPolicyError as error:
            raise NNPolicyError(f"{where}, config: {error}") from None
        return cls(
            data["env_id"],
            data["policy"],
            config,
            int(data["iterations"]),
            data["env_kwargs"],
            data.get("preset"),
        )


def read_spec(folder: Path) -> RunSpec:
    """The spec of the run in ``folder``."""
    path = folder / CONFIG_FILE
    if not path.is_file():
        raise NNPolicyError(f"{folder} is not a run folder: it has no {CONFIG_FILE}")
    return RunSpec.from_dict(_read_json(path), path)


def _read_json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{path} is not valid JSON ({error}); the file is damaged") from None


def _read_rows(folder: Path, limit: int | None = None) -> list[dict[str, float]]:
    """The rows of ``metrics.jsonl``, checked, up to ``limit`` (all when None).

    Lines past ``limit`` belong to iterations no checkpoint vouches for and are not read; a
    half-written last line (an append that a crash cut short) is left out.
    """
    path = folder / METRICS_JSONL
    if not path.is_file():
        return []
    text = path.read_text()
    lines = [line for line in text.split("\n")[: None if text.endswith("\n") else -1]]
    rows: list[dict[str, float]] = []
    for number, line in enumerate(lines, start=1):
        if limit is not None and len(rows) >= limit:
            break
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError:
            raise NNPolicyError(f"{path} line {number} is not valid JSON") from None
        check_fields(row, METRIC_FIELDS, f"{path} line {number}")
        if row["iteration"] != len(rows) + 1:
            raise NNPolicyError(
                f"{path} line {number} is iteration {row['iteration']}, expected {len(rows) + 1}"
            )
        rows.append(row)
    return rows


def _checkpoint_iterations(folder: Path) -> int | None:
    return saved_iterations(folder / CHECKPOINT)


def read_metrics(folder: Path) -> list[dict[str, float]]:
    """Every finished iteration's metrics: the rows up to the checkpoint, when there is one.

    A row past the checkpoint belongs to an iteration whose checkpoint was never written (the
    run stopped in between); it is recomputed on resume, so it is not reported.
    """
    return _read_rows(folder, _checkpoint_iterations(folder))


CLOCK_COLUMNS = ("wall_time_s",)
"""Metric columns that measure time: the only ones two runs of the same seed may differ in."""


def without_clocks(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """The metric rows without their clock columns, to compare two runs of the same seed."""
    return [{k: v for k, v in row.items() if k not in CLOCK_COLUMNS} for row in rows]


def _jsonl(rows: list[dict[str, float]]) -> str:
    return "".join(json.dumps(row) + "\n" for row in rows)


def _csv_view(rows: list[dict[str, float]]) -> str:
    text = io.StringIO()
    writer = csv.DictWriter(text, fieldnames=METRIC_COLUMNS, lineterminator="\n")
    writer.writeheader()
    writer.writerows(rows)
    return text.getvalue()


def write_metrics(folder: Path, rows: list[dict[str, float]]) -> None:
    """Replace both metrics files with ``rows`` (creation, and cutting back on resume)."""
    write_text_atomic(folder / METRICS_JSONL, _jsonl(rows))
    write_text_atomic(folder / METRICS_CSV, _csv_view(rows))


def has_checkpoint(folder: Path) -> bool:
    """Whether ``folder`` holds a checkpoint (an exported run holds its plain files only)."""
    return (folder / CHECKPOINT).exists()


def is_finished(folder: Path, iterations: int = 0) -> bool:
    """Whether ``folder`` holds a run that did all its iterations, and at least ``iterations``."""
    try:
        spec = read_spec(folder)
        done = _checkpoint_iterations(folder)
    except NNPolicyError:
        return False
    return done is not None and done >= max(spec.iterations, iterations)


def is_run_folder(folder: Path) -> bool:
    """Whether ``folder`` was made by nnpolicy as a run folder (its config says so)."""
    try:
        read_spec(folder)
    except NNPolicyError:
        return False
    return True


def check_out(folder: Path) -> None:
    """Refuse a folder that a run must never be written to or replace.

    The current folder, one above it, the home folder and the root are refused: replacing
    them would take the user's files with them, and an empty or unset ``--out`` names them.
    """
    if str(folder).strip() == "":
        raise NNPolicyError("the run folder is empty; name a folder, e.g. --out runs/reacher")
    target = folder.resolve()
    here = Path.cwd().resolve()
    protected = {Path.home().resolve(), Path(target.anchor)}
    if target in protected or target == here or target in here.parents:
        raise NNPolicyError(
            f"{folder} is the current folder, a folder above it, the home folder or the root; "
            "name a folder of its own for the run, e.g. runs/reacher"
        )
    for parent in [target, *target.parents]:
        if parent.exists() and not parent.is_dir():
            raise NNPolicyError(f"{parent} is a file, so {folder} cannot be a run folder")
    absolute = Path(os.path.abspath(folder))
    for parent in [absolute, *absolute.parents]:
        if parent.is_symlink() and not parent.exists():
            raise NNPolicyError(f"{parent} is a link to nothing; remove it or choose another")


class Run:
    """An open run folder: its spec, its policy, and the lock held while it is written."""

    def __init__(
        self,
        folder: Path,
        spec: RunSpec,
        policy: NNPolicy,
        lock: FolderLock,
        rows: list[dict[str, float]],
    ):
        self.folder, self.spec, self.policy, self._lock = folder, spec, policy, lock
        self._rows = list(rows)  # what metrics.jsonl holds, kept to redraw metrics.csv

    def record(self, metrics: dict[str, float]) -> None:
        """Keep one finished iteration: its metrics row first, then the checkpoint."""
        append_line(self.folder / METRICS_JSONL, json.dumps(metrics))
        self._rows.append(json.loads(json.dumps(metrics)))  # as a reader of the file gets it
        write_text_atomic(self.folder / METRICS_CSV, _csv_view(self._rows))
        self.policy.save(self.folder / CHECKPOINT)

    def close(self) -> None:
        """Let another command write the folder."""
        self._lock.release()

    def __enter__(self) -> Run:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


def open_run(
    folder: Path,
    spec: RunSpec,
    *,
    resume: bool,
    force: bool,
    explicit: Collection[str] = (),
    prepare: Callable[[NNPolicy], None] | None = None,
) -> Run:
    """Create a new run in ``folder`` or reopen the one there, locked until ``close``.

    A folder that already holds files is never touched without ``resume`` (continue it, with
    its own config; ``spec.iterations`` may raise the target) or ``force`` (start again; only
    a run folder can be replaced). ``explicit`` names the settings the caller chose on purpose
    (``env_id``, ``policy``, ``env_kwargs`` or fields of ``NNConfig``): resuming a run whose
    stored value of one of them differs from ``spec``'s is refused, not silently overridden.
    ``prepare`` is given a new run's policy before its first checkpoint (a buffer filled from a
    dataset); a run resumed keeps its own.
    """
    check_out(folder)
    if resume and (folder / CONFIG_FILE).is_file():
        return _reopen(folder, spec, explicit)
    occupied = folder.is_dir() and any(folder.iterdir())
    if occupied and resume:
        raise NNPolicyError(f"{folder} holds files but no run to resume (no {CONFIG_FILE})")
    if occupied and not force:
        raise NNPolicyError(
            f"{folder} already holds files; pass --resume to continue the run there "
            "or --force to replace it"
        )
    if occupied and not is_run_folder(folder):
        raise NNPolicyError(
            f"--force replaces only a run folder made by nnpolicy, and {folder} is not one "
            f"(it has no valid {CONFIG_FILE}); remove its files yourself or choose another"
        )
    return _create(folder, spec, replace_existing=occupied, prepare=prepare)


def _conflicts(stored: RunSpec, asked: RunSpec, explicit: Collection[str]) -> list[str]:
    """The settings named in ``explicit`` whose stored value differs from the asked one."""
    conflicts = []
    for name in ("env_id", "policy", "env_kwargs", "preset"):
        if name in explicit and getattr(stored, name) != getattr(asked, name):
            conflicts.append(f"{name} {getattr(stored, name)!r} (asked: {getattr(asked, name)!r})")
    stored_options, asked_options = stored.config.flat(), asked.config.flat()
    for name, have in stored_options.items():
        want = asked_options[name]
        if name in explicit and have != want:
            conflicts.append(f"{name} {have!r} (asked: {want!r})")
    return conflicts


def _reopen(folder: Path, spec: RunSpec, explicit: Collection[str] = ()) -> Run:
    lock = FolderLock(folder).acquire()
    try:
        stored = read_spec(folder)
        if _checkpoint_iterations(folder) is None:
            raise NNPolicyError(
                f"{folder} has no checkpoint ({CHECKPOINT}/{META_FILE}): the run folder is "
                "damaged; --force starts the run again"
            )
        policy = POLICY_CLASSES[stored.policy].load(folder / CHECKPOINT)
        if policy.env_id != stored.env_id or policy.kind != stored.policy:
            raise NNPolicyError(
                f"{folder}: the checkpoint holds {policy.kind} on {policy.env_id}, but "
                f"{CONFIG_FILE} says {stored.policy} on {stored.env_id}"
            )
        rows = _read_rows(folder, policy.iterations_done)
        if len(rows) < policy.iterations_done:
            raise NNPolicyError(
                f"{folder / METRICS_JSONL} holds {len(rows)} rows but the checkpoint is at "
                f"iteration {policy.iterations_done}: the metrics are damaged"
            )
        conflicts = _conflicts(stored, spec, explicit)
        if conflicts:
            raise NNPolicyError(
                f"{folder} holds a run with {', '.join(conflicts)}; --resume continues it with "
                "its stored settings: leave out what differs, or pass --force to start again"
            )
        # Everything read is sound: from here on the folder may change.
        remove_partials(folder)
        tidy(folder / CHECKPOINT)
        written = (folder / METRICS_JSONL).read_text()
        if written != _jsonl(rows) or not (folder / METRICS_CSV).is_file():
            write_metrics(folder, rows)
        target = max(stored.iterations, spec.iterations)
        if target != stored.iterations:
            stored = dataclasses.replace(stored, iterations=target)
            write_json_atomic(folder / CONFIG_FILE, stored.to_dict())
    except BaseException:
        lock.release()
        raise
    return Run(folder, stored, policy, lock, rows)


def _clean_leftovers(folder: Path) -> None:
    """Remove the hidden siblings that a killed creation or replacement left behind."""
    for mark in (NEW_MARK, OLD_MARK):
        for leftover in folder.parent.glob(f".{folder.name}{mark}*"):
            if leftover.is_dir() and not is_locked(leftover):
                shutil.rmtree(leftover, ignore_errors=True)


def _create(
    folder: Path,
    spec: RunSpec,
    *,
    replace_existing: bool,
    prepare: Callable[[NNPolicy], None] | None = None,
) -> Run:
    policy = POLICY_CLASSES[spec.policy](spec.env_id, spec.config, env_kwargs=spec.env_kwargs)
    if prepare is not None:
        prepare(policy)  # before anything is written: a refusal leaves the folder as it was
    if folder.is_symlink():
        folder = folder.resolve()  # the folder is built beside the link's target, not the link
    old_lock = FolderLock(folder).acquire() if replace_existing else None
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        _clean_leftovers(folder)
        building = folder.parent / f".{folder.name}{NEW_MARK}{os.getpid()}"
        if building.exists():
            shutil.rmtree(building)
        building.mkdir()
        lock = FolderLock(building).acquire()
        try:
            write_json_atomic(building / CONFIG_FILE, spec.to_dict())
            write_metrics(building, [])
            policy.save(building / CHECKPOINT)
            if replace_existing:
                aside = folder.parent / f".{folder.name}{OLD_MARK}{os.getpid()}"
                os.rename(folder, aside)
                os.rename(building, folder)
                sync_folder(folder.parent)
                shutil.rmtree(aside)
            else:
                try:
                    os.rename(building, folder)  # replaces an empty folder, never a full one
                except OSError:
                    shutil.rmtree(building, ignore_errors=True)
                    raise NNPolicyError(
                        f"{folder} was filled by another command meanwhile; "
                        "use --resume or another folder"
                    ) from None
                sync_folder(folder.parent)
        except BaseException:
            lock.release()
            raise
    finally:
        if old_lock is not None:
            old_lock.release()
    lock.folder = folder
    return Run(folder, spec, policy, lock, [])


def continue_training(
    run: Run,
    *,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    on_episodes: Callable[[int], None] | None = None,
    tensorboard_log: str | Path | None = None,
) -> NNPolicy:
    """Run an open run's remaining iterations, saving metrics and checkpoint after each.

    ``tensorboard_log``: a folder that each iteration's metrics are logged in as TensorBoard
    scalars (step = the iteration) once its checkpoint is written (``nnpolicy[tensorboard]``).
    """

    def record(metrics: dict[str, float]) -> None:
        run.record(metrics)
        if on_iteration is not None:
            on_iteration(metrics)

    run.policy.learn(
        max(0, run.spec.iterations - run.policy.iterations_done),
        callback=record,
        on_episodes=on_episodes,
        tensorboard_log=tensorboard_log,
    )
    return run.policy


def train(
    folder: Path,
    spec: RunSpec,
    *,
    resume: bool = False,
    force: bool = False,
    on_iteration: Callable[[dict[str, float]], None] | None = None,
    on_episodes: Callable[[int], None] | None = None,
    tensorboard_log: str | Path | None = None,
) -> NNPolicy:
    """Train the run in ``folder`` up to ``spec.iterations``, checkpointing every iteration.

    ``tensorboard_log``: as ``continue_training``'s.
    """
    with open_run(folder, spec, resume=resume, force=force) as run:
        return continue_training(
            run,
            on_iteration=on_iteration,
            on_episodes=on_episodes,
            tensorboard_log=tensorboard_log,
        )


def append_evaluations(folder: Path, records: list[dict[str, Any]]) -> None:
    """Add evaluation results to the run's ``evaluations.jsonl`` (caller holds the lock)."""
    for record in records:
        append_line(folder / EVALUATIONS_FILE, json.dumps(record))


@contextlib.contextmanager
def locked_run(folder: Path) -> Iterator[Path]:
    """Hold a run folder's lock (for commands that add to a finished run)."""
    read_spec(folder)
    with locked(folder):
        yield folder


@dataclass(frozen=True)
class RunEvaluation:
    """What ``evaluate_run`` measured: one record per sticky level, as ``evaluations.jsonl``
    holds them.
    """

    kind: str
    env_id: str
    episodes: int
    records: list[dict[str, Any]]


def evaluate_run(
    folder: Path, episodes: int = 100, sticky: Sequence[float] = (0.0,)
) -> RunEvaluation:
    """Evaluate the saved policy of the run in ``folder`` on ``episodes`` episodes at each
    ``sticky`` level (the chance of repeating the previous action), and append one record per
    level to its ``evaluations.jsonl``, holding the run's lock meanwhile.
    """
    from nnpolicy.validation import POSITIVE, PROBABILITY, check_value

    check_value(episodes, POSITIVE, "--episodes")
    for level in sticky:
        check_value(level, PROBABILITY, "--sticky")
    with locked_run(folder):
        policy = NNPolicy.load(folder / CHECKPOINT)
        records = []
        for level in sticky:
            result = policy.evaluate(episodes, sticky=level)
            records.append(
                {
                    "sticky": level,
                    "episodes": episodes,
                    "success_rate": result.success_rate,
                    "return_mean": result.return_mean,
                    "action_norm_mean": result.action_norm_mean,
                    "iterations_done": policy.iterations_done,
                }
            )
        append_evaluations(folder, records)
    return RunEvaluation(policy.kind, policy.env_id, episodes, records)


__all__ = [
    "CHECKPOINT",
    "CONFIG_FILE",
    "LOCK_FILE",
    "Run",
    "RunEvaluation",
    "RunSpec",
    "append_evaluations",
    "continue_training",
    "evaluate_run",
    "is_finished",
    "locked_run",
    "open_run",
    "read_metrics",
    "read_spec",
    "train",
]
