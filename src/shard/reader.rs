//! Reading htkit's Parquet files: streams of record batches (from a file, or bytes already
//! checked against their digest), typed columns and nested lists with their shapes checked.
//! What the rows mean is decoded by [`super::scenes`] and [`super::labels`].

use arrow_array::{Array, ListArray, RecordBatch};
use bytes::Bytes;
use parquet::arrow::arrow_reader::{ArrowReaderOptions, ParquetRecordBatchReaderBuilder};
use parquet::file::reader::ChunkReader;
use std::fs::File;
use std::path::Path;

use super::digest::read_verified;
use super::manifest::{RUN_IDENTITY_KEY, RunIdentity};
use super::schema::ColumnSpec;
use crate::error::{Context, Error, Result};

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
    let builder = ParquetRecordBatchReaderBuilder::try_new(source).map_err(|e| Error::data(format!("not a readable Parquet file: {e}")))?;
    stream_from_builder(builder, batch_size, columns)
}

fn stream_from_builder<R: ChunkReader + 'static>(
    builder: ParquetRecordBatchReaderBuilder<R>,
    batch_size: usize,
    columns: Option<&[&str]>,
) -> Result<impl Iterator<Item = Result<RecordBatch>>> {
    let mut builder = builder.with_batch_size(batch_size);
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

/// A shard of an htkit output (`dir/file`), read whole and checked before anything is
/// decoded: its report's run identity against the manifest of `dir` ([`RunIdentity`]), then
/// the file against the digest in its report ([`super::digest`]).
pub fn open_shard(dir: &Path, file: &str) -> Result<Bytes> {
    let path = dir.join(file);
    if !path.is_file() {
        return Err(Error::Data { path: Some(path), message: "shard missing (its job not finished for it?)".into() });
    }
    let report_path = dir.join(report_name(file));
    let report = crate::util::fs::read_json(&report_path)?;
    RunIdentity::of_dir(dir)?.check_report(report.get("run_identity"), &path)?;
    let digest = super::digest::digest_in_report(&report_path)?;
    read_verified(&path, &digest)
}

/// The run identity a Parquet file's key-value metadata carries ([`RUN_IDENTITY_KEY`]).
pub fn metadata_run_identity(metadata: &parquet::file::metadata::ParquetMetaData) -> Option<String> {
    let kv = metadata.file_metadata().key_value_metadata()?;
    kv.iter().find(|k| k.key == RUN_IDENTITY_KEY).and_then(|k| k.value.clone())
}

/// Checks the run identity in the footer of the shard `dir/file` (read from the file: two
/// small reads) against the manifest of `dir`: how a rerun tells that a shard in place is
/// this output's before keeping it as finished.
pub fn check_shard_footer(dir: &Path, file: &str) -> Result<()> {
    let path = dir.join(file);
    let f = File::open(&path).map_err(|e| Error::io("open", &path, e))?;
    let metadata = parquet::file::metadata::ParquetMetaDataReader::new()
        .parse_and_finish(&f)
        .map_err(|e| Error::Data { path: Some(path.clone()), message: format!("not a readable Parquet file: {e}") })?;
    RunIdentity::of_dir(dir)?.check_metadata(metadata_run_identity(&metadata).as_deref(), &path)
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
    let builder = ParquetRecordBatchReaderBuilder::try_new(bytes)
        .map_err(|e| Error::data(format!("not a readable Parquet file: {e}")))
        .in_file(&path)?;
    RunIdentity::of_dir(dir)?.check_metadata(metadata_run_identity(builder.metadata()).as_deref(), &path)?;
    let batches = stream_from_builder(builder, batch_size, columns).in_file(&path)?;
    Ok(batches.map(move |b| b.in_file(&path)))
}

/// Every batch of a checked shard.
pub fn read_shard(dir: &Path, file: &str) -> Result<Vec<RecordBatch>> {
    stream_shard(dir, file, 1024, None)?.collect()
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

/// The short type name (`float32`, `string`, …) of the Arrow array type `T`, as
/// [`super::schema::type_name`] writes it, for messages.
fn array_type_name<T: 'static>() -> &'static str {
    use arrow_array::{BooleanArray, Float32Array, Float64Array, Int8Array, Int32Array, Int64Array, StringArray};
    use std::any::TypeId;
    let names = [
        (TypeId::of::<Float32Array>(), "float32"),
        (TypeId::of::<Float64Array>(), "float64"),
        (TypeId::of::<Int8Array>(), "int8"),
        (TypeId::of::<Int32Array>(), "int32"),
        (TypeId::of::<Int64Array>(), "int64"),
        (TypeId::of::<BooleanArray>(), "bool"),
        (TypeId::of::<StringArray>(), "string"),
        (TypeId::of::<ListArray>(), "a list"),
    ];
    names.into_iter().find(|(t, _)| *t == TypeId::of::<T>()).map_or("another type", |(_, n)| n)
}

/// A column of a batch by name, downcast to `T`; another type is named with the one expected.
pub fn column<'a, T: 'static>(batch: &'a RecordBatch, name: &str) -> Result<&'a T> {
    batch.column_by_name(name).ok_or_else(|| Error::data(format!("column `{name}` is missing")))?.as_any().downcast_ref::<T>().ok_or_else(
        || {
            let found = batch.column_by_name(name).map(|c| super::schema::type_name(c.data_type())).unwrap_or_default();
            Error::data(format!("column `{name}` has type {found}, expected {} (schemas/README.md)", array_type_name::<T>()))
        },
    )
}

fn as_list<'a>(arr: &'a dyn Array, name: &str) -> Result<&'a ListArray> {
    arr.as_any()
        .downcast_ref::<ListArray>()
        .ok_or_else(|| Error::data(format!("column `{name}` holds {} where a list is expected", super::schema::type_name(arr.data_type()))))
}

fn child<'a, T: 'static>(list: &'a ListArray, name: &str) -> Result<&'a T> {
    list.values().as_any().downcast_ref::<T>().ok_or_else(|| {
        Error::data(format!(
            "column `{name}` has items of type {}, expected {} (schemas/README.md)",
            super::schema::type_name(list.values().data_type()),
            array_type_name::<T>()
        ))
    })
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

    /// The flat value indices of row `r`'s scalars (its items are contiguous).
    pub fn row_span(&self, r: usize) -> std::ops::Range<usize> {
        let items = self.row(r);
        self.base(items.start)..self.base(items.start) + items.len() * self.per_item
    }
}

/// Reads every batch of a checked shard and decodes it with `decode`; errors name the shard.
pub fn read_all<T>(dir: &Path, file: &str, decode: fn(&RecordBatch) -> Result<Vec<T>>) -> Result<Vec<T>> {
    let mut out = Vec::new();
    for b in read_shard(dir, file)? {
        out.extend(decode(&b).in_file(&dir.join(file))?);
    }
    Ok(out)
}
