//! Odometry, beyond the paper: the camera's 6-DoF motion between two range frames (and their
//! camera images, when given), for a camera of known intrinsics.
//!
//! A dense, coarse-to-fine Gauss–Newton alignment in the manner of DVO (Kerl, Sturm & Cremers,
//! "Robust Odometry Estimation for RGB-D Cameras", ICRA 2013): every valid pixel of the previous
//! frame is back-projected with its range, moved by the pose, projected into the current frame,
//! and compared there. The geometric term compares inverse range (what a structured-light or
//! stereo sensor measures with an even error), the photometric term intensity; each residual is
//! divided by its channel's robust scale (the median absolute residual, as DVO estimates its
//! scale) and Huber-weighted, so the two channels add on one footing and the pixels that came
//! into or left the view, or moved, pull little. The increment is composed on the left,
//! `P' ← exp(ω) P' + v`, and the Jacobians are taken at the warped points, as DVO's are.
//!
//! The pose is `P' = R P + t`: a point in the previous camera's coordinates (x right, y down, z
//! forward, the frame's range units) to the current camera's, the ground truth's relative pose
//! `curr⁻¹ · prev`. Its in-plane motion is its projection on the ground truth's grid
//! ([`projection`]).
//!
//! The module's rooms: `pyramid` holds the frames' levels, `kernels` the loop over the points,
//! `projection` the in-plane fit; this file holds the API and the Gauss–Newton iterations.

mod kernels;
pub mod projection;
mod pyramid;
#[cfg(test)]
mod tests;

use nalgebra::{Matrix3, Matrix6, Rotation3, Vector3, Vector6};
use ndarray::ArrayView2;

use crate::error::{check, Error, Result};
use crate::levels::Depth;
use crate::refinement::Image;
use crate::resolution::Reduced;
use kernels::{Fields, Points};
use pyramid::{Field, Plane};

/// A pinhole camera's intrinsics, in pixels, in the conventions' coordinates (integer values at
/// pixel centres).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Intrinsics {
    pub fx: f64,
    pub fy: f64,
    pub cx: f64,
    pub cy: f64,
}

impl Intrinsics {
    /// # Errors
    /// `Error::InvalidArgument` naming a focal length that is not finite and > 0, or a principal
    /// point that is not finite.
    pub fn validate(&self) -> Result<()> {
        for (name, f) in [("intrinsics.fx", self.fx), ("intrinsics.fy", self.fy)] {
            check(f.is_finite() && f > 0.0, name, "finite and > 0", f)?;
        }
        for (name, c) in [("intrinsics.cx", self.cx), ("intrinsics.cy", self.cy)] {
            check(c.is_finite(), name, "finite", c)?;
        }
        Ok(())
    }

    /// The intrinsics of the frame halved `halvings` times by 2 × 2 blocks: a pixel `x` of the
    /// halved frame is the block centred at `2x + 0.5` of the frame.
    fn halved(&self, halvings: u32) -> Intrinsics {
        let s = f64::from(1u32 << halvings);
        Intrinsics {
            fx: self.fx / s,
            fy: self.fy / s,
            cx: (self.cx + 0.5) / s - 0.5,
            cy: (self.cy + 0.5) / s - 0.5,
        }
    }
}

/// A rigid motion of the camera: `P' = R P + t` maps a point in the previous camera's
/// coordinates to the current camera's (the frames' range units).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pose {
    pub rotation: Matrix3<f64>,
    pub translation: Vector3<f64>,
}

impl Pose {
    pub fn identity() -> Pose {
        Pose {
            rotation: Matrix3::identity(),
            translation: Vector3::zeros(),
        }
    }

    /// The point `p` moved.
    pub fn apply(&self, p: &[f64; 3]) -> [f64; 3] {
        let q = self.rotation * Vector3::from(*p) + self.translation;
        [q[0], q[1], q[2]]
    }

    /// The 4 × 4 matrix `[[R, t], [0, 1]]`, by rows.
    pub fn matrix(&self) -> [[f64; 4]; 4] {
        let (r, t) = (&self.rotation, &self.translation);
        std::array::from_fn(|i| {
            if i < 3 {
                [r[(i, 0)], r[(i, 1)], r[(i, 2)], t[i]]
            } else {
                [0.0, 0.0, 0.0, 1.0]
            }
        })
    }

    /// This pose followed by the increment `ξ = (v, ω)`: `P' ↦ exp(ω) P' + v`.
    fn then(&self, xi: &Vector6<f64>) -> Pose {
        let turn = Rotation3::new(Vector3::new(xi[3], xi[4], xi[5]));
        let step = Vector3::new(xi[0], xi[1], xi[2]);
        Pose {
            rotation: turn * self.rotation,
            translation: turn * self.translation + step,
        }
    }

    fn is_finite(&self) -> bool {
        self.rotation
            .iter()
            .chain(self.translation.iter())
            .all(|v| v.is_finite())
    }
}

/// The odometry's parameters (`EstimatorConfig`'s `pose_max_pixels`, `pose_depth`,
/// `pose_lift`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    /// The finest level aligned is the frame halved until it has at most this many pixels (0:
    /// the frame itself).
    pub max_pixels: usize,
    /// Whether the geometric (inverse range) term takes part; off, only the photometric one.
    pub depth: bool,
    /// Whether the in-plane estimate, lifted to a pose, is one of the starts.
    pub lift: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            max_pixels: 80_000,
            depth: true,
            lift: true,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            self.max_pixels == 0 || self.max_pixels >= 256,
            "pose_max_pixels",
            "0 or >= 256",
            self.max_pixels,
        )
    }
}

/// Levels aligned: the finest and up to three coarser, each halving the frame while both sides
/// stay at least [`MIN_SIDE`] pixels. Each coarser level doubles the reach of the Gauss–Newton
/// iterations (a pixel of the coarsest is eight of the finest).
const LEVELS: usize = 4;

/// The most points of a level finer than the coarsest ([`Odometry::points_of`]):
/// a few thousand, as OpenCV's RGB-D odometry keeps a share of each level's pixels and direct
/// methods (DSO, LSD-SLAM) keep the pixels with a gradient, so that a fine level costs a pass
/// over its pixels, not an iteration's work on each of them.
const STEEPEST: usize = 4096;

/// A range discontinuity at the finest level: neighbouring pixels whose inverse ranges differ by
/// more than this fraction (a surface 5 % nearer or farther, 7 cm at 1.4 m, the depth difference
/// OpenCV's RGB-D odometry allows a correspondence). No geometric residual is sampled across one
/// ([`pyramid::Field::fill`]); a surface slanted up to 80° from the view changes by well under
/// this between pixels of a 320 × 240 level. The coarser levels keep their edges: their block
/// means smooth a step over their larger pixels, and their reach rests on it.
const DISCONTINUITY: f64 = 0.05;

/// The smallest side of a level aligned.
const MIN_SIDE: usize = 16;

/// Gauss–Newton iterations per level at most.
const ITERATIONS: usize = 15;

/// Huber's constant in units of the robust scale: 95 % efficiency on Gaussian residuals.
const HUBER: f64 = 1.345;

/// The robust scale of Gaussian residuals is 1.4826 times their median absolute value.
const MAD: f64 = 1.4826;

/// The fewest points with a residual for an iteration: well above the six unknowns.
const MIN_POINTS: usize = 64;

/// The smallest robust scale of the photometric residuals, levels: the quantisation of 8-bit
/// intensity, `1/√12`. Identical images would otherwise have a scale of 0.
const MIN_INTENSITY_SCALE: f64 = 0.29;

/// The smallest robust scale of the geometric residuals, as a fraction of the points' median
/// inverse range: far below any sensor's noise (a Kinect's is about 0.3 % at 1 m).
const MIN_DEPTH_SCALE: f64 = 1e-5;

/// A step is small enough to stop at below 3 × 10⁻⁴ rad (0.017°) and 3 × 10⁻⁴ of the points'
/// median range at the finest level, about a sixth of the rotation error the best methods leave
/// at stride 1 on real recordings (0.1°), and twice that at each coarser level, whose pixels are
/// twice as large: the finer levels go on from there.
const CONVERGED: f64 = 3e-4;

/// About the most grid points the uncertainty's Jacobian projects (seven times): the Jacobian of
/// a fit over the frame, which a few hundred points spread over it determine as well as the
/// thousands of the in-plane motion's own grid.
const JACOBIAN_POINTS: usize = 512;

/// How far, in pixels of the coarsest level, an alignment can be trusted to have come from its
/// start (see [`Outcome::Aligned`]).
const REACH: f64 = 2.0;

/// The least share of the points in view with no motion that an aligned pose keeps in view: a
/// motion between consecutive frames that leaves more than half of the view is beyond what the
/// frames can show of it.
const MIN_OVERLAP: f64 = 0.5;

/// The difference of two mean losses (in units of the scales squared) that is round-off: the
/// geometric residual of a point that has not moved is `ρ − 1/(1/ρ)`, a few ulps, not 0.
const ROUND_OFF: f64 = 1e-12;

/// The two frames of a pair: their range frames, masks and, optionally, camera images on the
/// frames' pixel grid.
#[derive(Clone, Copy)]
pub struct Frames<'a> {
    pub prev: Depth<'a>,
    pub curr: Depth<'a>,
    pub prev_mask: Option<ArrayView2<'a, bool>>,
    pub curr_mask: Option<ArrayView2<'a, bool>>,
    pub images: Option<[Image<'a>; 2]>,
}

/// Where the alignment may start, besides the identity.
#[derive(Clone, Copy, Debug, Default)]
pub struct Starts {
    /// The last pair's pose, in a stream: a constant-velocity prior.
    pub prior: Option<Pose>,
    /// The pair's in-plane motion `(θ°, tx, ty)`, lifted by [`lift`].
    pub in_plane: Option<(f64, f64, f64)>,
}

/// An in-plane motion `(θ°, tx, ty)` of `dim` frames as a pose: the rotation a roll about the
/// optical axis (by −θ: the conventions' counter-clockwise on screen is clockwise about z, which
/// points into the screen), and the translation, taken about the principal point rather than the
/// image centre, a sideways step that shifts a point at the frames' median `range` by as many
/// pixels.
pub fn lift(
    (theta, tx, ty): (f64, f64, f64),
    camera: &Intrinsics,
    (h, w): (usize, usize),
    range: f64,
) -> Pose {
    let (s, c) = theta.to_radians().sin_cos();
    // R₂(θ)(p − c) + c + t = R₂(θ)(p − pp) + pp + t', t' = t + R₂(θ)(pp − c) − (pp − c).
    let (dx, dy) = (
        camera.cx - (w as f64 - 1.0) / 2.0,
        camera.cy - (h as f64 - 1.0) / 2.0,
    );
    let (ux, uy) = (tx + c * dx + s * dy - dx, ty - s * dx + c * dy - dy);
    Pose {
        rotation: *Rotation3::from_axis_angle(&Vector3::z_axis(), -theta.to_radians()).matrix(),
        translation: Vector3::new(ux * range / camera.fx, uy * range / camera.fy, 0.0),
    }
}

/// What the odometry gives.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Outcome {
    /// The pose, its in-plane projection `(θ°, tx, ty)`, the end-point error (pixels of the
    /// frame, at half its diagonal from the centre) its covariance predicts for that projection,
    /// and whether the alignment moved that projection farther from its start's than two pixels
    /// of the coarsest level: beyond what Gauss–Newton is sure to reach, so that a start nearer
    /// the motion may align the frames better.
    Aligned {
        pose: Pose,
        in_plane: (f64, f64, f64),
        uncertainty: f64,
        far: bool,
    },
    /// The pose aligned the frames worse than the identity (in either channel, with images).
    NotImproved,
    /// Too few points with a reading in both frames to align them.
    TooFewPoints,
}

/// The robust scales of the two channels (NaN for a channel not in use).
#[derive(Clone, Copy, Debug)]
struct Scales([f64; 2]);

impl Scales {
    fn inverse(&self) -> [f64; 2] {
        self.0.map(|s| 1.0 / s)
    }
}

/// Huber's weight of a residual `e` in units of its scale.
#[inline(always)]
pub(super) fn huber_weight(e: f64) -> f64 {
    if e.abs() <= HUBER {
        1.0
    } else {
        HUBER / e.abs()
    }
}

/// Huber's loss of `e`.
#[inline(always)]
pub(super) fn huber_loss(e: f64) -> f64 {
    if e.abs() <= HUBER {
        0.5 * e * e
    } else {
        HUBER * e.abs() - 0.5 * HUBER * HUBER
    }
}

/// The odometry of a stream: the two frames' pyramids and the buffers of the alignment, kept
/// from pair to pair so that once they have grown an estimate allocates nothing.
#[derive(Clone, Debug, Default)]
pub struct Odometry {
    /// Whether a pair whose previous frame is the last pair's current one takes that frame's
    /// pyramids again ([`Odometry::new`]).
    reuse: bool,
    /// With `reuse`, the last pair's current frame as it came, while `planes[1]` hold its levels.
    last: Last,
    /// Whether the last pair's previous frame's pyramids were the pair before's.
    reused: bool,
    /// Per frame (previous, current), channel (inverse range, intensity) and level (finest
    /// first): the frames' values.
    planes: [[Vec<Plane>; 2]; 2],
    /// The current frame's values with their gradients, per channel and level.
    fields: [Vec<Field>; 2],
    /// The levels built, and the halvings of the finest.
    levels: usize,
    finest: u32,
    /// Whether the intensity channel is in use.
    photometric: bool,
    points: Points,
    residuals: [Vec<f64>; 2],
    /// The squared intensity gradient of each pixel of the level whose points are made.
    gradients: Vec<f64>,
    sums: Vec<(f64, u32)>,
    inverses: Vec<f64>,
    intensity_sums: Vec<(u64, u64)>,
    grid: Vec<([f64; 2], [f64; 3])>,
}

/// See [`Odometry`]'s `last`: the frame, its image's bytes (row-major; empty without one) and
/// shape, and the levels built of them (the finest's halvings, how many, whether with the image).
#[derive(Clone, Debug, Default)]
struct Last {
    valid: bool,
    depth: Reduced,
    image: Vec<u8>,
    image_dim: ImageDim,
    levels: (u32, usize, bool),
}

/// An image's (rows, columns, channels).
type ImageDim = (usize, usize, usize);

/// An image's bytes in row-major order and its shape, if it is contiguous.
fn image_bytes<'a>(image: &Image<'a>) -> Option<(&'a [u8], ImageDim)> {
    match *image {
        Image::Gray(a) => a.to_slice().map(|b| (b, (a.dim().0, a.dim().1, 1))),
        Image::Colour(a) => a.to_slice().map(|b| (b, a.dim())),
    }
}

impl Odometry {
    /// An odometry; with `reuse`, for a stream whose pairs follow each other (each pair's previous
    /// frame the last one's current frame): that frame's pyramids are built once, not again as
    /// the next pair's previous frame. A pair that does not follow is found out (its previous
    /// frame is compared with the last current one) and built in full.
    pub fn new(reuse: bool) -> Odometry {
        Odometry {
            reuse,
            ..Odometry::default()
        }
    }

    /// The camera's motion from `frames.prev` to `frames.curr`, started from whichever of the
    /// identity and `starts` aligns the coarsest level best; with `never_worse`,
    /// refused unless it aligns the finest level no worse than the identity in every channel.
    ///
    /// # Errors
    /// `Error::InvalidArgument` for bad intrinsics or disparity frames (which have no range),
    /// `Error::ShapeMismatch` for masks or images of another shape than the frames.
    pub fn estimate(
        &mut self,
        frames: Frames,
        camera: &Intrinsics,
        starts: Starts,
        params: &Params,
        never_worse: bool,
    ) -> Result<Outcome> {
        camera.validate()?;
        let dim = frames.prev.dim();
        for (mask, what) in [
            (frames.prev_mask, "prev_mask"),
            (frames.curr_mask, "curr_mask"),
        ] {
            if let Some(m) = mask.filter(|m| m.dim() != dim) {
                return Err(Error::ShapeMismatch {
                    what,
                    expected: dim,
                    got: m.dim(),
                });
            }
        }
        if !params.depth && frames.images.is_none() {
            return Ok(Outcome::TooFewPoints); // nothing to align
        }
        self.build(&frames, params);
        if self.levels == 0 {
            return Ok(Outcome::TooFewPoints);
        }
        let depth = params.depth;
        let coarsest = self.levels - 1;
        // The start that aligns the coarsest level best, on the identity's scales.
        self.points_of(coarsest, camera);
        let finest_halvings = self.finest;
        let camera_at = |k: usize| camera.halved(finest_halvings + k as u32);
        let identity = Pose::identity();
        let scales = self.scales(coarsest, &identity, &camera_at(coarsest), depth);
        let lifted = starts.in_plane.map(|m| {
            let mut z = std::mem::take(&mut self.residuals[0]);
            z.clear();
            z.extend_from_slice(&self.points.z);
            let range = median(&mut z);
            self.residuals[0] = z;
            lift(m, camera, dim, range)
        });
        let mut best = (f64::INFINITY, identity);
        for start in [Some(identity), starts.prior, lifted].into_iter().flatten() {
            let cost = self.cost(coarsest, &start, &camera_at(coarsest), scales, depth);
            if let Some(c) = cost.total().filter(|&c| c < best.0) {
                best = (c, start);
            }
        }
        let start = best.1;
        let (mut pose, mut last) = (start, None);
        for k in (0..self.levels).rev() {
            if k != coarsest {
                self.points_of(k, camera);
            }
            (pose, last) = self.align_level(k, pose, &camera_at(k), depth);
        }
        let Some((scales, normal)) = last.filter(|_| pose.is_finite()) else {
            return Ok(Outcome::TooFewPoints);
        };
        let finest = camera_at(0);
        if never_worse {
            let (at, still) = (
                self.cost(0, &pose, &finest, scales, depth),
                self.cost(0, &identity, &finest, scales, depth),
            );
            if !at.no_worse_than(&still) {
                return Ok(Outcome::NotImproved);
            }
        }
        let h = Matrix6::from_fn(|r, c| normal.h[r][c]);
        let Some(inverse) = h.try_inverse().filter(|_| normal.n > 6) else {
            return Ok(Outcome::TooFewPoints);
        };
        let covariance = inverse * (normal.squares / (normal.n - 6) as f64);
        range_grid_into(&frames.prev, frames.prev_mask, camera, &mut self.grid);
        let Some(in_plane) = projection::in_plane(&pose, &self.grid, camera, dim) else {
            return Ok(Outcome::TooFewPoints);
        };
        let uncertainty = self.projected_error(&pose, &covariance, camera, dim);
        let reach = REACH * f64::from(1u32 << (self.finest + coarsest as u32));
        let far = projection::in_plane(&start, &self.grid, camera, dim)
            .is_none_or(|from| end_point_distance(from, in_plane, dim) > reach);
        Ok(Outcome::Aligned {
            pose,
            in_plane,
            uncertainty,
            far,
        })
    }

    /// The pyramids of both frames, from the finest level with at most `params.max_pixels`
    /// pixels; `levels` is 0 if even that has a side below [`MIN_SIDE`].
    fn build(&mut self, frames: &Frames, params: &Params) {
        let (h, w) = frames.prev.dim();
        let mut finest = 0u32;
        while params.max_pixels > 0
            && finest < 16
            && (h >> finest) * (w >> finest) > params.max_pixels
        {
            finest += 1;
        }
        let side = |k: usize| (h >> (finest + k as u32)).min(w >> (finest + k as u32));
        let levels = (0..LEVELS).take_while(|&k| side(k) >= MIN_SIDE).count();
        (self.finest, self.levels) = (finest, levels);
        self.photometric = frames.images.is_some();
        if levels == 0 {
            return;
        }
        let channels = 1 + usize::from(self.photometric);
        let shape = (finest, levels, self.photometric);
        let last = &self.last;
        let again = last.valid
            && frames.prev_mask.is_none()
            && last.levels == shape
            && last.depth.holds(&frames.prev)
            && frames.images.is_none_or(|[prev, _]| {
                image_bytes(&prev).is_some_and(|(b, d)| d == last.image_dim && b == last.image)
            });
        self.reused = again;
        if again {
            let [prev, curr] = &mut self.planes;
            std::mem::swap(prev, curr);
        }
        let sources = [
            (&frames.prev, frames.prev_mask),
            (&frames.curr, frames.curr_mask),
        ];
        for (f, (depth, mask)) in sources.into_iter().enumerate().skip(usize::from(again)) {
            for c in 0..channels {
                let planes = &mut self.planes[f][c];
                if planes.len() < levels {
                    planes.resize_with(levels, Plane::default);
                }
                match frames.images {
                    Some(images) if c == 1 => pyramid::intensity_into(
                        &images[f],
                        mask,
                        finest,
                        &mut planes[0],
                        &mut self.intensity_sums,
                    ),
                    _ => pyramid::inverse_range_into(
                        depth,
                        mask,
                        finest,
                        &mut planes[0],
                        (&mut self.sums, &mut self.inverses),
                    ),
                }
                for k in 1..levels {
                    let (finer, coarser) = planes.split_at_mut(k);
                    finer[k - 1].coarser_into(&mut coarser[0]);
                }
            }
        }
        for c in 0..channels {
            let fields = &mut self.fields[c];
            if fields.len() < levels {
                fields.resize_with(levels, Field::default);
            }
            let planes = self.planes[1][c].iter().take(levels);
            for (k, (field, plane)) in fields.iter_mut().zip(planes).enumerate() {
                field.fill(plane, (c == 0 && k == 0).then_some(DISCONTINUITY));
            }
        }
        self.keep(frames, shape);
    }

    /// With `reuse`, keeps `frames.curr` (and its image) for the next pair to compare its
    /// previous frame with; one with a mask, or a non-contiguous image, is not kept.
    fn keep(&mut self, frames: &Frames, shape: (u32, usize, bool)) {
        let last = &mut self.last;
        let image = frames.images.map(|[_, curr]| image_bytes(&curr));
        last.valid = self.reuse && frames.curr_mask.is_none() && !matches!(image, Some(None));
        if !last.valid {
            return;
        }
        last.depth.keep(&frames.curr);
        last.image.clear();
        if let Some(Some((bytes, dim))) = image {
            last.image.extend_from_slice(bytes);
            last.image_dim = dim;
        }
        last.levels = shape;
    }

    /// The previous frame's points at level `k`: each pixel with an inverse range, back-projected
    /// with the level's intrinsics, with its intensity (NaN without the channel). At a level
    /// finer than the coarsest (which keeps every pixel, for its reach) a subset takes part, at
    /// most [`STEEPEST`] points, shared evenly between the range and, with the image, its
    /// intensity:
    /// - every s-th pixel with a reading, spread evenly over the frame: an inverse range
    ///   residual informs the pose through the surface's position as much as through its slope,
    ///   and the range's steepest pixels are its edges, where a sample mixes two surfaces; the
    ///   spread keeps every part of the frame in both terms;
    /// - the intensity's steepest pixels, those whose gradient is at least its median and among
    ///   its share's largest: a photometric residual's information grows with the square of its
    ///   gradient.
    fn points_of(&mut self, k: usize, camera: &Intrinsics) {
        let camera = camera.halved(self.finest + k as u32);
        let select = k + 1 < self.levels;
        let depth = &self.planes[0][0][k];
        let intensity = self.photometric.then(|| &self.planes[0][1][k]);
        let share = STEEPEST / (1 + usize::from(self.photometric));
        // A pixel has a reading where its inverse range is > 0 (not NaN); every `stride`-th
        // reading is a point.
        let reads = |rho: f64| rho > 0.0;
        let stride = if select {
            let readings = depth.value.iter().filter(|&&rho| reads(rho)).count();
            readings.div_ceil(share).max(1)
        } else {
            1
        };
        let mut least = f64::NEG_INFINITY;
        if let Some(plane) = intensity.filter(|_| select) {
            let (gradients, squares) = (&mut self.gradients, &mut self.residuals[1]);
            gradient_squares_into(plane, gradients);
            squares.clear();
            squares.extend(gradients.iter().copied().filter(|g| !g.is_nan()));
            least = median(squares);
            if squares.len() > share {
                let n = squares.len();
                least = least.max(*squares.select_nth_unstable_by(n - share, f64::total_cmp).1);
            }
        }
        let steep = |i: usize| select && intensity.is_some() && self.gradients[i] >= least;
        self.points.clear();
        let mut reading = 0;
        for (i, &rho) in depth.value.iter().enumerate() {
            if !reads(rho) {
                continue;
            }
            let spread = reading % stride == 0;
            reading += 1;
            if !(spread || steep(i)) {
                continue;
            }
            let (x, y) = ((i % depth.w) as f64, (i / depth.w) as f64);
            let z = 1.0 / rho;
            let p = [
                (x - camera.cx) / camera.fx * z,
                (y - camera.cy) / camera.fy * z,
                z,
            ];
            self.points
                .push(p, intensity.map_or(f64::NAN, |plane| plane.value[i]));
        }
    }

    /// The current frame's fields at level `k`: the inverse range's if `depth`, the intensity's
    /// if the channel is in use.
    fn fields_at(&self, k: usize, depth: bool) -> Fields<'_> {
        Fields {
            depth: depth.then(|| &self.fields[0][k]),
            intensity: self.photometric.then(|| &self.fields[1][k]),
        }
    }

    /// The robust scales of the residuals of the points (of level `k`) at `pose`: [`MAD`] times
    /// their median absolute value, at least the channel's floor.
    fn scales(&mut self, k: usize, pose: &Pose, camera: &Intrinsics, depth: bool) -> Scales {
        let mut residuals = std::mem::take(&mut self.residuals);
        kernels::residuals(
            &self.points,
            pose,
            camera,
            self.fields_at(k, depth),
            &mut residuals,
        );
        let [rd, ri] = &mut residuals;
        let geometric = MAD * median(rd);
        let photometric = MAD * median(ri);
        rd.clear();
        rd.extend(self.points.z.iter().map(|z| 1.0 / z));
        let floor = MIN_DEPTH_SCALE * median(rd);
        self.residuals = residuals;
        Scales([geometric.max(floor), photometric.max(MIN_INTENSITY_SCALE)])
    }

    /// The mean Huber loss of each channel's residuals (in units of its scale) over the points
    /// of level `k` whose sample is valid, at `pose`, and how many those are.
    fn cost(
        &self,
        k: usize,
        pose: &Pose,
        camera: &Intrinsics,
        scales: Scales,
        depth: bool,
    ) -> Costs {
        let fields = self.fields_at(k, depth);
        let sums = kernels::costs(&self.points, pose, camera, fields, scales.inverse());
        let used = [fields.depth.is_some(), fields.intensity.is_some()];
        Costs {
            mean: std::array::from_fn(|c| {
                used[c].then(|| {
                    if sums[c].1 == 0 {
                        f64::NAN
                    } else {
                        sums[c].0 / sums[c].1 as f64
                    }
                })
            }),
            valid: sums.map(|(_, n)| n),
        }
    }

    /// The normal equations `H ξ = −b` of one Gauss–Newton iteration at `pose`.
    fn normal(
        &self,
        k: usize,
        pose: &Pose,
        camera: &Intrinsics,
        scales: Scales,
        depth: bool,
    ) -> kernels::Normal {
        let fields = self.fields_at(k, depth);
        kernels::normal_equations(&self.points, pose, camera, fields, scales.inverse())
    }

    /// Gauss–Newton at level `k` (its points made) from `pose`, on the scales of its residuals
    /// there: the pose, with those scales and the last iteration's normal equations (taken a step
    /// short of the pose, which the covariance does not tell from it), if one had enough points.
    fn align_level(
        &mut self,
        k: usize,
        mut pose: Pose,
        camera: &Intrinsics,
        depth: bool,
    ) -> (Pose, Option<(Scales, kernels::Normal)>) {
        let scales = self.scales(k, &pose, camera, depth);
        let z = {
            let mut z = std::mem::take(&mut self.residuals[0]);
            z.clear();
            z.extend_from_slice(&self.points.z);
            let m = median(&mut z);
            self.residuals[0] = z;
            m
        };
        let converged = CONVERGED * f64::from(1u32 << k);
        let mut last = None;
        for _ in 0..ITERATIONS {
            let normal = self.normal(k, &pose, camera, scales, depth);
            if normal.n < MIN_POINTS {
                break;
            }
            last = Some((scales, normal));
            let (h, b) = (
                Matrix6::from_fn(|r, c| normal.h[r][c]),
                Vector6::from(normal.b),
            );
            let Some(xi) = h.cholesky().map(|c| -c.solve(&b)) else {
                break;
            };
            if !xi.iter().all(|v| v.is_finite()) {
                break;
            }
            pose = pose.then(&xi);
            let (step, turn) = (xi.fixed_rows::<3>(0).norm(), xi.fixed_rows::<3>(3).norm());
            if turn < converged && step < converged * z {
                break;
            }
        }
        (pose, last)
    }

    /// The end-point error (pixels, at half the frame's diagonal from its centre) of the
    /// in-plane projection of `pose` that the pose's `covariance` predicts: the projection's
    /// Jacobian by the increment, taken by forward differences on about [`JACOBIAN_POINTS`] of the
    /// grid's points, carries the covariance to `(θ, tx, ty)`, and the error is
    /// `√(σ²ₜₓ + σ²ₜᵧ + r²σ²_θ)`. Infinite where it is not finite.
    fn projected_error(
        &self,
        pose: &Pose,
        covariance: &Matrix6<f64>,
        camera: &Intrinsics,
        (h, w): (usize, usize),
    ) -> f64 {
        let z = self.points.z.iter().sum::<f64>() / self.points.len().max(1) as f64;
        let stride = (self.grid.len() / JACOBIAN_POINTS).max(1);
        let project = |pose: &Pose| {
            projection::in_plane(pose, self.grid.iter().step_by(stride), camera, (h, w))
        };
        let Some(at) = project(pose) else {
            return f64::INFINITY;
        };
        let mut jacobian = nalgebra::Matrix3x6::<f64>::zeros();
        for c in 0..6 {
            let step = if c < 3 { 1e-4 * z } else { 1e-4 };
            let mut xi = Vector6::zeros();
            xi[c] = step;
            let Some(a) = project(&pose.then(&xi)) else {
                return f64::INFINITY;
            };
            let d = [(a.0 - at.0).to_radians(), a.1 - at.1, a.2 - at.2];
            for r in 0..3 {
                jacobian[(r, c)] = d[r] / step;
            }
        }
        let spread = jacobian * covariance * jacobian.transpose();
        let r = (w as f64).hypot(h as f64) / 2.0;
        let error = (spread[(1, 1)] + spread[(2, 2)] + r * r * spread[(0, 0)])
            .max(0.0)
            .sqrt();
        if error.is_finite() {
            error
        } else {
            f64::INFINITY
        }
    }
}

/// Each channel's cost (`None` for a channel not in use, NaN for one with no valid sample), and
/// the points whose sample is valid in it.
#[derive(Clone, Copy, Debug)]
struct Costs {
    mean: [Option<f64>; 2],
    valid: [usize; 2],
}

impl Costs {
    /// The sum over the channels in use, `None` if one has no valid sample.
    fn total(&self) -> Option<f64> {
        let sum: f64 = self.mean.iter().flatten().sum();
        (!sum.is_nan()).then_some(sum)
    }

    /// Whether these costs are no worse than `other`'s in total and in the photometric channel
    /// (so that a motion that makes the image worse is never taken), `false` where either has
    /// no valid sample. Within [`ROUND_OFF`]: a repeated frame is aligned by the identity and by
    /// a pose a rounding error away from it. And whether they keep in view at least
    /// [`MIN_OVERLAP`] of the points `other` does in each channel: a pose that moves most of the
    /// points out of the frame can leave a small mean loss on the few that stay, which is not an
    /// alignment.
    fn no_worse_than(&self, other: &Costs) -> bool {
        let no_worse = |a: f64, b: f64| a <= b + ROUND_OFF;
        let total = matches!((self.total(), other.total()), (Some(a), Some(b)) if no_worse(a, b));
        let image = match (self.mean[1], other.mean[1]) {
            (Some(a), Some(b)) => no_worse(a, b),
            _ => true,
        };
        let overlap = (0..2).all(|c| self.valid[c] as f64 >= MIN_OVERLAP * other.valid[c] as f64);
        total && image && overlap
    }
}

/// How far apart two in-plane motions `(θ°, tx, ty)` of `dim` frames move a point at half the
/// frame's diagonal from its centre, at most (pixels).
fn end_point_distance(a: (f64, f64, f64), b: (f64, f64, f64), (h, w): (usize, usize)) -> f64 {
    let r = (w as f64).hypot(h as f64) / 2.0;
    (a.1 - b.1).hypot(a.2 - b.2) + r * (a.0 - b.0).to_radians().abs()
}

/// The squared central-difference gradient of each pixel of `plane` into `out` (refilled,
/// row-major), NaN on the border or where a neighbour is invalid.
fn gradient_squares_into(plane: &Plane, out: &mut Vec<f64>) {
    let (h, w, v) = (plane.h, plane.w, &plane.value);
    out.clear();
    out.resize(h * w, f64::NAN);
    for y in 1..h.saturating_sub(1) {
        for x in 1..w.saturating_sub(1) {
            let i = y * w + x;
            let (gx, gy) = ((v[i + 1] - v[i - 1]) / 2.0, (v[i + w] - v[i - w]) / 2.0);
            out[i] = gx * gx + gy * gy;
        }
    }
}

/// The median of `v` (reordered), NaN if it is empty.
fn median(v: &mut [f64]) -> f64 {
    if v.is_empty() {
        return f64::NAN;
    }
    let mid = v.len() / 2;
    *v.select_nth_unstable_by(mid, f64::total_cmp).1
}

/// The projection's grid of a range frame (its valid pixels inside `mask`), back-projected.
fn range_grid_into(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    camera: &Intrinsics,
    out: &mut Vec<([f64; 2], [f64; 3])>,
) {
    let inside = |y: usize, x: usize| mask.is_none_or(|m| m[(y, x)]);
    let range = |y: usize, x: usize| {
        let z = match depth {
            Depth::U8(a) => f64::from(a[(y, x)]),
            Depth::U16(a) => f64::from(a[(y, x)]),
            Depth::F32(a) => f64::from(a[(y, x)]),
            Depth::F64(a) => a[(y, x)],
        };
        inside(y, x).then_some(z)
    };
    projection::grid_into(depth.dim(), camera, range, out);
}
