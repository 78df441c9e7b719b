//! Stage 7b, rejection (section 2.4): a type-2 fuzzy threshold drops the noise estimates (from
//! objects partly out of view, say) on both sides before the rest are averaged.

use crate::error::{check, Result};
use crate::names::named;
use crate::sweep::{local_maxima_into, Fuzziness, Sweep};

/// How outlier estimates are rejected.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Method {
    /// The paper's type-2 fuzzy threshold.
    Type2,
    /// The same sweep with type-1 fuzziness.
    Type1,
    /// Median ± 3 scaled median absolute deviations.
    Median,
    /// Keep every estimate.
    None,
}

named!(Method {
    "median" => Method::Median,
    "type2" => Method::Type2,
    "type1" => Method::Type1,
    "none" => Method::None,
});

/// Stage 7b's parameters (`EstimatorConfig`'s `rejection`, `rejection_bins`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    pub method: Method,
    /// Bins of the estimate histogram that the fuzzy sweep runs over.
    pub bins: usize,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            method: Method::Median,
            bins: 256,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            (3..=65536).contains(&self.bins),
            "rejection_bins",
            "in 3..=65536",
            self.bins,
        )
    }
}

fn median(sorted: &[f64]) -> f64 {
    let n = sorted.len();
    if n % 2 == 1 {
        sorted[n / 2]
    } else {
        0.5 * (sorted[n / 2 - 1] + sorted[n / 2])
    }
}

/// The inlier mask of one kind of estimate.
///
/// `Type2` / `Type1`: the values fill the inner bins 1..=bins−2 of a `bins`-bin histogram, in equal
/// bins over [min, max] (the maximum in the last inner bin), and the segmentation sweep (same α and
/// shape) runs over it with g_min = 0 and g_max = bins − 1 — one bin beyond the data, since eq. (9)
/// gives the ends membership 0 and the extreme values, the likeliest outliers, would not count.
/// Its local maxima cut the values into bands, and the band with the most values (the lowest on
/// ties) is kept, so its two bounding maxima are the left and right cut-offs. `Median`: within 3 scaled
/// MADs of the median. `None`: all. Fewer than 3 values, or all equal, are all kept.
pub fn reject(values: &[f64], method: Method, sweep: &Sweep, bins: usize) -> Vec<bool> {
    let mut keep = Vec::new();
    reject_into(
        values,
        method,
        sweep,
        bins,
        &mut keep,
        &mut Scratch::default(),
    );
    keep
}

/// Reusable buffers of [`reject_into`].
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    sorted: Vec<f64>,
    bin: Vec<usize>,
    hist: Vec<u64>,
    curve: Vec<f64>,
    cuts: Vec<usize>,
    counts: Vec<usize>,
    sweep: crate::sweep::Scratch,
}

/// [`reject`] into `keep`, reusing its buffer and `scratch`'s.
pub fn reject_into(
    values: &[f64],
    method: Method,
    sweep: &Sweep,
    bins: usize,
    keep: &mut Vec<bool>,
    scratch: &mut Scratch,
) {
    let n = values.len();
    keep.clear();
    if method == Method::None || n < 3 {
        keep.resize(n, true);
        return;
    }
    // Values equal under total_cmp are the same bits, so an unstable sort (which never
    // allocates) gives the one order.
    let sorted = &mut scratch.sorted;
    sorted.clear();
    sorted.extend_from_slice(values);
    sorted.sort_unstable_by(f64::total_cmp);
    if method == Method::Median {
        let med = median(sorted);
        sorted.clear();
        sorted.extend(values.iter().map(|v| (v - med).abs()));
        sorted.sort_unstable_by(f64::total_cmp);
        let mad = 1.4826 * median(sorted);
        let limit = 3.0 * mad + 1e-12 * med.abs().max(1.0);
        keep.extend(values.iter().map(|v| (v - med).abs() <= limit));
        return;
    }
    let (lo, hi) = (sorted[0], sorted[n - 1]);
    if hi - lo <= 1e-12 * lo.abs().max(hi.abs()).max(1.0) {
        keep.resize(n, true);
        return;
    }
    let inner = bins - 2;
    let bin = &mut scratch.bin;
    bin.clear();
    bin.extend(
        values
            .iter()
            .map(|v| 1 + (((v - lo) / (hi - lo) * inner as f64).floor() as usize).min(inner - 1)),
    );
    let hist = &mut scratch.hist;
    hist.clear();
    hist.resize(bins, 0);
    for &b in bin.iter() {
        hist[b] += 1;
    }
    let fuzziness = if method == Method::Type1 {
        Fuzziness::Type1
    } else {
        Fuzziness::Type2
    };
    Sweep {
        fuzziness,
        ..*sweep
    }
    .curve_over_into(hist, 0, bins - 1, &mut scratch.curve, &mut scratch.sweep);
    let cuts = &mut scratch.cuts;
    local_maxima_into(&scratch.curve, 0.0, 1, cuts, &mut scratch.sweep);
    // Each value's band: the number of cuts below its bin.
    let band = |b: usize| cuts.partition_point(|&t| t < b);
    let counts = &mut scratch.counts;
    counts.clear();
    counts.resize(cuts.len() + 1, 0);
    for &b in bin.iter() {
        counts[band(b)] += 1;
    }
    let best = (0..counts.len()).fold(0, |best, k| if counts[k] > counts[best] { k } else { best });
    keep.extend(bin.iter().map(|&b| band(b) == best));
}

/// Mean of the kept values (NaN if none is kept).
pub fn mean_of(values: &[f64], keep: &[bool]) -> f64 {
    let (mut sum, mut n) = (0.0, 0usize);
    for (v, &k) in values.iter().zip(keep) {
        if k {
            sum += v;
            n += 1;
        }
    }
    sum / n as f64
}

#[cfg(test)]
mod tests {
    use super::*;

    const S: Sweep = Sweep {
        fuzziness: Fuzziness::Type2,
        alpha: 2.0,
        shape_left: 1.0,
        shape_right: 1.0,
    };

    #[test]
    fn median_rejects_far_values() {
        let v = [1.0, 1.1, 0.9, 1.05, 0.95, 30.0, -20.0];
        let k = reject(&v, Method::Median, &S, 256);
        assert_eq!(k, vec![true, true, true, true, true, false, false]);
        assert!((mean_of(&v, &k) - 1.0).abs() < 1e-12);
    }

    #[test]
    fn fuzzy_threshold_keeps_the_main_cluster() {
        let mut v: Vec<f64> = (0..20).map(|i| 2.0 + 0.01 * i as f64).collect();
        v.extend([40.0, -35.0]);
        for m in [Method::Type2, Method::Type1] {
            let k = reject(&v, m, &S, 256);
            assert!(
                k[..20].iter().all(|&x| x) && !k[20] && !k[21],
                "{m:?}: {k:?}"
            );
        }
    }

    #[test]
    fn few_or_equal_values_are_kept() {
        assert_eq!(
            reject(&[1.0, 9.0], Method::Type2, &S, 256),
            vec![true, true]
        );
        assert_eq!(reject(&[3.0; 5], Method::Type2, &S, 256), vec![true; 5]);
        assert_eq!(
            reject(&[1.0, 2.0, 100.0], Method::None, &S, 256),
            vec![true; 3]
        );
    }

    // ---------------------------------------------------------------- property tests

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        const METHODS: [Method; 4] = [Method::Type2, Method::Type1, Method::Median, Method::None];

        fn sweep() -> impl Strategy<Value = Sweep> {
            (
                (1.0..=5.0f64).prop_filter("alpha > 1", |&a| a > 1.0),
                (0.2..=4.0f64).prop_filter("shape > 0.2", |&s| s > 0.2),
                (0.2..=4.0f64).prop_filter("shape > 0.2", |&s| s > 0.2),
            )
                .prop_map(|(alpha, shape_left, shape_right)| Sweep {
                    fuzziness: Fuzziness::Type2,
                    alpha,
                    shape_left,
                    shape_right,
                })
        }

        /// Any finite value: mostly moderate, sometimes of any magnitude.
        fn finite() -> impl Strategy<Value = f64> {
            prop_oneof![
                4 => -1e3..1e3f64,
                1 => prop::num::f64::NORMAL | prop::num::f64::SUBNORMAL | prop::num::f64::ZERO,
            ]
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn mask_has_the_values_length_and_keeps_something(
                values in prop::collection::vec(finite(), 0..40),
                method in prop::sample::select(METHODS.to_vec()),
                s in sweep(),
                bins in prop_oneof![Just(256usize), 3usize..300],
            ) {
                let keep = reject(&values, method, &s, bins);
                prop_assert_eq!(keep.len(), values.len());
                if !values.is_empty() {
                    prop_assert!(keep.iter().any(|&k| k), "{:?} kept nothing", method);
                }
                if method == Method::None {
                    prop_assert!(keep.iter().all(|&k| k));
                }
            }

            /// Integer-valued inputs and shifts only: with real-valued ones the property fails.
            /// Type1/Type2 bin `(v − lo)/(hi − lo)`, and `(v + c) − (lo + c)` is not `v − lo` in
            /// floating point, so a value on a bin edge changes bins (e.g. integers 0..=254 with
            /// min 0 and max 254, shifted by 905.0051229867096). Median's tolerance
            /// `1e-12 · max(|median|, 1)`, which absorbs the rounding of |v − median|, grows with
            /// the values' magnitude, so a value within it of the limit can flip under a real
            /// shift (`[0, 1e-10, 0]` shifted by 158.57: kept shifted, not unshifted). With these integers every
            /// difference is exact, and Median's tolerance (at most 1e-12 · 1e6) is far smaller
            /// than the least gap, 5e-5, between a |v − median| (a multiple of 0.5) and a limit
            /// 3 · 1.4826 · MAD (the MAD a multiple of 0.25, below 2500).
            #[test]
            fn kept_set_is_invariant_to_an_integer_shift(
                values in prop::collection::vec(
                    // a cluster and outliers, so that every method rejects something
                    prop_oneof![4 => -20i32..=20, 1 => -1000i32..=1000].prop_map(f64::from),
                    0..40,
                ),
                shift in (-1_000_000i32..=1_000_000).prop_map(f64::from),
                method in prop::sample::select(METHODS.to_vec()),
                s in sweep(),
            ) {
                let shifted: Vec<f64> = values.iter().map(|v| v + shift).collect();
                prop_assert_eq!(
                    reject(&values, method, &s, 256),
                    reject(&shifted, method, &s, 256),
                    "{:?} shifted by {}", method, shift
                );
            }
        }
    }
}
