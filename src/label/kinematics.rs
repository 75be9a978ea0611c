//! Cleaned tracks, robust speeds and motion headings from positions and the real timestamps
//! (docs/reference.md §4.1, §4.2). Every rule of the labeller works on these, never on raw positions: Argoverse 1
//! tracks carry tracker artefacts (repeated positions of a moving object, single-frame jumps,
//! frozen track ends, the jitter of standing objects) that raw speeds read as stops, slow-downs
//! and lane changes.

use crate::config::LabelConfig;
use crate::scene::{Agent, Scene};
use crate::timebase::TimeBase;

/// One agent's steps (history, then future: the scene's time base) in the scene frame, with
/// the scene's real timestamps.
#[derive(Debug, Clone)]
pub struct Trajectory {
    pub pos: Vec<[f64; 2]>,
    pub valid: Vec<bool>,
    /// Seconds relative to t = 0; steps the sequence lacks (test split) are invalid.
    pub time: Vec<f64>,
    /// Steps of history (t = 0 is the last of them); the rest is the future.
    pub history_steps: usize,
}

impl Trajectory {
    pub fn of(agent: &Agent, scene: &Scene) -> Trajectory {
        let (hist, n) = (scene.time_base.history_steps, scene.time_base.steps_total());
        let mut t = Trajectory::unobserved(hist, n);
        for f in 0..n.min(scene.timestamps.len()) {
            t.time[f] = scene.timestamps[f];
        }
        for f in 0..hist {
            t.pos[f] = [agent.history[f][0] as f64, agent.history[f][1] as f64];
            t.valid[f] = agent.history_valid[f];
        }
        for k in 0..n - hist {
            let f = hist + k;
            t.pos[f] = [agent.future[k][0] as f64, agent.future[k][1] as f64];
            t.valid[f] = agent.future_valid[k] && f < scene.timestamps.len();
        }
        t
    }

    /// `steps` steps, none observed, no times.
    pub fn unobserved(history_steps: usize, steps: usize) -> Trajectory {
        Trajectory { pos: vec![[0.0; 2]; steps], valid: vec![false; steps], time: vec![f64::NAN; steps], history_steps }
    }

    /// Steps of history and future.
    pub fn len(&self) -> usize {
        self.pos.len()
    }

    pub fn is_empty(&self) -> bool {
        self.pos.is_empty()
    }

    /// The step of t = 0.
    pub fn t0(&self) -> usize {
        self.history_steps - 1
    }

    /// The future steps.
    pub fn future(&self) -> std::ops::Range<usize> {
        self.history_steps..self.len()
    }

    pub fn valid_in(&self, frames: std::ops::Range<usize>) -> usize {
        frames.filter(|&f| self.valid[f]).count()
    }
}

/// A velocity per step of a trajectory, m/s (None where the step is missing or no fit exists).
pub type Velocities = Vec<Option<[f64; 2]>>;

/// What cleaning did to a track.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct Cleaning {
    /// Frames dropped as a repeated position of a moving object.
    pub repeated: usize,
    /// Frames dropped as a physically impossible jump.
    pub jumps: usize,
}

/// The thresholds of cleaning and of the robust speed (from the `[label]` config).
#[derive(Debug, Clone, Copy)]
pub struct CleanRule {
    /// A position within this of the previous observed one is a repeat, m.
    pub repeat_distance: f64,
    /// ... dropped when the object moves faster than this around it, m/s.
    pub repeat_moving_speed: f64,
    /// A frame off the line through its neighbours by an implied acceleration above this, m/s²,
    pub jump_acceleration: f64,
    /// ... and by at least this, m, is a jump.
    pub jump_min_offset: f64,
    /// Half window of the robust speed's local fit, frames.
    pub half_window: usize,
}

impl CleanRule {
    /// The `[label]` thresholds, windows in steps of `time_base`.
    pub fn of(cfg: &LabelConfig, time_base: &TimeBase) -> CleanRule {
        CleanRule {
            repeat_distance: cfg.repeat_distance,
            repeat_moving_speed: cfg.repeat_moving_speed,
            jump_acceleration: cfg.jump_acceleration,
            jump_min_offset: cfg.jump_min_offset,
            half_window: cfg.robust_half_window_steps(time_base),
        }
    }
}

/// The track without its artefacts: repeated positions of a moving object, then jumps, marked
/// missing (see [`drop_repeats`] and [`drop_jumps`]).
pub fn clean(t: &Trajectory, rule: &CleanRule) -> (Trajectory, Cleaning) {
    let mut out = t.clone();
    let cleaning = clean_in_place(&mut out, rule);
    (out, cleaning)
}

/// [`clean`] on the track itself (the labeller's path: no copy of the raw track).
pub fn clean_in_place(t: &mut Trajectory, rule: &CleanRule) -> Cleaning {
    let repeated = drop_repeats(t, rule);
    let jumps = drop_jumps(t, rule);
    Cleaning { repeated, jumps }
}

fn observed(t: &Trajectory) -> impl Iterator<Item = usize> + '_ {
    (0..t.len()).filter(|&f| t.valid[f])
}

/// Repeated positions: a frame whose position is within `repeat_distance` of the previous
/// observed frame's is missing when the object moves faster than `repeat_moving_speed` around
/// it — measured over ±`half_window` frames between the first and last frames that are not
/// repeats. A standing object's repeats are kept: it really stands. Returns how many.
pub fn drop_repeats(t: &mut Trajectory, rule: &CleanRule) -> usize {
    let frames: Vec<usize> = observed(t).collect();
    let mut repeat = vec![false; t.len()];
    for w in frames.windows(2) {
        repeat[w[1]] = crate::util::geometry::dist(t.pos[w[0]], t.pos[w[1]]) < rule.repeat_distance;
    }
    let mut dropped = 0;
    for &f in &frames {
        if !repeat[f] {
            continue;
        }
        let lo = f.saturating_sub(rule.half_window);
        let hi = (f + rule.half_window).min(t.len() - 1);
        let anchors = || (lo..=hi).filter(|&k| t.valid[k] && !repeat[k]);
        let (Some(a), Some(b)) = (anchors().next(), anchors().next_back()) else { continue };
        let dt = t.time[b] - t.time[a];
        if b > a && dt > 0.0 && crate::util::geometry::dist(t.pos[a], t.pos[b]) / dt > rule.repeat_moving_speed {
            t.valid[f] = false;
            dropped += 1;
        }
    }
    dropped
}

/// The acceleration implied by frame `f` leaving the line through two other observed frames
/// `a` and `b` (interpolated between them, or extrapolated when both lie on one side), and its
/// distance from that line: a point d off a path through a and b implies an acceleration of
/// about 2·d / (|t_f − t_a| · |t_f − t_b|).
fn implied_acceleration(t: &Trajectory, f: usize, a: usize, b: usize) -> Option<(f64, f64)> {
    let (ta, tb, tf) = (t.time[a], t.time[b], t.time[f]);
    if !(tb != ta) {
        return None;
    }
    let s = (tf - ta) / (tb - ta);
    let line = [t.pos[a][0] + s * (t.pos[b][0] - t.pos[a][0]), t.pos[a][1] + s * (t.pos[b][1] - t.pos[a][1])];
    let d = crate::util::geometry::dist(t.pos[f], line);
    let span = (tf - ta).abs() * (tf - tb).abs();
    (span > 0.0).then(|| (2.0 * d / span, d))
}

/// Jumps: among the frames where the object moves (robust speed at least
/// `repeat_moving_speed`), the observed frame that leaves the line through its neighbours
/// (through the next two, or the previous two, at a track's ends) by the largest implied
/// acceleration is missing while that acceleration exceeds `jump_acceleration` and the
/// distance `jump_min_offset`; repeated until none does. A standing object's jitter stays, even
/// two detections alternating metres apart: the fits over 1 s and over a stop average it out.
/// Returns how many were dropped.
pub fn drop_jumps(t: &mut Trajectory, rule: &CleanRule) -> usize {
    // Whether a frame may move (computed once, and only for a track that has a candidate).
    let mut moving: Option<Vec<bool>> = None;
    let mut dropped = 0;
    let mut frames: Vec<usize> = Vec::with_capacity(t.len());
    loop {
        frames.clear();
        frames.extend(observed(t));
        if frames.len() < 4 {
            return dropped;
        }
        let mut worst: Option<(f64, usize)> = None;
        for (i, &f) in frames.iter().enumerate() {
            let (a, b) = match i {
                0 => (frames[1], frames[2]),
                _ if i + 1 == frames.len() => (frames[i - 2], frames[i - 1]),
                _ => (frames[i - 1], frames[i + 1]),
            };
            let Some((acc, d)) = implied_acceleration(t, f, a, b) else { continue };
            if !(acc > rule.jump_acceleration && d >= rule.jump_min_offset && worst.is_none_or(|w| acc > w.0)) {
                continue;
            }
            let moving = moving.get_or_insert_with(|| {
                robust_velocities(t, rule.half_window).iter().map(|v| speed(*v).is_some_and(|s| s >= rule.repeat_moving_speed)).collect()
            });
            if moving[f] {
                worst = Some((acc, f));
            }
        }
        let Some((_, f)) = worst else { return dropped };
        t.valid[f] = false;
        dropped += 1;
    }
}

/// Robust velocity at each observed frame: the slope of a least-squares line through the
/// observed positions within ±`half` frames against their real timestamps, one-sided at the
/// ends of the track (the last frame's fit uses the `half` frames before it, so a slow-down to
/// the track's end is seen). None where the window holds a single observation.
pub fn robust_velocities(t: &Trajectory, half: usize) -> Velocities {
    fitted_velocities(t, half, false)
}

/// The same fits with windows that keep their full length near the ends of the track (lying
/// on one side): steadier there, for the parked test, where a standing object's jitter must
/// not read as motion in a half-length window.
pub fn full_window_velocities(t: &Trajectory, half: usize) -> Velocities {
    fitted_velocities(t, half, true)
}

/// The robust velocity at frame `f` whether or not `f` itself is observed: the fit over the
/// observed frames within ±`half` (None outside the observed span of the track).
pub fn velocity_at(t: &Trajectory, f: usize, half: usize) -> Option<[f64; 2]> {
    let (first, last) = ((0..t.len()).find(|&k| t.valid[k])?, (0..t.len()).rev().find(|&k| t.valid[k])?);
    if f < first || f > last {
        return None;
    }
    fit_window(t, f, half, false)
}

fn fitted_velocities(t: &Trajectory, half: usize, keep_length: bool) -> Velocities {
    let mut out = vec![None; t.len()];
    let Some(sums) = WindowSums::new(t) else { return out };
    for (f, v) in out.iter_mut().enumerate() {
        if t.valid[f] {
            *v = sums.fit(f, half, keep_length);
        }
    }
    out
}

/// The three fits the labeller uses, from one pass over the track: the robust velocity of each
/// observed frame ([`robust_velocities`]), the full-window one ([`full_window_velocities`]),
/// and the velocity at frame `at` ([`velocity_at`]).
pub fn fits(t: &Trajectory, half: usize, at: usize) -> (Velocities, Velocities, Option<[f64; 2]>) {
    let (mut robust, mut full) = (vec![None; t.len()], vec![None; t.len()]);
    let Some(sums) = WindowSums::new(t) else { return (robust, full, None) };
    for f in 0..t.len() {
        if t.valid[f] {
            robust[f] = sums.fit(f, half, false);
            full[f] = sums.fit(f, half, true);
        }
    }
    let at_v = (sums.first..=sums.last).contains(&at).then(|| sums.fit(at, half, false)).flatten();
    (robust, full, at_v)
}

/// The least-squares velocity of the observed frames in the window around `f`.
fn fit_window(t: &Trajectory, f: usize, half: usize, keep_length: bool) -> Option<[f64; 2]> {
    WindowSums::new(t)?.fit(f, half, keep_length)
}

/// Prefix sums over the frames of 1, t, x, y, t², t·x, t·y (observed frames only; times
/// relative to the first observed frame): the fit of any window in constant time.
struct WindowSums {
    first: usize,
    last: usize,
    prefix: Vec<[f64; 7]>,
}

impl WindowSums {
    fn new(t: &Trajectory) -> Option<WindowSums> {
        let first = (0..t.len()).find(|&k| t.valid[k])?;
        let last = (0..t.len()).rev().find(|&k| t.valid[k])?;
        let origin = t.time[first];
        let mut prefix = vec![[0.0; 7]; t.len() + 1];
        for k in 0..t.len() {
            prefix[k + 1] = prefix[k];
            if t.valid[k] {
                let (tt, x, y) = (t.time[k] - origin, t.pos[k][0], t.pos[k][1]);
                let add = [1.0, tt, x, y, tt * tt, tt * x, tt * y];
                for (p, a) in prefix[k + 1].iter_mut().zip(add) {
                    *p += a;
                }
            }
        }
        Some(WindowSums { first, last, prefix })
    }

    /// The line through the observed frames lo..=hi.
    fn line(&self, lo: usize, hi: usize) -> Option<[f64; 2]> {
        slope(std::array::from_fn(|k| self.prefix[hi + 1][k] - self.prefix[lo][k]))
    }

    fn fit(&self, f: usize, half: usize, keep_length: bool) -> Option<[f64; 2]> {
        let (first, last) = (self.first, self.last);
        let (mut lo, mut hi) = (f.saturating_sub(half).max(first), (f + half).min(last));
        if keep_length && f < first + half {
            hi = (first + 2 * half).min(last);
        }
        if keep_length && f + half > last {
            lo = last.saturating_sub(2 * half).max(first);
        }
        if hi < lo {
            return None;
        }
        self.line(lo, hi)
    }
}

/// The least-squares velocity from the sums [n, Σt, Σx, Σy, Σt², Σt·x, Σt·y]; None for fewer
/// than two points or no spread in time.
fn slope(s: [f64; 7]) -> Option<[f64; 2]> {
    let [n, st, sx, sy, stt, stx, sty] = s;
    if n < 2.0 {
        return None;
    }
    let var_t = stt - st * st / n;
    (var_t > 1e-12).then(|| [(stx - st * sx / n) / var_t, (sty - st * sy / n) / var_t])
}

/// The largest speed between two consecutive observed frames, m/s: a cleaned track above
/// `broken_speed` cannot be judged (U).
pub fn max_step_speed(t: &Trajectory) -> f64 {
    let frames: Vec<usize> = observed(t).collect();
    frames
        .windows(2)
        .map(|w| crate::util::geometry::dist(t.pos[w[0]], t.pos[w[1]]) / (t.time[w[1]] - t.time[w[0]]).max(1e-6))
        .fold(0.0, f64::max)
}

pub fn speed(v: Option<[f64; 2]>) -> Option<f64> {
    v.map(|v| (v[0] * v[0] + v[1] * v[1]).sqrt())
}

/// Motion heading at each observed frame: the velocity's direction while moving at least
/// `still_speed`; while nearly still, the last heading it had while moving (or, before it first
/// moves, the first one). None when the agent never moves.
pub fn headings(vel: &[Option<[f64; 2]>], valid: &[bool], still_speed: f64) -> Vec<Option<f64>> {
    let moving = |f: usize| vel[f].filter(|v| (v[0] * v[0] + v[1] * v[1]).sqrt() >= still_speed).map(|v| v[1].atan2(v[0]));
    let first = (0..vel.len()).find_map(moving);
    let mut out = vec![None; vel.len()];
    let mut last = first;
    for f in 0..vel.len() {
        if let Some(h) = moving(f) {
            last = Some(h);
        }
        if valid[f] {
            out[f] = last;
        }
    }
    out
}

/// The time a frame stands for: half the interval to each neighbour (10 frames at 0.1 s =
/// 1.0 s); `n` frames exist.
pub fn frame_span(time: &[f64], n: usize, f: usize) -> f64 {
    let back = if f > 0 { (time[f] - time[f - 1]) / 2.0 } else { 0.0 };
    let fwd = if f + 1 < n { (time[f + 1] - time[f]) / 2.0 } else { back };
    let back = if f > 0 { back } else { fwd };
    back + fwd
}

/// The time the frames `a..=b` stand for, s: from the start of `a`'s [`frame_span`] to the end
/// of `b`'s (frames 20..=29 at 0.1 s: 1.0 s); `n` frames exist.
pub fn stretch_duration(time: &[f64], n: usize, a: usize, b: usize) -> f64 {
    time[b] - time[a] + (frame_span(time, n, a) + frame_span(time, n, b)) / 2.0
}

/// The longest stop in the future, s: the longest stretch of observed future frames over which
/// the object's speed, fitted by least squares to all the stretch's positions against their
/// real timestamps, is below `below` — from the start of its first frame to the end of its
/// last, each frame standing for [`frame_span`]. The fit forgives a stretch's first or last
/// frame or two of slow motion (a stop of 2.0 s after 10 m/s reads 2.2 s). Over a whole
/// stretch, a standing object's jitter and a few dropped frames average out; a moving object
/// never fits a slow line for long.
pub fn longest_stop(t: &Trajectory, below: f64) -> f64 {
    longest_stop_trusted(t, &t.valid, below)
}

/// [`longest_stop`] where only the `trusted` frames measure speed (the others lie at a track's
/// ends, whose position steps shrink): a stretch counts when the fit over all its frames and
/// the fit over its trusted frames alone (at least two) are both below `below`. Frames at a
/// track's end can lengthen a stop the trusted frames show, never make one.
pub fn longest_stop_trusted(t: &Trajectory, trusted: &[bool], below: f64) -> f64 {
    stop_stretch(t, trusted, below, &|_| true)
}

/// The longest stretch of [`longest_stop_trusted`] whose first and last frames pass `edge`.
fn stop_stretch(t: &Trajectory, trusted: &[bool], below: f64, edge: &dyn Fn(usize) -> bool) -> f64 {
    let n = t.time.iter().take_while(|x| !x.is_nan()).count().min(t.len());
    let frames: Vec<usize> = (t.history_steps..n).filter(|&f| t.valid[f]).collect();
    let all_trusted = frames.iter().all(|&f| trusted[f]);
    // Prefix sums of t, x, y, t², t·x, t·y (times relative to the first frame, for precision),
    // over all frames and over the trusted ones.
    let t0 = frames.first().map_or(0.0, |&f| t.time[f]);
    let mut sums = vec![[0.0f64; 7]; frames.len() + 1];
    let mut sums_trusted = vec![[0.0f64; 7]; if all_trusted { 0 } else { frames.len() + 1 }];
    for (i, &f) in frames.iter().enumerate() {
        let (tt, x, y) = (t.time[f] - t0, t.pos[f][0], t.pos[f][1]);
        let add = [1.0, tt, x, y, tt * tt, tt * x, tt * y];
        for k in 0..7 {
            sums[i + 1][k] = sums[i][k] + add[k];
        }
        if !all_trusted {
            for k in 0..7 {
                sums_trusted[i + 1][k] = sums_trusted[i][k] + if trusted[f] { add[k] } else { 0.0 };
            }
        }
    }
    let slow = |sums: &[[f64; 7]], a: usize, b: usize| {
        let s: [f64; 7] = std::array::from_fn(|k| sums[b + 1][k] - sums[a][k]);
        slope(s).is_some_and(|[vx, vy]| (vx * vx + vy * vy).sqrt() < below)
    };
    // From the start of the first frame to the end of the last (missing frames between count).
    let duration = |a: usize, b: usize| {
        let (fa, fb) = (frames[a], frames[b]);
        stretch_duration(&t.time, n, fa, fb)
    };
    let mut best: f64 = 0.0;
    for a in 0..frames.len() {
        if !edge(frames[a]) {
            continue;
        }
        // Longer stretches first: the first slow one from `a` is the longest.
        for b in (a + 1..frames.len()).rev() {
            let duration = duration(a, b);
            if duration <= best {
                break;
            }
            if edge(frames[b]) && slow(&sums, a, b) && (all_trusted || slow(&sums_trusted, a, b)) {
                best = duration;
                break;
            }
        }
    }
    best
}

/// The observed frames that measure speed: all of them, except, where `margin` > 0, those less
/// than `margin` seconds after a track's first observation or before its last (Argoverse 2's
/// position steps shrink there: the last step is about 0.5 of the track's median, the fifth from
/// last about 0.9). A track too short to keep two frames keeps them all.
pub fn trusted_frames(t: &Trajectory, margin: f64) -> Vec<bool> {
    let mut trusted = t.valid.clone();
    let (Some(first), Some(last)) = ((0..t.len()).find(|&k| t.valid[k]), (0..t.len()).rev().find(|&k| t.valid[k])) else {
        return trusted;
    };
    if margin.is_nan() || margin <= 0.0 {
        return trusted;
    }
    let (ta, tb) = (t.time[first], t.time[last]);
    for (f, x) in trusted.iter_mut().enumerate().take(last + 1).skip(first) {
        if *x && (t.time[f] - ta < margin - 1e-6 || tb - t.time[f] < margin - 1e-6) {
            *x = false;
        }
    }
    if trusted.iter().filter(|&&x| x).count() < 2 {
        return t.valid.clone();
    }
    trusted
}

/// The speed of the least-squares line through all the `trusted` frames of the track against
/// their timestamps, m/s (None for fewer than two): how fast the track moves as a whole. A
/// standing object whose detected position wanders metres back and forth fits a slow line.
pub fn whole_track_speed(t: &Trajectory, trusted: &[bool]) -> Option<f64> {
    speed(line_velocity(t, (0..t.len()).filter(|&f| trusted[f])))
}

/// The velocity of the least-squares line through the observed `frames` against their
/// timestamps (None for fewer than two or no spread in time).
pub fn line_velocity(t: &Trajectory, frames: impl Iterator<Item = usize>) -> Option<[f64; 2]> {
    let mut s = [0.0f64; 7];
    let mut origin = None;
    for f in frames.filter(|&f| t.valid[f]) {
        let o = *origin.get_or_insert(t.time[f]);
        let (tt, x, y) = (t.time[f] - o, t.pos[f][0], t.pos[f][1]);
        for (k, a) in [1.0, tt, x, y, tt * tt, tt * x, tt * y].into_iter().enumerate() {
            s[k] += a;
        }
    }
    slope(s)
}

/// An identity switch (docs/reference.md §4.1): the first future step `s` at which a moving
/// track jumps and stands still from then on. Over the 2·`half` observed frames before `s`,
/// and over all of them, it moves at least `moving` m/s (a standing object's jitter does not
/// travel); that motion is steady (every position of the window within `jump` / 2 of its line)
/// and too fast to stop within two frames braking at `max_acceleration`; its position at `s`
/// lies at least `jump` from where that motion carries it, and its step to `s` is at least
/// `jump` longer than that motion covers; and the line through every observed frame from `s`
/// to the track's end (at least 2·`half` + 1 of them) is slower than `still`. No vehicle stops
/// so: the tracker has moved the track onto another, standing object, and the frames from `s`
/// on are not this object's. Run on the raw track (before cleaning drops the jump).
pub fn identity_switch(t: &Trajectory, half: usize, moving: f64, still: f64, jump: f64, max_acceleration: f64) -> Option<usize> {
    // A switch needs a future step of at least `jump`: most tracks have none (one pass, no
    // allocation).
    let mut last: Option<usize> = None;
    let mut longest: f64 = 0.0;
    for f in (0..t.len()).filter(|&f| t.valid[f]) {
        if let Some(p) = last
            && f >= t.history_steps
        {
            longest = longest.max(crate::util::geometry::dist(t.pos[f], t.pos[p]));
        }
        last = Some(f);
    }
    if longest < jump {
        return None;
    }
    let frames: Vec<usize> = (0..t.len()).filter(|&f| t.valid[f]).collect();
    let first_future = frames.iter().position(|&f| f >= t.history_steps)?;
    // The line through the observed frames frames[a..b], in constant time.
    let sums = WindowSums::new(t)?;
    let line = |a: usize, b: usize| sums.line(frames[a], frames[b - 1]);
    for i in first_future.max(2 * half)..frames.len() {
        if frames.len() - i < 2 * half + 1 {
            return None;
        }
        // Still from here to the end first: a moving track never is, and that ends the test.
        if speed(line(i, frames.len())).is_none_or(|v| v >= still) {
            continue;
        }
        let Some(before) = line(i - 2 * half, i) else { continue };
        if speed(Some(before)).is_none_or(|v| v < moving) || speed(line(0, i)).is_none_or(|v| v < moving) {
            continue;
        }
        // Steady: the window's positions lie along the line (mean position + velocity × time).
        let window = &frames[i - 2 * half..i];
        let k = window.len() as f64;
        let (mt, mx, my) = window.iter().fold((0.0, 0.0, 0.0), |a, &f| (a.0 + t.time[f] / k, a.1 + t.pos[f][0] / k, a.2 + t.pos[f][1] / k));
        let steady = window.iter().all(|&f| {
            let dt = t.time[f] - mt;
            crate::util::geometry::dist(t.pos[f], [mx + before[0] * dt, my + before[1] * dt]) <= jump / 2.0
        });
        if !steady {
            continue;
        }
        let (p, s) = (frames[i - 1], frames[i]);
        let dt = t.time[s] - t.time[p];
        // Too fast to stop within two frames braking at `max_acceleration`.
        if speed(Some(before)).is_none_or(|v| v < 2.0 * max_acceleration * dt) {
            continue;
        }
        let carried = [t.pos[p][0] + before[0] * dt, t.pos[p][1] + before[1] * dt];
        // The position itself jumps: the step is longer than the motion allows by `jump`
        // (a car that brakes to a stand and jitters there lands near where it was).
        let step = crate::util::geometry::dist(t.pos[s], t.pos[p]);
        if crate::util::geometry::dist(t.pos[s], carried) >= jump && step - speed(Some(before)).unwrap_or(0.0) * dt >= jump {
            return Some(s);
        }
    }
    None
}

/// [`longest_stop_trusted`] for a stop that begins and ends still: a stretch counts only where
/// the robust speed `vel` of its first and of its last frame is below `edge` too. The
/// stretch fit alone forgives a frame or two of slow motion at either end, which stretches a
/// 0.6 s dip at the end of a slow-down into a "1 s stop"; a stop is the time the object is
/// still (docs/reference.md §4.3).
pub fn longest_still_stop(t: &Trajectory, trusted: &[bool], vel: &[Option<[f64; 2]>], below: f64, edge: f64) -> f64 {
    let still = |f: usize| speed(vel[f]).is_some_and(|s| s < edge);
    stop_stretch(t, trusted, below, &still)
}

/// Velocities fitted to the trusted frames only, carried to the untrusted observed frames at the
/// track's ends: each takes the velocity of the nearest trusted frame (at constant velocity
/// over the last ~0.5 s, the speed the track had just inside its ends).
pub fn hold_at_ends(vel: &mut [Option<[f64; 2]>], valid: &[bool], trusted: &[bool]) {
    let (Some(first), Some(last)) = ((0..vel.len()).find(|&k| trusted[k]), (0..vel.len()).rev().find(|&k| trusted[k])) else {
        return;
    };
    for f in 0..vel.len() {
        if valid[f] && !trusted[f] {
            vel[f] = if f < first {
                vel[first]
            } else if f > last {
                vel[last]
            } else {
                vel[f]
            };
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The Argoverse 1 steps: 20 of history, 50 in all.
    const HIST: usize = 20;
    const FRAMES: usize = 50;

    fn traj(times: &[f64], x: impl Fn(usize) -> f64) -> Trajectory {
        let pos = (0..FRAMES).map(|f| [x(f), 0.0]).collect();
        Trajectory { pos, valid: vec![true; FRAMES], time: times[..FRAMES].to_vec(), history_steps: HIST }
    }

    fn rule() -> CleanRule {
        CleanRule::of(&LabelConfig::default(), &TimeBase::new(HIST, FRAMES - HIST, crate::timebase::Tick::ByRank { nominal_seconds: 0.1 }))
    }

    fn at_10hz(x: impl Fn(usize) -> [f64; 2]) -> Trajectory {
        let mut t = Trajectory { pos: vec![[0.0; 2]; FRAMES], valid: vec![true; FRAMES], time: vec![0.0; FRAMES], history_steps: HIST };
        for f in 0..FRAMES {
            t.time[f] = f as f64 * 0.1 - 1.9;
            t.pos[f] = x(f);
        }
        t
    }

    #[test]
    fn speeds_use_real_timestamps() {
        // Irregular ticks: 0.1 s except a 0.5 s gap between frames 29 and 30; 1 m per frame.
        let mut times = [0.0; FRAMES];
        for f in 1..FRAMES {
            times[f] = times[f - 1] + if f == 30 { 0.5 } else { 0.1 };
        }
        let t = traj(&times, |f| f as f64);
        let v = robust_velocities(&t, 5);
        assert!((speed(v[10]).unwrap() - 10.0).abs() < 1e-9, "1 m per 0.1 s");
        // Around the gap the fit spans 0.1 s ticks and the 0.5 s one: between 2 and 10 m/s.
        let around = speed(v[30]).unwrap();
        assert!(around > 2.0 && around < 10.0, "{around}");
        // One-sided at the ends: frames 0..5.
        assert!((speed(v[0]).unwrap() - 10.0).abs() < 1e-9);
    }

    #[test]
    fn a_moving_car_with_three_repeated_positions_keeps_its_speed() {
        // 10 m/s; frames 30, 31, 32 repeat frame 29's position (the tracker froze).
        let mut t = at_10hz(|f| [f as f64, 0.0]);
        for f in 30..33 {
            t.pos[f] = t.pos[29];
        }
        let (c, cleaning) = clean(&t, &rule());
        assert_eq!(cleaning, Cleaning { repeated: 3, jumps: 0 });
        assert!(!c.valid[30] && !c.valid[31] && !c.valid[32] && c.valid[29] && c.valid[33]);
        let v = robust_velocities(&c, 5);
        for f in (20..FRAMES).filter(|&f| c.valid[f]) {
            assert!((speed(v[f]).unwrap() - 10.0).abs() < 0.5, "frame {f}: {:?}", speed(v[f]));
        }
        assert_eq!(longest_stop(&c, 0.5), 0.0, "no stop");
    }

    #[test]
    fn a_standing_car_keeps_its_repeats() {
        let t = at_10hz(|_| [5.0, 5.0]);
        let (c, cleaning) = clean(&t, &rule());
        assert_eq!(cleaning, Cleaning::default());
        assert!((longest_stop(&c, 0.5) - 3.0).abs() < 1e-9, "the whole future: 30 frames × 0.1 s");
    }

    #[test]
    fn a_two_metre_jump_at_t0_is_dropped() {
        // 8 m/s along x; at t = 0 (frame 19) the position jumps 2 m ahead.
        let mut t = at_10hz(|f| [0.8 * f as f64, 0.0]);
        t.pos[19][0] += 2.0;
        let raw = speed(robust_velocities(&t, 5)[19]).unwrap();
        let (c, cleaning) = clean(&t, &rule());
        assert_eq!(cleaning.jumps, 1);
        assert!(!c.valid[19]);
        let v = robust_velocities(&c, 5);
        assert!((speed(v[18]).unwrap() - 8.0).abs() < 1e-6 && (speed(v[20]).unwrap() - 8.0).abs() < 1e-6, "{raw}");
    }

    #[test]
    fn a_parked_car_with_jitter_is_still() {
        // 0.4 m of jitter (±0.2 m) about one spot, no frame dropped.
        let t = at_10hz(|f| {
            let j = ((f * 7919) % 13) as f64 / 12.0 - 0.5;
            [10.0 + 0.4 * j, -3.0 + 0.4 * ((f * 104729) % 11) as f64 / 10.0 - 0.2]
        });
        let (c, cleaning) = clean(&t, &rule());
        assert_eq!(cleaning.jumps, 0, "jitter under jump_min_offset stays");
        let v = full_window_velocities(&c, 5);
        assert!((0..FRAMES).all(|f| speed(v[f]).unwrap() < 0.5), "{:?}", (0..FRAMES).map(|f| speed(v[f]).unwrap()).fold(0.0, f64::max));
        assert!(longest_stop(&c, 0.5) > 2.9);
    }

    #[test]
    fn two_detections_alternating_two_metres_apart_read_as_standing() {
        // A standing object seen as two detections 2 m apart, alternating frame by frame.
        let t = at_10hz(|f| [if f % 2 == 0 { 0.0 } else { 2.0 }, 0.0]);
        let (c, _) = clean(&t, &rule());
        assert!(c.valid_in(HIST..FRAMES) >= 15, "cleaning keeps at least one of the detections");
        assert!(longest_stop(&c, 0.5) >= 2.5, "{}", longest_stop(&c, 0.5));
    }

    #[test]
    fn a_slow_down_from_12_to_6_is_seen_in_the_robust_speeds() {
        // 12 m/s until t = 0, then −3 m/s² for 2 s, then 6 m/s.
        let mut x = [0.0; FRAMES];
        let mut v = 12.0;
        for f in 1..FRAMES {
            if f > 19 && v > 6.0 {
                v = (v - 0.3f64).max(6.0);
            }
            x[f] = x[f - 1] + v * 0.1;
        }
        let t = at_10hz(|f| [x[f], 0.0]);
        let (c, _) = clean(&t, &rule());
        let vel = robust_velocities(&c, 5);
        let v0 = speed(vel[19]).unwrap();
        let vmin = (20..FRAMES).filter_map(|f| speed(vel[f])).fold(f64::INFINITY, f64::min);
        assert!(v0 > 11.0 && v0 <= 12.0, "{v0}");
        assert!((vmin - 6.0).abs() < 0.1, "{vmin}");
    }

    #[test]
    fn stop_duration_is_the_longest_slow_stretch() {
        let times: Vec<f64> = (0..FRAMES).map(|f| f as f64 * 0.1).collect();
        // Moves 1 m per frame until frame 30, then stands still: frames 30..49 stand.
        let t = traj(&times, |f| f.min(30) as f64);
        let d = longest_stop(&t, 0.5);
        // The fit over the stretch forgives its last moving frames: 28 and 29 join a 2.0 s stop.
        assert!((2.0 - 1e-9..2.3).contains(&d), "frames 30..49 stand, 2.0 s; got {d}");
        let v = robust_velocities(&t, 5);
        let h = headings(&v, &t.valid, 0.5);
        assert_eq!(h[49], Some(0.0), "still: keeps its last moving heading");
        // Missing frames in the middle of a stop do not end it.
        let mut gap = t.clone();
        for f in 38..41 {
            gap.valid[f] = false;
        }
        assert!((longest_stop(&gap, 0.5) - d).abs() < 0.11);
    }

    #[test]
    fn a_broken_track_has_an_impossible_step() {
        let mut t = at_10hz(|f| [f as f64, 0.0]);
        assert!((max_step_speed(&t) - 10.0).abs() < 1e-9);
        for f in 30..FRAMES {
            t.pos[f][0] += 20.0;
        }
        assert!(max_step_speed(&t) > 200.0);
    }
}

#[cfg(test)]
mod v3_tests {
    use super::*;

    /// 50 steps at 0.1 s, t = 0 at step 19.
    fn at_10hz(x: impl Fn(usize) -> [f64; 2]) -> Trajectory {
        let mut t = Trajectory { pos: vec![[0.0; 2]; 50], valid: vec![true; 50], time: vec![0.0; 50], history_steps: 20 };
        for f in 0..50 {
            t.time[f] = f as f64 * 0.1 - 1.9;
            t.pos[f] = x(f);
        }
        t
    }

    #[test]
    fn a_track_that_jumps_onto_a_standing_object_and_freezes_has_switched_identity() {
        // 5 m/s east to step 33, then 3.2 m sideways onto a standing object, still to the end.
        let t = at_10hz(|f| if f < 34 { [0.5 * f as f64, 0.0] } else { [0.5 * 33.0 - 1.0, 3.0] });
        assert_eq!(identity_switch(&t, 5, 1.0, 0.5, 1.0, 10.0), Some(34));
        // A car braking hard to a stop (8 m/s², no jump) has not switched.
        let braking = at_10hz(|f| {
            let tt = (f as f64 * 0.1 - 1.9).min(1.0);
            [8.0 * tt - 4.0 * tt * tt.max(0.0), 0.0]
        });
        assert_eq!(identity_switch(&braking, 5, 1.0, 0.5, 1.0, 10.0), None);
        // A standing object whose detection jitters by ±0.7 m, then settles: no travel before, no switch.
        let jitter = at_10hz(|f| if f < 34 { [if f % 2 == 0 { 0.7 } else { -0.7 }, 0.0] } else { [2.0, 0.0] });
        assert_eq!(identity_switch(&jitter, 5, 1.0, 0.5, 1.0, 10.0), None);
        // A jump that drives on is a jump (cleaning's), not a switch.
        let drives_on = at_10hz(|f| [0.5 * f as f64, if f == 34 { 3.0 } else { 0.0 }]);
        assert_eq!(identity_switch(&drives_on, 5, 1.0, 0.5, 1.0, 10.0), None);
    }

    #[test]
    fn a_short_dip_at_the_end_of_a_slow_down_is_not_a_stop() {
        // 4 m/s at t = 0, braking evenly to a stand at t = 2.8 s, still 0.2 s to the window's end
        // (below 0.5 m/s for the last 0.55 s).
        let a = 4.0 / 2.8;
        let x = |tt: f64| {
            let tb = tt.clamp(0.0, 2.8);
            4.0 * tt.min(0.0) + 4.0 * tb - a / 2.0 * tb * tb
        };
        let t = at_10hz(|f| [x(f as f64 * 0.1 - 1.9), 0.0]);
        let vel = robust_velocities(&t, 5);
        // The stretch fit alone reads a stop of a second or more ...
        assert!(longest_stop(&t, 0.5) >= 1.0, "{}", longest_stop(&t, 0.5));
        // ... a stop that begins still is about the still half second (plus the frames its 1 s
        // fit shows below 0.75 m/s).
        let still = longest_still_stop(&t, &t.valid, &vel, 0.5, 0.75);
        assert!((0.5..1.0).contains(&still), "{still}");
        // A real 2 s stop keeps its length.
        let stops = at_10hz(|f| [if f < 25 { f as f64 } else { 25.0 }, 0.0]);
        let vel = robust_velocities(&stops, 5);
        let s = longest_still_stop(&stops, &stops.valid, &vel, 0.5, 0.75);
        assert!((2.0..2.6).contains(&s), "{s}");
    }
}
