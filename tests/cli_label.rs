//! End-to-end runs of `htkit label` on scene shards of the shared real data.

mod common;

use common::{assert_success, path_str, read_json, run_htkit, run_preprocess, stderr_text, write_shard_size_config};
use std::path::Path;
use std::process::Command;

#[test]
fn label_runs_are_complete_deterministic_partitionable_and_safe() {
    let base = common::temp_dir("cli_label");
    let cfg = write_shard_size_config(&base, 50, 20);
    let scenes = base.join("scenes");
    assert_success(&run_preprocess(&common::csv_dir("numbered_1_to_200"), &common::map_dir(), &scenes, &["--config", path_str(&cfg)]));

    let (one, two, parts) = (base.join("l1"), base.join("l2"), base.join("lp"));
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&one), "--threads", "1", "--quiet"]);
    assert_success(&o);
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&two), "--threads", "2"]);
    assert_success(&o);
    let printed = stderr_text(&o);
    assert!(printed.contains("yield") && printed.contains("MIA") && printed.contains("PIT"), "{printed}");
    for p in ["0/2", "1/2"] {
        assert_success(&run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&parts), "--partition", p, "--quiet"]));
    }
    // One label shard per scene shard, byte-identical across threads and partitions.
    let mut total_agents = 0;
    for i in 0..4 {
        let name = format!("labels-{i:05}.parquet");
        let a = std::fs::read(one.join(&name)).unwrap();
        assert_eq!(a, std::fs::read(two.join(&name)).unwrap(), "{name}");
        assert_eq!(a, std::fs::read(parts.join(&name)).unwrap(), "{name}");
        let rows = htkit::shard::labels::read_labels(&one, &name).unwrap();
        let scene_rows = htkit::shard::scenes::read_scenes(&scenes, &format!("scenes-{i:05}.parquet"), &common::AV1).unwrap();
        let agents: usize = scene_rows.iter().map(|s| s.agents.len()).sum();
        assert_eq!(rows.len(), agents, "a label for every agent of shard {i}");
        total_agents += agents;
    }
    let summary = read_json(&one.join("summary.json"));
    assert_eq!(summary["all"]["agents"], total_agents);
    assert_eq!(summary["all"]["scenes"], 194);
    let classes = &summary["all"]["classes"];
    let sum: u64 = ["S", "N", "D", "F", "I", "U"].iter().map(|c| classes[c].as_u64().unwrap()).sum();
    assert_eq!(sum as usize, total_agents);
    // How many agents each rule decided: every rule named, the counts summing to the agents,
    // and per class to that class's count (F = follow + follow_along_path).
    let rules = summary["all"]["rules"].as_object().unwrap();
    assert_eq!(rules.len(), htkit::label::Rule::ALL.len());
    assert_eq!(rules.values().map(|v| v.as_u64().unwrap()).sum::<u64>() as usize, total_agents);
    for m in htkit::label::Maneuver::ALL {
        let by_rules: u64 = htkit::label::Rule::ALL.iter().filter(|r| r.maneuver() == m).map(|r| rules[r.name()].as_u64().unwrap()).sum();
        assert_eq!(by_rules, classes[m.letter()].as_u64().unwrap(), "{}", m.letter());
    }
    assert!(rules["follow_along_path"].as_u64().unwrap() > 0 && rules["identity_switch"].as_u64().unwrap() > 0);
    assert!(summary["all"]["negatives_per_positive"].as_f64().unwrap() > 20.0, "strongly unbalanced lane pairs");
    assert_eq!(read_json(&one.join("manifest.json"))["label_config"]["stop_speed"], 0.5);

    // Resume: a lost label shard is redone, the rest skipped.
    std::fs::remove_file(two.join("labels-00001.parquet")).unwrap();
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&two), "--quiet"]);
    assert_success(&o);
    let summary = read_json(&two.join("summary.json"));
    assert_eq!((summary["shards_done"].as_u64(), summary["shards_skipped_as_finished"].as_u64()), (Some(1), Some(3)));
    assert_eq!(std::fs::read(two.join("labels-00001.parquet")).unwrap(), std::fs::read(one.join("labels-00001.parquet")).unwrap());

    // Other thresholds into the same directory are refused; into a new one they relabel
    // without touching the scenes.
    let stop = base.join("stop.toml");
    std::fs::write(&stop, "[label]\nstop_speed = 1.0\n").unwrap();
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&one), "--config", path_str(&stop), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    let before = std::fs::read(scenes.join("scenes-00000.parquet")).unwrap();
    let o =
        run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&base.join("l3")), "--config", path_str(&stop), "--quiet"]);
    assert_success(&o);
    assert_eq!(before, std::fs::read(scenes.join("scenes-00000.parquet")).unwrap());
    let relabelled = read_json(&base.join("l3").join("summary.json"));
    assert!(relabelled["all"]["classes"]["S"].as_u64() >= read_json(&one.join("summary.json"))["all"]["classes"]["S"].as_u64());

    // A corrupt scene shard is rejected; the others are labelled.
    let broken = base.join("broken");
    std::fs::create_dir_all(&broken).unwrap();
    for e in std::fs::read_dir(&scenes).unwrap() {
        let p = e.unwrap().path();
        if p.is_file() {
            std::fs::copy(&p, broken.join(p.file_name().unwrap())).unwrap();
        }
    }
    let shard = broken.join("scenes-00002.parquet");
    let bytes = std::fs::read(&shard).unwrap();
    std::fs::write(&shard, &bytes[..bytes.len() / 2]).unwrap();
    let o = run_htkit(&["label", "--scenes", path_str(&broken), "--quiet"]);
    assert_eq!(o.status.code(), Some(1));
    let tsv = std::fs::read_to_string(broken.join("labels").join("rejections.tsv")).unwrap();
    assert_eq!(tsv.lines().count(), 2, "{tsv}");
    assert!(tsv.contains("scenes-00002.parquet") && tsv.contains("bad_shard"), "{tsv}");
    for i in [0, 1, 3] {
        assert!(broken.join("labels").join(format!("labels-{i:05}.parquet")).is_file());
    }
    assert!(!broken.join("labels").join("labels-00002.parquet").exists());

    // --explain: per agent the cleaned quantities, the deciding rule and why each rule before
    // it did not fire.
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--explain", "numbered_1_to_200/1"]);
    assert_success(&o);
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("#0 00000000-0000-0000-0000-000000070324 AGENT -> I (ignore)"), "{text}");
    assert!(text.contains("1 repeated and 0 jump frames dropped"), "{text}");
    assert!(text.contains("decelerate  v0 15.") && text.contains("=> ignore"), "{text}");
    assert!(text.contains("9610329"), "lane sequence shown: {text}");
    assert_eq!(text.lines().filter(|l| l.starts_with('#')).count(), 6);
    assert_eq!(text.lines().filter(|l| l.trim_start().starts_with("=>")).count(), 6, "one deciding rule per agent");
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--explain", "nope/1"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("nope/1"));
}

#[test]
fn preprocess_with_label_writes_the_same_label_shards_in_one_pass() {
    let base = common::temp_dir("cli_fused_label");
    let cfg = write_shard_size_config(&base, 50, 20);
    let (csv, maps) = (common::csv_dir("numbered_1_to_200"), common::map_dir());
    let preprocess = |out: &Path, extra: &[&str]| {
        let mut args = vec!["--config", path_str(&cfg)];
        args.extend_from_slice(extra);
        run_preprocess(&csv, &maps, out, &args)
    };
    // Two steps: preprocess, then label.
    let (apart, fused) = (base.join("apart"), base.join("fused"));
    assert_success(&preprocess(&apart, &[]));
    assert_success(&run_htkit(&["label", "--scenes", path_str(&apart), "--config", path_str(&cfg), "--quiet"]));
    // One pass: the same scene shards and the same label shards, byte for byte.
    let o = preprocess(&fused, &["--label", "--threads", "1"]);
    assert_success(&o);
    let same = |a: &Path, b: &Path| {
        for i in 0..4 {
            for name in
                [format!("scenes-{i:05}.parquet"), format!("labels/labels-{i:05}.parquet"), format!("labels/labels-{i:05}.report.json")]
            {
                assert_eq!(std::fs::read(a.join(&name)).unwrap(), std::fs::read(b.join(&name)).unwrap(), "{name}");
            }
        }
    };
    same(&apart, &fused);
    let summary = read_json(&fused.join("labels/summary.json"));
    assert_eq!((summary["shards_done"].as_u64(), summary["shards_labelled_during_preprocess"].as_u64()), (Some(4), Some(4)));
    assert_eq!(summary["all"], read_json(&apart.join("labels/summary.json"))["all"]);
    assert_eq!(read_json(&fused.join("summary.json"))["labelled"], true);
    let manifest = read_json(&fused.join("labels/manifest.json"));
    assert_eq!(manifest["scenes_identity_sha256"], read_json(&apart.join("labels/manifest.json"))["scenes_identity_sha256"]);
    assert!(manifest["scenes_identity_sha256"].is_string());

    // Resumed after a kill between a scene shard and its label shard: the scene shard is
    // skipped and its labels are made from it.
    std::fs::remove_file(fused.join("labels/labels-00002.parquet")).unwrap();
    let o = preprocess(&fused, &["--label"]);
    assert_success(&o);
    assert_eq!(read_json(&fused.join("summary.json"))["shards_skipped_as_finished"], 4);
    let summary = read_json(&fused.join("labels/summary.json"));
    assert_eq!((summary["shards_done"].as_u64(), summary["shards_skipped_as_finished"].as_u64()), (Some(1), Some(3)));
    same(&apart, &fused);

    // Other label thresholds than the labels already there: refused before any work.
    std::fs::write(base.join("stop.toml"), "[output]\nscenes_per_shard = 50\nrow_group_size = 20\n[label]\nstop_speed = 1.0\n").unwrap();
    let o = run_preprocess(&csv, &maps, &fused, &["--config", path_str(&base.join("stop.toml")), "--label"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("label_config differs"), "{}", stderr_text(&o));
}

/// A label shard that cannot be written (here a file size limit, SIGXFSZ ignored as a batch
/// system may do) fails the run naming the output, with exit 2; the scene shard is not blamed.
#[test]
fn a_write_error_names_the_output_not_the_input() {
    let base = common::temp_dir("cli_label_write");
    let scenes = base.join("scenes");
    assert_success(&run_preprocess(&common::csv_dir("numbered_1_to_200"), &common::map_dir(), &scenes, &[]));
    let out = base.join("labels");
    // 16 KiB: enough for the manifest, not for the label shard of 194 scenes.
    let script = format!(
        "trap '' XFSZ; ulimit -f 16; exec {} label --scenes {} --out {} --quiet",
        env!("CARGO_BIN_EXE_htkit"),
        path_str(&scenes),
        path_str(&out)
    );
    let o = Command::new("bash").args(["-c", &script]).output().expect("run bash");
    let e = stderr_text(&o);
    assert_eq!(o.status.code(), Some(2), "{e}");
    assert!(e.contains("labels-00000.parquet"), "names the output: {e}");
    assert!(!e.contains("bad_shard"), "the input is not blamed: {e}");
    assert!(!out.join("labels-00000.parquet.partial").exists(), "the failed write leaves no partial file");
    assert!(!out.join("labels-00000.parquet").exists());
}

/// A threshold longer than the data's time base would make every agent U: refused by name.
#[test]
fn a_threshold_longer_than_the_time_base_is_refused() {
    let dir = common::temp_dir("label_long_threshold");
    let scenes = dir.join("scenes");
    assert_success(&run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &scenes, &[]));
    let cfg = dir.join("htkit.toml");
    std::fs::write(&cfg, "[label]\nmin_future_seconds = 100.0\n").unwrap();
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--config", path_str(&cfg), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr_text(&o);
    assert!(err.contains("label.min_future_seconds = 100 s is 1000 steps, but the scenes have 30 future steps"), "{err}");
    assert!(!scenes.join("labels/manifest.json").exists(), "nothing written");
}
