//! The working resolution, beyond the paper: a frame of more than `max_pixels` pixels is
//! estimated on the robust means of its valid pixels over 2×2 blocks, halved again while it is still
//! too large, and the motion found is carried back to the frame exactly.
//!
//! A block's mean is over its valid pixels (in its mask, non-zero or finite, CONVENTIONS "Depth
//! input"), without the lowest and highest of three or four, so that an impulse (a spurious far
//! reading, which a RealSense gives on a few per cent of its pixels) is left out; a block with
//! none is invalid (0 in an integer frame, NaN in a float one). A halving
//! drops an odd last row or column. One halving down, the block whose pixels are `2x, 2x + 1`
//! sits at `x`, so a frame coordinate `X` is `2x + 0.5`; after `k` halvings `X = 2ᵏx + (2ᵏ − 1)/2`.

use ndarray::{Array2, ArrayView2};

use crate::error::{Error, Result};
use crate::levels::{reshape, Depth};

/// The working resolution's parameter (`EstimatorConfig`'s `max_pixels`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    /// Frames are halved while they have more pixels than this (and both sides stay at least 32,
    /// and at least what the wavelet decomposition needs); 0 never halves them.
    pub max_pixels: usize,
}

impl Default for Params {
    /// A VGA frame (640 × 480) is estimated at 320 × 240.
    fn default() -> Self {
        Params { max_pixels: 80_000 }
    }
}

impl Params {
    /// How many times a frame of `(rows, cols)` is halved, keeping both sides at least
    /// `min_side` (and 32).
    pub fn halvings(&self, (h, w): (usize, usize), min_side: usize) -> u32 {
        let min_side = min_side.max(32);
        let mut k = 0;
        while self.max_pixels > 0
            && k < 16
            && (h >> k).saturating_mul(w >> k) > self.max_pixels
            && (h >> (k + 1)) >= min_side
            && (w >> (k + 1)) >= min_side
        {
            k += 1;
        }
        k
    }
}

/// A pixel value a frame can hold.
trait Value: Copy + PartialOrd {
    /// The sum of block values is kept in this.
    type Sum: Copy + Default + std::ops::AddAssign + std::ops::SubAssign;
    fn valid(self) -> bool;
    /// The value to sum where `ok`, else nothing (0).
    fn masked(self, ok: bool) -> Self::Sum;
    /// The mean of `n ≤ 2` values summing to `sum` (invalid for none): a block's, trimmed.
    fn mean(sum: Self::Sum, n: u32) -> Self;
    const INVALID: Self;
    /// Bounds no valid value is beyond.
    const LOWEST: Self;
    const HIGHEST: Self;
}

macro_rules! integer_value {
    ($t:ty) => {
        impl Value for $t {
            type Sum = u32;
            fn valid(self) -> bool {
                self != 0
            }
            fn masked(self, ok: bool) -> u32 {
                u32::from(self) * u32::from(ok)
            }
            fn mean(sum: u32, n: u32) -> $t {
                // Rounded half up, with no branch and no division: `sum` for one, `(sum + 1) / 2`
                // for two, and 0 (invalid) for none, whose sum is 0.
                debug_assert!(n <= 2);
                let half = n >> 1;
                ((sum + half) >> half) as $t
            }
            const INVALID: $t = 0;
            const LOWEST: $t = 0;
            const HIGHEST: $t = <$t>::MAX;
        }
    };
}
integer_value!(u8);
integer_value!(u16);

macro_rules! float_value {
    ($t:ty) => {
        impl Value for $t {
            type Sum = f64;
            fn valid(self) -> bool {
                self.is_finite()
            }
            fn masked(self, ok: bool) -> f64 {
                if ok {
                    f64::from(self)
                } else {
                    0.0
                }
            }
            fn mean(sum: f64, n: u32) -> $t {
                // A mean too large for the type is not finite, and so invalid; so is none.
                if n == 0 {
                    <$t>::NAN
                } else {
                    (sum / f64::from(n)) as $t
                }
            }
            const INVALID: $t = <$t>::NAN;
            const LOWEST: $t = <$t>::NEG_INFINITY;
            const HIGHEST: $t = <$t>::INFINITY;
        }
    };
}
float_value!(f32);
float_value!(f64);

/// The mean of a 2×2 block's values that are valid and `ok` (in the order given), without the
/// lowest and the highest when three or four are: the median of three, the mean of the middle
/// two of four.
#[inline(always)]
fn block<T: Value>(values: [T; 4], ok: [bool; 4]) -> T {
    let (mut sum, mut n) = (T::Sum::default(), 0u32);
    // The lowest and highest valid value, by selects rather than branches (a block with none
    // keeps the bounds, and is not trimmed).
    let (mut lo, mut hi) = (T::HIGHEST, T::LOWEST);
    for (v, ok) in values.into_iter().zip(ok) {
        let ok = ok & v.valid();
        sum += v.masked(ok);
        n += u32::from(ok);
        let (low, high) = if ok { (v, v) } else { (T::HIGHEST, T::LOWEST) };
        lo = if low < lo { low } else { lo };
        hi = if high > hi { high } else { hi };
    }
    // Without its lowest and highest of three or four: one impulse a block (a spurious far
    // reading, say) is left out.
    let trim = n >= 3;
    sum -= lo.masked(trim);
    sum -= hi.masked(trim);
    n -= 2 * u32::from(trim);
    T::mean(sum, n)
}

/// `src` halved into `out`: each 2×2 block's [`block`] mean over its valid pixels in `mask`
/// (row-major, as long as `src`, if given). Compiled for AVX2 too, where the CPU has it (the
/// same operations, vectorised).
fn halve<T: Value>(src: ArrayView2<T>, mask: Option<&[bool]>, out: &mut Array2<T>) {
    crate::avx2::twice!([T: Value] (src: ArrayView2<T>, mask: Option<&[bool]>, out: &mut Array2<T>) {
        halve_plain(src, mask, out)
    })
}

/// [`halve`], inlined into each build of it.
#[inline(always)]
fn halve_plain<T: Value>(src: ArrayView2<T>, mask: Option<&[bool]>, out: &mut Array2<T>) {
    let (h, w) = (src.nrows() / 2, src.ncols() / 2);
    reshape(out, (h, w), T::INVALID);
    let src = src.as_standard_layout();
    let cols = src.ncols();
    let (Some(values), Some(o)) = (src.as_slice(), out.as_slice_mut()) else {
        unreachable!("standard layout");
    };
    for (y, o) in o.chunks_exact_mut(w.max(1)).take(h).enumerate() {
        let (top, bottom) = (
            &values[2 * y * cols..][..2 * w],
            &values[(2 * y + 1) * cols..][..2 * w],
        );
        // By index, so that the compiler sees the interleaved loads and vectorises the loop.
        match mask {
            None => {
                for (x, o) in o.iter_mut().enumerate() {
                    let (t, b) = (&top[2 * x..2 * x + 2], &bottom[2 * x..2 * x + 2]);
                    *o = block([t[0], t[1], b[0], b[1]], [true; 4]);
                }
            }
            Some(mask) => {
                let (tm, bm) = (
                    &mask[2 * y * cols..][..2 * w],
                    &mask[(2 * y + 1) * cols..][..2 * w],
                );
                for (x, o) in o.iter_mut().enumerate() {
                    let (t, b) = (&top[2 * x..2 * x + 2], &bottom[2 * x..2 * x + 2]);
                    let (p, q) = (&tm[2 * x..2 * x + 2], &bm[2 * x..2 * x + 2]);
                    *o = block([t[0], t[1], b[0], b[1]], [p[0], p[1], q[0], q[1]]);
                }
            }
        }
    }
}

/// `src` (inside `mask`) halved `k ≥ 1` times into `out`, by way of `spare`.
fn halvings<T: Value>(
    src: ArrayView2<T>,
    mask: Option<ArrayView2<bool>>,
    k: u32,
    out: &mut Array2<T>,
    spare: &mut Array2<T>,
) {
    let mask = mask.as_ref().map(|m| m.as_standard_layout());
    halve(src, mask.as_ref().and_then(|m| m.as_slice()), out);
    for _ in 1..k {
        // A halved frame's invalid blocks are invalid values: no mask is left to apply.
        std::mem::swap(out, spare);
        halve(spare.view(), None, out);
    }
}

/// A frame of the dtype it came in: a halved one, or one kept to compare with the next.
#[derive(Clone, Debug)]
pub enum Reduced {
    U8(Array2<u8>),
    U16(Array2<u16>),
    F32(Array2<f32>),
    F64(Array2<f64>),
}

impl Default for Reduced {
    fn default() -> Self {
        Reduced::U8(Array2::default((0, 0)))
    }
}

impl Reduced {
    /// The frame, to estimate on.
    pub fn depth(&self) -> Depth<'_> {
        match self {
            Reduced::U8(a) => Depth::U8(a.view()),
            Reduced::U16(a) => Depth::U16(a.view()),
            Reduced::F32(a) => Depth::F32(a.view()),
            Reduced::F64(a) => Depth::F64(a.view()),
        }
    }

    /// Makes this a copy of `depth`, its buffer reused when it has the frame's dtype and shape.
    pub fn keep(&mut self, depth: &Depth) {
        macro_rules! copy {
            ($variant:ident, $a:expr) => {{
                if let Reduced::$variant(o) = self {
                    reshape(o, $a.dim(), Default::default());
                    o.assign($a);
                } else {
                    *self = Reduced::$variant($a.to_owned());
                }
            }};
        }
        match depth {
            Depth::U8(a) => copy!(U8, a),
            Depth::U16(a) => copy!(U16, a),
            Depth::F32(a) => copy!(F32, a),
            Depth::F64(a) => copy!(F64, a),
        }
    }

    /// Whether this holds the values of `depth`, of its dtype and shape (a NaN equals nothing).
    pub fn holds(&self, depth: &Depth) -> bool {
        match (self, depth) {
            (Reduced::U8(o), Depth::U8(a)) => same(o, a),
            (Reduced::U16(o), Depth::U16(a)) => same(o, a),
            (Reduced::F32(o), Depth::F32(a)) => same(o, a),
            (Reduced::F64(o), Depth::F64(a)) => same(o, a),
            _ => false,
        }
    }
}

/// Whether two frames have the same shape and values (a slice comparison, a `memcmp` for
/// integers, where both are contiguous).
fn same<T: PartialEq>(a: &Array2<T>, b: &ArrayView2<T>) -> bool {
    a.dim() == b.dim()
        && match (a.as_slice(), b.as_slice()) {
            (Some(x), Some(y)) => x == y,
            _ => a == b,
        }
}

/// The buffers of one frame's reduction: a spare frame of the result's dtype.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    spare: Reduced,
}

/// `depth` (inside `mask`) halved `k ≥ 1` times into `out`, whose buffers are reused when they
/// are of the frame's dtype.
///
/// # Errors
/// `Error::ShapeMismatch` if `mask` has another shape than `depth`.
pub fn reduce_into(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    k: u32,
    out: &mut Reduced,
    scratch: &mut Scratch,
) -> Result<()> {
    if let Some(m) = mask.filter(|m| m.dim() != depth.dim()) {
        return Err(Error::ShapeMismatch {
            what: "mask and depth",
            expected: depth.dim(),
            got: m.dim(),
        });
    }
    macro_rules! run {
        ($variant:ident, $a:expr) => {{
            if !matches!(out, Reduced::$variant(_)) {
                *out = Reduced::$variant(Array2::default((0, 0)));
            }
            if !matches!(scratch.spare, Reduced::$variant(_)) {
                scratch.spare = Reduced::$variant(Array2::default((0, 0)));
            }
            if let (Reduced::$variant(o), Reduced::$variant(s)) = (&mut *out, &mut scratch.spare) {
                halvings(*$a, mask, k, o, s);
            }
        }};
    }
    match depth {
        Depth::U8(a) => run!(U8, a),
        Depth::U16(a) => run!(U16, a),
        Depth::F32(a) => run!(F32, a),
        Depth::F64(a) => run!(F64, a),
    }
    Ok(())
}

/// Where the frame's coordinates map to: `X = s·x + p`, with `s = 2ᵏ` and `p = (s − 1)/2`.
fn scale_offset(k: u32) -> (f64, f64) {
    let s = f64::from(1u32 << k);
    (s, (s - 1.0) / 2.0)
}

/// The translation that, with the rotation `theta_deg` about the frame's centre, is the motion
/// `(theta_deg, t)` of the frame halved `k` times (`t` in its pixels), for a frame of `(rows,
/// cols)`; [`to_reduced`] is its inverse.
pub fn to_frame(
    (theta_deg, tx, ty): (f64, f64, f64),
    k: u32,
    (h, w): (usize, usize),
) -> (f64, f64, f64) {
    let (s, q) = correction(theta_deg, k, (h, w));
    (theta_deg, s * tx + q[0], s * ty + q[1])
}

/// The motion of the frame halved `k` times that [`to_frame`] carries to `motion`.
pub fn to_reduced(
    (theta_deg, tx, ty): (f64, f64, f64),
    k: u32,
    (h, w): (usize, usize),
) -> (f64, f64, f64) {
    let (s, q) = correction(theta_deg, k, (h, w));
    (theta_deg, (tx - q[0]) / s, (ty - q[1]) / s)
}

/// `s` and the rotation's share `R(c − p) − (c − p)` of the frame's translation, where `c` is
/// the frame's centre and `p` where the reduced frame's centre lands in it: a rotation about `p`
/// is one about `c` and that translation.
fn correction(theta_deg: f64, k: u32, (h, w): (usize, usize)) -> (f64, [f64; 2]) {
    let (s, p) = scale_offset(k);
    let centre = |n: usize| (n as f64 - 1.0) / 2.0;
    let d = [
        centre(w) - (s * centre(w >> k) + p),
        centre(h) - (s * centre(h >> k) + p),
    ];
    let (sin, cos) = theta_deg.to_radians().sin_cos();
    // R = [[cos, sin], [−sin, cos]], the Motion convention's.
    let r = [cos * d[0] + sin * d[1], -sin * d[0] + cos * d[1]];
    (s, [r[0] - d[0], r[1] - d[1]])
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::array;

    #[test]
    fn a_block_is_the_mean_of_its_valid_pixels() {
        let a: Array2<u16> = array![[1000, 0, 7, 9], [1002, 0, 0, 0], [5, 5, 6, 6], [5, 6, 6, 7]];
        let mut out = Reduced::default();
        reduce_into(
            &Depth::U16(a.view()),
            None,
            1,
            &mut out,
            &mut Scratch::default(),
        )
        .unwrap();
        let Reduced::U16(r) = out else { panic!() };
        assert_eq!(r, array![[1001, 8], [5, 6]]);
        let f: Array2<f32> = array![[f32::NAN, f32::INFINITY], [f32::NAN, f32::NAN]];
        let mut out = Reduced::default();
        reduce_into(
            &Depth::F32(f.view()),
            None,
            1,
            &mut out,
            &mut Scratch::default(),
        )
        .unwrap();
        let Reduced::F32(r) = out else { panic!() };
        assert!(r[(0, 0)].is_nan());
    }

    /// The plain reduction: each block's valid pixels (non-zero, in the mask) collected, sorted,
    /// the lowest and highest dropped when there are three or four, and averaged, rounded half up.
    fn plain(a: &Array2<u16>, mask: &Array2<bool>) -> Array2<u16> {
        Array2::from_shape_fn((a.nrows() / 2, a.ncols() / 2), |(y, x)| {
            let mut valid: Vec<u32> = [(0, 0), (0, 1), (1, 0), (1, 1)]
                .iter()
                .map(|&(dy, dx)| (2 * y + dy, 2 * x + dx))
                .filter(|&p| a[p] != 0 && mask[p])
                .map(|p| u32::from(a[p]))
                .collect();
            valid.sort_unstable();
            if valid.len() >= 3 {
                valid = valid[1..valid.len() - 1].to_vec();
            }
            let n = valid.len() as u32;
            if n == 0 {
                0
            } else {
                ((valid.iter().sum::<u32>() * 2 + n) / (2 * n)) as u16
            }
        })
    }

    #[test]
    fn a_halving_is_the_plain_mean_of_each_blocks_valid_pixels() {
        // A pseudo-random frame over the whole u16 range, a third of it holes, and a mask.
        let mut rng = crate::testing::Rng(0x2545_f491_4f6c_dd1d);
        let mut next = move || rng.next();
        let (h, w) = (37, 54);
        let a = Array2::from_shape_fn((h, w), |_| {
            let v = next();
            if v % 3 == 0 {
                0
            } else {
                (v >> 16) as u16
            }
        });
        let mask = Array2::from_shape_fn((h, w), |_| next() % 5 != 0);
        let every = Array2::from_elem((h, w), true);
        for (m, expected) in [
            (Some(mask.view()), plain(&a, &mask)),
            (None, plain(&a, &every)),
        ] {
            let mut out = Reduced::default();
            reduce_into(
                &Depth::U16(a.view()),
                m,
                1,
                &mut out,
                &mut Scratch::default(),
            )
            .unwrap();
            let Reduced::U16(r) = out else { panic!() };
            assert_eq!(r, expected);
            // The plain build too (the dispatcher may have taken the AVX2 one).
            let mut plain_build = Array2::default((0, 0));
            let mask = m.map(|m| m.to_owned());
            halve_plain(
                a.view(),
                mask.as_ref().and_then(|m| m.as_slice()),
                &mut plain_build,
            );
            assert_eq!(plain_build, expected);
        }
    }

    #[test]
    fn a_mask_leaves_its_pixels_out_and_an_odd_edge_is_dropped() {
        let a: Array2<u8> = array![[10, 20, 99], [30, 40, 99], [99, 99, 99]];
        let mask = array![[true, false, true], [true, true, true], [true, true, true]];
        let mut out = Reduced::default();
        let d = Depth::U8(a.view());
        reduce_into(&d, Some(mask.view()), 1, &mut out, &mut Scratch::default()).unwrap();
        let Reduced::U8(ref r) = out else { panic!() };
        // The median of 10, 30 and 40.
        assert_eq!(r, &array![[30]]);
        let bad = Array2::from_elem((2, 2), true);
        let err = reduce_into(&d, Some(bad.view()), 1, &mut out, &mut Scratch::default());
        assert!(err.is_err());
    }

    #[test]
    fn halvings_stop_at_the_limit_and_at_the_least_side() {
        let p = Params { max_pixels: 80_000 };
        assert_eq!(p.halvings((480, 640), 4), 1);
        assert_eq!(p.halvings((144, 176), 4), 0);
        assert_eq!(p.halvings((960, 1280), 4), 2);
        assert_eq!(Params { max_pixels: 1 }.halvings((480, 640), 4), 3);
        assert_eq!(Params { max_pixels: 1 }.halvings((480, 640), 64), 2);
        assert_eq!(Params { max_pixels: 0 }.halvings((4800, 6400), 4), 0);
    }

    /// A point moved by the motion in the frame lands where the reduced motion moves it, both
    /// read in the frame's coordinates.
    #[test]
    fn a_reduced_motion_maps_to_the_same_warp_of_the_frame() {
        for (dim, k) in [
            ((480, 640), 1),
            ((371, 463), 1),
            ((480, 640), 2),
            ((33, 97), 3),
        ] {
            let motion = (3.7, -12.5, 4.25);
            let small = to_reduced(motion, k, dim);
            let back = to_frame(small, k, dim);
            assert!((back.1 - motion.1).abs() < 1e-9 && (back.2 - motion.2).abs() < 1e-9);
            let warp = |(t, tx, ty): (f64, f64, f64), c: [f64; 2], p: [f64; 2]| {
                let (s, k) = t.to_radians().sin_cos();
                let d = [p[0] - c[0], p[1] - c[1]];
                [
                    k * d[0] + s * d[1] + c[0] + tx,
                    -s * d[0] + k * d[1] + c[1] + ty,
                ]
            };
            let (h, w) = dim;
            let (s, off) = scale_offset(k);
            let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
            let cs = [((w >> k) as f64 - 1.0) / 2.0, ((h >> k) as f64 - 1.0) / 2.0];
            for x in [[0.0, 0.0], [5.0, 17.0], [20.0, 3.0]] {
                let big = warp(motion, c, [s * x[0] + off, s * x[1] + off]);
                let reduced = warp(small, cs, x);
                assert!((big[0] - (s * reduced[0] + off)).abs() < 1e-9);
                assert!((big[1] - (s * reduced[1] + off)).abs() < 1e-9);
            }
        }
    }
}
