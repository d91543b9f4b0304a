"""Figures and report.md from synthetic results: what is written, what is skipped, how numbers read."""

from __future__ import annotations

import copy
import re

import numpy as np
import pytest

from pushlab.app.experiments.figures import _learning_curve, figure_files
from pushlab.app.experiments.report import extra_steps_text, report_markdown
from pushlab.robots.experiment import phase_summary
from pushlab.core.files import write_atomically

FIGURES = ("fig9_steps_density.png", "fig10_reward_per_round.png", "fig11_steps_density_seq_vs_single.png", "learning_curve.png")
ROUNDS = 40
SEEDS = 3
# Typical steps per round: trained robots need far fewer than untrained ones, single-agent ones about twice as many.
TYPICAL_STEPS = {"sequential": (1500, 500), "single": (1500, 1050)}


def _phase(rng: np.random.Generator, typical_steps: np.ndarray) -> dict:
    steps = np.maximum(1, rng.normal(typical_steps, 0.15 * typical_steps)).round().astype(int)
    reward = rng.normal(3.0, 0.2, steps.size)
    return {"steps": steps.tolist(), "reward": reward.tolist(), "success": (steps < 2000).tolist()}


@pytest.fixture
def runs() -> dict:
    rng = np.random.default_rng(0)
    runs = {}
    for algorithm, (untrained, trained) in TYPICAL_STEPS.items():
        typical = {
            "untrained": np.full(ROUNDS, float(untrained)),
            "training": np.linspace(untrained, trained, ROUNDS),
            "trained": np.full(ROUNDS, float(trained)),
        }
        runs[algorithm] = {phase: [_phase(rng, steps) for _ in range(SEEDS)] for phase, steps in typical.items()}
    return runs


DIAGNOSTICS = {
    "same_spot_picks_per_100_steps": 3.25,
    "blocked_robot_periods_per_100_steps": 4.5,
    "ga_share": 0.3012,
    "still_share": 0.125,
    "mean_tau": 0.5123,
    "coverage": [0.4, 0.25],
    "coverage_last": [0.5, 0.375],
    "blind_share": [0.9, 0.985],
}


def _summary(mean: float, ci: list[float] | None) -> dict:
    return {
        "rounds": 150, "steps": {"mean": mean, "median": mean - 20, "std": 150.4, "ci95": ci}, "success_rate": 0.96,
        "reward_per_step": 0.004, "diagnostics": dict(DIAGNOSTICS),
    }  # fmt: skip


@pytest.fixture
def results() -> dict:
    return {
        "scenario": "paper-8b",
        "seeds": [0, 1, 2],
        "scale": 0.1,
        "rounds": {"untrained": 50, "training": 100, "trained": 50},
        "algorithms": {
            "sequential": {
                "untrained": _summary(1487.6, [1400.2, 1575.0]),
                "training": _summary(903.1, [850.0, 960.0]),
                "trained": _summary(512.4, [480.4, 544.6]),
            },
            "single": {
                "untrained": _summary(1490.0, [1410.0, 1570.0]),
                "training": _summary(1220.0, [1150.0, 1290.0]),
                "trained": _summary(1063.5, None),
            },
        },
        "overrides": [],
        "tau_on_load": "restart",
        "ratios": {
            "trained_over_untrained": {"value": 0.3456, "ci95": [0.31, 0.38], "per_seed": [0.33, 0.34, 0.37]},
            "single_over_sequential": {"value": 2.0755, "ci95": None, "per_seed": [2.0755]},
        },
        "ablations": {},
        "elapsed_s": 812.3,
        "complete": True,
    }


def _png_size(data: bytes) -> tuple[int, int]:
    """Width and height from a PNG's IHDR chunk."""
    return int.from_bytes(data[16:20], "big"), int.from_bytes(data[20:24], "big")


def _section(text: str, heading: str) -> str:
    """The text from the line ``heading`` to the next heading of the same or a higher level."""
    level = heading.split(" ")[0]
    lines = text.splitlines()
    start = lines.index(heading)
    end = next((i for i in range(start + 1, len(lines)) if re.match(rf"#{{1,{len(level)}}} ", lines[i])), len(lines))
    return "\n".join(lines[start:end])


def _cells(text: str, *first: str) -> list[str]:
    """The cells after ``first`` of the one table row that starts with ``first``."""
    prefix = "| " + " | ".join(first) + " |"
    (row,) = [line for line in text.splitlines() if line.startswith(prefix)]
    return [cell.strip() for cell in row[len(prefix) : -1].split("|")]


def write_figures(out, runs, ablations=None):
    """The figures written into ``out`` as the experiment writes them; their paths."""
    files = {out / name: content for name, content in figure_files(runs, ablations).items()}
    out.mkdir(parents=True, exist_ok=True)
    write_atomically(files)
    return list(files)


def report(results, figures=()) -> str:
    return report_markdown(results, list(figures)).decode("utf-8")


# --- figures


def test_all_four_figures_are_written_as_pngs(tmp_path, runs):
    written = write_figures(tmp_path, runs)

    assert written == [tmp_path / name for name in FIGURES]
    assert sorted(path.name for path in tmp_path.iterdir()) == sorted(FIGURES)
    for path in written:
        data = path.read_bytes()
        assert data.startswith(b"\x89PNG"), path.name
        assert len(data) > 10_000, path.name
        assert _png_size(data) == (770, 495), path.name  # 7 x 4.5 in at 110 dpi


def test_without_trained_rounds_the_density_figures_are_skipped(tmp_path, runs):
    for phases in runs.values():
        del phases["trained"]

    written = write_figures(tmp_path, runs)

    assert [path.name for path in written] == ["fig10_reward_per_round.png", "learning_curve.png"]
    assert sorted(path.name for path in tmp_path.iterdir()) == ["fig10_reward_per_round.png", "learning_curve.png"]


def test_without_a_single_agent_run_fig11_is_skipped(tmp_path, runs):
    del runs["single"]

    written = write_figures(tmp_path, runs)

    assert [path.name for path in written] == ["fig9_steps_density.png", "fig10_reward_per_round.png", "learning_curve.png"]


def test_seeds_cut_short_by_an_interruption_still_give_training_curves(tmp_path, runs):
    last_seed = runs["sequential"]["training"][-1]
    for series in last_seed.values():
        del series[ROUNDS // 2 :]
    runs["single"]["training"].append({"steps": [], "reward": [], "success": []})

    written = write_figures(tmp_path, runs)

    assert [path.name for path in written] == list(FIGURES)


def test_an_ablation_adds_figures_of_trained_steps_and_learning_curves_beside_the_default(tmp_path, runs):
    ablation = copy.deepcopy(runs)

    written = write_figures(tmp_path, runs, {"rl-only": ablation})

    assert [path.name for path in written] == [*FIGURES, "ablation_trained_steps.png", "ablation_learning_curves.png"]
    assert _png_size((tmp_path / "ablation_trained_steps.png").read_bytes()) == (770, 495)
    assert _png_size((tmp_path / "ablation_learning_curves.png").read_bytes()) == (770, 495)
    assert write_figures(tmp_path / "none", runs, {"rl-only": {}}) == [tmp_path / "none" / name for name in FIGURES]


def test_the_learning_curves_of_an_ablation_that_runs_only_sequential_again(runs):
    from pushlab.app.experiments.figures import _ablation_learning_curves

    figure = _ablation_learning_curves(runs, {"own-tables": copy.deepcopy(runs)})
    labels = [line.get_label() for line in figure.axes[0].get_lines()]
    assert labels == [f"{name}: mean over {len(runs['sequential']['training'])} seeds" for name in ("sequential", "single", "sequential, own-tables")]
    assert [line.get_linestyle() for line in figure.axes[0].get_lines()] == ["-", "-", "--"]


@pytest.mark.parametrize(("rounds", "ylabel"), [(3, "steps per round"), (40, "steps per round"), (120, "steps per round\n(moving average over 2 rounds)")])
def test_the_learning_curve_counts_whole_rounds_and_names_an_average_only_over_two_or_more(rounds, ylabel):
    rng = np.random.default_rng(1)
    runs = {"sequential": {"training": [_phase(rng, np.linspace(1500, 500, rounds)) for _ in range(SEEDS)]}}

    axes = _learning_curve(runs).axes[0]

    ticks = [t for t in axes.get_xticks() if axes.get_xlim()[0] <= t <= axes.get_xlim()[1]]
    assert len(ticks) >= 2 and all(t == round(t) for t in ticks), ticks  # no round 1.5
    assert axes.get_ylabel() == ylabel
    assert axes.lines[0].get_xdata()[0] == (1 if rounds < 100 else 2)  # a point per round, or per full window


def test_empty_runs_write_nothing(tmp_path):
    assert write_figures(tmp_path, {}) == []
    assert list(tmp_path.iterdir()) == []


# --- report


def test_report_is_markdown_with_a_title(results):
    assert report(results).startswith("# ")


def test_header_gives_the_settings(results):
    text = report(results)

    assert "paper-8b" in text
    assert "Seeds: 0, 1, 2" in text
    assert "Scale: 0.1" in text
    assert "50 untrained, 100 training, 50 trained" in text
    assert "812 s" in text


def test_header_gives_the_settings_results_json_records(results):
    results["overrides"] = ["learning.tau_on_load=restore", "rounds.step_cap=900"]
    results["tau_on_load"] = "restore"

    text = report(results)

    assert "- Config overrides: `learning.tau_on_load=restore`, `rounds.step_cap=900`" in text
    assert "- Temperature when a knowledge base is loaded: restore" in text
    assert "- Ablations: none" in text


def test_phase_table_rounds_steps_to_whole_numbers(results):
    text = report(results)

    assert _cells(_section(text, "## Steps per round"), "sequential", "trained") == ["150", "512", "492", "150", "480–545", "96.0%"]


def test_phase_table_says_not_enough_seeds_for_a_null_interval(results):
    text = report(results)

    assert _cells(_section(text, "## Steps per round"), "single", "trained")[4] == "not enough seeds"


def test_two_seeds_far_apart_give_not_enough_seeds_rather_than_a_negative_interval(results):
    # Mean steps 534 from seeds of 409 and 659: Student's t for two seeds would print -1054–2122.
    per_seed = [{"steps": [steps], "reward": [1.0], "success": [True], "diagnostics": []} for steps in (409, 659)]
    results["algorithms"]["sequential"]["untrained"] = phase_summary(per_seed)

    text = report(results)

    assert _cells(_section(text, "## Steps per round"), "sequential", "untrained") == ["2", "534", "534", "125", "not enough seeds", "100.0%"]
    assert _cells(text, "Fig. 9 untrained mean steps") == ["about 1500", "534 (not enough seeds for a 95 % CI)"]
    assert "1054" not in text and "2122" not in text


def test_extra_steps_say_when_there_are_too_few_seeds_for_an_interval():
    assert extra_steps_text({"mean": 35.0, "ci95": None, "per_seed": [40.0, 30.0]}) == "+35 (not enough seeds for a 95 % CI)"
    assert extra_steps_text({"mean": 20.0, "ci95": [-44.5, 84.5], "per_seed": [35.0, -10.0, 35.0]}) == "+20 (95 % CI -44 to +84)"
    assert extra_steps_text({"mean": None, "ci95": None, "per_seed": []}) == "n/a"


def test_diagnostics_table_gives_every_figure_per_algorithm_and_phase_and_says_what_it_means(results):
    results["algorithms"]["single"]["training"]["diagnostics"]["ga_share"] = None

    table = _section(report(results), "## What the robots did")

    assert _cells(table, "sequential", "untrained") == ["3.2", "4.5", "30.1%", "12.5%", "0.512", "40.0% / 25.0%", "50.0% / 37.5%", "90.0% / 98.5%"]
    assert _cells(table, "single", "training")[2] == "n/a"
    for column in ("same-spot picks / 100 steps", "blocked robot-periods / 100 steps", "GA share", "still share", "mean tau", "coverage", "coverage, last round", "blind share"):
        assert f"- *{column}*: " in table, column


def test_beside_the_paper_gives_paper_values_and_ours(results):
    text = report(results)

    assert _cells(text, "Fig. 9 untrained mean steps") == ["about 1500", "1488 (95 % CI 1400–1575)"]
    assert _cells(text, "Fig. 9 trained mean steps") == ["about 500", "512 (95 % CI 480–545)"]
    assert _cells(text, "trained / untrained") == ["about 1/3 = 0.33", "0.35 (95 % CI 0.31–0.38)"]
    assert _cells(text, "Fig. 11 sequential trained mean steps") == ["about 500", "512 (95 % CI 480–545)"]
    assert _cells(text, "Fig. 11 single trained mean steps") == ["about 1050", "1064 (not enough seeds for a 95 % CI)"]
    assert "the ratios are what" in text


def test_a_ratio_is_never_beside_the_papers_without_its_interval(results):
    text = report(results)

    # One seed behind single / sequential: no interval, so no bare value beside the paper's 2.1.
    assert _cells(text, "single / sequential") == ["about 2.1", "n/a (not enough seeds for a 95 % CI)"]
    assert "2.08" not in text


def test_fewer_than_three_seeds_are_not_conclusive(results):
    two_seeds = report(results)
    for found in results["ratios"].values():
        found.update(ci95=[0.1, 3.0], per_seed=[1.0, 2.0, 3.0])
    three_seeds = report(results)

    assert "**Not conclusive:** the ratios rest on 1 seed;" in _section(two_seeds, "## Beside the paper")
    assert "Not conclusive" not in three_seeds


def test_an_ablation_gets_its_ratios_beside_the_defaults_and_its_own_tables(results):
    ablation = {"algorithms": copy.deepcopy(results["algorithms"]), "ratios": copy.deepcopy(results["ratios"])}
    ablation["ratios"]["single_over_sequential"] = {"value": 1.4321, "ci95": [1.2, 1.7], "per_seed": [1.3, 1.4, 1.6]}
    ablation["algorithms"]["sequential"]["trained"]["diagnostics"]["ga_share"] = 0.0
    results["ablations"] = {"rl-only": ablation}

    text = report(results)
    section = _section(text, "## Ablation: rl-only")

    assert "- Ablations: rl-only" in text
    assert "the GA never executes" in section and "`rl-only/`" in section
    assert _cells(section, "single / sequential") == ["about 2.1", "n/a (not enough seeds for a 95 % CI)", "1.43 (95 % CI 1.20–1.70)"]
    assert _cells(section, "trained / untrained") == ["about 1/3 = 0.33", *["0.35 (95 % CI 0.31–0.38)"] * 2]
    assert _cells(_section(text, "### Steps per round (rl-only)"), "sequential", "trained")[1] == "512"
    assert _cells(_section(text, "### What the robots did (rl-only)"), "sequential", "trained")[2] == "0.0%"


def test_a_null_ratio_prints_as_na(results):
    results["ratios"]["single_over_sequential"] = None

    text = report(results)

    assert _cells(text, "single / sequential") == ["about 2.1", "n/a"]


def test_only_the_figures_passed_are_linked_relative_to_the_report(results):
    text = report(results, ["fig9_steps_density.png", "learning_curve.png"])

    assert re.findall(r"!\[[^\]]+\]\(([^)]+)\)", text) == ["fig9_steps_density.png", "learning_curve.png"]


def test_no_figures_no_image_links(results):
    text = report(results)

    assert "![" not in text


def test_an_interrupted_experiment_is_flagged(results):
    complete = report(results)
    results["complete"] = False
    interrupted = report(results)

    assert "interrupted" not in complete.lower()
    assert "**Interrupted:**" in interrupted
