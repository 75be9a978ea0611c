//! Argoverse 2 scenes end to end (docs/reference.md §6.1): a toy split written here, with a
//! fork, a merge, a same-direction and an opposite-direction neighbour, a lane naming a lane
//! outside the map and a bike lane, whose every relation is computed by hand; scenarios
//! without a map or with a malformed one rejected alone; the 23 shared scenarios through
//! preprocess, label and the reader.

mod common;

use common::av2::{ToyRow, toy_lane, toy_map_json, write_scenario};
use common::{assert_success, path_str, read_json, run_htkit, stderr_text};
use htkit::map::{LaneType, TurnDirection};
use htkit::scene::{HeadingSource, RELATION_NAMES, Scene};
use htkit::sequence::{ObjectClass, ObjectType, TrackCategory};
use htkit::shard::scenes::read_scenes;
use htkit::timebase::{Tick, TimeBase};
use serde_json::json;
use std::path::{Path, PathBuf};

const AV2: TimeBase = TimeBase { history_steps: 50, future_steps: 60, tick: Tick::Regular { seconds: 0.1 } };

fn temp(name: &str) -> PathBuf {
    let d = std::path::PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(format!("htkit-av2-scenes-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

/// A track over `steps` at position `at(step)`, heading `heading`, velocity `velocity`.
fn track(id: &str, object_type: &'static str, category: i64, steps: std::ops::Range<i64>, at: impl Fn(i64) -> [f64; 2]) -> Vec<ToyRow> {
    steps
        .map(|k| {
            let p = at(k);
            ToyRow { track: id.into(), object_type, category, step: k, x: p[0], y: p[1], heading: 0.0, velocity: [0.0, 0.0] }
        })
        .collect()
}

/// The focal "f" drives east along lane 1 at 5 m/s (at the origin at step 49), its own heading
/// 0.2 rad (11.5° off its motion: kept); the AV drives beside it on lane 5; cyclist "c" rides
/// the bike lane; pedestrian "p" stands at (5, 6); "gone" ends before t = 0 and "far" is 500 m
/// away (neither is an agent).
fn toy_rows(steps: i64) -> Vec<ToyRow> {
    let mut f = track("f", "vehicle", 3, 0..steps, |k| [(k - 49) as f64 * 0.5, 0.0]);
    for r in &mut f {
        r.heading = 0.2;
        r.velocity = [5.0, 0.0];
    }
    let mut av = track("AV", "vehicle", 1, 0..steps, |k| [(k - 49) as f64 * 0.5, -3.5]);
    for r in &mut av {
        r.velocity = [5.0, 0.0];
    }
    let mut rows = f;
    rows.extend(av);
    rows.extend(track("p", "pedestrian", 0, 0..steps, |_| [5.0, 6.0]));
    rows.extend(track("c", "cyclist", 2, 0..steps, |k| [2.0 + (k - 49) as f64 * 0.3, -7.0]));
    rows.extend(track("gone", "vehicle", 0, 0..30, |k| [k as f64, 1.0]));
    rows.extend(track("far", "vehicle", 1, 0..steps, |_| [500.0, 0.0]));
    rows
}

/// One 10 m segment per lane, so vector v is lane v + 1. Lane 1 (0,0)→(10,0) forks into 2
/// (up to (20,2)) and 3 (down to (20,-2)), which merge into 4 (an intersection lane from
/// (20,0)). Lane 5, 3.5 m right of lane 1 in the same direction, lists lane 1 as its left
/// neighbour and successor 99 (outside the map). Lane 6, 3.5 m left of lane 1, runs the other
/// way and is listed as lane 1's left neighbour (as AV2 lists opposite lanes); lane 1's right
/// neighbour is 5. Lane 7 is a bike lane 7 m right.
fn toy_map() -> serde_json::Value {
    let mut l1 = toy_lane(1, &[[0.0, 0.0], [10.0, 0.0]]);
    l1["successors"] = json!([2, 3]);
    l1["left_neighbor_id"] = json!(6);
    l1["right_neighbor_id"] = json!(5);
    let mut l2 = toy_lane(2, &[[10.0, 0.0], [20.0, 2.0]]);
    l2["predecessors"] = json!([1]);
    l2["successors"] = json!([4]);
    let mut l3 = toy_lane(3, &[[10.0, 0.0], [20.0, -2.0]]);
    l3["predecessors"] = json!([1]);
    l3["successors"] = json!([4]);
    let mut l4 = toy_lane(4, &[[20.0, 0.0], [30.0, 0.0]]);
    l4["predecessors"] = json!([2, 3]);
    l4["is_intersection"] = json!(true);
    let mut l5 = toy_lane(5, &[[0.0, -3.5], [10.0, -3.5]]);
    l5["left_neighbor_id"] = json!(1);
    l5["successors"] = json!([99]);
    let mut l6 = toy_lane(6, &[[10.0, 3.5], [0.0, 3.5]]);
    l6["left_neighbor_id"] = json!(1);
    let mut l7 = toy_lane(7, &[[0.0, -7.0], [10.0, -7.0]]);
    l7["lane_type"] = json!("BIKE");
    toy_map_json(vec![l1, l2, l3, l4, l5, l6, l7])
}

fn preprocess(split: &Path, out: &Path, extra: &[&str]) -> std::process::Output {
    let mut args = vec!["preprocess", "--scenario-dir", path_str(split), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

fn scenes_of(out: &Path) -> Vec<Scene> {
    common::scene_shard_files(out).iter().flat_map(|f| read_scenes(out, &f.file_name().unwrap().to_string_lossy(), &AV2).unwrap()).collect()
}

fn edges(s: &Scene, name: &str) -> Vec<[u32; 2]> {
    s.relations.edges[RELATION_NAMES.iter().position(|n| *n == name).unwrap()].clone()
}

#[test]
fn a_toy_split_gives_its_hand_computed_scene_and_rejects_scenarios_alone() {
    let dir = temp("toy");
    let split = dir.join("val");
    let map = toy_map();
    write_scenario(&split, "a-toy", &toy_rows(110), "f", Some(&map));
    write_scenario(&split, "b-test", &toy_rows(50), "f", Some(&map));
    write_scenario(&split, "c-nomap", &toy_rows(110), "f", None);
    write_scenario(&split, "d-badmap", &toy_rows(110), "f", None);
    std::fs::write(split.join("d-badmap/log_map_archive_d-badmap.json"), "{\"lane_segments\": {\"1\": ").unwrap();
    let out = dir.join("out");
    let o = preprocess(&split, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "two scenarios rejected: {}", stderr_text(&o));

    // The rejections name the scenario's map and why; the others go on.
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    let rows: Vec<&str> = tsv.lines().skip(1).collect();
    assert_eq!(rows.len(), 2, "{tsv}");
    assert!(rows[0].contains("c-nomap/log_map_archive_c-nomap.json") && rows[0].contains("missing_map"), "{}", rows[0]);
    assert!(rows[1].contains("d-badmap/log_map_archive_d-badmap.json") && rows[1].contains("malformed_map"), "{}", rows[1]);

    let manifest = read_json(&out.join("manifest.json"));
    assert_eq!(manifest["dataset"], "argoverse2");
    assert_eq!(manifest["time_base"], json!({"history_steps": 50, "future_steps": 60, "tick": {"kind": "regular", "seconds": 0.1}}));
    assert_eq!(manifest["split"], "val");
    assert_eq!(manifest["lane_features_not_provided"], json!(["traf"]));
    assert!(manifest["lane_features_derived"]["turn"].as_str().unwrap().contains("30°"));
    let report = read_json(&out.join("scenes-00000.report.json"));
    let sha = htkit::util::hash::sha256_hex(map.to_string().as_bytes());
    assert_eq!(report["maps"], json!({"a-toy": sha, "b-test": sha}), "each input's map SHA-256");

    let scenes = scenes_of(&out);
    let ids: Vec<&str> = scenes.iter().map(|s| s.scene_id.as_str()).collect();
    assert_eq!(ids, ["val/a-toy", "val/b-test"]);
    let s = &scenes[0];
    assert_eq!(s.time_base, AV2);
    assert_eq!((s.heading_source, s.frame.theta, s.frame.origin), (HeadingSource::Dataset, 0.2, [0.0, 0.0]));
    assert_eq!(s.timestamps.len(), 110);
    assert!((s.timestamps[0] + 4.9).abs() < 1e-9 && s.timestamps[49] == 0.0 && (s.timestamps[109] - 6.0).abs() < 1e-9);
    assert!(s.has_future() && !scenes[1].has_future(), "the 50-step scenario has no future");
    assert_eq!(scenes[1].agents[0].future_valid.iter().filter(|&&v| v).count(), 0);

    // Agents: focal, AV, then the others by track id, with their types and categories.
    let agents: Vec<(&str, ObjectClass, ObjectType, TrackCategory)> =
        s.agents.iter().map(|a| (a.track_id.as_str(), a.class, a.object_type, a.category)).collect();
    assert_eq!(
        agents,
        [
            ("f", ObjectClass::Agent, ObjectType::Vehicle, TrackCategory::Focal),
            ("AV", ObjectClass::Av, ObjectType::Vehicle, TrackCategory::Unscored),
            ("c", ObjectClass::Others, ObjectType::Cyclist, TrackCategory::Scored),
            ("p", ObjectClass::Others, ObjectType::Pedestrian, TrackCategory::Fragment),
        ]
    );
    let (c, sn) = (0.2f64.cos(), 0.2f64.sin());
    let f = &s.agents[0];
    assert_eq!((f.history.len(), f.future.len()), (50, 60));
    // 0.5 m east a step, seen in a frame turned 0.2 rad left: (0.5 cos, -0.5 sin) per step.
    let close = |a: [f32; 2], b: [f64; 2]| (a[0] as f64 - b[0]).abs() < 1e-5 && (a[1] as f64 - b[1]).abs() < 1e-5;
    assert!(close(f.future[59], [30.0 * c, -30.0 * sn]), "{:?}", f.future[59]);
    assert!(close([f.features[49][0], f.features[49][1]], [0.5 * c, -0.5 * sn]));
    let heading = f.heading.as_ref().unwrap();
    assert_eq!(heading.len(), 110);
    assert!(heading.iter().all(|h| h.abs() < 1e-7), "the focal's own heading is the x-axis");
    assert!(s.agents[1].heading.as_ref().unwrap().iter().all(|h| (*h as f64 + 0.2).abs() < 1e-6));
    let v = f.velocity.as_ref().unwrap();
    assert!(close(v[10], [5.0 * c, -5.0 * sn]) && close(v[109], [5.0 * c, -5.0 * sn]));
    let p = &s.agents[3];
    assert!(close(p.position, [5.0 * c + 6.0 * sn, -5.0 * sn + 6.0 * c]));

    // Lane vectors: one per lane, lanes by id.
    let lanes: Vec<(i64, LaneType)> = s.vectors.iter().map(|v| (v.lane_id, v.lane_type)).collect();
    let vehicle = LaneType::Vehicle;
    assert_eq!(lanes, [(1, vehicle), (2, vehicle), (3, vehicle), (4, vehicle), (5, vehicle), (6, vehicle), (7, LaneType::Bike)]);
    let v0 = &s.vectors[0];
    assert!(close(v0.position, [5.0 * c, -5.0 * sn]) && close(v0.delta, [10.0 * c, -10.0 * sn]) && (v0.heading + 0.2).abs() < 1e-6);
    assert!(s.vectors.iter().all(|v| !v.traffic_control && v.turn == TurnDirection::None), "traf not provided; no turn in 10 m");
    let intersect: Vec<bool> = s.vectors.iter().map(|v| v.intersection).collect();
    assert_eq!(intersect, [false, false, false, true, false, false, false]);

    // Relations by hand: 0 → {1, 2} → 3 (a fork and a merge); 4 → 99 dropped.
    assert_eq!(edges(s, "suc_1"), [[0, 1], [0, 2], [1, 3], [2, 3]]);
    assert_eq!(edges(s, "pre_1"), [[1, 0], [2, 0], [3, 1], [3, 2]]);
    assert_eq!(edges(s, "suc_2"), [[0, 3]]);
    assert_eq!(edges(s, "pre_2"), [[3, 0]]);
    for k in 3..=6 {
        assert!(edges(s, &format!("suc_{k}")).is_empty() && edges(s, &format!("pre_{k}")).is_empty());
    }
    // Lateral: lane 5's left is lane 1 and lane 1's right is lane 5; lane 1's listed left
    // neighbour (6) and lane 6's (1) run the other way: the 45° gate drops both.
    assert_eq!(edges(s, "left"), [[4, 0]]);
    assert_eq!(edges(s, "right"), [[0, 4]]);
    // Merge: 0 has two successors, 3 two predecessors.
    let merge = [[0, 1], [0, 2], [1, 0], [1, 3], [2, 0], [2, 3], [3, 1], [3, 2]];
    assert_eq!(edges(s, "merge"), merge);
    // Overlap: the merge pairs and 1-2, which start at the same point (0 m < th_o = 1 m).
    assert_eq!(edges(s, "overlap"), [[0, 1], [0, 2], [1, 0], [1, 2], [1, 3], [2, 0], [2, 1], [2, 3], [3, 1], [3, 2]]);

    // Labels run on it unchanged and name the agents of the scenes.
    let labels = run_htkit(&["label", "--scenes", path_str(&out), "--quiet"]);
    assert_success(&labels);
    assert_eq!(read_json(&out.join("labels/summary.json"))["all"]["agents"], 8);

    // One output directory holds one dataset: AV1 into it is refused by name.
    let o = common::run_preprocess(&common::csv_dir("numbered_1_to_200"), &common::map_dir(), &out, &[]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("holds argoverse2 scenes") && e.contains("one dataset"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn input_flags_name_the_dataset_each_expects() {
    let dir = temp("flags");
    let split = dir.join("val");
    write_scenario(&split, "a", &toy_rows(110), "f", Some(&toy_map()));
    let out = path_str(&dir).to_string() + "/out";
    let refused = |args: &[&str], expect: &str| {
        let o = run_htkit(args);
        assert_eq!(o.status.code(), Some(2), "{args:?}");
        assert!(stderr_text(&o).contains(expect), "{args:?}: {}", stderr_text(&o));
    };
    let s = path_str(&split);
    let maps = common::map_dir();
    let m = path_str(&maps);
    refused(&["preprocess", "--csv-dir", s, "--map-dir", m, "--out", &out], "give it as --scenario-dir");
    refused(&["preprocess", "--scenario-dir", s, "--map-dir", m, "--out", &out], "cannot be used with");
    refused(&["preprocess", "--csv-dir", s, "--out", &out], "--csv-dir needs --map-dir");
    refused(&["preprocess", "--out", &out], "no input");
    let csvs = common::csv_dir("numbered_1_to_200");
    refused(&["preprocess", "--scenario-dir", path_str(&csvs), "--out", &out], "holds Argoverse 1 CSVs");
    // check reads the scenarios alone.
    assert_success(&run_htkit(&["check", "--scenario-dir", s, "--quiet"]));
    std::fs::remove_dir_all(&dir).unwrap();
}

/// AV2 inputs are listed as AV1's (issue 34): a dangling link and a loop in the split directory
/// are rejected by name (they were skipped without a word), a lane of no length is dropped and
/// listed as `degenerate_lane` (it was kept with a heading of 0), and the maps' counts
/// (`dropped_lane_references`, …) are written in the shard report and the summary.
#[test]
fn links_that_lead_nowhere_and_lanes_of_no_length_are_listed() {
    let dir = temp("listed");
    let split = dir.join("val");
    let mut map = toy_map();
    let mut l8 = toy_lane(8, &[[40.0, 0.0], [40.0, 0.0], [40.0, 0.0]]);
    l8["predecessors"] = json!([4]);
    map["lane_segments"]["8"] = l8;
    map["lane_segments"]["4"]["successors"] = json!([8]);
    write_scenario(&split, "a-toy", &toy_rows(110), "f", Some(&map));
    std::os::unix::fs::symlink(dir.join("nowhere"), split.join("b-dangling")).unwrap();
    std::os::unix::fs::symlink(split.join("c-loop"), split.join("c-loop")).unwrap();
    let out = dir.join("out");
    let o = preprocess(&split, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr_text(&o));
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    let rows: Vec<Vec<&str>> = tsv.lines().skip(1).map(|l| l.split('\t').collect()).collect();
    assert_eq!(rows.len(), 3, "{tsv}");
    let lane = &rows[0];
    assert!(lane[0].ends_with("a-toy/log_map_archive_a-toy.json") && lane[2] == "8" && lane[3] == "degenerate_lane", "{lane:?}");
    assert_eq!(lane[4], "lane_segments `8`: its centerline of 3 points has zero length (every point at (40, 0)): the lane is dropped");
    for (row, name) in rows[1..].iter().zip(["b-dangling", "c-loop"]) {
        assert!(row[0].ends_with(&format!("{name}/scenario_{name}.parquet")) && row[3] == "io", "{row:?}");
        assert!(row[4].contains("the scenario folder is a symbolic link that leads nowhere"), "{row:?}");
    }
    let counts = json!({"maps": 1, "dropped_lane_references": 2, "dropped_lanes": 1, "one_sided_links": 0});
    assert_eq!(read_json(&out.join("scenes-00000.report.json"))["map_counts"], counts, "successor 99 of lane 5 and 8 of lane 4");
    let summary = read_json(&out.join("summary.json"));
    assert_eq!((&summary["map_counts"], summary["map_lanes_dropped"].as_u64()), (&counts, Some(1)));
    assert_eq!(summary["rejected_by_reason"], json!({"degenerate_lane": 1, "io": 2}));
    let scenes = scenes_of(&out);
    assert_eq!(scenes.len(), 1);
    assert!(scenes[0].vectors.iter().all(|v| v.lane_id != 8), "the lane of no length is not in the scene");
    std::fs::remove_dir_all(&dir).unwrap();
}

fn shared_av2() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

#[test]
fn the_shared_scenarios_become_scenes_with_their_invariants() {
    let dir = temp("shared");
    let out = dir.join("out");
    let o = preprocess(&shared_av2(), &out, &["--label", "--split", "av2"]);
    assert_success(&o);
    let summary = read_json(&out.join("summary.json"));
    assert_eq!((summary["scenes_written"].as_u64(), summary["rejected"].as_u64()), (Some(23), Some(0)));
    // The maps' counts, where docs/reference.md §2.4 says: 515 references to lanes outside the 23 maps.
    assert_eq!(summary["map_counts"]["maps"], 23);
    assert_eq!(summary["map_counts"]["dropped_lane_references"], 515);
    assert_eq!(summary["map_counts"]["dropped_lanes"], 0);
    let scenes = scenes_of(&out);
    assert_eq!(scenes.len(), 23);
    let mut by_source = std::collections::BTreeMap::<&str, usize>::new();
    for s in &scenes {
        *by_source.entry(s.heading_source.name()).or_default() += 1;
        assert!(s.scene_id.starts_with("av2/"));
        let focal = &s.agents[0];
        assert_eq!((focal.class, focal.category), (ObjectClass::Agent, TrackCategory::Focal), "{}", s.scene_id);
        assert_eq!(focal.position, [0.0, 0.0]);
        assert!(s.agents.iter().skip(1).all(|a| a.category != TrackCategory::Focal));
        if let Some(av) = s.agents.get(1).filter(|a| a.class == ObjectClass::Av) {
            assert_eq!(av.track_id, "AV");
        }
        // Every agent has AV2's heading and velocity at every step; x-axis = the focal's motion.
        assert!(s.agents.iter().all(|a| a.heading.as_ref().is_some_and(|h| h.len() == 110) && a.velocity.is_some()));
        if s.heading_source == HeadingSource::Dataset {
            assert!(focal.heading.as_ref().unwrap()[49].abs() < 1e-6, "{}", s.scene_id);
        }
        let tick = s.timestamps.windows(2).map(|w| w[1] - w[0]);
        assert!(tick.clone().all(|d| (d - 0.1).abs() < 1e-9), "{}: a regular 0.1 s tick", s.scene_id);
        assert_eq!(s.has_future(), !s.sequence_id.starts_with("0a0af725"), "{}", s.scene_id);
        assert!(s.vectors.iter().all(|v| !v.traffic_control));
        // Lateral neighbours pass the 45° gate: no opposite-direction left or right.
        for name in ["left", "right"] {
            for [u, v] in edges(s, name) {
                let d = (s.vectors[u as usize].heading - s.vectors[v as usize].heading).rem_euclid(std::f32::consts::TAU);
                assert!(d.min(std::f32::consts::TAU - d) < 45f32.to_radians() + 1e-4, "{} {name} {u} {v}", s.scene_id);
            }
        }
    }
    // The focal of 01844147 has its own heading ~154° off its motion: the displacement rule.
    let odd = scenes.iter().find(|s| s.sequence_id.starts_with("01844147")).unwrap();
    assert_eq!(odd.heading_source, HeadingSource::Displacement);
    assert!(by_source["dataset"] >= 20, "{by_source:?}");
    assert!(scenes.iter().any(|s| s.vectors.iter().any(|v| v.lane_type == LaneType::Bike)), "bike lanes kept");
    assert!(scenes.iter().any(|s| s.vectors.iter().any(|v| v.turn != TurnDirection::None)), "turns derived");
    let types: std::collections::BTreeSet<ObjectType> = scenes.iter().flat_map(|s| s.agents.iter().map(|a| a.object_type)).collect();
    assert!(types.len() >= 5, "{types:?}");
    // Label shards of the same run, one row per agent.
    let agents: usize = scenes.iter().map(|s| s.agents.len()).sum();
    assert_eq!(read_json(&out.join("labels/summary.json"))["all"]["agents"].as_u64(), Some(agents as u64));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_map_of_another_scenario_is_refused_where_no_lane_is_near_the_focal() {
    let dir = temp("othermap");
    let split = dir.join("val");
    // The shared map of 0a0a2bb7 (Pittsburgh) under a toy scenario at the origin of the toy map.
    let other = shared_av2().join("0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca/log_map_archive_0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca.json");
    let map: serde_json::Value = serde_json::from_slice(&std::fs::read(other).unwrap()).unwrap();
    write_scenario(&split, "a-swapped", &toy_rows(110), "f", Some(&map));
    write_scenario(&split, "b-own", &toy_rows(110), "f", Some(&toy_map()));
    let out = dir.join("out");
    let o = preprocess(&split, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr_text(&o));
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    let rows: Vec<&str> = tsv.lines().skip(1).collect();
    assert_eq!(rows.len(), 1, "{tsv}");
    assert!(rows[0].contains("a-swapped/log_map_archive_a-swapped.json") && rows[0].contains("malformed_map"), "{}", rows[0]);
    assert!(rows[0].contains("no lane within 50 m of the focal track"), "{}", rows[0]);
    assert_eq!(scenes_of(&out).len(), 1);
    std::fs::remove_dir_all(&dir).unwrap();
}
