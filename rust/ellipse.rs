//! Ellipse fitting by the numerically stable direct least-squares method of
//! Halíř & Flusser (1998), "Numerically stable direct least squares fitting of ellipses"
//! (section 2.4 of the ego-motion paper fits one ellipse to each wavelet feature point set).
//!
//! The conic `a x² + b xy + c y² + d x + e y + f = 0` minimising the algebraic distance
//! `Σ F(p)²` subject to the ellipse constraint `4ac − b² = 1` is found from a 3×3 eigenproblem
//! (Halíř & Flusser, eq. 29) instead of Fitzgibbon's singular 6×6 generalised eigenproblem.
//! The points are normalised (centred and scaled) before fitting, so that the scatter matrices
//! are well conditioned even for small ellipses far from the origin.
//!
//! Coordinates are image coordinates: `x` = column, `y` = row, `y` pointing down, integer values
//! at pixel centres. [`Ellipse::angle_deg`] is the orientation of the major axis measured
//! counter-clockwise *as seen on screen* from the `+x` axis.

use nalgebra::{Matrix3, RowVector3, Schur, Vector3};

/// Fewest points [`fit_ellipse`] accepts. Five points determine a conic exactly; one more is
/// required so that the least-squares problem is over-determined.
pub const MIN_POINTS: usize = 6;

/// Iteration cap of the Schur (QR) decomposition of the reduced scatter matrix. A 3×3 matrix
/// converges in a handful of iterations; the cap only bounds pathological inputs.
const SCHUR_MAX_ITERATIONS: usize = 1_000;

/// Largest accepted residual `|(M − λI) v| / |M|` of a unit eigenvector candidate `v`.
const EIGENVECTOR_RESIDUAL: f64 = 1e-8;

/// An ellipse in image coordinates (`x` = column, `y` = row, `y` down).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipse {
    /// Centre `(x, y)`.
    pub centre: [f64; 2],
    /// Semi-major axis length, `semi_major ≥ semi_minor`.
    pub semi_major: f64,
    /// Semi-minor axis length, `> 0`.
    pub semi_minor: f64,
    /// Orientation of the major axis in degrees, in `[0, 180)`, measured counter-clockwise as seen
    /// on screen from the `+x` axis: for a major-axis direction `(vx, vy)` in image coordinates
    /// (`y` down) this is `atan2(−vy, vx)` taken modulo 180°.
    pub angle_deg: f64,
}

/// Fits an ellipse to `points` with Halíř & Flusser's numerically stable direct least squares.
///
/// The points are first normalised to `p' = (p − m) / s`, with `m` their mean and
/// `s = sqrt(mean(|p − m|²) / 2)`; the fitted ellipse is mapped back afterwards (centre
/// `m + s·c'`, axes `·s`, angle unchanged). The direct fit is invariant under this similarity
/// transform, so the normalisation only improves the conditioning.
///
/// # Arguments
/// * `points` — the point set, each point `(x, y)` in image coordinates.
///
/// # Returns
/// The ellipse, or `None` (never a panic) if there are fewer than [`MIN_POINTS`] points, a
/// coordinate is not finite, the points are all identical (`s == 0`, or `s` within a few hundred
/// ulps of the mean, which is rounding noise), the points are collinear (singular scatter matrix
/// `S3`: `det(S3 / n) ≤ 1e-12` after normalisation), no real eigenvector meets the ellipse
/// constraint `4ac − b² > 0`, or the resulting axes are not finite and positive.
///
/// # Example
/// ```
/// use egocomp::ellipse::fit_ellipse;
///
/// // An axis-aligned ellipse centred at (600, 450) with semi-axes 40 (along x) and 20.
/// let points: Vec<[f64; 2]> = (0..12)
///     .map(|k| {
///         let t = k as f64 * std::f64::consts::TAU / 12.0;
///         [600.0 + 40.0 * t.cos(), 450.0 + 20.0 * t.sin()]
///     })
///     .collect();
/// let e = fit_ellipse(&points).unwrap();
/// assert!((e.centre[0] - 600.0).abs() < 1e-9 && (e.centre[1] - 450.0).abs() < 1e-9);
/// assert!((e.semi_major - 40.0).abs() < 1e-9 && (e.semi_minor - 20.0).abs() < 1e-9);
/// assert!(e.angle_deg.abs() < 1e-6 || (e.angle_deg - 180.0).abs() < 1e-6);
///
/// assert_eq!(fit_ellipse(&points[..5]), None);
/// ```
#[must_use]
pub fn fit_ellipse(points: &[[f64; 2]]) -> Option<Ellipse> {
    if points.len() < MIN_POINTS
        || points
            .iter()
            .any(|p| !p[0].is_finite() || !p[1].is_finite())
    {
        return None;
    }
    let normalisation = Normalisation::of(points)?;
    let conic = fit_conic(points, &normalisation)?;
    let unit = conic_to_ellipse(&conic)?;
    let [mx, my] = normalisation.mean;
    let s = normalisation.scale;
    let ellipse = Ellipse {
        centre: [mx + s * unit.centre[0], my + s * unit.centre[1]],
        semi_major: s * unit.semi_major,
        semi_minor: s * unit.semi_minor,
        angle_deg: unit.angle_deg,
    };
    let finite = ellipse.centre.iter().all(|v| v.is_finite())
        && ellipse.semi_major.is_finite()
        && ellipse.semi_minor.is_finite();
    (finite
        && ellipse.semi_minor > 0.0
        && ellipse.semi_major >= ellipse.semi_minor
        && ellipse.semi_major <= MAX_SIZE_RATIO * extent(points))
    .then_some(ellipse)
}

/// A fit whose semi-major axis exceeds this many times the points' largest extent is not an
/// outline of them but a near-parabola through a degenerate set (two parallel rows of points,
/// say): no fit.
pub const MAX_SIZE_RATIO: f64 = 10.0;

/// The larger of the points' x and y extents (max − min).
fn extent(points: &[[f64; 2]]) -> f64 {
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (hi[0] - lo[0]).max(hi[1] - lo[1])
}

/// The similarity transform `p' = (p − mean) / scale` applied before fitting.
struct Normalisation {
    mean: [f64; 2],
    scale: f64,
}

impl Normalisation {
    /// Mean `m` and scale `s = sqrt(mean(|p − m|²) / 2)` of a non-empty set of finite points, or
    /// `None` if the points coincide (to within rounding of the mean) or the scale overflows.
    fn of(points: &[[f64; 2]]) -> Option<Self> {
        let n = points.len() as f64;
        // Mean of p / n (cannot overflow), then one correction pass, which makes the mean of
        // identical points exact so that their spread is exactly zero.
        let mut mean = [0.0_f64; 2];
        for p in points {
            mean[0] += p[0] / n;
            mean[1] += p[1] / n;
        }
        let mut correction = [0.0_f64; 2];
        for p in points {
            correction[0] += (p[0] - mean[0]) / n;
            correction[1] += (p[1] - mean[1]) / n;
        }
        mean[0] += correction[0];
        mean[1] += correction[1];

        // Largest deviation, so that the sum of squares below cannot overflow or underflow.
        let largest = points
            .iter()
            .map(|p| (p[0] - mean[0]).abs().max((p[1] - mean[1]).abs()))
            .fold(0.0_f64, f64::max);
        if !(largest.is_finite() && largest > 0.0 && mean.iter().all(|m| m.is_finite())) {
            return None;
        }
        let mean_square = points
            .iter()
            .map(|p| {
                let dx = (p[0] - mean[0]) / largest;
                let dy = (p[1] - mean[1]) / largest;
                dx * dx + dy * dy
            })
            .sum::<f64>()
            / n;
        let scale = largest * (mean_square / 2.0).sqrt();
        // A spread of a few hundred ulps of the mean is rounding noise, not a shape.
        let noise_floor = 256.0 * f64::EPSILON * mean[0].abs().max(mean[1].abs());
        (scale.is_finite() && scale > noise_floor).then_some(Self { mean, scale })
    }

    fn apply(&self, p: &[f64; 2]) -> (f64, f64) {
        (
            (p[0] - self.mean[0]) / self.scale,
            (p[1] - self.mean[1]) / self.scale,
        )
    }
}

/// Conic coefficients `[a, b, c, d, e, f]` of `a x² + b xy + c y² + d x + e y + f = 0`.
type Conic = [f64; 6];

/// Halíř & Flusser's algorithm on the normalised points: returns the conic, in normalised
/// coordinates, that minimises the algebraic distance subject to `4ac − b² = 1`.
fn fit_conic(points: &[[f64; 2]], normalisation: &Normalisation) -> Option<Conic> {
    // Scatter matrices (Halíř & Flusser, eq. 17) S1 = D1ᵀD1, S2 = D1ᵀD2, S3 = D2ᵀD2 of the
    // quadratic and linear parts of the design matrix (eqs. 15–16), D1 = [x², xy, y²] and
    // D2 = [x, y, 1], accumulated row by row.
    let mut s1 = Matrix3::<f64>::zeros();
    let mut s2 = Matrix3::<f64>::zeros();
    let mut s3 = Matrix3::<f64>::zeros();
    for p in points {
        let (x, y) = normalisation.apply(p);
        let d1 = Vector3::new(x * x, x * y, y * y);
        let d2 = Vector3::new(x, y, 1.0);
        s1 += d1 * d1.transpose();
        s2 += d1 * d2.transpose();
        s3 += d2 * d2.transpose();
    }

    // S3 is singular exactly when the points are collinear. After normalisation trace(S3) = 3n,
    // so det(S3 / n) is a scale-free measure of that degeneracy.
    let n = points.len() as f64;
    let det = (s3 / n).determinant();
    if det.is_nan() || det <= 1e-12 {
        return None;
    }
    let s3_inv = s3.try_inverse()?;

    // T = −S3⁻¹ S2ᵀ (eq. 20), so that the linear part is a2 = T a1 (eq. 24).
    let t = -s3_inv * s2.transpose();
    // Reduced scatter matrix M = S1 + S2 T (eq. 26), premultiplied by C1⁻¹ (eq. 29), where
    // C1 = [[0, 0, 2], [0, −1, 0], [2, 0, 0]] is the constraint matrix (eq. 18):
    // C1⁻¹ M has rows [M₂ / 2, −M₁, M₀ / 2].
    let reduced = s1 + s2 * t;
    let m = Matrix3::from_rows(&[reduced.row(2) / 2.0, -reduced.row(1), reduced.row(0) / 2.0]);
    if !m.iter().all(|v| v.is_finite()) {
        return None;
    }

    // a1 is the eigenvector of M (eq. 28) meeting the constraint a1ᵀ C1 a1 = 4ac − b² > 0
    // (eq. 27). M is not symmetric, so take its real eigenvalues from the Schur form and the
    // eigenvectors as null vectors of M − λI.
    let a1 = constrained_eigenvector(&m)?;
    // a2 = T a1 (eq. 24).
    let a2 = t * a1;
    let conic = [a1.x, a1.y, a1.z, a2.x, a2.y, a2.z];
    conic.iter().all(|v| v.is_finite()).then_some(conic)
}

/// The unit eigenvector of `m` (the matrix `C1⁻¹ M` of Halíř & Flusser, eq. 29) for a real
/// eigenvalue that satisfies the ellipse constraint `4ac − b² > 0`; if several do, the one with the
/// largest `(4ac − b²) / |a1|²`.
fn constrained_eigenvector(m: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let schur = Schur::try_new(*m, f64::EPSILON, SCHUR_MAX_ITERATIONS)?;
    let eigenvalues = schur.complex_eigenvalues();
    let magnitude = eigenvalues.iter().map(|l| l.norm()).fold(0.0_f64, f64::max);
    let scale = m.norm().max(f64::MIN_POSITIVE);
    let mut best: Option<(f64, Vector3<f64>)> = None;
    for lambda in eigenvalues.iter() {
        // A real pair may come out of the QR iteration with a tiny imaginary part.
        if lambda.im.abs() > 1e-9 * magnitude {
            continue;
        }
        let shifted = m - Matrix3::from_diagonal_element(lambda.re);
        let Some(v) = null_vector(&shifted) else {
            continue;
        };
        // For a repeated eigenvalue M − λI has rank one and the cross products of its rows are
        // rounding noise, not eigenvectors (by the theory such eigenspaces violate the
        // constraint anyway); keep only genuine eigenvectors.
        let residual = (shifted * v).norm();
        if residual.is_nan() || residual > EIGENVECTOR_RESIDUAL * scale {
            continue;
        }
        let constraint = 4.0 * v.x * v.z - v.y * v.y;
        if constraint > 0.0 && best.is_none_or(|(c, _)| constraint > c) {
            best = Some((constraint, v));
        }
    }
    best.map(|(_, v)| v)
}

/// A unit null vector of a (numerically) rank-2 matrix: the cross product of the two rows whose
/// cross product has the largest norm.
fn null_vector(a: &Matrix3<f64>) -> Option<Vector3<f64>> {
    let rows: [RowVector3<f64>; 3] = [a.row(0).into(), a.row(1).into(), a.row(2).into()];
    let candidates = [
        rows[0].cross(&rows[1]),
        rows[0].cross(&rows[2]),
        rows[1].cross(&rows[2]),
    ];
    let (norm, v) = candidates.iter().map(|c| (c.norm(), c.transpose())).fold(
        (0.0_f64, Vector3::zeros()),
        |acc, cand| {
            if cand.0 > acc.0 {
                cand
            } else {
                acc
            }
        },
    );
    (norm.is_finite() && norm > 0.0).then(|| v / norm)
}

/// Centre, semi-axes and orientation of the ellipse `conic`, or `None` if the conic is not a real
/// ellipse.
fn conic_to_ellipse(conic: &Conic) -> Option<Ellipse> {
    // Flip the sign so that the quadratic form [[a, b/2], [b/2, c]] is positive definite.
    let sign = if conic[0] + conic[2] < 0.0 { -1.0 } else { 1.0 };
    let [a, b, c, d, e, f] = conic.map(|k| sign * k);
    let det = 4.0 * a * c - b * b;
    if !(det > 0.0 && a > 0.0) {
        return None;
    }
    // Centre: the gradient vanishes, [[2a, b], [b, 2c]] (x0, y0) = (−d, −e).
    let x0 = (b * e - 2.0 * c * d) / det;
    let y0 = (b * d - 2.0 * a * e) / det;
    // Value of the conic at the centre; negative for a real ellipse.
    let f0 = f + (d * x0 + e * y0) / 2.0;
    if f0.is_nan() || f0 >= 0.0 {
        return None;
    }
    // Eigenvalues of [[a, b/2], [b/2, c]]; the smaller one belongs to the major axis. Its product
    // with the larger one is det / 4, which avoids cancellation for elongated ellipses.
    let lambda_large = (a + c) / 2.0 + ((a - c) / 2.0).hypot(b / 2.0);
    let lambda_small = det / (4.0 * lambda_large);
    let semi_a = (-f0 / lambda_small).sqrt();
    let semi_b = (-f0 / lambda_large).sqrt();
    // a cos²φ + b cosφ sinφ + c sin²φ = (a+c)/2 + (a−c)/2 cos 2φ + b/2 sin 2φ is smallest, i.e.
    // the axis is longest, along φ = atan2(−b, c − a) / 2 measured from +x towards +y (clockwise
    // on screen); the counter-clockwise screen angle is −φ.
    let phi = 0.5 * (-b).atan2(c - a);
    // `abs` turns a −0.0 into 0.0; `rem_euclid` may round up to exactly 180.
    let mut angle_deg = (-phi).to_degrees().rem_euclid(180.0).abs();
    if angle_deg >= 180.0 {
        angle_deg -= 180.0;
    }
    Some(Ellipse {
        centre: [x0, y0],
        semi_major: semi_a.max(semi_b),
        semi_minor: semi_a.min(semi_b),
        angle_deg,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::f64::consts::TAU;

    /// A deterministic 64-bit linear congruential generator (Knuth's MMIX constants).
    struct Lcg(u64);

    impl Lcg {
        fn next_f64(&mut self) -> f64 {
            self.0 = self
                .0
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            (self.0 >> 11) as f64 / (1_u64 << 53) as f64
        }

        /// Uniform in `[−amplitude, amplitude)`.
        fn noise(&mut self, amplitude: f64) -> f64 {
            amplitude * (2.0 * self.next_f64() - 1.0)
        }
    }

    /// `n` points on the ellipse (evenly spaced in the parameter over `[t0, t0 + span)`) with
    /// uniform noise of the given amplitude on each coordinate. The major axis points at
    /// `angle_deg` counter-clockwise on screen, i.e. along `(cos θ, −sin θ)` in image coordinates.
    #[allow(clippy::too_many_arguments)]
    fn sample(
        centre: [f64; 2],
        semi_major: f64,
        semi_minor: f64,
        angle_deg: f64,
        n: usize,
        t0: f64,
        span: f64,
        noise: Option<(f64, &mut Lcg)>,
    ) -> Vec<[f64; 2]> {
        let (sin, cos) = angle_deg.to_radians().sin_cos();
        let major = [cos, -sin];
        let minor = [sin, cos];
        let mut noise = noise;
        (0..n)
            .map(|k| {
                let t = t0 + span * k as f64 / n as f64;
                let (st, ct) = t.sin_cos();
                let mut x = centre[0] + semi_major * ct * major[0] + semi_minor * st * minor[0];
                let mut y = centre[1] + semi_major * ct * major[1] + semi_minor * st * minor[1];
                if let Some((amplitude, rng)) = noise.as_mut() {
                    x += rng.noise(*amplitude);
                    y += rng.noise(*amplitude);
                }
                [x, y]
            })
            .collect()
    }

    /// Distance between two orientations, modulo 180°.
    fn angle_diff(a: f64, b: f64) -> f64 {
        let d = (a - b).rem_euclid(180.0);
        d.min(180.0 - d)
    }

    fn assert_valid(e: &Ellipse) {
        assert!(e.centre.iter().all(|v| v.is_finite()), "{e:?}");
        assert!(e.semi_major.is_finite() && e.semi_minor > 0.0, "{e:?}");
        assert!(e.semi_major >= e.semi_minor, "{e:?}");
        assert!((0.0..180.0).contains(&e.angle_deg), "{e:?}");
    }

    const RATIOS: [f64; 5] = [1.02, 1.2, 2.0, 5.0, 20.0];
    const CENTRES: [[f64; 2]; 4] = [[0.0, 0.0], [600.0, 450.0], [-250.0, 31.5], [1e4, 2e4]];

    #[test]
    fn recovers_exact_ellipses() {
        for centre in CENTRES {
            for ratio in RATIOS {
                for k in 0..36 {
                    let angle = 5.0 * k as f64;
                    let (a, b) = (80.0, 80.0 / ratio);
                    let points = sample(centre, a, b, angle, 50, 0.3, TAU, None);
                    let e = fit_ellipse(&points).unwrap();
                    assert_valid(&e);
                    let scale = 1.0 + centre[0].abs().max(centre[1].abs()) / 100.0;
                    // The conic's conditioning degrades with the elongation (NumPy's H&F
                    // loses the same ~1e-11 relative on the semi-major axis at 20:1).
                    let tol = 1e-9 * scale * (1.0 + ratio / 4.0);
                    assert!((e.centre[0] - centre[0]).abs() < tol, "{e:?} {centre:?}");
                    assert!((e.centre[1] - centre[1]).abs() < tol, "{e:?} {centre:?}");
                    assert!((e.semi_major - a).abs() < tol, "{e:?} a={a}");
                    assert!((e.semi_minor - b).abs() < tol, "{e:?} b={b}");
                    // The orientation is determined to ~ε / (1 − b/a).
                    let angle_tol = 1e-9 * scale / (1.0 - 1.0 / ratio);
                    assert!(
                        angle_diff(e.angle_deg, angle) < angle_tol,
                        "{e:?} angle={angle} ratio={ratio} centre={centre:?}"
                    );
                }
            }
        }
    }

    #[test]
    fn recovers_exact_arcs_and_few_points() {
        // Half of an ellipse, and the minimum number of points.
        for (n, span) in [(30, TAU / 2.0), (MIN_POINTS, TAU), (8, TAU / 3.0)] {
            let points = sample([600.0, 450.0], 50.0, 20.0, 120.0, n, 0.1, span, None);
            let e = fit_ellipse(&points).unwrap();
            assert!((e.centre[0] - 600.0).abs() < 1e-6, "{e:?}");
            assert!((e.centre[1] - 450.0).abs() < 1e-6, "{e:?}");
            assert!((e.semi_major - 50.0).abs() < 1e-6, "{e:?}");
            assert!((e.semi_minor - 20.0).abs() < 1e-6, "{e:?}");
            assert!(angle_diff(e.angle_deg, 120.0) < 1e-6, "{e:?}");
        }
    }

    #[test]
    fn recovers_noisy_ellipses() {
        let mut rng = Lcg(12_345);
        let amplitude = 0.05;
        for centre in CENTRES {
            for ratio in RATIOS {
                for k in 0..12 {
                    let angle = 15.0 * k as f64 + 2.5;
                    let (a, b) = (120.0, 120.0 / ratio);
                    let points = sample(
                        centre,
                        a,
                        b,
                        angle,
                        400,
                        0.0,
                        TAU,
                        Some((amplitude, &mut rng)),
                    );
                    let e = fit_ellipse(&points).unwrap();
                    assert_valid(&e);
                    // The algebraic distance weights the points unevenly, so the error along
                    // the major axis grows with the elongation (skimage behaves the same).
                    let tol = amplitude * (0.4 + 0.1 * ratio);
                    assert!((e.centre[0] - centre[0]).abs() < tol, "{e:?} {centre:?}");
                    assert!((e.centre[1] - centre[1]).abs() < tol, "{e:?} {centre:?}");
                    assert!((e.semi_major - a).abs() < tol, "{e:?} a={a}");
                    assert!((e.semi_minor - b).abs() < tol, "{e:?} b={b}");
                    // The orientation error scales like noise / (a − b).
                    let angle_tol = (0.02 / (a - b)).to_degrees();
                    assert!(
                        angle_diff(e.angle_deg, angle) < angle_tol,
                        "{e:?} angle={angle} ratio={ratio} tol={angle_tol}"
                    );
                }
            }
        }
    }

    #[test]
    fn angle_convention_is_counter_clockwise_on_screen() {
        // Major axis from the centre towards the upper right of the screen, i.e. +x and −y.
        let points: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let t = k as f64 * TAU / 40.0;
                let (u, v) = (30.0 * t.cos(), 10.0 * t.sin());
                let r = std::f64::consts::FRAC_1_SQRT_2;
                [100.0 + r * (u + v), 100.0 + r * (-u + v)]
            })
            .collect();
        let e = fit_ellipse(&points).unwrap();
        assert!((e.angle_deg - 45.0).abs() < 1e-9, "{e:?}");
        // A vertical major axis is 90°, a horizontal one 0° (never 180°).
        let vertical = sample([0.0, 0.0], 30.0, 10.0, 90.0, 40, 0.0, TAU, None);
        assert!((fit_ellipse(&vertical).unwrap().angle_deg - 90.0).abs() < 1e-9);
        let horizontal: Vec<[f64; 2]> = (0..40)
            .map(|k| {
                let t = k as f64 * TAU / 40.0;
                [30.0 * t.cos(), 10.0 * t.sin()]
            })
            .collect();
        let h = fit_ellipse(&horizontal).unwrap();
        assert!(h.angle_deg < 1e-9 || h.angle_deg > 180.0 - 1e-9, "{h:?}");
        assert!(h.angle_deg < 180.0);
    }

    #[test]
    fn circle_has_equal_axes() {
        let points = sample([-3.0, 7.0], 15.0, 15.0, 0.0, 24, 0.0, TAU, None);
        let e = fit_ellipse(&points).unwrap();
        assert_valid(&e);
        assert!((e.semi_major - 15.0).abs() < 1e-9 && (e.semi_minor - 15.0).abs() < 1e-9);
        assert!((e.centre[0] + 3.0).abs() < 1e-9 && (e.centre[1] - 7.0).abs() < 1e-9);
    }

    #[test]
    fn scale_invariant_for_tiny_and_huge_ellipses() {
        let base = sample([6.0, 4.5], 3.0, 1.0, 33.0, 30, 0.0, TAU, None);
        for factor in [1e-150, 1e-20, 1e20, 1e150] {
            let points: Vec<[f64; 2]> = base
                .iter()
                .map(|p| [p[0] * factor, p[1] * factor])
                .collect();
            let e = fit_ellipse(&points).unwrap();
            assert!((e.centre[0] / factor - 6.0).abs() < 1e-9, "{e:?}");
            assert!((e.centre[1] / factor - 4.5).abs() < 1e-9, "{e:?}");
            assert!((e.semi_major / factor - 3.0).abs() < 1e-9, "{e:?}");
            assert!((e.semi_minor / factor - 1.0).abs() < 1e-9, "{e:?}");
            assert!(angle_diff(e.angle_deg, 33.0) < 1e-7, "{e:?}");
        }
    }

    #[test]
    fn degenerate_inputs_give_none() {
        let ellipse = sample([10.0, 20.0], 5.0, 3.0, 10.0, 20, 0.0, TAU, None);
        // Too few points.
        assert_eq!(fit_ellipse(&[]), None);
        assert_eq!(fit_ellipse(&ellipse[..1]), None);
        assert_eq!(fit_ellipse(&ellipse[..5]), None);
        // Non-finite coordinates.
        for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let mut points = ellipse.clone();
            points[7] = [bad, 1.0];
            assert_eq!(fit_ellipse(&points), None);
            points[7] = [1.0, bad];
            assert_eq!(fit_ellipse(&points), None);
        }
        // All points identical.
        assert_eq!(fit_ellipse(&[[3.0, 4.0]; 10]), None);
        assert_eq!(fit_ellipse(&[[0.1, 0.7]; 7]), None);
        assert_eq!(fit_ellipse(&[[0.0, 0.0]; 7]), None);
        assert_eq!(fit_ellipse(&[[600.3, 450.7]; 1001]), None);
        // Collinear points: horizontal, vertical, diagonal, far from the origin.
        let line = |origin: [f64; 2], dir: [f64; 2]| -> Vec<[f64; 2]> {
            (0..20)
                .map(|k| {
                    let t = k as f64 * 0.37 - 3.0;
                    [origin[0] + t * dir[0], origin[1] + t * dir[1]]
                })
                .collect()
        };
        assert_eq!(fit_ellipse(&line([0.0, 5.0], [1.0, 0.0])), None);
        assert_eq!(fit_ellipse(&line([5.0, 0.0], [0.0, 1.0])), None);
        assert_eq!(fit_ellipse(&line([0.0, 0.0], [1.0, 1.0])), None);
        assert_eq!(fit_ellipse(&line([600.0, 450.0], [0.6, -0.8])), None);
        assert_eq!(fit_ellipse(&line([1e6, -3e5], [0.3, 0.1])), None);
        // Two distinct points repeated.
        let two: Vec<[f64; 2]> = (0..10)
            .map(|k| [(k % 2) as f64, 2.0 * (k % 2) as f64])
            .collect();
        assert_eq!(fit_ellipse(&two), None);
    }

    #[test]
    fn never_panics_on_odd_inputs() {
        let mut rng = Lcg(99);
        let huge = f64::MAX / 4.0;
        let sets: Vec<Vec<[f64; 2]>> = vec![
            // Points spanning (almost) the whole f64 range.
            vec![
                [huge, 0.0],
                [-huge, 1.0],
                [0.0, huge],
                [1.0, -huge],
                [huge, huge],
                [-huge, -huge],
            ],
            vec![[f64::MAX, f64::MAX]; 6],
            vec![
                [f64::MIN_POSITIVE, 0.0],
                [0.0, f64::MIN_POSITIVE],
                [0.0, 0.0],
                [5e-324, 0.0],
                [0.0, 5e-324],
                [5e-324, 5e-324],
            ],
            // A hyperbola, a parabola and a pair of lines.
            (1..30)
                .map(|k| {
                    let x = k as f64 * 0.3;
                    [x, 1.0 / x]
                })
                .collect(),
            (0..30)
                .map(|k| {
                    let x = k as f64 - 15.0;
                    [x, x * x]
                })
                .collect(),
            (0..30)
                .map(|k| {
                    let x = k as f64 - 15.0;
                    [x, if k % 2 == 0 { x } else { -x }]
                })
                .collect(),
            // Random clouds.
            (0..6).map(|_| [rng.noise(1.0), rng.noise(1.0)]).collect(),
            (0..1000)
                .map(|_| [rng.noise(1e3), rng.noise(1e-3)])
                .collect(),
        ];
        for points in sets {
            if let Some(e) = fit_ellipse(&points) {
                assert_valid(&e);
            }
        }
    }

    proptest::proptest! {
        #[test]
        fn arbitrary_points_never_panic(
            points in proptest::collection::vec(
                proptest::array::uniform2(proptest::num::f64::ANY), 0..40),
        ) {
            if let Some(e) = fit_ellipse(&points) {
                assert_valid(&e);
            }
        }

        #[test]
        fn exact_ellipses_are_recovered(
            centre in proptest::array::uniform2(-1e4..1e4_f64),
            semi_major in 1.0..1e3_f64,
            ratio in 1.0..20.0_f64,
            angle in 0.0..180.0_f64,
            n in 6..60_usize,
            t0 in 0.0..TAU,
        ) {
            let semi_minor = semi_major / ratio;
            let points = sample(centre, semi_major, semi_minor, angle, n, t0, TAU, None);
            let e = fit_ellipse(&points);
            proptest::prop_assert!(e.is_some(), "{points:?}");
            let e = e.unwrap_or(Ellipse { centre, semi_major, semi_minor, angle_deg: angle });
            let tol = 1e-6 * semi_major;
            proptest::prop_assert!((e.centre[0] - centre[0]).abs() < tol, "{e:?}");
            proptest::prop_assert!((e.centre[1] - centre[1]).abs() < tol, "{e:?}");
            proptest::prop_assert!((e.semi_major - semi_major).abs() < tol, "{e:?}");
            proptest::prop_assert!((e.semi_minor - semi_minor).abs() < tol, "{e:?}");
            if ratio > 1.01 {
                proptest::prop_assert!(angle_diff(e.angle_deg, angle) < 1e-4, "{e:?}");
            }
        }

        #[test]
        fn perturbed_ellipses_give_valid_results(
            centre in proptest::array::uniform2(-1e4..1e4_f64),
            semi_major in 1e-3..1e3_f64,
            ratio in 1.0..50.0_f64,
            angle in 0.0..180.0_f64,
            n in 6..60_usize,
            seed in proptest::num::u64::ANY,
        ) {
            let mut rng = Lcg(seed);
            let points = sample(
                centre, semi_major, semi_major / ratio, angle, n, 0.0, TAU,
                Some((semi_major * 1e-3, &mut rng)),
            );
            if let Some(e) = fit_ellipse(&points) {
                assert_valid(&e);
            }
        }
    }

    // Generated by rust/testdata/make_ellipse_fixture.py (cv2 5.1.0, scikit-image 0.26.0): 40 noisy
    // points (σ = 0.5 px) around the ellipse centred at (600, 450) with semi-axes 80 and 35 and the
    // major axis at 30° counter-clockwise on screen. The coordinates are multiples of 2⁻¹⁰ so that
    // they are exact in float32 (cv2.fitEllipseDirect only takes float32 / int32 points).
    //
    // cv2 returns a RotatedRect ((cx, cy), (w, h), angle) with FULL axis lengths, `w` not
    // necessarily the major axis, and `angle` the direction of the `w` side from +x towards +y,
    // i.e. CLOCKWISE on screen (y down). Raw: ((600.0284423828125, 449.8240661621094),
    // (70.11003875732422, 159.67755126953125), 59.75301742553711): `h` is the major axis, so its
    // direction is 59.753° + 90° clockwise = 30.247° counter-clockwise.
    // skimage's EllipseModel gives semi-axes and `theta` in radians, also from +x towards +y: raw
    // center=(600.0284588623994, 449.8240796572881), axis_lengths=(79.8387778934139,
    // 35.05502071048815), theta=2.6136832328629476, i.e. 180° − 149.753° = 30.247°.
    #[rustfmt::skip]
    const FIXTURE_POINTS: [[f64; 2]; 40] = [
        [671.015625, 413.2392578125],
        [670.1396484375, 425.5859375],
        [664.0771484375, 438.6123046875],
        [662.986328125, 440.7412109375],
        [660.3876953125, 444.2177734375],
        [658.3623046875, 445.8544921875],
        [641.3505859375, 464.7412109375],
        [639.716796875, 464.3466796875],
        [618.6240234375, 478.97265625],
        [594.841796875, 491.4091796875],
        [575.7802734375, 497.8330078125],
        [551.1630859375, 499.9970703125],
        [548.203125, 499.5283203125],
        [548.421875, 499.208984375],
        [544.201171875, 499.50390625],
        [540.6787109375, 498.259765625],
        [539.1962890625, 496.34375],
        [536.0732421875, 494.38671875],
        [533.828125, 493.83203125],
        [531.681640625, 490.0712890625],
        [528.1845703125, 484.361328125],
        [528.6806640625, 480.7041015625],
        [528.80859375, 479.5615234375],
        [530.7666015625, 471.4990234375],
        [532.533203125, 466.6396484375],
        [540.060546875, 454.6240234375],
        [543.107421875, 451.279296875],
        [548.7734375, 444.8642578125],
        [559.1162109375, 436.2607421875],
        [563.986328125, 432.4521484375],
        [568.10546875, 428.693359375],
        [569.2587890625, 428.8740234375],
        [591.2958984375, 414.3818359375],
        [597.8662109375, 410.5126953125],
        [628.2001953125, 401.556640625],
        [632.5634765625, 400.0791015625],
        [639.3779296875, 400.05078125],
        [649.6533203125, 399.486328125],
        [652.1455078125, 400.5908203125],
        [659.146484375, 401.9912109375],
    ];
    /// (centre x, centre y, semi-major, semi-minor, angle_deg) from cv2.fitEllipseDirect.
    const FIXTURE_CV2: [f64; 5] = [
        600.0284423828125,
        449.8240661621094,
        79.83877563476562,
        35.05501937866211,
        30.24698257446289,
    ];
    /// (centre x, centre y, semi-major, semi-minor, angle_deg) from skimage's EllipseModel.
    const FIXTURE_SKIMAGE: [f64; 5] = [
        600.0284588623994,
        449.8240796572881,
        79.8387778934139,
        35.05502071048815,
        30.24698177284435,
    ];

    fn as_array(e: &Ellipse) -> [f64; 5] {
        [
            e.centre[0],
            e.centre[1],
            e.semi_major,
            e.semi_minor,
            e.angle_deg,
        ]
    }

    #[test]
    fn matches_skimage_ellipse_model() {
        // skimage (and the project's NumPy reference) implement the same algorithm with the same
        // normalisation in float64: agreement to rounding.
        let got = as_array(&fit_ellipse(&FIXTURE_POINTS).unwrap());
        for (g, want) in got.iter().zip(FIXTURE_SKIMAGE) {
            assert!(
                (g - want).abs() < 1e-9 * want.abs().max(1.0),
                "{got:?} vs {FIXTURE_SKIMAGE:?}"
            );
        }
    }

    #[test]
    fn matches_cv2_fit_ellipse_direct() {
        // cv2 returns float32 values (ulp ≈ 6e-5 at 600) from its own direct-fit implementation.
        let got = as_array(&fit_ellipse(&FIXTURE_POINTS).unwrap());
        for (g, want) in got.iter().zip(FIXTURE_CV2) {
            assert!((g - want).abs() < 1e-4, "{got:?} vs {FIXTURE_CV2:?}");
        }
    }

    #[test]
    fn two_parallel_rows_are_no_fit() {
        let ys = [105.5, 109.5, 113.5, 117.5, 121.5, 125.5];
        let p: Vec<[f64; 2]> = [47.5, 51.5]
            .iter()
            .flat_map(|&x| ys.iter().map(move |&y| [x, y]))
            .collect();
        assert_eq!(fit_ellipse(&p), None);
    }
}
