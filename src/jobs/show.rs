//! The show job: finds a scene (or a report's worst cases), computes what the picture needs
//! (labels, a model's outputs) and writes the pictures. The drawing is [`crate::render`].

use arrow_array::{Array, Float64Array, Int32Array, StringArray};
use std::collections::{BTreeMap, HashMap};
use std::path::{Path, PathBuf};

use crate::config::Config;
use crate::dataset::DatasetKind;
use crate::error::{Context, Error, Result};
use crate::eval::metrics::score_trajectory;
use crate::eval::motion_metrics::miss::{is_match, scaled_thresholds, speed_scale_factor};
use crate::eval::motion_scoring::{agent_group, config_for, ranked_modes, scene_tracks};
use crate::label::{AgentLabel, label_scene, reasons};
use crate::map::MapDrawables;
use crate::predict::{LaneInput, ModelInput, ModelSpec, Prediction};
use crate::render::gallery::{Case, index_html};
use crate::render::{Format, views, write_picture};
use crate::scene::Scene;
use crate::shard::labels::read_labels;
use crate::shard::manifest::SceneManifest;
use crate::shard::reader::{column, read_batches, read_shard, stream_batches};
use crate::shard::scenes::{batch_to_scenes, find_scene};
use crate::trajectory_type::{MotionState, classify_trajectory};
use crate::util::fs::{create_dir, write_atomic};

/// What to draw (the `htkit show` arguments).
#[derive(Debug, Clone)]
pub struct ShowJob {
    pub scenes: PathBuf,
    pub scene: Option<String>,
    pub agent: Option<usize>,
    pub relations: bool,
    pub vector: Option<usize>,
    /// `--labels`: Some(None) recomputes the labels, Some(Some(dir)) also reads the stored ones.
    pub labels: Option<Option<PathBuf>>,
    pub model: Option<String>,
    pub report: Option<PathBuf>,
    pub worst: usize,
    pub by_decision: bool,
    pub out: Option<PathBuf>,
}

pub fn run(job: &ShowJob, cfg: &Config) -> Result<i32> {
    if let Some(report) = &job.report {
        return gallery(job, report, cfg);
    }
    let Some(id) = &job.scene else {
        return Err(Error::usage("give --scene <scene id> (or --report <eval out dir> --worst N for a gallery)"));
    };
    let format = match &job.out {
        Some(p) => Format::of(p)
            .ok_or_else(|| Error::usage(format!("--out {}: the picture's format follows the file name, .svg or .png", p.display())))?,
        None => Format::Png,
    };
    let scene = find_scene(&job.scenes, id)?;
    let agent = match job.agent {
        Some(i) if i >= scene.agents.len() => {
            return Err(Error::usage(format!(
                "--agent {i}: scene {} has {} agents (0..={})",
                scene.scene_id,
                scene.agents.len(),
                scene.agents.len() - 1
            )));
        }
        a => a,
    };
    let mut areas = MapAreas::of(&job.scenes);
    let areas = areas.get(&scene);
    let areas = areas.as_ref();
    let (svg, what) = if job.relations {
        let j = match job.vector {
            Some(j) if j >= scene.vectors.len() => {
                return Err(Error::usage(format!(
                    "--vector {j}: scene {} has {} lane vectors (0..={})",
                    scene.scene_id,
                    scene.vectors.len(),
                    scene.vectors.len().saturating_sub(1)
                )));
            }
            Some(j) => j,
            None => nearest_vector(&scene, agent.unwrap_or(0))
                .ok_or_else(|| Error::usage(format!("scene {} has no lane vectors to show relations of", scene.scene_id)))?,
        };
        (views::relations_picture(&scene, j, areas), format!("relations-v{j}"))
    } else if let Some(model) = &job.model {
        let i = agent.unwrap_or(0);
        let spec = ModelSpec::parse(model, &scene.time_base)?;
        let pred = predict(&spec, &scene)?;
        let label = label_scene(&scene, &cfg.label).into_iter().nth(i);
        let score = agent_score(&scene, i, &pred, cfg);
        let miss = miss_test(&scene, i, &pred);
        (
            views::model_picture(&scene, i, &spec.name(), &pred, label.as_ref(), score, miss.as_ref(), areas),
            format!("a{i}-{}", sanitise(&spec.name())),
        )
    } else if let Some(labels) = &job.labels {
        let i = agent.unwrap_or(0);
        let label = label_scene(&scene, &cfg.label).into_iter().nth(i).ok_or_else(|| Error::scene(&scene.scene_id, "no agent to label"))?;
        let stored = match labels {
            Some(dir) => Some(stored_note(dir, &scene.scene_id, &label)?),
            None => None,
        };
        let why = reasons(&label.measured, &cfg.label, &scene.time_base);
        (views::label_picture(&scene, i, &label, &cfg.label, &why, stored.as_deref(), areas), format!("a{i}-labels"))
    } else {
        (views::scene_picture(&scene, agent, areas), agent.map_or("scene".to_string(), |i| format!("a{i}")))
    };
    let out = job.out.clone().unwrap_or_else(|| PathBuf::from(format!("{}-{what}.{}", sanitise(&scene.scene_id), format.extension())));
    write_picture(&out, svg, format)?;
    match &job.out {
        Some(_) => println!("wrote {}", out.display()),
        // Without --out the picture lands in the working directory: say which, in full.
        None => {
            let full = std::env::current_dir().map(|d| d.join(&out)).unwrap_or_else(|_| out.clone());
            println!("wrote {} (no --out given: the current directory; --out <file.svg|.png> puts it elsewhere)", full.display());
        }
    }
    Ok(0)
}

/// Where the map areas of a scene output's scenes are read from (the manifest's dataset and
/// input directory, and for a dataset whose input files hold many scenes, the files of each
/// scene's shard), saying once on stderr when they cannot be: a picture is drawn without
/// them then, never refused for it.
struct MapAreas {
    /// (dataset, input directory) from the manifest; None where it records none.
    source: Option<(DatasetKind, PathBuf)>,
    /// The scene output and each shard's input files, in shard order (empty without a manifest).
    scenes: PathBuf,
    shards: Vec<(String, Vec<String>)>,
    /// Scene id → index into `shards`, read on first need (the `scene_id` column only).
    shard_of: Option<HashMap<String, usize>>,
    /// Whether show has said why a scene's areas could not be read (it says so once).
    noticed: bool,
}

impl MapAreas {
    fn of(scenes: &Path) -> MapAreas {
        let manifest = SceneManifest::read(scenes).ok();
        let source = manifest.as_ref().map(|m| (m.data.dataset, PathBuf::from(&m.input_dir)));
        let shards = manifest.map(|m| m.shards.into_iter().map(|s| (s.file, s.files)).collect()).unwrap_or_default();
        MapAreas { source, scenes: scenes.to_path_buf(), shards, shard_of: None, noticed: false }
    }

    /// The input files of the shard that holds scene `scene_id`; empty where it is not found
    /// (the dataset then searches every input).
    fn files_of(&mut self, scene_id: &str) -> Vec<String> {
        let (scenes, shards) = (&self.scenes, &self.shards);
        let index = self.shard_of.get_or_insert_with(|| {
            let mut index = HashMap::new();
            for (k, (file, _)) in shards.iter().enumerate() {
                // A shard that cannot be read here holds no scene for this index: its scenes'
                // drawables are searched for in every input instead.
                let path = scenes.join(file);
                let Ok(batches) = stream_batches(&path, 1024, Some(&["scene_id"])) else { continue };
                for b in batches.map_while(|b| b.ok()) {
                    let Ok(ids) = column::<StringArray>(&b, "scene_id") else { break };
                    for r in 0..b.num_rows() {
                        index.entry(ids.value(r).to_string()).or_insert(k);
                    }
                }
            }
            index
        });
        index.get(scene_id).map(|&k| shards[k].1.clone()).unwrap_or_default()
    }

    /// The drawables of `scene`'s map; None where its dataset has none (Argoverse 1) or they
    /// cannot be read (said once).
    fn get(&mut self, scene: &Scene) -> Option<MapDrawables> {
        let (dataset, dir) = self.source.clone().filter(|(d, _)| d.has_map_drawables())?;
        let why = if dir.as_os_str().is_empty() {
            "the scene manifest records no input directory (made by an older htkit)".to_string()
        } else if !dir.is_dir() {
            format!("the input directory {} is not there any more", dir.display())
        } else {
            let files = if dataset.scenes_share_input_files() { self.files_of(&scene.scene_id) } else { Vec::new() };
            match dataset.map_drawables(&dir, &scene.sequence_id, &files) {
                Ok(d) => return d,
                Err(r) => r.to_string(),
            }
        };
        if !self.noticed {
            self.noticed = true;
            eprintln!("show: drawing without the map's crossings, areas, road lines and signals: {why}");
        }
        None
    }
}

/// A scene id or model name as a file name: `/` and anything odd become `_`.
fn sanitise(s: &str) -> String {
    s.chars().map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '.' { c } else { '_' }).collect()
}

/// The lane vector nearest agent `i` at t = 0 (the default of `--relations`).
fn nearest_vector(scene: &Scene, i: usize) -> Option<usize> {
    let p = scene.agents.get(i)?.position;
    let d = |v: &crate::scene::LaneVector| {
        let (a, b) = v.endpoints();
        crate::util::geometry::point_segment_distance([p[0] as f64, p[1] as f64], a, b)
    };
    (0..scene.vectors.len()).min_by(|&a, &b| d(&scene.vectors[a]).total_cmp(&d(&scene.vectors[b])).then(a.cmp(&b)))
}

fn predict(spec: &ModelSpec, scene: &Scene) -> Result<Prediction> {
    let lanes = LaneInput::new(scene);
    spec.predictor()?.predict(&ModelInput::new(&scene.agents, &lanes, &scene.time_base)).context(format!("scene {}", scene.scene_id))
}

/// minADE / minFDE of agent `i` over the top-K modes, when its future is complete.
fn agent_score(scene: &Scene, i: usize, pred: &Prediction, cfg: &Config) -> Option<(f64, f64)> {
    let a = &scene.agents[i];
    if !scene.has_future() || !a.future_valid.iter().all(|&v| v) {
        return None;
    }
    let modes: Vec<Vec<[f32; 2]>> = (0..pred.num_modes).map(|k| pred.trajectory(i, k).collect()).collect();
    let s = score_trajectory(&modes, pred.probabilities(i), &a.future, cfg.eval.top_k, cfg.eval.miss_threshold);
    Some((s.min_ade_k6, s.min_fde_k6))
}

/// The challenge's miss test of agent `i` under `pred`, as the metrics compute it
/// ([`crate::eval::motion_metrics::miss`] on [`scene_tracks`] and [`agent_group`], in the world
/// frame), carried to the scene frame for the picture: at each measurement step the box of the
/// scaled thresholds around the true position along the true heading, each of the first K
/// modes' point there, the modes that match; and the agent's trajectory type as the mAP
/// buckets read it. None where the scene's time base is not the challenge's or it has no
/// future.
fn miss_test(scene: &Scene, i: usize, pred: &Prediction) -> Option<views::MissTest> {
    let config = config_for(&scene.time_base)?;
    if !scene.has_future() {
        return None;
    }
    let tracks = scene_tracks(scene);
    let track = tracks.get(i)?;
    let by_id = BTreeMap::from([(track.id, track)]);
    let group = agent_group(&config, scene, pred, i);
    let modes = ranked_modes(&config, pred, i);
    let states: Vec<MotionState> = track.states.iter().map(|s| s.motion()).collect();
    let now = track.states.get(config.current_track_step());
    let mut boxes = Vec::new();
    let mut unmeasured = Vec::new();
    for step in &config.step_configurations {
        let label = format!("{} s", config.seconds(step.measurement_step));
        let Some(truth) = track.states.get(config.prediction_to_track_step(step.measurement_step)).filter(|s| s.valid) else {
            unmeasured.push(label);
            continue;
        };
        let (lateral, longitudinal) = scaled_thresholds(&config, track, step);
        let mut points = Vec::new();
        let mut hits = Vec::new();
        for (alt, &k) in group.alternatives.iter().zip(&modes) {
            let Some(p) = alt.trajectories.first().and_then(|t| t.points.get(step.measurement_step)) else { continue };
            let finite = p[0].is_finite() && p[1].is_finite();
            points.push((k, scene.frame.to_scene([p[0] as f64, p[1] as f64])));
            // A non-finite point matches nothing (the metrics refuse it outright).
            if finite && is_match(&config, alt, &by_id, step) == Some(true) {
                hits.push(k);
            }
        }
        boxes.push(views::MissBox {
            label,
            step: step.measurement_step,
            centre: scene.frame.to_scene([truth.x, truth.y]),
            heading: scene.frame.heading_to_scene(truth.heading as f64),
            half: [longitudinal, lateral],
            points,
            hits,
        });
    }
    Some(views::MissTest {
        trajectory_type: classify_trajectory(&states, config.current_track_step()),
        speed: now.map_or(0.0, |s| s.vx.hypot(s.vy) as f64),
        scale: speed_scale_factor(&config, track),
        k: config.max_predictions,
        boxes,
        unmeasured,
    })
}

/// What the stored label of this agent says beside the recomputed one.
fn stored_note(dir: &Path, scene_id: &str, label: &AgentLabel) -> Result<String> {
    // The shards its manifest lists (checked against the directory), not a glob.
    let files = crate::shard::manifest::LabelManifest::read(dir)?.files().unwrap_or_default();
    for file in &files {
        let path = dir.join(file);
        for row in read_labels(dir, file)? {
            if row.scene_id == scene_id && row.label.agent_index == label.agent_index {
                let l = &row.label;
                return Ok(if l.maneuver == label.maneuver && l.rule == label.rule {
                    format!("stored label in {}: {} ({}), the same", path.display(), l.maneuver.letter(), l.rule.name())
                } else {
                    format!(
                        "stored label in {}: {} ({}) — differs from this config's; relabel?",
                        path.display(),
                        l.maneuver.letter(),
                        l.rule.name()
                    )
                });
            }
        }
    }
    Err(Error::usage(format!(
        "--labels {}: no label of {scene_id} agent #{} there (made from other scenes?)",
        dir.display(),
        label.agent_index
    )))
}

/// A row of the eval report's agents.parquet.
struct ReportRow {
    scene_id: String,
    agent_index: usize,
    model: String,
    min_ade: f64,
    min_fde: f64,
    true_class: Option<String>,
    predicted_class: Option<String>,
}

fn read_report_rows(path: &Path) -> Result<Vec<ReportRow>> {
    let mut rows = Vec::new();
    for b in read_batches(path).in_file(path)? {
        let ids = column::<StringArray>(&b, "scene_id").in_file(path)?;
        let agents = column::<Int32Array>(&b, "agent_index").in_file(path)?;
        let models = column::<StringArray>(&b, "model").in_file(path)?;
        let noise = column::<StringArray>(&b, "noise").in_file(path)?;
        let ade = column::<Float64Array>(&b, "min_ade_k6").in_file(path)?;
        let fde = column::<Float64Array>(&b, "min_fde_k6").in_file(path)?;
        let t = column::<StringArray>(&b, "true_class").in_file(path)?;
        let p = column::<StringArray>(&b, "predicted_class").in_file(path)?;
        for r in 0..b.num_rows() {
            if noise.value(r) != "clean" {
                continue;
            }
            let opt = |a: &StringArray| (!a.is_null(r)).then(|| a.value(r).to_string());
            rows.push(ReportRow {
                scene_id: ids.value(r).to_string(),
                agent_index: usize::try_from(agents.value(r))
                    .map_err(|_| Error::data(format!("row {r}: agent_index {} is negative", agents.value(r))))
                    .in_file(path)?,
                model: models.value(r).to_string(),
                min_ade: ade.value(r),
                min_fde: fde.value(r),
                true_class: opt(t),
                predicted_class: opt(p),
            });
        }
    }
    Ok(rows)
}

/// `--report --worst N`: the N agents with the largest minFDE of one model (or, with
/// `--by decision`, those whose maneuver was predicted wrong, largest minFDE first), one
/// picture each, and index.html.
fn gallery(job: &ShowJob, report: &Path, cfg: &Config) -> Result<i32> {
    let agents_file = report.join("agents.parquet");
    let report_json = report.join("report.json");
    let rows = read_report_rows(&agents_file)?;
    let meta = crate::util::fs::read_json(&report_json)?;
    let manifest = SceneManifest::read(&job.scenes)?;
    let time_base = manifest.data.time_base;
    let models: Vec<(String, String)> = meta["models"]
        .as_array()
        .map(|a| {
            a.iter()
                .filter_map(|m| Some((m["name"].as_str()?.to_string(), m["file"].as_str().or_else(|| m["name"].as_str())?.to_string())))
                .collect()
        })
        .unwrap_or_default();
    let (name, spec) = match &job.model {
        Some(m) => {
            let spec = ModelSpec::parse(m, &time_base)?;
            (spec.name(), spec)
        }
        None => {
            let (name, file) =
                models.first().ok_or_else(|| Error::Data { path: Some(report_json.clone()), message: "lists no models".into() })?;
            (name.clone(), ModelSpec::parse(file, &time_base).context(format!("the report's model {name} (give --model)"))?)
        }
    };
    let mut chosen: Vec<&ReportRow> = rows.iter().filter(|r| r.model == name).collect();
    if chosen.is_empty() {
        let names: Vec<&str> = models.iter().map(|m| m.0.as_str()).collect();
        return Err(Error::usage(format!("model {name} is not in {} (it scored: {})", agents_file.display(), names.join(", "))));
    }
    if job.by_decision {
        chosen.retain(|r| r.true_class.is_some() && r.predicted_class.is_some() && r.true_class != r.predicted_class);
    }
    chosen.sort_by(|a, b| b.min_fde.total_cmp(&a.min_fde).then(a.scene_id.cmp(&b.scene_id)).then(a.agent_index.cmp(&b.agent_index)));
    chosen.truncate(job.worst);
    let out = job.out.clone().unwrap_or_else(|| report.join("gallery"));
    create_dir(&out)?;
    // Every scene needed, read in one pass over the shards.
    let wanted: BTreeMap<&str, ()> = chosen.iter().map(|r| (r.scene_id.as_str(), ())).collect();
    let mut scenes: BTreeMap<String, Scene> = BTreeMap::new();
    for f in manifest.files() {
        let path = job.scenes.join(&f);
        if !path.is_file() || scenes.len() == wanted.len() {
            continue;
        }
        for b in read_shard(&job.scenes, &f)? {
            let ids = column::<StringArray>(&b, "scene_id").in_file(&path)?;
            for r in 0..b.num_rows() {
                if wanted.contains_key(ids.value(r)) {
                    for s in batch_to_scenes(&b.slice(r, 1), &time_base).in_file(&path)? {
                        scenes.insert(s.scene_id.clone(), s);
                    }
                }
            }
        }
    }
    let mut cases = Vec::new();
    let mut areas = MapAreas::of(&job.scenes);
    for (n, r) in chosen.iter().enumerate() {
        let scene = scenes.get(&r.scene_id).ok_or_else(|| {
            Error::usage(format!("scene {} of {} is not in {} (another split?)", r.scene_id, agents_file.display(), job.scenes.display()))
        })?;
        let pred = predict(&spec, scene)?;
        let label = label_scene(scene, &cfg.label).into_iter().nth(r.agent_index);
        let drawables = areas.get(scene);
        let miss = miss_test(scene, r.agent_index, &pred);
        let svg = views::model_picture(
            scene,
            r.agent_index,
            &name,
            &pred,
            label.as_ref(),
            Some((r.min_ade, r.min_fde)),
            miss.as_ref(),
            drawables.as_ref(),
        );
        let file = format!("{:03}-{}-a{}.png", n + 1, sanitise(&r.scene_id), r.agent_index);
        write_picture(&out.join(&file), svg, Format::Png)?;
        cases.push(Case {
            picture: file,
            scene_id: r.scene_id.clone(),
            agent_index: r.agent_index,
            min_fde: r.min_fde,
            min_ade: r.min_ade,
            true_class: r.true_class.clone(),
            predicted_class: r.predicted_class.clone(),
        });
    }
    let how = format!(
        "{} agents of {} in {} with the largest K=6 minFDE{}, clean inputs; each picture shows the model's modes, its maneuver and lane probabilities.",
        cases.len(),
        name,
        agents_file.display(),
        if job.by_decision { " among those whose maneuver was predicted wrong" } else { "" }
    );
    write_atomic(&out.join("index.html"), index_html(&format!("htkit show: worst cases of {name}"), &how, &cases).as_bytes())?;
    println!("wrote {} pictures and {}", cases.len(), out.join("index.html").display());
    Ok(0)
}
