//! Scene rows to Arrow record batches and back, in the layout of
//! [`super::schema::SCENE_COLUMNS`]. The agents' history and future have the lengths of the
//! time base the shard's manifest records; the decoder checks every row against it.

use arrow_array::{ArrayRef, BooleanArray, Float32Array, Float64Array, Int8Array, Int32Array, Int64Array, RecordBatch, StringArray};
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::reader::{Nested, check_columns, column, read_shard};
use super::scene_details::{DetailColumns, carry_details, detail_columns};
use super::schema::{ColumnSpec, SCENE_COLUMNS, SCENE_DETAIL_COLUMNS, scene_schema_for, scene_value_bound};
use super::writer::{gather, nested_bool, nested_f32, offsets_from_counts, wrap};
use crate::error::{Context, Error, Result};
use crate::map::{LaneType, TurnDirection};
use crate::predict::LaneInput;
use crate::scene::{Agent, FutureTrack, HeadingSource, LaneVector, Relations, Scene};
use crate::sequence::{ObjectClass, ObjectType, TrackCategory};
use crate::shard::manifest::SceneManifest;
use crate::timebase::TimeBase;
use crate::util::geometry::SceneFrame;
use crate::util::num::show;

/// The record batch of a slice of scenes, in the layout of [`super::schema::SCENE_COLUMNS`]; the
/// agents' history and future have the lengths of `time_base` (every scene's own).
pub fn scenes_to_batch(scenes: &[Scene], time_base: &TimeBase) -> RecordBatch {
    let (hist, fut) = (time_base.history_steps, time_base.future_steps);
    debug_assert!(scenes.iter().all(|s| s.time_base == *time_base), "one time base per batch");
    let strings = |f: &dyn Fn(&Scene) -> &str| -> ArrayRef { Arc::new(StringArray::from_iter_values(scenes.iter().map(f))) };
    let floats = |f: &dyn Fn(&Scene) -> f64| -> ArrayRef { Arc::new(Float64Array::from_iter_values(scenes.iter().map(f))) };
    let agent_offsets = || offsets_from_counts(scenes.iter().map(|s| s.agents.len()));
    let vector_offsets = || offsets_from_counts(scenes.iter().map(|s| s.vectors.len()));
    let agents = || scenes.iter().flat_map(|s| s.agents.iter());
    let vectors = || scenes.iter().flat_map(|s| s.vectors.iter());
    let future_offsets = || offsets_from_counts(scenes.iter().map(|s| s.future_tracks.len()));
    let future_tracks = || scenes.iter().flat_map(|s| s.future_tracks.iter());

    let mut columns: Vec<ArrayRef> = vec![
        strings(&|s| &s.scene_id),
        strings(&|s| &s.split),
        strings(&|s| &s.sequence_id),
        strings(&|s| &s.city),
        floats(&|s| s.frame.origin[0]),
        floats(&|s| s.frame.origin[1]),
        floats(&|s| s.frame.theta),
        strings(&|s| s.heading_source.name()),
        wrap(
            Arc::new(Float64Array::from_iter_values(scenes.iter().flat_map(|s| s.timestamps.iter().copied()))),
            offsets_from_counts(scenes.iter().map(|s| s.timestamps.len())),
        ),
        Arc::new(BooleanArray::from(scenes.iter().map(|s| s.has_future()).collect::<Vec<_>>())),
        wrap(Arc::new(StringArray::from_iter_values(agents().map(|a| a.track_id.as_str()))), agent_offsets()),
        wrap(Arc::new(Int8Array::from_iter_values(agents().map(|a| a.class.code()))), agent_offsets()),
        nested_f32(gather(agents(), |a, out| out.extend_from_slice(&a.position)), &[2], agent_offsets()),
        nested_f32(gather(agents(), |a, out| out.extend_from_slice(a.history.as_flattened())), &[hist, 2], agent_offsets()),
        nested_bool(agents().flat_map(|a| a.history_valid.iter().copied()).collect(), hist, agent_offsets()),
        nested_f32(gather(agents(), |a, out| out.extend_from_slice(a.features.as_flattened())), &[hist, 4], agent_offsets()),
        nested_f32(gather(agents(), |a, out| out.extend_from_slice(a.future.as_flattened())), &[fut, 2], agent_offsets()),
        nested_bool(agents().flat_map(|a| a.future_valid.iter().copied()).collect(), fut, agent_offsets()),
        wrap(Arc::new(StringArray::from_iter_values(agents().map(|a| a.object_type.name()))), agent_offsets()),
        wrap(Arc::new(Int8Array::from_iter_values(agents().map(|a| a.category.code()))), agent_offsets()),
        // The dataset's own heading and velocity: every agent of a scene, or none (Argoverse 1).
        nested_f32(
            gather(agents().filter_map(|a| a.heading.as_ref()), |h, out| out.extend_from_slice(h)),
            &[hist + fut],
            offsets_from_counts(scenes.iter().map(|s| s.agents.iter().filter(|a| a.heading.is_some()).count())),
        ),
        nested_f32(
            gather(agents().filter_map(|a| a.velocity.as_ref()), |v, out| out.extend_from_slice(v.as_flattened())),
            &[hist + fut, 2],
            offsets_from_counts(scenes.iter().map(|s| s.agents.iter().filter(|a| a.velocity.is_some()).count())),
        ),
        wrap(Arc::new(StringArray::from_iter_values(future_tracks().map(|t| t.track_id.as_str()))), future_offsets()),
        wrap(Arc::new(StringArray::from_iter_values(future_tracks().map(|t| t.object_type.name()))), future_offsets()),
        nested_f32(gather(future_tracks(), |t, out| out.extend_from_slice(t.future.as_flattened())), &[fut, 2], future_offsets()),
        nested_bool(future_tracks().flat_map(|t| t.future_valid.iter().copied()).collect(), fut, future_offsets()),
        wrap(Arc::new(Int64Array::from_iter_values(vectors().map(|v| v.lane_id))), vector_offsets()),
        wrap(Arc::new(Int32Array::from_iter_values(vectors().map(|v| v.index_in_lane as i32))), vector_offsets()),
        nested_f32(gather(vectors(), |v, out| out.extend_from_slice(&v.position)), &[2], vector_offsets()),
        nested_f32(gather(vectors(), |v, out| out.extend_from_slice(&v.features())), &[6], vector_offsets()),
        wrap(Arc::new(Int8Array::from_iter_values(vectors().map(|v| v.lane_type.code()))), vector_offsets()),
    ];
    // Edge lists: (u, v) pairs flattened row-major, [u0, v0, u1, v1, ...] (one list level
    // less than [E][2]: a third less encoding work for the largest columns).
    for r in 0..16 {
        let mut edges: Vec<i32> = Vec::with_capacity(scenes.iter().map(|s| 2 * s.relations.edges[r].len()).sum());
        for s in scenes {
            edges.extend(s.relations.edges[r].as_flattened().iter().map(|&x| x as i32));
        }
        columns.push(wrap(Arc::new(Int32Array::from(edges)), offsets_from_counts(scenes.iter().map(|s| 2 * s.relations.edges[r].len()))));
    }
    let details = carry_details(scenes);
    if details {
        columns.extend(detail_columns(scenes, time_base));
    }
    RecordBatch::try_new(scene_schema_for(details), columns).expect("scene columns follow SCENE_COLUMNS and SCENE_DETAIL_COLUMNS")
}

/// Checks the decoded values of float column `name` of scene `id` (`per` of them per `item`,
/// "agent" or "vector"; 0: a value per scene): every one finite and within the column's bound
/// ([`super::schema::SCENE_VALUE_BOUNDS`]). A shard changed behind a matching digest held a
/// future of 5.5e35 m, which eval scored.
pub(super) fn check_bounded<T>(id: &str, name: &str, values: &[T], per: usize, item: &str) -> Result<()>
where
    T: Copy + Into<f64> + std::fmt::Display + std::fmt::LowerExp,
{
    let Some(max) = scene_value_bound(name) else { return Ok(()) };
    // One branch-free pass; `!(|x| <= max)` also holds for NaN.
    if values.iter().fold(true, |ok, &x| ok & (x.into().abs() <= max)) {
        return Ok(());
    }
    let within = |x: T| x.into().abs() <= max;
    let Some((i, &x)) = values.iter().enumerate().find(|(_, x)| !within(**x)) else { return Ok(()) };
    let at = i.checked_div(per).map_or(String::new(), |n| format!(" of {item} {n}"));
    Err(Error::scene(
        id,
        format!(
            "{name}{at} holds {}, expected a finite value within ±{}: not what htkit writes (the shard changed behind its digest, or another writer made it); preprocess again",
            show(x),
            show(max)
        ),
    ))
}

/// The flat (u, v) pairs of row `r` of relation column `e` (relation `k`), checked to be pairs.
fn edge_row<'a>(e: &Nested<'a, Int32Array>, r: usize, k: usize) -> Result<&'a [i32]> {
    let row = e.row(r);
    if !row.len().is_multiple_of(2) {
        return Err(Error::data(format!("{} has an odd number of entries", crate::scene::RELATION_NAMES[k])));
    }
    Ok(&e.values.values()[e.base(row.start)..e.base(row.start) + row.len()])
}

/// The scene columns the labeller needs: everything but the agent features and the relations
/// other than suc_1, left and right (those decode as empty).
pub const LABEL_INPUT_COLUMNS: &[&str] = &[
    "scene_id",
    "split",
    "sequence_id",
    "city",
    "origin_x",
    "origin_y",
    "theta",
    "heading_source",
    "timestamps",
    "agent_track_id",
    "agent_class",
    "agent_position",
    "agent_history",
    "agent_history_valid",
    "agent_future",
    "agent_future_valid",
    "agent_object_type",
    "agent_category",
    "agent_heading",
    "agent_velocity",
    "future_track_id",
    "future_track_object_type",
    "future_track_positions",
    "future_track_valid",
    "lane_id",
    "lane_index",
    "vector_position",
    "vector_features",
    "vector_lane_type",
    "suc_1",
    "left",
    "right",
];

/// The scene columns eval needs: all but lane_id and lane_index. Its scenes decode without
/// lane vectors and relations; [`batch_to_lane_inputs`] reads those straight into model inputs.
pub const EVAL_INPUT_COLUMNS: &[&str] = &[
    "scene_id",
    "split",
    "sequence_id",
    "city",
    "origin_x",
    "origin_y",
    "theta",
    "heading_source",
    "timestamps",
    "has_future",
    "agent_track_id",
    "agent_class",
    "agent_position",
    "agent_history",
    "agent_history_valid",
    "agent_features",
    "agent_future",
    "agent_future_valid",
    "agent_object_type",
    "agent_category",
    "vector_position",
    "vector_features",
    "pre_1",
    "pre_2",
    "pre_3",
    "pre_4",
    "pre_5",
    "pre_6",
    "suc_1",
    "suc_2",
    "suc_3",
    "suc_4",
    "suc_5",
    "suc_6",
    "left",
    "right",
    "merge",
    "overlap",
];

/// Decodes one scene batch into scenes. A batch read with a projection may lack
/// `agent_features` (decoded as zeros), relation columns (decoded as empty), and `lane_id` with
/// `lane_index` (then no lane vectors nor relations are decoded, and the vector columns may
/// be missing too); every other column must be there with its type.
///
/// Every agent's history and future must have the lengths of `time_base` (the output's
/// manifest's); each decoded scene carries it.
pub fn batch_to_scenes(batch: &RecordBatch, time_base: &TimeBase) -> Result<Vec<Scene>> {
    check_scene_columns(batch)?;
    let columns = SceneColumns::new(batch, time_base)?;
    let details = DetailColumns::new(batch, time_base)?;
    let mut scenes = Vec::with_capacity(batch.num_rows());
    for r in 0..batch.num_rows() {
        let mut scene = columns.scene(r)?;
        details.apply(r, &mut scene)?;
        scenes.push(scene);
    }
    Ok(scenes)
}

/// Checks the type of every scene column a batch must have, and of each optional one it has
/// (the agent features, has_future, the lane-vector columns and the relations).
fn check_scene_columns(batch: &RecordBatch) -> Result<()> {
    let optional = |n: &str| {
        matches!(
            n,
            "agent_features"
                | "agent_heading"
                | "agent_velocity"
                | "future_track_id"
                | "future_track_object_type"
                | "future_track_positions"
                | "future_track_valid"
                | "has_future"
                | "lane_id"
                | "lane_index"
                | "vector_position"
                | "vector_features"
                | "vector_lane_type"
        ) || crate::scene::RELATION_NAMES.contains(&n)
    };
    let present: Vec<&ColumnSpec> = SCENE_COLUMNS
        .iter()
        .filter(|c| !optional(c.name) || batch.column_by_name(c.name).is_some())
        .chain(SCENE_DETAIL_COLUMNS.iter().filter(|c| batch.column_by_name(c.name).is_some()))
        .collect();
    for c in &present {
        check_columns(batch, std::slice::from_ref(*c))?;
    }
    Ok(())
}

/// A column the batch may lack (read with a projection).
pub(super) fn optional<'a, T: 'static>(batch: &'a RecordBatch, name: &str, dims: &[usize]) -> Result<Option<Nested<'a, T>>> {
    batch.column_by_name(name).map(|_| Nested::<T>::new(batch, name, dims)).transpose()
}

/// The columns of a scene batch, each looked up once: the scene-level ones, the agents', the
/// lane vectors' (when the batch has lane_id or lane_index) and the relations' (each one
/// present, with the lane vectors).
struct SceneColumns<'a> {
    time_base: TimeBase,
    scene_id: &'a StringArray,
    split: &'a StringArray,
    sequence_id: &'a StringArray,
    city: &'a StringArray,
    heading: &'a StringArray,
    origin: [&'a Float64Array; 2],
    theta: &'a Float64Array,
    timestamps: Nested<'a, Float64Array>,
    agents: AgentColumns<'a>,
    future_tracks: Option<FutureTrackColumns<'a>>,
    vectors: Option<VectorColumns<'a>>,
    edges: Vec<Option<Nested<'a, Int32Array>>>,
}

/// The agent columns of a scene batch; `hist_n` and `fut_n` are the steps of the time base.
struct AgentColumns<'a> {
    hist_n: usize,
    fut_n: usize,
    track: Nested<'a, StringArray>,
    class: Nested<'a, Int8Array>,
    hist: Nested<'a, Float32Array>,
    hist_v: Nested<'a, BooleanArray>,
    feat: Option<Nested<'a, Float32Array>>,
    fut: Nested<'a, Float32Array>,
    fut_v: Nested<'a, BooleanArray>,
    pos: Nested<'a, Float32Array>,
    object_type: Nested<'a, StringArray>,
    category: Nested<'a, Int8Array>,
    heading: Option<Nested<'a, Float32Array>>,
    velocity: Option<Nested<'a, Float32Array>>,
}

/// The future-track columns of a scene batch (all four, or none: a projection without them).
struct FutureTrackColumns<'a> {
    fut_n: usize,
    track: Nested<'a, StringArray>,
    object_type: Nested<'a, StringArray>,
    positions: Nested<'a, Float32Array>,
    valid: Nested<'a, BooleanArray>,
}

/// The lane-vector columns of a scene batch.
struct VectorColumns<'a> {
    lane_id: Nested<'a, Int64Array>,
    lane_index: Nested<'a, Int32Array>,
    vpos: Nested<'a, Float32Array>,
    vfeat: Nested<'a, Float32Array>,
    lane_type: Option<Nested<'a, Int8Array>>,
}

impl<'a> SceneColumns<'a> {
    /// Looks up every column of `batch` (the first missing or mistyped one is the error),
    /// the agents' history and future of the lengths of `time_base`.
    fn new(batch: &'a RecordBatch, time_base: &TimeBase) -> Result<Self> {
        let (hist_n, fut_n) = (time_base.history_steps, time_base.future_steps);
        let s = |n: &str| column::<StringArray>(batch, n);
        let f = |n: &str| column::<Float64Array>(batch, n);
        let (scene_id, split, sequence_id, city, heading) =
            (s("scene_id")?, s("split")?, s("sequence_id")?, s("city")?, s("heading_source")?);
        let (ox, oy, theta) = (f("origin_x")?, f("origin_y")?, f("theta")?);
        let timestamps = Nested::<Float64Array>::new(batch, "timestamps", &[])?;
        let agents = AgentColumns {
            hist_n,
            fut_n,
            track: Nested::<StringArray>::new(batch, "agent_track_id", &[])?,
            class: Nested::<Int8Array>::new(batch, "agent_class", &[])?,
            hist: Nested::<Float32Array>::new(batch, "agent_history", &[hist_n, 2])?,
            hist_v: Nested::<BooleanArray>::new(batch, "agent_history_valid", &[hist_n])?,
            feat: batch
                .column_by_name("agent_features")
                .map(|_| Nested::<Float32Array>::new(batch, "agent_features", &[hist_n, 4]))
                .transpose()?,
            fut: Nested::<Float32Array>::new(batch, "agent_future", &[fut_n, 2])?,
            fut_v: Nested::<BooleanArray>::new(batch, "agent_future_valid", &[fut_n])?,
            pos: Nested::<Float32Array>::new(batch, "agent_position", &[2])?,
            object_type: Nested::<StringArray>::new(batch, "agent_object_type", &[])?,
            category: Nested::<Int8Array>::new(batch, "agent_category", &[])?,
            heading: optional(batch, "agent_heading", &[hist_n + fut_n])?,
            velocity: optional(batch, "agent_velocity", &[hist_n + fut_n, 2])?,
        };
        let future_tracks = batch
            .column_by_name("future_track_id")
            .map(|_| -> Result<_> {
                Ok(FutureTrackColumns {
                    fut_n,
                    track: Nested::<StringArray>::new(batch, "future_track_id", &[])?,
                    object_type: Nested::<StringArray>::new(batch, "future_track_object_type", &[])?,
                    positions: Nested::<Float32Array>::new(batch, "future_track_positions", &[fut_n, 2])?,
                    valid: Nested::<BooleanArray>::new(batch, "future_track_valid", &[fut_n])?,
                })
            })
            .transpose()?;
        let with_vectors = batch.column_by_name("lane_id").is_some() || batch.column_by_name("lane_index").is_some();
        let vectors = with_vectors
            .then(|| -> Result<_> {
                Ok(VectorColumns {
                    lane_id: Nested::<Int64Array>::new(batch, "lane_id", &[])?,
                    lane_index: Nested::<Int32Array>::new(batch, "lane_index", &[])?,
                    vpos: Nested::<Float32Array>::new(batch, "vector_position", &[2])?,
                    vfeat: Nested::<Float32Array>::new(batch, "vector_features", &[6])?,
                    lane_type: optional(batch, "vector_lane_type", &[])?,
                })
            })
            .transpose()?;
        let edges: Vec<Option<Nested<Int32Array>>> = crate::scene::RELATION_NAMES
            .iter()
            .map(|n| batch.column_by_name(n).filter(|_| with_vectors).map(|_| Nested::<Int32Array>::new(batch, n, &[])).transpose())
            .collect::<Result<_, _>>()?;
        Ok(SceneColumns {
            time_base: *time_base,
            scene_id,
            split,
            sequence_id,
            city,
            heading,
            origin: [ox, oy],
            theta,
            timestamps,
            agents,
            future_tracks,
            vectors,
            edges,
        })
    }

    /// The scene of row `r`: its heading source, timestamps, agents, lane vectors and
    /// relations, checked in that order, then that its first agent is the AGENT.
    fn scene(&self, r: usize) -> Result<Scene> {
        let id = self.scene_id.value(r).to_string();
        let heading = self.heading.value(r);
        let heading_source =
            HeadingSource::parse(heading).ok_or_else(|| Error::scene(&id, format!("unknown heading_source `{heading}`")))?;
        let ts_v = self.timestamps.values.values();
        let timestamps: Vec<f64> = self.timestamps.row(r).map(|i| ts_v[self.timestamps.base(i)]).collect();
        check_bounded(&id, "timestamps", &timestamps, 0, "")?;
        let (origin, theta) = ([self.origin[0].value(r), self.origin[1].value(r)], self.theta.value(r));
        check_bounded(&id, "origin_x", &origin[..1], 0, "")?;
        check_bounded(&id, "origin_y", &origin[1..], 0, "")?;
        check_bounded(&id, "theta", &[theta], 0, "")?;
        let agents = self.agents.row(r, &id)?;
        let future_tracks = match &self.future_tracks {
            Some(c) => c.row(r, &id)?,
            None => Vec::new(),
        };
        let vectors = match &self.vectors {
            Some(v) => v.row(r, &id)?,
            None => Vec::new(),
        };
        let relations = relations_of_row(&self.edges, r, vectors.len(), &id)?;
        if agents.first().map(|a| a.class) != Some(ObjectClass::Agent) {
            return Err(Error::scene(&id, "first agent is not the AGENT"));
        }
        Ok(Scene {
            scene_id: id.clone(),
            split: self.split.value(r).to_string(),
            sequence_id: self.sequence_id.value(r).to_string(),
            city: self.city.value(r).to_string(),
            frame: SceneFrame::new(origin, theta),
            heading_source,
            timestamps,
            time_base: self.time_base,
            agents,
            future_tracks,
            vectors,
            lane_details: None,
            relations,
        })
    }
}

impl FutureTrackColumns<'_> {
    /// The future tracks of row `r` (of scene `id`): the four columns must count as many.
    fn row(&self, r: usize, id: &str) -> Result<Vec<FutureTrack>> {
        let fut_n = self.fut_n;
        let rows = self.track.row(r);
        if [self.object_type.row(r), self.positions.row(r), self.valid.row(r)].iter().any(|x| *x != rows) {
            return Err(Error::scene(id, "future_track columns disagree on the number of tracks"));
        }
        let pos_f = self.positions.values.values();
        check_bounded(id, "future_track_positions", &pos_f[self.positions.row_span(r)], 2 * fut_n, "future track")?;
        rows.map(|i| {
            let type_name = self.object_type.values.value(self.object_type.base(i));
            let object_type = ObjectType::from_name(type_name)
                .ok_or_else(|| Error::scene(id, format!("unknown future_track_object_type `{type_name}`")))?;
            let b = self.positions.base(i);
            Ok(FutureTrack {
                track_id: self.track.values.value(self.track.base(i)).to_string(),
                object_type,
                future: pos_f[b..b + 2 * fut_n].chunks_exact(2).map(|p| [p[0], p[1]]).collect(),
                future_valid: (0..fut_n).map(|t| self.valid.values.value(self.valid.base(i) + t)).collect(),
            })
        })
        .collect()
    }
}

impl AgentColumns<'_> {
    /// The agents of row `r` (of scene `id`): every agent column must count as many; the
    /// features are zeros where the batch lacks them.
    fn row(&self, r: usize, id: &str) -> Result<Vec<Agent>> {
        let (hist_n, fut_n) = (self.hist_n, self.fut_n);
        // Plain slices of the value buffers: `PrimitiveArray::value` is a call per value.
        let (class_v, hist_f, fut_f, pos_f) =
            (self.class.values.values(), self.hist.values.values(), self.fut.values.values(), self.pos.values.values());
        let feat_f: Option<&[f32]> = self.feat.as_ref().map(|f| &f.values.values()[..]);
        let rows = self.track.row(r);
        let same = [
            self.class.row(r),
            self.hist.row(r),
            self.hist_v.row(r),
            self.fut.row(r),
            self.fut_v.row(r),
            self.pos.row(r),
            self.object_type.row(r),
            self.category.row(r),
        ];
        if same.iter().any(|x| *x != rows) || self.feat.as_ref().is_some_and(|f| f.row(r) != rows) {
            return Err(Error::scene(id, "agent columns disagree on the number of agents"));
        }
        // The dataset's heading and velocity: one per agent, or none at all.
        let per_step = |c: &Option<Nested<'_, Float32Array>>, name: &str| -> Result<Option<std::ops::Range<usize>>> {
            match c.as_ref().map(|c| c.row(r)) {
                Some(x) if x.len() == rows.len() && !x.is_empty() => Ok(Some(x)),
                Some(x) if !x.is_empty() => {
                    Err(Error::scene(id, format!("{name} has {} entries for {} agents (expected one each, or none)", x.len(), rows.len())))
                }
                _ => Ok(None),
            }
        };
        let (heading_rows, velocity_rows) = (per_step(&self.heading, "agent_heading")?, per_step(&self.velocity, "agent_velocity")?);
        let steps = hist_n + fut_n;
        // The ground truth and the inputs, before anything uses them.
        check_bounded(id, "agent_position", &pos_f[self.pos.row_span(r)], 2, "agent")?;
        check_bounded(id, "agent_history", &hist_f[self.hist.row_span(r)], 2 * hist_n, "agent")?;
        check_bounded(id, "agent_future", &fut_f[self.fut.row_span(r)], 2 * fut_n, "agent")?;
        if let (Some(feat), Some(feat_f)) = (&self.feat, feat_f) {
            check_bounded(id, "agent_features", &feat_f[feat.row_span(r)], 4 * hist_n, "agent")?;
        }
        if let (Some(c), Some(_)) = (&self.heading, &heading_rows) {
            check_bounded(id, "agent_heading", &c.values.values()[c.row_span(r)], steps, "agent")?;
        }
        if let (Some(c), Some(_)) = (&self.velocity, &velocity_rows) {
            check_bounded(id, "agent_velocity", &c.values.values()[c.row_span(r)], 2 * steps, "agent")?;
        }
        let mut agents = Vec::with_capacity(rows.len());
        for (n, i) in rows.enumerate() {
            let code = class_v[self.class.base(i)];
            let type_name = self.object_type.values.value(self.object_type.base(i));
            let object_type =
                ObjectType::from_name(type_name).ok_or_else(|| Error::scene(id, format!("unknown agent_object_type `{type_name}`")))?;
            let category_code = self.category.values.value(self.category.base(i));
            let category = TrackCategory::from_code(category_code as i64)
                .ok_or_else(|| Error::scene(id, format!("agent_category {category_code}, expected 0..3")))?;
            let heading = match (&self.heading, &heading_rows) {
                (Some(c), Some(x)) => {
                    let b = c.base(x.start + n);
                    Some(c.values.values()[b..b + steps].to_vec())
                }
                _ => None,
            };
            let velocity = match (&self.velocity, &velocity_rows) {
                (Some(c), Some(x)) => {
                    let b = c.base(x.start + n);
                    Some(c.values.values()[b..b + 2 * steps].chunks_exact(2).map(|p| [p[0], p[1]]).collect())
                }
                _ => None,
            };
            let (h, f, p) = (self.hist.base(i), self.fut.base(i), self.pos.base(i));
            let mut agent = Agent {
                track_id: self.track.values.value(self.track.base(i)).to_string(),
                class: ObjectClass::from_code(code).ok_or_else(|| Error::scene(id, format!("agent class code {code}")))?,
                history: vec![[0.0; 2]; hist_n],
                history_valid: (0..hist_n).map(|t| self.hist_v.values.value(self.hist_v.base(i) + t)).collect(),
                features: vec![[0.0; 4]; hist_n],
                position: [pos_f[p], pos_f[p + 1]],
                future: vec![[0.0; 2]; fut_n],
                future_valid: (0..fut_n).map(|t| self.fut_v.values.value(self.fut_v.base(i) + t)).collect(),
                object_type,
                category,
                heading,
                velocity,
                role: None,
                box_size: None,
            };
            agent.history.as_flattened_mut().copy_from_slice(&hist_f[h..h + 2 * hist_n]);
            agent.future.as_flattened_mut().copy_from_slice(&fut_f[f..f + 2 * fut_n]);
            if let (Some(feat), Some(feat_f)) = (&self.feat, feat_f) {
                let b = feat.base(i);
                agent.features.as_flattened_mut().copy_from_slice(&feat_f[b..b + 4 * hist_n]);
            }
            agents.push(agent);
        }
        Ok(agents)
    }
}

impl VectorColumns<'_> {
    /// The lane vectors of row `r` (of scene `id`): every lane-vector column must count as
    /// many; turn, traffic control and intersection are read back from the features.
    fn row(&self, r: usize, id: &str) -> Result<Vec<LaneVector>> {
        let vrows = self.lane_id.row(r);
        if [self.lane_index.row(r), self.vpos.row(r), self.vfeat.row(r)].iter().any(|x| *x != vrows)
            || self.lane_type.as_ref().is_some_and(|t| t.row(r) != vrows)
        {
            return Err(Error::scene(id, "lane-vector columns disagree on the number of vectors"));
        }
        let (lane_id_v, lane_index_v, vpos_f, vfeat_f) =
            (self.lane_id.values.values(), self.lane_index.values.values(), self.vpos.values.values(), self.vfeat.values.values());
        check_bounded(id, "vector_position", &vpos_f[self.vpos.row_span(r)], 2, "vector")?;
        check_bounded(id, "vector_features", &vfeat_f[self.vfeat.row_span(r)], 6, "vector")?;
        let mut vectors = Vec::with_capacity(vrows.len());
        for i in vrows {
            let b = self.vfeat.base(i);
            let fv = &vfeat_f[b..b + 6];
            let p = self.vpos.base(i);
            vectors.push(LaneVector {
                lane_id: lane_id_v[self.lane_id.base(i)],
                index_in_lane: lane_index_v[self.lane_index.base(i)] as u32,
                position: [vpos_f[p], vpos_f[p + 1]],
                delta: [fv[0], fv[1]],
                heading: fv[2],
                turn: if fv[3] > 0.5 {
                    TurnDirection::Left
                } else if fv[3] < -0.5 {
                    TurnDirection::Right
                } else {
                    TurnDirection::None
                },
                traffic_control: fv[4] > 0.5,
                intersection: fv[5] > 0.5,
                lane_type: match &self.lane_type {
                    Some(t) => {
                        let code = t.values.value(t.base(i));
                        LaneType::from_code(code).ok_or_else(|| Error::scene(id, format!("vector_lane_type {code}, expected 0..2")))?
                    }
                    None => LaneType::Vehicle,
                },
            });
        }
        Ok(vectors)
    }
}

/// The relations of row `r` (of scene `id`, with `num_vectors` lane vectors), from each
/// relation column present (the others empty): every edge must name two vectors of the scene.
fn relations_of_row(edges: &[Option<Nested<Int32Array>>], r: usize, num_vectors: usize, id: &str) -> Result<Relations> {
    let mut relations = Relations::default();
    for (k, e) in edges.iter().enumerate() {
        let Some(e) = e else { continue };
        let flat = edge_row(e, r, k).map_err(|e| Error::scene(id, e.to_string()))?;
        let n = num_vectors as u32;
        let list = &mut relations.edges[k];
        list.reserve(flat.len() / 2);
        for pair in flat.chunks_exact(2) {
            let (u, v) = (pair[0] as u32, pair[1] as u32);
            // Negative indices wrap to large u32 values and fail the same test.
            if u >= n || v >= n {
                return Err(Error::scene(
                    id,
                    format!("{} edge ({}, {}) outside 0..{n}", crate::scene::RELATION_NAMES[k], pair[0], pair[1]),
                ));
            }
            list.push([u, v]);
        }
    }
    Ok(relations)
}

/// Decodes the lane half of the model inputs of each scene of a batch straight from its
/// columns (vector_position, vector_features and the 16 relations, all required), checking
/// the counts and that every edge names a vector of its scene.
pub fn batch_to_lane_inputs(batch: &RecordBatch) -> Result<Vec<LaneInput>> {
    let vpos = Nested::<Float32Array>::new(batch, "vector_position", &[2])?;
    let vfeat = Nested::<Float32Array>::new(batch, "vector_features", &[6])?;
    let edges: Vec<Nested<Int32Array>> =
        crate::scene::RELATION_NAMES.iter().map(|n| Nested::<Int32Array>::new(batch, n, &[])).collect::<Result<_, _>>()?;
    let scene_id = column::<StringArray>(batch, "scene_id")?;
    let (vpos_f, vfeat_f) = (vpos.values.values(), vfeat.values.values());
    let mut out = Vec::with_capacity(batch.num_rows());
    for r in 0..batch.num_rows() {
        let bad = |what: String| Error::scene(scene_id.value(r), what);
        let rows = vfeat.row(r);
        if vpos.row(r) != rows {
            return Err(bad("lane-vector columns disagree on the number of vectors".into()));
        }
        let n = rows.len();
        let id = scene_id.value(r);
        check_bounded(id, "vector_position", &vpos_f[vpos.row_span(r)], 2, "vector")?;
        check_bounded(id, "vector_features", &vfeat_f[vfeat.row_span(r)], 6, "vector")?;
        let (f0, p0) = (vfeat.base(rows.start), vpos.base(rows.start));
        let mut lanes = LaneInput {
            num_vectors: n,
            lane_features: vfeat_f[f0..f0 + 6 * n].to_vec(),
            lane_positions: vpos_f[p0..p0 + 2 * n].to_vec(),
            edges: Vec::with_capacity(edges.len()),
        };
        let mut largest = Vec::with_capacity(edges.len());
        for (k, e) in edges.iter().enumerate() {
            let flat = edge_row(e, r, k).map_err(|e| bad(e.to_string()))?;
            lanes.edges.push(flat.iter().map(|&x| x as i64).collect());
            // One branch-free pass (it vectorises); negative indices wrap to large u32 values.
            largest.push(flat.iter().fold(0u32, |m, &x| m.max(x as u32)));
        }
        check_edges(&lanes, &largest).map_err(|e| bad(e.to_string()))?;
        out.push(lanes);
    }
    Ok(out)
}

/// Checks a scene's lane inputs: 16 edge lists whose indices name vectors of the scene, given
/// each list's largest index as u32 (negative ones are 2^31 or more).
fn check_edges(lanes: &LaneInput, largest: &[u32]) -> Result<()> {
    let n = lanes.num_vectors;
    if lanes.edges.len() != crate::scene::RELATION_NAMES.len() || largest.len() != lanes.edges.len() {
        return Err(Error::data(format!("{} edge lists, expected {}", lanes.edges.len(), crate::scene::RELATION_NAMES.len())));
    }
    for (k, (flat, &largest)) in lanes.edges.iter().zip(largest).enumerate() {
        if !flat.is_empty() && largest as usize >= n {
            let x = flat.iter().find(|&&x| x < 0 || x as usize >= n).copied().unwrap_or_default();
            return Err(Error::data(format!("{} names vector {x}, outside 0..{n}", crate::scene::RELATION_NAMES[k])));
        }
    }
    Ok(())
}

/// Reads every scene of a (checked) scene shard of the preprocess output `dir`.
pub fn read_scenes(dir: &Path, file: &str, time_base: &TimeBase) -> Result<Vec<Scene>> {
    let mut out = Vec::new();
    for b in read_shard(dir, file)? {
        out.extend(batch_to_scenes(&b, time_base).in_file(&dir.join(file))?);
    }
    Ok(out)
}

/// Finds one scene in the shards of a preprocess output, by its id (`<split>/<sequence id>`)
/// or, when that is unique, by the bare sequence id. An id that is not there is an error that
/// lists the nearest ids the shards hold.
pub fn find_scene(scenes: &Path, scene_id: &str) -> Result<Scene> {
    let manifest = SceneManifest::read(scenes)?;
    let (files, time_base) = (manifest.files(), manifest.data.time_base);
    let mut seen: Vec<(String, PathBuf, usize)> = Vec::new();
    // A shard that cannot be read (a failed checksum) does not stop the search for a scene in
    // another one; it is named only when the scene is not found.
    let mut unreadable: Option<Error> = None;
    let file_of = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for f in &files {
        let path = scenes.join(f);
        if !path.is_file() {
            continue;
        }
        let batches = match read_shard(scenes, f) {
            Ok(b) => b,
            Err(e) => {
                unreadable.get_or_insert(e);
                continue;
            }
        };
        for (k, b) in batches.iter().enumerate() {
            let ids = column::<StringArray>(b, "scene_id").in_file(&path)?;
            if let Some(row) = (0..b.num_rows()).find(|&r| ids.value(r) == scene_id) {
                return batch_to_scenes(&b.slice(row, 1), &time_base)?.pop().ok_or_else(|| Error::data("empty batch")).in_file(&path);
            }
            seen.extend((0..b.num_rows()).map(|r| (ids.value(r).to_string(), path.clone(), k)));
        }
    }
    let bare: Vec<&(String, PathBuf, usize)> = seen.iter().filter(|(id, ..)| id.rsplit('/').next() == Some(scene_id)).collect();
    if let [(id, path, _)] = bare.as_slice() {
        for b in read_shard(scenes, &file_of(path))? {
            let ids = column::<StringArray>(&b, "scene_id").in_file(path)?;
            if let Some(row) = (0..b.num_rows()).find(|&r| ids.value(r) == id) {
                return batch_to_scenes(&b.slice(row, 1), &time_base)?.pop().ok_or_else(|| Error::data("empty batch")).in_file(path);
            }
        }
    }
    // Near either as a whole id or as a bare sequence id.
    let distance = |id: &str| edit_distance(id, scene_id).min(id.rsplit('/').next().map_or(usize::MAX, |seq| edit_distance(seq, scene_id)));
    let mut near: Vec<(usize, &str)> = seen.iter().map(|(id, ..)| (distance(id), id.as_str())).collect();
    near.sort();
    let list: Vec<&str> = near.iter().take(5).map(|x| x.1).collect();
    if let Some(first) = unreadable {
        return Err(Error::Context {
            context: format!("scene `{scene_id}` is not in the shards that could be read, and one could not be"),
            source: Box::new(first),
        });
    }
    Err(Error::usage(if list.is_empty() {
        format!("scene `{scene_id}` is not in {}: it holds no scenes", scenes.display())
    } else {
        format!("scene `{scene_id}` is not in {} ({} scenes); nearest ids: {}", scenes.display(), seen.len(), list.join(", "))
    }))
}

/// Levenshtein distance over characters.
pub fn edit_distance(a: &str, b: &str) -> usize {
    let b: Vec<char> = b.chars().collect();
    let mut row: Vec<usize> = (0..=b.len()).collect();
    for (i, ca) in a.chars().enumerate() {
        let mut diag = row[0];
        row[0] = i + 1;
        for (j, &cb) in b.iter().enumerate() {
            let up = row[j + 1];
            row[j + 1] = (diag + usize::from(ca != cb)).min(row[j] + 1).min(up + 1);
            diag = up;
        }
    }
    row[b.len()]
}
