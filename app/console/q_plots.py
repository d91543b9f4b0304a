"""A robot's Q table in the current state as a Plotly figure a student can read.

Above, the Q values as a heatmap with named actions on the axes and a colour bar: one row
for a table over the robot's own actions, or, under sequential learning, rows for the
first robot's action and columns for this robot's. Cells that cannot be chosen are left out
and show the dark background. Hovering a cell gives the actions, Q and P(a), the Boltzmann
probability of this robot's action given the row. Below, as bars, the distribution the
robot drew its action from. The actions chosen this step are framed in red.

The figure is written as Plotly's JSON directly: building ``plotly.graph_objects`` figures
validates every property and costs milliseconds the running lab would pay for.
"""

from __future__ import annotations

import json
from collections.abc import Sequence

import numpy as np

from .snapshot import QView

EXCLUDED = "#3c3c3c"  # the background the left-out cells show
MARK = "#ff2828"
# The figure's parts in pixels. Viser draws a figure as wide as the panel and aspect times as
# tall; sized so, robot 1's table and robot 2's (every row named) fit one above the other in
# the panel at 1024 x 768 (tests/app/console/test_layout_browser.py checks it).
PLOT_WIDTH = 364  # px: a plot's width in the console's panel (viser's "large" control width)
TITLE, NAMES = 18, 76  # px: the title above; the actions' names, turned upright, below
ROW = 7.5  # px per row of a table over (first robot's action, own action): room for its 8 px name
ONE_ROW = 24  # px: the heatmap of a table over the robot's own actions
BARS, GAP = 24, 14  # px: the bars' plot, and the gap above it that holds its title


def _plot_heights(view: QView) -> tuple[float, float]:
    """(heatmap, whole plot area) in pixels: the heatmap above, the gap, the bars below."""
    heatmap = ROW * view.values.shape[0] if view.values.ndim == 2 else ONE_ROW
    return heatmap, heatmap + GAP + BARS


def q_figure_aspect(view: QView) -> float:
    """The height-to-width ratio viser should draw ``view``'s figure at (see ``PLOT_WIDTH``)."""
    return (TITLE + _plot_heights(view)[1] + NAMES) / PLOT_WIDTH


def q_figure_json(view: QView, names: Sequence[str], first: str) -> str:
    """``view`` as Plotly JSON; ``names``: the actions' names by index; ``first``: the name of
    the robot whose action the rows are (used when the table is 2-D)."""
    two_d = view.values.ndim == 2
    values = view.values if two_d else view.values[None, :]
    p = view.probabilities if two_d else view.probabilities[None, :]
    finite = np.isfinite(values)
    z = np.where(finite, np.round(values, 3), np.nan)
    rows = list(names) if two_d else [view.robot]
    columns = list(names)
    chosen = view.chosen
    heatmap_px, area_px = _plot_heights(view)
    bars_top = BARS / area_px  # the bars' plot and the heatmap as fractions of the plot area
    drawn_row = chosen[0] if two_d and chosen else 0
    if two_d:
        hover = f"{first}: %{{y}}<br>{view.robot}: %{{x}}<br>Q = %{{z:.3f}}<br>P({view.robot} takes it | {first}'s action) = %{{customdata:.3f}}<extra></extra>"
    else:
        hover = f"{view.robot}: %{{x}}<br>Q = %{{z:.3f}}<br>P(a) = %{{customdata:.3f}}<extra></extra>"
    heatmap = {
        "type": "heatmap",
        "x": columns,
        "y": rows,
        "z": _plain(z),
        "customdata": _plain(np.where(finite, np.round(p, 3), np.nan)),
        "colorscale": "Viridis",
        "colorbar": {"title": {"text": "Q", "side": "top"}, "thickness": 10, "len": heatmap_px / area_px if two_d else 1.0, "y": 1.0, "yanchor": "top",
                     "nticks": 6 if two_d else 3},  # a one-row table's bar is short: fewer numbers, apart
        "hoverongaps": False,
        "hovertemplate": hover,
        "xaxis": "x",
        "yaxis": "y",
    }
    bars = {
        "type": "bar",
        "x": columns,
        "y": _plain(np.round(p[drawn_row], 3)),
        "marker": {"color": "#1f6fd1"},
        "hovertemplate": "%{x}: P = %{y:.3f}<extra></extra>",
        "xaxis": "x",
        "yaxis": "y2",
    }
    # The bars' plot on white (the table's background is the dark of the left-out cells).
    shapes = [{"type": "rect", "xref": "x domain", "yref": "y2 domain", "x0": 0, "x1": 1, "y0": 0, "y1": 1, "fillcolor": "white", "line": {"width": 0}, "layer": "below"}]
    if chosen:
        column = chosen[-1]
        shapes.append(_frame(column, drawn_row, "y"))
        shapes.append({**_frame(column, 0, "y2"), "y0": 0.0, "y1": 1.0, "yref": "y2 domain"})
    bars_title = f"P({view.robot}'s action | {first}: {names[drawn_row]})" if two_d and chosen else "P(a): drawn from"
    layout = {
        "title": {"text": f"{view.robot}: Q over " + (f"({first}'s action, its own)" if two_d else "its actions"), "font": {"size": 11}, "x": 0.02},
        "margin": {"l": 88 if two_d else 40, "r": 8, "t": TITLE, "b": NAMES},
        "plot_bgcolor": EXCLUDED,
        "paper_bgcolor": "white",
        "font": {"size": 9},
        "showlegend": False,
        # One column per action for both plots; the names under the bars, at the bottom.
        "xaxis": {"type": "category", "anchor": "y2", "tickangle": -90, "tickfont": {"size": 8}, "dtick": 1, "title": {"text": f"{view.robot}'s action", "standoff": 2}},
        "yaxis": {
            "type": "category",
            "autorange": "reversed",
            "domain": [1.0 - heatmap_px / area_px, 1.0],
            "tickfont": {"size": 8},
            "dtick": 1,  # every row named: left to itself, Plotly names every other one
            "title": {"text": f"{first}'s action" if two_d else "", "standoff": 2},
            "showticklabels": two_d,
        },
        "yaxis2": {"domain": [0.0, bars_top], "range": [0.0, 1.0], "tickfont": {"size": 8}, "title": {"text": "P", "standoff": 2}},
        "shapes": shapes,
        "annotations": [
            {"text": bars_title, "xref": "paper", "yref": "paper", "x": 0.0, "y": bars_top + 0.01, "showarrow": False,
             "xanchor": "left", "yanchor": "bottom", "font": {"size": 9}},
        ],  # fmt: skip
    }
    return json.dumps({"data": [heatmap, bars], "layout": layout, "config": {"displayModeBar": False}}, separators=(",", ":"))


def _frame(column: int, row: int, yref: str) -> dict:
    return {
        "type": "rect", "xref": "x", "yref": yref, "x0": column - 0.5, "x1": column + 0.5, "y0": row - 0.5, "y1": row + 0.5,
        "line": {"color": MARK, "width": 2},
    }  # fmt: skip


def _plain(values: np.ndarray) -> list:
    """NumPy values as JSON lists, NaN as null (Plotly's gap)."""
    return [[None if np.isnan(v) else float(v) for v in row] for row in values] if values.ndim == 2 else [None if np.isnan(v) else float(v) for v in values]
