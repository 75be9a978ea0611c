//! `htkit schema`: print a shard schema as JSON (the source of `schemas/*.schema.json`).
pub const USAGE: &str = "\
Prints the machine-readable schema of a shard kind, as committed under schemas/.

Usage:
    htkit schema scene|label";

use clap::Args as ClapArgs;

use crate::shard::schema::{LABEL_COLUMNS, LABEL_SCHEMA_VERSION, SCENE_COLUMNS, SCENE_SCHEMA_VERSION, schema_json};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Print a shard schema as JSON", long_about = USAGE)]
pub struct Args {
    /// scene or label
    pub kind: String,
}

/// The JSON text of a schema kind.
pub fn schema_text(kind: &str) -> Result<String, String> {
    let v = match kind {
        "scene" => schema_json(SCENE_SCHEMA_VERSION, SCENE_COLUMNS),
        "label" => schema_json(LABEL_SCHEMA_VERSION, LABEL_COLUMNS),
        other => return Err(format!("unknown schema `{other}` (expected scene or label)")),
    };
    Ok(serde_json::to_string_pretty(&v).map_err(|e| e.to_string())? + "\n")
}

pub fn run(args: &Args) -> Result<i32, String> {
    print!("{}", schema_text(&args.kind)?);
    Ok(0)
}

#[cfg(test)]
mod tests {
    #[test]
    fn committed_schema_files_match_the_code() {
        for kind in ["scene", "label"] {
            let path = format!("{}/schemas/{kind}.schema.json", env!("CARGO_MANIFEST_DIR"));
            let committed = std::fs::read_to_string(&path).expect("committed schema file");
            assert_eq!(committed, super::schema_text(kind).unwrap(), "run `htkit schema {kind} > schemas/{kind}.schema.json`");
        }
    }
}
