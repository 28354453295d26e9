"""Environment steps and wall-clock time to 90% success on Sparse Reacher: NN-1, NN-2, SAC, PPO.

Usage: python benchmarks/versus_sb3.py [--json] [--seeds N] [--sac-cap STEPS] [--ppo-cap STEPS]

Measured in one run on this machine, one agent at a time, on one core each (torch and faiss
limited to one thread). An agent reaches the mark at the first evaluation whose success rate,
over 100 evaluation episodes (noise off / deterministic), is 0.9 or more; success is the sparse
task's: the fingertip inside the target on a step (``info["is_success"]``, the same as a sparse
return >= 1).
  nn1, nn2        the paper's protocol (100 training episodes an iteration, then 100 evaluation
                  episodes), up to --nn-cap iterations; their clock includes their evaluations
  sac-dense       Stable-Baselines3 SAC trained on Gymnasium's dense reward (DenseReacher), with
                  the zoo's settings for its MuJoCo tasks (its sac.yml lists no Reacher:
                  learning_starts 10,000, the rest SB3's defaults)
  sac-sparse      the same, trained on the sparse reward
  ppo-dense       PPO with the settings of nnpolicy's Fig. 3 reference (the zoo's ppo.yml lists
  ppo-sparse      no MuJoCo Reacher either), on the dense and on the sparse reward
The SB3 agents are evaluated every --sac-every / --ppo-every steps, on the same evaluation
starts; their clock stops while they are evaluated (which favours them). An agent that has not
reached the mark by its cap counts at the cap, and a ratio built on it is a lower bound.
Prints a table (or, with --json, one JSON object) with per agent the steps and seconds to the
mark (mean over seeds), and ``sb3_fastest_over_nn1_wallclock``: the fastest SB3 agent's seconds
divided by NN-1's.
"""

from __future__ import annotations

import argparse
import json
import time
from typing import Any

import numpy as np

from nnpolicy import threads
from nnpolicy.policies import NN1, NN2, NNConfig
from nnpolicy.rollout.episodes import EVALUATE, reset_seed
from nnpolicy.rollout.make import make_env

SPARSE, DENSE = "nnpolicy/SparseReacher-v0", "nnpolicy/DenseReacher-v0"
MARK = 0.9
EPISODES = 100


def nn_to_mark(kind: str, seed: int, cap: int) -> dict[str, Any]:
    """Iterations of the paper's protocol until an evaluation reaches the mark, or the cap."""
    policy = (NN1 if kind == "nn1" else NN2)(SPARSE, NNConfig(seed=seed))
    wall = 0.0
    for _ in range(cap):
        rows: list[dict[str, float]] = []
        policy.learn(1, callback=rows.append)
        wall += rows[-1]["wall_time_s"]
        if rows[-1]["eval_success_rate"] >= MARK:
            return {"reached": True, "steps": int(policy.env_steps), "seconds": wall}
    return {"reached": False, "steps": int(policy.env_steps), "seconds": wall}


def success_rate(model: Any, seed: int) -> float:
    """Deterministic success over ``EPISODES`` episodes of the sparse task, fixed starts."""
    env = make_env(SPARSE)
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
    reached = 0
    for number in range(EPISODES):
        observation, _ = env.reset(seed=reset_seed(seed, EVALUATE, 0, number))
        done, success = False, False
        while not done:
            action = np.clip(model.predict(observation, deterministic=True)[0], low, high)
            observation, _, terminated, truncated, info = env.step(action)
            success = success or bool(info.get("is_success", False))
            done = terminated or truncated
        reached += success
    return reached / EPISODES


def sb3_to_mark(kind: str, seed: int, cap: int, every: int) -> dict[str, Any]:
    """Train an SB3 agent in chunks of ``every`` steps, evaluating after each, up to ``cap``."""
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.env_util import make_vec_env

    from nnpolicy.experiments.parametric import PPO_BATCH, PPO_ENVS

    algorithm, reward = kind.split("-")
    env_id = DENSE if reward == "dense" else SPARSE
    if algorithm == "sac":
        model: Any = SAC(
            "MlpPolicy", make_env(env_id), learning_starts=10_000, seed=seed, device="cpu"
        )
    else:
        envs = PPO_ENVS
        model = PPO(
            "MlpPolicy",
            make_vec_env(lambda: make_env(env_id), n_envs=envs, seed=seed),
            seed=seed,
            device="cpu",
            n_steps=2048 // envs,
            batch_size=PPO_BATCH,
        )
    wall, steps = 0.0, 0
    while steps < cap:
        started = time.perf_counter()
        model.learn(every, reset_num_timesteps=steps == 0)
        wall += time.perf_counter() - started
        steps = int(model.num_timesteps)
        if success_rate(model, seed) >= MARK:
            return {"reached": True, "steps": steps, "seconds": wall}
    return {"reached": False, "steps": steps, "seconds": wall}


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--nn-cap", type=int, default=60, help="iterations")
    parser.add_argument("--sac-cap", type=int, default=30_000, help="environment steps")
    parser.add_argument("--sac-every", type=int, default=5_000)
    parser.add_argument("--ppo-cap", type=int, default=300_000, help="environment steps")
    parser.add_argument("--ppo-every", type=int, default=20_480)
    args = parser.parse_args()
    import torch

    torch.set_num_threads(1)
    threads.apply(1)
    agents: dict[str, list[dict[str, Any]]] = {}
    for seed in range(args.seeds):
        for kind in ("nn1", "nn2"):
            agents.setdefault(kind, []).append(nn_to_mark(kind, seed, args.nn_cap))
        for kind in ("sac-dense", "sac-sparse", "ppo-dense", "ppo-sparse"):
            cap, every = (
                (args.sac_cap, args.sac_every)
                if kind.startswith("sac")
                else (args.ppo_cap, args.ppo_every)
            )
            agents.setdefault(kind, []).append(sb3_to_mark(kind, seed, cap, every))
    summary: dict[str, Any] = {"seeds": args.seeds, "mark": MARK, "agents": {}}
    for kind, runs in agents.items():
        summary["agents"][kind] = {
            "reached": sum(r["reached"] for r in runs),
            "steps_mean": float(np.mean([r["steps"] for r in runs])),
            "seconds_mean": float(np.mean([r["seconds"] for r in runs])),
            "runs": runs,
        }
    sb3 = {k: v for k, v in summary["agents"].items() if not k.startswith("nn")}
    fastest = min(sb3, key=lambda k: sb3[k]["seconds_mean"])
    nn1 = summary["agents"]["nn1"]
    summary["sb3_fastest"] = fastest
    if nn1["reached"] < args.seeds:  # NN-1 at its cap: its time is too short, no bound holds
        summary["sb3_fastest_over_nn1_wallclock"] = None
        summary["ratio"] = "undefined: NN-1 did not reach the mark in every seed"
    else:
        ratio = sb3[fastest]["seconds_mean"] / nn1["seconds_mean"]
        summary["sb3_fastest_over_nn1_wallclock"] = ratio
        capped = any(a["reached"] < args.seeds for a in sb3.values())
        summary["ratio"] = "a lower bound (an SB3 agent counted at its cap)" if capped else "exact"
    if args.json:
        print(json.dumps(summary))
        return
    print(f"{'agent':12s} {'reached':>8s} {'steps':>10s} {'seconds':>9s}")
    for kind, a in summary["agents"].items():
        print(
            f"{kind:12s} {a['reached']:>4d}/{args.seeds:<3d} {a['steps_mean']:10,.0f} "
            f"{a['seconds_mean']:9.1f}"
        )
    ratio = summary["sb3_fastest_over_nn1_wallclock"]
    shown = "-" if ratio is None else f"{ratio:.0f}x"
    print(f"fastest SB3 agent ({fastest}) over NN-1, wall clock: {shown}, {summary['ratio']}")


if __name__ == "__main__":
    main()
