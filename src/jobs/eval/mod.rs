//! The eval job (docs/reference.md §5): a request resolved by the command ([`request`]) is
//! dispatched on its mode, and only here: models scored on scene shards ([`models`], with
//! their challenge file, [`submission`]), or a file of predictions scored ([`files`]); every
//! mode ends in the same report ([`report`]).

pub mod request;

mod files;
mod models;
mod report;
mod submission;

pub(crate) use report::finish;
pub use request::{ChallengeAgents, ChallengeTarget, EvalMode, EvalRequest, LabelsSource, ModelsRequest, NoisePlan, ReportTarget};

use crate::config::EvalConfig;
use crate::dataset::ChallengeFormat;
use crate::error::Result;

/// Runs eval; returns the exit status (0).
pub fn run(req: &EvalRequest, cfg: &EvalConfig) -> Result<i32> {
    let pool = super::thread_pool(req.threads)?;
    let threads = pool.current_num_threads();
    let report = &req.report;
    pool.install(|| match &req.mode {
        EvalMode::Models(m) => models::run(m, report, threads, cfg),
        EvalMode::PredictionsFile { path, scenes } => files::score_predictions(path, scenes.as_deref(), report, threads, cfg),
        EvalMode::SubmissionFile { path, format: ChallengeFormat::Av2Parquet, scenes, agents } => {
            files::score_submission(path, scenes, *agents, report, threads, cfg)
        }
        EvalMode::SubmissionFile { path, format: ChallengeFormat::MotionProto, scenes, agents } => {
            files::score_motion_submission(path, scenes, *agents, report, threads, cfg)
        }
    })?;
    Ok(0)
}
