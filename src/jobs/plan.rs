//! The shard plan of a preprocess output: which inputs each shard holds. A first run cuts the
//! sorted inputs into shards of `scenes_per_shard`; a later run over the same directory keeps
//! every planned shard as it is and puts the inputs no shard holds yet into new shards after
//! them, so a nightly run over a growing directory processes only what arrived and never
//! rewrites a finished shard. The plan lives in `manifest.json` (`shards[i].files`).

use std::collections::HashSet;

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
    fn inputs_that_went_away_are_refused_with_examples() {
        let first = plan(&[], &names(&["1", "2", "3"]), 2, name).unwrap();
        let err = plan(&first, &names(&["1", "4"]), 2, name).unwrap_err();
        assert_eq!(err.count, 2);
        assert_eq!(err.examples, [("s0".to_string(), "2".to_string()), ("s1".to_string(), "3".to_string())]);
    }
}
