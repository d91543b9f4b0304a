"""What `pushlab vision detect | watch | calibrate` do (their options: ``app/cli/vision_parser.py``).

Bad input ends with one line on stderr and exit status 2 (so does a camera that cannot be
opened or is lost); a readable frame without a world state in it (no box, two boxes, all
black) prints what was found, says why on stderr and exits with 1.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import yaml

from ..config import load_app_config
from ...core.errors import InputError
from ...core.schema import to_plain
from ...core.world import Shape
from ...vision.calibration import Calibration, CalibrationError
from ...vision.cameras import open_camera
from ...vision.detector import BlobDetector, Detections
from ...vision.draw import draw_detections
from ...vision.loop import OK, VisionLoop
from ...vision.profile import VisionProfile, load_profile
from ...vision.tracking import ObstacleTracker

NOT_DETECTED = 1


def _profile(args: argparse.Namespace) -> tuple[VisionProfile, Path]:
    path = Path(args.profile) if args.profile is not None else load_app_config(args.config, args.overrides).vision_profile
    return load_profile(path), path


def _read_image(path: str) -> np.ndarray:
    file = Path(path)
    if file.is_dir():
        raise InputError(f"{path}: is a folder, not an image")
    if not file.is_file():
        raise InputError(f"{path}: no such file")
    image = cv2.imread(str(file), cv2.IMREAD_COLOR)
    if image is None:
        raise InputError(f"{path}: not an image OpenCV can read")
    return image


def detect(args: argparse.Namespace) -> int:
    profile, _ = _profile(args)
    image = _read_image(args.image)
    if args.draw is not None and Path(args.draw).suffix.lower() not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"--draw {args.draw}: must end in .png, .jpg or .jpeg")
    detections = BlobDetector(profile, roi_tracking=False).detect(image)
    if args.json:
        print(json.dumps(detections.to_json(), indent=2))
    else:
        print(_describe(detections))
    if args.draw is not None and not cv2.imwrite(args.draw, draw_detections(image, detections)):
        raise InputError(f"--draw {args.draw}: cannot be written")
    return _outcome(detections, args.image)


def _outcome(detections: Detections, where: str) -> int:
    if detections.ok:
        return 0
    print(f"not detected: {where}: {detections.problem}", file=sys.stderr)
    return NOT_DETECTED


def _describe(d: Detections) -> str:
    lines = []
    if d.box is not None:
        b = d.box
        lines.append(
            f"box       x {b.x:7.1f}  y {b.y:7.1f}  angle {math.degrees(b.angle):6.1f} deg  "
            f"{b.width:.1f} x {b.height:.1f}  pixel ({b.pixel[0]:.1f}, {b.pixel[1]:.1f})"
        )
    for r in d.robots:
        lines.append(f"robot     x {r.x:7.1f}  y {r.y:7.1f}  radius {r.radius:.1f}  pixel ({r.pixel[0]:.1f}, {r.pixel[1]:.1f})")
    for o in d.obstacles:
        size = f"radius {o.size:.1f}" if o.shape == Shape.CIRCLE else f"side {o.size:.1f}"
        note = "" if o.confirmed else "  (shape does not match the colour: taken as fixed)"
        lines.append(f"{o.kind:9s} x {o.x:7.1f}  y {o.y:7.1f}  {o.shape} {size}  pixel ({o.pixel[0]:.1f}, {o.pixel[1]:.1f}){note}")
    return "\n".join(lines) if lines else "nothing detected"


def watch(args: argparse.Namespace) -> int:
    """One JSON line per fresh frame (and one when the status changes without one); ends after
    --frames, at the end of a video file or image folder, or with Ctrl-C. Exit 0 when the last
    frame had a world state in it."""
    profile, _ = _profile(args)
    camera = open_camera(args.source, open_timeout_s=profile.camera.open_timeout_s)
    cal = profile.calibration
    arena = (cal.arena_width, cal.arena_height)
    # The goal is not seen and not needed: watch prints what each frame shows.
    loop = VisionLoop(
        camera, BlobDetector(profile), ObstacleTracker(profile.tracking), arena=arena, goal=(0.5 * arena[0], 0.5 * arena[1]),
        timing=profile.camera,
    )
    seen, last = 0, None
    try:
        while args.frames is None or seen < args.frames:
            detections = loop.detections
            loop()
            if loop.detections is not detections:  # a fresh frame was read
                seen += 1
                print(json.dumps({"frame": seen, "status": loop.status, **loop.detections.to_json()}), flush=True)
            elif camera.finished:
                break
            elif loop.status != last:
                print(json.dumps({"frame": seen, "status": loop.status, "problem": loop.reason}), flush=True)
            last = loop.status
            time.sleep(0.005)
    finally:
        camera.close()
    return 0 if loop.status == OK else NOT_DETECTED


def calibrate(args: argparse.Namespace) -> int:
    if len(args.point) != 4:
        raise InputError(f"--point: give exactly four U,V=X,Y pairs, got {len(args.point)}")
    profile, path = _profile(args)
    out = Path(args.out) if args.out is not None else None
    if out is not None and out.exists() and not args.force:
        raise InputError(f"--out {out}: exists; use --force to overwrite")
    try:
        calibration = Calibration.from_points([p for p, _ in args.point], [w for _, w in args.point])
    except CalibrationError as err:
        raise InputError(f"--point: {err}") from None
    section = {"homography": calibration.to_plain()}
    if out is None:
        print(yaml.safe_dump({"calibration": section}, default_flow_style=None, sort_keys=False), end="")
        return 0
    data = to_plain(profile)
    data["calibration"]["homography"] = section["homography"]
    text = f"# {path.name} with the calibration from `pushlab vision calibrate`\n" + yaml.safe_dump(data, default_flow_style=None, sort_keys=False)
    try:
        out.write_text(text, encoding="utf-8")
    except OSError as err:
        raise InputError(f"--out {out}: cannot be written ({err.strerror})") from None
    load_profile(out)  # what was written reads back
    print(f"calibration written to {out}")
    return 0

