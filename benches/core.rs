//! `cargo bench`: every stage of the estimator and the whole estimate, on a real shared scene
//! (Middlebury reindeer, 671×555) downscaled with nearest-neighbour to 176×144 (the paper's SR4000),
//! 320×240 and 640×480. The pair is the scene and the scene moved by a known motion (4°, 6 px,
//! −3 px); the image compensated is the scene's gray image, as in the paper. Each group holds one
//! size, so the cost per pixel can be read across the three.
//!
//! The scene is read from `../shared/data/middlebury`, or from `$EGOCOMP_DATA/middlebury` (as the
//! Python tests and tools read the shared data).
//!
//! The `real` group times what users feed: the first frames of the shared hand-held Kinect clip
//! `tum_fr1_rpy` (uint16 range, 5000 units a metre, 640×480), at 640×480 and nearest-neighbour at
//! 176×144, each pair estimated by one `Estimator` held over the stream (`Config::default()`),
//! from the depth alone (`estimate_compensate`) and with the gray images too
//! (`estimate_compensate_image`), and by the 6-DoF odometry, given the clip's depth camera (TUM
//! freiburg 1's intrinsics, scaled to the size as `egocomp bench` scales them), from the depth
//! alone (`estimate_compensate_6dof`) and with the gray images too
//! (`estimate_compensate_6dof_image`), as `egocomp bench`'s `egocomp-6dof` and
//! `egocomp-6dof-image`; then the current gray image (the colour frame's luma) compensated by the
//! in-plane motion (for the odometry, the pose's projection).

use std::hint::black_box;
use std::path::{Path, PathBuf};

use criterion::{
    criterion_group, criterion_main, BenchmarkId, Criterion, SamplingMode, Throughput,
};
use ndarray::{Array2, Array3};

use egocomp::compensation::{warp_affine, Border, Interpolation};
use egocomp::config::Config;
use egocomp::decoding::{self, Samples};
use egocomp::ellipse::fit_ellipse;
use egocomp::estimates::{centre_rotations, rotations, translations};
use egocomp::estimator::{estimate_motion, Estimator};
use egocomp::features::{object_point_sets, wavedec2};
use egocomp::levels::{prepare, Depth};
use egocomp::motion::analyse;
use egocomp::odometry::Intrinsics;
use egocomp::refinement::Image;
use egocomp::rejection::reject;
use egocomp::segmentation::segment;
use egocomp::sweep::{histogram, local_maxima};

const SIZES: [(usize, usize); 3] = [(176, 144), (320, 240), (640, 480)];
const MOTION: (f64, f64, f64) = (4.0, 6.0, -3.0);
/// The step between the frames of the stream benches.
const STEP: (f64, f64, f64) = (1.0, 1.5, -1.0);

/// The shared data directory: `$EGOCOMP_DATA`, else `../shared/data` beside the checkout.
fn shared_data() -> PathBuf {
    std::env::var_os("EGOCOMP_DATA").map_or_else(
        || PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data"),
        PathBuf::from,
    )
}

fn data_dir() -> PathBuf {
    shared_data().join("middlebury")
}

/// A PNG as egocomp decodes it (`egocomp::decoding`): its shape (rows, cols, channels) and samples.
fn decode_png(path: &Path) -> ((usize, usize, usize), Samples) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let frame = decoding::decode_png(&bytes).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    ((frame.rows, frame.cols, frame.channels), frame.samples)
}

/// An 8-bit PNG as (rows, cols, channels) bytes, colour as BGR, as the shared Middlebury scenes are.
fn read_png(path: &Path) -> Array3<u8> {
    match decode_png(path) {
        (shape, Samples::U8(values)) => {
            Array3::from_shape_vec(shape, values).expect("the decoded size")
        }
        _ => panic!("{}: not an 8-bit PNG", path.display()),
    }
}

/// A 16-bit grayscale PNG (a TUM range frame) as (rows, cols) values.
fn read_png16(path: &Path) -> Array2<u16> {
    match decode_png(path) {
        ((h, w, 1), Samples::U16(values)) => {
            Array2::from_shape_vec((h, w), values).expect("the decoded size")
        }
        _ => panic!("{}: not a 16-bit gray PNG", path.display()),
    }
}

/// Nearest-neighbour resize as `cv2.INTER_NEAREST`: output (y, x) takes input (⌊y·H/h⌋, ⌊x·W/w⌋).
fn resize_nearest<T: Copy>(image: &Array3<T>, (w, h): (usize, usize)) -> Array3<T> {
    let (ih, iw, c) = image.dim();
    Array3::from_shape_fn((h, w, c), |(y, x, k)| image[[y * ih / h, x * iw / w, k]])
}

/// The gray image the paper compensates: ITU-R BT.601 luma, as `cv2.COLOR_BGR2GRAY`.
fn gray(bgr: &Array3<u8>) -> Array3<u8> {
    let (h, w, _) = bgr.dim();
    Array3::from_shape_fn((h, w, 1), |(y, x, _)| {
        let [b, g, r] = [0, 1, 2].map(|k| f64::from(bgr[[y, x, k]]));
        (0.299 * r + 0.587 * g + 0.114 * b).round() as u8
    })
}

/// The Motion convention's matrix (prev → curr) and its inverse (curr → prev).
fn matrices((theta, tx, ty): (f64, f64, f64), (h, w): (usize, usize)) -> [[[f64; 3]; 2]; 2] {
    let (s, c) = theta.to_radians().sin_cos();
    let (cx, cy) = ((w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0);
    let forward = [
        [c, s, (1.0 - c) * cx - s * cy + tx],
        [-s, c, s * cx + (1.0 - c) * cy + ty],
    ];
    // The inverse of [R | t] is [Rᵀ | −Rᵀ t].
    let (t0, t1) = (forward[0][2], forward[1][2]);
    let inverse = [[c, -s, -(c * t0 - s * t1)], [s, c, -(s * t0 + c * t1)]];
    [forward, inverse]
}

struct Scene {
    prev: Array2<u8>,
    curr: Array2<u8>,
    /// A stream: the scene moved by k · STEP, k = 0..4.
    stream: Vec<Array2<u8>>,
    image: Array3<u8>,
    /// Input coordinates of the compensating warp (output = previous frame).
    compensate: [[f64; 3]; 2],
}

fn scene(size: (usize, usize)) -> Scene {
    let dir = data_dir().join("reindeer");
    let disparity = resize_nearest(&read_png(&dir.join("disparity.png")), size);
    let image = gray(&resize_nearest(&read_png(&dir.join("image.png")), size));
    let prev = disparity.index_axis_move(ndarray::Axis(2), 0);
    let [forward, inverse] = matrices(MOTION, prev.dim());
    let moved = warp_affine(
        prev.view().insert_axis(ndarray::Axis(2)),
        &inverse,
        Border::Constant(0.0),
        Interpolation::Nearest,
    );
    let stream = (0..4)
        .map(|k| {
            let step = (STEP.0 * k as f64, STEP.1 * k as f64, STEP.2 * k as f64);
            let [_, inverse] = matrices(step, prev.dim());
            let moved = warp_affine(
                prev.view().insert_axis(ndarray::Axis(2)),
                &inverse,
                Border::Constant(0.0),
                Interpolation::Nearest,
            );
            moved.index_axis_move(ndarray::Axis(2), 0)
        })
        .collect();
    Scene {
        curr: moved.index_axis_move(ndarray::Axis(2), 0),
        prev,
        stream,
        image,
        compensate: forward,
    }
}

fn stages(c: &mut Criterion) {
    let config = Config::default();
    let sweep = config.sweep.sweep;
    for size in SIZES {
        let s = scene(size);
        let (prev, curr) = (Depth::U8(s.prev.view()), Depth::U8(s.curr.view()));
        let motion = estimate_motion(&prev, &curr, None, None, None, &config).expect("an estimate");
        assert!(
            motion.ok() && (motion.rotation_deg - MOTION.0).abs() < 1.0,
            "{size:?}: {motion:?}"
        );
        let mut group = c.benchmark_group(format!("{}x{}", size.0, size.1));
        group.throughput(Throughput::Elements((size.0 * size.1) as u64));
        let id = |name: &str| BenchmarkId::from_parameter(name);

        group.bench_function(id("levels"), |b| {
            b.iter(|| prepare(black_box(&prev), None, &config.levels, None).expect("levels"))
        });
        let frame = analyse(&prev, None, &config, None, None).expect("a frame");
        let (levels, valid) = (&frame.levels.levels, &frame.levels.valid);
        group.bench_function(id("sweep"), |b| {
            b.iter(|| {
                let curve = sweep.curve(&histogram(black_box(levels), valid));
                local_maxima(
                    &curve,
                    config.sweep.min_prominence,
                    config.sweep.min_separation,
                )
            })
        });
        group.bench_function(id("segmentation"), |b| {
            b.iter(|| {
                segment(
                    black_box(levels),
                    valid,
                    &frame.thresholds,
                    config.segmentation.min_area,
                )
            })
        });
        let levels_f64 = levels.mapv(f64::from);
        group.bench_function(id("dwt_frame"), |b| {
            b.iter(|| {
                wavedec2(
                    black_box(levels_f64.view()),
                    config.features.wavelet,
                    2,
                    config.features.mode,
                )
            })
        });
        let objects: Vec<_> = frame
            .segmentation
            .objects
            .iter()
            .filter(|o| o.complete)
            .collect();
        group.bench_function(id("features"), |b| {
            b.iter(|| {
                objects
                    .iter()
                    .map(|o| {
                        object_point_sets(levels, &frame.segmentation.labels, o, &config.features)
                    })
                    .collect::<Vec<_>>()
            })
        });
        let sets: Vec<Vec<[f64; 2]>> = objects
            .iter()
            .flat_map(|o| {
                object_point_sets(levels, &frame.segmentation.labels, o, &config.features)
            })
            .collect();
        group.bench_function(id("ellipse_fit"), |b| {
            b.iter(|| {
                sets.iter()
                    .map(|p| fit_ellipse(black_box(p)))
                    .collect::<Vec<_>>()
            })
        });
        let fits: Vec<_> = sets.iter().filter_map(|p| fit_ellipse(p)).collect();
        let pairs: Vec<_> = fits.iter().map(|&e| (e, e)).collect();
        let c0 = [(size.0 as f64 - 1.0) / 2.0, (size.1 as f64 - 1.0) / 2.0];
        let diagonal = (size.0 as f64).hypot(size.1 as f64);
        group.bench_function(id("estimates_rejection"), |b| {
            b.iter(|| {
                let mut rot: Vec<f64> =
                    rotations(black_box(&pairs), config.estimates.max_axis_ratio).collect();
                rot.extend(centre_rotations(
                    &pairs,
                    config.estimates.min_baseline * diagonal,
                ));
                let keep = reject(&rot, config.rejection.method, &sweep, config.rejection.bins);
                let tx: Vec<f64> = translations(&pairs, 0.0, c0).map(|v| v[0]).collect();
                (
                    keep,
                    reject(&tx, config.rejection.method, &sweep, config.rejection.bins),
                )
            })
        });
        group.bench_function(id("compensation"), |b| {
            b.iter(|| {
                warp_affine(
                    black_box(s.image.view()),
                    &s.compensate,
                    Border::Constant(0.0),
                    Interpolation::Bilinear,
                )
            })
        });
        // Whole estimates, each on a pair of its own: two pairs of the stream taken in turn, which
        // share no frame, so that no frame's levels are taken from the call before.
        let stream: Vec<Depth> = s.stream.iter().map(|f| Depth::U8(f.view())).collect();
        let mut turn = 0;
        let mut next_pair = || {
            turn = (turn + 2) % 4;
            (&stream[turn], &stream[turn + 1])
        };
        group.bench_function(id("estimate"), |b| {
            b.iter(|| {
                let (p, c) = next_pair();
                estimate_motion(black_box(p), c, None, None, None, &config)
            })
        });
        // A stream: each pair's previous frame is the last pair's current one, as for a
        // Stabilizer, whose estimator takes that frame's levels again; then the warp.
        let mut estimator = Estimator::new(config.clone(), true).expect("a valid configuration");
        let mut at = 0;
        let mut next_in_stream = || {
            at = (at + 1) % 4;
            (&stream[at], &stream[(at + 1) % 4])
        };
        group.bench_function(id("estimate_stream"), |b| {
            b.iter(|| {
                let (p, c) = next_in_stream();
                estimator.estimate(black_box(p), c, None, None, None)
            })
        });
        group.bench_function(id("estimate_stream_compensate"), |b| {
            b.iter(|| {
                let (p, c) = next_in_stream();
                let m = estimator.estimate(black_box(p), c, None, None, None);
                let out = warp_affine(
                    s.image.view(),
                    &s.compensate,
                    Border::Constant(0.0),
                    Interpolation::Bilinear,
                );
                (m, out)
            })
        });
        group.finish();
    }
}

/// The real clip's frames the `real` group cycles through (7 consecutive pairs).
const REAL_FRAMES: usize = 8;
const REAL_SIZES: [(usize, usize); 2] = [(640, 480), (176, 144)];
/// The shared clip's depth camera at its own 640×480: TUM freiburg 1 (`egocomp.camera`'s
/// `tum-fr1`).
const TUM_FR1: Intrinsics = Intrinsics {
    fx: 517.3,
    fy: 516.5,
    cx: 318.6,
    cy: 255.3,
};

/// `camera` for its frames resized from `native` to `size` (W, H), as `egocomp bench` has it
/// (`egocomp.lab.benchmark._camera_at`): the focal lengths scaled, the principal point moved with
/// the pixel centres.
fn camera_at(camera: Intrinsics, native: (usize, usize), size: (usize, usize)) -> Intrinsics {
    let sx = size.0 as f64 / native.0 as f64;
    let sy = size.1 as f64 / native.1 as f64;
    Intrinsics {
        fx: camera.fx * sx,
        fy: camera.fy * sy,
        cx: (camera.cx + 0.5) * sx - 0.5,
        cy: (camera.cy + 0.5) * sy - 0.5,
    }
}

/// A TUM listing (`depth.txt`, `rgb.txt`): (timestamp, file) per line, comments skipped.
fn tum_listing(path: &Path) -> Vec<(f64, String)> {
    let text = std::fs::read_to_string(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    text.lines()
        .filter(|l| !l.trim().is_empty() && !l.starts_with('#'))
        .map(|l| {
            let mut cells = l.split_whitespace();
            let t = cells
                .next()
                .and_then(|v| v.parse().ok())
                .expect("a timestamp");
            (t, cells.next().expect("a file").to_owned())
        })
        .collect()
}

/// The clip's first `n` frames as `egocomp.lab.real.load_recording` pairs them: each colour frame
/// with the depth frame nearest in time (within 20 ms); (depth, gray) at the clip's own size.
fn tum_frames(n: usize) -> Vec<(Array2<u16>, Array3<u8>)> {
    let dir = shared_data().join("tum_fr1_rpy");
    let depths = tum_listing(&dir.join("depth.txt"));
    tum_listing(&dir.join("rgb.txt"))
        .into_iter()
        .filter_map(|(t, rgb)| {
            let (td, depth) = depths
                .iter()
                .min_by(|a, b| (a.0 - t).abs().total_cmp(&(b.0 - t).abs()))?;
            ((td - t).abs() < 0.02).then(|| (depth.clone(), rgb))
        })
        .take(n)
        .map(|(depth, rgb)| {
            (
                read_png16(&dir.join(depth)),
                gray(&read_png(&dir.join(rgb))),
            )
        })
        .collect()
}

fn real(c: &mut Criterion) {
    let frames = tum_frames(REAL_FRAMES);
    assert_eq!(frames.len(), REAL_FRAMES, "the shared clip's first frames");
    // Big-endian decoding gives the sensor's range: TUM depth is 5000 units a metre, and a
    // hand-held Kinect indoors sees roughly 0.5–5 m (byte-swapped values would not).
    let valid: Vec<f64> = frames[0]
        .0
        .iter()
        .filter(|&&v| v > 0)
        .map(|&v| f64::from(v) / 5000.0)
        .collect();
    let mean_m = valid.iter().sum::<f64>() / valid.len() as f64;
    assert!((0.5..5.0).contains(&mean_m), "mean range {mean_m} m");
    let config = Config::default();
    let (h, w) = frames[0].0.dim();
    let mut group = c.benchmark_group("real");
    group.sampling_mode(SamplingMode::Flat);
    group.measurement_time(std::time::Duration::from_secs(4));
    for size in REAL_SIZES {
        let (depths, grays): (Vec<Array2<u16>>, Vec<Array3<u8>>) = frames
            .iter()
            .map(|(d, g)| {
                let d = resize_nearest(&d.view().insert_axis(ndarray::Axis(2)).to_owned(), size);
                (
                    d.index_axis_move(ndarray::Axis(2), 0),
                    resize_nearest(g, size),
                )
            })
            .unzip();
        let stream: Vec<Depth> = depths.iter().map(|d| Depth::U16(d.view())).collect();
        let label = format!("{}x{}", size.0, size.1);
        group.throughput(Throughput::Elements((size.0 * size.1) as u64));
        // The gray images as (rows, cols), as `egocomp bench` and a Python caller give them.
        let images: Vec<Image> = grays
            .iter()
            .map(|g| Image::Gray(g.index_axis(ndarray::Axis(2), 0)))
            .collect();
        let camera = camera_at(TUM_FR1, (w, h), size);
        for (name, with_image, intrinsics) in [
            ("estimate_compensate", false, None),
            ("estimate_compensate_image", true, None),
            ("estimate_compensate_6dof", false, Some(camera)),
            ("estimate_compensate_6dof_image", true, Some(camera)),
        ] {
            // The pairs (k, k + 1) in stream order, round and round: one held estimator, as a
            // user's (with the camera's intrinsics, the 6-DoF odometry's).
            let mut estimator =
                Estimator::new(config.clone(), true).expect("a valid configuration");
            estimator
                .set_intrinsics(intrinsics)
                .expect("valid intrinsics");
            let pair = |k: usize| with_image.then(|| [&images[k], &images[k + 1]]);
            let mut at = 0;
            let mut next_pair = move || {
                at = (at + 1) % (REAL_FRAMES - 1);
                at
            };
            for k in 0..REAL_FRAMES - 1 {
                let m = estimator
                    .estimate(&stream[k], &stream[k + 1], None, None, pair(k))
                    .expect("an estimate");
                assert!(m.ok(), "{label} pair {k}: {m:?}");
            }
            group.bench_function(BenchmarkId::new(name, &label), |b| {
                b.iter(|| {
                    let k = next_pair();
                    let m = estimator
                        .estimate(black_box(&stream[k]), &stream[k + 1], None, None, pair(k))
                        .expect("an estimate");
                    let [forward, _] = matrices((m.rotation_deg, m.tx, m.ty), depths[k].dim());
                    let out = warp_affine(
                        grays[k + 1].view(),
                        &forward,
                        Border::Constant(0.0),
                        Interpolation::Bilinear,
                    );
                    (m, out)
                })
            });
        }
    }
    group.finish();
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(30).warm_up_time(std::time::Duration::from_millis(500))
        .measurement_time(std::time::Duration::from_secs(2));
    targets = stages, real
}
criterion_main!(benches);
