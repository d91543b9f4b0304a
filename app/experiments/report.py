"""`report.md`: an experiment's results as tables, beside the paper's numbers, with its figures.

``results`` is the dict written to results.json: the run's settings, per algorithm and phase
a summary of steps per round and diagnostics, the two ratios the paper's claims rest on, and
the same for each ablation. Any value may be null (a missing phase gives no ratio): it prints
as "n/a". An interval is null with fewer than ``INTERVAL_SEEDS`` seeds: it prints as "not
enough seeds". A ratio is never shown without its 95 % interval, and with fewer than
``INTERVAL_SEEDS`` seeds the report says the comparison is not conclusive.

``adaptation_markdown`` writes the report of `pushlab experiment inject` the same way.
"""

from __future__ import annotations

from collections.abc import Callable

from ...robots.experiment import ABLATIONS, INTERVAL_SEEDS, PHASES

MISSING = "n/a"
NOT_ENOUGH_SEEDS = "not enough seeds"  # in place of an interval, from fewer than INTERVAL_SEEDS
FIGURE_CAPTIONS = {
    "fig9_steps_density.png": "Steps per round, untrained vs trained (Fig. 9)",
    "fig10_reward_per_round.png": "Average reward per step during training (Fig. 10)",
    "fig11_steps_density_seq_vs_single.png": "Trained steps per round, sequential vs single (Fig. 11)",
    "learning_curve.png": "Learning curve: steps per round during training",
    "ablation_trained_steps.png": "Trained steps per round, the default protocol beside its ablations",
    "ablation_learning_curves.png": "Learning curves: steps per training round, the default protocol beside its ablations",
}
PAPER_RATIOS = {  # name in results.json -> how the report names it, the paper's value
    "trained_over_untrained": ("trained / untrained", "about 1/3 = 0.33"),
    "single_over_sequential": ("single / sequential", "about 2.1"),
}
# The diagnostics table: key in results.json, column heading, how a value prints, what it means.
DIAGNOSTICS = (
    ("same_spot_picks_per_100_steps", "same-spot picks / 100 steps", "{:.1f}",
     "decision steps in which two robots picked the same contact spot, per 100 steps"),
    ("blocked_robot_periods_per_100_steps", "blocked robot-periods / 100 steps", "{:.1f}",
     "robot-periods in which a robot pushed nothing because another held its spot, per 100 steps"),
    ("ga_share", "GA share", "{:.1%}", "share of the steps whose pushes the GA chose (the rest: RL's)"),
    ("still_share", "still share", "{:.1%}", "share of the steps in which the box did not move (net force below friction)"),
    ("mean_tau", "mean tau", "{:.3f}", "mean Boltzmann temperature over the steps (high: near-random choices, low: greedy)"),
    ("coverage", "coverage", "{:.1%}",
     "per robot table, the share of the feasible Q entries of the visited states that learning has ever updated "
     "(a loaded knowledge base's non-zero entries count as updated); mean over the rounds"),
    ("coverage_last", "coverage, last round", "{:.1%}",
     "the same at each seed's last round, mean over seeds (for training: what the saved knowledge base covers)"),
    ("blind_share", "blind share", "{:.1%}",
     "per robot table, the share of the steps at which RL drew from a row learning had never set (the row under the "
     "predecessors' actions, for sequential's conditioned tables): a uniform choice among what was allowed, however low tau"),
)  # fmt: skip


def report_markdown(results: dict, figures: list[str]) -> bytes:
    """``report.md`` from ``results``, embedding ``figures`` (file names beside it)."""
    algorithms = results.get("algorithms", {})
    sections = [
        _header(results),
        _phase_table("## Steps per round", algorithms),
        _diagnostics_table("## What the robots did", algorithms) + "\n\n" + _diagnostics_legend(),
        _paper_table(results),
    ]
    sections += [_ablation_section(name, ablation, results) for name, ablation in (results.get("ablations") or {}).items()]
    if figures:
        sections.append(_figure_links(figures))
    return ("\n\n".join(sections) + "\n").encode("utf-8")


def _header(results: dict) -> str:
    rounds = results.get("rounds", {})
    lines = [
        f"# PushLab experiment report: {results.get('scenario', MISSING)}",
        "",
        f"- Scenario: {results.get('scenario', MISSING)}",
        f"- Seeds: {', '.join(str(seed) for seed in results.get('seeds', [])) or MISSING}",
        f"- Scale: {_number(results.get('scale'), '{:g}')}",
        "- Rounds per seed: " + ", ".join(f"{_number(rounds.get(phase), '{:.0f}')} {phase}" for phase in PHASES),
        f"- Config overrides: {', '.join(f'`{o}`' for o in results.get('overrides') or []) or 'none'}",
        f"- Temperature when a knowledge base is loaded: {results.get('tau_on_load', MISSING)}",
        f"- Ablations: {', '.join(results.get('ablations') or {}) or 'none'}",
        f"- Elapsed: {_duration(results.get('elapsed_s'))}",
    ]
    return "\n".join(lines + _interrupted(results))


def _phase_table(heading: str, algorithms: dict) -> str:
    lines = [
        heading,
        "",
        "| algorithm | phase | rounds | steps mean | median | std | 95 % CI of mean | success rate |",
        "|---|---|---:|---:|---:|---:|---:|---:|",
    ]
    for algorithm, phase, summary in _phases(algorithms):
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


def _diagnostics_table(heading: str, algorithms: dict) -> str:
    """What the robots did in each phase, pooled over its rounds and seeds."""
    lines = [
        heading,
        "",
        "| algorithm | phase | " + " | ".join(column for _, column, _, _ in DIAGNOSTICS) + " |",
        "|---|---|" + "---:|" * len(DIAGNOSTICS),
    ]
    for algorithm, phase, summary in _phases(algorithms):
        diagnostics = summary.get("diagnostics") or {}
        cells = [algorithm, phase, *(_diagnostic(diagnostics.get(key), pattern) for key, _, pattern, _ in DIAGNOSTICS)]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _diagnostics_legend() -> str:
    """What each column of the diagnostics tables means, one line each."""
    lines = [f"- *{column}*: {meaning}." for _, column, _, meaning in DIAGNOSTICS]
    return "\n".join([*lines, "- Coverage and the blind share list one share per robot table, separated by /."])


def _phases(algorithms: dict):
    """(algorithm, phase, summary) of every phase present, phases in protocol order."""
    for algorithm, phases in algorithms.items():
        for phase in PHASES:
            if phase in phases:
                yield algorithm, phase, phases[phase]


def _diagnostic(value, pattern: str) -> str:
    """One figure, or one per table joined by /."""
    if isinstance(value, list):
        return " / ".join(_number(v, pattern) for v in value)
    return _number(value, pattern)


def _paper_table(results: dict) -> str:
    def mean_steps(algorithm: str, phase: str) -> str:
        steps = _lookup(results, "algorithms", algorithm, phase, "steps") or {}
        return _with_interval(steps.get("mean"), steps.get("ci95"), _steps)

    def ratio(name: str) -> tuple[str, str, str]:
        what, paper = PAPER_RATIOS[name]
        return what, paper, _ratio_with_interval(_lookup(results, "ratios", name))

    rows = [
        ("Fig. 9 untrained mean steps", "about 1500", mean_steps("sequential", "untrained")),
        ("Fig. 9 trained mean steps", "about 500", mean_steps("sequential", "trained")),
        ratio("trained_over_untrained"),
        ("Fig. 11 sequential trained mean steps", "about 500", mean_steps("sequential", "trained")),
        ("Fig. 11 single trained mean steps", "about 1050", mean_steps("single", "trained")),
        ratio("single_over_sequential"),
    ]
    lines = ["## Beside the paper", "", "| what | paper | ours |", "|---|---:|---:|"]
    lines += [f"| {what} | {paper} | {ours} |" for what, paper, ours in rows]
    lines += [
        "",
        "Absolute step counts depend on the push period and the force scale of the simulation, "
        "so they need not match the paper's; the ratios are what this experiment reproduces.",
        *_inconclusive(results.get("ratios")),
    ]
    return "\n".join(lines)


def _ablation_section(name: str, ablation: dict, results: dict) -> str:
    """An ablation's ratios beside the default's and the paper's, then its own tables."""
    ablation_of = ABLATIONS.get(name)
    change = ablation_of.change.__doc__ if ablation_of is not None else ""
    kept = ""
    if ablation_of is not None and ablation_of.algorithms is not None:
        kept = f" Only {', '.join(ablation_of.algorithms)} ran again: the other algorithms' rows are the default's rounds."
    lines = [
        f"## Ablation: {name}",
        "",
        f"{change} Same scenario, seeds and protocol as above; its files are under `{name}/`, "
        f"its diagnostics columns read as above.{kept}",
        "",
        f"| ratio | paper | default | {name} |",
        "|---|---:|---:|---:|",
    ]
    lines += [
        f"| {what} | {paper} | {_ratio_with_interval(_lookup(results, 'ratios', key))} | {_ratio_with_interval(_lookup(ablation, 'ratios', key))} |"
        for key, (what, paper) in PAPER_RATIOS.items()
    ]
    lines += _inconclusive(ablation.get("ratios"))
    algorithms = ablation.get("algorithms", {})
    return "\n".join(
        [*lines, "", _phase_table(f"### Steps per round ({name})", algorithms), "", _diagnostics_table(f"### What the robots did ({name})", algorithms)]
    )


def _ratio_with_interval(found: dict | None) -> str:
    """A ratio with its 95 % interval; without an interval (too few seeds) the ratio is not
    shown, since a lone value beside the paper's would read as a result."""
    if found is None or found.get("value") is None:
        return MISSING
    if found.get("ci95") is None:
        return f"{MISSING} ({NOT_ENOUGH_SEEDS} for a 95 % CI)"
    return _with_interval(found["value"], found["ci95"], _ratio)


def _inconclusive(ratios: dict | None) -> list[str]:
    """The warning lines when the ratios rest on fewer than ``INTERVAL_SEEDS`` seeds (none otherwise)."""
    counts = [len(found.get("per_seed") or []) for found in (ratios or {}).values() if found]
    if not counts or min(counts) >= INTERVAL_SEEDS:
        return []
    seeds = min(counts)
    return [
        "",
        f"> **Not conclusive:** the ratios rest on {seeds} seed{'s' if seeds != 1 else ''}; "
        f"at least {INTERVAL_SEEDS} are needed before they can be compared with the paper's or with each other.",
    ]


def _figure_links(figures: list[str]) -> str:
    # Names relative to the report, so that the folder can be moved or published as a whole.
    links = [f"![{FIGURE_CAPTIONS.get(name, name.rsplit('.', 1)[0])}]({name})" for name in figures]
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
    return NOT_ENOUGH_SEEDS if ci is None else f"{show(ci[0])}–{show(ci[1])}"


def _with_interval(value: float | None, ci: list[float] | None, show: Callable[[float], str]) -> str:
    """``value`` followed by its 95 % interval, or by why there is none."""
    if value is None:
        return MISSING
    return f"{show(value)} ({NOT_ENOUGH_SEEDS} for a 95 % CI)" if ci is None else f"{show(value)} (95 % CI {_interval(ci, show)})"


def _duration(seconds: float | None) -> str:
    if seconds is None:
        return MISSING
    return f"{seconds:.0f} s" + (f" ({seconds / 60:.1f} min)" if seconds >= 60 else "")


# -- adaptation to an injection (`pushlab experiment inject`) ---------------------------------------


def adaptation_markdown(results: dict, figure: str) -> bytes:
    """``report.md`` of the adaptation experiment from its ``results`` (results.json), with
    ``figure`` (a file name beside it)."""
    conditions = results.get("conditions") or {}
    sections = [
        _adaptation_header(results),
        _adaptation_table("## Without and with the injection", {name: found.get("overall") or {} for name, found in conditions.items()}),
        _adaptation_legend(),
        _adaptation_table(
            "## Per seed",
            {f"{name}, seed {seed}": summary for name, found in conditions.items() for seed, summary in (found.get("per_seed") or {}).items()},
        ),
        f"## Figure\n\n![Distance of the box to the goal around the injection, without and with it]({figure})",
    ]
    return ("\n\n".join(sections) + "\n").encode("utf-8")


def _adaptation_header(results: dict) -> str:
    schedule = results.get("schedule") or {}
    provenance = results.get("provenance") or {}
    knowledge = (provenance.get("knowledge") or {}).get("path")
    lines = [
        f"# PushLab adaptation report: {results.get('scenario', MISSING)}",
        "",
        f"- Command: `{provenance.get('command', MISSING)}`",
        f"- Scenario: {results.get('scenario', MISSING)}; algorithm: {results.get('algorithm', MISSING)}",
        f"- Schedule: `{schedule.get('path', MISSING)}` ({schedule.get('description') or 'no description'})",
        f"- Rounds per seed: {_number(results.get('rounds'), '{:.0f}')}, of them changed by the schedule: "
        f"{len(results.get('injected_rounds') or [])}; seeds: {', '.join(str(s) for s in results.get('seeds', [])) or MISSING}",
        f"- Trained rounds reload: {f'`{knowledge}`' if knowledge else 'none (untrained only)'}",
        f"- Config overrides: {', '.join(f'`{o}`' for o in results.get('overrides') or []) or 'none'}",
        f"- Elapsed: {_duration(results.get('elapsed_s'))}",
    ]
    return "\n".join(lines + _interrupted(results))


def _adaptation_table(heading: str, summaries: dict[str, dict]) -> str:
    """One column per condition (or condition and seed), one row per measure."""

    def arms(key: str, pattern: str) -> Callable[[dict], str]:
        return lambda s: " / ".join(_number(_lookup(s, key, arm), pattern) for arm in ("without", "with"))

    def recovery(arm: str) -> Callable[[dict], str]:
        def cell(s: dict) -> str:
            found = _lookup(s, "recovery", arm) or {}
            return f"{_steps(found.get('mean'))} (median {_steps(found.get('median'))}), never: {found.get('never', MISSING)}"

        return cell

    def after(key: str) -> Callable[[dict], str]:
        return lambda s: " / ".join(_number(_lookup(s, "after_injection", arm, key), "{:.1%}") for arm in ("without", "with"))

    rows = [
        ("pairs measured (of all; ended before the injection; refused)",
         lambda s: f"{s.get('measured', MISSING)} (of {s.get('pairs', MISSING)}; {s.get('ended_before_injection', MISSING)}; {s.get('refused', MISSING)})"),
        ("extra steps, mean (95 % CI over seeds)", lambda s: extra_steps_text(s.get("extra_steps") or {})),
        ("extra steps, median over the pairs", lambda s: _number(_lookup(s, "extra_steps", "median"), "{:+.0f}")),
        ("steps per round, without / with", arms("steps", "{:.0f}")),
        ("success rate, without / with", arms("success_rate", "{:.0%}")),
        ("recovery steps with the injection, mean (median), never", recovery("with")),
        ("the same from that step without it", recovery("without")),
        ("GA share after the injection step, without / with", after("ga_share")),
        ("sweep share after the injection step, without / with", after("sweep_share")),
    ]  # fmt: skip
    names = list(summaries)
    lines = [heading, "", "| measure | " + " | ".join(names) + " |", "|---|" + "---:|" * len(names)]
    lines += [f"| {what} | " + " | ".join(cell(summaries[name]) for name in names) + " |" for what, cell in rows]
    return "\n".join(lines)


def extra_steps_text(found: dict) -> str:
    """A signed mean with its interval written out ("+12 (95 % CI -3 to +27)"): a dash between signed numbers misreads."""
    mean, ci = found.get("mean"), found.get("ci95")
    if mean is None:
        return MISSING
    return f"{mean:+.0f}" + (f" ({NOT_ENOUGH_SEEDS} for a 95 % CI)" if ci is None else f" (95 % CI {ci[0]:+.0f} to {ci[1]:+.0f})")


def _adaptation_legend() -> str:
    return "\n".join([
        "- *extra steps*: steps of a round with the injection minus steps of the same round (same random streams) without it; "
        f"the mean of the per-seed means, with the 95 % interval over them (none from fewer than {INTERVAL_SEEDS} seeds); "
        "rounds that lose their way and end at the step cap pull it up, the median much less.",
        "- *recovery*: decision steps from the injection step until the box's distance to the goal falls below its value at "
        "that step; without the injection, measured from the same step (how fast the box gains ground anyway). "
        "*never*: not by the round's end.",
        "- A pair is *measured* when the injection took place: the round lasted past the injection step and the world "
        "accepted the step's event. The other columns count measured pairs only.",
        "- *GA share*, *sweep share*: share of the decision steps from the injection step on that the GA won, "
        "and in which a robot swept, pooled over the rounds.",
    ])  # fmt: skip


def _interrupted(results: dict) -> list[str]:
    """The warning an interrupted experiment's report opens with (none when it finished)."""
    if results.get("complete") is False:
        return ["", "> **Interrupted:** the experiment did not finish; the numbers below cover only the rounds that ran."]
    return []
