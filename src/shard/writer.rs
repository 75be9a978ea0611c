//! Scenes to Arrow record batches, and Parquet files written under a temporary name and
//! renamed into place when complete.

use arrow_array::{Array, ArrayRef, BooleanArray, Float32Array, Int32Array, ListArray, RecordBatch};
use arrow_buffer::{OffsetBuffer, ScalarBuffer};
use arrow_schema::{Field, SchemaRef};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_writer::{ArrowRowGroupWriterFactory, compute_leaves};
use parquet::basic::{Compression, Encoding, ZstdLevel};
use parquet::data_type::Int32Type;
use parquet::file::metadata::KeyValue;
use parquet::file::properties::{EnabledStatistics, WriterProperties};
use parquet::file::writer::SerializedFileWriter;
use parquet::schema::types::ColumnPath;
use std::fs::File;
use std::path::{Path, PathBuf};
use std::sync::Arc;

use super::digest::{HashingWriter, ShardDigest};
use super::manifest::RunIdentity;
use super::schema::{SCENE_SCHEMA_VERSION, scene_schema};
use crate::dataset::DatasetKind;
use crate::error::{Error, Result};
use crate::timebase::TimeBase;
use crate::util::fs::partial_path;

/// Wraps `values` in a list array with the given offsets.
pub fn wrap(values: ArrayRef, offsets: Vec<i32>) -> ArrayRef {
    let field = Arc::new(Field::new("item", values.data_type().clone(), false));
    Arc::new(ListArray::new(field, OffsetBuffer::new(ScalarBuffer::from(offsets)), values, None))
}

/// Offsets of `n` lists of `size` items each.
pub fn regular(n: usize, size: usize) -> Vec<i32> {
    (0..=n).map(|i| (i * size) as i32).collect()
}

/// Offsets from per-row item counts.
pub fn offsets_from_counts(counts: impl Iterator<Item = usize>) -> Vec<i32> {
    let mut out = vec![0i32];
    let mut n = 0usize;
    for c in counts {
        n += c;
        out.push(n as i32);
    }
    out
}

/// Per-row lists of fixed-size float tuples: `[rows][count][dims...]`.
pub fn nested_f32(values: Vec<f32>, dims: &[usize], row_offsets: Vec<i32>) -> ArrayRef {
    let mut arr: ArrayRef = Arc::new(Float32Array::from(values));
    let mut n = arr.len();
    for &d in dims.iter().rev() {
        n /= d;
        arr = wrap(arr, regular(n, d));
    }
    wrap(arr, row_offsets)
}

pub fn nested_bool(values: Vec<bool>, size: usize, row_offsets: Vec<i32>) -> ArrayRef {
    let n = values.len() / size;
    let arr: ArrayRef = Arc::new(BooleanArray::from(values));
    wrap(wrap(arr, regular(n, size)), row_offsets)
}

/// Concatenates what `f` writes for each item (plain loops: much faster than flat_map chains).
pub fn gather<'a, T: 'a>(items: impl Iterator<Item = &'a T>, f: impl Fn(&T, &mut Vec<f32>)) -> Vec<f32> {
    let mut out = Vec::new();
    for x in items {
        f(x, &mut out);
    }
    out
}

/// The key-value metadata keys of every shard's footer (schemas/output_layout.json
/// `shard_metadata`, checked by tests/output_layout.rs): its schema version, the htkit version
/// that wrote it, its dataset and its time base ([`data_metadata`]); the run identity's is
/// [`super::manifest::RUN_IDENTITY_KEY`].
pub const SCHEMA_KEY: &str = "htkit.schema";
pub const VERSION_KEY: &str = "htkit.version";
pub const DATASET_KEY: &str = "htkit.dataset";
pub const TIME_BASE_KEY: &str = "htkit.time_base";

/// Writer properties shared by every shard: ZSTD, no dictionaries on numeric data,
/// chunk-level statistics, and in the file's key-value metadata the schema version, htkit's
/// version and the `data` pairs given (a shard's dataset and time base, [`data_metadata`]).
/// Statistics only on the scalar columns (ids, city: useful for predicate push-down).
/// Index and id lists (list<int32>, list<int64>: the edge lists, lane_index, lane_id) are
/// BYTE_STREAM_SPLIT under the ZSTD: the bytes of equal significance are stored together, so
/// the mostly-zero high bytes compress to almost nothing. Against DELTA_BINARY_PACKED the shards
/// are 14 % smaller and preprocess spends about 4 % less CPU (the delta encoder cost 10-12 %);
/// decoding is about 2 % slower. Readers need Parquet format 2.11 (pyarrow >= 17, DuckDB, polars).
pub fn writer_properties(
    schema: &arrow_schema::Schema,
    schema_version: &str,
    zstd_level: i32,
    row_group_size: usize,
    data: Vec<KeyValue>,
) -> WriterProperties {
    let level = ZstdLevel::try_new(zstd_level).unwrap_or_default();
    let mut builder = WriterProperties::builder().set_statistics_enabled(EnabledStatistics::None);
    for f in schema.fields() {
        match f.data_type() {
            arrow_schema::DataType::List(item) => {
                if matches!(item.data_type(), arrow_schema::DataType::Int32 | arrow_schema::DataType::Int64) {
                    let leaf = ColumnPath::new(vec![f.name().clone(), "list".into(), "item".into()]);
                    builder = builder.set_column_encoding(leaf, Encoding::BYTE_STREAM_SPLIT);
                }
            }
            _ => builder = builder.set_column_statistics_enabled(ColumnPath::from(f.name().as_str()), EnabledStatistics::Chunk),
        }
    }
    builder
        .set_compression(Compression::ZSTD(level))
        .set_dictionary_enabled(false)
        .set_max_row_group_row_count(Some(row_group_size))
        .set_key_value_metadata(Some(
            [
                KeyValue::new(SCHEMA_KEY.to_string(), schema_version.to_string()),
                KeyValue::new(VERSION_KEY.to_string(), env!("CARGO_PKG_VERSION").to_string()),
            ]
            .into_iter()
            .chain(data)
            .collect(),
        ))
        .build()
}

/// A Parquet file written to `<dest>.partial` and renamed to `dest` by [`ParquetSink::finish`].
///
/// Each write becomes row groups of at most the properties' row-group size. Top-level
/// list<int32> columns without nulls (the 16 edge lists, lane_index: about 70 % of a scene
/// shard's values) are written with levels computed here from the offsets, which skips Arrow's
/// per-value level builder and gather; every other column goes through the Arrow column writer.
pub struct ParquetSink {
    writer: SerializedFileWriter<HashingWriter<File>>,
    factory: ArrowRowGroupWriterFactory,
    schema: SchemaRef,
    /// Max definition level of each column's (single) leaf.
    max_def: Vec<i16>,
    row_group_size: usize,
    row_groups: usize,
    tmp: PathBuf,
    dest: PathBuf,
    /// Removes `tmp` if the sink is dropped before [`ParquetSink::finish`] renamed it: a
    /// write that fails half-way leaves no `.partial` file behind.
    cleanup: RemoveOnDrop,
}

/// Removes the file it holds when dropped, unless disarmed (its path taken).
struct RemoveOnDrop(Option<PathBuf>);

impl Drop for RemoveOnDrop {
    fn drop(&mut self) {
        if let Some(p) = self.0.take() {
            let _ = std::fs::remove_file(p);
        }
    }
}

impl ParquetSink {
    pub fn create(dest: &Path, schema: SchemaRef, props: WriterProperties) -> Result<Self> {
        let tmp = partial_path(dest);
        let file = File::create(&tmp).map_err(|e| Error::io("create", &tmp, e))?;
        let cleanup = RemoveOnDrop(Some(tmp.clone()));
        let row_group_size = props.max_row_group_row_count().unwrap_or(usize::MAX).max(1);
        let (writer, factory) = ArrowWriter::try_new(HashingWriter::new(file), schema.clone(), Some(props))
            .and_then(|w| w.into_serialized_writer())
            .map_err(|e| Error::output("start", &tmp, e))?;
        let max_def: Vec<i16> = writer.schema_descr().columns().iter().map(|c| c.max_def_level()).collect();
        if max_def.len() != schema.fields().len() {
            return Err(Error::output("start", &tmp, "one Parquet leaf per top-level column expected"));
        }
        Ok(ParquetSink { writer, factory, schema, max_def, row_group_size, row_groups: 0, tmp, dest: dest.to_path_buf(), cleanup })
    }

    pub fn write(&mut self, batch: &RecordBatch) -> Result<()> {
        let mut offset = 0;
        while offset < batch.num_rows() {
            let len = self.row_group_size.min(batch.num_rows() - offset);
            self.write_row_group(&batch.slice(offset, len)).map_err(|e| Error::output("write", &self.tmp, e))?;
            offset += len;
        }
        Ok(())
    }

    fn write_row_group(&mut self, batch: &RecordBatch) -> Result<(), parquet::errors::ParquetError> {
        let writers = self.factory.create_column_writers(self.row_groups)?;
        if batch.num_columns() != writers.len() {
            return Err(parquet::errors::ParquetError::General(format!("{} columns, expected {}", batch.num_columns(), writers.len())));
        }
        let mut rg = self.writer.next_row_group()?;
        for (((field, column), writer), &max_def) in self.schema.fields().iter().zip(batch.columns()).zip(writers).zip(&self.max_def) {
            match flat_int32_lists(column) {
                Some((offsets, values)) => {
                    let (def, rep) = list_levels(offsets, max_def);
                    let mut cw = rg
                        .next_column()?
                        .ok_or_else(|| parquet::errors::ParquetError::General(format!("no column writer for `{}`", field.name())))?;
                    cw.typed::<Int32Type>().write_batch(values, Some(&def), Some(&rep))?;
                    cw.close()?;
                }
                None => {
                    let mut writer = writer;
                    for leaf in compute_leaves(field, column)? {
                        writer.write(&leaf)?;
                    }
                    writer.close()?.append_to_row_group(&mut rg)?;
                }
            }
        }
        rg.close()?;
        self.row_groups += 1;
        Ok(())
    }

    /// Closes the file (still under its temporary name) and returns its digest; [`Closed::commit`]
    /// renames it into place. Between the two the caller writes the shard's report, so a shard
    /// in place always has its report (and digest) beside it.
    pub fn close(self) -> Result<Closed> {
        let ParquetSink { writer, tmp, dest, cleanup, .. } = self;
        let hashing = writer.into_inner().map_err(|e| Error::output("finish", &tmp, e))?;
        let (file, digest) = hashing.finish();
        file.sync_all().map_err(|e| Error::io("sync", &tmp, e))?;
        Ok(Closed { tmp, dest, digest, cleanup })
    }

    /// Closes and renames into place at once; returns the digest.
    pub fn finish(self) -> Result<ShardDigest> {
        self.close()?.commit()
    }
}

/// A shard written and closed under its temporary name, not yet in place.
pub struct Closed {
    tmp: PathBuf,
    dest: PathBuf,
    pub digest: ShardDigest,
    cleanup: RemoveOnDrop,
}

impl Closed {
    pub fn commit(self) -> Result<ShardDigest> {
        let Closed { tmp, dest, digest, mut cleanup } = self;
        std::fs::rename(&tmp, &dest).map_err(|e| Error::rename(&tmp, &dest, e))?;
        cleanup.0 = None;
        Ok(digest)
    }
}

/// The offsets and values of a list<int32> column with no null lists and no null items.
fn flat_int32_lists(column: &ArrayRef) -> Option<(&[i32], &[i32])> {
    let list = column.as_any().downcast_ref::<ListArray>()?;
    let values = list.values().as_any().downcast_ref::<Int32Array>()?;
    if list.null_count() > 0 || values.null_count() > 0 {
        return None;
    }
    let offsets = list.value_offsets();
    let (first, last) = (*offsets.first()? as usize, *offsets.last()? as usize);
    Some((offsets, values.values().get(first..last)?))
}

/// Definition and repetition levels of non-null lists of non-null items, from their offsets:
/// an item has `max_def`, an empty list `max_def - 1`; each list's first entry has rep 0.
pub(crate) fn list_levels(offsets: &[i32], max_def: i16) -> (Vec<i16>, Vec<i16>) {
    let (Some(&first), Some(&last)) = (offsets.first(), offsets.last()) else {
        return (Vec::new(), Vec::new());
    };
    let entries = offsets.len() - 1 + (last - first) as usize;
    let (mut def, mut rep) = (Vec::with_capacity(entries), Vec::with_capacity(entries));
    for w in offsets.windows(2) {
        let len = (w[1] - w[0]) as usize;
        if len == 0 {
            def.push(max_def - 1);
            rep.push(0);
        } else {
            def.resize(def.len() + len, max_def);
            rep.push(0);
            rep.resize(rep.len() + len - 1, 1);
        }
    }
    (def, rep)
}

/// The key-value metadata that says what data a shard holds: `htkit.dataset` (e.g.
/// `argoverse1`) and `htkit.time_base` (the [`TimeBase`] as JSON).
pub fn data_metadata(dataset: DatasetKind, time_base: &TimeBase) -> Vec<KeyValue> {
    vec![KeyValue::new(DATASET_KEY.to_string(), dataset.name().to_string()), KeyValue::new(TIME_BASE_KEY.to_string(), time_base.to_json())]
}

/// Scene-shard writer properties, without a run identity (a shard outside an output).
pub fn scene_writer_properties(zstd_level: i32, row_group_size: usize, dataset: DatasetKind, time_base: &TimeBase) -> WriterProperties {
    writer_properties(&scene_schema(), SCENE_SCHEMA_VERSION, zstd_level, row_group_size, data_metadata(dataset, time_base))
}

/// The writer properties of a scene shard of an output whose identity is `run`: with it in
/// the key-value metadata (`htkit.run_identity`, [`RunIdentity`]).
pub fn scene_shard_properties(
    zstd_level: i32,
    row_group_size: usize,
    dataset: DatasetKind,
    time_base: &TimeBase,
    run: &RunIdentity,
) -> WriterProperties {
    let mut data = data_metadata(dataset, time_base);
    data.push(run.metadata());
    writer_properties(&scene_schema(), SCENE_SCHEMA_VERSION, zstd_level, row_group_size, data)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn list_levels_from_offsets() {
        // Rows [7, 8], [], [1, 2, 3]: items carry max_def, the empty list max_def - 1, and
        // each list's first entry rep 0.
        let (def, rep) = list_levels(&[0, 2, 2, 5], 1);
        assert_eq!(def, [1, 1, 0, 1, 1, 1]);
        assert_eq!(rep, [0, 1, 0, 0, 1, 1]);
        // A nullable list column has max_def 2; offsets of a slice need not start at 0.
        let (def, rep) = list_levels(&[4, 5, 5], 2);
        assert_eq!((def, rep), (vec![2, 1], vec![0, 0]));
        assert_eq!(list_levels(&[], 1), (vec![], vec![]));
    }

    #[test]
    fn a_sink_dropped_before_finish_leaves_no_partial_file() {
        use arrow_array::Int32Array;
        use arrow_schema::{DataType, Field, Schema};
        let dir = std::env::temp_dir().join(format!("htkit-sink-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let schema = Arc::new(Schema::new(vec![Field::new("x", DataType::Int32, false)]));
        let batch = RecordBatch::try_new(schema.clone(), vec![Arc::new(Int32Array::from(vec![1, 2, 3]))]).unwrap();
        let dest = dir.join("a.parquet");
        let mut sink = ParquetSink::create(&dest, schema.clone(), WriterProperties::builder().build()).unwrap();
        sink.write(&batch).unwrap();
        assert!(partial_path(&dest).exists());
        drop(sink);
        assert!(!partial_path(&dest).exists() && !dest.exists(), "a failed write leaves nothing");
        let mut sink = ParquetSink::create(&dest, schema, WriterProperties::builder().build()).unwrap();
        sink.write(&batch).unwrap();
        let digest = sink.finish().unwrap();
        assert!(dest.exists() && !partial_path(&dest).exists());
        assert_eq!(digest, ShardDigest::of(&std::fs::read(&dest).unwrap()), "the digest is the file's");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
