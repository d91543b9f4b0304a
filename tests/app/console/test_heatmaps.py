"""The learning-state images: sizes, the colour of cells that cannot be chosen, the framed cell."""

from __future__ import annotations

import numpy as np

from pushlab.app.console.heatmaps import GA_LEFT, GA_MARKER, GA_TOP, LUT, MARK, NO_VALUE, colour, ga_image, visited_image

CELL = 10


def cell_rgb(image, row, col, cell, top=0, left=0):
    """The colour at the centre of a cell (away from any frame)."""
    return tuple(image[top + row * cell + cell // 2, left + col * cell + cell // 2])


def framed(image, row, col, cell, top=0, left=0) -> bool:
    """Is the cell's border drawn in the mark colour (all four sides)?"""
    y, x = top + row * cell, left + col * cell
    sides = [image[y, x : x + cell], image[y + cell - 1, x : x + cell], image[y : y + cell, x], image[y : y + cell, x + cell - 1]]
    return all((side == MARK).all() for side in sides)


def test_colour_scales_over_the_finite_range():
    rgb = colour(np.array([-np.inf, 1.0, 2.0, 3.0]))
    assert rgb.shape == (4, 3) and rgb.dtype == np.uint8
    assert (rgb[0] == NO_VALUE).all()
    assert (rgb[1] == LUT[0]).all() and (rgb[3] == LUT[255]).all() and (rgb[2] == LUT[127]).all()
    flat = colour(np.full((2, 2), 5.0))  # one value: the bottom of the map, not a division by zero
    assert (flat == LUT[0]).all()
    assert (colour(np.full(3, -np.inf)) == NO_VALUE).all()
    assert (colour(np.array([np.nan, 0.0, 1.0]))[0] == NO_VALUE).all()


def test_visited_image_log_scale_zero_is_no_value_current_framed():
    grid = np.zeros((4, 17), dtype=int)
    grid[0, 0], grid[1, 2], grid[3, 16] = 1, 100, 10
    image = visited_image(grid, (1, 2), cell=14)
    assert image.shape == (4 * 14, 17 * 14, 3)
    assert cell_rgb(image, 2, 5, 14) == tuple(NO_VALUE)
    assert cell_rgb(image, 1, 2, 14) != tuple(NO_VALUE) and cell_rgb(image, 0, 0, 14) == tuple(LUT[0])
    assert framed(image, 1, 2, 14) and not framed(image, 3, 16, 14)
    # log1p: 10 visits sit well above the middle of the scale between 1 and 100
    expected = int((np.log1p(10) - np.log1p(1)) / (np.log1p(100) - np.log1p(1)) * 255)
    assert cell_rgb(image, 3, 16, 14) == tuple(LUT[expected])
    assert not (visited_image(grid, None, cell=14) == MARK).all(axis=2).any()


def test_ga_image_marks_sweep_column_and_winner():
    history = np.array([[10.0, 0.2, 0.4], [10.0, 0.5, 0.7]])  # 2 generations, 3 individuals
    cell, top, left = 12, GA_TOP + GA_MARKER, GA_LEFT
    image = ga_image(history, 2, cell=cell)
    assert image.shape == (top + 2 * cell, left + 3 * cell, 3)
    bar = image[GA_TOP:top, left:]
    assert (bar[:, :cell] == MARK).all() and (bar[:, cell:] == 255).all()
    assert framed(image, 1, 2, cell, top, left) and not framed(image, 0, 2, cell, top, left)
    assert cell_rgb(image, 0, 0, cell, top, left) == tuple(LUT[255])  # one scale for the whole search
    assert cell_rgb(image, 0, 1, cell, top, left) == tuple(LUT[0])
    labels = image[:GA_TOP, left:] != 255, image[top:, :left] != 255
    assert all(area.any() for area in labels)  # the axes are numbered
