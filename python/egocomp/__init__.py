"""egocomp: ego-motion compensation of a walking robot's camera from depth images.

The paper's method ("Type-2 Fuzzy Sets based Ego-Motion Compensation of a Humanoid Robot for
Object Recognition"): fuzzy segmentation of the depth histogram, wavelet feature points per
object, ellipse fits, and fuzzy outlier rejection of the per-object rotation and translation
estimates; then the camera image is warped back. The numerics run in a Rust core.
"""

from importlib.metadata import version as _version

from .camera import Intrinsics
from .compensation import compensate
from .config import EstimatorConfig
from .ellipse import Ellipse, fit_ellipse
from .errors import EgocompError, InternalError
from .estimator import Estimator, estimate_motion, estimate_sequence
from .features import PointSet, dwt2, point_sets
from .fidelity import itf
from .motion import Failure, Motion
from .segmentation import Segmentation, SegmentedObject, segment
from .stabilizer import StabilizedFrame, Stabilizer
from .sweep import fuzziness_curve, local_maxima

__version__ = _version("egocomp")

__all__ = [
    "EgocompError",
    "Ellipse",
    "Estimator",
    "EstimatorConfig",
    "Failure",
    "InternalError",
    "Intrinsics",
    "Motion",
    "PointSet",
    "SegmentedObject",
    "Segmentation",
    "StabilizedFrame",
    "Stabilizer",
    "compensate",
    "dwt2",
    "estimate_motion",
    "estimate_sequence",
    "fit_ellipse",
    "fuzziness_curve",
    "itf",
    "local_maxima",
    "point_sets",
    "segment",
]
