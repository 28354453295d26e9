"""One scheduler for every sweep's runs: in a local process pool, or on Ray.

Runs are independent and each writes its own folder, so a sweep that is stopped and started
again skips the finished runs and resumes the others from their last checkpoint.
"""

from __future__ import annotations

import json
import os
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from multiprocessing import get_context
from pathlib import Path
from typing import Any, TypeVar

from nnpolicy import threads
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.paper_runs import RunRequest
from nnpolicy.experiments.parametric import read_result, train_ppo
from nnpolicy.experiments.run_folder import (
    CHECKPOINT,
    continue_training,
    has_checkpoint,
    is_finished,
    open_run,
    read_metrics,
)
from nnpolicy.files import remove, write_json_atomic, write_text_atomic
from nnpolicy.index import make_index
from nnpolicy.policies import NNConfig, NNPolicy
from nnpolicy.validation import Field, check_value

BACKENDS = ("local", "ray")
STICKY_FILE = "sticky.json"
SEARCH_FILE = "search.json"
T = TypeVar("T")


def limit_threads() -> None:
    """One thread per run: runs already fill the cores side by side."""
    os.environ[threads.FIXED] = "1"
    threads.apply(1)


def is_done(request: RunRequest, folder: Path, *, checkpoint: bool = True) -> bool:
    """Whether the run's folder holds everything the request asks for.

    A run with a checkpoint is judged by it; one without (an exported run: configs and metrics
    only) by its metrics rows, so that a sweep started on an exported folder runs only what is
    missing from it. ``checkpoint=False`` judges by the plain files alone even when a
    checkpoint is there.
    """
    if request.policy == "ppo":
        return read_result(folder) is not None
    if request.sticky and not (folder / STICKY_FILE).is_file():
        return False
    if request.search_check and not (folder / SEARCH_FILE).is_file():
        return False
    if checkpoint and has_checkpoint(folder):
        return is_finished(folder, request.iterations)
    return folder.is_dir() and len(read_metrics(folder)) >= request.iterations


def execute(request: RunRequest, folder: str) -> str:
    """Do one request (in a worker): train, and evaluate with sticky actions when asked."""
    limit_threads()
    path = Path(folder)
    if is_done(request, path):
        return request.name
    if request.policy == "ppo":
        train_ppo(
            request.env_id,
            request.env_kwargs,
            request.ppo_steps,
            request.seed,
            request.config.eval_episodes,
            path,
        )
        return request.name
    spec = request.spec()
    resume = (path / "config.json").is_file()
    with open_run(path, spec, resume=resume, force=False) as run:
        if run.policy.iterations_done < run.spec.iterations:
            # they judged a policy that is about to learn more
            remove(path / STICKY_FILE)
            remove(path / SEARCH_FILE)
        policy = continue_training(run)
        if request.search_check and not (path / SEARCH_FILE).is_file():
            write_json_atomic(path / SEARCH_FILE, compare_search(path, request.config))
        if request.sticky:
            # the saved policy, as a user would evaluate it, not the live one
            policy = NNPolicy.load(path / CHECKPOINT)
            records = []
            for probability in request.sticky:
                result = policy.evaluate(request.sticky_episodes, sticky=probability)
                records.append(
                    {
                        "sticky": probability,
                        "success_rate": result.success_rate,
                        "return_mean": result.return_mean,
                        "episodes": request.sticky_episodes,
                    }
                )
            write_json_atomic(path / STICKY_FILE, records)
    return request.name


def compare_search(folder: Path, config: NNConfig) -> dict[str, Any]:
    """The saved policy's evaluation with its own index and with exact search over its keys.

    Both evaluate the same episodes (``evaluate``'s), so any difference is the search's.
    """
    policy = NNPolicy.load(folder / CHECKPOINT)
    own = policy.index.describe()
    approximate = policy.evaluate(config.eval_episodes)
    policy.index = make_index("exact", policy.key_size)
    policy.rebuild_index()
    exact = policy.evaluate(config.eval_episodes)
    return {
        "episodes": config.eval_episodes,
        "keys": len(policy.index),
        "index": own,
        "approximate": {
            "success_rate": approximate.success_rate,
            "return_mean": approximate.return_mean,
        },
        "exact": {"success_rate": exact.success_rate, "return_mean": exact.return_mean},
    }


def check_workers(workers: int, backend: str) -> None:
    """Refuse a backend or a worker count that cannot run a sweep."""
    if backend not in BACKENDS:
        raise NNPolicyError(f"unknown backend {backend!r}; choose local or ray")
    check_value(workers, Field("int", minimum=1, maximum=1024), "--workers")


def run_requests(
    requests: Sequence[RunRequest],
    runs_root: Path,
    *,
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    on_start: Callable[[RunRequest], None] | None = None,
    on_done: Callable[[RunRequest], None] | None = None,
) -> None:
    """Run every request not yet done, ``workers`` at a time (see ``schedule``)."""
    schedule(
        requests,
        execute,
        lambda request: (request, str(runs_root / request.name)),
        done=lambda request: is_done(request, runs_root / request.name),
        workers=workers,
        backend=backend,
        ray_address=ray_address,
        on_start=on_start,
        on_done=on_done,
    )


def schedule(
    items: Sequence[T],
    work: Callable[..., Any],
    arguments: Callable[[T], tuple[Any, ...]],
    *,
    done: Callable[[T], bool],
    workers: int = 2,
    backend: str = "local",
    ray_address: str | None = None,
    in_process: bool = False,
    on_start: Callable[[T], None] | None = None,
    on_done: Callable[[T], None] | None = None,
) -> None:
    """Call ``work(*arguments(item))`` for every item not yet ``done``, ``workers`` at a time.

    Every sweep runs through here: ``nnpolicy reproduce`` (the paper's runs and the beyond
    comparisons), ``nnpolicy ablate`` and ``nnpolicy probe``. ``work`` must be a module-level
    function, since it is sent to spawned processes (``backend`` local) or to Ray workers
    (ray, at ``ray_address`` or on a cluster started here). An item already done is reported
    to ``on_done`` and not run. ``in_process``: with one worker, or only one item left, call
    ``work`` in this process instead of starting a pool. A failed item stops the sweep with its
    own error.
    """
    check_workers(workers, backend)
    pending = []
    for item in items:
        if done(item):
            if on_done is not None:
                on_done(item)
        else:
            pending.append(item)
    if not pending:
        return
    if in_process and (workers == 1 or len(pending) == 1):
        for item in pending:
            if on_start is not None:
                on_start(item)
            work(*arguments(item))
            if on_done is not None:
                on_done(item)
        return
    if backend == "ray":
        _run_on_ray(pending, work, arguments, workers, ray_address, on_start, on_done)
        return
    with ProcessPoolExecutor(
        max_workers=workers,
        mp_context=get_context("spawn"),
        initializer=_end_with,
        initargs=(os.getpid(),),
    ) as pool:

        def wait_local(handles: list[Any]) -> list[Any]:
            finished, _ = wait(handles, return_when=FIRST_COMPLETED)
            for future in finished:
                future.result()  # a failed run stops the sweep with its own error
            return list(finished)

        _keep_running(
            pending,
            workers,
            lambda item: pool.submit(work, *arguments(item)),
            wait_local,
            on_start,
            on_done,
        )


def _end_with(sweep: int) -> None:
    """Pool initializer: end this worker once the sweep's process ``sweep`` is gone.

    A sweep killed by a signal it cannot handle leaves its workers running their runs, holding
    those runs' folders, which a restarted sweep would then find in use.
    """

    def watch() -> None:
        while os.getppid() == sweep:
            time.sleep(1.0)
        os._exit(1)  # the run folder's atomic writes leave it resumable

    threading.Thread(target=watch, name="end-with-sweep", daemon=True).start()


def _keep_running(
    pending: list[T],
    workers: int,
    submit: Callable[[T], Any],
    wait_some: Callable[[list[Any]], list[Any]],
    on_start: Callable[[T], None] | None,
    on_done: Callable[[T], None] | None,
) -> None:
    """Keep ``workers`` items in flight until every one is done, whatever runs them.

    ``submit`` starts one item and returns its handle; ``wait_some`` blocks until at least one
    of the handles finishes, raises a failed item's error, and returns the finished handles.
    """
    running: dict[Any, T] = {}
    queue = list(pending)
    while queue or running:
        while queue and len(running) < workers:
            item = queue.pop(0)
            running[submit(item)] = item
            if on_start is not None:
                on_start(item)
        for handle in wait_some(list(running)):
            item = running.pop(handle)
            if on_done is not None:
                on_done(item)


def _run_on_ray(
    pending: list[T],
    work: Callable[..., Any],
    arguments: Callable[[T], tuple[Any, ...]],
    workers: int,
    address: str | None,
    on_start: Callable[[T], None] | None,
    on_done: Callable[[T], None] | None,
) -> None:
    try:
        import ray
    except ImportError:
        raise NNPolicyError("the ray backend needs Ray: pip install 'nnpolicy[ray]'") from None
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False)
    remote = ray.remote(num_cpus=1)(work)

    def wait_ray(refs: list[Any]) -> list[Any]:
        ready, _ = ray.wait(refs, num_returns=1)
        ray.get(ready)  # a failed run stops the sweep with its own error
        return list(ready)

    try:
        _keep_running(
            pending,
            workers,
            lambda item: remote.remote(*arguments(item)),
            wait_ray,
            on_start,
            on_done,
        )
    finally:
        if started_here:
            ray.shutdown()


def request_record(request: RunRequest) -> dict[str, Any]:
    """A request as plain data (written into the sweep's plan file)."""
    return {
        "name": request.name,
        "experiment": request.experiment,
        "task": request.task,
        "variant": request.variant,
        "seed": request.seed,
        "env_id": request.env_id,
        "policy": request.policy,
        "iterations": request.iterations,
        "ppo_steps": request.ppo_steps,
        "sticky": list(request.sticky),
        "env_kwargs": request.env_kwargs,
        "config": request.config.to_dict(),
        "search_check": request.search_check,
    }


def request_from_record(record: dict[str, Any]) -> RunRequest:
    """Rebuild a request from ``request_record`` output (``plan.json``)."""
    from nnpolicy.policies import NNConfig

    try:
        return RunRequest(
            name=record["name"],
            experiment=record["experiment"],
            task=record["task"],
            variant=record["variant"],
            seed=int(record["seed"]),
            env_id=record["env_id"],
            policy=record["policy"],
            config=NNConfig.from_dict(record["config"]),
            iterations=int(record["iterations"]),
            env_kwargs=dict(record["env_kwargs"]),
            sticky=tuple(record["sticky"]),
            ppo_steps=int(record["ppo_steps"]),
            search_check=bool(record.get("search_check", False)),
        )
    except (KeyError, TypeError, ValueError) as error:
        raise NNPolicyError(f"a plan entry lacks or mangles {error}") from None


def read_plan(path: Path) -> list[RunRequest]:
    """The requests of a sweep, from its ``plan.json``."""
    if not path.is_file():
        raise NNPolicyError(f"{path.parent} is not a sweep folder: it has no {path.name}")
    try:
        records = json.loads(path.read_text())
    except json.JSONDecodeError as error:
        raise NNPolicyError(f"{path} is not valid JSON ({error})") from None
    if not isinstance(records, list):
        raise NNPolicyError(f"{path} must hold a list of runs")
    return [request_from_record(record) for record in records]


def write_plan(requests: Sequence[RunRequest], path: Path) -> None:
    """Record what the sweep runs, for the report and for people."""
    write_text_atomic(path, json.dumps([request_record(r) for r in requests], indent=1) + "\n")
