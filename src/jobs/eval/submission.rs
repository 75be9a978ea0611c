//! `--submission`: the challenge file of a model's clean run (docs/reference.md §6.3). The
//! target is checked before anything is scored ([`prepare`]), every scene's forecast recorded
//! while run 0 scores it ([`score_and_record`]), and the file checked and written atomically
//! at the end ([`write`]).

use std::path::Path;
use std::sync::Mutex;

use super::request::ChallengeTarget;
use crate::dataset::ChallengeFormat;
use crate::error::{Context, Error, Result};
use crate::eval::scoring::{RunAcc, RunSpec, score_scene};
use crate::label::AgentLabel;
use crate::predict::{LaneInput, ModelInput, Prediction, Predictor};
use crate::scene::Scene;
use crate::shard::manifest::SceneManifest;
use crate::shard::submission::{self, Expected, ScenarioForecast};

/// One scene's forecast as run 0 made it: what the submission must hold for the scene, the
/// forecast, and the model's number of modes (more than 6 are cut to 6).
pub(super) type Recorded = (Expected, ScenarioForecast, usize);

/// Refuses a submission of shards that are not the challenge's (its dataset, its horizon);
/// otherwise removes a file an earlier run left at the path, so that a run that fails on the
/// way (a model error, a refused file) leaves no submission that looks like its own.
pub(super) fn prepare(target: &ChallengeTarget, manifest: &SceneManifest) -> Result<()> {
    let arg = format!("--submission {}", target.path.display());
    let (dataset, steps) = (manifest.data.dataset, manifest.data.time_base.future_steps);
    if !ChallengeFormat::Av2Parquet.takes(dataset, steps) {
        let (kind, challenge) = ChallengeFormat::Av2Parquet.dataset();
        return Err(Error::usage(format!(
            "{arg}: the AV2 challenge's format needs {kind} shards ({} future steps); --scenes are {dataset} ({steps} future steps)",
            challenge.horizon
        )));
    }
    for p in [target.path.clone(), crate::util::fs::partial_path(&target.path)] {
        if p.is_file() {
            std::fs::remove_file(&p).map_err(|e| Error::io("remove", &p, e))?;
        }
    }
    Ok(())
}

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
    sink: &Mutex<Vec<Recorded>>,
) -> Result<RunAcc> {
    let mut rec = Recording { inner: predictor, last: None };
    let acc = score_scene(scene, lanes, labels, &mut rec, spec)?;
    let pred = rec.last.ok_or_else(|| Error::scene(&scene.scene_id, "no prediction to write to the submission"))?;
    let expected = submission::expected(scene, |a| spec.agents.selects(scene, a));
    let forecast = submission::scenario_forecast(scene, &pred, &expected);
    sink.lock().map_err(|_| Error::data("a worker panicked while recording the submission"))?.push((expected, forecast, pred.num_modes));
    Ok(acc)
}

/// Checks the recorded forecasts (in scenario id order) against the scenes and writes them;
/// a refused file leaves nothing at `path`.
pub(super) fn write(path: &Path, mut rec: Vec<Recorded>, horizon: usize, quiet: bool) -> Result<()> {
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
