"""Stage 5, the ellipse fit (section 2.4): Halíř & Flusser's numerically stable direct
least-squares fit, which is ellipse-specific (4AC − B² > 0)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _core


@dataclass(frozen=True)
class Ellipse:
    """A fitted ellipse.

    Attributes
    ----------
    centre : tuple of float
        ``(x, y)``, x = column, y = row, in pixels.
    semi_major, semi_minor : float
        Semi-axes, ``semi_major >= semi_minor > 0``.
    angle_deg : float
        The major axis's orientation in [0, 180), counter-clockwise as seen on screen from +x (the
        sense of ``cv2.getRotationMatrix2D``), so a scene rotation by θ adds θ.
    """

    centre: tuple[float, float]
    semi_major: float
    semi_minor: float
    angle_deg: float


def fit_ellipse(points: np.ndarray) -> Ellipse | None:
    """Fit an ellipse to points.

    Parameters
    ----------
    points : ndarray of shape (N, 2)
        ``(x, y)`` coordinates. The fit centres and scales them first.

    Returns
    -------
    Ellipse or None
        None ("no fit") for fewer than 6 points, non-finite or degenerate (e.g. collinear)
        points, or no elliptic solution. Never raises for such data.
    """
    p = np.asarray(points)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ValueError(f"points must have shape (N, 2), got {p.shape}")
    if p.dtype.kind not in "biuf":
        raise TypeError(f"points must be real, got dtype {p.dtype}")
    return of_core(_core.fit_ellipse(p.astype(np.float64)))


def of_core(fit: _core.Ellipse | None) -> Ellipse | None:
    """The core's fit as an :class:`Ellipse` (None as it is)."""
    if fit is None:
        return None
    return Ellipse(centre=fit.centre, semi_major=fit.semi_major, semi_minor=fit.semi_minor, angle_deg=fit.angle_deg)
