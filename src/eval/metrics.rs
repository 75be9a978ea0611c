//! The metrics of docs/reference.md §5 as pure functions: trajectory (K = 1, K = 6 as Argoverse's
//! `eval_forecasting`), maneuver decision and lane decision.

use serde::Serialize;

/// Displacement metrics of one agent.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryScore {
    /// K = 1: ADE / FDE of the most probable trajectory (the first on ties).
    pub ade_k1: f64,
    pub fde_k1: f64,
    /// K = 6: probabilities sorted descending (stable), the top 6 kept and renormalised; the
    /// best mode is the one of least FDE (the first on ties); minADE is that mode's ADE.
    pub min_ade_k6: f64,
    pub min_fde_k6: f64,
    /// minFDE > miss threshold (2.0 m).
    pub miss_k6: bool,
    /// minFDE + (1 − p_best)², p_best renormalised.
    pub brier_min_fde_k6: f64,
    /// Index of the best K = 6 mode among the model's modes.
    pub best_mode: usize,
}

fn ade_fde(mode: &[[f32; 2]], gt: &[[f32; 2]]) -> (f64, f64) {
    let d: Vec<f64> =
        mode.iter().zip(gt).map(|(p, g)| ((p[0] as f64 - g[0] as f64).powi(2) + (p[1] as f64 - g[1] as f64).powi(2)).sqrt()).collect();
    (d.iter().sum::<f64>() / d.len() as f64, *d.last().unwrap_or(&0.0))
}

/// Scores `modes` (each a trajectory of the ground truth's length) with `probabilities`
/// against `gt`. `top_k` is 6 for the Argoverse metrics; with fewer modes, all are used.
pub fn score_trajectory(
    modes: &[Vec<[f32; 2]>],
    probabilities: &[f32],
    gt: &[[f32; 2]],
    top_k: usize,
    miss_threshold: f64,
) -> TrajectoryScore {
    assert_eq!(modes.len(), probabilities.len(), "one probability per mode");
    assert!(!modes.is_empty(), "at least one mode");
    let scores: Vec<(f64, f64)> = modes.iter().map(|m| ade_fde(m, gt)).collect();
    // K = 1: the most probable mode, the first on ties.
    let mut k1 = 0;
    for (i, &p) in probabilities.iter().enumerate() {
        if p > probabilities[k1] {
            k1 = i;
        }
    }
    // K = 6: stable descending sort by probability, keep the top_k.
    let mut order: Vec<usize> = (0..modes.len()).collect();
    order.sort_by(|&a, &b| probabilities[b].total_cmp(&probabilities[a]));
    order.truncate(top_k.max(1));
    let sum: f64 = order.iter().map(|&i| probabilities[i] as f64).sum();
    let p_norm = |i: usize| if sum > 0.0 { probabilities[i] as f64 / sum } else { 1.0 / order.len() as f64 };
    let mut best = order[0];
    for &i in &order {
        if scores[i].1 < scores[best].1 {
            best = i;
        }
    }
    let (min_ade, min_fde) = scores[best];
    TrajectoryScore {
        ade_k1: scores[k1].0,
        fde_k1: scores[k1].1,
        min_ade_k6: min_ade,
        min_fde_k6: min_fde,
        miss_k6: min_fde > miss_threshold,
        brier_min_fde_k6: min_fde + (1.0 - p_norm(best)).powi(2),
        best_mode: best,
    }
}

/// One scenario's multi-agent ("world") score (docs/reference.md §6.3): world k is the k-th mode
/// of every scored actor together.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, serde::Deserialize)]
pub struct WorldScore {
    /// Scored actors with a full future (M).
    pub actors: usize,
    /// Mean over the actors of their ADE / FDE in the best world.
    pub avg_min_ade: f64,
    pub avg_min_fde: f64,
    /// Actors whose FDE in the best world is above the miss threshold.
    pub missed_actors: usize,
    /// avg_min_fde + (1 − p)², p the best world's probability.
    pub avg_brier_min_fde: f64,
    /// Index of the best world among the model's modes.
    pub best_world: usize,
}

/// One scored actor of a world: its modes (each a trajectory of the ground truth's length) and
/// its ground truth.
pub type WorldActor<'a> = (&'a [Vec<[f32; 2]>], &'a [[f32; 2]]);

/// The probability of each world: the mean over the actors of their mode probabilities, each
/// actor's renormalised to sum 1 first, then the result renormalised (an actor's modes that
/// sum to 0 count as uniform). What a submission writes as the scenario's probabilities.
pub fn world_probabilities(actor_probabilities: &[&[f32]]) -> Vec<f64> {
    let k = actor_probabilities.iter().map(|p| p.len()).min().unwrap_or(0);
    let mut world = vec![0.0f64; k];
    for p in actor_probabilities {
        let sum: f64 = p[..k].iter().map(|&x| x as f64).sum();
        for (w, &x) in world.iter_mut().zip(&p[..k]) {
            *w += if sum > 0.0 { x as f64 / sum } else { 1.0 / k as f64 };
        }
    }
    let total: f64 = world.iter().sum();
    world.iter().map(|w| if total > 0.0 { w / total } else { 1.0 / k as f64 }).collect()
}

/// Scores one scenario's worlds: `actors` are the scored actors with a full future, each its
/// modes (same count, each of the ground truth's length) and ground truth; `world_probs` one
/// probability per mode ([`world_probabilities`]). The `top_k` most probable worlds are kept
/// (stable descending sort) and their probabilities renormalised; the best world is the one of
/// least mean FDE (the first on ties), as av2-api's `compute_world_fde` ranks them. None
/// without actors.
pub fn score_world(actors: &[WorldActor], world_probs: &[f64], top_k: usize, miss_threshold: f64) -> Option<WorldScore> {
    if actors.is_empty() || world_probs.is_empty() {
        return None;
    }
    let m = actors.len() as f64;
    // Per world: each actor's (ADE, FDE) of its k-th mode.
    let per_world: Vec<Vec<(f64, f64)>> =
        (0..world_probs.len()).map(|k| actors.iter().map(|(modes, gt)| ade_fde(&modes[k], gt)).collect()).collect();
    let mean = |k: usize, f: fn(&(f64, f64)) -> f64| per_world[k].iter().map(f).sum::<f64>() / m;
    let mut order: Vec<usize> = (0..world_probs.len()).collect();
    order.sort_by(|&a, &b| world_probs[b].total_cmp(&world_probs[a]));
    order.truncate(top_k.max(1));
    let sum: f64 = order.iter().map(|&i| world_probs[i]).sum();
    let mut best = order[0];
    for &k in &order {
        if mean(k, |x| x.1) < mean(best, |x| x.1) {
            best = k;
        }
    }
    let p = if sum > 0.0 { world_probs[best] / sum } else { 1.0 / order.len() as f64 };
    let avg_min_fde = mean(best, |x| x.1);
    Some(WorldScore {
        actors: actors.len(),
        avg_min_ade: mean(best, |x| x.0),
        avg_min_fde,
        missed_actors: per_world[best].iter().filter(|x| x.1 > miss_threshold).count(),
        avg_brier_min_fde: avg_min_fde + (1.0 - p).powi(2),
        best_world: best,
    })
}

/// Multi-agent metrics over scenarios: means over the scenarios of their best world's figures,
/// and the actor miss rate over every scored actor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct WorldMetrics {
    pub scenes: usize,
    pub actors: usize,
    pub avg_min_ade: Stat,
    pub avg_min_fde: Stat,
    /// Missed actors in their scenario's best world / all scored actors.
    pub actor_mr: f64,
    pub avg_brier_min_fde: Stat,
}

pub fn world_metrics(worlds: &[WorldScore]) -> Option<WorldMetrics> {
    if worlds.is_empty() {
        return None;
    }
    let actors: usize = worlds.iter().map(|w| w.actors).sum();
    Some(WorldMetrics {
        scenes: worlds.len(),
        actors,
        avg_min_ade: stat(worlds.iter().map(|w| w.avg_min_ade)),
        avg_min_fde: stat(worlds.iter().map(|w| w.avg_min_fde)),
        actor_mr: worlds.iter().map(|w| w.missed_actors).sum::<usize>() as f64 / actors as f64,
        avg_brier_min_fde: stat(worlds.iter().map(|w| w.avg_brier_min_fde)),
    })
}

/// Mean and (population) variance over agents.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Stat {
    pub mean: f64,
    pub var: f64,
}

pub fn stat(values: impl Iterator<Item = f64>) -> Stat {
    let v: Vec<f64> = values.collect();
    if v.is_empty() {
        return Stat { mean: f64::NAN, var: f64::NAN };
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    Stat { mean, var: v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / n }
}

/// Trajectory metrics over the scored agents.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct TrajectoryMetrics {
    pub agents: usize,
    pub ade_k1: Stat,
    pub fde_k1: Stat,
    pub min_ade_k6: Stat,
    pub min_fde_k6: Stat,
    /// Miss rate (the mean of the 0/1 misses; var is its variance).
    pub mr_k6: Stat,
    pub brier_min_fde_k6: Stat,
}

pub fn trajectory_metrics(scores: &[TrajectoryScore]) -> TrajectoryMetrics {
    TrajectoryMetrics {
        agents: scores.len(),
        ade_k1: stat(scores.iter().map(|s| s.ade_k1)),
        fde_k1: stat(scores.iter().map(|s| s.fde_k1)),
        min_ade_k6: stat(scores.iter().map(|s| s.min_ade_k6)),
        min_fde_k6: stat(scores.iter().map(|s| s.min_fde_k6)),
        mr_k6: stat(scores.iter().map(|s| s.miss_k6 as u8 as f64)),
        brier_min_fde_k6: stat(scores.iter().map(|s| s.brier_min_fde_k6)),
    }
}

/// Precision, recall and F1 (0 where undefined).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct Prf {
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub support: u64,
}

pub fn prf(tp: u64, fp: u64, fn_: u64) -> Prf {
    let div = |a: u64, b: u64| if b == 0 { 0.0 } else { a as f64 / b as f64 };
    let (p, r) = (div(tp, tp + fp), div(tp, tp + fn_));
    Prf { precision: p, recall: r, f1: if p + r > 0.0 { 2.0 * p * r / (p + r) } else { 0.0 }, support: tp + fn_ }
}

/// Maneuver-decision metrics (paper Table 4). Classes 0..4 = S N D F I are judged; agents
/// whose label is U (5) are left out and counted; a prediction may be any of the 6.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DecisionMetrics {
    pub agents: u64,
    pub left_out_unknown: u64,
    /// S N D F I.
    pub per_class: Vec<Prf>,
    pub accuracy: f64,
    /// The mean F1 over `macro_classes`.
    pub macro_f1: f64,
    /// The judged classes (S N D F I) present among the true or the predicted classes: a class
    /// absent from both has no defined F1, and counting it as 0 would only measure which
    /// classes a data set lacks (over the AGENTs, which are never S, it divided F1 by 5).
    pub macro_classes: Vec<String>,
    /// S ∪ N ∪ D against F ∪ I.
    pub yield_class: Prf,
    /// confusion[true][predicted], true S..I, predicted S..U.
    pub confusion: Vec<Vec<u64>>,
}

/// `pairs`: (true class, predicted class) per agent, codes 0..5 in the order S N D F I U.
pub fn decision_metrics(pairs: &[(usize, usize)]) -> DecisionMetrics {
    let mut confusion = vec![vec![0u64; 6]; 5];
    let mut unknown = 0;
    for &(t, p) in pairs {
        if t >= 5 {
            unknown += 1;
        } else {
            confusion[t][p.min(5)] += 1;
        }
    }
    let total: u64 = confusion.iter().flatten().sum();
    let per_class: Vec<Prf> = (0..5)
        .map(|c| {
            let tp = confusion[c][c];
            let fp: u64 = (0..5).filter(|&t| t != c).map(|t| confusion[t][c]).sum();
            let fn_: u64 = confusion[c].iter().sum::<u64>() - tp;
            prf(tp, fp, fn_)
        })
        .collect();
    let correct: u64 = (0..5).map(|c| confusion[c][c]).sum();
    let present: Vec<usize> = (0..5).filter(|&c| confusion[c].iter().sum::<u64>() > 0 || (0..5).any(|t| confusion[t][c] > 0)).collect();
    let is_yield = |c: usize| c < 3;
    let (mut tp, mut fp, mut fn_) = (0, 0, 0);
    for (t, row) in confusion.iter().enumerate() {
        for (p, &n) in row.iter().enumerate() {
            match (is_yield(t), is_yield(p)) {
                (true, true) => tp += n,
                (false, true) => fp += n,
                (true, false) => fn_ += n,
                _ => {}
            }
        }
    }
    DecisionMetrics {
        agents: total,
        left_out_unknown: unknown,
        // Over no agent (every label U): no accuracy, null in report.json, not 0.
        accuracy: if total == 0 { f64::NAN } else { correct as f64 / total as f64 },
        macro_f1: if present.is_empty() { f64::NAN } else { present.iter().map(|&c| per_class[c].f1).sum::<f64>() / present.len() as f64 },
        macro_classes: present.iter().map(|&c| crate::maneuver::Maneuver::JUDGED[c].letter().to_string()).collect(),
        per_class,
        yield_class: prf(tp, fp, fn_),
        confusion,
    }
}

/// Lane-decision metrics at a threshold, over every (agent, vector) pair.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Default)]
pub struct LaneMetrics {
    pub pairs: u64,
    pub true_positive: u64,
    pub false_positive: u64,
    pub false_negative: u64,
    pub true_negative: u64,
    pub precision: f64,
    pub recall: f64,
    pub f1: f64,
    pub accuracy: f64,
    /// Agents with at least one positive vector, and the share of them with at least one of
    /// their positives predicted positive.
    pub cases: u64,
    pub case_recall: f64,
}

/// Accumulates lane-decision counts agent by agent.
#[derive(Debug, Clone, Copy, Default, serde::Serialize, serde::Deserialize)]
pub struct LaneCounter {
    tp: u64,
    fp: u64,
    fn_: u64,
    tn: u64,
    cases: u64,
    cases_hit: u64,
}

impl LaneCounter {
    /// One agent: predicted probabilities per vector and its positive vector indices.
    pub fn add(&mut self, predicted: &[f32], positives: &[u32], threshold: f32) {
        // Positives ascending and in range (as label shards store them): count without a mask.
        let n = predicted.len();
        if positives.windows(2).all(|w| w[0] < w[1]) && positives.last().is_none_or(|&v| (v as usize) < n) {
            let above = predicted.iter().filter(|&&p| p >= threshold).count() as u64;
            let tp = positives.iter().filter(|&&v| predicted[v as usize] >= threshold).count() as u64;
            let pos = positives.len() as u64;
            self.tp += tp;
            self.fp += above - tp;
            self.fn_ += pos - tp;
            self.tn += n as u64 - above - (pos - tp);
            if pos > 0 {
                self.cases += 1;
                self.cases_hit += (tp > 0) as u64;
            }
            return;
        }
        let mut is_pos = vec![false; predicted.len()];
        for &v in positives {
            if let Some(x) = is_pos.get_mut(v as usize) {
                *x = true;
            }
        }
        let mut hit = false;
        for (p, &t) in predicted.iter().zip(&is_pos) {
            match (*p >= threshold, t) {
                (true, true) => {
                    self.tp += 1;
                    hit = true;
                }
                (true, false) => self.fp += 1,
                (false, true) => self.fn_ += 1,
                (false, false) => self.tn += 1,
            }
        }
        if !positives.is_empty() {
            self.cases += 1;
            self.cases_hit += hit as u64;
        }
    }

    pub fn merge(&mut self, o: &LaneCounter) {
        self.tp += o.tp;
        self.fp += o.fp;
        self.fn_ += o.fn_;
        self.tn += o.tn;
        self.cases += o.cases;
        self.cases_hit += o.cases_hit;
    }

    pub fn metrics(&self) -> LaneMetrics {
        let p = prf(self.tp, self.fp, self.fn_);
        let pairs = self.tp + self.fp + self.fn_ + self.tn;
        LaneMetrics {
            pairs,
            true_positive: self.tp,
            false_positive: self.fp,
            false_negative: self.fn_,
            true_negative: self.tn,
            precision: p.precision,
            recall: p.recall,
            f1: p.f1,
            accuracy: if pairs == 0 { f64::NAN } else { (self.tp + self.tn) as f64 / pairs as f64 },
            cases: self.cases,
            case_recall: if self.cases == 0 { f64::NAN } else { self.cases_hit as f64 / self.cases as f64 },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn worlds_are_ranked_by_mean_fde_and_weighted_by_their_probability() {
        // Actor A: mode 0 exact, mode 1 one metre left. Actor B: mode 0 four metres off, mode 1 exact.
        let a_gt = [[1.0f32, 0.0], [2.0, 0.0]];
        let a_modes = vec![a_gt.to_vec(), vec![[1.0, 1.0], [2.0, 1.0]]];
        let b_gt = [[0.0f32, 1.0], [0.0, 2.0]];
        let b_modes = vec![vec![[4.0, 1.0], [4.0, 2.0]], b_gt.to_vec()];
        let probs = world_probabilities(&[&[0.8, 0.2], &[1.2, 0.8]]);
        assert!((probs[0] - 0.7).abs() < 1e-7 && (probs[1] - 0.3).abs() < 1e-7, "{probs:?}: each actor renormalised first");
        let actors: Vec<WorldActor> = vec![(&a_modes, &a_gt), (&b_modes, &b_gt)];
        // World 0: FDE (0 + 4) / 2 = 2; world 1: (1 + 0) / 2 = 0.5, the best.
        let w = score_world(&actors, &probs, 6, 2.0).unwrap();
        assert_eq!((w.actors, w.best_world, w.missed_actors), (2, 1, 0));
        assert!((w.avg_min_fde - 0.5).abs() < 1e-12 && (w.avg_min_ade - 0.5).abs() < 1e-12);
        assert!((w.avg_brier_min_fde - (0.5 + 0.49)).abs() < 1e-7, "{}", w.avg_brier_min_fde);
        // Only the most probable world kept: world 0, probability 1 after renormalising.
        let top1 = score_world(&actors, &probs, 1, 2.0).unwrap();
        assert_eq!((top1.best_world, top1.missed_actors), (0, 1), "B's FDE 4 > 2 m");
        assert!((top1.avg_min_fde - 2.0).abs() < 1e-12 && (top1.avg_brier_min_fde - 2.0).abs() < 1e-12);
        let m = world_metrics(&[w, top1]).unwrap();
        assert_eq!((m.scenes, m.actors, m.actor_mr), (2, 4, 0.25));
        assert!((m.avg_min_fde.mean - 1.25).abs() < 1e-12);
        assert!(score_world(&[], &probs, 6, 2.0).is_none() && world_metrics(&[]).is_none());
    }

    /// A straight trajectory along x ending at `end` after 3 steps.
    fn line(end: f32) -> Vec<[f32; 2]> {
        (1..=3).map(|t| [end * t as f32 / 3.0, 0.0]).collect()
    }

    fn gt() -> Vec<[f32; 2]> {
        line(3.0)
    }

    #[test]
    fn k1_takes_the_most_probable_and_the_first_on_ties() {
        let modes = vec![line(4.0), line(6.0), line(3.0)];
        let s = score_trajectory(&modes, &[0.4, 0.4, 0.2], &gt(), 6, 2.0);
        // Mode 0 (first of the tied 0.4): errors 1/3, 2/3, 1 → ADE 2/3, FDE 1.
        assert!((s.ade_k1 - 2.0 / 3.0).abs() < 1e-6 && (s.fde_k1 - 1.0).abs() < 1e-6);
        // K = 6: mode 2 is exact.
        assert_eq!(s.best_mode, 2);
        assert_eq!((s.min_ade_k6, s.min_fde_k6), (0.0, 0.0));
        // Renormalised p of mode 2 = 0.2 / 1.0: brier = 0 + 0.8².
        assert!((s.brier_min_fde_k6 - 0.64).abs() < 1e-6);
    }

    #[test]
    fn k6_keeps_the_six_most_probable_and_renormalises() {
        // Seven modes: the exact one (mode 6) has the lowest probability and is dropped.
        let mut modes: Vec<Vec<[f32; 2]>> = (0..6).map(|i| line(5.0 + i as f32)).collect();
        modes.push(line(3.0));
        let probs = [0.3, 0.2, 0.15, 0.1, 0.1, 0.1, 0.05];
        let s = score_trajectory(&modes, &probs, &gt(), 6, 2.0);
        assert_eq!(s.best_mode, 0, "mode 6 is outside the top 6");
        assert!((s.min_fde_k6 - 2.0).abs() < 1e-6);
        // A miss is minFDE > 2.0: exactly 2.0 is not a miss.
        assert!(!s.miss_k6);
        // p_best = 0.3 / 0.95.
        assert!((s.brier_min_fde_k6 - (2.0 + (1.0 - 0.3f64 / 0.95).powi(2))).abs() < 1e-6);
        // Ties in FDE: the first in probability order wins.
        let tie = score_trajectory(&[line(5.0), line(1.0)], &[0.2, 0.8], &gt(), 6, 2.0);
        assert_eq!(tie.best_mode, 1, "FDE 2 both; mode 1 comes first by probability");
    }

    #[test]
    fn fewer_modes_than_k_use_them_all() {
        let s = score_trajectory(&[line(5.5)], &[0.7], &gt(), 6, 2.0);
        assert_eq!(s.best_mode, 0);
        assert!((s.min_fde_k6 - 2.5).abs() < 1e-6 && s.miss_k6);
        assert!((s.brier_min_fde_k6 - 2.5).abs() < 1e-6, "one mode renormalises to p = 1");
        assert_eq!((s.ade_k1, s.fde_k1), (s.min_ade_k6, s.min_fde_k6));
    }

    #[test]
    fn mean_and_variance() {
        let s = stat([1.0, 2.0, 3.0, 4.0].into_iter());
        assert_eq!((s.mean, s.var), (2.5, 1.25));
    }

    #[test]
    fn decision_metrics_by_hand() {
        // true S S N D F I I U; predicted S N N S F F I I
        let pairs = [(0, 0), (0, 1), (1, 1), (2, 0), (3, 3), (4, 3), (4, 4), (5, 4)];
        let d = decision_metrics(&pairs);
        assert_eq!((d.agents, d.left_out_unknown), (7, 1));
        assert!((d.accuracy - 4.0 / 7.0).abs() < 1e-12);
        // S: tp 1, fp 1 (the D), fn 1 → P 0.5, R 0.5.
        assert_eq!((d.per_class[0].precision, d.per_class[0].recall), (0.5, 0.5));
        // D: never predicted right → 0.
        assert_eq!(d.per_class[2].f1, 0.0);
        // Yield: S S N D are predicted S N N S (all yield), F I I are predicted F F I (none).
        assert_eq!((d.yield_class.precision, d.yield_class.recall), (1.0, 1.0));
        assert_eq!(d.confusion[4], [0, 0, 0, 1, 1, 0]);
        let f1 = [0.5, 2.0 / 3.0, 0.0, 2.0 / 3.0, 2.0 / 3.0];
        assert!((d.macro_f1 - f1.iter().sum::<f64>() / 5.0).abs() < 1e-12);
        assert_eq!(d.macro_classes, ["S", "N", "D", "F", "I"]);
    }

    #[test]
    fn macro_f1_runs_over_the_classes_present() {
        // AGENTs: true F F I I, predicted I F I I: no S, N or D on either side.
        let d = decision_metrics(&[(3, 4), (3, 3), (4, 4), (4, 4)]);
        assert_eq!(d.macro_classes, ["F", "I"]);
        // F: tp 1, fn 1 → F1 2/3; I: tp 2, fp 1 → P 2/3, R 1, F1 0.8.
        assert!((d.macro_f1 - (2.0 / 3.0 + 0.8) / 2.0).abs() < 1e-12);
        // A class only predicted counts (its F1 is 0).
        let d = decision_metrics(&[(4, 0), (4, 4)]);
        assert_eq!(d.macro_classes, ["S", "I"]);
        assert!((d.macro_f1 - (0.0 + 2.0 / 3.0) / 2.0).abs() < 1e-12);
    }

    #[test]
    fn rates_over_nothing_are_null_not_zero() {
        // Every label U: no agent judged. An accuracy of 0.0 would read as every decision wrong.
        let d = decision_metrics(&[(5, 0), (5, 3)]);
        assert_eq!((d.agents, d.left_out_unknown), (0, 2));
        assert!(d.accuracy.is_nan() && d.macro_f1.is_nan());
        let v = serde_json::to_value(&d).unwrap();
        assert_eq!((&v["accuracy"], &v["macro_f1"]), (&serde_json::Value::Null, &serde_json::Value::Null));
        let m = LaneCounter::default().metrics();
        assert!(m.accuracy.is_nan() && m.case_recall.is_nan() && m.pairs == 0);
        let mut no_case = LaneCounter::default();
        no_case.add(&[0.1, 0.9], &[], 0.5);
        assert_eq!(no_case.metrics().accuracy, 0.5);
        assert!(no_case.metrics().case_recall.is_nan(), "no agent with a positive lane");
    }

    #[test]
    fn lane_metrics_by_hand() {
        let mut c = LaneCounter::default();
        c.add(&[0.9, 0.5, 0.1, 0.0], &[0, 2], 0.5); // tp 1 (v0), fp 1 (v1), fn 1 (v2), tn 1
        c.add(&[0.2, 0.2, 0.2, 0.2], &[3], 0.5); // fn 1, tn 3: a case missed
        c.add(&[0.0, 0.0, 0.0, 0.0], &[], 0.5); // tn 4, not a case
        let m = c.metrics();
        assert_eq!((m.true_positive, m.false_positive, m.false_negative, m.true_negative), (1, 1, 2, 8));
        assert_eq!((m.precision, m.recall), (0.5, 1.0 / 3.0));
        assert!((m.accuracy - 9.0 / 12.0).abs() < 1e-12);
        assert_eq!((m.cases, m.case_recall), (2, 0.5));
        // Unsorted or out-of-range positives take the mask path and count the same.
        let (mut sorted, mut unsorted) = (LaneCounter::default(), LaneCounter::default());
        sorted.add(&[0.9, 0.5, 0.1, 0.0], &[0, 2], 0.5);
        unsorted.add(&[0.9, 0.5, 0.1, 0.0], &[2, 0, 9], 0.5);
        assert_eq!(sorted.metrics(), unsorted.metrics());
    }
}
