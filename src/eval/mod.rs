//! Scoring: metrics (pure), input noise, and the report writers.
pub mod metrics;
pub mod noise;
pub mod report;
