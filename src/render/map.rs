//! The map panel every picture shares: the scene frame (x along the AGENT's heading at t = 0,
//! y to its left) drawn north-up in SVG pixels, the lane vectors with their direction and
//! flags, agents' tracks coloured by time, a scale bar and the time colour bar.

use super::svg::{Anchor, Stroke, Svg};
use crate::scene::{Agent, Scene};
use crate::sequence::ObjectClass;
use crate::timebase::TimeBase;

/// Colours of the lane vectors by flag.
pub const LANE: &str = "#8d99a6";
pub const LANE_INTERSECTION: &str = "#e8a13c";
pub const TRAFFIC_CONTROL: &str = "#b2182b";
pub const LANE_FADED: &str = "#d3d8dd";
pub const AGENT: &str = "#d62728";
pub const AV: &str = "#1f77b4";
pub const OTHERS: &str = "#4d4d4d";

/// World (scene frame, m) to pixels of one panel.
#[derive(Debug, Clone, Copy)]
pub struct View {
    /// World point at the panel's centre.
    centre: [f64; 2],
    /// Pixels per metre.
    pub scale: f64,
    /// Panel's top-left corner and size, px.
    pub at: [f64; 2],
    pub size: [f64; 2],
}

impl View {
    /// The view that fits the world box `[xmin, ymin, xmax, ymax]` in a panel, same scale on
    /// both axes.
    pub fn fit(bounds: [f64; 4], at: [f64; 2], size: [f64; 2]) -> View {
        let w = (bounds[2] - bounds[0]).max(1.0);
        let h = (bounds[3] - bounds[1]).max(1.0);
        let scale = (size[0] / w).min(size[1] / h);
        View { centre: [(bounds[0] + bounds[2]) / 2.0, (bounds[1] + bounds[3]) / 2.0], scale, at, size }
    }

    /// Pixel of a world point (y up in the world, down in SVG).
    pub fn px(&self, p: [f64; 2]) -> [f64; 2] {
        [
            self.at[0] + self.size[0] / 2.0 + (p[0] - self.centre[0]) * self.scale,
            self.at[1] + self.size[1] / 2.0 - (p[1] - self.centre[1]) * self.scale,
        ]
    }

    pub fn contains(&self, p: [f64; 2]) -> bool {
        let q = self.px(p);
        q[0] >= self.at[0] && q[0] <= self.at[0] + self.size[0] && q[1] >= self.at[1] && q[1] <= self.at[1] + self.size[1]
    }
}

/// A box grown to hold `p`.
pub fn grow(b: &mut [f64; 4], p: [f64; 2]) {
    b[0] = b[0].min(p[0]);
    b[1] = b[1].min(p[1]);
    b[2] = b[2].max(p[0]);
    b[3] = b[3].max(p[1]);
}

pub const EMPTY_BOX: [f64; 4] = [f64::INFINITY, f64::INFINITY, f64::NEG_INFINITY, f64::NEG_INFINITY];

/// A box with `margin` m on each side, at least `min_size` m wide and high.
pub fn padded(b: [f64; 4], margin: f64, min_size: f64) -> [f64; 4] {
    if !b[0].is_finite() {
        return [-min_size / 2.0, -min_size / 2.0, min_size / 2.0, min_size / 2.0];
    }
    let mut b = [b[0] - margin, b[1] - margin, b[2] + margin, b[3] + margin];
    for k in 0..2 {
        let short = min_size - (b[k + 2] - b[k]);
        if short > 0.0 {
            b[k] -= short / 2.0;
            b[k + 2] += short / 2.0;
        }
    }
    b
}

/// The observed positions of an agent, history then future steps (None where missing or
/// beyond the sequence), in the scene frame.
pub fn track(agent: &Agent) -> Vec<Option<[f64; 2]>> {
    let point = |p: [f32; 2], valid: bool| valid.then_some([p[0] as f64, p[1] as f64]);
    let history = agent.history.iter().zip(&agent.history_valid).map(|(&p, &v)| point(p, v));
    history.chain(agent.future.iter().zip(&agent.future_valid).map(|(&p, &v)| point(p, v))).collect()
}

/// The box of every observed position of the given agents.
pub fn agents_box(scene: &Scene, agents: impl Iterator<Item = usize>) -> [f64; 4] {
    let mut b = EMPTY_BOX;
    for i in agents {
        for p in track(&scene.agents[i]).into_iter().flatten() {
            grow(&mut b, p);
        }
    }
    b
}

/// Viridis at t in [0, 1] (11 stops, linear between them): the time colour of tracks.
pub fn viridis(t: f64) -> String {
    const STOPS: [[u8; 3]; 11] = [
        [68, 1, 84],
        [72, 36, 117],
        [65, 68, 135],
        [53, 95, 141],
        [42, 120, 142],
        [33, 145, 140],
        [34, 168, 132],
        [68, 191, 112],
        [122, 209, 81],
        [189, 223, 38],
        [253, 231, 37],
    ];
    ramp(&STOPS, t)
}

/// A warm ramp for probabilities (light yellow → dark red), the lane heat map.
pub fn heat(t: f64) -> String {
    const STOPS: [[u8; 3]; 5] = [[255, 237, 160], [254, 178, 76], [253, 141, 60], [227, 26, 28], [128, 0, 38]];
    ramp(&STOPS, t)
}

fn ramp(stops: &[[u8; 3]], t: f64) -> String {
    let t = if t.is_finite() { t.clamp(0.0, 1.0) } else { 0.0 };
    let x = t * (stops.len() - 1) as f64;
    let i = (x.floor() as usize).min(stops.len() - 2);
    let f = x - i as f64;
    let c = |k: usize| (stops[i][k] as f64 + f * (stops[i + 1][k] as f64 - stops[i][k] as f64)).round() as u8;
    format!("#{:02x}{:02x}{:02x}", c(0), c(1), c(2))
}

/// A vector's colour by its flags.
pub fn lane_color(intersection: bool) -> &'static str {
    if intersection { LANE_INTERSECTION } else { LANE }
}

/// Every lane vector: a segment with a chevron at its head (the driving direction), coloured
/// by the intersection flag, edged in dark red where traffic control applies. `color`
/// overrides the colour per vector (None: by flag). One `<line class="lane-vector">` per vector,
/// `data-v` its index.
pub fn draw_lanes(svg: &mut Svg, view: &View, scene: &Scene, color: &dyn Fn(usize) -> Option<String>, width: f64) {
    svg.group("lanes", "");
    let chevron = (0.9 * view.scale).clamp(2.0, 6.0);
    for (i, v) in scene.vectors.iter().enumerate() {
        let (a, b) = v.endpoints();
        let (pa, pb) = (view.px(a), view.px(b));
        let c = color(i).unwrap_or_else(|| lane_color(v.intersection).to_string());
        let flags = format!(
            " data-v=\"{i}\" data-lane=\"{}\"{}{}",
            v.lane_id,
            if v.intersection { " data-intersection=\"1\"" } else { "" },
            if v.traffic_control { " data-traffic-control=\"1\"" } else { "" }
        );
        if v.traffic_control {
            // A dark-red edge under the vector: visible, without hiding the intersection colour.
            svg.line(pa, pb, Stroke::solid(TRAFFIC_CONTROL, width + 2.4).opacity(0.55), "traffic-control", &format!(" data-v=\"{i}\""));
        }
        svg.line(pa, pb, Stroke::solid(&c, width), "lane-vector", &flags);
        let (dx, dy) = (pb[0] - pa[0], pb[1] - pa[1]);
        let len = (dx * dx + dy * dy).sqrt();
        if len > 2.0 * chevron {
            let (ux, uy) = (dx / len, dy / len);
            let back = [pb[0] - ux * chevron, pb[1] - uy * chevron];
            let l = [back[0] - uy * chevron * 0.6, back[1] + ux * chevron * 0.6];
            let r = [back[0] + uy * chevron * 0.6, back[1] - ux * chevron * 0.6];
            svg.polyline(&[l, pb, r], Stroke::solid(&c, (width * 0.8).max(0.8)), "", "");
        }
    }
    svg.end_group();
}

/// Marker colour of an agent's class.
pub fn class_color(class: ObjectClass) -> &'static str {
    match class {
        ObjectClass::Agent => AGENT,
        ObjectClass::Av => AV,
        ObjectClass::Others => OTHERS,
    }
}

/// A track's consecutive observed segments (steps `pos`, the first `history_steps` of them the
/// history), each coloured by the time of its end (history solid, future dashed).
pub fn draw_track(svg: &mut Svg, view: &View, pos: &[Option<[f64; 2]>], history_steps: usize, width: f64) {
    let mut prev: Option<(usize, [f64; 2])> = None;
    let last = pos.len().saturating_sub(1).max(1);
    for (f, p) in pos.iter().enumerate() {
        let Some(p) = *p else { continue };
        if let Some((_, q)) = prev {
            let c = viridis(f as f64 / last as f64);
            let stroke = if f < history_steps { Stroke::solid(&c, width) } else { Stroke::dashed(&c, width, "4 2") };
            svg.line(view.px(q), view.px(p), stroke, "", "");
        }
        prev = Some((f, p));
    }
}

/// Every agent: its track coloured by time, a marker at t = 0 (`<circle class="agent">`, one
/// per agent, `data-agent` its index) and its index; the AGENT and `highlight` ringed.
pub fn draw_agents(svg: &mut Svg, view: &View, scene: &Scene, highlight: Option<usize>) {
    svg.group("agents", "");
    for (i, a) in scene.agents.iter().enumerate() {
        let key = a.class == ObjectClass::Agent || Some(i) == highlight;
        draw_track(svg, view, &track(a), a.history.len(), if key { 3.0 } else { 1.8 });
    }
    for (i, a) in scene.agents.iter().enumerate() {
        let p = view.px([a.position[0] as f64, a.position[1] as f64]);
        let key = a.class == ObjectClass::Agent || Some(i) == highlight;
        if key {
            svg.circle(p, 9.0, "none", Some(Stroke::solid(class_color(a.class), 2.0)), "highlight", "");
        }
        agent_marker(svg, view, scene, i, if key { 5.0 } else { 3.5 });
        let name = match a.class {
            ObjectClass::Agent => format!("AGENT #{i}"),
            ObjectClass::Av => format!("AV #{i}"),
            ObjectClass::Others => format!("#{i}"),
        };
        svg.text([p[0] + 6.0, p[1] - 6.0], if key { 12.0 } else { 9.0 }, Anchor::Start, class_color(a.class), &name, "agent-name");
    }
    svg.end_group();
}

/// Agent `i`'s marker at t = 0: a dot of its class colour, `<circle class="agent"
/// data-agent="i">` (what the tests and scripts count).
pub fn agent_marker(svg: &mut Svg, view: &View, scene: &Scene, i: usize, radius: f64) {
    let a = &scene.agents[i];
    let p = view.px([a.position[0] as f64, a.position[1] as f64]);
    svg.circle(p, radius, class_color(a.class), Some(Stroke::solid("white", 1.0)), "agent", &format!(" data-agent=\"{i}\""));
}

/// A scale bar of a round length near a fifth of the panel, bottom left.
pub fn draw_scale_bar(svg: &mut Svg, view: &View) {
    let target = view.size[0] / 5.0 / view.scale;
    let len = [1.0, 2.0, 5.0, 10.0, 20.0, 25.0, 50.0, 100.0, 200.0, 500.0].into_iter().rev().find(|&l| l <= target).unwrap_or(1.0);
    let x = view.at[0] + 16.0;
    let y = view.at[1] + view.size[1] - 16.0;
    let w = len * view.scale;
    svg.rect([x - 6.0, y - 20.0], [w + 12.0, 28.0], "white", None, "", " fill-opacity=\"0.8\"");
    svg.line([x, y], [x + w, y], Stroke::solid("black", 2.5), "scale-bar", &format!(" data-metres=\"{len}\""));
    svg.line([x, y - 5.0], [x, y + 3.0], Stroke::solid("black", 1.5), "", "");
    svg.line([x + w, y - 5.0], [x + w, y + 3.0], Stroke::solid("black", 1.5), "", "");
    svg.text([x + w / 2.0, y - 7.0], 11.0, Anchor::Middle, "black", &format!("{len} m"), "");
}

/// The time colour bar of a time base's steps (Argoverse 1: −1.9 s at frame 0 to 3.0 s at frame
/// 49), t = 0 marked; history solid, future dashed.
pub fn draw_time_bar(svg: &mut Svg, at: [f64; 2], width: f64, time_base: &TimeBase) {
    let n = time_base.steps_total() - 1;
    for k in 0..n {
        let x = at[0] + width * k as f64 / n as f64;
        svg.rect([x, at[1]], [width / n as f64 + 0.5, 8.0], &viridis(k as f64 / n as f64), None, "", "");
    }
    let x0 = at[0] + width * time_base.t0() as f64 / n as f64;
    let tick = time_base.nominal_tick();
    let (start, end) = (time_base.t0() as f64 * tick, time_base.future_steps as f64 * tick);
    svg.line([x0, at[1] - 3.0], [x0, at[1] + 11.0], Stroke::solid("black", 1.5), "", "");
    svg.text([at[0], at[1] + 21.0], 10.0, Anchor::Start, "black", &format!("−{start:.1} s"), "");
    svg.text([x0, at[1] + 21.0], 10.0, Anchor::Middle, "black", "t = 0", "");
    svg.text([at[0] + width, at[1] + 21.0], 10.0, Anchor::End, "black", &format!("+{end:.1} s"), "");
    svg.text([at[0] + width / 2.0, at[1] - 5.0], 10.0, Anchor::Middle, "black", "time (history solid, future dashed)", "");
}

/// A legend row: a swatch (line) and its text; returns the x after it.
pub fn legend_line(svg: &mut Svg, at: [f64; 2], color: &str, width: f64, text: &str, class: &str) -> f64 {
    svg.line(
        [at[0], at[1] - 4.0],
        [at[0] + 22.0, at[1] - 4.0],
        Stroke::solid(color, width),
        class,
        &format!(" data-legend=\"{}\"", super::svg::escape(text)),
    );
    svg.text([at[0] + 27.0, at[1]], 11.0, Anchor::Start, "black", text, "");
    at[0] + 27.0 + 6.8 * text.chars().count() as f64 + 14.0
}

/// A legend row with a dot swatch.
pub fn legend_dot(svg: &mut Svg, at: [f64; 2], color: &str, text: &str) -> f64 {
    svg.circle([at[0] + 5.0, at[1] - 4.0], 4.0, color, None, "", "");
    svg.text([at[0] + 13.0, at[1]], 11.0, Anchor::Start, "black", text, "");
    at[0] + 13.0 + 6.8 * text.chars().count() as f64 + 14.0
}

fn at_x(x: f64, at: [f64; 2]) -> [f64; 2] {
    [x, at[1]]
}

/// The lane and agent keys of a map picture in one row.
pub fn draw_map_legend(svg: &mut Svg, at: [f64; 2]) {
    let mut x = legend_line(svg, at, LANE, 2.0, "lane vector (→ direction)", "");
    x = legend_line(svg, [x, at[1]], LANE_INTERSECTION, 2.0, "in intersection", "");
    x = legend_line(svg, at_x(x, at), TRAFFIC_CONTROL, 4.5, "traffic control (red edge)", "");
    x = legend_dot(svg, [x, at[1]], AGENT, "AGENT");
    x = legend_dot(svg, [x, at[1]], AV, "AV");
    legend_dot(svg, [x, at[1]], OTHERS, "others");
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_view_flips_y_and_keeps_the_aspect() {
        let v = View::fit([0.0, 0.0, 100.0, 50.0], [10.0, 20.0], [200.0, 200.0]);
        assert_eq!(v.scale, 2.0);
        assert_eq!(v.px([50.0, 25.0]), [110.0, 120.0]);
        assert_eq!(v.px([0.0, 50.0]), [10.0, 70.0]);
        assert!(v.contains([100.0, 0.0]) && !v.contains([101.0, 0.0]));
    }

    #[test]
    fn ramps_run_from_first_to_last_stop() {
        assert_eq!(viridis(0.0), "#440154");
        assert_eq!(viridis(1.0), "#fde725");
        assert_eq!(viridis(f64::NAN), "#440154");
        assert_eq!(heat(1.0), "#800026");
        assert_eq!(padded([0.0, 0.0, 10.0, 2.0], 1.0, 20.0), [-5.0, -9.0, 15.0, 11.0]);
    }
}
