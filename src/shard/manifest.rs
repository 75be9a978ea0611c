//! The manifests of htkit's output directories (`manifest.json`) as types: what a scene
//! output (`htkit preprocess`) and a label output (`htkit label`) are, read once by every job
//! that uses them. The output kind is a field (`kind`), the identity of an output (what a later
//! run into the same directory, and every reader of it, must agree on) is computed here and
//! nowhere else.

use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

use crate::config::LabelConfig;
use crate::error::{Error, Result};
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
}

/// The data an output's shards hold: the dataset it was read from and its time base. Written
/// into every manifest and every shard's metadata, read from there by every later stage.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct DataInfo {
    /// The dataset's name (`argoverse1`).
    pub dataset: String,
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
    /// The `[scene]`, `[adjacency]` and `[output]` thresholds used.
    pub config: serde_json::Value,
    /// What the dataset reader says about its maps (Argoverse 1: file, SHA-256 and counts per
    /// city; Argoverse 2: a map per scenario, its SHA-256 in the shard reports).
    pub maps: serde_json::Value,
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
    /// The shard plan, in shard order.
    pub shards: Vec<ShardEntry>,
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

    /// The scene shard files, in shard order.
    pub fn files(&self) -> Vec<String> {
        self.shards.iter().map(|s| s.file.clone()).collect()
    }

    /// How many inputs are planned into the given shard files (a progress total).
    pub fn planned_inputs<'a>(&self, files: impl IntoIterator<Item = &'a str>) -> u64 {
        let files: std::collections::HashSet<&str> = files.into_iter().collect();
        self.shards.iter().filter(|s| files.contains(s.file.as_str())).map(|s| s.inputs as u64).sum()
    }

    /// The manifest of the preprocess output `dir` (`--scenes`).
    pub fn read(dir: &Path) -> Result<SceneManifest> {
        read_manifest(dir, "--scenes", OutputKind::Scenes)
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

    /// SHA-256 of what the labels are, whatever path named their scenes: the version, schema,
    /// data, the scenes' identity and the thresholds.
    pub fn identity_sha256(&self) -> String {
        let identity = serde_json::json!({
            "htkit_version": self.htkit_version,
            "schema": self.schema,
            "data": self.data,
            "scenes_identity_sha256": self.scenes_identity_sha256,
            "label_config": self.label_config,
        });
        crate::util::hash::sha256_hex(identity.to_string().as_bytes())
    }

    /// The manifest of the label output `dir`.
    pub fn read(dir: &Path) -> Result<LabelManifest> {
        read_manifest(dir, "--labels", OutputKind::Labels)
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
            data: DataInfo { dataset: "argoverse1".into(), time_base: TimeBase::new(20, 30, Tick::ByRank { nominal_seconds: 0.1 }) },
            split: "val".into(),
            input_dir: "/data/val".into(),
            config: serde_json::json!({"scene": {"roi_half_size": 100.0}}),
            maps: serde_json::json!({"PIT": null}),
            lane_features_not_provided: vec![],
            lane_features_derived: Default::default(),
            map_rejections: vec![],
            inputs: 2,
            shards: vec![ShardEntry { file: "scenes-00000.parquet".into(), inputs: 2, files: vec!["1.in".into(), "2.in".into()] }],
        }
    }

    #[test]
    fn a_manifest_round_trips_and_its_identity_leaves_out_the_shards() {
        let m = scenes();
        let text = serde_json::to_vec(&m).unwrap();
        let v: serde_json::Value = serde_json::from_slice(&text).unwrap();
        assert_eq!(v["kind"], "scenes");
        assert_eq!(v["dataset"], "argoverse1", "the data info is flattened into the manifest");
        assert_eq!(v["time_base"]["history_steps"], 20);
        assert_eq!(parse::<SceneManifest>(Path::new("m.json"), &text, OutputKind::Scenes).unwrap(), m);
        let mut grown = m.clone();
        grown.shards.push(ShardEntry { file: "scenes-00001.parquet".into(), inputs: 1, files: vec!["3.in".into()] });
        assert_eq!(grown.identity_sha256(), m.identity_sha256());
        assert_eq!(grown.differs_from(&m), None);
        assert_eq!(grown.planned_inputs(["scenes-00001.parquet"]), 1);
        let mut other = m.clone();
        other.data.time_base.future_steps = 60;
        assert_eq!(other.differs_from(&m), Some("time_base"));
        assert_ne!(other.identity_sha256(), m.identity_sha256());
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
