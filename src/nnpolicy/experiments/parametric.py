"""The parametric reference of Fig. 3: Stable-Baselines3's PPO (needs ``nnpolicy[baselines]``).

The paper used ACKTR, a natural-gradient trust-region actor-critic that Stable-Baselines3 lacks;
PPO is its nearest relative there (an on-policy actor-critic that keeps each update within a
trust region, by clipping instead of by a natural gradient).
"""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

import numpy as np

from nnpolicy.errors import NNPolicyError
from nnpolicy.files import write_json_atomic
from nnpolicy.rollout.episodes import EVALUATE_SAVED, reset_seed
from nnpolicy.rollout.make import make_env

RESULT_FILE = "result.json"
PPO_ENVS = 16
PPO_BATCH = 512


def require_baselines() -> Any:
    """Import Stable-Baselines3 and torch, or say how to install them."""
    try:
        import stable_baselines3
        import torch
    except ImportError:
        raise NNPolicyError(
            "Fig. 3's parametric policy needs Stable-Baselines3 and torch: "
            "pip install 'nnpolicy[baselines]' (or leave fig3 out with --only)"
        ) from None
    torch.set_num_threads(1)
    return stable_baselines3


def minibatch(rollout: int, largest: int) -> int:
    """The largest minibatch up to ``largest`` that splits ``rollout`` steps evenly.

    Stable-Baselines3 drops (and warns of) the remainder of a rollout that the minibatch does
    not divide; 2,048 steps in batches of 512, the usual case, stay as they are.
    """
    parts = -(-rollout // largest)
    while rollout % parts:
        parts += 1
    return rollout // parts


def fit_ppo(env_id: str, env_kwargs: dict[str, Any], steps: int, seed: int) -> Any:
    """A Stable-Baselines3 PPO trained for ``steps`` steps on the task: the model."""
    sb3 = require_baselines()
    from stable_baselines3.common.env_util import make_vec_env

    # Sixteen environments a rollout and minibatches of 512 make PPO several times faster per
    # step on one core than one environment and minibatches of 64, at 2,048 steps a rollout.
    envs = max(1, min(PPO_ENVS, steps // 1024))
    per_env = min(2048, steps) // envs
    per_env = per_env // 64 * 64 or per_env  # a rollout of whole 64s: minibatches that divide it
    rollout = per_env * envs
    model = sb3.PPO(
        "MlpPolicy",
        make_vec_env(lambda: make_env(env_id, env_kwargs), n_envs=envs, seed=seed),
        seed=seed,
        device="cpu",
        verbose=0,
        n_steps=rollout // envs,
        batch_size=minibatch(rollout, PPO_BATCH if envs > 1 else 64),
    )
    return model.learn(total_timesteps=steps)


def evaluate_ppo(
    model: Any, env_id: str, env_kwargs: dict[str, Any], seed: int, episodes: int
) -> dict[str, Any]:
    """The model's deterministic episodes on the task, on the evaluation episodes an NN policy
    of the same seed evaluates on (``NNPolicy.evaluate``): means, and per episode ``returns``
    and ``successes`` (whether ``info["is_success"]`` held on a step).
    """
    env = make_env(env_id, env_kwargs)
    returns, norms, successes = [], [], []
    low, high = env.action_space.low, env.action_space.high  # type: ignore[attr-defined]
    for number in range(episodes):
        observation, _ = env.reset(seed=reset_seed(seed, EVALUATE_SAVED, 0, number))
        total, episode_norms, done, reached = 0.0, [], False, False
        while not done:
            action = np.clip(model.predict(observation, deterministic=True)[0], low, high)
            observation, reward, terminated, truncated, info = env.step(action)
            total += float(reward)
            episode_norms.append(float(np.linalg.norm(action)))
            done = terminated or truncated
            reached = reached or bool(info.get("is_success", False))
        returns.append(total)
        norms.append(float(np.mean(episode_norms)))
        successes.append(reached)
    return {
        "success_rate": float(np.mean(successes)),
        "return_mean": float(np.mean(returns)),
        "action_norm_mean": float(np.mean(norms)),
        "returns": returns,
        "successes": successes,
    }


def train_ppo(
    env_id: str,
    env_kwargs: dict[str, Any],
    steps: int,
    seed: int,
    eval_episodes: int,
    folder: Path,
) -> dict[str, Any]:
    """Train PPO for ``steps`` steps, evaluate it deterministically, write ``result.json``.

    The result holds ``evaluate_ppo``'s means and per-episode ``returns`` and ``successes``.
    """
    started = time.perf_counter()
    model = fit_ppo(env_id, env_kwargs, steps, seed)
    evaluated = evaluate_ppo(model, env_id, env_kwargs, seed, eval_episodes)
    result: dict[str, Any] = {
        "success_rate": evaluated["success_rate"],
        "return_mean": evaluated["return_mean"],
        "action_norm_mean": evaluated["action_norm_mean"],
        "steps": steps,
        "envs": model.n_envs,
        "wall_time_s": time.perf_counter() - started,
        "returns": evaluated["returns"],
        "successes": evaluated["successes"],
    }
    folder.mkdir(parents=True, exist_ok=True)
    write_json_atomic(folder / RESULT_FILE, result)
    return result


def read_result(folder: Path) -> dict[str, float] | None:
    """A finished PPO run's result, or None."""
    path = folder / RESULT_FILE
    if not path.is_file():
        return None
    result: dict[str, float] = json.loads(path.read_text())
    return result
