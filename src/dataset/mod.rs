//! Dataset readers: the one layer that knows a dataset's files. Each dataset lists the inputs
//! of a directory in a stable order, reads one input into zero or more scenes, each the
//! neutral [`Sequence`] and the [`LaneMap`] it is built on (or a [`Rejection`] naming the
//! file, row, record or lane at fault; Argoverse: one scene per input, WOMD: one per record), and says what it is for the manifest: its [`DatasetKind`], its [`TimeBase`] and the
//! identity of its maps. Everything above (scenes, labels, shards, jobs) sees only those.
//!
//! | dataset | module | inputs |
//! | --- | --- | --- |
//! | Argoverse 1 motion forecasting | [`av1`] | one CSV per sequence + two city vector maps (XML) |
//! | Argoverse 2 motion forecasting | [`av2`] | one folder per scenario: its Parquet + its local map (JSON) |
//! | Waymo Open Motion Dataset | [`womd`] | Scenario TFRecord files, many scenarios (each with its map) per file |
//!
//! One mechanism per stage, implemented by each dataset's module: [`Inputs`] (where the inputs
//! are, before anything is read: listing, stamping, the parse floor of `htkit check`) and
//! [`Dataset`] (the inputs opened with their maps). What differs by dataset above the readers
//! is a method of [`DatasetKind`].

pub mod av1;
pub mod av2;
mod guards;
pub mod kind;
pub mod womd;

pub use kind::{Challenge, ChallengeFormat, DatasetKind};
/// The motion-prediction challenge's submission messages as plain values (WOMD's format).
pub use womd::submission as motion_submission;

use std::path::{Path, PathBuf};
use std::sync::Arc;

use crate::error::Result;
use crate::map::LaneMap;
use crate::rejection::Rejection;
use crate::sequence::Sequence;
use crate::timebase::TimeBase;

/// The largest |x| or |y| read as a position, m: positions go into float32 shards, where 1e308
/// would become inf; city coordinates are a few km, and anything past 10,000 km is not a
/// position.
pub const MAX_COORDINATE_M: f64 = 1e7;

/// The largest |x| of a position in a scene frame, m: a city position ([`MAX_COORDINATE_M`])
/// less an origin (as far), rotated: 2√2 · 1e7. Whatever gives a position in a scene frame (a
/// scene shard, a model, a predictions file) is held to it.
pub const MAX_SCENE_COORDINATE_M: f64 = 3e7;

/// The largest speed read as a velocity, m/s (360 km/h): above any road user in traffic data
/// (Argoverse 2's fastest tracks are highway cars at 35-40 m/s; the shared scenarios peak at
/// 25 m/s), far below what float32 cannot hold. A tracker value past it is not a velocity a
/// model should learn from.
pub const MAX_SPEED_M_S: f64 = 100.0;

/// The largest |heading| read, rad: a full turn, plus 1e-3 for a 2π rounded to float32.
/// [-π, π] and [0, 2π) both fit; a heading in degrees (mostly) does not.
pub const MAX_HEADING_RAD: f64 = std::f64::consts::TAU + 1e-3;

/// The largest box length or width read, m: the longest road vehicles are ~30 m; a kilometre
/// is no object's box.
pub const MAX_BOX_SIZE_M: f64 = 1000.0;

/// The largest |timestamp| read, s (317 years): Argoverse 1 stamps are GPS seconds near
/// 3.2e8. Past 1e10 s float64 no longer resolves the ticks of a sequence to 1e-6 s.
pub const MAX_TIMESTAMP_S: f64 = 1e10;

/// Where a dataset's inputs are, before anything is read: what the command line names. Each
/// dataset's module implements it.
pub trait Inputs: Send + Sync + std::fmt::Debug {
    fn kind(&self) -> DatasetKind;
    /// The directory the inputs are listed from.
    fn input_dir(&self) -> &Path;
    /// The names of the inputs (relative to [`Self::input_dir`]) in a stable order; an error
    /// when the directory is missing or holds none.
    fn list_inputs(&self) -> Result<Vec<String>>;
    /// The files one input is read from, relative to [`Self::input_dir`] (Argoverse 1 its CSV,
    /// Argoverse 2 the scenario's Parquet and its map): what the manifest stamps.
    fn input_files(&self, input: &str) -> Vec<String>;
    /// The split name of scene ids when `--split` is not given, from the input directory.
    fn default_split(&self) -> String;
    /// Reads one input's sequences only, without their maps (`htkit check`: the parse floor):
    /// one per scene of the input, in order (Argoverse: one; WOMD: one per record, a corrupt
    /// record a rejection naming its index).
    fn read_sequences(&self, input: &str) -> Box<dyn Iterator<Item = Result<Sequence, Rejection>> + Send + '_>;
    /// How many inputs a shard holds given `output.scenes_per_shard`: that many where an input
    /// is one scene (Argoverse), one where an input is a file of many (WOMD: a TFRecord file
    /// of ~500 scenarios is its own shard).
    fn inputs_per_shard(&self, scenes_per_shard: usize) -> usize {
        scenes_per_shard
    }
    /// What the manifest says about the shard plan where [`Self::inputs_per_shard`] is not
    /// `scenes_per_shard` (None: a shard holds `scenes_per_shard` inputs, one scene each).
    fn shard_plan(&self) -> Option<String> {
        None
    }
    /// Opens the dataset for reading: the maps shared by every input are read here (in
    /// parallel), `overlap_distance` is th_o of the overlap relation, `turn_threshold_deg` the
    /// heading change beyond which a lane turns where the dataset gives no turn.
    fn open(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<Box<dyn Dataset>>;
}

/// Where a run's inputs are: one dataset's [`Inputs`], as the command line resolved them.
#[derive(Debug, Clone)]
pub struct DatasetSource(Arc<dyn Inputs>);

impl DatasetSource {
    /// Argoverse 1: a directory of sequence CSVs and a directory holding the city maps (empty
    /// where no map is read: `htkit check`).
    pub fn argoverse1(csv_dir: PathBuf, map_dir: PathBuf) -> DatasetSource {
        DatasetSource(Arc::new(av1::Av1Inputs { csv_dir, map_dir }))
    }

    /// Argoverse 2: a split directory of scenario folders, each with its own map.
    pub fn argoverse2(scenario_dir: PathBuf) -> DatasetSource {
        DatasetSource(Arc::new(av2::Av2Inputs { scenario_dir }))
    }

    /// WOMD: a directory of Scenario TFRecord files, many scenarios per file ([`womd`]).
    pub fn womd(tfrecord_dir: PathBuf) -> DatasetSource {
        DatasetSource(Arc::new(womd::WomdInputs { tfrecord_dir }))
    }
}

impl DatasetSource {
    /// The inputs, as [`Inputs::list_inputs`] lists them, after the directory is checked for
    /// another dataset's inputs (a directory given with the wrong flag is refused naming the
    /// right one).
    pub fn list_inputs(&self) -> Result<Vec<String>> {
        if let Some(e) = guards::wrong_dataset(self.kind(), self.input_dir()) {
            return Err(e);
        }
        self.0.list_inputs()
    }
}

impl std::ops::Deref for DatasetSource {
    type Target = dyn Inputs;
    fn deref(&self) -> &(dyn Inputs + 'static) {
        self.0.as_ref()
    }
}

/// One input as read: the neutral sequence and the lane map its scene is built on.
pub struct Input {
    pub sequence: Sequence,
    pub map: Arc<LaneMap>,
    /// The SHA-256 of this input's own map where every input has one (Argoverse 2); None where
    /// the maps are shared and recorded once ([`Dataset::maps_identity`]).
    pub map_sha256: Option<String>,
    /// Where the input holds many scenes, this one's index in it (WOMD: the record index, what
    /// its rejections' `line` says); None for an input of one scene.
    pub record: Option<u64>,
}

/// One scene of an input, still to be read: made in input order on one thread (for WOMD the
/// record's bytes are framed then), run on any (decoding, the map).
pub type PendingRead<'a> = Box<dyn FnOnce() -> Result<Input, Rejection> + Send + 'a>;

/// The scenes of one input, in order ([`Dataset::read`]).
pub type Reads<'a> = Box<dyn Iterator<Item = PendingRead<'a>> + Send + 'a>;

/// The reads of an input of one scene.
pub fn one_read<'a>(read: impl FnOnce() -> Result<Input, Rejection> + Send + 'a) -> Reads<'a> {
    Box::new(std::iter::once(Box::new(read) as PendingRead<'a>))
}

/// An opened dataset: reads inputs one at a time, from any thread.
pub trait Dataset: Sync + Send {
    /// Which dataset it is: its name in manifests and shard metadata.
    fn kind(&self) -> DatasetKind;
    /// Steps of history and future and the tick of every sequence.
    fn time_base(&self) -> TimeBase {
        self.kind().time_base()
    }
    /// What the manifest records about the maps: a later run into the same output must find
    /// the same.
    fn maps_identity(&self) -> crate::map::MapsIdentity;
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
    /// The scenes of one input named by [`Inputs::list_inputs`], zero or more in order, each
    /// read when its [`PendingRead`] is run (a rejection names the input and, for an input of
    /// many scenes, the record index as its `line`). Argoverse 1 and 2 yield exactly one.
    fn read<'a>(&'a self, input: &str) -> Reads<'a>;
    /// Where an input is (what its rejections name).
    fn input_path(&self, input: &str) -> PathBuf;
}
