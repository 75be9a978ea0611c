//! Motion-prediction challenge submissions (WOMD, docs/reference.md §7.7): the `.tar.gz` the
//! challenge server takes, written by `htkit eval --model … --agents target --submission
//! <file.tar.gz>` and read back by `htkit eval --predictions <file>`.
//!
//! The archive holds one or more members, each a `MotionChallengeSubmission` message
//! ([`crate::dataset::motion_submission`]) with the same header fields and up to
//! [`SCENARIOS_PER_MEMBER`] scenarios (in scenario id order): per track to predict (by object
//! id) up to 6 scored trajectories of 16 world-frame points at 0.5 … 8 s and a confidence.
//! The archive is deterministic: members named `submission.binproto-00000-of-0000N`, mode
//! 0644, time 0. A read takes such an archive, a bare message file, or a directory of
//! message files (an unpacked archive); macOS metadata members (`._*`) are skipped.
//!
//! The same checks ([`check`]) run before a file is written and before one is scored, and
//! every defect names its scenario and track.

use std::collections::{HashMap, HashSet};
use std::io::{Read, Write};
use std::path::Path;

use flate2::Compression;
use flate2::read::MultiGzDecoder;
use flate2::write::GzEncoder;

use super::submission::{Defect, defects_message, is_world_point, not_a_point, point};
use crate::config::SubmissionHeader;
use crate::dataset::motion_submission::{
    self as message, INTERACTION_PREDICTION, MOTION_PREDICTION, MotionSubmission, ObjectForecast, PredictionSet, ScenarioPredictions,
    ScoredPath,
};
use crate::error::{Context, Error, Result};
use crate::eval::motion_metrics::{JointTrajectories, MetricsConfig, PredictionGroup, Trajectory};
use crate::eval::motion_scoring::agent_group;
use crate::predict::Prediction;
use crate::scene::Scene;

/// The challenge's limit on trajectories per object.
pub const MAX_TRAJECTORIES: usize = 6;

/// Scenarios per archive member (the validation split's 44,097 make 45 members of ~3 MB).
pub const SCENARIOS_PER_MEMBER: usize = 1000;

/// The members' names: `submission.binproto-<i>-of-<n>`, five digits each.
pub const MEMBER_STEM: &str = "submission.binproto";

/// The first bytes of a gzip stream.
const GZIP_MAGIC: [u8; 2] = [0x1f, 0x8b];

/// What a submission must hold for one scene: its tracks to predict (`required`, object ids,
/// scene order) and the scene's other tracks (`others`).
pub type Expected = super::submission::Expected<i32>;

fn defect(scenario: &str, track: Option<i32>, what: String) -> Defect {
    Defect { scenario_id: scenario.to_string(), track_id: track.map(|t| t.to_string()), what }
}

/// One member of a submission: its name in the archive (or its file) and its message.
#[derive(Debug, Clone, PartialEq)]
pub struct Member {
    pub name: String,
    pub submission: MotionSubmission,
}

/// The object id of a scene's track: WOMD's track ids are int32.
fn object_id(scene: &Scene, track_id: &str) -> Result<i32> {
    track_id.parse::<i32>().map_err(|_| {
        Error::scene(&scene.scene_id, format!("track id `{track_id}` is not an object id (an int32): not a motion-challenge scene"))
    })
}

/// The tracks of `scene` a submission forecasts: `selected[a]` for each agent.
pub fn expected(scene: &Scene, selected: impl Fn(usize) -> bool) -> Result<Expected> {
    let (mut required, mut others) = (Vec::new(), Vec::new());
    for (a, agent) in scene.agents.iter().enumerate() {
        let id = object_id(scene, &agent.track_id)?;
        if selected(a) { required.push(id) } else { others.push(id) }
    }
    Ok(Expected { scenario_id: scene.sequence_id.clone(), scene_id: scene.scene_id.clone(), required, others })
}

/// A scene's predictions from a model's: per track of `expected.required`, its most probable
/// modes (at most 6, most probable first, the model's probabilities as confidences), each
/// sampled at the 16 prediction steps in the world frame: the very points and confidences the
/// challenge metrics of `--model` score ([`agent_group`]).
pub fn scenario_predictions(config: &MetricsConfig, scene: &Scene, pred: &Prediction, expected: &Expected) -> ScenarioPredictions {
    let objects = scene
        .agents
        .iter()
        .enumerate()
        .filter_map(|(a, agent)| {
            let id = agent.track_id.parse::<i32>().ok().filter(|id| expected.required.contains(id))?;
            let group = agent_group(config, scene, pred, a);
            let trajectories = group
                .alternatives
                .iter()
                .map(|alt| {
                    let points = alt.trajectories.first().map(|t| t.points.as_slice()).unwrap_or_default();
                    ScoredPath {
                        confidence: Some(alt.confidence),
                        center_x: points.iter().map(|p| p[0]).collect(),
                        center_y: points.iter().map(|p| p[1]).collect(),
                    }
                })
                .collect();
            Some(ObjectForecast { object_id: Some(id), trajectories })
        })
        .collect();
    ScenarioPredictions { scenario_id: Some(scene.sequence_id.clone()), predictions: PredictionSet::Single(objects) }
}

/// The prediction groups of a scenario's entry (checked: [`check`]) for the metrics: per
/// object, its agent index in the scene (`index_of`) and its trajectories in order.
pub fn prediction_groups(s: &ScenarioPredictions, index_of: &HashMap<i32, usize>) -> Vec<(usize, PredictionGroup)> {
    let PredictionSet::Single(objects) = &s.predictions else { return Vec::new() };
    objects
        .iter()
        .filter_map(|o| {
            let a = *index_of.get(&o.object_id?)?;
            let alternatives = o
                .trajectories
                .iter()
                .map(|t| JointTrajectories {
                    confidence: t.confidence.unwrap_or(0.0),
                    trajectories: vec![Trajectory {
                        object_id: a as i64,
                        points: t.center_x.iter().zip(&t.center_y).map(|(&x, &y)| [x, y]).collect(),
                    }],
                })
                .collect();
            Some((a, PredictionGroup { alternatives }))
        })
        .collect()
}

/// What the header lacks for the challenge: the account and the method's name, authors and
/// affiliation, the three "uses" answers, and the model size as an integer and a suffix
/// (K, M, B, T); the names of the public models where pre-training used some.
pub fn header_defects(h: &SubmissionHeader) -> Vec<String> {
    let mut out = Vec::new();
    let blank = |v: &Option<String>| v.as_deref().is_none_or(|s| s.trim().is_empty());
    for (name, v) in [("account_name", &h.account_name), ("unique_method_name", &h.unique_method_name), ("affiliation", &h.affiliation)] {
        if blank(v) {
            out.push(format!("{name} missing"));
        }
    }
    if h.authors.iter().all(|a| a.trim().is_empty()) {
        out.push("authors missing (at least one)".into());
    }
    for (name, v) in [
        ("uses_lidar_data", h.uses_lidar_data),
        ("uses_camera_data", h.uses_camera_data),
        ("uses_public_model_pretraining", h.uses_public_model_pretraining),
    ] {
        if v.is_none() {
            out.push(format!("{name} missing (true or false)"));
        }
    }
    if h.uses_public_model_pretraining == Some(true) && h.public_model_names.is_empty() {
        out.push("public_model_names missing: uses_public_model_pretraining is true".into());
    }
    match h.num_model_parameters.as_deref() {
        None => out.push("num_model_parameters missing (e.g. \"224K\")".into()),
        Some(n) if !is_parameter_count(n) => {
            out.push(format!("num_model_parameters is {n:?}: expected an integer and a suffix K, M, B or T, e.g. \"224K\""))
        }
        Some(_) => {}
    }
    out
}

/// An integer followed by one multiplier suffix: "224K", "65M".
fn is_parameter_count(s: &str) -> bool {
    let Some(digits) = s.strip_suffix(['K', 'M', 'B', 'T']) else { return false };
    !digits.is_empty() && digits.bytes().all(|b| b.is_ascii_digit())
}

/// Every defect of `members` against the scenes' `expected` tracks, `points` (16) points per
/// trajectory: a member of another challenge or with a header that lacks a field or differs
/// from the first member's; a scenario without id, given twice, missing, not in the scenes or
/// without single predictions (a joint prediction is the interaction challenge's); a track
/// without id, given twice, missing, not in the scene or not one to predict; no trajectories or
/// more than 6; a trajectory of another length or with a non-finite point or confidence.
pub fn check(members: &[Member], expected: &[Expected], points: usize) -> Vec<Defect> {
    let mut out = Vec::new();
    let header = |m: &Member, what: String| defect(&format!("(member {}, header)", m.name), None, what);
    if members.is_empty() {
        out.push(defect("(file)", None, "no submission member in it".into()));
    }
    for m in members {
        match m.submission.submission_type {
            Some(MOTION_PREDICTION) => {}
            Some(INTERACTION_PREDICTION) => out.push(header(
                m,
                "submission_type is INTERACTION_PREDICTION: an interaction-challenge file; htkit scores the motion-prediction challenge"
                    .into(),
            )),
            t => out.push(header(
                m,
                format!("submission_type is {}, expected MOTION_PREDICTION (1)", t.map_or("absent".into(), |t| t.to_string())),
            )),
        }
    }
    if let Some(first) = members.first() {
        out.extend(header_defects(&first.submission.header).into_iter().map(|d| header(first, d)));
        for m in &members[1..] {
            if m.submission.header != first.submission.header {
                out.push(header(m, format!("differs from member {}'s: every member carries the same header", first.name)));
            }
        }
    }
    let mut want: HashMap<&str, &Expected> = HashMap::new();
    for e in expected {
        if let Some(first) = want.insert(e.scenario_id.as_str(), e) {
            out.push(defect(&e.scenario_id, None, format!("two scenes have this scenario id ({} and {})", first.scene_id, e.scene_id)));
        }
    }
    let mut given: HashSet<&str> = HashSet::new();
    for m in members {
        for s in &m.submission.scenarios {
            let Some(id) = s.scenario_id.as_deref() else {
                out.push(defect(&format!("(member {})", m.name), None, "a scenario entry without its id".into()));
                continue;
            };
            if !given.insert(id) {
                out.push(defect(id, None, "given twice".into()));
                continue;
            }
            let Some(e) = want.get(id) else {
                out.push(defect(id, None, "not a scenario of the scenes".into()));
                continue;
            };
            check_scenario(id, e, &s.predictions, points, &mut out);
        }
    }
    for e in expected {
        if !given.contains(e.scenario_id.as_str()) {
            out.push(defect(&e.scenario_id, None, format!("missing (scene {})", e.scene_id)));
        }
    }
    out
}

fn check_scenario(id: &str, e: &Expected, predictions: &PredictionSet, points: usize, out: &mut Vec<Defect>) {
    let objects = match predictions {
        PredictionSet::Single(objects) => objects,
        PredictionSet::Joint(_) => {
            out.push(defect(id, None, "a joint prediction (the interaction challenge's), expected single_predictions".into()));
            return;
        }
        PredictionSet::Missing => {
            out.push(defect(id, None, "no single_predictions".into()));
            return;
        }
    };
    let mut tracks: HashSet<i32> = HashSet::new();
    for o in objects {
        let Some(t) = o.object_id else {
            out.push(defect(id, None, "a prediction without object_id".into()));
            continue;
        };
        if !tracks.insert(t) {
            out.push(defect(id, Some(t), "given twice".into()));
            continue;
        }
        if !e.required.contains(&t) {
            let what = if e.others.contains(&t) {
                format!("not a track to predict of scene {} (a track of the scene the challenge does not ask for)", e.scene_id)
            } else {
                format!("not a track of scene {}", e.scene_id)
            };
            out.push(defect(id, Some(t), what));
            continue;
        }
        let n = o.trajectories.len();
        if n == 0 {
            out.push(defect(id, Some(t), "no trajectories".into()));
        } else if n > MAX_TRAJECTORIES {
            out.push(defect(id, Some(t), format!("{n} trajectories, the challenge takes at most {MAX_TRAJECTORIES}")));
        }
        for (k, tr) in o.trajectories.iter().enumerate() {
            let (nx, ny) = (tr.center_x.len(), tr.center_y.len());
            if nx != points || ny != points {
                out.push(defect(id, Some(t), format!("trajectory {k}: {nx} x and {ny} y values, expected {points} each")));
            } else if let Some(i) = (0..points).find(|&i| !is_world_point(tr.center_x[i].into(), tr.center_y[i].into())) {
                out.push(defect(
                    id,
                    Some(t),
                    format!("trajectory {k}: point {i} is {}, {}", point(tr.center_x[i], tr.center_y[i]), not_a_point()),
                ));
            }
            if let Some(c) = tr.confidence.filter(|c| !c.is_finite()) {
                out.push(defect(id, Some(t), format!("trajectory {k}: confidence {c}, not finite")));
            }
        }
    }
    for &r in &e.required {
        if !tracks.contains(&r) {
            out.push(defect(id, Some(r), format!("missing (a track to predict of scene {})", e.scene_id)));
        }
    }
}

/// What a written submission holds.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Written {
    pub members: usize,
    pub scenarios: usize,
    pub tracks: usize,
    pub bytes: u64,
}

/// The members of a submission of `scenarios` (in the order given) under `header`.
pub fn members(header: &SubmissionHeader, scenarios: Vec<ScenarioPredictions>) -> Vec<Member> {
    let n = scenarios.len().div_ceil(SCENARIOS_PER_MEMBER).max(1);
    let mut chunks: Vec<Vec<ScenarioPredictions>> = Vec::with_capacity(n);
    let mut rest = scenarios.into_iter().peekable();
    while chunks.len() < n {
        chunks.push(rest.by_ref().take(SCENARIOS_PER_MEMBER).collect());
    }
    chunks
        .into_iter()
        .enumerate()
        .map(|(i, scenarios)| Member {
            name: format!("{MEMBER_STEM}-{i:05}-of-{n:05}"),
            submission: MotionSubmission { header: header.clone(), submission_type: Some(MOTION_PREDICTION), scenarios },
        })
        .collect()
}

/// Writes `members` to `path` after [`check`] against `expected`: refused (nothing written,
/// an earlier file at `path` left as it was) with every defect named; written as a `.tar.gz`
/// under `<path>.partial`, renamed into place when whole (a failed write leaves nothing).
pub fn write(path: &Path, members: &[Member], expected: &[Expected], points: usize) -> Result<Written> {
    let defects = check(members, expected, points);
    if !defects.is_empty() {
        return Err(Error::data(format!("refused, nothing written: {}", defects_message(&defects))));
    }
    let bytes = crate::util::fs::write_atomic_with(path, |tmp| write_archive(tmp, members))?;
    let scenarios = members.iter().map(|m| m.submission.scenarios.len()).sum();
    let tracks = members
        .iter()
        .flat_map(|m| &m.submission.scenarios)
        .map(|s| if let PredictionSet::Single(o) = &s.predictions { o.len() } else { 0 })
        .sum();
    Ok(Written { members: members.len(), scenarios, tracks, bytes })
}

/// The archive of `members` at `path`; its size in bytes.
fn write_archive(path: &Path, members: &[Member]) -> Result<u64> {
    let file = std::fs::File::create(path).map_err(|e| Error::io("create", path, e))?;
    let mut tar = tar::Builder::new(GzEncoder::new(std::io::BufWriter::new(file), Compression::default()));
    for m in members {
        let bytes = message::encode(&m.submission);
        let mut h = tar::Header::new_ustar();
        h.set_size(bytes.len() as u64);
        h.set_mode(0o644);
        h.set_mtime(0);
        h.set_entry_type(tar::EntryType::Regular);
        tar.append_data(&mut h, &m.name, bytes.as_slice()).map_err(|e| Error::io("write", path, e))?;
    }
    let gz = tar.into_inner().map_err(|e| Error::io("write", path, e))?;
    let mut buf = gz.finish().map_err(|e| Error::io("write", path, e))?;
    buf.flush().map_err(|e| Error::io("write", path, e))?;
    let file = buf.into_inner().map_err(|e| Error::io("write", path, e.into_error()))?;
    file.sync_all().map_err(|e| Error::io("write", path, e))?;
    std::fs::metadata(path).map(|m| m.len()).map_err(|e| Error::io("stat", path, e))
}

/// Whether the file or directory at `path` is read as a motion-challenge submission: a
/// directory, a gzip stream, or a file whose bytes decode as a submission message with at
/// least one scenario.
pub fn looks_like(path: &Path) -> bool {
    if path.is_dir() {
        return true;
    }
    let mut head = [0u8; 4];
    let Ok(mut f) = std::fs::File::open(path) else { return false };
    if f.read_exact(&mut head).is_err() || head == *b"PAR1" {
        return false;
    }
    if head.starts_with(&GZIP_MAGIC) {
        return true;
    }
    // A bare message: small enough to try (a Parquet file fails at its first bytes).
    std::fs::read(path).ok().and_then(|b| message::decode(&b).ok()).is_some_and(|m| !m.scenarios.is_empty())
}

/// The members of the submission at `path` (`arg` on the command line): a `.tar.gz` archive,
/// a bare message file, or a directory of message files (sorted by name). A member that is not
/// a message is an error naming it.
pub fn read(path: &Path) -> Result<Vec<Member>> {
    let arg = format!("--predictions {}", path.display());
    read_members(path).context(&arg)
}

fn read_members(path: &Path) -> Result<Vec<Member>> {
    let decode = |name: String, bytes: &[u8]| -> Result<Member> {
        let submission = message::decode(bytes).map_err(|e| Error::data(format!("member {name}: {e}")))?;
        Ok(Member { name, submission })
    };
    if path.is_dir() {
        let mut names = crate::util::fs::list_entry_names(path, |n, e| !n.starts_with('.') && e.path().is_file())?;
        names.sort();
        return names
            .into_iter()
            .map(|n| {
                let p = path.join(&n);
                let bytes = std::fs::read(&p).map_err(|e| Error::io("read", &p, e))?;
                decode(n, &bytes)
            })
            .collect();
    }
    let bytes = std::fs::read(path).map_err(|e| Error::io("read", path, e))?;
    if !bytes.starts_with(&GZIP_MAGIC) {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
        return Ok(vec![decode(name, &bytes)?]);
    }
    let mut archive = tar::Archive::new(MultiGzDecoder::new(bytes.as_slice()));
    let entries = archive.entries().map_err(|e| Error::data(format!("not a readable .tar.gz: {e}")))?;
    let mut out = Vec::new();
    for (i, entry) in entries.enumerate() {
        let mut entry = entry.map_err(|e| Error::data(format!("not a readable .tar.gz (entry {i}): {e}")))?;
        if !entry.header().entry_type().is_file() {
            continue;
        }
        let name = entry.path().map(|p| p.to_string_lossy().into_owned()).unwrap_or_else(|_| format!("entry {i}"));
        let base = name.rsplit('/').next().unwrap_or(&name);
        if base.starts_with("._") {
            continue;
        }
        let mut buf = Vec::new();
        entry.read_to_end(&mut buf).map_err(|e| Error::data(format!("member {name}: cannot be read: {e}")))?;
        out.push(decode(name, &buf)?);
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn header() -> SubmissionHeader {
        SubmissionHeader {
            account_name: Some("me@example.org".into()),
            unique_method_name: Some("cv".into()),
            authors: vec!["A. Author".into()],
            affiliation: Some("Lab".into()),
            uses_lidar_data: Some(false),
            uses_camera_data: Some(false),
            uses_public_model_pretraining: Some(false),
            num_model_parameters: Some("0K".into()),
            ..SubmissionHeader::default()
        }
    }

    fn path(x: f32, n: usize) -> ScoredPath {
        ScoredPath { confidence: Some(0.5), center_x: vec![x; n], center_y: vec![1.0; n] }
    }

    fn scenario(id: &str, objects: &[(i32, usize)]) -> ScenarioPredictions {
        let objects =
            objects.iter().map(|&(o, k)| ObjectForecast { object_id: Some(o), trajectories: vec![path(o as f32, 16); k] }).collect();
        ScenarioPredictions { scenario_id: Some(id.into()), predictions: PredictionSet::Single(objects) }
    }

    fn expected_of(id: &str, required: &[i32], others: &[i32]) -> Expected {
        Expected { scenario_id: id.into(), scene_id: format!("validation/{id}"), required: required.to_vec(), others: others.to_vec() }
    }

    fn temp(name: &str) -> std::path::PathBuf {
        let d = std::env::temp_dir().join(format!("htkit-motion-sub-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&d);
        std::fs::create_dir_all(&d).unwrap();
        d
    }

    #[test]
    fn members_split_by_scenarios_and_carry_one_header() {
        let scenarios: Vec<_> = (0..2 * SCENARIOS_PER_MEMBER + 1).map(|i| scenario(&format!("s{i:05}"), &[(1, 1)])).collect();
        let m = members(&header(), scenarios);
        assert_eq!(
            m.iter().map(|m| m.name.as_str()).collect::<Vec<_>>(),
            ["submission.binproto-00000-of-00003", "submission.binproto-00001-of-00003", "submission.binproto-00002-of-00003"]
        );
        assert_eq!(m.iter().map(|m| m.submission.scenarios.len()).collect::<Vec<_>>(), [1000, 1000, 1]);
        assert!(m.iter().all(|m| m.submission.header == header() && m.submission.submission_type == Some(MOTION_PREDICTION)));
        assert_eq!(members(&header(), Vec::new()).len(), 1, "a submission of no scenario is one empty member");
    }

    #[test]
    fn an_archive_reads_back_as_written_and_is_deterministic() {
        let d = temp("roundtrip");
        let m = members(&header(), vec![scenario("a", &[(3, 6), (9, 2)]), scenario("b", &[(4, 1)])]);
        let e = [expected_of("a", &[3, 9], &[5]), expected_of("b", &[4], &[])];
        let p = d.join("sub.tar.gz");
        let w = write(&p, &m, &e, 16).unwrap();
        assert_eq!((w.members, w.scenarios, w.tracks), (1, 2, 3));
        assert_eq!(w.bytes, std::fs::metadata(&p).unwrap().len());
        assert!(!crate::util::fs::partial_path(&p).exists());
        let back = read(&p).unwrap();
        assert_eq!(back, m);
        assert!(check(&back, &e, 16).is_empty());
        let first = std::fs::read(&p).unwrap();
        write(&p, &m, &e, 16).unwrap();
        assert_eq!(std::fs::read(&p).unwrap(), first, "the same members make the same bytes");
        // A bare message and a directory of them read the same.
        let bare = d.join("one.binproto");
        std::fs::write(&bare, message::encode(&m[0].submission)).unwrap();
        assert_eq!(read(&bare).unwrap()[0].submission, m[0].submission);
        assert!(looks_like(&p) && looks_like(&bare) && looks_like(&d));
        let unpacked = d.join("unpacked");
        std::fs::create_dir_all(&unpacked).unwrap();
        std::fs::write(unpacked.join(&m[0].name), message::encode(&m[0].submission)).unwrap();
        std::fs::write(unpacked.join(".DS_Store"), b"junk").unwrap();
        assert_eq!(read(&unpacked).unwrap(), m);
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn every_defect_is_named_by_scenario_and_track() {
        let e = [expected_of("a", &[1, 2], &[7]), expected_of("b", &[3], &[]), expected_of("c", &[4], &[])];
        let mut bad = vec![
            scenario("a", &[(1, 7), (7, 1), (8, 1), (1, 1)]),
            scenario("b", &[(3, 0)]),
            scenario("z", &[(1, 1)]),
            ScenarioPredictions { scenario_id: Some("c".into()), predictions: PredictionSet::Joint(2) },
            scenario("b", &[(3, 1)]),
        ];
        if let PredictionSet::Single(o) = &mut bad[0].predictions {
            o[0].trajectories[2].center_x.pop();
            o[0].trajectories[3].center_y[5] = f32::NAN;
            o[0].trajectories[4].confidence = Some(f32::INFINITY);
            o[0].trajectories[5].center_x[0] = 1e30; // finite, but no position
        }
        let mut h = header();
        h.account_name = None;
        h.num_model_parameters = Some("1.5M".into());
        let mut m = members(&h, bad);
        m.push(Member {
            name: "second".into(),
            submission: MotionSubmission { header: header(), submission_type: Some(INTERACTION_PREDICTION), scenarios: Vec::new() },
        });
        let got: Vec<String> = check(&m, &e, 16).iter().map(|d| d.to_string()).collect();
        let want = [
            "scenario (member second, header): submission_type is INTERACTION_PREDICTION: an interaction-challenge file; htkit scores the motion-prediction challenge",
            "scenario (member submission.binproto-00000-of-00001, header): account_name missing",
            "scenario (member submission.binproto-00000-of-00001, header): num_model_parameters is \"1.5M\": expected an integer and a suffix K, M, B or T, e.g. \"224K\"",
            "scenario (member second, header): differs from member submission.binproto-00000-of-00001's: every member carries the same header",
            "scenario a, track 1: 7 trajectories, the challenge takes at most 6",
            "scenario a, track 1: trajectory 2: 15 x and 16 y values, expected 16 each",
            "scenario a, track 1: trajectory 3: point 5 is (1, NaN), not a finite position within ±3e7 m",
            "scenario a, track 1: trajectory 4: confidence inf, not finite",
            "scenario a, track 1: trajectory 5: point 0 is (1e30, 1), not a finite position within ±3e7 m",
            "scenario a, track 7: not a track to predict of scene validation/a (a track of the scene the challenge does not ask for)",
            "scenario a, track 8: not a track of scene validation/a",
            "scenario a, track 1: given twice",
            "scenario a, track 2: missing (a track to predict of scene validation/a)",
            "scenario b, track 3: no trajectories",
            "scenario z: not a scenario of the scenes",
            "scenario c: a joint prediction (the interaction challenge's), expected single_predictions",
            "scenario b: given twice",
        ];
        assert_eq!(got, want);
        let missing = check(&members(&header(), vec![scenario("a", &[(1, 1), (2, 1)])]), &e, 16);
        let missing: Vec<String> = missing.iter().map(|d| d.to_string()).collect();
        assert_eq!(missing, ["scenario b: missing (scene validation/b)", "scenario c: missing (scene validation/c)"]);
    }

    #[test]
    fn a_header_needs_what_the_challenge_requires() {
        assert!(header_defects(&header()).is_empty());
        let all = header_defects(&SubmissionHeader::default());
        assert_eq!(
            all,
            [
                "account_name missing",
                "unique_method_name missing",
                "affiliation missing",
                "authors missing (at least one)",
                "uses_lidar_data missing (true or false)",
                "uses_camera_data missing (true or false)",
                "uses_public_model_pretraining missing (true or false)",
                "num_model_parameters missing (e.g. \"224K\")",
            ]
        );
        let h = SubmissionHeader { uses_public_model_pretraining: Some(true), ..header() };
        assert_eq!(header_defects(&h), ["public_model_names missing: uses_public_model_pretraining is true"]);
        for (n, ok) in
            [("224K", true), ("65M", true), ("1B", true), ("0K", true), ("K", false), ("224", false), ("2.5M", false), ("12k", false)]
        {
            assert_eq!(is_parameter_count(n), ok, "{n}");
        }
    }

    #[test]
    fn a_refused_write_leaves_the_old_file_and_a_failed_one_nothing() {
        let d = temp("refused");
        let p = d.join("sub.tar.gz");
        std::fs::write(&p, b"old").unwrap();
        let e = [expected_of("a", &[1], &[])];
        let err = write(&p, &members(&header(), vec![scenario("a", &[(1, 7)])]), &e, 16).unwrap_err().to_string();
        assert!(err.contains("refused, nothing written: 1 defect") && err.contains("7 trajectories"), "{err}");
        assert_eq!(std::fs::read(&p).unwrap(), b"old");
        // The target a directory: the rename fails, the partial file is removed.
        let dir_target = d.join("is_a_dir");
        std::fs::create_dir_all(dir_target.join("x")).unwrap();
        assert!(write(&dir_target, &members(&header(), vec![scenario("a", &[(1, 1)])]), &e, 16).is_err());
        assert!(!crate::util::fs::partial_path(&dir_target).exists());
        let _ = std::fs::remove_dir_all(&d);
    }

    #[test]
    fn unreadable_members_are_named() {
        let d = temp("unreadable");
        let p = d.join("bad.tar.gz");
        let file = std::fs::File::create(&p).unwrap();
        let mut tar = tar::Builder::new(GzEncoder::new(file, Compression::default()));
        for (name, bytes) in [("._submission", b"AppleDouble".as_slice()), ("sub/part-1", b"\xff\xff\xff".as_slice())] {
            let mut h = tar::Header::new_ustar();
            h.set_size(bytes.len() as u64);
            h.set_entry_type(tar::EntryType::Regular);
            tar.append_data(&mut h, name, bytes).unwrap();
        }
        tar.into_inner().unwrap().finish().unwrap();
        let err = read(&p).unwrap_err().to_string();
        assert!(err.contains("bad.tar.gz") && err.contains("member sub/part-1: not a MotionChallengeSubmission protocol buffer"), "{err}");
        std::fs::write(&p, [0x1f, 0x8b, 0, 1, 2]).unwrap();
        let err = read(&p).unwrap_err().to_string();
        assert!(err.contains("not a readable .tar.gz"), "{err}");
        let _ = std::fs::remove_dir_all(&d);
    }
}
