"""Detections drawn on a frame, for the console: outlines, centres, the box's long axis, kinds."""

from __future__ import annotations

import math

import cv2
import numpy as np

from ..core.world import FIXED
from .detector import Detections

BOX_BGR, ROBOT_BGR, FIXED_BGR, REMOVABLE_BGR, UNCONFIRMED_BGR, TEXT_BGR = (0, 255, 0), (255, 160, 0), (255, 0, 255), (0, 165, 255), (0, 0, 255), (20, 20, 20)


def draw_detections(frame_bgr: np.ndarray, detections: Detections | None) -> np.ndarray:
    """A copy of ``frame_bgr`` with ``detections`` drawn on it (a problem is written across the top)."""
    out = np.array(frame_bgr, dtype=np.uint8, copy=True)
    if out.ndim == 2 and out.size:
        out = cv2.cvtColor(out, cv2.COLOR_GRAY2BGR)
    if detections is None or out.ndim != 3 or out.shape[2] != 3 or not out.size:
        return out  # nothing to draw, or nothing to draw on
    if detections.box is not None:
        b = detections.box
        cv2.polylines(out, [_points(b.outline_px)], True, BOX_BGR, 2, cv2.LINE_AA)
        corners = np.asarray(b.outline_px)
        # The long axis: from the centre to the middle of the side at +x of the box frame.
        tip = 0.5 * (corners[1] + corners[2])
        cv2.line(out, _point(b.pixel), _point(tip), BOX_BGR, 2, cv2.LINE_AA)
        _label(out, f"box {math.degrees(b.angle):.1f} deg", b.pixel)
    for r in detections.robots:
        cv2.circle(out, _point(r.pixel), max(2, round(r.radius_px) + 2), ROBOT_BGR, 2, cv2.LINE_AA)
    for o in detections.obstacles:
        colour = (FIXED_BGR if o.kind == FIXED else REMOVABLE_BGR) if o.confirmed else UNCONFIRMED_BGR
        cv2.polylines(out, [_points(o.outline_px)], True, colour, 2, cv2.LINE_AA)
        _label(out, o.kind if o.confirmed else f"{o.kind}?", o.pixel)
    if detections.problem:
        cv2.putText(out, detections.problem, (8, 22), cv2.FONT_HERSHEY_SIMPLEX, 0.6, UNCONFIRMED_BGR, 2, cv2.LINE_AA)
    return out


def _point(p) -> tuple[int, int]:
    return (int(round(p[0])), int(round(p[1])))


def _points(ps) -> np.ndarray:
    return np.round(np.asarray(ps)).astype(np.int32).reshape(-1, 1, 2)


def _label(image: np.ndarray, text: str, at) -> None:
    x, y = _point(at)
    cv2.putText(image, text, (x + 8, y - 8), cv2.FONT_HERSHEY_SIMPLEX, 0.45, TEXT_BGR, 1, cv2.LINE_AA)
