//! Batch runs on the shared real data, through the binary: a growing input directory, shard
//! checksums, partitioned runs and their merge.

mod common;

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::Output;

use common::{assert_success, files_with_extension, path_str, read_json, read_output_scenes, run_htkit, stderr_text};
use htkit::scene::Scene;

/// A directory of links to the first `n` inputs of numbered_1_to_200 (in its listing order).
fn link_inputs(dir: &Path, names: &[String]) {
    std::fs::create_dir_all(dir).unwrap();
    for n in names {
        let link = dir.join(n);
        if !link.exists() {
            std::os::unix::fs::symlink(common::csv_dir("numbered_1_to_200").join(n), link).unwrap();
        }
    }
}

fn all_inputs() -> Vec<String> {
    htkit::util::fs::list_files(&common::csv_dir("numbered_1_to_200"), ".csv")
        .unwrap()
        .iter()
        .map(|p| p.file_name().unwrap().to_string_lossy().into_owned())
        .collect()
}

fn config(dir: &Path) -> PathBuf {
    common::write_shard_size_config(dir, 40, 16)
}

/// A preprocess run of the split numbered_1_to_200 on the shared maps.
fn preprocess(csv: &Path, out: &Path, cfg: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--split", "numbered_1_to_200", "--config", path_str(cfg)];
    args.extend_from_slice(extra);
    common::run_preprocess(csv, &common::map_dir(), out, &args)
}

/// The bytes of each shard (`*.parquet`) of `out`, by file name.
fn shard_bytes(out: &Path) -> BTreeMap<String, Vec<u8>> {
    files_with_extension(out, "parquet")
        .into_iter()
        .map(|p| (p.file_name().unwrap().to_string_lossy().into_owned(), std::fs::read(&p).unwrap()))
        .collect()
}

fn scenes_by_id(out: &Path) -> BTreeMap<String, Scene> {
    read_output_scenes(out).into_iter().map(|s| (s.scene_id.clone(), s)).collect()
}

fn labels_by_agent(labels: &Path) -> BTreeMap<(String, usize), String> {
    let mut out = BTreeMap::new();
    for e in std::fs::read_dir(labels).unwrap() {
        let p = e.unwrap().path();
        let name = p.file_name().unwrap().to_string_lossy().into_owned();
        if name.starts_with("labels-") && name.ends_with(".parquet") {
            for r in htkit::shard::labels::read_labels(labels, &name).unwrap() {
                out.insert((r.scene_id.clone(), r.label.agent_index), format!("{:?}", r.label));
            }
        }
    }
    out
}

#[test]
fn a_run_over_a_grown_directory_adds_shards_and_equals_a_fresh_run() {
    let base = common::temp_dir("batch_grow");
    let cfg = config(&base);
    let inputs = all_inputs();
    assert_eq!(inputs.len(), 194);
    // Last night: 144 inputs, with every 4th of the 50 new ones sorting between them (a
    // directory listing does not grow at its end only).
    let late: Vec<String> =
        inputs.iter().enumerate().filter(|(i, _)| i % 4 == 1 || *i >= 194 - 50 + 12).map(|(_, n)| n.clone()).take(50).collect();
    let early: Vec<String> = inputs.iter().filter(|n| !late.contains(n)).cloned().collect();
    assert_eq!((early.len(), late.len()), (144, 50));
    let csv = base.join("csv");
    link_inputs(&csv, &early);
    let grow = base.join("grow");
    let o = preprocess(&csv, &grow, &cfg, &["--label"]);
    assert_success(&o);
    let before = shard_bytes(&grow);
    let labels_before = shard_bytes(&grow.join("labels"));
    assert_eq!(before.len(), 4, "144 inputs in shards of 40");

    // Tonight: 50 more arrived.
    link_inputs(&csv, &late);
    let o = preprocess(&csv, &grow, &cfg, &[]);
    assert_success(&o);
    let summary = read_json(&grow.join("summary.json"));
    assert_eq!((summary["shards_done"].as_u64(), summary["shards_skipped_as_finished"].as_u64()), (Some(2), Some(4)));
    assert_eq!((summary["scenes_written"].as_u64(), summary["scenes_written_now"].as_u64()), (Some(194), Some(50)));
    let after = shard_bytes(&grow);
    for (name, bytes) in &before {
        assert!(after[name] == *bytes, "{name} was rewritten");
    }
    assert_eq!(after.len(), 6, "the 50 new inputs in two new shards");
    let manifest = read_json(&grow.join("manifest.json"));
    let planned: Vec<&str> = manifest["shards"][4]["files"].as_array().unwrap().iter().map(|v| v.as_str().unwrap()).collect();
    assert_eq!(planned, late[..40].iter().map(String::as_str).collect::<Vec<_>>(), "the manifest names each shard's inputs");
    assert_eq!(manifest["inputs"], 194);

    // Label labels the two new shards only; eval refuses until it has.
    let o = run_htkit(&["eval", "--scenes", path_str(&grow), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("no labels-00004.parquet") && stderr_text(&o).contains("htkit label"), "{}", stderr_text(&o));
    let o = run_htkit(&["label", "--scenes", path_str(&grow), "--quiet", "--config", path_str(&cfg)]);
    assert_success(&o);
    let ls = read_json(&grow.join("labels/summary.json"));
    assert_eq!((ls["shards_done"].as_u64(), ls["shards_skipped_as_finished"].as_u64()), (Some(2), Some(4)));
    let labels_after = shard_bytes(&grow.join("labels"));
    for (name, bytes) in &labels_before {
        assert!(labels_after[name] == *bytes, "{name} was rewritten");
    }

    // Scene for scene, label for label, what a fresh run over all 194 inputs gives.
    let fresh = base.join("fresh");
    let o = preprocess(&common::csv_dir("numbered_1_to_200"), &fresh, &cfg, &["--label"]);
    assert_success(&o);
    let (a, b) = (scenes_by_id(&grow), scenes_by_id(&fresh));
    assert_eq!(a.len(), 194);
    assert!(a.keys().eq(b.keys()), "the same scenes");
    for (id, scene) in &a {
        assert!(scene == &b[id], "scene {id} differs from the fresh run's");
    }
    assert_eq!(labels_by_agent(&grow.join("labels")), labels_by_agent(&fresh.join("labels")));
    let o = run_htkit(&["eval", "--scenes", path_str(&grow), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_success(&o);

    // Nothing new: nothing done. An input taken away: refused, naming it.
    let o = preprocess(&csv, &grow, &cfg, &[]);
    assert_success(&o);
    assert_eq!(read_json(&grow.join("summary.json"))["shards_done"], 0);
    std::fs::remove_file(csv.join(&early[3])).unwrap();
    let o = preprocess(&csv, &grow, &cfg, &[]);
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr_text(&o).contains(&format!("{} (in scenes-00000.parquet)", early[3])) && stderr_text(&o).contains("use another --out"),
        "{}",
        stderr_text(&o)
    );
}

/// CRC-32 (IEEE, reflected 0xEDB88320) bit by bit: the definition, independent of crc32fast.
fn crc32_of(bytes: &[u8]) -> u32 {
    let mut c = 0xffff_ffffu32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 == 1 { (c >> 1) ^ 0xedb8_8320 } else { c >> 1 };
        }
    }
    !c
}

#[test]
fn flipped_bytes_in_a_shard_are_refused_by_label_eval_and_show() {
    let base = common::temp_dir("batch_flip");
    let cfg = config(&base);
    let out = base.join("scenes");
    let o = preprocess(&common::csv_dir("numbered_1_to_200"), &out, &cfg, &["--label"]);
    assert_success(&o);
    let report = read_json(&out.join("scenes-00002.report.json"));
    let path = out.join("scenes-00002.parquet");
    let mut bytes = std::fs::read(&path).unwrap();
    assert_eq!(report["digest"]["bytes"].as_u64(), Some(bytes.len() as u64));
    assert_eq!(report["digest"]["crc32"].as_str().unwrap(), format!("{:08x}", crc32_of(&bytes)));
    // 64 bytes in the middle of the shard, as the issue's experiment.
    let mid = bytes.len() / 2;
    for b in &mut bytes[mid..mid + 64] {
        *b ^= 0xff;
    }
    std::fs::write(&path, &bytes).unwrap();

    let o = run_htkit(&["label", "--scenes", path_str(&out), "--out", path_str(&base.join("relabel")), "--quiet"]);
    assert_eq!(o.status.code(), Some(1), "the shard is rejected, the others labelled");
    let tsv = std::fs::read_to_string(base.join("relabel/rejections.tsv")).unwrap();
    assert!(tsv.contains("scenes-00002.parquet") && tsv.contains("bad_shard") && tsv.contains("checksum mismatch"), "{tsv}");
    assert!(!base.join("relabel/labels-00002.parquet").exists());

    let o = run_htkit(&["eval", "--scenes", path_str(&out), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("scenes-00002.parquet") && stderr_text(&o).contains("checksum mismatch"), "{}", stderr_text(&o));
    assert!(!base.join("r/report.json").exists());

    // A truncated copy says so.
    std::fs::write(&path, &bytes[..bytes.len() - 10]).unwrap();
    let o = run_htkit(&["eval", "--scenes", path_str(&out), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert!(stderr_text(&o).contains(&format!("{} bytes, its report says {}", bytes.len() - 10, bytes.len())), "{}", stderr_text(&o));

    // Preprocess made again for that shard (the shard and its report removed): label redoes its
    // label shard, whose scene digest no longer matches, and eval scores again.
    std::fs::remove_file(&path).unwrap();
    std::fs::remove_file(out.join("scenes-00002.report.json")).unwrap();
    let o = preprocess(&common::csv_dir("numbered_1_to_200"), &out, &cfg, &[]);
    assert_success(&o);
    let o = run_htkit(&["eval", "--scenes", path_str(&out), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_eq!(o.status.code(), Some(0), "the labels of the remade shard are the same file: {}", stderr_text(&o));
}

/// report.json without what depends on the machine: timings and the thread count.
fn without_timings(mut r: serde_json::Value) -> serde_json::Value {
    r["config"].as_object_mut().unwrap().remove("threads");
    for x in r["results"].as_array_mut().unwrap() {
        for k in ["seconds", "inference_seconds", "scenes_per_second"] {
            x.as_object_mut().unwrap().remove(k);
        }
    }
    r
}

#[test]
fn partitions_merged_equal_a_single_run() {
    let base = common::temp_dir("batch_merge");
    let cfg = config(&base);
    let csv = common::csv_dir("numbered_1_to_200");
    let whole = base.join("whole");
    assert_success(&preprocess(&csv, &whole, &cfg, &["--label"]));
    let parts = base.join("parts");
    for i in 0..3 {
        let p = format!("{i}/3");
        assert_success(&preprocess(&csv, &parts, &cfg, &["--partition", &p]));
    }
    // Before every label part is done, merge names what is missing and writes nothing.
    assert_success(&run_htkit(&["label", "--scenes", path_str(&parts), "--partition", "0/2", "--quiet"]));
    let o = run_htkit(&["merge", path_str(&parts.join("labels"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("2 of 5 shards not finished (labels-00001.parquet, labels-00003.parquet)"), "{}", stderr_text(&o));
    assert!(!parts.join("labels/summary.json").exists());
    assert_success(&run_htkit(&["label", "--scenes", path_str(&parts), "--partition", "1/2", "--quiet"]));

    // preprocess and label: the counts and rejections of a single run.
    let o = run_htkit(&["merge", path_str(&parts), "--quiet"]);
    assert_success(&o);
    let (m, w) = (read_json(&parts.join("summary.json")), read_json(&whole.join("summary.json")));
    for k in ["split", "inputs", "scenes_written", "rejected", "rejected_by_reason", "map_lanes_dropped"] {
        assert_eq!(m[k], w[k], "summary {k}");
    }
    assert_eq!(m["parts"]["found"].as_array().unwrap().len(), 3);
    assert_eq!(std::fs::read(parts.join("rejections.tsv")).unwrap(), std::fs::read(whole.join("rejections.tsv")).unwrap());
    let o = run_htkit(&["merge", path_str(&parts.join("labels")), "--quiet"]);
    assert_success(&o);
    let (m, w) = (read_json(&parts.join("labels/summary.json")), read_json(&whole.join("labels/summary.json")));
    for k in ["all", "per_city", "rejected", "label_config"] {
        assert_eq!(m[k], w[k], "label summary {k}");
    }

    // eval: 3 parts with noise and seeds, merged, against one run.
    let args = |out: &Path| -> Vec<String> {
        let mut a = vec!["eval", "--scenes", path_str(&whole), "--model", "cv", "--agents", "all", "--sweep", "po=0.1", "--seeds", "2"];
        a.extend(["--out", path_str(out), "--quiet"]);
        a.iter().map(|x| x.to_string()).collect()
    };
    let one = base.join("eval-one");
    let o = run_htkit(&args(&one).iter().map(String::as_str).collect::<Vec<_>>());
    assert_success(&o);
    let split = base.join("eval-parts");
    for i in [2, 0] {
        let mut a = args(&split);
        a.extend(["--partition".to_string(), format!("{i}/3"), "--threads".to_string(), "1".to_string()]);
        let o = run_htkit(&a.iter().map(String::as_str).collect::<Vec<_>>());
        assert_success(&o);
        assert!(!split.join("report.json").exists(), "a part writes no report");
    }
    let o = run_htkit(&["merge", path_str(&split)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("1 of 3 eval parts missing (--partition 1/3)"), "{}", stderr_text(&o));
    // The last part names the same scenes by another path (`<dir>/./<name>`): the same data,
    // so the same job (parts are compared by the data's identity, not its path).
    let mut a = args(&split);
    let whole_s = path_str(&whole).to_string();
    let respelled = format!("{}/./{}", whole.parent().unwrap().display(), whole.file_name().unwrap().to_string_lossy());
    let at = a.iter().position(|x| *x == whole_s).unwrap();
    a[at] = respelled;
    a.extend(["--partition".to_string(), "1/3".to_string()]);
    assert_success(&run_htkit(&a.iter().map(String::as_str).collect::<Vec<_>>()));
    let o = run_htkit(&["merge", path_str(&split), "--quiet"]);
    assert_success(&o);
    assert_eq!(without_timings(read_json(&split.join("report.json"))), without_timings(read_json(&one.join("report.json"))));
    for f in ["agents.parquet", "report.md", "noise.png", "confusion-cv.png"] {
        assert!(std::fs::read(split.join(f)).unwrap() == std::fs::read(one.join(f)).unwrap(), "{f} differs");
    }

    // A part run with other arguments beside the others is refused.
    let mut a = args(&split);
    a.extend(["--partition".to_string(), "1/3".to_string(), "--seed".to_string(), "9".to_string()]);
    assert_success(&run_htkit(&a.iter().map(String::as_str).collect::<Vec<_>>()));
    let o = run_htkit(&["merge", path_str(&split)]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("parts of different eval runs (config differs)"), "{}", stderr_text(&o));
}

/// Eval parts are checked before they are merged: a byte flipped in a part's rows, a digit
/// changed in its JSON, and a score that is no distance are refused naming the file; nothing
/// is published.
#[test]
fn changed_eval_parts_are_refused_by_merge() {
    let base = common::temp_dir("eval_parts_checked");
    let scenes = base.join("scenes");
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &scenes, &[]));
    let parts = base.join("parts");
    for p in ["0/2", "1/2"] {
        let o =
            run_htkit(&["eval", "--scenes", path_str(&scenes), "--model", "cv", "--partition", p, "--out", path_str(&parts), "--quiet"]);
        assert_success(&o);
    }
    let merge = || run_htkit(&["merge", path_str(&parts), "--quiet"]);
    assert_success(&merge());
    std::fs::remove_file(parts.join("report.json")).unwrap();
    // A byte of the rows flipped.
    let rows = parts.join("agents.part-0-of-2.parquet");
    let good_rows = std::fs::read(&rows).unwrap();
    let mut bad = good_rows.clone();
    let mid = bad.len() / 2;
    bad[mid] ^= 0x01;
    std::fs::write(&rows, &bad).unwrap();
    let o = merge();
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("agents.part-0-of-2.parquet") && stderr_text(&o).contains("CRC-32"), "{}", stderr_text(&o));
    assert!(!parts.join("report.json").exists(), "nothing published");
    std::fs::write(&rows, &good_rows).unwrap();
    // A count changed in the JSON.
    let json = parts.join("eval.part-1-of-2.json");
    let good_json = std::fs::read_to_string(&json).unwrap();
    let changed = good_json.replacen("\"threads\": ", "\"threads\": 1", 1);
    assert_ne!(changed, good_json);
    std::fs::write(&json, &changed).unwrap();
    let o = merge();
    assert_eq!(o.status.code(), Some(2));
    assert!(
        stderr_text(&o).contains("eval.part-1-of-2.json") && stderr_text(&o).contains("does not match its content"),
        "{}",
        stderr_text(&o)
    );
    std::fs::write(&json, &good_json).unwrap();
    assert_success(&merge());
}
