//! Shared test helpers: paths to the shared Argoverse data, running the htkit binary and
//! reading what it writes, and toy vector maps and scenes.
// Each test binary compiles this module and uses a different subset of it.
#![allow(dead_code)]

pub mod av2;
pub mod womd;

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

use htkit::config::Config;
use htkit::map::LaneMap;
use htkit::scene::{Scene, build_scene};
use htkit::sequence::{Sequence, Track};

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

/// The shared vector map of `city` ("PIT" or "MIA").
pub fn city_map_file(city: &str) -> PathBuf {
    let id = if city == "PIT" { 10314 } else { 10316 };
    map_dir().join(format!("pruned_argoverse_{city}_{id}_vector_map.xml"))
}

/// One row of a `../shared/data/labels_gold/*.csv` file (the reason, last and quoted, is not
/// kept): scene_id, agent_index (-1 where a set matches by track id), track_id, gold, confidence,
/// parked.
pub struct GoldRow {
    pub scene_id: String,
    pub agent_index: i64,
    pub track_id: String,
    pub class: htkit::maneuver::Maneuver,
    pub confidence: String,
    pub parked: bool,
}

/// The rows of gold file `name` (`gold.csv`, `gold_av2.csv`, …), its header checked.
pub fn read_gold(name: &str) -> Vec<GoldRow> {
    let path = av1().join("../labels_gold").join(name);
    let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    let mut lines = text.lines();
    assert_eq!(
        lines.next().map(|h| h.split(',').take(6).collect::<Vec<_>>().join(",")).as_deref(),
        Some("scene_id,agent_index,track_id,gold,confidence,parked")
    );
    lines
        .map(|l| {
            let f: Vec<&str> = l.splitn(7, ',').collect();
            GoldRow {
                scene_id: f[0].to_string(),
                agent_index: f[1].parse().unwrap(),
                track_id: f[2].to_string(),
                class: htkit::maneuver::Maneuver::from_letter(f[3]).unwrap(),
                confidence: f[4].to_string(),
                parked: f[5] == "yes",
            }
        })
        .collect()
}

/// Runs the htkit binary of this build with `args`.
pub fn run_htkit(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_htkit")).args(args).output().expect("run htkit")
}

/// A path as a command-line argument (the test paths are UTF-8).
pub fn path_str(p: &Path) -> &str {
    p.to_str().unwrap()
}

/// What a run printed on stderr.
pub fn stderr_text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// Asserts that a run exited with status 0, showing what it printed where it did not.
pub fn assert_success(o: &Output) {
    assert_eq!(o.status.code(), Some(0), "stdout {}\nstderr {}", String::from_utf8_lossy(&o.stdout), stderr_text(o));
}

/// Runs `htkit preprocess --csv-dir csv --map-dir maps --out out --quiet`, then `extra`.
pub fn run_preprocess(csv: &Path, maps: &Path, out: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["preprocess", "--csv-dir", path_str(csv), "--map-dir", path_str(maps), "--out", path_str(out), "--quiet"];
    args.extend_from_slice(extra);
    run_htkit(&args)
}

/// Writes `dir/htkit.toml` with the given `[output]` shard and row-group sizes; returns its path.
pub fn write_shard_size_config(dir: &Path, scenes_per_shard: usize, row_group_size: usize) -> PathBuf {
    let p = dir.join("htkit.toml");
    std::fs::write(&p, format!("[output]\nscenes_per_shard = {scenes_per_shard}\nrow_group_size = {row_group_size}\n")).unwrap();
    p
}

/// A JSON file (a summary, manifest or report) as a value.
pub fn read_json(path: &Path) -> serde_json::Value {
    serde_json::from_slice(&std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()))).unwrap()
}

/// The files of `dir` (not below it) whose extension is `ext`, sorted.
pub fn files_with_extension(dir: &Path, ext: &str) -> Vec<PathBuf> {
    let mut v: Vec<PathBuf> =
        std::fs::read_dir(dir).unwrap().map(|e| e.unwrap().path()).filter(|p| p.extension().is_some_and(|e| e == ext)).collect();
    v.sort();
    v
}

/// The scene shards of a preprocess output (its label shards are in `labels/`, below it).
pub fn scene_shard_files(out: &Path) -> Vec<PathBuf> {
    files_with_extension(out, "parquet")
}

/// Every scene of a preprocess output, shard by shard.
pub fn read_output_scenes(out: &Path) -> Vec<Scene> {
    scene_shard_files(out)
        .iter()
        .flat_map(|f| htkit::shard::scenes::read_scenes(out, &f.file_name().unwrap().to_string_lossy(), &AV1).unwrap())
        .collect()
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

/// The toy map of `lanes`, parsed as the PIT map from a file called `file_name`.
pub fn parse_toy_map(file_name: &str, lanes: &[ToyLane]) -> LaneMap {
    htkit::dataset::av1::xml::parse_city_map(toy_map_xml(lanes).as_bytes(), Path::new(file_name), "PIT", 1.0).expect("toy map parses")
}

/// The scene of a toy PIT sequence "toy" on `map`, with the default configuration.
pub fn build_toy_scene(map: &LaneMap, tracks: Vec<Track>, timestamps: Vec<f64>) -> Scene {
    let seq = Sequence { id: "toy".into(), city: "PIT".into(), timestamps, tracks, time_base: AV1, frame_track: None };
    let cfg = Config::default();
    build_scene(&seq, "toy", map, &cfg.scene, &cfg.adjacency, "toy").unwrap()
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

/// The value of attribute `name` in an SVG element's text.
pub fn attr<'a>(element: &'a str, name: &str) -> Option<&'a str> {
    let key = format!(" {name}=\"");
    let start = element.find(&key)? + key.len();
    Some(&element[start..start + element[start..].find('"')?])
}

/// The elements (one per line) whose class attribute is exactly `class`.
pub fn elements<'a>(svg: &'a str, class: &str) -> Vec<&'a str> {
    svg.lines().filter(|l| attr(l, "class") == Some(class)).collect()
}
