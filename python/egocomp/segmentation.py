"""Stages 1–3 on one frame: levels, the fuzziness sweep, and the objects of the bands its
thresholds cut (section 2.2.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import _arrays, _core
from .config import EstimatorConfig


@dataclass(frozen=True)
class SegmentedObject:
    """One object: an 8-connected component of one band above the background.

    Attributes
    ----------
    label : int
        Its value in :attr:`Segmentation.labels`, from 1.
    band : int
        1 is the farthest band above the background (band 0).
    area : int
        Pixels.
    centroid : tuple of float
        Mean pixel position ``(x, y)``, x = column, y = row.
    mean_level : float
        Mean nearness level.
    bbox : tuple of int
        ``(min_row, min_col, max_row, max_col)``, half-open (as scikit-image's ``regionprops``).
    complete : bool
        Wholly in view: it touches neither the frame's edge nor an invalid region connected to it.
        Only complete objects take part in motion estimates.
    """

    label: int
    band: int
    area: int
    centroid: tuple[float, float]
    mean_level: float
    bbox: tuple[int, int, int, int]
    complete: bool


@dataclass(frozen=True)
class Segmentation:
    """A segmented depth frame.

    Attributes
    ----------
    levels : ndarray of shape (H, W), uint8
        The L = 256 nearness levels (0 where invalid).
    valid : ndarray of shape (H, W), bool
        Valid pixels after masking (and ground removal, if configured).
    curve : ndarray of shape (256,), float64
        The fuzziness (type 1) or ultrafuzziness (type 2) curve; NaN outside the sweep.
    thresholds : ndarray of int64
        Its interior local maxima, ascending: the cuts between bands.
    labels : ndarray of shape (H, W), int32
        0 where there is no object, else the object's label.
    objects : list of SegmentedObject
        By band, then by the raster position of their first pixel.
    """

    levels: np.ndarray
    valid: np.ndarray
    curve: np.ndarray
    thresholds: np.ndarray
    labels: np.ndarray
    objects: list[SegmentedObject]


def frame_args(
    depth: object, config: EstimatorConfig | None, mask: object
) -> tuple[np.ndarray, _core.Config, np.ndarray | None]:
    """One frame's arguments checked and converted as the core reads them: the depth, the core's
    configuration (the defaults for None) and the mask."""
    config = _arrays.config(config)
    d = _arrays.depth(depth, "depth")
    _arrays.deep_enough(d, "depth", config.wavelet_levels)
    return d, config._core_config(), _arrays.mask(mask, "mask", d.shape)


def segment(
    depth: np.ndarray, *, config: EstimatorConfig | None = None, mask: np.ndarray | None = None
) -> Segmentation:
    """Segment one depth frame with the paper's fuzzy sweep.

    Parameters
    ----------
    depth : ndarray of shape (H, W)
        uint8 disparity, uint16 range, or float range in metres (see CONVENTIONS); invalid
        pixels are 0 (integer) or non-finite (float).
    config : EstimatorConfig, optional
        The parameters; the defaults if omitted.
    mask : ndarray of shape (H, W), bool, optional
        False marks further invalid pixels.

    Returns
    -------
    Segmentation
        The number of objects follows from the curve's maxima; nobody sets it.

    Raises
    ------
    TypeError, ValueError
        As :func:`egocomp.estimate_motion` for one frame (including a frame smaller than
        ``2**config.wavelet_levels``, which could not be estimated).
    """
    d, core_config, m = frame_args(depth, config, mask)
    s = _core.segment(d, core_config, m)
    objects = [
        SegmentedObject(
            label=o.label,
            band=o.band,
            area=o.area,
            centroid=o.centroid,
            mean_level=o.mean_level,
            bbox=o.bbox,
            complete=o.complete,
        )
        for o in s.objects
    ]
    return Segmentation(
        levels=s.levels,
        valid=s.valid,
        curve=s.curve,
        thresholds=np.array(s.thresholds, np.int64),
        labels=s.labels.astype(np.int32),
        objects=objects,
    )
