//! The whole estimate: how the scene moved between two depth frames (CONVENTIONS, "Motion"), and
//! the inter-frame motions of a sequence, in parallel over the pairs.

use ndarray::ArrayView2;
use rayon::prelude::*;

use crate::config::Config;
use crate::correspondence::{self, match_objects_into};
use crate::ellipse::{fit_ellipse, Ellipse};
use crate::error::{Error, Result};
use crate::estimates::{centre_rotations, rotations, translations};
use crate::features::{self, object_point_sets_into};
use crate::levels::{self, levels_into, Depth, Levels};
use crate::refinement::Pyramid;
use crate::rejection::{self, mean_of, reject_into};
use crate::segmentation::{self, segment_into, Segmentation};
use crate::sweep::{self, histogram, local_maxima_into, Sweep};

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
#[derive(Clone, Debug, Default)]
pub struct Frame {
    pub levels: Levels,
    pub curve: Vec<f64>,
    pub thresholds: Vec<usize>,
    pub segmentation: Segmentation,
}

impl Frame {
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
            config,
            scratch,
            sets,
        );
    }
}

/// The reusable buffers of every stage of an estimate.
#[derive(Clone, Debug, Default)]
struct Buffers {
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
    pyramid: Pyramid,
}

/// The buffers of an estimate, kept from one call to the next: once they have grown to the
/// frames' needs, an estimate without refinement allocates nothing. [`estimate_motion`] keeps one
/// for each thread; a caller may keep its own.
///
/// In a stream, each call's previous frame is the last call's current frame. When both are uint8
/// disparity frames without masks, their levels do not depend on the pair, so the workspace keeps
/// the last call's frames and takes such a frame's levels (and, if its own thresholds are the ones
/// it was banded with, its segmentation) from the last call instead of making them again. The
/// result is the same, to the bit: they are the same function of the same frame.
#[derive(Clone, Debug, Default)]
pub struct Workspace {
    prev: Frame,
    curr: Frame,
    buffers: Buffers,
    seen: Seen,
}

/// The frames of a workspace's last estimate, when they may be taken again.
#[derive(Clone, Debug, Default)]
struct Seen {
    /// The configuration that analysed them, if `prev` and `curr` hold the last estimate's frames
    /// and those were uint8 disparity without masks.
    config: Option<Config>,
    prev: Vec<u8>,
    curr: Vec<u8>,
}

/// A uint8 disparity frame's values in row-major order, if `depth` is one (under `config`) and
/// has no mask: the frames whose levels a workspace may take again.
fn reusable<'a>(
    depth: &'a Depth,
    mask: Option<ArrayView2<bool>>,
    config: &Config,
) -> Option<ArrayView2<'a, u8>> {
    match depth {
        Depth::U8(a) if mask.is_none() && !depth.uses_range(config.depth_kind) => Some(*a),
        _ => None,
    }
}

/// Whether `seen` holds the values of `frame`.
fn holds(seen: &[u8], frame: ArrayView2<u8>) -> bool {
    match frame.as_slice() {
        Some(values) => values == seen,
        None => seen.len() == frame.len() && frame.iter().eq(seen),
    }
}

/// Keeps the values of `frame` in `seen`.
fn keep(seen: &mut Vec<u8>, frame: ArrayView2<u8>) {
    seen.clear();
    match frame.as_slice() {
        Some(values) => seen.extend_from_slice(values),
        None => seen.extend(frame.iter()),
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
fn analyse_into(
    frame: &mut Frame,
    depth: &Depth,
    config: &Config,
    range: Option<(f64, f64)>,
    thresholds: Option<&[usize]>,
    buffers: &mut Buffers,
) {
    levels_into(depth, config, range, &mut frame.levels, &mut buffers.levels);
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

/// Stage 2 on a frame's levels: its sweep curve and the thresholds at its maxima.
fn own_thresholds(frame: &mut Frame, config: &Config, buffers: &mut Buffers) {
    let hist = histogram(&frame.levels.levels, &frame.levels.valid);
    sweep_of(config).curve_into(&hist, &mut frame.curve, &mut buffers.sweep);
    local_maxima_into(
        &frame.curve,
        config.min_prominence,
        config.min_separation,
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
        config.min_area,
        &mut frame.segmentation,
        &mut buffers.segmentation,
    );
}

/// A frame banded with another's thresholds, made its own: its curve and thresholds, and its
/// segmentation again only if the thresholds differ.
fn rethreshold(frame: &mut Frame, config: &Config, buffers: &mut Buffers) {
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
    let range = depth.nearness_range(&frame.levels.valid, config.depth_kind);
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
    WORKSPACE.with(|workspace| {
        let mut workspace = workspace.borrow_mut();
        let motion = workspace.estimate(prev, curr, prev_mask, curr_mask, config);
        if prev.dim().0.saturating_mul(prev.dim().1) > KEEP_PIXELS {
            *workspace = Workspace::default();
        }
        motion
    })
}

/// The largest frames (pixels) whose buffers [`estimate_motion`] keeps for the thread's next call:
/// 2^21, a little over 1920 × 1080, about 40 MB of buffers. Larger frames get fresh buffers,
/// freed after the call.
pub const KEEP_PIXELS: usize = 1 << 21;

thread_local! {
    /// The buffers of this thread's [`estimate_motion`] calls. Made fresh for every call, they
    /// cost more than the estimate's arithmetic at 640 × 480: the allocator hands the large ones
    /// back to the system when they are freed, and the next call faults them in again.
    static WORKSPACE: std::cell::RefCell<Workspace> = std::cell::RefCell::new(Workspace::default());
}

impl Workspace {
    /// [`estimate_motion`] with this workspace's buffers.
    ///
    /// # Errors
    /// As [`estimate_motion`].
    pub fn estimate(
        &mut self,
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
        let Workspace {
            prev: a,
            curr: b,
            buffers,
            seen,
        } = self;
        // What the last estimate left is taken again only if this one ends well.
        let last = seen.config.take().is_some_and(|c| c == *config);
        let frames = reusable(prev, prev_mask, config).zip(reusable(curr, curr_mask, config));
        // Whether `a` holds the analysis of `prev` already.
        let ready = match frames {
            Some((p, _)) if last && holds(&seen.prev, p) => true,
            Some((p, _)) if last && holds(&seen.curr, p) => {
                // `b` holds this frame's levels, banded with the last previous frame's thresholds.
                std::mem::swap(a, b);
                std::mem::swap(&mut seen.prev, &mut seen.curr);
                rethreshold(a, config, buffers);
                true
            }
            _ => false,
        };
        if !ready {
            prev.valid_into(prev_mask, &mut a.levels.valid)?;
        }
        curr.valid_into(curr_mask, &mut b.levels.valid)?;
        let kind = config.depth_kind;
        // A uint8 disparity pair never reads the range.
        let range = (prev.uses_range(kind) || curr.uses_range(kind)).then(|| {
            union(
                prev.nearness_range(&a.levels.valid, kind),
                curr.nearness_range(&b.levels.valid, kind),
            )
        });
        let range = range.flatten();
        if !ready {
            analyse_into(a, prev, config, range, None, buffers);
        }
        analyse_into(b, curr, config, range, Some(&a.thresholds), buffers);
        if let Some((p, c)) = frames {
            if !ready {
                keep(&mut seen.prev, p);
            }
            keep(&mut seen.curr, c);
            seen.config = Some(config.clone());
        }
        let mut motion = estimate_from(a, b, config, buffers);
        if config.refine {
            refine_motion(a, b, &mut motion, config, &mut buffers.pyramid);
        }
        Ok(motion)
    }
}

/// The least agreement (see [`crate::refinement::agreement`]) and edge support at which
/// a refinement started from the identity, where the paper's estimate failed, is an estimate.
pub const MIN_AGREEMENT: f64 = 0.8;
const MIN_SUPPORT: usize = 256;

/// Refinement (beyond the paper), started from the paper's estimate, or from the identity where
/// that failed; in the latter case the result counts only if the aligned frames agree.
fn refine_motion(
    a: &Frame,
    b: &Frame,
    motion: &mut Motion,
    config: &Config,
    pyramid: &mut Pyramid,
) {
    let init = (motion.rotation_deg, motion.tx, motion.ty);
    let (prev, curr) = (
        (&a.levels.levels, &a.levels.valid),
        (&b.levels.levels, &b.levels.valid),
    );
    // Both frames' pyramids, built once for the refinement and the agreement.
    pyramid.build(prev, curr, config.refine_pyramid);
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
fn estimate_from(a: &Frame, b: &Frame, config: &Config, buffers: &mut Buffers) -> Motion {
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
    if !a.segmentation.objects.iter().any(|o| o.complete) {
        return Motion::failed("no object wholly in view in the previous frame", 0, 0);
    }
    let diagonal = (w as f64).hypot(h as f64);
    match_objects_into(
        &a.segmentation.objects,
        &b.segmentation.objects,
        config,
        diagonal,
        matches,
        matching,
    );
    if matches.is_empty() {
        return Motion::failed(
            "no object of the previous frame matched one in the current frame",
            0,
            0,
        );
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
        return Motion::failed(
            "no matched object gave an ellipse fit in both frames",
            n_objects,
            0,
        );
    }
    let sweep = sweep_of(config);
    rot.clear();
    rot.extend(rotations(pairs, config.max_axis_ratio));
    if config.centre_rotations {
        rot.extend(centre_rotations(pairs, config.min_baseline * diagonal));
    }
    if rot.is_empty() {
        return Motion::failed(
            "every fit is too round to give an orientation",
            n_objects,
            pairs.len(),
        );
    }
    let bins = config.rejection_bins;
    reject_into(rot, config.rejection, &sweep, bins, keep, rejection);
    let theta = mean_of(rot, keep);
    let c0 = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    t_x.clear();
    t_y.clear();
    for [x, y] in translations(pairs, theta, c0) {
        t_x.push(x);
        t_y.push(y);
    }
    reject_into(t_x, config.rejection, &sweep, bins, keep_x, rejection);
    reject_into(t_y, config.rejection, &sweep, bins, keep_y, rejection);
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
        ok: true,
        reason: "",
        confidence: n_inliers as f64 / pairs.len() as f64,
        n_objects,
        n_estimates: pairs.len(),
        n_inliers,
    }
}

/// The N − 1 inter-frame motions of a sequence, in parallel over the pairs when there are at
/// least `config.parallel_threshold` of them and the pool has more than one thread; the result is
/// the same either way.
///
/// # Errors
/// As [`estimate_motion`], for the first pair that has one.
pub fn estimate_sequence(frames: &[Depth], config: &Config) -> Result<Vec<Motion>> {
    let pairs = frames.len().saturating_sub(1);
    let one = |k: usize| estimate_motion(&frames[k], &frames[k + 1], None, None, config);
    let pool = if pairs >= config.parallel_threshold {
        crate::parallel::several()
    } else {
        None
    };
    match pool {
        Some(pool) => pool.install(|| (0..pairs).into_par_iter().map(one).collect()),
        None => (0..pairs).map(one).collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocations::count;
    use ndarray::Array2;

    /// A disparity frame of three elliptical objects at three depths in front of a far wall, the
    /// camera turned by `theta` degrees and moved by (tx, ty) pixels (the Motion convention,
    /// about the image centre); a band of invalid pixels along the top.
    fn frame(dim: (usize, usize), motion: (f64, f64, f64)) -> Array2<u8> {
        scene(dim, motion, 0)
    }

    /// [`frame`] with the middle object `nearer` levels nearer.
    fn scene((h, w): (usize, usize), (theta, tx, ty): (f64, f64, f64), nearer: i16) -> Array2<u8> {
        let (s, c) = theta.to_radians().sin_cos();
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        // (centre x, centre y, semi-axes, angle, level), as fractions of the frame
        let objects = [
            (0.3, 0.4, 0.14, 0.08, 20.0, 200u8),
            (0.7, 0.35, 0.1, 0.18, -35.0, (150 + nearer) as u8),
            (0.5, 0.72, 0.2, 0.09, 70.0, 110),
        ];
        Array2::from_shape_fn((h, w), |(y, x)| {
            if y < 3 {
                return 0;
            }
            // The scene point that this pixel sees: the motion undone.
            let (dx, dy) = (x as f64 - cx - tx, y as f64 - cy - ty);
            let (u, v) = (c * dx - s * dy + cx, s * dx + c * dy + cy);
            let mut level = 40;
            for &(ox, oy, a, b, angle, l) in &objects {
                let (sa, ca) = f64::to_radians(angle).sin_cos();
                let (px, py) = (u - ox * w as f64, v - oy * h as f64);
                let (p, q) = (ca * px + sa * py, -sa * px + ca * py);
                if (p / (a * w as f64)).powi(2) + (q / (b * h as f64)).powi(2) <= 1.0 {
                    level = level.max(l);
                }
            }
            level
        })
    }

    /// A walking gait: sway and roll at the step rate, bob at twice that.
    fn gait(k: usize) -> (f64, f64, f64) {
        let phase = k as f64 / 30.0 * std::f64::consts::TAU;
        (
            3.0 * phase.sin(),
            4.0 * phase.sin(),
            2.5 * (2.0 * phase).sin(),
        )
    }

    #[test]
    fn estimates_of_a_stream_allocate_nothing_in_steady_state_and_equal_fresh_ones() {
        let refined = Config {
            refine: true,
            ..Config::default()
        };
        for (dim, config) in [
            ((144, 176), Config::default()),
            ((240, 320), Config::default()),
            ((144, 176), refined),
        ] {
            let frames: Vec<Array2<u8>> = (0..61).map(|k| frame(dim, gait(k))).collect();
            let mut kept = Workspace::default();
            let (mut ok, mut allocations) = (0, Vec::new());
            for (k, pair) in frames.windows(2).enumerate() {
                let (p, c) = (Depth::U8(pair[0].view()), Depth::U8(pair[1].view()));
                let fresh = Workspace::default().estimate(&p, &c, None, None, &config);
                let fresh = fresh.expect("an estimate");
                // A workspace of one's own, and the one estimate_motion keeps for this thread.
                let (motion, n) = count(|| kept.estimate(&p, &c, None, None, &config));
                let (same, m) = count(|| estimate_motion(&p, &c, None, None, &config));
                assert_eq!(motion.unwrap(), fresh);
                assert_eq!(same.unwrap(), fresh);
                ok += usize::from(fresh.ok);
                if k >= 30 {
                    allocations.push((n, m)); // the second gait cycle: the buffers have grown
                }
            }
            assert!(ok >= 55, "{dim:?}: only {ok} of 60 pairs estimated");
            assert!(
                allocations.iter().all(|&n| n == (0, 0)),
                "{dim:?}: allocations per pair in steady state {allocations:?}"
            );
        }
    }

    #[test]
    fn a_kept_workspace_gives_what_a_fresh_one_gives_whatever_the_order_of_pairs() {
        // Pairs in stream order, a previous frame kept (after failures), frames seen before,
        // another size, range frames, masks, bad masks and a change of configuration: the kept
        // workspace takes levels again only where they are the same.
        let dim = (144, 176);
        // The middle object comes nearer and goes back, so that the thresholds change.
        let frames: Vec<Array2<u8>> = (0..8)
            .map(|k| scene(dim, gait(3 * k), [0, 0, 25, 25, 0, 40, -20, 0][k]))
            .collect();
        let small: Vec<Array2<u8>> = (0..3).map(|k| frame((96, 120), gait(k))).collect();
        let range: Vec<Array2<u16>> = frames
            .iter()
            .map(|f| f.mapv(|v| if v == 0 { 0 } else { 60_000 / u16::from(v) }))
            .collect();
        let mut mask = Array2::from_elem(dim, true);
        mask.slice_mut(ndarray::s![40..60, 50..90]).fill(false);
        let bad_mask = Array2::from_elem((10, 10), true);
        let configs = [
            Config::default(),
            Config {
                kind: crate::config::FuzzyKind::Type1,
                denoise: false,
                ..Config::default()
            },
        ];
        let u8s = |k: usize| Depth::U8(frames[k].view());
        let small8 = |k: usize| Depth::U8(small[k].view());
        let range16 = |k: usize| Depth::U16(range[k].view());
        let schedule: Vec<(Depth, Depth, Option<ArrayView2<bool>>, usize)> = vec![
            (u8s(0), u8s(1), None, 0),
            (u8s(1), u8s(2), None, 0),
            (u8s(2), u8s(3), None, 0),
            (u8s(2), u8s(4), None, 0), // the previous frame kept
            (u8s(2), u8s(4), None, 0), // the same pair again
            (u8s(4), u8s(5), None, 0), // its own thresholds cut it otherwise than 2's
            (u8s(5), u8s(6), None, 1), // another configuration
            (u8s(5), u8s(7), None, 0), // and back, with the same previous frame
            (u8s(7), u8s(6), None, 0),
            (u8s(6), u8s(7), None, 0),
            (u8s(7), u8s(0), Some(bad_mask.view()), 0), // an error
            (u8s(7), u8s(0), None, 0),
            (u8s(0), u8s(1), Some(mask.view()), 0), // a mask on the current frame
            (u8s(1), u8s(2), None, 0),
            (small8(0), small8(1), None, 0),
            (small8(1), small8(2), None, 0),
            (range16(2), range16(3), None, 0),
            (range16(3), range16(4), None, 0),
            (u8s(3), u8s(4), None, 0),
            (u8s(4), u8s(3), None, 0), // back: the current frame was the last previous one
            (u8s(3), u8s(4), None, 0),
        ];
        let mut kept = Workspace::default();
        let mut ok = 0;
        // Both frames as the estimate left them (the curve by its bits: it holds NaN).
        let state = |w: &Workspace| {
            [&w.prev, &w.curr].map(|f| {
                let curve: Vec<u64> = f.curve.iter().map(|c| c.to_bits()).collect();
                (
                    f.levels.clone(),
                    curve,
                    f.thresholds.clone(),
                    f.segmentation.clone(),
                )
            })
        };
        for (k, (p, c, m, cfg)) in schedule.iter().enumerate() {
            let config = &configs[*cfg];
            let mut fresh = Workspace::default();
            let expected = fresh.estimate(p, c, None, *m, config);
            let again = kept.estimate(p, c, None, *m, config);
            assert_eq!(again, expected, "pair {k}");
            if expected.is_ok() {
                assert!(state(&kept) == state(&fresh), "pair {k}: the frames differ");
            }
            ok += usize::from(expected.is_ok_and(|m| m.ok));
        }
        assert!(ok >= 15, "{ok} pairs estimated");
    }

    #[test]
    fn a_fresh_workspace_allocates_so_the_count_can_fail() {
        let (a, b) = (frame((144, 176), gait(0)), frame((144, 176), gait(1)));
        let (motion, n) = count(|| {
            Workspace::default().estimate(
                &Depth::U8(a.view()),
                &Depth::U8(b.view()),
                None,
                None,
                &Config::default(),
            )
        });
        assert!(motion.unwrap().ok);
        assert!(n > 20, "{n} allocations");
    }
}
