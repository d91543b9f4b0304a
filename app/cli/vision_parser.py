"""The options of `pushlab vision ...`: detect in an image, watch a camera, calibrate from four
marked points. What each command does is in ``app/cli/vision_commands.py``, imported when one runs.

The vision profile is ``--config FILE`` given after the vision command, else the one the lab
config names (``vision.profile``), else ``assets/vision/default.yaml``.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable

from .later import Later

def add_vision_commands(commands, examples: Callable[..., str]) -> None:
    """Add the ``vision`` command group to the subparsers ``commands``. Its commands' ``--config``
    is the vision profile; the lab config (``pushlab --config FILE vision ...``) names the default.
    ``examples`` makes a command's epilog from its example lines."""
    vision = commands.add_parser(
        "vision", help="colour-blob detection: detect, watch a camera, calibrate",
        epilog=examples("pushlab vision detect frame.png --draw seen.png", "pushlab vision watch 0 --frames 100"),
    )  # fmt: skip
    group = vision.add_subparsers(dest="vision_command", required=True, metavar="COMMAND")
    profile = argparse.ArgumentParser(add_help=False)
    profile.add_argument("--config", dest="profile", metavar="FILE", help="vision profile (default: the lab config's, or assets/vision/default.yaml)")

    detect = group.add_parser(
        "detect", parents=[profile], help="find the box, robots and obstacles in an image",
        epilog=examples("pushlab vision detect frame.png", "pushlab vision detect frame.png --json --draw seen.png"),
    )  # fmt: skip
    detect.add_argument("image", metavar="IMAGE")
    detect.add_argument("--json", action="store_true", help="print the detections as JSON")
    detect.add_argument("--draw", metavar="OUT", help="also write the image with the detections drawn on it, PNG or JPEG (default: none)")
    detect.set_defaults(run=Later(f"{__package__}.vision_commands", "detect"))

    watch = group.add_parser(
        "watch", parents=[profile], help="detect in every fresh frame of a camera, video, stream or image folder",
        epilog=examples("pushlab vision watch 0", "pushlab vision watch frames/ --config my-camera.yaml"),
    )  # fmt: skip
    watch.add_argument("source", metavar="SOURCE", help="device index (0), video file, stream URL or a folder of images")
    watch.add_argument("--frames", type=_count, metavar="N", help="stop after N fresh frames (default: at the end of a file or folder, or Ctrl-C)")
    watch.set_defaults(run=Later(f"{__package__}.vision_commands", "watch"))

    calibrate = group.add_parser(
        "calibrate", parents=[profile], help="the homography from four pixel = world point pairs",
        epilog=examples("pushlab vision calibrate --point 12,9=0,0 --point 628,11=950,0 --point 631,470=950,700 "
                        "--point 10,468=0,700 --out my-camera.yaml"),
    )  # fmt: skip
    calibrate.add_argument("--point", action="append", type=_point_pair, required=True, metavar="U,V=X,Y",
                           help="a marked pixel (column, row) and its world position in units; give four")
    calibrate.add_argument("--out", metavar="FILE", help="write the profile with this calibration to FILE (default: print the section)")
    calibrate.add_argument("--force", action="store_true", help="overwrite FILE")
    calibrate.set_defaults(run=Later(f"{__package__}.vision_commands", "calibrate"))


def _count(text: str) -> int:
    if not text.isdigit() or int(text) < 1:
        raise argparse.ArgumentTypeError(f"must be a whole number of at least 1, got {text!r}")
    return int(text)


def _point_pair(text: str) -> tuple[tuple[float, float], tuple[float, float]]:
    try:
        pixel, world = text.split("=")
        (u, v), (x, y) = (tuple(float(n) for n in part.split(",")) for part in (pixel, world))
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be U,V=X,Y (pixel column,row = world x,y), got {text!r}") from None
    if not all(math.isfinite(n) for n in (u, v, x, y)):
        raise argparse.ArgumentTypeError(f"must be finite numbers, got {text!r}")
    return (u, v), (x, y)


