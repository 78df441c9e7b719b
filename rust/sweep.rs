//! Stage 2, the fuzziness sweep (section 2.2): the histogram h(g), the LR membership function of
//! eq. (9) swept along the gray levels, the type-1 linear fuzziness of eq. (7) or the type-2
//! ultrafuzziness of eq. (8) at each position, and the interior local maxima that become thresholds.

use std::sync::{Arc, Mutex, PoisonError};

use ndarray::Array2;

use crate::error::{check, fraction, Result};
use crate::levels::L;
use crate::names::named;

/// The fuzziness measure of the sweep.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Fuzziness {
    /// Linear index of fuzziness, eq. (7).
    Type1,
    /// Ultrafuzziness, eq. (8), with the bounds of eq. (6).
    Type2,
}

named!(Fuzziness { "type2" => Fuzziness::Type2, "type1" => Fuzziness::Type1 });

/// Stage 2's parameters: the sweep's membership function and measure, and which of the curve's
/// maxima become thresholds (`EstimatorConfig`'s `fuzziness`, `alpha`, `shape_left`,
/// `shape_right`, `min_prominence`, `min_separation`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    pub sweep: Sweep,
    /// A maximum is a threshold only if its prominence is at least this fraction of the curve's
    /// maximum.
    pub min_prominence: f64,
    /// Thresholds closer than this many levels to a higher one are dropped.
    pub min_separation: usize,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            sweep: Sweep {
                fuzziness: Fuzziness::Type2,
                alpha: 2.0,
                shape_left: 1.0,
                shape_right: 1.0,
            },
            min_prominence: 0.0,
            min_separation: 1,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        self.sweep.validate()?;
        check(
            fraction(self.min_prominence, true),
            "min_prominence",
            "in [0, 1)",
            self.min_prominence,
        )?;
        check(
            self.min_separation >= 1,
            "min_separation",
            ">= 1",
            self.min_separation,
        )
    }
}

/// h(g): the count of valid pixels at each of the L levels.
///
/// Four partial histograms take turns, so that consecutive pixels of one level do not wait on
/// each other's increment, and validity is added as 0 or 1 rather than branched on.
pub fn histogram(levels: &Array2<u8>, valid: &Array2<bool>) -> [u64; L] {
    let (levels, valid) = (levels.as_standard_layout(), valid.as_standard_layout());
    let mut part = [[0u64; L]; 4];
    if let (Some(l), Some(v)) = (levels.as_slice(), valid.as_slice()) {
        let (lc, vc) = (l.chunks_exact(4), v.chunks_exact(4));
        for (&g, &ok) in lc.remainder().iter().zip(vc.remainder()) {
            part[0][usize::from(g)] += u64::from(ok);
        }
        for (g, ok) in lc.zip(vc) {
            for k in 0..4 {
                part[k][usize::from(g[k])] += u64::from(ok[k]);
            }
        }
    }
    std::array::from_fn(|g| part.iter().map(|p| p[g]).sum())
}

/// The parameters of the membership function and of the fuzziness measure.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sweep {
    /// Type-1 fuzziness, eq. (7), or type-2 ultrafuzziness, eq. (8).
    pub fuzziness: Fuzziness,
    /// The hedge of eq. (6): μ_upper = μ^(1/α), μ_lower = μ^α.
    pub alpha: f64,
    /// The exponent of L(g) in eq. (9).
    pub shape_left: f64,
    /// The exponent of R(g) in eq. (9).
    pub shape_right: f64,
}

impl Sweep {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            self.alpha.is_finite() && self.alpha > 1.0,
            "alpha",
            "> 1",
            self.alpha,
        )?;
        check(
            self.shape_left.is_finite() && self.shape_left > 0.0,
            "shape_left",
            "> 0",
            self.shape_left,
        )?;
        check(
            self.shape_right.is_finite() && self.shape_right > 0.0,
            "shape_right",
            "> 0",
            self.shape_right,
        )
    }

    /// The fuzziness contributed by one gray level of membership μ: min(μ, 1 − μ) for eq. (7),
    /// μ_upper − μ_lower for eq. (8). This is the only place the two kinds differ.
    fn measure(&self, mu: f64) -> f64 {
        match self.fuzziness {
            Fuzziness::Type1 => mu.min(1.0 - mu),
            // The paper's α = 2 as a square root and a square: the same values, without powf.
            Fuzziness::Type2 if self.alpha == 2.0 => mu.sqrt() - mu * mu,
            Fuzziness::Type2 => mu.powf(1.0 / self.alpha) - mu.powf(self.alpha),
        }
    }

    /// `base^exponent` for eq. (9)'s shape exponents, without powf for the linear default.
    fn shape(base: f64, exponent: f64) -> f64 {
        if exponent == 1.0 {
            base
        } else {
            base.powf(exponent)
        }
    }

    /// The sweep curve of a histogram: for every T with g_min < T < g_max (the lowest and highest
    /// occupied bins), the (ultra)fuzziness of the LR membership function of eq. (9) placed at T;
    /// NaN at every other T. The histogram may have any number of bins.
    pub fn curve(&self, hist: &[u64]) -> Vec<f64> {
        let mut curve = Vec::new();
        self.curve_into(hist, &mut curve, &mut Scratch::default());
        curve
    }

    /// [`Sweep::curve`] into `curve`, reusing its buffer and `scratch`'s.
    pub fn curve_into(&self, hist: &[u64], curve: &mut Vec<f64>, scratch: &mut Scratch) {
        match (
            hist.iter().position(|&h| h > 0),
            hist.iter().rposition(|&h| h > 0),
        ) {
            (Some(g_min), Some(g_max)) => self.curve_over_into(hist, g_min, g_max, curve, scratch),
            _ => {
                curve.clear();
                curve.resize(hist.len(), f64::NAN);
            }
        }
    }

    /// [`Sweep::curve`] with the membership function's ends g_min and g_max given (the outlier
    /// rejection puts them one bin beyond the data, so that no value has membership 0).
    ///
    /// The value at T is (2 / N) Σ h(g) · m(μ_T(g)) over the occupied g with g_min < g < g_max, in
    /// ascending g, where m is the measure of eq. (7) or (8) and μ_T(g) is eq. (9): L(g) = (a / b)
    /// with a = g − g_min, b = T − g_min for g ≤ T, R(g) with a = g_max − g, b = g_max − T above.
    /// m(μ) depends on (a, b) only, so it is read from a table made once per sweep and histogram
    /// length (`Terms`, up to 512 bins) instead of a division and a root per (T, g); and eight
    /// positions T are summed side by side, each in its own order, so that the additions do not
    /// wait on each other. Each value is the same, to the bit, as the plain double loop.
    pub fn curve_over(&self, hist: &[u64], g_min: usize, g_max: usize) -> Vec<f64> {
        let mut curve = Vec::new();
        self.curve_over_into(hist, g_min, g_max, &mut curve, &mut Scratch::default());
        curve
    }

    /// [`Sweep::curve_over`] into `curve`, reusing its buffer and `scratch`'s.
    pub fn curve_over_into(
        &self,
        hist: &[u64],
        g_min: usize,
        g_max: usize,
        curve: &mut Vec<f64>,
        scratch: &mut Scratch,
    ) {
        curve.clear();
        curve.resize(hist.len(), f64::NAN);
        let total: u128 = hist.iter().map(|&h| u128::from(h)).sum(); // u64 counts may sum past u64
        if total == 0 || g_max >= hist.len() || g_max <= g_min + 1 {
            return;
        }
        let scale = 2.0 / total as f64;
        let terms = (hist.len() <= Terms::MAX_LEN).then(|| scratch.terms_of(self, hist.len()));
        let occupied = &mut scratch.occupied;
        occupied.clear();
        occupied.extend(
            (g_min + 1..g_max)
                .filter(|&g| hist[g] > 0)
                .map(|g| (g, hist[g] as f64)),
        );
        let ends = (g_min, g_max);
        if let Some(terms) = terms {
            terms.sweep(curve, occupied, ends, scale);
        } else {
            sweep_positions(curve, occupied, ends, scale, |a, b, left| {
                self.term(a, b, left)
            });
        }
    }

    /// m(μ) for μ = (a / b) raised to eq. (9)'s left or right shape exponent.
    fn term(&self, a: usize, b: usize, left: bool) -> f64 {
        let exponent = if left {
            self.shape_left
        } else {
            self.shape_right
        };
        self.measure(Self::shape(a as f64 / b as f64, exponent))
    }
}

/// The body of [`Sweep::curve_over`]: `curve[T] = scale · Σ h · term(a, b, left)` over the
/// `occupied` (g, h) in ascending g, for every g_min < T < g_max, [`LANES`] positions T side by
/// side, each term from `term` (the direct formula, for histograms too long for [`Terms`]).
fn sweep_positions(
    curve: &mut [f64],
    occupied: &[(usize, f64)],
    (g_min, g_max): (usize, usize),
    scale: f64,
    term: impl Fn(usize, usize, bool) -> f64,
) {
    for first in (g_min + 1..g_max).step_by(LANES) {
        let ts = first..(first + LANES).min(g_max);
        let mut sum = [0.0; LANES];
        for &(g, h) in occupied {
            for (s, t) in sum.iter_mut().zip(ts.clone()) {
                *s += h * if g <= t {
                    term(g - g_min, t - g_min, true) // eq. (9), L(g)
                } else {
                    term(g_max - g, g_max - t, false) // eq. (9), R(g)
                };
            }
        }
        for (s, t) in sum.iter().zip(ts) {
            curve[t] = scale * s;
        }
    }
}

/// [`Sweep::term`] for every 0 ≤ a ≤ b < n, both shapes, laid out so that the terms of
/// [`LANES`] consecutive positions T at one level g are consecutive: `left[a · stride + b]` and
/// `right[a · stride + (n − 1 − b)]` (the right-hand b falls as T rises), with `stride = n +`
/// [`LANES`] so that a block of positions may run past the last; the places of no (a, b) hold 0.
struct Terms {
    n: usize,
    left: Vec<f64>,
    right: Vec<f64>,
}

impl std::fmt::Debug for Terms {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Terms")
            .field("n", &self.n)
            .finish_non_exhaustive()
    }
}

/// Positions T of the sweep summed side by side.
const LANES: usize = 8;

impl Terms {
    /// The longest histogram with a table (2 × 2.1 MB at 512); longer ones compute each term.
    const MAX_LEN: usize = 512;

    fn new(sweep: &Sweep, n: usize) -> Terms {
        let stride = n + LANES;
        let mut terms = Terms {
            n,
            left: vec![0.0; n * stride],
            right: vec![0.0; n * stride],
        };
        for b in 0..n {
            for a in 0..=b {
                terms.left[a * stride + b] = sweep.term(a, b, true);
                terms.right[a * stride + (n - 1 - b)] = sweep.term(a, b, false);
            }
        }
        terms
    }

    /// [`sweep_positions`] with this table's terms, for a histogram of `n` bins: for each block
    /// of positions, each occupied level reads its [`LANES`] left and right terms as two runs and
    /// takes the left one where g ≤ T. Compiled for AVX2 too, where the CPU has it.
    fn sweep(
        &self,
        curve: &mut [f64],
        occupied: &[(usize, f64)],
        ends: (usize, usize),
        scale: f64,
    ) {
        let terms = self;
        crate::avx2::twice!([] (
            terms: &Terms,
            curve: &mut [f64],
            occupied: &[(usize, f64)],
            ends: (usize, usize),
            scale: f64,
        ) {
            terms.sweep_plain(curve, occupied, ends, scale)
        })
    }

    /// [`Terms::sweep`], inlined into each build of it.
    #[inline(always)]
    fn sweep_plain(
        &self,
        curve: &mut [f64],
        occupied: &[(usize, f64)],
        (g_min, g_max): (usize, usize),
        scale: f64,
    ) {
        let (n, stride) = (self.n, self.n + LANES);
        debug_assert!(g_max < n);
        for first in (g_min + 1..g_max).step_by(LANES) {
            // Lane k is position T = first + k: b = T − g_min on the left, g_max − T on the
            // right, whose column n − 1 − b rises with T.
            let (left, right) = (first - g_min, n - 1 - g_max + first);
            let l = |g: usize| &self.left[(g - g_min) * stride + left..][..LANES];
            let r = |g: usize| &self.right[(g_max - g) * stride + right..][..LANES];
            // eq. (9): L(g) for g ≤ T, R(g) above. The levels up to `first` are left of every
            // lane's T, those from `first + LANES` on right of every one, and each lane adds its
            // terms in ascending g.
            let (below, above) = (
                occupied.partition_point(|&(g, _)| g <= first),
                occupied.partition_point(|&(g, _)| g < first + LANES),
            );
            let mut sum = [0.0; LANES];
            for &(g, h) in &occupied[..below] {
                sum.iter_mut().zip(l(g)).for_each(|(s, &t)| *s += h * t);
            }
            for &(g, h) in &occupied[below..above] {
                for (k, s) in sum.iter_mut().enumerate() {
                    *s += h * if g <= first + k { l(g)[k] } else { r(g)[k] };
                }
            }
            for &(g, h) in &occupied[above..] {
                sum.iter_mut().zip(r(g)).for_each(|(s, &t)| *s += h * t);
            }
            for (s, c) in sum.iter().zip(&mut curve[first..g_max]) {
                *c = scale * s;
            }
        }
    }

    /// The table of `sweep` for histograms of `n` bins, made on first use and kept (the last
    /// few sweeps are kept: one estimator uses one or two).
    fn of(sweep: &Sweep, n: usize) -> Arc<Terms> {
        static CACHE: Mutex<Vec<(TermsKey, Arc<Terms>)>> = Mutex::new(Vec::new());
        let key = terms_key(sweep, n);
        let mut cache = CACHE.lock().unwrap_or_else(PoisonError::into_inner);
        if let Some((_, terms)) = cache.iter().find(|(k, _)| *k == key) {
            return Arc::clone(terms);
        }
        let terms = Arc::new(Terms::new(sweep, n));
        if cache.len() == 8 {
            cache.remove(0);
        }
        cache.push((key, Arc::clone(&terms)));
        terms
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
    let mut maxima = Vec::new();
    local_maxima_into(
        curve,
        min_prominence,
        min_separation,
        &mut maxima,
        &mut Scratch::default(),
    );
    maxima
}

/// [`local_maxima`] into `maxima`, reusing its buffer and `scratch`'s.
pub fn local_maxima_into(
    curve: &[f64],
    min_prominence: f64,
    min_separation: usize,
    maxima: &mut Vec<usize>,
    scratch: &mut Scratch,
) {
    maxima.clear();
    let (Some(start), Some(end)) = (
        curve.iter().position(|c| c.is_finite()),
        curve.iter().rposition(|c| c.is_finite()),
    ) else {
        return;
    };
    if end < start + 2 {
        return;
    }
    let c = curve;
    let top = c[start..=end]
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    let tol = 1e-12 * top.abs().max(1e-300);
    let peaks = &mut scratch.peaks;
    peaks.clear();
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
    peaks.retain(|&p| {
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
    });
    // Highest first, the lower position on ties: no two peaks compare equal, so an unstable sort
    // (which never allocates) gives the one order.
    peaks.sort_unstable_by(|&a, &b| c[b].total_cmp(&c[a]).then(a.cmp(&b)));
    for &p in peaks.iter() {
        if maxima.iter().all(|&q| p.abs_diff(q) >= min_separation) {
            maxima.push(p);
        }
    }
    maxima.sort_unstable();
}

/// What a table of terms is for: the sweep's measure and exponents (as bits) and the bins.
type TermsKey = (u8, [u64; 3], usize);

fn terms_key(sweep: &Sweep, n: usize) -> TermsKey {
    (
        sweep.fuzziness as u8,
        [sweep.alpha, sweep.shape_left, sweep.shape_right].map(f64::to_bits),
        n,
    )
}

/// Reusable buffers of the sweep and its maxima, and the last table of terms it used (so that a
/// estimator keeps its own even when other sweeps have pushed it out of the shared cache).
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    occupied: Vec<(usize, f64)>,
    peaks: Vec<usize>,
    terms: Option<(TermsKey, Arc<Terms>)>,
}

impl Scratch {
    /// The table of `sweep` for `n` bins: this scratch's own if it is that one, else the shared
    /// cache's (which this scratch then keeps).
    fn terms_of(&mut self, sweep: &Sweep, n: usize) -> Arc<Terms> {
        let key = terms_key(sweep, n);
        match &self.terms {
            Some((k, terms)) if *k == key => Arc::clone(terms),
            _ => {
                let terms = Terms::of(sweep, n);
                self.terms = Some((key, Arc::clone(&terms)));
                terms
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use ndarray::Array2;

    const T2: Sweep = Sweep {
        fuzziness: Fuzziness::Type2,
        alpha: 2.0,
        shape_left: 1.0,
        shape_right: 1.0,
    };
    const T1: Sweep = Sweep {
        fuzziness: Fuzziness::Type1,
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

    /// The sweep as the plain double loop over (T, g), one division and one measure per term.
    #[allow(clippy::needless_range_loop)] // written as the sum reads
    fn plain_curve(s: &Sweep, hist: &[u64], g_min: usize, g_max: usize) -> Vec<f64> {
        let mut curve = vec![f64::NAN; hist.len()];
        let total: u128 = hist.iter().map(|&h| u128::from(h)).sum();
        let scale = 2.0 / total as f64;
        for t in g_min + 1..g_max {
            let mut sum = 0.0;
            for g in g_min + 1..g_max {
                if hist[g] == 0 {
                    continue;
                }
                let mu = if g <= t {
                    Sweep::shape((g - g_min) as f64 / (t - g_min) as f64, s.shape_left)
                } else {
                    Sweep::shape((g_max - g) as f64 / (g_max - t) as f64, s.shape_right)
                };
                sum += hist[g] as f64 * s.measure(mu);
            }
            curve[t] = scale * sum;
        }
        curve
    }

    #[test]
    fn the_tabled_sweep_is_the_plain_double_loop_to_the_bit() {
        let mut state = 11u64;
        let mut next = move || {
            state = state
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1);
            state >> 33
        };
        let shapes = [(1.0, 1.0), (2.0, 0.5), (0.7, 3.0)];
        for (n, (sl, sr), alpha) in [
            (256, shapes[0], 2.0),
            (256, shapes[1], 1.5),
            (40, shapes[2], 3.0),
            (1500, shapes[0], 2.0),
        ] {
            for fuzziness in [Fuzziness::Type1, Fuzziness::Type2] {
                let s = Sweep {
                    fuzziness,
                    alpha,
                    shape_left: sl,
                    shape_right: sr,
                };
                // Sparse histograms, with empty bins inside the range.
                let hist: Vec<u64> = (0..n)
                    .map(|_| if next() % 3 == 0 { 0 } else { next() % 1000 })
                    .collect();
                // Inside the histogram, and over the whole of it.
                for (g_min, g_max) in [(n / 10, n - 1 - n / 20), (0, n - 1)] {
                    let (got, want) = (
                        s.curve_over(&hist, g_min, g_max),
                        plain_curve(&s, &hist, g_min, g_max),
                    );
                    for (t, (x, y)) in got.iter().zip(&want).enumerate() {
                        assert!(
                            x.to_bits() == y.to_bits(),
                            "{fuzziness:?} n={n} {g_min}..{g_max} T={t}: {x} vs {y}"
                        );
                    }
                }
            }
        }
    }

    #[test]
    fn histogram_counts_the_valid_pixels_of_each_level() {
        let mut state = 5u32;
        for (h, w) in [(1, 1), (3, 5), (17, 31), (64, 64)] {
            let mut next = || {
                state = state.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                state >> 24
            };
            let levels = Array2::from_shape_fn((h, w), |_| (next() % 7) as u8 * 40);
            let valid = Array2::from_shape_fn((h, w), |_| next() % 4 != 0);
            let mut want = [0u64; L];
            for (&g, &ok) in levels.iter().zip(&valid) {
                want[g as usize] += u64::from(ok);
            }
            assert_eq!(histogram(&levels, &valid), want, "{h}×{w}");
            // A transposed (non-standard) view counts the same.
            let t = histogram(&levels.t().to_owned(), &valid.t().to_owned());
            assert_eq!(t, want);
        }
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

    // ---------------------------------------------------------------- property tests

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        /// A sparse histogram of 0..=64 bins (many empty bins, so g_min and g_max vary).
        fn histogram() -> impl Strategy<Value = Vec<u64>> {
            prop::collection::vec(prop_oneof![3 => Just(0u64), 2 => 1u64..1000], 0..=64)
        }

        fn sweep() -> impl Strategy<Value = Sweep> {
            (
                prop::sample::select(vec![Fuzziness::Type1, Fuzziness::Type2]),
                (1.0..=5.0f64).prop_filter("alpha > 1", |&a| a > 1.0),
                (0.2..=4.0f64).prop_filter("shape > 0.2", |&s| s > 0.2),
                (0.2..=4.0f64).prop_filter("shape > 0.2", |&s| s > 0.2),
            )
                .prop_map(|(fuzziness, alpha, shape_left, shape_right)| Sweep {
                    fuzziness,
                    alpha,
                    shape_left,
                    shape_right,
                })
        }

        /// Curves with plateaus (small integers), NaN, ±∞ and ordinary values.
        fn wild_curve() -> impl Strategy<Value = Vec<f64>> {
            prop::collection::vec(
                prop_oneof![
                    6 => -10.0..10.0f64,
                    3 => (0i32..4).prop_map(f64::from),
                    1 => Just(f64::NAN),
                    1 => Just(f64::INFINITY),
                    1 => Just(f64::NEG_INFINITY),
                    1 => any::<f64>(),
                ],
                0..40,
            )
        }

        /// The properties every `local_maxima` result has.
        fn check_maxima(
            c: &[f64],
            maxima: &[usize],
            min_separation: usize,
        ) -> std::result::Result<(), TestCaseError> {
            if maxima.is_empty() {
                return Ok(());
            }
            let start = c.iter().position(|v| v.is_finite()).unwrap();
            let end = c.iter().rposition(|v| v.is_finite()).unwrap();
            let top = c[start..=end]
                .iter()
                .copied()
                .fold(f64::NEG_INFINITY, f64::max);
            // "values within 1e-12 · max count as equal"
            let tol = 1e-12 * top.abs().max(1e-300);
            for pair in maxima.windows(2) {
                prop_assert!(pair[0] < pair[1], "not ascending: {:?}", maxima);
                prop_assert!(
                    pair[1] - pair[0] >= min_separation,
                    "{:?} closer than {}",
                    maxima,
                    min_separation
                );
            }
            for &p in maxima {
                prop_assert!(start < p && p < end, "{} outside ({}, {})", p, start, end);
                prop_assert!(c[p].is_finite(), "maximum {} at a non-finite value", p);
                prop_assert!(
                    c[p - 1] - c[p] <= tol && c[p + 1] - c[p] <= tol,
                    "{} is below a neighbour: {:?}",
                    p,
                    &c[p - 1..=p + 1]
                );
            }
            Ok(())
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn curve_is_invariant_to_scaling_the_histogram(
                h in histogram(),
                s in sweep(),
                k in 1u64..=50,
            ) {
                let hk: Vec<u64> = h.iter().map(|v| v * k).collect();
                let (a, b) = (s.curve(&h), s.curve(&hk));
                prop_assert_eq!(a.len(), b.len());
                for (t, (x, y)) in a.iter().zip(&b).enumerate() {
                    prop_assert!(
                        (x.is_nan() && y.is_nan()) || (x - y).abs() <= 1e-12 * x.abs().max(y.abs()),
                        "T = {}: {} vs {} (×{})", t, x, y, k
                    );
                }
            }

            #[test]
            fn curve_is_nan_outside_and_finite_non_negative_inside(h in histogram(), s in sweep()) {
                let c = s.curve(&h);
                prop_assert_eq!(c.len(), h.len());
                let g_min = h.iter().position(|&v| v > 0);
                let g_max = h.iter().rposition(|&v| v > 0);
                for (t, &v) in c.iter().enumerate() {
                    match (g_min, g_max) {
                        (Some(lo), Some(hi)) if lo < t && t < hi => {
                            prop_assert!(v.is_finite() && v >= 0.0, "T = {}: {}", t, v)
                        }
                        _ => prop_assert!(v.is_nan(), "T = {}: {} outside the sweep", t, v),
                    }
                }
            }

            #[test]
            fn maxima_of_sweep_curves_are_interior_separated_peaks(
                h in histogram(),
                s in sweep(),
                min_prominence in 0.0..1.0f64,
                min_separation in 1usize..6,
            ) {
                let c = s.curve(&h);
                let m = local_maxima(&c, min_prominence, min_separation);
                check_maxima(&c, &m, min_separation)?;
            }

            #[test]
            fn maxima_of_arbitrary_curves_never_panic(
                c in wild_curve(),
                min_prominence in prop_oneof![4 => 0.0..1.0f64, 1 => any::<f64>()],
                min_separation in 0usize..6,
            ) {
                let m = local_maxima(&c, min_prominence, min_separation);
                check_maxima(&c, &m, min_separation)?;
            }
        }
    }
}
