//! Stage 2 of "Type-2 Fuzzy Sets based Ego-Motion Compensation" (section 2.3, Fig. 6): the
//! feature point sets. A level-2 two-dimensional discrete wavelet transform of the segmented
//! depth patch is computed; the significant coefficients of its horizontal, vertical and
//! diagonal detail subbands, mapped back to full-image pixel coordinates, are the feature point
//! sets to which the next stage ([`crate::ellipse`]) fits one ellipse each.
//!
//! The transform reproduces PyWavelets (`pywt.dwt2` / `pywt.wavedec2`) coefficient for
//! coefficient, for the Haar and Daubechies 2–4 wavelets and the signal-extension modes
//! `zero`, `constant`, `symmetric`, `reflect` and `periodization`.
//!
//! Conventions (those of PyWavelets):
//! * one 1-D step of length-`N` input with a length-`F` filter `f` gives, in every mode except
//!   periodization, `⌊(N + F − 1)/2⌋` outputs `out[o] = Σ_j f[j]·x̃[2o + 1 − j]`, where `x̃` is
//!   `x` extended beyond its ends by the mode;
//! * in periodization mode an odd-length input is first extended by repeating its last sample
//!   (giving `N'` = `N` rounded up to even), and `out[o] = Σ_j f[j]·x[(2o + F/2 − j) mod N']`
//!   for `o < N'/2`;
//! * the 2-D transform filters along axis 0 (the row index) first, then along axis 1 (the column
//!   index). The horizontal detail `cH` is high-pass along axis 0 and low-pass along axis 1
//!   (pywt's `'da'`), the vertical detail `cV` is low-pass along axis 0 and high-pass along
//!   axis 1 (`'ad'`), the diagonal detail `cD` is high-pass along both (`'dd'`).
//!
//! Image coordinates are `x` = column, `y` = row, integer values at pixel centres, as in
//! [`crate::ellipse`].

use ndarray::{Array2, ArrayView2, CowArray, Ix2};

use crate::error::{Error, Result};

/// The Haar wavelet's decomposition low-pass filter (pywt `Wavelet("haar").dec_lo`).
const HAAR_LO: [f64; 2] = [
    std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
/// The Haar wavelet's decomposition high-pass filter (pywt `Wavelet("haar").dec_hi`).
const HAAR_HI: [f64; 2] = [
    -std::f64::consts::FRAC_1_SQRT_2,
    std::f64::consts::FRAC_1_SQRT_2,
];
/// Daubechies-2 decomposition low-pass filter (pywt `Wavelet("db2").dec_lo`).
const DB2_LO: [f64; 4] = [
    -0.12940952255126037,
    0.2241438680420134,
    0.8365163037378079,
    0.48296291314453416,
];
/// Daubechies-2 decomposition high-pass filter (pywt `Wavelet("db2").dec_hi`).
const DB2_HI: [f64; 4] = [
    -0.48296291314453416,
    0.8365163037378079,
    -0.2241438680420134,
    -0.12940952255126037,
];
/// Daubechies-3 decomposition low-pass filter (pywt `Wavelet("db3").dec_lo`).
const DB3_LO: [f64; 6] = [
    0.03522629188570953,
    -0.08544127388202666,
    -0.13501102001025458,
    0.45987750211849154,
    0.8068915093110925,
    0.33267055295008263,
];
/// Daubechies-3 decomposition high-pass filter (pywt `Wavelet("db3").dec_hi`).
const DB3_HI: [f64; 6] = [
    -0.33267055295008263,
    0.8068915093110925,
    -0.45987750211849154,
    -0.13501102001025458,
    0.08544127388202666,
    0.03522629188570953,
];
/// Daubechies-4 decomposition low-pass filter (pywt `Wavelet("db4").dec_lo`).
const DB4_LO: [f64; 8] = [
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
const DB4_HI: [f64; 8] = [
    -0.2303778133088965,
    0.7148465705529157,
    -0.6308807679298589,
    -0.027983769416859854,
    0.18703481171909309,
    0.030841381835560764,
    -0.0328830116668852,
    -0.010597401785069032,
];

/// The mother wavelet of the stage-2 wavelet transform (section 2.3 of the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Wavelet {
    /// Haar (= Daubechies 1), filter length 2.
    Haar,
    /// Daubechies 2, filter length 4.
    Db2,
    /// Daubechies 3, filter length 6.
    Db3,
    /// Daubechies 4, filter length 8.
    Db4,
}

impl Wavelet {
    /// The wavelet with PyWavelets name `name`: `"haar"`, `"db1"` (= Haar), `"db2"`, `"db3"`
    /// or `"db4"`; `None` for any other name.
    pub fn from_name(name: &str) -> Option<Wavelet> {
        match name {
            "haar" | "db1" => Some(Wavelet::Haar),
            "db2" => Some(Wavelet::Db2),
            "db3" => Some(Wavelet::Db3),
            "db4" => Some(Wavelet::Db4),
            _ => None,
        }
    }

    /// The PyWavelets name: `"haar"`, `"db2"`, `"db3"` or `"db4"`.
    pub fn name(self) -> &'static str {
        match self {
            Wavelet::Haar => "haar",
            Wavelet::Db2 => "db2",
            Wavelet::Db3 => "db3",
            Wavelet::Db4 => "db4",
        }
    }

    /// The decomposition low-pass filter, exactly `pywt.Wavelet(name).dec_lo`.
    pub fn dec_lo(self) -> &'static [f64] {
        match self {
            Wavelet::Haar => &HAAR_LO,
            Wavelet::Db2 => &DB2_LO,
            Wavelet::Db3 => &DB3_LO,
            Wavelet::Db4 => &DB4_LO,
        }
    }

    /// The decomposition high-pass filter, exactly `pywt.Wavelet(name).dec_hi`.
    pub fn dec_hi(self) -> &'static [f64] {
        match self {
            Wavelet::Haar => &HAAR_HI,
            Wavelet::Db2 => &DB2_HI,
            Wavelet::Db3 => &DB3_HI,
            Wavelet::Db4 => &DB4_HI,
        }
    }
}

/// How the stage-2 wavelet transform extends the signal beyond its ends (the PyWavelets mode).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Mode {
    /// `zero`: zeros outside the signal.
    Zero,
    /// `constant`: the first / last sample repeated.
    Constant,
    /// `symmetric`: half-sample symmetric mirroring, `… x1 x0 | x0 x1 … xN−1 | xN−1 xN−2 …`,
    /// repeated as often as needed (period `2N`).
    Symmetric,
    /// `reflect`: whole-sample symmetric mirroring, `… x2 x1 | x0 x1 … xN−1 | xN−2 …`, repeated
    /// as often as needed (period `2N − 2`). A single sample is repeated (pywt rejects `N = 1`).
    Reflect,
    /// `periodization`: periodic extension with `⌈N/2⌉` outputs per step, an odd-length signal
    /// being first extended by its last sample.
    Periodization,
}

impl Mode {
    /// The mode with PyWavelets name `name`: `"zero"`, `"constant"`, `"symmetric"`, `"reflect"`
    /// or `"periodization"`; `None` for any other name.
    pub fn from_name(name: &str) -> Option<Mode> {
        match name {
            "zero" => Some(Mode::Zero),
            "constant" => Some(Mode::Constant),
            "symmetric" => Some(Mode::Symmetric),
            "reflect" => Some(Mode::Reflect),
            "periodization" => Some(Mode::Periodization),
            _ => None,
        }
    }

    /// The PyWavelets name of the mode.
    pub fn name(self) -> &'static str {
        match self {
            Mode::Zero => "zero",
            Mode::Constant => "constant",
            Mode::Symmetric => "symmetric",
            Mode::Reflect => "reflect",
            Mode::Periodization => "periodization",
        }
    }
}

/// One of the three detail subbands of the stage-2 wavelet transform (Fig. 6 of the paper).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum Subband {
    /// Horizontal detail `cH`: high-pass along the rows index (axis 0), low-pass along the
    /// columns index; responds to horizontal edges.
    Horizontal,
    /// Vertical detail `cV`: low-pass along axis 0, high-pass along axis 1; responds to vertical
    /// edges.
    Vertical,
    /// Diagonal detail `cD`: high-pass along both axes.
    Diagonal,
}

/// The three detail subbands of one level of the stage-2 wavelet transform.
#[derive(Clone, Debug, PartialEq)]
pub struct Subbands {
    /// Horizontal detail coefficients `cH` (pywt key `'da'`).
    pub horizontal: Array2<f64>,
    /// Vertical detail coefficients `cV` (pywt key `'ad'`).
    pub vertical: Array2<f64>,
    /// Diagonal detail coefficients `cD` (pywt key `'dd'`).
    pub diagonal: Array2<f64>,
}

/// A multi-level stage-2 wavelet decomposition, laid out like `pywt.wavedec2`'s result
/// `[cA_n, (cH_n, cV_n, cD_n), …, (cH_1, cV_1, cD_1)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposition {
    /// Approximation coefficients `cA_n` of the deepest level.
    pub approximation: Array2<f64>,
    /// Detail subbands, `details[0]` the COARSEST level `n`, the last entry level 1 (the finest).
    pub details: Vec<Subbands>,
}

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
struct Level {
    dim: (usize, usize),
    approximation: Vec<f64>,
    horizontal: Vec<f64>,
    vertical: Vec<f64>,
    diagonal: Vec<f64>,
}

impl Level {
    /// The approximation and the detail subbands as arrays (the buffers move into them).
    fn into_arrays(self) -> (Array2<f64>, Subbands) {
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
struct Dwt {
    step: Step,
    levels: Vec<Level>,
}

impl Dwt {
    /// `depth` levels of the transform of the row-major `image` of shape `dim`, each level of
    /// the one before's approximation, without the checks of [`wavedec2`]. Returns the levels,
    /// level 1 (the finest) first.
    fn run(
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
fn row_major<'a>(image: &'a CowArray<'_, f64, Ix2>) -> (&'a [f64], (usize, usize)) {
    (image.as_slice().unwrap_or(&[]), image.dim())
}

/// Single-level 2-D discrete wavelet transform of the stage-2 feature extraction, equal to
/// `pywt.dwt2(image, wavelet, mode=mode)`: returns `(cA, Subbands { cH, cV, cD })`.
///
/// Each axis of length `N` gives `⌊(N + F − 1)/2⌋` coefficients (`⌈N/2⌉` in periodization
/// mode). Never panics: an axis of length 0 gives 0 coefficients (pywt raises), and a length-1
/// axis in reflect mode is treated as a repeated sample (pywt raises). Non-finite inputs
/// propagate into the coefficients.
pub fn dwt2(image: ArrayView2<f64>, wavelet: Wavelet, mode: Mode) -> (Array2<f64>, Subbands) {
    let image = image.as_standard_layout();
    let (values, dim) = row_major(&image);
    let mut dwt = Dwt::default();
    dwt.run(values, dim, wavelet, mode, 1);
    dwt.levels
        .into_iter()
        .next()
        .unwrap_or_default()
        .into_arrays()
}

/// The checks of [`wavedec2`] on an image of shape `(rows, cols)`.
fn check_size(level: usize, (rows, cols): (usize, usize)) -> Result<()> {
    if level == 0 {
        return Err(Error::InvalidArgument {
            name: "level",
            expected: "at least 1".to_string(),
            got: level.to_string(),
        });
    }
    let min = u32::try_from(level)
        .ok()
        .and_then(|l| 2usize.checked_pow(l))
        .unwrap_or(usize::MAX);
    if rows < min || cols < min {
        return Err(Error::TooSmall {
            level,
            min,
            rows,
            cols,
        });
    }
    Ok(())
}

/// Multi-level 2-D discrete wavelet decomposition of the stage-2 feature extraction (the paper
/// uses `level = 2`), equal to `pywt.wavedec2(image, wavelet, mode=mode, level=level)`.
///
/// # Errors
/// * [`Error::InvalidArgument`] (`name: "level"`) if `level == 0`;
/// * [`Error::TooSmall`] if the image has fewer than `2^level` rows or columns (`min` saturates
///   at `usize::MAX` for absurd levels).
pub fn wavedec2(
    image: ArrayView2<f64>,
    wavelet: Wavelet,
    level: usize,
    mode: Mode,
) -> Result<Decomposition> {
    check_size(level, image.dim())?;
    let image = image.as_standard_layout();
    let (values, dim) = row_major(&image);
    let mut dwt = Dwt::default();
    dwt.run(values, dim, wavelet, mode, level);
    let mut approximation = Array2::zeros((0, 0));
    let mut details = Vec::with_capacity(level);
    for finer in dwt.levels {
        let (a, d) = finer.into_arrays();
        approximation = a;
        details.push(d);
    }
    details.reverse();
    Ok(Decomposition {
        approximation,
        details,
    })
}

/// One feature point set of stage 2 (Fig. 6 of the paper): the significant coefficients of one
/// detail subband at one level, as points in full-image coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct PointSet {
    /// Decomposition level, 1 = finest.
    pub level: usize,
    /// The subband the points come from.
    pub subband: Subband,
    /// The points `[x, y]` (x = column, y = row) in full-image pixel coordinates, in the
    /// row-major order of the coefficients.
    pub points: Vec<[f64; 2]>,
}

/// Energy centroid `τ_f = Σ_j j·f[j]² / Σ_j f[j]²` of a filter.
fn energy_centroid(f: &[f64]) -> f64 {
    let (mut moment, mut energy) = (0.0, 0.0);
    for (j, &v) in f.iter().enumerate() {
        moment += j as f64 * v * v;
        energy += v * v;
    }
    if energy > 0.0 {
        moment / energy
    } else {
        0.0
    }
}

/// Largest `|c|`; NaN if any coefficient is NaN (like NumPy's `abs(c).max()`), 0 if empty.
fn max_abs(c: &[f64]) -> f64 {
    let (mut max, mut nan) = (0.0_f64, false);
    for &v in c {
        let a = v.abs();
        nan |= a.is_nan();
        // (not f64::max: its NaN rule costs a branch, and NaN is handled apart)
        max = if a > max { a } else { max };
    }
    if nan {
        f64::NAN
    } else {
        max
    }
}

/// Image coordinate (along one axis) of each of `len` level-`level` coefficient indices whose
/// level filter along that axis has energy centroid `tau_f`, into `out` (refilled in place);
/// `offset` is the patch origin.
fn axis_positions(
    out: &mut Vec<f64>,
    len: usize,
    level: usize,
    s: f64,
    tau_f: f64,
    tau_lo: f64,
    offset: f64,
) {
    out.clear();
    out.extend((0..len).map(|o| {
        let mut q = 2.0 * o as f64 + s - tau_f;
        for _ in 1..level {
            q = 2.0 * q + s - tau_lo;
        }
        q + offset
    }));
}

/// The image coordinates of the coefficients of one subband, rows (`ys`) and columns (`xs`).
#[derive(Clone, Debug, Default)]
struct Positions {
    ys: Vec<f64>,
    xs: Vec<f64>,
}

/// Where the coefficients of a decomposition sit in the image, and which are significant: the
/// rule of [`subband_points`] for one wavelet, mode, threshold and patch origin.
struct Placement {
    s: f64,
    tau_lo: f64,
    tau_hi: f64,
    row0: f64,
    col0: f64,
    rel_threshold: f64,
}

impl Placement {
    fn new(wavelet: Wavelet, mode: Mode, rel_threshold: f64, origin: (usize, usize)) -> Placement {
        let lo = wavelet.dec_lo();
        // Output `o` of a step reads x̃[2o + s − j] through tap j (s = 1, or F/2 in
        // periodization). The filter's energy centroid τ is where its response to an edge (or
        // any localised feature) is centred, so a coefficient is placed at input position
        // 2o + s − τ; with this choice the point clouds of every subband of a centred shape
        // centre on that shape instead of being shifted by the filter's (asymmetric, for
        // Daubechies) delay. A coarser level's position is carried to the finer grid through
        // the low-pass step that produced it. This centring is only approximate: decimation
        // makes which coefficients pass the threshold depend on the shape's sub-sampling phase,
        // so a set's mean can be off by a few pixels.
        let s = match mode {
            Mode::Periodization => (lo.len() / 2) as f64,
            _ => 1.0,
        };
        Placement {
            s,
            tau_lo: energy_centroid(lo),
            tau_hi: energy_centroid(wavelet.dec_hi()),
            row0: origin.0 as f64,
            col0: origin.1 as f64,
            rel_threshold,
        }
    }

    /// Appends to `points` the significant coefficients of `subband` at `level`, whose
    /// coefficients are `values`, row-major of shape `(rows, cols)`, in their row-major order;
    /// nothing if `max|c|` is 0 or not finite. `positions` is scratch.
    fn append(
        &self,
        level: usize,
        subband: Subband,
        (values, (rows, cols)): (&[f64], (usize, usize)),
        positions: &mut Positions,
        points: &mut Vec<[f64; 2]>,
    ) {
        let (tau_rows, tau_cols) = match subband {
            Subband::Horizontal => (self.tau_hi, self.tau_lo),
            Subband::Vertical => (self.tau_lo, self.tau_hi),
            Subband::Diagonal => (self.tau_hi, self.tau_hi),
        };
        let max = max_abs(values);
        if max.is_finite() && max > 0.0 {
            let Positions { ys, xs } = positions;
            let (s, tau_lo) = (self.s, self.tau_lo);
            axis_positions(ys, rows, level, s, tau_rows, tau_lo, self.row0);
            axis_positions(xs, cols, level, s, tau_cols, tau_lo, self.col0);
            let cut = self.rel_threshold * max;
            for (row, &y) in values.chunks_exact(cols.max(1)).zip(ys.iter()) {
                for (&v, &x) in row.iter().zip(xs.iter()) {
                    if v.abs() > cut {
                        points.push([x, y]);
                    }
                }
            }
        }
    }
}

/// The feature point sets of stage 2 (section 2.3, Fig. 6 of the paper): for every level and
/// every detail subband of `decomposition` (computed with `wavelet` and `mode` from a patch whose
/// top-left pixel is `origin = (row0, col0)` of the full image), the coefficients with
/// `|c| > rel_threshold · max|c|`, as `[x, y]` full-image coordinates.
///
/// Order: level 1 (finest) first up to the deepest level; within a level Horizontal, Vertical,
/// Diagonal. Within a set, the coefficients' row-major order. A subband whose `max|c|` is 0 or
/// not finite (including any NaN) gives an empty set.
///
/// Coordinates: with `s = F/2` in periodization mode and `s = 1` otherwise (`F` the filter
/// length), and `τ_f` the energy centroid of filter `f`, index `o` of a level-`l` subband along an
/// axis filtered at level `l` by `f` (dec_hi along the high-pass axes of the subband, dec_lo
/// along the others) sits at `q = 2o + s − τ_f` in level-`(l−1)` samples; each further step to a
/// finer level maps `q ← 2q + s − τ_lo`. Then `y = q_rows + row0`, `x = q_cols + col0`.
pub fn subband_points(
    decomposition: &Decomposition,
    wavelet: Wavelet,
    mode: Mode,
    rel_threshold: f64,
    origin: (usize, usize),
) -> Vec<PointSet> {
    let placement = Placement::new(wavelet, mode, rel_threshold, origin);
    let mut positions = Positions::default();
    let levels = decomposition.details.len();
    let mut sets = Vec::with_capacity(3 * levels);
    for (idx, bands) in decomposition.details.iter().enumerate().rev() {
        let level = levels - idx;
        let per_band = [
            (Subband::Horizontal, &bands.horizontal),
            (Subband::Vertical, &bands.vertical),
            (Subband::Diagonal, &bands.diagonal),
        ];
        for (subband, c) in per_band {
            let c = c.as_standard_layout();
            let mut points = Vec::new();
            placement.append(level, subband, row_major(&c), &mut positions, &mut points);
            sets.push(PointSet {
                level,
                subband,
                points,
            });
        }
    }
    sets
}

/// Reusable buffers of stage 2 (the patch, the DWT's intermediate and output arrays, its tap
/// plans, the coefficient positions) for [`object_point_sets_into`], which writes the point sets
/// straight into its caller's vectors.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    patch: Vec<f64>,
    dwt: Dwt,
    positions: Positions,
}

/// The point sets of one object (stage 2 applied to stage 3's output): the DWT of its mask, or of
/// its levels masked to it, over its bounding box grown by `margin` (clipped to the frame).
///
/// With `config.point_sets` `Subband` there is one set per (level, subband), 3·level in all, as in
/// the paper; with `Level` the three subbands of a level form one set (level sets in all), which
/// turns with the object (a single subband selects edges by their orientation in the image, so
/// its ellipse does not). A patch smaller than 2^level pixels in either direction gives empty sets.
pub fn object_point_sets(
    levels: &Array2<u8>,
    labels: &Array2<u32>,
    object: &crate::segmentation::Object,
    config: &crate::config::Config,
) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    object_point_sets_into(
        levels,
        labels,
        object,
        config,
        &mut Scratch::default(),
        &mut out,
    );
    out
}

/// [`object_point_sets`] into `out`, reusing `scratch` and `out`'s vectors: `out` is resized to
/// the number of sets and each set is cleared and refilled (so it keeps its capacity). Once the
/// buffers have grown to the largest object seen, it allocates nothing.
pub fn object_point_sets_into(
    levels: &Array2<u8>,
    labels: &Array2<u32>,
    object: &crate::segmentation::Object,
    config: &crate::config::Config,
    scratch: &mut Scratch,
    out: &mut Vec<Vec<[f64; 2]>>,
) {
    let joint = config.point_sets == crate::config::PointSets::Level;
    let mask = config.feature_input == crate::config::FeatureInput::Mask;
    let (h, w) = levels.dim();
    let [r0, c0, r1, c1] = object.bbox;
    let (r0, c0) = (
        r0.saturating_sub(config.margin),
        c0.saturating_sub(config.margin),
    );
    let (r1, c1) = (
        r1.saturating_add(config.margin).min(h),
        c1.saturating_add(config.margin).min(w),
    );
    let patch = &mut scratch.patch;
    patch.clear();
    for y in r0..r1 {
        patch.extend((c0..c1).map(|x| {
            if labels[[y, x]] != object.label {
                0.0
            } else if mask {
                1.0
            } else {
                f64::from(levels[[y, x]])
            }
        }));
    }
    let n_sets = if joint {
        config.level
    } else {
        3 * config.level
    };
    out.resize_with(n_sets, Vec::new);
    for set in out.iter_mut() {
        set.clear();
    }
    let dim = (r1.saturating_sub(r0), c1.saturating_sub(c0));
    if check_size(config.level, dim).is_err() {
        return;
    }
    let (wavelet, mode) = (config.wavelet, config.mode);
    let placement = Placement::new(wavelet, mode, config.rel_threshold, (r0, c0));
    let decomposition = scratch
        .dwt
        .run(&scratch.patch, dim, wavelet, mode, config.level);
    for (k, bands) in decomposition.iter().enumerate() {
        let per_band = [
            (Subband::Horizontal, &bands.horizontal),
            (Subband::Vertical, &bands.vertical),
            (Subband::Diagonal, &bands.diagonal),
        ];
        for (i, (subband, c)) in per_band.into_iter().enumerate() {
            // (joint: the level's three subbands one after the other, in one set)
            let set = &mut out[if joint { k } else { 3 * k + i }];
            let band = (&c[..], bands.dim);
            placement.append(k + 1, subband, band, &mut scratch.positions, set);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{array, s, Array2};
    use std::collections::HashMap;

    const WAVELETS: [Wavelet; 4] = [Wavelet::Haar, Wavelet::Db2, Wavelet::Db3, Wavelet::Db4];
    const MODES: [Mode; 5] = [
        Mode::Zero,
        Mode::Constant,
        Mode::Symmetric,
        Mode::Reflect,
        Mode::Periodization,
    ];

    fn max_diff(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
        assert_eq!(a.dim(), b.dim(), "shape mismatch");
        a.iter()
            .zip(b)
            .map(|(x, y)| (x - y).abs())
            .fold(0.0, f64::max)
    }

    #[test]
    fn names_round_trip() {
        for w in WAVELETS {
            assert_eq!(Wavelet::from_name(w.name()), Some(w));
        }
        assert_eq!(Wavelet::from_name("db1"), Some(Wavelet::Haar));
        assert_eq!(Wavelet::from_name("db5"), None);
        assert_eq!(Wavelet::from_name("Haar"), None);
        for m in MODES {
            assert_eq!(Mode::from_name(m.name()), Some(m));
        }
        assert_eq!(Mode::from_name("periodic"), None);
    }

    #[test]
    fn filters_equal_pywt_printed_values() {
        // `print(pywt.Wavelet(name).dec_lo, .dec_hi)` with pywt 1.8.0 (repr: shortest round trip)
        let printed: [(&str, &str, &str); 4] = [
            ("haar", "0.7071067811865476 0.7071067811865476", "-0.7071067811865476 0.7071067811865476"),
            (
                "db2",
                "-0.12940952255126037 0.2241438680420134 0.8365163037378079 0.48296291314453416",
                "-0.48296291314453416 0.8365163037378079 -0.2241438680420134 -0.12940952255126037",
            ),
            (
                "db3",
                "0.03522629188570953 -0.08544127388202666 -0.13501102001025458 0.45987750211849154 \
                 0.8068915093110925 0.33267055295008263",
                "-0.33267055295008263 0.8068915093110925 -0.45987750211849154 -0.13501102001025458 \
                 0.08544127388202666 0.03522629188570953",
            ),
            (
                "db4",
                "-0.010597401785069032 0.0328830116668852 0.030841381835560764 -0.18703481171909309 \
                 -0.027983769416859854 0.6308807679298589 0.7148465705529157 0.2303778133088965",
                "-0.2303778133088965 0.7148465705529157 -0.6308807679298589 -0.027983769416859854 \
                 0.18703481171909309 0.030841381835560764 -0.0328830116668852 -0.010597401785069032",
            ),
        ];
        let parse =
            |s: &str| -> Vec<f64> { s.split_whitespace().map(|t| t.parse().unwrap()).collect() };
        for (name, lo, hi) in printed {
            let w = Wavelet::from_name(name).unwrap();
            assert_eq!(w.dec_lo(), parse(lo).as_slice(), "{name} dec_lo");
            assert_eq!(w.dec_hi(), parse(hi).as_slice(), "{name} dec_hi");
        }
    }

    #[test]
    fn haar_2x2_by_hand() {
        // [[a, b], [c, d]]: cA = (a+b+c+d)/2, cH = (a+b−c−d)/2, cV = (a−b+c−d)/2, cD = (a−b−c+d)/2
        let (a, b, c, d) = (1.0, 2.0, 3.0, 4.0);
        let img = array![[a, b], [c, d]];
        for mode in MODES {
            let (ca, det) = dwt2(img.view(), Wavelet::Haar, mode);
            assert!(
                max_diff(&ca, &array![[(a + b + c + d) / 2.0]]) < 1e-15,
                "{mode:?}"
            );
            assert!(max_diff(&det.horizontal, &array![[(a + b - c - d) / 2.0]]) < 1e-15);
            assert!(max_diff(&det.vertical, &array![[(a - b + c - d) / 2.0]]) < 1e-15);
            assert!(max_diff(&det.diagonal, &array![[(a - b - c + d) / 2.0]]) < 1e-15);
        }
    }

    #[test]
    fn haar_4x4_two_levels_by_hand() {
        let img = array![
            [1.0, 2.0, 0.0, 4.0],
            [3.0, 5.0, 1.0, 1.0],
            [0.0, 0.0, 2.0, 7.0],
            [6.0, 1.0, 3.0, 2.0]
        ];
        // Haar on 2×2 blocks, by the formulas of `haar_2x2_by_hand`.
        let block = |m: &Array2<f64>| -> [Array2<f64>; 4] {
            let (r, c) = (m.nrows() / 2, m.ncols() / 2);
            let mut out = [
                Array2::zeros((r, c)),
                Array2::zeros((r, c)),
                Array2::zeros((r, c)),
                Array2::zeros((r, c)),
            ];
            for i in 0..r {
                for j in 0..c {
                    let (a, b) = (m[[2 * i, 2 * j]], m[[2 * i, 2 * j + 1]]);
                    let (c, d) = (m[[2 * i + 1, 2 * j]], m[[2 * i + 1, 2 * j + 1]]);
                    out[0][[i, j]] = (a + b + c + d) / 2.0;
                    out[1][[i, j]] = (a + b - c - d) / 2.0;
                    out[2][[i, j]] = (a - b + c - d) / 2.0;
                    out[3][[i, j]] = (a - b - c + d) / 2.0;
                }
            }
            out
        };
        let [a1, h1, v1, d1] = block(&img);
        let [a2, h2, v2, d2] = block(&a1);
        // pywt.wavedec2(img, 'haar', level=2), printed
        assert_eq!(a2, array![[9.5]]);
        assert_eq!((h2[[0, 0]], v2[[0, 0]], d2[[0, 0]]), (-1.0, -0.5, 3.0));
        assert_eq!(h1, array![[-2.5, 1.0], [-3.5, 2.0]]);
        for mode in MODES {
            let dec = wavedec2(img.view(), Wavelet::Haar, 2, mode).unwrap();
            assert_eq!(dec.details.len(), 2);
            assert!(max_diff(&dec.approximation, &a2) < 1e-14, "{mode:?}");
            for (got, want) in [
                (&dec.details[0], [&h2, &v2, &d2]),
                (&dec.details[1], [&h1, &v1, &d1]),
            ] {
                assert!(max_diff(&got.horizontal, want[0]) < 1e-14);
                assert!(max_diff(&got.vertical, want[1]) < 1e-14);
                assert!(max_diff(&got.diagonal, want[2]) < 1e-14);
            }
        }
    }

    #[test]
    fn output_shapes_for_odd_and_tiny_sizes() {
        // pywt.dwt2(zeros((r, c)), 'db3', mode=m)[0].shape, printed
        let db3 = [
            ((5, 7), (5, 6), (3, 4)),
            ((1, 3), (3, 4), (1, 2)),
            ((2, 9), (3, 7), (1, 5)),
        ];
        for (size, padded, periodized) in db3 {
            for mode in MODES {
                let (ca, det) = dwt2(Array2::zeros(size).view(), Wavelet::Db3, mode);
                let want = if mode == Mode::Periodization {
                    periodized
                } else {
                    padded
                };
                for c in [&ca, &det.horizontal, &det.vertical, &det.diagonal] {
                    assert_eq!(c.dim(), want, "{size:?} {mode:?}");
                }
            }
        }
        for w in WAVELETS {
            let f = w.dec_lo().len();
            for mode in MODES {
                for (r, c) in [(1, 1), (3, 5), (7, 2), (11, 13), (2, 1)] {
                    let (ca, _) = dwt2(Array2::<f64>::ones((r, c)).view(), w, mode);
                    let len = |n: usize| {
                        if mode == Mode::Periodization {
                            n.div_ceil(2)
                        } else {
                            (n + f - 1) / 2
                        }
                    };
                    assert_eq!(ca.dim(), (len(r), len(c)), "{w:?} {mode:?} {r}x{c}");
                }
            }
        }
    }

    #[test]
    fn degenerate_inputs_do_not_panic() {
        for w in WAVELETS {
            for mode in MODES {
                for size in [(0, 0), (0, 5), (4, 0), (1, 1), (1, 9)] {
                    let (ca, det) = dwt2(Array2::<f64>::ones(size).view(), w, mode);
                    if size.0 == 0 || size.1 == 0 {
                        assert!(ca.is_empty() && det.diagonal.is_empty());
                    } else {
                        assert!(ca.iter().all(|v| v.is_finite()));
                    }
                }
                let mut img = Array2::<f64>::zeros((8, 8));
                img[[3, 4]] = f64::NAN;
                img[[5, 1]] = f64::INFINITY;
                let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                let sets = subband_points(&dec, w, mode, 0.1, (0, 0));
                assert_eq!(sets.len(), 6);
                for thr in [f64::NAN, -1.0, 2.0] {
                    let img = Array2::from_shape_fn((8, 8), |(r, c)| (r * c) as f64);
                    let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                    assert_eq!(subband_points(&dec, w, mode, thr, (0, 0)).len(), 6);
                }
            }
        }
        // a constant (here: reflect, single sample) signal has no detail
        let (_, det) = dwt2(
            Array2::<f64>::ones((1, 4)).view(),
            Wavelet::Db2,
            Mode::Reflect,
        );
        assert!(det.vertical.iter().all(|v| v.abs() < 1e-15));
    }

    #[test]
    fn wavedec2_errors() {
        let img = Array2::<f64>::zeros((8, 8));
        assert_eq!(
            wavedec2(img.view(), Wavelet::Haar, 0, Mode::Symmetric),
            Err(Error::InvalidArgument {
                name: "level",
                expected: "at least 1".to_string(),
                got: "0".to_string(),
            })
        );
        let cases = [
            ((3, 3), 2, 4),
            ((4, 3), 2, 4),
            ((3, 8), 2, 4),
            ((0, 8), 1, 2),
            ((1, 1), 1, 2),
            ((8, 8), 4, 16),
        ];
        for ((rows, cols), level, min) in cases {
            let img = Array2::<f64>::zeros((rows, cols));
            assert_eq!(
                wavedec2(img.view(), Wavelet::Db2, level, Mode::Zero),
                Err(Error::TooSmall {
                    level,
                    min,
                    rows,
                    cols
                }),
            );
        }
        for level in [63, 64, 1000, usize::MAX] {
            let res = wavedec2(img.view(), Wavelet::Db4, level, Mode::Periodization);
            assert!(matches!(res, Err(Error::TooSmall { .. })), "level {level}");
        }
        assert_eq!(
            wavedec2(img.view(), Wavelet::Db4, 64, Mode::Zero),
            Err(Error::TooSmall {
                level: 64,
                min: usize::MAX,
                rows: 8,
                cols: 8
            })
        );
        assert!(wavedec2(
            Array2::<f64>::zeros((4, 4)).view(),
            Wavelet::Db4,
            2,
            Mode::Zero
        )
        .is_ok());
    }

    #[test]
    fn non_contiguous_views_match_owned() {
        let img = Array2::from_shape_fn((13, 17), |(r, c)| {
            ((r * 7 + c * 3) % 11) as f64 - 0.3 * c as f64
        });
        let t = img.t();
        let owned = t.to_owned();
        let strided = img.slice(s![..;2, ..;3]);
        for w in WAVELETS {
            for mode in MODES {
                assert_eq!(dwt2(t, w, mode), dwt2(owned.view(), w, mode));
                assert_eq!(
                    dwt2(strided, w, mode),
                    dwt2(strided.to_owned().view(), w, mode)
                );
            }
        }
    }

    // ---------------------------------------------------------------- pywt parity fixture

    /// A whitespace-separated record of `testdata/dwt_fixtures.txt`.
    struct Record<'a> {
        tag: &'a str,
        fields: Vec<&'a str>,
    }

    fn records(text: &str) -> Vec<Record<'_>> {
        text.lines()
            .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
            .map(|l| {
                let mut it = l.split_whitespace();
                let tag = it.next().unwrap();
                Record {
                    tag,
                    fields: it.collect(),
                }
            })
            .collect()
    }

    fn parse_array(rec: &Record<'_>, tag: &str) -> Array2<f64> {
        assert_eq!(rec.tag, tag);
        let r: usize = rec.fields[0].parse().unwrap();
        let c: usize = rec.fields[1].parse().unwrap();
        let v: Vec<f64> = rec.fields[2..].iter().map(|t| t.parse().unwrap()).collect();
        Array2::from_shape_vec((r, c), v).unwrap()
    }

    const FIXTURE: &str = include_str!("testdata/dwt_fixtures.txt");

    #[test]
    fn wavedec2_matches_pywt_fixture() {
        let recs = records(FIXTURE);
        let mut images: HashMap<&str, Array2<f64>> = HashMap::new();
        let mut checked = 0;
        let mut worst = 0.0_f64;
        let mut i = 0;
        while i < recs.len() {
            let rec = &recs[i];
            match rec.tag {
                "image" => {
                    let r: usize = rec.fields[1].parse().unwrap();
                    let c: usize = rec.fields[2].parse().unwrap();
                    let v: Vec<f64> = rec.fields[3..].iter().map(|t| t.parse().unwrap()).collect();
                    images.insert(rec.fields[0], Array2::from_shape_vec((r, c), v).unwrap());
                    i += 1;
                }
                "wavedec" => {
                    let img = &images[rec.fields[0]];
                    let w = Wavelet::from_name(rec.fields[1]).unwrap();
                    let mode = Mode::from_name(rec.fields[2]).unwrap();
                    let level: usize = rec.fields[3].parse().unwrap();
                    let want_a = parse_array(&recs[i + 1], "cA");
                    let mut want_details = Vec::new();
                    for l in 0..level {
                        let base = i + 2 + 3 * l;
                        want_details.push(Subbands {
                            horizontal: parse_array(&recs[base], "cH"),
                            vertical: parse_array(&recs[base + 1], "cV"),
                            diagonal: parse_array(&recs[base + 2], "cD"),
                        });
                    }
                    i += 2 + 3 * level;
                    let ctx = format!(
                        "{} {} {} level {level}",
                        rec.fields[0],
                        w.name(),
                        mode.name()
                    );
                    let got = wavedec2(img.view(), w, level, mode).unwrap();
                    let mut compare =
                        |got: &Decomposition, want_a: &Array2<f64>, want_d: &[Subbands]| {
                            worst = worst.max(max_diff(&got.approximation, want_a));
                            assert_eq!(got.details.len(), want_d.len(), "{ctx}");
                            for (g, w) in got.details.iter().zip(want_d) {
                                worst = worst.max(max_diff(&g.horizontal, &w.horizontal));
                                worst = worst.max(max_diff(&g.vertical, &w.vertical));
                                worst = worst.max(max_diff(&g.diagonal, &w.diagonal));
                            }
                            assert!(worst < 1e-12, "{ctx}: max deviation {worst:e}");
                            checked += 1;
                        };
                    compare(&got, &want_a, &want_details);
                    if level == 2 && i < recs.len() && recs[i].tag == "approx1" {
                        let want_a1 = parse_array(&recs[i], "approx1");
                        i += 1;
                        let got1 = wavedec2(img.view(), w, 1, mode).unwrap();
                        compare(&got1, &want_a1, &want_details[1..]);
                        // and the single-level transform is the same thing
                        let (a, d) = dwt2(img.view(), w, mode);
                        compare(
                            &Decomposition {
                                approximation: a,
                                details: vec![d],
                            },
                            &want_a1,
                            &want_details[1..],
                        );
                    }
                }
                "points" => {
                    i += 1;
                    while i < recs.len() && recs[i].tag == "set" {
                        i += 1;
                    }
                }
                other => panic!("unexpected fixture record {other}"),
            }
        }
        // 4 images × 4 wavelets × 5 modes; 3 of the images at levels 2, 1 and via dwt2
        assert_eq!(checked, 4 * 5 * (3 * 3 + 1), "cases checked");
        eprintln!("pywt parity: {checked} cases, max deviation {worst:e}");
    }

    #[test]
    fn subband_points_match_numpy_reference() {
        let recs = records(FIXTURE);
        let mut images: HashMap<&str, Array2<f64>> = HashMap::new();
        let mut checked = 0;
        let mut i = 0;
        while i < recs.len() {
            let rec = &recs[i];
            i += 1;
            if rec.tag == "image" {
                let r: usize = rec.fields[1].parse().unwrap();
                let c: usize = rec.fields[2].parse().unwrap();
                let v: Vec<f64> = rec.fields[3..].iter().map(|t| t.parse().unwrap()).collect();
                images.insert(rec.fields[0], Array2::from_shape_vec((r, c), v).unwrap());
            }
            if rec.tag != "points" {
                continue;
            }
            let f = &rec.fields;
            let w = Wavelet::from_name(f[1]).unwrap();
            let mode = Mode::from_name(f[2]).unwrap();
            let level: usize = f[3].parse().unwrap();
            let thr: f64 = f[4].parse().unwrap();
            let origin: (usize, usize) = (f[5].parse().unwrap(), f[6].parse().unwrap());
            let nsets: usize = f[7].parse().unwrap();
            let dec = wavedec2(images[f[0]].view(), w, level, mode).unwrap();
            let got = subband_points(&dec, w, mode, thr, origin);
            assert_eq!(got.len(), nsets);
            for set in &got {
                let want = &recs[i];
                i += 1;
                assert_eq!(want.tag, "set");
                assert_eq!(want.fields[0].parse::<usize>().unwrap(), set.level);
                assert_eq!(want.fields[1], format!("{:?}", set.subband));
                let n: usize = want.fields[2].parse().unwrap();
                assert_eq!(
                    set.points.len(),
                    n,
                    "{} {} {:?}",
                    w.name(),
                    mode.name(),
                    set.subband
                );
                let coords: Vec<f64> = want.fields[3..]
                    .iter()
                    .map(|t| t.parse().unwrap())
                    .collect();
                for (p, q) in set.points.iter().zip(coords.chunks_exact(2)) {
                    assert!(
                        (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12,
                        "{p:?} vs {q:?}"
                    );
                }
            }
            checked += 1;
        }
        assert_eq!(checked, 8);
    }

    // ---------------------------------------------------------------- point sets of a disk

    /// A filled disk of radius `r` centred at `(cy, cx)` (pixel centres at integers).
    fn disk(n: usize, cy: f64, cx: f64, r: f64) -> Array2<f64> {
        Array2::from_shape_fn((n, n), |(y, x)| {
            let (dy, dx) = (y as f64 - cy, x as f64 - cx);
            if dy * dy + dx * dx <= r * r {
                1.0
            } else {
                0.0
            }
        })
    }

    fn mean(points: &[[f64; 2]]) -> [f64; 2] {
        let n = points.len() as f64;
        let (sx, sy) = points
            .iter()
            .fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
        [sx / n, sy / n]
    }

    #[test]
    fn haar_disk_point_sets_centre_exactly_on_a_grid_symmetric_disk() {
        // A disk centred at (31.5, 29.5) in the patch is mirror-symmetric under the level-2
        // Haar decimation grid (centres ≡ 1.5 mod 2), so |c| is mirror-symmetric and every set's
        // mean must be the disk centre exactly.
        let (cy, cx) = (31.5, 29.5);
        let img = disk(64, cy, cx, 12.0);
        for mode in [Mode::Symmetric, Mode::Zero, Mode::Periodization] {
            let dec = wavedec2(img.view(), Wavelet::Haar, 2, mode).unwrap();
            for thr in [0.0, 0.1, 0.3] {
                let sets = subband_points(&dec, Wavelet::Haar, mode, thr, (10, 20));
                let order: Vec<(usize, Subband)> =
                    sets.iter().map(|p| (p.level, p.subband)).collect();
                assert_eq!(
                    order,
                    [1, 2]
                        .iter()
                        .flat_map(|&l| [
                            (l, Subband::Horizontal),
                            (l, Subband::Vertical),
                            (l, Subband::Diagonal)
                        ])
                        .collect::<Vec<_>>()
                );
                for set in &sets {
                    assert!(set.points.len() >= 4, "{mode:?} {thr} {:?}", set.subband);
                    let [mx, my] = mean(&set.points);
                    assert!(
                        (mx - (cx + 20.0)).abs() < 1e-9 && (my - (cy + 10.0)).abs() < 1e-9,
                        "{mode:?} thr {thr} level {} {:?}: mean ({mx}, {my})",
                        set.level,
                        set.subband
                    );
                }
            }
        }
    }

    #[test]
    fn origin_shifts_points_exactly() {
        let img = disk(64, 31.3, 29.7, 12.0);
        for w in WAVELETS {
            for mode in MODES {
                let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                let at0 = subband_points(&dec, w, mode, 0.2, (0, 0));
                let at = subband_points(&dec, w, mode, 0.2, (10, 20));
                assert_eq!(at0.len(), 6);
                for (a, b) in at0.iter().zip(&at) {
                    assert_eq!(
                        (a.level, a.subband, a.points.len()),
                        (b.level, b.subband, b.points.len())
                    );
                    assert!(!a.points.is_empty());
                    for (p, q) in a.points.iter().zip(&b.points) {
                        assert_eq!([p[0] + 20.0, p[1] + 10.0], *q);
                    }
                }
            }
        }
    }

    /// The phase criterion: a centred disk's subband ellipses centre on it. For Haar within 0.5 px
    /// (off-centre disks: measured up to 0.72 px);
    /// for the asymmetric Daubechies filters the energy-centroid phase is only approximate and
    /// the measured worst case here is 2.4 px (db3, r = 12), so 3 px is asserted. (The mean of a set's points
    /// is a worse centre than its ellipse: decimation makes which edge coefficients pass the
    /// threshold depend on the disk's sub-sample position.)
    #[test]
    fn disk_subband_ellipses_centre_on_the_disk() {
        // Centred disks (the criterion), then off-centre ones.
        let cases = [
            (31.5, 31.5, 10.0, true),
            (31.5, 31.5, 16.0, true),
            (31.5, 31.5, 12.5, true),
            (32.0, 32.0, 12.0, false),
            (32.0, 30.0, 12.0, false),
            (31.3, 29.7, 12.0, false),
            (31.5, 32.5, 16.0, false),
        ];
        for (cy, cx, r, centred) in cases {
            let img = disk(64, cy, cx, r);
            for w in WAVELETS {
                let bound = if w == Wavelet::Haar && centred {
                    0.5
                } else {
                    3.0
                };
                for mode in [Mode::Symmetric, Mode::Zero, Mode::Periodization] {
                    let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                    for set in subband_points(&dec, w, mode, 0.1, (10, 20)) {
                        let e = crate::ellipse::fit_ellipse(&set.points).unwrap();
                        let off = (e.centre[0] - (cx + 20.0)).hypot(e.centre[1] - (cy + 10.0));
                        assert!(
                            off <= bound,
                            "{} {} L{} {:?} disk ({cx}, {cy}) r {r}: off by {off:.2} px",
                            w.name(),
                            mode.name(),
                            set.level,
                            set.subband
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn all_zero_image_gives_empty_point_sets() {
        for w in WAVELETS {
            for mode in MODES {
                let img = Array2::<f64>::zeros((9, 12));
                let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                let sets = subband_points(&dec, w, mode, 0.1, (3, 4));
                assert_eq!(sets.len(), 6);
                assert!(sets.iter().all(|s| s.points.is_empty()));
                // a constant image has zero detail too (up to rounding, which is not 0 for
                // Daubechies filters), and an empty decomposition has no sets
                let empty = Decomposition {
                    approximation: Array2::zeros((0, 0)),
                    details: vec![],
                };
                assert!(subband_points(&empty, w, mode, 0.1, (0, 0)).is_empty());
            }
        }
    }

    // ---------------------------------------------------------------- property tests

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        /// Test-only inverse of one periodization analysis step of an even-length signal: the
        /// transpose of `out[o] = Σ_j f[j]·x[(2o + F/2 − j) mod N]`, which for an orthogonal
        /// wavelet is its inverse.
        fn idwt1_periodization(a: &[f64], d: &[f64], w: Wavelet) -> Vec<f64> {
            let (lo, hi) = (w.dec_lo(), w.dec_hi());
            let n = 2 * a.len();
            let mut x = vec![0.0; n];
            for (o, (&ao, &d_o)) in a.iter().zip(d).enumerate() {
                for (j, (&fl, &fh)) in lo.iter().zip(hi).enumerate() {
                    let k = (2 * o as isize + (lo.len() / 2) as isize - j as isize)
                        .rem_euclid(n as isize) as usize;
                    x[k] += fl * ao + fh * d_o;
                }
            }
            x
        }

        /// Inverse of `dwt2(·, w, Mode::Periodization)` for even sizes: undoes the axis-1 step
        /// (aa, ad → low0; da, dd → high0), then the axis-0 step (low0, high0 → image).
        fn idwt2_periodization(ca: &Array2<f64>, det: &Subbands, w: Wavelet) -> Array2<f64> {
            let (half_rows, half_cols) = ca.dim();
            let axis1 = |a: &Array2<f64>, d: &Array2<f64>| {
                let mut out = Array2::<f64>::zeros((half_rows, 2 * half_cols));
                for r in 0..half_rows {
                    let ar: Vec<f64> = a.row(r).to_vec();
                    let dr: Vec<f64> = d.row(r).to_vec();
                    for (c, v) in idwt1_periodization(&ar, &dr, w).into_iter().enumerate() {
                        out[[r, c]] = v;
                    }
                }
                out
            };
            // horizontal = high-pass along axis 0 / low-pass along axis 1 ('da'), vertical = 'ad'
            let low0 = axis1(ca, &det.vertical);
            let high0 = axis1(&det.horizontal, &det.diagonal);
            let mut out = Array2::<f64>::zeros((2 * half_rows, 2 * half_cols));
            for c in 0..2 * half_cols {
                let lc: Vec<f64> = low0.column(c).to_vec();
                let hc: Vec<f64> = high0.column(c).to_vec();
                for (r, v) in idwt1_periodization(&lc, &hc, w).into_iter().enumerate() {
                    out[[r, c]] = v;
                }
            }
            out
        }

        fn wavelet() -> impl Strategy<Value = Wavelet> {
            prop::sample::select(WAVELETS.to_vec())
        }

        fn mode() -> impl Strategy<Value = Mode> {
            prop::sample::select(MODES.to_vec())
        }

        /// An image of `rows × cols` values from `values`.
        fn image_of(
            rows: impl Strategy<Value = usize>,
            cols: impl Strategy<Value = usize>,
            values: impl Strategy<Value = f64> + Clone,
        ) -> impl Strategy<Value = Array2<f64>> {
            (rows, cols).prop_flat_map(move |(r, c)| {
                prop::collection::vec(values.clone(), r * c)
                    .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
            })
        }

        /// Random even-sized images, sides 2..=24, values in −1e3..1e3.
        fn even_image() -> impl Strategy<Value = Array2<f64>> {
            image_of(
                (1usize..=12).prop_map(|k| 2 * k),
                (1usize..=12).prop_map(|k| 2 * k),
                -1e3..1e3f64,
            )
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn periodization_dwt2_round_trips(img in even_image(), w in wavelet()) {
                let (ca, det) = dwt2(img.view(), w, Mode::Periodization);
                let back = idwt2_periodization(&ca, &det, w);
                prop_assert_eq!(back.dim(), img.dim());
                let err = max_diff(&back, &img);
                prop_assert!(err <= 1e-9, "{:?} {:?}: max error {:e}", w, img.dim(), err);
            }

            #[test]
            fn periodization_dwt2_preserves_energy(img in even_image(), w in wavelet()) {
                let (ca, det) = dwt2(img.view(), w, Mode::Periodization);
                let sq = |a: &Array2<f64>| a.iter().map(|v| v * v).sum::<f64>();
                let before = sq(&img);
                let after =
                    sq(&ca) + sq(&det.horizontal) + sq(&det.vertical) + sq(&det.diagonal);
                prop_assert!(
                    (before - after).abs() <= 1e-12 * before.max(1.0),
                    "{:?} {:?}: Σx² = {} but Σc² = {}", w, img.dim(), before, after
                );
            }

            #[test]
            fn origin_shifts_points_by_exactly_the_origin(
                (level, img) in (1usize..=3).prop_flat_map(|level| {
                    let min = 1usize << level;
                    (Just(level), image_of(min..=20, min..=20, -10.0..10.0f64))
                }),
                w in wavelet(),
                mode in mode(),
                thr in 0.0..1.0f64,
                origin in (0usize..1000, 0usize..1000),
            ) {
                let dec = wavedec2(img.view(), w, level, mode).unwrap();
                let at0 = subband_points(&dec, w, mode, thr, (0, 0));
                let at = subband_points(&dec, w, mode, thr, origin);
                prop_assert_eq!(at0.len(), at.len());
                let (r, c) = (origin.0 as f64, origin.1 as f64);
                for (a, b) in at0.iter().zip(&at) {
                    prop_assert_eq!((a.level, a.subband), (b.level, b.subband));
                    let shifted: Vec<[f64; 2]> =
                        a.points.iter().map(|p| [p[0] + c, p[1] + r]).collect();
                    prop_assert_eq!(&shifted, &b.points);
                }
            }

            #[test]
            fn wavedec2_never_panics_on_small_shapes(
                img in image_of(0usize..12, 0usize..12, any::<f64>()),
                level in 0usize..=4,
                w in wavelet(),
                mode in mode(),
            ) {
                let (rows, cols) = img.dim();
                let min = 1usize << level;
                match wavedec2(img.view(), w, level, mode) {
                    Ok(dec) => {
                        prop_assert!(level >= 1 && rows >= min && cols >= min);
                        prop_assert_eq!(dec.details.len(), level);
                    }
                    Err(Error::InvalidArgument { name: "level", .. }) => {
                        prop_assert_eq!(level, 0)
                    }
                    Err(e) => prop_assert_eq!(
                        e,
                        Error::TooSmall { level, min, rows, cols }
                    ),
                }
            }
        }
    }

    // ---------------------------------------------------------------- the oracle

    /// The stage-2 code before its buffers moved into [`Scratch`], verbatim but for the helpers the
    /// change left as they were: the oracle that the buffer-reusing code (and the wrappers over
    /// it) must match bit for bit.
    mod oracle {
        // The helpers the change left as they were.
        use super::super::{energy_centroid, extended_index};
        use super::super::{Decomposition, Mode, PointSet, Subband, Subbands, Wavelet};
        use crate::error::{Error, Result};
        use ndarray::{Array2, ArrayView2, Zip};

        /// Where each output sample of one 1-D analysis step reads its input: `taps[o·F + j]` is the
        /// input index multiplied by filter tap `j` for output `o`, `None` where the extended signal is
        /// zero. Built once per axis and shared by the low- and high-pass filters.
        struct AxisPlan {
            out_len: usize,
            flen: usize,
            taps: Vec<Option<usize>>,
        }

        impl AxisPlan {
            fn new(n: usize, flen: usize, mode: Mode) -> AxisPlan {
                if n == 0 || flen == 0 {
                    // pywt rejects empty input; an empty axis simply has no coefficients here.
                    return AxisPlan {
                        out_len: 0,
                        flen: flen.max(1),
                        taps: Vec::new(),
                    };
                }
                // Array lengths never exceed isize::MAX, so these conversions are lossless.
                let ni = n as isize;
                let fi = flen as isize;
                let (out_len, taps) = match mode {
                    Mode::Periodization => {
                        let n_even = n + n % 2;
                        let ne = n_even as isize;
                        let out_len = n_even / 2;
                        let mut taps = Vec::with_capacity(out_len * flen);
                        for o in 0..out_len as isize {
                            for j in 0..fi {
                                let k = (2 * o + fi / 2 - j).rem_euclid(ne) as usize;
                                // index n of an odd-length signal is its repeated last sample
                                taps.push(Some(k.min(n - 1)));
                            }
                        }
                        (out_len, taps)
                    }
                    _ => {
                        let out_len = (n + flen - 1) / 2;
                        let mut taps = Vec::with_capacity(out_len * flen);
                        for o in 0..out_len as isize {
                            for j in 0..fi {
                                taps.push(extended_index(2 * o + 1 - j, ni, mode));
                            }
                        }
                        (out_len, taps)
                    }
                };
                AxisPlan {
                    out_len,
                    flen,
                    taps,
                }
            }

            /// The taps of output `o`, an empty slice past the end.
            fn taps_of(&self, o: usize) -> &[Option<usize>] {
                let start = o.saturating_mul(self.flen);
                self.taps
                    .get(start..start.saturating_add(self.flen))
                    .unwrap_or(&[])
            }
        }

        /// One analysis step along axis 0 (the rows index): returns the low- and high-pass outputs.
        fn analyse_axis0(
            image: ArrayView2<f64>,
            plan: &AxisPlan,
            lo: &[f64],
            hi: &[f64],
        ) -> (Array2<f64>, Array2<f64>) {
            let cols = image.ncols();
            let mut low = Array2::<f64>::zeros((plan.out_len, cols));
            let mut high = Array2::<f64>::zeros((plan.out_len, cols));
            for (o, (mut lrow, mut hrow)) in
                low.rows_mut().into_iter().zip(high.rows_mut()).enumerate()
            {
                for ((&fl, &fh), tap) in lo.iter().zip(hi).zip(plan.taps_of(o)) {
                    let Some(src) = *tap else { continue };
                    if src >= image.nrows() {
                        continue;
                    }
                    Zip::from(&mut lrow)
                        .and(&mut hrow)
                        .and(image.row(src))
                        .for_each(|l, h, &x| {
                            *l += fl * x;
                            *h += fh * x;
                        });
                }
            }
            (low, high)
        }

        /// One analysis step along axis 1 (the columns index): returns the low- and high-pass outputs.
        ///
        /// Each row is copied behind one zero, and a tap where the extended signal is zero reads that
        /// zero: a sum that starts at +0.0 is never −0.0, so adding ±0 leaves it as it is, and the
        /// result is the same as skipping the tap, without a branch per tap.
        fn analyse_axis1(
            input: &Array2<f64>,
            plan: &AxisPlan,
            lo: &[f64],
            hi: &[f64],
        ) -> (Array2<f64>, Array2<f64>) {
            let (rows, cols) = input.dim();
            let out_len = plan.out_len;
            let mut low = vec![0.0; rows * out_len];
            let mut high = vec![0.0; rows * out_len];
            // Index into `row_buf` of each tap: the input index + 1, or 0 (the zero) where there is none.
            let taps: Vec<usize> = plan
                .taps
                .iter()
                .map(|t| t.filter(|&src| src < cols).map_or(0, |src| src + 1))
                .collect();
            let flen = plan.flen;
            let mut row_buf = vec![0.0; cols + 1];
            let outputs = low
                .chunks_exact_mut(out_len.max(1))
                .zip(high.chunks_exact_mut(out_len.max(1)));
            for (row, out) in input.rows().into_iter().zip(outputs) {
                for (b, &x) in row_buf[1..].iter_mut().zip(row.iter()) {
                    *b = x;
                }
                // The filter lengths of the four wavelets, unrolled; any other length, as a loop.
                let (row, filters) = (&row_buf[..], (lo, hi));
                match flen {
                    2 => filter_row::<2>(row, &taps, flen, filters, out),
                    4 => filter_row::<4>(row, &taps, flen, filters, out),
                    6 => filter_row::<6>(row, &taps, flen, filters, out),
                    8 => filter_row::<8>(row, &taps, flen, filters, out),
                    _ => filter_row::<0>(row, &taps, flen, filters, out),
                }
            }
            let shape = (rows, out_len);
            (
                Array2::from_shape_vec(shape, low).unwrap_or_else(|_| Array2::zeros(shape)),
                Array2::from_shape_vec(shape, high).unwrap_or_else(|_| Array2::zeros(shape)),
            )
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

        /// Single-level 2-D discrete wavelet transform of the stage-2 feature extraction, equal to
        /// `pywt.dwt2(image, wavelet, mode=mode)`: returns `(cA, Subbands { cH, cV, cD })`.
        ///
        /// Each axis of length `N` gives `⌊(N + F − 1)/2⌋` coefficients (`⌈N/2⌉` in periodization
        /// mode). Never panics: an axis of length 0 gives 0 coefficients (pywt raises), and a length-1
        /// axis in reflect mode is treated as a repeated sample (pywt raises). Non-finite inputs
        /// propagate into the coefficients.
        pub fn dwt2(
            image: ArrayView2<f64>,
            wavelet: Wavelet,
            mode: Mode,
        ) -> (Array2<f64>, Subbands) {
            let lo = wavelet.dec_lo();
            let hi = wavelet.dec_hi();
            let (rows, cols) = image.dim();
            let row_plan = AxisPlan::new(rows, lo.len(), mode);
            let col_plan = AxisPlan::new(cols, lo.len(), mode);
            let (low0, high0) = analyse_axis0(image, &row_plan, lo, hi);
            let (aa, ad) = analyse_axis1(&low0, &col_plan, lo, hi);
            let (da, dd) = analyse_axis1(&high0, &col_plan, lo, hi);
            (
                aa,
                Subbands {
                    horizontal: da,
                    vertical: ad,
                    diagonal: dd,
                },
            )
        }

        /// Multi-level 2-D discrete wavelet decomposition of the stage-2 feature extraction (the paper
        /// uses `level = 2`), equal to `pywt.wavedec2(image, wavelet, mode=mode, level=level)`.
        ///
        /// # Errors
        /// * [`Error::InvalidArgument`] (`name: "level"`) if `level == 0`;
        /// * [`Error::TooSmall`] if the image has fewer than `2^level` rows or columns (`min` saturates
        ///   at `usize::MAX` for absurd levels).
        pub fn wavedec2(
            image: ArrayView2<f64>,
            wavelet: Wavelet,
            level: usize,
            mode: Mode,
        ) -> Result<Decomposition> {
            if level == 0 {
                return Err(Error::InvalidArgument {
                    name: "level",
                    expected: "at least 1".to_string(),
                    got: level.to_string(),
                });
            }
            let min = u32::try_from(level)
                .ok()
                .and_then(|l| 2usize.checked_pow(l))
                .unwrap_or(usize::MAX);
            let (rows, cols) = image.dim();
            if rows < min || cols < min {
                return Err(Error::TooSmall {
                    level,
                    min,
                    rows,
                    cols,
                });
            }
            let mut details = Vec::with_capacity(level);
            let (mut approximation, finest) = dwt2(image, wavelet, mode);
            details.push(finest);
            for _ in 1..level {
                let (a, d) = dwt2(approximation.view(), wavelet, mode);
                approximation = a;
                details.push(d);
            }
            details.reverse();
            Ok(Decomposition {
                approximation,
                details,
            })
        }

        /// Largest `|c|`; NaN if any coefficient is NaN (like NumPy's `abs(c).max()`), 0 if empty.
        fn max_abs(c: &Array2<f64>) -> f64 {
            let c = c.as_standard_layout();
            let (mut max, mut nan) = (0.0_f64, false);
            for &v in c.as_slice().unwrap_or(&[]) {
                let a = v.abs();
                nan |= a.is_nan();
                // (not f64::max: its NaN rule costs a branch, and NaN is handled apart)
                max = if a > max { a } else { max };
            }
            if nan {
                f64::NAN
            } else {
                max
            }
        }

        /// Image coordinate (along one axis) of each of `len` level-`level` coefficient indices whose
        /// level filter along that axis has energy centroid `tau_f`; `offset` is the patch origin.
        fn axis_positions(
            len: usize,
            level: usize,
            s: f64,
            tau_f: f64,
            tau_lo: f64,
            offset: f64,
        ) -> Vec<f64> {
            (0..len)
                .map(|o| {
                    let mut q = 2.0 * o as f64 + s - tau_f;
                    for _ in 1..level {
                        q = 2.0 * q + s - tau_lo;
                    }
                    q + offset
                })
                .collect()
        }

        /// The feature point sets of stage 2 (section 2.3, Fig. 6 of the paper): for every level and
        /// every detail subband of `decomposition` (computed with `wavelet` and `mode` from a patch whose
        /// top-left pixel is `origin = (row0, col0)` of the full image), the coefficients with
        /// `|c| > rel_threshold · max|c|`, as `[x, y]` full-image coordinates.
        ///
        /// Order: level 1 (finest) first up to the deepest level; within a level Horizontal, Vertical,
        /// Diagonal. Within a set, the coefficients' row-major order. A subband whose `max|c|` is 0 or
        /// not finite (including any NaN) gives an empty set.
        ///
        /// Coordinates: with `s = F/2` in periodization mode and `s = 1` otherwise (`F` the filter
        /// length), and `τ_f` the energy centroid of filter `f`, index `o` of a level-`l` subband along an
        /// axis filtered at level `l` by `f` (dec_hi along the high-pass axes of the subband, dec_lo
        /// along the others) sits at `q = 2o + s − τ_f` in level-`(l−1)` samples; each further step to a
        /// finer level maps `q ← 2q + s − τ_lo`. Then `y = q_rows + row0`, `x = q_cols + col0`.
        pub fn subband_points(
            decomposition: &Decomposition,
            wavelet: Wavelet,
            mode: Mode,
            rel_threshold: f64,
            origin: (usize, usize),
        ) -> Vec<PointSet> {
            let lo = wavelet.dec_lo();
            let hi = wavelet.dec_hi();
            // Output `o` of a step reads x̃[2o + s − j] through tap j (s = 1, or F/2 in periodization).
            // The filter's energy centroid τ is where its response to an edge (or any localised
            // feature) is centred, so a coefficient is placed at input position 2o + s − τ; with this
            // choice the point clouds of every subband of a centred shape centre on that shape instead
            // of being shifted by the filter's (asymmetric, for Daubechies) delay. A coarser level's
            // position is carried to the finer grid through the low-pass step that produced it.
            // This centring is only approximate: decimation makes which coefficients pass the threshold
            // depend on the shape's sub-sampling phase, so a set's mean can be off by a few pixels.
            let s = match mode {
                Mode::Periodization => (lo.len() / 2) as f64,
                _ => 1.0,
            };
            let tau_lo = energy_centroid(lo);
            let tau_hi = energy_centroid(hi);
            let (row0, col0) = (origin.0 as f64, origin.1 as f64);
            let levels = decomposition.details.len();
            let mut sets = Vec::with_capacity(3 * levels);
            for (idx, bands) in decomposition.details.iter().enumerate().rev() {
                let level = levels - idx;
                let per_band = [
                    (Subband::Horizontal, &bands.horizontal, tau_hi, tau_lo),
                    (Subband::Vertical, &bands.vertical, tau_lo, tau_hi),
                    (Subband::Diagonal, &bands.diagonal, tau_hi, tau_hi),
                ];
                for (subband, c, tau_rows, tau_cols) in per_band {
                    let max = max_abs(c);
                    let points = if max.is_finite() && max > 0.0 {
                        let ys = axis_positions(c.nrows(), level, s, tau_rows, tau_lo, row0);
                        let xs = axis_positions(c.ncols(), level, s, tau_cols, tau_lo, col0);
                        let cut = rel_threshold * max;
                        let c = c.as_standard_layout();
                        let values = c.as_slice().unwrap_or(&[]);
                        let mut points = Vec::new();
                        for (row, &y) in values.chunks_exact(xs.len().max(1)).zip(&ys) {
                            for (&v, &x) in row.iter().zip(&xs) {
                                if v.abs() > cut {
                                    points.push([x, y]);
                                }
                            }
                        }
                        points
                    } else {
                        Vec::new()
                    };
                    sets.push(PointSet {
                        level,
                        subband,
                        points,
                    });
                }
            }
            sets
        }

        /// The point sets of one object (stage 2 applied to stage 3's output): the DWT of its mask, or of
        /// its levels masked to it, over its bounding box grown by `margin` (clipped to the frame).
        ///
        /// With `config.point_sets` `Subband` there is one set per (level, subband), 3·level in all, as in
        /// the paper; with `Level` the three subbands of a level form one set (level sets in all), which
        /// turns with the object (a single subband selects edges by their orientation in the image, so
        /// its ellipse does not). A patch smaller than 2^level pixels in either direction gives empty sets.
        pub fn object_point_sets(
            levels: &Array2<u8>,
            labels: &Array2<u32>,
            object: &crate::segmentation::Object,
            config: &crate::config::Config,
        ) -> Vec<Vec<[f64; 2]>> {
            let joint = config.point_sets == crate::config::PointSets::Level;
            let (h, w) = levels.dim();
            let [r0, c0, r1, c1] = object.bbox;
            let (r0, c0) = (
                r0.saturating_sub(config.margin),
                c0.saturating_sub(config.margin),
            );
            let (r1, c1) = (
                r1.saturating_add(config.margin).min(h),
                c1.saturating_add(config.margin).min(w),
            );
            let patch = Array2::from_shape_fn((r1 - r0, c1 - c0), |(y, x)| {
                let (y, x) = (y + r0, x + c0);
                if labels[[y, x]] != object.label {
                    0.0
                } else if config.feature_input == crate::config::FeatureInput::Mask {
                    1.0
                } else {
                    f64::from(levels[[y, x]])
                }
            });
            let n_sets = if joint {
                config.level
            } else {
                3 * config.level
            };
            let Ok(decomposition) =
                wavedec2(patch.view(), config.wavelet, config.level, config.mode)
            else {
                return vec![Vec::new(); n_sets];
            };
            let sets = subband_points(
                &decomposition,
                config.wavelet,
                config.mode,
                config.rel_threshold,
                (r0, c0),
            );
            if !joint {
                return sets.into_iter().map(|s| s.points).collect();
            }
            let mut out = vec![Vec::new(); n_sets];
            for set in sets {
                out[set.level - 1].extend(set.points);
            }
            out
        }
    }

    mod against_the_oracle {
        use super::*;
        use crate::allocations::count;
        use crate::config::{Config, FeatureInput, PointSets};
        use crate::segmentation::Object;
        use proptest::prelude::*;

        /// An object labelled `label` with bounding box `bbox` (the only fields stage 2 reads).
        fn object(label: u32, bbox: [usize; 4]) -> Object {
            Object {
                label,
                band: 1,
                area: 0,
                centroid: [0.0; 2],
                mean_level: 0.0,
                bbox,
                complete: true,
            }
        }

        /// The objects of `labels` 1..=`n`, with their tight bounding boxes.
        fn objects_of(labels: &Array2<u32>, n: u32) -> Vec<Object> {
            (1..=n)
                .map(|label| {
                    let mut bbox = [usize::MAX, usize::MAX, 0, 0];
                    for ((y, x), &l) in labels.indexed_iter() {
                        if l == label {
                            let [r0, c0, r1, c1] = bbox;
                            bbox = [r0.min(y), c0.min(x), r1.max(y + 1), c1.max(x + 1)];
                        }
                    }
                    object(label, bbox)
                })
                .collect()
        }

        /// Levels that vary from pixel to pixel, for `FeatureInput::Levels`.
        fn levels_of(dim: (usize, usize)) -> Array2<u8> {
            Array2::from_shape_fn(dim, |(y, x)| ((y * 37 + x * 11) % 251) as u8)
        }

        /// A 41 × 38 frame of objects with odd and even sides: a disk of radius 8 (label 1, 17 ×
        /// 17), a rectangle with a hole (2, 12 × 16), a strip (3, 3 × 10), a single pixel (4)
        /// and a triangle (5, 19 × 13); and an object whose box is empty.
        fn scene() -> (Array2<u8>, Array2<u32>, Vec<Object>) {
            let labels = Array2::from_shape_fn((41, 38), |(y, x)| {
                let (dy, dx) = (y as f64 - 12.0, x as f64 - 13.0);
                if dy * dy + dx * dx <= 64.0 {
                    1
                } else if (25..37).contains(&y) && (3..19).contains(&x) {
                    if (29..32).contains(&y) && (8..12).contains(&x) {
                        0
                    } else {
                        2
                    }
                } else if (2..5).contains(&y) && (26..36).contains(&x) {
                    3
                } else if (y, x) == (38, 2) {
                    4
                } else if (20..39).contains(&y) && (24..37).contains(&x) && x - 24 <= y - 20 {
                    5
                } else {
                    0
                }
            });
            let mut objects = objects_of(&labels, 5);
            objects.push(object(1, [10, 10, 10, 10]));
            (levels_of(labels.dim()), labels, objects)
        }

        /// A previous caller's sets: more of them than any configuration here has, with points.
        fn stale_sets() -> Vec<Vec<[f64; 2]>> {
            vec![vec![[1.5, -2.0]; 40]; 11]
        }

        /// The bits of every coordinate of `sets`, to compare bit for bit.
        fn bits(sets: &[Vec<[f64; 2]>]) -> Vec<Vec<[u64; 2]>> {
            sets.iter()
                .map(|s| s.iter().map(|p| p.map(f64::to_bits)).collect())
                .collect()
        }

        /// An array's shape and the bits of its values, any NaN as `None` (which NaN an
        /// operation on NaNs returns is the hardware's choice, not the code's).
        type ArrayBits = ((usize, usize), Vec<Option<u64>>);

        fn array_bits<'a>(arrays: impl IntoIterator<Item = &'a Array2<f64>>) -> Vec<ArrayBits> {
            let value = |v: &f64| (!v.is_nan()).then(|| v.to_bits());
            arrays
                .into_iter()
                .map(|a| (a.dim(), a.iter().map(value).collect()))
                .collect()
        }

        fn bands(s: &Subbands) -> [&Array2<f64>; 3] {
            [&s.horizontal, &s.vertical, &s.diagonal]
        }

        fn decomposition_bits(d: &Decomposition) -> Vec<ArrayBits> {
            array_bits(std::iter::once(&d.approximation).chain(d.details.iter().flat_map(bands)))
        }

        fn point_set_bits(sets: &[PointSet]) -> Vec<(usize, Subband, Vec<[u64; 2]>)> {
            sets.iter()
                .map(|s| {
                    let points = s.points.iter().map(|p| p.map(f64::to_bits)).collect();
                    (s.level, s.subband, points)
                })
                .collect()
        }

        #[test]
        fn object_point_sets_into_matches_the_oracle_for_every_setting() {
            let (levels, labels, objects) = scene();
            // One scratch and one `out` for every call: each call sees what the one before left.
            let (mut scratch, mut out) = (Scratch::default(), stale_sets());
            let mut calls = 0;
            for wavelet in WAVELETS {
                for mode in MODES {
                    for point_sets in [PointSets::Level, PointSets::Subband] {
                        for feature_input in [FeatureInput::Mask, FeatureInput::Levels] {
                            for level in 1..=3 {
                                for (margin, rel_threshold) in [(0, 0.1), (5, 0.0), (3, 0.45)] {
                                    let config = Config {
                                        wavelet,
                                        mode,
                                        point_sets,
                                        feature_input,
                                        level,
                                        margin,
                                        rel_threshold,
                                        ..Config::default()
                                    };
                                    for o in &objects {
                                        let want =
                                            oracle::object_point_sets(&levels, &labels, o, &config);
                                        object_point_sets_into(
                                            &levels,
                                            &labels,
                                            o,
                                            &config,
                                            &mut scratch,
                                            &mut out,
                                        );
                                        assert_eq!(bits(&out), bits(&want), "{config:?} {o:?}");
                                        let fresh = object_point_sets(&levels, &labels, o, &config);
                                        assert_eq!(bits(&fresh), bits(&want));
                                        calls += 1;
                                    }
                                }
                            }
                        }
                    }
                }
            }
            assert_eq!(calls, 4 * 5 * 2 * 2 * 3 * 3 * objects.len());
        }

        /// After one call has grown the buffers, the same object again, a smaller one, one too
        /// small for the transform and one with an empty box allocate nothing.
        #[test]
        fn object_point_sets_into_allocates_nothing_once_warm() {
            // Disks of radius 14 (label 1) and 6 (label 2), a 3 × 3 square (3).
            let labels = Array2::from_shape_fn((64, 64), |(y, x)| {
                let d2 = |cy: f64, cx: f64| (y as f64 - cy).powi(2) + (x as f64 - cx).powi(2);
                if d2(20.0, 20.0) <= 196.0 {
                    1
                } else if d2(48.0, 46.0) <= 36.0 {
                    2
                } else if (2..5).contains(&y) && (58..61).contains(&x) {
                    3
                } else {
                    0
                }
            });
            let levels = levels_of(labels.dim());
            let mut objects = objects_of(&labels, 3);
            objects.push(object(2, [50, 50, 50, 50]));
            let subband = Config {
                point_sets: PointSets::Subband,
                ..Config::default()
            };
            let tiny = Config {
                margin: 0,
                ..Config::default()
            };
            for config in [Config::default(), subband, tiny] {
                let (mut scratch, mut out) = (Scratch::default(), Vec::new());
                let big = &objects[0];
                object_point_sets_into(&levels, &labels, big, &config, &mut scratch, &mut out);
                assert!(out.iter().all(|s| !s.is_empty()), "{config:?}");
                for o in [big, &objects[1], &objects[2], &objects[3], big] {
                    let ((), n) = count(|| {
                        object_point_sets_into(&levels, &labels, o, &config, &mut scratch, &mut out)
                    });
                    assert_eq!(n, 0, "{config:?} {o:?}");
                    let want = oracle::object_point_sets(&levels, &labels, o, &config);
                    assert_eq!(bits(&out), bits(&want));
                }
            }
        }

        fn config() -> impl Strategy<Value = Config> {
            (
                prop::sample::select(WAVELETS.to_vec()),
                prop::sample::select(MODES.to_vec()),
                prop::sample::select(vec![PointSets::Level, PointSets::Subband]),
                prop::sample::select(vec![FeatureInput::Mask, FeatureInput::Levels]),
                1usize..=3,
                0usize..6,
                prop_oneof![Just(0.0), 0.0..1.0f64],
            )
                .prop_map(
                    |(wavelet, mode, point_sets, feature_input, level, margin, rel_threshold)| {
                        Config {
                            wavelet,
                            mode,
                            point_sets,
                            feature_input,
                            level,
                            margin,
                            rel_threshold,
                            ..Config::default()
                        }
                    },
                )
        }

        /// A frame's levels and labels, and the calls to make on it.
        type Case = (Array2<u8>, Array2<u32>, Vec<(Object, Config)>);

        /// A frame up to 32 × 32 of random levels and labels (below 1, 2 or 3), and up to 6
        /// calls: an object (any label, any box in the frame, empty ones too) and a
        /// configuration.
        fn frame_and_calls() -> impl Strategy<Value = Case> {
            (1usize..=32, 1usize..=32, 1u32..4).prop_flat_map(|(h, w, labels)| {
                let call = (0..labels, 0..=h, 0..=h, 0..=w, 0..=w, config()).prop_map(
                    |(label, ya, yb, xa, xb, config)| {
                        let bbox = [ya.min(yb), xa.min(xb), ya.max(yb), xa.max(xb)];
                        (object(label, bbox), config)
                    },
                );
                (
                    prop::collection::vec(any::<u8>(), h * w),
                    prop::collection::vec(0..labels, h * w),
                    prop::collection::vec(call, 1..=6),
                )
                    .prop_map(move |(levels, labels, calls)| {
                        (
                            Array2::from_shape_vec((h, w), levels).unwrap(),
                            Array2::from_shape_vec((h, w), labels).unwrap(),
                            calls,
                        )
                    })
            })
        }

        /// An image up to 20 × 20, mostly of moderate values but with any `f64` (NaN, ±∞, huge,
        /// subnormal) among them.
        fn image() -> impl Strategy<Value = Array2<f64>> {
            (0usize..=20, 0usize..=20).prop_flat_map(|(r, c)| {
                let value = prop_oneof![8 => -1e3..1e3f64, 1 => any::<f64>()];
                prop::collection::vec(value, r * c)
                    .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(256))]

            #[test]
            fn object_point_sets_into_matches_the_oracle(
                (levels, labels, calls) in frame_and_calls(),
            ) {
                let (mut scratch, mut out) = (Scratch::default(), stale_sets());
                for (o, config) in &calls {
                    let want = oracle::object_point_sets(&levels, &labels, o, config);
                    object_point_sets_into(&levels, &labels, o, config, &mut scratch, &mut out);
                    prop_assert_eq!(bits(&out), bits(&want), "{:?} {:?}", config, o);
                    // the same call again finds every buffer big enough
                    let ((), n) = count(|| {
                        object_point_sets_into(&levels, &labels, o, config, &mut scratch, &mut out)
                    });
                    prop_assert_eq!(n, 0);
                    prop_assert_eq!(bits(&out), bits(&want));
                }
            }

            #[test]
            fn transforms_and_points_match_the_oracle(
                img in image(),
                transposed in any::<bool>(),
                level in 0usize..=4,
                w in prop::sample::select(WAVELETS.to_vec()),
                mode in prop::sample::select(MODES.to_vec()),
                thr in prop_oneof![Just(0.0), 0.0..1.0f64],
                origin in (0usize..100, 0usize..100),
            ) {
                let view = if transposed { img.t() } else { img.view() };
                let (a, d) = dwt2(view, w, mode);
                let (want_a, want_d) = oracle::dwt2(view, w, mode);
                prop_assert_eq!(
                    array_bits(std::iter::once(&a).chain(bands(&d))),
                    array_bits(std::iter::once(&want_a).chain(bands(&want_d)))
                );
                match (wavedec2(view, w, level, mode), oracle::wavedec2(view, w, level, mode)) {
                    (Ok(got), Ok(want)) => {
                        prop_assert_eq!(decomposition_bits(&got), decomposition_bits(&want));
                        prop_assert_eq!(
                            point_set_bits(&subband_points(&got, w, mode, thr, origin)),
                            point_set_bits(&oracle::subband_points(&want, w, mode, thr, origin))
                        );
                    }
                    (Err(got), Err(want)) => prop_assert_eq!(got, want),
                    (got, want) => prop_assert!(false, "{:?} vs {:?}", got, want),
                }
            }
        }
    }
}
