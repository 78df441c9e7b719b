//! The refinement's loops over pixels. Each kernel has a scalar form, which is the reference,
//! and an AVX2 form that does the scalar code's operations in each lane (IEEE-exact, and never
//! fused: no FMA), so the values are the same; one dispatcher per kernel picks the AVX2 form
//! where the CPU has it. The tests hold each dispatcher to its scalar form, bit for bit.

use nalgebra::Matrix3;

use super::level::Level;
use super::{consider, Descents, HUBER};

#[cfg(target_arch = "x86_64")]
use crate::avx2::detected as has_avx2;

/// A frame's levels as f64 where `valid`, NaN elsewhere, into `value` (refilled in place).
/// `levels` and `valid` are as long.
pub(super) fn convert(levels: &[u8], valid: &[bool], value: &mut Vec<f64>) {
    let n = levels.len().min(valid.len());
    value.clear();
    value.reserve(n);
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: AVX2 is there; `value` has room for n values.
        unsafe { avx2::convert(levels, valid, value.spare_capacity_mut()) };
        // SAFETY: `convert` has written all n.
        unsafe { value.set_len(n) };
        return;
    }
    convert_scalar(levels, valid, value);
}

/// [`convert`] one pixel at a time, appended to `value`.
pub(super) fn convert_scalar(levels: &[u8], valid: &[bool], value: &mut Vec<f64>) {
    value.extend(
        levels
            .iter()
            .zip(valid)
            .map(|(&l, &ok)| if ok { f64::from(l) } else { f64::NAN }),
    );
}

/// The means of the 2×2 blocks of one pair of rows `top` and `bottom` (as long, of even length)
/// appended to `value`: `((t₀ + t₁) + b₀) + b₁`, then `/ 4` (NaN if any of the four is).
pub(super) fn means(top: &[f64], bottom: &[f64], value: &mut Vec<f64>) {
    #[cfg(target_arch = "x86_64")]
    let done = if has_avx2() {
        // SAFETY: AVX2 is there.
        unsafe { avx2::means(top, bottom, value) }
    } else {
        0
    };
    #[cfg(not(target_arch = "x86_64"))]
    let done = 0;
    means_scalar(top, bottom, done, value);
}

/// [`means`] one output at a time, from output `from` on.
pub(super) fn means_scalar(top: &[f64], bottom: &[f64], from: usize, value: &mut Vec<f64>) {
    let w = top.len().min(bottom.len()) / 2;
    value.extend((from..w).map(|x| {
        let sum = top[2 * x] + top[2 * x + 1] + bottom[2 * x] + bottom[2 * x + 1];
        sum / 4.0
    }));
}

/// Adds to `sd` the pixels x = 1 … W − 2 of the template row `rows.1` (between `rows.0` and
/// `rows.2`, at y = `yf`, W ≥ 3) that belong to the steepest-descent set, in order. `bounds` are
/// `[lowest, upper]`: a pixel whose central differences' sum of squares is below `lowest` cannot
/// pass, one above `upper` passes without `hypot`; the others are decided by `consider`.
pub(super) fn descents(
    sd: &mut Descents,
    rows: (&[f64], &[f64], &[f64]),
    yf: f64,
    c: [f64; 2],
    bounds: [f64; 2],
    min_gradient: f64,
) {
    #[cfg(target_arch = "x86_64")]
    let from = if has_avx2() {
        // SAFETY: AVX2 is there.
        unsafe { avx2::descents(sd, rows, yf, c, bounds, min_gradient) }
    } else {
        1
    };
    #[cfg(not(target_arch = "x86_64"))]
    let from = 1;
    descents_scalar(sd, rows, from, yf, c, bounds[0], min_gradient);
}

/// [`descents`] one pixel at a time, from x = `from` on: a branch-free test finds the pixels that
/// may pass, and `consider` decides them.
pub(super) fn descents_scalar(
    sd: &mut Descents,
    rows: (&[f64], &[f64], &[f64]),
    from: usize,
    yf: f64,
    c: [f64; 2],
    lowest: f64,
    min_gradient: f64,
) {
    let (up, mid, down) = rows;
    for x in from..mid.len().saturating_sub(1) {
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

/// The sums of one Gauss–Newton iteration over the pixels valid in both frames.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Normal {
    /// The Hessian `Σ w·j·jᵀ`.
    pub(super) h: [[f64; 3]; 3],
    /// The gradient `Σ w·e·j`.
    pub(super) b: [f64; 3],
    /// The weighted squared residuals `Σ w·e·e`.
    pub(super) squares: f64,
    /// How many pixels took part.
    pub(super) n: usize,
}

/// The [`Normal`] sums of one Gauss–Newton iteration.
///
/// They are those of `hessian += weight * j * j.transpose(); b += weight * e * j` written out as
/// nalgebra forms them (entry (r, c) as `(weight · j_r) · j_c`, the gradient's as
/// `(weight · e) · j_k`), for the upper triangle r ≤ c (the Hessian is mirrored, so exactly
/// symmetric), and `squares += (weight · e) · e`. Pixel i of the set adds to lane i mod 4, each
/// lane in order, and each sum is `(l₀ + l₁) + (l₂ + l₃)`: the lanes' additions do not wait on
/// each other.
pub(super) fn normal_equations(image: &Level, sd: &Descents, m: &Matrix3<f64>) -> Normal {
    #[cfg(target_arch = "x86_64")]
    if avx2::usable(image) {
        // SAFETY: AVX2 is there (checked by `usable`).
        return unsafe { avx2::normal_equations(image, sd, m) };
    }
    normal_equations_scalar(image, sd, m)
}

/// The sums of [`normal_equations`], in the order h00, h01, h02, h11, h12, h22, b0, b1, b2,
/// squares.
const SUMS: usize = 10;

/// [`normal_equations`]' result from its lanes' sums (`lanes[k][s]`: lane k, sum s of [`SUMS`]).
fn normal_equations_from(lanes: [[f64; SUMS]; 4], n: usize) -> Normal {
    let [h00, h01, h02, h11, h12, h22, b0, b1, b2, squares] =
        std::array::from_fn(|s| (lanes[0][s] + lanes[1][s]) + (lanes[2][s] + lanes[3][s]));
    Normal {
        h: [[h00, h01, h02], [h01, h11, h12], [h02, h12, h22]],
        b: [b0, b1, b2],
        squares,
        n,
    }
}

/// [`normal_equations`] one pixel at a time.
pub(super) fn normal_equations_scalar(image: &Level, sd: &Descents, m: &Matrix3<f64>) -> Normal {
    let (m00, m01, m02) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (m10, m11, m12) = (m[(1, 0)], m[(1, 1)], m[(1, 2)]);
    let mut lanes = [[0.0f64; SUMS]; 4];
    let mut n = 0usize;
    for (i, ((&x, &y), &t)) in sd.x.iter().zip(&sd.y).zip(&sd.t).enumerate().take(sd.len) {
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
        let j = sd.j.each_ref().map(|column| column[i]);
        let wj = j.map(|jr| weight * jr);
        let we = weight * e;
        let terms = [
            wj[0] * j[0],
            wj[0] * j[1],
            wj[0] * j[2],
            wj[1] * j[1],
            wj[1] * j[2],
            wj[2] * j[2],
            we * j[0],
            we * j[1],
            we * j[2],
            we * e,
        ];
        for (sum, term) in lanes[i % 4].iter_mut().zip(terms) {
            *sum += term;
        }
        n += 1;
    }
    normal_equations_from(lanes, n)
}

/// The residuals `I(W(x)) − T(x)` of the template's pixels warped by `m`.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub(super) struct Residuals {
    /// The pixels whose residual is a number (valid in both).
    pub(super) valid: usize,
    /// The sum of their Huber losses: in each row, every four pixels from the first spread over
    /// four lanes (lane `x mod 4`), the lanes summed as `(l₀ + l₁) + (l₂ + l₃)`, the row's last
    /// few added one at a time; the rows summed in order.
    pub(super) loss: f64,
}

impl std::ops::Add for Residuals {
    type Output = Residuals;

    fn add(self, other: Residuals) -> Residuals {
        Residuals {
            valid: self.valid + other.valid,
            loss: self.loss + other.loss,
        }
    }
}

/// Huber's loss of a residual `e`: `e²/2` within [`HUBER`], linear beyond.
#[inline(always)]
pub(super) fn huber_loss(e: f64) -> f64 {
    let a = e.abs();
    if a <= HUBER {
        0.5 * a * a
    } else {
        HUBER * (a - 0.5 * HUBER)
    }
}

/// The [`Residuals`] of the template's pixels against the image's at the same place (the identity
/// warp, with no sampling; the two as long): four lanes (lane `i mod 4`) over the whole frame,
/// summed as `(l₀ + l₁) + (l₂ + l₃)`, the last few pixels added one at a time.
pub(super) fn aligned_residuals(template: &[f64], image: &[f64]) -> Residuals {
    #[cfg(target_arch = "x86_64")]
    if has_avx2() {
        // SAFETY: the CPU has AVX2.
        return unsafe { avx2::aligned_residuals(template, image) };
    }
    aligned_residuals_scalar(template, image)
}

/// [`aligned_residuals`] one pixel at a time.
pub(super) fn aligned_residuals_scalar(template: &[f64], image: &[f64]) -> Residuals {
    let body = template.len().min(image.len()) / 4 * 4;
    let (mut loss, mut valid) = ([0.0; 4], 0);
    for (t, i) in template[..body]
        .chunks_exact(4)
        .zip(image[..body].chunks_exact(4))
    {
        for k in 0..4 {
            let e = i[k] - t[k];
            let ok = !e.is_nan();
            loss[k] += if ok { huber_loss(e) } else { 0.0 };
            valid += usize::from(ok);
        }
    }
    finish_aligned(template, image, loss, valid)
}

/// [`aligned_residuals`] from the lanes' losses of the whole fours and their count of valid
/// pixels: the lanes summed, and the last few pixels added.
fn finish_aligned(template: &[f64], image: &[f64], lanes: [f64; 4], valid: usize) -> Residuals {
    let n = template.len().min(image.len());
    let body = n / 4 * 4;
    let mut r = Residuals {
        valid,
        loss: (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]),
    };
    for (t, i) in template[body..n].iter().zip(&image[body..n]) {
        let e = i - t;
        if !e.is_nan() {
            (r.loss, r.valid) = (r.loss + huber_loss(e), r.valid + 1);
        }
    }
    r
}

/// The [`Residuals`] of the template's pixels warped by `m` into `image`, on every `step`-th row
/// from the first.
pub(super) fn residuals(
    template: &Level,
    image: &Level,
    m: &Matrix3<f64>,
    step: usize,
) -> Residuals {
    #[cfg(target_arch = "x86_64")]
    if avx2::usable(image) {
        // SAFETY: AVX2 is there (checked by `usable`).
        return unsafe { avx2::residuals(template, image, m, step) };
    }
    residuals_scalar(template, image, m, step)
}

/// [`residuals`] one pixel at a time.
pub(super) fn residuals_scalar(
    template: &Level,
    image: &Level,
    m: &Matrix3<f64>,
    step: usize,
) -> Residuals {
    let mut r = Residuals::default();
    if template.w > 0 {
        let rows = template.value.chunks_exact(template.w).enumerate();
        for (y, row) in rows.step_by(step) {
            let mut lanes = [0.0; 4];
            let body = row.len() / 4 * 4;
            residuals_row(image, m, (row, y as f64), (0, body), &mut r, |x, loss| {
                lanes[x % 4] += loss;
            });
            finish_row(image, m, (row, y as f64), lanes, &mut r);
        }
    }
    r
}

/// Adds a template row's loss to `r`: its four lanes' (the row's whole fours), summed as
/// `(l₀ + l₁) + (l₂ + l₃)`, then its last few pixels one at a time; and their count.
fn finish_row(
    image: &Level,
    m: &Matrix3<f64>,
    (row, yf): (&[f64], f64),
    lanes: [f64; 4],
    r: &mut Residuals,
) {
    let mut sum = (lanes[0] + lanes[1]) + (lanes[2] + lanes[3]);
    let body = row.len() / 4 * 4;
    residuals_row(image, m, (row, yf), (body, row.len()), r, |_, loss| {
        sum += loss
    });
    r.loss += sum;
}

/// Adds the residuals of the template row `row` (at y), for x in `from..to`, to the counts of
/// `r`, and each valid one's loss by `add(x, loss)`.
fn residuals_row(
    image: &Level,
    m: &Matrix3<f64>,
    (row, yf): (&[f64], f64),
    (from, to): (usize, usize),
    r: &mut Residuals,
    mut add: impl FnMut(usize, f64),
) {
    let (m00, m01, m02) = (m[(0, 0)], m[(0, 1)], m[(0, 2)]);
    let (m10, m11, m12) = (m[(1, 0)], m[(1, 1)], m[(1, 2)]);
    // u = (m00·x + m01·y) + m02, with the product m01·y shared along the row.
    let (uy, vy) = (m01 * yf, m11 * yf);
    for (x, &t) in row.iter().enumerate().take(to).skip(from) {
        let xf = x as f64;
        let e = image.sample(m00 * xf + uy + m02, m10 * xf + vy + m12) - t;
        if !e.is_nan() {
            r.valid += 1;
            add(x, huber_loss(e));
        }
    }
}

/// The AVX2 forms, four pixels at a time.
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::super::level::Level;
    use super::super::{consider, Descents, HUBER};
    use super::{Normal, Residuals, SUMS};
    use nalgebra::Matrix3;
    use std::arch::x86_64::*;
    use std::mem::MaybeUninit;

    /// Whether the AVX2 path can run on this image: the CPU has AVX2, the image is not empty, and
    /// its indices fit the 32-bit lanes.
    pub(super) fn usable(image: &Level) -> bool {
        !image.value.is_empty() && image.value.len() < i32::MAX as usize && super::has_avx2()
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
            // Outside lanes sample (0, 0) instead, so every tap read is in the image.
            let (us, vs) = (_mm256_and_pd(u, inside), _mm256_and_pd(v, inside));
            // Truncation of non-negative values: the floor, as the scalar code's conversion.
            let (x0, y0) = (_mm256_cvttpd_epi32(us), _mm256_cvttpd_epi32(vs));
            let fx = _mm256_sub_pd(us, _mm256_cvtepi32_pd(x0));
            let fy = _mm256_sub_pd(vs, _mm256_cvtepi32_pd(y0));
            // Steps to the taps at min(x0 + 1, w − 1) and min(y0 + 1, h − 1).
            let dx = _mm_and_si128(_mm_cmplt_epi32(x0, self.w_1), _mm_set1_epi32(1));
            let dy = _mm_and_si128(_mm_cmplt_epi32(y0, self.h_1), self.w);
            let i = _mm_add_epi32(_mm_mullo_epi32(y0, self.w), x0);
            let lanes = |v: __m128i| {
                let mut out = [0_i32; 4];
                // SAFETY: `out` has room for the four lanes.
                unsafe { _mm_storeu_si128(out.as_mut_ptr().cast(), v) };
                out.map(|k| k as usize)
            };
            let (i, dy) = (lanes(i), lanes(dy));
            let value = image.value.as_ptr();
            // The taps are read with loads: AVX2's gathers are slower than loads on some CPUs
            // (AMD's Zen 3 among them).
            let [a, b, c, d] = if _mm_movemask_epi8(_mm_cmpeq_epi32(dx, _mm_setzero_si128())) == 0 {
                // Every lane's right taps are the next pixels (x0 < w − 1): each row's two taps
                // are one 128-bit load, [left, right], and the four lanes' pairs are transposed.
                // SAFETY: every lane's (x0, y0) is inside the image (outside lanes read (0, 0))
                // with x0 + 1 < w, so both taps of each row are; h·w < 2³¹ (`usable`), so no
                // index wraps.
                let pair = |k: usize, below: bool| unsafe {
                    _mm_loadu_pd(value.add(i[k] + if below { dy[k] } else { 0 }))
                };
                let row = |below: bool| {
                    // [p0 | p2] and [p1 | p3], then the lows [l0 l1 l2 l3] and highs.
                    let even = _mm256_insertf128_pd::<1>(
                        _mm256_castpd128_pd256(pair(0, below)),
                        pair(2, below),
                    );
                    let odd = _mm256_insertf128_pd::<1>(
                        _mm256_castpd128_pd256(pair(1, below)),
                        pair(3, below),
                    );
                    (_mm256_unpacklo_pd(even, odd), _mm256_unpackhi_pd(even, odd))
                };
                let ((a, b), (c, d)) = (row(false), row(true));
                [a, b, c, d]
            } else {
                let dx = lanes(dx);
                // SAFETY: as above, the right taps stepping by dx (0 in the last column).
                let tap = |k: usize, right: bool, below: bool| unsafe {
                    *value.add(i[k] + if right { dx[k] } else { 0 } + if below { dy[k] } else { 0 })
                };
                let taps = |right: bool, below: bool| {
                    _mm256_setr_pd(
                        tap(0, right, below),
                        tap(1, right, below),
                        tap(2, right, below),
                        tap(3, right, below),
                    )
                };
                [
                    taps(false, false),
                    taps(true, false),
                    taps(false, true),
                    taps(true, true),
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

    /// [`super::convert`] four pixels at a time: the level as f64 where valid, NaN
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

    /// [`super::means`] four outputs at a time, appended to `value`; returns how many outputs
    /// were done.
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

    /// For each 4-bit mask of lanes, the 32-bit indices that move those lanes' doubles, in
    /// order, to the front of a vector (`_mm256_permutevar8x32_pd` of the rest is don't-care).
    const PACK: [[i32; 8]; 16] = {
        let mut table = [[0i32; 8]; 16];
        let mut mask = 0usize;
        while mask < 16 {
            let (mut to, mut lane) = (0usize, 0usize);
            while lane < 4 {
                if mask & (1 << lane) != 0 {
                    table[mask][2 * to] = 2 * lane as i32;
                    table[mask][2 * to + 1] = 2 * lane as i32 + 1;
                    to += 1;
                }
                lane += 1;
            }
            mask += 1;
        }
        table
    };

    /// Appends the lanes of `v` in `mask` (in order) to `column`, which has room for 4 more.
    ///
    /// # Safety
    /// AVX2 is there, and `column.capacity() ≥ column.len() + 4`.
    #[target_feature(enable = "avx2")]
    unsafe fn push_lanes(column: &mut Vec<f64>, v: __m256d, mask: u32) {
        let len = column.len();
        debug_assert!(column.capacity() >= len + 4);
        // SAFETY: PACK has 16 rows of 8; mask < 16.
        let index = unsafe { _mm256_loadu_si256(PACK[mask as usize].as_ptr() as *const __m256i) };
        let packed = _mm256_castps_pd(_mm256_permutevar8x32_ps(_mm256_castpd_ps(v), index));
        // SAFETY: room for 4 (the caller's promise); the first popcount(mask) are the lanes.
        unsafe {
            _mm256_storeu_pd(column.as_mut_ptr().add(len), packed);
            column.set_len(len + mask.count_ones() as usize);
        }
    }

    /// [`super::descents`] over a row four pixels at a time, from x = 1: a branch-free
    /// test finds the pixels that may pass (valid, finite central differences whose sum of squares
    /// is at least `lowest`); those whose sum of squares exceeds `upper`, which `at_least` passes
    /// without `hypot`, are added here, the others by `consider`, in raster order.
    /// Returns the first x not looked at.
    ///
    /// The central differences are halved as `· 0.5`, which is `/ 2.0` exactly, as the scalar
    /// code's.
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
        // Room for the whole row and the 4 lanes `push_lanes` stores past the last.
        sd.columns_mut().for_each(|column| column.reserve(w + 4));
        let half = _mm256_set1_pd(0.5);
        let inf = _mm256_set1_pd(f64::INFINITY);
        let sign = _mm256_set1_pd(-0.0);
        let zero = _mm256_setzero_pd();
        let (lowest, upper) = (_mm256_set1_pd(lowest), _mm256_set1_pd(upper));
        let (c0, dy) = (_mm256_set1_pd(c[0]), _mm256_set1_pd(yf - c[1]));
        let yv = _mm256_set1_pd(yf);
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
            let gx = _mm256_mul_pd(_mm256_sub_pd(right, left), half);
            let gy = _mm256_mul_pd(_mm256_sub_pd(below, above), half);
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
                if bits & !sure == 0 {
                    // Every lane that may pass is decided here: the nonzero ones, in order.
                    let keep = bits & nonzero;
                    // SAFETY: AVX2 is there; each column has room for the row's pixels and 4
                    // more (reserved above), and fewer than the row's pixels are in it yet.
                    unsafe {
                        push_lanes(&mut sd.x, xv, keep);
                        push_lanes(&mut sd.y, yv, keep);
                        push_lanes(&mut sd.t, centre, keep);
                        let [c0, c1, c2] = &mut sd.j;
                        push_lanes(c0, j0, keep);
                        push_lanes(c1, gx, keep);
                        push_lanes(c2, gy, keep);
                    }
                } else {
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
                            consider(sd, rows, x + k, yf, c, min_gradient);
                        } else if nonzero & (1 << k) != 0 {
                            sd.push((x + k) as f64, yf, mid[x + k], [j0s[k], gxs[k], gys[k]]);
                        }
                    }
                }
            }
            xv = _mm256_add_pd(xv, four);
            x += 4;
        }
        x
    }

    /// Huber's loss of four residuals `e`, as `huber_loss`: (0.5·a)·a within [`HUBER`] of 0,
    /// HUBER·(a − 0.5·HUBER) beyond; +0 (which leaves a lane's sum as it is) where `e` is not a
    /// number or `inside` is clear. And the lanes that count.
    #[inline]
    #[target_feature(enable = "avx2")]
    fn huber_lanes(e: __m256d, inside: __m256d) -> (__m256d, __m256d) {
        let huber = _mm256_set1_pd(HUBER);
        let (half, offset) = (_mm256_set1_pd(0.5), _mm256_set1_pd(0.5 * HUBER));
        let a = _mm256_andnot_pd(_mm256_set1_pd(-0.0), e);
        let within = _mm256_cmp_pd::<_CMP_LE_OQ>(a, huber);
        let numbers = _mm256_and_pd(inside, _mm256_cmp_pd::<_CMP_ORD_Q>(e, e));
        let loss = _mm256_blendv_pd(
            _mm256_mul_pd(huber, _mm256_sub_pd(a, offset)),
            _mm256_mul_pd(_mm256_mul_pd(half, a), a),
            within,
        );
        (_mm256_and_pd(loss, numbers), numbers)
    }

    /// [`super::aligned_residuals`] four pixels at a time, the last few one at a time.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn aligned_residuals(template: &[f64], image: &[f64]) -> Residuals {
        let body = template.len().min(image.len()) / 4 * 4;
        let every = _mm256_castsi256_pd(_mm256_set1_epi64x(-1));
        let (mut lanes, mut valid) = (_mm256_setzero_pd(), 0u32);
        for x in (0..body).step_by(4) {
            // SAFETY: x + 4 ≤ body, which neither slice is shorter than.
            let (t, i) = unsafe {
                (
                    _mm256_loadu_pd(template.as_ptr().add(x)),
                    _mm256_loadu_pd(image.as_ptr().add(x)),
                )
            };
            let (loss, numbers) = huber_lanes(_mm256_sub_pd(i, t), every);
            valid += (_mm256_movemask_pd(numbers) as u32).count_ones();
            lanes = _mm256_add_pd(lanes, loss);
        }
        let mut out = [0.0; 4];
        // SAFETY: `out` holds 4 values.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), lanes) };
        super::finish_aligned(template, image, out, valid as usize)
    }

    /// [`super::residuals`] over one row of the template four pixels at a time, from x = 0 for
    /// as many whole fours as the row has: the counts added to `r`, and the four lanes' losses.
    #[target_feature(enable = "avx2")]
    unsafe fn residuals_row(
        warp: &Warp,
        image: &Level,
        template: &[f64],
        y: f64,
        r: &mut Residuals,
    ) -> [f64; 4] {
        let four = _mm256_set1_pd(4.0);
        let yv = _mm256_set1_pd(y);
        let mut xv = _mm256_setr_pd(0.0, 1.0, 2.0, 3.0);
        let mut lanes = _mm256_setzero_pd();
        let mut valid = 0u32;
        let mut x = 0;
        while x + 4 <= template.len() {
            // SAFETY: x + 4 ≤ len.
            let t = unsafe { _mm256_loadu_pd(template.as_ptr().add(x)) };
            let (value, inside) = unsafe { warp.sample(image, xv, yv) };
            let (loss, numbers) = huber_lanes(_mm256_sub_pd(value, t), inside);
            valid += (_mm256_movemask_pd(numbers) as u32).count_ones();
            lanes = _mm256_add_pd(lanes, loss);
            xv = _mm256_add_pd(xv, four);
            x += 4;
        }
        r.valid += valid as usize;
        let mut out = [0.0; 4];
        // SAFETY: `out` holds 4 values.
        unsafe { _mm256_storeu_pd(out.as_mut_ptr(), lanes) };
        out
    }

    /// [`super::residuals`] with each row four pixels at a time, its last few one at a time.
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn residuals(
        template: &Level,
        image: &Level,
        m: &Matrix3<f64>,
        step: usize,
    ) -> Residuals {
        // SAFETY: AVX2 is there (the caller's promise).
        let warp = unsafe { Warp::new(image, m) };
        let mut r = Residuals::default();
        if template.w > 0 {
            let rows = template.value.chunks_exact(template.w).enumerate();
            for (y, row) in rows.step_by(step) {
                let yf = y as f64;
                // SAFETY: AVX2 is there; `warp` is this image's.
                let lanes = unsafe { residuals_row(&warp, image, row, yf, &mut r) };
                super::finish_row(image, m, (row, yf), lanes, &mut r);
            }
        }
        r
    }

    /// [`super::normal_equations`] four pixels at a time, pixel i of the set in lane i mod 4.
    ///
    /// A pixel that takes no part adds zeros (weight 0 and residual 0), which leave its lane's
    /// sums as they are: a sum started at +0 is never −0, and s + ±0 = s for every other s (NaN
    /// and ±∞ included).
    #[target_feature(enable = "avx2")]
    pub(super) unsafe fn normal_equations(
        image: &Level,
        sd: &Descents,
        m: &Matrix3<f64>,
    ) -> Normal {
        // SAFETY: AVX2 is there (the caller's promise).
        let warp = unsafe { Warp::new(image, m) };
        let one = _mm256_set1_pd(1.0);
        let huber = _mm256_set1_pd(HUBER);
        let sign = _mm256_set1_pd(-0.0);
        let mut sums = [_mm256_setzero_pd(); SUMS];
        let mut n = 0usize;
        let [j0, j1, j2] = &sd.j;
        // The columns are padded to a multiple of 4.
        for i in (0..sd.x.len()).step_by(4) {
            // SAFETY: i + 4 ≤ the columns' (equal) length.
            let (x, y, t) = unsafe {
                (
                    _mm256_loadu_pd(sd.x.as_ptr().add(i)),
                    _mm256_loadu_pd(sd.y.as_ptr().add(i)),
                    _mm256_loadu_pd(sd.t.as_ptr().add(i)),
                )
            };
            // SAFETY: AVX2 is there; `warp` is this image's.
            let (value, inside) = unsafe { warp.sample(image, x, y) };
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
            // SAFETY: as for x, y and t.
            let j = unsafe {
                [
                    _mm256_loadu_pd(j0.as_ptr().add(i)),
                    _mm256_loadu_pd(j1.as_ptr().add(i)),
                    _mm256_loadu_pd(j2.as_ptr().add(i)),
                ]
            };
            let wj = j.map(|jr| _mm256_mul_pd(weight, jr));
            let terms = [
                _mm256_mul_pd(wj[0], j[0]),
                _mm256_mul_pd(wj[0], j[1]),
                _mm256_mul_pd(wj[0], j[2]),
                _mm256_mul_pd(wj[1], j[1]),
                _mm256_mul_pd(wj[1], j[2]),
                _mm256_mul_pd(wj[2], j[2]),
                _mm256_mul_pd(we, j[0]),
                _mm256_mul_pd(we, j[1]),
                _mm256_mul_pd(we, j[2]),
                // e is NaN where not valid.
                _mm256_and_pd(_mm256_mul_pd(we, e), valid),
            ];
            for (sum, term) in sums.iter_mut().zip(terms) {
                *sum = _mm256_add_pd(*sum, term);
            }
        }
        let mut lanes = [[0.0f64; SUMS]; 4];
        for (s, sum) in sums.iter().enumerate() {
            let mut out = [0.0f64; 4];
            // SAFETY: `out` holds 4 values.
            unsafe { _mm256_storeu_pd(out.as_mut_ptr(), *sum) };
            for (lane, v) in lanes.iter_mut().zip(out) {
                lane[s] = v;
            }
        }
        super::normal_equations_from(lanes, n)
    }
}
