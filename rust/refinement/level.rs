//! One level of the refinement's pyramids: a frame's levels as f64, NaN where invalid.

use ndarray::Array2;

use super::kernels;

/// One pyramid level: levels as f64, row-major, NaN where invalid (so a bilinear sample or a
/// difference that touches an invalid pixel is NaN, with no separate validity lookups).
///
/// `value.len() == h * w` always; [`Level::sample`] relies on it.
#[derive(Clone, Debug, Default)]
pub(super) struct Level {
    pub(super) value: Vec<f64>,
    pub(super) h: usize,
    pub(super) w: usize,
    /// The last column and row as f64, the bounds of a bilinear sample.
    pub(super) x_max: f64,
    pub(super) y_max: f64,
}

impl Level {
    /// Takes `value` (already filled) as an `h × w` level.
    fn set(&mut self, h: usize, w: usize) {
        assert_eq!(self.value.len(), h * w);
        (self.h, self.w) = (h, w);
        // (w − 1) as f64 for w ≥ 1; with w = 0 no sample is inside.
        (self.x_max, self.y_max) = (w as f64 - 1.0, h as f64 - 1.0);
    }

    #[cfg(test)]
    pub(super) fn new(levels: &Array2<u8>, valid: &Array2<bool>) -> Level {
        let mut level = Level::default();
        level.fill(levels, valid);
        level
    }

    /// A frame's levels as this level, its buffer reused.
    pub(super) fn fill(&mut self, levels: &Array2<u8>, valid: &Array2<bool>) {
        let (h, w) = levels.dim();
        let (levels, valid) = (levels.as_standard_layout(), valid.as_standard_layout());
        let (levels, valid) = (
            levels.as_slice().expect("standard layout"),
            valid.as_slice().expect("standard layout"),
        );
        let n = levels.len().min(valid.len());
        let (levels, valid) = (&levels[..n], &valid[..n]);
        kernels::convert(levels, valid, &mut self.value);
        self.set(h, w);
    }

    /// An `h × w` frame's values (NaN where invalid, row-major) as this level, taken: `values`
    /// gets the level's old buffer.
    pub(super) fn fill_values(&mut self, values: &mut Vec<f64>, (h, w): (usize, usize)) {
        std::mem::swap(&mut self.value, values);
        self.set(h, w);
    }

    /// `value` (an `h × w` frame's values, NaN where invalid, row-major) as this level's buffer.
    pub(super) fn fill_owned(&mut self, value: Vec<f64>, (h, w): (usize, usize)) {
        self.value = value;
        self.set(h, w);
    }

    /// The next coarser level, into `out` (its buffer reused): the mean of each 2×2 block (NaN if
    /// any of its pixels is).
    pub(super) fn coarser_into(&self, out: &mut Level) {
        let (h, w) = (self.h / 2, self.w / 2);
        let value = &mut out.value;
        value.clear();
        value.reserve(h * w);
        if w > 0 {
            let rows = self.value.chunks_exact(2 * self.w);
            for pair in rows.take(h) {
                let (top, bottom) = (&pair[..2 * w], &pair[self.w..self.w + 2 * w]);
                kernels::means(top, bottom, value);
            }
        }
        out.set(h, w);
    }

    /// Bilinear sample at (x, y): NaN if it is outside or one of its four taps is invalid.
    #[inline(always)]
    pub(super) fn sample(&self, x: f64, y: f64) -> f64 {
        if !(x >= 0.0 && y >= 0.0 && x <= self.x_max && y <= self.y_max) {
            return f64::NAN;
        }
        // SAFETY: 0 ≤ x ≤ w − 1 and 0 ≤ y ≤ h − 1 (NaN fails the test above), so both are
        // representable. They are non-negative, so truncation is the floor (`x as usize` would
        // compile to a saturating unsigned conversion, a dozen instructions).
        let (x0, y0) = unsafe { (x.to_int_unchecked::<i64>(), y.to_int_unchecked::<i64>()) };
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let (x0, y0) = (x0 as usize, y0 as usize);
        // The taps at min(x0 + 1, w − 1) and min(y0 + 1, h − 1), as steps from (x0, y0).
        let dx = usize::from(x0 + 1 < self.w);
        let dy = if y0 + 1 < self.h { self.w } else { 0 };
        let i = y0 * self.w + x0;
        debug_assert!(x0 < self.w && y0 < self.h && i + dy + dx < self.value.len());
        // SAFETY: x0 < w and y0 < h, so the farthest tap, i + dy + dx, is at most
        // (h − 1)·w + w − 1 < h·w = len.
        let [a, b, c, d] = unsafe {
            [
                *self.value.get_unchecked(i),
                *self.value.get_unchecked(i + dx),
                *self.value.get_unchecked(i + dy),
                *self.value.get_unchecked(i + dy + dx),
            ]
        };
        let top = a * (1.0 - fx) + b * fx;
        let bottom = c * (1.0 - fx) + d * fx;
        top * (1.0 - fy) + bottom * fy
    }
}
