//! `htkit show` on WOMD scenes: the shared Scenario TFRecords preprocessed, then each scene
//! drawn with what its record holds besides the lanes (docs/reference.md §7), checked against
//! the reader: road lines with their styles, road edges, crosswalks, stop signs, the signal of
//! each controlled lane at t = 0 in its state's colour, and a ring around each track to predict;
//! the time bar readable at 1 s of history; drawn without them, saying so, when the file is gone.

mod common;

use common::womd::{FILES, womd_data};
use common::{assert_success, attr, elements, path_str, run_htkit, stderr_text, temp_dir};
use htkit::dataset::womd::{self, MapOptions, proto, scenario, tfrecord::RecordReader};
use htkit::render::markings::{SIGNAL_CAUTION, SIGNAL_GO, SIGNAL_STOP, SIGNAL_UNKNOWN};
use htkit::scene::Scene;
use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The shared Scenario files copied into a split `validation` and preprocessed once: (split
/// dir, scene output).
fn womd_scenes() -> Option<&'static (PathBuf, PathBuf)> {
    static DIRS: OnceLock<Option<(PathBuf, PathBuf)>> = OnceLock::new();
    DIRS.get_or_init(|| {
        let data = womd_data()?;
        let root = temp_dir("womd-show");
        let split = root.join("validation");
        std::fs::create_dir_all(&split).unwrap();
        for f in FILES {
            std::fs::copy(data.join(f), split.join(f)).unwrap();
        }
        let out = root.join("scenes");
        let o = run_htkit(&["preprocess", "--tfrecord-dir", path_str(&split), "--out", path_str(&out), "--quiet"]);
        // Exit 1: one degenerate lane of 637f20cafde22ff8 is dropped and listed.
        assert!(out.join("manifest.json").is_file(), "{}", stderr_text(&o));
        Some((split, out))
    })
    .as_ref()
}

/// What the reader finds in a file's one scenario, for the picture: the scenario, its decoded
/// record (the signals' raw states) and its id.
fn read_one(path: &Path) -> (womd::WomdScenario, proto::Scenario) {
    let s = womd::scenarios(path, MapOptions::default()).next().unwrap().unwrap();
    let record = RecordReader::open(path).unwrap().next().unwrap().unwrap();
    let decoded = scenario::decode(&path.display().to_string(), 0, &record.payload).unwrap();
    (s, decoded)
}

/// The state a `TrafficSignalLaneState.State` code shows: (data-state, colour).
fn expected_state(code: Option<i32>) -> (&'static str, &'static str) {
    match code {
        Some(1 | 4 | 7) => ("stop", SIGNAL_STOP),
        Some(2 | 5 | 8) => ("caution", SIGNAL_CAUTION),
        Some(3 | 6) => ("go", SIGNAL_GO),
        _ => ("unknown", SIGNAL_UNKNOWN),
    }
}

fn show(scenes: &Path, id: &str, out: &Path) -> (String, String) {
    let o = run_htkit(&["show", "--scenes", path_str(scenes), "--scene", id, "--out", path_str(out)]);
    assert_success(&o);
    (stderr_text(&o), std::fs::read_to_string(out).unwrap_or_default())
}

#[test]
fn a_womd_scene_shows_its_lines_stop_signs_signals_and_tracks_to_predict() {
    let Some((split, scenes)) = womd_scenes() else { return };
    let dir = temp_dir("womd-show-pictures");
    let mut signals_seen = 0;
    for file in FILES {
        let (read, decoded) = read_one(&split.join(file));
        let id = format!("validation/{}", read.sequence.id);
        let scene: Scene = htkit::shard::scenes::find_scene(scenes, &id).unwrap();
        let (err, svg) = show(scenes, &id, &dir.join(format!("{}.svg", read.sequence.id)));
        assert!(!err.contains("drawing without"), "{err}");

        // Road lines: each drawn one is the reader's line of that index, in its style; every
        // line passing within 10 m of an agent at t = 0 (inside the picture) is drawn.
        let lines: Vec<&(i64, i32, Vec<[f64; 2]>)> = read.features.road_lines.iter().filter(|l| l.2.len() >= 2).collect();
        let drawn: BTreeMap<usize, &str> = elements(&svg, "road-line")
            .iter()
            .map(|e| (attr(e, "data-i").unwrap().parse().unwrap(), attr(e, "data-style").unwrap()))
            .collect();
        assert!(!drawn.is_empty(), "{id}: road lines drawn");
        for (&i, &style) in &drawn {
            assert_eq!(style, womd::drawables::line_style(lines[i].1).name(), "{id}: road line {i}");
        }
        let near_agent = |p: [f64; 2]| {
            let q = scene.frame.to_scene(p);
            scene.agents.iter().any(|a| (q[0] - a.position[0] as f64).hypot(q[1] - a.position[1] as f64) < 10.0)
        };
        for (i, l) in lines.iter().enumerate() {
            if l.2.iter().any(|&p| near_agent(p)) {
                assert!(drawn.contains_key(&i), "{id}: road line {i} passes by an agent but is not drawn");
            }
        }
        assert!(!elements(&svg, "road-edge").is_empty() && !elements(&svg, "crossing").is_empty(), "{id}");
        // Each drawn style has its legend entry.
        let legend: BTreeSet<&str> = elements(&svg, "legend legend-road-line").iter().map(|e| attr(e, "data-legend").unwrap()).collect();
        assert_eq!(legend, drawn.values().copied().collect::<BTreeSet<&str>>(), "{id}");

        // Every stop sign, an octagon, and its legend entry.
        let signs = elements(&svg, "stop-sign");
        assert_eq!(signs.len(), read.features.stop_signs.len(), "{id}");
        assert!(!signs.is_empty() && signs.iter().all(|e| attr(e, "d").unwrap().matches(" L").count() == 7), "{id}: octagons");
        assert_eq!(elements(&svg, "legend legend-stop-sign").len(), 1, "{id}");

        // One signal per lane the history's signal states name, in the state the reader holds at
        // t = 0, its light in that state's colour.
        let controlled: BTreeSet<i64> = decoded
            .dynamic_map_states
            .iter()
            .take(scenario::CURRENT + 1)
            .flat_map(|s| s.lane_states.iter().filter_map(|l| l.lane))
            .collect();
        let expected: BTreeMap<i64, (&str, &str)> =
            read.lanes.iter().filter(|l| controlled.contains(&l.id)).map(|l| (l.id, expected_state(l.signal_now))).collect();
        let lines_of_svg: Vec<&str> = svg.lines().collect();
        let mut found: BTreeMap<i64, (&str, &str)> = BTreeMap::new();
        for (k, l) in lines_of_svg.iter().enumerate() {
            if attr(l, "class") == Some("signal") {
                let light = lines_of_svg[k + 1];
                assert_eq!(attr(light, "class"), Some("signal-light"), "{light}");
                let color = attr(light, "fill").filter(|f| *f != "none").or_else(|| attr(light, "stroke")).unwrap();
                found.insert(attr(l, "data-lane").unwrap().parse().unwrap(), (attr(l, "data-state").unwrap(), color));
            }
        }
        assert_eq!(found, expected, "{id}");
        signals_seen += found.len();
        if !found.is_empty() {
            assert!(!elements(&svg, "legend legend-signal").is_empty(), "{id}");
        }

        // A dashed ring around each track to predict (the AGENT among them).
        let to_predict: Vec<&str> = read.roles.to_predict.iter().map(|&(t, _)| read.sequence.tracks[t].id.as_str()).collect();
        let in_scene: BTreeSet<usize> =
            scene.agents.iter().enumerate().filter(|(_, a)| to_predict.contains(&a.track_id.as_str())).map(|(i, _)| i).collect();
        let rings: BTreeSet<usize> = elements(&svg, "marked").iter().map(|e| attr(e, "data-agent").unwrap().parse().unwrap()).collect();
        assert_eq!(rings, in_scene, "{id}");
        assert_eq!(rings.len(), to_predict.len(), "{id}: every track to predict is in the scene");
        assert!(rings.contains(&0), "the AGENT is the first track to predict");
        assert_eq!(elements(&svg, "legend legend-marked").len(), 1);

        // The time bar at WOMD's 1 s of history: t = 0 above the bar, clear of the −1.0 s
        // under it.
        let zero = elements(&svg, "time-zero");
        assert_eq!(zero.len(), 1, "{id}");
        let first = svg.lines().find(|l| l.ends_with(">−1.0 s</text>")).unwrap();
        assert!(attr(zero[0], "y").unwrap().parse::<f64>().unwrap() + 10.0 < attr(first, "y").unwrap().parse::<f64>().unwrap());
        // No city: the subtitle does not start with a separator.
        assert!(elements(&svg, "subtitle")[0].contains(&format!(">{} agents", scene.agents.len())), "{id}");
    }
    assert!(signals_seen > 0, "the shared scenarios have signal-controlled lanes");
}

#[test]
fn a_womd_scene_is_drawn_without_its_map_when_its_file_is_gone() {
    let Some((split, _)) = womd_scenes() else { return };
    let dir = temp_dir("womd-show-gone");
    let inputs = dir.join("validation");
    std::fs::create_dir_all(&inputs).unwrap();
    for f in FILES {
        std::fs::copy(split.join(f), inputs.join(f)).unwrap();
    }
    let scenes = dir.join("scenes");
    let _ = run_htkit(&["preprocess", "--tfrecord-dir", path_str(&inputs), "--out", path_str(&scenes), "--quiet"]);
    let id = "validation/ee519cf571686d19";
    let (err, svg) = show(&scenes, id, &dir.join("there.svg"));
    assert!(err.is_empty(), "{err}");
    let lanes = elements(&svg, "lane-vector").len();
    assert!(!elements(&svg, "stop-sign").is_empty());
    // The scenario's file replaced by the other one: searched, not found, said once.
    std::fs::copy(inputs.join(FILES[0]), inputs.join(FILES[1])).unwrap();
    let (err, svg) = show(&scenes, id, &dir.join("gone.svg"));
    assert_eq!(err.matches("drawing without").count(), 1, "{err}");
    assert!(err.contains("ee519cf571686d19") && err.contains(FILES[1]), "{err}");
    assert!(elements(&svg, "stop-sign").is_empty() && elements(&svg, "marked").is_empty());
    assert_eq!(elements(&svg, "lane-vector").len(), lanes, "the lanes are in the shards");
}
