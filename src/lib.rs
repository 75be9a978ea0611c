//! htkit: Argoverse preprocessing, auto-labelling and evaluation for motion forecasting.
//!
//! Data flows one way: readers ([`sequence`], [`map`]) produce typed sequences and maps; pure
//! functions ([`scene`]) turn them into scenes; writers ([`shard`]) put them into Parquet.
//! The subcommands in [`cmd`] wire these together as batch jobs ([`batch`]).

pub mod batch;
pub mod cmd;
pub mod config;
pub mod eval;
pub mod geometry;
pub mod label;
pub mod map;
pub mod predict;
pub mod progress;
pub mod rejection;
pub mod scene;
pub mod sequence;
pub mod shard;
