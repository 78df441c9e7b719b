//! The alignment's intensity channel: the camera image of each frame's instant, on the depth
//! frame's pixel grid, as the mean of its colour channels (so RGB and BGR give the same), reduced
//! to the working resolution as the depth frames are (CONVENTIONS "Depth input"; see
//! [`crate::resolution`]).

use ndarray::{ArrayView2, ArrayView3, Axis};

/// A camera image: gray, or colour with its channels last (in any order).
#[derive(Clone, Copy, Debug)]
pub enum Image<'a> {
    Gray(ArrayView2<'a, u8>),
    Colour(ArrayView3<'a, u8>),
}

impl Image<'_> {
    /// This image, borrowed for as long as `self` is.
    pub fn view(&self) -> Image<'_> {
        match self {
            Image::Gray(a) => Image::Gray(a.view()),
            Image::Colour(a) => Image::Colour(a.view()),
        }
    }

    /// (rows, columns).
    pub fn dim(&self) -> (usize, usize) {
        match self {
            Image::Gray(a) => a.dim(),
            Image::Colour(a) => (a.dim().0, a.dim().1),
        }
    }

    /// The colour channels (1 for gray).
    fn channels(&self) -> usize {
        match self {
            Image::Gray(_) => 1,
            Image::Colour(a) => a.dim().2,
        }
    }

    /// Adds the sum of the channels of each of the first `sums.len() << halvings` pixels of row
    /// `y` to `sums[x >> halvings].0`, and 1 to `.1`, where `mask` (that row of it) holds.
    fn add_row(
        &self,
        y: usize,
        mask: Option<ArrayView2<bool>>,
        halvings: u32,
        sums: &mut [(u64, u64)],
    ) {
        let n = sums.len() << halvings;
        let mut add = |x: usize, value: u64| {
            let ok = mask.is_none_or(|m| m[(y, x)]);
            let s = &mut sums[x >> halvings];
            (s.0, s.1) = (s.0 + value * u64::from(ok), s.1 + u64::from(ok));
        };
        match self {
            // The common case, a contiguous gray row without a mask, a block at a time.
            Image::Gray(a) if mask.is_none() && a.row(y).as_slice().is_some() => {
                let row = a.row(y);
                let block = 1 << halvings;
                let row = &row.as_slice().expect("contiguous")[..n];
                for (s, pixels) in sums.iter_mut().zip(row.chunks_exact(block)) {
                    let sum: u32 = pixels.iter().map(|&v| u32::from(v)).sum();
                    (s.0, s.1) = (s.0 + u64::from(sum), s.1 + block as u64);
                }
            }
            Image::Gray(a) => {
                for (x, &v) in a.row(y).iter().take(n).enumerate() {
                    add(x, u64::from(v));
                }
            }
            Image::Colour(a) => {
                let row = a.index_axis(Axis(0), y);
                for (x, pixel) in row.outer_iter().take(n).enumerate() {
                    add(x, pixel.iter().map(|&v| u64::from(v)).sum());
                }
            }
        }
    }
}

/// The intensity of `image` halved `halvings` times: the mean over each `2ᵏ × 2ᵏ` block (odd
/// last rows and columns dropped at each halving, as the depth frames' are) of the pixels in
/// `mask`, NaN for a block with none, row-major into `out`; `sums` is scratch. Returns the
/// reduced shape.
pub(crate) fn reduce_into(
    image: &Image,
    mask: Option<ArrayView2<bool>>,
    halvings: u32,
    out: &mut Vec<f64>,
    sums: &mut Vec<(u64, u64)>,
) -> (usize, usize) {
    let (h, w) = image.dim();
    let (rh, rw) = (h >> halvings, w >> halvings);
    let (block, channels) = (1usize << halvings, image.channels() as u64);
    // The common cases without a mask, a gray image at full size in any layout and a contiguous
    // image at full size or halved once, in one pass over `out` as it is (of the last frame's
    // size, in a stream).
    let contiguous = match image {
        Image::Gray(a) => a.as_slice(),
        Image::Colour(a) => a.as_slice(),
    };
    match (image, mask, contiguous, halvings) {
        (Image::Gray(a), None, _, 0) => {
            out.resize(rh * rw, 0.0);
            let convert = |(o, &v): (&mut f64, &u8)| *o = f64::from(v);
            match contiguous {
                Some(values) => out.iter_mut().zip(values).for_each(convert),
                None => out.iter_mut().zip(a).for_each(convert),
            }
            return (rh, rw);
        }
        (_, None, Some(values), 0..=1) => {
            out.resize(rh * rw, 0.0);
            block_means(values, (w, image.channels()), halvings, rw, out);
            return (rh, rw);
        }
        _ => {}
    }
    out.clear();
    out.reserve(rh * rw);
    for r in 0..rh {
        sums.clear();
        sums.resize(rw, (0, 0));
        for y in r * block..(r + 1) * block {
            image.add_row(y, mask, halvings, sums);
        }
        out.extend(sums.iter().map(|&(sum, n)| {
            if n == 0 {
                f64::NAN
            } else {
                sum as f64 / (n * channels) as f64
            }
        }));
    }
    (rh, rw)
}

/// The means over each block of the contiguous image `values` (`w` pixels of `c` channels a
/// row), the blocks `2^halvings` pixels square (`halvings` 0 or 1), `rw` of them a row, and over
/// the blocks' channels, row-major into `out` (as long as the blocks): each the block's integer
/// sum over its `n` values, `sum / n`, as [`reduce_into`]'s general path takes it.
fn block_means(values: &[u8], (w, c): (usize, usize), halvings: u32, rw: usize, out: &mut [f64]) {
    // One channel halved by its own vectorised loop; three and four channels (RGB, RGBA) with
    // the count known to the compiler.
    match (c, halvings) {
        (1, 1) => halve_gray(values, w, rw, out),
        (3, 0) => means_of::<3, 1>(values, w, c, rw, out),
        (3, _) => means_of::<3, 2>(values, w, c, rw, out),
        (4, 0) => means_of::<4, 1>(values, w, c, rw, out),
        (4, _) => means_of::<4, 2>(values, w, c, rw, out),
        (_, 0) => means_of::<0, 1>(values, w, c, rw, out),
        _ => means_of::<0, 2>(values, w, c, rw, out),
    }
}

/// [`block_means`] of blocks `B` pixels square, with `C` channels (0: `c` of them).
fn means_of<const C: usize, const B: usize>(
    values: &[u8],
    w: usize,
    c: usize,
    rw: usize,
    out: &mut [f64],
) {
    let c = if C == 0 { c } else { C };
    let (row, span) = (w * c, B * c);
    let n = (B * B * c) as f64;
    for (rows, out) in values.chunks_exact(B * row).zip(out.chunks_exact_mut(rw)) {
        let rows: [&[u8]; B] = std::array::from_fn(|r| &rows[r * row..r * row + rw * span]);
        for (x, o) in out.iter_mut().enumerate() {
            let mut sum = 0u32;
            for r in rows {
                for &v in &r[x * span..(x + 1) * span] {
                    sum += u32::from(v);
                }
            }
            *o = f64::from(sum) / n;
        }
    }
}

/// The means of the 2 × 2 blocks of the contiguous gray image `values`, `w` wide, `rw` of them a
/// row, row-major into `out` (as long as the blocks); compiled for AVX2 too, where the CPU has it.
fn halve_gray(values: &[u8], w: usize, rw: usize, out: &mut [f64]) {
    crate::avx2::twice!([] (values: &[u8], w: usize, rw: usize, out: &mut [f64]) {
        halve_gray_plain(values, w, rw, out)
    })
}

/// [`halve_gray`], inlined into each build of it: the blocks read by index, which vectorises.
#[inline(always)]
fn halve_gray_plain(values: &[u8], w: usize, rw: usize, out: &mut [f64]) {
    for (pair, row) in values.chunks_exact(2 * w).zip(out.chunks_exact_mut(rw)) {
        let (top, bottom) = pair.split_at(w);
        let (top, bottom) = (&top[..2 * rw], &bottom[..2 * rw]);
        for (x, o) in row.iter_mut().enumerate() {
            let (left, right) = (2 * x, 2 * x + 1);
            let sum = (u16::from(top[left]) + u16::from(top[right]))
                + (u16::from(bottom[left]) + u16::from(bottom[right]));
            *o = f64::from(sum) / 4.0;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::{Array2, Array3};

    #[test]
    fn colour_is_the_mean_of_its_channels_in_any_order() {
        let rgb = Array3::from_shape_fn((4, 6, 3), |(y, x, c)| (10 * y + 3 * x + 50 * c) as u8);
        let bgr = Array3::from_shape_fn((4, 6, 3), |(y, x, c)| rgb[(y, x, 2 - c)]);
        let (mut a, mut b, mut sums) = (Vec::new(), Vec::new(), Vec::new());
        assert_eq!(
            reduce_into(&Image::Colour(rgb.view()), None, 0, &mut a, &mut sums),
            (4, 6)
        );
        reduce_into(&Image::Colour(bgr.view()), None, 0, &mut b, &mut sums);
        assert_eq!(a, b);
        assert_eq!(a[6 + 2], (10.0 + 6.0) + 50.0); // (10y + 3x) + mean(0, 50, 100)
    }

    #[test]
    fn a_contiguous_colour_image_gives_what_the_general_path_gives() {
        // A mask of every pixel takes the general path (a row at a time), the same means.
        for (h, w, c) in [(5, 7, 3), (6, 9, 4), (4, 4, 1), (7, 3, 2)] {
            let image = Array3::from_shape_fn((h, w, c), |(y, x, k)| {
                ((y * 37 + x * 11 + k * 71) % 256) as u8
            });
            let every = Array2::from_elem((h, w), true);
            for halvings in [0, 1] {
                let (mut fast, mut general, mut sums) = (vec![7.0; 2], Vec::new(), Vec::new());
                let colour = Image::Colour(image.view());
                let dim = reduce_into(&colour, None, halvings, &mut fast, &mut sums);
                reduce_into(
                    &colour,
                    Some(every.view()),
                    halvings,
                    &mut general,
                    &mut sums,
                );
                assert_eq!(dim, (h >> halvings, w >> halvings));
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(
                    bits(&fast),
                    bits(&general),
                    "{h}×{w}×{c}, {halvings} halvings"
                );
            }
        }
    }

    #[test]
    fn a_gray_image_at_full_size_is_its_values_in_any_layout() {
        let gray = Array2::from_shape_fn((5, 7), |(y, x)| (y * 40 + x * 3) as u8);
        let every = Array2::from_elem((5, 7), true);
        let transposed = gray.t().to_owned();
        let (mut direct, mut masked, mut strided, mut sums) =
            (vec![1.0; 3], Vec::new(), Vec::new(), Vec::new());
        let view = Image::Gray(gray.view());
        assert_eq!(reduce_into(&view, None, 0, &mut direct, &mut sums), (5, 7));
        reduce_into(&view, Some(every.view()), 0, &mut masked, &mut sums);
        reduce_into(
            &Image::Gray(transposed.t()),
            None,
            0,
            &mut strided,
            &mut sums,
        );
        let want: Vec<f64> = gray.iter().map(|&v| f64::from(v)).collect();
        assert_eq!(direct, want);
        assert_eq!(masked, want);
        assert_eq!(strided, want);
    }

    #[test]
    fn a_halving_is_the_mean_of_the_blocks_valid_pixels() {
        let gray = Array2::from_shape_fn((5, 7), |(y, x)| (y * 7 + x) as u8);
        let mut mask = Array2::from_elem((5, 7), true);
        mask[(0, 0)] = false;
        mask[(2, 2)] = false;
        mask[(2, 3)] = false;
        mask[(3, 2)] = false;
        mask[(3, 3)] = false;
        let (mut out, mut sums) = (Vec::new(), Vec::new());
        let dim = reduce_into(
            &Image::Gray(gray.view()),
            Some(mask.view()),
            1,
            &mut out,
            &mut sums,
        );
        assert_eq!(dim, (2, 3)); // the odd last row and column dropped
        assert_eq!(out[0], (1.0 + 7.0 + 8.0) / 3.0); // (0, 0) left out
        assert_eq!(out[1], (2.0 + 3.0 + 9.0 + 10.0) / 4.0);
        assert!(out[4].is_nan()); // the block of (2..4, 2..4) has no pixel in the mask
                                  // Without a mask, in one pass, as with a mask of every pixel; and by rows when the
                                  // image is not contiguous.
        let strided = Array2::from_shape_fn((5, 14), |(y, x)| gray[(y, x / 2)]);
        let strided = strided.slice(ndarray::s![.., ..;2]);
        let mut by_rows = Vec::new();
        reduce_into(&Image::Gray(strided), None, 1, &mut by_rows, &mut sums);
        let every = Array2::from_elem((5, 7), true);
        let mut all = Vec::new();
        reduce_into(
            &Image::Gray(gray.view()),
            Some(every.view()),
            1,
            &mut all,
            &mut sums,
        );
        reduce_into(&Image::Gray(gray.view()), None, 1, &mut out, &mut sums);
        assert_eq!(out, all);
        assert_eq!(out, by_rows);
        assert_eq!(out[0], (0.0 + 1.0 + 7.0 + 8.0) / 4.0);
    }
}
