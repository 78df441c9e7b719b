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

/// Flood-fills the 8-connected component of `start` over the pixels for which `inside` holds,
/// marking them in `seen` and returning them in visiting order.
fn flood(
    start: (usize, usize),
    seen: &mut Array2<bool>,
    inside: impl Fn(usize, usize) -> bool,
    stack: &mut Vec<(usize, usize)>,
) -> Vec<(usize, usize)> {
    let (h, w) = seen.dim();
    let mut pixels = Vec::new();
    seen[start] = true;
    stack.clear();
    stack.push(start);
    while let Some((y, x)) = stack.pop() {
        pixels.push((y, x));
        for (dy, dx) in NEIGHBOURS {
            let (Some(yy), Some(xx)) = (y.checked_add_signed(dy), x.checked_add_signed(dx)) else {
                continue;
            };
            if yy < h && xx < w && !seen[[yy, xx]] && inside(yy, xx) {
                seen[[yy, xx]] = true;
                stack.push((yy, xx));
            }
        }
    }
    pixels
}

/// Pixels that touch what the camera did not see: the frame's edge, or an invalid pixel
/// 8-connected to the frame's edge (the surround a motion brings into view empty). An object with
/// such a pixel is cut by the field of view, so its shape is not rigid from frame to frame.
pub fn unseen_margin(valid: &Array2<bool>) -> Array2<bool> {
    let (h, w) = valid.dim();
    let mut surround = Array2::from_elem((h, w), false);
    let mut stack = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let edge = y == 0 || x == 0 || y + 1 == h || x + 1 == w;
            if edge && !valid[[y, x]] && !surround[[y, x]] {
                flood((y, x), &mut surround, |yy, xx| !valid[[yy, xx]], &mut stack);
            }
        }
    }
    let mut near = Array2::from_elem((h, w), false);
    for y in 0..h {
        for x in 0..w {
            near[[y, x]] = y == 0
                || x == 0
                || y + 1 == h
                || x + 1 == w
                || (y - 1..=y + 1).any(|yy| (x - 1..=x + 1).any(|xx| surround[[yy, xx]]));
        }
    }
    near
}

/// A connected component of one band: (band, raster index of its first pixel, its pixels).
type Component = (usize, usize, Vec<(usize, usize)>);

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
    let band = Array2::from_shape_fn((h, w), |(y, x)| {
        if valid[[y, x]] {
            band_of(levels[[y, x]], thresholds)
        } else {
            0
        }
    });
    let margin = unseen_margin(valid);
    let mut seen = Array2::from_elem((h, w), false);
    let mut stack = Vec::new();
    let mut found: Vec<Component> = Vec::new();
    for y in 0..h {
        for x in 0..w {
            let b = band[[y, x]];
            if b == 0 || seen[[y, x]] {
                continue;
            }
            let pixels = flood((y, x), &mut seen, |yy, xx| band[[yy, xx]] == b, &mut stack);
            if pixels.len() >= min_area {
                found.push((b, y * w + x, pixels));
            }
        }
    }
    found.sort_by_key(|&(b, first, _)| (b, first));
    let mut labels = Array2::zeros((h, w));
    let objects = found
        .into_iter()
        .enumerate()
        .map(|(k, (b, _, pixels))| {
            let label = k as u32 + 1;
            let (mut sx, mut sy, mut sl) = (0u64, 0u64, 0u64);
            let mut bbox = [usize::MAX, usize::MAX, 0, 0];
            let mut complete = true;
            for &(y, x) in &pixels {
                labels[[y, x]] = label;
                sx += x as u64;
                sy += y as u64;
                sl += u64::from(levels[[y, x]]);
                bbox = [
                    bbox[0].min(y),
                    bbox[1].min(x),
                    bbox[2].max(y + 1),
                    bbox[3].max(x + 1),
                ];
                complete &= !margin[[y, x]];
            }
            let area = pixels.len();
            Object {
                label,
                band: b,
                area,
                centroid: [sx as f64 / area as f64, sy as f64 / area as f64],
                mean_level: sl as f64 / area as f64,
                bbox,
                complete,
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
}
