//! `--submission`: the challenge file of a model's clean run, in the format of the dataset's
//! challenge (AV2: docs/reference.md §6.3; WOMD: §7.7). The target is checked before anything
//! is scored ([`prepare`]), every scene's forecast recorded while run 0 scores it
//! ([`score_and_record`]), and the file checked and written atomically at the end ([`write`]).

use std::path::Path;
use std::sync::Mutex;

use super::request::ChallengeTarget;
use crate::dataset::motion_submission::ScenarioPredictions;
use crate::dataset::{ChallengeFormat, DatasetKind};
use crate::error::{Context, Error, Result};
use crate::eval::motion_scoring;
use crate::eval::scoring::{AgentSelection, RunAcc, RunSpec, score_scene};
use crate::label::AgentLabel;
use crate::predict::{LaneInput, ModelInput, Prediction, Predictor};
use crate::scene::Scene;
use crate::shard::manifest::SceneManifest;
use crate::shard::motion_submission as motion;
use crate::shard::submission::{self, Expected, ScenarioForecast};

/// One scene's forecast as run 0 made it, in the challenge's format: what the submission must
/// hold for the scene and the forecast (AV2: and the model's number of modes, more than 6 are
/// cut to 6).
pub(super) enum Recorded {
    Av2(Expected, ScenarioForecast, usize),
    Motion(motion::Expected, ScenarioPredictions),
}

/// Where run 0 leaves each scene's forecast, and the format it is recorded in.
pub(super) struct Recorder {
    pub format: ChallengeFormat,
    pub forecasts: Mutex<Vec<Recorded>>,
}

/// The challenge format of a submission of `manifest`'s shards, or the refusal: shards that
/// are no challenge's (their dataset, their horizon), tracks the challenge does not forecast
/// (WOMD: the tracks to predict, `--agents target`), a WOMD header that lacks a field. Then
/// removes a file an earlier run left at the path, so that a run that fails on the way (a model
/// error, a refused file) leaves no submission that looks like its own.
pub(super) fn prepare(target: &ChallengeTarget, manifest: &SceneManifest) -> Result<Recorder> {
    let arg = format!("--submission {}", target.path.display());
    let (dataset, steps) = (manifest.data.dataset, manifest.data.time_base.future_steps);
    let Some(format) = dataset.challenge().map(|c| c.format).filter(|f| f.takes(dataset, steps)) else {
        let written: Vec<String> = DatasetKind::ALL
            .into_iter()
            .filter_map(|k| k.challenge().map(|c| format!("{k} shards ({} future steps): {}", c.horizon, c.format.describe())))
            .collect();
        return Err(Error::usage(format!(
            "{arg}: --scenes are {dataset} ({steps} future steps), no challenge's; submissions are written for {}",
            written.join("; ")
        )));
    };
    let name = target.path.file_name().map(|n| n.to_string_lossy().to_lowercase()).unwrap_or_default();
    let other = match format {
        ChallengeFormat::Av2Parquet => [".tar.gz", ".tgz"].iter().any(|x| name.ends_with(x)),
        ChallengeFormat::MotionProto => name.ends_with(".parquet"),
    };
    if other {
        return Err(Error::usage(format!(
            "{arg}: --scenes are {dataset} shards, whose challenge takes {}: name the file as such, e.g. {}",
            format.describe(),
            target.path.with_file_name(format.file_name()).display()
        )));
    }
    if format == ChallengeFormat::MotionProto {
        if target.agents.selection() != AgentSelection::Target {
            return Err(Error::usage(format!(
                "{arg}: the motion-prediction challenge forecasts the tracks to predict of each scenario: give --agents target, not --agents {}",
                target.agents.selection().name()
            )));
        }
        let missing = motion::header_defects(&target.header);
        if !missing.is_empty() {
            return Err(Error::usage(format!(
                "{arg}: the challenge's header needs every field: {}. Give them in the [submission] section of --config, e.g.\n{}",
                missing.join("; "),
                HEADER_EXAMPLE
            )));
        }
    }
    for p in [target.path.clone(), crate::util::fs::partial_path(&target.path)] {
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io("remove", &p, e))?;
        }
    }
    Ok(Recorder { format, forecasts: Mutex::new(Vec::new()) })
}

/// A `[submission]` section to copy (docs/reference.md §7.7).
pub(super) const HEADER_EXAMPLE: &str = "\
[submission]
account_name = \"you@example.org\"          # the e-mail registered at waymo.com/open
unique_method_name = \"my-method\"
authors = [\"A. Author\", \"B. Author\"]
affiliation = \"My Lab\"
uses_lidar_data = false
uses_camera_data = false
uses_public_model_pretraining = false
num_model_parameters = \"224K\"            # an integer and K, M, B or T
# description = \"…\"  method_link = \"https://…\"  public_model_names = [\"…\"]";

/// A predictor that keeps a copy of each prediction it makes, for the submission file.
struct Recording<'a> {
    inner: &'a mut dyn Predictor,
    last: Option<Prediction>,
}

impl Predictor for Recording<'_> {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn predict(&mut self, input: &ModelInput) -> Result<Prediction> {
        let p = self.inner.predict(input)?;
        self.last = Some(p.clone());
        Ok(p)
    }
}

/// [`score_scene`], the prediction also turned into the scene's submission forecast (scored
/// agents or not: a test-split scene has no future but is forecast all the same).
pub(super) fn score_and_record(
    scene: &Scene,
    lanes: &LaneInput,
    labels: Option<&[AgentLabel]>,
    predictor: &mut dyn Predictor,
    spec: RunSpec,
    sink: &Recorder,
) -> Result<RunAcc> {
    let mut rec = Recording { inner: predictor, last: None };
    let acc = score_scene(scene, lanes, labels, &mut rec, spec)?;
    let pred = rec.last.ok_or_else(|| Error::scene(&scene.scene_id, "no prediction to write to the submission"))?;
    let recorded = match sink.format {
        ChallengeFormat::Av2Parquet => {
            let expected = submission::expected(scene, |a| spec.agents.selects(scene, a));
            let forecast = submission::scenario_forecast(scene, &pred, &expected);
            Recorded::Av2(expected, forecast, pred.num_modes)
        }
        ChallengeFormat::MotionProto => {
            let config = motion_scoring::config_for(&scene.time_base)
                .ok_or_else(|| Error::scene(&scene.scene_id, "not the motion-prediction challenge's time base"))?;
            let expected = motion::expected(scene, |a| spec.agents.selects(scene, a))?;
            let forecast = motion::scenario_predictions(&config, scene, &pred, &expected);
            Recorded::Motion(expected, forecast)
        }
    };
    sink.forecasts.lock().map_err(|_| Error::data("a worker panicked while recording the submission"))?.push(recorded);
    Ok(acc)
}

/// Checks the recorded forecasts (in scenario id order) against the scenes and writes them;
/// a refused file leaves nothing at `path`.
pub(super) fn write(target: &ChallengeTarget, recorder: Recorder, horizon: usize, quiet: bool) -> Result<()> {
    let rec = recorder.forecasts.into_inner().map_err(|_| Error::data("a worker panicked while recording the submission"))?;
    let (mut av2, mut womd) = (Vec::new(), Vec::new());
    for r in rec {
        match r {
            Recorded::Av2(e, f, k) => av2.push((e, f, k)),
            Recorded::Motion(e, f) => womd.push((e, f)),
        }
    }
    match recorder.format {
        ChallengeFormat::Av2Parquet => write_av2(&target.path, av2, horizon, quiet),
        ChallengeFormat::MotionProto => write_motion(target, womd, quiet),
    }
}

/// The WOMD archive: scenarios in id order, [`motion::SCENARIOS_PER_MEMBER`] to a member.
fn write_motion(target: &ChallengeTarget, mut rec: Vec<(motion::Expected, ScenarioPredictions)>, quiet: bool) -> Result<()> {
    let path = &target.path;
    let arg = format!("--submission {}", path.display());
    rec.sort_by(|a, b| a.0.scenario_id.cmp(&b.0.scenario_id));
    let (expected, forecasts): (Vec<motion::Expected>, Vec<ScenarioPredictions>) = rec.into_iter().unzip();
    let points = crate::eval::motion_metrics::MetricsConfig::challenge().prediction_steps();
    let members = motion::members(&target.header, forecasts);
    let w = motion::write(path, &members, &expected, points).context(&arg)?;
    if !quiet {
        let size = if w.bytes < 1 << 20 {
            format!("{:.0} KiB", w.bytes as f64 / 1024.0)
        } else {
            format!("{:.1} MiB", w.bytes as f64 / (1u64 << 20) as f64)
        };
        let s = if w.members == 1 { "" } else { "s" };
        eprintln!(
            "submission: {} scenarios, {} tracks to predict, {} member{s} ({size}) -> {}",
            w.scenarios,
            w.tracks,
            w.members,
            path.display()
        );
    }
    Ok(())
}

/// The AV2 Parquet: scenarios in id order.
fn write_av2(path: &Path, mut rec: Vec<(Expected, ScenarioForecast, usize)>, horizon: usize, quiet: bool) -> Result<()> {
    let arg = format!("--submission {}", path.display());
    rec.sort_by(|a, b| a.0.scenario_id.cmp(&b.0.scenario_id));
    let most_modes = rec.iter().map(|r| r.2).max().unwrap_or(0);
    let (expected, forecasts): (Vec<Expected>, Vec<ScenarioForecast>) = rec.into_iter().map(|(e, f, _)| (e, f)).unzip();
    let rows = submission::write(path, &forecasts, &expected, horizon).context(&arg)?;
    if !quiet {
        if most_modes > submission::MAX_MODES {
            eprintln!(
                "submission: the model gives up to {most_modes} modes; the {} most probable worlds (mean mode probability over a scenario's forecast tracks) are kept, renormalised",
                submission::MAX_MODES
            );
        }
        let tracks: usize = forecasts.iter().map(|f| f.tracks.len()).sum();
        eprintln!("submission: {} scenarios, {tracks} tracks, {rows} rows -> {}", forecasts.len(), path.display());
    }
    Ok(())
}
