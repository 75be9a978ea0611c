//! Argoverse 2 motion forecasting (docs/reference.md §2.4, §6): a split directory holding one
//! folder per scenario, `<id>/scenario_<id>.parquet` ([`scenario`]) and
//! `<id>/log_map_archive_<id>.json` ([`map`]), the scenario's own local map.
//!
//! [`list_inputs`] lists the folders; a [`ScenarioFolder`] reads one into the neutral
//! [`Sequence`] and [`LaneMap`]. Whatever is wrong with one scenario (a file missing, malformed,
//! a map that cannot be used) is a [`Rejection`] for that scenario only.

pub mod map;
pub mod scenario;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use map::{DEFAULT_TURN_THRESHOLD_DEG, midpoint_centerline, parse_map, read_map, turn_from_geometry};
pub use scenario::{parse_scenario, read_scenario};

use super::{Dataset, DatasetKind, Input, Inputs, Reads, one_read};
use crate::error::{Error, Result};
use crate::map::{LaneMap, MapDrawables, MapsIdentity};
use crate::rejection::{RejectKind, Rejection};
use crate::sequence::Sequence;
use crate::timebase::{Tick, TimeBase};

/// A scenario's map must have a lane within this of its focal track at t = 0, m (AV2's local
/// maps cover ~100 m around the ego path; on the 23 shared scenarios the focal is at most
/// a few metres from a lane).
pub const MAX_FOCAL_LANE_DISTANCE_M: f64 = 50.0;

/// The dataset's name in manifests and shard metadata.
pub const NAME: &str = "argoverse2";

/// 50 history steps (timesteps 0..=49, t = 0 at 49) and 60 future steps at a regular 0.1 s
/// tick: timestep k is at k × 0.1 s.
pub const TIME_BASE: TimeBase = TimeBase { history_steps: 50, future_steps: 60, tick: Tick::Regular { seconds: 0.1 } };

/// The scenario folders of a split directory (its subdirectories, not those whose name starts
/// with a dot) in a stable order: by name. A folder is listed whatever it holds, so that
/// reading one that lacks a file gives a rejection naming what is missing; so is a symbolic
/// link that leads nowhere (dangling, or a loop), as Argoverse 1 lists such CSVs, so that the
/// run names it instead of skipping it. An error when the directory is missing or holds no
/// folder (one that holds Argoverse 1 CSVs too is refused before, by
/// [`super::DatasetSource::list_inputs`]: one dataset per run).
pub fn list_inputs(dir: &Path) -> Result<Vec<String>> {
    if !dir.is_dir() {
        return Err(Error::usage(format!("--scenario-dir {}: not a directory", dir.display())));
    }
    let names = crate::util::fs::list_entry_names(dir, |name, e| {
        !name.starts_with('.') && (e.path().is_dir() || crate::util::fs::leads_nowhere(e))
    })?;
    if names.is_empty() {
        return Err(Error::usage(format!("--scenario-dir {}: no scenario folders (expected <id>/scenario_<id>.parquet)", dir.display())));
    }
    refuse_a_directory_of_splits(dir, &names)?;
    Ok(names)
}

/// Refuses a directory one level above the split (`av2/` holding `train/`, `val/`): none of
/// its folders holds its own scenario file, and some hold scenario folders. Read as scenario
/// folders they would give a run of no scene, every one rejected for a missing
/// `scenario_train.parquet`.
fn refuse_a_directory_of_splits(dir: &Path, names: &[String]) -> Result<()> {
    if names.iter().any(|n| ScenarioFolder::new(dir, n).scenario_path().is_file()) {
        return Ok(());
    }
    let holds_scenarios = |n: &String| {
        std::fs::read_dir(dir.join(n))
            .map(|entries| entries.flatten().any(|e| ScenarioFolder::at(&e.path()).scenario_path().is_file()))
            .unwrap_or(false)
    };
    let splits: Vec<&String> = names.iter().filter(|n| holds_scenarios(n)).collect();
    let Some(first) = splits.first() else { return Ok(()) };
    let shown: Vec<&str> = splits.iter().take(5).map(|s| s.as_str()).collect();
    Err(Error::usage(format!(
        "--scenario-dir {}: holds split directories ({}), not scenario folders (<id>/scenario_<id>.parquet): give one split, e.g. --scenario-dir {}",
        dir.display(),
        shown.join(", "),
        dir.join(first).display()
    )))
}

/// Where the inputs of an Argoverse 2 run are: the split directory of scenario folders.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Av2Inputs {
    pub scenario_dir: PathBuf,
}

impl Inputs for Av2Inputs {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Argoverse2
    }
    fn input_dir(&self) -> &Path {
        &self.scenario_dir
    }
    fn list_inputs(&self) -> Result<Vec<String>> {
        list_inputs(&self.scenario_dir)
    }
    /// The scenario's Parquet, then its map.
    fn input_files(&self, input: &str) -> Vec<String> {
        let f = ScenarioFolder::new(&self.scenario_dir, input);
        let name = |p: PathBuf| format!("{input}/{}", p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
        vec![name(f.scenario_path()), name(f.map_path())]
    }
    fn default_split(&self) -> String {
        crate::util::fs::directory_name(&self.scenario_dir)
    }
    fn read_sequences(&self, input: &str) -> Box<dyn Iterator<Item = Result<Sequence, Rejection>> + Send + '_> {
        Box::new(std::iter::once(ScenarioFolder::new(&self.scenario_dir, input).read_scenario()))
    }
    fn open(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<Box<dyn Dataset>> {
        Ok(Box::new(Av2::open(&self.scenario_dir, overlap_distance, turn_threshold_deg)))
    }
}

/// What the map of scenario `input` of the split `split_dir` has besides its lanes (crossings,
/// drivable areas; city frame), for pictures. Drawables do not depend on the lane thresholds:
/// the defaults will do.
pub fn map_drawables(split_dir: &Path, input: &str) -> Result<MapDrawables, Rejection> {
    Ok(ScenarioFolder::new(split_dir, input).read_map(1.0, DEFAULT_TURN_THRESHOLD_DEG)?.drawables)
}

/// An opened Argoverse 2 split: the split directory; every scenario's map is read with it.
pub struct Av2 {
    split_dir: PathBuf,
    overlap_distance: f64,
    turn_threshold_deg: f64,
}

impl Av2 {
    /// `overlap_distance` is th_o of the overlap relation, `turn_threshold_deg` the heading
    /// change beyond which an intersection lane turns (docs/reference.md §6.1).
    pub fn open(split_dir: &Path, overlap_distance: f64, turn_threshold_deg: f64) -> Av2 {
        Av2 { split_dir: split_dir.to_path_buf(), overlap_distance, turn_threshold_deg }
    }
}

impl Dataset for Av2 {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Argoverse2
    }

    /// One map per scenario: where it is and how its lanes are read; the SHA-256 of each
    /// scenario's map is in its shard's report.
    fn maps_identity(&self) -> MapsIdentity {
        MapsIdentity::PerInput {
            derived_turn_threshold_deg: self.turn_threshold_deg,
            per_input: "<id>/log_map_archive_<id>.json".into(),
            sha256: "per input, in each shard's report (maps)".into(),
        }
    }

    /// Maps are read per scenario: what one drops is counted in that map, not here.
    fn map_rejections(&self) -> &[Rejection] {
        &[]
    }

    fn lane_features_not_provided(&self) -> &'static [&'static str] {
        &["traf"]
    }

    fn lane_features_derived(&self) -> Vec<(&'static str, String)> {
        vec![(
            "turn",
            format!(
                "from the centerline of an intersection lane: LEFT / RIGHT when its heading changes by more than {}° from start to end, else NONE",
                self.turn_threshold_deg
            ),
        )]
    }

    fn read<'a>(&'a self, input: &str) -> Reads<'a> {
        let folder = ScenarioFolder::new(&self.split_dir, input);
        one_read(move || {
            let (sequence, map) = folder.read(self.overlap_distance, self.turn_threshold_deg)?;
            let map_sha256 = Some(map.source_sha256.clone());
            Ok(Input { sequence, map: Arc::new(map), map_sha256, record: None })
        })
    }

    /// The scenario's folder.
    fn input_path(&self, input: &str) -> PathBuf {
        self.split_dir.join(input)
    }
}

/// One scenario's folder, `<dir>/<id>/`: where its two files are, and reading them.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ScenarioFolder {
    pub dir: PathBuf,
    /// The folder's name: the scenario id its files are named after.
    pub id: String,
}

impl ScenarioFolder {
    /// The folder `input` (a name of [`list_inputs`]) of split directory `split_dir`.
    pub fn new(split_dir: &Path, input: &str) -> ScenarioFolder {
        ScenarioFolder { dir: split_dir.join(input), id: input.to_string() }
    }

    /// The folder at `dir`, its id its name.
    pub fn at(dir: &Path) -> ScenarioFolder {
        let id = dir.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        ScenarioFolder { dir: dir.to_path_buf(), id }
    }

    /// `<dir>/scenario_<id>.parquet`.
    pub fn scenario_path(&self) -> PathBuf {
        self.dir.join(format!("scenario_{}.parquet", self.id))
    }

    /// `<dir>/log_map_archive_<id>.json`.
    pub fn map_path(&self) -> PathBuf {
        self.dir.join(format!("log_map_archive_{}.json", self.id))
    }

    /// The scenario, or a rejection ([`RejectKind::Io`] when the folder lacks the file).
    pub fn read_scenario(&self) -> Result<Sequence, Rejection> {
        let path = self.scenario_path();
        if !path.is_file() {
            return Err(self.missing(&path, RejectKind::Io));
        }
        read_scenario(&path)
    }

    /// The map ([`read_map`]), or a rejection ([`RejectKind::MissingMap`] when the folder
    /// lacks the file).
    pub fn read_map(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<LaneMap, Rejection> {
        let path = self.map_path();
        if !path.is_file() {
            return Err(self.missing(&path, RejectKind::MissingMap));
        }
        read_map(&path, overlap_distance, turn_threshold_deg)
    }

    /// The scenario and its map, the map's city set to the scenario's; the scenario is read
    /// (and refused) first.
    pub fn read(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<(Sequence, LaneMap), Rejection> {
        let sequence = self.read_scenario()?;
        let mut map = self.read_map(overlap_distance, turn_threshold_deg)?;
        map.city = sequence.city.clone();
        // The map JSON names no scenario: a map of another scenario (copied in, or a folder
        // mixed up) shows as a focal track far from every lane.
        if let Some(focal) = sequence.agent() {
            let p = focal.pos[TIME_BASE.t0()];
            if map.nearest_segment(p, MAX_FOCAL_LANE_DISTANCE_M).is_none() {
                return Err(Rejection::new(
                    self.map_path().display().to_string(),
                    RejectKind::MalformedMap,
                    format!(
                        "no lane within {MAX_FOCAL_LANE_DISTANCE_M} m of the focal track at t = 0 ({:.1}, {:.1}): not this scenario's map?",
                        p[0], p[1]
                    ),
                ));
            }
        }
        Ok((sequence, map))
    }

    fn missing(&self, path: &Path, kind: RejectKind) -> Rejection {
        let file = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        let link = std::fs::symlink_metadata(&self.dir).is_ok_and(|m| m.file_type().is_symlink());
        let what = match std::fs::metadata(&self.dir) {
            Ok(m) if m.is_dir() => "the scenario folder lacks it".to_string(),
            Err(e) if link => format!("the scenario folder is a symbolic link that leads nowhere (dangling, or a loop: {e})"),
            _ => "no such scenario folder".to_string(),
        };
        Rejection::new(path.display().to_string(), kind, format!("no {file}: {what}"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn folders_are_listed_by_name_whatever_they_hold() {
        let dir = std::env::temp_dir().join(format!("htkit-av2-list-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        for d in ["b", "a", ".hidden"] {
            std::fs::create_dir_all(dir.join(d)).unwrap();
        }
        std::fs::write(dir.join("notes.txt"), "").unwrap();
        std::fs::write(dir.join("a/scenario_a.parquet"), "not parquet").unwrap();
        assert_eq!(list_inputs(&dir).unwrap(), ["a", "b"]);
        let a = ScenarioFolder::new(&dir, "a");
        assert_eq!(a, ScenarioFolder::at(&dir.join("a")));
        let r = a.read_map(1.0, 30.0).unwrap_err();
        assert_eq!(r.kind, RejectKind::MissingMap);
        assert!(r.input.ends_with("log_map_archive_a.json") && r.message.contains("lacks"), "{r}");
        assert_eq!(a.read(1.0, 30.0).unwrap_err().kind, RejectKind::MalformedSequence, "the scenario is read first");
        let r = ScenarioFolder::new(&dir, "b").read_scenario().unwrap_err();
        assert_eq!(r.kind, RejectKind::Io);
        assert!(r.input.ends_with("scenario_b.parquet"), "{r}");
        assert!(list_inputs(&dir.join("a")).unwrap_err().to_string().contains("no scenario folders"));
        assert!(list_inputs(&dir.join("nowhere")).is_err());
        // Links that lead nowhere are listed, and rejected naming what they are (AV1 lists its).
        std::os::unix::fs::symlink(dir.join("missing"), dir.join("c-dangling")).unwrap();
        std::os::unix::fs::symlink(dir.join("d-loop"), dir.join("d-loop")).unwrap();
        std::os::unix::fs::symlink(dir.join("a"), dir.join("e-link")).unwrap();
        assert_eq!(list_inputs(&dir).unwrap(), ["a", "b", "c-dangling", "d-loop", "e-link"]);
        for name in ["c-dangling", "d-loop"] {
            let r = ScenarioFolder::new(&dir, name).read_scenario().unwrap_err();
            assert_eq!(r.kind, RejectKind::Io, "{r}");
            assert!(r.message.contains("the scenario folder is a symbolic link that leads nowhere (dangling, or a loop: "), "{r}");
        }
        // One level above: a directory of split directories is refused, naming them.
        let root = dir.join("root");
        for split in ["train", "val"] {
            std::fs::create_dir_all(root.join(split).join("s1")).unwrap();
            std::fs::write(root.join(split).join("s1/scenario_s1.parquet"), "").unwrap();
        }
        std::fs::create_dir_all(root.join("notes")).unwrap();
        let e = list_inputs(&root).unwrap_err().to_string();
        let want = format!(
            "holds split directories (train, val), not scenario folders (<id>/scenario_<id>.parquet): give one split, e.g. --scenario-dir {}",
            root.join("train").display()
        );
        assert!(e.contains(&want), "{e}");
        assert_eq!(list_inputs(&root.join("val")).unwrap(), ["s1"]);
        std::fs::remove_dir_all(&root).unwrap();
        // A split directory that also holds AV1 CSVs: refused by the guards (dataset/guards.rs).
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
