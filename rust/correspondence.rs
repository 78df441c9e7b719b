//! Stage 6, correspondence: both frames are banded with the previous frame's thresholds, so a
//! band means the same depth range in both; objects then match one-to-one within a band.

use crate::error::{at_least, check, fraction, Result};
use crate::segmentation::Object;

/// Stage 6's gates: which objects of the two frames may be the same (`EstimatorConfig`'s
/// `match_level_gap`, `match_area_ratio`, `match_distance`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Params {
    /// Objects match only if their mean levels differ by at most this many levels…
    pub level_gap: f64,
    /// … if min(area) / max(area) is at least this…
    pub area_ratio: f64,
    /// … and if their centroids are at most this fraction of the image diagonal apart.
    pub distance: f64,
}

impl Default for Params {
    fn default() -> Self {
        Params {
            level_gap: 12.0,
            area_ratio: 0.8,
            distance: 0.2,
        }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(
            at_least(self.level_gap, 0.0),
            "match_level_gap",
            ">= 0",
            self.level_gap,
        )?;
        check(
            fraction(self.area_ratio, false),
            "match_area_ratio",
            "in [0, 1]",
            self.area_ratio,
        )?;
        check(
            at_least(self.distance, 0.0),
            "match_distance",
            ">= 0",
            self.distance,
        )
    }
}

/// One-to-one matches `(index in prev, index in curr)` of complete objects (sorted by prev index):
/// same band, mean levels within `level_gap`, area ratio min/max at least `area_ratio`, centroids
/// within `distance` times the image `diagonal`. Greedy by centroid distance, then by index.
pub fn match_objects(
    prev: &[Object],
    curr: &[Object],
    params: &Params,
    diagonal: f64,
) -> Vec<(usize, usize)> {
    let mut matches = Vec::new();
    match_objects_into(
        prev,
        curr,
        params,
        diagonal,
        &mut matches,
        &mut Scratch::default(),
    );
    matches
}

/// Reusable buffers of [`match_objects_into`].
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    candidates: Vec<(f64, usize, usize)>,
    used_prev: Vec<bool>,
    used_curr: Vec<bool>,
}

/// [`match_objects`] into `matches`, reusing its buffer and `scratch`'s.
pub fn match_objects_into(
    prev: &[Object],
    curr: &[Object],
    params: &Params,
    diagonal: f64,
    matches: &mut Vec<(usize, usize)>,
    scratch: &mut Scratch,
) {
    let candidates = &mut scratch.candidates;
    candidates.clear();
    for (i, a) in prev.iter().enumerate() {
        for (j, b) in curr.iter().enumerate() {
            if !(a.complete && b.complete) || a.band != b.band {
                continue;
            }
            let dist = (a.centroid[0] - b.centroid[0]).hypot(a.centroid[1] - b.centroid[1]);
            let area_ok =
                a.area.min(b.area) as f64 >= params.area_ratio * a.area.max(b.area) as f64;
            if (a.mean_level - b.mean_level).abs() <= params.level_gap
                && area_ok
                && dist <= params.distance * diagonal
            {
                candidates.push((dist, i, j));
            }
        }
    }
    // (i, j) breaks every tie, so an unstable sort (which never allocates) gives the one order.
    candidates.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)).then(x.2.cmp(&y.2)));
    let (used_prev, used_curr) = (&mut scratch.used_prev, &mut scratch.used_curr);
    used_prev.clear();
    used_prev.resize(prev.len(), false);
    used_curr.clear();
    used_curr.resize(curr.len(), false);
    matches.clear();
    for &(_, i, j) in candidates.iter() {
        if !used_prev[i] && !used_curr[j] {
            used_prev[i] = true;
            used_curr[j] = true;
            matches.push((i, j));
        }
    }
    matches.sort_unstable();
}

#[cfg(test)]
mod tests {
    use super::*;

    fn obj(band: usize, area: usize, x: f64, level: f64, complete: bool) -> Object {
        Object {
            label: 1,
            band,
            area,
            centroid: [x, 0.0],
            mean_level: level,
            bbox: [0, 0, 1, 1],
            complete,
        }
    }

    #[test]
    fn gates_and_greedy_order() {
        let c = Params::default();
        let prev = [
            obj(1, 100, 10.0, 50.0, true),
            obj(1, 100, 20.0, 50.0, true),
            obj(2, 100, 0.0, 90.0, true),
        ];
        let curr = [
            obj(1, 100, 12.0, 50.0, true), // nearest to prev 0
            obj(1, 100, 21.0, 50.0, true), // nearest to prev 1
            obj(2, 40, 0.0, 90.0, true),   // area ratio 0.4 < 0.8
        ];
        assert_eq!(match_objects(&prev, &curr, &c, 100.0), vec![(0, 0), (1, 1)]);
        let far = [obj(1, 100, 40.0, 50.0, true)];
        assert!(match_objects(&prev[..1], &far, &c, 100.0).is_empty()); // 30 px > 0.2 · 100
        let other_level = [obj(1, 100, 10.0, 70.0, true)];
        assert!(match_objects(&prev[..1], &other_level, &c, 100.0).is_empty());
        let cut = [obj(1, 100, 10.0, 50.0, false)];
        assert!(match_objects(&prev[..1], &cut, &c, 100.0).is_empty());
    }
}
