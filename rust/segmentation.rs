//! Stage 3, segmentation (section 2.2.3): the thresholds cut the levels into bands, the lowest band
//! is the background, and each 8-connected component of a higher band with at least `min_area`
//! pixels is an object. The number of objects follows from the maxima; nobody sets it.

use ndarray::Array2;

/// One segmented object.
#[derive(Clone, Debug, PartialEq)]
pub struct Object {
    /// Its value in the label image, from 1.
    pub label: u32,
    /// Its band: 1 is the farthest band above the background.
    pub band: usize,
    /// Pixels.
    pub area: usize,
    /// Mean pixel position (x, y).
    pub centroid: [f64; 2],
    /// Mean level.
    pub mean_level: f64,
    /// (min_row, min_col, max_row, max_col), half-open.
    pub bbox: [usize; 4],
    /// Wholly in view: no pixel of it touches the frame's edge or the unseen surround.
    pub complete: bool,
}

/// A segmented frame.
#[derive(Clone, Debug, PartialEq)]
pub struct Segmentation {
    /// 0 where there is no object, else the object's label.
    pub labels: Array2<u32>,
    pub objects: Vec<Object>,
}

/// Band of a level: the number of thresholds below it (a level equal to a threshold falls in the
/// lower band). Band 0 is the background.
pub fn band_of(level: u8, thresholds: &[usize]) -> usize {
    thresholds.partition_point(|&t| t < level as usize)
}

const NEIGHBOURS: [(isize, isize); 8] = [
    (-1, -1),
    (-1, 0),
    (-1, 1),
    (0, -1),
    (0, 1),
    (1, -1),
    (1, 0),
    (1, 1),
];

/// Flood-fills the 8-connected component of the raster index `start` over the pixels for which
/// `inside(y, x)` holds and `mark` is still 0, setting `mark` to `id`; calls `visit(y, x)` on each
/// pixel. `stack` is scratch space (raster indices; frames have fewer than 2^32 pixels).
fn flood(
    start: usize,
    id: u32,
    mark: &mut Array2<u32>,
    inside: impl Fn(usize, usize) -> bool,
    stack: &mut Vec<u32>,
    mut visit: impl FnMut(usize, usize),
) {
    let (h, w) = mark.dim();
    mark[[start / w, start % w]] = id;
    stack.clear();
    stack.push(start as u32);
    while let Some(p) = stack.pop() {
        let (y, x) = (p as usize / w, p as usize % w);
        visit(y, x);
        for (dy, dx) in NEIGHBOURS {
            let (Some(yy), Some(xx)) = (y.checked_add_signed(dy), x.checked_add_signed(dx)) else {
                continue;
            };
            if yy < h && xx < w && mark[[yy, xx]] == 0 && inside(yy, xx) {
                mark[[yy, xx]] = id;
                stack.push((yy * w + xx) as u32);
            }
        }
    }
}

/// Pixels that touch what the camera did not see: the frame's edge, or an invalid pixel
/// 8-connected to the frame's edge (the surround a motion brings into view empty). An object with
/// such a pixel is cut by the field of view, so its shape is not rigid from frame to frame.
pub fn unseen_margin(valid: &Array2<bool>) -> Array2<bool> {
    let (h, w) = valid.dim();
    let mut surround = Array2::<u32>::zeros((h, w));
    let mut stack = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let edge = y == 0 || x == 0 || y + 1 == h || x + 1 == w;
            if edge && !valid[[y, x]] && surround[[y, x]] == 0 {
                flood(
                    y * w + x,
                    1,
                    &mut surround,
                    |yy, xx| !valid[[yy, xx]],
                    &mut stack,
                    |_, _| {},
                );
            }
        }
    }
    // Dilate the surround by one pixel (3×3): a row pass, then a column pass.
    let mut across = Array2::from_elem((h, w), false);
    for y in 0..h {
        for x in 0..w {
            across[[y, x]] = (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| surround[[y, xx]] != 0);
        }
    }
    Array2::from_shape_fn((h, w), |(y, x)| {
        y == 0
            || x == 0
            || y + 1 == h
            || x + 1 == w
            || across[[y - 1, x]]
            || across[[y, x]]
            || across[[y + 1, x]]
    })
}

/// What one flood fill learns about its component.
struct Component {
    band: usize,
    first: usize,
    area: usize,
    sums: [u64; 3],
    bbox: [usize; 4],
    complete: bool,
}

/// Segments one frame's levels with the given thresholds.
///
/// Objects are numbered from 1 by band, then by the raster position of their first pixel.
pub fn segment(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    thresholds: &[usize],
    min_area: usize,
) -> Segmentation {
    let (h, w) = levels.dim();
    // Bands fit in u16: there are at most L − 2 thresholds.
    let band = Array2::from_shape_fn((h, w), |(y, x)| {
        if valid[[y, x]] {
            band_of(levels[[y, x]], thresholds) as u16
        } else {
            0
        }
    });
    let margin = unseen_margin(valid);
    // Component ids from 1, in order of their first pixel; 0 = not yet reached (or background).
    let mut component = Array2::<u32>::zeros((h, w));
    let mut stack = Vec::new();
    let mut found: Vec<Component> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let b = band[[y, x]];
            if b == 0 || component[[y, x]] != 0 {
                continue;
            }
            let mut c = Component {
                band: usize::from(b),
                first: y * w + x,
                area: 0,
                sums: [0; 3],
                bbox: [usize::MAX, usize::MAX, 0, 0],
                complete: true,
            };
            let id = found.len() as u32 + 1;
            flood(
                y * w + x,
                id,
                &mut component,
                |yy, xx| band[[yy, xx]] == b,
                &mut stack,
                |py, px| {
                    c.area += 1;
                    c.sums[0] += px as u64;
                    c.sums[1] += py as u64;
                    c.sums[2] += u64::from(levels[[py, px]]);
                    c.bbox = [
                        c.bbox[0].min(py),
                        c.bbox[1].min(px),
                        c.bbox[2].max(py + 1),
                        c.bbox[3].max(px + 1),
                    ];
                    c.complete &= !margin[[py, px]];
                },
            );
            found.push(c);
        }
    }
    let mut kept: Vec<usize> = (0..found.len())
        .filter(|&k| found[k].area >= min_area)
        .collect();
    kept.sort_by_key(|&k| (found[k].band, found[k].first));
    let mut label_of = vec![0u32; found.len() + 1];
    for (n, &k) in kept.iter().enumerate() {
        label_of[k + 1] = n as u32 + 1;
    }
    let labels = component.mapv(|id| label_of[id as usize]);
    let objects = kept
        .iter()
        .map(|&k| {
            let c = &found[k];
            let area = c.area as f64;
            Object {
                label: label_of[k + 1],
                band: c.band,
                area: c.area,
                centroid: [c.sums[0] as f64 / area, c.sums[1] as f64 / area],
                mean_level: c.sums[2] as f64 / area,
                bbox: c.bbox,
                complete: c.complete,
            }
        })
        .collect();
    Segmentation { labels, objects }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bands_put_thresholds_in_the_lower_band() {
        assert_eq!(band_of(10, &[10, 20]), 0);
        assert_eq!(band_of(11, &[10, 20]), 1);
        assert_eq!(band_of(21, &[10, 20]), 2);
    }

    #[test]
    fn components_are_8_connected_and_ordered() {
        // two diagonal pixels are one object; a separate square is another
        let mut l = Array2::from_elem((10, 10), 5u8);
        l[[2, 2]] = 100;
        l[[3, 3]] = 100;
        for y in 6..9 {
            for x in 1..4 {
                l[[y, x]] = 100;
            }
        }
        let v = Array2::from_elem((10, 10), true);
        let s = segment(&l, &v, &[50], 2);
        assert_eq!(s.objects.len(), 2);
        assert_eq!(s.objects[0].area, 2);
        assert_eq!(s.objects[0].bbox, [2, 2, 4, 4]);
        assert_eq!(s.objects[1].centroid, [2.0, 7.0]);
        assert_eq!(s.objects[1].mean_level, 100.0);
        assert!(s.objects[0].complete && s.objects[1].complete);
        assert_eq!(s.labels[[3, 3]], 1);
        assert_eq!(s.labels[[7, 2]], 2);
        // min_area drops the pair
        assert_eq!(segment(&l, &v, &[50], 3).objects.len(), 1);
    }

    #[test]
    fn objects_at_the_edge_or_by_the_unseen_surround_are_incomplete() {
        let mut l = Array2::from_elem((12, 12), 5u8);
        let mut v = Array2::from_elem((12, 12), true);
        for y in 0..3 {
            for x in 4..7 {
                l[[y, x]] = 100; // touches the top edge
            }
        }
        for x in 0..12 {
            v[[11, x]] = false; // the bottom row was not seen
        }
        for x in 4..7 {
            l[[10, x]] = 100; // touches the unseen row
        }
        for y in 5..7 {
            for x in 5..7 {
                l[[y, x]] = 100; // wholly inside
            }
        }
        let s = segment(&l, &v, &[50], 1);
        let complete: Vec<bool> = s.objects.iter().map(|o| o.complete).collect();
        assert_eq!(complete, vec![false, true, false]);
    }

    #[test]
    fn invalid_pixels_never_form_objects() {
        let l = Array2::from_elem((5, 5), 200u8);
        let v = Array2::from_elem((5, 5), false);
        assert!(segment(&l, &v, &[50], 1).objects.is_empty());
    }

    // ---------------------------------------------------------------- property tests

    mod proptests {
        use super::*;
        use proptest::prelude::*;

        /// A frame of up to 24 × 24 pixels whose levels take a few values, with random validity,
        /// and ascending thresholds drawn from a few values.
        fn frame() -> impl Strategy<Value = (Array2<u8>, Array2<bool>, Vec<usize>)> {
            (0usize..=24, 0usize..=24).prop_flat_map(|(h, w)| {
                let n = h * w;
                (
                    prop::collection::vec(prop::sample::select(vec![0u8, 20, 60, 61, 130, 255]), n)
                        .prop_map(move |v| Array2::from_shape_vec((h, w), v).unwrap()),
                    prop::collection::vec(prop::bool::weighted(0.85), n)
                        .prop_map(move |v| Array2::from_shape_vec((h, w), v).unwrap()),
                    prop::sample::subsequence(vec![0usize, 20, 60, 100, 200], 0..=5),
                )
            })
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(64))]

            #[test]
            fn objects_describe_their_labelled_pixels(
                (levels, valid, thresholds) in frame(),
                min_area in 0usize..6,
            ) {
                let s = segment(&levels, &valid, &thresholds, min_area);
                let (h, w) = levels.dim();
                prop_assert_eq!(s.labels.dim(), (h, w));
                for ((y, x), &l) in s.labels.indexed_iter() {
                    prop_assert!(l as usize <= s.objects.len(), "label {} at ({}, {})", l, y, x);
                    prop_assert!(l == 0 || valid[[y, x]], "invalid ({}, {}) has label {}", y, x, l);
                }
                let mut previous: Option<(usize, usize)> = None;
                for (k, o) in s.objects.iter().enumerate() {
                    prop_assert_eq!(o.label as usize, k + 1);
                    let pixels: Vec<(usize, usize)> = s
                        .labels
                        .indexed_iter()
                        .filter(|&(_, &l)| l == o.label)
                        .map(|(p, _)| p)
                        .collect();
                    prop_assert_eq!(o.area, pixels.len(), "object {}", o.label);
                    prop_assert!(o.area >= min_area && o.area >= 1);
                    let tight = [
                        pixels.iter().map(|p| p.0).min().unwrap(),
                        pixels.iter().map(|p| p.1).min().unwrap(),
                        pixels.iter().map(|p| p.0).max().unwrap() + 1,
                        pixels.iter().map(|p| p.1).max().unwrap() + 1,
                    ];
                    prop_assert_eq!(o.bbox, tight, "object {}", o.label);
                    let n = pixels.len() as f64;
                    let sx: usize = pixels.iter().map(|p| p.1).sum();
                    let sy: usize = pixels.iter().map(|p| p.0).sum();
                    let sl: u64 = pixels.iter().map(|&p| u64::from(levels[p])).sum();
                    prop_assert_eq!(o.centroid, [sx as f64 / n, sy as f64 / n]);
                    prop_assert_eq!(o.mean_level, sl as f64 / n);
                    for &p in &pixels {
                        prop_assert_eq!(band_of(levels[p], &thresholds), o.band);
                    }
                    prop_assert!(o.band >= 1);
                    let first = pixels.iter().map(|&(y, x)| y * w + x).min().unwrap();
                    if let Some(prev) = previous {
                        let this = (o.band, first);
                        prop_assert!(prev < this, "{:?} then {:?}", prev, this);
                    }
                    previous = Some((o.band, first));
                }
            }
        }
    }
}
