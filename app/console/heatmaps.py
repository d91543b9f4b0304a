"""Small images of the learning state for the console: visited states, GA fitness.

Drawn with NumPy and OpenCV (a few hundred microseconds each), so the views can follow a
running lab. Cells without a value are dark grey; the cell of now is framed.
"""

from __future__ import annotations

import cv2
import numpy as np
from matplotlib import colormaps

LUT = (colormaps["viridis"](np.linspace(0.0, 1.0, 256))[:, :3] * 255).astype(np.uint8)
NO_VALUE = np.array([60, 60, 60], np.uint8)
MARK = (255, 40, 40)
BACKGROUND = 255


def colour(values: np.ndarray) -> np.ndarray:
    """Values (any shape) as RGB through the colour map, scaled over their finite range."""
    values = np.asarray(values, dtype=float)
    finite = np.isfinite(values)
    out = np.empty(values.shape + (3,), np.uint8)
    out[...] = NO_VALUE
    if finite.any():
        low, high = values[finite].min(), values[finite].max()
        scaled = np.zeros(values.shape) if high <= low else (values - low) / (high - low)
        out[finite] = LUT[np.clip((scaled[finite] * 255).astype(int), 0, 255)]
    return out


def _cells(rgb: np.ndarray, cell: int) -> np.ndarray:
    return np.repeat(np.repeat(rgb, cell, axis=0), cell, axis=1)


def _frame(image: np.ndarray, row: int, col: int, cell: int, top: int = 0, left: int = 0) -> None:
    y, x = top + row * cell, left + col * cell
    cv2.rectangle(image, (x, y), (x + cell - 1, y + cell - 1), MARK, 2)


def _caption(image: np.ndarray, text: str, y: int, x: int = 2, rgb=(20, 20, 20)) -> None:
    cv2.putText(image, text, (x, y), cv2.FONT_HERSHEY_SIMPLEX, 0.4, rgb, 1, cv2.LINE_AA)


def visited_image(grid: np.ndarray, current: tuple[int, int] | None, *, cell: int = 14) -> np.ndarray:
    """Distinct visited states by goal bin (rows) and number of occupied sectors (columns),
    on a log scale; the current state's cell is framed."""
    counts = np.log1p(grid.astype(float))
    counts[grid == 0] = -np.inf
    image = _cells(colour(counts), cell)
    if current is not None:
        _frame(image, current[0], current[1], cell)
    return image


GA_TOP, GA_LEFT, GA_MARKER = 14, 22, 4  # px: individual numbers above, generation numbers left, the sweep's bar


def ga_image(history: np.ndarray, winner: int, *, cell: int = 24) -> np.ndarray:
    """Fitness of each individual (columns, numbered above; 0, "S", is the sweep individual,
    marked with a red bar) per generation (rows, numbered on the left from 1, the first at the
    top), on one scale for the whole search; the winner is framed in the last generation."""
    history = np.asarray(history, dtype=float)
    top = GA_TOP + GA_MARKER
    body = _cells(colour(history), cell)
    image = np.full((top + body.shape[0], GA_LEFT + body.shape[1], 3), BACKGROUND, np.uint8)
    image[top:, GA_LEFT:] = body
    image[GA_TOP:top, GA_LEFT : GA_LEFT + cell] = MARK
    for col in range(history.shape[1]):
        _caption(image, "S" if col == 0 else str(col), GA_TOP - 3, GA_LEFT + col * cell + cell // 2 - 4, MARK if col == 0 else (20, 20, 20))
    for row in range(history.shape[0]):
        _caption(image, str(row + 1), top + row * cell + cell // 2 + 4)
    _frame(image, history.shape[0] - 1, winner, cell, top=top, left=GA_LEFT)
    return image
