"""The estimator's parameters: one frozen dataclass whose defaults, names and validation are the
core's (``egocomp._core.Config``), so that the two cannot differ."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any, Literal

from . import _core

DepthKind = Literal["auto", "disparity", "range"]
Fuzziness = Literal["type1", "type2"]
Rejection = Literal["type2", "type1", "median", "none"]
FeatureInput = Literal["mask", "levels"]
PointSets = Literal["level", "subband"]

# The core's defaults, by field: the dataclass's defaults are read from here.
_DEFAULTS: dict[str, Any] = _core.Config.default().as_dict()


@dataclass(frozen=True, kw_only=True)
class EstimatorConfig:
    """Every parameter of the ego-motion estimator, with its default.

    The defaults are the paper's method (noise removal, type-2 ultrafuzziness, α = 2, a linear LR
    membership function, a 2-level Haar transform) with measured departures, each documented at
    its field: point sets per level rather than per subband (``point_sets``), no rotation
    estimates from near-round fits (``max_axis_ratio``), rotation estimates from the fits' centres
    too (``centre_rotations``), median rather than type-2 fuzzy rejection (``rejection``), and,
    for real sensor streams, a working resolution (``max_pixels``) and a direct alignment of the
    frames that refines the paper's estimate, or stands in for it where it fails (``refine``,
    ``refine_prior``, ``refine_never_worse``, ``refine_image``). :meth:`paper` gives the paper as written. Where the
    paper is silent the default is the principled choice documented beside the field.

    The fields are keyword-only. Construction validates them in the core and raises ``ValueError``
    (or ``TypeError`` for a wrong type) naming the bad field. A config pickles, deep-copies and
    compares by its fields.

    Attributes
    ----------
    max_pixels : int
        Beyond the paper: a frame with more pixels than this is estimated at a working
        resolution, the means of its valid pixels over 2×2 blocks (without the lowest and highest
        of three or four, so that one spurious reading a block is left out), halved again while it
        is still too large (both sides stay at least 32 pixels, and at least what ``wavelet_levels``
        needs); the motion is carried back to the frame's pixels exactly. 0 estimates every frame
        as it is.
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
    fuzziness : {"type2", "type1"}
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
    wavelet_levels : int
        Decomposition depth; the paper uses 2.
    wavelet_mode : {"zero", "constant", "symmetric", "reflect", "periodization"}
        Signal extension, as in PyWavelets. "zero" suits a mask on a zero margin.
    feature_input : {"mask", "levels"}
        Transform each object's binary mask, or its levels masked to the object.
    point_sets : {"level", "subband"}
        ``"subband"``: one point set per (level, subband), 3·level per object, as in the paper.
        ``"level"`` (default): the union of a level's H, V and D points. A single subband keeps the
        edges of one orientation *in the image*, so its ellipse does not turn with the object and
        biases the rotation towards 0; the union is the object's whole outline and does turn.
    patch_margin : int
        Pixels added around each object's bounding box before the transform, so the object's edges
        are not cut by the patch border.
    point_threshold : float
        A detail coefficient is a feature point if ``abs(coef) > point_threshold * max(abs(coef))`` in its
        subband.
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
    match_level_gap : float
        Objects match only if their mean levels differ by at most this many levels.
    match_area_ratio : float
        ... and if min(area) / max(area) is at least this.
    match_distance : float
        ... and if their centroids are at most this fraction of the image diagonal apart.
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
        frames over the three rigid parameters (inverse-compositional Gauss–Newton on the valid
        pixels, Huber-weighted; ``rust/refinement/``). A range pair is aligned on its inverse
        range (the disparity a Kinect or stereo camera measures, whose error is even across the
        frame), a disparity pair on its levels. The alignment starts from whichever of the paper's
        estimate, the stream's last motion (``refine_prior``), the identity and the translation
        that best aligns the frames' row and column profiles fits the coarsest pyramid level best.
        Where the paper's estimate failed (on real rooms, walls and floors leave few objects
        wholly in view), the alignment is the estimate if the frames have edges to carry it and it
        aligns them no worse than the identity; ``confidence`` is then ``1 / (1 + u)``, with ``u``
        the end-point error (frame pixels) the alignment's covariance predicts. Default on; ``paper()`` turns
        it off. Not in :mod:`egocomp.reference`.
    refine_pyramid : int
        Pyramid levels of the refinement (2×2 means, down to 32 px a side at the least).
    refine_iterations : int
        Gauss–Newton iterations per pyramid level at most; a level stops sooner at a step below
        0.034° and 0.03 px.
    refine_finest : int
        The finest pyramid level the refinement runs at, 0–7: 0 is the (working) frame itself, 1
        half its size (the coarsest level built, if the pyramid has fewer). Each level coarser
        costs a quarter of the pixels and some accuracy.
    refine_seed : bool
        The paper's estimate, where it exists, is one of the refinement's starts. Off, it is still
        made (its counts, and its failure where the alignment does not carry) but is no start:
        what it contributes (``docs/results/accuracy.md``, ``evaluation.md``, ``real.md``).
        Default on.
    refine_prior : bool
        In a stream (an :class:`~egocomp.Estimator` with ``reuse``), the last pair's motion is
        one of the refinement's starts: a walking or hand-held camera moves much as it did a frame
        before. :func:`estimate_motion` and :func:`estimate_sequence` (whose pairs are estimated
        independently, in parallel) keep no motion.
    refine_never_worse : bool
        Return the identity with ``Failure.NOT_IMPROVED`` unless the refined motion aligns the
        frames at least as well as the identity does, on the residual the refinement minimises
        (the mean Huber loss over the pixels valid in both, at ``refine_finest``; a level of
        more than 32768 pixels is read on every s-th row, s = h·w // 16384). Default on.
    refine_image : bool
        When a pair comes with its camera images (``prev_image``, ``curr_image``), the
        refinement aligns their intensity too (the mean of their colour channels, a photometric
        term in the same Gauss–Newton iterations, with the same robust weights): texture sharpens
        the estimate, and where the image has none (a blank wall, the dark) the depth carries it.
        Off, the images are not read. Default on; :meth:`paper` has no refinement. With
        intrinsics it gives the 6-DoF odometry its photometric term instead, and the in-plane
        estimate (only the odometry's lifted start then) is made from the depth alone.
    pose_max_pixels : int
        With intrinsics (:class:`~egocomp.Estimator`'s ``intrinsics``): the 6-DoF odometry's
        finest level is the frame halved (2×2 means of the valid pixels) until it has at most this
        many pixels, and three coarser levels carry the start to it. 0 aligns the frame itself;
        else at least 256. The default, 80000, is 320×240 of a 640×480 frame. The coarsest level
        aligns all its pixels, each finer one a few thousand of them: the range's spread evenly,
        the image's steepest (``docs/results/groundtruth.md``).
    pose_depth : bool
        The 6-DoF odometry's geometric term: inverse range compared where each point lands (at the
        finest level, not across a range discontinuity, where a sample mixes two surfaces). Off,
        only the photometric term aligns (a pair without images then fails with
        ``Failure.TOO_FEW_POINTS``). Default on.
    pose_lift : bool
        The in-plane estimate, lifted to a pose (a roll about the optical axis and a sideways step
        at the frame's median range), is one of the 6-DoF odometry's starts, with the identity and,
        in a stream with ``refine_prior``, the last pair's pose. It is made only where it can
        help: where there is no last pose, or where the alignment from the others failed or
        moved its in-plane projection more than two pixels of the coarsest level from its
        start (beyond what Gauss–Newton is sure to reach); the pair is then aligned again with
        it among the starts. Otherwise the 6-DoF motion's counts (``n_objects``,
        ``n_estimates``, ``n_inliers``) are 0. Default on.
    parallel_threshold : int
        ``estimate_sequence`` runs pairs in parallel only when there are at least this many (and
        the pool has more than one thread).
    """

    max_pixels: int = _DEFAULTS["max_pixels"]
    depth_kind: DepthKind = _DEFAULTS["depth_kind"]
    denoise: bool = _DEFAULTS["denoise"]
    ground_removal: bool = _DEFAULTS["ground_removal"]
    ground_tolerance: float = _DEFAULTS["ground_tolerance"]
    fuzziness: Fuzziness = _DEFAULTS["fuzziness"]
    alpha: float = _DEFAULTS["alpha"]
    shape_left: float = _DEFAULTS["shape_left"]
    shape_right: float = _DEFAULTS["shape_right"]
    min_prominence: float = _DEFAULTS["min_prominence"]
    min_separation: int = _DEFAULTS["min_separation"]
    min_area: int = _DEFAULTS["min_area"]
    wavelet: str = _DEFAULTS["wavelet"]
    wavelet_levels: int = _DEFAULTS["wavelet_levels"]
    wavelet_mode: str = _DEFAULTS["wavelet_mode"]
    feature_input: FeatureInput = _DEFAULTS["feature_input"]
    point_sets: PointSets = _DEFAULTS["point_sets"]
    patch_margin: int = _DEFAULTS["patch_margin"]
    point_threshold: float = _DEFAULTS["point_threshold"]
    max_axis_ratio: float = _DEFAULTS["max_axis_ratio"]
    centre_rotations: bool = _DEFAULTS["centre_rotations"]
    min_baseline: float = _DEFAULTS["min_baseline"]
    match_level_gap: float = _DEFAULTS["match_level_gap"]
    match_area_ratio: float = _DEFAULTS["match_area_ratio"]
    match_distance: float = _DEFAULTS["match_distance"]
    rejection: Rejection = _DEFAULTS["rejection"]
    rejection_bins: int = _DEFAULTS["rejection_bins"]
    refine: bool = _DEFAULTS["refine"]
    refine_pyramid: int = _DEFAULTS["refine_pyramid"]
    refine_iterations: int = _DEFAULTS["refine_iterations"]
    refine_finest: int = _DEFAULTS["refine_finest"]
    refine_seed: bool = _DEFAULTS["refine_seed"]
    refine_prior: bool = _DEFAULTS["refine_prior"]
    refine_never_worse: bool = _DEFAULTS["refine_never_worse"]
    refine_image: bool = _DEFAULTS["refine_image"]
    pose_max_pixels: int = _DEFAULTS["pose_max_pixels"]
    pose_depth: bool = _DEFAULTS["pose_depth"]
    pose_lift: bool = _DEFAULTS["pose_lift"]
    parallel_threshold: int = _DEFAULTS["parallel_threshold"]

    def __post_init__(self) -> None:
        # The core validates every field (and keeps its copy, which the estimates read).
        object.__setattr__(self, "_core", _core.Config(**self._fields()))

    def _fields(self) -> dict[str, Any]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    def _core_config(self) -> _core.Config:
        """The core's copy of this configuration (made on construction or on unpickling)."""
        core = self.__dict__.get("_core")
        if core is None:
            core = _core.Config(**self._fields())
            object.__setattr__(self, "_core", core)
        return core

    def __getstate__(self) -> dict[str, Any]:
        # The fields only: the core's copy is rebuilt from them where the config arrives.
        return self._fields()

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__dict__.update(state)

    @classmethod
    def paper(cls) -> EstimatorConfig:
        """The paper as written: median noise removal, type-2 ultrafuzziness with α = 2, a linear
        LR membership function, a 2-level Haar transform, one ellipse per (object, level,
        subband), every fit giving a rotation, and type-2 fuzzy rejection, on the frame as it
        comes and with no alignment."""
        return cls(
            fuzziness="type2",
            alpha=2.0,
            shape_left=1.0,
            shape_right=1.0,
            wavelet="haar",
            wavelet_levels=2,
            point_sets="subband",
            max_axis_ratio=1.0,
            centre_rotations=False,
            rejection="type2",
            max_pixels=0,
            refine=False,
            refine_prior=False,
            refine_never_worse=False,
            refine_image=False,
        )

    def replace(self, **changes: Any) -> EstimatorConfig:
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)
