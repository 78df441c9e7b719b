//! Stage 1, levels: a depth frame becomes L = 256 "nearness" levels over its valid range, with
//! optional median denoising and v-disparity ground removal (the paper removes "ground and noise"
//! before segmentation, section 2.1).

use ndarray::{Array2, ArrayView2, FoldWhile, Zip};

use crate::error::{at_least, check, Error, Result};
use crate::names::named;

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

named!(DepthKind { "auto" => DepthKind::Auto, "disparity" => DepthKind::Disparity, "range" => DepthKind::Range });

/// Stage 1's parameters (`EstimatorConfig`'s `depth_kind`, `denoise`, `ground_removal`,
/// `ground_tolerance`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// How to read the frames' values.
    pub depth_kind: DepthKind,
    /// Median 3×3 over the valid pixels.
    pub denoise: bool,
    /// Remove the ground plane found in the v-disparity image.
    pub ground_removal: bool,
    /// Levels within this distance of the ground line are removed.
    pub ground_tolerance: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            depth_kind: DepthKind::Auto,
            denoise: true,
            ground_removal: false,
            ground_tolerance: 2.0,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            at_least(self.ground_tolerance, 0.0),
            "ground_tolerance",
            ">= 0",
            self.ground_tolerance,
        )
    }
}

/// Gray levels of the paper's disparity images.
pub const L: usize = 256;

/// A depth frame as the caller gave it. `uint8` is the paper's 256-level disparity image; other
/// dtypes are range unless the configuration says disparity (CONVENTIONS, "Depth input").
#[derive(Clone, Copy, Debug)]
pub enum Depth<'a> {
    U8(ArrayView2<'a, u8>),
    U16(ArrayView2<'a, u16>),
    F32(ArrayView2<'a, f32>),
    F64(ArrayView2<'a, f64>),
}

/// A depth frame's levels and validity. Invalid pixels have level 0 and take part in nothing.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Levels {
    pub levels: Array2<u8>,
    pub valid: Array2<bool>,
}

impl Depth<'_> {
    /// This frame, borrowed for as long as `self` is.
    pub fn view(&self) -> Depth<'_> {
        match self {
            Depth::U8(a) => Depth::U8(a.view()),
            Depth::U16(a) => Depth::U16(a.view()),
            Depth::F32(a) => Depth::F32(a.view()),
            Depth::F64(a) => Depth::F64(a.view()),
        }
    }

    /// `(rows, cols)`.
    pub fn dim(&self) -> (usize, usize) {
        match self {
            Depth::U8(a) => a.dim(),
            Depth::U16(a) => a.dim(),
            Depth::F32(a) => a.dim(),
            Depth::F64(a) => a.dim(),
        }
    }

    /// Whether values are disparity (larger = nearer) under `kind`.
    pub fn is_disparity(&self, kind: DepthKind) -> bool {
        kind == DepthKind::Disparity || (kind == DepthKind::Auto && matches!(self, Depth::U8(_)))
    }

    /// Valid pixels: non-zero in integer frames, finite in float frames, and inside `mask`.
    ///
    /// # Errors
    /// `Error::ShapeMismatch` if `mask` has another shape.
    pub fn valid(&self, mask: Option<ArrayView2<bool>>) -> Result<Array2<bool>> {
        let mut valid = Array2::default((0, 0));
        self.valid_into(mask, &mut valid)?;
        Ok(valid)
    }

    /// [`Depth::valid`] into `valid`, whose buffer is reused when it has the frame's shape.
    ///
    /// # Errors
    /// As [`Depth::valid`].
    pub fn valid_into(
        &self,
        mask: Option<ArrayView2<bool>>,
        valid: &mut Array2<bool>,
    ) -> Result<()> {
        let dim = self.dim();
        if let Some(mask) = mask {
            if mask.dim() != dim {
                return Err(Error::ShapeMismatch {
                    what: "mask and depth",
                    expected: dim,
                    got: mask.dim(),
                });
            }
        }
        reshape(valid, dim, false);
        match self {
            Depth::U8(a) => Zip::from(&mut *valid).and(a).for_each(|o, &v| *o = v != 0),
            Depth::U16(a) => Zip::from(&mut *valid).and(a).for_each(|o, &v| *o = v != 0),
            Depth::F32(a) => Zip::from(&mut *valid)
                .and(a)
                .for_each(|o, &v| *o = v.is_finite()),
            Depth::F64(a) => Zip::from(&mut *valid)
                .and(a)
                .for_each(|o, &v| *o = v.is_finite()),
        }
        if let Some(mask) = mask {
            Zip::from(&mut *valid).and(&mask).for_each(|v, &m| *v &= m);
        }
        Ok(())
    }

    /// (min, max) nearness of the valid pixels, or `None` when no pixel is valid.
    pub fn nearness_range(&self, valid: &Array2<bool>, kind: DepthKind) -> Option<(f64, f64)> {
        let (lo, hi) = match self {
            Depth::U8(a) => extremes(a, valid, f64::from),
            Depth::U16(a) => extremes(a, valid, f64::from),
            Depth::F32(a) => extremes(a, valid, f64::from),
            Depth::F64(a) => extremes(a, valid, |v| v),
        }?;
        Some(if self.is_disparity(kind) {
            (lo, hi)
        } else {
            (-hi, -lo)
        })
    }

    /// Whether [`Depth::to_levels`] reads its range: every frame but a uint8 disparity frame,
    /// whose values are its levels.
    pub fn uses_range(&self, kind: DepthKind) -> bool {
        !(matches!(self, Depth::U8(_)) && self.is_disparity(kind))
    }

    /// The frame's levels. A uint8 disparity frame is used as it is; any other frame is stretched
    /// linearly, `round((n − lo) / (hi − lo) · 255)` (half up), over the nearness `range`.
    pub fn to_levels(
        &self,
        valid: &Array2<bool>,
        kind: DepthKind,
        range: Option<(f64, f64)>,
    ) -> Array2<u8> {
        let mut levels = Array2::default((0, 0));
        self.to_levels_into(valid, kind, range, &mut levels);
        levels
    }

    /// [`Depth::to_levels`] into `levels`, whose buffer is reused when it has the frame's shape.
    pub fn to_levels_into(
        &self,
        valid: &Array2<bool>,
        kind: DepthKind,
        range: Option<(f64, f64)>,
        levels: &mut Array2<u8>,
    ) {
        reshape(levels, valid.dim(), 0);
        let Some(out) = levels.as_slice_mut() else {
            unreachable!("reshape gives the standard layout");
        };
        if let (Depth::U8(a), false) = (self, self.uses_range(kind)) {
            fill_valid(a, valid, out, 0, |v| v);
            return;
        }
        let Some((lo, hi)) = range.filter(|(lo, hi)| hi > lo) else {
            out.fill(0);
            return;
        };
        let sign = if self.is_disparity(kind) { 1.0 } else { -1.0 };
        // `round((n − lo) / (hi − lo) · 255)` half up, clamped to 0…255: a saturating conversion
        // truncates, which is the floor here (below 0 it gives 0, as the clamp would; NaN too).
        let level = |n: f64| ((n - lo) / (hi - lo) * 255.0 + 0.5) as u8;
        match self {
            Depth::U8(a) => fill_valid(a, valid, out, 0, |v| level(sign * f64::from(v))),
            Depth::U16(a) => fill_valid(a, valid, out, 0, |v| level(sign * f64::from(v))),
            Depth::F32(a) => fill_valid(a, valid, out, 0, |v| level(sign * f64::from(v))),
            Depth::F64(a) => fill_valid(a, valid, out, 0, |v| level(sign * v)),
        }
    }
}

impl Depth<'_> {
    /// Whether [`Depth::inverse_range_into`] gives this frame's inverse over the nearness
    /// `range`: a range frame, and a range above 0.
    pub fn has_inverse_range(&self, kind: DepthKind, range: Option<(f64, f64)>) -> bool {
        // Nearness is −range: the range runs from −hi to −lo.
        range.is_some_and(|(_, hi)| !self.is_disparity(kind) && hi < 0.0)
    }

    /// A range frame's inverse (its disparity, what a structured-light or stereo sensor measures
    /// with an even error) where `valid`, stretched to 0…255 over the inverse of the nearness
    /// `range` and NaN elsewhere, into `out` (row-major); false, leaving `out` alone, for a
    /// disparity frame or a range that reaches 0 or below.
    pub fn inverse_range_into(
        &self,
        valid: &Array2<bool>,
        kind: DepthKind,
        range: Option<(f64, f64)>,
        out: &mut Vec<f64>,
    ) -> bool {
        let Some((lo, hi)) = range.filter(|_| self.has_inverse_range(kind, range)) else {
            return false;
        };
        let (near, far) = (-1.0 / hi, -1.0 / lo);
        let scale = 255.0 / if near > far { near - far } else { 1.0 };
        let value = |d: f64| (1.0 / d - far) * scale;
        // Every place is written below: a buffer of the frame's length is taken as it is.
        if out.len() != valid.len() {
            out.clear();
            out.resize(valid.len(), f64::NAN);
        }
        match self {
            Depth::U8(a) => fill_valid(a, valid, out, f64::NAN, |v| value(f64::from(v))),
            Depth::U16(a) => fill_valid(a, valid, out, f64::NAN, |v| value(f64::from(v))),
            Depth::F32(a) => fill_valid(a, valid, out, f64::NAN, |v| value(f64::from(v))),
            Depth::F64(a) => fill_valid(a, valid, out, f64::NAN, value),
        }
        true
    }
}

/// The least and greatest of the values where `valid`, as f64, or `None` when none is valid.
/// Valid values are finite (CONVENTIONS, "Depth input"), so they order.
fn extremes<T: Copy + PartialOrd>(
    values: &ArrayView2<T>,
    valid: &Array2<bool>,
    to: impl Fn(T) -> f64,
) -> Option<(f64, f64)> {
    let first = Zip::from(values)
        .and(valid)
        .fold_while(None, |_, &v, &ok| {
            if ok {
                FoldWhile::Done(Some(v))
            } else {
                FoldWhile::Continue(None)
            }
        })
        .into_inner()?;
    let (lo, hi) = match (values.as_slice(), valid.as_slice()) {
        (Some(values), Some(ok)) => extremes_of(values, ok, first),
        _ => extremes_plain(values.iter().zip(valid), first),
    };
    Some((to(lo), to(hi)))
}

/// The least and greatest of `first` and the `values` where `ok` (as long). Invalid values count
/// as `first`: a select and a min (max) a value, which the compiler vectorises; compiled for AVX2
/// too, where the CPU has it (whose unsigned 16-bit minima SSE2 lacks).
fn extremes_of<T: Copy + PartialOrd>(values: &[T], ok: &[bool], first: T) -> (T, T) {
    use extremes_plain as plain;
    crate::avx2::twice!([T: Copy + PartialOrd] (values: &[T], ok: &[bool], first: T) -> (T, T) {
        plain(values.iter().zip(ok), first)
    })
}

/// [`extremes_of`] over (value, valid) pairs, inlined into each build of it.
#[inline(always)]
fn extremes_plain<'a, T: Copy + PartialOrd + 'a>(
    pairs: impl Iterator<Item = (&'a T, &'a bool)>,
    first: T,
) -> (T, T) {
    let (mut lo, mut hi) = (first, first);
    for (&v, &ok) in pairs {
        let v = if ok { v } else { first };
        (lo, hi) = (if v < lo { v } else { lo }, if v > hi { v } else { hi });
    }
    (lo, hi)
}

/// `out[i] = value(values[i])` where `valid`, `invalid` elsewhere, in row-major order (`out` as
/// long as the frame).
fn fill_valid<T: Copy, O: Copy>(
    values: &ArrayView2<T>,
    valid: &Array2<bool>,
    out: &mut [O],
    invalid: O,
    value: impl Fn(T) -> O,
) {
    match (values.as_slice(), valid.as_slice()) {
        (Some(values), Some(ok)) => map_valid(values, ok, out, invalid, value),
        _ => map_valid_plain(values.iter().zip(valid), out, invalid, value),
    }
}

/// `out[i] = value(values[i])` where `ok[i]`, `invalid` elsewhere (all three as long); compiled
/// for AVX2 too, where the CPU has it.
fn map_valid<T: Copy, O: Copy>(
    values: &[T],
    ok: &[bool],
    out: &mut [O],
    invalid: O,
    value: impl Fn(T) -> O,
) {
    use map_valid_plain as plain;
    crate::avx2::twice!([T: Copy, O: Copy] (
        values: &[T],
        ok: &[bool],
        out: &mut [O],
        invalid: O,
        value: impl Fn(T) -> O,
    ) {
        plain(values.iter().zip(ok), out, invalid, value)
    })
}

/// [`map_valid`] over (value, valid) pairs, inlined into each build of it.
#[inline(always)]
fn map_valid_plain<'a, T: Copy + 'a, O: Copy>(
    pairs: impl Iterator<Item = (&'a T, &'a bool)>,
    out: &mut [O],
    invalid: O,
    value: impl Fn(T) -> O,
) {
    // `value` is taken of every pixel and then selected, so the loop vectorises: a branch
    // around it would not.
    for (o, (&v, &ok)) in out.iter_mut().zip(pairs) {
        let x = value(v);
        *o = if ok { x } else { invalid };
    }
}

/// Gives `a` the shape `dim`, reusing its buffer when it has that shape already (its values are
/// then left as they were, for the caller to overwrite), else a new one filled with `fill`.
pub fn reshape<T: Clone>(a: &mut Array2<T>, dim: (usize, usize), fill: T) {
    if a.dim() != dim || !a.is_standard_layout() {
        *a = Array2::from_elem(dim, fill);
    }
}

/// Reusable buffers of stage 1: the median's padded frame and result, the ground's rows.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    padded: Vec<u8>,
    invalid: Vec<u8>,
    column: Vec<u8>,
    median: Array2<u8>,
    rows: Vec<(f64, f64)>,
}

/// Median of the valid pixels in each valid pixel's 3×3 window (the lower median for an even
/// count). Invalid pixels stay invalid and never vote.
///
/// Every window is done alike, without branches, so that the compiler vectorises the rows: the
/// frame is padded by one invalid pixel on each side, invalid places read as 0, and the nine
/// values are sorted by a network. With m of the nine places invalid, the sorted window is m
/// zeros followed by the 9 − m valid values in order (0 is the least level, so ties do not
/// matter), and the lower median of those is at index m + (8 − m) / 2 = (8 + m) / 2.
pub fn median3x3(levels: &Array2<u8>, valid: &Array2<bool>) -> Array2<u8> {
    let mut out = Array2::zeros((0, 0));
    median3x3_into(levels, valid, &mut out, &mut Scratch::default());
    out
}

/// [`median3x3`] into `out` (reused when it has the frame's shape), with `scratch`'s buffers;
/// compiled for AVX2 too (32 levels a vector), where the CPU has it.
pub fn median3x3_into(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    out: &mut Array2<u8>,
    scratch: &mut Scratch,
) {
    crate::avx2::twice!([] (
        levels: &Array2<u8>,
        valid: &Array2<bool>,
        out: &mut Array2<u8>,
        scratch: &mut Scratch,
    ) {
        median3x3_plain(levels, valid, out, scratch)
    })
}

/// [`median3x3_into`], inlined into each build of it.
#[inline(always)]
fn median3x3_plain(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    out: &mut Array2<u8>,
    scratch: &mut Scratch,
) {
    let (h, w) = levels.dim();
    let (wp, hp) = (w + 2, h + 2);
    reshape(out, (h, w), 0);
    // The padded frame: levels (0 where invalid), and 1 where invalid. Every place is written
    // below (the border here, the inside row by row), so the reused buffers start dirty.
    let (padded, invalid) = (&mut scratch.padded, &mut scratch.invalid);
    padded.resize(wp * hp, 0);
    invalid.resize(wp * hp, 1);
    let (levels, valid) = (levels.as_standard_layout(), valid.as_standard_layout());
    let (Some(l), Some(v), Some(o)) = (levels.as_slice(), valid.as_slice(), out.as_slice_mut())
    else {
        out.fill(0);
        return;
    };
    for y in [0, hp - 1] {
        padded[y * wp..(y + 1) * wp].fill(0);
        invalid[y * wp..(y + 1) * wp].fill(1);
    }
    for y in 1..hp - 1 {
        for x in [y * wp, y * wp + wp - 1] {
            (padded[x], invalid[x]) = (0, 1);
        }
    }
    for y in 0..h {
        let i = (y + 1) * wp + 1;
        let (prow, irow) = (&mut padded[i..i + w], &mut invalid[i..i + w]);
        let (lrow, vrow) = (&l[y * w..(y + 1) * w], &v[y * w..(y + 1) * w]);
        for x in 0..w {
            // Masks rather than branches, so that the loop vectorises.
            let ok = u8::from(vrow[x]);
            prow[x] = lrow[x] & ok.wrapping_neg();
            irow[x] = 1 - ok;
        }
    }
    let (padded, invalid) = (&scratch.padded, &scratch.invalid);
    let column = &mut scratch.column; // invalid places in each column of the row's windows
    column.resize(wp, 0);
    for (y, row) in o.chunks_exact_mut(w.max(1)).enumerate() {
        let rows = [0, 1, 2].map(|k| &padded[(y + k) * wp..(y + k + 1) * wp]);
        let inv = [0, 1, 2].map(|k| &invalid[(y + k) * wp..(y + k + 1) * wp]);
        for (((c, &i0), &i1), &i2) in column.iter_mut().zip(inv[0]).zip(inv[1]).zip(inv[2]) {
            *c = i0 + i1 + i2;
        }
        // Place (dy, dx) of the window centred on x is index x of `tap(dy, dx)`: slices of one
        // length w, so that the loop has no bounds checks.
        let tap = |dy: usize, dx: usize| &rows[dy][dx..dx + w];
        let (t0, t1, t2) = (tap(0, 0), tap(0, 1), tap(0, 2));
        let (t3, t4, t5) = (tap(1, 0), tap(1, 1), tap(1, 2));
        let (t6, t7, t8) = (tap(2, 0), tap(2, 1), tap(2, 2));
        let (m0, m1, m2) = (&column[..w], &column[1..=w], &column[2..w + 2]);
        let centre_invalid = &inv[1][1..=w];
        let row = &mut row[..w];
        for x in 0..w {
            let mut p = [
                t0[x], t1[x], t2[x], t3[x], t4[x], t5[x], t6[x], t7[x], t8[x],
            ];
            sort9(&mut p);
            let m = m0[x] + m1[x] + m2[x];
            let mut median = p[4];
            median = if m >= 2 { p[5] } else { median };
            median = if m >= 4 { p[6] } else { median };
            median = if m >= 6 { p[7] } else { median };
            median = if m >= 8 { p[8] } else { median };
            row[x] = if centre_invalid[x] != 0 { 0 } else { median };
        }
    }
}

/// Sorts nine values in place by a 25-exchange network, each exchange branch-free, written out
/// so that the whole network stays in registers.
#[inline(always)]
fn sort9(p: &mut [u8; 9]) {
    macro_rules! x {
        ($a:literal, $b:literal) => {
            (p[$a], p[$b]) = (p[$a].min(p[$b]), p[$a].max(p[$b]));
        };
    }
    x!(0, 1);
    x!(3, 4);
    x!(6, 7);
    x!(1, 2);
    x!(4, 5);
    x!(7, 8);
    x!(0, 1);
    x!(3, 4);
    x!(6, 7);
    x!(0, 3);
    x!(3, 6);
    x!(0, 3);
    x!(1, 4);
    x!(4, 7);
    x!(1, 4);
    x!(2, 5);
    x!(5, 8);
    x!(2, 5);
    x!(1, 3);
    x!(5, 7);
    x!(2, 6);
    x!(4, 6);
    x!(2, 4);
    x!(2, 3);
    x!(5, 6);
}

/// The ground plane's line `level = a·row + b` in the v-disparity image, with the first row that
/// supports it, or `None`.
///
/// The ground is the surface whose nearness grows steadily towards the bottom of the frame, so in
/// the v-disparity image (a histogram of levels per row) it is a sloping line. Candidate rows are
/// those in the lower half whose most common level (the lowest on ties) holds at least 1/8 of the
/// row; a least-squares line through (row, mode) is refitted twice, keeping the rows within
/// `max(tolerance, 1)` levels of it. It is the ground if its slope is positive and at least 1/8
/// of the rows support it.
pub fn ground_line(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    tolerance: f64,
) -> Option<(f64, f64, usize)> {
    ground_line_with(levels, valid, tolerance, &mut Vec::new())
}

/// [`ground_line`] with a reused buffer for the candidate rows.
fn ground_line_with(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    tolerance: f64,
    rows: &mut Vec<(f64, f64)>,
) -> Option<(f64, f64, usize)> {
    let (h, w) = levels.dim();
    rows.clear();
    for y in h.div_ceil(2)..h {
        let mut counts = [0usize; L];
        for x in 0..w {
            if valid[[y, x]] {
                counts[levels[[y, x]] as usize] += 1;
            }
        }
        let mut mode = 0;
        for g in 1..L {
            if counts[g] > counts[mode] {
                mode = g;
            }
        }
        if mode > 0 && 8 * counts[mode] >= w {
            rows.push((y as f64, mode as f64));
        }
    }
    let need = (h / 8).max(2);
    let mut fit = None;
    for _ in 0..3 {
        if rows.len() < need {
            return None;
        }
        let n = rows.len() as f64;
        let (mut sy, mut sd, mut syy, mut syd) = (0.0, 0.0, 0.0, 0.0);
        for &(y, d) in rows.iter() {
            sy += y;
            sd += d;
            syy += y * y;
            syd += y * d;
        }
        let den = n * syy - sy * sy;
        if den == 0.0 {
            return None;
        }
        let a = (n * syd - sy * sd) / den;
        let b = (sd - a * sy) / n;
        fit = Some((a, b));
        rows.retain(|&(y, d)| (d - (a * y + b)).abs() <= tolerance.max(1.0));
    }
    let (a, b) = fit?;
    let top = rows.iter().map(|&(y, _)| y as usize).min()?;
    (a > 0.0 && rows.len() >= need).then_some((a, b, top))
}

/// Removes the ground found by [`ground_line`] from `valid`: the pixels at or below its first
/// row whose level is within `tolerance` of the line.
pub fn remove_ground(levels: &Array2<u8>, valid: &mut Array2<bool>, tolerance: f64) {
    remove_ground_with(levels, valid, tolerance, &mut Vec::new());
}

/// [`remove_ground`] with a reused buffer for [`ground_line`]'s rows.
fn remove_ground_with(
    levels: &Array2<u8>,
    valid: &mut Array2<bool>,
    tolerance: f64,
    rows: &mut Vec<(f64, f64)>,
) {
    if let Some((a, b, top)) = ground_line_with(levels, valid, tolerance, rows) {
        let (h, w) = levels.dim();
        for y in top..h {
            let line = a * y as f64 + b;
            for x in 0..w {
                if (f64::from(levels[[y, x]]) - line).abs() <= tolerance {
                    valid[[y, x]] = false;
                }
            }
        }
    }
}

/// Stage 1 in full: the levels and validity of one frame, after optional denoising and ground
/// removal, over the nearness `range` (shared by the two frames of a pair).
///
/// # Errors
/// `Error::ShapeMismatch` if `mask` has another shape than `depth`.
pub fn prepare(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    params: &Params,
    range: Option<(f64, f64)>,
) -> Result<Levels> {
    let mut out = Levels::default();
    depth.valid_into(mask, &mut out.valid)?;
    levels_into(depth, params, range, &mut out, &mut Scratch::default());
    Ok(out)
}

/// [`prepare`] after its first step: `out.valid` holds the frame's validity ([`Depth::valid`]),
/// and the levels are made into `out.levels`, reusing its array and `scratch`'s buffers (once
/// they have the frame's shape, nothing is allocated).
pub fn levels_into(
    depth: &Depth,
    params: &Params,
    range: Option<(f64, f64)>,
    out: &mut Levels,
    scratch: &mut Scratch,
) {
    let Levels { levels, valid } = out;
    depth.to_levels_into(valid, params.depth_kind, range, levels);
    if params.denoise {
        let mut median = std::mem::take(&mut scratch.median);
        median3x3_into(levels, valid, &mut median, scratch);
        // The median becomes the levels; the old levels' buffer is the next median's.
        std::mem::swap(levels, &mut median);
        scratch.median = median;
    }
    if params.ground_removal {
        remove_ground_with(levels, valid, params.ground_tolerance, &mut scratch.rows);
        Zip::from(levels).and(&*valid).for_each(|l, &ok| {
            if !ok {
                *l = 0;
            }
        });
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn uint8_disparity_is_used_as_is() {
        let d = array![[0u8, 10], [200, 255]];
        let dep = Depth::U8(d.view());
        let v = dep.valid(None).unwrap();
        assert_eq!(v, array![[false, true], [true, true]]);
        assert_eq!(dep.to_levels(&v, DepthKind::Auto, None), d);
    }

    #[test]
    fn range_is_inverted_and_stretched() {
        let d = array![[1000u16, 2000], [3000, 0]];
        let dep = Depth::U16(d.view());
        let v = dep.valid(None).unwrap();
        let r = dep.nearness_range(&v, DepthKind::Auto);
        assert_eq!(r, Some((-3000.0, -1000.0)));
        // nearest (1000 mm) is level 255, farthest level 0, half-way rounds half up to 128
        assert_eq!(
            dep.to_levels(&v, DepthKind::Auto, r),
            array![[255u8, 128], [0, 0]]
        );
    }

    #[test]
    fn the_vectorised_loops_are_their_plain_builds_and_the_plain_answer() {
        // Pseudo-random u16 values and validity, of a length that is no multiple of a lane.
        let mut rng = crate::testing::Rng(0x9e37_79b9_7f4a_7c15);
        let mut next = move || rng.next();
        let n = 1003;
        let values: Vec<u16> = (0..n).map(|_| (next() >> 20) as u16).collect();
        let ok: Vec<bool> = (0..n).map(|_| next() % 4 != 0).collect();
        let first = *values.iter().zip(&ok).find(|(_, &k)| k).unwrap().0;
        let valid = || values.iter().zip(&ok).filter(|(_, &k)| k).map(|(&v, _)| v);
        let expected = (valid().min().unwrap(), valid().max().unwrap());
        assert_eq!(extremes_of(&values, &ok, first), expected);
        assert_eq!(extremes_plain(values.iter().zip(&ok), first), expected);
        let value = |v: u16| 1.0 / (f64::from(v) + 1.0);
        let (mut a, mut b) = (vec![0.0; n], vec![0.0; n]);
        map_valid(&values, &ok, &mut a, f64::NAN, value);
        map_valid_plain(values.iter().zip(&ok), &mut b, f64::NAN, value);
        for ((a, b), (&v, &k)) in a.iter().zip(&b).zip(values.iter().zip(&ok)) {
            let want = if k { value(v) } else { f64::NAN };
            assert_eq!(a.to_bits(), want.to_bits());
            assert_eq!(b.to_bits(), want.to_bits());
        }
    }

    #[test]
    fn range_is_aligned_on_its_inverse_and_disparity_is_not() {
        let a: Array2<u16> = array![[1000, 2000], [0, 4000]];
        let d = Depth::U16(a.view());
        let valid = d.valid(None).unwrap();
        let range = d.nearness_range(&valid, DepthKind::Auto);
        let mut out = Vec::new();
        assert!(d.inverse_range_into(&valid, DepthKind::Auto, range, &mut out));
        // 1/1000 is the nearest (255), 1/4000 the farthest (0), 1/2000 a third of the way up.
        assert!((out[0] - 255.0).abs() < 1e-9 && (out[1] - 255.0 / 3.0).abs() < 1e-9);
        assert!(out[2].is_nan() && out[3].abs() < 1e-9);
        // A reused buffer of any length and values gives the same.
        for mut reused in [vec![7.0; 4], vec![7.0; 3], vec![7.0; 9]] {
            assert!(d.inverse_range_into(&valid, DepthKind::Auto, range, &mut reused));
            let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
            assert_eq!(bits(&reused), bits(&out));
        }
        assert!(!d.inverse_range_into(&valid, DepthKind::Disparity, range, &mut out));
        let f: Array2<f64> = array![[-1.0, 2.0]];
        let d = Depth::F64(f.view());
        let valid = d.valid(None).unwrap();
        let range = d.nearness_range(&valid, DepthKind::Auto);
        assert!(!d.inverse_range_into(&valid, DepthKind::Auto, range, &mut out));
    }

    #[test]
    fn float_nan_and_inf_are_invalid() {
        let d = array![[f64::NAN, 1.0], [f64::INFINITY, 2.0]];
        let v = Depth::F64(d.view()).valid(None).unwrap();
        assert_eq!(v, array![[false, true], [false, true]]);
    }

    #[test]
    fn mask_shape_is_checked() {
        let d = array![[1u8, 2]];
        let m = array![[true], [true]];
        assert!(matches!(
            Depth::U8(d.view()).valid(Some(m.view())),
            Err(Error::ShapeMismatch { .. })
        ));
    }

    #[test]
    fn median_ignores_invalid_pixels() {
        let l = array![[10u8, 10, 10], [10, 99, 10], [10, 10, 0]];
        let v = l.mapv(|x| x != 0);
        let m = median3x3(&l, &v);
        assert_eq!(m[[1, 1]], 10);
        assert_eq!(m[[2, 2]], 0);
        // a corner pixel with 4 valid values (10, 10, 10, 99) takes the lower median
        assert_eq!(m[[0, 0]], 10);
    }

    #[test]
    fn median_is_the_sorted_median_of_every_window() {
        // Few distinct values (many ties, and the extremes 0 and 255 that pad incomplete
        // windows) and some invalid pixels, against a plain sort.
        let mut state = 7u32;
        let mut next = || {
            state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            state >> 24
        };
        for (h, w) in [(1, 1), (2, 5), (3, 3), (17, 23), (40, 9), (6, 101)] {
            let l = Array2::from_shape_fn((h, w), |_| match (next() % 8) as u8 {
                r @ 0..4 => r,
                r => 248 + r, // 252 … 255
            });
            let v = Array2::from_shape_fn((h, w), |_| next() % 10 != 0);
            let m = median3x3(&l, &v);
            // The plain build too (the dispatcher's, on a CPU with AVX2).
            let mut plain = Array2::zeros((0, 0));
            median3x3_plain(&l, &v, &mut plain, &mut Scratch::default());
            assert_eq!(plain, m, "{h}×{w}");
            for y in 0..h {
                for x in 0..w {
                    let mut win: Vec<u8> = (y.saturating_sub(1)..(y + 2).min(h))
                        .flat_map(|yy| {
                            (x.saturating_sub(1)..(x + 2).min(w)).map(move |xx| (yy, xx))
                        })
                        .filter(|&p| v[p])
                        .map(|p| l[p])
                        .collect();
                    win.sort_unstable();
                    let want = if v[[y, x]] {
                        win[(win.len() - 1) / 2]
                    } else {
                        0
                    };
                    assert_eq!(m[[y, x]], want, "({y}, {x}) of {h}×{w}");
                }
            }
        }
    }

    #[test]
    fn sort9_sorts_every_input() {
        // A network that sorts every 0/1 input sorts every input (the 0–1 principle).
        for bits in 0u32..512 {
            let mut p: [u8; 9] = std::array::from_fn(|k| ((bits >> k) & 1) as u8);
            let mut want = p;
            want.sort_unstable();
            sort9(&mut p);
            assert_eq!(p, want, "{bits:09b}");
        }
    }

    #[test]
    fn ground_ramp_is_found_and_removed() {
        let (h, w) = (64, 40);
        let mut l = Array2::from_elem((h, w), 30u8);
        for y in 32..h {
            for x in 0..w {
                l[[y, x]] = (2 * y) as u8; // the floor: nearer further down
            }
        }
        for y in 20..60 {
            for x in 15..25 {
                l[[y, x]] = 200; // an object standing on it
            }
        }
        let mut v = Array2::from_elem((h, w), true);
        let (a, b, top) = ground_line(&l, &v, 2.0).unwrap();
        assert!((a - 2.0).abs() < 1e-9 && b.abs() < 1e-6 && top == 32);
        remove_ground(&l, &mut v, 2.0);
        assert!(!v[[50, 0]] && v[[50, 20]] && v[[10, 0]]);
    }

    #[test]
    fn no_ground_in_a_flat_scene() {
        let l = Array2::from_elem((32, 32), 50u8);
        let v = Array2::from_elem((32, 32), true);
        assert_eq!(ground_line(&l, &v, 2.0), None);
    }

    // ---------------------------------------------------------------- property tests

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        /// An owned depth frame of any dtype.
        #[derive(Clone, Debug)]
        enum Frame {
            U8(Array2<u8>),
            U16(Array2<u16>),
            F32(Array2<f32>),
            F64(Array2<f64>),
        }

        impl Frame {
            fn depth(&self) -> Depth<'_> {
                match self {
                    Frame::U8(a) => Depth::U8(a.view()),
                    Frame::U16(a) => Depth::U16(a.view()),
                    Frame::F32(a) => Depth::F32(a.view()),
                    Frame::F64(a) => Depth::F64(a.view()),
                }
            }
        }

        /// A `rows × cols` array of `values`, with `rows, cols` in 0..=12.
        fn array_of<T: std::fmt::Debug>(
            values: impl Strategy<Value = T> + Clone,
        ) -> impl Strategy<Value = Array2<T>> {
            (0usize..=12, 0usize..=12).prop_flat_map(move |(h, w)| {
                prop::collection::vec(values.clone(), h * w)
                    .prop_map(move |v| Array2::from_shape_vec((h, w), v).unwrap())
            })
        }

        /// uint16 range values: some invalid zeros, clusters of small values, anything.
        fn u16_value() -> impl Strategy<Value = u16> + Clone {
            prop_oneof![1 => Just(0u16), 3 => 1u16..40, 2 => any::<u16>()]
        }

        fn frame() -> impl Strategy<Value = Frame> {
            prop_oneof![
                array_of(any::<u8>()).prop_map(Frame::U8),
                array_of(u16_value()).prop_map(Frame::U16),
                array_of(any::<f32>()).prop_map(Frame::F32),
                array_of(prop_oneof![3 => -1e4..1e4f64, 1 => any::<f64>()]).prop_map(Frame::F64),
            ]
        }

        fn kind() -> impl Strategy<Value = DepthKind> {
            prop::sample::select(vec![
                DepthKind::Auto,
                DepthKind::Disparity,
                DepthKind::Range,
            ])
        }

        /// A random mask of shape `dim` (or none).
        fn mask(dim: (usize, usize)) -> impl Strategy<Value = Option<Array2<bool>>> {
            prop::option::of(
                prop::collection::vec(prop::bool::weighted(0.8), dim.0 * dim.1)
                    .prop_map(move |v| Array2::from_shape_vec(dim, v).unwrap()),
            )
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn levels_are_zero_wherever_invalid(
                (frame, mask) in frame().prop_flat_map(|f| {
                    let dim = f.depth().dim();
                    (Just(f), mask(dim))
                }),
                kind in kind(),
                other_range in prop::option::of((any::<f64>(), any::<f64>())),
                use_own_range in any::<bool>(),
            ) {
                let depth = frame.depth();
                let valid = depth.valid(mask.as_ref().map(|m| m.view())).unwrap();
                let range = if use_own_range {
                    depth.nearness_range(&valid, kind)
                } else {
                    other_range
                };
                let levels = depth.to_levels(&valid, kind, range);
                prop_assert_eq!(levels.dim(), valid.dim());
                for (&l, &ok) in levels.iter().zip(&valid) {
                    prop_assert!(ok || l == 0, "invalid pixel at level {}", l);
                }
            }

            #[test]
            fn uint16_range_levels_run_from_nearest_255_to_farthest_0(
                (range_frame, mask) in array_of(u16_value()).prop_flat_map(|a| {
                    let dim = a.dim();
                    (Just(a), mask(dim))
                }),
                kind in prop::sample::select(vec![DepthKind::Auto, DepthKind::Range]),
            ) {
                let depth = Depth::U16(range_frame.view());
                let valid = depth.valid(mask.as_ref().map(|m| m.view())).unwrap();
                let range = depth.nearness_range(&valid, kind);
                let levels = depth.to_levels(&valid, kind, range);
                let pixels: Vec<(u16, u8)> = range_frame
                    .iter()
                    .zip(&levels)
                    .zip(&valid)
                    .filter(|&(_, &ok)| ok)
                    .map(|((&d, &l), _)| (d, l))
                    .collect();
                let nearest = pixels.iter().map(|p| p.0).min();
                let farthest = pixels.iter().map(|p| p.0).max();
                if let (Some(near), Some(far)) = (nearest, farthest) {
                    if near != far {
                        for &(d, l) in &pixels {
                            if d == near {
                                prop_assert_eq!(l, 255, "nearest {} mm", d);
                            }
                            if d == far {
                                prop_assert_eq!(l, 0, "farthest {} mm", d);
                            }
                        }
                    }
                }
                for &(d, l) in &pixels {
                    for &(e, m) in &pixels {
                        prop_assert!(
                            d <= e || l <= m,
                            "{} mm at level {} but {} mm at level {}", d, l, e, m
                        );
                    }
                }
            }
        }
    }
}
