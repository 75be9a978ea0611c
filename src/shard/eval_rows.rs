//! Scored agents in Parquet: `agents.parquet` of an eval report (one row per scored agent and
//! run, [`super::schema::EVAL_AGENT_COLUMNS`]) and the rows of an eval part
//! ([`super::schema::EVAL_PART_COLUMNS`]: the same scores with the shard and run indices, f64
//! as computed, so that merged parts give the report of one run to the last bit).

use arrow_array::{ArrayRef, BooleanArray, Float64Array, Int8Array, Int32Array, RecordBatch, StringArray};
use std::path::Path;
use std::sync::Arc;

use super::digest::{ShardDigest, read_verified};
use super::reader::{column, stream_from};
use super::schema::{EVAL_AGENT_SCHEMA_VERSION, EVAL_PART_SCHEMA_VERSION, eval_agent_schema, eval_part_schema};
use super::writer::{ParquetSink, writer_properties};
use crate::error::{Context, Error, Result};
use crate::eval::metrics::TrajectoryScore;
use crate::eval::report::RunResult;
use crate::eval::scoring::AgentRow;
use crate::maneuver::Maneuver;

/// One row per scored agent and run; `AgentRow::run` indexes `results`.
pub fn write_agent_rows(path: &Path, rows: &[&AgentRow], results: &[RunResult]) -> Result<()> {
    let s = |f: &dyn Fn(&AgentRow) -> String| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(|r| f(r)))) };
    let x =
        |f: &dyn Fn(&TrajectoryScore) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(rows.iter().map(|r| f(&r.score)))) };
    let columns: Vec<ArrayRef> = vec![
        s(&|r| r.scene_id.clone()),
        Arc::new(Int32Array::from_iter_values(rows.iter().map(|r| r.agent_index as i32))),
        s(&|r| r.track_id.clone()),
        s(&|r| results[r.run].model.clone()),
        s(&|r| results[r.run].level()),
        x(&|t| t.ade_k1),
        x(&|t| t.fde_k1),
        x(&|t| t.min_ade_k6),
        x(&|t| t.min_fde_k6),
        Arc::new(BooleanArray::from(rows.iter().map(|r| r.score.miss_k6).collect::<Vec<_>>())),
        x(&|t| t.brier_min_fde_k6),
        s(&|r| r.true_class.map_or(String::new(), |m| m.letter().to_string())),
        s(&|r| r.predicted_class.map_or(String::new(), |m| m.letter().to_string())),
    ];
    let schema = eval_agent_schema();
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::data(format!("agent rows: {e}"))).in_file(path)?;
    let props = writer_properties(&schema, EVAL_AGENT_SCHEMA_VERSION, 1, 1 << 20, Vec::new());
    let mut sink = ParquetSink::create(path, schema, props)?;
    sink.write(&batch)?;
    sink.finish().map(|_| ())
}

/// Writes a part's rows: (scene shard index, row) in (shard, run) order.
/// Returns the file's size and CRC-32, which the part's JSON records.
pub fn write_part_rows(path: &Path, rows: &[(usize, &AgentRow)]) -> Result<ShardDigest> {
    let i32s =
        |f: &dyn Fn(usize, &AgentRow) -> i32| -> ArrayRef { Arc::new(Int32Array::from_iter_values(rows.iter().map(|(s, r)| f(*s, r)))) };
    let f64s = |f: &dyn Fn(&TrajectoryScore) -> f64| -> ArrayRef {
        Arc::new(Float64Array::from_iter_values(rows.iter().map(|(_, r)| f(&r.score))))
    };
    let class = |f: &dyn Fn(&AgentRow) -> Option<Maneuver>| -> ArrayRef {
        Arc::new(Int8Array::from_iter_values(rows.iter().map(|(_, r)| f(r).map_or(-1, |m| m.code()))))
    };
    let columns: Vec<ArrayRef> = vec![
        i32s(&|s, _| s as i32),
        i32s(&|_, r| r.run as i32),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|(_, r)| r.scene_id.as_str()))),
        i32s(&|_, r| r.agent_index as i32),
        Arc::new(StringArray::from_iter_values(rows.iter().map(|(_, r)| r.track_id.as_str()))),
        f64s(&|t| t.ade_k1),
        f64s(&|t| t.fde_k1),
        f64s(&|t| t.min_ade_k6),
        f64s(&|t| t.min_fde_k6),
        Arc::new(BooleanArray::from(rows.iter().map(|(_, r)| r.score.miss_k6).collect::<Vec<_>>())),
        f64s(&|t| t.brier_min_fde_k6),
        i32s(&|_, r| r.score.best_mode as i32),
        class(&|r| r.true_class),
        class(&|r| r.predicted_class),
    ];
    let schema = eval_part_schema();
    let batch = RecordBatch::try_new(schema.clone(), columns).map_err(|e| Error::data(format!("part rows: {e}"))).in_file(path)?;
    let mut sink = ParquetSink::create(path, schema.clone(), writer_properties(&schema, EVAL_PART_SCHEMA_VERSION, 1, 1 << 20, Vec::new()))?;
    sink.write(&batch)?;
    sink.finish()
}

/// (shard, run, row) of every row of a part's Parquet file, in file order, after checking the
/// file against the digest its part recorded; every score must be a finite distance (>= 0) and
/// every class code one of S N D F I U or none (-1), or the part is refused naming the row.
pub fn read_part_rows(path: &Path, digest: &ShardDigest) -> Result<Vec<(usize, usize, AgentRow)>> {
    let mut out = Vec::new();
    let class = |c: i8| if c < 0 { None } else { Maneuver::ALL.get(c as usize).copied() };
    let bytes = read_verified(path, digest)?;
    let batches: Vec<RecordBatch> = stream_from(bytes, 1 << 16, None).in_file(path)?.collect::<Result<_>>().in_file(path)?;
    let mut row0 = 0usize;
    for b in batches {
        let get_i32 = |name: &str| column::<Int32Array>(&b, name).in_file(path);
        let get_f64 = |name: &str| column::<Float64Array>(&b, name).in_file(path);
        let (shard, run, agent, best) = (get_i32("shard")?, get_i32("run")?, get_i32("agent_index")?, get_i32("best_mode")?);
        let (ade1, fde1, ade6, fde6, brier) =
            (get_f64("ade_k1")?, get_f64("fde_k1")?, get_f64("min_ade_k6")?, get_f64("min_fde_k6")?, get_f64("brier_min_fde_k6")?);
        let miss = column::<BooleanArray>(&b, "miss_k6").in_file(path)?;
        let (ids, tracks) = (column::<StringArray>(&b, "scene_id").in_file(path)?, column::<StringArray>(&b, "track_id").in_file(path)?);
        let (t, p) = (column::<Int8Array>(&b, "true_class").in_file(path)?, column::<Int8Array>(&b, "predicted_class").in_file(path)?);
        for r in 0..b.num_rows() {
            let scores = [ade1.value(r), fde1.value(r), ade6.value(r), fde6.value(r), brier.value(r)];
            let ints = [shard.value(r), run.value(r), agent.value(r), best.value(r)];
            let codes_ok = [t.value(r), p.value(r)].iter().all(|&c| (-1..6).contains(&c));
            if !scores.iter().all(|x| x.is_finite() && *x >= 0.0) || ints.iter().any(|&i| i < 0) || !codes_ok {
                return Err(Error::Data {
                    path: Some(path.to_path_buf()),
                    message: format!(
                        "row {}: a score that is no finite distance, a negative index or an unknown class ({scores:?}, {ints:?}): the part is corrupt; run it again",
                        row0 + r
                    ),
                });
            }
            let score = TrajectoryScore {
                ade_k1: ade1.value(r),
                fde_k1: fde1.value(r),
                min_ade_k6: ade6.value(r),
                min_fde_k6: fde6.value(r),
                miss_k6: miss.value(r),
                brier_min_fde_k6: brier.value(r),
                best_mode: best.value(r).max(0) as usize,
            };
            let row = AgentRow {
                scene_id: ids.value(r).to_string(),
                agent_index: agent.value(r).max(0) as usize,
                track_id: tracks.value(r).to_string(),
                run: run.value(r).max(0) as usize,
                score,
                true_class: class(t.value(r)),
                predicted_class: class(p.value(r)),
            };
            out.push((shard.value(r).max(0) as usize, row.run, row));
        }
        row0 += b.num_rows();
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn row(min_fde: f64) -> AgentRow {
        let score = TrajectoryScore {
            ade_k1: 1.0,
            fde_k1: 2.0,
            min_ade_k6: 0.5,
            min_fde_k6: min_fde,
            miss_k6: false,
            brier_min_fde_k6: 1.5,
            best_mode: 0,
        };
        AgentRow { scene_id: "s/1".into(), agent_index: 0, track_id: "t".into(), run: 0, score, true_class: None, predicted_class: None }
    }

    #[test]
    fn part_rows_round_trip_and_a_score_that_is_no_distance_is_refused() {
        let dir = std::env::temp_dir().join(format!("htkit-part-rows-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("rows.parquet");
        let good = row(1.25);
        let digest = write_part_rows(&path, &[(3, &good)]).unwrap();
        let back = read_part_rows(&path, &digest).unwrap();
        assert_eq!(back.len(), 1);
        assert_eq!((back[0].0, back[0].1, &back[0].2), (3, 0, &good));
        for bad in [-4.8e300, f64::NAN, f64::INFINITY] {
            let digest = write_part_rows(&path, &[(3, &row(bad))]).unwrap();
            let err = read_part_rows(&path, &digest).unwrap_err().to_string();
            assert!(err.contains("row 0: a score that is no finite distance") && err.contains("rows.parquet"), "{err}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
