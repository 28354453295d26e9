"""Steps per second of every nnpolicy task under uniform random actions, one env, this machine.

Usage: python benchmarks/env_speed.py [--seconds 2] [--json]
"""

from __future__ import annotations

import argparse
import json
import time

import gymnasium as gym
import numpy as np

import nnpolicy  # noqa: F401  registers the tasks
from nnpolicy.envs import TASKS


def steps_per_second(env_id: str, seconds: float) -> float:
    env = gym.make(env_id)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    actions = rng.uniform(-1, 1, size=(4096, *(env.action_space.shape or ())))
    steps, start = 0, time.perf_counter()
    while time.perf_counter() - start < seconds:
        _, _, terminated, truncated, _ = env.step(actions[steps % len(actions)])
        steps += 1
        if terminated or truncated:
            env.reset()
    return steps / (time.perf_counter() - start)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--seconds", type=float, default=2.0, help="time spent on each task")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    args = parser.parse_args()
    rates = {task.env_id: steps_per_second(task.env_id, args.seconds) for task in TASKS}
    if args.json:
        print(json.dumps(rates))
        return
    print(f"{'task':36s} {'steps/s':>10s}")
    for env_id, rate in rates.items():
        print(f"{env_id:36s} {rate:10,.0f}")


if __name__ == "__main__":
    main()
