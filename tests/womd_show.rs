//! `htkit show` on WOMD scenes: the shared Scenario TFRecords preprocessed, then each scene
//! drawn with what its record holds besides the lanes (docs/reference.md §7), checked against
//! the reader: road lines with their styles, road edges, crosswalks, stop signs, the signal of
//! each controlled lane at t = 0 in its state's colour, and a ring around each track to predict;
//! the time bar readable at 1 s of history; drawn without them, saying so, when the file is gone.
//! A model picture of a WOMD agent draws the challenge's miss boxes at 3 / 5 / 8 s, checked
//! against the metrics' port, and names the agent's trajectory type; an Argoverse one draws
//! neither.

mod common;

use common::womd::{FILES, womd_data};
use common::{assert_success, attr, elements, path_str, run_htkit, stderr_text, temp_dir};
use htkit::dataset::womd::{self, MapOptions, proto, scenario, tfrecord::RecordReader};
use htkit::eval::motion_metrics::miss::{is_match, is_miss, scaled_thresholds};
use htkit::eval::motion_scoring::{agent_group, config_for, ranked_modes, scene_tracks};
use htkit::predict::{LaneInput, ModelInput, ModelSpec};
use htkit::render::markings::{SIGNAL_CAUTION, SIGNAL_GO, SIGNAL_STOP, SIGNAL_UNKNOWN};
use htkit::render::views::{MISS_HIT, MISS_MISS};
use htkit::scene::Scene;
use htkit::trajectory_type::{MotionState, classify_trajectory};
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

/// The points of an SVG path's `d` ("M x y L x y ... Z").
fn path_points(d: &str) -> Vec<[f64; 2]> {
    d.trim_end_matches(" Z")
        .split(['M', 'L'])
        .filter(|p| !p.trim().is_empty())
        .map(|p| {
            let v: Vec<f64> = p.split_whitespace().map(|x| x.parse().unwrap()).collect();
            [v[0], v[1]]
        })
        .collect()
}

fn num(e: &str, name: &str) -> f64 {
    attr(e, name).unwrap_or_else(|| panic!("{name} in {e}")).parse().unwrap()
}

/// The text of a `<text>` element.
fn text_of(e: &str) -> &str {
    e.split_once('>').and_then(|(_, r)| r.strip_suffix("</text>")).unwrap_or("")
}

/// The trajectory type of agent `i` from the scene's own data (scene frame), as the
/// challenge's classification reads it.
fn trajectory_type(scene: &Scene, i: usize) -> Option<&'static str> {
    let a = &scene.agents[i];
    let h = scene.time_base.history_steps;
    let (heading, velocity) = (a.heading.as_ref()?, a.velocity.as_ref()?);
    let states: Vec<MotionState> = (0..h + scene.time_base.future_steps)
        .map(|t| {
            let (p, valid) = if t < h { (a.history[t], a.history_valid[t]) } else { (a.future[t - h], a.future_valid[t - h]) };
            MotionState { x: p[0] as f64, y: p[1] as f64, heading: heading[t], vx: velocity[t][0], vy: velocity[t][1], valid }
        })
        .collect();
    classify_trajectory(&states, h - 1).map(|t| t.name())
}

#[test]
fn a_womd_model_picture_draws_the_miss_boxes_of_the_port_and_the_trajectory_type() {
    let Some((split, scenes)) = womd_scenes() else { return };
    let dir = temp_dir("womd-show-miss");
    let (mut hits, mut misses, mut drawn) = (0, 0, 0);
    for file in FILES {
        let (read, _) = read_one(&split.join(file));
        let id = format!("validation/{}", read.sequence.id);
        let scene: Scene = htkit::shard::scenes::find_scene(scenes, &id).unwrap();
        let config = config_for(&scene.time_base).expect("WOMD scenes have the challenge's time base");
        let tracks = scene_tracks(&scene);
        let spec = ModelSpec::parse("cv", &scene.time_base).unwrap();
        let lanes = LaneInput::new(&scene);
        let pred = spec.predictor().unwrap().predict(&ModelInput::new(&scene.agents, &lanes, &scene.time_base)).unwrap();
        let h = scene.time_base.history_steps;
        // Every track to predict.
        let targets: Vec<usize> =
            (0..scene.agents.len()).filter(|&i| scene.agents[i].role.is_some_and(|r| r.to_predict.is_some())).collect();
        assert!(!targets.is_empty(), "{id}");
        for &i in &targets {
            let out = dir.join(format!("{}-a{i}.svg", read.sequence.id));
            let o = run_htkit(&[
                "show",
                "--scenes",
                path_str(scenes),
                "--scene",
                &id,
                "--agent",
                &i.to_string(),
                "--model",
                "cv",
                "--out",
                path_str(&out),
            ]);
            assert_success(&o);
            let svg = std::fs::read_to_string(&out).unwrap();
            let agent = &scene.agents[i];
            // The measured horizons: those with a true state.
            let measured: Vec<_> =
                config.step_configurations.iter().filter(|s| agent.future_valid[(s.measurement_step + 1) * config.ratio() - 1]).collect();
            let boxes = elements(&svg, "miss-box");
            assert_eq!(boxes.len(), measured.len(), "{id} #{i}");
            let labels: Vec<&str> = elements(&svg, "miss-box-label").iter().map(|e| text_of(e)).collect();
            let want: Vec<String> = measured.iter().map(|s| format!("{} s", config.seconds(s.measurement_step))).collect();
            assert_eq!(labels, want, "{id} #{i}");
            // The scale of the map: pixels per metre, from the scale bar.
            let bar = elements(&svg, "scale-bar")[0];
            let px_per_m = (num(bar, "x2") - num(bar, "x1")) / num(bar, "data-metres");
            let truths = elements(&svg, "miss-truth");
            let group = agent_group(&config, &scene, &pred, i);
            let modes = ranked_modes(&config, &pred, i);
            let by_id = BTreeMap::from([(i as i64, &tracks[i])]);
            for ((b, step), truth) in boxes.iter().zip(&measured).zip(&truths) {
                let s = step.measurement_step;
                assert_eq!(attr(b, "data-t"), Some(format!("{} s", config.seconds(s)).as_str()));
                // Centred on the true position at the step (future step 29, 49, 79), along the
                // true heading there.
                let f = (s + 1) * config.ratio() - 1;
                let p = agent.future[f];
                assert!((num(b, "data-cx") - p[0] as f64).abs() < 1e-3 && (num(b, "data-cy") - p[1] as f64).abs() < 1e-3, "{id} #{i} {b}");
                let heading = agent.heading.as_ref().unwrap()[h + f] as f64;
                let dh = num(b, "data-heading") - heading;
                assert!(dh.sin().abs() < 1e-4 && dh.cos() > 0.0, "{id} #{i} {b}");
                // Half-sizes: the port's thresholds at the agent's speed.
                let (lat, lon) = scaled_thresholds(&config, &tracks[i], step);
                assert!((num(b, "data-half-lon") - lon).abs() < 1e-4 && (num(b, "data-half-lat") - lat).abs() < 1e-4, "{id} #{i} {b}");
                // The drawn rectangle: centred on the drawn truth, its sides 2 × the thresholds.
                let c = path_points(attr(b, "d").unwrap());
                assert_eq!(c.len(), 4);
                let centre = [(c[0][0] + c[2][0]) / 2.0, (c[0][1] + c[2][1]) / 2.0];
                assert!((centre[0] - num(truth, "cx")).abs() < 0.02 && (centre[1] - num(truth, "cy")).abs() < 0.02, "{b}");
                let side = |a: [f64; 2], b: [f64; 2]| (a[0] - b[0]).hypot(a[1] - b[1]) / px_per_m;
                assert!((side(c[0], c[1]) - 2.0 * lon).abs() < 0.02 && (side(c[1], c[2]) - 2.0 * lat).abs() < 0.02, "{b}");
                // Hit or miss as the port's miss test finds it, in its colour; the hits are the
                // modes the port matches.
                let miss = is_miss(&config, &group, &by_id, step).unwrap();
                assert_eq!(attr(b, "data-hit"), Some(if miss { "false" } else { "true" }), "{id} #{i} {b}");
                assert_eq!(attr(b, "stroke"), Some(if miss { MISS_MISS } else { MISS_HIT }));
                let matched: Vec<String> = group
                    .alternatives
                    .iter()
                    .zip(&modes)
                    .filter(|(alt, _)| is_match(&config, alt, &by_id, step) == Some(true))
                    .map(|(_, k)| k.to_string())
                    .collect();
                assert_eq!(attr(b, "data-hits"), Some(matched.join(" ").as_str()));
                let verdict =
                    elements(&svg, "miss-verdict").into_iter().find(|e| text_of(e).starts_with(attr(b, "data-t").unwrap())).unwrap();
                assert_eq!(text_of(verdict).contains(": miss"), miss, "{verdict}");
                if miss {
                    misses += 1
                } else {
                    hits += 1
                }
                // Each mode's point at the step.
                let points =
                    elements(&svg, "miss-point").into_iter().filter(|e| attr(e, "data-step") == Some(s.to_string().as_str())).count();
                assert_eq!(points, modes.len());
            }
            // The trajectory type, as the challenge classifies the agent's ground truth.
            let kind = trajectory_type(&scene, i).map_or("n/a".to_string(), |t| t.to_string());
            let t = elements(&svg, "trajectory-type");
            assert_eq!(t.len(), 1);
            assert!(text_of(t[0]).starts_with(&format!("trajectory type: {kind}")), "{id} #{i}: {} vs {kind}", t[0]);
            drawn += 1;
        }
    }
    assert!(drawn >= 2 && hits > 0 && misses > 0, "cv both hits and misses on the tracks to predict: {drawn} {hits} {misses}");
}

#[test]
fn an_argoverse_model_picture_has_no_miss_boxes() {
    let av2 = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
    if !av2.is_dir() {
        println!("skipped: no shared Argoverse 2 data");
        return;
    }
    let dir = temp_dir("womd-show-av2");
    let scenes = dir.join("scenes");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&av2), "--out", path_str(&scenes), "--quiet"]));
    let out = dir.join("model.svg");
    let id = "0a0ef009-9d44-4399-99e6-50004d345f34";
    let scene: Scene = htkit::shard::scenes::find_scene(&scenes, id).unwrap();
    assert!(config_for(&scene.time_base).is_none());
    assert_success(&run_htkit(&["show", "--scenes", path_str(&scenes), "--scene", id, "--model", "cv", "--out", path_str(&out)]));
    let svg = std::fs::read_to_string(&out).unwrap();
    assert!(!elements(&svg, "mode").is_empty());
    for class in ["miss-box", "miss-box-label", "miss-point", "miss-truth", "trajectory-type", "miss-verdict"] {
        assert!(elements(&svg, class).is_empty(), "{class}");
    }
}
