//! Waymo Open Motion Dataset (docs/reference.md §7): a directory of Scenario TFRecord files
//! (`training.tfrecord-00000-of-01000`, …), each holding many scenarios, one per record.
//!
//! | file | holds |
//! | --- | --- |
//! | [`tfrecord`] | the record framing and its CRC-32C checks: records one at a time from any reader |
//! | [`proto`] | htkit's own prost messages for `Scenario` and the map, from the `.proto` field numbers |

#![warn(missing_docs)]

pub mod proto;
pub mod tfrecord;
