"""Stage 2, the fuzziness sweep (section 2.2): eq. (7) type-1 fuzziness or eq. (8) type-2
ultrafuzziness of the LR membership function of eq. (9), swept along the gray levels."""

from __future__ import annotations

import numpy as np

from . import _core
from ._arrays import choice, integer, number


def fuzziness_curve(
    hist: np.ndarray,
    *,
    fuzziness: str = "type2",
    alpha: float = 2.0,
    shape_left: float = 1.0,
    shape_right: float = 1.0,
) -> np.ndarray:
    """The sweep curve of a histogram.

    Parameters
    ----------
    hist : ndarray of shape (L,)
        Non-negative integer counts h(g) below 2**64 (any integer dtype, or whole floats).
    fuzziness : {"type2", "type1"}
        Ultrafuzziness, eq. (8), with μ_upper = μ^(1/α) and μ_lower = μ^α (eq. 6), or linear
        fuzziness, eq. (7).
    alpha : float
        The hedge exponent of eq. (6), > 1 (unused for type 1).
    shape_left, shape_right : float
        The exponents of L(g) and R(g) in eq. (9), > 0.

    Returns
    -------
    curve : ndarray of shape (L,), float64
        At every T with g_min < T < g_max (the lowest and highest occupied bins) the measure of
        the membership function placed at T, ``2/MN · Σ_g h(g) · m(μ_T(g))``; NaN elsewhere.
    """
    choice("fuzziness", fuzziness, ("type1", "type2"))
    number("alpha", alpha, low=1.0, low_open=True)
    number("shape_left", shape_left, low=0.0, low_open=True)
    number("shape_right", shape_right, low=0.0, low_open=True)
    h = np.asarray(hist)
    if h.ndim != 1:
        raise ValueError(f"hist must be 1-D, got shape {h.shape}")
    if h.dtype.kind not in "biuf":
        raise TypeError(f"hist must hold real counts, got dtype {h.dtype}")
    if h.size and (np.any(h < 0) or not np.all(np.isfinite(h)) or np.any(h != np.round(h))):
        raise ValueError(f"hist must hold non-negative whole counts, got dtype {h.dtype}")
    if h.size and float(np.max(h)) >= 2.0**64:
        raise ValueError(f"hist counts must fit 64 bits, got a count of {float(np.max(h)):.3g}")
    return _core.fuzziness_curve(h.astype(np.uint64), fuzziness, float(alpha), float(shape_left), float(shape_right))


def local_maxima(curve: np.ndarray, *, min_prominence: float = 0.0, min_separation: int = 1) -> np.ndarray:
    """The thresholds of a sweep curve: its strict interior local maxima, ascending.

    The first and last sweep positions are never maxima; a plateau counts once, at its middle.
    ``min_prominence`` (a fraction of the curve's maximum) and ``min_separation`` (levels) drop
    noise maxima. Returns an int64 array.
    """
    number("min_prominence", min_prominence, low=0.0, high=1.0, high_open=True)
    integer("min_separation", min_separation, low=1)
    c = np.asarray(curve)
    if c.dtype.kind not in "biuf":
        raise TypeError(f"curve must be real, got dtype {c.dtype}")
    c = c.astype(np.float64)
    if c.ndim != 1:
        raise ValueError(f"curve must be 1-D, got shape {c.shape}")
    return np.array(_core.local_maxima(c, float(min_prominence), int(min_separation)), np.int64)
