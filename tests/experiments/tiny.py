"""A sweep small enough for tests: the paper's experiments at a few episodes each."""

from nnpolicy.experiments.paper_runs import FIG2_TASKS, Scale

TINY = Scale(
    seeds=2,
    iterations={task: 2 for task in FIG2_TASKS},
    train_episodes=4,
    eval_episodes=4,
    capped_buffer=1000,
    ppo_steps={"Reacher": 256, "HalfCheetah": 256, "CartpoleSwingup": 256},
    taus={"DenseReacher": (-40.0, -30.0), "DenseHalfCheetah": (-300.0, -200.0)},
    fig4_iterations={"DenseReacher": 2, "DenseHalfCheetah": 2},
    sticky_episodes=5,
)

SCRIPT = """
import sys
from pathlib import Path
sys.path.insert(0, {here!r})
from tiny import TINY
from nnpolicy.reproduction import reproduce
if __name__ == "__main__":
    reproduce(Path(sys.argv[1]), scale=TINY, only=("table1",), workers=1, frames=False)
"""
