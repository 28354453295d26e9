"""A benchmark suite probed in one command: a card per task, and one table beside published returns.

``probe_suite`` probes every task of a suite (``SUITES``) into a folder of its own under the
suite's folder, with one budget and seed count for all, then writes ``suite.md`` and
``suite.json``: per task, the verdict, the random success chance, the final success and return
of NN-1, NN-2 and PPO, and two published returns of parametric agents at their own budgets (the
best agent listed, and PPO), copied from ``docs/results/probe/published-returns.md``, where each
has its source. The table is rebuilt from the cards' files alone (``write_suite``).

Success per task:
- the DeepMind Control Suite's sparse tasks pay 1 for each step inside the goal, so an episode
  succeeds when its return is >= 1: it reached the goal at least once;
- Gymnasium's tasks succeed at the ``reward_threshold`` of their Gymnasium registration.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from nnpolicy.errors import NNPolicyError
from nnpolicy.files import write_json_atomic, write_text_atomic

if TYPE_CHECKING:
    from nnpolicy.analysis.across_tasks import Across

SUITE_FORMAT = "nnpolicy-probe-suite"
PUBLISHED_PAGE = "docs/results/probe/published-returns.md"


@dataclass(frozen=True)
class Published:
    """One published return: the agent, the return, its budget and its source on the page."""

    agent: str
    value: float
    budget: str
    source: str


@dataclass(frozen=True)
class SuiteTask:
    """A task of a suite, the return that counts as success on it, and what was published."""

    env_id: str
    threshold: float
    best: Published
    ppo: Published

    @property
    def folder(self) -> str:
        """The probe folder's name under the suite's folder."""
        return self.env_id.replace("/", "-")


DMC_SPARSE = (
    SuiteTask(
        "dm_control/cartpole-swingup_sparse-v0",
        1.0,
        Published("D4PG", 788.5, "500k", "S1"),
        Published("PPO (CleanRL)", 51.34, "1M", "S5"),
    ),
    SuiteTask(
        "dm_control/pendulum-swingup-v0",
        1.0,
        Published("MPO", 828.0, "500k", "S1"),
        Published("PPO (CleanRL)", 242.81, "1M", "S5"),
    ),
    SuiteTask(
        "dm_control/acrobot-swingup_sparse-v0",
        1.0,
        Published("RPO (CleanRL)", 3.31, "8M", "S6"),
        Published("PPO (CleanRL)", 1.60, "1M", "S5"),
    ),
    SuiteTask(
        "dm_control/reacher-hard-v0",
        1.0,
        Published("DDPG", 973.6, "500k", "S1"),
        Published("PPO (CleanRL)", 443.80, "1M", "S5"),
    ),
    SuiteTask(
        "dm_control/ball_in_cup-catch-v0",
        1.0,
        Published("DMPO", 970.4, "500k", "S1"),
        Published("PPO (CleanRL)", 900.78, "1M", "S5"),
    ),
)
GYMNASIUM = (
    SuiteTask(
        "InvertedPendulum-v5",
        950.0,
        Published("TD3 (CleanRL, v4)", 968.99, "1M", "S4"),
        Published("PPO (CleanRL, v4)", 963.09, "1M", "S4"),
    ),
    SuiteTask(
        "MountainCarContinuous-v0",
        90.0,
        Published("ARS (zoo, 1 agent)", 96.672, "500k", "S3"),
        Published("PPO (zoo, 1 agent)", 88.343, "20k", "S3"),
    ),
    SuiteTask(
        "LunarLanderContinuous-v3",
        200.0,
        Published("TQC (zoo, 1 agent, v2)", 277.956, "500k", "S3"),
        Published("PPO (zoo, 1 agent, v2)", 270.863, "1M", "S3"),
    ),
    SuiteTask(
        "Swimmer-v5",
        360.0,
        Published("TRPO (zoo, 1 agent, v3)", 365.663, "1M", "S3"),
        Published("PPO (zoo, 1 agent, v3)", 281.561, "1M", "S3"),
    ),
)
SUITES: dict[str, tuple[SuiteTask, ...]] = {
    "dmc-sparse": DMC_SPARSE,
    "gymnasium": GYMNASIUM,
    "benchmarks": DMC_SPARSE + GYMNASIUM,
}
"""The suites ``nnpolicy probe --suite`` takes, by name."""


def suite_tasks(name: str) -> tuple[SuiteTask, ...]:
    """The tasks of the suite ``name``, or a one-line error naming the suites there are."""
    if name not in SUITES:
        raise NNPolicyError(f"unknown suite {name!r}; choose from {', '.join(SUITES)}")
    return SUITES[name]


def probe_suite(
    tasks: tuple[SuiteTask, ...],
    out: Path,
    *,
    on_task: Callable[[SuiteTask], None] | None = None,
    **settings: Any,
) -> Path:
    """Probe every task into ``out/<task folder>``, then write the suite's table; its path.

    ``settings`` are ``nnpolicy.probe.probe``'s (budget, seeds, iterations, eval_episodes,
    sticky_episodes, ppo, workers, on_plan, on_done), the same for every task. A task already
    probed with these settings is kept, a part-done one resumed, as ``probe`` does.
    """
    from nnpolicy.analysis.aggregates import require
    from nnpolicy.probe.run import probe

    if not tasks:
        raise NNPolicyError("a suite needs at least one task")
    require()  # the suite's table compares its tasks with rliable: refused before any run
    for task in tasks:
        if on_task is not None:
            on_task(task)
        probe(task.env_id, out / task.folder, threshold=task.threshold, **settings)
    return write_suite(tasks, out)


def export_suite(tasks: tuple[SuiteTask, ...], out: Path, target: Path) -> Path:
    """Export every task's finished probe (``nnpolicy.probe.run.export_probe``) from ``out`` to
    ``target``, then write the suite's table there; the table's path.
    """
    from nnpolicy.analysis.aggregates import require
    from nnpolicy.probe.run import export_probe

    require()
    for task in tasks:
        export_probe(out / task.folder, target / task.folder)
    return write_suite(tasks, target)


def suite_data(tasks: tuple[SuiteTask, ...], out: Path) -> dict[str, Any]:
    """The suite's table as plain data, from the task folders' files alone."""
    from nnpolicy.probe.card import SOLVED, card_data

    rows = []
    for task in tasks:
        folder = out / task.folder
        if not (folder / "probe.json").is_file():
            raise NNPolicyError(
                f"{folder} holds no probe; run the suite first (nnpolicy probe --suite ...)"
            )
        card = card_data(folder)
        rows.append(
            {
                "env_id": task.env_id,
                "threshold": task.threshold,
                "verdict": card["verdict"],
                "settings": card["settings"],
                "random_chance": card["random"]["chance"],
                "nn1": _finals(card["nn1"]),
                "nn2": _finals(card["nn2"]),
                "ppo": None if card["ppo"] is None else _finals(card["ppo"]),
                "published_best": asdict(task.best),
                "published_ppo": asdict(task.ppo),
            }
        )
        preset = card.get("preset")
        if preset is not None:  # only then, so a suite probed without one reads as before
            rows[-1]["preset"] = {
                "name": preset["name"],
                "verdict": preset["verdict"],
                "policies": {k: _finals(part) for k, part in preset["policies"].items()},
                "solved": [
                    kind
                    for kind, part in preset["policies"].items()
                    if part["final_success"]["mean"] >= SOLVED
                ],
                "paper_solved": [
                    kind for kind in ("nn1", "nn2") if card[kind]["final_success"]["mean"] >= SOLVED
                ],
            }
    return {"format": SUITE_FORMAT, "tasks": rows}


def _finals(part: dict[str, Any]) -> dict[str, Any]:
    return {
        "success": part["final_success"],
        "return": part["final_return"],
        "per_seed_success": part["per_seed_final_success"],
    }


ACROSS_FILE = "suite_across_tasks.png"
POLICIES = {"nn1": "NN-1", "nn2": "NN-2", "ppo": "PPO"}
PAIRS = (("nn1", "ppo"), ("nn2", "ppo"), ("nn1", "nn2"))


def _preset_name(data: dict[str, Any]) -> str | None:
    """The preset every task ran beside the paper's, or None (none, or not the same)."""
    names = {row["preset"]["name"] if "preset" in row else None for row in data["tasks"]}
    return names.pop() if len(names) == 1 else None


def labels(data: dict[str, Any]) -> dict[str, str]:
    """The suite's policies by key (``nn1@PRESET`` for a preset's), as the tables name them."""
    found = dict(POLICIES)
    preset = _preset_name(data)
    if preset is not None:
        for kind in data["tasks"][0]["preset"]["policies"]:
            found[f"{kind}@{preset}"] = f"{POLICIES[kind]} ({preset})"
    return found


def suite_across(data: dict[str, Any]) -> Across | None:
    """The suite's policies compared across its tasks (rliable's IQM, probability of
    improvement and performance profiles); PPO only where every task ran it; a preset every
    task ran, each of its policies against the paper's of the same kind.
    """
    from nnpolicy.analysis.across_tasks import across_tasks

    rows = data["tasks"]
    kinds = [k for k in POLICIES if all(row[k] is not None for row in rows)]
    finals = {k: {row["env_id"]: row[k]["per_seed_success"] for row in rows} for k in kinds}
    pairs = [pair for pair in PAIRS if set(pair) <= set(kinds)]
    preset = _preset_name(data)
    if preset is not None:
        for kind in rows[0]["preset"]["policies"]:
            key = f"{kind}@{preset}"
            finals[key] = {
                row["env_id"]: row["preset"]["policies"][kind]["per_seed_success"] for row in rows
            }
            pairs.append((key, kind))
    return across_tasks(finals, pairs, "suite-across")


def write_suite(tasks: tuple[SuiteTask, ...], out: Path) -> Path:
    """Write ``suite.json`` and ``suite.md`` in ``out`` from the task folders, with the
    across-task comparison and its figure; the .md path.
    """
    from nnpolicy.analysis.across_tasks import across_section, draw_across

    data = suite_data(tasks, out)
    across = suite_across(data)
    text = suite_markdown(data)
    if across is not None:
        data["across"] = [record.as_dict() for record in across.records]
        names = labels(data)
        draw_across(across, names, out / ACROSS_FILE)
        text += "\n" + across_section(across, names, ACROSS_FILE, "## Across tasks")
    write_json_atomic(out / "suite.json", data)
    path = out / "suite.md"
    write_text_atomic(path, text)
    return path


def _policy_cell(part: dict[str, Any] | None) -> str:
    from nnpolicy.probe.card import interval_text

    if part is None:
        return "-"
    return f"{interval_text(part['success'], 2)}; return {interval_text(part['return'], 1)}"


def suite_markdown(data: dict[str, Any]) -> str:
    """The suite's table in markdown."""
    lines = [
        "# Difficulty cards of a task suite",
        "",
        "Final success (mean over seeds, 95% interval) and final return of each policy at the "
        "probe's budget; each task's own card is in its folder. The published returns are of "
        f"parametric agents at their own budgets, from `{PUBLISHED_PAGE}` (its source ids).",
        "",
        "| task | success when | budget x seeds | verdict | random chance | NN-1 | NN-2 | PPO "
        "| published: best | published: PPO |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in data["tasks"]:
        s = row["settings"]
        best, ppo = row["published_best"], row["published_ppo"]
        lines.append(
            f"| {row['env_id']} | return >= {row['threshold']:g} "
            f"| {s['budget']:,} x {s['seeds']} | {row['verdict']} "
            f"| {row['random_chance']:.3f} | {_policy_cell(row['nn1'])} "
            f"| {_policy_cell(row['nn2'])} | {_policy_cell(row['ppo'])} "
            f"| {best['agent']}: {best['value']:g} at {best['budget']} ({best['source']}) "
            f"| {ppo['agent']}: {ppo['value']:g} at {ppo['budget']} ({ppo['source']}) |"
        )
    return "\n".join(lines + _preset_lines(data)) + "\n"


def _preset_lines(data: dict[str, Any]) -> list[str]:
    """The preset's table beside the paper's, and how many tasks each solved."""
    from nnpolicy.probe.card import SOLVED

    rows = [row for row in data["tasks"] if "preset" in row]
    if not rows:
        return []
    names = sorted({row["preset"]["name"] for row in rows})
    lines = [
        "",
        f"## With the preset{'s' if len(names) > 1 else ''} {', '.join(names)}",
        "",
        f"Its NN policies beside the paper's, the same budget and seeds; solved: final success "
        f">= {SOLVED} (mean over seeds).",
        "",
        "| task | preset | its verdict | NN-1 | NN-2 | solved by the paper's | by the preset's |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        preset = row["preset"]
        cells = " | ".join(_policy_cell(preset["policies"].get(kind)) for kind in ("nn1", "nn2"))
        lines.append(
            f"| {row['env_id']} | {preset['name']} | {preset['verdict']} | {cells} "
            f"| {_kinds_text(preset['paper_solved'])} | {_kinds_text(preset['solved'])} |"
        )
    paper = sum(bool(row["preset"]["paper_solved"]) for row in rows)
    ours = sum(bool(row["preset"]["solved"]) for row in rows)
    lines += [
        "",
        f"Tasks solved by one of the paper's policies: {paper} of {len(rows)}; by one of the "
        f"preset's: {ours} of {len(rows)}.",
    ]
    return lines


def _kinds_text(kinds: list[str]) -> str:
    return ", ".join(POLICIES[kind] for kind in kinds) or "none"
