//! A full disk, for real: each writer runs with its output on a tmpfs too small for it (mounted
//! in a user and mount namespace of its own, `unshare -rm`: no root needed, nothing left behind).
//! The run fails with exit 2 and an error naming the file and "No space left on device"; no
//! `.partial` file or half-written output is left (docs/reference.md §2.5). The file-size-limit
//! tests (`ulimit -f`) take the same cleanup path; this one is the disk itself.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;

use common::{assert_success, path_str, run_htkit, run_preprocess, stderr_text};

/// Whether this machine lets a process mount a tmpfs in namespaces of its own. CI must (the
/// check would otherwise never run there); elsewhere the test says it is skipped.
fn namespaces_work() -> bool {
    let ok = Command::new("unshare").args(["-rm", "sh", "-c", "mount -t tmpfs -o size=4k tmpfs /tmp"]).status().is_ok_and(|s| s.success());
    if !ok {
        assert!(std::env::var_os("CI").is_none(), "CI runs this test: `unshare -rm` + a tmpfs mount must work there");
        println!("skipped: `unshare -rm` cannot mount a tmpfs on this machine");
    }
    ok
}

/// What a run of `htkit args` with `dir` a fresh tmpfs of `kib` KiB gives (kib 0: a tmpfs of
/// 64 KiB filled to the last byte before the run, by a file `.filler` that is not listed): exit
/// status, stderr, and every file left in `dir` (relative paths) after it exited.
fn on_full_disk(dir: &Path, kib: usize, args: &[&str]) -> (Option<i32>, String, Vec<String>) {
    std::fs::create_dir_all(dir).unwrap();
    let (size, fill) = if kib == 0 { (64, "dd if=/dev/zero of=\"$0/.filler\" bs=1k 2>/dev/null; ") } else { (kib, "") };
    let script = format!(
        "mount -t tmpfs -o size={size}k tmpfs \"$0\" || exit 99; {fill}\"$@\"; rc=$?; cd \"$0\" && find . -type f ! -name .filler | sort; exit $rc"
    );
    let o = Command::new("unshare")
        .args(["-rm", "sh", "-c", &script, path_str(dir), env!("CARGO_BIN_EXE_htkit")])
        .args(args)
        .output()
        .expect("run unshare");
    let left = String::from_utf8_lossy(&o.stdout).lines().filter(|l| l.starts_with("./")).map(|l| l[2..].to_string()).collect();
    (o.status.code(), stderr_text(&o), left)
}

fn assert_refused_cleanly(what: &str, (code, err, left): &(Option<i32>, String, Vec<String>), file: &str) {
    assert_eq!(*code, Some(2), "{what}: {err}");
    assert!(err.contains(file) && err.contains("No space left on device"), "{what}: names the file and the cause: {err}");
    assert!(!left.iter().any(|f| f.ends_with(".partial")), "{what}: no .partial left: {left:?}");
}

/// `eval` of the built-in cv on `scenes` into `out`, writing the submission `file`, with `extra`.
fn cv_submission<'a>(scenes: &'a Path, out: &'a Path, file: &'a Path, extra: &[&'a str]) -> Vec<&'a str> {
    let mut args = vec!["eval", "--scenes", path_str(scenes), "--out", path_str(out), "--quiet", "--model", "cv"];
    args.extend_from_slice(extra);
    args.extend(["--submission", path_str(file)]);
    args
}

fn temp(name: &str) -> PathBuf {
    common::temp_dir(&format!("full_disk_{name}"))
}

#[test]
fn preprocess_and_label_on_a_full_disk_fail_naming_the_file_and_leave_no_partial() {
    if !namespaces_work() {
        return;
    }
    let root = temp("pre");
    let disk = root.join("disk");
    let csv = common::csv_dir("numbered_1_to_200");
    let maps = common::map_dir();
    // 64 KiB: the manifest fits, the scene shard of 194 sequences (about 1 MB) does not.
    let r = on_full_disk(
        &disk,
        64,
        &["preprocess", "--csv-dir", path_str(&csv), "--map-dir", path_str(&maps), "--out", path_str(&disk), "--quiet"],
    );
    assert_refused_cleanly("preprocess", &r, "scenes-00000.parquet");
    assert!(!r.2.iter().any(|f| f == "scenes-00000.parquet"), "no shard: {:?}", r.2);
    // label: the scenes on a real disk, the labels on a full one.
    let scenes = root.join("scenes");
    assert_success(&run_preprocess(&csv, &maps, &scenes, &[]));
    let r = on_full_disk(&disk, 16, &["label", "--scenes", path_str(&scenes), "--out", path_str(&disk), "--quiet"]);
    assert_refused_cleanly("label", &r, "labels-00000.parquet");
    assert!(!r.2.iter().any(|f| f == "labels-00000.parquet"), "no label shard: {:?}", r.2);
    // eval's report and pictures on a full disk.
    let r = on_full_disk(&disk, 8, &["eval", "--scenes", path_str(&scenes), "--model", "cv", "--out", path_str(&disk), "--quiet"]);
    assert_eq!(r.0, Some(2), "eval: {}", r.1);
    assert!(r.1.contains("No space left on device"), "eval: {}", r.1);
    assert!(!r.2.iter().any(|f| f.ends_with(".partial")), "eval: no .partial left: {:?}", r.2);
}

#[test]
fn a_submission_on_a_full_disk_fails_naming_the_file_and_leaves_nothing() {
    if !namespaces_work() {
        return;
    }
    let root = temp("sub");
    let scenes = root.join("scenes");
    let split = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&split), "--out", path_str(&scenes), "--quiet"]));
    let disk = root.join("disk");
    let file = disk.join("submission.parquet");
    // 8 KiB: the 22 scenarios' 6 modes of 60 points are about 100 KB.
    let r = on_full_disk(&disk, 8, &cv_submission(&scenes, &root.join("r"), &file, &[]));
    assert_refused_cleanly("AV2 submission", &r, "submission.parquet");
    assert!(r.2.is_empty(), "nothing left on the disk: {:?}", r.2);
    // WOMD's archive.
    let Some(womd) = common::womd::womd_scenes(&root.join("womd")) else { return };
    let config = root.join("submission.toml");
    std::fs::write(&config, common::womd::SUBMISSION_HEADER).unwrap();
    let archive = disk.join("submission.tar.gz");
    // The archive of 2 scenarios is about 3 KB: the disk is full before the run.
    let extra = ["--agents", "target", "--config", path_str(&config)];
    let r = on_full_disk(&disk, 0, &cv_submission(&womd, &root.join("rw"), &archive, &extra));
    assert_refused_cleanly("WOMD submission", &r, "submission.tar.gz");
    assert!(r.2.is_empty(), "nothing left on the disk: {:?}", r.2);
}
