//! htkit's file formats: Parquet schemas as data, the scene and label row codecs, readers and
//! writers, shard digests, the typed manifests of output directories, and eval's agent rows
//! and part files.
pub mod digest;
pub mod eval_part;
pub mod eval_report;
pub mod eval_rows;
pub mod labels;
pub mod manifest;
pub mod motion_submission;
pub mod predictions;
pub mod reader;
pub mod scene_details;
pub mod scenes;
pub mod schema;
pub mod submission;
pub mod writer;
