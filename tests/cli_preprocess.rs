//! End-to-end runs of `htkit preprocess` on the shared real data, through the binary.

mod common;

use common::{assert_success, path_str, read_json, run_htkit, run_preprocess, scene_shard_files, stderr_text};
use std::collections::BTreeSet;
use std::path::Path;

/// `summary.json`, or with `suffix` a partition's `summary.part-…json`.
fn summary(out: &Path, suffix: &str) -> serde_json::Value {
    read_json(&out.join(format!("summary{suffix}.json")))
}

fn scene_ids(out: &Path) -> Vec<String> {
    common::read_output_scenes(out).into_iter().map(|s| s.scene_id).collect()
}

#[test]
fn shared_csv_dirs_give_one_scene_per_file() {
    let base = common::temp_dir("cli_counts");
    for (dir, n) in [("numbered_1_to_200", 194), ("forecasting_sample", 5)] {
        let out = base.join(dir);
        let o = run_preprocess(&common::csv_dir(dir), &common::map_dir(), &out, &[]);
        assert_success(&o);
        let s = summary(&out, "");
        assert_eq!(s["scenes_written"], n);
        assert_eq!(s["rejected"], 0);
        let ids = scene_ids(&out);
        assert_eq!(ids.len(), n);
        assert!(ids.iter().all(|i| i.starts_with(&format!("{dir}/"))));
        let unique: BTreeSet<&String> = ids.iter().collect();
        assert_eq!(unique.len(), n);
        let manifest = read_json(&out.join("manifest.json"));
        assert_eq!(manifest["inputs"], n);
        assert_eq!(manifest["htkit_version"], env!("CARGO_PKG_VERSION"));
        assert!(manifest["config"]["adjacency"]["overlap_distance"].is_number());
    }
}

#[test]
fn threads_partitions_and_resume_give_identical_bytes() {
    let base = common::temp_dir("cli_determinism");
    let cfg = common::write_shard_size_config(&base, 40, 16);
    let cfg = path_str(&cfg);
    let csv = common::csv_dir("numbered_1_to_200");
    let (one, two, parts) = (base.join("t1"), base.join("t2"), base.join("parts"));
    let o = run_preprocess(&csv, &common::map_dir(), &one, &["--threads", "1", "--config", cfg]);
    assert_success(&o);
    let o = run_preprocess(&csv, &common::map_dir(), &two, &["--threads", "2", "--config", cfg]);
    assert_success(&o);
    for p in ["0/2", "1/2"] {
        let o = run_preprocess(&csv, &common::map_dir(), &parts, &["--partition", p, "--config", cfg]);
        assert_success(&o);
    }
    assert_eq!(summary(&parts, ".part-0-of-2")["scenes_written"], 40 + 40 + 34);
    assert_eq!(summary(&parts, ".part-1-of-2")["scenes_written"], 40 + 40);

    let files = scene_shard_files(&one);
    assert_eq!(files.len(), 5, "194 inputs in shards of 40");
    for f in &files {
        let name = f.file_name().unwrap();
        let a = std::fs::read(f).unwrap();
        assert_eq!(a, std::fs::read(two.join(name)).unwrap(), "{name:?}: --threads 1 vs 2");
        assert_eq!(a, std::fs::read(parts.join(name)).unwrap(), "{name:?}: partitions vs whole run");
    }
    assert_eq!(scene_shard_files(&parts).len(), 5);

    // A killed run: shard 2 never renamed into place, a stale partial file left behind.
    let victim = two.join("scenes-00002.parquet");
    std::fs::remove_file(&victim).unwrap();
    std::fs::write(two.join("scenes-00002.parquet.partial"), b"half a file").unwrap();
    let o = run_preprocess(&csv, &common::map_dir(), &two, &["--config", cfg]);
    assert_success(&o);
    let s = summary(&two, "");
    assert_eq!(s["shards_done"], 1);
    assert_eq!(s["shards_skipped_as_finished"], 4);
    assert_eq!(s["scenes_written"], 194, "every scene of the partition's shards");
    assert_eq!(s["scenes_written_now"], 40, "only shard 2 was written by this run");
    assert_eq!(std::fs::read(&victim).unwrap(), std::fs::read(one.join("scenes-00002.parquet")).unwrap());
    assert!(!two.join("scenes-00002.parquet.partial").exists());

    // Another configuration in the same output directory is refused.
    std::fs::write(base.join("other.toml"), "[adjacency]\noverlap_distance = 0.5\n").unwrap();
    let o = run_preprocess(&csv, &common::map_dir(), &two, &["--config", path_str(&base.join("other.toml"))]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("different run"), "{}", stderr_text(&o));
}

/// Rewrites a real CSV's text with `f`.
fn salted(dir: &Path, name: &str, from: &str, f: impl Fn(&str) -> String) {
    let text = std::fs::read_to_string(common::csv_dir("numbered_1_to_200").join(from)).unwrap();
    std::fs::write(dir.join(name), f(&text)).unwrap();
}

#[test]
fn each_kind_of_bad_input_is_rejected_and_listed() {
    let base = common::temp_dir("cli_salted");
    let (csv, maps, out) = (base.join("csv"), base.join("maps"), base.join("out"));
    std::fs::create_dir_all(&csv).unwrap();
    std::fs::create_dir_all(&maps).unwrap();
    // Good PIT sequences (1, 2, 3) and a MIA one (4) whose map is missing.
    for f in ["1.csv", "2.csv", "3.csv", "4.csv"] {
        std::fs::copy(common::csv_dir("numbered_1_to_200").join(f), csv.join(f)).unwrap();
    }
    salted(&csv, "truncated.csv", "1.csv", |t| t[..t.len() - 30].to_string());
    salted(&csv, "nan.csv", "1.csv", |t| {
        let mut lines: Vec<String> = t.lines().map(String::from).collect();
        let f: Vec<&str> = lines[5].split(',').collect();
        lines[5] = format!("{},{},{},NaN,{},{}", f[0], f[1], f[2], f[4], f[5]);
        lines.join("\n") + "\n"
    });
    salted(&csv, "no_agent.csv", "1.csv", |t| t.replace(",AGENT,", ",OTHERS,"));
    salted(&csv, "short.csv", "1.csv", |t| {
        let mut stamps: Vec<&str> = t.lines().skip(1).map(|l| l.split(',').next().unwrap()).collect();
        stamps.dedup();
        let keep: BTreeSet<&str> = stamps[..15].iter().copied().collect();
        t.lines()
            .enumerate()
            .filter(|(i, l)| *i == 0 || keep.contains(l.split(',').next().unwrap()))
            .map(|(_, l)| format!("{l}\n"))
            .collect()
    });
    salted(&csv, "duplicate.csv", "1.csv", |t| {
        let second = t.lines().nth(1).unwrap();
        format!("{t}{second}\n")
    });
    salted(&csv, "city.csv", "1.csv", |t| t.replace(",PIT", ",NYC"));
    // The PIT map with two bad ways: one names a missing node (the lane is dropped and listed),
    // one a missing successor lane (the reference is dropped and counted).
    let pit = std::fs::read_to_string(common::city_map_file("PIT")).unwrap();
    let extra = "  <way lane_id=\"777000001\">\n    <nd ref=\"0\" />\n    <nd ref=\"999999999\" />\n  </way>\n  \
                 <way lane_id=\"777000002\">\n    <nd ref=\"0\" />\n    <nd ref=\"1\" />\n    <tag k=\"successor\" v=\"888000000\" />\n  </way>\n";
    std::fs::write(
        maps.join("pruned_argoverse_PIT_10314_vector_map.xml"),
        pit.replace("</ArgoverseVectorMap>", &format!("{extra}</ArgoverseVectorMap>")),
    )
    .unwrap();

    let o = run_preprocess(&csv, &maps, &out, &[]);
    assert_eq!(o.status.code(), Some(1), "rejections give exit status 1: {}", stderr_text(&o));
    let s = summary(&out, "");
    assert_eq!(s["scenes_written"], 3);
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    let rows: BTreeSet<(String, String, String)> = tsv
        .lines()
        .skip(1)
        .map(|l| {
            let f: Vec<&str> = l.split('\t').collect();
            let file = Path::new(f[0]).file_name().unwrap().to_string_lossy().into_owned();
            (file, f[2].to_string(), f[3].to_string())
        })
        .collect();
    let expect: BTreeSet<(String, String, String)> = [
        ("4.csv", "", "missing_map"),
        ("truncated.csv", "", "malformed_sequence"),
        ("nan.csv", "", "non_finite"),
        ("no_agent.csv", "", "no_target"),
        ("short.csv", "", "too_few_frames"),
        ("duplicate.csv", "", "duplicate_row"),
        ("city.csv", "", "unknown_city"),
        ("pruned_argoverse_PIT_10314_vector_map.xml", "777000001", "missing_node"),
    ]
    .iter()
    .map(|(a, b, c)| (a.to_string(), b.to_string(), c.to_string()))
    .collect();
    assert_eq!(rows, expect);
    // Line numbers where a line is at fault: the NaN is on line 6, the duplicate is the last row.
    assert!(tsv.lines().any(|l| l.contains("nan.csv\t6\t")), "{tsv}");
    assert!(tsv.lines().any(|l| l.contains("duplicate.csv\t") && l.contains("first on line 2")), "{tsv}");
    let manifest = read_json(&out.join("manifest.json"));
    assert_eq!(manifest["maps"]["PIT"]["counts"]["dropped_lane_references"], 1);
    assert!(manifest["maps"]["MIA"].is_null());
    let stderr = stderr_text(&o);
    assert!(stderr.is_empty(), "--quiet prints nothing: {stderr}");
}

#[test]
fn a_malformed_map_fails_fast_naming_file_and_line() {
    let base = common::temp_dir("cli_bad_map");
    let maps = base.join("maps");
    std::fs::create_dir_all(&maps).unwrap();
    let pit = std::fs::read_to_string(common::city_map_file("PIT")).unwrap();
    let cut = pit.find("<way").unwrap();
    let broken = format!("{}<way lane_id=\"oops\">\n{}", &pit[..cut], &pit[cut..]);
    std::fs::write(maps.join("pruned_argoverse_PIT_10314_vector_map.xml"), broken).unwrap();
    let line = 1 + pit[..cut].matches('\n').count();
    let o = run_preprocess(&common::csv_dir("forecasting_sample"), &maps, &base.join("out"), &[]);
    assert_eq!(o.status.code(), Some(2));
    let err = stderr_text(&o);
    assert!(err.contains(&format!("pruned_argoverse_PIT_10314_vector_map.xml:{line}")), "{err}");
    assert!(err.contains("oops"), "{err}");
    assert!(!base.join("out").join("scenes-00000.parquet").exists(), "nothing written");
}

#[test]
fn bad_arguments_exit_2_with_a_message() {
    let o = run_htkit(&["preprocess", "--csv-dir", "/nonexistent", "--map-dir", "/nonexistent", "--out", "/tmp/x"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr_text(&o).contains("/nonexistent"));
    let o = run_htkit(&["preprocess", "--csv-dir", ".", "--map-dir", ".", "--out", "/tmp/x", "--partition", "2/2"]);
    assert_eq!(o.status.code(), Some(2));
}

/// A `.csv` link that leads nowhere (dangling, or a loop) is a rejected input, listed with the
/// reason, not skipped without a word; the other inputs become scenes.
#[test]
fn dangling_and_looping_csv_links_are_rejected_inputs() {
    let dir = common::temp_dir("csv_links");
    let csv = dir.join("csv");
    std::fs::create_dir_all(&csv).unwrap();
    let real = common::csv_dir("forecasting_sample");
    let first = std::fs::read_dir(&real).unwrap().map(|e| e.unwrap().path()).find(|p| p.extension().is_some_and(|e| e == "csv")).unwrap();
    std::os::unix::fs::symlink(&first, csv.join("1.csv")).unwrap();
    std::os::unix::fs::symlink(csv.join("gone.csv"), csv.join("2.csv")).unwrap();
    std::os::unix::fs::symlink(csv.join("3.csv"), csv.join("3.csv")).unwrap();
    let out = dir.join("out");
    let o = run_preprocess(&csv, &common::map_dir(), &out, &[]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr_text(&o));
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    assert!(tsv.contains("2.csv") && tsv.contains("3.csv") && tsv.matches("\tio\t").count() == 2, "{tsv}");
    assert_eq!(common::read_json(&out.join("summary.json"))["scenes_written"], 1);
}
