//! Rejected inputs: what was refused, where, and why.
//!
//! A rejection never stops a run. Every stage collects them, lists them in its output
//! directory (`rejections.tsv`) and in its summary, and exits with status 1 when any exist.

use serde::{Deserialize, Serialize};
use std::fmt;

/// Why an input was rejected: what went wrong, whichever dataset's reader found it (the
/// message and the input name the format and the place). The `code` strings are stable and
/// machine-readable.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize, PartialOrd, Ord)]
#[serde(rename_all = "snake_case")]
pub enum RejectKind {
    /// The file could not be read.
    Io,
    /// A sequence file that cannot be read as its format's: a wrong header or field count (a
    /// truncated file), an unparsable number or class, not the file type, a required column
    /// missing, a value of the wrong type or outside its range (a timestep outside the time
    /// base, a track's type changing); the message names the row or line.
    MalformedSequence,
    /// A coordinate or timestamp is NaN or infinite.
    NonFinite,
    /// No target track (Argoverse 1: the AGENT; Argoverse 2: the focal track), more than one,
    /// or the target is not observed at t = 0.
    NoTarget,
    /// Fewer steps than the time base's history (Argoverse 1: 20 distinct timestamps).
    TooFewFrames,
    /// More steps than the time base's history and future (Argoverse 1: 50 timestamps).
    TooManyFrames,
    /// A finite value outside its plausible range: a position beyond ±1e7 m, a speed beyond
    /// 100 m/s, a heading beyond ±2π, a timestamp beyond ±1e10 s (`dataset::MAX_*`).
    OutOfRange,
    /// Two rows for the same track at the same timestamp (Argoverse 2: timestep).
    DuplicateRow,
    /// CITY_NAME is not one of the known cities (PIT, MIA).
    UnknownCity,
    /// No map for the sequence: Argoverse 1, the map directory lacks its city's vector map;
    /// Argoverse 2, the scenario folder lacks its map file.
    MissingMap,
    /// A map way names a node the map does not define (the lane is dropped).
    MissingNode,
    /// A map way has fewer than two nodes (the lane is dropped).
    DegenerateLane,
    /// A scene or label shard could not be read.
    BadShard,
    /// A map file that is not a usable map (not its format, a lane without centerline and
    /// boundaries, an unknown lane type, …): the sequence is rejected, the others go on.
    MalformedMap,
    /// A record of a file of many (a TFRecord) that fails its checksum, ends early, or is not
    /// the format's message (the tf.Example flavour of WOMD, named); the message says whether
    /// the records after it are still read.
    CorruptRecord,
}

impl RejectKind {
    pub fn code(self) -> &'static str {
        match self {
            RejectKind::Io => "io",
            RejectKind::MalformedSequence => "malformed_sequence",
            RejectKind::NonFinite => "non_finite",
            RejectKind::NoTarget => "no_target",
            RejectKind::TooFewFrames => "too_few_frames",
            RejectKind::TooManyFrames => "too_many_frames",
            RejectKind::OutOfRange => "out_of_range",
            RejectKind::DuplicateRow => "duplicate_row",
            RejectKind::UnknownCity => "unknown_city",
            RejectKind::MissingMap => "missing_map",
            RejectKind::MissingNode => "missing_node",
            RejectKind::DegenerateLane => "degenerate_lane",
            RejectKind::BadShard => "bad_shard",
            RejectKind::MalformedMap => "malformed_map",
            RejectKind::CorruptRecord => "corrupt_record",
        }
    }
}

/// One rejected input: a sequence file (with the line at fault where there is one), a map
/// lane (with its lane id) or a shard.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Rejection {
    pub input: String,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub line: Option<u64>,
    #[serde(skip_serializing_if = "Option::is_none", default)]
    pub lane_id: Option<i64>,
    pub kind: RejectKind,
    pub message: String,
}

impl Rejection {
    pub fn new(input: impl Into<String>, kind: RejectKind, message: impl Into<String>) -> Self {
        Rejection { input: input.into(), line: None, lane_id: None, kind, message: message.into() }
    }

    pub fn at_line(mut self, line: u64) -> Self {
        self.line = Some(line);
        self
    }

    pub fn at_lane(mut self, lane_id: i64) -> Self {
        self.lane_id = Some(lane_id);
        self
    }

    /// One tab-separated row: input, line, lane_id, kind, message.
    pub fn tsv_row(&self) -> String {
        let opt = |v: Option<String>| v.unwrap_or_default();
        format!(
            "{}\t{}\t{}\t{}\t{}",
            self.input,
            opt(self.line.map(|l| l.to_string())),
            opt(self.lane_id.map(|l| l.to_string())),
            self.kind.code(),
            self.message.replace(['\t', '\n'], " ")
        )
    }

    pub const TSV_HEADER: &'static str = "input\tline\tlane_id\treason\tmessage";
}

impl fmt::Display for Rejection {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.input)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
        }
        if let Some(lane) = self.lane_id {
            write!(f, " (lane {lane})")?;
        }
        write!(f, ": {}: {}", self.kind.code(), self.message)
    }
}
/// At most this many characters of an input line or field go into a message (a 20 MB line once went
/// whole into rejections.tsv and report.json).
pub const EXCERPT_CHARS: usize = 120;

/// The start of `line` for a message, with the number of characters left out; control
/// characters shown escaped, so nothing invisible hides in a message.
pub fn excerpt(line: &str) -> String {
    let n = line.chars().count();
    let shown: String = line
        .chars()
        .take(EXCERPT_CHARS)
        .flat_map(|c| if c.is_control() { c.escape_default().collect::<Vec<_>>() } else { vec![c] })
        .collect();
    if n > EXCERPT_CHARS { format!("{shown}… ({} more characters)", n - EXCERPT_CHARS) } else { shown }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_are_the_serialised_names() {
        use RejectKind::*;
        let all = [
            Io,
            MalformedSequence,
            NonFinite,
            NoTarget,
            TooFewFrames,
            TooManyFrames,
            OutOfRange,
            DuplicateRow,
            UnknownCity,
            MissingMap,
            MissingNode,
            DegenerateLane,
            BadShard,
            MalformedMap,
            CorruptRecord,
        ];
        for k in all {
            assert_eq!(serde_json::to_value(k).unwrap(), k.code(), "{k:?}");
        }
        assert_eq!([MalformedSequence.code(), MalformedMap.code(), NoTarget.code()], ["malformed_sequence", "malformed_map", "no_target"]);
    }
}
