"""Stage 4, wavelet features (section 2.3): the 2-D discrete wavelet transform whose detail
subbands give each object's feature point sets, and those sets with their stage-5 ellipse fits."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core
from ._arrays import choice, integer
from .config import EstimatorConfig
from .ellipse import Ellipse, of_core
from .segmentation import frame_args

WAVELETS = tuple(_core.Config.choices("wavelet") or ())
MODES = tuple(_core.Config.choices("wavelet_mode") or ())


def dwt2(image: np.ndarray, *, wavelet: str = "haar", level: int = 2, mode: str = "symmetric") -> list:
    """Multi-level 2-D DWT, equal to ``pywt.wavedec2(image, wavelet, mode=mode, level=level)``.

    Parameters
    ----------
    image : ndarray of shape (M, N)
        Any real dtype (converted to float64). M and N must be at least 2**level.
    wavelet : {"haar", "db1", "db2", "db3", "db4"}
    level : int
        At least 1.
    mode : {"zero", "constant", "symmetric", "reflect", "periodization"}
        Signal extension, with PyWavelets' meaning.

    Returns
    -------
    list
        ``[cA_n, (cH_n, cV_n, cD_n), ..., (cH_1, cV_1, cD_1)]``: the approximation, then the
        horizontal, vertical and diagonal details from the coarsest level to the finest, as
        PyWavelets orders them.
    """
    choice("wavelet", wavelet, WAVELETS)
    choice("mode", mode, MODES)
    integer("level", level, low=1, high=30)
    a = np.asarray(image)
    if a.ndim != 2:
        raise ValueError(f"image must be 2-D, got shape {a.shape}")
    if a.dtype.kind not in "biuf":
        raise TypeError(f"image must be real, got dtype {a.dtype}")
    approx, details = _core.wavedec2(a.astype(np.float64), wavelet, level, mode)
    return [approx, *details]


@dataclass(frozen=True)
class PointSet:
    """One object's feature point set (stage 4) and the ellipse fitted to it (stage 5).

    Attributes
    ----------
    label : int
        The object's label in :attr:`egocomp.Segmentation.labels`.
    level : int
        The wavelet level, 1 = finest.
    subband : {"H", "V", "D", "HVD"}
        The detail subband the points come from: horizontal, vertical or diagonal, or ``"HVD"``
        for a level's three in one set (``point_sets="level"``).
    points : ndarray of shape (N, 2), float64
        ``(x, y)`` in the frame's pixels, x = column, y = row.
    ellipse : Ellipse or None
        The fit of the points, None where there is none (fewer than 6 points, or no ellipse).
    """

    label: int
    level: int
    subband: str
    points: np.ndarray
    ellipse: Ellipse | None


def point_sets(
    depth: np.ndarray, *, config: EstimatorConfig | None = None, mask: np.ndarray | None = None
) -> list[PointSet]:
    """Every object's feature point sets and their ellipse fits, as the estimator makes them.

    The frame is segmented as :func:`egocomp.segment` segments it; each object's patch (its
    bounding box grown by ``config.patch_margin``) is transformed, its significant detail
    coefficients become points (``config.point_threshold``), and each set is fitted as the
    estimator fits it. Only objects wholly in view (``complete``) take part in an estimate.

    Parameters
    ----------
    depth : ndarray of shape (H, W)
        As :func:`egocomp.segment` reads it.
    config : EstimatorConfig, optional
        The parameters; the defaults if omitted. ``point_sets`` chooses one set per level and
        subband (``"subband"``, 3 · ``wavelet_levels`` an object) or per level (``"level"``).
    mask : ndarray of shape (H, W), bool, optional
        False marks further invalid pixels.

    Returns
    -------
    list of PointSet
        By object (in :attr:`egocomp.Segmentation.objects`' order), then from the finest level
        to the coarsest and, within a level, H, V, D.

    Raises
    ------
    TypeError, ValueError
        As :func:`egocomp.segment`.
    """
    d, core_config, m = frame_args(depth, config, mask)
    return [
        PointSet(s.label, s.level, s.subband, s.points, of_core(s.ellipse)) for s in _core.point_sets(d, core_config, m)
    ]
