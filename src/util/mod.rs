//! The bottom layer: geometry, hashing and atomic files. Imports nothing of htkit but the
//! error type.
pub mod fs;
pub mod geometry;
pub mod hash;
pub mod num;
pub mod partition;
