//! A 6-DoF camera motion projected onto the in-plane model, as the ground truth is defined: a
//! grid of the previous frame's pixels with a range reading is back-projected, moved by the pose,
//! projected into the current frame, and the rigid 2-D transform about the image centre that best
//! fits where the points land (least squares) is the in-plane motion.

use super::{Intrinsics, Pose};

/// Pixels between the grid's points: every `STEP`-th row and column from `STEP / 2`, the ground
/// truth's grid.
pub const STEP: usize = 8;

/// The grid's points of a range frame, back-projected into the previous camera's coordinates
/// (the frame's units), with their pixels: `range(y, x)` is the range at a pixel, or `None`
/// without a reading.
pub(super) fn grid_into(
    (h, w): (usize, usize),
    camera: &Intrinsics,
    range: impl Fn(usize, usize) -> Option<f64>,
    out: &mut Vec<([f64; 2], [f64; 3])>,
) {
    out.clear();
    for y in (STEP / 2..h).step_by(STEP) {
        for x in (STEP / 2..w).step_by(STEP) {
            if let Some(z) = range(y, x).filter(|z| z.is_finite() && *z > 0.0) {
                let (u, v) = (x as f64, y as f64);
                let point = [
                    (u - camera.cx) / camera.fx * z,
                    (v - camera.cy) / camera.fy * z,
                    z,
                ];
                out.push(([u, v], point));
            }
        }
    }
}

/// The in-plane motion `(θ°, tx, ty)` (the Motion convention, about the centre of a `(h, w)`
/// frame) closest to `pose` on the grid `points`: the 2-D Kabsch fit of where they land in front
/// of the camera to where they were. `None` with fewer than two such points or when the rotation
/// is not determined (all points on one spot).
pub(super) fn in_plane(
    pose: &Pose,
    points: &[([f64; 2], [f64; 3])],
    camera: &Intrinsics,
    (h, w): (usize, usize),
) -> Option<(f64, f64, f64)> {
    let landed = || {
        points.iter().filter_map(|(src, p)| {
            let q = pose.apply(p);
            (q[2] > 1e-6).then(|| {
                let dst = [
                    camera.fx * q[0] / q[2] + camera.cx,
                    camera.fy * q[1] / q[2] + camera.cy,
                ];
                (*src, dst)
            })
        })
    };
    let (mut n, mut ps, mut qs) = (0usize, [0.0; 2], [0.0; 2]);
    for (s, d) in landed() {
        n += 1;
        (ps[0], ps[1], qs[0], qs[1]) = (ps[0] + s[0], ps[1] + s[1], qs[0] + d[0], qs[1] + d[1]);
    }
    if n < 2 {
        return None;
    }
    let k = n as f64;
    let (ps, qs) = ([ps[0] / k, ps[1] / k], [qs[0] / k, qs[1] / k]);
    let (mut dot, mut cross, mut pp, mut qq) = (0.0, 0.0, 0.0, 0.0);
    for (s, d) in landed() {
        let (p, q) = ([s[0] - ps[0], s[1] - ps[1]], [d[0] - qs[0], d[1] - qs[1]]);
        dot += p[0] * q[0] + p[1] * q[1];
        cross += p[0] * q[1] - p[1] * q[0];
        pp += p[0] * p[0] + p[1] * p[1];
        qq += q[0] * q[0] + q[1] * q[1];
    }
    let scale = (pp * qq).sqrt();
    if scale.is_nan() || scale <= 0.0 || dot.hypot(cross) <= 1e-12 * scale {
        return None;
    }
    // q = R p + t0 with R turning by φ in array coordinates (x → y): [[cos, −sin], [sin, cos]],
    // which is the conventions' rotation by θ = −φ. About c: t = t0 + R c − c.
    let phi = cross.atan2(dot);
    let (s, c) = phi.sin_cos();
    let t0 = [
        qs[0] - (c * ps[0] - s * ps[1]),
        qs[1] - (s * ps[0] + c * ps[1]),
    ];
    let centre = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let tx = t0[0] + c * centre[0] - s * centre[1] - centre[0];
    let ty = t0[1] + s * centre[0] + c * centre[1] - centre[1];
    Some(((-s).atan2(c).to_degrees(), tx, ty))
}
