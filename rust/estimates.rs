//! Stage 7, estimates (section 2.4): each matched (object, point set) with an ellipse fit in both
//! frames gives a rotation (the change of the ellipse angle) and a translation by eq. (15).

use crate::ellipse::Ellipse;
use crate::error::{at_least, check, fraction, Result};

/// Stage 7's parameters: which fits give rotation estimates (`EstimatorConfig`'s
/// `max_axis_ratio`, `centre_rotations`, `min_baseline`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// A fit rounder than this (minor/major axis ratio) gives no rotation estimate.
    pub max_axis_ratio: f64,
    /// Also take rotation estimates from the directions between fit centres.
    pub centre_rotations: bool,
    /// The shortest such baseline, as a fraction of the image diagonal.
    pub min_baseline: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            max_axis_ratio: 0.8,
            centre_rotations: true,
            min_baseline: 0.05,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            fraction(self.max_axis_ratio, false),
            "max_axis_ratio",
            "in [0, 1]",
            self.max_axis_ratio,
        )?;
        check(
            at_least(self.min_baseline, 0.0),
            "min_baseline",
            ">= 0",
            self.min_baseline,
        )
    }
}

/// An ellipse difference in degrees, modulo 180, into (−90, 90].
pub fn wrap_angle(delta: f64) -> f64 {
    let w = delta % 180.0;
    if w <= -90.0 {
        w + 180.0
    } else if w > 90.0 {
        w - 180.0
    } else {
        w
    }
}

/// Minor/major axis ratio: 1 for a circle, whose angle is undefined.
fn roundness(e: &Ellipse) -> f64 {
    e.semi_minor / e.semi_major
}

/// One rotation estimate per pair whose two fits are elongated enough to have an orientation
/// (axis ratio at most `max_axis_ratio`): `wrap(angle_curr − angle_prev)`, degrees, positive =
/// counter-clockwise on screen.
pub fn rotations(
    pairs: &[(Ellipse, Ellipse)],
    max_axis_ratio: f64,
) -> impl Iterator<Item = f64> + '_ {
    pairs
        .iter()
        .filter(move |(a, b)| roundness(a).max(roundness(b)) <= max_axis_ratio)
        .map(|(a, b)| wrap_angle(b.angle_deg - a.angle_deg))
}

/// Rotation estimates from the fits' centres, beyond the paper: a rigid motion turns the vector
/// between any two centres by θ, so each two fits whose previous centres are more than
/// `min_baseline` pixels apart give `wrap(direction_curr − direction_prev)` (directions counter-
/// clockwise on screen). Over a long baseline a centre's sub-pixel error moves the direction far
/// less than the same error moves an ellipse's axis. Pairs in order (i < j).
pub fn centre_rotations(
    pairs: &[(Ellipse, Ellipse)],
    min_baseline: f64,
) -> impl Iterator<Item = f64> + '_ {
    pairs.iter().enumerate().flat_map(move |(i, (a1, b1))| {
        pairs[i + 1..].iter().filter_map(move |(a2, b2)| {
            let (ux, uy) = (a2.centre[0] - a1.centre[0], a2.centre[1] - a1.centre[1]);
            let (vx, vy) = (b2.centre[0] - b1.centre[0], b2.centre[1] - b1.centre[1]);
            // y is down, so the on-screen direction is atan2(−y, x).
            (ux.hypot(uy) > min_baseline)
                .then(|| wrap_angle((-vy.atan2(vx) + uy.atan2(ux)).to_degrees()))
        })
    })
}

/// Eq. (15): `T = R_θ (C_{i+1} − C0) − (C_i − C0)` with `R_θ = [[cos, −sin], [sin, cos]]`, the
/// translation left once the rotation `theta_deg` about the image centre `c0` has been undone.
pub fn translations(
    pairs: &[(Ellipse, Ellipse)],
    theta_deg: f64,
    c0: [f64; 2],
) -> impl Iterator<Item = [f64; 2]> + '_ {
    let (sin, cos) = theta_deg.to_radians().sin_cos();
    pairs.iter().map(move |(a, b)| {
        let (dx, dy) = (b.centre[0] - c0[0], b.centre[1] - c0[1]);
        [
            cos * dx - sin * dy - (a.centre[0] - c0[0]),
            sin * dx + cos * dy - (a.centre[1] - c0[1]),
        ]
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn e(x: f64, y: f64, angle: f64) -> Ellipse {
        Ellipse {
            centre: [x, y],
            semi_major: 10.0,
            semi_minor: 5.0,
            angle_deg: angle,
        }
    }

    #[test]
    fn wrap_is_half_open() {
        assert_eq!(wrap_angle(90.0), 90.0);
        assert_eq!(wrap_angle(-90.0), 90.0);
        assert_eq!(wrap_angle(179.0), -1.0);
        assert_eq!(wrap_angle(-170.0), 10.0);
        assert_eq!(wrap_angle(5.0), 5.0);
    }

    #[test]
    fn round_fits_give_no_rotation() {
        let round = Ellipse {
            semi_minor: 9.9,
            ..e(0.0, 0.0, 0.0)
        };
        assert_eq!(
            rotations(
                &[(e(0.0, 0.0, 170.0), e(0.0, 0.0, 5.0)), (round, round)],
                0.95
            )
            .collect::<Vec<_>>(),
            vec![15.0]
        );
    }

    #[test]
    fn centre_directions_turn_with_the_scene() {
        // two centres 40 px apart along +x; after a 30° counter-clockwise (on screen) turn the
        // vector points up-right, (cos 30°, −sin 30°) in image coordinates.
        let (c, s) = (30f64.to_radians().cos(), 30f64.to_radians().sin());
        let pairs = [
            (e(0.0, 0.0, 0.0), e(0.0, 0.0, 0.0)),
            (e(40.0, 0.0, 0.0), e(40.0 * c, -40.0 * s, 0.0)),
        ];
        let r: Vec<f64> = centre_rotations(&pairs, 10.0).collect();
        assert_eq!(r.len(), 1);
        assert!((r[0] - 30.0).abs() < 1e-9, "{r:?}");
        assert_eq!(centre_rotations(&pairs, 50.0).count(), 0);
    }

    #[test]
    fn eq15_undoes_the_rotation_about_the_centre() {
        // a centre at (10, 0) from c0 = (0, 0), rotated by 90° counter-clockwise on screen
        // (y down) lands at (0, −10); with no translation, T is zero.
        let t = translations(
            &[(e(10.0, 0.0, 0.0), e(0.0, -10.0, 90.0))],
            90.0,
            [0.0, 0.0],
        )
        .collect::<Vec<_>>();
        assert!(t[0][0].abs() < 1e-12 && t[0][1].abs() < 1e-12, "{t:?}");
    }
}
