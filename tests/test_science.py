"""Slow scientific checks (minutes each): `pytest -m slow`."""

import numpy as np
import pytest

from nnpolicy.analysis.stats import final_value
from nnpolicy.policies import NN1, NN2, NNConfig

pytestmark = pytest.mark.slow
REACHER = "nnpolicy/SparseReacher-v0"


@pytest.mark.parametrize("cls", [NN1, NN2])
def test_reacher_reaches_the_papers_ninety_percent(cls):
    rows = []
    cls(REACHER, NNConfig(seed=0)).learn(30, callback=rows.append)
    assert max(r["eval_success_rate"] for r in rows) >= 0.9
    assert final_value(rows, "eval_success_rate") >= 0.8


def test_approximate_search_keeps_nn2_within_noise_of_exact():
    finals = {}
    for kind in ("exact", "ivf"):
        values = []
        for seed in range(2):
            rows = []
            NN2(REACHER, NNConfig().with_options(seed=seed, index=kind)).learn(
                20, callback=rows.append
            )
            values.append(final_value(rows, "eval_success_rate"))
        finals[kind] = np.mean(values)
    # two seeds x three iterations x 100 episodes: a binomial standard error of about 0.02
    assert abs(finals["ivf"] - finals["exact"]) <= 0.08
