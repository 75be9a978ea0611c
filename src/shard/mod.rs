//! Parquet shards: schemas as data, writers and readers.
pub mod digest;
pub mod labels;
pub mod reader;
pub mod schema;
pub mod writer;
