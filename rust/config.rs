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

/// A choice among named values: the names the configuration's fields take in Python.
pub trait Named: Sized + Copy + 'static {
    /// Every accepted name, in the order error messages list them.
    const NAMES: &'static [&'static str];
    /// The value of a name; `None` for an unknown one.
    fn from_name(name: &str) -> Option<Self>;
    /// The value's name.
    fn name(self) -> &'static str;
}

/// Implements [`Named`] from a table of (name, value); the first name of a value is its own.
macro_rules! named {
    ($type:ty { $($name:literal => $value:expr),+ $(,)? }) => {
        impl Named for $type {
            const NAMES: &'static [&'static str] = &[$($name),+];
            fn from_name(name: &str) -> Option<Self> {
                match name {
                    $($name => Some($value),)+
                    _ => None,
                }
            }
            fn name(self) -> &'static str {
                [$(($value, $name)),+]
                    .into_iter()
                    .find(|(value, _)| *value == self)
                    .map_or("", |(_, name)| name)
            }
        }
    };
}

named!(DepthKind { "auto" => DepthKind::Auto, "disparity" => DepthKind::Disparity, "range" => DepthKind::Range });
named!(FuzzyKind { "type2" => FuzzyKind::Type2, "type1" => FuzzyKind::Type1 });
named!(Rejection {
    "median" => Rejection::Median,
    "type2" => Rejection::Type2,
    "type1" => Rejection::Type1,
    "none" => Rejection::None,
});
named!(FeatureInput { "mask" => FeatureInput::Mask, "levels" => FeatureInput::Levels });
named!(PointSets { "level" => PointSets::Level, "subband" => PointSets::Subband });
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

/// Every parameter of the estimator. See `egocomp.EstimatorConfig` for each field's meaning;
/// [`Config::default`] is egocomp's default, not the paper as written (`EstimatorConfig.paper()`).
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
    /// Checks every field's range, naming a bad field by its public name (the field of
    /// `egocomp.EstimatorConfig`, whose construction runs this check).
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
            "point_threshold",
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
            "match_level_gap",
            ">= 0",
            self.gate_level,
        )?;
        check(
            unit(self.gate_area),
            "match_area_ratio",
            "in [0, 1]",
            self.gate_area,
        )?;
        check(
            self.gate_distance.is_finite() && self.gate_distance >= 0.0,
            "match_distance",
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
            "wavelet_levels",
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
            self.min_baseline.is_finite() && self.min_baseline >= 0.0,
            "min_baseline",
            ">= 0",
            self.min_baseline,
        )?;
        check(
            (1..=8).contains(&self.refine_pyramid),
            "refine_pyramid",
            "in 1..=8",
            self.refine_pyramid,
        )?;
        check(
            (1..=1000).contains(&self.refine_iterations),
            "refine_iterations",
            "in 1..=1000",
            self.refine_iterations,
        )?;
        check(
            self.parallel_threshold >= 1,
            "parallel_threshold",
            ">= 1",
            self.parallel_threshold,
        )
    }
}
