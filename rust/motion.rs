//! The whole estimate: how the scene moved between two depth frames (CONVENTIONS, "Motion"), and
//! the inter-frame motions of a sequence, in parallel over the pairs.

use ndarray::ArrayView2;
use rayon::prelude::*;

use crate::config::Config;
use crate::correspondence::match_objects;
use crate::ellipse::{fit_ellipse, Ellipse};
use crate::error::{Error, Result};
use crate::estimates::{centre_rotations, rotations, translations};
use crate::features::object_point_sets;
use crate::levels::{prepare, Depth, Levels};
use crate::refinement::Pyramid;
use crate::rejection::{mean_of, reject};
use crate::segmentation::{segment, Segmentation};
use crate::sweep::{histogram, local_maxima, Sweep};

/// A rotation about the image centre, then a translation; see CONVENTIONS.
#[derive(Clone, Debug, PartialEq)]
pub struct Motion {
    /// Degrees, positive = counter-clockwise on screen (as `cv2.getRotationMatrix2D`).
    pub rotation_deg: f64,
    /// Pixels along x.
    pub tx: f64,
    /// Pixels along y.
    pub ty: f64,
    /// Whether the frame pair could be estimated; if not, the motion is the identity.
    pub ok: bool,
    /// Why not, when `ok` is false; empty otherwise.
    pub reason: &'static str,
    /// Fraction of the translation estimates that are inliers in both x and y.
    pub confidence: f64,
    /// Matched objects.
    pub n_objects: usize,
    /// (object, point set) pairs with an ellipse fit in both frames.
    pub n_estimates: usize,
    /// Of those, the inliers in both x and y.
    pub n_inliers: usize,
}

impl Motion {
    /// A failed estimate: the identity, flagged.
    pub fn failed(reason: &'static str, n_objects: usize, n_estimates: usize) -> Motion {
        Motion {
            rotation_deg: 0.0,
            tx: 0.0,
            ty: 0.0,
            ok: false,
            reason,
            confidence: 0.0,
            n_objects,
            n_estimates,
            n_inliers: 0,
        }
    }
}

/// One frame taken through stages 1–3, with the thresholds that cut it and, when they are its
/// own, the curve they came from (empty otherwise).
#[derive(Clone, Debug)]
pub struct Frame {
    pub levels: Levels,
    pub curve: Vec<f64>,
    pub thresholds: Vec<usize>,
    pub segmentation: Segmentation,
}

impl Frame {
    /// Stage 4 on one of this frame's objects.
    fn point_sets(&self, object: usize, config: &Config) -> Vec<Vec<[f64; 2]>> {
        object_point_sets(
            &self.levels.levels,
            &self.segmentation.labels,
            &self.segmentation.objects[object],
            config,
        )
    }
}

/// The sweep parameters of a configuration.
pub fn sweep_of(config: &Config) -> Sweep {
    Sweep {
        kind: config.kind,
        alpha: config.alpha,
        shape_left: config.shape_left,
        shape_right: config.shape_right,
    }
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

fn check_size(dim: (usize, usize), config: &Config) -> Result<()> {
    check_pixels(dim)?;
    let min = 1usize << config.level;
    if dim.0 < min || dim.1 < min {
        return Err(Error::TooSmall {
            level: config.level,
            min,
            rows: dim.0,
            cols: dim.1,
        });
    }
    Ok(())
}

/// The union of two nearness ranges: a pair of frames shares one, so that their levels correspond.
fn union(a: Option<(f64, f64)>, b: Option<(f64, f64)>) -> Option<(f64, f64)> {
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
    let levels = prepare(depth, mask, config, range)?;
    // A frame banded by another's thresholds needs no curve of its own.
    let (curve, thresholds) = match thresholds {
        Some(t) => (Vec::new(), t.to_vec()),
        None => {
            let curve = sweep_of(config).curve(&histogram(&levels.levels, &levels.valid));
            let t = local_maxima(&curve, config.min_prominence, config.min_separation);
            (curve, t)
        }
    };
    let segmentation = segment(&levels.levels, &levels.valid, &thresholds, config.min_area);
    Ok(Frame {
        levels,
        curve,
        thresholds,
        segmentation,
    })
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
    let valid = depth.valid(mask)?;
    analyse(
        depth,
        mask,
        config,
        depth.nearness_range(&valid, config.depth_kind),
        None,
    )
}

/// How the scene moved from `prev` to `curr`: the paper's estimator (section 2).
///
/// Both frames take levels over their joint nearness range; both are banded with the previous
/// frame's thresholds (stage 6), so that bands correspond; complete objects are matched; each
/// matched (object, point set) with an ellipse fit in both frames gives one rotation and one
/// translation estimate; outliers are rejected and the rest averaged. The rotation is estimated
/// first, and each translation is taken by eq. (15) with that rotation undone.
///
/// # Errors
/// `Error::ShapeMismatch` for frames (or masks) of different shapes, `Error::TooSmall` for frames
/// smaller than the decomposition needs, `Error::InvalidArgument` for a bad configuration. A pair
/// that cannot be estimated is not an error: it gives a [`Motion`] with `ok == false`.
pub fn estimate_motion(
    prev: &Depth,
    curr: &Depth,
    prev_mask: Option<ArrayView2<bool>>,
    curr_mask: Option<ArrayView2<bool>>,
    config: &Config,
) -> Result<Motion> {
    config.validate()?;
    if prev.dim() != curr.dim() {
        return Err(Error::ShapeMismatch {
            what: "prev_depth and curr_depth",
            expected: prev.dim(),
            got: curr.dim(),
        });
    }
    check_size(prev.dim(), config)?;
    let kind = config.depth_kind;
    let range = if prev.uses_range(kind) || curr.uses_range(kind) {
        let (pv, cv) = (prev.valid(prev_mask)?, curr.valid(curr_mask)?);
        union(
            prev.nearness_range(&pv, kind),
            curr.nearness_range(&cv, kind),
        )
    } else {
        None // (a bad mask is refused by `analyse`)
    };
    let a = analyse(prev, prev_mask, config, range, None)?;
    let b = analyse(curr, curr_mask, config, range, Some(&a.thresholds))?;
    let mut motion = estimate_from(&a, &b, config);
    if config.refine {
        refine_motion(&a, &b, &mut motion, config);
    }
    Ok(motion)
}

/// The least agreement (see [`crate::refinement::agreement`]) and edge support at which
/// a refinement started from the identity, where the paper's estimate failed, is an estimate.
pub const MIN_AGREEMENT: f64 = 0.8;
const MIN_SUPPORT: usize = 256;

/// Refinement (beyond the paper), started from the paper's estimate, or from the identity where
/// that failed; in the latter case the result counts only if the aligned frames agree.
fn refine_motion(a: &Frame, b: &Frame, motion: &mut Motion, config: &Config) {
    let init = (motion.rotation_deg, motion.tx, motion.ty);
    let (prev, curr) = (
        (&a.levels.levels, &a.levels.valid),
        (&b.levels.levels, &b.levels.valid),
    );
    // Both frames' pyramids, built once for the refinement and the agreement.
    let pyramid = Pyramid::new(prev, curr, config.refine_pyramid);
    let Some(r) = pyramid.refine(init, config.refine_iterations) else {
        return;
    };
    let refined = (r.rotation_deg, r.tx, r.ty);
    if !motion.ok {
        // The edge count is known already; the agreement pass over the frame is run only if needed.
        if r.support < MIN_SUPPORT {
            return;
        }
        let (agree, _) = pyramid.agreement(refined);
        if agree < MIN_AGREEMENT {
            return;
        }
        (motion.ok, motion.reason, motion.confidence) = (true, "", agree);
    }
    (motion.rotation_deg, motion.tx, motion.ty) = refined;
}

/// Stages 4–7 on two analysed frames.
fn estimate_from(a: &Frame, b: &Frame, config: &Config) -> Motion {
    let (h, w) = a.levels.levels.dim();
    if !a.segmentation.objects.iter().any(|o| o.complete) {
        return Motion::failed("no object wholly in view in the previous frame", 0, 0);
    }
    let diagonal = (w as f64).hypot(h as f64);
    let matches = match_objects(
        &a.segmentation.objects,
        &b.segmentation.objects,
        config,
        diagonal,
    );
    if matches.is_empty() {
        return Motion::failed(
            "no object of the previous frame matched one in the current frame",
            0,
            0,
        );
    }
    let mut pairs: Vec<(Ellipse, Ellipse)> = Vec::new();
    for &(i, j) in &matches {
        let (sp, sc) = (a.point_sets(i, config), b.point_sets(j, config));
        for (p, q) in sp.iter().zip(&sc) {
            if let (Some(e), Some(f)) = (fit_ellipse(p), fit_ellipse(q)) {
                pairs.push((e, f));
            }
        }
    }
    let n_objects = matches.len();
    if pairs.is_empty() {
        return Motion::failed(
            "no matched object gave an ellipse fit in both frames",
            n_objects,
            0,
        );
    }
    let sweep = sweep_of(config);
    let mut rot = rotations(&pairs, config.max_axis_ratio);
    if config.centre_rotations {
        rot.extend(centre_rotations(&pairs, config.min_baseline * diagonal));
    }
    if rot.is_empty() {
        return Motion::failed(
            "every fit is too round to give an orientation",
            n_objects,
            pairs.len(),
        );
    }
    let theta = mean_of(
        &rot,
        &reject(&rot, config.rejection, &sweep, config.rejection_bins),
    );
    let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let t = translations(&pairs, theta, c0);
    let (t_x, t_y): (Vec<f64>, Vec<f64>) = t.iter().map(|v| (v[0], v[1])).unzip();
    let keep_x = reject(&t_x, config.rejection, &sweep, config.rejection_bins);
    let keep_y = reject(&t_y, config.rejection, &sweep, config.rejection_bins);
    let (mx, my) = (mean_of(&t_x, &keep_x), mean_of(&t_y, &keep_y));
    // Eq. (15)'s T is R(θ)⁻¹ (tx, ty) in the Motion convention: converted here, once.
    let (sin, cos) = theta.to_radians().sin_cos();
    let n_inliers = keep_x
        .iter()
        .zip(&keep_y)
        .filter(|(x, y)| **x && **y)
        .count();
    Motion {
        rotation_deg: theta,
        tx: cos * mx + sin * my,
        ty: -sin * mx + cos * my,
        ok: true,
        reason: "",
        confidence: n_inliers as f64 / pairs.len() as f64,
        n_objects,
        n_estimates: pairs.len(),
        n_inliers,
    }
}

/// The N − 1 inter-frame motions of a sequence, in parallel over the pairs when there are at
/// least `config.parallel_threshold` of them; the result is the same either way.
///
/// # Errors
/// As [`estimate_motion`], for the first pair that has one.
pub fn estimate_sequence(frames: &[Depth], config: &Config) -> Result<Vec<Motion>> {
    let pairs = frames.len().saturating_sub(1);
    let one = |k: usize| estimate_motion(&frames[k], &frames[k + 1], None, None, config);
    if pairs >= config.parallel_threshold {
        crate::parallel::run(|| (0..pairs).into_par_iter().map(one).collect())
    } else {
        (0..pairs).map(one).collect()
    }
}
