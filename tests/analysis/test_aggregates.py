import numpy as np
import pytest

from nnpolicy.analysis import aggregates
from nnpolicy.errors import NNPolicyError

rliable = pytest.importorskip("rliable", reason="the stats extra is not installed")
from rliable import metrics  # noqa: E402


def scores(seed, shape=(5, 4)):
    return np.round(np.random.default_rng(seed).random(shape), 1)  # rounded: ties happen


def test_the_fast_statistics_are_rliables_own():
    for seed in range(5):
        x, y = scores(seed), scores(seed + 10)
        assert aggregates.probability_of_improvement(x, y) == pytest.approx(
            metrics.probability_of_improvement(x, y)
        )
        curves = np.random.default_rng(seed).random((5, 4, 3))
        expected = [metrics.aggregate_iqm(curves[..., i]) for i in range(3)]
        assert aggregates.iqm_per_point(curves) == pytest.approx(expected)


def test_estimates_are_rliables_and_rebuild_identically_whatever_else_is_asked():
    x, y = scores(1), scores(2)
    alone = aggregates.iqm({"x": x})["x"]
    assert alone == aggregates.iqm({"y": y, "x": x})["x"]  # not swayed by the others
    assert alone.value == pytest.approx(metrics.aggregate_iqm(x))
    assert alone.low < alone.value < alone.high
    np.random.seed(3)
    expected = np.random.random()
    np.random.seed(3)
    aggregates.profiles({"x": x}, np.linspace(0, 1, 5))
    assert np.random.random() == expected  # the global generator is restored
    better = aggregates.improvement({"x+2 over x": (x + 2, x)})["x+2 over x"]
    assert better.value == 1.0 and better.low == 1.0


def test_sample_efficiency_reads_runs_of_different_lengths_at_the_same_fractions():
    assert aggregates.points_of(range(1, 16), [0.1, 0.5, 1.0]) == [2, 8, 15]
    assert aggregates.points_of([0.3], [0.1, 1.0]) == [0.3, 0.3]
    value, low, high = aggregates.iqm_curves({"x": scores(4, (5, 4, 3))})["x"]
    assert value.shape == low.shape == high.shape == (3,)
    assert np.all(low <= value) and np.all(value <= high)


def test_bad_scores_are_refused_in_one_line():
    with pytest.raises(NNPolicyError, match="runs x tasks"):
        aggregates.iqm({"x": np.zeros(5)})
    with pytest.raises(NNPolicyError, match="NaN"):
        aggregates.iqm({"x": np.array([[0.1, np.nan]])})
    with pytest.raises(NNPolicyError, match="different task counts"):
        aggregates.improvement({"p": (np.zeros((5, 2)), np.zeros((5, 3)))})


def test_without_rliable_the_commands_that_need_it_refuse_before_running(
    tmp_path, monkeypatch, capsys
):
    from nnpolicy.cli import main

    monkeypatch.setitem(__import__("sys").modules, "rliable", None)
    out = tmp_path / "sweep"
    assert main(["reproduce", "--quick", "--only", "table1", "--out", str(out)]) == 2
    assert "pip install 'nnpolicy[stats]'" in capsys.readouterr().err
    assert not (out / "runs").exists()
    assert main(["probe", "--suite", "benchmarks", "--out", str(tmp_path / "suite")]) == 2
    assert "pip install 'nnpolicy[stats]'" in capsys.readouterr().err
    assert not list((tmp_path / "suite").glob("*/probe.json"))
