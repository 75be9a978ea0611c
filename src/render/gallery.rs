//! The gallery page of `htkit show --report … --worst N`: one picture per case, with what made
//! it a case, in a plain HTML page a browser opens from disk.

use super::svg::escape;

/// One case of the gallery.
pub struct Case {
    pub picture: String,
    pub scene_id: String,
    pub agent_index: usize,
    pub min_fde: f64,
    pub min_ade: f64,
    pub true_class: Option<String>,
    pub predicted_class: Option<String>,
}

/// The index page: a title, what was chosen and how, then every picture with its caption.
pub fn index_html(title: &str, how: &str, cases: &[Case]) -> String {
    let mut s = format!(
        "<!DOCTYPE html>\n<html lang=\"en\"><head><meta charset=\"utf-8\"><title>{t}</title>\n<style>body{{font-family:sans-serif;margin:24px}}figure{{display:inline-block;margin:0 16px 24px 0;vertical-align:top}}img{{width:620px;border:1px solid #ccc}}figcaption{{font-size:14px;max-width:620px}}.wrong{{color:#b2182b}}</style></head><body>\n<h1>{t}</h1>\n<p>{h}</p>\n",
        t = escape(title),
        h = escape(how)
    );
    for (n, c) in cases.iter().enumerate() {
        let decision = match (&c.true_class, &c.predicted_class) {
            (Some(t), Some(p)) if t != p => {
                format!(" · <span class=\"wrong\">label {}: predicted {}</span>", escape(&spelled(t)), escape(&spelled(p)))
            }
            (Some(t), Some(_)) => format!(" · label {}: predicted correctly", escape(&spelled(t))),
            (Some(t), None) => format!(" · label {}", escape(&spelled(t))),
            _ => String::new(),
        };
        s.push_str(&format!(
            "<figure id=\"case-{k}\"><a href=\"{p}\"><img src=\"{p}\" alt=\"{id} agent {a}\"></a><figcaption>{k}. <b>{id}</b> agent #{a} · minFDE {fde:.2} m · minADE {ade:.2} m{decision}</figcaption></figure>\n",
            k = n + 1,
            p = escape(&c.picture),
            id = escape(&c.scene_id),
            a = c.agent_index,
            fde = c.min_fde,
            ade = c.min_ade,
        ));
    }
    s.push_str("</body></html>\n");
    s
}

/// A class letter with its name, "I (ignore)", so that no caption reads a letter as a word
/// ("I predicted right" as a right turn); anything else as it is.
fn spelled(letter: &str) -> String {
    match crate::maneuver::Maneuver::from_letter(letter) {
        Some(m) => format!("{letter} ({})", m.name()),
        None => letter.to_string(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_case_is_a_figure_with_its_picture() {
        let cases = vec![
            Case {
                picture: "001.png".into(),
                scene_id: "s/1".into(),
                agent_index: 0,
                min_fde: 9.5,
                min_ade: 4.0,
                true_class: Some("F".into()),
                predicted_class: Some("I".into()),
            },
            Case {
                picture: "002.png".into(),
                scene_id: "s/<2>".into(),
                agent_index: 3,
                min_fde: 7.0,
                min_ade: 3.0,
                true_class: None,
                predicted_class: None,
            },
        ];
        let html = index_html("worst", "by minFDE", &cases);
        assert_eq!(html.matches("<figure").count(), 2);
        assert!(html.contains("<img src=\"001.png\""));
        assert!(html.contains("label F (follow): predicted I (ignore)"), "{html}");
        assert!(html.contains("s/&lt;2&gt;"));
    }

    #[test]
    fn a_right_prediction_names_the_class_and_cannot_read_as_a_turn() {
        let case = |t: &str, p: &str| Case {
            picture: "001.png".into(),
            scene_id: "s/1".into(),
            agent_index: 0,
            min_fde: 9.5,
            min_ade: 4.0,
            true_class: Some(t.into()),
            predicted_class: Some(p.into()),
        };
        let html = index_html("worst", "by minFDE", &[case("I", "I"), case("N", "N")]);
        assert!(html.contains("label I (ignore): predicted correctly"), "{html}");
        assert!(html.contains("label N (yield + nudge / lane change): predicted correctly"), "{html}");
        assert!(!html.contains("predicted right") && !html.contains("right"), "{html}");
    }
}
