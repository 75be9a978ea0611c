//! `htkit eval`: score an ONNX model or a built-in baseline on labelled scene shards.
pub const ABOUT: &str = "\
Scores models on scene shards (and their labels): K=1 ADE/FDE and K=6 minADE/minFDE
(Argoverse's rule: the mode of least final displacement; K is eval.top_k of --config), miss rate
at 2.0 m (eval.miss_threshold) and brier-minFDE, each as mean and variance over the agents; the
maneuver decision (precision, recall, F1 per class S N D F I, the yield class S+N+D, accuracy,
macro F1 over the classes present, the confusion matrix); the lane decision (precision, recall,
F1, accuracy and case-level recall at eval.lane_threshold, 0.5). Optionally under input noise
(paper section 4.5), one level or a sweep (paper Table 5 and Figure 6). Every definition:
schemas/README.md.";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit eval --scenes <dir> [--labels <dir>] --model <model.onnx|cv|cyra> [--model ...]
                  [--agents target|scored|all] [--skip-parked] [--out report/] [--threads N] [--config htkit.toml]
                  [--noise po=0.05 | --sweep po=0.01,0.03 --sweep pn=0.01,0.03] [--seed 7] [--seeds 3]
                  [--partition i/n] [--submission submission.parquet|submission.tar.gz]
       htkit eval --predictions preds.parquet|submission.tar.gz [--scenes <dir>] [--agents target|scored] [--out report/]";

pub const DETAILS: &str = "\
--model may be given several times: the models are scored side by side. `cv` (constant
velocity, 6 speed-scaled modes) and `cyra` (constant yaw rate and acceleration) are built in;
a .onnx file must follow the model contract (htkit schema model). --labels defaults to
<scenes>/labels. --agents target scores the AGENT (Argoverse 2: the focal track, the
single-agent challenge); scored the focal and the scored tracks (AV2's multi-agent challenge:
the report adds its world metrics, avgMinADE, avgMinFDE, actor MR, avg brier-minFDE); all every
agent with a full future. The shards' time base (AV1 20 + 30 steps, AV2 50 + 60) is the
contract's t_hst and t_fut; a model whose metadata names the other dataset is refused by name.
--skip-parked leaves parked agents (S, still over the whole 5 s: the paper's S is a stop forced
by others) out of the decision and lane metrics and says how many.

Noise (the paper's two kinds, applied to the observed history frames of every agent, each frame
independently with probability p, from a generator keyed by seed, scene and agent):
  po=p   perceptual loss: the frame's displacement (dx, dy) is lost, set to 0
  pn=p   perceptual noise: Gaussian noise of variance v/100 m^2 (v the agent's speed at that
         frame, m/s) added to the frame's position, the displacements recomputed
--noise runs one level beside the clean run; --sweep runs each listed level (repeatable, po and
pn mixed). --seeds N draws each level N times (seeds seed, seed+1, ...): the report gives the
mean over the draws and their spread.

The ONNX Runtime library is found in the repository's .venv, or where python3 imports
onnxruntime from, or at ORT_DYLIB_PATH. --device cuda (or cuda:N) runs ONNX models through its
CUDA execution provider: that needs the library of the onnxruntime-gpu wheel (installed in
place of onnxruntime, same version) and a GPU, and fails at once, naming what is missing,
without them. cv and cyra run on the CPU whatever the device.

Writes <out>/report.md (tables laid out as the paper's Tables 3-5; open it first), report.json
(every figure, the config, model hashes, the data manifests' hashes), agents.parquet (one row
per scored agent and run), confusion-<model>.png/.svg for models with decisions, and with noise
noise.png/.svg (the K=6 minFDE increment against p, paper Figure 6).

AV2 challenge submissions (docs/reference.md §6.3): --submission <file.parquet> (AV2 shards, one
--model, --agents target or scored) also writes the challenge's Parquet from the model's clean
predictions: one row per (scenario, track, mode), scenario_id, track_id, probability,
predicted_trajectory_x/_y [60], city frame (float64). --agents target forecasts the focal track
(single-agent challenge), scored the focal and the scored tracks (multi-agent). A scenario's
probabilities are those of its worlds (the model's k-th modes together): the mean over its
forecast tracks of their renormalised mode probabilities (the focal's own with target); the 6
most probable worlds are kept and renormalised, most probable first. Test-split shards (no
future) work the same: nothing is scored, the file is written. The file is checked before it is
written (every scenario and required track, 60 finite points, at most 6 modes, probabilities >=
0 summing to 1) and written atomically; an earlier file at that path is removed first: a refused
run leaves no file. Every focal and scored track observed at t = 0 is in the
shards wherever it is (not only inside the 100 m ROI), so a multi-agent file covers them all.

WOMD challenge submissions (docs/reference.md §7.7): --submission <file.tar.gz> (WOMD shards,
one --model, --agents target) writes the motion-prediction challenge's archive of
MotionChallengeSubmission protocol buffers: per scenario and track to predict the 6 most
probable modes, 16 world-frame points each (0.5 ... 8 s), the model's probabilities as
confidences: the points the challenge table of the run scores. Its header comes from the
[submission] section of --config (account_name, unique_method_name, authors, affiliation,
uses_lidar_data, uses_camera_data, uses_public_model_pretraining, num_model_parameters; see
htkit.example.toml); a missing field is refused before scoring. Checked, then written
atomically, the same bytes for the same run.

--predictions takes htkit's predictions format, an AV2 submission (told apart by the columns)
or a WOMD submission (a .tar.gz, one of its member files, or a directory of them: told apart by
the bytes; scored with the challenge's metrics only, --agents target, every defect named by
scenario and track); what only a model run uses (--model, --noise, --sweep, --labels, --skip-parked,
--partition, --submission) is refused beside it. htkit predictions scored against WOMD --scenes
get the challenge table too. An AV2 submission needs --scenes (the scene frames, the ground
truth) and is checked against them, every defect named by (scenario, track): a missing scenario or required track, an
unknown scenario or track, a trajectory of another length, a non-finite value, more than 6
modes, probabilities negative, not summing to 1 or differing between the tracks of a scenario.
Nothing is scored if there is one. Forecast tracks --agents does not select are not scored
(counted). It is scored as --model is, every track with its scenario's probabilities; with
--agents scored the report has the world metrics too.

--partition i/n scores the shards i, i+n, ... only and writes part i of n into --out (no
report); when all n parts are there, `htkit merge <out>` writes the report, equal to a single
run's except the timings. Scene and label shards are checked against the size and CRC-32 in
their reports before they are read; labels must have been made from the scene shards as they
are now.

Examples (after scripts/run_sample.sh):
    htkit eval --scenes out/numbered_1_to_200 --model tests/fixtures/ht_tiny.onnx --model cv --out out/report
    htkit eval --scenes out/numbered_1_to_200 --model cv --sweep po=0.05,0.1 --sweep pn=0.05 --seeds 3 --out out/noise
    htkit eval --scenes out/av2_val --model ht_av2.onnx --agents scored --submission out/val.parquet --out out/val
    htkit eval --scenes out/av2_val --predictions out/val.parquet --agents scored --out out/val_again
    htkit eval --scenes out/womd_val --model ht_womd.onnx --submission out/womd.tar.gz --config htkit.toml --out out/womd
    htkit eval --scenes out/womd_val --predictions out/womd.tar.gz --out out/womd_again

Exit status: 0 the report (or the part) was written; 2 it could not be (bad arguments, a model
that breaks the contract, unreadable or changed shards, labels of other scenes, a refused
submission or predictions file, shards without futures (a test split) and no --submission).";

use clap::Args as ClapArgs;
use std::path::{Path, PathBuf};

use crate::config::SubmissionHeader;
use crate::dataset::ChallengeFormat;
use crate::error::{Error, Result};
use crate::eval::noise::{self, Noise};
use crate::eval::scoring::AgentSelection;
use crate::jobs::Partition;
use crate::jobs::eval::{
    self, ChallengeAgents, ChallengeTarget, EvalMode, EvalRequest, LabelsSource, ModelsRequest, NoisePlan, ReportTarget,
};
use crate::predict::Device;
use crate::shard::submission::{self, PredictionsFormat};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Score an ONNX model or a baseline: trajectory, decision and noise-robustness metrics", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    /// Output directory of `htkit preprocess`
    #[arg(long)]
    pub scenes: Option<PathBuf>,
    /// Output directory of `htkit label` (default: <scenes>/labels)
    #[arg(long)]
    pub labels: Option<PathBuf>,
    /// model.onnx, cv or cyra; repeat to compare models
    #[arg(long)]
    pub model: Vec<String>,
    /// Score predictions already written: htkit's Parquet (scene_id, agent_index, trajectories, probabilities[, gt_future]), an AV2 challenge submission or a WOMD one (.tar.gz; both with --scenes)
    #[arg(long)]
    pub predictions: Option<PathBuf>,
    /// Where ONNX models run: cpu, or cuda / cuda:N (ONNX Runtime's CUDA execution provider; needs the onnxruntime-gpu wheel's library)
    #[arg(long, default_value = "cpu", value_parser = Device::parse)]
    pub device: Device,
    /// target: the AGENT (AV2: the focal track); scored: the focal and the scored tracks (AV2); all: every agent with a full future
    #[arg(long, value_enum, default_value_t = AgentSelection::Target)]
    pub agents: AgentSelection,
    /// One noise level, e.g. po=0.05 or pn=0.03
    #[arg(long, value_parser = Noise::parse)]
    pub noise: Option<Noise>,
    /// Noise levels to sweep, e.g. po=0.01,0.03,0.05,0.08 (repeatable)
    #[arg(long)]
    pub sweep: Vec<String>,
    /// Leave parked agents (label flag: still over the whole 5 s) out of the decision and lane metrics
    #[arg(long)]
    pub skip_parked: bool,
    /// Seed of the noise generator
    #[arg(long, default_value_t = 7)]
    pub seed: u64,
    /// Draws of each noise level (seeds seed, seed+1, ...); the report gives their mean and spread
    #[arg(long, default_value_t = 1)]
    pub seeds: u64,
    /// Also write the challenge submission of the model's predictions: AV2 a Parquet (--agents target = the focal tracks, scored = focal + scored), WOMD a .tar.gz (the tracks to predict; header from [submission] of --config)
    #[arg(long)]
    pub submission: Option<PathBuf>,
    /// Report directory
    #[arg(long, default_value = "report")]
    pub out: PathBuf,
    /// Score the shards i, i+n, ... only and write part i of n into --out; `htkit merge <out>` makes the report of all parts
    #[arg(long, value_parser = Partition::parse)]
    pub partition: Option<Partition>,
    /// TOML file overriding the default thresholds ([eval] top_k, miss_threshold, lane_threshold)
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Worker threads (0: one per core)
    #[arg(long, default_value_t = 0)]
    pub threads: usize,
    /// No progress output, no summary on stderr
    #[arg(long)]
    pub quiet: bool,
}

pub fn run(args: &Args) -> Result<i32> {
    let cfg = super::load_config(args.config.as_deref())?;
    eval::run(&args.request(&cfg.submission)?, &cfg.eval)
}

impl Args {
    /// The arguments as a typed request, resolved once: the mode (a --predictions file is
    /// sniffed for its format), every combination that does not go together refused, before
    /// anything is scored.
    /// `header`: the `[submission]` section of `--config` (a WOMD submission's header).
    pub fn request(&self, header: &SubmissionHeader) -> Result<EvalRequest> {
        let mode = match &self.predictions {
            Some(path) => self.file_mode(path)?,
            None => EvalMode::Models(Box::new(self.models_request(header)?)),
        };
        Ok(EvalRequest { mode, report: ReportTarget { dir: self.out.clone(), quiet: self.quiet }, threads: self.threads })
    }

    fn partition(&self) -> Partition {
        self.partition.unwrap_or(Partition::WHOLE)
    }

    /// `--predictions`: a file of htkit predictions or a challenge submission, told apart by
    /// its columns. What only scores models on shards does not go with it.
    fn file_mode(&self, path: &Path) -> Result<EvalMode> {
        if self.partition() != Partition::WHOLE {
            return Err(Error::usage("--partition splits the scoring of --scenes shards; a --predictions file is scored whole"));
        }
        if self.submission.is_some() {
            return Err(Error::usage(
                "--submission writes a model's predictions (--model); --predictions scores a file that is already written",
            ));
        }
        let model_only = [
            (!self.model.is_empty(), "--model"),
            (self.noise.is_some() || !self.sweep.is_empty(), "--noise and --sweep"),
            (self.labels.is_some(), "--labels"),
            (self.skip_parked, "--skip-parked"),
        ];
        if let Some((_, flag)) = model_only.into_iter().find(|(given, _)| *given) {
            return Err(Error::usage(format!(
                "{flag} goes with --model (models scored on --scenes shards); --predictions scores a file that is already written"
            )));
        }
        let arg = format!("--predictions {}", path.display());
        let format = match submission::detect_format(path)? {
            PredictionsFormat::Htkit => return Ok(EvalMode::PredictionsFile { path: path.to_path_buf(), scenes: self.scenes.clone() }),
            PredictionsFormat::Av2Submission => ChallengeFormat::Av2Parquet,
            PredictionsFormat::MotionSubmission => ChallengeFormat::MotionProto,
        };
        let what = match format {
            ChallengeFormat::Av2Parquet => "an AV2 challenge submission",
            ChallengeFormat::MotionProto => "a WOMD motion-prediction challenge submission",
        };
        let Some(scenes) = self.scenes.clone() else {
            return Err(Error::usage(format!(
                "{arg} is {what}: give --scenes, the scene shards of its scenarios (their frames and ground truth)"
            )));
        };
        let agents = match (format, ChallengeAgents::of(self.agents)) {
            (ChallengeFormat::Av2Parquet, Some(a)) => a,
            (ChallengeFormat::Av2Parquet, None) => {
                return Err(Error::usage(format!(
                    "{arg}: a submission forecasts the focal track (--agents target) or the focal and the scored tracks (--agents scored), not --agents all"
                )));
            }
            (ChallengeFormat::MotionProto, Some(a)) if a.selection() == AgentSelection::Target => a,
            (ChallengeFormat::MotionProto, _) => {
                return Err(Error::usage(format!(
                    "{arg}: the motion-prediction challenge forecasts the tracks to predict: give --agents target, not --agents {}",
                    self.agents.name()
                )));
            }
        };
        Ok(EvalMode::SubmissionFile { path: path.to_path_buf(), format, scenes, agents })
    }

    /// `--model`: models scored on `--scenes` shards.
    fn models_request(&self, header: &SubmissionHeader) -> Result<ModelsRequest> {
        let scenes = self.scenes.clone().ok_or_else(|| Error::usage("--scenes is required (or --predictions)"))?;
        if self.model.is_empty() {
            return Err(Error::usage("--model is required: a .onnx file, cv or cyra"));
        }
        let labels = match &self.labels {
            Some(d) => LabelsSource::Given(d.clone()),
            None => LabelsSource::Beside(scenes.join("labels")),
        };
        Ok(ModelsRequest {
            labels,
            models: self.model.clone(),
            device: self.device,
            agents: self.agents,
            skip_parked: self.skip_parked,
            noise: self.noise_plan()?,
            partition: self.partition(),
            submission: self.submission.as_deref().map(|p| self.challenge_target(p, header)).transpose()?,
            scenes,
        })
    }

    /// The clean run, then `--noise` or the `--sweep` levels, drawn `--seeds` times.
    fn noise_plan(&self) -> Result<NoisePlan> {
        let mut levels = vec![None];
        if let Some(n) = self.noise {
            if !self.sweep.is_empty() {
                return Err(Error::usage("--noise and --sweep do not go together"));
            }
            levels.push(Some(n));
        }
        for s in &self.sweep {
            levels.extend(noise::parse_sweep(s).map_err(|e| Error::usage(format!("--sweep {e}")))?.into_iter().map(Some));
        }
        if self.seeds == 0 {
            return Err(Error::usage("--seeds must be at least 1"));
        }
        Ok(NoisePlan { levels, seed: self.seed, seeds: self.seeds })
    }

    /// `--submission <path>`: one model's predictions of every scenario, the tracks of a
    /// challenge, into a folder that exists. (Whether the shards are the challenge's is
    /// checked with their manifest, before anything is scored.)
    fn challenge_target(&self, path: &Path, header: &SubmissionHeader) -> Result<ChallengeTarget> {
        let arg = format!("--submission {}", path.display());
        if self.model.len() != 1 {
            return Err(Error::usage(format!("{arg}: one file is one model's predictions; give one --model, not {}", self.model.len())));
        }
        let agents = ChallengeAgents::of(self.agents).ok_or_else(|| {
            Error::usage(format!(
                "{arg}: the challenge forecasts the focal track (--agents target, the single-agent challenge) or the focal and the scored tracks (--agents scored, the multi-agent one), not --agents all"
            ))
        })?;
        if self.partition() != Partition::WHOLE {
            return Err(Error::usage(format!("{arg}: a submission holds every scenario; it is not written by a --partition")));
        }
        // The file itself: a folder (or a path written as one) would be found only after the
        // scoring, at the rename.
        if path.is_dir() || path.as_os_str().to_string_lossy().ends_with('/') {
            let name = |f: ChallengeFormat| path.join(f.file_name()).display().to_string();
            return Err(Error::usage(format!(
                "{arg}: is a folder; give the file to write, e.g. {} (AV2) or {} (WOMD)",
                name(ChallengeFormat::Av2Parquet),
                name(ChallengeFormat::MotionProto)
            )));
        }
        let parent = path.parent().filter(|p| !p.as_os_str().is_empty()).unwrap_or(Path::new("."));
        if !parent.is_dir() {
            return Err(Error::usage(format!("{arg}: no folder {}", parent.display())));
        }
        Ok(ChallengeTarget { path: path.to_path_buf(), agents, header: header.clone() })
    }
}
