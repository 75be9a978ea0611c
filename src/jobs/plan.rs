//! The shard plan of a preprocess output: which inputs each shard holds. A first run cuts the
//! sorted inputs into shards of `scenes_per_shard`; a later run over the same directory keeps
//! every planned shard as it is and puts the inputs no shard holds yet into new shards after
//! them, so a nightly run over a growing directory processes only what arrived and never
//! rewrites a finished shard. The plan lives in `manifest.json` (`shards[i].files`).

use rayon::prelude::*;
use std::collections::HashSet;
use std::path::Path;

use crate::dataset::DatasetSource;
use crate::shard::manifest::InputStamp;

/// One planned shard: its file name and the input file names it holds, in input order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct PlannedShard {
    pub file: String,
    pub inputs: Vec<String>,
}

/// Why a directory cannot continue an earlier plan.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct InputsGone {
    /// (shard, input) pairs of planned inputs that are no longer in the directory (at most 5).
    pub examples: Vec<(String, String)>,
    pub count: usize,
}

/// The plan for `inputs` (file names in input order) given the plan of an earlier run.
/// Inputs of earlier shards must all still be there: an output holds what its inputs were, and
/// a shard is never rewritten; a directory that lost inputs needs a new output.
pub fn plan(
    earlier: &[PlannedShard],
    inputs: &[String],
    per_shard: usize,
    shard_name: impl Fn(usize) -> String,
) -> Result<Vec<PlannedShard>, InputsGone> {
    let present: HashSet<&str> = inputs.iter().map(String::as_str).collect();
    let mut gone = InputsGone { examples: Vec::new(), count: 0 };
    for s in earlier {
        for i in s.inputs.iter().filter(|i| !present.contains(i.as_str())) {
            gone.count += 1;
            if gone.examples.len() < 5 {
                gone.examples.push((s.file.clone(), i.clone()));
            }
        }
    }
    if gone.count > 0 {
        return Err(gone);
    }
    let planned: HashSet<&str> = earlier.iter().flat_map(|s| s.inputs.iter().map(String::as_str)).collect();
    let new: Vec<&String> = inputs.iter().filter(|i| !planned.contains(i.as_str())).collect();
    let mut out = earlier.to_vec();
    for chunk in new.chunks(per_shard.max(1)) {
        out.push(PlannedShard { file: shard_name(out.len()), inputs: chunk.iter().map(|s| s.to_string()).collect() });
    }
    Ok(out)
}

/// The size and modification time (nanoseconds since the Unix epoch) of `dir/file` now,
/// through links; 0 and 0 when it is missing (an Argoverse 2 folder without its map: the input
/// is rejected, and a map added later shows as a change).
pub fn stamp(dir: &Path, file: &str) -> (u64, u64) {
    let Ok(meta) = std::fs::metadata(dir.join(file)) else { return (0, 0) };
    let mtime_ns = meta.modified().ok().and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok()).map_or(0, |d| d.as_nanos() as u64);
    (meta.len(), mtime_ns)
}

fn stamp_input(source: &DatasetSource, input: &str) -> InputStamp {
    let files = source.input_files(input).iter().map(|f| stamp(source.input_dir(), f)).collect();
    InputStamp { input: input.to_string(), files }
}

/// The stamps of `inputs`, in input order (in parallel: one stat per file).
pub fn stamps(source: &DatasetSource, inputs: &[String]) -> Vec<InputStamp> {
    inputs.par_iter().map(|i| stamp_input(source, i)).collect()
}

/// The files (relative to the input directory) of the `recorded` inputs whose size or
/// modification time is not what was recorded.
pub fn changed(source: &DatasetSource, recorded: &[InputStamp]) -> Vec<String> {
    let changed: Vec<Vec<String>> = recorded
        .par_iter()
        .map(|r| {
            let now = stamp_input(source, &r.input);
            let files = source.input_files(&r.input);
            if now.files.len() != r.files.len() {
                return files;
            }
            files.into_iter().zip(now.files.iter().zip(&r.files)).filter(|(_, (a, b))| a != b).map(|(f, _)| f).collect()
        })
        .collect();
    changed.into_iter().flatten().collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(v: &[&str]) -> Vec<String> {
        v.iter().map(|s| s.to_string()).collect()
    }

    fn name(i: usize) -> String {
        format!("s{i}")
    }

    #[test]
    fn a_first_plan_cuts_the_inputs_in_order() {
        let p = plan(&[], &names(&["1", "2", "3", "4", "5"]), 2, name).unwrap();
        let got: Vec<(&str, Vec<String>)> = p.iter().map(|s| (s.file.as_str(), s.inputs.clone())).collect();
        assert_eq!(got, [("s0", names(&["1", "2"])), ("s1", names(&["3", "4"])), ("s2", names(&["5"]))]);
        assert!(plan(&[], &[], 2, name).unwrap().is_empty());
    }

    #[test]
    fn new_inputs_go_into_new_shards_and_planned_ones_stay() {
        let first = plan(&[], &names(&["10", "20", "30"]), 2, name).unwrap();
        // 15 sorts between planned inputs; it still goes into a new shard, after the others.
        let grown = plan(&first, &names(&["10", "15", "20", "30", "40", "50"]), 2, name).unwrap();
        assert_eq!(&grown[..2], &first[..]);
        assert_eq!(grown[2], PlannedShard { file: "s2".into(), inputs: names(&["15", "40"]) });
        assert_eq!(grown[3], PlannedShard { file: "s3".into(), inputs: names(&["50"]) });
        // Planning again with the same inputs changes nothing (concurrent partitions agree).
        assert_eq!(plan(&grown, &names(&["10", "15", "20", "30", "40", "50"]), 2, name).unwrap(), grown);
    }

    #[test]
    fn an_input_edited_in_place_shows_in_its_stamp() {
        let dir = std::env::temp_dir().join(format!("htkit-stamp-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("1.in"), b"abc").unwrap();
        let source = DatasetSource::argoverse1(dir.clone(), dir.clone());
        let recorded = stamps(&source, &names(&["1.in", "2.in"]));
        assert_eq!((recorded[0].files[0].0, recorded[1].files[0]), (3, (0, 0)), "a missing file is 0, 0");
        assert!(changed(&source, &recorded).is_empty());
        std::fs::write(dir.join("1.in"), b"abcd").unwrap();
        assert_eq!(changed(&source, &recorded), ["1.in"]);
        // Both files of an Argoverse 2 input are stamped.
        let av2 = DatasetSource::argoverse2(dir.clone());
        assert_eq!(stamps(&av2, &names(&["x"]))[0].files.len(), 2);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn inputs_that_went_away_are_refused_with_examples() {
        let first = plan(&[], &names(&["1", "2", "3"]), 2, name).unwrap();
        let err = plan(&first, &names(&["1", "4"]), 2, name).unwrap_err();
        assert_eq!(err.count, 2);
        assert_eq!(err.examples, [("s0".to_string(), "2".to_string()), ("s1".to_string(), "3".to_string())]);
    }
}
