"""Where a run's time goes: shares of sampled stacks by component, from py-spy's folded output.

Usage: python scripts/profile_shares.py FILE.folded [...] [--json]

Record a running worker with ``py-spy record -p PID -d 45 -r 50 -f raw -o FILE.folded`` (and
``-f flamegraph -o FILE.svg`` for the picture). Each sampled stack is put in the component of
its innermost frame that belongs to one, looked for from the leaf outwards:
  search       faiss, and nnpolicy.index
  simulation   MuJoCo (mujoco, mujoco.batch, nnpolicy.rollout.mujoco_batch), Box2D and the
               tasks' own step code (nnpolicy.envs)
  gymnasium    Gymnasium's wrappers and checkers around a step
  learning     torch and Stable-Baselines3 (PPO's gradient steps)
  nnpolicy     the rest of nnpolicy's own Python: the protocol, noise, keys, the buffer
  other        everything else (numpy called from outside these, the interpreter, files)
Prints one row per file: samples and the share of each component; ``--functions N`` also
prints, per file, the N nnpolicy functions that most samples are inside (each sample counted for
the innermost nnpolicy function of its stack, lines of one function together).
"""

from __future__ import annotations

import argparse
import json
from collections import Counter
from pathlib import Path

COMPONENTS = (
    ("search", ("faiss", "nnpolicy/index/")),
    ("simulation", ("mujoco", "Box2D", "nnpolicy/envs/", "nnpolicy/rollout/mujoco_batch")),
    ("learning", ("torch/", "stable_baselines3/")),
    ("gymnasium", ("gymnasium/",)),
    ("nnpolicy", ("nnpolicy/",)),
)
NAMES = tuple(name for name, _ in COMPONENTS) + ("other",)


def component(stack: str) -> str:
    """The component of a folded stack (frames separated by ';', outermost first)."""
    for frame in reversed(stack.split(";")):
        for name, marks in COMPONENTS:
            if any(mark in frame for mark in marks):
                return name
    return "other"


def shares(path: Path) -> dict[str, float | int]:
    """Samples in ``path`` and each component's share of them."""
    counts: Counter[str] = Counter()
    for line in path.read_text().splitlines():
        stack, _, number = line.rpartition(" ")
        if stack:
            counts[component(stack)] += int(number)
    total = sum(counts.values())
    row: dict[str, float | int] = {"samples": total}
    row.update({name: counts[name] / total if total else 0.0 for name in NAMES})
    return row


def functions(path: Path) -> Counter[str]:
    """Samples per innermost nnpolicy function (``Class.method (file)``), from ``path``."""
    counts: Counter[str] = Counter()
    for line in path.read_text().splitlines():
        stack, _, number = line.rpartition(" ")
        ours = [frame for frame in stack.split(";") if "nnpolicy/" in frame]
        if ours:
            function, _, place = ours[-1].partition(" (")
            counts[f"{function} ({place.rsplit(':', 1)[0]})"] += int(number)
    return counts


def main() -> None:
    """Print the table."""
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawTextHelpFormatter
    )
    parser.add_argument("files", nargs="+", type=Path)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--functions", type=int, default=0, help="also the N nnpolicy functions most sampled"
    )
    args = parser.parse_args()
    rows = {path.stem: shares(path) for path in args.files}
    if args.json:
        print(json.dumps(rows))
        return
    print(f"{'profile':48s} {'samples':>7s} " + " ".join(f"{n:>10s}" for n in NAMES))
    for name, row in rows.items():
        cells = " ".join(f"{row[n]:10.1%}" for n in NAMES)
        print(f"{name:48s} {row['samples']:7d} {cells}")
    for path in args.files if args.functions else ():
        counts = functions(path)
        total = int(rows[path.stem]["samples"])
        print(f"\n{path.stem}: the {args.functions} nnpolicy functions most sampled")
        for function, number in counts.most_common(args.functions):
            print(f"  {number / total:6.1%}  {function}")


if __name__ == "__main__":
    main()
