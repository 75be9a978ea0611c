//! Dataset readers: the one layer that knows a dataset's files. Each dataset lists the inputs
//! of a directory in a stable order, reads one input into the neutral [`Sequence`] and the
//! [`LaneMap`] its scene is built on (or a [`Rejection`] naming the file, row or lane at
//! fault), and says what it is for the manifest: its name, its [`TimeBase`] and the identity
//! of its maps. Everything above (scenes, labels, shards, jobs) sees only those.
//!
//! | dataset | module | inputs |
//! | --- | --- | --- |
//! | Argoverse 1 motion forecasting | [`av1`] | one CSV per sequence + two city vector maps (XML) |
//! | Argoverse 2 motion forecasting | [`av2`] | one folder per scenario: its Parquet + its local map (JSON) |

pub mod av1;
pub mod av2;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::Result;
use crate::map::{LaneMap, MapDrawables};
use crate::rejection::Rejection;
use crate::sequence::Sequence;
use crate::timebase::TimeBase;

/// The largest |x| or |y| read as a position, m: positions go into float32 shards, where 1e308
/// would become inf; city coordinates are a few km, and anything past 10,000 km is not a
/// position.
pub const MAX_COORDINATE_M: f64 = 1e7;

/// Where a dataset's inputs are: what the command line names.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DatasetSource {
    /// Argoverse 1: a directory of sequence CSVs and a directory holding the city maps.
    Argoverse1 { csv_dir: PathBuf, map_dir: PathBuf },
    /// Argoverse 2: a split directory of scenario folders, each with its own map.
    Argoverse2 { scenario_dir: PathBuf },
}

impl DatasetSource {
    /// The directory the inputs are listed from.
    pub fn input_dir(&self) -> &Path {
        match self {
            DatasetSource::Argoverse1 { csv_dir, .. } => csv_dir,
            DatasetSource::Argoverse2 { scenario_dir } => scenario_dir,
        }
    }

    /// The names of the inputs (relative to [`Self::input_dir`]) in a stable order; an error
    /// when the directory is missing or holds none.
    pub fn list_inputs(&self) -> Result<Vec<String>> {
        match self {
            DatasetSource::Argoverse1 { csv_dir, .. } => av1::list_inputs(csv_dir),
            DatasetSource::Argoverse2 { scenario_dir } => av2::list_inputs(scenario_dir),
        }
    }

    /// The files one input is read from, relative to [`Self::input_dir`] (Argoverse 1 its CSV,
    /// Argoverse 2 the scenario's Parquet and its map): what the manifest stamps.
    pub fn input_files(&self, input: &str) -> Vec<String> {
        match self {
            DatasetSource::Argoverse1 { .. } => vec![input.to_string()],
            DatasetSource::Argoverse2 { scenario_dir } => {
                let f = av2::ScenarioFolder::new(scenario_dir, input);
                let name = |p: PathBuf| format!("{input}/{}", p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default());
                vec![name(f.scenario_path()), name(f.map_path())]
            }
        }
    }

    /// The split name of scene ids when `--split` is not given, from the input directory.
    pub fn default_split(&self) -> String {
        match self {
            DatasetSource::Argoverse1 { csv_dir, .. } => av1::default_split(csv_dir),
            DatasetSource::Argoverse2 { scenario_dir } => crate::util::fs::directory_name(scenario_dir),
        }
    }

    /// Reads one input's sequence only, without its map (`htkit check`: the parse floor).
    pub fn read_sequence(&self, input: &str) -> Result<Sequence, Rejection> {
        match self {
            DatasetSource::Argoverse1 { csv_dir, .. } => av1::csv::read_sequence(&csv_dir.join(input)),
            DatasetSource::Argoverse2 { scenario_dir } => av2::ScenarioFolder::new(scenario_dir, input).read_scenario(),
        }
    }

    /// Opens the dataset for reading: the maps shared by every input are read here (in
    /// parallel), `overlap_distance` is th_o of the overlap relation, `turn_threshold_deg` the
    /// heading change beyond which a lane turns where the dataset gives no turn (Argoverse 2).
    pub fn open(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<Box<dyn Dataset>> {
        match self {
            DatasetSource::Argoverse1 { csv_dir, map_dir } => Ok(Box::new(av1::Av1::open(csv_dir, map_dir, overlap_distance)?)),
            DatasetSource::Argoverse2 { scenario_dir } => Ok(Box::new(av2::Av2::open(scenario_dir, overlap_distance, turn_threshold_deg))),
        }
    }
}

/// Whether the maps of dataset `dataset` (a manifest's name) have drawables besides their
/// lanes ([`map_drawables`]): Argoverse 2's do, Argoverse 1's do not.
pub fn has_map_drawables(dataset: &str) -> bool {
    dataset == av2::NAME
}

/// What the map of scene `sequence_id` has besides its lanes (crossings, drivable areas; city
/// frame), for pictures: read again from the input directory the manifest records, as dataset
/// `dataset` (a manifest's name) lays it out. Ok(None) where the dataset's maps have none
/// (Argoverse 1); an error naming the file when it is not there any more or cannot be read.
pub fn map_drawables(dataset: &str, input_dir: &Path, sequence_id: &str) -> Result<Option<MapDrawables>, Rejection> {
    match dataset {
        av2::NAME => {
            // Drawables do not depend on the lane thresholds: the defaults will do.
            let map = av2::ScenarioFolder::new(input_dir, sequence_id).read_map(1.0, av2::DEFAULT_TURN_THRESHOLD_DEG)?;
            Ok(Some(map.drawables))
        }
        _ => Ok(None),
    }
}

/// One input as read: the neutral sequence and the lane map its scene is built on.
pub struct Input {
    pub sequence: Sequence,
    pub map: Arc<LaneMap>,
    /// The SHA-256 of this input's own map where every input has one (Argoverse 2); None where
    /// the maps are shared and recorded once ([`Dataset::maps_identity`]).
    pub map_sha256: Option<String>,
}

/// An opened dataset: reads inputs one at a time, from any thread.
pub trait Dataset: Sync + Send {
    /// The dataset's name in manifests and shard metadata (`argoverse1`).
    fn name(&self) -> &'static str;
    /// Steps of history and future and the tick of every sequence.
    fn time_base(&self) -> TimeBase;
    /// What the manifest records about the maps: a later run into the same output must find
    /// the same.
    fn maps_identity(&self) -> serde_json::Value;
    /// What the map readers dropped (a lane naming a missing node, …), with lane id and reason.
    fn map_rejections(&self) -> &[Rejection];
    /// Lane-vector features the dataset does not provide (written as 0), by their names in
    /// m_f: the manifest lists them.
    fn lane_features_not_provided(&self) -> &'static [&'static str] {
        &[]
    }
    /// Lane-vector features derived by htkit rather than read, with how: the manifest lists them.
    fn lane_features_derived(&self) -> Vec<(&'static str, String)> {
        Vec::new()
    }
    /// Reads one input named by [`DatasetSource::list_inputs`].
    fn read(&self, input: &str) -> Result<Input, Rejection>;
    /// Where an input is (what its rejections name).
    fn input_path(&self, input: &str) -> PathBuf;
}
