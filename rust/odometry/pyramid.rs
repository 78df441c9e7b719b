//! The odometry's pyramids: each frame's inverse range and intensity, reduced by block means of
//! their valid pixels, and the current frame's values with their gradients, sampled together.

use ndarray::ArrayView2;

use crate::levels::Depth;
use crate::refinement::Image;

/// One level of one frame's channel: row-major values, NaN where invalid.
#[derive(Clone, Debug, Default)]
pub(super) struct Plane {
    pub(super) value: Vec<f64>,
    pub(super) h: usize,
    pub(super) w: usize,
}

impl Plane {
    /// The next coarser level into `out`: the mean of the valid pixels of each 2 × 2 block (NaN
    /// for a block with none), the odd last row and column dropped. A block of a surface and a
    /// hole keeps the surface: a mean that needed all four would eat the holes' rims level by
    /// level.
    pub(super) fn coarser_into(&self, out: &mut Plane) {
        let (h, w) = (self.h / 2, self.w / 2);
        out.value.clear();
        out.value.reserve(h * w);
        for y in 0..h {
            let top = &self.value[2 * y * self.w..2 * y * self.w + 2 * w];
            let bottom = &self.value[(2 * y + 1) * self.w..(2 * y + 1) * self.w + 2 * w];
            out.value.extend((0..w).map(|x| {
                let block = [top[2 * x], top[2 * x + 1], bottom[2 * x], bottom[2 * x + 1]];
                mean_of_valid(block)
            }));
        }
        (out.h, out.w) = (h, w);
    }
}

/// The mean of the values that are not NaN, NaN if all are.
#[inline]
fn mean_of_valid(values: [f64; 4]) -> f64 {
    let (mut sum, mut n) = (0.0, 0.0);
    for v in values {
        if !v.is_nan() {
            (sum, n) = (sum + v, n + 1.0);
        }
    }
    if n > 0.0 {
        sum / n
    } else {
        f64::NAN
    }
}

/// A range frame's inverse (`1 / range`, in the frame's units) reduced `halvings` times: the
/// mean over each `2ᵏ × 2ᵏ` block of its valid pixels (range finite and > 0, inside `mask`), NaN
/// for a block with none, the odd last rows and columns dropped as the intensity's are. The
/// inverse is what the sensor measures with an even error (a structured-light or stereo sensor
/// measures disparity), so its block means are unbiased where the range's are not. `scratch`
/// holds buffers; `mask` has the frame's shape.
pub(super) fn inverse_range_into(
    depth: &Depth,
    mask: Option<ArrayView2<bool>>,
    halvings: u32,
    out: &mut Plane,
    scratch: (&mut Vec<(f64, u32)>, &mut Vec<f64>),
) {
    match depth {
        Depth::U8(a) => reduce(a, mask, halvings, out, scratch, f64::from),
        Depth::U16(a) => reduce(a, mask, halvings, out, scratch, f64::from),
        Depth::F32(a) => reduce(a, mask, halvings, out, scratch, f64::from),
        Depth::F64(a) => reduce(a, mask, halvings, out, scratch, |v| v),
    }
}

/// [`inverse_range_into`] of one dtype, `range` its values as f64.
fn reduce<T: Copy>(
    a: &ArrayView2<T>,
    mask: Option<ArrayView2<bool>>,
    halvings: u32,
    out: &mut Plane,
    (sums, inverses): (&mut Vec<(f64, u32)>, &mut Vec<f64>),
    range: impl Fn(T) -> f64,
) {
    let (h, w) = a.dim();
    let (rh, rw) = (h >> halvings, w >> halvings);
    let block = 1usize << halvings;
    // An invalid reading adds 0 to the block's sum and count; a valid one's inverse is > 0 (an
    // inverse of 0 would need an infinite range).
    let add = |s: &mut (f64, u32), inverse: f64| {
        (s.0, s.1) = (s.0 + inverse, s.1 + u32::from(inverse > 0.0));
    };
    out.value.clear();
    out.value.reserve(rh * rw);
    for r in 0..rh {
        sums.clear();
        sums.resize(rw, (0.0, 0));
        for y in r * block..(r + 1) * block {
            let row = a.row(y);
            match (row.as_slice(), mask) {
                (Some(values), None) => {
                    inverses_into(&values[..rw * block], &range, inverses);
                    for (s, pixels) in sums.iter_mut().zip(inverses.chunks_exact(block)) {
                        pixels.iter().for_each(|&v| add(s, v));
                    }
                }
                _ => {
                    for (x, &v) in row.iter().take(rw * block).enumerate() {
                        let inside = mask.is_none_or(|m| m[(y, x)]);
                        add(
                            &mut sums[x >> halvings],
                            if inside { inverse(range(v)) } else { 0.0 },
                        );
                    }
                }
            }
        }
        out.value.extend(sums.iter().map(
            |&(sum, n)| {
                if n == 0 {
                    f64::NAN
                } else {
                    sum / f64::from(n)
                }
            },
        ));
    }
    (out.h, out.w) = (rh, rw);
}

/// The inverse of a range, 0 for one that is not finite and > 0 (no reading).
#[inline(always)]
fn inverse(z: f64) -> f64 {
    // Selected, not branched around, so that a loop of it vectorises.
    let (ok, inverse) = (z > 0.0 && z.is_finite(), 1.0 / z);
    if ok {
        inverse
    } else {
        0.0
    }
}

/// The [`inverse`] of each value's range, into `out` (refilled).
fn inverses_into<T: Copy>(values: &[T], range: &impl Fn(T) -> f64, out: &mut Vec<f64>) {
    crate::avx2::twice!([T: Copy] (values: &[T], range: &impl Fn(T) -> f64, out: &mut Vec<f64>) {
        inverses_plain(values, range, out)
    })
}

/// [`inverses_into`], inlined into each build of it.
#[inline(always)]
fn inverses_plain<T: Copy>(values: &[T], range: &impl Fn(T) -> f64, out: &mut Vec<f64>) {
    out.clear();
    out.extend(values.iter().map(|&v| inverse(range(v))));
}

/// A camera image's intensity reduced `halvings` times, as the refinement takes it (the mean of
/// the colour channels over each block's pixels in `mask`).
pub(super) fn intensity_into(
    image: &Image,
    mask: Option<ArrayView2<bool>>,
    halvings: u32,
    out: &mut Plane,
    sums: &mut Vec<(u64, u64)>,
) {
    (out.h, out.w) =
        crate::refinement::reduce_intensity_into(image, mask, halvings, &mut out.value, sums);
}

/// One level of the current frame's channel: each pixel's value and its central differences
/// along x and y, `[v, ∂v/∂x, ∂v/∂y, 0]`, NaN in all three where the pixel or one of its four
/// neighbours is invalid or it is on the border (or, with a discontinuity, across one: see
/// [`Field::fill`]). The four sit together so that one bilinear sample reads all three.
#[derive(Clone, Debug, Default)]
pub(super) struct Field {
    pub(super) data: Vec<[f64; 4]>,
    pub(super) h: usize,
    pub(super) w: usize,
}

impl Field {
    /// The field of `plane`, its buffer reused. With a `discontinuity`, a pixel one of whose four
    /// neighbours differs from it by more than that fraction of its value is NaN too: a sample
    /// there mixes two surfaces, and its central difference is the jump between them, a
    /// linearisation that holds within a pixel.
    pub(super) fn fill(&mut self, plane: &Plane, discontinuity: Option<f64>) {
        let (h, w) = (plane.h, plane.w);
        let v = &plane.value;
        self.data.clear();
        self.data.reserve(h * w);
        for y in 0..h {
            for x in 0..w {
                let inner = x >= 1 && y >= 1 && x + 1 < w && y + 1 < h;
                let cell = if inner {
                    let i = y * w + x;
                    let (gx, gy) = ((v[i + 1] - v[i - 1]) / 2.0, (v[i + w] - v[i - w]) / 2.0);
                    let across = discontinuity.is_some_and(|d| {
                        let (c, far) = (v[i], d * v[i].abs());
                        // `|`, not `||`: four compares, no branches.
                        ((v[i - 1] - c).abs() > far)
                            | ((v[i + 1] - c).abs() > far)
                            | ((v[i - w] - c).abs() > far)
                            | ((v[i + w] - c).abs() > far)
                    });
                    if across || (v[i] + gx + gy).is_nan() {
                        [f64::NAN; 4]
                    } else {
                        [v[i], gx, gy, 0.0]
                    }
                } else {
                    [f64::NAN; 4]
                };
                self.data.push(cell);
            }
        }
        (self.h, self.w) = (h, w);
    }

    /// The taps of a bilinear sample at (x, y), `None` outside the inner pixels (where the
    /// gradients are).
    #[inline(always)]
    pub(super) fn taps(&self, x: f64, y: f64) -> Option<Taps> {
        let (xm, ym) = (self.w as f64 - 2.0, self.h as f64 - 2.0);
        if !(x >= 1.0 && y >= 1.0 && x < xm && y < ym) {
            return None;
        }
        // 1 ≤ x < w − 2: the floor and the tap to its right are inner pixels (NaN fails above).
        let (x0, y0) = (x as usize, y as usize);
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        Some(Taps {
            index: y0 * self.w + x0,
            weights: [
                (1.0 - fx) * (1.0 - fy),
                fx * (1.0 - fy),
                (1.0 - fx) * fy,
                fx * fy,
            ],
        })
    }

    /// The bilinear sample of the value and its gradient at `taps` (of a field of this shape);
    /// NaN in the first (and so the others) if a tap is invalid.
    #[inline(always)]
    pub(super) fn sample(&self, taps: &Taps) -> [f64; 4] {
        let i = taps.index;
        let [wa, wb, wc, wd] = taps.weights;
        let (a, b, c, d) = (
            self.data[i],
            self.data[i + 1],
            self.data[i + self.w],
            self.data[i + self.w + 1],
        );
        std::array::from_fn(|k| wa * a[k] + wb * b[k] + wc * c[k] + wd * d[k])
    }
}

/// Where a bilinear sample reads: the top-left tap and the four taps' weights.
#[derive(Clone, Copy, Debug)]
pub(super) struct Taps {
    index: usize,
    weights: [f64; 4],
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    #[test]
    fn the_inverse_is_reduced_over_the_valid_pixels_of_each_block() {
        let depth = Array2::from_shape_vec((2, 4), vec![1u16, 2, 0, 0, 4, 0, 0, 8]).unwrap();
        let (mut out, mut sums, mut inverses) = (Plane::default(), Vec::new(), Vec::new());
        let scratch = (&mut sums, &mut inverses);
        inverse_range_into(&Depth::U16(depth.view()), None, 1, &mut out, scratch);
        assert_eq!((out.h, out.w), (1, 2));
        let expected = (1.0 + 0.5 + 0.25) / 3.0;
        assert!((out.value[0] - expected).abs() < 1e-15);
        assert_eq!(out.value[1], 1.0 / 8.0);
        let mask = Array2::from_shape_fn((2, 4), |(_, x)| x != 3);
        inverse_range_into(
            &Depth::U16(depth.view()),
            Some(mask.view()),
            1,
            &mut out,
            (&mut sums, &mut inverses),
        );
        assert!(out.value[1].is_nan());
        let mut coarser = Plane::default();
        out.coarser_into(&mut coarser);
        assert_eq!((coarser.h, coarser.w), (0, 1));
    }

    #[test]
    fn a_sample_reads_a_linear_field_exactly_and_refuses_the_border() {
        let (h, w) = (6, 7);
        let value: Vec<f64> = (0..h * w)
            .map(|i| 3.0 * (i % w) as f64 - 2.0 * (i / w) as f64)
            .collect();
        let mut field = Field::default();
        field.fill(&Plane { value, h, w }, None);
        let s = field.sample(&field.taps(2.25, 3.5).unwrap());
        assert!((s[0] - (3.0 * 2.25 - 2.0 * 3.5)).abs() < 1e-12);
        assert!((s[1] - 3.0).abs() < 1e-12 && (s[2] + 2.0).abs() < 1e-12);
        assert!(field.taps(0.5, 2.0).is_none());
        assert!(field.taps(2.0, 4.5).is_none());
    }

    #[test]
    fn a_discontinuity_leaves_no_sample_across_it_and_a_slope_keeps_all() {
        // Inverse range of a surface sloping along x, a step of 20 % beyond column 4.
        let (h, w) = (5, 9);
        let value: Vec<f64> = (0..h * w)
            .map(|i| {
                let x = (i % w) as f64;
                (1.0 + 0.01 * x) * if x > 4.0 { 1.2 } else { 1.0 }
            })
            .collect();
        let plane = Plane { value, h, w };
        let mut field = Field::default();
        field.fill(&plane, Some(0.05));
        for y in 1..h - 1 {
            for x in 1..w - 1 {
                let across = x == 4 || x == 5;
                let cell = field.data[y * w + x];
                assert_eq!(cell[0].is_nan(), across, "({x}, {y})");
            }
        }
        field.fill(&plane, None);
        assert!(!field.data[2 * w + 4][0].is_nan());
    }
}
