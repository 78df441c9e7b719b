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
///
/// One pass: each point is projected once, and the fit's centred sums are formed from its sums
/// about the frame's centre (which keep the cancellation to about a digit).
pub(super) fn in_plane<'a>(
    pose: &Pose,
    points: impl IntoIterator<Item = &'a ([f64; 2], [f64; 3])>,
    camera: &Intrinsics,
    (h, w): (usize, usize),
) -> Option<(f64, f64, f64)> {
    let centre = [(w as f64 - 1.0) / 2.0, (h as f64 - 1.0) / 2.0];
    let mut n = 0usize;
    // Σa, Σb, Σa·b, Σa×b, Σ|a|², Σ|b|² of the pixels a and where they land b, about the centre.
    let (mut sa, mut sb) = ([0.0; 2], [0.0; 2]);
    let (mut dot, mut cross, mut pp, mut qq) = (0.0, 0.0, 0.0, 0.0);
    let landed = points.into_iter().map(|(src, p)| (src, pose.apply(p)));
    // In front of the camera (a NaN depth is not).
    for (src, q) in landed.filter(|(_, q)| q[2] > 1e-6) {
        let a = [src[0] - centre[0], src[1] - centre[1]];
        let b = [
            camera.fx * q[0] / q[2] + camera.cx - centre[0],
            camera.fy * q[1] / q[2] + camera.cy - centre[1],
        ];
        n += 1;
        (sa[0], sa[1], sb[0], sb[1]) = (sa[0] + a[0], sa[1] + a[1], sb[0] + b[0], sb[1] + b[1]);
        dot += a[0] * b[0] + a[1] * b[1];
        cross += a[0] * b[1] - a[1] * b[0];
        pp += a[0] * a[0] + a[1] * a[1];
        qq += b[0] * b[0] + b[1] * b[1];
    }
    if n < 2 {
        return None;
    }
    let k = n as f64;
    let (ma, mb) = ([sa[0] / k, sa[1] / k], [sb[0] / k, sb[1] / k]);
    let dot = dot - k * (ma[0] * mb[0] + ma[1] * mb[1]);
    let cross = cross - k * (ma[0] * mb[1] - ma[1] * mb[0]);
    let pp = pp - k * (ma[0] * ma[0] + ma[1] * ma[1]);
    let qq = qq - k * (mb[0] * mb[0] + mb[1] * mb[1]);
    let scale = (pp * qq).sqrt();
    if scale.is_nan() || scale <= 0.0 || dot.hypot(cross) <= 1e-12 * scale {
        return None;
    }
    // b = R a + t about the centre, with R turning by φ in array coordinates (x → y):
    // [[cos, −sin], [sin, cos]], which is the conventions' rotation by θ = −φ.
    let phi = cross.atan2(dot);
    let (s, c) = phi.sin_cos();
    let tx = mb[0] - (c * ma[0] - s * ma[1]);
    let ty = mb[1] - (s * ma[0] + c * ma[1]);
    Some(((-s).atan2(c).to_degrees(), tx, ty))
}
