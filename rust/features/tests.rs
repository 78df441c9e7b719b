use super::*;
use crate::names::Named;
use ndarray::{array, s, Array2};
use std::collections::HashMap;

const WAVELETS: [Wavelet; 4] = [Wavelet::Haar, Wavelet::Db2, Wavelet::Db3, Wavelet::Db4];
const MODES: [Mode; 5] = [
    Mode::Zero,
    Mode::Constant,
    Mode::Symmetric,
    Mode::Reflect,
    Mode::Periodization,
];

fn max_diff(a: &Array2<f64>, b: &Array2<f64>) -> f64 {
    assert_eq!(a.dim(), b.dim(), "shape mismatch");
    a.iter()
        .zip(b)
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max)
}

#[test]
fn names_round_trip() {
    for w in WAVELETS {
        assert_eq!(Wavelet::from_name(w.name()), Some(w));
    }
    assert_eq!(Wavelet::from_name("db1"), Some(Wavelet::Haar));
    assert_eq!(Wavelet::from_name("db5"), None);
    assert_eq!(Wavelet::from_name("Haar"), None);
    for m in MODES {
        assert_eq!(Mode::from_name(m.name()), Some(m));
    }
    assert_eq!(Mode::from_name("periodic"), None);
}

#[test]
fn filters_equal_pywt_printed_values() {
    // `print(pywt.Wavelet(name).dec_lo, .dec_hi)` with pywt 1.8.0 (repr: shortest round trip)
    let printed: [(&str, &str, &str); 4] = [
        (
            "haar",
            "0.7071067811865476 0.7071067811865476",
            "-0.7071067811865476 0.7071067811865476",
        ),
        (
            "db2",
            "-0.12940952255126037 0.2241438680420134 0.8365163037378079 0.48296291314453416",
            "-0.48296291314453416 0.8365163037378079 -0.2241438680420134 -0.12940952255126037",
        ),
        (
            "db3",
            "0.03522629188570953 -0.08544127388202666 -0.13501102001025458 0.45987750211849154 \
             0.8068915093110925 0.33267055295008263",
            "-0.33267055295008263 0.8068915093110925 -0.45987750211849154 -0.13501102001025458 \
             0.08544127388202666 0.03522629188570953",
        ),
        (
            "db4",
            "-0.010597401785069032 0.0328830116668852 0.030841381835560764 -0.18703481171909309 \
             -0.027983769416859854 0.6308807679298589 0.7148465705529157 0.2303778133088965",
            "-0.2303778133088965 0.7148465705529157 -0.6308807679298589 -0.027983769416859854 \
             0.18703481171909309 0.030841381835560764 -0.0328830116668852 -0.010597401785069032",
        ),
    ];
    let parse =
        |s: &str| -> Vec<f64> { s.split_whitespace().map(|t| t.parse().unwrap()).collect() };
    for (name, lo, hi) in printed {
        let w = Wavelet::from_name(name).unwrap();
        assert_eq!(w.dec_lo(), parse(lo).as_slice(), "{name} dec_lo");
        assert_eq!(w.dec_hi(), parse(hi).as_slice(), "{name} dec_hi");
    }
}

#[test]
fn haar_2x2_by_hand() {
    // [[a, b], [c, d]]: cA = (a+b+c+d)/2, cH = (a+b−c−d)/2, cV = (a−b+c−d)/2, cD = (a−b−c+d)/2
    let (a, b, c, d) = (1.0, 2.0, 3.0, 4.0);
    let img = array![[a, b], [c, d]];
    for mode in MODES {
        let (ca, det) = dwt2(img.view(), Wavelet::Haar, mode);
        assert!(
            max_diff(&ca, &array![[(a + b + c + d) / 2.0]]) < 1e-15,
            "{mode:?}"
        );
        assert!(max_diff(&det.horizontal, &array![[(a + b - c - d) / 2.0]]) < 1e-15);
        assert!(max_diff(&det.vertical, &array![[(a - b + c - d) / 2.0]]) < 1e-15);
        assert!(max_diff(&det.diagonal, &array![[(a - b - c + d) / 2.0]]) < 1e-15);
    }
}

#[test]
fn haar_4x4_two_levels_by_hand() {
    let img = array![
        [1.0, 2.0, 0.0, 4.0],
        [3.0, 5.0, 1.0, 1.0],
        [0.0, 0.0, 2.0, 7.0],
        [6.0, 1.0, 3.0, 2.0]
    ];
    // Haar on 2×2 blocks, by the formulas of `haar_2x2_by_hand`.
    let block = |m: &Array2<f64>| -> [Array2<f64>; 4] {
        let (r, c) = (m.nrows() / 2, m.ncols() / 2);
        let mut out = [
            Array2::zeros((r, c)),
            Array2::zeros((r, c)),
            Array2::zeros((r, c)),
            Array2::zeros((r, c)),
        ];
        for i in 0..r {
            for j in 0..c {
                let (a, b) = (m[[2 * i, 2 * j]], m[[2 * i, 2 * j + 1]]);
                let (c, d) = (m[[2 * i + 1, 2 * j]], m[[2 * i + 1, 2 * j + 1]]);
                out[0][[i, j]] = (a + b + c + d) / 2.0;
                out[1][[i, j]] = (a + b - c - d) / 2.0;
                out[2][[i, j]] = (a - b + c - d) / 2.0;
                out[3][[i, j]] = (a - b - c + d) / 2.0;
            }
        }
        out
    };
    let [a1, h1, v1, d1] = block(&img);
    let [a2, h2, v2, d2] = block(&a1);
    // pywt.wavedec2(img, 'haar', level=2), printed
    assert_eq!(a2, array![[9.5]]);
    assert_eq!((h2[[0, 0]], v2[[0, 0]], d2[[0, 0]]), (-1.0, -0.5, 3.0));
    assert_eq!(h1, array![[-2.5, 1.0], [-3.5, 2.0]]);
    for mode in MODES {
        let dec = wavedec2(img.view(), Wavelet::Haar, 2, mode).unwrap();
        assert_eq!(dec.details.len(), 2);
        assert!(max_diff(&dec.approximation, &a2) < 1e-14, "{mode:?}");
        for (got, want) in [
            (&dec.details[0], [&h2, &v2, &d2]),
            (&dec.details[1], [&h1, &v1, &d1]),
        ] {
            assert!(max_diff(&got.horizontal, want[0]) < 1e-14);
            assert!(max_diff(&got.vertical, want[1]) < 1e-14);
            assert!(max_diff(&got.diagonal, want[2]) < 1e-14);
        }
    }
}

#[test]
fn output_shapes_for_odd_and_tiny_sizes() {
    // pywt.dwt2(zeros((r, c)), 'db3', mode=m)[0].shape, printed
    let db3 = [
        ((5, 7), (5, 6), (3, 4)),
        ((1, 3), (3, 4), (1, 2)),
        ((2, 9), (3, 7), (1, 5)),
    ];
    for (size, padded, periodized) in db3 {
        for mode in MODES {
            let (ca, det) = dwt2(Array2::zeros(size).view(), Wavelet::Db3, mode);
            let want = if mode == Mode::Periodization {
                periodized
            } else {
                padded
            };
            for c in [&ca, &det.horizontal, &det.vertical, &det.diagonal] {
                assert_eq!(c.dim(), want, "{size:?} {mode:?}");
            }
        }
    }
    for w in WAVELETS {
        let f = w.dec_lo().len();
        for mode in MODES {
            for (r, c) in [(1, 1), (3, 5), (7, 2), (11, 13), (2, 1)] {
                let (ca, _) = dwt2(Array2::<f64>::ones((r, c)).view(), w, mode);
                let len = |n: usize| {
                    if mode == Mode::Periodization {
                        n.div_ceil(2)
                    } else {
                        (n + f - 1) / 2
                    }
                };
                assert_eq!(ca.dim(), (len(r), len(c)), "{w:?} {mode:?} {r}x{c}");
            }
        }
    }
}

#[test]
fn degenerate_inputs_do_not_panic() {
    for w in WAVELETS {
        for mode in MODES {
            for size in [(0, 0), (0, 5), (4, 0), (1, 1), (1, 9)] {
                let (ca, det) = dwt2(Array2::<f64>::ones(size).view(), w, mode);
                if size.0 == 0 || size.1 == 0 {
                    assert!(ca.is_empty() && det.diagonal.is_empty());
                } else {
                    assert!(ca.iter().all(|v| v.is_finite()));
                }
            }
            let mut img = Array2::<f64>::zeros((8, 8));
            img[[3, 4]] = f64::NAN;
            img[[5, 1]] = f64::INFINITY;
            let dec = wavedec2(img.view(), w, 2, mode).unwrap();
            let sets = subband_points(&dec, w, mode, 0.1, (0, 0));
            assert_eq!(sets.len(), 6);
            for thr in [f64::NAN, -1.0, 2.0] {
                let img = Array2::from_shape_fn((8, 8), |(r, c)| (r * c) as f64);
                let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                assert_eq!(subband_points(&dec, w, mode, thr, (0, 0)).len(), 6);
            }
        }
    }
    // a constant (here: reflect, single sample) signal has no detail
    let (_, det) = dwt2(
        Array2::<f64>::ones((1, 4)).view(),
        Wavelet::Db2,
        Mode::Reflect,
    );
    assert!(det.vertical.iter().all(|v| v.abs() < 1e-15));
}

#[test]
fn wavedec2_errors() {
    let img = Array2::<f64>::zeros((8, 8));
    assert_eq!(
        wavedec2(img.view(), Wavelet::Haar, 0, Mode::Symmetric),
        Err(Error::InvalidArgument {
            name: "level",
            expected: "at least 1".to_string(),
            got: "0".to_string(),
        })
    );
    let cases = [
        ((3, 3), 2, 4),
        ((4, 3), 2, 4),
        ((3, 8), 2, 4),
        ((0, 8), 1, 2),
        ((1, 1), 1, 2),
        ((8, 8), 4, 16),
    ];
    for ((rows, cols), level, min) in cases {
        let img = Array2::<f64>::zeros((rows, cols));
        assert_eq!(
            wavedec2(img.view(), Wavelet::Db2, level, Mode::Zero),
            Err(Error::TooSmall {
                level,
                min,
                rows,
                cols
            }),
        );
    }
    for level in [63, 64, 1000, usize::MAX] {
        let res = wavedec2(img.view(), Wavelet::Db4, level, Mode::Periodization);
        assert!(matches!(res, Err(Error::TooSmall { .. })), "level {level}");
    }
    assert_eq!(
        wavedec2(img.view(), Wavelet::Db4, 64, Mode::Zero),
        Err(Error::TooSmall {
            level: 64,
            min: usize::MAX,
            rows: 8,
            cols: 8
        })
    );
    assert!(wavedec2(
        Array2::<f64>::zeros((4, 4)).view(),
        Wavelet::Db4,
        2,
        Mode::Zero
    )
    .is_ok());
}

#[test]
fn non_contiguous_views_match_owned() {
    let img = Array2::from_shape_fn((13, 17), |(r, c)| {
        ((r * 7 + c * 3) % 11) as f64 - 0.3 * c as f64
    });
    let t = img.t();
    let owned = t.to_owned();
    let strided = img.slice(s![..;2, ..;3]);
    for w in WAVELETS {
        for mode in MODES {
            assert_eq!(dwt2(t, w, mode), dwt2(owned.view(), w, mode));
            assert_eq!(
                dwt2(strided, w, mode),
                dwt2(strided.to_owned().view(), w, mode)
            );
        }
    }
}

// ---------------------------------------------------------------- pywt parity fixture

/// A whitespace-separated record of `testdata/dwt_fixtures.txt`.
struct Record<'a> {
    tag: &'a str,
    fields: Vec<&'a str>,
}

fn records(text: &str) -> Vec<Record<'_>> {
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut it = l.split_whitespace();
            let tag = it.next().unwrap();
            Record {
                tag,
                fields: it.collect(),
            }
        })
        .collect()
}

fn parse_array(rec: &Record<'_>, tag: &str) -> Array2<f64> {
    assert_eq!(rec.tag, tag);
    let r: usize = rec.fields[0].parse().unwrap();
    let c: usize = rec.fields[1].parse().unwrap();
    let v: Vec<f64> = rec.fields[2..].iter().map(|t| t.parse().unwrap()).collect();
    Array2::from_shape_vec((r, c), v).unwrap()
}

const FIXTURE: &str = include_str!("../testdata/dwt_fixtures.txt");

#[test]
fn wavedec2_matches_pywt_fixture() {
    let recs = records(FIXTURE);
    let mut images: HashMap<&str, Array2<f64>> = HashMap::new();
    let mut checked = 0;
    let mut worst = 0.0_f64;
    let mut i = 0;
    while i < recs.len() {
        let rec = &recs[i];
        match rec.tag {
            "image" => {
                let r: usize = rec.fields[1].parse().unwrap();
                let c: usize = rec.fields[2].parse().unwrap();
                let v: Vec<f64> = rec.fields[3..].iter().map(|t| t.parse().unwrap()).collect();
                images.insert(rec.fields[0], Array2::from_shape_vec((r, c), v).unwrap());
                i += 1;
            }
            "wavedec" => {
                let img = &images[rec.fields[0]];
                let w = Wavelet::from_name(rec.fields[1]).unwrap();
                let mode = Mode::from_name(rec.fields[2]).unwrap();
                let level: usize = rec.fields[3].parse().unwrap();
                let want_a = parse_array(&recs[i + 1], "cA");
                let mut want_details = Vec::new();
                for l in 0..level {
                    let base = i + 2 + 3 * l;
                    want_details.push(Subbands {
                        horizontal: parse_array(&recs[base], "cH"),
                        vertical: parse_array(&recs[base + 1], "cV"),
                        diagonal: parse_array(&recs[base + 2], "cD"),
                    });
                }
                i += 2 + 3 * level;
                let ctx = format!(
                    "{} {} {} level {level}",
                    rec.fields[0],
                    w.name(),
                    mode.name()
                );
                let got = wavedec2(img.view(), w, level, mode).unwrap();
                let mut compare =
                    |got: &Decomposition, want_a: &Array2<f64>, want_d: &[Subbands]| {
                        worst = worst.max(max_diff(&got.approximation, want_a));
                        assert_eq!(got.details.len(), want_d.len(), "{ctx}");
                        for (g, w) in got.details.iter().zip(want_d) {
                            worst = worst.max(max_diff(&g.horizontal, &w.horizontal));
                            worst = worst.max(max_diff(&g.vertical, &w.vertical));
                            worst = worst.max(max_diff(&g.diagonal, &w.diagonal));
                        }
                        assert!(worst < 1e-12, "{ctx}: max deviation {worst:e}");
                        checked += 1;
                    };
                compare(&got, &want_a, &want_details);
                if level == 2 && i < recs.len() && recs[i].tag == "approx1" {
                    let want_a1 = parse_array(&recs[i], "approx1");
                    i += 1;
                    let got1 = wavedec2(img.view(), w, 1, mode).unwrap();
                    compare(&got1, &want_a1, &want_details[1..]);
                    // and the single-level transform is the same thing
                    let (a, d) = dwt2(img.view(), w, mode);
                    compare(
                        &Decomposition {
                            approximation: a,
                            details: vec![d],
                        },
                        &want_a1,
                        &want_details[1..],
                    );
                }
            }
            "points" => {
                i += 1;
                while i < recs.len() && recs[i].tag == "set" {
                    i += 1;
                }
            }
            other => panic!("unexpected fixture record {other}"),
        }
    }
    // 4 images × 4 wavelets × 5 modes; 3 of the images at levels 2, 1 and via dwt2
    assert_eq!(checked, 4 * 5 * (3 * 3 + 1), "cases checked");
    eprintln!("pywt parity: {checked} cases, max deviation {worst:e}");
}

#[test]
fn subband_points_match_numpy_reference() {
    let recs = records(FIXTURE);
    let mut images: HashMap<&str, Array2<f64>> = HashMap::new();
    let mut checked = 0;
    let mut i = 0;
    while i < recs.len() {
        let rec = &recs[i];
        i += 1;
        if rec.tag == "image" {
            let r: usize = rec.fields[1].parse().unwrap();
            let c: usize = rec.fields[2].parse().unwrap();
            let v: Vec<f64> = rec.fields[3..].iter().map(|t| t.parse().unwrap()).collect();
            images.insert(rec.fields[0], Array2::from_shape_vec((r, c), v).unwrap());
        }
        if rec.tag != "points" {
            continue;
        }
        let f = &rec.fields;
        let w = Wavelet::from_name(f[1]).unwrap();
        let mode = Mode::from_name(f[2]).unwrap();
        let level: usize = f[3].parse().unwrap();
        let thr: f64 = f[4].parse().unwrap();
        let origin: (usize, usize) = (f[5].parse().unwrap(), f[6].parse().unwrap());
        let nsets: usize = f[7].parse().unwrap();
        let dec = wavedec2(images[f[0]].view(), w, level, mode).unwrap();
        let got = subband_points(&dec, w, mode, thr, origin);
        assert_eq!(got.len(), nsets);
        for set in &got {
            let want = &recs[i];
            i += 1;
            assert_eq!(want.tag, "set");
            assert_eq!(want.fields[0].parse::<usize>().unwrap(), set.level);
            assert_eq!(want.fields[1], format!("{:?}", set.subband));
            let n: usize = want.fields[2].parse().unwrap();
            assert_eq!(
                set.points.len(),
                n,
                "{} {} {:?}",
                w.name(),
                mode.name(),
                set.subband
            );
            let coords: Vec<f64> = want.fields[3..]
                .iter()
                .map(|t| t.parse().unwrap())
                .collect();
            for (p, q) in set.points.iter().zip(coords.chunks_exact(2)) {
                assert!(
                    (p[0] - q[0]).abs() < 1e-12 && (p[1] - q[1]).abs() < 1e-12,
                    "{p:?} vs {q:?}"
                );
            }
        }
        checked += 1;
    }
    assert_eq!(checked, 8);
}

// ---------------------------------------------------------------- point sets of a disk

/// A filled disk of radius `r` centred at `(cy, cx)` (pixel centres at integers).
fn disk(n: usize, cy: f64, cx: f64, r: f64) -> Array2<f64> {
    Array2::from_shape_fn((n, n), |(y, x)| {
        let (dy, dx) = (y as f64 - cy, x as f64 - cx);
        if dy * dy + dx * dx <= r * r {
            1.0
        } else {
            0.0
        }
    })
}

fn mean(points: &[[f64; 2]]) -> [f64; 2] {
    let n = points.len() as f64;
    let (sx, sy) = points
        .iter()
        .fold((0.0, 0.0), |(a, b), p| (a + p[0], b + p[1]));
    [sx / n, sy / n]
}

#[test]
fn haar_disk_point_sets_centre_exactly_on_a_grid_symmetric_disk() {
    // A disk centred at (31.5, 29.5) in the patch is mirror-symmetric under the level-2
    // Haar decimation grid (centres ≡ 1.5 mod 2), so |c| is mirror-symmetric and every set's
    // mean must be the disk centre exactly.
    let (cy, cx) = (31.5, 29.5);
    let img = disk(64, cy, cx, 12.0);
    for mode in [Mode::Symmetric, Mode::Zero, Mode::Periodization] {
        let dec = wavedec2(img.view(), Wavelet::Haar, 2, mode).unwrap();
        for thr in [0.0, 0.1, 0.3] {
            let sets = subband_points(&dec, Wavelet::Haar, mode, thr, (10, 20));
            let order: Vec<(usize, Subband)> = sets.iter().map(|p| (p.level, p.subband)).collect();
            assert_eq!(
                order,
                [1, 2]
                    .iter()
                    .flat_map(|&l| [
                        (l, Subband::Horizontal),
                        (l, Subband::Vertical),
                        (l, Subband::Diagonal)
                    ])
                    .collect::<Vec<_>>()
            );
            for set in &sets {
                assert!(set.points.len() >= 4, "{mode:?} {thr} {:?}", set.subband);
                let [mx, my] = mean(&set.points);
                assert!(
                    (mx - (cx + 20.0)).abs() < 1e-9 && (my - (cy + 10.0)).abs() < 1e-9,
                    "{mode:?} thr {thr} level {} {:?}: mean ({mx}, {my})",
                    set.level,
                    set.subband
                );
            }
        }
    }
}

#[test]
fn origin_shifts_points_exactly() {
    let img = disk(64, 31.3, 29.7, 12.0);
    for w in WAVELETS {
        for mode in MODES {
            let dec = wavedec2(img.view(), w, 2, mode).unwrap();
            let at0 = subband_points(&dec, w, mode, 0.2, (0, 0));
            let at = subband_points(&dec, w, mode, 0.2, (10, 20));
            assert_eq!(at0.len(), 6);
            for (a, b) in at0.iter().zip(&at) {
                assert_eq!(
                    (a.level, a.subband, a.points.len()),
                    (b.level, b.subband, b.points.len())
                );
                assert!(!a.points.is_empty());
                for (p, q) in a.points.iter().zip(&b.points) {
                    assert_eq!([p[0] + 20.0, p[1] + 10.0], *q);
                }
            }
        }
    }
}

/// The phase criterion: a centred disk's subband ellipses centre on it. For Haar within 0.5 px
/// (off-centre disks: measured up to 0.72 px);
/// for the asymmetric Daubechies filters the energy-centroid phase is only approximate and
/// the measured worst case here is 2.4 px (db3, r = 12), so 3 px is asserted. (The mean of a set's points
/// is a worse centre than its ellipse: decimation makes which edge coefficients pass the
/// threshold depend on the disk's sub-sample position.)
#[test]
fn disk_subband_ellipses_centre_on_the_disk() {
    // Centred disks (the criterion), then off-centre ones.
    let cases = [
        (31.5, 31.5, 10.0, true),
        (31.5, 31.5, 16.0, true),
        (31.5, 31.5, 12.5, true),
        (32.0, 32.0, 12.0, false),
        (32.0, 30.0, 12.0, false),
        (31.3, 29.7, 12.0, false),
        (31.5, 32.5, 16.0, false),
    ];
    for (cy, cx, r, centred) in cases {
        let img = disk(64, cy, cx, r);
        for w in WAVELETS {
            let bound = if w == Wavelet::Haar && centred {
                0.5
            } else {
                3.0
            };
            for mode in [Mode::Symmetric, Mode::Zero, Mode::Periodization] {
                let dec = wavedec2(img.view(), w, 2, mode).unwrap();
                for set in subband_points(&dec, w, mode, 0.1, (10, 20)) {
                    let e = crate::ellipse::fit_ellipse(&set.points).unwrap();
                    let off = (e.centre[0] - (cx + 20.0)).hypot(e.centre[1] - (cy + 10.0));
                    assert!(
                        off <= bound,
                        "{} {} L{} {:?} disk ({cx}, {cy}) r {r}: off by {off:.2} px",
                        w.name(),
                        mode.name(),
                        set.level,
                        set.subband
                    );
                }
            }
        }
    }
}

#[test]
fn all_zero_image_gives_empty_point_sets() {
    for w in WAVELETS {
        for mode in MODES {
            let img = Array2::<f64>::zeros((9, 12));
            let dec = wavedec2(img.view(), w, 2, mode).unwrap();
            let sets = subband_points(&dec, w, mode, 0.1, (3, 4));
            assert_eq!(sets.len(), 6);
            assert!(sets.iter().all(|s| s.points.is_empty()));
            // a constant image has zero detail too (up to rounding, which is not 0 for
            // Daubechies filters), and an empty decomposition has no sets
            let empty = Decomposition {
                approximation: Array2::zeros((0, 0)),
                details: vec![],
            };
            assert!(subband_points(&empty, w, mode, 0.1, (0, 0)).is_empty());
        }
    }
}

// ---------------------------------------------------------------- property tests

mod proptests {
    use super::*;
    use proptest::prelude::*;

    /// Test-only inverse of one periodization analysis step of an even-length signal: the
    /// transpose of `out[o] = Σ_j f[j]·x[(2o + F/2 − j) mod N]`, which for an orthogonal
    /// wavelet is its inverse.
    fn idwt1_periodization(a: &[f64], d: &[f64], w: Wavelet) -> Vec<f64> {
        let (lo, hi) = (w.dec_lo(), w.dec_hi());
        let n = 2 * a.len();
        let mut x = vec![0.0; n];
        for (o, (&ao, &d_o)) in a.iter().zip(d).enumerate() {
            for (j, (&fl, &fh)) in lo.iter().zip(hi).enumerate() {
                let k = (2 * o as isize + (lo.len() / 2) as isize - j as isize)
                    .rem_euclid(n as isize) as usize;
                x[k] += fl * ao + fh * d_o;
            }
        }
        x
    }

    /// Inverse of `dwt2(·, w, Mode::Periodization)` for even sizes: undoes the axis-1 step
    /// (aa, ad → low0; da, dd → high0), then the axis-0 step (low0, high0 → image).
    fn idwt2_periodization(ca: &Array2<f64>, det: &Subbands, w: Wavelet) -> Array2<f64> {
        let (half_rows, half_cols) = ca.dim();
        let axis1 = |a: &Array2<f64>, d: &Array2<f64>| {
            let mut out = Array2::<f64>::zeros((half_rows, 2 * half_cols));
            for r in 0..half_rows {
                let ar: Vec<f64> = a.row(r).to_vec();
                let dr: Vec<f64> = d.row(r).to_vec();
                for (c, v) in idwt1_periodization(&ar, &dr, w).into_iter().enumerate() {
                    out[[r, c]] = v;
                }
            }
            out
        };
        // horizontal = high-pass along axis 0 / low-pass along axis 1 ('da'), vertical = 'ad'
        let low0 = axis1(ca, &det.vertical);
        let high0 = axis1(&det.horizontal, &det.diagonal);
        let mut out = Array2::<f64>::zeros((2 * half_rows, 2 * half_cols));
        for c in 0..2 * half_cols {
            let lc: Vec<f64> = low0.column(c).to_vec();
            let hc: Vec<f64> = high0.column(c).to_vec();
            for (r, v) in idwt1_periodization(&lc, &hc, w).into_iter().enumerate() {
                out[[r, c]] = v;
            }
        }
        out
    }

    fn wavelet() -> impl Strategy<Value = Wavelet> {
        prop::sample::select(WAVELETS.to_vec())
    }

    fn mode() -> impl Strategy<Value = Mode> {
        prop::sample::select(MODES.to_vec())
    }

    /// An image of `rows × cols` values from `values`.
    fn image_of(
        rows: impl Strategy<Value = usize>,
        cols: impl Strategy<Value = usize>,
        values: impl Strategy<Value = f64> + Clone,
    ) -> impl Strategy<Value = Array2<f64>> {
        (rows, cols).prop_flat_map(move |(r, c)| {
            prop::collection::vec(values.clone(), r * c)
                .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
        })
    }

    /// Random even-sized images, sides 2..=24, values in −1e3..1e3.
    fn even_image() -> impl Strategy<Value = Array2<f64>> {
        image_of(
            (1usize..=12).prop_map(|k| 2 * k),
            (1usize..=12).prop_map(|k| 2 * k),
            -1e3..1e3f64,
        )
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]

        #[test]
        fn periodization_dwt2_round_trips(img in even_image(), w in wavelet()) {
            let (ca, det) = dwt2(img.view(), w, Mode::Periodization);
            let back = idwt2_periodization(&ca, &det, w);
            prop_assert_eq!(back.dim(), img.dim());
            let err = max_diff(&back, &img);
            prop_assert!(err <= 1e-9, "{:?} {:?}: max error {:e}", w, img.dim(), err);
        }

        #[test]
        fn periodization_dwt2_preserves_energy(img in even_image(), w in wavelet()) {
            let (ca, det) = dwt2(img.view(), w, Mode::Periodization);
            let sq = |a: &Array2<f64>| a.iter().map(|v| v * v).sum::<f64>();
            let before = sq(&img);
            let after =
                sq(&ca) + sq(&det.horizontal) + sq(&det.vertical) + sq(&det.diagonal);
            prop_assert!(
                (before - after).abs() <= 1e-12 * before.max(1.0),
                "{:?} {:?}: Σx² = {} but Σc² = {}", w, img.dim(), before, after
            );
        }

        #[test]
        fn origin_shifts_points_by_exactly_the_origin(
            (level, img) in (1usize..=3).prop_flat_map(|level| {
                let min = 1usize << level;
                (Just(level), image_of(min..=20, min..=20, -10.0..10.0f64))
            }),
            w in wavelet(),
            mode in mode(),
            thr in 0.0..1.0f64,
            origin in (0usize..1000, 0usize..1000),
        ) {
            let dec = wavedec2(img.view(), w, level, mode).unwrap();
            let at0 = subband_points(&dec, w, mode, thr, (0, 0));
            let at = subband_points(&dec, w, mode, thr, origin);
            prop_assert_eq!(at0.len(), at.len());
            let (r, c) = (origin.0 as f64, origin.1 as f64);
            for (a, b) in at0.iter().zip(&at) {
                prop_assert_eq!((a.level, a.subband), (b.level, b.subband));
                let shifted: Vec<[f64; 2]> =
                    a.points.iter().map(|p| [p[0] + c, p[1] + r]).collect();
                prop_assert_eq!(&shifted, &b.points);
            }
        }

        #[test]
        fn wavedec2_never_panics_on_small_shapes(
            img in image_of(0usize..12, 0usize..12, any::<f64>()),
            level in 0usize..=4,
            w in wavelet(),
            mode in mode(),
        ) {
            let (rows, cols) = img.dim();
            let min = 1usize << level;
            match wavedec2(img.view(), w, level, mode) {
                Ok(dec) => {
                    prop_assert!(level >= 1 && rows >= min && cols >= min);
                    prop_assert_eq!(dec.details.len(), level);
                }
                Err(Error::InvalidArgument { name: "level", .. }) => {
                    prop_assert_eq!(level, 0)
                }
                Err(e) => prop_assert_eq!(
                    e,
                    Error::TooSmall { level, min, rows, cols }
                ),
            }
        }
    }
}

// ---------------------------------------------------------------- the plain reference

/// Stage 4 in its plainest form, the reference that the transform on reusable buffers (and the
/// wrappers over it) must match bit for bit: each coefficient is the sum over the filter taps of
/// the mode-extended signal, from 0.0 in tap order, with the taps where the extension is zero
/// left out (the order of the fast code's sums, so the bits agree); each point sits where its
/// formula says. NaN is compared as NaN, whatever its bits.
mod plain {
    use super::super::{
        Decomposition, FeatureInput, Mode, Params, PointSet, PointSets, Subband, Subbands, Wavelet,
    };
    use crate::error::{Error, Result};
    use crate::segmentation::Object;
    use ndarray::{Array2, ArrayView1, ArrayView2, Axis};

    /// Sample `i` of the signal `x` (not empty) extended beyond its ends by `mode`, or `None`
    /// where the extension is zero: mirrored about −½ and N − ½ (symmetric) or about 0 and N − 1
    /// (reflect) until it lands inside.
    fn extended(x: &ArrayView1<f64>, mut i: isize, mode: Mode) -> Option<f64> {
        let n = x.len() as isize;
        while !(0..n).contains(&i) {
            i = match mode {
                Mode::Zero => return None,
                Mode::Constant | Mode::Periodization => i.clamp(0, n - 1),
                Mode::Symmetric if i < 0 => -1 - i,
                Mode::Symmetric => 2 * n - 1 - i,
                Mode::Reflect if n == 1 => 0,
                Mode::Reflect if i < 0 => -i,
                Mode::Reflect => 2 * (n - 1) - i,
            };
        }
        Some(x[i as usize])
    }

    /// How many coefficients one 1-D step gives for `n` samples and a filter of length `flen`.
    fn outputs(n: usize, flen: usize, mode: Mode) -> usize {
        match mode {
            _ if n == 0 => 0,
            Mode::Periodization => n.div_ceil(2),
            _ => (n + flen - 1) / 2,
        }
    }

    /// One 1-D analysis step: `out[o] = Σ_j f[j]·x̃[2o + 1 − j]`, or in periodization mode
    /// `Σ_j f[j]·x'[(2o + F/2 − j) mod N']` with `x'` the signal made even by its last sample.
    fn step(x: ArrayView1<f64>, f: &[f64], mode: Mode) -> Vec<f64> {
        let (n, flen) = (x.len() as isize, f.len() as isize);
        let tap = |o: isize, j: isize| match mode {
            Mode::Periodization => {
                let n_even = n + n % 2;
                Some(x[(2 * o + flen / 2 - j).rem_euclid(n_even).min(n - 1) as usize])
            }
            _ => extended(&x, 2 * o + 1 - j, mode),
        };
        (0..outputs(x.len(), f.len(), mode) as isize)
            .map(|o| {
                let mut sum = 0.0;
                for (j, &fj) in (0..).zip(f) {
                    if let Some(v) = tap(o, j) {
                        sum += fj * v;
                    }
                }
                sum
            })
            .collect()
    }

    /// [`step`] along every lane of `image` along `axis`.
    fn filter(image: ArrayView2<f64>, axis: Axis, f: &[f64], mode: Mode) -> Array2<f64> {
        let lanes: Vec<Vec<f64>> = image
            .lanes(axis)
            .into_iter()
            .map(|l| step(l, f, mode))
            .collect();
        let len = outputs(image.len_of(axis), f.len(), mode);
        let (rows, cols) = image.dim();
        match axis {
            Axis(0) => Array2::from_shape_fn((len, cols), |(r, c)| lanes[c][r]),
            _ => Array2::from_shape_fn((rows, len), |(r, c)| lanes[r][c]),
        }
    }

    pub fn dwt2(image: ArrayView2<f64>, wavelet: Wavelet, mode: Mode) -> (Array2<f64>, Subbands) {
        let (lo, hi) = (wavelet.dec_lo(), wavelet.dec_hi());
        let (low, high) = (
            filter(image, Axis(0), lo, mode),
            filter(image, Axis(0), hi, mode),
        );
        let approximation = filter(low.view(), Axis(1), lo, mode);
        let subbands = Subbands {
            horizontal: filter(high.view(), Axis(1), lo, mode),
            vertical: filter(low.view(), Axis(1), hi, mode),
            diagonal: filter(high.view(), Axis(1), hi, mode),
        };
        (approximation, subbands)
    }

    pub fn wavedec2(
        image: ArrayView2<f64>,
        wavelet: Wavelet,
        level: usize,
        mode: Mode,
    ) -> Result<Decomposition> {
        if level == 0 {
            let got = level.to_string();
            let expected = "at least 1".to_string();
            return Err(Error::InvalidArgument {
                name: "level",
                expected,
                got,
            });
        }
        let min = u32::try_from(level)
            .ok()
            .and_then(|l| 1usize.checked_shl(l))
            .unwrap_or(usize::MAX);
        let (rows, cols) = image.dim();
        if rows < min || cols < min {
            return Err(Error::TooSmall {
                level,
                min,
                rows,
                cols,
            });
        }
        let mut approximation = image.to_owned();
        let mut details = Vec::new();
        for _ in 0..level {
            let (a, d) = dwt2(approximation.view(), wavelet, mode);
            approximation = a;
            details.insert(0, d);
        }
        Ok(Decomposition {
            approximation,
            details,
        })
    }

    /// `τ_f = Σ_j j·f[j]² / Σ_j f[j]²`.
    fn energy_centroid(f: &[f64]) -> f64 {
        let moment: f64 = f.iter().enumerate().map(|(j, v)| j as f64 * v * v).sum();
        let energy: f64 = f.iter().map(|v| v * v).sum();
        if energy > 0.0 {
            moment / energy
        } else {
            0.0
        }
    }

    pub fn subband_points(
        decomposition: &Decomposition,
        wavelet: Wavelet,
        mode: Mode,
        rel_threshold: f64,
        origin: (usize, usize),
    ) -> Vec<PointSet> {
        let s = match mode {
            Mode::Periodization => (wavelet.dec_lo().len() / 2) as f64,
            _ => 1.0,
        };
        let (lo, hi) = (
            energy_centroid(wavelet.dec_lo()),
            energy_centroid(wavelet.dec_hi()),
        );
        // q = 2o + s − τ_f at the subband's level, then q ← 2q + s − τ_lo for each finer one.
        let position = |o: usize, level: usize, tau: f64, offset: usize| {
            let mut q = 2.0 * o as f64 + s - tau;
            for _ in 1..level {
                q = 2.0 * q + s - lo;
            }
            q + offset as f64
        };
        let levels = decomposition.details.len();
        let mut sets = Vec::new();
        for level in 1..=levels {
            let bands = &decomposition.details[levels - level];
            for (subband, c, tau_rows, tau_cols) in [
                (Subband::Horizontal, &bands.horizontal, hi, lo),
                (Subband::Vertical, &bands.vertical, lo, hi),
                (Subband::Diagonal, &bands.diagonal, hi, hi),
            ] {
                let max = if c.iter().any(|v| v.is_nan()) {
                    f64::NAN
                } else {
                    c.iter().fold(0.0, |m: f64, v| m.max(v.abs()))
                };
                let mut points = Vec::new();
                if max.is_finite() && max > 0.0 {
                    for ((r, col), v) in c.indexed_iter() {
                        if v.abs() > rel_threshold * max {
                            let y = position(r, level, tau_rows, origin.0);
                            points.push([position(col, level, tau_cols, origin.1), y]);
                        }
                    }
                }
                sets.push(PointSet {
                    level,
                    subband,
                    points,
                });
            }
        }
        sets
    }

    pub fn object_point_sets(
        levels: &Array2<u8>,
        labels: &Array2<u32>,
        object: &Object,
        params: &Params,
    ) -> Vec<Vec<[f64; 2]>> {
        let (h, w) = levels.dim();
        let [r0, c0, r1, c1] = object.bbox;
        let (r0, c0) = (
            r0.saturating_sub(params.margin),
            c0.saturating_sub(params.margin),
        );
        let (r1, c1) = (
            r1.saturating_add(params.margin).min(h),
            c1.saturating_add(params.margin).min(w),
        );
        let patch = Array2::from_shape_fn((r1 - r0, c1 - c0), |(y, x)| {
            let (y, x) = (y + r0, x + c0);
            match (labels[[y, x]] == object.label, params.input) {
                (false, _) => 0.0,
                (true, FeatureInput::Mask) => 1.0,
                (true, FeatureInput::Levels) => f64::from(levels[[y, x]]),
            }
        });
        let joint = params.point_sets == PointSets::Level;
        let mut out = vec![
            Vec::new();
            if joint {
                params.levels
            } else {
                3 * params.levels
            }
        ];
        let Ok(decomposition) = wavedec2(patch.view(), params.wavelet, params.levels, params.mode)
        else {
            return out;
        };
        let sets = subband_points(
            &decomposition,
            params.wavelet,
            params.mode,
            params.threshold,
            (r0, c0),
        );
        for (k, set) in sets.into_iter().enumerate() {
            out[if joint { set.level - 1 } else { k }].extend(set.points);
        }
        out
    }
}

mod against_the_plain_reference {
    use super::*;
    use crate::allocations::count;
    use crate::segmentation::Object;
    use proptest::prelude::*;

    /// An object labelled `label` with bounding box `bbox` (the only fields stage 4 reads).
    fn object(label: u32, bbox: [usize; 4]) -> Object {
        Object {
            label,
            band: 1,
            area: 0,
            centroid: [0.0; 2],
            mean_level: 0.0,
            bbox,
            complete: true,
        }
    }

    /// The objects of `labels` 1..=`n`, with their tight bounding boxes.
    fn objects_of(labels: &Array2<u32>, n: u32) -> Vec<Object> {
        (1..=n)
            .map(|label| {
                let mut bbox = [usize::MAX, usize::MAX, 0, 0];
                for ((y, x), &l) in labels.indexed_iter() {
                    if l == label {
                        let [r0, c0, r1, c1] = bbox;
                        bbox = [r0.min(y), c0.min(x), r1.max(y + 1), c1.max(x + 1)];
                    }
                }
                object(label, bbox)
            })
            .collect()
    }

    /// Levels that vary from pixel to pixel, for `FeatureInput::Levels`.
    fn levels_of(dim: (usize, usize)) -> Array2<u8> {
        Array2::from_shape_fn(dim, |(y, x)| ((y * 37 + x * 11) % 251) as u8)
    }

    /// A 41 × 38 frame of objects with odd and even sides: a disk of radius 8 (label 1, 17 ×
    /// 17), a rectangle with a hole (2, 12 × 16), a strip (3, 3 × 10), a single pixel (4)
    /// and a triangle (5, 19 × 13); and an object whose box is empty.
    fn scene() -> (Array2<u8>, Array2<u32>, Vec<Object>) {
        let labels = Array2::from_shape_fn((41, 38), |(y, x)| {
            let (dy, dx) = (y as f64 - 12.0, x as f64 - 13.0);
            if dy * dy + dx * dx <= 64.0 {
                1
            } else if (25..37).contains(&y) && (3..19).contains(&x) {
                if (29..32).contains(&y) && (8..12).contains(&x) {
                    0
                } else {
                    2
                }
            } else if (2..5).contains(&y) && (26..36).contains(&x) {
                3
            } else if (y, x) == (38, 2) {
                4
            } else if (20..39).contains(&y) && (24..37).contains(&x) && x - 24 <= y - 20 {
                5
            } else {
                0
            }
        });
        let mut objects = objects_of(&labels, 5);
        objects.push(object(1, [10, 10, 10, 10]));
        (levels_of(labels.dim()), labels, objects)
    }

    /// A previous caller's sets: more of them than any configuration here has, with points.
    fn stale_sets() -> Vec<Vec<[f64; 2]>> {
        vec![vec![[1.5, -2.0]; 40]; 11]
    }

    /// The bits of every coordinate of `sets`, to compare bit for bit.
    fn bits(sets: &[Vec<[f64; 2]>]) -> Vec<Vec<[u64; 2]>> {
        sets.iter()
            .map(|s| s.iter().map(|p| p.map(f64::to_bits)).collect())
            .collect()
    }

    /// An array's shape and the bits of its values, any NaN as `None` (which NaN an
    /// operation on NaNs returns is the hardware's choice, not the code's).
    type ArrayBits = ((usize, usize), Vec<Option<u64>>);

    fn array_bits<'a>(arrays: impl IntoIterator<Item = &'a Array2<f64>>) -> Vec<ArrayBits> {
        let value = |v: &f64| (!v.is_nan()).then(|| v.to_bits());
        arrays
            .into_iter()
            .map(|a| (a.dim(), a.iter().map(value).collect()))
            .collect()
    }

    fn bands(s: &Subbands) -> [&Array2<f64>; 3] {
        [&s.horizontal, &s.vertical, &s.diagonal]
    }

    fn decomposition_bits(d: &Decomposition) -> Vec<ArrayBits> {
        array_bits(std::iter::once(&d.approximation).chain(d.details.iter().flat_map(bands)))
    }

    fn point_set_bits(sets: &[PointSet]) -> Vec<(usize, Subband, Vec<[u64; 2]>)> {
        sets.iter()
            .map(|s| {
                let points = s.points.iter().map(|p| p.map(f64::to_bits)).collect();
                (s.level, s.subband, points)
            })
            .collect()
    }

    #[test]
    fn object_point_sets_into_matches_the_plain_reference_for_every_setting() {
        let (levels, labels, objects) = scene();
        // One scratch and one `out` for every call: each call sees what the one before left.
        let (mut scratch, mut out) = (Scratch::default(), stale_sets());
        let mut calls = 0;
        for wavelet in WAVELETS {
            for mode in MODES {
                for point_sets in [PointSets::Level, PointSets::Subband] {
                    for feature_input in [FeatureInput::Mask, FeatureInput::Levels] {
                        for level in 1..=3 {
                            for (margin, rel_threshold) in [(0, 0.1), (5, 0.0), (3, 0.45)] {
                                let config = Params {
                                    wavelet,
                                    mode,
                                    point_sets,
                                    input: feature_input,
                                    levels: level,
                                    margin,
                                    threshold: rel_threshold,
                                };
                                for o in &objects {
                                    let want =
                                        plain::object_point_sets(&levels, &labels, o, &config);
                                    object_point_sets_into(
                                        &levels,
                                        &labels,
                                        o,
                                        &config,
                                        &mut scratch,
                                        &mut out,
                                    );
                                    assert_eq!(bits(&out), bits(&want), "{config:?} {o:?}");
                                    let fresh = object_point_sets(&levels, &labels, o, &config);
                                    assert_eq!(bits(&fresh), bits(&want));
                                    calls += 1;
                                }
                            }
                        }
                    }
                }
            }
        }
        assert_eq!(calls, 4 * 5 * 2 * 2 * 3 * 3 * objects.len());
    }

    /// After one call has grown the buffers, the same object again, a smaller one, one too
    /// small for the transform and one with an empty box allocate nothing.
    #[test]
    fn object_point_sets_into_allocates_nothing_once_warm() {
        // Disks of radius 14 (label 1) and 6 (label 2), a 3 × 3 square (3).
        let labels = Array2::from_shape_fn((64, 64), |(y, x)| {
            let d2 = |cy: f64, cx: f64| (y as f64 - cy).powi(2) + (x as f64 - cx).powi(2);
            if d2(20.0, 20.0) <= 196.0 {
                1
            } else if d2(48.0, 46.0) <= 36.0 {
                2
            } else if (2..5).contains(&y) && (58..61).contains(&x) {
                3
            } else {
                0
            }
        });
        let levels = levels_of(labels.dim());
        let mut objects = objects_of(&labels, 3);
        objects.push(object(2, [50, 50, 50, 50]));
        let subband = Params {
            point_sets: PointSets::Subband,
            ..Params::default()
        };
        let tiny = Params {
            margin: 0,
            ..Params::default()
        };
        for config in [Params::default(), subband, tiny] {
            let (mut scratch, mut out) = (Scratch::default(), Vec::new());
            let big = &objects[0];
            object_point_sets_into(&levels, &labels, big, &config, &mut scratch, &mut out);
            assert!(out.iter().all(|s| !s.is_empty()), "{config:?}");
            for o in [big, &objects[1], &objects[2], &objects[3], big] {
                let ((), n) = count(|| {
                    object_point_sets_into(&levels, &labels, o, &config, &mut scratch, &mut out)
                });
                assert_eq!(n, 0, "{config:?} {o:?}");
                let want = plain::object_point_sets(&levels, &labels, o, &config);
                assert_eq!(bits(&out), bits(&want));
            }
        }
    }

    fn config() -> impl Strategy<Value = Params> {
        (
            prop::sample::select(WAVELETS.to_vec()),
            prop::sample::select(MODES.to_vec()),
            prop::sample::select(vec![PointSets::Level, PointSets::Subband]),
            prop::sample::select(vec![FeatureInput::Mask, FeatureInput::Levels]),
            1usize..=3,
            0usize..6,
            prop_oneof![Just(0.0), 0.0..1.0f64],
        )
            .prop_map(
                |(wavelet, mode, point_sets, input, levels, margin, threshold)| Params {
                    wavelet,
                    mode,
                    point_sets,
                    input,
                    levels,
                    margin,
                    threshold,
                },
            )
    }

    /// A frame's levels and labels, and the calls to make on it.
    type Case = (Array2<u8>, Array2<u32>, Vec<(Object, Params)>);

    /// A frame up to 32 × 32 of random levels and labels (below 1, 2 or 3), and up to 6
    /// calls: an object (any label, any box in the frame, empty ones too) and a
    /// configuration.
    fn frame_and_calls() -> impl Strategy<Value = Case> {
        (1usize..=32, 1usize..=32, 1u32..4).prop_flat_map(|(h, w, labels)| {
            let call = (0..labels, 0..=h, 0..=h, 0..=w, 0..=w, config()).prop_map(
                |(label, ya, yb, xa, xb, config)| {
                    let bbox = [ya.min(yb), xa.min(xb), ya.max(yb), xa.max(xb)];
                    (object(label, bbox), config)
                },
            );
            (
                prop::collection::vec(any::<u8>(), h * w),
                prop::collection::vec(0..labels, h * w),
                prop::collection::vec(call, 1..=6),
            )
                .prop_map(move |(levels, labels, calls)| {
                    (
                        Array2::from_shape_vec((h, w), levels).unwrap(),
                        Array2::from_shape_vec((h, w), labels).unwrap(),
                        calls,
                    )
                })
        })
    }

    /// An image up to 20 × 20, mostly of moderate values but with any `f64` (NaN, ±∞, huge,
    /// subnormal) among them.
    fn image() -> impl Strategy<Value = Array2<f64>> {
        (0usize..=20, 0usize..=20).prop_flat_map(|(r, c)| {
            let value = prop_oneof![8 => -1e3..1e3f64, 1 => any::<f64>()];
            prop::collection::vec(value, r * c)
                .prop_map(move |v| Array2::from_shape_vec((r, c), v).unwrap())
        })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(256))]

        #[test]
        fn object_point_sets_into_matches_the_plain_reference(
            (levels, labels, calls) in frame_and_calls(),
        ) {
            let (mut scratch, mut out) = (Scratch::default(), stale_sets());
            for (o, config) in &calls {
                let want = plain::object_point_sets(&levels, &labels, o, config);
                object_point_sets_into(&levels, &labels, o, config, &mut scratch, &mut out);
                prop_assert_eq!(bits(&out), bits(&want), "{:?} {:?}", config, o);
                // the same call again finds every buffer big enough
                let ((), n) = count(|| {
                    object_point_sets_into(&levels, &labels, o, config, &mut scratch, &mut out)
                });
                prop_assert_eq!(n, 0);
                prop_assert_eq!(bits(&out), bits(&want));
            }
        }

        #[test]
        fn transforms_and_points_match_the_plain_reference(
            img in image(),
            transposed in any::<bool>(),
            level in 0usize..=4,
            w in prop::sample::select(WAVELETS.to_vec()),
            mode in prop::sample::select(MODES.to_vec()),
            thr in prop_oneof![Just(0.0), 0.0..1.0f64],
            origin in (0usize..100, 0usize..100),
        ) {
            let view = if transposed { img.t() } else { img.view() };
            let (a, d) = dwt2(view, w, mode);
            let (want_a, want_d) = plain::dwt2(view, w, mode);
            prop_assert_eq!(
                array_bits(std::iter::once(&a).chain(bands(&d))),
                array_bits(std::iter::once(&want_a).chain(bands(&want_d)))
            );
            match (wavedec2(view, w, level, mode), plain::wavedec2(view, w, level, mode)) {
                (Ok(got), Ok(want)) => {
                    prop_assert_eq!(decomposition_bits(&got), decomposition_bits(&want));
                    prop_assert_eq!(
                        point_set_bits(&subband_points(&got, w, mode, thr, origin)),
                        point_set_bits(&plain::subband_points(&want, w, mode, thr, origin))
                    );
                }
                (Err(got), Err(want)) => prop_assert_eq!(got, want),
                (got, want) => prop_assert!(false, "{:?} vs {:?}", got, want),
            }
        }
    }
}
