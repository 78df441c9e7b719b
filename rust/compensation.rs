//! Ego-motion compensation: warp the current image back onto the previous frame.
//!
//! Once the motion between two frames is known, the paper compensates it by undoing the rotation
//! and then the translation. Both are one affine map, applied here by [`warp_affine`] with
//! bilinear interpolation. The matrix maps OUTPUT pixel coordinates to INPUT coordinates, so
//! every output pixel is defined and there are no holes.
//!
//! Coordinates: `x` = column, `y` = row, `y` pointing down, integer values at pixel centres.

use ndarray::{Array3, ArrayView3};
use rayon::prelude::*;

/// Images with at least this many pixels (`H · W`) are warped in parallel over output rows;
/// smaller ones serially. Both paths give bit-identical output.
pub const PARALLEL_THRESHOLD: usize = 65_536;

/// How samples outside the input image are treated. Each of the four bilinear taps is resolved
/// separately, as OpenCV does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Border {
    /// Taps outside the image take this value, converted to the pixel type first (so a `u8`
    /// fill is rounded and saturated): `cv2.BORDER_CONSTANT` with `borderValue = fill`.
    Constant(f64),
    /// Taps outside the image take the nearest edge pixel, `aaaa|abcdefgh|hhhh`:
    /// `cv2.BORDER_REPLICATE`.
    Replicate,
    /// The image is mirrored at its edges including the edge pixel, `fedcba|abcdefgh|hgfedcb`:
    /// `cv2.BORDER_REFLECT`.
    Reflect,
}

/// A pixel type that [`warp_affine`] can interpolate. Interpolation is done in `f64`.
/// How the input is sampled between pixel centres.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Bilinear, for images (`cv2.INTER_LINEAR`).
    Bilinear,
    /// The nearest pixel (coordinates rounded half up), for depth and label images, whose values
    /// must not be blended.
    Nearest,
}

pub trait Pixel: Copy + Send + Sync + 'static {
    /// The value as `f64` (exact for every implementing type).
    fn to_f64(self) -> f64;
    /// Converts back from `f64`. Integer types round to nearest with halves away from zero and
    /// saturate to their range (NaN becomes 0); float types convert as `as` does.
    fn from_f64(v: f64) -> Self;
    /// The values as bytes when `Self` is `u8` (for the byte-image fast paths), else `None`.
    #[doc(hidden)]
    fn as_bytes(values: &[Self]) -> Option<&[u8]> {
        let _ = values;
        None
    }
    /// [`Pixel::as_bytes`] for a mutable slice.
    #[doc(hidden)]
    fn as_bytes_mut(values: &mut [Self]) -> Option<&mut [u8]> {
        let _ = values;
        None
    }
}

impl Pixel for u8 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        // `v.round() as u8`: `as` saturates and maps NaN to 0; `round` rounds halves away from
        // zero.
        round_saturating(v, u8::MAX.into()) as u8
    }

    fn as_bytes(values: &[Self]) -> Option<&[u8]> {
        Some(values)
    }

    fn as_bytes_mut(values: &mut [Self]) -> Option<&mut [u8]> {
        Some(values)
    }
}

impl Pixel for u16 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        // `v.round() as u16`.
        round_saturating(v, u16::MAX.into()) as u16
    }
}

/// `v.round() as uN` for `uN::MAX = max < u32::MAX`, bit for bit, without the (out-of-line) libm
/// `round`: `v` clamped to `[0, max]` (NaN to 0), truncated to `t`, plus one when the fractional
/// part `v − t` (exact) is at least one half.
#[inline]
fn round_saturating(v: f64, max: u32) -> u32 {
    let v = v.max(0.0).min(f64::from(max));
    let t = v as u32;
    t + u32::from(v - f64::from(t) >= 0.5)
}

impl Pixel for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl Pixel for f64 {
    fn to_f64(self) -> f64 {
        self
    }

    fn from_f64(v: f64) -> Self {
        v
    }
}

/// Warps `image` by an affine map with bilinear interpolation.
///
/// Output pixel `(x, y)` is the bilinear sample of `image` at `(u, v) = matrix · (x, y, 1)`:
/// `matrix` maps OUTPUT coordinates to INPUT coordinates. This is
/// `cv2.warpAffine(image, matrix, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
/// borderMode=..., borderValue=...)`, but with exact `f64` weights (OpenCV 5 uses `f32`
/// arithmetic and rounds integer results half to even, so `u8` results agree within one gray
/// level). Taps with zero weight are never read, so the identity and integer translations copy
/// pixels exactly, even non-finite float pixels.
///
/// Sample coordinates that are NaN or infinite give the fill value with [`Border::Constant`];
/// otherwise an infinite coordinate gives the nearest edge pixel and a NaN coordinate the first
/// pixel (index 0) along that axis.
///
/// Rows are computed in parallel with rayon when `H · W ≥` [`PARALLEL_THRESHOLD`] and the pool
/// has more than one thread.
///
/// # Arguments
/// * `image` — the input, shape `(H, W, C)`, any strides.
/// * `matrix` — the 2×3 affine map from output `(x, y, 1)` to input `(u, v)`.
/// * `border` — how taps outside the image are resolved.
/// * `interpolation` — bilinear, or nearest pixel.
///
/// # Returns
/// The warped image, same shape `(H, W, C)` as the input (empty if the input is).
///
/// # Example
/// ```
/// use egocomp::compensation::{warp_affine, Border, Interpolation};
/// use ndarray::Array3;
///
/// let image = Array3::from_shape_fn((2, 3, 1), |(y, x, _)| (10 * y + x) as u8);
/// // Output (x, y) samples input (x + 1, y): the image moves one pixel to the left.
/// let out = warp_affine(image.view(), &[[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]], Border::Replicate, Interpolation::Bilinear);
/// assert_eq!(out.into_raw_vec_and_offset().0, vec![1, 2, 2, 11, 12, 12]);
/// ```
#[must_use]
pub fn warp_affine<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
) -> Array3<T> {
    warp_affine_with_threshold(image, matrix, border, interpolation, PARALLEL_THRESHOLD)
}

/// [`warp_affine`] into `out`: the `H · W · C` values of the output in row-major, pixel-major
/// order (a buffer kept from frame to frame, so that nothing is allocated).
///
/// # Panics
/// If `out` does not hold exactly `H · W · C` values.
pub fn warp_affine_into<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    out: &mut [T],
) {
    warp_into_with_threshold(
        image,
        matrix,
        border,
        interpolation,
        PARALLEL_THRESHOLD,
        out,
    );
}

/// [`warp_affine`] with the parallelisation threshold as a parameter (for testing both paths).
fn warp_affine_with_threshold<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    parallel_threshold: usize,
) -> Array3<T> {
    let (h, w, c) = image.dim();
    let mut out = Array3::from_elem((h, w, c), T::from_f64(0.0));
    let data = out.as_slice_mut().expect("a new array is row-major");
    warp_into_with_threshold(
        image,
        matrix,
        border,
        interpolation,
        parallel_threshold,
        data,
    );
    out
}

/// [`warp_affine_into`] with the parallelisation threshold as a parameter.
fn warp_into_with_threshold<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    parallel_threshold: usize,
    data: &mut [T],
) {
    let (h, w, c) = image.dim();
    assert_eq!(data.len(), h * w * c, "the output holds H · W · C values");
    if h == 0 || w == 0 || c == 0 {
        return;
    }
    // The sampler reads a row-major, pixel-major buffer; any other layout is copied once (an exact
    // copy, so the output does not depend on the strides).
    let standard = image.as_standard_layout();
    let sampler = Sampler::new(standard.view(), matrix, border, interpolation);
    let row_len = w * c;
    let pool = if h.saturating_mul(w) >= parallel_threshold {
        crate::parallel::several()
    } else {
        None
    };
    match pool {
        Some(pool) => pool.install(|| {
            data.par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(y, row)| sampler.fill_row(y, row));
        }),
        None => data
            .chunks_mut(row_len)
            .enumerate()
            .for_each(|(y, row)| sampler.fill_row(y, row)),
    }
}

/// One bilinear tap along one axis: the pixel index (`None` = outside, i.e. the fill value) and
/// its weight.
type Tap = (Option<usize>, f64);

/// Everything needed to sample the input at the image of an output pixel.
///
/// Each output row is computed by one of two paths that give bit-identical results:
/// * the interior path, for pixels whose taps all lie inside the image: there every border
///   resolves the taps the same way, so the pixels are read straight from the row-major buffer;
/// * the general path ([`Sampler::sample`]), which resolves each tap through the border.
///
/// Both form the sample coordinates as `a·x + b·y + tx` and `d·x + e·y + ty` (in that order), the
/// tap weights as `(1 − f)` and `f` of the same fractions, and the sum over the taps in the same
/// order (row of taps outer, column inner, starting from `0.0`), skipping taps of weight zero.
struct Sampler<'a, T> {
    image: ArrayView3<'a, T>,
    /// The image's values in row-major, pixel-major order (empty if the view were not standard;
    /// then only the general path is used).
    pixels: &'a [T],
    /// `(H, W, C)`.
    dim: (usize, usize, usize),
    matrix: [[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    /// The fill value after conversion to `T` and back (OpenCV saturate-casts `borderValue`).
    fill: f64,
}

impl<'a, T: Pixel> Sampler<'a, T> {
    fn new(
        image: ArrayView3<'a, T>,
        matrix: &[[f64; 3]; 2],
        border: Border,
        interpolation: Interpolation,
    ) -> Self {
        let fill = match border {
            Border::Constant(v) => T::from_f64(v).to_f64(),
            Border::Replicate | Border::Reflect => 0.0,
        };
        let dim = image.dim();
        let pixels = image
            .to_slice()
            .filter(|p| p.len() == dim.0 * dim.1 * dim.2)
            .unwrap_or(&[]);
        Self {
            image,
            pixels,
            dim,
            matrix: *matrix,
            border,
            interpolation,
            fill,
        }
    }

    /// Fills output row `y` (`W · C` values, pixel-major).
    fn fill_row(&self, y: usize, row: &mut [T]) {
        let (h, w, c) = self.dim;
        // The interior path indexes with `i32` offsets.
        let indexable = i32::try_from(h * w * c).is_ok();
        if self.pixels.is_empty() || !indexable {
            for (x, px) in row.chunks_mut(c).enumerate() {
                self.sample(x, y, px);
            }
            return;
        }
        let at = self.row_coords(y);
        if let Some(src) = T::as_bytes(self.pixels) {
            if c == 1 || c == 3 {
                self.fill_row_bytes(&at, src, row);
                return;
            }
        }
        let (start, end) = match self.interpolation {
            // With 0 ≤ u < W − 1 and 0 ≤ v < H − 1 all four taps are inside the image.
            Interpolation::Bilinear => {
                let (u_end, v_end) = ((w - 1) as f64, (h - 1) as f64);
                interior_span(w, |x| {
                    let (u, v) = at.uv(x as f64);
                    u >= 0.0 && u < u_end && v >= 0.0 && v < v_end
                })
            }
            // The pixel is floor(u + 0.5), inside the image for 0 ≤ u + 0.5 < W.
            Interpolation::Nearest => {
                let (u_end, v_end) = (w as f64, h as f64);
                interior_span(w, |x| {
                    let (u, v) = at.uv(x as f64);
                    let (u, v) = (u + 0.5, v + 0.5);
                    u >= 0.0 && u < u_end && v >= 0.0 && v < v_end
                })
            }
        };
        let (head, rest) = row.split_at_mut(start * c);
        let (span, tail) = rest.split_at_mut((end - start) * c);
        for (x, px) in head.chunks_mut(c).enumerate() {
            self.sample(x, y, px);
        }
        for (x, px) in (end..).zip(tail.chunks_mut(c)) {
            self.sample(x, y, px);
        }
        // Single-channel images get their own copy of the loops (with `c` a constant).
        match (self.interpolation, c) {
            (Interpolation::Bilinear, 1) => self.bilinear_span(&at, start, span, 1),
            (Interpolation::Bilinear, _) => self.bilinear_span(&at, start, span, c),
            (Interpolation::Nearest, 1) => self.nearest_span(&at, start, span, 1),
            (Interpolation::Nearest, _) => self.nearest_span(&at, start, span, c),
        }
    }

    /// The sample coordinates along output row `y`.
    fn row_coords(&self, y: usize) -> RowCoords {
        let [[a, b, tx], [d, e, ty]] = self.matrix;
        let yf = y as f64;
        RowCoords {
            y,
            a,
            d,
            by: b * yf,
            ey: e * yf,
            tx,
            ty,
        }
    }

    /// [`Sampler::fill_row`] for a `u8` image of one or three channels (`src` = `self.pixels`).
    ///
    /// The row is split into five runs of columns: `[0, lo)` and `[hi, W)`, whose samples lie
    /// entirely outside the image (only with [`Border::Constant`]; else the runs are empty),
    /// `[start, end)`, whose taps all lie inside, and the two bands between, computed by the
    /// general path. Outside, the general path sums the fill value `F` (a whole number in
    /// `[0, 255]`) with weights that add up to one within a few ulps (`1·1`, or `(1 − g)·1` and
    /// `g·1`), so it rounds to `F` exactly: those pixels are set to `F` directly.
    fn fill_row_bytes(&self, at: &RowCoords, src: &[u8], row: &mut [T]) {
        let (h, w, c) = self.dim;
        let (wf, hf) = (w as f64, h as f64);
        let nearest = self.interpolation == Interpolation::Nearest;
        let last = (w - 1) as f64;
        let ends = [[at.u(0.0), at.u(last)], [at.v(0.0), at.v(last)]];
        let (start, end) = if nearest {
            // The pixel is floor(u + 0.5), inside the image for 0 ≤ u + 0.5 < W.
            let bounds = [
                [Bound::AtLeast(0.0), Bound::Below(wf)],
                [Bound::AtLeast(0.0), Bound::Below(hf)],
            ];
            row_run(w, at, &ends, 0.5, bounds)
        } else {
            // With 0 ≤ u < W − 1 and 0 ≤ v < H − 1 all four taps are inside the image.
            let bounds = [
                [Bound::AtLeast(0.0), Bound::Below(last)],
                [Bound::AtLeast(0.0), Bound::Below((h - 1) as f64)],
            ];
            row_run(w, at, &ends, 0.0, bounds)
        };
        let (lo, hi) = match self.border {
            // `axis_taps`: outside (−1, n) along either axis every tap is the fill. For the
            // nearest pixel that axis coordinate is p = floor(u + 0.5), and −1 < p < W holds
            // exactly when 0 ≤ u + 0.5 < W (W is whole): those columns are the interior.
            Border::Constant(_) if nearest => (start, end),
            Border::Constant(_) => {
                let bounds = [
                    [Bound::Above(-1.0), Bound::Below(wf)],
                    [Bound::Above(-1.0), Bound::Below(hf)],
                ];
                row_run(w, at, &ends, 0.0, bounds)
            }
            Border::Replicate | Border::Reflect => (0, w),
        };
        // The interior lies within [lo, hi) (its samples are inside (−1, W) × (−1, H)).
        let (start, end) = if start < end { (start, end) } else { (lo, lo) };
        debug_assert!(lo <= start && start <= end && end <= hi && hi <= w);
        let fill = T::from_f64(self.fill);
        let (outside_left, rest) = row.split_at_mut(lo * c);
        let (left, rest) = rest.split_at_mut((start - lo) * c);
        let (span, rest) = rest.split_at_mut((end - start) * c);
        let (right, outside_right) = rest.split_at_mut((hi - end) * c);
        outside_left.fill(fill);
        outside_right.fill(fill);
        let band = |x: usize, px: &mut [T]| match self.border {
            Border::Constant(_) if !nearest => self.constant_band(at, x, px),
            _ => self.sample(x, at.y, px),
        };
        for (x, px) in (lo..).zip(left.chunks_mut(c)) {
            band(x, px);
        }
        for (x, px) in (end..).zip(right.chunks_mut(c)) {
            band(x, px);
        }
        let Some(out) = T::as_bytes_mut(span) else {
            // Unreachable (`T` is `u8`).
            for (x, px) in (start..).zip(span.chunks_mut(c)) {
                self.sample(x, at.y, px);
            }
            return;
        };
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU supports AVX2.
            unsafe { interior_bytes_avx2(nearest, c, src, w, at, start, out) };
            return;
        }
        interior_bytes(nearest, c, src, w, at, start, out);
    }

    /// [`Sampler::sample`] for a bilinear pixel `(x, y)` with [`Border::Constant`] whose sample
    /// `(u, v)` lies in `(−1, W) × (−1, H)`: the same taps, weights and sum, resolved without
    /// [`axis_taps`]'s general cases (other pixels go to [`Sampler::sample`]).
    fn constant_band(&self, at: &RowCoords, x: usize, px: &mut [T]) {
        let (h, w, c) = self.dim;
        let (u, v) = at.uv(x as f64);
        if !(u > -1.0 && u < w as f64 && v > -1.0 && v < h as f64) || self.pixels.is_empty() {
            self.sample(x, at.y, px);
            return;
        }
        let (i0, j0) = (floor(u), floor(v));
        let (fx, fy) = (u - i0, v - j0);
        // Whole numbers in [−1, W − 1] and [−1, H − 1].
        let (i0, j0) = (i0 as isize, j0 as isize);
        let xs = [(i0, 1.0 - fx), (i0 + 1, fx)];
        let ys = [(j0, 1.0 - fy), (j0 + 1, fy)];
        let index = |i: isize, j: isize| {
            let (i, j) = (usize::try_from(i).ok()?, usize::try_from(j).ok()?);
            (i < w && j < h).then_some((j * w + i) * c)
        };
        for (ch, out) in px.iter_mut().enumerate() {
            *out = T::from_f64(blend(&ys, &xs, |j, i| {
                index(i, j)
                    .and_then(|k| self.pixels.get(k + ch))
                    .map_or(self.fill, |p| p.to_f64())
            }));
        }
    }

    /// Bilinear output pixels `x0, x0 + 1, …` of one row into `out`, all of whose taps are inside
    /// the image.
    #[inline(always)]
    fn bilinear_span(&self, at: &RowCoords, x0: usize, out: &mut [T], c: usize) {
        let stride = self.dim.1 * c;
        let pixels = self.pixels;
        // Non-finite sums can only come from non-finite pixels (the weights lie in [0, 1]).
        let may_be_non_finite = T::from_f64(f64::NAN).to_f64().is_nan();
        let mut cols = [0_i32; CHUNK];
        let mut rows = [0_i32; CHUNK];
        let mut weights = [[0.0_f64; CHUNK]; 4];
        for (n, out) in out.chunks_mut(CHUNK * c).enumerate() {
            let len = out.len() / c;
            let base = (x0 + n * CHUNK) as f64;
            // First the coordinates and weights of the chunk's pixels (a loop that vectorises).
            for k in 0..len {
                let (u, v) = at.uv(base + STEPS[k]);
                // u, v ∈ [0, W − 1) × [0, H − 1): truncation is `floor`. For u = −0.0 the
                // fraction is −0.0 rather than +0.0, but its taps have weight ±0 either way and
                // are skipped.
                // SAFETY: 0 ≤ u < W − 1 and 0 ≤ v < H − 1 (the span's pixels pass
                // `interior_span`'s test), and H · W · C fits in `i32` (checked in `fill_row`).
                let (i, j) = unsafe { (u.to_int_unchecked::<i32>(), v.to_int_unchecked::<i32>()) };
                let (fx, fy) = (u - f64::from(i), v - f64::from(j));
                let (wx0, wx1, wy0, wy1) = (1.0 - fx, fx, 1.0 - fy, fy);
                weights[0][k] = wy0 * wx0;
                weights[1][k] = wy0 * wx1;
                weights[2][k] = wy1 * wx0;
                weights[3][k] = wy1 * wx1;
                cols[k] = i;
                rows[k] = j;
            }
            // Then the taps.
            for (k, px) in out.chunks_exact_mut(c).enumerate() {
                let top = rows[k] as usize * stride + cols[k] as usize * c;
                let w = [weights[0][k], weights[1][k], weights[2][k], weights[3][k]];
                debug_assert!(top + stride + 2 * c <= pixels.len());
                for (ch, out) in px.iter_mut().enumerate() {
                    // SAFETY: the taps (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) are inside
                    // the image: i ≤ W − 2 and j ≤ H − 2 (see above), so
                    // top + stride + 2C ≤ (H − 1) · stride + W · C = H · W · C = pixels.len().
                    let p = unsafe {
                        [
                            pixels.get_unchecked(top + ch).to_f64(),
                            pixels.get_unchecked(top + c + ch).to_f64(),
                            pixels.get_unchecked(top + stride + ch).to_f64(),
                            pixels.get_unchecked(top + stride + c + ch).to_f64(),
                        ]
                    };
                    let mut acc = 0.0 + w[0] * p[0] + w[1] * p[1] + w[2] * p[2] + w[3] * p[3];
                    if may_be_non_finite && acc.is_nan() {
                        acc = blend_skipping(w, p);
                    }
                    *out = T::from_f64(acc);
                }
            }
        }
    }

    /// Nearest-pixel output pixels `x0, x0 + 1, …` of one row into `out`, all inside the image.
    #[inline(always)]
    fn nearest_span(&self, at: &RowCoords, x0: usize, out: &mut [T], c: usize) {
        let stride = self.dim.1 * c;
        let pixels = self.pixels;
        for (x, px) in (x0..).zip(out.chunks_exact_mut(c)) {
            let (u, v) = at.uv(x as f64);
            let base = (v + 0.5) as usize * stride + (u + 0.5) as usize * c;
            let Some(pixel) = pixels.get(base..base + c) else {
                // Unreachable (the pixel is inside the image).
                self.sample(x, at.y, px);
                continue;
            };
            for (out, p) in px.iter_mut().zip(pixel) {
                // The one tap of weight 1 · 1, summed from 0.0 as in the general path.
                *out = T::from_f64(0.0 + 1.0 * p.to_f64());
            }
        }
    }

    /// Writes the `C` channels of output pixel `(x, y)` into `px` (the general path).
    fn sample(&self, x: usize, y: usize, px: &mut [T]) {
        let (h, w, _) = self.image.dim();
        let (xf, yf) = (x as f64, y as f64);
        let [[a, b, tx], [d, e, ty]] = self.matrix;
        let (mut u, mut v) = (a * xf + b * yf + tx, d * xf + e * yf + ty);
        if self.interpolation == Interpolation::Nearest {
            // A whole coordinate gives the second tap weight 0, so one pixel is read.
            (u, v) = (floor(u + 0.5), floor(v + 0.5));
        }
        let xs = axis_taps(u, w, self.border);
        let ys = axis_taps(v, h, self.border);
        for (ch, out) in px.iter_mut().enumerate() {
            *out = T::from_f64(blend(&ys, &xs, |yi, xi| match (yi, xi) {
                (Some(yi), Some(xi)) => self
                    .image
                    .get((yi, xi, ch))
                    .map_or(self.fill, |p| p.to_f64()),
                _ => self.fill,
            }));
        }
    }
}

/// The bilinear sum over the 2×2 taps `(row, weight) × (column, weight)`: from 0.0, rows outer,
/// columns inner, each tap `wy · wx · value(row, column)`. Zero-weight taps are skipped so that
/// they cannot inject NaN or ∞.
#[inline(always)]
fn blend<J: Copy, I: Copy>(
    ys: &[(J, f64); 2],
    xs: &[(I, f64); 2],
    value: impl Fn(J, I) -> f64,
) -> f64 {
    let mut acc = 0.0;
    for &(j, wy) in ys {
        for &(i, wx) in xs {
            let weight = wy * wx;
            if weight != 0.0 {
                acc += weight * value(j, i);
            }
        }
    }
    acc
}

/// The pixels of an interior chunk (see [`Sampler::bilinear_span`]).
const CHUNK: usize = 64;

/// `0.0, 1.0, …`: the columns of a chunk relative to its first.
const STEPS: [f64; CHUNK] = {
    let mut steps = [0.0; CHUNK];
    let mut k = 0;
    while k < CHUNK {
        steps[k] = k as f64;
        k += 1;
    }
    steps
};

/// The sample coordinates along one output row `y`.
struct RowCoords {
    y: usize,
    a: f64,
    d: f64,
    /// `b · y` and `e · y`.
    by: f64,
    ey: f64,
    tx: f64,
    ty: f64,
}

impl RowCoords {
    /// `(u, v) = (a·x + b·y + tx, d·x + e·y + ty)` at column `x`, summed in this order.
    #[inline(always)]
    fn uv(&self, x: f64) -> (f64, f64) {
        (self.u(x), self.v(x))
    }

    /// `u = a·x + b·y + tx` at column `x`.
    #[inline(always)]
    fn u(&self, x: f64) -> f64 {
        self.a * x + self.by + self.tx
    }

    /// `v = d·x + e·y + ty` at column `x`.
    #[inline(always)]
    fn v(&self, x: f64) -> f64 {
        self.d * x + self.ey + self.ty
    }
}

/// The columns `start..end` of a row of width `w` where `inside` holds, given that the columns
/// where it holds form one run (possibly empty, then `start = end = w`).
///
/// The interior tests hold on one run because the sample coordinates are monotonic in `x`: each
/// rounded operation of `a·x + b·y + tx` is monotonic in its argument, so the columns whose
/// coordinate lies in an interval form a run, and so does the intersection of two such runs.
fn interior_span(w: usize, inside: impl Fn(usize) -> bool) -> (usize, usize) {
    let Some(start) = (0..w).find(|&x| inside(x)) else {
        return (w, w);
    };
    // `inside(lo)` holds and fails from `hi` on.
    let (mut lo, mut hi) = (start, w);
    while hi - lo > 1 {
        let mid = lo + (hi - lo) / 2;
        if inside(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    (start, hi)
}

/// A bound on a sample coordinate `p`: `p > b`, `p ≥ b` or `p < b`.
#[derive(Clone, Copy)]
enum Bound {
    Above(f64),
    AtLeast(f64),
    Below(f64),
}

impl Bound {
    #[inline(always)]
    fn holds(self, p: f64) -> bool {
        match self {
            Self::Above(b) => p > b,
            Self::AtLeast(b) => p >= b,
            Self::Below(b) => p < b,
        }
    }

    fn value(self) -> f64 {
        match self {
            Self::Above(b) | Self::AtLeast(b) | Self::Below(b) => b,
        }
    }
}

/// The columns `start..end` of row `at` (width `w ≥ 1`) whose sample coordinates plus `shift`,
/// `p = u + shift` and `q = v + shift`, satisfy both `bounds[0]` and both `bounds[1]`; `(0, 0)`
/// if there are none. `ends` holds `u` and `v` at columns 0 and `W − 1`.
///
/// Each test holds on a run of columns that is a prefix or a suffix of the row (or all or none
/// of it), because the coordinates are monotonic in `x` (see [`interior_span`]; a NaN coordinate
/// fails every test, and it occurs at all columns, or only at column 0 when `a = ±∞`, followed
/// by infinities of one sign). A test's values at the two ends of the row tell which of the four
/// shapes it has; a prefix or suffix is then bounded by [`partition_point`], searching from where
/// the unrounded line crosses the bound.
#[inline(always)]
fn row_run(
    w: usize,
    at: &RowCoords,
    ends: &[[f64; 2]; 2],
    shift: f64,
    bounds: [[Bound; 2]; 2],
) -> (usize, usize) {
    let u = axis_run(w, ends[0], shift, bounds[0], (at.a, at.by + at.tx), |x| {
        at.u(x)
    });
    let v = axis_run(w, ends[1], shift, bounds[1], (at.d, at.ey + at.ty), |x| {
        at.v(x)
    });
    let (start, end) = (u.0.max(v.0), u.1.min(v.1));
    if start < end {
        (start, end)
    } else {
        (0, 0)
    }
}

/// [`row_run`] along one axis: the columns where `coord(x) + shift` satisfies both bounds, as
/// `start..end` (empty if `start ≥ end`). `line` is the coordinate's slope and offset, for the
/// guesses.
#[inline(always)]
fn axis_run(
    w: usize,
    ends: [f64; 2],
    shift: f64,
    bounds: [Bound; 2],
    (slope, offset): (f64, f64),
    coord: impl Fn(f64) -> f64,
) -> (usize, usize) {
    let (mut start, mut end) = (0, w);
    for bound in bounds {
        let holds = |x: usize| bound.holds(coord(x as f64) + shift);
        let guess = || (bound.value() - shift - offset) / slope;
        match (bound.holds(ends[0] + shift), bound.holds(ends[1] + shift)) {
            (true, true) => {}
            (false, false) => return (0, 0),
            // Holds on a suffix: its first column.
            (false, true) => start = start.max(partition_point(1, w - 1, guess(), |x| !holds(x))),
            // Holds on a prefix: its end.
            (true, false) => end = end.min(partition_point(1, w - 1, guess(), holds)),
        }
    }
    (start, end)
}

/// The first `x` in `lo..hi` where `holds` fails, given that it holds on a prefix of `lo..hi`
/// (`hi` if it never fails): the estimate `guess` and its neighbour are tried first, then the
/// side they leave is bisected.
#[inline(always)]
fn partition_point(lo: usize, hi: usize, guess: f64, holds: impl Fn(usize) -> bool) -> usize {
    let (mut lo, mut hi) = (lo, hi.max(lo));
    // The answer lies in [lo, hi]: `holds` is true below lo and false from hi on. The guess
    // (saturating: NaN, ±∞ and far guesses land on lo or hi) and its neighbour narrow it first.
    let g = ((guess + 0.5) as usize).clamp(lo, hi);
    if g < hi && holds(g) {
        lo = g + 1;
        if lo < hi && !holds(lo) {
            return lo;
        }
    } else {
        hi = g;
        if lo < hi && holds(hi - 1) {
            return hi;
        }
    }
    while lo < hi {
        let mid = lo + (hi - lo) / 2;
        if holds(mid) {
            lo = mid + 1;
        } else {
            hi = mid;
        }
    }
    lo
}

/// Pixels of a row computed side by side by the `u8` interior paths.
const LANES: usize = 8;

/// `0.5` rounded down to the previous `f64`, `0.5 − 2⁻⁵⁴`.
const BELOW_HALF: f64 = 0.499_999_999_999_999_94;

/// `u8::from_f64(acc)` for a sum `acc ∈ [0, 255 + 2⁻³⁰]`, as `trunc(acc + (0.5 − 2⁻⁵⁴))`.
///
/// `u8::from_f64` rounds halves up here (`acc ≥ 0`) and saturates at 255, i.e. gives
/// `⌊acc + ½⌋` for `acc ≤ 255` and 255 above. With `s = fl(acc + 0.5 − 2⁻⁵⁴)` and
/// `N = ⌊acc + ½⌋`: if `acc + ½ = N` exactly, `acc + 0.5 − 2⁻⁵⁴ = N − 2⁻⁵⁴` rounds to `N` (for
/// `N ≥ 2` it lies within a quarter ulp of `N`; for `N = 1` it is the tie between `1 − 2⁻⁵³` and
/// the even `1`); otherwise `acc + ½ ≥ N + ulp(acc)` (`acc` and ½ lie on the grid of `ulp(acc)`
/// for `acc ≥ ½`, and `N = 0` below), so `s ≥ N`. And `s < N + 1`: `acc + ½ ≤ N + 1 − ulp(acc)`,
/// whose sum with `−2⁻⁵⁴` stays below `N + 1` minus half an ulp of the result (for `acc < ½`,
/// `s ≤ 1 − 2⁻⁵³` exactly). Plain `acc + 0.5` would fail at `acc = 0.5 − 2⁻⁵⁴` (tested).
/// Above 255, `s < 256` still truncates to 255.
#[inline(always)]
fn round_byte(acc: f64) -> u8 {
    debug_assert!((0.0..=256.0).contains(&acc));
    // SAFETY: `acc + BELOW_HALF` lies in [0, 256], well inside `i32`.
    unsafe { (acc + BELOW_HALF).to_int_unchecked::<i32>() as u8 }
}

/// The interior `u8` output pixels `x0, x0 + 1, …` of one row into `out` (`c` = 1 or 3
/// channels, all taps inside the `W`-wide image `src`).
#[inline(always)]
fn interior_bytes(
    nearest: bool,
    c: usize,
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    match (nearest, c) {
        (false, 1) => interior_blocks::<1, false>(src, w, at, x0, out),
        (false, _) => interior_blocks::<3, false>(src, w, at, x0, out),
        (true, 1) => interior_blocks::<1, true>(src, w, at, x0, out),
        (true, _) => interior_blocks::<3, true>(src, w, at, x0, out),
    }
}

/// [`interior_bytes`] compiled for AVX2 (the same operations, so the same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
fn interior_bytes_avx2(
    nearest: bool,
    c: usize,
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    interior_bytes(nearest, c, src, w, at, x0, out);
}

/// The interior `u8` output pixels `x0, x0 + 1, …` (`C` channels) of one row into `out`, all of
/// whose taps are inside the `W`-wide image `src`: [`Sampler::bilinear_span`] or
/// [`Sampler::nearest_span`] for bytes, [`LANES`] pixels at a time, then one at a time.
#[inline(always)]
fn interior_blocks<const C: usize, const NEAREST: bool>(
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    let stride = w * C;
    let mut blocks = out.chunks_exact_mut(LANES * C);
    let mut x = x0;
    for block in &mut blocks {
        if NEAREST {
            nearest_block::<C, LANES>(src, stride, at, x, block);
        } else {
            bilinear_block::<C, LANES>(src, stride, at, x, block);
        }
        x += LANES;
    }
    for px in blocks.into_remainder().chunks_exact_mut(C) {
        if NEAREST {
            nearest_block::<C, 1>(src, stride, at, x, px);
        } else {
            bilinear_block::<C, 1>(src, stride, at, x, px);
        }
        x += 1;
    }
}

/// `N` bilinear `u8` output pixels from column `x` on (see [`interior_blocks`]).
///
/// The coordinates, fractions, weights and the sum are those of [`Sampler::bilinear_span`],
/// formed in the same order: `acc = 0.0 + w₀·p₀ + w₁·p₁ + w₂·p₂ + w₃·p₃` with `w₀ = wy₀·wx₀`,
/// `w₁ = wy₀·wx₁`, `w₂ = wy₁·wx₀`, `w₃ = wy₁·wx₁`.
#[inline(always)]
fn bilinear_block<const C: usize, const N: usize>(
    src: &[u8],
    stride: usize,
    at: &RowCoords,
    x: usize,
    out: &mut [u8],
) {
    assert!(out.len() == N * C);
    let base = x as f64;
    let mut fx = [0.0; N];
    let mut fy = [0.0; N];
    let mut top = [0_usize; N];
    let (stride_f, c_f) = (stride as f64, C as f64);
    for k in 0..N {
        let (u, v) = at.uv(base + k as f64);
        // SAFETY: 0 ≤ u < W − 1 and 0 ≤ v < H − 1 (the pixel passed `row_run`'s interior
        // tests), so truncation is `floor` and fits `i32`.
        let (i, j) = unsafe { (u.to_int_unchecked::<i32>(), v.to_int_unchecked::<i32>()) };
        let (i, j) = (f64::from(i), f64::from(j));
        fx[k] = u - i;
        fy[k] = v - j;
        // i ≤ W − 2 and j ≤ H − 2, so j · stride + i · C < H · W · C ≤ i32::MAX: exact.
        // SAFETY: a whole number in [0, i32::MAX].
        top[k] = unsafe { (j * stride_f + i * c_f).to_int_unchecked::<i32>() } as u32 as usize;
    }
    // The taps of each channel as (left, right) pairs along the top and bottom rows, the left
    // one in the low byte (for one channel, a pair is two adjacent bytes).
    let mut upper = [[0_u16; N]; C];
    let mut lower = [[0_u16; N]; C];
    for k in 0..N {
        let t = top[k];
        debug_assert!(t + stride + 2 * C <= src.len());
        for ch in 0..C {
            // SAFETY: the taps (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) are inside the
            // image (i ≤ W − 2, j ≤ H − 2), so t + stride + 2C ≤ H · W · C = src.len().
            unsafe {
                upper[ch][k] = u16::from_le_bytes([
                    *src.get_unchecked(t + ch),
                    *src.get_unchecked(t + C + ch),
                ]);
                lower[ch][k] = u16::from_le_bytes([
                    *src.get_unchecked(t + stride + ch),
                    *src.get_unchecked(t + stride + C + ch),
                ]);
            }
        }
    }
    let mut weights = [[0.0; N]; 4];
    for k in 0..N {
        let (wx1, wy1) = (fx[k], fy[k]);
        let (wx0, wy0) = (1.0 - wx1, 1.0 - wy1);
        weights[0][k] = wy0 * wx0;
        weights[1][k] = wy0 * wx1;
        weights[2][k] = wy1 * wx0;
        weights[3][k] = wy1 * wx1;
    }
    for ch in 0..C {
        for k in 0..N {
            let (q0, q1) = (upper[ch][k], lower[ch][k]);
            let [p0, p1, p2, p3] = [q0 & 0xff, q0 >> 8, q1 & 0xff, q1 >> 8].map(f64::from);
            let acc = 0.0
                + weights[0][k] * p0
                + weights[1][k] * p1
                + weights[2][k] * p2
                + weights[3][k] * p3;
            out[k * C + ch] = round_byte(acc);
        }
    }
}

/// `N` nearest-pixel `u8` output pixels from column `x` on (see [`interior_blocks`]): the one
/// tap of weight 1 · 1 summed from 0.0 gives the pixel's value back.
#[inline(always)]
fn nearest_block<const C: usize, const N: usize>(
    src: &[u8],
    stride: usize,
    at: &RowCoords,
    x: usize,
    out: &mut [u8],
) {
    assert!(out.len() == N * C);
    let base = x as f64;
    let mut top = [0_u32; N];
    for (k, top) in top.iter_mut().enumerate() {
        let (u, v) = at.uv(base + k as f64);
        // SAFETY: 0 ≤ u + 0.5 < W and 0 ≤ v + 0.5 < H (the pixel passed `row_run`'s interior
        // tests), so truncation is `floor` and fits `i32`.
        let (i, j) = unsafe {
            (
                (u + 0.5).to_int_unchecked::<i32>(),
                (v + 0.5).to_int_unchecked::<i32>(),
            )
        };
        // i ≤ W − 1 and j ≤ H − 1, so top < H · W · C, which fits `i32`.
        *top = (j as u32) * (stride as u32) + (i as u32) * (C as u32);
    }
    for (k, &t) in top.iter().enumerate() {
        let t = t as usize;
        debug_assert!(t + C <= src.len());
        for ch in 0..C {
            // SAFETY: the pixel (i, j) is inside the image, so t + C ≤ src.len().
            out[k * C + ch] = unsafe { *src.get_unchecked(t + ch) };
        }
    }
}

/// The bilinear sum over four taps with the taps of weight zero skipped, as in [`Sampler::sample`].
///
/// The interior path first forms the sum without skipping. A skipped tap of finite value adds
/// ±0, which leaves the running sum unchanged (it starts at +0 and so is never −0). Only a tap of
/// weight zero holding ±∞ or NaN would change it, and then the sum is NaN: only then is it formed
/// again here.
#[cold]
#[inline(never)]
fn blend_skipping(weights: [f64; 4], p: [f64; 4]) -> f64 {
    let mut acc = 0.0;
    for (weight, value) in weights.into_iter().zip(p) {
        if weight != 0.0 {
            acc += weight * value;
        }
    }
    acc
}

/// `x.floor()`, bit for bit, without the libm call that baseline x86-64 makes for it.
#[inline]
fn floor(x: f64) -> f64 {
    // From 2⁵² on every f64 is a whole number; NaN, ±∞ and ±0 are their own floor.
    const WHOLE: f64 = 4_503_599_627_370_496.0;
    if x.is_nan() || x.abs() >= WHOLE || x == 0.0 {
        return x;
    }
    let t = x as i64 as f64;
    if t > x {
        t - 1.0
    } else {
        t
    }
}

/// The two bilinear taps along an axis of length `n ≥ 1` for the sample coordinate `coord`.
fn axis_taps(coord: f64, n: usize, border: Border) -> [Tap; 2] {
    const NONE: Tap = (None, 0.0);
    let last = n.saturating_sub(1);
    let len = n as f64;
    match border {
        Border::Constant(_) => {
            // Outside (−1, n) both taps are outside; this also catches NaN and ±∞.
            if !(coord > -1.0 && coord < len) {
                return [(None, 1.0), NONE];
            }
            let i0 = floor(coord);
            let f = coord - i0;
            let inside = |i: f64| (i >= 0.0 && i < len).then_some(i as usize);
            [(inside(i0), 1.0 - f), (inside(i0 + 1.0), f)]
        }
        Border::Replicate => {
            if coord.is_nan() {
                return [(Some(0), 1.0), NONE];
            }
            if coord <= 0.0 {
                return [(Some(0), 1.0), NONE];
            }
            if coord >= last as f64 {
                return [(Some(last), 1.0), NONE];
            }
            let i0 = floor(coord);
            let f = coord - i0;
            let i = i0 as usize;
            [(Some(i), 1.0 - f), (Some((i + 1).min(last)), f)]
        }
        Border::Reflect => {
            if coord.is_nan() {
                return [(Some(0), 1.0), NONE];
            }
            if coord.is_infinite() {
                let edge = if coord > 0.0 { last } else { 0 };
                return [(Some(edge), 1.0), NONE];
            }
            // Split into integer and fraction (both exact), then reduce the integer part modulo
            // the reflection's period 2n (exact for integer-valued floats): far-away samples keep
            // exactly the weights they would have near the image.
            let i0 = floor(coord);
            let f = coord - i0;
            let period = 2.0 * len;
            // `rem_euclid` is the identity on [0, 2n); it is only called (fmod) outside.
            let i = if i0 >= 0.0 && i0 < period {
                i0
            } else {
                i0.rem_euclid(period)
            } as usize;
            [(Some(reflect(i, n)), 1.0 - f), (Some(reflect(i + 1, n)), f)]
        }
    }
}

/// `cv2.BORDER_REFLECT` index for `i ∈ [0, 2n]`: `fedcba|abcdefgh|hgfedcb`.
fn reflect(i: usize, n: usize) -> usize {
    let period = n.saturating_mul(2).max(1);
    let p = i % period;
    if p < n {
        p
    } else {
        period - 1 - p
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{s, Array3, Axis};

    const IDENTITY: [[f64; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

    fn translation(tx: f64, ty: f64) -> [[f64; 3]; 2] {
        [[1.0, 0.0, tx], [0.0, 1.0, ty]]
    }

    /// A deterministic pseudo-random image.
    fn pattern<T: Pixel>(h: usize, w: usize, c: usize, scale: f64) -> Array3<T> {
        let mut state = 0x9E37_79B9_7F4A_7C15_u64;
        Array3::from_shape_fn((h, w, c), |_| {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            T::from_f64(((state >> 11) as f64 / (1_u64 << 53) as f64 * scale).floor())
        })
    }

    fn all_borders() -> [Border; 4] {
        [
            Border::Constant(0.0),
            Border::Constant(7.0),
            Border::Replicate,
            Border::Reflect,
        ]
    }

    #[test]
    fn identity_is_exact_for_every_dtype() {
        for border in all_borders() {
            for c in [1, 3] {
                let a = pattern::<u8>(7, 5, c, 256.0);
                assert_eq!(
                    warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                    a
                );
                let a = pattern::<u16>(7, 5, c, 65_536.0);
                assert_eq!(
                    warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                    a
                );
                let a = pattern::<f64>(7, 5, c, 1e6).mapv(|v| v.sqrt() - 123.456);
                assert_eq!(
                    warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                    a
                );
                let a = a.mapv(|v| v as f32);
                assert_eq!(
                    warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                    a
                );
            }
        }
    }

    #[test]
    fn identity_keeps_non_finite_pixels_isolated() {
        let mut a = Array3::from_elem((4, 4, 1), 1.5_f32);
        a[[1, 1, 0]] = f32::NAN;
        a[[2, 2, 0]] = f32::INFINITY;
        let out = warp_affine(
            a.view(),
            &IDENTITY,
            Border::Reflect,
            Interpolation::Bilinear,
        );
        assert!(out[[1, 1, 0]].is_nan());
        assert_eq!(out[[2, 2, 0]], f32::INFINITY);
        assert_eq!(out[[1, 2, 0]], 1.5);
        assert_eq!(out[[2, 1, 0]], 1.5);
    }

    #[test]
    fn integer_translation_is_a_shifted_copy() {
        let a = pattern::<u8>(6, 8, 3, 256.0);
        let (h, w, _) = a.dim();
        for (dx, dy) in [(2_i64, 1_i64), (-3, 2), (0, -4), (5, -1)] {
            // out(x, y) = in(x + dx, y + dy)
            let out = warp_affine(
                a.view(),
                &translation(dx as f64, dy as f64),
                Border::Constant(9.0),
                Interpolation::Bilinear,
            );
            for ((y, x, ch), &v) in out.indexed_iter() {
                let (u, v2) = (x as i64 + dx, y as i64 + dy);
                let expected = if (0..w as i64).contains(&u) && (0..h as i64).contains(&v2) {
                    a[[v2 as usize, u as usize, ch]]
                } else {
                    9
                };
                assert_eq!(v, expected, "shift ({dx}, {dy}) at ({x}, {y}, {ch})");
            }
        }
    }

    #[test]
    fn rotation_by_90_degrees_is_transpose_and_flip() {
        let n = 7;
        let a = pattern::<f32>(n, n, 3, 1000.0);
        // out(x, y) = in(u = y, v = n − 1 − x): a quarter turn about the image centre.
        let m = [[0.0, 1.0, 0.0], [-1.0, 0.0, (n - 1) as f64]];
        let out = warp_affine(
            a.view(),
            &m,
            Border::Constant(-1.0),
            Interpolation::Bilinear,
        );
        let expected = a.view().permuted_axes([1, 0, 2]);
        let expected = expected.slice(s![.., ..;-1, ..]);
        assert_eq!(out, expected);
        // And the inverse quarter turn brings the image back.
        let back = [[0.0, -1.0, (n - 1) as f64], [1.0, 0.0, 0.0]];
        assert_eq!(
            warp_affine(
                out.view(),
                &back,
                Border::Replicate,
                Interpolation::Bilinear
            ),
            a
        );
    }

    #[test]
    fn half_pixel_shift_averages_neighbours() {
        let a = pattern::<f64>(5, 6, 2, 100.0);
        let out = warp_affine(
            a.view(),
            &translation(0.5, 0.0),
            Border::Replicate,
            Interpolation::Bilinear,
        );
        for y in 0..5 {
            for x in 0..5 {
                for ch in 0..2 {
                    let mean = 0.5 * a[[y, x, ch]] + 0.5 * a[[y, x + 1, ch]];
                    assert_eq!(out[[y, x, ch]], mean);
                }
            }
        }
        let out = warp_affine(
            a.view(),
            &translation(0.5, 0.5),
            Border::Replicate,
            Interpolation::Bilinear,
        );
        for y in 0..4 {
            for x in 0..5 {
                let mean = 0.25
                    * (a[[y, x, 1]] + a[[y, x + 1, 1]] + a[[y + 1, x, 1]] + a[[y + 1, x + 1, 1]]);
                assert!((out[[y, x, 1]] - mean).abs() < 1e-12);
            }
        }
        // A quarter-pixel shift weights 3:1.
        let out = warp_affine(
            a.view(),
            &translation(0.0, 0.25),
            Border::Replicate,
            Interpolation::Bilinear,
        );
        let want = 0.75 * a[[2, 3, 0]] + 0.25 * a[[3, 3, 0]];
        assert!((out[[2, 3, 0]] - want).abs() < 1e-12);
    }

    /// `1 × n` image with values 10, 20, …, warped by `out(x) = in(x + shift)`.
    fn row(shift: f64, border: Border) -> Vec<f64> {
        let a = Array3::from_shape_fn((1, 5, 1), |(_, x, _)| 10.0 * (x + 1) as f64);
        warp_affine(
            a.view(),
            &translation(shift, 0.0),
            border,
            Interpolation::Bilinear,
        )
        .iter()
        .copied()
        .collect()
    }

    #[test]
    fn border_modes_on_a_single_row() {
        // Input 10 20 30 40 50.
        assert_eq!(
            row(2.0, Border::Constant(-1.0)),
            [30.0, 40.0, 50.0, -1.0, -1.0]
        );
        assert_eq!(row(2.0, Border::Replicate), [30.0, 40.0, 50.0, 50.0, 50.0]);
        assert_eq!(row(2.0, Border::Reflect), [30.0, 40.0, 50.0, 50.0, 40.0]);
        assert_eq!(
            row(-3.0, Border::Constant(0.0)),
            [0.0, 0.0, 0.0, 10.0, 20.0]
        );
        assert_eq!(row(-3.0, Border::Replicate), [10.0, 10.0, 10.0, 10.0, 20.0]);
        assert_eq!(row(-3.0, Border::Reflect), [30.0, 20.0, 10.0, 10.0, 20.0]);
        // Far away, reflection is periodic with period 2n = 10.
        assert_eq!(row(-13.0, Border::Reflect), row(-3.0, Border::Reflect));
        assert_eq!(row(1e6 + 2.0, Border::Reflect), row(2.0, Border::Reflect));
        // Taps outside take the fill one by one: x = 3 samples u = −0.5 (fill 100, pixel 10).
        assert_eq!(
            row(-3.5, Border::Constant(100.0)),
            [100.0, 100.0, 100.0, 55.0, 15.0]
        );
        assert_eq!(row(-3.5, Border::Replicate), [10.0, 10.0, 10.0, 10.0, 15.0]);
        assert_eq!(row(-3.5, Border::Reflect), [35.0, 25.0, 15.0, 10.0, 15.0]);
        // A vertical half-pixel shift of a single row: the other row is outside / mirrored.
        let a = Array3::from_shape_fn((1, 5, 1), |(_, x, _)| 10.0 * (x + 1) as f64);
        let down = translation(0.0, 0.5);
        let out = warp_affine(
            a.view(),
            &down,
            Border::Constant(0.0),
            Interpolation::Bilinear,
        );
        assert_eq!(
            out.iter().copied().collect::<Vec<_>>(),
            [5.0, 10.0, 15.0, 20.0, 25.0]
        );
        assert_eq!(
            warp_affine(a.view(), &down, Border::Replicate, Interpolation::Bilinear),
            a
        );
        assert_eq!(
            warp_affine(a.view(), &down, Border::Reflect, Interpolation::Bilinear),
            a
        );
    }

    #[test]
    fn border_modes_on_a_single_column() {
        // The same as the row test, transposed: an n × 1 image shifted along y.
        for (shift, border) in [
            (2.0, Border::Constant(-1.0)),
            (2.0, Border::Replicate),
            (-3.5, Border::Reflect),
            (-3.5, Border::Constant(100.0)),
            (1.25, Border::Reflect),
        ] {
            let a = Array3::from_shape_fn((5, 1, 1), |(y, _, _)| 10.0 * (y + 1) as f64);
            let column: Vec<f64> = warp_affine(
                a.view(),
                &translation(0.0, shift),
                border,
                Interpolation::Bilinear,
            )
            .iter()
            .copied()
            .collect();
            assert_eq!(column, row(shift, border), "{border:?} {shift}");
        }
        // A single pixel under Reflect and Replicate is constant everywhere.
        let one = Array3::from_elem((1, 1, 2), 42_u8);
        for border in [Border::Reflect, Border::Replicate] {
            let m = [[0.3, 0.7, -5.25], [1.5, -0.2, 3.75]];
            assert_eq!(
                warp_affine(one.view(), &m, border, Interpolation::Bilinear),
                one
            );
        }
    }

    #[test]
    fn u8_rounds_half_away_from_zero_and_saturates() {
        assert_eq!(u8::from_f64(2.5), 3);
        assert_eq!(u8::from_f64(2.4999), 2);
        assert_eq!(u8::from_f64(254.5), 255);
        assert_eq!(u8::from_f64(300.0), 255);
        assert_eq!(u8::from_f64(-0.4), 0);
        assert_eq!(u8::from_f64(-7.0), 0);
        assert_eq!(u8::from_f64(f64::NAN), 0);
        assert_eq!(u8::from_f64(f64::INFINITY), 255);
        assert_eq!(u16::from_f64(65_535.5), 65_535);
        assert_eq!(u16::from_f64(1.5), 2);
        assert_eq!(u16::from_f64(-1.5), 0);
        assert_eq!(f32::from_f64(1e300), f32::INFINITY);
        // Interpolated values: (1 + 2) / 2 = 1.5 rounds to 2 (OpenCV rounds half to even: 2 too,
        // but (2 + 3) / 2 = 2.5 gives 3 here and 2 in OpenCV).
        let a = Array3::from_shape_vec((1, 3, 1), vec![1_u8, 2, 3]).unwrap();
        let out = warp_affine(
            a.view(),
            &translation(0.5, 0.0),
            Border::Replicate,
            Interpolation::Bilinear,
        );
        assert_eq!(out.iter().copied().collect::<Vec<_>>(), [2, 3, 3]);
        // The fill is converted to the pixel type first.
        let out = warp_affine(
            a.view(),
            &translation(10.0, 0.0),
            Border::Constant(300.0),
            Interpolation::Bilinear,
        );
        assert!(out.iter().all(|&v| v == 255));
        let out = warp_affine(
            a.view(),
            &translation(10.0, 0.0),
            Border::Constant(37.6),
            Interpolation::Bilinear,
        );
        assert!(out.iter().all(|&v| v == 38));
        let out = warp_affine(
            a.view(),
            &translation(-0.5, 0.0),
            Border::Constant(37.6),
            Interpolation::Bilinear,
        );
        assert_eq!(out[[0, 0, 0]], 20); // (38 + 1) / 2 = 19.5
    }

    #[test]
    fn channels_are_independent() {
        let a = pattern::<f64>(6, 7, 3, 255.0);
        let m = [[0.9, -0.2, 1.1], [0.25, 1.05, -0.6]];
        let out = warp_affine(a.view(), &m, Border::Reflect, Interpolation::Bilinear);
        for ch in 0..3 {
            let plane = a.slice(s![.., .., ch..ch + 1]);
            let single = warp_affine(plane, &m, Border::Reflect, Interpolation::Bilinear);
            assert_eq!(single.index_axis(Axis(2), 0), out.index_axis(Axis(2), ch));
        }
    }

    #[test]
    fn strided_views_are_read_correctly() {
        let a = pattern::<u16>(8, 10, 3, 4000.0);
        let view = a.slice(s![..;2, ..;-1, 1..]);
        let m = [[1.0, 0.1, 0.3], [-0.1, 1.0, 0.2]];
        let owned = view.to_owned();
        assert_eq!(
            warp_affine(view, &m, Border::Replicate, Interpolation::Bilinear),
            warp_affine(owned.view(), &m, Border::Replicate, Interpolation::Bilinear)
        );
    }

    #[test]
    fn a_warp_into_a_used_buffer_writes_every_value_and_allocates_nothing() {
        let theta = 0.2_f64;
        let m = [
            [theta.cos(), -theta.sin(), 3.3],
            [theta.sin(), theta.cos(), -2.6],
        ];
        // Below and above the parallel threshold; one, three and four channels.
        for (h, w, c) in [(37, 41, 1), (29, 23, 3), (17, 19, 4), (260, 256, 1)] {
            let a = pattern::<u8>(h, w, c, 256.0);
            for border in all_borders() {
                for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                    let fresh = warp_affine(a.view(), &m, border, interpolation);
                    let mut out = vec![0xa5_u8; h * w * c];
                    let ((), n) = crate::allocations::count(|| {
                        warp_affine_into(a.view(), &m, border, interpolation, &mut out)
                    });
                    assert_eq!(out, fresh.as_slice().unwrap(), "{h}×{w}×{c} {border:?}");
                    if h * w < PARALLEL_THRESHOLD {
                        assert_eq!(n, 0, "{h}×{w}×{c} {border:?} {interpolation:?}");
                    }
                }
            }
        }
        let f = pattern::<f64>(31, 33, 2, 1.0);
        let mut out = vec![f64::NAN; 31 * 33 * 2];
        warp_affine_into(
            f.view(),
            &m,
            Border::Reflect,
            Interpolation::Bilinear,
            &mut out,
        );
        let fresh = warp_affine(f.view(), &m, Border::Reflect, Interpolation::Bilinear);
        assert!(out
            .iter()
            .zip(fresh.iter())
            .all(|(a, b)| a.to_bits() == b.to_bits()));
    }

    #[test]
    fn parallel_and_serial_are_bit_identical() {
        let a = pattern::<f32>(67, 53, 3, 1.0e4);
        let theta = 0.3_f64;
        let m = [
            [theta.cos(), -theta.sin(), 4.7],
            [theta.sin(), theta.cos(), -3.1],
        ];
        for border in all_borders() {
            let serial = warp_affine_with_threshold(
                a.view(),
                &m,
                border,
                Interpolation::Bilinear,
                usize::MAX,
            );
            let parallel =
                warp_affine_with_threshold(a.view(), &m, border, Interpolation::Bilinear, 0);
            let s: Vec<u32> = serial.iter().map(|v| v.to_bits()).collect();
            let p: Vec<u32> = parallel.iter().map(|v| v.to_bits()).collect();
            assert_eq!(s, p);
        }
        // The public entry point on an image above the threshold.
        let big = pattern::<u8>(260, 256, 1, 256.0);
        const { assert!(260 * 256 >= PARALLEL_THRESHOLD) };
        let m = translation(0.5, 0.25);
        assert_eq!(
            warp_affine(big.view(), &m, Border::Reflect, Interpolation::Bilinear),
            warp_affine_with_threshold(
                big.view(),
                &m,
                Border::Reflect,
                Interpolation::Bilinear,
                usize::MAX
            )
        );
    }

    #[test]
    fn empty_images_and_odd_matrices_never_panic() {
        for shape in [(0, 0, 0), (0, 5, 1), (5, 0, 3), (3, 4, 0)] {
            let a = Array3::<u8>::zeros(shape);
            assert_eq!(
                warp_affine(
                    a.view(),
                    &IDENTITY,
                    Border::Reflect,
                    Interpolation::Bilinear
                )
                .dim(),
                shape
            );
        }
        let a = pattern::<u8>(4, 5, 2, 256.0);
        let odd = [
            f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
            1e300,
            -1e300,
            1e-300,
        ];
        for &bad in &odd {
            for k in 0..6 {
                let mut m = [[0.8, 0.1, 0.5], [-0.1, 1.2, 0.25]];
                m[k / 3][k % 3] = bad;
                for border in all_borders() {
                    let out = warp_affine(a.view(), &m, border, Interpolation::Bilinear);
                    assert_eq!(out.dim(), a.dim());
                }
            }
        }
        // NaN coordinates: the fill under Constant, the first pixel otherwise.
        let nan = [[f64::NAN, 0.0, 0.0], [0.0, f64::NAN, 0.0]];
        let out = warp_affine(
            a.view(),
            &nan,
            Border::Constant(5.0),
            Interpolation::Bilinear,
        );
        assert!(out.iter().all(|&v| v == 5));
        let out = warp_affine(a.view(), &nan, Border::Replicate, Interpolation::Bilinear);
        for ((_, _, ch), &v) in out.indexed_iter() {
            assert_eq!(v, a[[0, 0, ch]]);
        }
        // +∞ along x: the last column.
        let inf = [[0.0, 0.0, f64::INFINITY], [0.0, 1.0, 0.0]];
        for border in [Border::Replicate, Border::Reflect] {
            let out = warp_affine(a.view(), &inf, border, Interpolation::Bilinear);
            for ((y, _, ch), &v) in out.indexed_iter() {
                assert_eq!(v, a[[y, 4, ch]]);
            }
        }
        // Non-finite pixels and fills.
        let f = Array3::from_elem((3, 3, 1), f64::NAN);
        let out = warp_affine(
            f.view(),
            &translation(0.5, 0.5),
            Border::Constant(f64::INFINITY),
            Interpolation::Bilinear,
        );
        assert!(out.iter().all(|v| v.is_nan()));
        let f = Array3::from_elem((3, 3, 1), 1.0_f64);
        let out = warp_affine(
            f.view(),
            &translation(5.0, 0.0),
            Border::Constant(f64::NAN),
            Interpolation::Bilinear,
        );
        assert!(out.iter().all(|v| v.is_nan()));
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_matrices_and_sizes_never_panic(
            h in 0..5_usize,
            w in 0..5_usize,
            c in 0..3_usize,
            entries in proptest::array::uniform6(proptest::num::f64::ANY),
            border_kind in 0..3_u8,
            fill in proptest::num::f64::ANY,
        ) {
            let m = [
                [entries[0], entries[1], entries[2]],
                [entries[3], entries[4], entries[5]],
            ];
            let border = match border_kind {
                0 => Border::Constant(fill),
                1 => Border::Replicate,
                _ => Border::Reflect,
            };
            let a = pattern::<u8>(h, w, c, 256.0);
            proptest::prop_assert_eq!(warp_affine(a.view(), &m, border, Interpolation::Bilinear).dim(), (h, w, c));
            let f = pattern::<f32>(h, w, c, 1.0);
            proptest::prop_assert_eq!(warp_affine(f.view(), &m, border, Interpolation::Bilinear).dim(), (h, w, c));
        }

        #[test]
        fn results_stay_within_the_input_range(
            entries in proptest::array::uniform6(-20.0..20.0_f64),
            border_kind in 0..3_u8,
        ) {
            // Bilinear interpolation is a convex combination of taps (and the fill).
            let m = [
                [entries[0], entries[1], entries[2]],
                [entries[3], entries[4], entries[5]],
            ];
            let border = match border_kind {
                0 => Border::Constant(0.0),
                1 => Border::Replicate,
                _ => Border::Reflect,
            };
            let a = pattern::<f64>(5, 6, 2, 100.0);
            let (lo, hi) = a.iter().fold((0.0_f64, 0.0_f64), |(l, h), &v| (l.min(v), h.max(v)));
            for &v in warp_affine(a.view(), &m, border, Interpolation::Bilinear).iter() {
                proptest::prop_assert!(v >= lo - 1e-9 && v <= hi + 1e-9);
            }
        }
    }

    /// One block of `rust/testdata/warp_fixture.txt`.
    struct Block {
        kind: String,
        dtype: String,
        border: String,
        fill: f64,
        shape: (usize, usize, usize),
        values: Vec<f64>,
    }

    fn parse_fixture(text: &str) -> ([[f64; 3]; 2], Vec<Block>) {
        let mut matrix = [[0.0; 3]; 2];
        let mut blocks = Vec::new();
        let mut lines = text
            .lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
        while let Some(line) = lines.next() {
            let words: Vec<&str> = line.split_whitespace().collect();
            match words[0] {
                "matrix" => {
                    for k in 0..6 {
                        matrix[k / 3][k % 3] = words[k + 1].parse().unwrap();
                    }
                }
                "block" => {
                    let dim = |k: usize| words[k].parse::<usize>().unwrap();
                    let shape = (dim(5), dim(6), dim(7));
                    let values: Vec<f64> = lines
                        .next()
                        .unwrap()
                        .split_whitespace()
                        .map(|v| v.parse().unwrap())
                        .collect();
                    assert_eq!(values.len(), shape.0 * shape.1 * shape.2);
                    blocks.push(Block {
                        kind: words[1].to_string(),
                        dtype: words[2].to_string(),
                        border: words[3].to_string(),
                        fill: words[4].parse().unwrap(),
                        shape,
                        values,
                    });
                }
                other => panic!("unexpected fixture line starting with {other}"),
            }
        }
        (matrix, blocks)
    }

    /// Maximum |egocomp − cv2| over all pixels and over the pixels whose sample lies inside the
    /// image (all four taps in range).
    fn compare<T: Pixel>(input: &Block, expected: &Block, matrix: &[[f64; 3]; 2]) -> (f64, f64) {
        let border = match expected.border.as_str() {
            "constant" => Border::Constant(expected.fill),
            "replicate" => Border::Replicate,
            "reflect" => Border::Reflect,
            other => panic!("unknown border {other}"),
        };
        let data: Vec<T> = input.values.iter().map(|&v| T::from_f64(v)).collect();
        let image = Array3::from_shape_vec(input.shape, data).unwrap();
        let out = warp_affine(image.view(), matrix, border, Interpolation::Bilinear);
        let (h, w, c) = input.shape;
        let (mut all, mut interior) = (0.0_f64, 0.0_f64);
        for ((y, x, ch), v) in out.indexed_iter() {
            let want = expected.values[(y * w + x) * c + ch];
            let diff = (v.to_f64() - want).abs();
            all = all.max(diff);
            let u = matrix[0][0] * x as f64 + matrix[0][1] * y as f64 + matrix[0][2];
            let v = matrix[1][0] * x as f64 + matrix[1][1] * y as f64 + matrix[1][2];
            if u >= 0.0 && u <= (w - 1) as f64 && v >= 0.0 && v <= (h - 1) as f64 {
                interior = interior.max(diff);
            }
        }
        (all, interior)
    }

    #[test]
    fn matches_cv2_warp_affine_fixture() {
        let (matrix, blocks) = parse_fixture(include_str!("testdata/warp_fixture.txt"));
        let mut checked = 0;
        let mut input = None;
        for block in &blocks {
            if block.kind == "input" {
                input = Some(block);
                continue;
            }
            let input = input.unwrap();
            let (all, interior) = match block.dtype.as_str() {
                "uint8" => {
                    let (all, interior) = compare::<u8>(input, block, &matrix);
                    // OpenCV rounds half to even, egocomp half away from zero.
                    assert!(
                        interior <= 1.0 && all <= 1.0,
                        "{} {all} {interior}",
                        block.border
                    );
                    (all, interior)
                }
                "float32" => {
                    let (all, interior) = compare::<f32>(input, block, &matrix);
                    // OpenCV 5 interpolates in f32 with exact (unquantised) weights.
                    assert!(
                        interior <= 1e-5 && all <= 1e-5,
                        "{} {all} {interior}",
                        block.border
                    );
                    (all, interior)
                }
                other => panic!("unknown dtype {other}"),
            };
            assert!(all.is_finite() && interior.is_finite());
            checked += 1;
        }
        assert_eq!(checked, 6);
    }

    #[test]
    fn nearest_reads_one_pixel_and_rounds_half_up() {
        let a = Array3::from_shape_fn((1, 4, 1), |(_, x, _)| (10 * x) as u8);
        let near = |tx: f64| {
            warp_affine(
                a.view(),
                &translation(tx, 0.0),
                Border::Constant(0.0),
                Interpolation::Nearest,
            )
        };
        assert_eq!(near(0.4).into_raw_vec_and_offset().0, vec![0, 10, 20, 30]);
        assert_eq!(near(0.5).into_raw_vec_and_offset().0, vec![10, 20, 30, 0]);
        assert_eq!(near(-0.6).into_raw_vec_and_offset().0, vec![0, 0, 10, 20]);
    }
}

/// The interior path and the rewritten helpers against the original per-tap implementation.
#[cfg(test)]
mod fast_path_tests {
    use super::*;
    use ndarray::{s, Array3};

    /// The original implementation of one output pixel, kept verbatim (with `f64::floor`,
    /// `f64::rem_euclid` and `f64::round`) as the reference for bit-identical results.
    fn reference_sample<T: Reference>(
        image: &ArrayView3<T>,
        m: &[[f64; 3]; 2],
        border: Border,
        interpolation: Interpolation,
        (y, x, ch): (usize, usize, usize),
    ) -> T {
        let (h, w, _) = image.dim();
        let fill = match border {
            Border::Constant(v) => T::reference_from_f64(v).to_f64(),
            Border::Replicate | Border::Reflect => 0.0,
        };
        let (xf, yf) = (x as f64, y as f64);
        let [[a, b, tx], [d, e, ty]] = *m;
        let (mut u, mut v) = (a * xf + b * yf + tx, d * xf + e * yf + ty);
        if interpolation == Interpolation::Nearest {
            (u, v) = ((u + 0.5).floor(), (v + 0.5).floor());
        }
        let xs = reference_taps(u, w, border);
        let ys = reference_taps(v, h, border);
        let mut acc = 0.0;
        for &(yi, wy) in &ys {
            for &(xi, wx) in &xs {
                let weight = wy * wx;
                if weight == 0.0 {
                    continue;
                }
                let value = match (yi, xi) {
                    (Some(yi), Some(xi)) => image.get((yi, xi, ch)).map_or(fill, |p| p.to_f64()),
                    _ => fill,
                };
                acc += weight * value;
            }
        }
        T::reference_from_f64(acc)
    }

    fn reference_taps(coord: f64, n: usize, border: Border) -> [Tap; 2] {
        const NONE: Tap = (None, 0.0);
        let last = n.saturating_sub(1);
        let len = n as f64;
        match border {
            Border::Constant(_) => {
                if !(coord > -1.0 && coord < len) {
                    return [(None, 1.0), NONE];
                }
                let i0 = coord.floor();
                let f = coord - i0;
                let inside = |i: f64| (i >= 0.0 && i < len).then_some(i as usize);
                [(inside(i0), 1.0 - f), (inside(i0 + 1.0), f)]
            }
            Border::Replicate => {
                if coord.is_nan() || coord <= 0.0 {
                    return [(Some(0), 1.0), NONE];
                }
                if coord >= last as f64 {
                    return [(Some(last), 1.0), NONE];
                }
                let i0 = coord.floor();
                let f = coord - i0;
                let i = i0 as usize;
                [(Some(i), 1.0 - f), (Some((i + 1).min(last)), f)]
            }
            Border::Reflect => {
                if coord.is_nan() {
                    return [(Some(0), 1.0), NONE];
                }
                if coord.is_infinite() {
                    let edge = if coord > 0.0 { last } else { 0 };
                    return [(Some(edge), 1.0), NONE];
                }
                let i0 = coord.floor();
                let f = coord - i0;
                let i = i0.rem_euclid(2.0 * len) as usize;
                [(Some(reflect(i, n)), 1.0 - f), (Some(reflect(i + 1, n)), f)]
            }
        }
    }

    /// The original conversions, and the bits of a value.
    ///
    /// Every NaN has the same bits here: Rust (like LLVM) leaves the sign and payload of a NaN
    /// result unspecified, and they depend on the operand order the compiler picks for a
    /// commutative `+` or `·` of two NaNs, so they differ between two compilations of the same
    /// sum (the original's NaN bits were no more reproducible).
    trait Reference: Pixel {
        fn reference_from_f64(v: f64) -> Self;
        fn bits(self) -> u64;
    }

    impl Reference for u8 {
        fn reference_from_f64(v: f64) -> Self {
            v.round() as u8
        }
        fn bits(self) -> u64 {
            self.into()
        }
    }

    impl Reference for u16 {
        fn reference_from_f64(v: f64) -> Self {
            v.round() as u16
        }
        fn bits(self) -> u64 {
            self.into()
        }
    }

    impl Reference for f32 {
        fn reference_from_f64(v: f64) -> Self {
            v as f32
        }
        fn bits(self) -> u64 {
            if self.is_nan() {
                u64::MAX
            } else {
                self.to_bits().into()
            }
        }
    }

    impl Reference for f64 {
        fn reference_from_f64(v: f64) -> Self {
            v
        }
        fn bits(self) -> u64 {
            if self.is_nan() {
                u64::MAX
            } else {
                self.to_bits()
            }
        }
    }

    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let x = self.0 ^ (self.0 >> 33);
            x.wrapping_mul(0xFF51_AFD7_ED55_8CCD) ^ (x >> 29)
        }

        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1_u64 << 53) as f64
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }

        /// A matrix whose samples cover the image and its edges: a rotation (sometimes none or a
        /// quarter turn), a scale and a shift, with whole, half and arbitrary entries.
        fn matrix(&mut self, h: usize, w: usize) -> [[f64; 3]; 2] {
            let theta = match self.below(4) {
                0 => 0.0,
                1 => std::f64::consts::FRAC_PI_2 * self.below(4) as f64,
                _ => (self.unit() - 0.5) * 0.6,
            };
            let scale = match self.below(3) {
                0 => 1.0,
                _ => 0.5 + 1.5 * self.unit(),
            };
            let shift = |rng: &mut Self, n: usize| match rng.below(4) {
                0 => (rng.below(2 * n + 3) as f64) - (n as f64 + 1.0),
                1 => (rng.below(4 * n + 6) as f64) / 2.0 - (n as f64 + 1.5),
                _ => (rng.unit() - 0.5) * (n as f64 + 4.0),
            };
            let (s, c) = theta.sin_cos();
            [
                [scale * c, -scale * s, shift(self, w)],
                [scale * s, scale * c, shift(self, h)],
            ]
        }

        /// A pixel value, for float types sometimes ±0, ±∞, NaN or huge.
        fn value<T: Reference>(&mut self, max: f64, special: bool) -> T {
            if special && self.below(12) == 0 {
                let v = [
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    -0.0,
                    f64::MAX,
                    -1e300,
                    1e-310,
                ][self.below(7)];
                return T::reference_from_f64(v);
            }
            let v = self.unit() * max;
            T::reference_from_f64(if special { v - max / 3.0 } else { v.floor() })
        }
    }

    fn borders(rng: &mut Rng) -> [Border; 5] {
        let odd = [f64::NAN, f64::INFINITY, 300.0, -5.5, 1e300][rng.below(5)];
        [
            Border::Constant(0.0),
            Border::Constant(37.6),
            Border::Constant(odd),
            Border::Replicate,
            Border::Reflect,
        ]
    }

    /// Checks `warp_affine` against the reference on random images, matrices and views.
    fn agrees_with_reference<T: Reference>(max: f64, special: bool, seed: u64) {
        let mut rng = Rng(seed);
        for round in 0..60 {
            let (h, w, c) = (1 + rng.below(12), 1 + rng.below(14), 1 + rng.below(3));
            let image = Array3::from_shape_fn((h + 1, w + 2, c), |_| rng.value::<T>(max, special));
            // Every other image is a strided view (a reversed column order).
            let view = if round % 2 == 0 {
                image.slice(s![..h, ..w, ..])
            } else {
                image.slice(s![1.., ..w;-1, ..])
            };
            let (h, w, _) = view.dim();
            for _ in 0..4 {
                let m = rng.matrix(h, w);
                for border in borders(&mut rng) {
                    for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                        let out = warp_affine(view, &m, border, interpolation);
                        for (at, &got) in out.indexed_iter() {
                            let want = reference_sample(&view, &m, border, interpolation, at);
                            assert_eq!(
                                got.bits(),
                                want.bits(),
                                "{m:?} {border:?} {interpolation:?} ({h}, {w}, {c}) at {at:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn interior_and_edges_match_the_per_tap_reference_bit_for_bit() {
        agrees_with_reference::<u8>(256.0, false, 1);
        agrees_with_reference::<u16>(65_536.0, false, 2);
        agrees_with_reference::<f32>(1000.0, false, 3);
        agrees_with_reference::<f32>(1000.0, true, 4);
        agrees_with_reference::<f64>(1e6, false, 5);
        agrees_with_reference::<f64>(1e6, true, 6);
    }

    #[test]
    fn signed_zeros_tiny_and_odd_coefficients_match_the_reference() {
        let mut rng = Rng(7);
        let f = Array3::from_shape_fn((6, 7, 2), |_| rng.value::<f64>(10.0, true));
        let u = Array3::from_shape_fn((6, 7, 2), |_| rng.value::<u8>(256.0, false));
        let n0 = -0.0;
        let matrices = [
            [[n0, n0, n0], [n0, n0, n0]],
            [[1.0, n0, n0], [n0, 1.0, n0]],
            [[n0, 1.0, 2.0], [1.0, n0, n0]],
            [[1e-300, 0.0, 5e-324], [0.0, 1.0, 1e-310]],
            [[1.0, 0.0, 1.0 - 1e-16], [0.0, 1.0, -1e-17]],
            [[1.0, 0.0, 5.0 - 1e-15], [0.0, 1.0, 4.999_999_999]],
            [[-1.0, 0.0, 6.0], [0.0, -1.0, 5.0]],
            [[1e-17, 0.0, 2.5], [0.0, 0.0, 2.5]],
            [[1e300, 0.0, -1e300], [0.0, 1.0, 0.5]],
            [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[1.0, 0.0, f64::INFINITY], [0.0, 1.0, 0.0]],
            [
                [0.999_999_999_999_999_9, 0.0, 0.0],
                [0.0, 1.000_000_000_000_000_2, 0.0],
            ],
        ];
        for m in &matrices {
            for border in borders(&mut rng) {
                for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                    let out = warp_affine(f.view(), m, border, interpolation);
                    for (at, &got) in out.indexed_iter() {
                        let want = reference_sample(&f.view(), m, border, interpolation, at);
                        assert_eq!(got.bits(), want.bits(), "{m:?} {border:?} {at:?}");
                    }
                    let out = warp_affine(u.view(), m, border, interpolation);
                    for (at, &got) in out.indexed_iter() {
                        let want = reference_sample(&u.view(), m, border, interpolation, at);
                        assert_eq!(got, want, "{m:?} {border:?} {at:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn larger_images_match_the_reference_serial_and_parallel() {
        let mut rng = Rng(8);
        let image = Array3::from_shape_fn((37, 150, 1), |_| rng.value::<u8>(256.0, false));
        let floats = Array3::from_shape_fn((37, 150, 3), |_| rng.value::<f32>(100.0, true));
        for _ in 0..6 {
            let m = rng.matrix(37, 150);
            for border in borders(&mut rng) {
                for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                    for threshold in [0, usize::MAX] {
                        let out = warp_affine_with_threshold(
                            image.view(),
                            &m,
                            border,
                            interpolation,
                            threshold,
                        );
                        for (at, &got) in out.indexed_iter() {
                            let want =
                                reference_sample(&image.view(), &m, border, interpolation, at);
                            assert_eq!(got, want, "{m:?} {border:?} {at:?}");
                        }
                        let out = warp_affine_with_threshold(
                            floats.view(),
                            &m,
                            border,
                            interpolation,
                            threshold,
                        );
                        for (at, &got) in out.indexed_iter() {
                            let want =
                                reference_sample(&floats.view(), &m, border, interpolation, at);
                            assert_eq!(got.bits(), want.bits(), "{m:?} {border:?} {at:?}");
                        }
                    }
                }
            }
        }
    }

    /// The `u8` interior paths (portable, and AVX2 where available) and their row runs, on their
    /// own, against the reference and a scan of every column.
    #[test]
    fn byte_interiors_and_runs_match_the_reference() {
        let mut rng = Rng(10);
        for c in [1, 3] {
            let (h, w) = (23, 61);
            let image = Array3::from_shape_fn((h, w, c), |_| rng.value::<u8>(256.0, false));
            let view = image.view();
            let src = image.as_slice().expect("standard layout");
            for round in 0..40 {
                let mut m = rng.matrix(h, w);
                if round % 8 == 0 {
                    // Lines along the pixel grid and through pixel edges and centres.
                    m[0][0] = [1.0, -1.0, 0.5, 2.0][round / 8 % 4];
                    m[0][2] = m[0][2].round() / 2.0;
                }
                for nearest in [false, true] {
                    let interpolation = if nearest {
                        Interpolation::Nearest
                    } else {
                        Interpolation::Bilinear
                    };
                    let sampler = Sampler::new(view, &m, Border::Replicate, interpolation);
                    for y in 0..h {
                        let at = sampler.row_coords(y);
                        let inside = |x: usize| {
                            let (u, v) = at.uv(x as f64);
                            if nearest {
                                let (u, v) = (u + 0.5, v + 0.5);
                                u >= 0.0 && u < w as f64 && v >= 0.0 && v < h as f64
                            } else {
                                u >= 0.0 && u < (w - 1) as f64 && v >= 0.0 && v < (h - 1) as f64
                            }
                        };
                        let columns: Vec<usize> = (0..w).filter(|&x| inside(x)).collect();
                        let scanned = match (columns.first(), columns.last()) {
                            (Some(&a), Some(&b)) => (a, b + 1),
                            _ => (0, 0),
                        };
                        assert_eq!(scanned.1 - scanned.0, columns.len(), "{m:?} {y}");
                        let ends = [
                            [at.u(0.0), at.u((w - 1) as f64)],
                            [at.v(0.0), at.v((w - 1) as f64)],
                        ];
                        let (shift, bounds) = if nearest {
                            (
                                0.5,
                                [
                                    [Bound::AtLeast(0.0), Bound::Below(w as f64)],
                                    [Bound::AtLeast(0.0), Bound::Below(h as f64)],
                                ],
                            )
                        } else {
                            (
                                0.0,
                                [
                                    [Bound::AtLeast(0.0), Bound::Below((w - 1) as f64)],
                                    [Bound::AtLeast(0.0), Bound::Below((h - 1) as f64)],
                                ],
                            )
                        };
                        assert_eq!(row_run(w, &at, &ends, shift, bounds), scanned, "{m:?} {y}");
                        let (start, end) = scanned;
                        let mut portable = vec![0; (end - start) * c];
                        interior_bytes(nearest, c, src, w, &at, start, &mut portable);
                        let mut outputs = vec![portable];
                        #[cfg(target_arch = "x86_64")]
                        if std::arch::is_x86_feature_detected!("avx2") {
                            let mut avx2 = vec![0; (end - start) * c];
                            // SAFETY: the CPU supports AVX2.
                            unsafe {
                                interior_bytes_avx2(nearest, c, src, w, &at, start, &mut avx2)
                            };
                            outputs.push(avx2);
                        }
                        for out in &outputs {
                            for (k, &got) in out.iter().enumerate() {
                                let at = (y, start + k / c, k % c);
                                let want = reference_sample(
                                    &view,
                                    &m,
                                    Border::Replicate,
                                    interpolation,
                                    at,
                                );
                                assert_eq!(got, want, "{m:?} {nearest} {at:?}");
                            }
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn partition_point_takes_any_guess() {
        for n in 0..12 {
            for answer in 0..=n {
                for guess in [
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    -3.0,
                    0.4,
                    5.5,
                    1e300,
                ] {
                    let guesses = (0..=n + 1).map(|g| g as f64).chain([guess]);
                    for g in guesses {
                        assert_eq!(partition_point(0, n, g, |x| x < answer), answer, "{n} {g}");
                    }
                }
            }
        }
    }

    #[test]
    fn byte_rounding_matches_from_f64() {
        let mut rng = Rng(11);
        let mut values = vec![0.0, -0.0, 0.499_999_999_999_999_94, 255.0, 255.000_000_1];
        for k in 0..=511 {
            let half = f64::from(k) / 2.0;
            let mut up = half;
            let mut down = half;
            for _ in 0..4 {
                (up, down) = (up.next_up(), down.next_down());
                values.extend([up, down]);
            }
            values.push(half);
        }
        values.extend((0..100_000).map(|_| rng.unit() * 255.000_001));
        for v in values
            .into_iter()
            .filter(|&v| (0.0..=255.000_001).contains(&v))
        {
            assert_eq!(round_byte(v), u8::from_f64(v), "{v:e}");
            assert_eq!(round_byte(v), v.round() as u8, "{v:e}");
        }
    }

    #[test]
    fn fast_rounding_and_floor_match_std_bit_for_bit() {
        let mut rng = Rng(9);
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            0.499_999_999_999_999_94,
            1.5,
            2.5,
            254.5,
            255.0,
            255.499_999_999_999_97,
            255.5,
            256.0,
            65_534.5,
            65_535.5,
            65_536.0,
            4_294_967_295.5,
            4_294_967_296.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9_007_199_254_740_993.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for k in -600..70_000 {
            let half = f64::from(k) / 2.0;
            values.extend([half, half.next_up(), half.next_down()]);
        }
        values.extend((0..20_000).map(|_| f64::from_bits(rng.next())));
        values.extend((0..20_000).map(|_| (rng.unit() - 0.3) * 70_000.0));
        for &v in &values {
            assert_eq!(u8::from_f64(v), v.round() as u8, "{v:e}");
            assert_eq!(u16::from_f64(v), v.round() as u16, "{v:e}");
            assert_eq!(floor(v).to_bits(), v.floor().to_bits(), "{v:e}");
        }
    }
}
