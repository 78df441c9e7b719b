//! Refinement, beyond the paper: a direct coarse-to-fine alignment of the two frames' levels over
//! the three rigid parameters, started from the paper's estimate.
//!
//! Inverse-compositional Gauss–Newton (Baker & Matthews, 2004) on the valid pixels: the previous
//! frame's levels are the template T, the current frame's the image I, and the warp is the Motion
//! convention's `W(x; θ, t) = R(θ)(x − c) + c + t` (previous → current). Each iteration warps I by
//! the current estimate, takes the residual `I(W(x)) − T(x)` on the pixels valid in both, solves
//! the 3×3 normal equations built from T's gradients and the warp's Jacobian at the identity, and
//! composes the inverse of the increment into the estimate. Residuals are Huber-weighted, so the
//! parts of the scene that came into or left the view pull little. A 2×2-mean pyramid (the Haar
//! approximation band, up to scale) carries the estimate from coarse to fine: one level down,
//! coordinates map by `x ↦ (x − 0.5)/2`, so θ is kept and t halves.

use nalgebra::{Matrix3, Vector3};
use ndarray::Array2;

/// One pyramid level: levels as f64, row-major, NaN where invalid (so a bilinear sample or a
/// difference that touches an invalid pixel is NaN, with no separate validity lookups).
struct Level {
    value: Vec<f64>,
    h: usize,
    w: usize,
}

impl Level {
    fn new(levels: &Array2<u8>, valid: &Array2<bool>) -> Level {
        let (h, w) = levels.dim();
        let value = levels
            .iter()
            .zip(valid.iter())
            .map(|(&l, &ok)| if ok { f64::from(l) } else { f64::NAN })
            .collect();
        Level { value, h, w }
    }

    fn at(&self, y: usize, x: usize) -> f64 {
        self.value[y * self.w + x]
    }

    /// The next coarser level: the mean of each 2×2 block (NaN if any of its pixels is).
    fn coarser(&self) -> Level {
        let (h, w) = (self.h / 2, self.w / 2);
        let mut value = Vec::with_capacity(h * w);
        for y in 0..h {
            for x in 0..w {
                let (yy, xx) = (2 * y, 2 * x);
                let sum = self.at(yy, xx)
                    + self.at(yy, xx + 1)
                    + self.at(yy + 1, xx)
                    + self.at(yy + 1, xx + 1);
                value.push(sum / 4.0);
            }
        }
        Level { value, h, w }
    }

    /// Bilinear sample at (x, y), if it is inside and its four taps are valid.
    fn sample(&self, x: f64, y: f64) -> Option<f64> {
        if !(x >= 0.0 && y >= 0.0 && x <= (self.w - 1) as f64 && y <= (self.h - 1) as f64) {
            return None;
        }
        let (x0, y0) = (x as usize, y as usize); // non-negative, so `as` is floor
        let (x1, y1) = ((x0 + 1).min(self.w - 1), (y0 + 1).min(self.h - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let top = self.at(y0, x0) * (1.0 - fx) + self.at(y0, x1) * fx;
        let bottom = self.at(y1, x0) * (1.0 - fx) + self.at(y1, x1) * fx;
        let v = top * (1.0 - fy) + bottom * fy;
        (!v.is_nan()).then_some(v)
    }

    /// Central-difference gradient at a pixel whose 4-neighbours are valid.
    fn gradient(&self, y: usize, x: usize) -> Option<(f64, f64)> {
        if y == 0 || x == 0 || y + 1 >= self.h || x + 1 >= self.w || self.at(y, x).is_nan() {
            return None;
        }
        let g = (
            (self.at(y, x + 1) - self.at(y, x - 1)) / 2.0,
            (self.at(y + 1, x) - self.at(y - 1, x)) / 2.0,
        );
        (g.0.is_finite() && g.1.is_finite()).then_some(g)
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
    pub rotation_deg: f64,
    pub tx: f64,
    pub ty: f64,
    /// How many pixels with a gradient of at least [`MIN_GRADIENT`] (the edges that carry the
    /// alignment) the finest level had: a flat frame has none and agrees with anything.
    pub support: usize,
}

/// The least gradient (levels a pixel) of a template pixel that takes part at the finest level.
/// A depth image is piecewise smooth: its edges carry the alignment, and the far more numerous
/// pixels of gently slanted surfaces add cost, not information, once the coarser levels (which
/// keep every pixel, for their reach) have brought the estimate close.
const MIN_GRADIENT: f64 = 2.0;

/// Steepest-descent images ∇T · ∂W/∂p at p = 0, p = (θ in radians, tx, ty), on the template's
/// pixels with a gradient of at least `min_gradient`.
fn steepest_descent(
    template: &Level,
    c: [f64; 2],
    min_gradient: f64,
) -> Vec<(usize, usize, Vector3<f64>)> {
    let (h, w) = (template.h, template.w);
    let mut sd = Vec::new();
    for y in 0..h {
        for x in 0..w {
            if let Some((gx, gy)) = template
                .gradient(y, x)
                .filter(|g| g.0.hypot(g.1) >= min_gradient)
            {
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                // ∂W/∂θ at 0 = (dy, −dx) for R = [[cos, sin], [−sin, cos]].
                let j = Vector3::new(gx * dy - gy * dx, gx, gy);
                if j.norm_squared() > 0.0 {
                    sd.push((y, x, j));
                }
            }
        }
    }
    sd
}

/// The residual `I(W(x)) − T(x)` at a template pixel, if its warped position is valid in I.
fn residual(template: &Level, image: &Level, m: &Matrix3<f64>, y: usize, x: usize) -> Option<f64> {
    let (xf, yf) = (x as f64, y as f64);
    let u = m[(0, 0)] * xf + m[(0, 1)] * yf + m[(0, 2)];
    let v = m[(1, 0)] * xf + m[(1, 1)] * yf + m[(1, 2)];
    image.sample(u, v).map(|i| i - template.at(y, x))
}

/// Refines the warp matrix `m` at one pyramid level.
fn refine_level(
    template: &Level,
    image: &Level,
    sd: &[(usize, usize, Vector3<f64>)],
    mut m: Matrix3<f64>,
    c: [f64; 2],
    iterations: usize,
) -> Matrix3<f64> {
    for _ in 0..iterations {
        let mut hessian = Matrix3::zeros();
        let mut b = Vector3::zeros();
        let mut n = 0usize;
        for &(y, x, j) in sd {
            let Some(e) = residual(template, image, &m, y, x) else {
                continue;
            };
            let weight = if e.abs() <= HUBER {
                1.0
            } else {
                HUBER / e.abs()
            };
            hessian += weight * j * j.transpose();
            b += weight * e * j;
            n += 1;
        }
        if n < 16 {
            break;
        }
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
        // Converged: the step is below 0.001° and 0.001 px.
        if dp[0].abs() < 2e-5 && dp[1].abs() < 1e-3 && dp[2].abs() < 1e-3 {
            break;
        }
    }
    m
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
    let (h, w) = prev.0.dim();
    let mut templates = vec![Level::new(prev.0, prev.1)];
    let mut images = vec![Level::new(curr.0, curr.1)];
    let mut centres = vec![[(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0]];
    while templates.len() < pyramid.max(1) {
        let last = &templates[templates.len() - 1];
        if last.h < 32 || last.w < 32 {
            break;
        }
        let coarse = (last.coarser(), images[images.len() - 1].coarser());
        let c = centres[centres.len() - 1];
        templates.push(coarse.0);
        images.push(coarse.1);
        centres.push([(c[0] - 0.5) / 2.0, (c[1] - 0.5) / 2.0]);
    }
    let (mut theta, mut tx, mut ty) = init;
    let mut support = 0;
    for k in (0..templates.len()).rev() {
        let scale = f64::from(1u32 << k);
        let m = warp_matrix(theta, [tx / scale, ty / scale], centres[k]);
        let sd = steepest_descent(
            &templates[k],
            centres[k],
            if k == 0 { MIN_GRADIENT } else { 0.0 },
        );
        let refined = refine_level(&templates[k], &images[k], &sd, m, centres[k], iterations);
        let (t, x, y) = parameters(&refined, centres[k]);
        (theta, tx, ty) = (t, x * scale, y * scale);
        support = sd.len();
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

/// How well a motion aligns two frames: the fraction of the previous frame's valid pixels, valid
/// in the current frame once warped, whose residual is at most [`HUBER`] levels, and how many
/// pixels that is of.
pub fn agreement(
    prev: (&Array2<u8>, &Array2<bool>),
    curr: (&Array2<u8>, &Array2<bool>),
    motion: (f64, f64, f64),
) -> (f64, usize) {
    let (h, w) = prev.0.dim();
    let (template, image) = (Level::new(prev.0, prev.1), Level::new(curr.0, curr.1));
    let m = warp_matrix(
        motion.0,
        [motion.1, motion.2],
        [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
    );
    let (mut agree, mut overlap) = (0usize, 0usize);
    for y in 0..h {
        for x in 0..w {
            if let Some(e) = residual(&template, &image, &m, y, x) {
                overlap += 1;
                agree += usize::from(e.abs() <= HUBER);
            }
        }
    }
    (
        if overlap == 0 {
            0.0
        } else {
            agree as f64 / overlap as f64
        },
        overlap,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A smooth synthetic scene: a few tilted blobs on a ramp.
    fn scene(h: usize, w: usize) -> Array2<u8> {
        Array2::from_shape_fn((h, w), |(y, x)| {
            let (xf, yf) = (x as f64, y as f64);
            let mut v = 40.0 + 0.2 * xf;
            for (cx, cy, r, a) in [
                (40.0, 30.0, 14.0, 120.0),
                (90.0, 60.0, 20.0, 90.0),
                (60.0, 80.0, 10.0, 150.0),
            ] {
                let d2 = ((xf - cx) / r).powi(2) + ((yf - cy) / (0.6 * r)).powi(2);
                v += a * (-d2).exp();
            }
            v.clamp(1.0, 255.0) as u8
        })
    }

    /// The scene carried by a motion (nearest sampling of its inverse).
    fn moved(src: &Array2<u8>, theta: f64, t: [f64; 2]) -> Array2<u8> {
        let (h, w) = src.dim();
        let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let inv = warp_matrix(theta, t, c).try_inverse().unwrap();
        Array2::from_shape_fn((h, w), |(y, x)| {
            let (u, v) = (
                inv[(0, 0)] * x as f64 + inv[(0, 1)] * y as f64 + inv[(0, 2)],
                inv[(1, 0)] * x as f64 + inv[(1, 1)] * y as f64 + inv[(1, 2)],
            );
            let (ui, vi) = (u.round(), v.round());
            if ui < 0.0 || vi < 0.0 || ui >= w as f64 || vi >= h as f64 {
                0
            } else {
                src[[vi as usize, ui as usize]]
            }
        })
    }

    #[test]
    fn matrix_and_parameters_round_trip() {
        let c = [63.5, 47.5];
        let (t, x, y) = parameters(&warp_matrix(7.5, [3.0, -2.0], c), c);
        assert!((t - 7.5).abs() < 1e-12 && (x - 3.0).abs() < 1e-12 && (y + 2.0).abs() < 1e-12);
    }

    #[test]
    fn recovers_a_rigid_motion_from_a_rough_start() {
        let a = scene(96, 128);
        let b = moved(&a, 4.0, [5.0, -3.0]);
        let (va, vb) = (a.mapv(|v| v != 0), b.mapv(|v| v != 0));
        let r = refine((&a, &va), (&b, &vb), (3.0, 4.0, -2.0), 3, 30).unwrap();
        let (t, x, y) = (r.rotation_deg, r.tx, r.ty);
        assert!(
            (t - 4.0).abs() < 0.1 && (x - 5.0).abs() < 0.3 && (y + 3.0).abs() < 0.3,
            "{r:?}"
        );
        let (agree, overlap) = agreement((&a, &va), (&b, &vb), (r.rotation_deg, r.tx, r.ty));
        assert!(agree > 0.9 && overlap > 1000, "{agree} {overlap}");
    }

    #[test]
    fn identity_stays_identity() {
        let a = scene(64, 80);
        let v = a.mapv(|x| x != 0);
        let r = refine((&a, &v), (&a, &v), (0.0, 0.0, 0.0), 3, 30).unwrap();
        assert!(r.rotation_deg.abs() < 1e-6 && r.tx.abs() < 1e-6 && r.ty.abs() < 1e-6);
        assert_eq!(agreement((&a, &v), (&a, &v), (0.0, 0.0, 0.0)).0, 1.0);
    }

    #[test]
    fn a_flat_frame_has_nothing_to_agree_on() {
        let a = Array2::from_elem((64, 64), 100u8);
        let v = Array2::from_elem((64, 64), true);
        let r = refine((&a, &v), (&a, &v), (1.0, 2.0, 3.0), 3, 30).unwrap();
        assert_eq!(r.support, 0);
    }
}
