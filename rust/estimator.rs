//! The estimator a caller holds: a configuration, the buffers of every stage, and, in a stream,
//! the last pair's frames; and the two conveniences built on it, one pair ([`estimate_motion`])
//! and a recorded sequence in parallel ([`estimate_sequence`]).

use ndarray::ArrayView2;
use rayon::prelude::*;

use crate::config::Config;
use crate::error::{Error, Result};
use crate::levels::Depth;
use crate::motion::{
    analyse_into, check_size, estimate_from, levels_only_into, refine_motion, rethreshold, union,
    Buffers, Failure, Frame, Motion,
};
use crate::odometry::{self, Intrinsics, Odometry, Outcome, Pose, Starts};
use crate::refinement::Image;
use crate::resolution::{self, reduce_into, Reduced};

/// A motion's parameters: (θ°, tx, ty).
type Rigid = (f64, f64, f64);

/// The paper's estimator (section 2) with the state of a stream.
///
/// Once its buffers have grown to the frames' needs, an estimate without refinement allocates
/// nothing. With `reuse` on, it also keeps the last pair's frames: in a stream each pair's
/// previous frame is the last pair's current frame, and when both are uint8 disparity frames
/// without masks their levels do not depend on the pair, so that frame's levels (and, if its own
/// thresholds are the ones it was banded with, its segmentation) are taken from the last call
/// instead of being made again; a frame halved to the working resolution, of any dtype and
/// without a mask, is not halved again. The result is the same to the bit: they are the same
/// function of the same frame. [`Estimator::reused`] tells whether the last estimate took levels
/// again.
///
/// What it keeps: about 20 bytes a pixel of the largest frame it has seen (40 with refinement),
/// and with `reuse` a copy of the last pair's two uint8 frames, or of a halved pair's current
/// frame; [`Estimator::reset`] frees it all.
#[derive(Clone, Debug)]
pub struct Estimator {
    config: Config,
    reuse: bool,
    prev: Frame,
    curr: Frame,
    buffers: Buffers,
    seen: Seen,
    reused: bool,
    /// The last estimate's motion, if it was estimated, and the frames' shape: the prior of the
    /// next (of frames of that shape).
    last: Option<(Rigid, (usize, usize))>,
    /// The working frames of a pair that is halved, and their buffers.
    reduced: [(Reduced, resolution::Scratch); 2],
    /// With `reuse`, the last pair's current frame as it came, while `reduced[1]` holds its
    /// halving: a stream's next previous frame is not halved again.
    halved: Halved,
    /// The depth camera's intrinsics: with them, the motion is the 6-DoF odometry's.
    intrinsics: Option<Intrinsics>,
    odometry: Odometry,
    /// The last estimate's pose, if it had one, and the frames' shape: the odometry's prior.
    last_pose: Option<(Pose, (usize, usize))>,
}

/// See [`Estimator`]'s `halved`.
#[derive(Clone, Debug, Default)]
struct Halved {
    valid: bool,
    source: Reduced,
}

/// The values of the last estimate's frames, kept while they may be taken again: when `prev` and
/// `curr` hold the analysis of the last estimate's frames and those were uint8 disparity frames
/// without masks.
#[derive(Clone, Debug, Default)]
struct Seen {
    valid: bool,
    prev: Reduced,
    curr: Reduced,
}

/// `depth`, if it is a uint8 disparity frame (under `config`) without a mask: the frames whose
/// levels an estimator may take again.
fn reusable<'a>(
    depth: &Depth<'a>,
    mask: Option<ArrayView2<bool>>,
    config: &Config,
) -> Option<Depth<'a>> {
    match depth {
        Depth::U8(_) if mask.is_none() && !depth.uses_range(config.levels.depth_kind) => {
            Some(*depth)
        }
        _ => None,
    }
}

impl Estimator {
    /// An estimator of this configuration, reusing a stream's frames when `reuse` is true.
    ///
    /// # Errors
    /// `Error::InvalidArgument` naming the first bad field of `config`.
    pub fn new(config: Config, reuse: bool) -> Result<Estimator> {
        config.validate()?;
        Ok(Estimator {
            config,
            reuse,
            prev: Frame::default(),
            curr: Frame::default(),
            buffers: Buffers::default(),
            seen: Seen::default(),
            reused: false,
            last: None,
            reduced: Default::default(),
            halved: Halved::default(),
            intrinsics: None,
            odometry: Odometry::new(reuse),
            last_pose: None,
        })
    }

    /// The depth camera's intrinsics, if the estimator has them.
    pub fn intrinsics(&self) -> Option<Intrinsics> {
        self.intrinsics
    }

    /// Takes the depth camera's intrinsics (or none): with them, each estimate is the camera's
    /// 6-DoF motion ([`crate::odometry`]), started from the last pose and the in-plane estimate,
    /// and its in-plane motion that pose's projection. A change forgets the last pose.
    ///
    /// # Errors
    /// `Error::InvalidArgument` naming a bad intrinsic; the estimator is then unchanged.
    pub fn set_intrinsics(&mut self, intrinsics: Option<Intrinsics>) -> Result<()> {
        if let Some(camera) = &intrinsics {
            camera.validate()?;
        }
        if intrinsics != self.intrinsics {
            self.intrinsics = intrinsics;
            self.last_pose = None;
        }
        Ok(())
    }

    /// The configuration.
    pub fn config(&self) -> &Config {
        &self.config
    }

    /// Whether it keeps the last pair's frames to take their analysis again.
    pub fn reuse(&self) -> bool {
        self.reuse
    }

    /// Whether the last estimate took its previous frame's analysis from the call before.
    pub fn reused(&self) -> bool {
        self.reused
    }

    /// Takes another configuration, keeping the buffers (and forgetting the frames, which the
    /// old one analysed).
    ///
    /// # Errors
    /// As [`Estimator::new`]; the estimator is then unchanged.
    pub fn set_config(&mut self, config: Config) -> Result<()> {
        if config != self.config {
            config.validate()?;
            self.config = config;
            self.seen.valid = false;
            self.halved.valid = false;
            self.last = None;
            self.last_pose = None;
        }
        Ok(())
    }

    /// Forgets the frames and frees every buffer.
    pub fn reset(&mut self) {
        *self = Estimator {
            config: self.config.clone(),
            reuse: self.reuse,
            prev: Frame::default(),
            curr: Frame::default(),
            buffers: Buffers::default(),
            seen: Seen::default(),
            reused: false,
            last: None,
            reduced: Default::default(),
            halved: Halved::default(),
            intrinsics: self.intrinsics,
            odometry: Odometry::new(self.reuse),
            last_pose: None,
        };
    }

    /// How the scene moved from `prev` to `curr`.
    ///
    /// Both frames take levels over their joint nearness range; both are banded with the previous
    /// frame's thresholds (stage 6), so that bands correspond; complete objects are matched; each
    /// matched (object, point set) with an ellipse fit in both frames gives one rotation and one
    /// translation estimate; outliers are rejected and the rest averaged. The rotation is
    /// estimated first, and each translation is taken by eq. (15) with that rotation undone.
    ///
    /// # Errors
    /// `Error::ShapeMismatch` for frames (or masks) of different shapes, `Error::TooSmall` for
    /// frames smaller than the decomposition needs, `Error::TooLarge` for frames of more than
    /// [`crate::motion::MAX_PIXELS`]. A pair that cannot be estimated is not an error: it gives a
    /// [`Motion`] with a [`crate::motion::Failure`].
    ///
    /// `images`, the camera images of the two frames' instants on the frames' pixel grid, add
    /// their intensity to the refinement (with `refine_image`; otherwise they are not read).
    pub fn estimate(
        &mut self,
        prev: &Depth,
        curr: &Depth,
        prev_mask: Option<ArrayView2<bool>>,
        curr_mask: Option<ArrayView2<bool>>,
        images: Option<[&Image; 2]>,
    ) -> Result<Motion> {
        self.reused = false;
        if prev.dim() != curr.dim() {
            return Err(Error::ShapeMismatch {
                what: "prev_depth and curr_depth",
                expected: prev.dim(),
                got: curr.dim(),
            });
        }
        for (image, what) in images.iter().flatten().zip(["prev_image", "curr_image"]) {
            if image.dim() != prev.dim() {
                return Err(Error::ShapeMismatch {
                    what,
                    expected: prev.dim(),
                    got: image.dim(),
                });
            }
        }
        if self.intrinsics.is_some() && prev.is_disparity(self.config.levels.depth_kind) {
            return Err(Error::InvalidArgument {
                name: "intrinsics",
                expected:
                    "range depth frames (uint16 or float; uint8 only with depth_kind 'range')"
                        .to_string(),
                got: "disparity frames".to_string(),
            });
        }
        let refinement = &self.config.refinement;
        let (enabled, image) = (refinement.enabled, refinement.image);
        check_size(prev.dim(), &self.config)?;
        if let Some(camera) = self.intrinsics {
            let frames = odometry::Frames {
                prev: prev.view(),
                curr: curr.view(),
                prev_mask: prev_mask.as_ref().map(|m| m.view()),
                curr_mask: curr_mask.as_ref().map(|m| m.view()),
                images: images.filter(|_| image).map(|[p, c]| [p.view(), c.view()]),
            };
            // The in-plane estimate is only a start of the odometry, which aligns the images
            // itself: it is made from the depth alone.
            return self.estimate_pose(frames, &camera, |estimator| {
                estimator.estimate_in_plane(prev, curr, prev_mask, curr_mask, None)
            });
        }
        let images = images.filter(|_| enabled && image).map(|[p, c]| Images {
            prev: (p.view(), prev_mask),
            curr: (c.view(), curr_mask),
        });
        self.estimate_in_plane(prev, curr, prev_mask, curr_mask, images)
    }

    /// The in-plane estimate of a pair (at the working size, then in the frames' pixels), and the
    /// next one's prior.
    fn estimate_in_plane(
        &mut self,
        prev: &Depth,
        curr: &Depth,
        prev_mask: Option<ArrayView2<bool>>,
        curr_mask: Option<ArrayView2<bool>>,
        images: Option<Images>,
    ) -> Result<Motion> {
        let dim = prev.dim();
        let k = self
            .config
            .resolution
            .halvings(dim, 1 << self.config.features.levels);
        let prior = self
            .last
            .filter(|&(_, shape)| shape == dim)
            .map(|(m, _)| resolution::to_reduced(m, k, dim));
        let mut motion = if k == 0 {
            self.estimate_at(prev, curr, prev_mask, curr_mask, images, (prior, k))?
        } else {
            let again = self.reuse
                && self.halved.valid
                && prev_mask.is_none()
                && self.halved.source.holds(prev);
            self.halved.valid = false;
            let mut reduced = std::mem::take(&mut self.reduced);
            if again {
                reduced.swap(0, 1);
            }
            let [(a, sa), (b, sb)] = &mut reduced;
            // The buffers go back whatever the outcome.
            let motion = (if again {
                Ok(())
            } else {
                reduce_into(prev, prev_mask, k, a, sa)
            })
            .and_then(|()| reduce_into(curr, curr_mask, k, b, sb))
            .and_then(|()| {
                self.estimate_at(&a.depth(), &b.depth(), None, None, images, (prior, k))
            });
            self.reduced = reduced;
            if motion.is_ok() && self.reuse && curr_mask.is_none() {
                self.halved.source.keep(curr);
                self.halved.valid = true;
            }
            motion?
        };
        (motion.rotation_deg, motion.tx, motion.ty) =
            resolution::to_frame((motion.rotation_deg, motion.tx, motion.ty), k, dim);
        self.last = motion
            .ok()
            .then_some(((motion.rotation_deg, motion.tx, motion.ty), dim));
        Ok(motion)
    }

    /// The 6-DoF odometry of `frames`, started from the last pose (in a stream, with
    /// `refine_prior`), and, with `pose_lift`, from the in-plane estimate (`in_plane`) too where
    /// there is no such pose, or where the alignment from it failed or went beyond its reach
    /// ([`Outcome::Aligned`]'s `far`): the pose's projection as the motion (the next in-plane
    /// estimate's prior), or a failure, with the in-plane estimate's counts if it was made.
    fn estimate_pose(
        &mut self,
        frames: odometry::Frames,
        camera: &Intrinsics,
        mut in_plane: impl FnMut(&mut Estimator) -> Result<Motion>,
    ) -> Result<Motion> {
        let dim = frames.prev.dim();
        let prior = (self.reuse && self.config.refinement.prior)
            .then_some(self.last_pose)
            .flatten()
            .filter(|&(_, shape)| shape == dim)
            .map(|(pose, _)| pose);
        let (params, never_worse) = (self.config.pose, self.config.refinement.never_worse);
        let lifted = |m: &Motion| m.ok().then_some((m.rotation_deg, m.tx, m.ty));
        let mut made = None;
        if params.lift && prior.is_none() {
            made = Some(in_plane(self)?);
        }
        let starts = Starts {
            prior,
            in_plane: made.as_ref().and_then(lifted),
        };
        let mut outcome = self
            .odometry
            .estimate(frames, camera, starts, &params, never_worse)?;
        let again = !matches!(outcome, Outcome::Aligned { far: false, .. });
        if params.lift && made.is_none() && again {
            let motion = in_plane(self)?;
            if let Some(start) = lifted(&motion) {
                let starts = Starts {
                    prior,
                    in_plane: Some(start),
                };
                let retry = self
                    .odometry
                    .estimate(frames, camera, starts, &params, never_worse)?;
                // A far alignment is kept over a failed one.
                if matches!(retry, Outcome::Aligned { .. })
                    || !matches!(outcome, Outcome::Aligned { .. })
                {
                    outcome = retry;
                }
            }
            made = Some(motion);
        }
        let counts = made.map_or((0, 0, 0), |m| (m.n_objects, m.n_estimates, m.n_inliers));
        self.last_pose = None;
        self.last = None;
        Ok(match outcome {
            Outcome::Aligned {
                pose,
                in_plane: (rotation_deg, tx, ty),
                uncertainty,
                ..
            } => {
                self.last_pose = Some((pose, dim));
                self.last = Some(((rotation_deg, tx, ty), dim));
                Motion {
                    rotation_deg,
                    tx,
                    ty,
                    failure: None,
                    confidence: 1.0 / (1.0 + uncertainty),
                    n_objects: counts.0,
                    n_estimates: counts.1,
                    n_inliers: counts.2,
                    pose: Some(pose.matrix()),
                }
            }
            Outcome::NotImproved => Motion::failed(Failure::NotImproved, counts.0, counts.1),
            Outcome::TooFewPoints => Motion::failed(Failure::TooFewPoints, counts.0, counts.1),
        })
    }

    /// [`Estimator::estimate`] on the working frames (the frames halved `halvings` times), from
    /// the `prior` in their pixels; `images` are the frames' own, at full size.
    fn estimate_at(
        &mut self,
        prev: &Depth,
        curr: &Depth,
        prev_mask: Option<ArrayView2<bool>>,
        curr_mask: Option<ArrayView2<bool>>,
        images: Option<Images>,
        (prior, halvings): (Option<(f64, f64, f64)>, u32),
    ) -> Result<Motion> {
        let config = &self.config;
        let (a, b, buffers, seen) = (
            &mut self.prev,
            &mut self.curr,
            &mut self.buffers,
            &mut self.seen,
        );
        // What the last estimate left is taken again only if this one ends well.
        let last = std::mem::take(&mut seen.valid);
        let frames = if self.reuse {
            reusable(prev, prev_mask, config).zip(reusable(curr, curr_mask, config))
        } else {
            None
        };
        // Whether `a` holds the analysis of `prev` already.
        let ready = match frames {
            Some((p, _)) if last && seen.prev.holds(&p) => true,
            Some((p, _)) if last && seen.curr.holds(&p) => {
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
        let kind = config.levels.depth_kind;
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
        // The paper's estimate fails on a previous frame with no object wholly in view, and the
        // alignment reads only the current frame's levels, or with a range pair only its inverse
        // range over the valid pixels (which the ground's removal changes). A kept frame is
        // analysed all the same: the next pair takes it again.
        if frames.is_some() || a.segmentation.any_complete() {
            analyse_into(b, curr, config, range, Some(&a.thresholds), buffers);
        } else if config.levels.ground_removal || !curr.has_inverse_range(kind, range) {
            levels_only_into(b, curr, config, range, buffers);
        } else {
            b.unanalysed();
        }
        if let Some((p, c)) = frames {
            if !ready {
                seen.prev.keep(&p);
            }
            seen.curr.keep(&c);
            seen.valid = true;
        }
        self.reused = ready;
        let mut motion = estimate_from(a, b, config, buffers);
        if config.refinement.enabled {
            // The prior is a stream's: an estimator that keeps no frames keeps no motion either.
            let prior = (self.reuse && config.refinement.prior)
                .then_some(prior)
                .flatten();
            let images = images.map(|i| (i, halvings));
            build_pyramid(prev, curr, (a, b), range, images, config, buffers);
            let scale = f64::from(1u32 << halvings);
            refine_motion(&mut motion, config, &mut buffers.pyramid, prior, scale);
        }
        Ok(motion)
    }
}

/// A pair's camera images and the frames' masks.
#[derive(Clone, Copy)]
struct Images<'a> {
    prev: (Image<'a>, Option<ArrayView2<'a, bool>>),
    curr: (Image<'a>, Option<ArrayView2<'a, bool>>),
}

/// The refinement's pyramids of two analysed frames: of a range pair's inverse (see
/// [`Depth::inverse_range_into`]), else of their levels; and of their images' intensity (at full
/// size, halved as often as the frames were).
fn build_pyramid(
    prev: &Depth,
    curr: &Depth,
    (a, b): (&Frame, &Frame),
    range: Option<(f64, f64)>,
    images: Option<(Images, u32)>,
    config: &Config,
    buffers: &mut Buffers,
) {
    let kind = config.levels.depth_kind;
    let [p, c] = &mut buffers.inverse;
    let pyramid = &mut buffers.pyramid;
    if prev.inverse_range_into(&a.levels.valid, kind, range, p)
        && curr.inverse_range_into(&b.levels.valid, kind, range, c)
    {
        pyramid.fill_values(p, c, a.levels.valid.dim());
    } else {
        let (la, lb) = (&a.levels, &b.levels);
        pyramid.fill((&la.levels, &la.valid), (&lb.levels, &lb.valid));
    }
    if let Some((i, halvings)) = images {
        pyramid.fill_intensity((&i.prev.0, i.prev.1), (&i.curr.0, i.curr.1), halvings);
    }
    pyramid.build_coarser(config.refinement.pyramid);
}

/// The largest frames (pixels) whose buffers [`estimate_motion`] keeps for the thread's next
/// call: 2^19, a little over 640 × 480 × 1.7, so at most about 10 MB a thread (20 MB with
/// refinement). Larger frames get fresh buffers, freed after the call.
pub const KEEP_PIXELS: usize = 1 << 19;

thread_local! {
    /// The buffers of this thread's [`estimate_motion`] calls, without frames. Made fresh for
    /// every call they cost more than the estimate's arithmetic at 640 × 480: the allocator hands
    /// the large ones back to the system when they are freed, and the next call faults them in
    /// again.
    static BUFFERS: std::cell::RefCell<Option<Estimator>> = const { std::cell::RefCell::new(None) };
}

/// How the scene moved from `prev` to `curr`: one pair, with no stream kept.
///
/// The thread keeps the estimate's buffers (not its frames) for its next call, for frames of up
/// to [`KEEP_PIXELS`] pixels. A stream is faster through an [`Estimator`] of its own, which also
/// takes each frame's analysis from the pair before.
///
/// # Errors
/// As [`Estimator::estimate`], and `Error::InvalidArgument` for a bad configuration.
pub fn estimate_motion(
    prev: &Depth,
    curr: &Depth,
    prev_mask: Option<ArrayView2<bool>>,
    curr_mask: Option<ArrayView2<bool>>,
    images: Option<[&Image; 2]>,
    config: &Config,
) -> Result<Motion> {
    estimate_motion_in(prev, curr, prev_mask, curr_mask, images, config, None)
}

/// [`estimate_motion`] by a camera of these intrinsics, if given: the 6-DoF estimate of an
/// [`Estimator`] with them ([`Estimator::set_intrinsics`]).
///
/// # Errors
/// As [`estimate_motion`], and `Error::InvalidArgument` for bad intrinsics.
pub fn estimate_motion_in(
    prev: &Depth,
    curr: &Depth,
    prev_mask: Option<ArrayView2<bool>>,
    curr_mask: Option<ArrayView2<bool>>,
    images: Option<[&Image; 2]>,
    config: &Config,
    intrinsics: Option<Intrinsics>,
) -> Result<Motion> {
    BUFFERS.with(|slot| {
        let mut slot = slot.borrow_mut();
        let estimator = match slot.as_mut() {
            Some(estimator) => {
                estimator.set_config(config.clone())?;
                estimator
            }
            None => slot.insert(Estimator::new(config.clone(), false)?),
        };
        estimator.set_intrinsics(intrinsics)?;
        let motion = estimator.estimate(prev, curr, prev_mask, curr_mask, images);
        if prev.dim().0.saturating_mul(prev.dim().1) > KEEP_PIXELS {
            *slot = None;
        }
        motion
    })
}

/// The N − 1 inter-frame motions of a sequence, in parallel over the pairs when there are at
/// least `config.parallel_threshold` of them and the pool has more than one thread; the result is
/// the same either way. Each share of consecutive pairs has an [`Estimator`] of its own, freed at
/// the end; no pair starts from the motion of the one before (`refine_prior` is not used).
///
/// # Errors
/// As [`Estimator::estimate`], for the first pair that has one.
pub fn estimate_sequence(frames: &[Depth], config: &Config) -> Result<Vec<Motion>> {
    // Shares start afresh, so no pair starts from the one before: the result is the same for any
    // number of threads.
    let mut config = config.clone();
    config.refinement.prior = false;
    let config = &config;
    let estimator = Estimator::new(config.clone(), true)?;
    let pairs = frames.len().saturating_sub(1);
    let one =
        |e: &mut Estimator, k: usize| e.estimate(&frames[k], &frames[k + 1], None, None, None);
    let pool = if pairs >= config.parallel_threshold {
        crate::parallel::several()
    } else {
        None
    };
    match pool {
        Some(pool) => {
            // About two shares a thread: long runs of consecutive pairs reuse their frames, and
            // a share that ends early still leaves work to take.
            let share = pairs.div_ceil(2 * pool.current_num_threads()).max(1);
            pool.install(|| {
                (0..pairs)
                    .into_par_iter()
                    .with_min_len(share)
                    .map_init(|| estimator.clone(), one)
                    .collect()
            })
        }
        None => {
            let mut estimator = estimator;
            (0..pairs).map(|k| one(&mut estimator, k)).collect()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::allocations::count;
    use crate::motion::Failure;
    use ndarray::Array2;

    /// The default configuration without the prior, so that an estimate is a function of its
    /// pair alone.
    fn unprimed() -> Config {
        let mut c = Config::default();
        c.refinement.prior = false;
        c
    }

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

    /// A camera image of a textured scene, the camera moved as in [`scene`].
    fn texture((h, w): (usize, usize), (theta, tx, ty): (f64, f64, f64)) -> Array2<u8> {
        let (s, c) = theta.to_radians().sin_cos();
        let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
        Array2::from_shape_fn((h, w), |(y, x)| {
            let (dx, dy) = (x as f64 - cx - tx, y as f64 - cy - ty);
            let (u, v) = (c * dx - s * dy + cx, s * dx + c * dy + cy);
            let value = 128.0
                + 60.0 * (0.21 * u).sin() * (0.17 * v).cos()
                + 30.0 * (0.07 * (u + 2.0 * v)).sin();
            value.round() as u8
        })
    }

    #[test]
    fn images_carry_the_alignment_where_depth_has_nothing_and_blank_ones_change_nothing() {
        let (dim, truth) = ((144, 176), (2.5, 4.3, -3.1));
        let config = unprimed();
        let run = |a: &Depth, b: &Depth, images: Option<[&Image; 2]>, config: &Config| {
            Estimator::new(config.clone(), false)
                .unwrap()
                .estimate(a, b, None, None, images)
                .unwrap()
        };
        let (ta, tb) = (texture(dim, (0.0, 0.0, 0.0)), texture(dim, truth));
        let textured = [&Image::Gray(ta.view()), &Image::Gray(tb.view())];
        // A flat wall: nothing in the depth to align; the texture carries it.
        let wall = Array2::from_elem(dim, 1500u16);
        let wall = Depth::U16(wall.view());
        assert_eq!(
            run(&wall, &wall, None, &config).failure,
            Some(crate::motion::Failure::NoReferenceObjects)
        );
        let m = run(&wall, &wall, Some(textured), &config);
        assert!(m.ok(), "{m:?}");
        assert!((m.rotation_deg - truth.0).abs() < 0.05, "{m:?}");
        assert!((m.tx - truth.1).hypot(m.ty - truth.2) < 0.1, "{m:?}");
        // With `refine_image` off the images are not read.
        let mut off = config.clone();
        off.refinement.image = false;
        assert_eq!(
            run(&wall, &wall, Some(textured), &off),
            run(&wall, &wall, None, &off)
        );
        // A blank image adds no edge, no cost and no start: the depth's motion, to the bit.
        let (a, b) = (frame(dim, (0.0, 0.0, 0.0)), frame(dim, truth));
        let (a, b) = (Depth::U8(a.view()), Depth::U8(b.view()));
        let blank = Array2::from_elem(dim, 90u8);
        let blank = Image::Gray(blank.view());
        let depth = run(&a, &b, None, &config);
        assert!(depth.ok());
        assert_eq!(run(&a, &b, Some([&blank, &blank]), &config), depth);
    }

    #[test]
    fn images_of_another_shape_are_refused_naming_them() {
        let a = frame((96, 120), (0.0, 0.0, 0.0));
        let a = Depth::U8(a.view());
        let small = Array2::from_elem((96, 119), 7u8);
        let good = Array2::from_elem((96, 120), 7u8);
        let (small, good) = (Image::Gray(small.view()), Image::Gray(good.view()));
        let mut e = Estimator::new(unprimed(), false).unwrap();
        let err = e
            .estimate(&a, &a, None, None, Some([&good, &small]))
            .unwrap_err();
        assert!(err.to_string().contains("curr_image"), "{err}");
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
        let mut refined = unprimed();
        refined.refinement.enabled = true;
        let mut quartered = unprimed();
        quartered.resolution.max_pixels = 20_000;
        for (dim, config, with_images) in [
            ((144, 176), unprimed(), false),
            ((240, 320), unprimed(), false),
            ((480, 640), unprimed(), false), // halved to the working resolution
            ((240, 320), quartered, true),   // halved, with the images
            ((144, 176), refined, false),
        ] {
            let frames: Vec<Array2<u8>> = (0..61).map(|k| frame(dim, gait(k))).collect();
            let textures: Vec<Array2<u8>> = (0..61).map(|k| texture(dim, gait(k))).collect();
            let mut kept = Estimator::new(config.clone(), true).unwrap();
            let (mut ok, mut allocations) = (0, Vec::new());
            for (k, pair) in frames.windows(2).enumerate() {
                let (p, c) = (Depth::U8(pair[0].view()), Depth::U8(pair[1].view()));
                let images = [
                    Image::Gray(textures[k].view()),
                    Image::Gray(textures[k + 1].view()),
                ];
                let images = with_images.then_some([&images[0], &images[1]]);
                let fresh = Estimator::new(config.clone(), true).unwrap();
                let fresh = { fresh }
                    .estimate(&p, &c, None, None, images)
                    .expect("an estimate");
                // An estimator of one's own, and the buffers estimate_motion keeps for this thread.
                let (motion, n) = count(|| kept.estimate(&p, &c, None, None, images));
                let (same, m) = count(|| estimate_motion(&p, &c, None, None, images, &config));
                assert_eq!(motion.unwrap(), fresh);
                assert_eq!(same.unwrap(), fresh);
                ok += usize::from(fresh.ok());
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
    fn a_kept_estimator_gives_what_a_fresh_one_gives_whatever_the_order_of_pairs() {
        // Pairs in stream order, a previous frame kept (after failures), frames seen before,
        // another size, range frames, masks, bad masks and a change of configuration: the kept
        // estimator takes levels again only where they are the same.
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
            unprimed(),
            {
                let mut c = unprimed();
                c.sweep.sweep.fuzziness = crate::sweep::Fuzziness::Type1;
                c.levels.denoise = false;
                c
            },
            {
                let mut c = unprimed();
                c.resolution.max_pixels = 8000; // halved once
                c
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
            // Halved frames: a stream's previous frame is the last current one's halving.
            (range16(0), range16(1), None, 2),
            (range16(1), range16(2), None, 2),
            (range16(2), range16(3), Some(mask.view()), 2),
            (range16(3), range16(4), None, 2), // its last halving was masked
            (range16(6), range16(3), None, 2), // not the last current frame
            (range16(3), range16(5), Some(bad_mask.view()), 2),
            (range16(3), range16(5), None, 2),
            (range16(5), range16(6), None, 1), // another configuration
            (range16(6), range16(7), None, 2),
            (u8s(7), u8s(0), None, 2), // another dtype
            (u8s(0), u8s(1), None, 2),
        ];
        let mut kept = Estimator::new(unprimed(), true).unwrap();
        let mut ok = 0;
        // Both frames as the estimate left them (the curve by its bits: it holds NaN).
        let state = |w: &Estimator| {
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
            let mut fresh = Estimator::new(config.clone(), true).unwrap();
            let expected = fresh.estimate(p, c, None, *m, None);
            kept.set_config(config.clone()).unwrap();
            let again = kept.estimate(p, c, None, *m, None);
            assert_eq!(again, expected, "pair {k}");
            if expected.is_ok() {
                assert!(state(&kept) == state(&fresh), "pair {k}: the frames differ");
            }
            ok += usize::from(expected.is_ok_and(|m| m.ok()));
        }
        assert!(ok >= 22, "{ok} pairs estimated");
    }

    #[test]
    fn a_fresh_estimator_allocates_so_the_count_can_fail() {
        let (a, b) = (frame((144, 176), gait(0)), frame((144, 176), gait(1)));
        let (motion, n) = count(|| {
            Estimator::new(unprimed(), true).unwrap().estimate(
                &Depth::U8(a.view()),
                &Depth::U8(b.view()),
                None,
                None,
                None,
            )
        });
        assert!(motion.unwrap().ok());
        assert!(n > 20, "{n} allocations");
    }

    #[test]
    fn a_stream_reuses_its_frames_only_when_asked() {
        let frames: Vec<Array2<u8>> = (0..4).map(|k| frame((96, 120), gait(k))).collect();
        for reuse in [true, false] {
            let mut estimator = Estimator::new(unprimed(), reuse).unwrap();
            let mut reused = Vec::new();
            for pair in frames.windows(2) {
                let (p, c) = (Depth::U8(pair[0].view()), Depth::U8(pair[1].view()));
                estimator.estimate(&p, &c, None, None, None).unwrap();
                reused.push(estimator.reused());
            }
            assert_eq!(reused, [false, reuse, reuse], "reuse = {reuse}");
        }
    }

    #[test]
    fn a_current_frame_is_analysed_as_far_as_the_estimate_reads_it() {
        // The middle of a scene twice as large: each object is cut by the frame's edge.
        let cut = frame((192, 240), gait(0))
            .slice(ndarray::s![48..144, 60..180])
            .to_owned();
        let (a, b) = (frame((96, 120), gait(0)), frame((96, 120), gait(1)));
        let mut paper = Config::default();
        paper.refinement.enabled = false;
        for (reuse, prev, segmented) in
            [(false, &cut, false), (false, &a, true), (true, &cut, true)]
        {
            let mut estimator = Estimator::new(paper.clone(), reuse).unwrap();
            let (p, c) = (Depth::U8(prev.view()), Depth::U8(b.view()));
            let motion = estimator.estimate(&p, &c, None, None, None).unwrap();
            let failure = (*prev == cut).then_some(Failure::NoReferenceObjects);
            assert_eq!(motion.failure, failure, "reuse = {reuse}");
            assert_eq!(
                !estimator.curr.segmentation.objects.is_empty(),
                segmented,
                "reuse = {reuse}, previous frame with objects = {}",
                *prev == a
            );
        }
        // A range pair: the current frame's levels are made only when the ground's removal may
        // change which pixels are valid, which the alignment reads.
        let range = |f: &Array2<u8>| f.mapv(|l| if l == 0 { 0 } else { 4000 - 10 * u16::from(l) });
        let (cut, b) = (range(&cut), range(&b));
        for ground_removal in [false, true] {
            let mut config = paper.clone();
            config.levels.ground_removal = ground_removal;
            let mut estimator = Estimator::new(config, true).unwrap();
            let (p, c) = (Depth::U16(cut.view()), Depth::U16(b.view()));
            let motion = estimator.estimate(&p, &c, None, None, None).unwrap();
            assert_eq!(motion.failure, Some(Failure::NoReferenceObjects));
            let levels = &estimator.curr.levels;
            assert_eq!(levels.levels.dim(), levels.valid.dim());
            assert_eq!(
                levels.levels.iter().any(|&l| l != 0),
                ground_removal,
                "ground removal = {ground_removal}"
            );
        }
    }

    #[test]
    fn estimate_motion_keeps_buffers_but_no_frames_and_nothing_for_large_frames() {
        let (a, b) = (frame((96, 120), gait(0)), frame((96, 120), gait(1)));
        let config = Config::default();
        estimate_motion(
            &Depth::U8(a.view()),
            &Depth::U8(b.view()),
            None,
            None,
            None,
            &config,
        )
        .unwrap();
        BUFFERS.with(|slot| {
            let slot = slot.borrow();
            let kept = slot.as_ref().expect("the thread's buffers");
            assert!(
                !kept.reuse
                    && kept.seen.prev.depth().dim() == (0, 0)
                    && kept.seen.curr.depth().dim() == (0, 0)
            );
        });
        let side = (KEEP_PIXELS as f64).sqrt() as usize + 1;
        let big = Array2::from_elem((side, side), 9u8);
        let big = Depth::U8(big.view());
        estimate_motion(&big, &big, None, None, None, &config).unwrap();
        BUFFERS.with(|slot| assert!(slot.borrow().is_none()));
    }

    #[test]
    fn a_sequence_equals_its_pairs_estimated_one_by_one() {
        let frames: Vec<Array2<u8>> = (0..9).map(|k| frame((96, 120), gait(k))).collect();
        let depths: Vec<Depth> = frames.iter().map(|f| Depth::U8(f.view())).collect();
        let config = Config::default();
        let sequence = estimate_sequence(&depths, &config).unwrap();
        let pairs: Vec<Motion> = depths
            .windows(2)
            .map(|p| estimate_motion(&p[0], &p[1], None, None, None, &config).unwrap())
            .collect();
        assert_eq!(sequence, pairs);
        assert!(sequence.iter().all(Motion::ok));
    }

    fn refining(finest: usize, prior: bool, never_worse: bool) -> Config {
        let mut c = Config::default();
        c.refinement = crate::refinement::Params {
            enabled: true,
            finest,
            prior,
            never_worse,
            ..c.refinement
        };
        c
    }

    #[test]
    fn a_motion_worse_than_the_identity_fails_the_check_and_a_bad_seed_gives_way() {
        use crate::motion::{analyse, no_worse, refine_motion};
        let (a, b) = (frame((96, 120), gait(0)), frame((96, 120), gait(1)));
        let (a, b) = (Depth::U8(a.view()), Depth::U8(b.view()));
        let truth = gait(1);
        for never_worse in [false, true] {
            let config = refining(0, false, never_worse);
            let pa = analyse(&a, None, &config, None, None).unwrap();
            let pb = analyse(&b, None, &config, None, Some(&pa.thresholds)).unwrap();
            let mut pyramid = crate::refinement::Pyramid::default();
            pyramid.build(
                (&pa.levels.levels, &pa.levels.valid),
                (&pb.levels.levels, &pb.levels.valid),
                3,
            );
            assert_eq!(no_worse(&pyramid, 0, (40.0, 0.0, 0.0)), Some(false));
            assert_eq!(no_worse(&pyramid, 0, truth), Some(true));
            assert_eq!(no_worse(&pyramid, 0, (0.0, 0.0, 0.0)), Some(true));
            assert_eq!(no_worse(&pyramid, 0, (0.0, 1e4, 0.0)), None);
            // A seed 40° off aligns the coarsest level worse than the identity: the refinement
            // starts from the identity instead, and aligns the frames at least as well as the
            // scene's motion does (the scene's hard edges, drawn per pixel, are not its exact warp).
            let mut motion = Motion {
                rotation_deg: 40.0,
                ..estimator_motion(&a, &b, &config)
            };
            refine_motion(&mut motion, &config, &mut pyramid, None, 1.0);
            assert!(motion.ok(), "{motion:?}");
            let refined = (motion.rotation_deg, motion.tx, motion.ty);
            assert!(motion.rotation_deg.abs() < 2.0, "{motion:?}");
            assert!(pyramid.cost_at(0, refined) <= pyramid.cost_at(0, truth));
        }
    }

    fn estimator_motion(a: &Depth, b: &Depth, config: &Config) -> Motion {
        Estimator::new(config.clone(), false)
            .unwrap()
            .estimate(a, b, None, None, None)
            .unwrap()
    }

    #[test]
    fn a_repeated_frame_is_motion_zero_and_estimated() {
        let a = frame((96, 120), gait(3));
        let a = Depth::U8(a.view());
        for finest in [0, 1, 7] {
            let m = estimator_motion(&a, &a, &refining(finest, true, true));
            assert!(m.ok(), "{m:?}");
            assert!(m.rotation_deg.abs() < 1e-6 && m.tx.abs() < 1e-6 && m.ty.abs() < 1e-6);
        }
    }

    #[test]
    fn the_prior_is_the_last_motion_of_a_stream_and_only_of_a_stream() {
        let frames: Vec<Array2<u8>> = (0..3).map(|k| frame((96, 120), gait(4 * k))).collect();
        let depths: Vec<Depth> = frames.iter().map(|f| Depth::U8(f.view())).collect();
        let config = refining(1, true, true);
        for reuse in [true, false] {
            let mut e = Estimator::new(config.clone(), reuse).unwrap();
            let m = e
                .estimate(&depths[0], &depths[1], None, None, None)
                .unwrap();
            assert!(m.ok());
            assert_eq!(e.last.map(|l| l.0), Some((m.rotation_deg, m.tx, m.ty)));
            e.set_config(refining(1, true, false)).unwrap();
            assert_eq!(e.last, None, "a new configuration forgets the prior");
        }
        // A stream's estimate equals one from a fresh estimator wherever the paper's estimate
        // exists (the prior is only the start of the pairs it fails on).
        let mut stream = Estimator::new(config.clone(), true).unwrap();
        for pair in depths.windows(2) {
            let m = stream
                .estimate(&pair[0], &pair[1], None, None, None)
                .unwrap();
            assert_eq!(m, estimator_motion(&pair[0], &pair[1], &config));
        }
    }
}
