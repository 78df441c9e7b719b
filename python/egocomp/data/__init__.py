"""The data egocomp reads: the embedded sample scene, and where the shared data lives.

The sample ships inside the package (``art.npz``, see ``ATTRIBUTION.md``). The shared data (the
Middlebury scenes, the TUM frames) does not: a tool that reads it is told where it is, by an
argument or by ``$EGOCOMP_DATA``, and :func:`data_dir` is the one place that decides.
"""

from __future__ import annotations

import os
from importlib import resources
from pathlib import Path
from typing import Union

import numpy as np

__all__ = ["DATA_ENV", "data_dir", "load_sample"]

DATA_ENV = "EGOCOMP_DATA"

PathLike = Union[str, os.PathLike]


def load_sample() -> tuple[np.ndarray, np.ndarray]:
    """The embedded Middlebury "Art" scene (Scharstein & Pal, CVPR 2007), half size.

    Returns
    -------
    disparity : ndarray of shape (H, W), uint8
        Ground-truth disparity, 0 = unknown.
    image : ndarray of shape (H, W, 3), uint8
        The left view, BGR.
    """
    with resources.files(__name__).joinpath("art.npz").open("rb") as f, np.load(f) as z:
        return z["disparity"], z["image"]


def data_dir(path: PathLike | None = None) -> Path:
    """The shared data directory: ``path`` if given, else ``$EGOCOMP_DATA``.

    Parameters
    ----------
    path : str or path-like, optional
        An explicit directory (``--data DIR`` on the command line); it wins over the environment.

    Returns
    -------
    Path
        An existing directory. What it must contain (``middlebury/``, ``tum_frame/``, ...) is the
        caller's to check.

    Raises
    ------
    FileNotFoundError
        Neither is given, or the one given is not a directory; the message names both ways.
    """
    how = f"pass --data DIR (data_dir=...) or set ${DATA_ENV}"
    if path is not None and str(path) != "":
        root, source = Path(path), "given"
    elif os.environ.get(DATA_ENV):
        root, source = Path(os.environ[DATA_ENV]), f"from ${DATA_ENV}"
    else:
        raise FileNotFoundError(f"no shared data directory: {how}")
    if not root.is_dir():
        raise FileNotFoundError(f"the data directory {str(root)!r} ({source}) is not a directory: {how}")
    return root
