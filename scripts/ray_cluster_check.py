"""A sweep on a real two-node Ray cluster, one node killed mid-sweep, against the local pool.

Usage: python scripts/ray_cluster_check.py --out FOLDER [--port 6390]

1. ``ray start --head`` (one CPU) and a second node joining it (``ray start --address ...
   --block``, one CPU, in a process group of its own), as two machines would run them;
2. ``nnpolicy reproduce --only fig2 --backend ray --ray-address ...`` on a small sweep; once
   runs have written iterations, the second node is killed (SIGKILL to its whole process
   group: its raylet and every worker on it);
3. the same sweep with the local process pool, in another folder;
4. every run's metrics compared, row by row, all columns but the wall time.
Prints one JSON object (runs, identical, when the node was killed, what the sweep said) and
exits 1 unless the Ray sweep finished and matched the local one. The cluster is stopped at the
end (``ray stop``), so run it where no other Ray cluster is wanted.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

from nnpolicy.experiments.run_folder import without_clocks

SCALE = {
    "seeds": 2,
    "iterations": {
        "SparseReacher": 4,
        "SparseHalfCheetah": 2,
        "SparseCartpoleSwingup": 2,
        "SparseDoublePendulum": 2,
        "SparseMountainCar": 2,
    },
    "train_episodes": 20,
    "eval_episodes": 20,
}
KILL_AFTER_ROWS = 3
"""Metric rows written across the sweep before the second node is killed."""


def ray_command() -> list[str]:
    """The ``ray`` command of this environment."""
    return [str(Path(sys.executable).with_name("ray"))]


def reproduce(out: Path, scale: Path, *extra: str) -> subprocess.Popen[bytes]:
    """Start the small sweep into ``out``."""
    command = [sys.executable, "-m", "nnpolicy.cli", "reproduce", "--out", str(out)]
    command += ["--only", "fig2", "--scale", str(scale), "--workers", "2", *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.STDOUT)


def metric_rows(root: Path) -> dict[str, list[dict[str, Any]]]:
    """Every run's metric rows under a sweep folder, by run.

    Runs still being built (hidden sibling folders, renamed into place when whole) are left
    out: while the sweep goes on, one may be renamed between the listing and the reading.
    """
    rows = {}
    for path in sorted(root.glob("runs/**/metrics.jsonl")):
        name = path.parent.relative_to(root)
        if any(part.startswith(".") for part in name.parts):
            continue
        try:
            lines = path.read_text().splitlines()
        except FileNotFoundError:  # a run folder replaced while it was listed
            continue
        rows[str(name)] = [json.loads(line) for line in lines if line]
    return rows


def rows_written(root: Path) -> int:
    """Finished metric lines under a sweep folder so far, counted while runs write them."""
    count = 0
    for path in root.glob("runs/**/metrics.jsonl"):
        try:
            count += path.read_bytes().count(b"\n")  # a line still being appended has none yet
        except FileNotFoundError:  # a folder being built was renamed into place meanwhile
            continue
    return count


def round_trip(address: str, calls: int = 200) -> dict[str, float]:
    """Milliseconds for one actor call that takes a batch of queries and answers their rows.

    The payload is what a sharded buffer's query would carry: 100 state histories of 68 float32
    numbers out, a distance and a row per query back.
    """
    import numpy as np
    import ray

    ray.init(address=address, log_to_driver=False)
    try:

        @ray.remote(num_cpus=0)
        class Shard:
            def nearest(self, queries: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
                return np.zeros(len(queries), np.float32), np.zeros(len(queries), np.int64)

        shard = Shard.remote()  # type: ignore[attr-defined]
        queries = np.zeros((100, 68), np.float32)
        ray.get(shard.nearest.remote(queries))
        started = time.perf_counter()
        for _ in range(calls):
            ray.get(shard.nearest.remote(queries))
        return {"actor_round_trip_ms": round(1000 * (time.perf_counter() - started) / calls, 3)}
    finally:
        ray.shutdown()


def main() -> None:
    """Run the check; exit 1 unless it held."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--port", type=int, default=6390)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    scale = args.out / "scale.json"
    scale.write_text(json.dumps(SCALE))
    address = f"127.0.0.1:{args.port}"
    env = dict(os.environ, RAY_USAGE_STATS_ENABLED="0")
    result: dict[str, Any] = {"address": address}
    head = [*ray_command(), "start", "--head", f"--port={args.port}", "--num-cpus=1"]
    subprocess.run([*head, "--include-dashboard=false"], check=True, env=env, capture_output=True)
    node = subprocess.Popen(
        [*ray_command(), "start", f"--address={address}", "--num-cpus=1", "--block"],
        env=env,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
        start_new_session=True,
    )
    try:
        time.sleep(5)  # the second node registers with the head
        result.update(round_trip(address))
        started = time.perf_counter()
        sweep = reproduce(args.out / "ray", scale, "--backend", "ray", "--ray-address", address)
        while sweep.poll() is None:
            written = rows_written(args.out / "ray")
            if written >= KILL_AFTER_ROWS and "node_killed_after_s" not in result:
                os.killpg(node.pid, signal.SIGKILL)
                result["node_killed_after_s"] = round(time.perf_counter() - started, 1)
                result["rows_written_when_killed"] = written
            time.sleep(0.5)
        output = sweep.stdout.read().decode() if sweep.stdout else ""
        result["ray_exit_code"] = sweep.returncode
        result["ray_wall_s"] = round(time.perf_counter() - started, 1)
        result["ray_output_tail"] = output[-600:]
    finally:
        if node.poll() is None:
            os.killpg(node.pid, signal.SIGKILL)
        subprocess.run([*ray_command(), "stop", "--force"], env=env, capture_output=True)
    started = time.perf_counter()
    local = reproduce(args.out / "local", scale)
    local.communicate()
    result["local_exit_code"] = local.returncode
    result["local_wall_s"] = round(time.perf_counter() - started, 1)
    on_ray, on_pool = metric_rows(args.out / "ray"), metric_rows(args.out / "local")
    result["runs"] = len(on_pool)
    # a creation killed with its node leaves a hidden folder that the retry's creation removes
    result["unfinished_folders"] = [
        str(path.relative_to(args.out))
        for path in sorted(args.out.glob("*/runs/**/.*"))
        if path.is_dir()
    ]
    result["identical"] = sorted(on_ray) == sorted(on_pool) and all(
        without_clocks(on_ray[name]) == without_clocks(on_pool[name]) for name in on_pool
    )
    result["differing_runs"] = [
        name
        for name in on_pool
        if without_clocks(on_ray.get(name, [])) != without_clocks(on_pool[name])
    ]
    print(json.dumps(result, indent=1))
    ok = result["ray_exit_code"] == 0 and result["local_exit_code"] == 0 and result["identical"]
    sys.exit(0 if ok and "node_killed_after_s" in result else 1)


if __name__ == "__main__":
    main()
