//! Stage 4 of "Type-2 Fuzzy Sets based Ego-Motion Compensation" (section 2.3, Fig. 6): the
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
//!
//! The module's rooms: `dwt` holds the transform on reusable buffers, `points` where each
//! coefficient sits in the image and which ones are significant; this file holds the API.

mod dwt;
mod points;
#[cfg(test)]
mod tests;

use ndarray::{Array2, ArrayView2};

use crate::error::{check, fraction, Error, Result};
use crate::names::named;
use dwt::{row_major, Dwt};
use points::{Placement, Positions};

/// What the wavelet transform of an object sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeatureInput {
    /// The object's binary mask.
    Mask,
    /// The object's levels, zero outside it.
    Levels,
}

named!(FeatureInput { "mask" => FeatureInput::Mask, "levels" => FeatureInput::Levels });

/// Which wavelet coefficients make one point set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointSets {
    /// One set per (level, subband), 3·level per object, as in the paper.
    Subband,
    /// One set per level, the union of its H, V and D subbands.
    Level,
}

named!(PointSets { "level" => PointSets::Level, "subband" => PointSets::Subband });

/// The wavelet features' parameters (`EstimatorConfig`'s `wavelet`, `wavelet_levels`,
/// `wavelet_mode`, `feature_input`, `point_sets`, `patch_margin`, `point_threshold`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub wavelet: Wavelet,
    /// Decomposition depth.
    pub levels: usize,
    /// Signal extension.
    pub mode: Mode,
    /// The object's mask or its levels.
    pub input: FeatureInput,
    pub point_sets: PointSets,
    /// Pixels added around an object's bounding box before the transform.
    pub margin: usize,
    /// A detail coefficient is a point if |coef| > threshold · max |coef| of its subband.
    pub threshold: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            wavelet: Wavelet::Haar,
            levels: 2,
            mode: Mode::Zero,
            input: FeatureInput::Mask,
            point_sets: PointSets::Level,
            margin: 8,
            threshold: 0.1,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            (1..=8).contains(&self.levels),
            "wavelet_levels",
            "in 1..=8",
            self.levels,
        )?;
        check(
            fraction(self.threshold, true),
            "point_threshold",
            "in [0, 1)",
            self.threshold,
        )
    }
}

named!(Wavelet {
    "haar" => Wavelet::Haar,
    "db1" => Wavelet::Haar,
    "db2" => Wavelet::Db2,
    "db3" => Wavelet::Db3,
    "db4" => Wavelet::Db4,
});

named!(Mode {
    "zero" => Mode::Zero,
    "constant" => Mode::Constant,
    "symmetric" => Mode::Symmetric,
    "reflect" => Mode::Reflect,
    "periodization" => Mode::Periodization,
});

/// The mother wavelet of the stage-4 wavelet transform (section 2.3 of the paper).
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
    /// The decomposition low-pass filter, exactly `pywt.Wavelet(name).dec_lo`.
    pub fn dec_lo(self) -> &'static [f64] {
        match self {
            Wavelet::Haar => &dwt::HAAR_LO,
            Wavelet::Db2 => &dwt::DB2_LO,
            Wavelet::Db3 => &dwt::DB3_LO,
            Wavelet::Db4 => &dwt::DB4_LO,
        }
    }

    /// The decomposition high-pass filter, exactly `pywt.Wavelet(name).dec_hi`.
    pub fn dec_hi(self) -> &'static [f64] {
        match self {
            Wavelet::Haar => &dwt::HAAR_HI,
            Wavelet::Db2 => &dwt::DB2_HI,
            Wavelet::Db3 => &dwt::DB3_HI,
            Wavelet::Db4 => &dwt::DB4_HI,
        }
    }
}

/// How the stage-4 wavelet transform extends the signal beyond its ends (the PyWavelets mode).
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

/// One of the three detail subbands of the stage-4 wavelet transform (Fig. 6 of the paper).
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

/// The three detail subbands of one level of the stage-4 wavelet transform.
#[derive(Clone, Debug, PartialEq)]
pub struct Subbands {
    /// Horizontal detail coefficients `cH` (pywt key `'da'`).
    pub horizontal: Array2<f64>,
    /// Vertical detail coefficients `cV` (pywt key `'ad'`).
    pub vertical: Array2<f64>,
    /// Diagonal detail coefficients `cD` (pywt key `'dd'`).
    pub diagonal: Array2<f64>,
}

/// A multi-level stage-4 wavelet decomposition, laid out like `pywt.wavedec2`'s result
/// `[cA_n, (cH_n, cV_n, cD_n), …, (cH_1, cV_1, cD_1)]`.
#[derive(Clone, Debug, PartialEq)]
pub struct Decomposition {
    /// Approximation coefficients `cA_n` of the deepest level.
    pub approximation: Array2<f64>,
    /// Detail subbands, `details[0]` the COARSEST level `n`, the last entry level 1 (the finest).
    pub details: Vec<Subbands>,
}

/// Single-level 2-D discrete wavelet transform of the stage-4 feature extraction, equal to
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

/// Multi-level 2-D discrete wavelet decomposition of the stage-4 feature extraction (the paper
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

/// One feature point set of stage 4 (Fig. 6 of the paper): the significant coefficients of one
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

/// The feature point sets of stage 4 (section 2.3, Fig. 6 of the paper): for every level and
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

/// Reusable buffers of stage 4 (the patch, the DWT's intermediate and output arrays, its tap
/// plans, the coefficient positions) for [`object_point_sets_into`], which writes the point sets
/// straight into its caller's vectors.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    patch: Vec<f64>,
    dwt: Dwt,
    positions: Positions,
}

/// The point sets of one object (stage 4 applied to stage 3's output): the DWT of its mask, or of
/// its levels masked to it, over its bounding box grown by `margin` (clipped to the frame).
///
/// With `params.point_sets` `Subband` there is one set per (level, subband), 3·level in all, as in
/// the paper; with `Level` the three subbands of a level form one set (level sets in all), which
/// turns with the object (a single subband selects edges by their orientation in the image, so
/// its ellipse does not). A patch smaller than 2^level pixels in either direction gives empty sets.
pub fn object_point_sets(
    levels: &Array2<u8>,
    labels: &Array2<u32>,
    object: &crate::segmentation::Object,
    params: &Params,
) -> Vec<Vec<[f64; 2]>> {
    let mut out = Vec::new();
    object_point_sets_into(
        levels,
        labels,
        object,
        params,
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
    params: &Params,
    scratch: &mut Scratch,
    out: &mut Vec<Vec<[f64; 2]>>,
) {
    let joint = params.point_sets == PointSets::Level;
    let mask = params.input == FeatureInput::Mask;
    let (h, w) = levels.dim();
    let [r0, c0, r1, c1] = object.bbox;
    let (r0, c0) = (
        r0.saturating_sub(params.margin),
        c0.saturating_sub(params.margin),
    );
    let (r1, c1) = (
        r1.saturating_add(params.margin).min(h),
        c1.saturating_add(params.margin).min(w),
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
        params.levels
    } else {
        3 * params.levels
    };
    out.resize_with(n_sets, Vec::new);
    for set in out.iter_mut() {
        set.clear();
    }
    let dim = (r1.saturating_sub(r0), c1.saturating_sub(c0));
    if check_size(params.levels, dim).is_err() {
        return;
    }
    let (wavelet, mode) = (params.wavelet, params.mode);
    let placement = Placement::new(wavelet, mode, params.threshold, (r0, c0));
    let decomposition = scratch
        .dwt
        .run(&scratch.patch, dim, wavelet, mode, params.levels);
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
