//! The 16 lane-vector relations of docs/reference.md §3 / paper Table 1, as edge lists of vector indices.
//!
//! An edge (u, v) reads "v is related to u": in `pre_k`, v lies exactly k steps upstream of u;
//! in `suc_k`, k steps downstream; in `left` / `right`, v is u's left / right vector. `merge`
//! and `overlap` are symmetric and list both directions. Every list is sorted by (u, v).

use super::LaneVector;
use crate::config::AdjacencyConfig;
use crate::map::LaneMap;
use crate::util::geometry::{dist2, heading_difference};

/// The number of k-hop relations in each direction.
pub const MAX_HOPS: usize = 6;

/// Relation names in storage order (also the order of the model's edge inputs).
pub const RELATION_NAMES: [&str; 16] = [
    "pre_1", "pre_2", "pre_3", "pre_4", "pre_5", "pre_6", "suc_1", "suc_2", "suc_3", "suc_4", "suc_5", "suc_6", "left", "right", "merge",
    "overlap",
];

pub const LEFT: usize = 12;
pub const RIGHT: usize = 13;
pub const MERGE: usize = 14;
pub const OVERLAP: usize = 15;

pub type Edge = [u32; 2];

/// Edge lists, indexed as [`RELATION_NAMES`].
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Relations {
    pub edges: [Vec<Edge>; 16],
}

impl Relations {
    /// `pre_k`, k in 1..=6.
    pub fn pre(&self, k: usize) -> &[Edge] {
        &self.edges[k - 1]
    }
    /// `suc_k`, k in 1..=6.
    pub fn suc(&self, k: usize) -> &[Edge] {
        &self.edges[MAX_HOPS + k - 1]
    }
    pub fn left(&self) -> &[Edge] {
        &self.edges[LEFT]
    }
    pub fn right(&self) -> &[Edge] {
        &self.edges[RIGHT]
    }
    pub fn merge(&self) -> &[Edge] {
        &self.edges[MERGE]
    }
    pub fn overlap(&self) -> &[Edge] {
        &self.edges[OVERLAP]
    }
}

/// Adjacency lists in compressed-row form: the neighbours of `u` are `targets[offsets[u]..offsets[u + 1]]`, ascending.
#[derive(Debug, Clone, Default)]
pub(crate) struct Csr {
    offsets: Vec<u32>,
    targets: Vec<u32>,
}

impl Csr {
    pub(crate) fn neighbors(&self, u: u32) -> &[u32] {
        &self.targets[self.offsets[u as usize] as usize..self.offsets[u as usize + 1] as usize]
    }
    pub(crate) fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    fn push_row(&mut self, from: usize) {
        let row = &mut self.targets[from..];
        if row.len() > 1 {
            row.sort_unstable();
            let mut w = 1;
            for r in 1..row.len() {
                if row[r] != row[w - 1] {
                    row[w] = row[r];
                    w += 1;
                }
            }
            self.targets.truncate(from + w);
        }
        self.offsets.push(self.targets.len() as u32);
    }
}

/// One-step upstream (`up`) and downstream (`down`) neighbours of each vector of the scene.
pub(crate) struct StepGraph {
    pub(crate) up: Csr,
    pub(crate) down: Csr,
}

/// Where each scene lane's vectors start; scene lanes are `lanes` (map lane indices, ascending).
struct LaneLayout<'a> {
    lanes: &'a [u32],
    start: Vec<u32>,
    /// Scene lane of each map lane (u32::MAX: not in the scene): a direct lookup, as the
    /// overlap pass asks it for every candidate pair.
    scene_index: Vec<u32>,
}

impl LaneLayout<'_> {
    fn scene_lane(&self, map_lane: u32) -> Option<usize> {
        match self.scene_index.get(map_lane as usize) {
            Some(&j) if j != u32::MAX => Some(j as usize),
            _ => None,
        }
    }
    fn first(&self, j: usize) -> u32 {
        self.start[j]
    }
    fn last(&self, j: usize) -> u32 {
        self.start[j + 1] - 1
    }
}

fn layout<'a>(map: &LaneMap, lanes: &'a [u32]) -> LaneLayout<'a> {
    let mut start = Vec::with_capacity(lanes.len() + 1);
    let mut scene_index = vec![u32::MAX; map.lanes.len()];
    let mut n = 0u32;
    start.push(0);
    for (j, &li) in lanes.iter().enumerate() {
        n += map.lanes[li as usize].num_segments() as u32;
        start.push(n);
        scene_index[li as usize] = j as u32;
    }
    LaneLayout { lanes, start, scene_index }
}

/// The 1-step relation: the previous / next vector of the lane, or across a lane boundary the
/// last vector of each predecessor lane / first vector of each successor lane in the scene.
fn step_graph(map: &LaneMap, lay: &LaneLayout) -> StepGraph {
    let lanes = lay.lanes;
    let n = *lay.start.last().unwrap_or(&0) as usize;
    let mut up = Csr { offsets: Vec::with_capacity(n + 1), targets: Vec::with_capacity(n + 8) };
    let mut down = Csr { offsets: Vec::with_capacity(n + 1), targets: Vec::with_capacity(n + 8) };
    up.offsets.push(0);
    down.offsets.push(0);
    for (j, &li) in lanes.iter().enumerate() {
        let (first, last) = (lay.first(j), lay.last(j));
        for u in first..=last {
            let from = up.targets.len();
            if u > first {
                up.targets.push(u - 1);
            } else {
                up.targets.extend(map.predecessors(li).iter().filter_map(|&p| lay.scene_lane(p)).map(|pj| lay.last(pj)));
            }
            up.push_row(from);
            let from = down.targets.len();
            if u < last {
                down.targets.push(u + 1);
            } else {
                down.targets.extend(map.successors(li).iter().filter_map(|&s| lay.scene_lane(s)).map(|sj| lay.first(sj)));
            }
            down.push_row(from);
        }
    }
    StepGraph { up, down }
}

/// The vectors reachable by walks of exactly k steps, k = 1..=MAX_HOPS (boolean A^k).
/// `run[u]`: how many steps from u stay inside its lane in this direction (to the lane's
/// first vector upstream, or its last downstream). Within those, the k-th hop is u ∓ k alone.
fn k_hops(step: &Csr, run: &[u32], downstream: bool, out: &mut [Vec<Edge>]) {
    // Mostly chains: about one edge per vector and hop.
    for list in out.iter_mut() {
        list.reserve(step.len() + step.len() / 8);
    }
    let mut frontier: Vec<u32> = Vec::new();
    let mut next: Vec<u32> = Vec::new();
    for u in 0..step.len() as u32 {
        let inside = (run[u as usize] as usize).min(MAX_HOPS);
        for (k, list) in out.iter_mut().enumerate().take(inside) {
            let k = k as u32 + 1;
            list.push([u, if downstream { u + k } else { u - k }]);
        }
        if inside == MAX_HOPS {
            continue;
        }
        // Leave the lane: walk on from its end vector through the step graph.
        frontier.clear();
        frontier.push(if downstream { u + inside as u32 } else { u - inside as u32 });
        for list in out.iter_mut().skip(inside) {
            next.clear();
            for &w in &frontier {
                next.extend_from_slice(step.neighbors(w));
            }
            if next.is_empty() {
                break;
            }
            if next.len() > 1 {
                next.sort_unstable();
                next.dedup();
            }
            list.extend(next.iter().map(|&v| [u, v]));
            std::mem::swap(&mut frontier, &mut next);
        }
    }
}

/// The union of two sorted, repeat-free edge lists, sorted.
fn merge_sorted(a: &[Edge], b: &[Edge]) -> Vec<Edge> {
    let mut out = Vec::with_capacity(a.len() + b.len());
    let (mut i, mut j) = (0, 0);
    while i < a.len() || j < b.len() {
        let next = match (a.get(i), b.get(j)) {
            (Some(x), Some(y)) if x < y => {
                i += 1;
                *x
            }
            (Some(x), Some(y)) if y < x => {
                j += 1;
                *y
            }
            (Some(x), Some(_)) => {
                i += 1;
                j += 1;
                *x
            }
            (Some(x), None) => {
                i += 1;
                *x
            }
            (None, Some(y)) => {
                j += 1;
                *y
            }
            (None, None) => unreachable!(),
        };
        out.push(next);
    }
    out
}

/// All 16 relations of the scene's lane vectors.
pub fn relations(map: &LaneMap, lanes: &[u32], vectors: &[LaneVector], cfg: &AdjacencyConfig) -> Relations {
    let lay = layout(map, lanes);
    let step = step_graph(map, &lay);
    let mut rel = Relations::default();
    let (up_run, down_run) = runs_within_lanes(&lay, vectors.len());
    k_hops(&step.up, &up_run, false, &mut rel.edges[0..MAX_HOPS]);
    k_hops(&step.down, &down_run, true, &mut rel.edges[MAX_HOPS..2 * MAX_HOPS]);
    rel.edges[LEFT] = lateral(map, &lay, vectors, cfg, Side::Left);
    rel.edges[RIGHT] = lateral(map, &lay, vectors, cfg, Side::Right);
    let merge = merge_pairs(&step);
    rel.edges[OVERLAP] = overlap_pairs(map, &lay, &step, &merge);
    rel.edges[MERGE] = merge;
    rel
}

/// For each vector, how many steps stay inside its lane upstream (to the lane's first vector)
/// and downstream (to its last).
fn runs_within_lanes(lay: &LaneLayout, num_vectors: usize) -> (Vec<u32>, Vec<u32>) {
    let mut up_run = Vec::with_capacity(num_vectors);
    let mut down_run = Vec::with_capacity(num_vectors);
    for j in 0..lay.lanes.len() {
        for u in lay.first(j)..=lay.last(j) {
            up_run.push(u - lay.first(j));
            down_run.push(lay.last(j) - u);
        }
    }
    (up_run, down_run)
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Side {
    Left,
    Right,
}

/// `left` / `right` as LaneGCN's `preprocess` builds them: only when the lane's left (right)
/// neighbour lane is itself in the scene, the candidates are the vectors of that lane and of
/// its predecessor and successor lanes in the scene (never the vector's own lane); each vector
/// keeps the nearest candidate by midpoint distance (the lowest index on ties) if nearer than
/// `lateral_max_distance` and its heading differs by under `lateral_max_angle_deg`.
///
/// A neighbour lane outside the scene gives no candidates, even when one of its predecessors
/// or successors is inside: LaneGCN's lane-level pairs exist only between scene lanes. (Until
/// htkit 0.1's restructuring, htkit took those neighbours' predecessors and successors anyway,
/// which added 0.14 % of left/right pairs on the 194 shared scenes.)
///
/// A lane whose neighbours on this side hold along part of it only ([`crate::map::Lane::left_spans`])
/// pairs by its spans instead: a vector of the lane inside a span's `along` stretch takes the
/// nearest of the neighbour's vectors inside its `beside` stretch (over every span that holds
/// there, at most one vector kept), with the same two gates; the neighbour's predecessors and
/// successors are not candidates.
fn lateral(map: &LaneMap, lay: &LaneLayout, vectors: &[LaneVector], cfg: &AdjacencyConfig, side: Side) -> Vec<Edge> {
    let max_d2 = cfg.lateral_max_distance * cfg.lateral_max_distance;
    let max_angle = cfg.lateral_max_angle_deg.to_radians();
    let mut edges = Vec::new();
    let mut candidates: Vec<usize> = Vec::new();
    let mut near: Vec<([f64; 2], u32)> = Vec::new();
    let mut active: Vec<usize> = Vec::new();
    for (j, &li) in lay.lanes.iter().enumerate() {
        let lane = &map.lanes[li as usize];
        let spans = match side {
            Side::Left => &lane.left_spans,
            Side::Right => &lane.right_spans,
        };
        if !spans.is_empty() {
            // The spans beside a vector change a few times along a lane: `near` is rebuilt
            // only where they do.
            let mut built: Option<Vec<usize>> = None;
            for u in lay.first(j)..=lay.last(j) {
                let at = u - lay.first(j);
                active.clear();
                active.extend((0..spans.len()).filter(|&k| {
                    let s = &spans[k];
                    s.along.contains(&at) && s.lane != li && !s.beside.is_empty()
                }));
                if built.as_deref() != Some(&active[..]) {
                    near.clear();
                    for s in active.iter().map(|&k| &spans[k]) {
                        let Some(nj) = lay.scene_lane(s.lane) else { continue };
                        let (first, last) = (lay.first(nj), lay.last(nj));
                        for v in (first + s.beside.start)..=(first + s.beside.end - 1).min(last) {
                            let pv = vectors[v as usize].position;
                            near.push(([pv[0] as f64, pv[1] as f64], v));
                        }
                    }
                    // Spans of several neighbours may list a vector twice: ascending, once.
                    near.sort_unstable_by_key(|c| c.1);
                    near.dedup_by_key(|c| c.1);
                    built = Some(active.clone());
                }
                let pu = vectors[u as usize].position;
                let Some((d2, v)) = nearest([pu[0] as f64, pu[1] as f64], &near) else { continue };
                let dh = heading_difference(vectors[u as usize].heading as f64, vectors[v as usize].heading as f64);
                if d2 < max_d2 && dh < max_angle {
                    edges.push([u, v]);
                }
            }
            continue;
        }
        let neighbor = match side {
            Side::Left => lane.left_neighbor,
            Side::Right => lane.right_neighbor,
        };
        let Some(nb) = neighbor.filter(|&nb| lay.scene_lane(nb).is_some()) else { continue };
        candidates.clear();
        let around = std::iter::once(nb).chain(map.predecessors(nb).iter().copied()).chain(map.successors(nb).iter().copied());
        candidates.extend(around.filter(|&c| c != li).filter_map(|c| lay.scene_lane(c)));
        candidates.sort_unstable();
        candidates.dedup();
        // The candidates' vectors in ascending index order: with a strict `<`, the first
        // nearest wins, i.e. ties go to the lower index.
        near.clear();
        for &cj in &candidates {
            for v in lay.first(cj)..=lay.last(cj) {
                let pv = vectors[v as usize].position;
                near.push(([pv[0] as f64, pv[1] as f64], v));
            }
        }
        for u in lay.first(j)..=lay.last(j) {
            let pu = vectors[u as usize].position;
            let Some((d2, v)) = nearest([pu[0] as f64, pu[1] as f64], &near) else { continue };
            let dh = heading_difference(vectors[u as usize].heading as f64, vectors[v as usize].heading as f64);
            if d2 < max_d2 && dh < max_angle {
                edges.push([u, v]);
            }
        }
    }
    edges.sort_unstable();
    edges
}

/// The nearest of `candidates` (position, index) to `p` and its squared distance; the first
/// on ties.
fn nearest(p: [f64; 2], candidates: &[([f64; 2], u32)]) -> Option<(f64, u32)> {
    let mut best: Option<(f64, u32)> = None;
    for &(q, v) in candidates {
        let d2 = dist2(p, q);
        if best.is_none_or(|(b, _)| d2 < b) {
            best = Some((d2, v));
        }
    }
    best
}

/// `merge`: a vector with several 1-step predecessors (successors) merges with each of them;
/// both directions listed, sorted, no repeats.
fn merge_pairs(step: &StepGraph) -> Vec<Edge> {
    let mut merge = Vec::new();
    for u in 0..step.up.len() as u32 {
        for list in [step.up.neighbors(u), step.down.neighbors(u)] {
            if list.len() > 1 {
                for &v in list {
                    merge.push([u, v]);
                    merge.push([v, u]);
                }
            }
        }
    }
    merge.sort_unstable();
    merge.dedup();
    merge
}

/// Whether u and v are a plain 1-to-1 chain link: one is the other's single direct
/// predecessor and it the other's single direct successor.
fn simple_link(step: &StepGraph, u: u32, v: u32) -> bool {
    (step.up.neighbors(u) == [v] && step.down.neighbors(v) == [u]) || (step.down.neighbors(u) == [v] && step.up.neighbors(v) == [u])
}

/// `overlap`: segments of different lanes closer than th_o (the map's precomputed candidate
/// pairs), unless they are a [`simple_link`]; every `merge` pair is included.
fn overlap_pairs(map: &LaneMap, lay: &LaneLayout, step: &StepGraph, merge: &[Edge]) -> Vec<Edge> {
    let mut overlap = Vec::with_capacity(2 * step.up.len());
    for (j, &li) in lay.lanes.iter().enumerate() {
        let lane = &map.lanes[li as usize];
        for (i, u) in (lay.first(j)..=lay.last(j)).enumerate() {
            for &[cl, k] in map.overlap_candidates(lane.first_segment + i as u32) {
                let Some(cj) = lay.scene_lane(cl) else { continue };
                let v = lay.first(cj) + k;
                if !simple_link(step, u, v) {
                    overlap.push([u, v]);
                }
            }
        }
    }
    // The geometric pairs come out sorted (u ascending; a vector's candidates ascend by global
    // segment, which is lane-id then driving order, as scene vectors are): merge the sorted
    // merge list in, keeping order and dropping repeats.
    debug_assert!(overlap.windows(2).all(|w| w[0] < w[1]));
    merge_sorted(&overlap, merge)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CSR graph from explicit rows.
    fn csr(rows: &[&[u32]]) -> Csr {
        let mut c = Csr { offsets: vec![0], targets: Vec::new() };
        for r in rows {
            let from = c.targets.len();
            c.targets.extend_from_slice(r);
            c.push_row(from);
        }
        c
    }

    /// Vectors 0 → 1 → 2 forking into 3 and 4; 5 → 4 (so 4 has predecessors 2 and 5).
    fn fork() -> StepGraph {
        StepGraph { up: csr(&[&[], &[0], &[1], &[2], &[2, 5], &[]]), down: csr(&[&[1], &[2], &[3, 4], &[], &[], &[4]]) }
    }

    #[test]
    fn csr_rows_are_sorted_and_repeat_free() {
        let c = csr(&[&[3, 1, 3], &[], &[2]]);
        assert_eq!((c.neighbors(0), c.neighbors(1), c.neighbors(2), c.len()), (&[1, 3][..], &[][..], &[2][..], 3));
    }

    #[test]
    fn k_hops_follow_the_fork_exactly_k_steps() {
        let g = fork();
        // Lanes [0 1 2], [3], [4], [5]: steps left inside each vector's lane downstream.
        let run = [2, 1, 0, 0, 0, 0];
        let mut out: Vec<Vec<Edge>> = vec![Vec::new(); MAX_HOPS];
        k_hops(&g.down, &run, true, &mut out);
        assert_eq!(out[0], [[0, 1], [1, 2], [2, 3], [2, 4], [5, 4]]);
        assert_eq!(out[1], [[0, 2], [1, 3], [1, 4]]);
        assert_eq!(out[2], [[0, 3], [0, 4]]);
        assert!(out[3].is_empty());
    }

    #[test]
    fn merge_pairs_both_ways_for_forks_and_joins() {
        // 2 has successors 3 and 4 (a fork); 4 has predecessors 2 and 5 (a join).
        let m = merge_pairs(&fork());
        assert_eq!(m, [[2, 3], [2, 4], [3, 2], [4, 2], [4, 5], [5, 4]]);
    }

    #[test]
    fn simple_links_are_one_to_one_only() {
        let g = fork();
        assert!(simple_link(&g, 0, 1) && simple_link(&g, 1, 0));
        assert!(!simple_link(&g, 2, 3), "a fork branch is not a plain link");
        assert!(!simple_link(&g, 5, 4), "nor is a join");
        assert!(!simple_link(&g, 0, 2), "nor two steps");
    }

    #[test]
    fn nearest_takes_the_first_on_ties() {
        let c = [([1.0, 0.0], 7), ([0.0, 1.0], 3), ([5.0, 5.0], 1)];
        assert_eq!(nearest([0.0, 0.0], &c), Some((1.0, 7)));
        assert_eq!(nearest([0.0, 0.0], &[]), None);
    }

    #[test]
    fn merge_sorted_is_the_sorted_union() {
        assert_eq!(merge_sorted(&[[0, 1], [2, 3]], &[[0, 1], [1, 0], [4, 4]]), [[0, 1], [1, 0], [2, 3], [4, 4]]);
        assert_eq!(merge_sorted(&[], &[[1, 1]]), [[1, 1]]);
    }
}
