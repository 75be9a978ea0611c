//! Report writers: the Markdown tables (paper Tables 3–5) and the noise plot (paper Figure 6).

use serde::Serialize;

use super::metrics::{DecisionMetrics, LaneMetrics, TrajectoryMetrics};
use super::noise::Noise;
use crate::config::EvalConfig;
use crate::maneuver::Maneuver;

/// One evaluated (model, noise level).
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub model: String,
    pub noise: Option<Noise>,
    pub scenes: usize,
    pub trajectory: TrajectoryMetrics,
    pub left_out_partial_future: u64,
    /// Parked agents left out of the decision and lane metrics (`--skip-parked`).
    pub left_out_parked: u64,
    pub decision: Option<DecisionMetrics>,
    pub lane: Option<LaneMetrics>,
    pub corrupted_frames: u64,
    pub observed_frames: u64,
    pub corrupted_share: f64,
    pub seconds: f64,
    pub inference_seconds: f64,
    pub scenes_per_second: f64,
}

impl RunResult {
    pub fn level(&self) -> String {
        self.noise.map_or("clean".to_string(), |n| n.label())
    }
}

fn f(x: f64) -> String {
    if x.is_nan() { "–".into() } else { format!("{x:.4}") }
}

/// The Markdown report.
pub fn markdown(results: &[RunResult], header: &str, cfg: &EvalConfig) -> String {
    let k = cfg.top_k;
    let judged = Maneuver::JUDGED.map(|m| m.letter()).join(" ");
    let all = Maneuver::LETTERS.join(" ");
    let mut s = String::new();
    s.push_str("# htkit evaluation report\n\n");
    s.push_str(header);
    s.push_str("\n\n## Trajectory (paper Table 3 layout)\n\n");
    s.push_str(&format!("| model | noise | agents | K=1 ADE | K=1 FDE | K={k} minADE | K={k} minFDE | K={k} MR | K={k} brier-minFDE |\n"));
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in results {
        let t = &r.trajectory;
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} | {} | {} |\n",
            r.model,
            r.level(),
            t.agents,
            f(t.ade_k1.mean),
            f(t.fde_k1.mean),
            f(t.min_ade_k6.mean),
            f(t.min_fde_k6.mean),
            f(t.mr_k6.mean),
            f(t.brier_min_fde_k6.mean)
        ));
    }
    let clean: Vec<&RunResult> = results.iter().filter(|r| r.noise.is_none()).collect();
    if clean.iter().any(|r| r.decision.is_some()) {
        s.push_str("\n## Maneuver decision (paper Table 4 layout)\n\n");
        s.push_str("| model | class | precision | recall | F1 | support |\n| --- | --- | --- | --- | --- | --- |\n");
        for r in &clean {
            let Some(d) = &r.decision else { continue };
            for (c, p) in Maneuver::JUDGED.iter().map(|m| m.letter()).zip(&d.per_class) {
                s.push_str(&format!("| {} | {c} | {} | {} | {} | {} |\n", r.model, f(p.precision), f(p.recall), f(p.f1), p.support));
            }
            let y = &d.yield_class;
            s.push_str(&format!("| {} | yield (S∪N∪D) | {} | {} | {} | {} |\n", r.model, f(y.precision), f(y.recall), f(y.f1), y.support));
            s.push_str(&format!(
                "| {} | accuracy {} · macro F1 {} · {} agents ({} U left out{}) | | | | |\n",
                r.model,
                f(d.accuracy),
                f(d.macro_f1),
                d.agents,
                d.left_out_unknown,
                if r.left_out_parked > 0 { format!(", {} parked left out", r.left_out_parked) } else { String::new() }
            ));
        }
        s.push_str(&format!("\nConfusion matrices (rows true {judged}, columns predicted {all}):\n\n"));
        for r in &clean {
            let Some(d) = &r.decision else { continue };
            s.push_str(&format!("- {}: {:?}\n", r.model, d.confusion));
        }
        s.push_str(&format!("\n## Lane decision (threshold {})\n\n| model | precision | recall | F1 | accuracy | case-level recall | pairs |\n| --- | --- | --- | --- | --- | --- | --- |\n", cfg.lane_threshold));
        for r in &clean {
            let Some(l) = &r.lane else { continue };
            s.push_str(&format!("| {} | {} | {} | {} | {} | {} | {} |\n", r.model, f(l.precision), f(l.recall), f(l.f1), f(l.accuracy), f(l.case_recall), l.pairs));
        }
    }
    if results.iter().any(|r| r.noise.is_some()) {
        s.push_str("\n## Noise robustness (paper Table 5 layout: mean / variance)\n\n");
        s.push_str(&format!("| model | level | corrupted | K=1 minADE | K=1 minFDE | K={k} minADE | K={k} minFDE |\n| --- | --- | --- | --- | --- | --- | --- |\n"));
        for r in results {
            let t = &r.trajectory;
            let mv = |x: &super::metrics::Stat| format!("{} / {}", f(x.mean), f(x.var));
            s.push_str(&format!(
                "| {} | {} | {:.2}% | {} | {} | {} | {} |\n",
                r.model,
                r.level(),
                100.0 * r.corrupted_share,
                mv(&t.ade_k1),
                mv(&t.fde_k1),
                mv(&t.min_ade_k6),
                mv(&t.min_fde_k6)
            ));
        }
        s.push_str(&format!("\nPlot of the K={k} minFDE increment and increment ratio against p: `noise.png` (and `noise.svg`).\n"));
    }
    s
}

/// Series of (p, K=6 minFDE increment, increment ratio) per (model, noise kind), baseline p=0.
pub fn increments(results: &[RunResult]) -> Vec<(String, Vec<(f64, f64, f64)>)> {
    let mut out: Vec<(String, Vec<(f64, f64, f64)>)> = Vec::new();
    let models: Vec<&str> = {
        let mut m: Vec<&str> = results.iter().map(|r| r.model.as_str()).collect();
        m.dedup();
        m
    };
    for model in models {
        let Some(base) = results.iter().find(|r| r.model == model && r.noise.is_none()) else { continue };
        let b = base.trajectory.min_fde_k6.mean;
        for kind in [super::noise::NoiseKind::Po, super::noise::NoiseKind::Pn] {
            let mut pts: Vec<(f64, f64, f64)> = vec![(0.0, 0.0, 0.0)];
            for r in results.iter().filter(|r| r.model == model && r.noise.is_some_and(|n| n.kind == kind)) {
                let d = r.trajectory.min_fde_k6.mean - b;
                pts.push((r.noise.map_or(0.0, |n| n.p), d, if b > 0.0 { d / b } else { 0.0 }));
            }
            if pts.len() > 1 {
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                out.push((format!("{model} {}", kind.name()), pts));
            }
        }
    }
    out
}
