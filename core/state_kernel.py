"""The point loop of the state encoding (paper section 4.1, Fig. 3) as a compiled kernel.

Given the outline points that may lie near the box, it finds those within the detection
range, sets bit k of the obstacle code for each sector k they fall in, and finds the nearest
one and the removable blocks seen towards the goal. ``StateEncoder.encode`` gathers the points
and turns the result into an ``Observation``.
"""

from __future__ import annotations

import math

import numpy as np

from .compiled import Announced, kernel

TWO_PI = 2.0 * math.pi


@kernel
def scan(points, owners, box_x, box_y, cos_a, sin_a, half_width, half_height, reach, from_outline, detection_range, n_sectors, goal_dx, goal_dy):
    """(code, index of the nearest point seen or -1, sorted ids of the removable blocks seen
    towards the goal) for outline points (k, 2) with their removable owner's id (-1: none).

    A point counts when it lies within ``reach`` of the box centre along both axes (the cheap
    cut) and within ``detection_range`` of the box outline (``from_outline``) or centre. Its
    sector is its angle in the box frame (box angle with cosine ``cos_a`` and sine ``sin_a``)
    over 2 pi / ``n_sectors``, counted counter-clockwise from the box's x axis. Among points
    equally near, the nearest is the first. A removable block is towards the goal when one of
    its points seen lies on the goal's side, (point - centre) . (goal - centre) > 0.
    """
    sector_width = TWO_PI / n_sectors
    code, nearest, nearest_dist = 0, -1, math.inf
    towards = np.zeros(len(points), dtype=np.bool_)
    for k in range(len(points)):
        rx, ry = points[k, 0] - box_x, points[k, 1] - box_y
        if abs(rx) > reach or abs(ry) > reach:
            continue
        # Into the box frame: the rotation by minus the box angle.
        lx, ly = rx * cos_a + ry * sin_a, ry * cos_a - rx * sin_a
        if from_outline:
            ox, oy = max(abs(lx) - half_width, 0.0), max(abs(ly) - half_height, 0.0)
        else:
            ox, oy = lx, ly
        dist = math.sqrt(ox * ox + oy * oy)
        if dist > detection_range:
            continue
        sector = min(int((math.atan2(ly, lx) % TWO_PI) / sector_width), n_sectors - 1)
        code |= 1 << sector
        if dist < nearest_dist:
            nearest, nearest_dist = k, dist
        towards[k] = owners[k] >= 0 and rx * goal_dx + ry * goal_dy > 0.0
    return code, nearest, np.unique(owners[towards])


SCAN = Announced(scan, "the state encoder", 4)  # 3.5-3.6 s of CPU measured
