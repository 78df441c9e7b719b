//! The `u8` interior path: the output pixels of a row whose taps all lie inside the image,
//! [`LANES`] at a time. One dispatcher, [`interior_bytes`], runs it compiled for AVX2 where the
//! CPU has it and portable elsewhere; both are the same operations in the same order, so they
//! give the same bytes, and the tests hold both to the per-pixel reference.

use super::sampler::RowCoords;

/// Pixels of a row computed side by side by the `u8` interior paths.
pub(super) const LANES: usize = 8;

/// `0.5` rounded down to the previous `f64`, `0.5 − 2⁻⁵⁴`.
const BELOW_HALF: f64 = 0.499_999_999_999_999_94;

/// `u8::from_f64(acc)` for a sum `acc ∈ [0, 255 + 2⁻³⁰]`, as `trunc(acc + (0.5 − 2⁻⁵⁴))`.
///
/// `u8::from_f64` rounds halves up here (`acc ≥ 0`) and saturates at 255, i.e. gives
/// `⌊acc + ½⌋` for `acc ≤ 255` and 255 above. With `s = fl(acc + 0.5 − 2⁻⁵⁴)` and
/// `N = ⌊acc + ½⌋`: if `acc + ½ = N` exactly, `acc + 0.5 − 2⁻⁵⁴ = N − 2⁻⁵⁴` rounds to `N` (for
/// `N ≥ 2` it lies within a quarter ulp of `N`; for `N = 1` it is the tie between `1 − 2⁻⁵³` and
/// the even `1`); otherwise `acc + ½ ≥ N + ulp(acc)` (`acc` and ½ lie on the grid of `ulp(acc)`
/// for `acc ≥ ½`, and `N = 0` below), so `s ≥ N`. And `s < N + 1`: `acc + ½ ≤ N + 1 − ulp(acc)`,
/// whose sum with `−2⁻⁵⁴` stays below `N + 1` minus half an ulp of the result (for `acc < ½`,
/// `s ≤ 1 − 2⁻⁵³` exactly). Plain `acc + 0.5` would fail at `acc = 0.5 − 2⁻⁵⁴` (tested).
/// Above 255, `s < 256` still truncates to 255.
#[inline(always)]
pub(super) fn round_byte(acc: f64) -> u8 {
    debug_assert!((0.0..=256.0).contains(&acc));
    // SAFETY: `acc + BELOW_HALF` lies in [0, 256], well inside `i32`.
    unsafe { (acc + BELOW_HALF).to_int_unchecked::<i32>() as u8 }
}

/// The interior `u8` output pixels `x0, x0 + 1, …` of one row into `out` (`c` = 1 or 3
/// channels, all taps inside the `W`-wide image `src`): compiled for AVX2 where the CPU has it,
/// portable elsewhere.
#[inline]
pub(super) fn interior_bytes(
    nearest: bool,
    c: usize,
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    #[cfg(target_arch = "x86_64")]
    if crate::avx2::detected() {
        // SAFETY: the CPU supports AVX2.
        unsafe { interior_bytes_avx2(nearest, c, src, w, at, x0, out) };
        return;
    }
    interior_bytes_portable(nearest, c, src, w, at, x0, out);
}

/// [`interior_bytes`] for any x86-64 (or other) CPU.
#[inline(always)]
pub(super) fn interior_bytes_portable(
    nearest: bool,
    c: usize,
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    match (nearest, c) {
        (false, 1) => interior_blocks::<1, false>(src, w, at, x0, out),
        (false, _) => interior_blocks::<3, false>(src, w, at, x0, out),
        (true, 1) => interior_blocks::<1, true>(src, w, at, x0, out),
        (true, _) => interior_blocks::<3, true>(src, w, at, x0, out),
    }
}

/// [`interior_bytes_portable`] compiled for AVX2 (the same operations, so the same results).
#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
pub(super) fn interior_bytes_avx2(
    nearest: bool,
    c: usize,
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    interior_bytes_portable(nearest, c, src, w, at, x0, out);
}

/// The interior `u8` output pixels `x0, x0 + 1, …` (`C` channels) of one row into `out`, all of
/// whose taps are inside the `W`-wide image `src`: `Sampler::bilinear_span` or
/// `Sampler::nearest_span` for bytes, [`LANES`] pixels at a time, then one at a time.
#[inline(always)]
fn interior_blocks<const C: usize, const NEAREST: bool>(
    src: &[u8],
    w: usize,
    at: &RowCoords,
    x0: usize,
    out: &mut [u8],
) {
    let stride = w * C;
    let mut blocks = out.chunks_exact_mut(LANES * C);
    let mut x = x0;
    for block in &mut blocks {
        if NEAREST {
            nearest_block::<C, LANES>(src, stride, at, x, block);
        } else {
            bilinear_block::<C, LANES>(src, stride, at, x, block);
        }
        x += LANES;
    }
    for px in blocks.into_remainder().chunks_exact_mut(C) {
        if NEAREST {
            nearest_block::<C, 1>(src, stride, at, x, px);
        } else {
            bilinear_block::<C, 1>(src, stride, at, x, px);
        }
        x += 1;
    }
}

/// `N` bilinear `u8` output pixels from column `x` on (see [`interior_blocks`]).
///
/// The coordinates, fractions, weights and the sum are those of `Sampler::bilinear_span`,
/// formed in the same order: `acc = 0.0 + w₀·p₀ + w₁·p₁ + w₂·p₂ + w₃·p₃` with `w₀ = wy₀·wx₀`,
/// `w₁ = wy₀·wx₁`, `w₂ = wy₁·wx₀`, `w₃ = wy₁·wx₁`.
#[inline(always)]
fn bilinear_block<const C: usize, const N: usize>(
    src: &[u8],
    stride: usize,
    at: &RowCoords,
    x: usize,
    out: &mut [u8],
) {
    assert!(out.len() == N * C);
    let base = x as f64;
    let mut fx = [0.0; N];
    let mut fy = [0.0; N];
    let mut top = [0_usize; N];
    let (stride_f, c_f) = (stride as f64, C as f64);
    for k in 0..N {
        let (u, v) = at.uv(base + k as f64);
        // SAFETY: 0 ≤ u < W − 1 and 0 ≤ v < H − 1 (the pixel passed `row_run`'s interior
        // tests), so truncation is `floor` and fits `i32`.
        let (i, j) = unsafe { (u.to_int_unchecked::<i32>(), v.to_int_unchecked::<i32>()) };
        let (i, j) = (f64::from(i), f64::from(j));
        fx[k] = u - i;
        fy[k] = v - j;
        // i ≤ W − 2 and j ≤ H − 2, so j · stride + i · C < H · W · C ≤ i32::MAX: exact.
        // SAFETY: a whole number in [0, i32::MAX].
        top[k] = unsafe { (j * stride_f + i * c_f).to_int_unchecked::<i32>() } as u32 as usize;
    }
    // The taps of each channel as (left, right) pairs along the top and bottom rows, the left
    // one in the low byte (for one channel, a pair is two adjacent bytes).
    let mut upper = [[0_u16; N]; C];
    let mut lower = [[0_u16; N]; C];
    for k in 0..N {
        let t = top[k];
        debug_assert!(t + stride + 2 * C <= src.len());
        for ch in 0..C {
            // SAFETY: the taps (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1) are inside the
            // image (i ≤ W − 2, j ≤ H − 2), so t + stride + 2C ≤ H · W · C = src.len().
            unsafe {
                upper[ch][k] = u16::from_le_bytes([
                    *src.get_unchecked(t + ch),
                    *src.get_unchecked(t + C + ch),
                ]);
                lower[ch][k] = u16::from_le_bytes([
                    *src.get_unchecked(t + stride + ch),
                    *src.get_unchecked(t + stride + C + ch),
                ]);
            }
        }
    }
    let mut weights = [[0.0; N]; 4];
    for k in 0..N {
        let (wx1, wy1) = (fx[k], fy[k]);
        let (wx0, wy0) = (1.0 - wx1, 1.0 - wy1);
        weights[0][k] = wy0 * wx0;
        weights[1][k] = wy0 * wx1;
        weights[2][k] = wy1 * wx0;
        weights[3][k] = wy1 * wx1;
    }
    for ch in 0..C {
        for k in 0..N {
            let (q0, q1) = (upper[ch][k], lower[ch][k]);
            let [p0, p1, p2, p3] = [q0 & 0xff, q0 >> 8, q1 & 0xff, q1 >> 8].map(f64::from);
            let acc = 0.0
                + weights[0][k] * p0
                + weights[1][k] * p1
                + weights[2][k] * p2
                + weights[3][k] * p3;
            out[k * C + ch] = round_byte(acc);
        }
    }
}

/// `N` nearest-pixel `u8` output pixels from column `x` on (see [`interior_blocks`]): the one
/// tap of weight 1 · 1 summed from 0.0 gives the pixel's value back.
#[inline(always)]
fn nearest_block<const C: usize, const N: usize>(
    src: &[u8],
    stride: usize,
    at: &RowCoords,
    x: usize,
    out: &mut [u8],
) {
    assert!(out.len() == N * C);
    let base = x as f64;
    let mut top = [0_u32; N];
    for (k, top) in top.iter_mut().enumerate() {
        let (u, v) = at.uv(base + k as f64);
        // SAFETY: 0 ≤ u + 0.5 < W and 0 ≤ v + 0.5 < H (the pixel passed `row_run`'s interior
        // tests), so truncation is `floor` and fits `i32`.
        let (i, j) = unsafe {
            (
                (u + 0.5).to_int_unchecked::<i32>(),
                (v + 0.5).to_int_unchecked::<i32>(),
            )
        };
        // i ≤ W − 1 and j ≤ H − 1, so top < H · W · C, which fits `i32`.
        *top = (j as u32) * (stride as u32) + (i as u32) * (C as u32);
    }
    for (k, &t) in top.iter().enumerate() {
        let t = t as usize;
        debug_assert!(t + C <= src.len());
        for ch in 0..C {
            // SAFETY: the pixel (i, j) is inside the image, so t + C ≤ src.len().
            out[k * C + ch] = unsafe { *src.get_unchecked(t + ch) };
        }
    }
}
