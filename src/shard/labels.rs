//! Label rows to and from Arrow record batches (layout: [`super::schema::LABEL_COLUMNS`]).

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Int8Array, Int32Array, Int64Array, RecordBatch, StringArray};
use std::sync::Arc;

use super::reader::{Nested, check_columns, column};
use super::schema::{LABEL_COLUMNS, LABEL_NAN_COLUMNS, LABEL_VALUE_BOUNDS, label_schema};
use super::writer::{offsets_from_counts, wrap};
use crate::error::{Error, Result};
use crate::label::{AgentLabel, Maneuver};
use crate::trajectory_type::TrajectoryType;
use std::path::Path;

/// One agent's label with the scene facts stored beside it.
#[derive(Debug, Clone, PartialEq)]
pub struct LabelRow {
    pub scene_id: String,
    pub city: String,
    pub object_class: i8,
    pub num_vectors: usize,
    pub label: AgentLabel,
}

pub fn labels_to_batch(rows: &[LabelRow]) -> RecordBatch {
    let s = |f: &dyn Fn(&LabelRow) -> String| -> ArrayRef { Arc::new(StringArray::from_iter_values(rows.iter().map(f))) };
    let f32s = |f: &dyn Fn(&LabelRow) -> f64| -> ArrayRef { Arc::new(Float32Array::from_iter_values(rows.iter().map(|r| f(r) as f32))) };
    let i32s = |f: &dyn Fn(&LabelRow) -> usize| -> ArrayRef { Arc::new(Int32Array::from_iter_values(rows.iter().map(|r| f(r) as i32))) };
    let bools = |f: &dyn Fn(&LabelRow) -> bool| -> ArrayRef { Arc::new(BooleanArray::from(rows.iter().map(f).collect::<Vec<_>>())) };
    let columns: Vec<ArrayRef> = vec![
        s(&|r| r.scene_id.clone()),
        i32s(&|r| r.label.agent_index),
        s(&|r| r.label.track_id.clone()),
        s(&|r| r.city.clone()),
        Arc::new(Int8Array::from_iter_values(rows.iter().map(|r| r.object_class))),
        s(&|r| r.label.maneuver.letter().to_string()),
        Arc::new(Int8Array::from_iter_values(rows.iter().map(|r| r.label.maneuver.code()))),
        bools(&|r| r.label.maneuver.is_yield()),
        s(&|r| r.label.rule.name().to_string()),
        s(&|r| r.label.measured.trajectory_type.map_or(String::new(), |t| t.name().to_string())),
        bools(&|r| r.label.measured.parked),
        i32s(&|r| r.label.measured.cleaned_repeated),
        i32s(&|r| r.label.measured.cleaned_jumps),
        i32s(&|r| r.label.measured.valid_history),
        i32s(&|r| r.label.measured.valid_future),
        f32s(&|r| r.label.measured.max_step_speed),
        f32s(&|r| r.label.measured.speed_t0),
        f32s(&|r| r.label.measured.min_future_speed),
        f32s(&|r| r.label.measured.stop_duration),
        f32s(&|r| r.label.measured.lane_change_hold),
        f32s(&|r| r.label.measured.lateral_shift),
        bools(&|r| r.label.measured.lane_change),
        f32s(&|r| r.label.measured.nudge_offset),
        f32s(&|r| r.label.measured.nudge_angle),
        f32s(&|r| r.label.measured.follow_share),
        s(&|r| r.label.measured.leader.as_ref().map(|l| l.0.clone()).unwrap_or_default()),
        f32s(&|r| r.label.measured.leader.as_ref().map_or(f64::NAN, |l| l.1)),
        wrap(
            Arc::new(Int64Array::from_iter_values(rows.iter().flat_map(|r| r.label.measured.lane_sequence.iter().copied()))),
            offsets_from_counts(rows.iter().map(|r| r.label.measured.lane_sequence.len())),
        ),
        i32s(&|r| r.num_vectors),
        wrap(
            Arc::new(Int32Array::from_iter_values(rows.iter().flat_map(|r| r.label.lane_positive.iter().map(|&v| v as i32)))),
            offsets_from_counts(rows.iter().map(|r| r.label.lane_positive.len())),
        ),
    ];
    RecordBatch::try_new(label_schema(), columns).expect("label columns follow LABEL_COLUMNS")
}

/// Checks every float of a label batch against its bound ([`LABEL_VALUE_BOUNDS`]): finite and
/// within it, or NaN where the column says "not measured" ([`LABEL_NAN_COLUMNS`]). `writing`
/// says which side refuses: the writer (a labeller's fault, nothing written) or a decoder (the
/// shard changed behind its digest, or another writer made it).
pub fn check_label_values(batch: &RecordBatch, writing: bool) -> Result<()> {
    for &(name, max) in LABEL_VALUE_BOUNDS {
        let values = column::<Float32Array>(batch, name)?.values();
        let nan_ok = LABEL_NAN_COLUMNS.contains(&name);
        let ok = |x: f32| (x as f64).abs() <= max || (nan_ok && x.is_nan());
        if values.iter().fold(true, |all, &x| all & ok(x)) {
            continue;
        }
        let Some(r) = values.iter().position(|&x| !ok(x)) else { continue };
        let (scene, agent) = (column::<StringArray>(batch, "scene_id")?.value(r), column::<Int32Array>(batch, "agent_index")?.value(r));
        let bound = crate::util::num::show(max);
        let expected =
            if nan_ok { format!("a value within ±{bound} or NaN (not measured)") } else { format!("a finite value within ±{bound}") };
        let why = if writing {
            "a labeller fault: nothing was written; please report it with the scene"
        } else {
            "not what htkit writes (the shard changed behind its digest, or another writer made it); run htkit label again"
        };
        return Err(Error::scene(
            scene,
            format!("label column {name} of agent {agent} holds {}, expected {expected}: {why}", crate::util::num::show(values[r])),
        ));
    }
    Ok(())
}

pub fn batch_to_labels(batch: &RecordBatch) -> Result<Vec<LabelRow>> {
    check_columns(batch, LABEL_COLUMNS)?;
    check_label_values(batch, false)?;
    let s = |n: &str| column::<StringArray>(batch, n);
    let f = |n: &str| column::<Float32Array>(batch, n);
    let i = |n: &str| column::<Int32Array>(batch, n);
    let b = |n: &str| column::<BooleanArray>(batch, n);
    let (scene_id, track, city, maneuver, leader) = (s("scene_id")?, s("track_id")?, s("city")?, s("maneuver")?, s("leader_track_id")?);
    let (index, vh, vf, nv) = (i("agent_index")?, i("valid_history")?, i("valid_future")?, i("num_vectors")?);
    let (sp0, smin, stop, nudge, follow, gap) =
        (f("speed_t0")?, f("min_future_speed")?, f("stop_duration")?, f("nudge_offset")?, f("follow_share")?, f("leader_gap")?);
    let (step, hold, shift, angle) = (f("max_step_speed")?, f("lane_change_hold")?, f("lateral_shift")?, f("nudge_angle")?);
    let (repeated, jumps) = (i("cleaned_repeated")?, i("cleaned_jumps")?);
    let (change, parked) = (b("lane_change")?, b("parked")?);
    let rule = s("rule")?;
    let trajectory = s("trajectory_type")?;
    let class = column::<Int8Array>(batch, "object_class")?;
    let seq = Nested::<Int64Array>::new(batch, "lane_sequence", &[])?;
    let pos = Nested::<Int32Array>::new(batch, "lane_positive", &[])?;
    let mut out = Vec::with_capacity(batch.num_rows());
    for r in 0..batch.num_rows() {
        let m = Maneuver::from_letter(maneuver.value(r)).ok_or_else(|| {
            Error::scene(scene_id.value(r), format!("maneuver `{}` is not one of {}", maneuver.value(r), Maneuver::LETTERS.join(" ")))
        })?;
        let leader_id = leader.value(r);
        let rule = crate::label::Rule::from_name(rule.value(r))
            .ok_or_else(|| Error::scene(scene_id.value(r), format!("rule `{}` is not one htkit writes", rule.value(r))))?;
        let trajectory_type = match trajectory.value(r) {
            "" => None,
            name => Some(TrajectoryType::from_name(name).ok_or_else(|| {
                Error::scene(scene_id.value(r), format!("trajectory_type `{name}` is not one of the challenge's eight buckets"))
            })?),
        };
        out.push(LabelRow {
            scene_id: scene_id.value(r).to_string(),
            city: city.value(r).to_string(),
            object_class: class.value(r),
            num_vectors: nv.value(r) as usize,
            label: AgentLabel {
                agent_index: index.value(r) as usize,
                track_id: track.value(r).to_string(),
                maneuver: m,
                rule,
                measured: crate::label::Measurements {
                    valid_history: vh.value(r) as usize,
                    valid_future: vf.value(r) as usize,
                    cleaned_repeated: repeated.value(r) as usize,
                    cleaned_jumps: jumps.value(r) as usize,
                    max_step_speed: step.value(r) as f64,
                    speed_t0: sp0.value(r) as f64,
                    min_future_speed: smin.value(r) as f64,
                    // Not stored (it would make label shards ten times larger): recomputed by
                    // `label_scene`, as `--explain` does.
                    speeds: Vec::new(),
                    lateral_shifts: Vec::new(),
                    stop_duration: stop.value(r) as f64,
                    parked: parked.value(r),
                    lane_sequence: seq.row(r).map(|k| seq.values.value(seq.base(k))).collect(),
                    lane_change_hold: hold.value(r) as f64,
                    lateral_shift: shift.value(r) as f64,
                    lane_change: change.value(r),
                    nudge_offset: nudge.value(r) as f64,
                    nudge_angle: angle.value(r) as f64,
                    follow_share: follow.value(r) as f64,
                    leader: (!leader_id.is_empty()).then(|| (leader_id.to_string(), gap.value(r) as f64)),
                    trajectory_type,
                    ..Default::default()
                },
                lane_positive: pos.row(r).map(|k| pos.values.value(pos.base(k)) as u32).collect(),
            },
        });
    }
    Ok(out)
}

/// Reads every label row of a (checked) label shard `dir/file`.
pub fn read_labels(dir: &Path, file: &str) -> Result<Vec<LabelRow>> {
    super::reader::read_all(dir, file, batch_to_labels)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::label::{Measurements, Rule};

    fn row(measured: Measurements) -> LabelRow {
        LabelRow {
            scene_id: "val/1".into(),
            city: "PIT".into(),
            object_class: 0,
            num_vectors: 3,
            label: AgentLabel {
                agent_index: 2,
                track_id: "t".into(),
                maneuver: Maneuver::Follow,
                rule: Rule::Follow,
                measured,
                lane_positive: vec![0, 2],
            },
        }
    }

    fn measured() -> Measurements {
        Measurements { speed_t0: f64::NAN, min_future_speed: 3.5, follow_share: 1.0, nudge_angle: 12.0, ..Default::default() }
    }

    #[test]
    fn a_label_round_trips_with_nan_where_it_means_not_measured() {
        let rows = [row(measured())];
        let back = batch_to_labels(&labels_to_batch(&rows)).unwrap();
        assert!(back[0].label.measured.speed_t0.is_nan() && back[0].label.measured.leader.is_none());
        assert_eq!((back[0].label.measured.min_future_speed, back[0].label.lane_positive.clone()), (3.5, vec![0, 2]));
    }

    #[test]
    fn a_label_value_past_its_bound_is_refused_by_writer_and_reader() {
        // A share above 1, a NaN where NaN means nothing, a speed float32 cannot hold (inf).
        type Edit = fn(&mut Measurements);
        let cases: [(Edit, &str); 3] = [
            (|m| m.follow_share = 2.0, "label column follow_share of agent 2 holds 2, expected a finite value within ±1.000001"),
            (|m| m.nudge_angle = f64::NAN, "label column nudge_angle of agent 2 holds NaN, expected a finite value within ±180.001"),
            (|m| m.max_step_speed = 1e39, "label column max_step_speed of agent 2 holds inf, expected a finite value within ±1e14"),
        ];
        for (edit, want) in cases {
            let mut m = measured();
            edit(&mut m);
            let batch = labels_to_batch(&[row(m)]);
            let w = check_label_values(&batch, true).unwrap_err().to_string();
            assert!(w.contains("val/1") && w.contains(want) && w.contains("nothing was written"), "{w}");
            let r = batch_to_labels(&batch).unwrap_err().to_string();
            assert!(r.contains(want) && r.contains("run htkit label again"), "{r}");
        }
        let nan_gap = Measurements { leader: Some(("l".into(), f64::NAN)), ..measured() };
        assert!(check_label_values(&labels_to_batch(&[row(nan_gap)]), false).is_ok(), "leader_gap may be NaN");
    }
}
