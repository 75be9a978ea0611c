//! The time base of a dataset (docs/reference.md §2.5): how many
//! steps of history and of future a sequence has, and what one step is. It is a property of the
//! data, set by the dataset reader, carried by every sequence and scene, and written into every
//! shard's metadata and every manifest; no stage below the readers assumes a number of frames.
//!
//! Argoverse 1: 20 + 30 frames, an irregular tick (a frame is the rank of a distinct timestamp;
//! nominally 0.1 s). Argoverse 2: 50 + 60 steps, a regular 0.1 s tick. t = 0 is the last history
//! step. Thresholds stated in seconds become steps through the nominal tick
//! ([`TimeBase::steps`]).

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result};

/// What one step is.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case", tag = "kind")]
pub enum Tick {
    /// Steps are the ranks of the distinct timestamps; the real times travel with the data
    /// (a scene's `timestamps`). `nominal_seconds` is the intended tick.
    ByRank { nominal_seconds: f64 },
    /// Step k is at k × `seconds`.
    Regular { seconds: f64 },
}

/// History and future steps and the tick of a dataset.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct TimeBase {
    /// Steps of history, t = 0 included (t_hst).
    pub history_steps: usize,
    /// Steps of future after t = 0 (t_fut).
    pub future_steps: usize,
    pub tick: Tick,
}

impl TimeBase {
    pub const fn new(history_steps: usize, future_steps: usize, tick: Tick) -> TimeBase {
        TimeBase { history_steps, future_steps, tick }
    }

    /// Steps of a whole sequence, history and future.
    pub fn steps_total(&self) -> usize {
        self.history_steps + self.future_steps
    }

    /// Index of the step at t = 0, the last of the history.
    pub fn t0(&self) -> usize {
        self.history_steps - 1
    }

    /// The nominal duration of one step, s.
    pub fn nominal_tick(&self) -> f64 {
        match self.tick {
            Tick::ByRank { nominal_seconds } => nominal_seconds,
            Tick::Regular { seconds } => seconds,
        }
    }

    /// A duration in seconds as a whole number of steps of the nominal tick (nearest; 1.0 s is
    /// 10 steps at 10 Hz).
    pub fn steps(&self, seconds: f64) -> usize {
        (seconds / self.nominal_tick()).round().max(0.0) as usize
    }

    /// The steps of the history, t = 0 included.
    pub fn history(&self) -> std::ops::Range<usize> {
        0..self.history_steps
    }

    /// The steps of the future.
    pub fn future(&self) -> std::ops::Range<usize> {
        self.history_steps..self.steps_total()
    }

    /// One line for messages: `20 + 30 steps, tick by timestamp rank (nominal 0.1 s)`.
    pub fn describe(&self) -> String {
        let tick = match self.tick {
            Tick::ByRank { nominal_seconds } => format!("tick by timestamp rank (nominal {nominal_seconds} s)"),
            Tick::Regular { seconds } => format!("regular {seconds} s tick"),
        };
        format!("{} + {} steps, {tick}", self.history_steps, self.future_steps)
    }

    /// The time base as the JSON text stored in shard metadata (`htkit.time_base`).
    pub fn to_json(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Checks that the counts are usable: at least one history step, at least one future step.
    pub fn validate(&self) -> Result<()> {
        let tick = self.nominal_tick();
        if self.history_steps == 0 || self.future_steps == 0 {
            return Err(Error::data(format!("time base {}: expected at least one history and one future step", self.describe())));
        }
        if !(tick > 0.0 && tick.is_finite()) {
            return Err(Error::data(format!("time base {}: expected a positive tick", self.describe())));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEN_HZ: Tick = Tick::ByRank { nominal_seconds: 0.1 };

    #[test]
    fn steps_and_ranges_follow_the_counts() {
        let tb = TimeBase { history_steps: 20, future_steps: 30, tick: TEN_HZ };
        assert_eq!((tb.steps_total(), tb.t0()), (50, 19));
        assert_eq!((tb.history(), tb.future()), (0..20, 20..50));
        // Seconds to steps at 10 Hz, including values that are not exact in binary.
        assert_eq!([tb.steps(0.5), tb.steps(1.0), tb.steps(2.0), tb.steps(0.2), tb.steps(0.04)], [5, 10, 20, 2, 0]);
        let av2 = TimeBase { history_steps: 50, future_steps: 60, tick: Tick::Regular { seconds: 0.1 } };
        assert_eq!((av2.t0(), av2.future()), (49, 50..110));
        assert!(TimeBase { history_steps: 0, ..tb }.validate().is_err());
    }

    #[test]
    fn the_json_names_the_tick() {
        let tb = TimeBase { history_steps: 20, future_steps: 30, tick: TEN_HZ };
        assert_eq!(tb.to_json(), r#"{"history_steps":20,"future_steps":30,"tick":{"kind":"by_rank","nominal_seconds":0.1}}"#);
        assert_eq!(serde_json::from_str::<TimeBase>(&tb.to_json()).unwrap(), tb);
        assert_eq!(tb.describe(), "20 + 30 steps, tick by timestamp rank (nominal 0.1 s)");
    }
}
