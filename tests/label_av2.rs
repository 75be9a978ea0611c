//! Labels on Argoverse 2 (docs/reference.md §6.2): the shared AV2 scenarios through the CLI,
//! scored against the by-eye gold labels of `labels_gold/gold_av2.csv`; and toy AV2 scenes
//! (50 + 60 steps at a regular 0.1 s tick) for the AV2 rules: the shrinking steps at a
//! track's ends are not a slow-down or a stop, static object types, lane types, a standing
//! object whose position wanders while its velocity column stays 0.

mod common;

use common::{ToyLane, assert_success, lane, parse_toy_map, path_str, read_json, run_htkit};
use htkit::config::Config;
use htkit::label::{AgentLabel, Maneuver, Rule, label_scene};
use htkit::map::{LaneMap, LaneType};
use htkit::scene::{Scene, build_scene};
use htkit::sequence::{ObjectClass, ObjectType, Sequence, Track};
use std::collections::HashMap;
use std::path::PathBuf;

const AV2: htkit::timebase::TimeBase = htkit::dataset::av2::TIME_BASE;
const STEPS: usize = 110;
const T0: usize = 49;

fn av2_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

/// One row of `gold_av2.csv` (the reason, last and quoted, is kept whole).
struct Gold {
    scene: String,
    track: String,
    class: Maneuver,
    confidence: String,
    parked: bool,
}

fn gold() -> Vec<Gold> {
    common::read_gold("gold_av2.csv")
        .into_iter()
        .map(|g| Gold { scene: g.scene_id, track: g.track_id, class: g.class, confidence: g.confidence, parked: g.parked })
        .collect()
}

/// The agreement floor on the high- and medium-confidence gold labels (issue #21 asked 90 %,
/// #35 95 %). The rules reach 56 of 58 (0.966); the two misses are printed (an F whose leader is
/// off an unmapped entrance, an erratic crawl gold calls U). The N whose slow drift its track's
/// end cut short at 1.4 m is found since labels v4 (`lane_change_at_window_end`).
const GOLD_FLOOR: f64 = 0.95;

/// The judge on AV2: every shared scenario preprocessed and labelled through the CLI
/// (`--split av2` gives the gold file's scene ids; the ROI is widened to 200 m because 7 of the
/// 62 gold vehicles lie 125-175 m from the focal track, outside the default 100 m square).
/// Prints the confusion table and the misses
/// (`cargo test --release --test label_av2 gold -- --nocapture`).
#[test]
fn av2_labels_agree_with_the_gold_set() {
    let base = common::temp_dir("label_av2_gold");
    let cfg = base.join("htkit.toml");
    std::fs::write(&cfg, "[scene]\nroi_half_size = 200.0\n").unwrap();
    let out = base.join("scenes");
    let o = run_htkit(&[
        "preprocess",
        "--scenario-dir",
        path_str(&av2_dir()),
        "--out",
        path_str(&out),
        "--split",
        "av2",
        "--label",
        "--config",
        path_str(&cfg),
        "--quiet",
    ]);
    assert_success(&o);
    let labels_dir = out.join("labels");
    let mut by_key: HashMap<(String, String), AgentLabel> = HashMap::new();
    for f in common::files_with_extension(&labels_dir, "parquet") {
        for r in htkit::shard::labels::read_labels(&labels_dir, &f.file_name().unwrap().to_string_lossy()).unwrap() {
            by_key.insert((r.scene_id.clone(), r.label.track_id.clone()), r.label);
        }
    }
    let gold = gold();
    assert_eq!(gold.len(), 62);
    let mut confusion = [[0usize; 6]; 6];
    let (mut agree_all, mut wrong) = (0usize, Vec::new());
    let mut parked_agree = 0;
    for g in &gold {
        let l = by_key.get(&(g.scene.clone(), g.track.clone())).unwrap_or_else(|| panic!("{} {}: not an agent", g.scene, g.track));
        agree_all += (l.maneuver == g.class) as usize;
        parked_agree += (l.parked() == g.parked) as usize;
        if g.confidence == "low" {
            continue;
        }
        confusion[g.class as usize][l.maneuver as usize] += 1;
        if l.maneuver != g.class {
            wrong.push(format!(
                "{} {} ({}): gold {}, htkit {} ({})",
                g.scene,
                g.track,
                g.confidence,
                g.class.letter(),
                l.maneuver.letter(),
                l.rule.name()
            ));
        }
    }
    let judged: usize = confusion.iter().flatten().sum();
    let agree: usize = (0..6).map(|c| confusion[c][c]).sum();
    println!("gold \\ htkit  {}", Maneuver::LETTERS.join("  "));
    for m in Maneuver::ALL {
        println!("{:>12}  {}", m.letter(), confusion[m as usize].map(|n| format!("{n:>2}")).join(" "));
    }
    println!(
        "agreement {agree}/{judged} (high + medium), {agree_all}/{} (all), parked flag {parked_agree}/{}; disagreements:\n{}",
        gold.len(),
        gold.len(),
        wrong.join("\n")
    );
    assert_eq!(judged, 58);
    assert!(agree as f64 >= GOLD_FLOOR * judged as f64, "agreement {agree}/{judged} below {GOLD_FLOOR}:\n{}", wrong.join("\n"));
    // Every high-confidence label is right (issue #35; S and D first asked, the classes the
    // track-end artefact used to fake).
    for g in gold.iter().filter(|g| g.confidence == "high") {
        assert_eq!(by_key[&(g.scene.clone(), g.track.clone())].maneuver, g.class, "{} {}", g.scene, g.track);
    }

    // The summary reports what cleaning found.
    let summary = read_json(&labels_dir.join("summary.json"));
    let c = &summary["all"]["cleaning"];
    let agents = summary["all"]["agents"].as_u64().unwrap();
    assert_eq!(c["agents_with_velocity"].as_u64(), Some(agents), "{c}");
    assert!(c["track_end_frames"].as_u64().unwrap() >= 8 * agents, "about 10 discounted steps a track: {c}");
    assert!(c["velocity_first_row"].as_u64().unwrap() > 0 && c["standing_jump_agents"].as_u64().unwrap() > 0, "{c}");
}

/// A toy road: lane 1 along y = 0 and lane 2 along y = 3.5 (its left neighbour), x = -200..400.
fn road() -> LaneMap {
    let straight = |id: i64, y: f64| lane(id, &(0..=60).map(|i| [-200.0 + 10.0 * i as f64, y]).collect::<Vec<_>>());
    let mut l1: ToyLane = straight(1, 0.0);
    l1.left = Some(2);
    let mut l2 = straight(2, 3.5);
    l2.right = Some(1);
    parse_toy_map("road.xml", &[l1, l2])
}

/// An AV2 track: `at(step)` the position (None: not observed), `vel(step)` the dataset's own
/// velocity there; heading from the velocity (0 when still).
fn av2_track(
    id: &str,
    class: ObjectClass,
    kind: ObjectType,
    at: impl Fn(usize) -> Option<[f64; 2]>,
    vel: impl Fn(usize) -> [f64; 2],
) -> Track {
    let mut t = Track::from_fn(id, class, STEPS, at);
    t.object_type = kind;
    t.velocity = Some((0..STEPS).map(|f| if t.valid[f] { vel(f) } else { [0.0; 2] }).collect());
    t.heading = Some((0..STEPS).map(|f| if t.valid[f] { vel(f)[1].atan2(vel(f)[0]) } else { 0.0 }).collect());
    t
}

/// The AGENT: 10 m/s along lane 1 through (0, 0) at t = 0, all 110 steps, steady; the scene
/// frame is the city frame.
fn focal() -> Track {
    av2_track("focal", ObjectClass::Agent, ObjectType::Vehicle, |f| Some([(f as f64 - T0 as f64), 0.0]), |_| [10.0, 0.0])
}

fn av2_scene(mut tracks: Vec<Track>) -> Scene {
    tracks.insert(0, focal());
    let seq = Sequence {
        id: "toy".into(),
        city: "PIT".into(),
        timestamps: (0..STEPS).map(|f| f as f64 * 0.1).collect(),
        tracks,
        time_base: AV2,
        frame_track: None,
    };
    let cfg = Config::default();
    build_scene(&seq, "av2", &road(), &cfg.scene, &cfg.adjacency, "toy").unwrap()
}

fn label_of<'a>(labels: &'a [AgentLabel], id: &str) -> &'a AgentLabel {
    labels.iter().find(|l| l.track_id == id).unwrap()
}

/// Positions of a steady 10 m/s track along y = `y` observed over `first..=last`, its steps
/// shrunk over the first and last 0.5 s as AV2's are (the measured ratios of the step to the
/// track's median: 0.51, 0.6, 0.7, 0.8, 0.91 towards the end; the same from the start).
fn shrinking(first: usize, last: usize, y: f64, x_at_first: f64) -> impl Fn(usize) -> Option<[f64; 2]> {
    const RATIO: [f64; 5] = [0.51, 0.6, 0.7, 0.8, 0.91];
    let mut x = vec![f64::NAN; STEPS];
    x[first] = x_at_first;
    for f in first + 1..=last {
        let from_start = f - first - 1;
        let from_end = last - f;
        let r = if from_start < 5 {
            RATIO[from_start]
        } else if from_end < 5 {
            RATIO[from_end]
        } else {
            1.0
        };
        x[f] = x[f - 1] + r;
    }
    move |f| (first..=last).contains(&f).then(|| [x[f], y])
}

/// The steps of a track shrink over its first and last 0.5 s: raw speeds from positions fall to
/// half at the end. That is not a slow-down (D) or a stop: with the track-end discount a
/// steady car is I; without it (label.track_end_seconds = 0) the same track reads D.
#[test]
fn shrinking_steps_at_a_track_end_are_not_a_slow_down() {
    // On lane 2: "early" observed from step 10 to step 85 (its track ends 3.6 s into the
    // future), "whole" over all 110 steps, 70 m ahead of it.
    let s = av2_scene(vec![
        av2_track("early", ObjectClass::Others, ObjectType::Vehicle, shrinking(10, 85, 3.5, -80.0), |_| [10.0, 0.0]),
        av2_track("whole", ObjectClass::Others, ObjectType::Vehicle, shrinking(0, STEPS - 1, 3.5, -20.0), |_| [10.0, 0.0]),
    ]);
    let cfg = Config::default();
    let labels = label_scene(&s, &cfg.label);
    for id in ["early", "whole"] {
        let l = label_of(&labels, id);
        assert_eq!(l.maneuver, Maneuver::Ignore, "{id}: {:?}", l.measured);
        assert!((l.measured.min_future_speed - 10.0).abs() < 0.3, "{id}: {:?}", l.measured.min_future_speed);
        assert_eq!(l.measured.stop_duration, 0.0);
        assert_eq!(l.measured.track.end_frames, 10, "5 steps at each end");
    }
    let mut off = cfg.label.clone();
    off.track_end_seconds = 0.0;
    let raw = label_scene(&s, &off);
    for id in ["early", "whole"] {
        let l = label_of(&raw, id);
        assert_eq!(l.maneuver, Maneuver::Decelerate, "{id}: the artefact, read as motion: {:?}", l.measured.min_future_speed);
    }
}

/// Static object types are S with parked set when still, else U; a static object whose
/// detected position wanders a metre back and forth is still.
#[test]
fn static_types_are_parked_or_unknown() {
    let wander = |x0: f64| move |f: usize| Some([x0 + 0.5 * (f as f64 * 0.15).sin(), 8.0]);
    let s = av2_scene(vec![
        av2_track("cone", ObjectClass::Others, ObjectType::Construction, wander(20.0), |_| [0.0; 2]),
        av2_track("sign", ObjectClass::Others, ObjectType::Static, |f| Some([-30.0, 9.0 + 0.001 * f as f64]), |_| [0.0; 2]),
        // A "static" object that drives at 6 m/s: the type is wrong or the track broken.
        av2_track("moving", ObjectClass::Others, ObjectType::Background, |f| Some([-60.0 + 0.6 * f as f64, 9.0]), |_| [6.0, 0.0]),
        // Seen for 0.5 s of history only: too short to judge.
        av2_track(
            "brief",
            ObjectClass::Others,
            ObjectType::RiderlessBicycle,
            |f| (45..=80).contains(&f).then_some([40.0, 9.0]),
            |_| [0.0; 2],
        ),
    ]);
    let labels = label_scene(&s, &Config::default().label);
    for id in ["cone", "sign"] {
        let l = label_of(&labels, id);
        assert_eq!((l.maneuver, l.rule), (Maneuver::Stop, Rule::Parked), "{id}");
        assert!(l.parked() && l.lane_positive.is_empty(), "{id}: a static object makes no lane decision");
    }
    assert_eq!(label_of(&labels, "moving").rule, Rule::StaticMoving);
    assert_eq!(label_of(&labels, "moving").maneuver, Maneuver::Unknown);
    assert_eq!(label_of(&labels, "brief").rule, Rule::TooShort);
}

/// Candidate lanes respect lane types: with lane 2 a BIKE lane, a car driving along it is
/// matched to no lane there (and to lane 1 only where within 2 m), a cyclist to lane 2; a
/// pedestrian is matched to none.
#[test]
fn candidate_lanes_respect_lane_types() {
    let along_lane_2 = |f: usize| Some([-40.0 + 0.5 * f as f64, 3.5]);
    let mut s = av2_scene(vec![
        av2_track("car", ObjectClass::Others, ObjectType::Vehicle, along_lane_2, |_| [5.0, 0.0]),
        av2_track("bike", ObjectClass::Others, ObjectType::Cyclist, along_lane_2, |_| [5.0, 0.0]),
        av2_track("walker", ObjectClass::Others, ObjectType::Pedestrian, |f| Some([-80.0 + 0.14 * f as f64, 0.5]), |_| [1.4, 0.0]),
    ]);
    for v in s.vectors.iter_mut().filter(|v| v.lane_id == 2) {
        v.lane_type = LaneType::Bike;
    }
    let labels = label_scene(&s, &Config::default().label);
    let lanes_of = |id: &str| label_of(&labels, id).measured.lane_sequence.clone();
    assert!(lanes_of("car").is_empty(), "3.5 m from lane 1, and lane 2 is a bike lane: {:?}", lanes_of("car"));
    assert!(label_of(&labels, "car").lane_positive.is_empty());
    assert_eq!(lanes_of("bike"), vec![2]);
    assert!(!label_of(&labels, "bike").lane_positive.is_empty());
    assert!(lanes_of("walker").is_empty() && label_of(&labels, "walker").lane_positive.is_empty());
    assert_eq!(label_of(&labels, "walker").maneuver, Maneuver::Ignore);
}

/// A parked car whose detected position wanders 3 m back and forth (speeds up to 1 m/s)
/// while its velocity column stays 0 is parked: the column witnesses it standing.
#[test]
fn a_parked_car_whose_position_wanders_with_zero_velocity_is_parked() {
    let wander = |f: usize| Some([30.0 + 1.5 * (f as f64 * 0.07).sin(), -4.0]);
    let s = av2_scene(vec![av2_track("parked", ObjectClass::Others, ObjectType::Vehicle, wander, |_| [0.0; 2])]);
    let labels = label_scene(&s, &Config::default().label);
    let l = label_of(&labels, "parked");
    assert_eq!((l.maneuver, l.rule), (Maneuver::Stop, Rule::Parked), "{:?}", l.measured);
    assert!(l.measured.track.standing_jumps > 0, "the wandering steps are reported");
    // Without the column (an Argoverse 1 track) the same positions are not still throughout.
    let mut no_column = s.clone();
    no_column.agents[1].velocity = None;
    assert!(!label_of(&label_scene(&no_column, &Config::default().label), "parked").parked());
}
