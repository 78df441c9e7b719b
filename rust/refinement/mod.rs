//! Refinement, beyond the paper: a direct coarse-to-fine alignment of the two frames over the
//! three rigid parameters, started from the paper's estimate.
//!
//! Inverse-compositional Gauss–Newton (Baker & Matthews, 2004) on the valid pixels: the previous
//! frame's values are the template T, the current frame's the image I, and the warp is the Motion
//! convention's `W(x; θ, t) = R(θ)(x − c) + c + t` (previous → current). Each iteration warps I by
//! the current estimate, takes the residual `I(W(x)) − T(x)` on the pixels valid in both, solves
//! the 3×3 normal equations built from T's gradients and the warp's Jacobian at the identity, and
//! composes the inverse of the increment into the estimate. Residuals are Huber-weighted, so the
//! parts of the scene that came into or left the view pull little. A 2×2-mean pyramid (the Haar
//! approximation band, up to scale) carries the estimate from coarse to fine: one level down,
//! coordinates map by `x ↦ (x − 0.5)/2`, so θ is kept and t halves.
//!
//! The depth frames are one channel; a pair with camera images adds their intensity as a second
//! one (a photometric term, as in the hybrid RGB-D odometry of Open3D and OpenCV), whose normal
//! equations and residuals are summed with the depth's.
//!
//! The module's rooms: `level` holds a pyramid level and its bilinear sample, `intensity` the
//! camera images' channel, `kernels` the loops over pixels (each in its scalar form, and with
//! AVX2 behind one dispatcher); this file holds the API, the steepest-descent images and the
//! Gauss–Newton iterations.

mod intensity;
mod kernels;
mod level;
#[cfg(test)]
mod tests;

use nalgebra::{Matrix3, Vector3};
use ndarray::{Array2, ArrayView2};

use crate::error::{check, Result};
pub(crate) use intensity::reduce_into as reduce_intensity_into;
pub use intensity::Image;
use kernels::Normal;
use level::Level;

/// The refinement's parameters (`EstimatorConfig`'s `refine`, `refine_pyramid`,
/// `refine_iterations`, `refine_finest`, `refine_seed`, `refine_prior`, `refine_never_worse`,
/// `refine_image`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    /// Whether the paper's estimate is refined at all.
    pub enabled: bool,
    /// Pyramid levels (each coarser one halves the size while it stays at least 32 pixels).
    pub pyramid: usize,
    /// Gauss–Newton iterations per pyramid level at most.
    pub iterations: usize,
    /// The finest pyramid level the alignment runs at: 0 is the frame itself, 1 half its size (the
    /// coarsest level built, if the pyramid has fewer). Each level coarser costs a quarter of the
    /// pixels.
    pub finest: usize,
    /// Start from the paper's estimate too, where it exists. Off, the paper's estimate is still
    /// made (its counts, and its failure where the alignment does not carry) but is no start.
    pub seed: bool,
    /// In a stream, start from the last pair's motion (a constant-velocity prior) where the
    /// paper's estimate fails, rather than from the identity.
    pub prior: bool,
    /// Return the identity with `Failure::NotImproved` unless the motion aligns the frames better
    /// than the identity does, on the residual the alignment minimises.
    pub never_worse: bool,
    /// Align the camera images too, when a pair has them (the intensity channel). With
    /// intrinsics the 6-DoF odometry aligns them instead, and the in-plane estimate, its lifted
    /// start, is made from the depth alone.
    pub image: bool,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            enabled: true,
            pyramid: 3,
            iterations: 30,
            finest: 0,
            seed: true,
            prior: true,
            never_worse: true,
            image: true,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            (1..=8).contains(&self.pyramid),
            "refine_pyramid",
            "in 1..=8",
            self.pyramid,
        )?;
        check(
            (1..=1000).contains(&self.iterations),
            "refine_iterations",
            "in 1..=1000",
            self.iterations,
        )?;
        check(self.finest <= 7, "refine_finest", "in 0..=7", self.finest)
    }
}

/// A rigid warp about a centre, as the 3×3 matrix of `x ↦ R(θ)(x − c) + c + t`.
fn warp_matrix(theta_deg: f64, t: [f64; 2], c: [f64; 2]) -> Matrix3<f64> {
    let (s, k) = theta_deg.to_radians().sin_cos();
    // cv2.getRotationMatrix2D's linear part: [[cos, sin], [−sin, cos]] (counter-clockwise on screen).
    Matrix3::new(
        k,
        s,
        (1.0 - k) * c[0] - s * c[1] + t[0],
        -s,
        k,
        s * c[0] + (1.0 - k) * c[1] + t[1],
        0.0,
        0.0,
        1.0,
    )
}

/// (θ°, tx, ty) of a rigid matrix about `c`.
fn parameters(m: &Matrix3<f64>, c: [f64; 2]) -> (f64, f64, f64) {
    let theta = m[(0, 1)].atan2(m[(0, 0)]).to_degrees();
    let linear = warp_matrix(theta, [0.0, 0.0], c);
    (
        theta,
        m[(0, 2)] - linear[(0, 2)],
        m[(1, 2)] - linear[(1, 2)],
    )
}

/// Huber's weight at this many levels: residuals beyond it count linearly, not quadratically.
pub const HUBER: f64 = 8.0;

/// The refined motion.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Refined {
    /// The rotation, degrees, in the Motion convention.
    pub rotation_deg: f64,
    /// The translation along `x`, pixels.
    pub tx: f64,
    /// The translation along `y`, pixels.
    pub ty: f64,
    /// How many pixels with a gradient of at least 2 levels a pixel (the edges that carry the
    /// alignment) the finest level had: a flat frame has none and agrees with anything.
    pub support: usize,
}

/// The least gradient (levels a pixel) of a template pixel that takes part at a level finer than
/// the coarsest. A depth image is piecewise smooth: its edges carry the alignment, and the far
/// more numerous pixels of gently slanted surfaces add cost, not information, once the coarsest
/// level (which keeps every pixel, for its reach) has brought the estimate close.
const MIN_GRADIENT: f64 = 2.0;

/// [`MIN_GRADIENT`] of a camera image's intensity: Huber's scale. An image has texture and noise
/// of a few levels a pixel nearly everywhere; its edges, which carry the alignment, are steeper.
const IMAGE_MIN_GRADIENT: f64 = HUBER;

/// The least gradient of the template pixels that take part at pyramid level `k` of levels
/// `0..=coarsest`, in a channel whose edges are at least `edge` ([`MIN_GRADIENT`] or
/// [`IMAGE_MIN_GRADIENT`]): the coarsest of two or more levels keeps every pixel, for its reach,
/// and the others only their edges.
fn min_gradient(k: usize, coarsest: usize, edge: f64) -> f64 {
    if k < coarsest || k == 0 {
        edge
    } else {
        0.0
    }
}

/// Whether `gx.hypot(gy) >= min_gradient`, mostly without the (slow) `hypot`: the sum of squares
/// is within a few ulps of the square of the hypotenuse, and so decides it outside a narrow band
/// about `min_gradient²`, where `hypot` itself is asked. (Exact for the finite gradients given.)
fn at_least(gx: f64, gy: f64, min_gradient: f64) -> bool {
    if min_gradient <= 0.0 {
        return true; // hypot of finite values is never NaN or negative
    }
    let (s, t) = (gx * gx + gy * gy, min_gradient * min_gradient);
    if s > t * (1.0 + 1e-9) {
        true
    } else if s < t * (1.0 - 1e-9) {
        false
    } else {
        gx.hypot(gy) >= min_gradient
    }
}

/// The steepest-descent set as columns, in raster order: each pixel's position and level, and
/// the three components of its steepest-descent image `j`. The columns are padded to a multiple
/// of 4 with pixels at x = NaN, which are outside every image (and j = 0).
#[derive(Clone, Debug, Default)]
struct Descents {
    x: Vec<f64>,
    y: Vec<f64>,
    t: Vec<f64>,
    j: [Vec<f64>; 3],
    /// The pixels, without the padding.
    len: usize,
}

impl Descents {
    /// The six columns: x, y, t and the three of j.
    fn columns_mut(&mut self) -> impl Iterator<Item = &mut Vec<f64>> {
        [&mut self.x, &mut self.y, &mut self.t]
            .into_iter()
            .chain(self.j.iter_mut())
    }

    /// Appends one pixel: its position, its level and its steepest-descent image.
    fn push(&mut self, x: f64, y: f64, t: f64, j: [f64; 3]) {
        let values = [x, y, t, j[0], j[1], j[2]];
        self.columns_mut()
            .zip(values)
            .for_each(|(column, v)| column.push(v));
    }
}

/// Steepest-descent images ∇T · ∂W/∂p at p = 0, p = (θ in radians, tx, ty), on the template's
/// pixels with a gradient of at least `min_gradient`, in raster order.
#[cfg(test)]
fn steepest_descent(template: &Level, c: [f64; 2], min_gradient: f64) -> Descents {
    let mut sd = Descents::default();
    steepest_descent_into(template, c, min_gradient, &mut sd);
    sd
}

/// `steepest_descent` into `sd`, its buffers reused.
fn steepest_descent_into(template: &Level, c: [f64; 2], min_gradient: f64, sd: &mut Descents) {
    let (h, w) = (template.h, template.w);
    sd.columns_mut().for_each(Vec::clear);
    if h >= 3 && w >= 3 {
        // At most every inner pixel, and the padding.
        let most = (h - 2) * (w - 2) + 3;
        sd.columns_mut().for_each(|column| column.reserve(most));
        let bounds = descent_bounds(min_gradient);
        for y in 1..h - 1 {
            let row = |k: usize| &template.value[k * w..(k + 1) * w];
            let rows = (row(y - 1), row(y), row(y + 1));
            kernels::descents(sd, rows, y as f64, c, bounds, min_gradient);
        }
    }
    sd.len = sd.x.len();
    while sd.x.len() % 4 != 0 {
        sd.push(f64::NAN, f64::NAN, 0.0, [0.0; 3]);
    }
}

/// `[lowest, upper]` for [`kernels::descents`]: a branch-free test finds the pixels that may pass
/// (valid, with finite central differences whose sum of squares is not clearly below
/// min_gradient², see `at_least`), and `consider` decides those by the per-pixel test (or, with
/// AVX2, the vector code where the sum of squares above `upper` decides it, with no `hypot`).
fn descent_bounds(min_gradient: f64) -> [f64; 2] {
    if min_gradient <= 0.0 {
        return [f64::NEG_INFINITY; 2];
    }
    let square = min_gradient * min_gradient;
    [square * (1.0 - 1e-9), square * (1.0 + 1e-9)]
}

/// Adds the pixel x of a row (its rows above, at and below) to the steepest-descent set if it
/// belongs: the per-pixel test.
#[inline]
fn consider(
    sd: &mut Descents,
    (up, mid, down): (&[f64], &[f64], &[f64]),
    x: usize,
    yf: f64,
    c: [f64; 2],
    min_gradient: f64,
) {
    let t = mid[x];
    if t.is_nan() {
        return;
    }
    // Central differences at a pixel whose 4-neighbours are valid.
    let (gx, gy) = ((mid[x + 1] - mid[x - 1]) / 2.0, (down[x] - up[x]) / 2.0);
    if !(gx.is_finite() && gy.is_finite() && at_least(gx, gy, min_gradient)) {
        return;
    }
    let xf = x as f64;
    let (dx, dy) = (xf - c[0], yf - c[1]);
    // ∂W/∂θ at 0 = (dy, −dx) for R = [[cos, sin], [−sin, cos]].
    let j = Vector3::new(gx * dy - gy * dx, gx, gy);
    if j.norm_squared() > 0.0 {
        sd.push(xf, yf, t, [j[0], j[1], j[2]]);
    }
}

/// Whether a Gauss–Newton step (radians, pixels) is small enough to stop at: below 6·10⁻⁴ rad
/// (0.034°) and 0.03 px, a third of the estimate's own error (about 0.1° and 0.1 px on the
/// shared scenes at 176 × 144). The steps near the end shrink slowly, each about 0.85 times the
/// last on the shared real clip, and the ones beyond this move the estimate less than its error.
fn converged(dp: &Vector3<f64>) -> bool {
    dp[0].abs() < 6e-4 && dp[1].abs() < 3e-2 && dp[2].abs() < 3e-2
}

/// Refines the warp matrix `m` at pyramid level `k` of `channels`: each iteration solves the sum
/// of the channels' normal equations. Also returns the last iteration's sums, if one was made.
fn refine_level(
    channels: &[Channel],
    k: usize,
    mut m: Matrix3<f64>,
    c: [f64; 2],
    iterations: usize,
) -> (Matrix3<f64>, Option<Normal>) {
    let mut last = None;
    for _ in 0..iterations {
        let sums = *last.insert(normal_equations(channels, k, &m));
        if sums.n < 16 {
            break;
        }
        let hessian = Matrix3::from_fn(|r, c| sums.h[r][c]);
        let b = Vector3::from(sums.b);
        let Some(dp) = hessian.try_inverse().map(|inv| inv * b) else {
            break;
        };
        if !dp.iter().all(|v| v.is_finite()) {
            break;
        }
        // Inverse composition: W(x; p) ← W(x; p) ∘ W(x; Δp)⁻¹.
        let delta = warp_matrix(dp[0].to_degrees(), [dp[1], dp[2]], c);
        let Some(inverse) = delta.try_inverse() else {
            break;
        };
        m *= inverse;
        if converged(&dp) {
            break;
        }
    }
    (m, last)
}

/// The sum over `channels` of [`kernels::normal_equations`] at pyramid level `k`, from their
/// steepest-descent images (of that level).
fn normal_equations(channels: &[Channel], k: usize, m: &Matrix3<f64>) -> Normal {
    let mut sum = Normal::default();
    for channel in channels {
        let add = kernels::normal_equations(&channel.images[k], &channel.descents, m);
        for (row, add) in sum.h.iter_mut().zip(add.h) {
            row.iter_mut().zip(add).for_each(|(v, a)| *v += a);
        }
        sum.b.iter_mut().zip(add.b).for_each(|(v, a)| *v += a);
        sum.squares += add.squares;
        sum.n += add.n;
    }
    sum
}

/// One channel of the alignment: the pyramid of the previous frame's values (the templates), of
/// the current frame's (the images), and the templates' steepest-descent images of the level
/// being aligned.
#[derive(Clone, Debug, Default)]
struct Channel {
    templates: Vec<Level>,
    images: Vec<Level>,
    descents: Descents,
}

/// The two frames' pyramids, built once for [`Pyramid::refine`], the starts and the checks, in
/// one or two channels: the depth frames' (levels, or values on the levels' scale) and, when the
/// pair has camera images, their intensity. The channels' residuals are on the same scale (0 to
/// 255) and are summed: where the image has texture it sharpens the alignment, and where it has
/// none (a blank wall, the dark) it adds nothing, and the depth carries it. A pyramid kept from
/// pair to pair reuses its buffers.
#[derive(Clone, Debug, Default)]
pub struct Pyramid {
    channels: [Channel; 2],
    /// The channels in use: `channels[..used]` (1, or 2 with the intensity).
    used: usize,
    centres: Vec<[f64; 2]>,
    /// The profiles of [`Pyramid::profile_shift`]: the template's and the image's.
    profiles: [Vec<f64>; 2],
    /// The scratch of [`intensity::reduce_into`].
    sums: Vec<(u64, u64)>,
    /// The finest level [`Pyramid::refine`] aligned, and the normal equations of its last
    /// iteration there: [`Pyramid::uncertainty`]'s covariance.
    last: Option<(usize, Normal)>,
}

impl Pyramid {
    /// The previous frame's levels (the templates) and the current frame's (the images), with up
    /// to `pyramid` levels (at least 1), each coarser level halving the size while it stays at
    /// least 32 pixels on a side.
    pub fn new(
        prev: (&Array2<u8>, &Array2<bool>),
        curr: (&Array2<u8>, &Array2<bool>),
        pyramid: usize,
    ) -> Pyramid {
        let mut p = Pyramid::default();
        p.build(prev, curr, pyramid);
        p
    }

    /// [`Pyramid::new`] in this pyramid, its buffers reused.
    pub fn build(
        &mut self,
        prev: (&Array2<u8>, &Array2<bool>),
        curr: (&Array2<u8>, &Array2<bool>),
        pyramid: usize,
    ) {
        self.fill(prev, curr);
        self.build_coarser(pyramid);
    }

    /// The depth channel's finest levels, from the frames' levels; the intensity channel unused.
    pub fn fill(&mut self, prev: (&Array2<u8>, &Array2<bool>), curr: (&Array2<u8>, &Array2<bool>)) {
        let depth = self.finest_levels(0);
        depth.templates[0].fill(prev.0, prev.1);
        depth.images[0].fill(curr.0, curr.1);
        (self.used, self.last) = (1, None);
    }

    /// [`Pyramid::fill`] from two `dim` frames' values on the levels' scale (row-major, NaN where
    /// invalid), taken rather than copied: `prev` and `curr` get the levels' old buffers.
    pub fn fill_values(&mut self, prev: &mut Vec<f64>, curr: &mut Vec<f64>, dim: (usize, usize)) {
        let depth = self.finest_levels(0);
        depth.templates[0].fill_values(prev, dim);
        depth.images[0].fill_values(curr, dim);
        (self.used, self.last) = (1, None);
    }

    /// The intensity channel's finest levels, from the camera images of the depth frames filled
    /// (of their shape before `halvings` halvings), with the frames' masks.
    pub fn fill_intensity<'a>(
        &mut self,
        (prev, prev_mask): (&Image<'a>, Option<ArrayView2<'a, bool>>),
        (curr, curr_mask): (&Image<'a>, Option<ArrayView2<'a, bool>>),
        halvings: u32,
    ) {
        let dim = {
            let depth = &self.channels[0].templates[0];
            (depth.h, depth.w)
        };
        self.finest_levels(1);
        let (channel, sums) = (&mut self.channels[1], &mut self.sums);
        for (level, image, mask) in [
            (&mut channel.templates[0], prev, prev_mask),
            (&mut channel.images[0], curr, curr_mask),
        ] {
            let mut value = std::mem::take(&mut level.value);
            let reduced = intensity::reduce_into(image, mask, halvings, &mut value, sums);
            debug_assert_eq!(reduced, dim, "the images are on the depth frames' grid");
            level.fill_owned(value, reduced);
        }
        (self.used, self.last) = (2, None);
    }

    /// Makes sure channel `c`'s finest levels exist; the channel.
    fn finest_levels(&mut self, c: usize) -> &mut Channel {
        let channel = &mut self.channels[c];
        for v in [&mut channel.templates, &mut channel.images] {
            if v.is_empty() {
                v.push(Level::default());
            }
        }
        channel
    }

    /// The coarser levels of the channels in use, from their finest ones (filled), up to
    /// `pyramid` levels in all.
    pub fn build_coarser(&mut self, pyramid: usize) {
        self.last = None;
        let (h, w) = {
            let finest = &self.channels[0].templates[0];
            (finest.h, finest.w)
        };
        let (channels, centres) = (&mut self.channels[..self.used], &mut self.centres);
        // The levels made, of the ones these vectors hold (the others keep their buffers).
        let mut made = 1;
        centres.clear();
        centres.push([(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0]);
        while made < pyramid.max(1) {
            let last = &channels[0].templates[made - 1];
            if last.h < 32 || last.w < 32 {
                break;
            }
            for channel in channels.iter_mut() {
                for v in [&mut channel.templates, &mut channel.images] {
                    if v.len() == made {
                        v.push(Level::default());
                    }
                    let (finer, coarser) = v.split_at_mut(made);
                    finer[made - 1].coarser_into(&mut coarser[0]);
                }
            }
            let c = centres[made - 1];
            centres.push([(c[0] - 0.5) / 2.0, (c[1] - 0.5) / 2.0]);
            made += 1;
        }
        // Levels beyond `made` are left from a larger pyramid: their buffers stay, unused.
        debug_assert_eq!(centres.len(), made);
    }

    /// The channels' steepest-descent images of pyramid level `k`.
    fn make_descents(&mut self, k: usize) {
        let coarsest = self.coarsest();
        let edges = [MIN_GRADIENT, IMAGE_MIN_GRADIENT];
        for (channel, edge) in self.channels[..self.used].iter_mut().zip(edges) {
            let (template, sd) = (&channel.templates[k], &mut channel.descents);
            steepest_descent_into(
                template,
                self.centres[k],
                min_gradient(k, coarsest, edge),
                sd,
            );
        }
    }

    /// The channels in use.
    fn used(&self) -> &[Channel] {
        &self.channels[..self.used]
    }

    /// Whether the pyramid has the intensity channel.
    pub fn has_intensity(&self) -> bool {
        self.used == 2
    }

    /// The finest level built that is no finer than `finest`.
    pub fn finest(&self, finest: usize) -> usize {
        finest.min(self.centres.len() - 1)
    }

    /// [`refine`] on these pyramids, from the coarsest level down to level `finest` (the
    /// coarsest built, if there are fewer).
    pub fn refine(
        &mut self,
        init: (f64, f64, f64),
        iterations: usize,
        finest: usize,
    ) -> Option<Refined> {
        let finest = self.finest(finest);
        let (mut theta, mut tx, mut ty) = init;
        let mut support = 0;
        // The levels built: `centres` has one for each (the vectors may hold more, unused).
        for k in (finest..self.centres.len()).rev() {
            let (scale, c) = (f64::from(1u32 << k), self.centres[k]);
            let m = warp_matrix(theta, [tx / scale, ty / scale], c);
            self.make_descents(k);
            let channels = self.used();
            let (refined, last) = refine_level(channels, k, m, c, iterations);
            self.last = last.map(|normal| (k, normal));
            let (t, x, y) = parameters(&refined, c);
            (theta, tx, ty) = (t, x * scale, y * scale);
            support = self.used().iter().map(|c| c.descents.len).sum();
        }
        [theta, tx, ty]
            .iter()
            .all(|v| v.is_finite())
            .then_some(Refined {
                rotation_deg: theta,
                tx,
                ty,
                support,
            })
    }

    /// How far the motion [`Pyramid::refine`] returned may be off, as the alignment at the
    /// finest level it aligned sees it: the end-point error in level-0 pixels, at half the level's
    /// diagonal from its centre, that the Gauss–Newton covariance `σ² H⁻¹` of that level's last
    /// iteration predicts, with `H` the Huber-weighted normal matrix of the level's
    /// steepest-descent pixels (summed over the channels) and `σ²` their weighted residual
    /// variance: `2ᵏ √(σ² (H⁻¹ₜₓ + H⁻¹ₜᵧ + r²H⁻¹_θ))`. Those sums are taken before the last step,
    /// which, once the alignment has converged, moves the motion less than the error predicted.
    /// Infinite when the pixels do not determine the motion, or before any alignment.
    pub fn uncertainty(&self) -> f64 {
        let Some((k, Normal { h, squares, n, .. })) = self.last else {
            return f64::INFINITY;
        };
        let Some(inverse) = Matrix3::from_fn(|r, c| h[r][c])
            .try_inverse()
            .filter(|_| n > 3)
        else {
            return f64::INFINITY;
        };
        let variance = squares / (n - 3) as f64;
        let level = &self.channels[0].templates[k];
        let r = (level.w as f64).hypot(level.h as f64) / 2.0;
        let spread = inverse[(1, 1)] + inverse[(2, 2)] + r * r * inverse[(0, 0)];
        let error = f64::from(1u32 << k) * (variance * spread).max(0.0).sqrt();
        if error.is_nan() {
            f64::INFINITY
        } else {
            error
        }
    }

    /// Whether the current frame's level `k` (one that was built) has at least `n` pixels whose
    /// gradient, as the template's is taken, is at least the finest level's least one, over the
    /// channels in use.
    pub fn image_has_edges(&self, k: usize, n: usize) -> bool {
        let mut count = 0;
        for level in self.used().iter().map(|c| &c.images[k]) {
            let (h, w) = (level.h, level.w);
            let v = |y: usize, x: usize| level.value[y * w + x];
            for y in 1..h.saturating_sub(1) {
                for x in 1..w.saturating_sub(1) {
                    let (gx, gy) = (
                        (v(y, x + 1) - v(y, x - 1)) / 2.0,
                        (v(y + 1, x) - v(y - 1, x)) / 2.0,
                    );
                    // NaN (an invalid neighbour) fails the test.
                    if at_least(gx, gy, MIN_GRADIENT) {
                        count += 1;
                        if count >= n {
                            return true;
                        }
                    }
                }
            }
        }
        false
    }

    /// The coarsest level built.
    pub fn coarsest(&self) -> usize {
        self.centres.len() - 1
    }

    /// The translation (in the frames' pixels) that best aligns the two frames' column and row
    /// profiles in channel `c` (one in use) at pyramid level `k` (one that was built): a start
    /// for motions beyond the reach of the Gauss–Newton iterations. A profile is the mean of each
    /// column (row) over its valid pixels; the shift is the whole number of pixels, up to a third
    /// of the side, whose overlapping half or more of the profiles differ least on average.
    pub fn profile_shift(&mut self, c: usize, k: usize) -> (f64, f64) {
        let channel = &self.channels[..self.used][c];
        let (t, i) = (&channel.templates[k], &channel.images[k]);
        let [p, q] = &mut self.profiles;
        let scale = f64::from(1u32 << k);
        let mut shift = [0.0; 2];
        for (axis, s) in shift.iter_mut().enumerate() {
            for (level, out) in [(t, &mut *p), (i, &mut *q)] {
                if axis == 0 {
                    profile(level, |y, x| y * level.w + x, (level.h, level.w), out);
                } else {
                    profile(level, |x, y| y * level.w + x, (level.w, level.h), out);
                }
            }
            *s = best_shift(p, q) * scale;
        }
        (shift[0], shift[1])
    }

    /// The warp of `motion` (of the frames) at pyramid level `k`.
    fn warp_at(&self, k: usize, (theta, tx, ty): (f64, f64, f64)) -> Matrix3<f64> {
        let scale = f64::from(1u32 << k);
        warp_matrix(theta, [tx / scale, ty / scale], self.centres[k])
    }

    /// The residual the alignment minimises, at pyramid level `k` (one that was built): the mean
    /// Huber loss of `I(W(x)) − T(x)` over the template's pixels whose warped sample is valid,
    /// summed over the channels in use (so a blank image adds nothing), or `None` when no pixel
    /// overlaps in some channel. At the identity, `I(x) − T(x)` over the pixels valid in both,
    /// with no sampling. A level of more than twice 16384 pixels is read on every s-th row,
    /// `s = ⌊h·w / 16384⌋`: a mean over that many pixels judges a motion as well.
    pub fn cost_at(&self, k: usize, motion: (f64, f64, f64)) -> Option<f64> {
        let m = self.warp_at(k, motion);
        let mut total = 0.0;
        for channel in self.used() {
            let (template, image) = (&channel.templates[k], &channel.images[k]);
            let step = cost_step(template);
            let r = if motion == (0.0, 0.0, 0.0) {
                // Runs of rows read: every row as one run, else each row.
                let run = if step == 1 {
                    template.value.len()
                } else {
                    template.w
                }
                .max(1);
                let runs = template.value.chunks(run).zip(image.value.chunks(run));
                runs.step_by(step)
                    .map(|(t, i)| kernels::aligned_residuals(t, i))
                    .fold(kernels::Residuals::default(), |a, r| a + r)
            } else {
                kernels::residuals(template, image, &m, step)
            };
            let (loss, n) = (r.loss, r.valid);
            if n == 0 {
                return None;
            }
            total += loss / n as f64;
        }
        Some(total)
    }
}

/// About the most pixels [`Pyramid::cost_at`] reads of a level: 16384, a 128 × 128 square.
const COST_PIXELS: usize = 1 << 14;

/// The row step of [`Pyramid::cost_at`] on `level`.
fn cost_step(level: &Level) -> usize {
    (level.h * level.w / COST_PIXELS).max(1)
}

/// The means over their valid pixels of the `n` lines of a level along which `index(along,
/// line)` runs for `along < len` (NaN for a line with none), into `out`.
fn profile(
    level: &Level,
    index: impl Fn(usize, usize) -> usize,
    (len, n): (usize, usize),
    out: &mut Vec<f64>,
) {
    out.clear();
    out.extend((0..n).map(|line| {
        let (mut sum, mut count) = (0.0, 0u32);
        for along in 0..len {
            let v = level.value[index(along, line)];
            if !v.is_nan() {
                (sum, count) = (sum + v, count + 1);
            }
        }
        if count == 0 {
            f64::NAN
        } else {
            sum / f64::from(count)
        }
    }));
}

/// The whole shift `d`, `|d| ≤ n/3`, with the least mean absolute difference `|a[x] − b[x + d]|`
/// over the places both profiles hold a value, at least half of them; 0 if none qualifies. Ties
/// go to the smaller shift.
fn best_shift(a: &[f64], b: &[f64]) -> f64 {
    let n = a.len().min(b.len()) as i64;
    let reach = n / 3;
    let mut best = (f64::INFINITY, 0i64);
    for d in (0..=reach).flat_map(|d| [d, -d]) {
        let (mut sum, mut count) = (0.0, 0i64);
        for x in 0.max(-d)..n.min(n - d) {
            let e = a[x as usize] - b[(x + d) as usize];
            if !e.is_nan() {
                (sum, count) = (sum + e.abs(), count + 1);
            }
        }
        if 2 * count >= n && count > 0 && sum / (count as f64) < best.0 {
            best = (sum / count as f64, d);
        }
    }
    best.1 as f64
}

/// Refines a motion `(θ°, tx, ty)` from the previous frame's levels to the current frame's.
///
/// `pyramid` levels (at least 1) are used, each coarser level halving the size while it stays at
/// least 32 pixels on a side; `iterations` is the Gauss–Newton limit per level. Returns the
/// refined motion, or `None` when it is not finite.
pub fn refine(
    prev: (&Array2<u8>, &Array2<bool>),
    curr: (&Array2<u8>, &Array2<bool>),
    init: (f64, f64, f64),
    pyramid: usize,
    iterations: usize,
) -> Option<Refined> {
    Pyramid::new(prev, curr, pyramid).refine(init, iterations, 0)
}
