"""Shared fixtures; scene helpers live in tests/scenes.py."""

import pytest

from .scenes import make_scene


@pytest.fixture
def coarse_scene():
    return make_scene()
