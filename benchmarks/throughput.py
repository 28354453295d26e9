"""Collection speed of NN-1 and NN-2 against the simulator's own limits, measured in one run.

Usage: python benchmarks/throughput.py [--json] [--quick] [--index KIND]

Prints a table (or, with --json, one JSON object) with:
  rollout_limit_steps_s      mujoco.rollout, random controls, HalfCheetah, all cores
  gym_step_rate_steps_s      one Gymnasium HalfCheetah-v5 env, random actions
  nn1_collect_steps_s        NN-1 training collection on Sparse Half-Cheetah, non-empty buffer
  nn1_over_rollout_limit     the ratio of the two
  nn2_collect_steps_s_1e4 / _1e5 / _1e6   NN-2 training collection with that many stored tuples
                             (in the streams NN-2 runs on the graph, nnpolicy.rollout.streams)
  nn2_collect_steps_s_1e6_one_stream   the same episodes at 1e6 in one stream, just after
  nn2_1e6_over_gym_step_rate (and _one_stream)
  query_ms_batch100_1e6      one batched query of 100 state histories against 1e6 tuples
  query_ms_batch100_1e6_exact   the same with exact faiss search, for reference
  ivf_recall_1e6_random_states / _acting   how often NN-2's index (the inverted file, or the
                             one --index names) returns the exact nearest tuple, for histories
                             of fresh random episodes, and for those NN-2 itself meets acting
  nn2_1e6_recall_acting      the recall on those NN-2 meets, of the backend that gave the speed
  bytes_per_tuple_1e6        resident memory of the NN-2 buffer and index, per stored tuple
  nn2_1e6_memory_mib         the same, in all
  sb3_sac_steps_s            Stable-Baselines3 SAC on HalfCheetah-v5 (when it is installed)
  index_add_us_per_key_1e6   microseconds a key to add the acting histories to that index
  index_1e6                  what NN-2's index was at 1e6 tuples (backend, settings, recall)
Stored tuples are real: state histories of random-action Half-Cheetah episodes. NN-2 searches
with --index (default auto: exact below 10,000 tuples, the inverted file above, the graph once
a build measures the inverted file's recall below 0.99; auto-ivf: the inverted file whatever its
recall; hnsw: the graph from the first tuple), every step searching it (--guidance 0, so that
the recall is that of the search that gave the speed; NN-2's default, successor-guided on the
graph, is measured with its recall by started_search.py).
"""

from __future__ import annotations

import argparse
import json
import os
import time

import gymnasium as gym
import mujoco
import numpy as np
from gymnasium.envs.mujoco.mujoco_env import MujocoEnv
from mujoco import rollout

from buffers import CHEETAH, cheetah_nn2, fill, one_stream, random_episodes, resident_bytes
from nnpolicy.index import INDEX_KINDS, FlatIndex, recall_against_exact
from nnpolicy.policies import NN1, NNConfig, state_histories
from nnpolicy.rollout.episodes import EVALUATE, TRAIN


def rollout_limit(rollouts: int, steps: int) -> float:
    env: MujocoEnv = gym.make("HalfCheetah-v5").unwrapped  # type: ignore[assignment]
    model, skip = env.model, env.frame_skip
    threads = os.cpu_count() or 1
    datas = [mujoco.MjData(model) for _ in range(threads)]
    state = np.zeros(mujoco.mj_stateSize(model, mujoco.mjtState.mjSTATE_FULLPHYSICS))
    mujoco.mj_getState(model, env.data, state, mujoco.mjtState.mjSTATE_FULLPHYSICS)
    controls = np.random.default_rng(0).uniform(-1, 1, (rollouts, steps, model.nu))
    controls = np.repeat(controls, skip, axis=1)
    initial = np.tile(state, (rollouts, 1))
    rollout.rollout(model, datas, initial, controls[:, :10])  # warm the thread pool
    start = time.perf_counter()
    rollout.rollout(model, datas, initial, controls)
    return rollouts * steps / (time.perf_counter() - start)


def gym_step_rate(steps: int) -> float:
    env = gym.make("HalfCheetah-v5")
    env.reset(seed=0)
    actions = np.random.default_rng(0).uniform(-1, 1, (steps, 6))
    start = time.perf_counter()
    for action in actions:
        _, _, terminated, truncated, _ = env.step(action)
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def collect_rate(policy, episodes: int, iteration: int) -> float:
    start = time.perf_counter()
    batch = policy.run_episodes(episodes, TRAIN, iteration, explore=True)
    return sum(len(e.actions) for e in batch) / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--quick", action="store_true", help="stop NN-2 at 1e5 tuples")
    parser.add_argument("--index", default="auto", choices=INDEX_KINDS, help="NN-2's index")
    args = parser.parse_args()
    out: dict[str, float] = {}
    out["rollout_limit_steps_s"] = rollout_limit(100, 1000)
    out["gym_step_rate_steps_s"] = gym_step_rate(20_000)

    nn1 = NN1(CHEETAH, NNConfig(batch_episodes=100, seed=0))
    nn1.store(random_episodes(nn1, 100, 0))  # stored regardless of success: a non-empty buffer
    out["nn1_collect_steps_s"] = collect_rate(nn1, 100, 1)
    out["nn1_over_rollout_limit"] = out["nn1_collect_steps_s"] / out["rollout_limit_steps_s"]

    nn2 = cheetah_nn2(args.index, guidance=0)
    before = resident_bytes()
    sizes = (10_000, 100_000) if args.quick else (10_000, 100_000, 1_000_000)
    filler = 100
    for size in sizes:
        filler = fill(nn2, size, filler)
        label = f"{size:.0e}".replace("+0", "")
        out[f"nn2_collect_steps_s_{label}"] = collect_rate(nn2, 100, 2)
    if not args.quick:
        with one_stream():
            out["nn2_collect_steps_s_1e6_one_stream"] = collect_rate(nn2, 100, 2)
        memory = resident_bytes() - before
        out["nn2_1e6_memory_mib"] = memory / 2**20
        out["bytes_per_tuple_1e6"] = memory / nn2.buffer.steps
        out["nn2_1e6_over_gym_step_rate"] = (
            out["nn2_collect_steps_s_1e6"] / out["gym_step_rate_steps_s"]
        )
        out["nn2_1e6_over_gym_step_rate_one_stream"] = (
            out["nn2_collect_steps_s_1e6_one_stream"] / out["gym_step_rate_steps_s"]
        )
        fresh = random_episodes(nn2, 5, 999)
        queries = np.concatenate([state_histories(e.observations, 4) for e in fresh])
        queries = queries[np.random.default_rng(0).choice(len(queries), 100, replace=False)]
        start = time.perf_counter()
        nn2.index.search(queries)
        out["query_ms_batch100_1e6"] = 1000 * (time.perf_counter() - start)
        keys = nn2.keys(0).astype(np.float32)
        exact = FlatIndex(nn2.key_size)
        exact.add(keys)
        start = time.perf_counter()
        exact.search(queries)
        out["query_ms_batch100_1e6_exact"] = 1000 * (time.perf_counter() - start)
        out["ivf_recall_1e6_random_states"] = recall_against_exact(nn2.index, queries, keys)
        acting = nn2.run_episodes(5, EVALUATE, 998, explore=False)  # histories NN-2 meets
        visited = np.concatenate([state_histories(e.observations, 4) for e in acting])
        out["ivf_recall_1e6_acting"] = recall_against_exact(nn2.index, visited, keys)
        out["nn2_1e6_recall_acting"] = out["ivf_recall_1e6_acting"]  # the backend of the speed
        out["index_1e6"] = nn2.index.describe()  # type: ignore[assignment]
        start = time.perf_counter()  # last: the index grows past the buffer it serves
        nn2.index.add(visited)
        out["index_add_us_per_key_1e6"] = 1e6 * (time.perf_counter() - start) / len(visited)
    try:
        import torch
        from stable_baselines3 import SAC

        torch.set_num_threads(1)
        model = SAC("MlpPolicy", "HalfCheetah-v5", learning_starts=100, seed=0, verbose=0)
        start = time.perf_counter()
        model.learn(1000)
        out["sb3_sac_steps_s"] = 1000 / (time.perf_counter() - start)
    except ImportError:
        pass
    if args.json:
        print(json.dumps(out))
        return
    for key, value in out.items():
        shown = f"{value:,.3f}" if isinstance(value, float) else str(value)
        print(f"{key:32s} {shown:>14s}")


if __name__ == "__main__":
    main()
