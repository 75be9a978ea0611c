//! The report of an eval run, whatever was scored: the output folder made ready before any
//! scoring, then the agent rows, the figures, report.md and report.json (written last: its
//! presence means a report is complete). A run on scene shards ends in [`finish`], and so does
//! `htkit merge` of its parts, from the same accumulators: the same figures to the last bit.

use serde::Serialize;
use std::path::{Path, PathBuf};

use super::request::ReportTarget;
use crate::config::EvalConfig;
use crate::error::{Error, Result};
use crate::eval::noise::{Noise, NoiseKind};
use crate::eval::report::{self, RunResult, markdown};
use crate::eval::scoring::{AgentRow, AgentSelection, RunAcc};
use crate::maneuver::Maneuver;
use crate::render::figures::{self, NoisePoint};
use crate::render::{Format, write_picture};
use crate::shard::eval_part::{EvalIdentity, ShardAccs};
use crate::shard::eval_report::{ModelRecord, ReportFile, Threaded};
use crate::shard::eval_rows::write_agent_rows;
use crate::util::fs::{create_dir, write_atomic};
use crate::util::hash::sha256_hex;

/// What a report holds: its first line, the thresholds, the figures of every run and the rows
/// they came from, and report.json's `config`, `data` and `models`.
pub(super) struct Report<'a, C, D> {
    pub header: &'a str,
    pub eval_config: &'a EvalConfig,
    pub results: &'a [RunResult],
    pub rows: &'a [&'a AgentRow],
    pub config: C,
    pub data: &'a D,
    pub models: &'a [ModelRecord],
}

/// The report of scored shards: the accumulators merged in shard order, the figures, the files.
pub(crate) fn finish(out: &Path, quiet: bool, id: &EvalIdentity, mut per_shard: ShardAccs, seconds: f64, threads: usize) -> Result<()> {
    per_shard.sort_by_key(|(i, _)| *i);
    let mut accs: Vec<RunAcc> = (0..id.runs.len()).map(|_| RunAcc::default()).collect();
    for (_, shard) in per_shard {
        for (acc, part) in accs.iter_mut().zip(shard) {
            acc.merge(part);
        }
    }
    let results: Vec<RunResult> = id
        .runs
        .iter()
        .zip(&accs)
        .map(|(k, acc)| {
            let mut r = acc.result(&k.model, k.noise, seconds, id.runs.len());
            r.seed = k.seed;
            r
        })
        .collect();
    let rows: Vec<&AgentRow> = accs.iter().flat_map(|a| a.rows.iter()).collect();
    let report = Report {
        header: &id.header,
        eval_config: &id.eval_config,
        results: &results,
        rows: &rows,
        config: Threaded { config: &id.config, threads },
        data: &id.data,
        models: &id.models,
    };
    write_report(&ReportTarget { dir: out.to_path_buf(), quiet }, &report)
}

/// report.md's line under the title: which agents (on scenes that carry challenge roles or
/// not), which data, which seed.
pub(super) fn header(agents: AgentSelection, roles: bool, data: &str, seed: u64) -> String {
    format!("Agents scored: {} (`--agents {}`); data: {}; seed {}.", agents.describe_for(roles), agents.name(), data, seed)
}

/// Writes the report into `target.dir`, which [`prepare_out`] made: everything else first,
/// report.json last, so that a run that fails on the way leaves no report.json.
pub(super) fn write_report<C: Serialize, D: Serialize>(target: &ReportTarget, r: &Report<C, D>) -> Result<()> {
    let out = &target.dir;
    write_agent_rows(&out.join("agents.parquet"), r.rows, r.results)?;
    write_figures(out, r.results)?;
    let file =
        ReportFile { htkit_version: env!("CARGO_PKG_VERSION"), config: &r.config, data: r.data, models: r.models, results: r.results };
    write_atomic(&out.join("report.md"), markdown(r.results, r.header, r.eval_config).as_bytes())?;
    write_atomic(&out.join("report.json"), &file.to_json()?)?;
    if !target.quiet {
        for result in r.results {
            eprintln!("{}", summary_line(result));
        }
        eprintln!("report in {}", out.display());
    }
    Ok(())
}

/// The noise figure (with noise) and each model's confusion matrix on clean inputs, PNG and SVG.
fn write_figures(out: &Path, results: &[RunResult]) -> Result<()> {
    let mut pictures: Vec<(String, String)> = Vec::new();
    if results.iter().any(|r| r.noise.is_some()) {
        pictures.push(("noise".into(), figures::noise_figure(&noise_series(results))));
    }
    let judged: Vec<&str> = Maneuver::JUDGED.iter().map(|m| m.letter()).collect();
    for r in results.iter().filter(|r| r.noise.is_none()) {
        let Some(d) = &r.decision else { continue };
        let name: String = r.model.chars().map(|c| if c.is_ascii_alphanumeric() || c == '.' || c == '-' { c } else { '_' }).collect();
        let title = format!("Maneuver decisions of {} (clean inputs)", r.model);
        pictures.push((format!("confusion-{name}"), figures::confusion_figure(&title, &judged, &Maneuver::LETTERS, &d.confusion)));
    }
    for (stem, svg) in pictures {
        write_picture(&out.join(format!("{stem}.png")), svg.clone(), Format::Png)?;
        write_atomic(&out.join(format!("{stem}.svg")), svg.as_bytes())?;
    }
    Ok(())
}

/// One run's figures on one line (stderr).
fn summary_line(r: &RunResult) -> String {
    let t = &r.trajectory;
    let challenge = r.motion_metrics.as_ref().and_then(|m| m.headline.as_ref()).map(|h| {
        format!(
            "challenge headline ({} rows) soft mAP {:.4} mAP {:.4} minADE {:.4} minFDE {:.4} MR {:.4} overlap {:.4}",
            h.bundles, h.soft_map, h.map, h.min_ade, h.min_fde, h.miss_rate, h.overlap_rate
        )
    });
    if let (0, Some(c)) = (t.agents, &challenge) {
        return format!("eval {} [{}]: {c}", r.model, r.level());
    }
    format!(
        "eval {} [{}]: {} agents ({} partial futures left out): K=1 ADE {:.4} FDE {:.4}; K=6 minADE {:.4} minFDE {:.4} MR {:.4} brier {:.4}{}{}",
        r.model,
        r.level(),
        t.agents,
        r.left_out_partial_future,
        t.ade_k1.mean,
        t.fde_k1.mean,
        t.min_ade_k6.mean,
        t.min_fde_k6.mean,
        t.mr_k6.mean,
        t.brier_min_fde_k6.mean,
        r.decision
            .as_ref()
            .map(|d| format!("; decision acc {:.3} macro F1 {:.3} ({} U left out)", d.accuracy, d.macro_f1, d.left_out_unknown))
            .unwrap_or_default(),
        r.lane.as_ref().map(|l| format!("; lane F1 {:.3}", l.f1)).unwrap_or_default(),
    ) + &challenge.map(|c| format!("; {c}")).unwrap_or_default()
}

/// A curve per (model, noise kind): the K=6 minFDE increment against p, from p = 0 (the clean run).
fn noise_series(results: &[RunResult]) -> Vec<(String, Vec<NoisePoint>)> {
    let mut out: Vec<(String, Vec<NoisePoint>)> = Vec::new();
    let levels = report::noise_levels(results);
    let mut models: Vec<&str> = results.iter().map(|r| r.model.as_str()).collect();
    models.dedup();
    for model in models {
        let Some(base) = results.iter().find(|r| r.model == model && r.noise.is_none()) else { continue };
        let b = base.trajectory.min_fde_k6.mean;
        for kind in [NoiseKind::Po, NoiseKind::Pn] {
            let mut pts = vec![NoisePoint { p: 0.0, increment: 0.0, ratio: 0.0, lowest: 0.0, highest: 0.0 }];
            for l in levels.iter().filter(|l| l.model == model && l.noise.kind == kind) {
                let d: Vec<f64> = l.draws.iter().map(|r| r.trajectory.min_fde_k6.mean - b).collect();
                let (_, lowest, highest) = report::spread_of(&d);
                let increment = d.iter().sum::<f64>() / d.len() as f64;
                pts.push(NoisePoint { p: l.noise.p, increment, ratio: if b > 0.0 { increment / b } else { 0.0 }, lowest, highest });
            }
            if pts.len() > 1 {
                pts.sort_by(|a, b| a.p.total_cmp(&b.p));
                out.push((format!("{model} {}", kind.name()), pts));
            }
        }
    }
    out
}

/// The noise levels' labels as report.json's config lists them: `clean`, `po=0.05`, …
pub(super) fn level_labels(levels: &[Option<Noise>]) -> Vec<String> {
    levels.iter().map(|l| l.map_or("clean".to_string(), |n| n.label())).collect()
}

/// SHA-256 of the manifest file of output `dir`, if it has one.
pub(super) fn manifest_hash(dir: &Path) -> Option<String> {
    std::fs::read(dir.join("manifest.json")).ok().map(|b| sha256_hex(&b))
}

/// Creates `--out` and checks it takes files before any scoring; a report left there by an
/// earlier run (and a partial file of a killed one) is removed first, so a run that fails
/// leaves no complete-looking report.
pub(super) fn prepare_out(out: &Path) -> Result<()> {
    create_dir(out)?;
    let probe = out.join(".htkit-write-test");
    std::fs::write(&probe, b"").map_err(|e| Error::io("write to", out, e))?;
    let _ = std::fs::remove_file(&probe);
    for p in earlier_report_files(out)? {
        std::fs::remove_file(&p).map_err(|e| Error::io("remove", &p, e))?;
    }
    Ok(())
}

/// The files of an earlier report in `out`: report.json and .md, the agent rows (and a partial
/// file of a killed run), and the figures (noise.*, confusion-*.*), which a new run that draws
/// other figures (other models, no noise) would otherwise leave beside its report.
fn earlier_report_files(out: &Path) -> Result<Vec<PathBuf>> {
    let fixed = ["report.json", "report.md", "agents.parquet", "agents.parquet.partial"];
    let mut found: Vec<PathBuf> = fixed.iter().map(|n| out.join(n)).filter(|p| p.exists()).collect();
    for e in std::fs::read_dir(out).map_err(|e| Error::io("list", out, e))? {
        let e = e.map_err(|e| Error::io("list", out, e))?;
        let name = e.file_name().to_string_lossy().into_owned();
        let figure = (name.starts_with("noise.") || name.starts_with("confusion-"))
            && (name.ends_with(".png") || name.ends_with(".svg") || name.ends_with(".partial"));
        if figure && e.path().is_file() {
            found.push(e.path());
        }
    }
    found.sort();
    Ok(found)
}
