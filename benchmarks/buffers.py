"""What the benchmark scripts share: NN-2 buffers of real Half-Cheetah histories, memory, and
the options of the scripts that retrain a committed sweep's runs.

Imported by the scripts beside it (``python benchmarks/<script>.py`` puts this folder on the
path); not part of the library.
"""

from __future__ import annotations

import argparse
import contextlib
import ctypes
import fnmatch
import gc
import json
import os
import sys
import threading
from collections.abc import Callable, Iterable, Iterator
from dataclasses import replace
from pathlib import Path
from typing import Any

import faiss
import numpy as np

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy.analysis.stats import RATE, final_value, mean_ci
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments import backends
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.run_folder import read_metrics, without_clocks
from nnpolicy.index import FlatIndex
from nnpolicy.policies import NN2, NNConfig, NNPolicy, state_histories
from nnpolicy.rollout import streams
from nnpolicy.rollout.episodes import EVALUATE, Episode

CHEETAH = "nnpolicy/SparseHalfCheetah-v0"
EPISODE_STEPS = 200
"""Episode length of the filler episodes: short, so that a buffer fills in many starts."""


def resident_bytes() -> int:
    """Resident memory after handing freed heap pages back to the system."""
    gc.collect()
    ctypes.CDLL("libc.so.6").malloc_trim(0)
    with open("/proc/self/statm") as handle:
        return int(handle.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def random_episodes(policy: NNPolicy, count: int, iteration: int) -> list[Episode]:
    """Uniform random episodes, whatever ``policy`` holds (an empty index acts at random)."""
    saved, policy.index = policy.index, FlatIndex(policy.key_size)
    try:
        return policy.run_episodes(count, EVALUATE, iteration, explore=False)
    finally:
        policy.index = saved


def guided_config(
    config: NNConfig,
    guidance: int | None,
    tolerance: float = 0.0,
    ef: int = 0,
    gap: float = 0.0,
) -> NNConfig:
    """``config`` with the guidance ``--guidance K --guide-tolerance T --guide-ef E --guide-gap
    G`` in place of its own (``guidance`` 0: every step searches; None: the default).
    """
    engine = replace(
        config.engine, guidance=guidance, guide_tolerance=tolerance, guide_ef=ef, guide_gap=gap
    )
    return replace(config, engine=engine)


@contextlib.contextmanager
def guided(
    policy: NNPolicy, guidance: int, tolerance: float, ef: int = 0, gap: float = 0.0
) -> Iterator[list[int]]:
    """``policy`` under successor-guided search (``--guidance K --guide-tolerance T
    --guide-ef E --guide-gap G``).

    Yields a one-element list that counts the queries that guided search sent on to the
    policy's index meanwhile (without guidance every step searches, and none is counted). The
    policy's own configuration and index are put back after.
    """
    config, index = policy.config, policy.index
    policy.config = guided_config(config, guidance, tolerance, ef, gap)
    searched = [0]
    knn, knn_from = index.knn, index.knn_from
    counting = threading.Lock()  # the streams of a batch search side by side

    def counted(queries: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray]:
        with counting:
            searched[0] += len(queries)
        return knn(queries, k)

    def counted_from(
        queries: np.ndarray, k: int, starts: np.ndarray, ef: int
    ) -> tuple[np.ndarray, np.ndarray]:
        with counting:
            searched[0] += len(queries)
        return knn_from(queries, k, starts, ef)

    index.knn = counted  # type: ignore[method-assign]
    index.knn_from = counted_from  # type: ignore[method-assign]
    try:
        yield searched
    finally:
        del index.knn, index.knn_from  # the class's methods again
        policy.config = config


@contextlib.contextmanager
def one_stream() -> Iterator[None]:
    """Collection in one stream whatever the search (``nnpolicy.rollout.streams``), as it ran
    before streams: the reference the streams' gain is measured against.
    """
    count = streams.stream_count
    streams.stream_count = lambda width, releases_lock: 1
    try:
        yield
    finally:
        streams.stream_count = count


def cheetah_nn2(index: str = "auto", guidance: int | None = None) -> NN2:
    """NN-2 on Sparse Half-Cheetah with short episodes, in batches of 100, seed 0 (``guidance``
    0: every step searches the index; None: the default, guided on the graph).
    """
    config = NNConfig().with_options(
        batch_episodes=100, seed=0, max_episode_steps=EPISODE_STEPS, index=index, guidance=guidance
    )
    return NN2(CHEETAH, config)


def fill(policy: NNPolicy, tuples: int, first_iteration: int = 100) -> int:
    """Store random episodes (regardless of success) until ``policy`` holds ``tuples`` steps.

    Returns the next unused iteration number, so that later fills draw other episodes.
    """
    iteration = first_iteration
    while policy.buffer.steps < tuples:
        need = max(1, (tuples - policy.buffer.steps) // EPISODE_STEPS)
        policy.store(random_episodes(policy, min(need, 1000), iteration))
        iteration += 1
    return iteration


def acting_histories(policy: NN2, episodes: int = 5) -> np.ndarray:
    """The state histories NN-2 meets while acting on its buffer (noise off), as float32."""
    acting = policy.run_episodes(episodes, EVALUATE, 998, explore=False)
    histories = [state_histories(e.observations, policy.config.history) for e in acting]
    return np.concatenate(histories).astype(np.float32)


class ExactTally:
    """A check of NN-2's answers: how many of those ``add``-ed (stored rows) are at the exact
    nearest distance of their queries (unweighted histories), within a relative ``tolerance``.

    Safe to call from the streams of a batch: one ``add`` at a time (faiss's BLAS, an OpenMP
    build of OpenBLAS, returns wrong neighbours when two threads call it at once).
    """

    def __init__(self, policy: NNPolicy, tolerance: float):
        self.policy, self.tolerance = policy, tolerance
        self.keys = policy.index_keys(0)
        self.exact = faiss.IndexFlatL2(self.keys.shape[1])
        self.exact.add(self.keys.astype(np.float32))
        self.steps = 0
        """Answers checked."""
        self.at_exact = 0
        """Of those, answers at the exact nearest distance."""
        self._one_at_a_time = threading.Lock()

    def nearest_squared(self, weighted: np.ndarray) -> np.ndarray:
        """The exact nearest squared distance of each weighted query, in float64: faiss's ten
        nearest in float32, then the best of them in float64. Not safe beside another BLAS call
        (``add`` holds the lock).
        """
        _, near = self.exact.search(np.ascontiguousarray(weighted, dtype=np.float32), 10)
        return ((self.keys[near] - weighted[:, None, :]) ** 2).sum(axis=2).min(axis=1)

    def add(self, queries: np.ndarray, answer: np.ndarray) -> None:
        """Check the answers ``answer`` to ``queries`` and count them."""
        weighted = self.policy.weighted(queries)
        with self._one_at_a_time:
            best = self.nearest_squared(weighted)
            found = ((self.keys[answer] - weighted) ** 2).sum(axis=1)
            self.steps += len(queries)
            self.at_exact += int((found <= best * (1 + self.tolerance)).sum())


def show_row(row: dict[str, Any], rows: list[dict[str, Any]], as_json: bool) -> None:
    """Keep ``row`` in ``rows`` and print it at once: on stderr under ``--json`` (whose stdout
    is the one JSON object printed at the end), else on stdout.
    """
    rows.append(row)
    print(json.dumps(row), file=sys.stderr if as_json else sys.stdout, flush=True)


def whole_numbers(
    parser: argparse.ArgumentParser, option: str, text: str, least: int, most: int | None = None
) -> list[int]:
    """The numbers of ``option``'s comma-separated ``text``, sorted; a one-line refusal unless
    each is a whole number from ``least`` (to ``most``).
    """
    try:
        numbers = sorted(int(number) for number in text.split(","))
    except ValueError:
        parser.error(f"{option} takes whole numbers separated by commas, got {text!r}")
    if numbers[0] < least or (most is not None and numbers[-1] > most):
        parser.error(
            f"{option}: each number from {least:,}" + ("" if most is None else f" to {most:,}")
        )
    return numbers


def whole_number(
    parser: argparse.ArgumentParser, option: str, text: str, least: int, most: int | None = None
) -> int:
    """The one whole number of ``option``'s ``text``; a one-line refusal unless it is one
    number, from ``least`` (to ``most``).
    """
    numbers = whole_numbers(parser, option, text, least, most)
    if len(numbers) != 1:
        parser.error(f"{option} takes one whole number, got {text!r}")
    return numbers[0]


def rerun_parser(doc: str, runs: str) -> argparse.ArgumentParser:
    """The options of a script that retrains runs of a committed sweep (``--runs`` default
    ``runs``) into a folder of its own, on a local pool.
    """
    parser = argparse.ArgumentParser(
        description=doc.splitlines()[0], formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--out", type=Path, required=True, help="folder for the runs")
    parser.add_argument("--sweep", type=Path, default=Path("docs/results/paper"))
    parser.add_argument("--runs", default=runs, help="shell patterns over run names")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    return parser


def fig2_nn2_runs(sweep: Path, patterns: list[str], index: str) -> list[RunRequest]:
    """The Fig. 2 NN-2 runs of a committed sweep (its ``plan.json``) on ``--index index`` whose
    names match one of the shell ``patterns``.
    """
    chosen = [
        r
        for r in backends.read_plan(sweep / "plan.json")
        if r.experiment == "fig2"
        and r.policy == "nn2"
        and r.config.engine.index == index
        and any(fnmatch.fnmatch(r.name, p) for p in patterns)
    ]
    if not chosen:
        raise NNPolicyError(f"no Fig. 2 NN-2 run on --index {index} in {sweep} matches --runs")
    return chosen


def train_ways(
    items: list[tuple[RunRequest, str]],
    out: Path,
    workers: int,
    train: Callable[[RunRequest, str, str], str] | None = None,
) -> None:
    """Train each (request, way) into ``out/<way>/<run>`` on a local pool of ``workers``,
    skipping those done, with ``train(request, folder, way)`` (a module-level function; default
    ``backends.execute(request, folder)``). Each run is reported on stderr when done.
    """

    def folder(item: tuple[RunRequest, str]) -> Path:
        return out / item[1] / item[0].name

    def arguments(item: tuple[RunRequest, str]) -> tuple[Any, ...]:
        return (item[0], str(folder(item))) + ((item[1],) if train else ())

    backends.schedule(
        items,
        train or backends.execute,
        arguments,
        done=lambda item: backends.is_done(item[0], folder(item)),
        workers=workers,
        on_done=lambda item: print(f"done {item[1]}/{item[0].name}", file=sys.stderr),
    )


def retrained_by_variant(
    requests: list[RunRequest], out: Path, kinds: Iterable[str]
) -> Iterator[tuple[str, list[RunRequest], dict[str, Any]]]:
    """Per variant (``task/variant``) of the retrained ``requests``: its requests, and for each
    way trained (``out/<kind>/<run>``) its runs' metrics (``rows``), final success (``finals``)
    and summed wall time (``seconds``), by kind.
    """
    variants: dict[str, list[RunRequest]] = {}
    for request in requests:
        variants.setdefault(f"{request.task}/{request.variant}", []).append(request)
    for name, group in variants.items():
        rows = {kind: [read_metrics(out / kind / r.name) for r in group] for kind in kinds}
        yield (
            name,
            group,
            {
                "rows": rows,
                "finals": {
                    kind: [final_value(run, "eval_success_rate") for run in runs]
                    for kind, runs in rows.items()
                },
                "seconds": {
                    kind: sum(row["wall_time_s"] for run in runs for row in run)
                    for kind, runs in rows.items()
                },
            },
        )


def largest_differences(
    runs: list[list[dict[str, float]]], committed: list[list[dict[str, float]]]
) -> dict[str, float]:
    """Per metric column, the largest difference between a rerun and its committed run, over
    every iteration and seed (only the columns that differ somewhere).
    """
    largest: dict[str, float] = {}
    for run, original in zip(runs, committed, strict=True):
        for row, old in zip(without_clocks(run), without_clocks(original), strict=True):
            for column, value in row.items():
                gap = abs(value - old[column])
                if gap > largest.get(column, 0.0):
                    largest[column] = gap
    return largest


def compared(
    base: str,
    other: str,
    retrained: dict[str, Any],
    committed: list[list[dict[str, float]]],
    checked: str | None = None,
) -> dict[str, Any]:
    """Two ways of one variant (``retrained_by_variant``'s numbers), the ``checked`` one (default
    ``base``) also against the ``committed`` runs: each way's final success with its 95%
    t-interval, ``other`` minus ``base`` paired by seed, their summed wall times and its ratio,
    and whether ``checked`` reproduced the committed runs (wall time aside; if not, the largest
    difference per metric column).
    """
    finals, seconds, rows = retrained["finals"], retrained["seconds"], retrained["rows"]
    checked = checked or base
    return {
        f"{base}_success": mean_ci(finals[base], bounds=RATE),
        f"{other}_success": mean_ci(finals[other], bounds=RATE),
        f"{other}_minus_{base}": mean_ci(np.subtract(finals[other], finals[base])),
        f"{base}_wall_s": seconds[base],
        f"{other}_wall_s": seconds[other],
        f"{other}_over_{base}_wall": seconds[other] / seconds[base],
        "committed_way": checked,
        f"{checked}_matches_committed": all(
            without_clocks(a) == without_clocks(c)
            for a, c in zip(rows[checked], committed, strict=True)
        ),
        f"{checked}_largest_differences_from_committed": largest_differences(
            rows[checked], committed
        ),
    }


def print_compared(
    summary: dict[str, Any], base: str, other: str, sweep: Path, as_json: bool
) -> None:
    """``summary`` (per variant, ``compared``'s keys among them) as one JSON object, or a line
    per variant.
    """
    if as_json:
        print(json.dumps({"sweep": str(sweep), "variants": summary}, indent=1))
        return
    for name, row in summary.items():
        diff = row[f"{other}_minus_{base}"]
        way = row["committed_way"]
        print(
            f"{name}: {base} {row[f'{base}_success'][0]:.3f}, {other} "
            f"{row[f'{other}_success'][0]:.3f}, {other} - {base} {diff[0]:+.3f} "
            f"[{diff[1]:+.3f}, {diff[2]:+.3f}]; wall {row[f'{base}_wall_s']:.0f} s / "
            f"{row[f'{other}_wall_s']:.0f} s ({row[f'{other}_over_{base}_wall']:.2f}); "
            f"committed reproduced by {way}: {row[f'{way}_matches_committed']}"
        )


def add_guidance_options(parser: argparse.ArgumentParser, guidance_help: str) -> None:
    """``--guidance K --guide-tolerance T --guide-ef E --guide-gap G``, as ``nnpolicy train``
    takes them.
    """
    parser.add_argument("--guidance", type=int, default=0, help=guidance_help)
    parser.add_argument("--guide-tolerance", type=float, default=0.1, help="T (default 0.1)")
    parser.add_argument("--guide-ef", type=int, default=0, help="E (default 0: from the top)")
    parser.add_argument("--guide-gap", type=float, default=0.0, help="G (default 0: no gap test)")


def check_guidance(parser: argparse.ArgumentParser, args: argparse.Namespace) -> None:
    """Refuse, in one line and in ``nnpolicy train``'s words, a guidance setting that a run's
    config would refuse (``NNConfig`` holds the rules).
    """
    try:
        NNConfig().with_options(
            guidance=args.guidance,
            guide_tolerance=args.guide_tolerance,
            guide_ef=args.guide_ef,
            guide_gap=args.guide_gap,
        )
    except NNPolicyError as refused:
        parser.error(str(refused))
