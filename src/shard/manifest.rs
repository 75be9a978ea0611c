//! The manifests of htkit's output directories (`manifest.json`) as types: what a scene
//! output (`htkit preprocess`) and a label output (`htkit label`) are, read once by every job
//! that uses them. The output kind is a field (`kind`), the identity of an output (what a later
//! run into the same directory, and every reader of it, must agree on) is computed here and
//! nowhere else.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::config::{LabelConfig, PreprocessConfig};
use crate::dataset::DatasetKind;
use crate::error::{Context, Error, Result};
use crate::map::MapsIdentity;
use crate::rejection::Rejection;
use crate::timebase::TimeBase;

/// The file name of every manifest.
pub const MANIFEST: &str = "manifest.json";

/// What an output directory holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OutputKind {
    /// Scene shards (`htkit preprocess`).
    Scenes,
    /// Label shards (`htkit label`).
    Labels,
}

impl OutputKind {
    fn made_by(self) -> &'static str {
        match self {
            OutputKind::Scenes => "htkit preprocess",
            OutputKind::Labels => "htkit label",
        }
    }

    /// The start of its shard file names: `scenes` (`scenes-00003.parquet`), `labels`.
    fn shard_prefix(self) -> &'static str {
        match self {
            OutputKind::Scenes => "scenes",
            OutputKind::Labels => "labels",
        }
    }
}

/// The shard files of kind `kind` in `dir` (`scenes-<digits>.parquet`), sorted.
fn shard_files_in(dir: &Path, kind: OutputKind) -> Result<Vec<String>> {
    let entries = std::fs::read_dir(dir).map_err(|e| Error::io("list", dir, e))?;
    let prefix = format!("{}-", kind.shard_prefix());
    let mut files: Vec<String> = entries
        .flatten()
        .filter_map(|e| e.file_name().to_str().map(str::to_string))
        .filter(|n| {
            n.strip_prefix(&prefix)
                .and_then(|r| r.strip_suffix(".parquet"))
                .is_some_and(|d| !d.is_empty() && d.bytes().all(|b| b.is_ascii_digit()))
        })
        .collect();
    files.sort();
    Ok(files)
}

/// Checks the shard files of the `kind` output `dir` against the list of its manifest, both
/// ways: a shard file there that the manifest does not list (copied in, another run's) is
/// refused, and so, with `all_present`, is a listed one that is missing (a reader must not
/// read fewer shards than the output has without a word).
pub fn check_shard_list(dir: &Path, kind: OutputKind, listed: &[String], all_present: bool) -> Result<()> {
    let there = shard_files_in(dir, kind)?;
    let known: std::collections::HashSet<&str> = listed.iter().map(String::as_str).collect();
    if let Some(extra) = there.iter().find(|f| !known.contains(f.as_str())) {
        return Err(Error::Data {
            path: Some(dir.join(extra)),
            message: format!(
                "a shard {} does not list (copied in, or another run's): remove it and its report, or make this output again with `{}`",
                dir.join(MANIFEST).display(),
                kind.made_by()
            ),
        });
    }
    if all_present {
        let present: std::collections::HashSet<&str> = there.iter().map(String::as_str).collect();
        let missing: Vec<&String> = listed.iter().filter(|f| !present.contains(f.as_str())).collect();
        if let Some(first) = missing.first() {
            return Err(Error::Data {
                path: Some(dir.join(first)),
                message: format!(
                    "missing: {} lists it ({} of its {} shards missing); run `{}` again (it makes only the missing shards)",
                    dir.join(MANIFEST).display(),
                    missing.len(),
                    listed.len(),
                    kind.made_by()
                ),
            });
        }
    }
    Ok(())
}

/// The data an output's shards hold: the dataset it was read from and its time base. Written
/// into every manifest and every shard's metadata, read from there by every later stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// The dataset (`argoverse1`).
    pub dataset: DatasetKind,
    pub time_base: TimeBase,
}

/// One planned scene shard: its file and the inputs it holds, in order.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct ShardEntry {
    pub file: String,
    /// How many inputs (`files.len()`).
    pub inputs: usize,
    /// The input names, relative to the input directory.
    pub files: Vec<String>,
    /// Size and modification time of the files of each input when the shard was planned, in
    /// input order: a rerun that finds a finished shard's inputs changed warns naming them.
    /// Empty in manifests of an older htkit.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub stamps: Vec<InputStamp>,
}

/// What an input's files were when it was planned: the size and modification time of each
/// (a stat, no read: a digest of every input would cost a second read of the dataset), in the
/// order of `DatasetSource::input_files` (Argoverse 1 the CSV; Argoverse 2 the scenario's
/// Parquet, then its map). Written as one string, `<input> <bytes>:<mtime_ns> ...` (0:0 for a
/// file that is missing), so that a manifest listing 200,000 inputs stays a few MB.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
#[serde(into = "String", try_from = "String")]
pub struct InputStamp {
    pub input: String,
    /// (bytes, modification time in nanoseconds since the Unix epoch) of each file.
    pub files: Vec<(u64, u64)>,
}

impl From<InputStamp> for String {
    fn from(s: InputStamp) -> String {
        let files: Vec<String> = s.files.iter().map(|(b, t)| format!("{b}:{t}")).collect();
        format!("{} {}", s.input, files.join(" "))
    }
}

impl TryFrom<String> for InputStamp {
    type Error = String;
    /// Read from the right: an input name may hold spaces, a stamp does not.
    fn try_from(text: String) -> std::result::Result<InputStamp, String> {
        let mut words: Vec<&str> = text.split(' ').collect();
        let mut files = Vec::new();
        while let Some(pair) = words.last().and_then(|w| w.split_once(':')).and_then(|(b, t)| Some((b.parse().ok()?, t.parse().ok()?))) {
            files.push(pair);
            words.pop();
        }
        if files.is_empty() || words.is_empty() {
            return Err(format!("input stamp `{text}`: expected `<input> <bytes>:<mtime_ns> ...`"));
        }
        files.reverse();
        Ok(InputStamp { input: words.join(" "), files })
    }
}

/// The planning of a partitioned run (`--partition i/n`, n > 1): the partitions that have
/// planned against the current shard list. The first partition of a run to plan adds the
/// inputs that arrived since the last run; the others of the same run take its plan as it is,
/// so that every partition of a run works on the same shard list, and inputs that arrived in
/// between wait for the next run. A partition that finds itself listed already starts the
/// next run's planning.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct PlanRound {
    /// n of `--partition i/n`.
    pub partitions: usize,
    /// The i of the partitions that have planned, in the order they did.
    pub planned: Vec<usize>,
}

/// The manifest of a preprocess output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SceneManifest {
    pub kind: OutputKind,
    pub htkit_version: String,
    /// The scene schema version (`htkit.scene/1`).
    pub schema: String,
    #[serde(flatten)]
    pub data: DataInfo,
    /// The split name of the scene ids.
    pub split: String,
    /// The input directory as the first run was given it, made absolute (not part of the
    /// identity: the same inputs may be reached by another path). `htkit show` reads the maps'
    /// drawables from there where it still exists.
    #[serde(default)]
    pub input_dir: String,
    /// The `[scene]`, `[adjacency]` and `[output]` thresholds used (keys in name order).
    #[serde(serialize_with = "crate::util::fs::in_key_order")]
    pub config: PreprocessConfig,
    /// What the dataset reader says about its maps (Argoverse 1: file, SHA-256 and counts per
    /// city; Argoverse 2: a map per scenario, its SHA-256 in the shard reports).
    #[serde(serialize_with = "crate::util::fs::in_key_order")]
    pub maps: MapsIdentity,
    /// Lane-vector features of m_f the dataset does not provide: 0 in every vector
    /// (Argoverse 2: `traf`).
    #[serde(default)]
    pub lane_features_not_provided: Vec<String>,
    /// Lane-vector features htkit derives rather than reads, with how (Argoverse 2: `turn`).
    #[serde(default)]
    pub lane_features_derived: std::collections::BTreeMap<String, String>,
    /// Lanes the map readers dropped.
    pub map_rejections: Vec<Rejection>,
    /// Inputs planned into shards.
    pub inputs: usize,
    /// How inputs are cut into shards where it is not `output.scenes_per_shard` inputs of one
    /// scene each (WOMD: one TFRecord file per shard); absent otherwise.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shard_plan: Option<String>,
    /// The shard plan, in shard order.
    pub shards: Vec<ShardEntry>,
    /// The planning of the partitioned run under way, if any (not part of the identity).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub planning: Option<PlanRound>,
}

impl SceneManifest {
    /// The keys of [`Self::identity`].
    pub const IDENTITY_KEYS: [&'static str; 7] = ["htkit_version", "schema", "dataset", "time_base", "split", "config", "maps"];

    /// What the output is, without its shard list (which grows when inputs are added): a later
    /// run into the same directory must agree on every key.
    pub fn identity(&self) -> serde_json::Value {
        let all = serde_json::to_value(self).unwrap_or_default();
        let identity: serde_json::Map<String, serde_json::Value> =
            Self::IDENTITY_KEYS.iter().map(|k| (k.to_string(), all.get(*k).cloned().unwrap_or_default())).collect();
        serde_json::Value::Object(identity)
    }

    /// SHA-256 of [`Self::identity`]: label records it, eval checks labels against it.
    pub fn identity_sha256(&self) -> String {
        crate::util::hash::sha256_hex(self.identity().to_string().as_bytes())
    }

    /// The first identity key on which `other` differs, if any.
    pub fn differs_from(&self, other: &SceneManifest) -> Option<&'static str> {
        let (a, b) = (self.identity(), other.identity());
        Self::IDENTITY_KEYS.into_iter().find(|k| a.get(*k) != b.get(*k))
    }

    /// The identity every scene shard of this output carries ([`RunIdentity`]).
    pub fn run_identity(&self) -> RunIdentity {
        RunIdentity { kind: OutputKind::Scenes, sha256: self.identity_sha256(), identity: self.identity() }
    }

    /// The scene shard files, in shard order.
    pub fn files(&self) -> Vec<String> {
        self.shards.iter().map(|s| s.file.clone()).collect()
    }

    /// How many inputs are planned into the given shard files (a progress total).
    pub fn planned_inputs<'a>(&self, files: impl IntoIterator<Item = &'a str>) -> u64 {
        let files: std::collections::HashSet<&str> = files.into_iter().collect();
        self.shards.iter().filter(|s| files.contains(s.file.as_str())).map(|s| s.inputs as u64).sum()
    }

    /// The manifest of the preprocess output `dir` (`--scenes`), whose shard files must be the
    /// ones it lists: an unlisted one is refused ([`check_shard_list`]; a missing one is the
    /// reader's to name, `label` lists it as rejected). A time base no scene can have (no
    /// history or future step, no positive tick) is refused naming the file.
    pub fn read(dir: &Path) -> Result<SceneManifest> {
        let m: SceneManifest = read_manifest(dir, "--scenes", OutputKind::Scenes)?;
        m.data.time_base.validate().in_file(&dir.join(MANIFEST))?;
        check_shard_list(dir, OutputKind::Scenes, &m.files(), false)?;
        Ok(m)
    }

    /// The manifest of `dir` if there is one (an earlier run's), else None.
    pub fn read_existing(dir: &Path) -> Result<Option<SceneManifest>> {
        read_existing_manifest(dir, OutputKind::Scenes)
    }
}

/// The manifest of a label output.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct LabelManifest {
    pub kind: OutputKind,
    pub htkit_version: String,
    /// The label schema version (`htkit.label/1`).
    pub schema: String,
    #[serde(flatten)]
    pub data: DataInfo,
    /// The scene output labelled, as given.
    pub scenes: String,
    /// [`SceneManifest::identity_sha256`] of the scenes labelled.
    pub scenes_identity_sha256: String,
    /// The `[label]` thresholds used.
    pub label_config: LabelConfig,
    /// The label shards of the output: one per scene shard of the scene manifest when the
    /// labels were last run, in its order. None in manifests of an older htkit (readers refuse
    /// them: a rerun of `htkit label` adds the list).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub shards: Option<Vec<LabelShardEntry>>,
}

/// One label shard of a label manifest.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct LabelShardEntry {
    pub file: String,
}

impl LabelManifest {
    /// The first key on which a rerun's manifest differs from this one (the scene path may be
    /// spelled differently), if any.
    pub fn differs_from(&self, other: &LabelManifest) -> Option<&'static str> {
        [
            ("htkit_version", self.htkit_version == other.htkit_version),
            ("schema", self.schema == other.schema),
            ("dataset", self.data == other.data),
            ("label_config", self.label_config == other.label_config),
            ("scenes_identity_sha256", self.scenes_identity_sha256 == other.scenes_identity_sha256),
        ]
        .into_iter()
        .find(|(_, same)| !same)
        .map(|(k, _)| k)
    }

    /// What the labels are, whatever path named their scenes: the version, schema, data, the
    /// scenes' identity and the thresholds.
    pub fn identity(&self) -> serde_json::Value {
        serde_json::json!({
            "htkit_version": self.htkit_version,
            "schema": self.schema,
            "data": self.data,
            "scenes_identity_sha256": self.scenes_identity_sha256,
            "label_config": self.label_config,
        })
    }

    /// SHA-256 of [`Self::identity`]: eval parts record it, every label shard carries it.
    pub fn identity_sha256(&self) -> String {
        crate::util::hash::sha256_hex(self.identity().to_string().as_bytes())
    }

    /// The identity every label shard of this output carries ([`RunIdentity`]).
    pub fn run_identity(&self) -> RunIdentity {
        RunIdentity { kind: OutputKind::Labels, sha256: self.identity_sha256(), identity: self.identity() }
    }

    /// The manifest of the label output `dir`, with its shard list, whose files must be the
    /// ones there ([`check_shard_list`], both ways): an older htkit's manifest without one is
    /// refused, naming the command that adds it.
    pub fn read(dir: &Path) -> Result<LabelManifest> {
        Self::read_listed(dir, true)
    }

    /// [`Self::read`], a listed shard allowed to be missing (`all_present` false: `htkit merge`
    /// names the partitions that have not finished).
    pub fn read_listed(dir: &Path, all_present: bool) -> Result<LabelManifest> {
        let m: LabelManifest = read_manifest(dir, "--labels", OutputKind::Labels)?;
        m.data.time_base.validate().in_file(&dir.join(MANIFEST))?;
        let files = m.files().ok_or_else(|| Error::Data {
            path: Some(dir.join(MANIFEST)),
            message: format!(
                "lists no label shards: made by an older htkit; run `{}` again: it lists them (finished shards are kept)",
                m.label_again(dir)
            ),
        })?;
        check_shard_list(dir, OutputKind::Labels, &files, all_present)?;
        Ok(m)
    }

    /// The command that labels the scenes of the label output `dir` again into it: the scene
    /// output `dir` is the default label directory of, else the scenes it recorded, with --out.
    pub fn label_again(&self, dir: &Path) -> String {
        match dir.parent() {
            Some(p) if dir.ends_with("labels") && p.join(MANIFEST).is_file() => format!("htkit label --scenes {}", p.display()),
            _ => format!("htkit label --scenes {} --out {}", self.scenes, dir.display()),
        }
    }

    /// The label shard files it lists, in order (None: an older htkit's manifest).
    pub fn files(&self) -> Option<Vec<String>> {
        self.shards.as_ref().map(|s| s.iter().map(|e| e.file.clone()).collect())
    }

    /// The manifest of `dir` if there is one, else None.
    pub fn read_existing(dir: &Path) -> Result<Option<LabelManifest>> {
        read_existing_manifest(dir, OutputKind::Labels)
    }

    /// The scene directory it recorded.
    pub fn scenes_dir(&self) -> PathBuf {
        PathBuf::from(&self.scenes)
    }
}

/// The Parquet key-value metadata key of a shard's run identity ([`RunIdentity::sha256`]).
pub const RUN_IDENTITY_KEY: &str = "htkit.run_identity";

/// The identity of the run that wrote a shard: the identity hash of its output's manifest
/// ([`SceneManifest::identity_sha256`], [`LabelManifest::identity_sha256`]) with what it hashes.
/// Every shard carries the hash in its Parquet key-value metadata ([`RUN_IDENTITY_KEY`]) and
/// the whole in its report (`run_identity`); every reader checks both against the manifest of
/// the directory it reads the shard from, so a shard copied in from another run (other
/// thresholds, another ROI) is refused, naming what differs, instead of being read as this
/// run's.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunIdentity {
    pub kind: OutputKind,
    pub sha256: String,
    /// The identity hashed: the manifest's identity keys.
    pub identity: serde_json::Value,
}

impl RunIdentity {
    /// The key-value pair a shard's Parquet metadata holds.
    pub fn metadata(&self) -> parquet::file::metadata::KeyValue {
        parquet::file::metadata::KeyValue::new(RUN_IDENTITY_KEY.to_string(), self.sha256.clone())
    }

    /// Checks the identity a shard's report records (`found`, its `run_identity` value)
    /// against this one, the output's: another run's is refused naming the shard and what
    /// differs; none at all was written by an older htkit.
    pub fn check_report(&self, found: Option<&serde_json::Value>, shard: &Path) -> Result<()> {
        let found = found.filter(|v| !v.is_null()).map(|v| serde_json::from_value::<RunIdentity>(v.clone()));
        match found {
            None => Err(self.older(shard, "its report records no run identity")),
            Some(Err(e)) => {
                Err(Error::Data { path: Some(shard.to_path_buf()), message: format!("its report's run_identity is unreadable ({e})") })
            }
            Some(Ok(f)) if f.sha256 == self.sha256 => Ok(()),
            Some(Ok(f)) => {
                let what = match differences(&f.identity, &self.identity).as_slice() {
                    [] => "its recorded identity does not hash to what it says".to_string(),
                    d => d.join("; "),
                };
                Err(self.foreign(shard, &f.sha256, &what))
            }
        }
    }

    /// The `run_identity` value a shard report's JSON text holds (for [`Self::check_report`]);
    /// None when the text is not JSON at all (a report cut short: the shard is still to do).
    pub fn in_report(text: &[u8]) -> Option<Option<serde_json::Value>> {
        let v: serde_json::Value = serde_json::from_slice(text).ok()?;
        Some(v.get("run_identity").cloned())
    }

    /// Checks the hash a shard's Parquet metadata carries ([`RUN_IDENTITY_KEY`]).
    pub fn check_metadata(&self, found: Option<&str>, shard: &Path) -> Result<()> {
        match found {
            None => Err(self.older(shard, &format!("its Parquet metadata has no {RUN_IDENTITY_KEY}"))),
            Some(f) if f == self.sha256 => Ok(()),
            Some(f) => Err(self.foreign(shard, f, "its Parquet metadata says so; its report does not")),
        }
    }

    fn foreign(&self, shard: &Path, found: &str, what: &str) -> Error {
        Error::Data {
            path: Some(shard.to_path_buf()),
            message: format!(
                "written by another run ({what}): it carries run identity {}, this output's {MANIFEST} says {}; remove it and its report and rerun `{}`: it makes the shard again with this output's settings",
                short(found),
                short(&self.sha256),
                self.kind.made_by()
            ),
        }
    }

    fn older(&self, shard: &Path, what: &str) -> Error {
        Error::Data {
            path: Some(shard.to_path_buf()),
            message: format!(
                "{what}: written by an older htkit or another tool, it cannot be told from another run's; make this output again with this htkit (`{}` into a new --out)",
                self.kind.made_by()
            ),
        }
    }

    /// The identity of the output `dir` from its manifest, whichever kind it is. Read once per
    /// manifest version (its path, size and modification time): readers check every shard
    /// against it, and a manifest lists every input.
    pub fn of_dir(dir: &Path) -> Result<RunIdentity> {
        use std::sync::{Mutex, OnceLock};
        type Key = (PathBuf, u64, Option<std::time::SystemTime>);
        static SEEN: OnceLock<Mutex<Vec<(Key, RunIdentity)>>> = OnceLock::new();
        let path = dir.join(MANIFEST);
        let meta = std::fs::metadata(&path).map_err(|e| Error::io("read", &path, e))?;
        let key: Key = (path.clone(), meta.len(), meta.modified().ok());
        let seen = SEEN.get_or_init(|| Mutex::new(Vec::new()));
        if let Some((_, id)) = seen.lock().ok().and_then(|s| s.iter().find(|(k, _)| *k == key).cloned()) {
            return Ok(id);
        }
        let text = std::fs::read(&path).map_err(|e| Error::io("read", &path, e))?;
        let id = match kind_of(&path, &text)? {
            OutputKind::Scenes => parse::<SceneManifest>(&path, &text, OutputKind::Scenes)?.run_identity(),
            OutputKind::Labels => parse::<LabelManifest>(&path, &text, OutputKind::Labels)?.run_identity(),
        };
        if let Ok(mut s) = seen.lock() {
            s.retain(|(k, _)| k.0 != key.0);
            s.push((key, id.clone()));
        }
        Ok(id)
    }
}

/// The first 12 hex digits of a hash, for messages.
fn short(sha: &str) -> &str {
    sha.get(..12).unwrap_or(sha)
}

/// Where two identities differ, key by key down to the leaves (at most 3, each value
/// shortened): "label_config differs: label_config.min_future_frames 10 in the shard, 30 in
/// the manifest".
fn differences(there: &serde_json::Value, here: &serde_json::Value) -> Vec<String> {
    fn leaves(path: &str, a: &serde_json::Value, b: &serde_json::Value, out: &mut Vec<String>) {
        match (a, b) {
            (serde_json::Value::Object(x), serde_json::Value::Object(y)) => {
                let keys: std::collections::BTreeSet<&String> = x.keys().chain(y.keys()).collect();
                for k in keys {
                    let null = serde_json::Value::Null;
                    let sub = if path.is_empty() { k.clone() } else { format!("{path}.{k}") };
                    leaves(&sub, x.get(k).unwrap_or(&null), y.get(k).unwrap_or(&null), out);
                }
            }
            _ if a != b => {
                let cut = |v: &serde_json::Value| {
                    let s = v.to_string();
                    if s.chars().count() > 40 { format!("{}…", s.chars().take(40).collect::<String>()) } else { s }
                };
                out.push(format!("{path} {} in the shard, {} in the manifest", cut(a), cut(b)));
            }
            _ => {}
        }
    }
    let (Some(a), Some(b)) = (there.as_object(), here.as_object()) else { return vec!["identity differs".into()] };
    let mut out = Vec::new();
    let keys: std::collections::BTreeSet<&String> = a.keys().chain(b.keys()).collect();
    for k in keys {
        let null = serde_json::Value::Null;
        let (x, y) = (a.get(k).unwrap_or(&null), b.get(k).unwrap_or(&null));
        if x != y {
            let mut leaf = Vec::new();
            leaves(k, x, y, &mut leaf);
            let shown: Vec<String> = leaf.iter().take(3).cloned().collect();
            let more = if leaf.len() > 3 { format!(", {} more", leaf.len() - 3) } else { String::new() };
            out.push(format!("{k} differs: {}{more}", shown.join(", ")));
        }
    }
    out
}

/// The `want` manifest of `dir`, which the command line named with `flag`; a directory without
/// one is a usage error saying which command makes it.
fn read_manifest<T: serde::de::DeserializeOwned>(dir: &Path, flag: &str, want: OutputKind) -> Result<T> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read(&path)
        .map_err(|e| Error::usage(format!("{flag} {}: no {MANIFEST} ({e}); is it a `{}` output?", dir.display(), want.made_by())))?;
    parse(&path, &text, want)
}

/// The `want` manifest of `dir` if there is one, else None.
fn read_existing_manifest<T: serde::de::DeserializeOwned>(dir: &Path, want: OutputKind) -> Result<Option<T>> {
    let path = dir.join(MANIFEST);
    match std::fs::read(&path) {
        Err(_) => Ok(None),
        Ok(text) => parse(&path, &text, want).map(Some),
    }
}

/// The kind of output `dir` holds, from its manifest.
pub fn output_kind(dir: &Path) -> Result<OutputKind> {
    let path = dir.join(MANIFEST);
    let text = std::fs::read(&path).map_err(|e| Error::io("read", &path, e))?;
    kind_of(&path, &text)
}

#[derive(Deserialize)]
struct KindOnly {
    kind: Option<OutputKind>,
}

fn kind_of(path: &Path, text: &[u8]) -> Result<OutputKind> {
    let k: KindOnly = serde_json::from_slice(text)
        .map_err(|e| Error::Data { path: Some(path.to_path_buf()), message: format!("unreadable manifest ({e})") })?;
    k.kind.ok_or_else(|| Error::Data {
        path: Some(path.to_path_buf()),
        message: "no `kind`: written by an older htkit; make this output again with this one".into(),
    })
}

/// A manifest of the `want` kind: another kind, an older htkit's, or one that is not JSON
/// gets an error naming the file.
fn parse<T: serde::de::DeserializeOwned>(path: &Path, text: &[u8], want: OutputKind) -> Result<T> {
    let kind = kind_of(path, text)?;
    if kind != want {
        return Err(Error::Data {
            path: Some(path.to_path_buf()),
            message: format!("a {} output (made by {}), expected one made by {}", kind_name(kind), kind.made_by(), want.made_by()),
        });
    }
    serde_json::from_slice(text).map_err(|e| Error::Data { path: Some(path.to_path_buf()), message: format!("unreadable manifest ({e})") })
}

fn kind_name(k: OutputKind) -> &'static str {
    match k {
        OutputKind::Scenes => "scene",
        OutputKind::Labels => "label",
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::timebase::Tick;

    fn scenes() -> SceneManifest {
        SceneManifest {
            kind: OutputKind::Scenes,
            htkit_version: "0.1.0".into(),
            schema: "htkit.scene/1".into(),
            data: DataInfo { dataset: DatasetKind::Argoverse1, time_base: TimeBase::new(20, 30, Tick::ByRank { nominal_seconds: 0.1 }) },
            split: "val".into(),
            input_dir: "/data/val".into(),
            config: {
                let mut c = crate::config::Config::default().preprocess_config();
                c.scene.roi_half_size = 100.0;
                c
            },
            maps: MapsIdentity::PerCity([("PIT".to_string(), None)].into()),
            lane_features_not_provided: vec![],
            lane_features_derived: Default::default(),
            map_rejections: vec![],
            inputs: 2,
            shard_plan: None,
            shards: vec![ShardEntry {
                file: "scenes-00000.parquet".into(),
                inputs: 2,
                files: vec!["1.in".into(), "2.in".into()],
                stamps: vec![],
            }],
            planning: None,
        }
    }

    #[test]
    fn a_manifest_round_trips_and_its_identity_leaves_out_the_shards() {
        let m = scenes();
        let text = serde_json::to_vec(&m).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&text).unwrap();
        assert_eq!(v["kind"], "scenes");
        assert_eq!(v["dataset"], DatasetKind::Argoverse1.name(), "the data info is flattened into the manifest");
        assert_eq!(v["time_base"]["history_steps"], 20);
        assert_eq!(parse::<SceneManifest>(Path::new("m.json"), &text, OutputKind::Scenes).unwrap(), m);
        let mut grown = m.clone();
        grown.shards.push(ShardEntry { file: "scenes-00001.parquet".into(), inputs: 1, files: vec!["3.in".into()], stamps: vec![] });
        assert_eq!(grown.identity_sha256(), m.identity_sha256());
        assert_eq!(grown.differs_from(&m), None);
        assert_eq!(grown.planned_inputs(["scenes-00001.parquet"]), 1);
        let mut other = m.clone();
        other.data.time_base.future_steps = 60;
        assert_eq!(other.differs_from(&m), Some("time_base"));
        assert_ne!(other.identity_sha256(), m.identity_sha256());
    }

    #[test]
    fn a_manifest_with_a_time_base_no_scene_can_have_is_refused_naming_it() {
        let dir = std::env::temp_dir().join(format!("htkit-manifest-tb-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let mut m = scenes();
        std::fs::write(dir.join(MANIFEST), serde_json::to_vec(&m).unwrap()).unwrap();
        assert_eq!(SceneManifest::read(&dir).unwrap(), m);
        m.data.time_base.history_steps = 0;
        std::fs::write(dir.join(MANIFEST), serde_json::to_vec(&m).unwrap()).unwrap();
        let e = SceneManifest::read(&dir).unwrap_err().to_string();
        assert!(e.contains("manifest.json") && e.contains("expected at least one history and one future step"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_input_stamp_is_one_string() {
        let s = InputStamp { input: "a b.in".into(), files: vec![(12, 1_700_000_000_000_000_001), (0, 0)] };
        let v = serde_json::to_value(&s).unwrap();
        assert_eq!(v, "a b.in 12:1700000000000000001 0:0");
        assert_eq!(serde_json::from_value::<InputStamp>(v).unwrap(), s);
        assert!(serde_json::from_value::<InputStamp>(serde_json::json!("x")).is_err());
    }

    #[test]
    fn a_shard_of_another_run_is_named_with_what_differs() {
        let here = scenes().run_identity();
        let mut other = scenes();
        other.config.scene.roi_half_size = 60.0;
        let there = serde_json::to_value(other.run_identity()).unwrap();
        let shard = Path::new("out/scenes-00003.parquet");
        assert!(here.check_report(Some(&serde_json::to_value(&here).unwrap()), shard).is_ok());
        let e = here.check_report(Some(&there), shard).unwrap_err().to_string();
        assert!(e.starts_with("out/scenes-00003.parquet: written by another run (config differs: config.scene.roi_half_size 60.0 in the shard, 100.0 in the manifest)"), "{e}");
        assert!(e.contains(&other.identity_sha256()[..12]) && e.contains(&here.sha256[..12]) && e.contains("htkit preprocess"), "{e}");
        let e = here.check_report(None, shard).unwrap_err().to_string();
        assert!(e.contains("records no run identity") && e.contains("older htkit"), "{e}");
        let e = here.check_metadata(Some(&other.identity_sha256()), shard).unwrap_err().to_string();
        assert!(e.contains("written by another run (its Parquet metadata says so"), "{e}");
        assert!(here.check_metadata(Some(&here.sha256), shard).is_ok());
    }

    #[test]
    fn another_kind_or_an_older_manifest_is_named() {
        let text = serde_json::to_vec(&scenes()).unwrap();
        let err = parse::<LabelManifest>(Path::new("x/manifest.json"), &text, OutputKind::Labels).unwrap_err().to_string();
        assert!(err.contains("x/manifest.json") && err.contains("a scene output (made by htkit preprocess)"), "{err}");
        let err = parse::<SceneManifest>(Path::new("m.json"), br#"{"schema": "htkit.scene/1"}"#, OutputKind::Scenes).unwrap_err();
        assert!(err.to_string().contains("written by an older htkit"), "{err}");
    }
}
