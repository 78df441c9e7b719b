//! Stage 3, segmentation (section 2.2.3): the thresholds cut the levels into bands, the lowest band
//! is the background, and each 8-connected component of a higher band with at least `min_area`
//! pixels is an object. The number of objects follows from the maxima; nobody sets it.
//!
//! The components are found by run-based two-pass labelling: each row is cut into runs of one
//! band (or of invalid pixels), 8-connected runs of the same kind in consecutive rows are joined
//! by union-find, and each component's statistics are summed run by run. The invalid runs give
//! the unseen surround (invalid components touching the frame's edge) on the way.

use ndarray::Array2;

use crate::error::{check, Result};

/// Stage 3's parameters (`EstimatorConfig.min_area`).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Params {
    /// The smallest object, in pixels.
    pub min_area: usize,
}

impl Default for Params {
    fn default() -> Self {
        Params { min_area: 200 }
    }
}

impl Params {
    /// # Errors
    /// `Error::InvalidArgument` naming a bad field.
    pub fn validate(&self) -> Result<()> {
        check(self.min_area >= 1, "min_area", ">= 1", self.min_area)
    }
}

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
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Segmentation {
    /// 0 where there is no object, else the object's label.
    pub labels: Array2<u32>,
    pub objects: Vec<Object>,
}

impl Segmentation {
    /// Whether an object lies wholly in view: only such objects are matched and estimated from.
    pub fn any_complete(&self) -> bool {
        self.objects.iter().any(|o| o.complete)
    }
}

/// Band of a level: the number of thresholds below it (a level equal to a threshold falls in the
/// lower band). Band 0 is the background.
pub fn band_of(level: u8, thresholds: &[usize]) -> usize {
    thresholds.partition_point(|&t| t < level as usize)
}

/// A pixel's code in a row of codes: 0 is the (valid) background, all ones an invalid pixel, and
/// any other value the rank of the pixel's band among the bands of the 256 levels. Bytes when
/// there are at most 255 ranks, else u16 (256 levels have at most 256 bands).
trait Code: Copy + Eq + Default {
    const INVALID: Self;
    /// As a run's code (u16, with [`INVALID`] for an invalid pixel).
    fn wide(self) -> u16;
    /// The first index from `x` on whose code is not `c` (or the row's length).
    fn run_end(codes: &[Self], x: usize, c: Self) -> usize;
    /// This code's row buffer in `scratch`.
    fn row_buffer(scratch: &mut Codes) -> &mut Vec<Self>;
}

/// The reusable row buffers of the two code widths.
#[derive(Clone, Debug, Default)]
struct Codes {
    bytes: Vec<u8>,
    words: Vec<u16>,
}

impl Code for u8 {
    const INVALID: u8 = u8::MAX;
    fn wide(self) -> u16 {
        if self == u8::MAX {
            INVALID
        } else {
            u16::from(self)
        }
    }
    fn row_buffer(scratch: &mut Codes) -> &mut Vec<u8> {
        &mut scratch.bytes
    }
    fn run_end(codes: &[u8], mut x: usize, c: u8) -> usize {
        // Eight codes at a time: the first nonzero byte of their xor with c is the first other.
        let pattern = u64::from_le_bytes([c; 8]);
        while let Some(word) = codes.get(x..x + 8) {
            let other = u64::from_le_bytes(word.try_into().expect("8 bytes")) ^ pattern;
            if other != 0 {
                return x + (other.trailing_zeros() / 8) as usize;
            }
            x += 8;
        }
        x + codes[x..]
            .iter()
            .position(|&d| d != c)
            .unwrap_or(codes.len() - x)
    }
}

impl Code for u16 {
    const INVALID: u16 = u16::MAX;
    fn wide(self) -> u16 {
        self
    }
    fn row_buffer(scratch: &mut Codes) -> &mut Vec<u16> {
        &mut scratch.words
    }
    fn run_end(codes: &[u16], x: usize, c: u16) -> usize {
        x + codes[x..]
            .iter()
            .position(|&d| d != c)
            .unwrap_or(codes.len() - x)
    }
}

/// A run's code for invalid pixels.
const INVALID: u16 = u16::MAX;

/// One run: the pixels `start..end` of one row, all of one code (never 0).
#[derive(Clone, Copy, Debug)]
struct Run {
    start: u32,
    end: u32,
    code: u16,
}

/// Runs of a frame, row by row, and the union-find forest over them. Frames have fewer than 2^32
/// pixels, so run indices and columns fit in u32.
#[derive(Clone, Debug, Default)]
struct Runs {
    runs: Vec<Run>,
    /// Sum of the levels of each run (object runs only; 0 for invalid runs).
    level_sums: Vec<u64>,
    /// `rows[y]..rows[y + 1]` are the runs of row `y`.
    rows: Vec<u32>,
    /// Union-find parents; a parent always has a smaller index than its child, so the root of a
    /// component is its first run in raster order. After `components`, the component of each run.
    parent: Vec<u32>,
    /// (object run, invalid run) pairs that are 8-adjacent.
    touching: Vec<(u32, u32)>,
}

/// The sum of some levels: eight at a time as four 16-bit lanes of a u64 (1024 levels at most
/// between reductions, so that no lane overflows), then the rest one by one.
fn level_sum(levels: &[u8]) -> u64 {
    const LOW: u64 = 0x00ff_00ff_00ff_00ff;
    let mut total = 0;
    let mut blocks = levels.chunks_exact(1024);
    let lanes = |block: &[u8]| {
        let mut acc = 0u64;
        for word in block.chunks_exact(8) {
            let x = u64::from_le_bytes(word.try_into().expect("8 bytes"));
            acc += (x & LOW) + ((x >> 8) & LOW);
        }
        let acc = (acc & 0x0000_ffff_0000_ffff) + ((acc >> 16) & 0x0000_ffff_0000_ffff);
        (acc & 0xffff_ffff) + (acc >> 32)
    };
    for block in &mut blocks {
        total += lanes(block);
    }
    let rest = blocks.remainder();
    let tail = rest.chunks_exact(8).remainder();
    total
        + lanes(&rest[..rest.len() - tail.len()])
        + tail.iter().map(|&v| u64::from(v)).sum::<u64>()
}

fn find(parent: &mut [u32], mut i: u32) -> u32 {
    while parent[i as usize] != i {
        let p = parent[i as usize];
        // Path halving keeps every parent below its child.
        parent[i as usize] = parent[p as usize];
        i = p;
    }
    i
}

fn union(parent: &mut [u32], a: u32, b: u32) {
    let (ra, rb) = (find(parent, a), find(parent, b));
    if ra < rb {
        parent[rb as usize] = ra;
    } else if rb < ra {
        parent[ra as usize] = rb;
    }
}

impl Runs {
    /// Cuts the frame into runs and joins 8-connected runs of one code, into `self` (its buffers
    /// reused). `fill(y, codes)` writes row `y`'s codes; with `levels` (row-major, `w` a row),
    /// object runs sum their levels.
    fn build<T: Code>(
        &mut self,
        (h, w): (usize, usize),
        mut fill: impl FnMut(usize, &mut [T]),
        levels: Option<&[u8]>,
        codes: &mut Codes,
    ) {
        let r = self;
        for v in [&mut r.rows, &mut r.parent] {
            v.clear();
        }
        r.runs.clear();
        r.level_sums.clear();
        r.touching.clear();
        // A guess at the number of runs (a smooth depth frame has a few a row), to spare regrowing.
        let guess = (h * 16).min(h * w);
        r.runs.reserve(guess);
        r.level_sums.reserve(guess);
        r.parent.reserve(guess);
        r.rows.reserve(h + 1);
        r.rows.push(0);
        let codes = T::row_buffer(codes);
        codes.clear();
        codes.resize(w, T::default());
        for y in 0..h {
            fill(y, codes);
            let first = r.runs.len();
            let mut x = 0;
            while x < w {
                let c = codes[x];
                let start = x;
                x = T::run_end(codes, x + 1, c);
                if c == T::default() {
                    continue;
                }
                r.runs.push(Run {
                    start: start as u32,
                    end: x as u32,
                    code: c.wide(),
                });
                r.level_sums.push(match levels {
                    Some(l) if c != T::INVALID => level_sum(&l[y * w + start..y * w + x]),
                    _ => 0,
                });
            }
            let last = r.runs.len();
            r.parent.extend(first as u32..last as u32);
            if y > 0 {
                r.join(r.rows[y - 1] as usize, first, last);
            }
            // Same row: runs of different codes that abut.
            for j in first + 1..last {
                let (a, b) = (r.runs[j - 1], r.runs[j]);
                if a.end == b.start && (a.code == INVALID) != (b.code == INVALID) {
                    let (o, v) = if a.code == INVALID {
                        (j, j - 1)
                    } else {
                        (j - 1, j)
                    };
                    r.touching.push((o as u32, v as u32));
                }
            }
            r.rows.push(last as u32);
        }
    }

    /// Joins the runs `first..last` of a row with the runs `prev..first` of the row above.
    fn join(&mut self, prev: usize, first: usize, last: usize) {
        let (older, current) = self.runs.split_at(first);
        let above = &older[prev..];
        let parent = &mut self.parent;
        let mut k = 0;
        for (j, &b) in (first..).zip(&current[..last - first]) {
            // Runs above that end left of b's left neighbour touch neither b nor any later run.
            while above.get(k).is_some_and(|a| a.end < b.start) {
                k += 1;
            }
            // Every run from k on ends at or right of b.start − 1; those that start at or left of
            // b.end (b's right neighbour) are 8-adjacent to b.
            for (i, &a) in (prev + k..).zip(&above[k..]) {
                if a.start > b.end {
                    break;
                }
                if a.code == b.code {
                    if parent[j] == j as u32 {
                        // b's first link: hang it under a's root.
                        parent[j] = find(parent, i as u32);
                    } else {
                        union(parent, i as u32, j as u32);
                    }
                } else if (a.code == INVALID) != (b.code == INVALID) {
                    let (o, v) = if a.code == INVALID { (j, i) } else { (i, j) };
                    self.touching.push((o as u32, v as u32));
                }
            }
        }
    }

    /// Replaces each run's parent by its component's index (components numbered from 0 in
    /// raster order of their first run) and returns the number of components.
    fn components(&mut self) -> usize {
        let mut n = 0u32;
        for i in 0..self.parent.len() {
            let p = self.parent[i];
            // The parent p < i already holds its component's index.
            self.parent[i] = if p as usize == i {
                n += 1;
                n - 1
            } else {
                self.parent[p as usize]
            };
        }
        n as usize
    }

    /// The runs of row `y` with their indices.
    fn row(&self, y: usize) -> impl Iterator<Item = (usize, Run)> + '_ {
        let (a, b) = (self.rows[y] as usize, self.rows[y + 1] as usize);
        (a..b).zip(self.runs[a..b].iter().copied())
    }
}

/// Whether the run lies on the frame's edge.
fn on_edge(r: Run, y: usize, (h, w): (usize, usize)) -> bool {
    y == 0 || y + 1 == h || r.start == 0 || r.end as usize == w
}

/// Pixels that touch what the camera did not see: the frame's edge, or an invalid pixel
/// 8-connected to the frame's edge (the surround a motion brings into view empty). An object with
/// such a pixel is cut by the field of view, so its shape is not rigid from frame to frame.
pub fn unseen_margin(valid: &Array2<bool>) -> Array2<bool> {
    let (h, w) = valid.dim();
    let valid = valid.as_standard_layout();
    let v = valid.as_slice().expect("standard layout");
    let mut runs = Runs::default();
    runs.build::<u8>(
        (h, w),
        |y, codes| {
            for (c, &ok) in codes.iter_mut().zip(&v[y * w..(y + 1) * w]) {
                *c = u8::from(ok).wrapping_sub(1);
            }
        },
        None,
        &mut Codes::default(),
    );
    let n = runs.components();
    let mut surround = vec![false; n];
    for y in 0..h {
        for (i, r) in runs.row(y) {
            surround[runs.parent[i] as usize] |= on_edge(r, y, (h, w));
        }
    }
    let mut margin = Array2::from_elem((h, w), false);
    if h == 0 || w == 0 {
        return margin;
    }
    let m = margin.as_slice_mut().expect("standard layout");
    // Dilate the surround by one pixel (3×3), run by run.
    for y in 0..h {
        for (i, r) in runs.row(y) {
            if surround[runs.parent[i] as usize] {
                let (x0, x1) = (
                    (r.start as usize).saturating_sub(1),
                    (r.end as usize + 1).min(w),
                );
                for yy in y.saturating_sub(1)..(y + 2).min(h) {
                    m[yy * w + x0..yy * w + x1].fill(true);
                }
            }
        }
    }
    m[..w].fill(true);
    m[(h - 1) * w..].fill(true);
    for y in 0..h {
        m[y * w] = true;
        m[y * w + w - 1] = true;
    }
    margin
}

/// The codes of a row of pixels as the number of `steps` each level exceeds, or all ones where
/// invalid. `N` is fixed so that the loop vectorises; unused steps are 255, which no level exceeds.
fn step_codes<const N: usize>(codes: &mut [u8], levels: &[u8], valid: &[bool], steps: &[u8; N]) {
    for ((c, &lv), &ok) in codes.iter_mut().zip(levels).zip(valid) {
        let mut k = 0u8;
        for &t in steps {
            k += u8::from(lv > t);
        }
        *c = k | u8::from(ok).wrapping_sub(1);
    }
}

fn padded<const N: usize>(steps: &[u8]) -> [u8; N] {
    let mut p = [u8::MAX; N];
    p[..steps.len()].copy_from_slice(steps);
    p
}

/// What the runs of one component add up to.
#[derive(Clone, Debug)]
struct Component {
    code: u16,
    area: u64,
    /// Sums of x, y and level.
    sums: [u64; 3],
    bbox: [u32; 4],
    /// An object component touching the frame's edge or the surround; an invalid component
    /// touching the frame's edge (part of the surround).
    cut: bool,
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
    let mut out = Segmentation::default();
    segment_into(
        levels,
        valid,
        thresholds,
        min_area,
        &mut out,
        &mut Scratch::default(),
    );
    out
}

/// Reusable buffers of the segmentation: the runs and their union-find forest, the row codes,
/// the components.
#[derive(Clone, Debug, Default)]
pub struct Scratch {
    runs: Runs,
    codes: Codes,
    found: Vec<Component>,
    kept: Vec<u32>,
    label_of: Vec<u32>,
}

/// [`segment`] into `out`, reusing its label image and object list and `scratch`'s buffers:
/// once they have grown to the frame's needs, it allocates nothing.
pub fn segment_into(
    levels: &Array2<u8>,
    valid: &Array2<bool>,
    thresholds: &[usize],
    min_area: usize,
    out: &mut Segmentation,
    scratch: &mut Scratch,
) {
    let (h, w) = levels.dim();
    assert_eq!(valid.dim(), (h, w), "levels and valid differ in shape");
    let levels = levels.as_standard_layout();
    let valid = valid.as_standard_layout();
    let (l, v) = (
        levels.as_slice().expect("standard layout"),
        valid.as_slice().expect("standard layout"),
    );
    let row = |y: usize| (&l[y * w..(y + 1) * w], &v[y * w..(y + 1) * w]);
    // Codes are ranks of bands. Band 0, the background, is level 0's band and (as a count) the
    // lowest, so it has rank 0.
    let bands: [usize; 256] = std::array::from_fn(|k| band_of(k as u8, thresholds));
    let mut distinct = bands;
    distinct.sort_unstable();
    let mut n_distinct = 0;
    for k in 0..distinct.len() {
        if k == 0 || distinct[k] != distinct[n_distinct - 1] {
            distinct[n_distinct] = distinct[k];
            n_distinct += 1;
        }
    }
    let distinct = &distinct[..n_distinct];
    debug_assert_eq!(distinct[0], 0);
    let (runs, codes) = (&mut scratch.runs, &mut scratch.codes);
    if bands.windows(2).all(|p| p[0] <= p[1]) {
        // Ascending thresholds: the rank of a level's band is the number of steps below it (the
        // levels after which the band rises).
        let mut steps = [0u8; 255];
        let mut n_steps = 0;
        for t in 0..255u8 {
            if bands[usize::from(t)] < bands[usize::from(t) + 1] {
                steps[n_steps] = t;
                n_steps += 1;
            }
        }
        let steps = &steps[..n_steps];
        macro_rules! by_steps {
            ($n:literal) => {{
                let s = padded::<$n>(steps);
                runs.build::<u8>(
                    (h, w),
                    |y, codes| {
                        let (lr, vr) = row(y);
                        step_codes(codes, lr, vr, &s)
                    },
                    Some(l),
                    codes,
                )
            }};
        }
        match steps.len() {
            0..=4 => by_steps!(4),
            5..=8 => by_steps!(8),
            9..=16 => by_steps!(16),
            _ => by_table(&bands, distinct, (h, w), row, l, runs, codes),
        }
    } else {
        by_table(&bands, distinct, (h, w), row, l, runs, codes)
    };
    let n = runs.components();
    let found = &mut scratch.found;
    found.clear();
    found.resize(
        n,
        Component {
            code: 0,
            area: 0,
            sums: [0; 3],
            bbox: [u32::MAX, u32::MAX, 0, 0],
            cut: false,
        },
    );
    for y in 0..h {
        for (i, r) in runs.row(y) {
            let c = &mut found[runs.parent[i] as usize];
            c.code = r.code;
            c.cut |= on_edge(r, y, (h, w));
            if r.code == INVALID {
                continue;
            }
            let (s, e) = (u64::from(r.start), u64::from(r.end));
            let len = e - s;
            c.area += len;
            c.sums[0] += (s + e - 1) * len / 2;
            c.sums[1] += y as u64 * len;
            c.sums[2] += runs.level_sums[i];
            c.bbox = [
                c.bbox[0].min(y as u32),
                c.bbox[1].min(r.start),
                c.bbox[2].max(y as u32 + 1),
                c.bbox[3].max(r.end),
            ];
        }
    }
    for &(o, inv) in &runs.touching {
        if found[runs.parent[inv as usize] as usize].cut {
            found[runs.parent[o as usize] as usize].cut = true;
        }
    }
    // Components are already in raster order of their first pixel; sorted by band, then by that
    // order (the index breaks ties, so an unstable sort, which never allocates, gives the order).
    let kept = &mut scratch.kept;
    kept.clear();
    kept.extend((0..n as u32).filter(|&k| {
        let c = &found[k as usize];
        c.code != INVALID && c.area as usize >= min_area
    }));
    kept.sort_unstable_by_key(|&k| (found[k as usize].code, k));
    let label_of = &mut scratch.label_of;
    label_of.clear();
    label_of.resize(n, 0);
    for (m, &k) in kept.iter().enumerate() {
        label_of[k as usize] = m as u32 + 1;
    }
    // The label image, each pixel written once.
    crate::levels::reshape(&mut out.labels, (h, w), 0);
    let labels = out.labels.as_slice_mut().expect("standard layout");
    let mut at = 0;
    for y in 0..h {
        for (i, r) in runs.row(y) {
            let label = label_of[runs.parent[i] as usize];
            if r.code != INVALID && label != 0 {
                let (start, end) = (y * w + r.start as usize, y * w + r.end as usize);
                labels[at..start].fill(0);
                labels[start..end].fill(label);
                at = end;
            }
        }
        labels[at..(y + 1) * w].fill(0);
        at = (y + 1) * w;
    }
    out.objects.clear();
    out.objects.extend(kept.iter().map(|&k| {
        let c = &found[k as usize];
        let area = c.area as f64;
        Object {
            label: label_of[k as usize],
            band: distinct[usize::from(c.code)],
            area: c.area as usize,
            centroid: [c.sums[0] as f64 / area, c.sums[1] as f64 / area],
            mean_level: c.sums[2] as f64 / area,
            bbox: c.bbox.map(|b| b as usize),
            complete: !c.cut,
        }
    }));
}

/// Runs with codes looked up level by level (any thresholds); `distinct` are the bands of the 256
/// levels, ascending, so that a code is an index into it.
fn by_table<'a>(
    bands: &[usize; 256],
    distinct: &[usize],
    (h, w): (usize, usize),
    row: impl Fn(usize) -> (&'a [u8], &'a [bool]),
    l: &[u8],
    runs: &mut Runs,
    codes: &mut Codes,
) {
    let rank = |k: usize| distinct.binary_search(&bands[k]).expect("a band");
    if distinct.len() <= 255 {
        let lut: [u8; 256] = std::array::from_fn(|k| rank(k) as u8);
        runs.build::<u8>(
            (h, w),
            |y, codes| {
                let (lr, vr) = row(y);
                for ((c, &lv), &ok) in codes.iter_mut().zip(lr).zip(vr) {
                    // Branchless: or-ing all ones in marks an invalid pixel.
                    *c = lut[usize::from(lv)] | u8::from(ok).wrapping_sub(1);
                }
            },
            Some(l),
            codes,
        )
    } else {
        let lut: [u16; 256] = std::array::from_fn(|k| rank(k) as u16);
        runs.build::<u16>(
            (h, w),
            |y, codes| {
                let (lr, vr) = row(y);
                for ((c, &lv), &ok) in codes.iter_mut().zip(lr).zip(vr) {
                    *c = lut[usize::from(lv)] | u16::from(ok).wrapping_sub(1);
                }
            },
            Some(l),
            codes,
        )
    }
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

    // ---------------------------------------------------------------- the plain reference

    /// Segmentation by a pixel-by-pixel flood fill: a different algorithm from the run-based
    /// labelling, and an obviously correct one, which the labelling must match bit for bit.
    mod flood_fill {
        use super::super::{band_of, Object, Segmentation};
        use ndarray::Array2;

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
                    let (Some(yy), Some(xx)) = (y.checked_add_signed(dy), x.checked_add_signed(dx))
                    else {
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
                    across[[y, x]] =
                        (x.saturating_sub(1)..(x + 2).min(w)).any(|xx| surround[[y, xx]] != 0);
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
    }

    mod against_the_flood_fill {
        use super::*;
        use proptest::prelude::*;

        /// Frames up to 40 × 40 with levels from a few values or all 256, blobs of validity
        /// (so the surround is large and winding) or scattered invalid pixels, and thresholds
        /// that may be unsorted or repeated.
        fn frame() -> impl Strategy<Value = (Array2<u8>, Array2<bool>, Vec<usize>)> {
            (0usize..=40, 0usize..=40, any::<bool>(), 0.0f64..1.0).prop_flat_map(
                |(h, w, few, p_invalid)| {
                    let n = h * w;
                    let level = if few {
                        prop::sample::select(vec![0u8, 20, 60, 61, 130, 255]).boxed()
                    } else {
                        any::<u8>().boxed()
                    };
                    (
                        prop::collection::vec(level, n)
                            .prop_map(move |v| Array2::from_shape_vec((h, w), v).unwrap()),
                        prop::collection::vec(prop::bool::weighted(1.0 - p_invalid), n)
                            .prop_map(move |v| Array2::from_shape_vec((h, w), v).unwrap()),
                        prop_oneof![
                            prop::sample::subsequence(vec![0usize, 20, 60, 100, 200], 0..=5),
                            prop::collection::vec(0usize..300, 0..8),
                            // Sorted and many: every number of steps, and the table.
                            prop::collection::vec(0usize..260, 0..40).prop_map(|mut t| {
                                t.sort_unstable();
                                t
                            }),
                        ],
                    )
                },
            )
        }

        /// Smooth frames: runs of one level along a row and repeated rows, like a real scene.
        fn blocky() -> impl Strategy<Value = (Array2<u8>, Array2<bool>, Vec<usize>)> {
            (1usize..=48, 1usize..=48, 1usize..6, 1usize..6).prop_flat_map(|(h, w, by, bx)| {
                let (gh, gw) = (h.div_ceil(by), w.div_ceil(bx));
                (
                    prop::collection::vec(
                        prop::sample::select(vec![0u8, 40, 90, 140, 250]),
                        gh * gw,
                    ),
                    prop::collection::vec(prop::bool::weighted(0.8), gh * gw),
                    prop::sample::subsequence(vec![10usize, 50, 100, 200], 0..=4),
                )
                    .prop_map(move |(l, v, t)| {
                        let at = |y: usize, x: usize| (y / by) * gw + x / bx;
                        (
                            Array2::from_shape_fn((h, w), |(y, x)| l[at(y, x)]),
                            Array2::from_shape_fn((h, w), |(y, x)| v[at(y, x)]),
                            t,
                        )
                    })
            })
        }

        fn same(levels: &Array2<u8>, valid: &Array2<bool>, thresholds: &[usize], min_area: usize) {
            assert_eq!(unseen_margin(valid), flood_fill::unseen_margin(valid));
            assert_eq!(
                segment(levels, valid, thresholds, min_area),
                flood_fill::segment(levels, valid, thresholds, min_area)
            );
        }

        proptest! {
            #![proptest_config(ProptestConfig::with_cases(512))]

            #[test]
            fn segment_matches_the_flood_fill((levels, valid, thresholds) in frame(), min_area in 0usize..6) {
                same(&levels, &valid, &thresholds, min_area);
            }

            #[test]
            fn segment_matches_the_flood_fill_on_blocky_frames(
                (levels, valid, thresholds) in blocky(),
                min_area in 0usize..12,
            ) {
                same(&levels, &valid, &thresholds, min_area);
            }

            #[test]
            fn segment_matches_the_flood_fill_on_transposed_views(
                (levels, valid, thresholds) in frame(),
                min_area in 0usize..4,
            ) {
                // Not in standard layout: the transposes, made owned without copying.
                let (lt, vt) = (levels.reversed_axes(), valid.reversed_axes());
                prop_assert!(lt.dim().0 < 2 || lt.dim().1 < 2 || lt.as_slice().is_none());
                same(&lt, &vt, &thresholds, min_area);
            }
        }

        #[test]
        fn every_level_its_own_band() {
            // 256 distinct bands: the codes use every rank.
            let t: Vec<usize> = (0..255).collect();
            let levels = Array2::from_shape_fn((16, 16), |(y, x)| (y * 16 + x) as u8);
            let mut valid = Array2::from_elem((16, 16), true);
            valid[[0, 3]] = false;
            valid[[7, 7]] = false;
            same(&levels, &valid, &t, 0);
            same(&levels.t().to_owned(), &valid, &t, 1);
        }

        #[test]
        fn level_sums_of_any_length() {
            let levels: Vec<u8> = (0..70_000u32)
                .map(|k| (k.wrapping_mul(2_654_435_761) >> 24) as u8)
                .collect();
            for n in (0..40).chain([1023, 1024, 1025, 2047, 8191, 65_536, 65_537, 70_000]) {
                for start in [0, 1, 7] {
                    let s = &levels[start.min(n)..n];
                    assert_eq!(
                        level_sum(s),
                        s.iter().map(|&v| u64::from(v)).sum::<u64>(),
                        "{start}..{n}"
                    );
                }
            }
            assert_eq!(level_sum(&[255; 5000]), 255 * 5000);
        }

        #[test]
        fn wide_frames() {
            // Rows longer than a block of the level sum, with long runs and short ones.
            let (h, w) = (5, 2600);
            let levels = Array2::from_shape_fn((h, w), |(y, x)| match x {
                0..=1500 => 200,
                1501..=1600 => ((x * 31 + y * 17) % 256) as u8,
                _ => 90,
            });
            let valid = Array2::from_shape_fn((h, w), |(y, x)| !(x > 2000 && x < 2010 && y != 2));
            same(&levels, &valid, &[50, 150], 1);
            same(&levels, &valid, &[50, 150], 500);
        }

        #[test]
        fn degenerate_shapes() {
            for (h, w) in [(0, 0), (0, 5), (5, 0), (1, 1), (1, 7), (7, 1), (2, 2)] {
                let levels = Array2::from_shape_fn((h, w), |(y, x)| ((y * 7 + x * 3) * 37) as u8);
                for k in 0..4 {
                    let valid = Array2::from_shape_fn((h, w), |(y, x)| (y + x + k) % 3 != 0);
                    same(&levels, &valid, &[50, 120], 0);
                    same(&levels, &Array2::from_elem((h, w), false), &[50], 1);
                    same(&levels, &Array2::from_elem((h, w), true), &[], 1);
                }
            }
        }

        #[test]
        fn a_spiral_of_unseen_pixels_reaches_the_edge() {
            // A winding invalid path from the edge into the middle: the flood must follow it
            // through runs that join and part over many rows.
            let n = 31;
            let mut valid = Array2::from_elem((n, n), true);
            let (mut lo, mut hi) = (0usize, n - 1);
            while lo + 2 <= hi {
                for x in lo..=hi {
                    valid[[lo, x]] = false;
                }
                for y in lo..=hi {
                    valid[[y, hi]] = false;
                }
                for x in lo..=hi {
                    valid[[hi, x]] = false;
                }
                for y in lo + 2..=hi {
                    valid[[y, lo]] = false;
                }
                lo += 2;
                hi -= 2;
                if lo <= hi {
                    valid[[lo, lo - 1]] = false;
                }
            }
            let levels = Array2::from_shape_fn((n, n), |(y, x)| ((x * 13 + y * 7) % 200) as u8);
            same(&levels, &valid, &[60, 120], 0);
            same(&levels, &valid.mapv(|b| !b), &[60, 120], 0);
        }
    }
}
