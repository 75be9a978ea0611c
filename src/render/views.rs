//! The pictures of `htkit show`: a scene, the relations of one vector, the evidence of one
//! agent's label, a model's predictions and decisions (paper Figures 3–5). Each takes plain
//! typed data and returns the SVG text; nothing here reads or writes files.

use super::map::{self, View};
use super::markings;
use super::plots::{Chart, ChartText};
use super::svg::{Anchor, Stroke, Svg, wrap};
use crate::config::LabelConfig;
use crate::label::{AgentLabel, Measurements, kinematics, runs};
use crate::maneuver::Maneuver;
use crate::map::MapDrawables;
use crate::predict::Prediction;
use crate::scene::{Agent, RELATION_NAMES, Scene};
use crate::timebase::TimeBase;
use crate::trajectory_type::TrajectoryType;
use crate::util::num::measured;

const MAP: f64 = 900.0;
const HEADER: f64 = 44.0;
const FOOTER: f64 = 74.0;

fn header(svg: &mut Svg, scene: &Scene, what: &str) {
    svg.text([14.0, 20.0], 15.0, Anchor::Start, "black", &format!("{} · {}", scene.scene_id, what), "title");
    svg.text(
        [14.0, 37.0],
        11.0,
        Anchor::Start,
        "#444444",
        &format!(
            "{}{} agents · {} lane vectors · scene frame: origin = {} at t = 0, x = its heading",
            // A dataset without cities (a map per scenario, WOMD) names none.
            if scene.city.is_empty() { String::new() } else { format!("{} · ", scene.city) },
            scene.agents.len(),
            scene.vectors.len(),
            frame_anchor(scene)
        ),
        "subtitle",
    );
}

/// Whose pose the scene frame is: the SDC (WOMD: the agent of that role at the origin), else
/// the AGENT.
fn frame_anchor(scene: &Scene) -> String {
    match scene.agents.iter().position(|a| a.role.is_some_and(|r| r.sdc) && a.position == [0.0, 0.0]) {
        Some(k) => format!("the SDC (#{k})"),
        None => "AGENT".to_string(),
    }
}

fn map_view(bounds: [f64; 4], top: f64) -> View {
    View::fit(bounds, [0.0, top], [MAP, MAP])
}

/// A map panel MAP wide whose height follows the box's aspect (from 40 % to 100 % of MAP), so
/// a scene along one road is not drawn in a square of white.
fn fitted_view(bounds: [f64; 4], top: f64) -> View {
    let aspect = (bounds[3] - bounds[1]) / (bounds[2] - bounds[0]).max(1e-9);
    View::fit(bounds, [0.0, top], [MAP, (MAP * aspect).clamp(0.4 * MAP, MAP)])
}

/// Step `f` as seconds relative to t = 0 (the scene's real timestamps where known, else the
/// nominal tick).
fn seconds(scene: &Scene, f: usize) -> f64 {
    step_seconds(&scene.time_base, &scene.timestamps, f)
}

/// Step `f` as seconds relative to t = 0: `timestamps[f]` where the scene has it (a test split
/// has no future ones), else `f`'s offset from t = 0 in nominal ticks.
fn step_seconds(tb: &TimeBase, timestamps: &[f64], f: usize) -> f64 {
    timestamps.get(f).copied().unwrap_or((f as f64 - tb.t0() as f64) * tb.nominal_tick())
}

/// The seconds of the time bar's ends: the scene's first and last step, as [`seconds`] reads them.
fn time_bar_span(scene: &Scene) -> [f64; 2] {
    [seconds(scene, 0), seconds(scene, scene.time_base.steps_total() - 1)]
}

/// The whole scene, or zoomed on one agent: the map's areas, road edges and painted lines
/// (`areas`, where the dataset has them) faint underneath, lanes by type, road class and
/// flag, stop signs and the signal of each controlled lane at t = 0 over them, every agent's
/// track by time with its object type's marker, the AGENT ringed, the marked tracks (to
/// predict) in a dashed ring; the legend lists what the picture holds.
pub fn scene_picture(scene: &Scene, agent: Option<usize>, areas: Option<&MapDrawables>) -> String {
    let what = match agent {
        Some(i) => format!("agent #{i} ({})", scene.agents[i].track_id),
        None => "scene".to_string(),
    };
    let bounds = match agent {
        Some(i) => map::padded(map::agents_box(scene, std::iter::once(i)), 25.0, 50.0),
        // Every agent's track with room around it; lanes beyond are clipped (the ROI is
        // ±100 m, most of it far from any agent).
        None => map::padded(map::agents_box(scene, 0..scene.agents.len()), 20.0, 60.0),
    };
    let view = fitted_view(bounds, HEADER);
    let legend = map::map_legend(scene, areas, &view);
    let rows = map::legend_rows(&legend, MAP - 28.0).len().max(1);
    let extra = map::LEGEND_ROW * (rows - 1) as f64;
    let mut svg = Svg::new(MAP, HEADER + view.size[1] + FOOTER + extra);
    header(&mut svg, scene, &what);
    svg.clipped_group("map", view.at, view.size);
    if let Some(a) = areas {
        map::draw_areas(&mut svg, &view, scene, a);
    }
    let no_roads = std::collections::BTreeMap::new();
    map::draw_lanes_by_road(&mut svg, &view, scene, &|_| None, 1.6, areas.map_or(&no_roads, |a| &a.lane_roads));
    match areas {
        Some(a) => map::draw_agents_over(&mut svg, &view, scene, agent, &mut |svg| markings::draw_controls(svg, &view, scene, a)),
        None => map::draw_agents(&mut svg, &view, scene, agent),
    }
    if let Some(a) = areas {
        markings::draw_marked(&mut svg, &view, scene, a);
    }
    svg.end_group();
    map::draw_scale_bar(&mut svg, &view);
    let y = HEADER + view.size[1];
    map::draw_legend(&mut svg, [14.0, y + 22.0], MAP - 28.0, &legend);
    map::draw_time_bar(&mut svg, [14.0, y + 44.0 + extra], 300.0, &scene.time_base, time_bar_span(scene));
    svg.finish()
}

/// Colour of each relation in the legend and on the map.
pub fn relation_color(r: usize) -> &'static str {
    const PRE: [&str; 6] = ["#08306b", "#08519c", "#2171b5", "#4292c6", "#6baed6", "#9ecae1"];
    const SUC: [&str; 6] = ["#00441b", "#006d2c", "#238b45", "#41ab5d", "#74c476", "#a1d99b"];
    match r {
        0..=5 => PRE[r],
        6..=11 => SUC[r - 6],
        12 => "#d81b60",
        13 => "#8e24aa",
        14 => "#ff6f00",
        _ => "#fdd835",
    }
}

/// The 16 relations of vector `j`: each target vector drawn in its relation's colour (widest
/// first, so overlap lies under merge, left / right and the hops), `j` in black, a legend with
/// the count of each list. Elements: `<line class="rel rel-<name>" data-v=…>`.
pub fn relations_picture(scene: &Scene, j: usize, areas: Option<&MapDrawables>) -> String {
    let targets: Vec<Vec<u32>> =
        scene.relations.edges.iter().map(|list| list.iter().filter(|e| e[0] as usize == j).map(|e| e[1]).collect()).collect();
    let mut b = map::EMPTY_BOX;
    for v in std::iter::once(j as u32).chain(targets.iter().flatten().copied()) {
        let (a, c) = scene.vectors[v as usize].endpoints();
        map::grow(&mut b, a);
        map::grow(&mut b, c);
    }
    let view = fitted_view(map::padded(b, 12.0, 40.0), HEADER);
    let mut svg = Svg::new(MAP, HEADER + view.size[1] + FOOTER + 40.0);
    header(
        &mut svg,
        scene,
        &format!("relations of vector {j} (lane {}, #{} in lane)", scene.vectors[j].lane_id, scene.vectors[j].index_in_lane),
    );
    svg.clipped_group("map", view.at, view.size);
    if let Some(a) = areas {
        map::draw_areas(&mut svg, &view, scene, a);
    }
    map::draw_lanes(&mut svg, &view, scene, &|_| Some(map::LANE_FADED.to_string()), 1.4);
    // Widest underneath: overlap, merge, right, left, then hops far to near.
    let order = [15usize, 14, 13, 12, 5, 11, 4, 10, 3, 9, 2, 8, 1, 7, 0, 6];
    for &r in &order {
        let width = match r {
            15 => 14.0,
            14 => 8.0,
            12 | 13 => 6.0,
            _ => 4.0,
        };
        for &v in &targets[r] {
            let (a, c) = scene.vectors[v as usize].endpoints();
            let opacity = if r == 15 { 0.6 } else { 0.9 };
            svg.line(
                view.px(a),
                view.px(c),
                Stroke::solid(relation_color(r), width).opacity(opacity),
                &format!("rel rel-{}", RELATION_NAMES[r]),
                &format!(" data-v=\"{v}\""),
            );
        }
    }
    let (a, c) = scene.vectors[j].endpoints();
    svg.line(view.px(a), view.px(c), Stroke::solid("black", 5.0), "focus", &format!(" data-v=\"{j}\""));
    svg.circle(view.px(c), 4.0, "black", None, "", "");
    svg.end_group();
    map::draw_scale_bar(&mut svg, &view);
    let y = HEADER + view.size[1] + 22.0;
    for (r, name) in RELATION_NAMES.iter().enumerate() {
        let col = r % 6;
        let row = match r {
            0..=5 => 0,
            6..=11 => 1,
            _ => 2,
        };
        let at = [14.0 + 148.0 * col as f64, y + 22.0 * row as f64];
        map::legend_line(&mut svg, at, relation_color(r), 5.0, &format!("{name} ({})", targets[r].len()), &format!("legend legend-{name}"));
    }
    svg.text([14.0 + 148.0 * 4.0, y + 44.0], 11.0, Anchor::Start, "black", "black: the vector (dot at its head)", "");
    svg.text(
        [14.0, y + 70.0],
        10.5,
        Anchor::Start,
        "#444444",
        "pre_k / suc_k: exactly k steps up / downstream; left / right: the neighbour vector; merge, overlap: symmetric (docs/reference.md §3.4)",
        "",
    );
    svg.finish()
}

/// The evidence of one agent's label (docs/reference.md §4): on the map the raw and the
/// cleaned track (frames cleaned away crossed), its lanes and lane-decision positives, the
/// leader; beside it the raw and the robust speed, the lateral shift against its thresholds,
/// and the rule.
pub fn label_picture(
    scene: &Scene,
    i: usize,
    label: &AgentLabel,
    cfg: &LabelConfig,
    reasons: &[String],
    stored: Option<&str>,
    areas: Option<&MapDrawables>,
) -> String {
    const SIDE: f64 = 520.0;
    let column = SideColumn { x0: MAP + 60.0, w: SIDE - 80.0 };
    let driven = runs::of(scene, &label.measured, cfg);
    // The text under the charts, wrapped to the picture's width; the picture grows to hold it.
    let text = label_text(label, &driven, reasons, stored, MAP + SIDE - TEXT_X(column) - 14.0);
    let bottom = TEXT_TOP + TEXT_LEADING * text.len() as f64 + 14.0;
    let mut svg = Svg::new(MAP + SIDE, (HEADER + MAP + FOOTER).max(bottom));
    header(
        &mut svg,
        scene,
        &format!(
            "agent #{i} ({}) → {} {} ({}){}",
            label.track_id,
            label.maneuver.letter(),
            label.maneuver.name(),
            label.rule.name(),
            if label.parked() { ", parked" } else { "" }
        ),
    );
    let raw = map::track(&scene.agents[i]);
    let (cleaned, _) =
        kinematics::clean(&kinematics::Trajectory::of(&scene.agents[i], scene), &kinematics::CleanRule::of(cfg, &scene.time_base));
    label_map_panel(&mut svg, scene, i, label, &driven, (&raw, &cleaned), areas);
    label_map_legend(&mut svg, cfg, &scene.time_base, time_bar_span(scene));
    let t: Vec<f64> = (0..scene.time_base.steps_total()).map(|f| seconds(scene, f)).collect();
    speed_chart(&mut svg, column, &t, &raw, &label.measured, cfg);
    lateral_shift_chart(&mut svg, column, &t, scene.time_base.history_steps, &label.measured, cfg);
    let mut ty = TEXT_TOP;
    for l in &text {
        svg.text([TEXT_X(column) + l.dx, ty], TEXT_SIZE, Anchor::Start, l.color, &l.text, l.class);
        ty += TEXT_LEADING;
    }
    svg.finish()
}

/// The text under a label picture's charts: its top, size and leading, px.
const TEXT_TOP: f64 = HEADER + 610.0;
const TEXT_SIZE: f64 = 10.5;
const TEXT_LEADING: f64 = 15.0;

/// The left edge of the text under a label picture's charts.
#[allow(non_snake_case)]
fn TEXT_X(column: SideColumn) -> f64 {
    column.x0 - 40.0
}

/// Where the charts of a label picture lie: their left edge and width.
#[derive(Clone, Copy)]
struct SideColumn {
    x0: f64,
    w: f64,
}

/// The map panel of a label picture: the lanes (the stretch of each lane the agent drives
/// under a wide blue band, lane-decision positives green, the rest faded), the other agents as
/// grey dots, the leader's track and gap, the raw and the cleaned track, the agent; under it
/// the scale bar ([`label_map_legend`] draws the legend).
fn label_map_panel(
    svg: &mut Svg,
    scene: &Scene,
    i: usize,
    label: &AgentLabel,
    driven: &runs::DrivenLanes,
    (raw, cleaned): (&[Option<[f64; 2]>], &kinematics::Trajectory),
    areas: Option<&MapDrawables>,
) {
    let m = &label.measured;
    let (hist, steps) = (scene.time_base.history_steps, scene.time_base.steps_total());
    let leader = m.leader.as_ref().and_then(|(id, gap)| leader_of(scene, id).map(|(l, name)| (l, name, *gap)));
    let mut b = map::agents_box(scene, std::iter::once(i));
    if let Some((l, ..)) = &leader {
        for p in map::track(l).into_iter().flatten() {
            map::grow(&mut b, p);
        }
    }
    let view = map_view(map::padded(b, 18.0, 40.0), HEADER);
    let on_path = driven_vectors(driven);
    let positive: std::collections::BTreeSet<u32> = label.lane_positive.iter().copied().collect();
    svg.clipped_group("map", view.at, view.size);
    if let Some(a) = areas {
        map::draw_areas(svg, &view, scene, a);
    }
    for &v in &on_path {
        if let Some(x) = scene.vectors.get(v as usize) {
            let (a, c) = x.endpoints();
            let extra = format!(" data-v=\"{v}\" data-lane=\"{}\"", x.lane_id);
            svg.line(view.px(a), view.px(c), Stroke::solid(DRIVEN, 8.0).opacity(0.45), "driven-lane", &extra);
        }
    }
    map::draw_lanes(
        svg,
        &view,
        scene,
        &|v| {
            if positive.contains(&(v as u32)) {
                Some("#1a9850".into())
            } else if on_path.contains(&(v as u32)) {
                Some(DRIVEN.into())
            } else {
                Some(map::LANE_FADED.into())
            }
        },
        2.0,
    );
    let leader_id = leader.as_ref().map(|l| l.0.track_id.as_str());
    for (j, a) in scene.agents.iter().enumerate() {
        if j != i && Some(a.track_id.as_str()) != leader_id {
            let p = view.px([a.position[0] as f64, a.position[1] as f64]);
            svg.circle(p, 3.0, "#bbbbbb", None, "agent", &format!(" data-agent=\"{j}\""));
        }
    }
    if let Some((l, (name, attr), gap)) = &leader {
        let track = map::track(l);
        map::draw_track(svg, &view, &track, hist, 2.0);
        // At t = 0, or where a track first seen after t = 0 is first seen.
        if let Some(q) = track[hist - 1..].iter().flatten().next() {
            let p = view.px(*q);
            svg.circle(p, 5.0, "#762a83", None, "agent leader", attr);
            // To the marker's left where the text would run past the map's right edge.
            let text = format!("{name}, mean gap {gap:.1} m");
            let right = view.at[0] + view.size[0];
            let (x, anchor) = if p[0] + 7.0 + super::svg::text_width(&text, 12.0) > right {
                (p[0] - 7.0, Anchor::End)
            } else {
                (p[0] + 7.0, Anchor::Start)
            };
            svg.text([x, p[1] - 7.0], 12.0, anchor, "#762a83", &text, "");
        }
    }
    draw_raw_and_cleaned_track(svg, &view, raw, cleaned, hist, steps);
    map::agent_marker(svg, &view, scene, i, 5.5);
    svg.end_group();
    map::draw_scale_bar(svg, &view);
}

/// The agent or future track a label's leader `id` names, with how a picture names it ("leader
/// #j" for agent j, "leader …100948 (seen after t = 0)" for a track first seen then: the id's
/// last group, leading zeros dropped) and its marker's attribute.
fn leader_of<'a>(scene: &'a Scene, id: &str) -> Option<(std::borrow::Cow<'a, Agent>, (String, String))> {
    if let Some(j) = scene.agents.iter().position(|a| a.track_id == id) {
        return Some((std::borrow::Cow::Borrowed(&scene.agents[j]), (format!("leader #{j}"), format!(" data-agent=\"{j}\""))));
    }
    let t = scene.future_tracks.iter().find(|t| t.track_id == id)?;
    let tail = id.rsplit('-').next().unwrap_or(id).trim_start_matches('0');
    let short = if tail.len() < id.len() && !tail.is_empty() { format!("…{tail}") } else { id.to_string() };
    let attr = format!(" data-track=\"{}\"", super::svg::escape(id));
    Some((std::borrow::Cow::Owned(t.as_agent(&scene.time_base)), (format!("leader {short} (seen after t = 0)"), attr)))
}

/// The colour of the lanes an agent drives on a label picture.
const DRIVEN: &str = "#2c7bb6";

/// The vectors of the stretch of each lane the agent drives: on each lane of `driven`'s runs,
/// from the first to the last vector it is matched to there (a lane's vectors lie in order).
fn driven_vectors(driven: &runs::DrivenLanes) -> std::collections::BTreeSet<u32> {
    let mut span: std::collections::BTreeMap<i64, (u32, u32)> = std::collections::BTreeMap::new();
    for r in &driven.driven {
        for &v in &r.vectors {
            let e = span.entry(r.lane).or_insert((v, v));
            *e = (e.0.min(v), e.1.max(v));
        }
    }
    span.values().flat_map(|&(a, b)| a..=b).collect()
}

/// The agent's raw positions as grey dots (a red cross on each frame cleaned away), then its
/// cleaned track coloured by time (`hist` of the time base's `steps` are history).
fn draw_raw_and_cleaned_track(
    svg: &mut Svg,
    view: &View,
    raw: &[Option<[f64; 2]>],
    cleaned: &kinematics::Trajectory,
    hist: usize,
    steps: usize,
) {
    for (f, p) in raw.iter().enumerate() {
        if let Some(p) = *p {
            svg.circle(view.px(p), 2.2, "#888888", None, "raw", "");
            if !cleaned.valid[f] {
                let q = view.px(p);
                svg.line(
                    [q[0] - 5.0, q[1] - 5.0],
                    [q[0] + 5.0, q[1] + 5.0],
                    Stroke::solid("#e41a1c", 2.0),
                    "cleaned",
                    &format!(" data-frame=\"{f}\""),
                );
                svg.line([q[0] - 5.0, q[1] + 5.0], [q[0] + 5.0, q[1] - 5.0], Stroke::solid("#e41a1c", 2.0), "", "");
            }
        }
    }
    let kept: Vec<Option<[f64; 2]>> = (0..steps).map(|f| cleaned.valid[f].then_some(cleaned.pos[f])).collect();
    map::draw_track(svg, view, &kept, hist, 3.0);
}

/// The legend under a label picture's map (the lanes driven, the positives and what makes
/// one, raw positions, frames cleaned away) and the time bar.
fn label_map_legend(svg: &mut Svg, cfg: &LabelConfig, time_base: &TimeBase, time_span: [f64; 2]) {
    let y = HEADER + MAP;
    let x = map::legend_stroke(svg, [14.0, y + 22.0], Stroke::solid(DRIVEN, 6.0).opacity(0.45), "lanes driven (t = 0 → future)", "");
    let positives = format!(
        "lane-decision positives (the label: aligned within {} m for {} s, turning arcs included)",
        cfg.lane_decision_distance, cfg.lane_decision_hold
    );
    map::legend_line(svg, [x, y + 22.0], "#1a9850", 3.0, &positives, "");
    // The second row beside the time bar: the legend stays under the map, clear of the text
    // column, which may reach this low.
    let x = map::legend_dot(svg, [340.0, y + 48.0], "#888888", "raw positions");
    svg.line([x, y + 40.0], [x + 10.0, y + 50.0], Stroke::solid("#e41a1c", 2.0), "", "");
    svg.text([x + 15.0, y + 48.0], 11.0, Anchor::Start, "black", "cleaned away", "");
    map::draw_time_bar(svg, [14.0, y + 46.0], 300.0, time_base, time_span);
}

/// The speed chart of a label picture: the raw step speed and the robust speed over time `t`
/// (seconds of each step), against the stop and still thresholds.
fn speed_chart(svg: &mut Svg, column: SideColumn, t: &[f64], raw: &[Option<[f64; 2]>], m: &Measurements, cfg: &LabelConfig) {
    let SideColumn { x0, w } = column;
    let steps = t.len();
    let raw_speed: Vec<(f64, Option<f64>)> = (0..steps)
        .map(|f| {
            let prev = (0..f).rev().find(|&g| raw[g].is_some());
            let s = match (raw[f], prev.and_then(|g| raw[g].map(|p| (g, p)))) {
                (Some(p), Some((g, q))) if t[f] > t[g] => Some(crate::util::geometry::dist(p, q) / (t[f] - t[g])),
                _ => None,
            };
            (t[f], s)
        })
        .collect();
    let robust: Vec<(f64, Option<f64>)> =
        (0..steps).map(|f| (t[f], m.speeds.get(f).map(|&s| s as f64).filter(|s| s.is_finite()))).collect();
    let top = robust
        .iter()
        .chain(&raw_speed)
        .filter_map(|p| p.1)
        .fold(2.0 * cfg.stop_speed, f64::max)
        .min(3.0 * robust.iter().filter_map(|p| p.1).fold(1.0, f64::max));
    let speed = Chart::new(
        svg,
        [x0, HEADER + 30.0],
        [w, 250.0],
        [t[0], t[steps - 1]],
        [0.0, top],
        ChartText { title: "speed", x_label: "time from t = 0, s", y_label: "m/s" },
    );
    speed.vertical(svg, 0.0, "#999999");
    speed.series(svg, &raw_speed, Stroke::solid("#aaaaaa", 1.2), "raw-speed");
    speed.series(svg, &robust, Stroke::solid("#2166ac", 2.2), "robust-speed");
    if cfg.stop_speed == cfg.still_speed {
        speed.threshold(svg, cfg.stop_speed, "#b2182b", &format!("stop = still {:.1}", cfg.stop_speed));
    } else {
        speed.threshold(svg, cfg.stop_speed, "#b2182b", &format!("stop {:.1}", cfg.stop_speed));
        speed.threshold(svg, cfg.still_speed, "#ef8a62", &format!("still {:.1}", cfg.still_speed));
    }
    svg.text([x0 + 4.0, HEADER + 46.0], 10.0, Anchor::Start, "#2166ac", "robust (1 s fit)", "");
    svg.text([x0 + 4.0, HEADER + 58.0], 10.0, Anchor::Start, "#888888", "raw step speed", "");
}

/// The lateral-shift chart of a label picture: the future's shift from the t = 0 lane path
/// (`t`: seconds of each step; `hist`: steps of history), against the lane-change and nudge
/// thresholds, or a note where it was not measured.
fn lateral_shift_chart(svg: &mut Svg, column: SideColumn, t: &[f64], hist: usize, m: &Measurements, cfg: &LabelConfig) {
    let SideColumn { x0, w } = column;
    let steps = t.len();
    let shifts: Vec<(f64, Option<f64>)> =
        (hist..steps).map(|f| (t[f], m.lateral_shifts.get(f).map(|&s| s as f64).filter(|s| s.is_finite()))).collect();
    let top = shifts.iter().filter_map(|p| p.1).fold(cfg.lane_change_offset * 1.3, f64::max);
    let lat = Chart::new(
        svg,
        [x0, HEADER + 340.0],
        [w, 200.0],
        [0.0, t[steps - 1]],
        [0.0, top],
        ChartText { title: "lateral shift from the t = 0 lane path", x_label: "time from t = 0, s", y_label: "m" },
    );
    lat.series(svg, &shifts, Stroke::solid("#5e3c99", 2.0), "lateral-shift");
    lat.threshold(svg, cfg.lane_change_offset, "#b2182b", &format!("lane change {:.1}", cfg.lane_change_offset));
    lat.threshold(svg, cfg.nudge_offset, "#ef8a62", &format!("nudge {:.1}", cfg.nudge_offset));
    if shifts.iter().all(|p| p.1.is_none()) {
        let why = match m.lateral_unmeasured {
            Some(r) => format!("not measured: {}", r.describe(cfg)),
            None => "not measured".to_string(),
        };
        svg.wrapped_text([x0 + w / 2.0, HEADER + 466.0], 11.0, 14.0, w - 20.0, Anchor::Middle, "#666666", &why, "lateral-unmeasured");
    }
}

/// One line of text under a label picture's charts: its indent, px, text, colour and class.
struct TextLine {
    dx: f64,
    text: String,
    color: &'static str,
    class: &'static str,
}

/// How far a wrapped line's continuation is indented, px.
const CONTINUED: f64 = 14.0;

/// The text of a label picture, under its charts, as lines ([`TextLine`]), each wrapped to
/// `width` px: the class and the rule, what cleaning kept, the speeds, the lanes driven (with
/// their time spans; brief flickers of the nearest lane apart), the leader share, then the
/// `reasons` and the `stored` label where given.
fn label_text(label: &AgentLabel, driven: &runs::DrivenLanes, reasons: &[String], stored: Option<&str>, width: f64) -> Vec<TextLine> {
    let m = &label.measured;
    let mut lines = vec![
        format!(
            "class {} ({}) by rule `{}`; trajectory type {}",
            label.maneuver.letter(),
            label.maneuver.name(),
            label.rule.name(),
            label.measured.trajectory_type.map_or("n/a", |t| t.name())
        ),
        format!(
            "kept {} history + {} future frames; cleaned {} repeated, {} jumps",
            m.valid_history, m.valid_future, m.cleaned_repeated, m.cleaned_jumps
        ),
        format!(
            "robust v0 {} m/s, min future {} m/s, longest stop {} s",
            measured(m.speed_t0, 2),
            measured(m.min_future_speed, 2),
            measured(m.stop_duration, 1)
        ),
        format!("lanes driven: {}", driven.describe_driven()),
    ];
    if let Some(b) = driven.describe_brief() {
        lines.push(format!("brief nearest-lane flickers, not driven: {b}"));
    }
    lines.push(format!("leader share {:.2}; {} lane-decision positives", m.follow_share, label.lane_positive.len()));
    let mut out: Vec<TextLine> = Vec::new();
    let mut push = |text: &str, color: &'static str, class: &'static str| {
        // SVG drops leading spaces (a reason's column indent): wrapped lines are indented instead.
        for (k, w) in wrap(text.trim(), TEXT_SIZE, width - CONTINUED).into_iter().enumerate() {
            out.push(TextLine { dx: if k == 0 { 0.0 } else { CONTINUED }, text: w, color, class });
        }
    };
    for l in lines.iter().chain(reasons) {
        push(l, "black", "reason");
    }
    if let Some(s) = stored {
        push(s, "#b2182b", "stored");
    }
    out
}

/// The colour of a miss box whose horizon some mode matches.
pub const MISS_HIT: &str = "#1a9850";
/// The colour of a miss box that no mode matches.
pub const MISS_MISS: &str = "#b2182b";

/// The motion-forecasting challenge's miss test of the shown agent (docs/reference.md §7.5),
/// worked out by the caller with the metrics' own functions and given here as plain geometry
/// in the scene frame.
#[derive(Debug, Clone, PartialEq)]
pub struct MissTest {
    /// The agent's trajectory-type bucket (None: it cannot be classified).
    pub trajectory_type: Option<TrajectoryType>,
    /// The agent's speed at t = 0, m/s, and the factor it scales the thresholds by.
    pub speed: f64,
    pub scale: f64,
    /// How many of the most probable modes the test reads (K).
    pub k: usize,
    /// One box per measured horizon, nearest first.
    pub boxes: Vec<MissBox>,
    /// The labels of the horizons not measured (no truth there).
    pub unmeasured: Vec<String>,
}

/// One horizon of a [`MissTest`]: the rectangle within which a mode's point matches.
#[derive(Debug, Clone, PartialEq)]
pub struct MissBox {
    /// "3 s", "5 s", "8 s".
    pub label: String,
    /// The measurement (prediction) step, 0-based.
    pub step: usize,
    /// The true position at that step (the box's centre), m.
    pub centre: [f64; 2],
    /// The true heading there, rad (the box's long axis).
    pub heading: f64,
    /// Half-extents (longitudinal, lateral), m: the scaled thresholds.
    pub half: [f64; 2],
    /// The point of each mode the test reads at that step: (mode, point), in its order.
    pub points: Vec<(usize, [f64; 2])>,
    /// The modes that match, in the test's order.
    pub hits: Vec<usize>,
}

impl MissBox {
    /// The four corners, counter-clockwise from front-left, m.
    pub fn corners(&self) -> [[f64; 2]; 4] {
        let (sin, cos) = self.heading.sin_cos();
        let [lon, lat] = self.half;
        [[lon, lat], [-lon, lat], [-lon, -lat], [lon, -lat]]
            .map(|[a, b]| [self.centre[0] + a * cos - b * sin, self.centre[1] + a * sin + b * cos])
    }

    /// What the test found: "hit by mode 2", "hit by modes 0, 3" or "miss".
    pub fn verdict(&self) -> String {
        let modes: Vec<String> = self.hits.iter().map(|k| k.to_string()).collect();
        match modes.len() {
            0 => "miss".to_string(),
            1 => format!("hit by mode {}", modes[0]),
            _ => format!("hit by modes {}", modes.join(", ")),
        }
    }
}

/// A model's outputs for agent `i` (paper Figures 3–5): its K trajectories with their
/// probabilities, the maneuver probabilities against the label, the lane probabilities as a
/// heat map over the vectors; with `miss` (scenes of the challenge's time base) the miss
/// boxes at its horizons, each mode's point there, and the agent's trajectory type.
#[allow(clippy::too_many_arguments)]
pub fn model_picture(
    scene: &Scene,
    i: usize,
    model: &str,
    pred: &Prediction,
    label: Option<&AgentLabel>,
    score: Option<(f64, f64)>,
    miss: Option<&MissTest>,
    areas: Option<&MapDrawables>,
) -> String {
    const SIDE: f64 = 340.0;
    let mut svg = Svg::new(MAP + SIDE, HEADER + MAP + FOOTER);
    header(&mut svg, scene, &format!("{model} on agent #{i} ({})", scene.agents[i].track_id));
    let probs = pred.probabilities(i);
    let mut order: Vec<usize> = (0..pred.num_modes).collect();
    order.sort_by(|&a, &b| probs[b].total_cmp(&probs[a]).then(a.cmp(&b)));
    model_map_panel(&mut svg, scene, i, pred, &order, miss, areas);
    let x0 = MAP + 30.0;
    maneuver_bars(&mut svg, x0, pred.maneuver(i), label.map(|l| l.maneuver));
    let ty = mode_list(&mut svg, x0, pred, i, score, &order);
    if let Some(m) = miss {
        let y = miss_text(&mut svg, x0, ty + 14.0, m) + 26.0;
        let bottom = HEADER + MAP - 8.0;
        if bottom - y >= 150.0 {
            miss_zoom(&mut svg, scene, i, pred, &order, m, [x0 - 10.0, y], [SIDE - 30.0, bottom - y]);
        }
    }
    svg.finish()
}

/// The colour of mode `k` in a picture whose modes are drawn in `order`.
fn mode_color(order: &[usize], k: usize) -> &'static str {
    MODES[order.iter().position(|&m| m == k).unwrap_or(0) % MODES.len()]
}

/// The miss boxes on a model picture's map: each box edged in its verdict's colour, faintly
/// filled; the true point at its step (black) and each mode's point there (its colour, edged
/// black); over them each box's label on a white patch beside the box's side away from the
/// modes' points (clear of the true track, which runs along the box).
/// Its elements carry their classes where `tagged` (the main map), none in the zoom.
fn draw_miss_boxes(svg: &mut Svg, view: &View, order: &[usize], miss: &MissTest, tagged: bool) {
    let class = |name: &'static str| if tagged { name } else { "" };
    for b in &miss.boxes {
        let color = if b.hits.is_empty() { MISS_MISS } else { MISS_HIT };
        let corners = b.corners().map(|c| view.px(c));
        svg.polygon(
            &corners,
            color,
            Some(Stroke::solid(color, 2.0)),
            class("miss-box"),
            &format!(
                " fill-opacity=\"0.12\" data-t=\"{}\" data-step=\"{}\" data-hit=\"{}\" data-cx=\"{:.4}\" data-cy=\"{:.4}\" data-heading=\"{:.5}\" data-half-lon=\"{:.4}\" data-half-lat=\"{:.4}\" data-hits=\"{}\"",
                b.label,
                b.step,
                !b.hits.is_empty(),
                b.centre[0],
                b.centre[1],
                b.heading,
                b.half[0],
                b.half[1],
                b.hits.iter().map(|k| k.to_string()).collect::<Vec<_>>().join(" ")
            ),
        );
    }
    for b in &miss.boxes {
        for &(k, p) in b.points.iter().rev() {
            if p[0].is_finite() && p[1].is_finite() {
                let extra = format!(" data-k=\"{k}\" data-step=\"{}\"", b.step);
                svg.circle(view.px(p), 3.2, mode_color(order, k), Some(Stroke::solid("black", 0.8)), class("miss-point"), &extra);
            }
        }
        svg.circle(
            view.px(b.centre),
            3.6,
            "black",
            Some(Stroke::solid("white", 1.2)),
            class("miss-truth"),
            &format!(" data-step=\"{}\"", b.step),
        );
    }
    let mut placed: Vec<[f64; 2]> = Vec::new();
    for b in &miss.boxes {
        let color = if b.hits.is_empty() { MISS_MISS } else { MISS_HIT };
        // The lateral side away from the modes' mean point (the right side when they are on
        // the line): its middle, pushed out by the label's half size along the side's normal.
        let (sin, cos) = b.heading.sin_cos();
        let finite: Vec<[f64; 2]> = b.points.iter().map(|p| p.1).filter(|p| p[0].is_finite() && p[1].is_finite()).collect();
        let mean_lateral =
            finite.iter().map(|p| -(p[0] - b.centre[0]) * sin + (p[1] - b.centre[1]) * cos).sum::<f64>() / finite.len().max(1) as f64;
        let side = if mean_lateral > 0.0 { -1.0 } else { 1.0 };
        let mid = view.px([b.centre[0] - side * b.half[1] * sin, b.centre[1] + side * b.half[1] * cos]);
        let centre = view.px(b.centre);
        let (nx, ny) = (mid[0] - centre[0], mid[1] - centre[1]);
        let len = nx.hypot(ny).max(1e-9);
        let (nx, ny) = (nx / len, ny / len);
        let (w, h) = (24.0, 15.0);
        // Out along the normal until clear of the labels placed before (concentric boxes of a
        // slow agent put theirs side by side).
        let mut out = 5.0 + w / 2.0 * nx.abs() + h / 2.0 * ny.abs();
        let mut at = [mid[0] + nx * out, mid[1] + ny * out];
        while placed.iter().any(|q: &[f64; 2]| (q[0] - at[0]).abs() < w + 2.0 && (q[1] - at[1]).abs() < h + 2.0) {
            out += 4.0;
            at = [mid[0] + nx * out, mid[1] + ny * out];
        }
        placed.push(at);
        svg.rect([at[0] - w / 2.0, at[1] - h / 2.0], [w, h], "white", Some(Stroke::solid(color, 1.0)), "", " fill-opacity=\"0.85\"");
        svg.text([at[0], at[1] + 4.0], 11.0, Anchor::Middle, color, &b.label, class("miss-box-label"));
    }
}

/// A zoom on the miss boxes at `at` (`size`), in the side column: the true future (dashed),
/// the modes (`order`: most probable first), the boxes with their points and labels, a scale
/// bar, fitted to the boxes; the main map may draw a 3 s box a few pixels wide.
#[allow(clippy::too_many_arguments)]
fn miss_zoom(svg: &mut Svg, scene: &Scene, i: usize, pred: &Prediction, order: &[usize], miss: &MissTest, at: [f64; 2], size: [f64; 2]) {
    if miss.boxes.is_empty() {
        return;
    }
    let mut b = map::EMPTY_BOX;
    for bx in &miss.boxes {
        for c in bx.corners() {
            map::grow(&mut b, c);
        }
    }
    // The boxes fill it (modes far off are clipped: the verdicts say they miss).
    let view = View::fit(map::padded(b, 3.0, 10.0), at, size);
    svg.text([at[0], at[1] - 6.0], 11.0, Anchor::Start, "black", "zoom on the miss boxes", "");
    svg.rect(at, size, "white", Some(Stroke::solid("#999999", 1.0)), "miss-zoom", "");
    svg.clipped_group("", at, size);
    let t0 = scene.time_base.t0();
    let fut: Vec<[f64; 2]> = map::track(&scene.agents[i])[t0..].iter().filter_map(|&p| p).map(|p| view.px(p)).collect();
    svg.polyline(&fut, Stroke::dashed("black", 1.5, "5 3"), "", "");
    for (rank, &k) in order.iter().enumerate().rev() {
        let mut pts = vec![view.px([scene.agents[i].position[0] as f64, scene.agents[i].position[1] as f64])];
        pts.extend(pred.trajectory(i, k).filter(|p| p[0].is_finite() && p[1].is_finite()).map(|p| view.px([p[0] as f64, p[1] as f64])));
        svg.polyline(&pts, Stroke::solid(MODES[rank % MODES.len()], 1.5).opacity(0.8), "", "");
    }
    draw_miss_boxes(svg, &view, order, miss, false);
    svg.end_group();
    map::draw_scale_bar(svg, &view);
}

/// The miss test in words, under the mode list at (`x0`, `y`): the trajectory type, the
/// speed scaling, then each horizon's box size and verdict in its colour. Returns the y under
/// it.
fn miss_text(svg: &mut Svg, x0: f64, y: f64, miss: &MissTest) -> f64 {
    svg.text([x0, y], 12.0, Anchor::Start, "black", &format!("challenge miss test (first K = {} modes)", miss.k), "chart-title");
    let kind = match miss.trajectory_type {
        Some(TrajectoryType::RightUTurn) => "right_u_turn (mAP: right_turn)".to_string(),
        Some(t) => t.name().to_string(),
        None => "n/a".to_string(),
    };
    svg.text([x0, y + 18.0], 11.0, Anchor::Start, "black", &format!("trajectory type: {kind}"), "trajectory-type");
    svg.text(
        [x0, y + 34.0],
        10.5,
        Anchor::Start,
        "#333333",
        &format!("speed at t = 0 {:.1} m/s: thresholds × {:.2}", miss.speed, miss.scale),
        "miss-scale",
    );
    let mut ty = y + 52.0;
    for b in &miss.boxes {
        let color = if b.hits.is_empty() { MISS_MISS } else { MISS_HIT };
        svg.text([x0, ty], 10.5, Anchor::Start, color, &format!("{}: {}", b.label, b.verdict()), "miss-verdict");
        let size = format!("box ±{:.2} m along × ±{:.2} m across", b.half[0], b.half[1]);
        svg.text([x0 + 24.0, ty + 13.0], 10.0, Anchor::Start, "#555555", &size, "miss-box-size");
        ty += 30.0;
    }
    for l in &miss.unmeasured {
        svg.text([x0, ty], 10.5, Anchor::Start, "#666666", &format!("{l}: not measured (no truth there)"), "miss-verdict");
        ty += 15.0;
    }
    svg.text([x0, ty + 4.0], 10.0, Anchor::Start, "#666666", "boxes: true position ± thresholds, true heading", "");
    svg.text([x0, ty + 17.0], 10.0, Anchor::Start, "#666666", "dots: each mode at 3 / 5 / 8 s; black: the truth", "");
    ty + 17.0
}

/// The colours of a model's modes, most probable first.
const MODES: [&str; 10] = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d", "#666666", "#1f78b4", "#b15928"];

/// The map panel of a model picture: the lanes as a heat map of the lane probabilities (where
/// the model gives them), the agent's history and ground truth, its modes (`order`: most
/// probable first, drawn last) with their probabilities, the agent; under it the scale bar
/// and the legend.
fn model_map_panel(
    svg: &mut Svg,
    scene: &Scene,
    i: usize,
    pred: &Prediction,
    order: &[usize],
    miss: Option<&MissTest>,
    areas: Option<&MapDrawables>,
) {
    let probs = pred.probabilities(i);
    let mut b = map::agents_box(scene, std::iter::once(i));
    for k in 0..pred.num_modes {
        for p in pred.trajectory(i, k) {
            if p[0].is_finite() && p[1].is_finite() {
                map::grow(&mut b, [p[0] as f64, p[1] as f64]);
            }
        }
    }
    let view = map_view(map::padded(b, 15.0, 40.0), HEADER);
    let lane = pred.lane(i);
    svg.clipped_group("map", view.at, view.size);
    if let Some(a) = areas {
        map::draw_areas(svg, &view, scene, a);
    }
    map::draw_lanes(
        svg,
        &view,
        scene,
        &|v| match lane {
            Some(l) if l[v] >= 0.05 => Some(map::heat(l[v] as f64)),
            _ => Some(map::LANE_FADED.into()),
        },
        if lane.is_some() { 3.0 } else { 1.6 },
    );
    let truth = map::track(&scene.agents[i]);
    let t0 = scene.time_base.t0();
    let hist: Vec<[f64; 2]> = truth[..=t0].iter().filter_map(|&p| p).map(|p| view.px(p)).collect();
    let fut: Vec<[f64; 2]> = truth[t0..].iter().filter_map(|&p| p).map(|p| view.px(p)).collect();
    svg.polyline(&hist, Stroke::solid("black", 3.0), "history", "");
    svg.polyline(&fut, Stroke::dashed("black", 3.0, "6 3"), "ground-truth", "");
    for (rank, &k) in order.iter().enumerate().rev() {
        let c = MODES[rank % MODES.len()];
        let mut pts = vec![view.px([scene.agents[i].position[0] as f64, scene.agents[i].position[1] as f64])];
        pts.extend(pred.trajectory(i, k).filter(|p| p[0].is_finite() && p[1].is_finite()).map(|p| view.px([p[0] as f64, p[1] as f64])));
        svg.polyline(
            &pts,
            Stroke::solid(c, if rank == 0 { 3.0 } else { 2.0 }),
            "mode",
            &format!(" data-k=\"{k}\" data-p=\"{:.4}\"", probs[k]),
        );
        if let Some(&end) = pts.last() {
            svg.circle(end, 4.0, c, None, "", "");
            svg.text([end[0] + 6.0, end[1] + 4.0], 11.0, Anchor::Start, c, &format!("{:.2}", probs[k]), "mode-p");
        }
    }
    if let Some(m) = miss {
        draw_miss_boxes(svg, &view, order, m, true);
    }
    map::agent_marker(svg, &view, scene, i, 5.5);
    svg.end_group();
    map::draw_scale_bar(svg, &view);
    model_map_legend(svg, lane.is_some(), miss.is_some());
}

/// The legend under a model picture's map: history, ground truth and modes, then the scale of
/// the lane heat map (`with_lanes`) or a note that the model makes no lane decisions; with
/// `with_miss` the miss boxes' colours.
fn model_map_legend(svg: &mut Svg, with_lanes: bool, with_miss: bool) {
    let y = HEADER + MAP;
    let mut x = map::legend_line(svg, [14.0, y + 22.0], "black", 3.0, "history", "");
    svg.line([x, y + 18.0], [x + 22.0, y + 18.0], Stroke::dashed("black", 3.0, "6 3"), "", "");
    svg.text([x + 27.0, y + 22.0], 11.0, Anchor::Start, "black", "ground truth", "");
    x += 120.0;
    x = map::legend_line(svg, [x, y + 22.0], MODES[0], 3.0, "modes, most probable first (number: probability)", "");
    if with_miss {
        x += 16.0;
        for (c, what) in [(MISS_HIT, "hit"), (MISS_MISS, "miss")] {
            svg.rect([x, y + 12.0], [16.0, 11.0], c, Some(Stroke::solid(c, 1.5)), "", " fill-opacity=\"0.12\"");
            svg.text([x + 21.0, y + 22.0], 11.0, Anchor::Start, c, what, "");
            x += 30.0 + 7.0 * what.len() as f64;
        }
        svg.text([x, y + 22.0], 11.0, Anchor::Start, "black", "challenge miss boxes (verdicts on the right)", "legend legend-miss-box");
    }
    if with_lanes {
        for k in 0..40 {
            svg.rect([14.0 + 6.0 * k as f64, y + 40.0], [6.5, 9.0], &map::heat(k as f64 / 39.0), None, "", "");
        }
        svg.text([14.0, y + 63.0], 10.0, Anchor::Start, "black", "0", "");
        svg.text([254.0, y + 63.0], 10.0, Anchor::End, "black", "1", "");
        svg.text([270.0, y + 49.0], 11.0, Anchor::Start, "black", "lane probability (grey: below 0.05; positive at ≥ 0.5)", "");
    } else {
        svg.text([14.0, y + 49.0], 11.0, Anchor::Start, "#666666", "this model makes no lane decisions", "");
    }
}

/// The maneuver bars of a model picture, at `x0`: the six maneuver probabilities `mp` (the
/// most probable dark), the label's class `truth_class` framed red; or a note that the model
/// makes no maneuver decisions.
fn maneuver_bars(svg: &mut Svg, x0: f64, mp: Option<&[f32]>, truth_class: Option<Maneuver>) {
    svg.text([x0, HEADER + 30.0], 12.0, Anchor::Start, "black", "maneuver probabilities", "chart-title");
    match mp {
        Some(mp) => {
            let best = (0..6).max_by(|&a, &b| mp[a].total_cmp(&mp[b]).then(b.cmp(&a))).unwrap_or(0);
            for (c, letter) in Maneuver::LETTERS.iter().enumerate() {
                let yy = HEADER + 50.0 + 34.0 * c as f64;
                let w = 220.0 * (mp[c] as f64).clamp(0.0, 1.0);
                let is_true = truth_class.is_some_and(|t| t.letter() == *letter);
                svg.rect([x0 + 30.0, yy], [220.0, 22.0], "#f2f2f2", None, "", "");
                svg.rect(
                    [x0 + 30.0, yy],
                    [w, 22.0],
                    if c == best { "#2166ac" } else { "#92c5de" },
                    None,
                    "maneuver-bar",
                    &format!(" data-class=\"{letter}\" data-p=\"{:.4}\"", mp[c]),
                );
                if is_true {
                    svg.rect(
                        [x0 + 30.0, yy],
                        [220.0, 22.0],
                        "none",
                        Some(Stroke::solid("#b2182b", 2.5)),
                        "label",
                        &format!(" data-class=\"{letter}\""),
                    );
                }
                svg.text([x0 + 22.0, yy + 16.0], 13.0, Anchor::End, "black", letter, "");
                svg.text([x0 + 256.0, yy + 16.0], 11.0, Anchor::Start, "black", &format!("{:.2}", mp[c]), "");
            }
            let note = match truth_class {
                Some(t) => format!("red frame: the label ({} {})", t.letter(), t.name()),
                None => "no label given (--labels)".into(),
            };
            svg.text([x0, HEADER + 270.0], 11.0, Anchor::Start, "#b2182b", &note, "");
        }
        None => svg.text([x0, HEADER + 60.0], 11.0, Anchor::Start, "#666666", "this model makes no maneuver decisions", ""),
    }
}

/// The list under a model picture's maneuver bars, at `x0`: the minADE and minFDE where
/// scored, then each mode's probability in `order` (most probable first).
/// Returns the y under the list.
fn mode_list(svg: &mut Svg, x0: f64, pred: &Prediction, i: usize, score: Option<(f64, f64)>, order: &[usize]) -> f64 {
    let probs = pred.probabilities(i);
    let mut ty = HEADER + 310.0;
    if let Some((ade, fde)) = score {
        svg.text(
            [x0, ty],
            11.5,
            Anchor::Start,
            "black",
            &format!("minADE {ade:.2} m, minFDE {fde:.2} m (K = {})", pred.num_modes.min(6)),
            "score",
        );
        ty += 18.0;
    }
    for &k in order {
        svg.text([x0, ty], 10.5, Anchor::Start, "#333333", &format!("mode {k}: p = {:.3}", probs[k]), "");
        ty += 15.0;
    }
    ty
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn steps_read_the_scenes_own_timestamps_else_nominal_ticks() {
        let base = TimeBase::new(20, 30, crate::timebase::Tick::ByRank { nominal_seconds: 0.1 });
        // a track with long ticks: 49 steps of 0.1 s and one of 1.36 s make the future 4.26 s
        let mut ts: Vec<f64> = (0..50).map(|k| (k as f64 - 19.0) * 0.1).collect();
        ts[49] = ts[48] + 1.36;
        let span = |ts: &[f64]| [step_seconds(&base, ts, 0), step_seconds(&base, ts, 49)];
        let [start, end] = span(&ts);
        assert!((start + 1.9).abs() < 1e-12 && (end - 4.26).abs() < 1e-12, "{start} {end}");
        // a test split (history only) ends nominally, 30 ticks after t = 0; no timestamps at all:
        // the nominal span both ways
        let mut history = ts[..20].to_vec();
        history[0] = -2.5;
        assert_eq!(span(&history), [-2.5, 30.0 * 0.1]);
        assert_eq!(span(&[]), [-19.0 * 0.1, 30.0 * 0.1]);
    }
}
