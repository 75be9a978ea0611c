//! A uniform grid over a map's centreline segments, for the one search that asks about every
//! segment at build time: the segments whose boxes meet a box (the overlap pairs of
//! [`super::LaneMap::build`]). Cheaper to build and to query than an R-tree for a question
//! asked once per segment; the answer is the same set the R-tree gives, since the caller keeps
//! the same box test (`AABB::intersects` of the segment's own box, closed on every side).
//!
//! Each segment is listed in every cell its box touches; a cell is found by the floor of the
//! offset over the side, which is monotone, so any box meeting a segment's box shares a cell
//! with it.

/// Segments by cell, row-major, as a CSR: `entries[offsets[c]..offsets[c + 1]]` are the
/// segments (global indices, ascending) whose boxes touch cell `c`.
pub struct SegmentGrid {
    origin: [f64; 2],
    side: f64,
    cols: usize,
    rows: usize,
    offsets: Vec<u32>,
    entries: Vec<u32>,
}

/// At most this many cells per segment (plus a few): the side grows where the map's extent
/// would ask for more (one Argoverse 1 city holds kilometres of sparse lanes).
const CELLS_PER_SEGMENT: f64 = 4.0;

impl SegmentGrid {
    /// The grid over segment boxes `boxes` (lower, upper corner; global index = position),
    /// its side at least `min_side` m and about the mean extent of a segment's box.
    pub fn new(boxes: &[([f64; 2], [f64; 2])], min_side: f64) -> SegmentGrid {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        let mut extent = 0.0;
        let mut finite = true;
        for (a, b) in boxes {
            finite &= a.iter().chain(b).all(|v| v.is_finite());
            for k in 0..2 {
                lo[k] = lo[k].min(a[k]);
                hi[k] = hi[k].max(b[k]);
            }
            extent += (b[0] - a[0]).max(b[1] - a[1]);
        }
        if boxes.is_empty() || !finite {
            // One cell holds everything (no extent to divide, or a box without one, NaN
            // included): still exact, the caller tests every box.
            return SegmentGrid {
                origin: [0.0; 2],
                side: f64::INFINITY,
                cols: 1,
                rows: 1,
                offsets: vec![0, boxes.len() as u32],
                entries: (0..boxes.len() as u32).collect(),
            };
        }
        let n = boxes.len() as f64;
        let area = (hi[0] - lo[0]).max(1.0) * (hi[1] - lo[1]).max(1.0);
        let side = (extent / n).max(min_side).max((area / (CELLS_PER_SEGMENT * n)).sqrt()).max(1e-3);
        let cols = (((hi[0] - lo[0]) / side).floor() as usize + 1).max(1);
        let rows = (((hi[1] - lo[1]) / side).floor() as usize + 1).max(1);
        let mut grid = SegmentGrid { origin: lo, side, cols, rows, offsets: vec![0; cols * rows + 1], entries: Vec::new() };
        for (a, b) in boxes {
            let (c0, c1, r0, r1) = grid.cells(*a, *b);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    grid.offsets[r * cols + c + 1] += 1;
                }
            }
        }
        for i in 1..grid.offsets.len() {
            grid.offsets[i] += grid.offsets[i - 1];
        }
        let mut next = grid.offsets.clone();
        grid.entries = vec![0; grid.offsets[cols * rows] as usize];
        for (g, (a, b)) in boxes.iter().enumerate() {
            let (c0, c1, r0, r1) = grid.cells(*a, *b);
            for r in r0..=r1 {
                for c in c0..=c1 {
                    let slot = &mut next[r * cols + c];
                    grid.entries[*slot as usize] = g as u32;
                    *slot += 1;
                }
            }
        }
        grid
    }

    /// The cells (first and last column, first and last row) that the box `lo`..`hi` touches,
    /// clamped to the grid.
    fn cells(&self, lo: [f64; 2], hi: [f64; 2]) -> (usize, usize, usize, usize) {
        let index = |v: f64, k: usize, count: usize| -> usize {
            let i = ((v - self.origin[k]) / self.side).floor();
            if i.is_nan() || i <= 0.0 { 0 } else { (i as usize).min(count - 1) }
        };
        (index(lo[0], 0, self.cols), index(hi[0], 0, self.cols), index(lo[1], 1, self.rows), index(hi[1], 1, self.rows))
    }

    /// Calls `f` once for each segment listed in a cell that the box `lo`..`hi` touches: a
    /// superset of the segments whose boxes meet it. `seen` (one slot per segment, any values
    /// but `stamp` at first) marks those already given for this `stamp`.
    pub fn candidates(&self, lo: [f64; 2], hi: [f64; 2], seen: &mut [u32], stamp: u32, mut f: impl FnMut(u32)) {
        let (c0, c1, r0, r1) = self.cells(lo, hi);
        for r in r0..=r1 {
            for c in c0..=c1 {
                let cell = r * self.cols + c;
                for &g in &self.entries[self.offsets[cell] as usize..self.offsets[cell + 1] as usize] {
                    if seen[g as usize] != stamp {
                        seen[g as usize] = stamp;
                        f(g);
                    }
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn meets(a: &([f64; 2], [f64; 2]), lo: [f64; 2], hi: [f64; 2]) -> bool {
        a.0[0] <= hi[0] && a.0[1] <= hi[1] && a.1[0] >= lo[0] && a.1[1] >= lo[1]
    }

    #[test]
    fn every_box_that_meets_the_query_is_a_candidate_once() {
        // A diagonal of short segments, a long one across, and one far away.
        let mut boxes: Vec<([f64; 2], [f64; 2])> =
            (0..50).map(|i| ([i as f64 * 2.0, i as f64], [i as f64 * 2.0 + 2.0, i as f64 + 1.0])).collect();
        boxes.push(([-5.0, 20.0], [120.0, 20.5]));
        boxes.push(([5000.0, -3000.0], [5001.0, -2999.0]));
        let grid = SegmentGrid::new(&boxes, 1.0);
        let mut seen = vec![u32::MAX; boxes.len()];
        for (q, (lo, hi)) in [
            ([10.0, 4.0], [13.0, 7.0]),
            ([-100.0, -100.0], [-50.0, -50.0]),
            ([0.0, 19.0], [200.0, 21.0]),
            ([4999.0, -3001.0], [5000.0, -2999.0]),
        ]
        .into_iter()
        .enumerate()
        {
            let mut got = Vec::new();
            grid.candidates(lo, hi, &mut seen, q as u32, |g| got.push(g));
            let mut unique = got.clone();
            unique.sort_unstable();
            unique.dedup();
            assert_eq!(unique.len(), got.len(), "each candidate once");
            for (g, b) in boxes.iter().enumerate() {
                if meets(b, lo, hi) {
                    assert!(got.contains(&(g as u32)), "query {q}: box {g} meets it");
                }
            }
        }
    }

    #[test]
    fn no_boxes_and_boxes_not_finite_are_one_cell() {
        let grid = SegmentGrid::new(&[], 1.0);
        grid.candidates([0.0; 2], [1.0; 2], &mut [], 0, |_| panic!("no segments"));
        let boxes = [([f64::NEG_INFINITY, 0.0], [0.0, 1.0]), ([0.0, 0.0], [1.0, 1.0])];
        let grid = SegmentGrid::new(&boxes, 1.0);
        let mut got = Vec::new();
        grid.candidates([0.5; 2], [0.6; 2], &mut [u32::MAX; 2], 0, |g| got.push(g));
        assert_eq!(got, vec![0, 1]);
        let boxes = [([f64::NAN, 0.0], [0.0, 1.0]), ([0.0, 0.0], [1.0, 1.0])];
        let grid = SegmentGrid::new(&boxes, 1.0);
        let mut got = Vec::new();
        grid.candidates([0.5; 2], [0.6; 2], &mut [u32::MAX; 2], 0, |g| got.push(g));
        assert_eq!(got, vec![0, 1]);
    }
}
