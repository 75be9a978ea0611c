//! Hand-built toy maps where every relation is known (docs/reference.md §3, paper Table 1).
//!
//! Layout (city frame = scene frame: origin 0, heading +x), vector indices in brackets:
//!
//! ```text
//!  lane 20  y=3.5   [12][13][14][15]                  (lane 10's and 11's left neighbour)
//!  lane 10  y=0     [0][1][2][3] → lane 11 [4][5][6][7] ─┬→ lane 12 [8][9]     (straight)
//!                                                        └→ lane 13 [10][11]   (bends right)
//!  lanes 30 [16][17] and 31 [18][19] both → lane 32 [20][21]    (a merge, around y=100)
//!  lane 40 [22][23] (x=200, northbound) crosses lane 41 [24][25] (y=0, eastbound)
//! ```
//! Lanes 10+11 form an 8-vector chain: 6 hops are listed, the 7th (7 → 0) is not.

mod common;

use common::{ToyLane, lane, parse_toy_map, toy_map_xml};
use htkit::config::{AdjacencyConfig, SceneConfig};
use htkit::dataset::av1::xml::parse_city_map;
use htkit::map::LaneMap;
use htkit::scene::adjacency::{Edge, relations};
use htkit::scene::lanes::{lane_vectors, lanes_in_roi};
use htkit::util::geometry::SceneFrame;
use std::path::Path;

fn toy_lanes() -> Vec<ToyLane> {
    let xs = |x0: f64, n: usize, y: f64| (0..=n).map(|i| [x0 + 10.0 * i as f64, y]).collect::<Vec<_>>();
    let mut l10 = lane(10, &xs(0.0, 4, 0.0));
    l10.successors = vec![11];
    l10.left = Some(20);
    let mut l11 = lane(11, &xs(40.0, 4, 0.0));
    l11.predecessors = vec![10];
    l11.successors = vec![12, 13];
    l11.left = Some(20);
    let mut l12 = lane(12, &xs(80.0, 2, 0.0));
    l12.predecessors = vec![11];
    let mut l13 = lane(13, &[[80.0, 0.0], [90.0, -5.0], [100.0, -10.0]]);
    l13.predecessors = vec![11];
    l13.turn = "RIGHT";
    l13.intersection = true;
    let mut l20 = lane(20, &xs(0.0, 4, 3.5));
    l20.right = Some(10);
    let l30 = lane(30, &[[0.0, 100.0], [10.0, 100.0], [20.0, 100.0]]);
    let l31 = lane(31, &[[0.0, 110.0], [10.0, 105.0], [20.0, 100.0]]);
    // Only lane 32 names the link: the reader must add the other side.
    let mut l32 = lane(32, &[[20.0, 100.0], [30.0, 100.0], [40.0, 100.0]]);
    l32.predecessors = vec![30, 31];
    let l40 = lane(40, &[[200.0, -15.0], [200.0, 5.0], [200.0, 25.0]]);
    let mut l41 = lane(41, &[[185.0, 0.0], [205.0, 0.0], [225.0, 0.0]]);
    l41.successors = vec![999]; // a lane the map lacks: dropped and counted
    vec![l10, l11, l12, l13, l20, l30, l31, l32, l40, l41]
}

fn toy_map() -> LaneMap {
    parse_toy_map("toy.xml", &toy_lanes())
}

fn all_relations(map: &LaneMap) -> htkit::scene::Relations {
    let frame = SceneFrame::new([0.0, 0.0], 0.0);
    let lanes: Vec<u32> = (0..map.lanes.len() as u32).collect();
    let vectors = lane_vectors(map, &lanes, &frame);
    assert_eq!(vectors.len(), 26);
    relations(map, &lanes, &vectors, &AdjacencyConfig::default())
}

fn edges(pairs: &[(u32, u32)]) -> Vec<Edge> {
    pairs.iter().map(|&(u, v)| [u, v]).collect()
}

#[test]
fn map_reader_counts_repairs() {
    let map = toy_map();
    assert_eq!(map.counts.lanes, 10);
    assert_eq!(map.counts.segments, 26);
    assert_eq!(map.counts.dropped_lane_references, 1, "successor 999 is not in the map");
    assert_eq!(map.counts.one_sided_links, 2, "30→32 and 31→32 are named by lane 32 only");
    let i32_ = map.lane_index(32).unwrap();
    let preds: Vec<i64> = map.predecessors(i32_).iter().map(|&i| map.lanes[i as usize].id).collect();
    assert_eq!(preds, [30, 31]);
    let i30 = map.lane_index(30).unwrap();
    assert_eq!(map.successors(i30), [i32_]);
}

#[test]
fn predecessors_are_exact_k_hops() {
    let rel = all_relations(&toy_map());
    assert_eq!(
        rel.pre(1),
        edges(&[
            (1, 0),
            (2, 1),
            (3, 2),
            (4, 3),
            (5, 4),
            (6, 5),
            (7, 6),
            (8, 7),
            (9, 8),
            (10, 7),
            (11, 10),
            (13, 12),
            (14, 13),
            (15, 14),
            (17, 16),
            (19, 18),
            (20, 17),
            (20, 19),
            (21, 20),
            (23, 22),
            (25, 24),
        ])
    );
    assert_eq!(
        rel.pre(2),
        edges(&[
            (2, 0),
            (3, 1),
            (4, 2),
            (5, 3),
            (6, 4),
            (7, 5),
            (8, 6),
            (9, 7),
            (10, 6),
            (11, 7),
            (14, 12),
            (15, 13),
            (20, 16),
            (20, 18),
            (21, 17),
            (21, 19),
        ])
    );
    assert_eq!(rel.pre(3).iter().filter(|e| e[0] == 21).count(), 2, "21 ← 20 ← {{17, 19}} ← {{16, 18}}");
    // The 8-vector chain 0..7 and its branches: the 6th hop is listed, the 7th (7 → 0) nowhere.
    assert_eq!(rel.pre(6), edges(&[(6, 0), (7, 1), (8, 2), (9, 3), (10, 2), (11, 3)]));
    for k in 1..=6 {
        assert!(!rel.pre(k).contains(&[7, 0]), "7 → 0 is 7 hops, not {k}");
    }
}

#[test]
fn successors_are_predecessors_reversed() {
    let rel = all_relations(&toy_map());
    for k in 1..=6 {
        let mut rev: Vec<Edge> = rel.pre(k).iter().map(|e| [e[1], e[0]]).collect();
        rev.sort_unstable();
        assert_eq!(rel.suc(k), rev, "suc_{k}");
    }
    assert_eq!(rel.suc(1).iter().filter(|e| e[0] == 7).collect::<Vec<_>>(), [&[7, 8], &[7, 10]], "the fork");
    assert_eq!(rel.suc(6), edges(&[(0, 6), (1, 7), (2, 8), (2, 10), (3, 9), (3, 11)]));
}

#[test]
fn left_and_right_neighbours() {
    let rel = all_relations(&toy_map());
    // Lane 11's left neighbour (lane 20) is more than 6 m from every vector of lane 11.
    assert_eq!(rel.left(), edges(&[(0, 12), (1, 13), (2, 14), (3, 15)]));
    // Lane 20's right candidates are lane 10 and its successor 11: 15 → 3 (3.5 m) beats 15 → 4.
    assert_eq!(rel.right(), edges(&[(12, 0), (13, 1), (14, 2), (15, 3)]));
}

#[test]
fn merge_and_overlap() {
    let rel = all_relations(&toy_map());
    assert_eq!(rel.merge(), edges(&[(7, 8), (7, 10), (8, 7), (10, 7), (17, 20), (19, 20), (20, 17), (20, 19)]));
    // 3 → 4 touch but are a plain 1-to-1 link: not an overlap. The two branches of the fork
    // (8, 10), the two inflows of the merge (17, 19) and the crossing (22, 24) are.
    assert_eq!(
        rel.overlap(),
        edges(&[
            (7, 8),
            (7, 10),
            (8, 7),
            (8, 10),
            (10, 7),
            (10, 8),
            (17, 19),
            (17, 20),
            (19, 17),
            (19, 20),
            (20, 17),
            (20, 19),
            (22, 24),
            (24, 22),
        ])
    );
    for m in rel.merge() {
        assert!(rel.overlap().contains(m), "merge {m:?} must be an overlap");
    }
}

#[test]
fn overlap_threshold_is_strict_and_configurable() {
    // At th_o = 5 the crossing also pairs 22–25 and 23–24 (exactly 5 m apart): still excluded
    // because the threshold is strict; at 5.01 they are included.
    let xml = toy_map_xml(&toy_lanes());
    for (th, expect) in [(5.0, false), (5.01, true)] {
        let map = parse_city_map(xml.as_bytes(), Path::new("toy.xml"), "PIT", th).unwrap();
        let frame = SceneFrame::new([0.0, 0.0], 0.0);
        let lanes: Vec<u32> = (0..map.lanes.len() as u32).collect();
        let vectors = lane_vectors(&map, &lanes, &frame);
        let cfg = AdjacencyConfig { overlap_distance: th, ..AdjacencyConfig::default() };
        let rel = relations(&map, &lanes, &vectors, &cfg);
        assert_eq!(rel.overlap().contains(&[22, 25]), expect, "th_o = {th}");
        assert_eq!(rel.overlap().contains(&[23, 24]), expect, "th_o = {th}");
    }
}

#[test]
fn vector_features_and_lane_order() {
    let map = toy_map();
    let frame = SceneFrame::new([0.0, 0.0], 0.0);
    let lanes: Vec<u32> = (0..map.lanes.len() as u32).collect();
    let v = lane_vectors(&map, &lanes, &frame);
    assert_eq!((v[4].lane_id, v[4].index_in_lane), (11, 0));
    assert_eq!(v[0].position, [5.0, 0.0]);
    assert_eq!(v[0].features(), [10.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
    let f = v[10].features();
    assert_eq!((f[0], f[1]), (10.0, -5.0));
    assert!((f[2] - (-0.5f32).atan()).abs() < 1e-6);
    assert_eq!(&f[3..], [-1.0, 1.0, 1.0], "RIGHT turn, traffic control, intersection");
    // A rotated frame rotates the vectors: heading north makes lane 10 point to -y.
    let north = SceneFrame::new([0.0, 0.0], std::f64::consts::FRAC_PI_2);
    let r = lane_vectors(&map, &lanes, &north);
    assert!((r[0].delta[0]).abs() < 1e-5 && (r[0].delta[1] + 10.0).abs() < 1e-5);
}

#[test]
fn roi_keeps_whole_lanes_whose_box_meets_it() {
    let map = toy_map();
    let cfg = SceneConfig { roi_half_size: 12.0, ..SceneConfig::default() };
    // ROI [-12, 12]² around the origin: lanes 10 (x 0..40) and 20 (x 0..40, y 3.5) meet it.
    let got: Vec<i64> =
        lanes_in_roi(&map, &SceneFrame::new([0.0, 0.0], 0.0), cfg.roi_half_size).iter().map(|&i| map.lanes[i as usize].id).collect();
    assert_eq!(got, [10, 20]);
    // Around (50, 0): lane 11 (x 40..80), and lanes 10 and 20, whose boxes end at x = 40.
    let got: Vec<i64> = lanes_in_roi(&map, &SceneFrame::new([50.0, 0.0], 0.0), 12.0).iter().map(|&i| map.lanes[i as usize].id).collect();
    assert_eq!(got, [10, 11, 20]);
    // Rotated 45° around (220, 0): both crossing lanes' scene-frame boxes meet the ROI.
    let f = SceneFrame::new([220.0, 0.0], std::f64::consts::FRAC_PI_4);
    let got: Vec<i64> = lanes_in_roi(&map, &f, 12.0).iter().map(|&i| map.lanes[i as usize].id).collect();
    assert_eq!(got, [40, 41]);
}

/// left / right as LaneGCN: a neighbour lane outside the scene gives no candidates, even when
/// its successor is in the scene and near.
///
/// ```text
///  lane 2 (A's left, y=2)   0..20          → lane 3 (B's left, y=2) 20..40
///  lane 0 (A, y=0)          0..20 [0..3]   → lane 1 (B, y=0)        20..40 [4..7]
/// ```
#[test]
fn a_neighbour_lane_outside_the_scene_gives_no_left_vectors() {
    let xs = |x0: f64, y: f64| (0..=4).map(|i| [x0 + 5.0 * i as f64, y]).collect::<Vec<_>>();
    let mut a = lane(100, &xs(0.0, 0.0));
    a.successors = vec![101];
    a.left = Some(102);
    let mut b = lane(101, &xs(20.0, 0.0));
    b.predecessors = vec![100];
    b.left = Some(103);
    let mut na = lane(102, &xs(0.0, 2.0));
    na.successors = vec![103];
    let mut nb = lane(103, &xs(20.0, 2.0));
    nb.predecessors = vec![102];
    let map = parse_toy_map("toy.xml", &[a, b, na, nb]);
    let frame = SceneFrame::new([0.0, 0.0], 0.0);
    let idx = |id: i64| map.lane_index(id).unwrap();
    let left_of = |lanes: &[u32]| {
        let vectors = lane_vectors(&map, lanes, &frame);
        relations(&map, lanes, &vectors, &AdjacencyConfig::default()).left().to_vec()
    };
    // All four lanes: A's vectors 0..3 see lane 102 (vectors 8..11) 2 m to the left, B's
    // vectors 4..7 see lane 103 (12..15).
    let all: Vec<u32> = [idx(100), idx(101), idx(102), idx(103)].to_vec();
    assert_eq!(left_of(&all), edges(&[(0, 8), (1, 9), (2, 10), (3, 11), (4, 12), (5, 13), (6, 14), (7, 15)]));
    // Lane 102 outside the scene: A gets no left vector, although lane 103 (102's successor)
    // is in the scene and A's last vector lies within 6 m of 103's first; B keeps its own.
    let without: Vec<u32> = [idx(100), idx(101), idx(103)].to_vec();
    assert_eq!(left_of(&without), edges(&[(4, 8), (5, 9), (6, 10), (7, 11)]));
}
