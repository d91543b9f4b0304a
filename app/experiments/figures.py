"""The paper's Figs. 9-11 (Wang & de Silva 2008) and a learning curve, drawn from per-round results.

``runs`` maps algorithm -> phase -> one dict per seed of per-round lists
(``steps``, ``reward``, ``success``); ``ablations`` maps an ablation's name to its own
``runs``. A figure whose data are missing is not drawn.
Figures are built on ``matplotlib.figure.Figure`` directly: no pyplot, no global state.
``adaptation_figure`` draws `pushlab experiment inject`'s figure.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from matplotlib.axes import Axes
from matplotlib.colors import to_rgba
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

from ...core.files import Content
from ...core.qlearning import ALGORITHMS
from ...robots.experiment import runs_again

FIGURE_SIZE_IN = (7.0, 4.5)
DPI = 110
DENSITY_BINS = 40
ALGORITHM_COLORS = {"sequential": "tab:blue", "single": "tab:orange", "team": "tab:green"}
PHASE_COLORS = {"untrained": "tab:red", "trained": "tab:blue"}
PAPER = "Wang & de Silva 2008"


def figure_files(runs: dict, ablations: dict[str, dict] | None = None) -> dict[str, Content]:
    """Every figure whose data are present: file name -> what writes it (a PNG), in the order
    the report shows them."""
    drawings: dict[str, Callable[[dict], Figure | None]] = {
        "fig9_steps_density.png": _fig9_steps_density,
        "fig10_reward_per_round.png": _fig10_reward_per_round,
        "fig11_steps_density_seq_vs_single.png": _fig11_steps_density_seq_vs_single,
        "learning_curve.png": _learning_curve,
        "ablation_trained_steps.png": lambda default: _ablation_trained_steps(default, ablations or {}),
        "ablation_learning_curves.png": lambda default: _ablation_learning_curves(default, ablations or {}),
    }
    files: dict[str, Content] = {}
    for name, draw in drawings.items():
        figure = draw(runs)
        if figure is not None:
            files[name] = lambda f, figure=figure: figure.savefig(f, dpi=DPI, format="png")
    return files


def _fig9_steps_density(runs: dict) -> Figure | None:
    samples = {
        f"sequential, {phase}": (_pooled_steps(runs, "sequential", phase), PHASE_COLORS[phase])
        for phase in ("untrained", "trained")
    }
    if any(steps.size == 0 for steps, _ in samples.values()):
        return None
    return _density_figure(f"Sequential Q-learning: untrained vs trained\n(mirrors Fig. 9 of {PAPER})", samples)


def _fig11_steps_density_seq_vs_single(runs: dict) -> Figure | None:
    samples = {
        f"{algorithm}, trained": (steps, ALGORITHM_COLORS[algorithm])
        for algorithm in _algorithms(runs)
        if (steps := _pooled_steps(runs, algorithm, "trained")).size
    }
    if not {"sequential, trained", "single, trained"} <= samples.keys():
        return None
    return _density_figure(f"Trained robots: sequential vs single-agent Q-learning\n(mirrors Fig. 11 of {PAPER})", samples)


def _ablation_trained_steps(runs: dict, ablations: dict[str, dict]) -> Figure | None:
    """Trained steps per round of each algorithm, the default beside each ablation: whether
    what an ablation takes away (the GA, for rl-only) narrows the gap between the algorithms."""
    variants = {"default": runs, **ablations}
    boxes = [
        (algorithm, name, steps)
        for algorithm in ALGORITHMS
        for name, variant_runs in variants.items()
        if (steps := _pooled_steps(variant_runs, algorithm, "trained")).size
    ]
    if all(name == "default" for _, name, _ in boxes):
        return None
    figure, axes = _new_figure(
        "Trained steps per round: the default protocol beside its ablations\n(box: quartiles, line: median, dot: mean)"
    )
    drawn = axes.boxplot(
        [steps for _, _, steps in boxes], tick_labels=[f"{algorithm}\n{name}" for algorithm, name, _ in boxes],
        patch_artist=True, showmeans=True, medianprops={"color": "black"},
        meanprops={"marker": "o", "markerfacecolor": "black", "markeredgecolor": "black"},
    )  # fmt: skip
    for box, (algorithm, _, _) in zip(drawn["boxes"], boxes):
        color = ALGORITHM_COLORS[algorithm]
        box.set(facecolor=to_rgba(color, 0.3), edgecolor=color)
    axes.set_ylabel("steps per round")
    return figure


def _fig10_reward_per_round(runs: dict) -> Figure | None:
    return _training_curves(
        runs,
        _reward_per_step,
        title=f"Average reward per step of each training round\n(mirrors Fig. 10 of {PAPER})",
        quantity="mean reward per step",
    )


def _learning_curve(runs: dict) -> Figure | None:
    return _training_curves(runs, _steps, title="Learning curve: steps per round during training", quantity="steps per round")


def _density_figure(title: str, samples: dict[str, tuple[np.ndarray, str]]) -> Figure:
    """Histogram densities on shared bins, one per sample, each with a dashed line at its mean."""
    edges = np.histogram_bin_edges(np.concatenate([steps for steps, _ in samples.values()]), bins=DENSITY_BINS)
    figure, axes = _new_figure(title)
    for label, (steps, color) in samples.items():
        density, _ = np.histogram(steps, bins=edges, density=True)
        axes.stairs(
            density, edges, fill=True, facecolor=to_rgba(color, 0.3), edgecolor=color, linewidth=1.2,
            label=f"{label} ({steps.size} rounds)",
        )
        mean = steps.mean()
        axes.axvline(mean, color=color, linestyle="--", linewidth=1.5, label=f"{label}: mean {mean:.0f} steps per round")
    axes.set_xlabel("steps per round")
    axes.set_ylabel("probability density (per step)")
    axes.legend(fontsize="small")
    return figure


def _ablation_learning_curves(runs: dict, ablations: dict[str, dict]) -> Figure | None:
    """Steps per training round of every algorithm in the default protocol and of those each
    ablation ran again (dashed): the paper's claim of faster convergence, reading by reading."""
    curves = {algorithm: (seeds, ALGORITHM_COLORS[algorithm], "-") for algorithm in _algorithms(runs) if (seeds := _seeds(runs, algorithm, "training"))}
    again = {
        f"{algorithm}, {name}": (seeds, ALGORITHM_COLORS[algorithm], "--")
        for name, variant_runs in ablations.items()
        for algorithm in _algorithms(variant_runs)
        if runs_again(name, algorithm) and (seeds := _seeds(variant_runs, algorithm, "training"))
    }
    if not again:
        return None
    return _curves_figure({**curves, **again}, _steps, title="Learning curves: the default protocol beside its ablations", quantity="steps per round")


def _training_curves(runs: dict, series: Callable[[dict], np.ndarray], *, title: str, quantity: str) -> Figure | None:
    """Per algorithm over the training phase: the mean over seeds of ``series`` and its min..max band."""
    curves = {algorithm: (seeds, ALGORITHM_COLORS[algorithm], "-") for algorithm in _algorithms(runs) if (seeds := _seeds(runs, algorithm, "training"))}
    return _curves_figure(curves, series, title=title, quantity=quantity) if curves else None


def _curves_figure(curves: dict[str, tuple[list[dict], str, str]], series: Callable[[dict], np.ndarray], *, title: str, quantity: str) -> Figure:
    """One curve per entry (label -> the training phase's per-seed rounds, colour, line style):
    the mean over seeds of ``series``, moving-averaged, and its min..max band."""
    per_round = {label: (_per_round(seeds, series), color, style) for label, (seeds, color, style) in curves.items()}
    # One window for the whole figure, from the shortest phase, so that it fits every curve.
    window = max(1, min(rows.shape[1] for rows, _, _ in per_round.values()) // 50)
    figure, axes = _new_figure(title)
    for label, (rows, color, style) in per_round.items():
        smoothed = _moving_average(rows, window)
        last_rounds = np.arange(window, rows.shape[1] + 1)  # each point averages the rounds up to this one
        seeds = rows.shape[0]
        axes.plot(last_rounds, smoothed.mean(axis=0), color=color, linestyle=style, label=f"{label}: mean over {seeds} seeds")
        axes.fill_between(
            last_rounds, smoothed.min(axis=0), smoothed.max(axis=0), color=color, alpha=0.12 if style != "-" else 0.2, linewidth=0,
            label=f"{label}: min..max over {seeds} seeds",
        )
    axes.set_xlabel("training round")
    axes.xaxis.set_major_locator(MaxNLocator(integer=True))  # rounds are counted: no round 2.5
    axes.set_ylabel(f"{quantity}\n(moving average over {window} rounds)" if window > 1 else quantity)
    axes.legend(fontsize="small")
    return figure


def _new_figure(title: str) -> tuple[Figure, Axes]:
    figure = Figure(figsize=FIGURE_SIZE_IN, dpi=DPI, layout="constrained")
    axes = figure.add_subplot()
    axes.set_title(title, fontsize="medium")
    axes.grid(True, alpha=0.3)
    return figure, axes


def _algorithms(runs: dict) -> list[str]:
    """The algorithms present, always in the same order so that colours and legends match across figures."""
    return [algorithm for algorithm in ALGORITHMS if algorithm in runs]


def _seeds(runs: dict, algorithm: str, phase: str) -> list[dict]:
    """One phase's per-seed round lists, leaving out seeds that recorded no round."""
    return [seed for seed in runs.get(algorithm, {}).get(phase, []) if seed.get("steps")]


def _pooled_steps(runs: dict, algorithm: str, phase: str) -> np.ndarray:
    """Steps per round of one phase, all seeds together."""
    seeds = _seeds(runs, algorithm, phase)
    return np.concatenate([_steps(seed) for seed in seeds]) if seeds else np.empty(0)


def _per_round(seeds: list[dict], series: Callable[[dict], np.ndarray]) -> np.ndarray:
    """One row per seed, cut to the shortest seed: an interrupted experiment leaves its last seeds short."""
    rows = [series(seed) for seed in seeds]
    rounds = min(row.size for row in rows)
    return np.stack([row[:rounds] for row in rows])


def _steps(seed: dict) -> np.ndarray:
    return np.asarray(seed["steps"], dtype=float)


def _reward_per_step(seed: dict) -> np.ndarray:
    # A round can end before its first step (box already at the goal): count it as one step, reward 0.
    return np.asarray(seed["reward"], dtype=float) / np.maximum(_steps(seed), 1)


def _moving_average(rows: np.ndarray, window: int) -> np.ndarray:
    """Mean over each run of ``window`` consecutive rounds, along the last axis (full windows only)."""
    return np.lib.stride_tricks.sliding_window_view(rows, window, axis=-1).mean(axis=-1)


# -- adaptation to an injection (`pushlab experiment inject`) ---------------------------------------

ARM_COLORS = {"without": "tab:blue", "with": "tab:red"}


def adaptation_figure(windows: dict[str, dict[str, np.ndarray]], before: int) -> Figure:
    """Distance to the goal around the injection step, one panel per condition: per arm
    (without, with the schedule) the mean over the rounds and the band between their quartiles.

    ``windows``: condition -> arm -> one row per round of distances from ``before`` steps
    before the injection step on (NaN before a round began; a round that ended keeps its last
    distance)."""
    figure = Figure(figsize=(FIGURE_SIZE_IN[0] * (1 + 0.6 * (len(windows) - 1)), FIGURE_SIZE_IN[1]), dpi=DPI, layout="constrained")
    panels = figure.subplots(1, len(windows), sharey=True, squeeze=False)[0]
    figure.suptitle("Distance of the box to the goal around the injection\n(line: mean over the rounds, band: 25 %–75 % of them)",
                    fontsize="medium")  # fmt: skip
    for axes, (condition, arms) in zip(panels, windows.items()):
        for arm, rows in arms.items():
            seen = ~np.isnan(rows).all(axis=0) if rows.size else np.zeros(rows.shape[1], dtype=bool)
            if not seen.any():
                continue
            steps = np.arange(rows.shape[1])[seen] - before
            shown = rows[:, seen]
            color = ARM_COLORS[arm]
            low, high = np.nanpercentile(shown, [25, 75], axis=0)
            axes.fill_between(steps, low, high, color=color, alpha=0.2, linewidth=0)
            axes.plot(steps, np.nanmean(shown, axis=0), color=color, label=f"{arm} the injection ({rows.shape[0]} rounds)")
        axes.axvline(0, color="black", linestyle="--", linewidth=1, label="injection step")
        axes.set_title(condition, fontsize="medium")
        axes.set_xlabel("decision steps from the injection step")
        axes.grid(True, alpha=0.3)
        axes.legend(fontsize="small")
    panels[0].set_ylabel("distance of the box centre to the goal (units)")
    return figure
