//! Scoring predictions that are already written (`--predictions`): htkit's own predictions
//! format, its ground truth in the file or in `--scenes`; or a challenge submission, checked
//! against the scene shards of its scenarios (every defect named, nothing scored if there is
//! one), converted to the scene frame and scored as `--model` is scored (docs/reference.md
//! §5.3, every track with its scenario's probabilities).

use std::collections::HashMap;
use std::path::Path;
use std::time::Instant;

use super::models::CHALLENGE_TRUTH_COLUMNS;
use super::report::{self, Report, manifest_hash, prepare_out};
use super::request::{ChallengeAgents, ReportTarget};
use crate::config::EvalConfig;
use crate::dataset::ChallengeFormat;
use crate::dataset::motion_submission::ScenarioPredictions;
use crate::error::{Context, Error, Result};
use crate::eval::metrics::{WorldActor, score_trajectory, score_world, world_probabilities};
use crate::eval::motion_metrics::PredictionGroup;
use crate::eval::motion_scoring::{self, ChallengeAcc};
use crate::eval::scoring::{AgentRow, AgentSelection, RunAcc};
use crate::scene::Scene;
use crate::shard::eval_report::{FileConfig, ModelRecord, PredictionsData, SubmissionData};
use crate::shard::manifest::SceneManifest;
use crate::shard::motion_submission as motion;
use crate::shard::predictions::{PredictedAgent, PredictionsFile};
use crate::shard::reader::{DECODE_BATCH_ROWS, stream_shard};
use crate::shard::scenes::{EVAL_INPUT_COLUMNS, batch_to_scenes, read_scenes};
use crate::shard::submission::{self, Expected, ScenarioForecast, TrackForecast};
use crate::util::hash::sha256_file;

/// The ground truth of `--scenes` by (scene id, agent index): track id, future positions, and
/// whether the future is complete.
type KnownFutures = HashMap<(String, usize), (String, Vec<[f32; 2]>, bool)>;

/// A file of htkit predictions scored: every row against its `gt_future` or, with `scenes`,
/// against the scene's (every (scene, agent) must be one of theirs).
pub(super) fn score_predictions(path: &Path, scenes: Option<&Path>, target: &ReportTarget, threads: usize, cfg: &EvalConfig) -> Result<()> {
    let start = Instant::now();
    prepare_out(&target.dir)?;
    let file = PredictionsFile::open(path)?;
    if !file.has_gt_future() && scenes.is_none() {
        return Err(file.error("no gt_future column: give --scenes for the ground truth".into()));
    }
    // With --scenes, the horizon is their time base's; without, the length of the first row's gt_future.
    let known = scenes.map(known_futures).transpose()?;
    let (horizon, horizon_source) = match &known {
        Some((_, h)) => (*h, "the future steps of --scenes"),
        None => (file.first_gt_future_len()?.unwrap_or(0), "the length of the file's first gt_future"),
    };
    let (mut rows, mut partial) = (Vec::new(), 0u64);
    let predicted = file.rows(horizon, horizon_source)?;
    for p in &predicted {
        let unknown = || file.error(format!("row {}: scene {} agent {} is not in --scenes", p.row, p.scene_id, p.agent_index));
        let known = match &known {
            Some((k, _)) => Some(k.get(&(p.scene_id.clone(), p.agent_index)).ok_or_else(unknown)?),
            None => None,
        };
        let (track, future, full) = match &p.gt_future {
            Some(f) => (known.map(|k| k.0.clone()).unwrap_or_default(), f.clone(), true),
            None => known.cloned().ok_or_else(unknown)?,
        };
        if !full {
            partial += 1;
            continue;
        }
        let score = score_trajectory(&p.modes, &p.probabilities, &future, cfg.top_k, cfg.miss_threshold);
        rows.push(AgentRow {
            scene_id: p.scene_id.clone(),
            agent_index: p.agent_index,
            track_id: track,
            run: 0,
            score,
            true_class: None,
            predicted_class: None,
        });
    }
    let challenge = scenes.map(|dir| predictions_challenge(dir, &predicted)).transpose()?.flatten();
    let acc = RunAcc { rows, partial, scenes: 0, challenge, ..RunAcc::default() };
    let config = FileConfig { agents: "as given".into(), threads, miss_threshold_m: cfg.miss_threshold, top_k: cfg.top_k };
    let data = PredictionsData {
        predictions: path.display().to_string(),
        predictions_sha256: sha256_file(path).ok(),
        scenes: scenes.map(|d| d.display().to_string()),
        scenes_manifest_sha256: scenes.and_then(manifest_hash),
    };
    let shown = scenes.map_or("predictions".to_string(), |d| d.display().to_string());
    let header = format!("Agents scored: as given in the file (`--predictions`); data: {shown}.");
    let file_report = FileReport { path, start, header: &header, format: None };
    write_file_report(target, cfg, &file_report, &acc, config, &data)
}

/// The challenge metrics of htkit predictions against the scenes of `dir`, where their time
/// base is the challenge's (WOMD; None elsewhere): every predicted agent with an observed
/// future is an object to predict, its modes and probabilities as `--model` would give them
/// ([`motion_scoring::modes_group`]), every agent of its scene the ground truth.
fn predictions_challenge(dir: &Path, predicted: &[PredictedAgent]) -> Result<Option<ChallengeAcc>> {
    let manifest = SceneManifest::read(dir)?;
    let Some(config) = motion_scoring::config_for(&manifest.data.time_base).filter(|_| manifest.data.dataset.has_scene_details()) else {
        return Ok(None);
    };
    let mut by_scene: HashMap<&str, Vec<&PredictedAgent>> = HashMap::new();
    for p in predicted {
        by_scene.entry(p.scene_id.as_str()).or_default().push(p);
    }
    let mut acc = ChallengeAcc { config: config.clone(), stats: Default::default() };
    for_each_scene(dir, &manifest, &challenge_columns(), |s| {
        let Some(list) = by_scene.get(s.scene_id.as_str()) else { return Ok(()) };
        let (targets, groups): (Vec<usize>, Vec<PredictionGroup>) = list
            .iter()
            .filter(|p| s.agents.get(p.agent_index).is_some_and(|a| a.future_valid.iter().any(|&v| v)))
            .map(|p| (p.agent_index, motion_scoring::modes_group(&config, &s, &p.modes, &p.probabilities, p.agent_index)))
            .unzip();
        let stats = motion_scoring::groups_stats(&config, &s, &targets, &groups)
            .map_err(|e| Error::scene(&s.scene_id, format!("challenge metrics: {e}")))?;
        acc.merge(&ChallengeAcc { config: config.clone(), stats });
        Ok(())
    })?;
    Ok(Some(acc))
}

/// Every agent's future in the preprocess output `dir`, and its future steps.
fn known_futures(dir: &Path) -> Result<(KnownFutures, usize)> {
    let manifest = SceneManifest::read(dir)?;
    let mut futures: KnownFutures = HashMap::new();
    for f in manifest.files() {
        for s in read_scenes(dir, &f, &manifest.data.time_base)? {
            for (i, a) in s.agents.iter().enumerate() {
                futures.insert((s.scene_id.clone(), i), (a.track_id.clone(), a.future.to_vec(), a.future_valid.iter().all(|&v| v)));
            }
        }
    }
    Ok((futures, manifest.data.time_base.future_steps))
}

/// A scored file's report: the file (the run is named after it), when scoring began, the
/// report's first line and, for a submission, its format.
struct FileReport<'a> {
    path: &'a Path,
    start: Instant,
    header: &'a str,
    format: Option<&'static str>,
}

/// The report of a scored file: one run named after the file.
fn write_file_report<D: serde::Serialize>(
    target: &ReportTarget,
    cfg: &EvalConfig,
    file: &FileReport,
    acc: &RunAcc,
    config: FileConfig,
    data: &D,
) -> Result<()> {
    let seconds = file.start.elapsed().as_secs_f64();
    if !target.quiet && acc.rows.is_empty() && acc.partial > 0 {
        eprintln!(
            "eval: nothing scored: none of the {} agents to score has a full future (a test split?); the file was checked, its report has no figures",
            acc.partial
        );
    }
    let name = file.path.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    let results = vec![acc.result(&name, None, seconds, 1)];
    let rows: Vec<&AgentRow> = acc.rows.iter().collect();
    let models = [ModelRecord::Predictions { name, predictions: true, format: file.format.map(str::to_string) }];
    let report = Report { header: file.header, eval_config: cfg, results: &results, rows: &rows, config, data, models: &models };
    report::write_report(target, &report)
}

/// A track's modes, each a trajectory in the scene frame.
type Modes = Vec<Vec<[f32; 2]>>;

/// A scene as a submission is scored against it: its frame and the required tracks (scene
/// order) with their futures.
struct SubmissionTruth {
    expected: Expected,
    frame: crate::util::geometry::SceneFrame,
    /// (agent index, future, whether all of it is observed) of each required track.
    agents: Vec<(usize, Vec<[f32; 2]>, bool)>,
}

/// A challenge submission scored against the scenes of `scenes`: checked first (every defect
/// named, nothing scored if there is one).
pub(super) fn score_submission(
    path: &Path,
    scenes: &Path,
    agents: ChallengeAgents,
    target: &ReportTarget,
    threads: usize,
    cfg: &EvalConfig,
) -> Result<()> {
    let start = Instant::now();
    let arg = format!("--predictions {}", path.display());
    prepare_out(&target.dir)?;
    let manifest = SceneManifest::read(scenes)?;
    let (dataset, horizon) = (manifest.data.dataset, manifest.data.time_base.future_steps);
    if dataset.challenge().map(|c| c.format) != Some(crate::dataset::ChallengeFormat::Av2Parquet) {
        return Err(Error::usage(format!("{arg} is an AV2 challenge submission; --scenes {} are {dataset} shards", scenes.display())));
    }
    let truths = submission_truths(scenes, &manifest, agents.selection())?;
    let forecasts = checked_submission(path, &arg, &truths, horizon)?;
    let (acc, not_required) = score_forecasts(&truths, &forecasts, cfg, agents.selection());
    let agents = agents.selection();
    let config = FileConfig { agents: agents.name().into(), threads, miss_threshold_m: cfg.miss_threshold, top_k: cfg.top_k };
    let data = submission_data(path, AV2_FORMAT, forecasts.len(), not_required, scenes, &manifest);
    if !target.quiet && not_required > 0 {
        eprintln!("eval: {not_required} forecast tracks of the submission are not selected by --agents {} and not scored", agents.name());
    }
    let header = format!("Agents scored: {} (`--agents {}`); data: {}.", agents.describe(), agents.name(), scenes.display());
    let file_report = FileReport { path, start, header: &header, format: Some(AV2_FORMAT) };
    write_file_report(target, cfg, &file_report, &acc, config, &data)
}

/// The columns the challenge metrics read: the eval inputs and the truth's details.
fn challenge_columns() -> Vec<&'static str> {
    EVAL_INPUT_COLUMNS.iter().chain(&CHALLENGE_TRUTH_COLUMNS).copied().collect()
}

/// The scenes of `dir` (a preprocess output) with `columns`, shard by shard in manifest order.
fn for_each_scene(dir: &Path, manifest: &SceneManifest, columns: &[&str], mut f: impl FnMut(Scene) -> Result<()>) -> Result<()> {
    for file in manifest.files() {
        for b in stream_shard(dir, &file, DECODE_BATCH_ROWS, Some(columns))? {
            for s in batch_to_scenes(&b?, &manifest.data.time_base).in_file(&dir.join(&file))? {
                f(s)?;
            }
        }
    }
    Ok(())
}

/// A WOMD motion-prediction challenge submission scored against the scenes of `scenes`:
/// checked first (every defect named, nothing scored if there is one), then each scene's
/// tracks to predict with an observed future scored by the challenge's metrics, exactly as
/// `--model` scores them. The shards are read twice (the tracks to expect, then the truth), so
/// that only the submission is held in memory.
pub(super) fn score_motion_submission(
    path: &Path,
    scenes: &Path,
    agents: ChallengeAgents,
    target: &ReportTarget,
    threads: usize,
    cfg: &EvalConfig,
) -> Result<()> {
    let start = Instant::now();
    let arg = format!("--predictions {}", path.display());
    prepare_out(&target.dir)?;
    let manifest = SceneManifest::read(scenes)?;
    let dataset = manifest.data.dataset;
    let config = motion_scoring::config_for(&manifest.data.time_base)
        .filter(|_| dataset.challenge().map(|c| c.format) == Some(ChallengeFormat::MotionProto))
        .ok_or_else(|| {
            Error::usage(format!(
                "{arg} is a WOMD motion-prediction challenge submission; --scenes {} are {dataset} shards",
                scenes.display()
            ))
        })?;
    let selection = agents.selection();
    let members = motion::read(path)?;
    let columns = challenge_columns();
    let mut expected = Vec::new();
    for_each_scene(scenes, &manifest, &columns, |s| {
        expected.push(motion::expected(&s, |a| selection.selects(&s, a))?);
        Ok(())
    })?;
    refuse_defects(&arg, &motion::check(&members, &expected, config.prediction_steps()))?;
    let by_id: HashMap<&str, &ScenarioPredictions> =
        members.iter().flat_map(|m| &m.submission.scenarios).filter_map(|s| Some((s.scenario_id.as_deref()?, s))).collect();
    let mut acc = RunAcc { challenge: Some(ChallengeAcc { config: config.clone(), stats: Default::default() }), ..RunAcc::default() };
    let mut without_future = 0u64;
    for_each_scene(scenes, &manifest, &columns, |s| {
        let index_of: HashMap<i32, usize> = (0..s.agents.len())
            .filter(|&a| selection.selects(&s, a) && s.agents[a].future_valid.iter().any(|&v| v))
            .filter_map(|a| Some((s.agents[a].track_id.parse::<i32>().ok()?, a)))
            .collect();
        without_future += (0..s.agents.len()).filter(|&a| selection.selects(&s, a)).count() as u64 - index_of.len() as u64;
        let (targets, groups): (Vec<usize>, Vec<PredictionGroup>) =
            by_id.get(s.sequence_id.as_str()).map(|f| motion::prediction_groups(f, &index_of)).unwrap_or_default().into_iter().unzip();
        let stats = motion_scoring::groups_stats(&config, &s, &targets, &groups)
            .map_err(|e| Error::scene(&s.scene_id, format!("challenge metrics: {e}")))?;
        acc.merge(RunAcc { challenge: Some(ChallengeAcc { config: config.clone(), stats }), scenes: 1, ..RunAcc::default() });
        Ok(())
    })?;
    if !target.quiet && without_future > 0 {
        eprintln!("eval: {without_future} tracks to predict have no observed future and are not scored (a test split has none)");
    }
    let config_record = FileConfig { agents: selection.name().into(), threads, miss_threshold_m: cfg.miss_threshold, top_k: cfg.top_k };
    let data = submission_data(path, MOTION_FORMAT, by_id.len(), 0, scenes, &manifest);
    let header = format!(
        "Agents scored: {} (`--agents {}`), by the motion-prediction challenge's metrics alone (a submission holds 16 points at 2 Hz, not the 80 steps the trajectory table reads); data: {}.",
        selection.describe_for(true),
        selection.name(),
        scenes.display()
    );
    let file_report = FileReport { path, start, header: &header, format: Some(MOTION_FORMAT) };
    write_file_report(target, cfg, &file_report, &acc, config_record, &data)
}

/// report.json's names of the submission formats.
const AV2_FORMAT: &str = "av2_submission";
const MOTION_FORMAT: &str = "womd_submission";

/// The forecasts of the submission `path` (`arg` on the command line), every defect against
/// the scenes `truths` refused.
fn checked_submission(path: &Path, arg: &str, truths: &[SubmissionTruth], horizon: usize) -> Result<Vec<ScenarioForecast>> {
    let expected: Vec<Expected> = truths.iter().map(|t| t.expected.clone()).collect();
    let (forecasts, mut defects) = submission::read(path)?;
    defects.extend(submission::check(&forecasts, &expected, horizon));
    refuse_defects(arg, &defects)?;
    Ok(forecasts)
}

/// A submission with defects (`arg` on the command line) is not scored: the error lists them.
fn refuse_defects(arg: &str, defects: &[submission::Defect]) -> Result<()> {
    if defects.is_empty() {
        return Ok(());
    }
    let defects = Error::data(format!("not scored: {}", submission::defects_message(defects)));
    Err(Error::Context { context: arg.to_string(), source: Box::new(defects) })
}

/// report.json's `data` of a scored submission: the file (hashed where it is one file, not a
/// directory of members), its format, what it held and the scenes it was scored against.
fn submission_data(
    path: &Path,
    format: &str,
    scenarios: usize,
    tracks_not_scored: usize,
    scenes: &Path,
    manifest: &SceneManifest,
) -> SubmissionData {
    SubmissionData {
        predictions: path.display().to_string(),
        predictions_format: format.into(),
        predictions_sha256: if path.is_file() { sha256_file(path).ok() } else { None },
        scenarios,
        tracks_not_scored,
        dataset: manifest.data.dataset,
        time_base: manifest.data.time_base,
        scenes: scenes.display().to_string(),
        scenes_manifest_sha256: manifest_hash(scenes),
        scenes_identity_sha256: manifest.identity_sha256(),
    }
}

/// Every required track of every scene scored against its forecast, in scene order, with its
/// scenario's probabilities; and how many forecast tracks were not required. With `--agents
/// scored`, each scenario's worlds too, as `--model` scores them ([`score_scene`]): world k is
/// the k-th mode of its tracks with a full future, its probability the scenario's k-th.
///
/// [`score_scene`]: crate::eval::scoring::score_scene
fn score_forecasts(
    truths: &[SubmissionTruth],
    forecasts: &[ScenarioForecast],
    cfg: &EvalConfig,
    agents: AgentSelection,
) -> (RunAcc, usize) {
    let by_id: HashMap<&str, &ScenarioForecast> = forecasts.iter().map(|f| (f.scenario_id.as_str(), f)).collect();
    let (mut rows, mut partial, mut not_required) = (Vec::new(), 0u64, 0usize);
    let mut worlds = Vec::new();
    for t in truths {
        let f = by_id[t.expected.scenario_id.as_str()];
        let tracks: HashMap<&str, &TrackForecast> = f.tracks.iter().map(|x| (x.track_id.as_str(), x)).collect();
        not_required += f.tracks.len() - t.expected.required.len();
        let probabilities: Vec<f32> = f.probabilities.iter().map(|&p| p as f32).collect();
        // (modes, ground truth) of each track with a full future, for the scenario's worlds.
        let mut world_actors: Vec<(Modes, &[[f32; 2]])> = Vec::new();
        for ((a, future, full), track_id) in t.agents.iter().zip(&t.expected.required) {
            if !full {
                partial += 1;
                continue;
            }
            let to_scene = |p: &[f64; 2]| {
                let q = t.frame.to_scene(*p);
                [q[0] as f32, q[1] as f32]
            };
            let modes: Vec<Vec<[f32; 2]>> = tracks[track_id.as_str()].modes.iter().map(|m| m.iter().map(to_scene).collect()).collect();
            let score = score_trajectory(&modes, &probabilities, future, cfg.top_k, cfg.miss_threshold);
            if agents == AgentSelection::Scored {
                world_actors.push((modes, future.as_slice()));
            }
            let scene_id = t.expected.scene_id.clone();
            rows.push(AgentRow {
                scene_id,
                agent_index: *a,
                track_id: track_id.clone(),
                run: 0,
                score,
                true_class: None,
                predicted_class: None,
            });
        }
        if !world_actors.is_empty() {
            let actors: Vec<WorldActor> = world_actors.iter().map(|(m, gt)| (m.as_slice(), *gt)).collect();
            let probs: Vec<&[f32]> = vec![probabilities.as_slice(); actors.len()];
            worlds.extend(score_world(&actors, &world_probabilities(&probs), cfg.top_k, cfg.miss_threshold));
        }
    }
    (RunAcc { rows, partial, worlds, scenes: truths.len(), ..RunAcc::default() }, not_required)
}

/// Every scene of the preprocess output `dir`, in shard order, reduced to what scoring a
/// submission needs.
fn submission_truths(dir: &Path, manifest: &SceneManifest, agents: AgentSelection) -> Result<Vec<SubmissionTruth>> {
    let mut out = Vec::new();
    for_each_scene(dir, manifest, EVAL_INPUT_COLUMNS, |s| {
        let expected = submission::expected(&s, |a| agents.selects(&s, a));
        let agents = (0..s.agents.len())
            .filter(|&a| a == 0 || agents.selects(&s, a))
            .map(|a| (a, s.agents[a].future.clone(), s.agents[a].future_valid.iter().all(|&v| v)))
            .collect();
        out.push(SubmissionTruth { expected, frame: s.frame, agents });
        Ok(())
    })?;
    Ok(out)
}
