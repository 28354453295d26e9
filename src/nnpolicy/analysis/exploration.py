"""The exploration table as a page: ``nnpolicy explore``'s Markdown and JSON.

The table is measured by ``nnpolicy.experiments.exploration.exploration_table`` (how often one
pure-exploration episode reaches the goal, for each way of exploring, before anything is
learned); this module only writes it.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from nnpolicy.analysis.stats import interval_text
from nnpolicy.errors import NNPolicyError
from nnpolicy.files import write_json_atomic, write_text_atomic


def _short(env_id: str) -> str:
    return env_id.removeprefix("nnpolicy/").removesuffix("-v0").removeprefix("Sparse")


def _kind_rows(table: dict[str, Any], text: Callable[[dict[str, float]], str]) -> list[str]:
    """One markdown row per exploration kind: its label, then ``text`` of its cell per task."""
    tasks = [table["tasks"][env_id] for env_id in table["task_order"]]
    return [
        "| "
        + " | ".join([kind["label"], *(text(task["cells"][kind["name"]]) for task in tasks)])
        + " |"
        for kind in table["kinds"]
    ]


def markdown(table: dict[str, Any], command: str) -> str:
    """The table as a Markdown page, naming the ``command`` that wrote it."""
    tasks = {env_id: table["tasks"][env_id] for env_id in table["task_order"]}
    header = "| exploration | " + " | ".join(_short(t) for t in tasks) + " |"
    lines = [
        "# Exploration before any learning",
        "",
        "The chance that one pure-exploration episode reaches the goal (return >= "
        f"{table['threshold']:g}) on each task, with nothing stored yet, and its 95% Wilson "
        "interval. Written by",
        "",
        f"```bash\n{command}\n```",
        "",
        f"(seed {table['seed']}; the numbers are in `exploration.json` beside this page). "
        "Episode k of a cell is drawn as training episode k % 100 of iteration k // 100 of a "
        "run of that seed draws it while its buffer is empty, so the uniform row is exactly "
        "what the paper's variant explores with, and each noise row what `empty_buffer "
        "noise` with that noise explores with. Noise rows: the centre action (zero) plus the "
        "noise process alone, clipped to the action space; OU theta 0.15; sigma 0.2 is the "
        "protocol's, sigma 1 the full range of the normalised action. Holds are drawn as "
        "`explore_repeat_min`/`explore_repeat_max` draw them.",
        "",
        "Each row's `nnpolicy train` flags make training explore so while its buffer is "
        "empty (the noise rows with `--empty-buffer noise`, which leaves evaluation and "
        "everything after the first stored episode as it was).",
        "",
        "Episodes (horizon): "
        + ", ".join(f"{_short(t)} {v['episodes']} ({v['horizon']} steps)" for t, v in tasks.items())
        + ".",
        "",
        header,
        "|---|" + "---|" * len(tasks),
    ]
    lines += _kind_rows(table, lambda c: interval_text(c["rate"], c["low"], c["high"], 3))
    lines += [
        "",
        "Mean episode length (steps; an episode ends early on leaving Cart Pole's track, on "
        "Mountain Car's flag or rims):",
        "",
        header,
        "|---|" + "---|" * len(tasks),
    ]
    lines += _kind_rows(table, lambda c: f"{c['length_mean']:.0f}")
    lines += ["", "| exploration | `nnpolicy train` flags |", "|---|---|"]
    for kind in table["kinds"]:
        flags = f"`{kind['flags']}`" if kind["flags"] else "(the default)"
        lines.append(f"| {kind['label']} | {flags} |")
    return "\n".join(lines) + "\n"


def write_table(table: dict[str, Any], path: Path, command: str) -> tuple[Path, Path]:
    """Write ``path`` (Markdown) and the JSON beside it (same name, .json); returns both."""
    if path.suffix != ".md":
        raise NNPolicyError(f"--out {path} must name a .md file (the JSON goes beside it)")
    path.parent.mkdir(parents=True, exist_ok=True)
    data = {"command": command, **table}
    json_path = path.with_suffix(".json")
    write_json_atomic(json_path, data)
    write_text_atomic(path, markdown(table, command))
    return path, json_path
