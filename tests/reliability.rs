//! Files from other runs and inputs that change (issue 24): shards carry the identity of the
//! run that wrote them and every reader checks it; partitions of one run plan the same shard
//! list whatever arrives meanwhile; a finished shard whose inputs were edited is named; an
//! Argoverse 2 folder whose files disagree on the id is rejected.

mod common;

use std::path::{Path, PathBuf};
use std::process::Output;

use common::{assert_success, path_str, read_json, run_htkit, stderr_text};

fn config(dir: &Path, extra: &str) -> PathBuf {
    let p = dir.join(format!("htkit-{}.toml", extra.len()));
    std::fs::write(&p, format!("[output]\nscenes_per_shard = 40\nrow_group_size = 16\n{extra}")).unwrap();
    p
}

fn preprocess(csv: &Path, out: &Path, cfg: &Path, extra: &[&str]) -> Output {
    let mut args = vec!["--split", "numbered_1_to_200", "--config", path_str(cfg)];
    args.extend_from_slice(extra);
    common::run_preprocess(csv, &common::map_dir(), out, &args)
}

/// Copies `name` and its report from `from` into `to`.
fn copy_shard(from: &Path, to: &Path, name: &str) {
    let report = name.replace(".parquet", ".report.json");
    for f in [name, report.as_str()] {
        std::fs::copy(from.join(f), to.join(f)).unwrap();
    }
}

fn assert_refused(o: &Output, status: i32, shard: &str, what: &str) {
    let e = stderr_text(o);
    assert_eq!(o.status.code(), Some(status), "{e}");
    assert!(e.contains(shard) && e.contains("written by another run") && e.contains(what), "{e}");
}

#[test]
fn a_label_shard_from_a_run_with_other_thresholds_is_refused() {
    let base = common::temp_dir("rel_label_identity");
    let cfg = config(&base, "");
    let scenes = base.join("scenes");
    assert_success(&preprocess(&common::csv_dir("numbered_1_to_200"), &scenes, &cfg, &["--label"]));
    let labels = scenes.join("labels");
    // The same scenes labelled with another stop threshold, elsewhere.
    let other_cfg = config(&base, "[label]\nstill_speed = 0.9\n");
    let other = base.join("other-labels");
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--out", path_str(&other), "--config", path_str(&other_cfg), "--quiet"]);
    assert_success(&o);
    let shard = "labels-00001.parquet";
    assert_ne!(std::fs::read(labels.join(shard)).unwrap(), std::fs::read(other.join(shard)).unwrap(), "other labels");
    copy_shard(&other, &labels, shard);
    let report = read_json(&labels.join("labels-00001.report.json"));
    assert_eq!(report["run_identity"]["kind"], "labels");
    assert!(report["run_identity"]["sha256"].as_str().unwrap().len() == 64);

    // eval scores nothing with it: exit 2 naming the shard and the key that differs.
    let o = run_htkit(&["eval", "--scenes", path_str(&scenes), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_refused(&o, 2, shard, "label_config.still_speed 0.9 in the shard, 0.5 in the manifest");
    assert!(!base.join("r/report.json").exists());
    // A label rerun neither keeps it as finished nor overwrites it: refused, the file left.
    let copied = std::fs::read(labels.join(shard)).unwrap();
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--quiet"]);
    assert_refused(&o, 2, shard, "label_config differs");
    assert_eq!(std::fs::read(labels.join(shard)).unwrap(), copied);
    // merge refuses to count it.
    let o = run_htkit(&["merge", path_str(&labels), "--quiet"]);
    assert_refused(&o, 2, shard, "label_config differs");
    // show --labels reads the stored labels: refused too.
    let id = format!("numbered_1_to_200/{}", read_json(&scenes.join("manifest.json"))["shards"][1]["files"][0].as_str().unwrap());
    let id = id.trim_end_matches(".csv").to_string();
    let o = run_htkit(&[
        "show",
        "--scenes",
        path_str(&scenes),
        "--scene",
        &id,
        "--labels",
        path_str(&labels),
        "--out",
        path_str(&base.join("l.png")),
    ]);
    assert_refused(&o, 2, shard, "label_config differs");

    // Removed with its report, the shard is labelled again and everything reads.
    std::fs::remove_file(labels.join(shard)).unwrap();
    std::fs::remove_file(labels.join("labels-00001.report.json")).unwrap();
    assert_success(&run_htkit(&["label", "--scenes", path_str(&scenes), "--quiet"]));
    let o = run_htkit(&["eval", "--scenes", path_str(&scenes), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_success(&o);
}

#[test]
fn a_scene_shard_from_a_run_with_another_roi_is_refused() {
    let base = common::temp_dir("rel_scene_identity");
    let csv = common::csv_dir("numbered_1_to_200");
    let cfg = config(&base, "");
    let scenes = base.join("scenes");
    assert_success(&preprocess(&csv, &scenes, &cfg, &[]));
    let other = base.join("other");
    assert_success(&preprocess(&csv, &other, &config(&base, "[scene]\nroi_half_size = 60.0\n"), &[]));
    let shard = "scenes-00001.parquet";
    copy_shard(&other, &scenes, shard);
    let roi = "config.scene.roi_half_size 60.0 in the shard, 100.0 in the manifest";

    // eval
    let o = run_htkit(&["eval", "--scenes", path_str(&scenes), "--model", "cv", "--out", path_str(&base.join("r")), "--quiet"]);
    assert_refused(&o, 2, shard, roi);
    // show of a scene in that shard; a scene of another shard still shows.
    let manifest = read_json(&scenes.join("manifest.json"));
    let scene = |k: usize| format!("numbered_1_to_200/{}", manifest["shards"][k]["files"][0].as_str().unwrap().trim_end_matches(".csv"));
    let o = run_htkit(&["show", "--scenes", path_str(&scenes), "--scene", &scene(1), "--out", path_str(&base.join("s.svg"))]);
    assert_refused(&o, 2, shard, roi);
    let o = run_htkit(&["show", "--scenes", path_str(&scenes), "--scene", &scene(2), "--out", path_str(&base.join("s.svg"))]);
    assert_success(&o);
    // A preprocess rerun does not keep it as finished (nor overwrite it).
    let o = preprocess(&csv, &scenes, &cfg, &[]);
    assert_refused(&o, 2, shard, roi);
    assert_eq!(std::fs::read(scenes.join(shard)).unwrap(), std::fs::read(other.join(shard)).unwrap());
    // merge
    let o = run_htkit(&["merge", path_str(&scenes), "--quiet"]);
    assert_refused(&o, 2, shard, roi);

    // label (after eval: eval would stop first at the missing label shard): the shard is rejected (listed, exit 1), the others labelled.
    let o = run_htkit(&["label", "--scenes", path_str(&scenes), "--quiet"]);
    assert_eq!(o.status.code(), Some(1), "{}", stderr_text(&o));
    let tsv = std::fs::read_to_string(scenes.join("labels/rejections.tsv")).unwrap();
    assert!(tsv.contains(shard) && tsv.contains("bad_shard") && tsv.contains("written by another run") && tsv.contains(roi), "{tsv}");
    assert!(!scenes.join("labels/labels-00001.parquet").exists() && scenes.join("labels/labels-00002.parquet").exists());

    // The shard's own report copied back beside the foreign file: the footer's identity (and
    // the digest) still tell.
    let fresh = base.join("fresh");
    assert_success(&preprocess(&csv, &fresh, &cfg, &[]));
    std::fs::copy(fresh.join("scenes-00001.report.json"), scenes.join("scenes-00001.report.json")).unwrap();
    let o = preprocess(&csv, &scenes, &cfg, &[]);
    assert_refused(&o, 2, shard, "Parquet metadata");
}

/// Links to the inputs of numbered_1_to_200, in its listing order, from `from` to `to`.
fn link_inputs(dir: &Path, names: &[String]) {
    std::fs::create_dir_all(dir).unwrap();
    for n in names {
        std::os::unix::fs::symlink(common::csv_dir("numbered_1_to_200").join(n), dir.join(n)).unwrap();
    }
}

fn all_inputs() -> Vec<String> {
    htkit::util::fs::list_file_names(&common::csv_dir("numbered_1_to_200"), ".csv").unwrap()
}

/// Partition 1 plans first, a CSV arrives, partition 0 plans: partition 0 takes partition 1's
/// plan (the new input waits for the next run) instead of refusing or planning a shard list
/// partition 1 does not know; the next plain run adds it.
#[test]
fn an_input_that_arrives_between_two_partitions_waits_for_the_next_run() {
    let base = common::temp_dir("rel_partition_race");
    let cfg = config(&base, "");
    let inputs = all_inputs();
    let csv = base.join("csv");
    link_inputs(&csv, &inputs[..100]);
    let out = base.join("scenes");
    assert_success(&preprocess(&csv, &out, &cfg, &["--partition", "1/2"]));
    assert_eq!(read_json(&out.join("manifest.json"))["inputs"], 100);
    link_inputs(&csv, &inputs[100..101]);
    let o = preprocess(&csv, &out, &cfg, &["--partition", "0/2"]);
    assert_success(&o);
    assert!(stderr_text(&o).contains("1 input(s) arrived after --partition 1/2 of this run planned; they wait for the next run"));
    let m = read_json(&out.join("manifest.json"));
    assert_eq!((m["inputs"].as_u64(), m["shards"].as_array().unwrap().len()), (Some(100), 3), "the plan partition 1 worked on");
    assert_success(&run_htkit(&["merge", path_str(&out), "--quiet"]));
    assert_eq!(read_json(&out.join("summary.json"))["inputs"], 100);
    // The next run (plain, or the partitions again) adds it.
    assert_success(&preprocess(&csv, &out, &cfg, &[]));
    let m = read_json(&out.join("manifest.json"));
    assert_eq!((m["inputs"].as_u64(), m["shards"].as_array().unwrap().len()), (Some(101), 4));
    assert!(m.get("planning").is_none(), "{m}");
    // A partitioned run later: its first partition adds what arrived, the other joins.
    link_inputs(&csv, &inputs[101..110]);
    assert_success(&preprocess(&csv, &out, &cfg, &["--partition", "0/2"]));
    link_inputs(&csv, &inputs[110..111]);
    assert_success(&preprocess(&csv, &out, &cfg, &["--partition", "1/2"]));
    let m = read_json(&out.join("manifest.json"));
    assert_eq!((m["inputs"].as_u64(), m["planning"]["planned"].clone()), (Some(110), serde_json::json!([0, 1])));
    assert_success(&run_htkit(&["merge", path_str(&out), "--quiet"]));
}

/// A CSV of a finished shard rewritten in place: the rerun keeps the shard and warns naming
/// the file; the manifest records each input's size and modification time.
#[test]
fn an_input_edited_in_place_is_named_by_the_rerun() {
    let base = common::temp_dir("rel_edited_input");
    let cfg = config(&base, "");
    let csv = base.join("csv");
    std::fs::create_dir_all(&csv).unwrap();
    let inputs = all_inputs();
    for n in &inputs[..60] {
        std::fs::copy(common::csv_dir("numbered_1_to_200").join(n), csv.join(n)).unwrap();
    }
    let out = base.join("scenes");
    assert_success(&preprocess(&csv, &out, &cfg, &[]));
    let m = read_json(&out.join("manifest.json"));
    let stamp = m["shards"][1]["stamps"][0].as_str().unwrap();
    let name = inputs[40].as_str();
    assert!(stamp.starts_with(&format!("{name} {}:", std::fs::metadata(csv.join(name)).unwrap().len())), "{stamp}");
    let before = std::fs::read(out.join("scenes-00001.parquet")).unwrap();
    // The last row dropped, as an editor would.
    let text = std::fs::read_to_string(csv.join(name)).unwrap();
    let cut = text.trim_end().rfind('\n').unwrap();
    std::fs::write(csv.join(name), &text[..=cut]).unwrap();
    let o = preprocess(&csv, &out, &cfg, &[]);
    assert_success(&o);
    let e = stderr_text(&o);
    assert!(e.contains("1 input file(s) of the finished scenes-00001.parquet changed") && e.contains(name), "{e}");
    assert!(e.contains("keeps the scenes as they were read"), "{e}");
    assert_eq!(std::fs::read(out.join("scenes-00001.parquet")).unwrap(), before, "kept");
    let o = preprocess(&csv, &out, &cfg, &[]);
    assert!(stderr_text(&o).contains(name), "warned again until the shard is made again");
}

fn copy_dir(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap();
    for e in std::fs::read_dir(from).unwrap() {
        let e = e.unwrap();
        std::fs::copy(e.path(), to.join(e.file_name())).unwrap();
    }
}

fn av2_dir() -> PathBuf {
    PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2")
}

/// Argoverse 2: both files of a scenario are stamped (an edited map is named), and a folder
/// whose scenario file carries another id than the folder's is rejected naming both.
#[test]
fn argoverse2_inputs_are_stamped_and_checked_for_their_id() {
    let base = common::temp_dir("rel_av2");
    let split = base.join("val");
    let ids: Vec<String> = htkit::dataset::av2::list_inputs(&av2_dir()).unwrap().into_iter().take(3).collect();
    for id in &ids {
        copy_dir(&av2_dir().join(id), &split.join(id));
    }
    // A folder named after one id holding another scenario's files, renamed after it.
    let (wrong, real) = ("ffffffff-0000-4000-8000-000000000000", &ids[0]);
    std::fs::create_dir_all(split.join(wrong)).unwrap();
    std::fs::copy(split.join(real).join(format!("scenario_{real}.parquet")), split.join(wrong).join(format!("scenario_{wrong}.parquet")))
        .unwrap();
    std::fs::copy(
        split.join(real).join(format!("log_map_archive_{real}.json")),
        split.join(wrong).join(format!("log_map_archive_{wrong}.json")),
    )
    .unwrap();
    let out = base.join("scenes");
    let run = || run_htkit(&["preprocess", "--scenario-dir", path_str(&split), "--out", path_str(&out), "--quiet"]);
    let o = run();
    assert_eq!(o.status.code(), Some(1), "{}", stderr_text(&o));
    let tsv = std::fs::read_to_string(out.join("rejections.tsv")).unwrap();
    assert!(tsv.contains(&format!("scenario_id `{real}` differs from the id `{wrong}`")), "{tsv}");
    let m = read_json(&out.join("manifest.json"));
    let stamps = m["shards"][0]["stamps"].as_array().unwrap();
    assert_eq!(stamps.len(), 4);
    let id = &ids[1];
    let stamp = stamps[1].as_str().unwrap();
    let size = |f: String| std::fs::metadata(split.join(id).join(f)).unwrap().len();
    let (a, b) = (size(format!("scenario_{id}.parquet")), size(format!("log_map_archive_{id}.json")));
    assert!(stamp.starts_with(&format!("{id} {a}:")) && stamp.contains(&format!(" {b}:")), "both files: {stamp}");
    // The map of a finished shard's scenario rewritten: named by the rerun.
    let map = split.join(id).join(format!("log_map_archive_{id}.json"));
    let text = std::fs::read_to_string(&map).unwrap();
    std::fs::write(&map, format!("{text}\n")).unwrap();
    let o = run();
    assert!(stderr_text(&o).contains(&format!("{id}/log_map_archive_{id}.json")), "{}", stderr_text(&o));
}

/// Decoded scene shards are checked before use (issue 34): a future of 5.5e35 m (a shard
/// changed behind a matching digest: eval published it as minFDE, rc 0), a NaN velocity or
/// lane feature is refused by every decoder, naming the scene, the column and the agent.
#[test]
fn decoded_values_beyond_what_the_readers_admit_are_refused() {
    use htkit::shard::scenes::{batch_to_lane_inputs, batch_to_scenes, scenes_to_batch};
    let base = common::temp_dir("rel_decoded_bounds");
    let out = base.join("scenes");
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &out, &[]));
    let scenes = common::read_output_scenes(&out);
    let tb = scenes[0].time_base;
    let id = scenes[2].scene_id.clone();
    type Edit<'a> = &'a dyn Fn(&mut Vec<htkit::scene::Scene>);
    let decode = |edit: Edit| {
        let mut s = scenes.clone();
        edit(&mut s);
        let batch = scenes_to_batch(&s, &tb);
        (batch_to_scenes(&batch, &tb).map(|_| ()), batch_to_lane_inputs(&batch).map(|_| ()))
    };
    assert!(matches!(decode(&|_| {}), (Ok(()), Ok(()))), "as written");
    let cases: Vec<(Edit, &str)> = vec![
        (&|s| s[2].agents[1].future[29] = [5.5e35, 0.0], "agent_future of agent 1 holds 5.5e35, expected a finite value within ±3e7"),
        (&|s| s[2].agents[0].history[3][1] = f32::NAN, "agent_history of agent 0 holds NaN"),
        (&|s| s[2].agents[0].position = [f32::INFINITY, 0.0], "agent_position of agent 0 holds inf"),
        (
            &|s| {
                for a in &mut s[2].agents {
                    a.velocity = Some(vec![[0.0, 3.0]; 50]);
                }
                s[2].agents[2].velocity.as_mut().unwrap()[7] = [150.0, 0.0];
            },
            "agent_velocity of agent 2 holds 150, expected a finite value within ±100.001",
        ),
        (&|s| s[2].timestamps[4] = f64::NAN, "timestamps holds NaN"),
        (&|s| s[2].frame.origin[1] = 1e300, "origin_y holds 1e300, expected a finite value within ±1e7"),
    ];
    for (edit, text) in cases {
        let (scenes, _) = decode(edit);
        let e = scenes.expect_err(text).to_string();
        assert!(e.contains(&id) && e.contains(text) && e.contains("not what htkit writes"), "`{text}` not in {e}");
    }
    // The lane half of the model inputs, decoded straight from the columns, too.
    let (scenes, lanes) = decode(&|s| s[2].vectors[7].heading = f32::NAN);
    for e in [scenes.unwrap_err().to_string(), lanes.unwrap_err().to_string()] {
        assert!(e.contains(&id) && e.contains("vector_features of vector 7 holds NaN"), "{e}");
    }
}

/// Every manifest lists its shards and every reader checks the list both ways (issue 34): a
/// deleted label shard, a shard copied in, a label manifest of an older htkit.
#[test]
fn readers_read_the_shards_their_manifest_lists_no_fewer_no_more() {
    let base = common::temp_dir("rel_shard_lists");
    let cfg = base.join("htkit.toml");
    std::fs::write(&cfg, "[output]\nscenes_per_shard = 2\n").unwrap();
    let made = base.join("made");
    let args = ["--config", path_str(&cfg), "--label"];
    assert_success(&common::run_preprocess(&common::csv_dir("forecasting_sample"), &common::map_dir(), &made, &args));
    let listed = read_json(&made.join("labels/manifest.json"))["shards"].clone();
    assert_eq!(
        listed,
        serde_json::json!([{"file": "labels-00000.parquet"}, {"file": "labels-00001.parquet"}, {"file": "labels-00002.parquet"}])
    );
    let copy = |name: &str| {
        let to = base.join(name);
        assert!(std::process::Command::new("cp").args(["-r", path_str(&made), path_str(&to)]).status().unwrap().success());
        to
    };
    let eval = |scenes: &Path| {
        run_htkit(&["eval", "--scenes", path_str(scenes), "--model", "cv", "--out", path_str(&scenes.join("r")), "--quiet"])
    };
    let refused = |o: &Output, file: &str, what: &str| {
        let e = stderr_text(o);
        assert_eq!(o.status.code(), Some(2), "{e}");
        assert!(e.contains(file) && e.contains(what), "`{file}`, `{what}` not in {e}");
    };

    // A listed label shard deleted: eval and merge name it.
    let gone = copy("gone");
    std::fs::remove_file(gone.join("labels/labels-00001.parquet")).unwrap();
    refused(&eval(&gone), "labels/labels-00001.parquet", "missing: ");
    refused(&eval(&gone), "labels-00001.parquet", "(1 of its 3 shards missing); run `htkit label` again");

    // A label shard the manifest does not list, copied in: eval and show --labels refuse it.
    let extra = copy("extra");
    for f in ["labels-00002.parquet", "labels-00002.report.json"] {
        std::fs::copy(extra.join("labels").join(f), extra.join("labels").join(f.replace("00002", "00007"))).unwrap();
    }
    refused(&eval(&extra), "labels/labels-00007.parquet", "a shard");
    refused(&eval(&extra), "labels-00007.parquet", "manifest.json does not list (copied in, or another run's)");
    let id = format!("forecasting_sample/{}", read_json(&made.join("manifest.json"))["shards"][0]["files"][0].as_str().unwrap());
    let o = run_htkit(&[
        "show",
        "--scenes",
        path_str(&extra),
        "--scene",
        id.trim_end_matches(".csv"),
        "--labels",
        path_str(&extra.join("labels")),
        "--out",
        path_str(&base.join("l.png")),
    ]);
    refused(&o, "labels-00007.parquet", "does not list");
    // A scene shard likewise: eval and label refuse it.
    let scenes_extra = copy("scenes_extra");
    std::fs::copy(scenes_extra.join("scenes-00000.parquet"), scenes_extra.join("scenes-00009.parquet")).unwrap();
    refused(&eval(&scenes_extra), "scenes-00009.parquet", "does not list");
    refused(&run_htkit(&["label", "--scenes", path_str(&scenes_extra), "--quiet"]), "scenes-00009.parquet", "does not list");

    // A label output of an older htkit (no list): refused naming the command; that command
    // lists the shards, keeps the finished ones, and eval then scores.
    let old = copy("old");
    let path = old.join("labels/manifest.json");
    let mut m = read_json(&path);
    m.as_object_mut().unwrap().remove("shards");
    std::fs::write(&path, m.to_string()).unwrap();
    let again = format!("made by an older htkit; run `htkit label --scenes {}` again", old.display());
    refused(&eval(&old), "labels/manifest.json", &again);
    let before = std::fs::metadata(old.join("labels/labels-00000.parquet")).unwrap().modified().unwrap();
    assert_success(&run_htkit(&["label", "--scenes", path_str(&old), "--quiet"]));
    assert_eq!(read_json(&path)["shards"], listed);
    assert_eq!(std::fs::metadata(old.join("labels/labels-00000.parquet")).unwrap().modified().unwrap(), before, "finished shards kept");
    assert_success(&eval(&old));
}
