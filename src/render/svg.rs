//! A small SVG writer: the one drawing surface of every picture (PNG is this SVG rasterised,
//! [`super::png`]). Numbers are written with two decimals, so the same picture gives the same
//! bytes. Every element can carry a `class` (and `data-*` attributes): tests and users find
//! lanes, agents and relations in the file by them.

use std::fmt::Write;

pub struct Svg {
    pub width: f64,
    pub height: f64,
    body: String,
    clip_ids: usize,
}

/// Text with the five XML specials escaped.
pub fn escape(s: &str) -> String {
    let mut out = String::with_capacity(s.len());
    for c in s.chars() {
        match c {
            '&' => out.push_str("&amp;"),
            '<' => out.push_str("&lt;"),
            '>' => out.push_str("&gt;"),
            '"' => out.push_str("&quot;"),
            '\'' => out.push_str("&apos;"),
            c => out.push(c),
        }
    }
    out
}

/// How a line is stroked.
#[derive(Debug, Clone, Copy)]
pub struct Stroke<'a> {
    pub color: &'a str,
    pub width: f64,
    pub dash: Option<&'a str>,
    pub opacity: f64,
}

impl<'a> Stroke<'a> {
    pub fn solid(color: &'a str, width: f64) -> Stroke<'a> {
        Stroke { color, width, dash: None, opacity: 1.0 }
    }

    pub fn dashed(color: &'a str, width: f64, dash: &'a str) -> Stroke<'a> {
        Stroke { color, width, dash: Some(dash), opacity: 1.0 }
    }

    pub fn opacity(self, opacity: f64) -> Stroke<'a> {
        Stroke { opacity, ..self }
    }

    fn attrs(&self) -> String {
        let mut s = format!(" fill=\"none\" stroke=\"{}\" stroke-width=\"{:.2}\" stroke-linecap=\"round\"", self.color, self.width);
        if let Some(d) = self.dash {
            let _ = write!(s, " stroke-dasharray=\"{d}\"");
        }
        if self.opacity < 1.0 {
            let _ = write!(s, " stroke-opacity=\"{:.2}\"", self.opacity);
        }
        s
    }
}

/// Horizontal anchoring of a text.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Anchor {
    Start,
    Middle,
    End,
}

impl Anchor {
    fn name(self) -> &'static str {
        match self {
            Anchor::Start => "start",
            Anchor::Middle => "middle",
            Anchor::End => "end",
        }
    }
}

fn class_attr(class: &str) -> String {
    if class.is_empty() { String::new() } else { format!(" class=\"{class}\"") }
}

impl Svg {
    pub fn new(width: f64, height: f64) -> Svg {
        let mut svg = Svg { width, height, body: String::new(), clip_ids: 0 };
        svg.rect([0.0, 0.0], [width, height], "white", None, "background", "");
        svg
    }

    /// Raw markup (already escaped), e.g. an attribute list of a group.
    pub fn raw(&mut self, markup: &str) {
        self.body.push_str(markup);
    }

    /// Opens a group with a class and extra attributes; close it with [`Svg::end_group`].
    pub fn group(&mut self, class: &str, extra: &str) {
        let _ = writeln!(self.body, "<g{}{extra}>", class_attr(class));
    }

    /// Opens a group clipped to a rectangle (a map panel).
    pub fn clipped_group(&mut self, class: &str, at: [f64; 2], size: [f64; 2]) {
        self.clip_ids += 1;
        let id = format!("clip{}", self.clip_ids);
        let _ = writeln!(
            self.body,
            "<clipPath id=\"{id}\"><rect x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\"/></clipPath>",
            at[0], at[1], size[0], size[1]
        );
        self.group(class, &format!(" clip-path=\"url(#{id})\""));
    }

    pub fn end_group(&mut self) {
        self.body.push_str("</g>\n");
    }

    pub fn rect(&mut self, at: [f64; 2], size: [f64; 2], fill: &str, stroke: Option<Stroke>, class: &str, extra: &str) {
        let stroke = stroke.map(|s| s.attrs().replacen(" fill=\"none\"", "", 1)).unwrap_or_default();
        let _ = writeln!(
            self.body,
            "<rect{} x=\"{:.2}\" y=\"{:.2}\" width=\"{:.2}\" height=\"{:.2}\" fill=\"{fill}\"{stroke}{extra}/>",
            class_attr(class),
            at[0],
            at[1],
            size[0],
            size[1]
        );
    }

    pub fn line(&mut self, a: [f64; 2], b: [f64; 2], stroke: Stroke, class: &str, extra: &str) {
        let _ = writeln!(
            self.body,
            "<line{} x1=\"{:.2}\" y1=\"{:.2}\" x2=\"{:.2}\" y2=\"{:.2}\"{}{extra}/>",
            class_attr(class),
            a[0],
            a[1],
            b[0],
            b[1],
            stroke.attrs()
        );
    }

    /// An open path through the points (nothing for fewer than two).
    pub fn polyline(&mut self, points: &[[f64; 2]], stroke: Stroke, class: &str, extra: &str) {
        if points.len() < 2 {
            return;
        }
        let _ = write!(self.body, "<path{} d=\"", class_attr(class));
        for (i, p) in points.iter().enumerate() {
            let _ = write!(self.body, "{}{:.2} {:.2}", if i == 0 { "M" } else { " L" }, p[0], p[1]);
        }
        let _ = writeln!(self.body, "\"{}{extra}/>", stroke.attrs());
    }

    /// A closed path through the points, filled, edged with `stroke` (None: no edge); nothing
    /// for fewer than three points.
    pub fn polygon(&mut self, points: &[[f64; 2]], fill: &str, stroke: Option<Stroke>, class: &str, extra: &str) {
        if points.len() < 3 {
            return;
        }
        let _ = write!(self.body, "<path{} d=\"", class_attr(class));
        for (i, p) in points.iter().enumerate() {
            let _ = write!(self.body, "{}{:.2} {:.2}", if i == 0 { "M" } else { " L" }, p[0], p[1]);
        }
        let stroke = stroke.map(|s| s.attrs().replacen(" fill=\"none\"", "", 1)).unwrap_or_else(|| " stroke=\"none\"".into());
        let _ = writeln!(self.body, " Z\" fill=\"{fill}\"{stroke}{extra}/>");
    }

    pub fn circle(&mut self, c: [f64; 2], r: f64, fill: &str, stroke: Option<Stroke>, class: &str, extra: &str) {
        let stroke = stroke.map(|s| s.attrs().replacen(" fill=\"none\"", "", 1)).unwrap_or_default();
        let _ = writeln!(
            self.body,
            "<circle{} cx=\"{:.2}\" cy=\"{:.2}\" r=\"{:.2}\" fill=\"{fill}\"{stroke}{extra}/>",
            class_attr(class),
            c[0],
            c[1],
            r
        );
    }

    pub fn text(&mut self, at: [f64; 2], size: f64, anchor: Anchor, fill: &str, text: &str, class: &str) {
        let _ = writeln!(
            self.body,
            "<text{} x=\"{:.2}\" y=\"{:.2}\" font-size=\"{:.1}\" text-anchor=\"{}\" fill=\"{fill}\">{}</text>",
            class_attr(class),
            at[0],
            at[1],
            size,
            anchor.name(),
            escape(text)
        );
    }

    pub fn finish(self) -> String {
        format!(
            "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"{:.0}\" height=\"{:.0}\" viewBox=\"0 0 {:.0} {:.0}\" font-family=\"DejaVu Sans, sans-serif\">\n{}</svg>\n",
            self.width, self.height, self.width, self.height, self.body
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn elements_carry_their_class_and_escaped_text() {
        let mut s = Svg::new(100.0, 50.0);
        s.line([0.0, 0.0], [10.0, 5.0], Stroke::solid("#123456", 2.0), "lane-vector", " data-v=\"3\"");
        s.text([1.0, 2.0], 10.0, Anchor::Start, "black", "a < b & c", "title");
        s.polyline(&[[0.0, 0.0]], Stroke::solid("red", 1.0), "ignored", "");
        let out = s.finish();
        assert!(out.starts_with("<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"100\" height=\"50\""));
        assert!(out.contains("<line class=\"lane-vector\" x1=\"0.00\" y1=\"0.00\" x2=\"10.00\" y2=\"5.00\" fill=\"none\" stroke=\"#123456\" stroke-width=\"2.00\" stroke-linecap=\"round\" data-v=\"3\"/>"));
        assert!(out.contains(">a &lt; b &amp; c</text>"));
        assert!(!out.contains("ignored"), "a one-point polyline draws nothing");
    }
}
