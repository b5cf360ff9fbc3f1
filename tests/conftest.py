"""Shared fixtures: the SPEC's camera and configurations, nothing else."""

from __future__ import annotations

import pytest

from guidance.config import config_from_dict
from guidance.models.camera import CameraGeometry


@pytest.fixture(scope="session")
def geo() -> CameraGeometry:
    """The SPEC's camera: focal plane 5 mm x 3 mm, focal length 5.3 mm."""
    return CameraGeometry.from_sensor(5.0, 3.0, 5.3)


@pytest.fixture
def make_cfg():
    """Build a checked Config from a nested dict of overrides (``make_cfg(mode="paper")``)."""

    def build(**sections):
        return config_from_dict(sections)

    return build
