//! `htkit schema`: print a shard schema as JSON (the source of `schemas/*.schema.json`).
pub const ABOUT: &str = "\
Prints the machine-readable schema of a shard kind, as committed under schemas/.";

/// The synopsis (clap prints it after "Usage:").
pub const USAGE: &str = "\
htkit schema scene|label|eval_agents|eval_part|model";

pub const DETAILS: &str = "\
`model` is the ONNX model contract (schemas/model.contract.json). Example:
    htkit schema label > label.schema.json";

use clap::Args as ClapArgs;

use crate::error::{Error, Result};
use crate::shard::schema::{
    EVAL_AGENT_COLUMNS, EVAL_AGENT_SCHEMA_VERSION, EVAL_PART_COLUMNS, EVAL_PART_SCHEMA_VERSION, LABEL_COLUMNS, LABEL_NAN_COLUMNS,
    LABEL_SCHEMA_VERSION, LABEL_VALUE_BOUNDS, SCENE_COLUMNS, SCENE_DETAIL_COLUMNS, SCENE_SCHEMA_VERSION, SCENE_VALUE_BOUNDS, schema_json,
};

/// What the scene schema says of a detail column: written by some datasets only.
const DETAILS_WRITTEN: &str = "where the dataset provides it (WOMD); a shard has every detail column or none";
use crate::util::fs::pretty_json;

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Print a shard schema as JSON", long_about = ABOUT, override_usage = USAGE, after_long_help = DETAILS)]
pub struct Args {
    /// scene, label, eval_agents, eval_part or model
    pub kind: String,
}

/// The JSON text of a schema kind.
pub(crate) fn schema_text(kind: &str) -> Result<String> {
    let v = match kind {
        "scene" => {
            let mut v = schema_json(SCENE_SCHEMA_VERSION, "one row per scene", SCENE_COLUMNS, SCENE_VALUE_BOUNDS, &[]);
            let details = schema_json(SCENE_SCHEMA_VERSION, "", SCENE_DETAIL_COLUMNS, SCENE_VALUE_BOUNDS, &[]);
            if let (Some(all), Some(more)) = (v["columns"].as_array_mut(), details["columns"].as_array()) {
                all.extend(more.iter().cloned().map(|mut c| {
                    c["written"] = serde_json::json!(DETAILS_WRITTEN);
                    c
                }));
            }
            v
        }
        "label" => {
            schema_json(LABEL_SCHEMA_VERSION, "one row per agent of each scene", LABEL_COLUMNS, LABEL_VALUE_BOUNDS, LABEL_NAN_COLUMNS)
        }
        "eval_agents" => {
            schema_json(EVAL_AGENT_SCHEMA_VERSION, "one row per scored agent and run (model, noise level)", EVAL_AGENT_COLUMNS, &[], &[])
        }
        "eval_part" => schema_json(
            EVAL_PART_SCHEMA_VERSION,
            "one row per scored agent and run of an eval part, in (shard, run) order",
            EVAL_PART_COLUMNS,
            &[],
            &[],
        ),
        "model" => crate::predict::contract::contract_json(),
        other => return Err(Error::usage(format!("unknown schema `{other}` (expected scene, label, eval_agents, eval_part or model)"))),
    };
    Ok(String::from_utf8_lossy(&pretty_json(&v)?).into_owned() + "\n")
}

pub fn run(args: &Args) -> Result<i32> {
    print!("{}", schema_text(&args.kind)?);
    Ok(0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn committed_schema_files_match_the_code() {
        for (kind, file) in [
            ("scene", "scene.schema.json"),
            ("label", "label.schema.json"),
            ("eval_agents", "eval_agents.schema.json"),
            ("eval_part", "eval_part.schema.json"),
            ("model", "model.contract.json"),
        ] {
            let path = format!("{}/schemas/{file}", env!("CARGO_MANIFEST_DIR"));
            let committed = std::fs::read_to_string(&path).expect("committed schema file");
            assert_eq!(committed, super::schema_text(kind).unwrap(), "run `htkit schema {kind} > schemas/{file}`");
        }
    }
}
