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

__all__ = ["DATA_ENV", "data_dir", "load_sample", "shared"]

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


# What the shared data is and where it comes from, for the message of a tool that cannot find it.
SOURCES = (
    "the shared data is not shipped with egocomp: it is a folder of middlebury/ (the Middlebury stereo "
    "scenes of vision.middlebury.edu/stereo/data, as <scene>/disparity.png and image.png listed in "
    "scenes.tsv) and tum_fr1_rpy/ (the first 120 frames of the TUM RGB-D benchmark's freiburg1_rpy, "
    "cvg.cit.tum.de/data/datasets/rgbd-dataset, in its own layout)"
)
HOW = f"pass --data DIR (data_dir=...) or set ${DATA_ENV} to that folder"


def data_dir(path: PathLike | None = None) -> Path:
    """The shared data directory: ``path`` if given, else ``$EGOCOMP_DATA``.

    Parameters
    ----------
    path : str or path-like, optional
        An explicit directory (``--data DIR`` on the command line); it wins over the environment.

    Returns
    -------
    Path
        An existing directory. What it must contain (``middlebury/``, ``tum_fr1_rpy/``, ...) is
        the caller's to check (:func:`shared`).

    Raises
    ------
    FileNotFoundError
        Neither is given, or the one given is not a directory; the message names both ways and
        what the data is.
    """
    if path is not None and str(path) != "":
        root, source = Path(path), "given"
    elif os.environ.get(DATA_ENV):
        root, source = Path(os.environ[DATA_ENV]), f"from ${DATA_ENV}"
    else:
        raise FileNotFoundError(f"no shared data directory: {HOW}; {SOURCES}")
    if not root.is_dir():
        raise FileNotFoundError(f"the data directory {str(root)!r} ({source}) is not a directory: {HOW}; {SOURCES}")
    return root


def shared(name: str, path: PathLike | None = None) -> Path:
    """The folder ``name`` of the shared data directory (:func:`data_dir`).

    Raises
    ------
    FileNotFoundError
        As :func:`data_dir`, or the directory has no such folder; the message names the folder
        looked for, both ways to point at the data, and what the data is.
    """
    root = data_dir(path)
    if not (root / name).is_dir():
        raise FileNotFoundError(f"no {name}/ in the data directory {root}: {HOW}; {SOURCES}")
    return root / name
