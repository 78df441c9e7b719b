//! The odometry's loops over the previous frame's points: each point warped by the pose into the
//! current frame, its residuals and their Jacobians in both channels, summed into the normal
//! equations or the cost, or collected for their scale.
//!
//! Each loop is plain code, inlined into two builds of its dispatcher: one compiled with AVX2
//! enabled (the compiler vectorises the fixed-size sums with 256-bit lanes), run where the CPU has
//! it, and one for any CPU. Neither fuses multiplies and adds nor reorders a sum, so both give the
//! same values, bit for bit (the tests hold them to it).

use super::pyramid::{Field, Taps};
use super::{huber_loss, huber_weight, Intrinsics, Pose};

/// The previous frame's points at one level, as columns: each point in the previous camera's
/// coordinates (the frame's units) and its intensity (NaN without one).
#[derive(Clone, Debug, Default)]
pub(super) struct Points {
    pub(super) x: Vec<f64>,
    pub(super) y: Vec<f64>,
    pub(super) z: Vec<f64>,
    pub(super) intensity: Vec<f64>,
}

impl Points {
    pub(super) fn clear(&mut self) {
        for column in [&mut self.x, &mut self.y, &mut self.z, &mut self.intensity] {
            column.clear();
        }
    }

    pub(super) fn push(&mut self, p: [f64; 3], intensity: f64) {
        self.x.push(p[0]);
        self.y.push(p[1]);
        self.z.push(p[2]);
        self.intensity.push(intensity);
    }

    pub(super) fn len(&self) -> usize {
        self.x.len()
    }
}

/// The current frame's fields at one level: the inverse range's (if the geometric term takes
/// part) and the intensity's (if the pair has images), of one shape.
#[derive(Clone, Copy)]
pub(super) struct Fields<'a> {
    pub(super) depth: Option<&'a Field>,
    pub(super) intensity: Option<&'a Field>,
}

/// The sums of one Gauss–Newton iteration: `H = Σ w jjᵀ`, `b = Σ w e j` and `Σ w e²`, with `e`
/// each residual over its channel's scale and `j` its Jacobian over that scale, and how many
/// residuals took part.
#[derive(Clone, Copy, Debug, PartialEq)]
pub(super) struct Normal {
    pub(super) h: [[f64; 6]; 6],
    pub(super) b: [f64; 6],
    pub(super) squares: f64,
    pub(super) n: usize,
}

/// A point moved by the pose and projected into the current frame: the moved point `P'`, the
/// taps of its sample there, and the derivatives of its projection `(u, v)` by `P'`,
/// `[[fu, 0, du], [0, fv, dv]]`.
struct Landed {
    q: [f64; 3],
    iz: f64,
    taps: Taps,
    fu: f64,
    fv: f64,
    du: f64,
    dv: f64,
}

/// Point `i` moved by `pose` and projected with `camera` into a field of `first`'s shape, if it
/// lands in front of the camera and inside the field's inner pixels.
#[inline(always)]
fn land(
    points: &Points,
    i: usize,
    pose: &Pose,
    camera: &Intrinsics,
    first: &Field,
) -> Option<Landed> {
    let (r, t) = (&pose.rotation, &pose.translation);
    let (x, y, z) = (points.x[i], points.y[i], points.z[i]);
    let q = [
        r[(0, 0)] * x + r[(0, 1)] * y + r[(0, 2)] * z + t[0],
        r[(1, 0)] * x + r[(1, 1)] * y + r[(1, 2)] * z + t[1],
        r[(2, 0)] * x + r[(2, 1)] * y + r[(2, 2)] * z + t[2],
    ];
    // NaN fails too.
    if q[2].is_nan() || q[2] <= 1e-9 {
        return None;
    }
    let iz = 1.0 / q[2];
    let (fu, fv) = (camera.fx * iz, camera.fy * iz);
    let taps = first.taps(fu * q[0] + camera.cx, fv * q[1] + camera.cy)?;
    Some(Landed {
        q,
        iz,
        taps,
        fu,
        fv,
        du: -fu * q[0] * iz,
        dv: -fv * q[1] * iz,
    })
}

/// The residual of a landed point in `field` and its Jacobian with respect to the increment
/// `ξ = (v, ω)` composed on the left (`P' ↦ exp(ω) P' + v`): `j = [a, P' × a]` with `a` the
/// residual's derivative by `P'`, `g_u ∂u/∂P' + g_v ∂v/∂P' + (0, 0, extra)`. The residual is the
/// field's sample minus `own`; `None` where it is NaN.
#[inline(always)]
fn term(at: &Landed, field: &Field, own: f64, extra: f64) -> Option<(f64, [f64; 6])> {
    let s = field.sample(&at.taps);
    let r = s[0] - own;
    if r.is_nan() {
        return None;
    }
    let q = at.q;
    let a = [
        s[1] * at.fu,
        s[2] * at.fv,
        s[1] * at.du + s[2] * at.dv + extra,
    ];
    let j = [
        a[0],
        a[1],
        a[2],
        q[1] * a[2] - q[2] * a[1],
        q[2] * a[0] - q[0] * a[2],
        q[0] * a[1] - q[1] * a[0],
    ];
    Some((r, j))
}

/// The two terms of a landed point `i`: the geometric one, the inverse range's, the current
/// frame's at the landing place minus the moved point's, `r = ρ₁(π(P')) − 1/z'` (the derivative
/// of `1/z'` by `P'` is `(0, 0, −1/z'²)`, subtracted); and the photometric one, the intensity's,
/// `r = I₁(π(P')) − I₀`. Both follow DVO (Kerl, Sturm & Cremers, "Robust Odometry Estimation for
/// RGB-D Cameras", ICRA 2013, eqs. (5)–(7) and (19)), with inverse range for DVO's depth.
#[inline(always)]
fn terms(points: &Points, i: usize, at: &Landed, fields: Fields) -> [Option<(f64, [f64; 6])>; 2] {
    [
        fields.depth.and_then(|f| term(at, f, at.iz, at.iz * at.iz)),
        fields
            .intensity
            .and_then(|f| term(at, f, points.intensity[i], 0.0)),
    ]
}

/// The field the points land in (either channel's: they have one shape).
#[inline(always)]
fn first(fields: Fields<'_>) -> Option<&Field> {
    fields.depth.or(fields.intensity)
}

/// `each_residual!(points, pose, camera, fields, |c, r, j| body)` runs `body` for each residual
/// at `pose`, point by point and in each point channel by channel: `c` its channel (0 the
/// geometric, 1 the photometric), `r` the residual, `j` its Jacobian. A macro, not a function
/// taking a closure, so that each kernel's build inlines the body into the loop (a closure is
/// not sure to be, nor to be built for AVX2).
macro_rules! each_residual {
    ($points:expr, $pose:expr, $camera:expr, $fields:expr, |$c:ident, $r:ident, $j:pat_param| $body:expr) => {
        if let Some(first) = first($fields) {
            for i in 0..$points.len() {
                let Some(at) = land($points, i, $pose, $camera, first) else {
                    continue;
                };
                for ($c, term) in terms($points, i, &at, $fields).into_iter().enumerate() {
                    if let Some(($r, $j)) = term {
                        $body
                    }
                }
            }
        }
    };
}

/// The normal equations of one Gauss–Newton iteration at `pose`, each residual `e` (in units of
/// its channel's scale, `inverse_scales` the scales' inverses) weighted by Huber's weight (DVO's
/// eq. (13) with Huber's for the t-distribution's weights). `h` is summed in full, each entry
/// `h[r][c] = Σ (w j[r]) j[c]`: symmetric but for rounding (the Cholesky factor reads the lower
/// triangle).
pub(super) fn normal_equations(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    fields: Fields,
    inverse_scales: [f64; 2],
) -> Normal {
    crate::avx2::twice!([] (
        points: &Points,
        pose: &Pose,
        camera: &Intrinsics,
        fields: Fields,
        inverse_scales: [f64; 2],
    ) -> Normal {
        normal_equations_plain(points, pose, camera, fields, inverse_scales)
    })
}

/// [`normal_equations`], inlined into each build of it.
#[inline(always)]
pub(super) fn normal_equations_plain(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    fields: Fields,
    inverse_scales: [f64; 2],
) -> Normal {
    let mut sums = Normal {
        h: [[0.0; 6]; 6],
        b: [0.0; 6],
        squares: 0.0,
        n: 0,
    };
    each_residual!(points, pose, camera, fields, |c, r, j| {
        let s = inverse_scales[c];
        let e = r * s;
        let w = huber_weight(e);
        let j = j.map(|v| v * s);
        let wj = j.map(|v| w * v);
        for (row, &a) in sums.h.iter_mut().zip(&wj) {
            for (h, &b) in row.iter_mut().zip(&j) {
                *h += a * b;
            }
        }
        for (b, &v) in sums.b.iter_mut().zip(&wj) {
            *b += e * v;
        }
        sums.squares += w * e * e;
        sums.n += 1;
    });
    sums
}

/// Each channel's sum of Huber losses of the residuals (in units of its scale) at `pose`, and
/// their count.
pub(super) fn costs(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    fields: Fields,
    inverse_scales: [f64; 2],
) -> [(f64, usize); 2] {
    crate::avx2::twice!([] (
        points: &Points,
        pose: &Pose,
        camera: &Intrinsics,
        fields: Fields,
        inverse_scales: [f64; 2],
    ) -> [(f64, usize); 2] {
        costs_plain(points, pose, camera, fields, inverse_scales)
    })
}

/// [`costs`], inlined into each build of it.
#[inline(always)]
pub(super) fn costs_plain(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    fields: Fields,
    inverse_scales: [f64; 2],
) -> [(f64, usize); 2] {
    let mut sums = [(0.0, 0usize); 2];
    each_residual!(points, pose, camera, fields, |c, r, _| {
        let s = &mut sums[c];
        (s.0, s.1) = (s.0 + huber_loss(r * inverse_scales[c]), s.1 + 1);
    });
    sums
}

/// Each channel's absolute residuals at `pose`, into `out` (refilled).
pub(super) fn residuals(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    fields: Fields,
    out: &mut [Vec<f64>; 2],
) {
    out.iter_mut().for_each(Vec::clear);
    each_residual!(points, pose, camera, fields, |c, r, _| out[c].push(r.abs()));
}

#[cfg(test)]
mod tests {
    use super::super::pyramid::Plane;
    use super::*;
    use nalgebra::{Matrix6, Vector6};

    /// A field of a smooth function over a `h × w` level.
    fn field(h: usize, w: usize, f: impl Fn(f64, f64) -> f64) -> Field {
        let value = (0..h * w)
            .map(|i| f((i % w) as f64, (i / w) as f64))
            .collect();
        let mut out = Field::default();
        out.fill(&Plane { value, h, w }, None);
        out
    }

    #[test]
    fn the_normal_equations_are_the_sum_of_every_residuals_outer_product() {
        let camera = Intrinsics {
            fx: 40.0,
            fy: 41.0,
            cx: 23.5,
            cy: 19.0,
        };
        let depth = field(40, 48, |x, y| {
            0.5 + 0.01 * x - 0.004 * y + 0.05 * (0.3 * x).sin()
        });
        let intensity = field(40, 48, |x, y| 100.0 + 40.0 * (0.2 * x + 0.1 * y).cos());
        let fields = Fields {
            depth: Some(&depth),
            intensity: Some(&intensity),
        };
        let mut points = Points::default();
        for k in 0..203 {
            let (u, v) = (2.0 + (k % 43) as f64, 2.0 + (k / 43) as f64 * 7.0);
            let z = 1.5 + 0.1 * (k as f64 * 0.37).sin();
            let p = [
                (u - camera.cx) / camera.fx * z,
                (v - camera.cy) / camera.fy * z,
                z,
            ];
            points.push(p, 90.0 + (k % 17) as f64);
        }
        let pose = Pose::identity().then(&Vector6::new(0.01, -0.02, 0.03, 0.01, 0.02, -0.01));
        let inverse = [3.0, 0.05];
        // The oracle: each residual's w jjᵀ, w e j and w e², added one by one.
        let (mut h, mut b, mut squares, mut n) = (Matrix6::zeros(), Vector6::zeros(), 0.0, 0);
        let mut plain_squares = 0.0;
        for i in 0..points.len() {
            let Some(at) = land(&points, i, &pose, &camera, &depth) else {
                continue;
            };
            for (c, term) in terms(&points, i, &at, fields).into_iter().enumerate() {
                let Some((r, j)) = term else { continue };
                let (e, j) = (r * inverse[c], Vector6::from(j) * inverse[c]);
                let w = huber_weight(e);
                h += w * j * j.transpose();
                b += w * e * j;
                squares += w * e * e;
                plain_squares += e * e;
                n += 1;
            }
        }
        assert!(n > 300, "{n} residuals");
        let normal = normal_equations(&points, &pose, &camera, fields, inverse);
        assert_eq!(normal.n, n);
        let close = |a: f64, b: f64, scale: f64| (a - b).abs() <= 1e-12 * scale;
        let scale = h.abs().max();
        for r in 0..6 {
            for c in 0..6 {
                assert!(close(normal.h[r][c], h[(r, c)], scale), "h[{r}][{c}]");
            }
            assert!(close(normal.b[r], b[r], b.abs().max()), "b[{r}]");
        }
        assert!(close(normal.squares, squares, squares));
        // Some residuals are beyond Huber's constant, so the weights take part.
        assert!(plain_squares > squares * 1.01, "{plain_squares} {squares}");
    }
}
