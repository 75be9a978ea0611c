//! The neutral lane map: typed lanes, the lane graph and spatial indexes, whatever dataset
//! reader built it (Argoverse 1: one per city, `dataset::av1::xml`; Argoverse 2: one per
//! scenario, `dataset::av2::map`).
//!
//! Neighbours may hold along part of a lane only ([`NeighborSpan`]); a lane's turn may be
//! derived from its geometry where the dataset gives none ([`turn_from_geometry`]).
//!
//! Everything a scene needs from a [`LaneMap`] (lanes near a point, the lane graph, the segment
//! pairs that come closer than th_o) is answered from in-memory indexes built at load time.

use geo::{Distance, Euclidean, Line, Point};
use petgraph::Direction;
use petgraph::graphmap::DiGraphMap;
use rstar::primitives::{GeomWithData, Rectangle};
use rstar::{AABB, Envelope, RTree, RTreeObject};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use crate::rejection::Rejection;
use crate::util::geometry::wrap_angle;

mod drawables;
mod segment_grid;
pub use drawables::{EdgeKind, LaneSignal, LineColor, LinePattern, LineStyle, MapDrawables, RoadEdge, RoadLine, SignalLight, SignalState};

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum TurnDirection {
    None,
    Left,
    Right,
}

impl TurnDirection {
    /// The numeric value used in the lane-vector feature `turn`: LEFT +1, NONE 0, RIGHT -1.
    pub fn feature(self) -> f32 {
        match self {
            TurnDirection::None => 0.0,
            TurnDirection::Left => 1.0,
            TurnDirection::Right => -1.0,
        }
    }

    /// The code stored in shards: NONE 0, LEFT 1, RIGHT 2.
    pub fn code(self) -> i8 {
        match self {
            TurnDirection::None => 0,
            TurnDirection::Left => 1,
            TurnDirection::Right => 2,
        }
    }
}

/// Who a lane is for (Argoverse 2's `lane_type`; every Argoverse 1 lane is a vehicle lane).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum LaneType {
    Vehicle,
    Bike,
    Bus,
}

impl LaneType {
    /// The upper-case name Argoverse 2 writes: VEHICLE, BIKE, BUS.
    pub fn name(self) -> &'static str {
        match self {
            LaneType::Vehicle => "VEHICLE",
            LaneType::Bike => "BIKE",
            LaneType::Bus => "BUS",
        }
    }

    /// The code for shards: VEHICLE 0, BIKE 1, BUS 2.
    pub fn code(self) -> i8 {
        match self {
            LaneType::Vehicle => 0,
            LaneType::Bike => 1,
            LaneType::Bus => 2,
        }
    }

    /// The type of a [`Self::code`].
    pub fn from_code(code: i8) -> Option<LaneType> {
        [LaneType::Vehicle, LaneType::Bike, LaneType::Bus].into_iter().find(|t| t.code() == code)
    }

    /// The type of an exact [`Self::name`].
    pub fn from_name(name: &str) -> Option<LaneType> {
        [LaneType::Vehicle, LaneType::Bike, LaneType::Bus].into_iter().find(|t| t.name() == name)
    }
}

/// One lane of a map.
#[derive(Debug, Clone)]
pub struct Lane {
    pub id: i64,
    /// Centerline waypoints in driving order, city frame. At least two.
    pub centerline: Vec<[f64; 2]>,
    /// Argoverse 1: vehicle.
    pub lane_type: LaneType,
    pub turn: TurnDirection,
    pub has_traffic_control: bool,
    pub is_intersection: bool,
    /// Map lane index of the left / right neighbour, along the whole lane.
    pub left_neighbor: Option<u32>,
    pub right_neighbor: Option<u32>,
    /// Left / right neighbours that hold along part of the lane only, each with the stretch of
    /// either lane where they are neighbours (a dataset that gives neighbours by index ranges);
    /// empty where the dataset gives whole-lane neighbours. Where a side has spans, the scene's
    /// left / right relation reads them instead of the whole-lane neighbour
    /// (`scene::adjacency`).
    pub left_spans: Vec<NeighborSpan>,
    pub right_spans: Vec<NeighborSpan>,
    /// Global index of the lane's first segment (segments are numbered lane after lane).
    pub first_segment: u32,
    /// What the dataset tells of the lane beyond the paper's features (WOMD); None where it
    /// tells nothing more (Argoverse 1 and 2).
    pub details: Option<LaneDetails>,
}

/// What a dataset tells of a lane beyond the paper's features (WOMD's lane centres).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct LaneDetails {
    pub road_class: RoadClass,
    /// m/s; 0 where the map gives none.
    pub speed_limit: f32,
    /// The lane's traffic-signal state at each history step, a code of [`SIGNAL_STATES`]; -1
    /// at a step that lists no state for the lane (every step, for a lane no signal controls).
    pub signal_states: Vec<i8>,
}

/// The traffic-signal states of a lane, by code (WOMD's `TrafficSignalLaneState` order).
pub const SIGNAL_STATES: [&str; 9] =
    ["unknown", "arrow_stop", "arrow_caution", "arrow_go", "stop", "caution", "go", "flashing_stop", "flashing_caution"];

/// The road a lane is on, by code (WOMD's lane-centre `type`).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Default)]
pub enum RoadClass {
    #[default]
    Undefined,
    Freeway,
    SurfaceStreet,
    BikeLane,
}

impl RoadClass {
    pub const ALL: [RoadClass; 4] = [RoadClass::Undefined, RoadClass::Freeway, RoadClass::SurfaceStreet, RoadClass::BikeLane];

    /// 0 undefined, 1 freeway, 2 surface street, 3 bike lane.
    pub fn code(self) -> i8 {
        self as i8
    }

    pub fn from_code(code: i8) -> Option<RoadClass> {
        RoadClass::ALL.get(usize::try_from(code).ok()?).copied()
    }

    pub fn name(self) -> &'static str {
        match self {
            RoadClass::Undefined => "undefined",
            RoadClass::Freeway => "freeway",
            RoadClass::SurfaceStreet => "surface_street",
            RoadClass::BikeLane => "bike_lane",
        }
    }
}

impl Lane {
    pub fn num_segments(&self) -> usize {
        self.centerline.len() - 1
    }
}

/// A lateral neighbour along part of a lane: the lane's segments `along` are beside the
/// neighbour lane's segments `beside`, and pair only with those. Ranges are half-open, of
/// segment indices within each lane. `L` is how the neighbour is named: a lane id (`i64`) as a
/// reader finds it ([`LaneRefs`]), a map lane index (`u32`) once resolved ([`Lane`]).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct NeighborSpan<L = u32> {
    /// The neighbour lane.
    pub lane: L,
    /// This lane's segments beside it.
    pub along: std::ops::Range<u32>,
    /// The neighbour's segments beside this lane.
    pub beside: std::ops::Range<u32>,
}

/// Counts of what the map reader dropped or repaired (docs/reference.md §2.2: a lane id that
/// a lane names but the map lacks is dropped from that relation and counted).
/// Fields in name order: the order the manifest has always listed them in.
#[derive(Debug, Clone, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct MapCounts {
    /// predecessor / successor / neighbour references to lanes the map lacks.
    pub dropped_lane_references: usize,
    /// Lanes dropped because a way names a missing node or has fewer than two nodes.
    pub dropped_lanes: usize,
    pub lanes: usize,
    /// Argoverse 1: the XML nodes; Argoverse 2: the lanes' centerline waypoints.
    pub nodes: usize,
    /// Lane-graph links given only on one side (A lists B as successor but B does not list A
    /// as predecessor, or the reverse); the graph holds both directions.
    pub one_sided_links: usize,
    pub segments: usize,
}

/// What a scene manifest records about the maps its scenes were built on (`maps`): a later
/// run into the same output must find the same. Fields in name order, as written.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
#[serde(untagged)]
pub enum MapsIdentity {
    /// One map per input (Argoverse 2): where each input's map is, and that its SHA-256 is in
    /// each shard's report.
    PerInput {
        /// The heading change beyond which a lane without a given turn turns, degrees.
        derived_turn_threshold_deg: f64,
        /// The map file of an input, as a pattern (`<id>/log_map_archive_<id>.json`).
        per_input: String,
        /// Where the SHA-256 of each input's map is recorded.
        sha256: String,
    },
    /// Maps shared by city (Argoverse 1): every city the dataset has, with its map, or None
    /// where the map directory lacks it.
    PerCity(std::collections::BTreeMap<String, Option<CityMap>>),
}

/// A city map as a manifest records it.
#[derive(Debug, Clone, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct CityMap {
    pub counts: MapCounts,
    /// The file name, without its directory (the same maps may be reached by another path).
    pub file: Option<String>,
    pub sha256: String,
}

/// A lane as a map reader found it, before the lane graph is resolved: the lane (its
/// neighbours and first segment still unset) and the lane ids it names.
#[derive(Debug, Clone)]
pub struct LaneRefs {
    pub lane: Lane,
    pub predecessors: Vec<i64>,
    pub successors: Vec<i64>,
    pub left: Option<i64>,
    pub right: Option<i64>,
    /// Neighbours along part of the lane ([`Lane::left_spans`]), by lane id.
    pub left_spans: Vec<NeighborSpan<i64>>,
    pub right_spans: Vec<NeighborSpan<i64>>,
}

/// The lanes with their neighbours resolved to map lane indices and their segments numbered
/// lane after lane, and the successor links `(from, to)`, sorted, each once whether one lane
/// lists it or both (a link listed on one side only is counted in `counts.one_sided_links`).
/// A predecessor, successor or neighbour naming a lane that is not among `read` is dropped and
/// counted in `counts.dropped_lane_references`, and so is a neighbour span whose stretch of
/// either lane is empty once clamped to that lane's segments. Every map reader ends with this.
pub fn resolve_lane_refs(read: Vec<LaneRefs>, counts: &mut MapCounts) -> (Vec<Lane>, Vec<(u32, u32)>) {
    let index: std::collections::HashMap<i64, u32> = read.iter().enumerate().map(|(i, l)| (l.lane.id, i as u32)).collect();
    let segments: Vec<u32> = read.iter().map(|l| l.lane.num_segments() as u32).collect();
    let resolve_ref = |id: i64, counts: &mut MapCounts| -> Option<u32> {
        let r = index.get(&id).copied();
        if r.is_none() {
            counts.dropped_lane_references += 1;
        }
        r
    };
    let mut links = Vec::new();
    let mut lanes = Vec::with_capacity(read.len());
    let mut first_segment = 0u32;
    for (i, r) in read.into_iter().enumerate() {
        let i = i as u32;
        for &s in &r.successors {
            if let Some(j) = resolve_ref(s, counts) {
                links.push((i, j));
            }
        }
        for &p in &r.predecessors {
            if let Some(j) = resolve_ref(p, counts) {
                links.push((j, i));
            }
        }
        let mut lane = r.lane;
        lane.left_neighbor = r.left.and_then(|id| resolve_ref(id, counts));
        lane.right_neighbor = r.right.and_then(|id| resolve_ref(id, counts));
        let own = lane.num_segments() as u32;
        let spans = |read: Vec<NeighborSpan<i64>>, counts: &mut MapCounts| -> Vec<NeighborSpan> {
            let mut out = Vec::with_capacity(read.len());
            for s in read {
                let Some(j) = resolve_ref(s.lane, counts) else { continue };
                let clamp = |r: std::ops::Range<u32>, n: u32| r.start.min(n)..r.end.min(n);
                let (along, beside) = (clamp(s.along, own), clamp(s.beside, segments[j as usize]));
                if along.is_empty() || beside.is_empty() {
                    counts.dropped_lane_references += 1;
                    continue;
                }
                out.push(NeighborSpan { lane: j, along, beside });
            }
            out
        };
        lane.left_spans = spans(r.left_spans, counts);
        lane.right_spans = spans(r.right_spans, counts);
        lane.first_segment = first_segment;
        first_segment += lane.num_segments() as u32;
        lanes.push(lane);
    }
    links.sort_unstable();
    let total = links.len();
    links.dedup();
    // A link listed on both sides appears twice before dedup; once means one-sided.
    counts.one_sided_links = 2 * links.len() - total;
    (lanes, links)
}

/// Spatial entry of one lane: its axis-aligned bounding box and map lane index.
type LaneBox = GeomWithData<Rectangle<[f64; 2]>, u32>;
/// Spatial entry of one centerline segment and its global segment index.
type SegmentEntry = GeomWithData<Line<f64>, u32>;

/// A lane map with its lane graph and spatial indexes.
pub struct LaneMap {
    pub city: String,
    pub source: PathBuf,
    /// SHA-256 of the map file's bytes (set by the reader; recorded in manifests).
    pub source_sha256: String,
    /// Sorted by lane id, so map lane index order is lane id order.
    pub lanes: Vec<Lane>,
    /// Lane-graph successor links between map lane indices (predecessors are the incoming links).
    pub graph: DiGraphMap<u32, ()>,
    predecessors: Vec<Vec<u32>>,
    successors: Vec<Vec<u32>>,
    /// Map lane index of each global segment.
    pub segment_lane: Vec<u32>,
    lane_tree: RTree<LaneBox>,
    /// Built on the first [`LaneMap::nearest_segment`] (a WOMD scene seldom asks: its tracks
    /// carry headings); the overlap pairs are found without it ([`segment_grid`]).
    segment_tree: OnceLock<RTree<SegmentEntry>>,
    /// For each global segment, the segments of other lanes closer than `overlap_distance`,
    /// as (map lane, segment index within that lane).
    overlap_offsets: Vec<u32>,
    overlap_targets: Vec<[u32; 2]>,
    pub overlap_distance: f64,
    pub counts: MapCounts,
    /// Lanes the reader dropped, with lane id, line and reason.
    pub rejections: Vec<Rejection>,
    /// What the map has besides its lanes, for pictures, as far as the reader keeps it while
    /// building the map (Argoverse 2: crossings and drivable areas; WOMD: crosswalks; the
    /// rest of WOMD's is read for a picture, `dataset::DatasetKind::map_drawables`).
    pub drawables: MapDrawables,
}

impl std::fmt::Debug for LaneMap {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LaneMap").field("city", &self.city).field("source", &self.source).field("counts", &self.counts).finish()
    }
}

impl LaneMap {
    /// Builds the indexes over lanes that are already validated and sorted by id.
    /// `links` are successor links (from, to) between lane indices, `overlap_distance` is th_o.
    pub fn build(
        city: String,
        source: PathBuf,
        lanes: Vec<Lane>,
        links: &[(u32, u32)],
        overlap_distance: f64,
        counts: MapCounts,
        rejections: Vec<Rejection>,
    ) -> Self {
        let n = lanes.len();
        let mut graph = DiGraphMap::<u32, ()>::with_capacity(n, links.len());
        for i in 0..n as u32 {
            graph.add_node(i);
        }
        for &(a, b) in links {
            graph.add_edge(a, b, ());
        }
        let sorted = |i: u32, dir: Direction| {
            let mut v: Vec<u32> = graph.neighbors_directed(i, dir).collect();
            v.sort_unstable();
            v
        };
        let predecessors = (0..n as u32).map(|i| sorted(i, Direction::Incoming)).collect();
        let successors = (0..n as u32).map(|i| sorted(i, Direction::Outgoing)).collect();

        let mut segment_lane = Vec::new();
        let mut boxes = Vec::with_capacity(n);
        for (li, lane) in lanes.iter().enumerate() {
            // Indexed by a box that any rotation of the lane's own box stays inside (see
            // `lanes_near`): centre c, half side √2·r, r the half diagonal.
            let (lo, hi) = bounding_box(&lane.centerline);
            let c = [(lo[0] + hi[0]) / 2.0, (lo[1] + hi[1]) / 2.0];
            let reach = std::f64::consts::SQRT_2 * 0.5 * ((hi[0] - lo[0]).hypot(hi[1] - lo[1]));
            boxes.push(GeomWithData::new(Rectangle::from_corners([c[0] - reach, c[1] - reach], [c[0] + reach, c[1] + reach]), li as u32));
            segment_lane.extend(std::iter::repeat_n(li as u32, lane.centerline.len().saturating_sub(1)));
        }
        let lane_tree = RTree::bulk_load(boxes);
        let (overlap_offsets, overlap_targets) = overlap_candidates(&segment_lane, &lanes, overlap_distance);
        let mut counts = counts;
        counts.lanes = n;
        counts.segments = segment_lane.len();
        LaneMap {
            city,
            source,
            source_sha256: String::new(),
            lanes,
            graph,
            predecessors,
            successors,
            segment_lane,
            lane_tree,
            segment_tree: OnceLock::new(),
            overlap_offsets,
            overlap_targets,
            overlap_distance,
            counts,
            rejections,
            drawables: MapDrawables::default(),
        }
    }

    pub fn lane_index(&self, lane_id: i64) -> Option<u32> {
        self.lanes.binary_search_by_key(&lane_id, |l| l.id).ok().map(|i| i as u32)
    }

    /// Predecessor lanes (map lane indices, ascending).
    pub fn predecessors(&self, lane: u32) -> &[u32] {
        &self.predecessors[lane as usize]
    }

    /// Successor lanes (map lane indices, ascending).
    pub fn successors(&self, lane: u32) -> &[u32] {
        &self.successors[lane as usize]
    }

    /// A superset of the lanes whose bounding box, taken in any frame rotated about `center`,
    /// meets the square of half side `half_size` around `center`.
    ///
    /// A lane's points lie within r (its half diagonal) of its box centre c; in a rotated frame
    /// its box then lies within the square of half side r around c, and meeting the ROI implies
    /// |c − center|₂ ≤ √2·(half_size + r), hence the boxes of half side √2·r around c (indexed)
    /// and √2·half_size around `center` (queried) meet.
    pub fn lanes_near(&self, center: [f64; 2], half_size: f64) -> impl Iterator<Item = u32> + '_ {
        let q = std::f64::consts::SQRT_2 * half_size;
        self.lane_tree
            .locate_in_envelope_intersecting(AABB::from_corners([center[0] - q, center[1] - q], [center[0] + q, center[1] + q]))
            .map(|b| b.data)
    }

    /// The segment nearest to `p` within `max_distance`: (global segment index, distance).
    pub fn nearest_segment(&self, p: [f64; 2], max_distance: f64) -> Option<(u32, f64)> {
        let mut best: Option<(u32, f64)> = None;
        let tree = self.segment_tree.get_or_init(|| RTree::bulk_load(segment_entries(&self.lanes)));
        for s in tree.locate_within_distance(Point::new(p[0], p[1]), max_distance * max_distance) {
            let d =
                crate::util::geometry::point_segment_distance(p, [s.geom().start.x, s.geom().start.y], [s.geom().end.x, s.geom().end.y]);
            // Ties go to the lower segment index, whatever order the tree yields.
            if best.is_none_or(|(bi, bd)| d < bd || (d == bd && s.data < bi)) {
                best = Some((s.data, d));
            }
        }
        best.filter(|&(_, d)| d <= max_distance)
    }

    /// Endpoints of a global segment.
    pub fn segment(&self, g: u32) -> ([f64; 2], [f64; 2]) {
        let lane = &self.lanes[self.segment_lane[g as usize] as usize];
        let i = (g - lane.first_segment) as usize;
        (lane.centerline[i], lane.centerline[i + 1])
    }

    /// Segments of other lanes that come closer than th_o to global segment `g`, as (map lane,
    /// segment index within it), ascending (the global segment order).
    pub fn overlap_candidates(&self, g: u32) -> &[[u32; 2]] {
        let (a, b) = (self.overlap_offsets[g as usize], self.overlap_offsets[g as usize + 1]);
        &self.overlap_targets[a as usize..b as usize]
    }

    pub fn path(&self) -> &Path {
        &self.source
    }
}

/// The turn of a lane at an intersection from its centerline: the signed heading change from
/// its first segment to its last, summed segment by segment (so that a U-turn reads +180°, not
/// ±180° by chance). LEFT when it exceeds `threshold_deg` counter-clockwise, RIGHT clockwise,
/// else NONE; zero-length segments are skipped, and a centerline without two distinct points
/// is NONE.
pub fn turn_from_geometry(centerline: &[[f64; 2]], threshold_deg: f64) -> TurnDirection {
    let mut previous: Option<f64> = None;
    let mut change = 0.0;
    for w in centerline.windows(2) {
        let (dx, dy) = (w[1][0] - w[0][0], w[1][1] - w[0][1]);
        if dx.hypot(dy) <= 1e-9 {
            continue;
        }
        let heading = dy.atan2(dx);
        if let Some(p) = previous {
            change += wrap_angle(heading - p);
        }
        previous = Some(heading);
    }
    let change = change.to_degrees();
    if change > threshold_deg {
        TurnDirection::Left
    } else if change < -threshold_deg {
        TurnDirection::Right
    } else {
        TurnDirection::None
    }
}

/// Axis-aligned bounding box of a point list (non-empty).
pub fn bounding_box(points: &[[f64; 2]]) -> ([f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 2];
    let mut hi = [f64::NEG_INFINITY; 2];
    for p in points {
        for k in 0..2 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    (lo, hi)
}

/// Whether segments `a` and `b` come closer than `th` (strictly), as geo's robust
/// segment-segment distance decides. Two cheap bounds settle most pairs first: the gap between
/// the segments' boxes never exceeds their distance, and the nearest endpoint-to-segment
/// distance never falls below it. Only a pair whose bounds leave `th` within [`BOUND_MARGIN_M`]
/// (or that may cross) goes to geo, so the answer is geo's wherever rounding could matter.
fn closer_than(a: &Line<f64>, b: &Line<f64>, th: f64) -> bool {
    let gap = |lo_a: f64, hi_a: f64, lo_b: f64, hi_b: f64| (lo_b - hi_a).max(lo_a - hi_b).max(0.0);
    let gx = gap(a.start.x.min(a.end.x), a.start.x.max(a.end.x), b.start.x.min(b.end.x), b.start.x.max(b.end.x));
    let gy = gap(a.start.y.min(a.end.y), a.start.y.max(a.end.y), b.start.y.min(b.end.y), b.start.y.max(b.end.y));
    let reach = th + BOUND_MARGIN_M;
    if gx * gx + gy * gy >= reach * reach {
        return false;
    }
    use crate::util::geometry::point_segment_distance as to_segment;
    let (a0, a1, b0, b1) = ([a.start.x, a.start.y], [a.end.x, a.end.y], [b.start.x, b.start.y], [b.end.x, b.end.y]);
    let endpoints = to_segment(a0, b0, b1).min(to_segment(a1, b0, b1)).min(to_segment(b0, a0, a1)).min(to_segment(b1, a0, a1));
    if endpoints < th - BOUND_MARGIN_M {
        return true;
    }
    Euclidean.distance(a, b) < th
}

/// How far from th_o a cheap bound of [`closer_than`] must be to decide without geo, m: far
/// above the rounding of either computation (about 1e-12 m at city coordinates).
const BOUND_MARGIN_M: f64 = 1e-6;

/// The centreline segments of `lanes` in global segment order, each with its global index.
fn segment_entries(lanes: &[Lane]) -> Vec<SegmentEntry> {
    lanes
        .iter()
        .flat_map(|lane| lane.centerline.windows(2).map(|w| Line::new(w[0], w[1])))
        .enumerate()
        .map(|(g, line)| GeomWithData::new(line, g as u32))
        .collect()
}

/// Segment pairs of different lanes whose segments come closer than `th` (strictly), as a CSR
/// over global segment indices. Exact distances use geo's robust segment-segment distance.
/// The candidates are the segments whose boxes meet the segment's box grown by `th` on every
/// side (`AABB::intersects`, as an R-tree's envelope search would find them), looked up in a
/// [`segment_grid::SegmentGrid`].
fn overlap_candidates(segment_lane: &[u32], lanes: &[Lane], th: f64) -> (Vec<u32>, Vec<[u32; 2]>) {
    let lines: Vec<Line<f64>> = lanes.iter().flat_map(|lane| lane.centerline.windows(2).map(|w| Line::new(w[0], w[1]))).collect();
    let envelopes: Vec<AABB<Point<f64>>> = lines.iter().map(RTreeObject::envelope).collect();
    let corners: Vec<([f64; 2], [f64; 2])> =
        envelopes.iter().map(|e| ([e.lower().x(), e.lower().y()], [e.upper().x(), e.upper().y()])).collect();
    let grid = segment_grid::SegmentGrid::new(&corners, 2.0 * th);
    let mut seen = vec![u32::MAX; lines.len()];
    let mut offsets = Vec::with_capacity(lines.len() + 1);
    let mut targets = Vec::new();
    offsets.push(0u32);
    let mut found: Vec<u32> = Vec::new();
    for (g, line) in lines.iter().enumerate() {
        let lo = Point::new(line.start.x.min(line.end.x) - th, line.start.y.min(line.end.y) - th);
        let hi = Point::new(line.start.x.max(line.end.x) + th, line.start.y.max(line.end.y) + th);
        let query = AABB::from_corners(lo, hi);
        found.clear();
        grid.candidates([lo.x(), lo.y()], [hi.x(), hi.y()], &mut seen, g as u32, |c| {
            let c = c as usize;
            if segment_lane[c] == segment_lane[g] || !envelopes[c].intersects(&query) {
                return;
            }
            if closer_than(line, &lines[c], th) {
                found.push(c as u32);
            }
        });
        found.sort_unstable();
        targets.extend(found.iter().map(|&c| {
            let l = segment_lane[c as usize];
            [l, c - lanes[l as usize].first_segment]
        }));
        offsets.push(targets.len() as u32);
    }
    (offsets, targets)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(a: [f64; 2], b: [f64; 2]) -> Line<f64> {
        Line::new(a, b)
    }

    #[test]
    fn closer_than_agrees_with_the_exact_distance_on_both_sides_of_the_threshold() {
        let a = line([0.0, 0.0], [2.0, 0.0]);
        // crossing (distance 0, no endpoint near the other segment), parallel at 0.5, 1.0, 1.5
        assert!(closer_than(&a, &line([1.0, -3.0], [1.0, 3.0]), 1.0));
        assert!(closer_than(&a, &line([0.0, 0.5], [2.0, 0.5]), 1.0));
        assert!(!closer_than(&a, &line([0.0, 1.0], [2.0, 1.0]), 1.0), "strictly closer");
        assert!(!closer_than(&a, &line([0.0, 1.5], [2.0, 1.5]), 1.0));
        // end to end along the diagonal: 0.6 · √2 ≈ 0.849 < 1 although both axis gaps are 0.6,
        // and 0.8 · √2 ≈ 1.131 > 1 inside the box query's reach
        assert!(closer_than(&a, &line([2.6, 0.6], [4.0, 2.0]), 1.0));
        assert!(!closer_than(&a, &line([2.8, 0.8], [4.0, 2.0]), 1.0));
        // a zero-length segment 0.999 and 1.001 away
        assert!(closer_than(&a, &line([1.0, 0.999], [1.0, 0.999]), 1.0));
        assert!(!closer_than(&a, &line([1.0, 1.001], [1.0, 1.001]), 1.0));
        // within the margin of th the answer is geo's
        for d in [1.0 - 1e-9, 1.0, 1.0 + 1e-9] {
            let b = line([0.5, d], [1.5, d]);
            assert_eq!(closer_than(&a, &b, 1.0), Euclidean.distance(&a, &b) < 1.0, "{d}");
        }
    }
}
