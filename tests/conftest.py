"""Shared fixtures: where the real data lives, and a cached loader of its scenes.

The data directory is :func:`egocomp.data.data_dir`'s, and ``$EGOCOMP_DATA`` defaults to the shared
data beside the checkout (``<root>/shared/data``) for the whole session, the processes the tools
spawn included. A missing data directory is an error, not a skip: the suite's oracles need the real
scenes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from egocomp.data import DATA_ENV
from egocomp.data import data_dir as shared_data_dir
from helpers import default_to_sibling_data, load_disparity

default_to_sibling_data()


def _data_dir() -> Path:
    try:
        root = shared_data_dir()
    except FileNotFoundError as exc:
        pytest.fail(f"egocomp test data not found: {exc}", pytrace=False)
    if not (root / "middlebury").is_dir():
        pytest.fail(
            f"egocomp test data not found at {root} (expected {root / 'middlebury'}/<scene>/disparity.png); "
            f"check out the shared data beside the repository or set {DATA_ENV} to its directory",
            pytrace=False,
        )
    return root


@pytest.fixture(scope="session")
def data_dir() -> Path:
    """The shared data directory (``$EGOCOMP_DATA``, by default ``../shared/data``)."""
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
