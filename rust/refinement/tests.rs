use super::*;
use crate::testing::Rng;

/// The refinement in its plainest form, the reference the buffered and vectorised code must
/// match to the bit: the levels as an array (NaN where invalid), each coarser level the means
/// of 2×2 blocks, a bilinear sample a pixel at a time, the steepest-descent images a pixel at a
/// time, and each iteration's Gauss–Newton sums `H = Σ w·j·jᵀ`, `b = Σ w·e·j` in nalgebra, over
/// the pixels in raster order in four partial sums (pixel i into sum i mod 4, then
/// `(s₀ + s₁) + (s₂ + s₃)`), with H's upper triangle mirrored. It shares with the code under test only the warp matrix, its
/// parameters and the stopping rule.
mod plain {
    use super::super::{
        converged, min_gradient, parameters, warp_matrix, Refined, HUBER, MIN_GRADIENT,
    };
    use nalgebra::{Matrix3, Vector3};
    use ndarray::Array2;

    /// A pixel of the steepest-descent set: x, y, T(x, y) and ∇T · ∂W/∂p.
    type Descent = (f64, f64, f64, Vector3<f64>);

    fn level(levels: &Array2<u8>, valid: &Array2<bool>) -> Array2<f64> {
        Array2::from_shape_fn(levels.dim(), |p| {
            if valid[p] {
                f64::from(levels[p])
            } else {
                f64::NAN
            }
        })
    }

    fn coarser(a: &Array2<f64>) -> Array2<f64> {
        Array2::from_shape_fn((a.nrows() / 2, a.ncols() / 2), |(y, x)| {
            let (y, x) = (2 * y, 2 * x);
            (a[[y, x]] + a[[y, x + 1]] + a[[y + 1, x]] + a[[y + 1, x + 1]]) / 4.0
        })
    }

    /// The bilinear sample at (x, y), the taps past the last row or column clamped to it; NaN
    /// outside or where a tap is invalid.
    fn sample(a: &Array2<f64>, x: f64, y: f64) -> f64 {
        let (h, w) = a.dim();
        if !(x >= 0.0 && y >= 0.0 && x <= w as f64 - 1.0 && y <= h as f64 - 1.0) {
            return f64::NAN;
        }
        let (x0, y0) = (x.floor() as usize, y.floor() as usize);
        let (x1, y1) = ((x0 + 1).min(w - 1), (y0 + 1).min(h - 1));
        let (fx, fy) = (x - x0 as f64, y - y0 as f64);
        let top = a[[y0, x0]] * (1.0 - fx) + a[[y0, x1]] * fx;
        let bottom = a[[y1, x0]] * (1.0 - fx) + a[[y1, x1]] * fx;
        top * (1.0 - fy) + bottom * fy
    }

    /// The inner pixels with finite central differences of magnitude at least `min_gradient`.
    fn descents(t: &Array2<f64>, c: [f64; 2], min_gradient: f64) -> Vec<Descent> {
        let (h, w) = t.dim();
        let mut sd = Vec::new();
        for y in 1..h.saturating_sub(1) {
            for x in 1..w.saturating_sub(1) {
                let gx = (t[[y, x + 1]] - t[[y, x - 1]]) / 2.0;
                let gy = (t[[y + 1, x]] - t[[y - 1, x]]) / 2.0;
                let finite = gx.is_finite() && gy.is_finite();
                if t[[y, x]].is_nan() || !finite || gx.hypot(gy) < min_gradient {
                    continue;
                }
                let (dx, dy) = (x as f64 - c[0], y as f64 - c[1]);
                // ∂W/∂θ at 0 = (dy, −dx) for R = [[cos, sin], [−sin, cos]].
                let j = Vector3::new(gx * dy - gy * dx, gx, gy);
                if j.norm_squared() > 0.0 {
                    sd.push((x as f64, y as f64, t[[y, x]], j));
                }
            }
        }
        sd
    }

    /// The image at the template pixel (x, y) warped by `m`.
    fn warped(image: &Array2<f64>, m: &Matrix3<f64>, x: f64, y: f64) -> f64 {
        let u = m[(0, 0)] * x + m[(0, 1)] * y + m[(0, 2)];
        let v = m[(1, 0)] * x + m[(1, 1)] * y + m[(1, 2)];
        sample(image, u, v)
    }

    fn refine_level(
        image: &Array2<f64>,
        sd: &[Descent],
        mut m: Matrix3<f64>,
        c: [f64; 2],
        iterations: usize,
    ) -> Matrix3<f64> {
        for _ in 0..iterations {
            // Four partial sums, pixel i into sum i mod 4.
            let (mut hessians, mut bs, mut n) = ([Matrix3::zeros(); 4], [Vector3::zeros(); 4], 0);
            for (i, &(x, y, t, j)) in sd.iter().enumerate() {
                let e = warped(image, &m, x, y) - t;
                if e.is_nan() {
                    continue;
                }
                let weight = if e.abs() <= HUBER {
                    1.0
                } else {
                    HUBER / e.abs()
                };
                hessians[i % 4] += weight * j * j.transpose();
                bs[i % 4] += weight * e * j;
                n += 1;
            }
            let upper = (hessians[0] + hessians[1]) + (hessians[2] + hessians[3]);
            let hessian = Matrix3::from_fn(|r, c| upper[(r.min(c), r.max(c))]);
            let b = (bs[0] + bs[1]) + (bs[2] + bs[3]);
            if n < 16 {
                break;
            }
            let Some(dp) = hessian.try_inverse().map(|inv| inv * b) else {
                break;
            };
            if !dp.iter().all(|v| v.is_finite()) {
                break;
            }
            let delta = warp_matrix(dp[0].to_degrees(), [dp[1], dp[2]], c);
            let Some(inverse) = delta.try_inverse() else {
                break;
            };
            // Inverse composition: W(x; p) ← W(x; p) ∘ W(x; Δp)⁻¹.
            m *= inverse;
            if converged(&dp) {
                break;
            }
        }
        m
    }

    pub fn refine(
        prev: (&Array2<u8>, &Array2<bool>),
        curr: (&Array2<u8>, &Array2<bool>),
        init: (f64, f64, f64),
        pyramid: usize,
        iterations: usize,
    ) -> Option<Refined> {
        let (h, w) = prev.0.dim();
        let centre = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let mut levels = vec![(level(prev.0, prev.1), level(curr.0, curr.1), centre)];
        while levels.len() < pyramid.max(1) {
            let (t, i, c) = &levels[levels.len() - 1];
            if t.nrows() < 32 || t.ncols() < 32 {
                break;
            }
            let next = (
                coarser(t),
                coarser(i),
                [(c[0] - 0.5) / 2.0, (c[1] - 0.5) / 2.0],
            );
            levels.push(next);
        }
        let (mut theta, mut tx, mut ty) = init;
        let mut support = 0;
        let coarsest = levels.len() - 1;
        for (k, (template, image, c)) in levels.iter().enumerate().rev() {
            let scale = f64::from(1u32 << k);
            let m = warp_matrix(theta, [tx / scale, ty / scale], *c);
            let sd = descents(template, *c, min_gradient(k, coarsest, MIN_GRADIENT));
            let (t, x, y) = parameters(&refine_level(image, &sd, m, *c, iterations), *c);
            (theta, tx, ty) = (t, x * scale, y * scale);
            support = sd.len();
        }
        let (rotation_deg, finite) = (theta, [theta, tx, ty].iter().all(|v| v.is_finite()));
        finite.then_some(Refined {
            rotation_deg,
            tx,
            ty,
            support,
        })
    }

    /// The rows a cost reads: every s-th, s = ⌊h·w / 16384⌋ (at least 1).
    pub fn cost_rows(h: usize, w: usize) -> usize {
        (h * w / 16384).max(1)
    }

    /// The mean Huber loss of the residuals valid in both frames, summed pixel by pixel on the
    /// rows of [`cost_rows`].
    pub fn cost(
        prev: (&Array2<u8>, &Array2<bool>),
        curr: (&Array2<u8>, &Array2<bool>),
        motion: (f64, f64, f64),
    ) -> Option<f64> {
        let (template, image) = (level(prev.0, prev.1), level(curr.0, curr.1));
        let (h, w) = template.dim();
        let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        let m = warp_matrix(motion.0, [motion.1, motion.2], c);
        let (mut sum, mut n) = (0.0, 0);
        let step = cost_rows(h, w);
        for ((y, x), &t) in template.indexed_iter() {
            if y % step != 0 {
                continue;
            }
            let e = (warped(&image, &m, x as f64, y as f64) - t).abs();
            if !e.is_nan() {
                sum += if e <= HUBER {
                    e * e / 2.0
                } else {
                    HUBER * (e - HUBER / 2.0)
                };
                n += 1;
            }
        }
        (n > 0).then(|| sum / n as f64)
    }
}

/// A random smooth depth-like scene: tilted blobs and steps on a ramp, with a few holes
/// (level 0, invalid) and some noise.
fn random_scene(rng: &mut Rng, h: usize, w: usize) -> Array2<u8> {
    let (wf, hf) = (w as f64, h as f64);
    let ramp = (rng.uniform(-0.5, 0.5), rng.uniform(-0.5, 0.5));
    let blobs: Vec<[f64; 5]> = (0..3 + rng.next() % 6)
        .map(|_| {
            [
                rng.uniform(0.0, wf),
                rng.uniform(0.0, hf),
                rng.uniform(0.05, 0.3) * wf.min(hf),
                rng.uniform(0.3, 1.5),
                rng.uniform(-120.0, 150.0),
            ]
        })
        .collect();
    let holes: Vec<[f64; 3]> = (0..rng.next() % 4)
        .map(|_| {
            [
                rng.uniform(0.0, wf),
                rng.uniform(0.0, hf),
                rng.uniform(1.0, 6.0),
            ]
        })
        .collect();
    let step = rng.uniform(0.0, wf);
    let mut noise = Rng(rng.next());
    Array2::from_shape_fn((h, w), |(y, x)| {
        let (xf, yf) = (x as f64, y as f64);
        if holes
            .iter()
            .any(|&[cx, cy, r]| (xf - cx).hypot(yf - cy) < r)
        {
            return 0;
        }
        let mut v = 90.0 + ramp.0 * xf + ramp.1 * yf + if xf > step { 25.0 } else { 0.0 };
        for &[cx, cy, r, aspect, a] in &blobs {
            let d2 = ((xf - cx) / r).powi(2) + ((yf - cy) / (aspect * r)).powi(2);
            v += a * (-d2).exp();
        }
        (v + noise.uniform(-1.5, 1.5)).clamp(1.0, 255.0) as u8
    })
}

/// Frame pairs: random scenes and the scene moved by a random small motion, with validity
/// from the level (0 is invalid) and, for some, random invalid pixels besides.
/// A frame pair (previous, current) and the motion between them.
type Pair = (
    Array2<u8>,
    Array2<bool>,
    Array2<u8>,
    Array2<bool>,
    (f64, f64, f64),
);

fn pairs() -> Vec<Pair> {
    let mut rng = Rng(20240607);
    let sizes = [
        (20, 24),
        (33, 47),
        (40, 31),
        (64, 80),
        (71, 130),
        (96, 128),
        (144, 176),
    ];
    let mut out = Vec::new();
    for (k, &(h, w)) in sizes.iter().cycle().take(2 * sizes.len()).enumerate() {
        let a = random_scene(&mut rng, h, w);
        let motion = (
            rng.uniform(-6.0, 6.0),
            rng.uniform(-6.0, 6.0),
            rng.uniform(-6.0, 6.0),
        );
        let b = moved(&a, motion.0, [motion.1, motion.2]);
        let speckle = k % 2 == 1;
        let mut mask =
            |level: &Array2<u8>| level.mapv(|v| v != 0 && !(speckle && rng.next() % 50 == 0));
        let (va, vb) = (mask(&a), mask(&b));
        out.push((a, va, b, vb, motion));
    }
    out
}

fn bits(r: Option<Refined>) -> Option<(u64, u64, u64, usize)> {
    r.map(|r| {
        (
            r.rotation_deg.to_bits(),
            r.tx.to_bits(),
            r.ty.to_bits(),
            r.support,
        )
    })
}

#[test]
fn refine_matches_the_plain_reference_to_the_bit() {
    let mut rng = Rng(7);
    let mut refined = 0;
    for (a, va, b, vb, motion) in pairs() {
        let (prev, curr) = ((&a, &va), (&b, &vb));
        let near = (
            motion.0 + rng.uniform(-1.0, 1.0),
            motion.1 + rng.uniform(-2.0, 2.0),
            motion.2 + rng.uniform(-2.0, 2.0),
        );
        for init in [motion, near, (0.0, 0.0, 0.0), (-motion.0, 3.0, -4.0)] {
            for pyramid in 1..=3 {
                for iterations in [3, 30] {
                    let got = refine(prev, curr, init, pyramid, iterations);
                    let want = plain::refine(prev, curr, init, pyramid, iterations);
                    assert_eq!(
                        bits(got),
                        bits(want),
                        "{:?} {init:?} {pyramid} {iterations}: {got:?} vs {want:?}",
                        a.dim()
                    );
                    refined += usize::from(got.is_some_and(|r| r.support > 0));
                }
            }
        }
    }
    assert!(refined > 100, "{refined}");
}

#[test]
fn other_memory_layouts_match_too() {
    let (a, _, b, _, motion) = pairs().swap_remove(5);
    let fortran = |x: &Array2<u8>| {
        let mut f = Array2::zeros(ndarray::ShapeBuilder::f(x.dim()));
        f.assign(x);
        f
    };
    let (fa, fb) = (fortran(&a), fortran(&b));
    let (fva, fvb) = (fa.mapv(|v| v != 0), fb.mapv(|v| v != 0));
    let (va, vb) = (a.mapv(|v| v != 0), b.mapv(|v| v != 0));
    assert!(fa.as_slice().is_none());
    let r = refine((&fa, &fva), (&fb, &fvb), motion, 3, 30);
    let want = plain::refine((&a, &va), (&b, &vb), motion, 3, 30);
    assert_eq!(bits(r), bits(want));
    let got = Pyramid::new((&fa, &fva), (&fb, &fvb), 1).cost_at(0, motion);
    let want = Pyramid::new((&a, &va), (&b, &vb), 1).cost_at(0, motion);
    assert_eq!(got.map(f64::to_bits), want.map(f64::to_bits));
}

#[test]
fn the_cost_is_the_plain_mean_huber_loss() {
    // A level of 240 × 320 is read on every fourth row.
    let mut rng = Rng(20261217);
    let large = random_scene(&mut rng, 240, 320);
    let (moved_large, motion) = (moved(&large, 1.5, [2.5, -1.25]), (1.5, 2.5, -1.25));
    let valid = |level: &Array2<u8>| level.mapv(|v| v != 0);
    let (va, vb) = (valid(&large), valid(&moved_large));
    assert_eq!(plain::cost_rows(240, 320), 4);
    let pairs = pairs()
        .into_iter()
        .chain([(large, va, moved_large, vb, motion)]);
    for (a, va, b, vb, motion) in pairs {
        let pyramid = Pyramid::new((&a, &va), (&b, &vb), 1);
        // (The identity is taken on the pixels valid in both, with no sampling: not here.)
        for m in [
            motion,
            (motion.0 + 0.7, motion.1 - 1.3, motion.2 + 2.1),
            (0.1, 0.0, 0.0),
        ] {
            let (got, want) = (pyramid.cost_at(0, m), plain::cost((&a, &va), (&b, &vb), m));
            let (got, want) = (got.expect("overlap"), want.expect("overlap"));
            // The same terms, summed in another order.
            assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} {want}");
        }
        // The identity: the pixels valid in both, unsampled.
        let (mut loss, mut n) = (0.0, 0);
        let step = plain::cost_rows(a.nrows(), a.ncols());
        let pixels = a.indexed_iter().zip(&va).zip(&b).zip(&vb);
        for (((((y, _), &t), &ok_t), &i), &ok_i) in pixels {
            if y % step == 0 && ok_t && ok_i {
                let e = f64::from(i) - f64::from(t);
                let huber = if e.abs() <= HUBER {
                    0.5 * e * e
                } else {
                    HUBER * (e.abs() - 0.5 * HUBER)
                };
                (loss, n) = (loss + huber, n + 1);
            }
        }
        let (got, want) = (
            pyramid.cost_at(0, (0.0, 0.0, 0.0)).unwrap(),
            loss / n as f64,
        );
        assert!((got - want).abs() <= 1e-12 * want.abs(), "{got} {want}");
    }
}

/// Each kernel's dispatcher gives its scalar form's values to the bit (on a CPU without AVX2 the
/// dispatchers run the scalar forms, and this has nothing to compare).
#[test]
fn each_kernel_matches_its_scalar_form() {
    let f64_bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
    let descent_bits = |sd: &Descents| {
        let j = sd.j.each_ref().map(|j| f64_bits(j));
        (f64_bits(&sd.x), f64_bits(&sd.y), f64_bits(&sd.t), j, sd.len)
    };
    let mut rng = Rng(11);
    for (a, va, b, vb, motion) in pairs() {
        let (template, image) = (Level::new(&a, &va), Level::new(&b, &vb));
        let (h, w) = a.dim();
        let (levels, valid) = (a.as_slice().unwrap(), va.as_slice().unwrap());
        let mut scalar = Vec::new();
        kernels::convert_scalar(levels, valid, &mut scalar);
        assert_eq!(f64_bits(&template.value), f64_bits(&scalar));
        let mut coarser = Level::default();
        template.coarser_into(&mut coarser);
        let mut scalar = Vec::new();
        for pair in template.value.chunks_exact(2 * w).take(h / 2) {
            let (top, bottom) = (&pair[..w / 2 * 2], &pair[w..w + w / 2 * 2]);
            kernels::means_scalar(top, bottom, 0, &mut scalar);
        }
        assert_eq!(f64_bits(&coarser.value), f64_bits(&scalar));
        let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
        for min_gradient in [0.0, MIN_GRADIENT] {
            let sd = steepest_descent(&template, c, min_gradient);
            let mut scalar = Descents::default();
            let [lowest, _] = descent_bounds(min_gradient);
            for y in 1..h - 1 {
                let row = |k: usize| &template.value[k * w..(k + 1) * w];
                let rows = (row(y - 1), row(y), row(y + 1));
                kernels::descents_scalar(&mut scalar, rows, 1, y as f64, c, lowest, min_gradient);
            }
            scalar.len = scalar.x.len();
            let mut padded = sd.clone();
            for v in [&mut padded.x, &mut padded.y, &mut padded.t] {
                v.truncate(sd.len);
            }
            padded.j.iter_mut().for_each(|j| j.truncate(sd.len));
            assert_eq!(descent_bits(&padded), descent_bits(&scalar));
            for _ in 0..4 {
                let m = warp_matrix(
                    motion.0 + rng.uniform(-1.0, 1.0),
                    [
                        motion.1 + rng.uniform(-3.0, 3.0),
                        motion.2 + rng.uniform(-3.0, 3.0),
                    ],
                    c,
                );
                let scalar = kernels::normal_equations_scalar(&image, &sd, &m);
                let got = kernels::normal_equations(&image, &sd, &m);
                let key = |s: kernels::Normal| {
                    let bits = |v: f64| v.to_bits();
                    (
                        s.h.map(|r| r.map(bits)),
                        s.b.map(bits),
                        bits(s.squares),
                        s.n,
                    )
                };
                assert_eq!(key(got), key(scalar));
                for step in [1, 3] {
                    let (got, scalar) = (
                        kernels::residuals(&template, &image, &m, step),
                        kernels::residuals_scalar(&template, &image, &m, step),
                    );
                    assert_eq!(got.loss.to_bits(), scalar.loss.to_bits());
                    assert_eq!(got, scalar);
                }
            }
            // Every remainder of four, and an image longer than the template.
            for cut in 0..4 {
                let (t, i) = (&template.value[cut..], &image.value[..]);
                let (got, scalar) = (
                    kernels::aligned_residuals(t, i),
                    kernels::aligned_residuals_scalar(t, i),
                );
                assert_eq!(got.loss.to_bits(), scalar.loss.to_bits());
                assert_eq!(got, scalar);
            }
        }
    }
}

/// A smooth synthetic scene: a few tilted blobs on a ramp.
fn scene(h: usize, w: usize) -> Array2<u8> {
    Array2::from_shape_fn((h, w), |(y, x)| {
        let (xf, yf) = (x as f64, y as f64);
        let mut v = 40.0 + 0.2 * xf;
        for (cx, cy, r, a) in [
            (40.0, 30.0, 14.0, 120.0),
            (90.0, 60.0, 20.0, 90.0),
            (60.0, 80.0, 10.0, 150.0),
        ] {
            let d2 = ((xf - cx) / r).powi(2) + ((yf - cy) / (0.6 * r)).powi(2);
            v += a * (-d2).exp();
        }
        v.clamp(1.0, 255.0) as u8
    })
}

/// The scene carried by a motion (nearest sampling of its inverse).
fn moved(src: &Array2<u8>, theta: f64, t: [f64; 2]) -> Array2<u8> {
    let (h, w) = src.dim();
    let c = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let inv = warp_matrix(theta, t, c).try_inverse().unwrap();
    Array2::from_shape_fn((h, w), |(y, x)| {
        let (u, v) = (
            inv[(0, 0)] * x as f64 + inv[(0, 1)] * y as f64 + inv[(0, 2)],
            inv[(1, 0)] * x as f64 + inv[(1, 1)] * y as f64 + inv[(1, 2)],
        );
        let (ui, vi) = (u.round(), v.round());
        if ui < 0.0 || vi < 0.0 || ui >= w as f64 || vi >= h as f64 {
            0
        } else {
            src[[vi as usize, ui as usize]]
        }
    })
}

#[test]
fn matrix_and_parameters_round_trip() {
    let c = [63.5, 47.5];
    let (t, x, y) = parameters(&warp_matrix(7.5, [3.0, -2.0], c), c);
    assert!((t - 7.5).abs() < 1e-12 && (x - 3.0).abs() < 1e-12 && (y + 2.0).abs() < 1e-12);
}

#[test]
fn recovers_a_rigid_motion_from_a_rough_start() {
    let a = scene(96, 128);
    let b = moved(&a, 4.0, [5.0, -3.0]);
    let (va, vb) = (a.mapv(|v| v != 0), b.mapv(|v| v != 0));
    let r = refine((&a, &va), (&b, &vb), (3.0, 4.0, -2.0), 3, 30).unwrap();
    let (t, x, y) = (r.rotation_deg, r.tx, r.ty);
    assert!(
        (t - 4.0).abs() < 0.1 && (x - 5.0).abs() < 0.3 && (y + 3.0).abs() < 0.3,
        "{r:?}"
    );
    // The covariance's predicted error is small, and a start 1° and 3 px off is judged worse.
    let mut pyramid = Pyramid::new((&a, &va), (&b, &vb), 3);
    assert_eq!(pyramid.uncertainty(), f64::INFINITY, "before any alignment");
    assert_eq!(pyramid.refine((3.0, 4.0, -2.0), 30, 0), Some(r));
    let u = pyramid.uncertainty();
    assert!(u < 0.3, "{u}");
    assert!(pyramid.cost_at(0, (t, x, y)) < pyramid.cost_at(0, (t + 1.0, x + 3.0, y)));
}

#[test]
fn identity_stays_identity() {
    let a = scene(64, 80);
    let v = a.mapv(|x| x != 0);
    let r = refine((&a, &v), (&a, &v), (0.0, 0.0, 0.0), 3, 30).unwrap();
    assert!(r.rotation_deg.abs() < 1e-6 && r.tx.abs() < 1e-6 && r.ty.abs() < 1e-6);
    assert_eq!(
        Pyramid::new((&a, &v), (&a, &v), 1).cost_at(0, (0.0, 0.0, 0.0)),
        Some(0.0)
    );
}

#[test]
fn a_flat_frame_has_nothing_to_agree_on() {
    let a = Array2::from_elem((64, 64), 100u8);
    let v = Array2::from_elem((64, 64), true);
    let r = refine((&a, &v), (&a, &v), (1.0, 2.0, 3.0), 3, 30).unwrap();
    assert_eq!(r.support, 0);
    // Nothing determines the motion: its predicted error is unbounded.
    let mut pyramid = Pyramid::new((&a, &v), (&a, &v), 1);
    pyramid.refine((1.0, 2.0, 3.0), 30, 0);
    assert_eq!(pyramid.uncertainty(), f64::INFINITY);
}
