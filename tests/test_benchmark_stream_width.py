"""``benchmarks/stream_width.py``: two streams at any width, checked against one stream."""

import sys
from pathlib import Path

import pytest

from benchmark_script import run_script

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
import stream_width  # noqa: E402
from buffers import EPISODE_STEPS, fill, one_stream  # noqa: E402
from nnpolicy.policies import NN2, NNConfig  # noqa: E402


def test_every_stream_cuts_narrow_and_python_stepped_batches_the_library_keeps_whole(
    monkeypatch,
):
    monkeypatch.setenv("NNPOLICY_THREADS", "2")  # streams whatever the machine's cores
    config = NNConfig().with_options(max_episode_steps=EPISODE_STEPS, index="hnsw")
    cheetah, pendulum = (
        NN2(task, config)
        for task in ("nnpolicy/SparseHalfCheetah-v0", "nnpolicy/SparseDoublePendulum-v0")
    )
    for policy in (cheetah, pendulum):
        fill(policy, 1_000)
    assert len(cheetah.streams_of(2)) == len(pendulum.streams_of(100)) == 1
    with stream_width.every_stream():
        assert len(cheetah.streams_of(2)) == len(pendulum.streams_of(100)) == 2
        with one_stream():
            assert len(cheetah.streams_of(100)) == 1
    monkeypatch.setattr(stream_width, "EPISODES", 8)
    monkeypatch.setattr(stream_width, "REPEATS", 1)
    in_one, in_streams = stream_width.rates(pendulum, 4)  # refuses episodes that differ
    assert in_one > 0 and in_streams > 0


@pytest.mark.parametrize("option", [["--widths", "4,x"], ["--widths", "0"], ["--tuples", "10"]])
def test_bad_options_are_refused_in_one_line(option):
    ran = run_script("stream_width.py", *option)
    assert ran.returncode == 2 and option[0] in ran.stderr.splitlines()[-1]
    assert "Traceback" not in ran.stderr
