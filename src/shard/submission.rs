//! Argoverse 2 motion-forecasting challenge submissions (docs/reference.md §6.3): the Parquet
//! file the challenge server takes (av2-api `av2/datasets/motion_forecasting/eval/submission.py`),
//! written by `htkit eval --model … --submission <file>` and read back by `htkit eval
//! --predictions <file>`.
//!
//! One row per (scenario, track, mode): `scenario_id` (string), `track_id` (string),
//! `probability` (float), `predicted_trajectory_x` and `predicted_trajectory_y` (lists of 60
//! floats), city frame. The probabilities are the scenario's: one per mode, the same for every
//! track of the scenario, summing to 1; at most 6 modes. The same checks ([`check`]) run before a
//! file is written and before one is scored, and every defect names its (scenario, track).

use arrow_array::builder::{Float64Builder, ListBuilder};
use arrow_array::{Array, ArrayRef, Float32Array, Float64Array, ListArray, RecordBatch, StringArray};
use arrow_schema::{DataType, Field, Schema};
use parquet::arrow::ArrowWriter;
use parquet::arrow::arrow_reader::ParquetRecordBatchReaderBuilder;
use parquet::basic::{Compression, ZstdLevel};
use parquet::file::properties::WriterProperties;
use std::collections::{HashMap, HashSet};
use std::fmt;
use std::path::Path;
use std::sync::Arc;

use super::reader::read_foreign_batches;
use crate::dataset::ChallengeFormat;
use crate::error::{Context, Error, Result};
use crate::predict::Prediction;
use crate::scene::Scene;

/// The submission's columns, in av2-api's order (`SUBMISSION_COL_NAMES`): the scenario and track
/// ids under the names of AV2's scenario files (the dataset layer's), then the forecast.
pub const COLUMNS: [&str; 5] = [IDS[0], IDS[1], "probability", "predicted_trajectory_x", "predicted_trajectory_y"];

const IDS: [&str; 2] = ChallengeFormat::Av2Parquet.id_columns();

/// htkit's own predictions format (docs/reference.md §5.8): the columns that identify it.
pub const HTKIT_COLUMNS: [&str; 4] = ["scene_id", "agent_index", "trajectories", "probabilities"];

/// The challenge's limit on modes (worlds) per scenario.
pub const MAX_MODES: usize = 6;

/// `np.isclose(1, sum)` as av2-api's `ChallengeSubmission` checks a scenario's probabilities:
/// |1 − sum| ≤ atol + rtol · |sum|.
pub const SUM_ATOL: f64 = 1e-8;
pub const SUM_RTOL: f64 = 1e-5;

/// How far the probability of a mode may differ between two tracks of one scenario (the
/// challenge takes one value per scenario and mode; av2-api silently keeps the last track's).
pub const SAME_PROBABILITY_TOLERANCE: f64 = 1e-6;

/// Defects listed in an error message; the rest are counted.
const LISTED_DEFECTS: usize = 20;

/// One track's forecast: K modes of t_fut points, city frame.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackForecast {
    pub track_id: String,
    pub modes: Vec<Vec<[f64; 2]>>,
}

/// One scenario's forecast: the K mode probabilities and the forecast tracks.
#[derive(Debug, Clone, PartialEq)]
pub struct ScenarioForecast {
    pub scenario_id: String,
    pub probabilities: Vec<f64>,
    pub tracks: Vec<TrackForecast>,
}

/// What a submission must hold for one scene: the tracks it must forecast (`required`, the
/// focal first) and the scene's other tracks (`others`: AV2's forecasts of these are not
/// scored), by the challenge's track ids (AV2: strings; WOMD: int32 object ids).
#[derive(Debug, Clone, PartialEq)]
pub struct Expected<Id = String> {
    pub scenario_id: String,
    /// `<split>/<scenario_id>`.
    pub scene_id: String,
    pub required: Vec<Id>,
    pub others: Vec<Id>,
}

/// Whether a submitted point (world frame, m) can be scored: finite, and within
/// ±[`crate::dataset::MAX_SCENE_COORDINATE_M`] (a point 1e30 m away is no prediction).
pub(super) fn is_world_point(x: f64, y: f64) -> bool {
    let bound = crate::dataset::MAX_SCENE_COORDINATE_M;
    x.abs() <= bound && y.abs() <= bound
}

/// What a point refused by [`is_world_point`] is not.
pub(super) fn not_a_point() -> String {
    format!("not a finite position within ±{} m", crate::util::num::show(crate::dataset::MAX_SCENE_COORDINATE_M))
}

/// A submitted point for a message, its numbers as numbers (`1e30`, not 31 digits).
pub(super) fn point<T: Copy + Into<f64> + std::fmt::Display + std::fmt::LowerExp>(x: T, y: T) -> String {
    format!("({}, {})", crate::util::num::show(x), crate::util::num::show(y))
}

/// Something wrong with a submission, named by scenario (and track where there is one).
#[derive(Debug, Clone, PartialEq)]
pub struct Defect {
    pub scenario_id: String,
    pub track_id: Option<String>,
    pub what: String,
}

impl fmt::Display for Defect {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match &self.track_id {
            Some(t) => write!(f, "scenario {}, track {}: {}", self.scenario_id, t, self.what),
            None => write!(f, "scenario {}: {}", self.scenario_id, self.what),
        }
    }
}

fn defect(scenario: &str, track: Option<&str>, what: String) -> Defect {
    Defect { scenario_id: scenario.to_string(), track_id: track.map(str::to_string), what }
}

/// The defects as one message: a count, then up to 20 of them, one a line.
pub fn defects_message(defects: &[Defect]) -> String {
    let mut s = format!("{} defect{}", defects.len(), if defects.len() == 1 { "" } else { "s" });
    for d in defects.iter().take(LISTED_DEFECTS) {
        s.push_str(&format!("\n  {d}"));
    }
    if defects.len() > LISTED_DEFECTS {
        s.push_str(&format!("\n  … and {} more", defects.len() - LISTED_DEFECTS));
    }
    s
}

/// The tracks of `scene` a submission forecasts: `selected[a]` for each agent (the focal,
/// index 0, always among them).
pub fn expected(scene: &Scene, selected: impl Fn(usize) -> bool) -> Expected {
    let (mut required, mut others) = (Vec::new(), Vec::new());
    for (a, agent) in scene.agents.iter().enumerate() {
        let list = if a == 0 || selected(a) { &mut required } else { &mut others };
        list.push(agent.track_id.clone());
    }
    Expected { scenario_id: scene.sequence_id.clone(), scene_id: scene.scene_id.clone(), required, others }
}

/// `p` renormalised to sum 1 (uniform where it sums to 0).
fn normalised(p: impl Iterator<Item = f64> + Clone) -> Vec<f64> {
    let (sum, n) = (p.clone().sum::<f64>(), p.clone().count());
    p.map(|v| if sum > 0.0 { v / sum } else { 1.0 / n as f64 }).collect()
}

/// The probability of each of a model's K worlds (the k-th modes of the forecast tracks
/// together): [`crate::eval::metrics::world_probabilities`] of the `agents`' mode probabilities,
/// the same as the world metrics use. With the focal alone (`--agents target`) these are the
/// focal's probabilities, renormalised.
pub fn world_probabilities(pred: &Prediction, agents: &[usize]) -> Vec<f64> {
    let probs: Vec<&[f32]> = agents.iter().map(|&a| pred.probabilities(a)).collect();
    crate::eval::metrics::world_probabilities(&probs)
}

/// The modes a submission keeps, most probable first: the indices of the `max` most probable of
/// `probabilities` (a stable descending sort: the first on ties first, as §5.3 orders them) and
/// their probabilities renormalised to sum 1 (uniform where they sum to 0).
pub fn top_modes(probabilities: &[f64], max: usize) -> (Vec<usize>, Vec<f64>) {
    let mut order: Vec<usize> = (0..probabilities.len()).collect();
    order.sort_by(|&a, &b| probabilities[b].total_cmp(&probabilities[a]));
    order.truncate(max);
    let p = normalised(order.iter().map(|&i| probabilities[i]));
    (order, p)
}

/// A scene's forecast from a model's prediction: the tracks of `expected.required`, in the city
/// frame; the scenario's probabilities are the [`world_probabilities`] of those tracks, the 6
/// most probable worlds kept and renormalised, most probable first, and every track's modes in
/// that order (the model's k-th modes stay one world).
pub fn scenario_forecast(scene: &Scene, pred: &Prediction, expected: &Expected) -> ScenarioForecast {
    let index: HashMap<&str, usize> = scene.agents.iter().enumerate().map(|(a, g)| (g.track_id.as_str(), a)).collect();
    let agents: Vec<usize> = expected.required.iter().map(|t| index[t.as_str()]).collect();
    let (order, probabilities) = top_modes(&world_probabilities(pred, &agents), MAX_MODES);
    let tracks = expected
        .required
        .iter()
        .zip(&agents)
        .map(|(t, &a)| {
            let modes =
                order.iter().map(|&k| pred.trajectory(a, k).map(|p| scene.frame.to_city([p[0] as f64, p[1] as f64])).collect()).collect();
            TrackForecast { track_id: t.clone(), modes }
        })
        .collect();
    ScenarioForecast { scenario_id: scene.sequence_id.clone(), probabilities, tracks }
}

/// Every defect of `scenarios` against the scenes' `expected` tracks, `horizon` (60) points per
/// trajectory: a scenario given twice or missing, a scenario or track not in the scenes, a
/// missing required track, a track given twice, no modes or more than 6, probabilities negative,
/// non-finite or not summing to 1 (np.isclose), a trajectory of another length, a non-finite
/// point. Forecasts of the scenes' other tracks are no defect.
pub fn check(scenarios: &[ScenarioForecast], expected: &[Expected], horizon: usize) -> Vec<Defect> {
    let mut out = Vec::new();
    let mut want: HashMap<&str, &Expected> = HashMap::new();
    for e in expected {
        if let Some(first) = want.insert(e.scenario_id.as_str(), e) {
            out.push(defect(&e.scenario_id, None, format!("two scenes have this scenario id ({} and {})", first.scene_id, e.scene_id)));
        }
    }
    let mut given: HashSet<&str> = HashSet::new();
    for s in scenarios {
        let id = s.scenario_id.as_str();
        if !given.insert(id) {
            out.push(defect(id, None, "given twice".into()));
            continue;
        }
        let Some(e) = want.get(id) else {
            out.push(defect(id, None, "not a scenario of the scenes".into()));
            continue;
        };
        check_probabilities(s, &mut out);
        let known: HashSet<&str> = e.required.iter().chain(&e.others).map(String::as_str).collect();
        let mut tracks: HashSet<&str> = HashSet::new();
        for t in &s.tracks {
            let tid = Some(t.track_id.as_str());
            if !tracks.insert(t.track_id.as_str()) {
                out.push(defect(id, tid, "given twice".into()));
                continue;
            }
            if !known.contains(t.track_id.as_str()) {
                out.push(defect(id, tid, format!("not a track of scene {}", e.scene_id)));
                continue;
            }
            if t.modes.len() != s.probabilities.len() {
                out.push(defect(id, tid, format!("{} modes, the scenario has {} probabilities", t.modes.len(), s.probabilities.len())));
            }
            for (k, m) in t.modes.iter().enumerate() {
                if m.len() != horizon {
                    out.push(defect(id, tid, format!("mode {k}: {} points, expected {horizon}", m.len())));
                } else if let Some(i) = m.iter().position(|p| !is_world_point(p[0], p[1])) {
                    out.push(defect(id, tid, format!("mode {k}: point {i} is {}, {}", point(m[i][0], m[i][1]), not_a_point())));
                }
            }
        }
        for r in &e.required {
            if !tracks.contains(r.as_str()) {
                let role = if Some(r) == e.required.first() { "the focal track" } else { "a scored track" };
                out.push(defect(id, Some(r), format!("missing ({role} of scene {})", e.scene_id)));
            }
        }
    }
    for e in expected {
        if !given.contains(e.scenario_id.as_str()) {
            out.push(defect(&e.scenario_id, None, format!("missing (scene {})", e.scene_id)));
        }
    }
    out
}

fn check_probabilities(s: &ScenarioForecast, out: &mut Vec<Defect>) {
    let (id, p) = (s.scenario_id.as_str(), &s.probabilities);
    if p.is_empty() {
        out.push(defect(id, None, "no modes".into()));
        return;
    }
    if p.len() > MAX_MODES {
        out.push(defect(id, None, format!("{} modes, the challenge takes at most {MAX_MODES}", p.len())));
    }
    if let Some(k) = p.iter().position(|v| !v.is_finite() || *v < 0.0) {
        out.push(defect(id, None, format!("probability of mode {k} is {}: probabilities must be finite and >= 0", p[k])));
        return;
    }
    let sum: f64 = p.iter().sum();
    if (1.0 - sum).abs() > SUM_ATOL + SUM_RTOL * sum.abs() {
        out.push(defect(id, None, format!("probabilities sum to {sum}, not 1 (np.isclose, as av2-api checks)")));
    }
}

/// Writes `scenarios` to `path` after [`check`] against `expected`: refused (nothing written,
/// an earlier file at `path` left as it was) with every defect named; written atomically
/// (`<path>.partial`, renamed) otherwise. Returns the number of rows.
pub fn write(path: &Path, scenarios: &[ScenarioForecast], expected: &[Expected], horizon: usize) -> Result<usize> {
    let defects = check(scenarios, expected, horizon);
    if !defects.is_empty() {
        return Err(Error::data(format!("refused, nothing written: {}", defects_message(&defects))));
    }
    let batch = to_batch(scenarios)?;
    let props = WriterProperties::builder().set_compression(Compression::ZSTD(ZstdLevel::try_new(3).unwrap_or_default())).build();
    let mut bytes = Vec::new();
    let mut w = ArrowWriter::try_new(&mut bytes, batch.schema(), Some(props)).map_err(|e| Error::output("start", path, e))?;
    w.write(&batch).map_err(|e| Error::output("write", path, e))?;
    w.close().map_err(|e| Error::output("finish", path, e))?;
    crate::util::fs::write_atomic(path, &bytes)?;
    Ok(batch.num_rows())
}

/// The file's columns: strings, float64 probability, list<float64> trajectories (float64: city
/// coordinates reach ~10⁴ m, where float32 keeps only ~1 mm).
pub fn schema() -> Arc<Schema> {
    let list = || DataType::List(Arc::new(Field::new("item", DataType::Float64, true)));
    Arc::new(Schema::new(vec![
        Field::new(COLUMNS[0], DataType::Utf8, false),
        Field::new(COLUMNS[1], DataType::Utf8, false),
        Field::new(COLUMNS[2], DataType::Float64, false),
        Field::new(COLUMNS[3], list(), false),
        Field::new(COLUMNS[4], list(), false),
    ]))
}

fn to_batch(scenarios: &[ScenarioForecast]) -> Result<RecordBatch> {
    let (mut sid, mut tid, mut prob) = (Vec::new(), Vec::new(), Vec::new());
    let (mut xs, mut ys) = (ListBuilder::new(Float64Builder::new()), ListBuilder::new(Float64Builder::new()));
    for s in scenarios {
        for t in &s.tracks {
            for (m, p) in t.modes.iter().zip(&s.probabilities) {
                sid.push(s.scenario_id.as_str());
                tid.push(t.track_id.as_str());
                prob.push(*p);
                xs.values().append_slice(&m.iter().map(|q| q[0]).collect::<Vec<_>>());
                xs.append(true);
                ys.values().append_slice(&m.iter().map(|q| q[1]).collect::<Vec<_>>());
                ys.append(true);
            }
        }
    }
    let schema = schema();
    let (xs, ys) = (xs.finish(), ys.finish());
    // The builders name their items "item" and make them nullable: the schema says the same.
    let columns: Vec<ArrayRef> = vec![
        Arc::new(StringArray::from(sid)),
        Arc::new(StringArray::from(tid)),
        Arc::new(Float64Array::from(prob)),
        Arc::new(xs),
        Arc::new(ys),
    ];
    RecordBatch::try_new(schema, columns).map_err(|e| Error::data(format!("submission rows: {e}")))
}

/// Which predictions format a file is: a Parquet file from its columns alone, a WOMD
/// submission from its bytes ([`super::motion_submission::looks_like`]).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PredictionsFormat {
    /// htkit's (§5.8): `scene_id`, `agent_index`, `trajectories`, `probabilities`.
    Htkit,
    /// The AV2 challenge submission: [`COLUMNS`].
    Av2Submission,
    /// The WOMD motion-prediction challenge's archive (or its messages).
    MotionSubmission,
}

/// The format of the predictions file at `path`: a WOMD submission (an archive, a message, a
/// directory of messages), else read from its Parquet schema; none of them (or an unreadable
/// file) is an error naming the formats' columns and the file's.
pub fn detect_format(path: &Path) -> Result<PredictionsFormat> {
    let arg = format!("--predictions {}", path.display());
    if super::motion_submission::looks_like(path) {
        return Ok(PredictionsFormat::MotionSubmission);
    }
    let file = std::fs::File::open(path).map_err(|e| Error::data(format!("cannot open: {e}"))).context(&arg)?;
    let builder = ParquetRecordBatchReaderBuilder::try_new(file)
        .map_err(|e| {
            Error::data(format!(
                "neither a Parquet file (htkit predictions, an AV2 submission: {e}) nor a WOMD submission (a .tar.gz of MotionChallengeSubmission messages)"
            ))
        })
        .context(&arg)?;
    let names: Vec<String> = builder.schema().fields().iter().map(|f| f.name().clone()).collect();
    let lacks =
        |cols: &[&str]| -> Vec<String> { cols.iter().filter(|c| !names.iter().any(|n| n == *c)).map(|c| format!("`{c}`")).collect() };
    let (submission, htkit) = (lacks(&COLUMNS), lacks(&HTKIT_COLUMNS));
    if submission.is_empty() {
        return Ok(PredictionsFormat::Av2Submission);
    }
    if htkit.is_empty() {
        return Ok(PredictionsFormat::Htkit);
    }
    Err(Error::Context {
        context: arg,
        source: Box::new(Error::data(format!(
            "neither htkit predictions ({}[, gt_future]; this file lacks {}) nor an AV2 challenge submission ({}; this file lacks {}); its columns: {}",
            HTKIT_COLUMNS.join(", "),
            htkit.join(", "),
            COLUMNS.join(", "),
            submission.join(", "),
            if names.is_empty() { "none".to_string() } else { names.join(", ") }
        ))),
    })
}

/// A float column or list items: float64 or float32 (read as f64).
enum Floats<'a> {
    F64(&'a Float64Array),
    F32(&'a Float32Array),
}

impl Floats<'_> {
    fn of<'a>(a: &'a dyn Array, name: &str) -> Result<Floats<'a>> {
        if let Some(v) = a.as_any().downcast_ref::<Float64Array>() {
            return Ok(Floats::F64(v));
        }
        if let Some(v) = a.as_any().downcast_ref::<Float32Array>() {
            return Ok(Floats::F32(v));
        }
        Err(Error::data(format!("column `{name}` holds {}, expected float64 or float32 values", a.data_type())))
    }

    /// The value at `i`, None where null.
    fn get(&self, i: usize) -> Option<f64> {
        match self {
            Floats::F64(v) => (!v.is_null(i)).then(|| v.value(i)),
            Floats::F32(v) => (!v.is_null(i)).then(|| v.value(i) as f64),
        }
    }
}

/// A scenario's rows as read: its track ids in the order they first appear, each track's rows.
type TracksRows = (Vec<String>, HashMap<String, Vec<Row>>);

/// One row as read: its probability and its two coordinate lists (None for a null).
struct Row {
    row: usize,
    probability: Option<f64>,
    x: Vec<Option<f64>>,
    y: Vec<Option<f64>>,
}

/// Reads a submission: its scenarios (in the order they first appear; tracks likewise) and the
/// defects found while reading (nulls, x and y of different lengths, a track whose modes'
/// probabilities differ from the scenario's first track's). A track's rows become its modes in
/// descending order of probability, the first row first on ties: the order in which av2-api's
/// `ChallengeSubmission.from_parquet` reads them (it sorts the rows by probability), so the
/// k-th modes of a scenario's tracks form its k-th world. A missing column or a column of
/// another type is an error.
pub fn read(path: &Path) -> Result<(Vec<ScenarioForecast>, Vec<Defect>)> {
    let arg = format!("--predictions {}", path.display());
    let batches = read_foreign_batches(path).context(&arg)?;
    let mut order: Vec<String> = Vec::new();
    // scenario -> (track order, track -> rows)
    let mut by_scenario: HashMap<String, TracksRows> = HashMap::new();
    let mut defects = Vec::new();
    let mut row0 = 0usize;
    for b in &batches {
        let strings = |name: &str| -> Result<&StringArray> {
            let c = b.column_by_name(name).ok_or_else(|| Error::data(format!("missing column `{name}`")))?;
            c.as_any()
                .downcast_ref::<StringArray>()
                .ok_or_else(|| Error::data(format!("column `{name}` is {}, expected string (utf8)", c.data_type())))
        };
        let lists = |name: &str| -> Result<(&ListArray, Floats)> {
            let c = b.column_by_name(name).ok_or_else(|| Error::data(format!("missing column `{name}`")))?;
            let l = c
                .as_any()
                .downcast_ref::<ListArray>()
                .ok_or_else(|| Error::data(format!("column `{name}` is {}, expected a list of floats", c.data_type())))?;
            let v = Floats::of(l.values().as_ref(), name)?;
            Ok((l, v))
        };
        let (sid, tid) = (strings(COLUMNS[0]).context(&arg)?, strings(COLUMNS[1]).context(&arg)?);
        let pc = b.column_by_name(COLUMNS[2]).ok_or_else(|| Error::data(format!("missing column `{}`", COLUMNS[2]))).context(&arg)?;
        let prob = Floats::of(pc.as_ref(), COLUMNS[2]).context(&arg)?;
        let (xl, xv) = lists(COLUMNS[3]).context(&arg)?;
        let (yl, yv) = lists(COLUMNS[4]).context(&arg)?;
        let items = |l: &ListArray, v: &Floats, r: usize| -> Option<Vec<Option<f64>>> {
            if l.is_null(r) {
                return None;
            }
            let o = l.value_offsets();
            Some((o[r] as usize..o[r + 1] as usize).map(|i| v.get(i)).collect())
        };
        for r in 0..b.num_rows() {
            let row = row0 + r;
            if sid.is_null(r) || tid.is_null(r) {
                return Err(Error::Context {
                    context: arg,
                    source: Box::new(Error::data(format!("row {row}: {} or {} is null", COLUMNS[0], COLUMNS[1]))),
                });
            }
            let (s, t) = (sid.value(r), tid.value(r));
            let (x, y) = (items(xl, &xv, r), items(yl, &yv, r));
            let (Some(x), Some(y)) = (x, y) else {
                defects.push(defect(s, Some(t), format!("row {row}: predicted_trajectory_x or _y is null")));
                continue;
            };
            let entry = by_scenario.entry(s.to_string()).or_insert_with(|| {
                order.push(s.to_string());
                (Vec::new(), HashMap::new())
            });
            if !entry.1.contains_key(t) {
                entry.0.push(t.to_string());
            }
            entry.1.entry(t.to_string()).or_default().push(Row { row, probability: prob.get(r), x, y });
        }
        row0 += b.num_rows();
    }
    let mut scenarios = Vec::new();
    for s in order {
        let (tracks, mut rows) = by_scenario.remove(&s).expect("recorded");
        let mut forecast = ScenarioForecast { scenario_id: s.clone(), probabilities: Vec::new(), tracks: Vec::new() };
        let mut first: Option<(String, Vec<f64>)> = None;
        for t in tracks {
            let mut rs = rows.remove(&t).expect("recorded");
            let mut ok = true;
            for r in &rs {
                if r.probability.is_none() {
                    defects.push(defect(&s, Some(&t), format!("row {}: probability is null", r.row)));
                    ok = false;
                }
                if r.x.len() != r.y.len() {
                    defects.push(defect(&s, Some(&t), format!("row {}: {} x and {} y values", r.row, r.x.len(), r.y.len())));
                    ok = false;
                } else if let Some(i) = r.x.iter().zip(&r.y).position(|(a, b)| a.is_none() || b.is_none()) {
                    defects.push(defect(&s, Some(&t), format!("row {}: point {i} is null", r.row)));
                    ok = false;
                }
            }
            if !ok {
                continue;
            }
            // Stable: equal probabilities keep the file's order.
            rs.sort_by(|a, b| b.probability.unwrap_or(0.0).total_cmp(&a.probability.unwrap_or(0.0)));
            let p: Vec<f64> = rs.iter().map(|r| r.probability.unwrap_or(0.0)).collect();
            match &first {
                None => {
                    forecast.probabilities = p.clone();
                    first = Some((t.clone(), p));
                }
                Some((ft, fp)) => {
                    if fp.len() != p.len() {
                        defects.push(defect(&s, Some(&t), format!("{} modes, track {ft} of the scenario has {}", p.len(), fp.len())));
                    } else if let Some(k) =
                        fp.iter().zip(&p).position(|(a, b)| (a - b).abs().is_nan() || (a - b).abs() > SAME_PROBABILITY_TOLERANCE)
                    {
                        defects.push(defect(
                            &s,
                            Some(&t),
                            format!(
                                "the probability of its mode {k} (by descending probability) is {}, track {ft}'s is {}: a scenario has one probability per mode, the same for every track",
                                p[k], fp[k]
                            ),
                        ));
                    }
                }
            }
            let modes =
                rs.iter().map(|r| r.x.iter().zip(&r.y).map(|(a, b)| [a.unwrap_or(f64::NAN), b.unwrap_or(f64::NAN)]).collect()).collect();
            forecast.tracks.push(TrackForecast { track_id: t, modes });
        }
        scenarios.push(forecast);
    }
    Ok((scenarios, defects))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn forecast(id: &str, tracks: &[&str], k: usize, horizon: usize) -> ScenarioForecast {
        ScenarioForecast {
            scenario_id: id.into(),
            probabilities: vec![1.0 / k as f64; k],
            tracks: tracks.iter().map(|t| TrackForecast { track_id: t.to_string(), modes: vec![vec![[1.0, 2.0]; horizon]; k] }).collect(),
        }
    }

    fn want(id: &str, required: &[&str], others: &[&str]) -> Expected {
        Expected {
            scenario_id: id.into(),
            scene_id: format!("val/{id}"),
            required: required.iter().map(|s| s.to_string()).collect(),
            others: others.iter().map(|s| s.to_string()).collect(),
        }
    }

    #[test]
    fn top_modes_keep_the_six_most_probable_renormalised_first_on_ties_first() {
        let (order, p) = top_modes(&[0.1, 0.3, 0.1, 0.2, 0.05, 0.05, 0.1, 0.1], 6);
        assert_eq!(order, [1, 3, 0, 2, 6, 7]);
        let sum: f64 = p.iter().sum();
        assert!((sum - 1.0).abs() < 1e-12);
        assert!((p[0] - 0.3 / 0.9).abs() < 1e-7);
        let (_, p) = top_modes(&[0.0, 0.0], 6);
        assert_eq!(p, [0.5, 0.5]);
    }

    #[test]
    fn a_refused_file_is_not_written_and_a_checked_one_reads_back_as_written() {
        let dir = std::env::temp_dir().join(format!("htkit-submission-unit-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("s.parquet");
        let expected = [want("a", &["f", "s"], &[])];
        let mut bad = forecast("a", &["f", "s"], 2, 60);
        bad.tracks[1].modes[1][59][0] = f64::INFINITY;
        let e = write(&path, &[bad], &expected, 60).unwrap_err().to_string();
        assert!(e.contains("refused, nothing written: 1 defect") && e.contains("scenario a, track s: mode 1: point 59 is (inf, 2)"), "{e}");
        assert!(!path.exists() && !crate::util::fs::partial_path(&path).exists());
        let mut good = forecast("a", &["f", "s"], 2, 60);
        good.probabilities = vec![0.7, 0.3];
        good.tracks[0].modes[1][5] = [6516.123456789, -1331.5];
        assert_eq!(write(&path, std::slice::from_ref(&good), &expected, 60).unwrap(), 4);
        let (back, defects) = read(&path).unwrap();
        assert!(defects.is_empty(), "{defects:?}");
        assert_eq!(back, [good], "float64 in the file: the city-frame points come back bit for bit");
        assert_eq!(detect_format(&path).unwrap(), PredictionsFormat::Av2Submission);
        let _ = std::fs::remove_dir_all(&dir);
    }

    #[test]
    fn world_probabilities_are_the_mean_of_the_tracks_renormalised_probabilities() {
        let pred = Prediction {
            num_agents: 3,
            num_modes: 2,
            num_vectors: 0,
            horizon: 1,
            trajectories: vec![0.0; 12],
            probabilities: vec![3.0, 1.0, 0.0, 0.0, 0.2, 0.8],
            maneuver: Vec::new(),
            lane: Vec::new(),
        };
        assert_eq!(world_probabilities(&pred, &[0]), [0.75, 0.25]);
        let w = world_probabilities(&pred, &[0, 1, 2]);
        assert!((w[0] - (0.75 + 0.5 + 0.2) / 3.0).abs() < 1e-7 && (w.iter().sum::<f64>() - 1.0).abs() < 1e-12, "{w:?}");
    }

    #[test]
    fn check_names_every_defect_by_scenario_and_track() {
        let expected = [want("a", &["f", "s"], &["o"]), want("b", &["f"], &[]), want("c", &["f"], &[])];
        let ok = [forecast("a", &["f", "s", "o"], 6, 60), forecast("b", &["f"], 1, 60), forecast("c", &["f"], 2, 60)];
        assert!(check(&ok, &expected, 60).is_empty());
        let mut bad = ok.to_vec();
        bad[0].tracks.remove(1); // a/s missing
        bad[1].tracks[0].modes[0].pop(); // b/f 59 points
        bad[2].probabilities = vec![0.5, 0.6];
        bad.push(forecast("z", &["f"], 1, 60));
        let d: Vec<String> = check(&bad, &expected, 60).iter().map(|d| d.to_string()).collect();
        assert_eq!(
            d,
            [
                "scenario a, track s: missing (a scored track of scene val/a)",
                "scenario b, track f: mode 0: 59 points, expected 60",
                "scenario c: probabilities sum to 1.1, not 1 (np.isclose, as av2-api checks)",
                "scenario z: not a scenario of the scenes",
            ]
        );
        let d = check(&ok[..1], &expected, 60);
        assert_eq!(
            d.iter().map(|d| d.to_string()).collect::<Vec<_>>(),
            ["scenario b: missing (scene val/b)", "scenario c: missing (scene val/c)"]
        );
        let mut seven = forecast("b", &["f", "x"], 7, 60);
        seven.tracks[0].modes[3][10][1] = f64::NAN;
        seven.tracks[0].modes[4][0][0] = 1e30; // finite, but no position
        let d: Vec<String> = check(&[seven], &expected[1..2], 60).iter().map(|d| d.to_string()).collect();
        assert_eq!(
            d,
            [
                "scenario b: 7 modes, the challenge takes at most 6",
                "scenario b, track f: mode 3: point 10 is (1, NaN), not a finite position within ±3e7 m",
                "scenario b, track f: mode 4: point 0 is (1e30, 2), not a finite position within ±3e7 m",
                "scenario b, track x: not a track of scene val/b",
            ]
        );
    }
}
