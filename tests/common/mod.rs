//! Shared test helpers: paths to the shared Argoverse data and a toy vector-map writer.
#![allow(dead_code)]

use std::path::PathBuf;

/// `../shared/data/argoverse1` beside the repository.
pub fn av1() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse1")
}

pub fn map_dir() -> PathBuf {
    av1().join("maps/derived_vector_maps")
}

pub fn csv_dir(name: &str) -> PathBuf {
    av1().join("csv").join(name)
}

/// One lane of a toy map.
pub struct ToyLane {
    pub id: i64,
    pub points: Vec<[f64; 2]>,
    pub successors: Vec<i64>,
    pub predecessors: Vec<i64>,
    pub left: Option<i64>,
    pub right: Option<i64>,
    pub turn: &'static str,
    pub intersection: bool,
}

pub fn lane(id: i64, points: &[[f64; 2]]) -> ToyLane {
    ToyLane {
        id,
        points: points.to_vec(),
        successors: vec![],
        predecessors: vec![],
        left: None,
        right: None,
        turn: "NONE",
        intersection: false,
    }
}

/// The XML text of a toy map in the Argoverse format (nodes first, then ways).
pub fn toy_map_xml(lanes: &[ToyLane]) -> String {
    let mut s = String::from("<ArgoverseVectorMap>\n");
    let mut node = 0;
    let mut refs = Vec::new();
    for l in lanes {
        let mut r = Vec::new();
        for p in &l.points {
            s.push_str(&format!("  <node id=\"{node}\" x=\"{}\" y=\"{}\" />\n", p[0], p[1]));
            r.push(node);
            node += 1;
        }
        refs.push(r);
    }
    for (l, r) in lanes.iter().zip(refs) {
        let b = |v: bool| if v { "True" } else { "False" };
        let n = |v: Option<i64>| v.map_or("None".to_string(), |x| x.to_string());
        s.push_str(&format!("  <way lane_id=\"{}\">\n", l.id));
        s.push_str(&format!("    <tag k=\"has_traffic_control\" v=\"{}\" />\n", b(l.intersection)));
        s.push_str(&format!("    <tag k=\"turn_direction\" v=\"{}\" />\n", l.turn));
        s.push_str(&format!("    <tag k=\"is_intersection\" v=\"{}\" />\n", b(l.intersection)));
        s.push_str(&format!("    <tag k=\"l_neighbor_id\" v=\"{}\" />\n", n(l.left)));
        s.push_str(&format!("    <tag k=\"r_neighbor_id\" v=\"{}\" />\n", n(l.right)));
        for id in r {
            s.push_str(&format!("    <nd ref=\"{id}\" />\n"));
        }
        for p in &l.predecessors {
            s.push_str(&format!("    <tag k=\"predecessor\" v=\"{p}\" />\n"));
        }
        for p in &l.successors {
            s.push_str(&format!("    <tag k=\"successor\" v=\"{p}\" />\n"));
        }
        s.push_str("  </way>\n");
    }
    s.push_str("</ArgoverseVectorMap>\n");
    s
}

/// A fresh empty directory under the target dir, unique per test name.
pub fn temp_dir(name: &str) -> PathBuf {
    let d = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).expect("create test dir");
    d
}

/// Argoverse 1's time base, which the toy sequences of the tests follow (20 + 30 frames).
pub const AV1: htkit::timebase::TimeBase = htkit::dataset::av1::TIME_BASE;
/// Frames of a whole Argoverse 1 sequence.
pub const FRAMES: usize = AV1.history_steps + AV1.future_steps;
