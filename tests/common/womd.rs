//! The shared WOMD data (`../shared/data/womd`): the two real Scenario TFRecords and their
//! scene shards.

use std::path::{Path, PathBuf};

use super::{path_str, read_json, run_htkit, stderr_text};

/// A complete `[submission]` section of `--config`: every field the motion challenge requires.
pub const SUBMISSION_HEADER: &str = "[submission]
account_name = \"me@example.org\"
unique_method_name = \"htkit-cv\"
authors = [\"A. Author\"]
affiliation = \"Lab\"
uses_lidar_data = false
uses_camera_data = false
uses_public_model_pretraining = false
num_model_parameters = \"0K\"
";

/// The two shared Scenario TFRecords (the third shared file is the tf.Example flavour).
pub const FILES: [&str; 2] = ["motion_data_one_scenario.tfrecord", "womd_scenario_input.tfrecord"];

/// `../shared/data/womd` beside the repository, or None (the test is skipped, saying so).
pub fn womd_data() -> Option<PathBuf> {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/womd");
    if FILES.iter().all(|f| dir.join(f).is_file()) {
        Some(dir)
    } else {
        println!("skipped: no shared WOMD data at {}", dir.display());
        None
    }
}

/// The two shared Scenario TFRecords copied into `root/validation` and preprocessed into
/// `root/scenes` (one shard each), or None (the test is skipped, saying so).
pub fn womd_scenes(root: &Path) -> Option<PathBuf> {
    let data = womd_data()?;
    let split = root.join("validation");
    std::fs::create_dir_all(&split).unwrap();
    for f in FILES {
        std::fs::copy(data.join(f), split.join(f)).unwrap();
    }
    let out = root.join("scenes");
    let run = run_htkit(&["preprocess", "--tfrecord-dir", path_str(&split), "--out", path_str(&out), "--quiet"]);
    // One lane of 637f20cafde22ff8 is degenerate and rejected (exit 1); both scenes are written.
    assert!(matches!(run.status.code(), Some(0 | 1)), "{}", stderr_text(&run));
    assert_eq!(read_json(&out.join("summary.json"))["scenes_written"], 2);
    Some(out)
}
