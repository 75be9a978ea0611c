//! A scene's lanes as the labeller sees them: nearest-vector matching (rstar) and the
//! lane-level graph rebuilt from the scene's relations (petgraph).

use petgraph::graphmap::DiGraphMap;
use petgraph::visit::{Bfs, Walker};
use std::collections::BTreeSet;

use crate::map::LaneType;
use crate::scene::Scene;
use crate::sequence::ObjectType;
use crate::util::geometry::{heading_difference, point_segment_distance, signed_lateral_offset};
use crate::util::hash::IdHashing;

/// The nearest of `near` (vector, distance) candidates, the lowest index on ties: the agent's
/// lane vector when `near` holds the aligned vectors within the matching distance.
pub fn nearest(near: &[(u32, f64)]) -> Option<u32> {
    near.iter().min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0))).map(|x| x.0)
}

/// The lane types an agent can be matched to (docs/reference.md §6.2).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct LaneTypes {
    pub vehicle: bool,
    pub bike: bool,
    pub bus: bool,
}

impl LaneTypes {
    pub const ALL: LaneTypes = LaneTypes { vehicle: true, bike: true, bus: true };
    pub const NONE: LaneTypes = LaneTypes { vehicle: false, bike: false, bus: false };
    /// VEHICLE and BUS lanes (a bus lane is a lane a car can be in: turning, pulling over).
    pub const ROAD: LaneTypes = LaneTypes { vehicle: true, bike: false, bus: true };

    /// Vehicles and buses drive on VEHICLE and BUS lanes; cyclists and motorcyclists use any
    /// lane, and so may an object of unknown type. Pedestrians walk across lanes, not along
    /// them, and static objects make no lane decision: they match none (no candidate lanes, so
    /// no N, no F, no lane-decision positives).
    pub fn for_object(t: ObjectType) -> LaneTypes {
        match t {
            ObjectType::Vehicle | ObjectType::Bus => LaneTypes::ROAD,
            ObjectType::Cyclist | ObjectType::Motorcyclist | ObjectType::Unknown => LaneTypes::ALL,
            ObjectType::Pedestrian
            | ObjectType::Static
            | ObjectType::Background
            | ObjectType::Construction
            | ObjectType::RiderlessBicycle => LaneTypes::NONE,
        }
    }

    pub fn admits(self, t: LaneType) -> bool {
        match t {
            LaneType::Vehicle => self.vehicle,
            LaneType::Bike => self.bike,
            LaneType::Bus => self.bus,
        }
    }
}

/// A uniform grid over the scene's lane vectors: built in one pass (no sorting), which makes it
/// cheaper than an R-tree for the few hundred short-range queries a scene needs.
struct SegmentGrid {
    origin: [f64; 2],
    cell: f64,
    nx: usize,
    ny: usize,
    /// Vector ids per cell, compressed rows.
    offsets: Vec<u32>,
    ids: Vec<u32>,
}

impl SegmentGrid {
    const CELL: f64 = 6.0;

    fn new(ends: &[([f64; 2], [f64; 2])]) -> Self {
        let mut lo = [f64::INFINITY; 2];
        let mut hi = [f64::NEG_INFINITY; 2];
        for (a, b) in ends {
            for k in 0..2 {
                lo[k] = lo[k].min(a[k]).min(b[k]);
                hi[k] = hi[k].max(a[k]).max(b[k]);
            }
        }
        if ends.is_empty() {
            lo = [0.0; 2];
            hi = [0.0; 2];
        }
        // Large scenes get coarser cells so the grid stays small.
        let extent = (hi[0] - lo[0]).max(hi[1] - lo[1]);
        let cell = Self::CELL.max(extent / 256.0);
        let nx = ((hi[0] - lo[0]) / cell) as usize + 1;
        let ny = ((hi[1] - lo[1]) / cell) as usize + 1;
        let mut g = SegmentGrid { origin: lo, cell, nx, ny, offsets: vec![0; nx * ny + 1], ids: Vec::new() };
        // Each vector's cell span, computed once for both passes (count, then fill).
        let spans: Vec<[u32; 4]> = ends
            .iter()
            .map(|&(a, b)| {
                let (x0, y0) = g.cell_of([a[0].min(b[0]), a[1].min(b[1])]);
                let (x1, y1) = g.cell_of([a[0].max(b[0]), a[1].max(b[1])]);
                [x0 as u32, y0 as u32, x1 as u32, y1 as u32]
            })
            .collect();
        for &[x0, y0, x1, y1] in &spans {
            for y in y0 as usize..=y1 as usize {
                for x in x0 as usize..=x1 as usize {
                    g.offsets[y * nx + x + 1] += 1;
                }
            }
        }
        for i in 1..g.offsets.len() {
            g.offsets[i] += g.offsets[i - 1];
        }
        let mut fill: Vec<u32> = g.offsets[..nx * ny].to_vec();
        g.ids = vec![0; *g.offsets.last().unwrap_or(&0) as usize];
        for (v, &[x0, y0, x1, y1]) in spans.iter().enumerate() {
            for y in y0 as usize..=y1 as usize {
                for x in x0 as usize..=x1 as usize {
                    let c = y * nx + x;
                    g.ids[fill[c] as usize] = v as u32;
                    fill[c] += 1;
                }
            }
        }
        g
    }

    fn cell_of(&self, p: [f64; 2]) -> (usize, usize) {
        // Clamped to ≥ 0 first, so truncation is the floor.
        let x = (((p[0] - self.origin[0]) / self.cell).max(0.0) as usize).min(self.nx - 1);
        let y = (((p[1] - self.origin[1]) / self.cell).max(0.0) as usize).min(self.ny - 1);
        (x, y)
    }

    /// Ids of the vectors whose box meets the square of half side `r` around `p`, in no
    /// particular order and possibly repeated (a vector spanning several cells): every caller
    /// takes a minimum with an index tie-break or a set, so neither matters.
    fn candidates(&self, p: [f64; 2], r: f64, out: &mut Vec<u32>) {
        out.clear();
        let (x0, y0) = self.cell_of([p[0] - r, p[1] - r]);
        let (x1, y1) = self.cell_of([p[0] + r, p[1] + r]);
        for y in y0..=y1 {
            for x in x0..=x1 {
                let c = y * self.nx + x;
                out.extend_from_slice(&self.ids[self.offsets[c] as usize..self.offsets[c + 1] as usize]);
            }
        }
    }
}

pub struct SceneLanes<'a> {
    pub scene: &'a Scene,
    grid: SegmentGrid,
    /// Segment endpoints of each vector.
    ends: Vec<([f64; 2], [f64; 2])>,
    /// Midpoint and half length of each vector: a point farther than `r + half` from the
    /// midpoint is farther than `r` from the segment (a cheap reject before the exact distance).
    reach: Vec<([f64; 2], f64)>,
    /// Lane-level successor links (lane ids), from the scene's 1-step relation across lanes.
    graph: DiGraphMap<i64, (), IdHashing>,
    /// Lane-level left / right neighbour pairs (both orders), sorted, from the scene's left / right.
    sideways: Vec<(i64, i64)>,
    /// Vector index range of each lane, sorted by lane id (a scene's vectors are grouped by
    /// lane, lanes by id).
    lane_vectors: Vec<(i64, std::ops::Range<u32>)>,
    /// Length along its lane before each vector (the lane's vectors in order), m.
    along: Vec<f64>,
    /// Length of each lane of `lane_vectors`, same order, m.
    lane_lengths: Vec<f64>,
    /// Reused query buffer.
    buffer: std::cell::RefCell<Vec<u32>>,
}

impl<'a> SceneLanes<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let ends: Vec<([f64; 2], [f64; 2])> = scene.vectors.iter().map(|v| v.endpoints()).collect();
        let grid = SegmentGrid::new(&ends);
        let mut graph: DiGraphMap<i64, (), IdHashing> = DiGraphMap::default();
        let mut lane_vectors: Vec<(i64, std::ops::Range<u32>)> = Vec::new();
        let mut start = 0usize;
        for i in 1..=scene.vectors.len() {
            if i == scene.vectors.len() || scene.vectors[i].lane_id != scene.vectors[start].lane_id {
                graph.add_node(scene.vectors[start].lane_id);
                lane_vectors.push((scene.vectors[start].lane_id, start as u32..i as u32));
                start = i;
            }
        }
        let lane = |i: u32| scene.vectors[i as usize].lane_id;
        for e in scene.relations.suc(1) {
            if lane(e[0]) != lane(e[1]) {
                graph.add_edge(lane(e[0]), lane(e[1]), ());
            }
        }
        let mut sideways = Vec::new();
        for e in scene.relations.left().iter().chain(scene.relations.right()) {
            sideways.push((lane(e[0]), lane(e[1])));
            sideways.push((lane(e[1]), lane(e[0])));
        }
        sideways.sort_unstable();
        sideways.dedup();
        lane_vectors.sort_unstable_by_key(|x| x.0);
        let reach: Vec<([f64; 2], f64)> =
            ends.iter().map(|&(a, b)| ([(a[0] + b[0]) / 2.0, (a[1] + b[1]) / 2.0], crate::util::geometry::dist(a, b) / 2.0)).collect();
        let mut along = vec![0.0; ends.len()];
        let lane_lengths = lane_vectors
            .iter()
            .map(|(_, r)| {
                let mut total = 0.0;
                for v in r.clone() {
                    along[v as usize] = total;
                    total += 2.0 * reach[v as usize].1;
                }
                total
            })
            .collect();
        SceneLanes { scene, grid, ends, reach, graph, sideways, lane_vectors, along, lane_lengths, buffer: Default::default() }
    }

    fn distance(&self, p: [f64; 2], v: u32) -> f64 {
        let (a, b) = self.ends[v as usize];
        point_segment_distance(p, a, b)
    }

    fn heading_ok(&self, v: u32, heading: Option<f64>, max_angle: f64) -> bool {
        heading.is_none_or(|h| heading_difference(self.scene.vectors[v as usize].heading as f64, h) < max_angle)
    }

    /// Vectors of the lane types `types` within `max_distance` of `p` whose heading is within
    /// `max_angle` of `heading` (any heading when None), with their distances, ascending by
    /// vector index.
    pub fn near(&self, p: [f64; 2], heading: Option<f64>, max_distance: f64, max_angle: f64, types: LaneTypes) -> Vec<(u32, f64)> {
        if types == LaneTypes::NONE {
            return Vec::new();
        }
        let mut ids = self.buffer.borrow_mut();
        self.grid.candidates(p, max_distance, &mut ids);
        // The cheap reject first (on the grid's few hundred candidates); then a vector spanning
        // several cells, which comes once from each, is dropped before any distance is
        // computed, and the hits come out ascending.
        ids.retain(|&v| self.may_be_within(v, p, max_distance));
        ids.sort_unstable();
        ids.dedup();
        ids.iter()
            .copied()
            .filter(|&v| types.admits(self.scene.vectors[v as usize].lane_type) && self.heading_ok(v, heading, max_angle))
            .map(|v| (v, self.distance(p, v)))
            .filter(|&(_, d)| d <= max_distance)
            .collect()
    }

    /// Vector `v` may lie within `r` of `p`: its midpoint is within `r` + its half length (with
    /// a hair of slack for rounding). False means it is farther than `r`.
    fn may_be_within(&self, v: u32, p: [f64; 2], r: f64) -> bool {
        let (m, half) = self.reach[v as usize];
        let r = r + half;
        crate::util::geometry::dist2(p, m) <= r * r * (1.0 + 1e-9)
    }

    pub fn lane_of(&self, v: u32) -> i64 {
        self.scene.vectors[v as usize].lane_id
    }

    /// b is reached from a along successor links, or a from b, or the two are branches of one
    /// fork or merge (a common predecessor or successor): lane-level, within the scene. Moving
    /// between such lanes is following the lane graph (or matching ambiguity at the junction),
    /// not a lane change.
    pub fn linked(&self, a: i64, b: i64) -> bool {
        use petgraph::Direction::{Incoming, Outgoing};
        if a == b || !self.graph.contains_node(a) || !self.graph.contains_node(b) {
            return a == b;
        }
        let shares = |dir| self.graph.neighbors_directed(a, dir).any(|x| self.graph.neighbors_directed(b, dir).any(|y| x == y));
        shares(Outgoing) || shares(Incoming) || self.downstream(a).contains(&b) || self.downstream(b).contains(&a)
    }

    /// a and b are left / right neighbours in the scene's relations.
    pub fn sideways(&self, a: i64, b: i64) -> bool {
        self.sideways.binary_search(&(a, b)).is_ok()
    }

    /// The lane's successors in the scene.
    pub fn successors(&self, lane: i64) -> impl Iterator<Item = i64> + '_ {
        self.graph.contains_node(lane).then(|| self.graph.neighbors(lane)).into_iter().flatten()
    }

    /// The lane and every lane downstream of it in the scene.
    pub fn downstream(&self, lane: i64) -> BTreeSet<i64> {
        if !self.graph.contains_node(lane) {
            return BTreeSet::new();
        }
        Bfs::new(&self.graph, lane).iter(&self.graph).collect()
    }

    fn lane_range(&self, lane: i64) -> Option<std::ops::Range<u32>> {
        self.lane_vectors.binary_search_by_key(&lane, |x| x.0).ok().map(|i| self.lane_vectors[i].1.clone())
    }

    fn lane_length(&self, lane: i64) -> f64 {
        self.lane_vectors.binary_search_by_key(&lane, |x| x.0).map_or(0.0, |i| self.lane_lengths[i])
    }

    /// The heading of vector `v`, radians.
    pub fn heading(&self, v: u32) -> f64 {
        self.scene.vectors[v as usize].heading as f64
    }

    /// Signed lateral offset of `p` from vector `v` (left positive), m.
    pub fn signed_offset(&self, p: [f64; 2], v: u32) -> f64 {
        let (a, b) = self.ends[v as usize];
        signed_lateral_offset(p, a, b)
    }

    /// How far along its lane the projection of `p` onto vector `v` lies, m (from the start of
    /// the lane's first vector in the scene).
    pub fn station(&self, p: [f64; 2], v: u32) -> f64 {
        let (a, b) = self.ends[v as usize];
        let len = crate::util::geometry::dist(a, b);
        let t = if len > 0.0 { ((p[0] - a[0]) * (b[0] - a[0]) + (p[1] - a[1]) * (b[1] - a[1])) / len } else { 0.0 };
        self.along[v as usize] + t.clamp(0.0, len)
    }

    /// The distance along the lane graph from station `from` of lane `a` forward to station
    /// `to` of lane `b` (the same lane further on, or a lane reached along successor links:
    /// the rest of `a`, the whole of every lane between, `to` of `b`), the shortest such, when
    /// it is at most `max`, m.
    pub fn path_distance(&self, a: i64, from: f64, b: i64, to: f64, max: f64) -> Option<f64> {
        if a == b && to >= from {
            return (to - from <= max).then_some(to - from);
        }
        if !self.graph.contains_node(a) {
            return None;
        }
        // Dijkstra over lane starts; a scene's lanes within `max` are few.
        let mut frontier: Vec<(f64, i64)> = self.graph.neighbors(a).map(|l| ((self.lane_length(a) - from).max(0.0), l)).collect();
        let mut settled: Vec<i64> = Vec::new();
        while let Some(k) =
            (0..frontier.len()).min_by(|&x, &y| frontier[x].0.total_cmp(&frontier[y].0).then(frontier[x].1.cmp(&frontier[y].1)))
        {
            let (d, l) = frontier.swap_remove(k);
            if d > max {
                return None;
            }
            if settled.contains(&l) {
                continue;
            }
            settled.push(l);
            if l == b {
                return (d + to <= max).then_some(d + to);
            }
            let next = d + self.lane_length(l);
            frontier.extend(self.graph.neighbors(l).filter(|m| !settled.contains(m)).map(|m| (next, m)));
        }
        None
    }

    /// The vectors of one lane (none for a lane not in the scene).
    pub fn vectors_of_lane(&self, lane: i64) -> std::ops::Range<u32> {
        self.lane_range(lane).unwrap_or(0..0)
    }

    /// The vectors of the given lanes.
    pub fn vectors_of<'s>(&'s self, lanes: &'s BTreeSet<i64>) -> impl Iterator<Item = u32> + 's {
        lanes.iter().flat_map(|l| self.lane_range(*l).into_iter().flatten())
    }

    /// A mask over the scene's vectors: those of the given lanes.
    pub fn lane_mask(&self, lanes: &BTreeSet<i64>) -> Vec<bool> {
        let mut mask = vec![false; self.scene.vectors.len()];
        for v in self.vectors_of(lanes) {
            mask[v as usize] = true;
        }
        mask
    }

    /// Signed lateral offset of `p` from the nearest vector of `mask` (see [`Self::lane_mask`]),
    /// that vector's heading and the vector: searched in growing squares of the grid, so the cost does not
    /// grow with the number of lanes.
    pub fn offset_from_lanes(&self, p: [f64; 2], mask: &[bool]) -> Option<(f64, f64, u32)> {
        let mut ids = self.buffer.borrow_mut();
        let mut r = self.grid.cell;
        let limit = self.grid.cell * (self.grid.nx.max(self.grid.ny) as f64 + 1.0);
        loop {
            self.grid.candidates(p, r, &mut ids);
            // The nearest, the lower index among equals; a vector whose midpoint bound (see
            // `reach`) lies beyond the nearest so far cannot be nearer, and is not measured.
            let mut best: Option<(f64, u32)> = None;
            for v in ids.iter().copied().filter(|&v| mask[v as usize]) {
                if best.is_some_and(|(d, _)| !self.may_be_within(v, p, d)) {
                    continue;
                }
                let d = self.distance(p, v);
                if best.is_none_or(|(bd, bv)| d.total_cmp(&bd).then(v.cmp(&bv)).is_lt()) {
                    best = Some((d, v));
                }
            }
            // A vector found within r is the nearest overall: any nearer one meets the square.
            if let Some((_, v)) = best.filter(|&(d, _)| d <= r || r > limit) {
                let (a, b) = self.ends[v as usize];
                return Some((signed_lateral_offset(p, a, b), self.scene.vectors[v as usize].heading as f64, v));
            }
            if r > limit {
                return None;
            }
            r *= 2.0;
        }
    }

    /// Distance from `p` to the nearest of `vectors` (None without vectors), m.
    pub fn distance_to(&self, p: [f64; 2], vectors: &[u32]) -> Option<f64> {
        vectors.iter().map(|&v| self.distance(p, v)).reduce(f64::min)
    }

    /// Signed lateral offset of `p` from the nearest of `vectors` and that vector's heading.
    pub fn offset_from(&self, p: [f64; 2], vectors: &[u32]) -> Option<(f64, f64)> {
        let best = vectors.iter().map(|&v| (self.distance(p, v), v)).min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?.1;
        let (a, b) = self.ends[best as usize];
        Some((signed_lateral_offset(p, a, b), self.scene.vectors[best as usize].heading as f64))
    }

    /// Perpendicular distance from vector `v`'s midpoint to the nearest vector of `lane`.
    pub fn lateral_gap(&self, v: u32, lane: i64) -> f64 {
        let m = self.scene.vectors[v as usize].position;
        let m = [m[0] as f64, m[1] as f64];
        let vs: Vec<u32> = self.lane_range(lane).into_iter().flatten().collect();
        self.offset_from(m, &vs).map_or(f64::INFINITY, |(o, _)| o.abs())
    }
}
