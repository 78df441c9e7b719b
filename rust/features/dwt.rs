//! The stage-4 discrete wavelet transform on reusable buffers: the tap plans of the two axes,
//! the two 1-D analysis steps, and the levels of a multi-level transform.

use ndarray::{Array2, CowArray, Ix2};

use super::{Mode, Subbands, Wavelet};

/// The Haar wavelet's decomposition low-pass filter (pywt `Wavelet("haar").dec_lo`).
pub(super) const HAAR_LO: [f64; 2] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
/// The Haar wavelet's decomposition high-pass filter (pywt `Wavelet("haar").dec_hi`).
pub(super) const HAAR_HI: [f64; 2] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
/// Daubechies-2 decomposition low-pass filter (pywt `Wavelet("db2").dec_lo`).
pub(super) const DB2_LO: [f64; 4] = [
    -0.12940952255126037,
    0.2241438680420134,
    0.8365163037378079,
    0.48296291314453416,
];
/// Daubechies-2 decomposition high-pass filter (pywt `Wavelet("db2").dec_hi`).
pub(super) const DB2_HI: [f64; 4] = [
    -0.48296291314453416,
    0.8365163037378079,
    -0.2241438680420134,
    -0.12940952255126037,
];
/// Daubechies-3 decomposition low-pass filter (pywt `Wavelet("db3").dec_lo`).
pub(super) const DB3_LO: [f64; 6] = [
    0.03522629188570953,
    -0.08544127388202666,
    -0.13501102001025458,
    0.45987750211849154,
    0.8068915093110925,
    0.33267055295008263,
];
/// Daubechies-3 decomposition high-pass filter (pywt `Wavelet("db3").dec_hi`).
pub(super) const DB3_HI: [f64; 6] = [
    -0.33267055295008263,
    0.8068915093110925,
    -0.45987750211849154,
    -0.13501102001025458,
    0.08544127388202666,
    0.03522629188570953,
];
/// Daubechies-4 decomposition low-pass filter (pywt `Wavelet("db4").dec_lo`).
pub(super) const DB4_LO: [f64; 8] = [
    -0.010597401785069032,
    0.0328830116668852,
    0.030841381835560764,
    -0.18703481171909309,
    -0.027983769416859854,
    0.6308807679298589,
    0.7148465705529157,
    0.2303778133088965,
];
/// Daubechies-4 decomposition high-pass filter (pywt `Wavelet("db4").dec_hi`).
pub(super) const DB4_HI: [f64; 8] = [
    -0.2303778133088965,
    0.7148465705529157,
    -0.6308807679298589,
    -0.027983769416859854,
    0.18703481171909309,
    0.030841381835560764,
    -0.0328830116668852,
    -0.010597401785069032,
];

/// Where each output sample of one 1-D analysis step reads its input: `taps[o·F + j]` is 1 + the
/// input index multiplied by filter tap `j` for output `o`, or 0 where the extended signal is
/// zero. Built once per axis and step, and shared by the low- and high-pass filters.
#[derive(Clone, Debug, Default)]
struct AxisPlan {
    out_len: usize,
    flen: usize,
    taps: Vec<usize>,
}

impl AxisPlan {
    /// Rebuilds the plan for an input of length `n` and a filter of length `flen` in `mode`, in
    /// place (the taps keep their capacity).
    fn build(&mut self, n: usize, flen: usize, mode: Mode) {
        self.taps.clear();
        if n == 0 || flen == 0 {
            // pywt rejects empty input; an empty axis simply has no coefficients here.
            self.out_len = 0;
            self.flen = flen.max(1);
            return;
        }
        self.flen = flen;
        // Array lengths never exceed isize::MAX, so these conversions are lossless.
        let ni = n as isize;
        let fi = flen as isize;
        match mode {
            Mode::Periodization => {
                let n_even = n + n % 2;
                let ne = n_even as isize;
                self.out_len = n_even / 2;
                self.taps.reserve(self.out_len * flen);
                for o in 0..self.out_len as isize {
                    for j in 0..fi {
                        let k = (2 * o + fi / 2 - j).rem_euclid(ne) as usize;
                        // index n of an odd-length signal is its repeated last sample
                        self.taps.push(k.min(n - 1) + 1);
                    }
                }
            }
            _ => {
                self.out_len = (n + flen - 1) / 2;
                self.taps.reserve(self.out_len * flen);
                for o in 0..self.out_len as isize {
                    for j in 0..fi {
                        let k = extended_index(2 * o + 1 - j, ni, mode);
                        self.taps.push(k.map_or(0, |k| k + 1));
                    }
                }
            }
        }
    }
}

/// The input index that sample `i` of the mode-extended signal of length `n ≥ 1` copies, `None`
/// if it is zero. Symmetric and reflect extensions are periodic index maps, so any `i`, however
/// far outside the signal, is handled (a signal shorter than the filter is mirrored repeatedly,
/// as pywt does).
fn extended_index(i: isize, n: isize, mode: Mode) -> Option<usize> {
    if (0..n).contains(&i) {
        return Some(i as usize);
    }
    let k = match mode {
        Mode::Zero => return None,
        Mode::Constant | Mode::Periodization => i.clamp(0, n - 1),
        Mode::Symmetric => {
            let p = 2 * n;
            let m = i.rem_euclid(p);
            if m < n {
                m
            } else {
                p - 1 - m
            }
        }
        Mode::Reflect => {
            if n == 1 {
                0
            } else {
                let p = 2 * n - 2;
                let m = i.rem_euclid(p);
                if m < n {
                    m
                } else {
                    p - m
                }
            }
        }
    };
    Some(k as usize)
}

/// One analysis step along axis 0 (the rows index) of the row-major `image` with `cols` columns,
/// into `low` and `high` (`plan.out_len × cols` each, refilled in place). Output row `o` starts
/// at 0 and adds filter tap `j` times input row `taps[o·F + j] − 1`, in tap order, skipping the
/// taps where the extended signal is zero.
fn analyse_axis0(
    image: &[f64],
    cols: usize,
    plan: &AxisPlan,
    (lo, hi): (&[f64], &[f64]),
    (low, high): (&mut Vec<f64>, &mut Vec<f64>),
) {
    for out in [&mut *low, &mut *high] {
        out.clear();
        out.resize(plan.out_len * cols, 0.0);
    }
    let width = cols.max(1);
    let outputs = low
        .chunks_exact_mut(width)
        .zip(high.chunks_exact_mut(width));
    for ((lrow, hrow), taps) in outputs.zip(plan.taps.chunks_exact(plan.flen)) {
        for ((&fl, &fh), &tap) in lo.iter().zip(hi).zip(taps) {
            let Some(src) = tap.checked_sub(1) else {
                continue;
            };
            let Some(row) = image.get(src * cols..(src + 1) * cols) else {
                continue;
            };
            for ((l, h), &x) in lrow.iter_mut().zip(hrow.iter_mut()).zip(row) {
                *l += fl * x;
                *h += fh * x;
            }
        }
    }
}

/// One analysis step along axis 1 (the columns index) of the row-major `input` of shape
/// `(rows, cols)`, into `low` and `high` (`rows × plan.out_len` each, refilled in place).
///
/// Each row is copied into `row_buf` behind one zero, which the taps where the extended signal
/// is zero read: a sum that starts at +0.0 is never −0.0, so adding ±0 leaves it as it is, and
/// the result is the same as skipping the tap, without a branch per tap.
fn analyse_axis1(
    input: &[f64],
    (rows, cols): (usize, usize),
    plan: &AxisPlan,
    filters: (&[f64], &[f64]),
    row_buf: &mut Vec<f64>,
    (low, high): (&mut Vec<f64>, &mut Vec<f64>),
) {
    let out_len = plan.out_len;
    for out in [&mut *low, &mut *high] {
        out.clear();
        out.resize(rows * out_len, 0.0);
    }
    row_buf.clear();
    row_buf.resize(cols + 1, 0.0);
    let (taps, flen) = (&plan.taps[..], plan.flen);
    let outputs = low
        .chunks_exact_mut(out_len.max(1))
        .zip(high.chunks_exact_mut(out_len.max(1)));
    for (row, out) in input.chunks_exact(cols.max(1)).zip(outputs) {
        row_buf[1..].copy_from_slice(row);
        // The filter lengths of the four wavelets, unrolled; any other length, as a loop.
        let row = &row_buf[..];
        match flen {
            2 => filter_row::<2>(row, taps, flen, filters, out),
            4 => filter_row::<4>(row, taps, flen, filters, out),
            6 => filter_row::<6>(row, taps, flen, filters, out),
            8 => filter_row::<8>(row, taps, flen, filters, out),
            _ => filter_row::<0>(row, taps, flen, filters, out),
        }
    }
}

/// One row of [`analyse_axis1`] with a filter of length `flen`, into `(low, high)`: output `o`
/// is the sum, in tap order from +0.0, of filter tap j times `row[taps[o·flen + j]]`. `F` is
/// `flen` when it is known at compile time (the loop over the taps is then unrolled), or 0.
fn filter_row<const F: usize>(
    row: &[f64],
    taps: &[usize],
    flen: usize,
    (lo, hi): (&[f64], &[f64]),
    (low, high): (&mut [f64], &mut [f64]),
) {
    let n = if F > 0 { F } else { flen };
    let (lo, hi) = (&lo[..n], &hi[..n]);
    for ((l, h), t) in low.iter_mut().zip(high).zip(taps.chunks_exact(n)) {
        let (mut sl, mut sh) = (0.0, 0.0);
        for j in 0..n {
            let x = row[t[j]];
            sl += lo[j] * x;
            sh += hi[j] * x;
        }
        (*l, *h) = (sl, sh);
    }
}

/// The coefficients of one level of the transform, row-major, all four of shape `dim`.
#[derive(Clone, Debug, Default)]
pub(super) struct Level {
    pub(super) dim: (usize, usize),
    pub(super) approximation: Vec<f64>,
    pub(super) horizontal: Vec<f64>,
    pub(super) vertical: Vec<f64>,
    pub(super) diagonal: Vec<f64>,
}

impl Level {
    /// The approximation and the detail subbands as arrays (the buffers move into them).
    pub(super) fn into_arrays(self) -> (Array2<f64>, Subbands) {
        let Level {
            dim,
            approximation,
            horizontal,
            vertical,
            diagonal,
        } = self;
        let array = |v| Array2::from_shape_vec(dim, v).unwrap_or_else(|_| Array2::zeros(dim));
        (
            array(approximation),
            Subbands {
                horizontal: array(horizontal),
                vertical: array(vertical),
                diagonal: array(diagonal),
            },
        )
    }
}

/// The buffers of one level's step of the transform: the tap plans of the two axes, the axis-0
/// step's outputs and the axis-1 step's row.
#[derive(Clone, Debug, Default)]
struct Step {
    rows: AxisPlan,
    cols: AxisPlan,
    low: Vec<f64>,
    high: Vec<f64>,
    row: Vec<f64>,
}

impl Step {
    /// One level of the transform of the row-major `image` of shape `(rows, cols)`, into `out`:
    /// along axis 0, then along axis 1 of each of the two outputs.
    fn run(
        &mut self,
        image: &[f64],
        (rows, cols): (usize, usize),
        wavelet: Wavelet,
        mode: Mode,
        out: &mut Level,
    ) {
        let filters = (wavelet.dec_lo(), wavelet.dec_hi());
        let flen = filters.0.len();
        self.rows.build(rows, flen, mode);
        self.cols.build(cols, flen, mode);
        analyse_axis0(
            image,
            cols,
            &self.rows,
            filters,
            (&mut self.low, &mut self.high),
        );
        let dim = (self.rows.out_len, cols);
        analyse_axis1(
            &self.low,
            dim,
            &self.cols,
            filters,
            &mut self.row,
            (&mut out.approximation, &mut out.vertical),
        );
        analyse_axis1(
            &self.high,
            dim,
            &self.cols,
            filters,
            &mut self.row,
            (&mut out.horizontal, &mut out.diagonal),
        );
        out.dim = (self.rows.out_len, self.cols.out_len);
    }
}

/// The buffers of a multi-level transform: those of its steps, and each level's coefficients.
/// `levels` only grows, so a shallower transform leaves the deeper levels' buffers for later.
#[derive(Clone, Debug, Default)]
pub(super) struct Dwt {
    step: Step,
    pub(super) levels: Vec<Level>,
}

impl Dwt {
    /// `depth` levels of the transform of the row-major `image` of shape `dim`, each level of
    /// the one before's approximation, without the checks of [`super::wavedec2`]. Returns the levels,
    /// level 1 (the finest) first.
    pub(super) fn run(
        &mut self,
        image: &[f64],
        dim: (usize, usize),
        wavelet: Wavelet,
        mode: Mode,
        depth: usize,
    ) -> &[Level] {
        if self.levels.len() < depth {
            self.levels.resize_with(depth, Level::default);
        }
        for k in 0..depth {
            let (done, rest) = self.levels.split_at_mut(k);
            let (input, dim) = done
                .last()
                .map_or((image, dim), |finer| (&finer.approximation[..], finer.dim));
            self.step.run(input, dim, wavelet, mode, &mut rest[0]);
        }
        &self.levels[..depth]
    }
}

/// The row-major values of `image` and its shape, for [`Dwt::run`].
pub(super) fn row_major<'a>(image: &'a CowArray<'_, f64, Ix2>) -> (&'a [f64], (usize, usize)) {
    (image.as_slice().unwrap_or(&[]), image.dim())
}
