"""`report.md`: an experiment's results as tables, beside the paper's numbers, with its figures.

``results`` is the dict written to results.json: the run's settings, per algorithm and phase
a summary of steps per round, and the two ratios the paper's claims rest on. Any value
may be null (one seed gives no interval, a missing phase gives no ratio): it prints as "n/a".
"""

from __future__ import annotations

import os
from collections.abc import Callable
from pathlib import Path

from robots.experiment import PHASES

MISSING = "n/a"
FIGURE_CAPTIONS = {
    "fig9_steps_density.png": "Steps per round, untrained vs trained (Fig. 9)",
    "fig10_reward_per_round.png": "Average reward per step during training (Fig. 10)",
    "fig11_steps_density_seq_vs_single.png": "Trained steps per round, sequential vs single (Fig. 11)",
    "learning_curve.png": "Learning curve: steps per round during training",
}


def write_report(out: Path, results: dict, figures: list[Path]) -> Path:
    """Write ``out/report.md`` from ``results``, embedding ``figures``; return its path."""
    sections = [_header(results), _phase_table(results), _paper_table(results)]
    if figures:
        sections.append(_figure_links(out, figures))
    out.mkdir(parents=True, exist_ok=True)
    path = out / "report.md"
    path.write_text("\n\n".join(sections) + "\n", encoding="utf-8")
    return path


def _header(results: dict) -> str:
    rounds = results.get("rounds", {})
    lines = [
        f"# PushLab experiment report: {results.get('scenario', MISSING)}",
        "",
        f"- Scenario: {results.get('scenario', MISSING)}",
        f"- Seeds: {', '.join(str(seed) for seed in results.get('seeds', [])) or MISSING}",
        f"- Scale: {_number(results.get('scale'), '{:g}')}",
        "- Rounds per seed: " + ", ".join(f"{_number(rounds.get(phase), '{:.0f}')} {phase}" for phase in PHASES),
        f"- Elapsed: {_duration(results.get('elapsed_s'))}",
    ]
    if results.get("complete") is False:
        lines += ["", "> **Interrupted:** the experiment did not finish; the numbers below cover only the rounds that ran."]
    return "\n".join(lines)


def _phase_table(results: dict) -> str:
    lines = [
        "## Steps per round",
        "",
        "| algorithm | phase | rounds | steps mean | median | std | 95 % CI of mean | success rate |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for algorithm, phases in results.get("algorithms", {}).items():
        for phase in PHASES:
            if phase not in phases:
                continue
            summary = phases[phase]
            steps = summary.get("steps", {})
            cells = [
                algorithm,
                phase,
                _number(summary.get("rounds"), "{:.0f}"),
                _steps(steps.get("mean")),
                _steps(steps.get("median")),
                _steps(steps.get("std")),
                _interval(steps.get("ci95"), _steps),
                _number(summary.get("success_rate"), "{:.1%}"),
            ]
            lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _paper_table(results: dict) -> str:
    def mean_steps(algorithm: str, phase: str) -> str:
        steps = _lookup(results, "algorithms", algorithm, phase, "steps") or {}
        return _with_interval(steps.get("mean"), steps.get("ci95"), _steps)

    def ratio(name: str) -> str:
        found = _lookup(results, "ratios", name) or {}
        return _with_interval(found.get("value"), found.get("ci95"), _ratio)

    rows = [
        ("Fig. 9 untrained mean steps", "about 1500", mean_steps("sequential", "untrained")),
        ("Fig. 9 trained mean steps", "about 500", mean_steps("sequential", "trained")),
        ("trained / untrained", "about 1/3 = 0.33", ratio("trained_over_untrained")),
        ("Fig. 11 sequential trained mean steps", "about 500", mean_steps("sequential", "trained")),
        ("Fig. 11 single trained mean steps", "about 1050", mean_steps("single", "trained")),
        ("single / sequential", "about 2.1", ratio("single_over_sequential")),
    ]
    lines = ["## Beside the paper", "", "| what | paper | ours |", "|---|---:|---:|"]
    lines += [f"| {what} | {paper} | {ours} |" for what, paper, ours in rows]
    lines += [
        "",
        "Absolute step counts depend on the push period and the force scale of the simulation, "
        "so they need not match the paper's; the ratios are what this experiment reproduces.",
    ]
    return "\n".join(lines)


def _figure_links(out: Path, figures: list[Path]) -> str:
    # Paths relative to the report, so that the folder can be moved or published as a whole.
    links = [
        f"![{FIGURE_CAPTIONS.get(figure.name, figure.stem)}]({Path(os.path.relpath(figure, out)).as_posix()})"
        for figure in figures
    ]
    return "\n\n".join(["## Figures", *links])


def _lookup(mapping: dict, *keys: str):
    """``mapping[k1][k2]...``, or None where a key is missing or a value is null."""
    for key in keys:
        if not isinstance(mapping, dict) or mapping.get(key) is None:
            return None
        mapping = mapping[key]
    return mapping


def _number(value, pattern: str) -> str:
    return MISSING if value is None else pattern.format(value)


def _steps(value: float | None) -> str:
    return _number(value, "{:.0f}")


def _ratio(value: float | None) -> str:
    return _number(value, "{:.2f}")


def _interval(ci: list[float] | None, show: Callable[[float], str]) -> str:
    return MISSING if ci is None else f"{show(ci[0])}–{show(ci[1])}"


def _with_interval(value: float | None, ci: list[float] | None, show: Callable[[float], str]) -> str:
    """``value`` followed by its 95 % interval when there is one."""
    if value is None:
        return MISSING
    return show(value) if ci is None else f"{show(value)} (95 % CI {_interval(ci, show)})"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return MISSING
    return f"{seconds:.0f} s" + (f" ({seconds / 60:.1f} min)" if seconds >= 60 else "")
