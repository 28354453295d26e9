"""The behaviour fingerprint: what NN-1 and NN-2 do, pinned as their metrics, clocks aside.

Two parts, both written to ``tests/fingerprint/``:

- ``options.json``: a 3-iteration run of each option beside the paper's (every option group at
  least once, NN-1 and NN-2), on small tasks, through the library. Each run's config is given
  as the flat field names the run folders of ``docs/results/`` were written with, so the
  fingerprint also proves that those still load.
- ``reproduce-quick.json``: the ``metrics.jsonl`` of every run of ``nnpolicy reproduce --quick``.

Run ``python scripts/fingerprint.py`` to compare the code against the committed files (exit 1
on a difference), ``--write`` to record them anew, ``--part options`` to do only the quick part.
The tests call the same functions (``tests/test_fingerprint.py``).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any

FOLDER = Path(__file__).resolve().parent.parent / "tests" / "fingerprint"

BASE: dict[str, Any] = {"train_episodes": 20, "eval_episodes": 10, "batch_episodes": 10}
REACHER, CAR, CARTPOLE = (
    "nnpolicy/SparseReacher-v0",
    "nnpolicy/SparseMountainCar-v0",
    "nnpolicy/SparseCartpoleSwingup-v0",
)
DENSE_REACHER = "nnpolicy/DenseReacher-v0"

OPTION_RUNS: dict[str, tuple[str, str, dict[str, Any]]] = {
    # the paper
    "nn1/paper": (REACHER, "nn1", {}),
    "nn2/paper": (REACHER, "nn2", {}),
    "nn2/paper-cartpole-repeat4": (CARTPOLE, "nn2", {"action_repeat": 4}),
    "nn1/horizon30": (REACHER, "nn1", {"max_episode_steps": 30}),
    # exploration
    "nn2/noise-gaussian": (REACHER, "nn2", {"noise": "gaussian"}),
    "nn1/noise-coloured": (REACHER, "nn1", {"noise": "coloured", "noise_beta": 1.5}),
    "nn2/noise-none": (REACHER, "nn2", {"noise": "none"}),
    "nn1/ou-dt1": (REACHER, "nn1", {"ou_dt": 1.0, "ou_theta": 0.3, "noise_sigma": 0.3}),
    "nn1/explore-repeat": (REACHER, "nn1", {"explore_repeat_min": 2, "explore_repeat_max": 4}),
    "nn2/empty-noise": (
        DENSE_REACHER,
        "nn2",
        {"threshold": -30.0, "empty_buffer": "noise", "empty_buffer_sigma": 0.3},
    ),
    "nn1/empty-noise-share": (
        DENSE_REACHER,
        "nn1",
        {"threshold": -30.0, "empty_buffer": "noise", "empty_buffer_share": 0.5},
    ),
    "nn1/archive": (
        CAR,
        "nn1",
        {
            "train_episodes": 40,
            "archive_size": 8,
            "archive_share": 0.7,
            "archive_cell": 0.4,
            "empty_buffer": "noise",
            "empty_buffer_sigma": 1.0,
            "empty_buffer_ou_dt": 1.0,
        },
    ),
    # admission
    "nn1/top-k": (
        DENSE_REACHER,
        "nn1",
        {"threshold": -60.0, "threshold_rule": "top-k", "threshold_k": 5},
    ),
    "nn2/top-k": (
        DENSE_REACHER,
        "nn2",
        {"threshold": -60.0, "threshold_rule": "top-k", "threshold_k": 3},
    ),
    "nn1/success-info": (CARTPOLE, "nn1", {"success": "info", "action_repeat": 4}),
    "nn2/train-steps": (REACHER, "nn2", {"train_steps": 1_200}),
    "nn1/buffer-size": (REACHER, "nn1", {"buffer_size": 15}),
    "nn2/buffer-size": (REACHER, "nn2", {"buffer_size": 400}),
    # NN-1 retrieval
    "nn1/replan-drift": (REACHER, "nn1", {"replan_drift": 0.1}),
    "nn1/reliable-pruned": (
        REACHER,
        "nn1",
        {"choose": "reliable", "candidates": 4, "prune_unreliable": 0.5},
    ),
    "nn1/least-effort": (REACHER, "nn1", {"choose": "least-effort", "candidates": 3}),
    "nn1/replace-within": (REACHER, "nn1", {"replace_within": 0.1}),
    # NN-2 retrieval
    "nn2/history1": (REACHER, "nn2", {"history": 1}),
    "nn2/neighbours-uniform": (REACHER, "nn2", {"neighbours": 5, "weighting": "uniform"}),
    "nn2/neighbours-inverse": (REACHER, "nn2", {"neighbours": 3}),
    "nn2/history-decay": (REACHER, "nn2", {"history_decay": 0.5}),
    # keys
    "nn1/key-std": (REACHER, "nn1", {"key_scale": "std"}),
    "nn2/key-std": (REACHER, "nn2", {"key_scale": "std"}),
    # engine
    "nn1/gymnasium": (REACHER, "nn1", {"simulator": "gymnasium"}),
    "nn2/gymnasium": (CARTPOLE, "nn2", {"simulator": "gymnasium", "action_repeat": 4}),
    "nn2/exact": (REACHER, "nn2", {"index": "exact"}),
    "nn2/ivf": (REACHER, "nn2", {"index": "ivf"}),
    # a flat config without guidance was saved before it existed and is read with guidance 0
    "nn2/hnsw": (REACHER, "nn2", {"index": "hnsw", "guidance": None}),  # the default: guided
    "nn2/hnsw-unguided": (REACHER, "nn2", {"index": "hnsw", "guidance": 0}),
    "nn1/bruteforce": (REACHER, "nn1", {"index": "bruteforce"}),
}
"""Each run: (environment, policy, config fields beside ``BASE``), by name."""

ITERATIONS = 3


def option_runs(names: list[str] | None = None) -> dict[str, list[dict[str, Any]]]:
    """The metrics of every run of ``OPTION_RUNS`` (or of ``names``), clocks aside."""
    from nnpolicy.experiments.run_folder import without_clocks
    from nnpolicy.policies import NN1, NN2, NNConfig

    classes = {"nn1": NN1, "nn2": NN2}
    found: dict[str, list[dict[str, Any]]] = {}
    for name in names or list(OPTION_RUNS):
        env_id, kind, fields = OPTION_RUNS[name]
        config = NNConfig.from_dict({**BASE, **fields, "seed": 0})
        rows: list[dict[str, Any]] = []
        classes[kind](env_id, config).learn(ITERATIONS, callback=rows.append)
        found[name] = without_clocks(rows)
    return found


def reproduce_quick() -> dict[str, list[dict[str, Any]]]:
    """The metrics of every run of ``nnpolicy reproduce --quick``, clocks aside, by run name."""
    with tempfile.TemporaryDirectory() as folder:
        subprocess.run(
            [sys.executable, "-m", "nnpolicy.cli", "reproduce", "--quick", "--out", folder],
            check=True,
            stdout=subprocess.DEVNULL,
        )
        return metrics_of_sweep(Path(folder))


def metrics_of_sweep(folder: Path) -> dict[str, list[dict[str, Any]]]:
    """Every ``runs/**/metrics.jsonl`` of a sweep folder, clocks aside, by run name."""
    from nnpolicy.experiments.run_folder import without_clocks

    runs = folder / "runs"
    found = {}
    for path in sorted(runs.rglob("metrics.jsonl")):
        lines = path.read_text().splitlines()
        rows = [json.loads(line) for line in lines if line.strip()]
        found[str(path.parent.relative_to(runs))] = without_clocks(rows)
    return found


PARTS: dict[str, Callable[[], dict[str, list[dict[str, Any]]]]] = {
    "options": option_runs,
    "reproduce-quick": reproduce_quick,
}


def committed(part: str) -> dict[str, list[dict[str, Any]]]:
    """The fingerprint of ``part`` as committed."""
    return json.loads((FOLDER / f"{part}.json").read_text())


def differences(
    expected: dict[str, list[dict[str, Any]]], found: dict[str, list[dict[str, Any]]]
) -> list[str]:
    """One line per run whose metrics differ (or that one side lacks)."""
    lines = []
    for name in sorted(set(expected) | set(found)):
        if name not in found:
            lines.append(f"{name}: missing")
        elif name not in expected:
            lines.append(f"{name}: not in the fingerprint")
        elif expected[name] != found[name]:
            for number, (old, new) in enumerate(zip(expected[name], found[name], strict=False)):
                if old != new:
                    changed = sorted(k for k in set(old) | set(new) if old.get(k) != new.get(k))
                    lines.append(f"{name}: iteration {number + 1} differs in {', '.join(changed)}")
                    break
            else:
                lines.append(f"{name}: {len(expected[name])} rows, now {len(found[name])}")
    return lines


def main() -> int:
    """Compare against the committed fingerprint, or ``--write`` it."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--write", action="store_true", help="record the fingerprint anew")
    parser.add_argument("--part", choices=sorted(PARTS), action="append", help="only this part")
    args = parser.parse_args()
    status = 0
    for part in args.part or sorted(PARTS):
        found = PARTS[part]()
        if args.write:
            FOLDER.mkdir(parents=True, exist_ok=True)
            (FOLDER / f"{part}.json").write_text(json.dumps(found, indent=1, sort_keys=True) + "\n")
            print(f"{part}: {len(found)} runs written")
            continue
        lines = differences(committed(part), found)
        print(f"{part}: {len(found)} runs, {len(lines)} differ")
        for line in lines:
            print("  " + line)
        status = status or int(bool(lines))
    return status


if __name__ == "__main__":
    sys.exit(main())
