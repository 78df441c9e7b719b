"""Shared fixtures: where the real data lives, and a cached loader of its scenes.

The shared data sits beside the repository (``<root>/shared/data``, the repository being
``<root>/main``); ``EGOCOMP_DATA`` overrides that. A missing data directory is an error, not a
skip: the suite's oracles need the real scenes.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
from helpers import load_disparity

DEFAULT_DATA = Path(__file__).resolve().parents[2] / "shared" / "data"


def _data_dir() -> Path:
    root = Path(os.environ.get("EGOCOMP_DATA", str(DEFAULT_DATA)))
    if not (root / "middlebury").is_dir():
        pytest.fail(
            f"egocomp test data not found at {root} (expected {root / 'middlebury'}/<scene>/disparity.png); "
            "check out the shared data beside the repository or set EGOCOMP_DATA to its directory",
            pytrace=False,
        )
    return root


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The shared data directory (``EGOCOMP_DATA`` or ``../shared/data``)."""
    return _data_dir()


@pytest.fixture(scope="session")
def disparity(data_dir):
    """``disparity(scene, scale=1.0)``: a cached loader of a scene's disparity."""
    cache: dict = {}

    def get(scene: str, scale: float = 1.0) -> np.ndarray:
        key = (scene, scale)
        if key not in cache:
            cache[key] = load_disparity(data_dir, scene, scale)
        return cache[key].copy()

    return get
