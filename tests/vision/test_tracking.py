"""Obstacle tracking (vision/tracking.py): stable ids as blobs move, new ids, memory, named births."""

from __future__ import annotations

from pushlab.vision.detector import ObstacleDetection
from pushlab.vision.profile import TrackingConfig
from pushlab.vision.tracking import ObstacleTracker

CONFIG = TrackingConfig(match_distance=30, memory_frames=2)


def blob(x, y, kind="removable"):
    return ObstacleDetection(x, y, kind, "square" if kind == "removable" else "circle", 20, 0.0, True, (x, 700 - y), ())


def ids(pairs):
    return [i for i, _ in pairs]


def test_ids_follow_moving_blobs_whatever_their_order():
    t = ObstacleTracker(CONFIG)
    assert ids(t.update([blob(100, 100), blob(300, 100), blob(500, 500, "fixed")])) == [0, 1, 2]
    # moved by up to 20 units, listed in another order
    assert ids(t.update([blob(310, 120), blob(500, 500, "fixed"), blob(85, 90)])) == [1, 2, 0]


def test_nearest_pairs_win_and_kinds_never_mix():
    t = ObstacleTracker(CONFIG)
    t.update([blob(100, 100), blob(140, 100)])
    # both move right by 15: the blob at 155 is nearer track 1 (15) than track 0 (55)
    assert ids(t.update([blob(155, 100), blob(115, 100)])) == [1, 0]
    # a fixed post where a block was is a new obstacle
    assert ids(t.update([blob(155, 100, "fixed"), blob(115, 100)])) == [2, 0]


def test_too_far_is_a_new_track_and_unseen_tracks_are_forgotten_after_memory():
    t = ObstacleTracker(CONFIG)
    t.update([blob(100, 100)])
    assert ids(t.update([blob(140, 100)])) == [1]  # 40 > match_distance
    # track 0 unseen for 1, then 2 frames: still remembered; it comes back within reach
    t.update([blob(140, 100)])
    assert ids(t.update([blob(140, 100), blob(105, 100)])) == [1, 0]
    for _ in range(3):  # unseen for 3 frames > memory_frames = 2: forgotten
        t.update([blob(140, 100)])
    assert ids(t.update([blob(140, 100), blob(100, 100)])) == [1, 2]


def test_named_births_take_the_suggested_id_unless_it_is_taken():
    names = {(100, 100): 7, (300, 300): 7, (500, 500): None}
    t = ObstacleTracker(CONFIG, name=lambda o: names[(o.x, o.y)])
    assert ids(t.update([blob(100, 100), blob(300, 300), blob(500, 500)])) == [7, 8, 9]
