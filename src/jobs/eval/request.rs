//! What `htkit eval` is asked to do, as types: the command resolves its arguments into an
//! [`EvalRequest`] once (`cmd/eval.rs`: file sniffing, every "does not go together", the agent
//! selection), and the job dispatches on its [`EvalMode`]. Each mode holds what only it takes;
//! the functions below take the pieces they use.

use std::path::PathBuf;

use crate::config::SubmissionHeader;
use crate::dataset::ChallengeFormat;
use crate::eval::noise::Noise;
use crate::eval::scoring::AgentSelection;
use crate::predict::Device;
use crate::util::partition::Partition;

/// An eval run: what it scores, where the report goes, on how many threads.
#[derive(Debug, Clone)]
pub struct EvalRequest {
    pub mode: EvalMode,
    pub report: ReportTarget,
    /// Worker threads (0: one per core).
    pub threads: usize,
}

/// What is scored.
#[derive(Debug, Clone)]
pub enum EvalMode {
    /// Models run on scene shards (`--model`), optionally writing a challenge submission.
    Models(Box<ModelsRequest>),
    /// A file of htkit predictions (`--predictions` with htkit's columns), the ground truth its
    /// own `gt_future` or that of `scenes`.
    PredictionsFile { path: PathBuf, scenes: Option<PathBuf> },
    /// A challenge submission (`--predictions`: the AV2 challenge's Parquet or the WOMD
    /// challenge's archive), checked and scored against the scene shards of its scenarios.
    SubmissionFile { path: PathBuf, format: ChallengeFormat, scenes: PathBuf, agents: ChallengeAgents },
}

/// Where the report is written, and whether the run says anything on stderr.
#[derive(Debug, Clone)]
pub struct ReportTarget {
    pub dir: PathBuf,
    pub quiet: bool,
}

/// Models scored on the shards of a preprocess output.
#[derive(Debug, Clone)]
pub struct ModelsRequest {
    pub scenes: PathBuf,
    pub labels: LabelsSource,
    /// model.onnx files, `cv` or `cyra` (at least one).
    pub models: Vec<String>,
    /// Where ONNX models run.
    pub device: Device,
    pub agents: AgentSelection,
    /// Leave parked agents out of the decision and lane metrics.
    pub skip_parked: bool,
    pub noise: NoisePlan,
    /// `--partition i/n`: score the shards i, i+n, … and write a part for `htkit merge`.
    pub partition: Partition,
    /// `--submission <file>`: the challenge file of the (one) model's clean predictions.
    pub submission: Option<ChallengeTarget>,
}

/// Where the labels of the scored scenes are.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum LabelsSource {
    /// `--labels <dir>`: must be a label output.
    Given(PathBuf),
    /// `<scenes>/labels`: scored when it is there.
    Beside(PathBuf),
}

impl LabelsSource {
    pub fn dir(&self) -> &std::path::Path {
        match self {
            LabelsSource::Given(d) | LabelsSource::Beside(d) => d,
        }
    }
}

/// The runs' noise: the clean run, then each level (drawn `seeds` times, seeds `seed`,
/// `seed + 1`, …).
#[derive(Debug, Clone, PartialEq)]
pub struct NoisePlan {
    /// `None` (clean) first, then the levels of `--noise` or `--sweep`.
    pub levels: Vec<Option<Noise>>,
    pub seed: u64,
    /// At least 1.
    pub seeds: u64,
}

/// The tracks a challenge forecasts: the focal track alone (`--agents target`, the
/// single-agent challenge) or the focal and the scored tracks (`--agents scored`).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct ChallengeAgents(AgentSelection);

impl ChallengeAgents {
    /// The selection as a challenge's, None for `--agents all` (no challenge forecasts every agent).
    pub fn of(agents: AgentSelection) -> Option<ChallengeAgents> {
        (agents != AgentSelection::All).then_some(ChallengeAgents(agents))
    }

    pub fn selection(self) -> AgentSelection {
        self.0
    }
}

/// `--submission <file>` of a run that can write one: its path (whose folder exists), the
/// tracks it forecasts and, for WOMD, the header fields.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ChallengeTarget {
    pub path: PathBuf,
    pub agents: ChallengeAgents,
    /// The header of a WOMD submission (`[submission]` of `--config`; unused for AV2).
    pub header: SubmissionHeader,
}
