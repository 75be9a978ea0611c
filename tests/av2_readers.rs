//! Argoverse 2 readers (docs/reference.md §2.4): the 23 shared scenarios and their maps read,
//! the writers' variants are accepted, and every refusal names the file and the row or lane.

mod common;

use common::av2::{ToyRow, parquet_bytes, points, replace, scenario_columns, toy_lane, toy_map_json};

use arrow_array::types::Int32Type;
use arrow_array::{
    ArrayRef, DictionaryArray, Float32Array, Float64Array, Int32Array, Int64Array, LargeStringArray, StringArray, UInt64Array,
};
use htkit::config::AdjacencyConfig;
use htkit::dataset::av2::{self, ScenarioFolder, parse_map, parse_scenario};
use htkit::map::{LaneMap, LaneType, TurnDirection};
use htkit::rejection::{RejectKind, Rejection};
use htkit::scene::adjacency::relations;
use htkit::scene::lanes::lane_vectors;
use htkit::sequence::{ObjectClass, ObjectType, Sequence, TrackCategory};
use htkit::util::geometry::SceneFrame;
use serde_json::json;
use std::path::{Path, PathBuf};
use std::sync::Arc;

fn av2_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

/// Per shared scenario (by folder-name prefix): tracks, lanes, lane references to lanes the
/// map lacks (counted independently with pyarrow and json).
const SHARED: [(&str, usize, usize, usize); 23] = [
    ("00a5d0a7", 55, 58, 21),
    ("00a8fc17", 32, 28, 27),
    ("01844147", 37, 44, 10),
    ("0a09b183", 19, 53, 16),
    ("0a0a2bb7", 40, 53, 19),
    ("0a0af725", 19, 134, 34),
    ("0a0ef009", 103, 98, 21),
    ("0a1e6f0a", 58, 71, 17),
    ("0a2c19ce", 24, 145, 56),
    ("0a3a794b", 25, 56, 13),
    ("0a3f4a4b", 74, 69, 19),
    ("0a3ffcba", 40, 49, 23),
    ("0a4afdb1", 48, 28, 19),
    ("0a4b8545", 79, 46, 16),
    ("0a4b8bdc", 83, 79, 29),
    ("0a5d3ce9", 31, 109, 30),
    ("0a5d6b39", 58, 125, 28),
    ("0a7be20d", 34, 28, 18),
    ("0a7f1a34", 31, 52, 20),
    ("0a8d6d78", 57, 74, 25),
    ("0a8dd03b", 24, 26, 8),
    ("0a9bc052", 31, 53, 19),
    ("0a9dec46", 49, 62, 27),
];

/// The one test-split scenario: 50 steps.
const TEST_SPLIT: &str = "0a0af725";

#[test]
fn every_shared_scenario_and_map_reads() {
    let dir = av2_dir();
    let inputs = av2::list_inputs(&dir).unwrap();
    assert_eq!(inputs.len(), 23);
    let mut sorted = inputs.clone();
    sorted.sort();
    assert_eq!(inputs, sorted, "stable order: by folder name");
    let (mut lanes_total, mut dropped_total, mut tracks_total) = (0, 0, 0);
    for (input, &(prefix, tracks, lanes, dropped)) in inputs.iter().zip(SHARED.iter()) {
        assert!(input.starts_with(prefix), "{input} vs {prefix}");
        let folder = ScenarioFolder::new(&dir, input);
        let (seq, map) = folder.read(1.0, av2::DEFAULT_TURN_THRESHOLD_DEG).unwrap_or_else(|r| panic!("{r}"));
        assert_eq!(seq.id, *input);
        assert_eq!(seq.time_base, av2::TIME_BASE);
        let steps = if prefix == TEST_SPLIT { 50 } else { 110 };
        assert_eq!(seq.num_frames(), steps, "{input}");
        assert_eq!(seq.timestamps[49], 49.0 * 0.1);
        let by_class = |c: ObjectClass| seq.tracks.iter().filter(|t| t.class == c).count();
        assert_eq!((by_class(ObjectClass::Agent), by_class(ObjectClass::Av)), (1, 1), "{input}");
        let focal = seq.agent().unwrap();
        assert_eq!(focal.category, TrackCategory::Focal);
        assert!(focal.valid[..steps].iter().all(|&v| v), "{input}: the focal track is observed at every step");
        assert_eq!(seq.tracks.iter().filter(|t| t.category == TrackCategory::Focal).count(), 1);
        for t in &seq.tracks {
            assert_eq!(t.pos.len(), 110);
            assert_eq!(t.heading.as_ref().map(Vec::len), Some(110));
            assert_eq!(t.velocity.as_ref().map(Vec::len), Some(110));
            assert!(t.valid[steps..].iter().all(|&v| !v));
        }
        assert_eq!(seq.tracks.len(), tracks, "{input}");
        assert_eq!(map.lanes.len(), lanes, "{input}");
        assert_eq!(map.counts.dropped_lane_references, dropped, "{input}");
        assert_eq!(map.city, seq.city);
        assert!(map.lanes.windows(2).all(|w| w[0].id < w[1].id));
        assert!(map.lanes.iter().all(|l| !l.has_traffic_control && l.lane_type != LaneType::Bus));
        assert!(map.lanes.iter().all(|l| l.is_intersection || l.turn == TurnDirection::None));
        assert!(!map.drawables.drivable_areas.is_empty(), "{input}");
        let turns = |d: TurnDirection| map.lanes.iter().filter(|l| l.turn == d).count();
        println!(
            "{input} {:<13} steps {steps:3} tracks {:3} rows {:4} | lanes {:3} (bike {:2}, intersection {:2}: left {:2} right {:2}) segments {:4} dropped refs {:2} one-sided {:2} crossings {} areas {}",
            seq.city,
            seq.tracks.len(),
            seq.tracks.iter().map(|t| t.valid.iter().filter(|&&v| v).count()).sum::<usize>(),
            map.lanes.len(),
            map.lanes.iter().filter(|l| l.lane_type == LaneType::Bike).count(),
            map.lanes.iter().filter(|l| l.is_intersection).count(),
            turns(TurnDirection::Left),
            turns(TurnDirection::Right),
            map.counts.segments,
            map.counts.dropped_lane_references,
            map.counts.one_sided_links,
            map.drawables.crossings.len(),
            map.drawables.drivable_areas.len(),
        );
        lanes_total += map.lanes.len();
        dropped_total += map.counts.dropped_lane_references;
        tracks_total += seq.tracks.len();
    }
    println!("total: tracks {tracks_total}, lanes {lanes_total}, dropped references {dropped_total}");
    assert_eq!((tracks_total, lanes_total, dropped_total), (1051, 1540, 515));
}

#[test]
fn the_shared_object_types_and_categories_are_read() {
    let dir = av2_dir();
    // The av2-api sample: 58 tracks, with map_id and slice_id columns, written by fastparquet.
    let seq = ScenarioFolder::new(&dir, "0a1e6f0a-1817-4a98-b02e-db8c9327d151").read_scenario().unwrap();
    assert_eq!(seq.city, "austin");
    let av = seq.tracks.iter().find(|t| t.class == ObjectClass::Av).unwrap();
    assert_eq!((av.id.as_str(), av.object_type), ("AV", ObjectType::Vehicle));
    assert_eq!(seq.agent().unwrap().id, "138951");
    let mut seen: Vec<ObjectType> = Vec::new();
    for p in std::fs::read_dir(&dir).unwrap() {
        let seq = ScenarioFolder::at(&p.unwrap().path()).read_scenario().unwrap();
        seen.extend(seq.tracks.iter().map(|t| t.object_type));
    }
    seen.sort();
    seen.dedup();
    // Every type but motorcyclist occurs in the 23 scenarios.
    assert_eq!(seen.len(), 9, "{seen:?}");
}

// ---------------------------------------------------------------------------------------------
// Toy scenario files (tests/common/av2.rs).

/// The focal track "f" (vehicle, category 3) and the AV over `steps` steps, then a pedestrian
/// "p" (category 0) at steps 0..5; every row heading 0.25 rad at 10 m/s east.
fn toy_rows(steps: i64) -> Vec<ToyRow> {
    let row = |track: &str, object_type, category, step: i64, y| ToyRow {
        track: track.into(),
        object_type,
        category,
        step,
        x: step as f64,
        y,
        heading: 0.25,
        velocity: [10.0, 0.0],
    };
    let mut rows: Vec<ToyRow> = (0..steps).map(|s| row("f", "vehicle", 3, s, 0.0)).collect();
    rows.extend((0..steps).map(|s| row("AV", "vehicle", 1, s, 5.0)));
    rows.extend((0..5).map(|s| row("p", "pedestrian", 0, s, 9.0)));
    rows
}

fn toy_columns(rows: &[ToyRow]) -> Vec<(&'static str, ArrayRef)> {
    scenario_columns(rows, "toy", "f", "austin")
}

fn parse(columns: Vec<(&'static str, ArrayRef)>) -> Result<Sequence, Rejection> {
    parse_scenario("toy.parquet", parquet_bytes(columns, 1024))
}

#[test]
fn a_toy_scenario_reads_with_the_writers_variants() {
    let seq = parse(toy_columns(&toy_rows(110))).unwrap();
    assert_eq!((seq.id.as_str(), seq.city.as_str(), seq.num_frames()), ("toy", "austin", 110));
    assert_eq!(seq.timestamps[10], 10.0 * 0.1);
    let ids: Vec<(&str, ObjectClass, TrackCategory)> = seq.tracks.iter().map(|t| (t.id.as_str(), t.class, t.category)).collect();
    assert_eq!(
        ids,
        [
            ("f", ObjectClass::Agent, TrackCategory::Focal),
            ("AV", ObjectClass::Av, TrackCategory::Unscored),
            ("p", ObjectClass::Others, TrackCategory::Fragment)
        ]
    );
    let p = &seq.tracks[2];
    assert_eq!((p.object_type, p.valid.iter().filter(|&&v| v).count(), p.pos[3]), (ObjectType::Pedestrian, 5, [3.0, 9.0]));
    assert_eq!((p.heading.as_ref().unwrap()[4], p.velocity.as_ref().unwrap()[4]), (0.25, [10.0, 0.0]));

    // Another writer: integer timestamps, extra columns, int32 timesteps, dictionary strings,
    // large strings, categories as text, no focal_track_id; rows shuffled, in row groups of 7.
    let mut rows = toy_rows(110);
    rows.reverse();
    rows.swap(3, 150);
    let n = rows.len();
    let mut c = toy_columns(&rows);
    replace(&mut c, "start_timestamp", Arc::new(Int64Array::from_iter_values(std::iter::repeat_n(315_900_000_000_000_000, n))));
    replace(&mut c, "end_timestamp", Arc::new(Int64Array::from_iter_values(std::iter::repeat_n(315_900_010_900_000_000, n))));
    replace(&mut c, "timestep", Arc::new(Int32Array::from_iter_values(rows.iter().map(|r| r.step as i32))));
    replace(&mut c, "track_id", Arc::new(rows.iter().map(|r| r.track.as_str()).collect::<DictionaryArray<Int32Type>>()));
    replace(&mut c, "city", Arc::new(LargeStringArray::from_iter_values(std::iter::repeat_n("austin", n))));
    let names = ["TRACK_FRAGMENT", "UNSCORED_TRACK", "SCORED_TRACK", "FOCAL_TRACK"];
    replace(&mut c, "object_category", Arc::new(StringArray::from_iter_values(rows.iter().map(|r| names[r.category as usize]))));
    c.retain(|col| col.0 != "focal_track_id");
    c.push(("map_id", Arc::new(UInt64Array::from_iter_values(std::iter::repeat_n(u64::MAX, n)))));
    c.push(("slice_id", Arc::new(StringArray::from_iter_values(std::iter::repeat_n("s", n)))));
    let other = parse_scenario("other.parquet", parquet_bytes(c, 7)).unwrap();
    assert_eq!(other.num_frames(), 110);
    let ids: Vec<&str> = other.tracks.iter().map(|t| t.id.as_str()).collect();
    assert_eq!(ids, ["p", "f", "AV"], "the order of first appearance (row 3 is now f's)");
    assert_eq!(other.agent().unwrap().pos, seq.agent().unwrap().pos);
    assert_eq!(other.tracks[0].category, TrackCategory::Fragment);

    // Categories as digits, timesteps as whole doubles.
    let mut c = toy_columns(&toy_rows(110));
    replace(&mut c, "object_category", Arc::new(StringArray::from_iter_values(toy_rows(110).iter().map(|r| r.category.to_string()))));
    replace(&mut c, "timestep", Arc::new(Float64Array::from_iter_values(toy_rows(110).iter().map(|r| r.step as f64))));
    assert_eq!(parse(c).unwrap().agent().unwrap().id, "f");
}

#[test]
fn a_test_split_scenario_has_its_fifty_steps() {
    let seq = parse(toy_columns(&toy_rows(50))).unwrap();
    assert_eq!(seq.num_frames(), 50);
    assert_eq!(seq.timestamps.last(), Some(&(49.0 * 0.1)));
    assert_eq!(seq.agent().unwrap().pos.len(), 110, "tracks keep the whole time base");
}

/// A toy scenario with `edit` applied to its rows, then `columns` to its columns.
fn refused(edit: impl Fn(&mut Vec<ToyRow>), columns: impl Fn(&mut Vec<(&'static str, ArrayRef)>)) -> Rejection {
    let mut rows = toy_rows(110);
    edit(&mut rows);
    let mut c = toy_columns(&rows);
    columns(&mut c);
    parse_scenario("toy.parquet", parquet_bytes(c, 64)).expect_err("refused")
}

fn no_columns(_: &mut Vec<(&'static str, ArrayRef)>) {}

#[test]
fn refusals_name_the_file_and_the_row() {
    // Row 100 is in the second row group (64 rows each): rows are counted across groups.
    let cases: Vec<(&str, Rejection, RejectKind, Option<u64>, &str)> = vec![
        (
            "timestep 110",
            refused(|r| r[100].step = 110, no_columns),
            RejectKind::MalformedSequence,
            Some(100),
            "timestep 110 is outside 0..=109",
        ),
        ("timestep -1", refused(|r| r[7].step = -1, no_columns), RejectKind::MalformedSequence, Some(7), "timestep -1"),
        ("duplicate", refused(|r| r[200].step = 80, no_columns), RejectKind::DuplicateRow, Some(200), "(the first is row 190)"),
        ("NaN x", refused(|r| r[100].x = f64::NAN, no_columns), RejectKind::NonFinite, Some(100), "`position_x` is NaN"),
        ("inf y", refused(|r| r[3].y = f64::INFINITY, no_columns), RejectKind::NonFinite, Some(3), "`position_y` is inf"),
        ("far y", refused(|r| r[3].y = 2e7, no_columns), RejectKind::OutOfRange, Some(3), "outside"),
        (
            "unknown type",
            refused(|r| r[221].object_type = "car", no_columns),
            RejectKind::MalformedSequence,
            Some(221),
            "object_type `car`",
        ),
        ("category 7", refused(|r| r[5].category = 7, no_columns), RejectKind::MalformedSequence, Some(5), "object_category 7"),
        ("type changes", refused(|r| r[222].object_type = "cyclist", no_columns), RejectKind::MalformedSequence, Some(222), "on row 220"),
        (
            "no focal",
            refused(|r| r.iter_mut().for_each(|r| r.category = r.category.min(2)), |c| c.retain(|c| c.0 != "focal_track_id")),
            RejectKind::NoTarget,
            None,
            "0 focal tracks",
        ),
        (
            "two focal",
            refused(|r| r[110..220].iter_mut().for_each(|r| r.category = 3), no_columns),
            RejectKind::NoTarget,
            None,
            "2 focal tracks",
        ),
        (
            "focal id elsewhere",
            refused(|_| {}, |c| replace(c, "focal_track_id", Arc::new(StringArray::from_iter_values(std::iter::repeat_n("p", 225))))),
            RejectKind::NoTarget,
            None,
            "2 focal tracks",
        ),
        (
            "focal id missing",
            refused(|_| {}, |c| replace(c, "focal_track_id", Arc::new(StringArray::from_iter_values(std::iter::repeat_n("zz", 225))))),
            RejectKind::NoTarget,
            None,
            "`zz` names no track",
        ),
        (
            "focal not at t = 0",
            refused(|r| r.retain(|r| !(r.track == "f" && r.step == 49)), no_columns),
            RejectKind::NoTarget,
            None,
            "not observed at timestep 49",
        ),
        (
            "missing column",
            refused(|_| {}, |c| c.retain(|c| c.0 != "position_y")),
            RejectKind::MalformedSequence,
            None,
            "missing required column `position_y`",
        ),
        (
            "null track",
            refused(
                |_| {},
                |c| {
                    replace(
                        c,
                        "track_id",
                        Arc::new(StringArray::from_iter(toy_rows(110).into_iter().enumerate().map(|(i, r)| (i != 130).then_some(r.track)))),
                    )
                },
            ),
            RejectKind::MalformedSequence,
            Some(130),
            "`track_id` is null",
        ),
        (
            "string x",
            refused(|_| {}, |c| replace(c, "position_x", Arc::new(StringArray::from_iter_values(std::iter::repeat_n("1", 225))))),
            RejectKind::MalformedSequence,
            Some(0),
            "expected a number",
        ),
        (
            "fractional step",
            refused(
                |_| {},
                |c| {
                    replace(
                        c,
                        "timestep",
                        Arc::new(Float64Array::from_iter_values((0..225).map(|i| if i == 9 { 9.5 } else { (i % 110) as f64 }))),
                    )
                },
            ),
            RejectKind::MalformedSequence,
            Some(9),
            "expected an integer",
        ),
        (
            "two cities",
            refused(
                |_| {},
                |c| {
                    replace(c, "city", Arc::new(StringArray::from_iter_values((0..225).map(|i| if i == 150 { "miami" } else { "austin" }))))
                },
            ),
            RejectKind::MalformedSequence,
            Some(150),
            "differs from `austin` on row 0",
        ),
    ];
    for (what, r, kind, line, text) in cases {
        assert_eq!(r.kind, kind, "{what}: {r}");
        assert_eq!(r.input, "toy.parquet", "{what}: {r}");
        if let Some(line) = line {
            assert_eq!(r.line, Some(line), "{what}: {r}");
            assert!(r.message.starts_with(&format!("row {line}: ")), "{what}: {r}");
        }
        assert!(r.message.contains(text), "{what}: `{text}` not in {r}");
    }
    let r = parse_scenario("junk.parquet", b"not a parquet file".to_vec()).unwrap_err();
    assert_eq!(r.kind, RejectKind::MalformedSequence);
    assert!(r.message.contains("not a readable Parquet file"), "{r}");
    let empty = toy_columns(&[]);
    assert!(parse(empty).unwrap_err().message.contains("no rows"));
}

#[test]
fn values_out_of_range_are_refused_never_written_as_inf() {
    // 1e39 m/s is finite in float64 and inf in the float32 `agent_velocity`; 1e308 printed as
    // a 309-digit integer.
    let cases: Vec<(Rejection, u64, &str)> = vec![
        (
            refused(|r| r[120].velocity = [1e39, 0.0], no_columns),
            120,
            "`velocity_x`, `velocity_y` are 1e39, 0: a speed of 1e39 m/s, beyond the 100 m/s of any road user",
        ),
        (
            refused(|r| r[7].velocity = [0.0, -1e308], no_columns),
            7,
            "`velocity_x`, `velocity_y` are 0, -1e308: a speed of 1e308 m/s, beyond the 100 m/s of any road user",
        ),
        // Each component plausible, the speed not: 80 m/s east and 80 m/s north.
        (
            refused(|r| r[8].velocity = [80.0, 80.0], no_columns),
            8,
            "`velocity_x`, `velocity_y` are 80, 80: a speed of 113.13708498984761 m/s, beyond the 100 m/s of any road user",
        ),
        (refused(|r| r[9].heading = 90.0, no_columns), 9, "`heading` is 90, outside ±2π rad (not a heading)"),
        (refused(|r| r[3].y = 1e308, no_columns), 3, "`position_y` is 1e308, outside ±1e7 m (not a position)"),
    ];
    for (r, line, text) in cases {
        assert_eq!((r.kind, r.line, r.input.as_str()), (RejectKind::OutOfRange, Some(line), "toy.parquet"), "{r}");
        assert_eq!(r.message, format!("row {line}: {text}"), "{r}");
    }
    // A timestep of 1e308 is named as a number, not as 309 digits.
    let r = refused(
        |_| {},
        |c| {
            replace(
                c,
                "timestep",
                Arc::new(Float64Array::from_iter_values((0..225).map(|i| if i == 4 { 1e308 } else { (i % 110) as f64 }))),
            )
        },
    );
    assert!(r.message.contains("`timestep` is `1e308`, expected an integer"), "{r}");
    // At the bounds: 100 m/s, a heading of 2π (a [0, 2π) writer rounding up), float32 values.
    let mut rows = toy_rows(110);
    rows[0].velocity = [60.0, 80.0];
    rows[1].heading = std::f64::consts::TAU;
    rows[2].heading = -std::f64::consts::PI;
    let mut c = toy_columns(&rows);
    replace(&mut c, "heading", Arc::new(Float32Array::from_iter_values(rows.iter().map(|r| r.heading as f32))));
    let seq = parse(c).unwrap();
    let f = seq.agent().unwrap();
    assert_eq!(f.velocity.as_ref().unwrap()[0], [60.0, 80.0]);
    assert_eq!(f.heading.as_ref().unwrap()[1], std::f64::consts::TAU as f32 as f64);
}

#[test]
fn a_scenario_file_must_carry_its_own_id() {
    let dir = common::temp_dir("av2-id");
    std::fs::create_dir_all(dir.join("toy")).unwrap();
    let bytes = parquet_bytes(toy_columns(&toy_rows(110)), 1024);
    std::fs::write(dir.join("toy/scenario_toy.parquet"), &bytes).unwrap();
    std::fs::write(dir.join("toy/scenario_other.parquet"), &bytes).unwrap();
    assert_eq!(av2::read_scenario(&dir.join("toy/scenario_toy.parquet")).unwrap().id, "toy");
    let r = av2::read_scenario(&dir.join("toy/scenario_other.parquet")).unwrap_err();
    assert!(r.message.contains("scenario_id `toy` differs from the id `other`"), "{r}");
    // The folder lacks its map: the scenario reads, the pair is refused naming the map file.
    let r = ScenarioFolder::new(&dir, "toy").read(1.0, 30.0).unwrap_err();
    assert_eq!(r.kind, RejectKind::MissingMap);
    assert!(r.input.ends_with("log_map_archive_toy.json"), "{r}");
}

// ---------------------------------------------------------------------------------------------
// Toy maps.

fn parse_toy(map: &serde_json::Value) -> Result<LaneMap, Rejection> {
    parse_map(map.to_string().as_bytes(), Path::new("toy.json"), 1.0, 30.0)
}

/// Lane 1 eastbound at y = 0 lists lane 2 (westbound, y = 3.5) as its left neighbour, as AV2
/// lists opposite-direction lanes; lane 3 (eastbound, y = -3.5) is its right neighbour. Lane 1
/// names successor 99 and lane 3 predecessor 98, which the map lacks. Lane 2 has no
/// centerline: it is made from its boundaries. Lanes 4 and 5 bend left by 90°, 5 at an
/// intersection, and 6 is a bike lane.
fn neighbour_map() -> serde_json::Value {
    let xs = |x0: f64, x1: f64, y: f64| (0..=5).map(|i| [x0 + (x1 - x0) * i as f64 / 5.0, y]).collect::<Vec<_>>();
    let mut l1 = toy_lane(1, &xs(0.0, 20.0, 0.0));
    l1["left_neighbor_id"] = json!(2);
    l1["right_neighbor_id"] = json!(3);
    l1["successors"] = json!([99, 4]);
    let mut l2 = toy_lane(2, &xs(20.0, 0.0, 3.5));
    l2.as_object_mut().unwrap().remove("centerline");
    let mut l3 = toy_lane(3, &xs(0.0, 20.0, -3.5));
    l3["left_neighbor_id"] = json!(1);
    l3["predecessors"] = json!([98]);
    let bend = [[20.0, 0.0], [25.0, 0.0], [28.0, 2.0], [30.0, 5.0], [30.0, 10.0]];
    let mut l4 = toy_lane(4, &bend);
    l4["predecessors"] = json!([1]);
    let mut l5 = toy_lane(5, &bend.map(|p| [p[0], p[1] + 40.0]));
    l5["is_intersection"] = json!(true);
    let mut l6 = toy_lane(6, &xs(0.0, 20.0, -7.0));
    l6["lane_type"] = json!("BIKE");
    toy_map_json(vec![l3, l1, l2, l5, l4, l6])
}

#[test]
fn a_toy_map_reads_with_its_neighbours_and_drops_missing_references() {
    let map = parse_toy(&neighbour_map()).unwrap();
    let ids: Vec<i64> = map.lanes.iter().map(|l| l.id).collect();
    assert_eq!(ids, [1, 2, 3, 4, 5, 6], "sorted by id");
    let idx = |id: i64| map.lane_index(id).unwrap();
    let l1 = &map.lanes[idx(1) as usize];
    assert_eq!((l1.left_neighbor, l1.right_neighbor), (Some(idx(2)), Some(idx(3))), "the reader keeps what the map lists");
    assert_eq!(map.counts.dropped_lane_references, 2, "successor 99 and predecessor 98");
    assert_eq!(map.successors(idx(1)), [idx(4)]);
    assert_eq!(map.counts.one_sided_links, 0);
    // Lane 2's centerline: the middle of its boundaries, 20 m in 10 steps of 2 m, westbound.
    let l2 = &map.lanes[idx(2) as usize];
    assert_eq!(l2.centerline.len(), 11);
    assert!(l2.centerline.iter().enumerate().all(|(i, p)| (p[0] - (20.0 - 2.0 * i as f64)).abs() < 1e-9 && (p[1] - 3.5).abs() < 1e-9));
    let turn = |id: i64| map.lanes[idx(id) as usize].turn;
    assert_eq!((turn(4), turn(5), turn(1)), (TurnDirection::None, TurnDirection::Left, TurnDirection::None), "turns at intersections only");
    assert_eq!(map.lanes[idx(6) as usize].lane_type, LaneType::Bike);
    assert_eq!(map.lanes[idx(1) as usize].lane_type, LaneType::Vehicle);
    assert!(map.lanes.iter().all(|l| !l.has_traffic_control));
    assert_eq!(map.counts.nodes, 6 + 11 + 6 + 5 + 5 + 6);
    assert_eq!(map.drawables.crossings, [vec![[0.0, -3.0], [0.0, 3.0], [3.0, 3.0], [3.0, -3.0]]]);
    assert_eq!(map.drawables.drivable_areas.len(), 2);
    assert_eq!(map.drawables.drivable_areas[0][1], [1.0, 0.0], "area 9 before area 12");
    assert_eq!(map.source_sha256.len(), 64);

    // The scene's lateral rule (6 m, 45°) drops the opposite-direction left neighbour and keeps
    // the right one.
    let lanes: Vec<u32> = (0..3).collect();
    let vectors = lane_vectors(&map, &lanes, &SceneFrame::new([0.0, 0.0], 0.0));
    let rel = relations(&map, &lanes, &vectors, &AdjacencyConfig::default());
    let lane_of = |v: u32| vectors[v as usize].lane_id;
    assert!(rel.left().iter().all(|e| lane_of(e[0]) != 1), "{:?}", rel.left());
    assert!(rel.left().iter().any(|e| lane_of(e[0]) == 3 && lane_of(e[1]) == 1), "lane 3's same-direction left neighbour stays");
    assert!(!rel.right().is_empty() && rel.right().iter().all(|e| lane_of(e[0]) == 1 && lane_of(e[1]) == 3));
}

#[test]
fn map_refusals_name_the_file_and_the_lane() {
    let r = parse_map(b"{\"lane_segments\": {\n\"1\": [}", Path::new("toy.json"), 1.0, 30.0).unwrap_err();
    assert_eq!((r.kind, r.input.as_str(), r.line), (RejectKind::MalformedMap, "toy.json", Some(2)), "{r}");
    assert!(r.message.starts_with("not a map JSON"), "{r}");

    let with = |edit: &dyn Fn(&mut serde_json::Value)| {
        let mut m = neighbour_map();
        edit(&mut m["lane_segments"]["3"]);
        parse_toy(&m).expect_err("refused")
    };
    let cases: Vec<(Rejection, &str)> = vec![
        (
            with(&|l| {
                for k in ["centerline", "left_lane_boundary", "right_lane_boundary"] {
                    l.as_object_mut().unwrap().remove(k);
                }
            }),
            "no centerline, and its boundaries (left none, right none)",
        ),
        (with(&|l| l["lane_type"] = json!("TRAM")), "lane_type `TRAM`, expected VEHICLE, BIKE or BUS"),
        (with(&|l| l["centerline"] = points(&[[0.0, 0.0]])), "centerline has 1 point(s)"),
        (with(&|l| l.as_object_mut().unwrap().remove("is_intersection").map(|_| ()).unwrap()), "missing field `is_intersection`"),
        (with(&|l| l["successors"] = json!(["x"])), "invalid type"),
        (with(&|l| l["id"] = json!(3000)), "keyed `3` but its id is 3000"),
    ];
    for (r, text) in cases {
        assert_eq!((r.kind, r.input.as_str()), (RejectKind::MalformedMap, "toy.json"), "{r}");
        assert!(r.lane_id == Some(3) || r.lane_id == Some(3000), "{r}");
        assert!(r.message.contains(text), "`{text}` not in {r}");
        // a value of the wrong shape also names the file's line (the toy map is one line)
        let shape = text.starts_with("missing field") || text == "invalid type";
        let at = if shape { "toy.json:1 (lane 3" } else { "toy.json (lane 3" };
        assert!(r.to_string().contains(at), "`{at}` not in {r}");
    }
    let r = parse_toy(&json!({"lane_segments": {}})).unwrap_err();
    assert!(r.message.contains("no lane segments"), "{r}");
    let r = parse_toy(&json!({"drivable_areas": {}})).unwrap_err();
    assert!(r.message.contains("missing field `lane_segments`"), "{r}");
    // a syntax error inside a lane is the file's, with its line
    let r =
        parse_map(b"{\"lane_segments\": {\"3\": {\"id\": 3,\n\"is_intersection\": tru}}}", Path::new("toy.json"), 1.0, 30.0).unwrap_err();
    assert!(r.message.starts_with("not a map JSON") && r.line == Some(2) && r.lane_id.is_none(), "{r}");
    let mut m = neighbour_map();
    m["pedestrian_crossings"]["7"].as_object_mut().unwrap().remove("edge2");
    assert!(parse_toy(&m).unwrap_err().message.contains("pedestrian_crossings `7`: missing field `edge2`"));
}

#[test]
fn a_lane_listed_twice_reads_as_its_last_entry() {
    // as a JSON object reads (and as serde_json::Value would keep it): the last entry wins
    let first = toy_lane(1, &[[0.0, 0.0], [10.0, 0.0]]);
    let last = toy_lane(1, &[[0.0, 5.0], [10.0, 5.0]]);
    let text = format!("{{\"lane_segments\": {{\"1\": {first}, \"1\": {last}}}}}");
    let map = parse_map(text.as_bytes(), Path::new("toy.json"), 1.0, 30.0).unwrap();
    assert_eq!(map.lanes.len(), 1);
    assert_eq!(map.lanes[0].centerline, [[0.0, 5.0], [10.0, 5.0]]);
}
