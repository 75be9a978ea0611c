//! htkit's file formats: Parquet schemas as data, the scene and label row codecs, readers and
//! writers, shard digests and the typed manifests of output directories.
pub mod digest;
pub mod labels;
pub mod manifest;
pub mod reader;
pub mod scenes;
pub mod schema;
pub mod writer;
