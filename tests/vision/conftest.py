"""Shared fixtures of the vision tests: the default profile and a virtual camera on a scene."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from pushlab.vision.profile import load_profile
from pushlab.vision.virtual_camera import VirtualCamera


@pytest.fixture(scope="session")
def profile():
    return load_profile()


def camera(profile, seed: int = 0, **options) -> VirtualCamera:
    """A virtual camera with some options changed, rendering scenes handed to ``render``."""
    return VirtualCamera(lambda: None, profile.markers, dataclasses.replace(profile.virtual_camera, **options), np.random.default_rng(seed), clock=lambda: 0.0)
