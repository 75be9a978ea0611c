//! The neutral sequence: what every dataset reader (`dataset::av1`, …) produces and every stage
//! above it consumes. It carries its time base and the name of the dataset it came from, so
//! nothing below the readers needs to know either.

use crate::timebase::TimeBase;

#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum ObjectClass {
    /// The target agent of the sequence (Argoverse 1's AGENT, Argoverse 2's focal track).
    Agent,
    /// The ego vehicle.
    Av,
    Others,
}

impl ObjectClass {
    /// The class code used in shards and in the agent feature a_t: AGENT 0, AV 1, OTHERS 2.
    pub fn code(self) -> i8 {
        match self {
            ObjectClass::Agent => 0,
            ObjectClass::Av => 1,
            ObjectClass::Others => 2,
        }
    }

    pub fn from_code(code: i8) -> Option<Self> {
        match code {
            0 => Some(ObjectClass::Agent),
            1 => Some(ObjectClass::Av),
            2 => Some(ObjectClass::Others),
            _ => None,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            ObjectClass::Agent => "AGENT",
            ObjectClass::Av => "AV",
            ObjectClass::Others => "OTHERS",
        }
    }
}

/// One track of a sequence, indexed by step (`time_base.steps_total()` entries), in city
/// coordinates.
#[derive(Debug, Clone)]
pub struct Track {
    pub id: String,
    pub class: ObjectClass,
    pub pos: Vec<[f64; 2]>,
    pub valid: Vec<bool>,
}

impl Track {
    /// A track with no observed step.
    pub fn empty(id: &str, class: ObjectClass, steps: usize) -> Track {
        Track { id: id.to_string(), class, pos: vec![[0.0; 2]; steps], valid: vec![false; steps] }
    }

    /// A track from a function of the step index (None: not observed at that step).
    pub fn from_fn(id: &str, class: ObjectClass, steps: usize, at: impl Fn(usize) -> Option<[f64; 2]>) -> Track {
        let mut t = Track::empty(id, class, steps);
        for f in 0..steps {
            if let Some(p) = at(f) {
                t.pos[f] = p;
                t.valid[f] = true;
            }
        }
        t
    }
}

/// One sequence as a dataset reader produced it, in city coordinates.
#[derive(Debug, Clone)]
pub struct Sequence {
    /// The sequence id within its split (AV1: the file stem).
    pub id: String,
    pub city: String,
    /// Observed times in seconds, ascending; `timestamps[f]` is step `f`. From
    /// `time_base.history_steps` (a test-split sequence: history only) to `steps_total()`.
    pub timestamps: Vec<f64>,
    /// In the order of first appearance in the input.
    pub tracks: Vec<Track>,
    pub time_base: TimeBase,
}

impl Sequence {
    pub fn num_frames(&self) -> usize {
        self.timestamps.len()
    }

    pub fn agent(&self) -> Option<&Track> {
        self.tracks.iter().find(|t| t.class == ObjectClass::Agent)
    }
}
