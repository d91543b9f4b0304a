"""Benchmark of the blob detector: prints JSON with ms per 950 x 700 frame, on one core.

    python bench/bench_vision.py [--frames N] [--profile FILE] [--sweep]

The frames come from the virtual camera (noise and blur of the profile), rendered beforehand:
a scene of random posts and blocks in which the box drifts and turns a little each frame with
two robots at its sides, as in a round. For scale, ``plain_hsv_contours`` times the bare
pipeline on this machine (HSV, the four class masks and their contours over the whole frame,
no measuring); then the detector on the whole frame, and with ROI tracking (only around last
frame's blobs and where a coarse scan sees colour). ``--sweep`` adds the accuracy sweep over
lighting gains and noise levels.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import statistics
import time

import cv2
import numpy as np

from pushlab.vision.accuracy import random_scene, score, sweep
from pushlab.vision.detector import BlobDetector, in_range
from pushlab.vision.profile import DEFAULT_PROFILE, load_profile
from pushlab.vision.virtual_camera import Scene, VirtualCamera


def moving_frames(profile, count: int, seed: int) -> list[tuple[Scene, np.ndarray]]:
    rng = np.random.default_rng(seed)
    start = random_scene(rng)
    camera = VirtualCamera(lambda: None, profile.markers, profile.virtual_camera, rng, clock=lambda: 0.0)
    frames = []
    for k in range(count):
        box = start.view.box
        dx, dy, turn = 0.8 * k, 0.5 * k, 0.004 * k
        moved_box = dataclasses.replace(box, x=box.x + dx, y=box.y + dy, angle=box.angle + turn)
        # The robots ride along with the box (turned about its centre).
        c, s = math.cos(turn), math.sin(turn)
        robots = tuple(
            (moved_box.x + c * (x - box.x) - s * (y - box.y), moved_box.y + s * (x - box.x) + c * (y - box.y), r) for x, y, r in start.robots
        )
        scene = Scene(dataclasses.replace(start.view, box=moved_box), robots)
        frames.append((scene, camera.render(scene)))
    return frames


def time_plain(profile, frames) -> dict:
    times = []
    for _, image in frames:
        start = time.perf_counter()
        hsv = cv2.cvtColor(image, cv2.COLOR_BGR2HSV)
        for marker in profile.markers.classes().values():
            cv2.findContours(in_range(hsv, marker), cv2.RETR_EXTERNAL, cv2.CHAIN_APPROX_SIMPLE)
        times.append(1e3 * (time.perf_counter() - start))
    return {"ms_per_frame_median": round(statistics.median(times), 3)}


def time_detector(detector: BlobDetector, frames) -> dict:
    times, worst_position, worst_angle, all_right = [], 0.0, 0.0, True
    for scene, image in frames:
        start = time.perf_counter()
        detections = detector.detect(image)
        times.append(1e3 * (time.perf_counter() - start))
        s = score(scene, detections)
        worst_position, worst_angle = max(worst_position, s.position_error), max(worst_angle, s.angle_error_deg)
        all_right = all_right and s.kinds_right and s.missed == 0 and s.phantoms == 0
    times = sorted(times[1:])  # the first frame of the tracker is a whole-frame search
    return {
        "ms_per_frame_median": round(statistics.median(times), 3),
        "ms_per_frame_mean": round(statistics.fmean(times), 3),
        "ms_per_frame_p95": round(times[int(0.95 * (len(times) - 1))], 3),
        "worst_position_error": round(worst_position, 3),
        "worst_angle_error_deg": round(worst_angle, 3),
        "blobs_and_kinds_all_right": all_right,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--profile", default=str(DEFAULT_PROFILE))
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--sweep", action="store_true", help="also the accuracy sweep over lighting gains and noise levels")
    args = parser.parse_args()
    cv2.setNumThreads(1)  # one core
    profile = load_profile(args.profile)
    frames = moving_frames(profile, args.frames, args.seed)
    height, width = frames[0][1].shape[:2]
    camera = profile.virtual_camera
    figures = {
        "frame": f"{width} x {height}",
        "frames": args.frames,
        "noise_sigma": camera.noise_sigma,
        "blur_sigma": camera.blur_sigma,
        "plain_hsv_contours": time_plain(profile, frames),
        "whole_frame": time_detector(BlobDetector(profile, roi_tracking=False), frames),
        "roi_tracking": time_detector(BlobDetector(profile, roi_tracking=True), frames),
    }
    if args.sweep:
        rows = sweep(profile, gains=(1.0, 0.7, 0.5, 0.35, 0.25, 0.2), noises=(4, 8, 12, 16, 24), scenes=10, seed=args.seed)
        # JSON has no infinity: a worst error of null means the box was missed in some scene.
        figures["sweep"] = [{k: None if v == math.inf else v for k, v in row.items()} for row in rows]
    print(json.dumps(figures, indent=2, allow_nan=False))


if __name__ == "__main__":
    main()
