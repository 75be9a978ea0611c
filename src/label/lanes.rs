//! A scene's lanes as the labeller sees them: nearest-vector matching (rstar) and the
//! lane-level graph rebuilt from the scene's relations (petgraph).

use geo::{Line, Point};
use petgraph::graphmap::DiGraphMap;
use petgraph::visit::{Bfs, Walker};
use rstar::RTree;
use rstar::primitives::GeomWithData;
use std::collections::{BTreeSet, HashMap};

use crate::geometry::{heading_difference, point_segment_distance, signed_lateral_offset};
use crate::scene::Scene;

type Entry = GeomWithData<Line<f64>, u32>;

pub struct SceneLanes<'a> {
    pub scene: &'a Scene,
    tree: RTree<Entry>,
    /// Segment endpoints of each vector.
    ends: Vec<([f64; 2], [f64; 2])>,
    /// Lane-level successor links (lane ids), from the scene's 1-step relation across lanes.
    graph: DiGraphMap<i64, ()>,
    /// Lane-level left / right neighbour pairs (both orders), from the scene's left / right.
    sideways: BTreeSet<(i64, i64)>,
    /// Vector indices of each lane.
    lane_vectors: HashMap<i64, Vec<u32>>,
}

impl<'a> SceneLanes<'a> {
    pub fn new(scene: &'a Scene) -> Self {
        let ends: Vec<([f64; 2], [f64; 2])> = scene.vectors.iter().map(|v| v.endpoints()).collect();
        let tree = RTree::bulk_load(
            ends.iter().enumerate().map(|(i, &(a, b))| GeomWithData::new(Line::new(a, b), i as u32)).collect(),
        );
        let mut graph = DiGraphMap::new();
        let mut lane_vectors: HashMap<i64, Vec<u32>> = HashMap::new();
        for (i, v) in scene.vectors.iter().enumerate() {
            graph.add_node(v.lane_id);
            lane_vectors.entry(v.lane_id).or_default().push(i as u32);
        }
        let lane = |i: u32| scene.vectors[i as usize].lane_id;
        for e in scene.relations.suc(1) {
            if lane(e[0]) != lane(e[1]) {
                graph.add_edge(lane(e[0]), lane(e[1]), ());
            }
        }
        let mut sideways = BTreeSet::new();
        for e in scene.relations.left().iter().chain(scene.relations.right()) {
            sideways.insert((lane(e[0]), lane(e[1])));
            sideways.insert((lane(e[1]), lane(e[0])));
        }
        SceneLanes { scene, tree, ends, graph, sideways, lane_vectors }
    }

    fn distance(&self, p: [f64; 2], v: u32) -> f64 {
        let (a, b) = self.ends[v as usize];
        point_segment_distance(p, a, b)
    }

    fn heading_ok(&self, v: u32, heading: Option<f64>, max_angle: f64) -> bool {
        heading.is_none_or(|h| heading_difference(self.scene.vectors[v as usize].heading as f64, h) < max_angle)
    }

    /// Vectors within `max_distance` of `p` whose heading is within `max_angle` of `heading`
    /// (any heading when None), with their distances, ascending by vector index.
    pub fn near(&self, p: [f64; 2], heading: Option<f64>, max_distance: f64, max_angle: f64) -> Vec<(u32, f64)> {
        let mut out: Vec<(u32, f64)> = self
            .tree
            .locate_within_distance(Point::new(p[0], p[1]), max_distance * max_distance)
            .map(|e| e.data)
            .filter(|&v| self.heading_ok(v, heading, max_angle))
            .map(|v| (v, self.distance(p, v)))
            .filter(|&(_, d)| d <= max_distance)
            .collect();
        out.sort_by_key(|x| x.0);
        out
    }

    /// The agent's lane vector: the nearest within `max_distance` whose heading is within
    /// `max_angle` of the motion (lowest index on ties).
    pub fn match_vector(&self, p: [f64; 2], heading: Option<f64>, max_distance: f64, max_angle: f64) -> Option<u32> {
        self.near(p, heading, max_distance, max_angle)
            .into_iter()
            .min_by(|a, b| a.1.total_cmp(&b.1).then(a.0.cmp(&b.0)))
            .map(|x| x.0)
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
        self.sideways.contains(&(a, b))
    }

    /// The lane and every lane downstream of it in the scene.
    pub fn downstream(&self, lane: i64) -> BTreeSet<i64> {
        if !self.graph.contains_node(lane) {
            return BTreeSet::new();
        }
        Bfs::new(&self.graph, lane).iter(&self.graph).collect()
    }

    /// The vectors of the given lanes.
    pub fn vectors_of<'s>(&'s self, lanes: &'s BTreeSet<i64>) -> impl Iterator<Item = u32> + 's {
        lanes.iter().flat_map(|l| self.lane_vectors.get(l).into_iter().flatten().copied())
    }

    /// Signed lateral offset of `p` from the nearest vector of the given lanes, and that
    /// vector's heading (nearest-first search in the R-tree, so the cost does not grow with the
    /// number of lanes).
    pub fn offset_from_lanes(&self, p: [f64; 2], lanes: &BTreeSet<i64>) -> Option<(f64, f64)> {
        let best = self
            .tree
            .nearest_neighbor_iter(Point::new(p[0], p[1]))
            .map(|e| e.data)
            .find(|&v| lanes.contains(&self.lane_of(v)))?;
        let (a, b) = self.ends[best as usize];
        Some((signed_lateral_offset(p, a, b), self.scene.vectors[best as usize].heading as f64))
    }

    /// Signed lateral offset of `p` from the nearest of `vectors` and that vector's heading.
    pub fn offset_from(&self, p: [f64; 2], vectors: &[u32]) -> Option<(f64, f64)> {
        let best = vectors
            .iter()
            .map(|&v| (self.distance(p, v), v))
            .min_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)))?
            .1;
        let (a, b) = self.ends[best as usize];
        Some((signed_lateral_offset(p, a, b), self.scene.vectors[best as usize].heading as f64))
    }

    /// Perpendicular distance from vector `v`'s midpoint to the nearest vector of `lane`.
    pub fn lateral_gap(&self, v: u32, lane: i64) -> f64 {
        let m = self.scene.vectors[v as usize].position;
        let m = [m[0] as f64, m[1] as f64];
        let vs: Vec<u32> = self.lane_vectors.get(&lane).cloned().unwrap_or_default();
        self.offset_from(m, &vs).map_or(f64::INFINITY, |(o, _)| o.abs())
    }
}
