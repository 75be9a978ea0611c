//! Small charts beside the map: time series with threshold lines, bar charts, and "nice" axis
//! ticks (1, 2, 2.5 or 5 × 10^k, so a reader never sees 0.39 / 0.79 / 1.18).

use super::svg::{Anchor, Stroke, Svg};

/// Ticks covering [lo, hi] at a round step, about `n` of them.
pub fn nice_ticks(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    if !(lo.is_finite() && hi.is_finite()) || hi <= lo {
        return vec![lo.min(0.0), 1.0_f64.max(hi)];
    }
    let raw = (hi - lo) / n.max(1) as f64;
    let mag = 10f64.powf(raw.log10().floor());
    let step = [1.0, 2.0, 2.5, 5.0, 10.0].into_iter().map(|m| m * mag).find(|&s| s >= raw).unwrap_or(10.0 * mag);
    let first = (lo / step).floor() * step;
    let mut t = Vec::new();
    let mut k = 0;
    loop {
        let v = first + k as f64 * step;
        // Rounded to the step's decimals, so 0.1 * 3 prints as 0.3.
        let v = (v / step).round() * step;
        t.push(v);
        if v >= hi - 1e-9 * step {
            break;
        }
        k += 1;
    }
    t
}

/// Prints a tick with as many decimals as its step needs.
pub fn tick_label(v: f64, step: f64) -> String {
    let decimals = (0..6).find(|&d| {
        let x = step * 10f64.powi(d as i32);
        (x - x.round()).abs() < 1e-6
    });
    let d = decimals.unwrap_or(6);
    format!("{v:.d$}")
}

/// A chart panel: axes over [x0, x1] × [y0, y1] drawn in the pixel box `at`, `size`.
pub struct Chart {
    pub at: [f64; 2],
    pub size: [f64; 2],
    pub x: [f64; 2],
    pub y: [f64; 2],
}

/// The words of a chart: its title and its axes' labels.
pub struct ChartText<'a> {
    pub title: &'a str,
    pub x_label: &'a str,
    pub y_label: &'a str,
}

impl Chart {
    /// Draws the frame, ticks, labels and title; y range from the ticks of `y` = [lo, hi].
    pub fn new(svg: &mut Svg, at: [f64; 2], size: [f64; 2], x: [f64; 2], y: [f64; 2], text: ChartText) -> Chart {
        let ChartText { title, x_label, y_label } = text;
        let (y_lo, y_hi) = (y[0], y[1]);
        let yt = nice_ticks(y_lo, y_hi, 4);
        let xt = nice_ticks(x[0], x[1], 5);
        // x spans the data exactly (ticks inside it); y runs from tick to tick.
        let c = Chart { at, size, x, y: [yt[0], *yt.last().unwrap_or(&y_hi)] };
        svg.rect(at, size, "white", Some(Stroke::solid("#999999", 1.0)), "chart", "");
        let ystep = if yt.len() > 1 { yt[1] - yt[0] } else { 1.0 };
        for &v in &yt {
            let p = c.px([c.x[0], v]);
            svg.line([at[0], p[1]], [at[0] + size[0], p[1]], Stroke::solid("#eeeeee", 1.0), "", "");
            svg.text([at[0] - 4.0, p[1] + 4.0], 10.0, Anchor::End, "#333333", &tick_label(v, ystep), "tick");
        }
        let xstep = if xt.len() > 1 { xt[1] - xt[0] } else { 1.0 };
        for &v in xt.iter().filter(|&&v| v >= x[0] - 1e-9 && v <= x[1] + 1e-9) {
            let p = c.px([v, c.y[0]]);
            svg.line([p[0], at[1] + size[1]], [p[0], at[1] + size[1] + 4.0], Stroke::solid("#999999", 1.0), "", "");
            svg.text([p[0], at[1] + size[1] + 15.0], 10.0, Anchor::Middle, "#333333", &tick_label(v, xstep), "tick");
        }
        svg.text([at[0], at[1] - 7.0], 12.0, Anchor::Start, "black", title, "chart-title");
        svg.text([at[0] + size[0] / 2.0, at[1] + size[1] + 29.0], 10.5, Anchor::Middle, "#333333", x_label, "");
        svg.text([at[0] + size[0], at[1] - 7.0], 10.5, Anchor::End, "#333333", y_label, "");
        c
    }

    pub fn px(&self, p: [f64; 2]) -> [f64; 2] {
        let fx = (p[0] - self.x[0]) / (self.x[1] - self.x[0]).max(1e-12);
        let fy = (p[1] - self.y[0]) / (self.y[1] - self.y[0]).max(1e-12);
        [self.at[0] + fx * self.size[0], self.at[1] + self.size[1] - fy.clamp(-0.02, 1.02) * self.size[1]]
    }

    /// A series: consecutive defined points joined, gaps where a value is missing.
    pub fn series(&self, svg: &mut Svg, points: &[(f64, Option<f64>)], stroke: Stroke, class: &str) {
        let mut run: Vec<[f64; 2]> = Vec::new();
        for &(x, y) in points {
            match y {
                Some(y) if y.is_finite() => run.push(self.px([x, y])),
                _ => {
                    svg.polyline(&run, stroke, class, "");
                    run.clear();
                }
            }
        }
        svg.polyline(&run, stroke, class, "");
        for &(x, y) in points {
            if let Some(y) = y.filter(|y| y.is_finite()) {
                svg.circle(self.px([x, y]), stroke.width * 0.9, stroke.color, None, "", "");
            }
        }
    }

    /// A horizontal threshold line with its name at the right end.
    pub fn threshold(&self, svg: &mut Svg, y: f64, color: &str, name: &str) {
        let a = self.px([self.x[0], y]);
        let b = self.px([self.x[1], y]);
        svg.line(a, b, Stroke::dashed(color, 1.2, "5 3"), "threshold", "");
        svg.text([b[0] - 3.0, b[1] - 3.0], 9.5, Anchor::End, color, name, "");
    }

    /// A vertical marker (e.g. t = 0).
    pub fn vertical(&self, svg: &mut Svg, x: f64, color: &str) {
        svg.line(self.px([x, self.y[0]]), self.px([x, self.y[1]]), Stroke::solid(color, 1.0), "", "");
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ticks_are_round_numbers() {
        assert_eq!(nice_ticks(0.0, 1.57, 4), vec![0.0, 0.5, 1.0, 1.5, 2.0]);
        assert_eq!(nice_ticks(0.0, 20.0, 4), vec![0.0, 5.0, 10.0, 15.0, 20.0]);
        assert_eq!(nice_ticks(-1.9, 3.0, 5), vec![-2.0, -1.0, 0.0, 1.0, 2.0, 3.0]);
        assert_eq!(tick_label(0.5, 0.5), "0.5");
        assert_eq!(tick_label(0.25, 0.25), "0.25");
        assert_eq!(tick_label(10.0, 5.0), "10");
    }
}
