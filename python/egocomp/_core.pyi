"""Type stubs of the compiled core, ``egocomp._core`` (private: use the ``egocomp`` API)."""

from typing import Any, Protocol, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "Border",
    "Config",
    "EgocompError",
    "Ellipse",
    "Estimator",
    "Failure",
    "MAX_PIXELS",
    "Interpolation",
    "InternalError",
    "Motion",
    "Object",
    "PointSet",
    "Segmentation",
    "estimate_motion",
    "estimate_sequence",
    "fit_ellipse",
    "fuzziness_curve",
    "kernels",
    "local_maxima",
    "point_sets",
    "segment",
    "warp",
    "wavedec2",
]

MAX_PIXELS: int

class EgocompError(Exception): ...
class InternalError(EgocompError): ...

@final
class Config:
    def __new__(cls, **fields: Any) -> Config: ...
    @staticmethod
    def default() -> Config: ...
    def as_dict(self) -> dict[str, Any]: ...
    @staticmethod
    def fields() -> list[str]: ...
    @staticmethod
    def choices(field: str) -> list[str] | None: ...

@final
class Failure:
    NO_REFERENCE_OBJECTS: Failure
    INVALID_FRAME: Failure
    NO_CURRENT_OBJECTS: Failure
    NO_MATCH: Failure
    NO_FIT: Failure
    TOO_ROUND: Failure
    NOT_IMPROVED: Failure
    TOO_FEW_POINTS: Failure
    @property
    def text(self) -> str: ...
    @staticmethod
    def all() -> list[Failure]: ...
    def __int__(self) -> int: ...
    def __hash__(self) -> int: ...

@final
class Motion:
    @property
    def rotation_deg(self) -> float: ...
    @property
    def tx(self) -> float: ...
    @property
    def ty(self) -> float: ...
    @property
    def failure(self) -> Failure | None: ...
    @property
    def confidence(self) -> float: ...
    @property
    def n_objects(self) -> int: ...
    @property
    def n_estimates(self) -> int: ...
    @property
    def n_inliers(self) -> int: ...
    @property
    def pose(self) -> list[list[float]] | None: ...

class _Camera(Protocol):
    @property
    def fx(self) -> float: ...
    @property
    def fy(self) -> float: ...
    @property
    def cx(self) -> float: ...
    @property
    def cy(self) -> float: ...

@final
class Estimator:
    def __new__(cls, config: Config, reuse: bool = True, intrinsics: _Camera | None = None) -> Estimator: ...
    def estimate(
        self,
        prev: npt.NDArray[np.generic],
        curr: npt.NDArray[np.generic],
        prev_mask: npt.NDArray[np.bool_] | None = None,
        curr_mask: npt.NDArray[np.bool_] | None = None,
        images: tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]] | None = None,
    ) -> Motion: ...
    @property
    def reuse(self) -> bool: ...
    @property
    def reused(self) -> bool: ...
    def reset(self) -> None: ...

@final
class Object:
    @property
    def label(self) -> int: ...
    @property
    def band(self) -> int: ...
    @property
    def area(self) -> int: ...
    @property
    def centroid(self) -> tuple[float, float]: ...
    @property
    def mean_level(self) -> float: ...
    @property
    def bbox(self) -> tuple[int, int, int, int]: ...
    @property
    def complete(self) -> bool: ...

@final
class Segmentation:
    @property
    def levels(self) -> npt.NDArray[np.uint8]: ...
    @property
    def valid(self) -> npt.NDArray[np.bool_]: ...
    @property
    def curve(self) -> npt.NDArray[np.float64]: ...
    @property
    def thresholds(self) -> list[int]: ...
    @property
    def labels(self) -> npt.NDArray[np.uint32]: ...
    @property
    def objects(self) -> list[Object]: ...

@final
class Ellipse:
    @property
    def centre(self) -> tuple[float, float]: ...
    @property
    def semi_major(self) -> float: ...
    @property
    def semi_minor(self) -> float: ...
    @property
    def angle_deg(self) -> float: ...

@final
class PointSet:
    @property
    def label(self) -> int: ...
    @property
    def level(self) -> int: ...
    @property
    def subband(self) -> str: ...
    @property
    def points(self) -> npt.NDArray[np.float64]: ...
    @property
    def ellipse(self) -> Ellipse | None: ...

@final
class Border:
    CONSTANT: Border
    REPLICATE: Border
    REFLECT: Border
    def __int__(self) -> int: ...

@final
class Interpolation:
    BILINEAR: Interpolation
    NEAREST: Interpolation
    def __int__(self) -> int: ...

def decode_png(data: bytes) -> npt.NDArray[np.uint8] | npt.NDArray[np.uint16]: ...
def estimate_motion(
    prev: npt.NDArray[np.generic],
    curr: npt.NDArray[np.generic],
    config: Config,
    prev_mask: npt.NDArray[np.bool_] | None = None,
    curr_mask: npt.NDArray[np.bool_] | None = None,
    images: tuple[npt.NDArray[np.uint8], npt.NDArray[np.uint8]] | None = None,
    intrinsics: _Camera | None = None,
) -> Motion: ...
def estimate_sequence(frames: list[npt.NDArray[np.generic]], config: Config) -> list[Motion]: ...
def segment(
    depth: npt.NDArray[np.generic], config: Config, mask: npt.NDArray[np.bool_] | None = None
) -> Segmentation: ...
def point_sets(
    depth: npt.NDArray[np.generic], config: Config, mask: npt.NDArray[np.bool_] | None = None
) -> list[PointSet]: ...
def fuzziness_curve(
    hist: npt.NDArray[np.uint64], fuzziness: str, alpha: float, shape_left: float, shape_right: float
) -> npt.NDArray[np.float64]: ...
def kernels() -> str: ...
def local_maxima(curve: npt.NDArray[np.float64], min_prominence: float, min_separation: int) -> list[int]: ...
def wavedec2(
    image: npt.NDArray[np.float64], wavelet: str, level: int, mode: str
) -> tuple[
    npt.NDArray[np.float64],
    list[tuple[npt.NDArray[np.float64], npt.NDArray[np.float64], npt.NDArray[np.float64]]],
]: ...
def fit_ellipse(points: npt.NDArray[np.float64]) -> Ellipse | None: ...
def warp(
    image: npt.NDArray[np.generic],
    matrix: list[list[float]],
    border: Border,
    fill: float,
    interpolation: Interpolation,
) -> npt.NDArray[np.generic]: ...
