"""Camera sources (vision/cameras.py): freshness by stamp or content, video files, image folders."""

from __future__ import annotations

import cv2
import numpy as np
import pytest

from pushlab.vision.cameras import CameraError, FolderCamera, Frame, Freshness, VideoCaptureCamera, open_camera


def _image(value: int) -> np.ndarray:
    return np.full((48, 64, 3), value, np.uint8)


def test_freshness_by_timestamp_ignores_content():
    f = Freshness()
    assert f.is_fresh(Frame(_image(1), 0.0))
    assert not f.is_fresh(Frame(_image(2), 0.0))  # new content, same stamp: a repeat
    assert not f.is_fresh(Frame(_image(3), -1.0))  # older
    assert f.is_fresh(Frame(_image(3), 0.04))
    assert not f.is_fresh(None)


def test_freshness_without_timestamp_goes_by_content():
    f = Freshness()
    a = _image(10)
    assert f.is_fresh(Frame(a, None))
    assert not f.is_fresh(Frame(a.copy(), None))  # the same bytes again: a frozen buffer
    noisy = a.copy()
    noisy[0, 0, 0] += 1
    assert f.is_fresh(Frame(noisy, None))
    assert not f.is_fresh(Frame("not an image", None))


@pytest.fixture
def video(tmp_path):
    path = tmp_path / "clip.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 25.0, (64, 48))
    assert writer.isOpened()
    for value in (40, 120, 200):
        writer.write(_image(value))
    writer.release()
    return path


def test_video_file_frames_in_order_then_the_last_repeats_with_its_stamp(video):
    camera = VideoCaptureCamera(str(video), open_timeout_s=2)
    try:
        frames = []
        for _ in range(5):
            frames.append(camera.read())
            if len(frames) == 3:
                assert not camera.finished
        assert camera.finished
    finally:
        camera.close()
    means = [round(float(f.image.mean()) / 10) * 10 for f in frames]
    assert means == [40, 120, 200, 200, 200]
    stamps = [f.stamp for f in frames]
    assert stamps[0] < stamps[1] < stamps[2] == stamps[3] == stamps[4]
    assert stamps[1] - stamps[0] == pytest.approx(0.04, abs=1e-3)  # 25 frames per second
    fresh = Freshness()
    assert [fresh.is_fresh(f) for f in frames] == [True, True, True, False, False]


def test_age_is_none_before_the_first_frame_then_counts_from_the_newest(video):
    camera = VideoCaptureCamera(str(video), open_timeout_s=2)
    try:
        assert camera.age_s is None
        camera.read()
        assert 0 <= camera.age_s < 1.0
    finally:
        camera.close()


def test_image_folder_in_name_order_then_frames_stop(tmp_path):
    for name, value in (("b.png", 20), ("a.png", 60), ("c.jpg", 100)):
        cv2.imwrite(str(tmp_path / name), _image(value))
    (tmp_path / "notes.txt").write_text("not an image")
    (tmp_path / "d.png").write_bytes(b"broken")
    camera = open_camera(str(tmp_path), open_timeout_s=1)
    assert isinstance(camera, FolderCamera) and [p.name for p in camera.paths] == ["a.png", "b.png", "c.jpg", "d.png"]
    frames = [camera.read() for _ in range(6)]
    assert camera.finished
    assert [round(float(f.image.mean())) for f in frames[:3]] == [60, 20, 100]
    assert frames[3].image.size == 0  # an unreadable file: an empty frame, which the detector reports
    assert frames[4] is frames[3] and frames[5] is frames[3]
    fresh = Freshness()
    assert [fresh.is_fresh(f) for f in frames] == [True, True, True, True, False, False]


@pytest.mark.parametrize("source, message", [
    ("9", "camera '9': cannot be opened"),
    ("/no/such/clip.mp4", "no such device index, video file or stream URL"),
    ("rtsp://127.0.0.1:9/none", "cannot be opened"),
])
def test_cameras_that_cannot_open_say_so(source, message):
    with pytest.raises(CameraError, match=message):
        open_camera(source, open_timeout_s=0.5)


def test_a_file_opencv_cannot_decode_is_refused(tmp_path):
    bad = tmp_path / "clip.mp4"
    bad.write_bytes(b"\x00" * 1000)
    with pytest.raises(CameraError, match="clip.mp4"):
        open_camera(str(bad), open_timeout_s=0.5)


def test_empty_and_missing_folders_are_refused(tmp_path):
    with pytest.raises(CameraError, match="holds no images"):
        FolderCamera(tmp_path)
    with pytest.raises(CameraError, match="no such folder"):
        FolderCamera(tmp_path / "nothing")
