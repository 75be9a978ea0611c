//! Scene shards back into [`Scene`]s, checking the layout on the way.

use arrow_array::{
    Array, BooleanArray, Float32Array, Float64Array, Int8Array, Int32Array, Int64Array, ListArray, RecordBatch, StringArray,
};
use bytes::Bytes;
use parquet::arrow::arrow_reader::{ArrowReaderOptions, ParquetRecordBatchReaderBuilder};
use parquet::file::reader::ChunkReader;
use std::fs::File;
use std::path::{Path, PathBuf};

use super::digest::read_verified;
use super::schema::{ColumnSpec, SCENE_COLUMNS};
use crate::error::{Context, Error, Result};
use crate::map::TurnDirection;
use crate::predict::LaneInput;
use crate::scene::{Agent, HeadingSource, LaneVector, Relations, Scene};
use crate::sequence::{FUT, HIST, ObjectClass};
use crate::util::geometry::SceneFrame;

/// Scene rows per decoded batch when streaming shards: small batches stay in the CPU caches
/// while they are decoded and used (16 decodes a third faster than 100, measured on this
/// project's benchmark).
pub const DECODE_BATCH_ROWS: usize = 16;

/// Streams the record batches of a Parquet file, `batch_size` rows at a time, reading only
/// the top-level `columns` when given (the others are not decoded at all).
pub fn stream_batches(path: &Path, batch_size: usize, columns: Option<&[&str]>) -> Result<impl Iterator<Item = Result<RecordBatch>>> {
    let file = File::open(path).map_err(|e| Error::data(format!("cannot open: {e}")))?;
    stream_from(file, batch_size, columns)
}

/// [`stream_batches`] from any Parquet source (a file, or bytes already in memory).
pub fn stream_from<R: ChunkReader + 'static>(
    source: R,
    batch_size: usize,
    columns: Option<&[&str]>,
) -> Result<impl Iterator<Item = Result<RecordBatch>>> {
    let mut builder = ParquetRecordBatchReaderBuilder::try_new(source)
        .map_err(|e| Error::data(format!("not a readable Parquet file: {e}")))?
        .with_batch_size(batch_size);
    if let Some(cols) = columns {
        let schema = builder.schema().clone();
        let mut roots = Vec::new();
        for c in cols {
            roots.push(schema.index_of(c).map_err(|_| Error::data(format!("missing column `{c}`")))?);
        }
        let mask = parquet::arrow::ProjectionMask::roots(builder.parquet_schema(), roots);
        builder = builder.with_projection(mask);
    }
    let reader = builder.build().map_err(|e| Error::data(format!("cannot read: {e}")))?;
    Ok(reader.map(|b| b.map_err(|e| Error::data(format!("cannot decode: {e}")))))
}

/// The report beside a shard of an htkit output: `scenes-00003.parquet` →
/// `scenes-00003.report.json` (`labels-…` alike).
pub fn report_name(shard: &str) -> String {
    match shard.strip_suffix(".parquet") {
        Some(stem) => format!("{stem}.report.json"),
        None => format!("{shard}.report.json"),
    }
}

/// A shard of an htkit output (`dir/file`), read whole and checked against the digest in its
/// report before anything is decoded ([`super::digest`]).
pub fn open_shard(dir: &Path, file: &str) -> Result<Bytes> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(Error::Data { path: Some(path), message: "shard missing (its job not finished for it?)".into() });
    }
    let digest = super::digest::digest_in_report(&dir.join(report_name(file)))?;
    read_verified(&path, &digest)
}

/// [`stream_batches`] of a checked shard ([`open_shard`]); errors name the shard.
pub fn stream_shard(
    dir: &Path,
    file: &str,
    batch_size: usize,
    columns: Option<&[&str]>,
) -> Result<impl Iterator<Item = Result<RecordBatch>>> {
    let path = dir.join(file);
    let bytes = open_shard(dir, file)?;
    let batches = stream_from(bytes, batch_size, columns).in_file(&path)?;
    Ok(batches.map(move |b| b.in_file(&path)))
}

/// Every batch of a checked shard.
pub fn read_shard(dir: &Path, file: &str) -> Result<Vec<RecordBatch>> {
    stream_shard(dir, file, 1024, None)?.collect()
}

/// The manifest of a `htkit preprocess` output and its scene shard files, in shard order.
pub fn scene_shards(scenes: &Path) -> Result<(serde_json::Value, Vec<String>)> {
    let path = scenes.join("manifest.json");
    let text = std::fs::read(&path)
        .map_err(|e| Error::usage(format!("--scenes {}: no manifest.json ({e}); is it a `htkit preprocess` output?", scenes.display())))?;
    let m: serde_json::Value =
        serde_json::from_slice(&text).map_err(|e| Error::Data { path: Some(path.clone()), message: e.to_string() })?;
    let files = m["shards"]
        .as_array()
        .ok_or_else(|| Error::Data { path: Some(path.clone()), message: "no shard list".into() })?
        .iter()
        .filter_map(|s| s["file"].as_str().map(String::from))
        .collect();
    Ok((m, files))
}

/// How many inputs a preprocess manifest planned into the given shard files (a progress total).
pub fn planned_inputs<'a>(manifest: &serde_json::Value, files: impl IntoIterator<Item = &'a str>) -> u64 {
    let files: std::collections::HashSet<&str> = files.into_iter().collect();
    manifest["shards"]
        .as_array()
        .map(|a| a.iter().filter(|s| s["file"].as_str().is_some_and(|f| files.contains(f))).filter_map(|s| s["inputs"].as_u64()).sum())
        .unwrap_or(0)
}

/// The identity of a preprocess output: SHA-256 of what its manifest says it is (version,
/// schema, split, config, maps), not of its shard list, which grows when inputs are added.
/// Label records it in its own manifest; eval checks labels against it, and each label shard
/// against the digest of the scene shard it was made from.
pub fn scenes_identity_sha256(manifest: &serde_json::Value) -> String {
    let keys = ["htkit_version", "schema", "split", "config", "maps"];
    let identity: serde_json::Map<String, serde_json::Value> =
        keys.iter().map(|k| (k.to_string(), manifest.get(*k).cloned().unwrap_or(serde_json::Value::Null))).collect();
    crate::util::hash::sha256_hex(serde_json::Value::Object(identity).to_string().as_bytes())
}

/// The label shard that belongs to a scene shard: `scenes-00003.parquet` → `labels-00003.parquet`.
pub fn label_name(scene_shard: &str) -> String {
    scene_shard.replacen("scenes-", "labels-", 1)
}

/// Reads every record batch of a Parquet file.
pub fn read_batches(path: &Path) -> Result<Vec<RecordBatch>> {
    read_batches_with(path, ArrowReaderOptions::new())
}

/// A Parquet file written by another tool, typed from its Parquet schema alone: the Arrow
/// schema some writers embed (polars: large strings and large lists) is ignored, so a string
/// column reads as Utf8 and a list as List whoever wrote it.
pub fn read_foreign_batches(path: &Path) -> Result<Vec<RecordBatch>> {
    read_batches_with(path, ArrowReaderOptions::new().with_skip_arrow_metadata(true))
}

fn read_batches_with(path: &Path, options: ArrowReaderOptions) -> Result<Vec<RecordBatch>> {
    let file = File::open(path).map_err(|e| Error::data(format!("cannot open: {e}")))?;
    let reader = ParquetRecordBatchReaderBuilder::try_new_with_options(file, options)
        .map_err(|e| Error::data(format!("not a readable Parquet file: {e}")))?
        .with_batch_size(1024)
        .build()
        .map_err(|e| Error::data(format!("cannot read: {e}")))?;
    reader.map(|b| b.map_err(|e| Error::data(format!("cannot decode: {e}")))).collect()
}

/// Checks that a batch has the expected columns with the expected types.
pub fn check_columns(batch: &RecordBatch, columns: &[ColumnSpec]) -> Result<()> {
    let schema = batch.schema();
    for c in columns {
        let field = schema.field_with_name(c.name).map_err(|_| Error::data(format!("missing column `{}`", c.name)))?;
        let want = (c.dtype)();
        if !same_type(field.data_type(), &want) {
            return Err(Error::data(format!(
                "column `{}` has type {}, expected {}",
                c.name,
                super::schema::type_name(field.data_type()),
                super::schema::type_name(&want)
            )));
        }
    }
    Ok(())
}

/// Type equality that ignores list item names and nullability.
fn same_type(a: &arrow_schema::DataType, b: &arrow_schema::DataType) -> bool {
    use arrow_schema::DataType::List;
    match (a, b) {
        (List(x), List(y)) => same_type(x.data_type(), y.data_type()),
        _ => a == b,
    }
}

/// A column of a batch by name, downcast to `T`.
pub fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str) -> Result<&'a T> {
    batch.column_by_name(name).ok_or_else(|| Error::data(format!("column `{name}` is missing")))?.as_any().downcast_ref::<T>().ok_or_else(
        || {
            let found = batch.column_by_name(name).map(|c| format!("{}", c.data_type())).unwrap_or_default();
            Error::data(format!("column `{name}` has type {found}, not the type schemas/README.md gives it"))
        },
    )
}

fn as_list<'a>(arr: &'a dyn Array, name: &str) -> Result<&'a ListArray> {
    arr.as_any().downcast_ref::<ListArray>().ok_or_else(|| Error::data(format!("column `{name}` is not a list")))
}

fn child<'a, T: 'static>(list: &'a ListArray, name: &str) -> Result<&'a T> {
    list.values().as_any().downcast_ref::<T>().ok_or_else(|| Error::data(format!("column `{name}` has the wrong item type")))
}

/// A per-row list of items with `dims` fixed inner sizes (e.g. [A][20][2]): checks the inner
/// sizes and gives the row ranges (in items) and the flat values' base index of each item.
pub struct Nested<'a, T> {
    pub rows: &'a [i32],
    /// Flat value index of the first item's first scalar.
    first: usize,
    /// Scalars per item (the product of the fixed inner sizes).
    per_item: usize,
    pub values: &'a T,
}

impl<'a, T: 'static> Nested<'a, T> {
    pub fn new(batch: &'a RecordBatch, name: &str, dims: &[usize]) -> Result<Self> {
        let outer = as_list(batch.column_by_name(name).ok_or_else(|| Error::data(format!("missing column `{name}`")))?.as_ref(), name)?;
        let rows = outer.value_offsets();
        // Walk down the levels: the items' entries at each level are `start..start + count`;
        // every one must have exactly d children, which also makes them contiguous.
        let mut start = rows[0] as usize;
        let mut count = (rows[rows.len() - 1] - rows[0]) as usize;
        let mut level = outer;
        for (depth, &d) in dims.iter().enumerate() {
            let inner = as_list(level.values().as_ref(), name)?;
            let off = inner.value_offsets();
            let seg = off.get(start..=start + count).ok_or_else(|| Error::data(format!("column `{name}`: offsets out of range")))?;
            if let Some(w) = seg.windows(2).find(|w| (w[1] - w[0]) as usize != d) {
                return Err(Error::data(format!(
                    "column `{name}`: an item of level {} has {} entries, expected {d}",
                    depth + 1,
                    w[1] - w[0]
                )));
            }
            start = seg[0] as usize;
            count *= d;
            level = inner;
        }
        let values = child::<T>(level, name)?;
        Ok(Nested { rows, first: start, per_item: dims.iter().product::<usize>().max(1), values })
    }

    /// Range of item indices (relative to the column's first item) of row `r`.
    pub fn row(&self, r: usize) -> std::ops::Range<usize> {
        (self.rows[r] - self.rows[0]) as usize..(self.rows[r + 1] - self.rows[0]) as usize
    }

    /// Flat value index of item `i`'s first scalar; its scalars are contiguous.
    pub fn base(&self, i: usize) -> usize {
        self.first + i * self.per_item
    }
}

/// The flat (u, v) pairs of row `r` of relation column `e` (relation `k`), checked to be pairs.
fn edge_row<'a>(e: &Nested<'a, Int32Array>, r: usize, k: usize) -> Result<&'a [i32]> {
    let row = e.row(r);
    if row.len() % 2 != 0 {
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
    "lane_id",
    "lane_index",
    "vector_position",
    "vector_features",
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
pub fn batch_to_scenes(batch: &RecordBatch) -> Result<Vec<Scene>> {
    let optional = |n: &str| {
        matches!(n, "agent_features" | "has_future" | "lane_id" | "lane_index" | "vector_position" | "vector_features")
            || crate::scene::RELATION_NAMES.contains(&n)
    };
    let present: Vec<&ColumnSpec> = SCENE_COLUMNS.iter().filter(|c| !optional(c.name) || batch.column_by_name(c.name).is_some()).collect();
    for c in &present {
        check_columns(batch, std::slice::from_ref(*c))?;
    }
    let s = |n: &str| column::<StringArray>(batch, n);
    let f = |n: &str| column::<Float64Array>(batch, n);
    let (scene_id, split, sequence_id, city, heading) = (s("scene_id")?, s("split")?, s("sequence_id")?, s("city")?, s("heading_source")?);
    let (ox, oy, theta) = (f("origin_x")?, f("origin_y")?, f("theta")?);
    let ts = Nested::<Float64Array>::new(batch, "timestamps", &[])?;
    let track = Nested::<StringArray>::new(batch, "agent_track_id", &[])?;
    let class = Nested::<Int8Array>::new(batch, "agent_class", &[])?;
    let hist = Nested::<Float32Array>::new(batch, "agent_history", &[HIST, 2])?;
    let hist_v = Nested::<BooleanArray>::new(batch, "agent_history_valid", &[HIST])?;
    let feat =
        batch.column_by_name("agent_features").map(|_| Nested::<Float32Array>::new(batch, "agent_features", &[HIST, 4])).transpose()?;
    let fut = Nested::<Float32Array>::new(batch, "agent_future", &[FUT, 2])?;
    let fut_v = Nested::<BooleanArray>::new(batch, "agent_future_valid", &[FUT])?;
    let pos = Nested::<Float32Array>::new(batch, "agent_position", &[2])?;
    let with_vectors = batch.column_by_name("lane_id").is_some() || batch.column_by_name("lane_index").is_some();
    let vector_columns = with_vectors
        .then(|| -> Result<_> {
            Ok((
                Nested::<Int64Array>::new(batch, "lane_id", &[])?,
                Nested::<Int32Array>::new(batch, "lane_index", &[])?,
                Nested::<Float32Array>::new(batch, "vector_position", &[2])?,
                Nested::<Float32Array>::new(batch, "vector_features", &[6])?,
            ))
        })
        .transpose()?;
    let edges: Vec<Option<Nested<Int32Array>>> = crate::scene::RELATION_NAMES
        .iter()
        .map(|n| batch.column_by_name(n).filter(|_| with_vectors).map(|_| Nested::<Int32Array>::new(batch, n, &[])).transpose())
        .collect::<Result<_, _>>()?;

    // Plain slices of the value buffers: `PrimitiveArray::value` is a call per value.
    let (ts_v, class_v, hist_f, fut_f, pos_f) =
        (ts.values.values(), class.values.values(), hist.values.values(), fut.values.values(), pos.values.values());
    let feat_f: Option<&[f32]> = feat.as_ref().map(|f| &f.values.values()[..]);

    let mut scenes = Vec::with_capacity(batch.num_rows());
    for r in 0..batch.num_rows() {
        let id = scene_id.value(r).to_string();
        let bad = |what: String| Error::scene(&id, what);
        let heading_source =
            HeadingSource::parse(heading.value(r)).ok_or_else(|| bad(format!("unknown heading_source `{}`", heading.value(r))))?;
        let timestamps: Vec<f64> = ts.row(r).map(|i| ts_v[ts.base(i)]).collect();
        let rows = track.row(r);
        let same = [class.row(r), hist.row(r), hist_v.row(r), fut.row(r), fut_v.row(r), pos.row(r)];
        if same.iter().any(|x| *x != rows) || feat.as_ref().is_some_and(|f| f.row(r) != rows) {
            return Err(bad("agent columns disagree on the number of agents".into()));
        }
        let mut agents = Vec::with_capacity(rows.len());
        for i in rows {
            let code = class_v[class.base(i)];
            let (h, f, p) = (hist.base(i), fut.base(i), pos.base(i));
            let mut agent = Agent {
                track_id: track.values.value(track.base(i)).to_string(),
                class: ObjectClass::from_code(code).ok_or_else(|| bad(format!("agent class code {code}")))?,
                history: [[0.0; 2]; HIST],
                history_valid: [false; HIST],
                features: [[0.0; 4]; HIST],
                position: [pos_f[p], pos_f[p + 1]],
                future: [[0.0; 2]; FUT],
                future_valid: [false; FUT],
            };
            agent.history.as_flattened_mut().copy_from_slice(&hist_f[h..h + 2 * HIST]);
            agent.future.as_flattened_mut().copy_from_slice(&fut_f[f..f + 2 * FUT]);
            if let (Some(feat), Some(feat_f)) = (&feat, feat_f) {
                let b = feat.base(i);
                agent.features.as_flattened_mut().copy_from_slice(&feat_f[b..b + 4 * HIST]);
            }
            for t in 0..HIST {
                agent.history_valid[t] = hist_v.values.value(hist_v.base(i) + t);
            }
            for t in 0..FUT {
                agent.future_valid[t] = fut_v.values.value(fut_v.base(i) + t);
            }
            agents.push(agent);
        }
        let mut vectors = Vec::new();
        if let Some((lane_id, lane_index, vpos, vfeat)) = &vector_columns {
            let vrows = lane_id.row(r);
            if [lane_index.row(r), vpos.row(r), vfeat.row(r)].iter().any(|x| *x != vrows) {
                return Err(bad("lane-vector columns disagree on the number of vectors".into()));
            }
            let (lane_id_v, lane_index_v, vpos_f, vfeat_f) =
                (lane_id.values.values(), lane_index.values.values(), vpos.values.values(), vfeat.values.values());
            vectors.reserve(vrows.len());
            for i in vrows {
                let b = vfeat.base(i);
                let fv = &vfeat_f[b..b + 6];
                let p = vpos.base(i);
                vectors.push(LaneVector {
                    lane_id: lane_id_v[lane_id.base(i)],
                    index_in_lane: lane_index_v[lane_index.base(i)] as u32,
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
                });
            }
        }
        let mut relations = Relations::default();
        for (k, e) in edges.iter().enumerate() {
            let Some(e) = e else { continue };
            let flat = edge_row(e, r, k).map_err(|e| bad(e.to_string()))?;
            let n = vectors.len() as u32;
            let list = &mut relations.edges[k];
            list.reserve(flat.len() / 2);
            for pair in flat.chunks_exact(2) {
                let (u, v) = (pair[0] as u32, pair[1] as u32);
                // Negative indices wrap to large u32 values and fail the same test.
                if u >= n || v >= n {
                    return Err(bad(format!("{} edge ({}, {}) outside 0..{n}", crate::scene::RELATION_NAMES[k], pair[0], pair[1])));
                }
                list.push([u, v]);
            }
        }
        if agents.first().map(|a| a.class) != Some(ObjectClass::Agent) {
            return Err(bad("first agent is not the AGENT".into()));
        }
        scenes.push(Scene {
            scene_id: id.clone(),
            split: split.value(r).to_string(),
            sequence_id: sequence_id.value(r).to_string(),
            city: city.value(r).to_string(),
            frame: SceneFrame::new([ox.value(r), oy.value(r)], theta.value(r)),
            heading_source,
            timestamps,
            agents,
            vectors,
            relations,
        });
    }
    Ok(scenes)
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

/// Reads every batch of a checked shard and decodes it with `decode`; errors name the shard.
pub fn read_all<T>(dir: &Path, file: &str, decode: fn(&RecordBatch) -> Result<Vec<T>>) -> Result<Vec<T>> {
    let mut out = Vec::new();
    for b in read_shard(dir, file)? {
        out.extend(decode(&b).in_file(&dir.join(file))?);
    }
    Ok(out)
}

/// Reads every scene of a (checked) scene shard.
pub fn read_scenes(dir: &Path, file: &str) -> Result<Vec<Scene>> {
    read_all(dir, file, batch_to_scenes)
}

/// Finds one scene in the shards of a preprocess output, by its id (`<split>/<sequence id>`)
/// or, when that is unique, by the bare sequence id. An id that is not there is an error that
/// lists the nearest ids the shards hold.
pub fn find_scene(scenes: &Path, scene_id: &str) -> Result<Scene> {
    let (_, files) = scene_shards(scenes)?;
    let mut seen: Vec<(String, PathBuf, usize)> = Vec::new();
    let file_of = |p: &Path| p.file_name().map(|n| n.to_string_lossy().into_owned()).unwrap_or_default();
    for f in &files {
        let path = scenes.join(f);
        if !path.is_file() {
            continue;
        }
        for (k, b) in read_shard(scenes, f)?.iter().enumerate() {
            let ids = column::<StringArray>(b, "scene_id").in_file(&path)?;
            if let Some(row) = (0..b.num_rows()).find(|&r| ids.value(r) == scene_id) {
                return batch_to_scenes(&b.slice(row, 1))?.pop().ok_or_else(|| Error::data("empty batch")).in_file(&path);
            }
            seen.extend((0..b.num_rows()).map(|r| (ids.value(r).to_string(), path.clone(), k)));
        }
    }
    let bare: Vec<&(String, PathBuf, usize)> = seen.iter().filter(|(id, ..)| id.rsplit('/').next() == Some(scene_id)).collect();
    if let [(id, path, _)] = bare.as_slice() {
        for b in read_shard(scenes, &file_of(path))? {
            let ids = column::<StringArray>(&b, "scene_id").in_file(path)?;
            if let Some(row) = (0..b.num_rows()).find(|&r| ids.value(r) == id) {
                return batch_to_scenes(&b.slice(row, 1))?.pop().ok_or_else(|| Error::data("empty batch")).in_file(path);
            }
        }
    }
    // Near either as a whole id or as a bare sequence id.
    let distance = |id: &str| edit_distance(id, scene_id).min(id.rsplit('/').next().map_or(usize::MAX, |seq| edit_distance(seq, scene_id)));
    let mut near: Vec<(usize, &str)> = seen.iter().map(|(id, ..)| (distance(id), id.as_str())).collect();
    near.sort();
    let list: Vec<&str> = near.iter().take(5).map(|x| x.1).collect();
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn planned_inputs_sums_the_named_shards_only() {
        let m = serde_json::json!({"inputs": 9, "shards": [
            {"file": "scenes-00000.parquet", "inputs": 5},
            {"file": "scenes-00001.parquet", "inputs": 3},
            {"file": "scenes-00002.parquet", "inputs": 1},
        ]});
        assert_eq!(planned_inputs(&m, ["scenes-00000.parquet", "scenes-00002.parquet"]), 6);
        assert_eq!(planned_inputs(&m, ["scenes-00001.parquet", "scenes-00009.parquet"]), 3);
        assert_eq!(planned_inputs(&m, []), 0);
        assert_eq!(planned_inputs(&serde_json::json!({}), ["scenes-00000.parquet"]), 0);
    }
}
