//! The 16 lane-vector relations of SPEC §3 / paper Table 1, as edge lists of vector indices.
//!
//! An edge (u, v) reads "v is related to u": in `pre_k`, v lies exactly k steps upstream of u;
//! in `suc_k`, k steps downstream; in `left` / `right`, v is u's left / right vector. `merge`
//! and `overlap` are symmetric and list both directions. Every list is sorted by (u, v).

use super::LaneVector;
use crate::config::AdjacencyConfig;
use crate::util::geometry::{dist2, heading_difference};
use crate::map::CityMap;

/// The number of k-hop relations in each direction.
pub const MAX_HOPS: usize = 6;

/// Relation names in storage order (also the order of the model's edge inputs).
pub const RELATION_NAMES: [&str; 16] = [
    "pre_1", "pre_2", "pre_3", "pre_4", "pre_5", "pre_6", "suc_1", "suc_2", "suc_3", "suc_4", "suc_5", "suc_6",
    "left", "right", "merge", "overlap",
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
pub struct Csr {
    offsets: Vec<u32>,
    targets: Vec<u32>,
}

impl Csr {
    pub fn neighbors(&self, u: u32) -> &[u32] {
        &self.targets[self.offsets[u as usize] as usize..self.offsets[u as usize + 1] as usize]
    }
    pub fn len(&self) -> usize {
        self.offsets.len().saturating_sub(1)
    }
    pub fn is_empty(&self) -> bool {
        self.len() == 0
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
pub struct StepGraph {
    pub up: Csr,
    pub down: Csr,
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

fn layout<'a>(map: &CityMap, lanes: &'a [u32]) -> LaneLayout<'a> {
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
fn step_graph(map: &CityMap, lay: &LaneLayout) -> StepGraph {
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
            (Some(x), Some(y)) if x < y => { i += 1; *x }
            (Some(x), Some(y)) if y < x => { j += 1; *y }
            (Some(x), Some(_)) => { i += 1; j += 1; *x }
            (Some(x), None) => { i += 1; *x }
            (None, Some(y)) => { j += 1; *y }
            (None, None) => unreachable!(),
        };
        out.push(next);
    }
    out
}

/// All 16 relations of the scene's lane vectors.
pub fn relations(map: &CityMap, lanes: &[u32], vectors: &[LaneVector], cfg: &AdjacencyConfig) -> Relations {
    let lay = layout(map, lanes);
    let step = step_graph(map, &lay);
    let mut rel = Relations::default();
    let mut up_run = Vec::with_capacity(vectors.len());
    let mut down_run = Vec::with_capacity(vectors.len());
    for j in 0..lanes.len() {
        for u in lay.first(j)..=lay.last(j) {
            up_run.push(u - lay.first(j));
            down_run.push(lay.last(j) - u);
        }
    }
    k_hops(&step.up, &up_run, false, &mut rel.edges[0..MAX_HOPS]);
    k_hops(&step.down, &down_run, true, &mut rel.edges[MAX_HOPS..2 * MAX_HOPS]);

    // left / right: the nearest vector among the neighbour lane, its predecessors and
    // successors (in the scene, other than the lane itself), kept if near and aligned.
    let max_d2 = cfg.lateral_max_distance * cfg.lateral_max_distance;
    let max_angle = cfg.lateral_max_angle_deg.to_radians();
    let mut candidates: Vec<usize> = Vec::new();
    let mut near: Vec<([f64; 2], u32)> = Vec::new();
    for (j, &li) in lanes.iter().enumerate() {
        let lane = &map.lanes[li as usize];
        for (side, neighbor) in [(LEFT, lane.left_neighbor), (RIGHT, lane.right_neighbor)] {
            let Some(nb) = neighbor else { continue };
            candidates.clear();
            let around = std::iter::once(nb).chain(map.predecessors(nb).iter().copied()).chain(map.successors(nb).iter().copied());
            candidates.extend(around.filter(|&c| c != li).filter_map(|c| lay.scene_lane(c)));
            candidates.sort_unstable();
            candidates.dedup();
            if candidates.is_empty() {
                continue;
            }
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
                let pu = [pu[0] as f64, pu[1] as f64];
                let (mut best_d2, mut best_v) = (f64::INFINITY, u32::MAX);
                for &(pv, v) in &near {
                    let d2 = dist2(pu, pv);
                    if d2 < best_d2 {
                        (best_d2, best_v) = (d2, v);
                    }
                }
                if best_v != u32::MAX {
                    let dh = heading_difference(vectors[u as usize].heading as f64, vectors[best_v as usize].heading as f64);
                    if best_d2 < max_d2 && dh < max_angle {
                        rel.edges[side].push([u, best_v]);
                    }
                }
            }
        }
    }
    rel.edges[LEFT].sort_unstable();
    rel.edges[RIGHT].sort_unstable();

    // merge: a vector with several 1-step predecessors (successors) merges with each of them.
    let mut merge = Vec::new();
    for u in 0..vectors.len() as u32 {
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

    // overlap: segments of different lanes closer than th_o, unless one is the other's single
    // direct predecessor or successor (a plain 1-to-1 chain link); every merge pair is included.
    let simple_link = |u: u32, v: u32| {
        (step.up.neighbors(u) == [v] && step.down.neighbors(v) == [u])
            || (step.down.neighbors(u) == [v] && step.up.neighbors(v) == [u])
    };
    let mut overlap = Vec::with_capacity(2 * vectors.len());
    for (j, &li) in lanes.iter().enumerate() {
        let lane = &map.lanes[li as usize];
        for (i, u) in (lay.first(j)..=lay.last(j)).enumerate() {
            for &[cl, k] in map.overlap_candidates(lane.first_segment + i as u32) {
                let Some(cj) = lay.scene_lane(cl) else { continue };
                let v = lay.first(cj) + k;
                if !simple_link(u, v) {
                    overlap.push([u, v]);
                }
            }
        }
    }
    // The geometric pairs come out sorted (u ascending; a vector's candidates ascend by global
    // segment, which is lane-id then driving order, as scene vectors are): merge the sorted
    // merge list in, keeping order and dropping repeats.
    debug_assert!(overlap.windows(2).all(|w| w[0] < w[1]));
    let overlap = merge_sorted(&overlap, &merge);
    rel.edges[MERGE] = merge;
    rel.edges[OVERLAP] = overlap;
    rel
}
