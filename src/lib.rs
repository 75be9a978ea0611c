//! htkit: Argoverse preprocessing, auto-labelling and evaluation for motion forecasting.
//!
//! Data flows one way, and every module imports only from the layers below its own (a test,
//! `tests/layers.rs`, fails on an import that points up):
//!
//! | layer | modules | what |
//! | --- | --- | --- |
//! | 6 | [`cmd`] | subcommands: usage, arguments, exit codes |
//! | 5 | [`jobs`] | preprocess, label, eval and check runs: inputs, shards, manifests, partitions, resumption, progress |
//! | 4 | [`shard`], [`eval`] | Parquet formats (readers, writers, schemas as data); metrics, noise, scoring, reports |
//! | 3 | [`label`], [`predict`] | maneuver and lane-decision labels; model inputs, baselines, ONNX |
//! | 2 | [`scene`] | scene frame, agents, lane vectors, the 16 relations |
//! | 1 | [`map`], [`sequence`] | readers: vector-map XML, sequence CSV |
//! | 0 | [`util`], [`config`], [`error`], [`rejection`], [`maneuver`] | geometry, hashing, atomic files; thresholds; errors; rejected inputs; the class order |

pub mod cmd;
pub mod config;
pub mod error;
pub mod eval;
pub mod jobs;
pub mod label;
pub mod maneuver;
pub mod map;
pub mod predict;
pub mod rejection;
pub mod render;
pub mod scene;
pub mod sequence;
pub mod shard;
pub mod util;
