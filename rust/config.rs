//! The estimator's parameters, mirrored field for field by `egocomp.EstimatorConfig` in Python.

use crate::error::{Error, Result};
use crate::features::{Mode, Wavelet};

/// How a depth frame's values are read (CONVENTIONS, "Depth input").
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum DepthKind {
    /// `uint8` is disparity, every other dtype is range.
    Auto,
    /// Larger = nearer.
    Disparity,
    /// Larger = farther.
    Range,
}

/// The fuzziness measure of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FuzzyKind {
    /// Linear index of fuzziness, eq. (7).
    Type1,
    /// Ultrafuzziness, eq. (8), with the bounds of eq. (6).
    Type2,
}

/// Outlier rejection of the per-object estimates (section 2.4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Rejection {
    /// The paper's type-2 fuzzy threshold.
    Type2,
    /// The same sweep with type-1 fuzziness.
    Type1,
    /// Median ± 3 scaled median absolute deviations.
    Median,
    /// Keep every estimate.
    None,
}

/// What the wavelet transform of an object sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum FeatureInput {
    /// The object's binary mask.
    Mask,
    /// The object's levels, zero outside it.
    Levels,
}

/// Which wavelet coefficients make one point set.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointSets {
    /// One set per (level, subband), 3·level per object, as in the paper.
    Subband,
    /// One set per level, the union of its H, V and D subbands.
    Level,
}

/// Every parameter of the estimator. See `egocomp.EstimatorConfig` for each field's meaning;
/// [`Config::default`] is the paper's method.
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub depth_kind: DepthKind,
    pub denoise: bool,
    pub ground_removal: bool,
    pub ground_tolerance: f64,
    pub kind: FuzzyKind,
    pub alpha: f64,
    pub shape_left: f64,
    pub shape_right: f64,
    pub min_prominence: f64,
    pub min_separation: usize,
    pub min_area: usize,
    pub wavelet: Wavelet,
    pub level: usize,
    pub mode: Mode,
    pub feature_input: FeatureInput,
    pub point_sets: PointSets,
    pub margin: usize,
    pub rel_threshold: f64,
    pub max_axis_ratio: f64,
    pub centre_rotations: bool,
    pub min_baseline: f64,
    pub gate_level: f64,
    pub gate_area: f64,
    pub gate_distance: f64,
    pub rejection: Rejection,
    pub rejection_bins: usize,
    pub refine: bool,
    pub refine_pyramid: usize,
    pub refine_iterations: usize,
    pub parallel_threshold: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            depth_kind: DepthKind::Auto,
            denoise: true,
            ground_removal: false,
            ground_tolerance: 2.0,
            kind: FuzzyKind::Type2,
            alpha: 2.0,
            shape_left: 1.0,
            shape_right: 1.0,
            min_prominence: 0.0,
            min_separation: 1,
            min_area: 200,
            wavelet: Wavelet::Haar,
            level: 2,
            mode: Mode::Zero,
            feature_input: FeatureInput::Mask,
            point_sets: PointSets::Level,
            margin: 8,
            rel_threshold: 0.1,
            max_axis_ratio: 0.8,
            centre_rotations: true,
            min_baseline: 0.05,
            gate_level: 12.0,
            gate_area: 0.8,
            gate_distance: 0.2,
            rejection: Rejection::Median,
            rejection_bins: 256,
            refine: false,
            refine_pyramid: 3,
            refine_iterations: 30,
            parallel_threshold: 2,
        }
    }
}

fn check(ok: bool, name: &'static str, expected: &str, got: impl std::fmt::Display) -> Result<()> {
    if ok {
        Ok(())
    } else {
        Err(Error::InvalidArgument {
            name,
            expected: expected.to_string(),
            got: got.to_string(),
        })
    }
}

impl Config {
    /// Checks every field's range (the Python dataclass checks the same on construction).
    ///
    /// # Errors
    /// `Error::InvalidArgument` naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        let unit = |v: f64| v.is_finite() && (0.0..=1.0).contains(&v);
        check(
            self.alpha.is_finite() && self.alpha > 1.0,
            "alpha",
            "> 1",
            self.alpha,
        )?;
        check(
            self.shape_left.is_finite() && self.shape_left > 0.0,
            "shape_left",
            "> 0",
            self.shape_left,
        )?;
        check(
            self.shape_right.is_finite() && self.shape_right > 0.0,
            "shape_right",
            "> 0",
            self.shape_right,
        )?;
        check(
            self.ground_tolerance.is_finite() && self.ground_tolerance >= 0.0,
            "ground_tolerance",
            ">= 0",
            self.ground_tolerance,
        )?;
        check(
            unit(self.min_prominence) && self.min_prominence < 1.0,
            "min_prominence",
            "in [0, 1)",
            self.min_prominence,
        )?;
        check(
            unit(self.rel_threshold) && self.rel_threshold < 1.0,
            "rel_threshold",
            "in [0, 1)",
            self.rel_threshold,
        )?;
        check(
            unit(self.max_axis_ratio),
            "max_axis_ratio",
            "in [0, 1]",
            self.max_axis_ratio,
        )?;
        check(
            self.gate_level.is_finite() && self.gate_level >= 0.0,
            "gate_level",
            ">= 0",
            self.gate_level,
        )?;
        check(
            unit(self.gate_area),
            "gate_area",
            "in [0, 1]",
            self.gate_area,
        )?;
        check(
            self.gate_distance.is_finite() && self.gate_distance >= 0.0,
            "gate_distance",
            ">= 0",
            self.gate_distance,
        )?;
        check(
            self.min_separation >= 1,
            "min_separation",
            ">= 1",
            self.min_separation,
        )?;
        check(self.min_area >= 1, "min_area", ">= 1", self.min_area)?;
        check(
            (1..=8).contains(&self.level),
            "level",
            "in 1..=8",
            self.level,
        )?;
        check(
            (3..=65536).contains(&self.rejection_bins),
            "rejection_bins",
            "in 3..=65536",
            self.rejection_bins,
        )?;
        check(
            self.parallel_threshold >= 1,
            "parallel_threshold",
            ">= 1",
            self.parallel_threshold,
        )
    }
}
