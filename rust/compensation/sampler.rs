//! The taps of each output pixel and the runs of each output row.

use ndarray::ArrayView3;

use super::kernels::interior_bytes;
use super::{Border, Interpolation, Pixel};

/// One bilinear tap along one axis: the pixel index (`None` = outside, i.e. the fill value) and
/// its weight.
pub(super) type Tap = (Option<usize>, f64);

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
pub(super) struct Sampler<'a, T> {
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
    /// The third row `(g, h, i)` of a homography, whose samples are divided by `g·x + h·y + i`;
    /// `None` for an affine map.
    perspective: Option<[f64; 3]>,
}

impl<'a, T: Pixel> Sampler<'a, T> {
    pub(super) fn new(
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
            perspective: None,
        }
    }

    /// The sampler of the homography whose first two rows are `matrix` and whose third is `row`.
    /// Its rows take the general path's taps, reading interior pixels straight from the buffer.
    pub(super) fn with_perspective(self, row: [f64; 3]) -> Self {
        Self {
            perspective: Some(row),
            ..self
        }
    }

    /// Fills output row `y` (`W · C` values, pixel-major).
    pub(super) fn fill_row(&self, y: usize, row: &mut [T]) {
        let (h, w, c) = self.dim;
        if let Some(third) = self.perspective {
            self.fill_row_perspective(y, third, row);
            return;
        }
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
    pub(super) fn row_coords(&self, y: usize) -> RowCoords {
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

    /// [`Sampler::fill_row`] for a homography with third row `(g, h, i)`: each pixel samples at
    /// `(u, v) · (1 / (g·x + h·y + i))`, a sample behind the camera (a divisor not above 0) at NaN. A
    /// pixel whose taps all lie inside the image reads them straight from the buffer, with the
    /// weights and the sum of the general path, which takes every other pixel.
    fn fill_row_perspective(&self, y: usize, third: [f64; 3], row: &mut [T]) {
        let (h, w, c) = self.dim;
        let (u_end, v_end) = ((w - 1) as f64, (h - 1) as f64);
        let bilinear = self.interpolation == Interpolation::Bilinear && !self.pixels.is_empty();
        let stride = w * c;
        let offsets = [0, c, stride, stride + c];
        for (x, px) in row.chunks_mut(c).enumerate() {
            let (u, v) = self.perspective_uv(x, y, third);
            if bilinear && u >= 0.0 && u < u_end && v >= 0.0 && v < v_end {
                let (i0, j0) = (floor(u), floor(v));
                let (fu, fv) = (u - i0, v - j0);
                let base = j0 as usize * stride + i0 as usize * c;
                // The taps of `blend`: rows outer, columns inner, each weight `wy · wx`.
                let weights = [
                    (1.0 - fv) * (1.0 - fu),
                    (1.0 - fv) * fu,
                    fv * (1.0 - fu),
                    fv * fu,
                ];
                let taps = &self.pixels[base..base + stride + 2 * c];
                for (ch, out) in px.iter_mut().enumerate() {
                    let mut acc = 0.0;
                    for (weight, offset) in weights.into_iter().zip(offsets) {
                        if weight != 0.0 {
                            acc += weight * taps[offset + ch].to_f64();
                        }
                    }
                    *out = T::from_f64(acc);
                }
            } else {
                self.sample_at(u, v, px);
            }
        }
    }

    /// The sample of output pixel `(x, y)` under the homography with third row `third`.
    #[inline]
    fn perspective_uv(&self, x: usize, y: usize, third: [f64; 3]) -> (f64, f64) {
        let (xf, yf) = (x as f64, y as f64);
        let [[a, b, tx], [d, e, ty]] = self.matrix;
        let [g, hh, i] = third;
        let divisor = g * xf + hh * yf + i;
        if divisor > 0.0 {
            let scale = 1.0 / divisor;
            (
                (a * xf + b * yf + tx) * scale,
                (d * xf + e * yf + ty) * scale,
            )
        } else {
            (f64::NAN, f64::NAN)
        }
    }

    /// Writes the `C` channels of output pixel `(x, y)` into `px` (the general path).
    fn sample(&self, x: usize, y: usize, px: &mut [T]) {
        let (xf, yf) = (x as f64, y as f64);
        let [[a, b, tx], [d, e, ty]] = self.matrix;
        self.sample_at(a * xf + b * yf + tx, d * xf + e * yf + ty, px);
    }

    /// Writes the `C` channels of the input's sample at `(u, v)` into `px`, each tap resolved
    /// through the border.
    fn sample_at(&self, mut u: f64, mut v: f64, px: &mut [T]) {
        let (h, w, _) = self.image.dim();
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
///
/// The coefficients are open to the AVX2 kernel, which forms `u` and `v` four columns at a time
/// in the same order as [`RowCoords::u`] and [`RowCoords::v`].
pub(super) struct RowCoords {
    y: usize,
    pub(super) a: f64,
    pub(super) d: f64,
    /// `b · y` and `e · y`.
    pub(super) by: f64,
    pub(super) ey: f64,
    pub(super) tx: f64,
    pub(super) ty: f64,
}

impl RowCoords {
    /// `(u, v) = (a·x + b·y + tx, d·x + e·y + ty)` at column `x`, summed in this order.
    #[inline(always)]
    pub(super) fn uv(&self, x: f64) -> (f64, f64) {
        (self.u(x), self.v(x))
    }

    /// `u = a·x + b·y + tx` at column `x`.
    #[inline(always)]
    pub(super) fn u(&self, x: f64) -> f64 {
        self.a * x + self.by + self.tx
    }

    /// `v = d·x + e·y + ty` at column `x`.
    #[inline(always)]
    pub(super) fn v(&self, x: f64) -> f64 {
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
pub(super) enum Bound {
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
pub(super) fn row_run(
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
pub(super) fn partition_point(
    lo: usize,
    hi: usize,
    guess: f64,
    holds: impl Fn(usize) -> bool,
) -> usize {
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
pub(super) fn floor(x: f64) -> f64 {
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
