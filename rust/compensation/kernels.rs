//! The `u8` interior path: the output pixels of a row whose taps all lie inside the image,
//! [`LANES`] at a time. One dispatcher, [`interior_bytes`], runs it with AVX2 where the CPU has
//! it (bilinear rows of one or three channels by a kernel written with intrinsics, nearest ones
//! compiled once more for AVX2) and portable elsewhere; all are the same operations in the same
//! order, so they give the same bytes, and the tests hold each to the per-pixel reference.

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

/// [`interior_bytes_portable`] for a CPU with AVX2: bilinear rows by [`avx2::bilinear`] (written
/// with intrinsics, as the compiler vectorises the portable loop poorly), nearest ones by the
/// portable code compiled for AVX2. Both are the same operations in the same order, so they give
/// the same bytes.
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
    match (nearest, c) {
        (false, 1) => avx2::bilinear::<1>(src, w, at, x0, out),
        (false, _) => avx2::bilinear::<3>(src, w, at, x0, out),
        (true, _) => interior_bytes_portable(nearest, c, src, w, at, x0, out),
    }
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

/// The AVX2 form of the bilinear interior path, for one and three channels.
///
/// A row is taken in chunks of up to [`CHUNK`] pixels, each in two passes: the first forms the
/// sample coordinates, the fractions and the top-left tap of every pixel; the second reads the
/// taps and forms the sums. Separate passes keep each loop's chain of dependent steps short, so
/// that the processor overlaps many pixels (one pass over both took longer).
#[cfg(target_arch = "x86_64")]
mod avx2 {
    use super::{bilinear_block, RowCoords, BELOW_HALF, LANES};
    use std::arch::x86_64::*;

    /// Pixels per chunk: a multiple of [`LANES`], small enough for its [`Coords`] to stay in
    /// the L1 cache.
    const CHUNK: usize = 64;

    /// `2⁵²`: from here to `2⁵³` the `f64`s are the whole numbers, so `2⁵² + n` for a whole
    /// `n < 2⁵²` holds `n` in its low mantissa bits, and `(2⁵² + n) − 2⁵²` is `n`, exactly.
    const TWO_52: f64 = 4_503_599_627_370_496.0;

    /// The bits of `2⁵²`.
    const TWO_52_BITS: i64 = TWO_52.to_bits() as i64;

    /// What the first pass leaves for the second, per pixel of the chunk.
    struct Coords {
        /// `2⁵² + t` as `f64` bits: the index `t = j · W · C + i · C` of the top-left tap's
        /// first channel in the low 32 bits.
        tops: [u64; CHUNK],
        /// The fractions `u − i` and `v − j`.
        fx: [f64; CHUNK],
        fy: [f64; CHUNK],
    }

    /// [`super::interior_blocks`] for `C` = 1 or 3 channels, bilinear (so all taps of the
    /// pixels are inside the image, the caller's promise): the whole [`LANES`]-pixel blocks of
    /// the row by the AVX2 passes, the last few pixels one at a time by [`bilinear_block`].
    #[target_feature(enable = "avx2")]
    pub(super) fn bilinear<const C: usize>(
        src: &[u8],
        w: usize,
        at: &RowCoords,
        x0: usize,
        out: &mut [u8],
    ) {
        let stride = w * C;
        let (blocks, rest) = out.split_at_mut(out.len() / (LANES * C) * (LANES * C));
        let mut coords = Coords {
            tops: [0; CHUNK],
            fx: [0.0; CHUNK],
            fy: [0.0; CHUNK],
        };
        let mut x = x0;
        for chunk in blocks.chunks_mut(CHUNK * C) {
            let n = chunk.len() / C;
            // SAFETY: the chunk's pixels are interior pixels of the row (the caller's promise),
            // and `n` is a multiple of LANES, at most CHUNK.
            unsafe {
                locate(stride, C, at, x, n, &mut coords);
                interpolate::<C>(src, stride, &coords, chunk);
            }
            x += n;
        }
        for px in rest.chunks_exact_mut(C) {
            bilinear_block::<C, 1>(src, stride, at, x, px);
            x += 1;
        }
    }

    /// The first pass: `coords` for the `n` pixels from column `x` on, as `bilinear_block`
    /// forms them, four lanes to a register. The compiler does not fuse the `mul` and `add`
    /// intrinsics into FMAs, so each step rounds as the scalar one does.
    ///
    /// # Safety
    /// `n` is a multiple of [`LANES`], at most [`CHUNK`], and the pixels are interior:
    /// `0 ≤ u < W − 1` and `0 ≤ v < H − 1`, with `H · W · c ≤ i32::MAX` (`stride = W · c`).
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn locate(
        stride: usize,
        c: usize,
        at: &RowCoords,
        x: usize,
        n: usize,
        coords: &mut Coords,
    ) {
        debug_assert!(n % LANES == 0 && n <= CHUNK);
        let [a, by, tx] = [at.a, at.by, at.tx].map(|k| _mm256_set1_pd(k));
        let [d, ey, ty] = [at.d, at.ey, at.ty].map(|k| _mm256_set1_pd(k));
        let (width, channels) = (_mm256_set1_pd(stride as f64), _mm256_set1_pd(c as f64));
        let two_52 = _mm256_set1_pd(TWO_52);
        // The columns of each half of a block (whole numbers, so every sum is exact and equal
        // to the scalar `x as f64 + k as f64`).
        let base = _mm256_set1_pd(x as f64);
        let mut columns = [
            _mm256_add_pd(base, _mm256_setr_pd(0.0, 1.0, 2.0, 3.0)),
            _mm256_add_pd(base, _mm256_setr_pd(4.0, 5.0, 6.0, 7.0)),
        ];
        let step = _mm256_set1_pd(LANES as f64);
        for block in (0..n).step_by(LANES) {
            // `RowCoords::u` and `RowCoords::v`: `(a·x + b·y) + tx`.
            let u = columns.map(|x| _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(a, x), by), tx));
            let v = columns.map(|x| _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(d, x), ey), ty));
            for half in 0..2 {
                // u, v ≥ 0, so truncation is `floor`: the scalar code's `i` and `j` as `f64`.
                // For u = −0.0 it is −0.0 and the fraction +0.0, where the scalar code has +0.0
                // and −0.0: the weights with that fraction as a factor are zeros of either sign,
                // and adding a zero of either sign to the sum, which is ≥ +0 from its first
                // term on, leaves it as it is. The same holds for v.
                let i = _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(u[half]);
                let j = _mm256_round_pd::<{ _MM_FROUND_TO_ZERO | _MM_FROUND_NO_EXC }>(v[half]);
                let fx = _mm256_sub_pd(u[half], i);
                let fy = _mm256_sub_pd(v[half], j);
                // j · W·C + i · C < H · W · C ≤ i32::MAX: exact, as in the scalar code; plus
                // 2⁵², exact.
                let i = if c == 1 {
                    i
                } else {
                    _mm256_mul_pd(i, channels)
                };
                let top = _mm256_add_pd(_mm256_add_pd(_mm256_mul_pd(j, width), i), two_52);
                let k = block + 4 * half;
                // SAFETY: k + 4 ≤ n ≤ CHUNK, the length of each array.
                unsafe {
                    _mm256_storeu_pd(coords.tops.as_mut_ptr().add(k).cast(), top);
                    _mm256_storeu_pd(coords.fx.as_mut_ptr().add(k), fx);
                    _mm256_storeu_pd(coords.fy.as_mut_ptr().add(k), fy);
                }
            }
            columns = columns.map(|x| _mm256_add_pd(x, step));
        }
    }

    /// The second pass: the `out.len() / C` pixels located in `coords`, as `bilinear_block` sums
    /// and rounds them, each channel in turn.
    ///
    /// # Safety
    /// `out.len()` is `C` times a multiple of [`LANES`], at most [`CHUNK`] pixels, and `coords`
    /// holds that many interior pixels of the image `src` of `stride` bytes a row.
    #[target_feature(enable = "avx2")]
    #[inline]
    unsafe fn interpolate<const C: usize>(
        src: &[u8],
        stride: usize,
        coords: &Coords,
        out: &mut [u8],
    ) {
        debug_assert!(out.len() % (LANES * C) == 0 && out.len() <= CHUNK * C);
        let one = _mm256_set1_pd(1.0);
        let below_half = _mm256_set1_pd(BELOW_HALF);
        let two_52 = _mm256_set1_pd(TWO_52);
        let magic = _mm256_setr_epi64x(0, TWO_52_BITS, 0, TWO_52_BITS);
        // The taps are read one pixel at a time: AVX2's gathers are slower than these loads on
        // some CPUs (AMD's Zen 3 among them). One channel: a pixel's four taps in the bytes of a
        // `u32`, from the low one up: (i, j), (i + 1, j), (i, j + 1), (i + 1, j + 1).
        let taps_of = |top: u64| {
            let t = top as u32 as usize;
            debug_assert!(t + stride + 1 < src.len());
            // SAFETY: the taps are inside the image (i ≤ W − 2, j ≤ H − 2), so
            // t + stride + 1 < H · W = src.len(); each row's two taps are adjacent bytes.
            let (upper, lower) = unsafe {
                (
                    src.as_ptr().add(t).cast::<[u8; 2]>().read(),
                    src.as_ptr().add(t + stride).cast::<[u8; 2]>().read(),
                )
            };
            u64::from(u16::from_le_bytes(upper)) | u64::from(u16::from_le_bytes(lower)) << 16
        };
        // Three channels: a pixel's row of taps, (i, j) and (i + 1, j) (or one row down), is six
        // adjacent bytes, B G R B G R, read once for its three channels, with 2⁵²'s bits in the
        // two bytes above them.
        let six = |t: usize| {
            debug_assert!(t + 6 <= src.len());
            // SAFETY: bytes t … t + 5 are the taps of a row of an interior pixel, all inside the
            // image.
            let (low, high) = unsafe {
                (
                    src.as_ptr().add(t).cast::<u32>().read_unaligned(),
                    src.as_ptr().add(t + 4).cast::<u16>().read_unaligned(),
                )
            };
            (u64::from(low) | u64::from(high) << 32) as i64 | TWO_52_BITS
        };
        for (block, out) in out.chunks_exact_mut(LANES * C).enumerate() {
            let k = block * LANES;
            let tops = &coords.tops[k..k + LANES];
            // Each half's four weights, for every channel.
            let weights = [0, 1].map(|half| {
                // SAFETY: k + 4 · half + 4 ≤ out.len() / C ≤ CHUNK, each array's length.
                let (wx1, wy1) = unsafe {
                    (
                        _mm256_loadu_pd(coords.fx.as_ptr().add(k + 4 * half)),
                        _mm256_loadu_pd(coords.fy.as_ptr().add(k + 4 * half)),
                    )
                };
                let (wx0, wy0) = (_mm256_sub_pd(one, wx1), _mm256_sub_pd(one, wy1));
                [
                    _mm256_mul_pd(wy0, wx0),
                    _mm256_mul_pd(wy0, wx1),
                    _mm256_mul_pd(wy1, wx0),
                    _mm256_mul_pd(wy1, wx1),
                ]
            });
            // Three channels: per half and row (upper, lower), the four pixels' rows of taps, one
            // in each 64-bit lane.
            let rows = if C == 3 {
                [0, 1].map(|half| {
                    [0, stride].map(|below| {
                        let row = |q: usize| six(tops[4 * half + q] as u32 as usize + below);
                        _mm256_setr_epi64x(row(0), row(1), row(2), row(3))
                    })
                })
            } else {
                [[_mm256_setzero_si256(); 2]; 2]
            };
            for ch in 0..C {
                // One channel: per half, a 128-bit lane for each pair of pixels, their taps in the
                // low 8 bytes, 2⁵²'s bits in the high 8.
                let packed = if C == 1 {
                    [0, 4].map(|p| {
                        let pair = |q: usize| taps_of(tops[q]) | taps_of(tops[q + 1]) << 32;
                        let lanes = _mm256_inserti128_si256::<1>(
                            _mm256_castsi128_si256(_mm_cvtsi64_si128(pair(p) as i64)),
                            _mm_cvtsi64_si128(pair(p + 2) as i64),
                        );
                        _mm256_or_si256(lanes, magic)
                    })
                } else {
                    [_mm256_setzero_si256(); 2]
                };
                // Tap n of the half's four pixels, `2⁵² + tap` in each 64-bit lane: the tap's byte
                // in the lowest byte, 2⁵²'s bits in the top two.
                let tap = |half: usize, n: i64| {
                    let biased = if C == 1 {
                        let spread = |byte: i64| 0x0F0E_8080_8080_8000 | byte;
                        let spread =
                            _mm256_setr_epi64x(spread(n), spread(n + 4), spread(n), spread(n + 4));
                        _mm256_shuffle_epi8(packed[half], spread)
                    } else {
                        // Byte `ch` of the row for (i, ·), `ch + 3` for (i + 1, ·); each lane
                        // reads its own pixel's 8 bytes of the 128-bit half.
                        let byte = ch as i64 + 3 * (n % 2);
                        let from = |p: i64| {
                            (8 * p + 7) << 56
                                | (8 * p + 6) << 48
                                | 0x80_8080_8080 << 8
                                | (8 * p + byte)
                        };
                        let spread = _mm256_setr_epi64x(from(0), from(1), from(0), from(1));
                        _mm256_shuffle_epi8(rows[half][(n / 2) as usize], spread)
                    };
                    _mm256_sub_pd(_mm256_castsi256_pd(biased), two_52)
                };
                let rounded = [0, 1].map(|half| {
                    let weights = &weights[half];
                    // The scalar sum is `0.0 + w₀·p₀ + w₁·p₁ + w₂·p₂ + w₃·p₃`. Its leading
                    // `0.0 +` is left out: `w₀ = wy₀·wx₀ > 0` (both fractions are below 1) and
                    // `p₀ ≥ 0`, so `w₀·p₀ ≥ +0` and `0.0 + w₀·p₀ = w₀·p₀`, bit for bit.
                    let mut acc = _mm256_mul_pd(weights[0], tap(half, 0));
                    for (n, &weight) in (1..).zip(&weights[1..]) {
                        acc = _mm256_add_pd(acc, _mm256_mul_pd(weight, tap(half, n)));
                    }
                    // `round_byte`: trunc(acc + (0.5 − 2⁻⁵⁴)), a whole number in [0, 255].
                    _mm256_cvttpd_epi32(_mm256_add_pd(acc, below_half))
                });
                // In [0, 255], the saturating packs keep the values as they are.
                let words = _mm_packus_epi32(rounded[0], rounded[1]);
                let bytes = _mm_packus_epi16(words, words);
                if C == 1 {
                    // SAFETY: `out` holds LANES = 8 bytes.
                    unsafe { _mm_storel_epi64(out.as_mut_ptr().cast(), bytes) };
                } else {
                    let mut values = [0_u8; LANES];
                    // SAFETY: `values` holds LANES = 8 bytes.
                    unsafe { _mm_storel_epi64(values.as_mut_ptr().cast(), bytes) };
                    for (q, v) in values.into_iter().enumerate() {
                        out[q * C + ch] = v;
                    }
                }
            }
        }
    }
}
