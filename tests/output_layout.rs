//! `schemas/output_layout.json`, the names of htkit's output directories that the Python package
//! reads (`htkit.layout`), against the Rust writers: their constants and name functions, and
//! real outputs of the binary on the shared data (a partitioned preprocess, label and eval of
//! Argoverse 1, merged; `preprocess --label` of Argoverse 2): every file matches a name of the
//! layout and every name occurs, every manifest and report has exactly the keys listed, every
//! shard footer exactly the metadata keys, every identity the keys and values the layout derives.

mod common;

use common::{assert_success, path_str, read_json, run_htkit, run_preprocess};
use htkit::shard::manifest::{LabelManifest, MANIFEST, OutputKind, RUN_IDENTITY_KEY, RunIdentity, SceneManifest, output_kind};
use serde_json::Value;
use std::collections::BTreeSet;
use std::path::{Path, PathBuf};

fn layout() -> Value {
    read_json(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemas/output_layout.json"))
}

fn strings(v: &Value) -> Vec<String> {
    v.as_array().unwrap_or_else(|| panic!("not a list: {v}")).iter().map(|s| s.as_str().unwrap().to_string()).collect()
}

fn keys(v: &Value) -> BTreeSet<String> {
    v.as_object().unwrap_or_else(|| panic!("not an object: {v}")).keys().cloned().collect()
}

fn text<'a>(v: &'a Value, path: &[&str]) -> &'a str {
    path.iter().fold(v, |v, k| &v[*k]).as_str().unwrap_or_else(|| panic!("output_layout.json: no string at {}", path.join(".")))
}

/// A file-name template of the layout: literal text, `{shard}` (at least `digits` decimal
/// digits) and `{part}` (nothing, or the partition template with `{i}`, `{n}` numbers).
#[derive(Debug, Clone)]
enum Token {
    Lit(String),
    Digits(usize),
    Part(Vec<Token>),
}

struct Names {
    digits: usize,
    part: Vec<Token>,
}

impl Names {
    fn of(layout: &Value) -> Names {
        let digits = layout["placeholders"]["shard"]["digits"].as_u64().expect("placeholders.shard.digits") as usize;
        let part = tokens(text(layout, &["placeholders", "part", "template"]), &[("{i}", Token::Digits(1)), ("{n}", Token::Digits(1))]);
        Names { digits, part }
    }

    fn parse(&self, template: &str) -> Vec<Token> {
        tokens(template, &[("{shard}", Token::Digits(self.digits)), ("{part}", Token::Part(self.part.clone()))])
    }

    fn matches(&self, template: &str, name: &str) -> bool {
        match_tokens(&self.parse(template), name, false)
    }

    /// Matches with a `{part}` that is not empty.
    fn matches_partitioned(&self, template: &str, name: &str) -> bool {
        match_tokens(&self.parse(template), name, true)
    }

    /// The template with `{shard}` = `n` and `{part}` = `part`.
    fn format(&self, template: &str, n: usize, part: &str) -> String {
        template.replace("{shard}", &format!("{n:0width$}", width = self.digits)).replace("{part}", part)
    }
}

fn tokens(template: &str, placeholders: &[(&str, Token)]) -> Vec<Token> {
    let mut out = Vec::new();
    let mut rest = template;
    'outer: while !rest.is_empty() {
        for (p, t) in placeholders {
            if let Some(r) = rest.strip_prefix(p) {
                out.push(t.clone());
                rest = r;
                continue 'outer;
            }
        }
        assert!(!rest.starts_with('{'), "{template}: unknown placeholder at `{rest}`");
        let c = rest.chars().next().unwrap();
        match out.last_mut() {
            Some(Token::Lit(s)) => s.push(c),
            _ => out.push(Token::Lit(c.to_string())),
        }
        rest = &rest[c.len_utf8()..];
    }
    out
}

fn match_tokens(tokens: &[Token], s: &str, need_part: bool) -> bool {
    match tokens.split_first() {
        None => s.is_empty() && !need_part,
        Some((Token::Lit(l), rest)) => s.strip_prefix(l.as_str()).is_some_and(|r| match_tokens(rest, r, need_part)),
        Some((Token::Digits(min), rest)) => {
            let n = s.bytes().take_while(u8::is_ascii_digit).count();
            (*min..=n).any(|k| match_tokens(rest, &s[k..], need_part))
        }
        Some((Token::Part(part), rest)) => {
            let with_part = |sub: &str| {
                (0..=sub.len())
                    .filter(|&k| sub.is_char_boundary(k))
                    .any(|k| match_tokens(part, &sub[..k], false) && match_tokens(rest, &sub[k..], false))
            };
            (!need_part && match_tokens(rest, s, false)) || with_part(s)
        }
    }
}

#[test]
fn the_templates_match_what_they_say() {
    let l = layout();
    let names = Names::of(&l);
    assert!(names.matches("scenes-{shard}.parquet", "scenes-00003.parquet"));
    assert!(names.matches("scenes-{shard}.parquet", "scenes-123456.parquet"));
    assert!(!names.matches("scenes-{shard}.parquet", "scenes-0003.parquet"));
    assert!(!names.matches("scenes-{shard}.parquet", "scenes-00003.parquet.partial"));
    assert!(names.matches("summary{part}.json", "summary.json") && names.matches("summary{part}.json", "summary.part-1-of-3.json"));
    assert!(!names.matches_partitioned("summary{part}.json", "summary.json"));
    assert!(!names.matches("summary{part}.json", "summary.part-x-of-3.json"));
}

/// The constants and name functions of the Rust writers are the layout's.
#[test]
fn the_rust_names_are_the_layouts() {
    let l = layout();
    let names = Names::of(&l);
    assert_eq!(MANIFEST, text(&l, &["manifest"]));
    let md = &l["shard_metadata"]["keys"];
    assert_eq!(htkit::shard::writer::SCHEMA_KEY, text(md, &["schema"]));
    assert_eq!(htkit::shard::writer::VERSION_KEY, text(md, &["version"]));
    assert_eq!(htkit::shard::writer::DATASET_KEY, text(md, &["dataset"]));
    assert_eq!(htkit::shard::writer::TIME_BASE_KEY, text(md, &["time_base"]));
    assert_eq!(RUN_IDENTITY_KEY, text(md, &["run_identity"]));
    let model = &l["model_metadata"]["keys"];
    assert_eq!(htkit::predict::onnx::DATASET_KEY, text(model, &["dataset"]));
    assert_eq!(htkit::predict::onnx::TIME_BASE_KEY, text(model, &["time_base"]));
    let contract = htkit::predict::contract::contract_json();
    let model_keys: BTreeSet<String> = model.as_object().unwrap().values().map(|v| v.as_str().unwrap().to_string()).collect();
    assert_eq!(keys(&contract["metadata"]), model_keys, "the model contract's metadata keys");

    // The output kinds: OutputKind's serde names, each of the layout (a new variant does not compile here).
    let _every_kind = |k: OutputKind| match k {
        OutputKind::Scenes | OutputKind::Labels => (),
    };
    let kinds: BTreeSet<String> =
        [OutputKind::Scenes, OutputKind::Labels].iter().map(|k| serde_json::to_value(k).unwrap().as_str().unwrap().to_string()).collect();
    assert_eq!(kinds, keys(&l["kinds"]));
    let (scenes, labels) = (&l["kinds"]["scenes"], &l["kinds"]["labels"]);
    assert_eq!(strings(&scenes["identity_keys"]), SceneManifest::IDENTITY_KEYS);
    assert!(strings(&scenes["manifest_keys"]).starts_with(&["kind".to_string()]));

    // Shard, report and label names, of numbers below and above the padding.
    for n in [0, 3, 99_999, 123_456] {
        let scene = names.format(text(scenes, &["shard"]), n, "");
        assert!(names.matches(text(scenes, &["shard"]), &scene), "{scene}");
        assert_eq!(htkit::shard::reader::report_name(&scene), names.format(text(scenes, &["report"]), n, ""));
        let label = names.format(text(labels, &["shard"]), n, "");
        assert_eq!(htkit::shard::reader::label_name(&scene), label);
        assert_eq!(htkit::shard::reader::report_name(&label), names.format(text(labels, &["report"]), n, ""));
    }
    // The partition suffix, and the temporary name of a file being written.
    assert_eq!(htkit::jobs::Partition::WHOLE.suffix(), "");
    for p in ["0/2", "1/3", "11/12"] {
        let part = htkit::jobs::Partition::parse(p).unwrap();
        let want =
            text(&l, &["placeholders", "part", "template"]).replace("{i}", &part.index.to_string()).replace("{n}", &part.count.to_string());
        assert_eq!(part.suffix(), want, "{p}");
    }
    let partial = htkit::util::fs::partial_path(Path::new("o/scenes-00000.parquet"));
    assert_eq!(partial, Path::new(&format!("o/scenes-00000.parquet{}", text(&l, &["partial_suffix"]))));

    // The schema version each kind's column file names is the Rust one.
    let schemas = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemas");
    for (kind, version) in [(scenes, htkit::shard::schema::SCENE_SCHEMA_VERSION), (labels, htkit::shard::schema::LABEL_SCHEMA_VERSION)] {
        assert_eq!(read_json(&schemas.join(text(kind, &["columns"])))["schema"], version);
    }
    // The labels' default directory is a directory of a scene output.
    assert!(keys(&scenes["directories"]).contains(text(labels, &["default_directory"])));
}

/// What the layout says of one output directory of `kind`, checked against it; returns the
/// file templates that matched a file.
fn check_output(l: &Value, kind: &str, dir: &Path) -> BTreeSet<String> {
    let names = Names::of(l);
    let spec = &l["kinds"][kind];
    let templates = keys(&spec["files"]);
    let directories = keys(&spec["directories"]);
    let mut matched = BTreeSet::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let entry = entry.unwrap();
        let name = entry.file_name().to_string_lossy().into_owned();
        if entry.file_type().unwrap().is_dir() {
            assert!(directories.contains(&name), "{}: directory {name} is not in output_layout.json's {kind}.directories", dir.display());
            continue;
        }
        let hits: Vec<&String> = templates.iter().filter(|t| names.matches(t, &name)).collect();
        assert!(!hits.is_empty(), "{}: {name} matches no file of output_layout.json's {kind}.files {templates:?}", dir.display());
        matched.extend(hits.into_iter().cloned());
    }
    assert_eq!(output_kind(dir).ok().map(|k| serde_json::to_value(k).unwrap()), Some(Value::from(kind)), "{}", dir.display());

    // The manifest: exactly the keys listed (and the optional ones), its kind and schema.
    let manifest = read_json(&dir.join(text(l, &["manifest"])));
    let required: BTreeSet<String> = strings(&spec["manifest_keys"]).into_iter().collect();
    let optional: BTreeSet<String> = strings(&spec["optional_manifest_keys"]).into_iter().collect();
    let found = keys(&manifest);
    assert!(required.is_subset(&found), "{kind} manifest lacks {:?}", required.difference(&found).collect::<Vec<_>>());
    let unlisted: Vec<&String> = found.iter().filter(|k| !required.contains(*k) && !optional.contains(*k)).collect();
    assert!(unlisted.is_empty(), "{kind} manifest keys not in output_layout.json: {unlisted:?}");
    assert_eq!(manifest["kind"], kind);
    let columns = read_json(&PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("schemas").join(text(spec, &["columns"])));
    assert_eq!(manifest["schema"], columns["schema"], "{kind}: the schema of its column file");

    // The identity: the Rust manifest's keys and values are the layout's, derived from the
    // manifest as htkit.layout derives them (an identity group is the object of its keys).
    let identity = match kind {
        "scenes" => SceneManifest::read(dir).unwrap().identity(),
        _ => LabelManifest::read(dir).unwrap().identity(),
    };
    let identity_keys: BTreeSet<String> = strings(&spec["identity_keys"]).into_iter().collect();
    assert_eq!(keys(&identity), identity_keys, "{kind}: identity keys");
    let groups = &spec["identity_groups"];
    for k in &identity_keys {
        let derived = match groups.get(k) {
            Some(g) => Value::Object(strings(g).into_iter().map(|m| (m.clone(), manifest[&m].clone())).collect()),
            None => manifest[k].clone(),
        };
        assert_eq!(derived, identity[k], "{kind}: identity key {k} from the manifest");
    }
    for g in keys(groups) {
        assert!(identity_keys.contains(&g), "{kind}: identity group {g} is not an identity key");
    }
    let run = RunIdentity::of_dir(dir).unwrap();
    assert_eq!(run.metadata().key, RUN_IDENTITY_KEY);

    // Every shard: its report's keys, its footer's metadata keys and values.
    let md = &l["shard_metadata"];
    let mut footer_keys: BTreeSet<String> = md["keys"].as_object().unwrap().values().map(|v| v.as_str().unwrap().to_string()).collect();
    footer_keys.extend(strings(&md["other_keys"]));
    let report_keys: BTreeSet<String> = strings(&spec["report_keys"]).into_iter().collect();
    let optional_report: BTreeSet<String> = strings(&spec["optional_report_keys"]).into_iter().collect();
    let shard_template = text(spec, &["shard"]);
    let mut shards: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| names.matches(shard_template, n))
        .collect();
    shards.sort();
    assert!(!shards.is_empty(), "{}: no {shard_template}", dir.display());
    for shard in &shards {
        let report_name = htkit::shard::reader::report_name(shard);
        assert!(names.matches(text(spec, &["report"]), &report_name), "{report_name}");
        let report = read_json(&dir.join(&report_name));
        let found = keys(&report);
        assert!(report_keys.is_subset(&found), "{report_name} lacks {:?}", report_keys.difference(&found).collect::<Vec<_>>());
        let unlisted: Vec<&String> = found.iter().filter(|k| !report_keys.contains(*k) && !optional_report.contains(*k)).collect();
        assert!(unlisted.is_empty(), "{report_name}: keys not in output_layout.json's {kind}.report_keys: {unlisted:?}");

        let file = std::fs::File::open(dir.join(shard)).unwrap();
        let meta = parquet::file::metadata::ParquetMetaDataReader::new().parse_and_finish(&file).unwrap();
        let kv: std::collections::BTreeMap<String, String> = meta
            .file_metadata()
            .key_value_metadata()
            .map(|kv| kv.iter().map(|k| (k.key.clone(), k.value.clone().unwrap_or_default())).collect())
            .unwrap_or_default();
        assert_eq!(kv.keys().cloned().collect::<BTreeSet<_>>(), footer_keys, "{shard}: footer metadata keys");
        let value = |role: &str| kv[text(&md["keys"], &[role])].clone();
        assert_eq!(value("schema"), manifest["schema"].as_str().unwrap(), "{shard}");
        assert_eq!(value("version"), manifest["htkit_version"].as_str().unwrap(), "{shard}");
        assert_eq!(value("dataset"), manifest["dataset"].as_str().unwrap(), "{shard}");
        assert_eq!(serde_json::from_str::<Value>(&value("time_base")).unwrap(), manifest["time_base"], "{shard}");
        assert_eq!(value("run_identity"), report["run_identity"]["sha256"].as_str().unwrap(), "{shard}");
        assert_eq!(value("run_identity"), run.sha256, "{shard}");
        assert_eq!(report["run_identity"]["kind"], kind, "{shard}");
    }
    // The data metadata the writer makes is the layout's dataset and time base keys.
    let tb: htkit::timebase::TimeBase = serde_json::from_value(manifest["time_base"].clone()).unwrap();
    let data: BTreeSet<String> =
        htkit::shard::writer::data_metadata(htkit::dataset::DatasetKind::Argoverse1, &tb).into_iter().map(|k| k.key).collect();
    assert_eq!(data, [text(&md["keys"], &["dataset"]), text(&md["keys"], &["time_base"])].into_iter().map(String::from).collect());

    // A scene output: the plan's shards are its shard files, numbered by their place in the plan;
    // each has its label shard in the default label directory.
    if kind == "scenes" {
        let planned: Vec<String> = manifest["shards"].as_array().unwrap().iter().map(|s| s["file"].as_str().unwrap().to_string()).collect();
        assert_eq!(planned, shards);
        for (i, f) in planned.iter().enumerate() {
            assert_eq!(f, &names.format(shard_template, i, ""));
            let labels = dir.join(text(&l["kinds"]["labels"], &["default_directory"]));
            if labels.is_dir() {
                assert!(labels.join(htkit::shard::reader::label_name(f)).is_file(), "{}: the label shard of {f}", labels.display());
            }
        }
    }
    // A label output: its manifest lists its shard files, one per scene shard of the same number.
    if kind == "labels" {
        let listed: Vec<String> = manifest["shards"].as_array().unwrap().iter().map(|s| s["file"].as_str().unwrap().to_string()).collect();
        assert_eq!(listed, shards, "{}: the label manifest's shards", dir.display());
    }
    // A label output: the summary holds the counts where the layout says.
    if kind == "labels" {
        let summary_spec = &spec["summary"];
        let summary = read_json(&dir.join(text(summary_spec, &["file"])));
        let at = |key: &str| strings(&summary_spec[key]).iter().fold(&summary, |v, k| &v[k.as_str()]).clone();
        let classes = at("class_counts");
        let letters: BTreeSet<String> = htkit::maneuver::Maneuver::ALL.iter().map(|m| m.letter().to_string()).collect();
        assert_eq!(keys(&classes), letters, "{}: the class counts", dir.display());
        let agents: u64 = classes.as_object().unwrap().values().map(|v| v.as_u64().unwrap()).sum();
        assert_eq!(Value::from(agents), summary["all"]["agents"]);
        assert!(at("lane_pairs_positive").as_u64().unwrap() > 0 && at("lane_pairs_negative").as_u64().unwrap() > 0);
    }
    matched
}

fn check_all_matched(l: &Value, kind: &str, matched: &BTreeSet<String>) {
    let all = keys(&l["kinds"][kind]["files"]);
    let unseen: Vec<&String> = all.difference(matched).collect();
    assert!(unseen.is_empty(), "output_layout.json's {kind}.files {unseen:?}: no such file in a real output");
}

/// Made-by and what-is-it names: the messages that refuse one kind for the other.
fn check_kind_messages(l: &Value, scenes: &Path, labels: &Path) {
    let (s, k) = (&l["kinds"]["scenes"], &l["kinds"]["labels"]);
    let e = LabelManifest::read(scenes).unwrap_err().to_string();
    let want =
        format!("a {} output (made by {}), expected one made by {}", text(s, &["what"]), text(s, &["made_by"]), text(k, &["made_by"]));
    assert!(e.contains(&want), "{e}\nexpected: {want}");
    let e = SceneManifest::read(labels).unwrap_err().to_string();
    let want =
        format!("a {} output (made by {}), expected one made by {}", text(k, &["what"]), text(k, &["made_by"]), text(s, &["made_by"]));
    assert!(e.contains(&want), "{e}\nexpected: {want}");
}

#[test]
fn real_outputs_follow_the_layout() {
    let l = layout();
    let names = Names::of(&l);
    let base = common::temp_dir("output_layout");
    let labels_dir = text(&l["kinds"]["labels"], &["default_directory"]).to_string();

    // Argoverse 1, in three shards, preprocessed and labelled in two partitions, then merged.
    let cfg = common::write_shard_size_config(&base, 2, 2);
    let scenes = base.join("av1");
    let (csv, maps) = (common::csv_dir("forecasting_sample"), common::map_dir());
    for p in ["0/2", "1/2"] {
        assert_success(&run_preprocess(&csv, &maps, &scenes, &["--config", path_str(&cfg), "--partition", p]));
        assert_success(&run_htkit(&["label", "--scenes", path_str(&scenes), "--partition", p, "--quiet"]));
    }
    let labels = scenes.join(&labels_dir);
    assert_success(&run_htkit(&["merge", path_str(&scenes)]));
    assert_success(&run_htkit(&["merge", path_str(&labels)]));
    let matched = check_output(&l, "scenes", &scenes);
    check_all_matched(&l, "scenes", &matched);
    let matched = check_output(&l, "labels", &labels);
    check_all_matched(&l, "labels", &matched);
    check_kind_messages(&l, &scenes, &labels);

    // Its evaluation in two parts: only the eval parts' files, each partitioned.
    let eval = base.join("eval");
    for p in ["0/2", "1/2"] {
        assert_success(&run_htkit(&[
            "eval",
            "--scenes",
            path_str(&scenes),
            "--model",
            "cv",
            "--out",
            path_str(&eval),
            "--partition",
            p,
            "--quiet",
        ]));
    }
    let templates = keys(&l["eval_parts"]["files"]);
    let mut matched = BTreeSet::new();
    for entry in std::fs::read_dir(&eval).unwrap() {
        let name = entry.unwrap().file_name().to_string_lossy().into_owned();
        let hits: Vec<&String> = templates.iter().filter(|t| names.matches_partitioned(t, &name)).collect();
        assert!(!hits.is_empty(), "eval part file {name} matches no file of output_layout.json's eval_parts {templates:?}");
        matched.extend(hits.into_iter().cloned());
    }
    assert_eq!(matched, templates, "every eval part file is written");
    for t in &templates {
        for p in ["0/2", "1/2"] {
            let name = names.format(t, 0, &htkit::jobs::Partition::parse(p).unwrap().suffix());
            assert!(eval.join(&name).is_file(), "{name}");
        }
    }

    // Argoverse 2 (a map per scenario: reports with `maps`), labelled in the same pass.
    let av2 = base.join("av2");
    let split = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared/data/argoverse2");
    assert_success(&run_htkit(&["preprocess", "--scenario-dir", path_str(&split), "--out", path_str(&av2), "--label", "--quiet"]));
    check_output(&l, "scenes", &av2);
    check_output(&l, "labels", &av2.join(&labels_dir));
    assert_eq!(read_json(&av2.join(MANIFEST))["dataset"], htkit::dataset::DatasetKind::Argoverse2.name());
}
