"""Type stubs of the compiled core, ``egocomp._core`` (private: use the ``egocomp`` API)."""

from typing import final

import numpy as np
import numpy.typing as npt

__all__ = [
    "Config",
    "EgocompError",
    "InternalError",
    "estimate_motion",
    "estimate_sequence",
    "fit_ellipse",
    "fuzziness_curve",
    "local_maxima",
    "segment",
    "warp",
    "wavedec2",
    "_panic_for_tests",
]

class EgocompError(Exception): ...
class InternalError(EgocompError): ...

@final
class Config:
    def __new__(
        cls,
        *,
        depth_kind: str,
        denoise: bool,
        ground_removal: bool,
        ground_tolerance: float,
        kind: str,
        alpha: float,
        shape_left: float,
        shape_right: float,
        min_prominence: float,
        min_separation: int,
        min_area: int,
        wavelet: str,
        level: int,
        mode: str,
        feature_input: str,
        point_sets: str,
        margin: int,
        rel_threshold: float,
        max_axis_ratio: float,
        centre_rotations: bool,
        min_baseline: float,
        gate_level: float,
        gate_area: float,
        gate_distance: float,
        rejection: str,
        rejection_bins: int,
        refine: bool,
        refine_pyramid: int,
        refine_iterations: int,
        parallel_threshold: int,
    ) -> Config: ...

# (rotation_deg, tx, ty, ok, reason, confidence, n_objects, n_estimates, n_inliers)
_MotionTuple = tuple[float, float, float, bool, str, float, int, int, int]
# (label, band, area, (cx, cy), mean_level, (min_row, min_col, max_row, max_col), complete)
_ObjectTuple = tuple[int, int, int, tuple[float, float], float, tuple[int, int, int, int], bool]

def estimate_motion(
    prev: npt.NDArray[np.generic],
    curr: npt.NDArray[np.generic],
    config: Config,
    prev_mask: npt.NDArray[np.bool_] | None = None,
    curr_mask: npt.NDArray[np.bool_] | None = None,
) -> _MotionTuple: ...
def estimate_sequence(frames: list[npt.NDArray[np.generic]], config: Config) -> list[_MotionTuple]: ...
def segment(
    depth: npt.NDArray[np.generic], config: Config, mask: npt.NDArray[np.bool_] | None = None
) -> tuple[
    npt.NDArray[np.uint8],
    npt.NDArray[np.bool_],
    npt.NDArray[np.float64],
    list[int],
    npt.NDArray[np.uint32],
    list[_ObjectTuple],
]: ...
def fuzziness_curve(
    hist: npt.NDArray[np.uint64], kind: str, alpha: float, shape_left: float, shape_right: float
) -> npt.NDArray[np.float64]: ...
def local_maxima(curve: npt.NDArray[np.float64], min_prominence: float, min_separation: int) -> list[int]: ...
def wavedec2(
    image: npt.NDArray[np.float64], wavelet: str, level: int, mode: str
) -> tuple[
    npt.NDArray[np.float64],
    list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]],
]: ...
def fit_ellipse(
    points: npt.NDArray[np.float64],
) -> tuple[tuple[float, float], float, float, float] | None: ...
def warp(
    image: npt.NDArray[np.generic],
    matrix: list[list[float]],
    border: int,
    fill: float,
    nearest: bool,
) -> npt.NDArray[np.generic]: ...
def _panic_for_tests(message: str) -> None: ...
