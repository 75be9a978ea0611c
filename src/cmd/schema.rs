//! `htkit schema`: print a shard schema as JSON (the source of `schemas/*.schema.json`).
pub const USAGE: &str = "\
Prints the machine-readable schema of a shard kind, as committed under schemas/.

Usage:
    htkit schema scene";

use clap::Args as ClapArgs;

use crate::shard::schema::{SCENE_COLUMNS, SCENE_SCHEMA_VERSION, schema_json};

#[derive(ClapArgs, Debug, Clone)]
#[command(about = "Print a shard schema as JSON", long_about = USAGE)]
pub struct Args {
    /// scene
    pub kind: String,
}

/// The JSON text of a schema kind.
pub fn schema_text(kind: &str) -> Result<String, String> {
    let v = match kind {
        "scene" => schema_json(SCENE_SCHEMA_VERSION, SCENE_COLUMNS),
        other => return Err(format!("unknown schema `{other}` (expected scene)")),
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
        let path = concat!(env!("CARGO_MANIFEST_DIR"), "/schemas/scene.schema.json");
        let committed = std::fs::read_to_string(path).expect("schemas/scene.schema.json");
        assert_eq!(committed, super::schema_text("scene").unwrap(), "run `htkit schema scene > schemas/scene.schema.json`");
    }
}
