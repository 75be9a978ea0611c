//! The WOMD reader (docs/reference.md §7): a toy Scenario encoded here with prost, where every
//! value, vector and neighbour pair is known, and invariants on the three shared WOMD files
//! (`../shared/data/womd/`; the tests that need them skip with a note where it is absent).

use htkit::config::{AdjacencyConfig, SceneConfig};
use htkit::dataset::womd::proto::{
    self, BoundarySegment, DynamicMapState, FeatureData, LaneCenter, LaneNeighbor, MapFeature, MapPoint, ObjectState, Polygon,
    RequiredPrediction, Scenario, SignalState, StopSign, TrafficSignalLaneState,
};
use htkit::dataset::womd::tfrecord::{RecordReader, write_record};
use htkit::dataset::womd::{self, MapOptions, WomdScenario};
use htkit::map::TurnDirection;
use htkit::rejection::RejectKind;
use htkit::scene::adjacency::{Edge, relations};
use htkit::scene::lanes::lane_vectors;
use htkit::sequence::{ObjectClass, ObjectType, TrackCategory};
use htkit::util::geometry::SceneFrame;
use prost::Message;
use std::path::{Path, PathBuf};

/// `../shared/data/womd` beside the repository, or None (with a note) where it is absent.
fn womd_data() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/womd");
    if dir.is_dir() {
        Some(dir)
    } else {
        println!("skipped: no shared WOMD data at {}", dir.display());
        None
    }
}

fn point(x: f64, y: f64) -> MapPoint {
    MapPoint { x: Some(x), y: Some(y) }
}

/// Points 0.5 m apart along y = `y` from x = 0 to `length`.
fn straight(y: f64, length: f64) -> Vec<MapPoint> {
    (0..=(length / 0.5).round() as usize).map(|i| point(0.5 * i as f64, y)).collect()
}

fn neighbour(id: i64, own: (i32, i32), theirs: (i32, i32)) -> LaneNeighbor {
    LaneNeighbor {
        feature_id: Some(id),
        self_start_index: Some(own.0),
        self_end_index: Some(own.1),
        neighbor_start_index: Some(theirs.0),
        neighbor_end_index: Some(theirs.1),
    }
}

fn boundary() -> Vec<BoundarySegment> {
    vec![BoundarySegment { lane_start_index: Some(0), lane_end_index: Some(40), boundary_feature_id: Some(900), boundary_type: Some(1) }]
}

fn feature(id: i64, data: FeatureData) -> MapFeature {
    MapFeature { id: Some(id), feature_data: Some(data) }
}

fn state(x: f64, y: f64, valid: bool) -> ObjectState {
    ObjectState {
        center_x: Some(x),
        center_y: Some(y),
        length: Some(4.5),
        width: Some(2.0),
        heading: Some(0.1),
        velocity_x: Some(10.0),
        velocity_y: Some(0.0),
        valid: Some(valid),
    }
}

/// The toy scenario `toy`:
///
/// ```text
///  lane 200 (B)  y = 3.5   x 0..20, 41 points → vectors [10..19], 2 m each
///  lane 100 (A)  y = 0     x 0..20, 41 points → vectors [0..9]  → exit lane 300 (C, no boundaries: an intersection, turns left)
/// ```
/// A's left neighbour is B only for A's points 8..=24 (x 4..12 m) beside B's points 16..=32
/// (x 8..16 m); B's right neighbour is A for B's 16..=32 beside A's 8..=24. A also names lane
/// 999 (not in the scenario) as entry and road line 900 as a left neighbour: both dropped.
///
/// Tracks: 0 = id 7 vehicle (to predict, level 1, of interest), 1 = id 3 pedestrian (to
/// predict first, level 2; a gap at steps 4..=6), 2 = id 9 the SDC. Signals: lane 100 STOP
/// at steps 0..=7 then UNKNOWN (a dropout), lane 200 GO through the history and STOP in the
/// future (never read); a stop sign controls lane 300.
fn toy(steps: usize) -> Scenario {
    let lane_a = LaneCenter {
        speed_limit_mph: Some(25.0),
        r#type: Some(2),
        interpolating: Some(false),
        polyline: straight(0.0, 20.0),
        entry_lanes: vec![999],
        exit_lanes: vec![300],
        left_boundaries: boundary(),
        right_boundaries: vec![],
        left_neighbors: vec![neighbour(200, (8, 24), (16, 32)), neighbour(900, (0, 40), (0, 10))],
        right_neighbors: vec![],
    };
    let lane_b = LaneCenter {
        speed_limit_mph: Some(25.0),
        r#type: Some(3),
        interpolating: Some(false),
        polyline: straight(3.5, 20.0),
        entry_lanes: vec![],
        exit_lanes: vec![],
        left_boundaries: vec![],
        right_boundaries: boundary(),
        left_neighbors: vec![],
        right_neighbors: vec![neighbour(100, (16, 32), (8, 24))],
    };
    // A quarter circle to the left, radius 10, from (20, 0).
    let arc: Vec<MapPoint> = (0..=31)
        .map(|k| k as f64 * std::f64::consts::FRAC_PI_2 / 31.0)
        .map(|a| point(20.0 + 10.0 * a.sin(), 10.0 - 10.0 * a.cos()))
        .collect();
    let lane_c = LaneCenter { r#type: Some(2), polyline: arc, entry_lanes: vec![100], ..LaneCenter::default() };
    let crosswalk = Polygon { polygon: vec![point(25.0, -5.0), point(27.0, -5.0), point(27.0, 5.0), point(25.0, 5.0)] };
    let map_features = vec![
        feature(300, FeatureData::Lane(lane_c)),
        feature(100, FeatureData::Lane(lane_a)),
        feature(200, FeatureData::Lane(lane_b)),
        feature(900, FeatureData::RoadLine(proto::RoadLine { r#type: Some(1), polyline: vec![point(0.0, 1.75), point(20.0, 1.75)] })),
        feature(950, FeatureData::StopSign(StopSign { lane: vec![300], position: Some(point(21.0, -2.0)) })),
        feature(960, FeatureData::Crosswalk(crosswalk)),
    ];
    let signal = |lane: i64, s: SignalState| TrafficSignalLaneState { lane: Some(lane), state: Some(s as i32), stop_point: None };
    let dynamic_map_states = (0..steps)
        .map(|k| DynamicMapState {
            lane_states: vec![
                signal(100, if k <= 7 { SignalState::LaneStateStop } else { SignalState::LaneStateUnknown }),
                signal(200, if k <= 10 { SignalState::LaneStateGo } else { SignalState::LaneStateStop }),
            ],
        })
        .collect();
    let track = |id: i32, object_type: proto::ObjectType, at: &dyn Fn(usize) -> ObjectState| proto::Track {
        id: Some(id),
        object_type: Some(object_type as i32),
        states: (0..steps).map(at).collect(),
    };
    Scenario {
        scenario_id: Some("toy".into()),
        timestamps_seconds: (0..steps).map(|k| k as f64 * 0.1).collect(),
        current_time_index: Some(10),
        tracks: vec![
            track(7, proto::ObjectType::TypeVehicle, &|k| state(k as f64, 0.0, true)),
            track(3, proto::ObjectType::TypePedestrian, &|k| state(5.0, 10.0, !(4..=6).contains(&k))),
            track(9, proto::ObjectType::TypeVehicle, &|k| state(k as f64, 3.5, true)),
        ],
        dynamic_map_states,
        map_features,
        sdc_track_index: Some(2),
        objects_of_interest: vec![7, 99],
        tracks_to_predict: vec![
            RequiredPrediction { track_index: Some(1), difficulty: Some(2) },
            RequiredPrediction { track_index: Some(0), difficulty: Some(1) },
        ],
    }
}

/// A TFRecord file in a fresh temporary directory holding `payloads`.
fn tfrecord_file(name: &str, payloads: &[Vec<u8>]) -> PathBuf {
    let dir = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("htkit-womd-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let path = dir.join(format!("{name}.tfrecord"));
    let mut bytes = Vec::new();
    for p in payloads {
        write_record(&mut bytes, p).unwrap();
    }
    std::fs::write(&path, bytes).unwrap();
    path
}

fn read_one(path: &Path) -> WomdScenario {
    let mut all: Vec<_> = womd::scenarios(path, MapOptions::default()).collect();
    assert_eq!(all.len(), 1);
    all.remove(0).unwrap_or_else(|r| panic!("{r}"))
}

fn edges(pairs: &[(u32, u32)]) -> Vec<Edge> {
    pairs.iter().map(|&(u, v)| [u, v]).collect()
}

#[test]
fn the_toy_scenario_reads_into_its_sequence_and_roles() {
    let path = tfrecord_file("toy-seq", &[toy(91).encode_to_vec()]);
    let s = read_one(&path);
    let seq = &s.sequence;
    assert_eq!((seq.id.as_str(), seq.num_frames(), seq.tracks.len(), seq.time_base), ("toy", 91, 3, womd::TIME_BASE));
    assert!((seq.timestamps[10] - 1.0).abs() < 1e-12);
    let ids: Vec<&str> = seq.tracks.iter().map(|t| t.id.as_str()).collect();
    assert_eq!(ids, ["7", "3", "9"], "the file's order");
    let classes: Vec<_> = seq.tracks.iter().map(|t| (t.class, t.category, t.object_type)).collect();
    assert_eq!(
        classes,
        [
            (ObjectClass::Others, TrackCategory::Scored, ObjectType::Vehicle),
            (ObjectClass::Agent, TrackCategory::Focal, ObjectType::Pedestrian),
            (ObjectClass::Av, TrackCategory::Unscored, ObjectType::Vehicle),
        ]
    );
    let ped = &seq.tracks[1];
    let gap: Vec<usize> = (0..91).filter(|&k| !ped.valid[k]).collect();
    assert_eq!(gap, [4, 5, 6], "validity from the valid flags");
    assert_eq!(ped.pos[4], [0.0, 0.0], "an invalid step's values are not read");
    assert_eq!(seq.tracks[0].pos[30], [30.0, 0.0]);
    assert!((seq.tracks[0].heading.as_ref().unwrap()[30] - 0.1).abs() < 1e-7);
    // WOMD's headings are not wrapped: 7 rad is read as 7 − 2π.
    let mut turned = toy(91);
    turned.tracks[0].states[30].heading = Some(7.0);
    let t = read_one(&tfrecord_file("toy-turned", &[turned.encode_to_vec()]));
    assert!((t.sequence.tracks[0].heading.as_ref().unwrap()[30] - (7.0 - std::f64::consts::TAU)).abs() < 1e-6);
    assert_eq!(seq.tracks[0].velocity.as_ref().unwrap()[30], [10.0, 0.0]);
    assert_eq!(s.sequence.tracks[0].box_size.as_ref().unwrap()[30], [4.5, 2.0]);
    assert_eq!(s.sequence.tracks[1].box_size.as_ref().unwrap()[5], [0.0, 0.0]);
    assert_eq!((s.roles.to_predict.as_slice(), s.roles.sdc, s.roles.interest.as_slice()), (&[(1, 2), (0, 1)][..], 2, &[0][..]));
    // A test-split scenario: the 11 history steps only.
    let test = read_one(&tfrecord_file("toy-test", &[toy(11).encode_to_vec()]));
    assert_eq!(test.sequence.num_frames(), 11);
    assert_eq!(test.sequence.tracks[0].pos.len(), 91, "tracks span the whole time base");
}

/// The SDC (id 9) is at (10, 3.5) at the current step, heading 0.1 rad (its motion along +x
/// agrees within 30°): the scene frame. The tracks to predict lead, in the file's order (the
/// pedestrian, then id 7), then the SDC; each with its role, difficulty and box; the lanes
/// with their road class, speed limit and signal states; all through a shard batch and back.
#[test]
fn the_toy_scene_is_in_the_sdc_frame_with_the_tracks_to_predict_first_and_their_details() {
    use htkit::map::RoadClass;
    use htkit::sequence::ChallengeRole;
    let s = read_one(&tfrecord_file("toy-frame", &[toy(91).encode_to_vec()]));
    let scene =
        htkit::scene::build_scene(&s.sequence, "validation", &s.map, &SceneConfig::default(), &AdjacencyConfig::default(), "toy").unwrap();
    assert_eq!(scene.frame.origin, [10.0, 3.5]);
    assert!((scene.frame.theta - 0.1).abs() < 1e-7 && scene.heading_source == htkit::scene::HeadingSource::Dataset);
    let ids: Vec<&str> = scene.agents.iter().map(|a| a.track_id.as_str()).collect();
    assert_eq!(ids, ["3", "7", "9"]);
    let roles: Vec<(i8, i8)> = scene.agents.iter().map(|a| (a.role.unwrap().flags(), a.role.unwrap().difficulty())).collect();
    assert_eq!(roles, [(1, 2), (1 | 4, 1), (2, -1)], "to predict (level 2); to predict (level 1), of interest; the SDC");
    assert_eq!(scene.agents[0].role, Some(ChallengeRole { to_predict: Some((0, 2)), sdc: false, interest: false }));
    assert_eq!(scene.agents[2].position, [0.0, 0.0]);
    let (c, sn) = (0.1f64.cos(), 0.1f64.sin());
    let ped = [(-5.0 * c + 6.5 * sn) as f32, (5.0 * sn + 6.5 * c) as f32];
    assert!((scene.agents[0].position[0] - ped[0]).abs() < 1e-5 && (scene.agents[0].position[1] - ped[1]).abs() < 1e-5);
    let boxes = scene.agents[0].box_size.as_ref().unwrap();
    assert_eq!((boxes.len(), boxes[3], boxes[5]), (91, [4.5, 2.0], [0.0, 0.0]), "0 where not observed");
    let details = scene.lane_details.as_ref().unwrap();
    assert_eq!(details.len(), scene.vectors.len());
    let of_lane = |id: i64| &details[scene.vectors.iter().position(|v| v.lane_id == id).unwrap()];
    assert_eq!((of_lane(100).road_class, of_lane(200).road_class), (RoadClass::SurfaceStreet, RoadClass::BikeLane));
    assert!((of_lane(100).speed_limit - 25.0 * 0.44704).abs() < 1e-5);
    assert_eq!(of_lane(100).signal_states, [4, 4, 4, 4, 4, 4, 4, 4, 0, 0, 0], "STOP, then UNKNOWN from step 8");
    assert_eq!(of_lane(200).signal_states, [6; 11], "GO through the history (the future's STOP is not read)");
    assert_eq!(of_lane(300).signal_states, [-1; 11], "no state listed for lane 300");
    // Through a shard batch and back: the same scene.
    let batch = htkit::shard::scenes::scenes_to_batch(std::slice::from_ref(&scene), &womd::TIME_BASE);
    assert!(batch.column_by_name("vector_signal_state").is_some() && batch.column_by_name("agent_role").is_some());
    let back = htkit::shard::scenes::batch_to_scenes(&batch, &womd::TIME_BASE).unwrap();
    assert_eq!(back, [scene]);
}

#[test]
fn the_toy_map_has_its_vectors_spans_topology_and_traf() {
    let s = read_one(&tfrecord_file("toy-map", &[toy(91).encode_to_vec()]));
    let map = &s.map;
    let ids: Vec<i64> = map.lanes.iter().map(|l| l.id).collect();
    assert_eq!(ids, [100, 200, 300], "by lane id");
    let (a, b, c) = (&map.lanes[0], &map.lanes[1], &map.lanes[2]);
    assert_eq!((a.num_segments(), b.num_segments()), (10, 10), "20 m at ~2 m");
    assert_eq!(a.centerline[3], [6.0, 0.0]);
    assert_eq!(s.lanes[0].spans[..3], [[0, 4], [4, 8], [8, 12]]);
    assert_eq!(s.lanes[0].source_points, 41);
    // C: a quarter circle of radius 10 (15.7 m): 8 vectors, none longer than 2 m.
    assert_eq!(c.num_segments(), 8);
    assert!(c.centerline.windows(2).all(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) <= 2.0));
    // intersect and turn derived, lane types, traf from signals and stop signs.
    assert_eq!((a.is_intersection, b.is_intersection, c.is_intersection), (false, false, true));
    assert_eq!((a.turn, c.turn), (TurnDirection::None, TurnDirection::Left));
    assert_eq!((a.lane_type, b.lane_type), (htkit::map::LaneType::Vehicle, htkit::map::LaneType::Bike));
    assert_eq!((s.lanes[0].womd_type, s.lanes[1].womd_type, s.lanes[0].speed_limit_mph), (2, 3, Some(25.0)));
    assert!(a.has_traffic_control, "STOP until step 7, UNKNOWN at 8..=10: still a stop at the current step");
    assert_eq!(s.lanes[0].signal_now, Some(SignalState::LaneStateStop as i32));
    assert!(!b.has_traffic_control, "GO at the current step; the future's STOP is not read");
    assert!(c.has_traffic_control && s.lanes[2].stop_sign, "a stop sign controls lane 300");
    assert_eq!(s.lanes[1].signal_history, vec![SignalState::LaneStateGo as i32; 11]);
    // Topology: A → C; A's entry 999 and its neighbour 900 (a road line) dropped and counted.
    assert_eq!(map.successors(0), [2]);
    assert_eq!(map.predecessors(2), [0]);
    assert_eq!(map.counts.dropped_lane_references, 2);
    assert_eq!(map.counts.one_sided_links, 0, "A lists C as exit and C lists A as entry");
    assert_eq!((map.counts.lanes, map.counts.nodes, map.counts.dropped_lanes), (3, 41 + 41 + 32, 0));
    assert_eq!(map.drawables.crossings.len(), 1);
    assert_eq!((s.features.road_lines.len(), s.features.stop_signs.len()), (1, 1));
    // Neighbour spans in vector indices: A's points 8..=24 are its vectors 2..6, B's points
    // 16..=32 its vectors 4..8.
    assert_eq!(a.left_spans, [htkit::map::NeighborSpan { lane: 1, along: 2..6, beside: 4..8 }]);
    assert_eq!(b.right_spans, [htkit::map::NeighborSpan { lane: 0, along: 4..8, beside: 2..6 }]);
    assert_eq!((a.left_neighbor, b.right_neighbor), (None, None));
}

/// Which vectors pair, by hand: A's vectors 2..=5 (midpoints x = 5, 7, 9, 11) take the nearest
/// of B's vectors 4..=7 (x = 9, 11, 13, 15, global 14..=17), 3.5 m to the left: x = 5 → 9
/// (5.32 m < 6 m), 7 → 9, 9 → 9, 11 → 11. A whole-lane neighbour would pair all ten, each with
/// the vector beside it. B's vectors 4..=7 take the nearest of A's 2..=5: 9 → 9, 11 → 11,
/// 13 → 11, 15 → 11 (5.32 m).
#[test]
fn a_neighbour_over_part_of_a_lane_pairs_only_its_span() {
    let s = read_one(&tfrecord_file("toy-pairs", &[toy(91).encode_to_vec()]));
    let map = &s.map;
    let lanes: Vec<u32> = (0..map.lanes.len() as u32).collect();
    let vectors = lane_vectors(map, &lanes, &SceneFrame::new([0.0, 0.0], 0.0));
    let rel = relations(map, &lanes, &vectors, &AdjacencyConfig::default());
    assert_eq!(rel.left(), edges(&[(2, 14), (3, 14), (4, 14), (5, 15)]));
    assert_eq!(rel.right(), edges(&[(14, 4), (15, 5), (16, 5), (17, 5)]));
    // The 6 m gate still holds inside a span: at 5.0 m, A's vector 2 (5.32 m away) goes.
    let tight = AdjacencyConfig { lateral_max_distance: 5.0, ..AdjacencyConfig::default() };
    assert_eq!(relations(map, &lanes, &vectors, &tight).left(), edges(&[(3, 14), (4, 14), (5, 15)]));
    // B outside the scene: A has no left vector.
    let without_b = [0u32, 2];
    let v2 = lane_vectors(map, &without_b, &SceneFrame::new([0.0, 0.0], 0.0));
    assert!(relations(map, &without_b, &v2, &AdjacencyConfig::default()).left().is_empty());
    // pre/suc across A → C.
    assert!(rel.suc(1).contains(&[9, 20]) && rel.pre(1).contains(&[20, 9]), "A's last vector → C's first");
}

/// A fork and a merge, by hand: lane 1 (A, x 0..4) forks into 2 (B, straight to x = 8) and 3
/// (C, a V dipping to y = -3: 4 vectors of 1.80 m), which merge into 4 (D, x 8..12).
/// Vectors: A 0-1, B 2-3, C 4-7, D 8-9.
///
/// ```text
///  A 0 1 ── B 2 3 ── D 8 9
///        \         /
///         C 4 5 6 7
/// ```
#[test]
fn a_fork_and_a_merge_give_their_hand_computed_relations() {
    let lane = |points: Vec<MapPoint>, entry: Vec<i64>, exit: Vec<i64>| LaneCenter {
        r#type: Some(2),
        polyline: points,
        entry_lanes: entry,
        exit_lanes: exit,
        left_boundaries: boundary(),
        ..LaneCenter::default()
    };
    let mut s = toy(91);
    s.map_features = vec![
        feature(1, FeatureData::Lane(lane(vec![point(0.0, 0.0), point(4.0, 0.0)], vec![], vec![2, 3]))),
        feature(2, FeatureData::Lane(lane(vec![point(4.0, 0.0), point(8.0, 0.0)], vec![1], vec![4]))),
        feature(3, FeatureData::Lane(lane(vec![point(4.0, 0.0), point(6.0, -3.0), point(8.0, 0.0)], vec![1], vec![4]))),
        feature(4, FeatureData::Lane(lane(vec![point(8.0, 0.0), point(12.0, 0.0)], vec![2, 3], vec![]))),
    ];
    s.dynamic_map_states.clear();
    let w = read_one(&tfrecord_file("toy-fork", &[s.encode_to_vec()]));
    let map = &w.map;
    let sizes: Vec<usize> = map.lanes.iter().map(|l| l.num_segments()).collect();
    assert_eq!(sizes, [2, 2, 4, 2]);
    let lanes: Vec<u32> = (0..4).collect();
    let vectors = lane_vectors(map, &lanes, &SceneFrame::new([0.0, 0.0], 0.0));
    let rel = relations(map, &lanes, &vectors, &AdjacencyConfig::default());
    let sorted = |e: &[Edge]| {
        let mut v = e.to_vec();
        v.sort();
        v
    };
    let suc1 = edges(&[(0, 1), (1, 2), (1, 4), (2, 3), (3, 8), (4, 5), (5, 6), (6, 7), (7, 8), (8, 9)]);
    assert_eq!(sorted(rel.suc(1)), suc1);
    let pre1: Vec<Edge> = suc1.iter().map(|&[u, v]| [v, u]).collect();
    assert_eq!(sorted(rel.pre(1)), sorted(&pre1));
    assert_eq!(sorted(rel.suc(2)), edges(&[(0, 2), (0, 4), (1, 3), (1, 5), (2, 8), (3, 9), (4, 6), (5, 7), (6, 8), (7, 9)]));
    // merge: 1 has two successors (2, 4), 8 two predecessors (3, 7); both directions.
    assert_eq!(sorted(rel.merge()), edges(&[(1, 2), (1, 4), (2, 1), (3, 8), (4, 1), (7, 8), (8, 3), (8, 7)]));
    // overlap: the touching vectors of different lanes without a plain 1-to-1 link: the fork
    // (1-2, 1-4, and the branches 2-4), the merge (3-8, 7-8, 3-7); C's dip (1.5 m and more
    // from B) touches nothing else.
    let overlap = edges(&[(1, 2), (1, 4), (2, 1), (2, 4), (3, 7), (3, 8), (4, 1), (4, 2), (7, 3), (7, 8), (8, 3), (8, 7)]);
    assert_eq!(sorted(rel.overlap()), overlap);
    assert!(rel.left().is_empty() && rel.right().is_empty(), "no neighbours listed");
}

#[test]
fn a_scenario_that_cannot_be_used_is_refused_naming_its_record() {
    let mut wrong_states = toy(91);
    wrong_states.tracks[1].states.pop();
    let mut wrong_current = toy(91);
    wrong_current.current_time_index = Some(5);
    let mut nobody = toy(91);
    nobody.tracks_to_predict.clear();
    let mut far = toy(91);
    far.tracks[0].states[20].center_x = Some(f64::NAN);
    let mut short = toy(91);
    short.timestamps_seconds.truncate(50);
    let mut sdc = toy(91);
    sdc.sdc_track_index = Some(3);
    let mut spin = toy(91);
    spin.tracks[0].states[3].heading = Some(20.0);
    let mut fast = toy(91);
    fast.tracks[2].states[30].velocity_y = Some(150.0);
    let mut negative = toy(91);
    negative.tracks[1].states[0].width = Some(-1.0);
    let mut unseen_sdc = toy(91);
    unseen_sdc.tracks[2].states[10].valid = Some(false);
    let mut late = toy(91);
    late.timestamps_seconds = (0..91).map(|k| 2e10 + k as f64).collect();
    let payloads = [
        toy(91).encode_to_vec(),
        wrong_states.encode_to_vec(),
        wrong_current.encode_to_vec(),
        nobody.encode_to_vec(),
        far.encode_to_vec(),
        short.encode_to_vec(),
        sdc.encode_to_vec(),
        b"\xff\xff\xff not a protocol buffer".to_vec(),
        spin.encode_to_vec(),
        fast.encode_to_vec(),
        negative.encode_to_vec(),
        unseen_sdc.encode_to_vec(),
        late.encode_to_vec(),
    ];
    let path = tfrecord_file("toy-refused", &payloads);
    let got: Vec<_> = womd::scenarios(&path, MapOptions::default()).collect();
    assert_eq!(got.len(), payloads.len());
    assert!(got[0].is_ok());
    let expect = [
        (1, RejectKind::MalformedSequence, "track 1 (id 3): 90 states, expected one per step (91)"),
        (2, RejectKind::MalformedSequence, "current_time_index 5, expected 10"),
        (3, RejectKind::NoTarget, "no tracks_to_predict"),
        (4, RejectKind::NonFinite, "track 0 (id 7) step 20: center_x is NaN"),
        (5, RejectKind::MalformedSequence, "50 timestamps"),
        (6, RejectKind::MalformedSequence, "sdc_track_index 3, expected a track index below 3"),
        (7, RejectKind::CorruptRecord, "not a Scenario protocol buffer"),
        (8, RejectKind::OutOfRange, "track 0 (id 7) step 3: heading 20 is outside ±4π rad"),
        (9, RejectKind::OutOfRange, "track 2 (id 9) step 30: velocity (10, 150) is a speed of 150.33"),
        (10, RejectKind::OutOfRange, "track 1 (id 3) step 0: box width -1 m, expected 0 to 1000 m"),
        (11, RejectKind::MalformedSequence, "the SDC, track 2 (id 9), is not valid at the current step"),
        (12, RejectKind::OutOfRange, "timestamp 0 is 2e10 s, outside ±1e10 s"),
    ];
    for (i, kind, text) in expect {
        let r = got[i].as_ref().unwrap_err();
        assert_eq!((r.kind, r.line), (kind, Some(i as u64)), "{r}");
        assert!(
            r.input == path.display().to_string() && r.message.starts_with(&format!("record {i}: ")) && r.message.contains(text),
            "{r}"
        );
    }
}

#[test]
fn a_corrupt_record_rejects_itself_and_the_framing_decides_what_follows() {
    let good = toy(91).encode_to_vec();
    let path = tfrecord_file("toy-corrupt", &[good.clone(), good.clone(), good.clone()]);
    let mut bytes = std::fs::read(&path).unwrap();
    let frame = 12 + good.len() + 4;
    bytes[frame + 12 + 100] ^= 0x55; // record 1's payload
    std::fs::write(&path, &bytes).unwrap();
    let got: Vec<_> = womd::scenarios(&path, MapOptions::default()).collect();
    assert_eq!(got.len(), 3);
    assert!(got[0].is_ok() && got[2].as_ref().is_ok_and(|s| s.record == 2), "the record after a bad payload is read");
    let r = got[1].as_ref().unwrap_err();
    assert_eq!((r.kind, r.line), (RejectKind::CorruptRecord, Some(1)));
    assert!(r.message.starts_with("record 1 (byte ") && r.message.contains("payload's checksum fails"), "{r}");

    // Cut inside record 1: record 0, then one rejection for the rest of the file.
    std::fs::write(&path, &bytes[..frame + 500]).unwrap();
    let got: Vec<_> = womd::scenarios(&path, MapOptions::default()).collect();
    assert_eq!(got.len(), 2);
    let r = got[1].as_ref().unwrap_err();
    assert_eq!((r.kind, r.line), (RejectKind::CorruptRecord, Some(1)));
    assert!(r.message.contains("ends inside the record's payload") && r.message.contains("the rest of the file cannot be framed"), "{r}");

    // The pipeline's traits: every record of a file is a scene, in order; an empty file is
    // one rejection.
    let several = tfrecord_file("toy-several", &[good.clone(), good.clone()]);
    let inputs = htkit::dataset::DatasetSource::womd(several.parent().unwrap().to_path_buf());
    assert_eq!(inputs.list_inputs().unwrap(), ["toy-several.tfrecord"]);
    let ids: Vec<String> = inputs.read_sequences("toy-several.tfrecord").map(|s| s.unwrap().id).collect();
    assert_eq!(ids, ["toy", "toy"]);
    let ds = inputs.open(1.0, 30.0).unwrap();
    let read: Vec<_> = ds.read("toy-several.tfrecord").map(|r| r().unwrap()).collect();
    assert_eq!(read.len(), 2);
    assert_eq!((read[1].sequence.tracks.len(), read[1].map.lanes.len(), read[1].record), (3, 3, Some(1)));
    assert_eq!(read[0].map_sha256.as_deref().map(str::len), Some(64));
    let one = tfrecord_file("toy-one", &[good]);
    std::fs::write(&one, b"").unwrap();
    let empty: Vec<_> = inputs.open(1.0, 30.0).unwrap().read(one.to_str().unwrap()).map(|r| r()).collect();
    assert!(empty.len() == 1 && empty[0].as_ref().is_err_and(|r| r.message.contains("no records")));
    let missing = womd::scenarios(&one.with_extension("nowhere"), MapOptions::default()).collect::<Vec<_>>();
    assert!(missing.len() == 1 && missing[0].as_ref().is_err_and(|r| r.kind == RejectKind::Io));
}

/// A map's identity is its map features' bytes alone: the SHA-256 of the record's field-8
/// fields as serialized, whatever the tracks; a changed map point changes it; a negative int32
/// (ten bytes) in the walk is skipped; a payload the walk cannot read is hashed whole.
#[test]
fn the_map_identity_is_the_sha256_of_the_map_features_alone() {
    use htkit::util::hash::sha256_hex;
    let s = toy(91);
    let features: Vec<u8> = s
        .map_features
        .iter()
        .flat_map(|f| {
            let mut b = Vec::new();
            prost::encoding::message::encode(8, f, &mut b);
            b
        })
        .collect();
    let expected = sha256_hex(&features);
    assert_eq!(womd::map_features_sha256(&s.encode_to_vec()), expected);
    assert_ne!(expected, sha256_hex(&s.encode_to_vec()));
    let read = read_one(&tfrecord_file("toy-map-identity", &[s.encode_to_vec()]));
    assert_eq!(read.map.source_sha256, expected);

    let mut other_tracks = toy(91);
    other_tracks.tracks.truncate(1);
    other_tracks.sdc_track_index = Some(-1);
    other_tracks.scenario_id = Some("another".into());
    assert_eq!(womd::map_features_sha256(&other_tracks.encode_to_vec()), expected);

    let mut moved = toy(91);
    let lane = moved.map_features.iter_mut().find_map(|f| match &mut f.feature_data {
        Some(htkit::dataset::womd::proto::FeatureData::Lane(l)) => Some(l),
        _ => None,
    });
    lane.unwrap().polyline[0].x = Some(0.25);
    assert_ne!(womd::map_features_sha256(&moved.encode_to_vec()), expected);

    let group = [s.encode_to_vec(), vec![0x63, 0x64]].concat(); // field 12 as a (start, end) group
    assert_eq!(womd::map_features_sha256(&group), sha256_hex(&group));
}

/// The top-level field numbers of a protocol buffer, in order of first appearance.
fn field_numbers(mut buf: &[u8]) -> Vec<u32> {
    let mut out = Vec::new();
    while !buf.is_empty() {
        let (tag, wire) = prost::encoding::decode_key(&mut buf).unwrap();
        prost::encoding::skip_field(wire, tag, &mut buf, prost::encoding::DecodeContext::default()).unwrap();
        if !out.contains(&tag) {
            out.push(tag);
        }
    }
    out
}

fn only_record(path: &Path) -> Vec<u8> {
    let records: Vec<_> = RecordReader::open(path).unwrap().map(|r| r.unwrap()).collect();
    assert_eq!(records.len(), 1, "{}", path.display());
    records.into_iter().next().unwrap().payload
}

#[test]
fn the_shared_scenarios_read_with_their_published_counts() {
    let Some(dir) = womd_data() else { return };
    for (file, id, tracks, predict, features) in [
        ("motion_data_one_scenario.tfrecord", "637f20cafde22ff8", 83, 3, Some(301)),
        ("womd_scenario_input.tfrecord", "ee519cf571686d19", 257, 4, None),
    ] {
        let path = dir.join(file);
        let payload = only_record(&path);
        let raw = Scenario::decode(payload.as_slice()).unwrap();
        if let Some(n) = features {
            assert_eq!(raw.map_features.len(), n, "{file}");
        }
        assert_eq!(raw.dynamic_map_states.len(), 91, "{file}");
        let s = read_one(&path);
        let seq = &s.sequence;
        assert_eq!((seq.id.as_str(), seq.num_frames(), seq.tracks.len(), s.roles.to_predict.len()), (id, 91, tracks, predict), "{file}");
        assert_eq!(raw.current_time_index, Some(10));
        // Invariants: each track to predict and the SDC observed at t = 0; positions of
        // observed steps are the file's; box sizes positive where observed.
        for &(t, d) in &s.roles.to_predict {
            assert!(seq.tracks[t].valid[10] && (0..=2).contains(&d), "{file}: track {t}");
        }
        assert!(seq.tracks[s.roles.sdc].valid[10] && seq.tracks[s.roles.sdc].class != ObjectClass::Others);
        assert_eq!(seq.tracks.iter().filter(|t| t.class == ObjectClass::Agent).count(), 1);
        for (t, raw_t) in seq.tracks.iter().zip(&raw.tracks) {
            for (k, st) in raw_t.states.iter().enumerate() {
                assert_eq!(t.valid[k], st.valid == Some(true));
                if t.valid[k] {
                    assert_eq!(t.pos[k], [st.center_x.unwrap(), st.center_y.unwrap()]);
                }
            }
        }
        assert!(
            seq.tracks
                .iter()
                .map(|t| (t.box_size.as_ref().unwrap(), t))
                .all(|(b, t)| (0..91).all(|k| !t.valid[k] || (b[k][0] > 0.0 && b[k][1] > 0.0)))
        );
        // The types and field numbers, checked against the data's own physics: steps 0.1 s
        // apart; for vehicles moving over 2 m/s, the heading along the motion and the velocity
        // column equal to the speed from positions (a float read as a double, or a wrong field,
        // would not be).
        assert!(seq.timestamps.windows(2).all(|w| (w[1] - w[0] - 0.1).abs() < 1e-3), "{file}");
        let (mut heading_off, mut speed_off) = (Vec::new(), Vec::new());
        for tr in seq.tracks.iter().filter(|t| t.object_type == ObjectType::Vehicle) {
            let (h, v) = (tr.heading.as_ref().unwrap(), tr.velocity.as_ref().unwrap());
            for k in 1..90 {
                if !(tr.valid[k - 1] && tr.valid[k + 1] && tr.valid[k]) {
                    continue;
                }
                let d = [tr.pos[k + 1][0] - tr.pos[k - 1][0], tr.pos[k + 1][1] - tr.pos[k - 1][1]];
                let speed = d[0].hypot(d[1]) / (seq.timestamps[k + 1] - seq.timestamps[k - 1]);
                if speed > 2.0 {
                    heading_off.push(htkit::util::geometry::heading_difference(h[k], d[1].atan2(d[0])).to_degrees());
                    speed_off.push((v[k][0].hypot(v[k][1]) - speed).abs());
                }
            }
        }
        let (h50, v50) = (percentile(&mut heading_off, 0.5), percentile(&mut speed_off, 0.5));
        assert!(
            heading_off.len() > 100 && h50 < 3.0 && v50 < 0.2,
            "{file}: {} moving steps, median {h50:.2}° and {v50:.2} m/s off",
            heading_off.len()
        );
        // Lane centres are ~0.5 m polylines; signal states are known codes on lanes of the map.
        let source_spacing: f64 = {
            let (mut total, mut n) = (0.0, 0);
            for f in &raw.map_features {
                if let Some(FeatureData::Lane(l)) = &f.feature_data {
                    for w in l.polyline.windows(2) {
                        total += (w[1].x.unwrap() - w[0].x.unwrap()).hypot(w[1].y.unwrap() - w[0].y.unwrap());
                        n += 1;
                    }
                }
            }
            total / n as f64
        };
        assert!((0.4..0.6).contains(&source_spacing), "{file}: lane points {source_spacing:.3} m apart");
        let states: Vec<&TrafficSignalLaneState> = raw.dynamic_map_states.iter().flat_map(|d| &d.lane_states).collect();
        assert!(states.iter().all(|st| (0..=8).contains(&st.state.unwrap_or(0))));
        assert!(states.iter().all(|st| s.map.lane_index(st.lane.unwrap()).is_some()), "{file}: signals on lanes of the map");
        // The map: every lane's vectors at most 2 m, its spans ascending and covering the
        // source polyline end to end; every neighbour span inside both lanes.
        let map = &s.map;
        let raw_lanes = raw.map_features.iter().filter(|f| matches!(f.feature_data, Some(FeatureData::Lane(_)))).count();
        assert_eq!(map.lanes.len() + map.counts.dropped_lanes, raw_lanes, "{file}");
        assert!(map.lanes.len() > 50, "{file}: {} lanes", map.lanes.len());
        for (lane, info) in map.lanes.iter().zip(&s.lanes) {
            assert_eq!(lane.id, info.id);
            assert_eq!(info.spans.len(), lane.num_segments());
            assert!(lane.centerline.windows(2).all(|w| (w[1][0] - w[0][0]).hypot(w[1][1] - w[0][1]) <= 2.0 + 1e-9), "lane {}", lane.id);
            assert_eq!((info.spans[0][0], info.spans[info.spans.len() - 1][1]), (0, info.source_points as u32 - 1), "lane {}", lane.id);
            assert!(info.spans.windows(2).all(|w| w[0][0] <= w[1][0] && w[0][1] <= w[1][1] && w[1][0] < w[0][1] + 1));
            for sp in lane.left_spans.iter().chain(&lane.right_spans) {
                let n = map.lanes[sp.lane as usize].num_segments() as u32;
                assert!(sp.along.end <= lane.num_segments() as u32 && sp.beside.end <= n && !sp.along.is_empty() && !sp.beside.is_empty());
            }
        }
        let spans: usize = map.lanes.iter().map(|l| l.left_spans.len() + l.right_spans.len()).sum();
        assert!(spans > 10, "{file}: {spans} neighbour spans");
        assert!(map.lanes.iter().any(|l| l.is_intersection) && map.lanes.iter().any(|l| !l.is_intersection));
        // The sequence and map build a scene with today's scene builder.
        let scene = htkit::scene::build_scene(seq, "validation", map, &SceneConfig::default(), &AdjacencyConfig::default(), file).unwrap();
        assert_eq!(scene.agents[0].track_id, seq.tracks[s.roles.to_predict[0].0].id);
        assert!(!scene.vectors.is_empty() && !scene.relations.left().is_empty() && !scene.relations.suc(1).is_empty());
        let overlap: std::collections::HashSet<Edge> = scene.relations.overlap().iter().copied().collect();
        assert!(scene.relations.merge().iter().all(|e| overlap.contains(e)), "every merge pair is an overlap pair");
        println!(
            "{file}: {} lanes ({} vectors, {} source points), {} neighbour spans, {} dropped references, {} intersection lanes, {} with traf; scene: {} agents, {} vectors, {} left, {} right",
            map.lanes.len(),
            map.counts.segments,
            map.counts.nodes,
            spans,
            map.counts.dropped_lane_references,
            map.lanes.iter().filter(|l| l.is_intersection).count(),
            map.lanes.iter().filter(|l| l.has_traffic_control).count(),
            scene.agents.len(),
            scene.vectors.len(),
            scene.relations.left().len(),
            scene.relations.right().len()
        );
    }
}

#[test]
fn the_scenario_input_file_carries_fields_that_are_skipped() {
    let Some(dir) = womd_data() else { return };
    let payload = only_record(&dir.join("womd_scenario_input.tfrecord"));
    let fields = field_numbers(&payload);
    let declared = [1, 2, 4, 5, 6, 7, 8, 10, 11];
    let unknown: Vec<u32> = fields.iter().copied().filter(|f| !declared.contains(f)).collect();
    println!("womd_scenario_input.tfrecord: top-level fields {fields:?}, not declared {unknown:?}");
    assert!(!unknown.is_empty(), "the file carries fields htkit does not declare: {fields:?}");
    let raw = Scenario::decode(payload.as_slice()).unwrap();
    assert!(raw.encoded_len() < payload.len(), "the undeclared fields were skipped");
    let other = only_record(&dir.join("motion_data_one_scenario.tfrecord"));
    println!("motion_data_one_scenario.tfrecord: top-level fields {:?}", field_numbers(&other));
}

#[test]
fn the_tf_example_flavour_is_refused_by_name() {
    let Some(dir) = womd_data() else { return };
    let path = dir.join("motion_data_one_example.tfrecord");
    let got: Vec<_> = womd::scenarios(&path, MapOptions::default()).collect();
    assert_eq!(got.len(), 1);
    let r = got[0].as_ref().unwrap_err();
    assert_eq!((r.kind, r.line), (RejectKind::CorruptRecord, Some(0)));
    assert!(r.message.contains("tf.Example flavour") && r.message.contains("not a Scenario"), "{r}");
    println!("{r}");
    let inputs = htkit::dataset::DatasetSource::womd(dir.clone());
    let listed = inputs.list_inputs().unwrap();
    assert_eq!(listed.len(), 3);
    let read: Vec<_> = inputs.read_sequences("motion_data_one_example.tfrecord").collect();
    assert!(read.len() == 1 && read[0].as_ref().is_err_and(|r| r.kind == RejectKind::CorruptRecord));
}

/// A percentile of `v` (sorted here), 0 when empty.
fn percentile(v: &mut [f64], p: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_by(f64::total_cmp);
    v[((v.len() - 1) as f64 * p).round() as usize]
}

/// The track artefacts of docs/reference.md §7 measured on the two shared scenarios, printed
/// (`cargo test --release --test womd_readers -- --nocapture artefacts`), with the findings the
/// readers and labels rely on checked.
#[test]
fn the_track_artefacts_of_the_shared_scenarios() {
    let Some(dir) = womd_data() else { return };
    for file in ["motion_data_one_scenario.tfrecord", "womd_scenario_input.tfrecord"] {
        let s = read_one(&dir.join(file));
        let seq = &s.sequence;
        let t = &seq.timestamps;
        let ticks: Vec<f64> = t.windows(2).map(|w| w[1] - w[0]).collect();
        let (tick_min, tick_max) = ticks.iter().fold((f64::MAX, f64::MIN), |(a, b), &d| (a.min(d), b.max(d)));
        let (mut with_gap, mut gap_runs, mut short_tracks, mut frozen) = (0, Vec::new(), 0, 0);
        let (mut jumps, mut jump_tracks, mut jump_max) = (0, 0, 0.0f64);
        let (mut dv_vehicle, mut dv_pedestrian, mut ped_standing_fast) = (Vec::new(), Vec::new(), 0);
        let (mut worst_vehicle, mut box_changes, mut box_max) = ((0.0, 0.0, String::new()), 0, (0.0f32, 0.0f32, String::new()));
        let mut repeats = 0;
        for (ti, tr) in seq.tracks.iter().enumerate() {
            let valid: Vec<usize> = (0..seq.num_frames()).filter(|&k| tr.valid[k]).collect();
            if valid.len() < 2 {
                short_tracks += 1;
                continue;
            }
            let (first, last) = (valid[0], valid[valid.len() - 1]);
            let mut run = 0;
            let mut gapped = false;
            for k in first..=last {
                if tr.valid[k] {
                    if run > 0 {
                        gap_runs.push(run as f64);
                        gapped = true;
                    }
                    run = 0;
                } else {
                    run += 1;
                }
            }
            with_gap += gapped as usize;
            if valid.len() < 11 {
                short_tracks += 1;
            }
            if valid.iter().all(|&k| tr.pos[k] == tr.pos[first]) {
                frozen += 1;
            }
            let vel = tr.velocity.as_ref().unwrap();
            let mut jumped = false;
            for k in first + 1..last {
                if !(tr.valid[k - 1] && tr.valid[k] && tr.valid[k + 1]) {
                    continue;
                }
                let (a, b, c) = (tr.pos[k - 1], tr.pos[k], tr.pos[k + 1]);
                let (dt1, dt2) = (t[k] - t[k - 1], t[k + 1] - t[k]);
                // Second difference: the acceleration this step implies.
                let acc = [
                    ((c[0] - b[0]) / dt2 - (b[0] - a[0]) / dt1) / ((dt1 + dt2) / 2.0),
                    ((c[1] - b[1]) / dt2 - (b[1] - a[1]) / dt1) / ((dt1 + dt2) / 2.0),
                ];
                let acc = acc[0].hypot(acc[1]);
                let off = (b[0] - (a[0] + c[0]) / 2.0).hypot(b[1] - (a[1] + c[1]) / 2.0);
                let speed = (c[0] - a[0]).hypot(c[1] - a[1]) / (dt1 + dt2);
                if tr.object_type == ObjectType::Vehicle && acc > 10.0 && off > 0.1 {
                    jumps += 1;
                    jumped = true;
                    jump_max = jump_max.max(off);
                }
                // A repeated position (AV1's artefact): the same place as the step before while
                // the track moves over the surrounding 1 s.
                let (lo, hi) = (k.saturating_sub(5), (k + 5).min(last));
                if (b[0] - a[0]).hypot(b[1] - a[1]) < 0.01 && tr.valid[lo] && tr.valid[hi] {
                    let moving = (tr.pos[hi][0] - tr.pos[lo][0]).hypot(tr.pos[hi][1] - tr.pos[lo][1]) / (t[hi] - t[lo]);
                    if moving > 1.0 {
                        repeats += 1;
                        println!(
                            "  repeated position: track {} ({}) step {k}, moving {moving:.2} m/s over 1 s",
                            tr.id,
                            tr.object_type.name()
                        );
                    }
                }
                let column = vel[k][0].hypot(vel[k][1]);
                let d = (column - speed).abs();
                match tr.object_type {
                    ObjectType::Vehicle => {
                        dv_vehicle.push(d);
                        if column - speed > worst_vehicle.0 - worst_vehicle.1 {
                            worst_vehicle = (column, speed, format!("track {} step {k}", tr.id));
                        }
                    }
                    ObjectType::Pedestrian => {
                        dv_pedestrian.push(d);
                        if speed < 0.5 && column > 5.0 {
                            ped_standing_fast += 1;
                        }
                    }
                    _ => {}
                }
            }
            jump_tracks += jumped as usize;
            let lengths: Vec<f32> = valid.iter().map(|&k| s.sequence.tracks[ti].box_size.as_ref().unwrap()[k][0]).collect();
            let (lo, hi) = lengths.iter().fold((f32::MAX, f32::MIN), |(a, b), &l| (a.min(l), b.max(l)));
            if hi - lo > 1.0 {
                box_changes += 1;
            }
            if hi - lo > box_max.1 - box_max.0 {
                box_max = (lo, hi, format!("track {} ({})", tr.id, tr.object_type.name()));
            }
        }
        let n = seq.tracks.len();
        let runs_max = gap_runs.iter().copied().fold(0.0, f64::max);
        let mut runs = gap_runs.clone();
        println!("{file}: {n} tracks, {} steps", seq.num_frames());
        println!("  ticks: {tick_min:.4} .. {tick_max:.4} s");
        println!(
            "  gaps: {with_gap} tracks ({:.0} %) with valid = false inside their span, {} runs, median {} max {runs_max} steps; {short_tracks} tracks under 1.1 s observed; {frozen} frozen (0 m of motion)",
            100.0 * with_gap as f64 / n as f64,
            gap_runs.len(),
            percentile(&mut runs, 0.5)
        );
        println!(
            "  one-frame jumps (vehicles, implied acceleration > 10 m/s² and > 0.1 m off the line): {jumps} steps on {jump_tracks} tracks, up to {jump_max:.2} m"
        );
        println!("  repeated positions while moving (AV1 style): {repeats}");
        let (m_v, p95_v, max_v) = (percentile(&mut dv_vehicle, 0.5), percentile(&mut dv_vehicle, 0.95), percentile(&mut dv_vehicle, 1.0));
        let (m_p, p95_p, max_p) =
            (percentile(&mut dv_pedestrian, 0.5), percentile(&mut dv_pedestrian, 0.95), percentile(&mut dv_pedestrian, 1.0));
        println!(
            "  |velocity column − speed from positions|: vehicles median {m_v:.2} p95 {p95_v:.2} max {max_v:.2} m/s (worst over: {:.1} vs {:.1} m/s, {}); pedestrians median {m_p:.2} p95 {p95_p:.2} max {max_p:.2} m/s, {ped_standing_fast} steps standing (< 0.5 m/s) with a column over 5 m/s",
            worst_vehicle.0, worst_vehicle.1, worst_vehicle.2
        );
        println!("  box length: {box_changes} tracks change by more than 1 m; most {:.1} → {:.1} m on {}", box_max.1, box_max.0, box_max.2);
        // What the readers and labels rely on, as measured.
        assert!((0.099..0.1006).contains(&tick_min) && (0.099..0.1006).contains(&tick_max), "{tick_min} {tick_max}");
        assert!(with_gap > 0 && runs_max >= 1.0, "WOMD tracks have gaps");
        assert_eq!(repeats, 0, "no AV1-style repeated positions");
    }
}
