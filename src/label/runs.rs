//! The lanes an agent drives as a reader should see them (`htkit show --labels`, `htkit label
//! --explain`): its per-step lane matches ([`super::Measurements::lane_matches`]) as runs on
//! one lane with their time spans, a brief flicker of the nearest match onto a lane it does not
//! drive (a turning arc overlapping the straight lane at a junction, the lane beside for a
//! frame) set apart. For display only: no label reads it.

use super::Measurements;
use super::lanes::SceneLanes;
use crate::config::LabelConfig;
use crate::scene::Scene;

/// The lanes `m`'s agent drives in `scene` ([`driven_lanes`] of its [`lane_runs`]): runs in
/// seconds from t = 0, a flicker shorter than lane_decision_hold (the hold after which the
/// label counts a lane as driven) set apart.
pub fn of(scene: &Scene, m: &Measurements, cfg: &LabelConfig) -> DrivenLanes {
    let tb = &scene.time_base;
    let time = |f: usize| scene.timestamps.get(f).copied().unwrap_or((f as f64 - tb.t0() as f64) * tb.nominal_tick());
    let lane_of = |v: u32| scene.vectors.get(v as usize).map_or(-1, |x| x.lane_id);
    let runs = lane_runs(&m.lane_matches, lane_of, time);
    if runs.len() < 2 {
        return DrivenLanes { driven: runs, brief: Vec::new() };
    }
    let lanes = SceneLanes::new(scene);
    driven_lanes(runs, cfg.lane_decision_hold, |a, b| lanes.successors(a).any(|l| l == b))
}

/// A stretch of consecutive matched steps on one lane (steps matched to no lane do not end it).
#[derive(Debug, Clone, PartialEq)]
pub struct LaneRun {
    pub lane: i64,
    /// The first and last matched step on it.
    pub first: usize,
    pub last: usize,
    /// From the first step's time to the next run's first step (the last run: to its own last
    /// step), s from t = 0.
    pub start: f64,
    pub end: f64,
    /// The lane vectors matched in it, in step order.
    pub vectors: Vec<u32>,
}

impl LaneRun {
    pub fn seconds(&self) -> f64 {
        self.end - self.start
    }

    /// "221185941 (0.0–1.2 s)", or "221185941 (at 1.1 s)" for a run of one instant (no-break
    /// spaces inside).
    pub fn describe(&self) -> String {
        // No-break spaces: a wrapped line breaks between runs, not inside one.
        if self.seconds() < 0.05 {
            format!("{}\u{a0}(at\u{a0}{:.1}\u{a0}s)", self.lane, self.start)
        } else {
            format!("{}\u{a0}({:.1}–{:.1}\u{a0}s)", self.lane, self.start, self.end)
        }
    }
}

/// The runs of `matches` ((step, vector), ascending by step), `lane_of` a vector's lane,
/// `time` a step's seconds from t = 0.
pub fn lane_runs(matches: &[(usize, u32)], lane_of: impl Fn(u32) -> i64, time: impl Fn(usize) -> f64) -> Vec<LaneRun> {
    let mut runs: Vec<LaneRun> = Vec::new();
    for &(f, v) in matches {
        let lane = lane_of(v);
        match runs.last_mut() {
            Some(r) if r.lane == lane => {
                r.last = f;
                r.vectors.push(v);
            }
            _ => {
                if let Some(r) = runs.last_mut() {
                    r.end = time(f);
                }
                runs.push(LaneRun { lane, first: f, last: f, start: time(f), end: time(f), vectors: vec![v] });
            }
        }
    }
    if let Some(r) = runs.last_mut() {
        r.end = time(r.last);
    }
    runs
}

/// The runs split into those the agent drives and the brief flickers of the nearest match.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct DrivenLanes {
    /// In time order, no two neighbours on the same lane.
    pub driven: Vec<LaneRun>,
    /// Runs shorter than the hold that the lane graph does not pass through, in time order.
    pub brief: Vec<LaneRun>,
}

/// Splits `runs` ([`lane_runs`]): a run between two others shorter than `hold` seconds is a
/// flicker unless the lane graph passes through it (`leads(a, b)`: b is a successor of a) from
/// the run before to the run after (the first and the last run are cut short by the window,
/// not brief: a lane changed into at its end is driven) — a short junction lane the agent crosses quickly is driven; a turning arc it
/// is nearest to for a frame, or the lane beside and back (A → B → A), is not. Flickers
/// between two runs of one lane go first (shortest first), and the runs either side join, so
/// an A → B → A → B → A flicker reads as A.
pub fn driven_lanes(mut runs: Vec<LaneRun>, hold: f64, leads: impl Fn(i64, i64) -> bool) -> DrivenLanes {
    let mut brief = Vec::new();
    loop {
        let passed_through = |runs: &[LaneRun], k: usize| leads(runs[k - 1].lane, runs[k].lane) && leads(runs[k].lane, runs[k + 1].lane);
        // A → B → A first: the pieces of a lane broken by a flicker are brief themselves.
        let between_one_lane = |k: usize| runs[k - 1].lane == runs[k + 1].lane;
        let flicker =
            (1..runs.len().saturating_sub(1)).filter(|&k| runs[k].seconds() < hold - 1e-9 && !passed_through(&runs, k)).min_by(|&a, &b| {
                (!between_one_lane(a)).cmp(&!between_one_lane(b)).then(runs[a].seconds().total_cmp(&runs[b].seconds())).then(a.cmp(&b))
            });
        let Some(k) = flicker else { break };
        let gone = runs.remove(k);
        // The run before holds on to the flicker's time, and joins the run after on its lane.
        runs[k - 1].end = gone.end;
        if runs[k].lane == runs[k - 1].lane {
            let next = runs.remove(k);
            let prev = &mut runs[k - 1];
            prev.last = next.last;
            prev.end = next.end;
            prev.vectors.extend(next.vectors);
        }
        brief.push(gone);
    }
    brief.sort_by_key(|r| r.first);
    DrivenLanes { driven: runs, brief }
}

impl DrivenLanes {
    /// "A (0.0–2.1 s) → C (2.1–6.0 s)", or "none matched".
    pub fn describe_driven(&self) -> String {
        if self.driven.is_empty() {
            return "none matched".into();
        }
        self.driven.iter().map(LaneRun::describe).collect::<Vec<_>>().join(" → ")
    }

    /// The flickers, "B (at 1.1 s), D (2.0–2.3 s)"; None without any.
    pub fn describe_brief(&self) -> Option<String> {
        (!self.brief.is_empty()).then(|| self.brief.iter().map(LaneRun::describe).collect::<Vec<_>>().join(", "))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn plain(s: String) -> String {
        s.replace('\u{a0}', " ")
    }

    /// Steps 0.. at 0.1 s; vector v lies on lane v / 10.
    fn runs(lanes: &[i64]) -> Vec<LaneRun> {
        let matches: Vec<(usize, u32)> = lanes.iter().enumerate().map(|(f, &l)| (f, (l * 10) as u32)).collect();
        lane_runs(&matches, |v| v as i64 / 10, |f| f as f64 * 0.1)
    }

    #[test]
    fn a_flicker_to_the_lane_beside_and_back_reads_as_one_lane() {
        // 1 1 1 1 2 1 1 1 2 2 1 1: two flickers onto lane 2 (0.1 s, 0.2 s); no link 1 → 2.
        let r = runs(&[1, 1, 1, 1, 2, 1, 1, 1, 2, 2, 1, 1]);
        assert_eq!(r.iter().map(|r| r.lane).collect::<Vec<_>>(), [1, 2, 1, 2, 1]);
        let d = driven_lanes(r, 0.5, |_, _| false);
        assert_eq!(d.driven.len(), 1, "{d:?}");
        assert_eq!((d.driven[0].lane, d.driven[0].first, d.driven[0].last), (1, 0, 11));
        assert!((d.driven[0].start - 0.0).abs() < 1e-9 && (d.driven[0].end - 1.1).abs() < 1e-9);
        assert_eq!(d.driven[0].vectors.len(), 9);
        assert_eq!(d.brief.iter().map(|r| r.first).collect::<Vec<_>>(), [4, 8]);
        assert_eq!(plain(d.describe_driven()), "1 (0.0–1.1 s)");
        assert_eq!(d.describe_brief().map(plain).as_deref(), Some("2 (0.4–0.5 s), 2 (0.8–1.0 s)"));
    }

    #[test]
    fn a_short_lane_the_graph_passes_through_is_driven_a_turning_arc_is_not() {
        // 1 for 1 s, 2 for 0.2 s, 3 after: 1 → 2 → 3 along the graph keeps 2 (a short
        // junction lane); with 2 a turning arc off 1 that does not lead to 3, it is a flicker.
        let lanes = [1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2, 3, 3, 3, 3, 3, 3, 3, 3];
        let through = driven_lanes(runs(&lanes), 0.5, |a, b| (a, b) == (1, 2) || (a, b) == (2, 3));
        assert_eq!(through.driven.iter().map(|r| r.lane).collect::<Vec<_>>(), [1, 2, 3]);
        assert!(through.brief.is_empty());
        let arc = driven_lanes(runs(&lanes), 0.5, |a, b| (a, b) == (1, 2) || (a, b) == (1, 3));
        assert_eq!(arc.driven.iter().map(|r| r.lane).collect::<Vec<_>>(), [1, 3]);
        assert_eq!(arc.brief.iter().map(|r| r.lane).collect::<Vec<_>>(), [2]);
        assert_eq!(plain(arc.describe_driven()), "1 (0.0–1.2 s) → 3 (1.2–1.9 s)");
    }

    #[test]
    fn the_lane_reached_at_the_end_of_the_window_is_driven_however_short() {
        // 1 for 1 s, then 2 (the lane beside, no link) for its last 0.2 s: a lane change cut
        // short by the window, not a flicker; so is a brief first run.
        let d = driven_lanes(runs(&[1, 1, 1, 1, 1, 1, 1, 1, 1, 1, 2, 2]), 0.5, |_, _| false);
        assert_eq!(d.driven.iter().map(|r| r.lane).collect::<Vec<_>>(), [1, 2]);
        let d = driven_lanes(runs(&[2, 1, 1, 1, 1, 1, 1]), 0.5, |_, _| false);
        assert_eq!(d.driven.iter().map(|r| r.lane).collect::<Vec<_>>(), [2, 1]);
    }

    #[test]
    fn a_single_lane_or_none_is_left_as_it_is() {
        let one = driven_lanes(runs(&[4]), 0.5, |_, _| false);
        assert_eq!(plain(one.describe_driven()), "4 (at 0.0 s)");
        assert_eq!(driven_lanes(Vec::new(), 0.5, |_, _| false).describe_driven(), "none matched");
    }
}
