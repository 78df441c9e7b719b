//! The one error type of the core. Each variant carries the offending values so that the message
//! says what was wrong; the Python boundary maps each variant to one exception type.

/// Errors returned by the core. All are bad arguments (or bad files) and become `ValueError` in Python.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum Error {
    /// An argument has a value outside its domain.
    #[error("{name} must be {expected}, got {got}")]
    InvalidArgument {
        name: &'static str,
        expected: String,
        got: String,
    },
    /// Two arrays that must have the same shape do not.
    #[error("{what}: shapes differ, {expected:?} vs {got:?}")]
    ShapeMismatch {
        what: &'static str,
        expected: (usize, usize),
        got: (usize, usize),
    },
    /// An image is too small for the requested wavelet decomposition.
    #[error("a level-{level} decomposition needs at least {min}×{min} pixels, got {rows}×{cols}")]
    TooSmall {
        level: usize,
        min: usize,
        rows: usize,
        cols: usize,
    },
    /// A frame with more pixels than the core accepts (refused before anything is allocated).
    #[error("a frame may have at most {max} pixels, got {rows}×{cols}")]
    TooLarge {
        max: usize,
        rows: usize,
        cols: usize,
    },
    /// Bytes that do not decode as the file format they claim.
    #[error("not a readable {what}: {why}")]
    Undecodable { what: &'static str, why: String },
}

pub type Result<T> = std::result::Result<T, Error>;

/// `Ok(())` if `ok`, else `Error::InvalidArgument` saying that `name` must be `expected`.
pub(crate) fn check(
    ok: bool,
    name: &'static str,
    expected: &str,
    got: impl std::fmt::Display,
) -> Result<()> {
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

/// Whether `v` is finite and at least `low`.
pub(crate) fn at_least(v: f64, low: f64) -> bool {
    v.is_finite() && v >= low
}

/// Whether `v` is in [0, 1], or in [0, 1) if `open`.
pub(crate) fn fraction(v: f64, open: bool) -> bool {
    v.is_finite() && v >= 0.0 && if open { v < 1.0 } else { v <= 1.0 }
}
