"""The sweep of the paper's experiments: running it in parallel, and exporting its plain results.

Nothing here writes the report: that is ``nnpolicy.analysis``'s, and
``nnpolicy.reproduction`` composes the two (``reproduce``, ``export``).
"""

from __future__ import annotations

import dataclasses
import fnmatch
import json
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path

from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import provenance
from nnpolicy.experiments.backends import (
    check_workers,
    is_done,
    request_from_record,
    request_record,
    run_requests,
    write_plan,
)
from nnpolicy.experiments.export import LIGHT_FILES, PlainFiles, export_folder
from nnpolicy.experiments.paper_runs import (
    EXPERIMENTS,
    FULL,
    PAPER_EXPERIMENTS,
    QUICK,
    RunRequest,
    Scale,
    check_experiments,
    paper_suite,
)
from nnpolicy.experiments.run_folder import (
    check_out,
)
from nnpolicy.experiments.thresholds import RETURNS_FILE, with_measured_thresholds
from nnpolicy.files import locked, write_json_atomic

PLAN_FILE = "plan.json"
TRAINING_FIELDS = ("env_id", "policy", "ppo_steps", "env_kwargs", "config")
"""What makes a run another run. Not its iterations: an iteration's episodes depend only on the
seed and their place, so asking for more iterations continues a run, and fewer reads its start."""


def check_compatible(
    folder: Path,
    requests: list[RunRequest],
    force: bool,
    selected: list[RunRequest] | None = None,
) -> None:
    """Refuse to mix a new sweep into a folder whose runs were made with other settings.

    ``force`` discards those runs so that they are made again; with ``selected`` (the runs that
    will be made) a run with other settings outside it is refused even then, since it would be
    discarded and not made again.
    """
    path = folder / PLAN_FILE
    if not path.is_file():
        return
    try:
        # through the request type, so that a setting added since reads as its default
        old = {
            r["name"]: request_record(request_from_record(r)) for r in json.loads(path.read_text())
        }
    except (json.JSONDecodeError, KeyError, TypeError, NNPolicyError):
        raise NNPolicyError(f"{path} is damaged; remove it or use another --out") from None
    clashes = [
        request.name
        for request in requests
        if request.name in old
        and any(
            old[request.name].get(key) != request_record(request)[key] for key in TRAINING_FIELDS
        )
    ]
    chosen = {r.name for r in (selected if selected is not None else requests)}
    left = [name for name in clashes if name not in chosen]
    if left:
        raise NNPolicyError(
            f"{folder} holds {len(left)} runs made with other settings that --runs does not "
            f"name (e.g. {left[0]}); name them in --runs too, or use another --out"
        )
    if clashes and not force:
        raise NNPolicyError(
            f"{folder} holds a sweep made with other settings ({len(clashes)} runs differ, e.g. "
            f"{clashes[0]}); use another --out, or --force to discard those runs"
        )
    for name in clashes:
        shutil.rmtree(folder / "runs" / name, ignore_errors=True)


@dataclass(frozen=True)
class SweepOptions:
    """What a sweep runs and how: ``run_sweep``'s options, the flags of ``nnpolicy reproduce``."""

    quick: bool = False
    """The quick scale (``QUICK``) rather than the full one (``FULL``)."""
    seeds: int | None = None
    """Seeds per setting, in place of the scale's."""
    only: tuple[str, ...] = PAPER_EXPERIMENTS
    """The experiments to run (some of ``EXPERIMENTS``)."""
    workers: int = 2
    """Runs at a time."""
    backend: str = "local"
    """``local`` (a process pool) or ``ray``."""
    ray_address: str | None = None
    """The Ray cluster to join."""
    command: str = "nnpolicy reproduce"
    """The command line the sweep records (``sweep.json``) and its report names."""
    scale: Scale | None = None
    """A custom scale, in place of ``quick``'s choice."""
    force: bool = False
    """Discard the runs in the folder made with other settings, so that they are made again."""
    runs: Sequence[str] = ()
    """Shell patterns over run names (``fig2/SparseHalfCheetah/nn2*``): only the runs they match
    are run; the plan and the report still cover the whole sweep, so the others are reported
    from the files already there (missing ones as missing)."""
    on_plan: Callable[[list[RunRequest]], None] | None = None
    """Called with the runs to be made, once planned."""
    on_start: Callable[[RunRequest], None] | None = None
    """Called as each run starts."""
    on_done: Callable[[RunRequest], None] | None = None
    """Called as each run finishes."""


def run_sweep(
    out: Path,
    options: SweepOptions = SweepOptions(),
    then: Callable[[Path], Path] | None = None,
) -> Path:
    """Run every run the chosen experiments need (skipping finished ones) into ``out``, as
    ``options`` says (``SweepOptions``).

    Returns ``then(out)``, called while the sweep's lock is still held so that no other
    command changes the runs in between (the report's writer, in ``nnpolicy.reproduction``),
    or ``out`` without it.
    """
    quick, seeds, only, scale, runs = (
        options.quick,
        options.seeds,
        options.only,
        options.scale,
        options.runs,
    )
    workers, backend, command = options.workers, options.backend, options.command
    chosen = scale or (QUICK if quick else FULL)
    if seeds is not None:
        if seeds < 1:
            raise NNPolicyError(f"--seeds must be >= 1, got {seeds}")
        chosen = dataclasses.replace(chosen, seeds=seeds)
    check_workers(workers, backend)
    if not only:
        raise NNPolicyError(f"no experiment chosen; --only takes some of {', '.join(EXPERIMENTS)}")
    check_experiments(only)
    if "fig3" in only and chosen.ppo_steps:
        from nnpolicy.experiments.parametric import require_baselines

        require_baselines()
    check_sweep_out(out)
    if runs and not ("fig4" in only and chosen.tau_quantiles):
        select_runs(paper_suite(chosen, only), runs)  # a bad pattern, refused before any file
    out.mkdir(parents=True, exist_ok=True)
    with locked(out):
        chosen = with_measured_thresholds(out, chosen, only)
        requests = paper_suite(chosen, only)
        selected = select_runs(requests, runs)
        check_compatible(out, requests, options.force, selected)
        write_plan(requests, out / PLAN_FILE)
        if options.on_plan is not None:
            options.on_plan(selected)
        run_requests(
            selected,
            out / "runs",
            workers=workers,
            backend=backend,
            ray_address=options.ray_address,
            on_start=options.on_start,
            on_done=options.on_done,
        )
        name = "custom" if scale is not None else ("quick" if quick else "full")
        write_json_atomic(
            out / "sweep.json",
            {
                "command": _recorded(out, command, runs),
                "scale": name,
                "machine": provenance.machine(),
                "versions": provenance.versions(),
            },
        )
        return then(out) if then is not None else out


def _recorded(out: Path, command: str, runs: Sequence[str]) -> str:
    """The command line that made the sweep: a run of chosen runs follows the one before it.

    Without ``runs`` a command makes (or finishes) the whole sweep and replaces the record.
    """
    try:
        before = json.loads((out / "sweep.json").read_text()).get("command")
    except (OSError, json.JSONDecodeError, AttributeError):
        before = None
    if not runs or not isinstance(before, str):
        return command
    if before.endswith(command):  # the same command again (finishing or extending its runs)
        return before
    return f"{before} && {command}"


def select_runs(requests: list[RunRequest], patterns: Sequence[str]) -> list[RunRequest]:
    """The requests whose names match one of ``patterns`` (all of them when there are none).

    A pattern that matches no run is refused with an example of the names there are.
    """
    if not patterns:
        return requests
    unmatched = [p for p in patterns if not any(fnmatch.fnmatchcase(r.name, p) for r in requests)]
    if unmatched:
        raise NNPolicyError(
            f"--runs {unmatched[0]!r} matches no run of this sweep; names look like "
            f"{requests[0].name!r} (experiment/task/variant/seed, shell patterns allowed)"
        )
    return [r for r in requests if any(fnmatch.fnmatchcase(r.name, p) for p in patterns)]


def check_sweep_out(folder: Path) -> None:
    """Refuse a sweep folder that is a file, the current folder or one above it."""
    if folder.exists() and not folder.is_dir():
        raise NNPolicyError(f"{folder} exists and is not a folder")
    check_out(folder)


SWEEP_FILES = PlainFiles(
    files=(PLAN_FILE, "sweep.json", RETURNS_FILE, "figures/frames_*.png"),
    run_files=LIGHT_FILES,
    folders=("figures",),
)
"""A sweep's plain results: what its report is computed from, and the frame strips (which
need the checkpoints) as pictures."""


def export_runs(sweep: Path, target: Path, then: Callable[[Path], Path] | None = None) -> Path:
    """Copy a sweep's plain results (``SWEEP_FILES``, not its checkpoints) to ``target``.

    What is copied is all the report is computed from, so the copy can be committed and its
    report rebuilt anywhere with ``nnpolicy report TARGET``; the frame strips, which need the
    checkpoints, are copied as pictures. Returns ``then(target)``, called while ``target`` is
    still locked, or ``target`` without it.
    """
    from nnpolicy.experiments.backends import read_plan

    requests = read_plan(sweep / PLAN_FILE)

    def check() -> None:
        check_sweep_out(target)
        if not any(is_done(r, sweep / "runs" / r.name, checkpoint=False) for r in requests):
            raise NNPolicyError(f"{sweep} holds no finished run; there is nothing to export")

    return export_folder(
        sweep,
        target,
        SWEEP_FILES,
        then if then is not None else lambda folder: folder,
        runs=[f"runs/{r.name}" for r in requests],
        what="the sweep",
        check=check,
    )
