//! The odometry against exact truths: synthetic 6-DoF motions of a real range frame of the shared
//! clip (TUM RGB-D fr1_rpy), the current frame rendered by forward projection, so that the pose
//! that relates the two is known exactly.

use std::path::PathBuf;

use nalgebra::{Rotation3, Vector3};
use ndarray::Array2;

use super::kernels;
use super::*;
use crate::allocations::count;
use crate::decoding::{decode_png, Decoded, Samples};

/// The shared clip's camera (TUM RGB-D freiburg 1).
const CAMERA: Intrinsics = Intrinsics {
    fx: 517.3,
    fy: 516.5,
    cx: 318.6,
    cy: 255.3,
};

/// The shared clip's folder: `$EGOCOMP_DATA/tum_fr1_rpy`, else `../shared/data/tum_fr1_rpy`.
fn clip() -> PathBuf {
    std::env::var_os("EGOCOMP_DATA")
        .map_or_else(
            || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"),
            PathBuf::from,
        )
        .join("tum_fr1_rpy")
}

/// The `k`-th file (by name) of one of the clip's folders, decoded.
fn decode(folder: &str, k: usize) -> Decoded {
    let mut names: Vec<PathBuf> = std::fs::read_dir(clip().join(folder))
        .expect("the shared clip")
        .map(|e| e.expect("an entry").path())
        .collect();
    names.sort();
    decode_png(&std::fs::read(&names[k]).expect("a frame")).expect("a PNG")
}

/// The clip's `k`-th range frame (metres × 5000).
fn range_frame(k: usize) -> Array2<u16> {
    match decode("depth", k) {
        Decoded {
            rows,
            cols,
            samples: Samples::U16(values),
            ..
        } => Array2::from_shape_vec((rows, cols), values).expect("the decoded size"),
        _ => panic!("a 16-bit range frame"),
    }
}

/// The clip's `k`-th colour image as gray (the mean of its channels).
fn gray_frame(k: usize) -> Array2<u8> {
    match decode("rgb", k) {
        Decoded {
            rows,
            cols,
            channels,
            samples: Samples::U8(values),
        } => {
            let gray = values
                .chunks_exact(channels)
                .map(|p| (p.iter().map(|&v| u32::from(v)).sum::<u32>() / channels as u32) as u8)
                .collect();
            Array2::from_shape_vec((rows, cols), gray).expect("the decoded size")
        }
        _ => panic!("an 8-bit colour image"),
    }
}

/// The bilinear interpolation of `a` at (x, y), `None` outside or with a tap without a reading
/// (0).
fn bilinear<T: Copy + Into<f64>>(a: &Array2<T>, x: f64, y: f64) -> Option<f64> {
    let (h, w) = a.dim();
    if !(x >= 0.0 && y >= 0.0 && x < (w - 1) as f64 && y < (h - 1) as f64) {
        return None;
    }
    let (x0, y0) = (x as usize, y as usize);
    let (fx, fy) = (x - x0 as f64, y - y0 as f64);
    let v = |yy: usize, xx: usize| a[(yy, xx)].into();
    let taps = [v(y0, x0), v(y0, x0 + 1), v(y0 + 1, x0), v(y0 + 1, x0 + 1)];
    if taps.contains(&0.0) {
        return None;
    }
    let top = taps[0] * (1.0 - fx) + taps[1] * fx;
    let bottom = taps[2] * (1.0 - fx) + taps[3] * fx;
    Some(top * (1.0 - fy) + bottom * fy)
}

/// The range frame (and image) a camera moved by `pose` sees of the surface of `range` (its
/// bilinear interpolation) and of `image`: for each pixel of the new frame, the point of the
/// surface that projects onto it exactly, found by a fixed-point iteration from the pixel itself,
/// and its moved range (in float, unrounded); NaN (and intensity 0) where there is none.
fn render(range: &Array2<u16>, image: &Array2<u8>, pose: &Pose) -> (Array2<f64>, Array2<u8>) {
    let (h, w) = range.dim();
    let (mut depth, mut gray) = (
        Array2::from_elem((h, w), f64::NAN),
        Array2::<u8>::zeros((h, w)),
    );
    let moved = |u: f64, v: f64| -> Option<([f64; 2], f64)> {
        let z = bilinear(range, u, v)?;
        let p = [
            (u - CAMERA.cx) / CAMERA.fx * z,
            (v - CAMERA.cy) / CAMERA.fy * z,
            z,
        ];
        let q = pose.apply(&p);
        (q[2] > 1.0).then(|| {
            let at = [
                CAMERA.fx * q[0] / q[2] + CAMERA.cx,
                CAMERA.fy * q[1] / q[2] + CAMERA.cy,
            ];
            (at, q[2])
        })
    };
    for ((y, x), d) in depth.indexed_iter_mut() {
        let target = [x as f64, y as f64];
        let mut p = target;
        for _ in 0..30 {
            let Some((at, z)) = moved(p[0], p[1]) else {
                break;
            };
            let miss = [target[0] - at[0], target[1] - at[1]];
            if miss[0].hypot(miss[1]) < 1e-9 {
                *d = z;
                let i = bilinear(image, p[0], p[1]).unwrap_or(0.0);
                gray[(y, x)] = i.round() as u8;
                break;
            }
            p = [p[0] + miss[0], p[1] + miss[1]];
        }
    }
    (depth, gray)
}

/// A pose of a rotation vector (radians) and a translation (the frames' units, 1/5000 m).
fn pose(rotation: [f64; 3], translation: [f64; 3]) -> Pose {
    Pose {
        rotation: *Rotation3::new(Vector3::from(rotation)).matrix(),
        translation: Vector3::from(translation),
    }
}

/// The angle (degrees) of `a⁻¹ b`'s rotation and the length of their translations' difference.
fn pose_error(a: &Pose, b: &Pose) -> (f64, f64) {
    let turn = Rotation3::from_matrix_unchecked(a.rotation.transpose() * b.rotation);
    (
        turn.angle().to_degrees(),
        (a.translation - b.translation).norm(),
    )
}

fn aligned(outcome: Outcome) -> (Pose, (f64, f64, f64), f64) {
    match outcome {
        Outcome::Aligned {
            pose,
            in_plane,
            uncertainty,
            ..
        } => (pose, in_plane, uncertainty),
        other => panic!("not aligned: {other:?}"),
    }
}

/// Synthetic motions a hand-held camera makes between frames: turns of up to 1.5° about each
/// axis and steps of up to 2 cm.
fn motions() -> Vec<Pose> {
    vec![
        pose([0.0, 0.0, 0.02], [0.0, 0.0, 0.0]),
        pose([0.012, -0.008, 0.004], [40.0, -25.0, 30.0]),
        pose([-0.02, 0.015, -0.026], [-100.0, 60.0, -80.0]),
    ]
}

#[test]
fn synthetic_motions_of_a_real_frame_are_recovered_with_and_without_the_image() {
    let (range, image) = (range_frame(0), gray_frame(0));
    let mut odometry = Odometry::default();
    // A repeated frame is the identity, to round-off.
    let p = Depth::U16(range.view());
    let images = [Image::Gray(image.view()), Image::Gray(image.view())];
    for images in [None, Some(images)] {
        let frames = Frames {
            prev: p,
            curr: p,
            prev_mask: None,
            curr_mask: None,
            images,
        };
        let outcome =
            odometry.estimate(frames, &CAMERA, Starts::default(), &Params::default(), true);
        let (estimate, in_plane, _) = aligned(outcome.unwrap());
        let (turn, step) = pose_error(&estimate, &Pose::identity());
        assert!(turn < 1e-9 && step < 1e-6, "{turn}° {step}");
        assert!(in_plane.0.abs() < 1e-9 && in_plane.1.abs() < 1e-9 && in_plane.2.abs() < 1e-9);
    }
    for truth in motions() {
        let (curr, curr_image) = render(&range, &image, &truth);
        let (p, c) = (Depth::U16(range.view()), Depth::F64(curr.view()));
        // The rendered image has no value where the frame has none.
        let rendered = curr.mapv(|d| !d.is_nan());
        for with_image in [false, true] {
            let images = [Image::Gray(image.view()), Image::Gray(curr_image.view())];
            let frames = Frames {
                prev: p,
                curr: c,
                prev_mask: None,
                curr_mask: Some(rendered.view()),
                images: with_image.then_some(images),
            };
            let outcome = odometry
                .estimate(frames, &CAMERA, Starts::default(), &Params::default(), true)
                .unwrap();
            let (estimate, in_plane, uncertainty) = aligned(outcome);
            let (turn, step) = pose_error(&estimate, &truth);
            // Sampled across the range's edges, where no interpolation is the surface, the
            // geometric residuals would bias the pose by a few hundredths of a degree.
            assert!(turn < 0.02, "{truth:?}, image {with_image}: {turn}° off");
            assert!(
                step < 2.0,
                "{truth:?}, image {with_image}: {step} units (1/5000 m) off"
            );
            let mut grid = Vec::new();
            range_grid_into(&p, None, &CAMERA, &mut grid);
            let expected = projection::in_plane(&truth, &grid, &CAMERA, range.dim()).unwrap();
            assert!(
                (in_plane.0 - expected.0).abs() < 0.08,
                "{in_plane:?} vs {expected:?}"
            );
            assert!((in_plane.1 - expected.1).hypot(in_plane.2 - expected.2) < 0.5);
            assert!(
                uncertainty.is_finite() && uncertainty < 1.0,
                "{uncertainty}"
            );
        }
    }
}

#[test]
fn the_lifted_in_plane_motion_projects_back_onto_itself() {
    // A camera with its principal point at the image centre and square pixels: a roll about the
    // optical axis and a sideways step at the median range move every pixel of a fronto-parallel
    // wall as the in-plane motion does.
    let (h, w) = (48, 64);
    let camera = Intrinsics {
        fx: 50.0,
        fy: 50.0,
        cx: 31.5,
        cy: 23.5,
    };
    let wall = Array2::from_elem((h, w), 2000u16);
    let mut grid = Vec::new();
    range_grid_into(&Depth::U16(wall.view()), None, &camera, &mut grid);
    for motion in [(2.0, 0.0, 0.0), (-1.5, 3.0, -2.0), (0.0, -4.0, 1.0)] {
        let lifted = lift(motion, &camera, (h, w), 2000.0);
        let back = projection::in_plane(&lifted, &grid, &camera, (h, w)).unwrap();
        assert!((back.0 - motion.0).abs() < 1e-9, "{motion:?} → {back:?}");
        assert!((back.1 - motion.1).abs() < 1e-9 && (back.2 - motion.2).abs() < 1e-9);
    }
}

/// The ground truth's projection written out plainly (as `egocomp.lab.groundtruth.fit_in_plane`
/// and `egocomp.lab.baselines.fit_rigid` do it, with a 2 × 2 rotation matrix): the oracle of
/// [`projection::in_plane`].
fn fit_in_plane_oracle(pose: &Pose, range: &Array2<u16>) -> (f64, f64, f64) {
    let (h, w) = range.dim();
    let (mut src, mut dst) = (Vec::new(), Vec::new());
    for y in (4..h).step_by(8) {
        for x in (4..w).step_by(8) {
            let z = f64::from(range[(y, x)]);
            if z <= 0.0 {
                continue;
            }
            let p = Vector3::new(
                (x as f64 - CAMERA.cx) / CAMERA.fx * z,
                (y as f64 - CAMERA.cy) / CAMERA.fy * z,
                z,
            );
            let q = pose.rotation * p + pose.translation;
            if q[2] > 1e-6 {
                src.push(nalgebra::Vector2::new(x as f64, y as f64));
                dst.push(nalgebra::Vector2::new(
                    CAMERA.fx * q[0] / q[2] + CAMERA.cx,
                    CAMERA.fy * q[1] / q[2] + CAMERA.cy,
                ));
            }
        }
    }
    let n = src.len() as f64;
    let ps = src.iter().sum::<nalgebra::Vector2<f64>>() / n;
    let qs = dst.iter().sum::<nalgebra::Vector2<f64>>() / n;
    let (mut dot, mut cross) = (0.0, 0.0);
    for (s, d) in src.iter().zip(&dst) {
        let (p, q) = (s - ps, d - qs);
        dot += p.dot(&q);
        cross += p[0] * q[1] - p[1] * q[0];
    }
    let phi = cross.atan2(dot);
    let r = nalgebra::Matrix2::new(phi.cos(), -phi.sin(), phi.sin(), phi.cos());
    let t0 = qs - r * ps;
    let c = nalgebra::Vector2::new((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let t = t0 + r * c - c;
    (r[(0, 1)].atan2(r[(0, 0)]).to_degrees(), t[0], t[1])
}

#[test]
fn the_projection_is_the_ground_truths() {
    let range = range_frame(0);
    let mut grid = Vec::new();
    range_grid_into(&Depth::U16(range.view()), None, &CAMERA, &mut grid);
    for truth in motions() {
        let ours = projection::in_plane(&truth, &grid, &CAMERA, range.dim()).unwrap();
        let oracle = fit_in_plane_oracle(&truth, &range);
        for (a, b) in [(ours.0, oracle.0), (ours.1, oracle.1), (ours.2, oracle.2)] {
            assert!((a - b).abs() < 1e-9, "{ours:?} vs {oracle:?}");
        }
    }
    // Too few points: none, and every point on one spot.
    assert_eq!(
        projection::in_plane(&Pose::identity(), &[], &CAMERA, (8, 8)),
        None
    );
    let one = [([4.0, 4.0], [0.0, 0.0, 1.0]); 3];
    assert_eq!(
        projection::in_plane(&Pose::identity(), &one, &CAMERA, (8, 8)),
        None
    );
}

#[test]
fn the_kernels_dispatched_equal_their_plain_build_bit_for_bit() {
    let (range, image) = (range_frame(0), gray_frame(0));
    let truth = pose([0.01, -0.01, 0.005], [30.0, 20.0, -10.0]);
    let (curr, curr_image) = render(&range, &image, &truth);
    let mut odometry = Odometry::default();
    let frames = Frames {
        prev: Depth::U16(range.view()),
        curr: Depth::F64(curr.view()),
        prev_mask: None,
        curr_mask: None,
        images: Some([Image::Gray(image.view()), Image::Gray(curr_image.view())]),
    };
    odometry.build(&frames, &Params::default());
    odometry.points_of(0, &CAMERA);
    let camera = CAMERA.halved(odometry.finest);
    let fields = odometry.fields_at(0, true);
    let inverse = [1e3, 0.2];
    let points = &odometry.points;
    assert!(points.len() > 1000);
    let normal = kernels::normal_equations(points, &truth, &camera, fields, inverse);
    let plain = kernels::normal_equations_plain(points, &truth, &camera, fields, inverse);
    assert!(normal.n > 1000);
    let bits = |n: &kernels::Normal| {
        let values = n.h.iter().flatten().chain(&n.b).chain([&n.squares]);
        values.map(|v| v.to_bits()).collect::<Vec<_>>()
    };
    assert_eq!(bits(&normal), bits(&plain));
    let costs = kernels::costs(points, &truth, &camera, fields, inverse);
    let costs_plain = kernels::costs_plain(points, &truth, &camera, fields, inverse);
    assert_eq!(
        costs.map(|(c, n)| (c.to_bits(), n)),
        costs_plain.map(|(c, n)| (c.to_bits(), n))
    );
}

#[test]
fn a_pair_without_readings_is_too_few_points_and_a_worse_motion_is_refused() {
    let mut odometry = Odometry::default();
    let empty = Array2::<u16>::zeros((120, 160));
    let frames = |p: &Array2<u16>, c: &Array2<u16>| -> Outcome {
        let frames = Frames {
            prev: Depth::U16(p.view()),
            curr: Depth::U16(c.view()),
            prev_mask: None,
            curr_mask: None,
            images: None,
        };
        Odometry::default()
            .estimate(frames, &CAMERA, Starts::default(), &Params::default(), true)
            .unwrap()
    };
    assert_eq!(frames(&empty, &empty), Outcome::TooFewPoints);
    let tiny = Array2::<u16>::from_elem((10, 10), 5000);
    assert_eq!(frames(&tiny, &tiny), Outcome::TooFewPoints);
    // A pose that moves the frames apart aligns them worse than the identity.
    let range = range_frame(0);
    let p = Depth::U16(range.view());
    let frames = Frames {
        prev: p,
        curr: p,
        prev_mask: None,
        curr_mask: None,
        images: None,
    };
    odometry.build(&frames, &Params::default());
    odometry.points_of(0, &CAMERA);
    let camera = CAMERA.halved(odometry.finest);
    let identity = Pose::identity();
    let scales = odometry.scales(0, &identity, &camera, true);
    let away = pose([0.0, 0.03, 0.0], [200.0, 0.0, 0.0]);
    let (at, still) = (
        odometry.cost(0, &away, &camera, scales, true),
        odometry.cost(0, &identity, &camera, scales, true),
    );
    assert!(still.no_worse_than(&still) && !at.no_worse_than(&still));
    // Bad intrinsics and masks of another shape are refused, naming them.
    let bad = Intrinsics { fx: 0.0, ..CAMERA };
    let err = odometry
        .estimate(frames, &bad, Starts::default(), &Params::default(), true)
        .unwrap_err();
    assert!(err.to_string().contains("intrinsics.fx"), "{err}");
    let mask = Array2::from_elem((3, 3), true);
    let masked = Frames {
        curr_mask: Some(mask.view()),
        ..frames
    };
    let err = odometry
        .estimate(masked, &CAMERA, Starts::default(), &Params::default(), true)
        .unwrap_err();
    assert!(err.to_string().contains("curr_mask"), "{err}");
}

#[test]
fn a_stream_builds_each_frame_once_and_estimates_as_a_fresh_odometry_does() {
    let ranges: Vec<Array2<u16>> = (0..4).map(range_frame).collect();
    let images: Vec<Array2<u8>> = (0..4).map(gray_frame).collect();
    for with_image in [false, true] {
        let mut stream = Odometry::new(true);
        // (previous frame, its image, current frame and image), and whether the previous frame
        // and its image are the last pair's current ones. The second pair's depth follows the
        // first's, but not its image.
        let pairs = [(0, 0, 1), (1, 0, 2), (2, 2, 3), (1, 1, 3), (3, 3, 0)];
        let follows = [false, !with_image, true, false, true];
        for ((a, image_a, b), follows) in pairs.into_iter().zip(follows) {
            let frames = Frames {
                prev: Depth::U16(ranges[a].view()),
                curr: Depth::U16(ranges[b].view()),
                prev_mask: None,
                curr_mask: None,
                images: with_image.then(|| {
                    [
                        Image::Gray(images[image_a].view()),
                        Image::Gray(images[b].view()),
                    ]
                }),
            };
            let estimate = |odometry: &mut Odometry| {
                odometry.estimate(frames, &CAMERA, Starts::default(), &Params::default(), true)
            };
            let (streamed, fresh) = (estimate(&mut stream), estimate(&mut Odometry::default()));
            assert_eq!(streamed.unwrap(), fresh.unwrap(), "pair {a} to {b}");
            assert_eq!(stream.reused, follows, "pair {a} to {b}");
        }
    }
}

#[test]
fn an_estimate_allocates_nothing_once_the_buffers_have_grown() {
    for reuse in [false, true] {
        let (range, image) = (range_frame(0), gray_frame(0));
        let mut odometry = Odometry::new(reuse);
        let mut counts = Vec::new();
        for truth in motions() {
            let (curr, curr_image) = render(&range, &image, &truth);
            let rendered = curr.mapv(|d| !d.is_nan());
            let frames = Frames {
                prev: Depth::U16(range.view()),
                curr: Depth::F64(curr.view()),
                prev_mask: None,
                curr_mask: Some(rendered.view()),
                images: Some([Image::Gray(image.view()), Image::Gray(curr_image.view())]),
            };
            let starts = Starts {
                prior: Some(truth),
                in_plane: Some((0.5, 1.0, -1.0)),
            };
            let (outcome, n) =
                count(|| odometry.estimate(frames, &CAMERA, starts, &Params::default(), true));
            assert!(matches!(outcome, Ok(Outcome::Aligned { .. })));
            counts.push(n);
        }
        // The first pair grows the buffers (so the count can fail); the later ones make none.
        assert!(counts[0] > 10, "{counts:?}");
        assert!(counts[2..].iter().all(|&n| n == 0), "{counts:?}");
    }
}

#[test]
#[ignore = "a timing, not a test: cargo test --release -- --ignored --nocapture"]
fn time_one_pair() {
    let (a, b) = (range_frame(0), range_frame(1));
    let (ia, ib) = (gray_frame(0), gray_frame(1));
    let mut odometry = Odometry::default();
    for with_image in [false, true] {
        let frames = Frames {
            prev: Depth::U16(a.view()),
            curr: Depth::U16(b.view()),
            prev_mask: None,
            curr_mask: None,
            images: with_image.then(|| [Image::Gray(ia.view()), Image::Gray(ib.view())]),
        };
        let start = std::time::Instant::now();
        let runs = 50;
        for _ in 0..runs {
            odometry
                .estimate(frames, &CAMERA, Starts::default(), &Params::default(), true)
                .unwrap();
        }
        let ms = start.elapsed().as_secs_f64() * 1e3 / f64::from(runs);
        let build = std::time::Instant::now();
        for _ in 0..runs {
            odometry.build(&frames, &Params::default());
        }
        let build = build.elapsed().as_secs_f64() * 1e3 / f64::from(runs);
        eprintln!("image {with_image}: {ms:.2} ms a pair, of which {build:.2} ms the pyramids");
    }
}
