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

use ndarray::{Array2, ArrayView2, Zip};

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
    for (o, (mut lrow, mut hrow)) in low.rows_mut().into_iter().zip(high.rows_mut()).enumerate() {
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
pub fn dwt2(image: ArrayView2<f64>, wavelet: Wavelet, mode: Mode) -> (Array2<f64>, Subbands) {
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
    let Ok(decomposition) = wavedec2(patch.view(), config.wavelet, config.level, config.mode)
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
}
