//! A predictions file (`htkit eval --predictions`): a Parquet file another tool wrote, one row
//! per (scene, agent) with `scene_id`, `agent_index`, `trajectories` [K][t_fut][2],
//! `probabilities` [K] and optionally `gt_future` [t_fut][2] (schemas/README.md). It is typed
//! from its Parquet schema alone, whoever wrote it, and every value is checked before anything
//! is scored: nulls, duplicated rows, negative indices, shapes, and the finite-value rule of
//! [`crate::predict::first_unscorable`]; each error names the row (and the scene and agent).

use arrow_array::{Array, Float32Array, Int32Array, RecordBatch, StringArray};
use std::collections::HashMap;
use std::path::Path;

use super::reader::{Nested, column, read_foreign_batches};
use crate::error::{Context, Error, Result};
use crate::predict::{Range, first_unscorable};

/// One row of a predictions file, checked.
#[derive(Debug, Clone, PartialEq)]
pub struct PredictedAgent {
    /// The row's index in the file (over all row groups).
    pub row: usize,
    pub scene_id: String,
    pub agent_index: usize,
    /// K modes of t_fut points each.
    pub modes: Vec<Vec<[f32; 2]>>,
    /// K probabilities, finite and >= 0 (htkit renormalises the top K).
    pub probabilities: Vec<f32>,
    /// The ground truth when the file gives it: t_fut finite points.
    pub gt_future: Option<Vec<[f32; 2]>>,
}

/// An opened predictions file: its batches, not yet checked.
pub struct PredictionsFile {
    /// `--predictions <path>`: what every error starts with.
    arg: String,
    batches: Vec<RecordBatch>,
}

impl PredictionsFile {
    pub fn open(path: &Path) -> Result<PredictionsFile> {
        let arg = format!("--predictions {}", path.display());
        let batches = read_foreign_batches(path).context(&arg)?;
        Ok(PredictionsFile { arg, batches })
    }

    /// An error about the file's content, named as the command line named the file.
    pub fn error(&self, message: String) -> Error {
        Error::Context { context: self.arg.clone(), source: Box::new(Error::data(message)) }
    }

    /// Whether every row group has a `gt_future` column (else the ground truth must come from
    /// scene shards).
    pub fn has_gt_future(&self) -> bool {
        self.batches.iter().all(|b| b.column_by_name("gt_future").is_some())
    }

    /// The number of points of the first row's gt_future (None: no rows, or no gt_future).
    pub fn first_gt_future_len(&self) -> Result<Option<usize>> {
        match self.batches.iter().find(|b| b.num_rows() > 0 && b.column_by_name("gt_future").is_some()) {
            Some(b) => Ok(Some(Nested::<Float32Array>::new(b, "gt_future", &[2]).context(&self.arg)?.row(0).len())),
            None => Ok(None),
        }
    }

    /// Every row, checked, with trajectories (and gt_future) of `horizon` points; `horizon_source`
    /// says where that number came from, for the message of a gt_future of another length.
    pub fn rows(&self, horizon: usize, horizon_source: &str) -> Result<Vec<PredictedAgent>> {
        let mut out = Vec::new();
        let mut seen: HashMap<(String, usize), usize> = HashMap::new();
        let mut row0 = 0usize;
        for b in &self.batches {
            self.batch_rows(b, row0, horizon, horizon_source, &mut seen, &mut out)?;
            row0 += b.num_rows();
        }
        Ok(out)
    }

    /// The rows of one batch, the file's rows `row0..`; `seen` finds duplicated (scene, agent).
    fn batch_rows(
        &self,
        b: &RecordBatch,
        row0: usize,
        horizon: usize,
        horizon_source: &str,
        seen: &mut HashMap<(String, usize), usize>,
        out: &mut Vec<PredictedAgent>,
    ) -> Result<()> {
        let arg = &self.arg;
        let err = |e: String| self.error(e);
        let ids = column::<StringArray>(b, "scene_id").context(arg)?;
        let idx = column::<Int32Array>(b, "agent_index").context(arg)?;
        let traj = Nested::<Float32Array>::new(b, "trajectories", &[horizon, 2]).context(arg)?;
        let prob = Nested::<Float32Array>::new(b, "probabilities", &[]).context(arg)?;
        let gt = b.column_by_name("gt_future").map(|_| Nested::<Float32Array>::new(b, "gt_future", &[2])).transpose().context(arg)?;
        for r in 0..b.num_rows() {
            let row = row0 + r;
            if ids.is_null(r) || idx.is_null(r) {
                return Err(err(format!("row {row}: scene_id or agent_index is null")));
            }
            let index = usize::try_from(idx.value(r)).map_err(|_| err(format!("row {row}: agent_index {} is negative", idx.value(r))))?;
            let key = (ids.value(r).to_string(), index);
            if let Some(first) = seen.insert(key.clone(), row) {
                return Err(err(format!("rows {first} and {row} both give scene {} agent {}: one row per agent", key.0, key.1)));
            }
            // `per_item` scalars from each item's base: 2 × t_fut per mode, 1 per probability,
            // 2 per point.
            let nulls = |n: &Nested<Float32Array>, name: &str, per_item: usize| -> Result<()> {
                match n.row(r).find(|&k| n.values.null_count() > 0 && (0..per_item).any(|j| n.values.is_null(n.base(k) + j))) {
                    Some(_) => Err(err(format!("row {row}: `{name}` holds a null value (scene {} agent {})", key.0, key.1))),
                    None => Ok(()),
                }
            };
            nulls(&traj, "trajectories", 2 * horizon)?;
            nulls(&prob, "probabilities", 1)?;
            let point =
                |n: &Nested<Float32Array>, k: usize, t: usize| [n.values.value(n.base(k) + 2 * t), n.values.value(n.base(k) + 2 * t + 1)];
            let modes: Vec<Vec<[f32; 2]>> = traj.row(r).map(|k| (0..horizon).map(|t| point(&traj, k, t)).collect()).collect();
            let p: Vec<f32> = prob.row(r).map(|k| prob.values.value(prob.base(k))).collect();
            if modes.is_empty() || modes.len() != p.len() {
                return Err(err(format!("row {row}: {} trajectories and {} probabilities", modes.len(), p.len())));
            }
            let flat: Vec<f32> = modes.iter().flatten().flatten().copied().collect();
            let bad = first_unscorable("trajectories", &flat, &[modes.len(), horizon, 2], Range::Position)
                .or_else(|| first_unscorable("probabilities", &p, &[p.len()], Range::NonNegative));
            if let Some(bad) = bad {
                return Err(err(format!(
                    "row {row} (scene {} agent {}): {bad}; htkit does not score NaN, infinite or negative values, nor positions past ±3e7 m",
                    key.0, key.1
                )));
            }
            let gt_future = match &gt {
                None => None,
                Some(g) => {
                    nulls(g, "gt_future", 2)?;
                    let f: Vec<[f32; 2]> = g.row(r).map(|k| [g.values.value(g.base(k)), g.values.value(g.base(k) + 1)]).collect();
                    if f.len() != horizon {
                        return Err(err(format!("row {row}: gt_future has {} points, expected {horizon} ({horizon_source})", f.len())));
                    }
                    let flat: Vec<f32> = f.iter().flatten().copied().collect();
                    if let Some(bad) = first_unscorable("gt_future", &flat, &[horizon, 2], Range::Position) {
                        return Err(err(format!("row {row} (scene {} agent {}): {bad}", key.0, key.1)));
                    }
                    Some(f)
                }
            };
            out.push(PredictedAgent { row, scene_id: key.0, agent_index: key.1, modes, probabilities: p, gt_future });
        }
        Ok(())
    }
}
