//! ONNX models through ONNX Runtime (`ort`, loaded dynamically: no build step downloads
//! anything). The shared library is `ORT_DYLIB_PATH` when set, else the one of the PyPI
//! `onnxruntime` wheel: in the environment htkit is installed in (`pip install`: the venv whose
//! bin/ holds it), in the repository's `.venv`, or wherever `python3` imports it from.

use ort::environment::Environment;
use ort::session::Session;
use ort::value::{TensorRef, ValueType};
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use super::contract::{self, INPUTS, OUTPUTS};
use super::{ModelInput, Prediction, Predictor};
use crate::dataset::DatasetKind;
use crate::error::{Error, Result};
use crate::timebase::TimeBase;
use crate::util::hash::sha256_hex;

/// Candidate locations of `libonnxruntime.so*`, in order.
pub(crate) fn library_candidates() -> Vec<PathBuf> {
    let exe = std::env::current_exe().ok();
    let cwd = std::env::current_dir().ok();
    let mut dirs = candidate_dirs(exe.as_deref(), cwd.as_deref());
    if let Ok(out) =
        std::process::Command::new("python3").args(["-c", "import onnxruntime, os; print(os.path.dirname(onnxruntime.__file__))"]).output()
        && out.status.success()
    {
        let d = String::from_utf8_lossy(&out.stdout).trim().to_string();
        dirs.push(PathBuf::from(d).join("capi"));
    }
    let mut libs = Vec::new();
    for d in dirs {
        let Ok(entries) = std::fs::read_dir(&d) else { continue };
        let mut found: Vec<PathBuf> = entries
            .filter_map(|e| e.ok().map(|e| e.path()))
            .filter(|p| p.file_name().and_then(|n| n.to_str()).is_some_and(|n| n.starts_with("libonnxruntime.so")))
            .collect();
        found.sort();
        libs.extend(found);
    }
    libs
}

/// The directories to look in for `libonnxruntime.so*` before asking `python3`, in order: beside
/// the executable; the environment it is installed in (`pip install htkit` puts it in
/// `<venv>/bin/`, and the venv's `onnxruntime` wheel in `<venv>/lib/python3.*/site-packages/`);
/// the repository's `.venv` above `target/{debug,release}/`; `./.venv`.
fn candidate_dirs(exe: Option<&Path>, cwd: Option<&Path>) -> Vec<PathBuf> {
    let mut dirs: Vec<PathBuf> = Vec::new();
    if let Some(d) = exe.and_then(Path::parent) {
        dirs.push(d.to_path_buf());
        if let Some(prefix) = d.parent() {
            dirs.extend(venv_capi(prefix));
        }
        // target/{debug,release}/htkit → the repository's .venv
        for up in d.ancestors().skip(1).take(3) {
            dirs.extend(venv_capi(&up.join(".venv")));
        }
    }
    if let Some(cwd) = cwd {
        dirs.extend(venv_capi(&cwd.join(".venv")));
    }
    dirs
}

fn venv_capi(venv: &Path) -> Vec<PathBuf> {
    let Ok(entries) = std::fs::read_dir(venv.join("lib")) else { return Vec::new() };
    entries.filter_map(|e| e.ok().map(|e| e.path().join("site-packages/onnxruntime/capi"))).filter(|p| p.is_dir()).collect()
}

/// Where ONNX Runtime was loaded from, once [`environment`] has loaded it.
static LIBRARY: OnceLock<PathBuf> = OnceLock::new();

/// Where a model runs: ONNX Runtime's CPU execution provider, or its CUDA one on a GPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Device {
    #[default]
    Cpu,
    Cuda {
        device_id: i32,
    },
}

impl Device {
    /// `cpu`, `cuda` (GPU 0) or `cuda:N`.
    pub fn parse(s: &str) -> std::result::Result<Device, String> {
        match s {
            "cpu" => Ok(Device::Cpu),
            "cuda" => Ok(Device::Cuda { device_id: 0 }),
            _ => s
                .strip_prefix("cuda:")
                .and_then(|n| n.parse::<i32>().ok())
                .filter(|n| *n >= 0)
                .map(|device_id| Device::Cuda { device_id })
                .ok_or_else(|| format!("device `{s}`: expected cpu, cuda or cuda:N")),
        }
    }

    pub fn name(self) -> String {
        match self {
            Device::Cpu => "cpu".into(),
            Device::Cuda { device_id } => format!("cuda:{device_id}"),
        }
    }
}

/// The process-wide ONNX Runtime environment (ort allows one per process).
pub(crate) fn environment() -> Result<&'static Environment> {
    static ENV: OnceLock<Result<Environment, String>> = OnceLock::new();
    ENV.get_or_init(|| {
        let lib = match std::env::var_os("ORT_DYLIB_PATH") {
            Some(p) => PathBuf::from(p),
            None => library_candidates().into_iter().next().ok_or_else(|| {
                "ONNX Runtime not found: set ORT_DYLIB_PATH to libonnxruntime.so, or install it with \
                 `scripts/setup_python.sh` (the pinned `onnxruntime` wheel in .venv)"
                    .to_string()
            })?,
        };
        let builder = ort::init_from(&lib).map_err(|e| format!("cannot load ONNX Runtime from {}: {e}", lib.display()))?;
        let _ = LIBRARY.set(lib.clone());
        builder.with_name("htkit").build().map_err(|e| format!("cannot start ONNX Runtime ({}): {e}", lib.display()))
    })
    .as_ref()
    .map_err(|e| Error::Model(e.clone()))
}

/// An ONNX model file checked against the contract; sessions are made per worker thread.
pub struct OnnxModel {
    pub path: PathBuf,
    bytes: Vec<u8>,
    /// Where its sessions run ([`OnnxModel::on_device`]).
    pub device: Device,
}

fn shape_text(t: &ValueType) -> String {
    match t {
        ValueType::Tensor { ty, shape, .. } => {
            let dims: Vec<String> = shape.iter().map(|d| if *d < 0 { "?".into() } else { d.to_string() }).collect();
            format!("{ty:?}[{}]", dims.join(", "))
        }
        other => format!("{other:?}"),
    }
}

/// A tensor of the contract as text, t_hst and t_fut as the numbers of `time_base`.
fn spec_text(s: &contract::TensorSpec, time_base: &TimeBase) -> String {
    let dims: Vec<String> = s
        .shape
        .iter()
        .map(|d| match *d {
            contract::T_HST | contract::T_FUT => contract::resolve(d, time_base).unwrap_or_default().to_string(),
            d => d.to_string(),
        })
        .collect();
    format!("{} {}[{}]", s.name, s.dtype, dims.join(", "))
}

/// The metadata keys an htkit export writes into the ONNX file: the dataset and the time base
/// of the shards the model was trained on (`python -m htkit.ht.export`, python/htkit/ht/export.py).
pub const DATASET_KEY: &str = "htkit.dataset";
pub const TIME_BASE_KEY: &str = "htkit.time_base";

impl OnnxModel {
    /// Reads the file and checks its input and output names (and any fixed dimensions, t_hst
    /// and t_fut those of `time_base`) against the contract, naming what was expected and what
    /// was found. With `dataset` (the shards' dataset), a model whose metadata names another
    /// dataset is refused first, by name.
    pub fn open(path: &Path, time_base: &TimeBase, dataset: Option<DatasetKind>) -> Result<OnnxModel> {
        let bytes = std::fs::read(path).map_err(|e| {
            let hint = if path.exists() { "" } else { " (a model is an ONNX file, or one of the built-in baselines cv and cyra)" };
            Error::Model(format!("model {}: cannot read: {e}{hint}", path.display()))
        })?;
        let model = OnnxModel { path: path.to_path_buf(), bytes, device: Device::Cpu };
        let session = model.session()?;
        let built_for = |key: &str| session.metadata().ok().and_then(|m| m.custom(key));
        if let (Some(want), Some(theirs)) = (dataset, built_for(DATASET_KEY))
            && theirs != want.name()
        {
            let their_steps = built_for(TIME_BASE_KEY)
                .and_then(|t| serde_json::from_str::<TimeBase>(&t).ok())
                .map(|t| format!(" (t_hst = {}, t_fut = {})", t.history_steps, t.future_steps))
                .unwrap_or_default();
            return Err(Error::Model(format!(
                "model {} was built for {theirs}{their_steps} (its metadata `{DATASET_KEY}`), but the shards are {want} (t_hst = {}, t_fut = {}): use a model trained and exported on {want} shards",
                path.display(),
                time_base.history_steps,
                time_base.future_steps
            )));
        }
        let found_in: Vec<String> = session.inputs().iter().map(|o| format!("{} {}", o.name(), shape_text(o.dtype()))).collect();
        let found_out: Vec<String> = session.outputs().iter().map(|o| format!("{} {}", o.name(), shape_text(o.dtype()))).collect();
        let mismatch = |what: &str, detail: String| {
            let want_in: Vec<String> = INPUTS.iter().map(|s| spec_text(s, time_base)).collect();
            let want_out: Vec<String> = OUTPUTS.iter().map(|s| spec_text(s, time_base)).collect();
            format!(
                "model {} does not follow the contract (schemas/model.contract.json): {what}: {detail}\n  expected inputs:  {}\n  found inputs:     {}\n  expected outputs: {}\n  found outputs:    {}",
                path.display(),
                want_in.join("; "),
                found_in.join("; "),
                want_out.join("; "),
                found_out.join("; ")
            )
        };
        let names_in: Vec<&str> = session.inputs().iter().map(|o| o.name()).collect();
        let names_out: Vec<&str> = session.outputs().iter().map(|o| o.name()).collect();
        let missing_in: Vec<&str> = INPUTS.iter().map(|s| s.name).filter(|n| !names_in.contains(n)).collect();
        let extra_in: Vec<&str> = names_in.iter().copied().filter(|n| !INPUTS.iter().any(|s| s.name == *n)).collect();
        if !missing_in.is_empty() || !extra_in.is_empty() {
            return Err(Error::Model(mismatch("inputs", format!("missing {missing_in:?}, unexpected {extra_in:?}"))));
        }
        let missing_out: Vec<&str> = OUTPUTS.iter().map(|s| s.name).filter(|n| !names_out.contains(n)).collect();
        if !missing_out.is_empty() {
            return Err(Error::Model(mismatch("outputs", format!("missing {missing_out:?}"))));
        }
        for o in session.outputs().iter().chain(session.inputs()) {
            let Some(spec) = OUTPUTS.iter().chain(INPUTS).find(|s| s.name == o.name()) else { continue };
            if let ValueType::Tensor { shape, .. } = o.dtype() {
                let ok = shape.len() == spec.shape.len()
                    && shape.iter().zip(spec.shape).all(|(d, s)| *d < 0 || contract::resolve(s, time_base).is_none_or(|n| n == *d));
                if !ok {
                    return Err(Error::Model(mismatch(
                        &format!("`{}`", o.name()),
                        format!(
                            "shape {}, expected {} (t_hst = {}, t_fut = {}: the shards' time base)",
                            shape_text(o.dtype()),
                            spec_text(spec, time_base),
                            time_base.history_steps,
                            time_base.future_steps
                        ),
                    )));
                }
            }
        }
        Ok(model)
    }

    /// SHA-256 of the model file (from the bytes already read).
    pub fn sha256(&self) -> String {
        sha256_hex(&self.bytes)
    }

    /// The model on `device`: for CUDA, the loaded ONNX Runtime must have the CUDA execution
    /// provider (the `onnxruntime-gpu` wheel's library) and a session must start on the GPU,
    /// else a clear error at once, before anything is scored.
    pub fn on_device(mut self, device: Device) -> Result<OnnxModel> {
        self.device = device;
        if device == Device::Cpu {
            return Ok(self);
        }
        environment()?;
        let lib = LIBRARY.get().map(|p| p.display().to_string()).unwrap_or_default();
        // libonnxruntime.so.1.32.0 → 1.32.0: the onnxruntime-gpu release to match.
        let version = lib.rsplit_once(".so.").map_or("<the same version>".to_string(), |(_, v)| v.to_string());
        let available = <ort::ep::CUDA as ort::ep::ExecutionProvider>::is_available().unwrap_or(false);
        if !available {
            return Err(Error::Model(format!(
                "--device {}: the ONNX Runtime library {lib} has no CUDA execution provider (it is a CPU build, such as PyPI `onnxruntime`): install the GPU build into .venv (`.venv/bin/pip uninstall -y onnxruntime && .venv/bin/pip install onnxruntime-gpu=={version}`) or point ORT_DYLIB_PATH at its libonnxruntime.so",
                device.name()
            )));
        }
        self.session().map_err(|e| {
            Error::Model(format!(
                "--device {}: the CUDA execution provider of {lib} did not start ({e}): no usable GPU, or the CUDA / cuDNN libraries it needs are missing",
                device.name()
            ))
        })?;
        Ok(self)
    }

    pub(crate) fn session(&self) -> Result<Session> {
        let env = environment()?;
        let err = |e: String| Error::Model(format!("model {}: {e}", self.path.display()));
        let mut builder = Session::builder(env).map_err(|e| err(e.to_string()))?.with_intra_threads(1).map_err(|e| err(e.to_string()))?;
        if let Device::Cuda { device_id } = self.device {
            builder = builder
                .with_execution_providers([ort::ep::CUDA::default().with_device_id(device_id).build().error_on_failure()])
                .map_err(|e| err(e.to_string()))?;
        }
        builder.commit_from_memory(&self.bytes).map_err(|e| err(e.to_string()))
    }

    pub fn predictor(&self) -> Result<OnnxPredictor> {
        Ok(OnnxPredictor { name: self.path.display().to_string(), session: self.session()? })
    }
}

/// One session of a model (not shared between threads).
pub struct OnnxPredictor {
    name: String,
    session: Session,
}

impl Predictor for OnnxPredictor {
    fn name(&self) -> String {
        self.name.clone()
    }

    fn predict(&mut self, input: &ModelInput) -> Result<Prediction> {
        self.run(input).map_err(Error::Model)
    }
}

impl OnnxPredictor {
    /// One inference, its outputs checked against the contract for this scene's A and V.
    fn run(&mut self, input: &ModelInput) -> std::result::Result<Prediction, String> {
        let (a, v) = (input.num_agents, input.lanes.num_vectors);
        let e = |e: ort::Error| format!("model {}: {e}", self.name);
        // Zero-copy views of the input buffers.
        let mut feeds: Vec<(String, ort::session::SessionInputValue<'_>)> = vec![
            (
                contract::AGENT_FEATURES.into(),
                TensorRef::from_array_view(([a, input.history_steps, 4], &input.agent_features[..])).map_err(e)?.into(),
            ),
            (contract::AGENT_POSITIONS.into(), TensorRef::from_array_view(([a, 2], &input.agent_positions[..])).map_err(e)?.into()),
            (contract::LANE_FEATURES.into(), TensorRef::from_array_view(([v, 6], &input.lanes.lane_features[..])).map_err(e)?.into()),
            (contract::LANE_POSITIONS.into(), TensorRef::from_array_view(([v, 2], &input.lanes.lane_positions[..])).map_err(e)?.into()),
        ];
        for (name, edges) in crate::scene::RELATION_NAMES.iter().zip(&input.lanes.edges) {
            feeds.push((name.to_string(), TensorRef::from_array_view(([edges.len() / 2, 2], &edges[..])).map_err(e)?.into()));
        }
        let name = self.name.clone();
        let outputs = self.session.run(feeds).map_err(|x| format!("model {name}: inference failed: {x}"))?;
        let get = |n: &str| -> std::result::Result<(Vec<i64>, Vec<f32>), String> {
            let (shape, data) =
                outputs[n].try_extract_tensor::<f32>().map_err(|x| format!("model {name}: output `{n}` is not a float32 tensor: {x}"))?;
            Ok((shape.iter().copied().collect(), data.to_vec()))
        };
        let (ts, traj) = get(contract::TRAJECTORIES)?;
        let (ps, prob) = get(contract::PROBABILITIES)?;
        let (ms, man) = get(contract::MANEUVER_PROBABILITIES)?;
        let (ls, lane) = get(contract::LANE_PROBABILITIES)?;
        let k = ts.get(1).copied().unwrap_or(0);
        let bad = |n: &str, found: &[i64], want: String| {
            Err(format!("model {name}: output `{n}` has shape {found:?}, expected {want} for a scene with A = {a}, V = {v}"))
        };
        let horizon = input.future_steps;
        if ts.len() != 4 || ts[0] != a as i64 || k < 1 || ts[2] != horizon as i64 || ts[3] != 2 {
            return bad(contract::TRAJECTORIES, &ts, format!("[A={a}, K, t_fut={horizon}, 2]"));
        }
        if ps != [a as i64, k] {
            return bad(contract::PROBABILITIES, &ps, format!("[A={a}, K={k}]"));
        }
        if ms != [a as i64, 6] {
            return bad(contract::MANEUVER_PROBABILITIES, &ms, format!("[A={a}, 6]"));
        }
        if ls != [a as i64, v as i64] {
            return bad(contract::LANE_PROBABILITIES, &ls, format!("[A={a}, V={v}]"));
        }
        Ok(Prediction {
            num_agents: a,
            num_modes: k as usize,
            num_vectors: v,
            horizon,
            trajectories: traj,
            probabilities: prob,
            maneuver: man,
            lane,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_pip_installed_htkit_finds_the_onnxruntime_of_its_own_venv() {
        let venv = std::env::temp_dir().join(format!("htkit-venv-{}", std::process::id()));
        let capi = venv.join("lib/python3.11/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&capi).unwrap();
        std::fs::create_dir_all(venv.join("bin")).unwrap();
        let exe = venv.join("bin/htkit");
        let elsewhere = std::env::temp_dir().join(format!("htkit-cwd-{}", std::process::id()));
        let dirs = candidate_dirs(Some(&exe), Some(&elsewhere));
        assert_eq!(dirs, vec![venv.join("bin"), capi.clone()], "beside the binary, then its venv's onnxruntime");
        // target/release/htkit of a repository: its .venv, as before
        let repo = venv.join("repo");
        let repo_capi = repo.join(".venv/lib/python3.11/site-packages/onnxruntime/capi");
        std::fs::create_dir_all(&repo_capi).unwrap();
        let dirs = candidate_dirs(Some(&repo.join("target/release/htkit")), Some(&elsewhere));
        assert_eq!(dirs, vec![repo.join("target/release"), repo_capi]);
        std::fs::remove_dir_all(&venv).unwrap();
    }
}
