//! The eval report's figures: the noise-robustness curves (paper Figure 6) and the maneuver
//! confusion matrix, each as SVG (and PNG through [`super::png`]).

use super::plots::{Chart, ChartText};
use super::svg::{Anchor, Stroke, Svg};

const COLORS: [&str; 8] = ["#1f77b4", "#d62728", "#2ca02c", "#ff7f0e", "#9467bd", "#8c564b", "#e377c2", "#17becf"];
const DASHES: [Option<&str>; 4] = [None, Some("8 4"), Some("2 3"), Some("10 3 2 3")];

/// One point of a noise curve: the level p, the mean over its draws of the K=6 minFDE
/// increment over the clean run and of the increment ratio, and the smallest and largest
/// increment of a single draw.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NoisePoint {
    pub p: f64,
    pub increment: f64,
    pub ratio: f64,
    pub lowest: f64,
    pub highest: f64,
}

/// The width of a panel of the noise figure.
const PW: f64 = 400.0;
/// The height of a panel of the noise figure.
const PH: f64 = 260.0;

/// Figure 6: the K=6 minFDE increment (m) and the increment ratio (%) against the noise level p,
/// one series per (model, noise kind): (p, increment, ratio) points, p = 0 the clean run. Series
/// that coincide stay visible: each has its own dash and marker size, drawn widest first; the
/// legend sits below the panels, away from the data.
pub fn noise_figure(series: &[(String, Vec<NoisePoint>)]) -> String {
    let legend_rows = series.len().div_ceil(2);
    let mut svg = Svg::new(2.0 * PW + 150.0, PH + 175.0 + 18.0 * legend_rows as f64);
    svg.text([20.0, 22.0], 14.0, Anchor::Start, "black", "Noise robustness (paper Figure 6): K=6 minFDE against the noise level", "title");
    let pmax = series.iter().flat_map(|s| s.1.iter().map(|p| p.p)).fold(0.0f64, f64::max).max(1e-6);
    for (panel, (title, unit)) in [("K=6 minFDE increment", "m"), ("increment ratio", "%")].into_iter().enumerate() {
        noise_panel(&mut svg, series, panel, ChartText { title, x_label: "noise level p (per history frame)", y_label: unit }, pmax);
    }
    noise_notes_and_legend(&mut svg, series);
    svg.finish()
}

/// One panel of the noise figure (`panel` 0 the increment, 1 the ratio), its x axis 0..`pmax`:
/// every series' line and markers, with whiskers from the lowest to the highest draw.
fn noise_panel(svg: &mut Svg, series: &[(String, Vec<NoisePoint>)], panel: usize, text: ChartText, pmax: f64) {
    // Panel 0 the increment, panel 1 the ratio; whiskers span the lowest and highest draw.
    let scale = |p: &NoisePoint, x: f64| {
        if panel == 0 {
            x
        } else if p.increment != 0.0 {
            100.0 * x * p.ratio / p.increment
        } else {
            0.0
        }
    };
    let val = |p: &NoisePoint| if panel == 0 { p.increment } else { 100.0 * p.ratio };
    let ymax = series.iter().flat_map(|s| s.1.iter().map(|p| val(p).max(scale(p, p.highest)))).fold(0.0f64, f64::max);
    let ymin = series.iter().flat_map(|s| s.1.iter().map(|p| val(p).min(scale(p, p.lowest)))).fold(0.0f64, f64::min);
    // A draw a little below zero (noise that happens to help) should not add a negative
    // axis as tall as a tick step: its whisker is cut at 0 instead.
    let ymin = if ymin > -0.05 * ymax { 0.0 } else { ymin };
    let chart = Chart::new(
        svg,
        [60.0 + panel as f64 * (PW + 70.0), 60.0],
        [PW, PH],
        [0.0, pmax],
        [ymin, if ymax > ymin { ymax } else { ymin + 1.0 }],
        text,
    );
    // Widest first, so a series under another still shows at its edges.
    for (i, (name, pts)) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let width = 2.0 + 1.5 * (series.len() - 1 - i) as f64 / series.len().max(1) as f64 * 2.0;
        let stroke = Stroke { color: c, width, dash: DASHES[i % DASHES.len()], opacity: 0.9 };
        for p in pts.iter().filter(|p| p.highest > p.lowest) {
            let (lo, hi) = (chart.px([p.p, scale(p, p.lowest).max(ymin)]), chart.px([p.p, scale(p, p.highest)]));
            svg.line(lo, hi, Stroke::solid(c, 1.2), "spread", "");
            svg.line([lo[0] - 4.0, lo[1]], [lo[0] + 4.0, lo[1]], Stroke::solid(c, 1.2), "spread", "");
            svg.line([hi[0] - 4.0, hi[1]], [hi[0] + 4.0, hi[1]], Stroke::solid(c, 1.2), "spread", "");
        }
        let line: Vec<[f64; 2]> = pts.iter().map(|p| chart.px([p.p, val(p)])).collect();
        svg.polyline(&line, stroke, "series", &format!(" data-series=\"{}\"", super::svg::escape(name)));
        for q in &line {
            svg.circle(*q, 2.5 + (series.len() - 1 - i) as f64 * 1.2, c, Some(Stroke::solid("white", 0.8)), "", "");
        }
    }
}

/// Under the noise figure's panels: the notes on the noise kinds (and, where a level has
/// several draws, on the whiskers) below the legend rows, then the legend, two series a row.
fn noise_notes_and_legend(svg: &mut Svg, series: &[(String, Vec<NoisePoint>)]) {
    let legend_rows = series.len().div_ceil(2);
    let top = 60.0 + PH + 55.0;
    let mut notes = vec![
        "po: each history frame's Δx, Δy lost (set to 0) with probability p; pn: Gaussian noise of variance v/100 m² (v the speed)",
        "added to the frame's position with probability p (paper §4.5).",
    ];
    if series.iter().any(|s| s.1.iter().any(|p| p.highest > p.lowest)) {
        notes.push("Lines: the mean over the draws (seeds); whiskers: the lowest and highest draw.");
    }
    for (i, note) in notes.iter().enumerate() {
        svg.text([60.0, top + 18.0 * legend_rows as f64 + 8.0 + 15.0 * i as f64], 10.5, Anchor::Start, "#444444", note, "");
    }
    for (i, (name, _)) in series.iter().enumerate() {
        let c = COLORS[i % COLORS.len()];
        let at = [60.0 + (i % 2) as f64 * (PW + 70.0), top + 18.0 * (i / 2) as f64];
        svg.line(
            [at[0], at[1] - 4.0],
            [at[0] + 30.0, at[1] - 4.0],
            Stroke { color: c, width: 2.5, dash: DASHES[i % DASHES.len()], opacity: 1.0 },
            "legend",
            "",
        );
        svg.text([at[0] + 36.0, at[1]], 11.0, Anchor::Start, "black", name, "");
    }
}

/// A confusion matrix: rows the true classes, columns the predicted ones, each cell its count
/// and its share of the row, shaded by that share.
pub fn confusion_figure(title: &str, rows: &[&str], cols: &[&str], counts: &[Vec<u64>]) -> String {
    const CELL: f64 = 62.0;
    let (x0, y0) = (110.0, 90.0);
    let mut svg = Svg::new(x0 + CELL * cols.len() as f64 + 40.0, y0 + CELL * rows.len() as f64 + 50.0);
    svg.text([14.0, 22.0], 14.0, Anchor::Start, "black", title, "title");
    svg.text([x0 + CELL * cols.len() as f64 / 2.0, y0 - 32.0], 11.5, Anchor::Middle, "black", "predicted", "");
    svg.text([14.0, y0 + CELL * rows.len() as f64 / 2.0], 11.5, Anchor::Start, "black", "true", "");
    for (c, name) in cols.iter().enumerate() {
        svg.text([x0 + CELL * (c as f64 + 0.5), y0 - 10.0], 13.0, Anchor::Middle, "black", name, "");
    }
    for (r, name) in rows.iter().enumerate() {
        let total: u64 = counts[r].iter().sum();
        svg.text([x0 - 10.0, y0 + CELL * (r as f64 + 0.5) + 5.0], 13.0, Anchor::End, "black", &format!("{name} ({total})"), "");
        for (c, col) in cols.iter().enumerate() {
            let n = counts[r].get(c).copied().unwrap_or(0);
            let share = if total > 0 { n as f64 / total as f64 } else { 0.0 };
            let shade = (255.0 - 200.0 * share).round() as u8;
            let fill = format!("#{shade:02x}{:02x}ff", (255.0 - 120.0 * share).round() as u8);
            let at = [x0 + CELL * c as f64, y0 + CELL * r as f64];
            svg.rect(
                at,
                [CELL, CELL],
                &fill,
                Some(Stroke::solid(if r == c { "#333333" } else { "#cccccc" }, if r == c { 2.0 } else { 1.0 })),
                "cell",
                &format!(" data-true=\"{name}\" data-predicted=\"{}\" data-count=\"{n}\"", col),
            );
            let ink = if share > 0.55 { "white" } else { "black" };
            svg.text([at[0] + CELL / 2.0, at[1] + CELL / 2.0], 13.0, Anchor::Middle, ink, &n.to_string(), "");
            if total > 0 {
                svg.text(
                    [at[0] + CELL / 2.0, at[1] + CELL / 2.0 + 15.0],
                    10.0,
                    Anchor::Middle,
                    ink,
                    &format!("{:.0} %", 100.0 * share),
                    "",
                );
            }
        }
    }
    svg.finish()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn coinciding_series_each_get_a_line_and_a_legend_entry() {
        let pt = |p: f64, increment: f64, ratio: f64| NoisePoint { p, increment, ratio, lowest: increment, highest: increment };
        let same = vec![pt(0.0, 0.0, 0.0), pt(0.05, 0.4, 0.1)];
        let svg = noise_figure(&[("cv po".into(), same.clone()), ("cv_k6.onnx po".into(), same)]);
        assert_eq!(svg.matches("class=\"series\"").count(), 4, "two series in two panels");
        assert_eq!(svg.matches("class=\"spread\"").count(), 0, "one draw: no whiskers");
        assert_eq!(svg.matches("class=\"legend\"").count(), 2);
        assert!(svg.contains("stroke-dasharray=\"8 4\""), "the second series is dashed");
        assert!(!svg.contains(">0.39<") && svg.contains(">0.4<"), "round ticks");
    }

    #[test]
    fn several_draws_get_whiskers_from_the_lowest_to_the_highest() {
        let pts = vec![
            NoisePoint { p: 0.0, increment: 0.0, ratio: 0.0, lowest: 0.0, highest: 0.0 },
            NoisePoint { p: 0.05, increment: 0.4, ratio: 0.1, lowest: 0.3, highest: 0.6 },
        ];
        let svg = noise_figure(&[("cv pn".into(), pts)]);
        // One point with a spread, in both panels: a vertical line and two caps each.
        assert_eq!(svg.matches("class=\"spread\"").count(), 6);
        assert!(svg.contains("whiskers: the lowest and highest draw"));
    }

    #[test]
    fn a_confusion_cell_holds_its_count() {
        let svg = confusion_figure("t", &["S", "N"], &["S", "N", "U"], &[vec![3, 1, 0], vec![0, 0, 0]]);
        assert!(svg.contains("data-true=\"S\" data-predicted=\"N\" data-count=\"1\""));
        assert!(svg.contains(">75 %<"));
        assert_eq!(svg.matches("class=\"cell\"").count(), 6);
    }
}
