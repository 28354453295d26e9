"""Minari datasets out and in, measured: the figures of docs/datasets.md.

1. A paper run of each policy on Sparse Reacher and on Sparse Double Pendulum (seed 0, a few
   iterations; NN-2 with the default index and with exact search) is exported as a Minari
   dataset, the policy is built back from it with the run's config, and both are evaluated on
   the same evaluation episodes.
2. Datasets of other origins, written with Minari's own ``create_dataset_from_buffers``, on
   Sparse Reacher: episodes of uniform random actions, and episodes of the PPO reference
   (Stable-Baselines3, trained on Dense Reacher's reward, its actions sampled from its
   stochastic policy). NN-2 is built from each through the admission rule (return >= 1) and
   evaluated, beside the collector's own success: the random collector's rate, and PPO's
   deterministic policy on the same evaluation episodes as NN-2's.

Usage: python scripts/dataset_check.py --out DIR [--iterations 5] [--random-episodes 2000]
       [--ppo-steps 200000] [--ppo-episodes 2000]
"""

from __future__ import annotations

import argparse
import itertools
import json
import os
import time
import warnings
from pathlib import Path

import numpy as np

ENV = "nnpolicy/SparseReacher-v0"
ROUND_TRIP_TASKS = ("nnpolicy/SparseReacher-v0", "nnpolicy/SparseDoublePendulum-v0")
PPO_TRAINED_ON = "nnpolicy/DenseReacher-v0"


def main() -> None:
    """Measure, print and write dataset_check.json."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True, type=Path)
    parser.add_argument("--iterations", type=int, default=5)
    parser.add_argument("--random-episodes", type=int, default=2000)
    parser.add_argument("--ppo-steps", type=int, default=200_000)
    parser.add_argument("--ppo-episodes", type=int, default=2000)
    parser.add_argument("--eval-episodes", type=int, default=100)
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=False)
    os.environ["MINARI_DATASETS_PATH"] = str((args.out / "minari").absolute())
    import minari
    from gymnasium.spaces import Box
    from minari.data_collector import EpisodeBuffer

    from nnpolicy.policies import NN1, NN2, NNConfig
    from nnpolicy.rollout.make import make_env

    results: dict[str, object] = {}
    for task, (cls, index) in itertools.product(
        ROUND_TRIP_TASKS, ((NN1, "auto"), (NN2, "auto"), (NN2, "exact"))
    ):
        started = time.perf_counter()
        config = NNConfig(seed=0).with_options(index=index)
        original = cls(task, config).learn(args.iterations)
        short = task.removeprefix("nnpolicy/Sparse").removesuffix("-v0").lower()
        name = f"{short}-{cls.kind}-{index}"
        dataset_id = f"nnpolicy/{name}-v0"
        original.export_dataset(dataset_id)
        rebuilt = cls.from_dataset(dataset_id, config)
        a, b = original.evaluate(args.eval_episodes), rebuilt.evaluate(args.eval_episodes)
        results[name] = {
            "episodes": original.buffer.episodes,
            "original_success": a.success_rate,
            "imported_success": b.success_rate,
            "original_return": a.return_mean,
            "imported_return": b.return_mean,
            "seconds": time.perf_counter() - started,
        }
        print(name, results[name], flush=True)

    env = make_env(ENV)

    def record(dataset_id: str, episodes: int, act, algorithm: str) -> list[float]:
        """Write ``episodes`` episodes of ``act(observation)`` as a dataset; their returns."""
        buffers, returns = [], []
        for number in range(episodes):
            observation, _ = env.reset(seed=10_000 + number)
            observations, actions, rewards, ends = [observation], [], [], []
            done = False
            while not done:
                action = act(observation)
                observation, reward, terminated, truncated, _ = env.step(action)
                observations.append(observation)
                actions.append(action)
                rewards.append(float(reward))
                ends.append((terminated, truncated))
                done = terminated or truncated
            returns.append(sum(rewards))
            buffers.append(
                EpisodeBuffer(
                    id=number,
                    seed=10_000 + number,
                    observations=np.array(observations),
                    actions=np.array(actions),
                    rewards=np.array(rewards),
                    terminations=np.array([t for t, _ in ends]),
                    truncations=np.array([t for _, t in ends]),
                    infos={},
                )
            )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            minari.create_dataset_from_buffers(
                dataset_id,
                buffers,
                env=env,
                algorithm_name=algorithm,
                description=f"{algorithm} on Sparse Reacher",
            )
        return returns

    started = time.perf_counter()
    rng = np.random.default_rng(0)
    space = env.action_space
    assert isinstance(space, Box)  # Sparse Reacher's torques
    low, high = space.low, space.high
    returns = record(
        "random/reacher-uniform-v0",
        args.random_episodes,
        lambda _: rng.uniform(low, high),
        "uniform random actions",
    )
    policy = NN2.from_dataset("random/reacher-uniform-v0", NNConfig(seed=0))
    result = policy.evaluate(args.eval_episodes)
    results["random"] = {
        "episodes": args.random_episodes,
        "collector_success": float(np.mean(np.array(returns) >= 1.0)),
        "admitted": policy.buffer.episodes,
        "nn2_success": result.success_rate,
        "seconds": time.perf_counter() - started,
    }
    print("random", results["random"], flush=True)

    from nnpolicy.experiments.parametric import evaluate_ppo, fit_ppo

    started = time.perf_counter()
    model = fit_ppo(PPO_TRAINED_ON, {}, args.ppo_steps, 0)
    own = evaluate_ppo(model, ENV, {}, 0, args.eval_episodes)
    returns = record(
        "ppo/reacher-stochastic-v0",
        args.ppo_episodes,
        lambda observation: np.clip(model.predict(observation, deterministic=False)[0], low, high),
        f"Stable-Baselines3 PPO, {args.ppo_steps} steps on Dense Reacher, stochastic actions",
    )
    policy = NN2.from_dataset("ppo/reacher-stochastic-v0", NNConfig(seed=0))
    result = policy.evaluate(args.eval_episodes)
    results["ppo"] = {
        "steps": args.ppo_steps,
        "episodes": args.ppo_episodes,
        "collector_success": float(np.mean(np.array(returns) >= 1.0)),
        "ppo_deterministic_success": own["success_rate"],
        "admitted": policy.buffer.episodes,
        "nn2_success": result.success_rate,
        "seconds": time.perf_counter() - started,
    }
    print("ppo", results["ppo"], flush=True)
    (args.out / "dataset_check.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
