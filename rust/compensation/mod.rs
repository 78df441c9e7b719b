//! Ego-motion compensation: warp the current image back onto the previous frame.
//!
//! Once the motion between two frames is known, the paper compensates it by undoing the rotation
//! and then the translation. Both are one affine map, applied here by [`warp_affine`] with
//! bilinear interpolation. The matrix maps OUTPUT pixel coordinates to INPUT coordinates, so
//! every output pixel is defined and there are no holes.
//!
//! Coordinates: `x` = column, `y` = row, `y` pointing down, integer values at pixel centres.
//!
//! The module's rooms: `sampler` resolves the taps of each output pixel and splits each row
//! into the runs that the general and the interior paths compute; `kernels` holds the `u8`
//! interior path, portable and with AVX2 behind one dispatcher; this file holds the API.

mod kernels;
mod sampler;
#[cfg(test)]
mod tests;

use ndarray::{Array3, ArrayView3};
use rayon::prelude::*;

use sampler::Sampler;

/// Images with at least this many pixels (`H · W`) are warped in parallel over output rows;
/// smaller ones serially. Both paths give bit-identical output.
pub const PARALLEL_THRESHOLD: usize = 65_536;

/// How samples outside the input image are treated. Each of the four bilinear taps is resolved
/// separately, as OpenCV does.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Border {
    /// Taps outside the image take this value, converted to the pixel type first (so a `u8`
    /// fill is rounded and saturated): `cv2.BORDER_CONSTANT` with `borderValue = fill`.
    Constant(f64),
    /// Taps outside the image take the nearest edge pixel, `aaaa|abcdefgh|hhhh`:
    /// `cv2.BORDER_REPLICATE`.
    Replicate,
    /// The image is mirrored at its edges including the edge pixel, `fedcba|abcdefgh|hgfedcb`:
    /// `cv2.BORDER_REFLECT`.
    Reflect,
}

/// How the input is sampled between pixel centres.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Interpolation {
    /// Bilinear, for images (`cv2.INTER_LINEAR`).
    Bilinear,
    /// The nearest pixel (coordinates rounded half up), for depth and label images, whose values
    /// must not be blended.
    Nearest,
}

/// A pixel type that [`warp_affine`] can interpolate. Interpolation is done in `f64`.
pub trait Pixel: Copy + Send + Sync + 'static {
    /// The value as `f64` (exact for every implementing type).
    fn to_f64(self) -> f64;
    /// Converts back from `f64`. Integer types round to nearest with halves away from zero and
    /// saturate to their range (NaN becomes 0); float types convert as `as` does.
    fn from_f64(v: f64) -> Self;
    /// The values as bytes when `Self` is `u8` (for the byte-image fast paths), else `None`.
    #[doc(hidden)]
    fn as_bytes(values: &[Self]) -> Option<&[u8]> {
        let _ = values;
        None
    }
    /// [`Pixel::as_bytes`] for a mutable slice.
    #[doc(hidden)]
    fn as_bytes_mut(values: &mut [Self]) -> Option<&mut [u8]> {
        let _ = values;
        None
    }
}

impl Pixel for u8 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        // `v.round() as u8`: `as` saturates and maps NaN to 0; `round` rounds halves away from
        // zero.
        round_saturating(v, u8::MAX.into()) as u8
    }

    fn as_bytes(values: &[Self]) -> Option<&[u8]> {
        Some(values)
    }

    fn as_bytes_mut(values: &mut [Self]) -> Option<&mut [u8]> {
        Some(values)
    }
}

impl Pixel for u16 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        // `v.round() as u16`.
        round_saturating(v, u16::MAX.into()) as u16
    }
}

/// `v.round() as uN` for `uN::MAX = max < u32::MAX`, bit for bit, without the (out-of-line) libm
/// `round`: `v` clamped to `[0, max]` (NaN to 0), truncated to `t`, plus one when the fractional
/// part `v − t` (exact) is at least one half.
#[inline]
fn round_saturating(v: f64, max: u32) -> u32 {
    let v = v.max(0.0).min(f64::from(max));
    let t = v as u32;
    t + u32::from(v - f64::from(t) >= 0.5)
}

impl Pixel for f32 {
    fn to_f64(self) -> f64 {
        f64::from(self)
    }

    fn from_f64(v: f64) -> Self {
        v as f32
    }
}

impl Pixel for f64 {
    fn to_f64(self) -> f64 {
        self
    }

    fn from_f64(v: f64) -> Self {
        v
    }
}

/// Warps `image` by an affine map with bilinear interpolation.
///
/// Output pixel `(x, y)` is the bilinear sample of `image` at `(u, v) = matrix · (x, y, 1)`:
/// `matrix` maps OUTPUT coordinates to INPUT coordinates. This is
/// `cv2.warpAffine(image, matrix, (W, H), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
/// borderMode=..., borderValue=...)`, but with exact `f64` weights (OpenCV 5 uses `f32`
/// arithmetic and rounds integer results half to even, so `u8` results agree within one gray
/// level). Taps with zero weight are never read, so the identity and integer translations copy
/// pixels exactly, even non-finite float pixels.
///
/// Sample coordinates that are NaN or infinite give the fill value with [`Border::Constant`];
/// otherwise an infinite coordinate gives the nearest edge pixel and a NaN coordinate the first
/// pixel (index 0) along that axis.
///
/// Rows are computed in parallel with rayon when `H · W ≥` [`PARALLEL_THRESHOLD`] and the pool
/// has more than one thread.
///
/// # Arguments
/// * `image` — the input, shape `(H, W, C)`, any strides.
/// * `matrix` — the 2×3 affine map from output `(x, y, 1)` to input `(u, v)`.
/// * `border` — how taps outside the image are resolved.
/// * `interpolation` — bilinear, or nearest pixel.
///
/// # Returns
/// The warped image, same shape `(H, W, C)` as the input (empty if the input is).
///
/// # Example
/// ```
/// use egocomp::compensation::{warp_affine, Border, Interpolation};
/// use ndarray::Array3;
///
/// let image = Array3::from_shape_fn((2, 3, 1), |(y, x, _)| (10 * y + x) as u8);
/// // Output (x, y) samples input (x + 1, y): the image moves one pixel to the left.
/// let out = warp_affine(image.view(), &[[1.0, 0.0, 1.0], [0.0, 1.0, 0.0]], Border::Replicate, Interpolation::Bilinear);
/// assert_eq!(out.into_raw_vec_and_offset().0, vec![1, 2, 2, 11, 12, 12]);
/// ```
#[must_use]
pub fn warp_affine<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
) -> Array3<T> {
    warp_affine_with_threshold(image, matrix, border, interpolation, PARALLEL_THRESHOLD)
}

/// [`warp_affine`] into `out`: the `H · W · C` values of the output in row-major, pixel-major
/// order (a buffer kept from frame to frame, so that nothing is allocated).
///
/// # Panics
/// If `out` does not hold exactly `H · W · C` values.
pub fn warp_affine_into<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    out: &mut [T],
) {
    warp_into_with_threshold(
        image,
        matrix,
        None,
        border,
        interpolation,
        PARALLEL_THRESHOLD,
        out,
    );
}

/// Warps `image` by a homography into `out`, as [`warp_affine_into`] does by an affine map.
///
/// Output pixel `(x, y)` is the sample of `image` at `(u, v) = (m₀ · p, m₁ · p) / (m₂ · p)` with
/// `p = (x, y, 1)`: `matrix` maps OUTPUT coordinates to INPUT coordinates, as for
/// `cv2.warpPerspective(..., flags=... | cv2.WARP_INVERSE_MAP)`. A pixel whose divisor `m₂ · p` is
/// not above zero sees a point behind the camera; it samples at NaN (the fill value with
/// [`Border::Constant`]). The taps, weights and border rules are [`warp_affine`]'s, and a
/// homography whose third row is exactly `(0, 0, 1)` gives [`warp_affine_into`]'s output to the
/// bit.
///
/// # Panics
/// If `out` does not hold exactly `H · W · C` values.
pub fn warp_perspective_into<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 3],
    border: Border,
    interpolation: Interpolation,
    out: &mut [T],
) {
    let [m0, m1, m2] = *matrix;
    let third = (m2 != [0.0, 0.0, 1.0]).then_some(m2);
    warp_into_with_threshold(
        image,
        &[m0, m1],
        third,
        border,
        interpolation,
        PARALLEL_THRESHOLD,
        out,
    );
}

/// [`warp_affine`] with the parallelisation threshold as a parameter (for testing both paths).
fn warp_affine_with_threshold<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    border: Border,
    interpolation: Interpolation,
    parallel_threshold: usize,
) -> Array3<T> {
    let (h, w, c) = image.dim();
    let mut out = Array3::from_elem((h, w, c), T::from_f64(0.0));
    let data = out.as_slice_mut().expect("a new array is row-major");
    warp_into_with_threshold(
        image,
        matrix,
        None,
        border,
        interpolation,
        parallel_threshold,
        data,
    );
    out
}

/// [`warp_affine_into`] with the parallelisation threshold as a parameter, and with the third row
/// of a homography (`None`: the affine map).
fn warp_into_with_threshold<T: Pixel>(
    image: ArrayView3<T>,
    matrix: &[[f64; 3]; 2],
    perspective: Option<[f64; 3]>,
    border: Border,
    interpolation: Interpolation,
    parallel_threshold: usize,
    data: &mut [T],
) {
    let (h, w, c) = image.dim();
    assert_eq!(data.len(), h * w * c, "the output holds H · W · C values");
    if h == 0 || w == 0 || c == 0 {
        return;
    }
    // The sampler reads a row-major, pixel-major buffer; any other layout is copied once (an exact
    // copy, so the output does not depend on the strides).
    let standard = image.as_standard_layout();
    let sampler = Sampler::new(standard.view(), matrix, border, interpolation);
    let sampler = match perspective {
        Some(row) => sampler.with_perspective(row),
        None => sampler,
    };
    let row_len = w * c;
    let pool = if h.saturating_mul(w) >= parallel_threshold {
        crate::parallel::several()
    } else {
        None
    };
    match pool {
        Some(pool) => pool.install(|| {
            data.par_chunks_mut(row_len)
                .enumerate()
                .for_each(|(y, row)| sampler.fill_row(y, row));
        }),
        None => data
            .chunks_mut(row_len)
            .enumerate()
            .for_each(|(y, row)| sampler.fill_row(y, row)),
    }
}
