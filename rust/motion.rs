//! The whole estimate of one pair (section 2): how the scene moved between two depth frames
//! (CONVENTIONS, "Motion"), or why it could not be estimated ([`Failure`]). The state a stream
//! keeps from pair to pair is the [`crate::estimator::Estimator`]'s.

use ndarray::ArrayView2;

use crate::config::Config;
use crate::correspondence::{self, match_objects_into};
use crate::ellipse::{fit_ellipse, Ellipse};
use crate::error::{Error, Result};
use crate::estimates::{centre_rotations, rotations, translations};
use crate::features::{self, object_point_sets_into};
use crate::levels::{self, levels_into, reshape, Depth, Levels};
use crate::refinement::Pyramid;
use crate::rejection::{self, mean_of, reject_into};
use crate::segmentation::{self, segment_into, Segmentation};
use crate::sweep::{self, histogram, local_maxima_into};

/// Why a pair of frames could not be estimated. A failed [`Motion`] is the identity.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Failure {
    /// The previous frame has no object wholly in view (or no valid pixel at all): nothing to
    /// track.
    NoReferenceObjects,
    /// The current frame has no valid pixel.
    InvalidFrame,
    /// The current frame has no object wholly in view.
    NoCurrentObjects,
    /// No object of the previous frame matched one of the current frame.
    NoMatch,
    /// No matched object gave an ellipse fit in both frames.
    NoFit,
    /// Every fit is too round to have an orientation.
    TooRound,
    /// The estimate aligned the frames worse than the identity does.
    NotImproved,
    /// Too few pixels with a range reading in both frames to align them in 6-DoF.
    TooFewPoints,
}

impl Failure {
    /// Every failure, in the order of the checks that find them.
    pub const ALL: [Failure; 8] = [
        Failure::NoReferenceObjects,
        Failure::InvalidFrame,
        Failure::NoCurrentObjects,
        Failure::NoMatch,
        Failure::NoFit,
        Failure::TooRound,
        Failure::NotImproved,
        Failure::TooFewPoints,
    ];

    /// What went wrong, in words (a failed motion's `reason`).
    pub fn text(self) -> &'static str {
        match self {
            Failure::NoReferenceObjects => "no object wholly in view in the previous frame",
            Failure::InvalidFrame => "the current frame has no valid pixel",
            Failure::NoCurrentObjects => "no object wholly in view in the current frame",
            Failure::NoMatch => "no object of the previous frame matched one in the current frame",
            Failure::NoFit => "no matched object gave an ellipse fit in both frames",
            Failure::TooRound => "every fit is too round to give an orientation",
            Failure::NotImproved => "the estimate aligned the frames worse than the identity",
            Failure::TooFewPoints => {
                "too few pixels with a range reading in both frames to align them in 6-DoF"
            }
        }
    }
}

impl std::fmt::Display for Failure {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.text())
    }
}

/// A rotation about the image centre, then a translation; see CONVENTIONS.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Degrees, positive = counter-clockwise on screen (as `cv2.getRotationMatrix2D`).
    pub rotation_deg: f64,
    /// Pixels along x.
    pub tx: f64,
    /// Pixels along y.
    pub ty: f64,
    /// Why the pair could not be estimated; `None` when it was. A failed motion is the identity.
    pub failure: Option<Failure>,
    /// Fraction of the translation estimates that are inliers in both x and y.
    pub confidence: f64,
    /// Matched objects.
    pub n_objects: usize,
    /// (object, point set) pairs with an ellipse fit in both frames.
    pub n_estimates: usize,
    /// Of those, the inliers in both x and y.
    pub n_inliers: usize,
    /// The camera's 6-DoF motion `[[R, t], [0, 1]]` (previous camera's coordinates to the
    /// current one's, the range frames' units), by rows, when the estimator has intrinsics and
    /// the pair was estimated.
    pub pose: Option<[[f64; 4]; 4]>,
}

impl Motion {
    /// A failed estimate: the identity, flagged.
    pub fn failed(failure: Failure, n_objects: usize, n_estimates: usize) -> Motion {
        Motion {
            rotation_deg: 0.0,
            tx: 0.0,
            ty: 0.0,
            failure: Some(failure),
            confidence: 0.0,
            n_objects,
            n_estimates,
            n_inliers: 0,
            pose: None,
        }
    }

    /// Whether the pair was estimated.
    pub fn ok(&self) -> bool {
        self.failure.is_none()
    }
}

/// One frame taken through stages 1–3, with the thresholds that cut it and, when they are its
/// own, the curve they came from (empty otherwise).
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub levels: Levels,
    pub curve: Vec<f64>,
    pub thresholds: Vec<usize>,
    pub segmentation: Segmentation,
}

impl Frame {
    /// A frame with only its validity: its levels 0, no thresholds and no objects.
    pub(crate) fn unanalysed(&mut self) {
        let levels = &mut self.levels;
        reshape(&mut levels.levels, levels.valid.dim(), 0);
        levels.levels.fill(0);
        self.curve.clear();
        self.thresholds.clear();
        self.segmentation.objects.clear();
    }

    /// Stage 4 on one of this frame's objects, into `sets`.
    fn point_sets(
        &self,
        object: usize,
        config: &Config,
        scratch: &mut features::Scratch,
        sets: &mut Vec<Vec<[f64; 2]>>,
    ) {
        object_point_sets_into(
            &self.levels.levels,
            &self.segmentation.labels,
            &self.segmentation.objects[object],
            &config.features,
            scratch,
            sets,
        );
    }
}

/// The reusable buffers of every stage of an estimate.
#[derive(Clone, Debug, Default)]
pub(crate) struct Buffers {
    levels: levels::Scratch,
    thresholds: Vec<usize>,
    sweep: sweep::Scratch,
    segmentation: segmentation::Scratch,
    matching: correspondence::Scratch,
    matches: Vec<(usize, usize)>,
    features: features::Scratch,
    sets_prev: Vec<Vec<[f64; 2]>>,
    sets_curr: Vec<Vec<[f64; 2]>>,
    pairs: Vec<(Ellipse, Ellipse)>,
    rotations: Vec<f64>,
    t_x: Vec<f64>,
    t_y: Vec<f64>,
    keep: Vec<bool>,
    keep_x: Vec<bool>,
    keep_y: Vec<bool>,
    rejection: rejection::Scratch,
    pub(crate) pyramid: Pyramid,
    /// The two frames' inverse range, for the pyramid.
    pub(crate) inverse: [Vec<f64>; 2],
}

/// The most pixels a frame may have: 2^27 (about 11585 × 11585). A pair takes about 40 bytes a pixel.
pub const MAX_PIXELS: usize = 1 << 27;

fn check_pixels(dim: (usize, usize)) -> Result<()> {
    if dim.0.saturating_mul(dim.1) > MAX_PIXELS {
        return Err(Error::TooLarge {
            max: MAX_PIXELS,
            rows: dim.0,
            cols: dim.1,
        });
    }
    Ok(())
}

pub(crate) fn check_size(dim: (usize, usize), config: &Config) -> Result<()> {
    check_pixels(dim)?;
    let min = 1usize << config.features.levels;
    if dim.0 < min || dim.1 < min {
        return Err(Error::TooSmall {
            level: config.features.levels,
            min,
            rows: dim.0,
            cols: dim.1,
        });
    }
    Ok(())
}

/// The union of two nearness ranges: a pair of frames shares one, so that their levels correspond.
pub(crate) fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
    match (a, b) {
        (Some(a), Some(b)) => Some((a.0.min(b.0), a.1.max(b.1))),
        (a, b) => a.or(b),
    }
}

/// Stages 1–3 of one frame over `range`, banded by `thresholds` if given, else by its own.
///
/// # Errors
/// A mask of the wrong shape.
pub fn analyse(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    config: &Config,
    range: Option<(f64, f64)>,
    thresholds: Option<&[usize]>,
) -> Result<Frame> {
    let mut frame = Frame::default();
    depth.valid_into(mask, &mut frame.levels.valid)?;
    analyse_into(
        &mut frame,
        depth,
        config,
        range,
        thresholds,
        &mut Buffers::default(),
    );
    Ok(frame)
}

/// [`analyse`] into `frame`, whose `levels.valid` already holds the frame's validity.
pub(crate) fn analyse_into(
    frame: &mut Frame,
    depth: &Depth,
    config: &Config,
    range: Option<(f64, f64)>,
    thresholds: Option<&[usize]>,
    buffers: &mut Buffers,
) {
    levels_only_into(frame, depth, config, range, buffers);
    match thresholds {
        // A frame banded by another's thresholds needs no curve of its own.
        Some(t) => {
            frame.curve.clear();
            frame.thresholds.clear();
            frame.thresholds.extend_from_slice(t);
        }
        None => own_thresholds(frame, config, buffers),
    }
    segment_levels(frame, config, buffers);
}

/// Stage 1 alone into `frame` (as [`analyse_into`]): its levels, and no thresholds or objects.
pub(crate) fn levels_only_into(
    frame: &mut Frame,
    depth: &Depth,
    config: &Config,
    range: Option<(f64, f64)>,
    buffers: &mut Buffers,
) {
    levels_into(
        depth,
        &config.levels,
        range,
        &mut frame.levels,
        &mut buffers.levels,
    );
    frame.curve.clear();
    frame.thresholds.clear();
    frame.segmentation.objects.clear();
}

/// Stage 2 on a frame's levels: its sweep curve and the thresholds at its maxima.
fn own_thresholds(frame: &mut Frame, config: &Config, buffers: &mut Buffers) {
    let hist = histogram(&frame.levels.levels, &frame.levels.valid);
    let sweep = &config.sweep;
    sweep
        .sweep
        .curve_into(&hist, &mut frame.curve, &mut buffers.sweep);
    local_maxima_into(
        &frame.curve,
        sweep.min_prominence,
        sweep.min_separation,
        &mut frame.thresholds,
        &mut buffers.sweep,
    );
}

/// Stage 3 on a frame's levels, with its thresholds.
fn segment_levels(frame: &mut Frame, config: &Config, buffers: &mut Buffers) {
    segment_into(
        &frame.levels.levels,
        &frame.levels.valid,
        &frame.thresholds,
        config.segmentation.min_area,
        &mut frame.segmentation,
        &mut buffers.segmentation,
    );
}

/// A frame banded with another's thresholds, made its own: its curve and thresholds, and its
/// segmentation again only if the thresholds differ.
pub(crate) fn rethreshold(frame: &mut Frame, config: &Config, buffers: &mut Buffers) {
    // The banding thresholds go to the spare buffer, whose room takes the frame's own.
    std::mem::swap(&mut frame.thresholds, &mut buffers.thresholds);
    own_thresholds(frame, config, buffers);
    if frame.thresholds != buffers.thresholds {
        segment_levels(frame, config, buffers);
    }
}

/// Segments a single frame over its own valid range (the Python `egocomp.segment`).
///
/// # Errors
/// An invalid configuration, a frame of more than [`MAX_PIXELS`] pixels, or a bad mask.
pub fn segment_frame(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    config: &Config,
) -> Result<Frame> {
    config.validate()?;
    let mut frame = Frame::default();
    depth.valid_into(mask, &mut frame.levels.valid)?;
    let range = depth.nearness_range(&frame.levels.valid, config.levels.depth_kind);
    analyse_into(
        &mut frame,
        depth,
        config,
        range,
        None,
        &mut Buffers::default(),
    );
    Ok(frame)
}

/// One object's feature point set (stage 4) and the ellipse fitted to it (stage 5).
#[derive(Clone, Debug, PartialEq)]
pub struct ObjectPoints {
    /// The object's label in its frame's segmentation.
    pub label: u32,
    /// The wavelet level, 1 = finest.
    pub level: usize,
    /// The detail subband, or `None` for a level's three subbands in one set
    /// ([`features::PointSets::Level`]).
    pub subband: Option<features::Subband>,
    /// The points `[x, y]` in full-image pixel coordinates.
    pub points: Vec<[f64; 2]>,
    /// The Halíř–Flusser fit of the points, or `None` where there is none.
    pub ellipse: Option<Ellipse>,
}

/// Stages 4 and 5 on one frame segmented as [`segment_frame`] segments it: every object's point
/// sets, made and fitted as the estimator makes and fits them, by object (in the segmentation's
/// order), then by level and subband (as [`features::object_point_sets`] orders them).
///
/// # Errors
/// As [`segment_frame`].
pub fn frame_point_sets(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    config: &Config,
) -> Result<Vec<ObjectPoints>> {
    const SUBBANDS: [features::Subband; 3] = [
        features::Subband::Horizontal,
        features::Subband::Vertical,
        features::Subband::Diagonal,
    ];
    let frame = segment_frame(depth, mask, config)?;
    let joint = config.features.point_sets == features::PointSets::Level;
    let mut out = Vec::new();
    for object in &frame.segmentation.objects {
        let sets = features::object_point_sets(
            &frame.levels.levels,
            &frame.segmentation.labels,
            object,
            &config.features,
        );
        for (k, points) in sets.into_iter().enumerate() {
            let (level, subband) = if joint {
                (k + 1, None)
            } else {
                (k / 3 + 1, Some(SUBBANDS[k % 3]))
            };
            out.push(ObjectPoints {
                label: object.label,
                level,
                subband,
                ellipse: fit_ellipse(&points),
                points,
            });
        }
    }
    Ok(out)
}

/// The least edge support (pixels with a gradient, see [`crate::refinement::Refined`]) of each
/// frame at which a refinement is an estimate where the paper's estimate failed: a flat frame
/// agrees with any motion.
const MIN_SUPPORT: usize = 256;

/// Refinement (beyond the paper). It starts from whichever of the paper's estimate, `prior` (the
/// last pair's motion, in a stream that asks for it), the identity and the frames' profile shift
/// (in each channel) aligns the coarsest level best (the first of equals), and its motion is an
/// estimate where the paper's failed if both frames have edges to carry it and it aligns them no
/// worse than the identity. With `never_worse`, that test is made of every motion, and one that fails it is
/// refused with [`Failure::NotImproved`]. The motion's confidence is `1 / (1 + u)`, with `u` the
/// end-point error the alignment's covariance predicts ([`Pyramid::uncertainty`]) in the frame's
/// pixels, `scale` of them to a pixel of the pyramid's level 0.
/// `pyramid` holds the two frames', built once for the starts, the refinement and the checks.
pub(crate) fn refine_motion(
    motion: &mut Motion,
    config: &Config,
    pyramid: &mut Pyramid,
    prior: Option<(f64, f64, f64)>,
    scale: f64,
) {
    let params = &config.refinement;
    let (finest, coarsest) = (pyramid.finest(params.finest), pyramid.coarsest());
    let identity = (0.0, 0.0, 0.0);
    let seed = (params.seed && motion.ok()).then_some((motion.rotation_deg, motion.tx, motion.ty));
    let with_intensity = pyramid.has_intensity();
    let mut shift = |c: usize| {
        let (tx, ty) = pyramid.profile_shift(c, coarsest);
        (0.0, tx, ty)
    };
    let depth_shift = shift(0);
    let intensity_shift = with_intensity.then(|| shift(1));
    let starts = [
        seed,
        prior,
        Some(identity),
        Some(depth_shift),
        intensity_shift,
    ];
    let mut init = identity;
    let mut least = f64::INFINITY;
    for start in starts.into_iter().flatten() {
        if let Some(cost) = pyramid.cost_at(coarsest, start).filter(|&c| c < least) {
            (init, least) = (start, cost);
        }
    }
    let Some(r) = pyramid.refine(init, params.iterations, finest) else {
        return;
    };
    let refined = (r.rotation_deg, r.tx, r.ty);
    if !motion.ok() && (r.support < MIN_SUPPORT || !pyramid.image_has_edges(finest, MIN_SUPPORT)) {
        return; // the paper's failure stands
    }
    if params.never_worse || !motion.ok() {
        match no_worse(pyramid, finest, refined) {
            Some(true) => {}
            // A pair with nothing in common cannot be judged: the paper's failure says why.
            None if !motion.ok() => return,
            _ => {
                if params.never_worse {
                    *motion =
                        Motion::failed(Failure::NotImproved, motion.n_objects, motion.n_estimates);
                }
                return; // else the paper's failure stands
            }
        }
    }
    motion.failure = None;
    motion.confidence = 1.0 / (1.0 + scale * pyramid.uncertainty());
    (motion.rotation_deg, motion.tx, motion.ty) = refined;
}

/// Whether `motion` aligns the frames at pyramid level `k` no worse than the identity does, on the
/// residual the alignment minimises, or `None` when either leaves no pixel in common. Not worse
/// rather than better: a repeated frame is aligned as well by both.
pub(crate) fn no_worse(pyramid: &Pyramid, k: usize, motion: (f64, f64, f64)) -> Option<bool> {
    let cost = pyramid.cost_at(k, motion)?;
    Some(cost <= pyramid.cost_at(k, (0.0, 0.0, 0.0))?)
}

/// Stages 4–7 on two analysed frames.
pub(crate) fn estimate_from(
    a: &Frame,
    b: &Frame,
    config: &Config,
    buffers: &mut Buffers,
) -> Motion {
    let Buffers {
        matching,
        matches,
        features,
        sets_prev,
        sets_curr,
        pairs,
        rotations: rot,
        t_x,
        t_y,
        keep,
        keep_x,
        keep_y,
        rejection,
        ..
    } = buffers;
    let (h, w) = a.levels.levels.dim();
    if !a.segmentation.any_complete() {
        return Motion::failed(Failure::NoReferenceObjects, 0, 0);
    }
    let diagonal = (w as f64).hypot(h as f64);
    match_objects_into(
        &a.segmentation.objects,
        &b.segmentation.objects,
        &config.correspondence,
        diagonal,
        matches,
        matching,
    );
    if matches.is_empty() {
        // Why nothing matched, found only on this path: the pixel scan costs the estimates nothing.
        let failure = if !b.levels.valid.iter().any(|&v| v) {
            Failure::InvalidFrame
        } else if !b.segmentation.any_complete() {
            Failure::NoCurrentObjects
        } else {
            Failure::NoMatch
        };
        return Motion::failed(failure, 0, 0);
    }
    pairs.clear();
    for &(i, j) in matches.iter() {
        a.point_sets(i, config, features, sets_prev);
        b.point_sets(j, config, features, sets_curr);
        for (p, q) in sets_prev.iter().zip(sets_curr.iter()) {
            if let (Some(e), Some(f)) = (fit_ellipse(p), fit_ellipse(q)) {
                pairs.push((e, f));
            }
        }
    }
    let n_objects = matches.len();
    if pairs.is_empty() {
        return Motion::failed(Failure::NoFit, n_objects, 0);
    }
    let sweep = &config.sweep.sweep;
    let estimates = &config.estimates;
    rot.clear();
    rot.extend(rotations(pairs, estimates.max_axis_ratio));
    if estimates.centre_rotations {
        rot.extend(centre_rotations(pairs, estimates.min_baseline * diagonal));
    }
    if rot.is_empty() {
        return Motion::failed(Failure::TooRound, n_objects, pairs.len());
    }
    let (method, bins) = (config.rejection.method, config.rejection.bins);
    reject_into(rot, method, sweep, bins, keep, rejection);
    let theta = mean_of(rot, keep);
    let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    t_x.clear();
    t_y.clear();
    for [x, y] in translations(pairs, theta, c0) {
        t_x.push(x);
        t_y.push(y);
    }
    reject_into(t_x, method, sweep, bins, keep_x, rejection);
    reject_into(t_y, method, sweep, bins, keep_y, rejection);
    let (mx, my) = (mean_of(t_x, keep_x), mean_of(t_y, keep_y));
    // Eq. (15)'s T is R(θ)⁻¹ (tx, ty) in the Motion convention: converted here, once.
    let (sin, cos) = theta.to_radians().sin_cos();
    let n_inliers = keep_x
        .iter()
        .zip(keep_y.iter())
        .filter(|(x, y)| **x && **y)
        .count();
    Motion {
        rotation_deg: theta,
        tx: cos * mx + sin * my,
        ty: -sin * mx + cos * my,
        failure: None,
        confidence: n_inliers as f64 / pairs.len() as f64,
        n_objects,
        n_estimates: pairs.len(),
        n_inliers,
        pose: None,
    }
}
