//! egocomp: ego-motion compensation of a walking robot's camera from depth images, after
//! "Type-2 Fuzzy Sets based Ego-Motion Compensation of a Humanoid Robot for Object Recognition".
//!
//! One module per pipeline stage: depth → [`levels`] → [`sweep`] → [`segmentation`] →
//! [`features`] → [`ellipse`] → [`correspondence`] → [`estimates`] → [`rejection`] → [`motion`] →
//! [`compensation`]. An [`estimator::Estimator`] holds a stream's state: the configuration, the
//! stages' buffers and the last pair's frames. [`decoding`] reads the PNG frames a recording
//! stores. The numeric core is plain Rust; the Python bindings live in `python`, behind the
//! `python` feature.

#[cfg(test)]
mod allocations;
mod avx2;
pub mod compensation;
pub mod config;
pub mod correspondence;
pub mod decoding;
pub mod ellipse;
pub mod error;
pub mod estimates;
pub mod estimator;
pub mod features;
pub mod levels;
pub mod motion;
pub mod names;
pub mod odometry;
pub mod parallel;
#[cfg(feature = "python")]
mod python;
pub mod refinement;
pub mod rejection;
pub mod resolution;
pub mod segmentation;
pub mod sweep;
#[cfg(test)]
mod testing;

pub use error::Error;
