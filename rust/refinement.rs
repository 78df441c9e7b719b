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
///
/// `value.len() == h * w` always; [`Level::sample`] relies on it.
#[derive(Clone, Debug, Default)]
struct Level {
    value: Vec<f64>,
    h: usize,
    w: usize,
    /// The last column and row as f64, the bounds of a bilinear sample.
    x_max: f64,
    y_max: f64,
}

impl Level {
    /// Takes `value` (already filled) as an `h × w` level.
    fn set(&mut self, h: usize, w: usize) {
        assert_eq!(self.value.len(), h * w);
        (self.h, self.w) = (h, w);
        // (w − 1) as f64 for w ≥ 1; with w = 0 no sample is inside.
        (self.x_max, self.y_max) = (w as f64 - 1.0, h as f64 - 1.0);
    }

    #[cfg(test)]
    fn new(levels: &Array2<u8>, valid: &Array2<bool>) -> Level {
        let mut level = Level::default();
        level.fill(levels, valid);
        level
    }

    /// A frame's levels as this level, its buffer reused.
    fn fill(&mut self, levels: &Array2<u8>, valid: &Array2<bool>) {
        let (h, w) = levels.dim();
        let (levels, valid) = (levels.as_standard_layout(), valid.as_standard_layout());
        let (levels, valid) = (
            levels.as_slice().expect("standard layout"),
            valid.as_slice().expect("standard layout"),
        );
        let n = levels.len().min(valid.len());
        let (levels, valid) = (&levels[..n], &valid[..n]);
        let value = &mut self.value;
        value.clear();
        value.reserve(n);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: AVX2 is there; `value` has room for n values.
            unsafe { simd::convert(levels, valid, value.spare_capacity_mut()) };
            // SAFETY: `convert` has written all n.
            unsafe { value.set_len(n) };
            self.set(h, w);
            return;
        }
        value.extend(
            levels
                .iter()
                .zip(valid)
                .map(|(&l, &ok)| if ok { f64::from(l) } else { f64::NAN }),
        );
        self.set(h, w);
    }

    /// The next coarser level, into `out` (its buffer reused): the mean of each 2×2 block (NaN if
    /// any of its pixels is).
    fn coarser_into(&self, out: &mut Level) {
        let (h, w) = (self.h / 2, self.w / 2);
        let value = &mut out.value;
        value.clear();
        value.reserve(h * w);
        if w > 0 {
            let rows = self.value.chunks_exact(2 * self.w);
            for pair in rows.take(h) {
                let (top, bottom) = (&pair[..2 * w], &pair[self.w..self.w + 2 * w]);
                #[cfg(target_arch = "x86_64")]
                let done = if std::arch::is_x86_feature_detected!("avx2") {
                    // SAFETY: AVX2 is there.
                    unsafe { simd::means(top, bottom, value) }
                } else {
                    0
                };
                #[cfg(not(target_arch = "x86_64"))]
                let done = 0;
                value.extend((done..w).map(|x| {
                    let sum = top[2 * x] + top[2 * x + 1] + bottom[2 * x] + bottom[2 * x + 1];
                    sum / 4.0
                }));
            }
        }
        out.set(h, w);
    }

    /// Bilinear sample at (x, y): NaN if it is outside or one of its four taps is invalid.
    #[inline(always)]
    fn sample(&self, x: f64, y: f64) -> f64 {
        if !(x >= 0.0 && y >= 0.0 && x <= self.x_max && y <= self.y_max) {
            return f64::NAN;
        }
        // SAFETY: 0 ≤ x ≤ w − 1 and 0 ≤ y ≤ h − 1 (NaN fails the test above), so both are
        // representable. They are non-negative, so truncation is the floor, as `x as usize` was
        // (which, unlike this, compiles to a saturating unsigned conversion, a dozen instructions).
        let (x0, y0) = unsafe { (x.to_int_unchecked::<i64>(), y.to_int_unchecked::<i64>()) };
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let (x0, y0) = (x0 as usize, y0 as usize);
        // The taps at min(x0 + 1, w − 1) and min(y0 + 1, h − 1), as steps from (x0, y0).
        let dx = usize::from(x0 + 1 < self.w);
        let dy = if y0 + 1 < self.h { self.w } else { 0 };
        let i = y0 * self.w + x0;
        debug_assert!(x0 < self.w && y0 < self.h && i + dy + dx < self.value.len());
        // SAFETY: x0 < w and y0 < h, so the farthest tap, i + dy + dx, is at most
        // (h − 1)·w + w − 1 < h·w = len.
        let [a, b, c, d] = unsafe {
            [
                *self.value.get_unchecked(i),
                *self.value.get_unchecked(i + dx),
                *self.value.get_unchecked(i + dy),
                *self.value.get_unchecked(i + dy + dx),
            ]
        };
        let top = a * (1.0 - fx) + b * fx;
        let bottom = c * (1.0 - fx) + d * fx;
        top * (1.0 - fy) + bottom * fy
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
/// its steepest-descent image `j` (with a 0 after it, to fill 4 lanes). The columns are padded to
/// a multiple of 4 with pixels at x = NaN, which are outside every image.
#[derive(Clone, Debug, Default)]
struct Descents {
    x: Vec<f64>,
    y: Vec<f64>,
    t: Vec<f64>,
    j: Vec<[f64; 4]>,
    /// The pixels, without the padding.
    len: usize,
}

/// Steepest-descent images ∇T · ∂W/∂p at p = 0, p = (θ in radians, tx, ty), on the template's
/// pixels with a gradient of at least `min_gradient`, in raster order.
#[cfg(test)]
fn steepest_descent(template: &Level, c: [f64; 2], min_gradient: f64) -> Descents {
    let mut sd = Descents::default();
    steepest_descent_into(template, c, min_gradient, &mut sd);
    sd
}

/// [`steepest_descent`] into `sd`, its buffers reused.
fn steepest_descent_into(template: &Level, c: [f64; 2], min_gradient: f64, sd: &mut Descents) {
    let (h, w) = (template.h, template.w);
    sd.x.clear();
    sd.y.clear();
    sd.t.clear();
    sd.j.clear();
    if h >= 3 && w >= 3 {
        // At most every inner pixel, and the padding.
        let most = (h - 2) * (w - 2) + 3;
        sd.x.reserve(most);
        sd.y.reserve(most);
        sd.t.reserve(most);
        sd.j.reserve(most);
        // A branch-free test finds the pixels that may pass: valid, with finite central
        // differences whose sum of squares is not clearly below min_gradient² (see `at_least`);
        // `consider` decides those as the per-pixel test always did (or, with AVX2, the vector
        // code where the sum of squares decides it).
        let lowest = if min_gradient <= 0.0 {
            f64::NEG_INFINITY
        } else {
            min_gradient * min_gradient * (1.0 - 1e-9)
        };
        // Where the sum of squares decides `at_least` by itself, with no `hypot`.
        let upper = if min_gradient <= 0.0 {
            f64::NEG_INFINITY
        } else {
            min_gradient * min_gradient * (1.0 + 1e-9)
        };
        #[cfg(target_arch = "x86_64")]
        let avx2 = std::arch::is_x86_feature_detected!("avx2");
        for y in 1..h - 1 {
            let row = |k: usize| &template.value[k * w..(k + 1) * w];
            let rows = (row(y - 1), row(y), row(y + 1));
            let (up, mid, down) = rows;
            let yf = y as f64;
            #[cfg(target_arch = "x86_64")]
            let from = if avx2 {
                // SAFETY: AVX2 is there.
                unsafe { simd::descents(sd, rows, yf, c, [lowest, upper], min_gradient) }
            } else {
                1
            };
            #[cfg(not(target_arch = "x86_64"))]
            let from = 1;
            for x in from..w - 1 {
                let (gx, gy) = ((mid[x + 1] - mid[x - 1]) / 2.0, (down[x] - up[x]) / 2.0);
                let s = gx * gx + gy * gy;
                if !mid[x].is_nan()
                    & (gx.abs() < f64::INFINITY)
                    & (gy.abs() < f64::INFINITY)
                    & (s >= lowest)
                {
                    consider(sd, rows, x, yf, c, min_gradient);
                }
            }
        }
    }
    sd.len = sd.x.len();
    while sd.x.len() % 4 != 0 {
        sd.x.push(f64::NAN);
        sd.y.push(f64::NAN);
        sd.t.push(0.0);
        sd.j.push([0.0; 4]);
    }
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
        sd.x.push(xf);
        sd.y.push(yf);
        sd.t.push(t);
        sd.j.push([j[0], j[1], j[2], 0.0]);
    }
}

/// The sums of one Gauss–Newton iteration: the Hessian's 9 entries `h[r][c]`, the gradient `b`,
/// and how many pixels took part.
///
/// They are those of `hessian += weight * j * j.transpose(); b += weight * e * j` over the pixels
/// in order, written out: nalgebra forms entry (r, c) of the outer product as `(weight · j_r) · j_c`
/// and the gradient's as `(weight · e) · j_k`, and so do these.
fn normal_equations(
    image: &Level,
    sd: &Descents,
    m: &Matrix3<f64>,
) -> ([[f64; 3]; 3], [f64; 3], usize) {
    #[cfg(target_arch = "x86_64")]
    if simd::usable(image) {
        // SAFETY: AVX2 is there (checked by `usable`).
        return unsafe { simd::normal_equations(image, sd, m) };
    }
    normal_equations_scalar(image, sd, m)
}

/// [`normal_equations`] one pixel at a time.
fn normal_equations_scalar(
    image: &Level,
    sd: &Descents,
    m: &Matrix3<f64>,
) -> ([[f64; 3]; 3], [f64; 3], usize) {
    let (m00, m01, m02) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (m10, m11, m12) = (m[(1, 0)], m[(1, 1)], m[(1, 2)]);
    let mut hs = [[0.0f64; 3]; 3];
    let mut bs = [0.0f64; 3];
    let mut n = 0usize;
    for (((&x, &y), &t), j) in sd.x.iter().zip(&sd.y).zip(&sd.t).zip(&sd.j).take(sd.len) {
        // The residual I(W(x)) − T(x); NaN where the warped position is not valid in I.
        let u = m00 * x + m01 * y + m02;
        let v = m10 * x + m11 * y + m12;
        let e = image.sample(u, v) - t;
        if e.is_nan() {
            continue;
        }
        let weight = if e.abs() <= HUBER {
            1.0
        } else {
            HUBER / e.abs()
        };
        let wj = [weight * j[0], weight * j[1], weight * j[2]];
        for (row, &wjr) in hs.iter_mut().zip(&wj) {
            for (h, &jc) in row.iter_mut().zip(j) {
                *h += wjr * jc;
            }
        }
        let we = weight * e;
        for (b, &jk) in bs.iter_mut().zip(j) {
            *b += we * jk;
        }
        n += 1;
    }
    (hs, bs, n)
}

/// Whether a Gauss–Newton step (radians, pixels) is small enough to stop at: below 2·10⁻⁴ rad
/// (0.011°) and 0.01 px. The estimate's own error is ten times that (about 0.1° and 0.1 px on the
/// shared scenes at 176 × 144), and the tenfold tighter stop of before took 0.9 ms a pair there
/// against 0.6 ms, for the same error.
fn converged(dp: &Vector3<f64>) -> bool {
    dp[0].abs() < 2e-4 && dp[1].abs() < 1e-2 && dp[2].abs() < 1e-2
}

/// Refines the warp matrix `m` at one pyramid level.
fn refine_level(
    image: &Level,
    sd: &Descents,
    mut m: Matrix3<f64>,
    c: [f64; 2],
    iterations: usize,
) -> Matrix3<f64> {
    for _ in 0..iterations {
        let (hs, bs, n) = normal_equations(image, sd, &m);
        if n < 16 {
            break;
        }
        let hessian = Matrix3::from_fn(|r, c| hs[r][c]);
        let b = Vector3::from(bs);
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
    m
}

/// The bilinear samples and the normal equations four pixels at a time, with AVX2: every lane does
/// the scalar code's operations (IEEE-exact, and never fused: no FMA), so the values are the same.
#[cfg(target_arch = "x86_64")]
mod simd {
    use super::{Descents, Level, HUBER};
    use nalgebra::Matrix3;
    use std::arch::x86_64::*;
    use std::mem::MaybeUninit;

    /// Whether the AVX2 path can run on this image: the CPU has AVX2, the image is not empty, and
    /// its indices fit the 32-bit gathers.
    pub(super) fn usable(image: &Level) -> bool {
        !image.value.is_empty()
            && image.value.len() < i32::MAX as usize
            && std::arch::is_x86_feature_detected!("avx2")
    }

    /// The sampler's constants: the warp's rows and the image's bounds.
    pub(super) struct Warp {
        m: [__m256d; 6],
        x_max: __m256d,
        y_max: __m256d,
        w: __m128i,
        w_1: __m128i,
        h_1: __m128i,
    }

    impl Warp {
        #[target_feature(enable = "avx2")]
        pub(super) unsafe fn new(image: &Level, m: &Matrix3<f64>) -> Warp {
            let k = |r: usize, c: usize| _mm256_set1_pd(m[(r, c)]);
            // `usable` has checked that w and h fit an i32.
            let (w, h) = (image.w as i32, image.h as i32);
            Warp {
                m: [k(0, 0), k(0, 1), k(0, 2), k(1, 0), k(1, 1), k(1, 2)],
                x_max: _mm256_set1_pd(image.x_max),
                y_max: _mm256_set1_pd(image.y_max),
                w: _mm_set1_epi32(w),
                w_1: _mm_set1_epi32(w - 1),
                h_1: _mm_set1_epi32(h - 1),
            }
        }

        /// [`Level::sample`] at the warped positions of four pixels, with `u = m00·x + m01·y + m02`
        /// (`v` alike) as in the scalar code; and the lanes that are inside the image (in the
        /// others, the value is of no use).
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(super) unsafe fn sample(
            &self,
            image: &Level,
            x: __m256d,
            y: __m256d,
        ) -> (__m256d, __m256d) {
            let [m00, m01, m02, m10, m11, m12] = self.m;
            let u = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(m00, x), _mm256_mul_pd(m01, y)),
                m02,
            );
            let v = _mm256_add_pd(
                _mm256_add_pd(_mm256_mul_pd(m10, x), _mm256_mul_pd(m11, y)),
                m12,
            );
            self.sample_at(image, u, v)
        }

        /// [`Level::sample`] at four positions, and the lanes that are inside the image.
        #[target_feature(enable = "avx2")]
        #[inline]
        pub(super) unsafe fn sample_at(
            &self,
            image: &Level,
            u: __m256d,
            v: __m256d,
        ) -> (__m256d, __m256d) {
            let zero = _mm256_setzero_pd();
            let one = _mm256_set1_pd(1.0);
            // Ordered comparisons, false on NaN, as the scalar test.
            let inside = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_GE_OQ>(u, zero),
                    _mm256_cmp_pd::<_CMP_GE_OQ>(v, zero),
                ),
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_LE_OQ>(u, self.x_max),
                    _mm256_cmp_pd::<_CMP_LE_OQ>(v, self.y_max),
                ),
            );
            // Outside lanes sample (0, 0) instead, so every gathered index is in the image.
            let (us, vs) = (_mm256_and_pd(u, inside), _mm256_and_pd(v, inside));
            // Truncation of non-negative values: the floor, as the scalar code's conversion.
            let (x0, y0) = (_mm256_cvttpd_epi32(us), _mm256_cvttpd_epi32(vs));
            let fx = _mm256_sub_pd(us, _mm256_cvtepi32_pd(x0));
            let fy = _mm256_sub_pd(vs, _mm256_cvtepi32_pd(y0));
            // Steps to the taps at min(x0 + 1, w − 1) and min(y0 + 1, h − 1).
            let dx = _mm_and_si128(_mm_cmplt_epi32(x0, self.w_1), _mm_set1_epi32(1));
            let dy = _mm_and_si128(_mm_cmplt_epi32(y0, self.h_1), self.w);
            let i = _mm_add_epi32(_mm_mullo_epi32(y0, self.w), x0);
            let base = image.value.as_ptr();
            // SAFETY: every lane's (x0, y0) is inside the image (outside lanes read (0, 0)), so the
            // four taps are, as in `Level::sample`; and h·w < 2³¹ (`usable`), so no index wraps.
            let [a, b, c, d] = unsafe {
                [
                    _mm256_i32gather_pd::<8>(base, i),
                    _mm256_i32gather_pd::<8>(base, _mm_add_epi32(i, dx)),
                    _mm256_i32gather_pd::<8>(base, _mm_add_epi32(i, dy)),
                    _mm256_i32gather_pd::<8>(base, _mm_add_epi32(_mm_add_epi32(i, dy), dx)),
                ]
            };
            let gx = _mm256_sub_pd(one, fx);
            let top = _mm256_add_pd(_mm256_mul_pd(a, gx), _mm256_mul_pd(b, fx));
            let bottom = _mm256_add_pd(_mm256_mul_pd(c, gx), _mm256_mul_pd(d, fx));
            let value = _mm256_add_pd(
                _mm256_mul_pd(top, _mm256_sub_pd(one, fy)),
                _mm256_mul_pd(bottom, fy),
            );
            (value, inside)
        }
    }

    /// [`Level::new`]'s conversion four pixels at a time: the level as f64 where valid, NaN
    /// elsewhere (the same NaN). `levels`, `valid` and `out` are as long.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn convert(levels: &[u8], valid: &[bool], out: &mut [MaybeUninit<f64>]) {
        let n = levels.len().min(valid.len()).min(out.len());
        let nan = _mm256_set1_pd(f64::NAN);
        let zero = _mm256_setzero_si256();
        let mut i = 0;
        while i + 4 <= n {
            // SAFETY: i + 4 ≤ n, so the 4 bytes of each and the 4 outputs are in bounds; a bool
            // is one byte, 0 or 1.
            unsafe {
                let l = (levels.as_ptr().add(i) as *const i32).read_unaligned();
                let v = (valid.as_ptr().add(i) as *const i32).read_unaligned();
                let l = _mm256_cvtepi32_pd(_mm_cvtepu8_epi32(_mm_cvtsi32_si128(l)));
                let invalid = _mm256_cmpeq_epi64(_mm256_cvtepu8_epi64(_mm_cvtsi32_si128(v)), zero);
                let r = _mm256_blendv_pd(l, nan, _mm256_castsi256_pd(invalid));
                _mm256_storeu_pd(out.as_mut_ptr().add(i) as *mut f64, r);
            }
            i += 4;
        }
        for ((o, &l), &ok) in out[i..n].iter_mut().zip(&levels[i..n]).zip(&valid[i..n]) {
            o.write(if ok { f64::from(l) } else { f64::NAN });
        }
    }

    /// [`Level::coarser`]'s means of one pair of rows four outputs at a time, appended to
    /// `value` (which has room for them); returns how many outputs were done.
    ///
    /// Each is `((t₀ + t₁) + b₀) + b₁` then `· 0.25`, which is `/ 4.0` exactly, as the scalar
    /// code's.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn means(top: &[f64], bottom: &[f64], value: &mut Vec<f64>) -> usize {
        let w = top.len().min(bottom.len()) / 2;
        let quarter = _mm256_set1_pd(0.25);
        let mut x = 0;
        while x + 4 <= w {
            // SAFETY: 2x + 8 ≤ 2w, within both rows.
            let (t0, t1, b0, b1) = unsafe {
                (
                    _mm256_loadu_pd(top.as_ptr().add(2 * x)),
                    _mm256_loadu_pd(top.as_ptr().add(2 * x + 4)),
                    _mm256_loadu_pd(bottom.as_ptr().add(2 * x)),
                    _mm256_loadu_pd(bottom.as_ptr().add(2 * x + 4)),
                )
            };
            // Lanes for outputs x, x + 2, x + 1, x + 3.
            let sum = _mm256_hadd_pd(t0, t1);
            let sum = _mm256_add_pd(sum, _mm256_unpacklo_pd(b0, b1));
            let sum = _mm256_add_pd(sum, _mm256_unpackhi_pd(b0, b1));
            let mean = _mm256_permute4x64_pd::<0b11_01_10_00>(_mm256_mul_pd(sum, quarter));
            value.reserve(4);
            // SAFETY: there is room for 4 more.
            unsafe {
                _mm256_storeu_pd(value.as_mut_ptr().add(value.len()), mean);
                value.set_len(value.len() + 4);
            }
            x += 4;
        }
        x
    }

    /// [`super::steepest_descent`] over a row four pixels at a time, from x = 1: a branch-free
    /// test finds the pixels that may pass (valid, finite central differences whose sum of squares
    /// is at least `lowest`); those whose sum of squares exceeds `upper`, which `at_least` passes
    /// without `hypot`, are added here, the others by [`super::consider`], in raster order.
    /// Returns the first x not looked at.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn descents(
        sd: &mut Descents,
        rows: (&[f64], &[f64], &[f64]),
        yf: f64,
        c: [f64; 2],
        [lowest, upper]: [f64; 2],
        min_gradient: f64,
    ) -> usize {
        let (up, mid, down) = rows;
        let w = mid.len().min(up.len()).min(down.len());
        let two = _mm256_set1_pd(2.0);
        let inf = _mm256_set1_pd(f64::INFINITY);
        let sign = _mm256_set1_pd(-0.0);
        let zero = _mm256_setzero_pd();
        let (lowest, upper) = (_mm256_set1_pd(lowest), _mm256_set1_pd(upper));
        let (c0, dy) = (_mm256_set1_pd(c[0]), _mm256_set1_pd(yf - c[1]));
        let mut xv = _mm256_setr_pd(1.0, 2.0, 3.0, 4.0);
        let four = _mm256_set1_pd(4.0);
        let (mut gxs, mut gys, mut j0s) = ([0.0f64; 4], [0.0f64; 4], [0.0f64; 4]);
        let mut x = 1;
        while x + 5 <= w {
            // SAFETY: x − 1 ≥ 0 and x + 1 + 4 ≤ w.
            let (left, right, centre, above, below) = unsafe {
                (
                    _mm256_loadu_pd(mid.as_ptr().add(x - 1)),
                    _mm256_loadu_pd(mid.as_ptr().add(x + 1)),
                    _mm256_loadu_pd(mid.as_ptr().add(x)),
                    _mm256_loadu_pd(up.as_ptr().add(x)),
                    _mm256_loadu_pd(down.as_ptr().add(x)),
                )
            };
            let gx = _mm256_div_pd(_mm256_sub_pd(right, left), two);
            let gy = _mm256_div_pd(_mm256_sub_pd(below, above), two);
            let s = _mm256_add_pd(_mm256_mul_pd(gx, gx), _mm256_mul_pd(gy, gy));
            let pass = _mm256_and_pd(
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_ORD_Q>(centre, centre),
                    _mm256_cmp_pd::<_CMP_GE_OQ>(s, lowest),
                ),
                _mm256_and_pd(
                    _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, gx), inf),
                    _mm256_cmp_pd::<_CMP_LT_OQ>(_mm256_andnot_pd(sign, gy), inf),
                ),
            );
            let mut bits = _mm256_movemask_pd(pass) as u32;
            if bits != 0 {
                // The sure lanes' j = (gx·dy − gy·dx, gx, gy), and whether |j|² > 0 (as nalgebra's
                // norm_squared: 0 + j₀² + j₁² + j₂², in order).
                let dx = _mm256_sub_pd(xv, c0);
                let j0 = _mm256_sub_pd(_mm256_mul_pd(gx, dy), _mm256_mul_pd(gy, dx));
                let norm = _mm256_add_pd(
                    _mm256_add_pd(
                        _mm256_add_pd(zero, _mm256_mul_pd(j0, j0)),
                        _mm256_mul_pd(gx, gx),
                    ),
                    _mm256_mul_pd(gy, gy),
                );
                let sure = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(s, upper)) as u32;
                let nonzero = _mm256_movemask_pd(_mm256_cmp_pd::<_CMP_GT_OQ>(norm, zero)) as u32;
                // SAFETY: each array holds 4 values.
                unsafe {
                    _mm256_storeu_pd(gxs.as_mut_ptr(), gx);
                    _mm256_storeu_pd(gys.as_mut_ptr(), gy);
                    _mm256_storeu_pd(j0s.as_mut_ptr(), j0);
                }
                while bits != 0 {
                    let k = bits.trailing_zeros() as usize;
                    bits &= bits - 1;
                    if sure & (1 << k) == 0 {
                        super::consider(sd, rows, x + k, yf, c, min_gradient);
                    } else if nonzero & (1 << k) != 0 {
                        sd.x.push((x + k) as f64);
                        sd.y.push(yf);
                        sd.t.push(mid[x + k]);
                        sd.j.push([j0s[k], gxs[k], gys[k], 0.0]);
                    }
                }
            }
            xv = _mm256_add_pd(xv, four);
            x += 4;
        }
        x
    }

    /// [`super::Pyramid::agreement`]'s counts over one row of the template four pixels at a time:
    /// (agreeing, overlapping, the first x not looked at).
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn agreement_row(
        warp: &Warp,
        image: &Level,
        template: &[f64],
        y: f64,
    ) -> (usize, usize, usize) {
        let huber = _mm256_set1_pd(HUBER);
        let sign = _mm256_set1_pd(-0.0);
        let four = _mm256_set1_pd(4.0);
        let yv = _mm256_set1_pd(y);
        let mut xv = _mm256_setr_pd(0.0, 1.0, 2.0, 3.0);
        let (mut agree, mut overlap) = (0u32, 0u32);
        let mut x = 0;
        while x + 4 <= template.len() {
            // SAFETY: x + 4 ≤ len.
            let t = unsafe { _mm256_loadu_pd(template.as_ptr().add(x)) };
            let (value, inside) = unsafe { warp.sample(image, xv, yv) };
            let valid = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_ORD_Q>(value, value));
            let e = _mm256_andnot_pd(sign, _mm256_sub_pd(value, t));
            let near = _mm256_and_pd(valid, _mm256_cmp_pd::<_CMP_LE_OQ>(e, huber));
            overlap += (_mm256_movemask_pd(valid) as u32).count_ones();
            agree += (_mm256_movemask_pd(near) as u32).count_ones();
            xv = _mm256_add_pd(xv, four);
            x += 4;
        }
        (agree as usize, overlap as usize, x)
    }

    /// [`super::normal_equations`] four pixels at a time.
    ///
    /// The 12 sums are kept in three registers, [H00 H10 H20 H01], [H11 H21 H02 H12] and
    /// [H22 b0 b1 b2], each pixel adding its terms in order. A pixel that takes no part adds zeros
    /// (weight 0 and residual 0), which leave every sum as it is: a sum started at +0 is never −0,
    /// and s + ±0 = s for every other s (NaN and ±∞ included).
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn normal_equations(
        image: &Level,
        sd: &Descents,
        m: &Matrix3<f64>,
    ) -> ([[f64; 3]; 3], [f64; 3], usize) {
        let warp = Warp::new(image, m);
        let one = _mm256_set1_pd(1.0);
        let huber = _mm256_set1_pd(HUBER);
        let sign = _mm256_set1_pd(-0.0);
        let (mut s0, mut s1, mut s2) = (
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
            _mm256_setzero_pd(),
        );
        let mut n = 0usize;
        let mut weights = [0.0f64; 4];
        let mut scaled = [0.0f64; 4];
        let chunks =
            sd.x.chunks_exact(4)
                .zip(sd.y.chunks_exact(4))
                .zip(sd.t.chunks_exact(4));
        for (((x, y), t), j) in chunks.zip(sd.j.chunks_exact(4)) {
            // SAFETY: each chunk has 4 elements.
            let (x, y, t) = unsafe {
                (
                    _mm256_loadu_pd(x.as_ptr()),
                    _mm256_loadu_pd(y.as_ptr()),
                    _mm256_loadu_pd(t.as_ptr()),
                )
            };
            let (value, inside) = warp.sample(image, x, y);
            let e = _mm256_sub_pd(value, t);
            let valid = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_ORD_Q>(e, e));
            let mask = _mm256_movemask_pd(valid);
            if mask == 0 {
                continue;
            }
            n += mask.count_ones() as usize;
            let abs = _mm256_andnot_pd(sign, e);
            // 1 where |e| ≤ HUBER, else HUBER / |e|.
            let weight = _mm256_blendv_pd(
                _mm256_div_pd(huber, abs),
                one,
                _mm256_cmp_pd::<_CMP_LE_OQ>(abs, huber),
            );
            let weight = _mm256_and_pd(weight, valid);
            let we = _mm256_and_pd(_mm256_mul_pd(weight, e), valid);
            // SAFETY: both arrays hold 4 values.
            unsafe {
                _mm256_storeu_pd(weights.as_mut_ptr(), weight);
                _mm256_storeu_pd(scaled.as_mut_ptr(), we);
            }
            for ((j, &w), &we) in j.iter().zip(&weights).zip(&scaled) {
                // SAFETY: j holds 4 values.
                let j = unsafe { _mm256_loadu_pd(j.as_ptr()) };
                let wj = _mm256_mul_pd(_mm256_set1_pd(w), j); // [w·j0 w·j1 w·j2 0]
                                                              // [w·j0 w·j1 w·j2 w·j0] · [j0 j0 j0 j1]
                s0 = _mm256_add_pd(
                    s0,
                    _mm256_mul_pd(
                        _mm256_permute4x64_pd::<0b00_10_01_00>(wj),
                        _mm256_permute4x64_pd::<0b01_00_00_00>(j),
                    ),
                );
                // [w·j1 w·j2 w·j0 w·j1] · [j1 j1 j2 j2]
                s1 = _mm256_add_pd(
                    s1,
                    _mm256_mul_pd(
                        _mm256_permute4x64_pd::<0b01_00_10_01>(wj),
                        _mm256_permute4x64_pd::<0b10_10_01_01>(j),
                    ),
                );
                // [w·j2 we we we] · [j2 j0 j1 j2]
                s2 = _mm256_add_pd(
                    s2,
                    _mm256_mul_pd(
                        _mm256_blend_pd::<0b1110>(
                            _mm256_permute4x64_pd::<0b00_00_00_10>(wj),
                            _mm256_set1_pd(we),
                        ),
                        _mm256_permute4x64_pd::<0b10_01_00_10>(j),
                    ),
                );
            }
        }
        let mut out = [[0.0f64; 4]; 3];
        // SAFETY: each row holds 4 values.
        unsafe {
            _mm256_storeu_pd(out[0].as_mut_ptr(), s0);
            _mm256_storeu_pd(out[1].as_mut_ptr(), s1);
            _mm256_storeu_pd(out[2].as_mut_ptr(), s2);
        }
        let [[h00, h10, h20, h01], [h11, h21, h02, h12], [h22, b0, b1, b2]] = out;
        (
            [[h00, h01, h02], [h10, h11, h12], [h20, h21, h22]],
            [b0, b1, b2],
            n,
        )
    }
}

/// The two frames' pyramids, built once for [`Pyramid::refine`] and [`Pyramid::agreement`]
/// (which uses the finest level of each), and the steepest-descent images of the refinement. A
/// pyramid kept from pair to pair ([`Pyramid::build`]) reuses its buffers.
#[derive(Clone, Debug, Default)]
pub struct Pyramid {
    templates: Vec<Level>,
    images: Vec<Level>,
    centres: Vec<[f64; 2]>,
    descents: Descents,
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
        let (h, w) = prev.0.dim();
        let (templates, images, centres) =
            (&mut self.templates, &mut self.images, &mut self.centres);
        // The levels made, of the ones these vectors hold (the others keep their buffers).
        let mut made = 1;
        for v in [&mut *templates, &mut *images] {
            if v.is_empty() {
                v.push(Level::default());
            }
        }
        templates[0].fill(prev.0, prev.1);
        images[0].fill(curr.0, curr.1);
        centres.clear();
        centres.push([(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0]);
        while made < pyramid.max(1) {
            let last = &templates[made - 1];
            if last.h < 32 || last.w < 32 {
                break;
            }
            for v in [&mut *templates, &mut *images] {
                if v.len() == made {
                    v.push(Level::default());
                }
                let (finer, coarser) = v.split_at_mut(made);
                finer[made - 1].coarser_into(&mut coarser[0]);
            }
            let c = centres[made - 1];
            centres.push([(c[0] - 0.5) / 2.0, (c[1] - 0.5) / 2.0]);
            made += 1;
        }
        // Levels beyond `made` are left from a larger pyramid: their buffers stay, unused.
        debug_assert_eq!(centres.len(), made);
    }

    /// [`refine`] on these pyramids.
    pub fn refine(&mut self, init: (f64, f64, f64), iterations: usize) -> Option<Refined> {
        let (templates, images, centres) = (&self.templates, &self.images, &self.centres);
        let sd = &mut self.descents;
        let (mut theta, mut tx, mut ty) = init;
        let mut support = 0;
        // The levels built: `centres` has one for each (the vectors may hold more, unused).
        for k in (0..centres.len()).rev() {
            let scale = f64::from(1u32 << k);
            let m = warp_matrix(theta, [tx / scale, ty / scale], centres[k]);
            let min_gradient = if k == 0 { MIN_GRADIENT } else { 0.0 };
            steepest_descent_into(&templates[k], centres[k], min_gradient, sd);
            let refined = refine_level(&images[k], sd, m, centres[k], iterations);
            let (t, x, y) = parameters(&refined, centres[k]);
            (theta, tx, ty) = (t, x * scale, y * scale);
            support = sd.len;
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

    /// [`agreement`] on the finest levels.
    pub fn agreement(&self, motion: (f64, f64, f64)) -> (f64, usize) {
        let (template, image) = (&self.templates[0], &self.images[0]);
        let (h, w) = (template.h, template.w);
        let m = warp_matrix(
            motion.0,
            [motion.1, motion.2],
            [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0],
        );
        let (m00, m01, m02) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
        let (m10, m11, m12) = (m[(1, 0)], m[(1, 1)], m[(1, 2)]);
        #[cfg(target_arch = "x86_64")]
        let warp = simd::usable(image).then(|| {
            // SAFETY: AVX2 is there (checked by `usable`).
            unsafe { simd::Warp::new(image, &m) }
        });
        let (mut agree, mut overlap) = (0usize, 0usize);
        if w > 0 {
            for (y, row) in template.value.chunks_exact(w).enumerate() {
                let yf = y as f64;
                #[cfg(target_arch = "x86_64")]
                let from = match &warp {
                    Some(warp) => {
                        // SAFETY: AVX2 is there; `warp` is this image's.
                        let (a, o, from) = unsafe { simd::agreement_row(warp, image, row, yf) };
                        agree += a;
                        overlap += o;
                        from
                    }
                    None => 0,
                };
                #[cfg(not(target_arch = "x86_64"))]
                let from = 0;
                // u = m00·x + m01·y + m02 as before: only the product m01·y is shared along the row.
                let (uy, vy) = (m01 * yf, m11 * yf);
                for (x, &t) in row.iter().enumerate().skip(from) {
                    let xf = x as f64;
                    let i = image.sample(m00 * xf + uy + m02, m10 * xf + vy + m12);
                    if i.is_nan() {
                        continue;
                    }
                    // The residual against an invalid (NaN) template pixel is NaN: it overlaps,
                    // never agrees.
                    overlap += 1;
                    agree += usize::from((i - t).abs() <= HUBER);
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
    Pyramid::new(prev, curr, pyramid).refine(init, iterations)
}

/// How well a motion aligns two frames: the fraction of the previous frame's valid pixels, valid
/// in the current frame once warped, whose residual is at most [`HUBER`] levels, and how many
/// pixels that is of.
pub fn agreement(
    prev: (&Array2<u8>, &Array2<bool>),
    curr: (&Array2<u8>, &Array2<bool>),
    motion: (f64, f64, f64),
) -> (f64, usize) {
    Pyramid::new(prev, curr, 1).agreement(motion)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The implementation before the speed-up (commit 4802ddb), verbatim but for the helpers the
    /// speed-up left as they were: the oracle the current one must match to the bit.
    mod oracle {
        // The helpers the speed-up left as they were, and the one stopping rule.
        use super::super::{converged, parameters, warp_matrix};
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
                if y == 0 || x == 0 || y + 1 >= self.h || x + 1 >= self.w || self.at(y, x).is_nan()
                {
                    return None;
                }
                let g = (
                    (self.at(y, x + 1) - self.at(y, x - 1)) / 2.0,
                    (self.at(y + 1, x) - self.at(y - 1, x)) / 2.0,
                );
                (g.0.is_finite() && g.1.is_finite()).then_some(g)
            }
        }

        /// Huber's weight at this many levels: residuals beyond it count linearly, not quadratically.
        const HUBER: f64 = 8.0;

        /// The refined motion.
        #[derive(Clone, Copy, Debug, PartialEq)]
        pub(super) struct Refined {
            rotation_deg: f64,
            tx: f64,
            ty: f64,
            /// How many pixels with a gradient of at least [`MIN_GRADIENT`] (the edges that carry the
            /// alignment) the finest level had: a flat frame has none and agrees with anything.
            support: usize,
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
        fn residual(
            template: &Level,
            image: &Level,
            m: &Matrix3<f64>,
            y: usize,
            x: usize,
        ) -> Option<f64> {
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
                if converged(&dp) {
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
        pub(super) fn refine(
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
                let refined =
                    refine_level(&templates[k], &images[k], &sd, m, centres[k], iterations);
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
        pub(super) fn agreement(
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

        /// The oracle's result as the current type.
        pub(super) fn refined(r: Refined) -> super::Refined {
            super::Refined {
                rotation_deg: r.rotation_deg,
                tx: r.tx,
                ty: r.ty,
                support: r.support,
            }
        }
    }

    /// SplitMix64: a small deterministic generator for the synthetic frames.
    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self.0.wrapping_add(0x9E37_79B9_7F4A_7C15);
            let mut z = self.0;
            z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
            z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
            z ^ (z >> 31)
        }

        /// Uniform in [lo, hi).
        fn uniform(&mut self, lo: f64, hi: f64) -> f64 {
            lo + (hi - lo) * (self.next() >> 11) as f64 / (1u64 << 53) as f64
        }
    }

    /// A random smooth depth-like scene: tilted blobs and steps on a ramp, with a few holes
    /// (level 0, invalid) and some noise.
    fn random_scene(rng: &mut Rng, h: usize, w: usize) -> Array2<u8> {
        let (wf, hf) = (w as f64, h as f64);
        let ramp = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
        let blobs: Vec<[f64; 5]> = (0..3 + rng.next() % 6)
            .map(|_| {
                [
                    rng.uniform(0.0, wf),
                    rng.uniform(0.0, hf),
                    rng.uniform(0.05, 0.3) * wf.min(hf),
                    rng.uniform(0.3, 1.5),
                    rng.uniform(-120.0, 150.0),
                ]
            })
            .collect();
        let holes: Vec<[f64; 3]> = (0..rng.next() % 4)
            .map(|_| {
                [
                    rng.uniform(0.0, wf),
                    rng.uniform(0.0, hf),
                    rng.uniform(1.0, 6.0),
                ]
            })
            .collect();
        let step = rng.uniform(0.0, wf);
        let mut noise = Rng(rng.next());
        Array2::from_shape_fn((h, w), |(y, x)| {
            let (xf, yf) = (x as f64, y as f64);
            if holes
                .iter()
                .any(|&[cx, cy, r]| (xf - cx).hypot(yf - cy) < r)
            {
                return 0;
            }
            let mut v = 90.0 + ramp.0 * xf + ramp.1 * yf + if xf > step { 25.0 } else { 0.0 };
            for &[cx, cy, r, aspect, a] in &blobs {
                let d2 = ((xf - cx) / r).powi(2) + ((yf - cy) / (aspect * r)).powi(2);
                v += a * (-d2).exp();
            }
            (v + noise.uniform(-1.5, 1.5)).clamp(1.0, 255.0) as u8
        })
    }

    /// Frame pairs: random scenes and the scene moved by a random small motion, with validity
    /// from the level (0 is invalid) and, for some, random invalid pixels besides.
    /// A frame pair (previous, current) and the motion between them.
    type Pair = (
        Array2<u8>,
        Array2<bool>,
        Array2<u8>,
        Array2<bool>,
        (f64, f64, f64),
    );

    fn pairs() -> Vec<Pair> {
        let mut rng = Rng(20240607);
        let sizes = [
            (20, 24),
            (33, 47),
            (40, 31),
            (64, 80),
            (71, 130),
            (96, 128),
            (144, 176),
        ];
        let mut out = Vec::new();
        for (k, &(h, w)) in sizes.iter().cycle().take(2 * sizes.len()).enumerate() {
            let a = random_scene(&mut rng, h, w);
            let motion = (
                rng.uniform(-6.0, 6.0),
                rng.uniform(-6.0, 6.0),
                rng.uniform(-6.0, 6.0),
            );
            let b = moved(&a, motion.0, [motion.1, motion.2]);
            let speckle = k % 2 == 1;
            let mut mask =
                |level: &Array2<u8>| level.mapv(|v| v != 0 && !(speckle && rng.next() % 50 == 0));
            let (va, vb) = (mask(&a), mask(&b));
            out.push((a, va, b, vb, motion));
        }
        out
    }

    fn bits(r: Option<Refined>) -> Option<(u64, u64, u64, usize)> {
        r.map(|r| {
            (
                r.rotation_deg.to_bits(),
                r.tx.to_bits(),
                r.ty.to_bits(),
                r.support,
            )
        })
    }

    #[test]
    fn refine_and_agreement_match_the_oracle_to_the_bit() {
        let mut rng = Rng(7);
        let mut refined = 0;
        for (a, va, b, vb, motion) in pairs() {
            let (prev, curr) = ((&a, &va), (&b, &vb));
            let near = (
                motion.0 + rng.uniform(-1.0, 1.0),
                motion.1 + rng.uniform(-2.0, 2.0),
                motion.2 + rng.uniform(-2.0, 2.0),
            );
            for init in [motion, near, (0.0, 0.0, 0.0), (-motion.0, 3.0, -4.0)] {
                for pyramid in 1..=3 {
                    for iterations in [3, 30] {
                        let got = refine(prev, curr, init, pyramid, iterations);
                        let want = oracle::refine(prev, curr, init, pyramid, iterations)
                            .map(oracle::refined);
                        assert_eq!(
                            bits(got),
                            bits(want),
                            "{:?} {init:?} {pyramid} {iterations}: {got:?} vs {want:?}",
                            a.dim()
                        );
                        refined += usize::from(got.is_some_and(|r| r.support > 0));
                    }
                }
                let (got, want) = (
                    agreement(prev, curr, init),
                    oracle::agreement(prev, curr, init),
                );
                assert_eq!(
                    (got.0.to_bits(), got.1),
                    (want.0.to_bits(), want.1),
                    "{init:?}"
                );
            }
        }
        assert!(refined > 100, "{refined}");
    }

    #[test]
    fn other_memory_layouts_match_too() {
        let (a, _, b, _, motion) = pairs().swap_remove(5);
        let fortran = |x: &Array2<u8>| {
            let mut f = Array2::zeros(ndarray::ShapeBuilder::f(x.dim()));
            f.assign(x);
            f
        };
        let (fa, fb) = (fortran(&a), fortran(&b));
        let (fva, fvb) = (fa.mapv(|v| v != 0), fb.mapv(|v| v != 0));
        let (va, vb) = (a.mapv(|v| v != 0), b.mapv(|v| v != 0));
        assert!(fa.as_slice().is_none());
        let r = refine((&fa, &fva), (&fb, &fvb), motion, 3, 30);
        let want = oracle::refine((&a, &va), (&b, &vb), motion, 3, 30).map(oracle::refined);
        assert_eq!(bits(r), bits(want));
        let got = agreement((&fa, &fva), (&fb, &fvb), motion);
        let want = oracle::agreement((&a, &va), (&b, &vb), motion);
        assert_eq!((got.0.to_bits(), got.1), (want.0.to_bits(), want.1));
    }

    /// The AVX2 and the scalar normal equations agree to the bit (on a CPU without AVX2 only the
    /// scalar path runs, and this has nothing to compare).
    #[test]
    fn the_vector_and_scalar_sums_agree() {
        let mut rng = Rng(11);
        for (a, va, b, vb, motion) in pairs() {
            let (template, image) = (Level::new(&a, &va), Level::new(&b, &vb));
            let (h, w) = a.dim();
            let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
            for min_gradient in [0.0, MIN_GRADIENT] {
                let sd = steepest_descent(&template, c, min_gradient);
                for _ in 0..4 {
                    let m = warp_matrix(
                        motion.0 + rng.uniform(-1.0, 1.0),
                        [
                            motion.1 + rng.uniform(-3.0, 3.0),
                            motion.2 + rng.uniform(-3.0, 3.0),
                        ],
                        c,
                    );
                    let scalar = normal_equations_scalar(&image, &sd, &m);
                    let got = normal_equations(&image, &sd, &m);
                    let key = |(h, b, n): ([[f64; 3]; 3], [f64; 3], usize)| {
                        (h.map(|r| r.map(f64::to_bits)), b.map(f64::to_bits), n)
                    };
                    assert_eq!(key(got), key(scalar));
                }
            }
        }
    }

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
