"""GymnasiumBatch against Gymnasium's SyncVectorEnv, on the tasks that step through Gymnasium.

Usage: python benchmarks/gymnasium_batch.py [--repeats 3] [--json]

For each task, a batch of 10 episodes with seeded resets and uniform random actions runs to its
end twice: through ``GymnasiumBatch`` (steps only the episodes still running) and through
``gymnasium.vector.SyncVectorEnv`` (steps every sub-environment each call; with autoreset
disabled it refuses to step an ended one, so it runs with same-step autoreset and the steps of
ended episodes are thrown away). Prints the episode steps per second of each (best of
``--repeats``, run alternately) and checks that both give the same episodes, bit for bit.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np
from gymnasium.vector import AutoresetMode, SyncVectorEnv

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy.rollout.make import make_env
from nnpolicy.rollout.simulators import GymnasiumBatch

TASKS = (
    "nnpolicy/SparseCartpoleSwingup-v0",
    "nnpolicy/SparseDoublePendulum-v0",
    "nnpolicy/SparseMountainCar-v0",
    "nnpolicy/PointMass-v0",
)
WIDTH = 10


def ours(env_id: str, actions: np.ndarray, seeds: list[int]) -> tuple[float, list[np.ndarray]]:
    batch = GymnasiumBatch([make_env(env_id) for _ in range(WIDTH)])
    started = time.perf_counter()
    observations = [[row] for row in batch.reset(seeds)]
    alive = np.arange(WIDTH)
    for step in range(len(actions)):
        new, _, ended, _ = batch.step(alive, actions[step, alive])
        for row, observation in zip(alive, new, strict=True):
            observations[row].append(observation)
        alive = alive[~ended]
        if len(alive) == 0:
            break
    return time.perf_counter() - started, [np.array(o) for o in observations]


def sync(env_id: str, actions: np.ndarray, seeds: list[int]) -> tuple[float, list[np.ndarray]]:
    envs = SyncVectorEnv(
        [lambda: make_env(env_id)] * WIDTH, autoreset_mode=AutoresetMode.SAME_STEP, copy=False
    )
    started = time.perf_counter()
    per_env: list[int | None] = list(seeds)  # the type Gymnasium's reset declares
    first, _ = envs.reset(seed=per_env)
    observations = [[row.copy()] for row in first]
    alive = np.ones(WIDTH, dtype=bool)
    for step in range(len(actions)):
        new, _, terminated, truncated, info = envs.step(actions[step])
        ended = terminated | truncated
        for row in np.flatnonzero(alive):
            observations[row].append(info["final_obs"][row] if ended[row] else new[row].copy())
        alive &= ~ended
        if not alive.any():
            break
    return time.perf_counter() - started, [np.array(o) for o in observations]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--repeats", type=int, default=3, help="runs of each, best counted")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    results = {}
    for env_id in TASKS:
        spec = make_env(env_id).spec
        assert spec is not None and spec.max_episode_steps is not None  # registered with one
        horizon = spec.max_episode_steps
        rng = np.random.default_rng(0)
        actions = rng.uniform(-1, 1, size=(horizon, WIDTH, 1 if "PointMass" not in env_id else 2))
        seeds = [int(s) for s in rng.integers(2**31 - 1, size=WIDTH)]
        best = {"ours": np.inf, "sync": np.inf}
        for _ in range(args.repeats):
            for name, run in (("ours", ours), ("sync", sync)):
                seconds, episodes = run(env_id, actions, seeds)
                best[name] = min(best[name], seconds)
                if name == "ours":
                    reference = episodes
                else:
                    assert all(
                        np.array_equal(a, b) for a, b in zip(reference, episodes, strict=True)
                    ), f"{env_id}: the two batches gave different episodes"
        steps = sum(len(e) - 1 for e in reference)
        results[env_id] = {
            "gymnasium_batch_steps_s": steps / best["ours"],
            "sync_vector_env_steps_s": steps / best["sync"],
            "episode_steps": steps,
        }
    if args.json:
        print(json.dumps(results))
        return
    print(f"{'task':36s} {'GymnasiumBatch':>15s} {'SyncVectorEnv':>15s}  (episode steps/s)")
    for env_id, r in results.items():
        print(
            f"{env_id:36s} {r['gymnasium_batch_steps_s']:15,.0f} "
            f"{r['sync_vector_env_steps_s']:15,.0f}"
        )
    print("same episodes, bit for bit: yes")


if __name__ == "__main__":
    main()
