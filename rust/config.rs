//! The estimator's parameters. Each stage owns its own ([`levels::Params`], [`sweep::Params`],
//! …): their meaning, defaults and checks live beside the code that reads them, and a check names
//! a bad field by its public name, that of `egocomp.EstimatorConfig`. A [`Config`] composes them.

use crate::error::{check, Result};
use crate::{
    correspondence, estimates, features, levels, odometry, refinement, rejection, resolution,
    segmentation, sweep,
};

/// Every parameter of the estimator, by stage. See `egocomp.EstimatorConfig` for each field's
/// meaning; [`Config::default`] is egocomp's default, not the paper as written
/// (`EstimatorConfig.paper()`).
#[derive(Clone, Debug, PartialEq)]
pub struct Config {
    pub resolution: resolution::Params,
    pub levels: levels::Params,
    pub sweep: sweep::Params,
    pub segmentation: segmentation::Params,
    pub features: features::Params,
    pub correspondence: correspondence::Params,
    pub estimates: estimates::Params,
    pub rejection: rejection::Params,
    pub refinement: refinement::Params,
    /// The 6-DoF odometry's, for an estimator with intrinsics.
    pub pose: odometry::Params,
    /// `estimate_sequence` runs pairs in parallel only when there are at least this many.
    pub parallel_threshold: usize,
}

impl Default for Config {
    fn default() -> Self {
        Config {
            resolution: resolution::Params::default(),
            levels: levels::Params::default(),
            sweep: sweep::Params::default(),
            segmentation: segmentation::Params::default(),
            features: features::Params::default(),
            correspondence: correspondence::Params::default(),
            estimates: estimates::Params::default(),
            rejection: rejection::Params::default(),
            refinement: refinement::Params::default(),
            pose: odometry::Params::default(),
            parallel_threshold: 2,
        }
    }
}

impl Config {
    /// Checks every stage's parameters.
    ///
    /// # Errors
    /// `Error::InvalidArgument` naming the first bad field.
    pub fn validate(&self) -> Result<()> {
        self.levels.validate()?;
        self.sweep.validate()?;
        self.segmentation.validate()?;
        self.features.validate()?;
        self.correspondence.validate()?;
        self.estimates.validate()?;
        self.rejection.validate()?;
        self.refinement.validate()?;
        self.pose.validate()?;
        check(
            self.parallel_threshold >= 1,
            "parallel_threshold",
            ">= 1",
            self.parallel_threshold,
        )
    }
}
