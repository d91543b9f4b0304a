"""The vision profile (vision/profile.py): the shipped default, and errors that name the path."""

from __future__ import annotations


import pytest
import yaml

from pushlab.core.schema import MAX_FILE_BYTES, ConfigError
from pushlab.vision.profile import DEFAULT_PROFILE, MARKER_CLASSES, load_profile


def _write(tmp_path, change):
    data = yaml.safe_load(DEFAULT_PROFILE.read_text())
    change(data)
    path = tmp_path / "profile.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def test_default_profile_holds_the_marker_convention(profile):
    assert set(profile.markers.classes()) == set(MARKER_CLASSES)
    # The marker convention (docs/vision.md): box green, robots blue, fixed purple, removable orange (OpenCV hue = degrees / 2)
    hues = {name: (m.hsv_low[0] + m.hsv_high[0]) / 2 for name, m in profile.markers.classes().items()}
    assert 50 <= hues["box"] <= 70 and 100 <= hues["robot"] <= 120 and 140 <= hues["fixed"] <= 155 and 10 <= hues["removable"] <= 20
    assert profile.calibration.homography is None
    assert (profile.calibration.arena_width, profile.calibration.arena_height) == (950, 700)
    assert (profile.virtual_camera.width, profile.virtual_camera.height) == (950, 700)
    assert profile.camera.stale_after_s == 0.5


@pytest.mark.parametrize("change, message", [
    (lambda d: d["markers"]["box"].update(colour=[1, 2, 3]), "markers.box.colour: unknown key"),
    (lambda d: d["detection"].update(extra=1), "detection.extra: unknown key"),
    (lambda d: d["markers"]["robot"].update(hsv_low=[98, 90]), "markers.robot.hsv_low: must have 3 entries, got 2"),
    (lambda d: d["markers"]["fixed"].update(hsv_high=[200, 255, 255]), "markers.fixed.hsv_high[0]: must be in [0, 179], got 200"),
    (lambda d: d["markers"]["removable"].update(hsv_low=[6, 200, 40], hsv_high=[26, 100, 255]), "markers.removable.hsv_low: saturation 200 is above"),
    (lambda d: d["markers"].update(floor_bgr=[0, 0, 300]), "markers.floor_bgr[2]: must be in [0, 255], got 300"),
    (lambda d: d["calibration"].update(homography=[[1, 0], [0, 1]]), "calibration.homography: must be 3 rows of 3 numbers"),
    (lambda d: d["camera"].update(give_up_after_s=0.1), "camera.give_up_after_s: must be at least stale_after_s (0.5), got 0.1"),
    (lambda d: d["detection"].update(square_fill_min=0.5), "detection.square_fill_min: must be in (0.785, 1), got 0.5"),
    (lambda d: d.pop("tracking"), "tracking: missing required key"),
])
def test_bad_profiles_name_the_dotted_path(tmp_path, change, message):
    path = _write(tmp_path, change)
    with pytest.raises(ConfigError) as err:
        load_profile(path)
    assert message in str(err.value) and str(path) in str(err.value)


def test_a_homography_in_the_profile_is_read(tmp_path):
    path = _write(tmp_path, lambda d: d["calibration"].update(homography=[[1, 0, 0], [0, -1, 700], [0, 0, 1]]))
    assert load_profile(path).calibration.homography == ((1.0, 0.0, 0.0), (0.0, -1.0, 700.0), (0.0, 0.0, 1.0))


def test_a_profile_larger_than_the_limit_is_refused(tmp_path):
    path = _write(tmp_path, lambda d: None)
    with open(path, "a") as f:
        f.write("#" * MAX_FILE_BYTES + "\n")
    with pytest.raises(ConfigError) as err:
        load_profile(path)
    assert str(err.value) == f"{path}: larger than {MAX_FILE_BYTES} bytes, not a vision profile"
