"""Stage 4, wavelet features (section 2.3): the 2-D discrete wavelet transform whose detail
subbands give each object's feature point sets."""

from __future__ import annotations

import numpy as np

from . import _core
from ._arrays import choice, integer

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
