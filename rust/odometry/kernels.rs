//! The odometry's loop over the previous frame's points: each warped by the pose into the current
//! frame, its residuals and their Jacobians in both channels, handed to a consumer (the normal
//! equations, the cost, or the residuals' scale).

use nalgebra::Vector3;

use super::pyramid::Field;
use super::{Intrinsics, Pose};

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
        (self.x.push(p[0]), self.y.push(p[1]), self.z.push(p[2]));
        self.intensity.push(intensity);
    }

    pub(super) fn len(&self) -> usize {
        self.x.len()
    }
}

/// One residual of one point and its Jacobian with respect to the pose's increment
/// `ξ = (v, ω)` (translation, rotation vector) composed on the left: `J = [a, P' × a]`, with `a`
/// the residual's derivative by the moved point `P'`.
#[derive(Clone, Copy, Debug)]
pub(super) struct Term {
    pub(super) r: f64,
    pub(super) j: [f64; 6],
}

/// `[a, p × a]`.
#[inline(always)]
fn jacobian(a: Vector3<f64>, p: &Vector3<f64>) -> [f64; 6] {
    let m = p.cross(&a);
    [a[0], a[1], a[2], m[0], m[1], m[2]]
}

/// Each point moved by `pose` and projected with `camera` into the current frame's `depth`
/// (inverse range) and, if given, `intensity` fields; `each(geometric, photometric)` gets the
/// terms of each point that lands in front of the camera, `None` for a channel whose sample (or
/// the point's own intensity) is invalid there.
///
/// The geometric term is the inverse range's: the current frame's at the landing place minus the
/// moved point's, `r = ρ₁(π(P')) − 1/z'`; the photometric term the intensity's,
/// `r = I₁(π(P')) − I₀`. Both follow DVO (Kerl, Sturm & Cremers, "Robust Odometry Estimation for
/// RGB-D Cameras", ICRA 2013, eqs. (5)–(7) and (19)), with inverse range for DVO's depth.
#[inline(always)]
pub(super) fn visit(
    points: &Points,
    pose: &Pose,
    camera: &Intrinsics,
    depth: Option<&Field>,
    intensity: Option<&Field>,
    mut each: impl FnMut(Option<Term>, Option<Term>),
) {
    let (r, t) = (&pose.rotation, &pose.translation);
    let n = points.len();
    for i in 0..n {
        let p = Vector3::new(points.x[i], points.y[i], points.z[i]);
        let q = r * p + t;
        if !(q[2] > 1e-9) {
            continue;
        }
        let iz = 1.0 / q[2];
        let (u, v) = (
            camera.fx * q[0] * iz + camera.cx,
            camera.fy * q[1] * iz + camera.cy,
        );
        // ∂(u, v)/∂P': [[fx/z, 0, −fx x/z²], [0, fy/z, −fy y/z²]].
        let du = Vector3::new(camera.fx * iz, 0.0, -camera.fx * q[0] * iz * iz);
        let dv = Vector3::new(0.0, camera.fy * iz, -camera.fy * q[1] * iz * iz);
        let geometric = depth.and_then(|f| {
            let s = f.sample(u, v);
            // ∂(1/z')/∂P' = (0, 0, −1/z'²), subtracted.
            let a = du * s[1] + dv * s[2] + Vector3::new(0.0, 0.0, iz * iz);
            (!s[0].is_nan()).then(|| Term {
                r: s[0] - iz,
                j: jacobian(a, &q),
            })
        });
        let photometric = intensity.and_then(|f| {
            let own = points.intensity[i];
            let s = f.sample(u, v);
            (!(s[0].is_nan() || own.is_nan())).then(|| Term {
                r: s[0] - own,
                j: jacobian(du * s[1] + dv * s[2], &q),
            })
        });
        if geometric.is_some() || photometric.is_some() {
            each(geometric, photometric);
        }
    }
}
