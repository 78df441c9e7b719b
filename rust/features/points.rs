//! Where the coefficients of a decomposition sit in the image, and which are significant.

use super::{Mode, Subband, Wavelet};

/// Energy centroid `τ_f = Σ_j j·f[j]² / Σ_j f[j]²` of a filter.
fn energy_centroid(f: &[f64]) -> f64 {
    let (mut moment, mut energy) = (0.0, 0.0);
    for (j, &v) in f.iter().enumerate() {
        moment += j as f64 * v * v;
        energy += v * v;
    }
    if energy > 0.0 {
        moment / energy
    } else {
        0.0
    }
}

/// Largest `|c|`; NaN if any coefficient is NaN (like NumPy's `abs(c).max()`), 0 if empty.
fn max_abs(c: &[f64]) -> f64 {
    let (mut max, mut nan) = (0.0_f64, false);
    for &v in c {
        let a = v.abs();
        nan |= a.is_nan();
        // (not f64::max: its NaN rule costs a branch, and NaN is handled apart)
        max = if a > max { a } else { max };
    }
    if nan {
        f64::NAN
    } else {
        max
    }
}

/// Image coordinate (along one axis) of each of `len` level-`level` coefficient indices whose
/// level filter along that axis has energy centroid `tau_f`, into `out` (refilled in place);
/// `offset` is the patch origin.
fn axis_positions(
    out: &mut Vec<f64>,
    len: usize,
    level: usize,
    s: f64,
    tau_f: f64,
    tau_lo: f64,
    offset: f64,
) {
    out.clear();
    out.extend((0..len).map(|o| {
        let mut q = 2.0 * o as f64 + s - tau_f;
        for _ in 1..level {
            q = 2.0 * q + s - tau_lo;
        }
        q + offset
    }));
}

/// The image coordinates of the coefficients of one subband, rows (`ys`) and columns (`xs`).
#[derive(Clone, Debug, Default)]
pub(super) struct Positions {
    ys: Vec<f64>,
    xs: Vec<f64>,
}

/// Where the coefficients of a decomposition sit in the image, and which are significant: the
/// rule of [`super::subband_points`] for one wavelet, mode, threshold and patch origin.
pub(super) struct Placement {
    s: f64,
    tau_lo: f64,
    tau_hi: f64,
    row0: f64,
    col0: f64,
    rel_threshold: f64,
}

impl Placement {
    pub(super) fn new(
        wavelet: Wavelet,
        mode: Mode,
        rel_threshold: f64,
        origin: (usize, usize),
    ) -> Placement {
        let lo = wavelet.dec_lo();
        // Output `o` of a step reads x̃[2o + s − j] through tap j (s = 1, or F/2 in
        // periodization). The filter's energy centroid τ is where its response to an edge (or
        // any localised feature) is centred, so a coefficient is placed at input position
        // 2o + s − τ; with this choice the point clouds of every subband of a centred shape
        // centre on that shape instead of being shifted by the filter's (asymmetric, for
        // Daubechies) delay. A coarser level's position is carried to the finer grid through
        // the low-pass step that produced it. This centring is only approximate: decimation
        // makes which coefficients pass the threshold depend on the shape's sub-sampling phase,
        // so a set's mean can be off by a few pixels.
        let s = match mode {
            Mode::Periodization => (lo.len() / 2) as f64,
            _ => 1.0,
        };
        Placement {
            s,
            tau_lo: energy_centroid(lo),
            tau_hi: energy_centroid(wavelet.dec_hi()),
            row0: origin.0 as f64,
            col0: origin.1 as f64,
            rel_threshold,
        }
    }

    /// Appends to `points` the significant coefficients of `subband` at `level`, whose
    /// coefficients are `values`, row-major of shape `(rows, cols)`, in their row-major order;
    /// nothing if `max|c|` is 0 or not finite. `positions` is scratch.
    pub(super) fn append(
        &self,
        level: usize,
        subband: Subband,
        (values, (rows, cols)): (&[f64], (usize, usize)),
        positions: &mut Positions,
        points: &mut Vec<[f64; 2]>,
    ) {
        let (tau_rows, tau_cols) = match subband {
            Subband::Horizontal => (self.tau_hi, self.tau_lo),
            Subband::Vertical => (self.tau_lo, self.tau_hi),
            Subband::Diagonal => (self.tau_hi, self.tau_hi),
        };
        let max = max_abs(values);
        if max.is_finite() && max > 0.0 {
            let Positions { ys, xs } = positions;
            let (s, tau_lo) = (self.s, self.tau_lo);
            axis_positions(ys, rows, level, s, tau_rows, tau_lo, self.row0);
            axis_positions(xs, cols, level, s, tau_cols, tau_lo, self.col0);
            let cut = self.rel_threshold * max;
            for (row, &y) in values.chunks_exact(cols.max(1)).zip(ys.iter()) {
                for (&v, &x) in row.iter().zip(xs.iter()) {
                    if v.abs() > cut {
                        points.push([x, y]);
                    }
                }
            }
        }
    }
}
