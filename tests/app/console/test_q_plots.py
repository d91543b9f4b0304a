"""The Q tables as Plotly figures: named axes, gaps where nothing can be chosen, hover with Q
and P(a), the bars of the distribution drawn from, the chosen cell framed."""

from __future__ import annotations

import json

import numpy as np
from pushlab.app.console.q_plots import q_figure_json
from pushlab.app.console.snapshot import QView

NAMES = ("right mid low", "right mid high", "top mid low", "sweep", "hold")


def figure(view: QView) -> tuple[dict, dict, dict]:
    fig = json.loads(q_figure_json(view, NAMES, "r1"))
    heatmap, bars = fig["data"]
    return fig["layout"], heatmap, bars


def test_one_robots_table_is_a_row_over_its_named_actions():
    values = np.array([0.5, 1.25, -np.inf, 2.0, -np.inf])
    p = np.array([0.2, 0.3, 0.0, 0.5, 0.0])
    layout, heatmap, bars = figure(QView("r1", values, (3,), p))
    assert heatmap["x"] == list(NAMES) and heatmap["y"] == ["r1"]
    assert heatmap["z"] == [[0.5, 1.25, None, 2.0, None]]  # left out: the dark background shows
    assert heatmap["customdata"] == [[0.2, 0.3, None, 0.5, None]]
    assert "Q = %{z" in heatmap["hovertemplate"] and "P(a) = %{customdata" in heatmap["hovertemplate"]
    assert heatmap["colorbar"]["title"]["text"] == "Q" and heatmap["hoverongaps"] is False
    assert bars["x"] == list(NAMES) and bars["y"] == [0.2, 0.3, 0.0, 0.5, 0.0]
    frames = layout["shapes"][1:]  # after the bars' white background
    assert [(f["x0"], f["x1"]) for f in frames] == [(2.5, 3.5)] * 2  # the chosen action, in the table and its bar
    assert (frames[0]["y0"], frames[0]["y1"], frames[0]["yref"]) == (-0.5, 0.5, "y")
    assert layout["xaxis"]["title"]["text"] == "r1's action"


def test_the_second_robots_table_has_the_first_robots_action_as_rows():
    values = np.arange(25, dtype=float).reshape(5, 5)
    np.fill_diagonal(values, -np.inf)  # robot 1 took that spot
    p = np.full((5, 5), 0.25)
    np.fill_diagonal(p, 0.0)
    p[2] = [0.1, 0.6, 0.0, 0.2, 0.1]
    layout, heatmap, bars = figure(QView("r2", values, (2, 1), p))
    assert heatmap["y"] == list(NAMES) and heatmap["x"] == list(NAMES)
    assert [heatmap["z"][k][k] for k in range(5)] == [None] * 5 and heatmap["z"][0][1] == 1.0
    assert heatmap["customdata"][2] == [0.1, 0.6, None, 0.2, 0.1] and heatmap["customdata"][0][1] == 0.25
    assert "r1: %{y}" in heatmap["hovertemplate"] and "r2: %{x}" in heatmap["hovertemplate"]
    assert bars["y"] == [0.1, 0.6, 0.0, 0.2, 0.1]  # the row robot 2 drew from: given robot 1's action
    table, bar = layout["shapes"][1:]
    assert (table["x0"], table["y0"]) == (0.5, 1.5) and bar["yref"] == "y2 domain"
    assert "top mid low" in layout["annotations"][0]["text"] and layout["yaxis"]["title"]["text"] == "r1's action"


def test_nothing_chosen_nothing_framed():
    layout, _, bars = figure(QView("r1", np.zeros(5), (), np.full(5, 0.2)))
    assert [shape["fillcolor"] for shape in layout["shapes"]] == ["white"] and bars["y"] == [0.2] * 5


def test_the_papers_second_table_stays_small_to_send():
    n = 26
    rng = np.random.default_rng(0)
    values = rng.normal(size=(n, n))
    p = np.abs(rng.normal(size=(n, n)))
    names = tuple(f"bottom +0.67 high {k}" for k in range(n))
    text = q_figure_json(QView("r2", values, (3, 4), p / p.sum(axis=1, keepdims=True)), names, "r1")
    assert len(text) < 25_000  # four times a second to every browser
