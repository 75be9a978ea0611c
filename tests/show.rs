//! `htkit show`: pictures checked for what they hold, on a toy road whose every vector and
//! relation is known, and end to end on the shared scenes (scene, relations, labels, model,
//! gallery; a bad scene id); Argoverse 2 scenes with their lane types, object types and map
//! areas, and with their input directory gone.
//!
//! The toy road (city frame = scene frame, the AGENT at (0, 0) heading +x at t = 0): lane 1
//! (y = 0) and lane 2 (y = 3.5, its left neighbour, an intersection lane with traffic control)
//! run from x = -40 to 40 in 10 m segments; lane 3 continues lane 1 to x = 120.

mod common;

use common::{
    FRAMES, assert_success, attr, build_toy_scene, elements, lane, parse_toy_map, path_str, run_htkit, run_preprocess, stderr_text,
};
use htkit::config::Config;
use htkit::label::label_scene;
use htkit::map::{
    EdgeKind, LaneSignal, LaneType, LineColor, LinePattern, LineStyle, MapDrawables, RoadClass, RoadEdge, RoadLine, SignalLight,
    SignalState,
};
use htkit::render::map::{BIKE_LANE, BUS_LANE, CROSSING_FILL, Shape};
use htkit::render::markings;
use htkit::render::{png, views};
use htkit::scene::{RELATION_NAMES, Scene};
use htkit::sequence::{ObjectClass, ObjectType, Track};
use resvg::tiny_skia::Pixmap;
use std::collections::{BTreeMap, BTreeSet};
use std::path::PathBuf;
use std::process::Output;
use std::sync::OnceLock;

fn toy_scene(repeats: &[usize]) -> Scene {
    let straight = |id: i64, x0: f64, x1: f64, y: f64| {
        lane(id, &(0..=((x1 - x0) / 10.0) as usize).map(|i| [x0 + 10.0 * i as f64, y]).collect::<Vec<_>>())
    };
    let mut l1 = straight(1, -40.0, 40.0, 0.0);
    l1.successors = vec![3];
    l1.left = Some(2);
    let mut l2 = straight(2, -40.0, 40.0, 3.5);
    l2.right = Some(1);
    l2.intersection = true;
    let mut l3 = straight(3, 40.0, 120.0, 0.0);
    l3.predecessors = vec![1];
    let map = parse_toy_map("toy.xml", &[l1, l2, l3]);
    let times: Vec<f64> = (0..FRAMES).map(|f| 0.1 * f as f64).collect();
    // The AGENT at 10 m/s along lane 1 (positions repeated at the given frames); a car
    // following 15 m behind; a parked car beside the road.
    let repeats = repeats.to_vec();
    let agent = Track::from_fn("agent", ObjectClass::Agent, FRAMES, move |f| {
        let g = if repeats.contains(&f) { f - 1 } else { f };
        Some([(g as f64 - 19.0), 0.0])
    });
    let follower = Track::from_fn("follower", ObjectClass::Others, FRAMES, |f| Some([(f as f64 - 19.0) - 15.0, 0.0]));
    let parked = Track::from_fn("parked", ObjectClass::Others, FRAMES, |_| Some([5.0, 8.0]));
    build_toy_scene(&map, vec![agent, follower, parked], times)
}

#[test]
fn a_scene_has_one_lane_path_per_vector_and_one_marker_per_agent() {
    let scene = toy_scene(&[]);
    let svg = views::scene_picture(&scene, None, None);
    let lanes = elements(&svg, "lane-vector");
    assert_eq!(lanes.len(), scene.vectors.len());
    assert_eq!(scene.vectors.len(), 8 + 8 + 8);
    let indices: BTreeSet<usize> = lanes.iter().map(|l| attr(l, "data-v").unwrap().parse().unwrap()).collect();
    assert_eq!(indices, (0..scene.vectors.len()).collect());
    // Lane 2's 8 vectors are the intersection ones, drawn orange over a red traffic-control edge.
    let orange: Vec<&&str> = lanes.iter().filter(|l| attr(l, "stroke") == Some(htkit::render::map::LANE_INTERSECTION)).collect();
    assert_eq!(orange.len(), 8);
    assert!(orange.iter().all(|l| attr(l, "data-lane") == Some("2")));
    assert_eq!(elements(&svg, "traffic-control").len(), 8);
    let agents = elements(&svg, "agent");
    assert_eq!(agents.len(), 3);
    assert_eq!(elements(&svg, "highlight").len(), 1, "the AGENT is ringed");
    assert!(svg.contains(">toy/toy · scene<"), "the scene id is in the title");
    assert_eq!(elements(&svg, "scale-bar").len(), 1);
}

#[test]
fn relation_colours_and_legend_match_the_relation_lists() {
    let scene = toy_scene(&[]);
    // Vector 3 of lane 1 (x from -10 to 0): pre_1 is vector 2, suc_1 vector 4, its left the
    // vector of lane 2 beside it.
    let j = scene.vectors.iter().position(|v| v.lane_id == 1 && v.index_in_lane == 3).unwrap();
    let svg = views::relations_picture(&scene, j, None);
    let mut drawn: BTreeMap<&str, BTreeSet<u32>> = BTreeMap::new();
    let mut colour: BTreeMap<&str, &str> = BTreeMap::new();
    for l in svg.lines() {
        if let Some(c) = attr(l, "class").and_then(|c| c.strip_prefix("rel rel-")) {
            drawn.entry(c).or_default().insert(attr(l, "data-v").unwrap().parse().unwrap());
            assert_eq!(*colour.entry(c).or_insert(attr(l, "stroke").unwrap()), attr(l, "stroke").unwrap());
        }
    }
    for (r, name) in RELATION_NAMES.iter().enumerate() {
        let expected: BTreeSet<u32> = scene.relations.edges[r].iter().filter(|e| e[0] as usize == j).map(|e| e[1]).collect();
        assert_eq!(drawn.get(name).cloned().unwrap_or_default(), expected, "{name}");
        let legend = elements(&svg, &format!("legend legend-{name}"));
        assert_eq!(legend.len(), 1, "{name} has one legend swatch");
        assert_eq!(attr(legend[0], "data-legend"), Some(format!("{name} ({})", expected.len()).as_str()));
        if let Some(c) = colour.get(name) {
            assert_eq!(attr(legend[0], "stroke"), Some(*c), "{name}: legend colour = line colour");
        }
    }
    let v = |lane: i64, k: u32| scene.vectors.iter().position(|x| x.lane_id == lane && x.index_in_lane == k).unwrap() as u32;
    assert_eq!(drawn["pre_1"], BTreeSet::from([v(1, 2)]));
    assert_eq!(drawn["suc_1"], BTreeSet::from([v(1, 4)]));
    assert_eq!(drawn["suc_5"], BTreeSet::from([v(3, 0)]), "five steps on is lane 3's first vector");
    assert_eq!(drawn["left"], BTreeSet::from([v(2, 3)]));
    assert!(!drawn.contains_key("right"));
}

#[test]
fn the_png_has_the_svg_size_and_a_lane_where_the_svg_draws_it() {
    let scene = toy_scene(&[]);
    let svg = views::relations_picture(&scene, 0, None);
    let bytes = png::svg_to_png(&svg).unwrap();
    let pix = Pixmap::decode_png(&bytes).unwrap();
    let size = |k: &str| attr(svg.lines().next().unwrap(), k).unwrap().parse::<u32>().unwrap();
    assert_eq!((pix.width(), pix.height()), (size("width"), size("height")));
    // The midpoint of the focus vector (drawn black, 5 px wide) is black in the PNG.
    let focus = elements(&svg, "focus")[0];
    let c = |k: &str| attr(focus, k).unwrap().parse::<f64>().unwrap();
    let (x, y) = (((c("x1") + c("x2")) / 2.0) as u32, ((c("y1") + c("y2")) / 2.0) as u32);
    let p = pix.pixel(x, y).unwrap().demultiply();
    assert!(p.red() < 40 && p.green() < 40 && p.blue() < 40, "pixel {x},{y} is {p:?}");
    // A corner of the map far from any lane is white.
    let w = pix.pixel(5, 60).unwrap().demultiply();
    assert_eq!((w.red(), w.green(), w.blue()), (255, 255, 255));
    assert_eq!(bytes, png::svg_to_png(&views::relations_picture(&scene, 0, None)).unwrap(), "same input, same bytes");
}

#[test]
fn the_label_picture_crosses_each_cleaned_frame_and_names_the_rule() {
    let scene = toy_scene(&[25, 30, 35]);
    let cfg = Config::default();
    let labels = label_scene(&scene, &cfg.label);
    assert_eq!(labels[0].measured.cleaned_repeated, 3);
    let why = htkit::label::reasons(&labels[0].measured, &cfg.label, &common::AV1);
    let svg = views::label_picture(&scene, 0, &labels[0], &cfg.label, &why, None, None);
    let crossed: BTreeSet<&str> = elements(&svg, "cleaned").iter().map(|l| attr(l, "data-frame").unwrap()).collect();
    assert_eq!(crossed, BTreeSet::from(["25", "30", "35"]));
    assert!(svg.contains(&format!("by rule `{}`", labels[0].rule.name())));
    // The robust speed is undefined where a frame was cleaned away: three gaps, four runs.
    assert_eq!(elements(&svg, "robust-speed").len(), 4);
    // The parked car's picture says so.
    let parked = views::label_picture(&scene, 2, &labels[2], &cfg.label, &[], None, None);
    assert!(parked.contains(", parked"), "{}", labels[2].rule.name());
}

/// Scene and label shards of the 194 sequences, made once.
fn scenes() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = common::temp_dir("show_data").join("scenes");
        assert_success(&run_preprocess(&common::csv_dir("numbered_1_to_200"), &common::map_dir(), &out, &["--label"]));
        out
    })
}

/// Runs `htkit show --scenes <the shards of scenes()>`, then `args`.
fn run_show(args: &[&str]) -> Output {
    let mut all = vec!["show", "--scenes", path_str(scenes())];
    all.extend_from_slice(args);
    run_htkit(&all)
}

#[test]
fn cli_draws_the_real_scene_its_relations_labels_and_a_model() {
    let dir = common::temp_dir("show_cli");
    let svg_path = dir.join("scene.svg");
    assert_success(&run_show(&["--scene", "numbered_1_to_200/1", "--out", path_str(&svg_path)]));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    // Scene 1 as the labeller and the gold set know it: 6 agents, 1260 lane vectors.
    assert_eq!(elements(&svg, "lane-vector").len(), 1260);
    assert_eq!(elements(&svg, "agent").len(), 6);
    let png_path = dir.join("relations.png");
    assert_success(&run_show(&["--scene", "1", "--relations", "--out", path_str(&png_path)]));
    assert!(Pixmap::decode_png(&std::fs::read(&png_path).unwrap()).is_ok());
    let labels = dir.join("labels.svg");
    let labels_dir = scenes().join("labels");
    assert_success(&run_show(&[
        "--scene",
        "numbered_1_to_200/8",
        "--agent",
        "4",
        "--labels",
        path_str(&labels_dir),
        "--out",
        path_str(&labels),
    ]));
    let l = std::fs::read_to_string(&labels).unwrap();
    assert!(l.contains("(parked), the same") || l.contains("parked"), "scene 8 agent 4 stands still for 5 s");
    assert!(l.contains("the same"), "the stored label equals the recomputed one");
    let model = dir.join("model.svg");
    assert_success(&run_show(&["--scene", "numbered_1_to_200/1", "--model", "cv", "--out", path_str(&model)]));
    let m = std::fs::read_to_string(&model).unwrap();
    assert_eq!(elements(&m, "mode").len(), 6, "K = 6 modes");
    assert_eq!(elements(&m, "maneuver-bar").len(), 6);
    assert_eq!(elements(&m, "label").len(), 1, "the label's class is framed");
    assert!(m.contains("minADE"));
}

#[test]
fn cli_refuses_unknown_scenes_agents_and_formats_clearly() {
    let o = run_show(&["--scene", "numbered_1_to_200/1x"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr_text(&o);
    assert!(e.contains("scene `numbered_1_to_200/1x` is not in") && e.contains("nearest ids: numbered_1_to_200/1,"), "{e}");
    let o = run_show(&["--scene", "numbered_1_to_200/1", "--agent", "6"]);
    assert!(stderr_text(&o).contains("--agent 6: scene numbered_1_to_200/1 has 6 agents (0..=5)"));
    let o = run_show(&["--scene", "numbered_1_to_200/1", "--out", "x.jpg"]);
    assert!(stderr_text(&o).contains("--out x.jpg: the picture's format follows the file name, .svg or .png"));
}

#[test]
fn cli_gallery_of_the_worst_cases_of_an_eval_report() {
    let dir = common::temp_dir("show_gallery");
    let report = dir.join("report");
    assert_success(&run_htkit(&[
        "eval",
        "--scenes",
        path_str(scenes()),
        "--labels",
        path_str(&scenes().join("labels")),
        "--model",
        "cv",
        "--out",
        path_str(&report),
        "--quiet",
    ]));
    for f in ["confusion-cv.png", "confusion-cv.svg"] {
        assert!(report.join(f).is_file(), "{f}");
    }
    let gallery = dir.join("gallery");
    assert_success(&run_show(&["--report", path_str(&report), "--worst", "3", "--out", path_str(&gallery)]));
    let html = std::fs::read_to_string(gallery.join("index.html")).unwrap();
    assert_eq!(html.matches("<figure").count(), 3);
    let mut fdes = Vec::new();
    for cap in html.split("minFDE ").skip(1) {
        fdes.push(cap.split(' ').next().unwrap().parse::<f64>().unwrap());
    }
    assert!(fdes.windows(2).all(|w| w[0] >= w[1]), "largest minFDE first: {fdes:?}");
    // Each class spelled out: "label I (ignore): predicted correctly", never a bare letter
    // that reads as a word ("label I predicted right").
    assert!(!html.contains("predicted right"), "{html}");
    for cap in html.split(" · label ").skip(1) {
        assert!(cap.chars().nth(1) == Some(' ') && cap[2..].starts_with('('), "{cap}");
    }
    let pictures = common::files_with_extension(&gallery, "png");
    assert_eq!(pictures.len(), 3);
}

/// `show` checks only the shards it reads: a scene in an intact shard is drawn when another
/// shard of the output fails its checksum; a scene in the broken one names the failure.
#[test]
fn show_of_an_intact_scene_ignores_a_broken_shard_elsewhere() {
    let dir = common::temp_dir("show_broken_shard");
    let cfg = common::write_shard_size_config(&dir, 100, 50);
    let out = dir.join("scenes");
    let csv = common::csv_dir("numbered_1_to_200");
    assert_success(&run_preprocess(&csv, &common::map_dir(), &out, &["--config", path_str(&cfg)]));
    let first = out.join("scenes-00000.parquet");
    let mut bytes = std::fs::read(&first).unwrap();
    let mid = bytes.len() / 2;
    bytes[mid] ^= 0xff;
    std::fs::write(&first, bytes).unwrap();
    // The inputs are in numeric order: scenes 1.. are in shard 0, the last ones in shard 1.
    let files = htkit::util::fs::list_file_names(&csv, ".csv").unwrap();
    let (in_first, in_second) = (files[0].trim_end_matches(".csv"), files[files.len() - 1].trim_end_matches(".csv"));
    let o = run_htkit(&[
        "show",
        "--scenes",
        path_str(&out),
        "--scene",
        &format!("numbered_1_to_200/{in_second}"),
        "--out",
        path_str(&dir.join("ok.svg")),
    ]);
    assert_success(&o);
    let o = run_htkit(&[
        "show",
        "--scenes",
        path_str(&out),
        "--scene",
        &format!("numbered_1_to_200/{in_first}"),
        "--out",
        path_str(&dir.join("no.svg")),
    ]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr_text(&o);
    assert!(err.contains("could not be") && err.contains("scenes-00000.parquet"), "{err}");
}

/// The toy scene with lane 3 a bike lane and lane 2 a bus lane, the follower a cyclist and the
/// parked car a construction object (as an Argoverse 2 scene would have them).
fn typed_toy_scene() -> Scene {
    let mut scene = toy_scene(&[]);
    for v in &mut scene.vectors {
        v.lane_type = match v.lane_id {
            3 => LaneType::Bike,
            2 => LaneType::Bus,
            _ => LaneType::Vehicle,
        };
    }
    scene.agents[1].object_type = ObjectType::Cyclist;
    scene.agents[2].object_type = ObjectType::Construction;
    scene
}

#[test]
fn bike_and_bus_lanes_and_object_types_are_drawn_apart_and_in_the_legend() {
    let scene = typed_toy_scene();
    let svg = views::scene_picture(&scene, None, None);
    let lanes = elements(&svg, "lane-vector");
    assert_eq!(lanes.len(), scene.vectors.len());
    let of_type = |t: Option<&str>| lanes.iter().filter(|l| attr(l, "data-lane-type") == t).copied().collect::<Vec<&str>>();
    let (bike, bus, vehicle) = (of_type(Some("BIKE")), of_type(Some("BUS")), of_type(None));
    assert_eq!((bike.len(), bus.len(), vehicle.len()), (8, 8, 8));
    assert!(bike.iter().all(|l| attr(l, "stroke") == Some(BIKE_LANE) && attr(l, "stroke-dasharray").is_some()), "bike lanes: dotted");
    assert!(bus.iter().all(|l| attr(l, "stroke") == Some(BUS_LANE) && attr(l, "stroke-dasharray").is_none()));
    assert!(vehicle.iter().all(|l| attr(l, "stroke-dasharray").is_none()));
    let width = |l: &str| attr(l, "stroke-width").unwrap().parse::<f64>().unwrap();
    assert!(width(bike[0]) < width(vehicle[0]) && width(vehicle[0]) < width(bus[0]), "bike thinner, bus wider");
    assert_eq!(elements(&svg, "legend legend-bike-lane").len(), 1);
    assert_eq!(elements(&svg, "legend legend-bus-lane").len(), 1);
    // One marker per agent, shaped by its type: a dot, a diamond (path), a square (rect).
    let markers: Vec<(&str, &str, &str)> = elements(&svg, "agent")
        .iter()
        .map(|e| (attr(e, "data-agent").unwrap(), attr(e, "data-type").unwrap(), e.trim_start().split(' ').next().unwrap()))
        .collect();
    assert_eq!(markers, vec![("0", "vehicle", "<circle"), ("1", "cyclist", "<path"), ("2", "construction", "<rect")]);
    let legend: Vec<&str> = elements(&svg, "legend legend-type").iter().map(|e| attr(e, "data-legend").unwrap()).collect();
    assert_eq!(legend, vec!["vehicle (1)", "cyclist (1)", "static / background / construction (1)"]);
    assert_eq!(Shape::of(ObjectType::Background), Shape::of(ObjectType::Static));
    // An all-vehicle scene on vehicle lanes (Argoverse 1) has none of these keys.
    let plain = views::scene_picture(&toy_scene(&[]), None, None);
    for class in ["legend legend-type", "legend legend-bike-lane", "legend legend-bus-lane"] {
        assert!(elements(&plain, class).is_empty(), "{class}");
    }
    assert!(!plain.contains("data-lane-type"));
}

#[test]
fn map_areas_are_drawn_faint_under_the_lanes_and_in_the_png() {
    let scene = toy_scene(&[]);
    // The toy's city frame is its scene frame: a crossing below lane 1, inside the road.
    let crossing = vec![[10.0, -9.0], [14.0, -9.0], [14.0, -4.0], [10.0, -4.0]];
    let road = vec![[-40.0, -10.0], [120.0, -10.0], [120.0, 10.0], [-40.0, 10.0]];
    let lot = vec![[0.0, 12.0], [10.0, 12.0], [10.0, 20.0]];
    let areas = MapDrawables { crossings: vec![crossing], drivable_areas: vec![road, lot], ..MapDrawables::default() };
    let svg = views::scene_picture(&scene, None, Some(&areas));
    assert_eq!(elements(&svg, "drivable-area").len(), 2);
    assert_eq!(elements(&svg, "crossing").len(), 1);
    assert_eq!(elements(&svg, "legend legend-drivable-area").len(), 1);
    assert_eq!(elements(&svg, "legend legend-crossing").len(), 1);
    let line_of = |class: &str| svg.lines().position(|l| attr(l, "class") == Some(class)).unwrap();
    assert!(line_of("drivable-area") < line_of("crossing") && line_of("crossing") < line_of("lane-vector"), "areas underneath");
    // The crossing's centre is its fill colour in the PNG.
    let d = attr(elements(&svg, "crossing")[0], "d").unwrap();
    let pts: Vec<f64> = d.split(['M', 'L', 'Z', ' ']).filter(|t| !t.is_empty()).map(|t| t.parse().unwrap()).collect();
    let (cx, cy) = (pts.iter().step_by(2).sum::<f64>() / 4.0, pts.iter().skip(1).step_by(2).sum::<f64>() / 4.0);
    let pix = Pixmap::decode_png(&png::svg_to_png(&svg).unwrap()).unwrap();
    let p = pix.pixel(cx as u32, cy as u32).unwrap().demultiply();
    assert_eq!(format!("#{:02x}{:02x}{:02x}", p.red(), p.green(), p.blue()), CROSSING_FILL);
    // Without areas (Argoverse 1, or the map is gone) none are drawn.
    let without = views::scene_picture(&scene, None, None);
    assert!(elements(&without, "crossing").is_empty() && elements(&without, "legend legend-crossing").is_empty());
}

/// The toy road with every drawable a WOMD map gives: lane 1 on a freeway, lane 2 a surface
/// street (lane 3 of no class), a double yellow line between lanes 1 and 2 and a broken white
/// one beside lane 1, a road edge, a driveway, a speed bump, a stop sign, a signal on each
/// lane in another state and light, and the AGENT and the follower to predict.
fn womd_like_drawables() -> MapDrawables {
    let style = |color, pattern| LineStyle { color, pattern };
    let signal = |lane_id, state, light, at| LaneSignal { lane_id, state, light, at, heading: 0.0 };
    MapDrawables {
        road_lines: vec![
            RoadLine { style: style(LineColor::Yellow, LinePattern::DoubleSolid), points: vec![[-40.0, 1.75], [40.0, 1.75]] },
            RoadLine { style: style(LineColor::White, LinePattern::Broken), points: vec![[-40.0, -1.75], [120.0, -1.75]] },
            // Far beyond the picture: not drawn, not in the legend.
            RoadLine { style: style(LineColor::White, LinePattern::Solid), points: vec![[900.0, 900.0], [950.0, 900.0]] },
        ],
        road_edges: vec![RoadEdge { kind: EdgeKind::Boundary, points: vec![[-40.0, -3.5], [120.0, -3.5]] }],
        stop_signs: vec![[42.0, -5.0]],
        driveways: vec![vec![[0.0, -3.5], [6.0, -3.5], [6.0, -12.0], [0.0, -12.0]]],
        speed_bumps: vec![vec![[-20.0, -1.5], [-19.0, -1.5], [-19.0, 1.5], [-20.0, 1.5]]],
        lane_roads: [(1, RoadClass::Freeway), (2, RoadClass::SurfaceStreet)].into_iter().collect(),
        signals: vec![
            signal(1, SignalState::Stop, SignalLight::Round, [-10.0, 0.0]),
            signal(2, SignalState::Go, SignalLight::Arrow, [40.0, 3.5]),
            signal(3, SignalState::Caution, SignalLight::Flashing, [40.0, 0.0]),
            // Beyond the picture: drawn (clipped), not counted in the legend.
            signal(4, SignalState::Unknown, SignalLight::Round, [400.0, 0.0]),
        ],
        marked_tracks: vec!["agent".into(), "follower".into(), "not-in-the-scene".into()],
        ..MapDrawables::default()
    }
}

#[test]
fn painted_lines_controls_freeways_and_tracks_to_predict_are_drawn_and_in_the_legend() {
    let scene = toy_scene(&[]);
    let d = womd_like_drawables();
    let svg = views::scene_picture(&scene, None, Some(&d));
    std::fs::write(common::temp_dir("show_womd_like").join("scene.svg"), &svg).unwrap();
    let lines = elements(&svg, "road-line");
    assert_eq!(lines.iter().map(|e| attr(e, "data-style").unwrap()).collect::<Vec<_>>(), ["solid double yellow", "broken white"]);
    assert_eq!(attr(lines[0], "stroke"), Some(markings::YELLOW_LINE));
    assert!(attr(lines[1], "stroke-dasharray").is_some());
    assert_eq!(elements(&svg, "road-line-inner").len(), 1, "the double line: a white line inside");
    assert_eq!((elements(&svg, "road-edge").len(), elements(&svg, "driveway").len(), elements(&svg, "speed-bump").len()), (1, 1, 1));
    assert_eq!(elements(&svg, "stop-sign").len(), 1);
    let signals: Vec<(&str, &str, &str)> = elements(&svg, "signal")
        .iter()
        .map(|e| (attr(e, "data-lane").unwrap(), attr(e, "data-state").unwrap(), attr(e, "data-light").unwrap()))
        .collect();
    assert_eq!(signals, [("1", "stop", "round"), ("2", "go", "arrow"), ("3", "caution", "flashing"), ("4", "unknown", "round")]);
    let lights: Vec<&str> =
        elements(&svg, "signal-light").iter().map(|e| attr(e, "fill").filter(|f| *f != "none").or(attr(e, "stroke")).unwrap()).collect();
    assert_eq!(lights, [markings::SIGNAL_STOP, markings::SIGNAL_GO, markings::SIGNAL_CAUTION, markings::SIGNAL_UNKNOWN]);
    // Under the lanes: areas and lines; over them and the tracks, under the agents' markers:
    // the controls; over the agents: the rings.
    let line_of = |class: &str| svg.lines().position(|l| attr(l, "class") == Some(class)).unwrap();
    assert!(line_of("driveway") < line_of("road-line") && line_of("road-line") < line_of("lane-vector"));
    assert!(line_of("lane-vector") < line_of("agents") && line_of("agents") < line_of("signal"));
    assert!(line_of("signal") < line_of("agent") && line_of("agent") < line_of("marked"));
    // The freeway lane darker and wider; the surface street and the lane of no class as before.
    let lanes = elements(&svg, "lane-vector");
    let freeway: Vec<&&str> = lanes.iter().filter(|l| attr(l, "data-road") == Some("freeway")).collect();
    assert_eq!(freeway.len(), 8);
    assert!(freeway.iter().all(|l| attr(l, "data-lane") == Some("1") && attr(l, "stroke") == Some(markings::FREEWAY_LANE)));
    let width = |l: &str| attr(l, "stroke-width").unwrap().parse::<f64>().unwrap();
    let plain = lanes.iter().find(|l| attr(l, "data-lane") == Some("3")).unwrap();
    assert!(width(freeway[0]) > width(plain) && attr(plain, "stroke") == Some(htkit::render::map::LANE));
    // Rings around the tracks to predict that are in the scene.
    let rings: Vec<&str> = elements(&svg, "marked").iter().map(|e| attr(e, "data-agent").unwrap()).collect();
    assert_eq!(rings, ["0", "1"]);
    // A legend entry for each.
    let legend =
        |class: &str| elements(&svg, &format!("legend legend-{class}")).iter().map(|e| attr(e, "data-legend").unwrap()).collect::<Vec<_>>();
    assert_eq!(legend("road-line"), ["broken white", "solid double yellow"]);
    assert_eq!(legend("road-edge"), ["road edge"]);
    assert_eq!((legend("driveway"), legend("speed-bump")), (vec!["driveway"], vec!["speed bump"]));
    assert_eq!(legend("stop-sign"), ["stop sign (1)"]);
    assert_eq!(legend("signal"), ["red, stop (1)", "flashing yellow, caution (1)", "green arrow, go (1)"]);
    assert_eq!(legend("freeway-lane"), ["freeway lane"]);
    assert_eq!(legend("marked"), ["track to predict (2)"]);
    assert!(svg.contains(">surface street lane (→ direction)</text>"));
    // The legend stays under the map: the picture grew by its rows.
    let plain_svg = views::scene_picture(&scene, None, None);
    let height = |svg: &str| attr(svg.lines().next().unwrap(), "height").unwrap().parse::<f64>().unwrap();
    assert!(height(&svg) > height(&plain_svg));
    // Drawables with areas only (Argoverse 2) add none of these.
    let areas_only = MapDrawables { crossings: vec![vec![[10.0, -9.0], [14.0, -9.0], [14.0, -4.0]]], ..MapDrawables::default() };
    let av2_like = views::scene_picture(&scene, None, Some(&areas_only));
    for class in ["road-line", "road-edge", "stop-sign", "signal", "marked", "driveway", "speed-bump", "map-controls", "marked-tracks"] {
        assert!(!av2_like.contains(&format!("class=\"{class}\"")), "{class}");
    }
    assert!(!av2_like.contains("data-road") && av2_like.contains(">lane vector (→ direction)</text>"));
    assert!(png::svg_to_png(&svg).is_ok());
}

fn av2_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

/// A shared scenario with bike lanes, pedestrians, cyclists and riderless bicycles.
const AV2_BIKES: &str = "0a0a2bb7-c4f4-44cd-958a-9ee15cb34aca";

/// Scene shards of the shared Argoverse 2 scenarios, made once.
fn av2_scenes() -> &'static PathBuf {
    static DIR: OnceLock<PathBuf> = OnceLock::new();
    DIR.get_or_init(|| {
        let out = common::temp_dir("show_av2").join("scenes");
        assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&av2_dir()), "--out", path_str(&out), "--quiet"]));
        out
    })
}

#[test]
fn cli_draws_an_av2_scene_with_its_lane_types_object_types_and_map_areas() {
    let dir = common::temp_dir("show_av2_cli");
    let scene = htkit::shard::scenes::find_scene(av2_scenes(), AV2_BIKES).unwrap();
    let map = htkit::dataset::av2::ScenarioFolder::new(&av2_dir(), AV2_BIKES).read_map(1.0, 30.0).unwrap();
    let svg_path = dir.join("scene.svg");
    let o = run_htkit(&["show", "--scenes", path_str(av2_scenes()), "--scene", AV2_BIKES, "--out", path_str(&svg_path)]);
    assert_success(&o);
    assert!(!stderr_text(&o).contains("drawing without"), "{}", stderr_text(&o));
    let svg = std::fs::read_to_string(&svg_path).unwrap();
    // Every map area, lane vector (bike lanes apart) and agent (by type) of the scene.
    assert_eq!(elements(&svg, "crossing").len(), map.drawables.crossings.len());
    assert_eq!(elements(&svg, "drivable-area").len(), map.drawables.drivable_areas.len());
    assert!(!map.drawables.crossings.is_empty() && !map.drawables.drivable_areas.is_empty());
    let lanes = elements(&svg, "lane-vector");
    assert_eq!(lanes.len(), scene.vectors.len());
    let bikes = scene.vectors.iter().filter(|v| v.lane_type == LaneType::Bike).count();
    assert!(bikes > 0);
    assert_eq!(lanes.iter().filter(|l| attr(l, "data-lane-type") == Some("BIKE")).count(), bikes);
    assert_eq!(elements(&svg, "legend legend-bike-lane").len(), 1);
    let mut drawn: BTreeMap<&str, usize> = BTreeMap::new();
    for e in elements(&svg, "agent") {
        *drawn.entry(attr(e, "data-type").unwrap()).or_default() += 1;
    }
    let mut held: BTreeMap<&str, usize> = BTreeMap::new();
    for a in &scene.agents {
        *held.entry(a.object_type.name()).or_default() += 1;
    }
    assert_eq!(drawn, held);
    assert!(held.len() > 2, "{held:?}");
    let shapes: BTreeSet<Shape> = scene.agents.iter().map(|a| Shape::of(a.object_type)).collect();
    assert_eq!(elements(&svg, "legend legend-type").len(), shapes.len());
    // AV2's time base: 5 s of history, 6 s of future on the time bar.
    assert!(svg.contains(">−4.9 s<") && svg.contains(">+6.0 s<"));
    let png_path = dir.join("scene.png");
    assert_success(&run_htkit(&["show", "--scenes", path_str(av2_scenes()), "--scene", AV2_BIKES, "--out", path_str(&png_path)]));
    let pix = Pixmap::decode_png(&std::fs::read(&png_path).unwrap()).unwrap();
    let size = |k: &str| attr(svg.lines().next().unwrap(), k).unwrap().parse::<u32>().unwrap();
    assert_eq!((pix.width(), pix.height()), (size("width"), size("height")));
}

#[test]
fn cli_draws_an_av2_scene_without_its_map_areas_when_the_inputs_are_gone() {
    let dir = common::temp_dir("show_av2_moved");
    let inputs = dir.join("split");
    let folder = inputs.join(AV2_BIKES);
    std::fs::create_dir_all(&folder).unwrap();
    for e in std::fs::read_dir(av2_dir().join(AV2_BIKES)).unwrap() {
        let p = e.unwrap().path();
        std::fs::copy(&p, folder.join(p.file_name().unwrap())).unwrap();
    }
    let scenes = dir.join("scenes");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&inputs), "--out", path_str(&scenes), "--quiet"]));
    let show = |out: &str| {
        let path = dir.join(out);
        let o = run_htkit(&["show", "--scenes", path_str(&scenes), "--scene", AV2_BIKES, "--out", path_str(&path)]);
        assert_success(&o);
        (stderr_text(&o), std::fs::read_to_string(&path).ok())
    };
    let (err, svg) = show("there.svg");
    assert!(err.is_empty(), "{err}");
    let lanes = elements(svg.as_deref().unwrap(), "lane-vector").len();
    assert!(!elements(svg.as_deref().unwrap(), "crossing").is_empty());
    // The map file gone: drawn without the areas, the file named once.
    let map = htkit::dataset::av2::ScenarioFolder::new(&inputs, AV2_BIKES).map_path();
    std::fs::rename(&map, dir.join("map-away.json")).unwrap();
    let (err, svg) = show("no-map.svg");
    assert_eq!(err.matches("drawing without the map's crossings, areas, road lines and signals").count(), 1, "{err}");
    assert!(err.contains(&map.display().to_string()), "{err}");
    let svg = svg.unwrap();
    assert!(elements(&svg, "crossing").is_empty() && elements(&svg, "drivable-area").is_empty());
    assert_eq!(elements(&svg, "lane-vector").len(), lanes, "the lanes are in the shards");
    // The whole input directory moved away: the same, saying so, in both formats.
    std::fs::rename(&inputs, dir.join("moved")).unwrap();
    let (err, svg) = show("moved.svg");
    assert_eq!(err.matches("drawing without").count(), 1, "{err}");
    assert!(err.contains("is not there any more") && err.contains(path_str(&inputs)), "{err}");
    assert_eq!(elements(&svg.unwrap(), "lane-vector").len(), lanes);
    let (err, _) = show("moved.png");
    assert!(err.contains("is not there any more"), "{err}");
    assert!(Pixmap::decode_png(&std::fs::read(dir.join("moved.png")).unwrap()).is_ok());
}

/// Without --out the picture lands in the working directory: show says so with its full path
/// (issue 34: it wrote there without saying where).
#[test]
fn without_out_the_picture_is_named_with_its_full_path() {
    let cwd = common::temp_dir("show_no_out");
    std::fs::create_dir_all(&cwd).unwrap();
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_htkit"))
        .args(["show", "--scenes", path_str(scenes()), "--scene", "numbered_1_to_200/1"])
        .current_dir(&cwd)
        .output()
        .unwrap();
    assert_success(&o);
    let file = cwd.canonicalize().unwrap().join("numbered_1_to_200_1-scene.png");
    let said = String::from_utf8_lossy(&o.stdout).into_owned();
    assert!(file.is_file(), "{said}");
    assert!(said.starts_with("wrote /") && said.contains("numbered_1_to_200_1-scene.png (no --out given: the current directory"), "{said}");
    assert!(std::path::Path::new(said.trim_start_matches("wrote ").split(' ').next().unwrap()).is_file(), "the path it names: {said}");
}

/// Every text element of `svg` as usvg lays it out in the pictures' bundled font: (text box
/// right edge, bottom edge, the text).
fn text_boxes(svg: &str) -> Vec<(f32, f32, String)> {
    use resvg::usvg;
    let mut db = usvg::fontdb::Database::new();
    db.load_font_data(include_bytes!("../assets/fonts/DejaVuSans.ttf").to_vec());
    db.set_sans_serif_family("DejaVu Sans");
    let opt = usvg::Options { font_family: "DejaVu Sans".into(), fontdb: std::sync::Arc::new(db), ..usvg::Options::default() };
    let tree = usvg::Tree::from_str(svg, &opt).unwrap();
    fn walk(g: &usvg::Group, out: &mut Vec<(f32, f32, String)>) {
        for node in g.children() {
            match node {
                usvg::Node::Group(g) => walk(g, out),
                usvg::Node::Text(t) => {
                    let b = t.abs_bounding_box();
                    let text: String = t.chunks().iter().map(|c| c.text()).collect();
                    out.push((b.right(), b.bottom(), text));
                }
                _ => {}
            }
        }
    }
    let mut out = Vec::new();
    walk(tree.root(), &mut out);
    out
}

/// Every text of a picture lies inside its width and height (as the font lays it out).
fn assert_texts_inside(svg: &str) {
    let size = |k: &str| attr(svg.lines().next().unwrap(), k).unwrap().parse::<f32>().unwrap();
    let (w, h) = (size("width"), size("height"));
    let boxes = text_boxes(svg);
    assert!(boxes.len() > 10);
    for (right, bottom, text) in boxes {
        assert!(right <= w && bottom <= h, "{text:?} ends at x {right}, y {bottom}: outside the {w}×{h} picture");
    }
}

/// A road of twelve 3 m lanes with nine-digit ids, each the successor of the one before, the
/// AGENT driving along it at 10 m/s: a lane list that a picture's width cannot hold on one
/// line.
fn many_lanes_scene() -> Scene {
    let ids: Vec<i64> = (0..12).map(|k| 900_000_001 + k).collect();
    let lanes: Vec<common::ToyLane> = ids
        .iter()
        .enumerate()
        .map(|(k, &id)| {
            let x0 = -6.0 + 3.0 * k as f64;
            let mut l = lane(id, &[[x0, 0.0], [x0 + 3.0, 0.0]]);
            l.successors = ids.get(k + 1).into_iter().copied().collect();
            l.predecessors = if k > 0 { vec![ids[k - 1]] } else { vec![] };
            l
        })
        .collect();
    let map = parse_toy_map("many.xml", &lanes);
    let times: Vec<f64> = (0..FRAMES).map(|f| 0.1 * f as f64).collect();
    let agent = Track::from_fn("agent", ObjectClass::Agent, FRAMES, |f| Some([f as f64 - 19.0, 0.0]));
    build_toy_scene(&map, vec![agent], times)
}

#[test]
fn a_long_lane_list_is_wrapped_inside_the_label_picture_with_the_time_on_each_lane() {
    let scene = many_lanes_scene();
    let cfg = Config::default();
    let labels = label_scene(&scene, &cfg.label);
    assert!(labels[0].measured.lane_sequence.len() >= 9, "{:?}", labels[0].measured.lane_sequence);
    let why = htkit::label::reasons(&labels[0].measured, &cfg.label, &common::AV1);
    let svg = views::label_picture(&scene, 0, &labels[0], &cfg.label, &why, Some(&"stored label: the same ".repeat(8)), None);
    assert_texts_inside(&svg);
    let text: String = elements(&svg, "reason").iter().map(|l| l.split('>').nth(1).unwrap_or("").trim_end_matches("</text")).collect();
    assert!(text.contains("lanes driven: 900000002"), "{text}");
    assert!(text.contains("900000004\u{a0}(0.4–0.7\u{a0}s)"), "each lane with its time span: {text}");
    // The lanes driven are drawn: those under the agent from t = 0 on, not the one behind it.
    let driven: BTreeSet<&str> = elements(&svg, "driven-lane").iter().filter_map(|l| attr(l, "data-lane")).collect();
    assert!(driven.len() == 11 && !driven.contains("900000001"), "{driven:?}");
}

#[test]
fn the_lateral_chart_says_why_it_was_not_measured() {
    let scene = toy_scene(&[]);
    let cfg = Config::default();
    let labels = label_scene(&scene, &cfg.label);
    let parked = views::label_picture(&scene, 2, &labels[2], &cfg.label, &[], None, None);
    let why = elements(&parked, "lateral-unmeasured");
    assert!(!why.is_empty() && why[0].contains("not measured: stopped or parked (S outranks N)"), "{why:?}");
    assert_texts_inside(&parked);
    // The AGENT's shift is measured: no such note.
    let agent = views::label_picture(&scene, 0, &labels[0], &cfg.label, &[], None, None);
    assert!(elements(&agent, "lateral-unmeasured").is_empty());
}

#[test]
fn cli_label_picture_of_a_real_agent_says_its_reason_and_fits() {
    // Gold AV1 92 / 32: its t = 0 frame is cleaned away (a jump); its lanes are those of the next
    // kept frame (labels v4), so its 1.8 m drift is measured and drawn: no "not measured" note,
    // and it is the lane change the gold set says.
    let dir = common::temp_dir("show_reason");
    let path = dir.join("a32.svg");
    assert_success(&run_show(&["--scene", "numbered_1_to_200/92", "--agent", "32", "--labels", "--out", path_str(&path)]));
    let svg = std::fs::read_to_string(&path).unwrap();
    assert!(elements(&svg, "lateral-unmeasured").is_empty(), "{:?}", elements(&svg, "lateral-unmeasured"));
    assert!(svg.contains("by rule `lane_change`"), "the reason names the rule");
    assert!(!svg.contains("U or S, no lane at t = 0, or in a junction"));
    assert_texts_inside(&svg);
}

/// The shared AV2 scenario of a car following the AV through a junction.
const AV2_FOLLOWING: &str = "0a0ef009-9d44-4399-99e6-50004d345f34";

#[test]
fn cli_label_picture_of_a_following_car_draws_only_the_lanes_it_drives() {
    // The focal car (#0) drives east through a junction behind the AV. Its nearest lane
    // flickers for 0.2 s onto 221188054, a lane the lane graph does not pass through from
    // the lane before to the lane after: not drawn as driven, listed apart.
    let dir = common::temp_dir("show_av2_driven");
    let path = dir.join("a0.svg");
    let o = run_htkit(&["show", "--scenes", path_str(av2_scenes()), "--scene", AV2_FOLLOWING, "--labels", "--out", path_str(&path)]);
    assert_success(&o);
    let svg = std::fs::read_to_string(&path).unwrap();
    let driven: BTreeSet<&str> = elements(&svg, "driven-lane").iter().filter_map(|l| attr(l, "data-lane")).collect();
    assert_eq!(driven, BTreeSet::from(["221185941", "221185886", "221187943", "221188376"]));
    let text = elements(&svg, "reason").concat();
    assert!(text.contains("brief nearest-lane flickers, not driven: 221188054"), "{text}");
    assert_texts_inside(&svg);
}

#[test]
fn cli_explain_gives_each_lane_its_time_span_without_flicker() {
    let o = run_htkit(&["label", "--scenes", path_str(av2_scenes()), "--explain", AV2_FOLLOWING]);
    assert_success(&o);
    let out = String::from_utf8_lossy(&o.stdout).to_string();
    let lines: Vec<&str> = out.lines().filter(|l| l.trim_start().starts_with("lanes driven:")).collect();
    assert!(lines.len() > 5, "{out}");
    for l in &lines {
        // "lanes driven: A (0.0–2.7 s) → B (2.7–3.3 s) → ...": lane, span, no run under the
        // 0.5 s hold between two runs of one lane.
        let runs: Vec<(&str, f64)> = l
            .trim_start()
            .trim_start_matches("lanes driven: ")
            .split(" → ")
            .filter(|r| *r != "none matched")
            .map(|r| {
                let (lane, span) = r.split_once(" (").unwrap_or_else(|| panic!("{r:?} has no time span"));
                let span = span.trim_end_matches(" s)");
                let secs = match span.strip_prefix("at ") {
                    Some(_) => 0.0,
                    None => {
                        let (a, b) = span.split_once('–').unwrap();
                        b.parse::<f64>().unwrap() - a.parse::<f64>().unwrap()
                    }
                };
                (lane, secs)
            })
            .collect();
        for w in runs.windows(3) {
            assert!(!(w[0].0 == w[2].0 && w[1].1 < 0.5 - 1e-9), "A → B → A flicker in {l}");
        }
    }
    // #3's nearest lane flips 221187091 → 221186973 → 221187091: one lane, the flip apart.
    let a3 = out.split("\n#3 ").nth(1).unwrap();
    assert!(a3.contains("brief nearest-lane flickers, not driven: 221186973 (0.1–0.4 s)"), "{a3}");
    assert!(!out.contains("   lanes: "), "the raw sequence is not printed as the lanes driven");
}
