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

/// About how wide `text` is at `size` px in DejaVu Sans (the pictures' font): each character's
/// advance width, rounded up a little, so a text measured to fit does.
pub fn text_width(text: &str, size: f64) -> f64 {
    let em: f64 = text
        .chars()
        .map(|c| match c {
            ' ' | '\u{a0}' | '.' | ',' | ':' | ';' | '!' | '|' | '\'' | 'i' | 'j' | 'l' | 'I' | 'J' => 0.34,
            '(' | ')' | '[' | ']' | '{' | '}' | '/' | '\\' | '-' | 'f' | 't' | 'r' => 0.42,
            '0'..='9' | 'a'..='e' | 'g' | 'h' | 'k' | 'n'..='q' | 's' | 'u' | 'v' | 'x' | 'y' | 'z' | '_' | '`' | '°' | '–' => 0.64,
            'm' | 'w' => 1.0,
            'A'..='Z' => 0.8,
            // Symbols (→ ± × = < > # % …) and everything else: as wide as DejaVu's widest.
            _ => 1.0,
        })
        .sum();
    em * size
}

/// `text` broken at spaces into lines no wider than `max_width` at `size` px ([`text_width`]);
/// a word wider than the line is cut. Empty text gives one empty line.
pub fn wrap(text: &str, size: f64, max_width: f64) -> Vec<String> {
    let mut lines: Vec<String> = Vec::new();
    let mut line = String::new();
    for word in text.split(' ') {
        let candidate = if line.is_empty() { word.to_string() } else { format!("{line} {word}") };
        if text_width(&candidate, size) <= max_width {
            line = candidate;
            continue;
        }
        if !line.is_empty() {
            lines.push(std::mem::take(&mut line));
        }
        // A word longer than a line: cut it where it fills one.
        let mut rest = word;
        while text_width(rest, size) > max_width {
            let mut cut = 0;
            for (k, c) in rest.char_indices() {
                if text_width(&rest[..k + c.len_utf8()], size) > max_width {
                    break;
                }
                cut = k + c.len_utf8();
            }
            let cut = cut.max(rest.chars().next().map_or(rest.len(), char::len_utf8));
            lines.push(rest[..cut].to_string());
            rest = &rest[cut..];
        }
        line = rest.to_string();
    }
    lines.push(line);
    lines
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

    /// `text` wrapped to `max_width` ([`wrap`]), one line every `leading` px from `at` down;
    /// returns the y of the line after the last.
    #[allow(clippy::too_many_arguments)]
    pub fn wrapped_text(
        &mut self,
        at: [f64; 2],
        size: f64,
        leading: f64,
        max_width: f64,
        anchor: Anchor,
        fill: &str,
        text: &str,
        class: &str,
    ) -> f64 {
        let mut y = at[1];
        for line in wrap(text, size, max_width) {
            self.text([at[0], y], size, anchor, fill, &line, class);
            y += leading;
        }
        y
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

    #[test]
    fn wrapped_lines_fit_their_width_and_keep_every_word() {
        let text = "lanes driven: 221185941 (0.0–1.2 s) → 221187943 (1.2–4.9 s) → 221188376 (4.9–6.0 s) and a_very_long_identifier_without_spaces_0123456789";
        let lines = wrap(text, 10.5, 200.0);
        assert!(lines.len() > 2, "{lines:?}");
        for l in &lines {
            assert!(text_width(l, 10.5) <= 200.0, "{l:?} is {} px", text_width(l, 10.5));
        }
        assert_eq!(lines.concat().replace(' ', ""), text.replace(' ', ""));
        assert_eq!(wrap("", 10.0, 50.0), vec![String::new()]);
        assert_eq!(wrap("short", 10.0, 500.0), vec!["short".to_string()]);
    }
}
