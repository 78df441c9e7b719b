//! Stage 2, the fuzziness sweep (section 2.2): the histogram h(g), the LR membership function of
//! eq. (9) swept along the gray levels, the type-1 linear fuzziness of eq. (7) or the type-2
//! ultrafuzziness of eq. (8) at each position, and the interior local maxima that become thresholds.

use ndarray::{Array2, Zip};

use crate::config::FuzzyKind;
use crate::levels::L;

/// h(g): the count of valid pixels at each of the L levels.
pub fn histogram(levels: &Array2<u8>, valid: &Array2<bool>) -> [u64; L] {
    let mut hist = [0u64; L];
    Zip::from(levels).and(valid).for_each(|&g, &ok| {
        if ok {
            hist[g as usize] += 1;
        }
    });
    hist
}

/// The parameters of the membership function and of the fuzziness measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// Type-1 fuzziness, eq. (7), or type-2 ultrafuzziness, eq. (8).
    pub kind: FuzzyKind,
    /// The hedge of eq. (6): μ_upper = μ^(1/α), μ_lower = μ^α.
    pub alpha: f64,
    /// The exponent of L(g) in eq. (9).
    pub shape_left: f64,
    /// The exponent of R(g) in eq. (9).
    pub shape_right: f64,
}

impl Sweep {
    /// The fuzziness contributed by one gray level of membership μ: min(μ, 1 − μ) for eq. (7),
    /// μ_upper − μ_lower for eq. (8). This is the only place the two kinds differ.
    fn measure(&self, mu: f64) -> f64 {
        match self.kind {
            FuzzyKind::Type1 => mu.min(1.0 - mu),
            FuzzyKind::Type2 => mu.powf(1.0 / self.alpha) - mu.powf(self.alpha),
        }
    }

    /// The sweep curve of a histogram: for every T with g_min < T < g_max (the lowest and highest
    /// occupied bins), the (ultra)fuzziness of the LR membership function of eq. (9) placed at T;
    /// NaN at every other T. The histogram may have any number of bins.
    pub fn curve(&self, hist: &[u64]) -> Vec<f64> {
        match (
            hist.iter().position(|&h| h > 0),
            hist.iter().rposition(|&h| h > 0),
        ) {
            (Some(g_min), Some(g_max)) => self.curve_over(hist, g_min, g_max),
            _ => vec![f64::NAN; hist.len()],
        }
    }

    /// [`Sweep::curve`] with the membership function's ends g_min and g_max given (the outlier
    /// rejection puts them one bin beyond the data, so that no value has membership 0).
    pub fn curve_over(&self, hist: &[u64], g_min: usize, g_max: usize) -> Vec<f64> {
        let mut curve = vec![f64::NAN; hist.len()];
        let total: u64 = hist.iter().sum();
        if total == 0 || g_max >= hist.len() {
            return curve;
        }
        let scale = 2.0 / total as f64;
        for (t, value) in curve.iter_mut().enumerate().take(g_max).skip(g_min + 1) {
            let mut sum = 0.0;
            for (g, &h) in hist.iter().enumerate().take(g_max).skip(g_min + 1) {
                if h == 0 {
                    continue;
                }
                let mu = if g <= t {
                    ((g - g_min) as f64 / (t - g_min) as f64).powf(self.shape_left)
                // eq. (9), L(g)
                } else {
                    ((g_max - g) as f64 / (g_max - t) as f64).powf(self.shape_right)
                    // eq. (9), R(g)
                };
                sum += h as f64 * self.measure(mu);
            }
            *value = scale * sum;
        }
        curve
    }
}

/// The strict interior local maxima of a sweep curve (NaN outside the sweep), ascending.
///
/// Values within `1e-12 · max` count as equal. A plateau that rises into it and falls after it is
/// one maximum, at its middle (the lower middle for an even length); the first and last sweep
/// positions are never maxima (the paper: "the begin and end point of gray level range are not
/// considered"). A maximum is kept if its prominence is at least `min_prominence · max`; then,
/// highest first (lower position on ties), one closer than `min_separation` to a kept maximum is
/// dropped.
pub fn local_maxima(curve: &[f64], min_prominence: f64, min_separation: usize) -> Vec<usize> {
    let (Some(start), Some(end)) = (
        curve.iter().position(|c| c.is_finite()),
        curve.iter().rposition(|c| c.is_finite()),
    ) else {
        return Vec::new();
    };
    if end < start + 2 {
        return Vec::new();
    }
    let c = curve;
    let top = c[start..=end]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = 1e-12 * top.abs().max(1e-300);
    let mut peaks = Vec::new();
    let mut i = start + 1;
    while i < end {
        let mut j = i;
        while j < end && (c[j + 1] - c[j]).abs() <= tol {
            j += 1;
        }
        if j < end && c[i - 1] < c[i] - tol && c[j + 1] < c[j] - tol {
            peaks.push((i + j) / 2);
        }
        i = j + 1;
    }
    let mut kept: Vec<usize> = peaks
        .into_iter()
        .filter(|&p| {
            let h = c[p];
            let mut lo = p;
            while lo > start && c[lo - 1] <= h + tol {
                lo -= 1;
            }
            let mut hi = p;
            while hi < end && c[hi + 1] <= h + tol {
                hi += 1;
            }
            let left = c[lo..=p].iter().copied().fold(f64::INFINITY, f64::min);
            let right = c[p..=hi].iter().copied().fold(f64::INFINITY, f64::min);
            h - left.max(right) >= min_prominence * top
        })
        .collect();
    kept.sort_by(|&a, &b| c[b].total_cmp(&c[a]).then(a.cmp(&b)));
    let mut chosen: Vec<usize> = Vec::new();
    for p in kept {
        if chosen.iter().all(|&q| p.abs_diff(q) >= min_separation) {
            chosen.push(p);
        }
    }
    chosen.sort_unstable();
    chosen
}

#[cfg(test)]
mod tests {
    use super::*;

    const T2: Sweep = Sweep {
        kind: FuzzyKind::Type2,
        alpha: 2.0,
        shape_left: 1.0,
        shape_right: 1.0,
    };
    const T1: Sweep = Sweep {
        kind: FuzzyKind::Type1,
        ..T2
    };

    #[test]
    fn hand_computed_curves() {
        // h = [0, 2, 1, 0, 1]: g_min = 1, g_max = 4, so T ∈ {2, 3}.
        // T = 2: μ(2) = 1, μ(3) = (4 − 3)/(4 − 2) = 0.5; T = 3: μ(2) = 0.5, μ(3) = 1. N = 4.
        let h = [0, 2, 1, 0, 1];
        let c1 = T1.curve(&h);
        assert!(c1[0].is_nan() && c1[1].is_nan() && c1[4].is_nan());
        assert!((c1[2] - 0.0).abs() < 1e-15); // the only occupied interior level has μ = 1
        assert!((c1[3] - 2.0 / 4.0 * 0.5).abs() < 1e-15);
        let c2 = T2.curve(&h);
        assert!((c2[3] - 2.0 / 4.0 * (0.5f64.sqrt() - 0.25)).abs() < 1e-15);
    }

    #[test]
    fn scaling_the_histogram_changes_nothing() {
        let h: Vec<u64> = (0..64).map(|g| (g * 7 % 13) as u64).collect();
        let h3: Vec<u64> = h.iter().map(|v| v * 3).collect();
        for s in [T1, T2] {
            let (a, b) = (s.curve(&h), s.curve(&h3));
            for (x, y) in a.iter().zip(&b) {
                assert!((x.is_nan() && y.is_nan()) || (x - y).abs() < 1e-12);
            }
        }
    }

    #[test]
    fn maxima_exclude_the_ends_and_take_plateau_middles() {
        let n = f64::NAN;
        assert_eq!(
            local_maxima(&[n, 3.0, 1.0, 2.0, 2.0, 2.0, 1.0, 5.0, n], 0.0, 1),
            vec![4]
        );
        assert_eq!(local_maxima(&[1.0, 2.0, 2.0, 1.0], 0.0, 1), vec![1]);
        assert!(local_maxima(&[1.0, 2.0, 3.0], 0.0, 1).is_empty());
        assert!(local_maxima(&[n, n], 0.0, 1).is_empty());
    }

    #[test]
    fn prominence_and_separation_filter() {
        let c = [0.0, 1.0, 0.95, 0.96, 0.0, 0.5, 0.0];
        assert_eq!(local_maxima(&c, 0.0, 1), vec![1, 3, 5]);
        assert_eq!(local_maxima(&c, 0.1, 1), vec![1, 5]);
        assert_eq!(local_maxima(&c, 0.0, 3), vec![1, 5]);
    }

    #[test]
    fn two_clusters_fall_in_different_bands() {
        let mut h = [0u64; L];
        h[40..60].fill(100);
        h[180..200].fill(100);
        for s in [T1, T2] {
            let m = local_maxima(&s.curve(&h), 0.0, 1);
            assert!(
                !m.is_empty() && m.iter().all(|&t| (59..180).contains(&t)),
                "{m:?}"
            );
        }
    }
}
