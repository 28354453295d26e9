"""The difficulty card of a probe, computed from its files alone (``card.json``, ``.md``, ``.png``).

Every number comes from the files a probe leaves (``nnpolicy.probe.run``): the NN runs'
``metrics.jsonl`` and ``sticky.json``, the random runs' ``random.json`` and PPO's
``result.json``, read back with the settings in ``probe.json``; ``write_card`` redraws the card
from a probe folder without running anything.

What the card says, exactly:

- **Success** of an episode: its return is >= the threshold, or with success info its
  ``info["is_success"]`` held on one of its steps.
- **Random success chance**: the successful share of all exploring episodes of every seed's
  random run (uniform random actions), with a Clopper-Pearson 95% interval.
- **First success**: the first exploring (training) episode that succeeded. For random
  exploration, the environment steps up to the end of that episode; for NN-1 and NN-2, those
  at the end of the iteration whose training episodes held it (the metrics are per
  iteration). Wall time: the seconds of the iterations up to that one (for NN-1 and NN-2, their
  evaluation episodes included).
- **50% and 90% evaluation success**: the training steps and wall time at the end of the first
  iteration whose evaluation success rate reached the level.
- Each of these is given as the seeds that reached it (of all seeds) and the mean over those
  seeds with a 95% t-interval (``nnpolicy.analysis.stats.mean_ci``).
- **Final success**: a run's mean evaluation success over its last
  ``nnpolicy.analysis.stats.FINAL_ITERATIONS`` iterations; mean over seeds with a 95% interval.
  The **NN-1 minus NN-2 gap** is the same over the per-seed differences (paired by seed): how
  much the task punishes replaying a memory open loop.
- **Sticky actions**: the final (saved) policies evaluated with each previous action repeated
  with probability p (``policy.evaluate(episodes, sticky=p)``), mean over seeds with intervals.
- **Verdict** (``verdict``), in this order: *exploration-bound: no first success* when no
  random, NN-1 or NN-2 exploring episode of any seed succeeded; else *solved without
  optimisation* when NN-1's final success (mean over seeds) is >= ``SOLVED`` (0.5); else
  *solved only closed-loop* when NN-2's is; else *not solved within the budget* (a first
  success, but neither final success reaches ``SOLVED``).
- **With a preset** (``probe --preset NAME``), its NN-1 and NN-2 (those it is made for) get the
  same parts and rows beside the paper's, the preset's own verdict (the rule above, with the
  paper's policy for a kind the preset does not change), and the card says which of the
  policies solved the task: those whose final success (mean over seeds) is >= ``SOLVED``.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from scipy.stats import binomtest

from nnpolicy.analysis.stats import (
    FINAL_ITERATIONS,
    NORM,
    RATE,
    curve_band,
    final_value,
    first_iteration_reaching,
    mean_ci,
)
from nnpolicy.analysis.stats import interval_text as stats_interval_text
from nnpolicy.errors import NNPolicyError
from nnpolicy.experiments.paper_runs import STICKY_LEVELS
from nnpolicy.files import write_json_atomic, write_text_atomic
from nnpolicy.probe.run import RANDOM_FILE, Job, ProbeSettings, read_settings

CARD_FORMAT = "nnpolicy-probe-card"
SOLVED = 0.5
"""The final success (mean over seeds) at which a policy counts as solving the task."""
LEVELS = (0.5, 0.9)
"""The evaluation success levels whose first reaching the card times."""
VERDICTS = (
    "exploration-bound: no first success",
    "solved without optimisation",
    "solved only closed-loop",
    "not solved within the budget",
)
POLICY_LABELS = {"nn1": "NN-1", "nn2": "NN-2", "random": "random", "ppo": "PPO"}


def _interval(
    values: list[float], bounds: tuple[float, float] | None = None
) -> dict[str, float] | None:
    if not values:
        return None
    mean, low, high = mean_ci(values, bounds=bounds)
    return {"mean": mean, "low": low, "high": high}


def _reached(values: list[float | None], seeds: int) -> dict[str, Any]:
    """Seeds that reached a point, and the mean over those of when (None where none did)."""
    kept = [float(v) for v in values if v is not None]
    return {"seeds": len(kept), "of": seeds, "value": _interval(kept, NORM)}


def _json(path: Path) -> Any:
    try:
        return json.loads(path.read_text())
    except (json.JSONDecodeError, UnicodeDecodeError) as error:
        raise NNPolicyError(f"{path} is not valid JSON ({error}); the file is damaged") from None


def _missing(folder: Path, job: Job, what: str) -> NNPolicyError:
    return NNPolicyError(
        f"{folder / job.name} {what}: the probe has not finished; run the same probe again "
        "to finish it"
    )


def _nn_rows(folder: Path, settings: ProbeSettings, job: Job) -> list[dict[str, float]]:
    from nnpolicy.experiments.run_folder import read_metrics, read_spec

    run = folder / job.name
    read_spec(run)  # a clear error for a missing or damaged run
    rows = read_metrics(run)
    if len(rows) < settings.iterations:
        raise _missing(folder, job, f"has {len(rows)} of {settings.iterations} iterations")
    return rows[: settings.iterations]


def _sticky(folder: Path, job: Job) -> dict[float, float]:
    from nnpolicy.experiments.backends import STICKY_FILE

    path = folder / job.name / STICKY_FILE
    if not path.is_file():
        raise _missing(folder, job, f"has no {STICKY_FILE}")
    records = _json(path)
    try:
        return {float(r["sticky"]): float(r["success_rate"]) for r in records}
    except (TypeError, KeyError, ValueError):
        raise NNPolicyError(f"{path} must list sticky results; the file is damaged") from None


def _first_training_success(rows: list[dict[str, float]]) -> int | None:
    """The index of the first row whose training episodes held a success, or None."""
    for number, row in enumerate(rows):
        if row["train_success_rate"] > 0:
            return number
    return None


def _at(rows: list[dict[str, float]], number: int | None) -> tuple[float | None, float | None]:
    """Training steps and wall time at the end of row ``number`` (None, None for none)."""
    if number is None:
        return None, None
    wall = float(sum(row["wall_time_s"] for row in rows[: number + 1]))
    return float(rows[number]["env_steps"]), wall


def _policy_part(
    folder: Path, settings: ProbeSettings, kind: str, preset: str | None = None
) -> tuple[dict[str, Any], list[list[dict[str, float]]]]:
    seeds = range(settings.seeds)
    runs = [_nn_rows(folder, settings, Job(kind, seed, preset)) for seed in seeds]
    sticky = [_sticky(folder, Job(kind, seed, preset)) for seed in seeds]
    finals = [final_value(rows, "eval_success_rate") for rows in runs]
    final_returns = [final_value(rows, "eval_return_mean") for rows in runs]
    firsts = [_at(rows, _first_training_success(rows)) for rows in runs]
    part: dict[str, Any] = {
        "final_success": _interval(finals, RATE),
        "final_return": _interval(final_returns),
        "per_seed_final_success": finals,
        "first_success": {
            "env_steps": _reached([f[0] for f in firsts], settings.seeds),
            "wall_time_s": _reached([f[1] for f in firsts], settings.seeds),
        },
    }
    for level in LEVELS:
        found = []
        for rows in runs:
            iteration = first_iteration_reaching(rows, level)
            found.append(_at(rows, None if np.isnan(iteration) else int(iteration) - 1))
        part[f"success_{round(level * 100)}"] = {
            "env_steps": _reached([f[0] for f in found], settings.seeds),
            "wall_time_s": _reached([f[1] for f in found], settings.seeds),
        }
    levels = []
    for probability in STICKY_LEVELS:
        values = [s[probability] for s in sticky if probability in s]
        if len(values) != settings.seeds:
            raise NNPolicyError(f"a sticky.json of {kind} lacks the result at p={probability}")
        levels.append({"sticky": probability, "success": _interval(values, RATE)})
    part["sticky"] = levels
    return part, runs


def _succeeded(settings: ProbeSettings, returns: list[float], flags: list[bool]) -> np.ndarray:
    if settings.success == "info":
        return np.asarray(flags, dtype=bool)
    assert settings.threshold is not None
    return np.asarray(returns, dtype=np.float64) >= settings.threshold


def _random_part(folder: Path, settings: ProbeSettings) -> dict[str, Any]:
    successes, episodes = 0, 0
    steps_to_first: list[float | None] = []
    wall_to_first: list[float | None] = []
    for seed in range(settings.seeds):
        job = Job("random", seed)
        path = folder / job.name / RANDOM_FILE
        if not path.is_file():
            raise _missing(folder, job, f"has no {RANDOM_FILE}")
        data = _json(path)
        try:
            won = _succeeded(settings, data["returns"], data["is_success"])
            lengths = np.asarray(data["lengths"], dtype=np.int64)
            walls = np.asarray(data["iteration_wall_time_s"], dtype=np.float64)
            # written before train_steps: train_episodes episodes in every iteration
            counts = np.asarray(
                data.get("episodes_per_iteration")
                or [settings.train_episodes] * settings.iterations,
                dtype=np.int64,
            )
        except (KeyError, TypeError, ValueError):
            raise NNPolicyError(f"{path} lacks its episodes; the file is damaged") from None
        if (
            len(won) != len(lengths)
            or len(counts) != settings.iterations
            or len(walls) != settings.iterations
            or len(won) != int(counts.sum())
        ):
            raise NNPolicyError(f"{path} holds {len(won)} episodes, not the probe's; damaged")
        successes += int(won.sum())
        episodes += len(won)
        if won.any():
            first = int(np.argmax(won))
            steps_to_first.append(float(lengths[: first + 1].sum()))
            iteration = int(np.searchsorted(np.cumsum(counts), first, side="right"))
            wall_to_first.append(float(walls[: iteration + 1].sum()))
        else:
            steps_to_first.append(None)
            wall_to_first.append(None)
    interval = binomtest(successes, episodes).proportion_ci(0.95, method="exact")
    return {
        "episodes": episodes,
        "successes": successes,
        "chance": successes / episodes,
        "chance_low": float(interval.low),
        "chance_high": float(interval.high),
        "first_success": {
            "env_steps": _reached(steps_to_first, settings.seeds),
            "wall_time_s": _reached(wall_to_first, settings.seeds),
        },
    }


def _ppo_part(folder: Path, settings: ProbeSettings) -> dict[str, Any] | None:
    if not settings.ppo:
        return None
    from nnpolicy.experiments.parametric import read_result

    finals, returns, walls = [], [], []
    for seed in range(settings.seeds):
        job = Job("ppo", seed)
        result: dict[str, Any] | None = read_result(folder / job.name)
        if result is None:
            raise _missing(folder, job, "has no result.json")
        if "returns" not in result:
            raise NNPolicyError(f"{folder / job.name} has no per-episode returns; damaged")
        won = _succeeded(settings, result["returns"], result["successes"])
        finals.append(float(won.mean()))
        returns.append(float(result["return_mean"]))
        walls.append(float(result["wall_time_s"]))
    return {
        "steps": settings.budget,
        "per_seed_final_success": finals,
        "final_success": _interval(finals, RATE),
        "final_return": _interval(returns),
        "wall_time_s": _interval(walls),
    }


def _verdict(random: dict[str, Any], nn1: dict[str, Any], nn2: dict[str, Any]) -> str:
    found = random["successes"] > 0 or any(
        part["first_success"]["env_steps"]["seeds"] > 0 for part in (nn1, nn2)
    )
    if not found:
        return VERDICTS[0]
    if nn1["final_success"]["mean"] >= SOLVED:
        return VERDICTS[1]
    if nn2["final_success"]["mean"] >= SOLVED:
        return VERDICTS[2]
    return VERDICTS[3]


def verdict(card: dict[str, Any]) -> str:
    """The card's one-line verdict, by the rule of this module's docstring."""
    return _verdict(card["random"], card["nn1"], card["nn2"])


def preset_verdict(card: dict[str, Any]) -> str:
    """The same rule for the card's preset, the paper's policy for a kind it does not change."""
    parts = card["preset"]["policies"]
    return _verdict(card["random"], parts.get("nn1", card["nn1"]), parts.get("nn2", card["nn2"]))


def _curve(runs: list[list[dict[str, float]]]) -> dict[str, list[float]]:
    mean, low, high = curve_band(
        [[r["eval_success_rate"] for r in rows] for rows in runs], bounds=RATE
    )
    steps = np.mean([[r["env_steps"] for r in rows] for rows in runs], axis=0)
    return {
        "env_steps": steps.tolist(),
        "success_mean": mean.tolist(),
        "success_low": low.tolist(),
        "success_high": high.tolist(),
    }


def policies(card: dict[str, Any]) -> list[tuple[str, str, dict[str, Any]]]:
    """The card's NN policies as (key, label, part): the paper's NN-1 and NN-2, then the
    preset's (``nn1@PRESET``, ``NN-1 (PRESET)``).
    """
    found = [(kind, POLICY_LABELS[kind], card[kind]) for kind in ("nn1", "nn2")]
    preset = card.get("preset")
    if preset is not None:
        found += [
            (f"{kind}@{preset['name']}", f"{POLICY_LABELS[kind]} ({preset['name']})", part)
            for kind, part in preset["policies"].items()
        ]
    return found


def solved_by(card: dict[str, Any]) -> list[str]:
    """The labels of the card's NN policies whose final success is >= ``SOLVED``."""
    return [label for _, label, part in policies(card) if part["final_success"]["mean"] >= SOLVED]


def card_data(folder: Path) -> dict[str, Any]:
    """The card of the probe in ``folder``, from its files (see the module docstring)."""
    settings = read_settings(folder)
    card: dict[str, Any] = {"format": CARD_FORMAT, "settings": settings.to_dict()}
    card["settings"].pop("format")
    card["random"] = _random_part(folder, settings)
    curves: dict[str, Any] = {}
    for kind in ("nn1", "nn2"):
        card[kind], runs = _policy_part(folder, settings, kind)
        curves[kind] = _curve(runs)
    if settings.preset is not None:
        parts, preset_curves = {}, {}
        for kind in settings.preset_kinds:
            parts[kind], runs = _policy_part(folder, settings, kind, settings.preset)
            preset_curves[kind] = _curve(runs)
        card["preset"] = {"name": settings.preset, "policies": parts, "curves": preset_curves}
    gaps = [
        a - b
        for a, b in zip(
            card["nn1"]["per_seed_final_success"],
            card["nn2"]["per_seed_final_success"],
            strict=True,
        )
    ]
    card["gap_nn1_minus_nn2"] = _interval(gaps)
    card["ppo"] = _ppo_part(folder, settings)
    card["curves"] = curves
    card["verdict"] = verdict(card)
    if settings.preset is not None:
        card["preset"]["verdict"] = preset_verdict(card)
        card["solved_by"] = solved_by(card)
    return card


def write_card(folder: Path) -> Path:
    """Write the card of the probe in ``folder``: ``card.json``, ``.md``, ``.png``; the .md path."""
    card = card_data(folder)
    write_json_atomic(folder / "card.json", card)
    plot_card(card, folder / "card.png")
    path = folder / "card.md"
    write_text_atomic(path, card_markdown(card))
    return path


# ----- the page ------------------------------------------------------------------------------


def _success_text(settings: dict[str, Any]) -> str:
    if settings["success"] == "info":
        return "info['is_success'] held on a step"
    return f"return >= {settings['threshold']:g}"


def _options_lines(settings: dict[str, Any]) -> list[str]:
    options = settings.get("nn_options") or {}
    if not options:
        return []
    named = ", ".join(f"{name} {value}" for name, value in sorted(options.items()))
    return ["", f"NN-1 and NN-2 ran with {named} (the paper's defaults otherwise)."]


def interval_text(value: dict[str, float] | None, digits: int = 2) -> str:
    """A mean with its 95% interval, ``0.91 [0.90, 0.93]``; ``-`` for none."""
    if value is None:
        return "-"
    return stats_interval_text(value["mean"], value["low"], value["high"], digits)


def _when(part: dict[str, Any]) -> str:
    steps, wall = part["env_steps"], part["wall_time_s"]
    if steps["seeds"] == 0:
        return f"none of {steps['of']} seeds"
    s, w = steps["value"], wall["value"]
    return (
        f"{steps['seeds']}/{steps['of']} seeds: {s['mean']:,.0f} steps "
        f"[{s['low']:,.0f}, {s['high']:,.0f}], {w['mean']:.1f} s"
    )


def verdict_line(card: dict[str, Any]) -> str:
    """The verdict with the numbers behind it, in one line."""
    label, s = card["verdict"], card["settings"]
    budget = f"{s['seeds']} seeds x {s['budget']:,} steps"
    if label == VERDICTS[0]:
        return f"{label} (no random, NN-1 or NN-2 episode succeeded in {budget})"
    nn1, nn2 = card["nn1"]["final_success"]["mean"], card["nn2"]["final_success"]["mean"]
    line = f"{label} (final success NN-1 {nn1:.2f}, NN-2 {nn2:.2f}; {budget})"
    preset = card.get("preset")
    if preset is None:
        return line
    finals = ", ".join(
        f"{POLICY_LABELS[kind]} {part['final_success']['mean']:.2f}"
        for kind, part in preset["policies"].items()
    )
    solved = ", ".join(card["solved_by"]) or "none"
    return f"{line}; preset {preset['name']}: {preset['verdict']} ({finals}); solved by: {solved}"


def card_markdown(card: dict[str, Any]) -> str:
    """The card as a markdown page."""
    s, r = card["settings"], card["random"]
    if s.get("train_steps") is None:  # a probe written before train_steps
        exploring = f"{s['train_episodes']} exploring episodes of at most {s['horizon']:,} steps"
    else:
        exploring = (
            f"exploring episodes of at most {s['horizon']:,} steps, within "
            f"{s['train_steps']:,} steps each"
        )
    lines = [
        f"# Difficulty card: {s['env_id']}",
        "",
        f"**Verdict: {verdict_line(card)}**",
        "",
        f"Success: {_success_text(s)}. Budget: {s['budget']:,} environment steps of experience "
        f"per seed and method ({s['iterations']} iterations of {exploring}), {s['seeds']} seeds; "
        f"{s['eval_episodes']} evaluation episodes after each iteration. Intervals: 95%, over "
        "seeds.",
        *_options_lines(s),
        "",
        "## Random exploration",
        "",
        "| episodes | successes | chance [95% interval] |",
        "|---|---|---|",
        f"| {r['episodes']:,} | {r['successes']:,} | {r['chance']:.4f} "
        f"[{r['chance_low']:.4f}, {r['chance_high']:.4f}] |",
        "",
        "## Time to success",
        "",
        "| method | first success | 50% evaluation success | 90% evaluation success |",
        "|---|---|---|---|",
        f"| random | {_when(r['first_success'])} | - | - |",
    ]
    for _, label, p in policies(card):
        lines.append(
            f"| {label} | {_when(p['first_success'])} | {_when(p['success_50'])} "
            f"| {_when(p['success_90'])} |"
        )
    lines += [
        "",
        "Steps: environment steps of experience (random: to the end of the first successful "
        "episode; NN: to the end of the iteration in which it came). Seconds: wall time of the "
        "iterations up to then.",
        "",
        f"## Final success (last {FINAL_ITERATIONS} iterations)",
        "",
        "| method | success | return |",
        "|---|---|---|",
    ]
    for _, label, p in policies(card):
        lines.append(
            f"| {label} | {interval_text(p['final_success'])} "
            f"| {interval_text(p['final_return'])} |"
        )
    ppo = card["ppo"]
    if ppo is not None:
        lines.append(
            f"| PPO (Stable-Baselines3, {ppo['steps']:,} steps) "
            f"| {interval_text(ppo['final_success'])} "
            f"| {interval_text(ppo['final_return'])} |"
        )
    lines += [
        "",
        f"NN-1 minus NN-2 (open loop minus closed loop, paired by seed): "
        f"{interval_text(card['gap_nn1_minus_nn2'])}.",
    ]
    if ppo is None:
        lines += ["", "PPO: not run (it needs nnpolicy[baselines]; --no-ppo leaves it out)."]
    lines += [
        "",
        f"## Sticky actions (final policies, {s['sticky_episodes']} episodes each)",
        "",
        "| p | " + " | ".join(label for _, label, _ in policies(card)) + " |",
        "|---" * (1 + len(policies(card))) + "|",
    ]
    for levels in zip(*(p["sticky"] for _, _, p in policies(card)), strict=True):
        cells = " | ".join(interval_text(level["success"]) for level in levels)
        lines.append(f"| {levels[0]['sticky']:g} | {cells} |")
    lines += [
        "",
        "## Verdict rule",
        "",
        f"In this order: *{VERDICTS[0]}* when no random, NN-1 or NN-2 exploring episode of any "
        f"seed succeeded; *{VERDICTS[1]}* when NN-1's final success (mean over seeds) is >= "
        f"{SOLVED}; *{VERDICTS[2]}* when NN-2's is; else *{VERDICTS[3]}*." + _preset_rule(card),
        "",
        "![evaluation success against experience, and under sticky actions](card.png)",
        "",
    ]
    return "\n".join(lines)


def _preset_rule(card: dict[str, Any]) -> str:
    preset = card.get("preset")
    if preset is None:
        return ""
    return (
        f" The preset {preset['name']}'s verdict follows the same rule with its policies (the "
        "paper's for a kind it does not change); *solved by* lists the policies whose final "
        f"success is >= {SOLVED}."
    )


def plot_card(card: dict[str, Any], out: Path) -> Path:
    """Evaluation success against experience (left) and under sticky actions (right)."""
    figure = Figure(figsize=(10.0, 4.0))
    left, right = figure.subplots(1, 2)
    colours = {"nn1": "tab:blue", "nn2": "tab:orange"}
    preset = card.get("preset")
    drawn = [(kind, "-", POLICY_LABELS[kind], card["curves"][kind]) for kind in ("nn1", "nn2")]
    if preset is not None:  # the preset's policies dashed, in their kind's colour
        drawn += [
            (kind, "--", f"{POLICY_LABELS[kind]} ({preset['name']})", curve)
            for kind, curve in preset["curves"].items()
        ]
    for kind, style, label, curve in drawn:
        left.plot(
            curve["env_steps"],
            curve["success_mean"],
            marker="o",
            markersize=3,
            linestyle=style,
            color=colours[kind],
            label=label,
        )
        left.fill_between(
            curve["env_steps"],
            curve["success_low"],
            curve["success_high"],
            color=colours[kind],
            alpha=0.2,
        )
    left.axhline(card["random"]["chance"], color="grey", linestyle="--", label="random")
    ppo = card["ppo"]
    if ppo is not None:
        value = ppo["final_success"]
        left.errorbar(
            [ppo["steps"]],
            [value["mean"]],
            yerr=[[value["mean"] - value["low"]], [value["high"] - value["mean"]]],
            fmt="s",
            color="tab:green",
            label="PPO",
        )
    left.set_xlabel("environment steps of experience")
    left.set_ylabel("evaluation success rate")
    left.set_ylim(-0.02, 1.02)
    left.grid(alpha=0.3)
    left.legend(fontsize=8)
    left.set_title(card["settings"]["env_id"], fontsize=9)
    shown = [(kind, "-", POLICY_LABELS[kind], card[kind]) for kind in ("nn1", "nn2")]
    if preset is not None:
        shown += [
            (kind, "--", f"{POLICY_LABELS[kind]} ({preset['name']})", part)
            for kind, part in preset["policies"].items()
        ]
    offsets = np.linspace(-0.005, 0.005, len(shown))
    for offset, (kind, style, label, part) in zip(offsets, shown, strict=True):
        levels = part["sticky"]
        xs = [level["sticky"] + offset for level in levels]
        means = [level["success"]["mean"] for level in levels]
        errors = [
            [level["success"]["mean"] - level["success"]["low"] for level in levels],
            [level["success"]["high"] - level["success"]["mean"] for level in levels],
        ]
        right.errorbar(
            xs, means, yerr=errors, marker="o", linestyle=style, color=colours[kind], label=label
        )
    right.set_xlabel("sticky-action probability p")
    right.set_ylabel("success rate of the final policy")
    right.set_ylim(-0.02, 1.02)
    right.grid(alpha=0.3)
    right.legend(fontsize=8)
    figure.tight_layout()
    out.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(out, dpi=120)
    return out
