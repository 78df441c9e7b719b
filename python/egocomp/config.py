"""The estimator's parameters: one frozen dataclass, validated on construction."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Literal

DepthKind = Literal["auto", "disparity", "range"]
FuzzyKind = Literal["type1", "type2"]
Rejection = Literal["type2", "type1", "median", "none"]
FeatureInput = Literal["mask", "levels"]
PointSets = Literal["level", "subband"]

WAVELETS = ("haar", "db1", "db2", "db3", "db4")
MODES = ("zero", "constant", "symmetric", "reflect", "periodization")


@dataclass(frozen=True)
class EstimatorConfig:
    """Every parameter of the paper's ego-motion estimator, with its default.

    The defaults follow the paper (noise removal, type-2 ultrafuzziness, α = 2, a linear LR
    membership function, a 2-level Haar transform) with four measured departures, each documented
    at its field: point sets per level rather than per subband (``point_sets``), no rotation
    estimates from near-round fits (``max_axis_ratio``), rotation estimates from the fits' centres
    too (``centre_rotations``), and median rather than type-2 fuzzy rejection (``rejection``).
    :meth:`paper` gives the paper as written. Where the paper is silent the default is the
    principled choice documented beside the field. Construction raises ``ValueError`` (or
    ``TypeError`` for a wrong type) naming the bad field.

    Attributes
    ----------
    depth_kind : {"auto", "disparity", "range"}
        How to read a depth frame. ``"auto"``: ``uint8`` is disparity (brighter = nearer), ``uint16``
        and floating point are range (larger = farther). See CONVENTIONS.
    denoise : bool
        Median 3×3 over the valid pixels before segmentation (the paper removes "noise", section 2.1).
        On by default: it removes the isolated pixels that resampling and sensor noise leave, which
        otherwise change objects' outlines from frame to frame.
    ground_removal : bool
        Remove the ground plane before segmentation (the paper removes "ground"). The ground is the
        one surface whose nearness grows steadily towards the bottom of the frame, a sloping line
        in the v-disparity image (a histogram of levels per row): a least-squares line through the
        lower half's per-row modal levels, refitted twice without the rows off it, is the ground
        if it slopes the right way and enough rows support it; pixels within ``ground_tolerance``
        levels of it, from its first row down, become invalid. See ``rust/levels.rs`` and
        :func:`egocomp.reference.ground_line`. Default off.
    ground_tolerance : float
        Levels within this distance of the fitted ground line are removed.
    kind : {"type2", "type1"}
        Segmentation measure: type-2 ultrafuzziness, eq. (8), or type-1 linear fuzziness, eq. (7).
    alpha : float
        The hedge exponent of eq. (6), μ_upper = μ^(1/α), μ_lower = μ^α; must be > 1.
    shape_left, shape_right : float
        The exponents of the LR membership function, eq. (9) (its α and β); must be > 0.
    min_prominence : float
        A local maximum of the curve is a threshold only if its prominence is at least this fraction
        of the curve's maximum. 0 keeps every strict local maximum, as the paper does.
    min_separation : int
        Thresholds closer than this many levels to a higher one are dropped. 1 keeps all.
    min_area : int
        The smallest object, in pixels (an 8-connected component of one band).
    wavelet : {"haar", "db1", "db2", "db3", "db4"}
        The feature wavelet (section 2.3).
    level : int
        Decomposition depth; the paper uses 2.
    mode : {"zero", "constant", "symmetric", "reflect", "periodization"}
        Signal extension, as in PyWavelets. "zero" suits a mask on a zero margin.
    feature_input : {"mask", "levels"}
        Transform each object's binary mask, or its levels masked to the object.
    point_sets : {"level", "subband"}
        ``"subband"``: one point set per (level, subband), 3·level per object, as in the paper.
        ``"level"`` (default): the union of a level's H, V and D points. A single subband keeps the
        edges of one orientation *in the image*, so its ellipse does not turn with the object and
        biases the rotation towards 0; the union is the object's whole outline and does turn.
    margin : int
        Pixels added around each object's bounding box before the transform, so the object's edges
        are not cut by the patch border.
    rel_threshold : float
        A detail coefficient is a feature point if |coef| > rel_threshold · max|coef| of its subband.
    max_axis_ratio : float
        A fit whose minor/major axis ratio exceeds this is too round to have a reliable orientation
        and gives no rotation estimate (it still gives a translation estimate). The angle's error
        grows as 1/(1 − ratio²); the paper sets no limit (``paper()`` uses 1).
    centre_rotations : bool
        Beyond the paper: also take a rotation estimate from every two fits whose centres are more
        than ``min_baseline`` apart, since a rigid motion turns the vector between them by θ. Over
        a long baseline a centre's sub-pixel error moves that direction far less than it moves an
        ellipse's axis; this roughly halves the rotation error, and the translation error with
        it (eq. (15) undoes the rotation about the image centre). ``paper()`` turns it off.
    min_baseline : float
        The shortest such baseline, as a fraction of the image diagonal.
    gate_level : float
        Objects match only if their mean levels differ by at most this many levels.
    gate_area : float
        ... and if min(area) / max(area) is at least this.
    gate_distance : float
        ... and if their centroids are at most this many pixels apart.
    rejection : {"median", "type2", "type1", "none"}
        Outlier rejection of the estimates (section 2.4): median ± 3 scaled MADs (default), the
        paper's type-2 fuzzy threshold, the same with type-1 fuzziness, or none. On simulated
        estimate sets (a normal cluster of 6–36 values with 0–40 % wide outliers) the median rule's
        mean error is about half the fuzzy threshold's: with so few values the fuzzy sweep's
        histogram is sparse and its maxima split the inlier cluster.
    rejection_bins : int
        Bins of the estimate histogram that the rejection sweep runs over (over [min, max] of the values).
    refine : bool
        Beyond the paper: refine the estimate by a direct coarse-to-fine alignment of the two
        frames' levels over the three rigid parameters (inverse-compositional Gauss–Newton on the
        valid pixels, Huber-weighted; ``rust/refinement.rs``). It starts from the paper's estimate,
        or from the identity where that failed; such a result counts (``ok``, confidence = the
        agreement) only if at least 80 % of the overlapping gradient pixels then agree within 8
        levels. Default off. Not in :mod:`egocomp.reference`.
    refine_pyramid : int
        Pyramid levels of the refinement (2×2 means, down to 32 px a side at the least).
    refine_iterations : int
        Gauss–Newton iterations per pyramid level at most; a level stops sooner at a step below
        0.011° and 0.01 px.
    parallel_threshold : int
        ``estimate_sequence`` runs pairs in parallel only when there are at least this many (and
        the pool has more than one thread).
    """

    depth_kind: DepthKind = "auto"
    denoise: bool = True
    ground_removal: bool = False
    ground_tolerance: float = 2.0
    kind: FuzzyKind = "type2"
    alpha: float = 2.0
    shape_left: float = 1.0
    shape_right: float = 1.0
    min_prominence: float = 0.0
    min_separation: int = 1
    min_area: int = 200
    wavelet: str = "haar"
    level: int = 2
    mode: str = "zero"
    feature_input: FeatureInput = "mask"
    point_sets: PointSets = "level"
    margin: int = 8
    rel_threshold: float = 0.1
    max_axis_ratio: float = 0.8
    centre_rotations: bool = True
    min_baseline: float = 0.05
    gate_level: float = 12.0
    gate_area: float = 0.8
    gate_distance: float = 0.2
    rejection: Rejection = "median"
    rejection_bins: int = 256
    refine: bool = False
    refine_pyramid: int = 3
    refine_iterations: int = 30
    parallel_threshold: int = 2

    def __post_init__(self) -> None:
        _choice("depth_kind", self.depth_kind, ("auto", "disparity", "range"))
        _choice("kind", self.kind, ("type1", "type2"))
        _choice("wavelet", self.wavelet, WAVELETS)
        _choice("mode", self.mode, MODES)
        _choice("feature_input", self.feature_input, ("mask", "levels"))
        _choice("point_sets", self.point_sets, ("level", "subband"))
        _choice("rejection", self.rejection, ("type2", "type1", "median", "none"))
        for name in ("denoise", "ground_removal", "centre_rotations", "refine"):
            if not isinstance(getattr(self, name), bool):
                raise TypeError(f"{name} must be a bool, got {getattr(self, name)!r}")
        _number("alpha", self.alpha, low=1.0, low_open=True)
        _number("shape_left", self.shape_left, low=0.0, low_open=True)
        _number("shape_right", self.shape_right, low=0.0, low_open=True)
        _number("ground_tolerance", self.ground_tolerance, low=0.0)
        _number("min_prominence", self.min_prominence, low=0.0, high=1.0, high_open=True)
        _number("rel_threshold", self.rel_threshold, low=0.0, high=1.0, high_open=True)
        _number("max_axis_ratio", self.max_axis_ratio, low=0.0, high=1.0)
        _number("min_baseline", self.min_baseline, low=0.0)
        _number("gate_level", self.gate_level, low=0.0)
        _number("gate_area", self.gate_area, low=0.0, high=1.0)
        _number("gate_distance", self.gate_distance, low=0.0)
        _integer("min_separation", self.min_separation, low=1)
        _integer("min_area", self.min_area, low=1)
        _integer("level", self.level, low=1, high=8)
        _integer("margin", self.margin, low=0)
        _integer("rejection_bins", self.rejection_bins, low=3, high=65536)
        _integer("refine_pyramid", self.refine_pyramid, low=1, high=8)
        _integer("refine_iterations", self.refine_iterations, low=1, high=1000)
        _integer("parallel_threshold", self.parallel_threshold, low=1)

    @classmethod
    def paper(cls) -> EstimatorConfig:
        """The paper as written: median noise removal, type-2 ultrafuzziness with α = 2, a linear
        LR membership function, a 2-level Haar transform, one ellipse per (object, level,
        subband), every fit giving a rotation, and type-2 fuzzy rejection."""
        return cls(
            kind="type2",
            alpha=2.0,
            shape_left=1.0,
            shape_right=1.0,
            wavelet="haar",
            level=2,
            point_sets="subband",
            max_axis_ratio=1.0,
            centre_rotations=False,
            rejection="type2",
        )

    def _core_config(self) -> object:
        """The Rust core's copy of this configuration, built once (the reference never needs it)."""
        core = self.__dict__.get("_core")
        if core is None:
            from . import _core

            core = _core.Config(**{f.name: getattr(self, f.name) for f in dataclasses.fields(self)})
            object.__setattr__(self, "_core", core)
        return core

    def replace(self, **changes: object) -> EstimatorConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _choice(name: str, value: object, allowed: tuple[str, ...]) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")


def _number(
    name: str,
    value: object,
    *,
    low: float | None = None,
    high: float | None = None,
    low_open: bool = False,
    high_open: bool = False,
) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{name} must be a number, got {type(value).__name__} {value!r}")
    try:
        v = float(value)
    except OverflowError:
        v = math.inf
    bad = not math.isfinite(v)
    if low is not None:
        bad |= v <= low if low_open else v < low
    if high is not None:
        bad |= v >= high if high_open else v > high
    if bad:
        lo = "" if low is None else ("> " if low_open else ">= ") + f"{low:g}"
        hi = "" if high is None else ("< " if high_open else "<= ") + f"{high:g}"
        rng = " and ".join(x for x in (lo, hi) if x)
        raise ValueError(f"{name} must be finite and {rng}, got {value!r}")


def _integer(name: str, value: object, *, low: int, high: int | None = 2**64 - 1) -> None:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{name} must be an int, got {type(value).__name__} {value!r}")
    if value < low or (high is not None and value > high):
        rng = f">= {low}" + ("" if high is None else f" and <= {high}")
        raise ValueError(f"{name} must be {rng}, got {value!r}")
