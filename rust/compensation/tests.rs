use super::*;
use ndarray::{s, Array3, Axis};

const IDENTITY: [[f64; 3]; 2] = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

fn translation(tx: f64, ty: f64) -> [[f64; 3]; 2] {
    [[1.0, 0.0, tx], [0.0, 1.0, ty]]
}

/// A deterministic pseudo-random image.
fn pattern<T: Pixel>(h: usize, w: usize, c: usize, scale: f64) -> Array3<T> {
    let mut state = 0x9E37_79B9_7F4A_7C15_u64;
    Array3::from_shape_fn((h, w, c), |_| {
        state = state
            .wrapping_mul(6_364_136_223_846_793_005)
            .wrapping_add(1_442_695_040_888_963_407);
        T::from_f64(((state >> 11) as f64 / (1_u64 << 53) as f64 * scale).floor())
    })
}

fn all_borders() -> [Border; 4] {
    [
        Border::Constant(0.0),
        Border::Constant(7.0),
        Border::Replicate,
        Border::Reflect,
    ]
}

#[test]
fn identity_is_exact_for_every_dtype() {
    for border in all_borders() {
        for c in [1, 3] {
            let a = pattern::<u8>(7, 5, c, 256.0);
            assert_eq!(
                warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                a
            );
            let a = pattern::<u16>(7, 5, c, 65_536.0);
            assert_eq!(
                warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                a
            );
            let a = pattern::<f64>(7, 5, c, 1e6).mapv(|v| v.sqrt() - 123.456);
            assert_eq!(
                warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                a
            );
            let a = a.mapv(|v| v as f32);
            assert_eq!(
                warp_affine(a.view(), &IDENTITY, border, Interpolation::Bilinear),
                a
            );
        }
    }
}

#[test]
fn identity_keeps_non_finite_pixels_isolated() {
    let mut a = Array3::from_elem((4, 4, 1), 1.5_f32);
    a[[1, 1, 0]] = f32::NAN;
    a[[2, 2, 0]] = f32::INFINITY;
    let out = warp_affine(
        a.view(),
        &IDENTITY,
        Border::Reflect,
        Interpolation::Bilinear,
    );
    assert!(out[[1, 1, 0]].is_nan());
    assert_eq!(out[[2, 2, 0]], f32::INFINITY);
    assert_eq!(out[[1, 2, 0]], 1.5);
    assert_eq!(out[[2, 1, 0]], 1.5);
}

#[test]
fn integer_translation_is_a_shifted_copy() {
    let a = pattern::<u8>(6, 8, 3, 256.0);
    let (h, w, _) = a.dim();
    for (dx, dy) in [(2_i64, 1_i64), (-3, 2), (0, -4), (5, -1)] {
        // out(x, y) = in(x + dx, y + dy)
        let out = warp_affine(
            a.view(),
            &translation(dx as f64, dy as f64),
            Border::Constant(9.0),
            Interpolation::Bilinear,
        );
        for ((y, x, ch), &v) in out.indexed_iter() {
            let (u, v2) = (x as i64 + dx, y as i64 + dy);
            let expected = if (0..w as i64).contains(&u) && (0..h as i64).contains(&v2) {
                a[[v2 as usize, u as usize, ch]]
            } else {
                9
            };
            assert_eq!(v, expected, "shift ({dx}, {dy}) at ({x}, {y}, {ch})");
        }
    }
}

#[test]
fn rotation_by_90_degrees_is_transpose_and_flip() {
    let n = 7;
    let a = pattern::<f32>(n, n, 3, 1000.0);
    // out(x, y) = in(u = y, v = n − 1 − x): a quarter turn about the image centre.
    let m = [[0.0, 1.0, 0.0], [-1.0, 0.0, (n - 1) as f64]];
    let out = warp_affine(
        a.view(),
        &m,
        Border::Constant(-1.0),
        Interpolation::Bilinear,
    );
    let expected = a.view().permuted_axes([1, 0, 2]);
    let expected = expected.slice(s![.., ..;-1, ..]);
    assert_eq!(out, expected);
    // And the inverse quarter turn brings the image back.
    let back = [[0.0, -1.0, (n - 1) as f64], [1.0, 0.0, 0.0]];
    assert_eq!(
        warp_affine(
            out.view(),
            &back,
            Border::Replicate,
            Interpolation::Bilinear
        ),
        a
    );
}

#[test]
fn half_pixel_shift_averages_neighbours() {
    let a = pattern::<f64>(5, 6, 2, 100.0);
    let out = warp_affine(
        a.view(),
        &translation(0.5, 0.0),
        Border::Replicate,
        Interpolation::Bilinear,
    );
    for y in 0..5 {
        for x in 0..5 {
            for ch in 0..2 {
                let mean = 0.5 * a[[y, x, ch]] + 0.5 * a[[y, x + 1, ch]];
                assert_eq!(out[[y, x, ch]], mean);
            }
        }
    }
    let out = warp_affine(
        a.view(),
        &translation(0.5, 0.5),
        Border::Replicate,
        Interpolation::Bilinear,
    );
    for y in 0..4 {
        for x in 0..5 {
            let mean =
                0.25 * (a[[y, x, 1]] + a[[y, x + 1, 1]] + a[[y + 1, x, 1]] + a[[y + 1, x + 1, 1]]);
            assert!((out[[y, x, 1]] - mean).abs() < 1e-12);
        }
    }
    // A quarter-pixel shift weights 3:1.
    let out = warp_affine(
        a.view(),
        &translation(0.0, 0.25),
        Border::Replicate,
        Interpolation::Bilinear,
    );
    let want = 0.75 * a[[2, 3, 0]] + 0.25 * a[[3, 3, 0]];
    assert!((out[[2, 3, 0]] - want).abs() < 1e-12);
}

/// `1 × n` image with values 10, 20, …, warped by `out(x) = in(x + shift)`.
fn row(shift: f64, border: Border) -> Vec<f64> {
    let a = Array3::from_shape_fn((1, 5, 1), |(_, x, _)| 10.0 * (x + 1) as f64);
    warp_affine(
        a.view(),
        &translation(shift, 0.0),
        border,
        Interpolation::Bilinear,
    )
    .iter()
    .copied()
    .collect()
}

#[test]
fn border_modes_on_a_single_row() {
    // Input 10 20 30 40 50.
    assert_eq!(
        row(2.0, Border::Constant(-1.0)),
        [30.0, 40.0, 50.0, -1.0, -1.0]
    );
    assert_eq!(row(2.0, Border::Replicate), [30.0, 40.0, 50.0, 50.0, 50.0]);
    assert_eq!(row(2.0, Border::Reflect), [30.0, 40.0, 50.0, 50.0, 40.0]);
    assert_eq!(
        row(-3.0, Border::Constant(0.0)),
        [0.0, 0.0, 0.0, 10.0, 20.0]
    );
    assert_eq!(row(-3.0, Border::Replicate), [10.0, 10.0, 10.0, 10.0, 20.0]);
    assert_eq!(row(-3.0, Border::Reflect), [30.0, 20.0, 10.0, 10.0, 20.0]);
    // Far away, reflection is periodic with period 2n = 10.
    assert_eq!(row(-13.0, Border::Reflect), row(-3.0, Border::Reflect));
    assert_eq!(row(1e6 + 2.0, Border::Reflect), row(2.0, Border::Reflect));
    // Taps outside take the fill one by one: x = 3 samples u = −0.5 (fill 100, pixel 10).
    assert_eq!(
        row(-3.5, Border::Constant(100.0)),
        [100.0, 100.0, 100.0, 55.0, 15.0]
    );
    assert_eq!(row(-3.5, Border::Replicate), [10.0, 10.0, 10.0, 10.0, 15.0]);
    assert_eq!(row(-3.5, Border::Reflect), [35.0, 25.0, 15.0, 10.0, 15.0]);
    // A vertical half-pixel shift of a single row: the other row is outside / mirrored.
    let a = Array3::from_shape_fn((1, 5, 1), |(_, x, _)| 10.0 * (x + 1) as f64);
    let down = translation(0.0, 0.5);
    let out = warp_affine(
        a.view(),
        &down,
        Border::Constant(0.0),
        Interpolation::Bilinear,
    );
    assert_eq!(
        out.iter().copied().collect::<Vec<_>>(),
        [5.0, 10.0, 15.0, 20.0, 25.0]
    );
    assert_eq!(
        warp_affine(a.view(), &down, Border::Replicate, Interpolation::Bilinear),
        a
    );
    assert_eq!(
        warp_affine(a.view(), &down, Border::Reflect, Interpolation::Bilinear),
        a
    );
}

#[test]
fn border_modes_on_a_single_column() {
    // The same as the row test, transposed: an n × 1 image shifted along y.
    for (shift, border) in [
        (2.0, Border::Constant(-1.0)),
        (2.0, Border::Replicate),
        (-3.5, Border::Reflect),
        (-3.5, Border::Constant(100.0)),
        (1.25, Border::Reflect),
    ] {
        let a = Array3::from_shape_fn((5, 1, 1), |(y, _, _)| 10.0 * (y + 1) as f64);
        let column: Vec<f64> = warp_affine(
            a.view(),
            &translation(0.0, shift),
            border,
            Interpolation::Bilinear,
        )
        .iter()
        .copied()
        .collect();
        assert_eq!(column, row(shift, border), "{border:?} {shift}");
    }
    // A single pixel under Reflect and Replicate is constant everywhere.
    let one = Array3::from_elem((1, 1, 2), 42_u8);
    for border in [Border::Reflect, Border::Replicate] {
        let m = [[0.3, 0.7, -5.25], [1.5, -0.2, 3.75]];
        assert_eq!(
            warp_affine(one.view(), &m, border, Interpolation::Bilinear),
            one
        );
    }
}

#[test]
fn u8_rounds_half_away_from_zero_and_saturates() {
    assert_eq!(u8::from_f64(2.5), 3);
    assert_eq!(u8::from_f64(2.4999), 2);
    assert_eq!(u8::from_f64(254.5), 255);
    assert_eq!(u8::from_f64(300.0), 255);
    assert_eq!(u8::from_f64(-0.4), 0);
    assert_eq!(u8::from_f64(-7.0), 0);
    assert_eq!(u8::from_f64(f64::NAN), 0);
    assert_eq!(u8::from_f64(f64::INFINITY), 255);
    assert_eq!(u16::from_f64(65_535.5), 65_535);
    assert_eq!(u16::from_f64(1.5), 2);
    assert_eq!(u16::from_f64(-1.5), 0);
    assert_eq!(f32::from_f64(1e300), f32::INFINITY);
    // Interpolated values: (1 + 2) / 2 = 1.5 rounds to 2 (OpenCV rounds half to even: 2 too,
    // but (2 + 3) / 2 = 2.5 gives 3 here and 2 in OpenCV).
    let a = Array3::from_shape_vec((1, 3, 1), vec![1_u8, 2, 3]).unwrap();
    let out = warp_affine(
        a.view(),
        &translation(0.5, 0.0),
        Border::Replicate,
        Interpolation::Bilinear,
    );
    assert_eq!(out.iter().copied().collect::<Vec<_>>(), [2, 3, 3]);
    // The fill is converted to the pixel type first.
    let out = warp_affine(
        a.view(),
        &translation(10.0, 0.0),
        Border::Constant(300.0),
        Interpolation::Bilinear,
    );
    assert!(out.iter().all(|&v| v == 255));
    let out = warp_affine(
        a.view(),
        &translation(10.0, 0.0),
        Border::Constant(37.6),
        Interpolation::Bilinear,
    );
    assert!(out.iter().all(|&v| v == 38));
    let out = warp_affine(
        a.view(),
        &translation(-0.5, 0.0),
        Border::Constant(37.6),
        Interpolation::Bilinear,
    );
    assert_eq!(out[[0, 0, 0]], 20); // (38 + 1) / 2 = 19.5
}

#[test]
fn channels_are_independent() {
    let a = pattern::<f64>(6, 7, 3, 255.0);
    let m = [[0.9, -0.2, 1.1], [0.25, 1.05, -0.6]];
    let out = warp_affine(a.view(), &m, Border::Reflect, Interpolation::Bilinear);
    for ch in 0..3 {
        let plane = a.slice(s![.., .., ch..ch + 1]);
        let single = warp_affine(plane, &m, Border::Reflect, Interpolation::Bilinear);
        assert_eq!(single.index_axis(Axis(2), 0), out.index_axis(Axis(2), ch));
    }
}

#[test]
fn strided_views_are_read_correctly() {
    let a = pattern::<u16>(8, 10, 3, 4000.0);
    let view = a.slice(s![..;2, ..;-1, 1..]);
    let m = [[1.0, 0.1, 0.3], [-0.1, 1.0, 0.2]];
    let owned = view.to_owned();
    assert_eq!(
        warp_affine(view, &m, Border::Replicate, Interpolation::Bilinear),
        warp_affine(owned.view(), &m, Border::Replicate, Interpolation::Bilinear)
    );
}

#[test]
fn a_warp_into_a_used_buffer_writes_every_value_and_allocates_nothing() {
    let theta = 0.2_f64;
    let m = [
        [theta.cos(), -theta.sin(), 3.3],
        [theta.sin(), theta.cos(), -2.6],
    ];
    // Below and above the parallel threshold; one, three and four channels.
    for (h, w, c) in [(37, 41, 1), (29, 23, 3), (17, 19, 4), (260, 256, 1)] {
        let a = pattern::<u8>(h, w, c, 256.0);
        for border in all_borders() {
            for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                let fresh = warp_affine(a.view(), &m, border, interpolation);
                let mut out = vec![0xa5_u8; h * w * c];
                let ((), n) = crate::allocations::count(|| {
                    warp_affine_into(a.view(), &m, border, interpolation, &mut out)
                });
                assert_eq!(out, fresh.as_slice().unwrap(), "{h}×{w}×{c} {border:?}");
                if h * w < PARALLEL_THRESHOLD {
                    assert_eq!(n, 0, "{h}×{w}×{c} {border:?} {interpolation:?}");
                }
            }
        }
    }
    let f = pattern::<f64>(31, 33, 2, 1.0);
    let mut out = vec![f64::NAN; 31 * 33 * 2];
    warp_affine_into(
        f.view(),
        &m,
        Border::Reflect,
        Interpolation::Bilinear,
        &mut out,
    );
    let fresh = warp_affine(f.view(), &m, Border::Reflect, Interpolation::Bilinear);
    assert!(out
        .iter()
        .zip(fresh.iter())
        .all(|(a, b)| a.to_bits() == b.to_bits()));
}

#[test]
fn parallel_and_serial_are_bit_identical() {
    let a = pattern::<f32>(67, 53, 3, 1.0e4);
    let theta = 0.3_f64;
    let m = [
        [theta.cos(), -theta.sin(), 4.7],
        [theta.sin(), theta.cos(), -3.1],
    ];
    for border in all_borders() {
        let serial =
            warp_affine_with_threshold(a.view(), &m, border, Interpolation::Bilinear, usize::MAX);
        let parallel = warp_affine_with_threshold(a.view(), &m, border, Interpolation::Bilinear, 0);
        let s: Vec<u32> = serial.iter().map(|v| v.to_bits()).collect();
        let p: Vec<u32> = parallel.iter().map(|v| v.to_bits()).collect();
        assert_eq!(s, p);
    }
    // The public entry point on an image above the threshold.
    let big = pattern::<u8>(260, 256, 1, 256.0);
    const { assert!(260 * 256 >= PARALLEL_THRESHOLD) };
    let m = translation(0.5, 0.25);
    assert_eq!(
        warp_affine(big.view(), &m, Border::Reflect, Interpolation::Bilinear),
        warp_affine_with_threshold(
            big.view(),
            &m,
            Border::Reflect,
            Interpolation::Bilinear,
            usize::MAX
        )
    );
}

#[test]
fn empty_images_and_odd_matrices_never_panic() {
    for shape in [(0, 0, 0), (0, 5, 1), (5, 0, 3), (3, 4, 0)] {
        let a = Array3::<u8>::zeros(shape);
        assert_eq!(
            warp_affine(
                a.view(),
                &IDENTITY,
                Border::Reflect,
                Interpolation::Bilinear
            )
            .dim(),
            shape
        );
    }
    let a = pattern::<u8>(4, 5, 2, 256.0);
    let odd = [
        f64::NAN,
        f64::INFINITY,
        f64::NEG_INFINITY,
        1e300,
        -1e300,
        1e-300,
    ];
    for &bad in &odd {
        for k in 0..6 {
            let mut m = [[0.8, 0.1, 0.5], [-0.1, 1.2, 0.25]];
            m[k / 3][k % 3] = bad;
            for border in all_borders() {
                let out = warp_affine(a.view(), &m, border, Interpolation::Bilinear);
                assert_eq!(out.dim(), a.dim());
            }
        }
    }
    // NaN coordinates: the fill under Constant, the first pixel otherwise.
    let nan = [[f64::NAN, 0.0, 0.0], [0.0, f64::NAN, 0.0]];
    let out = warp_affine(
        a.view(),
        &nan,
        Border::Constant(5.0),
        Interpolation::Bilinear,
    );
    assert!(out.iter().all(|&v| v == 5));
    let out = warp_affine(a.view(), &nan, Border::Replicate, Interpolation::Bilinear);
    for ((_, _, ch), &v) in out.indexed_iter() {
        assert_eq!(v, a[[0, 0, ch]]);
    }
    // +∞ along x: the last column.
    let inf = [[0.0, 0.0, f64::INFINITY], [0.0, 1.0, 0.0]];
    for border in [Border::Replicate, Border::Reflect] {
        let out = warp_affine(a.view(), &inf, border, Interpolation::Bilinear);
        for ((y, _, ch), &v) in out.indexed_iter() {
            assert_eq!(v, a[[y, 4, ch]]);
        }
    }
    // Non-finite pixels and fills.
    let f = Array3::from_elem((3, 3, 1), f64::NAN);
    let out = warp_affine(
        f.view(),
        &translation(0.5, 0.5),
        Border::Constant(f64::INFINITY),
        Interpolation::Bilinear,
    );
    assert!(out.iter().all(|v| v.is_nan()));
    let f = Array3::from_elem((3, 3, 1), 1.0_f64);
    let out = warp_affine(
        f.view(),
        &translation(5.0, 0.0),
        Border::Constant(f64::NAN),
        Interpolation::Bilinear,
    );
    assert!(out.iter().all(|v| v.is_nan()));
}

proptest::proptest! {
    #[test]
    fn arbitrary_matrices_and_sizes_never_panic(
        h in 0..5_usize,
        w in 0..5_usize,
        c in 0..3_usize,
        entries in proptest::array::uniform6(proptest::num::f64::ANY),
        border_kind in 0..3_u8,
        fill in proptest::num::f64::ANY,
    ) {
        let m = [
            [entries[0], entries[1], entries[2]],
            [entries[3], entries[4], entries[5]],
        ];
        let border = match border_kind {
            0 => Border::Constant(fill),
            1 => Border::Replicate,
            _ => Border::Reflect,
        };
        let a = pattern::<u8>(h, w, c, 256.0);
        proptest::prop_assert_eq!(warp_affine(a.view(), &m, border, Interpolation::Bilinear).dim(), (h, w, c));
        let f = pattern::<f32>(h, w, c, 1.0);
        proptest::prop_assert_eq!(warp_affine(f.view(), &m, border, Interpolation::Bilinear).dim(), (h, w, c));
    }

    #[test]
    fn results_stay_within_the_input_range(
        entries in proptest::array::uniform6(-20.0..20.0_f64),
        border_kind in 0..3_u8,
    ) {
        // Bilinear interpolation is a convex combination of taps (and the fill).
        let m = [
            [entries[0], entries[1], entries[2]],
            [entries[3], entries[4], entries[5]],
        ];
        let border = match border_kind {
            0 => Border::Constant(0.0),
            1 => Border::Replicate,
            _ => Border::Reflect,
        };
        let a = pattern::<f64>(5, 6, 2, 100.0);
        let (lo, hi) = a.iter().fold((0.0_f64, 0.0_f64), |(l, h), &v| (l.min(v), h.max(v)));
        for &v in warp_affine(a.view(), &m, border, Interpolation::Bilinear).iter() {
            proptest::prop_assert!(v >= lo - 1e-9 && v <= hi + 1e-9);
        }
    }
}

/// One block of `rust/testdata/warp_fixture.txt`.
struct Block {
    kind: String,
    dtype: String,
    border: String,
    fill: f64,
    shape: (usize, usize, usize),
    values: Vec<f64>,
}

fn parse_fixture(text: &str) -> ([[f64; 3]; 2], Vec<Block>) {
    let mut matrix = [[0.0; 3]; 2];
    let mut blocks = Vec::new();
    let mut lines = text
        .lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'));
    while let Some(line) = lines.next() {
        let words: Vec<&str> = line.split_whitespace().collect();
        match words[0] {
            "matrix" => {
                for k in 0..6 {
                    matrix[k / 3][k % 3] = words[k + 1].parse().unwrap();
                }
            }
            "block" => {
                let dim = |k: usize| words[k].parse::<usize>().unwrap();
                let shape = (dim(5), dim(6), dim(7));
                let values: Vec<f64> = lines
                    .next()
                    .unwrap()
                    .split_whitespace()
                    .map(|v| v.parse().unwrap())
                    .collect();
                assert_eq!(values.len(), shape.0 * shape.1 * shape.2);
                blocks.push(Block {
                    kind: words[1].to_string(),
                    dtype: words[2].to_string(),
                    border: words[3].to_string(),
                    fill: words[4].parse().unwrap(),
                    shape,
                    values,
                });
            }
            other => panic!("unexpected fixture line starting with {other}"),
        }
    }
    (matrix, blocks)
}

/// Maximum |egocomp − cv2| over all pixels and over the pixels whose sample lies inside the
/// image (all four taps in range).
fn compare<T: Pixel>(input: &Block, expected: &Block, matrix: &[[f64; 3]; 2]) -> (f64, f64) {
    let border = match expected.border.as_str() {
        "constant" => Border::Constant(expected.fill),
        "replicate" => Border::Replicate,
        "reflect" => Border::Reflect,
        other => panic!("unknown border {other}"),
    };
    let data: Vec<T> = input.values.iter().map(|&v| T::from_f64(v)).collect();
    let image = Array3::from_shape_vec(input.shape, data).unwrap();
    let out = warp_affine(image.view(), matrix, border, Interpolation::Bilinear);
    let (h, w, c) = input.shape;
    let (mut all, mut interior) = (0.0_f64, 0.0_f64);
    for ((y, x, ch), v) in out.indexed_iter() {
        let want = expected.values[(y * w + x) * c + ch];
        let diff = (v.to_f64() - want).abs();
        all = all.max(diff);
        let u = matrix[0][0] * x as f64 + matrix[0][1] * y as f64 + matrix[0][2];
        let v = matrix[1][0] * x as f64 + matrix[1][1] * y as f64 + matrix[1][2];
        if u >= 0.0 && u <= (w - 1) as f64 && v >= 0.0 && v <= (h - 1) as f64 {
            interior = interior.max(diff);
        }
    }
    (all, interior)
}

#[test]
fn matches_cv2_warp_affine_fixture() {
    let (matrix, blocks) = parse_fixture(include_str!("../testdata/warp_fixture.txt"));
    let mut checked = 0;
    let mut input = None;
    for block in &blocks {
        if block.kind == "input" {
            input = Some(block);
            continue;
        }
        let input = input.unwrap();
        let (all, interior) = match block.dtype.as_str() {
            "uint8" => {
                let (all, interior) = compare::<u8>(input, block, &matrix);
                // OpenCV rounds half to even, egocomp half away from zero.
                assert!(
                    interior <= 1.0 && all <= 1.0,
                    "{} {all} {interior}",
                    block.border
                );
                (all, interior)
            }
            "float32" => {
                let (all, interior) = compare::<f32>(input, block, &matrix);
                // OpenCV 5 interpolates in f32 with exact (unquantised) weights.
                assert!(
                    interior <= 1e-5 && all <= 1e-5,
                    "{} {all} {interior}",
                    block.border
                );
                (all, interior)
            }
            other => panic!("unknown dtype {other}"),
        };
        assert!(all.is_finite() && interior.is_finite());
        checked += 1;
    }
    assert_eq!(checked, 6);
}

#[test]
fn nearest_reads_one_pixel_and_rounds_half_up() {
    let a = Array3::from_shape_fn((1, 4, 1), |(_, x, _)| (10 * x) as u8);
    let near = |tx: f64| {
        warp_affine(
            a.view(),
            &translation(tx, 0.0),
            Border::Constant(0.0),
            Interpolation::Nearest,
        )
    };
    assert_eq!(near(0.4).into_raw_vec_and_offset().0, vec![0, 10, 20, 30]);
    assert_eq!(near(0.5).into_raw_vec_and_offset().0, vec![10, 20, 30, 0]);
    assert_eq!(near(-0.6).into_raw_vec_and_offset().0, vec![0, 0, 10, 20]);
}

/// The fast paths against the plain reference, bit for bit.
mod fast_paths {
    #[cfg(target_arch = "x86_64")]
    use super::super::kernels::interior_bytes_avx2;
    use super::super::kernels::{interior_bytes, interior_bytes_portable, round_byte};
    use super::super::sampler::{floor, partition_point, row_run, Bound};
    use super::*;
    use ndarray::{s, Array3};

    /// Channel `ch` of output pixel `(y, x)` in its plainest form: the sample coordinates, the
    /// four bilinear taps `(floor, 1 − fraction)` and `(floor + 1, fraction)` along each axis
    /// (one pixel after rounding to the nearest), each pixel index resolved through the border
    /// (the fill outside), and their sum from 0.0, rows outer, with the taps of weight zero not
    /// read, then the plain conversion to `T`.
    ///
    /// A coordinate beyond the border is first moved onto it ([`onto_border`]): then its axis has
    /// one tap of weight 1 and the other of weight 0, where resolving each of the two taps would
    /// give the same pixel (or the fill) twice with weights that add up to 1 only up to rounding.
    /// The warp documents the one tap of weight 1, so this reference matches it to the bit.
    fn plain_sample<T: Plain>(
        image: &ArrayView3<T>,
        m: &[[f64; 3]; 2],
        border: Border,
        interpolation: Interpolation,
        (y, x, ch): (usize, usize, usize),
    ) -> T {
        let fill = match border {
            Border::Constant(v) => T::plain_from_f64(v).to_f64(),
            Border::Replicate | Border::Reflect => 0.0,
        };
        let [[a, b, tx], [d, e, ty]] = *m;
        let (xf, yf) = (x as f64, y as f64);
        plain_sample_at(
            image,
            (a * xf + b * yf + tx, d * xf + e * yf + ty),
            fill,
            border,
            interpolation,
            ch,
        )
    }

    /// [`plain_sample`] for a homography: the sample coordinates times the reciprocal of the third
    /// row's divisor, or NaN where that is not above zero.
    fn plain_perspective_sample<T: Plain>(
        image: &ArrayView3<T>,
        m: &[[f64; 3]; 3],
        border: Border,
        interpolation: Interpolation,
        (y, x, ch): (usize, usize, usize),
    ) -> T {
        let fill = match border {
            Border::Constant(v) => T::plain_from_f64(v).to_f64(),
            Border::Replicate | Border::Reflect => 0.0,
        };
        let [[a, b, tx], [d, e, ty], [g, hh, i]] = *m;
        let (xf, yf) = (x as f64, y as f64);
        let divisor = g * xf + hh * yf + i;
        let (u, v) = if divisor > 0.0 {
            let r = 1.0 / divisor;
            ((a * xf + b * yf + tx) * r, (d * xf + e * yf + ty) * r)
        } else {
            (f64::NAN, f64::NAN)
        };
        plain_sample_at(image, (u, v), fill, border, interpolation, ch)
    }

    /// Channel `ch` of the input's sample at `(u, v)`, as [`plain_sample`] describes.
    fn plain_sample_at<T: Plain>(
        image: &ArrayView3<T>,
        (mut u, mut v): (f64, f64),
        fill: f64,
        border: Border,
        interpolation: Interpolation,
        ch: usize,
    ) -> T {
        let (h, w, _) = image.dim();
        if interpolation == Interpolation::Nearest {
            (u, v) = ((u + 0.5).floor(), (v + 0.5).floor());
        }
        let (u, v) = (onto_border(u, w, border), onto_border(v, h, border));
        let (i0, j0) = (u.floor(), v.floor());
        let (fx, fy) = (u - i0, v - j0);
        let mut acc = 0.0;
        for (j, wy) in [(j0, 1.0 - fy), (j0 + 1.0, fy)] {
            for (i, wx) in [(i0, 1.0 - fx), (i0 + 1.0, fx)] {
                let weight = wy * wx;
                if weight == 0.0 {
                    continue;
                }
                acc += weight
                    * match (pixel(j, h, border), pixel(i, w, border)) {
                        (Some(j), Some(i)) => image[[j, i, ch]].to_f64(),
                        _ => fill,
                    };
            }
        }
        T::plain_from_f64(acc)
    }

    /// Where a sample coordinate along an axis of `n` pixels lands: with a constant border,
    /// at −1 (a fill pixel) from −1 outwards, at `n` and beyond, and for NaN; replicated, clamped
    /// to the first and last pixel (NaN at the first); reflected, where it is (±∞ at the edge
    /// pixel of its sign, NaN at the first).
    fn onto_border(coord: f64, n: usize, border: Border) -> f64 {
        let last = (n - 1) as f64;
        match border {
            Border::Constant(_) if coord > -1.0 && coord < n as f64 => coord,
            Border::Constant(_) => -1.0,
            Border::Replicate | Border::Reflect if coord.is_nan() => 0.0,
            Border::Replicate => coord.clamp(0.0, last),
            Border::Reflect if coord == f64::INFINITY => last,
            Border::Reflect if coord == f64::NEG_INFINITY => 0.0,
            Border::Reflect => coord,
        }
    }

    /// The pixel that a whole-numbered tap index `i` along an axis of `n` pixels reads, `None`
    /// for the fill: `cv2.BORDER_CONSTANT`, `BORDER_REPLICATE` (`aaa|abcd|ddd`) and
    /// `BORDER_REFLECT` (`cba|abcd|dcb`, period 2n).
    fn pixel(i: f64, n: usize, border: Border) -> Option<usize> {
        match border {
            Border::Constant(_) => (i >= 0.0 && i < n as f64).then_some(i as usize),
            Border::Replicate => Some((i.max(0.0) as usize).min(n - 1)),
            Border::Reflect => {
                let p = i.rem_euclid(2.0 * n as f64) as usize;
                Some(if p < n { p } else { 2 * n - 1 - p })
            }
        }
    }

    /// The plain conversions (`round` then `as` for integers), and the bits of a value.
    ///
    /// Every NaN has the same bits here: Rust (like LLVM) leaves the sign and payload of a NaN
    /// result unspecified, and they depend on the operand order the compiler picks for a
    /// commutative `+` or `·` of two NaNs, so they differ between two compilations of the same
    /// sum.
    trait Plain: Pixel {
        fn plain_from_f64(v: f64) -> Self;
        fn bits(self) -> u64;
    }

    impl Plain for u8 {
        fn plain_from_f64(v: f64) -> Self {
            v.round() as u8
        }
        fn bits(self) -> u64 {
            self.into()
        }
    }

    impl Plain for u16 {
        fn plain_from_f64(v: f64) -> Self {
            v.round() as u16
        }
        fn bits(self) -> u64 {
            self.into()
        }
    }

    impl Plain for f32 {
        fn plain_from_f64(v: f64) -> Self {
            v as f32
        }
        fn bits(self) -> u64 {
            if self.is_nan() {
                u64::MAX
            } else {
                self.to_bits().into()
            }
        }
    }

    impl Plain for f64 {
        fn plain_from_f64(v: f64) -> Self {
            v
        }
        fn bits(self) -> u64 {
            if self.is_nan() {
                u64::MAX
            } else {
                self.to_bits()
            }
        }
    }

    struct Rng(u64);

    impl Rng {
        fn next(&mut self) -> u64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let x = self.0 ^ (self.0 >> 33);
            x.wrapping_mul(0xFF51_AFD7_ED55_8CCD) ^ (x >> 29)
        }

        fn unit(&mut self) -> f64 {
            (self.next() >> 11) as f64 / (1_u64 << 53) as f64
        }

        fn below(&mut self, n: usize) -> usize {
            (self.next() % n as u64) as usize
        }

        /// A matrix whose samples cover the image and its edges: a rotation (sometimes none or a
        /// quarter turn), a scale and a shift, with whole, half and arbitrary entries.
        fn matrix(&mut self, h: usize, w: usize) -> [[f64; 3]; 2] {
            let theta = match self.below(4) {
                0 => 0.0,
                1 => std::f64::consts::FRAC_PI_2 * self.below(4) as f64,
                _ => (self.unit() - 0.5) * 0.6,
            };
            let scale = match self.below(3) {
                0 => 1.0,
                _ => 0.5 + 1.5 * self.unit(),
            };
            let shift = |rng: &mut Self, n: usize| match rng.below(4) {
                0 => (rng.below(2 * n + 3) as f64) - (n as f64 + 1.0),
                1 => (rng.below(4 * n + 6) as f64) / 2.0 - (n as f64 + 1.5),
                _ => (rng.unit() - 0.5) * (n as f64 + 4.0),
            };
            let (s, c) = theta.sin_cos();
            [
                [scale * c, -scale * s, shift(self, w)],
                [scale * s, scale * c, shift(self, h)],
            ]
        }

        /// A pixel value, for float types sometimes ±0, ±∞, NaN or huge.
        fn value<T: Plain>(&mut self, max: f64, special: bool) -> T {
            if special && self.below(12) == 0 {
                let v = [
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    -0.0,
                    f64::MAX,
                    -1e300,
                    1e-310,
                ][self.below(7)];
                return T::plain_from_f64(v);
            }
            let v = self.unit() * max;
            T::plain_from_f64(if special { v - max / 3.0 } else { v.floor() })
        }
    }

    fn borders(rng: &mut Rng) -> [Border; 5] {
        let odd = [f64::NAN, f64::INFINITY, 300.0, -5.5, 1e300][rng.below(5)];
        [
            Border::Constant(0.0),
            Border::Constant(37.6),
            Border::Constant(odd),
            Border::Replicate,
            Border::Reflect,
        ]
    }

    /// A random image of 1–12 × 1–14 pixels and 1–3 channels, with a row and two columns to spare
    /// for [`round_view`].
    fn random_image<T: Plain>(rng: &mut Rng, max: f64, special: bool) -> Array3<T> {
        let (h, w, c) = (1 + rng.below(12), 1 + rng.below(14), 1 + rng.below(3));
        Array3::from_shape_fn((h + 1, w + 2, c), |_| rng.value::<T>(max, special))
    }

    /// The view of a [`random_image`] that round `round` checks: every other one a strided view
    /// (a reversed column order).
    fn round_view<T>(image: &Array3<T>, round: usize) -> ArrayView3<'_, T> {
        let (h, w, _) = image.dim();
        let (h, w) = (h - 1, w - 2);
        if round % 2 == 0 {
            image.slice(s![..h, ..w, ..])
        } else {
            image.slice(s![1.., ..w;-1, ..])
        }
    }

    /// Checks `warp_affine` against the plain reference on random images, matrices and views.
    fn agrees_with_plain<T: Plain>(max: f64, special: bool, seed: u64) {
        let mut rng = Rng(seed);
        for round in 0..60 {
            let image = random_image::<T>(&mut rng, max, special);
            let view = round_view(&image, round);
            let (h, w, c) = view.dim();
            for _ in 0..4 {
                let m = rng.matrix(h, w);
                for border in borders(&mut rng) {
                    for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                        let out = warp_affine(view, &m, border, interpolation);
                        for (at, &got) in out.indexed_iter() {
                            let want = plain_sample(&view, &m, border, interpolation, at);
                            assert_eq!(
                                got.bits(),
                                want.bits(),
                                "{m:?} {border:?} {interpolation:?} ({h}, {w}, {c}) at {at:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    /// Checks `warp_perspective_into` against the plain reference on random images and
    /// homographies, some of whose pixels see points behind the camera.
    fn homographies_agree_with_plain<T: Plain>(max: f64, special: bool, seed: u64) {
        let mut rng = Rng(seed);
        for round in 0..40 {
            let image = random_image::<T>(&mut rng, max, special);
            let view = round_view(&image, round);
            let (h, w, c) = view.dim();
            for k in 0..4 {
                let [m0, m1] = rng.matrix(h, w);
                // Small perspective terms, and in one case of four a divisor that crosses zero.
                let reach = if k == 3 { 0.5 } else { 0.02 };
                let third = [
                    reach * (rng.unit() - 0.5),
                    reach * (rng.unit() - 0.5),
                    0.9 + 0.2 * rng.unit(),
                ];
                let m = [m0, m1, third];
                for border in borders(&mut rng) {
                    for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                        let mut out = vec![T::from_f64(0.0); h * w * c];
                        warp_perspective_into(view, &m, border, interpolation, &mut out);
                        for (n, &got) in out.iter().enumerate() {
                            let at = (n / (w * c), n / c % w, n % c);
                            let want =
                                plain_perspective_sample(&view, &m, border, interpolation, at);
                            assert_eq!(
                                got.bits(),
                                want.bits(),
                                "{m:?} {border:?} {interpolation:?} ({h}, {w}, {c}) at {at:?}"
                            );
                        }
                    }
                }
            }
        }
    }

    #[test]
    fn homographies_match_the_plain_reference_bit_for_bit() {
        homographies_agree_with_plain::<u8>(256.0, false, 11);
        homographies_agree_with_plain::<u16>(65_536.0, false, 12);
        homographies_agree_with_plain::<f32>(1000.0, true, 13);
        homographies_agree_with_plain::<f64>(1e6, true, 14);
    }

    #[test]
    fn a_third_row_of_0_0_1_is_the_affine_warp_to_the_bit() {
        let mut rng = Rng(15);
        for _ in 0..20 {
            let image = Array3::from_shape_fn((40, 300, 3), |_| rng.value::<u8>(256.0, false));
            let m = rng.matrix(40, 300);
            for border in borders(&mut rng) {
                let affine = warp_affine(image.view(), &m, border, Interpolation::Bilinear);
                let mut out = vec![0_u8; 40 * 300 * 3];
                warp_perspective_into(
                    image.view(),
                    &[m[0], m[1], [0.0, 0.0, 1.0]],
                    border,
                    Interpolation::Bilinear,
                    &mut out,
                );
                assert_eq!(affine.into_raw_vec_and_offset().0, out);
            }
        }
    }

    #[test]
    fn interior_and_edges_match_the_plain_reference_bit_for_bit() {
        agrees_with_plain::<u8>(256.0, false, 1);
        agrees_with_plain::<u16>(65_536.0, false, 2);
        agrees_with_plain::<f32>(1000.0, false, 3);
        agrees_with_plain::<f32>(1000.0, true, 4);
        agrees_with_plain::<f64>(1e6, false, 5);
        agrees_with_plain::<f64>(1e6, true, 6);
    }

    #[test]
    fn signed_zeros_tiny_and_odd_coefficients_match_the_plain_reference() {
        let mut rng = Rng(7);
        let f = Array3::from_shape_fn((6, 7, 2), |_| rng.value::<f64>(10.0, true));
        let u = Array3::from_shape_fn((6, 7, 2), |_| rng.value::<u8>(256.0, false));
        let n0 = -0.0;
        let matrices = [
            [[n0, n0, n0], [n0, n0, n0]],
            [[1.0, n0, n0], [n0, 1.0, n0]],
            [[n0, 1.0, 2.0], [1.0, n0, n0]],
            [[1e-300, 0.0, 5e-324], [0.0, 1.0, 1e-310]],
            [[1.0, 0.0, 1.0 - 1e-16], [0.0, 1.0, -1e-17]],
            [[1.0, 0.0, 5.0 - 1e-15], [0.0, 1.0, 4.999_999_999]],
            [[-1.0, 0.0, 6.0], [0.0, -1.0, 5.0]],
            [[1e-17, 0.0, 2.5], [0.0, 0.0, 2.5]],
            [[1e300, 0.0, -1e300], [0.0, 1.0, 0.5]],
            [[f64::NAN, 0.0, 0.0], [0.0, 1.0, 0.0]],
            [[1.0, 0.0, f64::INFINITY], [0.0, 1.0, 0.0]],
            [
                [0.999_999_999_999_999_9, 0.0, 0.0],
                [0.0, 1.000_000_000_000_000_2, 0.0],
            ],
        ];
        for m in &matrices {
            for border in borders(&mut rng) {
                for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                    let out = warp_affine(f.view(), m, border, interpolation);
                    for (at, &got) in out.indexed_iter() {
                        let want = plain_sample(&f.view(), m, border, interpolation, at);
                        assert_eq!(got.bits(), want.bits(), "{m:?} {border:?} {at:?}");
                    }
                    let out = warp_affine(u.view(), m, border, interpolation);
                    for (at, &got) in out.indexed_iter() {
                        let want = plain_sample(&u.view(), m, border, interpolation, at);
                        assert_eq!(got, want, "{m:?} {border:?} {at:?}");
                    }
                }
            }
        }
    }

    #[test]
    fn larger_images_match_the_plain_reference_serial_and_parallel() {
        let mut rng = Rng(8);
        let image = Array3::from_shape_fn((37, 150, 1), |_| rng.value::<u8>(256.0, false));
        let floats = Array3::from_shape_fn((37, 150, 3), |_| rng.value::<f32>(100.0, true));
        for _ in 0..6 {
            let m = rng.matrix(37, 150);
            for border in borders(&mut rng) {
                for interpolation in [Interpolation::Bilinear, Interpolation::Nearest] {
                    for threshold in [0, usize::MAX] {
                        let out = warp_affine_with_threshold(
                            image.view(),
                            &m,
                            border,
                            interpolation,
                            threshold,
                        );
                        for (at, &got) in out.indexed_iter() {
                            let want = plain_sample(&image.view(), &m, border, interpolation, at);
                            assert_eq!(got, want, "{m:?} {border:?} {at:?}");
                        }
                        let out = warp_affine_with_threshold(
                            floats.view(),
                            &m,
                            border,
                            interpolation,
                            threshold,
                        );
                        for (at, &got) in out.indexed_iter() {
                            let want = plain_sample(&floats.view(), &m, border, interpolation, at);
                            assert_eq!(got.bits(), want.bits(), "{m:?} {border:?} {at:?}");
                        }
                    }
                }
            }
        }
    }

    /// The `u8` interior paths (portable, and AVX2 where available) and their row runs, on their
    /// own, against the plain reference and a scan of every column.
    #[test]
    fn byte_interiors_and_runs_match_the_plain_reference() {
        let mut rng = Rng(10);
        for c in [1, 3] {
            let (h, w) = (23, 61);
            let image = Array3::from_shape_fn((h, w, c), |_| rng.value::<u8>(256.0, false));
            let view = image.view();
            let src = image.as_slice().expect("standard layout");
            for round in 0..40 {
                let mut m = rng.matrix(h, w);
                if round % 8 == 0 {
                    // Lines along the pixel grid and through pixel edges and centres.
                    m[0][0] = [1.0, -1.0, 0.5, 2.0][round / 8 % 4];
                    m[0][2] = m[0][2].round() / 2.0;
                }
                for nearest in [false, true] {
                    let interpolation = if nearest {
                        Interpolation::Nearest
                    } else {
                        Interpolation::Bilinear
                    };
                    let sampler = Sampler::new(view, &m, Border::Replicate, interpolation);
                    for y in 0..h {
                        let at = sampler.row_coords(y);
                        let inside = |x: usize| {
                            let (u, v) = at.uv(x as f64);
                            if nearest {
                                let (u, v) = (u + 0.5, v + 0.5);
                                u >= 0.0 && u < w as f64 && v >= 0.0 && v < h as f64
                            } else {
                                u >= 0.0 && u < (w - 1) as f64 && v >= 0.0 && v < (h - 1) as f64
                            }
                        };
                        let columns: Vec<usize> = (0..w).filter(|&x| inside(x)).collect();
                        let scanned = match (columns.first(), columns.last()) {
                            (Some(&a), Some(&b)) => (a, b + 1),
                            _ => (0, 0),
                        };
                        assert_eq!(scanned.1 - scanned.0, columns.len(), "{m:?} {y}");
                        let ends = [
                            [at.u(0.0), at.u((w - 1) as f64)],
                            [at.v(0.0), at.v((w - 1) as f64)],
                        ];
                        let (shift, bounds) = if nearest {
                            (
                                0.5,
                                [
                                    [Bound::AtLeast(0.0), Bound::Below(w as f64)],
                                    [Bound::AtLeast(0.0), Bound::Below(h as f64)],
                                ],
                            )
                        } else {
                            (
                                0.0,
                                [
                                    [Bound::AtLeast(0.0), Bound::Below((w - 1) as f64)],
                                    [Bound::AtLeast(0.0), Bound::Below((h - 1) as f64)],
                                ],
                            )
                        };
                        assert_eq!(row_run(w, &at, &ends, shift, bounds), scanned, "{m:?} {y}");
                        let (start, end) = scanned;
                        let mut portable = vec![0; (end - start) * c];
                        interior_bytes_portable(nearest, c, src, w, &at, start, &mut portable);
                        let mut dispatched = vec![0; (end - start) * c];
                        interior_bytes(nearest, c, src, w, &at, start, &mut dispatched);
                        let mut outputs = vec![portable, dispatched];
                        #[cfg(target_arch = "x86_64")]
                        if std::arch::is_x86_feature_detected!("avx2") {
                            let mut avx2 = vec![0; (end - start) * c];
                            // SAFETY: the CPU supports AVX2.
                            unsafe {
                                interior_bytes_avx2(nearest, c, src, w, &at, start, &mut avx2)
                            };
                            outputs.push(avx2);
                        }
                        for out in &outputs {
                            for (k, &got) in out.iter().enumerate() {
                                let at = (y, start + k / c, k % c);
                                let want =
                                    plain_sample(&view, &m, Border::Replicate, interpolation, at);
                                assert_eq!(got, want, "{m:?} {nearest} {at:?}");
                            }
                        }
                    }
                }
            }
        }
    }

    /// The AVX2 bilinear kernel (one and three channels) against the portable path, bit for bit,
    /// where the tests above reach it little: rows of several chunks, cut to start at any column
    /// and to end on any remainder; black-and-white and saturated images; small rotations with
    /// sub-pixel shifts (the compensating warps); and sample coordinates of −0.0.
    #[cfg(target_arch = "x86_64")]
    #[test]
    fn avx2_bilinear_kernel_matches_the_portable_path_on_long_rows() {
        if !std::arch::is_x86_feature_detected!("avx2") {
            return;
        }
        let mut rng = Rng(12);
        let (h, w) = (29, 300);
        let images: Vec<Array3<u8>> = [1, 3]
            .into_iter()
            .flat_map(|c| {
                [
                    Array3::from_shape_fn((h, w, c), |_| rng.value::<u8>(256.0, false)),
                    Array3::from_shape_fn((h, w, c), |_| [0, 255][rng.below(2)]),
                    Array3::from_shape_fn(
                        (h, w, c),
                        |_| if rng.below(50) == 0 { 254 } else { 255 },
                    ),
                ]
            })
            .collect();
        let n0 = -0.0;
        let mut matrices = vec![
            // u = v = −0.0 in every column, then u = −0.0 alone.
            [[n0, n0, n0], [n0, n0, n0]],
            [[n0, n0, n0], [0.01, 1.0, 0.5]],
            // Half-pixel shifts: every weight is 1/2 or 1/4.
            [[1.0, 0.0, 0.5], [0.0, 1.0, -0.5]],
        ];
        for _ in 0..12 {
            let theta = (rng.unit() - 0.5) * 6_f64.to_radians();
            let scale = 1.0 + (rng.unit() - 0.5) * 0.1;
            let (s, c) = theta.sin_cos();
            let (tx, ty) = ((rng.unit() - 0.5) * 60.0, (rng.unit() - 0.5) * 6.0);
            matrices.push([[scale * c, -scale * s, tx], [scale * s, scale * c, ty]]);
        }
        matrices.extend((0..4).map(|_| rng.matrix(h, w)));
        for image in &images {
            let src = image.as_slice().expect("standard layout");
            for m in &matrices {
                let sampler = Sampler::new(
                    image.view(),
                    m,
                    Border::Constant(0.0),
                    Interpolation::Bilinear,
                );
                for y in 0..h {
                    let at = sampler.row_coords(y);
                    let inside = |x: usize| {
                        let (u, v) = at.uv(x as f64);
                        u >= 0.0 && u < (w - 1) as f64 && v >= 0.0 && v < (h - 1) as f64
                    };
                    let Some(start) = (0..w).find(|&x| inside(x)) else {
                        continue;
                    };
                    let end = (start..w).find(|&x| !inside(x)).unwrap_or(w);
                    // The whole run, and the run cut by 0–8 columns at the start and 0–7 at
                    // the end.
                    let cut = (start + y % 9, end.saturating_sub(y * 5 % 8));
                    for (a, b) in [(start, end), cut] {
                        if a >= b {
                            continue;
                        }
                        let c = image.dim().2;
                        let mut portable = vec![0; (b - a) * c];
                        interior_bytes_portable(false, c, src, w, &at, a, &mut portable);
                        let mut avx2 = vec![0; (b - a) * c];
                        // SAFETY: the CPU supports AVX2.
                        unsafe { interior_bytes_avx2(false, c, src, w, &at, a, &mut avx2) };
                        assert_eq!(avx2, portable, "{c} channels, {m:?} {y} {a}..{b}");
                    }
                }
            }
        }
    }

    #[test]
    fn partition_point_takes_any_guess() {
        for n in 0..12 {
            for answer in 0..=n {
                for guess in [
                    f64::NAN,
                    f64::INFINITY,
                    f64::NEG_INFINITY,
                    -3.0,
                    0.4,
                    5.5,
                    1e300,
                ] {
                    let guesses = (0..=n + 1).map(|g| g as f64).chain([guess]);
                    for g in guesses {
                        assert_eq!(partition_point(0, n, g, |x| x < answer), answer, "{n} {g}");
                    }
                }
            }
        }
    }

    #[test]
    fn byte_rounding_matches_from_f64() {
        let mut rng = Rng(11);
        let mut values = vec![0.0, -0.0, 0.499_999_999_999_999_94, 255.0, 255.000_000_1];
        for k in 0..=511 {
            let half = f64::from(k) / 2.0;
            let mut up = half;
            let mut down = half;
            for _ in 0..4 {
                (up, down) = (up.next_up(), down.next_down());
                values.extend([up, down]);
            }
            values.push(half);
        }
        values.extend((0..100_000).map(|_| rng.unit() * 255.000_001));
        for v in values
            .into_iter()
            .filter(|&v| (0.0..=255.000_001).contains(&v))
        {
            assert_eq!(round_byte(v), u8::from_f64(v), "{v:e}");
            assert_eq!(round_byte(v), v.round() as u8, "{v:e}");
        }
    }

    #[test]
    fn fast_rounding_and_floor_match_std_bit_for_bit() {
        let mut rng = Rng(9);
        let mut values = vec![
            0.0,
            -0.0,
            0.5,
            -0.5,
            0.499_999_999_999_999_94,
            1.5,
            2.5,
            254.5,
            255.0,
            255.499_999_999_999_97,
            255.5,
            256.0,
            65_534.5,
            65_535.5,
            65_536.0,
            4_294_967_295.5,
            4_294_967_296.0,
            1e300,
            -1e300,
            f64::MAX,
            f64::MIN,
            f64::MIN_POSITIVE,
            5e-324,
            -5e-324,
            4_503_599_627_370_495.5,
            -4_503_599_627_370_495.5,
            4_503_599_627_370_496.0,
            9_007_199_254_740_993.0,
            f64::NAN,
            -f64::NAN,
            f64::INFINITY,
            f64::NEG_INFINITY,
        ];
        for k in -600..70_000 {
            let half = f64::from(k) / 2.0;
            values.extend([half, half.next_up(), half.next_down()]);
        }
        values.extend((0..20_000).map(|_| f64::from_bits(rng.next())));
        values.extend((0..20_000).map(|_| (rng.unit() - 0.3) * 70_000.0));
        for &v in &values {
            assert_eq!(u8::from_f64(v), v.round() as u8, "{v:e}");
            assert_eq!(u16::from_f64(v), v.round() as u16, "{v:e}");
            assert_eq!(floor(v).to_bits(), v.floor().to_bits(), "{v:e}");
        }
    }
}
