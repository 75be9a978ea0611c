//! Waymo Open Motion Dataset (docs/reference.md §7): a directory of Scenario TFRecord files
//! (`training.tfrecord-00000-of-01000`, …), each holding many scenarios, one per record.
//!
//! | file | holds |
//! | --- | --- |
//! | [`tfrecord`] | the record framing and its CRC-32C checks: records one at a time from any reader |
//! | [`proto`] | htkit's own prost messages for `Scenario` and the map, from the `.proto` field numbers |
//! | [`scenario`] | one Scenario as the neutral [`Sequence`], with the tracks' roles and box sizes |
//! | [`map`] | one Scenario's map as the neutral [`LaneMap`]: ~2 m lane vectors, neighbour spans, traf |
//! | [`drawables`] | one scenario's drawables for pictures, found by id in its files |
//!
//! [`scenarios`] reads a whole file: every record as a [`WomdScenario`] or a [`Rejection`]
//! naming the file and the record index (`line`), the records after a corrupt one still read
//! where the framing allows. For the pipeline ([`WomdInputs`], [`Womd`]) an input is one
//! file, its scenes every record ([`pending_reads`]: framed in order, decoded in parallel), a
//! shard one file.

#![warn(missing_docs)]

pub mod drawables;
pub mod map;
mod polyline_decode;
pub mod proto;
pub mod scenario;
pub mod submission;
pub mod tfrecord;
mod track_decode;
mod wire;

use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use map::{LaneInfo, MapFeatures, MapOptions};
pub use scenario::Roles;

use super::{Dataset, DatasetKind, Input, Inputs, PendingRead, Reads};
use crate::error::{Error, Result};
use crate::map::{LaneMap, MapsIdentity};
use crate::rejection::{RejectKind, Rejection};
use crate::sequence::Sequence;
use crate::timebase::{Tick, TimeBase};
use tfrecord::RecordReader;

/// What the manifest says of a WOMD output's shard plan ([`Inputs::inputs_per_shard`]).
pub const SHARD_PLAN: &str = "one shard per TFRecord file (output.scenes_per_shard does not apply: a file holds ~500 scenarios); its scenes in record order, a corrupt record a rejection with the record index as its line";

/// The dataset's name in manifests and shard metadata.
pub const NAME: &str = "womd";

/// 11 history steps (0..=10, t = 0 at `current_time_index` 10) and 80 future steps (8 s) at a
/// regular 0.1 s tick.
pub const TIME_BASE: TimeBase = TimeBase { history_steps: 11, future_steps: 80, tick: Tick::Regular { seconds: 0.1 } };

/// What marks a file name as a TFRecord: `x.tfrecord` or a shard `x.tfrecord-00000-of-01000`.
pub const TFRECORD_MARKER: &str = ".tfrecord";

/// One scenario of a file, read: its record index, the neutral sequence and lane map, and what
/// they cannot carry.
#[derive(Debug)]
pub struct WomdScenario {
    /// 0-based index of the record in its file.
    pub record: u64,
    /// The tracks and timestamps ([`scenario::to_sequence`]).
    pub sequence: Sequence,
    /// The scenario's own map; `source_sha256` is [`map_features_sha256`] of the record.
    pub map: LaneMap,
    /// Tracks to predict with difficulty, SDC, objects of interest.
    pub roles: Roles,
    /// Per map lane (the map's order): WOMD lane type, speed limit, source spans, signals.
    pub lanes: Vec<LaneInfo>,
    /// Road lines and edges, stop signs, speed bumps, driveways (crosswalks are in the map's
    /// drawables).
    pub features: MapFeatures,
}

/// Reads one record's payload (record `record` of the file at `path`).
pub fn read_record(path: &Path, record: u64, payload: &[u8], options: &MapOptions) -> Result<WomdScenario, Rejection> {
    let name = path.display().to_string();
    let decoded = scenario::decode(&name, record, payload)?;
    let (sequence, roles) = scenario::to_sequence(&name, record, &decoded)?;
    let (mut map, lanes, features) = map::read_map(&decoded, path, record, scenario::CURRENT, options);
    map.source_sha256 = map_features_sha256(payload);
    Ok(WomdScenario { record, sequence, map, roles, lanes, features })
}

/// The identity of a Scenario record's map: the SHA-256 of its `map_features` fields (field 8)
/// as the record serializes them, key and length prefix included, in record order. The tracks,
/// the signal states and the ids are not in it: two records of one map hash alike, and hashing
/// the map alone takes 2.9 % of a WOMD preprocess --label on one thread where the whole payload
/// took 7.5 % (perf, SHA-NI). A payload whose top level the byte reader cannot walk (a group; not written by
/// any protobuf encoder of today) is hashed whole.
pub fn map_features_sha256(payload: &[u8]) -> String {
    use sha2::{Digest, Sha256};
    const MAP_FEATURES: u64 = 8;
    let mut hasher = Sha256::new();
    let mut p = payload;
    while !p.is_empty() {
        let field = p;
        let Some((tag, wire_type)) = wire::key(&mut p) else {
            return crate::util::hash::sha256_hex(payload);
        };
        if wire::skip_any(&mut p, wire_type).is_none() {
            return crate::util::hash::sha256_hex(payload);
        }
        if tag == MAP_FEATURES && wire_type == 2 {
            hasher.update(&field[..field.len() - p.len()]);
        }
    }
    crate::util::hash::hex(&hasher.finalize())
}

/// The scenarios of a TFRecord file, one record at a time ([`scenarios`]).
pub struct Scenarios {
    path: PathBuf,
    options: MapOptions,
    records: Option<RecordReader<std::io::BufReader<std::fs::File>>>,
    /// The file could not be opened: said once, then the end.
    open_error: Option<Rejection>,
}

impl Iterator for Scenarios {
    type Item = Result<WomdScenario, Rejection>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(e) = self.open_error.take() {
            return Some(Err(e));
        }
        let name = self.path.display().to_string();
        match self.records.as_mut()?.next()? {
            Ok(r) => Some(read_record(&self.path, r.index, &r.payload, &self.options)),
            Err(e) => {
                let kind = if matches!(e.kind, tfrecord::RecordErrorKind::Io(_)) { RejectKind::Io } else { RejectKind::CorruptRecord };
                Some(Err(Rejection::new(name, kind, e.describe()).at_line(e.index)))
            }
        }
    }
}

/// Every record of the TFRecord file at `path`, in file order: its scenario, or a rejection
/// naming the file, the record index (the rejection's `line`) and the reason. After a
/// corrupt payload the next record is read; after a broken frame (a length whose checksum
/// fails, a truncation, a read error) the iterator ends, its last rejection saying that the
/// rest of the file cannot be framed. A file that cannot be opened is one [`RejectKind::Io`].
pub fn scenarios(path: &Path, options: MapOptions) -> Scenarios {
    match RecordReader::open(path) {
        Ok(r) => Scenarios { path: path.to_path_buf(), options, records: Some(r), open_error: None },
        Err(e) => Scenarios {
            path: path.to_path_buf(),
            options,
            records: None,
            open_error: Some(Rejection::new(path.display().to_string(), RejectKind::Io, format!("cannot open: {e}"))),
        },
    }
}

/// The records of the file at `path` as pending reads, in file order: the framing is read
/// here (one record's bytes at a time), the decoding and the map when a read is run. A record
/// that cannot be framed, a file that cannot be opened and a file without any record are one
/// read each that rejects (naming the file and, for a record, its index as `line`).
pub fn pending_reads<'a>(path: PathBuf, options: MapOptions) -> Reads<'a> {
    Box::new(Records::open(path).map(move |r| -> PendingRead<'a> {
        match r {
            Ok((path, record)) => Box::new(move || {
                let s = read_record(&path, record.index, &record.payload, &options)?;
                let map_sha256 = Some(s.map.source_sha256.clone());
                Ok(Input { sequence: s.sequence, map: Arc::new(s.map), map_sha256, record: Some(s.record) })
            }),
            Err(rejection) => Box::new(move || Err(rejection)),
        }
    }))
}

/// The records of a file with its path, or why not: the one place the framing's errors become
/// rejections for the pipeline (an empty file is one too: a researcher wants to hear of it).
struct Records {
    path: PathBuf,
    records: Option<RecordReader<std::io::BufReader<std::fs::File>>>,
    /// Said once, then the end (a file that cannot be opened).
    pending: Option<Rejection>,
    seen: u64,
}

impl Records {
    fn open(path: PathBuf) -> Records {
        match RecordReader::open(&path) {
            Ok(r) => Records { path, records: Some(r), pending: None, seen: 0 },
            Err(e) => {
                let pending = Some(Rejection::new(path.display().to_string(), RejectKind::Io, format!("cannot open: {e}")));
                Records { path, records: None, pending, seen: 0 }
            }
        }
    }
}

impl Iterator for Records {
    type Item = Result<(PathBuf, tfrecord::Record), Rejection>;

    fn next(&mut self) -> Option<Self::Item> {
        if let Some(e) = self.pending.take() {
            return Some(Err(e));
        }
        let name = self.path.display().to_string();
        let Some(next) = self.records.as_mut()?.next() else {
            self.records = None;
            return (self.seen == 0)
                .then(|| Err(Rejection::new(name, RejectKind::MalformedSequence, "no records: an empty TFRecord file")));
        };
        self.seen += 1;
        Some(match next {
            Ok(r) => Ok((self.path.clone(), r)),
            Err(e) => {
                let kind = if matches!(e.kind, tfrecord::RecordErrorKind::Io(_)) { RejectKind::Io } else { RejectKind::CorruptRecord };
                Err(Rejection::new(name, kind, e.describe()).at_line(e.index))
            }
        })
    }
}

/// The sequences of a file without their maps (`htkit check`): one per record, in order.
pub fn sequences(path: PathBuf) -> impl Iterator<Item = Result<Sequence, Rejection>> + Send {
    Records::open(path).map(|r| {
        let (path, record) = r?;
        let name = path.display().to_string();
        let decoded = scenario::decode(&name, record.index, &record.payload)?;
        scenario::to_sequence(&name, record.index, &decoded).map(|(sequence, _)| sequence)
    })
}

/// The TFRecord files of a directory (names ending in `.tfrecord` or holding `.tfrecord-`, not
/// those starting with a dot), by name. An error when the directory is missing or holds none.
pub fn list_inputs(dir: &Path) -> Result<Vec<String>> {
    if !dir.is_dir() {
        return Err(Error::usage(format!("--tfrecord-dir {}: not a directory", dir.display())));
    }
    let names = crate::util::fs::list_entry_names(dir, |name, e| {
        let tfrecord = name.ends_with(TFRECORD_MARKER) || name.contains(&format!("{TFRECORD_MARKER}-"));
        tfrecord && !name.starts_with('.') && !e.path().is_dir()
    })?;
    if names.is_empty() {
        return Err(Error::usage(format!(
            "--tfrecord-dir {}: no TFRecord files (expected *.tfrecord or *.tfrecord-NNNNN-of-NNNNN)",
            dir.display()
        )));
    }
    Ok(names)
}

/// Where the inputs of a WOMD run are: a directory of Scenario TFRecord files.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct WomdInputs {
    /// The directory the TFRecord files are listed from.
    pub tfrecord_dir: PathBuf,
}

impl Inputs for WomdInputs {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Womd
    }
    fn input_dir(&self) -> &Path {
        &self.tfrecord_dir
    }
    fn list_inputs(&self) -> Result<Vec<String>> {
        list_inputs(&self.tfrecord_dir)
    }
    /// The TFRecord file itself.
    fn input_files(&self, input: &str) -> Vec<String> {
        vec![input.to_string()]
    }
    fn default_split(&self) -> String {
        crate::util::fs::directory_name(&self.tfrecord_dir)
    }
    /// Every record's sequence ([`sequences`]; the maps are not read).
    fn read_sequences(&self, input: &str) -> Box<dyn Iterator<Item = Result<Sequence, Rejection>> + Send + '_> {
        Box::new(sequences(self.tfrecord_dir.join(input)))
    }
    /// One TFRecord file per shard: a file holds ~500 scenarios, about the default
    /// `scenes_per_shard`, and is the unit of planning, `--partition` and resumption.
    fn inputs_per_shard(&self, _scenes_per_shard: usize) -> usize {
        1
    }
    fn shard_plan(&self) -> Option<String> {
        Some(SHARD_PLAN.into())
    }
    fn open(&self, overlap_distance: f64, turn_threshold_deg: f64) -> Result<Box<dyn Dataset>> {
        let options = MapOptions { overlap_distance, turn_threshold_deg, ..MapOptions::default() };
        Ok(Box::new(Womd { dir: self.tfrecord_dir.clone(), options }))
    }
}

/// An opened WOMD directory: every scenario's map is in its own record.
pub struct Womd {
    dir: PathBuf,
    options: MapOptions,
}

impl Womd {
    /// The directory `dir`, its maps read with `options`.
    pub fn open(dir: &Path, options: MapOptions) -> Womd {
        Womd { dir: dir.to_path_buf(), options }
    }
}

impl Dataset for Womd {
    fn kind(&self) -> DatasetKind {
        DatasetKind::Womd
    }

    /// One map per scenario, inside its record; the SHA-256 of each record's map features
    /// ([`map_features_sha256`]) is in its shard's report.
    fn maps_identity(&self) -> MapsIdentity {
        MapsIdentity::PerInput {
            derived_turn_threshold_deg: self.options.turn_threshold_deg,
            per_input: "the map_features of each Scenario record".into(),
            sha256: "per input, of its Scenario record's map_features fields as serialized, in each shard's report (maps)".into(),
        }
    }

    /// Maps are read per scenario: what one drops is in that map.
    fn map_rejections(&self) -> &[Rejection] {
        &[]
    }

    fn lane_features_derived(&self) -> Vec<(&'static str, String)> {
        vec![
            ("intersect", "a lane centre with no boundary segment on either side (WOMD has no intersection flag)".into()),
            (
                "turn",
                format!(
                    "from the lane vectors of an intersection lane: LEFT / RIGHT when its heading changes by more than {}° from start to end, else NONE",
                    self.options.turn_threshold_deg
                ),
            ),
            (
                "traf",
                format!(
                    "1 where a stop sign controls the lane or its signal at the current step (the latest known state over the last {} steps of history) is a stop or caution",
                    self.options.signal_lookback_steps
                ),
            ),
        ]
    }

    /// Every record of the file, in order ([`pending_reads`]).
    fn read<'a>(&'a self, input: &str) -> Reads<'a> {
        pending_reads(self.dir.join(input), self.options)
    }

    /// The TFRecord file.
    fn input_path(&self, input: &str) -> PathBuf {
        self.dir.join(input)
    }
}
