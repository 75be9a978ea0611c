//! Report writers: the Markdown tables (paper Tables 3–5) and the noise plot (paper Figure 6).

use serde::Serialize;

use super::metrics::{DecisionMetrics, LaneMetrics, TrajectoryMetrics, WorldMetrics};
use super::motion_scoring::ChallengeTable;
use super::noise::Noise;
use crate::config::EvalConfig;
use crate::maneuver::Maneuver;

/// One evaluated (model, noise level).
#[derive(Debug, Clone, Serialize)]
pub struct RunResult {
    pub model: String,
    pub noise: Option<Noise>,
    /// The seed of this draw of the noise, when a level is drawn with several seeds (`--seeds`).
    pub seed: Option<u64>,
    pub scenes: usize,
    pub trajectory: TrajectoryMetrics,
    /// `--agents scored`: the multi-agent (world) metrics over the scenes with scored actors.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub world: Option<WorldMetrics>,
    /// Scenes of the challenge's time base: the motion-prediction challenge's table
    /// (docs/reference.md §7.6).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub motion_metrics: Option<ChallengeTable>,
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
    /// The noise level, with the seed of the draw when a level is drawn several times.
    pub fn level(&self) -> String {
        match (self.noise, self.seed) {
            (None, _) => "clean".to_string(),
            (Some(n), None) => n.label(),
            (Some(n), Some(seed)) => format!("{} seed {seed}", n.label()),
        }
    }
}

fn f(x: f64) -> String {
    if x.is_nan() { "–".into() } else { format!("{x:.4}") }
}

/// The Markdown report.
pub fn markdown(results: &[RunResult], header: &str, cfg: &EvalConfig) -> String {
    let mut s = String::new();
    s.push_str("# htkit evaluation report\n\n");
    s.push_str(header);
    // A scored challenge file with 2 Hz points (a WOMD submission) has the challenge table alone.
    let challenge_only = results.iter().all(|r| r.motion_metrics.is_some() && r.trajectory.agents == 0);
    if !challenge_only {
        trajectory_section(&mut s, results, cfg.top_k);
    }
    if results.iter().any(|r| r.motion_metrics.is_some()) {
        challenge_section(&mut s, results);
        bucket_section(&mut s, results);
    }
    if results.iter().any(|r| r.world.is_some()) {
        world_section(&mut s, results, cfg.top_k, cfg.miss_threshold);
    }
    let clean: Vec<&RunResult> = results.iter().filter(|r| r.noise.is_none()).collect();
    if clean.iter().any(|r| r.decision.is_some()) {
        maneuver_section(&mut s, &clean);
        lane_section(&mut s, &clean, cfg.lane_threshold);
    }
    if results.iter().any(|r| r.noise.is_some()) {
        noise_section(&mut s, results, cfg.top_k);
    }
    s
}

/// The motion-prediction challenge's table (docs/reference.md §7.6): per run, each object
/// type and horizon, then the headline row.
fn challenge_section(s: &mut String, results: &[RunResult]) {
    s.push_str("\n\n## Motion-prediction challenge metrics\n\n");
    s.push_str("The challenge's metrics (the port of `motion_metrics.cc`), in the world frame at 2 Hz (16 points at 0.5 … 8 s), the 6 most probable modes with the model's probabilities as confidences; objects = the scored tracks with an observed future, by object type, measured at 3, 5 and 8 s (`objects`: all of them, the overlap rate's; `valid`: those observed at the horizon, minFDE's). The headline row averages the figures of the (type, horizon) rows above with equal weight, as the leaderboard does (9 rows when every type is present).\n\n");
    s.push_str("| model | noise | type | horizon | objects | valid | minADE | minFDE | miss rate | overlap rate | mAP | soft mAP |\n");
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in results.iter().filter(|r| r.seed.is_none()) {
        let Some(t) = &r.motion_metrics else { continue };
        for b in &t.bundles {
            let kind = b.object_kind.map_or("all", |k| k.name());
            s.push_str(&format!(
                "| {} | {} | {kind} | {} s | {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.model,
                r.level(),
                b.seconds,
                b.overlap_count,
                b.fde_count,
                f(b.min_ade),
                f(b.min_fde),
                f(b.miss_rate),
                f(b.overlap_rate),
                f(b.map),
                f(b.soft_map)
            ));
        }
        if let Some(h) = &t.headline {
            s.push_str(&format!(
                "| {} | {} | **headline** (mean of {} rows) | | | | {} | {} | {} | {} | {} | {} |\n",
                r.model,
                r.level(),
                h.bundles,
                f(h.min_ade),
                f(h.min_fde),
                f(h.miss_rate),
                f(h.overlap_rate),
                f(h.map),
                f(h.soft_map)
            ));
        }
    }
}

/// The multi-agent table (`--agents scored`, docs/reference.md §6.3): per run, the means over
/// scenes of the best world's figures and the actor miss rate.
/// The challenge's trajectory-type buckets at the last horizon (8 s): per run and object type,
/// each bucket's objects and AP (mAP is their mean).
fn bucket_section(s: &mut String, results: &[RunResult]) {
    use crate::trajectory_type::TrajectoryType;
    let last = |t: &crate::eval::motion_scoring::ChallengeTable| t.bundles.iter().map(|b| b.measurement_step).max();
    s.push_str("\n\n### By trajectory type (8 s)\n\n");
    s.push_str("Each object's trajectory type is the challenge's bucket of its whole observed track (its last valid future state against its current state; right-U-turns counted as right turns). Each cell: objects / AP at the last horizon; mAP above is the mean AP over the buckets that hold objects.\n\n");
    let shown: Vec<TrajectoryType> = TrajectoryType::ALL.into_iter().filter(|&t| t != TrajectoryType::RightUTurn).collect();
    s.push_str(&format!(
        "| model | noise | type | {} |\n",
        shown.iter().map(|t| t.name().replace('_', " ")).collect::<Vec<_>>().join(" | ")
    ));
    s.push_str(&format!("| --- | --- | --- |{}\n", " --- |".repeat(shown.len())));
    for r in results.iter().filter(|r| r.seed.is_none()) {
        let Some(t) = &r.motion_metrics else { continue };
        let Some(step) = last(t) else { continue };
        for b in t.bundles.iter().filter(|b| b.measurement_step == step) {
            let cells: Vec<String> = shown
                .iter()
                .map(|&tt| {
                    b.buckets.iter().find(|x| x.trajectory_type == tt).map_or("–".to_string(), |x| format!("{} / {}", x.objects, f(x.ap)))
                })
                .collect();
            s.push_str(&format!(
                "| {} | {} | {} | {} |\n",
                r.model,
                r.level(),
                b.object_kind.map_or("all", |k| k.name()),
                cells.join(" | ")
            ));
        }
    }
}

fn world_section(s: &mut String, results: &[RunResult], k: usize, miss: f64) {
    s.push_str("\n\n## Multi-agent worlds (`--agents scored`)\n\n");
    s.push_str(&format!(
        "World k = the k-th mode of every scored track with a full future; the best of the {k} most probable worlds has the least mean FDE; a world's probability is the mean of its tracks' (renormalised) mode probabilities. Means over scenes; actor MR = tracks with FDE > {miss} m in their best world / all.\n\n"
    ));
    s.push_str("| model | noise | scenes | tracks | avgMinADE | avgMinFDE | actor MR | avg brier-minFDE |\n");
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- |\n");
    for r in results.iter().filter(|r| r.seed.is_none()) {
        if let Some(w) = &r.world {
            s.push_str(&format!(
                "| {} | {} | {} | {} | {} | {} | {} | {} |\n",
                r.model,
                r.level(),
                w.scenes,
                w.actors,
                f(w.avg_min_ade.mean),
                f(w.avg_min_fde.mean),
                f(w.actor_mr),
                f(w.avg_brier_min_fde.mean)
            ));
        }
    }
}

/// The report's trajectory table (paper Table 3 layout): one row per run drawn once, at K = 1
/// and K = `k`.
fn trajectory_section(s: &mut String, results: &[RunResult], k: usize) {
    s.push_str("\n\n## Trajectory (paper Table 3 layout)\n\n");
    s.push_str(&format!("| model | noise | agents | K=1 ADE | K=1 FDE | K={k} minADE | K={k} minFDE | K={k} MR | K={k} brier-minFDE |\n"));
    s.push_str("| --- | --- | --- | --- | --- | --- | --- | --- | --- |\n");
    // Every run drawn once; a level drawn with several seeds is in the noise table (each draw
    // is in report.json and agents.parquet).
    for r in results.iter().filter(|r| r.seed.is_none()) {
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
}

/// The report's maneuver-decision table (paper Table 4 layout) of the `clean` runs that make
/// decisions: each judged class, the yield class, accuracy and macro F1; then the note on
/// macro F1 and the confusion matrices.
fn maneuver_section(s: &mut String, clean: &[&RunResult]) {
    let judged = Maneuver::JUDGED.map(|m| m.letter()).join(" ");
    let all = Maneuver::LETTERS.join(" ");
    s.push_str("\n## Maneuver decision (paper Table 4 layout)\n\n");
    s.push_str("| model | class | precision | recall | F1 | support |\n| --- | --- | --- | --- | --- | --- |\n");
    for r in clean {
        let Some(d) = &r.decision else { continue };
        for (c, p) in Maneuver::JUDGED.iter().map(|m| m.letter()).zip(&d.per_class) {
            s.push_str(&format!("| {} | {c} | {} | {} | {} | {} |\n", r.model, f(p.precision), f(p.recall), f(p.f1), p.support));
        }
        let y = &d.yield_class;
        s.push_str(&format!("| {} | yield (S∪N∪D) | {} | {} | {} | {} |\n", r.model, f(y.precision), f(y.recall), f(y.f1), y.support));
        s.push_str(&format!(
            "| {} | accuracy {} · macro F1 {} over {} · {} agents ({} U left out{}) | | | | |\n",
            r.model,
            f(d.accuracy),
            f(d.macro_f1),
            d.macro_classes.join(" "),
            d.agents,
            d.left_out_unknown,
            if r.left_out_parked > 0 { format!(", {} parked left out", r.left_out_parked) } else { String::new() }
        ));
    }
    s.push_str("\nMacro F1 averages the F1 of the judged classes present among the true or the predicted classes; a class absent from both has no F1 (over the AGENTs, which are never S, counting S as 0 would cut the average by a fifth).\n");
    s.push_str(&format!("\nConfusion matrices (rows true {judged}, columns predicted {all}; pictures `confusion-<model>.png`):\n\n"));
    for r in clean {
        let Some(d) = &r.decision else { continue };
        s.push_str(&format!("- {}: {:?}\n", r.model, d.confusion));
    }
}

/// The report's lane-decision table of the `clean` runs that make lane decisions, at
/// `threshold`.
fn lane_section(s: &mut String, clean: &[&RunResult], threshold: f64) {
    s.push_str(&format!("\n## Lane decision (threshold {threshold})\n\n| model | precision | recall | F1 | accuracy | case-level recall | pairs |\n| --- | --- | --- | --- | --- | --- | --- |\n"));
    for r in clean {
        let Some(l) = &r.lane else { continue };
        s.push_str(&format!(
            "| {} | {} | {} | {} | {} | {} | {} |\n",
            r.model,
            f(l.precision),
            f(l.recall),
            f(l.f1),
            f(l.accuracy),
            f(l.case_recall),
            l.pairs
        ));
    }
}

/// The report's noise-robustness table (paper Table 5 layout): per (model, level) the mean /
/// variance of each metric over its draws, their spread where a level has several; then the
/// notes on the noise kinds and the plot.
fn noise_section(s: &mut String, results: &[RunResult], k: usize) {
    let levels = noise_levels(results);
    let spread = levels.iter().any(|l| l.draws.len() > 1);
    s.push_str("\n## Noise robustness (paper Table 5 layout: mean / variance)\n\n");
    s.push_str(&format!("| model | level | draws | corrupted | K=1 ADE | K=1 FDE | K={k} minADE | K={k} minFDE |"));
    if spread {
        s.push_str(&format!(" K={k} minFDE over draws: sd [min, max] |"));
    }
    s.push_str("\n|");
    s.push_str(&" --- |".repeat(if spread { 9 } else { 8 }));
    s.push('\n');
    for l in &levels {
        let avg = |g: &dyn Fn(&RunResult) -> f64| l.draws.iter().map(|r| g(r)).sum::<f64>() / l.draws.len() as f64;
        let mv = |g: &dyn Fn(&TrajectoryMetrics) -> &super::metrics::Stat| {
            format!("{} / {}", f(avg(&|r| g(&r.trajectory).mean)), f(avg(&|r| g(&r.trajectory).var)))
        };
        s.push_str(&format!(
            "| {} | {} | {} | {:.2}% | {} | {} | {} | {} |",
            l.model,
            l.noise.label(),
            l.draws.len(),
            100.0 * avg(&|r| r.corrupted_share),
            mv(&|t| &t.ade_k1),
            mv(&|t| &t.fde_k1),
            mv(&|t| &t.min_ade_k6),
            mv(&|t| &t.min_fde_k6)
        ));
        if spread {
            let (sd, lo, hi) = spread_of(&l.draws.iter().map(|r| r.trajectory.min_fde_k6.mean).collect::<Vec<_>>());
            s.push_str(&format!(" {} [{}, {}] |", f(sd), f(lo), f(hi)));
        }
        s.push('\n');
    }
    s.push_str("\nEach cell is the mean over the agents / its variance (as Table 5), averaged over the draws of the level; a draw corrupts every agent's history anew from its seed (`--seed`, `--seeds`). ");
    s.push_str("po (perceptual loss): each observed history frame loses its displacement (Δx, Δy set to 0) with probability p; pn (perceptual noise): with probability p, Gaussian noise of variance v/100 m² (v the agent's speed there, m/s) is added to the frame's position (paper §4.5).\n");
    s.push_str(&format!("\nPlot of the K={k} minFDE increment and increment ratio against p: `noise.png` (and `noise.svg`).\n"));
}

/// The draws of one (model, noise level).
pub struct NoiseLevel<'a> {
    pub model: &'a str,
    pub noise: Noise,
    pub draws: Vec<&'a RunResult>,
}

/// The noisy runs grouped by (model, level), in the order they first appear.
pub fn noise_levels(results: &[RunResult]) -> Vec<NoiseLevel<'_>> {
    let mut out: Vec<NoiseLevel> = Vec::new();
    for r in results {
        let Some(n) = r.noise else { continue };
        match out.iter_mut().find(|l| l.model == r.model && l.noise == n) {
            Some(l) => l.draws.push(r),
            None => out.push(NoiseLevel { model: &r.model, noise: n, draws: vec![r] }),
        }
    }
    out
}

/// Sample standard deviation, minimum and maximum (sd 0 for one value).
pub fn spread_of(xs: &[f64]) -> (f64, f64, f64) {
    let n = xs.len() as f64;
    let mean = xs.iter().sum::<f64>() / n;
    let sd = if xs.len() > 1 { (xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt() } else { 0.0 };
    (sd, xs.iter().copied().fold(f64::INFINITY, f64::min), xs.iter().copied().fold(f64::NEG_INFINITY, f64::max))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spread_is_the_sample_sd_and_range() {
        let (sd, lo, hi) = spread_of(&[1.0, 2.0, 3.0]);
        assert!((sd - 1.0).abs() < 1e-12);
        assert_eq!((lo, hi), (1.0, 3.0));
        assert_eq!(spread_of(&[5.0]), (0.0, 5.0, 5.0));
    }
}
