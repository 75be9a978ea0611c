//! Parquet shards: schemas as data, writers and readers.
pub mod digest;
pub mod reader;
pub mod schema;
pub mod labels;
pub mod writer;
